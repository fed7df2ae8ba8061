//! `toptrack solve [<instance.json> | --robot … --path …]`: time-parameterize an anchor
//! instance or a robot path, report the answer, its admissibility (at the gridpoints, sampled,
//! and over the whole trajectory) and the time each phase took, and write the trajectory.

use std::path::PathBuf;

use anyhow::{Context, Result};
use serde::Serialize;
use toptrack_core::dynamics::{InverseDynamics, Robot};
use toptrack_core::topp::Scheme;

use crate::anchor::AnchorInstance;
use crate::grasp::GraspRows;
use crate::limits::{LimitOptions, check_position_limits, robot_constraints};
use crate::problem::{LimitsAt, PhaseTimes, Problem, RefinementReport, SAMPLE_DT_S};
use crate::task_space::{
    BallPolytope, DEFAULT_BALL_ERROR, FrameLimit, TaskSpace, parse_frame_limit,
};
use crate::trajectory::{self, Profile};
use crate::with_dof_capacity;

/// Discretization scheme on the command line.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum SchemeArg {
    /// Constraints at the gridpoints (thesis §3.2.3).
    Collocation,
    /// First-order interpolation (thesis §3.8.4).
    Interpolation,
}

impl From<SchemeArg> for Scheme {
    fn from(s: SchemeArg) -> Self {
        match s {
            SchemeArg::Collocation => Scheme::Collocation,
            SchemeArg::Interpolation => Scheme::Interpolation,
        }
    }
}

impl SchemeArg {
    /// The name used in reports and reference files.
    pub fn name(self) -> &'static str {
        match self {
            SchemeArg::Collocation => "collocation",
            SchemeArg::Interpolation => "interpolation",
        }
    }
}

/// Stages when `--N` is not given.
pub const DEFAULT_STAGES: usize = 100;

/// Arguments of `toptrack solve`.
#[derive(clap::Args, Debug)]
pub struct SolveArgs {
    /// Instance file (toppra-anchor-instance/1 JSON, e.g. shared/anchors/instances/*.json).
    /// Without it (and without --robot/--path): the built-in Denso VS-060 on the thesis path.
    pub instance: Option<PathBuf>,
    /// Robot URDF: plan under its joint torque (effort) and velocity limits (default: the
    /// built-in Denso VS-060).
    #[arg(long, conflicts_with = "instance")]
    pub robot: Option<PathBuf>,
    /// Path file (TOML; see host-tools/paths/) (default: the built-in thesis path).
    #[arg(long, conflicts_with = "instance")]
    pub path: Option<PathBuf>,
    /// Number of stages (default 100; not with an instance, whose N is its own); the
    /// refinement for limits between gridpoints may add some.
    #[arg(long = "N", allow_negative_numbers = true)]
    pub n_stages: Option<usize>,
    /// Gravity magnitude along −z of the robot base \[m/s²\] (default 9.81; not with an
    /// instance, whose model is its own).
    #[arg(long, allow_negative_numbers = true)]
    pub gravity: Option<f64>,
    /// Discretization scheme (thesis §3.8.4 recommends interpolation).
    #[arg(long, value_enum, default_value = "interpolation")]
    pub scheme: SchemeArg,
    /// Symmetric torque limits, one per joint, comma separated \[N·m\] (default: the URDF's
    /// effort limits).
    #[arg(long, value_delimiter = ',', conflicts_with = "instance")]
    pub tau_max: Option<Vec<f64>>,
    /// Symmetric velocity limits, one per joint, comma separated \[rad/s\] (default: the
    /// URDF's).
    #[arg(long, value_delimiter = ',', conflicts_with = "instance")]
    pub v_max: Option<Vec<f64>>,
    /// Symmetric acceleration limits, one per joint, comma separated \[rad/s²\] (default:
    /// none), together with the torque and velocity limits.
    #[arg(long, value_delimiter = ',', conflicts_with = "instance")]
    pub a_max: Option<Vec<f64>>,
    /// Where the constraints hold: `continuous` (along the whole trajectory, between
    /// gridpoints too) or `gridpoints` (at the gridpoints only: the TOPP-RA of the thesis and of
    /// toppra; the limits may be exceeded between gridpoints).
    #[arg(long, value_enum, default_value = "continuous")]
    pub limits: LimitsAt,
    /// Linear speed limit of a frame fixed to a link, `LINK:OFFSET:V`: a URDF link, the
    /// frame's origin `x,y,z` in that link's frame \[m\] and the largest speed V \[m/s\]
    /// (e.g. `Flange:0,0,0.05:1.5`); repeatable.
    #[arg(
        long = "frame-speed",
        value_name = "LINK:OFFSET:V",
        conflicts_with = "instance"
    )]
    pub frame_speed: Vec<String>,
    /// Linear acceleration limit of a frame fixed to a link, `LINK:OFFSET:A` \[m/s²\]: the norm
    /// ball approximated from inside by a polytope (never above A, conservative by at most
    /// `--frame-accel-error`); repeatable.
    #[arg(
        long = "frame-accel",
        value_name = "LINK:OFFSET:A",
        conflicts_with = "instance"
    )]
    pub frame_accel: Vec<String>,
    /// The largest fraction of a `--frame-accel` limit its polytope may give away in any
    /// direction, in [0.005, 0.25] (default 0.02: 162 facets; 0.01: 362).
    #[arg(long = "frame-accel-error", default_value_t = crate::task_space::DEFAULT_BALL_ERROR)]
    pub frame_accel_error: f64,
    /// A suction-cup grasp (TOML, host-tools/grasps/): the object's inertia joins the cup's
    /// link for the torques, and its contact wrench must stay in the cup's exact wrench
    /// polytope (thesis Eq. 4.10).
    #[arg(long, conflicts_with = "instance")]
    pub grasp: Option<PathBuf>,
    /// With --grasp: the guided approximation of the polytope with at most this many
    /// vertices (thesis §4.2.4: 60) instead of the exact one.
    #[arg(long = "grasp-vertices", requires = "grasp")]
    pub grasp_vertices: Option<usize>,
    /// The trajectory exports.
    #[command(flatten)]
    pub export: crate::trajectory::ExportArgs,
    /// Print the full answer as JSON.
    #[arg(long)]
    pub json: bool,
}

