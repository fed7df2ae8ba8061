//! The joint limits a robot plan obeys: the robot's own (the URDF's velocity and effort limits,
//! which the command line may replace or scale), joint accelerations when asked for, and the
//! check that the path stays inside the URDF's position limits for every s (the path is
//! refused otherwise: those limits are hard).

use anyhow::{Result, bail, ensure};
use toptrack_core::dynamics::JointLimits as UrdfLimits;
use toptrack_core::topp::{JointBounds, JointConstraints};

use crate::problem::HostPath;

/// The velocity limit a table stores for a joint without one \[rad/s\] (the format needs
/// finite limits; no arm comes near it). Planning itself leaves such a joint unbounded.
pub const UNLIMITED_VELOCITY: f64 = 1e6;

/// What the command line says about the limits (`None`: the URDF's).
#[derive(Debug, Clone, PartialEq)]
pub struct LimitOptions {
    /// Symmetric torque limits per joint \[N·m\] (`--tau-max`).
    pub tau_max: Option<Vec<f64>>,
    /// Scale of every torque limit (`--tau-scale`).
    pub tau_scale: f64,
    /// Symmetric velocity limits per joint \[rad/s\] (`--v-max`).
    pub v_max: Option<Vec<f64>>,
    /// Scale of every velocity limit (`--vmax-scale`).
    pub vmax_scale: f64,
    /// Symmetric acceleration limits per joint \[rad/s²\] (`--a-max`): adds acceleration rows.
    pub a_max: Option<Vec<f64>>,
    /// No velocity limits at all (the thesis scenario).
    pub no_velocity_limits: bool,
}

impl Default for LimitOptions {
    /// The URDF's limits as they are.
    fn default() -> Self {
        LimitOptions {
            tau_max: None,
            tau_scale: 1.0,
            v_max: None,
            vmax_scale: 1.0,
            a_max: None,
            no_velocity_limits: false,
        }
    }
}

/// Check a per-joint list from the command line: one finite value > 0 per joint.
pub fn joint_values(v: &[f64], dof: usize, flag: &str) -> Result<()> {
    ensure!(
        v.len() == dof,
        "--{flag}: {} values given, the robot has {dof} joints (give one per joint, comma \
         separated)",
        v.len()
    );
    for (j, x) in v.iter().enumerate() {
        ensure!(
            x.is_finite() && *x > 0.0,
            "--{flag}: the value of joint {j} is {x}; every value must be finite and > 0"
        );
    }
    Ok(())
}

/// The constraints of a robot plan: torque limits (the URDF's `effort` unless `--tau-max`,
/// times `--tau-scale`), velocity limits (the URDF's unless `--v-max`, times `--vmax-scale`;
/// none where the URDF gives none or at least [`UNLIMITED_VELOCITY`], or with
/// `no_velocity_limits`) and acceleration
/// limits with `--a-max`. `D` is the robot's joint count.
pub fn robot_constraints<const D: usize>(
    urdf: &[UrdfLimits; D],
    opts: &LimitOptions,
) -> Result<JointConstraints<D>> {
    ensure!(
        opts.tau_scale.is_finite() && opts.tau_scale > 0.0,
        "--tau-scale must be finite and > 0, is {}",
        opts.tau_scale
    );
    ensure!(
        opts.vmax_scale.is_finite() && opts.vmax_scale > 0.0,
        "--vmax-scale must be finite and > 0, is {}",
        opts.vmax_scale
    );
    let mut tau: [f64; D] = core::array::from_fn(|j| urdf[j].effort);
    if let Some(t) = &opts.tau_max {
        joint_values(t, D, "tau-max")?;
        tau.copy_from_slice(t);
    }
    let mut v: [f64; D] = core::array::from_fn(|j| urdf[j].velocity);
    if let Some(x) = &opts.v_max {
        joint_values(x, D, "v-max")?;
        v.copy_from_slice(x);
    }
    for j in 0..D {
        tau[j] *= opts.tau_scale;
        ensure!(
            tau[j].is_finite() && tau[j] > 0.0,
            "joint {j}: the URDF gives no finite torque (effort) limit; give --tau-max"
        );
        v[j] = if opts.no_velocity_limits || !v[j].is_finite() || v[j] >= UNLIMITED_VELOCITY {
            f64::INFINITY
        } else {
            v[j] * opts.vmax_scale
        };
        ensure!(v[j] > 0.0, "joint {j}: velocity limit must be > 0");
    }
    let acceleration = match &opts.a_max {
        Some(a) => {
            joint_values(a, D, "a-max")?;
            let mut arr = [0.0; D];
            arr.copy_from_slice(a);
            Some(JointBounds::symmetric(arr))
        }
        None => None,
    };
    Ok(JointConstraints {
        velocity: JointBounds::symmetric(v),
        acceleration,
        torque: Some(JointBounds::symmetric(tau)),
    })
}

/// Refuse a path that leaves a joint's URDF position limits anywhere in `[s_0, s_end]`
/// ([`toptrack_core::path::PiecewiseCubic::joint_range`]: exact, not only at the waypoints).
/// The message names the joint, s and the value.
pub fn check_position_limits<const D: usize>(
    path: &HostPath<D>,
    urdf: &[UrdfLimits],
    joint_names: &[String],
    robot_label: &str,
) -> Result<()> {
    for (j, lim) in urdf.iter().enumerate().take(D) {
        let Some(r) = path.joint_range(j) else {
            continue;
        };
        let name = joint_names
            .get(j)
            .map_or_else(|| format!("joint {j}"), |n| format!("joint {j} ({n})"));
        // Rounding of the spline through a waypoint placed exactly on a limit.
        let slack = 1e-12 * (1.0 + lim.lower.abs().max(lim.upper.abs()));
        if lim.lower.is_finite() && r.min < lim.lower - slack {
            bail!(
                "the path leaves the position limits of {name} of robot {robot_label}: it \
                 reaches {:.6} rad at s = {:.6}, below the URDF's lower limit {:.6} rad. Move \
                 the waypoints (or the spline's overshoot between them) inside [{:.6}, {:.6}]",
                r.min,
                r.s_min,
                lim.lower,
                lim.lower,
                lim.upper
            );
        }
        if lim.upper.is_finite() && r.max > lim.upper + slack {
            bail!(
                "the path leaves the position limits of {name} of robot {robot_label}: it \
                 reaches {:.6} rad at s = {:.6}, above the URDF's upper limit {:.6} rad. Move \
                 the waypoints (or the spline's overshoot between them) inside [{:.6}, {:.6}]",
                r.max,
                r.s_max,
                lim.upper,
                lim.lower,
                lim.upper
            );
        }
    }
    Ok(())
}
