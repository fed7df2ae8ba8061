//! Forward dynamics by the joint-space inertia method: `M(q)` by CRBA, `C q̇ + g` by RNEA, and a
//! Cholesky solve of `M q̈ = τ − C q̇ − g` (RBDA §6.1 and §6.5).
//!
//! For the 6–7 joints of an arm this is competitive with the articulated-body algorithm (RBDA
//! Ch. 10 compares the operation counts; the O(n³) factorization only dominates for long
//! chains), and it reuses the two algorithms the controller already runs.

use super::model::Robot;
use super::{DynamicsError, MASS_MATRIX_PIVOT_MIN_REL};

impl<const DOF: usize> Robot<DOF> {
    /// Forward dynamics `q̈ = M(q)⁻¹ (τ − C(q, q̇) q̇ − g(q))`.
    ///
    /// Fails with [`DynamicsError::MassMatrixSingular`] when `M(q)` is not numerically positive
    /// definite (or an input is not finite).
    pub fn forward_dynamics(
        &self,
        q: &[f64; DOF],
        qd: &[f64; DOF],
        tau: &[f64; DOF],
    ) -> Result<[f64; DOF], DynamicsError> {
        let x = self.link_transforms(q);
        let mut m = self.crba(&x);
        let nle = self.rnea(&x, qd, &[0.0; DOF], true);
        let mut rhs: [f64; DOF] = core::array::from_fn(|i| tau[i] - nle[i]);
        cholesky_in_place(&mut m)?;
        cholesky_solve(&m, &mut rhs);
        Ok(rhs)
    }
}

/// `M = L Lᵀ`: overwrites the lower triangle of `m` with `L` (the strict upper triangle is left
/// as it was and never read again).
fn cholesky_in_place<const DOF: usize>(m: &mut [[f64; DOF]; DOF]) -> Result<(), DynamicsError> {
    for j in 0..DOF {
        let row_j = m[j];
        let d = row_j[j] - dot(&row_j[..j], &row_j[..j]);
        let positive = d > MASS_MATRIX_PIVOT_MIN_REL * row_j[j];
        if !positive || !d.is_finite() {
            return Err(DynamicsError::MassMatrixSingular { joint: j });
        }
        let l_jj = libm::sqrt(d);
        m[j][j] = l_jj;
        let inv = 1.0 / l_jj;
        for row_i in m.iter_mut().skip(j + 1) {
            row_i[j] = (row_i[j] - dot(&row_i[..j], &row_j[..j])) * inv;
        }
    }
    Ok(())
}

#[inline]
fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// Solves `L Lᵀ y = b` in place (`b` becomes `y`) with the factor of [`cholesky_in_place`].
fn cholesky_solve<const DOF: usize>(l: &[[f64; DOF]; DOF], b: &mut [f64; DOF]) {
    for i in 0..DOF {
        let mut s = b[i];
        for k in 0..i {
            s -= l[i][k] * b[k];
        }
        b[i] = s / l[i][i];
    }
    for i in (0..DOF).rev() {
        let mut s = b[i];
        for k in (i + 1)..DOF {
            s -= l[k][i] * b[k];
        }
        b[i] = s / l[i][i];
    }
}
