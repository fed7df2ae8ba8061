//! Piecewise cubic polynomials in scipy's `PPoly` form, and their evaluation.
//!
//! The path of thesis §3.2 is `q(s)`, `s ∈ [s_0, s_m]`, piecewise C² for TOPP-RA; the
//! constraints of thesis Eq. (3.5) need `q(s)`, `q'(s)` and `q''(s)` at every gridpoint. On
//! segment `k` (`s_k ≤ s < s_{k+1}`), with `h = s − s_k` and the coefficients `c_d = coef[k][d][j]`
//! (highest power first):
//!
//! ```text
//! q_j(s)   = ((c_0 h + c_1) h + c_2) h + c_3
//! q_j'(s)  = (3 c_0 h + 2 c_1) h + c_2
//! q_j''(s) = 6 c_0 h + 2 c_1
//! ```
//!
//! (Horner's scheme: 3 + 2 + 1 multiply-adds per joint.) See [`crate::notation`] for symbols.

use super::{Path, PathError, PathPoint};

/// A piecewise polynomial of degree ≤ 3 per joint with at most `K` breakpoints (`K − 1`
/// segments). On segment `k`, `q_j(s) = Σ_{d=0..3} coef[k][d][j] · (s − s_k)^(3−d)` (scipy's
/// `PPoly` convention: highest power first).
///
/// **Segments and extrapolation.** The segment of `s` is the `k` with `s_k ≤ s < s_{k+1}`
/// (right-continuous, as scipy's `PPoly`); `s = s_m` belongs to the last segment. Outside
/// `[s_0, s_m]` the end polynomials are extended (scipy's `extrapolate=True`): `s < s_0` uses
/// segment 0, `s > s_m` the last one. A NaN `s` gives NaN in every output.
///
/// ```
/// use toptrack_core::path::{Path, PiecewiseCubic};
///
/// // q(s) = s² on [0, 1], then q(s) = 1 + 2 (s − 1) on [1, 2].
/// let coef = [[[0.0], [1.0], [0.0], [0.0]], [[0.0], [0.0], [2.0], [1.0]]];
/// let p = PiecewiseCubic::<1, 3>::new(&[0.0, 1.0, 2.0], &coef)?;
/// let pt = p.eval(0.5);
/// assert_eq!((pt.q[0], pt.dq[0], pt.ddq[0]), (0.25, 1.0, 2.0));
/// assert_eq!(p.eval(1.5).q[0], 2.0);
/// assert_eq!(p.eval(3.0).q[0], 5.0); // the last segment extended
/// # Ok::<(), toptrack_core::path::PathError>(())
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct PiecewiseCubic<const DOF: usize, const K: usize> {
    /// `s_0 < … < s_m`, `2 ≤ m + 1 ≤ K`.
    breakpoints: heapless::Vec<f64, K>,
    /// `m` segments (capacity `K`: the spline solver keeps one more row in it while it works).
    coef: heapless::Vec<[[f64; DOF]; 4], K>,
}

