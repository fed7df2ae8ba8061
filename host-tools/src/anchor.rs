//! The anchor instance format (`toppra-anchor-instance/1`, see
//! `shared/anchors/instances/README.md`) and toppra's reference answers.

use std::path::Path;

use anyhow::{Context, Result, bail, ensure};
use serde::Deserialize;

use crate::input::{BadInputExt, InputKind, read_text};

/// The most joints an instance may have (the host tools' largest capacity).
pub const MAX_DOF: usize = 32;
/// The most spline breakpoints an instance may have.
pub const MAX_BREAKPOINTS: usize = 100_000;

/// Which constraints an instance carries.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Family {
    /// Joint velocity and acceleration limits.
    Kin,
    /// Joint velocity and torque limits of a planar point-mass chain.
    Torq,
}

/// The path as scipy's piecewise polynomial.
#[derive(Debug, Clone, Deserialize)]
pub struct Spline {
    /// Breakpoints s_0 < … < s_m.
    pub breakpoints: Vec<f64>,
    /// `coeffs[k][seg][j]`, highest power first.
    pub coeffs: Vec<Vec<Vec<f64>>>,
    /// scipy's end condition, e.g. "not-a-knot".
    pub bc_type: String,
}

/// The planar point-mass chain of the `torq` family.
#[derive(Debug, Clone, Deserialize)]
pub struct PlanarChain {
    /// Link lengths \[m\].
    pub link_lengths: Vec<f64>,
    /// Point masses at the link tips \[kg\].
    pub masses: Vec<f64>,
    /// Gravity \[m/s²\], acting along −y.
    pub gravity: f64,
}

/// One anchor instance.
#[derive(Debug, Clone, Deserialize)]
pub struct AnchorInstance {
    /// Schema tag, `toppra-anchor-instance/1`.
    pub schema: String,
    /// Instance name, e.g. `kin_n6_N500_s0`.
    pub name: String,
    /// Constraint family.
    pub family: Family,
    /// Degrees of freedom n.
    pub dof: usize,
    /// Number of stages; gridpoints are `linspace(0, 1, N + 1)`.
    #[serde(rename = "N")]
    pub n_stages: usize,
    /// Path velocity at the start.
    pub sd_start: f64,
    /// Path velocity at the end.
    pub sd_end: f64,
    /// Waypoint parameters.
    pub ss_waypoints: Vec<f64>,
    /// Waypoints (rad), one row per knot.
    pub waypoints: Vec<Vec<f64>>,
    /// Joint velocity limits, n × [lower, upper].
    pub vlim: Vec<[f64; 2]>,
    /// Joint acceleration limits (kin), n × [lower, upper].
    #[serde(default)]
    pub alim: Option<Vec<[f64; 2]>>,
    /// Joint torque limits (torq), n × [lower, upper].
    #[serde(default)]
    pub tau_lim: Option<Vec<[f64; 2]>>,
    /// The path.
    pub spline: Spline,
    /// Planar chain model (torq).
    #[serde(default)]
    pub model: Option<PlanarChain>,
}

impl AnchorInstance {
    /// Read and check an instance file (a regular file of at most [`InputKind::Anchor`]'s
    /// size limit); errors are bad input naming the file and what is wrong.
    pub fn load(path: &Path) -> Result<Self> {
        let text = read_text(path, InputKind::Anchor)?;
        Self::parse(&text)
            .with_context(|| format!("instance file {}", path.display()))
            .bad_input()
    }

    /// Parse and check instance JSON text.
    pub fn parse(text: &str) -> Result<Self> {
        let inst: AnchorInstance = serde_json::from_str(text).context(
            "not a toppra-anchor-instance/1 JSON file (see shared/anchors/instances/README.md)",
        )?;
        inst.check().context("invalid instance")?;
        Ok(inst)
    }

