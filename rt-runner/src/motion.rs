//! Motions back to back in one runner (issue 19): a motion is a table made ready off the RT
//! thread ([`Motion::new`]: parsed, checked, the law's data copied), handed to the RT loop through
//! a wait-free, allocation-free queue ([`handoff`]), started from the hold of the motion before
//! ([`serve`]), and handed back when it is done so that it is dropped where it was made.
//!
//! **The handoff.** Two single-producer single-consumer rings of `Box<Motion>` (`rtrb`, wait-free,
//! preallocated): *ready* (off-RT → RT) and *spent* (RT → off-RT). The RT side only moves
//! pointers: it never allocates and never frees (a motion is freed, or reused, by whoever
//! reclaims it from *spent*). [`MotionQueue::submit`] refuses a motion while `depth + 1`
//! motions are out (queued, running or not yet reclaimed), so *spent*, with room for
//! `depth + 1`, always takes the RT side's motion back.
//!
//! **Between motions** the runner holds the last motion's end point with [`HoldLaw`]: computed
//! torque on the motion's robot model (with its grasped object) to rest at `p(s_end)`; its
//! position error is watched like the stop's ([`supervision::STOP_WINDOW_FACTOR`] times the
//! following-error windows: beyond, the safe state). A motion starts only from that hold, and
//! only when its start check passes on the measured state; a refused motion leaves the hold as
//! it was.

use std::sync::atomic::AtomicBool;

use toptrack_core::dynamics::Robot;
use toptrack_core::path::Path as _;
use toptrack_core::table::TableView;
use toptrack_core::tracking::{StartRefused, SupervisionLimits, Trip, supervision};

use crate::bus::Bus;
use crate::controller::{ControlOutput, Controller, JointSample, StepStatus};
use crate::cycle::{Clock, Outcome, RunState, Runner};
use crate::law::{LawData, LawError, TableLaw};

/// A motion ready to run: a table, checked, with the law's data copied out of it.
pub struct Motion<const DOF: usize> {
    /// The caller's id, reported in every [`MotionEvent`].
    pub id: u64,
    bytes: Vec<u8>,
    data: LawData<DOF>,
    supervision: SupervisionLimits<DOF>,
}

impl<const DOF: usize> Motion<DOF> {
    /// The motion of the table file `bytes` on `robot` (the table's robot; holding the table's
    /// grasped object, as the planner's model), supervised with `supervision`. Parses and checks
    /// the table and copies the law's data: off the RT thread.
    ///
    /// # Errors
    /// Why the table cannot drive the law: unreadable, another joint count.
    pub fn new(
        id: u64,
        bytes: Vec<u8>,
        robot: Robot<DOF>,
        supervision: SupervisionLimits<DOF>,
    ) -> Result<Self, MotionError> {
        let table = TableView::parse(&bytes).map_err(MotionError::Table)?;
        let data = LawData::new(&table, robot).map_err(MotionError::Law)?;
        // The law the RT side will build must build here first.
        TableLaw::new(&data.inputs(&table).map_err(MotionError::Law)?, 1e-3, None)
            .map_err(MotionError::Law)?
            .with_supervision(supervision)
            .map_err(MotionError::Law)?;
        Ok(Self {
            id,
            bytes,
            data,
            supervision,
        })
    }
}

impl<const DOF: usize> core::fmt::Debug for Motion<DOF> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Motion")
            .field("id", &self.id)
            .field("table_bytes", &self.bytes.len())
            .finish_non_exhaustive()
    }
}

/// Why a table is not a motion.
#[derive(Debug, Clone, PartialEq)]
pub enum MotionError {
    /// The table file does not parse.
    Table(toptrack_core::table::TableError),
    /// The law cannot run it.
    Law(LawError),
}

impl core::fmt::Display for MotionError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::Table(e) => write!(f, "the table: {e:?}"),
            Self::Law(e) => write!(f, "{e}"),
        }
    }
}

impl std::error::Error for MotionError {}

/// The off-RT end of the [`handoff`]: submits motions, reclaims the spent ones.
pub struct MotionQueue<const DOF: usize> {
    ready: rtrb::Producer<Box<Motion<DOF>>>,
    spent: rtrb::Consumer<Box<Motion<DOF>>>,
    /// Motions submitted and not yet reclaimed.
    out: usize,
    depth: usize,
}

/// The RT end of the [`handoff`]: takes ready motions, gives spent ones back.
pub struct MotionFeed<const DOF: usize> {
    ready: rtrb::Consumer<Box<Motion<DOF>>>,
    spent: rtrb::Producer<Box<Motion<DOF>>>,
}

