//! Time-optimal path tracking (thesis Chapter 6): the TOPT law, its two baselines and a
//! path-preserving safe stop, one allocation-free `step` per control tick.
//!
//! | file | controller | source |
//! |---|---|---|
//! | [`law`] | [`Topt`]: greedy path acceleration inside the robust controllable sets, computed torque | thesis §6.3.3, Conjecture 1; ARCHITECTURE.md "The TOPT control law" |
//! | [`baselines`] | [`OnlineScaling`] (track the nominal `ṡ²*(s)`) and [`TrajectoryTracking`] (computed torque on `q_d(t)`) | thesis §6.4, refs \[32\], \[120\] |
//! | [`safe_stop`] | [`SafeStop`]: the strongest admissible deceleration along the path, then hold | ARCHITECTURE.md "rt-runner" |
//! | [`supervision`] | [`Supervisor`]: start check, following-error windows, fallback-run limit (runner and `simulate` alike) | issue 17 item 4 |
//!
//! All controllers share the computed-torque tracking controller of thesis Eq. (6.5), written
//! with the error `e = q − p(s)` (the thesis uses `p − q`, so its `+K_p e + K_d ė` become
//! minus signs here):
//!
//! `τ = M(q)(q̈_d − K_d ė − K_p e) + C(q, q̇) q̇ + g(q)`, `q̈_d = p'(s) s̈ + p''(s) ṡ²`,
//!
//! which is affine in the path acceleration `u = s̈` (thesis Eq. 6.6):
//! `τ(u) = E u + F` with `E = M(q) p'(s)` (= `â`) and
//! `F = M(q)(p''(s) ṡ² − K_d ė − K_p e) + C(q, q̇) q̇ + g(q)` (= `b̂ ṡ² + ĉ`). See
//! [`ComputedTorque`]. With zero tracking error `E u + F` is the nominal inverse-dynamics torque
//! `a u + b x + c` of thesis Eq. (3.5).
//!
//! The path state `(s, ṡ)` is advanced over one tick exactly (constant acceleration):
//! `s += ṡ dt + u dt²/2`, `ṡ += u dt`, `ṡ ≥ 0`. The baselines advance it by the chosen `u`;
//! [`Topt`] advances it by the path acceleration the *clamped* torque produces
//! ([`ComputedTorque::path_acceleration`], a reference governor: `s` never outruns the arm).
//!
//! Symbols: [`crate::notation`].

pub mod baselines;
pub mod law;
pub mod observer;
pub mod safe_stop;
mod set_tracking;
pub mod supervision;

use core::fmt;

pub use baselines::{NominalProfile, OnlineScaling, TrajectoryTracking};
pub use law::Topt;
pub use observer::{DEFAULT_OBSERVER_GAIN, DisturbanceObserver};
pub use safe_stop::SafeStop;
pub use set_tracking::TickGrasp;
pub use supervision::{StartRefused, SupervisionLimits, Supervisor, Trip};

use crate::dynamics::Robot;
use crate::path::PathPoint;
use crate::topp::Interval;

/// `|E_j|` \[N·m per unit s̈\] at or below which joint j's torque does not depend on `u`: the
/// bound `τ_min ≤ E_j u + F_j ≤ τ_max` is then checked on `F_j` alone. Far below any real
/// `M p'` (≥ 1e-6 where the joint moves at all) and far above rounding of a zero `p'` (0).
pub const E_ZERO: f64 = 1e-12;

/// The path is finished when `s ≥ s_N − S_DONE_TOL` (the thesis's simulation ran while
/// `s < 1 − 1e-5`, Ch. 6 code). The remaining 1e-5 of the path is below the position resolution
/// of the tick (ṡ dt at ṡ ≈ 0.01 already covers it).
pub const S_DONE_TOL: f64 = 1e-5;

/// Smallest remaining distance `δ` a steering interval `(K − x)/(2δ)` divides by (the Online
/// Scaling terminal guard; the floor of [`next_gridpoint`] at rest), so that it stays finite
/// when `s` sits on (or past) its target.
pub const DELTA_MIN: f64 = 1e-12;

/// A torque is reported as clamped only when `E u + F` leaves a bound by more than this,
/// relative to `max(|bound|, 1 N·m)`: at a binding joint `u = (τ_max − F)/E` gives back
/// `τ_max` only to a few ulp. The value is clamped into the bounds either way.
pub const TAU_CLAMP_TOL_REL: f64 = 1e-9;

/// Joint-state measurement: `q` \[rad or m\], `q̇` \[rad/s or m/s\].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointState<const DOF: usize> {
    /// Joint positions.
    pub q: [f64; DOF],
    /// Joint velocities.
    pub qd: [f64; DOF],
}

/// The path-parameterization state: position `s` and velocity `ṡ ≥ 0` \[1/s\].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PathState {
    /// Path position s.
    pub s: f64,
    /// Path velocity ṡ.
    pub sd: f64,
}

impl PathState {
    /// Squared path velocity `x = ṡ²`.
    #[inline]
    pub fn x(&self) -> f64 {
        self.sd * self.sd
    }

