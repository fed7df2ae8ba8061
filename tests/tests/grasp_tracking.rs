//! A table planned with a grasp (issue 18 item 4): `toptrack plan --grasp` writes the grasp
//! into the table (format 4), the runner and `simulate` rebuild the robot holding the object
//! (the model hash says so), and the TOPT law keeps the object's wrench in the cup's polytope at
//! every tick of the closed loop, where a controller that only tracks the nominal profile
//! leaves it.

use std::path::PathBuf;

use toptrack_core::table::TableView;
use toptrack_tests::tolerances::GRASP_TRACKING_EXCESS;
use toptrack_tools::grasp::GraspRows;
use toptrack_tools::pathfile::PathFile;
use toptrack_tools::plan::{DEFAULT_GRAVITY, PlanOptions, plan_chain};
use toptrack_tools::simulate::{Controller, SimConfig, TableSource, shipped_file, simulate};
use toptrack_tools::table_io::write_atomic;
use toptrack_tools::urdf;

fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("toptrack-grasp-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap_or_else(|e| panic!("{e}"));
    dir.join(name)
}

#[test]
fn a_grasp_table_drives_a_law_that_keeps_the_object_every_tick() {
    let urdf_file = shipped_file("models/denso_vs060.urdf");
    let chain = urdf::load_file(&urdf_file).unwrap_or_else(|e| panic!("{e}"));
    let path = PathFile::load(&shipped_file("paths/vs060_pick_place.toml"))
        .unwrap_or_else(|e| panic!("{e:#}"));
    let gravity = [0.0, 0.0, -DEFAULT_GRAVITY];
    let grasp = GraspRows::load(
        &shipped_file("grasps/thesis_notebook.toml"),
        None,
        &chain,
        gravity,
    )
    .unwrap_or_else(|e| panic!("{e:#}"));
    let opts = PlanOptions {
        gravity: DEFAULT_GRAVITY,
        tau_max: None,
        no_velocity_limits: false,
        grasp: Some(grasp.clone()),
        ..PlanOptions::thesis()
    };
    let plan = plan_chain(&chain, "denso_vs060", &path, &opts).unwrap_or_else(|e| panic!("{e:#}"));

    // The table carries the grasp, and its model is the robot holding the notebook.
    let view = TableView::parse(&plan.bytes).unwrap_or_else(|e| panic!("{e}"));
    let g = view.grasp().expect("the table's grasp");
    assert_eq!(g.n_facets(), grasp.facets.len());
    assert_eq!((g.frame, g.object), (grasp.frame, grasp.object));
    assert!(g.facets().eq(grasp.facets.iter().copied()));
    let bare = chain
        .robot::<6>(view.gravity())
        .unwrap_or_else(|e| panic!("{e}"));
    let holding = g
        .object
        .robot_holding(&bare, g.frame)
        .unwrap_or_else(|e| panic!("{e}"));
    assert!(view.check_model_hash(&holding.model_hash()).is_ok());
    assert!(view.check_model_hash(&bare.model_hash()).is_err());

    // The runner's law builds from it with the grasp.
    let inputs = toptrack_rt::law::LawInputs::<6>::new(&view, holding.clone())
        .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(inputs.grasp_facets(), grasp.facets.len());
    toptrack_rt::law::TableLaw::new(&inputs, 1e-3, None).unwrap_or_else(|e| panic!("{e}"));

    // The closed loop from the table: TOPT keeps the grasp on the plant at every tick; Online
    // Scaling, which tracks the nominal profile without the per-tick grasp, leaves it (the
    // check can fail).
    let file = tmp("pick_place_grasp.topt");
    write_atomic(&file, &plan.bytes).unwrap_or_else(|e| panic!("{e:#}"));
    let cfg = SimConfig {
        robot: urdf_file,
        controllers: vec![Controller::Topt, Controller::Os],
        table: Some(TableSource { file }),
        // From the path's start (the thesis scenario starts 0.1 rad off it: the stiff feedback
        // that pulls the arm back would fling the object whatever u is).
        initial_error: Vec::new(),
        ..SimConfig::thesis_ch6()
    };
    let out = simulate(&cfg).unwrap_or_else(|e| panic!("{e:#}"));
    let topt = &out.report.controllers["topt"];
    let os = &out.report.controllers["os"];
    assert!(topt.done && topt.in_terminal_set, "{topt:?}");
    let ratio = topt.max_grasp_ratio.expect("a grasp ratio");
    assert!(
        ratio <= 1.0 + GRASP_TRACKING_EXCESS,
        "TOPT: the object's wrench reaches {ratio} of the polytope"
    );
    assert!(ratio > 0.99, "the grasp never binds: {ratio}");
    assert_eq!(topt.grasp_unmet_ticks, 0);
    let os_ratio = os.max_grasp_ratio.expect("a grasp ratio");
    assert!(
        os_ratio > 1.0 + 10.0 * GRASP_TRACKING_EXCESS,
        "OS should leave the polytope here: {os_ratio}"
    );
    eprintln!(
        "grasp table: TOPT {:.3} s, grasp ratio {ratio:.9}; OS {:.3} s, {os_ratio:.6}",
        topt.duration_s, os.duration_s
    );
}
