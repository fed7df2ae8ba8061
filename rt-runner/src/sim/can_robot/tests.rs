//! The CAN robot against the runner's own CAN master ([`CanBus`]) over in-memory buses: the
//! lockstep sequence is `simulate`'s (the answer to round k carries x_{k+1}), both protocols,
//! joints split across two buses (one FD); brakes; the fault switches.

use super::*;
use crate::bus::Bus;
use crate::bus::can::CanBus;
use crate::bus::can::config::{BusConfig, JointConfig};
use crate::bus::can::io::{MemoryBus, MemoryEndpoint};
use crate::messages::{CommandMode, JointCommand, JointState, MAX_DOF, status};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};
use toptrack_core::dynamics::Robot;

const CPR: f64 = 1.0e6;
const RATED: f64 = 10.0;
const PERIOD_S: f64 = 1e-3;
const SUBSTEPS: usize = 4;
/// MIT ranges of the test actuators (joint = motor side, gear 2 on joint 1).
const LIMITS: MitLimits = MitLimits {
    p_min: -4.0,
    p_max: 4.0,
    v_min: -20.0,
    v_max: 20.0,
    kp_max: 500.0,
    kd_max: 5.0,
    t_min: -20.0,
    t_max: 20.0,
};

fn two_link() -> Robot<2> {
    let urdf = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/two_link.urdf");
    crate::urdf::load_file(std::path::Path::new(urdf))
        .and_then(|c| c.robot::<2>([0.0, 0.0, -9.81]))
        .expect("test robot")
}

const Q0: [f64; 2] = [0.3, -0.4];

fn config(protocol: ProtocolKind) -> CanConfig {
    let bus = |n: &str, fd: bool| BusConfig {
        interface: n.into(),
        fd,
        bitrate: 1_000_000,
        data_bitrate: None,
    };
    let joint = |iface: &str, node: u8, direction: i8, gear: f64| JointConfig {
        interface: iface.into(),
        protocol,
        node,
        scaling: Scaling {
            counts_per_rad: if protocol == ProtocolKind::Mit {
                gear
            } else {
                CPR
            },
            rated_torque_nm: RATED,
            direction,
            offset_rad: 0.1,
        },
        host_id: 0,
        mit_limits: (protocol == ProtocolKind::Mit).then_some(LIMITS),
    };
    CanConfig {
        buses: vec![bus("can0", false), bus("can1", true)],
        joints: vec![joint("can0", 1, -1, 1.0), joint("can1", 2, 1, 2.0)],
        heartbeat_timeout_ms: 0,
        drive_heartbeat_ms: 10,
        cycle_us: 1000,
        sync_window_us: 500,
        sdo_timeout_ms: 1000,
        enable_timeout_ms: 5000,
        rx_budget: 256,
    }
}

fn opts() -> RobotOptions {
    RobotOptions {
        period_s: PERIOD_S,
        substeps: SUBSTEPS,
        lockstep: true,
        drive_timeout_ms: 5000,
    }
}

/// The runner's master and the robot (in its own thread) on two in-memory buses.
struct Loop {
    master: CanBus<MemoryEndpoint>,
    stop: Arc<AtomicBool>,
    /// Rounds the robot has completed (published after each poll).
    rounds: Arc<AtomicU64>,
    /// Polls the robot has made.
    polls: Arc<AtomicU64>,
    robot: JoinHandle<CanRobot<2, MemoryEndpoint>>,
}

fn start(protocol: ProtocolKind, faults: CanFaults) -> Loop {
    let cfg = config(protocol);
    let wires: Vec<MemoryBus> = cfg.buses.iter().map(|_| MemoryBus::new()).collect();
    let robot_ends = wires.iter().map(MemoryBus::endpoint).collect();
    let master_ends = wires.iter().map(MemoryBus::endpoint).collect();
    let plant = Plant::new(two_link(), Q0, [0.0; 2]);
    let mut robot = CanRobot::new(&cfg, robot_ends, plant, opts(), faults).unwrap();
    let stop = Arc::new(AtomicBool::new(false));
    let rounds = Arc::new(AtomicU64::new(0));
    let polls = Arc::new(AtomicU64::new(0));
    let (flag, done, polled) = (stop.clone(), rounds.clone(), polls.clone());
    let robot = std::thread::spawn(move || {
        let t0 = Instant::now();
        while !flag.load(Ordering::Relaxed) {
            robot.poll(t0.elapsed().as_nanos() as u64).unwrap();
            done.store(robot.rounds(), Ordering::Release);
            polled.fetch_add(1, Ordering::Release);
            std::thread::sleep(Duration::from_micros(20));
        }
        robot
    });
    let mut master = CanBus::new(cfg, master_ends).unwrap();
    master.bring_up_poll = Duration::from_micros(100);
    master.bring_up().unwrap();
    Loop {
        master,
        stop,
        rounds,
        polls,
        robot,
    }
}

