//! Robust rows in closed form: the u-interval of one second-order cone row at a fixed x
//! (thesis §6.3.2, Eq. 6.18–6.20).
//!
//! Every robust row of a stage, upper or lower side, collocation or interpolation, is brought
//! into the one form
//!
//! ```text
//! A u + B x + C + R √(p₂ u² + 2 e p₂ x u + r₂' x² + r₀) ≤ 0
//! ```
//!
//! (`A, B, C` the nominal row moved to one side, `R` the radius, the quadratic under the root
//! the weighted `‖W (u, x_k, 1)‖₂²` with `x_k = x` or `x + 2Δu`). Completing the square in u
//! (`v = √p₂ (u + e x)`) gives
//!
//! ```text
//! α v + R √(v² + ρ(x)²) ≤ h(x),   α = A / √p₂,   ρ² = r₂ x² + r₀,   h = h₀ + h₁ x,
//! ```
//!
//! whose solution set in v is found by [`sublevel`] without iteration: an interval when
//! `R > |α|`, a half-line when `R ≤ |α|`, the linear row when `R = 0`.
//!
//! The same primitive gives the domain of a row in x (the x for which its u-set is non-empty,
//! `min_v (α v + R √(v² + ρ²)) = ρ √(R² − α²) ≤ h`) in closed form, see [`RobustRow::x_domain`].

/// `{v : α v + r √(v² + ρ²) ≤ h}` for `r ≥ 0`, `ρ² ≥ 0`: `Some((lo, hi))` (ends may be
/// infinite) or `None` when empty.
///
/// Derivation (square `r √(v² + ρ²) ≤ h − α v`, which needs `h − α v ≥ 0`):
/// `κ v² + 2 α h v + r² ρ² − h² ≤ 0` with `κ = r² − α²`, discriminant `r² D`, `D = h² − κ ρ²`.
/// The roots are computed in the cancellation-free forms
/// `(|α| h + r √D) / κ` (the far root) and `(h − rρ)(h + rρ) / (|α| h + r √D)` (the near one).
///
/// * `κ > 0`: bounded; empty unless `h ≥ 0` and `D ≥ 0` (the minimum `ρ √κ` is ≤ h); both
///   roots are genuine.
/// * `κ ≤ 0`, `α ≠ 0`: `α v + r √(v² + ρ²)` is strictly monotone with the sign of α, one
///   genuine root, the set is a half-line towards `−sign(α) ∞`. For `κ = 0` and `h ≤ 0` the
///   infimum `0` is not attained (unless `h = ρ = 0`), so the set is empty.
/// * `r = 0`: the linear row `α v ≤ h`.
#[inline]
pub(crate) fn sublevel(alpha: f64, r: f64, rho_sq: f64, h: f64) -> Option<(f64, f64)> {
    SublevelConsts::new(alpha, r).eval(rho_sq, h)
}

/// `{v : α v ≤ h}`: [`sublevel`] for `r = 0`.
#[inline]
pub(crate) fn linear_sublevel(alpha: f64, h: f64) -> Option<(f64, f64)> {
    const INF: f64 = f64::INFINITY;
    if alpha > 0.0 {
        Some((-INF, h / alpha))
    } else if alpha < 0.0 {
        Some((h / alpha, INF))
    } else if h >= 0.0 {
        Some((-INF, INF))
    } else {
        None
    }
}

/// Constants of [`sublevel`] that do not depend on x, precomputed per row.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct SublevelConsts {
    alpha: f64,
    abs_a: f64,
    r: f64,
    /// `κ = (r − |α|)(r + |α|)`.
    kappa: f64,
    /// `√κ` for `κ > 0`.
    sqrt_kappa: f64,
    /// `1 / κ` (for `κ > 0`) or `1 / (−κ)` (for `κ < 0`), 0 for `κ = 0`.
    inv_abs_kappa: f64,
}

impl SublevelConsts {
    pub(crate) fn new(alpha: f64, r: f64) -> Self {
        let abs_a = libm::fabs(alpha);
        let kappa = (r - abs_a) * (r + abs_a);
        SublevelConsts {
            alpha,
            abs_a,
            r,
            kappa,
            sqrt_kappa: if kappa > 0.0 { libm::sqrt(kappa) } else { 0.0 },
            inv_abs_kappa: if kappa != 0.0 {
                1.0 / libm::fabs(kappa)
            } else {
                0.0
            },
        }
    }

