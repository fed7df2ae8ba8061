//! General second-order rows: any number `m` of one-sided constraints
//! `f_k = a_k(s) u + b_k(s) x + c_k(s) ≤ g_k` at every gridpoint, beside the `R` two-sided rows
//! of [`Gridpoint`].
//!
//! They are what a polytope `F w ≤ g` on a quantity affine in `(u, x)` becomes: a frame's
//! acceleration `w = J p′ u + (J p″ + J̇ p′) x` (a polytope approximating a norm ball), or the
//! contact wrench of an object held by a suction cup (thesis Eq. 4.6, 4.10: the wrench is
//! `A(q) q̈ + q̇ᵀ B(q) q̇ + f(q)`, affine in `(u, x)` along the path like a torque, thesis
//! Eq. 3.5). Row `k` of the polytope gives `a_k = F_k · w_a`, `b_k = F_k · w_b`,
//! `c_k = F_k · w_c` from the path coefficients `w = w_a u + w_b x + w_c`, and the limit `g_k`.
//! Hundreds to thousands of rows per gridpoint are usual, so they do not live in the
//! fixed-size gridpoint: the caller keeps their coefficients, point-major
//! ([`RowCoefficients`], row `k` of point `i` at `i·m + k`), and [`build_stages`] turns them
//! into each stage's LP rows in `(x, y)` once per solve, by the same forms as the fixed rows
//! (`g₀`, `g₁`, `g_m ± (g₀ − g₁)/2`, see [`super::constraints`]). Every pass then reads stage
//! i's rows as one contiguous slice after its own ([`crate::lp2d::maximize_parts`]): Seidel's
//! loop stays one check per row, in memory order.

use super::{Gridpoint, Scheme, ToppError};
use crate::lp2d::Row;

/// The coefficients of one general row at one point: `f = a u + b x + c`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RowCoefficients {
    /// Coefficient of the path acceleration u.
    pub a: f64,
    /// Coefficient of the squared path velocity x.
    pub b: f64,
    /// Constant term.
    pub c: f64,
}

impl RowCoefficients {
    /// All zero.
    pub const ZERO: Self = RowCoefficients {
        a: 0.0,
        b: 0.0,
        c: 0.0,
    };

    /// The row's value at `(u, x)`.
    #[inline]
    pub fn at(&self, u: f64, x: f64) -> f64 {
        self.a * u + self.b * x + self.c
    }

    fn is_finite(&self) -> bool {
        self.a.is_finite() & self.b.is_finite() & self.c.is_finite()
    }
}

/// The general rows of an instance: limits and coefficients at every point.
#[derive(Debug, Clone, Copy)]
pub struct GeneralRows<'a> {
    /// The limits `g_k` (`m` of them; finite).
    pub limit: &'a [f64],
    /// Coefficients at the N + 1 gridpoints, point-major (`(N + 1)·m`).
    pub grid: &'a [RowCoefficients],
    /// Coefficients at the N stage midpoints (`N·m`), or empty: no interior points.
    pub mid: &'a [RowCoefficients],
    /// Coefficients at the N stage ends from inside the stage (`N·m`, see
    /// [`super::StageInterior::end`]), or empty: no interior points.
    pub end: &'a [RowCoefficients],
}

impl GeneralRows<'_> {
    /// Rows per point, m.
    pub fn m(&self) -> usize {
        self.limit.len()
    }

    /// Whether there are interior points.
    pub fn has_interior(&self) -> bool {
        !self.mid.is_empty()
    }
}

/// LP rows per stage of `m` general rows: `m` (collocation), `2m` (interpolation), `4m`
/// (interior points, either scheme).
pub fn rows_per_stage(m: usize, scheme: Scheme, interior: bool) -> usize {
    if interior {
        4 * m
    } else if scheme == Scheme::Interpolation {
        2 * m
    } else {
        m
    }
}

/// The stage LP rows of the general rows, `per_stage` of each stage in order
/// ([`build_stages`]).
#[derive(Debug, Clone, Copy)]
pub struct GeneralStages<'a> {
    /// Rows per stage.
    pub per_stage: usize,
    /// Stage i's rows at `i·per_stage .. (i + 1)·per_stage`, each `(…) − g ≤ 0` in `(x, y)`.
    pub rows: &'a [Row],
}

