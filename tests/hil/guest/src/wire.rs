//! The bus capture: `candump -L` on every bus for the whole run, then the checks on what was on
//! the wire — protocol order and torque limits (toptrack-rt's `capture` checks), where the
//! scenario's fault was injected (a marker frame), when the safe state appeared, and the drives'
//! own timeout EMCY after the runner died.

use std::process::{Child, Command, Stdio};
use std::time::Duration;

use toptrack_rt::bus::can::capture::{self, CaptureReport};
use toptrack_rt::bus::can::cia402::{self, COB_EMCY, COB_RPDO1, COB_SYNC};
use toptrack_rt::bus::can::emu_cia402::EMCY_RPDO_TIMEOUT;
use toptrack_rt::bus::can::frames::{LogRecord, RxFrame, parse_candump_line};
use toptrack_rt::bus::can::mit::{self, MitFrame, MitLimits};

use crate::rig::{Protocol, Rig};

/// CAN id of the harness's marker frame, sent at the moment a runtime fault is injected, on the
/// bus where it is injected. No joint uses it, so the runner must ignore (and count) it.
pub const MARKER_ID: u32 = 0x7F0;

/// CiA 402 controlword of the safe state the runner commands (quick stop).
const CW_QUICK_STOP_SAFE: u16 = 0x0002;

/// A running `candump -L` on every bus of the rig.
pub struct Capture {
    child: Child,
    path: String,
}

impl Capture {
    /// Start candump (its stdout goes to `path`) and give it time to bind its sockets.
    ///
    /// # Errors
    /// candump missing or not startable.
    pub fn start(rig: &Rig, path: &str) -> Result<Self, String> {
        let out = std::fs::File::create(path).map_err(|e| format!("{path}: {e}"))?;
        let child = Command::new("candump")
            .args(["-L", "-D", "-d", "-r", "8388608"])
            .args(rig.buses.iter().map(|b| b.iface.as_str()))
            .stdout(out)
            .stderr(Stdio::null())
            .spawn()
            .map_err(|e| format!("cannot start candump (can-utils): {e}"))?;
        std::thread::sleep(Duration::from_millis(300));
        Ok(Self {
            child,
            path: path.into(),
        })
    }

    /// Let the last frames land, stop candump with SIGINT (it flushes its output) and read the
    /// capture.
    ///
    /// # Errors
    /// The capture file cannot be read.
    pub fn finish(mut self) -> Result<String, String> {
        std::thread::sleep(Duration::from_millis(200));
        // SAFETY: plain kill(2) on the pid of a child we spawned and have not reaped yet.
        unsafe {
            libc::kill(self.child.id() as libc::pid_t, libc::SIGINT);
        }
        let _ = self.child.wait();
        std::fs::read_to_string(&self.path).map_err(|e| format!("{}: {e}", self.path))
    }
}

/// What the capture shows.
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct WireReport {
    /// Records parsed.
    pub records: usize,
    /// Lines candump reported as dropped frames (`DROPCOUNT`) or that did not parse.
    pub capture_drops: usize,
    /// Frames the guest kernel's input backlog dropped during the scenario (the `dropped`
    /// column of `/proc/net/softnet_stat`, summed over CPUs, after less before): frames sent
    /// successfully that no socket received ([`kernel_backlog_drops`]).
    pub kernel_backlog_drops: u64,
    /// Records that candump wrote after a later-stamped one (see [`check`]).
    pub reordered: usize,
    /// The largest lag of a reordered record behind the newest stamp written before it \[µs\].
    pub max_reorder_us: u64,
    /// Command rounds per bus (SYNCs on CiA 402, commands to the first actuator on MIT).
    pub rounds: Vec<u32>,
    /// Per bus, the most frames the runner had to read in one round: frames not sent by the
    /// runner between two consecutive rounds (what its poll drains in one cycle).
    pub max_rx_per_round: Vec<u32>,
    /// Protocol violations per bus (order, one command per joint per round, torque limits).
    pub violations: Vec<u32>,
    /// The first violation, as text.
    pub first_violation: Option<String>,
    /// Largest |torque| on the wire as a fraction of its limit (≤ 1 when within limits).
    pub max_torque_ratio: f64,
    /// Rounds on bus 0 from the marker to the first safe-state command on the wire.
    pub safe_state_after_marker_rounds: Option<u32>,
    /// A safe-state command (quick stop / exit motor mode) appeared anywhere.
    pub safe_state_seen: bool,
    /// CiA 402: ms from the last RPDO to each drive's own timeout EMCY (0x8250), per joint.
    pub drive_timeout_emcy_ms: Vec<Option<f64>>,
    /// EMCY frames seen (any code).
    pub emcy_frames: u32,
}

fn is_safe_state(rec: &LogRecord<'_>, protocol: Protocol) -> bool {
    let RxFrame::Data(f) = rec.frame else {
        return false;
    };
    match protocol {
        Protocol::Cia402 => {
            (COB_RPDO1 + 1..COB_RPDO1 + 0x80).contains(&f.id)
                && cia402::decode_rpdo1(&f).is_ok_and(|(_, r)| r.controlword == CW_QUICK_STOP_SAFE)
        }
        Protocol::Mit => f.payload() == mit::EXIT_MOTOR_MODE,
    }
}