    /// [`sublevel`] of these constants: the cases and the cancellation-free formulas of its
    /// derivation.
    #[inline]
    pub(crate) fn eval(&self, rho_sq: f64, h: f64) -> Option<(f64, f64)> {
        const INF: f64 = f64::INFINITY;
        let (alpha, abs_a, r, kappa) = (self.alpha, self.abs_a, self.r, self.kappa);
        if r == 0.0 {
            return linear_sublevel(alpha, h);
        }
        let rho = libm::sqrt(rho_sq);
        // (h − rρ)(h + rρ): the near root's numerator without the cancellation of h² − r²ρ².
        let near_num = (h - r * rho) * (h + r * rho);
        if kappa > 0.0 {
            if h < 0.0 {
                return None;
            }
            let sk_rho = self.sqrt_kappa * rho;
            let d = (h - sk_rho) * (h + sk_rho);
            if d < 0.0 {
                return None;
            }
            let den = abs_a * h + r * libm::sqrt(d);
            if den <= 0.0 {
                // h = 0 and D = 0, hence ρ = 0: the single point v = 0.
                return Some((0.0, 0.0));
            }
            let far = den * self.inv_abs_kappa;
            let near = near_num / den;
            if alpha >= 0.0 {
                Some((-far, near))
            } else {
                Some((-near, far))
            }
        } else {
            // r ≤ |α|, α ≠ 0 (r > 0 here).
            let sign = if alpha > 0.0 { 1.0 } else { -1.0 };
            let root = if h > 0.0 {
                let d = h * h - kappa * rho_sq; // ≥ h² > 0: no cancellation (κ ≤ 0)
                sign * near_num / (abs_a * h + r * libm::sqrt(d))
            } else if kappa < 0.0 {
                let d = h * h - kappa * rho_sq;
                sign * (abs_a * h - r * libm::sqrt(d)) * self.inv_abs_kappa
            } else if h == 0.0 && rho_sq == 0.0 {
                0.0
            } else {
                return None;
            };
            if alpha > 0.0 {
                Some((-INF, root))
            } else {
                Some((root, INF))
            }
        }
    }
}

/// One robust row of a stage, precomputed for fast evaluation at many x (see the module doc):
/// `α v + R √(v² + ρ²) ≤ h₀ + h₁ x` with `ρ² = r₂ x² + r₀` and `u = v / √p₂ − e x`.
/// For `p₂ = 0` (a weighting without u) the row is linear in u: `A u ≤ h − R ρ`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct RobustRow {
    alpha: f64,
    r: f64,
    consts: SublevelConsts,
    h0: f64,
    h1: f64,
    r2: f64,
    r0: f64,
    e: f64,
    inv_s2: f64,
    /// `p₂ = 0`: the norm does not depend on u.
    linear: bool,
}

impl RobustRow {
    /// An inert row (always satisfied), for padding.
    pub(crate) const FREE: Self = RobustRow {
        alpha: 0.0,
        r: 0.0,
        consts: SublevelConsts {
            alpha: 0.0,
            abs_a: 0.0,
            r: 0.0,
            kappa: 0.0,
            sqrt_kappa: 0.0,
            inv_abs_kappa: 0.0,
        },
        h0: 0.0,
        h1: 0.0,
        r2: 0.0,
        r0: 0.0,
        e: 0.0,
        inv_s2: 1.0,
        linear: true,
    };

    /// `A u + B x + C + R ‖(w_u u, w_x (x + t u), w_1)‖₂ ≤ 0`: the norm's argument is the
    /// gridpoint's `(u, x_k, 1)` with `x_k = x + t u` (`t = 0` collocation / this gridpoint,
    /// `t = 2Δ` the next gridpoint under interpolation), weighted by `w = (w_u, w_x, w_1)`.
    pub(crate) fn new(a: f64, b: f64, c: f64, r: f64, w: [f64; 3], t: f64) -> Self {
        let [wu, wx, w1] = w;
        let (wu2, wx2) = (wu * wu, wx * wx);
        // ‖·‖² = p₂ u² + 2 p₁ u + p₀ with p₂ = w_u² + t² w_x², p₁ = t w_x² x, p₀ = w_x² x² + w_1².
        let p2 = wu2 + t * t * wx2;
        if r.is_nan() || r <= 0.0 || p2 == 0.0 {
            // Linear in u: A u + B x + C + R √(w_x² x² + w_1²) ≤ 0 (for R = 0 the root vanishes).
            let r = if r > 0.0 { r } else { 0.0 };
            return RobustRow {
                alpha: a,
                r,
                consts: SublevelConsts::new(a, 0.0),
                h0: -c,
                h1: -b,
                r2: wx2,
                r0: w1 * w1,
                e: 0.0,
                inv_s2: 1.0,
                linear: true,
            };
        }
        let e = t * wx2 / p2; // u₀ = −e x
        let s2 = libm::sqrt(p2);
        RobustRow {
            alpha: a / s2,
            r,
            consts: SublevelConsts::new(a / s2, r),
            // h = −(A u₀ + B x + C) = −C − (B − A e) x
            h0: -c,
            h1: -(b - a * e),
            // ρ² = p₀ − p₁²/p₂ = w_x² w_u² x² / p₂ + w_1²
            r2: wx2 * wu2 / p2,
            r0: w1 * w1,
            e,
            inv_s2: 1.0 / s2,
            linear: false,
        }
    }

    /// The u-interval of the row at `x`: `Some((lo, hi))` (ends may be infinite) or `None` when
    /// no u satisfies it.
    #[inline]
    pub(crate) fn u_interval(&self, x: f64) -> Option<(f64, f64)> {
        let h = self.h0 + self.h1 * x;
        let rho_sq = self.r2 * x * x + self.r0;
        if self.linear {
            let h = if self.r > 0.0 {
                h - self.r * libm::sqrt(rho_sq)
            } else {
                h
            };
            return linear_sublevel(self.alpha, h);
        }
        let (lo, hi) = self.consts.eval(rho_sq, h)?;
        let u0 = -self.e * x;
        Some((u0 + lo * self.inv_s2, u0 + hi * self.inv_s2))
    }

