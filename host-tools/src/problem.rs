//! A TOPP-RA problem as the host tools hold it: the path, the grid, the joint limits (any mix
//! of velocity, acceleration and torque), the end conditions; and the phases the CLI times:
//! setup (constraint coefficients), solve, extract (the profile in time), sample.
//!
//! Two ways to solve:
//! * [`Problem::solve`] — the default: limits hold **in continuous time**
//!   ([`toptrack_core::topp::continuous`]: stage midpoints, a check of every stage, refinement
//!   of the grid where a stage still exceeds a limit);
//! * [`Problem::solve_at_gridpoints`] — the TOPP-RA of the thesis (and of toppra): constraints
//!   at the gridpoints only, for comparisons and benchmarks.

use anyhow::{Result, bail};
use toptrack_core::dynamics::{InverseDynamics, Robot};
use toptrack_core::lp2d::Row;
use toptrack_core::path::{Path, PiecewiseCubic};
use toptrack_core::topp::continuous::GeneralBuffers;
use toptrack_core::topp::profile::{self, Sampler};
use toptrack_core::topp::{
    self, ContinuousBuffers, ContinuousSolution, GeneralRows, Gridpoint, Instance, Interval,
    JointBounds, JointConstraints, Polytopes, PreparedGrid, RowBounds, RowSource, Scheme,
    ToppError, VectorCoefficients,
};

use crate::anchor::{AnchorInstance, Family};
use crate::planar::PlanarChainModel;
use crate::task_space::TaskSpace;

/// Capacity of path breakpoints on the host.
pub const MAX_KNOTS: usize = 64;

/// The path type of the host tools.
pub type HostPath<const D: usize> = PiecewiseCubic<D, MAX_KNOTS>;

/// Sampling period of trajectories and of the between-gridpoint checks \[s\].
pub const SAMPLE_DT_S: f64 = 1e-3;

/// Where the constraints are enforced (`--limits`).
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum LimitsAt {
    /// Along the whole trajectory, between gridpoints too ([`Problem::solve`]; the default).
    #[default]
    Continuous,
    /// At the gridpoints only: the TOPP-RA of the thesis and of toppra
    /// ([`Problem::solve_at_gridpoints`]); the limits may be exceeded between gridpoints.
    Gridpoints,
}

impl LimitsAt {
    /// The name in reports.
    pub fn name(self) -> &'static str {
        match self {
            LimitsAt::Continuous => "continuous",
            LimitsAt::Gridpoints => "gridpoints",
        }
    }
}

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

/// One problem, sized for capacity `D` joints (`dof ≤ D`; the rest padded) and `R` constraint
/// rows (at least [`JointConstraints::rows`]: `D` for one second-order kind, `2D` for torques and
/// accelerations together).
#[derive(Debug, Clone)]
pub struct Problem<const D: usize, const R: usize> {
    /// Real joint count.
    pub dof: usize,
    /// The path.
    pub path: HostPath<D>,
    /// Gridpoints s_0 < … < s_N (before any refinement).
    pub s: Vec<f64>,
    /// The joint limits.
    pub limits: JointConstraints<D>,
    /// The dynamics of the torque limits (`Some` exactly when `limits.torque` is).
    pub model: Option<TorqueModel<D>>,
    /// Discretization scheme.
    pub scheme: Scheme,
    /// Start set of x = ṡ².
    pub start: Interval,
    /// Terminal set of x.
    pub terminal: Interval,
    /// Task-space limits (frame speed and acceleration), or none.
    pub task: Option<TaskSpace<D>>,
}

/// Joint limits `n × [lower, upper]` padded to D joints with unbounded entries.
fn padded<const D: usize>(lim: &[[f64; 2]]) -> JointBounds<D> {
    let mut b = JointBounds::<D>::FREE;
    for (j, [l, h]) in lim.iter().enumerate().take(D) {
        b.lo[j] = *l;
        b.hi[j] = *h;
    }
    b
}

/// `n_stages` uniform stages over `[s0, s1]` (the last gridpoint exactly `s1`).
pub fn uniform_grid(s0: f64, s1: f64, n_stages: usize) -> Vec<f64> {
    (0..=n_stages)
        .map(|i| {
            if i == n_stages {
                s1
            } else {
                s0 + (s1 - s0) * i as f64 / n_stages as f64
            }
        })
        .collect()
}

impl<const D: usize, const R: usize> Problem<D, R> {
    /// The problem of an anchor instance under `scheme`.
    pub fn from_anchor(inst: &AnchorInstance, scheme: Scheme) -> Result<Self> {
        if inst.dof > D {
            bail!("instance has {} joints, capacity is {D}", inst.dof);
        }
        let path = HostPath::<D>::new(&inst.spline.breakpoints, &inst.segment_coefficients::<D>())
            .map_err(|e| anyhow::anyhow!("spline of instance {}: {e}", inst.name))?;
        let velocity = padded::<D>(&inst.vlim);
        let (limits, model) = match inst.family {
            Family::Kin => (
                JointConstraints {
                    velocity,
                    acceleration: Some(padded::<D>(inst.alim.as_deref().unwrap_or(&[]))),
                    torque: None,
                },
                None,
            ),
            Family::Torq => {
                let Some(model) = &inst.model else {
                    bail!("instance {}: torq family without a model", inst.name)
                };
                (
                    JointConstraints {
                        velocity,
                        acceleration: None,
                        torque: Some(padded::<D>(inst.tau_lim.as_deref().unwrap_or(&[]))),
                    },
                    Some(TorqueModel::Planar(PlanarChainModel::new(model))),
                )
            }
        };
        Self::new(
            inst.dof,
            path,
            inst.gridpoints(),
            limits,
            model,
            scheme,
            Interval::point(inst.sd_start * inst.sd_start),
            Interval::point(inst.sd_end * inst.sd_end),
        )
    }

