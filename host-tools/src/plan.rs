//! `toptrack plan`: plan a table (`.topt`) for a robot and a path — TOPP-RA controllable sets,
//! the time-optimal nominal profile and the robust controllable sets of thesis §6.3 — and
//! write it atomically.
//!
//! Pipeline: grid → torque coefficients at every gridpoint → nominal `K_i`
//! ([`topp::controllable_sets`]) → nominal profile ([`topp::forward_pass`]) → robust `K_i`
//! ([`robust_controllable_sets`], upper ends capped finite) → checks (robust ⊆ nominal,
//! `x* ∈ K`, start ∈ robust `K_0`) → [`table::write`] →
//! [`write_output`](crate::input::write_output) (atomic).
//!
//! Infeasibility is reported with the stage, its s, the joints whose limits bind there and
//! what to change ([`PlanError`]).

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result, anyhow, bail, ensure};
use serde::Serialize;
use toptrack_core::dynamics::{FrameRef, InverseDynamics, JointLimits, Robot};
use toptrack_core::grasp::{HeldObject, WrenchFacet};
use toptrack_core::hash::Sha256;
use toptrack_core::robust::{self, Perturbation, robust_controllable_sets, robust_one_step_set};
use toptrack_core::table::{self, Limits, TableData, TableView};
use toptrack_core::topp::{
    self, Instance, Interval, JointBounds, JointConstraints, RowBounds, Scheme, ToppError,
};

use crate::coverage::{Coverage, CoverageInputs};
use crate::grasp::GraspRows;
use crate::limits::{LimitOptions, check_position_limits, robot_constraints};
use crate::pathfile::PathFile;
use crate::problem::{LimitsAt, Problem, RefinementReport, Solution};
use crate::solve::SchemeArg;
use crate::table_summary::{TableSummary, resolve_model};
use crate::task_space::{BallPolytope, DEFAULT_BALL_ERROR, TaskSpace};
use crate::trajectory::{self, Profile};
use crate::urdf::UrdfChain;
use crate::with_dof_capacity;

/// Gravity of the thesis experiment (Denso VS-060 in Tokyo) \[m/s²\].
pub const THESIS_GRAVITY: f64 = 9.797930195020351;
/// Torque bounds of the thesis experiment, ±τ per joint \[N·m\].
pub const THESIS_TAU_MAX: [f64; 6] = [120.0, 280.0, 280.0, 120.0, 80.0, 80.0];
/// Gravity when a robot or path is given \[m/s²\].
pub const DEFAULT_GRAVITY: f64 = 9.81;
/// Width of the terminal set `K_N = [ṡ_end², ṡ_end² + w]` (thesis: `[0, 1e-8]`).
pub const TERMINAL_WIDTH: f64 = 1e-8;
pub use crate::limits::UNLIMITED_VELOCITY;
/// The fraction of each grasp facet's offset the robust sets hold back by default
/// (`--grasp-margin`).
pub const DEFAULT_GRASP_MARGIN: f64 = 0.05;
/// Upper end stored for a set that nothing bounds ([`robust::X_HUGE`]).
pub const X_CAP: f64 = robust::X_HUGE;

/// Arguments of `toptrack plan`.
#[derive(clap::Args, Debug, Clone)]
pub struct PlanArgs {
    /// Robot URDF (default: the built-in Denso VS-060). Torque (`effort`) and velocity limits
    /// come from it unless overridden.
    #[arg(long)]
    pub robot: Option<PathBuf>,
    /// Path file (TOML, see host-tools/paths/) (default: the built-in thesis path). With
    /// neither --robot nor --path: the thesis scenario (torques ±(120, 280, 280, 120, 80, 80)
    /// N·m, no velocity limits, g = 9.797930195020351).
    #[arg(long)]
    pub path: Option<PathBuf>,
    /// Number of stages N.
    #[arg(long = "N", allow_negative_numbers = true, default_value_t = 100)]
    pub n_stages: usize,
    /// Discretization scheme (interpolation: torques bounded between gridpoints too, and the
    /// scheme that reproduces the thesis experiment).
    #[arg(long, value_enum, default_value = "interpolation")]
    pub scheme: SchemeArg,
    /// Perturbation radius R of every torque row (thesis Eq. 6.16); with --error-radius or
    /// --payload-kg, the ball added to what they derive (0 for the derived bound alone).
    #[arg(long = "R", allow_negative_numbers = true, default_value_t = 0.5)]
    pub radius: f64,
    /// The robust sets cover a tracking error up to this norm \[rad\]: R of each torque row
    /// derived from it, the payload and --R (default 0 with --payload-kg).
    #[arg(long, allow_negative_numbers = true)]
    pub error_radius: Option<f64>,
    /// The robust sets cover an unknown payload at the flange up to this mass \[kg\]: R of each
    /// torque row derived from it, the error radius and --R (default 0 with --error-radius).
    #[arg(long, allow_negative_numbers = true)]
    pub payload_kg: Option<f64>,
    /// Proportional gain K_p \[1/s²\] (every joint).
    #[arg(long, allow_negative_numbers = true, default_value_t = 900.0)]
    pub kp: f64,
    /// Derivative gain K_d \[1/s\] (every joint).
    #[arg(long, allow_negative_numbers = true, default_value_t = 60.0)]
    pub kd: f64,
    /// Gravity magnitude along −z of the base \[m/s²\] (default 9.81; thesis scenario
    /// 9.797930195020351).
    #[arg(long, allow_negative_numbers = true)]
    pub gravity: Option<f64>,
    /// Symmetric torque limits, one per joint, comma separated \[N·m\] (overrides the URDF;
    /// at most its rated effort unless --allow-above-rated).
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    pub tau_max: Option<Vec<f64>>,
    /// Scale every torque limit down, in (0, 1].
    #[arg(long, allow_negative_numbers = true, default_value_t = 1.0)]
    pub tau_scale: f64,
    /// Symmetric velocity limits, one per joint, comma separated \[rad/s\] (at most the URDF's
    /// rated velocity unless --allow-above-rated).
    #[arg(
        long,
        value_delimiter = ',',
        allow_hyphen_values = true,
        conflicts_with = "no_velocity_limits"
    )]
    pub v_max: Option<Vec<f64>>,
    /// Scale every velocity limit down, in (0, 1].
    #[arg(long, allow_negative_numbers = true, default_value_t = 1.0)]
    pub vmax_scale: f64,
    /// Symmetric acceleration limits, one per joint, comma separated \[rad/s²\] (default:
    /// none), together with the torque and velocity limits.
    #[arg(long, value_delimiter = ',')]
    pub a_max: Option<Vec<f64>>,
    /// The trajectory exports.
    #[command(flatten)]
    pub export: crate::trajectory::ExportArgs,
    /// Plan without joint velocity limits (torque limits only, as in the thesis).
    #[arg(long)]
    pub no_velocity_limits: bool,
    /// Where the limits hold: `continuous` (along the whole trajectory, between gridpoints
    /// too; the grid may be refined) or `gridpoints` (the thesis's TOPP-RA: at the gridpoints
    /// only, on exactly --N stages).
    #[arg(long, value_enum, default_value = "continuous")]
    pub limits: LimitsAt,
    /// Accept --tau-max / --v-max values above the URDF's rated effort / velocity (refused
    /// otherwise: a plan beyond the robot's rating drives it beyond its rating).
    #[arg(long)]
    pub allow_above_rated: bool,
    /// A suction-cup grasp (TOML, host-tools/grasps/): the object's inertia joins the cup's
    /// link for the torques, the profile keeps the object's wrench inside the cup's polytope
    /// (thesis Ch. 4, between gridpoints too), and the table carries the grasp so the runner's
    /// TOPT law keeps it every tick.
    #[arg(long)]
    pub grasp: Option<PathBuf>,
    /// With --grasp: the guided approximation of the polytope with at most this many
    /// vertices (thesis §4.2.4; default: the exact polytope).
    #[arg(long = "grasp-vertices", requires = "grasp")]
    pub grasp_vertices: Option<usize>,
    /// With --grasp: the fraction of every facet's offset the robust sets hold back (the
    /// polytope shrunk about the origin by it), in [0, 0.5]: room for the tracking law to keep
    /// the exact grasp at the measured state every tick.
    #[arg(long = "grasp-margin", requires = "grasp", allow_negative_numbers = true,
          default_value_t = DEFAULT_GRASP_MARGIN)]
    pub grasp_margin: f64,
    /// Output table file (written atomically; untouched on error).
    #[arg(long, default_value = "table.topt")]
    pub out: PathBuf,
    /// Print the summary as JSON.
    #[arg(long)]
    pub json: bool,
}

