//! The TOPT law (thesis §6.3.3): at every tick, the greatest path acceleration that the torque
//! bounds allow under the computed-torque controller *and* that steers the path velocity into
//! the next robust controllable set. ARCHITECTURE.md "The TOPT control law", steps 1–7, with
//! three changes where the thesis's argument no longer holds (a model error or a tracking error
//! beyond what R covers, thesis Eq. 6.16):
//!
//! - **Fallback (step 5).** Thesis Conjecture 1 and Proposition 5 assume a `u` exists that
//!   keeps the torque bounds (Eq. 6.14) *and* steers `x` into `K_{i+1}` (Eq. 6.13). The thesis
//!   implementation's rule where none does, `max(r_lo, clip(r_hi, u_lo, u_hi))`, returns `u_hi`
//!   when the torque interval is itself empty (`u_lo > u_hi`) and so ignores `r_hi`: above the
//!   maximum-velocity curve that ran away (u 51 → 135 → 709 → 4892 in four ticks, issue 17).
//!   Here, with an **empty torque interval**, the law takes the greatest `u` of `[r_lo, r_hi]`
//!   that minimises the worst torque violation
//!   `V(u) = max_j max(0, τ_j(u) − τ_max,j, τ_min,j − τ_j(u))`
//!   ([`ComputedTorque::least_violation`]): never above `r_hi` (beyond it `x` leaves the set
//!   from above) and never below `r_lo`, the lowest admissible deceleration (with `K_lo = 0`,
//!   to rest at `s_j`; with `δ ≥ ½ ṡ dt`, never below `−ṡ/dt`). With a **non-empty torque
//!   interval** that misses the set interval the law keeps the thesis's choice, the
//!   torque-feasible `u` nearest the set: `r_lo` when the torque interval is below it (the
//!   least-violation `u` there too), `u_lo`, the strongest braking the bounds allow, when it is
//!   above. Taking `r_hi` there (the least violation over `[r_lo, r_hi]`) clamped 12 ticks of
//!   the nominal thesis run, where `x` rounds past `K_hi` by a hair, and gave a larger error
//!   with a 0.5 kg unmodelled payload (0.45 rad against 0.34).
//! - **Remaining distance (step 4).** In the tick that crosses a gridpoint the law aims at the
//!   one after it, and at the path end over `½ ṡ dt` at least ([`super::next_gridpoint`]), so
//!   the set interval stays finite as `s → s_j`.
//! - **Reference governor (step 6).** When `E u + F` had to be clamped, the path state advances
//!   by the path acceleration the clamped torque produces under the model
//!   ([`ComputedTorque::path_acceleration`]), not by the commanded `u`: `s` never runs ahead of
//!   the arm on the torque the drives actually get. On unclamped ticks it is `u` exactly.
//!
//! - **A grasp (issue 18, [`Topt::with_grasp`]).** The object's wrench is affine in `u` like
//!   `τ`, so step 3's interval is narrowed to the `u` that keep it in the cup's polytope at the
//!   measured state; where no torque-feasible `u` does, the one of least slip is taken
//!   (`status.grasp_unmet`). The thesis's Ch. 6 law has torque rows only; Ch. 4 plans the grasp
//!   offline and executes the timed trajectory.
//!
//! On the thesis scenario (`simulate --scenario thesis-ch6`, Denso VS-060, R = 0.5) Table 6.1
//! is reproduced as before (1.021 s, 0.09999 rad, no clamp); with a 0.5 kg / 1 kg payload the
//! plant's model does not know the maximum error is 0.34 / 0.89 rad, against 1.27 / 2.20 rad
//! with the thesis rule.