    /// A problem, checking that the rows fit `R` and that torque limits come with a model.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        dof: usize,
        path: HostPath<D>,
        s: Vec<f64>,
        limits: JointConstraints<D>,
        model: Option<TorqueModel<D>>,
        scheme: Scheme,
        start: Interval,
        terminal: Interval,
    ) -> Result<Self> {
        if limits.rows() > R {
            bail!(
                "{} constraint rows do not fit the capacity of {R}",
                limits.rows()
            );
        }
        if limits.torque.is_some() != model.is_some() {
            bail!("torque limits need a dynamics model, and a model needs torque limits");
        }
        Ok(Problem {
            dof,
            path,
            s,
            limits,
            model,
            scheme,
            start,
            terminal,
            task: None,
        })
    }

    /// The same problem with task-space limits: the speed limits take the first-order rows
    /// after the joints' (`R − D` of them at most).
    pub fn with_task_space(mut self, task: TaskSpace<D>) -> Result<Self> {
        if task.speeds.len() > R - D {
            return Err(crate::input::bad(format!(
                "--frame-speed given {} times: at most {} frame speed limits fit a {D}-joint \
                 capacity",
                task.speeds.len(),
                R - D
            )));
        }
        self.task = Some(task);
        Ok(self)
    }

    /// General rows per point (the task-space acceleration polytopes' facets).
    pub fn general_rows(&self) -> usize {
        self.general_limits().len()
    }

    /// The general rows' limits.
    pub fn general_limits(&self) -> &[f64] {
        self.task.as_ref().map_or(&[], |t| t.general_limits())
    }

    /// The general rows' polytopes.
    pub fn general_polytopes(&self) -> Polytopes<'_> {
        self.task
            .as_ref()
            .map_or(Polytopes::NONE, |t| t.polytopes())
    }

    /// The limits the pruning tests the general rows against, when not their own
    /// ([`TaskSpace::pruned_for_scale`]).
    pub fn general_prune_limits(&self) -> Option<&[f64]> {
        self.task.as_ref().and_then(TaskSpace::prune_limits)
    }

    /// The vectors the general rows bound, per point (V).
    pub fn general_vectors(&self) -> usize {
        self.general_polytopes().vectors()
    }

    /// Torque-limited planning for a URDF robot along a path file with `n_stages` uniform
    /// stages: `limits` as resolved by the caller (the URDF's and the command line's).
    pub fn for_robot(
        robot: Robot<D>,
        dof: usize,
        path_file: &crate::pathfile::PathFile,
        n_stages: usize,
        scheme: Scheme,
        limits: JointConstraints<D>,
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
        let m = path_file.motion;
        let model = limits
            .torque
            .is_some()
            .then(|| TorqueModel::Robot(Box::new(robot)));
        Self::new(
            dof,
            path,
            uniform_grid(s0, s1, n_stages),
            limits,
            model,
            scheme,
            Interval::point(m.sd_start * m.sd_start),
            Interval::point(m.sd_end * m.sd_end),
        )
    }

    /// Number of stages N of the given grid.
    pub fn n_stages(&self) -> usize {
        self.s.len().saturating_sub(1)
    }

    /// Row bounds of the constraints.
    pub fn row_bounds(&self) -> RowBounds<R> {
        // `new` checked that the rows fit.
        self.limits.row_bounds::<R>().unwrap_or(RowBounds::FREE)
    }

    /// The constraint coefficients at any s (for the continuous solve and its check).
    pub fn rows(&self) -> ProblemRows<'_, D, R> {
        ProblemRows { problem: self }
    }

    /// A grid buffer of the right length, for [`Problem::setup`].
    pub fn grid_buffer(&self) -> Vec<Gridpoint<R>> {
        self.s.iter().map(|&s| Gridpoint::new(s)).collect()
    }

    /// Setup: the constraint coefficients at every gridpoint of the given grid.
    pub fn setup(&self, grid: &mut [Gridpoint<R>]) {
        let mut cursor = 0;
        for (gp, &s) in grid.iter_mut().zip(&self.s) {
            let pt = self.path.eval_with_cursor(s, &mut cursor);
            gp.s = s;
            self.fill_point(&pt, gp);
        }
    }

    /// Setup of the general rows: their vectors' coefficients at every gridpoint into `general`
    /// ([`Problem::general_vectors`] per gridpoint, point-major).
    pub fn setup_general(&self, general: &mut [VectorCoefficients]) {
        let (Some(task), nv) = (&self.task, self.general_vectors()) else {
            return;
        };
        if nv == 0 {
            return;
        }
        let mut cursor = 0;
        for (&s, out) in self.s.iter().zip(general.chunks_mut(nv)) {
            task.fill_general(&self.path.eval_with_cursor(s, &mut cursor), out);
        }
    }

    /// The fixed rows and first-order rows at one path point.
    fn fill_point(&self, pt: &toptrack_core::path::PathPoint<D>, gp: &mut Gridpoint<R>) {
        self.limits.fill(self.model.as_ref(), pt, gp);
        if let Some(task) = &self.task {
            task.fill_first_order(pt, D, gp);
        }
    }
}

/// The rows of a [`Problem`] at any s: its joint limits, its task-space limits' first-order
/// rows and general rows ([`RowSource`] of the continuous solve).
#[derive(Debug, Clone, Copy)]
pub struct ProblemRows<'a, const D: usize, const R: usize> {
    problem: &'a Problem<D, R>,
}

impl<const D: usize, const R: usize> RowSource<R> for ProblemRows<'_, D, R> {
    fn fill(&self, s: f64, gp: &mut Gridpoint<R>) {
        gp.s = s;
        self.problem.fill_point(&self.problem.path.eval(s), gp);
    }

    fn fill_left(&self, s: f64, gp: &mut Gridpoint<R>) {
        gp.s = s;
        self.problem.fill_point(&self.problem.path.eval_left(s), gp);
    }

    fn breakpoints(&self) -> &[f64] {
        self.problem.path.breakpoints()
    }

    fn general_polytopes(&self) -> Polytopes<'_> {
        self.problem.general_polytopes()
    }

    fn general_prune_limits(&self) -> Option<&[f64]> {
        self.problem.general_prune_limits()
    }

    fn fill_general(&self, s: f64, left: bool, out: &mut [VectorCoefficients]) {
        if let Some(task) = &self.problem.task {
            task.fill_general(&self.problem.point(s, left), out);
        }
    }
}

impl<const D: usize, const R: usize> Problem<D, R> {
    /// The path at `s`; `left`: the limit from below (a breakpoint of a C¹ path).
    fn point(&self, s: f64, left: bool) -> toptrack_core::path::PathPoint<D> {
        if left {
            self.path.eval_left(s)
        } else {
            self.path.eval(s)
        }
    }
}