/// Everything a plan needs besides the robot and the path.
#[derive(Debug, Clone)]
pub struct PlanOptions {
    /// Stages N.
    pub n_stages: usize,
    /// Scheme.
    pub scheme: Scheme,
    /// R.
    pub radius: f64,
    /// K_p.
    pub kp: f64,
    /// K_d.
    pub kd: f64,
    /// Gravity magnitude \[m/s²\].
    pub gravity: f64,
    /// Torque limit overrides (symmetric), per joint.
    pub tau_max: Option<Vec<f64>>,
    /// Torque scale.
    pub tau_scale: f64,
    /// Velocity limit overrides, per joint.
    pub v_max: Option<Vec<f64>>,
    /// Velocity scale.
    pub vmax_scale: f64,
    /// Acceleration limits (symmetric), per joint.
    pub a_max: Option<Vec<f64>>,
    /// No velocity limits.
    pub no_velocity_limits: bool,
    /// Where the limits hold.
    pub limits: LimitsAt,
    /// Derive the perturbation of each torque row from an error radius and a payload, with
    /// `radius` added on each bound ([`crate::coverage`]); `None`: `radius` as such.
    pub coverage: Option<CoverageInputs>,
    /// The grasp the profile keeps (the robot given to [`plan_robot`] then holds its object:
    /// [`GraspRows::robot_holding`]).
    pub grasp: Option<GraspRows>,
    /// The fraction of each grasp facet's offset the robust sets hold back.
    pub grasp_margin: f64,
}

impl PlanOptions {
    /// The thesis scenario's options (Chapter 6).
    pub fn thesis() -> Self {
        PlanOptions {
            n_stages: 100,
            scheme: Scheme::Interpolation,
            radius: 0.5,
            kp: 900.0,
            kd: 60.0,
            gravity: THESIS_GRAVITY,
            tau_max: Some(THESIS_TAU_MAX.to_vec()),
            tau_scale: 1.0,
            v_max: None,
            vmax_scale: 1.0,
            a_max: None,
            no_velocity_limits: true,
            limits: LimitsAt::Continuous,
            coverage: None,
            grasp: None,
            grasp_margin: DEFAULT_GRASP_MARGIN,
        }
    }

    /// The limits part.
    pub fn limits(&self) -> LimitOptions {
        LimitOptions {
            tau_max: self.tau_max.clone(),
            tau_scale: self.tau_scale,
            v_max: self.v_max.clone(),
            vmax_scale: self.vmax_scale,
            a_max: self.a_max.clone(),
            no_velocity_limits: self.no_velocity_limits,
        }
    }
}

/// All sections of a planned table, owned (what was written, for round-trip checks).
#[derive(Debug, Clone, PartialEq)]
pub struct PlannedData {
    /// Model hash.
    pub model_hash: [u8; 32],
    /// Inputs hash.
    pub inputs_hash: [u8; 32],
    /// Scheme.
    pub scheme: Scheme,
    /// Joints.
    pub dof: usize,
    /// Grid.
    pub grid: Vec<f64>,
    /// Path breakpoints.
    pub breakpoints: Vec<f64>,
    /// Path coefficients, flat.
    pub coefficients: Vec<f64>,
    /// Torque limits lo, hi.
    pub tau: (Vec<f64>, Vec<f64>),
    /// Velocity limits lo, hi.
    pub vel: (Vec<f64>, Vec<f64>),
    /// Acceleration limits lo, hi, if any.
    pub acc: Option<(Vec<f64>, Vec<f64>)>,
    /// K_p.
    pub kp: Vec<f64>,
    /// K_d.
    pub kd: Vec<f64>,
    /// R per joint.
    pub radius: Vec<f64>,
    /// Nominal x*.
    pub x: Vec<f64>,
    /// Nominal u*.
    pub u: Vec<f64>,
    /// Nominal K.
    pub k: Vec<Interval>,
    /// Robust K.
    pub robust_k: Vec<Interval>,
    /// Nominal duration \[s\].
    pub duration_s: f64,
    /// Gravity of the robot model \[m/s²\], base frame.
    pub gravity: [f64; 3],
    /// What the radii cover, when they were derived (`--error-radius`, `--payload-kg`).
    pub coverage: Option<Coverage>,
    /// Its per-row bounds `(a, b, c)` flat, as the table stores them (empty without).
    pub coverage_bounds: Vec<f64>,
    /// The grasp: the object's frame, the object and the polytope's facets.
    pub grasp: Option<(FrameRef, HeldObject, Vec<WrenchFacet>)>,
}