use super::set_tracking::{SetTracking, TickGrasp, TickIntervals};
use super::{
    ComputedTorque, Gains, JointState, PathState, S_DONE_TOL, StepOutput, StepStatus, TorqueBounds,
    TrackingDynamics, TrackingError,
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

    /// The controller keeping `grasp` too: every tick the torque-feasible interval of step 3
    /// is narrowed to the `u` that keep the held object's wrench in its polytope at the
    /// measured state (the wrench is affine in `u` under computed torque, like `τ`;
    /// [`crate::grasp::GraspConstraint::u_interval`]). Where no torque-feasible `u` keeps it,
    /// the law takes the torque-feasible `u` of least slip (within the set interval where they
    /// meet; [`crate::grasp::GraspConstraint::least_violation`]) and `status.grasp_unmet` says
    /// so. The sets should come
    /// from a plan with the same grasp (its rows are in the robust sets, unperturbed).
    pub fn with_grasp(mut self, grasp: TickGrasp<'a, DOF>) -> Self {
        self.inputs.grasp = Some(grasp);
        self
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
    /// 4. the set interval toward the next gridpoint j at least `½ ṡ dt` ahead
    ///    ([`super::next_gridpoint`]), over the remaining `δ = s_j − s`: `[r_lo, r_hi] = [(K_lo,j − x)/(2δ),
    ///    (K_hi,j − x)/(2δ)]` (thesis Eq. 6.13 from the current state);
    /// 5. `u` = the greatest point of both (thesis Conjecture 1); if they do not meet,
    ///    `status.fallback` and: with `u_lo > u_hi` the greatest `u ∈ [r_lo, r_hi]` that
    ///    minimises the worst torque violation ([`ComputedTorque::least_violation`]), else the
    ///    torque-feasible `u` nearest the set interval (`r_lo` or `u_lo`);
    /// 6. `τ = E u + F` clamped to the bounds (`status.clamped`); the path state advanced over
    ///    `dt` by `u`, or on a clamped tick by the path acceleration of the clamped torque
    ///    ([`ComputedTorque::path_acceleration`], the reference governor; `u_path`);
    /// 7. `status.done` when the new `s ≥ s_N − S_DONE_TOL`, with `status.in_terminal_set` when
    ///    also `x ∈ K_N`.
    ///
    /// See the [module docs](self) for why steps 4–6 differ from the thesis.
    pub fn step(&self, state: &PathState, meas: &JointState<DOF>) -> StepOutput<DOF> {
        self.step_compensated(state, meas, &[0.0; DOF])
    }

    /// [`Self::step`] with the computed torque compensating an estimate `disturbance` of the
    /// unmodelled joint torque (`F − r`, [`ComputedTorque::compensate`]; the estimate of a
    /// [`super::DisturbanceObserver`]). Zero gives [`Self::step`] bit for bit.
    pub fn step_compensated(
        &self,
        state: &PathState,
        meas: &JointState<DOF>,
        disturbance: &[f64; DOF],
    ) -> StepOutput<DOF> {
        let TickIntervals {
            ct,
            torque: (u_lo, u_hi),
            grasp_unmet,
            set: (r_lo, r_hi),
        } = self.inputs.intervals(state, state.sd, meas, disturbance);
        let lo = u_lo.max(r_lo);
        let hi = u_hi.min(r_hi);
        let mut status = StepStatus {
            grasp_unmet,
            ..StepStatus::default()
        };
        let u = if lo <= hi {
            hi
        } else {
            status.fallback = true;
            if u_lo <= u_hi {
                // The torque-feasible u nearest the set interval.
                if u_hi < r_lo { r_lo } else { u_lo }
            } else {
                ct.least_violation(&self.inputs.bounds, r_lo, r_hi).1
            }
        };
        finish(
            &ct,
            &self.inputs.bounds,
            u,
            PathAdvance::Produced,
            state,
            self.inputs.dt_s,
            self.s_end(),
            self.inputs.terminal(),
            status,
        )
    }
}

/// Which path acceleration step 6 advances the path state by.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum PathAdvance {
    /// The commanded `u` (the baselines, as in the thesis).
    Commanded,
    /// What the clamped torque produces ([`ComputedTorque::path_acceleration`]; `u` when
    /// nothing was clamped): the TOPT reference governor.
    Produced,
}

