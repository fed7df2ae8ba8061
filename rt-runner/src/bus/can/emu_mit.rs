//! An emulated MIT-mode actuator (pure): enter/exit motor mode, set zero, one reply per command,
//! command timeout → zero torque.

use super::frames::CanFrame;
use super::mit::{self, MitCommand, MitFrame, MitLimits, MitReply};

/// The emulated actuator.
#[derive(Debug, Clone)]
pub struct EmulatedMitActuator {
    /// Motor id (commands arrive on this CAN id; the reply's first byte).
    pub motor_id: u8,
    /// CAN id of replies.
    pub host_id: u32,
    limits: MitLimits,
    timeout_ns: u64,
    motor_mode: bool,
    last_cmd_ns: Option<u64>,
    cmd: MitCommand,
    p: f64,
    v: f64,
    zero: f64,
    /// Frames to this id that did not decode (wrong DLC).
    pub bad_frames: u32,
}

impl EmulatedMitActuator {
    /// An actuator, not in motor mode.
    pub fn new(motor_id: u8, host_id: u32, limits: MitLimits, timeout_ns: u64) -> Self {
        Self {
            motor_id,
            host_id,
            limits,
            timeout_ns,
            motor_mode: false,
            last_cmd_ns: None,
            cmd: MitCommand::torque(0.0),
            p: 0.0,
            v: 0.0,
            zero: 0.0,
            bad_frames: 0,
        }
    }

    /// In motor mode?
    pub fn motor_mode(&self) -> bool {
        self.motor_mode
    }

    /// Whether commands stopped for longer than the timeout (torque is then zero).
    pub fn timed_out(&self, now_ns: u64) -> bool {
        match self.last_cmd_ns {
            Some(t) => now_ns.saturating_sub(t) > self.timeout_ns,
            None => true,
        }
    }

    /// Set the measured motor position \[rad\] and velocity \[rad/s\] (from the plant).
    pub fn set_actual(&mut self, p: f64, v: f64) {
        self.p = p;
        self.v = v;
    }

    /// Torque applied now \[N·m\]: `kp (p_des − p) + kd (v_des − v) + t_ff`, clamped to the range;
    /// zero outside motor mode or after the timeout.
    pub fn applied_torque_nm(&self, now_ns: u64) -> f64 {
        if !self.motor_mode || self.timed_out(now_ns) {
            return 0.0;
        }
        let c = &self.cmd;
        let p = self.p - self.zero;
        (c.kp * (c.p_des - p) + c.kd * (c.v_des - self.v) + c.t_ff)
            .clamp(self.limits.t_min, self.limits.t_max)
    }

    /// Handle a frame; replies go to `out`.
    pub fn on_frame(&mut self, f: &CanFrame, now_ns: u64, out: &mut Vec<CanFrame>) {
        if self.receive(f, now_ns) {
            self.reply(now_ns, out);
        }
    }

    /// Take a frame without answering it yet: whether it was for this actuator and decoded (then
    /// a reply is due, [`EmulatedMitActuator::reply`]). [`EmulatedMitActuator::on_frame`] is
    /// `receive` then `reply`; a lockstep simulator calls `reply` after its plant has advanced
    /// under the new command, so the reply carries the state that command produced.
    pub fn receive(&mut self, f: &CanFrame, now_ns: u64) -> bool {
        if f.std_id() != Some(u16::from(self.motor_id)) {
            return false;
        }
        match mit::decode_actuator_frame(f, &self.limits) {
            Ok(MitFrame::Enter) => self.motor_mode = true,
            Ok(MitFrame::Exit) => {
                self.motor_mode = false;
                self.cmd = MitCommand::torque(0.0);
            }
            Ok(MitFrame::Zero) => self.zero = self.p,
            Ok(MitFrame::Command(c)) => {
                self.cmd = c;
                self.last_cmd_ns = Some(now_ns);
            }
            Err(_) => {
                self.bad_frames += 1;
                return false;
            }
        }
        true
    }

    /// The reply to the last received frame: measured position and velocity, applied torque.
    pub fn reply(&self, now_ns: u64, out: &mut Vec<CanFrame>) {
        let r = MitReply {
            motor: self.motor_id,
            p: self.p - self.zero,
            v: self.v,
            t: self.applied_torque_nm(now_ns),
        };
        if let Ok(fr) = mit::encode_reply(self.host_id, &r, &self.limits) {
            out.push(fr);
        }
    }

    /// Inject a fault: the actuator drops out of motor mode (zero torque) and keeps replying;
    /// the MIT protocol has no fault message, so the host sees it only as a zero applied torque
    /// in the replies.
    pub fn inject_fault(&mut self) {
        self.motor_mode = false;
        self.cmd = MitCommand::torque(0.0);
    }
}

#[cfg(test)]
mod tests {
    extern crate std;
    use super::*;
    use crate::bus::can::mit::{ENTER_MOTOR_MODE, EXIT_MOTOR_MODE, SET_ZERO, special_frame};

    #[test]
    fn motor_mode_command_reply_timeout() {
        let l = MitLimits::MINI_CHEETAH;
        let mut a = EmulatedMitActuator::new(2, 0, l, 5_000_000);
        let mut out = Vec::new();
        a.set_actual(1.0, 0.5);
        a.on_frame(
            &mit::encode_command(2, &MitCommand::torque(3.0), &l).unwrap(),
            0,
            &mut out,
        );
        assert_eq!(a.applied_torque_nm(0), 0.0); // not in motor mode
        a.on_frame(&special_frame(2, &ENTER_MOTOR_MODE), 0, &mut out);
        a.on_frame(&special_frame(2, &SET_ZERO), 0, &mut out);
        a.on_frame(
            &mit::encode_command(2, &MitCommand::torque(3.0), &l).unwrap(),
            1,
            &mut out,
        );
        assert_eq!(out.len(), 4); // one reply per frame
        let r = mit::decode_reply(out.last().unwrap(), &l).unwrap();
        assert_eq!(r.motor, 2);
        assert!(r.p.abs() < 1e-3); // zeroed
        assert!((a.applied_torque_nm(1) - 3.0).abs() < 0.01);
        assert_eq!(a.applied_torque_nm(6_000_002), 0.0); // timeout
        // frames for other motors are ignored, wrong DLC counted
        a.on_frame(
            &mit::encode_command(3, &MitCommand::torque(3.0), &l).unwrap(),
            1,
            &mut out,
        );
        a.on_frame(&CanFrame::new(2, &[0; 7]).unwrap(), 1, &mut out);
        assert_eq!((out.len(), a.bad_frames), (4, 1));
        a.on_frame(&special_frame(2, &EXIT_MOTOR_MODE), 2, &mut out);
        assert!(!a.motor_mode());
    }
}