/// A solved problem: the (possibly refined) grid with its coefficients, the sets and the
/// profile in time.
#[derive(Debug, Clone)]
pub struct Solution<const R: usize> {
    /// Gridpoints `s_i` (N + 1).
    pub s: Vec<f64>,
    /// Their constraint coefficients.
    pub grid: Vec<Gridpoint<R>>,
    /// Stage midpoints (N) of a continuous solve; empty at the gridpoints only.
    pub midpoints: Vec<Gridpoint<R>>,
    /// Stage ends from inside (N) of a continuous solve; empty at the gridpoints only.
    pub ends: Vec<Gridpoint<R>>,
    /// Controllable sets (N + 1).
    pub k: Vec<Interval>,
    /// Squared path velocities (N + 1).
    pub x: Vec<f64>,
    /// Path accelerations (N).
    pub u: Vec<f64>,
    /// Gridpoint times \[s\] (N + 1).
    pub t: Vec<f64>,
    /// Path velocities at the gridpoints, `ṡ = √x` (N + 1).
    pub sd: Vec<f64>,
    /// Total duration \[s\].
    pub duration: f64,
    /// What the continuous solve did (`None` at the gridpoints only).
    pub refinement: Option<ContinuousSolution>,
    /// Wall-clock time of each phase.
    pub timing: PhaseTimes,
    /// The stage LP rows of the general (task-space, grasp) rows
    /// ([`topp::general::build_stages`], pruned); empty without them.
    pub general: OwnedStages,
    /// The general rows' polytopes and vectors at the points of the grid, from which
    /// `general` was built ([`Solution::general_stages_scaled`]); empty without them.
    pub general_rows: OwnedGeneralRows,
}

/// Stage LP rows of general rows, owned ([`topp::general::GeneralStages`]).
#[derive(Debug, Clone, Default)]
pub struct OwnedStages {
    /// The rows, stage after stage.
    pub rows: Vec<Row>,
    /// Their keys ([`topp::general::row_key`]).
    pub keys: Vec<u32>,
    /// Where each stage's rows end (N; empty without general rows).
    pub ends: Vec<usize>,
}

impl OwnedStages {
    /// Borrowed, for [`Instance::with_general`] (`None` without general rows).
    pub fn view(&self) -> Option<topp::general::GeneralStages<'_>> {
        (!self.ends.is_empty()).then_some(topp::general::GeneralStages {
            rows: &self.rows,
            keys: &self.keys,
            ends: &self.ends,
        })
    }
}

/// General rows, owned ([`GeneralRows`]): the polytopes and the vectors' coefficients at the
/// gridpoints, the stage midpoints and the stage ends (the last two empty at the gridpoints
/// only).
#[derive(Debug, Clone, Default)]
pub struct OwnedGeneralRows {
    /// The rows' normals ([`Polytopes::normals`]).
    pub normals: Vec<[f64; topp::general::VECTOR_DIM]>,
    /// The limits `g_k`.
    pub limit: Vec<f64>,
    /// The limits the stage rows were pruned against (each at most `g_k`: `limit` itself,
    /// unless [`TaskSpace::pruned_for_scale`]).
    pub prune_limit: Vec<f64>,
    /// Where each vector's rows end.
    pub vector_ends: Vec<usize>,
    /// At the gridpoints, point-major.
    pub grid: Vec<VectorCoefficients>,
    /// At the stage midpoints.
    pub mid: Vec<VectorCoefficients>,
    /// At the stage ends from inside.
    pub end: Vec<VectorCoefficients>,
}

impl OwnedGeneralRows {
    /// Owned copies of `polytopes`, pruned against `prune_limit` (`None`: their own limits),
    /// with the vectors `grid`, `mid`, `end`.
    fn new(
        polytopes: &Polytopes<'_>,
        prune_limit: Option<&[f64]>,
        grid: Vec<VectorCoefficients>,
        mid: Vec<VectorCoefficients>,
        end: Vec<VectorCoefficients>,
    ) -> Self {
        OwnedGeneralRows {
            normals: polytopes.normals.to_vec(),
            limit: polytopes.limit.to_vec(),
            prune_limit: prune_limit.unwrap_or(polytopes.limit).to_vec(),
            vector_ends: polytopes.vector_ends.to_vec(),
            grid,
            mid,
            end,
        }
    }

    /// The polytopes.
    pub fn polytopes(&self) -> Polytopes<'_> {
        Polytopes {
            normals: &self.normals,
            limit: &self.limit,
            vector_ends: &self.vector_ends,
        }
    }
}

/// Wall-clock time of each phase of a solve \[µs\].
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize)]
pub struct PhaseTimes {
    /// Constraint coefficients at the gridpoints (and the stage midpoints).
    pub setup: f64,
    /// Backward (controllable sets) and forward pass (with limits in continuous time: every
    /// round, its check and the refinement).
    pub solve: f64,
    /// The profile in time: stage durations and total.
    pub extract: f64,
}

/// How the limits between gridpoints were made to hold (the reports of `solve` and `plan`).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct RefinementReport {
    /// Stages given.
    pub n_stages_given: usize,
    /// Stages of the final grid.
    pub n_stages: usize,
    /// Path breakpoints added to the grid.
    pub breakpoints_inserted: usize,
    /// Stages split because a limit was still exceeded inside them.
    pub stages_split: usize,
    /// Gridpoints added at the general rows' notches ([`Problem::general_notches`]).
    pub notches_inserted: usize,
    /// Solves it took (1: the first profile passed the check).
    pub rounds: usize,
    /// The checked maximum of every constraint ratio over the whole trajectory.
    pub max_ratio: f64,
    /// Where it is.
    pub max_ratio_s: f64,
}

impl RefinementReport {
    /// The report of a continuous solve of a grid of `n_stages_given` stages.
    pub fn new(n_stages_given: usize, r: &ContinuousSolution) -> Self {
        RefinementReport {
            n_stages_given,
            n_stages: r.n_stages,
            breakpoints_inserted: r.breakpoints_inserted,
            stages_split: r.stages_split,
            // Every other added gridpoint is a notch (each added point adds one stage).
            notches_inserted: r
                .n_stages
                .saturating_sub(n_stages_given + r.breakpoints_inserted + r.stages_split),
            rounds: r.rounds,
            max_ratio: r.max_ratio,
            max_ratio_s: r.max_ratio_s,
        }
    }
}

fn micros(a: std::time::Instant, b: std::time::Instant) -> f64 {
    (b - a).as_secs_f64() * 1e6
}

