//! Path-preserving safe stop: decelerate along the path as hard as the torque bounds allow
//! under the computed-torque controller, then hold position on the path (ARCHITECTURE.md,
//! rt-runner watchdog).
//!
//! The lowest admissible `u` is taken: `max(u_lo, −ṡ/dt)` (the torque-feasible lower end, but
//! not below what stops within this tick), kept under the upper end of the set interval
//! `(K_hi,j − x)/(2δ)`. The sets' *lower* ends are not imposed: they are the velocities from
//! which the path can still be *finished*; a stop between gridpoints is a rest state from which
//! holding is all that is asked (at `ṡ = 0` the computed torque is `g(q)` plus PD terms).

use super::set_tracking::{SetTracking, TickGrasp};
use super::{
    Gains, JointState, PathState, StepOutput, StepStatus, TorqueBounds, TrackingDynamics,
    TrackingError, clip,
};
use crate::path::Path;
use crate::topp::Interval;

/// The safe-stop controller. [`SafeStop::step`] sets `status.done` once the path velocity is
/// zero: from then on it holds (`u = 0`, `ṡ = 0`, `τ = F` of the computed torque, clamped).
pub struct SafeStop<'a, const DOF: usize, P, D> {
    inputs: SetTracking<'a, DOF, P, D>,
}

impl<'a, const DOF: usize, P: Path<DOF>, D: TrackingDynamics<DOF>> SafeStop<'a, DOF, P, D> {
    /// Same inputs as [`super::Topt::new`], same checks.
    pub fn new(
        path: &'a P,
        dynamics: &'a D,
        grid: &'a [f64],
        k: &'a [Interval],
        bounds: TorqueBounds<DOF>,
        gains: Gains<DOF>,
        dt_s: f64,
    ) -> Result<Self, TrackingError> {
        let inputs = SetTracking::new(path, dynamics, grid, k, bounds, gains, dt_s)?;
        Ok(SafeStop { inputs })
    }

    /// The stop keeping `grasp` too, as [`super::Topt::with_grasp`]: the deceleration is the
    /// strongest that keeps the object's wrench in its polytope where one does.
    pub fn with_grasp(mut self, grasp: TickGrasp<'a, DOF>) -> Self {
        self.inputs.grasp = Some(grasp);
        self
    }

    /// One tick: the strongest admissible deceleration while `ṡ > 0`, then hold.
    /// `status.fallback` when no `u` met the torque bounds and the set's upper end (then
    /// `u = clip(−ṡ/dt, u_lo, u_hi)`); `status.done` when at rest after the tick.
    ///
    /// The path ends at `s_N`: a stop that starts at or beyond it holds at once at `p(s_N)`
    /// with `ṡ = 0` (computed torque toward `p(s_N)` at rest, not along the tangent extrapolated
    /// past the end), and a deceleration that would carry `s` past `s_N` ends there, at rest.
    pub fn step(&self, state: &PathState, meas: &JointState<DOF>) -> StepOutput<DOF> {
        self.step_compensated(state, meas, &[0.0; DOF])
    }

    /// [`Self::step`] with the computed torque compensating the unmodelled joint torque
    /// `disturbance` (as [`super::Topt::step_compensated`]).
    pub fn step_compensated(
        &self,
        state: &PathState,
        meas: &JointState<DOF>,
        disturbance: &[f64; DOF],
    ) -> StepOutput<DOF> {
        let s_end = self.inputs.s_end();
        let state = &if state.s >= s_end {
            PathState { s: s_end, sd: 0.0 }
        } else {
            *state
        };
        let sd = state.sd.max(0.0);
        let tick = self.inputs.intervals(state, sd, meas, disturbance);
        let dt_s = self.inputs.dt_s;
        let mut status = StepStatus {
            grasp_unmet: tick.grasp_unmet,
            ..StepStatus::default()
        };
        let (u, next) = if sd > 0.0 {
            let (u_lo, u_hi) = tick.torque;
            let (_, r_hi) = tick.set;
            let u_stop = -sd / dt_s;
            let lo = u_lo.max(u_stop);
            let hi = u_hi.min(r_hi);
            let u = if lo <= hi {
                lo
            } else {
                status.fallback = true;
                clip(u_stop, u_lo, u_hi)
            };
            let mut next = state.advance(u, dt_s);
            if u <= u_stop {
                // To rest within the tick: exactly, not `ṡ + (−ṡ/dt) dt` to rounding.
                next.sd = 0.0;
            }
            if next.s >= s_end {
                (u, PathState { s: s_end, sd: 0.0 })
            } else {
                (u, next)
            }
        } else {
            (
                0.0,
                PathState {
                    s: state.s,
                    sd: 0.0,
                },
            )
        };
        status.done = next.sd <= 0.0;
        StepOutput::with_torque(&tick.ct, &self.inputs.bounds, u, next, status)
    }
}

