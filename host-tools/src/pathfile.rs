//! Path files (TOML): the geometric path a user plans along.
//!
//! ```toml
//! [spline]
//! end = "not-a-knot"                  # "not-a-knot" (default) | "natural" | "clamped"
//! knots = [0.0, 0.25, 0.5, 0.75, 1.0] # optional; default: chord length, scaled to [0, 1]
//! waypoints = [[0, 0, 0], [1, 0.5, 0.2], [0, 0, 0]]   # rad (or m), one row per knot
//! start_derivative = [0, 0, 0]        # clamped only: p'(s_0)
//! end_derivative = [0, 0, 0]          # clamped only: p'(s_end)
//!
//! [motion]                            # optional
//! sd_start = 0.0                      # path velocity at the start
//! sd_end = 0.0                        # path velocity at the end
//! ```

use std::path::Path;

use anyhow::{Context, Result, bail, ensure};
use serde::Deserialize;
use toptrack_core::path::{CubicSpline, EndCondition};

use crate::input::{BadInputExt, InputKind, read_text};
use crate::problem::{HostPath, MAX_KNOTS};

/// The largest |waypoint coordinate|, |derivative| and |knot| of a path file (rad or m).
pub const MAX_COORDINATE: f64 = 1e3;

/// `|v| ≤ max` for a finite `v` (false for NaN).
fn within(v: f64, max: f64) -> bool {
    v.is_finite() && v.abs() <= max
}

/// Spline end condition in a path file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum EndKind {
    /// scipy's default.
    #[default]
    NotAKnot,
    /// Zero second derivative at both ends.
    Natural,
    /// Given first derivatives.
    Clamped,
}

/// The `[spline]` table.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SplineSpec {
    /// End condition.
    #[serde(default)]
    pub end: EndKind,
    /// Knots; chord length when absent.
    pub knots: Option<Vec<f64>>,
    /// Waypoints, one row per knot.
    pub waypoints: Vec<Vec<f64>>,
    /// p'(s_0) for clamped ends.
    pub start_derivative: Option<Vec<f64>>,
    /// p'(s_end) for clamped ends.
    pub end_derivative: Option<Vec<f64>>,
}

/// The `[motion]` table.
#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MotionSpec {
    /// Path velocity at the start (≥ 0).
    #[serde(default)]
    pub sd_start: f64,
    /// Path velocity at the end (≥ 0).
    #[serde(default)]
    pub sd_end: f64,
}

impl Default for MotionSpec {
    fn default() -> Self {
        MotionSpec {
            sd_start: 0.0,
            sd_end: 0.0,
        }
    }
}

/// A parsed path file.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PathFile {
    /// Optional name.
    pub name: Option<String>,
    /// The spline.
    pub spline: SplineSpec,
    /// Start and end velocities.
    #[serde(default)]
    pub motion: MotionSpec,
}

impl PathFile {
    /// Read, parse and check a path file (a regular file of at most [`InputKind::PathFile`]'s
    /// size limit); errors are bad input naming the file, the key and what to change.
    pub fn load(path: &Path) -> Result<Self> {
        let text = read_text(path, InputKind::PathFile)?;
        Self::parse(&text)
            .with_context(|| format!("path file {}", path.display()))
            .bad_input()
    }

    /// Parse and check path-file text.
    pub fn parse(text: &str) -> Result<Self> {
        let file: PathFile = toml::from_str(text)?;
        file.check()?;
        Ok(file)
    }

    /// Joint count (the waypoints' width).
    pub fn dof(&self) -> usize {
        self.spline.waypoints.first().map_or(0, Vec::len)
    }

