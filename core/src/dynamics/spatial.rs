//! Featherstone spatial algebra on fixed-size types (RBDA 2008, Ch. 2).
//!
//! Spatial vectors are stored angular part first, as in RBDA: a motion vector is `(ω, v)`, a
//! force vector is `(n, f)`. Plücker transforms and rigid-body inertias use the compact
//! representations of RBDA Table 2.8 (`X = (E, r)`, `I = (m, h, Ī)`) rather than 6×6 matrices:
//! the same operations cost a fraction of the flops.

use core::ops::{Add, AddAssign, Mul, Neg, Sub};

/// A 3-vector.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Vec3(pub [f64; 3]);

impl Vec3 {
    /// The zero vector.
    pub const ZERO: Self = Vec3([0.0; 3]);

    /// Dot product.
    #[inline]
    pub fn dot(self, o: Self) -> f64 {
        self.0[0] * o.0[0] + self.0[1] * o.0[1] + self.0[2] * o.0[2]
    }

    /// Cross product `self × o`.
    #[inline]
    pub fn cross(self, o: Self) -> Self {
        let [a0, a1, a2] = self.0;
        let [b0, b1, b2] = o.0;
        Vec3([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])
    }

    /// Euclidean norm.
    #[inline]
    pub fn norm(self) -> f64 {
        libm::sqrt(self.dot(self))
    }

    /// `true` when every component is finite.
    pub fn is_finite(self) -> bool {
        self.0.iter().all(|v| v.is_finite())
    }
}

impl Add for Vec3 {
    type Output = Self;
    #[inline]
    fn add(self, o: Self) -> Self {
        Vec3([self.0[0] + o.0[0], self.0[1] + o.0[1], self.0[2] + o.0[2]])
    }
}

impl AddAssign for Vec3 {
    #[inline]
    fn add_assign(&mut self, o: Self) {
        *self = *self + o;
    }
}

impl Sub for Vec3 {
    type Output = Self;
    #[inline]
    fn sub(self, o: Self) -> Self {
        Vec3([self.0[0] - o.0[0], self.0[1] - o.0[1], self.0[2] - o.0[2]])
    }
}

impl Neg for Vec3 {
    type Output = Self;
    #[inline]
    fn neg(self) -> Self {
        Vec3([-self.0[0], -self.0[1], -self.0[2]])
    }
}

impl Mul<f64> for Vec3 {
    type Output = Self;
    #[inline]
    fn mul(self, k: f64) -> Self {
        Vec3([self.0[0] * k, self.0[1] * k, self.0[2] * k])
    }
}

/// A 3×3 matrix, row-major: `self.0[row][col]`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Mat3(pub [[f64; 3]; 3]);

impl Mat3 {
    /// The identity.
    pub const IDENTITY: Self = Mat3([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]);
    /// The zero matrix.
    pub const ZERO: Self = Mat3([[0.0; 3]; 3]);

    /// The rotation of URDF roll-pitch-yaw angles, `R = Rz(yaw) Ry(pitch) Rx(roll)` (fixed axes
    /// x, y, z in that order). Its columns are the rotated frame's axes in the original frame.
    pub fn from_rpy(rpy: [f64; 3]) -> Self {
        let (sr, cr) = libm::sincos(rpy[0]);
        let (sp, cp) = libm::sincos(rpy[1]);
        let (sy, cy) = libm::sincos(rpy[2]);
        Mat3([
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ])
    }

    /// The rotation by `angle` about the unit vector `axis` (Rodrigues' formula,
    /// `R = I + sin θ [a]× + (1 − cos θ) [a]×²`).
    #[inline]
    pub fn from_axis_angle(axis: Vec3, angle: f64) -> Self {
        let (s, c) = libm::sincos(angle);
        let t = 1.0 - c;
        let [x, y, z] = axis.0;
        Mat3([
            [t * x * x + c, t * x * y - s * z, t * x * z + s * y],
            [t * x * y + s * z, t * y * y + c, t * y * z - s * x],
            [t * x * z - s * y, t * y * z + s * x, t * z * z + c],
        ])
    }

