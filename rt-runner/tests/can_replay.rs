//! Replay of a recorded bus capture (`tests/data/cia402_two_buses.log`, `candump -L` format)
//! through the transport, and the capture checks on it.
//!
//! The log was recorded from the emulated drives (`EmulatedBus::capture`) — 5 ms of a classic
//! bus with nodes 1, 2 and an FD bus with node 3 — plus hand-added malformed lines (wrong DLC,
//! unknown id, error frame, remote frame). Regenerate the recorded part with
//! `TOPTRACK_REGEN_CAN_LOG=1 cargo test -p toptrack-rt --test can_replay regenerate`.

use toptrack_rt::bus::Bus;
use toptrack_rt::bus::can::CanBus;
use toptrack_rt::bus::can::capture::{self, Violation};
use toptrack_rt::bus::can::cia402::{Cia402State, Scaling};
use toptrack_rt::bus::can::config::{BusConfig, CanConfig, JointConfig, ProtocolKind};
use toptrack_rt::bus::can::emu_cia402::{DriveEmuConfig, EmulatedCia402Drive};
use toptrack_rt::bus::can::frames::{parse_candump_line, write_candump_line};
use toptrack_rt::bus::can::io::{EmulatedBus, EmulatedDevice, ReplaySocket};
use toptrack_rt::messages::{CommandMode, JointCommand, MAX_DOF};

const LOG: &str = include_str!("data/cia402_two_buses.log");
const MS: u64 = 1_000_000;

fn config() -> CanConfig {
    let bus = |n: &str, fd: bool| BusConfig {
        interface: n.into(),
        fd,
        bitrate: 1_000_000,
        data_bitrate: None,
    };
    let joint = |iface: &str, node: u8| JointConfig {
        interface: iface.into(),
        protocol: ProtocolKind::Cia402,
        node,
        scaling: Scaling {
            counts_per_rad: 1000.0,
            rated_torque_nm: 10.0,
            direction: 1,
            offset_rad: 0.0,
        },
        host_id: 0,
        mit_limits: None,
    };
    CanConfig {
        buses: vec![bus("vcan0", false), bus("vcan1", true)],
        joints: vec![joint("vcan0", 1), joint("vcan0", 2), joint("vcan1", 3)],
        heartbeat_timeout_ms: 0,
        drive_heartbeat_ms: 10,
        cycle_us: 1000,
        sync_window_us: 500,
        sdo_timeout_ms: 100,
        enable_timeout_ms: 1000,
        rx_budget: 256,
    }
}

#[test]
fn every_line_parses() {
    let n = LOG.lines().filter(|l| !l.trim().is_empty()).count();
    assert!(n > 40, "{n}");
    for (i, l) in LOG
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
    {
        parse_candump_line(l).unwrap_or_else(|e| panic!("line {}: {e}", i + 1));
    }
}

#[test]
fn replay_through_the_transport() {
    let socks = vec![
        ReplaySocket::from_candump(LOG, "vcan0").unwrap(),
        ReplaySocket::from_candump(LOG, "vcan1").unwrap(),
    ];
    let mut bus = CanBus::new(config(), socks).unwrap();
    let mut states = Vec::new();
    for k in 1..=8u64 {
        for s in bus.sockets_mut() {
            s.advance_to(k * 1000);
        }
        if let Some(s) = bus.poll(k * MS).unwrap() {
            states.push(s);
        }
    }
    assert!(bus.sockets_mut().iter().all(|s| s.remaining() == 0));
    assert_eq!(states.len(), 5, "one state per recorded cycle");
    for (i, s) in states.iter().enumerate() {
        assert_eq!(s.seq, i as u64 + 1);
        assert_eq!(s.status, 0);
        // the recording's plant: joint j at (j+1)·100·cycle counts, velocity −(j+1)·10 counts/s
        for j in 0..3 {
            let c = (i as f64 + 1.0) * 100.0 * (j as f64 + 1.0);
            assert!(
                (s.q[j] - c / 1000.0).abs() < 1e-12,
                "cycle {i} joint {j}: {}",
                s.q[j]
            );
            assert!((s.qd[j] + (j as f64 + 1.0) * 0.01).abs() < 1e-12);
        }
    }
    for j in 0..3 {
        assert_eq!(bus.drive_state(j), Some(Cia402State::OperationEnabled));
    }
    let c0 = bus.counters(0);
    // the master's own RPDO/SYNC frames and one foreign id are "unknown" to a master
    assert_eq!((c0.bad_dlc, c0.error_frames, c0.remote_frames), (1, 1, 1));
    assert_eq!(c0.unknown_ids, 5 * 3 + 1);
    assert_eq!(bus.counters(1).unknown_ids, 5 * 2);
}