    /// The state after one tick of constant path acceleration `u` over `dt_s`:
    /// `s + ṡ dt + u dt²/2`, `max(ṡ + u dt, 0)`. When `ṡ` would turn negative the motion stops
    /// at rest where it reaches `ṡ = 0` (the path is never walked backwards, thesis Eq. 6.11).
    #[inline]
    pub fn advance(&self, u: f64, dt_s: f64) -> PathState {
        let sd = self.sd + u * dt_s;
        if sd >= 0.0 {
            PathState {
                s: self.s + self.sd * dt_s + 0.5 * u * dt_s * dt_s,
                sd,
            }
        } else {
            // Stops within the tick, after ṡ / |u| (u < 0 here).
            let t_stop = if u < 0.0 { -self.sd / u } else { 0.0 };
            PathState {
                s: self.s + 0.5 * self.sd * t_stop,
                sd: 0.0,
            }
        }
    }
}

/// Diagonal PD gains of the computed-torque tracking controller (thesis Eq. 6.5).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gains<const DOF: usize> {
    /// Position gains K_p \[1/s²\].
    pub kp: [f64; DOF],
    /// Velocity gains K_d \[1/s\].
    pub kd: [f64; DOF],
}

impl<const DOF: usize> Gains<DOF> {
    /// The same gains on every joint (the thesis experiment: K_p = 900, K_d = 60, critically
    /// damped at 30 rad/s).
    pub const fn uniform(kp: f64, kd: f64) -> Self {
        Gains {
            kp: [kp; DOF],
            kd: [kd; DOF],
        }
    }
}

/// Joint torque bounds `τ_min ≤ τ ≤ τ_max` \[N·m or N\] (thesis Eq. 6.2).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TorqueBounds<const DOF: usize> {
    /// τ_min.
    pub lo: [f64; DOF],
    /// τ_max.
    pub hi: [f64; DOF],
}

impl<const DOF: usize> TorqueBounds<DOF> {
    /// `±tau_max`.
    pub fn symmetric(tau_max: [f64; DOF]) -> Self {
        TorqueBounds {
            lo: tau_max.map(|t| -t),
            hi: tau_max,
        }
    }

    /// `τ` clamped into the bounds, and whether any joint left them by more than
    /// [`TAU_CLAMP_TOL_REL`].
    #[inline]
    #[allow(clippy::needless_range_loop)] // three arrays in lock-step
    pub fn clamp(&self, tau: &[f64; DOF]) -> ([f64; DOF], bool) {
        let mut out = *tau;
        let mut clamped = false;
        for j in 0..DOF {
            let t = out[j].max(self.lo[j]).min(self.hi[j]);
            let scale = libm::fabs(self.lo[j]).max(libm::fabs(self.hi[j])).max(1.0);
            let scale = if scale.is_finite() { scale } else { 1.0 };
            let within = libm::fabs(t - out[j]) <= TAU_CLAMP_TOL_REL * scale;
            clamped |= !within;
            out[j] = t;
        }
        (out, clamped)
    }

    /// Largest `τ_j / τ_max,j` (for `τ_j ≥ 0`) or `τ_j / τ_min,j` (for `τ_j < 0`) over the
    /// joints: ≤ 1 inside symmetric-about-zero bounds.
    #[allow(clippy::needless_range_loop)] // three arrays in lock-step
    pub fn ratio(&self, tau: &[f64; DOF]) -> f64 {
        let mut r: f64 = 0.0;
        for j in 0..DOF {
            let rj = if tau[j] >= 0.0 {
                tau[j] / self.hi[j]
            } else {
                tau[j] / self.lo[j]
            };
            if rj.is_nan() {
                return f64::INFINITY;
            }
            r = r.max(rj);
        }
        r
    }

    fn is_valid(&self) -> bool {
        (0..DOF).all(|j| !self.lo[j].is_nan() && !self.hi[j].is_nan() && self.lo[j] <= self.hi[j])
    }
}

/// The dynamics a computed-torque controller needs: `M(q)` and `C(q, q̇) q̇ + g(q)`.
pub trait TrackingDynamics<const DOF: usize> {
    /// The joint-space mass matrix `M(q)`, row-major.
    fn mass_matrix(&self, q: &[f64; DOF]) -> [[f64; DOF]; DOF];
    /// `C(q, q̇) q̇ + g(q)`.
    fn nonlinear_effects(&self, q: &[f64; DOF], qd: &[f64; DOF]) -> [f64; DOF];
}

impl<const DOF: usize> TrackingDynamics<DOF> for Robot<DOF> {
    #[inline]
    fn mass_matrix(&self, q: &[f64; DOF]) -> [[f64; DOF]; DOF] {
        Robot::mass_matrix(self, q)
    }
    #[inline]
    fn nonlinear_effects(&self, q: &[f64; DOF], qd: &[f64; DOF]) -> [f64; DOF] {
        Robot::nonlinear_effects(self, q, qd)
    }
}

/// The computed torque `τ(u) = E u + F` of thesis Eq. (6.5)/(6.6) at one tick, with the
/// tracking error it was computed from.
#[derive(Debug, Clone, Copy, PartialEq)]
#[allow(non_snake_case)] // E and F are the matrix-style symbols of ARCHITECTURE.md
pub struct ComputedTorque<const DOF: usize> {
    /// Position error `e = q − p(s)` \[rad\].
    pub e: [f64; DOF],
    /// Velocity error `ė = q̇ − p'(s) ṡ` \[rad/s\].
    pub ed: [f64; DOF],
    /// `E = M(q) p'(s)` (the thesis's `â`).
    pub E: [f64; DOF],
    /// `F = M(q)(p''(s) ṡ² − K_d ė − K_p e) + C(q, q̇) q̇ + g(q)` (the thesis's `b̂ ṡ² + ĉ`).
    pub F: [f64; DOF],
    /// The commanded joint acceleration per unit path acceleration, `∂q̈/∂u`: the path tangent
    /// `p'(s)` for [`Self::new`] (so `E = M(q) dq_du`).
    pub dq_du: [f64; DOF],
    /// The commanded joint acceleration at `u = 0`: `p''(s) ṡ² − K_d ė − K_p e` for
    /// [`Self::new`] (the commanded `q̈` is `dq_du u + acc`).
    pub acc: [f64; DOF],
}

