//! Golden test: our not-a-knot [`CubicSpline`] against scipy's `CubicSpline` stored in every
//! anchor instance (`shared/anchors/instances/*.json`, not the `*.toppra.json` answers).
//!
//! Per instance: (1) build our spline from `ss_waypoints`/`waypoints` and compare every
//! coefficient with `spline.coeffs` (layout `coeffs[d][segment][joint]`); (2) build a
//! [`PiecewiseCubic`] from scipy's coefficients and check it interpolates the waypoints.

use std::fs;
use std::path::{Path as FsPath, PathBuf};

use serde_json::Value;
use toptrack_core::path::{CubicSpline, EndCondition, Path, PiecewiseCubic};
use toptrack_tests::anchor_instances_dir;
use toptrack_tests::tolerances::{SPLINE_COEF_REL, SPLINE_INTERP_REL};

/// Breakpoint capacity of the splines built here (the anchors have 5).
const K: usize = 8;

/// The parts of an instance this test reads.
struct Instance {
    name: String,
    dof: usize,
    knots: Vec<f64>,
    waypoints: Vec<Vec<f64>>,
    breakpoints: Vec<f64>,
    /// `coeffs[d][segment][joint]`.
    coeffs: Vec<Vec<Vec<f64>>>,
}

fn floats(v: &Value, what: &str, name: &str) -> Vec<f64> {
    v.as_array()
        .unwrap_or_else(|| panic!("{name}: {what} is not an array"))
        .iter()
        .map(|x| {
            x.as_f64()
                .unwrap_or_else(|| panic!("{name}: {what} has a non-number"))
        })
        .collect()
}

fn rows(v: &Value, what: &str, name: &str) -> Vec<Vec<f64>> {
    v.as_array()
        .unwrap_or_else(|| panic!("{name}: {what} is not an array"))
        .iter()
        .map(|r| floats(r, what, name))
        .collect()
}

fn load(path: &FsPath) -> Instance {
    let name = path
        .file_name()
        .map_or_else(String::new, |n| n.to_string_lossy().into_owned());
    let text = fs::read_to_string(path).unwrap_or_else(|e| panic!("{name}: {e}"));
    let v: Value = serde_json::from_str(&text).unwrap_or_else(|e| panic!("{name}: {e}"));
    let spline = &v["spline"];
    assert_eq!(
        spline["bc_type"], "not-a-knot",
        "{name}: unexpected bc_type"
    );
    let coeffs = spline["coeffs"]
        .as_array()
        .unwrap_or_else(|| panic!("{name}: spline.coeffs is not an array"))
        .iter()
        .map(|c| rows(c, "spline.coeffs", &name))
        .collect();
    Instance {
        dof: v["dof"]
            .as_u64()
            .unwrap_or_else(|| panic!("{name}: no dof"))
            .try_into()
            .unwrap_or_else(|_| panic!("{name}: dof too large")),
        knots: floats(&v["ss_waypoints"], "ss_waypoints", &name),
        waypoints: rows(&v["waypoints"], "waypoints", &name),
        breakpoints: floats(&spline["breakpoints"], "spline.breakpoints", &name),
        coeffs,
        name,
    }
}

fn instance_paths() -> Vec<PathBuf> {
    let dir = anchor_instances_dir();
    let mut paths: Vec<PathBuf> = fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.file_name()
                .and_then(|n| n.to_str())
                .is_some_and(|n| n.ends_with(".json") && !n.ends_with(".toppra.json"))
        })
        .collect();
    paths.sort();
    paths
}

/// Both checks for one instance with a compile-time joint count.
fn check<const DOF: usize>(inst: &Instance) {
    let name = &inst.name;
    let fixed = |row: &[f64]| -> [f64; DOF] {
        row.try_into()
            .unwrap_or_else(|_| panic!("{name}: row of {} values, dof {DOF}", row.len()))
    };
    let waypoints: Vec<[f64; DOF]> = inst.waypoints.iter().map(|r| fixed(r)).collect();
    let segments = inst.breakpoints.len() - 1;
    assert_eq!(inst.coeffs.len(), 4, "{name}: 4 coefficient rows");
    // scipy's layout coeffs[d][segment][joint] → ours coef[segment][d][joint].
    let scipy: Vec<[[f64; DOF]; 4]> = (0..segments)
        .map(|k| core::array::from_fn(|d| fixed(&inst.coeffs[d][k])))
        .collect();
    let scale = scipy
        .iter()
        .flatten()
        .flatten()
        .fold(0.0f64, |m, c| m.max(c.abs()));

    // (1) Our spline vs scipy's coefficients.
    assert_eq!(
        inst.knots, inst.breakpoints,
        "{name}: breakpoints are the knots"
    );
    let ours: PiecewiseCubic<DOF, K> =
        CubicSpline::new(&inst.knots, &waypoints, EndCondition::NotAKnot)
            .unwrap_or_else(|e| panic!("{name}: {e}"));
    assert_eq!(ours.breakpoints(), inst.breakpoints.as_slice(), "{name}");
    let mut worst = 0.0f64;
    for (k, (a, b)) in ours.coefficients().iter().zip(&scipy).enumerate() {
        for d in 0..4 {
            for j in 0..DOF {
                let err = (a[d][j] - b[d][j]).abs() / scale;
                worst = worst.max(err);
                assert!(
                    err <= SPLINE_COEF_REL,
                    "{name}: coef seg {k} power {} joint {j}: ours {} scipy {} (rel {err:e})",
                    3 - d,
                    a[d][j],
                    b[d][j]
                );
            }
        }
    }
    assert_eq!(ours.segment_count(), segments, "{name}");

    // (2) scipy's coefficients as a PiecewiseCubic interpolate the waypoints.
    let theirs = PiecewiseCubic::<DOF, K>::new(&inst.breakpoints, &scipy)
        .unwrap_or_else(|e| panic!("{name}: {e}"));
    for (i, (&s, y)) in inst.knots.iter().zip(&waypoints).enumerate() {
        let q = theirs.eval(s).q;
        for j in 0..DOF {
            let err = (q[j] - y[j]).abs() / scale;
            assert!(
                err <= SPLINE_INTERP_REL,
                "{name}: waypoint {i} joint {j}: {} vs {} (rel {err:e})",
                q[j],
                y[j]
            );
        }
    }
    println!("{name}: dof {DOF}, worst coefficient difference {worst:.2e} of max |c| {scale:.3}");
}

#[test]
fn not_a_knot_matches_scipy_on_every_anchor() {
    let paths = instance_paths();
    assert!(
        !paths.is_empty(),
        "no instances in {}",
        anchor_instances_dir().display()
    );
    for path in &paths {
        let inst = load(path);
        assert_eq!(inst.waypoints.len(), inst.knots.len(), "{}", inst.name);
        match inst.dof {
            2 => check::<2>(&inst),
            6 => check::<6>(&inst),
            14 => check::<14>(&inst),
            30 => check::<30>(&inst),
            dof => panic!(
                "{}: dof {dof} not dispatched; add it to this match",
                inst.name
            ),
        }
    }
}
