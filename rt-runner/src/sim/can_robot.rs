//! The simulated robot over CAN: one emulated drive per joint ([`EmulatedCia402Drive`] /
//! [`EmulatedMitActuator`]) on the buses of the runner's `[can]` map, and ONE coupled [`Plant`]
//! for all joints. Used by `toptrack sim-robot --transport can` and the HIL guest.
//!
//! # Lockstep timing
//!
//! `toptrack simulate` measures `x_k`, computes `τ_k` from it, holds `τ_k` over one period and
//! measures `x_{k+1}`. The runner's command round is: every joint's command (CiA 402 RPDO1 with
//! the target torque; MIT command), then one SYNC per CiA 402 bus; its next poll reads the answers
//! (CiA 402: TPDOs the drives send on SYNC; MIT: the reply to each command). So in lockstep the
//! robot collects a whole round across all buses — the RPDOs latch the targets, the SYNCs and the
//! MIT commands are held back — then applies every joint's `τ_k` to the plant for exactly one
//! period, sets the drives' actual values to `x_{k+1}`, and only then lets the drives answer
//! (the SYNCs reach the drives, the MIT actuators reply). The answers to round k therefore carry
//! `x_{k+1}`: the same sequence as `simulate`, with no extra period of delay. Frames that arrive
//! on a bus after its part of the round (the next round's commands) wait until the round is done.
//!
//! A round is complete when every CiA 402 bus has sent its SYNC and every MIT joint in cyclic
//! operation (it has received a command before) has its command; on a robot of MIT buses only,
//! when every joint has its command (the runner's first round may arrive in pieces).
//!
//! # Brakes
//!
//! As the iceoryx2 robot: the brakes hold the robot (q fixed, q̇ = 0) until the first round that
//! commands a torque (beyond the wire's resolution of zero; the bring-up rounds and the runner's zero-torque priming round leave the
//! state `x_0` untouched), and again once no drive is in operation (CiA 402 not *Operation
//! enabled* — quick stop, fault, timeout; MIT out of motor mode or timed out).
//!
//! # Fault injection ([`CanFaults`], by command round, from 1, bring-up rounds included)
//!
//! Dropped cyclic answers (TPDOs, MIT replies: at random from the first torque round on, or a
//! burst), frozen actual values (the drives keep answering the last values), a drive fault (CiA
//! 402: *Fault* + EMCY; MIT: out of motor mode, zero torque), and drives that stop answering.

use anyhow::{Context, Result, bail, ensure};

use super::SplitMix64;
use super::plant::Plant;
use crate::bus::can::cia402::{COB_SYNC, COB_TPDO1, COB_TPDO2, Scaling, sync_frame};
use crate::bus::can::config::{CanConfig, ProtocolKind};
use crate::bus::can::emu_cia402::{DriveEmuConfig, EmulatedCia402Drive};
use crate::bus::can::emu_mit::EmulatedMitActuator;
use crate::bus::can::frames::{CanFrame, RxFrame};
use crate::bus::can::io::CanIo;
use crate::bus::can::mit::{self, MitFrame, MitLimits};

/// CiA 402 error code of the injected drive fault (0x2310: "continuous over-current").
pub const INJECTED_FAULT_CODE: u16 = 0x2310;

/// How the robot runs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RobotOptions {
    /// Plant period \[s\] (the runner's `period_us`).
    pub period_s: f64,
    /// RK4 sub-steps per period.
    pub substeps: usize,
    /// Advance exactly one period per command round ([`CanRobot::poll`]); otherwise the caller
    /// advances the plant in real time ([`CanRobot::advance_period`]).
    pub lockstep: bool,
    /// The drives' own command timeout (CiA 402 RPDO timeout, MIT command timeout) \[ms\].
    pub drive_timeout_ms: u64,
}

/// `<len>` consecutive rounds from round `<from>` on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RoundSpan {
    /// First round.
    pub from: u64,
    /// Number of rounds.
    pub len: u64,
}

