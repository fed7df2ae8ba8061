//! The perturbation bound of the robust sets from what the user knows (issue 17 item 3): an
//! admissible tracking error radius and an unknown payload at the flange, instead of a bare R.
//!
//! # What is bounded
//!
//! The TOPT law computes each joint torque as `τ_k = â_k u + b̂_k x + ĉ_k` with the
//! coefficients of thesis Eq. 6.6 taken at the *measured* state `q = p(s) + e`,
//! `q̇ = p'(s) ṡ + ė` (the sign of e does not matter: every bound below is symmetric). Their
//! differences from the nominal coefficients `a = M(p) p'`, `b = M(p) p'' + C(p, p') p'`,
//! `c = g(p)` (Eq. 6.6 with e = 0) are the perturbations `Δ_a, Δ_b, Δ_c` of Eq. 6.15:
//!
//! ```text
//! Δ_a = (M(q) − M(p)) p'
//! Δ_b = (M(q) − M(p)) p'' + C(q, p') p' − C(p, p') p'
//! Δ_c = M(q) (K_p e + K_d ė) + [C(q, q̇) q̇ − ṡ² C(q, p') p'] + g(q) − g(p)
//! ```
//!
//! and an unknown payload of up to `m` kg at the flange adds its own torque coefficients
//! `(a_pl, b_pl, c_pl)` (the inverse dynamics with the payload minus without, at `p`).
//!
//! **Inputs.** The error radius E bounds `‖e‖₂ ≤ E`. The error rate is bounded by
//! `‖ė‖₂ ≤ Ė = √(max K_p) · E`: under computed torque each joint's error obeys
//! `ë + K_d ė + K_p e = 0`, whose energy `½ ė² + ½ K_p e²` never grows, so an error that
//! starts at rest with `|e| ≤ E` keeps `|ė| ≤ √K_p E`. The path velocity is bounded by the
//! nominal controllable set, `ṡ² ≤ K_hi(s)`.
//!
//! **The bound per row.** For each torque row k, `A_k, B_k, C_k` bound `|Δ_a|, |Δ_b|, |Δ_c|`
//! over the whole path (gridpoints and stage midpoints) as the sum of the error part, the
//! payload part and a base radius `R_0` on each (triangle inequality; `--R`, the thesis's R,
//! which it tunes for initial errors that decay while the torques still have room: the ball
//! `‖Δ‖ ≤ R_0` lies in the box of half-width `R_0`). The term of Δ_c that dominates, `M(q)(K_p e + K_d ė)`,
//! is bounded in closed form for each q: `E ‖(M K_p)_k‖₂ + Ė ‖(M K_d)_k‖₂` (Cauchy–Schwarz,
//! attained). The remaining terms are smooth in e and ė and small next to it: each is bounded
//! by its linear part over the ball, `E ‖∇‖₂` with the gradient from central differences along
//! the joint axes, plus twice the largest even part over the directions `±u_j` and
//! `±(u_j ± u_l)/√2` for the curvature (the velocity cross terms at `q = p`, their change with
//! e being of order `E Ė`). That is an estimate, not a certificate, for the second-order part
//! (the test compares it with random and aligned sampling). With the observer on, the payload's torque still
//! perturbs the coefficients the law uses (its estimate enters ĉ); what the observer removes is
//! the tracking error the payload would otherwise cause, which is why the payload part is the
//! same with the observer on or off.
//!
//! **As an ellipsoid (`robust` module, ellipsoidal option).** The box
//! `|Δ_a| ≤ A, |Δ_b| ≤ B, |Δ_c| ≤ C` lies in the ellipsoid with semi-axes `√3 (A, B, C)`, so the
//! row gets radius `R_k = √3 ‖(A, B, C)‖₂` and weights `(A, B, C) / ‖(A, B, C)‖₂`; its robust
//! term `√3 ‖(A u, B x, C)‖₂ ≥ A |u| + B x + C` covers every perturbation of the box. (A ball of
//! radius `‖(A, B, C)‖` would also cover it, but multiplies the largest component by `|u|`:
//! on the thesis path with a 0.5 kg payload that is several times the margin.)

use toptrack_core::dynamics::{Inertia, Mat3, Robot, Vec3};
use toptrack_core::path::Path;
use toptrack_core::robust::Perturbation;

use crate::input;

