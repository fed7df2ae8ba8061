//! The simulated robot's plant: the rigid-body forward dynamics `q̈ = M⁻¹(τ − C q̇ − g)` (core
//! `Robot::forward_dynamics`, thesis §6.4's plant) integrated by classical RK4 under a
//! zero-order-hold torque. One definition for `toptrack simulate`, `toptrack sim-robot` (over
//! iceoryx2 and CAN) and the HIL guest.

use anyhow::Result;
use toptrack_core::dynamics::Robot;
use toptrack_core::tracking::JointState;

/// The plant: a robot integrated by RK4 with a zero-order-hold torque.
#[derive(Debug, Clone)]
pub struct Plant<const D: usize> {
    robot: Robot<D>,
    /// Joint positions.
    pub q: [f64; D],
    /// Joint velocities.
    pub qd: [f64; D],
}

impl<const D: usize> Plant<D> {
    /// A plant at `(q, q̇)`.
    pub fn new(robot: Robot<D>, q: [f64; D], qd: [f64; D]) -> Self {
        Plant { robot, q, qd }
    }

    /// Advance by `dt` under constant `tau` with `substeps` RK4 steps.
    ///
    /// # Errors
    /// The forward dynamics failed (a singular mass matrix, non-finite state).
    pub fn step(&mut self, tau: &[f64; D], dt: f64, substeps: usize) -> Result<()> {
        let h = dt / substeps.max(1) as f64;
        for _ in 0..substeps.max(1) {
            let f = |q: &[f64; D], qd: &[f64; D]| self.robot.forward_dynamics(q, qd, tau);
            let add = |a: &[f64; D], b: &[f64; D], k: f64| -> [f64; D] {
                std::array::from_fn(|i| a[i] + k * b[i])
            };
            let (q, qd) = (self.q, self.qd);
            let a1 = f(&q, &qd)?;
            let v1 = qd;
            let (q2, qd2) = (add(&q, &v1, h / 2.0), add(&qd, &a1, h / 2.0));
            let a2 = f(&q2, &qd2)?;
            let v2 = qd2;
            let (q3, qd3) = (add(&q, &v2, h / 2.0), add(&qd, &a2, h / 2.0));
            let a3 = f(&q3, &qd3)?;
            let v3 = qd3;
            let (q4, qd4) = (add(&q, &v3, h), add(&qd, &a3, h));
            let a4 = f(&q4, &qd4)?;
            let v4 = qd4;
            for i in 0..D {
                self.q[i] = q[i] + h / 6.0 * (v1[i] + 2.0 * v2[i] + 2.0 * v3[i] + v4[i]);
                self.qd[i] = qd[i] + h / 6.0 * (a1[i] + 2.0 * a2[i] + 2.0 * a3[i] + a4[i]);
            }
        }
        Ok(())
    }

    /// The measurement.
    pub fn state(&self) -> JointState<D> {
        JointState {
            q: self.q,
            qd: self.qd,
        }
    }
}
