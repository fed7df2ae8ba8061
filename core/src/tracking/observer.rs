//! Disturbance observer: an estimate of the joint torque the model does not explain (an
//! unknown payload, friction, a model error), for the computed torque of the TOPT law
//! (issue 17 item 2; the thesis's law assumes an exact model, §6.3).
//!
//! **The observer.** The plant obeys `M(q) q̈ + n(q, q̇) = τ + τ_d`, `n = C(q, q̇) q̇ + g(q)`,
//! with `τ_d` the unmodelled torque. The generalized-momentum observer (De Luca and Mattone,
//! ICRA 2003) estimates `τ_d` without the joint acceleration: with `p = M q̇` and
//! `ṗ = τ + Cᵀq̇ − g + τ_d`, the residual
//! `r(t) = K_O (p(t) − p(0) − ∫₀ᵗ (τ + Cᵀq̇ − g + r) dt)` obeys `ṙ = K_O (τ_d − r)`: a
//! first-order low-pass of `τ_d` with bandwidth `K_O` \[1/s\]. The model here gives `n`, not
//! `C` alone; `Cᵀq̇ = Ṁ q̇ − C q̇` (the skew-symmetry of `Ṁ − 2C`), so `τ + Cᵀq̇ − g = τ − n + Ṁ q̇`.
//! Over one tick of the loop, with the torque held over the tick (a zero-order hold, as the
//! drives apply it) and the trapezoidal rule for `n` and for `∫ Ṁ q̇ ≈ (M_k − M_{k−1})
//! (q̇_k + q̇_{k−1})/2`, the momentum increment less the integral is
//! `M̄ (q̇_k − q̇_{k−1}) − dt (τ_{k−1} − n̄)` with `M̄`, `n̄` the means of tick k−1's and tick k's,
//! and the residual's update with `α = K_O dt` is
//!
//! `r_k = (1 − α) r_{k−1} + α (M̄ (q̇_k − q̇_{k−1}) / dt − τ_{k−1} + n̄)`,
//!
//! second-order accurate in `dt` (the one-sided rule left an error of the size of `dt` times the
//! rate of change of `τ − n`, which under a fast start from a large error was torque enough to
//! clamp).
//!
//! It needs `q` and `q̇` (no acceleration is differentiated from noisy velocities beyond one
//! difference, which the filter smooths), the torque applied in the previous tick, one mass
//! matrix and one `n` per tick; no allocation.
//!
//! **Where it enters.** The law compensates the estimate: `τ(u) = E u + F − r`
//! ([`super::ComputedTorque::compensate`]), so the torque-feasible interval of `u` is that of
//! the torque the plant needs. With the exact model `r` stays at the discretization error of
//! the secant (≈ 0 next to the torques), and Table 6.1 is unchanged.

use super::{JointState, TrackingDynamics, TrackingError};

/// The observer's default bandwidth `K_O` \[1/s\]: a time constant of 20 ms, 20 ticks of the
/// 1 ms loop, well above the loop's `K_d = 60`-dominated error dynamics settling (≈ 0.1 s) so
/// the estimate follows a payload's torque along the path, and far below `1/dt` so one noisy
/// velocity difference moves it by 5 % of its size.
pub const DEFAULT_OBSERVER_GAIN: f64 = 50.0;

/// The momentum observer's state (module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DisturbanceObserver<const DOF: usize> {
    alpha: f64,
    dt_s: f64,
    estimate: [f64; DOF],
    /// Tick k−1: `M`, `n`, `q̇` at its start and the torque applied over it (`None` until a
    /// whole tick was seen).
    previous: Option<Tick<DOF>>,
    /// Tick k's start, once [`DisturbanceObserver::update`] saw it; completed by
    /// [`DisturbanceObserver::record`].
    current: Option<Tick<DOF>>,
}

