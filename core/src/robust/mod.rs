//! Robust controllable sets (thesis §6.3.2, Eq. 6.13–6.20, Prop. 5–7).
//!
//! # Problem
//!
//! The torque rows `lo_k ≤ a_k u + b_k x + c_k ≤ hi_k` of a stage (thesis Eq. 6.14) hold with
//! perturbed coefficients `â = a + Δ_a`, `b̂ = b + Δ_b`, `ĉ = c + Δ_c`,
//! `‖(Δ_a, Δ_b, Δ_c)‖₂ ≤ R_k` (Eq. 6.15–6.16). A pair `(u, x)` satisfies every realization iff
//! it satisfies the two second-order cone rows (Eq. 6.18–6.20)
//!
//! ```text
//! a u + b x + c + R_k ‖(u, x, 1)‖₂ ≤ hi_k,      a u + b x + c − R_k ‖(u, x, 1)‖₂ ≥ lo_k.
//! ```
//!
//! The robust one-step set `Q_i(𝕀)` is the set of `x ∈ [0, x_max,i]` with a u that satisfies
//! all robust rows of stage i and `x + 2Δ_i u ∈ 𝕀` (Eq. 6.13); it is an interval (Prop. 7). The
//! robust controllable sets are `K_N = X_f`, `K_i = Q_i(K_{i+1})` (Eq. 6.17), and any law that
//! keeps `x_{i+1} ∈ K_{i+1}` is robust feasible (Prop. 5).
//!
//! Both discretization schemes of TOPP-RA are supported ([`Scheme`]): collocation (the rows of
//! gridpoint i at `(u, x)`), and first-order interpolation, which adds the rows of gridpoint
//! i + 1 at `(u, y)` with `y = x + 2Δu` (thesis §3.8.4), robustified with `‖(u, y, 1)‖₂`.
//!
//! **Ellipsoidal option.** [`Perturbation::weight`] gives each row a diagonal
//! `W_k = diag(w_u, w_x, w_1)`; the robust term becomes `R_k ‖W_k (u, x, 1)‖₂`, which is the
//! worst case over perturbations in the ellipsoid `‖W_k⁻¹ Δ‖₂ ≤ R_k` (semi-axes `R_k w_u`,
//! `R_k w_x`, `R_k w_1`; a zero weight means that coefficient is not perturbed). `None` is the
//! ball of the thesis, `W = I`.
//!
//! # Method: closed-form u-intervals and a bracketing root finder in x (no LP, no SOCP)
//!
//! 1. For a fixed x every robust row is convex in u; completing the square turns it into
//!    `α v + R √(v² + ρ²) ≤ h` whose solution set is an interval or a half-line in closed
//!    form (roots of a quadratic in cancellation-free form; `R = 0`, `α = 0`, `R ≥ |α|`,
//!    zero discriminant handled explicitly) — [`RobustStage::u_interval`],
//!    [`robust_u_interval`]. O(rows), used per control tick.
//! 2. The feasible x are `{gap(x) ≤ 0}`, `gap = max lower ends − min upper ends`, convex on the
//!    rows' common x-domain (also closed form). A feasible point is taken from `x = 0`, the
//!    target's ends and middle, else golden-section minimization of the gap.
//! 3. Each end of `Q_i` is bracketed between a feasible and an infeasible x and refined by
//!    Illinois regula falsi with a bisection safeguard; only points *verified feasible* replace
//!    the inner end, and the inner end is returned.
//!
//! **Error bound.** Each returned end is a point at which the closed-form check found a
//! feasible u, and it lies within `X_REL_TOL · |x| + X_ABS_TOL` (= 1e-12 relative + 1e-14
//! absolute, [`X_REL_TOL`], [`X_ABS_TOL`]) of the exact end on the inside. The sets are
//! therefore *conservative* (never larger than the exact set) up to the rounding of the
//! closed-form check (a few ulp of u), and within the bracket tolerance of exact. Since
//! `Q_i` is monotone in its target, a conservative `K_{i+1}` yields a conservative `K_i`, so
//! the whole backward pass is conservative too. Only sets thinner than the tolerance can be
//! reported empty although a sliver exists (conservative as well). Where nothing bounds x the
//! upper end is capped at the last verified point below [`X_HUGE`].
//!
//! Cost: per stage ≈ 10–30 evaluations of the gap, each O(rows) with one square root per row.
//! Reference: `toptrack_tools::socp` solves the same sets with Clarabel (exact SOCPs) and the
//! `robust_sets` tests compare the two.
//!
//! Symbols: [`crate::notation`].

mod backward_pass;
mod one_step;
mod row;

use core::fmt;

pub use backward_pass::robust_controllable_sets;
pub use one_step::RobustStage;

use crate::topp::{Gridpoint, Interval, RowBounds, Scheme, StagePoints, ToppError};

/// Bracket tolerance on the ends of a robust set, relative part: the root finder stops when
/// the bracket is below `X_REL_TOL · |x| + X_ABS_TOL`. Far below the 1e-9 any consumer needs,
/// and still ~10⁴ ulp, so the closed-form check's rounding cannot stall it.
pub const X_REL_TOL: f64 = 1e-12;

/// Bracket tolerance, absolute part, for ends near `x = 0` (squared path velocities in the
/// thesis scenario are O(1–10)).
pub const X_ABS_TOL: f64 = 1e-14;

/// Upper end returned when nothing bounds x (no `x_max`, no row limiting x): the last
/// verified feasible point, at most this.
pub const X_HUGE: f64 = 1e30;