/// The report of `toptrack solve --json`.
#[derive(Debug, Clone, Serialize)]
pub struct SolveReport {
    /// Instance name.
    pub instance: String,
    /// Scheme used.
    pub scheme: &'static str,
    /// Where the constraints hold: `continuous` or `gridpoints` (`--limits`).
    pub limits: &'static str,
    /// Joints.
    pub dof: usize,
    /// Stages of the final grid.
    #[serde(rename = "N")]
    pub n_stages: usize,
    /// The final gridpoints (N + 1).
    pub s: Vec<f64>,
    /// Squared path velocities (N + 1).
    pub x: Vec<f64>,
    /// Path accelerations (N).
    pub u: Vec<f64>,
    /// Controllable sets (N + 1 × [lo, hi]).
    #[serde(rename = "K")]
    pub k: Vec<[f64; 2]>,
    /// Trajectory duration \[s\].
    pub duration: f64,
    /// Largest |usage / limit| at the gridpoints.
    pub max_constraint_ratio: f64,
    /// Largest |usage / limit| sampled every 1 ms along the trajectory.
    pub max_constraint_ratio_sampled: f64,
    /// Largest |usage / limit| over the whole trajectory: every stage checked between its
    /// gridpoints (the check of the continuous solve; also computed with --limits gridpoints).
    pub max_constraint_ratio_continuous: f64,
    /// Where it is reached.
    pub max_constraint_ratio_continuous_s: f64,
    /// The refinement (absent with --limits gridpoints).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub refinement: Option<RefinementReport>,
    /// The task-space limits (absent without `--frame-speed`/`--frame-accel`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub task_space: Option<TaskSpaceReport>,
    /// Phase timings \[µs\].
    pub timing_us: PhaseTimes,
}

/// The task-space limits of a solve.
#[derive(Debug, Clone, Serialize)]
pub struct TaskSpaceReport {
    /// `--frame-speed` as given.
    pub frame_speed: Vec<String>,
    /// `--frame-accel` as given.
    pub frame_accel: Vec<String>,
    /// Facets of each acceleration limit's polytope.
    pub accel_facets: usize,
    /// The polytope's stated error: it admits at least `1 − error` of the limit in every
    /// direction, never more than the limit.
    pub accel_error: f64,
    /// General constraint rows per gridpoint.
    pub general_rows: usize,
    /// The grasp's rows among them (0 without `--grasp`).
    pub grasp_rows: usize,
}

