//! core::dynamics against Pinocchio 4.1.0 (`shared/reference/dynamics/ref_ur5e.json`): τ, M,
//! n = C q̇ + g and g within [`DYN_REF_REL`], forward dynamics within [`DYN_REF_FD_REL`], relative
//! in the 2-norm per sample.

use serde_json::Value;
use toptrack_core::dynamics::Robot;
use toptrack_tests::tolerances::{DYN_REF_FD_REL, DYN_REF_REL};
use toptrack_tests::{dynamics_reference_dir, json_floats, models_dir, read_json};
use toptrack_tools::urdf;

fn reference() -> Value {
    let path = dynamics_reference_dir().join("ref_ur5e.json");
    read_json(&path)
}

fn array6(v: &Value) -> [f64; 6] {
    json_floats(v).try_into().expect("6 values")
}

/// ‖a − b‖ / ‖b‖.
fn rel_err(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    let diff: f64 = a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum();
    let norm: f64 = b.iter().map(|y| y * y).sum();
    (diff / norm).sqrt()
}

fn ur5e(reference: &Value) -> Robot<6> {
    let chain = urdf::load_file(&models_dir().join("ur5e.urdf")).expect("shipped UR5e loads");
    let model = &reference["model"];
    let names: Vec<&str> = model["joint_names"]
        .as_array()
        .expect("joint_names")
        .iter()
        .map(|v| v.as_str().expect("name"))
        .collect();
    assert_eq!(
        chain.joint_names, names,
        "joint order differs from the reference"
    );
    let gravity = array3(&reference["conventions"]["gravity"]);
    let robot = chain.robot::<6>(gravity).expect("6 dof");
    let limits = robot.limits();
    for (field, expected) in [
        ("lower", limits.map(|l| l.lower)),
        ("upper", limits.map(|l| l.upper)),
        ("velocity_limit", limits.map(|l| l.velocity)),
        ("effort_limit", limits.map(|l| l.effort)),
    ] {
        assert_eq!(json_floats(&model[field]), expected, "{field}");
    }
    robot
}

fn array3(v: &Value) -> [f64; 3] {
    json_floats(v).try_into().expect("3 values")
}

#[test]
fn ur5e_matches_pinocchio() {
    let reference = reference();
    let robot = ur5e(&reference);
    let samples = reference["samples"].as_array().expect("samples");
    assert_eq!(samples.len(), 60);
    let mut worst = [0.0f64; 6];
    for (i, s) in samples.iter().enumerate() {
        let (q, qd, qdd) = (array6(&s["q"]), array6(&s["qd"]), array6(&s["qdd"]));
        let m: Vec<f64> = robot.mass_matrix(&q).into_iter().flatten().collect();
        let qdd_fd = robot
            .forward_dynamics(&q, &qd, &array6(&s["tau_fd"]))
            .expect("M positive definite");
        let qdd_of_tau = robot
            .forward_dynamics(&q, &qd, &array6(&s["tau"]))
            .expect("M positive definite");
        let errors = [
            rel_err(
                &robot.inverse_dynamics(&q, &qd, &qdd),
                &json_floats(&s["tau"]),
            ),
            rel_err(&m, &json_floats(&s["M"])),
            rel_err(&robot.nonlinear_effects(&q, &qd), &json_floats(&s["nle"])),
            rel_err(&robot.gravity(&q), &json_floats(&s["g"])),
            rel_err(&qdd_fd, &json_floats(&s["qdd_fd"])),
            rel_err(&qdd_of_tau, &json_floats(&s["qdd_aba_of_tau"])),
        ];
        for (k, (name, tol)) in [
            ("tau", DYN_REF_REL),
            ("M", DYN_REF_REL),
            ("nle", DYN_REF_REL),
            ("g", DYN_REF_REL),
            ("qdd_fd", DYN_REF_FD_REL),
            ("qdd_aba_of_tau", DYN_REF_FD_REL),
        ]
        .into_iter()
        .enumerate()
        {
            assert!(
                errors[k] <= tol,
                "sample {i}: {name} relative error {:e} > {tol:e}",
                errors[k]
            );
            worst[k] = worst[k].max(errors[k]);
        }
        // C q̇ alone: Pinocchio's `c` (no gravity).
        let c_err = rel_err(&robot.coriolis(&q, &qd), &json_floats(&s["c"]));
        assert!(
            c_err <= DYN_REF_REL,
            "sample {i}: C q̇ relative error {c_err:e}"
        );
    }
    eprintln!(
        "max relative errors vs Pinocchio: tau {:.1e}, M {:.1e}, nle {:.1e}, g {:.1e}, \
         qdd_fd {:.1e}, qdd(tau) {:.1e}",
        worst[0], worst[1], worst[2], worst[3], worst[4], worst[5]
    );
}
