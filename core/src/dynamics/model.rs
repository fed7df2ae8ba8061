//! The serial-chain model `Robot<DOF>`: one [`Segment`] (joint + the link it moves) per degree
//! of freedom, a fixed base and a gravity vector.
//!
//! Frames follow URDF: the joint frame of segment i is placed in the parent link frame by a
//! fixed origin (`X_T`, RBDA §4.2 "tree transform"); the joint moves about (revolute) or along
//! (prismatic) its unit `axis` given in the joint frame; the child link frame is the joint frame
//! after that motion (`X_J(q)`, RBDA Table 4.1). So `ⁱX_{i−1}(q) = X_J(qᵢ) X_T(i)`.

use super::spatial::{Force, Inertia, Mat3, Motion, Transform, Vec3};
use super::{AXIS_MIN_NORM, DynamicsError, INERTIA_PSD_TOL_REL};

/// How a joint moves.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum JointKind {
    /// Rotation about the axis, q in rad (URDF `revolute` and `continuous`).
    Revolute,
    /// Translation along the axis, q in m (URDF `prismatic`).
    Prismatic,
}

/// The limits of one joint (URDF `<limit>`). Unlimited quantities are `±f64::INFINITY`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointLimits {
    /// Lower position limit [rad or m].
    pub lower: f64,
    /// Upper position limit [rad or m].
    pub upper: f64,
    /// Velocity limit, symmetric [rad/s or m/s].
    pub velocity: f64,
    /// Effort limit, symmetric [N·m or N].
    pub effort: f64,
}

impl JointLimits {
    /// No limits at all.
    pub const UNLIMITED: Self = JointLimits {
        lower: f64::NEG_INFINITY,
        upper: f64::INFINITY,
        velocity: f64::INFINITY,
        effort: f64::INFINITY,
    };

    fn is_valid(&self) -> bool {
        !self.lower.is_nan()
            && !self.upper.is_nan()
            && self.lower <= self.upper
            && self.velocity >= 0.0
            && self.effort >= 0.0
    }
}

/// One degree of freedom of the chain: a joint and the link it moves.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Segment {
    /// Revolute or prismatic.
    pub kind: JointKind,
    /// `X_T`: parent link frame → joint frame (URDF joint `<origin>`, see
    /// [`Transform::from_origin`]).
    pub origin: Transform,
    /// Unit joint axis in the joint frame (equal in the child link frame).
    pub axis: Vec3,
    /// Spatial inertia of the moved link (with every link fixed to it) in the child link frame.
    pub inertia: Inertia,
    /// Position, velocity and effort limits.
    pub limits: JointLimits,
}

impl Segment {
    /// The motion subspace `S` in the child link frame (RBDA Table 4.1): `(a, 0)` for a revolute,
    /// `(0, a)` for a prismatic joint.
    #[inline]
    pub fn motion_subspace(&self) -> Motion {
        match self.kind {
            JointKind::Revolute => Motion {
                ang: self.axis,
                lin: Vec3::ZERO,
            },
            JointKind::Prismatic => Motion {
                ang: Vec3::ZERO,
                lin: self.axis,
            },
        }
    }

    /// `Sᵀ f`: the joint-space component of a spatial force in the child link frame.
    #[inline]
    pub fn project_force(&self, f: &Force) -> f64 {
        match self.kind {
            JointKind::Revolute => self.axis.dot(f.ang),
            JointKind::Prismatic => self.axis.dot(f.lin),
        }
    }

    /// `ⁱX_{i−1}(q) = X_J(q) X_T`: parent link frame → child link frame at joint position `q`.
    #[inline]
    pub fn transform(&self, q: f64) -> Transform {
        match self.kind {
            // The child frame is the joint frame rotated by q about a: E_J = R(a, q)ᵀ = R(a, −q).
            JointKind::Revolute => Transform {
                rot: Mat3::from_axis_angle(self.axis, -q).mul_mat(&self.origin.rot),
                trans: self.origin.trans,
            },
            // The child frame is the joint frame shifted by q a (in joint coordinates).
            JointKind::Prismatic => Transform {
                rot: self.origin.rot,
                trans: self.origin.trans + self.origin.rot.tr_mul_vec(self.axis * q),
            },
        }
    }
}

/// A fixed-base serial chain with `DOF` joints.
///
/// Build it with [`Robot::new`], which validates and normalizes the data; the algorithms are in
/// the `rnea`, `crba` and `forward` files of [`crate::dynamics`].
#[derive(Debug, Clone, PartialEq)]
pub struct Robot<const DOF: usize> {
    segments: [Segment; DOF],
    gravity: Vec3,
}

