//! State machine, watchdog and every safety case against the replay bus and the mock clock.

use core::sync::atomic::AtomicBool;

use super::*;
use crate::bus::replay::{Inject, ReplayBus};
use crate::controller::PdHold;

const DOF: usize = 2;
type R<'f, C> = Runner<'f, DOF, ReplayBus, C, MockClock>;

static NO_STOP: AtomicBool = AtomicBool::new(false);

fn bus() -> ReplayBus {
    let mut b = ReplayBus::new(DOF, &[0.1, -0.2], 1e-3, 10_000);
    b.damping = 5.0;
    b
}

/// A runner of `ctrl` on `bus`: the mock clock, the test parameters with torque limits ±`tau`
/// \[N·m\] and no stop signal.
fn runner_of<B: Bus, C: Controller<DOF>>(
    bus: B,
    ctrl: C,
    tau: f64,
) -> Runner<'static, DOF, B, C, MockClock> {
    Runner::new(
        bus,
        ctrl,
        MockClock::new(),
        Params::test_defaults(tau),
        &NO_STOP,
    )
}

/// The PD hold (kp 100, kd 20) that reports the path finished after `finish_after` steps.
fn hold(finish_after: u64) -> PdHold<DOF> {
    PdHold::new(100.0, 20.0, finish_after)
}

fn runner(bus: ReplayBus, finish_after: u64) -> R<'static, PdHold<DOF>> {
    runner_of(bus, hold(finish_after), 50.0)
}

/// Step `r` cycle by cycle (1 ms apart) until it reports the end or `max` cycles.
fn drive<C: Controller<DOF>>(r: &mut R<'_, C>, max: u64) -> Outcome {
    let mut now = 1_000_000_000;
    for _ in 0..max {
        now += 1_000_000;
        if r.cycle(now) {
            break;
        }
    }
    r.outcome()
}

fn states<C: Controller<DOF>>(r: &R<'_, C>) -> Vec<(RunState, Reason)> {
    r.transitions().iter().map(|t| (t.to, t.reason)).collect()
}

#[track_caller]
fn first_stop<C: Controller<DOF>>(r: &R<'_, C>) -> Transition {
    *r.transitions()
        .iter()
        .find(|t| t.from == RunState::Tracking)
        .expect("left Tracking")
}

/// A PD hold that never finishes the path, driven on `bus` to its end (1000 cycles at most).
fn run_hold(bus: ReplayBus) -> (R<'static, PdHold<DOF>>, Outcome) {
    let mut r = runner(bus, u64::MAX);
    let o = drive(&mut r, 1000);
    (r, o)
}

/// [`run_hold`] and its transition out of Tracking (which it must take).
#[track_caller]
fn stopped(bus: ReplayBus) -> (R<'static, PdHold<DOF>>, Outcome, Transition) {
    let (r, o) = run_hold(bus);
    let t = first_stop(&r);
    (r, o, t)
}

#[test]
fn completion_goes_idle_armed_tracking_stopping_done_and_holds() {
    let mut r = runner(bus(), 50);
    let o = drive(&mut r, 1000);
    assert_eq!(
        states(&r),
        vec![
            (RunState::Armed, Reason::BusUp),
            (RunState::Tracking, Reason::FirstState),
            (RunState::Stopping, Reason::PathFinished),
            (RunState::Done, Reason::StopComplete),
        ]
    );
    assert_eq!(o.final_state, RunState::Done);
    assert_eq!(o.trigger, Some(Reason::PathFinished));
    assert_eq!(o.exit_code(), 0);
    assert_eq!(o.cycles, 50 + 10); // tracking + hold cycles
    assert_eq!(r.bus.safe_state_calls, 1);
    assert!(
        r.bus
            .sent
            .iter()
            .all(|c| c.mode() == Some(CommandMode::Torque))
    );
    // Commands are numbered and refer to the state they answer.
    assert!(
        r.bus
            .sent
            .windows(2)
            .all(|w| w[1].seq == w[0].seq + 1 && w[1].state_seq == w[0].state_seq + 1)
    );
}

