//! The summary figures of a table, computed from its bytes (and, for the limits that are
//! active, a robot model whose hash matches the table's). `toptrack plan` prints them after
//! writing and `toptrack inspect` prints them from the file: one struct, one printer, so the
//! two always agree.

use std::fmt::Write as _;

use anyhow::{Result, bail};
use serde::Serialize;
use toptrack_core::dynamics::Robot;
use toptrack_core::table::TableView;
use toptrack_core::topp::Scheme;

use crate::plan::{UNLIMITED_VELOCITY, X_CAP};
use crate::problem::limit_ratio;
use crate::table_io::hex;
use crate::urdf::UrdfChain;
use crate::with_dof_capacity;

/// A joint counts as saturated at a gridpoint when `|usage| ≥ (1 − ACTIVE_TOL) · limit`.
pub const ACTIVE_TOL: f64 = 1e-3;

/// Inverse dynamics of a robot whose model hash is known, behind a `dyn` (any dof).
pub struct ModelRef<'a> {
    /// Hash of the model ([`Robot::model_hash`]).
    pub hash: [u8; 32],
    /// Joints.
    pub dof: usize,
    /// What to call it.
    pub label: String,
    /// The moving joints' names (URDF order).
    pub joint_names: Vec<String>,
    /// τ = ID(q, q̇, q̈).
    #[allow(clippy::type_complexity)]
    pub inverse_dynamics: Box<dyn Fn(&[f64], &[f64], &[f64]) -> Vec<f64> + 'a>,
}

impl std::fmt::Debug for ModelRef<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ModelRef")
            .field("hash", &hex(&self.hash))
            .field("label", &self.label)
            .finish()
    }
}

/// A [`ModelRef`] of a core robot.
pub fn resolve_model<'a, const D: usize>(
    robot: &'a Robot<D>,
    label: &str,
    joint_names: &[String],
) -> ModelRef<'a> {
    ModelRef {
        hash: robot.model_hash(),
        dof: D,
        label: label.to_string(),
        joint_names: joint_names.to_vec(),
        inverse_dynamics: Box::new(move |q, qd, qdd| {
            let arr = |v: &[f64]| -> [f64; D] { core::array::from_fn(|j| v[j]) };
            robot
                .inverse_dynamics(&arr(q), &arr(qd), &arr(qdd))
                .to_vec()
        }),
    }
}

/// A [`ModelRef`] of a URDF chain under the gravity vector `gravity` \[m/s²\] (base frame;
/// owning its model).
pub fn chain_model(chain: &UrdfChain, gravity: [f64; 3], label: &str) -> Result<ModelRef<'static>> {
    let dof = chain.dof();
    with_dof_capacity!(dof, D => {
        if D != dof {
            bail!("robot {label} has {dof} moving joints; at most 8 are supported");
        }
        let robot: Robot<D> = chain
            .robot::<D>(gravity)
            .map_err(|e| anyhow::anyhow!("robot {label}: {e}"))?;
        let hash = robot.model_hash();
        Ok(ModelRef {
            hash,
            dof,
            label: label.to_string(),
            joint_names: chain.joint_names.clone(),
            inverse_dynamics: Box::new(move |q, qd, qdd| {
                let arr = |v: &[f64]| -> [f64; D] { core::array::from_fn(|j| v[j]) };
                robot.inverse_dynamics(&arr(q), &arr(qd), &arr(qdd)).to_vec()
            }),
        })
    }, else bail!("robot {label} has {dof} moving joints; at most 8 are supported"))
}