#[allow(non_snake_case)]
impl<const DOF: usize> ComputedTorque<DOF> {
    /// Thesis Eq. (6.5) at path point `pt = (p, p', p'')(s)`, path velocity `sd`, measured
    /// `state`: one mass matrix and one nonlinear-effects evaluation at the measured `q, q̇`.
    #[inline]
    pub fn new<D: TrackingDynamics<DOF>>(
        dynamics: &D,
        gains: &Gains<DOF>,
        pt: &PathPoint<DOF>,
        sd: f64,
        state: &JointState<DOF>,
    ) -> Self {
        let mut e = [0.0; DOF];
        let mut ed = [0.0; DOF];
        // The acceleration part of F before M: p'' ṡ² − K_d ė − K_p e.
        let mut acc = [0.0; DOF];
        let x = sd * sd;
        for j in 0..DOF {
            e[j] = state.q[j] - pt.q[j];
            ed[j] = state.qd[j] - pt.dq[j] * sd;
            acc[j] = pt.ddq[j] * x - gains.kd[j] * ed[j] - gains.kp[j] * e[j];
        }
        Self::from_acceleration(dynamics, &pt.dq, &acc, state, e, ed)
    }

    /// `E = M dq_du`, `F = M acc + C q̇ + g`: the general affine computed torque
    /// `τ(u) = M(q)(dq_du u + acc) + C(q, q̇) q̇ + g(q)`.
    #[inline]
    pub fn from_acceleration<D: TrackingDynamics<DOF>>(
        dynamics: &D,
        dq_du: &[f64; DOF],
        acc: &[f64; DOF],
        state: &JointState<DOF>,
        e: [f64; DOF],
        ed: [f64; DOF],
    ) -> Self {
        let m = dynamics.mass_matrix(&state.q);
        let nle = dynamics.nonlinear_effects(&state.q, &state.qd);
        let mut E = [0.0; DOF];
        let mut F = nle;
        for (i, row) in m.iter().enumerate() {
            let mut ei = 0.0;
            let mut fi = 0.0;
            for k in 0..DOF {
                ei += row[k] * dq_du[k];
                fi += row[k] * acc[k];
            }
            E[i] = ei;
            F[i] += fi;
        }
        ComputedTorque {
            e,
            ed,
            E,
            F,
            dq_du: *dq_du,
            acc: *acc,
        }
    }

    /// Compensates an estimate of the unmodelled joint torque `r` (the plant obeys
    /// `M q̈ + n = τ + r`, [`DisturbanceObserver`]): `F ← F − r`, so `E u + F` is the torque the
    /// plant needs and the torque-feasible interval is that of it. `r = 0` leaves `F` bit for bit.
    #[inline]
    pub fn compensate(&mut self, r: &[f64; DOF]) {
        for (f, r) in self.F.iter_mut().zip(r) {
            *f -= r;
        }
    }

    /// `τ(u) = E u + F`.
    #[inline]
    pub fn torque(&self, u: f64) -> [f64; DOF] {
        core::array::from_fn(|j| self.E[j] * u + self.F[j])
    }

    /// The torque-feasible interval of `u`: `τ_min ≤ E u + F ≤ τ_max` joint by joint
    /// (thesis Eq. 6.14 with the online coefficients). `lo > hi` when it is empty; a joint with
    /// `|E_j| ≤ E_ZERO` whose `F_j` is out of bounds empties it.
    #[inline]
    pub fn feasible_u(&self, bounds: &TorqueBounds<DOF>) -> (f64, f64) {
        let (mut lo, mut hi) = (f64::NEG_INFINITY, f64::INFINITY);
        for j in 0..DOF {
            let (e, f) = (self.E[j], self.F[j]);
            let (t_lo, t_hi) = (bounds.lo[j], bounds.hi[j]);
            if e > E_ZERO {
                lo = lo.max((t_lo - f) / e);
                hi = hi.min((t_hi - f) / e);
            } else if e < -E_ZERO {
                lo = lo.max((t_hi - f) / e);
                hi = hi.min((t_lo - f) / e);
            } else if f < t_lo || f > t_hi || f.is_nan() {
                return (f64::INFINITY, f64::NEG_INFINITY);
            }
        }
        if lo.is_nan() || hi.is_nan() {
            return (f64::INFINITY, f64::NEG_INFINITY);
        }
        (lo, hi)
    }

    /// The worst torque violation at `u` \[N·m\]:
    /// `V(u) = max_j max(0, E_j u + F_j − τ_max,j, τ_min,j − E_j u − F_j)`, zero exactly on the
    /// torque-feasible interval. Convex and piecewise linear in `u` (a maximum of affine
    /// functions).
    pub fn worst_violation(&self, bounds: &TorqueBounds<DOF>, u: f64) -> f64 {
        let tau = self.torque(u);
        let mut v: f64 = 0.0;
        for ((t, lo), hi) in tau.iter().zip(&bounds.lo).zip(&bounds.hi) {
            v = v.max(t - hi).max(lo - t);
        }
        v
    }

