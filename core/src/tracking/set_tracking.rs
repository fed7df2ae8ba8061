//! What the two set-based controllers, [`super::Topt`] and [`super::SafeStop`], share: their
//! inputs, checked once, and steps 1–4 of their tick (ARCHITECTURE.md "The TOPT control law"):
//! the computed torque at the path point, its torque-feasible interval of `u`, and the
//! interval of `u` that steers `x` into the next set over the remaining distance.

use super::{
    ComputedTorque, Gains, JointState, PathState, TorqueBounds, TrackingDynamics, TrackingError,
    next_gridpoint, set_interval, validate,
};
use crate::path::Path;
use crate::topp::Interval;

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
}

/// Steps 1–4 of one tick.
pub(super) struct TickIntervals<const DOF: usize> {
    /// `τ(u) = E u + F` at the measured state (thesis Eq. 6.5/6.6).
    pub(super) ct: ComputedTorque<DOF>,
    /// The torque-feasible `(u_lo, u_hi)` (empty when `u_lo > u_hi`).
    pub(super) torque: (f64, f64),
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
        let torque = ct.feasible_u(&self.bounds);
        let (j, delta) = next_gridpoint(self.grid, state.s, state.sd, self.dt_s);
        let k_j = self.k.get(j).copied().unwrap_or(Interval::ZERO);
        let set = set_interval(k_j, state.x(), delta);
        TickIntervals { ct, torque, set }
    }
}