/// A handoff for up to `depth` queued motions (≥ 1).
///
/// # Panics
/// `depth == 0`.
#[must_use]
pub fn handoff<const DOF: usize>(depth: usize) -> (MotionQueue<DOF>, MotionFeed<DOF>) {
    assert!(depth > 0, "a handoff queues at least one motion");
    let (ready_tx, ready_rx) = rtrb::RingBuffer::new(depth);
    let (spent_tx, spent_rx) = rtrb::RingBuffer::new(depth + 1);
    (
        MotionQueue {
            ready: ready_tx,
            spent: spent_rx,
            out: 0,
            depth,
        },
        MotionFeed {
            ready: ready_rx,
            spent: spent_tx,
        },
    )
}

impl<const DOF: usize> MotionQueue<DOF> {
    /// Queues `motion` behind the others, after reclaiming (dropping) the spent ones.
    ///
    /// # Errors
    /// The motion back when `depth` motions wait and one runs (the queue is full).
    pub fn submit(&mut self, motion: Box<Motion<DOF>>) -> Result<(), Box<Motion<DOF>>> {
        for spent in self.reclaim() {
            drop(spent);
        }
        if self.out > self.depth {
            return Err(motion);
        }
        self.ready
            .push(motion)
            .map_err(|rtrb::PushError::Full(m)| m)?;
        self.out += 1;
        Ok(())
    }

    /// The motions the RT side is done with (to drop or to reuse their memory).
    pub fn reclaim(&mut self) -> Vec<Box<Motion<DOF>>> {
        let mut spent = Vec::new();
        while let Ok(m) = self.spent.pop() {
            spent.push(m);
        }
        self.out -= spent.len();
        spent
    }
}

impl<const DOF: usize> MotionFeed<DOF> {
    /// Whether a motion is ready.
    #[must_use]
    pub fn has_ready(&self) -> bool {
        !self.ready.is_empty()
    }

    fn take(&mut self) -> Option<Box<Motion<DOF>>> {
        self.ready.pop().ok()
    }

    /// Back to the off-RT side. The ring always has room ([`MotionQueue::submit`]'s bound); were
    /// it full, the motion would be leaked rather than freed on the RT thread.
    fn give_back(&mut self, motion: Box<Motion<DOF>>) {
        if let Err(rtrb::PushError::Full(m)) = self.spent.push(motion) {
            debug_assert!(false, "the spent ring is full");
            core::mem::forget(m);
        }
    }
}

/// What happened to a motion, in the order it happened.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum MotionEvent {
    /// It started from the hold (or, the first, from rest at arming).
    Started {
        /// The motion.
        id: u64,
    },
    /// It was refused: the arm is not where it starts (the hold goes on), or the table cannot
    /// drive the law on this runner's period.
    Refused {
        /// The motion.
        id: u64,
        /// The start check's finding (`None`: the law could not be built).
        start: Option<StartRefused>,
    },
    /// It ended: at rest and held (its outcome's exit code 0 for its path end, 3 for a stop on a
    /// supervision trip, …), or the run is over (a fault, a signal).
    Ended {
        /// The motion.
        id: u64,
        /// The runner's outcome when it ended.
        outcome: Outcome,
    },
}

/// The hold between motions: computed torque `τ = ID(q, q̇, K_p (q* − q) − K_d q̇)` on `robot`
/// to rest at `q*`, with the stop's position window.
#[derive(Debug, Clone)]
pub struct HoldLaw<const DOF: usize> {
    robot: Robot<DOF>,
    kp: [f64; DOF],
    kd: [f64; DOF],
    target: [f64; DOF],
    s: f64,
    limits: SupervisionLimits<DOF>,
    trip: Option<Trip>,
}

impl<const DOF: usize> HoldLaw<DOF> {
    /// Holds `target` (reported as path position `s`) on `robot` with gains `kp` \[1/s²\], `kd`
    /// \[1/s\], watched against `limits`' windows × [`supervision::STOP_WINDOW_FACTOR`].
    #[must_use]
    pub const fn new(
        robot: Robot<DOF>,
        (kp, kd): ([f64; DOF], [f64; DOF]),
        target: [f64; DOF],
        s: f64,
        limits: SupervisionLimits<DOF>,
    ) -> Self {
        Self {
            robot,
            kp,
            kd,
            target,
            s,
            limits,
            trip: None,
        }
    }