impl RoundSpan {
    fn contains(self, round: u64) -> bool {
        round >= self.from && round - self.from < self.len
    }
}

/// Faults injected into what the drives do and send.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct CanFaults {
    /// Probability that a cyclic answer frame is dropped (each frame on its own), from the first
    /// round that commands torque on.
    pub drop_p: f64,
    /// Seed of the random drops.
    pub seed: u64,
    /// Drop every cyclic answer of these rounds.
    pub drop_burst: Option<RoundSpan>,
    /// After this round the drives keep answering the values of that round.
    pub freeze_after: Option<u64>,
    /// `(joint, round)`: the joint's drive faults in that round.
    pub drive_fault: Option<(usize, u64)>,
    /// After this round no drive sends anything (answers, heartbeats, EMCY).
    pub stop_answering_after: Option<u64>,
}

/// What was injected so far.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct FaultCounts {
    /// Cyclic answer frames dropped (random or burst).
    pub dropped: u64,
    /// Rounds answered with frozen values.
    pub frozen: u64,
    /// Rounds with the injected drive fault active.
    pub drive_fault_rounds: u64,
    /// Frames not sent because the drives stopped answering.
    pub unanswered: u64,
}

enum Drive {
    Cia402(EmulatedCia402Drive),
    Mit(EmulatedMitActuator),
}

struct Joint {
    bus: usize,
    node: u8,
    host_id: u32,
    scaling: Scaling,
    limits: MitLimits,
    drive: Drive,
    /// MIT: this round's command, held until the round is complete.
    pending: Option<CanFrame>,
    /// MIT: has received a command (takes part in every round from then on).
    cyclic: bool,
}

struct RobotBus<S> {
    io: S,
    protocol: ProtocolKind,
    /// CiA 402: this round's SYNC arrived (held until the round is complete).
    sync_pending: bool,
    /// The first frame after this bus's part of the round.
    held: Option<CanFrame>,
}

/// The simulated robot on one [`CanIo`] socket per configured bus.
pub struct CanRobot<const D: usize, S: CanIo> {
    plant: Plant<D>,
    opts: RobotOptions,
    joints: Vec<Joint>,
    buses: Vec<RobotBus<S>>,
    brakes: bool,
    rounds: u64,
    periods: u64,
    commands: u64,
    last_command_ns: Option<u64>,
    faults: CanFaults,
    rng: SplitMix64,
    counts: FaultCounts,
    max_abs_tau: [f64; D],
    out: Vec<CanFrame>,
}

