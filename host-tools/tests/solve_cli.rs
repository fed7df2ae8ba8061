//! `toptrack solve` and `toptrack bench` as a user runs them: JSON shape, exit codes, and clear
//! messages for bad and infeasible input.

mod common;

use std::path::PathBuf;

use common::{fails, host, succeeds_json, temp_dir, toptrack};

fn anchors() -> PathBuf {
    host().join("../../shared/anchors/instances")
}

#[test]
fn solve_json_has_the_interface_fields() {
    let v = succeeds_json(
        toptrack()
            .args(["solve", "--json", "--scheme", "interpolation"])
            .arg(anchors().join("kin_n6_N100_s0.json")),
    );
    // N is the final grid's: the refinement for limits between gridpoints may add stages.
    let n = v["N"].as_u64().unwrap() as usize;
    assert!(n >= 100);
    assert_eq!(v["refinement"]["n_stages_given"], 100);
    assert_eq!(v["s"].as_array().unwrap().len(), n + 1);
    assert_eq!(v["x"].as_array().unwrap().len(), n + 1);
    assert_eq!(v["u"].as_array().unwrap().len(), n);
    assert_eq!(v["K"].as_array().unwrap().len(), n + 1);
    assert_eq!(v["K"][0].as_array().unwrap().len(), 2);
    assert!(v["duration"].as_f64().unwrap() > 0.0);
    assert!(v["max_constraint_ratio"].as_f64().unwrap() <= 1.0 + 1e-9);
    assert!(v["max_constraint_ratio_continuous"].as_f64().unwrap() <= 1.0 + 1e-6);
    assert_eq!(v["limits"], "continuous");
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
    let err = fails(toptrack().arg("solve").arg(&file));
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
        let err = fails(toptrack().arg("solve").arg(&file));
        assert!(err.contains(expect), "{name}: {err}");
    }
    // A limit row with lower > 0.
    let text = std::fs::read_to_string(anchors().join("kin_n2_N500_s0.json")).unwrap();
    let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
    v["alim"][1] = serde_json::json!([0.5, 1.0]);
    let file = dir.join("bad_limits.json");
    std::fs::write(&file, v.to_string()).unwrap();
    let err = fails(toptrack().arg("solve").arg(&file));
    assert!(err.contains("alim[1]"), "{err}");
}

#[test]
fn bench_json_reports_every_phase() {
    let v = succeeds_json(
        toptrack()
            .args([
                "bench",
                "--json",
                "--repeats",
                "3",
                "--filter",
                "n6_N100_s1",
                "--instances",
            ])
            .arg(anchors()),
    );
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

#[test]
fn grasp_json_reports_the_exact_polytope_and_the_approximation() {
    let v = succeeds_json(
        toptrack()
            .args([
                "grasp",
                "--json",
                "--grasp-vertices",
                "30",
                "--samples",
                "1000",
            ])
            .arg(host().join("grasps/thesis_notebook.toml")),
    );
    assert_eq!(v["facets"], 570);
    assert_eq!(v["candidates"], 15_625);
    let vertices = v["vertices"].as_u64().unwrap();
    assert!((1_250..=1_400).contains(&vertices), "{vertices}");
    assert!(v["build_ms"].as_f64().unwrap() > 0.0);
    let a = &v["approximation"];
    assert_eq!(a["budget"], 30);
    assert!(a["vertices"].as_u64().unwrap() <= 30);
    assert!(a["facets"].as_u64().unwrap() > 0);
    let fraction = a["volume_fraction"].as_f64().unwrap();
    assert!(fraction > 0.0 && fraction < 1.0, "{fraction}");
    assert!(a["covered"].as_u64().unwrap() <= a["guiding_samples"].as_u64().unwrap());
}