/// The shipped robot models (built-in URDFs) under `gravity` (a table's): the candidates
/// `toptrack inspect` tries when no `--robot` is given.
pub fn shipped_models(gravity: [f64; 3]) -> Vec<ModelRef<'static>> {
    const SHIPPED: [(&str, &str); 3] = [
        (
            "denso_vs060.urdf",
            include_str!("../models/denso_vs060.urdf"),
        ),
        ("ur5e.urdf", include_str!("../models/ur5e.urdf")),
        ("panda.urdf", include_str!("../models/panda.urdf")),
    ];
    let mut out = Vec::new();
    for (name, text) in SHIPPED {
        let Ok(chain) = crate::urdf::parse_str(text) else {
            continue;
        };
        if let Ok(m) = chain_model(&chain, gravity, &format!("shipped {name}")) {
            out.push(m);
        }
    }
    out
}

/// Per-joint use of the limits along the nominal profile, at the gridpoints.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct JointUsage {
    /// Joint index.
    pub joint: usize,
    /// Largest |τ| / limit.
    pub torque_max_ratio: f64,
    /// Gridpoints where the torque limit is saturated (within [`ACTIVE_TOL`]).
    pub torque_saturated: usize,
    /// Largest |q̇| / limit (0 without a velocity limit).
    pub velocity_max_ratio: f64,
    /// Gridpoints where the velocity limit is saturated.
    pub velocity_saturated: usize,
}

/// Sizes of the nominal and robust controllable sets.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SetSizes {
    /// Mean `K_hi − K_lo` of the nominal sets.
    pub nominal_mean_width: f64,
    /// Mean width of the robust sets.
    pub robust_mean_width: f64,
    /// Mean of robust width / nominal width (gridpoints with nominal width > 0).
    pub mean_width_ratio: f64,
    /// Smallest such ratio.
    pub min_width_ratio: f64,
    /// s where it is smallest.
    pub min_width_ratio_s: f64,
    /// Gridpoints where the nominal profile x* lies outside the robust set (the tracker
    /// cannot follow the nominal profile there; it stays inside the robust sets).
    pub nominal_outside_robust: usize,
    /// Gridpoints whose upper end is the finite cap (nothing bounds the velocity there).
    pub capped: usize,
}

/// The figures of a table (what `plan` printed and `inspect` prints).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TableSummary {
    /// Format version.
    pub format_version: u32,
    /// File length in bytes.
    pub file_bytes: usize,
    /// CRC-32C (hex).
    pub crc32c: String,
    /// Joints.
    pub dof: usize,
    /// Stages N.
    #[serde(rename = "N")]
    pub n_stages: usize,
    /// Path segments m.
    pub path_segments: usize,
    /// `[s_0, s_N]`.
    pub s_range: [f64; 2],
    /// Discretization scheme.
    pub scheme: &'static str,
    /// Nominal time-optimal duration \[s\].
    pub duration_s: Option<f64>,
    /// Perturbation radius (the largest over the joints).
    #[serde(rename = "R")]
    pub radius: f64,
    /// Perturbation radius of each torque row.
    #[serde(rename = "R_per_row")]
    pub radius_per_row: Vec<f64>,
    /// What R covers, when the planner derived it (`plan --error-radius / --payload-kg`);
    /// `null` for a radius given as `--R`.
    pub coverage: Option<CoverageSummary>,
    /// The suction-cup grasp the table's profile and its tracking law keep (absent without).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub grasp: Option<GraspSummary>,
    /// K_p per joint.
    pub kp: Vec<f64>,
    /// K_d per joint.
    pub kd: Vec<f64>,
    /// Torque limits `[lo, hi]` per joint \[N·m\].
    pub torque_limits: Vec<[f64; 2]>,
    /// Velocity limits per joint \[rad/s\], `null` where unlimited.
    pub velocity_limits: Vec<Option<[f64; 2]>>,
    /// Largest nominal ṡ.
    pub sd_nominal_max: f64,
    /// Set sizes (`null` without robust sets).
    pub sets: Option<SetSizes>,
    /// Gravity of the robot model, base frame \[m/s²\].
    pub gravity: [f64; 3],
    /// Robot model hash (hex).
    pub robot_hash: String,
    /// Planning inputs hash (hex).
    pub inputs_hash: String,
    /// Limits active along the nominal profile, when a robot model with the table's hash
    /// was at hand.
    pub limits_active: Option<Vec<JointUsage>>,
}

