//! Recursive Newton–Euler inverse dynamics (RBDA Table 5.1), specialised to a serial chain
//! (`λ(i) = i − 1`), with gravity as a fictitious base acceleration `a₀ = −a_g` (RBDA §5.3).

use super::model::Robot;
use super::spatial::{Force, Motion, Transform, Vec3};

impl<const DOF: usize> Robot<DOF> {
    /// Inverse dynamics `τ = M(q) q̈ + C(q, q̇) q̇ + g(q)` [N·m or N].
    pub fn inverse_dynamics(
        &self,
        q: &[f64; DOF],
        qd: &[f64; DOF],
        qdd: &[f64; DOF],
    ) -> [f64; DOF] {
        self.rnea(&self.link_transforms(q), qd, qdd, true)
    }

    /// Gravity torques `g(q) = ID(q, 0, 0)`.
    pub fn gravity(&self, q: &[f64; DOF]) -> [f64; DOF] {
        self.rnea(&self.link_transforms(q), &[0.0; DOF], &[0.0; DOF], true)
    }

    /// Nonlinear effects `C(q, q̇) q̇ + g(q) = ID(q, q̇, 0)`.
    pub fn nonlinear_effects(&self, q: &[f64; DOF], qd: &[f64; DOF]) -> [f64; DOF] {
        self.rnea(&self.link_transforms(q), qd, &[0.0; DOF], true)
    }

    /// Coriolis and centrifugal torques `C(q, q̇) q̇`: RNEA with `q̈ = 0` and gravity off (no
    /// subtraction of `g`, so no cancellation).
    pub fn coriolis(&self, q: &[f64; DOF], qd: &[f64; DOF]) -> [f64; DOF] {
        self.rnea(&self.link_transforms(q), qd, &[0.0; DOF], false)
    }

    /// RNEA on precomputed link transforms `x[i] = ⁱX_{i−1}(q)`.
    ///
    /// Forward pass (Table 5.1 l. 3–8): `vᵢ = Xᵢ v_{i−1} + Sᵢ q̇ᵢ`,
    /// `aᵢ = Xᵢ a_{i−1} + Sᵢ q̈ᵢ + vᵢ × Sᵢ q̇ᵢ`, `fᵢ = Iᵢ aᵢ + vᵢ ×* Iᵢ vᵢ`.
    /// Backward pass (l. 10–14): `τᵢ = Sᵢᵀ fᵢ`, `f_{i−1} += Xᵢᵀ fᵢ`.
    pub(super) fn rnea(
        &self,
        x: &[Transform; DOF],
        qd: &[f64; DOF],
        qdd: &[f64; DOF],
        with_gravity: bool,
    ) -> [f64; DOF] {
        let mut f = [Force::ZERO; DOF];
        let mut v = Motion::ZERO;
        let mut a = Motion {
            ang: Vec3::ZERO,
            lin: if with_gravity {
                -Vec3(self.gravity_vector())
            } else {
                Vec3::ZERO
            },
        };
        for (i, seg) in self.segments().iter().enumerate() {
            let s = seg.motion_subspace();
            let v_j = s * qd[i];
            v = x[i].apply_motion(v) + v_j;
            a = x[i].apply_motion(a) + s * qdd[i] + v.cross_motion(v_j);
            let inertia = &seg.inertia;
            f[i] = inertia.mul_motion(a) + v.cross_force(inertia.mul_motion(v));
        }
        let mut tau = [0.0; DOF];
        for i in (0..DOF).rev() {
            tau[i] = self.segments()[i].project_force(&f[i]);
            if i > 0 {
                let to_parent = x[i].tr_apply_force(f[i]);
                f[i - 1] += to_parent;
            }
        }
        tau
    }
}
