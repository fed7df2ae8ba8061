//! Task-space limits of a frame fixed to a link ([`FrameRef`]): its linear speed, a
//! first-order row, and its linear acceleration inside a polytope, general rows
//! ([`super::general`]). Both come from the frame's path coefficients
//! ([`Robot::frame_path_coefficients`](crate::dynamics::Robot::frame_path_coefficients)): along
//! `q = p(s)` the frame's linear velocity is `v = J_v p′ ṡ` and its classical linear
//! acceleration `a = J_v p′ s̈ + (J_v p″ + J̇_v p′ + ω₁ × v₁) ṡ²`, both in the frame's own axes.
//! Norms do not depend on the axes, and neither does a polytope approximating a ball about the
//! origin in every direction alike; a limit per axis of the base would need the rotation.

use super::general::RowCoefficients;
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

/// `n_k · a ≤ limit_k` for the classical linear acceleration `a` of `frame` \[m/s²\], one
/// general row per facet of the polytope.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrameAccelerationLimit<'a> {
    /// The frame.
    pub frame: FrameRef,
    /// The facets' normals `n_k` (frame axes).
    pub normals: &'a [[f64; 3]],
    /// The facets' offsets \[m/s²\], one per normal.
    pub limit: &'a [f64],
}

impl FrameAccelerationLimit<'_> {
    /// The rows' coefficients at one path point into `out` (one per facet): `n_k · J_v p′`
    /// for u, `n_k · (J_v p″ + J̇_v p′ + ω₁ × v₁)` for x, no constant.
    pub fn fill(&self, c: &FramePathCoefficients, out: &mut [RowCoefficients]) {
        let (du, dx) = (c.velocity.lin, c.acceleration_x.lin);
        for (o, &n) in out.iter_mut().zip(self.normals) {
            let n = Vec3(n);
            *o = RowCoefficients {
                a: n.dot(du),
                b: n.dot(dx),
                c: 0.0,
            };
        }
    }
}