/// Bounds on the perturbations of one torque row over the path: `|Δ_a| ≤ a`, `|Δ_b| ≤ b`,
/// `|Δ_c| ≤ c` (thesis Eq. 6.15).
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct RowBound {
    /// Bound on `|Δ_a|` \[N·m per unit of s̈\].
    pub a: f64,
    /// Bound on `|Δ_b|` \[N·m per unit of ṡ²\].
    pub b: f64,
    /// Bound on `|Δ_c|` \[N·m\].
    pub c: f64,
}

impl RowBound {
    fn max(self, o: Self) -> Self {
        RowBound {
            a: self.a.max(o.a),
            b: self.b.max(o.b),
            c: self.c.max(o.c),
        }
    }

    fn plus(self, o: Self) -> Self {
        RowBound {
            a: self.a + o.a,
            b: self.b + o.b,
            c: self.c + o.c,
        }
    }

    /// The row's radius and weights of the ellipsoid that covers the box and is tight at the
    /// operating point `(|u|, x, 1) = (u_op, x_op, 1)` (module docs): semi-axes
    /// `σ_i² = B_i (Σ_j B_j z_j) / z_i` for `B = (a, b, c)`, `z = (u_op, x_op, 1)`, as
    /// `R = ‖σ‖₂`, `w = σ / ‖σ‖₂`; zero bounds give `R = 0`.
    pub fn ellipsoid(self, u_op: f64, x_op: f64) -> (f64, [f64; 3]) {
        let bound = [self.a, self.b, self.c];
        let z = [u_op.max(OPERATING_FLOOR), x_op.max(OPERATING_FLOOR), 1.0];
        let support: f64 = (0..3).map(|i| bound[i] * z[i]).sum();
        if support == 0.0 {
            return (0.0, [1.0; 3]);
        }
        let sigma: [f64; 3] = core::array::from_fn(|i| (bound[i] * support / z[i]).sqrt());
        let norm = (sigma[0] * sigma[0] + sigma[1] * sigma[1] + sigma[2] * sigma[2]).sqrt();
        (norm, sigma.map(|v| v / norm))
    }
}

/// Smallest operating `|u|` and `x` of [`RowBound::ellipsoid`] (keeps the semi-axes finite
/// where the nominal profile is at rest).
pub const OPERATING_FLOOR: f64 = 1e-3;

/// What the robust sets cover, as the user states it.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct CoverageInputs {
    /// Admissible tracking error `‖e‖₂ ≤ E` \[rad\].
    pub error_radius_rad: f64,
    /// Payload at the flange the model does not know, up to this mass \[kg\].
    pub payload_kg: f64,
    /// A ball of this radius on top (`--R`: the thesis's R, tuned for initial errors that
    /// decay while the torques have room, §6.3.2), added to each of the three bounds.
    pub base_radius: f64,
}

/// Largest error radius `--error-radius` accepts \[rad\].
pub const MAX_ERROR_RADIUS_RAD: f64 = 1.0;

impl CoverageInputs {
    /// Both finite, `0 ≤ E ≤` [`MAX_ERROR_RADIUS_RAD`], `0 ≤ m ≤`
    /// [`input::MAX_PAYLOAD_KG`] (bad input otherwise).
    pub fn validate(&self) -> anyhow::Result<()> {
        input::finite_in(
            "--error-radius",
            self.error_radius_rad,
            0.0,
            MAX_ERROR_RADIUS_RAD,
            " rad (the admissible tracking error norm)",
        )?;
        input::finite_in(
            "--payload-kg",
            self.payload_kg,
            0.0,
            input::MAX_PAYLOAD_KG,
            " kg (the largest unknown payload at the flange)",
        )?;
        input::check_radius(self.base_radius)
    }
}

/// The perturbation bounds derived from [`CoverageInputs`], per torque row.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Coverage {
    /// What was asked.
    pub inputs: CoverageInputs,
    /// The error-rate radius Ė = √(max K_p) E used \[rad/s\].
    pub error_rate_radius_rad_s: f64,
    /// The tracking-error part of each row's bound.
    pub error: Vec<RowBound>,
    /// The payload part of each row's bound.
    pub payload: Vec<RowBound>,
    /// Their sum plus the base radius on each bound: what the robust sets cover.
    pub total: Vec<RowBound>,
    /// `(|u|, x)` at which the covering ellipsoids are tight: the root mean square of the
    /// nominal profile's `|u*|` and `x*`.
    pub operating_point: (f64, f64),
}

