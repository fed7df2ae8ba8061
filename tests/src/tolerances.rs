//! The tolerance table: every bound a golden or torture test compares with, and why it is that
//! size. Tests take their bounds from here and nowhere else.

// --- TOPP-RA against toppra 0.6.10 (shared/anchors/instances) ---------------------------------

/// Controllable sets K, relative to max K over the instance. K is not shrunk by toppra, and
/// both sides solve the same LPs exactly (Seidel), so they agree to rounding; 1e-6 is the
/// issue's bound and leaves room for toppra's LP tolerances (its Seidel uses ~1e-10 absolute).
pub const K_REL: f64 = 1e-6;

/// Squared path velocities x, relative to max x. toppra shrinks every forward step
/// (`max(x + 2Δu − 1e-8, 0.9999 (x + 2Δu))`), an exact pass lands ~4e-5 higher; 1e-4 bounds that.
pub const X_REL: f64 = 1e-4;

/// Trajectory duration, relative. The shrunk steps make toppra ~1e-5 slower; 5e-5 bounds it.
pub const DURATION_REL: f64 = 5e-5;

/// Ours must not be slower than toppra's, but for one discretization artifact: where the
/// controllable set's upper end forces a zero-velocity dip at a single gridpoint (kin_n2_N500_s0,
/// gridpoint 282), the exact pass at `x_i = K_hi` has the single successor `y = 0`, while
/// toppra's step, backed off by 1e-8, keeps `y = 5.5e-8` and saves 1.4e-5 s (1.45e-6 relative).
/// 2e-6 admits that dip and nothing systematic (the other 35 runs are faster than toppra's).
pub const DURATION_NOT_SLOWER_REL: f64 = 2e-6;

/// Durations on the degenerate instances (`tests/data/degenerate`: stop points, standing joints,
/// collinear waypoints) against toppra's, relative. At a stop point every joint's `p′` is zero,
/// so rows lose their path-acceleration term and stage LPs become degenerate; toppra's seidel
/// wrapper settles those vertices with absolute tolerances (~1e-10), ours with relative ones,
/// and the greedy passes can take different sides of them: measured up to 3.6e-4 (collocation),
/// 0 beyond 5e-5 with interpolation. 1e-3 bounds that and still catches a wrong profile.
pub const DEGENERATE_DURATION_REL: f64 = 1e-3;

/// A path velocity squared below this at an interior gridpoint is a stall: the profile
/// (ours exactly at 0, toppra's at the 1e-8 absolute back-off of its seidel wrapper, measured
/// 3e-8–1e-7) stops there. Where collocation rides the top of the controllable sets near a
/// zero-inertia point the maximal transition is not monotone (thesis §3.8.2–3.8.3, 2Δ·b/a ≈ 1.9
/// on `deg_zeroslope_n2_N281_s5`) and the greedy pass may stall; the admissible speeds of a
/// moving profile are orders above this (x ≥ 1e-3 on every other gridpoint of the set).
pub const STALL_X: f64 = 1e-6;

/// Durations against toppra's where either profile stalls at an interior gridpoint
/// ([`STALL_X`]), relative: both crawl through the stall, and which vertex of a degenerate
/// stage each takes next decides the rest (`deg_zeroslope_n2_N117_s6`, collocation: toppra
/// reaches x = 0.0137 past stage 33 where ours stays at 0; measured +4.8e-3). 1e-2 bounds that;
/// a profile wrong anywhere else differs by far more.
pub const STALL_DURATION_REL: f64 = 1e-2;

/// Largest |usage / limit| at the gridpoints may exceed 1 by this: the LP accepts rows violated
/// by up to `ROW_TOL` (1e-12) relative; 1e-9 is the bound.
pub const GRIDPOINT_RATIO_EXCESS: f64 = 1e-9;

// --- Limits in continuous time (the default solve: toptrack_core::topp::continuous) ---------

/// Every limit along the trajectory, sampled every [`CHECK_DT_S`] from the exported q̇, q̈ (and
/// τ from the dynamics), may exceed 1 by this: the planner's contract (the 1 + 1e-6;
/// the planner splits stages above half of it, and its check's quartic is exact for the
/// acceleration rows and within O(Δ⁵) for the others).
pub const CONTINUOUS_RATIO_EXCESS: f64 = 1e-6;

/// The sampling period of the independent check \[s\]: 0.1 ms, ten samples per 1 kHz tick.
pub const CHECK_DT_S: f64 = 1e-4;