impl PlannedData {
    /// Borrowed for [`table::write`].
    pub fn table_data(&self) -> TableData<'_> {
        TableData {
            model_hash: self.model_hash,
            inputs_hash: self.inputs_hash,
            scheme: self.scheme,
            dof: self.dof,
            grid: &self.grid,
            breakpoints: &self.breakpoints,
            coefficients: &self.coefficients,
            torque_limits: Limits {
                lo: &self.tau.0,
                hi: &self.tau.1,
            },
            velocity_limits: Limits {
                lo: &self.vel.0,
                hi: &self.vel.1,
            },
            acceleration_limits: self.acc.as_ref().map(|(lo, hi)| Limits { lo, hi }),
            kp: &self.kp,
            kd: &self.kd,
            radius: &self.radius,
            x_nominal: &self.x,
            u_nominal: &self.u,
            k: &self.k,
            robust_k: Some(&self.robust_k),
            duration_s: Some(self.duration_s),
            coverage: self.coverage.as_ref().map(|c| table::Coverage {
                error_radius_rad: c.inputs.error_radius_rad,
                error_rate_radius_rad_s: c.error_rate_radius_rad_s,
                payload_kg: c.inputs.payload_kg,
                base_radius: c.inputs.base_radius,
                operating_point: c.operating_point,
                row_bounds: &self.coverage_bounds,
            }),
            gravity: self.gravity,
            grasp: self
                .grasp
                .as_ref()
                .map(|(frame, object, facets)| table::TableGrasp {
                    frame: *frame,
                    object,
                    facets,
                }),
        }
    }
}

/// Wall-clock time of each planning phase \[ms\].
#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct PlanTiming {
    /// Constraint coefficients at the gridpoints and stage midpoints.
    pub setup: f64,
    /// Nominal controllable sets and forward pass, every round of the refinement for limits
    /// between gridpoints with its check.
    pub nominal: f64,
    /// Robust controllable sets.
    pub robust: f64,
    /// Checks, encoding, parse-back.
    pub encode: f64,
}

/// A planned table.
#[derive(Debug, Clone)]
pub struct Plan {
    /// The file's bytes (validated).
    pub bytes: Vec<u8>,
    /// What was encoded.
    pub data: PlannedData,
    /// The summary (the same figures `toptrack inspect` prints).
    pub summary: TableSummary,
    /// Phase timings.
    pub timing: PlanTiming,
    /// The refinement for limits between gridpoints (`None` with [`LimitsAt::Gridpoints`]).
    pub refinement: Option<RefinementReport>,
}

/// Why a plan is infeasible: where, which limit binds, what to change.
#[derive(Debug, Clone, PartialEq)]
pub struct PlanError {
    /// "nominal" or "robust".
    pub stage_kind: &'static str,
    /// Gridpoint whose set became empty (or where the check failed).
    pub gridpoint: usize,
    /// Its s.
    pub s: f64,
    /// Joints whose limits bind there (0-based).
    pub binding_joints: Vec<usize>,
    /// The whole message.
    pub message: String,
}

impl std::fmt::Display for PlanError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.message)
    }
}

impl std::error::Error for PlanError {}

/// Model hash of a URDF chain under the gravity vector `gravity` \[m/s²\] (base frame), built
/// as `plan` builds it.
pub fn chain_model_hash(chain: &UrdfChain, gravity: [f64; 3]) -> Result<[u8; 32]> {
    let dof = chain.dof();
    with_dof_capacity!(dof, D => {
        if D != dof {
            bail!("robot has {dof} moving joints; at most 8 are supported");
        }
        let robot = chain.robot::<D>(gravity).map_err(|e| anyhow!("{e}"))?;
        Ok(robot.model_hash())
    }, else bail!("robot has {dof} moving joints; at most 8 are supported"))
}

/// Plan for a URDF chain along a path file (`robot_label` names the robot in messages and
/// in the summary).
pub fn plan_chain(
    chain: &UrdfChain,
    robot_label: &str,
    path_file: &PathFile,
    opts: &PlanOptions,
) -> Result<Plan> {
    let dof = chain.dof();
    ensure!(
        opts.gravity.is_finite(),
        "--gravity must be a finite number of m/s², is {}",
        opts.gravity
    );
    ensure!(
        dof <= 8,
        "robot {robot_label} has {dof} moving joints; at most 8 are supported"
    );
    with_dof_capacity!(dof, D, R => {
        let robot = chain
            .robot::<D>([0.0, 0.0, -opts.gravity])
            .map_err(|e| anyhow!("robot {robot_label}: {e}"))?;
        plan_robot::<D, R>(&robot, robot_label, &chain.joint_names, path_file, opts)
            .map(|planned| planned.plan)
    }, else unreachable!("dof ≤ 8 checked above"))
}

/// A plan with what it was computed from: the problem and its solution (for the trajectory
/// export, the exact robust sets of `simulate --exact`).
#[derive(Debug, Clone)]
pub struct Planned<const D: usize, const R: usize> {
    /// The table and its summary.
    pub plan: Plan,
    /// The problem (path, limits, the robot as the torque model).
    pub problem: Problem<D, R>,
    /// The nominal solution on the refined grid.
    pub solution: Solution<R>,
}

