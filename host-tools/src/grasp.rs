//! The suction-cup grasp model (thesis Ch. 4 §4.2) from a grasp file
//! (`host-tools/grasps/*.toml`): the polytope `W_c` of the contact wrenches a suction cup can
//! exert on the object it holds, exact (Eq. 4.5) and by the guided approximation of §4.2.4.
//!
//! **The model** (§4.2.3). The cup touches the object at `n` points on a circle of radius `r`
//! in the cup frame {c} (point k at `(r cos 2πk/n, r sin 2πk/n, 0)`), each pushing with a force
//! in the linearized friction cone `|f_x| + |f_y| ≤ μ f_z` (Eq. 4.2, in {c}'s axes) with
//! `0 ≤ f_z ≤ f_max`, and the suction pulls with `f_0 = PA` along −z at the centre (Eq. 4.3).
//! A wrench `w = (τ, f)` in {c} (moment first, Eq. 4.4) is realizable when such forces sum to
//! it. Each contact's force set is a pyramid with five vertices (the apex and `(±μ f_max, 0,
//! f_max)`, `(0, ±μ f_max, f_max)`), so `W_c` is the convex hull of the `5ⁿ` sums of one
//! vertex per contact plus the suction (the procedure of §4.2.3, steps 1–4: the force polytope
//! is a product of pyramids, whose vertices are the combinations).
//!
//! **The hull** is Qhull's (the `qhull` crate: the reference Quickhull implementation, which
//! merges coplanar facets, so each row of `F_c w ≤ g_c` is one distinct facet plane). The
//! moment coordinates are divided by `r` for the hull (forces and moments then have the same
//! scale; the rows are scaled back). For the thesis cup: 15 625 points, 1 346 vertices, 570
//! facets — the thesis's 130 000 rows are the facets triangulated (Qhull's `Qt`: 135 725
//! simplices), so the exact constraint is smaller than the thesis's 3 099-row approximation.
//!
//! **The guided approximation** (§4.2.4): the hull of a set `Y` grown from 7 guiding samples
//! (a simplex) by adding, each round, the vertex of `W_c` furthest beyond the facet of
//! `hull(Y)` that the most guiding samples violate, until `Y` has the vertex budget. Guiding
//! samples are wrenches the object may need: the thesis draws them from random trajectories of
//! its robot; here, without a robot, from random motions of the object (angular velocity up to
//! [`GUIDE_OMEGA`], angular acceleration up to [`GUIDE_ALPHA`], linear acceleration up to
//! [`GUIDE_ACCEL`], gravity within [`GUIDE_TILT`] of the cup's +z axis), kept where `W_c`
//! realizes them. Its size and the fraction of the exact volume it covers are reported
//! (volumes from the triangulated hulls).

use anyhow::{Context, Result};
use toptrack_core::dynamics::{FrameRef, Robot, Vec3};
use toptrack_core::grasp::GraspConstraint;
use toptrack_core::path::PathPoint;
use toptrack_core::topp::VectorCoefficients;
use toptrack_rt::sim::SplitMix64;

pub use crate::grasp_file::{Cup, Grasp, Object, THESIS_NOTEBOOK_TOML, Wrench};
use crate::input::ensure_input;

/// Largest angular velocity of the guiding motions \[rad/s\].
pub const GUIDE_OMEGA: f64 = 3.0;
/// Largest angular acceleration of the guiding motions \[rad/s²\].
pub const GUIDE_ALPHA: f64 = 20.0;
/// Largest linear acceleration of the guiding motions \[m/s²\].
pub const GUIDE_ACCEL: f64 = 8.0;
/// Largest angle between gravity and the cup's +z axis in the guiding motions \[rad\] (the cup
/// faces down, tilted by at most 45°).
pub const GUIDE_TILT: f64 = std::f64::consts::FRAC_PI_4;
/// Standard gravity of the guiding motions \[m/s²\].
pub const GRAVITY: f64 = 9.81;

