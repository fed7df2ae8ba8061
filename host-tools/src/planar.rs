//! The planar point-mass chain of the anchor set's `torq` family
//! (`shared/anchors/instances/README.md`): massless links of lengths `L_j`, a point mass `m_k` at
//! each link's tip, moving in a vertical plane with gravity along −y.
//!
//! With `θ_j = q_1 + … + q_j` and `p_k = Σ_{j≤k} L_j (cos θ_j, sin θ_j)`, the inverse dynamics is
//! `τ_i = Σ_{k≥i} m_k ∂p_k/∂q_i · (p̈_k + (0, g))`, where `∂p_k/∂q_i = Σ_{i≤j≤k} L_j (−sin θ_j,
//! cos θ_j)` and `p̈_k = Σ_{j≤k} L_j (θ̈_j (−sin θ_j, cos θ_j) − θ̇_j² (cos θ_j, sin θ_j))`.

use toptrack_core::dynamics::InverseDynamics;

use crate::anchor::PlanarChain;

/// The chain sized for capacity `D` joints (joints beyond `dof` are absent: zero torque).
#[derive(Debug, Clone, PartialEq)]
pub struct PlanarChainModel<const D: usize> {
    dof: usize,
    lengths: [f64; D],
    masses: [f64; D],
    gravity: f64,
}

impl<const D: usize> PlanarChainModel<D> {
    /// From the instance's model (`dof ≤ D` entries).
    pub fn new(model: &PlanarChain) -> Self {
        let mut lengths = [0.0; D];
        let mut masses = [0.0; D];
        let dof = model.link_lengths.len().min(D);
        lengths[..dof].copy_from_slice(&model.link_lengths[..dof]);
        masses[..dof].copy_from_slice(&model.masses[..dof]);
        PlanarChainModel {
            dof,
            lengths,
            masses,
            gravity: model.gravity,
        }
    }
}

impl<const D: usize> InverseDynamics<D> for PlanarChainModel<D> {
    fn inverse_dynamics(&self, q: &[f64; D], qd: &[f64; D], qdd: &[f64; D]) -> [f64; D] {
        let n = self.dof;
        // Absolute link angles and their rates.
        let (mut th, mut thd, mut thdd) = ([0.0; D], [0.0; D], [0.0; D]);
        let (mut a, mut ad, mut add) = (0.0, 0.0, 0.0);
        for j in 0..n {
            a += q[j];
            ad += qd[j];
            add += qdd[j];
            (th[j], thd[j], thdd[j]) = (a, ad, add);
        }
        // Tip accelerations plus gravity, per mass: (p̈_k + (0, g)).
        let mut acc = [[0.0; 2]; D];
        let mut sum = [0.0, 0.0];
        for j in 0..n {
            let (s, c) = th[j].sin_cos();
            let l = self.lengths[j];
            sum[0] += l * (-s * thdd[j] - c * thd[j] * thd[j]);
            sum[1] += l * (c * thdd[j] - s * thd[j] * thd[j]);
            acc[j] = [sum[0], sum[1] + self.gravity];
        }
        // τ_i = Σ_{k≥i} m_k J_ki · acc_k with J_ki = Σ_{i≤j≤k} L_j (−sin θ_j, cos θ_j):
        // accumulate the force Σ_{k≥j} m_k acc_k from the tip and project it joint by joint.
        let mut tau = [0.0; D];
        let mut force = [0.0, 0.0];
        let mut moment = 0.0;
        for j in (0..n).rev() {
            force[0] += self.masses[j] * acc[j][0];
            force[1] += self.masses[j] * acc[j][1];
            let (s, c) = th[j].sin_cos();
            moment += self.lengths[j] * (-s * force[0] + c * force[1]);
            tau[j] = moment;
        }
        tau
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Finite-difference check of τ against the Lagrangian of a 2-link chain, and the
    /// one-link pendulum in closed form.
    #[test]
    fn pendulum_and_two_link_identities() {
        let one = PlanarChain {
            link_lengths: vec![0.5],
            masses: vec![2.0],
            gravity: 9.81,
        };
        let m = PlanarChainModel::<1>::new(&one);
        let (q, qdd) = (0.3_f64, 1.7);
        let tau = m.inverse_dynamics(&[q], &[0.9], &[qdd])[0];
        let expected = 2.0 * 0.25 * qdd + 2.0 * 9.81 * 0.5 * q.cos();
        assert!((tau - expected).abs() < 1e-12, "{tau} vs {expected}");

        // Two links: τ = M q̈ + h with M from the kinetic energy; compare M columns by
        // differencing τ in q̈ at q̇ = 0, and symmetric M.
        let two = PlanarChain {
            link_lengths: vec![0.4, 0.3],
            masses: vec![1.5, 0.7],
            gravity: 9.81,
        };
        let m = PlanarChainModel::<2>::new(&two);
        let q = [0.2, -0.7];
        let g = m.inverse_dynamics(&q, &[0.0; 2], &[0.0; 2]);
        let col = |k: usize| {
            let mut e = [0.0; 2];
            e[k] = 1.0;
            let t = m.inverse_dynamics(&q, &[0.0; 2], &e);
            [t[0] - g[0], t[1] - g[1]]
        };
        let (c0, c1) = (col(0), col(1));
        assert!((c0[1] - c1[0]).abs() < 1e-12, "M symmetric");
        let (l1, l2, m2) = (0.4, 0.3, 0.7);
        let m22 = m2 * l2 * l2;
        let m12 = m22 + m2 * l1 * l2 * q[1].cos();
        assert!((c1[1] - m22).abs() < 1e-12 && (c1[0] - m12).abs() < 1e-12);
    }
}
