//! The composite-rigid-body algorithm for the joint-space mass matrix (RBDA Table 6.2),
//! specialised to a serial chain.

use super::model::Robot;
use super::spatial::Transform;

impl<const DOF: usize> Robot<DOF> {
    /// The joint-space mass matrix `M(q)` [kg·m², kg·m, kg], symmetric positive definite for
    /// a physical chain; row-major `m[i][j]`.
    pub fn mass_matrix(&self, q: &[f64; DOF]) -> [[f64; DOF]; DOF] {
        self.crba(&self.link_transforms(q))
    }

    /// CRBA on precomputed link transforms `x[i] = ⁱX_{i−1}(q)`.
    ///
    /// Composite inertias `Iᶜ_{i−1} += Xᵢᵀ Iᶜᵢ Xᵢ` (Table 6.2 l. 2–7), then per joint
    /// `F = Iᶜᵢ Sᵢ`, `Hᵢᵢ = Sᵢᵀ F` and, walking to the base, `F = Xⱼᵀ F`,
    /// `H_{i,j−1} = H_{j−1,i} = S_{j−1}ᵀ F` (l. 8–16).
    #[allow(non_snake_case)]
    pub(super) fn crba(&self, x: &[Transform; DOF]) -> [[f64; DOF]; DOF] {
        let segments = self.segments();
        let mut composite = core::array::from_fn::<_, DOF, _>(|i| segments[i].inertia);
        for i in (1..DOF).rev() {
            let to_parent = composite[i].to_parent(&x[i]);
            composite[i - 1] += to_parent;
        }
        let mut H = [[0.0; DOF]; DOF];
        for i in 0..DOF {
            let mut f = composite[i].mul_motion(segments[i].motion_subspace());
            H[i][i] = segments[i].project_force(&f);
            for j in (1..=i).rev() {
                f = x[j].tr_apply_force(f);
                let h = segments[j - 1].project_force(&f);
                H[i][j - 1] = h;
                H[j - 1][i] = h;
            }
        }
        H
    }
}
