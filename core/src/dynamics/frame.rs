//! Frame kinematics (issue 18 item 1): the pose, spatial velocity and classical acceleration of
//! a frame fixed to a link of the chain, and along a path the coefficients of its velocity and
//! acceleration in `ṡ`, `s̈` and `ṡ²` — the rows of the task-space constraints of thesis
//! Ch. 4 (Eq. 4.6–4.10: the contact wrench of a suction cup is an affine function of the
//! object's acceleration).
//!
//! **Recursion.** The forward pass of the recursive Newton–Euler algorithm without gravity
//! (RBDA Table 5.1, l. 3–8), in each link's coordinates: `vᵢ = Xᵢ v_{i−1} + Sᵢ q̇ᵢ`,
//! `aᵢ = Xᵢ a_{i−1} + Sᵢ q̈ᵢ + vᵢ × Sᵢ q̇ᵢ`, then the frame's fixed offset `o` in the link:
//! `v_f = X_o v_L`, `a_f = X_o a_L` (`X_o` a translation). `a_f` is the *spatial* acceleration;
//! the classical acceleration of the frame's origin (its second time derivative in the base)
//! is `(α, a_lin + ω × v_lin)` (RBDA §2.11). Everything is expressed in the frame's own axes, as
//! Pinocchio's `LOCAL` reference frame does; no finite differences.
//!
//! **Along a path** `q = p(s)`: `q̇ = p' ṡ`, `q̈ = p' s̈ + p'' ṡ²`. The velocity is linear in
//! `q̇`, so `v = J p' ṡ` with `J p'` the frame velocity at `(q, q̇, q̈) = (p, p', 0)`. The
//! classical acceleration is `J p' s̈ + (J p'' + J̇ p' + ω₁ × v₁) ṡ²`: its `s̈` coefficient is the
//! acceleration at `(p, 0, p')` (equal to `J p'`), its `ṡ²` coefficient the classical
//! acceleration at `(p, p', p'')` (the terms quadratic in `q̇` scale with `ṡ²`, the one in `q̈`
//! with it too through `p''`).
//!
//! Checked against Pinocchio on the three shipped robots (`tests/tests/frame_kinematics.rs`,
//! reference data from `tests/pinocchio/frames.py`).

use super::spatial::{Mat3, Motion, Transform, Vec3};
use super::{DynamicsError, Robot};
use crate::path::PathPoint;

/// A frame fixed to link `link` (the link moved by joint `link`, 0-based): its origin at
/// `offset` in that link's coordinates, its axes those of the link.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrameRef {
    /// The link (joint index).
    pub link: usize,
    /// The frame's origin in the link's coordinates \[m\].
    pub offset: Vec3,
}

/// The state of a frame (module docs): pose in the base, velocity and classical acceleration in
/// the frame's own axes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrameMotion {
    /// The frame's axes in base coordinates (columns), Pinocchio's `oMf.rotation`.
    pub rotation: Mat3,
    /// The frame's origin in base coordinates \[m\].
    pub position: Vec3,
    /// Angular velocity ω \[rad/s\] and the origin's linear velocity \[m/s\], frame axes.
    pub velocity: Motion,
    /// Angular acceleration \[rad/s²\] and the origin's classical linear acceleration \[m/s²\],
    /// frame axes.
    pub acceleration: Motion,
}

/// A frame's velocity and classical acceleration along a path at one s, frame axes (module
/// docs): `v = velocity · ṡ`, `a = velocity · s̈ + acceleration_x · ṡ²`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FramePathCoefficients {
    /// `J p'`: the velocity per unit `ṡ`, and the acceleration per unit `s̈`.
    pub velocity: Motion,
    /// `J p'' + J̇ p'` plus the classical term `ω₁ × v₁`: the acceleration per unit `ṡ²`.
    pub acceleration_x: Motion,
}

impl<const DOF: usize> Robot<DOF> {
    /// The pose, velocity and classical acceleration of `frame` at `(q, q̇, q̈)` (module docs).
    ///
    /// # Errors
    /// [`DynamicsError::BadFrame`] when `frame.link ≥ DOF` or the offset is not finite.
    pub fn frame_motion(
        &self,
        frame: FrameRef,
        q: &[f64; DOF],
        qd: &[f64; DOF],
        qdd: &[f64; DOF],
    ) -> Result<FrameMotion, DynamicsError> {
        if frame.link >= DOF || !frame.offset.is_finite() {
            return Err(DynamicsError::BadFrame { link: frame.link });
        }
        let mut pose = Transform::IDENTITY;
        let mut v = Motion::ZERO;
        let mut a = Motion::ZERO;
        for (i, seg) in self.segments().iter().enumerate().take(frame.link + 1) {
            let x = seg.transform(q[i]);
            let s = seg.motion_subspace();
            let v_j = s * qd[i];
            pose = x.compose(&pose);
            v = x.apply_motion(v) + v_j;
            a = x.apply_motion(a) + s * qdd[i] + v.cross_motion(v_j);
        }
        let to_frame = Transform {
            rot: Mat3::IDENTITY,
            trans: frame.offset,
        };
        let (v, a) = (to_frame.apply_motion(v), to_frame.apply_motion(a));
        let rotation = pose.rot.transpose();
        Ok(FrameMotion {
            rotation,
            position: pose.trans + rotation.mul_vec(frame.offset),
            velocity: v,
            acceleration: Motion {
                ang: a.ang,
                lin: a.lin + v.ang.cross(v.lin),
            },
        })
    }

    /// The coefficients of `frame`'s velocity and classical acceleration along a path at the
    /// path point `pt` (module docs): one recursion at `(p, p', p'')`.
    ///
    /// # Errors
    /// As [`Robot::frame_motion`].
    pub fn frame_path_coefficients(
        &self,
        frame: FrameRef,
        pt: &PathPoint<DOF>,
    ) -> Result<FramePathCoefficients, DynamicsError> {
        let moving = self.frame_motion(frame, &pt.q, &pt.dq, &pt.ddq)?;
        Ok(FramePathCoefficients {
            velocity: moving.velocity,
            acceleration_x: moving.acceleration,
        })
    }
}
