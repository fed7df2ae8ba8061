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

/// Ours must not be slower than toppra's: allowed excess, relative (rounding of the sum only).
pub const DURATION_NOT_SLOWER_REL: f64 = 1e-12;

/// Largest |usage / limit| at the gridpoints may exceed 1 by this: the LP accepts rows violated
/// by up to `ROW_TOL` (1e-12) relative; 1e-9 is the bound.
pub const GRIDPOINT_RATIO_EXCESS: f64 = 1e-9;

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
