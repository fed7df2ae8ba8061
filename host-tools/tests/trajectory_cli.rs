//! The trajectory exports (`--trajectory FILE [--dt S]`, `--spline FILE.json`) of `solve`,
//! `plan` and `inspect`, through the binary: the formats as README documents them, samples
//! every `--dt` with the last one exactly at the end, CSV and JSON the same numbers, the spline
//! the same trajectory as the samples (evaluated at every sample time, with its derivative),
//! and `inspect` exporting a table's nominal profile as `plan` did when it wrote the table.

mod common;

use std::path::Path;

use common::{succeeds, succeeds_json, temp_dir, toptrack};
use serde_json::Value;

/// A column of numbers.
fn floats(v: &Value) -> Vec<f64> {
    v.as_array()
        .expect("array")
        .iter()
        .map(|x| x.as_f64().expect("number"))
        .collect()
}

/// Rows of numbers (one per sample).
fn rows(v: &Value) -> Vec<Vec<f64>> {
    v.as_array()
        .expect("array of rows")
        .iter()
        .map(floats)
        .collect()
}

fn read_json(file: &Path) -> Value {
    let text = std::fs::read_to_string(file).unwrap_or_else(|e| panic!("{}: {e}", file.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", file.display()))
}

/// The spline's value and first derivative of joint `j` at time `t`.
fn spline_at(spline: &Value, j: usize, t: f64) -> (f64, f64) {
    let bp = floats(&spline["breakpoints"]);
    let pieces = spline["coefficients"].as_array().unwrap();
    let k = bp
        .partition_point(|&b| b <= t)
        .saturating_sub(1)
        .min(pieces.len() - 1);
    let c = floats(&pieces[k][j]);
    let tau = t - bp[k];
    let (mut q, mut qd) = (0.0, 0.0);
    for ci in &c {
        qd = qd * tau + q;
        q = q * tau + ci;
    }
    (q, qd)
}

/// Checks one `--trajectory` JSON against the format and the report's duration and end.
fn check_samples(traj: &Value, dt: f64, duration: f64, dof: usize, names: &[String]) {
    let t = floats(&traj["t"]);
    assert_eq!(traj["dt"].as_f64(), Some(dt));
    assert_eq!(traj["duration"].as_f64(), Some(duration));
    assert_eq!(t[0], 0.0);
    assert_eq!(
        *t.last().unwrap(),
        duration,
        "the last sample is at the end"
    );
    for w in t.windows(2).take(t.len() - 2) {
        assert!((w[1] - w[0] - dt).abs() < 1e-9 * dt.max(duration), "{w:?}");
    }
    let last_step = t[t.len() - 1] - t[t.len() - 2];
    assert!(
        last_step > 0.0 && last_step <= dt * (1.0 + 1e-9),
        "{last_step}"
    );
    assert_eq!(
        traj["joint_names"]
            .as_array()
            .unwrap()
            .iter()
            .map(|n| n.as_str().unwrap().to_string())
            .collect::<Vec<_>>(),
        names
    );
    for key in ["s", "sd"] {
        assert_eq!(floats(&traj[key]).len(), t.len(), "{key}");
    }
    for key in ["q", "qd", "qdd", "tau"] {
        let r = rows(&traj[key]);
        assert_eq!(r.len(), t.len(), "{key}");
        assert!(r.iter().all(|row| row.len() == dof), "{key}: {dof} per row");
    }
    let s = floats(&traj["s"]);
    assert!(s.windows(2).all(|w| w[1] >= w[0]), "s does not go back");
}

/// The CSV holds the JSON's numbers under the documented header.
fn check_csv(csv: &str, traj: &Value, names: &[String]) {
    let mut lines = csv.lines();
    let mut header = vec!["t".to_string(), "s".into(), "sd".into()];
    for c in ["q", "qd", "qdd", "tau"] {
        header.extend(names.iter().map(|n| format!("{c}_{n}")));
    }
    assert_eq!(lines.next(), Some(header.join(",").as_str()));
    let t = floats(&traj["t"]);
    let (s, sd) = (floats(&traj["s"]), floats(&traj["sd"]));
    let [q, qd, qdd, tau] = ["q", "qd", "qdd", "tau"].map(|k| rows(&traj[k]));
    let mut count = 0;
    for (i, line) in lines.enumerate() {
        let got: Vec<f64> = line.split(',').map(|v| v.parse().unwrap()).collect();
        let mut want = vec![t[i], s[i], sd[i]];
        for r in [&q, &qd, &qdd, &tau] {
            want.extend(&r[i]);
        }
        assert_eq!(got, want, "line {}", i + 2);
        count += 1;
    }
    assert_eq!(count, t.len(), "one line per sample");
}

/// The spline is the sampled trajectory: q and q̇ at every sample time.
fn check_spline(spline: &Value, traj: &Value, duration: f64, dof: usize) {
    assert_eq!(spline["degree"].as_u64(), Some(6));
    assert_eq!(spline["duration"].as_f64(), Some(duration));
    let bp = floats(&spline["breakpoints"]);
    assert_eq!(bp[0], 0.0);
    assert_eq!(*bp.last().unwrap(), duration);
    assert!(bp.windows(2).all(|w| w[1] > w[0]), "breakpoints increase");
    let pieces = spline["coefficients"].as_array().unwrap();
    assert_eq!(pieces.len(), bp.len() - 1);
    assert!(pieces.iter().all(|p| p.as_array().unwrap().len() == dof));
    let t = floats(&traj["t"]);
    let (q, qd) = (rows(&traj["q"]), rows(&traj["qd"]));
    let mut worst = (0.0_f64, 0.0_f64);
    for (i, &ti) in t.iter().enumerate() {
        for j in 0..dof {
            let (sq, sqd) = spline_at(spline, j, ti);
            worst.0 = worst.0.max((sq - q[i][j]).abs());
            worst.1 = worst.1.max((sqd - qd[i][j]).abs());
        }
    }
    // Both evaluate the same polynomials in a different order (the stage quadratic composed
    // into the path cubic, or after it): rounding only.
    assert!(worst.0 < 1e-9, "spline q vs samples: {:e} rad", worst.0);
    assert!(worst.1 < 1e-7, "spline q̇ vs samples: {:e} rad/s", worst.1);
}

fn names_of(traj: &Value) -> Vec<String> {
    traj["joint_names"]
        .as_array()
        .unwrap()
        .iter()
        .map(|n| n.as_str().unwrap().to_string())
        .collect()
}

#[test]
fn solve_writes_the_documented_formats_and_the_spline_is_the_samples() {
    let dir = temp_dir("solve-exports");
    let (json, csv, spline) = (dir.join("t.json"), dir.join("t.csv"), dir.join("s.json"));
    let dt = 2e-3;
    let report = succeeds_json(
        toptrack()
            .args([
                "solve",
                "--N",
                "60",
                "--json",
                "--dt",
                "0.002",
                "--trajectory",
            ])
            .arg(&json)
            .arg("--spline")
            .arg(&spline),
    );
    let duration = report["duration"].as_f64().unwrap();
    let dof = report["dof"].as_u64().unwrap() as usize;
    let traj = read_json(&json);
    let names = names_of(&traj);
    // The built-in robot's URDF names (the Denso's: j1 … j5, flange), not the j0 … default.
    let default: Vec<String> = (0..dof).map(|j| format!("j{j}")).collect();
    assert_ne!(names, default, "joint names from the URDF");
    check_samples(&traj, dt, duration, dof, &names);
    let s_end = *floats(&report["s"]).last().unwrap();
    assert_eq!(*floats(&traj["s"]).last().unwrap(), s_end);
    check_spline(&read_json(&spline), &traj, duration, dof);
    // The same solve as CSV: the same numbers.
    succeeds(
        toptrack()
            .args(["solve", "--N", "60", "--dt", "0.002", "--trajectory"])
            .arg(&csv),
    );
    check_csv(&std::fs::read_to_string(&csv).unwrap(), &traj, &names);
}

#[test]
fn inspect_exports_the_nominal_profile_plan_wrote() {
    let dir = temp_dir("inspect-exports");
    let table = dir.join("t.topt");
    let (planned, planned_spline) = (dir.join("plan.json"), dir.join("plan_spline.json"));
    let (inspected, inspected_spline) = (dir.join("inspect.json"), dir.join("insp_spline.json"));
    let report = succeeds_json(
        toptrack()
            .args(["plan", "--N", "80", "--json", "--out"])
            .arg(&table)
            .arg("--trajectory")
            .arg(&planned)
            .arg("--spline")
            .arg(&planned_spline),
    );
    let duration = report["summary"]["duration_s"].as_f64().unwrap();
    succeeds(
        toptrack()
            .arg("inspect")
            .arg(&table)
            .arg("--trajectory")
            .arg(&inspected)
            .arg("--spline")
            .arg(&inspected_spline),
    );
    let (a, b) = (read_json(&planned), read_json(&inspected));
    let names = names_of(&a);
    let dof = names.len();
    check_samples(&b, 1e-3, duration, dof, &names);
    // The table stores the path and the profile as the planner's f64s: the same samples.
    for key in ["t", "s", "sd", "q", "qd", "qdd", "tau"] {
        assert_eq!(a[key], b[key], "{key}");
    }
    assert_eq!(read_json(&planned_spline), read_json(&inspected_spline));
    check_spline(&read_json(&inspected_spline), &b, duration, dof);
}