#[test]
fn stale_state_stops_within_three_cycles_then_faults_without_state() {
    let (r, o, t) = stopped(bus().inject(20, Inject::Die));
    assert_eq!(t.reason, Reason::StaleState { cycles: 3 });
    // Polls 0..=19 fresh (poll i is cycle i); 20, 21, 22 empty → stop in cycle 22.
    assert_eq!(t.cycle, 22);
    assert!(t.cycle - 20 < 3);
    // The stop runs on the last state for stop_stale_cycles, then no state at all → fault.
    assert_eq!(o.final_state, RunState::Fault);
    assert_eq!(r.transitions().last().unwrap().reason, Reason::NoState);
    assert_eq!(r.last_command().mode(), Some(CommandMode::SafeState));
    assert!(r.bus.safe_state_calls >= 1);
    assert_eq!(o.exit_code(), 4);
}

#[test]
fn two_dropped_messages_are_tolerated() {
    let mut r = runner(bus().inject(20, Inject::Drop).inject(21, Inject::Drop), 100);
    let o = drive(&mut r, 1000);
    assert_eq!(o.trigger, Some(Reason::PathFinished));
    assert_eq!(o.exit_code(), 0);
}

fn lockstep_runner(bus: ReplayBus, finish_after: u64) -> R<'static, PdHold<DOF>> {
    let mut r = runner(bus, finish_after);
    r.params.lockstep = true;
    r
}

#[test]
fn lockstep_waits_for_a_fresh_state_instead_of_stepping_on_the_last() {
    let mut r = lockstep_runner(bus().inject(20, Inject::Drop).inject(21, Inject::Drop), 50);
    let o = drive(&mut r, 1000);
    assert_eq!(o.trigger, Some(Reason::PathFinished));
    assert_eq!(o.lockstep_waits, 2);
    // Without lockstep the two empty polls are control cycles on the last state (see
    // `two_dropped_messages_are_tolerated`); here they are skipped: the law ran 50 + 10 times
    // and every command answers a state no other command answered.
    assert_eq!(o.cycles, 50 + 10);
    assert_eq!(r.bus.sent.len() as u64, o.cycles);
    assert!(
        r.bus
            .sent
            .windows(2)
            .all(|w| w[1].state_seq > w[0].state_seq)
    );
}

#[test]
fn lockstep_still_stops_on_a_stale_robot() {
    let mut r = lockstep_runner(bus().inject(20, Inject::Die), u64::MAX);
    let o = drive(&mut r, 1000);
    assert_eq!(first_stop(&r).reason, Reason::StaleState { cycles: 3 });
    assert_eq!(o.final_state, RunState::Fault);
    assert_eq!(r.last_command().mode(), Some(CommandMode::SafeState));
    assert_eq!(o.exit_code(), 4);
}

#[test]
fn non_finite_position_stops_along_the_path_and_holds() {
    let (r, o, t) = stopped(bus().inject(30, Inject::SetQ(1, f64::NAN)));
    assert_eq!((t.cycle, t.reason), (30, Reason::NonFinite { joint: 1 }));
    assert_eq!(o.final_state, RunState::Done);
    assert_eq!(o.exit_code(), 3);
    // The NaN sample never reached the controller or the bus.
    assert!(
        r.bus
            .sent
            .iter()
            .all(|c| c.tau.iter().all(|t| t.is_finite()))
    );
}

#[test]
fn infinite_velocity_is_non_finite() {
    let (_, _, t) = stopped(bus().inject(5, Inject::SetQd(0, f64::INFINITY)));
    assert_eq!(t.reason, Reason::NonFinite { joint: 0 });
}

#[test]
fn out_of_range_position_and_velocity() {
    let (_, _, t) = stopped(bus().inject(12, Inject::SetQ(0, 11.0)));
    assert_eq!(t.reason, Reason::PositionOutOfRange { joint: 0, q: 11.0 });
    let (_, _, t) = stopped(bus().inject(12, Inject::SetQd(1, -10.5)));
    assert_eq!(
        t.reason,
        Reason::VelocityOutOfRange {
            joint: 1,
            qd: -10.5
        }
    );
}

/// The stop of a state sequence that jumps by 2 at poll 15: in cycle 15, 16 expected, 18 got.
const GAP_AT_15: (u64, Reason) = (
    15,
    Reason::SeqGap {
        expected: 16,
        got: 18,
    },
);