/// A table's grasp ([`toptrack_core::table::GraspView`]).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GraspSummary {
    /// The cup's link (joint index).
    pub link: usize,
    /// The object's centre of mass in that link \[m\].
    pub com_in_link_m: [f64; 3],
    /// The object's mass \[kg\].
    pub mass_kg: f64,
    /// Facets of the wrench polytope.
    pub facets: usize,
}

/// What the radii of a table cover ([`toptrack_core::table::CoverageView`]).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CoverageSummary {
    /// The admissible tracking error norm \[rad\].
    pub error_radius_rad: f64,
    /// The error-rate radius \[rad/s\].
    pub error_rate_radius_rad_s: f64,
    /// The unknown payload at the flange \[kg\].
    pub payload_kg: f64,
    /// The ball added to each bound (`--R`).
    pub base_radius: f64,
    /// `(|u|, x)` at which the covering ellipsoids are tight.
    pub operating_point: [f64; 2],
    /// Per torque row, the bounds `[|Δ_a|, |Δ_b|, |Δ_c|]` (thesis Eq. 6.15).
    pub row_bounds: Vec<[f64; 3]>,
}

/// p, p', p'' of the table's path at s, for any dof (Horner, highest power first).
pub fn eval_path(view: &TableView<'_>, s: f64) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let dof = view.dof();
    let bp = view.breakpoints();
    let m = view.n_segments();
    let mut k = 0;
    while k + 1 < m && bp.get(k + 1).is_some_and(|b| b <= s) {
        k += 1;
    }
    let h = s - bp.get(k).unwrap_or(0.0);
    let coef = view.coefficients();
    let c = |d: usize, j: usize| coef.get((4 * k + d) * dof + j).unwrap_or(0.0);
    let mut q = vec![0.0; dof];
    let mut dq = vec![0.0; dof];
    let mut ddq = vec![0.0; dof];
    for j in 0..dof {
        let (c0, c1, c2, c3) = (c(0, j), c(1, j), c(2, j), c(3, j));
        q[j] = ((c0 * h + c1) * h + c2) * h + c3;
        dq[j] = (3.0 * c0 * h + 2.0 * c1) * h + c2;
        ddq[j] = 6.0 * c0 * h + 2.0 * c1;
    }
    (q, dq, ddq)
}

/// Joint torques τ = ID(p, p' ṡ, p'' ṡ² + p' s̈) along the nominal profile at the gridpoints
/// `i < N` with the stage's `(x*_i, u*_i)` — the pairs the collocation rows constrain (at s_N
/// no stage starts): `[gridpoint][joint]`.
pub fn nominal_torques(view: &TableView<'_>, model: &ModelRef<'_>) -> Vec<Vec<f64>> {
    let n = view.n_stages();
    (0..n)
        .map(|i| {
            let s = view.s(i).unwrap_or(0.0);
            let x = view.x_nominal(i).unwrap_or(0.0).max(0.0);
            let u = view.u_nominal(i).unwrap_or(0.0);
            let (q, dq, ddq) = eval_path(view, s);
            let sd = x.sqrt();
            let qd: Vec<f64> = dq.iter().map(|d| d * sd).collect();
            let qdd: Vec<f64> = ddq.iter().zip(&dq).map(|(dd, d)| dd * x + d * u).collect();
            (model.inverse_dynamics)(&q, &qd, &qdd)
        })
        .collect()
}

fn velocity_limited(hi: f64) -> bool {
    hi < UNLIMITED_VELOCITY
}