/// Plan for a core robot model (`D` = its dof, `R` ≥ the rows its limits need: `2D` holds
/// torques and accelerations) along a path file: the path must stay within the URDF's
/// position limits; the nominal profile and both kinds of sets hold the limits between
/// gridpoints too ([`Problem::solve`]). With [`PlanOptions::grasp`], `robot` is the bare
/// robot: it is made to hold the object here ([`GraspRows::robot_holding`]).
pub fn plan_robot<const D: usize, const R: usize>(
    robot: &Robot<D>,
    robot_label: &str,
    joint_names: &[String],
    path_file: &PathFile,
    opts: &PlanOptions,
) -> Result<Planned<D, R>> {
    let dof = D;
    // With a grasp the robot holds its object (the torques, the tracking law, the model hash).
    let held;
    let robot = match &opts.grasp {
        Some(g) => {
            held = g.robot_holding(robot)?;
            &held
        }
        None => robot,
    };
    ensure!(
        path_file.dof() == dof,
        "the path has {} joints but robot {robot_label} has {dof}: give one waypoint value per \
         robot joint",
        path_file.dof()
    );
    ensure!(
        opts.n_stages >= 1 && opts.n_stages <= table::MAX_STAGES,
        "--N must be in 1 ..= {}",
        table::MAX_STAGES
    );
    ensure!(
        opts.radius.is_finite() && opts.radius >= 0.0,
        "--R must be finite and ≥ 0"
    );
    ensure!(
        opts.kp.is_finite() && opts.kp > 0.0 && opts.kd.is_finite() && opts.kd > 0.0,
        "--kp and --kd must be finite and > 0"
    );

    // Limits, path and grid.
    let urdf = robot.limits();
    let limits = robot_constraints(&urdf, &opts.limits())?;
    let problem = Problem::<D, R>::for_robot(
        robot.clone(),
        dof,
        path_file,
        opts.n_stages,
        opts.scheme,
        limits,
    )?;
    check_position_limits(&problem.path, &urdf, joint_names, robot_label)?;
    let problem = match &opts.grasp {
        Some(g) => problem.with_task_space(
            TaskSpace::new(
                robot.clone(),
                Vec::new(),
                Vec::new(),
                BallPolytope::with_error(DEFAULT_BALL_ERROR)?,
                Some(g.clone()),
            )
            // The robust sets' margin rows are then the nominal solve's, shifted.
            .pruned_for_scale(1.0 - opts.grasp_margin),
        )?,
        None => problem,
    };
    let bounds = problem.row_bounds();
    let m = path_file.motion;
    let start = Interval::point(m.sd_start * m.sd_start);
    let x_end = m.sd_end * m.sd_end;
    let terminal = Interval::new(x_end, x_end + TERMINAL_WIDTH);
    let problem = Problem {
        terminal,
        ..problem
    };
    let breakpoints = problem.path.breakpoints().to_vec();
    let coefficients: Vec<f64> = problem
        .path
        .coefficients()
        .as_flattened()
        .as_flattened()
        .to_vec();
    let kp = vec![opts.kp; dof];
    let kd = vec![opts.kd; dof];
    let tau = limits.torque.unwrap_or(JointBounds::FREE);
    if opts.coverage.is_some() && limits.torque.is_none() {
        return Err(crate::input::bad(
            "--error-radius and --payload-kg bound the perturbation of the torque rows, and this \
             plan has no torque limits: give the robot's torque limits, or drop both",
        ));
    }
    let acc = limits.acceleration;
    let inputs_hash = {
        let mut h = Sha256::new();
        h.update(b"toptrack-plan-inputs/4");
        h.update_u32(dof as u32);
        h.update_u32(opts.n_stages as u32);
        h.update_u32(match opts.scheme {
            Scheme::Collocation => 0,
            Scheme::Interpolation => 1,
        });
        for v in [&problem.s, &breakpoints, &coefficients] {
            h.update_u64(v.len() as u64);
            h.update_f64s(v);
        }
        for v in [tau.lo, tau.hi, limits.velocity.lo, limits.velocity.hi] {
            h.update_f64s(&v);
        }
        match &acc {
            Some(a) => {
                h.update_u32(1);
                h.update_f64s(&a.lo);
                h.update_f64s(&a.hi);
            }
            None => h.update_u32(0),
        }
        h.update_f64s(&kp);
        h.update_f64s(&kd);
        match opts.coverage {
            Some(c) => {
                h.update_u32(1);
                h.update_f64s(&[c.error_radius_rad, c.payload_kg, c.base_radius]);
            }
            None => {
                h.update_u32(0);
                h.update_f64s(&[opts.radius]);
            }
        }
        h.update_f64s(&[start.lo, start.hi, terminal.lo, terminal.hi]);
        match &opts.grasp {
            Some(g) => {
                h.update_u32(1);
                h.update_u32(g.frame.link as u32);
                let o = &g.object;
                h.update_f64s(&g.frame.offset.0);
                h.update_f64s(&[o.mass, opts.grasp_margin]);
                h.update_f64s(&o.com_in_cup);
                h.update_f64s(o.inertia.as_flattened());
                h.update_u64(g.facets.len() as u64);
                for f in &g.facets {
                    h.update_f64s(&f.normal);
                    h.update_f64s(&[f.offset]);
                }
            }
            None => h.update_u32(0),
        }
        h.finish()
    };

    // Nominal sets and profile, limits between gridpoints included (the setup is inside: the
    // coefficients at the gridpoints and midpoints, then each round).
    let mut solution = match problem.solve_for_tracking(opts.limits) {
        Ok(sol) => sol,
        Err(e) => return Err(diagnose_topp(&problem, e, opts).into()),
    };
    let refinement = solution
        .refinement
        .map(|r| RefinementReport::new(opts.n_stages, &r));
    let t1 = Instant::now();
    let n = solution.n_stages();

    // Robust sets (thesis Eq. 6.18–6.20): R on every torque row (given, or derived from the
    // error radius and the payload), none on the acceleration rows, on the refined grid with
    // its midpoints.
    let coverage = match opts.coverage {
        Some(c) => Some(derive_coverage(robot, &problem, &solution, opts, c)?),
        None => None,
    };
    let (pert, radius) = match &coverage {
        Some(c) => {
            let pert = c.perturbation::<R>();
            let radius = pert.radius[..dof].to_vec();
            (pert, radius)
        }
        None => (
            torque_perturbation::<D, R>(&limits, opts.radius),
            vec![opts.radius; dof],
        ),
    };
    let mut rk = vec![Interval::ZERO; n + 1];
    {
        // The grasp rows (the only general rows a plan has) with their margin.
        let held_back =
            solution.general_stages_scaled(opts.scheme, &bounds, 1.0 - opts.grasp_margin)?;
        let mut instance = solution.instance(&bounds, opts.scheme);
        if let Some(general) = held_back.as_ref().and_then(|g| g.view()) {
            instance = instance.with_general(general);
        }
        if let Err(e) = robust_controllable_sets(&instance, &pert, terminal, &mut rk) {
            return Err(diagnose_robust(&instance, &rk, e, &limits, terminal, opts, &pert).into());
        }
    }
    let t2 = Instant::now();

    // Cap, check robust ⊆ nominal, x* ∈ K, start ∈ robust K_0.
    let k = &mut solution.k;
    let s = &solution.s;
    for set in k.iter_mut().chain(rk.iter_mut()) {
        set.hi = set.hi.min(X_CAP);
        set.lo = set.lo.max(0.0);
    }
    for i in 0..=n {
        let (kn, kr) = (k[i], rk[i]);
        let slack = topp::X_TOL * (1.0 + kn.hi.abs());
        ensure!(
            kr.lo >= kn.lo - slack && kr.hi <= kn.hi + slack,
            "internal check failed: robust K_{i} = [{:e}, {:e}] is not inside nominal K_{i} = \
             [{:e}, {:e}] at s = {}",
            kr.lo,
            kr.hi,
            kn.lo,
            kn.hi,
            s[i]
        );
        // Remove the rounding: robust sets stored exactly inside the nominal ones.
        rk[i] = Interval::new(kr.lo.max(kn.lo), kr.hi.min(kn.hi).max(kr.lo.max(kn.lo)));
        ensure!(
            kn.contains(solution.x[i]),
            "internal check failed: nominal x*_{i} = {:e} is outside K_{i} at s = {}",
            solution.x[i],
            s[i]
        );
    }
    if !rk[0].contains(start.hi) {
        let msg = format!(
            "infeasible (robust, gridpoint 0, s = {}): the start ṡ_0² = {:e} is outside the \
             robust controllable set K_0 = [{:e}, {:e}] for {}: the tracker could not start \
             robustly. Lower {}, change [motion] sd_start, or raise the torque limits",
            s[0],
            start.hi,
            rk[0].lo,
            rk[0].hi,
            match opts.coverage {
                Some(c) => format!(
                    "the perturbation of --error-radius {} rad, --payload-kg {} kg and --R {}",
                    c.error_radius_rad, c.payload_kg, c.base_radius
                ),
                None => format!("R = {}", opts.radius),
            },
            if opts.coverage.is_some() {
                "--error-radius / --payload-kg / --R"
            } else {
                "--R"
            }
        );
        return Err(PlanError {
            stage_kind: "robust",
            gridpoint: 0,
            s: s[0],
            binding_joints: vec![],
            message: msg,
        }
        .into());
    }

    let data = PlannedData {
        model_hash: robot.model_hash(),
        inputs_hash,
        scheme: opts.scheme,
        dof,
        grid: solution.s.clone(),
        breakpoints,
        coefficients,
        tau: (tau.lo.to_vec(), tau.hi.to_vec()),
        vel: (
            limits
                .velocity
                .lo
                .map(|v| v.max(-UNLIMITED_VELOCITY))
                .to_vec(),
            limits
                .velocity
                .hi
                .map(|v| v.min(UNLIMITED_VELOCITY))
                .to_vec(),
        ),
        acc: acc.map(|a| (a.lo.to_vec(), a.hi.to_vec())),
        kp,
        kd,
        radius,
        x: solution.x.clone(),
        u: solution.u.clone(),
        k: solution.k.clone(),
        robust_k: rk,
        duration_s: solution.duration,
        gravity: robot.gravity_vector(),
        coverage_bounds: coverage
            .iter()
            .flat_map(|c| c.total.iter().flat_map(|r| [r.a, r.b, r.c]))
            .collect(),
        coverage,
        grasp: opts
            .grasp
            .as_ref()
            .map(|g| (g.frame, g.object, g.facets.clone())),
    };
    let bytes = encode(&data)?;
    let t3 = Instant::now();
    let view = TableView::parse(&bytes).context("the planned table does not parse back")?;
    let model = resolve_model::<D>(robot, robot_label, joint_names);
    let summary = TableSummary::from_view(&view, Some(&model))?;
    let ms = |a: Instant, b: Instant| (b - a).as_secs_f64() * 1e3;
    let plan = Plan {
        bytes,
        data,
        summary,
        timing: PlanTiming {
            setup: solution.timing.setup * 1e-3,
            nominal: (solution.timing.solve + solution.timing.extract) * 1e-3,
            robust: ms(t1, t2),
            encode: ms(t2, t3),
        },
        refinement,
    };
    Ok(Planned {
        plan,
        problem,
        solution,
    })
}

