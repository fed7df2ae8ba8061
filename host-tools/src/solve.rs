//! `toptrack solve <instance.json>`: time-parameterize one anchor instance and report the
//! answer, its admissibility and the time each phase took.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result};
use serde::Serialize;
use toptrack_core::topp::Scheme;

use crate::anchor::AnchorInstance;
use crate::problem::Problem;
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
    /// Number of stages (default 100; not with an instance, whose N is its own).
    #[arg(long = "N", allow_negative_numbers = true)]
    pub n_stages: Option<usize>,
    /// Gravity magnitude along −z of the robot base \[m/s²\] (default 9.81; not with an
    /// instance, whose model is its own).
    #[arg(long, allow_negative_numbers = true)]
    pub gravity: Option<f64>,
    /// Discretization scheme.
    #[arg(long, value_enum, default_value = "collocation")]
    pub scheme: SchemeArg,
    /// Print the full answer as JSON.
    #[arg(long)]
    pub json: bool,
}

/// Wall-clock time of each phase \[µs\].
#[derive(Debug, Clone, Copy, Serialize)]
pub struct PhaseTimes {
    /// Constraint coefficients at the gridpoints.
    pub setup: f64,
    /// Backward (controllable sets) and forward pass.
    pub solve: f64,
    /// Stage durations and total.
    pub extract: f64,
}

/// The report of `toptrack solve --json`.
#[derive(Debug, Clone, Serialize)]
pub struct SolveReport {
    /// Instance name.
    pub instance: String,
    /// Scheme used.
    pub scheme: &'static str,
    /// Joints.
    pub dof: usize,
    /// Stages.
    #[serde(rename = "N")]
    pub n_stages: usize,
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
    /// Phase timings \[µs\].
    pub timing_us: PhaseTimes,
}

/// Solve `inst` under `scheme`.
pub fn solve_instance(inst: &AnchorInstance, scheme: SchemeArg) -> Result<SolveReport> {
    with_dof_capacity!(inst.dof, D => {
            let problem = Problem::<D>::from_anchor(inst, scheme.into())?;
            solve_problem(&problem, &inst.name, scheme)
        },
        else anyhow::bail!("instance {} has {} joints; at most 32 are supported", inst.name, inst.dof))
}

/// Solve the torque-limited problem of a URDF robot along a path file.
pub fn solve_robot(
    urdf: &std::path::Path,
    path: &std::path::Path,
    n_stages: usize,
    gravity: f64,
    scheme: SchemeArg,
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
        n_stages,
        gravity,
        scheme,
    )
}

/// Solve along a loaded robot chain and path file (`robot` and `name` label messages).
pub fn solve_chain(
    chain: &crate::urdf::UrdfChain,
    robot: &str,
    path_file: &crate::pathfile::PathFile,
    name: &str,
    n_stages: usize,
    gravity: f64,
    scheme: SchemeArg,
) -> Result<SolveReport> {
    let dof = chain.dof();
    anyhow::ensure!(
        gravity.is_finite(),
        "--gravity must be a finite number of m/s², is {gravity}"
    );
    if dof > 8 {
        anyhow::bail!("robot {robot} has {dof} moving joints; at most 8 are supported");
    }
    with_dof_capacity!(dof, D => {
            let model = chain
                .robot::<D>([0.0, 0.0, -gravity])
                .map_err(|e| anyhow::anyhow!("robot {robot}: {e}"))?;
            let problem = Problem::<D>::for_robot(model, dof, path_file, n_stages, scheme.into())?;
            solve_problem(&problem, name, scheme)
        },
        else unreachable!("dof ≤ 8 checked above"))
}

/// Setup, solve and extract one problem, timing each phase.
pub fn solve_problem<const D: usize>(
    problem: &Problem<D>,
    name: &str,
    scheme: SchemeArg,
) -> Result<SolveReport> {
    let bounds = problem.row_bounds();
    let mut buf = crate::problem::Buffers::new(problem);
    let t0 = Instant::now();
    problem.setup(&mut buf.grid);
    let t1 = Instant::now();
    problem
        .solve_into(&bounds, &mut buf)
        .with_context(|| format!("{name} ({})", scheme.name()))?;
    let t2 = Instant::now();
    let duration = problem.extract_into(&mut buf)?;
    let t3 = Instant::now();
    let us = |a: Instant, b: Instant| (b - a).as_secs_f64() * 1e6;
    Ok(SolveReport {
        instance: name.to_string(),
        scheme: scheme.name(),
        dof: problem.dof,
        n_stages: problem.n_stages(),
        max_constraint_ratio: problem.max_ratio_at_gridpoints(&bounds, &buf),
        max_constraint_ratio_sampled: problem.max_ratio_sampled(&buf)?,
        k: buf.k.iter().map(|k| [k.lo, k.hi]).collect(),
        x: buf.x,
        u: buf.u,
        duration,
        timing_us: PhaseTimes {
            setup: us(t0, t1),
            solve: us(t1, t2),
            extract: us(t2, t3),
        },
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
    let report = if let Some(instance) = &args.instance {
        solve_instance(&AnchorInstance::load(instance)?, args.scheme)?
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
        solve_chain(
            &chain,
            &robot,
            &path_file,
            &name,
            n_stages,
            gravity,
            args.scheme,
        )?
    };
    if args.json {
        println!("{}", serde_json::to_string(&report)?);
    } else {
        println!(
            "{}: dof {}, N {}, {}\n  duration            {:.6} s\n  max constraint ratio {:.12} at gridpoints, {:.6} sampled at 1 ms\n  time                setup {:.1} µs, solve {:.1} µs, extract {:.1} µs",
            report.instance,
            report.dof,
            report.n_stages,
            report.scheme,
            report.duration,
            report.max_constraint_ratio,
            report.max_constraint_ratio_sampled,
            report.timing_us.setup,
            report.timing_us.solve,
            report.timing_us.extract,
        );
    }
    Ok(())
}
