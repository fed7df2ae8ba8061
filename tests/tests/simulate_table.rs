//! `toptrack simulate --table`: the closed loop driven by a table from `toptrack plan` is the
//! one planned from the URDF and the path file (bit for bit on the thesis scenario), and a
//! table that is not for the robot, or not a valid table, is refused with a message that says
//! why.

use std::path::PathBuf;

use toptrack_core::topp::Interval;
use toptrack_tests::tolerances::{
    SIM_TABLE_VS_PLANNED_ABS, TOPT_DURATION_REL, TOPT_MAX_ERROR_RAD, TOPT_THESIS_DURATION_S,
};
use toptrack_tools::pathfile::PathFile;
use toptrack_tools::plan::{DEFAULT_GRAVITY, PlanOptions, plan_chain};
use toptrack_tools::problem::LimitsAt;
use toptrack_tools::simulate::{
    Controller, SimConfig, SimOutcome, SimulateArgs, TableSource, check_table_args, shipped_file,
    simulate,
};
use toptrack_tools::table_io::{hex, write_atomic};
use toptrack_tools::urdf;

fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("toptrack-sim-table-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap_or_else(|e| panic!("{e}"));
    dir.join(name)
}

/// `toptrack plan` for `robot` (a shipped URDF) along `path` (a shipped path file) with
/// `opts`, written to the temporary file `name`.
fn planned_table(robot: &str, path: &str, opts: &PlanOptions, name: &str) -> PathBuf {
    let chain = urdf::load_file(&shipped_file(&format!("models/{robot}")))
        .unwrap_or_else(|e| panic!("{e}"));
    let path =
        PathFile::load(&shipped_file(&format!("paths/{path}"))).unwrap_or_else(|e| panic!("{e:#}"));
    let plan = plan_chain(&chain, robot, &path, opts).unwrap_or_else(|e| panic!("{e:#}"));
    let file = tmp(name);
    write_atomic(&file, &plan.bytes).unwrap_or_else(|e| panic!("{e:#}"));
    file
}

/// `toptrack plan` with no options: the thesis scenario on the Denso VS-060.
fn thesis_table(name: &str) -> PathBuf {
    planned_table(
        "denso_vs060.urdf",
        "thesis_ch6.toml",
        &PlanOptions::thesis(),
        name,
    )
}

/// `toptrack plan --limits gridpoints`: the thesis scenario planned as the thesis planned it,
/// what `simulate --scenario thesis-ch6` plans.
fn thesis_table_at_gridpoints(name: &str) -> PathBuf {
    let opts = PlanOptions {
        limits: LimitsAt::Gridpoints,
        ..PlanOptions::thesis()
    };
    planned_table("denso_vs060.urdf", "thesis_ch6.toml", &opts, name)
}

/// What `toptrack plan --robot <urdf> --path <file>` uses: g = 9.81, the URDF's limits.
fn plan_defaults() -> PlanOptions {
    PlanOptions {
        gravity: DEFAULT_GRAVITY,
        tau_max: None,
        no_velocity_limits: false,
        ..PlanOptions::thesis()
    }
}

fn with_table(mut cfg: SimConfig, file: PathBuf) -> SimConfig {
    cfg.table = Some(TableSource { file });
    cfg
}

fn run(cfg: &SimConfig) -> SimOutcome {
    simulate(cfg).unwrap_or_else(|e| panic!("{e:#}"))
}

fn refusal(cfg: &SimConfig) -> String {
    match simulate(cfg) {
        Ok(out) => panic!("accepted: {:?}", out.report),
        Err(e) => format!("{e:#}"),
    }
}

fn bits(v: &[f64]) -> Vec<u64> {
    v.iter().map(|x| x.to_bits()).collect()
}

fn set_bits(v: &[Interval]) -> Vec<u64> {
    v.iter()
        .flat_map(|k| [k.lo.to_bits(), k.hi.to_bits()])
        .collect()
}

/// `toptrack plan --limits gridpoints` then `simulate --scenario thesis-ch6 --table` against
/// `simulate --scenario thesis-ch6`, and `toptrack plan` (limits in continuous time) against
/// `simulate --scenario thesis-ch6 --limits continuous`: plan and simulate build the same grid,
/// sets and profile to the bit, so all three controllers report the same figures.
#[test]
fn thesis_table_drives_the_same_closed_loop_as_planning() {
    let continuous = SimConfig {
        limits: LimitsAt::Continuous,
        ..SimConfig::thesis_ch6()
    };
    for (cfg, table) in [
        (
            SimConfig::thesis_ch6(),
            thesis_table_at_gridpoints("thesis-gridpoints.topt"),
        ),
        (continuous, thesis_table("thesis.topt")),
    ] {
        same_closed_loop(&cfg, table);
    }
}

