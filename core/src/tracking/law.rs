//! The TOPT law (thesis §6.3.3): at every tick, the greatest path acceleration that the torque
//! bounds allow under the computed-torque controller *and* that steers the path velocity into
//! the next robust controllable set. ARCHITECTURE.md "The TOPT control law", steps 1–7.

use super::set_tracking::{SetTracking, TickIntervals};
use super::{
    ComputedTorque, Gains, JointState, PathState, S_DONE_TOL, StepOutput, StepStatus, TorqueBounds,
    TrackingDynamics, TrackingError, clip,
};
use crate::path::Path;
use crate::topp::Interval;

/// The time-optimal path tracking controller (thesis Conjecture 1 with Proposition 5): keep
/// `x = ṡ²` in the robust controllable sets `K_i`, and among the controls that do, take the
/// greatest.
///
/// It borrows the grid `s_0 < … < s_N` and the sets `K_0 … K_N` (N + 1 each; from
/// `robust::robust_controllable_sets`, or from `topp::controllable_sets` for the nominal
/// controller), the path and the dynamics model; [`Topt::step`] allocates nothing.
pub struct Topt<'a, const DOF: usize, P, D> {
    inputs: SetTracking<'a, DOF, P, D>,
}

impl<'a, const DOF: usize, P: Path<DOF>, D: TrackingDynamics<DOF>> Topt<'a, DOF, P, D> {
    /// A TOPT controller with tick `dt_s` \[s\]. Checks the grid (≥ 2 finite, strictly
    /// increasing), `k.len() == grid.len()` and `lo ≤ hi` for every set, the bounds, `dt_s > 0`
    /// and finite gains.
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
        Ok(Topt { inputs })
    }

    /// The tick \[s\].
    pub fn dt_s(&self) -> f64 {
        self.inputs.dt_s
    }

    /// The end of the grid `s_N`.
    pub fn s_end(&self) -> f64 {
        self.inputs.s_end()
    }

    /// One tick, from the path state `state` and the measured joint state `meas`:
    ///
    /// 1. `e = q − p(s)`, `ė = q̇ − p'(s) ṡ`;
    /// 2. `τ(u) = E u + F` (thesis Eq. 6.5/6.6, [`ComputedTorque`]);
    /// 3. the torque-feasible `[u_lo, u_hi]`;
    /// 4. the set interval toward the next gridpoint j over the remaining `δ = s_j − s`:
    ///    `[(K_lo,j − x)/(2δ), (K_hi,j − x)/(2δ)]`;
    /// 5. `u` = the greatest point of both; if they do not meet,
    ///    `u = max(u_rob_lo, clip(u_rob_hi, u_lo, u_hi))` (the thesis implementation) and
    ///    `status.fallback`;
    /// 6. `τ = E u + F` clamped to the bounds (`status.clamped`), the path state advanced by
    ///    `u` over `dt`;
    /// 7. `status.done` when the new `s ≥ s_N − S_DONE_TOL`, with `status.in_terminal_set` when
    ///    also `x ∈ K_N`.
    pub fn step(&self, state: &PathState, meas: &JointState<DOF>) -> StepOutput<DOF> {
        let TickIntervals {
            ct,
            torque: (u_lo, u_hi),
            set: (r_lo, r_hi),
        } = self.inputs.intervals(state, state.sd, meas);
        let lo = u_lo.max(r_lo);
        let hi = u_hi.min(r_hi);
        let mut status = StepStatus::default();
        let u = if lo <= hi {
            hi
        } else {
            status.fallback = true;
            r_lo.max(clip(r_hi, u_lo, u_hi))
        };
        finish(
            &ct,
            &self.inputs.bounds,
            u,
            state,
            self.inputs.dt_s,
            self.s_end(),
            self.inputs.terminal(),
            status,
        )
    }
}

/// Steps 6–7, shared with the baselines: `τ = E u + F` clamped, the state advanced, `done`.
#[allow(clippy::too_many_arguments)] // the pieces of one tick, kept flat to avoid a struct copy
#[inline]
pub(super) fn finish<const DOF: usize>(
    ct: &ComputedTorque<DOF>,
    bounds: &TorqueBounds<DOF>,
    u: f64,
    state: &PathState,
    dt_s: f64,
    s_end: f64,
    terminal: Interval,
    mut status: StepStatus,
) -> StepOutput<DOF> {
    let next = state.advance(u, dt_s);
    if next.s >= s_end - S_DONE_TOL {
        status.done = true;
        let x_end = next.x() + 2.0 * (s_end - next.s).max(0.0) * u;
        status.in_terminal_set = terminal.contains(x_end.max(0.0));
    }
    StepOutput::with_torque(ct, bounds, u, next, status)
}

#[cfg(test)]
#[allow(clippy::panic, clippy::needless_range_loop)] // tests fail by panicking
mod tests {
    extern crate std;
    use super::super::test_support::{G, GRID, TwoMasses, on_path, path};
    use super::super::{next_gridpoint, set_interval};
    use super::*;
    use crate::dynamics::torque_coefficients;
    use crate::path::PiecewiseCubic;

    type Law<'a> = Topt<'a, 2, PiecewiseCubic<2, 4>, TwoMasses>;