impl Grasp {
    /// The frame at `at` in the cup frame {c} (axes of {c}) on `chain`: on the cup's link (or
    /// the last moving link), through its fixed joints; errors name the link when it does not
    /// move or is rotated from its body (the friction cones need the link's axes).
    pub fn frame_on(&self, chain: &crate::urdf::UrdfChain, at: [f64; 3]) -> Result<FrameRef> {
        let link = match &self.cup.link {
            Some(name) => name.clone(),
            None => chain
                .link_names
                .last()
                .cloned()
                .context("the robot has no moving link")?,
        };
        let (body, placed) = crate::task_space::moving_link(chain, &link, "cup.link")?;
        let rot = placed.placement.rot.0;
        let identity =
            (0..3).all(|r| (0..3).all(|c| (rot[r][c] - f64::from(u8::from(r == c))).abs() < 1e-12));
        ensure_input!(
            identity,
            "cup.link = {link:?} is rotated from the body it is fixed to; name that body's first \
             link ({}) and give the offset there",
            chain.link_names.get(body).map_or("?", String::as_str)
        );
        let o = self.cup.offset;
        let in_link = Vec3([o[0] + at[0], o[1] + at[1], o[2] + at[2]]);
        Ok(FrameRef {
            link: body,
            offset: placed.placement.point_to_parent(in_link),
        })
    }

    /// The exact polytope `W_c` (module docs).
    pub fn exact(&self) -> Result<WrenchPolytope> {
        WrenchPolytope::hull(&self.wrench_candidates(), self.cup.radius)
    }

    /// `count` guiding samples (module docs) drawn with `seed`, those `exact` realizes.
    pub fn guiding_samples(&self, exact: &WrenchPolytope, count: usize, seed: u64) -> Vec<Wrench> {
        let mut rng = SplitMix64::new(seed);
        let mut ball = |radius: f64| -> [f64; 3] {
            loop {
                let v: [f64; 3] = core::array::from_fn(|_| 2.0 * rng.unit() - 1.0);
                let n2 = v[0] * v[0] + v[1] * v[1] + v[2] * v[2];
                if n2 <= 1.0 {
                    return v.map(|x| x * radius);
                }
            }
        };
        let mut out = Vec::with_capacity(count);
        for _ in 0..count {
            let (omega, alpha, accel) = (ball(GUIDE_OMEGA), ball(GUIDE_ALPHA), ball(GUIDE_ACCEL));
            // Gravity within GUIDE_TILT of +z: a direction of the unit ball's cap.
            let tilt = ball(GUIDE_TILT.sin());
            let z = (1.0 - tilt[0] * tilt[0] - tilt[1] * tilt[1])
                .max(0.0)
                .sqrt();
            let gravity = [GRAVITY * tilt[0], GRAVITY * tilt[1], GRAVITY * z];
            let w = self.object.required_wrench(omega, alpha, accel, gravity);
            if exact.contains(&w, 0.0) {
                out.push(w);
            }
        }
        out
    }

    /// The guided approximation of §4.2.4 (module docs) with at most `budget` vertices, from
    /// `samples` guiding samples drawn with `seed`.
    pub fn approximate(
        &self,
        exact: &WrenchPolytope,
        budget: usize,
        samples: usize,
        seed: u64,
    ) -> Result<Approximation> {
        check_budget(budget)?;
        let guides = self.guiding_samples(exact, samples, seed);
        ensure_input!(
            guides.len() >= 7,
            "only {} of {samples} guiding samples are realizable by the cup: the grasp cannot hold \
             the object in most motions (raise the suction force or the friction)",
            guides.len()
        );
        let mut rng = SplitMix64::new(seed ^ 0x9e37_79b9);
        let mut y: Vec<Wrench> = Vec::new();
        while y.len() < 7 {
            let w = guides[(rng.next_u64() % guides.len() as u64) as usize];
            if !y.contains(&w) {
                y.push(w);
            }
        }
        let mut hull = WrenchPolytope::hull(&y, self.cup.radius)?;
        while y.len() < budget {
            // The facet with the most guiding samples outside it …
            let worst = hull
                .facets
                .iter()
                .map(|f| guides.iter().filter(|g| beyond(f, g)).count())
                .enumerate()
                .max_by_key(|&(_, n)| n);
            let Some((k, _)) = worst.filter(|&(_, n)| n > 0) else {
                break; // every guiding sample is covered
            };
            let facet = hull.facets[k];
            // … and the vertex of W_c furthest beyond it.
            let far = exact
                .vertices
                .iter()
                .filter(|v| !y.contains(v))
                .map(|v| (facet.value(v), v))
                .max_by(|a, b| a.0.total_cmp(&b.0));
            let Some((_, v)) = far.filter(|(d, _)| *d > TIE_TOL * (1.0 + facet.offset.abs()))
            else {
                break;
            };
            y.push(*v);
            hull = WrenchPolytope::hull(&y, self.cup.radius)?;
        }
        let covered = guides.iter().filter(|g| hull.contains(g, 1e-9)).count();
        Ok(Approximation {
            polytope: hull,
            guiding_samples: guides.len(),
            covered,
        })
    }
}