impl<const D: usize, S: CanIo> CanRobot<D, S> {
    /// The robot for the runner's `[can]` map `cfg` (validated here), one socket per
    /// `cfg.buses` entry (same order), starting at the plant's state with the brakes on.
    ///
    /// # Errors
    /// An invalid map, a joint count other than D, a socket count other than the bus count, or
    /// a fault naming a joint that does not exist.
    pub fn new(
        cfg: &CanConfig,
        sockets: Vec<S>,
        plant: Plant<D>,
        opts: RobotOptions,
        faults: CanFaults,
    ) -> Result<Self> {
        cfg.validate()
            .context("the runner config's [can] section")?;
        ensure!(
            cfg.joints.len() == D,
            "config key `can.joints`: {} joints configured, the robot has {D}",
            cfg.joints.len()
        );
        ensure!(
            sockets.len() == cfg.buses.len(),
            "{} sockets for {} configured buses",
            sockets.len(),
            cfg.buses.len()
        );
        ensure!(
            opts.period_s.is_finite() && opts.period_s > 0.0,
            "the plant period must be positive, is {} s",
            opts.period_s
        );
        ensure!(
            (0.0..=1.0).contains(&faults.drop_p),
            "drop probability {} is not in [0, 1]",
            faults.drop_p
        );
        if let Some((j, _)) = faults.drive_fault {
            ensure!(
                j < D,
                "drive fault on joint {j}: the robot has joints 0..{D}"
            );
        }
        let timeout_ns = opts.drive_timeout_ms.saturating_mul(1_000_000);
        let mut joints = Vec::with_capacity(D);
        for (i, j) in cfg.joints.iter().enumerate() {
            let bus = cfg
                .bus_of(i)
                .with_context(|| format!("config key `can.joints[{i}].interface`"))?;
            let limits = j.mit_limits.unwrap_or(MitLimits::MINI_CHEETAH);
            let drive = match j.protocol {
                ProtocolKind::Cia402 => Drive::Cia402(EmulatedCia402Drive::new(DriveEmuConfig {
                    node: j.node,
                    rpdo_timeout_ns: timeout_ns,
                    fd: cfg.buses[bus].fd,
                })),
                ProtocolKind::Mit => Drive::Mit(EmulatedMitActuator::new(
                    j.node,
                    u32::from(j.host_id),
                    limits,
                    timeout_ns,
                )),
            };
            joints.push(Joint {
                bus,
                node: j.node,
                host_id: u32::from(j.host_id),
                scaling: j.scaling,
                limits,
                drive,
                pending: None,
                cyclic: false,
            });
        }
        let buses = sockets
            .into_iter()
            .enumerate()
            .map(|(b, io)| RobotBus {
                io,
                // One protocol per bus (validated); a bus without joints behaves as MIT (no SYNC
                // expected).
                protocol: joints
                    .iter()
                    .find(|j| j.bus == b)
                    .map_or(ProtocolKind::Mit, |j| match j.drive {
                        Drive::Cia402(_) => ProtocolKind::Cia402,
                        Drive::Mit(_) => ProtocolKind::Mit,
                    }),
                sync_pending: false,
                held: None,
            })
            .collect();
        let mut robot = Self {
            plant,
            opts,
            joints,
            buses,
            brakes: true,
            rounds: 0,
            periods: 0,
            commands: 0,
            last_command_ns: None,
            rng: SplitMix64::new(faults.seed),
            faults,
            counts: FaultCounts::default(),
            max_abs_tau: [0.0; D],
            out: Vec::with_capacity(64),
        };
        robot.set_actuals();
        Ok(robot)
    }

    /// Command rounds so far (lockstep), or plant periods (real time).
    pub fn rounds(&self) -> u64 {
        self.rounds
    }

    /// Plant periods integrated with the brakes released.
    pub fn periods(&self) -> u64 {
        self.periods
    }

    /// Torque commands received (CiA 402 RPDOs and MIT commands, all joints).
    pub fn commands(&self) -> u64 {
        self.commands
    }

    /// When the last torque command arrived (the `now_ns` of that poll).
    pub fn last_command_ns(&self) -> Option<u64> {
        self.last_command_ns
    }

    /// Whether the brakes hold the robot.
    pub fn brakes_engaged(&self) -> bool {
        self.brakes
    }

    /// The plant.
    pub fn plant(&self) -> &Plant<D> {
        &self.plant
    }

    /// Max |τ| applied per joint so far \[N·m\].
    pub fn max_abs_tau(&self) -> [f64; D] {
        self.max_abs_tau
    }

    /// What was injected.
    pub fn fault_counts(&self) -> FaultCounts {
        self.counts
    }

    /// Whether joint `j`'s drive applies torque (CiA 402 *Operation enabled*; MIT in motor mode
    /// and not timed out).
    pub fn in_operation(&self, j: usize, now_ns: u64) -> bool {
        match &self.joints[j].drive {
            Drive::Cia402(d) => d.state().torque_enabled(),
            Drive::Mit(a) => a.motor_mode() && !a.timed_out(now_ns),
        }
    }

    /// Joint torques the drives apply now \[N·m\], joint side (direction and gear of the map).
    pub fn applied_torques(&self, now_ns: u64) -> [f64; D] {
        std::array::from_fn(|j| {
            let jt = &self.joints[j];
            match &jt.drive {
                Drive::Cia402(d) => jt.scaling.torque_nm(d.applied_torque_permille()),
                Drive::Mit(a) => {
                    f64::from(jt.scaling.direction.signum())
                        * a.applied_torque_nm(now_ns)
                        * jt.scaling.counts_per_rad
                }
            }
        })
    }

