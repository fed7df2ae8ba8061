//! `toptrack experiment pick-place`: the thesis's suction-cup experiment (Ch. 4 §4.4, Table
//! 4.1) reproduced in simulation on the Denso VS-060.
//!
//! Each of `--paths` seeded paths carries the cup from a pick pose to a place pose, cup facing
//! down, in two workspace regions on either side of the robot ([`PICK_REGION`],
//! [`PLACE_REGION`]), through a via point [`VIA_HEIGHT_M`] above each: four joint-space
//! waypoints (by inverse kinematics, [`inverse_kinematics`]) and a not-a-knot spline through
//! them, written as a path file and read back as `solve --path` reads it. Each path is retimed
//! three ways, N = 100 stages, first-order interpolation, limits in continuous time:
//! (a) the joint velocity limits of the URDF and the acceleration limits of the robot's `.dae`
//! ([`DENSO_ACCELERATION_LIMITS`]) only; (b) those and the exact grasp rows; (c) those and the
//! grasp rows of the thesis's guided approximation (60 vertices). Every trajectory is sampled
//! every 0.1 ms and the largest ratio of the **exact** grasp rows along it reported: above 1
//! the object slips, twists or falls. The thesis's Table 4.1: without the constraint 4 of 20
//! paths ran without slip, with it 20 of 20, 0–40 % longer (mean 22.7 %).

use std::path::PathBuf;

use anyhow::{Context, Result};
use serde::Serialize;
use toptrack_core::dynamics::{FrameRef, Robot};
use toptrack_core::topp::{JointBounds, JointConstraints, Scheme};
use toptrack_rt::sim::SplitMix64;

use crate::grasp::{DEFAULT_GUIDING_SAMPLES, Grasp, GraspRows, THESIS_NOTEBOOK_TOML};
use crate::input::ensure_input;
use crate::pathfile::PathFile;
use crate::problem::{LimitsAt, Problem};
use crate::task_space::{BallPolytope, DEFAULT_BALL_ERROR, TaskSpace};

/// The joint acceleration limits of the Denso VS-060's `.dae` \[rad/s²\] (listed in the
/// shipped URDF's comments).
pub const DENSO_ACCELERATION_LIMITS: [f64; 6] = [
    19.73356518767389,
    16.84469620977287,
    20.70885517368832,
    20.96646577128268,
    23.72286425895733,
    33.51032163829112,
];

/// Pick poses: the cup's origin in the box `x, y, z` \[m\] of the base frame.
pub const PICK_REGION: [[f64; 2]; 3] = [[0.30, 0.45], [-0.35, -0.15], [0.05, 0.20]];
/// Place poses: the mirror of [`PICK_REGION`] across the base's x–z plane.
pub const PLACE_REGION: [[f64; 2]; 3] = [[0.30, 0.45], [0.15, 0.35], [0.05, 0.20]];
/// The via points' height above the pick and place poses \[m\].
pub const VIA_HEIGHT_M: f64 = 0.15;
/// The guided approximation's vertex budget (the thesis's).
pub const THESIS_APPROX_VERTICES: usize = 60;
/// Stages of every retiming.
pub const N_STAGES: usize = 100;
/// Sampling period of the grasp check \[s\].
pub const CHECK_DT_S: f64 = 1e-4;

/// The experiment scenarios.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum Scenario {
    /// The thesis's pick-and-place paths (Table 4.1).
    PickPlace,
}

/// Arguments of `toptrack experiment`.
#[derive(clap::Args, Debug)]
pub struct ExperimentArgs {
    /// The experiment.
    #[arg(value_enum)]
    pub scenario: Scenario,
    /// Paths, in [1, 200].
    #[arg(long, default_value_t = 20)]
    pub paths: usize,
    /// Seed of the pick and place poses.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Grasp file (default: the thesis's cup and notebook).
    #[arg(long)]
    pub grasp: Option<PathBuf>,
    /// Plot the first path (joint speeds and the exact grasp-row ratio against time, with the
    /// grasp rows and without) into this file (.svg or .png).
    #[arg(long)]
    pub plot: Option<PathBuf>,
    /// Print the report as JSON.
    #[arg(long)]
    pub json: bool,
}

