//! `toptrack plan` and `toptrack inspect` as a user runs them: the default thesis scenario,
//! inspect printing the same figures plan printed (text and JSON), plots, infeasible plans
//! exiting non-zero without touching --out, and a table refused by another robot.

mod common;

use std::path::Path;
use std::process::Command;

use common::{fails, host, succeeds, succeeds_json, temp_dir, toptrack};

/// `toptrack plan <flags> --out <table>`, for the shipped robot and path files `models` when
/// given (the default thesis scenario otherwise).
fn plan(flags: &[&str], table: &Path, models: Option<(&str, &str)>) -> Command {
    let mut cmd = toptrack();
    cmd.arg("plan").args(flags).arg("--out").arg(table);
    if let Some((robot, path)) = models {
        cmd.arg("--robot").arg(host().join("models").join(robot));
        cmd.arg("--path").arg(host().join("paths").join(path));
    }
    cmd
}

#[test]
fn inspect_prints_the_figures_plan_printed() {
    let dir = temp_dir("same");
    for models in [
        None,
        Some(("ur5e.urdf", "ur5e_pick_place.toml")),
        Some(("panda.urdf", "panda_reach.toml")),
    ] {
        let table = dir.join(format!("{}.topt", models.map_or("default", |m| m.0)));
        let planned = succeeds(&mut plan(&[], &table, models));
        let inspected = succeeds(toptrack().arg("inspect").arg(&table));
        // inspect = the summary block plan printed, then the model it matched.
        let (summary, rest) = inspected.split_once("robot model: ").unwrap();
        assert!(rest.starts_with("shipped "), "{rest}");
        assert!(
            planned.starts_with(summary),
            "plan:\n{planned}\ninspect:\n{inspected}"
        );
        assert!(summary.contains("duration") && summary.contains("limits active"));
        assert!(summary.contains("joint 0: torque max"), "{summary}");
        assert!(planned.contains("wrote "));

        // JSON: plan's summary object is inspect's object.
        let json_table = dir.join("json.topt");
        let plan_json = succeeds_json(&mut plan(&["--json"], &json_table, models));
        let inspect_json = succeeds_json(toptrack().args(["inspect", "--json"]).arg(&json_table));
        assert_eq!(plan_json["summary"], inspect_json);
        for key in [
            "format_version",
            "dof",
            "N",
            "duration_s",
            "robot_hash",
            "inputs_hash",
            "scheme",
            "R",
        ] {
            assert!(
                !inspect_json[key].is_null(),
                "{key} missing: {inspect_json}"
            );
        }
        assert_eq!(inspect_json["robot_hash"].as_str().unwrap().len(), 64);
    }
}

/// R from what the user knows (issue 17 item 3): `--error-radius` and `--payload-kg` derive R
/// per torque row; the table records what R covers and inspect prints it (text and JSON); a
/// larger payload derives larger radii on every joint that carries it; a bare --R records
/// none.
#[test]
fn a_derived_radius_is_recorded_and_inspect_says_what_it_covers() {
    let dir = temp_dir("coverage");
    let table = dir.join("covered.topt");
    let planned = succeeds(&mut plan(
        &["--error-radius", "0.001", "--payload-kg", "1"],
        &table,
        None,
    ));
    assert!(planned.contains("R covers"), "{planned}");
    let text = succeeds(toptrack().arg("inspect").arg(&table));
    assert!(
        text.contains("R per torque row") && text.contains("(derived)"),
        "{text}"
    );
    assert!(
        text.contains("‖e‖ ≤ 0.001 rad") && text.contains("payload at the flange ≤ 1 kg"),
        "{text}"
    );
    let v = succeeds_json(toptrack().args(["inspect", "--json"]).arg(&table));
    let cov = &v["coverage"];
    assert_eq!(
        (cov["error_radius_rad"].as_f64(), cov["payload_kg"].as_f64()),
        (Some(0.001), Some(1.0)),
        "{v}"
    );
    assert_eq!(cov["base_radius"].as_f64(), Some(0.5), "{v}");
    assert!((cov["error_rate_radius_rad_s"].as_f64().unwrap() - 0.03).abs() < 1e-12);
    let radii = |v: &serde_json::Value| -> Vec<f64> {
        v["R_per_row"]
            .as_array()
            .unwrap()
            .iter()
            .map(|r| r.as_f64().unwrap())
            .collect()
    };
    let one = radii(&v);
    assert_eq!(one.len(), 6);
    assert_eq!(cov["row_bounds"].as_array().unwrap().len(), 6);
    assert!(
        one.iter().all(|r| *r > 0.5),
        "above the base radius: {one:?}"
    );

    let heavier = dir.join("heavier.topt");
    succeeds(&mut plan(
        &["--error-radius", "0.001", "--payload-kg", "2"],
        &heavier,
        None,
    ));
    let two = radii(&succeeds_json(
        toptrack().args(["inspect", "--json"]).arg(&heavier),
    ));
    // (A point mass on the last joint's axis puts no torque on that joint.)
    for (j, (a, b)) in one.iter().zip(&two).enumerate() {
        assert!(b >= a, "joint {j}: 2 kg derives {b}, 1 kg {a}");
        assert!(
            j == 5 || b > a,
            "joint {j} carries the payload: {b} against {a}"
        );
    }

    let bare = dir.join("bare.topt");
    succeeds(&mut plan(&["--R", "0.7"], &bare, None));
    let v = succeeds_json(toptrack().args(["inspect", "--json"]).arg(&bare));
    assert!(v["coverage"].is_null(), "{v}");
    assert_eq!(radii(&v), vec![0.7; 6]);
    let text = succeeds(toptrack().arg("inspect").arg(&bare));
    assert!(text.contains("R                   0.7 (given"), "{text}");
}

