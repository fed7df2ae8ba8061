//! TOPP-RA: time-optimal path parameterization by reachability analysis (thesis Chapter 3).
//!
//! The problem, discretized on gridpoints `s_0 < … < s_N` (thesis §3.2.2): find squared path
//! velocities `x_i = ṡ_i²` and piecewise-constant path accelerations `u_i` with
//! `x_{i+1} = x_i + 2Δ_i u_i` (thesis Eq. 3.4) that keep every constraint
//! `lo ≤ a u + b x + c ≤ hi` (thesis Eq. 3.3) and `0 ≤ x ≤ x_max` satisfied and reach the end in
//! the least time.
//!
//! The algorithm (thesis Algorithm 1) is two passes, each a sequence of 2-variable LPs solved by
//! [`crate::lp2d`]:
//!
//! 1. [`controllable_sets`] — backward: `K_N` is the terminal set, `K_i` is the set of `x_i` from
//!    which some admissible `u_i` reaches `K_{i+1}` (thesis Def. 3, Eq. 3.8);
//! 2. [`forward_pass`] — greedy: from `x_0`, take the largest admissible `u_i` that stays in
//!    `K_{i+1}` (thesis Alg. 1, lines 7–10).
//!
//! [`reachable_sets`] is the forward counterpart of (1), the admissible velocity propagation of
//! thesis §3.6.1. [`profile`] turns `(x, u)` into time and samples the trajectory.
//!
//! Every stage LP is written in the variables `(x, y)` with `y = x_{i+1} = x + 2Δu`, so that the
//! controllable set `K_{i+1}` becomes a box bound on `y` instead of two extra rows: see
//! [`constraints`].
//!
//! Symbols: [`crate::notation`].

pub mod constraints;
pub mod continuous;
pub mod general;
pub mod profile;
pub mod task_space;

mod backward_pass;
mod error;
mod forward_pass;
mod reachable;

pub use backward_pass::controllable_sets;
pub use constraints::{
    Gridpoint, JointBounds, JointConstraints, JointTorqueLimits, KinematicLimits, RowBounds, Scheme,
};
pub use continuous::{
    CONTINUOUS_RATIO_EXCESS, ContinuousBuffers, ContinuousSolution, PathRows, PreparedGrid,
    RowSource, prepare_grid, refine, solve_continuous,
};
pub use error::{Buffer, ToppError};
pub use forward_pass::forward_pass;
pub use general::{GeneralRows, GeneralStages, Polytopes, RowCoefficients, VectorCoefficients};
pub use reachable::reachable_sets;

/// TOPP-RA in one call (thesis Alg. 1): [`controllable_sets`] into `k`, then
/// [`forward_pass`] from `start` into `x` and `u`.
pub fn solve<const R: usize>(
    instance: &Instance<'_, R>,
    start: Interval,
    terminal: Interval,
    k: &mut [Interval],
    x: &mut [f64],
    u: &mut [f64],
) -> Result<(), ToppError> {
    controllable_sets(instance, terminal, k)?;
    // `controllable_sets` has validated the instance.
    forward_pass::forward_pass_validated(instance, k, start, x, u)
}

/// A closed interval `[lo, hi]` of squared path velocities `x = ṡ²`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Interval {
    /// Lower end.
    pub lo: f64,
    /// Upper end (may be `+∞` where nothing bounds the velocity).
    pub hi: f64,
}

impl Interval {
    /// The empty-looking placeholder `[0, 0]`, for initializing output buffers.
    pub const ZERO: Interval = Interval { lo: 0.0, hi: 0.0 };

    /// `[lo, hi]`.
    pub const fn new(lo: f64, hi: f64) -> Self {
        Interval { lo, hi }
    }

    /// The single point `[x, x]`, e.g. a start or end velocity `x = ṡ²`.
    pub const fn point(x: f64) -> Self {
        Interval { lo: x, hi: x }
    }

