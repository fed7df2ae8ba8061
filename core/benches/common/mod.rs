//! The Denso VS-060 of the thesis experiment, shared by the benches.
//!
//! The model is written out here from `host-tools/models/denso_vs060.urdf` (the core cannot
//! depend on the URDF parser): joint origins, axes and limits, link inertials.

use toptrack_core::dynamics::{
    Inertia, JointKind, JointLimits, Mat3, Robot, Segment, Transform, Vec3,
};

/// OpenRAVE's gravity, that of the thesis experiment [m/s²].
pub const GRAVITY: f64 = 9.797930195020351;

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

pub fn denso_vs060() -> Robot<6> {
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
