//! Benchmarks of the `topp` module (criterion): the backward pass (controllable sets, thesis
//! Alg. 1 lines 2–5), the forward pass (lines 6–10) and sampling q, q̇, q̈ at 1 ms, on a
//! synthetic kinematic instance of the size of the issue-2 figures: n = 6 joints, N = 500
//! stages, a not-a-knot cubic spline through 5 waypoints, asymmetric random-ish joint velocity
//! and acceleration limits (the `kin` family of the TOPP-RA paper, thesis §3.5).
//!
//! `cargo bench -p toptrack-core --bench topp`

#[path = "common/rng.rs"]
mod rng;

use criterion::{Criterion, criterion_group, criterion_main};
use rng::Rng;
use std::hint::black_box;
use toptrack_core::path::{CubicSpline, EndCondition, Path, PiecewiseCubic};
use toptrack_core::topp::profile::{BatchSampler, Sampler, gridpoint_times};
use toptrack_core::topp::{
    Gridpoint, Instance, Interval, KinematicLimits, Scheme, controllable_sets, forward_pass,
};

const DOF: usize = 6;
const N: usize = 500;
const KNOTS: usize = 5;
const SAMPLE_DT: f64 = 1e-3;

/// The path, the gridpoints with their constraint coefficients and the limits.
fn instance() -> (
    PiecewiseCubic<DOF, KNOTS>,
    Vec<Gridpoint<DOF>>,
    KinematicLimits<DOF>,
) {
    let mut rng = Rng(0x70b7_2ac6);
    let knots: Vec<f64> = (0..KNOTS).map(|k| k as f64 / (KNOTS - 1) as f64).collect();
    let waypoints: Vec<[f64; DOF]> = (0..KNOTS)
        .map(|_| [(); DOF].map(|()| rng.range(-2.0, 2.0)))
        .collect();
    let path = CubicSpline::new::<DOF, KNOTS>(&knots, &waypoints, EndCondition::NotAKnot)
        .expect("valid spline");
    let lim = KinematicLimits {
        v_lo: [(); DOF].map(|()| -rng.range(0.5, 2.0)),
        v_hi: [(); DOF].map(|()| rng.range(0.5, 2.0)),
        a_lo: [(); DOF].map(|()| -rng.range(1.0, 5.0)),
        a_hi: [(); DOF].map(|()| rng.range(1.0, 5.0)),
    };
    let mut cursor = 0;
    let grid = (0..=N)
        .map(|i| {
            let s = i as f64 / N as f64;
            let mut gp = Gridpoint::new(s);
            lim.fill(&path.eval_with_cursor(s, &mut cursor), &mut gp);
            gp
        })
        .collect();
    (path, grid, lim)
}

fn bench(c: &mut Criterion) {
    let (path, grid, lim) = instance();
    let bounds = lim.row_bounds();
    let rest = Interval::point(0.0);
    for scheme in [Scheme::Collocation, Scheme::Interpolation] {
        let inst = Instance {
            grid: &grid,
            bounds: &bounds,
            scheme,
            interior: None,
            general: None,
        };
        let mut k = vec![Interval::ZERO; N + 1];
        let mut x = vec![0.0; N + 1];
        let mut u = vec![0.0; N];
        controllable_sets(&inst, rest, &mut k).expect("controllable");
        forward_pass(&inst, &k, rest, &mut x, &mut u).expect("forward pass");

        let mut group = c.benchmark_group(format!("topp/n={DOF},N={N}/{scheme:?}"));
        group.bench_function("backward_pass", |b| {
            b.iter(|| controllable_sets(black_box(&inst), rest, black_box(&mut k)))
        });
        group.bench_function("forward_pass", |b| {
            b.iter(|| forward_pass(black_box(&inst), &k, rest, black_box(&mut x), &mut u))
        });
        if scheme == Scheme::Collocation {
            let s: Vec<f64> = grid.iter().map(|g| g.s).collect();
            // Every field of every sample is used, so none of the work is optimized away.
            group.bench_function("sample_1ms_iterator", |b| {
                b.iter(|| {
                    let sampler = Sampler::new(&path, &s, &x, &u, SAMPLE_DT).expect("sampler");
                    let mut acc = 0.0;
                    for smp in sampler {
                        acc += smp.t + smp.s + smp.sd + smp.sdd;
                        for j in 0..DOF {
                            acc += smp.q[j] + smp.qd[j] + smp.qdd[j];
                        }
                    }
                    black_box(acc)
                })
            });
            // The whole trajectory into caller-owned buffers (allocated once, as a controller
            // would), and the same in chunks of 64 samples that stay in the L1 cache.
            let (mut t, mut sd) = (vec![0.0; s.len()], vec![0.0; s.len()]);
            gridpoint_times(&s, &x, &mut t, &mut sd).expect("profile in time");
            let count = BatchSampler::new(&path, &s, &t, &sd, &u, SAMPLE_DT)
                .expect("sampler")
                .sample_count();
            let mut q = vec![[0.0; DOF]; count];
            let (mut qd, mut qdd) = (q.clone(), q.clone());
            group.bench_function("sample_1ms_batch", |b| {
                b.iter(|| {
                    let mut sampler =
                        BatchSampler::new(&path, &s, &t, &sd, &u, SAMPLE_DT).expect("sampler");
                    let written = sampler.fill(&mut q, &mut qd, &mut qdd).expect("fill");
                    black_box(&q);
                    black_box(&qd);
                    black_box(&qdd);
                    written
                })
            });
            group.bench_function("sample_1ms_batch_chunks_64", |b| {
                b.iter(|| {
                    let mut sampler =
                        BatchSampler::new(&path, &s, &t, &sd, &u, SAMPLE_DT).expect("sampler");
                    let (q, qd, qdd) = (&mut q[..64], &mut qd[..64], &mut qdd[..64]);
                    let mut acc = 0.0;
                    while sampler.fill(q, qd, qdd).expect("fill") > 0 {
                        acc +=
                            black_box(&*q)[0][0] + black_box(&*qd)[0][0] + black_box(&*qdd)[0][0];
                    }
                    black_box(acc)
                })
            });
        }
        group.finish();
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