/// The perturbation bounds of the torque rows for `inputs` along the planned path
/// ([`crate::coverage::derive`]): at every gridpoint and stage midpoint of the (refined) grid,
/// with the path velocity bounded by the nominal controllable sets (at a midpoint, the larger
/// of its stage's two ends), the ellipsoids tight at the nominal profile's root-mean-square
/// `|u*|` and `x*`.
fn derive_coverage<const D: usize, const R: usize>(
    robot: &Robot<D>,
    problem: &Problem<D, R>,
    solution: &Solution<R>,
    opts: &PlanOptions,
    inputs: CoverageInputs,
) -> Result<Coverage> {
    let (s, k) = (&solution.s, &solution.k);
    let mut at = Vec::with_capacity(2 * s.len());
    let mut x_hi = Vec::with_capacity(2 * s.len());
    for i in 0..s.len() {
        at.push(s[i]);
        x_hi.push(k[i].hi);
        if i + 1 < s.len() {
            at.push(0.5 * (s[i] + s[i + 1]));
            x_hi.push(k[i].hi.max(k[i + 1].hi));
        }
    }
    if let Some(i) = x_hi.iter().position(|x| !(x.is_finite() && *x < X_CAP)) {
        return Err(crate::input::bad(format!(
            "--error-radius / --payload-kg: the path velocity is unbounded at s = {} (no limit \
             bounds ṡ there), so no perturbation bound holds: give velocity limits (--v-max)",
            at[i]
        )));
    }
    let samples = crate::coverage::Samples {
        path: &problem.path,
        s: &at,
        x_hi: &x_hi,
        operating_point: (rms(&solution.u), rms(&solution.x)),
    };
    crate::coverage::derive(robot, samples, &[opts.kp; D], &[opts.kd; D], inputs)
}

/// Root mean square of `v` (0 when empty).
fn rms(v: &[f64]) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    (v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64).sqrt()
}

/// The perturbation of the robust sets: radius `radius` on the torque rows (the first `D`
/// rows of [`JointConstraints`]), none on the others (the rows of a kinematic limit do not
/// depend on the dynamics model).
pub fn torque_perturbation<const D: usize, const R: usize>(
    limits: &JointConstraints<D>,
    radius: f64,
) -> Perturbation<R> {
    let mut r = [0.0; R];
    if limits.torque.is_some() {
        r.iter_mut().take(D).for_each(|v| *v = radius);
    }
    Perturbation::per_row(r)
}

/// Encode planned data into table bytes.
pub fn encode(data: &PlannedData) -> Result<Vec<u8>> {
    let td = data.table_data();
    let len = table::encoded_len(&td).map_err(|e| anyhow!("table: {e}"))?;
    let mut bytes = vec![0u8; len];
    table::write(&td, &mut bytes).map_err(|e| anyhow!("table: {e}"))?;
    Ok(bytes)
}

