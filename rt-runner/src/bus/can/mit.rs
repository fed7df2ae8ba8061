//! The MIT-mode actuator protocol (the open "MIT mini cheetah" motor-controller CAN format, also
//! used by many clones): one packed 8-byte command and one 6-byte reply per joint and cycle.
//!
//! Command (to the motor's id): `p` 16 bit, `v` 12, `kp` 12, `kd` 12, `t_ff` 12, big-endian
//! bit packing, each linear over its configured range. Reply (to the host id): motor id, `p` 16,
//! `v` 12, torque/current 12. Special frames: `FF FF FF FF FF FF FF FC` enter motor mode,
//! `…FD` exit motor mode, `…FE` set the current position as zero. We use torque mode:
//! `kp = kd = 0`, `t_ff = τ`.
//!
//! Quantisation rounds to nearest; out-of-range inputs clamp to the range ends (never wrap);
//! non-finite inputs are refused.

use super::frames::{CanError, CanFrame, Quantity};
use serde::Deserialize;

/// Enter-motor-mode special frame payload.
pub const ENTER_MOTOR_MODE: [u8; 8] = [0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFC];
/// Exit-motor-mode special frame payload.
pub const EXIT_MOTOR_MODE: [u8; 8] = [0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFD];
/// Set-zero special frame payload.
pub const SET_ZERO: [u8; 8] = [0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFE];

/// Ranges of the packed quantities (motor-side units: rad, rad/s, N·m/rad, N·m·s/rad, N·m).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MitLimits {
    /// position range \[rad\]
    pub p_min: f64,
    /// position range \[rad\]
    pub p_max: f64,
    /// velocity range \[rad/s\]
    pub v_min: f64,
    /// velocity range \[rad/s\]
    pub v_max: f64,
    /// position gain range upper end (lower end 0) \[N·m/rad\]
    pub kp_max: f64,
    /// velocity gain range upper end (lower end 0) \[N·m·s/rad\]
    pub kd_max: f64,
    /// torque range \[N·m\]
    pub t_min: f64,
    /// torque range \[N·m\]
    pub t_max: f64,
}

impl MitLimits {
    /// The mini cheetah firmware's defaults: ±12.5 rad, ±65 rad/s, kp ≤ 500, kd ≤ 5, ±18 N·m.
    pub const MINI_CHEETAH: Self = Self {
        p_min: -12.5,
        p_max: 12.5,
        v_min: -65.0,
        v_max: 65.0,
        kp_max: 500.0,
        kd_max: 5.0,
        t_min: -18.0,
        t_max: 18.0,
    };

    /// Check that every range is finite and non-empty.
    pub fn validate(&self) -> Result<(), &'static str> {
        let ok = |lo: f64, hi: f64| lo.is_finite() && hi.is_finite() && lo < hi;
        if !ok(self.p_min, self.p_max) {
            return Err("p_min < p_max, finite");
        }
        if !ok(self.v_min, self.v_max) {
            return Err("v_min < v_max, finite");
        }
        if !ok(0.0, self.kp_max) || !ok(0.0, self.kd_max) {
            return Err("kp_max, kd_max positive, finite");
        }
        if !ok(self.t_min, self.t_max) {
            return Err("t_min < t_max, finite");
        }
        Ok(())
    }

    /// Quantisation step of `bits` over \[lo, hi\].
    pub fn step(lo: f64, hi: f64, bits: u32) -> f64 {
        (hi - lo) / f64::from((1u32 << bits) - 1)
    }
}

/// A command, in motor-side SI units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MitCommand {
    /// desired position \[rad\]
    pub p_des: f64,
    /// desired velocity \[rad/s\]
    pub v_des: f64,
    /// position gain \[N·m/rad\]
    pub kp: f64,
    /// velocity gain \[N·m·s/rad\]
    pub kd: f64,
    /// feed-forward torque \[N·m\]
    pub t_ff: f64,
}

impl MitCommand {
    /// Pure torque command: kp = kd = 0.
    pub fn torque(t_ff: f64) -> Self {
        Self {
            p_des: 0.0,
            v_des: 0.0,
            kp: 0.0,
            kd: 0.0,
            t_ff,
        }
    }
}

/// A reply, in motor-side SI units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MitReply {
    /// motor id (first byte)
    pub motor: u8,
    /// position \[rad\]
    pub p: f64,
    /// velocity \[rad/s\]
    pub v: f64,
    /// torque (scaled current) \[N·m\]
    pub t: f64,
}

