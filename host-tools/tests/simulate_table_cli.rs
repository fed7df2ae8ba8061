//! `toptrack plan` then `toptrack simulate --table` as a user runs them: the same report as
//! `simulate --scenario thesis-ch6`, the gravity taken from the table, and
//! the options that the table fixes refused.

mod common;

use std::process::Command;

use common::{fails, repo_root, succeeds, temp_dir};

/// `toptrack <args>` run from the repository root.
fn toptrack(args: &[&str]) -> Command {
    let mut cmd = common::toptrack();
    cmd.current_dir(repo_root()).args(args);
    cmd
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
    let dir = temp_dir("thesis");
    let table = dir.join("thesis.topt");
    let table = table
        .to_str()
        .unwrap_or_else(|| panic!("temp path not UTF-8"));
    // The thesis's experiment plans at the gridpoints only (`simulate --scenario thesis-ch6`'s
    // default), so the table must too for the two to agree.
    succeeds(&mut toptrack(&[
        "plan",
        "--limits",
        "gridpoints",
        "--out",
        table,
    ]));

    let planned = succeeds(&mut toptrack(&[
        "simulate",
        "--scenario",
        "thesis-ch6",
        "--json",
    ]));
    let tabled = succeeds(&mut toptrack(&[
        "simulate",
        "--scenario",
        "thesis-ch6",
        "--table",
        table,
        "--json",
    ]));
    assert_eq!(without_timing(&tabled), without_timing(&planned));

    // No scenario (default gravity 9.81): the table's own gravity is used.
    let text = succeeds(&mut toptrack(&[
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

    let err = fails(&mut toptrack(&["simulate", "--table", table, "--R", "1"]));
    assert!(err.contains("--R cannot be used with --table"), "{err}");
}
