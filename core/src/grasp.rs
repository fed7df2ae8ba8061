//! The suction-cup grasp constraint on a robot model (thesis Ch. 4, Eq. 4.6–4.10): the wrench
//! the cup must exert on the object it holds, and the polytope of wrenches it can exert.
//!
//! The object's body frame {b} sits at its centre of mass, fixed to the cup's link with the
//! link's axes; the cup frame {c} shares those axes, at `com_in_cup` from {b} the other way.
//! The object's Newton–Euler equations in {b} (thesis Eq. 4.9) give the wrench the cup must
//! exert, `w_b = (I α + ω × I ω, m (a − g))`, moved to {c}: `w_c = (τ_b + p_cb × f_b, f_b)`.
//! The grasp holds while `n_k · w_c ≤ g_k` for every facet `(n_k, g_k)` of the wrench polytope
//! in {c} (Eq. 4.10; built on the host from the cup's contact model, Eq. 4.5).
//!
//! The wrench is affine in the joint acceleration `q̈` (the classical acceleration is, and the
//! gyroscopic term depends on `q, q̇` alone). Along a path it is `A u + B x + C` in `u = s̈`,
//! `x = ṡ²` ([`GraspConstraint::path_coefficients`], the rows of the planner); under the
//! computed-torque controller `q̈ = dq_du · u + acc`, so it is affine in `u` at each tick and
//! every facet bounds `u` from one side ([`GraspConstraint::u_interval`], the TOPT law's grasp
//! interval, like its torque interval).

use crate::dynamics::{DynamicsError, FrameRef, Inertia, Mat3, Robot, Vec3};
use crate::path::PathPoint;
use crate::tracking::E_ZERO;

/// A wrench `(τ, f)`: moment \[N·m\] then force \[N\].
pub type Wrench = [f64; 6];

/// One facet of the wrench polytope: `normal · w ≤ offset` (w in {c}).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WrenchFacet {
    /// Coefficients of `(τ, f)`.
    pub normal: Wrench,
    /// Offset.
    pub offset: f64,
}

impl WrenchFacet {
    /// `normal · w`.
    #[inline]
    pub fn dot(&self, w: &Wrench) -> f64 {
        let n = &self.normal;
        // Two partial sums: the three of moments and of forces vectorize.
        (n[0] * w[0] + n[1] * w[1] + n[2] * w[2]) + (n[3] * w[3] + n[4] * w[4] + n[5] * w[5])
    }

    /// `normal · w − offset` (> 0 outside).
    #[inline]
    pub fn value(&self, w: &Wrench) -> f64 {
        self.dot(w) - self.offset
    }
}

/// The held object: mass, centre of mass in the cup frame, rotational inertia.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HeldObject {
    /// Mass \[kg\].
    pub mass: f64,
    /// {b}'s origin, the centre of mass, in {c} \[m\].
    pub com_in_cup: [f64; 3],
    /// Rotational inertia about the centre of mass in {b}'s axes \[kg·m²\], row-major.
    pub inertia: [[f64; 3]; 3],
}

/// `a × b`.
#[inline]
pub fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

impl HeldObject {
    /// `I v`.
    #[inline]
    pub fn inertia_times(&self, v: [f64; 3]) -> [f64; 3] {
        core::array::from_fn(|r| {
            self.inertia[r][0] * v[0] + self.inertia[r][1] * v[1] + self.inertia[r][2] * v[2]
        })
    }

    /// A wrench `(τ, f)` at the centre of mass ({b}) moved to the cup frame {c}
    /// (`τ_c = τ_b + p_cb × f_b`, same axes).
    #[inline]
    pub fn to_cup(&self, moment: [f64; 3], force: [f64; 3]) -> Wrench {
        let shift = cross(self.com_in_cup, force);
        [
            moment[0] + shift[0],
            moment[1] + shift[1],
            moment[2] + shift[2],
            force[0],
            force[1],
            force[2],
        ]
    }

    /// The object's spatial inertia in the coordinates of the link it is held by, its centre
    /// of mass at `com_in_link` there (the origin of {b}; axes the link's).
    pub fn inertia_in_link(&self, com_in_link: Vec3) -> Inertia {
        Inertia::from_com(self.mass, com_in_link, Mat3(self.inertia))
    }

