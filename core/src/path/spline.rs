//! Cubic spline interpolation through waypoints, the construction of scipy's
//! `CubicSpline(x, y, bc_type)` step for step.
//!
//! The thesis (§3.2.1) assumes a piecewise-C² path `q(s)`; the shipped paths are the cubic
//! splines of the TOPP-RA experiments (thesis §3.5: "a cubic spline through random waypoints").
//! With knots `s_0 < … < s_{n−1}`, `Δ_k = s_{k+1} − s_k`, waypoints `y_k` and slopes
//! `m_k = (y_{k+1} − y_k) / Δ_k`, the unknowns are the first derivatives `σ_k = q'(s_k)`.
//! C² continuity at the interior knots gives, for `k = 1 … n−2`,
//!
//! ```text
//! Δ_k σ_{k−1} + 2 (Δ_{k−1} + Δ_k) σ_k + Δ_{k−1} σ_{k+1} = 3 (Δ_k m_{k−1} + Δ_{k−1} m_k)
//! ```
//!
//! and the end conditions give the first and last rows:
//!
//! | condition | row 0 | row n−1 |
//! |---|---|---|
//! | not-a-knot (`q'''` continuous at `s_1`, `s_{n−2}`), `D = s_2 − s_0`, `E = s_{n−1} − s_{n−3}` | `Δ_1 σ_0 + D σ_1 = ((Δ_0 + 2D) Δ_1 m_0 + Δ_0² m_1) / D` | `E σ_{n−2} + Δ_{n−3} σ_{n−1} = (Δ_{n−2}² m_{n−3} + (2E + Δ_{n−2}) Δ_{n−3} m_{n−2}) / E` |
//! | natural (`q'' = 0`) | `2Δ_0 σ_0 + Δ_0 σ_1 = 3 (y_1 − y_0)` | `Δ_{n−2} σ_{n−2} + 2Δ_{n−2} σ_{n−1} = 3 (y_{n−1} − y_{n−2})` |
//! | clamped | `σ_0 = q'(s_0)` | `σ_{n−1} = q'(s_{n−1})` |
//!
//! scipy's special cases are kept: with 2 knots not-a-knot becomes clamped to the chord slope
//! (the straight line); with 3 knots and not-a-knot both rows above coincide, and the system is
//! replaced by `σ_0 + σ_1 = 2 m_0`, `σ_1 + σ_2 = 2 m_1` around the middle row (the one
//! parabola through the 3 points).
//!
//! The tridiagonal system is solved for all joints at once by Gaussian elimination with partial
//! pivoting (LAPACK `dgtsv`, what scipy's `solve_banded((1, 1), …)` calls): the not-a-knot rows
//! are not diagonally dominant, so plain Thomas elimination could divide by a small pivot.
//! The workspace is one `[Row; K]` array on the stack. Each segment is then the cubic Hermite
//! polynomial of `y_k, y_{k+1}, σ_k, σ_{k+1}` (scipy's `CubicHermiteSpline`):
//!
//! ```text
//! t = (σ_k + σ_{k+1} − 2 m_k) / Δ_k
//! c_0 = t / Δ_k,  c_1 = (m_k − σ_k) / Δ_k − t,  c_2 = σ_k,  c_3 = y_k
//! ```
//!
//! See [`crate::notation`] for symbols.

use super::ppoly::validate_knots;
use super::{PathError, PiecewiseCubic};

/// End conditions of a cubic spline (scipy's `bc_type`).
///
/// ```
/// use toptrack_core::path::EndCondition;
/// let rest = EndCondition::Clamped { start: [0.0; 6], end: [0.0; 6] };
/// assert_ne!(rest, EndCondition::NotAKnot);
/// ```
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
///
/// ```
/// use toptrack_core::path::{CubicSpline, EndCondition, Path, PiecewiseCubic};
///
/// let knots = [0.0, 0.25, 0.5, 0.75, 1.0];
/// let waypoints = [[0.0, 1.0], [0.3, 0.8], [0.1, 0.2], [0.5, -0.4], [0.9, 0.0]];
/// let p: PiecewiseCubic<2, 8> = CubicSpline::new(&knots, &waypoints, EndCondition::NotAKnot)?;
/// assert!((p.eval(0.5).q[1] - 0.2).abs() < 1e-15);
/// # Ok::<(), toptrack_core::path::PathError>(())
/// ```
pub struct CubicSpline;

