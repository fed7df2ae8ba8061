//! Constraints in the canonical per-gridpoint form and the stage LPs built from them.
//!
//! At gridpoint i every constraint is `lo_k ≤ a_k u + b_k x + c_k ≤ hi_k` (thesis Eq. 3.3;
//! second-order constraints such as joint accelerations and torques) plus a first-order bound
//! `0 ≤ x ≤ x_max` (joint velocities, thesis §3.3.1). R is the number of rows; rows whose bounds
//! are both infinite are inert, so a capacity larger than needed is padded with them.
//!
//! The stage-i LP is written in `(x, y)` with `y = x + 2Δu` (`x = x_i`, `y = x_{i+1}`,
//! `u = (y − x) / 2Δ`); with `α = a / 2Δ` a row becomes
//!
//! * collocation (thesis §3.2.3), row of gridpoint i at `(u, x)`:
//!   `(b − α) x + α y + c`;
//! * first-order interpolation (thesis §3.8.4), also the row of gridpoint i + 1 at
//!   `(u, x + 2Δu)`, i.e. `(a' + 2Δb') u + b' x + c'` of the thesis in `(u, x)`:
//!   `−α' x + (α' + b') y + c'`;
//!
//! and `K_{i+1}` is the box `y ∈ [K_lo, K_hi]`.

use crate::dynamics::{InverseDynamics, torque_coefficients};
use crate::lp2d::Row;
use crate::path::PathPoint;

/// Discretization scheme of the constraints over a stage.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Scheme {
    /// Constraints of gridpoint i hold at `(u_i, x_i)` (thesis §3.2.3). 2R LP rows per stage.
    Collocation,
    /// Constraints of gridpoints i and i + 1 both hold, the latter at `(u_i, x_i + 2Δu_i)`:
    /// first-order interpolation (thesis §3.8.4). 4R LP rows per stage; tighter between
    /// gridpoints.
    Interpolation,
}

/// Constraint coefficients at one gridpoint: `lo_k ≤ a_k u + b_k x + c_k ≤ hi_k` for the R rows
/// and `0 ≤ x ≤ x_max`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gridpoint<const R: usize> {
    /// Path parameter s_i.
    pub s: f64,
    /// Coefficients of u.
    pub a: [f64; R],
    /// Coefficients of x.
    pub b: [f64; R],
    /// Constant terms.
    pub c: [f64; R],
    /// First-order bound on x (`+∞` when there is none).
    pub x_max: f64,
}

impl<const R: usize> Gridpoint<R> {
    /// A gridpoint at `s` with all rows zero and no bound on x.
    pub const fn new(s: f64) -> Self {
        Gridpoint {
            s,
            a: [0.0; R],
            b: [0.0; R],
            c: [0.0; R],
            x_max: f64::INFINITY,
        }
    }
}

/// Bounds of the R rows: `lo_k ≤ a_k u + b_k x + c_k ≤ hi_k`. Infinite bounds drop the row.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RowBounds<const R: usize> {
    /// Lower bounds.
    pub lo: [f64; R],
    /// Upper bounds.
    pub hi: [f64; R],
}

impl<const R: usize> RowBounds<R> {
    /// All rows inert.
    pub const FREE: Self = RowBounds {
        lo: [f64::NEG_INFINITY; R],
        hi: [f64::INFINITY; R],
    };
}

/// Joint velocity and acceleration limits of a DOF-joint path: the `kin` problem of the TOPP-RA
/// paper (thesis §3.5, Experiment 1). Lower limits ≤ 0 ≤ upper limits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KinematicLimits<const DOF: usize> {
    /// Joint velocity lower limits [rad/s] (≤ 0).
    pub v_lo: [f64; DOF],
    /// Joint velocity upper limits [rad/s] (≥ 0).
    pub v_hi: [f64; DOF],
    /// Joint acceleration lower limits [rad/s²].
    pub a_lo: [f64; DOF],
    /// Joint acceleration upper limits [rad/s²].
    pub a_hi: [f64; DOF],
}

