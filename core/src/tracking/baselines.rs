//! The two controllers TOPT is compared with in thesis §6.4 (Table 6.1), both on the nominal
//! time-optimal profile `(x*_i, u*_i)` of TOPP-RA and the same computed-torque controller:
//!
//! * [`OnlineScaling`] (OS, thesis ref. \[32\]): track the nominal *parameterization* `ṡ²*(s)`
//!   with a proportional law on `ṡ²`, `u = u*(s) + k_x (x*(s) − x)`, clipped to the online
//!   torque-feasible interval of `τ(u) = E u + F`;
//! * [`TrajectoryTracking`] (TT, thesis ref. \[120\]): computed torque (thesis Eq. 6.5) on the
//!   nominal time-optimal *trajectory* `q_d(t) = p(s*(t))`, clamped to the bounds.

use super::law::{PathAdvance, finish};
use super::{
    ComputedTorque, DELTA_MIN, Gains, JointState, PathState, Slice, StepOutput, StepStatus,
    TorqueBounds, TrackingDynamics, TrackingError, clip, validate_grid, validate_params,
};
use crate::path::Path;
use crate::topp::Interval;

/// The nominal time-optimal profile: gridpoints `s_i`, squared velocities `x*_i` (N + 1),
/// stage accelerations `u*_i` (N) and the times `t_i` at which it passes the gridpoints
/// (N + 1, `t_0 = 0`; [`NominalProfile::fill_times`]).
///
/// Inside stage i the profile is exact constant acceleration (thesis Eq. 6.13):
/// `x*(s) = x*_i + 2 u*_i (s − s_i)` and `s*(t) = s_i + √x*_i τ + u*_i τ²/2`, `τ = t − t_i`.
#[derive(Debug, Clone, Copy)]
pub struct NominalProfile<'a> {
    grid: &'a [f64],
    x: &'a [f64],
    u: &'a [f64],
    t: &'a [f64],
}

impl<'a> NominalProfile<'a> {
    /// Checks the grid (≥ 2, finite, increasing) and the lengths (`x`, `t`: N + 1, `u`: N).
    pub fn new(
        grid: &'a [f64],
        x: &'a [f64],
        u: &'a [f64],
        t: &'a [f64],
    ) -> Result<Self, TrackingError> {
        validate_grid(grid)?;
        let n1 = grid.len();
        for (what, expected, given) in [
            (Slice::ProfileX, n1, x.len()),
            (Slice::ProfileU, n1 - 1, u.len()),
            (Slice::ProfileT, n1, t.len()),
        ] {
            if expected != given {
                return Err(TrackingError::LengthMismatch {
                    what,
                    expected,
                    given,
                });
            }
        }
        Ok(NominalProfile { grid, x, u, t })
    }

    /// `t_i` into `t` (N + 1) from `t_{i+1} = t_i + 2Δ_i / (√x_i + √x_{i+1})`; returns the
    /// duration. A stage with zero velocity at both ends is never traversed: its end time is
    /// `+∞`.
    pub fn fill_times(grid: &[f64], x: &[f64], t: &mut [f64]) -> f64 {
        let mut acc = 0.0;
        if let Some(t0) = t.first_mut() {
            *t0 = 0.0;
        }
        for (i, slot) in t.iter_mut().enumerate().skip(1) {
            let (Some(&s0), Some(&s1), Some(&x0), Some(&x1)) =
                (grid.get(i - 1), grid.get(i), x.get(i - 1), x.get(i))
            else {
                break;
            };
            let v = libm::sqrt(x0.max(0.0)) + libm::sqrt(x1.max(0.0));
            acc += if v > 0.0 {
                2.0 * (s1 - s0) / v
            } else {
                f64::INFINITY
            };
            *slot = acc;
        }
        acc
    }

    /// The nominal duration `t_N` \[s\].
    pub fn duration(&self) -> f64 {
        self.t.last().copied().unwrap_or(0.0)
    }

    /// The end of the grid `s_N`.
    pub fn s_end(&self) -> f64 {
        self.grid.last().copied().unwrap_or(1.0)
    }

    /// `s_{N−1}`, where the last stage starts.
    pub fn s_last_stage(&self) -> f64 {
        let n = self.grid.len();
        self.grid.get(n.saturating_sub(2)).copied().unwrap_or(0.0)
    }

