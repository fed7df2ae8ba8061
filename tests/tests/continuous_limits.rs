//! Limits in continuous time, checked outside the planner: the default solve on every anchor
//! instance (both schemes), on the shipped robots and paths (torques, velocities and
//! accelerations together), and the nominal profile of a planned table — each trajectory
//! sampled every 0.1 ms ([`tol::CHECK_DT_S`]) and every limit within 1 +
//! [`tol::CONTINUOUS_RATIO_EXCESS`], computed here from the exported q, q̇, q̈ (torques from the
//! dynamics), not from the planner's report. Durations within [`tol::CONTINUOUS_DURATION_REL`]
//! of the gridpoint-only solve, and so of toppra's.

use std::path::{Path, PathBuf};

use serde_json::Value;
use toptrack_core::dynamics::InverseDynamics;
use toptrack_core::table::{Section, TableView};
use toptrack_core::topp::profile::Sampler;
use toptrack_tests::{anchor_instances_dir, models_dir, tolerances as tol};
use toptrack_tools::anchor::{AnchorInstance, Family, Reference};
use toptrack_tools::bench::instance_files;
use toptrack_tools::limits::LimitOptions;
use toptrack_tools::plan::{PlanOptions, plan_chain};
use toptrack_tools::planar::PlanarChainModel;
use toptrack_tools::problem::LimitsAt;
use toptrack_tools::problem::limit_ratio;
use toptrack_tools::solve::{Exports, RobotSolve, SchemeArg, solve_instance, solve_robot};

fn out_dir() -> PathBuf {
    let d = std::env::temp_dir().join(format!("toptrack-continuous-{}", std::process::id()));
    std::fs::create_dir_all(&d).expect("temp dir");
    d
}

/// The exported trajectory: rows of q, q̇, q̈ and the time stamps.
struct Exported {
    t: Vec<f64>,
    q: Vec<Vec<f64>>,
    qd: Vec<Vec<f64>>,
    qdd: Vec<Vec<f64>>,
}

