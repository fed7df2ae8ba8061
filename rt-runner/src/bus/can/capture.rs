//! Checks on a bus capture (`candump -L` records), for replay tests and the HIL suite: on a
//! CiA 402 bus every SYNC closes a cycle that must contain exactly one RPDO1 per configured node
//! (sent before the SYNC), every target torque within its limit; on an MIT bus every command's
//! torque is within its limit. Pure: feed it records, read the report.

use super::cia402::{self, COB_RPDO1, COB_SYNC};
use super::frames::{LogRecord, RxFrame};
use super::mit::{self, MitFrame, MitLimits};

/// A rule broken in the capture.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Violation {
    /// A SYNC closed a cycle without an RPDO from this node.
    MissingRpdo {
        /// node
        node: u8,
        /// cycle index (SYNCs seen before)
        cycle: u32,
    },
    /// Two RPDOs for one node between two SYNCs.
    DuplicateRpdo {
        /// node
        node: u8,
        /// cycle index
        cycle: u32,
    },
    /// A target torque beyond the limit \[‰ of rated, or MIT torque LSBs\].
    TorqueOutOfLimit {
        /// node / motor id
        node: u8,
        /// the value on the wire (‰ for CiA 402, milli-N·m for MIT)
        value: i32,
    },
    /// A command frame that did not decode.
    Undecodable {
        /// id
        id: u32,
    },
}

/// What a capture check found.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct CaptureReport {
    /// SYNCs (CiA 402) or command rounds (MIT: commands to the first motor).
    pub cycles: u32,
    /// Command frames seen (RPDO1 or MIT commands).
    pub commands: u32,
    /// Rules broken.
    pub violations: u32,
    /// The first one, with the index of its record.
    pub first: Option<(usize, Violation)>,
    /// Largest |torque| seen (‰ for CiA 402, milli-N·m for MIT).
    pub max_abs_torque: i32,
}

impl CaptureReport {
    fn violate(&mut self, at: usize, v: Violation) {
        self.violations += 1;
        self.first.get_or_insert((at, v));
    }
}

/// Check a CiA 402 bus: `nodes[k]` with limit `max_permille[k]`. Records of other interfaces
/// are skipped. The cycle before the first SYNC is not checked (it may be partial).
pub fn check_cia402<'a>(
    records: impl IntoIterator<Item = LogRecord<'a>>,
    iface: &str,
    nodes: &[u8],
    max_permille: &[i16],
) -> CaptureReport {
    let mut r = CaptureReport::default();
    let mut seen = [false; 128];
    let mut synced = false;
    for (at, rec) in records.into_iter().enumerate() {
        let RxFrame::Data(f) = rec.frame else {
            continue;
        };
        if rec.iface != iface {
            continue;
        }
        let Some(id) = f.std_id().map(u32::from) else {
            continue;
        };
        if id == COB_SYNC && f.len == 0 {
            if synced {
                for &n in nodes {
                    if !seen[usize::from(n & 0x7F)] {
                        r.violate(
                            at,
                            Violation::MissingRpdo {
                                node: n,
                                cycle: r.cycles,
                            },
                        );
                    }
                }
            }
            synced = true;
            r.cycles += 1;
            seen = [false; 128];
        } else if let Some(k) = nodes.iter().position(|&n| id == COB_RPDO1 + u32::from(n)) {
            r.commands += 1;
            let node = nodes[k];
            match cia402::decode_rpdo1(&f) {
                Ok((_, p)) => {
                    let v = i32::from(p.target_torque_permille);
                    r.max_abs_torque = r.max_abs_torque.max(v.abs());
                    if v.abs() > i32::from(max_permille.get(k).copied().unwrap_or(i16::MAX)) {
                        r.violate(at, Violation::TorqueOutOfLimit { node, value: v });
                    }
                }
                Err(_) => r.violate(at, Violation::Undecodable { id }),
            }
            let s = &mut seen[usize::from(node)];
            if *s && synced {
                r.violate(
                    at,
                    Violation::DuplicateRpdo {
                        node,
                        cycle: r.cycles,
                    },
                );
            }
            *s = true;
        }
    }
    r
}

/// Check an MIT bus: commands to `motors[k]` must carry |t_ff| ≤ `max_nm[k]` (plus half a
/// quantisation step) with kp = kd = 0 (torque mode). Special frames are skipped.
pub fn check_mit<'a>(
    records: impl IntoIterator<Item = LogRecord<'a>>,
    iface: &str,
    motors: &[u8],
    max_nm: &[f64],
    limits: &MitLimits,
) -> CaptureReport {
    let mut r = CaptureReport::default();
    let half = MitLimits::step(limits.t_min, limits.t_max, 12) * 0.5 + 1e-9;
    for (at, rec) in records.into_iter().enumerate() {
        let RxFrame::Data(f) = rec.frame else {
            continue;
        };
        if rec.iface != iface {
            continue;
        }
        let Some(id) = f.std_id() else { continue };
        let Some(k) = motors.iter().position(|&m| u16::from(m) == id) else {
            continue;
        };
        match mit::decode_actuator_frame(&f, limits) {
            Ok(MitFrame::Command(c)) => {
                r.commands += 1;
                if k == 0 {
                    r.cycles += 1;
                }
                let v = (c.t_ff * 1000.0).round() as i32;
                r.max_abs_torque = r.max_abs_torque.max(v.abs());
                if c.t_ff.abs() > max_nm.get(k).copied().unwrap_or(f64::INFINITY) + half
                    || c.kp != 0.0
                    || c.kd != 0.0
                {
                    r.violate(
                        at,
                        Violation::TorqueOutOfLimit {
                            node: motors[k],
                            value: v,
                        },
                    );
                }
            }
            Ok(_) => {}
            Err(_) => r.violate(at, Violation::Undecodable { id: u32::from(id) }),
        }
    }
    r
}

#[cfg(test)]
mod tests {
    extern crate std;
    use super::*;
    use crate::bus::can::frames::parse_candump_line;
    use std::vec::Vec;

    #[test]
    fn finds_missing_duplicate_and_out_of_limit() {
        let log = "\
(0.000000) vcan0 080#
(0.000100) vcan0 201#0F00E803
(0.000200) vcan0 202#0F000000
(0.000300) vcan0 080#
(0.000400) vcan0 201#0F001000
(0.000500) vcan0 201#0F001000
(0.000600) vcan0 080#
(0.000700) vcan0 202#0F00FFFF
(0.000800) vcan0 080#";
        let recs: Vec<_> = log
            .lines()
            .map(|l| parse_candump_line(l).unwrap())
            .collect();
        let r = check_cia402(recs.iter().copied(), "vcan0", &[1, 2], &[500, 500]);
        assert_eq!((r.cycles, r.commands), (4, 5));
        // 0x3E8 = 1000 ‰ > 500; cycle 2: node 1 twice, node 2 missing; cycle 3: node 1 missing
        assert_eq!(r.violations, 4);
        assert_eq!(
            r.first,
            Some((
                1,
                Violation::TorqueOutOfLimit {
                    node: 1,
                    value: 1000
                }
            ))
        );
        assert_eq!(r.max_abs_torque, 1000);
    }
}
