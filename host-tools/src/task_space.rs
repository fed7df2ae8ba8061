//! Task-space limits from the command line: `--frame-speed LINK:OFFSET:V` (m/s) and
//! `--frame-accel LINK:OFFSET:A` (m/s²) on a frame fixed to a URDF link, at `OFFSET` (`x,y,z`
//! in the link's frame, metres).
//!
//! The speed limit `‖v‖ ≤ V` is a first-order row of the core
//! ([`toptrack_core::topp::task_space::FrameSpeedLimit`]). The acceleration limit `‖a‖ ≤ A`,
//! a ball, is approximated from inside by a polytope whose facets are tangent-plane rows
//! `n_k · a ≤ A / ρ` ([`BallPolytope`]), general rows of the core
//! ([`toptrack_core::topp::task_space::acceleration_vector`]): every acceleration it admits
//! is within the ball, and it admits every acceleration up to `A / ρ` in any direction, so it
//! is conservative by at most `1 − 1/ρ` of the limit — the stated error.

use anyhow::Result;
use toptrack_core::dynamics::{FrameRef, Robot, Vec3};
use toptrack_core::path::PathPoint;
use toptrack_core::topp::general::VECTOR_DIM;
use toptrack_core::topp::task_space::{FrameSpeedLimit, acceleration_normal, acceleration_vector};
use toptrack_core::topp::{Gridpoint, Polytopes, VectorCoefficients};

use crate::grasp::GraspRows;
use crate::input::{bad, ensure_input};
use crate::urdf::{LinkFrame, UrdfChain};

/// The acceleration polytope's largest conservative error when nothing else is asked
/// (`--frame-accel-error`): 2 % of the limit, 162 facets (frequency 4, error 1.78 %; 1 %
/// takes 362 facets, 0.5 % 812: the error falls as about 0.7/f² with `10 f² + 2` facets).
pub const DEFAULT_BALL_ERROR: f64 = 0.02;

/// The range of `--frame-accel-error`: from the 12-facet icosahedron (20.5 %) to 0.5 %.
pub const BALL_ERROR_RANGE: (f64, f64) = (0.005, 0.25);

/// Largest speed or acceleration limit accepted (m/s, m/s²): far above any arm's, finite.
pub const MAX_FRAME_LIMIT: f64 = 1e4;

/// One `LINK:OFFSET:VALUE` from the command line, resolved on a robot.
#[derive(Debug, Clone, PartialEq)]
pub struct FrameLimit {
    /// The option as given, for messages and reports.
    pub spec: String,
    /// The frame on the robot's chain.
    pub frame: FrameRef,
    /// The limit (m/s or m/s²).
    pub max: f64,
}

/// Parse `LINK:OFFSET:VALUE` of option `flag` on `chain`: LINK a URDF link that moves (fixed
/// links are placed through their fixed joints), OFFSET `x,y,z` in that link's frame (m),
/// VALUE finite and in `(0, MAX_FRAME_LIMIT]`.
pub fn parse_frame_limit(flag: &str, spec: &str, chain: &UrdfChain) -> Result<FrameLimit> {
    let parts: Vec<&str> = spec.split(':').collect();
    ensure_input!(
        parts.len() == 3,
        "--{flag} {spec}: expected LINK:OFFSET:VALUE, e.g. Flange:0,0,0.05:2.0 (OFFSET x,y,z in \
         metres in the link's frame)"
    );
    let (link, offset, value) = (parts[0], parts[1], parts[2]);
    let xyz: Vec<f64> = offset
        .split(',')
        .map(|v| v.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|_| {
            bad(format!(
                "--{flag} {spec}: OFFSET {offset:?} is not x,y,z in metres"
            ))
        })?;
    ensure_input!(
        xyz.len() == 3 && xyz.iter().all(|v| v.is_finite() && v.abs() <= 10.0),
        "--{flag} {spec}: OFFSET {offset:?} must be three finite numbers x,y,z in [-10, 10] m"
    );
    let max: f64 = value
        .trim()
        .parse()
        .map_err(|_| bad(format!("--{flag} {spec}: VALUE {value:?} is not a number")))?;
    ensure_input!(
        max.is_finite() && max > 0.0 && max <= MAX_FRAME_LIMIT,
        "--{flag} {spec}: VALUE = {max} is outside (0, {MAX_FRAME_LIMIT}]"
    );
    let (body, placed) = moving_link(chain, link, &format!("--{flag} {spec}"))?;
    let offset = placed
        .placement
        .point_to_parent(Vec3([xyz[0], xyz[1], xyz[2]]));
    Ok(FrameLimit {
        spec: spec.to_string(),
        frame: FrameRef { link: body, offset },
        max,
    })
}

