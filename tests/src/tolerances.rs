//! The tolerance table: every bound a golden test compares with, and why it is that size.

/// Our not-a-knot spline coefficients vs scipy's `CubicSpline`, relative to the largest
/// |coefficient| of the instance. Both solve the same tridiagonal system with the same pivoting
/// (LAPACK `dgtsv`) and the same formulas, so they differ by a few roundings: the 5-knot
/// systems of the anchors are well conditioned (κ ≈ 10), so ≈ 10 ε ≈ 2e-15 is expected and
/// 1e-12 leaves room for other platforms' BLAS/LAPACK builds without hiding a formula error
/// (which shows at 1e-3 or worse).
pub const SPLINE_COEF_REL: f64 = 1e-12;

/// A `PiecewiseCubic` built from scipy's coefficients against the waypoints, relative to the
/// largest |coefficient|: Horner at the segment end is 3 multiply-adds of terms ≤ max|c|, and
/// scipy's coefficients themselves were rounded, so a few ε; 1e-13 keeps a margin.
pub const SPLINE_INTERP_REL: f64 = 1e-13;