/// The joints whose limits make the one-step set of stage `i` into `target` empty: those
/// whose rows (torque and acceleration), when freed alone, make it non-empty. `p` is the
/// perturbation (NONE for the nominal sets).
fn binding_joints<const D: usize, const R: usize>(
    instance: &Instance<'_, R>,
    limits: &JointConstraints<D>,
    i: usize,
    p: &Perturbation<R>,
    target: Interval,
) -> Vec<usize> {
    let (Some(here), Some(next)) = (instance.grid.get(i), instance.grid.get(i + 1)) else {
        return vec![];
    };
    let interior = instance.stage_points(i);
    let rows_of = |j: usize| {
        let torque = limits.torque.is_some().then_some(j);
        let acc = limits
            .acceleration
            .is_some()
            .then_some(limits.acceleration_row() + j);
        [torque, acc].into_iter().flatten()
    };
    (0..D)
        .filter(|&j| {
            let mut b: RowBounds<R> = *instance.bounds;
            for k in rows_of(j) {
                b.lo[k] = f64::NEG_INFINITY;
                b.hi[k] = f64::INFINITY;
            }
            robust_one_step_set(here, next, interior, &b, instance.scheme, p, target).is_some()
        })
        .collect()
}

/// Joints whose static (gravity) torque alone exceeds the limit at gridpoint i.
fn static_overload<const D: usize, const R: usize>(
    instance: &Instance<'_, R>,
    limits: &JointConstraints<D>,
    i: usize,
) -> Vec<(usize, f64, f64)> {
    let (Some(gp), Some(_)) = (instance.grid.get(i), limits.torque) else {
        return vec![];
    };
    (0..D)
        .filter_map(|j| {
            let c = gp.c[j];
            let (lo, hi) = (instance.bounds.lo[j], instance.bounds.hi[j]);
            (c > hi || c < lo).then_some((j, c, if c > hi { hi } else { lo }))
        })
        .collect()
}

fn joints_text(js: &[usize]) -> String {
    let names: Vec<String> = js.iter().map(|j| format!("joint {j}")).collect();
    names.join(", ")
}

fn advice<const D: usize>(
    binding: &[usize],
    limits: &JointConstraints<D>,
    opts: &PlanOptions,
) -> String {
    let mut tips = Vec::new();
    if let (false, Some(t)) = (binding.is_empty(), &limits.torque) {
        let list: Vec<String> = binding
            .iter()
            .map(|&j| format!("joint {j} (±{} N·m)", t.hi[j]))
            .collect();
        tips.push(format!(
            "raise the torque limit of {} (--tau-max / --tau-scale)",
            list.join(", ")
        ));
    }
    tips.push("slow or reshape the path near there".to_string());
    tips.push(format!("refine the grid (--N {})", opts.n_stages * 2));
    tips.join(", or ")
}

/// Why the nominal solve failed. Infeasibility is diagnosed on the given grid at its
/// gridpoints (the stage, its s, the binding joints); where that grid is feasible and only the
/// limits between gridpoints are not, the message says so.
fn diagnose_topp<const D: usize, const R: usize>(
    problem: &Problem<D, R>,
    e: ToppError,
    opts: &PlanOptions,
) -> PlanError {
    let bounds = problem.row_bounds();
    let mut grid = problem.grid_buffer();
    problem.setup(&mut grid);
    let instance = Instance::new(&grid, &bounds, problem.scheme);
    let n = instance.n_stages();
    let mut k = vec![Interval::ZERO; n + 1];
    let s_of = |i: usize| instance.grid.get(i).map_or(f64::NAN, |g| g.s);
    let terminal = problem.terminal;
    let plain = topp::controllable_sets(&instance, terminal, &mut k);
    match plain {
        Err(ToppError::ControllableSetEmpty { gridpoint: i }) if i < n => {
            let target = k.get(i + 1).copied().unwrap_or(terminal);
            let binding =
                binding_joints(&instance, &problem.limits, i, &Perturbation::NONE, target);
            let overload = static_overload(&instance, &problem.limits, i);
            let mut msg = format!(
                "infeasible (nominal TOPP-RA, backward pass): controllable set K_{i} is empty at \
                 s = {:.6} (stage {i}, s ∈ [{:.6}, {:.6}], of {n}): no admissible path velocity \
                 there reaches the end",
                s_of(i),
                s_of(i),
                s_of(i + 1)
            );
            for (j, c, lim) in &overload {
                msg.push_str(&format!(
                    "; joint {j} needs {c:.3} N·m just to hold the path still there, beyond \
                     its limit {lim:.3} N·m"
                ));
            }
            if !binding.is_empty() {
                msg.push_str(&format!(
                    "; binding: the limits of {} (freeing them alone makes the stage feasible)",
                    joints_text(&binding)
                ));
            }
            let mut all = binding.clone();
            for (j, _, _) in &overload {
                if !all.contains(j) {
                    all.push(*j);
                }
            }
            msg.push_str(&format!(
                ". To fix: {}",
                advice(&all, &problem.limits, opts)
            ));
            PlanError {
                stage_kind: "nominal",
                gridpoint: i,
                s: s_of(i),
                binding_joints: all,
                message: msg,
            }
        }
        Err(ToppError::ControllableSetEmpty { gridpoint }) => PlanError {
            stage_kind: "nominal",
            gridpoint,
            s: s_of(gridpoint),
            binding_joints: vec![],
            message: format!(
                "infeasible (nominal TOPP-RA): the terminal set [{:e}, {:e}] at s = {} is \
                 outside the velocity bound there: lower [motion] sd_end or raise the velocity \
                 limits",
                terminal.lo,
                terminal.hi,
                s_of(gridpoint)
            ),
        },
        Err(other) => PlanError {
            stage_kind: "nominal",
            gridpoint: 0,
            s: s_of(0),
            binding_joints: vec![],
            message: format!("infeasible (nominal TOPP-RA) at s = {}: {other}", s_of(0)),
        },
        Ok(()) => PlanError {
            stage_kind: "nominal",
            gridpoint: 0,
            s: s_of(0),
            binding_joints: vec![],
            message: format!(
                "infeasible with the limits held between gridpoints: {e}. The grid's \
                 gridpoints alone are feasible; to fix: {}",
                advice(&[], &problem.limits, opts)
            ),
        },
    }
}

