//! Supervision of a tracking run (issue 17 item 4): one rule for the runner and `simulate`.
//!
//! The thesis's guarantee (§6.3, Conjecture 1) holds while the tracking error stays inside the
//! radius the robust sets were computed for and the model is right. When either fails the law
//! degrades ([`super::Topt::step`]'s fallback) but cannot know how far the arm is from the
//! path it was promised. Three checks decide that the run is lost, all on quantities the law
//! already computes:
//!
//! * **start**: the arm must start at the path, `‖q − p(s_0)‖ ≤ start tolerance`
//!   ([`Supervisor::check_start`]); otherwise the run is refused before any torque is sent
//!   (move the arm to `p(s_0)` first);
//! * **following error**: `|e_j| ≤ window_j` for every joint and `‖e‖ ≤ window` at every tick,
//!   `e = q − p(s)` ([`super::StepOutput::error`]);
//! * **fallback run**: at most `max_fallback_ticks` consecutive ticks whose torque-feasible
//!   interval missed the set interval ([`super::StepStatus::fallback`]): a law that has left
//!   the sets for that long no longer steers by them.
//!
//! A tripped check ([`Trip`]) ends tracking with the path-preserving stop
//! ([`super::SafeStop`]), then a hold, then the safe state. During the stop the following
//! error is watched against [`STOP_WINDOW_FACTOR`] times the window
//! ([`Supervisor::watch_stop`]): a stop that cannot hold the arm near the path goes to the
//! safe state at once.

use core::fmt;

use super::{StepOutput, TrackingError};

/// Default following-error window on `‖e‖` (and on each `|e_j|`) \[rad\]: ten times the
/// thesis scenario's initial error (norm 0.1 rad, Table 6.1), which TOPT never exceeds on the
/// exact model (max 0.100 rad). An unmodelled 1 kg at the flange under R = 0.5 reaches
/// 0.78 rad and is still followed back; 2 kg (2.16 rad) and 5 kg (3.05 rad) trip it (README,
/// "Supervision").
pub const DEFAULT_FOLLOWING_ERROR_RAD: f64 = 1.0;

/// Default start tolerance on `‖q − p(s_0)‖` \[rad\]: twice the thesis scenario's initial error
/// norm (0.1 rad), so the thesis's experiment starts and an arm 0.5 rad off the path does not.
pub const DEFAULT_START_TOLERANCE_RAD: f64 = 0.2;

/// Default limit on consecutive fallback ticks: 500 ticks (0.5 s at 1 ms, half the thesis
/// scenario's duration). The following-error window is the primary check; this one catches a
/// law that stays outside its sets without the error growing (e.g. stuck near rest, never
/// finishing). Measured on the thesis scenario (R = 0.5, observer on): the longest run is 3
/// ticks for TOPT on the exact model (59 for Online Scaling); with an unmodelled payload TOPT
/// finishes at 0.26 rad (0.5 kg) and 0.78 rad (1 kg) after runs of 205 and 249 ticks near the
/// path end, runs that a tighter limit would stop although the arm is on the path (README,
/// "Supervision").
pub const DEFAULT_MAX_FALLBACK_TICKS: u32 = 500;

/// During the path-preserving stop the following error may grow to this factor times the
/// window before the stop is abandoned for the safe state: the stop brakes as hard as the
/// torque limits allow, which itself costs tracking error, but an arm that keeps drifting
/// away from the path it is stopping on is not held by it. Measured on the thesis scenario:
/// with an unmodelled 2 kg the stop holds (max error 1.41 rad); with 5 kg the arm cannot carry
/// the load within its torque limits and falls (2.8 rad off at the end when the stop is let
/// run), so the brakes must take it.
pub const STOP_WINDOW_FACTOR: f64 = 2.0;

/// Largest window or tolerance accepted \[rad\] (a window beyond a few turns checks nothing).
pub const MAX_WINDOW_RAD: f64 = 100.0;

/// Largest fallback-run limit accepted (10 s at 1 ms).
pub const MAX_FALLBACK_TICKS: u32 = 10_000;

/// The supervision's limits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SupervisionLimits<const DOF: usize> {
    /// Per joint: the largest `|e_j| = |q_j − p_j(s)|` \[rad\].
    pub joint_window_rad: [f64; DOF],
    /// The largest `‖e‖₂` \[rad\].
    pub norm_window_rad: f64,
    /// The largest number of consecutive fallback ticks.
    pub max_fallback_ticks: u32,
    /// The largest `‖q − p(s_0)‖₂` at the start \[rad\].
    pub start_tolerance_rad: f64,
}