/// `--grasp-vertices` in [8, 2000]: more than a 6-D simplex's 7.
fn check_budget(budget: usize) -> Result<()> {
    ensure_input!(
        (8..=2000).contains(&budget),
        "--grasp-vertices = {budget} is outside [8, 2000] (a 6-D simplex has 7)"
    );
    Ok(())
}

/// The grasp's rows along a path (thesis Eq. 4.9–4.10): the object's body frame {b} on the
/// robot, its inertia, and the polytope's facets in {c}. Along `q = p(s)` the wrench the cup
/// must exert is affine in `(u, x)` like a torque: with `ω₁`, `v₁` the frame's velocity per
/// unit ṡ (also its acceleration per unit s̈) and `(α_x, a_x)` its classical acceleration per
/// unit ṡ², all in {b}'s axes, and `R` its rotation,
/// `w_b = (I ω₁, m v₁) u + (I α_x + ω₁ × I ω₁, m a_x) x + (0, −m Rᵀ g)`, moved to {c} by
/// `τ_c = τ_b + p_cb × f_b`. Facet k gives the general row `n_k · w_c ≤ offset_k`.
#[derive(Debug, Clone)]
pub struct GraspRows {
    /// {b}: on the cup's body, at the object's centre of mass, axes of the cup's link.
    pub frame: FrameRef,
    /// The object.
    pub object: Object,
    /// The polytope's facets (rows) in {c}.
    pub facets: Vec<Facet>,
    /// The robot's gravity vector in the base frame \[m/s²\].
    pub gravity: [f64; 3],
}

impl GraspRows {
    /// The grasp on `chain` (its cup link, or the last moving link) with the polytope
    /// `polytope`; errors name the link when it does not move or is rotated from its body.
    pub fn new(
        grasp: &Grasp,
        chain: &crate::urdf::UrdfChain,
        polytope: &WrenchPolytope,
        gravity: [f64; 3],
    ) -> Result<Self> {
        let com = grasp.object.com_in_cup;
        Ok(GraspRows {
            frame: grasp.frame_on(chain, com)?,
            object: grasp.object,
            facets: polytope.facets.clone(),
            gravity,
        })
    }

    /// The rows' limits (the facets' offsets).
    pub fn limits(&self) -> Vec<f64> {
        self.facets.iter().map(|f| f.offset).collect()
    }

    /// The grasp file `file` on `chain` with its exact polytope, or with `--grasp-vertices`
    /// the guided approximation of at most `vertices` vertices (what `solve` and `plan` use).
    pub fn load(
        file: &std::path::Path,
        vertices: Option<usize>,
        chain: &crate::urdf::UrdfChain,
        gravity: [f64; 3],
    ) -> Result<Self> {
        let g = Grasp::load(file)?;
        let exact = g.exact()?;
        let polytope = match vertices {
            Some(v) => {
                g.approximate(&exact, v, DEFAULT_GUIDING_SAMPLES, 1)?
                    .polytope
            }
            None => exact,
        };
        GraspRows::new(&g, chain, &polytope, gravity)
    }

