//! The control-law seam: [`Controller`], implemented by [`crate::law::TableLaw`] with
//! `core::tracking` (TOPT step and path-preserving safe stop) and by the [`PdHold`] test law. The runner owns the timing, the watchdog, the
//! torque clamp and the transport; the controller owns the path state (s, ṡ).

use toptrack_core::tracking::{StartRefused, Trip};

/// The measured joint state handed to the controller (first `DOF` joints of a
/// [`JointState`](crate::messages::JointState), already checked finite and in range).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointSample<const DOF: usize> {
    /// Joint positions, rad.
    pub q: [f64; DOF],
    /// Joint velocities, rad/s.
    pub qd: [f64; DOF],
    /// Measured torques, N·m (0 if not measured).
    pub tau_measured: [f64; DOF],
    /// `CLOCK_MONOTONIC` stamp of the measurement, ns.
    pub stamp_ns: u64,
}

impl<const DOF: usize> JointSample<DOF> {
    /// All zeros.
    pub const ZERO: Self = Self {
        q: [0.0; DOF],
        qd: [0.0; DOF],
        tau_measured: [0.0; DOF],
        stamp_ns: 0,
    };
}

/// What one controller step reports about the path.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StepStatus {
    /// Moving along the path (tracking, or decelerating in `stop_step`).
    Running,
    /// Tracking step: the path end is reached (s = 1, x ∈ K_N) — the runner switches to
    /// `stop_step`, which must hold.
    Finished,
    /// Stop step: ṡ has reached zero; the output holds the current path point. The runner keeps
    /// calling `stop_step` to hold.
    Holding,
    /// The torque and robust-set intervals did not intersect and a fallback u was used (thesis
    /// §6; counted, not a fault).
    Fallback,
    /// The law could not produce a torque at all (e.g. state far outside the sets). The runner
    /// goes to `Fault`: zero torque / safe state.
    Failed,
}

/// One step's result.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControlOutput<const DOF: usize> {
    /// Joint torques, N·m, before the runner's clamp to the table's limits.
    pub tau: [f64; DOF],
    /// Chosen path acceleration u = s̈.
    pub u: f64,
    /// Path position after the step.
    pub s: f64,
    /// Path velocity ṡ after the step.
    pub sd: f64,
    /// See [`StepStatus`].
    pub status: StepStatus,
}

impl<const DOF: usize> ControlOutput<DOF> {
    /// Zero torque, at rest at `s`.
    #[must_use]
    pub const fn zero(s: f64, status: StepStatus) -> Self {
        Self {
            tau: [0.0; DOF],
            u: 0.0,
            s,
            sd: 0.0,
            status,
        }
    }
}

/// The control law the runner calls once per cycle. All methods are RT code: no allocation,
/// no locks, no I/O, bounded time.
pub trait Controller<const DOF: usize> {
    /// Called once, with the first valid state, on `Armed → Tracking`: initialise (s, ṡ) (usually
    /// s = 0, ṡ = 0, or the path point nearest `state.q`).
    fn start(&mut self, state: &JointSample<DOF>);

    /// Whether tracking may begin from `state` (the first valid state, before
    /// [`Controller::start`]): refused when the arm is too far from the path's start
    /// (`core::tracking::supervision`). Required, like [`Controller::trip`], so that a wrapper
    /// cannot drop the supervision by not forwarding it.
    ///
    /// # Errors
    /// Why not, naming the joint and the error.
    fn check_start(&self, state: &JointSample<DOF>) -> Result<(), StartRefused>;

    /// What the supervision found in the last [`Controller::step`] (a following error, a
    /// fallback run: the runner stops along the path) or [`Controller::stop_step`] (the stop
    /// lost the path: the runner goes to the safe state).
    fn trip(&self) -> Option<Trip>;

    /// One tracking step of length `dt` seconds (the nominal period): τ, u and the new (s, ṡ).
    fn step(&mut self, state: &JointSample<DOF>, dt: f64) -> ControlOutput<DOF>;

    /// One step of the path-preserving stop: decelerate along the path as fast as the torque limits
    /// allow (lowest admissible u) to ṡ = 0, then hold p(s) (return [`StepStatus::Holding`]).
    /// Called after a safety trigger, a signal, or [`StepStatus::Finished`], every cycle until exit.
    fn stop_step(&mut self, state: &JointSample<DOF>, dt: f64) -> ControlOutput<DOF>;
}

/// Test law (`--controller hold`, the state-machine tests): holds the first measured position
/// with a PD (no path motion; reports `Finished` after `finish_after` steps so the runner's
/// sequencing can be exercised without a robot model).
#[derive(Debug, Clone)]
pub struct PdHold<const DOF: usize> {
    /// Proportional gain, N·m/rad.
    pub kp: f64,
    /// Derivative gain, N·m·s/rad.
    pub kd: f64,
    /// Tracking steps before reporting `Finished` (`u64::MAX`: never).
    pub finish_after: u64,
    target: [f64; DOF],
    steps: u64,
    s: f64,
}

impl<const DOF: usize> PdHold<DOF> {
    /// A hold controller.
    #[must_use]
    pub const fn new(kp: f64, kd: f64, finish_after: u64) -> Self {
        Self {
            kp,
            kd,
            finish_after,
            target: [0.0; DOF],
            steps: 0,
            s: 0.0,
        }
    }

    fn pd(&self, state: &JointSample<DOF>) -> [f64; DOF] {
        let mut tau = [0.0; DOF];
        for (j, t) in tau.iter_mut().enumerate() {
            *t = self.kp * (self.target[j] - state.q[j]) - self.kd * state.qd[j];
        }
        tau
    }
}

impl<const DOF: usize> Controller<DOF> for PdHold<DOF> {
    fn start(&mut self, state: &JointSample<DOF>) {
        self.target = state.q;
        self.steps = 0;
        self.s = 0.0;
    }

    /// No supervision: the hold has no path to be away from.
    fn check_start(&self, _: &JointSample<DOF>) -> Result<(), StartRefused> {
        Ok(())
    }

    fn trip(&self) -> Option<Trip> {
        None
    }

    fn step(&mut self, state: &JointSample<DOF>, _dt: f64) -> ControlOutput<DOF> {
        self.steps += 1;
        self.s = (self.steps as f64 / self.finish_after.max(1) as f64).min(1.0);
        let status = if self.steps >= self.finish_after {
            StepStatus::Finished
        } else {
            StepStatus::Running
        };
        ControlOutput {
            tau: self.pd(state),
            u: 0.0,
            s: self.s,
            sd: 0.0,
            status,
        }
    }

    fn stop_step(&mut self, state: &JointSample<DOF>, _dt: f64) -> ControlOutput<DOF> {
        ControlOutput {
            tau: self.pd(state),
            u: 0.0,
            s: self.s,
            sd: 0.0,
            status: StepStatus::Holding,
        }
    }
}