impl<const DOF: usize, const K: usize> PiecewiseCubic<DOF, K> {
    /// From breakpoints `s_0 < … < s_m` and per-segment coefficients `coef[k][d][j]`
    /// (m segments). Validates counts, monotonicity and finiteness.
    ///
    /// Errors, in the order checked: [`PathError::TooFewKnots`] (fewer than 2 breakpoints),
    /// [`PathError::TooManyKnots`] (more than `K`), [`PathError::LengthMismatch`]
    /// (`coef.len() ≠ breakpoints.len() − 1`), [`PathError::KnotsNotIncreasing`],
    /// [`PathError::NonFinite`] (`index` = segment).
    ///
    /// ```
    /// use toptrack_core::path::{PathError, PiecewiseCubic};
    ///
    /// let seg = [[0.0; 2]; 4];
    /// assert!(PiecewiseCubic::<2, 4>::new(&[0.0, 1.0], &[seg]).is_ok());
    /// assert_eq!(
    ///     PiecewiseCubic::<2, 4>::new(&[0.0, 1.0, 0.5], &[seg, seg]),
    ///     Err(PathError::KnotsNotIncreasing { index: 2 })
    /// );
    /// ```
    pub fn new(breakpoints: &[f64], coef: &[[[f64; DOF]; 4]]) -> Result<Self, PathError> {
        validate_knots::<K>(breakpoints)?;
        let segments = breakpoints.len() - 1;
        if coef.len() != segments {
            return Err(PathError::LengthMismatch {
                expected: segments,
                given: coef.len(),
            });
        }
        check_finite(coef)?;
        let mut out = Self::empty();
        // Capacities were checked above, so neither copy can fail.
        out.breakpoints
            .extend_from_slice(breakpoints)
            .map_err(|_| too_many::<K>(breakpoints.len()))?;
        out.coef
            .extend_from_slice(coef)
            .map_err(|_| too_many::<K>(breakpoints.len()))?;
        Ok(out)
    }

    /// No breakpoints, no segments: only a starting point for the constructors of this module.
    pub(super) const fn empty() -> Self {
        const {
            assert!(
                K >= 2,
                "a PiecewiseCubic needs room for at least 2 breakpoints"
            )
        };
        Self {
            breakpoints: heapless::Vec::new(),
            coef: heapless::Vec::new(),
        }
    }

    /// Mutable access for the spline solver (same module tree).
    pub(super) fn parts_mut(
        &mut self,
    ) -> (
        &mut heapless::Vec<f64, K>,
        &mut heapless::Vec<[[f64; DOF]; 4], K>,
    ) {
        (&mut self.breakpoints, &mut self.coef)
    }

    /// The breakpoints.
    ///
    /// ```
    /// # use toptrack_core::path::PiecewiseCubic;
    /// let p = PiecewiseCubic::<1, 4>::new(&[0.0, 2.0], &[[[0.0], [0.0], [1.0], [0.0]]])?;
    /// assert_eq!(p.breakpoints(), &[0.0, 2.0]);
    /// # Ok::<(), toptrack_core::path::PathError>(())
    /// ```
    pub fn breakpoints(&self) -> &[f64] {
        &self.breakpoints
    }

    /// Coefficients of every segment, `coef[k][d][j]`.
    ///
    /// ```
    /// # use toptrack_core::path::PiecewiseCubic;
    /// let c = [[[1.0], [2.0], [3.0], [4.0]]];
    /// let p = PiecewiseCubic::<1, 2>::new(&[0.0, 1.0], &c)?;
    /// assert_eq!(p.coefficients(), &c);
    /// # Ok::<(), toptrack_core::path::PathError>(())
    /// ```
    pub fn coefficients(&self) -> &[[[f64; DOF]; 4]] {
        &self.coef
    }

    /// Number of polynomial segments, `m` = breakpoints − 1 (at least 1).
    ///
    /// ```
    /// # use toptrack_core::path::PiecewiseCubic;
    /// let p = PiecewiseCubic::<1, 8>::new(&[0.0, 1.0, 3.0], &[[[0.0]; 4]; 2])?;
    /// assert_eq!(p.segment_count(), 2);
    /// # Ok::<(), toptrack_core::path::PathError>(())
    /// ```
    #[inline]
    pub fn segment_count(&self) -> usize {
        self.coef.len()
    }

