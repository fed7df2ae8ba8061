//! The real control law behind [`Controller`]: the core's TOPT law (thesis §6.3.3,
//! [`tracking::Topt`]) for tracking and its path-preserving [`tracking::SafeStop`] for the stop,
//! over the table's path, grid, sets, torque limits and gains, with the robot's dynamics from its
//! URDF ([`crate::app::load_robot`]).
//!
//! Two pieces, because the core controllers borrow what they run on: [`LawInputs`] is the
//! table's path and a [`LawData`], the copies of the table's grid and sets (the table stores
//! them unaligned, the core wants slices), limits, gains, grasp and the robot, owned or
//! borrowed; [`TableLaw`] borrows it and holds the path state `(s, ṡ)`. Everything is
//! allocated in [`LawData::new`]; [`LawData::inputs`] and [`TableLaw`]'s methods allocate
//! nothing, so a motion built off the RT thread ([`crate::motion::Motion`]) becomes a law on
//! it.

use std::borrow::Cow;

use toptrack_core::dynamics::{FrameRef, Robot};
use toptrack_core::grasp::{GraspConstraint, HeldObject, WrenchFacet};
use toptrack_core::path::Path;
use toptrack_core::table::{TablePath, TableView};
use toptrack_core::topp::Interval;
use toptrack_core::tracking::{
    self, DisturbanceObserver, Gains, JointState, PathState, SafeStop, StartRefused, StepOutput,
    SupervisionLimits, Supervisor, TickGrasp, Topt, TorqueBounds, Trip,
};

use crate::controller::{ControlOutput, Controller, JointSample, StepStatus};

/// Which sets the law keeps `ṡ²` in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SetKind {
    /// The table's robust controllable sets (thesis §6.3.2), the normal case.
    Robust,
    /// The nominal controllable sets: the table has no robust sets (planned with R = 0 or by an
    /// old planner); tracking errors are then not accounted for.
    Nominal,
}

/// Why the law cannot be built from a table.
#[derive(Debug, Clone, PartialEq)]
pub enum LawError {
    /// The table's joint count is not the law's `DOF`.
    Dof {
        /// The table's joints.
        table: usize,
        /// The law's.
        law: usize,
    },
    /// The core rejected the table's grid, sets, limits, gains or the period.
    Tracking(tracking::TrackingError),
}

impl core::fmt::Display for LawError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::Dof { table, law } => {
                write!(
                    f,
                    "the table has {table} joints, the law was built for {law}"
                )
            }
            Self::Tracking(e) => write!(f, "the table cannot drive the TOPT law: {e}"),
        }
    }
}

impl std::error::Error for LawError {}

/// What [`TableLaw`] borrows: the table's path and its [`LawData`].
#[derive(Debug, Clone)]
pub struct LawInputs<'t, const DOF: usize> {
    path: TablePath<'t, DOF>,
    data: Cow<'t, LawData<DOF>>,
}

/// A copy of what the law needs from a table besides its path: grid and sets, torque limits,
/// gains, grasp, and the robot model.
#[derive(Debug, Clone)]
pub struct LawData<const DOF: usize> {
    robot: Robot<DOF>,
    grid: Vec<f64>,
    sets: Vec<Interval>,
    set_kind: SetKind,
    bounds: TorqueBounds<DOF>,
    gains: Gains<DOF>,
    /// The table's grasp: the object's frame, the object, the polytope's facets.
    grasp: Option<(FrameRef, HeldObject, Vec<WrenchFacet>)>,
}

impl<'t, const DOF: usize> LawInputs<'t, DOF> {
    /// Copies what the law needs out of `table` ([`LawData::new`]) beside its path.
    ///
    /// # Errors
    /// [`LawError::Dof`] when the table does not have `DOF` joints.
    pub fn new(table: &TableView<'t>, robot: Robot<DOF>) -> Result<Self, LawError> {
        let data = LawData::new(table, robot)?;
        Ok(Self {
            path: path_of(table)?,
            data: Cow::Owned(data),
        })
    }

    /// Which sets are used.
    #[must_use]
    pub fn set_kind(&self) -> SetKind {
        self.data.set_kind
    }

    /// The torque limits.
    #[must_use]
    pub fn bounds(&self) -> &TorqueBounds<DOF> {
        &self.data.bounds
    }

    /// The number of grasp facets the law keeps (0: no grasp).
    #[must_use]
    pub fn grasp_facets(&self) -> usize {
        self.data.grasp.as_ref().map_or(0, |g| g.2.len())
    }