impl<const DOF: usize> KinematicLimits<DOF> {
    /// The acceleration rows' bounds (row j = joint j).
    pub fn row_bounds(&self) -> RowBounds<DOF> {
        RowBounds {
            lo: self.a_lo,
            hi: self.a_hi,
        }
    }

    /// Fill gridpoint `gp` from the path point `pt`: joint acceleration `q̈ = p' u + p'' x`
    /// (thesis Eq. 3.2) as rows `a = p'`, `b = p''`, `c = 0`, and the joint velocity
    /// `q̇ = p' ṡ` as [`joint_velocity_x_max`].
    pub fn fill(&self, pt: &PathPoint<DOF>, gp: &mut Gridpoint<DOF>) {
        gp.a = pt.dq;
        gp.b = pt.ddq;
        gp.c = [0.0; DOF];
        gp.x_max = joint_velocity_x_max(&pt.dq, &self.v_lo, &self.v_hi);
    }
}

/// Joint torque and velocity limits: `τ_lo ≤ τ ≤ τ_hi` in the canonical form of
/// thesis Eq. (3.5), `τ = a u + b x + c` with `a = M(p) p'`, `b = M(p) p'' + C(p, p') p'`,
/// `c = g(p)` ([`crate::dynamics::torque_coefficients`]), and `v_lo ≤ p' ṡ ≤ v_hi`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointTorqueLimits<const DOF: usize> {
    /// Joint velocity lower limits [rad/s] (≤ 0).
    pub v_lo: [f64; DOF],
    /// Joint velocity upper limits [rad/s] (≥ 0).
    pub v_hi: [f64; DOF],
    /// Joint torque lower limits \[N·m\].
    pub tau_lo: [f64; DOF],
    /// Joint torque upper limits \[N·m\].
    pub tau_hi: [f64; DOF],
}

impl<const DOF: usize> JointTorqueLimits<DOF> {
    /// The torque rows' bounds (row j = joint j).
    pub fn row_bounds(&self) -> RowBounds<DOF> {
        RowBounds {
            lo: self.tau_lo,
            hi: self.tau_hi,
        }
    }

    /// Fill gridpoint `gp` from the path point `pt` with the torque coefficients of `dynamics`
    /// (three inverse-dynamics calls) and the velocity bound.
    pub fn fill<D: InverseDynamics<DOF>>(
        &self,
        dynamics: &D,
        pt: &PathPoint<DOF>,
        gp: &mut Gridpoint<DOF>,
    ) {
        let coef = torque_coefficients(dynamics, &pt.q, &pt.dq, &pt.ddq);
        gp.a = coef.a;
        gp.b = coef.b;
        gp.c = coef.c;
        gp.x_max = joint_velocity_x_max(&pt.dq, &self.v_lo, &self.v_hi);
    }
}

/// First-order bound from joint velocity limits: `v_lo ≤ p' ṡ ≤ v_hi` with `ṡ ≥ 0` gives
/// `ṡ ≤ v_hi / p'` where `p' > 0` and `ṡ ≤ v_lo / p'` where `p' < 0`; returns the smallest
/// `ṡ_max²` (`+∞` if no joint moves). Limits must satisfy `v_lo ≤ 0 ≤ v_hi`.
pub fn joint_velocity_x_max<const DOF: usize>(
    dq: &[f64; DOF],
    v_lo: &[f64; DOF],
    v_hi: &[f64; DOF],
) -> f64 {
    let mut sd_max = f64::INFINITY;
    for j in 0..DOF {
        let sd = if dq[j] > 0.0 {
            v_hi[j] / dq[j]
        } else if dq[j] < 0.0 {
            v_lo[j] / dq[j]
        } else {
            f64::INFINITY
        };
        if sd < sd_max {
            sd_max = sd;
        }
    }
    sd_max * sd_max
}

