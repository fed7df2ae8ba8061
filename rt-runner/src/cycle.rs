//! The loop: state machine, watchdog, torque clamp, timing. Generic over the transport
//! ([`Bus`]), the law ([`Controller`]) and the [`Clock`] so that every safety case runs in unit
//! tests with a [`MockClock`] and the replay bus, without sleeping.
//!
//! After [`Runner::new`] (which allocates everything) nothing in [`Runner::run`] /
//! [`Runner::cycle`] allocates, locks or blocks except the clock's sleep (see
//! `tests/no_alloc.rs`).

use core::fmt;
use core::sync::atomic::{AtomicBool, Ordering};
use std::panic::AssertUnwindSafe;

use crate::bus::{Bus, BusError};
use crate::controller::{ControlOutput, Controller, JointSample, StepStatus};
use crate::messages::{CommandMode, JointCommand, JointState, MAX_DOF, status};
use crate::telemetry::Metrics;
use toptrack_core::tracking::{StartRefused, Trip};

/// Time source and pacing.
pub trait Clock {
    /// `CLOCK_MONOTONIC`-like now, ns.
    fn now_ns(&mut self) -> u64;
    /// Sleep until the absolute time `deadline_ns`.
    fn sleep_until(&mut self, deadline_ns: u64);
}

/// The real clock (`clock_gettime` / `clock_nanosleep(TIMER_ABSTIME)`).
#[derive(Debug, Clone, Copy, Default)]
pub struct MonotonicClock;

impl Clock for MonotonicClock {
    fn now_ns(&mut self) -> u64 {
        crate::rt::now_ns()
    }
    fn sleep_until(&mut self, deadline_ns: u64) {
        crate::rt::sleep_until_ns(deadline_ns);
    }
}

/// A clock for tests: `sleep_until` jumps to the deadline plus `wake_latency_ns`; the second
/// `now_ns` of a cycle (the runner's end-of-cycle reading) adds `compute_ns(cycle)`.
#[derive(Debug, Clone)]
pub struct MockClock {
    /// Current time.
    pub now: u64,
    /// Added to every wake-up.
    pub wake_latency_ns: u64,
    /// Simulated compute time per cycle index.
    pub compute_ns: fn(u64) -> u64,
    cycle: u64,
    reads: u32,
}

impl MockClock {
    /// Starts at 1 s, 0 latency, 10 µs compute.
    #[must_use]
    pub fn new() -> Self {
        Self {
            now: 1_000_000_000,
            wake_latency_ns: 0,
            compute_ns: |_| 10_000,
            cycle: 0,
            reads: 0,
        }
    }
}

impl Default for MockClock {
    fn default() -> Self {
        Self::new()
    }
}

impl Clock for MockClock {
    fn now_ns(&mut self) -> u64 {
        self.reads += 1;
        if self.reads == 2 {
            self.now += (self.compute_ns)(self.cycle);
        }
        self.now
    }
    fn sleep_until(&mut self, deadline_ns: u64) {
        self.now = self.now.max(deadline_ns) + self.wake_latency_ns;
        self.cycle += 1;
        self.reads = 0;
    }
}

/// Runner states.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RunState {
    /// Constructed; the bus is not up.
    Idle,
    /// Bus up, waiting for the first valid joint state; nothing is sent.
    Armed,
    /// Following the path with `Controller::step`.
    Tracking,
    /// Path-preserving stop with `Controller::stop_step`.
    Stopping,
    /// At rest (path end or completed stop), holding for `hold_cycles`, then exit.
    Done,
    /// No safe torque can be computed: safe state sent, exit non-zero.
    Fault,
}

