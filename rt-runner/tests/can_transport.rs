//! The CAN transport ([`CanBus`]) against emulated drives on in-process buses: bring-up (SDO,
//! NMT, 402 sequence, MIT motor mode), cyclic exchange on three buses (classic CiA 402, FD CiA
//! 402, MIT), and the safety-relevant cases: EMCY fault, bus-off, interface down, heartbeat loss,
//! malformed traffic (counted, ignored), NaN torque, safe state, the drives' own timeout.

use toptrack_rt::bus::can::CanBus;
use toptrack_rt::bus::can::cia402::{self, Cia402State, NmtCommand, NmtState, Scaling};
use toptrack_rt::bus::can::config::{BusConfig, CanConfig, JointConfig, ProtocolKind};
use toptrack_rt::bus::can::emu_cia402::{DriveEmuConfig, EmulatedCia402Drive};
use toptrack_rt::bus::can::emu_mit::EmulatedMitActuator;
use toptrack_rt::bus::can::frames::{CanFrame, ERR_CLASS_BUSOFF, ERR_CLASS_CRTL, RxFrame};
use toptrack_rt::bus::can::io::{CanIo, EmulatedBus, EmulatedDevice, IoError, SharedBus};
use toptrack_rt::bus::can::mit::MitLimits;
use toptrack_rt::bus::{Bus, BusError};
use toptrack_rt::messages::{CommandMode, JointCommand, MAX_DOF, status};

const MS: u64 = 1_000_000;
const RATED: [f64; 5] = [100.0, 50.0, 20.0, 1.0, 1.0];
const DIR: [i8; 5] = [-1, 1, 1, 1, -1];
const CPR: [f64; 5] = [1000.0, 2000.0, 500.0, 6.0, 9.0];

fn joint(iface: &str, protocol: ProtocolKind, node: u8, i: usize) -> JointConfig {
    JointConfig {
        interface: iface.into(),
        protocol,
        node,
        scaling: Scaling {
            counts_per_rad: CPR[i],
            rated_torque_nm: RATED[i],
            direction: DIR[i],
            offset_rad: 0.1 * i as f64,
        },
        host_id: 0,
        mit_limits: None,
    }
}

fn config() -> CanConfig {
    let bus = |n: &str, fd: bool| BusConfig {
        interface: n.into(),
        fd,
        bitrate: 1_000_000,
        data_bitrate: None,
    };
    CanConfig {
        buses: vec![bus("vcan0", false), bus("vcan1", true), bus("vcan2", false)],
        joints: vec![
            joint("vcan0", ProtocolKind::Cia402, 1, 0),
            joint("vcan0", ProtocolKind::Cia402, 2, 1),
            joint("vcan1", ProtocolKind::Cia402, 3, 2),
            joint("vcan2", ProtocolKind::Mit, 1, 3),
            joint("vcan2", ProtocolKind::Mit, 2, 4),
        ],
        heartbeat_timeout_ms: 50,
        drive_heartbeat_ms: 10,
        cycle_us: 1000,
        sync_window_us: 500,
        sdo_timeout_ms: 100,
        enable_timeout_ms: 1000,
        rx_budget: 256,
    }
}

fn drive(node: u8, fd: bool) -> EmulatedDevice {
    EmulatedDevice::Cia402(EmulatedCia402Drive::new(DriveEmuConfig {
        node,
        rpdo_timeout_ns: 10 * MS,
        fd,
    }))
}

struct Rig {
    bus: CanBus<SharedBus>,
    wires: Vec<SharedBus>,
    t: u64,
}

/// The three buses with their drives, powered on (boot-up messages queued).
fn powered_wires() -> Vec<SharedBus> {
    let wires = vec![
        EmulatedBus::new(vec![drive(1, false), drive(2, false)]).shared(),
        EmulatedBus::new(vec![drive(3, true)]).shared(),
        EmulatedBus::new(vec![
            EmulatedDevice::Mit(EmulatedMitActuator::new(
                1,
                0,
                MitLimits::MINI_CHEETAH,
                10 * MS,
            )),
            EmulatedDevice::Mit(EmulatedMitActuator::new(
                2,
                0,
                MitLimits::MINI_CHEETAH,
                10 * MS,
            )),
        ])
        .shared(),
    ];
    for w in &wires {
        w.with(|b| b.tick(0)); // power-on: boot-up messages
    }
    wires
}

fn rig() -> Rig {
    let wires = powered_wires();
    let mut bus = CanBus::new(config(), wires.clone()).unwrap();
    bus.bring_up_poll = std::time::Duration::ZERO;
    bus.bring_up().unwrap();
    Rig { bus, wires, t: 0 }
}

