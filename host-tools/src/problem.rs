//! A TOPP-RA problem as the host tools hold it: the path, the grid, the constraints, the end
//! conditions; and the phases the CLI times: setup (constraint coefficients at the
//! gridpoints), solve (backward and forward pass), extract (durations), sample (q, q̇, q̈ at
//! 1 ms).

use anyhow::{Result, bail};
use toptrack_core::dynamics::{InverseDynamics, Robot};
use toptrack_core::path::{Path, PiecewiseCubic};
use toptrack_core::topp::profile::{self, Sampler};
use toptrack_core::topp::{
    self, Gridpoint, Instance, Interval, JointTorqueLimits, KinematicLimits, RowBounds, Scheme,
    ToppError,
};

use crate::anchor::{AnchorInstance, Family};
use crate::planar::PlanarChainModel;

/// Capacity of path breakpoints on the host.
pub const MAX_KNOTS: usize = 64;

/// The path type of the host tools.
pub type HostPath<const D: usize> = PiecewiseCubic<D, MAX_KNOTS>;

/// Sampling period of trajectories and of the between-gridpoint checks \[s\].
pub const SAMPLE_DT_S: f64 = 1e-3;

/// Where joint torques come from.
#[derive(Debug, Clone)]
pub enum TorqueModel<const D: usize> {
    /// The anchor set's planar point-mass chain.
    Planar(PlanarChainModel<D>),
    /// A serial-chain robot (from a URDF).
    Robot(Box<Robot<D>>),
}

impl<const D: usize> InverseDynamics<D> for TorqueModel<D> {
    fn inverse_dynamics(&self, q: &[f64; D], qd: &[f64; D], qdd: &[f64; D]) -> [f64; D] {
        match self {
            TorqueModel::Planar(m) => m.inverse_dynamics(q, qd, qdd),
            TorqueModel::Robot(r) => r.inverse_dynamics(q, qd, qdd),
        }
    }
}

/// What limits the motion.
#[derive(Debug, Clone)]
pub enum Constraints<const D: usize> {
    /// Joint velocity and acceleration limits.
    Kinematic(KinematicLimits<D>),
    /// Joint velocity and torque limits of a dynamic model (thesis Eq. 3.5).
    Torque {
        /// The limits.
        limits: JointTorqueLimits<D>,
        /// The inverse dynamics.
        model: TorqueModel<D>,
    },
}

/// One problem, sized for capacity `D` joints (`dof ≤ D`; the rest padded).
#[derive(Debug, Clone)]
pub struct Problem<const D: usize> {
    /// Real joint count.
    pub dof: usize,
    /// The path.
    pub path: HostPath<D>,
    /// Gridpoints s_0 < … < s_N.
    pub s: Vec<f64>,
    /// The constraints.
    pub constraints: Constraints<D>,
    /// Discretization scheme.
    pub scheme: Scheme,
    /// Start set of x = ṡ².
    pub start: Interval,
    /// Terminal set of x.
    pub terminal: Interval,
}

/// Joint limits `n × [lower, upper]` padded to D joints with unbounded entries.
fn padded<const D: usize>(lim: &[[f64; 2]]) -> ([f64; D], [f64; D]) {
    let mut lo = [f64::NEG_INFINITY; D];
    let mut hi = [f64::INFINITY; D];
    for (j, [l, h]) in lim.iter().enumerate().take(D) {
        lo[j] = *l;
        hi[j] = *h;
    }
    (lo, hi)
}

impl<const D: usize> Problem<D> {
    /// The problem of an anchor instance under `scheme`.
    pub fn from_anchor(inst: &AnchorInstance, scheme: Scheme) -> Result<Self> {
        if inst.dof > D {
            bail!("instance has {} joints, capacity is {D}", inst.dof);
        }
        let path = HostPath::<D>::new(&inst.spline.breakpoints, &inst.segment_coefficients::<D>())
            .map_err(|e| anyhow::anyhow!("spline of instance {}: {e}", inst.name))?;
        let (v_lo, v_hi) = padded::<D>(&inst.vlim);
        let constraints = match inst.family {
            Family::Kin => {
                let (a_lo, a_hi) = padded::<D>(inst.alim.as_deref().unwrap_or(&[]));
                Constraints::Kinematic(KinematicLimits {
                    v_lo,
                    v_hi,
                    a_lo,
                    a_hi,
                })
            }
            Family::Torq => {
                let (tau_lo, tau_hi) = padded::<D>(inst.tau_lim.as_deref().unwrap_or(&[]));
                let Some(model) = &inst.model else {
                    bail!("instance {}: torq family without a model", inst.name)
                };
                Constraints::Torque {
                    limits: JointTorqueLimits {
                        v_lo,
                        v_hi,
                        tau_lo,
                        tau_hi,
                    },
                    model: TorqueModel::Planar(PlanarChainModel::new(model)),
                }
            }
        };
        Ok(Problem {
            dof: inst.dof,
            path,
            s: inst.gridpoints(),
            constraints,
            scheme,
            start: Interval::point(inst.sd_start * inst.sd_start),
            terminal: Interval::point(inst.sd_end * inst.sd_end),
        })
    }

