//! The geometric path `p(s)` with its derivatives `p'(s)`, `p''(s)` (thesis §3.2).
//!
//! - [`Path`]: the trait every path implements.
//! - [`PiecewiseCubic`]: piecewise polynomials of degree ≤ 3 from coefficients (scipy's `PPoly`
//!   convention), fixed capacity.
//! - [`CubicSpline`]: constructors of a [`PiecewiseCubic`] through waypoints with not-a-knot,
//!   natural or clamped end conditions, equal to scipy's `CubicSpline` up to rounding.
//!
//! Evaluation beyond `[s_0, s_m]` extends the end segments (scipy's `extrapolate=True`); the
//! constraints of thesis Eq. (3.5) only sample inside the range. Symbols: [`crate::notation`].

mod ppoly;
mod spline;

use core::fmt;

pub use ppoly::{JointRange, PiecewiseCubic};
pub use spline::{CubicSpline, EndCondition};

/// `p(s)`, `p'(s)`, `p''(s)` at one path parameter.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PathPoint<const DOF: usize> {
    /// p(s), joint positions [rad or m].
    pub q: [f64; DOF],
    /// p'(s) = dp/ds.
    pub dq: [f64; DOF],
    /// p''(s) = d²p/ds².
    pub ddq: [f64; DOF],
}

impl<const DOF: usize> PathPoint<DOF> {
    /// All zeros.
    pub const ZERO: Self = PathPoint {
        q: [0.0; DOF],
        dq: [0.0; DOF],
        ddq: [0.0; DOF],
    };
}

/// A twice-differentiable joint-space path over `s ∈ [s_start, s_end]`.
pub trait Path<const DOF: usize> {
    /// The parameter interval `(s_start, s_end)`.
    fn s_range(&self) -> (f64, f64);

    /// p, p', p'' at `s`. `s` is not clamped: outside [`Path::s_range`] the end pieces are
    /// extended (for [`PiecewiseCubic`], the end polynomials, like scipy's
    /// `extrapolate=True`). Callers that need the range clamp `s` themselves.
    fn eval(&self, s: f64) -> PathPoint<DOF>;

    /// Like [`Path::eval`] but with a cursor the implementation may use to find the segment of
    /// `s` in O(1) when calls move monotonically (sampling). Start the cursor at 0.
    fn eval_with_cursor(&self, s: f64, cursor: &mut usize) -> PathPoint<DOF> {
        let _ = cursor;
        self.eval(s)
    }
}

/// Why a path could not be built.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PathError {
    /// Fewer breakpoints/knots than the construction needs.
    TooFewKnots {
        /// How many were given.
        given: usize,
        /// How many are needed at least.
        needed: usize,
    },
    /// More breakpoints/knots than the capacity `K` of the type.
    TooManyKnots {
        /// How many were given.
        given: usize,
        /// The capacity.
        capacity: usize,
    },
    /// Knots must be finite and strictly increasing; `index` is the first that is not.
    KnotsNotIncreasing {
        /// Index of the offending knot.
        index: usize,
    },
    /// A coefficient or waypoint is NaN or infinite.
    NonFinite {
        /// Segment (coefficients) or waypoint index.
        index: usize,
        /// Joint index.
        joint: usize,
    },
    /// The number of waypoints or coefficient segments does not match the knots.
    LengthMismatch {
        /// What the knots imply.
        expected: usize,
        /// What was given.
        given: usize,
    },
    /// A clamped end derivative is NaN or infinite.
    NonFiniteEndCondition {
        /// The knot it is imposed at (0 or the last).
        knot: usize,
        /// Joint index.
        joint: usize,
    },
    /// The spline's tridiagonal system had a zero pivot (cannot happen for valid knots unless
    /// their spacing underflows).
    SingularSystem {
        /// Row of the zero pivot.
        row: usize,
    },
    /// The spline construction produced a NaN or infinite coefficient: knot spacings or
    /// waypoint differences overflow `f64`.
    NonFiniteResult {
        /// Segment of the coefficient.
        segment: usize,
        /// Joint index.
        joint: usize,
    },
}

impl fmt::Display for PathError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            PathError::TooFewKnots { given, needed } => {
                write!(f, "{given} knots given, at least {needed} needed")
            }
            PathError::TooManyKnots { given, capacity } => {
                write!(f, "{given} knots given, capacity is {capacity}")
            }
            PathError::KnotsNotIncreasing { index } => {
                write!(
                    f,
                    "knot {index} is not finite or not greater than the one before"
                )
            }
            PathError::NonFinite { index, joint } => {
                write!(f, "value {index} of joint {joint} is not finite")
            }
            PathError::LengthMismatch { expected, given } => {
                write!(f, "expected {expected} entries, got {given}")
            }
            PathError::NonFiniteEndCondition { knot, joint } => {
                write!(
                    f,
                    "end derivative at knot {knot} of joint {joint} is not finite"
                )
            }
            PathError::SingularSystem { row } => {
                write!(f, "spline system singular: zero pivot in row {row}")
            }
            PathError::NonFiniteResult { segment, joint } => {
                write!(
                    f,
                    "spline coefficient of segment {segment}, joint {joint} overflowed"
                )
            }
        }
    }
}

impl core::error::Error for PathError {}
