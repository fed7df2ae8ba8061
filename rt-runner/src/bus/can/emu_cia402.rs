//! An emulated CiA 402 CST drive (drive side, pure): NMT state, the 402 state machine, SDO server
//! over a small object dictionary, TPDOs on SYNC, heartbeat producer, RPDO timeout → quick stop
//! (torque off), EMCY on fault injection. Used by the simulated robot and by HIL tests.
//!
//! Time is passed in (`now_ns`); outputs are pushed into a caller-owned `Vec` (reserve it once).

use super::cia402::{
    self, COB_NMT, COB_SYNC, Cia402State, DriveFeedback, Emergency, NmtCommand, NmtState, SdoAbort,
    SdoRequest, SdoResponse, obj, od,
};
use super::frames::CanFrame;
use std::collections::BTreeMap;

/// EMCY code the emulation sends on an RPDO timeout (CiA 301 0x8250 "RPDO timeout").
pub const EMCY_RPDO_TIMEOUT: u16 = 0x8250;

/// Emulation parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DriveEmuConfig {
    /// Node id.
    pub node: u8,
    /// No RPDO for this long while enabled → quick stop, torque off \[ns\].
    pub rpdo_timeout_ns: u64,
    /// FD bus (one 10-byte TPDO1 instead of TPDO1 + TPDO2).
    pub fd: bool,
}

/// The emulated drive.
#[derive(Debug, Clone)]
pub struct EmulatedCia402Drive {
    cfg: DriveEmuConfig,
    nmt: NmtState,
    state: Cia402State,
    prev_cw: u16,
    target_permille: i16,
    last_rpdo_ns: Option<u64>,
    last_hb_ns: u64,
    booted: bool,
    timed_out: bool,
    od: BTreeMap<(u16, u8), (u32, u8)>,
    feedback: DriveFeedback,
    /// Frames received that the drive could not decode (wrong DLC, …).
    pub bad_frames: u32,
}

impl EmulatedCia402Drive {
    /// A drive that boots into pre-operational, *Switch on disabled*.
    pub fn new(cfg: DriveEmuConfig) -> Self {
        let mut od = BTreeMap::new();
        for (at, v, size) in [
            (obj::MODE, 0u32, 1u8),
            (obj::MODE_DISPLAY, 0, 1),
            (obj::RATED_TORQUE, 1000, 4),
            (obj::HEARTBEAT, 0, 2),
            (obj::CYCLE, 0, 4),
            (obj::SYNC_WINDOW, 0, 4),
            (obj::STATUSWORD, 0, 2),
        ] {
            od.insert((at.index, at.sub), (v, size));
        }
        for idx in [0x1400u16, 0x1401, 0x1800, 0x1801] {
            od.insert((idx, 1), (0x8000_0000, 4));
            od.insert((idx, 2), (0xFF, 1));
        }
        for idx in [0x1600u16, 0x1601, 0x1A00, 0x1A01] {
            for sub in 0..=4 {
                od.insert((idx, sub), (0, if sub == 0 { 1 } else { 4 }));
            }
        }
        Self {
            cfg,
            nmt: NmtState::PreOperational,
            state: Cia402State::SwitchOnDisabled,
            prev_cw: 0,
            target_permille: 0,
            last_rpdo_ns: None,
            last_hb_ns: 0,
            booted: false,
            timed_out: false,
            od,
            feedback: DriveFeedback::default(),
            bad_frames: 0,
        }
    }

    /// NMT state.
    pub fn nmt(&self) -> NmtState {
        self.nmt
    }

    /// 402 state.
    pub fn state(&self) -> Cia402State {
        self.state
    }

    /// Whether the RPDO timeout fired (cleared by a fault reset / re-enable).
    pub fn timed_out(&self) -> bool {
        self.timed_out
    }

    /// Read an object (as the SDO server would).
    pub fn object(&self, index: u16, sub: u8) -> Option<u32> {
        self.od.get(&(index, sub)).map(|v| v.0)
    }

    /// Rated torque 0x6076 \[N·m\].
    pub fn rated_torque_nm(&self) -> f64 {
        f64::from(self.object(0x6076, 0).unwrap_or(1000)) / 1000.0
    }

    /// The torque the power stage applies now, in ‰ of rated: the target in *Operation enabled*
    /// with mode CST, zero otherwise (quick stop, fault, timeout, not enabled).
    pub fn applied_torque_permille(&self) -> i16 {
        let cst = self.object(0x6060, 0) == Some(u32::from(cia402::MODE_CST as u8));
        if self.state.torque_enabled() && cst && self.nmt == NmtState::Operational {
            self.target_permille
        } else {
            0
        }
    }