#[test]
fn sequence_gap_stops() {
    let (_, o, t) = stopped(bus().inject(15, Inject::SeqJump(2)));
    assert_eq!((t.cycle, t.reason), GAP_AT_15);
    assert_eq!(o.exit_code(), 3);
}

#[test]
fn two_states_queued_in_one_cycle_are_no_gap() {
    let mut r = runner(bus().inject(15, Inject::Queued), 40);
    let o = drive(&mut r, 1000);
    assert_eq!(o.exit_code(), 0, "{:?}", r.transitions());
    // The command answers the newest state: 15 polls 1..=15, then 17 (16 was drained with it).
    assert_eq!(r.bus.sent[15].state_seq, 17);
}

#[test]
fn a_gap_before_queued_states_is_judged_at_the_oldest() {
    let (_, _, t) = stopped(
        bus()
            .inject(15, Inject::SeqJump(2))
            .inject(15, Inject::Queued),
    );
    assert_eq!((t.cycle, t.reason), GAP_AT_15);
}

#[test]
fn tolerated_gap_does_not_stop() {
    let mut r = runner(bus().inject(15, Inject::SeqJump(1)), 40);
    r.params.max_seq_gap = 1;
    assert_eq!(drive(&mut r, 1000).exit_code(), 0);
}

#[test]
fn sequence_reordering_stops() {
    let (_, _, t) = stopped(bus().inject(15, Inject::SeqJump(-3)));
    assert_eq!(t.reason, Reason::SeqReordered { last: 15, got: 13 });
}

#[test]
fn duplicate_state_is_ignored_not_fatal() {
    let mut r = runner(
        bus().inject(10, Inject::Repeat).inject(11, Inject::Repeat),
        40,
    );
    let o = drive(&mut r, 1000);
    assert_eq!(o.exit_code(), 0);
    assert_eq!(o.duplicates, 2);
}

#[test]
fn drive_fault_stops() {
    let (_, o, t) = stopped(bus().inject(
        25,
        Inject::Status {
            bits: status::DRIVE_FAULT,
            mask: 0b10,
            code: 0x7500,
        },
    ));
    assert_eq!(
        (t.cycle, t.reason),
        (
            25,
            Reason::DriveFault {
                mask: 0b10,
                code: 0x7500
            }
        )
    );
    assert_eq!(o.exit_code(), 3);
}

#[test]
fn drive_not_enabled_stops_and_a_fault_takes_priority() {
    let not_enabled = Inject::Status {
        bits: status::NOT_ENABLED,
        mask: 0,
        code: 0,
    };
    let (_, o, t) = stopped(bus().inject(25, not_enabled));
    assert_eq!((t.cycle, t.reason), (25, Reason::DriveNotEnabled));
    assert_eq!(o.exit_code(), 3);
    // A faulted drive is also not enabled: the fault is the reason reported.
    let both = Inject::Status {
        bits: status::DRIVE_FAULT | status::NOT_ENABLED,
        mask: 0b1,
        code: 0x2310,
    };
    let (_, _, t) = stopped(bus().inject(25, both));
    assert_eq!(
        t.reason,
        Reason::DriveFault {
            mask: 0b1,
            code: 0x2310
        }
    );
    // Never arm on a drive that is not enabled.
    let (r, o) = run_hold(bus().inject(0, not_enabled));
    assert_eq!(o.final_state, RunState::Fault);
    assert_eq!(
        r.transitions().last().unwrap().reason,
        Reason::DriveNotEnabled
    );
}

#[test]
fn lost_bus_stops_then_faults_to_safe_state() {
    let (r, o, t) = stopped(bus().inject(40, Inject::Lose(BusError::Lost)));
    assert_eq!((t.cycle, t.reason), (40, Reason::BusLost(BusError::Lost)));
    assert_eq!(o.final_state, RunState::Fault);
    assert_eq!(r.last_command().mode(), Some(CommandMode::SafeState));
    assert!(r.bus.safe_state_calls >= 1);
}