/// Why a transition happened (also the stop trigger).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Reason {
    /// `Bus::bring_up` succeeded.
    BusUp,
    /// `Bus::bring_up` failed.
    BringUpFailed(BusError),
    /// First valid joint state.
    FirstState,
    /// The controller reported the end of the path.
    PathFinished,
    /// `stop_step` reached ṡ = 0 and holds.
    StopComplete,
    /// The hold time elapsed (leaving the loop).
    HoldElapsed,
    /// The next motion starts from the hold ([`Runner::start_next`]).
    NextMotion,
    /// The running motion was cancelled ([`Runner::serve_motions`]).
    Cancelled,
    /// SIGINT/SIGTERM.
    Signal,
    /// The configured cycle limit was reached.
    CycleLimit,
    /// No fresh joint state for `cycles` cycles.
    StaleState {
        /// Consecutive cycles without a fresh state.
        cycles: u32,
    },
    /// A NaN/∞ in q or q̇.
    NonFinite {
        /// Joint index.
        joint: u8,
    },
    /// q outside `[q_min, q_max]`.
    PositionOutOfRange {
        /// Joint index.
        joint: u8,
        /// Value, rad.
        q: f64,
    },
    /// |q̇| above `qd_max`.
    VelocityOutOfRange {
        /// Joint index.
        joint: u8,
        /// Value, rad/s.
        qd: f64,
    },
    /// A drive answers with fresh sequence numbers but stale values (see
    /// [`Params::freeze_cycles`]).
    FrozenJoint {
        /// Joint index.
        joint: u8,
        /// The velocity it keeps reporting, rad/s.
        qd: f64,
    },
    /// Sequence numbers skipped.
    SeqGap {
        /// Expected next seq.
        expected: u64,
        /// Received seq.
        got: u64,
    },
    /// An older sequence number after a newer one.
    SeqReordered {
        /// Last accepted seq.
        last: u64,
        /// Received seq.
        got: u64,
    },
    /// The state's `dof` does not match the table.
    DofMismatch {
        /// Received dof.
        got: u32,
    },
    /// A drive reports a fault.
    DriveFault {
        /// Faulted joints (bit i = joint i).
        mask: u32,
        /// Drive fault code.
        code: u32,
    },
    /// A drive is not in its torque-accepting state ([`status::NOT_ENABLED`], e.g. CiA 402
    /// not *Operation enabled* or its NMT state not *operational*): the torque sent is not applied.
    DriveNotEnabled,
    /// The transport failed.
    BusLost(BusError),
    /// No joint state: neither tracking nor a path-preserving stop is possible.
    NoState,
    /// The controller returned `Failed` or a non-finite torque.
    ControllerFailed,
    /// The first state is too far from the path's start: nothing was commanded (exit 2).
    StartRefused(StartRefused),
    /// Supervision: the arm lost the path (following error) or the law left its sets for too
    /// long (fallback run): path-preserving stop.
    Supervision(Trip),
    /// Supervision during the stop: the arm drifts off the path it is stopping on: safe state.
    StopLostPath(Trip),
    /// The robot side engaged its brakes or safe torque off ([`status::SAFE_STATE`]) after it
    /// had released them for tracking: no torque is applied, so no stop along the path either.
    RobotSafeState,
    /// The robot side reports that the command stream stopped ([`status::NO_COMMAND`], its
    /// own watchdog fired).
    RobotSawNoCommand,
    /// The loop panicked (in the law, the transport or the runner itself).
    Panicked,
}

impl fmt::Display for Reason {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::BusUp => write!(f, "bus up"),
            Self::BringUpFailed(e) => write!(f, "bring-up failed: {e}"),
            Self::FirstState => write!(f, "first valid joint state"),
            Self::PathFinished => write!(f, "path finished"),
            Self::StopComplete => write!(f, "stop complete, holding"),
            Self::HoldElapsed => write!(f, "hold time elapsed"),
            Self::NextMotion => write!(f, "next motion"),
            Self::Cancelled => write!(f, "cancelled by a client"),
            Self::Signal => write!(f, "SIGINT/SIGTERM"),
            Self::CycleLimit => write!(f, "cycle limit reached"),
            Self::StaleState { cycles } => write!(f, "no fresh joint state for {cycles} cycles"),
            Self::NonFinite { joint } => write!(f, "non-finite q/qd at joint {joint}"),
            Self::PositionOutOfRange { joint, q } => {
                write!(f, "joint {joint} position {q} rad out of range")
            }
            Self::VelocityOutOfRange { joint, qd } => {
                write!(f, "joint {joint} velocity {qd} rad/s out of range")
            }
            Self::FrozenJoint { joint, qd } => write!(
                f,
                "frozen joint {joint}: position unchanged in consecutive fresh states while reporting {qd} rad/s"
            ),
            Self::SeqGap { expected, got } => {
                write!(f, "sequence gap: expected {expected}, got {got}")
            }
            Self::SeqReordered { last, got } => write!(f, "sequence reordered: {got} after {last}"),
            Self::DofMismatch { got } => write!(f, "state has {got} joints"),
            Self::DriveFault { mask, code } => {
                write!(f, "drive fault (joints {mask:#b}, code {code:#x})")
            }
            Self::DriveNotEnabled => write!(f, "a drive is not enabled"),
            Self::BusLost(e) => write!(f, "{e}"),
            Self::NoState => write!(f, "no joint state: zero torque / safe state"),
            Self::ControllerFailed => write!(f, "controller failed"),
            Self::StartRefused(r) => write!(f, "refusing to arm: {r}"),
            Self::Supervision(t) => write!(f, "{t}"),
            Self::StopLostPath(t) => write!(f, "the stop lost the path: {t}: safe state"),
            Self::RobotSafeState => write!(
                f,
                "the robot engaged its brakes / safe torque off while tracking (SAFE_STATE)"
            ),
            Self::RobotSawNoCommand => {
                write!(
                    f,
                    "the robot reports the command stream stopped (NO_COMMAND)"
                )
            }
            Self::Panicked => write!(f, "the RT loop panicked: safe state"),
        }
    }
}