    /// The segment `k` that [`Path::eval`] uses for `s`: the largest `k < m` with `s_k ≤ s`, or 0
    /// (also for `s < s_0` and NaN). Binary search, O(log m).
    ///
    /// ```
    /// # use toptrack_core::path::PiecewiseCubic;
    /// let p = PiecewiseCubic::<1, 8>::new(&[0.0, 1.0, 3.0], &[[[0.0]; 4]; 2])?;
    /// assert_eq!(
    ///     [-1.0, 0.0, 0.99, 1.0, 3.0, 9.0].map(|s| p.segment_of(s)),
    ///     [0, 0, 0, 1, 1, 1]
    /// );
    /// # Ok::<(), toptrack_core::path::PathError>(())
    /// ```
    #[inline]
    pub fn segment_of(&self, s: f64) -> usize {
        // The interior breakpoints s_1 … s_{m−1}; the count of those ≤ s is the segment.
        let m = self.coef.len();
        self.breakpoints
            .get(1..m)
            .map_or(0, |interior| interior.partition_point(|&b| b <= s))
    }

    /// Like [`Self::segment_of`], starting from a guess: O(1) when `s` lies in segment `hint` or
    /// a neighbour of it, a binary search otherwise. Always returns what `segment_of(s)` does.
    #[inline]
    pub fn segment_near(&self, s: f64, hint: usize) -> usize {
        let m = self.coef.len();
        let k = if hint < m { hint } else { m.saturating_sub(1) };
        if self.contains(k, s) {
            k
        } else if self.contains(k + 1, s) {
            k + 1
        } else if k > 0 && self.contains(k - 1, s) {
            k - 1
        } else {
            self.segment_of(s)
        }
    }

    /// p, p', p'' at `s` as the limit from below: where `s` is an interior breakpoint `s_k`,
    /// the segment that ends there (k − 1) instead of the one that starts there, which
    /// [`Path::eval`] uses. The two differ where the path is only C¹ (p'' jumps) or C⁰; the
    /// constraints of a stage that ends at `s_k` hold with the segment before it.
    ///
    /// ```
    /// use toptrack_core::path::{Path, PiecewiseCubic};
    /// // q = s² on [0, 1], then q = 2s − 1 on [1, 2]: p'' jumps from 2 to 0 at s = 1.
    /// let coef = [[[0.0], [1.0], [0.0], [0.0]], [[0.0], [0.0], [2.0], [1.0]]];
    /// let p = PiecewiseCubic::<1, 3>::new(&[0.0, 1.0, 2.0], &coef)?;
    /// assert_eq!((p.eval(1.0).ddq[0], p.eval_left(1.0).ddq[0]), (0.0, 2.0));
    /// assert_eq!(p.eval_left(1.5), p.eval(1.5));
    /// # Ok::<(), toptrack_core::path::PathError>(())
    /// ```
    pub fn eval_left(&self, s: f64) -> PathPoint<DOF> {
        let k = self.segment_of(s);
        if k > 0 && self.breakpoints.get(k) == Some(&s) {
            self.eval_segment(k - 1, s)
        } else {
            self.eval_segment(k, s)
        }
    }

    /// The smallest and largest value of joint `j` over `[s_0, s_m]` and where they are
    /// reached, exactly: on each segment the cubic's extremes are at its ends or at the roots
    /// of its derivative `3c₀h² + 2c₁h + c₂` (a quadratic, solved in closed form). `None` for
    /// `j ≥ DOF`.
    ///
    /// ```
    /// use toptrack_core::path::{JointRange, PiecewiseCubic};
    /// // q(s) = 4 s (1 − s) on [0, 1]: 0 at both ends, 1 at s = 0.5.
    /// let p = PiecewiseCubic::<1, 2>::new(&[0.0, 1.0], &[[[0.0], [-4.0], [4.0], [0.0]]])?;
    /// let r = p.joint_range(0).unwrap();
    /// assert_eq!((r.max, r.s_max), (1.0, 0.5));
    /// assert_eq!((r.min, r.s_min), (0.0, 0.0));
    /// # Ok::<(), toptrack_core::path::PathError>(())
    /// ```
    pub fn joint_range(&self, j: usize) -> Option<JointRange> {
        if j >= DOF {
            return None;
        }
        let mut r = JointRange {
            min: f64::INFINITY,
            s_min: f64::NAN,
            max: f64::NEG_INFINITY,
            s_max: f64::NAN,
        };
        for (k, c) in self.coef.iter().enumerate() {
            let (Some(&a), Some(&b)) = (self.breakpoints.get(k), self.breakpoints.get(k + 1))
            else {
                break;
            };
            let (c0, c1, c2, c3) = (c[0][j], c[1][j], c[2][j], c[3][j]);
            let value = |h: f64| ((c0 * h + c1) * h + c2) * h + c3;
            let len = b - a;
            let mut visit = |h: f64| {
                if (0.0..=len).contains(&h) {
                    let v = value(h);
                    if v < r.min {
                        (r.min, r.s_min) = (v, a + h);
                    }
                    if v > r.max {
                        (r.max, r.s_max) = (v, a + h);
                    }
                }
            };
            visit(0.0);
            visit(len);
            for h in quadratic_roots(3.0 * c0, 2.0 * c1, c2)
                .into_iter()
                .flatten()
            {
                visit(h);
            }
        }
        Some(r)
    }