#[test]
fn transient_bus_error_stops_but_stop_completes() {
    let (_, o, t) = stopped(bus().inject(40, Inject::Error(BusError::Io { errno: 105 })));
    assert_eq!(t.reason, Reason::BusLost(BusError::Io { errno: 105 }));
    assert_eq!(o.final_state, RunState::Done);
}

#[test]
fn signal_triggers_path_preserving_stop_then_hold() {
    let flag = AtomicBool::new(false);
    let mut r = Runner::new(
        bus(),
        hold(u64::MAX),
        MockClock::new(),
        Params::test_defaults(50.0),
        &flag,
    );
    let mut now = 0;
    for i in 0..1000 {
        now += 1_000_000;
        if i == 30 {
            flag.store(true, Ordering::SeqCst);
        }
        if r.cycle(now) {
            break;
        }
    }
    let o = r.outcome();
    let t = first_stop(&r);
    assert_eq!((t.cycle, t.reason), (30, Reason::Signal));
    assert_eq!(o.final_state, RunState::Done);
    assert_eq!(o.exit_code(), 1);
    assert_eq!(r.bus.safe_state_calls, 1);
}

#[test]
fn no_state_at_all_is_zero_torque_safe_state_and_nonzero_exit() {
    let (r, o) = run_hold(bus().inject(0, Inject::Die));
    assert_eq!(
        states(&r),
        vec![
            (RunState::Armed, Reason::BusUp),
            (RunState::Fault, Reason::NoState)
        ]
    );
    assert_eq!(r.bus.polls(), 100); // arm_timeout_cycles
    assert!(
        r.bus
            .sent
            .iter()
            .all(|c| c.mode() == Some(CommandMode::SafeState) && c.tau == [0.0; MAX_DOF])
    );
    assert_eq!(r.bus.safe_state_calls, 1);
    assert_eq!(o.exit_code(), 4);
}

#[test]
fn bad_first_state_faults() {
    let (_, o) = run_hold(bus().inject(0, Inject::SetQ(0, f64::NAN)));
    assert_eq!(o.final_state, RunState::Fault);
}

#[test]
fn dof_mismatch_stops() {
    let b = ReplayBus::new(3, &[0.0; 3], 1e-3, 100);
    let mut r = runner_of(b, PdHold::<DOF>::new(1.0, 1.0, u64::MAX), 5.0);
    let o = drive(&mut r, 1000);
    assert_eq!(o.final_state, RunState::Fault);
    assert_eq!(
        r.transitions().last().unwrap().reason,
        Reason::DofMismatch { got: 3 }
    );
}

#[test]
fn torques_are_clamped_to_the_table_limits() {
    // Huge gains against a 0.1 rad error: the raw PD torque is far above ±50.
    let mut r = runner_of(bus(), PdHold::<DOF>::new(1e6, 0.0, 20), 50.0);
    r.params.tau_min = [-50.0, -7.0];
    r.params.tau_max = [50.0, 3.0];
    // Move the plant so the hold target is off by a lot.
    r.bus = r.bus.clone().inject(5, Inject::SetQ(0, 1.0));
    let o = drive(&mut r, 1000);
    assert!(o.clamped_ticks > 0);
    for c in &r.bus.sent {
        assert!(
            (-50.0..=50.0).contains(&c.tau[0]) && (-7.0..=3.0).contains(&c.tau[1]),
            "{:?}",
            c.tau
        );
    }
}

struct Broken;
impl Controller<DOF> for Broken {
    fn check_start(&self, _: &JointSample<DOF>) -> Result<(), StartRefused> {
        Ok(())
    }
    fn trip(&self) -> Option<Trip> {
        None
    }
    fn start(&mut self, _: &JointSample<DOF>) {}
    fn step(&mut self, _: &JointSample<DOF>, _: f64) -> ControlOutput<DOF> {
        ControlOutput {
            tau: [f64::NAN, 0.0],
            u: 0.0,
            s: 0.0,
            sd: 0.0,
            status: StepStatus::Running,
        }
    }
    fn stop_step(&mut self, _: &JointSample<DOF>, _: f64) -> ControlOutput<DOF> {
        ControlOutput::zero(0.0, StepStatus::Failed)
    }
}