impl<const R: usize> Solution<R> {
    /// The stage rows of the general rows with every limit scaled by `factor` (a polytope
    /// shrunk about the origin for `factor < 1`), pruned against the fixed rows under
    /// `bounds`; `None` without general rows. `scheme` and `bounds` are the solve's: when it
    /// pruned against limits no looser than the scaled ones ([`TaskSpace::pruned_for_scale`]),
    /// its own stage rows, shifted, are these (no pruning, no row formed).
    ///
    /// # Errors
    /// As [`topp::general::build_stages`].
    pub fn general_stages_scaled(
        &self,
        scheme: Scheme,
        bounds: &RowBounds<R>,
        factor: f64,
    ) -> Result<Option<OwnedStages>, ToppError> {
        let g = &self.general_rows;
        if g.limit.is_empty() {
            return Ok(None);
        }
        let n = self.n_stages();
        // Stage rows pruned against limits no looser than the scaled ones keep every row a
        // build under those keeps: each is `form − g_k`, so the scaled one is it shifted.
        let shifted = g
            .limit
            .iter()
            .zip(&g.prune_limit)
            .all(|(&l, &t)| t <= l.min(factor * l));
        if shifted && self.general.ends.len() == n {
            let rows = self
                .general
                .rows
                .iter()
                .zip(&self.general.keys)
                .map(|(r, &key)| {
                    let l = g.limit[topp::general::key_row(key)];
                    Row::new(r.a, r.b, r.c + (l - factor * l))
                })
                .collect();
            return Ok(Some(OwnedStages {
                rows,
                keys: self.general.keys.clone(),
                ends: self.general.ends.clone(),
            }));
        }
        let limit: Vec<f64> = g.limit.iter().map(|l| l * factor).collect();
        let rows = GeneralRows {
            polytopes: Polytopes {
                limit: &limit,
                ..g.polytopes()
            },
            grid: &g.grid,
            mid: &g.mid,
            end: &g.end,
        };
        let prune = topp::general::Pruning {
            bounds,
            mid: &self.midpoints,
            end: &self.ends,
            limit: None,
        };
        // Room for the rows the solve kept and a quarter more (shrunk limits leave out fewer
        // rows), not for all `N ·`[`topp::general::rows_per_stage`] (megabytes of fresh pages):
        // the build counts the rows it needs when they do not fit, and a second one fits them.
        let kept = self.general.rows.len();
        let mut room = kept + kept / 4 + 64;
        loop {
            let (mut out, mut keys, mut ends) = (vec![Row::ZERO; room], vec![0; room], vec![0; n]);
            match topp::general::build_stages(
                &self.grid,
                &rows,
                scheme,
                Some(prune),
                &mut out,
                &mut keys,
                &mut ends,
            ) {
                Ok(stages) => {
                    let used = stages.rows.len();
                    out.truncate(used);
                    keys.truncate(used);
                    return Ok(Some(OwnedStages {
                        rows: out,
                        keys,
                        ends,
                    }));
                }
                Err(ToppError::StageRowCapacity { rows, .. }) if rows > room => room = rows,
                Err(e) => return Err(e),
            }
        }
    }

    /// Number of stages N.
    pub fn n_stages(&self) -> usize {
        self.u.len()
    }

    /// The TOPP-RA instance this solution solves (with its interior points when continuous,
    /// and its general rows).
    pub fn instance<'a>(&'a self, bounds: &'a RowBounds<R>, scheme: Scheme) -> Instance<'a, R> {
        let mut inst = Instance::new(&self.grid, bounds, scheme);
        if !self.midpoints.is_empty() {
            inst = inst.with_interior(&self.midpoints, &self.ends);
        }
        if let Some(general) = self.general.view() {
            inst = inst.with_general(general);
        }
        inst
    }
}

/// Output buffers of one gridpoint-only solve, allocated once and reused (benchmarks time the
/// core alone).
#[derive(Debug, Clone)]
pub struct Buffers<const R: usize> {
    /// Gridpoints with constraint coefficients.
    pub grid: Vec<Gridpoint<R>>,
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
    /// The general rows' vectors at the gridpoints (point-major).
    pub general: Vec<VectorCoefficients>,
    /// Their stage LP rows.
    pub general_stages: Vec<Row>,
    /// The stage rows' keys.
    pub general_keys: Vec<u32>,
    /// Where each stage's rows end.
    pub general_ends: Vec<usize>,
}

impl<const R: usize> Buffers<R> {
    /// Buffers for `problem`.
    pub fn new<const D: usize>(problem: &Problem<D, R>) -> Self {
        let n = problem.n_stages();
        let (m, nv) = (problem.general_rows(), problem.general_vectors());
        let per_stage = topp::general::rows_per_stage(m, problem.scheme, false);
        Buffers {
            general: vec![VectorCoefficients::ZERO; (n + 1) * nv],
            general_stages: vec![Row::ZERO; n * per_stage],
            general_keys: vec![0; n * per_stage],
            general_ends: vec![0; if m > 0 { n } else { 0 }],
            grid: problem.grid_buffer(),
            k: vec![Interval::ZERO; n + 1],
            x: vec![0.0; n + 1],
            u: vec![0.0; n],
            t: vec![0.0; n + 1],
            sd: vec![0.0; n + 1],
        }
    }
}

/// Owned buffers of a continuous solve ([`ContinuousBuffers`]) with room for `capacity`
/// gridpoints.
#[derive(Debug, Clone)]
pub struct ContinuousStore<const R: usize> {
    grid: Vec<Gridpoint<R>>,
    midpoints: Vec<Gridpoint<R>>,
    ends: Vec<Gridpoint<R>>,
    quarters: Vec<[Gridpoint<R>; 2]>,
    stage_ratio: Vec<f64>,
    k: Vec<Interval>,
    x: Vec<f64>,
    u: Vec<f64>,
    general_grid: Vec<VectorCoefficients>,
    general_midpoints: Vec<VectorCoefficients>,
    general_ends: Vec<VectorCoefficients>,
    general_vectors: Vec<VectorCoefficients>,
    general_values: Vec<f64>,
    general_near: Vec<u32>,
    general_stage_rows: Vec<Row>,
    general_stage_keys: Vec<u32>,
    general_stage_ends: Vec<usize>,
}

impl<const R: usize> ContinuousStore<R> {
    /// Room for `capacity` gridpoints (≥ 2), `m` general rows on `v` vectors per point and
    /// `stage_rows` of their stage rows (`4m` per stage at most, far fewer pruned:
    /// [`GeneralBuffers`]).
    pub fn new(capacity: usize, m: usize, v: usize, stage_rows: usize) -> Self {
        ContinuousStore {
            grid: Vec::new(),
            midpoints: Vec::new(),
            ends: Vec::new(),
            quarters: Vec::new(),
            stage_ratio: Vec::new(),
            k: Vec::new(),
            x: Vec::new(),
            u: Vec::new(),
            general_grid: Vec::new(),
            general_midpoints: Vec::new(),
            general_ends: Vec::new(),
            general_vectors: Vec::new(),
            general_values: Vec::new(),
            general_near: Vec::new(),
            general_stage_rows: Vec::new(),
            general_stage_keys: Vec::new(),
            general_stage_ends: Vec::new(),
        }
        .refit(capacity, m, v, stage_rows)
    }