    /// The set of minimisers of the worst torque violation [`Self::worst_violation`] over
    /// `u ∈ [lo, hi]` (`lo ≤ hi`), as `(least, greatest)`: the fallback of the TOPT law when the
    /// torque-feasible interval is empty or misses the set interval (thesis §6.3.3 gives no rule
    /// there; see [`Topt::step`]).
    ///
    /// Exact, `O(DOF²)`, no allocation. Each joint with `|E_j| > E_ZERO` contributes one
    /// increasing line `α_i u + β_i` (its upper violation if `E_j > 0`, else its lower one) and
    /// one decreasing line `γ_k u + η_k`; a joint with `|E_j| ≤ E_ZERO` a constant. With
    /// `g` = the maximum of the increasing lines and `h` that of the decreasing ones, `g ≥ h`
    /// exactly for `u ≥ u* = min_i max_k u_ik`, `u_ik` the crossing of lines i and k (the
    /// breakpoints), so `V = max(g, h, c₀)` is least at `u*` with value `V* = V(u*)`; its
    /// minimisers are `{g ≤ V*} ∩ {h ≤ V*} = [max_k (V* − η_k)/γ_k, min_i (V* − β_i)/α_i]`
    /// (the whole line when no joint depends on `u`). That interval is then clipped into
    /// `[lo, hi]`: `V` is convex, so over `[lo, hi]` it is least at the point nearest to its
    /// minimisers. When the torque interval is not empty `V* = 0` and the minimisers are that
    /// interval.
    #[allow(clippy::needless_range_loop)] // E, F and the bounds in lock-step
    pub fn least_violation(&self, bounds: &TorqueBounds<DOF>, lo: f64, hi: f64) -> (f64, f64) {
        // Lines (slope, offset) per joint: increasing and decreasing.
        let mut rising = [(0.0, 0.0); DOF];
        let mut falling = [(0.0, 0.0); DOF];
        let mut lines = 0;
        let mut floor: f64 = 0.0;
        for j in 0..DOF {
            let (e, f) = (self.E[j], self.F[j]);
            let over = (e, f - bounds.hi[j]); // E u + F − τ_max
            let under = (-e, bounds.lo[j] - f); // τ_min − E u − F
            if e > E_ZERO {
                (rising[lines], falling[lines]) = (over, under);
                lines += 1;
            } else if e < -E_ZERO {
                (rising[lines], falling[lines]) = (under, over);
                lines += 1;
            } else {
                floor = floor.max(over.1).max(under.1);
            }
        }
        let (rising, falling) = (&rising[..lines], &falling[..lines]);
        let (mut least, mut greatest) = (f64::NEG_INFINITY, f64::INFINITY);
        if lines > 0 {
            let mut u_star = f64::INFINITY;
            for &(a, b) in rising {
                let mut crossing = f64::NEG_INFINITY;
                for &(c, d) in falling {
                    crossing = crossing.max((d - b) / (a - c));
                }
                u_star = u_star.min(crossing);
            }
            let v_star = self.worst_violation(bounds, u_star).max(floor);
            for &(a, b) in rising {
                greatest = greatest.min((v_star - b) / a);
            }
            for &(c, d) in falling {
                least = least.max((v_star - d) / c);
            }
            // Rounding can cross the two ends of a single minimiser; u* is one.
            least = least.min(u_star);
            greatest = greatest.max(u_star);
        }
        if greatest < lo {
            (lo, lo)
        } else if least > hi {
            (hi, hi)
        } else {
            (least.max(lo), greatest.min(hi))
        }
    }

    /// The path acceleration the torque `tau` produces under the model, when `E u + F` was
    /// commanded (`tau` is that torque after clamping): the component along the path tangent
    /// of the model's joint acceleration `q̈ = M⁻¹(τ − C q̇ − g)` in the kinetic-energy metric,
    ///
    /// `u_τ = u + p'ᵀ(τ − (E u + F)) / (p'ᵀ E)`, `p' = dq_du`, `p'ᵀ E = p'ᵀ M p' > 0`,
    ///
    /// i.e. the least-squares `u` in the `M⁻¹`-weighted torque norm, or the power balance along
    /// the path of the reduced dynamics (thesis Eq. 3.5 premultiplied by `p'ᵀ`). `u_τ = u` when
    /// nothing was clamped; `u` itself where the path does not move the joints (`p'ᵀ E` ≤
    /// [`E_ZERO`]).
    pub fn path_acceleration(&self, tau: &[f64; DOF], u: f64) -> f64 {
        let commanded = self.torque(u);
        let (mut power, mut inertia) = (0.0, 0.0);
        for j in 0..DOF {
            power += self.dq_du[j] * (tau[j] - commanded[j]);
            inertia += self.dq_du[j] * self.E[j];
        }
        if inertia > E_ZERO {
            u + power / inertia
        } else {
            u
        }
    }

    /// Norm of the position error `‖e‖₂` \[rad\].
    pub fn error_norm(&self) -> f64 {
        libm::sqrt(self.e.iter().map(|v| v * v).sum())
    }
}

/// `min(max(v, lo), hi)`: unlike `f64::clamp` it does not panic when `lo > hi` (it returns
/// `hi` then).
#[inline]
pub fn clip(v: f64, lo: f64, hi: f64) -> f64 {
    v.max(lo).min(hi)
}