#[cfg(test)]
#[allow(clippy::panic, clippy::needless_range_loop)] // tests fail by panicking
mod tests {
    extern crate std;
    use super::super::test_support::{G, GRID, TwoMasses, on_path, path};
    use super::*;

    #[test]
    fn stops_with_the_strongest_deceleration_then_holds() {
        let p = path();
        let k = [Interval::new(0.0, 100.0); 5];
        let b = TorqueBounds::symmetric([5.0, 80.0]);
        let stop = SafeStop::new(
            &p,
            &TwoMasses,
            &GRID,
            &k,
            b,
            Gains::uniform(900.0, 60.0),
            1e-3,
        )
        .unwrap_or_else(|e| std::panic!("{e}"));
        let mut state = PathState { s: 0.2, sd: 2.0 };
        let mut ticks = 0;
        let mut last = None;
        while ticks < 10_000 {
            let out = stop.step(&state, &on_path(&p, &state));
            assert!(!out.status.clamped && !out.status.fallback, "{out:?}");
            if !out.status.done {
                // Some joint is at a torque bound, or the stop completes within the tick.
                let at_bound = (b.ratio(&out.tau) - 1.0).abs() < 1e-9;
                assert!(at_bound || out.next.sd == 0.0, "{out:?}");
            }
            state = out.next;
            ticks += 1;
            if out.status.done {
                last = Some(out);
                break;
            }
        }
        let out = last.unwrap_or_else(|| std::panic!("never stopped"));
        assert!(state.s < 1.0 && state.sd == 0.0);
        // Holding: the gravity torque of joint 1, u = 0.
        let hold = stop.step(&state, &on_path(&p, &state));
        assert_eq!(hold.u, 0.0);
        assert_eq!(hold.next, state);
        assert!((hold.tau[1] - 2.0 * G).abs() < 1e-9 && hold.tau[0].abs() < 1e-12);
        assert!(out.status.done && hold.status.done);
    }

    /// A stop requested at or after `s_N` never commands motion beyond `p(s_N)`: the path state
    /// stays at `s_N` with `ṡ = 0`, and with the robot at rest at `p(s_N)` the torque is the
    /// holding torque there (gravity only: no tracking term along an extrapolated tangent).
    #[test]
    fn a_stop_at_or_past_the_path_end_holds_at_the_end() {
        let p = path();
        let k = [Interval::new(0.0, 100.0); 5];
        let stop = SafeStop::new(
            &p,
            &TwoMasses,
            &GRID,
            &k,
            TorqueBounds::symmetric([50.0, 80.0]),
            Gains::uniform(900.0, 60.0),
            1e-3,
        )
        .unwrap_or_else(|e| std::panic!("{e}"));
        let at_end = on_path(&p, &PathState { s: 1.0, sd: 0.0 });
        for s in [1.0, 1.0 + 1e-9, 1.05] {
            for sd in [0.0, 0.5, 2.0] {
                let state = PathState { s, sd };
                let out = stop.step(&state, &at_end);
                assert_eq!(out.next, PathState { s: 1.0, sd: 0.0 }, "{state:?}");
                assert!(out.status.done && !out.status.clamped, "{state:?}: {out:?}");
                assert!(out.tau[0].abs() < 1e-12, "{state:?}: {out:?}");
                assert!((out.tau[1] - 2.0 * G).abs() < 1e-9, "{state:?}: {out:?}");
            }
        }
        // A stop started just before the end that cannot brake within it ends at s_N, at rest.
        let state = PathState {
            s: 1.0 - 1e-4,
            sd: 2.0,
        };
        let out = stop.step(&state, &on_path(&p, &state));
        assert_eq!(out.next, PathState { s: 1.0, sd: 0.0 });
    }
}
