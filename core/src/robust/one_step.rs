//! The robust one-step set `Q_i(𝕀)` of one stage (thesis §6.3.2, Prop. 7): the x from which
//! some u satisfies every robust row and steers x into the target interval 𝕀 (Eq. 6.13).
//!
//! For a fixed x every robust row is convex in u, so the admissible u form an interval
//! ([`RobustStage::u_interval`], closed form). Write `gap(x) = max lower ends − min upper ends`
//! (+∞ where one row alone is empty): the feasible x are `{gap ≤ 0}`. On the rows' common
//! domain (closed form too) `gap` is convex — lower ends of a convex set's sections are convex
//! in x, upper ends concave — so `Q_i(𝕀)` is an interval (Prop. 7) whose ends are the roots of
//! `gap` on either side of any feasible point. They are found by a bracketing root finder
//! (Illinois regula falsi with forced bisection whenever the bracket does not halve every
//! two steps) that only ever moves the *inner* end to points verified feasible. See the module
//! documentation of [`crate::robust`] for the error bound.

use super::row::{RobustRow, linear_sublevel};
use super::{Perturbation, X_ABS_TOL, X_HUGE, X_REL_TOL};
use crate::lp2d::Row;
use crate::topp::constraints::{SLOTS_PER_CONSTRAINT, stage_velocity};
use crate::topp::{Gridpoint, Interval, RowBounds, Scheme, StagePoints};

/// Root-finder iterations per end; the bisection safeguard reaches [`X_REL_TOL`] from a
/// bracket of relative width 1 in ≈ 80, so this cap is only hit on absurd brackets (and then
/// the inner, verified end is returned).
const MAX_ROOT_ITERS: usize = 200;

/// Golden-section iterations when no candidate point is feasible (shrinks the bracket by
/// 0.618¹²⁰ ≈ 1e-25).
const GOLDEN_ITERS: usize = 120;

/// Growth steps of the upper bracket when nothing bounds x (×4 each, from ≥ 1 to [`X_HUGE`]).
const GROWTH_STEPS: usize = 64;

/// All robust rows of one stage in closed form (the `row` module), ready to be evaluated at
/// many x: build it once per stage (or per control tick) with [`RobustStage::new`] /
/// [`RobustStage::with_delta`].
///
/// Rows (thesis Eq. 6.18–6.20, one upper and one lower per finite bound):
/// * gridpoint i at `(u, x)`:
///   `a u + b x + c + R ‖W (u, x, 1)‖ ≤ hi`, `a u + b x + c − R ‖W (u, x, 1)‖ ≥ lo`;
/// * [`Scheme::Interpolation`] adds gridpoint i + 1 at `(u, y)`, `y = x + 2Δu` (thesis
///   §3.8.4): `a' u + b' y + c' ± R ‖W (u, y, 1)‖` against the same bounds.
#[derive(Debug, Clone, Copy)]
pub struct RobustStage<const R: usize> {
    rows: [[RobustRow; SLOTS_PER_CONSTRAINT]; R],
    m: usize,
    /// `1 / 2Δ`.
    inv_2delta: f64,
    /// `x_max` of gridpoint i.
    x_max: f64,
    /// `x_max` of gridpoint i + 1 (bounds the target).
    next_x_max: f64,
}

impl<const R: usize> RobustStage<R> {
    /// The robust rows of stage i (`here` = gridpoint i, `next` = gridpoint i + 1,
    /// `Δ = next.s − here.s`), and with the stage's interior points the rows that hold the
    /// constraints along the whole stage (those of `topp::constraints`' stage LP: the rows of
    /// the stage's end where the scheme lacks them, the midpoint combinations, the velocity
    /// rows), unperturbed; the scheme's rows at the stage's end are then those of its end point
    /// ([`StagePoints::end`]). The robust sets are never larger than the nominal ones of the same
    /// instance: every nominal row is here, the scheme's rows perturbed.
    pub fn new(
        here: &Gridpoint<R>,
        next: &Gridpoint<R>,
        interior: Option<StagePoints<'_, R>>,
        bounds: &RowBounds<R>,
        scheme: Scheme,
        p: &Perturbation<R>,
    ) -> Self {
        let delta = next.s - here.s;
        let end = interior.map_or(next, |pts| pts.end);
        let mut stage = Self::with_delta(here, end, bounds, scheme, p, delta);
        if let Some(pts) = interior {
            stage.add_interior_rows(here, pts, bounds, scheme, delta);
        }
        stage
    }