/// One recorded transition.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Transition {
    /// Cycle index (0-based) at which it happened.
    pub cycle: u64,
    /// From.
    pub from: RunState,
    /// To.
    pub to: RunState,
    /// Why.
    pub reason: Reason,
}

/// Numeric parameters of the loop (from the config and the table).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Params<const DOF: usize> {
    /// Period, ns.
    pub period_ns: u64,
    /// Cycles without a fresh state → stop.
    pub stale_cycles: u32,
    /// More cycles without a fresh state while stopping → fault.
    pub stop_stale_cycles: u32,
    /// Cycles to wait for the first state.
    pub arm_timeout_cycles: u64,
    /// Tolerated seq gap.
    pub max_seq_gap: u64,
    /// Frozen-drive detection, 0 = off: joint j is *frozen* when this many consecutive fresh
    /// states each repeat the position of the fresh state before bit for bit while reporting
    /// `|q̇_j| ≥ freeze_min_speed` (a drive stuck from state k on is flagged at state
    /// k + `freeze_cycles`).
    ///
    /// Why this rule: a real encoder at standstill does report the same count over and over,
    /// so an unchanged position alone is no fault. But a joint that moves at `|q̇| ≥ v` for `n`
    /// periods `T` travels at least `v n T`; with `v n T` above a few encoder counts (defaults:
    /// 0.05 rad/s · 20 · 1 ms = 1 mrad, 10 counts at 10⁴ counts/rad) its position cannot repeat
    /// bit for bit. Unchanged position *and* a reported speed that says it must have changed is
    /// the signature of a drive re-sending a stale snapshot with new sequence numbers. A drive
    /// that freezes at rest (q̇ = 0) is indistinguishable from a joint at rest, and harmless
    /// until motion is commanded, when its reported speed stays 0 and the tracking error grows.
    pub freeze_cycles: u32,
    /// Minimum reported speed for [`Params::freeze_cycles`], rad/s.
    pub freeze_min_speed: f64,
    /// Position limits.
    pub q_min: [f64; DOF],
    /// Position limits.
    pub q_max: [f64; DOF],
    /// Velocity magnitude limits.
    pub qd_max: [f64; DOF],
    /// Torque limits from the table.
    pub tau_min: [f64; DOF],
    /// Torque limits from the table.
    pub tau_max: [f64; DOF],
    /// Hold cycles in `Done`.
    pub hold_cycles: u64,
    /// Stop after this many cycles (0 = never).
    pub max_cycles: u64,
    /// Lockstep with a simulated robot that advances one period per command round: a cycle
    /// without a fresh state is skipped (no law step, no command, the law's path clock does not
    /// advance) instead of stepping on the last state, so a robot slower than the period (an
    /// emulator under qemu) sees exactly the closed loop `toptrack simulate` models. The
    /// watchdogs still count the skipped cycles. Never for a real robot: its physics does not wait.
    pub lockstep: bool,
}

impl<const DOF: usize> Params<DOF> {
    /// 1 ms, 3/3 stale cycles, freeze detection at 20 cycles / 0.05 rad/s, wide ranges, ±`tau` torque limits, 10 hold cycles.
    #[must_use]
    pub const fn test_defaults(tau: f64) -> Self {
        Self {
            period_ns: 1_000_000,
            stale_cycles: 3,
            stop_stale_cycles: 3,
            arm_timeout_cycles: 100,
            max_seq_gap: 0,
            freeze_cycles: 20,
            freeze_min_speed: 0.05,
            q_min: [-10.0; DOF],
            q_max: [10.0; DOF],
            qd_max: [10.0; DOF],
            tau_min: [-tau; DOF],
            tau_max: [tau; DOF],
            hold_cycles: 10,
            max_cycles: 0,
            lockstep: false,
        }
    }
}

/// How the run ended.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Outcome {
    /// `Done` or `Fault`.
    pub final_state: RunState,
    /// What ended tracking (`PathFinished`, `Signal`, a safety reason …), if tracking started.
    pub trigger: Option<Reason>,
    /// Cycles run.
    pub cycles: u64,
    /// Cycles in which at least one torque was clamped.
    pub clamped_ticks: u64,
    /// Controller fallback ticks.
    pub fallback_ticks: u64,
    /// Duplicate states ignored.
    pub duplicates: u64,
    /// Last path position reported by the controller.
    pub s: f64,
    /// Cycles skipped waiting for the robot ([`Params::lockstep`]).
    pub lockstep_waits: u64,
}

impl Outcome {
    /// 0: path finished and held; 1: stopped by a signal, the cycle limit or a cancel (held);
    /// 2: refused to arm (the arm is away from the path's start; nothing was commanded);
    /// 3: stopped by a safety trigger (held); 4: fault (safe state).
    #[must_use]
    pub fn exit_code(&self) -> u8 {
        match (self.final_state, self.trigger) {
            (_, Some(Reason::StartRefused(_))) => 2,
            (RunState::Done, Some(Reason::PathFinished)) => 0,
            (RunState::Done, Some(Reason::Signal | Reason::CycleLimit | Reason::Cancelled)) => 1,
            (RunState::Done, _) => 3,
            _ => 4,
        }
    }
}

