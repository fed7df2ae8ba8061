//! The tolerance table: every bound a golden test compares with, and why it is that size.

// ---- dynamics (issue 3): core::dynamics vs Pinocchio and its own identities -------------------

/// τ, M, n = C q̇ + g and g vs Pinocchio (`shared/reference/dynamics`), relative in the 2-norm per
/// sample (Frobenius for M): the same f64 algorithms on the same data agree to ~1e-15; 1e-9 only
/// absorbs different operation orders and the URDF's printed digits.
pub const DYN_REF_REL: f64 = 1e-9;
/// Forward dynamics vs Pinocchio's ABA, relative 2-norm per sample: M⁻¹ amplifies rounding by
/// cond(M), which reaches ~1e5 on the light UR5e wrist (accelerations up to 1e5 rad/s²).
pub const DYN_REF_FD_REL: f64 = 1e-8;
/// RNEA(q, q̇, q̈) = M q̈ + n and RNEA(q, 0, 0) = g, relative to the largest term: one model, two
/// algorithms, rounding only.
pub const DYN_IDENTITY_REL: f64 = 1e-12;
/// `FD(q, q̇, RNEA(q, q̇, q̈)) = q̈`, relative: the solve amplifies rounding by cond(M).
pub const DYN_FD_ROUNDTRIP_REL: f64 = 1e-8;
/// Energy balance `E(T) − E(0) = ∫ q̇·τ dt` of an RK4 free motion, relative to the energy scale
/// of the motion: RK4 truncation error at the step sizes of the test.
pub const DYN_ENERGY_REL: f64 = 1e-7;