#[test]
fn non_finite_controller_torque_faults_and_never_leaves() {
    let mut r = runner_of(bus(), Broken, 5.0);
    let o = drive(&mut r, 100);
    assert_eq!(o.final_state, RunState::Fault);
    assert_eq!(
        r.transitions().last().unwrap().reason,
        Reason::ControllerFailed
    );
    assert!(
        r.bus
            .sent
            .iter()
            .all(|c| c.mode() == Some(CommandMode::SafeState))
    );
}

/// A scripted law: decelerates ṡ by 0.1 per stop step, reports Holding at 0 (checks the
/// runner keeps calling stop_step until then).
struct Scripted {
    sd: f64,
    stop_calls: u32,
}
impl Controller<DOF> for Scripted {
    fn check_start(&self, _: &JointSample<DOF>) -> Result<(), StartRefused> {
        Ok(())
    }
    fn trip(&self) -> Option<Trip> {
        None
    }
    fn start(&mut self, _: &JointSample<DOF>) {
        self.sd = 0.5;
    }
    fn step(&mut self, _: &JointSample<DOF>, _: f64) -> ControlOutput<DOF> {
        ControlOutput {
            tau: [0.0; DOF],
            u: 0.0,
            s: 0.1,
            sd: self.sd,
            status: StepStatus::Running,
        }
    }
    fn stop_step(&mut self, _: &JointSample<DOF>, _: f64) -> ControlOutput<DOF> {
        self.stop_calls += 1;
        self.sd = if self.sd < 0.1 + 1e-9 {
            0.0
        } else {
            self.sd - 0.1
        };
        let status = if self.sd < 1e-9 {
            StepStatus::Holding
        } else {
            StepStatus::Running
        };
        ControlOutput {
            tau: [1.0; DOF],
            u: -100.0,
            s: 0.1,
            sd: self.sd,
            status,
        }
    }
}

#[test]
fn stop_runs_until_the_controller_holds() {
    let mut r = runner_of(
        bus().inject(10, Inject::SetQ(0, 20.0)),
        Scripted {
            sd: 0.0,
            stop_calls: 0,
        },
        5.0,
    );
    let o = drive(&mut r, 1000);
    let done = r
        .transitions()
        .iter()
        .find(|t| t.to == RunState::Done)
        .unwrap();
    assert_eq!(done.cycle, 10 + 4); // 0.5 → 0.4 … 0.0: five stop steps, cycles 10..=14
    // The fifth stop step reaches Holding and is the first of the 10 hold cycles.
    assert_eq!(r.ctrl.stop_calls, 5 + 9);
    assert_eq!(o.exit_code(), 3);
}

#[test]
fn run_paces_with_absolute_deadlines_and_counts_jitter() {
    let mut r = runner(bus(), 200);
    r.clock.wake_latency_ns = 7_000;
    let o = r.run();
    assert_eq!(o.exit_code(), 0);
    let m = r.metrics.report();
    assert_eq!(m.cycles, 210);
    assert_eq!(m.overruns, 0);
    assert!(
        (m.jitter_us.p50 - 7.0).abs() < 0.06 && (m.jitter_us.max - 7.0).abs() < 1e-9,
        "{m:?}"
    );
    // Absolute deadlines: latency does not accumulate into the period.
    assert!((m.period_us.p50 - 1000.0).abs() < 10.01, "{m:?}");
    assert!((m.compute_us.max - 10.0).abs() < 1e-9);
    assert!(m.end_to_end_us.count > 0);
}

#[test]
fn overruns_are_counted_and_missed_deadlines_skipped() {
    let mut r = runner(bus(), 100);
    r.params.stale_cycles = 100; // so a skipped deadline is not itself a stop reason here
    r.clock.compute_ns = |c| {
        if c == 20 || c == 50 {
            2_500_000
        } else {
            10_000
        }
    };
    let o = r.run();
    assert_eq!(o.exit_code(), 0);
    let m = r.metrics.report();
    assert_eq!(m.overruns, 2);
    assert_eq!(m.missed_deadlines, 4); // 2.5 ms of compute overruns two further deadlines each time
    assert!(m.compute_us.max >= 2500.0);
    // Wake-up after an overrun is on the next free deadline, not late.
    assert_eq!(m.jitter_us.max, 0.0);
}