fn command(tau: [f64; 2], mode: CommandMode) -> JointCommand {
    let mut t = [0.0; MAX_DOF];
    t[..2].copy_from_slice(&tau);
    JointCommand {
        seq: 1,
        stamp_ns: 0,
        state_seq: 0,
        dof: 2,
        mode: mode as u32,
        tau: t,
    }
}

impl Loop {
    /// The next state, or `None` when none comes within `wait`.
    fn state(&mut self, wait: Duration) -> Option<JointState> {
        let t0 = Instant::now();
        loop {
            if let Some(s) = self.master.poll(0).unwrap() {
                return Some(s);
            }
            if t0.elapsed() > wait {
                return None;
            }
            std::thread::sleep(Duration::from_micros(20));
        }
    }

    fn finish(self) -> CanRobot<2, MemoryEndpoint> {
        self.stop.store(true, Ordering::Relaxed);
        self.robot.join().unwrap()
    }
}

const WAIT: Duration = Duration::from_secs(5);

/// An open-loop torque schedule with values the CiA 402 ‰ encoding carries exactly.
fn schedule(k: usize) -> [f64; 2] {
    let k = k as f64;
    [
        (4.0 * (k / 13.0).sin()).round() + 2.0,
        (3.0 * (k / 7.0).cos()).round(),
    ]
}

/// What the drive applies for `tau` (joint side): the wire's quantization.
fn on_the_wire(protocol: ProtocolKind, tau: [f64; 2]) -> [f64; 2] {
    let cfg = config(protocol);
    std::array::from_fn(|j| {
        let s = cfg.joints[j].scaling;
        match protocol {
            ProtocolKind::Cia402 => s.torque_nm(s.torque_permille(tau[j]).unwrap()),
            ProtocolKind::Mit => {
                let dir = f64::from(s.direction);
                let motor = dir * tau[j] / s.counts_per_rad;
                let f = mit::encode_command(1, &mit::MitCommand::torque(motor), &LIMITS).unwrap();
                let Ok(MitFrame::Command(c)) = mit::decode_actuator_frame(&f, &LIMITS) else {
                    unreachable!()
                };
                dir * c.t_ff * s.counts_per_rad
            }
        }
    })
}

/// Position and velocity resolution of the answers (joint side, both joints' worst).
fn resolution(protocol: ProtocolKind) -> (f64, f64) {
    match protocol {
        ProtocolKind::Cia402 => (0.5 / CPR + 1e-12, 0.5 / CPR + 1e-12),
        ProtocolKind::Mit => (
            (LIMITS.p_max - LIMITS.p_min) / 65535.0,
            (LIMITS.v_max - LIMITS.v_min) / 4095.0,
        ),
    }
}

#[test]
fn lockstep_answers_carry_the_state_the_round_produced() {
    for protocol in [ProtocolKind::Cia402, ProtocolKind::Mit] {
        let mut l = start(protocol, CanFaults::default());
        let mut reference = Plant::new(two_link(), Q0, [0.0; 2]);
        let (tol_q, tol_qd) = resolution(protocol);
        let steps = 150;
        for k in 0..=steps {
            let s = l.state(WAIT).expect("a state every round");
            for j in 0..2 {
                let (dq, dqd) = (
                    (s.q[j] - reference.q[j]).abs(),
                    (s.qd[j] - reference.qd[j]).abs(),
                );
                assert!(
                    dq <= tol_q && dqd <= tol_qd,
                    "{protocol:?} round {k} joint {j}: state ({}, {}) vs x_{k} = ({}, {})",
                    s.q[j],
                    s.qd[j],
                    reference.q[j],
                    reference.qd[j]
                );
            }
            if k == steps {
                break;
            }
            let tau = schedule(k);
            l.master.send(&command(tau, CommandMode::Torque)).unwrap();
            reference
                .step(&on_the_wire(protocol, tau), PERIOD_S, SUBSTEPS)
                .unwrap();
        }
        let robot = l.finish();
        assert_eq!(robot.periods(), steps as u64, "{protocol:?}");
        assert!(!robot.brakes_engaged());
        // The plant itself is the reference, bit for bit (same torques, same integrator).
        assert_eq!(robot.plant().q, reference.q, "{protocol:?}");
    }
}

