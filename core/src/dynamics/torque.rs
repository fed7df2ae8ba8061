//! The TOPP coefficients of joint torque limits, thesis Eq. (3.5).
//!
//! Along a path `q = p(s)`, `q̇ = p' ṡ` and `q̈ = p'' ṡ² + p' s̈` (thesis Eq. 3.4), so
//! `τ = M(p)(p'' ṡ² + p' s̈) + C(p, p' ṡ) p' ṡ + g(p) = a s̈ + b ṡ² + c` with
//! `a = M(p) p'`, `b = M(p) p'' + C(p, p') p'`, `c = g(p)` (C q̇ is quadratic in q̇). Three
//! inverse-dynamics calls give them without an explicit Coriolis tensor (toppra's approach):
//! `c = ID(p, 0, 0)`, `a = ID(p, 0, p') − c`, `b = ID(p, p', p'') − c`.
//!
//! Both discretization schemes use these per-gridpoint coefficients: collocation applies them at
//! stage i, first-order interpolation combines those of gridpoints i and i + 1 (thesis §3.8.4).

use super::InverseDynamics;

/// `τ(s) = a(s) s̈ + b(s) ṡ² + c(s)` at one path point (thesis Eq. 3.5).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TorqueCoefficients<const DOF: usize> {
    /// a = M(p) p' [N·m per unit s̈].
    pub a: [f64; DOF],
    /// b = M(p) p'' + C(p, p') p' [N·m per unit ṡ²].
    pub b: [f64; DOF],
    /// c = g(p) \[N·m\].
    pub c: [f64; DOF],
}

/// The coefficients of thesis Eq. (3.5) at the path point `q = p(s)`, `dq = p'(s)`,
/// `ddq = p''(s)`, from three inverse-dynamics evaluations.
///
/// ```
/// use toptrack_core::dynamics::{InverseDynamics, torque_coefficients};
/// // A unit point mass on a prismatic joint along gravity: τ = q̈ + 9.81.
/// struct Slider;
/// impl InverseDynamics<1> for Slider {
///     fn inverse_dynamics(&self, _q: &[f64; 1], _qd: &[f64; 1], qdd: &[f64; 1]) -> [f64; 1] {
///         [qdd[0] + 9.81]
///     }
/// }
/// let k = torque_coefficients(&Slider, &[0.0], &[2.0], &[0.5]);
/// assert_eq!((k.a[0], k.b[0], k.c[0]), (2.0, 0.5, 9.81));
/// ```
pub fn torque_coefficients<const DOF: usize, D: InverseDynamics<DOF>>(
    dynamics: &D,
    q: &[f64; DOF],
    dq: &[f64; DOF],
    ddq: &[f64; DOF],
) -> TorqueCoefficients<DOF> {
    let zero = [0.0; DOF];
    let c = dynamics.inverse_dynamics(q, &zero, &zero);
    let mut a = dynamics.inverse_dynamics(q, &zero, dq);
    let mut b = dynamics.inverse_dynamics(q, dq, ddq);
    for i in 0..DOF {
        a[i] -= c[i];
        b[i] -= c[i];
    }
    TorqueCoefficients { a, b, c }
}
