//! Seeded random torture run of TOPP-RA: random feasible kinematic instances (dof 2–30, N
//! 50–2000, random limits containing zero, both schemes) of the four path classes of
//! [`toptrack_tests::paths`] — splines, a joint turning around exactly at a gridpoint, stop and
//! go with joints standing still, collinear waypoints. Every one must solve (no false
//! infeasibility), at the gridpoints only (admissible there, `x ∈ K`) and with limits in
//! continuous time (the default): the trajectory sampled every 0.1 ms within every limit to
//! 1 + [`tol::CONTINUOUS_RATIO_EXCESS`], the duration within [`tol::CONTINUOUS_DURATION_REL`]
//! of TOPP-RA at the gridpoints only on the same (refined) grid — the time the certificate of
//! limits between gridpoints gives away — on the C² paths.
//! Count: `TOPTRACK_TORTURE_CASES` (default 40; CI 1000), split over two threads.

use toptrack_core::topp::profile::Sampler;
use toptrack_core::topp::{Interval, JointBounds, JointConstraints, Scheme};
use toptrack_tests::paths::{PathClass, random_path};
use toptrack_tests::rng::{Draw, SplitMix64};
use toptrack_tests::{tolerances as tol, torture_cases};
use toptrack_tools::problem::{Problem, limit_ratio};
use toptrack_tools::with_dof_capacity;

/// What one case measured.
#[derive(Debug, Clone, Copy, Default)]
struct CaseStats {
    /// Largest ratio sampled every 0.1 ms over the continuous solve.
    sampled_ratio: f64,
    /// Continuous duration over the gridpoint-only one on the same grid, minus 1.
    duration_gap: f64,
    rounds: usize,
    split: usize,
}