impl CubicSpline {
    /// The cubic spline through `waypoints[k]` at `knots[k]` with the given end conditions,
    /// equal to scipy's `CubicSpline(knots, waypoints, bc_type)` (`"not-a-knot"`, `"natural"`,
    /// `((1, start), (1, end))`) up to rounding. The result extrapolates like scipy's
    /// `extrapolate=True` (see [`PiecewiseCubic`]).
    ///
    /// At least 2 knots for every end condition (scipy's rule). Errors, in the order checked:
    /// [`PathError::TooFewKnots`], [`PathError::TooManyKnots`] (more than `K` knots),
    /// [`PathError::KnotsNotIncreasing`], [`PathError::LengthMismatch`] (waypoints ≠ knots),
    /// [`PathError::NonFinite`] (`index` = waypoint), [`PathError::NonFiniteEndCondition`],
    /// and from the solve [`PathError::SingularSystem`] or [`PathError::NonFiniteResult`]
    /// (knot spacings or waypoint differences that overflow `f64`).
    ///
    /// ```
    /// use toptrack_core::path::{CubicSpline, EndCondition, Path, PiecewiseCubic};
    ///
    /// // Three knots, not-a-knot: the parabola q = s² through (0, 0), (1, 1), (3, 9).
    /// let p: PiecewiseCubic<1, 4> =
    ///     CubicSpline::new(&[0.0, 1.0, 3.0], &[[0.0], [1.0], [9.0]], EndCondition::NotAKnot)?;
    /// let pt = p.eval(2.0);
    /// assert!((pt.q[0] - 4.0).abs() < 1e-12 && (pt.ddq[0] - 2.0).abs() < 1e-12);
    ///
    /// // Clamped: rest at both ends.
    /// let rest = EndCondition::Clamped { start: [0.0], end: [0.0] };
    /// let p: PiecewiseCubic<1, 4> = CubicSpline::new(&[0.0, 1.0], &[[0.0], [1.0]], rest)?;
    /// assert_eq!(p.eval(0.0).dq[0], 0.0);
    /// assert!((p.eval(0.5).q[0] - 0.5).abs() < 1e-15);
    /// # Ok::<(), toptrack_core::path::PathError>(())
    /// ```
    // The fixed API: `CubicSpline` is a namespace of constructors of `PiecewiseCubic`.
    #[allow(clippy::new_ret_no_self)]
    #[allow(clippy::new_ret_no_self)] // a constructor namespace: it builds a PiecewiseCubic
    pub fn new<const DOF: usize, const K: usize>(
        knots: &[f64],
        waypoints: &[[f64; DOF]],
        end: EndCondition<DOF>,
    ) -> Result<PiecewiseCubic<DOF, K>, PathError> {
        validate_inputs::<DOF, K>(knots, waypoints, &end)?;
        let n = knots.len();
        let mut rows = [Row::<DOF>::ZERO; K];
        let rows = rows.get_mut(..n).ok_or(super::ppoly::too_many::<K>(n))?;
        assemble(knots, waypoints, &end, rows);
        solve_tridiagonal(rows)?;
        hermite_coefficients(knots, waypoints, rows)
    }
}

/// One row of the tridiagonal system (and, after elimination, of its `U` factor, which has a
/// second superdiagonal from row interchanges) with the right-hand sides of all joints.
#[derive(Debug, Clone, Copy)]
struct Row<const DOF: usize> {
    /// Subdiagonal `A[i][i−1]`.
    lo: f64,
    /// Diagonal `A[i][i]`.
    d: f64,
    /// Superdiagonal `A[i][i+1]`.
    up: f64,
    /// Fill-in `U[i][i+2]` from pivoting.
    up2: f64,
    /// Right-hand side, then the solution `σ_i` per joint.
    b: [f64; DOF],
}

