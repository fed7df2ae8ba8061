//! Torque-limited TOPP-RA at the gridpoints only (`solve --gridpoints-only`, the thesis's and
//! toppra's TOPP-RA) on the shipped robot models along the shipped paths: torques within the
//! URDF limits at every gridpoint (both schemes), and between gridpoints (sampled at 1 ms)
//! within the documented interpolation tolerance — what the default solve, with limits in
//! continuous time (`continuous_limits.rs`), improves on.

use std::path::PathBuf;

use toptrack_tests::{models_dir, tolerances as tol};
use toptrack_tools::problem::LimitsAt;
use toptrack_tools::solve::{Exports, RobotSolve, SchemeArg, SolveReport, solve_robot};

fn paths_dir() -> PathBuf {
    models_dir().join("../paths")
}

fn at_gridpoints(
    robot: &str,
    path: &str,
    n: usize,
    scheme: SchemeArg,
) -> anyhow::Result<SolveReport> {
    let opts = RobotSolve {
        enforce: LimitsAt::Gridpoints,
        ..RobotSolve::new(n, scheme)
    };
    solve_robot(
        &models_dir().join(robot),
        &paths_dir().join(path),
        &opts,
        &Exports::default(),
    )
}

const CASES: [(&str, &str); 3] = [
    ("denso_vs060.urdf", "thesis_ch6.toml"),
    ("ur5e.urdf", "ur5e_pick_place.toml"),
    ("panda.urdf", "panda_reach.toml"),
];

#[test]
fn torques_within_limits_at_every_gridpoint() {
    for (robot, path) in CASES {
        for scheme in [SchemeArg::Collocation, SchemeArg::Interpolation] {
            for n in [50, 100, 300] {
                let r = at_gridpoints(robot, path, n, scheme)
                    .unwrap_or_else(|e| panic!("{robot} {path} N={n}: {e:#}"));
                assert!(
                    r.max_constraint_ratio <= 1.0 + tol::GRIDPOINT_RATIO_EXCESS,
                    "{robot} {path} N={n} {scheme:?}: ratio {} at the gridpoints",
                    r.max_constraint_ratio
                );
                assert!(r.duration.is_finite() && r.duration > 0.0);
            }
        }
    }
}

#[test]
fn interpolation_keeps_torques_within_tolerance_between_gridpoints() {
    for (robot, path) in CASES {
        for (n, excess) in [
            (100, tol::TORQUE_INTERP_SAMPLED_EXCESS_N100),
            (200, tol::TORQUE_INTERP_SAMPLED_EXCESS_N200),
        ] {
            let r = at_gridpoints(robot, path, n, SchemeArg::Interpolation).unwrap();
            assert!(
                r.max_constraint_ratio_sampled <= 1.0 + excess,
                "{robot} {path} N={n}: sampled ratio {}",
                r.max_constraint_ratio_sampled
            );
        }
    }
}

/// Collocation does not bound torques between gridpoints: the check above is not vacuous.
#[test]
fn collocation_overshoots_between_gridpoints_on_the_thesis_path() {
    let r = at_gridpoints(
        "denso_vs060.urdf",
        "thesis_ch6.toml",
        100,
        SchemeArg::Collocation,
    )
    .unwrap();
    assert!(r.max_constraint_ratio_sampled > 1.0 + tol::TORQUE_INTERP_SAMPLED_EXCESS_N100);
}

#[test]
fn path_and_robot_with_different_joint_counts_are_rejected() {
    let err =
        at_gridpoints("panda.urdf", "thesis_ch6.toml", 100, SchemeArg::Collocation).unwrap_err();
    let msg = format!("{err:#}");
    assert!(msg.contains("6 joints") && msg.contains("7"), "{msg}");
}