    fn check(&self) -> Result<()> {
        let sp = &self.spline;
        let n = self.dof();
        ensure!(
            n >= 1,
            "spline.waypoints: give at least two waypoints of at least one joint"
        );
        ensure!(
            n <= crate::anchor::MAX_DOF,
            "spline.waypoints[0] has {n} joints, at most {} are supported",
            crate::anchor::MAX_DOF
        );
        ensure!(
            sp.waypoints.len() >= 2,
            "spline.waypoints: {} waypoint given, at least 2 are needed",
            sp.waypoints.len()
        );
        ensure!(
            sp.waypoints.len() <= MAX_KNOTS,
            "spline.waypoints: {} waypoints, at most {MAX_KNOTS} are supported",
            sp.waypoints.len()
        );
        for (k, w) in sp.waypoints.iter().enumerate() {
            ensure!(
                w.len() == n,
                "spline.waypoints[{k}] has {} joints, waypoints[0] has {n}: every row needs one \
                 value per joint",
                w.len()
            );
            if let Some(j) = w.iter().position(|v| !within(*v, MAX_COORDINATE)) {
                bail!(
                    "spline.waypoints[{k}][{j}] = {} is outside [-{MAX_COORDINATE}, \
                     {MAX_COORDINATE}] (rad or m)",
                    crate::input::num(w[j])
                );
            }
        }
        ensure!(
            sp.waypoints.iter().any(|w| w != &sp.waypoints[0]),
            "spline.waypoints: every waypoint is the same, so the path does not move: give a \
             path that goes somewhere"
        );
        if let Some(knots) = &sp.knots {
            ensure!(
                knots.iter().all(|k| k.abs() <= MAX_COORDINATE),
                "spline.knots must be finite and within ±{MAX_COORDINATE}"
            );
            ensure!(
                knots.len() == sp.waypoints.len(),
                "spline.knots has {} entries but there are {} waypoints (one knot per waypoint)",
                knots.len(),
                sp.waypoints.len()
            );
            for k in 1..knots.len() {
                ensure!(
                    knots[k].is_finite() && knots[k - 1].is_finite() && knots[k] > knots[k - 1],
                    "spline.knots[{k}] = {} is not greater than spline.knots[{}] = {}: knots must \
                     increase strictly",
                    knots[k],
                    k - 1,
                    knots[k - 1]
                );
            }
        }
        match sp.end {
            EndKind::Clamped => {
                for (key, d) in [
                    ("start_derivative", &sp.start_derivative),
                    ("end_derivative", &sp.end_derivative),
                ] {
                    let Some(d) = d else {
                        bail!("spline.end = \"clamped\" needs spline.{key} ({n} values)")
                    };
                    ensure!(
                        d.len() == n && d.iter().all(|v| v.abs() <= MAX_COORDINATE),
                        "spline.{key} needs {n} finite values, has {}",
                        d.len()
                    );
                }
            }
            _ => ensure!(
                sp.start_derivative.is_none() && sp.end_derivative.is_none(),
                "spline.start_derivative/end_derivative apply only to end = \"clamped\""
            ),
        }
        self.knots()?;
        let m = self.motion;
        ensure!(
            m.sd_start.is_finite() && m.sd_start >= 0.0,
            "motion.sd_start must be ≥ 0, is {}",
            m.sd_start
        );
        ensure!(
            m.sd_end.is_finite() && m.sd_end >= 0.0,
            "motion.sd_end must be ≥ 0, is {}",
            m.sd_end
        );
        Ok(())
    }

    /// The knots: given, or by chord length (cumulative joint-space distance) scaled to [0, 1].
    pub fn knots(&self) -> Result<Vec<f64>> {
        if let Some(k) = &self.spline.knots {
            return Ok(k.clone());
        }
        let w = &self.spline.waypoints;
        let mut knots = vec![0.0];
        for k in 1..w.len() {
            let d: f64 = w[k]
                .iter()
                .zip(&w[k - 1])
                .map(|(a, b)| (a - b) * (a - b))
                .sum();
            knots.push(knots[k - 1] + d.sqrt());
        }
        let total = *knots.last().unwrap_or(&0.0);
        for k in 1..w.len() {
            ensure!(
                knots[k] > knots[k - 1],
                "spline.waypoints[{k}] repeats waypoints[{}]: chord-length knots need distinct \
                 consecutive waypoints (or give spline.knots)",
                k - 1
            );
        }
        Ok(knots.iter().map(|k| k / total).collect())
    }