    /// The robot model.
    #[must_use]
    pub fn robot(&self) -> &Robot<DOF> {
        &self.data.robot
    }

    /// The path.
    #[must_use]
    pub const fn path(&self) -> &TablePath<'t, DOF> {
        &self.path
    }
}

/// `table`'s path with `DOF` joints.
fn path_of<'t, const DOF: usize>(table: &TableView<'t>) -> Result<TablePath<'t, DOF>, LawError> {
    table.path::<DOF>().map_err(|_| LawError::Dof {
        table: table.dof(),
        law: DOF,
    })
}

impl<const DOF: usize> LawData<DOF> {
    /// Copies what the law needs out of `table`: robust sets when stored, else the nominal ones
    /// (logged as a warning). Allocates.
    ///
    /// # Errors
    /// [`LawError::Dof`] when the table does not have `DOF` joints.
    pub fn new(table: &TableView<'_>, robot: Robot<DOF>) -> Result<Self, LawError> {
        let dof_err = LawError::Dof {
            table: table.dof(),
            law: DOF,
        };
        let array = |v: toptrack_core::table::F64s<'_>| v.to_array::<DOF>().ok_or(dof_err.clone());
        let limits = table.torque_limits();
        let bounds = TorqueBounds {
            lo: array(limits.lo)?,
            hi: array(limits.hi)?,
        };
        let gains = Gains {
            kp: array(table.kp())?,
            kd: array(table.kd())?,
        };
        let (sets, set_kind) = match table.robust_sets() {
            Some(r) => (r.iter().collect(), SetKind::Robust),
            None => {
                log::warn!(
                    "the table has no robust controllable sets: tracking in the nominal sets \
                     (no margin for tracking errors; re-plan with R > 0 for robust sets)"
                );
                (table.controllable_sets().iter().collect(), SetKind::Nominal)
            }
        };
        Ok(Self {
            robot,
            grid: table.grid().iter().collect(),
            sets,
            set_kind,
            bounds,
            gains,
            grasp: table
                .grasp()
                .map(|g| (g.frame, g.object, g.facets().collect())),
        })
    }

    /// The table's gains `(K_p, K_d)`.
    #[must_use]
    pub const fn gains(&self) -> ([f64; DOF], [f64; DOF]) {
        (self.gains.kp, self.gains.kd)
    }

    /// The law's inputs over `table` (the table this data was copied from): its path and this
    /// data, borrowed. Allocates nothing.
    ///
    /// # Errors
    /// [`LawError::Dof`] when the table does not have `DOF` joints.
    pub fn inputs<'t>(&'t self, table: &TableView<'t>) -> Result<LawInputs<'t, DOF>, LawError> {
        Ok(LawInputs {
            path: path_of(table)?,
            data: Cow::Borrowed(self),
        })
    }
}

type TableTopt<'a, const DOF: usize> = Topt<'a, DOF, TablePath<'a, DOF>, Robot<DOF>>;
type TableStop<'a, const DOF: usize> = SafeStop<'a, DOF, TablePath<'a, DOF>, Robot<DOF>>;

/// The TOPT law over one table: [`Controller::step`] is [`Topt::step`],
/// [`Controller::stop_step`] is [`SafeStop::step`], both with the tick fixed at construction
/// (the runner's period; the `dt` the runner passes is that period).
pub struct TableLaw<'a, const DOF: usize> {
    topt: TableTopt<'a, DOF>,
    stop: TableStop<'a, DOF>,
    robot: &'a Robot<DOF>,
    /// The disturbance observer whose estimate both controllers compensate (`None`: the
    /// thesis's law).
    observer: Option<DisturbanceObserver<DOF>>,
    /// The stamp of the last sample the observer was updated with (a repeated stamp is a
    /// stale sample: the observer skips it).
    observed_stamp_ns: Option<u64>,
    /// The supervision (start check, following-error windows, fallback-run limit;
    /// `None`: none, [`TableLaw::with_supervision`]).
    supervisor: Option<Supervisor<DOF>>,
    /// What the supervision found in the last step.
    trip: Option<Trip>,
    state: PathState,
    s_start: f64,
    /// `p(s_start)`: where the arm must be to start.
    path_start: [f64; DOF],
    /// Whether the "path end outside the terminal set" warning was logged (once per run).
    terminal_miss_logged: bool,
    /// Ticks on which no torque-feasible `u` kept the table's grasp (the object may have
    /// slipped; logged at the first).
    grasp_unmet_ticks: u64,
}

