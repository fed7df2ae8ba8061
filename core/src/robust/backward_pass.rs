//! Backward pass over the robust one-step sets: `K_N = X_f`, `K_i = Q_i(K_{i+1})`
//! (thesis Prop. 6, Eq. 6.17).

use super::{Perturbation, RobustError, RobustStage};
use crate::topp::{Instance, Interval, ToppError};

/// Compute the robust controllable sets `K_0 … K_N` (written into `k`, N + 1 entries) of the
/// squared path velocity under the perturbation model `p` (thesis §6.3.2, Eq. 6.17–6.20).
///
/// `K_N = terminal ∩ [0, x_max,N]`; each `K_i` is [`RobustStage::one_step_set`] of `K_{i+1}`,
/// conservative and within [`super::X_REL_TOL`] of the exact set (module doc). Takes any grid
/// of [`crate::topp::Gridpoint`]s (torque rows from the dynamics, or any other rows), and
/// the instance's general rows ([`Instance::general_rows`], unperturbed:
/// [`RobustStage::one_step_set_with`]).
///
/// Errors: [`RobustError::SetEmpty`] with the gridpoint whose set became empty,
/// [`RobustError::InvalidPerturbation`], and the TOPP-RA checks as
/// [`RobustError::Instance`] (grid, bounds, buffer length, terminal set).
pub fn robust_controllable_sets<const R: usize>(
    instance: &Instance<'_, R>,
    p: &Perturbation<R>,
    terminal: Interval,
    k: &mut [Interval],
) -> Result<(), RobustError> {
    instance.validate()?;
    p.validate()?;
    let n = instance.n_stages();
    if k.len() != n + 1 {
        return Err(ToppError::BufferLength {
            buffer: crate::topp::Buffer::ControllableSets,
            expected: n + 1,
            given: k.len(),
        }
        .into());
    }
    if terminal.lo.is_nan()
        || terminal.hi.is_nan()
        || terminal.lo > terminal.hi
        || terminal.hi < 0.0
    {
        return Err(ToppError::InvalidTerminalSet.into());
    }
    let grid = instance.grid;
    let last = grid.get(n).map_or(f64::INFINITY, |g| g.x_max);
    let k_n = Interval::new(terminal.lo.max(0.0), terminal.hi.min(last));
    if k_n.lo > k_n.hi {
        return Err(RobustError::SetEmpty { gridpoint: n });
    }
    if let Some(slot) = k.get_mut(n) {
        *slot = k_n;
    }
    let mut k_next = k_n;
    for i in (0..n).rev() {
        let (Some(here), Some(next)) = (grid.get(i), grid.get(i + 1)) else {
            break;
        };
        let interior = instance.stage_points(i);
        let stage = RobustStage::new(here, next, interior, instance.bounds, instance.scheme, p);
        let Some(k_i) = stage.one_step_set_with(k_next, instance.general_rows(i)) else {
            debug!("robust K_{} empty", i);
            return Err(RobustError::SetEmpty { gridpoint: i });
        };
        k_next = k_i;
        if let Some(slot) = k.get_mut(i) {
            *slot = k_i;
        }
    }
    Ok(())
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::panic)]
mod tests {
    extern crate std;
    use std::vec::Vec;

    use super::*;
    use crate::lp2d::Row;
    use crate::robust::robust_one_step_set;
    use crate::topp::{Gridpoint, RowBounds, Scheme};

    /// Tiny deterministic generator for test data (SplitMix64).
    struct Rng(u64);
    impl Rng {
        fn unit(&mut self) -> f64 {
            self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = self.0;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            ((z ^ (z >> 31)) >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
        }
        fn range(&mut self, lo: f64, hi: f64) -> f64 {
            lo + (hi - lo) * self.unit()
        }
    }

    const R: usize = 3;

    fn random_gp(rng: &mut Rng, s: f64) -> Gridpoint<R> {
        let mut g = Gridpoint::<R>::new(s);
        for k in 0..R {
            g.a[k] = rng.range(-10.0, 10.0);
            g.b[k] = rng.range(-10.0, 10.0);
            g.c[k] = rng.range(-50.0, 50.0);
        }
        g.x_max = if rng.unit() < 0.5 {
            rng.range(5.0, 100.0)
        } else {
            f64::INFINITY
        };
        g
    }

