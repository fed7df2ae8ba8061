//! Shared helpers of the integration tests: where the shared anchors are, and the one
//! tolerance table every golden test takes its bounds from.

pub mod hil;
pub mod paths;
pub mod rng;
pub mod tolerances;

use std::path::PathBuf;

/// `../shared` next to the workspace (the layout of the developers' machines and of CI), or
/// `$TOPTRACK_SHARED` when set.
pub fn shared_dir() -> PathBuf {
    if let Ok(dir) = std::env::var("TOPTRACK_SHARED") {
        return PathBuf::from(dir);
    }
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../shared")
}

/// The TOPP-RA anchor instances (`shared/anchors/instances`).
pub fn anchor_instances_dir() -> PathBuf {
    shared_dir().join("anchors/instances")
}

/// The Pinocchio dynamics references (`shared/reference/dynamics`).
pub fn dynamics_reference_dir() -> PathBuf {
    shared_dir().join("reference/dynamics")
}

/// A random-case count: `$TOPTRACK_TORTURE_CASES` when set (CI sets a large count), else
/// `default` (kept small for `cargo test`).
pub fn torture_cases(default: usize) -> usize {
    std::env::var("TOPTRACK_TORTURE_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

/// The robot models shipped with the host tools (`host-tools/models`).
pub fn models_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../host-tools/models")
}

/// Every number of a JSON value, depth first (a reference file's nested arrays, flattened).
///
/// # Panics
/// On a value that is not a number or an array of them.
pub fn json_floats(v: &serde_json::Value) -> Vec<f64> {
    match v {
        serde_json::Value::Array(items) => items.iter().flat_map(json_floats).collect(),
        serde_json::Value::Number(n) => vec![n.as_f64().expect("finite number")],
        other => panic!("expected numbers, found {other}"),
    }
}

/// A committed or shared JSON reference file, parsed.
///
/// # Panics
/// When it cannot be read or is not JSON (naming the file).
pub fn read_json(path: &std::path::Path) -> serde_json::Value {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}