fn cmd(tau: [f64; 5], mode: CommandMode) -> JointCommand {
    let mut t = [0.0; MAX_DOF];
    t[..5].copy_from_slice(&tau);
    JointCommand {
        seq: 1,
        stamp_ns: 0,
        state_seq: 0,
        dof: 5,
        mode: mode as u32,
        tau: t,
    }
}

impl Rig {
    /// One 1 ms cycle: devices tick, command out (RPDOs/commands + SYNC), state in.
    fn cycle(
        &mut self,
        c: &JointCommand,
    ) -> Result<Option<toptrack_rt::messages::JointState>, BusError> {
        self.t += MS;
        for w in &self.wires {
            w.with(|b| b.tick(self.t));
        }
        self.bus.send(c)?;
        self.bus.poll(self.t)
    }

    fn cia(&self, bus: usize, k: usize) -> EmulatedCia402Drive {
        self.wires[bus].with(|b| match &b.devices[k] {
            EmulatedDevice::Cia402(d) => d.clone(),
            EmulatedDevice::Mit(_) => unreachable!(),
        })
    }

    fn mit(&self, k: usize) -> EmulatedMitActuator {
        self.wires[2].with(|b| match &b.devices[k] {
            EmulatedDevice::Mit(d) => d.clone(),
            EmulatedDevice::Cia402(_) => unreachable!(),
        })
    }
}

#[test]
fn bring_up_configures_and_enables_every_drive() {
    let r = rig();
    for (bus, k) in [(0, 0), (0, 1), (1, 0)] {
        let d = r.cia(bus, k);
        assert_eq!(d.state(), Cia402State::OperationEnabled);
        assert_eq!(d.object(0x6060, 0), Some(10), "mode CST");
        assert_eq!(d.object(0x1017, 0), Some(10), "heartbeat producer time");
    }
    assert_eq!(r.cia(0, 1).rated_torque_nm(), 50.0);
    assert!(r.mit(0).motor_mode() && r.mit(1).motor_mode());
    for j in 0..3 {
        assert_eq!(r.bus.drive_state(j), Some(Cia402State::OperationEnabled));
    }
}

/// The runner sends nothing while it waits for its first state, and drives answer only a
/// command round: bring-up's closing zero-torque round leaves a complete state for the first poll.
#[test]
fn first_poll_after_bring_up_has_a_state() {
    let mut r = rig();
    let s = r
        .bus
        .poll(MS)
        .unwrap()
        .expect("a complete state right after bring-up");
    assert_eq!(s.dof, 5);
    assert_eq!(s.status, 0, "healthy drives: no fault, all enabled");
    assert!(r.bus.poll(2 * MS).unwrap().is_none(), "never repeated");
}

/// A drive's socket on which the heartbeat the drive sent just before it received NMT *start*
/// (so it still says *pre-operational*) arrives after the start command: the race between a
/// drive's heartbeat producer and the master's NMT start on a real bus.
struct HeartbeatRacesNmtStart(SharedBus);

impl CanIo for HeartbeatRacesNmtStart {
    fn send(&mut self, f: &CanFrame) -> Result<(), IoError> {
        if let Ok((NmtCommand::Start, node)) = cia402::decode_nmt(f) {
            let hb = cia402::heartbeat_frame(node, NmtState::PreOperational);
            self.0.with(|b| b.inject(RxFrame::Data(hb)));
        }
        self.0.send(f)
    }
    fn try_recv(&mut self) -> Result<Option<RxFrame>, IoError> {
        self.0.try_recv()
    }
}

/// Bring-up takes every CiA 402 drive to *Operation enabled*, which a drive reaches only through
/// RPDOs, i.e. in NMT *operational*: a heartbeat from before NMT start must not mark the drive
/// as not enabled afterwards (the runner stops on `NOT_ENABLED`, and the next heartbeat may be
/// a heartbeat period away).
#[test]
fn a_heartbeat_from_before_nmt_start_does_not_mark_a_healthy_drive_not_enabled() {
    let sockets = powered_wires()
        .into_iter()
        .map(HeartbeatRacesNmtStart)
        .collect();
    let mut bus = CanBus::new(config(), sockets).unwrap();
    bus.bring_up_poll = std::time::Duration::ZERO;
    bus.bring_up().unwrap();
    let s = bus.poll(MS).unwrap().expect("a state after bring-up");
    assert_eq!(
        s.status, 0,
        "pre-start heartbeat taken for the current NMT state"
    );
}

