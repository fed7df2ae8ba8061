//! The Denso VS-060 of the thesis experiment, shared by the benches.
//!
//! The model is written out in `denso_vs060.txt` from `host-tools/models/denso_vs060.urdf`
//! (the core cannot depend on the URDF parser): joint origins, axes and limits, link
//! inertials.

use toptrack_core::dynamics::{
    Inertia, JointKind, JointLimits, Mat3, Robot, Segment, Transform, Vec3,
};

/// OpenRAVE's gravity, that of the thesis experiment [m/s²].
pub const GRAVITY: f64 = 9.797930195020351;

/// The model's numbers: one line per joint and the link it moves, in the columns named by the
/// file's header (the joint's origin and axis in its parent link, its limits, the link's
/// mass, centre of mass and inertia about it).
const DENSO_VS060: &str = include_str!("denso_vs060.txt");

/// Columns of a line of [`DENSO_VS060`].
const COLUMNS: usize = 20;

pub fn denso_vs060() -> Robot<6> {
    let rows: Vec<[f64; COLUMNS]> = DENSO_VS060
        .lines()
        .filter(|line| !line.starts_with('#'))
        .map(|line| {
            let values: Vec<f64> = line
                .split_whitespace()
                .map(|v| v.parse().expect("a number"))
                .collect();
            values.try_into().expect("20 columns a line")
        })
        .collect();
    let rows: [[f64; COLUMNS]; 6] = rows.try_into().expect("6 joints");
    let segments = rows.map(|r| {
        let v = |i: usize| -> [f64; 3] { [r[i], r[i + 1], r[i + 2]] };
        let [ixx, ixy, ixz, iyy, iyz, izz] = [r[14], r[15], r[16], r[17], r[18], r[19]];
        Segment {
            kind: JointKind::Revolute,
            origin: Transform::from_origin(v(0), [0.0; 3]),
            axis: Vec3(v(3)),
            inertia: Inertia::from_urdf(
                r[10],
                v(11),
                [0.0; 3],
                Mat3([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]]),
            ),
            limits: JointLimits {
                lower: r[6],
                upper: r[7],
                velocity: r[8],
                effort: r[9],
            },
        }
    });
    Robot::new(segments, [0.0, 0.0, -GRAVITY]).expect("valid Denso VS-060 model")
}
