//! Robust one-step and controllable sets (thesis §6.3.2): the core's closed-form method against
//! the exact SOCPs solved by Clarabel (host-tools `socp`), on seeded random torque-like stages
//! and on whole random backward passes, both schemes, feasible and infeasible cases.

use toptrack_core::robust::{Perturbation, robust_controllable_sets, robust_one_step_set};
use toptrack_core::topp::StagePoints;
use toptrack_core::topp::{Gridpoint, Instance, Interval, RowBounds, Scheme};
use toptrack_tests::rng::{Draw, SplitMix64};
use toptrack_tests::tolerances::{ROBUST_GAP_REL, ROBUST_OUTSIDE_REL, ROBUST_SLIVER_REL};
use toptrack_tests::torture_cases;
use toptrack_tools::socp::{exact_robust_controllable_sets, exact_robust_one_step_set};

const R: usize = 6;

fn random_rows(rng: &mut SplitMix64, g: &mut Gridpoint<R>) {
    for k in 0..R {
        g.a[k] = rng.range(-10.0, 10.0);
        g.b[k] = rng.range(-10.0, 10.0);
        g.c[k] = rng.range(-50.0, 50.0);
    }
}

fn random_bounds(rng: &mut SplitMix64) -> RowBounds<R> {
    let mut b = RowBounds::<R>::FREE;
    for k in 0..R {
        let lim = rng.range(100.0, 300.0);
        b.hi[k] = lim;
        b.lo[k] = -lim;
    }
    b
}

fn random_perturbation(rng: &mut SplitMix64) -> Perturbation<R> {
    let mut radius = [0.0; R];
    for r in &mut radius {
        *r = if rng.unit() < 0.1 {
            0.0
        } else {
            rng.range(0.0, 2.0)
        };
    }
    let p = Perturbation::per_row(radius);
    if rng.unit() < 0.25 {
        p.with_global_weight([
            rng.range(0.0, 2.0),
            rng.range(0.0, 2.0),
            rng.range(0.5, 2.0),
        ])
    } else {
        p
    }
}

/// Relative deviations of `ours` from `exact`: (outside, gap), each relative to max(1, |hi|).
fn deviations(ours: Interval, exact: Interval) -> (f64, f64) {
    let scale = exact.hi.abs().max(1.0);
    let outside = (exact.lo - ours.lo).max(ours.hi - exact.hi).max(0.0) / scale;
    let gap = (ours.lo - exact.lo).abs().max((ours.hi - exact.hi).abs()) / scale;
    (outside, gap)
}

#[derive(Default, Debug)]
struct Stats {
    compared: usize,
    empty_both: usize,
    max_outside: f64,
    max_gap: f64,
}

impl Stats {
    fn compare(&mut self, what: &str, ours: Option<Interval>, exact: Option<Interval>) {
        match (ours, exact) {
            (None, None) => self.empty_both += 1,
            (Some(o), Some(e)) => {
                let (outside, gap) = deviations(o, e);
                assert!(
                    outside <= ROBUST_OUTSIDE_REL,
                    "{what}: ours {o:?} outside Clarabel {e:?} by {outside:e}"
                );
                assert!(
                    gap <= ROBUST_GAP_REL,
                    "{what}: ours {o:?} vs Clarabel {e:?}: {gap:e}"
                );
                self.max_outside = self.max_outside.max(outside);
                self.max_gap = self.max_gap.max(gap);
                self.compared += 1;
            }
            (Some(s), None) | (None, Some(s)) => {
                let width = (s.hi - s.lo) / s.hi.abs().max(1.0);
                assert!(
                    width <= ROBUST_SLIVER_REL,
                    "{what}: ours {ours:?} vs Clarabel {exact:?} disagree on emptiness"
                );
            }
        }
    }
}