impl<const DOF: usize> Robot<DOF> {
    /// A robot from its segments (base to tip) and the gravity vector in the base frame
    /// [m/s²] (e.g. `[0, 0, −9.81]`).
    ///
    /// Axes are normalized. Errors name the first offending segment: an axis that is not finite
    /// or shorter than [`AXIS_MIN_NORM`], a non-finite origin, a link inertia that is not
    /// finite, has negative mass or a rotational inertia about its centre of mass that is not
    /// positive semi-definite (relative tolerance [`INERTIA_PSD_TOL_REL`]), or limits with
    /// `lower > upper` or negative velocity/effort.
    pub fn new(segments: [Segment; DOF], gravity: [f64; 3]) -> Result<Self, DynamicsError> {
        const { assert!(DOF > 0, "a robot needs at least one joint") };
        let mut segments = segments;
        for (joint, seg) in segments.iter_mut().enumerate() {
            let norm = seg.axis.norm();
            let long_enough = norm >= AXIS_MIN_NORM;
            if !seg.axis.is_finite() || !long_enough {
                return Err(DynamicsError::InvalidAxis { joint });
            }
            seg.axis = seg.axis * (1.0 / norm);
            if !seg.origin.rot.is_finite() || !seg.origin.trans.is_finite() {
                return Err(DynamicsError::InvalidOrigin { joint });
            }
            if !inertia_is_valid(&seg.inertia) {
                return Err(DynamicsError::InvalidInertia { link: joint });
            }
            if !seg.limits.is_valid() {
                return Err(DynamicsError::InvalidLimits { joint });
            }
        }
        let gravity = Vec3(gravity);
        if !gravity.is_finite() {
            return Err(DynamicsError::InvalidGravity);
        }
        Ok(Robot { segments, gravity })
    }

    /// The same robot with `inertia` (in the link's coordinates) added to the link moved by
    /// joint `link`: a held object or a payload.
    ///
    /// # Errors
    /// [`DynamicsError::BadFrame`] when `link ≥ DOF`, and those of [`Robot::new`] for the sum.
    pub fn with_link_inertia(&self, link: usize, inertia: Inertia) -> Result<Self, DynamicsError> {
        let mut segments = self.segments;
        let Some(seg) = segments.get_mut(link) else {
            return Err(DynamicsError::BadFrame { link });
        };
        seg.inertia += inertia;
        Robot::new(segments, self.gravity.0)
    }

    /// The segments, base to tip.
    pub fn segments(&self) -> &[Segment; DOF] {
        &self.segments
    }

    /// Gravity in the base frame [m/s²].
    pub fn gravity_vector(&self) -> [f64; 3] {
        self.gravity.0
    }

    /// The limits of every joint, base to tip.
    pub fn limits(&self) -> [JointLimits; DOF] {
        core::array::from_fn(|i| self.segments[i].limits)
    }

    /// SHA-256 of the canonical serialization of the model: the identity a table file stores
    /// ([`crate::table::TableView::check_model_hash`]), so that a table planned for one robot
    /// never drives another. The firmware computes it from the model it loaded; the host from
    /// the URDF it planned with; both get the same bytes.
    ///
    /// Serialization (little-endian, f64 as IEEE-754 bits): the ASCII tag
    /// `toptrack-robot-model/1`, `dof` as `u32`, gravity (3 × f64), then per segment base to tip:
    /// joint kind (`u32`, 0 = revolute, 1 = prismatic), unit axis (3), origin rotation (9, row
    /// major) and translation (3), mass (1), first moment `h` (3), rotational inertia `Ī` (9,
    /// row major), limits lower, upper, velocity, effort (4; `±∞` as their bits).
    ///
    /// ```
    /// use toptrack_core::dynamics::{Inertia, JointKind, JointLimits, Mat3, Robot, Segment, Transform, Vec3};
    /// let seg = Segment {
    ///     kind: JointKind::Revolute,
    ///     origin: Transform::IDENTITY,
    ///     axis: Vec3([0.0, 0.0, 1.0]),
    ///     inertia: Inertia::from_com(1.0, Vec3([0.1, 0.0, 0.0]), Mat3::diagonal(0.01)),
    ///     limits: JointLimits::UNLIMITED,
    /// };
    /// let a = Robot::new([seg], [0.0, 0.0, -9.81])?;
    /// let b = Robot::new([seg], [0.0, 0.0, -9.8])?;
    /// assert_eq!(a.model_hash(), a.clone().model_hash());
    /// assert_ne!(a.model_hash(), b.model_hash());
    /// # Ok::<(), toptrack_core::dynamics::DynamicsError>(())
    /// ```
    pub fn model_hash(&self) -> [u8; crate::hash::DIGEST_LEN] {
        let mut h = crate::hash::Sha256::new();
        h.update(b"toptrack-robot-model/1");
        h.update_u32(DOF as u32);
        h.update_f64s(&self.gravity.0);
        for seg in &self.segments {
            h.update_u32(match seg.kind {
                JointKind::Revolute => 0,
                JointKind::Prismatic => 1,
            });
            h.update_f64s(&seg.axis.0);
            for row in &seg.origin.rot.0 {
                h.update_f64s(row);
            }
            h.update_f64s(&seg.origin.trans.0);
            h.update_f64(seg.inertia.mass);
            h.update_f64s(&seg.inertia.h.0);
            for row in &seg.inertia.ibar.0 {
                h.update_f64s(row);
            }
            let l = &seg.limits;
            h.update_f64s(&[l.lower, l.upper, l.velocity, l.effort]);
        }
        h.finish()
    }