impl<const DOF: usize> Default for SupervisionLimits<DOF> {
    /// [`DEFAULT_FOLLOWING_ERROR_RAD`] on every joint and on the norm,
    /// [`DEFAULT_MAX_FALLBACK_TICKS`], [`DEFAULT_START_TOLERANCE_RAD`].
    fn default() -> Self {
        Self {
            joint_window_rad: [DEFAULT_FOLLOWING_ERROR_RAD; DOF],
            norm_window_rad: DEFAULT_FOLLOWING_ERROR_RAD,
            max_fallback_ticks: DEFAULT_MAX_FALLBACK_TICKS,
            start_tolerance_rad: DEFAULT_START_TOLERANCE_RAD,
        }
    }
}

impl<const DOF: usize> SupervisionLimits<DOF> {
    /// The defaults for a table whose robust sets were derived to cover a tracking error
    /// `‖e‖ ≤ error_radius_rad` (`plan --error-radius`, issue 17 item 3): the windows on every
    /// joint and on the norm and the start tolerance at that radius, where the plan's guarantee
    /// ends; the fallback limit [`DEFAULT_MAX_FALLBACK_TICKS`]. A radius that is not in
    /// `(0, MAX_WINDOW_RAD]` (a table that covers a payload only) gives [`Self::default`].
    pub fn covering(error_radius_rad: f64) -> Self {
        if !(error_radius_rad > 0.0 && error_radius_rad <= MAX_WINDOW_RAD) {
            return Self::default();
        }
        Self {
            joint_window_rad: [error_radius_rad; DOF],
            norm_window_rad: error_radius_rad,
            max_fallback_ticks: DEFAULT_MAX_FALLBACK_TICKS,
            start_tolerance_rad: error_radius_rad,
        }
    }

    /// Every window and the tolerance finite in `(0, MAX_WINDOW_RAD]`, the fallback limit in
    /// `1..=MAX_FALLBACK_TICKS`.
    ///
    /// # Errors
    /// [`TrackingError::InvalidParameter`] otherwise.
    pub fn validate(&self) -> Result<(), TrackingError> {
        let window_ok = |w: f64| w > 0.0 && w <= MAX_WINDOW_RAD;
        let ok = self.joint_window_rad.iter().all(|&w| window_ok(w))
            && window_ok(self.norm_window_rad)
            && window_ok(self.start_tolerance_rad)
            && (1..=MAX_FALLBACK_TICKS).contains(&self.max_fallback_ticks);
        if ok {
            Ok(())
        } else {
            Err(TrackingError::InvalidParameter)
        }
    }
}

/// Why supervision ended tracking.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Trip {
    /// `|e_j|` left its window.
    JointError {
        /// The joint (0-based).
        joint: usize,
        /// `e_j = q_j − p_j(s)` \[rad\].
        error_rad: f64,
        /// Its window \[rad\].
        window_rad: f64,
    },
    /// `‖e‖` left its window.
    ErrorNorm {
        /// `‖e‖₂` \[rad\].
        norm_rad: f64,
        /// The window \[rad\].
        window_rad: f64,
    },
    /// Too many consecutive fallback ticks.
    FallbackRun {
        /// Consecutive fallback ticks.
        ticks: u32,
    },
}

impl Trip {
    /// A short machine-readable kind (`following_error`, `fallback_run`) for reports.
    #[must_use]
    pub const fn kind(&self) -> &'static str {
        match self {
            Self::JointError { .. } | Self::ErrorNorm { .. } => "following_error",
            Self::FallbackRun { .. } => "fallback_run",
        }
    }
}

impl fmt::Display for Trip {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Self::JointError {
                joint,
                error_rad,
                window_rad,
            } => write!(
                f,
                "following error: joint {joint} is {error_rad:.4} rad off the path (window \
                 ±{window_rad} rad)"
            ),
            Self::ErrorNorm {
                norm_rad,
                window_rad,
            } => write!(
                f,
                "following error: ‖q − p(s)‖ = {norm_rad:.4} rad (window {window_rad} rad)"
            ),
            Self::FallbackRun { ticks } => write!(
                f,
                "the law left its robust sets for {ticks} consecutive ticks (fallback limit)"
            ),
        }
    }
}

/// The arm is too far from the path's start to begin.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StartRefused {
    /// The joint with the largest `|q_j − p_j(s_0)|` (0-based).
    pub joint: usize,
    /// Its error `q_j − p_j(s_0)` \[rad\].
    pub joint_error_rad: f64,
    /// `‖q − p(s_0)‖₂` \[rad\].
    pub norm_rad: f64,
    /// The start tolerance \[rad\].
    pub tolerance_rad: f64,
}

impl fmt::Display for StartRefused {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "the arm is {:.4} rad from the path's start p(s_0) (start tolerance {} rad; joint \
             {} is {:.4} rad off): move it to p(s_0) first",
            self.norm_rad, self.tolerance_rad, self.joint, self.joint_error_rad
        )
    }
}

