//! Seeded random torture run of TOPP-RA: random feasible instances (dof 2–30, N 50–2000,
//! random waypoints and knots, random asymmetric limits containing zero), every one must solve
//! and be admissible at the gridpoints. Count: `TOPTRACK_TORTURE_CASES` (default 40; CI 1000).

use toptrack_core::path::{CubicSpline, EndCondition};
use toptrack_core::topp::{Interval, KinematicLimits, Scheme};
use toptrack_tests::rng::{Draw, SplitMix64};
use toptrack_tests::{tolerances as tol, torture_cases};
use toptrack_tools::problem::{Constraints, MAX_KNOTS, Problem};
use toptrack_tools::with_dof_capacity;

/// Build and solve case `seed`; `Err` describes a failure with everything needed to replay it.
fn run_case<const D: usize>(seed: u64, dof: usize, rng: &mut SplitMix64) -> Result<(), String> {
    let n_stages = rng.int(50, 2000);
    let n_knots = rng.int(2, 8);
    // Random increasing knots on [0, 1] (not too close), random waypoints in ±π.
    let mut knots: Vec<f64> = (0..n_knots)
        .map(|k| k as f64 + rng.range(-0.3, 0.3))
        .collect();
    knots[0] = 0.0;
    *knots.last_mut().unwrap() = (n_knots - 1) as f64;
    let span = knots[n_knots - 1];
    knots.iter_mut().for_each(|k| *k /= span);
    let waypoints: Vec<[f64; D]> = (0..n_knots)
        .map(|_| {
            let mut w = [0.0; D];
            w.iter_mut()
                .take(dof)
                .for_each(|v| *v = rng.range(-3.0, 3.0));
            w
        })
        .collect();
    let end = match rng.int(0, 2) {
        0 => EndCondition::NotAKnot,
        1 => EndCondition::Natural,
        _ => EndCondition::Clamped {
            start: [0.0; D],
            end: [0.0; D],
        },
    };
    let path = CubicSpline::new::<D, MAX_KNOTS>(&knots, &waypoints, end)
        .map_err(|e| format!("seed {seed}: spline: {e}"))?;
    let mut lim = KinematicLimits {
        v_lo: [f64::NEG_INFINITY; D],
        v_hi: [f64::INFINITY; D],
        a_lo: [f64::NEG_INFINITY; D],
        a_hi: [f64::INFINITY; D],
    };
    for j in 0..dof {
        lim.v_lo[j] = -rng.range(0.2, 3.0);
        lim.v_hi[j] = rng.range(0.2, 3.0);
        lim.a_lo[j] = -rng.range(0.5, 10.0);
        lim.a_hi[j] = rng.range(0.5, 10.0);
    }
    // Random non-uniform grid half the time.
    let s: Vec<f64> = if rng.int(0, 1) == 0 {
        (0..=n_stages).map(|i| i as f64 / n_stages as f64).collect()
    } else {
        let mut acc = 0.0;
        let mut s: Vec<f64> = (0..=n_stages)
            .map(|i| {
                if i > 0 {
                    acc += rng.range(0.5, 1.5);
                }
                acc
            })
            .collect();
        s.iter_mut().for_each(|v| *v /= acc);
        s
    };
    let scheme = if rng.int(0, 1) == 0 {
        Scheme::Collocation
    } else {
        Scheme::Interpolation
    };
    let problem = Problem::<D> {
        dof,
        path,
        s,
        constraints: Constraints::Kinematic(lim),
        scheme,
        start: Interval::point(0.0),
        terminal: Interval::point(0.0),
    };
    let tag = format!("seed {seed}: dof {dof}, N {n_stages}, {n_knots} knots, {scheme:?}, {end:?}");
    let (buf, sol) = problem.solve().map_err(|e| format!("{tag}: {e}"))?;
    let ratio = problem.max_ratio_at_gridpoints(&problem.row_bounds(), &buf);
    if ratio > 1.0 + tol::GRIDPOINT_RATIO_EXCESS {
        return Err(format!("{tag}: constraint ratio {ratio} at the gridpoints"));
    }
    for (i, (x, k)) in sol.x.iter().zip(&sol.k).enumerate() {
        if !k.contains(*x) {
            return Err(format!("{tag}: x_{i} = {x} outside K_{i} = {k:?}"));
        }
    }
    if !(sol.duration.is_finite() && sol.duration > 0.0) {
        return Err(format!("{tag}: duration {}", sol.duration));
    }
    Ok(())
}

#[test]
fn random_feasible_instances_all_solve_and_are_admissible() {
    let cases = torture_cases(40);
    let mut failures = Vec::new();
    for case in 0..cases as u64 {
        let seed = 0x7099_0000 + case;
        let mut rng = SplitMix64::new(seed);
        let dof = rng.int(2, 30);
        let result = with_dof_capacity!(dof, D => run_case::<D>(seed, dof, &mut rng),
            else unreachable!());
        if let Err(e) = result {
            failures.push(e);
        }
    }
    assert!(
        failures.is_empty(),
        "{} of {cases} cases failed:\n{}",
        failures.len(),
        failures.join("\n")
    );
}