    /// `ⁱX_{i−1}(q)` for every joint: the transforms from each link's parent frame (the base
    /// for i = 0) to the link frame, the kinematics pass shared by all algorithms.
    #[inline]
    pub fn link_transforms(&self, q: &[f64; DOF]) -> [Transform; DOF] {
        core::array::from_fn(|i| self.segments[i].transform(q[i]))
    }
}

/// Finite, `m ≥ 0`, and the rotational inertia about the centre of mass positive semi-definite:
/// every principal minor ≥ −tol (Sylvester's criterion for semi-definiteness needs all of them).
fn inertia_is_valid(inertia: &Inertia) -> bool {
    let mass_ok = inertia.mass >= 0.0 && inertia.mass.is_finite();
    if !mass_ok || !inertia.h.is_finite() || !inertia.ibar.is_finite() {
        return false;
    }
    let i = inertia.i_com().0;
    let trace = i[0][0] + i[1][1] + i[2][2];
    let tol = INERTIA_PSD_TOL_REL * trace.abs();
    let minor2 = |a: usize, b: usize| i[a][a] * i[b][b] - i[a][b] * i[b][a];
    let det = i[0][0] * minor2(1, 2) - i[0][1] * (i[1][0] * i[2][2] - i[1][2] * i[2][0])
        + i[0][2] * (i[1][0] * i[2][1] - i[1][1] * i[2][0]);
    (0..3).all(|k| i[k][k] >= -tol)
        && minor2(0, 1) >= -tol * trace.abs()
        && minor2(0, 2) >= -tol * trace.abs()
        && minor2(1, 2) >= -tol * trace.abs()
        && det >= -tol * trace * trace
}

#[cfg(test)]
mod tests {
    extern crate std;
    use super::*;

    fn segment(kind: JointKind, axis: [f64; 3]) -> Segment {
        Segment {
            kind,
            origin: Transform::from_origin([0.1, 0.2, 0.3], [0.3, -0.2, 0.9]),
            axis: Vec3(axis),
            inertia: Inertia::from_com(1.0, Vec3([0.0, 0.0, 0.1]), Mat3::diagonal(0.01)),
            limits: JointLimits::UNLIMITED,
        }
    }

    #[test]
    fn revolute_transform_rotates_about_the_axis_in_the_joint_frame() {
        let seg = segment(JointKind::Revolute, [0.0, 0.6, 0.8]);
        let q = 0.7;
        let x = seg.transform(q);
        // The child frame's axes in the parent are R_T R(a, q).
        let expected =
            Mat3::from_rpy([0.3, -0.2, 0.9]).mul_mat(&Mat3::from_axis_angle(seg.axis, q));
        let got = x.rot.transpose();
        for (a, b) in got.0.iter().flatten().zip(expected.0.iter().flatten()) {
            assert!((a - b).abs() < 1e-14);
        }
        assert_eq!(x.trans, seg.origin.trans);
    }

    #[test]
    fn prismatic_transform_shifts_along_the_axis_in_the_joint_frame() {
        let seg = segment(JointKind::Prismatic, [1.0, 0.0, 0.0]);
        let x = seg.transform(0.5);
        let shift = Mat3::from_rpy([0.3, -0.2, 0.9]).mul_vec(Vec3([0.5, 0.0, 0.0]));
        let expected = Vec3([0.1, 0.2, 0.3]) + shift;
        assert!((x.trans - expected).norm() < 1e-14);
    }

    #[test]
    fn new_rejects_bad_data_naming_the_segment() {
        let good = segment(JointKind::Revolute, [0.0, 0.0, 2.0]);
        let robot = Robot::new([good, good], [0.0, 0.0, -9.81]);
        assert!(robot.is_ok_and(|r| (r.segments()[0].axis.norm() - 1.0).abs() < 1e-15));

        let zero_axis = segment(JointKind::Revolute, [0.0, 0.0, 0.0]);
        assert_eq!(
            Robot::new([good, zero_axis], [0.0; 3]),
            Err(DynamicsError::InvalidAxis { joint: 1 })
        );
        let mut bad_inertia = good;
        bad_inertia.inertia = Inertia::from_com(1.0, Vec3::ZERO, Mat3::diagonal(-0.1));
        assert_eq!(
            Robot::new([bad_inertia, good], [0.0; 3]),
            Err(DynamicsError::InvalidInertia { link: 0 })
        );
        let mut bad_limits = good;
        bad_limits.limits.lower = 1.0;
        bad_limits.limits.upper = -1.0;
        assert_eq!(
            Robot::new([good, bad_limits], [0.0; 3]),
            Err(DynamicsError::InvalidLimits { joint: 1 })
        );
        assert_eq!(
            Robot::new([good, good], [0.0, f64::NAN, 0.0]),
            Err(DynamicsError::InvalidGravity)
        );
    }
}