/// The supervision's state: the limits and the current fallback run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Supervisor<const DOF: usize> {
    limits: SupervisionLimits<DOF>,
    fallback_run: u32,
}

impl<const DOF: usize> Supervisor<DOF> {
    /// A supervisor with `limits`.
    ///
    /// # Errors
    /// [`TrackingError::InvalidParameter`] when [`SupervisionLimits::validate`] fails.
    pub fn new(limits: SupervisionLimits<DOF>) -> Result<Self, TrackingError> {
        limits.validate()?;
        Ok(Self {
            limits,
            fallback_run: 0,
        })
    }

    /// The limits.
    #[must_use]
    pub const fn limits(&self) -> &SupervisionLimits<DOF> {
        &self.limits
    }

    /// For a new run: the fallback run back to zero.
    pub fn reset(&mut self) {
        self.fallback_run = 0;
    }

    /// Whether tracking may begin at `q` on a path starting at `p0 = p(s_0)`: refused when
    /// `‖q − p0‖` exceeds the start tolerance (or is not a number).
    ///
    /// # Errors
    /// [`StartRefused`] naming the worst joint.
    pub fn check_start(&self, q: &[f64; DOF], p0: &[f64; DOF]) -> Result<(), StartRefused> {
        let (mut joint, mut worst, mut sq) = (0, 0.0_f64, 0.0);
        for (j, (a, b)) in q.iter().zip(p0).enumerate() {
            let e = a - b;
            sq += e * e;
            if !at_most(libm::fabs(e), libm::fabs(worst)) {
                (joint, worst) = (j, e);
            }
        }
        let norm = libm::sqrt(sq);
        if norm <= self.limits.start_tolerance_rad {
            Ok(())
        } else {
            Err(StartRefused {
                joint,
                joint_error_rad: worst,
                norm_rad: norm,
                tolerance_rad: self.limits.start_tolerance_rad,
            })
        }
    }

    /// One tracking tick's output: the first check it trips, if any. A NaN error trips.
    pub fn watch(&mut self, out: &StepOutput<DOF>) -> Option<Trip> {
        if out.status.fallback {
            self.fallback_run = self.fallback_run.saturating_add(1);
        } else {
            self.fallback_run = 0;
        }
        self.error_trip(out, 1.0).or({
            if self.fallback_run > self.limits.max_fallback_ticks {
                Some(Trip::FallbackRun {
                    ticks: self.fallback_run,
                })
            } else {
                None
            }
        })
    }

    /// One tick of the path-preserving stop: a following error beyond [`STOP_WINDOW_FACTOR`]
    /// times the windows trips (the stop goes to the safe state); fallback ticks are expected
    /// while braking as hard as the limits allow and are not counted.
    #[must_use]
    pub fn watch_stop(&self, out: &StepOutput<DOF>) -> Option<Trip> {
        self.error_trip(out, STOP_WINDOW_FACTOR)
    }

    fn error_trip(&self, out: &StepOutput<DOF>, factor: f64) -> Option<Trip> {
        for (joint, (&e, &w)) in out
            .error
            .iter()
            .zip(&self.limits.joint_window_rad)
            .enumerate()
        {
            let window_rad = w * factor;
            if !at_most(libm::fabs(e), window_rad) {
                return Some(Trip::JointError {
                    joint,
                    error_rad: e,
                    window_rad,
                });
            }
        }
        let window_rad = self.limits.norm_window_rad * factor;
        if !at_most(out.error_norm, window_rad) {
            return Some(Trip::ErrorNorm {
                norm_rad: out.error_norm,
                window_rad,
            });
        }
        None
    }
}

/// `value ≤ bound`, false when either is NaN: a NaN error trips every check.
fn at_most(value: f64, bound: f64) -> bool {
    value <= bound
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::panic)] // tests fail by panicking
mod tests {
    extern crate std;
    use std::string::ToString;

    use super::*;
    use crate::tracking::{PathState, StepStatus};

    fn output(error: [f64; 2], fallback: bool) -> StepOutput<2> {
        StepOutput {
            tau: [0.0; 2],
            tau_unclamped: [0.0; 2],
            u: 0.0,
            u_path: 0.0,
            next: PathState { s: 0.0, sd: 0.0 },
            error,
            error_norm: libm::sqrt(error[0] * error[0] + error[1] * error[1]),
            status: StepStatus {
                fallback,
                ..StepStatus::default()
            },
        }
    }

    fn limits() -> SupervisionLimits<2> {
        SupervisionLimits {
            joint_window_rad: [0.3, 0.5],
            norm_window_rad: 0.6,
            max_fallback_ticks: 3,
            start_tolerance_rad: 0.2,
        }
    }

