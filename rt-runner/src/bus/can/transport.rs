//! The CAN master: implements [`Bus`] over one [`CanIo`] socket per interface.
//!
//! Per cycle: `poll` drains every socket (at most `rx_budget` frames each), decodes TPDOs / MIT
//! replies / EMCY / heartbeats, and returns a [`JointState`] once every joint has reported since
//! the last one; `send` writes one RPDO1 (CiA 402) or one torque command (MIT) per joint, then one
//! SYNC per CiA 402 bus. Error frames, remote frames and unknown ids are ignored and counted;
//! frames of known ids with a wrong DLC are counted. Bus-off (error frame), an interface that is
//! down, or a missing heartbeat is a lost bus ([`BusError::Lost`]).
//!
//! No allocation after construction: per-joint state is fixed arrays, sockets are owned.

use super::cia402::{
    self, COB_EMCY, COB_HEARTBEAT, COB_TPDO1, COB_TPDO2, Cia402State, DriveCommand, DriveSetup,
    NmtCommand, NmtState, Rpdo1, SdoProgress, SdoSequencer, Tpdo,
};
use super::config::{CanConfig, ProtocolKind};
use super::frames::{CanFrame, ERR_CLASS_BUSOFF, RxFrame};
use super::io::{CanIo, IoError};
use super::mit::{self, MitCommand, MitLimits};
use crate::bus::{Bus, BusError};
use crate::messages::{CommandMode, JointCommand, JointState, MAX_DOF, status};
use std::time::{Duration, Instant};

/// Counters per bus (monotonic, never reset).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct BusCounters {
    /// Frames received.
    pub rx: u64,
    /// Frames sent.
    pub tx: u64,
    /// Error frames received (ignored unless bus-off).
    pub error_frames: u64,
    /// Remote frames received (ignored).
    pub remote_frames: u64,
    /// Frames with ids no joint uses (ignored).
    pub unknown_ids: u64,
    /// Frames of a known id with the wrong length (ignored).
    pub bad_dlc: u64,
    /// EMCY messages received.
    pub emcy: u64,
    /// Frames that could not be sent because the queue was full.
    pub tx_full: u64,
    /// Polls that stopped at the frame budget with frames still waiting.
    pub rx_budget_hits: u64,
    /// Command rounds whose every frame on this bus was sent (the joints' commands and, on a
    /// CiA 402 bus, the SYNC).
    pub rounds: u64,
    /// Command rounds of which some frame on this bus could not be sent.
    pub rounds_failed: u64,
}

#[derive(Debug, Clone, Copy)]
struct Joint {
    bus: usize,
    proto: ProtocolKind,
    node: u8,
    host_id: u32,
    limits: MitLimits,
    scaling: cia402::Scaling,
    // runtime
    state: Cia402State,
    cw: u16,
    q: f64,
    qd: f64,
    tau: f64,
    got_pos: bool,
    got_vel: bool,
    fault_code: u16,
    faulted: bool,
    last_hb_ns: Option<u64>,
    hb_state: Option<NmtState>,
}

/// The SocketCAN transport, generic over the socket so it runs on replay and emulated buses.
pub struct CanBus<S: CanIo> {
    cfg: CanConfig,
    sockets: Vec<S>,
    fd: Vec<bool>,
    joints: [Option<Joint>; MAX_DOF],
    dof: usize,
    counters: Vec<BusCounters>,
    /// Per bus: whether a frame of the command round being sent was refused.
    round_failed: Vec<bool>,
    seq: u64,
    last_stamp_ns: u64,
    lost: Option<usize>,
    /// Sleep between bring-up polls (1 ms; zero for in-process emulated buses).
    pub bring_up_poll: Duration,
}