    /// Applied torque \[N·m\] at the motor side (direction/scaling is the host's business).
    pub fn applied_torque_nm(&self) -> f64 {
        f64::from(self.applied_torque_permille()) * self.rated_torque_nm() / 1000.0
    }

    /// Set the actual values the next TPDO reports (from the plant).
    pub fn set_actual(&mut self, position_counts: i32, velocity_counts_s: i32) {
        self.feedback.position_counts = position_counts;
        self.feedback.velocity_counts_s = velocity_counts_s;
    }

    fn statusword(&self) -> u16 {
        let follows = if self.state.torque_enabled() {
            cia402::SW_FOLLOWS_TARGET
        } else {
            0
        };
        self.state.statusword_bits() | cia402::SW_REMOTE | follows
    }

    /// Inject a fault: the drive goes to *Fault*, torque off, and sends an EMCY with `code`.
    pub fn inject_fault(&mut self, code: u16, out: &mut Vec<CanFrame>) {
        self.state = Cia402State::Fault;
        let e = Emergency {
            code,
            register: 0x01,
            manufacturer: [0; 5],
        };
        if let Ok(f) = cia402::encode_emcy(self.cfg.node, &e) {
            out.push(f);
        }
    }

    /// Periodic work: boot-up message, heartbeat, RPDO timeout.
    pub fn tick(&mut self, now_ns: u64, out: &mut Vec<CanFrame>) {
        let node = self.cfg.node;
        if !self.booted {
            self.booted = true;
            self.last_hb_ns = now_ns;
            out.push(cia402::heartbeat_frame(node, NmtState::BootUp));
        }
        let hb_ms = self.object(0x1017, 0).unwrap_or(0);
        if hb_ms > 0 && now_ns.saturating_sub(self.last_hb_ns) >= u64::from(hb_ms) * 1_000_000 {
            self.last_hb_ns = now_ns;
            out.push(cia402::heartbeat_frame(node, self.nmt));
        }
        if self.state == Cia402State::OperationEnabled
            && let Some(t) = self.last_rpdo_ns
            && now_ns.saturating_sub(t) > self.cfg.rpdo_timeout_ns
        {
            self.state = Cia402State::QuickStopActive;
            self.target_permille = 0;
            self.timed_out = true;
            let e = Emergency {
                code: EMCY_RPDO_TIMEOUT,
                register: 0x11,
                manufacturer: [0; 5],
            };
            if let Ok(f) = cia402::encode_emcy(node, &e) {
                out.push(f);
            }
        }
    }

    /// Handle one received frame.
    pub fn on_frame(&mut self, f: &CanFrame, now_ns: u64, out: &mut Vec<CanFrame>) {
        let node = self.cfg.node;
        let Some(id) = f.std_id().map(u32::from) else {
            return;
        };
        if id == COB_NMT {
            match cia402::decode_nmt(f) {
                Ok((cmd, n)) if n == 0 || n == node => self.on_nmt(cmd, now_ns, out),
                Ok(_) => {}
                Err(_) => self.bad_frames += 1,
            }
        } else if id == COB_SYNC {
            if self.nmt == NmtState::Operational {
                self.feedback.statusword = self.statusword();
                if let Ok((frames, n)) = cia402::encode_tpdos(node, &self.feedback, self.cfg.fd) {
                    out.extend_from_slice(&frames[..n]);
                }
            }
        } else if id == cia402::COB_RPDO1 + u32::from(node) {
            match cia402::decode_rpdo1(f) {
                Ok((_, r)) if self.nmt == NmtState::Operational => {
                    self.last_rpdo_ns = Some(now_ns);
                    let next = cia402::drive_transition(self.state, self.prev_cw, r.controlword);
                    if next == Cia402State::OperationEnabled && !self.state.torque_enabled() {
                        self.timed_out = false;
                    }
                    self.state = next;
                    self.prev_cw = r.controlword;
                    self.target_permille = r.target_torque_permille;
                }
                Ok(_) => {}
                Err(_) => self.bad_frames += 1,
            }
        } else if id == cia402::COB_SDO_RX + u32::from(node) {
            match cia402::decode_sdo_request(f) {
                Ok((_, req)) => {
                    let resp = self.sdo(req);
                    if let Ok(fr) = cia402::encode_sdo_response(node, &resp) {
                        out.push(fr);
                    }
                }
                Err(_) => {
                    let at = od(u16::from_le_bytes([f.data[1], f.data[2]]), f.data[3]);
                    let resp = SdoResponse::Abort {
                        at,
                        abort: SdoAbort::CommandSpecifier,
                    };
                    if let Ok(fr) = cia402::encode_sdo_response(node, &resp) {
                        out.push(fr);
                    }
                    self.bad_frames += 1;
                }
            }
        }
    }