    /// Whether `x` lies in the interval, allowing a relative slack of [`X_TOL`].
    pub fn contains(&self, x: f64) -> bool {
        let slack = X_TOL * (1.0 + libm::fabs(self.hi));
        x >= self.lo - slack && x <= self.hi + slack
    }
}

/// Slack on squared path velocities when checking membership in a set (relative to the set's
/// size, at least absolute): LP vertices are intersections of two rows and carry a few ulp of
/// rounding; 1e-9 is far above that and far below anything physically meaningful.
pub const X_TOL: f64 = 1e-9;

/// One TOPP-RA instance: constraint coefficients at every gridpoint and how to discretize.
#[derive(Debug, Clone, Copy)]
pub struct Instance<'a, const R: usize> {
    /// The N + 1 gridpoints with their constraint coefficients, `s` strictly increasing.
    pub grid: &'a [Gridpoint<R>],
    /// Bounds `lo ≤ a u + b x + c ≤ hi` of the R rows (the same at every gridpoint).
    pub bounds: &'a RowBounds<R>,
    /// Collocation or first-order interpolation (thesis §3.2.3, §3.8.4).
    pub scheme: Scheme,
    /// The constraint coefficients inside every stage, or `None` (the thesis's TOPP-RA).
    /// With them every stage also bounds its rows at its end and in between (the midpoint
    /// combinations and velocity rows of the stage LP, see [`constraints`]): the constraints
    /// hold along the whole stage wherever they are quadratic in s, and to `O(Δ³)` elsewhere;
    /// [`continuous`] checks and refines the rest.
    pub interior: Option<StageInterior<'a, R>>,
    /// The stage LP rows of any number of general rows ([`general`]), or `None`. Every stage
    /// LP takes them after its own rows.
    pub general: Option<GeneralStages<'a>>,
}

/// The coefficients inside the N stages of an [`Instance`]: at each stage's midpoint
/// `(s_i + s_{i+1})/2`, and at its end `s_{i+1}` as the limit from inside the stage — where
/// `s_{i+1}` is a breakpoint of a path whose second derivative jumps there (a C¹ path), the
/// rows of stage i end with the segment before it, not with the gridpoint's, which belong to
/// the segment after.
#[derive(Debug, Clone, Copy)]
pub struct StageInterior<'a, const R: usize> {
    /// Stage midpoints (N).
    pub mid: &'a [Gridpoint<R>],
    /// Stage ends from inside (N): `s` equal to the next gridpoint's.
    pub end: &'a [Gridpoint<R>],
}

/// The interior points of one stage ([`StageInterior`]).
#[derive(Debug, Clone, Copy)]
pub struct StagePoints<'a, const R: usize> {
    /// The midpoint.
    pub mid: &'a Gridpoint<R>,
    /// The end from inside the stage.
    pub end: &'a Gridpoint<R>,
}

impl<'a, const R: usize> Instance<'a, R> {
    /// An instance without interior points (the TOPP-RA of the thesis: constraints at the
    /// gridpoints).
    pub const fn new(grid: &'a [Gridpoint<R>], bounds: &'a RowBounds<R>, scheme: Scheme) -> Self {
        Instance {
            grid,
            bounds,
            scheme,
            interior: None,
            general: None,
        }
    }

    /// The same instance with the stage rows of general rows ([`general::build_stages`] on
    /// this instance's grid, scheme and interior points).
    pub const fn with_general(self, general: GeneralStages<'a>) -> Self {
        Instance {
            general: Some(general),
            ..self
        }
    }