impl<S: CanIo> CanBus<S> {
    /// Build from a validated config and one socket per `cfg.buses` entry (same order).
    pub fn new(cfg: CanConfig, sockets: Vec<S>) -> Result<Self, BusError> {
        cfg.validate()
            .map_err(|_| BusError::Other("invalid CAN config"))?;
        if sockets.len() != cfg.buses.len() {
            return Err(BusError::Other("one socket per configured bus is required"));
        }
        let mut joints = [None; MAX_DOF];
        for (i, j) in cfg.joints.iter().enumerate() {
            let bus = cfg.bus_of(i).ok_or(BusError::BringUp {
                joint: Some(i as u8),
            })?;
            joints[i] = Some(Joint {
                bus,
                proto: j.protocol,
                node: j.node,
                host_id: u32::from(j.host_id),
                limits: j.mit_limits.unwrap_or(MitLimits::MINI_CHEETAH),
                scaling: j.scaling,
                state: Cia402State::NotReadyToSwitchOn,
                cw: 0,
                q: 0.0,
                qd: 0.0,
                tau: 0.0,
                got_pos: false,
                got_vel: false,
                fault_code: 0,
                faulted: false,
                last_hb_ns: None,
                hb_state: None,
            });
        }
        let fd = cfg.buses.iter().map(|b| b.fd).collect();
        let n = cfg.buses.len();
        Ok(Self {
            dof: cfg.joints.len(),
            cfg,
            sockets,
            fd,
            joints,
            counters: vec![BusCounters::default(); n],
            round_failed: vec![false; n],
            seq: 0,
            last_stamp_ns: 0,
            lost: None,
            bring_up_poll: Duration::from_millis(1),
        })
    }

    /// Counters of bus `b` (same order as `cfg.buses`).
    pub fn counters(&self, b: usize) -> BusCounters {
        self.counters.get(b).copied().unwrap_or_default()
    }

    /// The 402 state last reported by joint `j`.
    pub fn drive_state(&self, j: usize) -> Option<Cia402State> {
        self.joints.get(j).copied().flatten().map(|j| j.state)
    }

    /// The sockets (for tests that inspect a replay/emulated socket).
    pub fn sockets_mut(&mut self) -> &mut [S] {
        &mut self.sockets
    }

    fn tx(&mut self, bus: usize, f: &CanFrame) -> Result<(), BusError> {
        let sent = self.sockets[bus].send(f);
        if sent.is_err()
            && let Some(failed) = self.round_failed.get_mut(bus)
        {
            *failed = true;
        }
        match sent {
            Ok(()) => {
                self.counters[bus].tx += 1;
                Ok(())
            }
            Err(IoError::TxFull) => {
                self.counters[bus].tx_full += 1;
                Err(BusError::TxOverflow)
            }
            Err(IoError::Down) => {
                self.lost = Some(bus);
                Err(BusError::Lost)
            }
            Err(IoError::Os { errno }) => Err(BusError::Io { errno }),
        }
    }

    fn joint_index(&self, bus: usize, f: &CanFrame) -> Option<(usize, Kind)> {
        let id = u32::from(f.std_id()?);
        for (i, j) in self.joints[..self.dof].iter().enumerate() {
            let Some(j) = j else { continue };
            if j.bus != bus {
                continue;
            }
            let n = u32::from(j.node);
            let kind = match j.proto {
                ProtocolKind::Cia402 => match id.checked_sub(n) {
                    Some(COB_TPDO1) | Some(COB_TPDO2) => Kind::Tpdo,
                    Some(COB_EMCY) => Kind::Emcy,
                    Some(COB_HEARTBEAT) => Kind::Heartbeat,
                    Some(cia402::COB_SDO_TX) => Kind::Sdo,
                    _ => continue,
                },
                ProtocolKind::Mit => {
                    if id == j.host_id && f.len >= 1 && f.data[0] == j.node {
                        Kind::MitReply
                    } else {
                        continue;
                    }
                }
            };
            return Some((i, kind));
        }
        None
    }

