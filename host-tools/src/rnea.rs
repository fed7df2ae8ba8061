//! `toptrack rnea`: inverse dynamics, mass matrix, nonlinear effects, gravity torques and
//! (optionally) forward dynamics of a URDF robot at given samples.
//!
//! Input: `{"samples": [{"q": [...], "qd": [...], "qdd": [...], "tau_fd": [...]?}, ...]}` (the
//! format of `shared/reference/dynamics/ref_ur5e.json`; other keys are ignored). Output with
//! `--json`: `{"samples": [{"tau", "M", "nle", "g", "qdd_fd"?}, ...]}` in input order, `M`
//! row-major nested lists; otherwise a readable listing.

use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use serde::Serialize;
use serde_json::Value;
use toptrack_core::dynamics::Robot;

use crate::input::BadInputExt;
use crate::urdf::UrdfChain;

/// Gravity used when `--gravity` is not given \[m/s²\] (that of the Pinocchio references).
pub const DEFAULT_GRAVITY: f64 = 9.81;

/// Largest dof the command dispatches to a compile-time model.
pub const MAX_DOF: usize = 8;

/// Arguments of `toptrack rnea`.
#[derive(clap::Args, Debug)]
pub struct RneaArgs {
    /// The robot model (URDF); its root link is the fixed base.
    #[arg(long)]
    pub robot: PathBuf,
    /// JSON file with `{"samples": [{"q", "qd", "qdd", "tau_fd"?}, ...]}`.
    #[arg(long)]
    pub samples: PathBuf,
    /// Gravity magnitude \[m/s²\], acting along −z of the base frame.
    #[arg(long, allow_negative_numbers = true, default_value_t = DEFAULT_GRAVITY)]
    pub gravity: f64,
    /// Print JSON instead of a table.
    #[arg(long)]
    pub json: bool,
}

/// One input sample.
#[derive(Debug, Clone, PartialEq)]
pub struct Sample {
    /// Joint positions.
    pub q: Vec<f64>,
    /// Joint velocities.
    pub qd: Vec<f64>,
    /// Joint accelerations.
    pub qdd: Vec<f64>,
    /// Torques to run forward dynamics on, if given.
    pub tau_fd: Option<Vec<f64>>,
}

/// The dynamics at one sample.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[allow(non_snake_case)]
pub struct SampleOutput {
    /// RNEA `τ(q, q̇, q̈)`.
    pub tau: Vec<f64>,
    /// Mass matrix, row-major.
    pub M: Vec<Vec<f64>>,
    /// `C(q, q̇) q̇ + g(q)`.
    pub nle: Vec<f64>,
    /// `g(q)`.
    pub g: Vec<f64>,
    /// Forward dynamics of `tau_fd`, when it was given.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub qdd_fd: Option<Vec<f64>>,
}

#[derive(Serialize)]
struct Output<'a> {
    samples: &'a [SampleOutput],
}

/// Run `toptrack rnea`.
pub fn run(args: &RneaArgs) -> anyhow::Result<()> {
    crate::input::check_gravity(args.gravity)?;
    let (chain, _) = crate::input::load_robot(Some(&args.robot))?;
    let samples = read_samples(&args.samples, chain.dof()).bad_input()?;
    let out = evaluate(&chain, [0.0, 0.0, -args.gravity], &samples)?;
    if args.json {
        println!("{}", serde_json::to_string(&Output { samples: &out })?);
    } else {
        print_table(&chain, &out);
    }
    Ok(())
}