fn read_export(file: &Path) -> Exported {
    let text = std::fs::read_to_string(file).expect("trajectory file");
    let v: Value = serde_json::from_str(&text).expect("trajectory JSON");
    let rows = |key: &str| -> Vec<Vec<f64>> {
        v[key]
            .as_array()
            .unwrap_or_else(|| panic!("{key}"))
            .iter()
            .map(|r| {
                r.as_array()
                    .unwrap()
                    .iter()
                    .map(|x| x.as_f64().unwrap())
                    .collect()
            })
            .collect()
    };
    Exported {
        t: v["t"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect(),
        q: rows("q"),
        qd: rows("qd"),
        qdd: rows("qdd"),
    }
}

/// The largest |value / limit| of `column` (per joint `[lo, hi]`) over all samples.
fn worst(column: &[Vec<f64>], limits: &[[f64; 2]]) -> f64 {
    column
        .iter()
        .flat_map(|row| {
            row.iter()
                .zip(limits)
                .map(|(v, [lo, hi])| limit_ratio(*v, *lo, *hi))
        })
        .fold(0.0, f64::max)
}

/// τ of every sample by `dynamics` (capacity `D`, `dof` joints).
fn torques<const D: usize>(
    e: &Exported,
    dof: usize,
    dynamics: &impl InverseDynamics<D>,
) -> Vec<Vec<f64>> {
    let arr =
        |v: &[f64]| -> [f64; D] { core::array::from_fn(|j| if j < dof { v[j] } else { 0.0 }) };
    (0..e.t.len())
        .map(|i| {
            dynamics.inverse_dynamics(&arr(&e.q[i]), &arr(&e.qd[i]), &arr(&e.qdd[i]))[..dof]
                .to_vec()
        })
        .collect()
}

#[test]
fn every_anchor_instance_holds_its_limits_between_gridpoints() {
    let dir = anchor_instances_dir();
    let files = instance_files(&dir, None).expect("anchor instances");
    assert!(files.len() >= 20, "anchor instances in {}", dir.display());
    let out = out_dir();
    let mut failures = Vec::new();
    let mut compared = 0;
    for file in &files {
        let inst = AnchorInstance::load(file).expect("instance");
        let reference = Reference::load(&file.with_extension("toppra.json")).expect("reference");
        for scheme in [SchemeArg::Interpolation, SchemeArg::Collocation] {
            let tag = format!("{} {}", inst.name, scheme.name());
            let traj = out.join(format!("{}-{}.json", inst.name, scheme.name()));
            let exports = Exports {
                trajectory: Some((traj.clone(), tol::CHECK_DT_S)),
                ..Exports::default()
            };
            // The unrefined reference: first-order interpolation at the gridpoints only, for
            // both schemes. Collocation at the gridpoints only is no admissible reference: it
            // leaves each stage's end unconstrained and exceeds the limits between gridpoints
            // (by up to 53 % on these instances), so it is faster than any profile that keeps
            // them; with limits in continuous time both schemes plan the same stages.
            let plain = solve_instance(
                &inst,
                SchemeArg::Interpolation,
                LimitsAt::Gridpoints,
                &Exports::default(),
            )
            .unwrap_or_else(|e| panic!("{tag}: {e:#}"));
            let cont = solve_instance(&inst, scheme, LimitsAt::Continuous, &exports)
                .unwrap_or_else(|e| panic!("{tag}: {e:#}"));
            let e = read_export(&traj);
            let _ = std::fs::remove_file(&traj);
            let mut ratio = worst(&e.qd, &inst.vlim);
            match inst.family {
                Family::Kin => ratio = ratio.max(worst(&e.qdd, inst.alim.as_ref().unwrap())),
                Family::Torq => {
                    let model = inst.model.as_ref().unwrap();
                    let tau = match inst.dof {
                        6 => torques::<6>(&e, 6, &PlanarChainModel::<6>::new(model)),
                        d => panic!("{tag}: torq instance with {d} joints"),
                    };
                    ratio = ratio.max(worst(&tau, inst.tau_lim.as_ref().unwrap()));
                }
            }
            if ratio > 1.0 + tol::CONTINUOUS_RATIO_EXCESS {
                failures.push(format!("{tag}: {ratio} of a limit sampled every 0.1 ms"));
            }
            if cont.max_constraint_ratio_continuous > 1.0 + tol::CONTINUOUS_RATIO_EXCESS {
                failures.push(format!(
                    "{tag}: the planner reports {}",
                    cont.max_constraint_ratio_continuous
                ));
            }
            let gap = cont.duration / plain.duration - 1.0;
            if gap > tol::CONTINUOUS_DURATION_REL {
                failures.push(format!(
                    "{tag}: duration {} vs {} (interpolation at the gridpoints only, {gap:+.2e})",
                    cont.duration, plain.duration
                ));
            }
            // Against toppra's answer for the same reference scheme: not slower by more than the
            // bound (faster is allowed: a refined grid has more path accelerations to choose).
            if let Some(r) = reference.outputs.get("interpolation") {
                let vs_toppra = cont.duration / r.duration - 1.0;
                if vs_toppra > tol::CONTINUOUS_DURATION_REL {
                    failures.push(format!(
                        "{tag}: duration {} vs toppra's {} ({vs_toppra:+.2e})",
                        cont.duration, r.duration
                    ));
                }
                compared += 1;
            }
            eprintln!(
                "{tag}: N {} → {}, sampled ratio {ratio:.9}, {:+.2e} vs interpolation at the \
                 gridpoints only",
                inst.n_stages, cont.n_stages, gap
            );
        }
    }
    assert!(compared >= 30, "only {compared} comparisons with toppra");
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

fn paths_dir() -> PathBuf {
    models_dir().join("../paths")
}

const ROBOTS: [(&str, &str); 3] = [
    ("denso_vs060.urdf", "thesis_ch6.toml"),
    ("ur5e.urdf", "ur5e_pick_place.toml"),
    ("panda.urdf", "panda_reach.toml"),
];

/// The URDF's limits of a shipped robot: (velocity, effort) per joint.
fn urdf_limits(robot: &str) -> Vec<(f64, f64)> {
    let chain = toptrack_tools::urdf::load_file(&models_dir().join(robot)).unwrap();
    toptrack_tools::with_dof_capacity!(chain.dof(), D => {
        let r = chain.robot::<D>([0.0, 0.0, -9.81]).unwrap();
        r.limits().iter().take(chain.dof()).map(|l| (l.velocity, l.effort)).collect()
    }, else unreachable!())
}

/// τ of every exported sample by the shipped robot's dynamics (g = 9.81).
fn robot_torques(robot: &str, e: &Exported) -> Vec<Vec<f64>> {
    let chain = toptrack_tools::urdf::load_file(&models_dir().join(robot)).unwrap();
    let dof = chain.dof();
    toptrack_tools::with_dof_capacity!(dof, D => {
        torques::<D>(e, dof, &chain.robot::<D>([0.0, 0.0, -9.81]).unwrap())
    }, else unreachable!())
}

#[test]
fn shipped_robots_hold_torque_velocity_and_acceleration_limits_between_gridpoints() {
    let out = out_dir();
    for (robot, path) in ROBOTS {
        let lim = urdf_limits(robot);
        let dof = lim.len();
        for (n, a_max) in [(50, None), (100, None), (200, Some(15.0))] {
            for scheme in [SchemeArg::Interpolation, SchemeArg::Collocation] {
                let tag = format!("{robot} {path} N={n} {} a_max {a_max:?}", scheme.name());
                let traj = out.join(format!("{robot}-{n}-{}.json", scheme.name()));
                let opts = RobotSolve {
                    limits: LimitOptions {
                        a_max: a_max.map(|a| vec![a; dof]),
                        ..LimitOptions::default()
                    },
                    ..RobotSolve::new(n, scheme)
                };
                let exports = Exports {
                    trajectory: Some((traj.clone(), tol::CHECK_DT_S)),
                    ..Exports::default()
                };
                let (urdf, pf) = (models_dir().join(robot), paths_dir().join(path));
                let cont = solve_robot(&urdf, &pf, &opts, &exports)
                    .unwrap_or_else(|e| panic!("{tag}: {e:#}"));
                let plain = solve_robot(
                    &urdf,
                    &pf,
                    &RobotSolve {
                        enforce: LimitsAt::Gridpoints,
                        ..opts.clone()
                    },
                    &Exports::default(),
                )
                .unwrap_or_else(|e| panic!("{tag}: {e:#}"));
                let e = read_export(&traj);
                let _ = std::fs::remove_file(&traj);
                let v: Vec<[f64; 2]> = lim.iter().map(|(v, _)| [-v, *v]).collect();
                let t: Vec<[f64; 2]> = lim.iter().map(|(_, t)| [-t, *t]).collect();
                let mut ratio = worst(&e.qd, &v).max(worst(&robot_torques(robot, &e), &t));
                if let Some(a) = a_max {
                    ratio = ratio.max(worst(&e.qdd, &vec![[-a, a]; dof]));
                }
                assert!(
                    ratio <= 1.0 + tol::CONTINUOUS_RATIO_EXCESS,
                    "{tag}: {ratio} of a limit sampled every 0.1 ms"
                );
                let gap = cont.duration / plain.duration - 1.0;
                assert!(
                    gap <= tol::CONTINUOUS_DURATION_REL,
                    "{tag}: duration {} vs {} at the gridpoints only",
                    cont.duration,
                    plain.duration
                );
                eprintln!(
                    "{tag}: N → {}, sampled ratio {ratio:.9} (gridpoints only: {:.6} sampled at \
                     1 ms), {gap:+.2e}",
                    cont.n_stages, plain.max_constraint_ratio_sampled
                );
            }
        }
    }
}

/// The nominal profile stored in a planned table (the thesis scenario) holds the table's
/// torque limits between its gridpoints, sampled from the table's own path and profile.
#[test]
fn a_planned_tables_nominal_profile_holds_its_torque_limits_between_gridpoints() {
    use toptrack_tools::defaults::{PATH_TOML, ROBOT_NAME, ROBOT_URDF};
    let chain = toptrack_tools::urdf::parse_str(ROBOT_URDF).unwrap();
    let path = toptrack_tools::pathfile::PathFile::parse(PATH_TOML).unwrap();
    let plan = plan_chain(&chain, ROBOT_NAME, &path, &PlanOptions::thesis()).unwrap();
    let view = TableView::parse(&plan.bytes).unwrap();
    let robot = chain.robot::<6>(view.gravity()).unwrap();
    let table_path = view.path::<6>().unwrap();
    let grid: Vec<f64> = view.grid().iter().collect();
    let x: Vec<f64> = view.section(Section::XNominal).iter().collect();
    let u: Vec<f64> = view.section(Section::UNominal).iter().collect();
    let hi: Vec<f64> = view.torque_limits().hi.iter().collect();
    let mut ratio = 0.0_f64;
    for smp in Sampler::new(&table_path, &grid, &x, &u, tol::CHECK_DT_S).unwrap() {
        let tau = robot.inverse_dynamics(&smp.q, &smp.qd, &smp.qdd);
        for j in 0..6 {
            ratio = ratio.max(limit_ratio(tau[j], -hi[j], hi[j]));
        }
    }
    assert!(
        ratio <= 1.0 + tol::CONTINUOUS_RATIO_EXCESS,
        "table nominal profile: {ratio} of a torque limit sampled every 0.1 ms"
    );
}