/// Maximum transitions recorded for [`Runner::transitions`].
pub const MAX_TRANSITIONS: usize = 16;

enum Classified<const DOF: usize> {
    Fresh(JointSample<DOF>, Option<Reason>),
    Stale,
    Bad(Reason),
}

/// The runner: owns the bus, the controller, the clock and the metrics.
pub struct Runner<'f, const DOF: usize, B: Bus, C: Controller<DOF>, K: Clock> {
    /// The transport.
    pub bus: B,
    /// The law.
    pub ctrl: C,
    /// The clock.
    pub clock: K,
    /// Parameters.
    pub params: Params<DOF>,
    /// Timing metrics.
    pub metrics: Metrics,
    stop_flag: &'f AtomicBool,
    state: RunState,
    trigger: Option<Reason>,
    transitions: heapless::Vec<Transition, MAX_TRANSITIONS>,
    cycle: u64,
    last: Option<JointSample<DOF>>,
    last_seq: Option<u64>,
    /// Per joint: consecutive fresh states that repeated the previous position bit for bit
    /// while reporting motion (see [`Params::freeze_cycles`]).
    frozen_for: [u32; DOF],
    stale: u32,
    /// A fresh state without [`status::SAFE_STATE`] was seen since tracking began: the robot
    /// released its brakes for the motion, and setting them again is a fault.
    released: bool,
    armed_cycles: u64,
    hold: u64,
    cmd_seq: u64,
    last_state_seq: u64,
    clamped_ticks: u64,
    fallback_ticks: u64,
    duplicates: u64,
    lockstep_waits: u64,
    s: f64,
    last_cmd: JointCommand,
    /// Motions back to back ([`Runner::serve_motions`]).
    serving: bool,
    /// Set off the RT thread to stop the running motion along its path
    /// ([`Runner::serve_motions`]).
    cancel: Option<&'f AtomicBool>,
    /// The loop left: the safe state was commanded (after the hold, or a fault).
    left: bool,
    /// The next cycle's deadline and the last wake-up, ns (0: the loop has not run): the pacing
    /// goes on across [`Runner::run_while`] calls.
    deadline: u64,
    last_wake: u64,
}

impl<const DOF: usize, B: Bus, C: Controller<DOF>, K: Clock> fmt::Debug
    for Runner<'_, DOF, B, C, K>
{
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Runner")
            .field("state", &self.state)
            .field("cycle", &self.cycle)
            .finish_non_exhaustive()
    }
}

impl<'f, const DOF: usize, B: Bus, C: Controller<DOF>, K: Clock> Runner<'f, DOF, B, C, K> {
    /// Everything is allocated here. `stop_flag` is polled every cycle (SIGINT/SIGTERM).
    pub fn new(bus: B, ctrl: C, clock: K, params: Params<DOF>, stop_flag: &'f AtomicBool) -> Self {
        const { assert!(DOF <= MAX_DOF && DOF > 0) };
        Self {
            bus,
            ctrl,
            clock,
            params,
            metrics: Metrics::new(),
            stop_flag,
            state: RunState::Idle,
            trigger: None,
            transitions: heapless::Vec::new(),
            cycle: 0,
            last: None,
            last_seq: None,
            frozen_for: [0; DOF],
            stale: 0,
            released: false,
            armed_cycles: 0,
            hold: 0,
            cmd_seq: 0,
            last_state_seq: 0,
            clamped_ticks: 0,
            fallback_ticks: 0,
            duplicates: 0,
            lockstep_waits: 0,
            s: 0.0,
            last_cmd: JointCommand::safe(DOF as u32),
            serving: false,
            cancel: None,
            left: false,
            deadline: 0,
            last_wake: 0,
        }
    }

    /// Motions back to back ([`crate::motion::serve`]): a motion that comes to rest (its path
    /// end, or a stop, then `ṡ = 0`) ends [`Runner::run_while`] at once, held, without the hold
    /// time or the safe state; in `Done` the hold goes on until [`Runner::start_next`] or a
    /// signal. `cancel`, set from another thread, stops the running motion along its path
    /// ([`Reason::Cancelled`]); the runner clears it when a motion starts.
    pub fn serve_motions(&mut self, cancel: &'f AtomicBool) {
        self.serving = true;
        self.cancel = Some(cancel);
    }

