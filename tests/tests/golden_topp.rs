//! Golden comparison of TOPP-RA with toppra's answers on every anchor instance
//! (`shared/anchors/instances/*.json` and `*.toppra.json`), both schemes.

use toptrack_tests::{anchor_instances_dir, tolerances as tol};
use toptrack_tools::anchor::{AnchorInstance, Family, Reference};
use toptrack_tools::bench::instance_files;
use toptrack_tools::problem::LimitsAt;
use toptrack_tools::solve::{Exports, SchemeArg, solve_instance};

fn max_abs(v: impl Iterator<Item = f64>) -> f64 {
    v.fold(0.0, |m, x| m.max(x.abs()))
}

fn check_instance(inst: &AnchorInstance, reference: &Reference) -> Vec<String> {
    let mut failures = Vec::new();
    for (scheme_name, expected) in &reference.outputs {
        let scheme = match scheme_name.as_str() {
            "collocation" => SchemeArg::Collocation,
            "interpolation" => SchemeArg::Interpolation,
            other => panic!("{}: unknown scheme {other}", inst.name),
        };
        let tag = format!("{} {scheme_name}", inst.name);
        let got = match solve_instance(inst, scheme, LimitsAt::Gridpoints, &Exports::default()) {
            Ok(r) => r,
            Err(e) => {
                failures.push(format!("{tag}: solve failed: {e:#}"));
                continue;
            }
        };
        let n = inst.n_stages;
        assert_eq!(got.k.len(), n + 1, "{tag}: K length");
        let k_scale = max_abs(expected.k.iter().flatten().copied());
        let k_err = max_abs(
            got.k
                .iter()
                .zip(&expected.k)
                .flat_map(|(a, b)| [a[0] - b[0], a[1] - b[1]]),
        );
        if k_err > tol::K_REL * k_scale {
            let worst = got
                .k
                .iter()
                .zip(&expected.k)
                .enumerate()
                .max_by(|a, b| {
                    let ea = (a.1.0[0] - a.1.1[0]).abs().max((a.1.0[1] - a.1.1[1]).abs());
                    let eb = (b.1.0[0] - b.1.1[0]).abs().max((b.1.0[1] - b.1.1[1]).abs());
                    ea.total_cmp(&eb)
                })
                .map(|(i, (a, b))| format!("K_{i}: ours {a:?}, toppra {b:?}"))
                .unwrap_or_default();
            failures.push(format!(
                "{tag}: K differs by {:.3e} relative (bound {:e}); worst {worst}",
                k_err / k_scale,
                tol::K_REL
            ));
        }
        let x_scale = max_abs(expected.x.iter().copied());
        let x_err = max_abs(got.x.iter().zip(&expected.x).map(|(a, b)| a - b));
        if x_err > tol::X_REL * x_scale {
            failures.push(format!(
                "{tag}: x differs by {:.3e} relative (bound {:e})",
                x_err / x_scale,
                tol::X_REL
            ));
        }
        let d_rel = (got.duration - expected.duration) / expected.duration;
        if d_rel.abs() > tol::DURATION_REL {
            failures.push(format!(
                "{tag}: duration {} vs toppra {} ({d_rel:.3e} relative, bound {:e})",
                got.duration,
                expected.duration,
                tol::DURATION_REL
            ));
        }
        if d_rel > tol::DURATION_NOT_SLOWER_REL {
            failures.push(format!(
                "{tag}: slower than toppra: {} vs {}",
                got.duration, expected.duration
            ));
        }
        if got.max_constraint_ratio > 1.0 + tol::GRIDPOINT_RATIO_EXCESS {
            failures.push(format!(
                "{tag}: constraint ratio {} at the gridpoints",
                got.max_constraint_ratio
            ));
        }
    }
    failures
}

#[test]
fn every_anchor_instance_matches_toppra() {
    let dir = anchor_instances_dir();
    let files = instance_files(&dir, None).expect("anchor instances");
    assert!(
        files.len() >= 20,
        "expected the anchor instances in {}, found {}",
        dir.display(),
        files.len()
    );
    let mut failures = Vec::new();
    let mut compared = 0;
    let mut torq = 0;
    for file in &files {
        let inst = AnchorInstance::load(file).expect("instance loads");
        let reference =
            Reference::load(&file.with_extension("toppra.json")).expect("reference loads");
        assert_eq!(reference.instance, inst.name);
        if inst.family == Family::Torq {
            torq += 1;
        }
        compared += reference.outputs.len();
        failures.extend(check_instance(&inst, &reference));
    }
    assert!(torq >= 3, "expected the torq instances too, found {torq}");
    assert!(
        compared >= 39,
        "only {compared} instance/scheme pairs compared"
    );
    assert!(
        failures.is_empty(),
        "{} mismatches:\n{}",
        failures.len(),
        failures.join("\n")
    );
}