    /// The terminal set the profile ends in, `[0, x*_N]` (the greedy forward pass ends at the
    /// top of `K_N`).
    pub fn terminal(&self) -> Interval {
        Interval::new(0.0, self.x.last().copied().unwrap_or(0.0).max(0.0))
    }

    /// `(x*(s), u*(s))`: the nominal squared path velocity and acceleration at path position
    /// `s`; before `s_0` those of `s_0`, from `s_N` on `(x*_N, 0)`.
    #[inline]
    pub fn at_s(&self, s: f64) -> (f64, f64) {
        let n = self.u.len();
        if s >= self.s_end() {
            return (self.x.last().copied().unwrap_or(0.0), 0.0);
        }
        let i = self
            .grid
            .partition_point(|&g| g <= s)
            .saturating_sub(1)
            .min(n.saturating_sub(1));
        let (Some(&s_i), Some(&x_i), Some(&u_i)) = (self.grid.get(i), self.x.get(i), self.u.get(i))
        else {
            return (0.0, 0.0);
        };
        ((x_i + 2.0 * u_i * (s - s_i).max(0.0)).max(0.0), u_i)
    }

    /// `(s*(t), ṡ*(t), u*(t))` at time `t` \[s\]; from `t_N` on `(s_N, √x*_N, 0)`.
    #[inline]
    pub fn at_time(&self, t: f64) -> (PathState, f64) {
        let n = self.u.len();
        if t >= self.duration() {
            let x_n = self.x.last().copied().unwrap_or(0.0).max(0.0);
            let end = PathState {
                s: self.s_end(),
                sd: libm::sqrt(x_n),
            };
            return (end, 0.0);
        }
        let i = self
            .t
            .partition_point(|&ti| ti <= t)
            .saturating_sub(1)
            .min(n.saturating_sub(1));
        let (Some(&s_i), Some(&s_next), Some(&x_i), Some(&u_i), Some(&t_i)) = (
            self.grid.get(i),
            self.grid.get(i + 1),
            self.x.get(i),
            self.u.get(i),
            self.t.get(i),
        ) else {
            return (PathState { s: 0.0, sd: 0.0 }, 0.0);
        };
        let tau = (t - t_i).max(0.0);
        let sd_i = libm::sqrt(x_i.max(0.0));
        let s = (s_i + sd_i * tau + 0.5 * u_i * tau * tau)
            .max(s_i)
            .min(s_next);
        let sd = (sd_i + u_i * tau).max(0.0);
        (PathState { s, sd }, u_i)
    }
}

/// Online Scaling (thesis ref. \[32\]): track the nominal `x*(s)` with
/// `u = u*(s) + k_x (x*(s) − x)`, clipped to the torque-feasible interval of the computed
/// torque; when that interval is empty `u = clip(u_des, u_lo, u_hi)` (its upper end, like the
/// TOPT fallback without sets) and `status.fallback`.
pub struct OnlineScaling<'a, const DOF: usize, P, D> {
    path: &'a P,
    dynamics: &'a D,
    profile: NominalProfile<'a>,
    bounds: TorqueBounds<DOF>,
    gains: Gains<DOF>,
    k_x: f64,
    dt_s: f64,
}

impl<'a, const DOF: usize, P: Path<DOF>, D: TrackingDynamics<DOF>> OnlineScaling<'a, DOF, P, D> {
    /// An OS controller with the proportional gain `k_x` on `ṡ²` (per unit of s): the error
    /// `x − x*` decays as `exp(−2 k_x Δs)` along the path, so `k_x = 10` divides it by e every
    /// 0.05 of the path. Checks the bounds, `dt_s > 0` and finite gains.
    pub fn new(
        path: &'a P,
        dynamics: &'a D,
        profile: NominalProfile<'a>,
        bounds: TorqueBounds<DOF>,
        gains: Gains<DOF>,
        k_x: f64,
        dt_s: f64,
    ) -> Result<Self, TrackingError> {
        validate_params(&bounds, &gains, dt_s)?;
        if !k_x.is_finite() {
            return Err(TrackingError::InvalidParameter);
        }
        Ok(OnlineScaling {
            path,
            dynamics,
            profile,
            bounds,
            gains,
            k_x,
            dt_s,
        })
    }