impl TaskSpaceReport {
    fn of<const D: usize>(task: &TaskSpace<D>) -> Self {
        TaskSpaceReport {
            frame_speed: task.speeds.iter().map(|l| l.spec.clone()).collect(),
            frame_accel: task.accelerations.iter().map(|l| l.spec.clone()).collect(),
            accel_facets: task.ball.normals.len(),
            accel_error: task.ball.error(),
            general_rows: task.general_limits().len(),
            grasp_rows: task.grasp.as_ref().map_or(0, |g| g.facets.len()),
        }
    }
}

/// What `solve` writes besides its report.
#[derive(Debug, Clone, Default)]
pub struct Exports {
    /// `--trajectory` and its `--dt`.
    pub trajectory: Option<(PathBuf, f64)>,
    /// `--spline`.
    pub spline: Option<PathBuf>,
    /// The command's input files, which the exports may not overwrite.
    pub inputs: Vec<PathBuf>,
}

/// Solve `inst` under `scheme`, the constraints held where `limits` says.
pub fn solve_instance(
    inst: &AnchorInstance,
    scheme: SchemeArg,
    limits: LimitsAt,
    exports: &Exports,
) -> Result<SolveReport> {
    with_dof_capacity!(inst.dof, D => {
            let problem = Problem::<D, D>::from_anchor(inst, scheme.into())?;
            let names = trajectory::default_joint_names(inst.dof);
            solve_problem(&problem, &inst.name, scheme, limits, &names, exports)
        },
        else anyhow::bail!("instance {} has {} joints; at most 32 are supported", inst.name, inst.dof))
}

/// A robot plan's inputs besides the robot and the path.
#[derive(Debug, Clone)]
pub struct RobotSolve {
    /// Stages.
    pub n_stages: usize,
    /// Gravity magnitude \[m/s²\].
    pub gravity: f64,
    /// Scheme.
    pub scheme: SchemeArg,
    /// The limits.
    pub limits: LimitOptions,
    /// Where the constraints hold.
    pub enforce: LimitsAt,
    /// `--frame-speed` specs.
    pub frame_speed: Vec<String>,
    /// `--frame-accel` specs.
    pub frame_accel: Vec<String>,
    /// `--frame-accel-error`.
    pub frame_accel_error: f64,
    /// `--grasp` and `--grasp-vertices`.
    pub grasp: Option<(PathBuf, Option<usize>)>,
}

/// Solve a URDF robot along a path file (files read here).
pub fn solve_robot(
    urdf: &std::path::Path,
    path: &std::path::Path,
    opts: &RobotSolve,
    exports: &Exports,
) -> Result<SolveReport> {
    let (chain, _) = crate::input::load_robot(Some(urdf))?;
    let path_file = crate::pathfile::PathFile::load(path)?;
    let name = path_file
        .name
        .clone()
        .unwrap_or_else(|| path.display().to_string());
    solve_chain(
        &chain,
        &urdf.display().to_string(),
        &path_file,
        &name,
        opts,
        exports,
    )
}

impl RobotSolve {
    /// `n_stages` stages, gravity 9.81 m/s², `scheme`, the URDF's limits, limits in
    /// continuous time.
    pub fn new(n_stages: usize, scheme: SchemeArg) -> Self {
        RobotSolve {
            n_stages,
            gravity: 9.81,
            scheme,
            limits: LimitOptions::default(),
            enforce: LimitsAt::Continuous,
            frame_speed: Vec::new(),
            frame_accel: Vec::new(),
            frame_accel_error: DEFAULT_BALL_ERROR,
            grasp: None,
        }
    }
}

/// Solve along a loaded robot chain and path file (`robot` and `name` label messages): the
/// path must stay within the URDF's position limits.
pub fn solve_chain(
    chain: &crate::urdf::UrdfChain,
    robot: &str,
    path_file: &crate::pathfile::PathFile,
    name: &str,
    opts: &RobotSolve,
    exports: &Exports,
) -> Result<SolveReport> {
    let dof = chain.dof();
    anyhow::ensure!(
        opts.gravity.is_finite(),
        "--gravity must be a finite number of m/s², is {}",
        opts.gravity
    );
    if dof > 8 {
        anyhow::bail!("robot {robot} has {dof} moving joints; at most 8 are supported");
    }
    let gravity = [0.0, 0.0, -opts.gravity];
    let grasp_rows = match &opts.grasp {
        Some((file, vertices)) => Some(GraspRows::load(file, *vertices, chain, gravity)?),
        None => None,
    };
    with_dof_capacity!(dof, D, R => {
            let mut model = chain
                .robot::<D>(gravity)
                .map_err(|e| anyhow::anyhow!("robot {robot}: {e}"))?;
            if let Some(rows) = &grasp_rows {
                model = rows.robot_holding(&model)?;
            }
            let urdf = model.limits();
            let limits = robot_constraints(&urdf, &opts.limits)?;
            let problem = Problem::<D, R>::for_robot(
                model.clone(),
                dof,
                path_file,
                opts.n_stages,
                opts.scheme.into(),
                limits,
            )?;
            check_position_limits(&problem.path, &urdf, &chain.joint_names, robot)?;
            let problem = match task_space::<D>(chain, opts, &model, grasp_rows)? {
                Some(task) => problem.with_task_space(task)?,
                None => problem,
            };
            solve_problem(&problem, name, opts.scheme, opts.enforce, &chain.joint_names, exports)
        },
        else unreachable!("dof ≤ 8 checked above"))
}