/// Reads and checks the samples file: every vector must have `dof` finite entries.
pub fn read_samples(path: &Path, dof: usize) -> anyhow::Result<Vec<Sample>> {
    let text = crate::input::read_text(path, crate::input::InputKind::Samples)?;
    let doc: Value = serde_json::from_str(&text)
        .with_context(|| format!("{}: not valid JSON", path.display()))?;
    let Some(list) = doc.get("samples").and_then(Value::as_array) else {
        bail!(
            "{}: expected an object with a \"samples\" array",
            path.display()
        );
    };
    list.iter()
        .enumerate()
        .map(|(i, sample)| {
            let field = |name: &str, required: bool| -> anyhow::Result<Option<Vec<f64>>> {
                let at = || format!("{}: samples[{i}].{name}", path.display());
                let Some(value) = sample.get(name) else {
                    if required {
                        bail!("{}: missing", at());
                    }
                    return Ok(None);
                };
                let Some(items) = value.as_array() else {
                    bail!("{}: expected an array of {dof} numbers", at());
                };
                if items.len() != dof {
                    bail!(
                        "{}: expected {dof} numbers (the robot's dof), found {}",
                        at(),
                        items.len()
                    );
                }
                items
                    .iter()
                    .enumerate()
                    .map(|(j, v)| match v.as_f64() {
                        Some(x) if x.is_finite() => Ok(x),
                        _ => bail!("{}[{j}]: expected a finite number, found {v}", at()),
                    })
                    .collect::<anyhow::Result<Vec<f64>>>()
                    .map(Some)
            };
            Ok(Sample {
                q: field("q", true)?.unwrap_or_default(),
                qd: field("qd", true)?.unwrap_or_default(),
                qdd: field("qdd", true)?.unwrap_or_default(),
                tau_fd: field("tau_fd", false)?,
            })
        })
        .collect()
}

/// The dynamics of `chain` (gravity vector `gravity` in the base frame) at every sample, in
/// input order. The chain's dof picks the compile-time model (1..=[`MAX_DOF`]).
pub fn evaluate(
    chain: &UrdfChain,
    gravity: [f64; 3],
    samples: &[Sample],
) -> anyhow::Result<Vec<SampleOutput>> {
    macro_rules! dispatch {
        ($($n:literal)*) => {
            match chain.dof() {
                $($n => evaluate_dof::<$n>(&chain.robot::<$n>(gravity)?, samples),)*
                dof => bail!("{dof} moving joints: toptrack supports 1 to {MAX_DOF}"),
            }
        };
    }
    dispatch!(1 2 3 4 5 6 7 8)
}

fn evaluate_dof<const DOF: usize>(
    robot: &Robot<DOF>,
    samples: &[Sample],
) -> anyhow::Result<Vec<SampleOutput>> {
    let array = |v: &[f64], i: usize| -> anyhow::Result<[f64; DOF]> {
        v.try_into()
            .with_context(|| format!("samples[{i}]: expected {DOF} values, found {}", v.len()))
    };
    samples
        .iter()
        .enumerate()
        .map(|(i, s)| {
            let (q, qd, qdd) = (array(&s.q, i)?, array(&s.qd, i)?, array(&s.qdd, i)?);
            let qdd_fd = match &s.tau_fd {
                Some(tau) => Some(
                    robot
                        .forward_dynamics(&q, &qd, &array(tau, i)?)
                        .with_context(|| format!("samples[{i}]: forward dynamics"))?
                        .to_vec(),
                ),
                None => None,
            };
            Ok(SampleOutput {
                tau: robot.inverse_dynamics(&q, &qd, &qdd).to_vec(),
                M: robot
                    .mass_matrix(&q)
                    .iter()
                    .map(|row| row.to_vec())
                    .collect(),
                nle: robot.nonlinear_effects(&q, &qd).to_vec(),
                g: robot.gravity(&q).to_vec(),
                qdd_fd,
            })
        })
        .collect()
}

fn print_table(chain: &UrdfChain, out: &[SampleOutput]) {
    let row = |name: &str, v: &[f64]| {
        let cells: Vec<String> = v.iter().map(|x| format!("{x:>14.6e}")).collect();
        println!("  {name:<7}{}", cells.join(""));
    };
    println!(
        "{} ({} dof): {}",
        chain.robot_name,
        chain.dof(),
        chain.joint_names.join(", ")
    );
    for (i, s) in out.iter().enumerate() {
        println!("sample {i}");
        row("tau", &s.tau);
        row("nle", &s.nle);
        row("g", &s.g);
        if let Some(qdd) = &s.qdd_fd {
            row("qdd_fd", qdd);
        }
        for (r, m_row) in s.M.iter().enumerate() {
            row(if r == 0 { "M" } else { "" }, m_row);
        }
    }
}
