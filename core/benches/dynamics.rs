//! Benchmarks of the `dynamics` module (criterion) on the Denso VS-060 of the thesis experiment.
//!
//! The model is written out here from `host-tools/models/denso_vs060.urdf` (the core cannot
//! depend on the URDF parser): joint origins, axes and limits, link inertials.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use toptrack_core::dynamics::{
    Inertia, JointKind, JointLimits, Mat3, Robot, Segment, Transform, Vec3, torque_coefficients,
};

/// OpenRAVE's gravity, that of the thesis experiment [m/s²].
const GRAVITY: f64 = 9.797930195020351;

/// (origin xyz, axis, limits (lower, upper, velocity, effort), mass, com, (ixx ixy ixz iyy iyz izz))
type Row = ([f64; 3], [f64; 3], [f64; 4], f64, [f64; 3], [f64; 6]);

const DENSO_VS060: [Row; 6] = [
    (
        [0.0, 0.0, 0.182],
        [0.0, 0.0, 1.0],
        [
            -2.9670597283903604,
            2.9670597283903604,
            3.926990816987241,
            120.0,
        ],
        4.327,
        [0.013885, -0.005996999999999959, 0.043991],
        [0.025492, 0.0, 0.0, 0.032502, 0.0, 0.01779],
    ),
    (
        [0.0, 0.0, 0.163],
        [0.0, 1.0, 0.0],
        [
            -2.0943951023931953,
            2.0943951023931953,
            2.617993877991494,
            280.0,
        ],
        9.475,
        [0.015837, 0.01008700000000008, 0.07369600000000004],
        [0.108024, 0.0, 0.0, 0.112871, 0.0, 0.025579],
    ),
    (
        [0.0, 0.0, 0.305],
        [0.0, 1.0, 0.0],
        [
            -2.181661564992912,
            2.705260340591211,
            2.858325715991114,
            280.0,
        ],
        4.097,
        [0.011544, 0.006203000000000143, 0.057408000000000126],
        [0.015999, 0.0, 0.0, 0.016882, 0.0, 0.006379999999999999],
    ),
    (
        [-0.01, 0.0, 0.165],
        [0.0, 0.0, 1.0],
        [
            -4.71238898038469,
            4.71238898038469,
            3.926990816987241,
            120.0,
        ],
        1.779,
        [0.003998, -0.004974999999999818, 0.05291900000000016],
        [0.005105999999999999, 0.0, 0.0, 0.005266, 0.0, 0.002621],
    ),
    (
        [0.0, 0.0, 0.135],
        [0.0, 1.0, 0.0],
        [
            -2.0943951023931953,
            2.0943951023931953,
            3.021688533977783,
            80.0,
        ],
        1.211,
        [0.011902, 0.01039800000000021, 0.00473900000000016],
        [0.001093, 0.0, 0.0, 0.001615, 0.0, 0.001629],
    ),
    (
        [0.0, 0.0, 0.07],
        [0.0, 0.0, 1.0],
        [
            -std::f64::consts::TAU,
            std::f64::consts::TAU,
            std::f64::consts::TAU,
            80.0,
        ],
        4.154,
        [
            -0.00040101540683678064,
            0.07703418391911433,
            0.09628861482908002,
        ],
        [
            0.021647324349137454,
            -0.00014702555813540688,
            -0.00011777977912234254,
            0.03468761618237055,
            0.0015932057363727224,
            0.022926954542939144,
        ],
    ),
];

fn denso_vs060() -> Robot<6> {
    let segments = DENSO_VS060.map(
        |(xyz, axis, [lower, upper, velocity, effort], mass, com, t)| {
            let [ixx, ixy, ixz, iyy, iyz, izz] = t;
            Segment {
                kind: JointKind::Revolute,
                origin: Transform::from_origin(xyz, [0.0; 3]),
                axis: Vec3(axis),
                inertia: Inertia::from_urdf(
                    mass,
                    com,
                    [0.0; 3],
                    Mat3([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]]),
                ),
                limits: JointLimits {
                    lower,
                    upper,
                    velocity,
                    effort,
                },
            }
        },
    );
    Robot::new(segments, [0.0, 0.0, -GRAVITY]).expect("valid Denso VS-060 model")
}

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
}

criterion_group!(benches, bench);
criterion_main!(benches);