/// The gridpoint `j` the set interval steers toward and the remaining distance `δ = s_j − s`
/// (ARCHITECTURE.md step 4: the remaining distance, not the full stage length).
///
/// `j` is the first gridpoint at least one tick's braking distance `½ ṡ dt` ahead (at most N;
/// at rest, the first with `s_j > s`), and `δ ≥ max(½ ṡ dt, DELTA_MIN)`. The thesis aims at
/// the next gridpoint however close: in the tick that crosses it `1/(2δ)` grows without bound
/// (set intervals of −5847 were seen there), although that tick lands past `s_j` whatever `u`
/// is. Aiming at the one after keeps the interval to the scale of a stage; at the path end,
/// the floor makes the lower end of the set interval `−ṡ/dt` at worst (to rest within the
/// tick), the deceleration the path state can still realise. In every tick that does not
/// cross a gridpoint this is the thesis's rule (Table 6.1 is unchanged).
#[inline]
pub fn next_gridpoint(grid: &[f64], s: f64, sd: f64, dt_s: f64) -> (usize, f64) {
    let n = grid.len().saturating_sub(1);
    let reach = (0.5 * sd.max(0.0) * dt_s).max(DELTA_MIN);
    let j = grid.partition_point(|&g| g < s + reach).min(n);
    let s_j = grid.get(j).copied().unwrap_or(s);
    (j, (s_j - s).max(reach))
}

/// The interval of `u` that steers `x` into `K_j` over the remaining distance `δ`:
/// `[(K_lo − x)/(2δ), (K_hi − x)/(2δ)]` (thesis Eq. 6.13 from the current state).
#[inline]
pub fn set_interval(k_j: Interval, x: f64, delta: f64) -> (f64, f64) {
    let inv = 0.5 / delta;
    ((k_j.lo - x) * inv, (k_j.hi - x) * inv)
}

/// What happened in one controller tick. Several flags can be set at once (e.g. a fallback
/// tick whose torque was then clamped); a tick with none set is nominal ([`Self::is_nominal`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct StepStatus {
    /// The torque-feasible interval of `u` did not meet the (robust) set interval, or was
    /// empty: the fallback `u` of ARCHITECTURE.md step 5 was used.
    pub fallback: bool,
    /// `E u + F` left the torque bounds and was clamped (step 6).
    pub clamped: bool,
    /// The new path position reached the end: `s ≥ s_N − S_DONE_TOL` (step 7).
    pub done: bool,
    /// With `done`: whether the path velocity lands in the terminal set `K_N`, i.e. whether
    /// the new `x` continued with the tick's `u` over the remaining `s_N − s` (at most
    /// `S_DONE_TOL`) gives `x + 2(s_N − s)u ∈ K_N`. (At `s = s_N − S_DONE_TOL` itself, `x` is
    /// still `2|u| S_DONE_TOL` above the end velocity of a decelerating profile.) A `done`
    /// tick without it is a terminal-velocity miss the caller should report.
    pub in_terminal_set: bool,
    /// A grasp is kept ([`Topt::with_grasp`]) and no `u` in the torque-feasible interval
    /// keeps the object's wrench in its polytope at the measured state: the torque-feasible
    /// `u` of least slip was taken (inside the set interval where the two meet; the object may
    /// slip this tick).
    pub grasp_unmet: bool,
}

impl StepStatus {
    /// No fallback, no clamp, not done.
    pub fn is_nominal(&self) -> bool {
        !self.fallback && !self.clamped && !self.done
    }
}

/// The result of one tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepOutput<const DOF: usize> {
    /// Joint torques to hold over the tick, within the bounds \[N·m\].
    pub tau: [f64; DOF],
    /// `E u + F` before clamping \[N·m\] (equal to `tau` unless `status.clamped`).
    pub tau_unclamped: [f64; DOF],
    /// The path acceleration commanded, `τ = E u + F` before clamping \[1/s²\].
    pub u: f64,
    /// The path acceleration the path state was advanced by \[1/s²\]: `u`, except for
    /// [`Topt`] on a clamped tick, where it is what the clamped torque produces
    /// ([`ComputedTorque::path_acceleration`]).
    pub u_path: f64,
    /// Path state after the tick.
    pub next: PathState,
    /// Position error `e = q − p(s)` at the start of the tick \[rad\] (for TT, `q − q_d`).
    pub error: [f64; DOF],
    /// Its norm `‖e‖₂` \[rad\].
    pub error_norm: f64,
    /// Flags.
    pub status: StepStatus,
}

impl<const DOF: usize> StepOutput<DOF> {
    /// Step 6's output: `τ = E u + F` of `ct` clamped into `bounds` (`status.clamped` set
    /// accordingly), with the new path state `next` and the error norm of `ct`.
    #[inline]
    pub(crate) fn with_torque(
        ct: &ComputedTorque<DOF>,
        bounds: &TorqueBounds<DOF>,
        u: f64,
        next: PathState,
        mut status: StepStatus,
    ) -> Self {
        let tau_unclamped = ct.torque(u);
        let (tau, clamped) = bounds.clamp(&tau_unclamped);
        status.clamped = clamped;
        StepOutput {
            tau,
            tau_unclamped,
            u,
            u_path: u,
            next,
            error: ct.e,
            error_norm: ct.error_norm(),
            status,
        }
    }
}

