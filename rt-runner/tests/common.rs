//! Helpers shared by the integration tests: a tiny 2-joint table and a config.
#![allow(dead_code)]

use std::path::{Path, PathBuf};

use toptrack_core::table::{self, Limits, TableData, TableView};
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
        coverage: None,
        grasp: None,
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

/// The committed 2-joint TOPT test table and its URDF (`tests/data/README.md`).
pub const LAW_TABLE: &[u8] = include_bytes!("data/two_link.topt");

/// Path of the test URDF.
pub fn law_urdf() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/two_link.urdf")
}

/// The test robot, built as `toptrack plan` built it for `LAW_TABLE`.
pub fn law_robot() -> toptrack_core::dynamics::Robot<2> {
    toptrack_rt::urdf::load_file(&law_urdf())
        .and_then(|c| c.robot::<2>(TableView::parse(LAW_TABLE).unwrap().gravity()))
        .expect("test robot")
}

/// The hold at `p(0)` of `LAW_TABLE` with its gains and the default supervision: the law a
/// motion service starts with (`toptrack_rt::motion::serve`).
pub fn law_hold() -> toptrack_rt::motion::HoldLaw<2> {
    let table = TableView::parse(LAW_TABLE).unwrap();
    let q0 = toptrack_core::path::Path::eval(&table.path::<2>().unwrap(), 0.0).q;
    toptrack_rt::motion::HoldLaw::new(
        law_robot(),
        (
            table.kp().to_array().unwrap(),
            table.kd().to_array().unwrap(),
        ),
        q0,
        0.0,
        toptrack_core::tracking::SupervisionLimits::default(),
    )
}

/// A bus whose robot is the rigid-body model itself: each poll integrates the forward dynamics
/// `q̈ = M⁻¹(τ − C q̇ − g)` over one period under the last torque command (zero-order hold,
/// semi-implicit Euler in `SUBSTEPS` sub-steps), then reports the state. Allocation-free after
/// construction (commands are recorded up to the capacity given to `new`).
pub struct PlantBus<const DOF: usize> {
    robot: toptrack_core::dynamics::Robot<DOF>,
    /// Plant positions, rad.
    pub q: [f64; DOF],
    /// Plant velocities, rad/s.
    pub qd: [f64; DOF],
    dt: f64,
    seq: u64,
    tau: [f64; DOF],
    /// Every command received, up to capacity.
    pub sent: Vec<toptrack_rt::messages::JointCommand>,
    /// Number of `safe_state` calls.
    pub safe_state_calls: u32,
}

impl<const DOF: usize> PlantBus<DOF> {
    /// Sub-steps per period: 0.1 ms at 1 kHz, 300× shorter than the 1/30 s PD time constant.
    pub const SUBSTEPS: u32 = 10;

    /// At rest at `q0`, periods of `dt` seconds.
    pub fn new(
        robot: toptrack_core::dynamics::Robot<DOF>,
        q0: [f64; DOF],
        dt: f64,
        capacity: usize,
    ) -> Self {
        Self {
            robot,
            q: q0,
            qd: [0.0; DOF],
            dt,
            seq: 0,
            tau: [0.0; DOF],
            sent: Vec::with_capacity(capacity),
            safe_state_calls: 0,
        }
    }

    fn integrate(&mut self) {
        let h = self.dt / f64::from(Self::SUBSTEPS);
        for _ in 0..Self::SUBSTEPS {
            let qdd = self
                .robot
                .forward_dynamics(&self.q, &self.qd, &self.tau)
                .unwrap_or([f64::NAN; DOF]);
            for ((q, qd), a) in self.q.iter_mut().zip(&mut self.qd).zip(qdd) {
                *qd += a * h;
                *q += *qd * h;
            }
        }
    }
}

impl<const DOF: usize> toptrack_rt::bus::Bus for PlantBus<DOF> {
    fn name(&self) -> &'static str {
        "plant"
    }

    fn dof(&self) -> usize {
        DOF
    }

    fn poll(
        &mut self,
        now_ns: u64,
    ) -> Result<Option<toptrack_rt::messages::JointState>, toptrack_rt::bus::BusError> {
        if self.seq > 0 {
            self.integrate();
        }
        self.seq += 1;
        let mut s = toptrack_rt::messages::JointState {
            seq: self.seq,
            stamp_ns: now_ns,
            dof: DOF as u32,
            ..toptrack_rt::messages::JointState::ZERO
        };
        s.q[..DOF].copy_from_slice(&self.q);
        s.qd[..DOF].copy_from_slice(&self.qd);
        Ok(Some(s))
    }

    fn send(
        &mut self,
        cmd: &toptrack_rt::messages::JointCommand,
    ) -> Result<(), toptrack_rt::bus::BusError> {
        let torque = cmd.mode() == Some(toptrack_rt::messages::CommandMode::Torque);
        for j in 0..DOF {
            self.tau[j] = if torque { cmd.tau[j] } else { 0.0 };
        }
        if self.sent.len() < self.sent.capacity() {
            self.sent.push(*cmd);
        }
        Ok(())
    }

    fn safe_state(&mut self) {
        self.safe_state_calls += 1;
    }
}

/// Like [`setup`], for the TOPT law: `LAW_TABLE` and a config with `robot.urdf`. The watchdog
/// allows 20 stale cycles: these runs test the law, not the watchdog (the other e2e tests do),
/// and the peer's rigid-body plant can miss a few 1 ms periods on a loaded test machine.
pub fn setup_law(robot: &str) -> (PathBuf, PathBuf, PathBuf) {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(robot);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let t = dir.join("t.topt");
    std::fs::write(&t, LAW_TABLE).unwrap();
    let c = dir.join("runner.toml");
    std::fs::write(
        &c,
        format!(
            "transport = \"iceoryx2\"\npriority = 50\nlog_level = \"info\"\n[robot]\nname = \"{robot}\"\nurdf = \"{}\"\n[watchdog]\nstale_cycles = 20\n[stop]\nhold_ms = 50\n",
            law_urdf().display()
        ),
    )
    .unwrap();
    (dir, t, c)
}
