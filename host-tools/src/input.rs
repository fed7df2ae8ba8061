//! Inputs and outputs of every `toptrack` command: the exit-code convention, the bad-input
//! error kind, range checks of command-line values, and the file rules (re-exported from
//! [`toptrack_rt::files`], shared with the runner).
//!
//! **Exit codes** (both binaries, [`EXIT_CODES`]): 0 done; 1 a run that failed on its own
//! terms (an infeasible plan, a path end not reached); 2 bad input (usage, an unreadable or
//! invalid file, a value out of range — the message says which and the allowed range — or an
//! arm away from the path's start); 3 a safety stop; 4 a fault with the safe state commanded.
//!
//! An error is bad input when its chain holds a [`BadInput`] (made by [`bad`] or
//! [`BadInputExt::bad_input`]), or one of the loaders' typed errors: a file error
//! ([`FileError`]), a URDF error, a runner-config error, a table error ([`exit_code`]). Every
//! other error is a failed run (1), except an [`EndedRun`], which carries its code (3 a
//! safety stop, 4 a fault). Usage errors are clap's, which exits 2 itself.

use std::fmt;
use std::ops::RangeInclusive;
use std::path::Path;

pub use toptrack_rt::files::{
    FileError, InputKind, OutputRules, Replace, check_output, read_bounded, read_text,
    write_output, write_output_via,
};

/// The exit codes, as `--help` and README print them.
pub const EXIT_CODES: &str = "\
Exit codes:
  0  done
  1  the run failed on its own terms (an infeasible plan, a path end not reached)
  2  bad input: usage, an unreadable or invalid file, a value out of range (the message says
     which and the allowed range), an arm away from the path's start; nothing was written
  3  safety stop: a run that lost the path was stopped along it and held (runner, demo,
     simulate)
  4  fault: the safe state was commanded (runner, demo; simulate: a stopped run whose stop
     lost the path too)";

/// Exit code of a run that failed on its own terms.
pub const EXIT_FAILED: u8 = 1;
/// Exit code of bad input.
pub const EXIT_BAD_INPUT: u8 = 2;
/// Exit code of a safety stop.
pub const EXIT_SAFETY_STOP: u8 = 3;
/// Exit code of a fault with the safe state commanded.
pub const EXIT_FAULT: u8 = 4;

/// A run that ended on a safety stop ([`EXIT_SAFETY_STOP`]: supervision stopped a run that
/// lost the path) or a fault ([`EXIT_FAULT`]: the runner commanded the safe state): the
/// message says which run and why.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct EndedRun {
    /// The exit code.
    pub code: u8,
    /// What happened.
    pub message: String,
}

impl fmt::Display for EndedRun {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.message)
    }
}

impl std::error::Error for EndedRun {}

/// Bad input: the message says what was wrong, where, and the allowed range.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BadInput(pub String);