/// Why a controller could not be set up.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TrackingError {
    /// The grid has fewer than two gridpoints.
    GridTooShort {
        /// How many were given.
        gridpoints: usize,
    },
    /// A slice that must have one entry per gridpoint (or per stage) has another length.
    LengthMismatch {
        /// Which slice.
        what: Slice,
        /// Expected length.
        expected: usize,
        /// Given length.
        given: usize,
    },
    /// The grid is not finite and strictly increasing at this gridpoint.
    GridNotIncreasing {
        /// The first offending gridpoint.
        gridpoint: usize,
    },
    /// A set `K_i` is NaN or has `lo > hi`.
    InvalidSet {
        /// The gridpoint.
        gridpoint: usize,
    },
    /// A torque bound is NaN or `τ_min > τ_max` somewhere.
    InvalidTorqueBounds,
    /// The tick `dt` is not finite and positive, or a gain is not finite.
    InvalidParameter,
}

/// Which slice a [`TrackingError::LengthMismatch`] is about.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Slice {
    /// Sets `K_i` (one per gridpoint).
    Sets,
    /// Nominal squared path velocities `x*_i` (one per gridpoint).
    ProfileX,
    /// Nominal path accelerations `u*_i` (one per stage).
    ProfileU,
    /// Nominal times `t_i` (one per gridpoint).
    ProfileT,
}

impl fmt::Display for TrackingError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            TrackingError::GridTooShort { gridpoints } => {
                write!(f, "{gridpoints} gridpoints given, at least 2 are needed")
            }
            TrackingError::LengthMismatch {
                what,
                expected,
                given,
            } => write!(f, "{what:?}: {given} entries given, {expected} expected"),
            TrackingError::GridNotIncreasing { gridpoint } => {
                write!(f, "gridpoint {gridpoint} is not finite or not increasing")
            }
            TrackingError::InvalidSet { gridpoint } => {
                write!(f, "set K_{gridpoint} is NaN or has lo > hi")
            }
            TrackingError::InvalidTorqueBounds => {
                write!(f, "torque bounds are NaN or have lo > hi")
            }
            TrackingError::InvalidParameter => {
                write!(f, "dt must be finite and positive and the gains finite")
            }
        }
    }
}

impl core::error::Error for TrackingError {}

/// Checks shared by every controller: a finite, strictly increasing grid of ≥ 2 points, sets
/// of the same length with `lo ≤ hi`, valid bounds, `dt > 0`, finite gains.
pub(crate) fn validate<const DOF: usize>(
    grid: &[f64],
    k: &[Interval],
    bounds: &TorqueBounds<DOF>,
    gains: &Gains<DOF>,
    dt_s: f64,
) -> Result<(), TrackingError> {
    validate_grid(grid)?;
    if k.len() != grid.len() {
        return Err(TrackingError::LengthMismatch {
            what: Slice::Sets,
            expected: grid.len(),
            given: k.len(),
        });
    }
    for (i, set) in k.iter().enumerate() {
        if set.lo.is_nan() || set.hi.is_nan() || set.lo > set.hi {
            return Err(TrackingError::InvalidSet { gridpoint: i });
        }
    }
    validate_params(bounds, gains, dt_s)
}

/// Valid bounds, `dt > 0`, finite gains.
pub(crate) fn validate_params<const DOF: usize>(
    bounds: &TorqueBounds<DOF>,
    gains: &Gains<DOF>,
    dt_s: f64,
) -> Result<(), TrackingError> {
    if !bounds.is_valid() {
        return Err(TrackingError::InvalidTorqueBounds);
    }
    let gains_ok = gains.kp.iter().chain(&gains.kd).all(|g| g.is_finite());
    if !(dt_s.is_finite() && dt_s > 0.0 && gains_ok) {
        return Err(TrackingError::InvalidParameter);
    }
    Ok(())
}

pub(crate) fn validate_grid(grid: &[f64]) -> Result<(), TrackingError> {
    if grid.len() < 2 {
        return Err(TrackingError::GridTooShort {
            gridpoints: grid.len(),
        });
    }
    let mut prev = f64::NEG_INFINITY;
    for (i, &s) in grid.iter().enumerate() {
        if !s.is_finite() || s <= prev {
            return Err(TrackingError::GridNotIncreasing { gridpoint: i });
        }
        prev = s;
    }
    Ok(())
}

#[cfg(test)]
#[allow(clippy::panic, clippy::needless_range_loop)] // tests fail by panicking
pub(crate) mod test_support {
    //! What the unit tests of the controllers share: a small model — two decoupled masses (1
    //! and 2) on prismatic joints, the second along gravity, so `M = diag(1, 2)`,
    //! `C q̇ + g = (0, 2 G)` — a path, a grid, and a perfect plant.
    extern crate std;
    use super::{JointState, PathState, TrackingDynamics};
    use crate::dynamics::InverseDynamics;
    use crate::path::{CubicSpline, EndCondition, Path, PiecewiseCubic};

    /// The test path: a not-a-knot spline in the plane through three points.
    pub fn path() -> PiecewiseCubic<2, 4> {
        CubicSpline::new(
            &[0.0, 0.5, 1.0],
            &[[0.0, 0.0], [0.4, -0.3], [1.0, 0.2]],
            EndCondition::NotAKnot,
        )
        .unwrap_or_else(|e| std::panic!("{e}"))
    }

    /// The test grid: four equal stages over `s ∈ [0, 1]`.
    pub const GRID: [f64; 5] = [0.0, 0.25, 0.5, 0.75, 1.0];

    /// The joint state exactly on the path at `state` (a perfect plant).
    pub fn on_path(p: &impl Path<2>, state: &PathState) -> JointState<2> {
        let pt = p.eval(state.s);
        JointState {
            q: pt.q,
            qd: pt.dq.map(|d| d * state.sd),
        }
    }