#[test]
fn brakes_hold_until_the_first_torque_and_after_the_safe_state() {
    for protocol in [ProtocolKind::Cia402, ProtocolKind::Mit] {
        let mut l = start(protocol, CanFaults::default());
        let (tol_q, tol_qd) = resolution(protocol);
        for _ in 0..5 {
            let s = l.state(WAIT).unwrap();
            assert!((s.q[0] - Q0[0]).abs() <= tol_q && s.qd[0].abs() <= tol_qd);
            l.master
                .send(&command([0.0; 2], CommandMode::ZeroTorque))
                .unwrap();
        }
        let s = l.state(WAIT).unwrap();
        assert!(
            (s.q[0] - Q0[0]).abs() <= tol_q,
            "{protocol:?}: moved before a torque"
        );
        l.master
            .send(&command([1.0, 0.0], CommandMode::Torque))
            .unwrap();
        let moving = l.state(WAIT).unwrap();
        assert!(
            moving.qd[0] != 0.0,
            "{protocol:?}: gravity acts once released"
        );
        let before = l.rounds.load(Ordering::Acquire);
        l.master.safe_state();
        // Let the robot take the safe-state round (and the frames after it).
        let t0 = Instant::now();
        while l.rounds.load(Ordering::Acquire) == before {
            assert!(t0.elapsed() < WAIT, "{protocol:?}: no safe-state round");
            std::thread::sleep(Duration::from_micros(20));
        }
        // Everything the master sent is queued by now: two more polls take it all.
        let p = l.polls.load(Ordering::Acquire);
        while l.polls.load(Ordering::Acquire) < p + 2 {
            std::thread::sleep(Duration::from_micros(20));
        }
        let robot = l.finish();
        assert!(robot.brakes_engaged(), "{protocol:?}");
        assert_eq!(robot.plant().qd, [0.0; 2]);
        // CiA 402: the quick stop takes the drives out of operation before the SYNC; MIT: the
        // safe-state round's zero torque is one more period, then exit motor mode.
        let periods = if protocol == ProtocolKind::Mit { 2 } else { 1 };
        assert_eq!(robot.periods(), periods, "{protocol:?}");
    }
}

/// Runs `rounds` torque rounds; the states the runner got (None: no state that round). Each
/// round waits until the robot has completed it (its answers are then on the bus), so a
/// missing state is a dropped answer, not a slow machine.
fn run_rounds(l: &mut Loop, rounds: usize) -> Vec<Option<JointState>> {
    let mut got = Vec::new();
    // The first state (priming round), then one torque round per step.
    let mut s = l.state(WAIT);
    for _ in 0..rounds {
        got.push(s);
        let before = l.rounds.load(Ordering::Acquire);
        l.master
            .send(&command([2.0, 1.0], CommandMode::Torque))
            .unwrap();
        let t0 = Instant::now();
        while l.rounds.load(Ordering::Acquire) == before {
            assert!(t0.elapsed() < WAIT, "the robot did not complete a round");
            std::thread::sleep(Duration::from_micros(20));
        }
        s = l.master.poll(0).unwrap();
    }
    got.push(s);
    got
}

#[test]
fn faults_reach_the_runner_as_on_a_real_bus() {
    // Bring-up takes a few rounds (CiA 402: the 402 sequence); rounds are counted from it.
    for protocol in [ProtocolKind::Cia402, ProtocolKind::Mit] {
        // Frozen: the values of the freeze round, repeated.
        let mut l = start(
            protocol,
            CanFaults {
                freeze_after: Some(15),
                ..CanFaults::default()
            },
        );
        let got = run_rounds(&mut l, 30);
        let robot = l.finish();
        let last = got.last().unwrap().unwrap();
        let before = got[got.len() - 2].unwrap();
        assert_eq!((last.q, last.qd), (before.q, before.qd), "{protocol:?}");
        assert!(robot.fault_counts().frozen > 10);
        assert!(
            robot.plant().q != [last.q[0], last.q[1]],
            "the plant moves on"
        );

        // Stop answering: no state after the round.
        let mut l = start(
            protocol,
            CanFaults {
                stop_answering_after: Some(15),
                ..CanFaults::default()
            },
        );
        let got = run_rounds(&mut l, 20);
        let robot = l.finish();
        assert!(got.last().unwrap().is_none(), "{protocol:?}");
        assert!(got[..5].iter().all(Option::is_some));
        assert!(robot.fault_counts().unanswered > 0);

        // A burst of drops: exactly the burst's rounds go unanswered.
        let mut l = start(
            protocol,
            CanFaults {
                drop_burst: Some(RoundSpan { from: 12, len: 3 }),
                ..CanFaults::default()
            },
        );
        let got = run_rounds(&mut l, 25);
        let robot = l.finish();
        assert_eq!(
            got.iter().filter(|s| s.is_none()).count(),
            3,
            "{protocol:?}"
        );
        assert!(got.last().unwrap().is_some());
        assert_eq!(
            robot.fault_counts().dropped,
            3 * if protocol == ProtocolKind::Mit { 2 } else { 3 }
        );
    }
}