fn same_closed_loop(cfg: &SimConfig, table: PathBuf) {
    let planned = run(cfg);
    let tabled = run(&with_table(cfg.clone(), table));
    assert_eq!(bits(&tabled.grid), bits(&planned.grid));
    assert_eq!(bits(&tabled.x_nominal), bits(&planned.x_nominal));
    assert_eq!(bits(&tabled.u_nominal), bits(&planned.u_nominal));
    assert_eq!(set_bits(&tabled.k_nominal), set_bits(&planned.k_nominal));
    assert_eq!(set_bits(&tabled.k_robust), set_bits(&planned.k_robust));
    assert_eq!(tabled.radius, planned.radius);
    let close = |a: f64, b: f64| (a - b).abs() <= SIM_TABLE_VS_PLANNED_ABS;
    let (a, b) = (&tabled.report, &planned.report);
    assert!(
        close(a.topp_duration_s, b.topp_duration_s),
        "{a:?} vs {b:?}"
    );
    for key in ["topt", "os", "tt"] {
        let (t, p) = (&a.controllers[key], &b.controllers[key]);
        let tag = format!("{key}: table {t:?} vs planned {p:?}");
        assert!(close(t.duration_s, p.duration_s), "{tag}");
        assert!(close(t.max_error_rad, p.max_error_rad), "{tag}");
        assert!(close(t.final_error_rad, p.final_error_rad), "{tag}");
        assert!(close(t.max_torque_ratio, p.max_torque_ratio), "{tag}");
        assert_eq!(t.clamped_ticks, p.clamped_ticks, "{tag}");
        assert_eq!(t.infeasible_ticks, p.infeasible_ticks, "{tag}");
        assert_eq!(
            (t.done, t.in_terminal_set),
            (p.done, p.in_terminal_set),
            "{tag}"
        );
    }
    // And that report is Table 6.1's TOPT row.
    let topt = &a.controllers["topt"];
    assert!(topt.max_error_rad <= TOPT_MAX_ERROR_RAD, "{topt:?}");
    let rel = (topt.duration_s - TOPT_THESIS_DURATION_S).abs() / TOPT_THESIS_DURATION_S;
    assert!(rel <= TOPT_DURATION_REL, "{topt:?}");
    assert_eq!(topt.clamped_ticks, 0, "{topt:?}");
}

/// The robot model is built under the gravity the table records, whatever the scenario's:
/// a thesis table (g = 9.7979…) runs from a configuration whose own gravity is 9.81.
#[test]
fn the_table_brings_its_gravity() {
    let table = thesis_table("gravity.topt");
    let mut cfg = SimConfig::thesis_ch6();
    cfg.gravity = DEFAULT_GRAVITY;
    cfg.controllers = vec![Controller::Topt];
    let out = run(&with_table(cfg, table));
    let topt = &out.report.controllers["topt"];
    assert_eq!(topt.clamped_ticks, 0, "{topt:?}");
    assert!(topt.max_error_rad <= TOPT_MAX_ERROR_RAD, "{topt:?}");
}

/// A table planned for the UR5e refuses to drive the Denso VS-060 (the same joint count, so
/// only the model hash tells them apart), naming both hashes; with `--robot ur5e.urdf` it
/// runs. A 7-joint Panda table is refused for its joint count.
#[test]
fn a_table_for_another_robot_is_refused_naming_both_hashes() {
    let ur5e = planned_table(
        "ur5e.urdf",
        "ur5e_pick_place.toml",
        &plan_defaults(),
        "ur5e.topt",
    );
    let ur5e_hash = {
        let chain =
            urdf::load_file(&shipped_file("models/ur5e.urdf")).unwrap_or_else(|e| panic!("{e}"));
        toptrack_tools::plan::chain_model_hash(&chain, [0.0, 0.0, -DEFAULT_GRAVITY])
            .unwrap_or_else(|e| panic!("{e:#}"))
    };
    let denso_hash = {
        let chain =
            urdf::load_file(&SimConfig::thesis_ch6().robot).unwrap_or_else(|e| panic!("{e}"));
        // Under the UR5e table's gravity, as the refusal builds it.
        toptrack_tools::plan::chain_model_hash(&chain, [0.0, 0.0, -DEFAULT_GRAVITY])
            .unwrap_or_else(|e| panic!("{e:#}"))
    };
    let cfg = with_table(SimConfig::thesis_ch6(), ur5e.clone());
    let err = refusal(&cfg);
    for needle in [
        "was planned for robot hash",
        &hex(&ur5e_hash),
        &hex(&denso_hash),
        "denso_vs060.urdf",
        "re-plan with `toptrack plan --robot",
    ] {
        assert!(err.contains(needle), "no {needle:?} in: {err}");
    }

    let mut cfg = cfg;
    cfg.robot = shipped_file("models/ur5e.urdf");
    cfg.controllers = vec![Controller::Topt];
    let out = run(&cfg);
    let topt = &out.report.controllers["topt"];
    assert!(topt.done && topt.clamped_ticks == 0, "{topt:?}");

    let panda = planned_table(
        "panda.urdf",
        "panda_reach.toml",
        &plan_defaults(),
        "panda.topt",
    );
    let err = refusal(&with_table(SimConfig::thesis_ch6(), panda));
    assert!(err.contains("planned for a robot with 7 joints"), "{err}");
}