#[test]
fn default_plan_is_the_thesis_scenario() {
    let dir = temp_dir("thesis");
    let table = dir.join("t.topt");
    let v = succeeds_json(&mut plan(&["--json"], &table, None));
    let s = &v["summary"];
    assert_eq!(s["dof"], 6);
    // 100 stages given, refined where a torque limit would be exceeded between gridpoints.
    let r = &v["refinement"];
    assert_eq!(r["n_stages_given"], 100);
    assert_eq!(s["N"], r["n_stages"]);
    assert!(r["max_ratio"].as_f64().unwrap() <= 1.0 + 1e-6, "{r}");
    assert_eq!(s["R"], 0.5);
    assert_eq!(s["scheme"], "interpolation");
    assert_eq!(s["kp"][0], 900.0);
    assert_eq!(s["kd"][0], 60.0);
    let tau: Vec<f64> = s["torque_limits"]
        .as_array()
        .unwrap()
        .iter()
        .map(|l| l[1].as_f64().unwrap())
        .collect();
    assert_eq!(tau, [120.0, 280.0, 280.0, 120.0, 80.0, 80.0]);
    assert!(
        s["velocity_limits"]
            .as_array()
            .unwrap()
            .iter()
            .all(|l| l.is_null())
    );
    let d = s["duration_s"].as_f64().unwrap();
    assert!(d > 0.9 && d < 1.1, "{d}");
}

#[test]
fn inspect_plots_svg_and_png() {
    let dir = temp_dir("plots");
    let table = dir.join("t.topt");
    succeeds(&mut plan(&[], &table, None));
    let files = ["phase.svg", "torques.svg", "phase.png", "torques.png"].map(|f| dir.join(f));
    for [phase, torques] in [[&files[0], &files[1]], [&files[2], &files[3]]] {
        succeeds(
            toptrack()
                .arg("inspect")
                .arg(&table)
                .arg("--plot")
                .arg(phase)
                .arg("--torque-plot")
                .arg(torques),
        );
    }
    for f in &files {
        let bytes = std::fs::read(f).unwrap();
        assert!(
            bytes.len() > 1000,
            "{} is {} bytes",
            f.display(),
            bytes.len()
        );
    }
    assert!(
        std::fs::read_to_string(&files[0])
            .unwrap()
            .starts_with("<svg")
    );
    assert_eq!(&std::fs::read(&files[2]).unwrap()[1..4], b"PNG");
}

#[test]
fn infeasible_plans_exit_nonzero_and_leave_out_untouched() {
    let dir = temp_dir("infeasible");
    let table = dir.join("keep.topt");
    std::fs::write(&table, b"an existing file").unwrap();
    for args in [&["--tau-scale", "0.05"][..], &["--R", "200"][..]] {
        let err = fails(&mut plan(args, &table, None));
        assert!(err.contains("infeasible"), "{err}");
        assert!(
            err.contains("s = ") && err.contains("K_") && err.contains("joint"),
            "{err}"
        );
        assert!(err.contains("To fix"), "{err}");
        assert_eq!(std::fs::read(&table).unwrap(), b"an existing file");
    }
    // No temporary files left behind either.
    assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 1);
    // A missing output directory: an error, nothing written.
    fails(&mut plan(&[], &dir.join("no/such/dir/t.topt"), None));
}

#[test]
fn inspect_refuses_a_mismatched_robot_and_a_corrupted_file() {
    let dir = temp_dir("mismatch");
    let table = dir.join("t.topt");
    succeeds(&mut plan(&[], &table, None));
    let err = fails(
        toptrack()
            .arg("inspect")
            .arg(&table)
            .arg("--robot")
            .arg(host().join("models/ur5e.urdf")),
    );
    assert!(
        err.contains("planned for robot hash") && err.contains("re-plan"),
        "{err}"
    );

    let mut bytes = std::fs::read(&table).unwrap();
    bytes[1000] ^= 4;
    std::fs::write(&table, &bytes).unwrap();
    let err = fails(toptrack().arg("inspect").arg(&table));
    assert!(err.contains("not a valid table"), "{err}");
}
