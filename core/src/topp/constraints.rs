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
    /// The first-order constraints behind `x_max`, one per joint (or other first-order
    /// quantity), normalized: `w_k ṡ² ≤ 1` (joint velocities: `w_j = (p'_j / v_j)²` with the
    /// limit on the side p'_j points to; 0 where there is none). `x_max ≤ 1 / max_k w_k`. The
    /// stage interior bounds each of them on its own (a smooth function of s, where `x_max`,
    /// their minimum, has kinks where the binding joint changes); all zero: only `x_max` is
    /// known.
    pub w: [f64; R],
}

impl<const R: usize> Gridpoint<R> {
    /// Whether every coefficient is finite, every first-order row finite and ≥ 0, and `x_max`
    /// not NaN and ≥ 0 (`+∞` allowed).
    pub fn is_finite(&self) -> bool {
        // One index loop, non-short-circuiting (`&`): branch-free, so it vectorizes.
        let mut ok = self.x_max >= 0.0;
        for k in 0..R {
            let w = self.w[k];
            ok &= self.a[k].is_finite()
                & self.b[k].is_finite()
                & self.c[k].is_finite()
                & w.is_finite()
                & (w >= 0.0);
        }
        ok
    }

    /// A gridpoint at `s` with all rows zero and no bound on x.
    pub const fn new(s: f64) -> Self {
        Gridpoint {
            s,
            a: [0.0; R],
            b: [0.0; R],
            c: [0.0; R],
            x_max: f64::INFINITY,
            w: [0.0; R],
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
        joint_velocity_rows(&pt.dq, &self.v_lo, &self.v_hi, &mut gp.w);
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
        joint_velocity_rows(&pt.dq, &self.v_lo, &self.v_hi, &mut gp.w);
    }
}

/// Lower and upper limits of one joint quantity, per joint (`lo ≤ 0 ≤ hi`; `±∞` = none).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointBounds<const DOF: usize> {
    /// Lower limits.
    pub lo: [f64; DOF],
    /// Upper limits.
    pub hi: [f64; DOF],
}

impl<const DOF: usize> JointBounds<DOF> {
    /// No limit on any joint.
    pub const FREE: Self = JointBounds {
        lo: [f64::NEG_INFINITY; DOF],
        hi: [f64::INFINITY; DOF],
    };

    /// `±limit` per joint.
    pub fn symmetric(limit: [f64; DOF]) -> Self {
        JointBounds {
            lo: limit.map(|l| -l),
            hi: limit,
        }
    }
}

/// Any combination of joint velocity, acceleration and torque limits on one path: the rows
/// `lo ≤ a u + b x + c ≤ hi` of the torques (thesis Eq. 3.5, rows `0 … DOF − 1` when present)
/// and of the accelerations (thesis Eq. 3.2, the next `DOF` rows), and the velocity bound
/// `x_max` (thesis §3.3.1). Row capacity `R` must be at least [`JointConstraints::rows`]; the rest
/// is padded with inert rows, so task-space rows can follow in the same gridpoint.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointConstraints<const DOF: usize> {
    /// Joint velocities [rad/s] (`lo ≤ 0 ≤ hi`).
    pub velocity: JointBounds<DOF>,
    /// Joint accelerations [rad/s²], or none.
    pub acceleration: Option<JointBounds<DOF>>,
    /// Joint torques \[N·m\] (needs a dynamics model), or none.
    pub torque: Option<JointBounds<DOF>>,
}

impl<const DOF: usize> JointConstraints<DOF> {
    /// Rows used: `DOF` per second-order kind present.
    pub fn rows(&self) -> usize {
        DOF * (usize::from(self.torque.is_some()) + usize::from(self.acceleration.is_some()))
    }

    /// The first acceleration row (after the torque rows, if any).
    pub fn acceleration_row(&self) -> usize {
        if self.torque.is_some() { DOF } else { 0 }
    }