/// A bit flip in the robust sets, a truncated file and a missing file are refused before any
/// controller runs, naming the file.
#[test]
fn a_corrupted_table_is_refused() {
    let good = thesis_table("good.topt");
    let bytes = std::fs::read(&good).unwrap_or_else(|e| panic!("{e}"));
    let flipped = tmp("flipped.topt");
    let mut b = bytes.clone();
    // A byte of the last section (the robust sets end the file): a value the controller uses.
    let i = b.len() - 20;
    b[i] ^= 0x10;
    std::fs::write(&flipped, &b).unwrap_or_else(|e| panic!("{e}"));
    let truncated = tmp("truncated.topt");
    std::fs::write(&truncated, &bytes[..bytes.len() / 2]).unwrap_or_else(|e| panic!("{e}"));
    for file in [&flipped, &truncated] {
        let err = refusal(&with_table(SimConfig::thesis_ch6(), file.clone()));
        assert!(err.contains("is not a valid table"), "{err}");
        assert!(err.contains(&file.display().to_string()), "{err}");
    }
    let missing = tmp("missing.topt");
    let err = refusal(&with_table(SimConfig::thesis_ch6(), missing));
    assert!(err.contains("cannot read table file"), "{err}");
}

/// The options that the table fixes are refused with `--table` (they would run a controller
/// the table's robust sets do not cover), and so is `--exact`; the plant's and the
/// controllers' options are not.
#[test]
fn options_the_table_fixes_are_refused() {
    let table = Some(PathBuf::from("t.topt"));
    let base = || SimulateArgs {
        table: table.clone(),
        ..SimulateArgs::default()
    };
    let cases: [(&str, SimulateArgs); 6] = [
        (
            "--path",
            SimulateArgs {
                path: Some("p.toml".into()),
                ..base()
            },
        ),
        (
            "--R",
            SimulateArgs {
                radius: Some(1.0),
                ..base()
            },
        ),
        (
            "--N",
            SimulateArgs {
                n_stages: Some(50),
                ..base()
            },
        ),
        (
            "--scheme",
            SimulateArgs {
                scheme: Some(toptrack_tools::solve::SchemeArg::Collocation),
                ..base()
            },
        ),
        (
            "--kp",
            SimulateArgs {
                kp: Some(400.0),
                ..base()
            },
        ),
        (
            "--kd",
            SimulateArgs {
                kd: Some(40.0),
                ..base()
            },
        ),
    ];
    for (option, args) in cases {
        let err = check_table_args(&args)
            .err()
            .unwrap_or_else(|| panic!("{option} accepted"));
        let err = err.to_string();
        assert!(
            err.contains(&format!("{option} cannot be used with --table t.topt"))
                && err.contains("re-plan"),
            "{err}"
        );
    }
    let free = SimulateArgs {
        initial_error: Some(vec![0.0; 6]),
        plant_payload_kg: 1.0,
        os_kx: Some(20.0),
        ..base()
    };
    check_table_args(&free).unwrap_or_else(|e| panic!("{e:#}"));
    // Without --table nothing is refused.
    check_table_args(&SimulateArgs {
        radius: Some(1.0),
        ..SimulateArgs::default()
    })
    .unwrap_or_else(|e| panic!("{e:#}"));

    let mut cfg = with_table(SimConfig::thesis_ch6(), thesis_table("exact.topt"));
    cfg.exact = true;
    let err = refusal(&cfg);
    assert!(err.contains("--exact cannot be used with --table"), "{err}");
}