    fn check(&self) -> Result<()> {
        ensure!(
            self.schema == "toppra-anchor-instance/1",
            "schema is {:?}, expected \"toppra-anchor-instance/1\"",
            self.schema
        );
        let n = self.dof;
        ensure!(
            (1..=MAX_DOF).contains(&n),
            "dof = {n} is outside 1..={MAX_DOF}"
        );
        let stages = crate::input::N_STAGES;
        ensure!(
            stages.contains(&self.n_stages),
            "N = {} is outside {}..={}",
            self.n_stages,
            stages.start(),
            stages.end()
        );
        ensure!(
            self.vlim.len() == n,
            "vlim has {} rows, dof is {n}",
            self.vlim.len()
        );
        let limits = match self.family {
            Family::Kin => ("alim", self.alim.as_ref()),
            Family::Torq => ("tau_lim", self.tau_lim.as_ref()),
        };
        let Some(lim) = limits.1 else {
            bail!("family {:?} needs the field {}", self.family, limits.0)
        };
        ensure!(
            lim.len() == n,
            "{} has {} rows, dof is {n}",
            limits.0,
            lim.len()
        );
        for (name, rows) in [("vlim", &self.vlim), (limits.0, lim)] {
            for (j, [lo, hi]) in rows.iter().enumerate() {
                ensure!(
                    lo.is_finite() && hi.is_finite() && *lo <= 0.0 && *hi >= 0.0,
                    "{name}[{j}] = [{lo}, {hi}]: limits must be finite with lower ≤ 0 ≤ upper"
                );
            }
        }
        let bp = &self.spline.breakpoints;
        ensure!(bp.len() >= 2, "spline.breakpoints needs at least 2 entries");
        ensure!(
            bp.len() <= MAX_BREAKPOINTS,
            "spline.breakpoints has {} entries, at most {MAX_BREAKPOINTS} are supported",
            bp.len()
        );
        ensure!(
            bp.iter().all(|b| b.is_finite()) && bp.windows(2).all(|w| w[0] < w[1]),
            "spline.breakpoints must be finite and strictly increasing"
        );
        // The grid is linspace(0, 1, N + 1): the path must be defined on all of it.
        ensure!(
            bp[0] <= 0.0 && bp[bp.len() - 1] >= 1.0,
            "spline.breakpoints span [{}, {}], which does not cover the grid [0, 1]",
            bp[0],
            bp[bp.len() - 1]
        );
        ensure!(
            self.spline.coeffs.len() == 4,
            "spline.coeffs must have 4 rows (cubic, highest power first), has {}",
            self.spline.coeffs.len()
        );
        for (k, per_seg) in self.spline.coeffs.iter().enumerate() {
            ensure!(
                per_seg.len() == bp.len() - 1,
                "spline.coeffs[{k}] has {} segments, breakpoints imply {}",
                per_seg.len(),
                bp.len() - 1
            );
            for (seg, c) in per_seg.iter().enumerate() {
                ensure!(
                    c.len() == n,
                    "spline.coeffs[{k}][{seg}] has {} joints, dof is {n}",
                    c.len()
                );
                ensure!(
                    c.iter().all(|v| v.is_finite()),
                    "spline.coeffs[{k}][{seg}] has a value that is not a finite number"
                );
            }
        }
        if self.family == Family::Torq {
            let Some(m) = &self.model else {
                bail!("family torq needs the planar chain `model`")
            };
            ensure!(
                m.link_lengths.len() == n && m.masses.len() == n,
                "model.link_lengths and model.masses need {n} entries each"
            );
            for (key, v) in [
                ("model.link_lengths", &m.link_lengths),
                ("model.masses", &m.masses),
            ] {
                if let Some(j) = v.iter().position(|x| !(x.is_finite() && *x > 0.0)) {
                    bail!("{key}[{j}] = {} must be finite and > 0", v[j]);
                }
            }
            ensure!(
                m.gravity.is_finite() && m.gravity.abs() <= crate::input::MAX_GRAVITY,
                "model.gravity = {} is outside [-{g}, {g}] m/s²",
                m.gravity,
                g = crate::input::MAX_GRAVITY
            );
        }
        ensure!(
            self.sd_start.is_finite()
                && self.sd_end.is_finite()
                && self.sd_start >= 0.0
                && self.sd_end >= 0.0,
            "sd_start and sd_end must be finite and ≥ 0"
        );
        Ok(())
    }

    /// Gridpoints `linspace(0, 1, N + 1)`, computed as numpy does (`i · step`, last = 1).
    pub fn gridpoints(&self) -> Vec<f64> {
        let n = self.n_stages;
        let step = 1.0 / n as f64;
        (0..=n)
            .map(|i| if i == n { 1.0 } else { i as f64 * step })
            .collect()
    }

    /// The coefficients per segment as `[d][j]` (highest power first), padded with zero joints
    /// up to `D`.
    pub fn segment_coefficients<const D: usize>(&self) -> Vec<[[f64; D]; 4]> {
        let segs = self.spline.breakpoints.len() - 1;
        (0..segs)
            .map(|seg| {
                let mut c = [[0.0; D]; 4];
                for (d, row) in c.iter_mut().enumerate() {
                    for (j, v) in row.iter_mut().enumerate().take(self.dof) {
                        *v = self.spline.coeffs[d][seg][j];
                    }
                }
                c
            })
            .collect()
    }
}

/// toppra's answer for one discretization scheme.
#[derive(Debug, Clone, Deserialize)]
pub struct ReferenceOutput {
    /// Squared path velocities (N + 1).
    pub x: Vec<f64>,
    /// Path accelerations (N).
    pub u: Vec<f64>,
    /// Controllable sets (N + 1 × [lo, hi]).
    #[serde(rename = "K")]
    pub k: Vec<[f64; 2]>,
    /// Trajectory duration \[s\].
    pub duration: f64,
}

/// toppra's answers for an instance (`<name>.toppra.json`).
#[derive(Debug, Clone, Deserialize)]
pub struct Reference {
    /// The instance name.
    pub instance: String,
    /// Per scheme: `collocation`, and `interpolation` for the kin family.
    pub outputs: std::collections::BTreeMap<String, ReferenceOutput>,
}

impl Reference {
    /// Read a reference file.
    pub fn load(path: &Path) -> Result<Self> {
        let text = read_text(path, InputKind::Anchor)?;
        serde_json::from_str(&text)
            .with_context(|| format!("{} is not a toppra reference file", path.display()))
    }
}