    /// The same runner (bus, clock, state, counters, pacing) with `ctrl` as its law, and the law
    /// it had: how a motion's law takes over from the hold and hands back to it. Allocates
    /// nothing.
    pub fn with_controller<C2: Controller<DOF>>(self, ctrl: C2) -> (Runner<'f, DOF, B, C2, K>, C) {
        let Self {
            bus,
            ctrl: old,
            clock,
            params,
            metrics,
            stop_flag,
            state,
            trigger,
            transitions,
            cycle,
            last,
            last_seq,
            frozen_for,
            stale,
            released,
            armed_cycles,
            hold,
            cmd_seq,
            last_state_seq,
            clamped_ticks,
            fallback_ticks,
            duplicates,
            lockstep_waits,
            s,
            last_cmd,
            serving,
            cancel,
            left,
            deadline,
            last_wake,
        } = self;
        let runner = Runner {
            bus,
            ctrl,
            clock,
            params,
            metrics,
            stop_flag,
            state,
            trigger,
            transitions,
            cycle,
            last,
            last_seq,
            frozen_for,
            stale,
            released,
            armed_cycles,
            hold,
            cmd_seq,
            last_state_seq,
            clamped_ticks,
            fallback_ticks,
            duplicates,
            lockstep_waits,
            s,
            last_cmd,
            serving,
            cancel,
            left,
            deadline,
            last_wake,
        };
        (runner, old)
    }

    /// From the hold (`Done`, not left) onto the law's path: the law's start check on the last
    /// state, then `Done → Tracking` with a new trigger, hold count and transition record.
    /// The next cycle tracks; the cycle before held, so no cycle goes without a command.
    ///
    /// # Errors
    /// The law's refusal ([`Controller::check_start`]); the runner keeps holding.
    ///
    /// # Panics
    /// Unless the runner is in `Done`, has not left and has a state: the caller's bug.
    pub fn start_next(&mut self) -> Result<(), StartRefused> {
        assert!(
            self.state == RunState::Done && !self.left,
            "start_next from {:?}",
            self.state
        );
        let last = self.last.expect("a runner in Done has had a state");
        self.ctrl.check_start(&last)?;
        if let Some(c) = self.cancel {
            c.store(false, Ordering::Relaxed);
        }
        self.ctrl.start(&last);
        self.trigger = None;
        self.hold = 0;
        self.transitions.clear();
        self.transition(RunState::Tracking, Reason::NextMotion);
        Ok(())
    }

    /// Ends the motions back to back: in `Done`, the hold time then elapses as after a single
    /// table.
    pub fn end_hold(&mut self) {
        self.serving = false;
    }

    /// The last fresh joint state, if any.
    pub const fn last_state(&self) -> Option<&JointSample<DOF>> {
        self.last.as_ref()
    }

    /// Whether the run is over: a fault, or the hold ended and the safe state was commanded.
    pub const fn is_over(&self) -> bool {
        self.left || matches!(self.state, RunState::Fault)
    }

    /// Current state.
    pub const fn state(&self) -> RunState {
        self.state
    }

    /// Transitions so far (the first [`MAX_TRANSITIONS`]).
    pub fn transitions(&self) -> &[Transition] {
        &self.transitions
    }

    /// The last command handed to the bus.
    pub const fn last_command(&self) -> &JointCommand {
        &self.last_cmd
    }

    /// Cycles run.
    pub const fn cycles(&self) -> u64 {
        self.cycle
    }

    fn transition(&mut self, to: RunState, reason: Reason) {
        let from = self.state;
        if from == to {
            return;
        }
        let t = Transition {
            cycle: self.cycle,
            from,
            to,
            reason,
        };
        let _ = self.transitions.push(t);
        match to {
            RunState::Fault => log::error!("cycle {}: {from:?} -> {to:?}: {reason}", self.cycle),
            RunState::Stopping if reason != Reason::PathFinished => {
                log::warn!("cycle {}: {from:?} -> {to:?}: {reason}", self.cycle);
            }
            _ => log::info!("cycle {}: {from:?} -> {to:?}: {reason}", self.cycle),
        }
        if matches!(from, RunState::Tracking | RunState::Armed)
            && self.trigger.is_none()
            && !matches!(reason, Reason::FirstState)
        {
            self.trigger = Some(reason);
        }
        self.state = to;
    }

    /// Bring the bus up (`Idle → Armed`, or `Fault`). Non-RT; call before the loop.
    pub fn bring_up(&mut self) {
        match self.bus.bring_up() {
            Ok(()) => self.transition(RunState::Armed, Reason::BusUp),
            Err(e) => {
                self.trigger = Some(Reason::BringUpFailed(e));
                self.transition(RunState::Fault, Reason::BringUpFailed(e));
            }
        }
    }