    fn random_bounds(rng: &mut Rng) -> RowBounds<R> {
        let mut b = RowBounds::<R>::FREE;
        for k in 0..R {
            b.hi[k] = rng.range(100.0, 300.0);
            b.lo[k] = -rng.range(100.0, 300.0);
        }
        b
    }

    /// A random stage of length 0.005–0.05: its two gridpoints, bounds, and the scheme
    /// alternating with `case`.
    fn random_stage(
        rng: &mut Rng,
        case: usize,
    ) -> (Gridpoint<R>, Gridpoint<R>, RowBounds<R>, Scheme) {
        let here = random_gp(rng, 0.0);
        let s1 = rng.range(0.005, 0.05);
        let next = random_gp(rng, s1);
        let bounds = random_bounds(rng);
        let scheme = if case.is_multiple_of(2) {
            Scheme::Collocation
        } else {
            Scheme::Interpolation
        };
        (here, next, bounds, scheme)
    }

    /// Brute force: scan x on a fine grid, keep those where the closed-form u-interval with
    /// the target is non-empty (the LP is not used: it is a separate module).
    fn scan(stage: &RobustStage<R>, target: Interval, x_hi: f64, n: usize) -> Option<(f64, f64)> {
        let mut found: Option<(f64, f64)> = None;
        for i in 0..=n {
            let x = x_hi * i as f64 / n as f64;
            if stage.u_interval(x, target).is_some() {
                found = Some(match found {
                    None => (x, x),
                    Some((lo, _)) => (lo, x),
                });
            }
        }
        found
    }

    /// Nominal one-step set by a direct linear formulation: for R = 0 a row is linear, and
    /// the x-interval is the projection of a polygon; here checked by the brute-force scan.
    #[test]
    fn zero_radius_is_nominal_and_matches_scan() {
        let mut rng = Rng(7);
        let mut checked = 0;
        for case in 0..300 {
            let (here, next, bounds, scheme) = random_stage(&mut rng, case);
            let t_lo = if rng.unit() < 0.5 {
                0.0
            } else {
                rng.range(0.0, 30.0)
            };
            let target = Interval::new(t_lo, t_lo + rng.range(0.0, 30.0));
            let p = Perturbation::<R>::NONE;
            let stage = RobustStage::new(&here, &next, None, &bounds, scheme, &p);
            let got = robust_one_step_set(&here, &next, None, &bounds, scheme, &p, target);
            let x_hi = here.x_max.min(200.0);
            let n = 20000;
            let step = x_hi / n as f64;
            let scanned = scan(
                &stage,
                Interval::new(target.lo, target.hi.min(next.x_max)),
                x_hi,
                n,
            );
            match (got, scanned) {
                (None, None) => {}
                (Some(k), Some((lo, hi))) => {
                    if k.hi > x_hi {
                        continue; // beyond the scan range
                    }
                    assert!(
                        k.lo <= lo + 1e-12 && k.lo >= lo - step,
                        "case {case}: {k:?} vs {lo}"
                    );
                    assert!(
                        k.hi >= hi - 1e-12 && k.hi <= hi + step,
                        "case {case}: {k:?} vs {hi}"
                    );
                    checked += 1;
                }
                (Some(k), None) => {
                    assert!(k.hi - k.lo < step, "case {case}: {k:?}, scan found nothing");
                }
                (None, Some(s)) => panic!("case {case}: empty but scan found {s:?}"),
            }
        }
        assert!(checked > 100, "only {checked} cases compared");
    }