    /// One tick from the path state and the measured joint state.
    pub fn step(&self, state: &PathState, meas: &JointState<DOF>) -> StepOutput<DOF> {
        let (s0, s1) = self.path.s_range();
        let pt = self.path.eval(state.s.max(s0).min(s1));
        let ct = ComputedTorque::new(self.dynamics, &self.gains, &pt, state.sd, meas);
        let (u_lo, u_hi) = ct.feasible_u(&self.bounds);
        let (x_star, u_star) = self.profile.at_s(state.s);
        let x = state.x();
        let mut u_des = u_star + self.k_x * (x_star - x);
        // Terminal guard, last stage only: never decelerate harder than what reaches x*_N
        // exactly at s_N (the proportional term vanishes with ṡ, so a small lag would
        // otherwise stall short of the end).
        if state.s >= self.profile.s_last_stage() {
            let remaining = (self.profile.s_end() - state.s).max(DELTA_MIN);
            u_des = u_des.max((self.profile.terminal().hi - x) / (2.0 * remaining));
        }
        let status = StepStatus {
            fallback: u_lo > u_hi,
            ..StepStatus::default()
        };
        let u = if status.fallback {
            u_des
        } else {
            clip(u_des, u_lo, u_hi)
        };
        finish(
            &ct,
            &self.bounds,
            u,
            PathAdvance::Commanded,
            state,
            self.dt_s,
            self.profile.s_end(),
            self.profile.terminal(),
            status,
        )
    }
}

/// Computed-torque trajectory tracking (thesis ref. \[120\]) of the nominal time-optimal
/// trajectory: `τ = M(q)(q̈_d − K_d ė − K_p e) + C q̇ + g`, `e = q − q_d(t)`, with
/// `q_d = p(s*(t))`, `q̇_d = p' ṡ*`, `q̈_d = p' u* + p'' ṡ*²`, clamped to the bounds.
///
/// Its [`StepOutput::next`] is the reference state at `t + dt`; `status.fallback` marks ticks
/// at which no path acceleration at all would have kept the torque bounds (the torque-feasible
/// interval was empty), `status.done` that the reference reached the end.
pub struct TrajectoryTracking<'a, const DOF: usize, P, D> {
    path: &'a P,
    dynamics: &'a D,
    profile: NominalProfile<'a>,
    bounds: TorqueBounds<DOF>,
    gains: Gains<DOF>,
    dt_s: f64,
}

impl<'a, const DOF: usize, P: Path<DOF>, D: TrackingDynamics<DOF>>
    TrajectoryTracking<'a, DOF, P, D>
{
    /// A TT controller with tick `dt_s` \[s\].
    pub fn new(
        path: &'a P,
        dynamics: &'a D,
        profile: NominalProfile<'a>,
        bounds: TorqueBounds<DOF>,
        gains: Gains<DOF>,
        dt_s: f64,
    ) -> Result<Self, TrackingError> {
        validate_params(&bounds, &gains, dt_s)?;
        Ok(TrajectoryTracking {
            path,
            dynamics,
            profile,
            bounds,
            gains,
            dt_s,
        })
    }

    /// One tick at time `t_s` since the start \[s\].
    pub fn step(&self, t_s: f64, meas: &JointState<DOF>) -> StepOutput<DOF> {
        let (reference, u) = self.profile.at_time(t_s);
        let pt = self.path.eval(reference.s);
        let ct = ComputedTorque::new(self.dynamics, &self.gains, &pt, reference.sd, meas);
        let (u_lo, u_hi) = ct.feasible_u(&self.bounds);
        let (next, _) = self.profile.at_time(t_s + self.dt_s);
        let done = next.s >= self.profile.s_end() - super::S_DONE_TOL
            && t_s + self.dt_s >= self.profile.duration();
        let status = StepStatus {
            fallback: u_lo > u_hi,
            done,
            in_terminal_set: done,
            ..StepStatus::default()
        };
        StepOutput::with_torque(&ct, &self.bounds, u, next, status)
    }
}

#[cfg(test)]
#[allow(clippy::panic, clippy::needless_range_loop)] // tests fail by panicking
mod tests {
    extern crate std;
    use super::super::test_support::{GRID, TwoMasses, on_path, path};
    use super::*;

    // A trapezoid-like profile on the test grid: accelerate, cruise, decelerate to rest.
    const X: [f64; 5] = [0.0, 1.0, 1.0, 1.0, 0.0];
    const U: [f64; 4] = [2.0, 0.0, 0.0, -2.0];

