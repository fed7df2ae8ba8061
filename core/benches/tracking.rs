//! Benchmark of one TOPT tick (thesis §6.3.3) on the Denso VS-060 of the thesis experiment,
//! dynamics included (one mass matrix, one RNEA for `C q̇ + g`, the path, both intervals).
//!
//! Criterion gives the median; a manual loop of [`MANUAL_TICKS`] timed ticks gives the tail
//! (p99.9 and worst), as the issue asks (target ≤ 5 µs median, ≤ 20 µs p99.9). The tick with
//! the disturbance observer (issue 17: its update, the compensated step and its record, one
//! more mass matrix and `C q̇ + g`) is timed beside the tick without, alternating in the same
//! loop, so the two share the machine's state.

use std::hint::black_box;
use std::time::Instant;

use criterion::{Criterion, criterion_group, criterion_main};
use toptrack_core::path::{CubicSpline, EndCondition, Path, PiecewiseCubic};
use toptrack_core::topp::{self, Gridpoint, Instance, Interval, JointTorqueLimits, Scheme};
use toptrack_core::tracking::{
    DEFAULT_OBSERVER_GAIN, DisturbanceObserver, Gains, JointState, PathState, Topt, TorqueBounds,
};

mod common;
use common::denso_vs060;

/// Ticks of the manual tail-latency loop.
const MANUAL_TICKS: usize = 100_000;

const TAU_MAX: [f64; 6] = [120.0, 280.0, 280.0, 120.0, 80.0, 80.0];

fn thesis_path() -> PiecewiseCubic<6, 8> {
    CubicSpline::new(
        &[0.0, 0.25, 0.5, 0.75, 1.0],
        &[
            [0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
            [-1.0, 0.5, 0.5, 0.0, 0.5, 0.9],
            [1.0, 0.8, 1.3, 0.4, 1.0, 1.2],
            [1.0, 0.9, 1.7, 0.2, 0.5, 0.8],
            [0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        ],
        EndCondition::NotAKnot,
    )
    .expect("thesis path")
}

fn bench(c: &mut Criterion) {
    let robot = denso_vs060();
    let path = thesis_path();
    let n = 100;
    let s: Vec<f64> = (0..=n).map(|i| i as f64 / n as f64).collect();
    let limits = JointTorqueLimits {
        v_lo: [f64::NEG_INFINITY; 6],
        v_hi: [f64::INFINITY; 6],
        tau_lo: TAU_MAX.map(|t| -t),
        tau_hi: TAU_MAX,
    };
    let mut grid: Vec<Gridpoint<6>> = s.iter().map(|&si| Gridpoint::new(si)).collect();
    for gp in &mut grid {
        limits.fill(&robot, &path.eval(gp.s), gp);
    }
    let bounds = limits.row_bounds();
    let instance = Instance {
        grid: &grid,
        bounds: &bounds,
        scheme: Scheme::Interpolation,
        interior: None,
        general: None,
    };
    let mut k = vec![Interval::ZERO; n + 1];
    let mut x = vec![0.0; n + 1];
    let mut u = vec![0.0; n];
    topp::solve(
        &instance,
        Interval::point(0.0),
        Interval::new(0.0, 1e-8),
        &mut k,
        &mut x,
        &mut u,
    )
    .expect("TOPP-RA");
    let law = Topt::new(
        &path,
        &robot,
        &s,
        &k,
        TorqueBounds::symmetric(TAU_MAX),
        Gains::uniform(900.0, 60.0),
        1e-3,
    )
    .expect("TOPT");
    // 1000 states along the nominal profile with a 0.05 rad error on every joint.
    let samples: Vec<(PathState, JointState<6>)> = (0..1000)
        .map(|i| {
            let si = i as f64 / 1000.0;
            let j = (si * n as f64) as usize;
            let sd = x[j].sqrt();
            let pt = path.eval(si);
            let meas = JointState {
                q: pt.q.map(|q| q + 0.05),
                qd: pt.dq.map(|d| d * sd),
            };
            (PathState { s: si, sd }, meas)
        })
        .collect();

    let mut i = 0;
    c.bench_function("topt_tick_6dof", |b| {
        b.iter(|| {
            let (st, meas) = &samples[i % samples.len()];
            i += 1;
            law.step(black_box(st), black_box(meas))
        })
    });

    let mut observer =
        DisturbanceObserver::<6>::new(DEFAULT_OBSERVER_GAIN, 1e-3).expect("observer");
    let mut observed_tick = |st: &PathState, meas: &JointState<6>| {
        let r = observer.update(&robot, meas);
        let out = law.step_compensated(st, meas, &r);
        observer.record(&out.tau);
        out
    };
    let mut i = 0;
    c.bench_function("topt_tick_6dof_observer", |b| {
        b.iter(|| {
            let (st, meas) = &samples[i % samples.len()];
            i += 1;
            observed_tick(black_box(st), black_box(meas))
        })
    });

    let mut plain = Vec::with_capacity(MANUAL_TICKS);
    let mut observed = Vec::with_capacity(MANUAL_TICKS);
    for t in 0..MANUAL_TICKS {
        let (st, meas) = &samples[t % samples.len()];
        let t0 = Instant::now();
        black_box(law.step(black_box(st), black_box(meas)));
        plain.push(t0.elapsed().as_nanos() as f64 * 1e-3);
        let t0 = Instant::now();
        black_box(observed_tick(black_box(st), black_box(meas)));
        observed.push(t0.elapsed().as_nanos() as f64 * 1e-3);
    }
    for (name, times) in [
        ("topt_tick_6dof", &mut plain),
        ("topt_tick_6dof_observer", &mut observed),
    ] {
        times.sort_by(f64::total_cmp);
        let at = |q: f64| times[((times.len() - 1) as f64 * q).round() as usize];
        println!(
            "{name} manual loop ({MANUAL_TICKS} ticks): p50 {:.3} µs, p99 {:.3} µs, \
             p99.9 {:.3} µs, max {:.3} µs",
            at(0.5),
            at(0.99),
            at(0.999),
            at(1.0)
        );
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
