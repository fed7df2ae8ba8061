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