impl<const DOF: usize> Row<DOF> {
    const ZERO: Self = Row {
        lo: 0.0,
        d: 0.0,
        up: 0.0,
        up2: 0.0,
        b: [0.0; DOF],
    };
}

/// Knots (count, capacity, order), waypoint count and finiteness, end-condition finiteness.
fn validate_inputs<const DOF: usize, const K: usize>(
    knots: &[f64],
    waypoints: &[[f64; DOF]],
    end: &EndCondition<DOF>,
) -> Result<(), PathError> {
    validate_knots::<K>(knots)?;
    if waypoints.len() != knots.len() {
        return Err(PathError::LengthMismatch {
            expected: knots.len(),
            given: waypoints.len(),
        });
    }
    for (index, y) in waypoints.iter().enumerate() {
        if let Some(joint) = y.iter().position(|v| !v.is_finite()) {
            return Err(PathError::NonFinite { index, joint });
        }
    }
    if let EndCondition::Clamped { start, end } = end {
        for (knot, dq) in [(0, start), (knots.len() - 1, end)] {
            if let Some(joint) = dq.iter().position(|v| !v.is_finite()) {
                return Err(PathError::NonFiniteEndCondition { knot, joint });
            }
        }
    }
    Ok(())
}

/// Chord slopes `m_k = (y_{k+1} − y_k) / Δ_k` of all joints.
#[inline]
fn chord<const DOF: usize>(y0: &[f64; DOF], y1: &[f64; DOF], dx: f64) -> [f64; DOF] {
    core::array::from_fn(|j| (y1[j] - y0[j]) / dx)
}

/// The rows of the system for `σ` (module docs), in scipy's arithmetic order. `rows.len()` is
/// the number of knots, ≥ 2 and equal to `waypoints.len()` (validated).
fn assemble<const DOF: usize>(
    x: &[f64],
    y: &[[f64; DOF]],
    end: &EndCondition<DOF>,
    rows: &mut [Row<DOF>],
) {
    let n = rows.len();
    // scipy: with 2 knots not-a-knot is clamped to the chord slope.
    let end = match (*end, x, y) {
        (EndCondition::NotAKnot, &[x0, x1], &[y0, y1]) => {
            let m = chord(&y0, &y1, x1 - x0);
            EndCondition::Clamped { start: m, end: m }
        }
        (e, _, _) => e,
    };

    // Interior rows k = 1 … n−2 (C² at s_k).
    for ((&[x0, x1, x2], [y0, y1, y2]), row) in x
        .array_windows()
        .zip(y.array_windows())
        .zip(rows.iter_mut().skip(1))
    {
        let (dx0, dx1) = (x1 - x0, x2 - x1);
        let (m0, m1) = (chord(y0, y1, dx0), chord(y1, y2, dx1));
        row.lo = dx1;
        row.d = 2.0 * (dx0 + dx1);
        row.up = dx0;
        row.b = core::array::from_fn(|j| 3.0 * (dx1 * m0[j] + dx0 * m1[j]));
    }

    match end {
        EndCondition::NotAKnot if n == 3 => {
            // scipy's 3-point case: the parabola, σ_0 + σ_1 = 2 m_0 and σ_1 + σ_2 = 2 m_1
            // (tridiagonal, so it goes through the same solver).
            if let (&[x0, x1, x2], &[y0, y1, y2], [r0, _, r2]) = (x, y, &mut *rows) {
                let (m0, m1) = (chord(&y0, &y1, x1 - x0), chord(&y1, &y2, x2 - x1));
                (r0.d, r0.up, r0.b) = (1.0, 1.0, m0.map(|v| 2.0 * v));
                (r2.lo, r2.d, r2.b) = (1.0, 1.0, m1.map(|v| 2.0 * v));
            }
        }
        EndCondition::NotAKnot => {
            not_a_knot_start(x, y, rows);
            not_a_knot_end(x, y, rows);
        }
        EndCondition::Natural => natural_rows(x, y, rows),
        EndCondition::Clamped { start, end } => {
            if let Some(r0) = rows.first_mut() {
                (r0.d, r0.up, r0.b) = (1.0, 0.0, start);
            }
            if let Some(rn) = rows.last_mut() {
                (rn.lo, rn.d, rn.b) = (0.0, 1.0, end);
            }
        }
    }
}