    /// TOPT on the test path and grid with the sets `k`, at 1 kHz.
    fn law<'a>(
        p: &'a PiecewiseCubic<2, 4>,
        k: &'a [Interval],
        bounds: TorqueBounds<2>,
        gains: Gains<2>,
    ) -> Law<'a> {
        Topt::new(p, &TwoMasses, &GRID, k, bounds, gains, 1e-3)
            .unwrap_or_else(|e| std::panic!("{e}"))
    }

    fn wide_sets() -> [Interval; 5] {
        [Interval::new(0.0, 100.0); 5]
    }

    #[test]
    fn zero_error_gives_the_nominal_inverse_dynamics_torque() {
        let p = path();
        let k = wide_sets();
        let law = law(
            &p,
            &k,
            TorqueBounds::symmetric([1e3, 1e3]),
            Gains::uniform(900.0, 60.0),
        );
        let state = PathState { s: 0.3, sd: 1.5 };
        let pt = p.eval(state.s);
        let out = law.step(&state, &on_path(&p, &state));
        let coef = torque_coefficients(&TwoMasses, &pt.q, &pt.dq, &pt.ddq);
        for j in 0..2 {
            let nominal = coef.a[j] * out.u + coef.b[j] * state.x() + coef.c[j];
            assert!(
                (out.tau[j] - nominal).abs() < 1e-9,
                "{j}: {out:?} vs {nominal}"
            );
        }
        assert!(out.status.is_nominal());
        assert_eq!(out.error_norm, 0.0);
        // Greedy: the set interval binds (bounds are wide): x + 2δu = K_hi of gridpoint 2.
        let delta = 0.5 - 0.3;
        assert!((out.u - (100.0 - 2.25) / (2.0 * delta)).abs() < 1e-9);
    }

    #[test]
    fn greedy_takes_the_torque_bound_when_it_binds() {
        let p = path();
        let k = wide_sets();
        let bounds = TorqueBounds::symmetric([5.0, 50.0]);
        let law = law(&p, &k, bounds, Gains::uniform(0.0, 0.0));
        let state = PathState { s: 0.1, sd: 0.5 };
        let out = law.step(&state, &on_path(&p, &state));
        let ratio = bounds.ratio(&out.tau);
        assert!((ratio - 1.0).abs() < 1e-12, "{ratio}");
        assert!(out.status.is_nominal());
    }

    #[test]
    fn infeasible_interval_uses_the_thesis_fallback_and_reports_it() {
        let p = path();
        // Sets that demand a large acceleration (x from 0.25 to 50 within 0.15 of s) which
        // joint 1 (along gravity, mass 2) cannot give within 30 N.
        let k = [Interval::new(50.0, 50.0); 5];
        let bounds = TorqueBounds::symmetric([100.0, 30.0]);
        let law = law(&p, &k, bounds, Gains::uniform(0.0, 0.0));
        let state = PathState { s: 0.1, sd: 0.5 };
        let meas = on_path(&p, &state);
        let out = law.step(&state, &meas);
        assert!(out.status.fallback && out.status.clamped && !out.status.done);
        let ct = ComputedTorque::new(
            &TwoMasses,
            &Gains::uniform(0.0, 0.0),
            &p.eval(state.s),
            0.5,
            &meas,
        );
        let (u_lo, u_hi) = ct.feasible_u(&bounds);
        let (j, d) = next_gridpoint(&GRID, 0.1);
        let (r_lo, r_hi) = set_interval(k[j], 0.25, d);
        assert_eq!(out.u, r_lo.max(clip(r_hi, u_lo, u_hi)));
        assert!(out.tau.iter().zip(&bounds.hi).all(|(t, h)| t.abs() <= *h));
        assert!(G > 0.0 && out.u == r_lo);
    }

    #[test]
    fn runs_to_done_inside_the_terminal_set() {
        let p = path();
        // Sets that force a stop at s = 1: x ≤ 1e-8 at the end, a ramp before.
        let k: [Interval; 5] = core::array::from_fn(|i| {
            let remaining = 1.0 - GRID[i];
            Interval::new(0.0, (2.0 * remaining).max(1e-8))
        });
        let law = law(
            &p,
            &k,
            TorqueBounds::symmetric([1e3, 1e3]),
            Gains::uniform(900.0, 60.0),
        );
        let mut state = PathState { s: 0.0, sd: 0.0 };
        let mut done = None;
        for tick in 0..20_000 {
            let out = law.step(&state, &on_path(&p, &state));
            assert!(
                !out.status.fallback && !out.status.clamped,
                "tick {tick}: {out:?}"
            );
            state = out.next;
            if out.status.done {
                done = Some(out.status);
                break;
            }
        }
        let status = done.unwrap_or_else(|| std::panic!("never done: {state:?}"));
        assert!(status.in_terminal_set, "{state:?}");
        assert!(state.s >= 1.0 - S_DONE_TOL);
    }

    #[test]
    fn new_rejects_bad_inputs() {
        let p = path();
        let k = wide_sets();
        let b = TorqueBounds::symmetric([1.0, 1.0]);
        let g = Gains::uniform(1.0, 1.0);
        let short = Topt::new(&p, &TwoMasses, &GRID[..4], &k, b, g, 1e-3);
        assert!(matches!(short, Err(TrackingError::LengthMismatch { .. })));
        let bad_dt = Topt::new(&p, &TwoMasses, &GRID, &k, b, g, 0.0);
        assert!(matches!(bad_dt, Err(TrackingError::InvalidParameter)));
        let grid = [0.0, 0.5, 0.5, 0.75, 1.0];
        let not_inc = Topt::new(&p, &TwoMasses, &grid, &k, b, g, 1e-3);
        assert!(matches!(
            not_inc,
            Err(TrackingError::GridNotIncreasing { gridpoint: 2 })
        ));
    }
}
