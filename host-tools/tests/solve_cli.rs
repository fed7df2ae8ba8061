//! `toptrack solve` and `toptrack bench` as a user runs them: JSON shape, exit codes, and clear
//! messages for bad and infeasible input.

use std::path::PathBuf;
use std::process::Command;

fn toptrack() -> Command {
    Command::new(env!("CARGO_BIN_EXE_toptrack"))
}

fn anchors() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../shared/anchors/instances")
}

fn temp_dir(tag: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("toptrack-cli-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

#[test]
fn solve_json_has_the_interface_fields() {
    let out = toptrack()
        .args(["solve", "--json", "--scheme", "interpolation"])
        .arg(anchors().join("kin_n6_N100_s0.json"))
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["x"].as_array().unwrap().len(), 101);
    assert_eq!(v["u"].as_array().unwrap().len(), 100);
    assert_eq!(v["K"].as_array().unwrap().len(), 101);
    assert_eq!(v["K"][0].as_array().unwrap().len(), 2);
    assert!(v["duration"].as_f64().unwrap() > 0.0);
    assert!(v["max_constraint_ratio"].as_f64().unwrap() <= 1.0 + 1e-9);
    for phase in ["setup", "solve", "extract"] {
        assert!(v["timing_us"][phase].as_f64().unwrap() >= 0.0, "{phase}");
    }
}

#[test]
fn infeasible_start_fails_naming_the_stage() {
    let dir = temp_dir("infeasible");
    let text = std::fs::read_to_string(anchors().join("kin_n6_N100_s0.json")).unwrap();
    let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
    v["sd_start"] = serde_json::json!(50.0);
    let file = dir.join("fast_start.json");
    std::fs::write(&file, v.to_string()).unwrap();
    let out = toptrack().arg("solve").arg(&file).output().unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("infeasible") && err.contains("gridpoint 0"),
        "{err}"
    );
}

#[test]
fn bad_instance_files_are_explained() {
    let dir = temp_dir("bad");
    let cases = [
        (
            "not_json.json",
            "this is not json".to_string(),
            "not a toppra-anchor-instance/1",
        ),
        ("missing.json", String::new(), "cannot read"),
    ];
    for (name, body, expect) in cases {
        let file = dir.join(name);
        if !body.is_empty() {
            std::fs::write(&file, body).unwrap();
        }
        let out = toptrack().arg("solve").arg(&file).output().unwrap();
        assert!(!out.status.success());
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(expect), "{name}: {err}");
    }
    // A limit row with lower > 0.
    let text = std::fs::read_to_string(anchors().join("kin_n2_N500_s0.json")).unwrap();
    let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
    v["alim"][1] = serde_json::json!([0.5, 1.0]);
    let file = dir.join("bad_limits.json");
    std::fs::write(&file, v.to_string()).unwrap();
    let out = toptrack().arg("solve").arg(&file).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && err.contains("alim[1]"), "{err}");
}

#[test]
fn bench_json_reports_every_phase() {
    let out = toptrack()
        .args([
            "bench",
            "--json",
            "--repeats",
            "3",
            "--filter",
            "n6_N100_s1",
            "--instances",
        ])
        .arg(anchors())
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let list = v["instances"].as_array().unwrap();
    assert_eq!(list.len(), 2, "both schemes of one kin instance");
    for b in list {
        for key in ["setup_us", "solve_us", "extract_us", "sample_us"] {
            assert!(b[key]["median"].as_f64().unwrap() <= b[key]["max"].as_f64().unwrap());
        }
        assert_eq!(b["N"], 100);
        assert_eq!(b["dof"], 6);
    }
}
