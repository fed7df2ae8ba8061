//! Frame kinematics (issue 18 item 1) against Pinocchio 4.1.0 (`tests/data/frames_pinocchio.json`,
//! from `tests/pinocchio/frames.py`): the pose in the base, the spatial velocity and the classical
//! acceleration in the frame's axes of two frames with offsets on each shipped robot, within
//! [`FRAME_REF_REL`]; and the path coefficients against the frame's motion on the path.

use serde_json::Value;
use toptrack_core::dynamics::{FrameMotion, FrameRef, Motion, Robot, Vec3};
use toptrack_core::path::Path;
use toptrack_tests::rng::{Draw, SplitMix64};
use toptrack_tests::tolerances::FRAME_REF_REL;
use toptrack_tests::{json_floats, models_dir, read_json};
use toptrack_tools::pathfile::PathFile;
use toptrack_tools::urdf;

fn reference() -> Value {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("data/frames_pinocchio.json");
    read_json(&path)
}

fn array<const N: usize>(v: &Value) -> [f64; N] {
    json_floats(v).try_into().expect("the expected count")
}

/// `‖a − b‖ ≤ FRAME_REF_REL (1 + ‖b‖)`, or the message.
fn check(what: &str, a: &[f64], b: &[f64]) {
    let diff = a
        .iter()
        .zip(b)
        .map(|(x, y)| (x - y) * (x - y))
        .sum::<f64>()
        .sqrt();
    let norm = b.iter().map(|y| y * y).sum::<f64>().sqrt();
    assert!(
        diff <= FRAME_REF_REL * (1.0 + norm),
        "{what}: {a:?} against {b:?} (difference {diff:e})"
    );
}

fn motion(m: &Motion) -> [f64; 6] {
    [
        m.ang.0[0], m.ang.0[1], m.ang.0[2], m.lin.0[0], m.lin.0[1], m.lin.0[2],
    ]
}

fn compare<const D: usize>(robot: &Robot<D>, r: &Value, label: &str) -> usize {
    let mut n = 0;
    for (k, case) in r["cases"].as_array().unwrap().iter().enumerate() {
        let frame = FrameRef {
            link: case["link"].as_u64().unwrap() as usize,
            offset: Vec3(array(&case["offset"])),
        };
        let fm: FrameMotion = robot
            .frame_motion(
                frame,
                &array(&case["q"]),
                &array(&case["qd"]),
                &array(&case["qdd"]),
            )
            .unwrap();
        let tag = format!("{label} case {k} ({})", case["link_name"]);
        check(
            &format!("{tag} position"),
            &fm.position.0,
            &array::<3>(&case["position"]),
        );
        let rot: Vec<f64> = fm.rotation.0.iter().flatten().copied().collect();
        check(
            &format!("{tag} rotation"),
            &rot,
            &json_floats(&case["rotation"]),
        );
        let v = motion(&fm.velocity);
        let a = motion(&fm.acceleration);
        check(
            &format!("{tag} angular velocity"),
            &v[..3],
            &array::<3>(&case["velocity_angular"]),
        );
        check(
            &format!("{tag} linear velocity"),
            &v[3..],
            &array::<3>(&case["velocity_linear"]),
        );
        check(
            &format!("{tag} angular acceleration"),
            &a[..3],
            &array::<3>(&case["acceleration_angular"]),
        );
        check(
            &format!("{tag} classical linear acceleration"),
            &a[3..],
            &array::<3>(&case["acceleration_linear"]),
        );
        n += 1;
    }
    n
}

#[test]
fn frames_match_pinocchio_on_the_shipped_robots() {
    let reference = reference();
    let mut cases = 0;
    for r in reference["robots"].as_array().unwrap() {
        let file = r["urdf"].as_str().unwrap();
        let name = file.rsplit('/').next().unwrap();
        let chain = urdf::load_file(&models_dir().join(name)).expect("shipped robot loads");
        let links: Vec<&str> = r["links"]
            .as_array()
            .unwrap()
            .iter()
            .map(|l| l.as_str().unwrap())
            .collect();
        assert_eq!(
            chain.link_names, links,
            "{name}: the link frames are Pinocchio's bodies"
        );
        cases += match chain.dof() {
            6 => compare(&chain.robot::<6>([0.0, 0.0, -9.81]).unwrap(), r, name),
            7 => compare(&chain.robot::<7>([0.0, 0.0, -9.81]).unwrap(), r, name),
            d => panic!("{name}: {d} joints"),
        };
    }
    assert_eq!(cases, 36, "3 robots × 6 states × 2 frames");
}

/// Along the thesis path: `v = (J p') ṡ` and `a = (J p') s̈ + (J p'' + J̇ p' + ω₁ × v₁) ṡ²` are
/// the frame's motion at `(p, p' ṡ, p' s̈ + p'' ṡ²)` for random s, ṡ, s̈ (the coefficients are
/// not a linearization: velocity and classical acceleration are exactly linear in ṡ and in
/// (s̈, ṡ²) there).
#[test]
fn path_coefficients_give_the_frames_motion_on_the_path() {
    let chain = urdf::load_file(&models_dir().join("denso_vs060.urdf")).unwrap();
    let robot = chain.robot::<6>([0.0, 0.0, -9.81]).unwrap();
    let path = PathFile::parse(toptrack_tools::defaults::PATH_TOML)
        .unwrap()
        .spline::<6>()
        .unwrap();
    let mut rng = SplitMix64::new(0x18_f2);
    for case in 0..200 {
        let frame = FrameRef {
            link: case % 6,
            offset: Vec3([
                rng.range(-0.2, 0.2),
                rng.range(-0.2, 0.2),
                rng.range(0.0, 0.3),
            ]),
        };
        let (s, sd, sdd) = (
            rng.range(0.0, 1.0),
            rng.range(0.0, 2.0),
            rng.range(-20.0, 20.0),
        );
        let pt = path.eval(s);
        let c = robot.frame_path_coefficients(frame, &pt).unwrap();
        let qd: [f64; 6] = core::array::from_fn(|j| pt.dq[j] * sd);
        let qdd: [f64; 6] = core::array::from_fn(|j| pt.dq[j] * sdd + pt.ddq[j] * sd * sd);
        let fm = robot.frame_motion(frame, &pt.q, &qd, &qdd).unwrap();
        let (v1, ax) = (motion(&c.velocity), motion(&c.acceleration_x));
        let v: Vec<f64> = v1.iter().map(|x| x * sd).collect();
        let a: Vec<f64> = (0..6).map(|i| v1[i] * sdd + ax[i] * sd * sd).collect();
        check(&format!("case {case} velocity"), &v, &motion(&fm.velocity));
        check(
            &format!("case {case} acceleration"),
            &a,
            &motion(&fm.acceleration),
        );
    }
    let bad = FrameRef {
        link: 6,
        offset: Vec3([0.0; 3]),
    };
    assert!(robot.frame_path_coefficients(bad, &path.eval(0.5)).is_err());
    let nan = FrameRef {
        link: 0,
        offset: Vec3([f64::NAN, 0.0, 0.0]),
    };
    assert!(
        robot
            .frame_motion(nan, &[0.0; 6], &[0.0; 6], &[0.0; 6])
            .is_err()
    );
}