/// The URDF link `link` of `chain` and the moving joint whose body carries it; errors (bad
/// input, prefixed with `what`) name the links when there is no such link, and say so when it
/// is fixed to the base.
pub fn moving_link<'c>(
    chain: &'c UrdfChain,
    link: &str,
    what: &str,
) -> Result<(usize, &'c LinkFrame)> {
    let Some(placed) = chain.frames.iter().find(|f| f.name == link) else {
        let names: Vec<&str> = chain.frames.iter().map(|f| f.name.as_str()).collect();
        return Err(bad(format!(
            "{what}: the robot has no link {link:?}; its links are {}",
            names.join(", ")
        )));
    };
    let Some(body) = placed.body else {
        return Err(bad(format!(
            "{what}: link {link:?} is fixed to the base and never moves; name a link the joints \
             move"
        )));
    };
    Ok((body, placed))
}

/// A polytope inside the unit ball: rows `n_k · a ≤ 1 / ρ` with unit normals `n_k` at the
/// vertices of a geodesic sphere (an icosahedron, each face cut into `f²` triangles, vertices
/// projected onto the sphere), scaled so that it touches the ball from inside.
///
/// **Why the scale is exact.** The vertices of `{a : n_k · a ≤ 1}` are the polar points
/// `m / d` of the facets of the normals' convex hull (plane `m · a = d`, `|m| = 1`). The
/// geodesic triangles are those facets if every normal lies on the origin's side of every
/// triangle's plane, which is checked when the polytope is built (so the triangulation is
/// the hull, not assumed to be); then `ρ = max 1/d` is the largest norm of a vertex, and
/// dividing the offsets by it puts the polytope inside the unit ball, touching it there.
/// It contains the ball of radius `1/ρ`.
#[derive(Debug, Clone, PartialEq)]
pub struct BallPolytope {
    /// Unit normals.
    pub normals: Vec<[f64; 3]>,
    /// `ρ ≥ 1`: the offsets are `1/ρ`.
    pub rho: f64,
}

impl BallPolytope {
    /// The stated error: the polytope admits at least `1 − error` of the limit in every
    /// direction (and never more than the limit).
    pub fn error(&self) -> f64 {
        1.0 - 1.0 / self.rho
    }

    /// The geodesic polytope of frequency `f ≥ 1` (`10 f² + 2` facets).
    pub fn geodesic(f: usize) -> Result<Self> {
        let (points, triangles) = geodesic_sphere(f.max(1));
        let mut rho: f64 = 1.0;
        for [i, j, k] in triangles {
            let (p, q, r) = (points[i], points[j], points[k]);
            let mut m = (q - p).cross(r - p);
            let norm = m.dot(m).sqrt();
            anyhow::ensure!(norm > 0.0, "geodesic sphere {f}: a degenerate triangle");
            m = m * (1.0 / norm);
            let mut d = m.dot(p);
            if d < 0.0 {
                (m, d) = (m * -1.0, -d);
            }
            anyhow::ensure!(
                d > 0.0,
                "geodesic sphere {f}: a triangle through the centre"
            );
            let vertex = m * (1.0 / d);
            let outside = points.iter().any(|n| n.dot(vertex) > 1.0 + 1e-12);
            anyhow::ensure!(
                !outside,
                "geodesic sphere {f}: a triangle is not a facet of the hull"
            );
            rho = rho.max(1.0 / d);
        }
        Ok(BallPolytope {
            normals: points.iter().map(|p| p.0).collect(),
            rho,
        })
    }