/// The task-space limits of `opts` on `chain` (`None` without any).
fn task_space<const D: usize>(
    chain: &crate::urdf::UrdfChain,
    opts: &RobotSolve,
    robot: &Robot<D>,
    grasp: Option<GraspRows>,
) -> Result<Option<TaskSpace<D>>> {
    if opts.frame_speed.is_empty() && opts.frame_accel.is_empty() && grasp.is_none() {
        return Ok(None);
    }
    let parse = |flag: &str, specs: &[String]| -> Result<Vec<FrameLimit>> {
        specs
            .iter()
            .map(|spec| parse_frame_limit(flag, spec, chain))
            .collect()
    };
    let speeds = parse("frame-speed", &opts.frame_speed)?;
    let accelerations = parse("frame-accel", &opts.frame_accel)?;
    let ball = BallPolytope::with_error(opts.frame_accel_error)?;
    Ok(Some(TaskSpace::new(
        robot.clone(),
        speeds,
        accelerations,
        ball,
        grasp,
    )))
}

/// Setup, solve and extract one problem, timing each phase, then write the exports.
pub fn solve_problem<const D: usize, const R: usize>(
    problem: &Problem<D, R>,
    name: &str,
    scheme: SchemeArg,
    limits: LimitsAt,
    joint_names: &[String],
    exports: &Exports,
) -> Result<SolveReport> {
    let bounds = problem.row_bounds();
    let context = || format!("{name} ({})", scheme.name());
    let sol = problem.solve_with(limits).with_context(context)?;
    let (ratio_continuous, ratio_continuous_s) = problem.max_ratio_continuous(&sol);
    let profile = Profile {
        dof: problem.dof,
        path: &problem.path,
        s: &sol.s,
        x: &sol.x,
        u: &sol.u,
        joint_names: joint_names.to_vec(),
        dynamics: problem.model.as_ref().map(|m| m as &dyn InverseDynamics<D>),
    };
    let mut inputs: Vec<&std::path::Path> = exports.inputs.iter().map(PathBuf::as_path).collect();
    if let Some((file, dt)) = &exports.trajectory {
        trajectory::write_samples(file, &profile, *dt, &inputs)?;
        inputs.push(file);
    }
    if let Some(file) = &exports.spline {
        trajectory::write_spline(file, &profile, &inputs)?;
    }
    Ok(SolveReport {
        instance: name.to_string(),
        scheme: scheme.name(),
        limits: limits.name(),
        dof: problem.dof,
        n_stages: sol.n_stages(),
        max_constraint_ratio: problem.max_ratio_at_gridpoints(&bounds, &sol),
        max_constraint_ratio_sampled: problem.max_ratio_sampled(&sol, SAMPLE_DT_S)?,
        max_constraint_ratio_continuous: ratio_continuous,
        max_constraint_ratio_continuous_s: ratio_continuous_s,
        refinement: sol
            .refinement
            .map(|r| RefinementReport::new(problem.n_stages(), &r)),
        task_space: problem.task.as_ref().map(TaskSpaceReport::of),
        k: sol.k.iter().map(|k| [k.lo, k.hi]).collect(),
        duration: sol.duration,
        s: sol.s,
        x: sol.x,
        u: sol.u,
        timing_us: sol.timing,
    })
}