fn is_round(rec: &LogRecord<'_>, rig: &Rig, bus: usize) -> bool {
    let RxFrame::Data(f) = rec.frame else {
        return false;
    };
    if rec.iface != rig.buses[bus].iface {
        return false;
    }
    match rig.protocol {
        Protocol::Cia402 => f.id == COB_SYNC && f.len == 0,
        Protocol::Mit => {
            let first = rig.joints.iter().find(|j| j.bus == bus).map(|j| j.node);
            first.is_some_and(|m| f.std_id() == Some(u16::from(m)))
                && matches!(
                    mit::decode_actuator_frame(&f, &rig.mit_limits),
                    Ok(MitFrame::Command(_))
                )
        }
    }
}

/// Whether `f` on a bus is one the runner sends: SYNC, NMT, RPDO1 and SDO requests to the
/// bus's CiA 402 drives, commands (and motor-mode frames) to its MIT actuators.
fn sent_by_runner(f: &toptrack_rt::bus::can::frames::CanFrame, rig: &Rig, bus: usize) -> bool {
    let Some(id) = f.std_id().map(u32::from) else {
        return false;
    };
    rig.joints.iter().filter(|j| j.bus == bus).any(|j| {
        let node = u32::from(j.node);
        match rig.protocol {
            Protocol::Cia402 => {
                id == COB_SYNC
                    || id == cia402::COB_NMT
                    || id == COB_RPDO1 + node
                    || id == cia402::COB_SDO_RX + node
            }
            Protocol::Mit => id == node,
        }
    })
}