    fn classify(&mut self, polled: Result<Option<JointState>, BusError>) -> Classified<DOF> {
        let msg = match polled {
            Err(e) => return Classified::Bad(Reason::BusLost(e)),
            Ok(None) => return Classified::Stale,
            Ok(Some(m)) => m,
        };
        if msg.dof as usize != DOF {
            return Classified::Bad(Reason::DofMismatch { got: msg.dof });
        }
        let mut flag = None;
        if let Some(last) = self.last_seq {
            if msg.seq == last {
                self.duplicates += 1;
                return Classified::Stale;
            }
            if msg.seq < last {
                return Classified::Bad(Reason::SeqReordered { last, got: msg.seq });
            }
            // States that queued up within one cycle arrive together and only the newest is
            // returned: the gap is the one before the oldest of them.
            let oldest = self
                .bus
                .oldest_drained_seq()
                .filter(|&o| o < msg.seq)
                .unwrap_or(msg.seq);
            if oldest > last + 1 + self.params.max_seq_gap {
                flag = Some(Reason::SeqGap {
                    expected: last + 1,
                    got: oldest,
                });
            }
        }
        let p = &self.params;
        let mut sample = JointSample::<DOF>::ZERO;
        for j in 0..DOF {
            let (q, qd) = (msg.q[j], msg.qd[j]);
            if !q.is_finite() || !qd.is_finite() {
                return Classified::Bad(Reason::NonFinite { joint: j as u8 });
            }
            if flag.is_none() {
                if q < p.q_min[j] || q > p.q_max[j] {
                    flag = Some(Reason::PositionOutOfRange { joint: j as u8, q });
                } else if qd.abs() > p.qd_max[j] {
                    flag = Some(Reason::VelocityOutOfRange { joint: j as u8, qd });
                }
            }
            sample.q[j] = q;
            sample.qd[j] = qd;
            let t = msg.tau_measured[j];
            sample.tau_measured[j] = if t.is_finite() { t } else { 0.0 };
        }
        sample.stamp_ns = msg.stamp_ns;
        if msg.status & status::STALE_JOINT != 0 {
            return Classified::Stale;
        }
        if flag.is_none() && msg.status & status::DRIVE_FAULT != 0 {
            flag = Some(Reason::DriveFault {
                mask: msg.fault_mask,
                code: msg.fault_code,
            });
        }
        if flag.is_none() && msg.status & status::NOT_ENABLED != 0 {
            flag = Some(Reason::DriveNotEnabled);
        }
        // The brakes hold the robot until the first torque arrives, so SAFE_STATE is normal
        // until the robot has released them once.
        let tracking = matches!(self.state, RunState::Tracking | RunState::Stopping);
        if msg.status & status::SAFE_STATE == 0 {
            self.released |= tracking;
        } else if flag.is_none() && self.released {
            flag = Some(Reason::RobotSafeState);
        }
        if flag.is_none() && msg.status & status::NO_COMMAND != 0 {
            flag = Some(Reason::RobotSawNoCommand);
        }
        let frozen = self.update_freeze(&sample);
        if flag.is_none() {
            flag = frozen;
        }
        self.last_seq = Some(msg.seq);
        self.last_state_seq = msg.seq;
        Classified::Fresh(sample, flag)
    }

    /// Advance the frozen-joint counters with a fresh `sample` ([`Params::freeze_cycles`]);
    /// the first joint found frozen, if any.
    fn update_freeze(&mut self, sample: &JointSample<DOF>) -> Option<Reason> {
        let p = &self.params;
        let mut frozen = None;
        for j in 0..DOF {
            let qd = sample.qd[j];
            let repeated = self
                .last
                .is_some_and(|prev| prev.q[j].to_bits() == sample.q[j].to_bits());
            self.frozen_for[j] = if repeated && qd.abs() >= p.freeze_min_speed {
                self.frozen_for[j].saturating_add(1)
            } else {
                0
            };
            if p.freeze_cycles > 0 && self.frozen_for[j] >= p.freeze_cycles && frozen.is_none() {
                frozen = Some(Reason::FrozenJoint { joint: j as u8, qd });
            }
        }
        frozen
    }

    fn send(&mut self, now: u64, out: Option<&ControlOutput<DOF>>) {
        let mut cmd = JointCommand::safe(DOF as u32);
        self.cmd_seq += 1;
        cmd.seq = self.cmd_seq;
        cmd.stamp_ns = now;
        cmd.state_seq = self.last_state_seq;
        match out {
            Some(o) => {
                let mut clamped = false;
                for j in 0..DOF {
                    let t = o.tau[j].clamp(self.params.tau_min[j], self.params.tau_max[j]);
                    clamped |= t != o.tau[j];
                    cmd.tau[j] = t;
                }
                if clamped {
                    self.clamped_ticks += 1;
                }
                cmd.mode = CommandMode::Torque as u32;
            }
            None => cmd.mode = CommandMode::SafeState as u32,
        }
        self.last_cmd = cmd;
        if let Err(e) = self.bus.send(&cmd)
            && matches!(self.state, RunState::Tracking)
        {
            self.transition(RunState::Stopping, Reason::BusLost(e));
        }
    }

    fn output_ok(out: &ControlOutput<DOF>) -> bool {
        out.status != StepStatus::Failed && out.tau.iter().all(|t| t.is_finite())
    }