    /// Number of stages N.
    pub fn n_stages(&self) -> usize {
        self.s.len().saturating_sub(1)
    }

    /// Row bounds of the constraints.
    pub fn row_bounds(&self) -> RowBounds<D> {
        match &self.constraints {
            Constraints::Kinematic(lim) => lim.row_bounds(),
            Constraints::Torque { limits, .. } => limits.row_bounds(),
        }
    }

    /// A grid buffer of the right length, for [`Problem::setup`].
    pub fn grid_buffer(&self) -> Vec<Gridpoint<D>> {
        self.s.iter().map(|&s| Gridpoint::new(s)).collect()
    }

    /// Setup: the constraint coefficients at every gridpoint.
    pub fn setup(&self, grid: &mut [Gridpoint<D>]) {
        let mut cursor = 0;
        match &self.constraints {
            Constraints::Kinematic(lim) => {
                for (gp, &s) in grid.iter_mut().zip(&self.s) {
                    let pt = self.path.eval_with_cursor(s, &mut cursor);
                    gp.s = s;
                    lim.fill(&pt, gp);
                }
            }
            Constraints::Torque { limits, model } => {
                for (gp, &s) in grid.iter_mut().zip(&self.s) {
                    let pt = self.path.eval_with_cursor(s, &mut cursor);
                    gp.s = s;
                    limits.fill(model, &pt, gp);
                }
            }
        }
    }
}

impl<const D: usize> Problem<D> {
    /// Torque-limited planning for a URDF robot along a path file: the URDF's joint torque
    /// (`effort`) and velocity limits, `n_stages` uniform stages.
    pub fn for_robot(
        robot: Robot<D>,
        dof: usize,
        path_file: &crate::pathfile::PathFile,
        n_stages: usize,
        scheme: Scheme,
    ) -> Result<Self> {
        if path_file.dof() != dof {
            bail!(
                "the path has {} joints but the robot has {dof}: give one waypoint value per \
                 robot joint",
                path_file.dof()
            );
        }
        if n_stages == 0 {
            bail!("--N must be at least 1");
        }
        let path = path_file.spline::<D>()?;
        let (s0, s1) = path.s_range();
        let mut limits = JointTorqueLimits {
            v_lo: [f64::NEG_INFINITY; D],
            v_hi: [f64::INFINITY; D],
            tau_lo: [f64::NEG_INFINITY; D],
            tau_hi: [f64::INFINITY; D],
        };
        for (j, lim) in robot.limits().iter().enumerate().take(dof) {
            limits.v_lo[j] = -lim.velocity;
            limits.v_hi[j] = lim.velocity;
            limits.tau_lo[j] = -lim.effort;
            limits.tau_hi[j] = lim.effort;
        }
        let s = (0..=n_stages)
            .map(|i| {
                if i == n_stages {
                    s1
                } else {
                    s0 + (s1 - s0) * i as f64 / n_stages as f64
                }
            })
            .collect();
        let m = path_file.motion;
        Ok(Problem {
            dof,
            path,
            s,
            constraints: Constraints::Torque {
                limits,
                model: TorqueModel::Robot(Box::new(robot)),
            },
            scheme,
            start: Interval::point(m.sd_start * m.sd_start),
            terminal: Interval::point(m.sd_end * m.sd_end),
        })
    }
}

/// The answer to a problem with its diagnostics.
#[derive(Debug, Clone)]
pub struct Solution {
    /// Controllable sets.
    pub k: Vec<Interval>,
    /// Squared path velocities.
    pub x: Vec<f64>,
    /// Path accelerations.
    pub u: Vec<f64>,
    /// Total duration \[s\].
    pub duration: f64,
}

/// Output buffers of one solve, allocated once and reused (benchmarks time the core alone).
#[derive(Debug, Clone)]
pub struct Buffers<const D: usize> {
    /// Gridpoints with constraint coefficients.
    pub grid: Vec<Gridpoint<D>>,
    /// Controllable sets.
    pub k: Vec<Interval>,
    /// Squared path velocities.
    pub x: Vec<f64>,
    /// Path accelerations.
    pub u: Vec<f64>,
    /// Gridpoint times \[s\].
    pub t: Vec<f64>,
    /// Path velocities at the gridpoints, `ṡ = √x`.
    pub sd: Vec<f64>,
}