    /// [`Self::segment_near`] out of line: the rare case of [`Path::eval_with_cursor`] (`s` left
    /// the cursor's segment), kept out of the sampling loop that the fast path is inlined into.
    #[cold]
    #[inline(never)]
    fn segment_near_cold(&self, s: f64, hint: usize) -> usize {
        self.segment_near(s, hint)
    }

    /// Whether [`Self::segment_of`]`(s) == k` (false for `k ≥ m`).
    #[inline]
    fn contains(&self, k: usize, s: f64) -> bool {
        let m = self.coef.len();
        if k >= m {
            return false;
        }
        let above_start = k == 0 || self.breakpoints.get(k).is_some_and(|&b| b <= s);
        let below_end = k + 1 == m || self.breakpoints.get(k + 1).is_some_and(|&b| s < b);
        above_start && below_end
    }

    /// p, p', p'' of segment `k` at `s` (Horner, see the module docs). `k` out of range (never
    /// the case for the indices this type computes) gives [`PathPoint::ZERO`].
    #[inline(always)]
    // Seven arrays indexed in lock-step read best (and vectorize) as one index loop.
    #[allow(clippy::needless_range_loop)]
    fn eval_segment(&self, k: usize, s: f64) -> PathPoint<DOF> {
        let (Some(&s_k), Some(c)) = (self.breakpoints.get(k), self.coef.get(k)) else {
            return PathPoint::ZERO;
        };
        let h = s - s_k;
        let mut out = PathPoint::ZERO;
        for j in 0..DOF {
            let (c0, c1, c2, c3) = (c[0][j], c[1][j], c[2][j], c[3][j]);
            out.q[j] = ((c0 * h + c1) * h + c2) * h + c3;
            out.dq[j] = (3.0 * c0 * h + 2.0 * c1) * h + c2;
            out.ddq[j] = 6.0 * c0 * h + 2.0 * c1;
        }
        out
    }
}

impl<const DOF: usize, const K: usize> Path<DOF> for PiecewiseCubic<DOF, K> {
    /// `(s_0, s_m)`.
    ///
    /// ```
    /// use toptrack_core::path::{Path, PiecewiseCubic};
    /// let p = PiecewiseCubic::<1, 4>::new(&[0.5, 2.0], &[[[0.0]; 4]])?;
    /// assert_eq!(p.s_range(), (0.5, 2.0));
    /// # Ok::<(), toptrack_core::path::PathError>(())
    /// ```
    #[inline]
    fn s_range(&self) -> (f64, f64) {
        match (self.breakpoints.first(), self.breakpoints.last()) {
            (Some(&a), Some(&b)) => (a, b),
            _ => (0.0, 0.0),
        }
    }