#[test]
fn one_step_sets_match_clarabel() {
    let mut rng = SplitMix64::new(0x5eed_0001);
    let mut stats = Stats::default();
    let cases = torture_cases(400);
    for case in 0..cases {
        let delta = rng.range(0.005, 0.05);
        let mut here = Gridpoint::<R>::new(0.0);
        random_rows(&mut rng, &mut here);
        let mut next = Gridpoint::<R>::new(delta);
        random_rows(&mut rng, &mut next);
        // Neighbouring gridpoints are alike on a smooth path: mostly small differences.
        if rng.unit() < 0.7 {
            for k in 0..R {
                next.a[k] = here.a[k] + rng.range(-0.5, 0.5);
                next.b[k] = here.b[k] + rng.range(-0.5, 0.5);
                next.c[k] = here.c[k] + rng.range(-2.0, 2.0);
            }
        }
        here.x_max = if rng.unit() < 0.5 {
            rng.range(1.0, 100.0)
        } else {
            f64::INFINITY
        };
        next.x_max = if rng.unit() < 0.5 {
            rng.range(1.0, 100.0)
        } else {
            f64::INFINITY
        };
        let bounds = random_bounds(&mut rng);
        let p = random_perturbation(&mut rng);
        let scheme = if case % 2 == 0 {
            Scheme::Collocation
        } else {
            Scheme::Interpolation
        };
        let target = match case % 4 {
            0 | 1 => Interval::new(0.0, rng.range(0.0, 40.0)),
            2 => {
                let lo = rng.range(0.0, 60.0);
                Interval::new(lo, lo + rng.range(0.0, 20.0))
            }
            _ => Interval::point(rng.range(0.0, 30.0)),
        };
        // Every third stage with a midpoint: the rows that hold the constraints along the
        // stage (unperturbed) and the velocity caps, on both sides.
        let mid = (case % 3 == 1).then(|| {
            let mut m = Gridpoint::<R>::new(0.5 * delta);
            for k in 0..R {
                m.a[k] = 0.5 * (here.a[k] + next.a[k]) + rng.range(-0.3, 0.3);
                m.b[k] = 0.5 * (here.b[k] + next.b[k]) + rng.range(-0.3, 0.3);
                m.c[k] = 0.5 * (here.c[k] + next.c[k]) + rng.range(-1.0, 1.0);
            }
            m.x_max = if here.x_max.is_finite() && next.x_max.is_finite() {
                0.5 * (here.x_max + next.x_max) * rng.range(0.9, 1.1)
            } else {
                f64::INFINITY
            };
            m
        });
        let interior = mid.as_ref().map(|m| StagePoints { mid: m, end: &next });
        let ours = robust_one_step_set(&here, &next, interior, &bounds, scheme, &p, target);
        let exact = exact_robust_one_step_set(&here, &next, interior, &bounds, scheme, &p, target)
            .unwrap_or_else(|e| panic!("case {case}: {e}"));
        if let Some(e) = exact
            && !e.hi.is_finite()
        {
            // Unbounded: ours caps at a verified point ≥ 1e29 (core::robust::X_HUGE).
            let o = ours.unwrap_or_else(|| panic!("case {case}: ours empty, exact {e:?}"));
            assert!(o.hi >= 1e29, "case {case}: exact unbounded, ours {o:?}");
            continue;
        }
        if std::env::var("ROBUST_DEBUG_CASE")
            .ok()
            .and_then(|v| v.parse().ok())
            == Some(case)
        {
            debug_case(&here, &next, &bounds, scheme, &p, target, ours, exact);
        }
        let tag = if interior.is_some() {
            " with interior points"
        } else {
            ""
        };
        stats.compare(&format!("case {case} {scheme:?}{tag}"), ours, exact);
    }
    eprintln!("one-step sets vs Clarabel: {stats:?}");
    assert!(
        stats.compared > cases / 2,
        "too few non-empty cases: {stats:?}"
    );
    assert!(
        stats.empty_both > 0,
        "no infeasible case exercised: {stats:?}"
    );
}