    /// `robot` holding the object (its inertia on the cup's link, for the torques).
    pub fn robot_holding<const D: usize>(&self, robot: &Robot<D>) -> Result<Robot<D>> {
        self.constraint()
            .robot_holding(robot)
            .map_err(|e| anyhow::anyhow!("the grasp's object on the robot: {e}"))
    }

    /// The grasp as the core's constraint (the planner's rows, the TOPT law's interval).
    pub fn constraint(&self) -> GraspConstraint<'_> {
        GraspConstraint {
            frame: self.frame,
            object: &self.object,
            gravity: self.gravity,
            facets: &self.facets,
        }
    }

    /// The wrench in {c} the cup must exert as `(A, B, C)`: `w_c = A u + B x + C` at the path
    /// point `pt` ([`GraspConstraint::path_coefficients`]).
    pub fn wrench_coefficients<const D: usize>(
        &self,
        robot: &Robot<D>,
        pt: &PathPoint<D>,
    ) -> Result<[Wrench; 3]> {
        self.constraint()
            .path_coefficients(robot, pt)
            .map_err(|e| anyhow::anyhow!("{e}"))
    }

    /// The vector the general rows bound at `pt`, the wrench ([`GraspRows::wrench_coefficients`]);
    /// NaN where it cannot be evaluated (the solve then refuses the rows).
    pub fn vector<const D: usize>(
        &self,
        robot: &Robot<D>,
        pt: &PathPoint<D>,
    ) -> VectorCoefficients {
        match self.wrench_coefficients(robot, pt) {
            Ok([a, b, c]) => VectorCoefficients { a, b, c },
            Err(_) => VectorCoefficients {
                a: [f64::NAN; 6],
                ..VectorCoefficients::ZERO
            },
        }
    }

    /// The wrench `A u + B x + C` at `pt` and `(u, x)` ([`GraspRows::wrench_coefficients`]):
    /// row k's value is `facets[k]` times it.
    pub fn wrench_at<const D: usize>(
        &self,
        robot: &Robot<D>,
        pt: &PathPoint<D>,
        u: f64,
        x: f64,
    ) -> Result<Wrench> {
        let [a, b, c] = self.wrench_coefficients(robot, pt)?;
        Ok(core::array::from_fn(|j| a[j] * u + b[j] * x + c[j]))
    }

    /// The largest row ratio (value over offset, [`toptrack_core::topp::general::ratio`]) at
    /// the state `(q, q̇, q̈)`: > 1 where the object slips, twists or falls.
    pub fn ratio_at<const D: usize>(
        &self,
        robot: &Robot<D>,
        q: &[f64; D],
        qd: &[f64; D],
        qdd: &[f64; D],
    ) -> f64 {
        let grasp = self.constraint();
        match grasp.wrench(robot, q, qd, qdd) {
            Ok(w) => grasp.ratio(&w),
            Err(_) => f64::NAN,
        }
    }
}

/// A guided approximation and how well it covers its guiding samples.
#[derive(Debug, Clone)]
pub struct Approximation {
    /// The polytope (its vertices: the set Y).
    pub polytope: WrenchPolytope,
    /// Realizable guiding samples drawn.
    pub guiding_samples: usize,
    /// Of those, inside the approximation.
    pub covered: usize,
}

/// One facet row `n · w ≤ offset` of a wrench polytope (`n` a unit normal in the hull's
/// scaled coordinates, moments divided by the cup radius, given here in wrench units).
pub use toptrack_core::grasp::WrenchFacet as Facet;

/// Points within this of a facet, relative to its offset, count as on it when the guided
/// approximation counts and picks points beyond a facet: exact vertices lie on facets of the
/// hull, and a rounding's sign must not decide what is added (the result would change with the
/// order of a dot product's terms).
const TIE_TOL: f64 = 1e-9;

/// Whether `w` lies beyond the facet `f` by more than [`TIE_TOL`].
fn beyond(f: &Facet, w: &Wrench) -> bool {
    f.value(w) > TIE_TOL * (1.0 + f.offset.abs())
}

/// A convex polytope of wrenches: its facet rows and its vertices.
#[derive(Debug, Clone)]
pub struct WrenchPolytope {
    /// One row per distinct facet plane.
    pub facets: Vec<Facet>,
    /// The vertices.
    pub vertices: Vec<Wrench>,
    /// The cup radius the hull scaled the moments by.
    radius: f64,
}