#[test]
fn cycle_limit_stops_like_a_signal() {
    let mut r = runner(bus(), u64::MAX);
    r.params.max_cycles = 25;
    let o = drive(&mut r, 1000);
    assert_eq!(first_stop(&r).reason, Reason::CycleLimit);
    assert_eq!(o.exit_code(), 1);
}

/// PD hold whose `step` panics at step `at` (a law bug mid-path).
struct PanicsAt {
    hold: PdHold<DOF>,
    steps: u64,
    at: u64,
}
impl Controller<DOF> for PanicsAt {
    fn check_start(&self, _: &JointSample<DOF>) -> Result<(), StartRefused> {
        Ok(())
    }
    fn trip(&self) -> Option<Trip> {
        None
    }
    fn start(&mut self, s: &JointSample<DOF>) {
        self.hold.start(s);
    }
    fn step(&mut self, s: &JointSample<DOF>, dt: f64) -> ControlOutput<DOF> {
        self.steps += 1;
        assert!(self.steps != self.at, "law bug at step {}", self.steps);
        self.hold.step(s, dt)
    }
    fn stop_step(&mut self, s: &JointSample<DOF>, dt: f64) -> ControlOutput<DOF> {
        self.hold.stop_step(s, dt)
    }
}

#[test]
fn a_panicking_law_ends_in_fault_with_the_safe_state_commanded() {
    let mut r = runner_of(
        bus(),
        PanicsAt {
            hold: hold(u64::MAX),
            steps: 0,
            at: 30,
        },
        50.0,
    );
    let o = r.run();
    assert_eq!(o.final_state, RunState::Fault);
    assert_eq!(o.trigger, Some(Reason::Panicked));
    assert_eq!(o.exit_code(), 4);
    assert_eq!(r.bus.safe_state_calls, 1);
    let last = r.bus.sent.last().unwrap();
    assert_eq!(last.mode(), Some(CommandMode::SafeState));
    assert_eq!(last.tau, [0.0; MAX_DOF]);
    // Torque commands until the panic (steps 1..=29), then the safe state.
    assert_eq!(r.bus.sent.len(), 29 + 1);
}

/// The replay bus whose `poll` panics at poll `at`, and whose `safe_state` may panic too.
struct PanickingBus {
    inner: ReplayBus,
    at: usize,
    safe_state_panics: bool,
}
impl Bus for PanickingBus {
    fn name(&self) -> &'static str {
        "panicking"
    }
    fn dof(&self) -> usize {
        self.inner.dof()
    }
    fn poll(&mut self, now_ns: u64) -> Result<Option<JointState>, BusError> {
        assert!(self.inner.polls() != self.at, "transport bug");
        self.inner.poll(now_ns)
    }
    fn send(&mut self, cmd: &JointCommand) -> Result<(), BusError> {
        self.inner.send(cmd)
    }
    fn safe_state(&mut self) {
        self.inner.safe_state();
        assert!(!self.safe_state_panics, "safe_state bug");
    }
}

#[test]
fn a_panicking_transport_still_gets_the_safe_state_and_a_second_panic_is_contained() {
    for safe_state_panics in [false, true] {
        let b = PanickingBus {
            inner: bus(),
            at: 40,
            safe_state_panics,
        };
        let mut r = runner_of(b, hold(u64::MAX), 50.0);
        let o = r.run();
        assert_eq!((o.final_state, o.exit_code()), (RunState::Fault, 4));
        assert_eq!(r.bus.inner.safe_state_calls, 1);
        let last = r.bus.inner.sent.last().unwrap();
        assert_eq!(last.mode(), Some(CommandMode::SafeState));
    }
}

/// Pushes every joint with a constant torque (the replay plant then moves at up to
/// `torque / damping`); the stop holds with zero torque.
struct Push(f64);
impl Controller<DOF> for Push {
    fn check_start(&self, _: &JointSample<DOF>) -> Result<(), StartRefused> {
        Ok(())
    }
    fn trip(&self) -> Option<Trip> {
        None
    }
    fn start(&mut self, _: &JointSample<DOF>) {}
    fn step(&mut self, _: &JointSample<DOF>, _: f64) -> ControlOutput<DOF> {
        ControlOutput {
            tau: [self.0; DOF],
            u: 0.0,
            s: 0.5,
            sd: 0.0,
            status: StepStatus::Running,
        }
    }
    fn stop_step(&mut self, _: &JointSample<DOF>, _: f64) -> ControlOutput<DOF> {
        ControlOutput::zero(0.5, StepStatus::Holding)
    }
}