    /// The rows' bounds in a capacity of `R` rows (the unused ones inert), or `None` when `R`
    /// is smaller than [`Self::rows`].
    pub fn row_bounds<const R: usize>(&self) -> Option<RowBounds<R>> {
        if self.rows() > R {
            return None;
        }
        let mut b = RowBounds::<R>::FREE;
        let mut put = |first: usize, jb: &JointBounds<DOF>| {
            for j in 0..DOF {
                if let (Some(lo), Some(hi)) = (b.lo.get_mut(first + j), b.hi.get_mut(first + j)) {
                    (*lo, *hi) = (jb.lo[j], jb.hi[j]);
                }
            }
        };
        if let Some(t) = &self.torque {
            put(0, t);
        }
        if let Some(a) = &self.acceleration {
            put(self.acceleration_row(), a);
        }
        Some(b)
    }

    /// Fill gridpoint `gp` (capacity `R` ≥ [`Self::rows`], extra rows untouched) from the path
    /// point `pt`: torque coefficients of `dynamics` ([`torque_coefficients`], three inverse
    /// dynamics calls; `dynamics` may be `None` only without torque limits), acceleration rows
    /// `a = p'`, `b = p''`, `c = 0`, and [`joint_velocity_x_max`].
    pub fn fill<const R: usize, D: InverseDynamics<DOF>>(
        &self,
        dynamics: Option<&D>,
        pt: &PathPoint<DOF>,
        gp: &mut Gridpoint<R>,
    ) {
        let mut put = |first: usize, a: &[f64; DOF], b: &[f64; DOF], c: &[f64; DOF]| {
            for j in 0..DOF {
                if let (Some(ga), Some(gb), Some(gc)) = (
                    gp.a.get_mut(first + j),
                    gp.b.get_mut(first + j),
                    gp.c.get_mut(first + j),
                ) {
                    (*ga, *gb, *gc) = (a[j], b[j], c[j]);
                }
            }
        };
        if let (Some(_), Some(d)) = (&self.torque, dynamics) {
            let coef = torque_coefficients(d, &pt.q, &pt.dq, &pt.ddq);
            put(0, &coef.a, &coef.b, &coef.c);
        }
        if self.acceleration.is_some() {
            put(self.acceleration_row(), &pt.dq, &pt.ddq, &[0.0; DOF]);
        }
        gp.x_max = joint_velocity_x_max(&pt.dq, &self.velocity.lo, &self.velocity.hi);
        joint_velocity_rows(&pt.dq, &self.velocity.lo, &self.velocity.hi, &mut gp.w);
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

/// The first-order rows of joint velocity limits ([`Gridpoint::w`]): `w_j = (p'_j / v)²` with
/// `v = v_hi` where `p'_j > 0`, `v_lo` where `p'_j < 0`, 0 where the joint stands or has no
/// limit, into the first `DOF` entries of `w` (the rest untouched).
pub fn joint_velocity_rows<const DOF: usize>(
    dq: &[f64; DOF],
    v_lo: &[f64; DOF],
    v_hi: &[f64; DOF],
    w: &mut [f64],
) {
    for (j, wj) in w.iter_mut().take(DOF).enumerate() {
        let limit = if dq[j] > 0.0 {
            v_hi[j]
        } else if dq[j] < 0.0 {
            v_lo[j]
        } else {
            f64::INFINITY
        };
        let r = dq[j] / limit;
        *wj = if r.is_finite() { r * r } else { 0.0 };
    }
}

/// LP rows per constraint row in a stage: its upper and lower sides at gridpoint i, at the
/// stage's end and for the two midpoint combinations of [`stage_lp`].
pub(crate) const ROWS_PER_CONSTRAINT: usize = 8;

/// Slots per constraint row in a stage's row buffer: [`ROWS_PER_CONSTRAINT`] and two more, so
/// that the buffer's `10 R` slots also hold the stage's velocity rows (at most two per
/// first-order row, of which there are at most R).
pub(crate) const SLOTS_PER_CONSTRAINT: usize = ROWS_PER_CONSTRAINT + 2;

/// The row buffer of one stage LP.
pub(crate) type StageRows<const R: usize> = [[Row; SLOTS_PER_CONSTRAINT]; R];

/// An empty [`StageRows`].
pub(crate) const fn stage_rows_buffer<const R: usize>() -> StageRows<R> {
    [[Row::ZERO; SLOTS_PER_CONSTRAINT]; R]
}

/// One stage LP in `(x, y)` as [`stage_lp`] builds it: `m` rows in the buffer, and the stage's
/// box `0 ≤ x ≤ x_cap`, `0 ≤ y ≤ y_cap` from the velocity bounds at its ends.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct StageLp {
    /// Rows written.
    pub(crate) m: usize,
    /// Upper bound on `x = x_i`.
    pub(crate) x_cap: f64,
    /// Upper bound on `y = x_{i+1}`.
    pub(crate) y_cap: f64,
}

/// The LP rows of stage i in `(x, y)`, written into `rows`, and the box on x and y (`None`
/// past the last stage). For every row k with a finite upper bound `(…) − hi ≤ 0`, with a
/// finite lower bound `lo − (…) ≤ 0`, in this order:
///
/// * gridpoint i at `(u, x)` (collocation, thesis §3.2.3), `g₀ = (b − α) x + α y + c`;
/// * the stage's end at `(u, y)` (first-order interpolation, thesis §3.8.4, and whenever the
///   instance has [interior points](super::Instance::interior)),
///   `g₁ = −α' x + (α' + b') y + c'`, from gridpoint i + 1 or from the stage's end point;
/// * with interior points: the row at the midpoint, where `u = (y − x)/2Δ` and the squared
///   velocity is `(x + y)/2`, `g_m = (−α_m + b_m/2) x + (α_m + b_m/2) y + c_m`, enters as the
///   two combinations `g_m ± (g₀ − g₁)/2`;
/// * with interior points, last: the velocity rows of [`stage_velocity`] (below).
///
/// **Why the midpoint combinations hold the row over the whole stage.** Along the stage
/// (`s = s_i + σΔ`, u constant, `ṡ² = (1 − σ) x + σ y`) a row is a function `g(σ)` of the path
/// point. Where it is a quadratic in σ — joint accelerations `p' u + p'' ṡ²` on a cubic path
/// are, exactly — it is `(1 − σ) g₀ + σ g₁ + σ(1 − σ) κ` with `κ = 4 g_m − 2 g₀ − 2 g₁`, and
/// `(1 − σ) g₀ + σ g₁ ≤ max(g₀, g₁)`, `σ(1 − σ) ≤ 1/4`, so for `κ ≥ 0`
/// `max g ≤ max(g₀, g₁) + κ/4 = g_m + |g₀ − g₁|/2`, and for `κ < 0` `max g ≤ max(g₀, g₁)`. The
/// rows `g₀ ≤ hi`, `g₁ ≤ hi`, `g_m ± (g₀ − g₁)/2 ≤ hi` (all linear in `(x, y)`) therefore bound
/// `g` by `hi` on all of `[s_i, s_{i+1}]`; likewise for `lo`. They are tight where a limit is
/// saturated at both ends (an arc of the time-optimal profile, `g₀ = g₁`: the maximum is at
/// the midpoint). Rows that are not quadratics (torques, velocities) are quadratics up to
/// `O(Δ³)`; [`super::continuous`] checks what remains and refines the grid where it matters.
///
/// **Velocity.** The box `x ≤ x_max,i`, `y ≤ x_max` at the stage's end holds the velocity at
/// the ends; inside, [`stage_velocity`] bounds each joint's velocity by caps on the box (or,
/// where its bound varies wildly, two rows).
///
/// The row order is the same at every stage, so row indices can warm-start the next stage's
/// LP.
#[inline]
pub(crate) fn stage_lp<const R: usize>(
    instance: &super::Instance<'_, R>,
    i: usize,
    rows: &mut StageRows<R>,
) -> Option<StageLp> {
    let here = instance.grid.get(i)?;
    let next = instance.grid.get(i + 1)?;
    let interior = instance.stage_points(i);
    let end = interior.map_or(next, |p| p.end);
    let bounds = instance.bounds;
    let inv_2delta = 0.5 / (next.s - here.s);
    let with_end = instance.scheme == Scheme::Interpolation || interior.is_some();
    let flat = rows.as_flattened_mut();
    let mut m = 0;
    let mut push = |g: Row, lo: f64, hi: f64| {
        if hi.is_finite()
            && let Some(slot) = flat.get_mut(m)
        {
            *slot = Row::new(g.a, g.b, g.c - hi);
            m += 1;
        }
        if lo.is_finite()
            && let Some(slot) = flat.get_mut(m)
        {
            *slot = Row::new(-g.a, -g.b, lo - g.c);
            m += 1;
        }
    };
    for k in 0..R {
        let (lo, hi) = (bounds.lo[k], bounds.hi[k]);
        if !lo.is_finite() && !hi.is_finite() {
            continue;
        }
        let at = |g: &Gridpoint<R>| Row::new(g.a[k], g.b[k], g.c[k]);
        let forms = stage_forms(
            at(here),
            with_end.then(|| at(end)),
            interior.map(|p| at(p.mid)),
            inv_2delta,
        );
        for g in forms.into_iter().flatten() {
            push(g, lo, hi);
        }
    }
    let (x_cap, y_cap) = match interior {
        Some(p) => stage_velocity(here, p.mid, end, |row| {
            if let Some(slot) = flat.get_mut(m) {
                *slot = row;
                m += 1;
            }
        }),
        None => (here.x_max, end.x_max),
    };
    Some(StageLp { m, x_cap, y_cap })
}

/// The stage-LP forms in `(x, y)` of one row `a u + b x + c`, given by its coefficients (as a
/// [`Row`] `(a, b, c)`) at the stage's start, at its end (`None`: collocation without interior
/// points) and at its midpoint (`None`: no interior points), with `inv_2delta = 1/(2Δ)`:
/// `g₀`, `g₁` and the midpoint combinations `g_m ± (g₀ − g₁)/2` of [`stage_lp`], in this
/// order. Each is to be bounded by the row's limits.
#[inline]
pub(crate) fn stage_forms(
    here: Row,
    end: Option<Row>,
    mid: Option<Row>,
    inv_2delta: f64,
) -> [Option<Row>; 4] {
    let alpha = here.a * inv_2delta;
    let g0 = Row::new(here.b - alpha, alpha, here.c);
    let Some(end) = end else {
        return [Some(g0), None, None, None];
    };
    let alpha = end.a * inv_2delta;
    let g1 = Row::new(-alpha, alpha + end.b, end.c);
    let Some(mid) = mid else {
        return [Some(g0), Some(g1), None, None];
    };
    let alpha = mid.a * inv_2delta;
    let half_b = 0.5 * mid.b;
    let gm = Row::new(half_b - alpha, half_b + alpha, mid.c);
    let d = half_difference(g0, g1);
    [
        Some(g0),
        Some(g1),
        Some(Row::new(gm.a + d.a, gm.b + d.b, gm.c + d.c)),
        Some(Row::new(gm.a - d.a, gm.b - d.b, gm.c - d.c)),
    ]
}

/// `(g₀ − g₁)/2`, coefficient by coefficient.
#[inline]
fn half_difference(g0: Row, g1: Row) -> Row {
    Row::new(
        0.5 * (g0.a - g1.a),
        0.5 * (g0.b - g1.b),
        0.5 * (g0.c - g1.c),
    )
}

/// The velocity part of a stage with interior points: the caps `(x_cap, y_cap)` on x and y,
/// and the velocity rows it needs, passed to `row` (at most two per first-order row; the
/// stage buffer's spare `2R` slots hold them). Each first-order row of the gridpoints
/// ([`Gridpoint::w`]: a joint's velocity, smooth along the stage) is bounded on its own by
/// [`velocity_part`] from its bound `X = 1/w` at the stage's start, midpoint and end; without
/// first-order rows (a grid built with `x_max` only) the combined `x_max` is. The caps include
/// the ends' `x_max`.
#[inline]
pub fn stage_velocity<const R: usize>(
    here: &Gridpoint<R>,
    mid: &Gridpoint<R>,
    end: &Gridpoint<R>,
    mut row: impl FnMut(Row),
) -> (f64, f64) {
    let (mut x_cap, mut y_cap) = (here.x_max, end.x_max);
    let mut apply = |part: (f64, f64, [Option<Row>; 2]), row: &mut dyn FnMut(Row)| {
        x_cap = x_cap.min(part.0);
        y_cap = y_cap.min(part.1);
        for r in part.2.into_iter().flatten() {
            row(r);
        }
    };
    let any_rows = (0..R).any(|k| here.w[k] > 0.0 || mid.w[k] > 0.0 || end.w[k] > 0.0);
    if !any_rows {
        apply(velocity_part(here.x_max, mid.x_max, end.x_max), &mut row);
        return (x_cap.max(0.0), y_cap.max(0.0));
    }
    // A first-order row whose bound stays above twice the box's cannot bind in the stage.
    let reach = here.x_max.max(end.x_max);
    let bound = |w: f64| if w > 0.0 { 1.0 / w } else { f64::INFINITY };
    for k in 0..R {
        let (w0, wm, w1) = (here.w[k], mid.w[k], end.w[k]);
        if w0.max(wm).max(w1) * reach < 0.5 {
            continue;
        }
        apply(velocity_part(bound(w0), bound(wm), bound(w1)), &mut row);
    }
    (x_cap.max(0.0), y_cap.max(0.0))
}

/// A velocity bound that varies by more than this factor over a stage is not modelled by a
/// quadratic in the stage's velocity caps (see [`velocity_part`]).
pub(crate) const VELOCITY_MODEL_RANGE: f64 = 4.0;

/// One velocity bound over a stage: `(x_cap, y_cap, rows)` from its values `x0`, `xm`, `x1` on
/// `ṡ²` at the stage's start, midpoint and end.
///
/// Where the three are finite and within a factor of 4 of each other (`VELOCITY_MODEL_RANGE`), the bound
/// `X(σ)` is modelled by the quadratic through them, `ṡ²(σ)` is linear, and `ṡ² ≤ X` on the
/// whole stage follows from two caps: for `X` concave along the stage
/// (`κ = 4 X_m − 2 X₀ − 2 X₁ ≥ 0`) the chord lies below it, `x ≤ X₀`, `y ≤ X₁`; for `X` convex
/// its tangent at the midpoint, `X_m + (X₁ − X₀)(σ − 1/2)`, lies below it, so
/// `x ≤ X_m − (X₁ − X₀)/2`, `y ≤ X_m + (X₁ − X₀)/2` (and the ends' own bounds). Both are box
/// bounds, tight where the velocity limit is an arc of the profile.
///
/// Elsewhere (the joint's `p′` passing near zero makes `X ∝ 1/p′²` vary wildly) the bound is
/// the row `r(σ) = W(σ) ṡ²(σ) − 1 ≤ 0` with `W = 1/X` (0 where nothing bounds it), linear in
/// `(x, y)` at every σ, certified by the midpoint combinations `r_m ± (r₀ − r₁)/2 ≤ 0` as the
/// other rows are: `(W_m + W₀)/2 x + (W_m − W₁)/2 y ≤ 1`, `(W_m − W₀)/2 x + (W_m + W₁)/2 y ≤ 1`
/// (conservative where it binds; [`super::continuous`] splits such stages).
#[inline]
pub fn velocity_part(x0: f64, xm: f64, x1: f64) -> (f64, f64, [Option<Row>; 2]) {
    let finite = x0.is_finite() && xm.is_finite() && x1.is_finite();
    let (lo, hi) = (x0.min(xm).min(x1), x0.max(xm).max(x1));
    if finite && lo > 0.0 && hi <= VELOCITY_MODEL_RANGE * lo {
        let kappa = 4.0 * xm - 2.0 * x0 - 2.0 * x1;
        if kappa >= 0.0 {
            return (x0, x1, [None, None]);
        }
        let half_slope = 0.5 * (x1 - x0);
        let x_cap = x0.min(xm - half_slope).max(0.0);
        let y_cap = x1.min(xm + half_slope).max(0.0);
        return (x_cap, y_cap, [None, None]);
    }
    let w = |x: f64| if x.is_finite() { 1.0 / x } else { 0.0 };
    let (w0, wm, w1) = (w(x0), w(xm), w(x1));
    let rows = if !(w0.is_finite() && wm.is_finite() && w1.is_finite())
        || (w0 == 0.0 && wm == 0.0 && w1 == 0.0)
    {
        [None, None]
    } else {
        [
            Some(Row::new(0.5 * (wm + w0), 0.5 * (wm - w1), -1.0)),
            Some(Row::new(0.5 * (wm - w0), 0.5 * (wm + w1), -1.0)),
        ]
    };
    (x0, x1, rows)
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

pub(crate) fn row_ratio<const R: usize>(usage: f64, bounds: &RowBounds<R>, k: usize) -> f64 {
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
