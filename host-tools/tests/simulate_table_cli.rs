//! `toptrack plan` then `toptrack simulate --table` as a user runs them: the same report as
//! `simulate --scenario thesis-ch6`, the gravity found from the table without `--gravity`, and
//! the options that the table fixes refused.

use std::path::PathBuf;
use std::process::{Command, Output};

fn toptrack(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_toptrack"))
        .current_dir(PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(".."))
        .args(args)
        .output()
        .unwrap_or_else(|e| panic!("{e}"))
}

fn ok(out: &Output) -> String {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// The report without the wall-clock tick times (the only figures that differ run to run).
fn without_timing(json: &str) -> serde_json::Value {
    let mut v: serde_json::Value = serde_json::from_str(json).unwrap_or_else(|e| panic!("{e}"));
    for c in v["controllers"]
        .as_object_mut()
        .into_iter()
        .flat_map(|m| m.values_mut())
    {
        c.as_object_mut().map(|c| c.remove("tick_us"));
    }
    v
}

#[test]
fn plan_then_simulate_table_reports_the_thesis_scenario() {
    let dir = std::env::temp_dir().join(format!("toptrack-sim-table-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap_or_else(|e| panic!("{e}"));
    let table = dir.join("thesis.topt");
    let table = table
        .to_str()
        .unwrap_or_else(|| panic!("temp path not UTF-8"));
    ok(&toptrack(&["plan", "--out", table]));

    let planned = ok(&toptrack(&[
        "simulate",
        "--scenario",
        "thesis-ch6",
        "--json",
    ]));
    let tabled = ok(&toptrack(&[
        "simulate",
        "--scenario",
        "thesis-ch6",
        "--table",
        table,
        "--json",
    ]));
    assert_eq!(without_timing(&tabled), without_timing(&planned));

    // No scenario (default gravity 9.81): the table's model hash picks the thesis gravity.
    let text = ok(&toptrack(&[
        "simulate",
        "--table",
        table,
        "--controller",
        "topt",
    ]));
    assert!(
        text.contains("(100 stages, R = 0.5)") && text.contains("topt "),
        "{text}"
    );

    let out = toptrack(&["simulate", "--table", table, "--R", "1"]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("--R cannot be used with --table"), "{err}");
}