    /// One cycle at time `now` (poll → supervise → compute → send). Returns `true` when the run is
    /// over (`Done` after the hold, or `Fault`). Never allocates.
    pub fn cycle(&mut self, now: u64) -> bool {
        if self.state == RunState::Idle {
            self.bring_up();
        }
        if self.state == RunState::Fault {
            self.send(now, None);
            self.bus.safe_state();
            return true;
        }
        let polled = self.bus.poll(now);
        let classified = self.classify(polled);
        let mut trigger = None;
        let classified_fresh = matches!(classified, Classified::Fresh(..));
        match classified {
            Classified::Fresh(s, flag) => {
                self.last = Some(s);
                self.stale = 0;
                trigger = flag;
            }
            Classified::Stale => self.stale = self.stale.saturating_add(1),
            Classified::Bad(r) => {
                self.stale = self.stale.saturating_add(1);
                trigger = Some(r);
            }
        }
        let dt = self.params.period_ns as f64 * 1e-9;
        let signal = self.stop_flag.load(Ordering::Relaxed);
        let limit = self.params.max_cycles > 0 && self.cycle + 1 >= self.params.max_cycles;

        if self.state == RunState::Armed {
            match (classified_fresh, trigger) {
                (true, None) => {
                    let refused = self.last.and_then(|s| self.ctrl.check_start(&s).err());
                    if let Some(r) = refused {
                        self.transition(RunState::Fault, Reason::StartRefused(r));
                    } else {
                        if let Some(s) = self.last {
                            self.ctrl.start(&s);
                        }
                        self.transition(RunState::Tracking, Reason::FirstState);
                    }
                }
                // A bad or flagged first state: never arm on a broken robot.
                (_, Some(r)) if !matches!(r, Reason::BusLost(_)) => {
                    self.transition(RunState::Fault, r)
                }
                _ => {
                    self.armed_cycles += 1;
                    if signal {
                        self.transition(RunState::Fault, Reason::Signal);
                    } else if self.armed_cycles >= self.params.arm_timeout_cycles {
                        self.transition(RunState::Fault, Reason::NoState);
                    } else {
                        return false;
                    }
                }
            }
        }

        if self.params.lockstep && !classified_fresh && trigger.is_none() && !signal && !limit {
            let patience = match self.state {
                RunState::Tracking => self.params.stale_cycles,
                _ => self.params.stale_cycles + self.params.stop_stale_cycles,
            };
            if self.stale < patience {
                self.lockstep_waits += 1;
                return false;
            }
        }

        if self.state == RunState::Tracking {
            let why = if let Some(r) = trigger {
                Some(r)
            } else if self.stale >= self.params.stale_cycles {
                Some(Reason::StaleState { cycles: self.stale })
            } else if signal {
                Some(Reason::Signal)
            } else if self
                .cancel
                .is_some_and(|c| c.load(Ordering::Relaxed) && c.swap(false, Ordering::Relaxed))
            {
                Some(Reason::Cancelled)
            } else if limit {
                Some(Reason::CycleLimit)
            } else {
                None
            };
            if let Some(r) = why {
                // Brakes on: nothing to stop along the path with.
                let to = if r == Reason::RobotSafeState {
                    RunState::Fault
                } else {
                    RunState::Stopping
                };
                self.transition(to, r);
            } else if let Some(s) = self.last {
                let out = self.ctrl.step(&s, dt);
                if !Self::output_ok(&out) {
                    self.transition(RunState::Fault, Reason::ControllerFailed);
                } else {
                    self.s = out.s;
                    if out.status == StepStatus::Fallback {
                        self.fallback_ticks += 1;
                    }
                    if let Some(trip) = self.ctrl.trip() {
                        self.transition(RunState::Stopping, Reason::Supervision(trip));
                    } else if out.status == StepStatus::Finished {
                        self.transition(RunState::Stopping, Reason::PathFinished);
                    }
                    self.send(now, Some(&out));
                    self.cycle += 1;
                    return false;
                }
            }
        }

        if matches!(self.state, RunState::Stopping | RunState::Done) {
            if self.stale >= self.params.stale_cycles + self.params.stop_stale_cycles {
                self.transition(RunState::Fault, Reason::NoState);
            } else if trigger == Some(Reason::RobotSafeState) {
                self.transition(RunState::Fault, Reason::RobotSafeState);
            } else if let Some(s) = self.last {
                let out = self.ctrl.stop_step(&s, dt);
                if let Some(trip) = self.ctrl.trip() {
                    self.transition(RunState::Fault, Reason::StopLostPath(trip));
                } else if !Self::output_ok(&out) {
                    self.transition(RunState::Fault, Reason::ControllerFailed);
                } else {
                    self.s = out.s;
                    let at_rest =
                        self.state == RunState::Stopping && out.status == StepStatus::Holding;
                    if at_rest {
                        self.transition(RunState::Done, Reason::StopComplete);
                    }
                    self.send(now, Some(&out));
                    if at_rest && self.serving {
                        // Held: the next motion, or the hold law, takes over.
                        self.cycle += 1;
                        return true;
                    }
                    if self.state == RunState::Done {
                        self.hold += 1;
                        let elapsed = self.hold >= self.params.hold_cycles && !self.serving;
                        if elapsed || (signal && self.trigger != Some(Reason::Signal)) {
                            log::info!("cycle {}: leaving: {}", self.cycle, Reason::HoldElapsed);
                            self.bus.safe_state();
                            self.left = true;
                            self.cycle += 1;
                            return true;
                        }
                    }
                    self.cycle += 1;
                    return false;
                }
            } else {
                self.transition(RunState::Fault, Reason::NoState);
            }
        }

        // Fault.
        self.send(now, None);
        self.bus.safe_state();
        self.cycle += 1;
        true
    }

