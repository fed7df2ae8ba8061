//! Serial-chain rigid-body dynamics (issue 3): spatial algebra, RNEA, mass matrix, forward
//! dynamics, and the TOPP coefficients of joint torque limits (thesis Eq. 3.5).
//!
//! The equation of motion of a fixed-base chain without friction is
//! `τ = M(q) q̈ + C(q, q̇) q̇ + g(q)` (symbols: [`crate::notation`]).
//!
//! | file | algorithm | source |
//! |---|---|---|
//! | [`spatial`] | motion/force vectors, Plücker transforms, rigid-body inertias | Featherstone, *Rigid Body Dynamics Algorithms* (RBDA) 2008, Ch. 2, Table 2.8 |
//! | [`model`] | `Robot<DOF>`: URDF-convention joints, link inertias, limits, gravity | RBDA §4.2, Table 4.1 |
//! | `rnea` | inverse dynamics, gravity, `C q̇`, `C q̇ + g` | RBDA Table 5.1 (recursive Newton–Euler) |
//! | `crba` | mass matrix `M(q)` | RBDA Table 6.2 (composite-rigid-body algorithm) |
//! | `forward` | `q̈ = M⁻¹(τ − C q̇ − g)` by Cholesky | RBDA §6.1, §6.5 |
//! | [`frame`] | pose, velocity, classical acceleration of a link frame; their path coefficients | RBDA Table 5.1 (forward pass), §2.11 |
//! | [`torque`] | `a`, `b`, `c` of `τ = a s̈ + b ṡ² + c` along a path | thesis Eq. (3.5) |
//!
//! Everything is fixed-size (`[f64; DOF]`, `[[f64; DOF]; DOF]`) and allocation-free. The spatial
//! types are written by hand instead of using nalgebra: the compact forms of RBDA Table 2.8
//! (`X = (E, r)`, `I = (m, h, Ī)`) are what make RNEA and CRBA cheap, and nalgebra offers no such
//! types, only dense 6×6 matrices.

mod crba;
mod forward;
pub mod frame;
pub mod model;
mod rnea;
pub mod spatial;
pub mod torque;

use core::fmt;

pub use frame::{FrameMotion, FramePathCoefficients, FrameRef};
pub use model::{JointKind, JointLimits, Robot, Segment};
pub use spatial::{Force, Inertia, Mat3, Motion, Transform, Vec3};
pub use torque::{TorqueCoefficients, torque_coefficients};

/// Shortest joint axis [`Robot::new`] accepts before normalizing it (a zero axis has no
/// direction; anything this short is a data error, not a rounding artefact).
pub const AXIS_MIN_NORM: f64 = 1e-9;

/// Relative tolerance (to the trace) of the positive semi-definiteness check of a link's
/// rotational inertia: URDF inertias are printed with a few digits, so exact zero eigenvalues
/// (point masses, rods) come out slightly negative.
pub const INERTIA_PSD_TOL_REL: f64 = 1e-9;

/// Smallest Cholesky pivot of `M(q)` relative to its diagonal entry: below it the mass matrix is
/// treated as singular. `M` of a physical chain is positive definite, so a pivot that small
/// means a massless, inertia-free subchain, whose accelerations are not defined.
pub const MASS_MATRIX_PIVOT_MIN_REL: f64 = 1e-14;

/// Joint-space inverse dynamics `τ = ID(q, q̇, q̈)`: what the TOPP torque coefficients need.
///
/// [`Robot`] implements it with RNEA; other models (e.g. a planar point-mass chain) can supply
/// the same coefficients through [`torque_coefficients`].
pub trait InverseDynamics<const DOF: usize> {
    /// The joint torques `τ = M(q) q̈ + C(q, q̇) q̇ + g(q)`.
    fn inverse_dynamics(&self, q: &[f64; DOF], qd: &[f64; DOF], qdd: &[f64; DOF]) -> [f64; DOF];
}

impl<const DOF: usize> InverseDynamics<DOF> for Robot<DOF> {
    fn inverse_dynamics(&self, q: &[f64; DOF], qd: &[f64; DOF], qdd: &[f64; DOF]) -> [f64; DOF] {
        Robot::inverse_dynamics(self, q, qd, qdd)
    }
}

/// Why a robot model could not be built, or its dynamics not evaluated.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DynamicsError {
    /// The axis of `joint` is not finite or shorter than [`AXIS_MIN_NORM`].
    InvalidAxis {
        /// Joint index, base to tip.
        joint: usize,
    },
    /// The origin transform of `joint` is not finite.
    InvalidOrigin {
        /// Joint index, base to tip.
        joint: usize,
    },
    /// The inertia of the link moved by joint `link` is not finite, has negative mass, or is
    /// not positive semi-definite about its centre of mass.
    InvalidInertia {
        /// Index of the joint that moves the link.
        link: usize,
    },
    /// The limits of `joint` have `lower > upper` (or NaN) or a negative velocity/effort.
    InvalidLimits {
        /// Joint index, base to tip.
        joint: usize,
    },
    /// The gravity vector is not finite.
    InvalidGravity,
    /// Forward dynamics: the Cholesky factorization of `M(q)` met a pivot below
    /// [`MASS_MATRIX_PIVOT_MIN_REL`] (or not finite) at `joint`.
    MassMatrixSingular {
        /// Row of the failing pivot.
        joint: usize,
    },
    /// A frame on a link the chain does not have, or with an offset that is not finite.
    BadFrame {
        /// The link asked for.
        link: usize,
    },
}

impl fmt::Display for DynamicsError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            DynamicsError::BadFrame { link } => write!(
                f,
                "frame on link {link}: no such link in the chain, or its offset is not finite"
            ),
            DynamicsError::InvalidAxis { joint } => {
                write!(f, "joint {joint}: axis is zero or not finite")
            }
            DynamicsError::InvalidOrigin { joint } => {
                write!(f, "joint {joint}: origin is not finite")
            }
            DynamicsError::InvalidInertia { link } => write!(
                f,
                "link of joint {link}: inertia not finite, negative mass, or not positive \
                 semi-definite about the centre of mass"
            ),
            DynamicsError::InvalidLimits { joint } => write!(
                f,
                "joint {joint}: limits need lower <= upper and non-negative velocity and effort"
            ),
            DynamicsError::InvalidGravity => write!(f, "gravity vector is not finite"),
            DynamicsError::MassMatrixSingular { joint } => {
                write!(f, "mass matrix is singular at joint {joint}")
            }
        }
    }
}

impl core::error::Error for DynamicsError {}