    /// p, p', p'' at `s`: binary search for the segment, then Horner. Outside `[s_0, s_m]` the
    /// end segments are extended (scipy `extrapolate=True`).
    ///
    /// ```
    /// use toptrack_core::path::{Path, PiecewiseCubic};
    /// // q(s) = s³ on [0, 2].
    /// let p = PiecewiseCubic::<1, 2>::new(&[0.0, 2.0], &[[[1.0], [0.0], [0.0], [0.0]]])?;
    /// let pt = p.eval(1.5);
    /// assert_eq!((pt.q[0], pt.dq[0], pt.ddq[0]), (3.375, 6.75, 9.0));
    /// # Ok::<(), toptrack_core::path::PathError>(())
    /// ```
    #[inline]
    fn eval(&self, s: f64) -> PathPoint<DOF> {
        self.eval_segment(self.segment_of(s), s)
    }

    /// [`Path::eval`] with a cursor holding the last segment: O(1) while `s` moves to the same or
    /// a neighbouring segment (forward or backward), so sampling a trajectory of `n` points over
    /// `m` segments costs O(n + m); farther jumps fall back to the binary search. The result is
    /// always exactly that of [`Path::eval`]. Any cursor value is accepted; start it at 0.
    ///
    /// ```
    /// use toptrack_core::path::{Path, PiecewiseCubic};
    /// let p = PiecewiseCubic::<1, 4>::new(&[0.0, 1.0, 2.0], &[[[1.0], [0.0], [0.0], [0.0]]; 2])?;
    /// let mut cursor = 0;
    /// for i in 0..=2000 {
    ///     let s = i as f64 * 1e-3;
    ///     assert_eq!(p.eval_with_cursor(s, &mut cursor), p.eval(s));
    /// }
    /// assert_eq!(cursor, 1);
    /// # Ok::<(), toptrack_core::path::PathError>(())
    /// ```
    #[inline(always)]
    fn eval_with_cursor(&self, s: f64, cursor: &mut usize) -> PathPoint<DOF> {
        // Fast path, the usual case while sampling: `s_k ≤ s < s_{k+1}` for the cursor's k < m
        // means exactly k interior breakpoints are ≤ s, i.e. `segment_of(s) == k`.
        let k = *cursor;
        let inside = k < self.coef.len()
            && self.breakpoints.get(k).is_some_and(|&lo| lo <= s)
            && self.breakpoints.get(k + 1).is_some_and(|&hi| s < hi);
        let k = if inside {
            k
        } else {
            self.segment_near_cold(s, k)
        };
        *cursor = k;
        self.eval_segment(k, s)
    }
}

/// The `TooManyKnots` error for `given` knots.
pub(super) fn too_many<const K: usize>(given: usize) -> PathError {
    PathError::TooManyKnots { given, capacity: K }
}

/// At least 2 and at most `K` knots, finite and strictly increasing.
pub(super) fn validate_knots<const K: usize>(knots: &[f64]) -> Result<(), PathError> {
    if knots.len() < 2 {
        return Err(PathError::TooFewKnots {
            given: knots.len(),
            needed: 2,
        });
    }
    if knots.len() > K {
        return Err(too_many::<K>(knots.len()));
    }
    let mut prev = f64::NEG_INFINITY;
    for (index, &x) in knots.iter().enumerate() {
        // `!(x > prev)` also catches NaN; `is_finite` catches ±∞.
        if !x.is_finite() || x <= prev {
            return Err(PathError::KnotsNotIncreasing { index });
        }
        prev = x;
    }
    Ok(())
}

