//! Benchmarks of the `robust` module (criterion): robust controllable sets for N = 100 stages
//! with 6 synthetic, smooth torque rows per gridpoint (magnitudes of a 6-axis arm like the
//! thesis' Denso VS-060: large inertia terms on joints 1–3, small on the wrist, gravity on
//! joints 2–3; torque bounds ±(120, 280, 280, 120, 80, 80) N·m, R = 0.5, no velocity limit,
//! terminal set [0, 1e-8]) — the thesis reports 120 ms with ECOS for this (§6.4) — and one
//! per-tick `robust_u_interval` call.

use core::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use toptrack_core::robust::{Perturbation, robust_controllable_sets, robust_u_interval};
use toptrack_core::topp::{Gridpoint, Instance, Interval, RowBounds, Scheme};

const N: usize = 100;
const R: usize = 6;

fn grid() -> Vec<Gridpoint<R>> {
    // Amplitudes per joint: inertia (a), centripetal/Coriolis (b), gravity (c).
    let a_amp = [6.0, 8.0, 3.0, 0.3, 0.2, 0.05];
    let b_amp = [4.0, 6.0, 3.0, 0.2, 0.15, 0.03];
    let c_amp = [0.0, 40.0, 20.0, 1.0, 0.8, 0.0];
    (0..=N)
        .map(|i| {
            let s = i as f64 / N as f64;
            let mut g = Gridpoint::<R>::new(s);
            for k in 0..R {
                let ph = 0.7 * k as f64;
                let w = core::f64::consts::TAU;
                g.a[k] = a_amp[k] * (w * s + ph).sin();
                g.b[k] = b_amp[k] * (1.5 * w * s + 2.0 * ph).cos();
                g.c[k] = c_amp[k] * (0.5 * w * s + ph).cos();
            }
            g
        })
        .collect()
}

fn bounds() -> RowBounds<R> {
    let tau = [120.0, 280.0, 280.0, 120.0, 80.0, 80.0];
    RowBounds {
        lo: tau.map(|t| -t),
        hi: tau,
    }
}

fn bench(c: &mut Criterion) {
    let grid = grid();
    let bounds = bounds();
    let p = Perturbation::<R>::uniform(0.5);
    let terminal = Interval::new(0.0, 1e-8);
    for (name, scheme) in [
        (
            "robust_controllable_sets/N=100/collocation",
            Scheme::Collocation,
        ),
        (
            "robust_controllable_sets/N=100/interpolation",
            Scheme::Interpolation,
        ),
    ] {
        let inst = Instance {
            grid: &grid,
            bounds: &bounds,
            scheme,
            interior: None,
            general: None,
        };
        let mut k = [Interval::ZERO; N + 1];
        robust_controllable_sets(&inst, &p, terminal, &mut k).expect("feasible bench instance");
        c.bench_function(name, |bch| {
            bch.iter(|| {
                robust_controllable_sets(black_box(&inst), black_box(&p), terminal, &mut k)
                    .expect("feasible");
                black_box(&k);
            })
        });
    }
    let (here, next) = (&grid[40], &grid[41]);
    c.bench_function("robust_u_interval/6 rows/interpolation", |bch| {
        bch.iter(|| {
            robust_u_interval(
                black_box(here),
                black_box(next),
                &bounds,
                Scheme::Interpolation,
                &p,
                black_box(0.004),
                black_box(2.0),
                Interval::new(0.0, 3.0),
            )
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