impl Coverage {
    /// The perturbation model of the robust sets: the covering ellipsoid of each torque row
    /// (rows `0 .. D`) tight at [`Coverage::operating_point`], no perturbation on the others.
    pub fn perturbation<const R: usize>(&self) -> Perturbation<R> {
        let mut radius = [0.0; R];
        let mut weight = [[1.0; 3]; R];
        let (u, x) = self.operating_point;
        for (k, row) in self.total.iter().enumerate().take(R) {
            (radius[k], weight[k]) = row.ellipsoid(u, x);
        }
        Perturbation {
            radius,
            weight: Some(weight),
        }
    }
}

/// `robot` with a point mass `mass_kg` at the origin of its last link frame (the flange).
pub fn with_payload<const D: usize>(robot: &Robot<D>, mass_kg: f64) -> anyhow::Result<Robot<D>> {
    robot
        .with_link_inertia(D - 1, Inertia::from_com(mass_kg, Vec3::ZERO, Mat3::ZERO))
        .map_err(|e| anyhow::anyhow!("payload: {e}"))
}

/// The unit directions the smooth terms are maximized over: `±u_j` and `±(u_j ± u_l)/√2`.
fn directions<const D: usize>() -> Vec<[f64; D]> {
    let mut out = Vec::with_capacity(2 * D * D);
    let h = core::f64::consts::FRAC_1_SQRT_2;
    for j in 0..D {
        for sign in [1.0, -1.0] {
            let mut d = [0.0; D];
            d[j] = sign;
            out.push(d);
        }
        for l in j + 1..D {
            for (sj, sl) in [(1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0)] {
                let mut d = [0.0; D];
                d[j] = sj * h;
                d[l] = sl * h;
                out.push(d);
            }
        }
    }
    out
}

fn add<const D: usize>(x: &[f64; D], k: f64, d: &[f64; D]) -> [f64; D] {
    core::array::from_fn(|j| x[j] + k * d[j])
}

fn mat_vec<const D: usize>(m: &[[f64; D]; D], v: &[f64; D]) -> [f64; D] {
    core::array::from_fn(|k| (0..D).map(|j| m[k][j] * v[j]).sum())
}

/// An estimate of `max ‖δ‖≤r |f_i(δ)_k|` for a smooth `f` with `f(0) = 0`, per output i and
/// row k, from `f(r d)` over `dirs` (the unit axes `±u_j` first, as [`directions`] lists
/// them): the linear part exactly, `r ‖∇‖₂` with the gradient from the central differences
/// along the axes, plus twice the largest even part `|f(r d) + f(−r d)| / 2` over the
/// directions for the curvature (second order in r; the factor 2 for directions between the
/// sampled ones).
fn ball_bound<const D: usize, const N: usize>(
    r: f64,
    dirs: &[[f64; D]],
    f: impl Fn(&[f64; D]) -> [[f64; D]; N],
) -> [[f64; D]; N] {
    let values: Vec<[[f64; D]; N]> = dirs.iter().map(|d| f(&d.map(|x| r * x))).collect();
    let mut grad_sq = [[0.0f64; D]; N];
    let mut even = [[0.0f64; D]; N];
    // Every direction's opposite is in `dirs` too (`directions` lists both signs); each pair is
    // taken once, found by its entries.
    for (t, d) in dirs.iter().enumerate() {
        let Some(u) = dirs
            .iter()
            .position(|o| o.iter().zip(d).all(|(a, b)| *a == -*b))
        else {
            continue;
        };
        if u < t {
            continue;
        }
        let is_axis = d.iter().filter(|x| **x != 0.0).count() == 1;
        for i in 0..N {
            for k in 0..D {
                let (plus, minus) = (values[t][i][k], values[u][i][k]);
                if is_axis {
                    grad_sq[i][k] += ((plus - minus) / 2.0).powi(2);
                }
                even[i][k] = even[i][k].max(((plus + minus) / 2.0).abs());
            }
        }
    }
    core::array::from_fn(|i| core::array::from_fn(|k| grad_sq[i][k].sqrt() + 2.0 * even[i][k]))
}