    fn on_frame(&mut self, bus: usize, f: &CanFrame, now_ns: u64) {
        let Some((i, kind)) = self.joint_index(bus, f) else {
            self.counters[bus].unknown_ids += 1;
            return;
        };
        let Some(j) = self.joints[i].as_mut() else {
            return;
        };
        let c = &mut self.counters[bus];
        match kind {
            Kind::Tpdo => match cia402::decode_tpdo(f) {
                Ok((
                    _,
                    Tpdo::StatusPosition {
                        statusword,
                        position_counts,
                    },
                )) => {
                    j.state = Cia402State::from_statusword(statusword);
                    j.q = j.scaling.position_rad(position_counts);
                    j.got_pos = true;
                }
                Ok((_, Tpdo::Velocity { velocity_counts_s })) => {
                    j.qd = j.scaling.velocity_rad_s(velocity_counts_s);
                    j.got_vel = true;
                }
                Ok((_, Tpdo::Full(fb))) => {
                    j.state = Cia402State::from_statusword(fb.statusword);
                    j.q = j.scaling.position_rad(fb.position_counts);
                    j.qd = j.scaling.velocity_rad_s(fb.velocity_counts_s);
                    j.got_pos = true;
                    j.got_vel = true;
                }
                Err(_) => c.bad_dlc += 1,
            },
            Kind::Emcy => match cia402::decode_emcy(f) {
                Ok((_, e)) => {
                    c.emcy += 1;
                    if e.is_fault() {
                        j.faulted = true;
                        j.fault_code = e.code;
                    } else {
                        j.faulted = false;
                        j.fault_code = 0;
                    }
                }
                Err(_) => c.bad_dlc += 1,
            },
            Kind::Heartbeat => match cia402::decode_heartbeat(f) {
                Ok((_, st)) => {
                    j.last_hb_ns = Some(now_ns);
                    j.hb_state = Some(st);
                }
                Err(_) => c.bad_dlc += 1,
            },
            Kind::Sdo => {} // answers arrive during bring-up only; late ones are harmless
            Kind::MitReply => match mit::decode_reply(f, &j.limits) {
                Ok(r) => {
                    let ratio = j.scaling.counts_per_rad;
                    let dir = f64::from(j.scaling.direction.signum());
                    j.q = dir * r.p / ratio + j.scaling.offset_rad;
                    j.qd = dir * r.v / ratio;
                    j.tau = dir * r.t * ratio;
                    j.got_pos = true;
                    j.got_vel = true;
                }
                Err(_) => c.bad_dlc += 1,
            },
        }
    }

    fn drain(&mut self, now_ns: u64) -> Result<(), BusError> {
        for b in 0..self.sockets.len() {
            let mut n = 0;
            loop {
                if n >= self.cfg.rx_budget {
                    self.counters[b].rx_budget_hits += 1;
                    break;
                }
                n += 1;
                match self.sockets[b].try_recv() {
                    Ok(None) => break,
                    Ok(Some(RxFrame::Data(f))) => {
                        self.counters[b].rx += 1;
                        self.on_frame(b, &f, now_ns);
                    }
                    Ok(Some(RxFrame::Remote { .. })) => self.counters[b].remote_frames += 1,
                    Ok(Some(RxFrame::Error { class, .. })) => {
                        self.counters[b].error_frames += 1;
                        if class & ERR_CLASS_BUSOFF != 0 {
                            self.lost = Some(b);
                        }
                    }
                    Err(IoError::Down) => {
                        self.lost = Some(b);
                        break;
                    }
                    Err(IoError::TxFull) => break,
                    Err(IoError::Os { errno }) => return Err(BusError::Io { errno }),
                }
            }
        }
        if self.lost.is_some() {
            return Err(BusError::Lost);
        }
        Ok(())
    }

    fn heartbeat_lost(&self, now_ns: u64) -> bool {
        let t = u64::from(self.cfg.heartbeat_timeout_ms) * 1_000_000;
        t > 0
            && self.joints[..self.dof].iter().flatten().any(|j| {
                j.proto == ProtocolKind::Cia402
                    && j.last_hb_ns.is_some_and(|h| now_ns.saturating_sub(h) > t)
            })
    }