#[test]
fn cyclic_exchange_scales_and_orders_frames() {
    let mut r = rig();
    // plant positions: joint 0 at 500 counts, joint 3 (MIT) at 1.2 motor rad
    r.wires[0].with(|b| {
        if let EmulatedDevice::Cia402(d) = &mut b.devices[0] {
            d.set_actual(500, -1000);
        }
    });
    r.wires[2].with(|b| {
        if let EmulatedDevice::Mit(d) = &mut b.devices[0] {
            d.set_actual(1.2, 0.6);
        }
    });
    let tau = [12.3, -4.0, 1.5, 0.9, -0.3];
    // first cycle: the TPDOs answer this cycle's SYNC, MIT answers each command
    let s = r
        .cycle(&cmd(tau, CommandMode::Torque))
        .unwrap()
        .expect("state assembled");
    assert_eq!((s.seq, s.dof, s.status), (1, 5, 0));
    assert!((s.q[0] - (-0.5 + 0.0)).abs() < 1e-12, "{}", s.q[0]); // dir −1 · 500/1000 + 0
    assert!((s.qd[0] - 1.0).abs() < 1e-12);
    assert!((s.q[3] - (1.2 / 6.0 + 0.3)).abs() < 1e-3, "{}", s.q[3]);
    // no new frames → no invented state
    assert_eq!(r.bus.poll(r.t).unwrap(), None);
    // torques on the wire: joint torque = dir · applied drive torque
    for (bus, k, j) in [(0, 0, 0), (0, 1, 1), (1, 0, 2)] {
        let applied = r.cia(bus, k).applied_torque_nm() * f64::from(DIR[j]);
        assert!(
            (applied - tau[j]).abs() <= RATED[j] / 1000.0 * 0.5 + 1e-9,
            "joint {j}: {applied}"
        );
    }
    for (k, j) in [(0, 3), (1, 4)] {
        let motor = r.mit(k).applied_torque_nm(r.t);
        let joint_tau = motor * f64::from(DIR[j]) * CPR[j];
        assert!(
            (joint_tau - tau[j]).abs() < 0.01 * CPR[j],
            "joint {j}: {joint_tau}"
        );
    }
    // frame order on a CiA 402 bus: RPDOs, then SYNC, once per cycle
    let log = r.wires[0].with(|b| b.log.clone());
    let last: Vec<u32> = log[log.len() - 3..].iter().map(|f| f.id).collect();
    assert_eq!(last, vec![0x201, 0x202, 0x080]);
    // FD bus sent FD frames
    assert!(r.wires[1].with(|b| b.log.last().copied()).unwrap().id == 0x080);
    let fd_rpdo = r.wires[1]
        .with(|b| b.log.iter().rev().find(|f| f.id == 0x203).copied())
        .unwrap();
    assert!(fd_rpdo.fd);
    for _ in 0..10 {
        assert!(r.cycle(&cmd(tau, CommandMode::Torque)).unwrap().is_some());
    }
}

#[test]
fn malformed_traffic_is_counted_and_ignored() {
    let mut r = rig();
    let tau = [0.0; 5];
    r.cycle(&cmd(tau, CommandMode::Torque)).unwrap().unwrap();
    r.wires[0].with(|b| {
        b.inject(RxFrame::Data(CanFrame::new(0x181, &[1, 2, 3]).unwrap())); // TPDO1, wrong DLC
        b.inject(RxFrame::Data(CanFrame::new(0x123, &[0; 8]).unwrap())); // unknown id
        b.inject(RxFrame::Remote { id: 0x181, len: 6 });
        b.inject(RxFrame::Error {
            class: ERR_CLASS_CRTL,
            data: [0; 8],
        }); // not bus-off
        for i in 0..100u32 {
            b.inject(RxFrame::Data(
                CanFrame::new(0x400 + (i % 64), &[0xAA; 8]).unwrap(),
            )); // flood
        }
    });
    let s = r
        .cycle(&cmd(tau, CommandMode::Torque))
        .unwrap()
        .expect("tracking unaffected");
    assert_eq!(s.status, 0);
    let c = r.bus.counters(0);
    assert_eq!(
        (c.bad_dlc, c.unknown_ids, c.remote_frames, c.error_frames),
        (1, 101, 1, 1)
    );
    assert!(r.cycle(&cmd(tau, CommandMode::Torque)).unwrap().is_some());
}

