//! A TOPP-RA problem as the host tools hold it: the path, the grid, the constraints, the end
//! conditions; and the phases the CLI times: setup (constraint coefficients at the
//! gridpoints), solve (backward and forward pass), extract (durations), sample (q, q̇, q̈ at
//! 1 ms).

use anyhow::{Result, bail};
use toptrack_core::path::{Path, PiecewiseCubic};
use toptrack_core::topp::profile::{self, Sampler};
use toptrack_core::topp::{
    self, Gridpoint, Instance, Interval, KinematicLimits, RowBounds, Scheme, ToppError,
};

use crate::anchor::{AnchorInstance, Family};

/// Capacity of path breakpoints on the host.
pub const MAX_KNOTS: usize = 64;

/// The path type of the host tools.
pub type HostPath<const D: usize> = PiecewiseCubic<D, MAX_KNOTS>;

/// Sampling period of trajectories and of the between-gridpoint checks [s].
pub const SAMPLE_DT_S: f64 = 1e-3;

/// What limits the motion.
#[derive(Debug, Clone)]
pub enum Constraints<const D: usize> {
    /// Joint velocity and acceleration limits.
    Kinematic(KinematicLimits<D>),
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
            Family::Torq => bail!(
                "instance {}: the torq family needs joint torque constraints, which come with \
                 the dynamics issue",
                inst.name
            ),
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
        }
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
    /// Stage durations [s].
    pub stage_dt: Vec<f64>,
    /// Total duration [s].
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
    /// Stage durations.
    pub stage_dt: Vec<f64>,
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
            stage_dt: vec![0.0; n],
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

    /// Extract: stage durations and the total.
    pub fn extract_into(&self, buf: &mut Buffers<D>) -> Result<f64, ToppError> {
        profile::stage_durations(&self.s, &buf.x, &mut buf.stage_dt)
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
            stage_dt: buf.stage_dt.clone(),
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