    /// The unperturbed rows of [`Self::new`] that the interior points bring, in `(u, x)`:
    /// `g₀ = a u + b x + c`, `g₁ = (a' + 2Δ b') u + b' x + c'` (the end point's),
    /// `g_m = (a_m + Δ b_m) u + b_m x + c_m`, the combinations `g_m ± (g₀ − g₁)/2` against both
    /// bounds, `g₁` itself under collocation; and the stage's velocity caps or rows
    /// (`y = x + 2Δu`: a row `c_x x + c_y y + c` is `2Δ c_y u + (c_x + c_y) x + c`).
    fn add_interior_rows(
        &mut self,
        here: &Gridpoint<R>,
        pts: StagePoints<'_, R>,
        bounds: &RowBounds<R>,
        scheme: Scheme,
        delta: f64,
    ) {
        let (mp, end) = (pts.mid, pts.end);
        let flat = self.rows.as_flattened_mut();
        let mut m = self.m;
        let mut push_row = |row: RobustRow| {
            if let Some(slot) = flat.get_mut(m) {
                *slot = row;
                m += 1;
            }
        };
        let nominal = |(a, b, c): (f64, f64, f64)| RobustRow::new(a, b, c, 0.0, [1.0; 3], 0.0);
        for k in 0..R {
            let (lo, hi) = (bounds.lo[k], bounds.hi[k]);
            if !lo.is_finite() && !hi.is_finite() {
                continue;
            }
            let g0 = (here.a[k], here.b[k], here.c[k]);
            let g1 = (end.a[k] + 2.0 * delta * end.b[k], end.b[k], end.c[k]);
            let gm = (mp.a[k] + delta * mp.b[k], mp.b[k], mp.c[k]);
            let d = (
                0.5 * (g0.0 - g1.0),
                0.5 * (g0.1 - g1.1),
                0.5 * (g0.2 - g1.2),
            );
            let mut sides = |(a, b, c): (f64, f64, f64)| {
                if hi.is_finite() {
                    push_row(nominal((a, b, c - hi)));
                }
                if lo.is_finite() {
                    push_row(nominal((-a, -b, lo - c)));
                }
            };
            if scheme == Scheme::Collocation {
                sides(g1);
            }
            sides((gm.0 + d.0, gm.1 + d.1, gm.2 + d.2));
            sides((gm.0 - d.0, gm.1 - d.1, gm.2 - d.2));
        }
        let caps = stage_velocity(here, mp, end, |row| {
            push_row(nominal((2.0 * delta * row.b, row.a + row.b, row.c)));
        });
        self.m = m;
        (self.x_max, self.next_x_max) = caps;
    }