impl TableSummary {
    /// The figures of `view`; `model`, when its hash is the table's, adds the limits active.
    /// Errors when `model` is given but hashes differently.
    pub fn from_view(view: &TableView<'_>, model: Option<&ModelRef<'_>>) -> Result<Self> {
        let dof = view.dof();
        let n = view.n_stages();
        let tl = view.torque_limits();
        let vl = view.velocity_limits();
        let torque_limits: Vec<[f64; 2]> = (0..dof)
            .map(|j| [tl.lo.get(j).unwrap_or(0.0), tl.hi.get(j).unwrap_or(0.0)])
            .collect();
        let velocity_limits: Vec<Option<[f64; 2]>> = (0..dof)
            .map(|j| {
                let (lo, hi) = (vl.lo.get(j).unwrap_or(0.0), vl.hi.get(j).unwrap_or(0.0));
                velocity_limited(hi).then_some([lo, hi])
            })
            .collect();
        let sd_nominal_max = view
            .section(toptrack_core::table::Section::XNominal)
            .iter()
            .fold(0.0_f64, |a, x| a.max(x.max(0.0).sqrt()));

        let sets = view.robust_sets().map(|rk| {
            let k = view.controllable_sets();
            let mut sizes = SetSizes {
                nominal_mean_width: 0.0,
                robust_mean_width: 0.0,
                mean_width_ratio: 0.0,
                min_width_ratio: f64::INFINITY,
                min_width_ratio_s: f64::NAN,
                nominal_outside_robust: 0,
                capped: 0,
            };
            let mut ratio_count = 0usize;
            for (i, (kn, kr)) in k.iter().zip(rk.iter()).enumerate() {
                if kn.hi >= X_CAP {
                    sizes.capped += 1;
                    continue;
                }
                let (wn, wr) = (kn.hi - kn.lo, kr.hi - kr.lo);
                sizes.nominal_mean_width += wn;
                sizes.robust_mean_width += wr;
                if wn > 0.0 {
                    let r = wr / wn;
                    sizes.mean_width_ratio += r;
                    ratio_count += 1;
                    if r < sizes.min_width_ratio {
                        sizes.min_width_ratio = r;
                        sizes.min_width_ratio_s = view.s(i).unwrap_or(f64::NAN);
                    }
                }
                if let Some(x) = view.x_nominal(i)
                    && !kr.contains(x)
                {
                    sizes.nominal_outside_robust += 1;
                }
            }
            let counted = (n + 1 - sizes.capped).max(1) as f64;
            sizes.nominal_mean_width /= counted;
            sizes.robust_mean_width /= counted;
            sizes.mean_width_ratio /= ratio_count.max(1) as f64;
            sizes
        });

        let limits_active = match model {
            None => None,
            Some(m) => {
                if m.hash != *view.model_hash() {
                    bail!(
                        "the table was planned for robot hash {}, the model {} hashes to {}",
                        hex(view.model_hash()),
                        m.label,
                        hex(&m.hash)
                    );
                }
                let taus = nominal_torques(view, m);
                let mut usage: Vec<JointUsage> = (0..dof)
                    .map(|joint| JointUsage {
                        joint,
                        torque_max_ratio: 0.0,
                        torque_saturated: 0,
                        velocity_max_ratio: 0.0,
                        velocity_saturated: 0,
                    })
                    .collect();
                for (i, tau) in taus.iter().enumerate() {
                    let s = view.s(i).unwrap_or(0.0);
                    let sd = view.x_nominal(i).unwrap_or(0.0).max(0.0).sqrt();
                    let (_, dq, _) = eval_path(view, s);
                    for (j, u) in usage.iter_mut().enumerate() {
                        let [lo, hi] = torque_limits[j];
                        let r = limit_ratio(tau[j], lo, hi);
                        u.torque_max_ratio = u.torque_max_ratio.max(r);
                        if r >= 1.0 - ACTIVE_TOL {
                            u.torque_saturated += 1;
                        }
                        if let Some([vlo, vhi]) = velocity_limits[j] {
                            let r = limit_ratio(dq[j] * sd, vlo, vhi);
                            u.velocity_max_ratio = u.velocity_max_ratio.max(r);
                            if r >= 1.0 - ACTIVE_TOL {
                                u.velocity_saturated += 1;
                            }
                        }
                    }
                }
                Some(usage)
            }
        };

        Ok(TableSummary {
            format_version: view.format_version(),
            file_bytes: view.as_bytes().len(),
            crc32c: format!("{:08x}", view.crc()),
            dof,
            n_stages: n,
            path_segments: view.n_segments(),
            s_range: [view.s(0).unwrap_or(f64::NAN), view.s(n).unwrap_or(f64::NAN)],
            scheme: match view.scheme() {
                Scheme::Collocation => "collocation",
                Scheme::Interpolation => "interpolation",
            },
            duration_s: view.duration_s(),
            radius: view.radius().iter().fold(0.0, f64::max),
            radius_per_row: view.radius().iter().collect(),
            coverage: view.coverage().map(|c| CoverageSummary {
                error_radius_rad: c.error_radius_rad,
                error_rate_radius_rad_s: c.error_rate_radius_rad_s,
                payload_kg: c.payload_kg,
                base_radius: c.base_radius,
                operating_point: [c.operating_point.0, c.operating_point.1],
                row_bounds: (0..dof).filter_map(|k| c.row(k)).collect(),
            }),
            grasp: view.grasp().map(|g| GraspSummary {
                link: g.frame.link,
                com_in_link_m: g.frame.offset.0,
                mass_kg: g.object.mass,
                facets: g.n_facets(),
            }),
            kp: view.kp().iter().collect(),
            kd: view.kd().iter().collect(),
            torque_limits,
            velocity_limits,
            sd_nominal_max,
            sets,
            gravity: view.gravity(),
            robot_hash: hex(view.model_hash()),
            inputs_hash: hex(view.inputs_hash()),
            limits_active,
        })
    }