/// Steps 6–7, shared with the baselines: `τ = E u + F` clamped, the state advanced by the path
/// acceleration `advance` says, `done`.
#[allow(clippy::too_many_arguments)] // the pieces of one tick, kept flat to avoid a struct copy
#[inline]
pub(super) fn finish<const DOF: usize>(
    ct: &ComputedTorque<DOF>,
    bounds: &TorqueBounds<DOF>,
    u: f64,
    advance: PathAdvance,
    state: &PathState,
    dt_s: f64,
    s_end: f64,
    terminal: Interval,
    mut status: StepStatus,
) -> StepOutput<DOF> {
    let tau_unclamped = ct.torque(u);
    let (tau, clamped) = bounds.clamp(&tau_unclamped);
    status.clamped = clamped;
    let u_path = match advance {
        PathAdvance::Produced if clamped => ct.path_acceleration(&tau, u),
        _ => u,
    };
    let next = state.advance(u_path, dt_s);
    if next.s >= s_end - S_DONE_TOL {
        status.done = true;
        let x_end = next.x() + 2.0 * (s_end - next.s).max(0.0) * u_path;
        status.in_terminal_set = terminal.contains(x_end.max(0.0));
    }
    StepOutput {
        tau,
        tau_unclamped,
        u,
        u_path,
        next,
        error: ct.e,
        error_norm: ct.error_norm(),
        status,
    }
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

    /// Torque interval below the set interval: the least violation in `[r_lo, r_hi]` is at
    /// `r_lo`, as the thesis implementation's rule gave too.
    #[test]
    fn infeasible_interval_uses_the_least_violation_fallback_and_reports_it() {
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
        let (j, d) = next_gridpoint(&GRID, 0.1, 0.5, 1e-3);
        let (r_lo, r_hi) = set_interval(k[j], 0.25, d);
        assert!(u_lo <= u_hi && u_hi < r_lo);
        assert_eq!(out.u, ct.least_violation(&bounds, r_lo, r_hi).1);
        assert!(out.tau.iter().zip(&bounds.hi).all(|(t, h)| t.abs() <= *h));
        assert!(G > 0.0 && out.u == r_lo);
    }

    /// The state of [`empty_torque_interval_falls_back_under_the_set_upper_end`]: joint 0 is
    /// 0.5 off the path, so its PD term asks for far more than its 5 N·m, while joint 1 (30 N)
    /// caps `u` from above; and `x` is above every `K_hi`, so the set asks to brake.
    fn lost_state(p: &PiecewiseCubic<2, 4>) -> (PathState, JointState<2>) {
        let state = PathState { s: 0.3, sd: 2.0 };
        let mut meas = on_path(p, &state);
        meas.q[0] += 0.5;
        (state, meas)
    }

    #[test]
    fn empty_torque_interval_falls_back_under_the_set_upper_end() {
        let p = path();
        let k = [Interval::new(0.0, 1.0); 5];
        let bounds = TorqueBounds::symmetric([5.0, 30.0]);
        let gains = Gains::uniform(900.0, 60.0);
        let law = law(&p, &k, bounds, gains);
        let (state, meas) = lost_state(&p);
        let ct = ComputedTorque::new(&TwoMasses, &gains, &p.eval(state.s), state.sd, &meas);
        let (u_lo, u_hi) = ct.feasible_u(&bounds);
        let (j, d) = next_gridpoint(&GRID, state.s, state.sd, 1e-3);
        let (r_lo, r_hi) = set_interval(k[j], state.x(), d);
        // The case the thesis rule gets wrong: an empty torque interval whose top is above
        // r_hi (it would take u_hi and accelerate).
        assert!(u_lo > u_hi && u_hi > r_hi, "{u_lo} {u_hi} {r_lo} {r_hi}");
        let out = law.step(&state, &meas);
        assert!(out.status.fallback && out.status.clamped);
        assert!(r_lo <= out.u && out.u <= r_hi, "{out:?}");
        assert_eq!(out.u, ct.least_violation(&bounds, r_lo, r_hi).1);
        // No u of [r_lo, r_hi] violates the torque bounds less.
        let v = ct.worst_violation(&bounds, out.u);
        for k in 0..=1000 {
            let u = r_lo + (r_hi - r_lo) * f64::from(k) / 1000.0;
            assert!(ct.worst_violation(&bounds, u) >= v - 1e-9, "{u}");
        }
    }

    /// Torque interval above the set interval (`x` above `K_hi`, braking the bounds cannot give):
    /// the strongest braking the bounds allow, `u_lo`, unclamped (the thesis's choice).
    #[test]
    fn torque_interval_above_the_set_brakes_as_hard_as_the_bounds_allow() {
        let p = path();
        let k = [Interval::new(0.0, 1.0); 5];
        let bounds = TorqueBounds::symmetric([2.5, 60.0]);
        let gains = Gains::uniform(900.0, 60.0);
        let law = law(&p, &k, bounds, gains);
        let state = PathState { s: 0.3, sd: 2.0 };
        let meas = on_path(&p, &state);
        let ct = ComputedTorque::new(&TwoMasses, &gains, &p.eval(state.s), state.sd, &meas);
        let (u_lo, u_hi) = ct.feasible_u(&bounds);
        let (j, d) = next_gridpoint(&GRID, state.s, state.sd, 1e-3);
        let (_, r_hi) = set_interval(k[j], state.x(), d);
        assert!(u_lo <= u_hi && r_hi < u_lo, "{u_lo} {u_hi} {r_hi}");
        let out = law.step(&state, &meas);
        assert!(out.status.fallback && !out.status.clamped, "{out:?}");
        assert_eq!(out.u, u_lo);
        assert_eq!(out.u_path, out.u);
    }

    /// Reference governor: on a clamped tick the path state advances by what the clamped
    /// torque produces (less than the commanded u when the clamp takes torque away along the
    /// path), computed by [`ComputedTorque::path_acceleration`].
    #[test]
    fn a_clamped_tick_advances_the_path_by_what_the_clamped_torque_produces() {
        let p = path();
        let k = [Interval::new(50.0, 50.0); 5];
        let bounds = TorqueBounds::symmetric([100.0, 30.0]);
        let gains = Gains::uniform(0.0, 0.0);
        let law = law(&p, &k, bounds, gains);
        let state = PathState { s: 0.1, sd: 0.5 };
        let meas = on_path(&p, &state);
        let out = law.step(&state, &meas);
        assert!(out.status.fallback && out.status.clamped, "{out:?}");
        let ct = ComputedTorque::new(&TwoMasses, &gains, &p.eval(state.s), state.sd, &meas);
        assert_eq!(out.u_path, ct.path_acceleration(&out.tau, out.u));
        assert!(out.u_path < out.u, "{out:?}");
        assert_eq!(out.next, state.advance(out.u_path, 1e-3));
    }

    /// Step 4 near a gridpoint: the law aims past the gridpoint the tick crosses and over one
    /// tick's braking distance at least, not over the vanishing remaining distance (the thesis
    /// form gave −5847 one tick before a gridpoint): the lower end is never below `−ṡ/dt`.
    #[test]
    fn the_set_interval_stays_finite_next_to_a_gridpoint() {
        let k = Interval::new(0.0, 1.0);
        let (sd, dt) = (2.0, 1e-3);
        for s in [0.25 - 1e-3, 0.25 - 1e-9, 0.25 - 1e-15, 1.0, 1.0 + 1e-3] {
            let (_, d) = next_gridpoint(&GRID, s, sd, dt);
            assert!(d >= 0.5 * sd * dt, "{s}: {d}");
            let (r_lo, r_hi) = set_interval(k, sd * sd, d);
            assert!(
                r_lo >= -sd / dt * (1.0 + 1e-12) && r_hi <= 0.0,
                "{s}: {r_lo} {r_hi}"
            );
        }
    }

    /// A plant the model does not know: 1.25 × the masses and a 1 N·m pull on joint 0 (a
    /// payload; the plant can still hold joint 1 within its 30 N), the tight bounds of the
    /// fallback test, K_p = 900 — a replay of the loop over 3000 ticks. Every `u` stays in
    /// the set interval, the run ends at rest at the path end, and the error stays below what
    /// the thesis implementation's fallback and path advance reach on the same replay (0.164;
    /// this law: 0.115, in 745 fallback ticks against 1189).
    #[test]
    fn a_model_mismatch_replay_does_not_run_away() {
        let p = path();
        let k: [Interval; 5] = core::array::from_fn(|i| {
            let remaining = 1.0 - GRID[i];
            Interval::new(0.0, (2.0 * remaining).max(1e-8))
        });
        let bounds = TorqueBounds::symmetric([5.0, 30.0]);
        let law = law(&p, &k, bounds, Gains::uniform(900.0, 60.0));
        let dt = 1e-3;
        let mut state = PathState { s: 0.0, sd: 0.0 };
        let mut meas = on_path(&p, &state);
        let (mut fallbacks, mut err_max) = (0, 0.0f64);
        let mut done = false;
        for _ in 0..3000 {
            let out = law.step(&state, &meas);
            fallbacks += usize::from(out.status.fallback);
            let (j, d) = next_gridpoint(&GRID, state.s, state.sd, dt);
            let (r_lo, r_hi) = set_interval(k[j], state.x(), d);
            let slack = 1e-9 * (1.0 + r_lo.abs().max(r_hi.abs()));
            assert!(r_lo - slack <= out.u && out.u <= r_hi + slack, "{out:?}");
            err_max = err_max.max(out.error_norm);
            // Plant: M = diag(1.25, 2.5), gravity 2.5 G on joint 1, 1 N·m against joint 0.
            let qdd = [(out.tau[0] - 1.0) / 1.25, (out.tau[1] - 2.5 * G) / 2.5];
            for j in 0..2 {
                meas.q[j] += meas.qd[j] * dt + 0.5 * qdd[j] * dt * dt;
                meas.qd[j] += qdd[j] * dt;
            }
            state = out.next;
            if out.status.done {
                done = true;
                break;
            }
        }
        std::println!(
            "replay: {fallbacks} fallback ticks, \
             max error {err_max:.4}, done {done}, {state:?}"
        );
        assert!(fallbacks > 0, "the replay must exercise the fallback");
        assert!(done, "never done: {state:?}");
        assert!(
            err_max < 0.13,
            "max error {err_max} (the thesis fallback: 0.164)"
        );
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