impl WrenchPolytope {
    /// The convex hull of `points` by Qhull, moments scaled by `1/radius` (module docs):
    /// merged facets (one per plane), vertices, and the volume of its triangulation.
    pub fn hull(points: &[Wrench], radius: f64) -> Result<Self> {
        let scaled: Vec<Wrench> = points.iter().map(|w| scale(w, 1.0 / radius)).collect();
        let qh = qhull::Qh::builder()
            .compute(true)
            .build_from_iter(scaled.iter().map(|p| p.to_vec()))
            .map_err(|e| anyhow::anyhow!("convex hull of {} wrenches: {e}", points.len()))?;
        let mut facets = Vec::new();
        for f in qh.facets() {
            let n = f.normal().context("a hull facet without a normal")?;
            anyhow::ensure!(n.len() == 6, "a hull facet of dimension {}", n.len());
            // Qhull's facet: n · p + offset ≤ 0 inside; in wrench units the moment
            // coefficients are divided by the radius.
            let mut normal = [0.0; 6];
            for k in 0..6 {
                normal[k] = if k < 3 { n[k] / radius } else { n[k] };
            }
            facets.push(Facet {
                normal,
                offset: -f.offset(),
            });
        }
        let vertices: Vec<Wrench> = qh
            .vertices()
            .filter_map(|v| v.point().map(|p| p.to_vec()))
            .map(|p| {
                let w: Wrench = core::array::from_fn(|k| p[k]);
                scale(&w, radius)
            })
            .collect();
        Ok(WrenchPolytope {
            facets,
            vertices,
            radius,
        })
    }

    /// The 6-D volume, in the hull's scaled coordinates (moments divided by the cup radius;
    /// only ratios of volumes are reported), from Qhull's triangulation of the vertices.
    pub fn volume(&self) -> Result<f64> {
        let scaled: Vec<Wrench> = self
            .vertices
            .iter()
            .map(|w| scale(w, 1.0 / self.radius))
            .collect();
        triangulated_volume(&scaled)
    }

    /// Whether `w` satisfies every row to `tol` (relative to the row's scale).
    pub fn contains(&self, w: &Wrench, tol: f64) -> bool {
        self.facets
            .iter()
            .all(|f| f.value(w) <= tol * (1.0 + f.offset.abs()))
    }
}

/// The volume of the convex hull of `points` (6-D, full-dimensional): Qhull's triangulated
/// hull (`Qt`), each simplicial facet coned to the centroid, `|det| / 6!` each.
fn triangulated_volume(points: &[Wrench]) -> Result<f64> {
    let qh = qhull::Qh::builder()
        .qhull_args(["Qt"])
        .map_err(|e| anyhow::anyhow!("{e}"))?
        .compute(true)
        .build_from_iter(points.iter().map(|p| p.to_vec()))
        .map_err(|e| anyhow::anyhow!("triangulated hull of {} wrenches: {e}", points.len()))?;
    let n = points.len().max(1) as f64;
    let centre: Wrench = core::array::from_fn(|k| points.iter().map(|p| p[k]).sum::<f64>() / n);
    let mut volume = 0.0;
    for f in qh.facets() {
        let Some(vs) = f.vertices() else { continue };
        let rows: Vec<Wrench> = vs
            .iter()
            .filter_map(|v| v.point())
            .map(|p| core::array::from_fn(|k| p[k] - centre[k]))
            .collect();
        anyhow::ensure!(
            rows.len() == 6,
            "a triangulated facet with {} vertices",
            rows.len()
        );
        volume += determinant6(&rows).abs();
    }
    Ok(volume / 720.0)
}