    /// `robot` holding the object with its frame {b} at `frame`: its inertia added to the
    /// cup's link, the model the torque rows, the tracking law and the model hash use (for a
    /// table with a grasp, the model the planner hashed).
    ///
    /// # Errors
    /// As [`Robot::with_link_inertia`].
    pub fn robot_holding<const DOF: usize>(
        &self,
        robot: &Robot<DOF>,
        frame: FrameRef,
    ) -> Result<Robot<DOF>, DynamicsError> {
        robot.with_link_inertia(frame.link, self.inertia_in_link(frame.offset))
    }

    /// The wrench the cup must exert on the object, in {c}, for its motion: angular
    /// velocity `omega` and acceleration `alpha` (rad/s, rad/s²), the classical acceleration of
    /// its centre of mass `accel` and gravity `gravity` (m/s²), all in {b}'s axes (thesis
    /// Eq. 4.9, module docs).
    #[inline]
    pub fn required_wrench(
        &self,
        omega: [f64; 3],
        alpha: [f64; 3],
        accel: [f64; 3],
        gravity: [f64; 3],
    ) -> Wrench {
        let i_alpha = self.inertia_times(alpha);
        let gyro = cross(omega, self.inertia_times(omega));
        let moment = core::array::from_fn(|k| i_alpha[k] + gyro[k]);
        let force = core::array::from_fn(|k| self.mass * (accel[k] - gravity[k]));
        self.to_cup(moment, force)
    }
}

/// A commanded motion at one tick: the measured `(q, q̇)` and the commanded joint acceleration
/// `q̈ = dq_du · u + acc`, affine in the path acceleration `u` (computed torque,
/// [`crate::tracking::ComputedTorque`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CommandedMotion<const DOF: usize> {
    /// Measured joint positions.
    pub q: [f64; DOF],
    /// Measured joint velocities.
    pub qd: [f64; DOF],
    /// `∂q̈/∂u`.
    pub dq_du: [f64; DOF],
    /// `q̈` at `u = 0`.
    pub acc: [f64; DOF],
}

/// A grasp on a robot: the object's frame {b} on the cup's link, the object, gravity and the
/// wrench polytope's facets (module docs).
#[derive(Debug, Clone, Copy)]
pub struct GraspConstraint<'a> {
    /// {b}: on the cup's link, at the object's centre of mass, the link's axes.
    pub frame: FrameRef,
    /// The object.
    pub object: &'a HeldObject,
    /// The robot's gravity vector in the base frame \[m/s²\].
    pub gravity: [f64; 3],
    /// The polytope's facets in {c}.
    pub facets: &'a [WrenchFacet],
}