    /// The cross-product matrix `[v]×`, with `[v]× w = v × w`.
    #[inline]
    pub fn skew(v: Vec3) -> Self {
        let [x, y, z] = v.0;
        Mat3([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    }

    /// The outer product `a bᵀ`.
    #[inline]
    pub fn outer(a: Vec3, b: Vec3) -> Self {
        let mut m = [[0.0; 3]; 3];
        for (row, ai) in m.iter_mut().zip(a.0) {
            for (e, bj) in row.iter_mut().zip(b.0) {
                *e = ai * bj;
            }
        }
        Mat3(m)
    }

    /// `k I`.
    #[inline]
    pub fn diagonal(k: f64) -> Self {
        Mat3([[k, 0.0, 0.0], [0.0, k, 0.0], [0.0, 0.0, k]])
    }

    /// The transpose.
    #[inline]
    pub fn transpose(&self) -> Self {
        let m = &self.0;
        Mat3([
            [m[0][0], m[1][0], m[2][0]],
            [m[0][1], m[1][1], m[2][1]],
            [m[0][2], m[1][2], m[2][2]],
        ])
    }

    /// `self · v`.
    #[inline]
    pub fn mul_vec(&self, v: Vec3) -> Vec3 {
        let m = &self.0;
        Vec3([
            m[0][0] * v.0[0] + m[0][1] * v.0[1] + m[0][2] * v.0[2],
            m[1][0] * v.0[0] + m[1][1] * v.0[1] + m[1][2] * v.0[2],
            m[2][0] * v.0[0] + m[2][1] * v.0[1] + m[2][2] * v.0[2],
        ])
    }

    /// `selfᵀ · v`.
    #[inline]
    pub fn tr_mul_vec(&self, v: Vec3) -> Vec3 {
        let m = &self.0;
        Vec3([
            m[0][0] * v.0[0] + m[1][0] * v.0[1] + m[2][0] * v.0[2],
            m[0][1] * v.0[0] + m[1][1] * v.0[1] + m[2][1] * v.0[2],
            m[0][2] * v.0[0] + m[1][2] * v.0[1] + m[2][2] * v.0[2],
        ])
    }

    /// `self · o`.
    #[inline]
    pub fn mul_mat(&self, o: &Self) -> Self {
        let mut m = [[0.0; 3]; 3];
        for (i, row) in m.iter_mut().enumerate() {
            for (j, e) in row.iter_mut().enumerate() {
                *e = self.0[i][0] * o.0[0][j] + self.0[i][1] * o.0[1][j] + self.0[i][2] * o.0[2][j];
            }
        }
        Mat3(m)
    }

    /// `selfᵀ · o`.
    #[inline]
    pub fn tr_mul_mat(&self, o: &Self) -> Self {
        let mut m = [[0.0; 3]; 3];
        for (i, row) in m.iter_mut().enumerate() {
            for (j, e) in row.iter_mut().enumerate() {
                *e = self.0[0][i] * o.0[0][j] + self.0[1][i] * o.0[1][j] + self.0[2][i] * o.0[2][j];
            }
        }
        Mat3(m)
    }

    /// `true` when every entry is finite.
    pub fn is_finite(&self) -> bool {
        self.0.iter().flatten().all(|v| v.is_finite())
    }
}

impl Add for Mat3 {
    type Output = Self;
    #[inline]
    fn add(self, o: Self) -> Self {
        let mut m = self.0;
        for (row, orow) in m.iter_mut().zip(o.0) {
            for (e, oe) in row.iter_mut().zip(orow) {
                *e += oe;
            }
        }
        Mat3(m)
    }
}

impl Sub for Mat3 {
    type Output = Self;
    #[inline]
    fn sub(self, o: Self) -> Self {
        let mut m = self.0;
        for (row, orow) in m.iter_mut().zip(o.0) {
            for (e, oe) in row.iter_mut().zip(orow) {
                *e -= oe;
            }
        }
        Mat3(m)
    }
}

/// A spatial motion vector `(ω, v)` (velocity or acceleration; RBDA §2.2).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Motion {
    /// Angular part ω.
    pub ang: Vec3,
    /// Linear part v (of the body point at the frame origin).
    pub lin: Vec3,
}

impl Motion {
    /// The zero motion.
    pub const ZERO: Self = Motion {
        ang: Vec3::ZERO,
        lin: Vec3::ZERO,
    };

    /// Spatial cross product for motions, `self × m` (RBDA Eq. 2.31, `crm`).
    #[inline]
    pub fn cross_motion(self, m: Motion) -> Motion {
        Motion {
            ang: self.ang.cross(m.ang),
            lin: self.ang.cross(m.lin) + self.lin.cross(m.ang),
        }
    }