/// A smooth random torque-like grid: each coefficient a sum of two sinusoids in s.
fn smooth_grid(rng: &mut SplitMix64, n: usize) -> Vec<Gridpoint<R>> {
    let mut params = [[0.0; 12]; R];
    for row in &mut params {
        for v in row.iter_mut() {
            *v = rng.unit();
        }
    }
    let x_max = if rng.unit() < 0.5 {
        rng.range(20.0, 200.0)
    } else {
        f64::INFINITY
    };
    (0..=n)
        .map(|i| {
            let s = i as f64 / n as f64;
            let mut g = Gridpoint::<R>::new(s);
            for (k, q) in params.iter().enumerate() {
                let wave = |amp: f64, f: f64, ph: f64, off: f64| {
                    off + amp * (2.0 * std::f64::consts::PI * (f * s + ph)).sin()
                };
                g.a[k] = wave(10.0 * q[0], 0.5 + 2.0 * q[1], q[2], 4.0 * (q[3] - 0.5));
                g.b[k] = wave(10.0 * q[4], 0.5 + 2.0 * q[5], q[6], 4.0 * (q[7] - 0.5));
                g.c[k] = wave(50.0 * q[8], 0.5 + 2.0 * q[9], q[10], 20.0 * (q[11] - 0.5));
            }
            g.x_max = x_max;
            g
        })
        .collect()
}

#[test]
fn backward_passes_match_clarabel() {
    let mut rng = SplitMix64::new(0x5eed_0002);
    let mut stats = Stats::default();
    let mut passes = 0;
    // A whole pass is 100 stages of Clarabel SOCPs (≈ 0.3 s on the 2-core CI machine): CI's
    // large torture count is capped at 60 passes (≈ 18 s) instead of 1000 (≈ 5 min).
    let cases = torture_cases(8).min(60);
    for case in 0..cases {
        let n = 100;
        let grid = smooth_grid(&mut rng, n);
        let bounds = random_bounds(&mut rng);
        let p = if case % 3 == 2 {
            random_perturbation(&mut rng)
        } else {
            Perturbation::uniform(rng.range(0.0, 2.0))
        };
        let scheme = if case % 2 == 0 {
            Scheme::Collocation
        } else {
            Scheme::Interpolation
        };
        let terminal = if case % 4 == 3 {
            Interval::new(1.0, 4.0)
        } else {
            Interval::new(0.0, 1e-8)
        };
        let only = std::env::var("ROBUST_ONLY_PASS")
            .ok()
            .and_then(|v| v.parse::<usize>().ok());
        if only.is_some_and(|o| o != case) {
            continue;
        }
        let inst = Instance {
            grid: &grid,
            bounds: &bounds,
            scheme,
            interior: None,
            general: None,
        };
        let mut ours = vec![Interval::ZERO; n + 1];
        let mut exact = vec![Interval::ZERO; n + 1];
        let r_ours = robust_controllable_sets(&inst, &p, terminal, &mut ours);
        let r_exact = exact_robust_controllable_sets(&inst, &p, terminal, &mut exact);
        if only.is_some() {
            debug_case(
                &grid[n - 1],
                &grid[n],
                &bounds,
                scheme,
                &p,
                ours[n],
                Some(ours[n - 1]),
                Some(exact[n - 1]),
            );
            for i in 0..=n {
                let d = deviations(ours[i], exact[i]);
                eprintln!("K_{i}: ours {:?} exact {:?} dev {d:?}", ours[i], exact[i]);
            }
        }
        match (r_ours, r_exact) {
            (Ok(()), Ok(())) => {
                for i in 0..=n {
                    stats.compare(&format!("pass {case} K_{i}"), Some(ours[i]), Some(exact[i]));
                }
                passes += 1;
            }
            (Err(e), Err(f)) => eprintln!("pass {case}: both empty ({e}; {f})"),
            (a, b) => panic!("pass {case}: ours {a:?}, Clarabel {b:?}"),
        }
        // Stage by stage with the same target (ours K_{i+1}): no accumulation at all.
        if r_ours.is_ok() {
            for i in 0..n {
                let o = robust_one_step_set(
                    &grid[i],
                    &grid[i + 1],
                    None,
                    &bounds,
                    scheme,
                    &p,
                    ours[i + 1],
                );
                let e = exact_robust_one_step_set(
                    &grid[i],
                    &grid[i + 1],
                    None,
                    &bounds,
                    scheme,
                    &p,
                    ours[i + 1],
                )
                .unwrap_or_else(|e| panic!("pass {case} stage {i}: {e}"));
                stats.compare(&format!("pass {case} stage {i}"), o, e);
            }
        }
    }
    eprintln!("backward passes vs Clarabel ({passes} passes): {stats:?}");
    assert!(passes >= cases / 2, "too few feasible passes");
}