impl<const D: usize> Buffers<D> {
    /// Buffers for `problem`.
    pub fn new(problem: &Problem<D>) -> Self {
        let n = problem.n_stages();
        Buffers {
            grid: problem.grid_buffer(),
            k: vec![Interval::ZERO; n + 1],
            x: vec![0.0; n + 1],
            u: vec![0.0; n],
            t: vec![0.0; n + 1],
            sd: vec![0.0; n + 1],
        }
    }
}

impl<const D: usize> Problem<D> {
    /// Solve: controllable sets and greedy forward pass, into `buf` (after [`Problem::setup`]
    /// into `buf.grid`).
    pub fn solve_into(&self, bounds: &RowBounds<D>, buf: &mut Buffers<D>) -> Result<(), ToppError> {
        let instance = Instance {
            grid: &buf.grid,
            bounds,
            scheme: self.scheme,
        };
        topp::solve(
            &instance,
            self.start,
            self.terminal,
            &mut buf.k,
            &mut buf.x,
            &mut buf.u,
        )
    }

    /// Extract: the profile in time (gridpoint times and path velocities) and its duration.
    pub fn extract_into(&self, buf: &mut Buffers<D>) -> Result<f64, ToppError> {
        profile::gridpoint_times(&self.s, &buf.x, &mut buf.t, &mut buf.sd)
    }

    /// Sampler of q, q̇, q̈ at [`SAMPLE_DT_S`] over the solved profile in `buf`.
    pub fn sampler<'a>(
        &'a self,
        buf: &'a Buffers<D>,
    ) -> Result<Sampler<'a, D, HostPath<D>>, ToppError> {
        Sampler::new(&self.path, &self.s, &buf.x, &buf.u, SAMPLE_DT_S)
    }

    /// Largest constraint ratio at the gridpoints (every stage's rows at its `(u_i, x_i)`,
    /// and the velocity at the last gridpoint).
    pub fn max_ratio_at_gridpoints(&self, bounds: &RowBounds<D>, buf: &Buffers<D>) -> f64 {
        let mut ratio: f64 = 0.0;
        for (i, w) in buf.grid.windows(2).enumerate() {
            let r = topp::constraints::stage_constraint_ratio(
                &w[0],
                &w[1],
                bounds,
                self.scheme,
                buf.u[i],
                buf.x[i],
            );
            ratio = ratio.max(r);
        }
        if let (Some(gp), Some(&x)) = (buf.grid.last(), buf.x.last())
            && gp.x_max.is_finite()
            && gp.x_max > 0.0
        {
            ratio = ratio.max((x / gp.x_max).sqrt());
        }
        ratio
    }

    /// Largest constraint ratio along the trajectory sampled at [`SAMPLE_DT_S`] (between the
    /// gridpoints, where the discretization does not enforce the constraints exactly).
    pub fn max_ratio_sampled(&self, buf: &Buffers<D>) -> Result<f64, ToppError> {
        let mut ratio: f64 = 0.0;
        match &self.constraints {
            Constraints::Kinematic(lim) => {
                for smp in self.sampler(buf)? {
                    for j in 0..self.dof {
                        ratio = ratio
                            .max(limit_ratio(smp.qd[j], lim.v_lo[j], lim.v_hi[j]))
                            .max(limit_ratio(smp.qdd[j], lim.a_lo[j], lim.a_hi[j]));
                    }
                }
            }
            Constraints::Torque { limits, model } => {
                for smp in self.sampler(buf)? {
                    let tau = model.inverse_dynamics(&smp.q, &smp.qd, &smp.qdd);
                    for (j, tau_j) in tau.iter().enumerate().take(self.dof) {
                        ratio = ratio
                            .max(limit_ratio(smp.qd[j], limits.v_lo[j], limits.v_hi[j]))
                            .max(limit_ratio(*tau_j, limits.tau_lo[j], limits.tau_hi[j]));
                    }
                }
            }
        }
        Ok(ratio)
    }

    /// Setup, solve and extract in one go, with fresh buffers.
    pub fn solve(&self) -> Result<(Buffers<D>, Solution), ToppError> {
        let bounds = self.row_bounds();
        let mut buf = Buffers::new(self);
        self.setup(&mut buf.grid);
        self.solve_into(&bounds, &mut buf)?;
        let duration = self.extract_into(&mut buf)?;
        let sol = Solution {
            k: buf.k.clone(),
            x: buf.x.clone(),
            u: buf.u.clone(),
            duration,
        };
        Ok((buf, sol))
    }
}

/// `value / hi` for positive values, `value / lo` for negative (limits lo ≤ 0 ≤ hi).
pub fn limit_ratio(value: f64, lo: f64, hi: f64) -> f64 {
    if value > 0.0 {
        value / hi
    } else if value < 0.0 {
        value / lo
    } else {
        0.0
    }
}