    /// Spatial cross product for forces, `self ×* f` (RBDA Eq. 2.32, `crf`).
    #[inline]
    pub fn cross_force(self, f: Force) -> Force {
        Force {
            ang: self.ang.cross(f.ang) + self.lin.cross(f.lin),
            lin: self.ang.cross(f.lin),
        }
    }
}

impl Mul<f64> for Motion {
    type Output = Self;
    #[inline]
    fn mul(self, k: f64) -> Self {
        Motion {
            ang: self.ang * k,
            lin: self.lin * k,
        }
    }
}

impl Add for Motion {
    type Output = Self;
    #[inline]
    fn add(self, o: Self) -> Self {
        Motion {
            ang: self.ang + o.ang,
            lin: self.lin + o.lin,
        }
    }
}

/// A spatial force vector `(n, f)` (moment about the frame origin, force; RBDA §2.3).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Force {
    /// Moment n about the frame origin.
    pub ang: Vec3,
    /// Force f.
    pub lin: Vec3,
}

impl Force {
    /// The zero force.
    pub const ZERO: Self = Force {
        ang: Vec3::ZERO,
        lin: Vec3::ZERO,
    };
}

impl Add for Force {
    type Output = Self;
    #[inline]
    fn add(self, o: Self) -> Self {
        Force {
            ang: self.ang + o.ang,
            lin: self.lin + o.lin,
        }
    }
}

impl AddAssign for Force {
    #[inline]
    fn add_assign(&mut self, o: Self) {
        *self = *self + o;
    }
}

/// A Plücker coordinate transform `ᴮX_A = rot(E) xlt(r)` from frame A to frame B (RBDA Eq.
/// 2.24, Table 2.8): `E = ᴮR_A` maps A coordinates to B coordinates and `r` is the position of
/// B's origin in A coordinates.
///
/// A URDF `<origin xyz rpy>` of a child frame in its parent is `E = R(rpy)ᵀ`, `r = xyz`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Transform {
    /// E: rotation taking A coordinates to B coordinates.
    pub rot: Mat3,
    /// r: B's origin in A coordinates.
    pub trans: Vec3,
}

impl Transform {
    /// The identity transform.
    pub const IDENTITY: Self = Transform {
        rot: Mat3::IDENTITY,
        trans: Vec3::ZERO,
    };

    /// The transform from a parent frame to a child frame placed by a URDF `<origin>`:
    /// child axes `R(rpy)` and child origin `xyz`, both in the parent frame.
    pub fn from_origin(xyz: [f64; 3], rpy: [f64; 3]) -> Self {
        Transform {
            rot: Mat3::from_rpy(rpy).transpose(),
            trans: Vec3(xyz),
        }
    }

    /// Composition `self · inner`: apply `inner` (A → B) first, then `self` (B → C)
    /// (RBDA Table 2.8, `X₁ X₂ = (E₁E₂, r₂ + E₂ᵀ r₁)`).
    #[inline]
    pub fn compose(&self, inner: &Transform) -> Transform {
        Transform {
            rot: self.rot.mul_mat(&inner.rot),
            trans: inner.trans + inner.rot.tr_mul_vec(self.trans),
        }
    }

    /// `X m`: a motion in A coordinates to B coordinates, `(Eω, E(v − r × ω))`.
    #[inline]
    pub fn apply_motion(&self, m: Motion) -> Motion {
        Motion {
            ang: self.rot.mul_vec(m.ang),
            lin: self.rot.mul_vec(m.lin - self.trans.cross(m.ang)),
        }
    }

    /// `Xᵀ f`: a force in B coordinates to A coordinates, `(Eᵀn + r × Eᵀf, Eᵀf)` (RBDA Table
    /// 2.8, the transform of forces from child to parent in RNEA and CRBA).
    #[inline]
    pub fn tr_apply_force(&self, f: Force) -> Force {
        let lin = self.rot.tr_mul_vec(f.lin);
        Force {
            ang: self.rot.tr_mul_vec(f.ang) + self.trans.cross(lin),
            lin,
        }
    }

    /// A point given in B coordinates, in A coordinates: `Eᵀ p + r`.
    #[inline]
    pub fn point_to_parent(&self, p: Vec3) -> Vec3 {
        self.rot.tr_mul_vec(p) + self.trans
    }
}

/// A rigid-body spatial inertia about a frame origin, in the compact form of RBDA Table 2.8:
/// mass `m`, first moment `h = m c` (c: centre of mass), and rotational inertia `Ī` about the
/// frame origin, `I = [Ī  h×; h×ᵀ  m 1]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Inertia {
    /// Mass m, in kg.
    pub mass: f64,
    /// First moment of mass h = m c, in kg·m.
    pub h: Vec3,
    /// Rotational inertia Ī about the frame origin [kg·m²].
    pub ibar: Mat3,
}

impl Inertia {
    /// The inertia of nothing.
    pub const ZERO: Self = Inertia {
        mass: 0.0,
        h: Vec3::ZERO,
        ibar: Mat3::ZERO,
    };