/// The perturbation model of the robust rows (thesis Eq. 6.16): per-row radius and an
/// optional diagonal ellipsoidal weighting.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Perturbation<const R: usize> {
    /// `R_k ≥ 0` for each row k (the same radius applies to the row at gridpoint i and, with
    /// interpolation, at gridpoint i + 1).
    pub radius: [f64; R],
    /// Per-row weights `(w_u, w_x, w_1) ≥ 0` of `‖W_k (u, x, 1)‖₂`; `None` = `(1, 1, 1)`.
    pub weight: Option<[[f64; 3]; R]>,
}

impl<const R: usize> Perturbation<R> {
    /// No perturbation: the robust sets are the nominal controllable sets.
    pub const NONE: Self = Perturbation {
        radius: [0.0; R],
        weight: None,
    };

    /// The same radius R for every row, unweighted (the thesis experiment: R = 0.5).
    pub const fn uniform(radius: f64) -> Self {
        Perturbation {
            radius: [radius; R],
            weight: None,
        }
    }

    /// Per-row radii, unweighted.
    pub const fn per_row(radius: [f64; R]) -> Self {
        Perturbation {
            radius,
            weight: None,
        }
    }

    /// The same weight `(w_u, w_x, w_1)` for every row.
    pub const fn with_global_weight(self, w: [f64; 3]) -> Self {
        Perturbation {
            radius: self.radius,
            weight: Some([w; R]),
        }
    }

    /// The weight of row k (`(1, 1, 1)` when unweighted).
    #[inline]
    pub fn weight_of(&self, k: usize) -> [f64; 3] {
        match &self.weight {
            Some(w) => w.get(k).copied().unwrap_or([1.0; 3]),
            None => [1.0; 3],
        }
    }

    /// Radii and weights must be finite and ≥ 0.
    pub fn validate(&self) -> Result<(), RobustError> {
        for k in 0..R {
            let r = self.radius[k];
            let w = self.weight_of(k);
            let ok = r.is_finite() && r >= 0.0 && w.iter().all(|v| v.is_finite() && *v >= 0.0);
            if !ok {
                return Err(RobustError::InvalidPerturbation { row: k });
            }
        }
        Ok(())
    }
}

/// Why computing robust controllable sets failed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum RobustError {
    /// The instance, the terminal set or the output buffer is invalid (the TOPP-RA checks:
    /// [`crate::topp::Instance::validate`], buffer length, terminal set).
    Instance(ToppError),
    /// A radius or weight is negative, NaN or infinite.
    InvalidPerturbation {
        /// The row.
        row: usize,
    },
    /// Backward pass: the robust one-step set of `K_{i+1}` is empty, so no state at gridpoint
    /// i is robust controllable (thesis Eq. 6.17).
    SetEmpty {
        /// The gridpoint i whose robust controllable set is empty.
        gridpoint: usize,
    },
}

impl fmt::Display for RobustError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            RobustError::Instance(e) => write!(f, "{e}"),
            RobustError::InvalidPerturbation { row } => {
                write!(
                    f,
                    "row {row}: perturbation radius or weight is negative or not finite"
                )
            }
            RobustError::SetEmpty { gridpoint } => write!(
                f,
                "infeasible: robust controllable set K_{gridpoint} is empty (no path velocity \
                 at gridpoint {gridpoint} reaches the end under every perturbation)"
            ),
        }
    }
}

impl core::error::Error for RobustError {}

impl From<ToppError> for RobustError {
    fn from(e: ToppError) -> Self {
        RobustError::Instance(e)
    }
}

/// The robust one-step set `Q_i(target)` of stage i (thesis Prop. 7, Eq. 6.18–6.20): the
/// `x ∈ [0, here.x_max]` from which some u satisfies every robust row and reaches
/// `x + 2Δu ∈ target` (`Δ = next.s − here.s > 0`; target intersected with
/// `[0, next.x_max]`); with the stage's interior points, also the rows that hold the
/// constraints along the stage ([`RobustStage::new`]). `None` when empty. Conservative, within
/// [`X_REL_TOL`] of exact (module doc). Allocation-free; no validation of the inputs (see
/// [`robust_controllable_sets`]).
pub fn robust_one_step_set<const R: usize>(
    here: &Gridpoint<R>,
    next: &Gridpoint<R>,
    interior: Option<StagePoints<'_, R>>,
    bounds: &RowBounds<R>,
    scheme: Scheme,
    p: &Perturbation<R>,
    target: Interval,
) -> Option<Interval> {
    RobustStage::new(here, next, interior, bounds, scheme, p).one_step_set(target)
}

/// The closed-form interval of path accelerations u admissible for every robust row at `x`
/// that steer x into `target` over the distance `delta` (`x + 2 δ u ∈ target`), or `None`
/// when empty. For the TOPT law (thesis §6.3.3): `here` holds the coefficients at the current
/// s, `next` those of the target gridpoint (used with [`Scheme::Interpolation`]), `delta` the
/// remaining distance to it. O(rows), no iteration, no allocation; `target` is not clamped.
#[allow(clippy::too_many_arguments)]
#[inline]
pub fn robust_u_interval<const R: usize>(
    here: &Gridpoint<R>,
    next: &Gridpoint<R>,
    bounds: &RowBounds<R>,
    scheme: Scheme,
    p: &Perturbation<R>,
    delta: f64,
    x: f64,
    target: Interval,
) -> Option<Interval> {
    RobustStage::with_delta(here, next, bounds, scheme, p, delta).u_interval(x, target)
}
