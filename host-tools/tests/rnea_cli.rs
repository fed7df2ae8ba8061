//! `toptrack rnea` end to end: the binary on the Pinocchio reference samples, and its input
//! errors.

mod common;

use std::path::PathBuf;

use common::{fails, host, succeeds, succeeds_json, temp_dir, toptrack};
use serde_json::Value;

/// Relative 2-norm agreement asked of the CLI output: the golden test of core::dynamics checks
/// the 1e-9 bound of the issue; here only that the CLI passes the numbers through intact.
const CLI_REL: f64 = 1e-9;

fn reference() -> PathBuf {
    std::env::var("TOPTRACK_SHARED")
        .map(PathBuf::from)
        .unwrap_or_else(|_| host().join("../../shared"))
        .join("reference/dynamics/ref_ur5e.json")
}

fn floats(v: &Value) -> Vec<f64> {
    match v {
        Value::Array(items) => items.iter().flat_map(floats).collect(),
        Value::Number(n) => vec![n.as_f64().expect("number")],
        other => panic!("expected numbers, found {other}"),
    }
}

fn rel_err(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    let diff: f64 = a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum();
    (diff / b.iter().map(|y| y * y).sum::<f64>()).sqrt()
}

#[test]
fn rnea_json_matches_the_reference_in_input_order() {
    let robot = host().join("models/ur5e.urdf");
    let samples = reference();
    let got = succeeds_json(
        toptrack()
            .args(["rnea", "--robot"])
            .arg(robot)
            .arg("--samples")
            .arg(&samples)
            .arg("--json"),
    );
    let expected: Value =
        serde_json::from_str(&std::fs::read_to_string(&samples).expect("reference")).expect("JSON");
    let (got, expected) = (
        got["samples"].as_array().expect("samples"),
        expected["samples"].as_array().expect("samples"),
    );
    assert_eq!(got.len(), expected.len());
    for (i, (g, e)) in got.iter().zip(expected).enumerate() {
        for key in ["tau", "M", "nle", "g", "qdd_fd"] {
            let err = rel_err(&floats(&g[key]), &floats(&e[key]));
            let tol = if key == "qdd_fd" {
                10.0 * CLI_REL
            } else {
                CLI_REL
            };
            assert!(err <= tol, "sample {i} {key}: {err:e}");
        }
        assert_eq!(g["M"].as_array().map(Vec::len), Some(6), "M has 6 rows");
    }
}

#[test]
fn rnea_table_and_input_errors() {
    let dir = temp_dir("errors");
    let robot = host().join("models/denso_vs060.urdf");
    let rnea = |name: &str, text: &str, extra: &[&str]| {
        let path = dir.join(name);
        std::fs::write(&path, text).expect("write");
        let mut cmd = toptrack();
        cmd.arg("rnea")
            .arg("--robot")
            .arg(&robot)
            .arg("--samples")
            .arg(path)
            .args(extra);
        cmd
    };
    let table = succeeds(&mut rnea(
        "ok.json",
        r#"{"samples": [{"q": [0,0,0,0,0,0], "qd": [0,0,0,0,0,0], "qdd": [0,0,0,0,0,0]}]}"#,
        &["--gravity", "9.797930195020351"],
    ));
    assert!(
        table.contains("denso_vs060 (6 dof)") && table.contains("tau"),
        "{table}"
    );
    assert!(
        !table.contains("qdd_fd"),
        "no forward dynamics without tau_fd"
    );

    for (name, text, needle) in [
        (
            "short.json",
            r#"{"samples": [{"q": [0,0,0,0,0,0], "qd": [0,0,0], "qdd": [0,0,0,0,0,0]}]}"#,
            "samples[0].qd: expected 6 numbers (the robot's dof), found 3",
        ),
        (
            "missing.json",
            r#"{"samples": [{"q": [0,0,0,0,0,0], "qd": [0,0,0,0,0,0]}]}"#,
            "samples[0].qdd: missing",
        ),
        (
            "nan.json",
            r#"{"samples": [{"q": [0,0,0,0,0,"x"], "qd": [0,0,0,0,0,0], "qdd": [0,0,0,0,0,0]}]}"#,
            "samples[0].q[5]: expected a finite number",
        ),
        (
            "shape.json",
            r#"{"points": []}"#,
            "expected an object with a \"samples\" array",
        ),
    ] {
        let stderr = fails(&mut rnea(name, text, &[]));
        assert!(
            stderr.contains(needle) && stderr.contains(name),
            "{name}: {stderr}"
        );
    }
    std::fs::remove_dir_all(&dir).expect("clean up");
}