impl fmt::Display for BadInput {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for BadInput {}

/// A [`BadInput`] error with this message.
pub fn bad(message: impl Into<String>) -> anyhow::Error {
    anyhow::Error::new(BadInput(message.into()))
}

/// `Err(bad(...))` unless `cond`.
macro_rules! ensure_input {
    ($cond:expr, $($fmt:tt)+) => {
        if !$cond {
            return Err($crate::input::bad(format!($($fmt)+)));
        }
    };
}
pub(crate) use ensure_input;

/// Marks any error as bad input, keeping its whole message.
pub trait BadInputExt<T> {
    /// The error as a [`BadInput`] (its chain joined with `: `).
    fn bad_input(self) -> anyhow::Result<T>;
}

impl<T, E: Into<anyhow::Error>> BadInputExt<T> for Result<T, E> {
    fn bad_input(self) -> anyhow::Result<T> {
        self.map_err(|e| {
            let e: anyhow::Error = e.into();
            bad(format!("{e:#}"))
        })
    }
}

/// The process exit code of an error ([module docs](self)).
pub fn exit_code(err: &anyhow::Error) -> u8 {
    let is_bad = err.chain().any(|e| {
        e.is::<BadInput>()
            || e.is::<FileError>()
            || e.is::<toptrack_rt::urdf::UrdfError>()
            || e.is::<toptrack_rt::config::ConfigError>()
            || e.is::<toptrack_core::table::TableError>()
    });
    if is_bad {
        return EXIT_BAD_INPUT;
    }
    err.chain()
        .find_map(|e| e.downcast_ref::<EndedRun>().map(|r| r.code))
        .unwrap_or(EXIT_FAILED)
}

/// Stages N: from 2 (one stage has no interior gridpoint to check) to the table format's
/// maximum. One rule for `solve`, `plan`, `simulate` and anchor instances.
pub const N_STAGES: RangeInclusive<usize> = 2..=toptrack_core::table::MAX_STAGES;

/// `--N` (or an instance's `N`) in [`N_STAGES`].
pub fn check_n_stages(what: &str, n: usize) -> anyhow::Result<()> {
    in_range(what, n, N_STAGES)
}

/// `value` of `what` in `range`, else bad input naming both.
pub fn in_range<T: PartialOrd + fmt::Display>(
    what: &str,
    value: T,
    range: RangeInclusive<T>,
) -> anyhow::Result<()> {
    ensure_input!(
        range.contains(&value),
        "{what} = {value} is outside {}..={}",
        range.start(),
        range.end()
    );
    Ok(())
}

/// A number shortened for messages (`1e308`, not 309 digits).
pub fn num(v: f64) -> String {
    toptrack_rt::config::short_number(v)
}

/// A finite `value` of `what` in `[lo, hi]` (`unit` in the message), else bad input.
pub fn finite_in(what: &str, value: f64, lo: f64, hi: f64, unit: &str) -> anyhow::Result<()> {
    ensure_input!(
        value.is_finite() && (lo..=hi).contains(&value),
        "{what} = {} is outside [{}, {}]{unit}",
        num(value),
        num(lo),
        num(hi)
    );
    Ok(())
}

/// A finite `value` of `what` in `(0, hi]` (`unit` in the message), else bad input.
pub fn positive_up_to(what: &str, value: f64, hi: f64, unit: &str) -> anyhow::Result<()> {
    ensure_input!(
        value.is_finite() && value > 0.0 && value <= hi,
        "{what} = {} is outside (0, {}]{unit}",
        num(value),
        num(hi)
    );
    Ok(())
}

/// The largest gain accepted \[1/s² or 1/s\]: far beyond any servo loop at 1 kHz.
pub const MAX_GAIN: f64 = 1e6;
/// The largest |gravity| accepted \[m/s²\] (≈ 10 g).
pub const MAX_GRAVITY: f64 = 100.0;
/// The largest perturbation radius R accepted.
pub const MAX_RADIUS: f64 = 1e6;
/// The largest payload accepted \[kg\].
pub const MAX_PAYLOAD_KG: f64 = 1e4;

/// `--kp`, `--kd`: finite, in (0, [`MAX_GAIN`]].
pub fn check_gains(kp: f64, kd: f64) -> anyhow::Result<()> {
    positive_up_to("--kp", kp, MAX_GAIN, " 1/s²")?;
    positive_up_to("--kd", kd, MAX_GAIN, " 1/s")
}

/// `--gravity`: finite, |g| ≤ [`MAX_GRAVITY`].
pub fn check_gravity(g: f64) -> anyhow::Result<()> {
    finite_in("--gravity", g, -MAX_GRAVITY, MAX_GRAVITY, " m/s²")
}

/// `--R`: finite, in [0, [`MAX_RADIUS`]].
pub fn check_radius(r: f64) -> anyhow::Result<()> {
    finite_in("--R", r, 0.0, MAX_RADIUS, "")
}

/// A scale that only scales down (`--tau-scale`, `--vmax-scale`): in (0, 1].
pub fn check_scale(what: &str, v: f64) -> anyhow::Result<()> {
    ensure_input!(
        v.is_finite() && v > 0.0 && v <= 1.0,
        "{what} = {} is outside (0, 1]: it only scales the limits down (to raise a limit \
         above the URDF's rating give it explicitly with --allow-above-rated)",
        num(v)
    );
    Ok(())
}

/// A per-joint list `what` of `dof` finite values passing `ok` (`range` names it).
pub fn check_joint_list(
    what: &str,
    v: &[f64],
    dof: usize,
    ok: impl Fn(f64) -> bool,
    range: &str,
) -> anyhow::Result<()> {
    ensure_input!(
        v.len() == dof,
        "{what}: {} values given, the robot has {dof} joints (give one per joint, comma \
         separated)",
        v.len()
    );
    if let Some(j) = v.iter().position(|&x| !(x.is_finite() && ok(x))) {
        return Err(bad(format!(
            "{what}: joint {j}: {} is outside {range}",
            num(v[j])
        )));
    }
    Ok(())
}

/// Refuse a flag that was given but cannot apply (`why`).
pub fn refuse_flag(flag: &str, given: bool, why: &str) -> anyhow::Result<()> {
    ensure_input!(!given, "{flag} cannot be used here: {why}");
    Ok(())
}

/// The robot of a command: the URDF at `path` (bounded read, checked values), or the built-in
/// Denso VS-060 without one; and its label for messages. Errors are bad input naming the file.
pub fn load_robot(path: Option<&Path>) -> anyhow::Result<(toptrack_rt::urdf::UrdfChain, String)> {
    match path {
        Some(p) => {
            let chain = toptrack_rt::urdf::load_file(p)
                .map_err(|e| bad(format!("robot {}: {e}", p.display())))?;
            Ok((chain, p.display().to_string()))
        }
        None => {
            let chain = toptrack_rt::urdf::parse_str(crate::defaults::ROBOT_URDF)
                .map_err(|e| anyhow::anyhow!("built-in robot: {e}"))?;
            Ok((chain, crate::defaults::ROBOT_NAME.to_string()))
        }
    }
}

/// Draw a file with a writer that wants a path (a plot backend) under `rules`: `draw` writes
/// a temporary file that then replaces `path` atomically ([`write_output_via`]).
pub fn write_via(
    path: &Path,
    rules: &OutputRules<'_>,
    draw: impl FnOnce(&Path) -> anyhow::Result<()>,
) -> anyhow::Result<()> {
    let mut failure = None;
    let written = write_output_via(path, rules, |tmp| {
        draw(tmp).map_err(|e| {
            let msg = format!("{e:#}");
            failure = Some(e);
            std::io::Error::other(msg)
        })
    });
    match (written, failure) {
        (Ok(()), _) => Ok(()),
        (Err(_), Some(e)) => Err(e),
        (Err(e), None) => Err(e.into()),
    }
}

/// The rules of an output file the user named (`--out`, `--plot`): replaced if it exists, but
/// never one of `inputs` and never a device or FIFO.
pub fn named_output<'a>(role: &'a str, inputs: &'a [&'a Path]) -> OutputRules<'a> {
    OutputRules {
        role,
        inputs,
        replace: Replace::Named,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn errors_map_to_the_exit_codes() {
        assert_eq!(exit_code(&bad("x")), 2);
        assert_eq!(exit_code(&bad("x").context("while planning")), 2);
        assert_eq!(exit_code(&anyhow::anyhow!("infeasible")), 1);
        for code in [EXIT_SAFETY_STOP, EXIT_FAULT] {
            let ended = anyhow::Error::new(EndedRun {
                code,
                message: "following error".into(),
            });
            assert_eq!(exit_code(&ended.context("simulate")), code);
        }
        let r: Result<(), std::io::Error> = Err(std::io::Error::other("io"));
        assert_eq!(exit_code(&r.bad_input().unwrap_err()), 2);
        let urdf = toptrack_rt::urdf::parse_str("<sdf/>").unwrap_err();
        assert_eq!(exit_code(&anyhow::Error::new(urdf).context("robot x")), 2);
    }

    #[test]
    fn ranges_are_in_the_messages() {
        let e = check_n_stages("--N", usize::MAX).unwrap_err().to_string();
        assert!(e.contains("2..=1048576"), "{e}");
        assert!(check_n_stages("--N", 1).is_err());
        assert!(check_n_stages("--N", 2).is_ok());
        let e = check_scale("--tau-scale", 1e308).unwrap_err().to_string();
        assert!(e.contains("(0, 1]") && e.contains("1e308"), "{e}");
        for g in [f64::NAN, 0.0, -1.0, f64::INFINITY, 1e308] {
            assert!(check_gains(g, 60.0).is_err(), "{g}");
            assert!(check_gains(900.0, g).is_err(), "{g}");
        }
        let e = check_joint_list("--tau-max", &[1.0, -1.0], 2, |x| x > 0.0, "(0, 1e7]")
            .unwrap_err()
            .to_string();
        assert!(e.contains("joint 1") && e.contains("(0, 1e7]"), "{e}");
        assert_eq!(num(1e308), "1e308");
        assert_eq!(num(0.5), "0.5");
    }
}
