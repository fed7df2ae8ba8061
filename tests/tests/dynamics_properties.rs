//! Properties of core::dynamics that need no reference, for the three shipped robots (Denso
//! VS-060, UR5e, Panda): M symmetric positive definite, RNEA = M q̈ + n, RNEA(q, 0, 0) = g,
//! C q̇ + g = n, forward dynamics inverts RNEA, the energy balance of a simulated motion, and the
//! torque coefficients of thesis Eq. (3.5).
//!
//! Seeded proptest; the case count is a knob (`PROPTEST_CASES`, small by default).

use proptest::prelude::*;
use proptest::test_runner::{Config, RngSeed};
use toptrack_core::dynamics::{Robot, Transform, torque_coefficients};
use toptrack_tests::models_dir;
use toptrack_tests::tolerances::{DYN_ENERGY_REL, DYN_FD_ROUNDTRIP_REL, DYN_IDENTITY_REL};
use toptrack_tools::urdf;

const SEED: u64 = 0x7070_3a11;
const GRAVITY: [f64; 3] = [0.0, 0.0, -9.81];
/// Bound of the sampled joint accelerations [rad/s²] (the reference's engineering choice).
const QDD_BOUND: f64 = 10.0;

fn config(default_cases: u32) -> Config {
    let cases = std::env::var("PROPTEST_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default_cases);
    Config {
        cases,
        rng_seed: RngSeed::Fixed(SEED),
        ..Config::default()
    }
}

fn robot<const DOF: usize>(file: &str) -> Robot<DOF> {
    urdf::load_file(&models_dir().join(file))
        .and_then(|chain| chain.robot::<DOF>(GRAVITY))
        .unwrap_or_else(|e| panic!("{file}: {e}"))
}

/// Maps unit samples `u ∈ [0, 1)` to a state inside the joint limits (position limits clipped
/// to ±π for unlimited joints; velocities within the velocity limits).
fn state<const DOF: usize>(robot: &Robot<DOF>, u: &[f64]) -> ([f64; DOF], [f64; DOF], [f64; DOF]) {
    let limits = robot.limits();
    let q = std::array::from_fn(|i| {
        let (lo, hi) = (
            limits[i].lower.max(-std::f64::consts::PI),
            limits[i].upper.min(std::f64::consts::PI),
        );
        lo + (hi - lo) * u[i]
    });
    let qd = std::array::from_fn(|i| limits[i].velocity.min(3.0) * (2.0 * u[DOF + i] - 1.0));
    let qdd = std::array::from_fn(|i| QDD_BOUND * (2.0 * u[2 * DOF + i] - 1.0));
    (q, qd, qdd)
}

fn norm(v: &[f64]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

fn mat_vec<const DOF: usize>(m: &[[f64; DOF]; DOF], v: &[f64; DOF]) -> [f64; DOF] {
    std::array::from_fn(|i| (0..DOF).map(|j| m[i][j] * v[j]).sum())
}

/// Cholesky pivots of `m` (independent of the core's solver): all positive ⇔ positive definite.
fn cholesky_pivots<const DOF: usize>(m: &[[f64; DOF]; DOF]) -> [f64; DOF] {
    let mut l = [[0.0; DOF]; DOF];
    let mut pivots = [0.0; DOF];
    for j in 0..DOF {
        let d = m[j][j] - (0..j).map(|k| l[j][k] * l[j][k]).sum::<f64>();
        pivots[j] = d;
        if d <= 0.0 {
            return pivots;
        }
        l[j][j] = d.sqrt();
        for i in (j + 1)..DOF {
            l[i][j] = (m[i][j] - (0..j).map(|k| l[i][k] * l[j][k]).sum::<f64>()) / l[j][j];
        }
    }
    pivots
}

fn check_identities<const DOF: usize>(robot: &Robot<DOF>, u: &[f64]) -> Result<(), TestCaseError> {
    let (q, qd, qdd) = state(robot, u);
    let m = robot.mass_matrix(&q);
    for (i, row) in m.iter().enumerate() {
        for (j, &m_ij) in row.iter().enumerate().take(i) {
            prop_assert_eq!(m_ij, m[j][i], "M not symmetric at ({}, {})", i, j);
        }
    }
    let pivots = cholesky_pivots(&m);
    prop_assert!(
        pivots.iter().all(|&p| p > 0.0),
        "M not positive definite: pivots {:?}",
        pivots
    );

    let tau = robot.inverse_dynamics(&q, &qd, &qdd);
    let nle = robot.nonlinear_effects(&q, &qd);
    let m_qdd = mat_vec(&m, &qdd);
    let scale = norm(&tau).max(norm(&nle)).max(norm(&m_qdd));
    let resid: Vec<f64> = (0..DOF).map(|i| tau[i] - m_qdd[i] - nle[i]).collect();
    prop_assert!(
        norm(&resid) <= DYN_IDENTITY_REL * scale,
        "RNEA ≠ M q̈ + n: {:e}",
        norm(&resid) / scale
    );

    let g = robot.gravity(&q);
    let id0 = robot.inverse_dynamics(&q, &[0.0; DOF], &[0.0; DOF]);
    prop_assert_eq!(g, id0);
    let c = robot.coriolis(&q, &qd);
    let resid: Vec<f64> = (0..DOF).map(|i| c[i] + g[i] - nle[i]).collect();
    prop_assert!(norm(&resid) <= DYN_IDENTITY_REL * norm(&nle).max(norm(&g)));

    let qdd_back = robot
        .forward_dynamics(&q, &qd, &tau)
        .map_err(|e| TestCaseError::fail(e.to_string()))?;
    let resid: Vec<f64> = (0..DOF).map(|i| qdd_back[i] - qdd[i]).collect();
    prop_assert!(
        norm(&resid) <= DYN_FD_ROUNDTRIP_REL * norm(&qdd),
        "FD(RNEA(q̈)) ≠ q̈: {:e}",
        norm(&resid) / norm(&qdd)
    );
    Ok(())
}

/// a s̈ + b ṡ² + c = ID(p, p' ṡ, p'' ṡ² + p' s̈) (thesis Eq. 3.4–3.5).
fn check_torque_coefficients<const DOF: usize>(
    robot: &Robot<DOF>,
    u: &[f64],
) -> Result<(), TestCaseError> {
    let (p, _, _) = state(robot, u);
    let dp: [f64; DOF] = std::array::from_fn(|i| 2.0 * u[DOF + i] - 1.0);
    let ddp: [f64; DOF] = std::array::from_fn(|i| 4.0 * u[2 * DOF + i] - 2.0);
    let sd = 2.0 * u[3 * DOF];
    let sdd = 10.0 * u[3 * DOF + 1] - 5.0;
    let k = torque_coefficients(robot, &p, &dp, &ddp);
    let qd = dp.map(|v| v * sd);
    let qdd = std::array::from_fn(|i| ddp[i] * sd * sd + dp[i] * sdd);
    let tau = robot.inverse_dynamics(&p, &qd, &qdd);
    let from_coeffs: Vec<f64> = (0..DOF)
        .map(|i| k.a[i] * sdd + k.b[i] * sd * sd + k.c[i])
        .collect();
    let resid: Vec<f64> = (0..DOF).map(|i| from_coeffs[i] - tau[i]).collect();
    let scale = norm(&tau)
        .max(norm(&k.c))
        .max(norm(&k.a) * sdd.abs())
        .max(norm(&k.b) * sd * sd);
    prop_assert!(
        norm(&resid) <= DYN_IDENTITY_REL * scale,
        "{:e}",
        norm(&resid) / scale
    );
    // c = g, a = M p'.
    prop_assert_eq!(k.c, robot.gravity(&p));
    let m_dp = mat_vec(&robot.mass_matrix(&p), &dp);
    let resid: Vec<f64> = (0..DOF).map(|i| k.a[i] - m_dp[i]).collect();
    prop_assert!(norm(&resid) <= DYN_IDENTITY_REL * (norm(&m_dp) + norm(&k.c)));
    Ok(())
}

/// Kinetic plus potential energy, `½ q̇ᵀ M q̇ − Σ mᵢ g·cᵢ` (cᵢ: centre of mass of link i in the
/// base frame).
fn energy<const DOF: usize>(robot: &Robot<DOF>, q: &[f64; DOF], qd: &[f64; DOF]) -> f64 {
    let kinetic = 0.5
        * (0..DOF)
            .map(|i| qd[i] * mat_vec(&robot.mass_matrix(q), qd)[i])
            .sum::<f64>();
    let g = robot.gravity_vector();
    let mut x_base = Transform::IDENTITY;
    let mut potential = 0.0;
    for (seg, x) in robot.segments().iter().zip(robot.link_transforms(q)) {
        x_base = x.compose(&x_base);
        let com = x_base.point_to_parent(seg.inertia.com());
        potential -= seg.inertia.mass * (g[0] * com.0[0] + g[1] * com.0[1] + g[2] * com.0[2]);
    }
    kinetic + potential
}

/// RK4 over `(q, q̇, W)` with `q̈ = FD(q, q̇, τ)`, `Ẇ = q̇·τ` under a constant τ; then
/// `E(T) − E(0) = W(T)`.
fn check_energy<const DOF: usize>(robot: &Robot<DOF>, u: &[f64]) -> Result<(), TestCaseError> {
    const DURATION_S: f64 = 0.2;
    const STEPS: usize = 2000;
    let (q0, qd0, _) = state(robot, u);
    let limits = robot.limits();
    // Small torques: the light wrists would otherwise spin up beyond what RK4 resolves.
    let tau: [f64; DOF] =
        std::array::from_fn(|i| 0.02 * limits[i].effort * (2.0 * u[2 * DOF + i] - 1.0));
    let qd0 = qd0.map(|v| 0.3 * v);
    let rhs = |q: &[f64; DOF], qd: &[f64; DOF]| -> Result<([f64; DOF], f64), TestCaseError> {
        let qdd = robot
            .forward_dynamics(q, qd, &tau)
            .map_err(|e| TestCaseError::fail(e.to_string()))?;
        Ok((qdd, (0..DOF).map(|i| qd[i] * tau[i]).sum()))
    };
    let dt = DURATION_S / STEPS as f64;
    let (mut q, mut qd, mut work) = (q0, qd0, 0.0);
    let add = |a: &[f64; DOF], b: &[f64; DOF], h: f64| -> [f64; DOF] {
        std::array::from_fn(|i| a[i] + h * b[i])
    };
    for _ in 0..STEPS {
        let (a1, p1) = rhs(&q, &qd)?;
        let (q2, qd2) = (add(&q, &qd, dt / 2.0), add(&qd, &a1, dt / 2.0));
        let (a2, p2) = rhs(&q2, &qd2)?;
        let (q3, qd3) = (add(&q, &qd2, dt / 2.0), add(&qd, &a2, dt / 2.0));
        let (a3, p3) = rhs(&q3, &qd3)?;
        let (q4, qd4) = (add(&q, &qd3, dt), add(&qd, &a3, dt));
        let (a4, p4) = rhs(&q4, &qd4)?;
        q = std::array::from_fn(|i| {
            q[i] + dt / 6.0 * (qd[i] + 2.0 * qd2[i] + 2.0 * qd3[i] + qd4[i])
        });
        qd =
            std::array::from_fn(|i| qd[i] + dt / 6.0 * (a1[i] + 2.0 * a2[i] + 2.0 * a3[i] + a4[i]));
        work += dt / 6.0 * (p1 + 2.0 * p2 + 2.0 * p3 + p4);
    }
    let (e0, e1) = (energy(robot, &q0, &qd0), energy(robot, &q, &qd));
    let kinetic = |q: &[f64; DOF], qd: &[f64; DOF]| {
        0.5 * (0..DOF)
            .map(|i| qd[i] * mat_vec(&robot.mass_matrix(q), qd)[i])
            .sum::<f64>()
    };
    let scale = kinetic(&q0, &qd0) + kinetic(&q, &qd) + (e1 - e0).abs() + work.abs();
    let balance = e1 - e0 - work;
    prop_assert!(
        balance.abs() <= DYN_ENERGY_REL * scale,
        "energy balance {:e} of scale {:e}",
        balance,
        scale
    );
    Ok(())
}

macro_rules! robot_properties {
    ($name:ident, $file:literal, $dof:literal) => {
        mod $name {
            use super::*;

            proptest! {
                #![proptest_config(config(64))]
                #[test]
                fn identities(u in proptest::collection::vec(0.0f64..1.0, 3 * $dof)) {
                    check_identities(&robot::<$dof>($file), &u)?;
                }

                #[test]
                fn torque_coefficients_reproduce_rnea(u in proptest::collection::vec(0.0f64..1.0, 3 * $dof + 2)) {
                    check_torque_coefficients(&robot::<$dof>($file), &u)?;
                }
            }

            proptest! {
                #![proptest_config(config(4))]
                #[test]
                fn energy_balance(u in proptest::collection::vec(0.0f64..1.0, 3 * $dof)) {
                    check_energy(&robot::<$dof>($file), &u)?;
                }
            }
        }
    };
}

robot_properties!(denso_vs060, "denso_vs060.urdf", 6);
robot_properties!(ur5e, "ur5e.urdf", 6);
robot_properties!(panda, "panda.urdf", 7);