    /// The figures as text, one item per line (deterministic: the same table gives the same
    /// text).
    pub fn render(&self) -> String {
        let mut o = String::new();
        let list = |v: &[f64]| {
            v.iter()
                .map(|x| format!("{x}"))
                .collect::<Vec<_>>()
                .join(", ")
        };
        let _ = writeln!(
            o,
            "table: format v{}, {} bytes, CRC-32C {}",
            self.format_version, self.file_bytes, self.crc32c
        );
        let _ = writeln!(
            o,
            "  dof {}, N {} stages, {} path segments, s ∈ [{}, {}], {}",
            self.dof,
            self.n_stages,
            self.path_segments,
            self.s_range[0],
            self.s_range[1],
            self.scheme
        );
        match self.duration_s {
            Some(d) => {
                let _ = writeln!(o, "  duration            {d:.6} s (nominal, time-optimal)");
            }
            None => {
                let _ = writeln!(o, "  duration            (not stored)");
            }
        }
        let _ = writeln!(
            o,
            "  max path velocity   ṡ = {:.6} 1/s",
            self.sd_nominal_max
        );
        match &self.coverage {
            None => {
                let _ = writeln!(
                    o,
                    "  R                   {} (given; plan with --error-radius / --payload-kg to \
                     derive it from what it must cover)",
                    self.radius
                );
            }
            Some(c) => {
                let _ = writeln!(
                    o,
                    "  R per torque row    {} (derived)",
                    self.radius_per_row
                        .iter()
                        .map(|r| format!("{r:.4}"))
                        .collect::<Vec<_>>()
                        .join(", ")
                );
                let _ = writeln!(
                    o,
                    "  R covers            tracking error ‖e‖ ≤ {} rad, ‖ė‖ ≤ {:.4} rad/s; an \
                     unknown payload at the flange ≤ {} kg; and a ball of radius {} (--R)",
                    c.error_radius_rad, c.error_rate_radius_rad_s, c.payload_kg, c.base_radius
                );
                let _ = writeln!(
                    o,
                    "                      joint  |Δa| ≤      |Δb| ≤      |Δc| ≤ [N·m]  \
                     (|Δc| / τ_max)"
                );
                for (j, [a, b, cc]) in c.row_bounds.iter().enumerate() {
                    let tau_max = self
                        .torque_limits
                        .get(j)
                        .map_or(f64::NAN, |[lo, hi]| hi.min(-lo));
                    let _ = writeln!(
                        o,
                        "                      {j:>5}  {a:<10.4}  {b:<10.4}  {cc:<10.4}  ({:.1} %)",
                        100.0 * cc / tau_max
                    );
                }
            }
        }
        if let Some(g) = &self.grasp {
            let _ = writeln!(
                o,
                "  grasp               {} kg on link {} (centre of mass at {:?} m), a wrench \
                 polytope of {} facets kept by the profile and every tick of the law",
                g.mass_kg, g.link, g.com_in_link_m, g.facets
            );
        }
        let _ = writeln!(
            o,
            "  gains               K_p [{}], K_d [{}]",
            list(&self.kp),
            list(&self.kd)
        );
        let tau: Vec<String> = self
            .torque_limits
            .iter()
            .map(|[lo, hi]| {
                if -lo == *hi {
                    format!("±{hi}")
                } else {
                    format!("[{lo}, {hi}]")
                }
            })
            .collect();
        let _ = writeln!(o, "  torque limits       {} N·m", tau.join(", "));
        if self.velocity_limits.iter().all(Option::is_none) {
            let _ = writeln!(o, "  velocity limits     none");
        } else {
            let v: Vec<String> = self
                .velocity_limits
                .iter()
                .map(|l| match l {
                    Some([lo, hi]) if -lo == *hi => format!("±{hi:.4}"),
                    Some([lo, hi]) => format!("[{lo:.4}, {hi:.4}]"),
                    None => "none".to_string(),
                })
                .collect();
            let _ = writeln!(o, "  velocity limits     {} rad/s", v.join(", "));
        }
        match &self.sets {
            Some(s) => {
                let _ = writeln!(
                    o,
                    "  sets (mean width)   nominal K {:.6}, robust K {:.6}; robust/nominal mean \
                     {:.4}, min {:.4} at s = {:.4}",
                    s.nominal_mean_width,
                    s.robust_mean_width,
                    s.mean_width_ratio,
                    s.min_width_ratio,
                    s.min_width_ratio_s
                );
                let _ = writeln!(
                    o,
                    "                      nominal profile outside robust K at {} of {} \
                     gridpoints; {} capped (unbounded) sets",
                    s.nominal_outside_robust,
                    self.n_stages + 1,
                    s.capped
                );
            }
            None => {
                let _ = writeln!(o, "  sets                nominal only (no robust sets)");
            }
        }
        match &self.limits_active {
            Some(usage) => {
                let _ = writeln!(
                    o,
                    "  limits active       (nominal profile (x*_i, u*_i) at the {} gridpoints \
                     s_i < s_N; saturated = within {} of the limit)",
                    self.n_stages, ACTIVE_TOL
                );
                for u in usage {
                    let _ = write!(
                        o,
                        "    joint {}: torque max {:.4} of limit, saturated at {} gridpoints",
                        u.joint, u.torque_max_ratio, u.torque_saturated
                    );
                    if self.velocity_limits[u.joint].is_some() {
                        let _ = write!(
                            o,
                            "; velocity max {:.4}, saturated at {}",
                            u.velocity_max_ratio, u.velocity_saturated
                        );
                    }
                    o.push('\n');
                }
            }
            None => {
                let _ = writeln!(
                    o,
                    "  limits active       unknown (no robot model with this hash; give --robot)"
                );
            }
        }
        let [gx, gy, gz] = self.gravity;
        let _ = writeln!(o, "  gravity             ({gx}, {gy}, {gz}) m/s²");
        let _ = writeln!(o, "  robot model hash    {}", self.robot_hash);
        let _ = writeln!(o, "  inputs hash         {}", self.inputs_hash);
        o
    }
}