    /// The buffers of a continuous solve's `sol`, for the next solve ([`Problem::solve_reusing`]):
    /// their memory stays mapped, so the next solve writes no fresh pages (a planner that
    /// retimes again and again, online, keeps its memory like this).
    pub fn reclaim(sol: Solution<R>) -> Self {
        ContinuousStore {
            grid: sol.grid,
            midpoints: sol.midpoints,
            ends: sol.ends,
            quarters: Vec::new(),
            stage_ratio: Vec::new(),
            k: sol.k,
            x: sol.x,
            u: sol.u,
            general_grid: sol.general_rows.grid,
            general_midpoints: sol.general_rows.mid,
            general_ends: sol.general_rows.end,
            general_vectors: Vec::new(),
            general_values: Vec::new(),
            general_near: Vec::new(),
            general_stage_rows: sol.general.rows,
            general_stage_keys: sol.general.keys,
            general_stage_ends: sol.general.ends,
        }
    }

    /// The stage rows these buffers have room for without allocating.
    fn stage_rows_room(&self) -> usize {
        self.general_stage_rows
            .capacity()
            .min(self.general_stage_keys.capacity())
    }

    /// The buffers resized for [`ContinuousStore::new`]'s `(capacity, m, v, stage_rows)` by
    /// [`fit`].
    fn refit(mut self, capacity: usize, m: usize, v: usize, stage_rows: usize) -> Self {
        let c = capacity.max(2);
        let gp = Gridpoint::new(0.0);
        let zero = VectorCoefficients::ZERO;
        fit(&mut self.general_grid, c * v, zero);
        fit(&mut self.general_midpoints, (c - 1) * v, zero);
        fit(&mut self.general_ends, (c - 1) * v, zero);
        fit(&mut self.general_vectors, v, zero);
        fit(&mut self.general_values, 5 * m, 0.0);
        fit(&mut self.general_near, m, 0);
        fit(&mut self.general_stage_rows, stage_rows, Row::ZERO);
        fit(&mut self.general_stage_keys, stage_rows, 0);
        fit(
            &mut self.general_stage_ends,
            if m > 0 { c - 1 } else { 0 },
            0,
        );
        fit(&mut self.grid, c, gp);
        fit(&mut self.midpoints, c - 1, gp);
        fit(&mut self.ends, c - 1, gp);
        fit(&mut self.quarters, c - 1, [gp; 2]);
        fit(&mut self.stage_ratio, c - 1, 0.0);
        fit(&mut self.k, c, Interval::ZERO);
        fit(&mut self.x, c, 0.0);
        fit(&mut self.u, c - 1, 0.0);
        self
    }

    /// The buffers, lent to the core.
    pub fn lend(&mut self) -> ContinuousBuffers<'_, R> {
        ContinuousBuffers {
            grid: &mut self.grid,
            midpoints: &mut self.midpoints,
            ends: &mut self.ends,
            quarters: &mut self.quarters,
            stage_ratio: &mut self.stage_ratio,
            k: &mut self.k,
            x: &mut self.x,
            u: &mut self.u,
            general: GeneralBuffers {
                grid: &mut self.general_grid,
                midpoints: &mut self.general_midpoints,
                ends: &mut self.general_ends,
                vectors: &mut self.general_vectors,
                values: &mut self.general_values,
                near: &mut self.general_near,
                stage_rows: &mut self.general_stage_rows,
                stage_keys: &mut self.general_stage_keys,
                stage_ends: &mut self.general_stage_ends,
            },
        }
    }

    /// The first `n` stages' grid, midpoints, sets and profile, with the profile in time.
    /// With the general rows (`polytopes`; none: empty) and their stage rows.
    fn into_solution(
        mut self,
        refinement: ContinuousSolution,
        mut timing: PhaseTimes,
        polytopes: &Polytopes<'_>,
        prune_limit: Option<&[f64]>,
    ) -> Result<Solution<R>, ToppError> {
        let t0 = std::time::Instant::now();
        let n = refinement.n_stages;
        self.grid.truncate(n + 1);
        self.midpoints.truncate(n);
        self.ends.truncate(n);
        self.k.truncate(n + 1);
        self.x.truncate(n + 1);
        self.u.truncate(n);
        let s: Vec<f64> = self.grid.iter().map(|g| g.s).collect();
        let (mut t, mut sd) = (vec![0.0; n + 1], vec![0.0; n + 1]);
        let duration = profile::gridpoint_times(&s, &self.x, &mut t, &mut sd)?;
        timing.extract = micros(t0, std::time::Instant::now());
        Ok(Solution {
            s,
            grid: self.grid,
            midpoints: self.midpoints,
            ends: self.ends,
            k: self.k,
            x: self.x,
            u: self.u,
            t,
            sd,
            duration,
            refinement: Some(refinement),
            timing,
            general: {
                let used = self.general_stage_ends.get(n.wrapping_sub(1)).copied();
                self.general_stage_rows.truncate(used.unwrap_or(0));
                self.general_stage_keys.truncate(used.unwrap_or(0));
                self.general_stage_ends.truncate(n);
                OwnedStages {
                    rows: self.general_stage_rows,
                    keys: self.general_stage_keys,
                    ends: self.general_stage_ends,
                }
            },
            general_rows: {
                let nv = polytopes.vectors();
                self.general_grid.truncate((n + 1) * nv);
                self.general_midpoints.truncate(n * nv);
                self.general_ends.truncate(n * nv);
                OwnedGeneralRows::new(
                    polytopes,
                    prune_limit,
                    self.general_grid,
                    self.general_midpoints,
                    self.general_ends,
                )
            },
        })
    }
}

/// `v` resized to `len` entries: in place while its memory holds them (only new entries are
/// written), else in fresh memory, what it holds dropped (a solve writes every entry before it
/// reads it: growing in place would copy megabytes of stage rows for nothing).
fn fit<T: Clone>(v: &mut Vec<T>, len: usize, fill: T) {
    if len > v.capacity() {
        *v = Vec::new();
    }
    v.resize(len, fill);
}

/// [`Problem::general_notches`] evaluates a row at a crossing only when its bound, from the
/// row interpolated between the stage's samples, is below this times the chord: the
/// interpolation is off by the row's curvature over half a stage (a few percent on a 100-stage
/// grid), far less than this.
const NOTCH_SCREEN: f64 = 1.5;