    /// The coarsest geodesic polytope whose [error](Self::error) is at most `error`, in
    /// [`BALL_ERROR_RANGE`] (`--frame-accel-error`).
    pub fn with_error(error: f64) -> Result<Self> {
        let (lo, hi) = BALL_ERROR_RANGE;
        crate::input::finite_in("--frame-accel-error", error, lo, hi, "")?;
        for f in 1..=16 {
            let p = Self::geodesic(f)?;
            if p.error() <= error {
                return Ok(p);
            }
        }
        Err(bad(format!(
            "no geodesic polytope up to 2562 facets approximates the ball to {error}"
        )))
    }
}

/// The vertices (unit vectors) and triangles of the geodesic sphere of frequency `f`.
fn geodesic_sphere(f: usize) -> (Vec<Vec3>, Vec<[usize; 3]>) {
    let t = (1.0 + 5f64.sqrt()) / 2.0;
    let ico = [
        [-1.0, t, 0.0],
        [1.0, t, 0.0],
        [-1.0, -t, 0.0],
        [1.0, -t, 0.0],
        [0.0, -1.0, t],
        [0.0, 1.0, t],
        [0.0, -1.0, -t],
        [0.0, 1.0, -t],
        [t, 0.0, -1.0],
        [t, 0.0, 1.0],
        [-t, 0.0, -1.0],
        [-t, 0.0, 1.0],
    ]
    .map(Vec3);
    let faces = [
        [0, 11, 5],
        [0, 5, 1],
        [0, 1, 7],
        [0, 7, 10],
        [0, 10, 11],
        [1, 5, 9],
        [5, 11, 4],
        [11, 10, 2],
        [10, 7, 6],
        [7, 1, 8],
        [3, 9, 4],
        [3, 4, 2],
        [3, 2, 6],
        [3, 6, 8],
        [3, 8, 9],
        [4, 9, 5],
        [2, 4, 11],
        [6, 2, 10],
        [8, 6, 7],
        [9, 8, 1],
    ];
    let mut points: Vec<Vec3> = Vec::new();
    let mut index = std::collections::HashMap::new();
    let mut id = |p: Vec3, points: &mut Vec<Vec3>| {
        let u = p * (1.0 / p.dot(p).sqrt());
        // Points shared by two faces are computed from the same two corners: equal to
        // rounding, merged at 1e-9.
        let key = u.0.map(|c| (c * 1e9).round() as i64);
        *index.entry(key).or_insert_with(|| {
            points.push(u);
            points.len() - 1
        })
    };
    let mut triangles = Vec::new();
    for [a, b, c] in faces {
        let (a, b, c) = (ico[a], ico[b], ico[c]);
        let at = |i: usize, j: usize| {
            let k = f - i - j;
            (a * i as f64 + b * j as f64 + c * k as f64) * (1.0 / f as f64)
        };
        let mut grid = vec![vec![0usize; f + 1]; f + 1];
        for (i, row) in grid.iter_mut().enumerate() {
            for (j, slot) in row.iter_mut().take(f + 1 - i).enumerate() {
                *slot = id(at(i, j), &mut points);
            }
        }
        for i in 0..f {
            for j in 0..f - i {
                triangles.push([grid[i][j], grid[i + 1][j], grid[i][j + 1]]);
                if i + j + 2 <= f {
                    triangles.push([grid[i + 1][j], grid[i + 1][j + 1], grid[i][j + 1]]);
                }
            }
        }
    }
    (points, triangles)
}