    /// The x for which the row's u-set is non-empty (its domain), in closed form: an interval
    /// `(lo, hi)` (ends may be infinite) or `None` when empty for every x.
    ///
    /// `R > |α|`: `min_v = ρ(x) √(R² − α²) ≤ h(x)`, i.e. `√κ √r₂ √(x² + r₀/r₂) − h₁ x ≤ h₀`
    /// (again a [`sublevel`] set); `R < |α|`: every x; `R = |α|`: `h(x) ≥ 0` (closure of the
    /// strict condition); linear rows with `A = 0`: `R ρ(x) − h₁ x ≤ h₀`.
    pub(crate) fn x_domain(&self) -> Option<(f64, f64)> {
        const ALL: Option<(f64, f64)> = Some((f64::NEG_INFINITY, f64::INFINITY));
        let abs_a = libm::fabs(self.alpha);
        let coef = if self.linear {
            if self.alpha != 0.0 {
                return ALL;
            }
            self.r
        } else {
            let kappa = (self.r - abs_a) * (self.r + abs_a);
            if kappa < 0.0 {
                return ALL;
            }
            libm::sqrt(kappa)
        };
        // coef · √(r₂ x² + r₀) − h₁ x ≤ h₀
        if coef == 0.0 || self.r2 == 0.0 {
            let h0 = self.h0 - coef * libm::sqrt(self.r0);
            return linear_sublevel(-self.h1, h0);
        }
        let s = libm::sqrt(self.r2);
        let scale = coef * s;
        sublevel(-self.h1, scale, self.r0 / self.r2, self.h0)
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::panic)]
mod tests {
    extern crate std;
    use super::*;

    fn f(alpha: f64, r: f64, rho_sq: f64, v: f64) -> f64 {
        alpha * v + r * libm::sqrt(v * v + rho_sq)
    }

    /// Brute force check of `sublevel` on a grid of v.
    fn check(alpha: f64, r: f64, rho_sq: f64, h: f64) {
        let set = sublevel(alpha, r, rho_sq, h);
        let tol = 1e-9 * (1.0 + h.abs() + alpha.abs() + r);
        for i in -4000..=4000 {
            let v = i as f64 * 0.01;
            let inside = f(alpha, r, rho_sq, v) <= h;
            let claimed = set.is_some_and(|(lo, hi)| v >= lo && v <= hi);
            if inside != claimed {
                // Only allowed at the boundary (rounding).
                let margin = (f(alpha, r, rho_sq, v) - h).abs();
                assert!(
                    margin < tol,
                    "α={alpha} r={r} ρ²={rho_sq} h={h} v={v}: inside={inside} set={set:?}"
                );
            }
        }
        if let Some((lo, hi)) = set {
            for v in [lo, hi] {
                if v.is_finite() {
                    let val = f(alpha, r, rho_sq, v);
                    assert!((val - h).abs() < tol, "end {v}: {val} vs {h}");
                }
            }
        }
    }

    #[test]
    fn sublevel_all_cases() {
        for &alpha in &[-3.0, -1.0, -0.5, 0.0, 0.5, 1.0, 3.0] {
            for &r in &[0.0, 0.5, 1.0, 2.0] {
                for &rho_sq in &[0.0, 0.25, 1.0, 4.0] {
                    for &h in &[-3.0, -0.5, 0.0, 0.5, 1.0, 3.0, 10.0] {
                        check(alpha, r, rho_sq, h);
                    }
                }
            }
        }
    }

    #[test]
    fn domain_matches_u_interval() {
        // Rows with R > |α| have a bounded domain in x; compare with u_interval.
        let rows = [
            RobustRow::new(0.3, 2.0, -5.0, 1.0, [1.0, 1.0, 1.0], 0.0),
            RobustRow::new(0.3, -2.0, -5.0, 1.0, [1.0, 1.0, 1.0], 0.0),
            RobustRow::new(0.3, 2.0, -5.0, 1.0, [1.0, 1.0, 1.0], 0.02),
            RobustRow::new(0.0, 2.0, -5.0, 1.0, [0.0, 1.0, 1.0], 0.0),
            RobustRow::new(1.0, 2.0, -5.0, 1.0, [1.0, 1.0, 1.0], 0.0),
        ];
        for row in rows {
            let dom = row.x_domain();
            for i in -2000..=2000 {
                let x = i as f64 * 0.005;
                let nonempty = row.u_interval(x).is_some();
                let claimed = dom.is_some_and(|(lo, hi)| x >= lo && x <= hi);
                if nonempty != claimed {
                    let (lo, hi) = dom.unwrap_or((f64::NAN, f64::NAN));
                    let near = (x - lo).abs() < 1e-9 || (x - hi).abs() < 1e-9;
                    assert!(near, "{row:?} x={x} nonempty={nonempty} dom={dom:?}");
                }
            }
        }
    }
}