#[test]
fn capture_checks_on_the_recording() {
    let recs: Vec<_> = LOG
        .lines()
        .filter(|l| !l.trim().is_empty())
        .map(|l| parse_candump_line(l).unwrap())
        .collect();
    let r = capture::check_cia402(recs.iter().copied(), "vcan0", &[1, 2], &[200, 200]);
    assert_eq!((r.cycles, r.commands, r.violations), (5, 10, 0), "{r:?}");
    assert_eq!(r.max_abs_torque, 150);
    let r = capture::check_cia402(recs.iter().copied(), "vcan0", &[1, 2], &[100, 100]);
    assert!(matches!(
        r.first,
        Some((_, Violation::TorqueOutOfLimit { value: 150, .. }))
    ));
    let r = capture::check_cia402(recs.iter().copied(), "vcan1", &[3], &[200]);
    assert_eq!((r.cycles, r.commands, r.violations), (5, 5, 0));
}

/// Writes the recorded part of the log (not run by default).
#[test]
fn regenerate() {
    if std::env::var("TOPTRACK_REGEN_CAN_LOG").is_err() {
        return;
    }
    let drive = |node, fd| {
        EmulatedDevice::Cia402(EmulatedCia402Drive::new(DriveEmuConfig {
            node,
            rpdo_timeout_ns: 10 * MS,
            fd,
        }))
    };
    let mut wires = [
        EmulatedBus::new(vec![drive(1, false), drive(2, false)]),
        EmulatedBus::new(vec![drive(3, true)]),
    ];
    // bring-up over shared handles, then record 5 cycles
    let shared: Vec<_> = wires.iter().cloned().map(EmulatedBus::shared).collect();
    let mut master = CanBus::new(config(), shared.clone()).unwrap();
    master.bring_up_poll = std::time::Duration::ZERO;
    master.bring_up().unwrap();
    for (w, s) in wires.iter_mut().zip(&shared) {
        *w = s.with(|b| b.clone());
        w.capture = Some(Vec::new());
        w.log.clear();
    }
    let mut master = CanBus::new(config(), wires.to_vec()).unwrap();
    for k in 1..=5u64 {
        let t = k * MS;
        for (b, w) in master.sockets_mut().iter_mut().enumerate() {
            w.now_ns = t;
            for (d, dev) in w.devices.iter_mut().enumerate() {
                if let EmulatedDevice::Cia402(dr) = dev {
                    let j = (b * 2 + d) as i32 + 1;
                    dr.set_actual(k as i32 * 100 * j, -10 * j);
                }
            }
        }
        let mut tau = [0.0; MAX_DOF];
        tau[..3].copy_from_slice(&[1.5, -0.5, 1.0]);
        master
            .send(&JointCommand {
                seq: k,
                stamp_ns: t,
                state_seq: 0,
                dof: 3,
                mode: CommandMode::Torque as u32,
                tau,
            })
            .unwrap();
        master.poll(t).unwrap();
    }
    // interleave the buses by time, keeping each bus's wire order; 10 µs between lines
    let mut frames: Vec<(u64, usize, usize)> = Vec::new();
    for (b, w) in master.sockets_mut().iter().enumerate() {
        for (i, (t, _)) in w.capture.as_ref().unwrap().iter().enumerate() {
            frames.push((*t, b, i));
        }
    }
    frames.sort_by_key(|&(t, b, i)| (t, b, i));
    let mut out = String::new();
    let mut last_t = 0;
    let mut k = 0;
    for (t, b, i) in frames {
        if t != last_t {
            last_t = t;
            k = 0;
        }
        let f = master.sockets_mut()[b].capture.as_ref().unwrap()[i].1;
        write_candump_line(
            &mut out,
            1_765_000_000_000_000 + t / 1000 + 10 * k,
            &format!("vcan{b}"),
            &f,
        )
        .unwrap();
        out.push('\n');
        k += 1;
    }
    // malformed traffic, by hand
    out.push_str("(1765000000.005500) vcan0 181#0102\n");
    out.push_str("(1765000000.005600) vcan0 3FF#DEADBEEF\n");
    out.push_str("(1765000000.005700) vcan0 20000004#0000000000000000\n");
    out.push_str("(1765000000.005800) vcan0 181#R\n");
    std::fs::write(
        concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/tests/data/cia402_two_buses.log"
        ),
        out,
    )
    .unwrap();
}