/// Row 0 for not-a-knot at `s_1` (n ≥ 4).
fn not_a_knot_start<const DOF: usize>(x: &[f64], y: &[[f64; DOF]], rows: &mut [Row<DOF>]) {
    if let (Some(&[x0, x1, x2]), Some(&[y0, y1, y2]), Some(r0)) =
        (x.first_chunk::<3>(), y.first_chunk::<3>(), rows.first_mut())
    {
        let (dx0, dx1) = (x1 - x0, x2 - x1);
        let (m0, m1) = (chord(&y0, &y1, dx0), chord(&y1, &y2, dx1));
        let d = x2 - x0;
        r0.d = dx1;
        r0.up = d;
        r0.b = core::array::from_fn(|j| ((dx0 + 2.0 * d) * dx1 * m0[j] + dx0 * dx0 * m1[j]) / d);
    }
}

/// Row n−1 for not-a-knot at `s_{n−2}` (n ≥ 4).
fn not_a_knot_end<const DOF: usize>(x: &[f64], y: &[[f64; DOF]], rows: &mut [Row<DOF>]) {
    if let (Some(&[xa, xb, xc]), Some(&[ya, yb, yc]), Some(rn)) =
        (x.last_chunk::<3>(), y.last_chunk::<3>(), rows.last_mut())
    {
        let (dxa, dxb) = (xb - xa, xc - xb); // Δ_{n−3}, Δ_{n−2}
        let (ma, mb) = (chord(&ya, &yb, dxa), chord(&yb, &yc, dxb));
        let d = xc - xa;
        rn.lo = d;
        rn.d = dxa;
        rn.b = core::array::from_fn(|j| (dxb * dxb * ma[j] + (2.0 * d + dxb) * dxa * mb[j]) / d);
    }
}

/// Rows 0 and n−1 for `q''(s_0) = q''(s_{n−1}) = 0`. scipy writes these for a general second
/// derivative `a`: `2Δ_0 σ_0 + Δ_0 σ_1 = −a Δ_0²/2 + 3 (y_1 − y_0)`; with `a = 0` the first term is
/// `−0.0`, which leaves the sum bit-for-bit unchanged, so it is omitted.
fn natural_rows<const DOF: usize>(x: &[f64], y: &[[f64; DOF]], rows: &mut [Row<DOF>]) {
    if let (Some(&[x0, x1]), Some(&[y0, y1]), Some(r0)) =
        (x.first_chunk::<2>(), y.first_chunk::<2>(), rows.first_mut())
    {
        let dx = x1 - x0;
        r0.d = 2.0 * dx;
        r0.up = dx;
        r0.b = core::array::from_fn(|j| 3.0 * (y1[j] - y0[j]));
    }
    if let (Some(&[xa, xb]), Some(&[ya, yb]), Some(rn)) =
        (x.last_chunk::<2>(), y.last_chunk::<2>(), rows.last_mut())
    {
        let dx = xb - xa;
        rn.lo = dx;
        rn.d = 2.0 * dx;
        rn.b = core::array::from_fn(|j| 3.0 * (yb[j] - ya[j]));
    }
}