    /// The general rows of stage i (empty without general rows).
    #[inline]
    pub fn general_rows(&self, i: usize) -> &'a [crate::lp2d::Row] {
        match self.general {
            Some(g) => g.stage(i),
            None => &[],
        }
    }

    /// The key ([`general::row_key`]) of stage i's general row `j`.
    #[inline]
    pub(crate) fn general_key(&self, i: usize, j: usize) -> Option<u32> {
        self.general.and_then(|g| g.stage_keys(i).get(j).copied())
    }

    /// The place among stage i's general rows of the row with `key`, if the stage keeps it.
    #[inline]
    pub(crate) fn general_position(&self, i: usize, key: u32) -> Option<usize> {
        self.general.and_then(|g| g.position(i, key))
    }

    /// The same instance with the stages' interior points (N midpoints and N ends).
    pub const fn with_interior(self, mid: &'a [Gridpoint<R>], end: &'a [Gridpoint<R>]) -> Self {
        Instance {
            interior: Some(StageInterior { mid, end }),
            ..self
        }
    }

    /// The interior points of stage i, if the instance has them.
    pub fn stage_points(&self, i: usize) -> Option<StagePoints<'a, R>> {
        let interior = self.interior?;
        Some(StagePoints {
            mid: interior.mid.get(i)?,
            end: interior.end.get(i)?,
        })
    }

    /// Number of stages N (gridpoints − 1).
    pub fn n_stages(&self) -> usize {
        self.grid.len().saturating_sub(1)
    }

    /// Check the grid (≥ 2 gridpoints, finite, strictly increasing `s`, `x_max ≥ 0`), the
    /// bounds (`lo ≤ hi`, no NaN) and the interior points (N midpoints, each strictly inside
    /// its stage, and N ends at the next gridpoint's s, all finite). Every pass calls this
    /// first.
    pub fn validate(&self) -> Result<(), ToppError> {
        if self.grid.len() < 2 {
            return Err(ToppError::GridTooShort {
                gridpoints: self.grid.len(),
            });
        }
        for (row, (lo, hi)) in self.bounds.lo.iter().zip(&self.bounds.hi).enumerate() {
            if lo.is_nan() || hi.is_nan() || lo > hi {
                return Err(ToppError::InvalidBounds { row });
            }
        }
        let mut prev = f64::NEG_INFINITY;
        for (i, gp) in self.grid.iter().enumerate() {
            if !gp.s.is_finite() || gp.s <= prev {
                return Err(ToppError::GridNotIncreasing { gridpoint: i });
            }
            prev = gp.s;
            if !gp.is_finite() {
                return Err(ToppError::NonFinite { gridpoint: i });
            }
        }
        if let Some(g) = self.general {
            let ends_ok = g.ends.len() == self.n_stages()
                && g.ends.windows(2).all(|w| w[0] <= w[1])
                && g.ends.last().is_none_or(|&e| e == g.rows.len());
            let rows_ok = ends_ok
                && g.rows
                    .iter()
                    .all(|r| r.a.is_finite() & r.b.is_finite() & r.c.is_finite());
            if !rows_ok {
                return Err(ToppError::GeneralRows);
            }
        }
        if let Some(interior) = self.interior {
            check_len(Buffer::Midpoints, self.n_stages(), interior.mid.len())?;
            check_len(Buffer::Midpoints, self.n_stages(), interior.end.len())?;
            let stages = interior
                .mid
                .iter()
                .zip(interior.end)
                .zip(self.grid.windows(2));
            for (i, ((m, e), w)) in stages.enumerate() {
                let inside = w.first().is_some_and(|a| m.s > a.s)
                    && w.get(1).is_some_and(|b| m.s < b.s && e.s == b.s);
                if !inside || !m.is_finite() || !e.is_finite() {
                    return Err(ToppError::InvalidMidpoint { stage: i });
                }
            }
        }
        Ok(())
    }
}

/// Check that an output buffer has the length the instance needs.
pub(crate) fn check_len(what: Buffer, expected: usize, given: usize) -> Result<(), ToppError> {
    if expected == given {
        Ok(())
    } else {
        Err(ToppError::BufferLength {
            buffer: what,
            expected,
            given,
        })
    }
}