fn diagnose_robust<const D: usize, const R: usize>(
    instance: &Instance<'_, R>,
    rk: &[Interval],
    e: robust::RobustError,
    limits: &JointConstraints<D>,
    terminal: Interval,
    opts: &PlanOptions,
    pert: &Perturbation<R>,
) -> PlanError {
    let n = instance.n_stages();
    let s_of = |i: usize| instance.grid.get(i).map_or(f64::NAN, |g| g.s);
    let robust::RobustError::SetEmpty { gridpoint: i } = e else {
        return PlanError {
            stage_kind: "robust",
            gridpoint: 0,
            s: s_of(0),
            binding_joints: vec![],
            message: format!("robust controllable sets: {e}"),
        };
    };
    let target = if i < n {
        rk.get(i + 1).copied().unwrap_or(terminal)
    } else {
        terminal
    };
    let mut binding = if i < n {
        binding_joints(instance, limits, i, pert, target)
    } else {
        vec![]
    };
    // Joints that cannot even hold still robustly there: |g_j| plus the robust term at u = 0,
    // x = 0 (R_j w_1, with ‖W (0, 0, 1)‖ = w_1) beyond the limit.
    if binding.is_empty()
        && limits.torque.is_some()
        && let Some(gp) = instance.grid.get(i)
    {
        binding = (0..D)
            .filter(|&j| {
                let hold = pert.radius[j] * pert.weight_of(j)[2];
                gp.c[j] + hold > instance.bounds.hi[j] || gp.c[j] - hold < instance.bounds.lo[j]
            })
            .collect();
    }
    // The largest share of the perturbation (to 2 digits) for which the robust sets exist,
    // by bisection on a scale of every radius.
    let scaled = |k: f64| Perturbation {
        radius: pert.radius.map(|r| k * r),
        weight: pert.weight,
    };
    let feasible = |k: f64| {
        let mut buf = vec![Interval::ZERO; n + 1];
        robust_controllable_sets(instance, &scaled(k), terminal, &mut buf).is_ok()
    };
    let (mut lo, mut hi) = (0.0, 1.0);
    let share = if feasible(0.0) {
        for _ in 0..14 {
            let mid = 0.5 * (lo + hi);
            if feasible(mid) {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        Some(lo)
    } else {
        None
    };
    let covers = match opts.coverage {
        Some(c) => format!(
            "the perturbation of --error-radius {} rad, --payload-kg {} kg and --R {}",
            c.error_radius_rad, c.payload_kg, c.base_radius
        ),
        None => format!("R = {}", opts.radius),
    };
    let mut msg = format!(
        "infeasible (robust controllable sets, {covers}): robust K_{i} is empty at s = {:.6} \
         (stage {i} of {n}; the nominal sets exist): no path velocity there reaches the end \
         under every perturbation",
        s_of(i)
    );
    if !binding.is_empty() {
        msg.push_str(&format!(
            "; binding: the torque limit of {} (freeing it alone makes the stage robust \
             feasible, or |g| plus the perturbation exceeds it there)",
            joints_text(&binding)
        ));
    }
    msg.push_str(". To fix: ");
    match (share, opts.coverage) {
        (Some(k), None) => msg.push_str(&format!(
            "lower --R to at most ≈ {:.3} (the largest radius for which the robust sets \
             exist), or ",
            k * opts.radius
        )),
        (Some(k), Some(_)) => msg.push_str(&format!(
            "cover less: the robust sets exist for ≈ {:.0} % of this perturbation (its main \
             term grows linearly with --error-radius, --payload-kg and --R), or ",
            100.0 * k
        )),
        (None, _) => {}
    }
    msg.push_str(&advice(&binding, limits, opts));
    PlanError {
        stage_kind: "robust",
        gridpoint: i,
        s: s_of(i),
        binding_joints: binding,
        message: msg,
    }
}

/// The coverage of `--error-radius` and `--payload-kg` on top of `--R` (`None` when neither
/// is given: the bare `--R`).
pub fn coverage_inputs(
    error_radius: Option<f64>,
    payload_kg: Option<f64>,
    radius: f64,
) -> Option<CoverageInputs> {
    (error_radius.is_some() || payload_kg.is_some()).then(|| CoverageInputs {
        error_radius_rad: error_radius.unwrap_or(0.0),
        payload_kg: payload_kg.unwrap_or(0.0),
        base_radius: radius,
    })
}

/// Every argument of `toptrack plan` in its range, before anything is planned or written (bad
/// input, exit 2): N, R, the gains, the gravity, the scales (which only scale down), the
/// per-joint limits (one per robot joint, positive, at most the URDF's rating unless
/// `--allow-above-rated`), flags that cannot apply, and the output file.
pub fn check_args(args: &PlanArgs, chain: &UrdfChain, path_file: &PathFile) -> Result<()> {
    use crate::input::{self, ensure_input};
    input::check_n_stages("--N", args.n_stages)?;
    input::check_radius(args.radius)?;
    if let Some(c) = coverage_inputs(args.error_radius, args.payload_kg, args.radius) {
        c.validate()?;
    }
    input::check_gains(args.kp, args.kd)?;
    if let Some(g) = args.gravity {
        input::check_gravity(g)?;
    }
    input::check_scale("--tau-scale", args.tau_scale)?;
    ensure_input!(
        (0.0..=0.5).contains(&args.grasp_margin),
        "--grasp-margin = {} is outside [0, 0.5] (the fraction of each grasp facet's offset \
         the robust sets hold back)",
        input::num(args.grasp_margin)
    );
    input::check_scale("--vmax-scale", args.vmax_scale)?;
    let dof = chain.dof();
    input::in_range("the robot's moving joints", dof, 1..=8)?;
    ensure_input!(
        path_file.dof() == dof,
        "the path has {} joints but the robot has {dof}: give one waypoint value per robot joint",
        path_file.dof()
    );
    let thesis = args.robot.is_none() && args.path.is_none();
    input::refuse_flag(
        "--vmax-scale",
        args.vmax_scale != 1.0 && (args.no_velocity_limits || (thesis && args.v_max.is_none())),
        "this plan has no velocity limits to scale (--no-velocity-limits, or the thesis \
         scenario, which plans with torque limits only): give --v-max, or drop --vmax-scale",
    )?;
    let rated = |j: usize| chain.segments[j].limits;
    for (flag, given, unit, rating) in [
        (
            "--tau-max",
            &args.tau_max,
            "N·m",
            (|l: JointLimits| l.effort) as fn(_) -> f64,
        ),
        ("--v-max", &args.v_max, "rad/s", |l: JointLimits| l.velocity),
    ] {
        let Some(v) = given else { continue };
        input::check_joint_list(
            flag,
            v,
            dof,
            |x| x > 0.0,
            "(0, ∞): a positive, finite limit",
        )?;
        if args.allow_above_rated {
            continue;
        }
        if let Some(j) = (0..dof).find(|&j| v[j] > rating(rated(j))) {
            return Err(input::bad(format!(
                "{flag}: joint {j} ({}): {} {unit} is above the URDF's rated {} {unit}; plan \
                 within the rating, or pass --allow-above-rated if the drive really allows it",
                chain.joint_names[j],
                input::num(v[j]),
                input::num(rating(rated(j)))
            )));
        }
    }
    let mut inputs: Vec<&std::path::Path> = Vec::new();
    inputs.extend(args.robot.as_deref());
    inputs.extend(args.path.as_deref());
    inputs.extend(args.grasp.as_deref());
    input::check_output(&args.out, &input::named_output("table", &inputs))?;
    Ok(())
}

/// The robot chain, its label, the path file and the options of `toptrack plan` arguments,
/// checked by [`check_args`].
pub fn resolve_inputs(args: &PlanArgs) -> Result<(UrdfChain, String, PathFile, PlanOptions)> {
    let thesis = args.robot.is_none() && args.path.is_none();
    let (chain, label) = crate::input::load_robot(args.robot.as_deref())?;
    let path_file = match &args.path {
        Some(p) => PathFile::load(p)?,
        None => PathFile::parse(crate::defaults::PATH_TOML)?,
    };
    check_args(args, &chain, &path_file)?;
    let mut opts = if thesis {
        PlanOptions::thesis()
    } else {
        PlanOptions {
            gravity: DEFAULT_GRAVITY,
            tau_max: None,
            no_velocity_limits: false,
            ..PlanOptions::thesis()
        }
    };
    opts.n_stages = args.n_stages;
    opts.scheme = args.scheme.into();
    opts.radius = args.radius;
    opts.coverage = coverage_inputs(args.error_radius, args.payload_kg, args.radius);
    opts.kp = args.kp;
    opts.kd = args.kd;
    if let Some(g) = args.gravity {
        opts.gravity = g;
    }
    if args.tau_max.is_some() {
        opts.tau_max = args.tau_max.clone();
    }
    opts.tau_scale = args.tau_scale;
    if args.v_max.is_some() {
        opts.v_max = args.v_max.clone();
        opts.no_velocity_limits = false;
    }
    opts.vmax_scale = args.vmax_scale;
    if args.a_max.is_some() {
        opts.a_max = args.a_max.clone();
    }
    opts.no_velocity_limits |= args.no_velocity_limits;
    opts.limits = args.limits;
    opts.grasp_margin = args.grasp_margin;
    if let Some(file) = &args.grasp {
        let gravity = [0.0, 0.0, -opts.gravity];
        opts.grasp = Some(GraspRows::load(file, args.grasp_vertices, &chain, gravity)?);
    }
    Ok((chain, label, path_file, opts))
}

/// The report of `toptrack plan --json`.
#[derive(Debug, Clone, Serialize)]
pub struct PlanReport<'a> {
    /// The table written.
    pub out: String,
    /// The summary (what `toptrack inspect --json` prints).
    pub summary: &'a TableSummary,
    /// Phase timings \[ms\].
    pub timing_ms: PlanTiming,
    /// The refinement for limits between gridpoints (absent with `--limits gridpoints`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub refinement: Option<RefinementReport>,
}

/// Run `toptrack plan`.
pub fn run(args: &PlanArgs) -> Result<()> {
    let t0 = Instant::now();
    let (chain, label, path_file, opts) = resolve_inputs(args)?;
    let dof = chain.dof();
    ensure!(
        dof <= 8,
        "robot {label} has {dof} moving joints; at most 8 are supported"
    );
    let mut inputs: Vec<&std::path::Path> = Vec::new();
    inputs.extend(args.robot.as_deref());
    inputs.extend(args.path.as_deref());
    inputs.extend(args.grasp.as_deref());
    trajectory::check_requests(&args.export, &[&args.out], &inputs)?;
    let plan = with_dof_capacity!(dof, D, R => {
        let robot = chain
            .robot::<D>([0.0, 0.0, -opts.gravity])
            .map_err(|e| anyhow!("robot {label}: {e}"))?;
        let planned = plan_robot::<D, R>(&robot, &label, &chain.joint_names, &path_file, &opts)?;
        if args.export.trajectory.is_some() {
            trajectory::check_sample_count(planned.solution.duration, args.export.dt)?;
        }
        crate::input::write_output(
            &args.out,
            &planned.plan.bytes,
            &crate::input::named_output("table", &inputs),
        )
        .with_context(|| format!("writing the table to {}", args.out.display()))?;
        // The exports may not land on the inputs or on the table just written.
        inputs.push(&args.out);
        let profile = Profile {
            dof,
            path: &planned.problem.path,
            s: &planned.solution.s,
            x: &planned.solution.x,
            u: &planned.solution.u,
            joint_names: chain.joint_names.clone(),
            dynamics: planned.problem.model.as_ref().map(|m| m as &dyn InverseDynamics<D>),
        };
        if let Some(file) = &args.export.trajectory {
            trajectory::write_samples(file, &profile, args.export.dt, &inputs)?;
        }
        if let Some(file) = &args.export.spline {
            trajectory::write_spline(file, &profile, &inputs)?;
        }
        planned.plan
    }, else unreachable!("dof ≤ 8 checked above"));
    let total_ms = t0.elapsed().as_secs_f64() * 1e3;
    if args.json {
        let report = PlanReport {
            out: args.out.display().to_string(),
            summary: &plan.summary,
            timing_ms: plan.timing,
            refinement: plan.refinement,
        };
        println!("{}", serde_json::to_string(&report)?);
    } else {
        print!("{}", plan.summary.render());
        let t = plan.timing;
        match plan.refinement {
            Some(r) => println!(
                "limits between gridpoints: {:.9} of the limits at most (s = {:.6}); N {} ({} \
                 breakpoints inserted, {} stages split, {} notches, {} solves)",
                r.max_ratio,
                r.max_ratio_s,
                r.n_stages,
                r.breakpoints_inserted,
                r.stages_split,
                r.notches_inserted,
                r.rounds
            ),
            None => println!(
                "limits at the gridpoints only (--limits gridpoints): they may be exceeded \
                 between gridpoints"
            ),
        }
        println!(
            "wrote {} ({} bytes) in {:.2} ms (setup {:.2}, nominal {:.2}, robust {:.2}, \
             encode {:.2})",
            args.out.display(),
            plan.bytes.len(),
            total_ms,
            t.setup,
            t.nominal,
            t.robust,
            t.encode
        );
    }
    Ok(())
}