    pub struct TwoMasses;
    pub const G: f64 = 9.81;

    impl TrackingDynamics<2> for TwoMasses {
        fn mass_matrix(&self, _q: &[f64; 2]) -> [[f64; 2]; 2] {
            [[1.0, 0.0], [0.0, 2.0]]
        }
        fn nonlinear_effects(&self, _q: &[f64; 2], _qd: &[f64; 2]) -> [f64; 2] {
            [0.0, 2.0 * G]
        }
    }

    impl InverseDynamics<2> for TwoMasses {
        fn inverse_dynamics(&self, _q: &[f64; 2], _qd: &[f64; 2], qdd: &[f64; 2]) -> [f64; 2] {
            [qdd[0], 2.0 * (qdd[1] + G)]
        }
    }
}

#[cfg(test)]
#[allow(clippy::panic, clippy::needless_range_loop, non_snake_case)] // tests fail by panicking; E, F
mod tests {
    extern crate std;
    use super::*;

    #[test]
    fn advance_is_exact_for_constant_acceleration_and_stops_at_rest() {
        let st = PathState { s: 0.2, sd: 1.0 };
        let n = st.advance(2.0, 0.01);
        assert!((n.s - (0.2 + 0.01 + 0.0001)).abs() < 1e-15);
        assert!((n.sd - 1.02).abs() < 1e-15);
        // Decelerating to rest inside the tick: s advances by ṡ²/(2|u|) and ṡ = 0.
        let n = PathState { s: 0.0, sd: 0.01 }.advance(-100.0, 0.001);
        assert_eq!(n.sd, 0.0);
        assert!((n.s - 0.5e-6).abs() < 1e-18);
    }

    /// Random-case count of the least-violation property test (raise it for a long run).
    const CASES: u32 = 512;
    /// Points of the brute-force grid over the range.
    const GRID_POINTS: usize = 20_001;

    /// `ComputedTorque` of three joints with the given `E`, `F` (no error, unit tangent).
    fn ct3(E: [f64; 3], F: [f64; 3]) -> ComputedTorque<3> {
        ComputedTorque {
            e: [0.0; 3],
            ed: [0.0; 3],
            E,
            F,
            dq_du: [1.0; 3],
            acc: [0.0; 3],
        }
    }

    /// `E_j`: zero (the joint does not depend on u) one time in six, else ±[0.05, 20].
    fn e_strategy() -> impl proptest::strategy::Strategy<Value = f64> {
        use proptest::prelude::*;
        prop_oneof![
            1 => Just(0.0),
            5 => (0.05f64..20.0, any::<bool>()).prop_map(|(m, neg)| if neg { -m } else { m }),
        ]
    }

    /// Against brute force: the worst violation on a fine grid of the range `[lo, hi]`, for
    /// random `E`, `F`, bounds (torque intervals empty or not) and ranges. The exact minimiser
    /// is no worse than any grid point, and the greatest (least) grid point within `tol` of the
    /// grid's minimum is within two grid steps of the greatest (least) minimiser returned.
    #[test]
    fn least_violation_matches_a_brute_force_minimiser_on_a_fine_grid() {
        use proptest::prelude::*;
        use proptest::test_runner::{Config, RngAlgorithm, TestRng, TestRunner};
        let mut runner = TestRunner::new_with_rng(
            Config {
                cases: CASES,
                failure_persistence: None,
                ..Config::default()
            },
            TestRng::from_seed(RngAlgorithm::ChaCha, &[17u8; 32]),
        );
        // E_j, F_j, τ_min,j, τ_max,j.
        let joint = || (e_strategy(), -100.0f64..100.0, -50.0f64..0.0, 0.0f64..50.0);
        let case = ([joint(), joint(), joint()], -200.0f64..200.0, 0.0f64..200.0);
        let result = runner.run(&case, |(joints, lo, width)| {
            let hi = lo + width;
            let ct = ct3(joints.map(|j| j.0), joints.map(|j| j.1));
            let bounds = TorqueBounds {
                lo: joints.map(|j| j.2),
                hi: joints.map(|j| j.3),
            };
            let (least, greatest) = ct.least_violation(&bounds, lo, hi);
            prop_assert!(lo <= least && least <= greatest && greatest <= hi);
            let v = |u: f64| ct.worst_violation(&bounds, u);
            let step = width / (GRID_POINTS - 1) as f64;
            let grid = (0..GRID_POINTS).map(|k| lo + step * k as f64);
            let v_min = grid.clone().map(v).fold(f64::INFINITY, f64::min);
            // Rounding of V at |u| ≤ 200, |E| ≤ 20, |F| ≤ 100.
            let tol = 1e-9;
            prop_assert!(v(greatest) <= v_min + tol, "{} > {v_min}", v(greatest));
            prop_assert!(v(least) <= v_min + tol, "{} > {v_min}", v(least));
            // The slopes are ≥ 0.05, so two grid steps past a minimiser V rises by ≥ 0.1 step.
            let near = |u: f64| v(u) <= v_min + tol.max(0.05 * step);
            let grid_greatest = grid.clone().filter(|&u| near(u)).fold(lo, f64::max);
            let grid_least = grid.filter(|&u| near(u)).fold(hi, f64::min);
            prop_assert!((grid_greatest - greatest).abs() <= 2.0 * step + tol);
            prop_assert!((grid_least - least).abs() <= 2.0 * step + tol);
            Ok(())
        });
        if let Err(e) = result {
            std::panic!("{e}");
        }
    }