/// The continuous solve's duration may exceed the gridpoint-only solve's by this, relative:
/// the midpoint rows are conservative only near switch points, by O(Δ²) (the 0.5 %).
pub const CONTINUOUS_DURATION_REL: f64 = 5e-3;

// --- Paths against scipy's CubicSpline ----------------------------------------------------

/// Our not-a-knot spline coefficients vs scipy's `CubicSpline`, relative to the largest
/// |coefficient| of the instance. Both solve the same tridiagonal system with the same pivoting
/// (LAPACK `dgtsv`) and the same formulas, so they differ by a few roundings: the 5-knot
/// systems of the anchors are well conditioned (κ ≈ 10), so ≈ 10 ε ≈ 2e-15 is expected and
/// 1e-12 leaves room for other platforms' BLAS/LAPACK builds without hiding a formula error
/// (which shows at 1e-3 or worse).
pub const SPLINE_COEF_REL: f64 = 1e-12;

/// A `PiecewiseCubic` built from scipy's coefficients against the waypoints, relative to the
/// largest |coefficient|: Horner at the segment end is 3 multiply-adds of terms ≤ max|c|, and
/// scipy's coefficients themselves were rounded, so a few ε; 1e-13 keeps a margin.
pub const SPLINE_INTERP_REL: f64 = 1e-13;

// ---- dynamics (issue 3): core::dynamics vs Pinocchio and its own identities -------------------

/// τ, M, n = C q̇ + g and g vs Pinocchio (`shared/reference/dynamics`), relative in the 2-norm per
/// sample (Frobenius for M): the same f64 algorithms on the same data agree to ~1e-15; 1e-9 only
/// absorbs different operation orders and the URDF's printed digits.
pub const DYN_REF_REL: f64 = 1e-9;
/// Forward dynamics vs Pinocchio's ABA, relative 2-norm per sample: M⁻¹ amplifies rounding by
/// cond(M), which reaches ~1e5 on the light UR5e wrist (accelerations up to 1e5 rad/s²).
pub const DYN_REF_FD_REL: f64 = 1e-8;
/// Frame pose, velocity and classical acceleration vs Pinocchio (`tests/data/frames_pinocchio.json`),
/// ‖ours − theirs‖ ≤ this × (1 + ‖theirs‖) per quantity: the same forward recursion on the same
/// URDF values differs by operation order only (~1e-15 measured); 1e-12 is the bound.
/// Also the path coefficients against the frame's motion at `(p, p' ṡ, p' s̈ + p'' ṡ²)`.
pub const FRAME_REF_REL: f64 = 1e-12;
/// The frame's classical acceleration against the central second difference of its position
/// along an exported trajectory (samples 0.1 ms apart), median over the samples of
/// `‖fd − a‖ / (1 + ‖a‖)`: the difference's truncation error is `h²/12` times the fourth
/// derivative of the position (~1e-8 here), its rounding `4ε‖p‖/h²` (~1e-7); samples that
/// straddle a gridpoint, where the path acceleration jumps, are a few percent of them and the
/// median ignores them. 1e-5 still catches a wrong coefficient (errors of order 1).
pub const FRAME_FD_REL: f64 = 1e-5;

// --- General rows (toptrack_core::topp::general) ----------------------------------------

/// A profile under general rows that restate fixed rows against the fixed rows' profile,
/// relative to max x: the same stage LPs with their rows in another order, so Seidel's optimum
/// may differ by rounding at degenerate vertices (a few ulp of x, amplified by the greedy pass
/// along the stages); 1e-9 is far above that and far below a wrong row (which moves x by 1e-3
/// or more).
pub const GENERAL_ROWS_REL: f64 = 1e-9;

/// The grasp rows' ratio of the object's wrench on the simulated plant under the TOPT law with
/// the table's grasp (`simulate --table`, the disturbance observer on) may exceed 1 by this. The
/// law's `u` keeps the commanded wrench inside the polytope to rounding (1e-15 with the observer
/// off), but the observer's estimate of the (here zero) unmodelled torque is not exactly zero
/// during fast transients, and the torque compensating it moves the plant's acceleration off the
/// commanded one: measured 4e-6–9e-6 on eight experiment paths. 1e-4 bounds that; a law that did
/// not keep the grasp reaches 1.3–5 on the same paths.
pub const GRASP_TRACKING_EXCESS: f64 = 1e-4;
/// RNEA(q, q̇, q̈) = M q̈ + n and RNEA(q, 0, 0) = g, relative to the largest term: one model, two
/// algorithms, rounding only.
pub const DYN_IDENTITY_REL: f64 = 1e-12;
/// `FD(q, q̇, RNEA(q, q̇, q̈)) = q̈`, relative: the solve amplifies rounding by cond(M).
pub const DYN_FD_ROUNDTRIP_REL: f64 = 1e-8;
/// Energy balance `E(T) − E(0) = ∫ q̇·τ dt` of an RK4 free motion, relative to the energy scale
/// of the motion: RK4 truncation error at the step sizes of the test.
pub const DYN_ENERGY_REL: f64 = 1e-7;