    #[test]
    fn robust_inside_nominal_and_monotone_in_radius() {
        let mut rng = Rng(11);
        for case in 0..300 {
            let (here, next, bounds, scheme) = random_stage(&mut rng, case);
            let target = Interval::new(0.0, rng.range(1.0, 50.0));
            let mut prev: Option<Interval> = robust_one_step_set(
                &here,
                &next,
                None,
                &bounds,
                scheme,
                &Perturbation::NONE,
                target,
            );
            for r in [0.1, 0.5, 1.0, 2.0, 5.0] {
                let p = Perturbation::<R>::uniform(r);
                let k = robust_one_step_set(&here, &next, None, &bounds, scheme, &p, target);
                match (prev, k) {
                    (_, None) => {}
                    (None, Some(k)) => panic!("case {case} R={r}: {k:?} but smaller R empty"),
                    (Some(pk), Some(k)) => {
                        let tol = 1e-9 * (1.0 + pk.hi.abs());
                        assert!(
                            k.lo >= pk.lo - tol && k.hi <= pk.hi + tol,
                            "case {case} R={r}"
                        );
                    }
                }
                prev = k;
            }
        }
    }

    #[test]
    fn ends_are_feasible_and_outside_is_not() {
        let mut rng = Rng(5);
        for case in 0..300 {
            let (here, next, bounds, scheme) = random_stage(&mut rng, case);
            let target = Interval::new(rng.range(0.0, 5.0), rng.range(5.0, 50.0));
            let p = Perturbation::<R>::uniform(rng.range(0.0, 2.0));
            let stage = RobustStage::new(&here, &next, None, &bounds, scheme, &p);
            let Some(k) = stage.one_step_set(target) else {
                continue;
            };
            let t = Interval::new(target.lo, target.hi.min(next.x_max));
            for x in [k.lo, k.hi, 0.5 * (k.lo + k.hi)] {
                if x < X_HUGE_TEST {
                    assert!(
                        stage.u_interval(x, t).is_some(),
                        "case {case}: x={x} of {k:?}"
                    );
                }
            }
            let eps = 1e-9 * (1.0 + k.hi.abs());
            if k.hi < here.x_max - eps && k.hi < X_HUGE_TEST {
                assert!(
                    stage.u_interval(k.hi + eps, t).is_none(),
                    "case {case}: above {k:?}"
                );
            }
            if k.lo > eps {
                assert!(
                    stage.u_interval(k.lo - eps, t).is_none(),
                    "case {case}: below {k:?}"
                );
            }
        }
    }
    const X_HUGE_TEST: f64 = 1e29;

    #[test]
    fn degenerate_rows() {
        // a = 0 rows, R = |a|, zero weights, inert rows, and a zero-width target.
        let mut here = Gridpoint::<R>::new(0.0);
        here.a = [0.0, 2.0, 1.0];
        here.b = [1.0, 0.0, 0.5];
        here.c = [0.0, 1.0, 0.0];
        here.x_max = 40.0;
        let mut next = here;
        next.s = 0.02;
        let mut bounds = RowBounds::<R>::FREE;
        bounds.hi = [10.0, 20.0, f64::INFINITY];
        bounds.lo = [-10.0, -20.0, f64::NEG_INFINITY];
        for scheme in [Scheme::Collocation, Scheme::Interpolation] {
            for p in [
                Perturbation::per_row([0.0, 2.0, 1.0]),
                Perturbation::per_row([0.5, 2.0, 0.0]).with_global_weight([0.0, 1.0, 1.0]),
                Perturbation::per_row([1.0, 1.0, 1.0]).with_global_weight([1.0, 0.0, 0.0]),
                Perturbation::uniform(0.0).with_global_weight([0.0, 0.0, 0.0]),
            ] {
                let stage = RobustStage::new(&here, &next, None, &bounds, scheme, &p);
                for target in [
                    Interval::new(0.0, 5.0),
                    Interval::point(3.0),
                    Interval::point(0.0),
                ] {
                    let k = stage.one_step_set(target);
                    let scanned = scan(&stage, target, 40.0, 40000);
                    match (k, scanned) {
                        (Some(k), Some((lo, hi))) => {
                            assert!(k.lo <= lo + 1e-9 && k.hi >= hi - 1e-9, "{k:?} {lo} {hi}");
                            assert!(k.lo >= lo - 1e-3 && k.hi <= hi + 1e-3, "{k:?} {lo} {hi}");
                        }
                        (None, None) => {}
                        (k, s) => {
                            let w = k.map_or(0.0, |k| k.hi - k.lo);
                            assert!(w < 1e-3, "{scheme:?} {p:?} {target:?}: {k:?} vs {s:?}");
                        }
                    }
                }
            }
        }
    }