impl<'a> GeneralStages<'a> {
    /// The rows of stage i (empty past the last).
    #[inline]
    pub fn stage(&self, i: usize) -> &'a [Row] {
        let start = i.saturating_mul(self.per_stage);
        self.rows
            .get(start..start.saturating_add(self.per_stage))
            .unwrap_or(&[])
    }
}

/// The stage LP rows of `rows` on the N + 1 gridpoints `grid` (only their `s` is read) under
/// `scheme`, into `out`: for every stage and every row k, `g₀ − g_k ≤ 0`, then (interpolation
/// or interior points) `g₁ − g_k ≤ 0`, then (interior points) `g_m ± (g₀ − g₁)/2 − g_k ≤ 0`.
/// With interior points the row then holds on the whole stage wherever it is quadratic along
/// it, like the fixed rows ([`super::constraints`]).
///
/// Errors: [`ToppError::GeneralRows`] when a slice has the wrong length, a limit or a
/// coefficient is not finite, or `out` is shorter than `N ·`[`rows_per_stage`];
/// [`ToppError::GridTooShort`] for fewer than two gridpoints.
pub fn build_stages<'o, const R: usize>(
    grid: &[Gridpoint<R>],
    rows: &GeneralRows<'_>,
    scheme: Scheme,
    out: &'o mut [Row],
) -> Result<GeneralStages<'o>, ToppError> {
    let n = grid.len().saturating_sub(1);
    if n == 0 {
        return Err(ToppError::GridTooShort {
            gridpoints: grid.len(),
        });
    }
    let m = rows.m();
    let interior = rows.has_interior();
    let per_stage = rows_per_stage(m, scheme, interior);
    let bad = ToppError::GeneralRows;
    let points = if interior { n } else { 0 };
    if rows.grid.len() != (n + 1) * m
        || rows.mid.len() != points * m
        || rows.end.len() != points * m
        || out.len() < n * per_stage
    {
        return Err(bad);
    }
    let finite = rows.limit.iter().all(|g| g.is_finite())
        && [rows.grid, rows.mid, rows.end]
            .iter()
            .all(|part| part.iter().all(RowCoefficients::is_finite));
    if !finite {
        return Err(bad);
    }
    let with_end = scheme == Scheme::Interpolation || interior;
    let as_row = |c: &RowCoefficients| Row::new(c.a, c.b, c.c);
    let mut slots = out.iter_mut();
    for i in 0..n {
        let inv_2delta = 0.5 / (grid[i + 1].s - grid[i].s);
        let here = &rows.grid[i * m..(i + 1) * m];
        let end = if interior {
            &rows.end[i * m..(i + 1) * m]
        } else {
            &rows.grid[(i + 1) * m..(i + 2) * m]
        };
        let mid = rows.mid.get(i * m..(i + 1) * m);
        for k in 0..m {
            let forms = super::constraints::stage_forms(
                as_row(&here[k]),
                with_end.then(|| as_row(&end[k])),
                mid.map(|p| as_row(&p[k])),
                inv_2delta,
            );
            for g in forms.into_iter().flatten() {
                if let Some(slot) = slots.next() {
                    *slot = Row::new(g.a, g.b, g.c - rows.limit[k]);
                }
            }
        }
    }
    let used = n * per_stage;
    Ok(GeneralStages {
        per_stage,
        rows: out.get(..used).unwrap_or(&[]),
    })
}

/// The ratio of a general row's value `f` to its limit `g`: `f / g` for `g > 0`, else
/// `1 + (f − g) / max(|g|, 1)` (≤ 1 exactly when `f ≤ g`), as for the fixed rows.
#[inline]
pub fn ratio(f: f64, g: f64) -> f64 {
    if g > 0.0 {
        f / g
    } else {
        1.0 + (f - g) / libm::fabs(g).max(1.0)
    }
}

/// The largest ratio of the general rows at one point, at `(u, x)`, and its row.
pub fn max_ratio_at(
    limit: &[f64],
    coefficients: &[RowCoefficients],
    u: f64,
    x: f64,
) -> (f64, usize) {
    let mut best = (0.0_f64, 0);
    for (k, (g, c)) in limit.iter().zip(coefficients).enumerate() {
        let r = ratio(c.at(u, x), *g);
        if r > best.0 || r.is_nan() {
            best = (r, k);
        }
    }
    best
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::panic)]
mod tests {
    use super::*;