/// Gridpoints a continuous solve may grow to at first: the given grid and its breakpoints and
/// a quarter more (a split adds one gridpoint per stage that still exceeds a limit, and few
/// do; fresh buffers cost page faults, so they are not oversized); [`Problem::solve`] retries
/// with twice the room the core asks for when that is not enough.
fn first_capacity(gridpoints: usize, breakpoints: usize) -> usize {
    let n = gridpoints + breakpoints;
    n + n / 4 + 8
}

/// Stage rows of `m` general rows a continuous solve on `capacity` gridpoints has room for at
/// first: the most every stage can keep (`4m`) when that fits in [`STAGE_ROWS_BUDGET`] (a
/// retry redoes the whole solve), else a quarter of it: where there are that many rows,
/// pruning leaves out most (about 92 % of the thesis cup's 570 along an experiment path: 0.3 m
/// kept per stage). [`Problem::solve`] retries with a quarter more than the core asks for
/// when that is not enough.
fn first_stage_rows(capacity: usize, m: usize) -> usize {
    let all = capacity.saturating_sub(1) * 4 * m;
    if all * std::mem::size_of::<Row>() <= STAGE_ROWS_BUDGET {
        all
    } else {
        all / 4
    }
}

/// Bytes of stage rows [`first_stage_rows`] allows for room for every row.
const STAGE_ROWS_BUDGET: usize = 4 << 20;

impl<const D: usize, const R: usize> Problem<D, R> {
    /// Solve with the constraints held where `limits` says: [`Problem::solve`] or
    /// [`Problem::solve_at_gridpoints`].
    pub fn solve_with(&self, limits: LimitsAt) -> Result<Solution<R>, ToppError> {
        match limits {
            LimitsAt::Continuous => self.solve(),
            LimitsAt::Gridpoints => self.solve_at_gridpoints(),
        }
    }

    /// Solve with limits in continuous time (module doc): every constraint holds along the
    /// whole trajectory to `1 + CONTINUOUS_RATIO_EXCESS`; the grid may be refined.
    pub fn solve(&self) -> Result<Solution<R>, ToppError> {
        self.solve_on(&self.s, None)
    }

    /// [`Problem::solve`] in the memory of an earlier continuous solve, `previous` (of any
    /// problem; see [`ContinuousStore::reclaim`]).
    pub fn solve_reusing(&self, previous: Solution<R>) -> Result<Solution<R>, ToppError> {
        self.solve_on(&self.s, Some(ContinuousStore::reclaim(previous)))
    }

    /// [`Problem::solve_with`] for a table a tracking law follows: with general rows, the points
    /// where one of them bounds `x` alone inside a stage above the sets' upper ends
    /// ([`Problem::general_notches`]) join the grid and it is solved once more, so that the
    /// sets hold those bounds too (the profile holds them either way: the continuous check
    /// covers every row along it).
    pub fn solve_for_tracking(&self, limits: LimitsAt) -> Result<Solution<R>, ToppError> {
        let sol = self.solve_with(limits)?;
        let notches = self.general_notches(&sol);
        if notches.is_empty() {
            return Ok(sol);
        }
        let mut s = self.s.clone();
        s.extend(notches);
        s.sort_by(f64::total_cmp);
        s.dedup();
        // The report and the timing cover both solves; the second in the first's memory.
        let (first, first_refinement) = (sol.timing, sol.refinement);
        let mut again = match limits {
            LimitsAt::Continuous => self.solve_on(&s, Some(ContinuousStore::reclaim(sol)))?,
            LimitsAt::Gridpoints => Problem { s, ..self.clone() }.solve_at_gridpoints()?,
        };
        again.timing.setup += first.setup;
        again.timing.solve += first.solve + first.extract;
        if let (Some(r), Some(f)) = (&mut again.refinement, &first_refinement) {
            r.rounds += f.rounds;
        }
        Ok(again)
    }

    /// Where a general row stops depending on `u` inside a stage of `sol` and bounds `x` below
    /// the chord of the controllable sets' upper ends there. Row k, `a_k u + b_k x + c_k ≤ g_k`,
    /// has its `a_k` change sign between two of a stage's samples (its ends and midpoint) at
    /// `s*` (by linear interpolation); at `s*` (coefficients evaluated there) it is
    /// `x ≤ (g_k − c_k)/b_k` whatever `u` (a grasp facet the path's tangent runs along: the
    /// zero-inertia points of TOPP-RA's torque rows, for a task-space row). A controllable set
    /// only holds it at the gridpoints, and a tracking law that rides the sets' upper ends
    /// between them would find no admissible `u` at `s*`: a gridpoint there makes the sets
    /// hold it. Sorted, at most one per stage (the lowest bound's).
    pub fn general_notches(&self, sol: &Solution<R>) -> Vec<f64> {
        let g = &sol.general_rows;
        let polytopes = g.polytopes();
        let nv = polytopes.vectors();
        let (Some(task), n) = (&self.task, sol.n_stages()) else {
            return Vec::new();
        };
        if nv == 0 || g.grid.len() != (n + 1) * nv {
            return Vec::new();
        }
        let mut found = Vec::new();
        let mut at = vec![VectorCoefficients::ZERO; nv];
        for i in 0..n {
            let (s0, s1) = (sol.s[i], sol.s[i + 1]);
            let sm = 0.5 * (s0 + s1);
            let chord_at =
                |s: f64| sol.k[i].hi + (sol.k[i + 1].hi - sol.k[i].hi) * (s - s0) / (s1 - s0);
            let mut lowest: Option<(f64, f64)> = None;
            for (v, rows) in polytopes.blocks() {
                let (here, next) = (&g.grid[i * nv + v], &g.grid[(i + 1) * nv + v]);
                let samples = match g.mid.get(i * nv + v) {
                    Some(mid) => [(s0, here), (sm, mid), (s1, next)],
                    None => [(s0, here), (s1, next), (s1, next)],
                };
                let u_coefficients = samples.map(|(_, w)| &w.a);
                for (k, normal) in rows.clone().zip(&polytopes.normals[rows]) {
                    // The row's u coefficient first (one dot product per sample): most rows keep
                    // its sign along a stage, and only a row that changes it is formed whole.
                    let a = u_coefficients.map(|w| topp::general::dot(normal, w));
                    for j in 0..2 {
                        if a[j] * a[j + 1] >= 0.0 {
                            continue;
                        }
                        let ((sa, wa), (sb, wb)) = (samples[j], samples[j + 1]);
                        let (ca, cb) = (wa.row(normal), wb.row(normal));
                        let t = a[j] / (a[j] - a[j + 1]);
                        let s_star = sa + (sb - sa) * t;
                        // The bound by interpolating the row between the samples first: only one
                        // that comes near the chord is evaluated at s*.
                        let (b, c) = (ca.b + t * (cb.b - ca.b), ca.c + t * (cb.c - ca.c));
                        if b <= 0.0 || (g.limit[k] - c) / b > NOTCH_SCREEN * chord_at(s_star) {
                            continue;
                        }
                        task.fill_general(&self.path.eval(s_star), &mut at);
                        let c = at[v].row(normal);
                        if c.b <= 0.0 {
                            continue;
                        }
                        let x_bound = (g.limit[k] - c.c) / c.b;
                        let chord = chord_at(s_star);
                        if chord > x_bound && lowest.is_none_or(|(_, b)| x_bound < b) {
                            lowest = Some((s_star, x_bound));
                        }
                    }
                }
            }
            found.extend(lowest.map(|(s, _)| s));
        }
        found
    }