impl GraspConstraint<'_> {
    /// `robot` holding the object ([`HeldObject::robot_holding`] at this grasp's frame).
    ///
    /// # Errors
    /// As [`Robot::with_link_inertia`].
    pub fn robot_holding<const DOF: usize>(
        &self,
        robot: &Robot<DOF>,
    ) -> Result<Robot<DOF>, DynamicsError> {
        self.object.robot_holding(robot, self.frame)
    }

    /// The wrench the cup must exert at the joint state `(q, q̇, q̈)`, in {c}.
    ///
    /// # Errors
    /// As [`Robot::frame_motion`] (a frame off the chain).
    pub fn wrench<const DOF: usize>(
        &self,
        robot: &Robot<DOF>,
        q: &[f64; DOF],
        qd: &[f64; DOF],
        qdd: &[f64; DOF],
    ) -> Result<Wrench, DynamicsError> {
        let m = robot.frame_motion(self.frame, q, qd, qdd)?;
        let g_b = m.rotation.tr_mul_vec(Vec3(self.gravity));
        Ok(self.object.required_wrench(
            m.velocity.ang.0,
            m.acceleration.ang.0,
            m.acceleration.lin.0,
            g_b.0,
        ))
    }

    /// The largest facet ratio of the wrench `w` ([`crate::topp::general::ratio`]: value over
    /// a positive offset): > 1 where the object slips, twists or falls.
    pub fn ratio(&self, w: &Wrench) -> f64 {
        self.facets
            .iter()
            .map(|f| crate::topp::general::ratio(f.dot(w), f.offset))
            .fold(0.0, f64::max)
    }

    /// The wrench in {c} as `(A, B, C)`: `w_c = A u + B x + C` along a path at the path point
    /// `pt` (module docs; one recursion, [`Robot::frame_motion`] at `(p, p', p'')`).
    ///
    /// # Errors
    /// As [`Robot::frame_motion`].
    pub fn path_coefficients<const DOF: usize>(
        &self,
        robot: &Robot<DOF>,
        pt: &PathPoint<DOF>,
    ) -> Result<[Wrench; 3], DynamicsError> {
        let m = robot.frame_motion(self.frame, &pt.q, &pt.dq, &pt.ddq)?;
        let o = self.object;
        let (w1, v1) = (m.velocity.ang.0, m.velocity.lin);
        let (ax, lx) = (m.acceleration.ang.0, m.acceleration.lin);
        let gyro = cross(w1, o.inertia_times(w1));
        let i_ax = o.inertia_times(ax);
        let g_b = m.rotation.tr_mul_vec(Vec3(self.gravity));
        let a = o.to_cup(o.inertia_times(w1), (v1 * o.mass).0);
        let b = o.to_cup(core::array::from_fn(|k| i_ax[k] + gyro[k]), (lx * o.mass).0);
        let c = o.to_cup([0.0; 3], (g_b * -o.mass).0);
        Ok([a, b, c])
    }

    /// The wrench as `(w₀, w₁)` with `w(u) = w₀ + u w₁` under the commanded motion `m`: `w₀`
    /// the wrench at `q̈ = acc`, `w₁` that of `q̈ = acc + dq_du` minus `w₀` (the wrench is
    /// exactly affine in `q̈`); `None` for a frame off the chain.
    fn affine_wrench<const DOF: usize>(
        &self,
        robot: &Robot<DOF>,
        m: &CommandedMotion<DOF>,
    ) -> Option<(Wrench, Wrench)> {
        let unit: [f64; DOF] = core::array::from_fn(|j| m.acc[j] + m.dq_du[j]);
        let w0 = self.wrench(robot, &m.q, &m.qd, &m.acc).ok()?;
        let w_unit = self.wrench(robot, &m.q, &m.qd, &unit).ok()?;
        Some((w0, core::array::from_fn(|k| w_unit[k] - w0[k])))
    }

    /// The path accelerations `u` that keep the grasp under the commanded motion `m`:
    /// `(lo, hi)`, empty (`lo > hi`) when no `u` does. With `w(u) = w₀ + u w₁` each facet with
    /// `|n · w₁| > E_ZERO` bounds `u` on one side, the others must hold at `w₀`. A frame off
    /// the chain gives the empty interval.
    pub fn u_interval<const DOF: usize>(
        &self,
        robot: &Robot<DOF>,
        m: &CommandedMotion<DOF>,
    ) -> (f64, f64) {
        const EMPTY: (f64, f64) = (f64::INFINITY, f64::NEG_INFINITY);
        let Some((w0, w1)) = self.affine_wrench(robot, m) else {
            return EMPTY;
        };
        let (mut lo, mut hi) = (f64::NEG_INFINITY, f64::INFINITY);
        for f in self.facets {
            let (slope, value) = (f.dot(&w1), f.dot(&w0));
            let room = f.offset - value;
            if slope > E_ZERO {
                hi = hi.min(room / slope);
            } else if slope < -E_ZERO {
                lo = lo.max(room / slope);
            } else if room < 0.0 || room.is_nan() {
                return EMPTY;
            }
        }
        if lo.is_nan() || hi.is_nan() {
            return EMPTY;
        }
        (lo, hi)
    }

    /// Where no `u` keeps the grasp ([`Self::u_interval`] empty): the `u ∈ [lo, hi]` (finite,
    /// `lo ≤ hi`) that minimises the worst facet violation `max_k (n_k · w(u) − g_k)`, a convex
    /// piecewise-linear function of `u`, by golden-section search to `1e-9 (1 + |u|)` (at most
    /// [`LEAST_VIOLATION_ITERS`] steps of one pass over the facets each; no allocation). The
    /// TOPT law's choice when the object cannot be held at the measured state: the least slip.
    pub fn least_violation<const DOF: usize>(
        &self,
        robot: &Robot<DOF>,
        m: &CommandedMotion<DOF>,
        lo: f64,
        hi: f64,
    ) -> f64 {
        let Some((w0, w1)) = self.affine_wrench(robot, m) else {
            return lo;
        };
        let violation = |u: f64| {
            self.facets
                .iter()
                .map(|f| f.dot(&w1) * u + f.dot(&w0) - f.offset)
                .fold(f64::NEG_INFINITY, f64::max)
        };
        const INV_PHI: f64 = 0.618_033_988_749_894_9;
        let (mut a, mut b) = (lo, hi);
        let mut c = b - INV_PHI * (b - a);
        let mut d = a + INV_PHI * (b - a);
        let (mut vc, mut vd) = (violation(c), violation(d));
        for _ in 0..LEAST_VIOLATION_ITERS {
            if b - a <= 1e-9 * (1.0 + libm::fabs(a).max(libm::fabs(b))) {
                break;
            }
            if vc <= vd {
                (b, d, vd) = (d, c, vc);
                c = b - INV_PHI * (b - a);
                vc = violation(c);
            } else {
                (a, c, vc) = (c, d, vd);
                d = a + INV_PHI * (b - a);
                vd = violation(d);
            }
        }
        0.5 * (a + b)
    }
}

