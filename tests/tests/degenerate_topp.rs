//! The degenerate kinematic instances of `tests/data/degenerate/` (a joint turning around
//! exactly at a gridpoint, stop and go with joints standing still, collinear waypoints; from
//! `tests/examples/degenerate_instances.rs`) against toppra's answers recorded beside them
//! (`tests/toppra/degenerate.py`): every instance solves with both schemes — no false
//! infeasibility where toppra solves (toppra 0.6.10 solves all 96 runs) — with toppra's duration
//! at the gridpoints (within [`tol::DEGENERATE_DURATION_REL`]), and with the limits held between
//! gridpoints by the continuous solve. Where a profile stalls at an interior gridpoint near a
//! zero-inertia point ([`tol::STALL_X`]: the greedy pass is not optimal there, thesis §3.8.3)
//! the durations agree within [`tol::STALL_DURATION_REL`], and a stop inside a stage is
//! accepted only where toppra's profile crawls through the same stage.

use std::path::PathBuf;

use toptrack_core::topp::ToppError;
use toptrack_core::topp::profile::Sampler;
use toptrack_tests::tolerances as tol;
use toptrack_tools::anchor::{AnchorInstance, Reference};
use toptrack_tools::bench::instance_files;
use toptrack_tools::problem::{LimitsAt, Problem, limit_ratio};
use toptrack_tools::solve::{Exports, SchemeArg, solve_instance};
use toptrack_tools::with_dof_capacity;

fn data_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("data/degenerate")
}

/// Largest |usage / limit| of the continuous solve sampled every 0.1 ms.
fn sampled_ratio(inst: &AnchorInstance, scheme: SchemeArg) -> f64 {
    with_dof_capacity!(inst.dof, D => {
        let problem = Problem::<D, D>::from_anchor(inst, scheme.into()).unwrap();
        let sol = problem.solve().unwrap_or_else(|e| panic!("{}: {e}", inst.name));
        let l = &problem.limits;
        let a = l.acceleration.unwrap();
        let mut r = 0.0_f64;
        for smp in Sampler::new(&problem.path, &sol.s, &sol.x, &sol.u, tol::CHECK_DT_S).unwrap() {
            for j in 0..inst.dof {
                r = r
                    .max(limit_ratio(smp.qd[j], l.velocity.lo[j], l.velocity.hi[j]))
                    .max(limit_ratio(smp.qdd[j], a.lo[j], a.hi[j]));
            }
        }
        r
    }, else unreachable!())
}

/// Whether any of these squared path velocities is a stall ([`tol::STALL_X`]).
fn stalls(x: &[f64]) -> bool {
    x.iter().any(|&x| x < tol::STALL_X)
}

/// The interior gridpoints' values (not the rest at either end).
fn interior(x: &[f64]) -> &[f64] {
    x.get(1..x.len().saturating_sub(1)).unwrap_or(&[])
}

#[test]
fn every_degenerate_instance_solves_as_toppra_does() {
    let files = instance_files(&data_dir(), None).expect("degenerate instances");
    assert_eq!(files.len(), 48, "instances in {}", data_dir().display());
    let mut failures = Vec::new();
    let mut compared = 0;
    for file in &files {
        let inst = AnchorInstance::load(file).expect("instance");
        let reference = Reference::load(&file.with_extension("toppra.json")).expect("reference");
        for scheme in [SchemeArg::Collocation, SchemeArg::Interpolation] {
            let tag = format!("{} {}", inst.name, scheme.name());
            let Some(r) = reference.outputs.get(scheme.name()) else {
                failures.push(format!("{tag}: no toppra answer"));
                continue;
            };
            compared += 1;
            match solve_instance(&inst, scheme, LimitsAt::Gridpoints, &Exports::default()) {
                Err(e) => match e.downcast_ref::<ToppError>() {
                    // toppra "solves" such a stage only by creeping through it.
                    Some(&ToppError::ZeroVelocityStage { stage })
                        if stalls(&r.x[stage..=stage + 1]) => {}
                    _ => failures.push(format!("{tag}: at the gridpoints: {e:#}")),
                },
                Ok(got) => {
                    let d_rel = (got.duration - r.duration) / r.duration;
                    let bound = if stalls(interior(&got.x)) || stalls(interior(&r.x)) {
                        tol::STALL_DURATION_REL
                    } else {
                        tol::DEGENERATE_DURATION_REL
                    };
                    if d_rel.abs() > bound {
                        failures.push(format!(
                            "{tag}: duration {} vs toppra {} ({d_rel:+.2e}, bound {bound:e})",
                            got.duration, r.duration
                        ));
                    }
                }
            }
            match solve_instance(&inst, scheme, LimitsAt::Continuous, &Exports::default()) {
                Err(e) => failures.push(format!("{tag}: continuous: {e:#}")),
                Ok(_) => {
                    let r = sampled_ratio(&inst, scheme);
                    if r > 1.0 + tol::CONTINUOUS_RATIO_EXCESS {
                        failures.push(format!("{tag}: continuous: {r} of a limit sampled"));
                    }
                }
            }
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
    assert_eq!(
        compared, 96,
        "toppra's answers for both schemes of every instance"
    );
}