/// One retimed trajectory sampled every 1 ms, for the plot.
#[derive(Debug, Clone, Default)]
pub struct Trace {
    /// Time \[s\].
    pub t: Vec<f64>,
    /// Joint velocities \[rad/s\].
    pub qd: Vec<[f64; 6]>,
    /// The exact grasp rows' largest ratio.
    pub ratio: Vec<f64>,
}

/// Samples of the check per plotted sample: 1 ms.
const PLOT_EVERY: usize = 10;

/// One path of the report.
#[derive(Debug, Clone, Serialize)]
pub struct PathReport {
    /// The joint-space waypoints (pick, above pick, above place, place).
    pub waypoints: Vec<Vec<f64>>,
    /// Duration with joint limits only \[s\].
    pub duration_no_grasp_s: f64,
    /// With the exact grasp rows \[s\].
    pub duration_exact_s: f64,
    /// With the approximation's rows \[s\].
    pub duration_approx_s: f64,
    /// The largest exact grasp-row ratio along each trajectory (> 1: the object slips).
    pub max_grasp_ratio_no_grasp: f64,
    /// With the exact rows.
    pub max_grasp_ratio_exact: f64,
    /// With the approximation's rows.
    pub max_grasp_ratio_approx: f64,
}

/// The grasp polytopes used.
#[derive(Debug, Clone, Serialize)]
pub struct GraspSummary {
    /// Facets of the exact polytope.
    pub facets: usize,
    /// Its vertices.
    pub vertices: usize,
    /// Facets of the approximation.
    pub approx_facets: usize,
    /// Its vertices.
    pub approx_vertices: usize,
}

/// The report of `toptrack experiment pick-place --json`.
#[derive(Debug, Clone, Serialize)]
pub struct ExperimentReport {
    /// Every path.
    pub paths: Vec<PathReport>,
    /// The polytopes.
    pub grasp: GraspSummary,
    /// The first path's trajectories without and with the exact grasp rows (for the plot).
    #[serde(skip)]
    pub first: [Trace; 2],
}

/// Joint angles putting the cup's origin at `target` with its z axis straight down (−z of the
/// base), from `seed`: damped Gauss–Newton on the position and axis errors, Jacobian by
/// central differences of the forward kinematics (a host-side tool, not a control loop).
/// `None` when it does not converge to 1e-9 m and 1e-9 rad or leaves the joint limits.
pub fn inverse_kinematics(
    robot: &Robot<6>,
    frame: FrameRef,
    target: [f64; 3],
    seed: [f64; 6],
) -> Option<[f64; 6]> {
    let residual = |q: &[f64; 6]| -> Option<[f64; 6]> {
        let m = robot.frame_motion(frame, q, &[0.0; 6], &[0.0; 6]).ok()?;
        let r = m.rotation.0;
        let p = m.position.0;
        Some([
            p[0] - target[0],
            p[1] - target[1],
            p[2] - target[2],
            r[0][2],
            r[1][2],
            r[2][2] + 1.0,
        ])
    };
    let limits = robot.limits();
    let mut q = seed;
    for _ in 0..100 {
        let r = residual(&q)?;
        let norm = r.iter().map(|v| v * v).sum::<f64>().sqrt();
        if norm < 1e-9 {
            let inside = (0..6).all(|j| q[j] >= limits[j].lower && q[j] <= limits[j].upper);
            return inside.then_some(q);
        }
        let h = 1e-6;
        let mut jac = [[0.0; 6]; 6];
        for k in 0..6 {
            let (mut a, mut b) = (q, q);
            a[k] += h;
            b[k] -= h;
            let (ra, rb) = (residual(&a)?, residual(&b)?);
            for i in 0..6 {
                jac[i][k] = (ra[i] - rb[i]) / (2.0 * h);
            }
        }
        // (JᵀJ + λ) dq = −Jᵀ r
        let mut a = [[0.0; 6]; 6];
        let mut rhs = [0.0; 6];
        for i in 0..6 {
            for k in 0..6 {
                a[i][k] = (0..6).map(|l| jac[l][i] * jac[l][k]).sum::<f64>()
                    + if i == k { 1e-9 } else { 0.0 };
            }
            rhs[i] = -(0..6).map(|l| jac[l][i] * r[l]).sum::<f64>();
        }
        let dq = solve6(a, rhs)?;
        let step = dq.iter().map(|v| v * v).sum::<f64>().sqrt();
        let scale = if step > 0.3 { 0.3 / step } else { 1.0 };
        for k in 0..6 {
            q[k] += scale * dq[k];
        }
    }
    None
}