/// The task-space limits of one problem on one robot (its kinematics; the dynamics, if any,
/// are the problem's).
#[derive(Debug, Clone)]
pub struct TaskSpace<const D: usize> {
    robot: Robot<D>,
    /// `--frame-speed` limits.
    pub speeds: Vec<FrameLimit>,
    /// `--frame-accel` limits.
    pub accelerations: Vec<FrameLimit>,
    /// The polytope of every acceleration limit.
    pub ball: BallPolytope,
    /// A suction-cup grasp's rows (`--grasp`), after the acceleration limits'.
    pub grasp: Option<GraspRows>,
    /// The general rows' limits: `A/ρ` for each acceleration limit's facets, in order, then
    /// the grasp's facet offsets.
    limits: Vec<f64>,
    /// Their normals: each acceleration limit's facets (a linear acceleration's three
    /// components), then the grasp's (a wrench).
    normals: Vec<[f64; VECTOR_DIM]>,
    /// Where each vector's rows end: one vector per acceleration limit, then the grasp's.
    vector_ends: Vec<usize>,
    /// The limits the pruning tests the rows against ([`TaskSpace::pruned_for_scale`]), or
    /// `None` for their own.
    prune_limits: Option<Vec<f64>>,
}

impl<const D: usize> TaskSpace<D> {
    /// The limits on `robot`, each acceleration limit by the polytope `ball`, and a grasp.
    pub fn new(
        robot: Robot<D>,
        speeds: Vec<FrameLimit>,
        accelerations: Vec<FrameLimit>,
        ball: BallPolytope,
        grasp: Option<GraspRows>,
    ) -> Self {
        let mut limits: Vec<f64> = accelerations
            .iter()
            .flat_map(|a| std::iter::repeat_n(a.max / ball.rho, ball.normals.len()))
            .collect();
        let mut normals: Vec<[f64; VECTOR_DIM]> = Vec::with_capacity(limits.len());
        let mut vector_ends = Vec::new();
        for _ in &accelerations {
            normals.extend(ball.normals.iter().map(|&n| acceleration_normal(n)));
            vector_ends.push(normals.len());
        }
        if let Some(g) = &grasp {
            limits.extend(g.limits());
            normals.extend(g.facets.iter().map(|f| f.normal));
            vector_ends.push(normals.len());
        }
        TaskSpace {
            robot,
            speeds,
            accelerations,
            ball,
            grasp,
            limits,
            normals,
            vector_ends,
            prune_limits: None,
        }
    }

    /// The same rows, each pruned against its limit scaled by `factor` where that is tighter
    /// (`min(g, factor·g)`; `toptrack_core::topp::general::Pruning::limit`): a solve's stage
    /// rows then hold, shifted, those of the polytopes scaled by `factor` too (the robust
    /// sets' margin, [`crate::problem::Solution::general_stages_scaled`]), and the solve keeps a
    /// few more rows (those its own limits imply and the scaled ones do not).
    pub fn pruned_for_scale(mut self, factor: f64) -> Self {
        self.prune_limits = Some(self.limits.iter().map(|&g| g.min(factor * g)).collect());
        self
    }

    /// The limits the pruning tests the rows against, when not their own.
    pub fn prune_limits(&self) -> Option<&[f64]> {
        self.prune_limits.as_deref()
    }