/// The determinant of a 6 × 6 matrix by Gaussian elimination with partial pivoting.
fn determinant6(rows: &[Wrench]) -> f64 {
    let mut a: Vec<Wrench> = rows.to_vec();
    let mut det = 1.0;
    for col in 0..6 {
        let Some(pivot) = (col..6).max_by(|&i, &j| a[i][col].abs().total_cmp(&a[j][col].abs()))
        else {
            return 0.0;
        };
        if a[pivot][col] == 0.0 {
            return 0.0;
        }
        if pivot != col {
            a.swap(pivot, col);
            det = -det;
        }
        det *= a[col][col];
        let pivot_row = a[col];
        for row in a.iter_mut().skip(col + 1) {
            let factor = row[col] / pivot_row[col];
            for (x, p) in row.iter_mut().zip(&pivot_row).skip(col) {
                *x -= factor * p;
            }
        }
    }
    det
}

/// Moments times `s`, forces unchanged.
fn scale(w: &Wrench, s: f64) -> Wrench {
    core::array::from_fn(|k| if k < 3 { w[k] * s } else { w[k] })
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    /// The thesis grasp and its exact polytope (built once: about 2 s).
    fn thesis() -> &'static (Grasp, WrenchPolytope) {
        static EXACT: std::sync::OnceLock<(Grasp, WrenchPolytope)> = std::sync::OnceLock::new();
        EXACT.get_or_init(|| {
            let g = Grasp::parse(THESIS_NOTEBOOK_TOML).unwrap();
            let exact = g.exact().unwrap();
            (g, exact)
        })
    }

    #[test]
    fn the_guided_approximation_lies_inside_the_exact_polytope_and_covers_its_samples() {
        let (g, exact) = thesis();
        let a = g.approximate(exact, 40, 2000, 7).unwrap();
        let p = &a.polytope;
        assert!(
            p.vertices.len() <= 40 && p.vertices.len() >= 30,
            "{}",
            p.vertices.len()
        );
        for v in &p.vertices {
            assert!(
                exact.contains(v, 1e-9),
                "an approximation vertex outside W_c: {v:?}"
            );
        }
        let covered = g
            .guiding_samples(exact, 2000, 7)
            .iter()
            .filter(|w| p.contains(w, 1e-9))
            .count();
        assert_eq!(covered, a.covered);
        assert!(
            a.covered * 10 >= a.guiding_samples * 8,
            "{} of {}",
            a.covered,
            a.guiding_samples
        );
        let fraction = p.volume().unwrap() / exact.volume().unwrap();
        assert!(fraction > 0.05 && fraction < 1.0, "{fraction}");
        // More vertices cover more.
        let b = g.approximate(exact, 60, 2000, 7).unwrap();
        assert!(b.covered >= a.covered);
        assert!(
            matches!(g.approximate(exact, 7, 2000, 7), Err(e) if format!("{e}").contains("[8, 2000]"))
        );
    }

    #[test]
    fn the_thesis_cup_has_the_known_exact_polytope_and_holds_the_notebook_at_rest() {
        let (g, exact) = thesis();
        let candidates = g.wrench_candidates();
        assert_eq!(candidates.len(), 15_625);
        // The figures (and Qhull's answer on them): 570 planes, about 1.3 k vertices.
        assert_eq!(exact.facets.len(), 570);
        assert!(
            (1_250..=1_400).contains(&exact.vertices.len()),
            "{}",
            exact.vertices.len()
        );
        // Every candidate is inside, and every facet is tight on some candidate.
        for w in &candidates {
            assert!(exact.contains(w, 1e-9), "{w:?}");
        }
        for f in &exact.facets {
            let closest = candidates
                .iter()
                .map(|w| f.value(w))
                .fold(f64::NEG_INFINITY, f64::max);
            assert!(closest.abs() <= 1e-9 * (1.0 + f.offset.abs()), "{closest}");
        }
        // The notebook hanging still under the cup (gravity along +z of {c}) is held. Pulled
        // up at 4 g it needs 0.551 · 49 N > the suction's 22 N: it falls; moved sideways at
        // 2 g the friction of the contacts (μ = 0.3 of 22 − 5.4 N) cannot carry 10.8 N: it
        // slips.
        let still = [0.0; 3];
        let down = [0.0, 0.0, GRAVITY];
        let hang = g.object.required_wrench(still, still, still, down);
        assert!(exact.contains(&hang, 0.0), "{hang:?}");
        let pull = g
            .object
            .required_wrench(still, still, [0.0, 0.0, -40.0], down);
        assert!(!exact.contains(&pull, 0.0), "{pull:?}");
        let slide = g
            .object
            .required_wrench(still, still, [20.0, 0.0, 0.0], down);
        assert!(!exact.contains(&slide, 0.0), "{slide:?}");
        let gentle = g
            .object
            .required_wrench(still, still, [2.0, 0.0, 0.0], down);
        assert!(exact.contains(&gentle, 0.0), "{gentle:?}");
    }

    #[test]
    fn the_wrench_along_a_path_is_affine_in_the_path_acceleration_and_squared_velocity() {
        let (g, exact) = thesis();
        let chain = crate::urdf::parse_str(crate::defaults::ROBOT_URDF).unwrap();
        let robot = chain.robot::<6>([0.0, 0.0, -9.81]).unwrap();
        let rows = GraspRows::new(g, &chain, exact, robot.gravity_vector()).unwrap();
        let path = crate::pathfile::PathFile::parse(crate::defaults::PATH_TOML)
            .unwrap()
            .spline::<6>()
            .unwrap();
        use toptrack_core::path::Path as _;
        for (s, u, x) in [(0.1, 0.7, 0.4), (0.5, -2.0, 1.5), (0.83, 0.0, 0.0)] {
            let pt = path.eval(s);
            let [a, b, c] = rows.wrench_coefficients(&robot, &pt).unwrap();
            let sd = f64::sqrt(x);
            let qd: [f64; 6] = core::array::from_fn(|j| pt.dq[j] * sd);
            let qdd: [f64; 6] = core::array::from_fn(|j| pt.dq[j] * u + pt.ddq[j] * x);
            let direct = rows.ratio_at(&robot, &pt.q, &qd, &qdd);
            let affine: Wrench = core::array::from_fn(|k| a[k] * u + b[k] * x + c[k]);
            let ratio = rows
                .facets
                .iter()
                .map(|f| toptrack_core::topp::general::ratio(f.dot(&affine), f.offset))
                .fold(0.0, f64::max);
            assert!(
                (ratio - direct).abs() <= 1e-12 * (1.0 + direct.abs()),
                "{ratio} {direct}"
            );
        }
        // At rest on the path's first point, the notebook hangs from the cup: held.
        let pt = path.eval(0.0);
        let rest = rows.ratio_at(&robot, &pt.q, &[0.0; 6], &[0.0; 6]);
        assert!(rest < 1.0, "{rest}");
    }

    #[test]
    fn bad_grasp_files_name_the_key_and_the_range() {
        let with = |from: &str, to: &str| THESIS_NOTEBOOK_TOML.replace(from, to);
        let err = |text: String| format!("{:#}", Grasp::parse(&text).unwrap_err());
        assert!(err(with("radius_m = 0.0125", "radius_m = 0")).contains("cup.radius_m"));
        assert!(err(with("contact_points = 6", "contact_points = 12")).contains("[3, 8]"));
        assert!(err(with("friction = 0.3", "friction = -1")).contains("cup.friction"));
        assert!(err(with("mass_kg = 0.551", "mass_kg = inf")).contains("object.mass_kg"));
        assert!(
            err(with("[9.28e-4, 2.110e-3, 2.980e-3]", "[1, 1, 5]"))
                .contains("sum of the other two")
        );
        assert!(err(with("[9.28e-4, 2.110e-3, 2.980e-3]", "[1, 1]")).contains("3 (the diagonal)"));
        assert!(err(with("friction = 0.3", "friction = 0.3\nfrictoin = 1")).contains("frictoin"));
    }
}

