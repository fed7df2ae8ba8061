//! The time-parameterized trajectory out of the planner: `--trajectory FILE --dt SECONDS`
//! (samples as JSON or CSV) and `--spline FILE.json` (a piecewise polynomial in time per
//! joint), for position-controlled robots, plots in other tools and comparisons with toppra's
//! `compute_trajectory`.
//!
//! Both come from the planner's own profile, not a re-fit: the samples from
//! [`toptrack_core::topp::profile::Sampler`] (stage by stage `s(τ) = s_i + ṡ_i τ + u_i τ²/2`,
//! `q = p(s)`, `q̇ = p′ ṡ`, `q̈ = p′ u + p″ ṡ²`), the last sample exactly at the end; the spline
//! by composing each path segment's cubic with the stage's quadratic `s(τ)`, which is exact:
//! degree 6 in time, one piece per stage and path segment it crosses.
//!
//! Formats:
//! * `.json`: `{"joint_names", "dt", "duration", "t", "s", "sd", "q", "qd", "qdd", "tau"}`
//!   (`q`, `qd`, `qdd`, `tau` one row per sample; `tau` only with a robot model);
//! * `.csv`: the header `t,s,sd,q_<name>…,qd_<name>…,qdd_<name>…[,tau_<name>…]`, then one line
//!   per sample;
//! * spline `.json`: `{"joint_names", "duration", "degree": 6, "breakpoints": [t_0 … t_M],
//!   "coefficients": [[[c_0 … c_6] per joint] per piece]}` with
//!   `q_j(t) = Σ_d c_d (t − t_k)^(6 − d)` on `[t_k, t_{k+1}]` (scipy's `PPoly` order: highest
//!   power first, as the path files and tables store the path).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use serde::Serialize;
use toptrack_core::dynamics::InverseDynamics;
use toptrack_core::topp::profile::{Sampler, gridpoint_times};

use crate::input::{bad, check_output, ensure_input, named_output, write_output};
use crate::problem::HostPath;

/// Most samples a `--trajectory` file may hold (10 million: ≈ 2.8 h at 1 ms, a few GB of
/// text); a smaller `--dt` is refused with the count it would need.
pub const MAX_SAMPLES: f64 = 1e7;

/// Degree of the spline pieces: a cubic path of a quadratic `s(t)`.
pub const SPLINE_DEGREE: usize = 6;

/// A solved profile to export.
pub struct Profile<'a, const D: usize> {
    /// Real joint count (≤ D).
    pub dof: usize,
    /// The path.
    pub path: &'a HostPath<D>,
    /// Gridpoints (N + 1).
    pub s: &'a [f64],
    /// Squared path velocities (N + 1).
    pub x: &'a [f64],
    /// Path accelerations (N).
    pub u: &'a [f64],
    /// Joint names (`j0 …` when the robot has none).
    pub joint_names: Vec<String>,
    /// The dynamics for `tau`, when a robot model is known.
    pub dynamics: Option<&'a dyn InverseDynamics<D>>,
}

/// `j0, j1, …` for problems without named joints (anchor instances).
pub fn default_joint_names(dof: usize) -> Vec<String> {
    (0..dof).map(|j| format!("j{j}")).collect()
}

#[derive(Serialize)]
struct Samples<'a> {
    joint_names: &'a [String],
    dt: f64,
    duration: f64,
    t: Vec<f64>,
    s: Vec<f64>,
    sd: Vec<f64>,
    q: Vec<Vec<f64>>,
    qd: Vec<Vec<f64>>,
    qdd: Vec<Vec<f64>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    tau: Option<Vec<Vec<f64>>>,
}

/// Whether `file` is a `--trajectory` CSV (else JSON; any other extension is bad input).
fn is_csv(file: &Path) -> Result<bool> {
    match file.extension().and_then(|e| e.to_str()) {
        Some("json") => Ok(false),
        Some("csv") => Ok(true),
        _ => Err(bad(format!(
            "--trajectory {}: the file name must end in .json or .csv (the format)",
            file.display()
        ))),
    }
}