/// The most frames the runner had to read between two consecutive rounds on `bus` (time
/// order): every frame on the bus but its own.
fn max_rx_per_round(recs: &[LogRecord<'_>], rig: &Rig, bus: usize) -> u32 {
    let (mut max, mut n) = (0, 0);
    for r in recs.iter().filter(|r| r.iface == rig.buses[bus].iface) {
        if is_round(r, rig, bus) {
            max = max.max(n);
            n = 0;
            continue;
        }
        let mine = matches!(r.frame, RxFrame::Data(f) if sent_by_runner(&f, rig, bus));
        if !mine {
            n += 1;
        }
    }
    max.max(n)
}

/// Check a capture against the rig.
pub fn check(text: &str, rig: &Rig) -> WireReport {
    let mut recs = Vec::new();
    let mut rep = WireReport::default();
    for line in text.lines() {
        match parse_candump_line(line.trim()) {
            Ok(r) => recs.push(r),
            Err(_) if line.trim().is_empty() => {}
            Err(_) => rep.capture_drops += 1,
        }
    }
    rep.records = recs.len();
    // candump reads one frame per ready socket in turn and stamps each with its kernel receive
    // time (SO_TIMESTAMP). When it falls behind, its lines interleave the buses out of time
    // order: a quiet bus's frames come out ahead of a busy bus's backlog. What spans buses (the
    // marker on one, rounds counted on bus 0, the safe state on any) needs time order, so the
    // records are sorted by their stamps (stably: each socket's stamps already rise, and
    // records with equal stamps keep candump's order).
    let mut newest = 0;
    for r in &recs {
        if r.time_us < newest {
            rep.reordered += 1;
            rep.max_reorder_us = rep.max_reorder_us.max(newest - r.time_us);
        }
        newest = newest.max(r.time_us);
    }
    recs.sort_by_key(|r| r.time_us);
    for (b, bus) in rig.buses.iter().enumerate() {
        let on_bus: Vec<_> = rig.joints.iter().filter(|j| j.bus == b).collect();
        let nodes: Vec<u8> = on_bus.iter().map(|j| j.node).collect();
        let r: CaptureReport = match rig.protocol {
            Protocol::Cia402 => {
                let permille: Vec<i16> = on_bus
                    .iter()
                    .map(|j| (j.tau_max_nm / j.rated_torque_nm * 1000.0).floor() as i16)
                    .collect();
                let r = capture::check_cia402(recs.iter().copied(), &bus.iface, &nodes, &permille);
                let worst = on_bus
                    .iter()
                    .map(|j| j.tau_max_nm / j.rated_torque_nm * 1000.0)
                    .fold(f64::INFINITY, f64::min);
                rep.max_torque_ratio = rep
                    .max_torque_ratio
                    .max(f64::from(r.max_abs_torque) / worst);
                r
            }
            Protocol::Mit => {
                let max_nm: Vec<f64> = on_bus.iter().map(|j| j.tau_max_nm).collect();
                let r = capture::check_mit(
                    recs.iter().copied(),
                    &bus.iface,
                    &nodes,
                    &max_nm,
                    &rig.mit_limits,
                );
                // Per joint, against its own limit plus half a quantisation step (the capture
                // check's allowance: the 12-bit field cannot carry the limit exactly).
                let l = &rig.mit_limits;
                let half = MitLimits::step(l.t_min, l.t_max, 12) * 0.5 + 1e-9;
                for rec in recs.iter().filter(|r| r.iface == bus.iface) {
                    let RxFrame::Data(f) = rec.frame else {
                        continue;
                    };
                    let Some(j) = on_bus
                        .iter()
                        .find(|j| f.std_id() == Some(u16::from(j.node)))
                    else {
                        continue;
                    };
                    if let Ok(MitFrame::Command(c)) = mit::decode_actuator_frame(&f, l) {
                        rep.max_torque_ratio = rep
                            .max_torque_ratio
                            .max(c.t_ff.abs() / (j.tau_max_nm + half));
                    }
                }
                r
            }
        };
        rep.rounds.push(r.cycles);
        rep.max_rx_per_round.push(max_rx_per_round(&recs, rig, b));
        rep.violations.push(r.violations);
        if rep.first_violation.is_none()
            && let Some((at, v)) = r.first
        {
            rep.first_violation = Some(format!("{}: record {at}: {v:?}", bus.iface));
        }
    }
    rep.safe_state_seen = recs.iter().any(|r| is_safe_state(r, rig.protocol));
    if let Some(m) = recs
        .iter()
        .position(|r| matches!(r.frame, RxFrame::Data(f) if f.id == MARKER_ID))
    {
        let mut rounds = 0;
        for r in &recs[m..] {
            if is_safe_state(r, rig.protocol) {
                rep.safe_state_after_marker_rounds = Some(rounds);
                break;
            }
            if is_round(r, rig, 0) {
                rounds += 1;
            }
        }
    }
    for j in &rig.joints {
        let node = u32::from(j.node);
        let last_cmd = recs.iter().rposition(|r| {
            matches!(r.frame, RxFrame::Data(f) if f.id == COB_RPDO1 + node && r.iface == rig.buses[j.bus].iface)
        });
        let emcy = last_cmd.and_then(|k| {
            recs[k..].iter().find(|r| {
                matches!(r.frame, RxFrame::Data(f) if f.id == COB_EMCY + node
                    && cia402::decode_emcy(&f).is_ok_and(|(_, e)| e.code == EMCY_RPDO_TIMEOUT))
            })
        });
        rep.drive_timeout_emcy_ms.push(
            last_cmd
                .zip(emcy)
                .map(|(k, e)| (e.time_us.saturating_sub(recs[k].time_us)) as f64 / 1e3),
        );
    }
    rep.emcy_frames = recs
        .iter()
        .filter(|r| matches!(r.frame, RxFrame::Data(f) if (COB_EMCY + 1..COB_EMCY + 0x80).contains(&f.id) && f.len == 8))
        .count() as u32;
    rep
}

/// The kernel's input-backlog drops so far: the second (hex) column of
/// `/proc/net/softnet_stat`, summed over CPUs. vcan delivers every frame to the local sockets
/// through that backlog, which drops silently when it is full. `None` if unreadable.
#[must_use]
pub fn kernel_backlog_drops() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/net/softnet_stat").ok()?;
    text.lines()
        .map(|l| {
            l.split_whitespace()
                .nth(1)
                .and_then(|c| u64::from_str_radix(c, 16).ok())
        })
        .sum()
}

#[cfg(test)]
mod tests {
    use super::*;
    use toptrack_rt::bus::can::cia402::{Rpdo1, encode_rpdo1, sync_frame};
    use toptrack_rt::bus::can::frames::{CanFrame, write_candump_line};

    fn line(out: &mut String, time_us: u64, iface: &str, f: CanFrame) {
        write_candump_line(out, time_us, iface, &RxFrame::Data(f)).unwrap();
        out.push('\n');
    }

    /// A capture as candump writes it when it lags: the FD bus's marker (stamped at 10.5 ms) is
    /// written before the classic bus's backlog of SYNCs stamped 1–10 ms. Counted in time
    /// order, the safe state comes 10 rounds after the marker, not 20; the lag is reported.
    #[test]
    fn rounds_after_the_marker_follow_the_stamps_not_the_line_order() {
        let rig = Rig::bench_2dof(Protocol::Cia402, "vcan0", "vcan1");
        let safe = Rpdo1 {
            controlword: CW_QUICK_STOP_SAFE,
            target_torque_permille: 0,
        };
        let mut text = String::new();
        line(
            &mut text,
            10_500,
            "vcan1",
            CanFrame::new(MARKER_ID, &[0x4D]).unwrap(),
        );
        for k in 1..=20 {
            line(&mut text, k * 1000, "vcan0", sync_frame());
        }
        line(
            &mut text,
            20_500,
            "vcan0",
            encode_rpdo1(1, &safe, false).unwrap(),
        );
        let rep = check(&text, &rig);
        assert_eq!(rep.safe_state_after_marker_rounds, Some(10));
        assert_eq!(rep.reordered, 10);
        assert_eq!(rep.max_reorder_us, 9_500);
    }
}