    /// As [`RobustStage::new`] but with the distance to the target gridpoint given: the TOPT
    /// law steers from a point between gridpoints to the next one over the *remaining*
    /// distance `δ = s_{i+1} − s` (ARCHITECTURE.md, TOPT law step 4), with `here` holding the
    /// coefficients at the current s. `delta` must be > 0.
    pub fn with_delta(
        here: &Gridpoint<R>,
        next: &Gridpoint<R>,
        bounds: &RowBounds<R>,
        scheme: Scheme,
        p: &Perturbation<R>,
        delta: f64,
    ) -> Self {
        let two_delta = 2.0 * delta;
        let mut rows = [[RobustRow::FREE; SLOTS_PER_CONSTRAINT]; R];
        let mut m = 0;
        {
            let flat = rows.as_flattened_mut();
            // Row k's upper side `a u + b x + c − hi + R‖·‖ ≤ 0` and lower side
            // `−a u − b x + lo − c + R‖·‖ ≤ 0` (finite bounds only), the norm taken at
            // `x + t u`.
            let mut push_sides = |k: usize, (a, b, c): (f64, f64, f64), t: f64| {
                let (lo, hi) = (bounds.lo[k], bounds.hi[k]);
                let (r, w) = (p.radius[k], p.weight_of(k));
                let upper = hi
                    .is_finite()
                    .then(|| RobustRow::new(a, b, c - hi, r, w, t));
                let lower = lo
                    .is_finite()
                    .then(|| RobustRow::new(-a, -b, lo - c, r, w, t));
                for row in [upper, lower].into_iter().flatten() {
                    if let Some(slot) = flat.get_mut(m) {
                        *slot = row;
                        m += 1;
                    }
                }
            };
            for k in 0..R {
                push_sides(k, (here.a[k], here.b[k], here.c[k]), 0.0);
                if scheme == Scheme::Interpolation {
                    // a' u + b' (x + 2Δu) + c' = (a' + 2Δ b') u + b' x + c'
                    let a = next.a[k] + two_delta * next.b[k];
                    push_sides(k, (a, next.b[k], next.c[k]), two_delta);
                }
            }
        }
        RobustStage {
            rows,
            m,
            inv_2delta: 1.0 / two_delta,
            x_max: here.x_max,
            next_x_max: next.x_max,
        }
    }

    fn active_rows(&self) -> &[RobustRow] {
        self.rows.as_flattened().get(..self.m).unwrap_or(&[])
    }

    /// The u admissible for every robust row at `x` that also steer x into `target`
    /// (`x + 2Δu ∈ target`): the closed-form interval `[u_lo, u_hi]`, or `None` when empty.
    /// O(rows), no iteration. `target` is used as given (no clamping), x is not checked
    /// against `x_max`.
    #[inline]
    pub fn u_interval(&self, x: f64, target: Interval) -> Option<Interval> {
        let (lo, hi) = self.bracket_u(x, target, &[])?;
        if lo <= hi {
            Some(Interval::new(lo, hi))
        } else {
            None
        }
    }

    /// `(max lower ends, min upper ends)`, `None` if a row alone is empty at x.
    #[inline]
    fn bracket_u(&self, x: f64, target: Interval, rows: &[Row]) -> Option<(f64, f64)> {
        let mut lo = (target.lo - x) * self.inv_2delta;
        let mut hi = (target.hi - x) * self.inv_2delta;
        for row in self.active_rows() {
            let (l, h) = row.u_interval(x)?;
            lo = lo.max(l);
            hi = hi.min(h);
        }
        // A stage row `α x + β y + γ ≤ 0` with `y = x + 2Δu` is `2Δβ u ≤ −γ − (α + β) x`.
        let two_delta = 1.0 / self.inv_2delta;
        for row in rows {
            let (l, h) = linear_sublevel(two_delta * row.b, -row.c - (row.a + row.b) * x)?;
            lo = lo.max(l);
            hi = hi.min(h);
        }
        Some((lo, hi))
    }

    /// `gap(x) = max lower − min upper` (≤ 0 ⇔ feasible); +∞ where a row is empty, NaN → +∞.
    #[inline]
    fn gap(&self, x: f64, target: Interval, rows: &[Row]) -> f64 {
        match self.bracket_u(x, target, rows) {
            Some((lo, hi)) => {
                let g = lo - hi;
                if g.is_nan() { f64::INFINITY } else { g }
            }
            None => f64::INFINITY,
        }
    }