/// Quantise `x` to `bits` over \[lo, hi\]: clamps, rounds to nearest. `x` must be finite.
pub fn float_to_uint(x: f64, lo: f64, hi: f64, bits: u32) -> u16 {
    let max = f64::from((1u32 << bits) - 1);
    let u = ((x.clamp(lo, hi) - lo) / (hi - lo) * max).round();
    u.clamp(0.0, max) as u16
}

/// The inverse of [`float_to_uint`].
pub fn uint_to_float(u: u16, lo: f64, hi: f64, bits: u32) -> f64 {
    let max = f64::from((1u32 << bits) - 1);
    lo + f64::from(u) * (hi - lo) / max
}

fn finite(x: f64, what: Quantity) -> Result<f64, CanError> {
    if x.is_finite() {
        Ok(x)
    } else {
        Err(CanError::NotFinite { what })
    }
}

/// Pack a command for motor `id` (classic 8-byte frame). If the packed bytes happen to equal a
/// special frame (only possible with every field at its maximum), the torque is lowered by one
/// step so the frame cannot be mistaken for a mode change.
pub fn encode_command(id: u32, c: &MitCommand, l: &MitLimits) -> Result<CanFrame, CanError> {
    let p = float_to_uint(finite(c.p_des, Quantity::Position)?, l.p_min, l.p_max, 16);
    let v = float_to_uint(finite(c.v_des, Quantity::Velocity)?, l.v_min, l.v_max, 12);
    let kp = float_to_uint(finite(c.kp, Quantity::Kp)?, 0.0, l.kp_max, 12);
    let kd = float_to_uint(finite(c.kd, Quantity::Kd)?, 0.0, l.kd_max, 12);
    let mut t = float_to_uint(finite(c.t_ff, Quantity::Torque)?, l.t_min, l.t_max, 12);
    let pack = |t: u16| {
        [
            (p >> 8) as u8,
            p as u8,
            (v >> 4) as u8,
            (((v & 0xF) << 4) | (kp >> 8)) as u8,
            kp as u8,
            (kd >> 4) as u8,
            (((kd & 0xF) << 4) | (t >> 8)) as u8,
            t as u8,
        ]
    };
    let mut b = pack(t);
    if is_special(&b) {
        t -= 3; // 0xFFC..=0xFFE → 0xFF9..=0xFFB, still a hair below t_max
        b = pack(t);
    }
    CanFrame::new(id, &b)
}

fn is_special(b: &[u8]) -> bool {
    b.len() == 8 && b[..7].iter().all(|&x| x == 0xFF) && (0xFC..=0xFE).contains(&b[7])
}

/// Unpack a command (actuator side). DLC must be 8; special frames are [`MitFrame`]s, decode
/// them with [`decode_actuator_frame`].
pub fn decode_command(f: &CanFrame, l: &MitLimits) -> Result<MitCommand, CanError> {
    let d = f.expect_len(8)?;
    let p = u16::from(d[0]) << 8 | u16::from(d[1]);
    let v = u16::from(d[2]) << 4 | u16::from(d[3] >> 4);
    let kp = (u16::from(d[3] & 0xF) << 8) | u16::from(d[4]);
    let kd = u16::from(d[5]) << 4 | u16::from(d[6] >> 4);
    let t = (u16::from(d[6] & 0xF) << 8) | u16::from(d[7]);
    Ok(MitCommand {
        p_des: uint_to_float(p, l.p_min, l.p_max, 16),
        v_des: uint_to_float(v, l.v_min, l.v_max, 12),
        kp: uint_to_float(kp, 0.0, l.kp_max, 12),
        kd: uint_to_float(kd, 0.0, l.kd_max, 12),
        t_ff: uint_to_float(t, l.t_min, l.t_max, 12),
    })
}

/// What an actuator can receive.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum MitFrame {
    /// Enter motor mode.
    Enter,
    /// Exit motor mode.
    Exit,
    /// Set zero.
    Zero,
    /// A command.
    Command(MitCommand),
}

/// Decode anything sent to an actuator.
pub fn decode_actuator_frame(f: &CanFrame, l: &MitLimits) -> Result<MitFrame, CanError> {
    let d = f.expect_len(8)?;
    if is_special(d) {
        return Ok(match d[7] {
            0xFC => MitFrame::Enter,
            0xFD => MitFrame::Exit,
            _ => MitFrame::Zero,
        });
    }
    decode_command(f, l).map(MitFrame::Command)
}