/// `--trajectory`, `--dt`, `--spline`: the trajectory exports of `solve`, `plan` and
/// `inspect` (one definition, flattened into each command).
#[derive(clap::Args, Debug, Clone, Default)]
pub struct ExportArgs {
    /// Write the (nominal) trajectory t, q, q̇, q̈ (and τ with a robot model) sampled every
    /// --dt to this .json or .csv file.
    #[arg(long)]
    pub trajectory: Option<PathBuf>,
    /// Sampling period of --trajectory (s), in (0, 1].
    #[arg(long, default_value_t = 1e-3, requires = "trajectory")]
    pub dt: f64,
    /// Write the (nominal) trajectory as a piecewise polynomial in time per joint to this
    /// .json file.
    #[arg(long)]
    pub spline: Option<PathBuf>,
}

impl ExportArgs {
    /// Whether any export is asked for.
    #[must_use]
    pub const fn any(&self) -> bool {
        self.trajectory.is_some() || self.spline.is_some()
    }
}

/// Check what `--trajectory`, `--dt` and `--spline` ask for before anything is planned or
/// written: the formats, `--dt` in (0, 1] s, and every output of the command (these and
/// `others`, e.g. the table) a writable file that is none of the `inputs` and no other output.
pub fn check_requests(exports: &ExportArgs, others: &[&Path], inputs: &[&Path]) -> Result<()> {
    check_outputs(
        exports.trajectory.as_deref(),
        exports.dt,
        exports.spline.as_deref(),
        others,
        inputs,
    )
}

/// [`check_requests`] on the files themselves.
fn check_outputs(
    trajectory: Option<&Path>,
    dt_s: f64,
    spline: Option<&Path>,
    others: &[&Path],
    inputs: &[&Path],
) -> Result<()> {
    if let Some(file) = trajectory {
        is_csv(file)?;
        ensure_input!(
            dt_s.is_finite() && dt_s > 0.0 && dt_s <= 1.0,
            "--dt must be in (0, 1] s, is {dt_s}"
        );
    }
    if let Some(file) = spline {
        ensure_input!(
            file.extension().and_then(|e| e.to_str()) == Some("json"),
            "--spline {}: the file name must end in .json",
            file.display()
        );
    }
    let rules = named_output("output", inputs);
    let mut targets = Vec::new();
    for file in trajectory
        .into_iter()
        .chain(spline)
        .chain(others.iter().copied())
    {
        let (target, _) = check_output(file, &rules)?;
        ensure_input!(
            !targets.contains(&target),
            "{} is named for two outputs: give each output its own file",
            file.display()
        );
        targets.push(target);
    }
    Ok(())
}

/// Refuse a `--dt` that would write more than [`MAX_SAMPLES`] samples over `duration_s`.
pub fn check_sample_count(duration_s: f64, dt_s: f64) -> Result<()> {
    let count = (duration_s / dt_s).floor() + 2.0;
    if count.is_nan() || count > MAX_SAMPLES {
        return Err(bad(format!(
            "--dt {dt_s} s over the {duration_s:.3} s trajectory would write {count:.0} \
             samples, more than {MAX_SAMPLES:.0}: choose a larger --dt"
        )));
    }
    Ok(())
}

/// Write the trajectory sampled every `dt_s` to `file` (`.json` or `.csv`, atomically, never
/// over one of the command's `inputs` or a file that is not regular); returns the number of
/// samples.
pub fn write_samples<const D: usize>(
    file: &Path,
    p: &Profile<'_, D>,
    dt_s: f64,
    inputs: &[&Path],
) -> Result<usize> {
    check_outputs(Some(file), dt_s, None, &[], inputs)?;
    let csv = is_csv(file)?;
    let duration = duration_of(p)?;
    check_sample_count(duration, dt_s)?;
    let mut out = Samples {
        joint_names: &p.joint_names,
        dt: dt_s,
        duration,
        t: Vec::new(),
        s: Vec::new(),
        sd: Vec::new(),
        q: Vec::new(),
        qd: Vec::new(),
        qdd: Vec::new(),
        tau: p.dynamics.map(|_| Vec::new()),
    };
    for smp in Sampler::new(p.path, p.s, p.x, p.u, dt_s)? {
        out.t.push(smp.t);
        out.s.push(smp.s);
        out.sd.push(smp.sd);
        out.q.push(smp.q[..p.dof].to_vec());
        out.qd.push(smp.qd[..p.dof].to_vec());
        out.qdd.push(smp.qdd[..p.dof].to_vec());
        if let (Some(tau), Some(dynamics)) = (&mut out.tau, p.dynamics) {
            tau.push(dynamics.inverse_dynamics(&smp.q, &smp.qd, &smp.qdd)[..p.dof].to_vec());
        }
    }
    let text = if csv {
        to_csv(&out)
    } else {
        serde_json::to_string(&out)?
    };
    write_output(file, text.as_bytes(), &named_output("trajectory", inputs))
        .with_context(|| format!("writing the trajectory to {}", file.display()))?;
    Ok(out.t.len())
}