    /// The x-interval where every row's u-set is non-empty, intersected with `[0, x_max]`.
    fn x_domain(&self, rows: &[Row]) -> Option<(f64, f64)> {
        let (mut lo, mut hi) = (0.0_f64, self.x_max);
        for row in self.active_rows() {
            let (l, h) = row.x_domain()?;
            lo = lo.max(l);
            hi = hi.min(h);
        }
        // Stage rows without u (`β = 0`) bound x alone: `(α + β) x ≤ −γ`.
        for row in rows.iter().filter(|r| r.b == 0.0) {
            let (l, h) = linear_sublevel(row.a, -row.c)?;
            lo = lo.max(l);
            hi = hi.min(h);
        }
        if lo <= hi { Some((lo, hi)) } else { None }
    }

    /// The robust one-step set `Q_i(target)` (thesis Prop. 7): the x ∈ `[0, x_max_i]` from
    /// which some u satisfies every robust row with `x + 2Δu ∈ target`. `None` when empty.
    ///
    /// `target` is first intersected with `[0, x_max_{i+1}]`. The returned ends are points
    /// verified feasible (by the closed-form u-intervals), each within
    /// `X_REL_TOL · |x| + X_ABS_TOL` of the exact end and never outside it (conservative).
    /// Where nothing bounds x the upper end is capped at the last verified point ≤ [`X_HUGE`].
    pub fn one_step_set(&self, target: Interval) -> Option<Interval> {
        self.one_step_set_with(target, &[])
    }

    /// [`Self::one_step_set`] with the stage's general rows too (`rows`, in the stage LP's
    /// `(x, y)`, [`crate::topp::Instance::general_rows`]), unperturbed: a grasp or task-space
    /// limit holds on the nominal model inside the robust sets, and the TOPT law enforces it
    /// at the measured state every tick.
    pub fn one_step_set_with(&self, target: Interval, rows: &[Row]) -> Option<Interval> {
        let t = Interval::new(target.lo.max(0.0), target.hi.min(self.next_x_max));
        if t.lo.is_nan() || t.hi.is_nan() || t.lo > t.hi {
            return None;
        }
        let (xa, xb) = self.x_domain(rows)?;
        let (x_f, g_f) = self.feasible_point(t, rows, xa, xb)?;

        // Lower end.
        let lo = if x_f == xa {
            xa
        } else {
            let g_a = self.gap(xa, t, rows);
            if g_a <= 0.0 {
                xa
            } else {
                self.boundary(t, rows, x_f, g_f, xa, g_a)
            }
        };

        // Upper end: bracket from the hint `t.hi` (K_{i+1}'s upper end; the sets change
        // little from stage to stage), growing geometrically (×1.05, ×1.2, ×1.8, …) up to xb.
        let (mut xi, mut gi) = (x_f, g_f);
        let hint = if t.hi.is_finite() {
            t.hi
        } else {
            2.0 * xi + 1.0
        };
        let mut trial = hint.min(xb).min(X_HUGE);
        let mut factor = 0.05;
        let mut hi = None;
        for _ in 0..GROWTH_STEPS {
            if trial > xi {
                let g = self.gap(trial, t, rows);
                if g > 0.0 {
                    hi = Some(self.boundary(t, rows, xi, gi, trial, g));
                    break;
                }
                (xi, gi) = (trial, g);
            }
            if xi >= xb || xi >= X_HUGE {
                break; // feasible at the domain's end (or at the cap)
            }
            trial = (xi * (1.0 + factor) + X_ABS_TOL).min(xb).min(X_HUGE);
            factor *= 4.0;
        }
        let hi = hi.unwrap_or(xi);
        Some(Interval::new(lo, hi.max(lo)))
    }

