//! Helpers shared by the integration tests: a tiny 2-joint table and a config.
#![allow(dead_code)]

use std::path::{Path, PathBuf};

use toptrack_core::table::{self, Limits, TableData};
use toptrack_core::topp::{Interval, Scheme};

/// Torque limits of the test table.
pub const TAU: [f64; 2] = [20.0, 10.0];

/// Bytes of a valid 2-joint table (straight-line path, ±`TAU` torque, ±3 rad/s).
pub fn table_bytes() -> Vec<u8> {
    let (tlo, thi) = ([-TAU[0], -TAU[1]], TAU);
    let (vlo, vhi) = ([-3.0, -3.0], [3.0, 3.0]);
    let data = TableData {
        model_hash: [7; 32],
        inputs_hash: [8; 32],
        scheme: Scheme::Collocation,
        dof: 2,
        grid: &[0.0, 0.5, 1.0],
        breakpoints: &[0.0, 1.0],
        coefficients: &[0.0, 0.0, 0.0, 0.0, 0.5, -0.5, 0.1, 0.2],
        torque_limits: Limits { lo: &tlo, hi: &thi },
        velocity_limits: Limits { lo: &vlo, hi: &vhi },
        acceleration_limits: None,
        kp: &[900.0, 900.0],
        kd: &[60.0, 60.0],
        radius: &[0.5, 0.5],
        x_nominal: &[0.0, 1.0, 0.0],
        u_nominal: &[1.0, -1.0],
        k: &[
            Interval::new(0.0, 0.0),
            Interval::new(0.0, 2.0),
            Interval::new(0.0, 0.0),
        ],
        robust_k: None,
        duration_s: Some(1.5),
        gravity: [0.0, 0.0, -9.81],
    };
    let mut buf = vec![0u8; 4096];
    let n = table::write(&data, &mut buf).expect("table");
    buf.truncate(n);
    buf
}

/// A fresh directory under the target dir with `t.topt` and `runner.toml` for robot `robot`.
pub fn setup(robot: &str, extra: &str) -> (PathBuf, PathBuf, PathBuf) {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(robot);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let t = dir.join("t.topt");
    std::fs::write(&t, table_bytes()).unwrap();
    let c = dir.join("runner.toml");
    std::fs::write(
        &c,
        format!(
            "transport = \"iceoryx2\"\npriority = 50\nlog_level = \"info\"\n{extra}\n[robot]\nname = \"{robot}\"\nmodel_hash = \"{}\"\n[stop]\nhold_ms = 50\n",
            "07".repeat(32)
        ),
    )
    .unwrap();
    (dir, t, c)
}