// --- Torque-limited TOPP-RA on the shipped robots (host-tools/models, host-tools/paths) ------

/// First-order interpolation enforces the torque rows at both ends of every stage, not in
/// between; the violation there shrinks as Δ² (measured on the three shipped robots and paths:
/// 1.7 %, 1.2 %, 1.0 % at N = 100; 0.56 %, 0.35 %, 0.30 % at N = 200; < 0.1 % at N = 500).
/// Sampled at 1 ms, |τ / τ_max| may exceed 1 by this much at N = 100 …
pub const TORQUE_INTERP_SAMPLED_EXCESS_N100: f64 = 0.02;

/// … and by this much at N = 200.
pub const TORQUE_INTERP_SAMPLED_EXCESS_N200: f64 = 0.007;

// --- robust sets (core::robust vs Clarabel SOCPs, tests/tests/robust_sets.rs) -----------------

/// Conservative: ours may exceed Clarabel's interval by this, relative to max(1, |K_hi|). Ours
/// is inner by construction (ends are verified-feasible points); this only absorbs Clarabel's
/// own error (tolerances 1e-12, ~1e-11 relative achieved on torque-scale data).
pub const ROBUST_OUTSIDE_REL: f64 = 1e-9;

/// Accuracy: |ours − Clarabel| per end, relative to max(1, |K_hi|). Ours is within 1e-12 of
/// exact (bracket tolerance of core::robust), so this is the bound with a wide margin.
pub const ROBUST_GAP_REL: f64 = 1e-3;

/// A set this thin (relative to max(1, |x|)) may be reported empty by one side and a sliver by
/// the other: below both solvers' resolution.
pub const ROBUST_SLIVER_REL: f64 = 1e-8;

// --- closed loop (thesis Ch. 6) ---------------------------------------------------------------

/// TOPT's max joint error in the thesis scenario (Table 6.1: 0.10 rad; the initial error has
/// norm 0.1 rad exactly, so TOPT must not let it grow): 0.101 rad is the bound, 1 %
/// above the initial error for the 1e-3 printed digits of e₀ and the plant's integration.
pub const TOPT_MAX_ERROR_RAD: f64 = 0.101;

/// TOPT's tracking duration against Table 6.1's 1.021 s, relative: the 1 % (the tick
/// is 1 ms = 0.1 % of it; the rest is the thesis's unstated set details).
pub const TOPT_DURATION_REL: f64 = 0.01;

/// The thesis's TOPT duration \[s\] (Table 6.1).
pub const TOPT_THESIS_DURATION_S: f64 = 1.021;

/// Both baselines saturate and lose the path: Table 6.1 gives 0.491 (OS) and 0.493 rad (TT);
/// ≥ 0.4 rad says they do, with room for the unstated plant and OS gain details.
pub const BASELINE_MIN_ERROR_RAD: f64 = 0.4;

/// Robustness (thesis Prop. 4): over random initial errors and payloads TOPT's error may exceed
/// its initial norm by at most 5 % (the bound; the computed-torque loop at K_p = 900,
/// K_d = 60 is critically damped, so a feasible loop never overshoots the initial error).
pub const TOPT_ROBUST_ERROR_GROWTH: f64 = 1.05;

/// Perturbation radius that covers an unknown flange payload up to 1 kg on the Denso VS-060
/// (measured: R = 4 still clamps with 1 kg, R = 8 holds with 0 clamps at 1.107 s instead of
/// 1.021 s, observer on). `--payload-kg 1` derives the radii instead (COVERED_PAYLOAD_DURATION_REL). Not a tolerance but the scenario parameter the payload test needs.
pub const TOPT_PAYLOAD_RADIUS: f64 = 8.0;