    fn smooth_instance(
        n: usize,
        rows_infeasible_at: Option<usize>,
    ) -> (Vec<Gridpoint<R>>, RowBounds<R>) {
        let grid: Vec<Gridpoint<R>> = (0..=n)
            .map(|i| {
                let s = i as f64 / n as f64;
                let mut g = Gridpoint::<R>::new(s);
                for k in 0..R {
                    let ph = k as f64;
                    g.a[k] = 5.0 + 3.0 * libm::sin(6.0 * s + ph);
                    g.b[k] = 4.0 * libm::cos(5.0 * s + 2.0 * ph);
                    g.c[k] = 20.0 * libm::sin(3.0 * s + ph);
                }
                if rows_infeasible_at == Some(i) {
                    g.c[0] = 500.0;
                }
                g
            })
            .collect();
        let mut bounds = RowBounds::<R>::FREE;
        bounds.hi = [100.0; R];
        bounds.lo = [-100.0; R];
        (grid, bounds)
    }

    #[test]
    fn backward_pass_nominal_contains_robust() {
        let (grid, bounds) = smooth_instance(50, None);
        for scheme in [Scheme::Collocation, Scheme::Interpolation] {
            let inst = Instance {
                grid: &grid,
                bounds: &bounds,
                scheme,
                interior: None,
                general: None,
            };
            let mut k0 = [Interval::ZERO; 51];
            let mut k1 = [Interval::ZERO; 51];
            let terminal = Interval::new(0.0, 1e-8);
            robust_controllable_sets(&inst, &Perturbation::NONE, terminal, &mut k0).unwrap();
            robust_controllable_sets(&inst, &Perturbation::uniform(1.0), terminal, &mut k1)
                .unwrap();
            for i in 0..51 {
                assert!(
                    k1[i].lo >= k0[i].lo - 1e-12 && k1[i].hi <= k0[i].hi + 1e-12,
                    "K_{i}"
                );
            }
            // The robust sets are strictly smaller somewhere in the middle.
            assert!(k1[25].hi < k0[25].hi * 0.999, "{:?} {:?}", k1[25], k0[25]);
            assert!(k0[0].hi > 1.0);
        }
    }

    /// The general rows join the robust sets as they join the nominal ones: with R = 0 the
    /// robust pass over a grid with general rows gives the nominal controllable sets of the
    /// same instance (within the root finder's tolerance, never outside), and rows that bind
    /// make the sets smaller than without them.
    #[test]
    fn general_rows_join_the_robust_sets() {
        use crate::topp::general::{
            FIRST_COMPONENT, GeneralRows, Polytopes, RowCoefficients, VectorCoefficients,
            build_stages, rows_per_stage,
        };
        let (grid, bounds) = smooth_instance(40, None);
        // Two rows per point: a speed cap `x ≤ 2 + sin 4s` and an acceleration row.
        let m = 2;
        // Each row on a vector of its own.
        let coefficients: Vec<VectorCoefficients> = grid
            .iter()
            .flat_map(|g| {
                let s = g.s;
                [
                    RowCoefficients {
                        a: 0.0,
                        b: 1.0 / (2.0 + libm::sin(4.0 * s)),
                        c: 0.0,
                    },
                    RowCoefficients {
                        a: 1.0,
                        b: 0.3 * libm::cos(3.0 * s),
                        c: 0.1,
                    },
                ]
                .map(VectorCoefficients::of_row)
            })
            .collect();
        let limit = [1.0, 1.5];
        for scheme in [Scheme::Collocation, Scheme::Interpolation] {
            let rows = GeneralRows {
                polytopes: Polytopes {
                    normals: &[FIRST_COMPONENT; 2],
                    limit: &limit,
                    vector_ends: &[1, 2],
                },
                grid: &coefficients,
                mid: &[],
                end: &[],
            };
            let mut stage_rows = std::vec![Row::ZERO; 40 * rows_per_stage(m, scheme, false)];
            let (mut keys, mut ends) = (std::vec![0; stage_rows.len()], [0; 40]);
            let stages = build_stages(
                &grid,
                &rows,
                scheme,
                None,
                &mut stage_rows,
                &mut keys,
                &mut ends,
            )
            .unwrap();
            let plain = Instance::new(&grid, &bounds, scheme);
            let inst = plain.with_general(stages);
            let terminal = Interval::new(0.0, 1e-8);
            let (mut nominal, mut robust, mut without) = (
                [Interval::ZERO; 41],
                [Interval::ZERO; 41],
                [Interval::ZERO; 41],
            );
            crate::topp::controllable_sets(&inst, terminal, &mut nominal).unwrap();
            robust_controllable_sets(&inst, &Perturbation::NONE, terminal, &mut robust).unwrap();
            robust_controllable_sets(&plain, &Perturbation::NONE, terminal, &mut without).unwrap();
            for i in 0..41 {
                let (n, r) = (nominal[i], robust[i]);
                let tol = 1e-8 * (1.0 + n.hi);
                assert!(
                    r.hi <= n.hi + tol && r.hi >= n.hi - tol,
                    "{scheme:?} K_{i}: {r:?} vs {n:?}"
                );
                assert!(
                    r.lo >= n.lo - tol && r.lo <= n.lo + tol,
                    "{scheme:?} K_{i}: {r:?} vs {n:?}"
                );
            }
            assert!(
                (0..40).any(|i| robust[i].hi < 0.9 * without[i].hi),
                "{scheme:?}: the general rows never bind"
            );
        }
    }