    /// From a mass, the centre of mass `com` in the body frame and the rotational inertia
    /// `i_com` about the centre of mass in body axes (RBDA Eq. 2.63, `Ī = I_c + m c× c×ᵀ`).
    pub fn from_com(mass: f64, com: Vec3, i_com: Mat3) -> Self {
        // c× c×ᵀ = −c× c× = (c·c) 1 − c cᵀ
        let cc = Mat3::diagonal(com.dot(com)) - Mat3::outer(com, com);
        Inertia {
            mass,
            h: com * mass,
            ibar: i_com + scale(&cc, mass),
        }
    }

    /// The URDF `<inertial>` of a link: `mass`, the inertial frame `<origin xyz rpy>` in the
    /// link frame, and the inertia tensor `i_inertial` about the centre of mass in the inertial
    /// frame's axes (rotated into link axes as `R I Rᵀ`).
    pub fn from_urdf(mass: f64, xyz: [f64; 3], rpy: [f64; 3], i_inertial: Mat3) -> Self {
        let r = Mat3::from_rpy(rpy);
        let i_com = r.mul_mat(&i_inertial).mul_mat(&r.transpose());
        Inertia::from_com(mass, Vec3(xyz), i_com)
    }

    /// The centre of mass `h / m` (the origin for a massless body).
    pub fn com(&self) -> Vec3 {
        if self.mass > 0.0 {
            self.h * (1.0 / self.mass)
        } else {
            Vec3::ZERO
        }
    }

    /// The rotational inertia about the centre of mass, `I_c = Ī − m c× c×ᵀ`.
    pub fn i_com(&self) -> Mat3 {
        let c = self.com();
        let cc = Mat3::diagonal(c.dot(c)) - Mat3::outer(c, c);
        self.ibar - scale(&cc, self.mass)
    }

    /// `I m`: the momentum (a force vector) of a body moving with `m`,
    /// `(Ī ω + h × v, m v − h × ω)`.
    #[inline]
    pub fn mul_motion(&self, m: Motion) -> Force {
        Force {
            ang: self.ibar.mul_vec(m.ang) + self.h.cross(m.lin),
            lin: m.lin * self.mass - self.h.cross(m.ang),
        }
    }

    /// `Xᵀ I X`: this inertia, given in B coordinates, expressed in A coordinates for
    /// `X = ᴮX_A` (RBDA Table 2.8: `h' = Eᵀh + m r`,
    /// `Ī' = EᵀĪE − r×(Eᵀh)× − h'× r×`).
    #[inline]
    pub fn to_parent(&self, x: &Transform) -> Inertia {
        let e = &x.rot;
        let r = x.trans;
        let eth = e.tr_mul_vec(self.h);
        let h = eth + r * self.mass;
        // a× b× = b aᵀ − (a·b) 1
        let cross_terms =
            Mat3::outer(eth, r) + Mat3::outer(r, h) - Mat3::diagonal(r.dot(eth) + h.dot(r));
        Inertia {
            mass: self.mass,
            h,
            ibar: e.tr_mul_mat(&self.ibar).mul_mat(e) - cross_terms,
        }
    }
}

impl Add for Inertia {
    type Output = Self;
    #[inline]
    fn add(self, o: Self) -> Self {
        Inertia {
            mass: self.mass + o.mass,
            h: self.h + o.h,
            ibar: self.ibar + o.ibar,
        }
    }
}

impl AddAssign for Inertia {
    #[inline]
    fn add_assign(&mut self, o: Self) {
        *self = *self + o;
    }
}

#[inline]
fn scale(m: &Mat3, k: f64) -> Mat3 {
    let mut out = m.0;
    for e in out.iter_mut().flatten() {
        *e *= k;
    }
    Mat3(out)
}

#[cfg(test)]
// The 6×6 reference matrices read most plainly with index loops.
#[allow(clippy::needless_range_loop)]
mod tests {
    extern crate std;
    use super::*;

    const TOL: f64 = 1e-12;

    /// The 6×6 Plücker matrix of `X` (RBDA Eq. 2.24), for checking the compact forms.
    fn x6(x: &Transform) -> [[f64; 6]; 6] {
        let e = x.rot.0;
        let erx = x.rot.mul_mat(&Mat3::skew(x.trans)).0;
        let mut m = [[0.0; 6]; 6];
        for i in 0..3 {
            for j in 0..3 {
                m[i][j] = e[i][j];
                m[i + 3][j + 3] = e[i][j];
                m[i + 3][j] = -erx[i][j];
            }
        }
        m
    }