    /// A feasible x in `[xa, xb]` and its gap: the lowest point, the target's ends and middle,
    /// then golden-section minimization of the convex gap. `None` if none is found (the set
    /// is empty, or thinner than rounding: conservative).
    fn feasible_point(&self, t: Interval, rows: &[Row], xa: f64, xb: f64) -> Option<(f64, f64)> {
        let clamp = |x: f64| x.max(xa).min(xb);
        let mut candidates = [xa, clamp(t.lo), f64::NAN, f64::NAN];
        if t.hi.is_finite() {
            candidates[2] = clamp(0.5 * (t.lo + t.hi));
            candidates[3] = clamp(t.hi);
        }
        for x in candidates {
            if x.is_nan() {
                continue;
            }
            let g = self.gap(x, t, rows);
            if g <= 0.0 {
                return Some((x, g));
            }
        }
        // Golden section on [xa, xb]; an unbounded xb is replaced by the first of 1, 4, 16, …
        // beyond xa where the gap rises (convexity: the minimum lies before it).
        let mut b = xb;
        if !b.is_finite() {
            let mut prev = self.gap(xa, t, rows);
            let mut x = (4.0 * xa).max(1.0);
            b = X_HUGE;
            for _ in 0..GROWTH_STEPS {
                let g = self.gap(x, t, rows);
                if g <= 0.0 {
                    return Some((x, g));
                }
                if g > prev || x >= X_HUGE {
                    b = x;
                    break;
                }
                prev = g;
                x = (4.0 * x).min(X_HUGE);
            }
        }
        const INV_PHI: f64 = 0.618_033_988_749_894_9;
        let mut a = xa;
        let mut c = b - INV_PHI * (b - a);
        let mut d = a + INV_PHI * (b - a);
        let (mut gc, mut gd) = (self.gap(c, t, rows), self.gap(d, t, rows));
        for _ in 0..GOLDEN_ITERS {
            if gc <= 0.0 {
                return Some((c, gc));
            }
            if gd <= 0.0 {
                return Some((d, gd));
            }
            if b - a <= X_REL_TOL * libm::fabs(b) + X_ABS_TOL {
                break;
            }
            if gc < gd {
                b = d;
                (d, gd) = (c, gc);
                c = b - INV_PHI * (b - a);
                gc = self.gap(c, t, rows);
            } else {
                a = c;
                (c, gc) = (d, gd);
                d = a + INV_PHI * (b - a);
                gd = self.gap(d, t, rows);
            }
        }
        None
    }

    /// The end of the feasible interval between the feasible `x_in` (gap `g_in ≤ 0`) and the
    /// infeasible `x_out` (gap `g_out > 0`), on either side: Illinois regula falsi with a
    /// bisection step whenever the bracket has not halved over the last two steps. Returns the
    /// inner (feasible) end once the bracket is below `X_REL_TOL · |x| + X_ABS_TOL`.
    fn boundary(
        &self,
        t: Interval,
        rows: &[Row],
        x_in: f64,
        g_in: f64,
        x_out: f64,
        g_out: f64,
    ) -> f64 {
        let (mut xi, mut gi, mut xo, mut go) = (x_in, g_in, x_out, g_out);
        let mut last_inner: Option<bool> = None;
        let mut width_ref = libm::fabs(xo - xi);
        for it in 0..MAX_ROOT_ITERS {
            let w = libm::fabs(xo - xi);
            let tol = X_REL_TOL * libm::fabs(xi).max(libm::fabs(xo)) + X_ABS_TOL;
            if w.is_nan() || w <= tol {
                break;
            }
            let mut bisect = !(gi.is_finite() && go.is_finite() && go > gi);
            if it % 2 == 0 {
                if it > 0 && w > 0.5 * width_ref {
                    bisect = true;
                }
                width_ref = w;
            }
            let mid = 0.5 * (xi + xo);
            let mut x = if bisect {
                mid
            } else {
                xi - gi * (xo - xi) / (go - gi)
            };
            // Keep the trial point at least tol/2 inside the bracket so it can straddle the root.
            let dir = if xo > xi { 1.0 } else { -1.0 };
            let (inner_lim, outer_lim) = (xi + dir * 0.5 * tol, xo - dir * 0.5 * tol);
            if !((x - inner_lim) * dir >= 0.0 && (outer_lim - x) * dir >= 0.0) {
                x = if (x - xi) * dir < 0.5 * w {
                    inner_lim
                } else {
                    outer_lim
                };
                if !((x - xi) * dir > 0.0 && (xo - x) * dir > 0.0) {
                    x = mid;
                }
            }
            if x == xi || x == xo {
                break; // adjacent floats
            }
            let g = self.gap(x, t, rows);
            if g <= 0.0 {
                (xi, gi) = (x, g);
                if last_inner == Some(true) {
                    go *= 0.5;
                }
                last_inner = Some(true);
            } else {
                (xo, go) = (x, g);
                if last_inner == Some(false) {
                    gi *= 0.5;
                }
                last_inner = Some(false);
            }
        }
        xi
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::panic)]
mod tests {
    extern crate std;
    use super::*;
    use crate::topp::Gridpoint;