fn duration_of<const D: usize>(p: &Profile<'_, D>) -> Result<f64> {
    let n = p.s.len();
    let (mut t, mut sd) = (vec![0.0; n], vec![0.0; n]);
    Ok(gridpoint_times(p.s, p.x, &mut t, &mut sd)?)
}

fn to_csv(out: &Samples<'_>) -> String {
    let mut text = String::from("t,s,sd");
    let mut columns = vec!["q", "qd", "qdd"];
    if out.tau.is_some() {
        columns.push("tau");
    }
    for c in &columns {
        for name in out.joint_names {
            let _ = write!(text, ",{c}_{name}");
        }
    }
    text.push('\n');
    for (i, t) in out.t.iter().enumerate() {
        let _ = write!(text, "{t:e},{:e},{:e}", out.s[i], out.sd[i]);
        let mut rows: Vec<&[f64]> = vec![&out.q[i], &out.qd[i], &out.qdd[i]];
        if let Some(tau) = &out.tau {
            rows.push(&tau[i]);
        }
        for row in rows {
            for v in row {
                let _ = write!(text, ",{v:e}");
            }
        }
        text.push('\n');
    }
    text
}

#[derive(Serialize)]
struct Spline<'a> {
    joint_names: &'a [String],
    duration: f64,
    degree: usize,
    breakpoints: Vec<f64>,
    coefficients: Vec<Vec<[f64; SPLINE_DEGREE + 1]>>,
}

/// Write the trajectory as a piecewise polynomial in time (module doc) to `file` (`.json`,
/// as [`write_samples`] writes); returns the number of pieces.
pub fn write_spline<const D: usize>(
    file: &Path,
    p: &Profile<'_, D>,
    inputs: &[&Path],
) -> Result<usize> {
    check_outputs(None, 0.0, Some(file), &[], inputs)?;
    let (breakpoints, coefficients) = spline_pieces(p)?;
    let duration = breakpoints.last().copied().unwrap_or(0.0);
    let pieces = coefficients.len();
    let out = Spline {
        joint_names: &p.joint_names,
        duration,
        degree: SPLINE_DEGREE,
        breakpoints,
        coefficients,
    };
    write_output(
        file,
        serde_json::to_string(&out)?.as_bytes(),
        &named_output("spline", inputs),
    )
    .with_context(|| format!("writing the spline to {}", file.display()))?;
    Ok(pieces)
}