    fn i6(i: &Inertia) -> [[f64; 6]; 6] {
        let hx = Mat3::skew(i.h).0;
        let mut m = [[0.0; 6]; 6];
        for r in 0..3 {
            for c in 0..3 {
                m[r][c] = i.ibar.0[r][c];
                m[r][c + 3] = hx[r][c];
                m[r + 3][c] = -hx[r][c];
            }
            m[r + 3][r + 3] = i.mass;
        }
        m
    }

    fn mul6(a: &[[f64; 6]; 6], b: &[[f64; 6]; 6]) -> [[f64; 6]; 6] {
        let mut m = [[0.0; 6]; 6];
        for i in 0..6 {
            for j in 0..6 {
                m[i][j] = (0..6).map(|k| a[i][k] * b[k][j]).sum();
            }
        }
        m
    }

    fn tr6(a: &[[f64; 6]; 6]) -> [[f64; 6]; 6] {
        let mut m = [[0.0; 6]; 6];
        for i in 0..6 {
            for j in 0..6 {
                m[i][j] = a[j][i];
            }
        }
        m
    }

    fn sample_transform() -> Transform {
        Transform::from_origin([0.3, -0.2, 0.5], [0.4, -1.1, 2.3])
    }

    fn sample_inertia() -> Inertia {
        let i_c = Mat3([[0.3, 0.01, -0.02], [0.01, 0.2, 0.03], [-0.02, 0.03, 0.25]]);
        Inertia::from_urdf(2.5, [0.1, 0.05, -0.3], [0.2, 0.1, -0.4], i_c)
    }

    #[test]
    fn rpy_is_rz_ry_rx() {
        let rpy = [0.4, -1.1, 2.3];
        let rx = Mat3::from_axis_angle(Vec3([1.0, 0.0, 0.0]), rpy[0]);
        let ry = Mat3::from_axis_angle(Vec3([0.0, 1.0, 0.0]), rpy[1]);
        let rz = Mat3::from_axis_angle(Vec3([0.0, 0.0, 1.0]), rpy[2]);
        let expected = rz.mul_mat(&ry).mul_mat(&rx);
        let got = Mat3::from_rpy(rpy);
        for (a, b) in got.0.iter().flatten().zip(expected.0.iter().flatten()) {
            assert!((a - b).abs() < TOL);
        }
    }

    #[test]
    fn compact_inertia_transform_matches_6x6() {
        let x = sample_transform();
        let i = sample_inertia();
        let expected = mul6(&tr6(&x6(&x)), &mul6(&i6(&i), &x6(&x)));
        let got = i6(&i.to_parent(&x));
        for (a, b) in got.iter().flatten().zip(expected.iter().flatten()) {
            assert!((a - b).abs() < TOL, "{a} vs {b}");
        }
    }

    #[test]
    fn compact_motion_and_force_transforms_match_6x6() {
        let x = sample_transform();
        let inner = Transform::from_origin([-0.1, 0.7, 0.2], [1.0, 0.3, -0.6]);
        let v = Motion {
            ang: Vec3([0.3, -1.2, 0.8]),
            lin: Vec3([2.0, 0.1, -0.5]),
        };
        let f = Force {
            ang: Vec3([0.7, 0.2, -0.9]),
            lin: Vec3([-1.5, 0.4, 1.1]),
        };
        let m = x6(&x);
        let vv = [v.ang.0, v.lin.0].concat();
        let ff = [f.ang.0, f.lin.0].concat();
        let xv = x.apply_motion(v);
        let xtf = x.tr_apply_force(f);
        for i in 0..6 {
            let e_v: f64 = (0..6).map(|k| m[i][k] * vv[k]).sum();
            let e_f: f64 = (0..6).map(|k| m[k][i] * ff[k]).sum();
            let g_v = if i < 3 { xv.ang.0[i] } else { xv.lin.0[i - 3] };
            let g_f = if i < 3 {
                xtf.ang.0[i]
            } else {
                xtf.lin.0[i - 3]
            };
            assert!((e_v - g_v).abs() < TOL);
            assert!((e_f - g_f).abs() < TOL);
        }
        let composed = x6(&x.compose(&inner));
        let expected = mul6(&x6(&x), &x6(&inner));
        for (a, b) in composed.iter().flatten().zip(expected.iter().flatten()) {
            assert!((a - b).abs() < TOL);
        }
    }

    #[test]
    fn com_and_central_inertia_round_trip() {
        let i = sample_inertia();
        let back = Inertia::from_com(i.mass, i.com(), i.i_com());
        for (a, b) in back.ibar.0.iter().flatten().zip(i.ibar.0.iter().flatten()) {
            assert!((a - b).abs() < TOL);
        }
    }
}