    fn gp(s: f64, a: [f64; 2], b: [f64; 2], c: [f64; 2], x_max: f64) -> Gridpoint<2> {
        Gridpoint {
            s,
            a,
            b,
            c,
            x_max,
            w: [0.0; 2],
        }
    }

    #[test]
    fn stage_u_interval_matches_direct_evaluation() {
        let here = gp(0.0, [3.0, -0.2], [1.5, 2.0], [10.0, -5.0], 50.0);
        let next = gp(0.01, [3.1, -0.25], [1.4, 2.1], [10.5, -5.5], 50.0);
        let bounds = RowBounds {
            lo: [-40.0, -30.0],
            hi: [40.0, 30.0],
        };
        let p = Perturbation::per_row([0.5, 1.0]);
        for scheme in [Scheme::Collocation, Scheme::Interpolation] {
            let st = RobustStage::new(&here, &next, None, &bounds, scheme, &p);
            let target = Interval::new(0.0, 20.0);
            for i in 0..200 {
                let x = i as f64 * 0.1;
                let iv = st.u_interval(x, target);
                // Scan u and compare with a direct check of all rows.
                for j in -3000..=3000 {
                    let u = j as f64 * 0.5;
                    let ok = direct_ok(&here, &next, &bounds, scheme, &p, u, x, target);
                    let claimed = iv.is_some_and(|iv| u >= iv.lo && u <= iv.hi);
                    if ok != claimed {
                        let iv = iv.unwrap_or(Interval::new(f64::NAN, f64::NAN));
                        let near = (u - iv.lo).abs() < 1e-6 || (u - iv.hi).abs() < 1e-6;
                        assert!(near, "{scheme:?} x={x} u={u} ok={ok} iv={iv:?}");
                    }
                }
            }
        }
    }

    #[allow(clippy::too_many_arguments)]
    pub(crate) fn direct_ok<const R: usize>(
        here: &Gridpoint<R>,
        next: &Gridpoint<R>,
        bounds: &RowBounds<R>,
        scheme: Scheme,
        p: &Perturbation<R>,
        u: f64,
        x: f64,
        target: Interval,
    ) -> bool {
        let delta = next.s - here.s;
        let y = x + 2.0 * delta * u;
        if y < target.lo || y > target.hi {
            return false;
        }
        let check = |g: &Gridpoint<R>, xk: f64| {
            (0..R).all(|k| {
                let [wu, wx, w1] = p.weight_of(k);
                let n = libm::sqrt((wu * u).powi(2) + (wx * xk).powi(2) + w1 * w1);
                let v = g.a[k] * u + g.b[k] * xk + g.c[k];
                let r = p.radius[k];
                v + r * n <= bounds.hi[k] && v - r * n >= bounds.lo[k]
            })
        };
        check(here, x) && (scheme == Scheme::Collocation || check(next, y))
    }
}