    fn hold(&mut self, state: &JointSample<DOF>) -> ControlOutput<DOF> {
        let mut qdd = [0.0; DOF];
        let mut norm2 = 0.0;
        self.trip = None;
        for (j, a) in qdd.iter_mut().enumerate() {
            let e = state.q[j] - self.target[j];
            norm2 += e * e;
            *a = -self.kp[j] * e - self.kd[j] * state.qd[j];
            let window_rad = self.limits.joint_window_rad[j] * supervision::STOP_WINDOW_FACTOR;
            if self.trip.is_none() && e.abs() > window_rad {
                self.trip = Some(Trip::JointError {
                    joint: j,
                    error_rad: e,
                    window_rad,
                });
            }
        }
        let window_rad = self.limits.norm_window_rad * supervision::STOP_WINDOW_FACTOR;
        let norm_rad = norm2.sqrt();
        if self.trip.is_none() && norm_rad > window_rad {
            self.trip = Some(Trip::ErrorNorm {
                norm_rad,
                window_rad,
            });
        }
        ControlOutput {
            tau: self.robot.inverse_dynamics(&state.q, &state.qd, &qdd),
            u: 0.0,
            s: self.s,
            sd: 0.0,
            status: StepStatus::Holding,
        }
    }
}

impl<const DOF: usize> Controller<DOF> for HoldLaw<DOF> {
    /// Holds where it was made to; the measured state does not move the target.
    fn start(&mut self, _: &JointSample<DOF>) {}

    /// A hold has no path to be away from.
    fn check_start(&self, _: &JointSample<DOF>) -> Result<(), StartRefused> {
        Ok(())
    }

    fn trip(&self) -> Option<Trip> {
        self.trip
    }

    fn step(&mut self, state: &JointSample<DOF>, _: f64) -> ControlOutput<DOF> {
        self.hold(state)
    }

    fn stop_step(&mut self, state: &JointSample<DOF>, _: f64) -> ControlOutput<DOF> {
        self.hold(state)
    }
}

/// How [`serve`] builds each motion's law.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LawSettings {
    /// The runner's period \[s\].
    pub dt_s: f64,
    /// The disturbance observer's gain (`None`: off).
    pub observer_gain: Option<f64>,
}