/// Every coefficient finite, else `NonFinite { index: segment, joint }`.
fn check_finite<const DOF: usize>(coef: &[[[f64; DOF]; 4]]) -> Result<(), PathError> {
    for (index, seg) in coef.iter().enumerate() {
        for row in seg {
            if let Some(joint) = row.iter().position(|v| !v.is_finite()) {
                return Err(PathError::NonFinite { index, joint });
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    extern crate std;

    use super::*;
    use proptest::prelude::*;
    use proptest::test_runner::{Config, RngAlgorithm, TestRng, TestRunner};
    use std::vec::Vec;

    /// Random-case count of the property tests (raise it for a long run).
    const CASES: u32 = 256;
    /// Step of the central finite differences.
    const FD_STEP: f64 = 1e-6;
    /// Central differences of step h are accurate to O(h²·|q'''|) plus rounding O(ε·|q|/h);
    /// with |coef| ≤ 10 and h = 1e-6 that is ≈ 1e-9, so 1e-7 leaves margin.
    const FD_TOL: f64 = 1e-7;

    fn runner() -> TestRunner {
        let seed = [7u8; 32];
        TestRunner::new_with_rng(
            Config {
                cases: CASES,
                failure_persistence: None,
                ..Config::default()
            },
            TestRng::from_seed(RngAlgorithm::ChaCha, &seed),
        )
    }

    /// 4 segments of 3 joints on [0, 0.3, 1, 1.5, 2.5].
    fn sample() -> PiecewiseCubic<3, 8> {
        let bp = [0.0, 0.3, 1.0, 1.5, 2.5];
        let mut coef = [[[0.0; 3]; 4]; 4];
        for (k, seg) in coef.iter_mut().enumerate() {
            for (d, row) in seg.iter_mut().enumerate() {
                for (j, v) in row.iter_mut().enumerate() {
                    *v = ((k * 16 + d * 4 + j) as f64 * 0.731).sin() * 5.0;
                }
            }
        }
        PiecewiseCubic::new(&bp, &coef).expect("valid")
    }

    #[test]
    fn derivatives_match_finite_differences() {
        let p = sample();
        for i in 0..=250 {
            let s = -0.2 + i as f64 * 0.0117;
            // Stay away from breakpoints, where p'' of this (non-spline) sample jumps.
            if p.breakpoints().iter().any(|b| (b - s).abs() < 1e-3) {
                continue;
            }
            let (lo, mid, hi) = (p.eval(s - FD_STEP), p.eval(s), p.eval(s + FD_STEP));
            for j in 0..3 {
                let dq = (hi.q[j] - lo.q[j]) / (2.0 * FD_STEP);
                let ddq = (hi.dq[j] - lo.dq[j]) / (2.0 * FD_STEP);
                assert!((dq - mid.dq[j]).abs() < FD_TOL, "s={s} j={j}");
                assert!((ddq - mid.ddq[j]).abs() < FD_TOL, "s={s} j={j}");
            }
        }
    }

    #[test]
    fn segments_are_right_continuous_and_extend() {
        let p = sample();
        let bp = p.breakpoints().to_vec();
        assert_eq!(p.segment_of(bp[0] - 10.0), 0);
        assert_eq!(p.segment_of(bp[1]), 1);
        assert_eq!(p.segment_of(bp[4]), 3);
        assert_eq!(p.segment_of(bp[4] + 10.0), 3);
        assert_eq!(p.segment_of(f64::NAN), 0);
        assert!(p.eval(f64::NAN).q.iter().all(|v| v.is_nan()));
        // At s_k exactly the value is the constant term of segment k.
        assert_eq!(p.eval(bp[2]).q, p.coefficients()[2][3]);
        assert_eq!(p.s_range(), (0.0, 2.5));
    }

    #[test]
    fn cursor_equals_binary_search() {
        let p = sample();
        let same = |a: &PathPoint<3>, b: &PathPoint<3>| {
            a.q.iter()
                .chain(&a.dq)
                .chain(&a.ddq)
                .zip(b.q.iter().chain(&b.dq).chain(&b.ddq))
                .all(|(x, y)| x.to_bits() == y.to_bits())
        };
        // Random order over and beyond the range.
        runner()
            .run(
                &(proptest::collection::vec(-1.0f64..3.5, 1..64), 0usize..10),
                |(ss, start)| {
                    let mut cursor = start;
                    for s in ss {
                        let a = p.eval_with_cursor(s, &mut cursor);
                        prop_assert!(same(&a, &p.eval(s)));
                        prop_assert_eq!(cursor, p.segment_of(s));
                    }
                    Ok(())
                },
            )
            .expect("random order");
        // Monotone sequences, forward and backward, with small random steps.
        runner()
            .run(
                &(
                    proptest::collection::vec(0.0f64..0.2, 1..100),
                    any::<bool>(),
                ),
                |(steps, backward)| {
                    let mut s = if backward { 3.0 } else { -0.5 };
                    let mut cursor = 0;
                    for step in steps {
                        s += if backward { -step } else { step };
                        let a = p.eval_with_cursor(s, &mut cursor);
                        prop_assert!(same(&a, &p.eval(s)));
                    }
                    Ok(())
                },
            )
            .expect("monotone");
        // Exactly on every breakpoint, both directions.
        let bp: Vec<f64> = p.breakpoints().to_vec();
        let mut cursor = 0;
        for &s in bp.iter().chain(bp.iter().rev()) {
            assert!(same(&p.eval_with_cursor(s, &mut cursor), &p.eval(s)));
        }
    }

    #[test]
    fn errors() {
        let seg = [[0.0; 2]; 4];
        type P = PiecewiseCubic<2, 3>;
        assert_eq!(
            P::new(&[0.0], &[]),
            Err(PathError::TooFewKnots {
                given: 1,
                needed: 2
            })
        );
        assert_eq!(
            P::new(&[0.0, 1.0, 2.0, 3.0], &[seg; 3]),
            Err(PathError::TooManyKnots {
                given: 4,
                capacity: 3
            })
        );
        assert_eq!(
            P::new(&[0.0, 1.0, 2.0], &[seg]),
            Err(PathError::LengthMismatch {
                expected: 2,
                given: 1
            })
        );
        for bad in [f64::NAN, f64::INFINITY, 1.0, 0.5] {
            assert_eq!(
                P::new(&[0.0, 1.0, bad], &[seg; 2]),
                Err(PathError::KnotsNotIncreasing { index: 2 })
            );
        }
        assert_eq!(
            P::new(&[f64::NEG_INFINITY, 1.0], &[seg]),
            Err(PathError::KnotsNotIncreasing { index: 0 })
        );
        let mut nan = [seg; 2];
        nan[1][2][1] = f64::NAN;
        assert_eq!(
            P::new(&[0.0, 1.0, 2.0], &nan),
            Err(PathError::NonFinite { index: 1, joint: 1 })
        );
        // A full-capacity path works (K breakpoints, K − 1 segments).
        assert!(P::new(&[0.0, 1.0, 2.0], &[seg; 2]).is_ok());
    }
}

/// The range of one joint along a path ([`PiecewiseCubic::joint_range`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointRange {
    /// Smallest value.
    pub min: f64,
    /// Where it is reached (the first such s).
    pub s_min: f64,
    /// Largest value.
    pub max: f64,
    /// Where it is reached (the first such s).
    pub s_max: f64,
}

/// Real roots of `a h² + b h + c` (a linear or constant polynomial when `a = 0`), in the
/// cancellation-free form `q = −(b + sign(b) √D)/2`, roots `q/a` and `c/q`.
fn quadratic_roots(a: f64, b: f64, c: f64) -> [Option<f64>; 2] {
    if a == 0.0 {
        return [(b != 0.0).then(|| -c / b), None];
    }
    let d = b * b - 4.0 * a * c;
    if d < 0.0 {
        return [None, None];
    }
    let q = -0.5 * (b + libm::copysign(libm::sqrt(d), b));
    if q == 0.0 {
        // b = 0 and c = 0: a double root at 0.
        return [Some(0.0), None];
    }
    [Some(q / a), Some(c / q)]
}
