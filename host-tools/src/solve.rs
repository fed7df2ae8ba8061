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

/// Arguments of `toptrack solve`.
#[derive(clap::Args, Debug)]
pub struct SolveArgs {
    /// Instance file (toppra-anchor-instance/1 JSON, e.g. shared/anchors/instances/*.json).
    pub instance: PathBuf,
    /// Discretization scheme.
    #[arg(long, value_enum, default_value = "collocation")]
    pub scheme: SchemeArg,
    /// Print the full answer as JSON.
    #[arg(long)]
    pub json: bool,
}

/// Wall-clock time of each phase [µs].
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
    /// Trajectory duration [s].
    pub duration: f64,
    /// Largest |usage / limit| at the gridpoints.
    pub max_constraint_ratio: f64,
    /// Largest |usage / limit| sampled every 1 ms along the trajectory.
    pub max_constraint_ratio_sampled: f64,
    /// Phase timings [µs].
    pub timing_us: PhaseTimes,
}

/// Solve `inst` under `scheme`.
pub fn solve_instance(inst: &AnchorInstance, scheme: SchemeArg) -> Result<SolveReport> {
    with_dof_capacity!(inst.dof, D => solve_sized::<D>(inst, scheme),
        else anyhow::bail!("instance {} has {} joints; at most 32 are supported", inst.name, inst.dof))
}

fn solve_sized<const D: usize>(inst: &AnchorInstance, scheme: SchemeArg) -> Result<SolveReport> {
    let problem = Problem::<D>::from_anchor(inst, scheme.into())?;
    let bounds = problem.row_bounds();
    let mut buf = crate::problem::Buffers::new(&problem);
    let t0 = Instant::now();
    problem.setup(&mut buf.grid);
    let t1 = Instant::now();
    problem
        .solve_into(&bounds, &mut buf)
        .with_context(|| format!("instance {} ({})", inst.name, scheme.name()))?;
    let t2 = Instant::now();
    let duration = problem.extract_into(&mut buf)?;
    let t3 = Instant::now();
    let us = |a: Instant, b: Instant| (b - a).as_secs_f64() * 1e6;
    Ok(SolveReport {
        instance: inst.name.clone(),
        scheme: scheme.name(),
        dof: inst.dof,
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
    let inst = AnchorInstance::load(&args.instance)?;
    let report = solve_instance(&inst, args.scheme)?;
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