/// Runs the motions of `feed` back to back on `runner` until the run is over: a fault, or a
/// signal (the hold then ends after the runner's hold time, with the safe state). `cancel`,
/// set from another thread, stops the running motion along its path (it ends held, exit code
/// 1, [`crate::cycle::Reason::Cancelled`]). The first
/// motion arms the runner as a single table would; each next one starts from the hold of the
/// one before ([`Runner::start_next`]), the hold law ([`HoldLaw`]) holding in between. Between
/// motions, `idle(runner)` says whether to keep waiting (`false`: end the run, held, then
/// the safe state). Each motion's events go to `report` (RT code: it must not block).
/// The runner clamps each motion's torques to that motion's table limits, and the hold after it
/// to the same. Allocates nothing: every motion was made off this thread and goes back through
/// the feed.
pub fn serve<'f, const DOF: usize, B: Bus, K: Clock>(
    runner: Runner<'f, DOF, B, HoldLaw<DOF>, K>,
    feed: &mut MotionFeed<DOF>,
    cancel: &'f AtomicBool,
    settings: LawSettings,
    mut idle: impl FnMut(&Runner<'f, DOF, B, HoldLaw<DOF>, K>) -> bool,
    mut report: impl FnMut(MotionEvent),
) -> Runner<'f, DOF, B, HoldLaw<DOF>, K> {
    let mut runner = runner;
    runner.serve_motions(cancel);
    loop {
        if runner.state() == RunState::Idle {
            while !feed.has_ready() {
                if !idle(&runner) {
                    return runner;
                }
                let now = runner.clock.now_ns();
                runner.clock.sleep_until(now + runner.params.period_ns);
            }
        } else {
            runner.run_while(|r| !feed.has_ready() && idle(r));
            if runner.is_over() {
                return runner;
            }
            if !feed.has_ready() {
                // Asked to end between motions: the hold time, then the safe state.
                runner.end_hold();
                runner.run();
                return runner;
            }
        }
        let Some(motion) = feed.take() else {
            continue;
        };
        let id = motion.id;
        // Parsed and checked by `Motion::new`: the checks cannot fail here. The law borrows the
        // inputs, which borrow the motion: all three live in this frame.
        let inputs = TableView::parse(&motion.bytes)
            .ok()
            .and_then(|table| motion.data.inputs(&table).ok());
        let Some(inputs) = inputs else {
            report(MotionEvent::Refused { id, start: None });
            feed.give_back(motion);
            continue;
        };
        let law = TableLaw::new(&inputs, settings.dt_s, settings.observer_gain)
            .and_then(|l| l.with_supervision(motion.supervision));
        let Ok(law) = law else {
            report(MotionEvent::Refused { id, start: None });
            drop(inputs);
            feed.give_back(motion);
            continue;
        };
        let (mut tracking, hold) = runner.with_controller(law);
        // The clamp of the motion's own torque limits, kept by the hold after it.
        let limits = (tracking.params.tau_min, tracking.params.tau_max);
        (tracking.params.tau_min, tracking.params.tau_max) =
            (inputs.bounds().lo, inputs.bounds().hi);
        if tracking.state() == RunState::Done
            && let Err(refused) = tracking.start_next()
        {
            report(MotionEvent::Refused {
                id,
                start: Some(refused),
            });
            (tracking.params.tau_min, tracking.params.tau_max) = limits;
            (runner, _) = tracking.with_controller(hold);
            drop(inputs);
            feed.give_back(motion);
            continue;
        }
        report(MotionEvent::Started { id });
        let outcome = tracking.run();
        let end = tracking.ctrl.path_state().s;
        let hold = HoldLaw::new(
            inputs.robot().clone(),
            motion.data.gains(),
            inputs.path().eval(end).q,
            end,
            motion.supervision,
        );
        (runner, _) = tracking.with_controller(hold);
        drop(inputs);
        feed.give_back(motion);
        report(MotionEvent::Ended { id, outcome });
        if runner.is_over() {
            return runner;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const TABLE: &[u8] = include_bytes!("../tests/data/two_link.topt");

    fn robot() -> Robot<2> {
        let urdf = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/two_link.urdf");
        crate::urdf::load_file(std::path::Path::new(urdf))
            .and_then(|c| c.robot::<2>(TableView::parse(TABLE).unwrap().gravity()))
            .expect("test robot")
    }

    fn motion(id: u64) -> Box<Motion<2>> {
        Box::new(Motion::new(id, TABLE.to_vec(), robot(), SupervisionLimits::default()).unwrap())
    }

    #[test]
    fn the_queue_holds_depth_waiting_and_one_running_and_the_spent_ring_takes_them_all_back() {
        let (mut queue, mut feed) = handoff::<2>(1);
        queue.submit(motion(1)).unwrap();
        assert_eq!(
            queue.submit(motion(2)).unwrap_err().id,
            2,
            "one waits: full"
        );
        let running = feed.take().unwrap();
        queue.submit(motion(2)).unwrap();
        assert_eq!(
            queue.submit(motion(3)).unwrap_err().id,
            3,
            "one waits, one runs"
        );
        feed.give_back(running);
        let next = feed.take().unwrap();
        feed.give_back(next);
        // Both back: reclaimed by the next submit, which then fits.
        queue.submit(motion(3)).unwrap();
        assert!(queue.reclaim().is_empty());
        assert_eq!(feed.take().map(|m| m.id), Some(3));
    }

    #[test]
    fn a_table_that_cannot_drive_the_law_is_not_a_motion() {
        let mut bad = TABLE.to_vec();
        bad[100] ^= 1;
        let e = Motion::<2>::new(1, bad, robot(), SupervisionLimits::default()).unwrap_err();
        assert!(matches!(e, MotionError::Table(_)), "{e}");
        let three = Robot::new([robot().segments()[0]; 3], [0.0, 0.0, -9.81]).unwrap();
        let e = Motion::<3>::new(1, TABLE.to_vec(), three, SupervisionLimits::default());
        assert!(matches!(
            e,
            Err(MotionError::Law(LawError::Dof { table: 2, law: 3 }))
        ));
    }

    #[test]
    fn the_hold_is_gravity_at_its_target_and_trips_beyond_twice_the_window() {
        let target = [0.3, -0.2];
        let limits = SupervisionLimits {
            joint_window_rad: [0.1, 0.1],
            norm_window_rad: 0.1,
            ..SupervisionLimits::default()
        };
        let mut hold = HoldLaw::new(robot(), ([900.0; 2], [60.0; 2]), target, 1.0, limits);
        let at = |q: [f64; 2]| JointSample {
            q,
            ..JointSample::ZERO
        };
        let out = hold.stop_step(&at(target), 1e-3);
        assert_eq!(out.tau, robot().gravity(&target));
        assert_eq!((out.status, out.s, out.sd), (StepStatus::Holding, 1.0, 0.0));
        assert_eq!(hold.trip(), None);
        // 0.15 rad off joint 1: inside 2 × 0.1, pulled back.
        let out = hold.stop_step(&at([0.3, -0.05]), 1e-3);
        assert_eq!(hold.trip(), None);
        assert!(out.tau[1] < robot().gravity(&[0.3, -0.05])[1]);
        let _ = hold.stop_step(&at([0.3, 0.05]), 1e-3);
        assert!(
            matches!(hold.trip(), Some(Trip::JointError { joint: 1, .. })),
            "{:?}",
            hold.trip()
        );
    }
}