    fn on_nmt(&mut self, cmd: NmtCommand, now_ns: u64, out: &mut Vec<CanFrame>) {
        match cmd {
            NmtCommand::Start => {
                self.nmt = NmtState::Operational;
                self.last_rpdo_ns = Some(now_ns);
            }
            NmtCommand::Stop => {
                self.nmt = NmtState::Stopped;
                self.quick_stop_if_enabled();
            }
            NmtCommand::EnterPreOperational => {
                self.nmt = NmtState::PreOperational;
                self.quick_stop_if_enabled();
            }
            NmtCommand::ResetNode | NmtCommand::ResetCommunication => {
                let bad = self.bad_frames;
                *self = Self::new(self.cfg);
                self.bad_frames = bad;
                self.tick(now_ns, out);
            }
        }
    }

    fn quick_stop_if_enabled(&mut self) {
        if self.state == Cia402State::OperationEnabled {
            self.state = Cia402State::QuickStopActive;
        }
        self.target_permille = 0;
    }

    fn sdo(&mut self, req: SdoRequest) -> SdoResponse {
        match req {
            SdoRequest::Upload { at } => {
                if at == obj::STATUSWORD {
                    return SdoResponse::Upload {
                        at,
                        value: u32::from(self.statusword()),
                        size: 2,
                    };
                }
                match self.od.get(&(at.index, at.sub)) {
                    Some(&(value, size)) => SdoResponse::Upload { at, value, size },
                    None => SdoResponse::Abort {
                        at,
                        abort: SdoAbort::NoObject,
                    },
                }
            }
            SdoRequest::Download { at, value, size } => {
                if at == obj::STATUSWORD || at == obj::MODE_DISPLAY {
                    return SdoResponse::Abort {
                        at,
                        abort: SdoAbort::ReadOnly,
                    };
                }
                let Some(&(_, osize)) = self.od.get(&(at.index, at.sub)) else {
                    return SdoResponse::Abort {
                        at,
                        abort: SdoAbort::NoObject,
                    };
                };
                if osize != size {
                    return SdoResponse::Abort {
                        at,
                        abort: SdoAbort::LengthMismatch,
                    };
                }
                if at == obj::MODE && value != u32::from(cia402::MODE_CST as u8) {
                    return SdoResponse::Abort {
                        at,
                        abort: SdoAbort::InvalidValue,
                    };
                }
                self.od.insert((at.index, at.sub), (value, size));
                if at == obj::MODE {
                    self.od.insert((0x6061, 0), (value, 1));
                }
                SdoResponse::DownloadAck { at }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    extern crate std;
    use super::*;
    use crate::bus::can::cia402::{
        DriveSetup, Rpdo1, SdoProgress, SdoSequencer, Tpdo, config_sequence,
        controlword_towards_enabled, decode_emcy, decode_tpdo, encode_rpdo1, nmt_frame, sync_frame,
    };

    const MS: u64 = 1_000_000;

    fn drive(fd: bool) -> EmulatedCia402Drive {
        EmulatedCia402Drive::new(DriveEmuConfig {
            node: 3,
            rpdo_timeout_ns: 10 * MS,
            fd,
        })
    }

    /// Configure by SDO, NMT start, step the master sequencer until enabled; returns time.
    fn bring_up(d: &mut EmulatedCia402Drive, fd: bool) -> u64 {
        let mut out = Vec::new();
        let setup = DriveSetup {
            node: 3,
            rated_torque_nm: 5.0,
            heartbeat_ms: 100,
            cycle_us: 1000,
            sync_window_us: 500,
            fd,
        };
        let mut seq = SdoSequencer::new(3, config_sequence(&setup).unwrap());
        loop {
            match seq.poll().unwrap() {
                SdoProgress::Send(f) => {
                    out.clear();
                    d.on_frame(&f, 0, &mut out);
                    assert_eq!(out.len(), 1);
                    assert_eq!(seq.on_frame(&out[0]), Ok(true), "{:?}", out[0]);
                }
                SdoProgress::Done => break,
                SdoProgress::Waiting => unreachable!(),
            }
        }
        assert_eq!(d.object(0x6060, 0), Some(10));
        assert_eq!(d.rated_torque_nm(), 5.0);
        d.on_frame(&nmt_frame(NmtCommand::Start, 0), 0, &mut out);
        assert_eq!(d.nmt(), NmtState::Operational);
        let mut cw = 0;
        let mut t = 0;
        for _ in 0..6 {
            t += MS;
            out.clear();
            d.on_frame(&sync_frame(), t, &mut out);
            let (_, tp) = decode_tpdo(&out[0]).unwrap();
            let sw = match tp {
                Tpdo::StatusPosition { statusword, .. } => statusword,
                Tpdo::Full(fb) => fb.statusword,
                Tpdo::Velocity { .. } => unreachable!(),
            };
            cw = controlword_towards_enabled(Cia402State::from_statusword(sw), cw);
            let r = Rpdo1 {
                controlword: cw,
                target_torque_permille: 100,
            };
            d.on_frame(&encode_rpdo1(3, &r, fd).unwrap(), t, &mut out);
        }
        assert_eq!(d.state(), Cia402State::OperationEnabled);
        t
    }

    #[test]
    fn configure_enable_and_apply_torque() {
        for fd in [false, true] {
            let mut d = drive(fd);
            bring_up(&mut d, fd);
            assert_eq!(d.applied_torque_permille(), 100);
            assert!((d.applied_torque_nm() - 0.5).abs() < 1e-12);
            let mut out = Vec::new();
            d.set_actual(1234, -5);
            d.on_frame(&sync_frame(), 0, &mut out);
            assert_eq!(out.len(), if fd { 1 } else { 2 });
        }
    }

    #[test]
    fn rpdo_timeout_quick_stops_with_emcy() {
        let mut d = drive(false);
        let t = bring_up(&mut d, false);
        let mut out = Vec::new();
        d.tick(t + 5 * MS, &mut out);
        assert_eq!(d.state(), Cia402State::OperationEnabled);
        d.tick(t + 11 * MS, &mut out);
        assert_eq!(d.state(), Cia402State::QuickStopActive);
        assert_eq!(d.applied_torque_permille(), 0);
        assert!(d.timed_out());
        let emcy = out.iter().find_map(|f| decode_emcy(f).ok()).unwrap();
        assert_eq!(emcy.1.code, EMCY_RPDO_TIMEOUT);
    }

    #[test]
    fn fault_injection_and_reset() {
        let mut d = drive(false);
        let t = bring_up(&mut d, false);
        let mut out = Vec::new();
        d.inject_fault(0x2310, &mut out);
        assert_eq!(d.state(), Cia402State::Fault);
        assert_eq!(d.applied_torque_permille(), 0);
        assert_eq!(decode_emcy(&out[0]).unwrap().1.code, 0x2310);
        // rising edge of fault reset
        let r = |cw| {
            encode_rpdo1(
                3,
                &Rpdo1 {
                    controlword: cw,
                    target_torque_permille: 0,
                },
                false,
            )
            .unwrap()
        };
        d.on_frame(&r(0x0000), t, &mut out);
        d.on_frame(&r(0x0080), t, &mut out);
        assert_eq!(d.state(), Cia402State::SwitchOnDisabled);
    }

    #[test]
    fn heartbeat_bootup_sdo_aborts_and_bad_dlc() {
        let mut d = drive(false);
        let mut out = Vec::new();
        d.tick(0, &mut out);
        assert_eq!(cia402::decode_heartbeat(&out[0]), Ok((3, NmtState::BootUp)));
        // mode 9 (CSV) is refused
        let f = cia402::encode_sdo_request(
            3,
            &SdoRequest::Download {
                at: obj::MODE,
                value: 9,
                size: 1,
            },
        )
        .unwrap();
        out.clear();
        d.on_frame(&f, 0, &mut out);
        assert_eq!(
            cia402::decode_sdo_response(&out[0]),
            Ok((
                3,
                SdoResponse::Abort {
                    at: obj::MODE,
                    abort: SdoAbort::InvalidValue
                }
            ))
        );
        let f = cia402::encode_sdo_request(3, &SdoRequest::Upload { at: od(0x2000, 0) }).unwrap();
        out.clear();
        d.on_frame(&f, 0, &mut out);
        assert!(matches!(
            cia402::decode_sdo_response(&out[0]),
            Ok((
                3,
                SdoResponse::Abort {
                    abort: SdoAbort::NoObject,
                    ..
                }
            ))
        ));
        // heartbeat at the configured period
        let f = cia402::encode_sdo_request(
            3,
            &SdoRequest::Download {
                at: obj::HEARTBEAT,
                value: 10,
                size: 2,
            },
        )
        .unwrap();
        d.on_frame(&f, 0, &mut out);
        out.clear();
        d.tick(10 * MS, &mut out);
        assert_eq!(
            cia402::decode_heartbeat(&out[0]),
            Ok((3, NmtState::PreOperational))
        );
        // wrong-DLC RPDO counted
        d.on_frame(&nmt_frame(NmtCommand::Start, 3), 0, &mut out);
        d.on_frame(&CanFrame::new(0x203, &[0, 0, 0]).unwrap(), 0, &mut out);
        assert_eq!(d.bad_frames, 1);
    }
}