/// `A x = b` by Gaussian elimination with partial pivoting; `None` when singular.
fn solve6(mut a: [[f64; 6]; 6], mut b: [f64; 6]) -> Option<[f64; 6]> {
    for col in 0..6 {
        let pivot = (col..6).max_by(|&i, &j| a[i][col].abs().total_cmp(&a[j][col].abs()))?;
        if a[pivot][col].abs() < 1e-300 {
            return None;
        }
        a.swap(pivot, col);
        b.swap(pivot, col);
        let (head, tail) = a.split_at_mut(col + 1);
        let p = head[col];
        for (r, row) in tail.iter_mut().enumerate() {
            let f = row[col] / p[col];
            for (x, y) in row.iter_mut().zip(&p).skip(col) {
                *x -= f * y;
            }
            b[col + 1 + r] -= f * b[col];
        }
    }
    let mut x = [0.0; 6];
    for i in (0..6).rev() {
        let rest: f64 = (i + 1..6).map(|k| a[i][k] * x[k]).sum();
        x[i] = (b[i] - rest) / a[i][i];
    }
    Some(x)
}

/// The IK seed for a pose on side `y` of the base: the arm reaching forward and down, the
/// flange pointing down.
fn seed_for(y: f64) -> [f64; 6] {
    [y.signum() * 0.6, 0.5, 1.3, 0.0, 1.3, 0.0]
}

/// A uniform point of `region`.
fn draw(rng: &mut SplitMix64, region: &[[f64; 2]; 3]) -> [f64; 3] {
    core::array::from_fn(|k| region[k][0] + (region[k][1] - region[k][0]) * rng.unit())
}

/// The four waypoints of one path drawn with `rng` (module docs), or `None` when a pose has
/// no inverse kinematics solution inside the joint limits.
fn draw_waypoints(
    robot: &Robot<6>,
    frame: FrameRef,
    rng: &mut SplitMix64,
) -> Option<Vec<[f64; 6]>> {
    let pick = draw(rng, &PICK_REGION);
    let place = draw(rng, &PLACE_REGION);
    let above = |p: [f64; 3]| [p[0], p[1], p[2] + VIA_HEIGHT_M];
    let q_pick = inverse_kinematics(robot, frame, pick, seed_for(pick[1]))?;
    let q_above_pick = inverse_kinematics(robot, frame, above(pick), q_pick)?;
    let q_place = inverse_kinematics(robot, frame, place, seed_for(place[1]))?;
    let q_above_place = inverse_kinematics(robot, frame, above(place), q_place)?;
    Some(vec![q_pick, q_above_pick, q_above_place, q_place])
}

/// The path file of `waypoints` (what `solve --path` reads).
pub fn path_toml(name: &str, waypoints: &[[f64; 6]]) -> String {
    let rows: Vec<String> = waypoints
        .iter()
        .map(|w| {
            let v: Vec<String> = w.iter().map(|x| format!("{x:?}")).collect();
            format!("    [{}],", v.join(", "))
        })
        .collect();
    format!(
        "name = \"{name}\"\n\n[spline]\nend = \"not-a-knot\"\nwaypoints = [\n{}\n]\n\n[motion]\n\
         sd_start = 0.0\nsd_end = 0.0\n",
        rows.join("\n")
    )
}