/// R = 0 reproduces the nominal problem: Clarabel's SOCP degenerates to the LP, ours to the
/// linear rows.
#[test]
fn zero_radius_matches_clarabel_lp() {
    let mut rng = SplitMix64::new(0x5eed_0003);
    let mut stats = Stats::default();
    for case in 0..torture_cases(100) {
        let mut here = Gridpoint::<R>::new(0.0);
        random_rows(&mut rng, &mut here);
        let mut next = Gridpoint::<R>::new(rng.range(0.005, 0.05));
        random_rows(&mut rng, &mut next);
        here.x_max = rng.range(1.0, 100.0);
        next.x_max = rng.range(1.0, 100.0);
        let bounds = random_bounds(&mut rng);
        let scheme = if case % 2 == 0 {
            Scheme::Collocation
        } else {
            Scheme::Interpolation
        };
        let target = Interval::new(rng.range(0.0, 10.0), rng.range(10.0, 40.0));
        let p = Perturbation::NONE;
        let ours = robust_one_step_set(&here, &next, None, &bounds, scheme, &p, target);
        let exact =
            exact_robust_one_step_set(&here, &next, None, &bounds, scheme, &p, target).unwrap();
        stats.compare(&format!("case {case}"), ours, exact);
    }
    eprintln!("R = 0 vs Clarabel: {stats:?}");
}

#[allow(clippy::too_many_arguments)]
fn debug_case(
    here: &Gridpoint<R>,
    next: &Gridpoint<R>,
    bounds: &RowBounds<R>,
    scheme: Scheme,
    p: &Perturbation<R>,
    target: Interval,
    ours: Option<Interval>,
    exact: Option<Interval>,
) {
    use toptrack_core::robust::RobustStage;
    eprintln!("here {here:?}\nnext {next:?}\nbounds {bounds:?}\np {p:?}\ntarget {target:?}");
    eprintln!("ours {ours:?} exact {exact:?}");
    let st = RobustStage::new(here, next, None, bounds, scheme, p);
    let t = Interval::new(target.lo.max(0.0), target.hi.min(next.x_max));
    let delta = next.s - here.s;
    for x in [ours.unwrap().hi, exact.unwrap().hi] {
        let iv = st.u_interval(x, t);
        eprintln!("x={x}: u-interval {iv:?}");
        if let Some(iv) = iv {
            for u in [iv.lo, 0.5 * (iv.lo + iv.hi), iv.hi] {
                let y = x + 2.0 * delta * u;
                let mut worst = f64::NEG_INFINITY;
                let mut rows = |g: &Gridpoint<R>, xk: f64| {
                    for k in 0..R {
                        let [wu, wx, w1] = p.weight_of(k);
                        let n = ((wu * u).powi(2) + (wx * xk).powi(2) + w1 * w1).sqrt();
                        let v = g.a[k] * u + g.b[k] * xk + g.c[k];
                        worst = worst.max(v + p.radius[k] * n - bounds.hi[k]);
                        worst = worst.max(bounds.lo[k] - (v - p.radius[k] * n));
                    }
                };
                rows(here, x);
                if scheme == Scheme::Interpolation {
                    rows(next, y);
                }
                eprintln!("  u={u} y={y} worst row violation {worst:e} target {:?}", t);
            }
        }
    }
}