/// Solves the tridiagonal system in place (`rows[i].b` becomes `σ_i`) by Gaussian elimination
/// with partial pivoting, LAPACK `dgtsv`'s algorithm and arithmetic order. A zero pivot is
/// [`PathError::SingularSystem`].
fn solve_tridiagonal<const DOF: usize>(rows: &mut [Row<DOF>]) -> Result<(), PathError> {
    let n = rows.len();
    // Forward elimination of the subdiagonal, rows (i, i+1).
    for i in 0..n.saturating_sub(1) {
        let Ok([r0, r1]) = rows.get_disjoint_mut([i, i + 1]) else {
            return Err(PathError::SingularSystem { row: i });
        };
        if r0.d.abs() >= r1.lo.abs() {
            if r0.d == 0.0 {
                return Err(PathError::SingularSystem { row: i });
            }
            let fact = r1.lo / r0.d;
            r1.d -= fact * r0.up;
            for (b1, b0) in r1.b.iter_mut().zip(&r0.b) {
                *b1 -= fact * b0;
            }
            r0.up2 = 0.0;
        } else {
            // Interchange rows i and i+1.
            let fact = r0.d / r1.lo;
            r0.d = r1.lo;
            let temp = r1.d;
            r1.d = r0.up - fact * temp;
            r0.up2 = r1.up;
            r1.up = -fact * r0.up2;
            r0.up = temp;
            for (b0, b1) in r0.b.iter_mut().zip(r1.b.iter_mut()) {
                let temp = *b0;
                *b0 = *b1;
                *b1 = temp - fact * *b1;
            }
        }
        r1.lo = 0.0;
    }
    if rows.last().is_some_and(|r| r.d == 0.0) {
        return Err(PathError::SingularSystem { row: n - 1 });
    }
    // Back substitution with U (diagonal, superdiagonal, fill-in).
    let mut x1 = [0.0; DOF]; // σ_{i+1}
    let mut x2 = [0.0; DOF]; // σ_{i+2}
    for r in rows.iter_mut().rev() {
        for ((b, &s1), &s2) in r.b.iter_mut().zip(&x1).zip(&x2) {
            *b = (*b - r.up * s1 - r.up2 * s2) / r.d;
        }
        x2 = x1;
        x1 = r.b;
    }
    Ok(())
}

