//! Piecewise cubic polynomials (to be implemented).

use super::{Path, PathError, PathPoint};

/// A piecewise polynomial of degree ≤ 3 per joint with at most `K` breakpoints (`K − 1`
/// segments). On segment `k`, `q_j(s) = Σ_{d=0..3} coef[k][d][j] · (s − s_k)^(3−d)` (scipy's
/// `PPoly` convention: highest power first).
#[derive(Debug, Clone, PartialEq)]
pub struct PiecewiseCubic<const DOF: usize, const K: usize> {
    breakpoints: heapless::Vec<f64, K>,
    coef: heapless::Vec<[[f64; DOF]; 4], K>,
}

impl<const DOF: usize, const K: usize> PiecewiseCubic<DOF, K> {
    /// From breakpoints `s_0 < … < s_m` and per-segment coefficients `coef[k][d][j]`
    /// (m segments). Validates counts, monotonicity and finiteness.
    pub fn new(breakpoints: &[f64], coef: &[[[f64; DOF]; 4]]) -> Result<Self, PathError> {
        let _ = (breakpoints, coef);
        Err(PathError::TooFewKnots {
            given: 0,
            needed: 2,
        })
    }

    /// The breakpoints.
    pub fn breakpoints(&self) -> &[f64] {
        &self.breakpoints
    }

    /// Coefficients of every segment, `coef[k][d][j]`.
    pub fn coefficients(&self) -> &[[[f64; DOF]; 4]] {
        &self.coef
    }
}

impl<const DOF: usize, const K: usize> Path<DOF> for PiecewiseCubic<DOF, K> {
    fn s_range(&self) -> (f64, f64) {
        (0.0, 0.0)
    }

    fn eval(&self, s: f64) -> PathPoint<DOF> {
        let _ = s;
        PathPoint::ZERO
    }
}