    /// The general rows' polytopes: each acceleration limit's, then the grasp's.
    pub fn polytopes(&self) -> Polytopes<'_> {
        Polytopes {
            normals: &self.normals,
            limit: &self.limits,
            vector_ends: &self.vector_ends,
        }
    }

    /// The general rows' limits (one per row).
    pub fn general_limits(&self) -> &[f64] {
        &self.limits
    }

    /// The first-order rows of the speed limits into `gp.w[first..]` and `gp.x_max`.
    pub fn fill_first_order<const R: usize>(
        &self,
        pt: &PathPoint<D>,
        first: usize,
        gp: &mut Gridpoint<R>,
    ) {
        for (f, limit) in self.speeds.iter().enumerate() {
            let Ok(c) = self.robot.frame_path_coefficients(limit.frame, pt) else {
                continue;
            };
            let w = FrameSpeedLimit {
                frame: limit.frame,
                max: limit.max,
            }
            .row(&c);
            if let Some(slot) = gp.w.get_mut(first + f) {
                *slot = w;
            }
            if w > 0.0 {
                gp.x_max = gp.x_max.min(1.0 / w);
            }
        }
    }

    /// The general rows' vectors at `pt` into `out` (one per vector of
    /// [`TaskSpace::polytopes`]); NaN for a frame that cannot be evaluated (the solve then
    /// refuses the rows).
    pub fn fill_general(&self, pt: &PathPoint<D>, out: &mut [VectorCoefficients]) {
        let (accel, grasp) = out.split_at_mut(self.accelerations.len().min(out.len()));
        if let (Some(g), Some(o)) = (&self.grasp, grasp.first_mut()) {
            *o = g.vector(&self.robot, pt);
        }
        for (limit, o) in self.accelerations.iter().zip(accel) {
            *o = match self.robot.frame_path_coefficients(limit.frame, pt) {
                Ok(c) => acceleration_vector(&c),
                Err(_) => VectorCoefficients {
                    a: [f64::NAN; VECTOR_DIM],
                    ..VectorCoefficients::ZERO
                },
            };
        }
    }

    /// The largest `‖v‖/V` and `‖a‖/A` of every limit at the state `(q, q̇, q̈)` (the norms
    /// themselves, not the polytope: ≤ 1 wherever the polytope rows hold), and the grasp's
    /// largest row ratio.
    pub fn ratio_at(&self, q: &[f64; D], qd: &[f64; D], qdd: &[f64; D]) -> f64 {
        let mut ratio: f64 = self
            .grasp
            .as_ref()
            .map_or(0.0, |g| g.ratio_at(&self.robot, q, qd, qdd));
        let norm = |v: Vec3| v.dot(v).sqrt();
        for l in &self.speeds {
            if let Ok(m) = self.robot.frame_motion(l.frame, q, qd, qdd) {
                ratio = ratio.max(norm(m.velocity.lin) / l.max);
            }
        }
        for l in &self.accelerations {
            if let Ok(m) = self.robot.frame_motion(l.frame, q, qd, qdd) {
                ratio = ratio.max(norm(m.acceleration.lin) / l.max);
            }
        }
        ratio
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn the_geodesic_polytope_lies_in_the_ball_and_contains_the_stated_fraction_of_it() {
        let mut last = f64::INFINITY;
        for f in 1..=6 {
            let p = BallPolytope::geodesic(f).unwrap();
            assert_eq!(p.normals.len(), 10 * f * f + 2);
            assert!(p.error() < last, "frequency {f}: {} ≥ {last}", p.error());
            last = p.error();
            // Brute force: along many directions, the polytope's extent 1/(ρ max_k n_k·d)
            // is ≤ 1 (inside the ball) and ≥ 1 − error.
            let mut seed = 7u64;
            let mut next = || {
                seed = seed
                    .wrapping_mul(6_364_136_223_846_793_005)
                    .wrapping_add(1_442_695_040_888_963_407);
                (seed >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
            };
            let (mut lo, mut hi) = (f64::INFINITY, 0.0_f64);
            for _ in 0..20_000 {
                let d = Vec3([next(), next(), next()]);
                let d = d * (1.0 / d.dot(d).sqrt());
                let support = p
                    .normals
                    .iter()
                    .map(|n| Vec3(*n).dot(d))
                    .fold(f64::NEG_INFINITY, f64::max);
                let extent = 1.0 / (p.rho * support);
                lo = lo.min(extent);
                hi = hi.max(extent);
            }
            assert!(hi <= 1.0 + 1e-12, "frequency {f}: extent {hi} > 1");
            assert!(lo >= 1.0 - p.error() - 1e-12, "frequency {f}: extent {lo}");
            // The bound is tight: some direction comes close to the ball.
            assert!(hi > 1.0 - 0.2 * p.error(), "frequency {f}: {hi}");
        }
        let default = BallPolytope::with_error(DEFAULT_BALL_ERROR).unwrap();
        assert!(default.error() <= DEFAULT_BALL_ERROR && default.normals.len() == 162);
    }
}