fn pushed(bus: ReplayBus, torque: f64) -> R<'static, Push> {
    runner_of(bus, Push(torque), 50.0)
}

#[test]
fn a_moving_joint_whose_drive_freezes_stops_after_freeze_cycles() {
    // 1 N·m against 5 N·m·s/rad: q̇ = 0.2 (1 − e^(−5t)) rad/s, 0.13 rad/s at poll 200.
    let mut r = pushed(bus().inject(200, Inject::Freeze(1)), 1.0);
    let o = drive(&mut r, 1000);
    let t = first_stop(&r);
    assert_eq!(t.cycle, 200 + 20, "{t:?}");
    let Reason::FrozenJoint { joint: 1, qd } = t.reason else {
        panic!("{t:?}")
    };
    assert!(
        (qd - 0.2 * (1.0 - (-5.0 * 0.2f64).exp())).abs() < 2e-3,
        "{qd}"
    );
    assert_eq!(o.exit_code(), 3);
    assert!(
        t.reason.to_string().contains("frozen joint 1"),
        "{}",
        t.reason
    );
}

#[test]
fn an_unchanged_position_is_no_freeze_at_rest_below_the_speed_or_when_off() {
    // At rest: the PD hold keeps q bit-identical with q̇ = 0 for the whole run.
    let mut r = runner(bus().inject(5, Inject::Freeze(0)), 500);
    assert_eq!(drive(&mut r, 1000).exit_code(), 0);
    // Moving below freeze_min_speed: 0.1 N·m → q̇ ≤ 0.02 rad/s.
    let mut r = pushed(bus().inject(300, Inject::Freeze(0)), 0.1);
    r.params.max_cycles = 600;
    assert_eq!(drive(&mut r, 1000).trigger, Some(Reason::CycleLimit));
    // Detection off.
    let mut r = pushed(bus().inject(200, Inject::Freeze(0)), 1.0);
    r.params.freeze_cycles = 0;
    r.params.max_cycles = 600;
    assert_eq!(drive(&mut r, 1000).trigger, Some(Reason::CycleLimit));
}

#[test]
fn a_freeze_interrupted_by_one_fresh_value_starts_counting_again() {
    let b = bus()
        .inject(200, Inject::Freeze(0))
        .inject(210, Inject::SetQ(0, 0.3));
    let mut r = pushed(b, 1.0);
    drive(&mut r, 1000);
    let t = first_stop(&r);
    // 210 differs from 209, 211 differs from 210 (back to the frozen value): counting from 212.
    assert_eq!(t.cycle, 211 + 20, "{t:?}");
    assert!(matches!(t.reason, Reason::FrozenJoint { joint: 0, .. }));
}

#[test]
fn brakes_set_again_while_tracking_fault_but_brakes_before_the_first_torque_do_not() {
    let brakes = Inject::Status {
        bits: status::SAFE_STATE,
        mask: 0,
        code: 0,
    };
    // A robot that never reports its brakes released: they are the holding brakes of the arm
    // before motion, not a fault (the iceoryx2 sim-robot reports them until the first torque).
    let mut r = runner(bus().inject(0, brakes), 50);
    assert_eq!(drive(&mut r, 1000).exit_code(), 0);
    // Released, then set again at cycle 25: no torque reaches the arm, no stop along the path.
    let (r, o) = run_hold(bus().inject(25, brakes));
    assert_eq!(o.final_state, RunState::Fault);
    assert_eq!(o.trigger, Some(Reason::RobotSafeState));
    assert_eq!(o.exit_code(), 4);
    assert_eq!(r.last_command().mode(), Some(CommandMode::SafeState));
    assert_eq!(first_stop(&r).to, RunState::Fault);
}

