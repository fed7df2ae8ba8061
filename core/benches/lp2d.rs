//! Benchmarks of the `lp2d` module (criterion): TOPP-RA-like stage LPs (thesis §3.4) in the
//! variables (x, y), y = x + 2Δu, box x ∈ [0, x_max], y ∈ [K_lo, K_hi], with m = 2·dof + 2
//! rows (torque bounds of `dof` joints and two velocity-type rows), as in thesis §3.5.1.
//!
//! Each iteration solves a batch of `BATCH` different LPs (max and min of x, as the backward
//! pass does); criterion's time is divided by the batch size in the printed `ns/solve`.

#[path = "common/rng.rs"]
mod rng;

use criterion::{Criterion, criterion_group, criterion_main};
use rng::Rng;
use std::hint::black_box;
use toptrack_core::lp2d::{Bounds, Row, maximize, minimize};

const BATCH: usize = 64;

/// One stage LP with `dof` joints: `|m_j u + d_j x + g_j| ≤ τ_j`, `u = (y − x)/(2Δ)`, plus
/// `x ≤ x_vel` and `y − x ≤ 2Δ·u_max`. The origin is feasible (|g_j| < τ_j).
fn stage(rng: &mut Rng, dof: usize, rows: &mut Vec<Row>) -> Bounds {
    let delta = 0.002;
    let s = 1.0 / (2.0 * delta);
    rows.clear();
    for _ in 0..dof {
        let m = rng.range(-2.0, 2.0);
        let d = rng.range(-1.0, 1.0);
        let tau = rng.range(5.0, 50.0);
        let g = rng.range(-0.8, 0.8) * tau;
        // m (y − x) s + d x + g ∓ τ
        rows.push(Row::new(d - m * s, m * s, g - tau));
        rows.push(Row::new(m * s - d, -m * s, -g - tau));
    }
    rows.push(Row::new(1.0, 0.0, -rng.range(5.0, 50.0)));
    rows.push(Row::new(-s, s, -rng.range(5.0, 20.0)));
    let k_hi = rng.range(1.0, 30.0);
    Bounds {
        lo: [0.0, 0.0],
        hi: [100.0, k_hi],
    }
}

fn bench(c: &mut Criterion) {
    for dof in [6usize, 12] {
        let m = 2 * dof + 2;
        let mut rng = Rng(0x5eed ^ m as u64);
        let mut lps = Vec::new();
        for _ in 0..BATCH {
            let mut rows = Vec::new();
            let b = stage(&mut rng, dof, &mut rows);
            let hi = maximize([1.0, 0.0], &rows, &b, [u16::MAX; 2])
                .optimal()
                .expect("feasible by construction");
            let lo = minimize([1.0, 0.0], &rows, &b, [u16::MAX; 2])
                .optimal()
                .expect("feasible by construction");
            lps.push((rows, b, hi.warm_start(), lo.warm_start()));
        }
        let mut group = c.benchmark_group(format!("lp2d/m={m}"));
        group.throughput(criterion::Throughput::Elements(2 * BATCH as u64));
        group.bench_function("cold", |bch| {
            bch.iter(|| {
                for (rows, b, _, _) in &lps {
                    black_box(maximize(black_box([1.0, 0.0]), rows, b, [u16::MAX; 2]));
                    black_box(minimize(black_box([1.0, 0.0]), rows, b, [u16::MAX; 2]));
                }
            })
        });
        group.bench_function("warm", |bch| {
            bch.iter(|| {
                for (rows, b, wh, wl) in &lps {
                    black_box(maximize(black_box([1.0, 0.0]), rows, b, *wh));
                    black_box(minimize(black_box([1.0, 0.0]), rows, b, *wl));
                }
            })
        });
        group.finish();
    }
}

/// A stage LP of general rows (issue 18): `m` tangent rows of an ellipse about a feasible
/// centre (a polytope slice, as a frame's acceleration ball or a grasp's wrench polytope cut
/// by the stage's (x, y) plane), their order shuffled, after the `2·6 + 2` joint rows of
/// [`stage`].
fn general_stage(rng: &mut Rng, m: usize, rows: &mut Vec<Row>) -> Bounds {
    let b = stage(rng, 6, rows);
    let (cx, cy) = (0.5, 0.5); // y = x ≤ 1 ≤ K_hi: every joint row holds there
    let (rx, ry) = (rng.range(10.0, 80.0), rng.range(1.0, 20.0));
    for _ in 0..m {
        let t = rng.range(0.0, std::f64::consts::TAU);
        let (nx, ny) = (t.cos() / rx, t.sin() / ry);
        // n · (v − c) ≤ 1
        rows.push(Row::new(nx, ny, -1.0 - nx * cx - ny * cy));
    }
    b
}

fn bench_general(c: &mut Criterion) {
    for m in [100usize, 1000, 4000] {
        let mut rng = Rng(0x18_02 ^ m as u64);
        let mut lps = Vec::new();
        for _ in 0..BATCH {
            let mut rows = Vec::new();
            let b = general_stage(&mut rng, m, &mut rows);
            let hi = maximize([1.0, 0.0], &rows, &b, [u16::MAX; 2])
                .optimal()
                .expect("feasible by construction");
            lps.push((rows, b, hi.warm_start()));
        }
        let mut group = c.benchmark_group(format!("lp2d/general_rows={m}"));
        group.throughput(criterion::Throughput::Elements(BATCH as u64));
        group.bench_function("cold", |bch| {
            bch.iter(|| {
                for (rows, b, _) in &lps {
                    black_box(maximize(black_box([1.0, 0.0]), rows, b, [u16::MAX; 2]));
                }
            })
        });
        group.bench_function("warm", |bch| {
            bch.iter(|| {
                for (rows, b, w) in &lps {
                    black_box(maximize(black_box([1.0, 0.0]), rows, b, *w));
                }
            })
        });
        group.finish();
    }
}

criterion_group!(benches, bench, bench_general);
criterion_main!(benches);
