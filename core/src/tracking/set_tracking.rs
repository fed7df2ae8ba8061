//! What the two set-based controllers, [`super::Topt`] and [`super::SafeStop`], share: their
//! inputs, checked once, and steps 1–4 of their tick (ARCHITECTURE.md "The TOPT control law"):
//! the computed torque at the path point, its torque-feasible interval of `u`, and the
//! interval of `u` that steers `x` into the next set over the remaining distance, and with a
//! grasp the interval of `u` that keeps the held object's wrench in its polytope.

use super::{
    ComputedTorque, Gains, JointState, PathState, TorqueBounds, TrackingDynamics, TrackingError,
    next_gridpoint, set_interval, validate,
};
use crate::dynamics::Robot;
use crate::grasp::{CommandedMotion, GraspConstraint};
use crate::path::Path;
use crate::topp::Interval;

/// A grasp a set-based controller keeps every tick: the constraint and the robot's kinematics
/// (the model holding the object; [`GraspConstraint::robot_holding`]).
#[derive(Debug, Clone, Copy)]
pub struct TickGrasp<'a, const DOF: usize> {
    /// The robot whose frame kinematics place the object.
    pub robot: &'a Robot<DOF>,
    /// The grasp.
    pub constraint: GraspConstraint<'a>,
}

/// The path, the nominal model, the grid `s_0 < … < s_N` with one set `K_i` per gridpoint,
/// the torque bounds, the gains and the tick of a set-based controller.
pub(super) struct SetTracking<'a, const DOF: usize, P, D> {
    path: &'a P,
    dynamics: &'a D,
    grid: &'a [f64],
    k: &'a [Interval],
    /// Torque bounds.
    pub(super) bounds: TorqueBounds<DOF>,
    gains: Gains<DOF>,
    /// Tick \[s\].
    pub(super) dt_s: f64,
    /// The grasp kept, if any.
    pub(super) grasp: Option<TickGrasp<'a, DOF>>,
}

/// Steps 1–4 of one tick.
pub(super) struct TickIntervals<const DOF: usize> {
    /// `τ(u) = E u + F` at the measured state (thesis Eq. 6.5/6.6).
    pub(super) ct: ComputedTorque<DOF>,
    /// The torque-feasible `(u_lo, u_hi)` (empty when `u_lo > u_hi`), narrowed to the `u` that
    /// keep the grasp when some of them do.
    pub(super) torque: (f64, f64),
    /// A grasp is kept and no torque-feasible `u` keeps it: `torque` is then the one point of
    /// least slip ([`GraspConstraint::least_violation`]).
    pub(super) grasp_unmet: bool,
    /// `((K_lo,j − x)/(2δ), (K_hi,j − x)/(2δ))` toward the next gridpoint j (thesis Eq. 6.13).
    pub(super) set: (f64, f64),
}

impl<'a, const DOF: usize, P: Path<DOF>, D: TrackingDynamics<DOF>> SetTracking<'a, DOF, P, D> {
    /// Checks the grid (≥ 2 finite, strictly increasing), `k.len() == grid.len()` and
    /// `lo ≤ hi` for every set, the bounds, `dt_s > 0` and finite gains.
    pub(super) fn new(
        path: &'a P,
        dynamics: &'a D,
        grid: &'a [f64],
        k: &'a [Interval],
        bounds: TorqueBounds<DOF>,
        gains: Gains<DOF>,
        dt_s: f64,
    ) -> Result<Self, TrackingError> {
        validate(grid, k, &bounds, &gains, dt_s)?;
        Ok(SetTracking {
            path,
            dynamics,
            grid,
            k,
            bounds,
            gains,
            dt_s,
            grasp: None,
        })
    }

    /// The end of the grid `s_N`.
    pub(super) fn s_end(&self) -> f64 {
        self.grid.last().copied().unwrap_or(1.0)
    }

    /// The terminal set `K_N`.
    pub(super) fn terminal(&self) -> Interval {
        self.k.last().copied().unwrap_or(Interval::ZERO)
    }

    /// Steps 1–4 at the path state `state` and the measured joint state `meas`, the computed
    /// torque taken at path velocity `sd`: `e = q − p(s)`, `ė = q̇ − p'(s) ṡ` at `s` clamped
    /// into the path's range, `τ(u) = E u + F`, its torque-feasible interval, and the set
    /// interval of the next gridpoint for `x = state.x()`; the computed torque compensates the
    /// unmodelled torque `disturbance` ([`ComputedTorque::compensate`]; zero: none).
    #[inline]
    pub(super) fn intervals(
        &self,
        state: &PathState,
        sd: f64,
        meas: &JointState<DOF>,
        disturbance: &[f64; DOF],
    ) -> TickIntervals<DOF> {
        let (s0, s1) = self.path.s_range();
        let pt = self.path.eval(state.s.max(s0).min(s1));
        let mut ct = ComputedTorque::new(self.dynamics, &self.gains, &pt, sd, meas);
        ct.compensate(disturbance);
        let mut torque = ct.feasible_u(&self.bounds);
        let (j, delta) = next_gridpoint(self.grid, state.s, state.sd, self.dt_s);
        let k_j = self.k.get(j).copied().unwrap_or(Interval::ZERO);
        let set = set_interval(k_j, state.x(), delta);
        let mut grasp_unmet = false;
        if let Some(g) = &self.grasp {
            let c = &g.constraint;
            let motion = CommandedMotion {
                q: meas.q,
                qd: meas.qd,
                dq_du: ct.dq_du,
                acc: ct.acc,
            };
            let (lo, hi) = c.u_interval(g.robot, &motion);
            let both = (torque.0.max(lo), torque.1.min(hi));
            if both.0 <= both.1 {
                torque = both;
            } else if torque.0 <= torque.1 {
                // No torque-feasible u holds the object: the least slip among them (inside
                // the set interval where the two meet), as a one-point interval.
                grasp_unmet = true;
                let in_set = (torque.0.max(set.0), torque.1.min(set.1));
                let (a, b) = if in_set.0 <= in_set.1 {
                    in_set
                } else {
                    // An end no torque bound closes: the other end, nearest the (finite) set.
                    let lo = if torque.0.is_finite() {
                        torque.0
                    } else {
                        set.0.min(torque.1)
                    };
                    let hi = if torque.1.is_finite() {
                        torque.1
                    } else {
                        set.1.max(torque.0)
                    };
                    (lo, hi)
                };
                let u = c.least_violation(g.robot, &motion, a, b);
                torque = (u, u);
            }
        }
        TickIntervals {
            ct,
            torque,
            grasp_unmet,
            set,
        }
    }
}