    #[test]
    fn a_covered_error_radius_sets_the_windows_and_the_start_tolerance() {
        let c = SupervisionLimits::<2>::covering(0.05);
        assert_eq!(
            (c.joint_window_rad, c.norm_window_rad, c.start_tolerance_rad),
            ([0.05; 2], 0.05, 0.05)
        );
        assert_eq!(c.max_fallback_ticks, DEFAULT_MAX_FALLBACK_TICKS);
        assert!(c.validate().is_ok());
        // A payload-only table (E = 0), or nonsense: the defaults.
        for e in [0.0, -1.0, f64::NAN, 2.0 * MAX_WINDOW_RAD] {
            assert_eq!(
                SupervisionLimits::<2>::covering(e),
                SupervisionLimits::default()
            );
        }
    }

    #[test]
    fn each_window_trips_exactly_beyond_its_bound() {
        let mut s = Supervisor::new(limits()).unwrap();
        assert_eq!(s.watch(&output([0.3, -0.5], false)), None, "on the bound");
        assert_eq!(
            s.watch(&output([-0.31, 0.0], false)),
            Some(Trip::JointError {
                joint: 0,
                error_rad: -0.31,
                window_rad: 0.3
            })
        );
        assert!(matches!(
            s.watch(&output([0.0, 0.51], false)),
            Some(Trip::JointError { joint: 1, .. })
        ));
        // Both joints inside their windows, the norm (0.583…) inside 0.6; then 0.29/0.55 → 0.622.
        assert_eq!(s.watch(&output([0.29, 0.5], false)), None);
        let mut tight = limits();
        tight.joint_window_rad = [0.5, 0.6];
        let mut s = Supervisor::new(tight).unwrap();
        assert!(matches!(
            s.watch(&output([0.29, 0.55], false)),
            Some(Trip::ErrorNorm { window_rad, .. }) if window_rad == 0.6
        ));
        assert!(
            s.watch(&output([f64::NAN, 0.0], false)).is_some(),
            "NaN trips"
        );
    }

    #[test]
    fn only_consecutive_fallback_ticks_count() {
        let mut s = Supervisor::new(limits()).unwrap();
        for _ in 0..3 {
            assert_eq!(s.watch(&output([0.0; 2], true)), None);
        }
        assert_eq!(
            s.watch(&output([0.0; 2], false)),
            None,
            "a good tick resets"
        );
        for _ in 0..3 {
            assert_eq!(s.watch(&output([0.0; 2], true)), None);
        }
        assert_eq!(
            s.watch(&output([0.0; 2], true)),
            Some(Trip::FallbackRun { ticks: 4 })
        );
        s.reset();
        for _ in 0..3 {
            assert_eq!(
                s.watch(&output([0.0; 2], true)),
                None,
                "reset clears the run"
            );
        }
    }

    #[test]
    fn the_stop_allows_twice_the_window_and_ignores_fallback() {
        let s = Supervisor::new(limits()).unwrap();
        assert_eq!(s.watch_stop(&output([0.59, 0.0], true)), None);
        assert!(matches!(
            s.watch_stop(&output([0.61, 0.0], true)),
            Some(Trip::JointError { window_rad, .. }) if window_rad == 0.6
        ));
    }

    #[test]
    fn the_start_is_refused_beyond_the_tolerance_naming_the_worst_joint() {
        let s = Supervisor::new(limits()).unwrap();
        assert_eq!(s.check_start(&[1.1, -0.9], &[1.0, -1.0]), Ok(()));
        let refused = s.check_start(&[1.0, -1.25], &[1.1, -1.0]).unwrap_err();
        assert_eq!(refused.joint, 1);
        assert!((refused.joint_error_rad + 0.25).abs() < 1e-12);
        assert!((refused.norm_rad - libm::sqrt(0.01 + 0.0625)).abs() < 1e-12);
        assert!(refused.to_string().contains("move it to p(s_0) first"));
        assert!(s.check_start(&[f64::NAN, 0.0], &[0.0; 2]).is_err());
    }

    #[test]
    fn limits_out_of_range_are_refused() {
        let bad = [
            SupervisionLimits {
                norm_window_rad: 0.0,
                ..limits()
            },
            SupervisionLimits {
                joint_window_rad: [f64::NAN, 1.0],
                ..limits()
            },
            SupervisionLimits {
                start_tolerance_rad: f64::INFINITY,
                ..limits()
            },
            SupervisionLimits {
                max_fallback_ticks: 0,
                ..limits()
            },
            SupervisionLimits {
                max_fallback_ticks: MAX_FALLBACK_TICKS + 1,
                ..limits()
            },
        ];
        for l in bad {
            assert_eq!(
                Supervisor::new(l).unwrap_err(),
                TrackingError::InvalidParameter,
                "{l:?}"
            );
        }
        assert!(Supervisor::<6>::new(SupervisionLimits::default()).is_ok());
    }
}
