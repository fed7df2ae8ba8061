//! Task-space limits of a frame fixed to a link ([`FrameRef`]): its linear speed, a
//! first-order row, and its linear acceleration inside a polytope, general rows
//! ([`super::general`]). Both come from the frame's path coefficients
//! ([`Robot::frame_path_coefficients`](crate::dynamics::Robot::frame_path_coefficients)): along
//! `q = p(s)` the frame's linear velocity is `v = J_v p′ ṡ` and its classical linear
//! acceleration `a = J_v p′ s̈ + (J_v p″ + J̇_v p′ + ω₁ × v₁) ṡ²`, both in the frame's own axes.
//! Norms do not depend on the axes, and neither does a polytope approximating a ball about the
//! origin in every direction alike; a limit per axis of the base would need the rotation.

use super::general::{VECTOR_DIM, VectorCoefficients};
use crate::dynamics::{FramePathCoefficients, FrameRef, Vec3};

/// `‖v‖ ≤ max` for the linear velocity of `frame` \[m/s\].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrameSpeedLimit {
    /// The frame.
    pub frame: FrameRef,
    /// The largest speed \[m/s\] (> 0).
    pub max: f64,
}

impl FrameSpeedLimit {
    /// The first-order row `w ṡ² ≤ 1` of [`Gridpoint::w`](super::Gridpoint::w):
    /// `w = ‖J_v p′‖² / max²`.
    #[inline]
    pub fn row(&self, c: &FramePathCoefficients) -> f64 {
        let v = c.velocity.lin;
        v.dot(v) / (self.max * self.max)
    }
}

/// The vector the general rows `n_k · a ≤ limit_k` of a frame's linear acceleration limit
/// bound at one path point (one row per facet of a polytope, normals by
/// [`acceleration_normal`]), the classical linear acceleration `a` \[m/s²\]: `J_v p′` for u,
/// `J_v p″ + J̇_v p′ + ω₁ × v₁` for x, no constant (the first three components).
pub fn acceleration_vector(c: &FramePathCoefficients) -> VectorCoefficients {
    let pad = |v: Vec3| core::array::from_fn(|j| v.0.get(j).copied().unwrap_or(0.0));
    VectorCoefficients {
        a: pad(c.velocity.lin),
        b: pad(c.acceleration_x.lin),
        c: [0.0; VECTOR_DIM],
    }
}

/// The general row normal of a facet normal `n` of an acceleration polytope (the first three
/// components, for [`acceleration_vector`]).
pub fn acceleration_normal(n: [f64; 3]) -> [f64; VECTOR_DIM] {
    core::array::from_fn(|j| n.get(j).copied().unwrap_or(0.0))
}
