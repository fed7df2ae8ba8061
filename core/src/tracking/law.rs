//! The TOPT law (thesis §6.3.3): at every tick, the greatest path acceleration that the torque
//! bounds allow under the computed-torque controller *and* that steers the path velocity into
//! the next robust controllable set. ARCHITECTURE.md "The TOPT control law", steps 1–7.

use super::{
    ComputedTorque, Gains, JointState, PathState, S_DONE_TOL, StepOutput, StepStatus, TorqueBounds,
    TrackingDynamics, TrackingError, clip, next_gridpoint, set_interval, validate,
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
    path: &'a P,
    dynamics: &'a D,
    grid: &'a [f64],
    k: &'a [Interval],
    bounds: TorqueBounds<DOF>,
    gains: Gains<DOF>,
    dt_s: f64,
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
        validate(grid, k, &bounds, &gains, dt_s)?;
        Ok(Topt {
            path,
            dynamics,
            grid,
            k,
            bounds,
            gains,
            dt_s,
        })
    }

    /// The tick \[s\].
    pub fn dt_s(&self) -> f64 {
        self.dt_s
    }

    /// The end of the grid `s_N`.
    pub fn s_end(&self) -> f64 {
        self.grid.last().copied().unwrap_or(1.0)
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
        let (s0, s1) = self.path.s_range();
        let pt = self.path.eval(state.s.max(s0).min(s1));
        let ct = ComputedTorque::new(self.dynamics, &self.gains, &pt, state.sd, meas);
        let (u_lo, u_hi) = ct.feasible_u(&self.bounds);
        let x = state.x();
        let (j, delta) = next_gridpoint(self.grid, state.s);
        let k_j = self.k.get(j).copied().unwrap_or(Interval::ZERO);
        let (r_lo, r_hi) = set_interval(k_j, x, delta);
        let lo = u_lo.max(r_lo);
        let hi = u_hi.min(r_hi);
        let mut status = StepStatus::default();
        let u = if lo <= hi {
            hi
        } else {
            status.fallback = true;
            r_lo.max(clip(r_hi, u_lo, u_hi))
        };
        let terminal = self.k.last().copied().unwrap_or(Interval::ZERO);
        finish(
            &ct,
            &self.bounds,
            u,
            state,
            self.dt_s,
            self.s_end(),
            terminal,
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
    let tau_unclamped = ct.torque(u);
    let (tau, clamped) = bounds.clamp(&tau_unclamped);
    status.clamped = clamped;
    let next = state.advance(u, dt_s);
    if next.s >= s_end - S_DONE_TOL {
        status.done = true;
        let x_end = next.x() + 2.0 * (s_end - next.s).max(0.0) * u;
        status.in_terminal_set = terminal.contains(x_end.max(0.0));
    }
    StepOutput {
        tau,
        tau_unclamped,
        u,
        next,
        error_norm: ct.error_norm(),
        status,
    }
}

#[cfg(test)]
#[allow(clippy::panic, clippy::needless_range_loop)] // tests fail by panicking
mod tests {
    extern crate std;
    use super::super::test_support::{G, TwoMasses};
    use super::*;
    use crate::dynamics::torque_coefficients;
    use crate::path::{CubicSpline, EndCondition, PiecewiseCubic};

    fn path() -> PiecewiseCubic<2, 4> {
        CubicSpline::new(
            &[0.0, 0.5, 1.0],
            &[[0.0, 0.0], [0.4, -0.3], [1.0, 0.2]],
            EndCondition::NotAKnot,
        )
        .unwrap_or_else(|e| std::panic!("{e}"))
    }

    const GRID: [f64; 5] = [0.0, 0.25, 0.5, 0.75, 1.0];

    fn wide_sets() -> [Interval; 5] {
        [Interval::new(0.0, 100.0); 5]
    }

    #[test]
    fn zero_error_gives_the_nominal_inverse_dynamics_torque() {
        let p = path();
        let k = wide_sets();
        let bounds = TorqueBounds::symmetric([1e3, 1e3]);
        let law = Topt::new(
            &p,
            &TwoMasses,
            &GRID,
            &k,
            bounds,
            Gains::uniform(900.0, 60.0),
            1e-3,
        )
        .unwrap_or_else(|e| std::panic!("{e}"));
        let state = PathState { s: 0.3, sd: 1.5 };
        let pt = p.eval(state.s);
        let meas = JointState {
            q: pt.q,
            qd: pt.dq.map(|d| d * state.sd),
        };
        let out = law.step(&state, &meas);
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
        let law = Topt::new(
            &p,
            &TwoMasses,
            &GRID,
            &k,
            bounds,
            Gains::uniform(0.0, 0.0),
            1e-3,
        )
        .unwrap_or_else(|e| std::panic!("{e}"));
        let state = PathState { s: 0.1, sd: 0.5 };
        let pt = p.eval(state.s);
        let meas = JointState {
            q: pt.q,
            qd: pt.dq.map(|d| d * state.sd),
        };
        let out = law.step(&state, &meas);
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
        let law = Topt::new(
            &p,
            &TwoMasses,
            &GRID,
            &k,
            bounds,
            Gains::uniform(0.0, 0.0),
            1e-3,
        )
        .unwrap_or_else(|e| std::panic!("{e}"));
        let state = PathState { s: 0.1, sd: 0.5 };
        let pt = p.eval(state.s);
        let meas = JointState {
            q: pt.q,
            qd: pt.dq.map(|d| d * state.sd),
        };
        let out = law.step(&state, &meas);
        assert!(out.status.fallback && out.status.clamped && !out.status.done);
        let ct = ComputedTorque::new(&TwoMasses, &Gains::uniform(0.0, 0.0), &pt, 0.5, &meas);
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
        let bounds = TorqueBounds::symmetric([1e3, 1e3]);
        let law = Topt::new(
            &p,
            &TwoMasses,
            &GRID,
            &k,
            bounds,
            Gains::uniform(900.0, 60.0),
            1e-3,
        )
        .unwrap_or_else(|e| std::panic!("{e}"));
        let mut state = PathState { s: 0.0, sd: 0.0 };
        let mut done = None;
        for tick in 0..20_000 {
            let pt = p.eval(state.s);
            // A perfect plant: the joints are exactly on the path.
            let meas = JointState {
                q: pt.q,
                qd: pt.dq.map(|d| d * state.sd),
            };
            let out = law.step(&state, &meas);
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