    /// [`Problem::solve`] on the grid `s` (before its refinement).
    fn solve_on(
        &self,
        s: &[f64],
        mut memory: Option<ContinuousStore<R>>,
    ) -> Result<Solution<R>, ToppError> {
        let bounds = self.row_bounds();
        let (m, nv) = (self.general_rows(), self.general_vectors());
        let mut capacity = first_capacity(s.len(), self.path.breakpoints().len());
        // In the memory of an earlier solve of these rows: at least the room it ended with (a
        // retry redoes the whole solve).
        let earlier = memory.as_ref().map_or(0, ContinuousStore::stage_rows_room);
        let mut stage_rows = first_stage_rows(capacity, m).max(earlier);
        loop {
            let mut store = match memory.take() {
                Some(store) => store.refit(capacity, m, nv, stage_rows),
                None => ContinuousStore::<R>::new(capacity, m, nv, stage_rows),
            };
            let mut timing = PhaseTimes::default();
            let refined = {
                let mut buf = store.lend();
                let t0 = std::time::Instant::now();
                let prepared = topp::prepare_grid(&self.rows(), s, &mut buf);
                let t1 = std::time::Instant::now();
                let refined = prepared.and_then(|p| self.refine(p, &bounds, &mut buf));
                timing.setup = micros(t0, t1);
                timing.solve = micros(t1, std::time::Instant::now());
                refined
            };
            match refined {
                Ok(sol) => {
                    let (polytopes, pruned) =
                        (self.general_polytopes(), self.general_prune_limits());
                    return store.into_solution(sol, timing, &polytopes, pruned);
                }
                Err(ToppError::RefinementCapacity { gridpoints, .. }) if gridpoints > capacity => {
                    capacity = 2 * gridpoints;
                    stage_rows = stage_rows.max(first_stage_rows(capacity, m));
                    memory = Some(store);
                }
                Err(ToppError::StageRowCapacity { rows, .. }) if rows > stage_rows => {
                    stage_rows = rows + rows / 4;
                    memory = Some(store);
                }
                Err(e) => return Err(e),
            }
        }
    }

    /// The refinement phase of [`Problem::solve`] on prepared buffers (timed apart by
    /// `toptrack solve`).
    pub fn refine(
        &self,
        prepared: PreparedGrid,
        bounds: &RowBounds<R>,
        buf: &mut ContinuousBuffers<'_, R>,
    ) -> Result<ContinuousSolution, ToppError> {
        topp::refine(
            &self.rows(),
            prepared,
            bounds,
            self.scheme,
            self.start,
            self.terminal,
            buf,
        )
    }

    /// Solve at the gridpoints only (the TOPP-RA of the thesis and of toppra): constraints
    /// hold at the gridpoints, not necessarily between them.
    pub fn solve_at_gridpoints(&self) -> Result<Solution<R>, ToppError> {
        let bounds = self.row_bounds();
        let mut buf = Buffers::new(self);
        let t0 = std::time::Instant::now();
        self.setup(&mut buf.grid);
        self.setup_general(&mut buf.general);
        let t1 = std::time::Instant::now();
        self.solve_into(&bounds, &mut buf)?;
        let t2 = std::time::Instant::now();
        let duration = self.extract_into(&mut buf)?;
        let timing = PhaseTimes {
            setup: micros(t0, t1),
            solve: micros(t1, t2),
            extract: micros(t2, std::time::Instant::now()),
        };
        Ok(Solution {
            s: self.s.clone(),
            grid: buf.grid,
            midpoints: Vec::new(),
            ends: Vec::new(),
            k: buf.k,
            x: buf.x,
            u: buf.u,
            t: buf.t,
            sd: buf.sd,
            duration,
            refinement: None,
            timing,
            general: {
                let (mut rows, mut keys) = (buf.general_stages, buf.general_keys);
                let used = buf.general_ends.last().copied().unwrap_or(0);
                rows.truncate(used);
                keys.truncate(used);
                OwnedStages {
                    rows,
                    keys,
                    ends: buf.general_ends,
                }
            },
            general_rows: OwnedGeneralRows::new(
                &self.general_polytopes(),
                self.general_prune_limits(),
                buf.general,
                Vec::new(),
                Vec::new(),
            ),
        })
    }