    /// The largest |τ| that means "no torque" on joint j's wire \[N·m\]: CiA 402 carries zero
    /// exactly; the MIT command's 12-bit torque field has no code for zero, its nearest code is
    /// half a step away, so anything within one step is zero.
    fn zero_torque_band(&self, j: usize) -> f64 {
        let jt = &self.joints[j];
        match jt.drive {
            Drive::Cia402(_) => 0.0,
            Drive::Mit(_) => {
                (jt.limits.t_max - jt.limits.t_min) / 4095.0 * jt.scaling.counts_per_rad
            }
        }
    }

    /// Run the drives' periodic work, take every frame waiting on the sockets and, in lockstep,
    /// complete every command round that is whole (plant step, then the answers). Returns the
    /// rounds completed.
    ///
    /// # Errors
    /// The plant failed (non-finite state).
    pub fn poll(&mut self, now_ns: u64) -> Result<u64> {
        for b in 0..self.buses.len() {
            self.out.clear();
            for j in &mut self.joints {
                if j.bus == b
                    && let Drive::Cia402(d) = &mut j.drive
                {
                    d.tick(now_ns, &mut self.out);
                }
            }
            self.send_out(b);
        }
        let mut completed = 0;
        loop {
            self.drain_all(now_ns);
            if !(self.opts.lockstep && self.round_ready()) {
                self.brake_when_idle(now_ns);
                return Ok(completed);
            }
            if self.has_cia402() {
                // The runner sends every command before the SYNCs: once they are in, the MIT
                // commands of the round are queued too, on buses drained before the SYNC came.
                self.drain_all(now_ns);
            }
            self.complete_round(now_ns)?;
            completed += 1;
            for b in 0..self.buses.len() {
                if let Some(f) = self.buses[b].held.take() {
                    self.on_frame(b, f, now_ns);
                }
            }
        }
    }

    /// Take every waiting frame on every bus, up to each bus's first frame after its part of
    /// the round.
    fn drain_all(&mut self, now_ns: u64) {
        for b in 0..self.buses.len() {
            while self.buses[b].held.is_none() {
                match self.buses[b].io.try_recv() {
                    Ok(Some(RxFrame::Data(f))) => self.on_frame(b, f, now_ns),
                    // Remote and error frames mean nothing to a drive.
                    Ok(Some(_)) => {}
                    // Nothing waiting, or the interface is down (it may come back).
                    Ok(None) | Err(_) => break,
                }
            }
        }
    }

    /// Between rounds a drive can leave operation (MIT exit motor mode, a drive's own timeout):
    /// once none is left, the brakes hold the robot at once.
    fn brake_when_idle(&mut self, now_ns: u64) {
        if !self.brakes && !(0..D).any(|j| self.in_operation(j, now_ns)) {
            self.brakes = true;
            self.plant.qd = [0.0; D];
            if !self.frozen() {
                self.set_actuals();
            }
        }
    }

    /// Real time: one plant period under the torques the drives apply now (their answers carry
    /// the new state from then on).
    ///
    /// # Errors
    /// The plant failed (non-finite state).
    pub fn advance_period(&mut self, now_ns: u64) -> Result<()> {
        self.rounds += 1;
        self.step_plant(now_ns)
    }

    fn is_command(&self, b: usize, f: &CanFrame) -> Option<usize> {
        let id = u32::from(f.std_id()?);
        self.joints.iter().position(|j| {
            j.bus == b
                && match j.drive {
                    Drive::Cia402(_) => {
                        id == crate::bus::can::cia402::COB_RPDO1 + u32::from(j.node)
                    }
                    Drive::Mit(_) => {
                        id == u32::from(j.node)
                            && matches!(
                                mit::decode_actuator_frame(f, &j.limits),
                                Ok(MitFrame::Command(_))
                            )
                    }
                }
        })
    }