impl<'a, const DOF: usize> TableLaw<'a, DOF> {
    /// The law over `inputs` with tick `dt_s` \[s\] (the runner's period) and, with
    /// `observer_gain` = `Some(K_O)`, the disturbance observer of that bandwidth
    /// (`runner.toml` `[law]`).
    ///
    /// # Errors
    /// [`LawError::Tracking`] when the core rejects the grid, the sets, the limits, the gains,
    /// `dt_s` or the observer gain.
    pub fn new(
        inputs: &'a LawInputs<'_, DOF>,
        dt_s: f64,
        observer_gain: Option<f64>,
    ) -> Result<Self, LawError> {
        let (path, i) = (&inputs.path, &*inputs.data);
        let observer = observer_gain
            .map(|gain| DisturbanceObserver::new(gain, dt_s))
            .transpose()
            .map_err(LawError::Tracking)?;
        let mut topt = Topt::new(path, &i.robot, &i.grid, &i.sets, i.bounds, i.gains, dt_s)
            .map_err(LawError::Tracking)?;
        let mut stop = SafeStop::new(path, &i.robot, &i.grid, &i.sets, i.bounds, i.gains, dt_s)
            .map_err(LawError::Tracking)?;
        if let Some((frame, object, facets)) = &i.grasp {
            let grasp = TickGrasp {
                robot: &i.robot,
                constraint: GraspConstraint {
                    frame: *frame,
                    object,
                    gravity: i.robot.gravity_vector(),
                    facets,
                },
            };
            topt = topt.with_grasp(grasp);
            stop = stop.with_grasp(grasp);
        }
        let s_start = path.s_range().0;
        let path_start = path.eval(s_start).q;
        Ok(Self {
            topt,
            stop,
            robot: &i.robot,
            observer,
            observed_stamp_ns: None,
            supervisor: None,
            trip: None,
            state: PathState {
                s: s_start,
                sd: 0.0,
            },
            s_start,
            path_start,
            terminal_miss_logged: false,
            grasp_unmet_ticks: 0,
        })
    }

    /// The law under supervision with `limits` (`runner.toml` `[watchdog]`): the start check
    /// of [`Controller::check_start`] and the trips of [`Controller::trip`].
    ///
    /// # Errors
    /// [`LawError::Tracking`] when the limits are out of range.
    pub fn with_supervision(mut self, limits: SupervisionLimits<DOF>) -> Result<Self, LawError> {
        self.supervisor = Some(Supervisor::new(limits).map_err(LawError::Tracking)?);
        Ok(self)
    }

    /// Ticks so far on which no torque-feasible `u` kept the table's grasp.
    #[must_use]
    pub const fn grasp_unmet_ticks(&self) -> u64 {
        self.grasp_unmet_ticks
    }

    /// The path state `(s, ṡ)`.
    #[must_use]
    pub const fn path_state(&self) -> PathState {
        self.state
    }

    /// The core's output → the runner's, advancing the path state. The torque handed on is the
    /// unclamped `E u + F` when the core had to clamp it (so that the runner's clamp counts the
    /// tick), else the core's value (equal to within rounding).
    fn apply(&mut self, out: &StepOutput<DOF>, status: StepStatus) -> ControlOutput<DOF> {
        if out.status.grasp_unmet {
            if self.grasp_unmet_ticks == 0 {
                log::warn!(
                    "s = {:.6}: no torque within the limits keeps the held object's wrench in \
                     its polytope (the object may slip); the torque limits decide",
                    self.state.s
                );
            }
            self.grasp_unmet_ticks += 1;
        }
        let tau = if out.status.clamped {
            out.tau_unclamped
        } else {
            out.tau
        };
        let finite = out.u.is_finite()
            && out.next.s.is_finite()
            && out.next.sd.is_finite()
            && tau.iter().all(|t| t.is_finite());
        if !finite {
            return ControlOutput::zero(self.state.s, StepStatus::Failed);
        }
        self.state = out.next;
        ControlOutput {
            tau,
            u: out.u,
            s: out.next.s,
            sd: out.next.sd,
            status,
        }
    }
}