    /// The largest constraint ratio over the whole trajectory of `sol` and where: every
    /// stage (cut at the path's breakpoints) checked as the continuous solve checks it
    /// ([`toptrack_core::topp::continuous::stage_max_ratio`]: five samples per piece, a quartic
    /// through them where a row comes near its limit), every general row at all five (the
    /// solve's check leaves out those far from their limits,
    /// [`toptrack_core::topp::continuous::FAR_BAND`]). For any solution, also one found at the
    /// gridpoints only.
    pub fn max_ratio_continuous(&self, sol: &Solution<R>) -> (f64, f64) {
        use toptrack_core::topp::RowSource as _;
        let bounds = self.row_bounds();
        let rows = self.rows();
        let breaks = self.path.breakpoints();
        let (mut best, mut best_s) = (0.0_f64, sol.s.first().copied().unwrap_or(0.0));
        let mut pts = [Gridpoint::<R>::new(0.0); 5];
        let polytopes = self.general_polytopes();
        let m = polytopes.m();
        let mut general = vec![0.0; 5 * m];
        let mut vectors = vec![VectorCoefficients::ZERO; polytopes.vectors()];
        for i in 0..sol.n_stages() {
            let (s0, s1, x0, u) = (sol.s[i], sol.s[i + 1], sol.x[i], sol.u[i]);
            let mut cuts = vec![s0];
            cuts.extend(breaks.iter().copied().filter(|&b| b > s0 && b < s1));
            cuts.push(s1);
            for w in cuts.windows(2) {
                let (a, b) = (w[0], w[1]);
                for (j, p) in pts.iter_mut().enumerate() {
                    rows.fill(a + 0.25 * j as f64 * (b - a), p);
                }
                // The piece's end as the limit from inside it (a breakpoint of a C¹ path).
                rows.fill_left(b, &mut pts[4]);
                let (xa, xb) = (x0 + 2.0 * u * (a - s0), x0 + 2.0 * u * (b - s0));
                let samples = [&pts[0], &pts[1], &pts[2], &pts[3], &pts[4]];
                let (r, sigma) = topp::continuous::stage_max_ratio(&samples, &bounds, xa, xb, u);
                if r > best || r.is_nan() {
                    (best, best_s) = (r, a + sigma * (b - a));
                }
                if m > 0 {
                    for (j, out) in general.chunks_mut(m).enumerate() {
                        let at = a + 0.25 * j as f64 * (b - a);
                        let x = topp::continuous::stage_sample_x(xa, xb, j);
                        rows.fill_general(at, j == 4, &mut vectors);
                        polytopes.values_at(&vectors, u, x, out);
                    }
                    let v: Vec<&[f64]> = general.chunks(m).collect();
                    let samples = [v[0], v[1], v[2], v[3], v[4]];
                    let (r, sigma) =
                        topp::continuous::general_stage_max_ratio(&samples, polytopes.limit);
                    if r > best || r.is_nan() {
                        (best, best_s) = (r, a + sigma * (b - a));
                    }
                }
            }
        }
        (best, best_s)
    }

    /// Solve at the gridpoints into `buf` (after [`Problem::setup`] into `buf.grid`).
    pub fn solve_into(&self, bounds: &RowBounds<R>, buf: &mut Buffers<R>) -> Result<(), ToppError> {
        let mut instance = Instance::new(&buf.grid, bounds, self.scheme);
        let polytopes = self.general_polytopes();
        if polytopes.m() > 0 {
            let rows = GeneralRows {
                polytopes,
                grid: &buf.general,
                mid: &[],
                end: &[],
            };
            let prune = topp::general::Pruning {
                bounds,
                mid: &[],
                end: &[],
                limit: self.general_prune_limits(),
            };
            let stages = topp::general::build_stages(
                &buf.grid,
                &rows,
                self.scheme,
                Some(prune),
                &mut buf.general_stages,
                &mut buf.general_keys,
                &mut buf.general_ends,
            )?;
            instance = instance.with_general(stages);
        }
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
    pub fn extract_into(&self, buf: &mut Buffers<R>) -> Result<f64, ToppError> {
        profile::gridpoint_times(&self.s, &buf.x, &mut buf.t, &mut buf.sd)
    }

    /// Sampler of q, q̇, q̈ every `dt_s` over a solution.
    pub fn sampler<'a>(
        &'a self,
        sol: &'a Solution<R>,
        dt_s: f64,
    ) -> Result<Sampler<'a, D, HostPath<D>>, ToppError> {
        Sampler::new(&self.path, &sol.s, &sol.x, &sol.u, dt_s)
    }

    /// Largest constraint ratio at the gridpoints (every stage's rows at its `(u_i, x_i)`,
    /// and the velocity at the last gridpoint).
    pub fn max_ratio_at_gridpoints(&self, bounds: &RowBounds<R>, sol: &Solution<R>) -> f64 {
        let mut ratio: f64 = 0.0;
        for (i, w) in sol.grid.windows(2).enumerate() {
            let r = topp::constraints::stage_constraint_ratio(
                &w[0],
                &w[1],
                bounds,
                self.scheme,
                sol.u[i],
                sol.x[i],
            );
            ratio = ratio.max(r);
        }
        let polytopes = self.general_polytopes();
        if polytopes.m() > 0 {
            let rows = self.rows();
            let mut w = vec![VectorCoefficients::ZERO; polytopes.vectors()];
            for i in 0..sol.n_stages() {
                let (u, x) = (sol.u[i], sol.x[i]);
                rows.fill_general(sol.s[i], false, &mut w);
                ratio = ratio.max(polytopes.max_ratio_at(&w, u, x).0);
                if self.scheme == Scheme::Interpolation {
                    rows.fill_general(sol.s[i + 1], false, &mut w);
                    let y = sol.x[i + 1];
                    ratio = ratio.max(polytopes.max_ratio_at(&w, u, y).0);
                }
            }
        }
        if let (Some(gp), Some(&x)) = (sol.grid.last(), sol.x.last())
            && gp.x_max.is_finite()
            && gp.x_max > 0.0
        {
            ratio = ratio.max((x / gp.x_max).sqrt());
        }
        ratio
    }

    /// The joint torques of a sample (`None` without torque limits).
    pub fn torques(&self, q: &[f64; D], qd: &[f64; D], qdd: &[f64; D]) -> Option<[f64; D]> {
        self.model.as_ref().map(|m| m.inverse_dynamics(q, qd, qdd))
    }

    /// Largest |usage / limit| of every joint limit (velocity, acceleration, torque from the
    /// dynamics) and task-space limit (a frame's speed and acceleration norms) along the
    /// trajectory sampled every `dt_s`.
    pub fn max_ratio_sampled(&self, sol: &Solution<R>, dt_s: f64) -> Result<f64, ToppError> {
        let mut ratio: f64 = 0.0;
        let l = &self.limits;
        for smp in self.sampler(sol, dt_s)? {
            let tau = self.torques(&smp.q, &smp.qd, &smp.qdd);
            if let Some(task) = &self.task {
                ratio = ratio.max(task.ratio_at(&smp.q, &smp.qd, &smp.qdd));
            }
            for j in 0..self.dof {
                ratio = ratio.max(limit_ratio(smp.qd[j], l.velocity.lo[j], l.velocity.hi[j]));
                if let Some(a) = &l.acceleration {
                    ratio = ratio.max(limit_ratio(smp.qdd[j], a.lo[j], a.hi[j]));
                }
                if let (Some(t), Some(tau)) = (&l.torque, &tau) {
                    ratio = ratio.max(limit_ratio(tau[j], t.lo[j], t.hi[j]));
                }
            }
        }
        Ok(ratio)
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