/// Run `toptrack solve`.
pub fn run(args: &SolveArgs) -> Result<()> {
    use crate::input;
    if args.instance.is_some() {
        let why = "an instance fixes it (its own N and model); edit the instance instead";
        input::refuse_flag("--N", args.n_stages.is_some(), why)?;
        input::refuse_flag("--gravity", args.gravity.is_some(), why)?;
    }
    let n_stages = args.n_stages.unwrap_or(DEFAULT_STAGES);
    input::check_n_stages("--N", n_stages)?;
    let gravity = args.gravity.unwrap_or(crate::plan::DEFAULT_GRAVITY);
    input::check_gravity(gravity)?;
    let mut inputs: Vec<PathBuf> = Vec::new();
    inputs.extend(args.instance.clone());
    inputs.extend(args.robot.clone());
    inputs.extend(args.path.clone());
    inputs.extend(args.grasp.clone());
    let input_paths: Vec<&std::path::Path> = inputs.iter().map(PathBuf::as_path).collect();
    trajectory::check_requests(&args.export, &[], &input_paths)?;
    let exports = Exports {
        trajectory: args.export.trajectory.clone().map(|f| (f, args.export.dt)),
        spline: args.export.spline.clone(),
        inputs,
    };
    let report = if let Some(instance) = &args.instance {
        solve_instance(
            &AnchorInstance::load(instance)?,
            args.scheme,
            args.limits,
            &exports,
        )?
    } else {
        let (chain, robot) = input::load_robot(args.robot.as_deref())?;
        let (path_file, label) = match &args.path {
            Some(p) => (crate::pathfile::PathFile::load(p)?, p.display().to_string()),
            None => (
                crate::pathfile::PathFile::parse(crate::defaults::PATH_TOML)?,
                "built-in thesis path".to_string(),
            ),
        };
        input::ensure_input!(
            path_file.dof() == chain.dof(),
            "the path has {} joints but robot {robot} has {}: give one waypoint value per robot \
             joint",
            path_file.dof(),
            chain.dof()
        );
        input::in_range("the robot's moving joints", chain.dof(), 1..=8)?;
        let name = path_file.name.clone().unwrap_or(label);
        let opts = RobotSolve {
            n_stages,
            gravity,
            scheme: args.scheme,
            limits: LimitOptions {
                tau_max: args.tau_max.clone(),
                v_max: args.v_max.clone(),
                a_max: args.a_max.clone(),
                ..LimitOptions::default()
            },
            enforce: args.limits,
            frame_speed: args.frame_speed.clone(),
            frame_accel: args.frame_accel.clone(),
            frame_accel_error: args.frame_accel_error,
            grasp: args.grasp.clone().map(|g| (g, args.grasp_vertices)),
        };
        solve_chain(&chain, &robot, &path_file, &name, &opts, &exports)?
    };
    if args.json {
        println!("{}", serde_json::to_string(&report)?);
    } else {
        let refined = report.refinement.map_or_else(String::new, |r| {
            format!(
                " (given {}: {} breakpoints inserted, {} stages split, {} notches, {} solves)",
                r.n_stages_given,
                r.breakpoints_inserted,
                r.stages_split,
                r.notches_inserted,
                r.rounds
            )
        });
        println!(
            "{}: dof {}, N {}{refined}, {}{}\n  duration            {:.6} s\n  max constraint ratio {:.9} over the whole trajectory (at s = {:.6}), {:.9} at gridpoints, {:.6} sampled at 1 ms\n  time                setup {:.1} µs, solve {:.1} µs, extract {:.1} µs",
            report.instance,
            report.dof,
            report.n_stages,
            report.scheme,
            if report.limits == LimitsAt::Gridpoints.name() {
                ", limits at the gridpoints only"
            } else {
                ""
            },
            report.duration,
            report.max_constraint_ratio_continuous,
            report.max_constraint_ratio_continuous_s,
            report.max_constraint_ratio,
            report.max_constraint_ratio_sampled,
            report.timing_us.setup,
            report.timing_us.solve,
            report.timing_us.extract,
        );
        if let Some(t) = &report.task_space {
            let accel = if t.frame_accel.is_empty() {
                String::new()
            } else {
                format!(
                    " ({} facets each, within {:.2} % of the limit: {} general rows per gridpoint)",
                    t.accel_facets,
                    100.0 * t.accel_error,
                    t.general_rows
                )
            };
            let grasp = if t.grasp_rows > 0 {
                format!(", a grasp of {} rows", t.grasp_rows)
            } else {
                String::new()
            };
            println!(
                "  task space          {} frame speed, {} frame acceleration limits{accel}{grasp}",
                t.frame_speed.len(),
                t.frame_accel.len(),
            );
        }
    }
    Ok(())
}