/// One tick's start state and applied torque.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Tick<const DOF: usize> {
    m: [[f64; DOF]; DOF],
    n: [f64; DOF],
    qd: [f64; DOF],
    tau: [f64; DOF],
}

impl<const DOF: usize> DisturbanceObserver<DOF> {
    /// An observer with bandwidth `gain_per_s` (`K_O`, \[1/s\]) for a loop of tick `dt_s`
    /// \[s\], the estimate at zero.
    ///
    /// # Errors
    /// [`TrackingError::InvalidParameter`] unless `dt_s > 0` and `0 < K_O dt ≤ 1` (finite; above
    /// `1/dt` the discrete filter overshoots).
    pub fn new(gain_per_s: f64, dt_s: f64) -> Result<Self, TrackingError> {
        let alpha = gain_per_s * dt_s;
        if !(dt_s.is_finite() && dt_s > 0.0 && alpha.is_finite() && alpha > 0.0 && alpha <= 1.0) {
            return Err(TrackingError::InvalidParameter);
        }
        Ok(Self {
            alpha,
            dt_s,
            estimate: [0.0; DOF],
            previous: None,
            current: None,
        })
    }

    /// The estimate `r` of the unmodelled joint torque \[N·m\].
    #[must_use]
    pub const fn estimate(&self) -> [f64; DOF] {
        self.estimate
    }

    /// Forgets the history and the estimate (a new run).
    pub fn reset(&mut self) {
        self.estimate = [0.0; DOF];
        self.previous = None;
        self.current = None;
    }

    /// Keeps the estimate but forgets the ticks seen: for a tick whose measurement is not
    /// fresh (a repeated sample), after which the next update would difference states more
    /// than one tick apart. The tick after next updates again.
    pub fn skip_tick(&mut self) {
        self.previous = None;
        self.current = None;
    }

    /// Updates the estimate with the state measured at the start of tick k (module docs) and
    /// returns it. Until a whole tick was recorded (after [`Self::new`], [`Self::reset`] or
    /// [`Self::skip_tick`]) it returns the estimate unchanged.
    #[allow(clippy::needless_range_loop)] // M, q̇ and the history in lock-step
    pub fn update<D: TrackingDynamics<DOF>>(
        &mut self,
        dynamics: &D,
        meas: &JointState<DOF>,
    ) -> [f64; DOF] {
        let now = Tick {
            m: dynamics.mass_matrix(&meas.q),
            n: dynamics.nonlinear_effects(&meas.q, &meas.qd),
            qd: meas.qd,
            tau: [0.0; DOF],
        };
        if let Some(prev) = self.previous {
            let inv_dt = 1.0 / self.dt_s;
            for i in 0..DOF {
                let mut momentum_rate = 0.0;
                for k in 0..DOF {
                    momentum_rate += 0.5 * (now.m[i][k] + prev.m[i][k]) * (now.qd[k] - prev.qd[k]);
                }
                let n_mean = 0.5 * (now.n[i] + prev.n[i]);
                let residual = momentum_rate * inv_dt - prev.tau[i] + n_mean;
                self.estimate[i] += self.alpha * (residual - self.estimate[i]);
            }
        }
        self.current = Some(now);
        self.estimate
    }

    /// Records the torque `tau` applied over tick k, whose start [`Self::update`] saw.
    pub fn record(&mut self, tau: &[f64; DOF]) {
        self.previous = self.current.take().map(|mut tick| {
            tick.tau = *tau;
            tick
        });
    }
}

#[cfg(test)]
#[allow(clippy::panic, clippy::needless_range_loop)] // tests fail by panicking; q, q̇, q̈ in lock-step
mod tests {
    extern crate std;
    use super::super::test_support::{G, TwoMasses};
    use super::*;