    /// The spline, padded with zero joints to capacity `D` (`dof ≤ D`).
    pub fn spline<const D: usize>(&self) -> Result<HostPath<D>> {
        let n = self.dof();
        ensure!(n <= D, "the path has {n} joints, capacity is {D}");
        let pad = |v: &[f64]| {
            let mut a = [0.0; D];
            a[..n].copy_from_slice(&v[..n]);
            a
        };
        let waypoints: Vec<[f64; D]> = self.spline.waypoints.iter().map(|w| pad(w)).collect();
        let end = match self.spline.end {
            EndKind::NotAKnot => EndCondition::NotAKnot,
            EndKind::Natural => EndCondition::Natural,
            EndKind::Clamped => EndCondition::Clamped {
                start: pad(self.spline.start_derivative.as_deref().unwrap_or(&[])),
                end: pad(self.spline.end_derivative.as_deref().unwrap_or(&[])),
            },
        };
        CubicSpline::new::<D, MAX_KNOTS>(&self.knots()?, &waypoints, end)
            .map_err(|e| anyhow::anyhow!("spline: {e}"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const THESIS: &str = include_str!("../paths/thesis_ch6.toml");

    #[test]
    fn shipped_thesis_path_parses_and_interpolates() {
        let f = PathFile::parse(THESIS).unwrap();
        assert_eq!(f.dof(), 6);
        let p = f.spline::<6>().unwrap();
        use toptrack_core::path::Path as _;
        let q = p.eval(0.5).q;
        assert_eq!(q, [1.0, 0.8, 1.3, 0.4, 1.0, 1.2]);
    }

    #[test]
    fn chord_length_knots_are_normalized_distances() {
        let f = PathFile::parse("[spline]\nwaypoints = [[0, 0], [3, 4], [3, 5]]\n").unwrap();
        let k = f.knots().unwrap();
        assert_eq!(k, vec![0.0, 5.0 / 6.0, 1.0]);
    }

    fn err(text: &str) -> String {
        format!("{:#}", PathFile::parse(text).unwrap_err())
    }

    #[test]
    fn bad_files_name_the_key_and_the_fix() {
        assert!(err("[spline]\nwaypoints = [[0, 0], [1]]\n").contains("spline.waypoints[1]"));
        assert!(err("[spline]\nwaypoints = [[0.0]]\n").contains("at least 2"));
        assert!(
            err("[spline]\nknots = [0, 0.5]\nwaypoints = [[0], [1], [2]]\n")
                .contains("one knot per waypoint")
        );
        assert!(
            err("[spline]\nknots = [0, 0.5, 0.5]\nwaypoints = [[0], [1], [2]]\n")
                .contains("spline.knots[2]")
        );
        assert!(
            err("[spline]\nend = \"clamped\"\nwaypoints = [[0], [1]]\n")
                .contains("start_derivative")
        );
        assert!(err("[spline]\nwaypoints = [[0], [1], [1]]\n").contains("repeats"));
        assert!(err("[spline]\nwaypoints = [[0], [0]]\n").contains("does not move"));
        assert!(err("[spline]\nwaypoints = [[0], [1e200]]\n").contains("1e200"));
        assert!(
            err("[spline]\nwaypoints = [[0], [1]]\n[motion]\nsd_end = -1\n").contains("sd_end")
        );
        assert!(err("[spline]\nwaypoint = [[0], [1]]\n").contains("waypoint"));
        assert!(err("[spline]\nend = \"bezier\"\nwaypoints = [[0], [1]]\n").contains("bezier"));
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig {
            cases: 2000, failure_persistence: None, ..Default::default()
        })]
        /// Arbitrary text never panics the parser (an error or a valid path).
        #[test]
        fn arbitrary_text_never_panics(text in "\\PC{0,200}") {
            if let Ok(f) = PathFile::parse(&text) {
                let _ = f.spline::<8>();
            }
        }

        /// Near-valid files with random numbers never panic and valid ones build a spline.
        #[test]
        fn random_waypoints_build_or_explain(
            w in proptest::collection::vec(proptest::collection::vec(-1e3f64..1e3, 3), 0..10),
            end in 0usize..3,
        ) {
            let rows: Vec<String> = w.iter().map(|r| format!("{r:?}")).collect();
            let end = ["not-a-knot", "natural", "clamped"][end];
            let extra = if end == "clamped" {
                "start_derivative = [0.0, 0.0, 0.0]\nend_derivative = [0.0, 0.0, 0.0]\n"
            } else { "" };
            let text = format!("[spline]\nend = \"{end}\"\nwaypoints = [{}]\n{extra}", rows.join(", "));
            if let Ok(f) = PathFile::parse(&text) {
                let _ = f.spline::<3>();
            }
        }
    }
}