#[test]
fn emcy_fault_is_reported_with_code_and_mask() {
    let mut r = rig();
    r.cycle(&cmd([0.0; 5], CommandMode::Torque))
        .unwrap()
        .unwrap();
    r.wires[0].with(|b| {
        let mut out = Vec::new();
        if let EmulatedDevice::Cia402(d) = &mut b.devices[1] {
            d.inject_fault(0x2310, &mut out);
        }
        for f in out {
            b.inject(RxFrame::Data(f));
        }
    });
    let s = r
        .cycle(&cmd([0.0; 5], CommandMode::Torque))
        .unwrap()
        .unwrap();
    assert_ne!(s.status & status::DRIVE_FAULT, 0);
    assert_eq!(s.fault_mask, 0b10);
    assert_eq!(s.fault_code, 0x2310);
    assert_ne!(s.status & status::NOT_ENABLED, 0);
    assert_eq!(r.bus.drive_state(1), Some(Cia402State::Fault));
    assert_eq!(r.bus.counters(0).emcy, 1);
}

#[test]
fn bus_off_and_interface_down_are_a_lost_bus() {
    let mut r = rig();
    r.cycle(&cmd([0.0; 5], CommandMode::Torque))
        .unwrap()
        .unwrap();
    r.wires[1].with(|b| {
        b.inject(RxFrame::Error {
            class: ERR_CLASS_BUSOFF,
            data: [0; 8],
        })
    });
    assert_eq!(
        r.cycle(&cmd([0.0; 5], CommandMode::Torque)),
        Err(BusError::Lost)
    );

    let mut r = rig();
    r.cycle(&cmd([0.0; 5], CommandMode::Torque))
        .unwrap()
        .unwrap();
    r.wires[2].with(|b| b.fault.down = true);
    assert_eq!(
        r.cycle(&cmd([0.0; 5], CommandMode::Torque)),
        Err(BusError::Lost)
    );
}

#[test]
fn silent_drive_starves_state_then_heartbeat_loss_is_a_lost_bus() {
    let mut r = rig();
    for _ in 0..20 {
        r.cycle(&cmd([0.0; 5], CommandMode::Torque))
            .unwrap()
            .unwrap();
    }
    r.wires[1].with(|b| b.fault.mute = true);
    let mut lost_at = None;
    for k in 1..=80 {
        match r.cycle(&cmd([0.0; 5], CommandMode::Torque)) {
            Ok(s) => assert!(s.is_none(), "no state without joint 2's TPDO (cycle {k})"),
            Err(e) => {
                assert_eq!(e, BusError::Lost);
                lost_at = Some(k);
                break;
            }
        }
    }
    // heartbeat every 10 ms, timeout 50 ms → lost between 50 and 61 cycles after the last one
    let k = lost_at.expect("heartbeat loss detected");
    assert!((40..=61).contains(&k), "{k}");
}

#[test]
fn nan_torque_and_safe_state() {
    let mut r = rig();
    r.cycle(&cmd(
        [f64::NAN, 1.0, 1.0, f64::INFINITY, 0.0],
        CommandMode::Torque,
    ))
    .unwrap();
    assert_eq!(
        r.cia(0, 0).applied_torque_permille(),
        0,
        "NaN → zero torque"
    );
    assert!(
        r.mit(0).applied_torque_nm(r.t).abs() < 0.01,
        "∞ → zero torque"
    );
    r.cycle(&cmd([5.0; 5], CommandMode::ZeroTorque)).unwrap();
    assert_eq!(r.cia(0, 1).applied_torque_permille(), 0);
    assert_eq!(r.cia(0, 1).state(), Cia402State::OperationEnabled);
    r.bus.safe_state();
    for (bus, k) in [(0, 0), (0, 1), (1, 0)] {
        assert_eq!(r.cia(bus, k).state(), Cia402State::QuickStopActive);
        assert_eq!(r.cia(bus, k).applied_torque_permille(), 0);
    }
    assert!(!r.mit(0).motor_mode() && !r.mit(1).motor_mode());
}

#[test]
fn runner_gone_drives_time_out_to_their_safe_state() {
    let mut r = rig();
    r.cycle(&cmd([10.0, 10.0, 10.0, 0.5, 0.5], CommandMode::Torque))
        .unwrap();
    assert_ne!(r.cia(0, 0).applied_torque_permille(), 0);
    // no more commands; the devices keep ticking
    let t = r.t + 11 * MS;
    for w in &r.wires {
        w.with(|b| b.tick(t));
    }
    for (bus, k) in [(0, 0), (0, 1), (1, 0)] {
        let d = r.cia(bus, k);
        assert_eq!(d.state(), Cia402State::QuickStopActive);
        assert!(d.timed_out());
        assert_eq!(d.applied_torque_permille(), 0);
    }
    assert_eq!(r.mit(0).applied_torque_nm(t), 0.0);
}