/// Where along the path the bounds are taken.
#[derive(Debug, Clone, Copy)]
pub struct Samples<'a, P> {
    /// The path.
    pub path: &'a P,
    /// The parameters (the gridpoints and the stage midpoints).
    pub s: &'a [f64],
    /// The largest `ṡ²` at each (the nominal controllable set's upper end).
    pub x_hi: &'a [f64],
    /// `(|u|, x)` at which the covering ellipsoids are to be tight.
    pub operating_point: (f64, f64),
}

/// The perturbation bounds of every torque row at `at` under the law's gains `kp`, `kd` per
/// joint (module docs).
///
/// # Errors
/// Invalid inputs ([`CoverageInputs::validate`]), `s` and `x_hi` of different lengths, an
/// `x_hi` that is negative or not finite, or a payload the robot model refuses.
pub fn derive<const D: usize, P: Path<D>>(
    robot: &Robot<D>,
    at: Samples<'_, P>,
    kp: &[f64; D],
    kd: &[f64; D],
    inputs: CoverageInputs,
) -> anyhow::Result<Coverage> {
    let Samples {
        path,
        s,
        x_hi,
        operating_point,
    } = at;
    inputs.validate()?;
    anyhow::ensure!(
        s.len() == x_hi.len(),
        "internal: {} parameters but {} velocity bounds",
        s.len(),
        x_hi.len()
    );
    let loaded = with_payload(robot, inputs.payload_kg)?;
    let e_r = inputs.error_radius_rad;
    let kp_max = kp.iter().fold(0.0f64, |a, &v| a.max(v));
    let ed_r = kp_max.sqrt() * e_r;
    let dirs = directions::<D>();
    let mut error = vec![RowBound::default(); D];
    let mut payload = vec![RowBound::default(); D];
    let mut total = vec![RowBound::default(); D];
    for (&si, &xh) in s.iter().zip(x_hi) {
        anyhow::ensure!(
            xh.is_finite() && xh >= 0.0,
            "internal: the velocity bound at s = {si} is {xh}"
        );
        let pt = path.eval(si);
        let (p, dp, ddp) = (pt.q, pt.dq, pt.ddq);
        let sd = xh.sqrt();
        let m0 = robot.mass_matrix(&p);
        let g0 = robot.gravity(&p);
        let q0 = robot.coriolis(&p, &dp);
        let mut err = [RowBound::default(); D];
        if e_r > 0.0 {
            // Δ_a, Δ_b and g(q) − g(p) as functions of e, vanishing at e = 0.
            let deltas = |e: &[f64; D]| -> [[f64; D]; 3] {
                let q = add(&p, 1.0, e);
                let m = robot.mass_matrix(&q);
                let dm: [[f64; D]; D] =
                    core::array::from_fn(|k| core::array::from_fn(|j| m[k][j] - m0[k][j]));
                let (da, dmb) = (mat_vec(&dm, &dp), mat_vec(&dm, &ddp));
                let (g, qc) = (robot.gravity(&q), robot.coriolis(&q, &dp));
                [
                    da,
                    core::array::from_fn(|k| dmb[k] + qc[k] - q0[k]),
                    core::array::from_fn(|k| g[k] - g0[k]),
                ]
            };
            let [da, db, dg] = ball_bound(e_r, &dirs, deltas);
            // The velocity cross terms C(q, q̇) q̇ − ṡ² C(q, p') p' = 2ṡ B(p', ė) + C(ė) ė at
            // q = p (their change with e is of order E·Ė): bounded at the largest ṡ.
            let moving = add(&[0.0; D], sd, &dp);
            let base = robot.coriolis(&p, &moving);
            let [cross] = ball_bound(ed_r, &dirs, |edot: &[f64; D]| {
                let c = robot.coriolis(&p, &add(&moving, 1.0, edot));
                [core::array::from_fn(|k| c[k] - base[k])]
            });
            // M(q)(K_p e + K_d ė): in closed form for each q, the largest over q = p ± E d.
            let mut pd = [0.0f64; D];
            for d in core::iter::once([0.0; D]).chain(dirs.iter().copied()) {
                let m = robot.mass_matrix(&add(&p, e_r, &d));
                for k in 0..D {
                    let row_norm = |gain: &[f64; D]| {
                        (0..D)
                            .map(|j| (m[k][j] * gain[j]).powi(2))
                            .sum::<f64>()
                            .sqrt()
                    };
                    pd[k] = pd[k].max(e_r * row_norm(kp) + ed_r * row_norm(kd));
                }
            }
            for k in 0..D {
                err[k] = RowBound {
                    a: da[k],
                    b: db[k],
                    c: pd[k] + cross[k] + dg[k],
                };
            }
        }
        // The payload's own coefficients at p.
        let ml = loaded.mass_matrix(&p);
        let gl = loaded.gravity(&p);
        let ql = loaded.coriolis(&p, &dp);
        let dml: [[f64; D]; D] =
            core::array::from_fn(|k| core::array::from_fn(|j| ml[k][j] - m0[k][j]));
        let (pa, pb) = (mat_vec(&dml, &dp), mat_vec(&dml, &ddp));
        for k in 0..D {
            let pl = RowBound {
                a: pa[k].abs(),
                b: (pb[k] + ql[k] - q0[k]).abs(),
                c: (gl[k] - g0[k]).abs(),
            };
            error[k] = error[k].max(err[k]);
            payload[k] = payload[k].max(pl);
            let base = inputs.base_radius;
            let ball = RowBound {
                a: base,
                b: base,
                c: base,
            };
            total[k] = total[k].max(err[k].plus(pl).plus(ball));
        }
    }
    Ok(Coverage {
        inputs,
        error_rate_radius_rad_s: ed_r,
        error,
        payload,
        total,
        operating_point,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pathfile::PathFile;
    use crate::problem::HostPath;

    /// xorshift64*, for reproducible samples without a dependency.
    struct Rng(u64);

    impl Rng {
        fn unit(&mut self) -> f64 {
            self.0 ^= self.0 >> 12;
            self.0 ^= self.0 << 25;
            self.0 ^= self.0 >> 27;
            (self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64
        }

        fn range(&mut self, lo: f64, hi: f64) -> f64 {
            lo + (hi - lo) * self.unit()
        }

        /// A point of the ball of radius r in D dimensions (a random direction, a random
        /// radius biased to the surface, where the maxima are).
        fn in_ball<const D: usize>(&mut self, r: f64) -> [f64; D] {
            let v: [f64; D] = core::array::from_fn(|_| self.range(-1.0, 1.0));
            let n = v.iter().map(|x| x * x).sum::<f64>().sqrt().max(1e-12);
            let radius = r * self.unit().powf(0.2);
            v.map(|x| x * radius / n)
        }
    }

    fn thesis() -> (Robot<6>, HostPath<6>) {
        let chain = crate::urdf::parse_str(crate::defaults::ROBOT_URDF).unwrap();
        let robot = chain.robot::<6>([0.0, 0.0, -9.81]).unwrap();
        let path = PathFile::parse(crate::defaults::PATH_TOML)
            .unwrap()
            .spline::<6>()
            .unwrap();
        (robot, path)
    }

    const KP: [f64; 6] = [900.0; 6];
    const KD: [f64; 6] = [60.0; 6];
    /// ṡ² bound of the samples (the thesis profile reaches ṡ ≈ 1.6).
    const X_HI: f64 = 3.0;

    fn samples<'a>(
        path: &'a HostPath<6>,
        s: &'a [f64],
        x_hi: &'a [f64],
    ) -> Samples<'a, HostPath<6>> {
        Samples {
            path,
            s,
            x_hi,
            operating_point: (5.0, 1.0),
        }
    }

    fn grid(n: usize) -> Vec<f64> {
        (0..=n).map(|i| i as f64 / n as f64).collect()
    }

    #[test]
    fn the_ellipsoid_covers_the_box_and_is_tight_at_the_operating_point() {
        let mut rng = Rng(0x5eed);
        for case in 0..2000 {
            let mut b = RowBound {
                a: rng.range(0.0, 10.0),
                b: rng.range(0.0, 50.0),
                c: rng.range(0.0, 30.0),
            };
            match case % 4 {
                1 => b.a = 0.0,
                2 => b.c = 0.0,
                _ => {}
            }
            let (u_op, x_op) = (rng.range(0.0, 40.0), rng.range(0.0, 10.0));
            let (r, w) = b.ellipsoid(u_op, x_op);
            let term = |u: f64, x: f64| {
                r * ((w[0] * u).powi(2) + (w[1] * x).powi(2) + w[2].powi(2)).sqrt()
            };
            let sup = |u: f64, x: f64| b.a * u.abs() + b.b * x + b.c;
            for _ in 0..20 {
                let (u, x) = (rng.range(-60.0, 60.0), rng.range(0.0, 20.0));
                assert!(
                    term(u, x) >= sup(u, x) * (1.0 - 1e-12),
                    "case {case}: {b:?} at ({u}, {x}): {} < {}",
                    term(u, x),
                    sup(u, x)
                );
            }
            let (u, x) = (u_op.max(OPERATING_FLOOR), x_op.max(OPERATING_FLOOR));
            let rel = (term(u, x) - sup(u, x)).abs() / sup(u, x);
            assert!(
                rel < 1e-12,
                "case {case}: not tight at the operating point: {rel}"
            );
        }
        assert_eq!(RowBound::default().ellipsoid(1.0, 1.0), (0.0, [1.0; 3]));
    }

    /// The bounds against the perturbations themselves (Eq. 6.6 at measured states): 100
    /// random errors in the balls `‖e‖ ≤ E`, `‖ė‖ ≤ Ė` and path speeds per parameter, and per
    /// row the errors aligned with its `M K_p` and `M K_d` rows at the speed bound, never exceed
    /// them by more than 1 % (the smooth terms are maximized over a set of directions, not
    /// certified), and the aligned ones come within 20 % of the bound on Δ_c (the bound is not
    /// vacuous; the rest is the triangle inequality over its three terms: measured 85 %).
    #[test]
    fn the_error_bounds_hold_against_random_tracking_errors() {
        let (robot, path) = thesis();
        let s = grid(20);
        let x_hi = vec![X_HI; s.len()];
        let inputs = CoverageInputs {
            error_radius_rad: 0.01,
            payload_kg: 0.0,
            base_radius: 0.0,
        };
        let cov = derive(&robot, samples(&path, &s, &x_hi), &KP, &KD, inputs).unwrap();
        assert!(cov.payload.iter().all(|r| *r == RowBound::default()));
        assert_eq!(cov.total, cov.error);
        let ed = cov.error_rate_radius_rad_s;
        assert!((ed - 0.3).abs() < 1e-12, "Ė = √900 · 0.01: {ed}");
        let mut rng = Rng(0xe770);
        let mut seen = [RowBound::default(); 6];
        for &si in &s {
            let pt = path.eval(si);
            let (p, dp, ddp) = (pt.q, pt.dq, pt.ddq);
            let m0 = robot.mass_matrix(&p);
            let (g0, q0) = (robot.gravity(&p), robot.coriolis(&p, &dp));
            let aligned = |k: usize, gain: &[f64; 6], r: f64| -> [f64; 6] {
                let row: [f64; 6] = core::array::from_fn(|j| m0[k][j] * gain[j]);
                let n = row.iter().map(|x| x * x).sum::<f64>().sqrt();
                row.map(|x| r * x / n)
            };
            let mut samples: Vec<([f64; 6], [f64; 6], f64)> = (0..100)
                .map(|_| {
                    (
                        rng.in_ball::<6>(inputs.error_radius_rad),
                        rng.in_ball::<6>(ed),
                        rng.range(0.0, X_HI.sqrt()),
                    )
                })
                .collect();
            samples.extend((0..6).map(|k| {
                (
                    aligned(k, &KP, inputs.error_radius_rad),
                    aligned(k, &KD, ed),
                    X_HI.sqrt(),
                )
            }));
            for (e, edot, sd) in samples {
                let q = add(&p, 1.0, &e);
                let m = robot.mass_matrix(&q);
                let g = robot.gravity(&q);
                let qc = robot.coriolis(&q, &dp);
                let moving = add(&[0.0; 6], sd, &dp);
                let cross_now = robot.coriolis(&q, &add(&moving, 1.0, &edot));
                let pd: [f64; 6] = core::array::from_fn(|j| KP[j] * e[j] + KD[j] * edot[j]);
                let mpd = mat_vec(&m, &pd);
                let (ma, m0a) = (mat_vec(&m, &dp), mat_vec(&m0, &dp));
                let (mb, m0b) = (mat_vec(&m, &ddp), mat_vec(&m0, &ddp));
                for k in 0..6 {
                    let delta = RowBound {
                        a: (ma[k] - m0a[k]).abs(),
                        b: (mb[k] + qc[k] - m0b[k] - q0[k]).abs(),
                        c: (mpd[k] + cross_now[k] - sd * sd * qc[k] + g[k] - g0[k]).abs(),
                    };
                    let bound = cov.total[k];
                    for (what, d, b) in [
                        ("a", delta.a, bound.a),
                        ("b", delta.b, bound.b),
                        ("c", delta.c, bound.c),
                    ] {
                        assert!(
                            d <= 1.01 * b + 1e-9,
                            "row {k} at s = {si}: |Δ_{what}| = {d} above its bound {b}"
                        );
                    }
                    seen[k] = seen[k].max(delta);
                }
            }
        }
        for (k, (seen, bound)) in seen.iter().zip(&cov.total).enumerate() {
            assert!(
                seen.c >= 0.8 * bound.c,
                "row {k}: the samples reach only {} of the Δ_c bound {}",
                seen.c,
                bound.c
            );
        }
    }

    /// With no error radius the bounds are the payload's own torque coefficients, at their
    /// largest over the samples, and they grow linearly with its mass.
    #[test]
    fn the_payload_bounds_are_the_payloads_torque_coefficients() {
        let (robot, path) = thesis();
        let s = grid(10);
        let x_hi = vec![X_HI; s.len()];
        let of = |kg: f64| {
            let inputs = CoverageInputs {
                error_radius_rad: 0.0,
                payload_kg: kg,
                base_radius: 0.0,
            };
            derive(&robot, samples(&path, &s, &x_hi), &KP, &KD, inputs).unwrap()
        };
        let one = of(1.0);
        assert!(one.error.iter().all(|r| *r == RowBound::default()));
        let loaded = with_payload(&robot, 1.0).unwrap();
        let mut expect = [RowBound::default(); 6];
        for &si in &s {
            let pt = path.eval(si);
            let zero = [0.0; 6];
            // Inverse dynamics with and without the payload: a at (0, p'), b at (p', p''), c at rest.
            let a = |r: &Robot<6>| {
                let t = r.inverse_dynamics(&pt.q, &zero, &pt.dq);
                let g = r.gravity(&pt.q);
                core::array::from_fn::<f64, 6, _>(|k| t[k] - g[k])
            };
            let b = |r: &Robot<6>| {
                let t = r.inverse_dynamics(&pt.q, &pt.dq, &pt.ddq);
                let g = r.gravity(&pt.q);
                core::array::from_fn::<f64, 6, _>(|k| t[k] - g[k])
            };
            let (a1, a0, b1, b0) = (a(&loaded), a(&robot), b(&loaded), b(&robot));
            let (c1, c0) = (loaded.gravity(&pt.q), robot.gravity(&pt.q));
            for k in 0..6 {
                expect[k] = expect[k].max(RowBound {
                    a: (a1[k] - a0[k]).abs(),
                    b: (b1[k] - b0[k]).abs(),
                    c: (c1[k] - c0[k]).abs(),
                });
            }
        }
        let close = |x: f64, y: f64| (x - y).abs() <= 1e-9 * (1.0 + y.abs());
        let heavier = of(2.0);
        for (k, want) in expect.iter().enumerate() {
            let got = one.total[k];
            assert!(
                close(got.a, want.a) && close(got.b, want.b) && close(got.c, want.c),
                "row {k}: {got:?} against {want:?}"
            );
            let two = heavier.total[k];
            assert!(
                close(two.c, 2.0 * got.c) && close(two.a, 2.0 * got.a),
                "row {k}"
            );
        }
        // A gravity torque of ≈ 1 kg · 9.81 m/s² · the reach on the shoulder.
        assert!(
            one.total[1].c > 2.0 && one.total[1].c < 10.0,
            "{:?}",
            one.total[1]
        );
    }

    #[test]
    fn inputs_outside_their_range_are_bad_input_naming_the_option_and_range() {
        for (e, m, option) in [
            (-0.1, 0.0, "--error-radius"),
            (1.5, 0.0, "--error-radius"),
            (f64::NAN, 0.0, "--error-radius"),
            (0.0, -1.0, "--payload-kg"),
            (0.0, f64::INFINITY, "--payload-kg"),
        ] {
            let err = CoverageInputs {
                error_radius_rad: e,
                payload_kg: m,
                base_radius: 0.5,
            }
            .validate()
            .unwrap_err();
            let msg = format!("{err:#}");
            assert!(msg.contains(option) && msg.contains('['), "{msg}");
            assert_eq!(crate::input::exit_code(&err), 2, "{msg}");
        }
    }
}