/// The PPoly coefficients of every segment from `σ` (module docs, scipy's arithmetic order).
fn hermite_coefficients<const DOF: usize, const K: usize>(
    x: &[f64],
    y: &[[f64; DOF]],
    rows: &[Row<DOF>],
) -> Result<PiecewiseCubic<DOF, K>, PathError> {
    let mut out = PiecewiseCubic::<DOF, K>::empty();
    let (breakpoints, coef) = out.parts_mut();
    breakpoints
        .extend_from_slice(x)
        .map_err(|_| super::ppoly::too_many::<K>(x.len()))?;
    for (segment, ((&[x0, x1], [y0, y1]), [r0, r1])) in x
        .array_windows()
        .zip(y.array_windows())
        .zip(rows.array_windows())
        .enumerate()
    {
        let dx = x1 - x0;
        let (s0, s1) = (&r0.b, &r1.b);
        let mut c = [[0.0; DOF]; 4];
        for j in 0..DOF {
            let slope = (y1[j] - y0[j]) / dx;
            let t = (s0[j] + s1[j] - 2.0 * slope) / dx;
            c[0][j] = t / dx;
            c[1][j] = (slope - s0[j]) / dx - t;
            c[2][j] = s0[j];
            c[3][j] = y0[j];
        }
        for row in &c {
            if let Some(joint) = row.iter().position(|v| !v.is_finite()) {
                return Err(PathError::NonFiniteResult { segment, joint });
            }
        }
        coef.push(c)
            .map_err(|_| super::ppoly::too_many::<K>(x.len()))?;
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    extern crate std;

    use super::*;
    use crate::path::Path;
    use proptest::prelude::*;
    use proptest::test_runner::{Config, RngAlgorithm, TestRng, TestRunner};
    use std::vec::Vec;

    /// Random-case count of the property tests (raise it for a long run).
    const CASES: u32 = 128;
    /// Continuity, interpolation and end conditions, relative to the largest |coefficient|
    /// times the power of the knot spacing involved: each is a handful of roundings, so a few
    /// hundred ε.
    const REL_TOL: f64 = 1e-11;

    fn runner() -> TestRunner {
        TestRunner::new_with_rng(
            Config {
                cases: CASES,
                failure_persistence: None,
                ..Config::default()
            },
            TestRng::from_seed(RngAlgorithm::ChaCha, &[11u8; 32]),
        )
    }

    /// Knots with random spacings in [0.05, 2] from a random start, waypoints in [−3, 3].
    fn instance(max_knots: usize) -> impl Strategy<Value = (Vec<f64>, Vec<[f64; 3]>)> {
        (2..=max_knots).prop_flat_map(|n| {
            (
                -5.0f64..5.0,
                proptest::collection::vec(0.05f64..2.0, n - 1),
                proptest::collection::vec(proptest::array::uniform3(-3.0f64..3.0), n),
            )
                .prop_map(|(x0, dx, y)| {
                    let mut x = Vec::with_capacity(dx.len() + 1);
                    x.push(x0);
                    for d in dx {
                        let last = *x.last().expect("non-empty");
                        x.push(last + d);
                    }
                    (x, y)
                })
        })
    }

    /// Value of derivative `order` (0 … 3) of joint `j` of segment `k` at `h` past its start.
    fn derivative(c: &[[f64; 3]; 4], j: usize, order: usize, h: f64) -> f64 {
        let (a, b, cc, d) = (c[0][j], c[1][j], c[2][j], c[3][j]);
        match order {
            0 => ((a * h + b) * h + cc) * h + d,
            1 => (3.0 * a * h + 2.0 * b) * h + cc,
            2 => 6.0 * a * h + 2.0 * b,
            _ => 6.0 * a,
        }
    }

    /// Checks interpolation, C² at interior knots, the end condition and not-a-knot C³.
    fn check(x: &[f64], y: &[[f64; 3]], end: EndCondition<3>) -> Result<(), TestCaseError> {
        let p: PiecewiseCubic<3, 16> = CubicSpline::new(x, y, end).expect("valid input");
        let n = x.len();
        let c = p.coefficients();
        prop_assert_eq!(c.len(), n - 1);
        let scale = c
            .iter()
            .flatten()
            .flatten()
            .fold(1.0f64, |m, v| m.max(v.abs()));
        let dx_max = x.windows(2).fold(1.0f64, |m, w| m.max(w[1] - w[0]));
        let tol = REL_TOL * scale * dx_max.powi(3);
        let close = |a: f64, b: f64| (a - b).abs() <= tol;
        for j in 0..3 {
            // Interpolation (also at the end of the last segment).
            for (k, yk) in y.iter().enumerate() {
                prop_assert!(close(p.eval(x[k]).q[j], yk[j]), "q(s_{}) joint {}", k, j);
            }
            let last = c.len() - 1;
            let h_last = x[n - 1] - x[n - 2];
            prop_assert!(close(derivative(&c[last], j, 0, h_last), y[n - 1][j]));
            // Continuity of q, q', q'' at interior knots: left segment's end vs right's start.
            for k in 1..n - 1 {
                let h = x[k] - x[k - 1];
                for order in 0..3 {
                    let left = derivative(&c[k - 1], j, order, h);
                    let right = derivative(&c[k], j, order, 0.0);
                    prop_assert!(close(left, right), "order {} knot {} joint {}", order, k, j);
                }
            }
            let end_d = |order| {
                (
                    derivative(&c[0], j, order, 0.0),
                    derivative(&c[last], j, order, h_last),
                )
            };
            match end {
                EndCondition::NotAKnot if n >= 4 => {
                    for (k, seg) in [(1, 0), (n - 2, n - 3)] {
                        let h = x[k] - x[k - 1];
                        let left = derivative(&c[seg], j, 3, h);
                        let right = derivative(&c[seg + 1], j, 3, 0.0);
                        prop_assert!(close(left, right), "q''' at knot {}", k);
                    }
                }
                EndCondition::NotAKnot => {
                    // n = 2: a line; n = 3: one parabola. Either way q''' = 0 throughout.
                    for seg in c {
                        prop_assert!(seg[0][j].abs() <= tol, "cubic term {}", seg[0][j]);
                    }
                    if n == 2 {
                        prop_assert!(c[0][1][j].abs() <= tol, "quadratic term");
                    }
                }
                EndCondition::Natural => {
                    let (a, b) = end_d(2);
                    prop_assert!(close(a, 0.0) && close(b, 0.0), "q'' ends {} {}", a, b);
                }
                EndCondition::Clamped { start, end } => {
                    let (a, b) = end_d(1);
                    prop_assert!(close(a, start[j]) && close(b, end[j]), "q' ends");
                }
            }
        }
        Ok(())
    }

    #[test]
    fn not_a_knot_properties() {
        runner()
            .run(&instance(12), |(x, y)| {
                check(&x, &y, EndCondition::NotAKnot)
            })
            .expect("not-a-knot");
    }

    #[test]
    fn natural_properties() {
        runner()
            .run(&instance(12), |(x, y)| check(&x, &y, EndCondition::Natural))
            .expect("natural");
    }

    #[test]
    fn clamped_properties() {
        let strategy = (
            instance(12),
            proptest::array::uniform3(-4.0f64..4.0),
            proptest::array::uniform3(-4.0f64..4.0),
        );
        runner()
            .run(&strategy, |((x, y), start, end)| {
                check(&x, &y, EndCondition::Clamped { start, end })
            })
            .expect("clamped");
    }

    #[test]
    fn reproduces_cubics_exactly() {
        // A single cubic is its own spline for not-a-knot (n ≥ 4) and for clamped with its
        // own end slopes: q = 2s³ − s² + 0.5s − 1.
        let q = |s: f64| ((2.0 * s - 1.0) * s + 0.5) * s - 1.0;
        let dq = |s: f64| (6.0 * s - 2.0) * s + 0.5;
        let x = [-1.0, -0.2, 0.5, 1.1, 2.0];
        let y: Vec<[f64; 1]> = x.iter().map(|&s| [q(s)]).collect();
        let ends = [
            EndCondition::NotAKnot,
            EndCondition::Clamped {
                start: [dq(-1.0)],
                end: [dq(2.0)],
            },
        ];
        for end in ends {
            let p: PiecewiseCubic<1, 8> = CubicSpline::new(&x, &y, end).expect("valid");
            for i in 0..=60 {
                let s = -1.5 + i as f64 * 0.06; // includes extrapolation on both sides
                let pt = p.eval(s);
                assert!((pt.q[0] - q(s)).abs() < 1e-12, "{end:?} s={s}");
                assert!((pt.dq[0] - dq(s)).abs() < 1e-11, "{end:?} s={s}");
                assert!(
                    (pt.ddq[0] - (12.0 * s - 2.0)).abs() < 1e-10,
                    "{end:?} s={s}"
                );
            }
        }
    }

    #[test]
    fn natural_spline_known_values() {
        // Natural spline through (0,0), (1,1), (2,0): σ = (1.5, 0, −1.5),
        // q = 1.5 s − 0.5 s³ on [0, 1].
        let p: PiecewiseCubic<1, 3> = CubicSpline::new(
            &[0.0, 1.0, 2.0],
            &[[0.0], [1.0], [0.0]],
            EndCondition::Natural,
        )
        .expect("valid");
        let c = p.coefficients();
        let expect = [[[-0.5], [0.0], [1.5], [0.0]], [[0.5], [-1.5], [0.0], [1.0]]];
        for (a, b) in c.iter().flatten().zip(expect.iter().flatten()) {
            assert!((a[0] - b[0]).abs() < 1e-15, "{c:?}");
        }
        // Two knots, natural: the line (scipy gives the chord too).
        let p: PiecewiseCubic<1, 2> =
            CubicSpline::new(&[1.0, 3.0], &[[1.0], [2.0]], EndCondition::Natural).expect("valid");
        assert_eq!(p.coefficients(), &[[[0.0], [0.0], [0.5], [1.0]]]);
    }

    #[test]
    fn errors() {
        type P = PiecewiseCubic<2, 4>;
        let nak = EndCondition::NotAKnot;
        let y = [[0.0; 2]; 5];
        let build =
            |x: &[f64], y: &[[f64; 2]], e| -> Result<P, PathError> { CubicSpline::new(x, y, e) };
        assert_eq!(
            build(&[0.0], &y[..1], nak),
            Err(PathError::TooFewKnots {
                given: 1,
                needed: 2
            })
        );
        assert_eq!(
            build(&[0.0, 1.0, 2.0, 3.0, 4.0], &y, nak),
            Err(PathError::TooManyKnots {
                given: 5,
                capacity: 4
            })
        );
        assert_eq!(
            build(&[0.0, 1.0, 1.0], &y[..3], nak),
            Err(PathError::KnotsNotIncreasing { index: 2 })
        );
        assert_eq!(
            build(&[0.0, f64::NAN, 2.0], &y[..3], nak),
            Err(PathError::KnotsNotIncreasing { index: 1 })
        );
        assert_eq!(
            build(&[0.0, 1.0, 2.0], &y[..2], nak),
            Err(PathError::LengthMismatch {
                expected: 3,
                given: 2
            })
        );
        let mut bad = [[0.0; 2]; 3];
        bad[2][1] = f64::INFINITY;
        assert_eq!(
            build(&[0.0, 1.0, 2.0], &bad, EndCondition::Natural),
            Err(PathError::NonFinite { index: 2, joint: 1 })
        );
        let clamped = EndCondition::Clamped {
            start: [0.0; 2],
            end: [0.0, f64::NAN],
        };
        assert_eq!(
            build(&[0.0, 1.0, 2.0], &y[..3], clamped),
            Err(PathError::NonFiniteEndCondition { knot: 2, joint: 1 })
        );
        // Spacings of 1e308 are finite, but s_2 − s_0 and 2(Δ_0 + Δ_1) overflow.
        assert!(matches!(
            build(&[-1e308, 0.0, 1e308], &y[..3], nak),
            Err(PathError::NonFiniteResult { .. })
        ));
        // A singular system (cannot come from valid knots): zero rows.
        let mut rows = [Row::<1>::ZERO; 3];
        assert_eq!(
            solve_tridiagonal(&mut rows),
            Err(PathError::SingularSystem { row: 0 })
        );
        let mut rows = [Row::<1>::ZERO; 2];
        rows[0].d = 1.0;
        assert_eq!(
            solve_tridiagonal(&mut rows),
            Err(PathError::SingularSystem { row: 1 })
        );
    }

    #[test]
    fn pivoting_solver_matches_dense_solution() {
        // A row interchange happens when |A[i+1][i]| > |U[i][i]|, as in the not-a-knot rows.
        let mut rows = [Row::<1>::ZERO; 4];
        let a = [
            [0.1, 3.0, 0.0, 0.0],
            [2.0, 1.0, 0.5, 0.0],
            [0.0, 4.0, 0.2, 1.0],
            [0.0, 0.0, 1.0, 3.0],
        ];
        let sol = [1.0, -2.0, 0.5, 3.0];
        for (i, r) in rows.iter_mut().enumerate() {
            r.lo = if i > 0 { a[i][i - 1] } else { 0.0 };
            r.d = a[i][i];
            r.up = if i < 3 { a[i][i + 1] } else { 0.0 };
            r.b = [(0..4).map(|k| a[i][k] * sol[k]).sum()];
        }
        solve_tridiagonal(&mut rows).expect("regular");
        for (r, s) in rows.iter().zip(sol) {
            assert!((r.b[0] - s).abs() < 1e-14, "{} vs {s}", r.b[0]);
        }
    }
}