    fn coef(a: f64, b: f64, c: f64) -> RowCoefficients {
        RowCoefficients { a, b, c }
    }

    #[test]
    fn stage_rows_are_the_rows_of_both_ends_in_x_and_y_minus_the_limit() {
        // One row u + 2x + 3 ≤ 10 at s = 0 and 2u + x ≤ 10 at s = 0.5 (Δ = 0.5, 1/2Δ = 1).
        let grid = [Gridpoint::<1>::new(0.0), Gridpoint::<1>::new(0.5)];
        let limit = [10.0];
        let points = [coef(1.0, 2.0, 3.0), coef(2.0, 1.0, 0.0)];
        let rows = GeneralRows {
            limit: &limit,
            grid: &points,
            mid: &[],
            end: &[],
        };
        let mut out = [Row::ZERO; 2];
        let st = build_stages(&grid, &rows, Scheme::Interpolation, &mut out).unwrap();
        assert_eq!(st.per_stage, 2);
        // At i, u = y − x: (2 − 1) x + 1 y + 3 − 10; at i + 1 with y: −2 x + (2 + 1) y − 10.
        assert_eq!(
            st.stage(0),
            &[Row::new(1.0, 1.0, -7.0), Row::new(-2.0, 3.0, -10.0)]
        );
        assert!(st.stage(1).is_empty());
        let mut out = [Row::ZERO; 1];
        let st = build_stages(&grid, &rows, Scheme::Collocation, &mut out).unwrap();
        assert_eq!(st.stage(0), &[Row::new(1.0, 1.0, -7.0)]);
    }

    #[test]
    fn wrong_lengths_and_non_finite_values_are_refused() {
        let grid = [Gridpoint::<1>::new(0.0), Gridpoint::<1>::new(1.0)];
        let ok = [RowCoefficients::ZERO; 2];
        let mut out = [Row::ZERO; 8];
        let try_with = |limit: &[f64], points: &[RowCoefficients], out: &mut [Row]| {
            let rows = GeneralRows {
                limit,
                grid: points,
                mid: &[],
                end: &[],
            };
            build_stages(&grid, &rows, Scheme::Interpolation, out).map(|s| s.per_stage)
        };
        assert_eq!(try_with(&[1.0], &ok, &mut out), Ok(2));
        assert_eq!(
            try_with(&[1.0], &ok[..1], &mut out),
            Err(ToppError::GeneralRows)
        );
        assert_eq!(
            try_with(&[f64::INFINITY], &ok, &mut out),
            Err(ToppError::GeneralRows)
        );
        let nan = [coef(f64::NAN, 0.0, 0.0), RowCoefficients::ZERO];
        assert_eq!(
            try_with(&[1.0], &nan, &mut out),
            Err(ToppError::GeneralRows)
        );
        assert_eq!(
            try_with(&[1.0], &ok, &mut out[..1]),
            Err(ToppError::GeneralRows)
        );
        let rows = GeneralRows {
            limit: &[1.0],
            grid: &ok,
            mid: &[],
            end: &[],
        };
        assert_eq!(
            build_stages(&grid[..1], &rows, Scheme::Collocation, &mut out).map(|s| s.per_stage),
            Err(ToppError::GridTooShort { gridpoints: 1 })
        );
    }

    #[test]
    fn the_ratio_is_the_fraction_of_a_positive_limit_and_an_excess_otherwise() {
        assert_eq!(ratio(5.0, 10.0), 0.5);
        assert_eq!(ratio(0.0, 0.0), 1.0);
        assert_eq!(ratio(-1.0, 0.0), 0.0);
        assert_eq!(ratio(-1.0, -2.0), 1.5);
        let (r, k) = max_ratio_at(
            &[1.0, 2.0],
            &[coef(1.0, 0.0, 0.0), coef(0.0, 3.0, 0.0)],
            0.5,
            1.0,
        );
        assert_eq!((r, k), (1.5, 1));
    }
}
