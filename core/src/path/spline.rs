//! Cubic spline interpolation through waypoints (to be implemented).

use super::{PathError, PiecewiseCubic};

/// End conditions of a cubic spline (scipy's `bc_type`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum EndCondition<const DOF: usize> {
    /// Third derivative continuous at the second and the second-to-last knot (scipy's default).
    NotAKnot,
    /// Zero second derivative at both ends.
    Natural,
    /// Given first derivatives p'(s_0) and p'(s_m).
    Clamped {
        /// p'(s_0).
        start: [f64; DOF],
        /// p'(s_m).
        end: [f64; DOF],
    },
}

/// Cubic spline constructors.
pub struct CubicSpline;

impl CubicSpline {
    /// The cubic spline through `waypoints[k]` at `knots[k]` with the given end conditions.
    pub fn new<const DOF: usize, const K: usize>(
        knots: &[f64],
        waypoints: &[[f64; DOF]],
        end: EndCondition<DOF>,
    ) -> Result<PiecewiseCubic<DOF, K>, PathError> {
        let _ = (knots, waypoints, end);
        Err(PathError::TooFewKnots {
            given: 0,
            needed: 2,
        })
    }
}
