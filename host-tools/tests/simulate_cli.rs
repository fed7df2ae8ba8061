//! `toptrack simulate` as a user runs it: the JSON shape of issue 4, plots in both formats,
//! the default files found from the repository root, and clear errors.

use std::path::PathBuf;
use std::process::Command;

fn toptrack() -> Command {
    Command::new(env!("CARGO_BIN_EXE_toptrack"))
}

fn repo_root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

#[test]
fn thesis_scenario_json_has_the_interface_fields_and_plots_render() {
    let dir = std::env::temp_dir().join(format!("toptrack-sim-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let svg = dir.join("sim.svg");
    let png = dir.join("sim.png");
    for plot in [&svg, &png] {
        let out = toptrack()
            .current_dir(repo_root())
            .args(["simulate", "--scenario", "thesis-ch6", "--json", "--plot"])
            .arg(plot)
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        assert!(v["topp_duration_s"].as_f64().unwrap() > 1.0);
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
    let out = toptrack()
        .current_dir(repo_root())
        .args([
            "simulate",
            "--controller",
            "tt",
            "--initial-error",
            "0.01,0,0,0,0,-0.01",
        ])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("tt ") && !text.contains("topt "), "{text}");
}

#[test]
fn bad_input_is_explained() {
    let out = toptrack()
        .current_dir(repo_root())
        .args(["simulate", "--initial-error", "0.1,0.2"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("--initial-error needs 6 values"), "{err}");
    let out = toptrack()
        .args(["simulate", "--plot", "x.pdf", "--controller", "tt"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains(".svg or .png"));
}