/// Golden-section steps of [`GraspConstraint::least_violation`]: 0.618⁹⁰ ≈ 1.6e-19 of the
/// range, so `1e-9 (1 + |u|)` is met from any range below 1e9.
pub const LEAST_VIOLATION_ITERS: usize = 90;

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::panic)]
mod tests {
    use super::*;
    use crate::dynamics::{JointKind, JointLimits, Segment, Transform};

    /// A two-link planar arm with a box-shaped object at 0.1 m past the last joint, and a
    /// polytope of the 12 faces `±w_k ≤ limit_k`.
    fn arm() -> (Robot<2>, HeldObject, [WrenchFacet; 12]) {
        let link = |len: f64| Segment {
            kind: JointKind::Revolute,
            origin: Transform::from_origin([len, 0.0, 0.0], [0.1, 0.0, 0.0]),
            axis: Vec3([0.0, 0.0, 1.0]),
            inertia: Inertia::from_com(2.0, Vec3([0.2, 0.0, 0.0]), Mat3::diagonal(0.02)),
            limits: JointLimits::UNLIMITED,
        };
        let robot = Robot::new([link(0.0), link(0.4)], [0.0, -9.81, 0.0]).unwrap();
        let object = HeldObject {
            mass: 0.5,
            com_in_cup: [0.0, 0.0, 0.02],
            inertia: [[1e-3, 0.0, 0.0], [0.0, 2e-3, 0.0], [0.0, 0.0, 3e-3]],
        };
        let limit = [0.5, 0.5, 0.3, 8.0, 8.0, 12.0];
        let facets = core::array::from_fn(|i| {
            let mut normal = [0.0; 6];
            normal[i / 2] = if i % 2 == 0 { 1.0 } else { -1.0 };
            WrenchFacet {
                normal,
                offset: limit[i / 2],
            }
        });
        (robot, object, facets)
    }