/// The problem of one retime: `path` on [`N_STAGES`] stages, interpolation, the URDF's joint
/// velocities and [`DENSO_ACCELERATION_LIMITS`], and, if given, the grasp rows (what the
/// benchmarks and tests of the retime solve too).
pub fn retime_problem(
    robot: &Robot<6>,
    path: &PathFile,
    grasp: Option<&GraspRows>,
) -> Result<Problem<6, 12>> {
    let urdf = robot.limits();
    let limits = JointConstraints {
        velocity: JointBounds::symmetric(core::array::from_fn(|j| urdf[j].velocity)),
        acceleration: Some(JointBounds::symmetric(DENSO_ACCELERATION_LIMITS)),
        torque: None,
    };
    let mut problem = Problem::<6, 12>::for_robot(
        robot.clone(),
        6,
        path,
        N_STAGES,
        Scheme::Interpolation,
        limits,
    )?;
    if let Some(g) = grasp {
        let ball = BallPolytope::with_error(DEFAULT_BALL_ERROR)?;
        let task = TaskSpace::new(robot.clone(), Vec::new(), Vec::new(), ball, Some(g.clone()));
        problem = problem.with_task_space(task)?;
    }
    Ok(problem)
}

/// Retime `path` under the joint limits and, if given, the grasp rows; the duration, the
/// largest exact grasp-row ratio sampled every [`CHECK_DT_S`], and the trajectory every 1 ms.
fn retime(
    robot: &Robot<6>,
    path: &PathFile,
    grasp: Option<&GraspRows>,
    exact: &GraspRows,
) -> Result<(f64, f64, Trace)> {
    let problem = retime_problem(robot, path, grasp)?;
    let sol = problem.solve_with(LimitsAt::Continuous)?;
    let mut ratio: f64 = 0.0;
    let mut trace = Trace::default();
    for (i, smp) in problem.sampler(&sol, CHECK_DT_S)?.enumerate() {
        let r = exact.ratio_at(robot, &smp.q, &smp.qd, &smp.qdd);
        ratio = ratio.max(r);
        if i % PLOT_EVERY == 0 {
            trace.t.push(smp.t);
            trace.qd.push(smp.qd);
            trace.ratio.push(r);
        }
    }
    Ok((sol.duration, ratio, trace))
}

/// Run the experiment (module docs).
pub fn experiment(grasp: &Grasp, paths: usize, seed: u64) -> Result<ExperimentReport> {
    let chain = crate::urdf::parse_str(crate::defaults::ROBOT_URDF)?;
    let robot = chain
        .robot::<6>([0.0, 0.0, -9.81])
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    let exact = grasp.exact()?;
    let approx = grasp
        .approximate(
            &exact,
            THESIS_APPROX_VERTICES,
            DEFAULT_GUIDING_SAMPLES,
            seed,
        )?
        .polytope;
    let g = robot.gravity_vector();
    let exact_rows = GraspRows::new(grasp, &chain, &exact, g)?;
    let approx_rows = GraspRows::new(grasp, &chain, &approx, g)?;
    let frame = grasp.frame_on(&chain, [0.0; 3])?;
    let mut rng = SplitMix64::new(seed);
    let mut out = Vec::with_capacity(paths);
    let mut first = [Trace::default(), Trace::default()];
    let mut attempts = 0;
    while out.len() < paths {
        attempts += 1;
        ensure_input!(
            attempts <= 50 * paths,
            "no inverse kinematics solutions for the pick and place regions"
        );
        let Some(waypoints) = draw_waypoints(&robot, frame, &mut rng) else {
            continue;
        };
        let name = format!("pick-place-{}", out.len() + 1);
        let path = PathFile::parse(&path_toml(&name, &waypoints))
            .with_context(|| format!("path {name}"))?;
        eprintln!("experiment: path {} of {paths}", out.len() + 1);
        let (t_free, r_free, trace_free) = retime(&robot, &path, None, &exact_rows)?;
        let (t_exact, r_exact, trace_exact) =
            retime(&robot, &path, Some(&exact_rows), &exact_rows)?;
        let (t_approx, r_approx, _) = retime(&robot, &path, Some(&approx_rows), &exact_rows)?;
        if out.is_empty() {
            first = [trace_free, trace_exact];
        }
        out.push(PathReport {
            waypoints: waypoints.iter().map(|w| w.to_vec()).collect(),
            duration_no_grasp_s: t_free,
            duration_exact_s: t_exact,
            duration_approx_s: t_approx,
            max_grasp_ratio_no_grasp: r_free,
            max_grasp_ratio_exact: r_exact,
            max_grasp_ratio_approx: r_approx,
        });
    }
    Ok(ExperimentReport {
        paths: out,
        grasp: GraspSummary {
            facets: exact.facets.len(),
            vertices: exact.vertices.len(),
            approx_facets: approx.facets.len(),
            approx_vertices: approx.vertices.len(),
        },
        first,
    })
}