#[test]
fn drive_fault_cia402_emcy_mit_zero_torque() {
    // Joint 1's drive faults from round 12; 20 rounds, the robot and its last answer.
    let faulted = |protocol| {
        let mut l = start(
            protocol,
            CanFaults {
                drive_fault: Some((1, 12)),
                ..CanFaults::default()
            },
        );
        let got = run_rounds(&mut l, 20);
        (l.finish(), got.last().unwrap().unwrap())
    };
    let (robot, s) = faulted(ProtocolKind::Cia402);
    assert_ne!(s.status & status::DRIVE_FAULT, 0);
    assert_eq!(s.fault_mask, 0b10);
    assert_eq!(s.fault_code, u32::from(INJECTED_FAULT_CODE));
    assert!(robot.fault_counts().drive_fault_rounds > 0);

    let (robot, s) = faulted(ProtocolKind::Mit);
    // MIT has no fault message: the reply's applied torque is zero, the other joint's is not.
    let step = (LIMITS.t_max - LIMITS.t_min) / 4095.0 * 2.0;
    assert!(s.tau_measured[1].abs() < step, "{}", s.tau_measured[1]);
    assert!(s.tau_measured[0].abs() > 1.0);
    assert!(!robot.in_operation(1, 0) && robot.in_operation(0, 0));
}

#[test]
fn the_config_must_match_the_robot() {
    let plant = || Plant::new(two_link(), Q0, [0.0; 2]);
    let ends = |n: usize| {
        let w = MemoryBus::new();
        (0..n).map(|_| w.endpoint()).collect::<Vec<_>>()
    };
    let mut cfg = config(ProtocolKind::Cia402);
    let e = CanRobot::new(&cfg, ends(1), plant(), opts(), CanFaults::default())
        .err()
        .unwrap();
    assert!(
        e.to_string().contains("1 sockets for 2 configured buses"),
        "{e}"
    );
    let e = CanRobot::new(
        &cfg,
        ends(2),
        plant(),
        opts(),
        CanFaults {
            drive_fault: Some((2, 1)),
            ..CanFaults::default()
        },
    )
    .err()
    .unwrap();
    assert!(e.to_string().contains("joint 2"), "{e}");
    cfg.joints.pop();
    let e = CanRobot::new(&cfg, ends(2), plant(), opts(), CanFaults::default())
        .err()
        .unwrap();
    assert!(
        e.to_string()
            .contains("1 joints configured, the robot has 2"),
        "{e}"
    );
    cfg.joints.clear();
    let e = CanRobot::new(&cfg, ends(2), plant(), opts(), CanFaults::default())
        .err()
        .unwrap();
    assert!(format!("{e:#}").contains("can.joints"), "{e:#}");
}

/// The runner's first MIT round reaching the robot in pieces (one bus drained before the other
/// bus's command was sent) is still one round, answered once every joint has its command.
#[test]
fn a_round_arriving_in_pieces_is_one_round() {
    let cfg = config(ProtocolKind::Mit);
    let wires: Vec<MemoryBus> = cfg.buses.iter().map(|_| MemoryBus::new()).collect();
    let robot_ends = wires.iter().map(MemoryBus::endpoint).collect();
    let mut master: Vec<MemoryEndpoint> = wires.iter().map(MemoryBus::endpoint).collect();
    let plant = Plant::new(two_link(), Q0, [0.0; 2]);
    let mut robot = CanRobot::new(&cfg, robot_ends, plant, opts(), CanFaults::default()).unwrap();
    let cmd = |m: u32| mit::encode_command(m, &mit::MitCommand::torque(0.0), &LIMITS).unwrap();
    master[0].send(&cmd(1)).unwrap();
    assert_eq!(robot.poll(0).unwrap(), 0, "half a round");
    assert!(master[0].try_recv().unwrap().is_none(), "no reply yet");
    master[1].send(&cmd(2)).unwrap();
    assert_eq!(robot.poll(0).unwrap(), 1);
    for m in &mut master {
        assert!(m.try_recv().unwrap().is_some(), "one reply per joint");
    }
}
