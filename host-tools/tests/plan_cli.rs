//! `toptrack plan` and `toptrack inspect` as a user runs them: the default thesis scenario,
//! inspect printing the same figures plan printed (text and JSON), plots, infeasible plans
//! exiting non-zero without touching --out, and a table refused by another robot.

use std::path::PathBuf;
use std::process::{Command, Output};

fn toptrack() -> Command {
    Command::new(env!("CARGO_BIN_EXE_toptrack"))
}

fn host() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn temp_dir(tag: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("toptrack-plan-cli-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn ok(out: &Output) -> String {
    assert!(
        out.status.success(),
        "stdout:\n{}\nstderr:\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout.clone()).unwrap()
}

#[test]
fn inspect_prints_the_figures_plan_printed() {
    let dir = temp_dir("same");
    for (robot, path) in [
        (None, None),
        (Some("ur5e.urdf"), Some("ur5e_pick_place.toml")),
        (Some("panda.urdf"), Some("panda_reach.toml")),
    ] {
        let table = dir.join(format!("{}.topt", robot.unwrap_or("default")));
        let mut cmd = toptrack();
        cmd.arg("plan").arg("--out").arg(&table);
        if let (Some(r), Some(p)) = (robot, path) {
            cmd.arg("--robot").arg(host().join("models").join(r));
            cmd.arg("--path").arg(host().join("paths").join(p));
        }
        let planned = ok(&cmd.output().unwrap());
        let inspected = ok(&toptrack().arg("inspect").arg(&table).output().unwrap());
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
        let mut cmd = toptrack();
        cmd.args(["plan", "--json", "--out"]).arg(&json_table);
        if let (Some(r), Some(p)) = (robot, path) {
            cmd.arg("--robot").arg(host().join("models").join(r));
            cmd.arg("--path").arg(host().join("paths").join(p));
        }
        let plan_json: serde_json::Value =
            serde_json::from_str(&ok(&cmd.output().unwrap())).unwrap();
        let inspect_json: serde_json::Value = serde_json::from_str(&ok(&toptrack()
            .args(["inspect", "--json"])
            .arg(&json_table)
            .output()
            .unwrap()))
        .unwrap();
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

#[test]
fn default_plan_is_the_thesis_scenario() {
    let dir = temp_dir("thesis");
    let table = dir.join("t.topt");
    let out = ok(&toptrack()
        .args(["plan", "--json", "--out"])
        .arg(&table)
        .output()
        .unwrap());
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    let s = &v["summary"];
    assert_eq!(s["dof"], 6);
    assert_eq!(s["N"], 100);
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
    ok(&toptrack()
        .args(["plan", "--out"])
        .arg(&table)
        .output()
        .unwrap());
    let files = ["phase.svg", "torques.svg", "phase.png", "torques.png"].map(|f| dir.join(f));
    ok(&toptrack()
        .arg("inspect")
        .arg(&table)
        .arg("--plot")
        .arg(&files[0])
        .arg("--torque-plot")
        .arg(&files[1])
        .output()
        .unwrap());
    ok(&toptrack()
        .arg("inspect")
        .arg(&table)
        .arg("--plot")
        .arg(&files[2])
        .arg("--torque-plot")
        .arg(&files[3])
        .output()
        .unwrap());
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
        let out = toptrack()
            .arg("plan")
            .args(args)
            .arg("--out")
            .arg(&table)
            .output()
            .unwrap();
        assert!(!out.status.success(), "{args:?} succeeded");
        let err = String::from_utf8_lossy(&out.stderr);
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
    let out = toptrack()
        .args(["plan", "--out"])
        .arg(dir.join("no/such/dir/t.topt"))
        .output()
        .unwrap();
    assert!(!out.status.success());
}

#[test]
fn inspect_refuses_a_mismatched_robot_and_a_corrupted_file() {
    let dir = temp_dir("mismatch");
    let table = dir.join("t.topt");
    ok(&toptrack()
        .args(["plan", "--out"])
        .arg(&table)
        .output()
        .unwrap());
    let out = toptrack()
        .arg("inspect")
        .arg(&table)
        .arg("--robot")
        .arg(host().join("models/ur5e.urdf"))
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("planned for robot hash") && err.contains("re-plan"),
        "{err}"
    );

    let mut bytes = std::fs::read(&table).unwrap();
    bytes[1000] ^= 4;
    std::fs::write(&table, &bytes).unwrap();
    let out = toptrack().arg("inspect").arg(&table).output().unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("not a valid table"), "{err}");
}