/// Build and solve case `seed`; `Err` describes a failure with everything needed to replay it.
fn run_case<const D: usize>(
    seed: u64,
    dof: usize,
    rng: &mut SplitMix64,
) -> Result<CaseStats, String> {
    let class = PathClass::ALL[(seed % 4) as usize];
    let n_stages = rng.int(50, 2000);
    let path = random_path::<D>(class, rng, dof, n_stages);
    let mut velocity = JointBounds::<D>::FREE;
    let mut acceleration = JointBounds::<D>::FREE;
    for j in 0..dof {
        velocity.lo[j] = -rng.range(0.2, 3.0);
        velocity.hi[j] = rng.range(0.2, 3.0);
        acceleration.lo[j] = -rng.range(0.5, 10.0);
        acceleration.hi[j] = rng.range(0.5, 10.0);
    }
    // Random non-uniform grid half the time (not for the classes whose knots are gridpoints).
    let s: Vec<f64> = if class.needs_uniform_grid() || rng.int(0, 1) == 0 {
        (0..=n_stages)
            .map(|i| {
                if i == n_stages {
                    1.0
                } else {
                    i as f64 / n_stages as f64
                }
            })
            .collect()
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
    let limits = JointConstraints {
        velocity,
        acceleration: Some(acceleration),
        torque: None,
    };
    let tag = format!("seed {seed}: {class:?}, dof {dof}, N {n_stages}, {scheme:?}");
    let problem = Problem::<D, D>::new(
        dof,
        path,
        s,
        limits,
        None,
        scheme,
        Interval::point(0.0),
        Interval::point(0.0),
    )
    .map_err(|e| format!("{tag}: {e}"))?;

    // At the gridpoints only.
    let plain = problem
        .solve_at_gridpoints()
        .map_err(|e| format!("{tag}: at the gridpoints: {e}"))?;
    let ratio = problem.max_ratio_at_gridpoints(&problem.row_bounds(), &plain);
    if ratio > 1.0 + tol::GRIDPOINT_RATIO_EXCESS {
        return Err(format!("{tag}: constraint ratio {ratio} at the gridpoints"));
    }
    for (i, (x, k)) in plain.x.iter().zip(&plain.k).enumerate() {
        if !k.contains(*x) {
            return Err(format!("{tag}: x_{i} = {x} outside K_{i} = {k:?}"));
        }
    }
    if !(plain.duration.is_finite() && plain.duration > 0.0) {
        return Err(format!("{tag}: duration {}", plain.duration));
    }

    // With limits in continuous time, checked independently every 0.1 ms.
    let cont = problem
        .solve()
        .map_err(|e| format!("{tag}: continuous: {e}"))?;
    let mut sampled = 0.0_f64;
    let sampler = Sampler::new(&problem.path, &cont.s, &cont.x, &cont.u, tol::CHECK_DT_S)
        .map_err(|e| format!("{tag}: sampler: {e}"))?;
    for smp in sampler {
        for j in 0..dof {
            sampled = sampled
                .max(limit_ratio(smp.qd[j], velocity.lo[j], velocity.hi[j]))
                .max(limit_ratio(
                    smp.qdd[j],
                    acceleration.lo[j],
                    acceleration.hi[j],
                ));
        }
    }
    if sampled > 1.0 + tol::CONTINUOUS_RATIO_EXCESS {
        return Err(format!(
            "{tag}: continuous solve reaches {sampled} of a limit sampled every 0.1 ms"
        ));
    }
    // Time given away by the certificate (the midpoint rows are conservative near switch
    // points): against TOPP-RA at the gridpoints only, first-order interpolation, on the same,
    // refined grid. (Against the given grid, or collocation, the comparison would not be with
    // an admissible profile: on these coarse grids the gridpoint-only solve exceeds the limits
    // between gridpoints by up to several times — collocation leaves each stage's end free, and
    // at a C¹ knot p″ jumps — and so is faster than any admissible one.)
    let same_grid = Problem {
        s: cont.s.clone(),
        scheme: Scheme::Interpolation,
        ..problem.clone()
    }
    .solve_at_gridpoints()
    .map_err(|e| format!("{tag}: at the gridpoints of the refined grid: {e}"))?;
    let gap = cont.duration / same_grid.duration - 1.0;
    // Only for the C² paths: on a C¹ path (the Hermite classes) the gridpoint-only solve takes
    // the segment after a knot for the stage before it too, so it is no admissible reference
    // there either; those cases are held to their limits and to solving at all.
    let c2 = matches!(class, PathClass::Spline | PathClass::Collinear);
    if c2 && gap > tol::CONTINUOUS_DURATION_REL {
        return Err(format!(
            "{tag}: continuous duration {} vs {} at the gridpoints of the same grid ({gap:+.3e})",
            cont.duration, same_grid.duration
        ));
    }
    let r = cont.refinement.unwrap_or_default();
    Ok(CaseStats {
        sampled_ratio: sampled,
        duration_gap: gap,
        rounds: r.rounds,
        split: r.stages_split,
    })
}

fn run_cases(cases: impl Iterator<Item = u64>) -> (Vec<String>, Vec<CaseStats>) {
    let (mut failures, mut stats) = (Vec::new(), Vec::new());
    for case in cases {
        let seed = 0x7099_0000 + case;
        let mut rng = SplitMix64::new(seed);
        let dof = rng.int(2, 30);
        match with_dof_capacity!(dof, D => run_case::<D>(seed, dof, &mut rng), else unreachable!())
        {
            Ok(s) => stats.push(s),
            Err(e) => failures.push(e),
        }
    }
    (failures, stats)
}

#[test]
fn random_feasible_instances_all_solve_within_their_limits() {
    let cases = torture_cases(40) as u64;
    let (a, b) = std::thread::scope(|scope| {
        let h = scope.spawn(|| run_cases((0..cases).step_by(2)));
        let b = run_cases((1..cases).step_by(2));
        (h.join().expect("torture thread"), b)
    });
    let failures: Vec<String> = a.0.into_iter().chain(b.0).collect();
    let stats: Vec<CaseStats> = a.1.into_iter().chain(b.1).collect();
    let worst = |f: fn(&CaseStats) -> f64| stats.iter().map(f).fold(0.0_f64, f64::max);
    let c1_over = stats
        .iter()
        .filter(|s| s.duration_gap > tol::CONTINUOUS_DURATION_REL)
        .count();
    eprintln!(
        "torture: {} of {cases} solved; sampled ratio ≤ {:.9}, duration gap ≤ {:+.3e} ({} C¹ \
         cases above the C² bound), rounds ≤ {}, stages split in {} cases",
        stats.len(),
        worst(|s| s.sampled_ratio),
        worst(|s| s.duration_gap),
        c1_over,
        stats.iter().map(|s| s.rounds).max().unwrap_or(0),
        stats.iter().filter(|s| s.split > 0).count()
    );
    assert!(
        failures.is_empty(),
        "{} of {cases} cases failed:\n{}",
        failures.len(),
        failures.join("\n")
    );
}