/// The pieces of [`write_spline`]: breakpoints in time and, per piece and joint, the
/// coefficients highest power first.
#[allow(clippy::type_complexity)]
pub fn spline_pieces<const D: usize>(
    p: &Profile<'_, D>,
) -> Result<(Vec<f64>, Vec<Vec<[f64; SPLINE_DEGREE + 1]>>)> {
    let n = p.s.len();
    let (mut t, mut sd) = (vec![0.0; n], vec![0.0; n]);
    gridpoint_times(p.s, p.x, &mut t, &mut sd)?;
    let path_breaks = p.path.breakpoints();
    let coef = p.path.coefficients();
    let mut breakpoints = vec![0.0];
    let mut pieces = Vec::new();
    for i in 0..p.u.len() {
        let (s0, s1, u) = (p.s[i], p.s[i + 1], p.u[i]);
        let len = t[i + 1] - t[i];
        // Where the stage crosses path breakpoints: τ with s(τ) = b, in order.
        let mut cuts = vec![0.0];
        for &b in path_breaks.iter().filter(|&&b| b > s0 && b < s1) {
            cuts.push(time_to_reach(b - s0, sd[i], u).clamp(0.0, len));
        }
        cuts.push(len);
        for w in cuts.windows(2) {
            let (ta, tb) = (w[0], w[1]);
            if tb <= ta {
                continue;
            }
            // s and ṡ at the piece's start; the segment it lies in (by its midpoint).
            let sa = s0 + sd[i] * ta + 0.5 * u * ta * ta;
            let sda = sd[i] + u * ta;
            let tm = 0.5 * (ta + tb);
            let k = p.path.segment_of(s0 + sd[i] * tm + 0.5 * u * tm * tm);
            let c = &coef[k];
            // w(τ) = s(τ) − b_k = (sa − b_k) + ṡ_a τ + (u/2) τ², ascending powers.
            let w = [sa - path_breaks[k], sda, 0.5 * u];
            let row: Vec<[f64; SPLINE_DEGREE + 1]> = (0..p.dof)
                .map(|j| compose(&[c[3][j], c[2][j], c[1][j], c[0][j]], &w))
                .collect();
            pieces.push(row);
            breakpoints.push(t[i] + tb);
        }
    }
    // Stages of zero length in time add no piece; the last breakpoint is the duration.
    if let (Some(last), Some(&end)) = (breakpoints.last_mut(), t.last()) {
        *last = end;
    }
    Ok((breakpoints, pieces))
}

/// The time after which `s(τ) = ṡ τ + u τ²/2` reaches `d > 0` (the smaller positive root, in
/// the cancellation-free form `2d / (ṡ + √(ṡ² + 2ud))`).
fn time_to_reach(d: f64, sd: f64, u: f64) -> f64 {
    let disc = (sd * sd + 2.0 * u * d).max(0.0);
    let den = sd + disc.sqrt();
    if den > 0.0 { 2.0 * d / den } else { 0.0 }
}

/// `q(w(τ))` for the cubic `q = Σ a_d w^d` (ascending) and the quadratic `w(τ)` (ascending):
/// the degree-6 polynomial, returned highest power first.
fn compose(a: &[f64; 4], w: &[f64; 3]) -> [f64; SPLINE_DEGREE + 1] {
    let mul = |p: &[f64; 7], q: &[f64; 3]| -> [f64; 7] {
        let mut r = [0.0; 7];
        for (i, pi) in p.iter().enumerate() {
            for (j, qj) in q.iter().enumerate() {
                if i + j < 7 {
                    r[i + j] += pi * qj;
                }
            }
        }
        r
    };
    // Horner in w: ((a3 w + a2) w + a1) w + a0.
    let mut acc = [0.0; 7];
    acc[0] = a[3];
    for d in (0..3).rev() {
        acc = mul(&acc, w);
        acc[0] += a[d];
    }
    let mut out = acc;
    out.reverse();
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn compose_is_exact_for_a_known_polynomial() {
        // q(w) = 1 + 2w + 3w² + 4w³ with w(τ) = 0.5 + τ + 0.25 τ².
        let a = [1.0, 2.0, 3.0, 4.0];
        let w = [0.5, 1.0, 0.25];
        let c = compose(&a, &w);
        for tau in [0.0, 0.3, 1.7] {
            let wv = w[0] + w[1] * tau + w[2] * tau * tau;
            let q = a[0] + a[1] * wv + a[2] * wv * wv + a[3] * wv * wv * wv;
            let got = c.iter().fold(0.0, |acc, ci| acc * tau + ci);
            assert!(
                (got - q).abs() < 1e-12 * q.abs().max(1.0),
                "{tau}: {got} vs {q}"
            );
        }
    }

    #[test]
    fn time_to_reach_inverts_the_stage_motion() {
        for (sd, u) in [(1.0, 0.0), (0.0, 2.0), (1.5, -0.5), (0.2, 3.0)] {
            let d = 0.1;
            let t = time_to_reach(d, sd, u);
            assert!((sd * t + 0.5 * u * t * t - d).abs() < 1e-15, "{sd} {u}");
        }
    }
}