/// Default guiding samples of `toptrack grasp --grasp-vertices` (the thesis does not give its
/// N_w): of 4 000 random motions about 2 250 are realizable by the thesis cup.
pub const DEFAULT_GUIDING_SAMPLES: usize = 4000;

/// Arguments of `toptrack grasp`.
#[derive(clap::Args, Debug)]
pub struct GraspArgs {
    /// Grasp file (TOML; see host-tools/grasps/); default: the thesis's cup and notebook.
    pub grasp: Option<std::path::PathBuf>,
    /// Also build the guided approximation (thesis §4.2.4) with at most this many vertices
    /// (the thesis: 60), in [8, 2000].
    #[arg(long = "grasp-vertices")]
    pub grasp_vertices: Option<usize>,
    /// Guiding samples drawn for the approximation, in [100, 1000000].
    #[arg(long, default_value_t = DEFAULT_GUIDING_SAMPLES)]
    pub samples: usize,
    /// Seed of the guiding samples.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Print the report as JSON.
    #[arg(long)]
    pub json: bool,
}

/// The report of `toptrack grasp --json`.
#[derive(Debug, Clone, serde::Serialize)]
pub struct GraspReport {
    /// Vertices of the exact polytope.
    pub vertices: usize,
    /// Its facets (rows of `F_c w ≤ g_c`, one per distinct plane).
    pub facets: usize,
    /// Candidate wrenches the hull was built from (`5ⁿ`).
    pub candidates: usize,
    /// Time to build the exact polytope \[ms\].
    pub build_ms: f64,
    /// The guided approximation, with `--grasp-vertices`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub approximation: Option<ApproximationReport>,
}