#[test]
fn a_robot_that_saw_the_commands_stop_is_stopped_along_the_path() {
    let no_command = Inject::Status {
        bits: status::NO_COMMAND,
        mask: 0,
        code: 0,
    };
    let (_, o, t) = stopped(bus().inject(25, no_command));
    assert_eq!((t.cycle, t.reason), (25, Reason::RobotSawNoCommand));
    assert_eq!(o.exit_code(), 3);
}

/// A PD hold whose supervision refuses the start, trips at a tracking step, or trips during
/// the stop.
struct Supervised {
    pd: PdHold<DOF>,
    refuse_start: bool,
    trip_at_step: u64,
    trip_at_stop_step: u64,
    steps: u64,
    stop_steps: u64,
    trip: Option<Trip>,
}

const TRIP: Trip = Trip::ErrorNorm {
    norm_rad: 1.5,
    window_rad: 1.0,
};

fn supervised(refuse_start: bool, trip_at_step: u64, trip_at_stop_step: u64) -> Supervised {
    Supervised {
        pd: hold(u64::MAX),
        refuse_start,
        trip_at_step,
        trip_at_stop_step,
        steps: 0,
        stop_steps: 0,
        trip: None,
    }
}

impl Controller<DOF> for Supervised {
    fn start(&mut self, s: &JointSample<DOF>) {
        self.pd.start(s);
    }
    fn check_start(&self, s: &JointSample<DOF>) -> Result<(), StartRefused> {
        if self.refuse_start {
            Err(StartRefused {
                joint: 1,
                joint_error_rad: s.q[1],
                norm_rad: 0.5,
                tolerance_rad: 0.2,
            })
        } else {
            Ok(())
        }
    }
    fn trip(&self) -> Option<Trip> {
        self.trip
    }
    fn step(&mut self, s: &JointSample<DOF>, dt: f64) -> ControlOutput<DOF> {
        self.steps += 1;
        self.trip = (self.steps == self.trip_at_step).then_some(TRIP);
        self.pd.step(s, dt)
    }
    fn stop_step(&mut self, s: &JointSample<DOF>, dt: f64) -> ControlOutput<DOF> {
        self.stop_steps += 1;
        self.trip = (self.stop_steps == self.trip_at_stop_step).then_some(TRIP);
        let mut out = self.pd.stop_step(s, dt);
        // Decelerating for 5 steps, then holding.
        if self.stop_steps < 5 {
            out.status = StepStatus::Running;
        }
        out
    }
}

#[test]
fn supervision_refuses_the_start_stops_on_a_trip_and_faults_when_the_stop_loses_the_path() {
    // Refused at the first state: nothing but the safe state is ever commanded, exit 2.
    let mut r = runner_of(bus(), supervised(true, 0, 0), 50.0);
    let o = drive(&mut r, 1000);
    assert_eq!(o.final_state, RunState::Fault);
    assert!(matches!(
        o.trigger,
        Some(Reason::StartRefused(StartRefused { joint: 1, .. }))
    ));
    assert_eq!(o.exit_code(), 2);
    assert!(
        r.bus
            .sent
            .iter()
            .all(|c| c.mode() == Some(CommandMode::SafeState))
    );
    // A trip at step 30: path-preserving stop, hold, exit 3.
    let mut r = runner_of(bus(), supervised(false, 30, 0), 50.0);
    let o = drive(&mut r, 1000);
    assert_eq!(first_stop(&r).reason, Reason::Supervision(TRIP));
    assert_eq!((o.final_state, o.exit_code()), (RunState::Done, 3));
    assert_eq!(r.bus.safe_state_calls, 1, "the safe state after the hold");
    // The stop itself trips: safe state at once, exit 4.
    let mut r = runner_of(bus(), supervised(false, 30, 3), 50.0);
    let o = drive(&mut r, 1000);
    assert_eq!(o.trigger, Some(Reason::Supervision(TRIP)));
    assert_eq!(
        r.transitions().last().unwrap().reason,
        Reason::StopLostPath(TRIP)
    );
    assert_eq!((o.final_state, o.exit_code()), (RunState::Fault, 4));
    assert_eq!(r.last_command().mode(), Some(CommandMode::SafeState));
}