/// One tick of `controller` (TOPT or the stop) from `sample`, with the observer's compensation
/// when it is on: update from a fresh sample (a repeated stamp skips the tick), step, record the
/// torque applied.
fn observed_step<const DOF: usize>(
    observer: &mut Option<DisturbanceObserver<DOF>>,
    observed_stamp_ns: &mut Option<u64>,
    robot: &Robot<DOF>,
    sample: &JointSample<DOF>,
    controller: impl Fn(&JointState<DOF>, &[f64; DOF]) -> StepOutput<DOF>,
) -> StepOutput<DOF> {
    let meas = joint_state(sample);
    let Some(obs) = observer else {
        return controller(&meas, &[0.0; DOF]);
    };
    if *observed_stamp_ns == Some(sample.stamp_ns) {
        obs.skip_tick();
        return controller(&meas, &obs.estimate());
    }
    *observed_stamp_ns = Some(sample.stamp_ns);
    let r = obs.update(robot, &meas);
    let out = controller(&meas, &r);
    obs.record(&out.tau);
    out
}

fn joint_state<const DOF: usize>(m: &JointSample<DOF>) -> JointState<DOF> {
    JointState { q: m.q, qd: m.qd }
}

impl<const DOF: usize> Controller<DOF> for TableLaw<'_, DOF> {
    /// Starts at rest at the beginning of the path, `(s, ṡ) = (s_0, 0)`: tables are planned
    /// from `ṡ_start`, and the runner arms on a robot at rest.
    fn start(&mut self, _state: &JointSample<DOF>) {
        self.state = PathState {
            s: self.s_start,
            sd: 0.0,
        };
        self.terminal_miss_logged = false;
        if let Some(obs) = &mut self.observer {
            obs.reset();
        }
        self.observed_stamp_ns = None;
        self.trip = None;
        if let Some(sup) = &mut self.supervisor {
            sup.reset();
        }
    }

    fn check_start(&self, state: &JointSample<DOF>) -> Result<(), StartRefused> {
        match &self.supervisor {
            Some(sup) => sup.check_start(&state.q, &self.path_start),
            None => Ok(()),
        }
    }

    fn trip(&self) -> Option<Trip> {
        self.trip
    }

    fn step(&mut self, state: &JointSample<DOF>, _dt: f64) -> ControlOutput<DOF> {
        let (topt, path_state) = (&self.topt, self.state);
        let out = observed_step(
            &mut self.observer,
            &mut self.observed_stamp_ns,
            self.robot,
            state,
            |meas, r| topt.step_compensated(&path_state, meas, r),
        );
        self.trip = self.supervisor.as_mut().and_then(|sup| sup.watch(&out));
        let status = if out.status.done {
            if !out.status.in_terminal_set && !self.terminal_miss_logged {
                self.terminal_miss_logged = true;
                log::warn!(
                    "path end reached at ṡ = {:.4} outside the terminal set K_N: braking along the path",
                    out.next.sd
                );
            }
            StepStatus::Finished
        } else if out.status.fallback {
            StepStatus::Fallback
        } else {
            StepStatus::Running
        };
        self.apply(&out, status)
    }

    fn stop_step(&mut self, state: &JointSample<DOF>, _dt: f64) -> ControlOutput<DOF> {
        let (stop, path_state) = (&self.stop, self.state);
        let out = observed_step(
            &mut self.observer,
            &mut self.observed_stamp_ns,
            self.robot,
            state,
            |meas, r| stop.step_compensated(&path_state, meas, r),
        );
        self.trip = self
            .supervisor
            .as_ref()
            .and_then(|sup| sup.watch_stop(&out));
        let status = if out.status.done {
            StepStatus::Holding
        } else if out.status.fallback {
            StepStatus::Fallback
        } else {
            StepStatus::Running
        };
        self.apply(&out, status)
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

    fn sample(q: [f64; 2], qd: [f64; 2]) -> JointSample<2> {
        JointSample {
            q,
            qd,
            ..JointSample::ZERO
        }
    }

    #[test]
    fn builds_from_the_table_with_its_robust_sets_and_limits() {
        let t = TableView::parse(TABLE).unwrap();
        let inputs = LawInputs::<2>::new(&t, robot()).unwrap();
        assert_eq!(inputs.set_kind(), SetKind::Robust);
        assert_eq!(inputs.bounds().hi, [20.0, 6.0]);
        assert_eq!(inputs.robot().model_hash(), *t.model_hash());
        let e = LawInputs::<3>::new(
            &t,
            Robot::new([inputs.robot().segments()[0]; 3], [0.0; 3]).unwrap(),
        );
        assert_eq!(e.unwrap_err(), LawError::Dof { table: 2, law: 3 });
        assert!(matches!(
            TableLaw::new(&inputs, 0.0, None),
            Err(LawError::Tracking(
                tracking::TrackingError::InvalidParameter
            ))
        ));
    }

    #[test]
    fn first_step_accelerates_from_rest_on_the_path() {
        let t = TableView::parse(TABLE).unwrap();
        let inputs = LawInputs::<2>::new(&t, robot()).unwrap();
        let mut law = TableLaw::new(&inputs, 1e-3, None).unwrap();
        let q0 = inputs.path().eval(0.0).q;
        law.start(&sample(q0, [0.0; 2]));
        let out = law.step(&sample(q0, [0.0; 2]), 1e-3);
        assert_eq!(out.status, StepStatus::Running, "{out:?}");
        assert!(out.u > 0.0 && out.sd > 0.0 && out.s > 0.0, "{out:?}");
        assert_eq!(law.path_state().sd, out.sd);
        // The stop from rest holds at once: ṡ = 0 → Holding, u = 0.
        let mut held = TableLaw::new(&inputs, 1e-3, None).unwrap();
        held.start(&sample(q0, [0.0; 2]));
        let hold = held.stop_step(&sample(q0, [0.0; 2]), 1e-3);
        assert_eq!(
            (hold.status, hold.u, hold.s, hold.sd),
            (StepStatus::Holding, 0.0, 0.0, 0.0)
        );
    }

    #[test]
    fn non_finite_measurement_fails_without_moving_the_path_state() {
        let t = TableView::parse(TABLE).unwrap();
        let inputs = LawInputs::<2>::new(&t, robot()).unwrap();
        let mut law = TableLaw::new(&inputs, 1e-3, None).unwrap();
        let q0 = inputs.path().eval(0.0).q;
        law.start(&sample(q0, [0.0; 2]));
        let _ = law.step(&sample(q0, [0.0; 2]), 1e-3);
        let before = law.path_state();
        let out = law.step(&sample([f64::NAN, 0.0], [0.0; 2]), 1e-3);
        assert_eq!(out.status, StepStatus::Failed);
        assert_eq!(out.tau, [0.0; 2]);
        assert_eq!(law.path_state(), before);
        let out = law.stop_step(&sample(q0, [f64::INFINITY, 0.0]), 1e-3);
        assert_eq!(out.status, StepStatus::Failed);
    }

    #[test]
    fn supervision_refuses_a_far_start_and_trips_on_a_following_error() {
        let t = TableView::parse(TABLE).unwrap();
        let inputs = LawInputs::<2>::new(&t, robot()).unwrap();
        let limits = SupervisionLimits {
            joint_window_rad: [0.3, 0.3],
            norm_window_rad: 0.3,
            max_fallback_ticks: 100,
            start_tolerance_rad: 0.1,
        };
        let mut law = TableLaw::new(&inputs, 1e-3, Some(50.0))
            .unwrap()
            .with_supervision(limits)
            .unwrap();
        let q0 = inputs.path().eval(0.0).q;
        assert_eq!(law.check_start(&sample(q0, [0.0; 2])), Ok(()));
        let far = [q0[0], q0[1] + 0.5];
        let refused = law.check_start(&sample(far, [0.0; 2])).unwrap_err();
        assert_eq!(refused.joint, 1);
        assert!((refused.norm_rad - 0.5).abs() < 1e-12, "{refused:?}");
        law.start(&sample(q0, [0.0; 2]));
        let _ = law.step(&sample(q0, [0.0; 2]), 1e-3);
        assert_eq!(law.trip(), None);
        let _ = law.step(&sample(far, [0.0; 2]), 1e-3);
        assert!(
            matches!(law.trip(), Some(Trip::JointError { joint: 1, .. })),
            "{:?}",
            law.trip()
        );
        // The stop allows twice the window: 0.5 < 0.6.
        let _ = law.stop_step(&sample(far, [0.0; 2]), 1e-3);
        assert_eq!(law.trip(), None);
        let farther = [q0[0], q0[1] + 0.7];
        let _ = law.stop_step(&sample(farther, [0.0; 2]), 1e-3);
        assert!(law.trip().is_some());
        // Out-of-range limits are refused.
        let bad = SupervisionLimits {
            norm_window_rad: -1.0,
            ..limits
        };
        assert!(
            TableLaw::new(&inputs, 1e-3, None)
                .unwrap()
                .with_supervision(bad)
                .is_err()
        );
    }
}