    fn bus_part_complete(&self, b: usize) -> bool {
        match self.buses[b].protocol {
            ProtocolKind::Cia402 => self.buses[b].sync_pending,
            ProtocolKind::Mit => {
                let mut on_bus = self.joints.iter().filter(|j| j.bus == b).peekable();
                on_bus.peek().is_some() && on_bus.all(|j| j.pending.is_some())
            }
        }
    }

    fn has_cia402(&self) -> bool {
        self.buses
            .iter()
            .any(|b| b.protocol == ProtocolKind::Cia402)
    }

    fn round_ready(&self) -> bool {
        let started = self.buses.iter().any(|b| b.sync_pending)
            || self.joints.iter().any(|j| j.pending.is_some());
        // Without CiA 402 buses a round is every MIT joint's command (the runner's first round
        // may reach the robot in pieces); with them the SYNCs close it, and MIT joints take part
        // once they have had a command.
        let has_402 = self.has_cia402();
        started
            && self
                .buses
                .iter()
                .all(|b| b.protocol != ProtocolKind::Cia402 || b.sync_pending)
            && self.joints.iter().all(|j| match j.drive {
                Drive::Cia402(_) => true,
                Drive::Mit(_) => j.pending.is_some() || (has_402 && !j.cyclic),
            })
    }

    fn on_frame(&mut self, b: usize, f: CanFrame, now_ns: u64) {
        let command = self.is_command(b, &f);
        if self.opts.lockstep {
            if self.bus_part_complete(b) {
                self.buses[b].held = Some(f);
                return;
            }
            let is_sync = f.id == COB_SYNC && f.len == 0;
            if is_sync && self.buses[b].protocol == ProtocolKind::Cia402 {
                self.buses[b].sync_pending = true;
                return;
            }
            if let Some(j) = command
                && matches!(self.joints[j].drive, Drive::Mit(_))
            {
                if self.joints[j].pending.is_some() {
                    self.buses[b].held = Some(f);
                } else {
                    self.count_command(now_ns);
                    self.joints[j].pending = Some(f);
                    self.joints[j].cyclic = true;
                }
                return;
            }
        }
        if command.is_some() {
            self.count_command(now_ns);
        }
        self.deliver(b, &f, now_ns);
    }

    fn count_command(&mut self, now_ns: u64) {
        self.commands += 1;
        self.last_command_ns = Some(now_ns);
    }

    /// `f` reaches every drive on bus `b`; their answers go out.
    fn deliver(&mut self, b: usize, f: &CanFrame, now_ns: u64) {
        self.out.clear();
        for j in &mut self.joints {
            if j.bus != b {
                continue;
            }
            match &mut j.drive {
                Drive::Cia402(d) => d.on_frame(f, now_ns, &mut self.out),
                Drive::Mit(a) => a.on_frame(f, now_ns, &mut self.out),
            }
        }
        self.send_out(b);
    }

    fn complete_round(&mut self, now_ns: u64) -> Result<()> {
        self.rounds += 1;
        for j in &mut self.joints {
            if let (Drive::Mit(a), Some(f)) = (&mut j.drive, j.pending.as_ref()) {
                a.receive(f, now_ns);
            }
        }
        self.step_plant(now_ns)?;
        // The answers, now that the actual values are x_{k+1}.
        let sync = sync_frame();
        for b in 0..self.buses.len() {
            if std::mem::take(&mut self.buses[b].sync_pending) {
                self.deliver(b, &sync, now_ns);
            }
            self.out.clear();
            for j in &mut self.joints {
                if j.bus == b
                    && let (Drive::Mit(a), Some(_)) = (&j.drive, j.pending.take())
                {
                    a.reply(now_ns, &mut self.out);
                }
            }
            self.send_out(b);
        }
        Ok(())
    }