/// The LP rows of stage i in `(x, y)`, written into `rows` (capacity 4R): for every row k with a
/// finite upper bound `(…) − hi ≤ 0`, with a finite lower bound `lo − (…) ≤ 0`; interpolation
/// adds the same for gridpoint i + 1. Returns the number of rows written. The order is the same
/// at every stage, so row indices can warm-start the next stage's LP.
#[inline]
pub(crate) fn stage_rows<const R: usize>(
    here: &Gridpoint<R>,
    next: &Gridpoint<R>,
    bounds: &RowBounds<R>,
    scheme: Scheme,
    rows: &mut [[Row; 4]; R],
) -> usize {
    let inv_2delta = 0.5 / (next.s - here.s);
    let flat = rows.as_flattened_mut();
    let mut m = 0;
    let mut push = |row: Row, m: &mut usize| {
        if let Some(slot) = flat.get_mut(*m) {
            *slot = row;
            *m += 1;
        }
    };
    for k in 0..R {
        let (lo, hi) = (bounds.lo[k], bounds.hi[k]);
        let alpha = here.a[k] * inv_2delta;
        let (cx, cy, c) = (here.b[k] - alpha, alpha, here.c[k]);
        if hi.is_finite() {
            push(Row::new(cx, cy, c - hi), &mut m);
        }
        if lo.is_finite() {
            push(Row::new(-cx, -cy, lo - c), &mut m);
        }
        if scheme == Scheme::Interpolation {
            let alpha = next.a[k] * inv_2delta;
            let (cx, cy, c) = (-alpha, alpha + next.b[k], next.c[k]);
            if hi.is_finite() {
                push(Row::new(cx, cy, c - hi), &mut m);
            }
            if lo.is_finite() {
                push(Row::new(-cx, -cy, lo - c), &mut m);
            }
        }
    }
    m
}

/// Largest ratio `usage / limit` of the stage-i constraints at `(u, x)` (and, for
/// interpolation, of gridpoint i + 1 at `(u, y)` with `y = x + 2Δu`), including the velocity
/// ratio `√(x / x_max)`. A ratio ≤ 1 means admissible. For a row with `lo < 0 < hi` the ratio is
/// `usage / hi` for positive usage and `usage / lo` for negative; for other bounds it is
/// `1 + (violation / max(|lo|, |hi|, 1))` when violated and ≤ 1 otherwise.
pub fn stage_constraint_ratio<const R: usize>(
    here: &Gridpoint<R>,
    next: &Gridpoint<R>,
    bounds: &RowBounds<R>,
    scheme: Scheme,
    u: f64,
    x: f64,
) -> f64 {
    let y = x + 2.0 * (next.s - here.s) * u;
    let mut ratio = velocity_ratio(here.x_max, x);
    for k in 0..R {
        ratio = ratio.max(row_ratio(
            here.a[k] * u + here.b[k] * x + here.c[k],
            bounds,
            k,
        ));
    }
    if scheme == Scheme::Interpolation {
        ratio = ratio.max(velocity_ratio(next.x_max, y));
        for k in 0..R {
            ratio = ratio.max(row_ratio(
                next.a[k] * u + next.b[k] * y + next.c[k],
                bounds,
                k,
            ));
        }
    }
    ratio
}

fn velocity_ratio(x_max: f64, x: f64) -> f64 {
    if x_max.is_finite() && x_max > 0.0 {
        libm::sqrt(x.max(0.0) / x_max)
    } else if x > 0.0 && x_max == 0.0 {
        f64::INFINITY
    } else {
        0.0
    }
}

fn row_ratio<const R: usize>(usage: f64, bounds: &RowBounds<R>, k: usize) -> f64 {
    let (lo, hi) = (bounds.lo[k], bounds.hi[k]);
    if lo < 0.0 && hi > 0.0 {
        if usage >= 0.0 { usage / hi } else { usage / lo }
    } else {
        let scale = lo.abs().max(hi.abs()).max(1.0);
        let scale = if scale.is_finite() { scale } else { 1.0 };
        let violation = (usage - hi).max(lo - usage);
        1.0 + violation / scale
    }
}