/// Run `toptrack experiment`.
pub fn run(args: &ExperimentArgs) -> Result<()> {
    let Scenario::PickPlace = args.scenario;
    crate::input::in_range("--paths", args.paths, 1..=200)?;
    let grasp = match &args.grasp {
        Some(p) => Grasp::load(p)?,
        None => Grasp::parse(THESIS_NOTEBOOK_TOML)?,
    };
    let inputs: Vec<&std::path::Path> = args.grasp.iter().map(PathBuf::as_path).collect();
    let rules = crate::input::named_output("plot", &inputs);
    if let Some(file) = &args.plot {
        crate::plot::plot_format(file)?;
        crate::input::check_output(file, &rules)?;
    }
    let report = experiment(&grasp, args.paths, args.seed)?;
    if let Some(file) = &args.plot {
        crate::plot::plot_pick_place(file, &report.first, &rules)?;
    }
    if args.json {
        println!("{}", serde_json::to_string(&report)?);
        return Ok(());
    }
    println!(
        "pick-place, {} paths (seed {}); exact grasp {} facets, approximation {} facets",
        report.paths.len(),
        args.seed,
        report.grasp.facets,
        report.grasp.approx_facets
    );
    println!("  path   no grasp [s] (ratio)   exact [s] (ratio)   approx [s] (ratio)");
    for (i, p) in report.paths.iter().enumerate() {
        println!(
            "  {:>4}   {:.3} ({:.3})          {:.3} ({:.6})    {:.3} ({:.6})",
            i + 1,
            p.duration_no_grasp_s,
            p.max_grasp_ratio_no_grasp,
            p.duration_exact_s,
            p.max_grasp_ratio_exact,
            p.duration_approx_s,
            p.max_grasp_ratio_approx
        );
    }
    let ok = |r: f64| r <= 1.0 + toptrack_core::topp::CONTINUOUS_RATIO_EXCESS;
    let count = |f: fn(&PathReport) -> f64| report.paths.iter().filter(|p| ok(f(p))).count();
    let n = report.paths.len();
    let longer: Vec<f64> = report
        .paths
        .iter()
        .map(|p| p.duration_exact_s / p.duration_no_grasp_s - 1.0)
        .collect();
    let mean = longer.iter().sum::<f64>() / n as f64;
    println!(
        "  without slip: no grasp {}/{n}, exact {}/{n}, approx {}/{n}; exact vs no grasp: \
         {:+.1} % on average",
        count(|p| p.max_grasp_ratio_no_grasp),
        count(|p| p.max_grasp_ratio_exact),
        count(|p| p.max_grasp_ratio_approx),
        100.0 * mean
    );
    Ok(())
}