    /// Run to the end with absolute deadlines: sleep → cycle → metrics. Deadlines missed by an
    /// overrun are skipped (counted), never bunched.
    ///
    /// A panic anywhere in the loop (the law, the transport, the runner) does not unwind past
    /// the bus: it is caught here, logged, and the drives are put into their safe state
    /// (a safe-state command, then [`Bus::safe_state`]); the run ends in `Fault` (exit code 4).
    pub fn run(&mut self) -> Outcome {
        self.run_while(|_| true)
    }

    /// [`Runner::run`] until the run is over or, before a cycle, `go_on` says no: the hold
    /// until the next motion is ready ([`crate::motion::serve`]). Call again to go on; the
    /// pacing goes on from where it stopped.
    pub fn run_while(&mut self, mut go_on: impl FnMut(&Self) -> bool) -> Outcome {
        let looped = std::panic::catch_unwind(AssertUnwindSafe(|| self.run_loop(&mut go_on)));
        match looped {
            Ok(outcome) => outcome,
            Err(payload) => {
                self.enter_safe_state_after_panic(panic_message(payload.as_ref()));
                self.outcome()
            }
        }
    }

    /// After a panic in the loop: `Fault`, a safe-state command and [`Bus::safe_state`], each
    /// guarded again (the transport itself may be what panicked), best effort.
    fn enter_safe_state_after_panic(&mut self, message: &str) {
        log::error!(
            "cycle {}: panic in the RT loop ({message}): commanding the safe state",
            self.cycle
        );
        self.transition(RunState::Fault, Reason::Panicked);
        let now = self.last_cmd.stamp_ns;
        let sent = std::panic::catch_unwind(AssertUnwindSafe(|| self.send(now, None)));
        let safe = std::panic::catch_unwind(AssertUnwindSafe(|| self.bus.safe_state()));
        if sent.is_err() || safe.is_err() {
            log::error!("the transport panicked again while commanding the safe state");
        }
    }

    fn run_loop(&mut self, go_on: &mut impl FnMut(&Self) -> bool) -> Outcome {
        if self.state == RunState::Idle {
            self.bring_up();
        }
        let period = self.params.period_ns;
        if self.deadline == 0 {
            let start = self.clock.now_ns();
            self.deadline = start + period;
            self.last_wake = start;
        }
        let (mut deadline, mut last_wake) = (self.deadline, self.last_wake);
        loop {
            if !go_on(self) {
                break;
            }
            self.clock.sleep_until(deadline);
            let wake = self.clock.now_ns();
            let done = self.cycle(wake);
            let end = self.clock.now_ns();
            let m = &mut self.metrics;
            m.cycles += 1;
            m.wakeup_jitter.record(wake.saturating_sub(deadline));
            if m.cycles > 1 {
                m.cycle_period.record(wake.saturating_sub(last_wake));
            }
            m.compute.record(end.saturating_sub(wake));
            if self.stale == 0
                && let Some(s) = self.last
                && s.stamp_ns > 0
            {
                m.end_to_end.record(end.saturating_sub(s.stamp_ns));
            }
            last_wake = wake;
            deadline += period;
            if end > deadline {
                m.overruns += 1;
                let missed = (end - deadline).div_ceil(period);
                m.missed_deadlines += missed;
                deadline += missed * period;
            }
            (self.deadline, self.last_wake) = (deadline, last_wake);
            if done {
                break;
            }
        }
        self.outcome()
    }

    /// The outcome so far.
    pub fn outcome(&self) -> Outcome {
        Outcome {
            final_state: self.state,
            trigger: self.trigger,
            cycles: self.cycle,
            clamped_ticks: self.clamped_ticks,
            fallback_ticks: self.fallback_ticks,
            duplicates: self.duplicates,
            s: self.s,
            lockstep_waits: self.lockstep_waits,
        }
    }
}

/// The text of a panic payload (`panic!` with a literal or a formatted message).
fn panic_message(payload: &(dyn core::any::Any + Send)) -> &str {
    if let Some(s) = payload.downcast_ref::<&'static str>() {
        s
    } else if let Some(s) = payload.downcast_ref::<String>() {
        s
    } else {
        "non-string payload"
    }
}

#[cfg(test)]
mod tests;