    /// The grasp of [`arm`]'s object, {b} 0.1 m along the last link and 0.02 m up.
    fn on_arm<'a>(
        robot: &Robot<2>,
        object: &'a HeldObject,
        facets: &'a [WrenchFacet],
    ) -> GraspConstraint<'a> {
        GraspConstraint {
            frame: FrameRef {
                link: 1,
                offset: Vec3([0.1, 0.0, 0.02]),
            },
            object,
            gravity: robot.gravity_vector(),
            facets,
        }
    }

    /// A measured state and a commanded `q̈ = dq_du u + acc`.
    const STATE: CommandedMotion<2> = CommandedMotion {
        q: [0.3, -0.7],
        qd: [1.1, -0.4],
        dq_du: [0.8, -1.3],
        acc: [0.5, 2.0],
    };

    /// The interval of `u` is exactly where the wrench of `q̈ = dq_du u + acc` meets every
    /// facet: inside at its ends (to rounding), outside just beyond them.
    #[test]
    fn the_u_interval_is_where_every_facet_holds() {
        let (robot, object, facets) = arm();
        let grasp = on_arm(&robot, &object, &facets);
        let CommandedMotion { q, qd, dq_du, acc } = STATE;
        let (lo, hi) = grasp.u_interval(&robot, &STATE);
        assert!(lo.is_finite() && hi.is_finite() && lo < hi, "({lo}, {hi})");
        let ratio_at = |u: f64| {
            let qdd = core::array::from_fn(|j| dq_du[j] * u + acc[j]);
            grasp.ratio(&grasp.wrench(&robot, &q, &qd, &qdd).unwrap())
        };
        let width = hi - lo;
        for u in [lo, hi, 0.5 * (lo + hi)] {
            assert!(ratio_at(u) <= 1.0 + 1e-12, "u = {u}: {}", ratio_at(u));
        }
        assert!((ratio_at(lo) - 1.0).abs() < 1e-12 && (ratio_at(hi) - 1.0).abs() < 1e-12);
        assert!(ratio_at(lo - 1e-6 * width) > 1.0 && ratio_at(hi + 1e-6 * width) > 1.0);
        // Facets no wrench meets together (τ_z ≤ −1000 and τ_z ≥ 1000) empty it.
        let mut tight = facets;
        tight[4].offset = -1e3;
        tight[5].offset = -1e3;
        let none = GraspConstraint {
            facets: &tight,
            ..grasp
        };
        let (lo, hi) = none.u_interval(&robot, &STATE);
        assert!(lo > hi, "({lo}, {hi})");
    }

    /// Where no `u` keeps the grasp, the least-violation `u` is the minimiser of the worst
    /// facet violation, against a brute-force scan of the range.
    #[test]
    fn the_least_violation_u_minimises_the_worst_facet_violation() {
        let (robot, object, mut facets) = arm();
        // τ_z ≤ −0.05 and τ_z ≥ 0.05: no wrench meets both.
        facets[4].offset = -0.05;
        facets[5].offset = -0.05;
        let grasp = on_arm(&robot, &object, &facets);
        let CommandedMotion { q, qd, dq_du, acc } = STATE;
        let (lo, hi) = grasp.u_interval(&robot, &STATE);
        assert!(lo > hi, "({lo}, {hi})");
        let worst = |u: f64| {
            let qdd = core::array::from_fn(|j| dq_du[j] * u + acc[j]);
            let w = grasp.wrench(&robot, &q, &qd, &qdd).unwrap();
            facets
                .iter()
                .map(|f| f.value(&w))
                .fold(f64::NEG_INFINITY, f64::max)
        };
        for (a, b) in [(-50.0, 50.0), (-3.0, -1.0), (2.0, 40.0)] {
            let u = grasp.least_violation(&robot, &STATE, a, b);
            assert!((a..=b).contains(&u), "{u} outside [{a}, {b}]");
            let best = (0..=20_000)
                .map(|i| worst(a + (b - a) * i as f64 / 20_000.0))
                .fold(f64::INFINITY, f64::min);
            assert!(
                worst(u) <= best + 1e-9,
                "[{a}, {b}]: {} at {u}, scan {best}",
                worst(u)
            );
        }
    }

    /// Along a path the coefficients give the wrench of `(p, p' ṡ, p' s̈ + p'' ṡ²)`.
    #[test]
    fn path_coefficients_give_the_wrench_along_the_path() {
        let (robot, object, facets) = arm();
        let grasp = on_arm(&robot, &object, &facets);
        let pt = PathPoint {
            q: [0.2, 0.9],
            dq: [1.0, -0.6],
            ddq: [0.3, 0.7],
        };
        let [a, b, c] = grasp.path_coefficients(&robot, &pt).unwrap();
        let (u, sd) = (1.7, 0.8);
        let x = sd * sd;
        let qd = core::array::from_fn(|j| pt.dq[j] * sd);
        let qdd = core::array::from_fn(|j| pt.dq[j] * u + pt.ddq[j] * x);
        let w = grasp.wrench(&robot, &pt.q, &qd, &qdd).unwrap();
        for k in 0..6 {
            let affine = a[k] * u + b[k] * x + c[k];
            assert!(
                (affine - w[k]).abs() <= 1e-12 * (1.0 + w[k].abs()),
                "{k}: {affine} vs {}",
                w[k]
            );
        }
    }
}
