//! Writes the degenerate kinematic instances of `tests/data/degenerate/` (anchor schema
//! `toppra-anchor-instance/1`, the path given by its piecewise-polynomial coefficients) from the
//! seeded generators of `toptrack_tests::paths`: 16 of each degenerate class — a joint turning
//! around exactly at a gridpoint, stop and go with joints standing still, collinear waypoints —
//! half with two joints, the rest with three to six, N 100–300. `tests/toppra/degenerate.py`
//! then records toppra's answers beside them; `tests/tests/degenerate_topp.rs` compares.
//!
//! ```text
//! cargo run --release -p toptrack-tests --example degenerate_instances -- tests/data/degenerate
//! python3 tests/toppra/degenerate.py tests/data/degenerate
//! ```

use std::path::PathBuf;

use serde_json::json;
use toptrack_tests::paths::{PathClass, random_path};
use toptrack_tests::rng::{Draw, SplitMix64};

fn write<const D: usize>(dir: &std::path::Path, class: PathClass, k: u64, dof: usize) {
    let seed = 0xDE6E_0000 + k;
    let mut rng = SplitMix64::new(seed);
    let n_stages = rng.int(100, 300);
    let path = random_path::<D>(class, &mut rng, dof, n_stages);
    let limit = |rng: &mut SplitMix64, lo: f64, hi: f64| -> Vec<[f64; 2]> {
        (0..dof)
            .map(|_| [-rng.range(lo, hi), rng.range(lo, hi)])
            .collect()
    };
    let vlim = limit(&mut rng, 0.2, 3.0);
    let alim = limit(&mut rng, 0.5, 10.0);
    let bp = path.breakpoints().to_vec();
    let coef = path.coefficients();
    let coeffs: Vec<Vec<Vec<f64>>> = (0..4)
        .map(|d| coef.iter().map(|seg| seg[d][..dof].to_vec()).collect())
        .collect();
    let values: Vec<Vec<f64>> = bp
        .iter()
        .map(|&s| {
            use toptrack_core::path::Path as _;
            path.eval(s).q[..dof].to_vec()
        })
        .collect();
    let name = format!("deg_{}_n{dof}_N{n_stages}_s{k}", class_tag(class));
    let inst = json!({
        "schema": "toppra-anchor-instance/1",
        "name": name,
        "family": "kin",
        "seed": seed,
        "dof": dof,
        "N": n_stages,
        "gridpoints_rule": "linspace(0, 1, N + 1)",
        "sd_start": 0.0,
        "sd_end": 0.0,
        "ss_waypoints": bp,
        "waypoints": values,
        "vlim": vlim,
        "alim": alim,
        "spline": {
            "constructor": format!("toptrack_tests::paths {class:?}"),
            "bc_type": "none (piecewise cubic from coefficients)",
            "breakpoints": bp,
            "coeffs": coeffs,
            "coeff_convention": "coeffs[k][seg][j] * (s - breakpoints[seg])**(3 - k)"
        },
        "generator": "tests/examples/degenerate_instances.rs"
    });
    let file = dir.join(format!("{name}.json"));
    std::fs::write(&file, serde_json::to_string_pretty(&inst).expect("JSON"))
        .unwrap_or_else(|e| panic!("{}: {e}", file.display()));
}

fn class_tag(c: PathClass) -> &'static str {
    match c {
        PathClass::Spline => "spline",
        PathClass::ZeroSlopeAtGridpoint => "zeroslope",
        PathClass::StopAndGo => "stopgo",
        PathClass::Collinear => "collinear",
    }
}

fn main() {
    let dir = PathBuf::from(
        std::env::args()
            .nth(1)
            .unwrap_or_else(|| "tests/data/degenerate".into()),
    );
    std::fs::create_dir_all(&dir).expect("output directory");
    let classes = [
        PathClass::ZeroSlopeAtGridpoint,
        PathClass::StopAndGo,
        PathClass::Collinear,
    ];
    let mut k = 0;
    for class in classes {
        for i in 0..16 {
            let dof = if i < 8 { 2 } else { 3 + i % 4 };
            toptrack_tools::with_dof_capacity!(dof, D => write::<D>(&dir, class, k, dof), else unreachable!());
            k += 1;
        }
    }
    eprintln!("{k} instances in {}", dir.display());
}