    #[test]
    fn empty_set_reports_gridpoint() {
        let sets = |grid: &[Gridpoint<R>], bounds: &RowBounds<R>, scheme, terminal| {
            let inst = Instance {
                grid,
                bounds,
                scheme,
                interior: None,
                general: None,
            };
            let mut k = [Interval::ZERO; 21];
            robust_controllable_sets(&inst, &Perturbation::uniform(0.5), terminal, &mut k)
        };
        let empty_at = |gridpoint| Err(RobustError::SetEmpty { gridpoint });
        let (grid, bounds) = smooth_instance(20, Some(7));
        let terminal = Interval::new(0.0, 1e-8);
        assert_eq!(
            sets(&grid, &bounds, Scheme::Collocation, terminal),
            empty_at(7)
        );
        // Interpolation also uses gridpoint 7's rows on stage 6.
        assert_eq!(
            sets(&grid, &bounds, Scheme::Interpolation, terminal),
            empty_at(7)
        );
        // Terminal set out of reach of x_max.
        let (mut grid, bounds) = smooth_instance(20, None);
        grid[20].x_max = 1.0;
        let far = Interval::new(2.0, 3.0);
        assert_eq!(sets(&grid, &bounds, Scheme::Collocation, far), empty_at(20));
    }

    #[test]
    fn invalid_inputs() {
        let (grid, bounds) = smooth_instance(20, None);
        let inst = Instance {
            grid: &grid,
            bounds: &bounds,
            scheme: Scheme::Collocation,
            interior: None,
            general: None,
        };
        let mut k = [Interval::ZERO; 21];
        let t = Interval::new(0.0, 1e-8);
        let p = Perturbation::per_row([0.5, -1.0, 0.5]);
        assert_eq!(
            robust_controllable_sets(&inst, &p, t, &mut k),
            Err(RobustError::InvalidPerturbation { row: 1 })
        );
        let p = Perturbation::uniform(0.5).with_global_weight([1.0, f64::NAN, 1.0]);
        assert!(matches!(
            robust_controllable_sets(&inst, &p, t, &mut k),
            Err(RobustError::InvalidPerturbation { .. })
        ));
        let mut short = [Interval::ZERO; 20];
        assert!(matches!(
            robust_controllable_sets(&inst, &Perturbation::uniform(0.5), t, &mut short),
            Err(RobustError::Instance(ToppError::BufferLength { .. }))
        ));
        assert_eq!(
            robust_controllable_sets(&inst, &Perturbation::NONE, Interval::new(1.0, 0.0), &mut k),
            Err(RobustError::Instance(ToppError::InvalidTerminalSet))
        );
    }
}