    fn send_sync(&mut self) -> Result<(), BusError> {
        for b in 0..self.sockets.len() {
            let has_402 = self.joints[..self.dof]
                .iter()
                .flatten()
                .any(|j| j.bus == b && j.proto == ProtocolKind::Cia402);
            if has_402 {
                self.tx(b, &cia402::sync_frame())?;
            }
        }
        Ok(())
    }

    fn broadcast_nmt(&mut self, cmd: NmtCommand) -> Result<(), BusError> {
        for i in 0..self.dof {
            let Some(j) = self.joints[i] else { continue };
            if j.proto == ProtocolKind::Cia402 {
                self.tx(j.bus, &cia402::nmt_frame(cmd, j.node))?;
            }
        }
        Ok(())
    }

    fn wait(&self) {
        if !self.bring_up_poll.is_zero() {
            std::thread::sleep(self.bring_up_poll);
        }
    }

    fn configure_sdo(&mut self, i: usize) -> Result<(), BusError> {
        let Some(j) = self.joints[i] else {
            return Ok(());
        };
        let setup = DriveSetup {
            node: j.node,
            rated_torque_nm: j.scaling.rated_torque_nm,
            heartbeat_ms: self.cfg.drive_heartbeat_ms,
            cycle_us: self.cfg.cycle_us,
            sync_window_us: self.cfg.sync_window_us,
            fd: self.fd[j.bus],
        };
        let bring = BusError::BringUp {
            joint: Some(i as u8),
        };
        let writes = cia402::config_sequence(&setup).map_err(|_| bring)?;
        let mut sq = SdoSequencer::new(j.node, writes);
        let timeout = Duration::from_millis(u64::from(self.cfg.sdo_timeout_ms));
        loop {
            match sq.poll().map_err(|_| bring)? {
                SdoProgress::Done => return Ok(()),
                SdoProgress::Send(f) => {
                    self.tx(j.bus, &f)?;
                    let t0 = Instant::now();
                    'wait: loop {
                        while let Some(rx) =
                            self.sockets[j.bus].try_recv().map_err(|_| BusError::Lost)?
                        {
                            if let RxFrame::Data(f) = rx {
                                match sq.on_frame(&f) {
                                    Ok(true) => break 'wait,
                                    Ok(false) => {}
                                    Err(e) => {
                                        log::error!("CAN joint {i}: {e}");
                                        return Err(bring);
                                    }
                                }
                            }
                        }
                        if t0.elapsed() > timeout {
                            log::error!("CAN joint {i}: SDO {:?} timed out", sq.current());
                            return Err(bring);
                        }
                        self.wait();
                    }
                }
                SdoProgress::Waiting => return Err(bring),
            }
        }
    }

    fn send_joint(&mut self, i: usize, tau_nm: f64, mode: CommandMode) -> Result<(), BusError> {
        let Some(j) = self.joints[i] else {
            return Ok(());
        };
        let tau = if mode == CommandMode::Torque && tau_nm.is_finite() {
            tau_nm
        } else {
            0.0
        };
        let frame = match j.proto {
            ProtocolKind::Cia402 => {
                let cw = if mode == CommandMode::SafeState {
                    DriveCommand::QuickStop.controlword()
                } else {
                    DriveCommand::EnableOperation.controlword()
                };
                let permille = j.scaling.torque_permille(tau).unwrap_or(0);
                if let Some(jj) = self.joints[i].as_mut() {
                    jj.cw = cw;
                }
                cia402::encode_rpdo1(
                    j.node,
                    &Rpdo1 {
                        controlword: cw,
                        target_torque_permille: permille,
                    },
                    self.fd[j.bus],
                )
            }
            ProtocolKind::Mit => {
                let t_motor =
                    f64::from(j.scaling.direction.signum()) * tau / j.scaling.counts_per_rad;
                mit::encode_command(u32::from(j.node), &MitCommand::torque(t_motor), &j.limits)
            }
        }
        .map_err(|_| BusError::Protocol {
            joint: Some(i as u8),
        })?;
        self.tx(j.bus, &frame)
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Kind {
    Tpdo,
    Emcy,
    Heartbeat,
    Sdo,
    MitReply,
}

impl<S: CanIo> Bus for CanBus<S> {
    fn name(&self) -> &'static str {
        "can"
    }

    fn dof(&self) -> usize {
        self.dof
    }

    /// NMT pre-operational → SDO configuration (CST, rated torque, PDO mapping, heartbeat, cycle,
    /// sync window) → NMT start → SYNC + RPDO with the 402 sequencer until every drive is
    /// *Operation enabled*; MIT actuators get "enter motor mode" and must answer.
    fn bring_up(&mut self) -> Result<(), BusError> {
        self.broadcast_nmt(NmtCommand::EnterPreOperational)?;
        for i in 0..self.dof {
            if self.joints[i].is_some_and(|j| j.proto == ProtocolKind::Cia402) {
                self.configure_sdo(i)?;
            }
        }
        self.broadcast_nmt(NmtCommand::Start)?;
        for i in 0..self.dof {
            if let Some(j) = self.joints[i].filter(|j| j.proto == ProtocolKind::Mit) {
                self.tx(
                    j.bus,
                    &mit::special_frame(u32::from(j.node), &mit::ENTER_MOTOR_MODE),
                )?;
            }
        }
        let t0 = Instant::now();
        let timeout = Duration::from_millis(u64::from(self.cfg.enable_timeout_ms));
        loop {
            self.drain(0)?;
            let all = self.joints[..self.dof]
                .iter()
                .flatten()
                .all(|j| match j.proto {
                    ProtocolKind::Cia402 => j.state == Cia402State::OperationEnabled,
                    ProtocolKind::Mit => j.got_pos,
                });
            if all {
                // Every CiA 402 drive reached *Operation enabled*, which it does only through
                // RPDOs, i.e. in NMT *operational*: a heartbeat state seen so far may predate
                // the NMT start and would flag a healthy drive `NOT_ENABLED` until its next
                // heartbeat.
                for j in self.joints[..self.dof].iter_mut().flatten() {
                    j.got_pos = false;
                    j.got_vel = false;
                    j.last_hb_ns = None;
                    j.hb_state = None;
                }
                // Prime the first state: drives answer only a command round (TPDOs on SYNC, MIT
                // replies to a command) and the runner sends nothing until it has a state, so
                // one zero-torque round now leaves the answers waiting for its first poll.
                for i in 0..self.dof {
                    self.send_joint(i, 0.0, CommandMode::ZeroTorque)?;
                }
                self.send_sync()?;
                return Ok(());
            }
            if t0.elapsed() > timeout {
                let bad = self.joints[..self.dof].iter().position(|j| {
                    j.is_some_and(|j| {
                        j.proto == ProtocolKind::Cia402 && j.state != Cia402State::OperationEnabled
                    })
                });
                log::error!(
                    "CAN: drives not enabled within {} ms (joint {bad:?})",
                    self.cfg.enable_timeout_ms
                );
                return Err(BusError::BringUp {
                    joint: bad.map(|b| b as u8),
                });
            }
            for i in 0..self.dof {
                let Some(j) = self.joints[i] else { continue };
                if j.proto == ProtocolKind::Cia402 {
                    let cw = cia402::controlword_towards_enabled(j.state, j.cw);
                    if let Some(jj) = self.joints[i].as_mut() {
                        jj.cw = cw;
                    }
                    let f = cia402::encode_rpdo1(
                        j.node,
                        &Rpdo1 {
                            controlword: cw,
                            target_torque_permille: 0,
                        },
                        self.fd[j.bus],
                    )
                    .map_err(|_| BusError::BringUp {
                        joint: Some(i as u8),
                    })?;
                    self.tx(j.bus, &f)?;
                }
            }
            self.send_sync()?;
            self.wait();
        }
    }

    fn poll(&mut self, now_ns: u64) -> Result<Option<JointState>, BusError> {
        self.drain(now_ns)?;
        if self.heartbeat_lost(now_ns) {
            return Err(BusError::Lost);
        }
        let ready = self.joints[..self.dof]
            .iter()
            .flatten()
            .all(|j| j.got_pos && j.got_vel);
        if !ready {
            return Ok(None);
        }
        self.seq += 1;
        let mut s = JointState {
            seq: self.seq,
            stamp_ns: now_ns.max(self.last_stamp_ns),
            dof: self.dof as u32,
            ..JointState::ZERO
        };
        self.last_stamp_ns = s.stamp_ns;
        for (i, j) in self.joints[..self.dof].iter_mut().enumerate() {
            let Some(j) = j else { continue };
            j.got_pos = false;
            j.got_vel = false;
            s.q[i] = j.q;
            s.qd[i] = j.qd;
            s.tau_measured[i] = if j.tau.is_finite() { j.tau } else { 0.0 };
            let fault = j.faulted || (j.proto == ProtocolKind::Cia402 && j.state.is_fault());
            if fault {
                if s.fault_mask == 0 {
                    s.fault_code = u32::from(j.fault_code);
                }
                s.fault_mask |= 1 << i;
                s.status |= status::DRIVE_FAULT;
            }
            let not_enabled = j.proto == ProtocolKind::Cia402
                && (!j.state.torque_enabled()
                    || j.hb_state.is_some_and(|h| h != NmtState::Operational));
            if not_enabled {
                s.status |= status::NOT_ENABLED;
            }
        }
        Ok(Some(s))
    }

    fn send(&mut self, cmd: &JointCommand) -> Result<(), BusError> {
        let mode = cmd.mode().unwrap_or(CommandMode::SafeState);
        let mut first_err = None;
        self.round_failed.fill(false);
        for i in 0..self.dof {
            if let Err(e) = self.send_joint(i, cmd.tau[i], mode) {
                first_err.get_or_insert(e);
            }
        }
        if let Err(e) = self.send_sync() {
            first_err.get_or_insert(e);
        }
        for (c, &failed) in self.counters.iter_mut().zip(&self.round_failed) {
            if failed {
                c.rounds_failed += 1;
            } else {
                c.rounds += 1;
            }
        }
        match (first_err, self.lost) {
            (_, Some(_)) => Err(BusError::Lost),
            (Some(e), None) => Err(e),
            (None, None) => Ok(()),
        }
    }

    fn safe_state(&mut self) {
        for i in 0..self.dof {
            let _ = self.send_joint(i, 0.0, CommandMode::SafeState);
            if let Some(j) = self.joints[i].filter(|j| j.proto == ProtocolKind::Mit) {
                let _ = self.tx(
                    j.bus,
                    &mit::special_frame(u32::from(j.node), &mit::EXIT_MOTOR_MODE),
                );
            }
        }
        let _ = self.send_sync();
    }
}

/// At teardown the counters of every bus go to the log, one line per interface
/// (`CAN counters <iface>: rx=… error_frames=… unknown_ids=… bad_dlc=…`): what the transport
/// ignored during the run (the HIL suite reads them).
impl<S: CanIo> Drop for CanBus<S> {
    fn drop(&mut self) {
        for (b, c) in self.cfg.buses.iter().zip(&self.counters) {
            log::info!(
                "CAN counters {}: rx={} tx={} error_frames={} remote_frames={} unknown_ids={} bad_dlc={} emcy={} tx_full={} rx_budget_hits={} rounds={} rounds_failed={}",
                b.interface,
                c.rx,
                c.tx,
                c.error_frames,
                c.remote_frames,
                c.unknown_ids,
                c.bad_dlc,
                c.emcy,
                c.tx_full,
                c.rx_budget_hits,
                c.rounds,
                c.rounds_failed
            );
        }
    }
}