    #[test]
    fn least_violation_edge_cases() {
        let b = TorqueBounds::symmetric([5.0, 3.0, 1.0]);
        // Non-empty torque interval [-3, 2] (joints 0, 1): V = 0 there, so the minimisers are
        // that interval clipped into the range.
        let ct = ct3([2.0, -1.0, 0.0], [1.0, 0.0, 0.5]);
        assert_eq!(ct.least_violation(&b, -10.0, 10.0), (-3.0, 2.0));
        assert_eq!(ct.least_violation(&b, 0.0, 1.0), (0.0, 1.0));
        assert_eq!(ct.least_violation(&b, 5.0, 7.0), (5.0, 5.0));
        assert_eq!(ct.least_violation(&b, -9.0, -7.0), (-7.0, -7.0));
        // Empty: joint 0 wants u ≥ 4 (τ₀ = u − 9 ≥ −5), joint 1 u ≤ 1 (τ₁ = u + 2 ≤ 3): the
        // worst violation is least where both violate equally, u = 2.5, by 1.5.
        let ct = ct3([1.0, 1.0, 0.0], [-9.0, 2.0, 0.0]);
        let (least, greatest) = ct.least_violation(&b, -100.0, 100.0);
        assert!((least - 2.5).abs() < 1e-12 && (greatest - 2.5).abs() < 1e-12);
        assert!((ct.worst_violation(&b, 2.5) - 1.5).abs() < 1e-12);
        // A constant violation of 4 (joint 2: F = 5, bound 1) dominates: the plateau where the
        // others violate by ≤ 4 is [0, 5].
        let ct = ct3([1.0, 1.0, 0.0], [-9.0, 2.0, 5.0]);
        assert_eq!(ct.least_violation(&b, -100.0, 100.0), (0.0, 5.0));
        // No joint depends on u: everything in the range is a minimiser.
        let ct = ct3([0.0; 3], [9.0, 0.0, 0.0]);
        assert_eq!(ct.least_violation(&b, -1.0, 4.0), (-1.0, 4.0));
    }

    #[test]
    fn path_acceleration_of_the_clamped_torque() {
        // M = diag(1, 2), p' = (1, 1): E = (1, 2), F = (0, 0); u = 3 asks τ = (3, 6).
        let ct = ComputedTorque::<2> {
            e: [0.0; 2],
            ed: [0.0; 2],
            E: [1.0, 2.0],
            F: [0.0, 0.0],
            dq_du: [1.0, 1.0],
            acc: [0.0, 0.0],
        };
        assert_eq!(ct.path_acceleration(&ct.torque(3.0), 3.0), 3.0);
        // Joint 1 clamped to 3: the power lost along p' is 3 of p'ᵀMp' = 3, so u drops by 1.
        assert_eq!(ct.path_acceleration(&[3.0, 3.0], 3.0), 2.0);
        // A tangent that does not move the joints: u unchanged.
        let still = ComputedTorque {
            dq_du: [0.0; 2],
            E: [0.0; 2],
            ..ct
        };
        assert_eq!(still.path_acceleration(&[1.0, 1.0], 3.0), 3.0);
    }

    #[test]
    fn next_gridpoint_is_strictly_ahead() {
        let grid = [0.0, 0.5, 1.0];
        assert_eq!(next_gridpoint(&grid, 0.0, 0.0, 1e-3), (1, 0.5));
        assert_eq!(next_gridpoint(&grid, 0.5, 0.0, 1e-3).0, 2);
        assert_eq!(next_gridpoint(&grid, 1.2, 0.0, 1e-3), (2, DELTA_MIN));
        // Within one tick's braking distance (ṡ = 2, dt = 1 ms: 1e-3) of a gridpoint: the next
        // one; of the end: floored.
        let (j, d) = next_gridpoint(&grid, 0.5 - 1e-9, 2.0, 1e-3);
        assert!(j == 2 && (d - (0.5 + 1e-9)).abs() < 1e-15, "{j} {d}");
        assert_eq!(next_gridpoint(&grid, 1.0 - 1e-9, 2.0, 1e-3), (2, 1e-3));
        assert_eq!(next_gridpoint(&grid, 0.2, 2.0, 1e-3), (1, 0.3));
        assert_eq!(next_gridpoint(&grid, -1e-9, 0.0, 1e-3), (0, 1e-9));
    }

    #[test]
    fn feasible_interval_and_clamp() {
        let ct = ComputedTorque::<2> {
            e: [0.0; 2],
            ed: [0.0; 2],
            E: [2.0, -1.0],
            F: [1.0, 0.0],
            dq_du: [1.0, 1.0],
            acc: [0.0; 2],
        };
        let b = TorqueBounds::symmetric([5.0, 3.0]);
        let (lo, hi) = ct.feasible_u(&b);
        assert_eq!((lo, hi), (-3.0, 2.0));
        let (t, c) = b.clamp(&[6.0, -1.0]);
        assert_eq!(t, [5.0, -1.0]);
        assert!(c);
        assert!((b.ratio(&[2.5, -3.0]) - 1.0).abs() < 1e-15);
        // A joint with E = 0 and F out of bounds empties the interval.
        let ct0 = ComputedTorque::<2> {
            E: [0.0, 1.0],
            F: [9.0, 0.0],
            ..ct
        };
        let (lo, hi) = ct0.feasible_u(&b);
        assert!(lo > hi);
    }
}