    #[test]
    fn gains_out_of_range_are_refused() {
        for (k, dt) in [
            (0.0, 1e-3),
            (-1.0, 1e-3),
            (1001.0, 1e-3),
            (f64::NAN, 1e-3),
            (50.0, 0.0),
            (50.0, f64::INFINITY),
        ] {
            assert!(
                DisturbanceObserver::<2>::new(k, dt).is_err(),
                "{k} {dt} accepted"
            );
        }
        assert!(DisturbanceObserver::<2>::new(1000.0, 1e-3).is_ok());
    }

    /// The model's `TwoMasses` against a plant with 1.5 × its masses and a constant 2 N·m
    /// pull on joint 0, driven by a sine torque: the plant's unmodelled torque is
    /// `τ_d = −0.5 M q̈ − 0.5 g − (2, 0)`; the estimate must follow it, lagging as a
    /// first-order filter of bandwidth K_O does, and start at zero.
    #[test]
    fn the_estimate_follows_the_unmodelled_torque_as_a_first_order_filter() {
        let dt = 1e-3;
        let gain = DEFAULT_OBSERVER_GAIN;
        let mut obs = DisturbanceObserver::<2>::new(gain, dt).unwrap_or_else(|e| panic!("{e:?}"));
        let mut meas = JointState {
            q: [0.0; 2],
            qd: [0.0; 2],
        };
        let mut filtered = [0.0f64; 2];
        let mut worst: f64 = 0.0;
        for k in 0..2000 {
            let est = obs.update(&TwoMasses, &meas);
            let t = k as f64 * dt;
            let tau = [
                3.0 * libm::sin(5.0 * t),
                2.0 * 2.0 * G + 4.0 * libm::cos(3.0 * t),
            ];
            // Plant over the tick (exact for the constant torque): M_p = 1.5 diag(1, 2).
            let qdd = [(tau[0] - 2.0) / 1.5, (tau[1] - 1.5 * 2.0 * G) / 3.0];
            let tau_d = [-0.5 * qdd[0] - 2.0, -0.5 * 2.0 * qdd[1] - 0.5 * 2.0 * G];
            // What the observer should give: the same filter applied to the true τ_d of the
            // previous tick (the observer sees tick k−1's torque at tick k).
            if k > 0 {
                worst = worst.max(
                    (est[0] - filtered[0])
                        .abs()
                        .max((est[1] - filtered[1]).abs()),
                );
            } else {
                assert_eq!(est, [0.0; 2]);
            }
            for j in 0..2 {
                filtered[j] += gain * dt * (tau_d[j] - filtered[j]);
            }
            obs.record(&tau);
            for j in 0..2 {
                meas.q[j] += meas.qd[j] * dt + 0.5 * qdd[j] * dt * dt;
                meas.qd[j] += qdd[j] * dt;
            }
        }
        // The model's M is constant, so the secant is exact: the two filters agree to rounding.
        assert!(worst < 1e-9, "{worst}");
        // And it converged onto a disturbance of the size expected (the filtered value).
        assert!(
            filtered[1] < -10.0 && obs.estimate()[1] < -10.0,
            "{filtered:?}"
        );
    }

    #[test]
    fn reset_forgets_the_history() {
        let mut obs = DisturbanceObserver::<2>::new(50.0, 1e-3).unwrap_or_else(|e| panic!("{e:?}"));
        let still = JointState {
            q: [0.0; 2],
            qd: [0.0; 2],
        };
        obs.update(&TwoMasses, &still);
        obs.record(&[0.0, 0.0]);
        // Holding zero torque against gravity at rest: the model says q̈₁ = −G, the plant stayed.
        let est = obs.update(&TwoMasses, &still);
        assert!(est[1] > 0.0, "{est:?}");
        obs.skip_tick();
        assert_eq!(
            obs.update(&TwoMasses, &still),
            est,
            "no update right after a skip"
        );
        obs.reset();
        assert_eq!(obs.estimate(), [0.0; 2]);
        assert_eq!(obs.update(&TwoMasses, &still), [0.0; 2]);
    }
}