/// TOPT's duration relative to the nominal optimum under robust sets derived for an unknown
/// flange payload on top of the thesis's R = 0.5 (`--payload-kg M`, issue 17 item 3) with that
/// payload on the plant, per M (kg, bound): measured on the thesis scenario at most 1.0616
/// (0.5 kg) and 1.1226 (1 kg) over the thesis's and 20 random initial errors (1.055 and 1.115
/// from the thesis's; 2026-12-24); the bounds add 0.5 % so a more conservative derivation fails
/// the test. The target is 1.03: covering every payload
/// in [0, M] anywhere on the path (a box of the three coefficient perturbations, thesis
/// Eq. 6.15) costs more than that.
pub const COVERED_PAYLOAD_DURATION_REL: [(f64, f64); 2] = [(0.5, 1.067), (1.0, 1.128)];

/// TOPT's max error with an unmodelled flange payload (kg, rad) under the thesis radius
/// R = 0.5, which does not cover it: the fallback of issue 17 item 1 (least torque violation
/// within the set interval, reference governor) must keep the loop from running away. The
/// thesis implementation's fallback reached 1.27 / 2.20 rad; this law 0.34 / 0.89 rad without
/// the disturbance observer, 0.26 / 0.78 rad with it (measured 2026-12-23). The bounds lie
/// between, so a runaway fails the test. R = 0.5 does not cover the payload's torque, so the
/// torque bounds are still left on some ticks: holding the error to the initial error needs
/// sets that cover it (issue 17 item 3, R from the payload).
pub const TOPT_UNMODELLED_PAYLOAD_MAX_ERROR_RAD: [(f64, f64); 2] = [(0.5, 0.6), (1.0, 1.3)];

/// Plant accuracy: RK4 with 10 sub-steps (0.1 ms) per 1 ms tick against 100 sub-steps, max
/// joint position difference after one tick from the same state, over the scenario's motion
/// \[rad\]. Measured 2.3e-9 rad (the wrist joints at their fastest); RK4's error scales as h⁴, so
/// the 100-step reference is 1e4 times closer to exact. 1e-8 leaves room for other platforms'
/// libm; over the 1016 ticks this bounds the drift at ~1e-5 rad, 4 orders below the 0.1 rad
/// the tests compare, and the closed loop does not let it accumulate (next entry).
pub const PLANT_SUBSTEP_Q_ABS: f64 = 1e-8;

/// The closed-loop max error of each controller with 10 against 100 plant sub-steps \[rad\]: the
/// feedback keeps the integrator's per-tick error from growing, so the reported numbers do not
/// depend on the sub-step count beyond this.
pub const CLOSED_LOOP_SUBSTEP_ERROR_ABS: f64 = 1e-6;

/// `simulate --table` (a table from `toptrack plan`) against `simulate` planning from the URDF
/// and path file, every figure of the report \[s or rad\]: exactly equal. Both build the same
/// grid, nominal and robust sets and nominal profile to the bit (asserted first in the test:
/// the same core functions on the same inputs, and the table stores f64 verbatim), and the
/// table's path evaluates the same Horner formula on the same coefficients, so the two closed
/// loops are one computation. Any difference means the two sources diverged.
pub const SIM_TABLE_VS_PLANNED_ABS: f64 = 0.0;

// --- Hardware-in-the-loop over vcan (tests/tests/hil_vcan.rs) -----------------------------

/// "Tracking unaffected" by dropped frames, bursts within the watchdog and malformed traffic:
/// the max hold error of the faulted run at most this fraction above the fault-free run's. The
/// plant runs in lockstep, so the only difference is the stale cycles in which the runner
/// reuses the last state (one period of extra delay each); 5 % is the figure. The bound
/// is one-sided since 2026-12-23: a cold CI run under host load measured the fault-free CiA 402
/// run at 0.08861 rad (|τ|/limit 0.280, a deeper initial sag) while all of its faulted runs gave
/// 0.08036–0.08044 rad and the fault-free run of the previous CI run 0.08056 rad; the
/// two-sided check failed four faulted runs for tracking *better* than the reference.
pub const HIL_UNAFFECTED_REL: f64 = 0.05;

/// HIL scenario 1 (TOPT over vcan, the thesis scenario): the runner's max tracking error within
/// this fraction of `toptrack simulate`'s figure for the same table, initial error and plant
/// sub-steps. The coupled robot and the runner run in lockstep (the runner waits for every
/// answer, however slow the guest), so the remaining difference is the wire's quantization
/// (CiA 402: 10⁻⁵ rad, ‰ of the limit; MIT: 16/12-bit fields); 5 % is the figure.
pub const HIL_TOPT_MAX_ERROR_REL: f64 = 0.05;
