//! Benchmarks of the `dynamics` module (criterion) on the Denso VS-060 of the thesis experiment.
//!
//! The model is in `common/` (written out from `host-tools/models/denso_vs060.urdf`).

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use toptrack_core::dynamics::{FrameRef, Vec3, torque_coefficients};
use toptrack_core::path::PathPoint;

mod common;
use common::denso_vs060;

/// Gridpoints of the torque-coefficient benchmark (the N = 500).
const GRIDPOINTS: usize = 500;

/// p(s), p'(s), p''(s) of a smooth joint-space path through the workspace, s ∈ [0, 1].
fn path_point(s: f64) -> ([f64; 6], [f64; 6], [f64; 6]) {
    let amp = [1.2, 0.6, 0.8, 1.5, 0.9, 2.0];
    let freq = [1.0, 2.0, 1.5, 3.0, 2.5, 1.0];
    let mut p = [0.0; 6];
    let mut dp = [0.0; 6];
    let mut ddp = [0.0; 6];
    for i in 0..6 {
        let w = std::f64::consts::PI * freq[i];
        p[i] = amp[i] * (w * s).sin();
        dp[i] = amp[i] * w * (w * s).cos();
        ddp[i] = -amp[i] * w * w * (w * s).sin();
    }
    (p, dp, ddp)
}

fn bench(c: &mut Criterion) {
    let robot = denso_vs060();
    let q = [0.3, -0.7, 1.1, 0.4, -0.9, 1.7];
    let qd = [0.5, -1.0, 0.8, 1.5, -1.2, 2.0];
    let qdd = [3.0, -2.0, 4.0, -5.0, 6.0, -7.0];
    let tau = robot.inverse_dynamics(&q, &qd, &qdd);

    c.bench_function("rnea_6dof", |b| {
        b.iter(|| robot.inverse_dynamics(black_box(&q), black_box(&qd), black_box(&qdd)))
    });
    c.bench_function("gravity_6dof", |b| b.iter(|| robot.gravity(black_box(&q))));
    c.bench_function("mass_matrix_6dof", |b| {
        b.iter(|| robot.mass_matrix(black_box(&q)))
    });
    c.bench_function("forward_dynamics_6dof", |b| {
        b.iter(|| robot.forward_dynamics(black_box(&q), black_box(&qd), black_box(&tau)))
    });

    let grid: Vec<_> = (0..GRIDPOINTS)
        .map(|i| path_point(i as f64 / (GRIDPOINTS - 1) as f64))
        .collect();
    c.bench_function("torque_coefficients_500_gridpoints", |b| {
        b.iter(|| {
            for (p, dp, ddp) in &grid {
                black_box(torque_coefficients(&robot, p, dp, ddp));
            }
        })
    });

    // Frame kinematics (issue 18): the flange frame with a 5 cm tool offset.
    let flange = FrameRef {
        link: 5,
        offset: Vec3([0.0, 0.0, 0.05]),
    };
    c.bench_function("frame_motion_6dof", |b| {
        b.iter(|| {
            robot.frame_motion(
                black_box(flange),
                black_box(&q),
                black_box(&qd),
                black_box(&qdd),
            )
        })
    });
    let points: Vec<PathPoint<6>> = grid
        .iter()
        .map(|&(q, dq, ddq)| PathPoint { q, dq, ddq })
        .collect();
    c.bench_function("frame_path_coefficients_500_gridpoints", |b| {
        b.iter(|| {
            for pt in &points {
                black_box(robot.frame_path_coefficients(flange, pt).ok());
            }
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