    #[test]
    fn profile_is_consistent_in_s_and_t() {
        let mut t = [0.0; 5];
        let total = NominalProfile::fill_times(&GRID, &X, &mut t);
        // 0.5 s per accelerating stage, 0.25 s per cruising one.
        assert!((total - 1.5).abs() < 1e-12, "{t:?}");
        let prof = NominalProfile::new(&GRID, &X, &U, &t).unwrap_or_else(|e| std::panic!("{e}"));
        let (x, u) = prof.at_s(0.125);
        assert!((x - 0.5).abs() < 1e-12 && u == 2.0);
        let (st, u) = prof.at_time(0.25);
        assert!((st.s - 0.0625).abs() < 1e-12 && (st.sd - 0.5).abs() < 1e-12 && u == 2.0);
        let (x_from_t, _) = prof.at_s(st.s);
        assert!((x_from_t - st.x()).abs() < 1e-12);
        let (end, u) = prof.at_time(2.0);
        assert_eq!((end.s, end.sd, u), (1.0, 0.0, 0.0));
    }

    fn run_os(k_x: f64, start_sd: f64) -> (PathState, usize) {
        let p = path();
        let mut t = [0.0; 5];
        NominalProfile::fill_times(&GRID, &X, &mut t);
        let prof = NominalProfile::new(&GRID, &X, &U, &t).unwrap_or_else(|e| std::panic!("{e}"));
        let b = TorqueBounds::symmetric([1e3, 1e3]);
        let os = OnlineScaling::new(
            &p,
            &TwoMasses,
            prof,
            b,
            Gains::uniform(900.0, 60.0),
            k_x,
            1e-3,
        )
        .unwrap_or_else(|e| std::panic!("{e}"));
        let mut state = PathState {
            s: 0.3,
            sd: start_sd,
        };
        let mut ticks = 0;
        while ticks < 100 {
            let out = os.step(&state, &on_path(&p, &state));
            assert!(out.status.is_nominal());
            state = out.next;
            ticks += 1;
        }
        (state, ticks)
    }

    #[test]
    fn online_scaling_pulls_the_velocity_to_the_profile() {
        // Starting at x = 0.25 below the cruise x* = 1, the proportional law closes the gap.
        let (st, _) = run_os(20.0, 0.5);
        assert!((st.x() - 1.0).abs() < 0.05, "{st:?}");
        let (st0, _) = run_os(0.0, 0.5);
        assert!(
            (st0.x() - 0.25).abs() < 1e-9,
            "without gain x stays: {st0:?}"
        );
    }

    #[test]
    fn trajectory_tracking_on_the_trajectory_gives_the_feedforward_torque() {
        let p = path();
        let mut t = [0.0; 5];
        NominalProfile::fill_times(&GRID, &X, &mut t);
        let prof = NominalProfile::new(&GRID, &X, &U, &t).unwrap_or_else(|e| std::panic!("{e}"));
        let b = TorqueBounds::symmetric([1e3, 1e3]);
        let tt =
            TrajectoryTracking::new(&p, &TwoMasses, prof, b, Gains::uniform(900.0, 60.0), 1e-3)
                .unwrap_or_else(|e| std::panic!("{e}"));
        let (st, u) = prof.at_time(0.3);
        let pt = p.eval(st.s);
        let meas = on_path(&p, &st);
        let out = tt.step(0.3, &meas);
        let qdd: [f64; 2] = core::array::from_fn(|j| pt.dq[j] * u + pt.ddq[j] * st.x());
        let expected = [qdd[0], 2.0 * (qdd[1] + super::super::test_support::G)];
        for j in 0..2 {
            assert!((out.tau[j] - expected[j]).abs() < 1e-9);
        }
        assert!(out.status.is_nominal() && out.error_norm == 0.0);
        // An error is corrected: q ahead of q_d pushes back with −M K_p e.
        let ahead = JointState {
            q: [pt.q[0] + 0.01, pt.q[1]],
            ..meas
        };
        let out2 = tt.step(0.3, &ahead);
        assert!((out2.tau[0] - (expected[0] - 9.0)).abs() < 1e-9);
        // Done once the reference has reached the end.
        assert!(tt.step(1.5, &meas).status.done);
    }
}