/// The guided approximation in `toptrack grasp --json`.
#[derive(Debug, Clone, serde::Serialize)]
pub struct ApproximationReport {
    /// The vertex budget asked for.
    pub budget: usize,
    /// Its vertices.
    pub vertices: usize,
    /// Its facets (rows).
    pub facets: usize,
    /// The fraction of the exact polytope's volume it covers.
    pub volume_fraction: f64,
    /// Realizable guiding samples and how many it covers.
    pub guiding_samples: usize,
    /// Guiding samples inside it.
    pub covered: usize,
    /// Time to build it \[ms\] (the volumes not included).
    pub build_ms: f64,
}

/// Run `toptrack grasp`.
pub fn run(args: &GraspArgs) -> Result<()> {
    crate::input::in_range("--samples", args.samples, 100..=1_000_000)?;
    if let Some(budget) = args.grasp_vertices {
        check_budget(budget)?;
    }
    let (grasp, label) = match &args.grasp {
        Some(p) => (Grasp::load(p)?, p.display().to_string()),
        None => (
            Grasp::parse(THESIS_NOTEBOOK_TOML)?,
            "built-in thesis notebook".to_string(),
        ),
    };
    let t0 = std::time::Instant::now();
    let candidates = grasp.wrench_candidates().len();
    let exact = grasp.exact()?;
    let build_ms = t0.elapsed().as_secs_f64() * 1e3;
    let approximation = match args.grasp_vertices {
        None => None,
        Some(budget) => {
            let t0 = std::time::Instant::now();
            let a = grasp.approximate(&exact, budget, args.samples, args.seed)?;
            let build_ms = t0.elapsed().as_secs_f64() * 1e3;
            let fraction = a.polytope.volume()? / exact.volume()?;
            Some(ApproximationReport {
                budget,
                vertices: a.polytope.vertices.len(),
                facets: a.polytope.facets.len(),
                volume_fraction: fraction,
                guiding_samples: a.guiding_samples,
                covered: a.covered,
                build_ms,
            })
        }
    };
    let report = GraspReport {
        vertices: exact.vertices.len(),
        facets: exact.facets.len(),
        candidates,
        build_ms,
        approximation,
    };
    if args.json {
        println!("{}", serde_json::to_string(&report)?);
    } else {
        println!(
            "{label}: exact wrench polytope: {} vertices, {} facets (from {} candidate \
             wrenches, {:.0} ms)",
            report.vertices, report.facets, report.candidates, report.build_ms
        );
        if let Some(a) = &report.approximation {
            println!(
                "  guided approximation (≤ {} vertices): {} vertices, {} facets, {:.1} % of the \
                 exact volume, covers {} of {} guiding samples ({:.0} ms)",
                a.budget,
                a.vertices,
                a.facets,
                100.0 * a.volume_fraction,
                a.covered,
                a.guiding_samples,
                a.build_ms
            );
        }
    }
    Ok(())
}
