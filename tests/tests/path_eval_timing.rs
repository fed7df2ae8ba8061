//! Rough wall-clock timing of `Path::eval` (DOF 6, 4 segments). Ignored by default; run with
//! `cargo test --release -p toptrack-tests --test path_eval_timing -- --ignored --nocapture`.
//! The criterion benches in `core/benches/` are the measurement of record.

use std::hint::black_box;
use std::time::Instant;

use toptrack_core::path::{CubicSpline, EndCondition, Path, PiecewiseCubic};

/// Evaluations per timed run.
const EVALS: usize = 1 << 20;
/// Timed runs; the best and the worst are reported.
const RUNS: usize = 15;

fn path() -> PiecewiseCubic<6, 5> {
    let knots = [0.0, 0.25, 0.5, 0.75, 1.0];
    let waypoints: Vec<[f64; 6]> = (0..5)
        .map(|k| core::array::from_fn(|j| ((k * 6 + j) as f64 * 0.77).sin()))
        .collect();
    CubicSpline::new(&knots, &waypoints, EndCondition::NotAKnot).expect("valid")
}

fn time_ns(mut f: impl FnMut() -> f64) -> (f64, f64) {
    let mut best = f64::INFINITY;
    let mut worst = 0.0f64;
    for _ in 0..RUNS {
        let t = Instant::now();
        black_box(f());
        let ns = t.elapsed().as_secs_f64() * 1e9 / EVALS as f64;
        best = best.min(ns);
        worst = worst.max(ns);
    }
    (best, worst)
}

#[test]
#[ignore = "timing; run in release with --ignored"]
fn eval_timing() {
    let p = path();
    // Pseudo-random s in [0, 1] so the segment search does not predict perfectly.
    let ss: Vec<f64> = (0..EVALS)
        .map(|i| {
            ((i as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15) >> 11) as f64 / (1u64 << 53) as f64
        })
        .collect();
    let (best, worst) = time_ns(|| {
        let mut acc = 0.0;
        for &s in &ss {
            let pt = p.eval(black_box(s));
            acc += pt.q[5] + pt.dq[0] + pt.ddq[3];
        }
        acc
    });
    println!("eval, random s:          best {best:.1} ns, worst run {worst:.1} ns");
    let (best, worst) = time_ns(|| {
        let mut acc = 0.0;
        let mut cursor = 0;
        for i in 0..EVALS {
            let s = i as f64 / EVALS as f64;
            let pt = p.eval_with_cursor(black_box(s), &mut cursor);
            acc += pt.q[5] + pt.dq[0] + pt.ddq[3];
        }
        acc
    });
    println!("eval_with_cursor, sweep: best {best:.1} ns, worst run {worst:.1} ns");
}
