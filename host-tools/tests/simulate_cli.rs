//! `toptrack simulate` as a user runs it: the JSON shape of issue 4, plots in both formats,
//! the default files found from the repository root, and clear errors.

mod common;

use common::{fails, repo_root, succeeds, succeeds_json, temp_dir, toptrack};

#[test]
fn thesis_scenario_json_has_the_interface_fields_and_plots_render() {
    let dir = temp_dir("plots");
    let svg = dir.join("sim.svg");
    let png = dir.join("sim.png");
    for plot in [&svg, &png] {
        let v = succeeds_json(
            toptrack()
                .current_dir(repo_root())
                .args(["simulate", "--scenario", "thesis-ch6", "--json", "--plot"])
                .arg(plot),
        );
        assert!(v["topp_duration_s"].as_f64().unwrap() > 1.0);
        assert_eq!(
            v["observer_gain_per_s"].as_f64(),
            Some(50.0),
            "on by default"
        );
        assert_eq!(v["R"].as_f64(), Some(0.5), "the thesis's R");
        assert!(v["covered_error_radius_rad"].is_null(), "a bare R: {v}");
        for key in ["topt", "os", "tt"] {
            let c = &v["controllers"][key];
            for field in [
                "duration_s",
                "max_error_rad",
                "final_error_rad",
                "max_torque_ratio",
            ] {
                assert!(c[field].as_f64().is_some(), "{key}.{field}");
            }
            for field in ["infeasible_ticks", "clamped_ticks"] {
                assert!(c[field].as_u64().is_some(), "{key}.{field}");
            }
            for p in ["p50", "p99", "max"] {
                assert!(
                    c["tick_us"][p].as_f64().unwrap() >= 0.0,
                    "{key}.tick_us.{p}"
                );
            }
        }
        assert!(
            std::fs::metadata(plot).unwrap().len() > 10_000,
            "{}",
            plot.display()
        );
    }
    let text = std::fs::read_to_string(&svg).unwrap();
    assert!(
        text.contains("<text") && text.contains("TOPT"),
        "SVG has no labels"
    );
}

/// R derived for a payload (issue 17 item 3): the report names the largest radius and what
/// error it covers (0 rad: the payload only), and TOPT keeps the torque limits with it.
#[test]
fn a_derived_radius_is_reported() {
    let v = succeeds_json(toptrack().args([
        "simulate",
        "--scenario",
        "thesis-ch6",
        "--controller",
        "topt",
        "--payload-kg",
        "1",
        "--plant-payload-kg",
        "1",
        "--json",
    ]));
    assert!(v["R"].as_f64().unwrap() > 0.5, "{v}");
    assert_eq!(v["covered_error_radius_rad"].as_f64(), Some(0.0), "{v}");
    assert_eq!(v["controllers"]["topt"]["clamped_ticks"], 0, "{v}");
}

#[test]
fn one_controller_and_a_table_without_json() {
    let text = succeeds(toptrack().current_dir(repo_root()).args([
        "simulate",
        "--controller",
        "tt",
        "--initial-error",
        "0.01,0,0,0,0,-0.01",
    ]));
    assert!(text.contains("tt ") && !text.contains("topt "), "{text}");
}

#[test]
fn bad_input_is_explained() {
    let err =
        fails(
            toptrack()
                .current_dir(repo_root())
                .args(["simulate", "--initial-error", "0.1,0.2"]),
        );
    assert!(
        err.contains("--initial-error: 2 values given, the robot has 6 joints"),
        "{err}"
    );
    let err = fails(toptrack().args(["simulate", "--plot", "x.pdf", "--controller", "tt"]));
    assert!(err.contains(".svg or .png"), "{err}");
}

/// Supervision as a user meets it (issue 17 item 4), with the runner's exit codes: a run that
/// loses the path is stopped, reported with its reason in the JSON and exits 3 when the stop
/// holds (2 kg unmodelled), 4 when the arm cannot carry the payload and the stop loses the path
/// too (5 kg: the safe state); a start away from p(0) is refused with exit 2 before anything
/// runs.
#[test]
fn a_lost_path_stops_with_exit_3_or_4_and_a_far_start_is_refused_with_exit_2() {
    for (kg, code, safe_state, how) in [
        ("2", 3, false, "then hold"),
        ("5", 4, true, "then the safe state"),
    ] {
        let out = toptrack()
            .current_dir(repo_root())
            .args([
                "simulate",
                "--scenario",
                "thesis-ch6",
                "--controller",
                "topt",
                "--plant-payload-kg",
                kg,
                "--json",
            ])
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(code), "{kg} kg: {out:?}");
        let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        let c = &v["controllers"]["topt"];
        assert_eq!(c["stopped"], true, "{c}");
        assert_eq!(c["done"], false, "{c}");
        assert_eq!(c["safe_state"], safe_state, "{c}");
        assert_eq!(c["stop_kind"], "following_error", "{c}");
        let why = c["stop_reason"].as_str().unwrap();
        assert!(why.contains("following error"), "{why}");
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(
            stderr.contains("stopped by supervision") && stderr.contains(how),
            "{kg} kg: {stderr}"
        );
    }

    let out = toptrack()
        .current_dir(repo_root())
        .args(["simulate", "--initial-error=0.5,0,0,0,0,0", "--json"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2), "{out:?}");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("refusing to start")
            && stderr.contains("joint 0 is 0.5000 rad off")
            && stderr.contains("move it to p(s_0) first"),
        "{stderr}"
    );
    assert!(
        out.stdout.is_empty(),
        "nothing reported for a run that never ran"
    );
    // Out-of-range settings name the option and the range.
    for (option, value, range) in [
        ("--following-error", "0", "(0, 100]"),
        ("--start-tolerance", "1e9", "(0, 100]"),
        ("--max-fallback-ticks", "0", "1..=10000"),
    ] {
        let err = fails(toptrack().args(["simulate", option, value]));
        assert!(err.contains(option) && err.contains(range), "{err}");
    }
}