    /// The faults of this round, the brakes, one plant period, the drives' actual values.
    fn step_plant(&mut self, now_ns: u64) -> Result<()> {
        let round = self.rounds;
        if let Some((j, at)) = self.faults.drive_fault {
            if round == at {
                let b = self.joints[j].bus;
                self.out.clear();
                match &mut self.joints[j].drive {
                    Drive::Cia402(d) => d.inject_fault(INJECTED_FAULT_CODE, &mut self.out),
                    Drive::Mit(a) => a.inject_fault(),
                }
                self.send_out(b);
            }
            if round >= at {
                self.counts.drive_fault_rounds += 1;
            }
        }
        let tau = self.applied_torques(now_ns);
        let active = (0..D).any(|j| self.in_operation(j, now_ns));
        let commands_torque = (0..D).any(|j| tau[j].abs() > self.zero_torque_band(j));
        if self.brakes && active && commands_torque {
            self.brakes = false;
        } else if !self.brakes && !active {
            self.brakes = true;
        }
        if self.brakes {
            self.plant.qd = [0.0; D];
        } else {
            if tau.iter().any(|t| !t.is_finite()) {
                bail!("round {round}: a drive applies a non-finite torque {tau:?}");
            }
            self.plant
                .step(&tau, self.opts.period_s, self.opts.substeps)
                .with_context(|| format!("plant at round {round}"))?;
            self.periods += 1;
            for (m, t) in self.max_abs_tau.iter_mut().zip(&tau) {
                *m = m.max(t.abs());
            }
        }
        if self.frozen() {
            self.counts.frozen += 1;
        } else {
            self.set_actuals();
        }
        Ok(())
    }

    /// Whether the drives answer frozen values this round (`--freeze-after`).
    fn frozen(&self) -> bool {
        self.faults.freeze_after.is_some_and(|c| self.rounds > c)
    }

    /// The drives' actual values from the plant (encoder counts / motor radians of the map).
    fn set_actuals(&mut self) {
        for (i, j) in self.joints.iter_mut().enumerate() {
            let (q, qd) = (self.plant.q[i], self.plant.qd[i]);
            let s = &j.scaling;
            match &mut j.drive {
                Drive::Cia402(d) => d.set_actual(
                    s.counts_from_rad(q).unwrap_or(0),
                    s.counts_s_from_rad_s(qd).unwrap_or(0),
                ),
                Drive::Mit(a) => {
                    let dir = f64::from(s.direction.signum());
                    a.set_actual(
                        dir * (q - s.offset_rad) * s.counts_per_rad,
                        dir * qd * s.counts_per_rad,
                    );
                }
            }
        }
    }

    fn is_cyclic_answer(&self, f: &CanFrame) -> bool {
        let id = f.id;
        self.joints.iter().any(|j| match j.drive {
            Drive::Cia402(_) => {
                id == COB_TPDO1 + u32::from(j.node) || id == COB_TPDO2 + u32::from(j.node)
            }
            Drive::Mit(_) => id == j.host_id && f.len >= 1 && f.data[0] == j.node,
        })
    }

    /// Send `self.out` on bus `b` through the fault stage.
    fn send_out(&mut self, b: usize) {
        let round = self.rounds;
        let silent = self.faults.stop_answering_after.is_some_and(|c| round > c);
        let in_burst = self.faults.drop_burst.is_some_and(|s| s.contains(round));
        let random = self.faults.drop_p > 0.0 && !self.brakes;
        let out = std::mem::take(&mut self.out);
        for f in &out {
            if silent {
                self.counts.unanswered += 1;
                continue;
            }
            if self.is_cyclic_answer(f)
                && (in_burst || (random && self.rng.unit() < self.faults.drop_p))
            {
                self.counts.dropped += 1;
                continue;
            }
            // A full queue loses the frame, as it would on a real bus.
            let _ = self.buses[b].io.send(f);
        }
        self.out = out;
    }
}

#[cfg(test)]
mod tests;