/// A special frame for motor `id`.
pub fn special_frame(id: u32, which: &[u8; 8]) -> CanFrame {
    CanFrame::new(id, which).unwrap_or(CanFrame::new_empty(id))
}

/// Pack a reply (actuator side) on `host_id`.
pub fn encode_reply(host_id: u32, r: &MitReply, l: &MitLimits) -> Result<CanFrame, CanError> {
    let p = float_to_uint(finite(r.p, Quantity::Position)?, l.p_min, l.p_max, 16);
    let v = float_to_uint(finite(r.v, Quantity::Velocity)?, l.v_min, l.v_max, 12);
    let t = float_to_uint(finite(r.t, Quantity::Torque)?, l.t_min, l.t_max, 12);
    CanFrame::new(
        host_id,
        &[
            r.motor,
            (p >> 8) as u8,
            p as u8,
            (v >> 4) as u8,
            (((v & 0xF) << 4) | (t >> 8)) as u8,
            t as u8,
        ],
    )
}

/// Unpack a reply (host side). DLC must be 6.
pub fn decode_reply(f: &CanFrame, l: &MitLimits) -> Result<MitReply, CanError> {
    let d = f.expect_len(6)?;
    let p = u16::from(d[1]) << 8 | u16::from(d[2]);
    let v = u16::from(d[3]) << 4 | u16::from(d[4] >> 4);
    let t = (u16::from(d[4] & 0xF) << 8) | u16::from(d[5]);
    Ok(MitReply {
        motor: d[0],
        p: uint_to_float(p, l.p_min, l.p_max, 16),
        v: uint_to_float(v, l.v_min, l.v_max, 12),
        t: uint_to_float(t, l.t_min, l.t_max, 12),
    })
}

#[cfg(test)]
mod tests {
    extern crate std;
    use super::*;
    const L: MitLimits = MitLimits::MINI_CHEETAH;

    #[test]
    fn known_packing() {
        // zero command: mid-scale p/v/t, zero gains
        let f = encode_command(1, &MitCommand::torque(0.0), &L).unwrap();
        assert_eq!(
            f.payload(),
            &[0x80, 0x00, 0x80, 0x00, 0x00, 0x00, 0x08, 0x00]
        );
        let f = encode_command(1, &MitCommand::torque(18.0), &L).unwrap();
        assert_eq!(&f.payload()[6..], &[0x0F, 0xFF]);
        let f = encode_command(1, &MitCommand::torque(-1e6), &L).unwrap();
        assert_eq!(&f.payload()[6..], &[0x00, 0x00]);
    }

    #[test]
    fn special_frames() {
        for (b, m) in [
            (ENTER_MOTOR_MODE, MitFrame::Enter),
            (EXIT_MOTOR_MODE, MitFrame::Exit),
            (SET_ZERO, MitFrame::Zero),
        ] {
            assert_eq!(decode_actuator_frame(&special_frame(3, &b), &L), Ok(m));
        }
        // all-max command would alias "enter motor mode": the encoder avoids it
        let c = MitCommand {
            p_des: 99.0,
            v_des: 99.0,
            kp: 999.0,
            kd: 99.0,
            t_ff: 99.0,
        };
        let f = encode_command(3, &c, &L).unwrap();
        assert!(matches!(
            decode_actuator_frame(&f, &L),
            Ok(MitFrame::Command(_))
        ));
    }

    #[test]
    fn reply_and_dlc() {
        let r = MitReply {
            motor: 4,
            p: 1.0,
            v: -2.0,
            t: 3.0,
        };
        let f = encode_reply(0, &r, &L).unwrap();
        assert_eq!(f.len, 6);
        let d = decode_reply(&f, &L).unwrap();
        assert_eq!(d.motor, 4);
        assert!((d.p - 1.0).abs() <= MitLimits::step(L.p_min, L.p_max, 16));
        let short = CanFrame::new(0, &[4, 0, 0, 0, 0]).unwrap();
        assert_eq!(
            decode_reply(&short, &L),
            Err(CanError::Dlc {
                id: 0,
                expected: 6,
                got: 5
            })
        );
        assert_eq!(
            encode_command(1, &MitCommand::torque(f64::NAN), &L),
            Err(CanError::NotFinite {
                what: Quantity::Torque
            })
        );
    }
}
