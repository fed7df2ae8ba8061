//! General second-order rows and task-space limits (issue 18 item 2).
//!
//! * General rows that restate the joint acceleration limits give the profile the fixed rows
//!   give, on seeded random paths, both schemes, at the gridpoints and in continuous time: the
//!   stage LPs, the continuous check and the refinement treat both kinds alike.
//! * `--frame-speed` and `--frame-accel` on the three shipped robots hold in continuous time:
//!   the exported trajectory, sampled every 0.1 ms, keeps the frame's speed and acceleration
//!   norms within `1 +` [`tol::CONTINUOUS_RATIO_EXCESS`] of their limits, computed here from
//!   the exported q, q̇, q̈ (the acceleration also by finite differences of the frame's
//!   position, outside the planner's recursion), and the limits bind.

use std::path::PathBuf;

use serde_json::Value;
use toptrack_core::dynamics::{FrameRef, Robot, Vec3};
use toptrack_core::lp2d::Row;
use toptrack_core::path::Path as _;
use toptrack_core::topp::{
    self, GeneralRows, Gridpoint, Instance, Interval, JointBounds, JointConstraints, PathRows,
    Polytopes, RowBounds, RowSource, Scheme, VectorCoefficients,
};
use toptrack_tests::paths::{PathClass, random_path};
use toptrack_tests::rng::{Draw, SplitMix64};
use toptrack_tests::{models_dir, tolerances as tol};
use toptrack_tools::problem::{ContinuousStore, HostPath, LimitsAt, uniform_grid};
use toptrack_tools::solve::{Exports, RobotSolve, SchemeArg, SolveReport, solve_robot};
use toptrack_tools::task_space::{BallPolytope, DEFAULT_BALL_ERROR, parse_frame_limit};

const D: usize = 4;
const R: usize = 2 * D;

/// The joint acceleration limits of `limits` as general rows (`q̈_j ≤ hi_j`, `−q̈_j ≤ −lo_j`: a
/// box polytope on the vector `q̈ = p′ u + p″ x`), the rest (velocities) as fixed rows.
struct AccelerationAsGeneral<'a> {
    path: &'a HostPath<D>,
    velocity_only: JointConstraints<D>,
    limit: Vec<f64>,
    normals: Vec<[f64; topp::general::VECTOR_DIM]>,
    /// One vector.
    vector_ends: [usize; 1],
}

impl<'a> AccelerationAsGeneral<'a> {
    fn new(path: &'a HostPath<D>, limits: &JointConstraints<D>) -> Self {
        let acceleration = limits.acceleration.expect("acceleration limits");
        // The joints with limits (the padded ones have none).
        let joints = (0..D).filter(|&j| acceleration.hi[j].is_finite());
        let limit = joints
            .clone()
            .flat_map(|j| [acceleration.hi[j], -acceleration.lo[j]])
            .collect();
        let unit = |j: usize, sign: f64| core::array::from_fn(|i| if i == j { sign } else { 0.0 });
        let normals: Vec<_> = joints.flat_map(|j| [unit(j, 1.0), unit(j, -1.0)]).collect();
        AccelerationAsGeneral {
            path,
            velocity_only: JointConstraints {
                acceleration: None,
                ..*limits
            },
            limit,
            vector_ends: [normals.len()],
            normals,
        }
    }
}

impl RowSource<R> for AccelerationAsGeneral<'_> {
    fn fill(&self, s: f64, gp: &mut Gridpoint<R>) {
        gp.s = s;
        self.velocity_only
            .fill::<R, Robot<D>>(None, &self.path.eval(s), gp);
    }
    fn fill_left(&self, s: f64, gp: &mut Gridpoint<R>) {
        gp.s = s;
        self.velocity_only
            .fill::<R, Robot<D>>(None, &self.path.eval_left(s), gp);
    }
    fn breakpoints(&self) -> &[f64] {
        self.path.breakpoints()
    }
    fn general_polytopes(&self) -> Polytopes<'_> {
        Polytopes {
            normals: &self.normals,
            limit: &self.limit,
            vector_ends: &self.vector_ends,
        }
    }
    fn fill_general(&self, s: f64, left: bool, out: &mut [VectorCoefficients]) {
        let pt = if left {
            self.path.eval_left(s)
        } else {
            self.path.eval(s)
        };
        let mut w = VectorCoefficients::ZERO;
        w.a[..D].copy_from_slice(&pt.dq);
        w.b[..D].copy_from_slice(&pt.ddq);
        out[0] = w;
    }
}

/// `(s, x)` of a continuous solve of `source`, with room for every stage row.
fn continuous<S: RowSource<R>>(
    source: &S,
    s: &[f64],
    bounds: &RowBounds<R>,
    scheme: Scheme,
) -> Result<(Vec<f64>, Vec<f64>), topp::ToppError> {
    let m = source.general_polytopes().m();
    continuous_with(source, s, bounds, scheme, 4 * (8 * s.len() + 64) * m)
}

/// [`continuous`] with room for `stage_rows` of the general rows' stage rows.
fn continuous_with<S: RowSource<R>>(
    source: &S,
    s: &[f64],
    bounds: &RowBounds<R>,
    scheme: Scheme,
    stage_rows: usize,
) -> Result<(Vec<f64>, Vec<f64>), topp::ToppError> {
    let polytopes = source.general_polytopes();
    let capacity = 8 * s.len() + 64;
    let mut store =
        ContinuousStore::<R>::new(capacity, polytopes.m(), polytopes.vectors(), stage_rows);
    let mut buf = store.lend();
    let sol = topp::solve_continuous(
        source,
        s,
        bounds,
        scheme,
        Interval::point(0.0),
        Interval::point(0.0),
        &mut buf,
    )?;
    let n = sol.n_stages;
    let grid_s = buf.grid[..=n].iter().map(|g| g.s).collect();
    Ok((grid_s, buf.x[..=n].to_vec()))
}

/// `x` of a gridpoint-only solve of `source` on `s`.
fn at_gridpoints<S: RowSource<R>>(
    source: &S,
    s: &[f64],
    bounds: &RowBounds<R>,
    scheme: Scheme,
) -> Result<Vec<f64>, topp::ToppError> {
    let n = s.len() - 1;
    let mut grid = vec![Gridpoint::<R>::new(0.0); n + 1];
    for (gp, &si) in grid.iter_mut().zip(s) {
        source.fill(si, gp);
    }
    let polytopes = source.general_polytopes();
    let (m, nv) = (polytopes.m(), polytopes.vectors());
    let mut coef = vec![VectorCoefficients::ZERO; (n + 1) * nv];
    for (&si, out) in s.iter().zip(coef.chunks_mut(nv.max(1))) {
        source.fill_general(si, false, out);
    }
    let (mut rows, mut ends) = (vec![Row::ZERO; 2 * n * m], vec![0; n]);
    let mut keys = vec![0; rows.len()];
    let mut instance = Instance::new(&grid, bounds, scheme);
    if m > 0 {
        let general = GeneralRows {
            polytopes,
            grid: &coef,
            mid: &[],
            end: &[],
        };
        let prune = topp::general::Pruning {
            bounds,
            mid: &[],
            end: &[],
            limit: None,
        };
        instance = instance.with_general(topp::general::build_stages(
            &grid,
            &general,
            scheme,
            Some(prune),
            &mut rows,
            &mut keys,
            &mut ends,
        )?);
    }
    let (mut k, mut x, mut u) = (vec![Interval::ZERO; n + 1], vec![0.0; n + 1], vec![0.0; n]);
    topp::solve(
        &instance,
        Interval::point(0.0),
        Interval::point(0.0),
        &mut k,
        &mut x,
        &mut u,
    )?;
    Ok(x)
}

fn max_rel_diff(a: &[f64], b: &[f64]) -> f64 {
    let scale = a.iter().chain(b).fold(0.0_f64, |m, v| m.max(v.abs()));
    a.iter()
        .zip(b)
        .map(|(p, q)| (p - q).abs() / scale.max(f64::MIN_POSITIVE))
        .fold(0.0, f64::max)
}

#[test]
fn general_rows_restating_the_acceleration_limits_give_the_fixed_rows_profile() {
    let mut rng = SplitMix64::new(0x18_02);
    let cases = toptrack_tests::torture_cases(40);
    let mut compared = 0;
    for case in 0..cases {
        let dof = 2 + case % 3;
        let n = [20, 50, 80][case % 3];
        let path = random_path::<D>(PathClass::Spline, &mut rng, dof, n);
        let mut velocity = JointBounds::<D>::FREE;
        let mut acceleration = JointBounds::<D>::FREE;
        for j in 0..dof {
            velocity.hi[j] = rng.range(0.5, 3.0);
            velocity.lo[j] = -rng.range(0.5, 3.0);
            acceleration.hi[j] = rng.range(1.0, 8.0);
            acceleration.lo[j] = -rng.range(1.0, 8.0);
        }
        let fixed_limits = JointConstraints {
            velocity,
            acceleration: Some(acceleration),
            torque: None,
        };
        let fixed = PathRows::kinematic(&path, &fixed_limits);
        let general = AccelerationAsGeneral::new(&path, &fixed_limits);
        let fixed_bounds = fixed_limits.row_bounds::<R>().expect("rows fit");
        let general_bounds = RowBounds::<R>::FREE;
        let (s0, s1) = path.s_range();
        let s = uniform_grid(s0, s1, n);
        for scheme in [Scheme::Interpolation, Scheme::Collocation] {
            let tag = format!("case {case} ({dof} joints, N {n}, {scheme:?})");
            let a = at_gridpoints(&fixed, &s, &fixed_bounds, scheme);
            let b = at_gridpoints(&general, &s, &general_bounds, scheme);
            match (a, b) {
                (Ok(a), Ok(b)) => {
                    let d = max_rel_diff(&a, &b);
                    assert!(
                        d <= tol::GENERAL_ROWS_REL,
                        "{tag}, gridpoints: x differs by {d}"
                    );
                    compared += 1;
                }
                (Err(e), Err(f)) => assert_eq!(e, f, "{tag}, gridpoints"),
                (a, b) => panic!("{tag}, gridpoints: {a:?} vs {b:?}"),
            }
            let a = continuous(&fixed, &s, &fixed_bounds, scheme);
            let b = continuous(&general, &s, &general_bounds, scheme);
            match (a, b) {
                (Ok((sa, a)), Ok((sb, b))) => {
                    assert_eq!(sa, sb, "{tag}, continuous: the refined grids differ");
                    let d = max_rel_diff(&a, &b);
                    assert!(
                        d <= tol::GENERAL_ROWS_REL,
                        "{tag}, continuous: x differs by {d}"
                    );
                    compared += 1;
                }
                (Err(e), Err(f)) => assert_eq!(e, f, "{tag}, continuous"),
                (a, b) => panic!("{tag}, continuous: {a:?} vs {b:?}"),
            }
        }
    }
    assert!(
        compared >= cases * 3,
        "only {compared} of {} solves were feasible",
        cases * 4
    );
}

/// A continuous solve whose stage rows do not fit says how many it needs (more than it had),
/// and given that room each time it gets through (as `Problem::solve` does) to the profile of
/// one with room for all.
#[test]
fn too_few_stage_rows_are_refused_with_the_rows_needed() {
    let mut rng = SplitMix64::new(0x18_03);
    let path = random_path::<D>(PathClass::Spline, &mut rng, 3, 30);
    let mut velocity = JointBounds::<D>::FREE;
    let mut acceleration = JointBounds::<D>::FREE;
    for j in 0..3 {
        velocity.hi[j] = 2.0;
        velocity.lo[j] = -2.0;
        acceleration.hi[j] = 5.0;
        acceleration.lo[j] = -5.0;
    }
    let limits = JointConstraints {
        velocity,
        acceleration: Some(acceleration),
        torque: None,
    };
    let general = AccelerationAsGeneral::new(&path, &limits);
    let (s0, s1) = path.s_range();
    let s = uniform_grid(s0, s1, 30);
    let bounds = RowBounds::<R>::FREE;
    let scheme = Scheme::Interpolation;
    let mut room = 0;
    let mut refused = 0;
    let solved = loop {
        match continuous_with(&general, &s, &bounds, scheme, room) {
            Err(topp::ToppError::StageRowCapacity { rows, capacity }) => {
                assert_eq!(capacity, room);
                assert!(rows > room, "{rows} rows needed with room for {room}");
                room = rows;
                refused += 1;
                assert!(refused < 10, "still refused with room for {room}");
            }
            other => break other.expect("solves with room"),
        }
    };
    assert!(refused >= 1, "no room for stage rows must be refused");
    assert_eq!(
        solved,
        continuous(&general, &s, &bounds, scheme).expect("room")
    );
}

fn out_dir() -> PathBuf {
    let d = std::env::temp_dir().join(format!("toptrack-task-space-{}", std::process::id()));
    std::fs::create_dir_all(&d).expect("temp dir");
    d
}

/// The exported samples: t and q, q̇, q̈ per sample.
fn read_export(file: &std::path::Path) -> (Vec<f64>, [Vec<Vec<f64>>; 3]) {
    let v: Value = toptrack_tests::read_json(file);
    let rows = |key: &str| -> Vec<Vec<f64>> {
        v[key]
            .as_array()
            .unwrap_or_else(|| panic!("{key}"))
            .iter()
            .map(toptrack_tests::json_floats)
            .collect()
    };
    (
        toptrack_tests::json_floats(&v["t"]),
        [rows("q"), rows("qd"), rows("qdd")],
    )
}

/// Shipped robot, path, the link carrying the tool frame, and limits that bind: speed (m/s)
/// and acceleration (m/s²) of the frame 0.1 m out along the link's z axis.
const ROBOTS: [(&str, &str, &str, f64, f64); 3] = [
    ("denso_vs060.urdf", "thesis_ch6.toml", "Flange", 0.6, 4.0),
    ("ur5e.urdf", "ur5e_pick_place.toml", "tool0", 0.5, 3.0),
    ("panda.urdf", "panda_reach.toml", "panda_link8", 0.4, 2.0),
];

/// The largest frame speed and acceleration ratios of one solve sampled every 0.1 ms, and the
/// solve's report (its polytope: the default `--frame-accel-error`).
fn solve_with_frame_limits(
    robot: &str,
    path: &str,
    link: &str,
    v_max: Option<f64>,
    a_max: f64,
    scheme: SchemeArg,
    enforce: LimitsAt,
) -> (FrameRatios, SolveReport) {
    let urdf = models_dir().join(robot);
    let chain = toptrack_tools::urdf::load_file(&urdf).expect("robot");
    let spec = |v: f64| format!("{link}:0,0,0.1:{v}");
    let frame = parse_frame_limit("frame-speed", &spec(1.0), &chain)
        .expect("frame")
        .frame;
    let tag = format!(
        "{robot} {} {enforce:?} (v {v_max:?}, a {a_max})",
        scheme.name()
    );
    let traj = out_dir().join(format!(
        "{robot}-{}-{enforce:?}-{v_max:?}.json",
        scheme.name()
    ));
    let opts = RobotSolve {
        frame_speed: v_max.map(spec).into_iter().collect(),
        frame_accel: vec![spec(a_max)],
        enforce,
        ..RobotSolve::new(60, scheme)
    };
    let exports = Exports {
        trajectory: Some((traj.clone(), tol::CHECK_DT_S)),
        ..Exports::default()
    };
    let path = models_dir().join("../paths").join(path);
    let report =
        solve_robot(&urdf, &path, &opts, &exports).unwrap_or_else(|e| panic!("{tag}: {e:#}"));
    let (t, [q, qd, qdd]) = read_export(&traj);
    let _ = std::fs::remove_file(&traj);
    let (speed, accel, facets, fd) = toptrack_tools::with_dof_capacity!(chain.dof(), DD => {
        frame_norms::<DD>(&chain, frame, &t, &q, &qd, &qdd)
    }, else unreachable!());
    assert!(
        fd <= tol::FRAME_FD_REL,
        "{tag}: the frame acceleration differs from the finite differences of its position by \
         {fd}"
    );
    let ratios = FrameRatios {
        speed: speed / v_max.unwrap_or(f64::INFINITY),
        accel: accel / a_max,
        facets: facets / a_max,
    };
    (ratios, report)
}

/// What one solve's samples reach, as fractions of the limits.
struct FrameRatios {
    /// ‖v‖ / V.
    speed: f64,
    /// ‖a‖ / A.
    accel: f64,
    /// The polytope rows, `ρ max_k n_k · a / A` (the ball's fraction the planner enforces).
    facets: f64,
}

#[test]
fn frame_speed_and_acceleration_limits_hold_between_gridpoints_on_the_shipped_robots() {
    let mut exceeded_at_gridpoints_only = 0;
    for (robot, path, link, v_max, a_max) in ROBOTS {
        for scheme in [SchemeArg::Interpolation, SchemeArg::Collocation] {
            // Both limits (the speed binds), and the acceleration alone, tighter.
            for (v, a) in [(Some(v_max), a_max), (None, 0.5 * a_max)] {
                let tag = format!("{robot} {} (v {v:?}, a {a})", scheme.name());
                let (r, report) =
                    solve_with_frame_limits(robot, path, link, v, a, scheme, LimitsAt::Continuous);
                let task = report
                    .task_space
                    .as_ref()
                    .expect("task space in the report");
                assert_eq!(task.accel_facets, 162, "{tag}: the default polytope");
                let most = 1.0 + tol::CONTINUOUS_RATIO_EXCESS;
                assert!(
                    r.speed <= most && r.accel <= most && r.facets <= most,
                    "{tag}: speed {}, acceleration {} (polytope rows {}) of the limit sampled \
                     every 0.1 ms",
                    r.speed,
                    r.accel,
                    r.facets
                );
                // The limits bind: the speed or the polytope rows reach their limit.
                assert!(
                    r.speed >= 1.0 - 1e-6 || r.facets >= 1.0 - 1e-6,
                    "{tag}: neither limit binds (speed {}, polytope rows {})",
                    r.speed,
                    r.facets
                );
                assert!(
                    r.accel >= (1.0 - task.accel_error) * r.facets - 1e-9,
                    "{tag}: the polytope gives away more than its stated error"
                );
                eprintln!(
                    "{tag}: speed {:.9}, acceleration {:.9} (polytope rows {:.9}) of the limit; \
                     N {}, {:.4} s",
                    r.speed, r.accel, r.facets, report.n_stages, report.duration
                );
                if v.is_none() && scheme == SchemeArg::Interpolation {
                    // The same limits at the gridpoints only: the check above can fail.
                    let (r, _) = solve_with_frame_limits(
                        robot,
                        path,
                        link,
                        v,
                        a,
                        scheme,
                        LimitsAt::Gridpoints,
                    );
                    eprintln!(
                        "{tag}, at the gridpoints only: polytope rows {:.9}",
                        r.facets
                    );
                    if r.facets > most {
                        exceeded_at_gridpoints_only += 1;
                    }
                }
            }
        }
    }
    assert!(
        exceeded_at_gridpoints_only >= 2,
        "at the gridpoints only, only {exceeded_at_gridpoints_only} of 3 robots exceed the \
         acceleration limit between gridpoints: the check would not see a violation"
    );
}

/// Largest ‖v‖, ‖a‖ and `ρ max_k n_k · a` (the polytope's rows scaled to the limit) of
/// `frame` over the samples, and the median relative difference between `a` (rotated to base
/// axes) and the central second difference of the frame's position.
fn frame_norms<const DD: usize>(
    chain: &toptrack_tools::urdf::UrdfChain,
    frame: FrameRef,
    t: &[f64],
    q: &[Vec<f64>],
    qd: &[Vec<f64>],
    qdd: &[Vec<f64>],
) -> (f64, f64, f64, f64) {
    let robot = chain.robot::<DD>([0.0, 0.0, -9.81]).expect("model");
    let arr =
        |v: &[f64]| -> [f64; DD] { core::array::from_fn(|j| v.get(j).copied().unwrap_or(0.0)) };
    let norm = |v: Vec3| v.dot(v).sqrt();
    let motion: Vec<_> = (0..t.len())
        .map(|i| {
            robot
                .frame_motion(frame, &arr(&q[i]), &arr(&qd[i]), &arr(&qdd[i]))
                .expect("frame motion")
        })
        .collect();
    let speed = motion
        .iter()
        .map(|m| norm(m.velocity.lin))
        .fold(0.0, f64::max);
    let accel = motion
        .iter()
        .map(|m| norm(m.acceleration.lin))
        .fold(0.0, f64::max);
    // The polytope rows the planner enforces: max_k n_k · a, times ρ.
    let ball = BallPolytope::with_error(DEFAULT_BALL_ERROR).expect("polytope");
    let facets = motion
        .iter()
        .map(|m| {
            let a = m.acceleration.lin;
            ball.normals
                .iter()
                .map(|n| Vec3(*n).dot(a))
                .fold(f64::NEG_INFINITY, f64::max)
                * ball.rho
        })
        .fold(0.0, f64::max);
    let mut rel: Vec<f64> = (1..t.len() - 1)
        .filter(|&i| (t[i + 1] - t[i] - (t[i] - t[i - 1])).abs() < 1e-12)
        .map(|i| {
            let h = t[i + 1] - t[i];
            let p = |k: usize| motion[k].position;
            let fd = (p(i + 1) - p(i) * 2.0 + p(i - 1)) * (1.0 / (h * h));
            let a = motion[i].rotation.mul_vec(motion[i].acceleration.lin);
            norm(fd - a) / (1.0 + norm(a))
        })
        .collect();
    rel.sort_by(f64::total_cmp);
    (speed, accel, facets, rel[rel.len() / 2])
}

/// The thesis grasp (the notebook on the Denso's flange) along the thesis path, N = 100: with
/// the grasp rows the object's contact wrench stays in the cup's exact polytope along the
/// whole trajectory (sampled every 0.1 ms, rows within 1 + 1e-6) and the torques, with the
/// object's inertia on the flange, within their limits; planned without the grasp rows, or
/// with them at the gridpoints only, it leaves the polytope (the object would slip).
#[test]
fn the_thesis_grasp_holds_along_the_trajectory_and_slips_without_its_rows() {
    use toptrack_core::dynamics::{Inertia, Mat3};
    use toptrack_tools::grasp::{Grasp, GraspRows};
    let grasp_file = models_dir().join("../grasps/thesis_notebook.toml");
    let urdf = models_dir().join("denso_vs060.urdf");
    let path = models_dir().join("../paths/thesis_ch6.toml");
    let chain = toptrack_tools::urdf::load_file(&urdf).expect("robot");
    let robot = chain.robot::<6>([0.0, 0.0, -9.81]).expect("model");
    let grasp = Grasp::load(&grasp_file).expect("grasp");
    let exact = grasp.exact().expect("polytope");
    let rows = GraspRows::new(&grasp, &chain, &exact, robot.gravity_vector()).expect("rows");
    // The torque model with the notebook, built here: 0.551 kg at the flange's (0, 0, 0.0625).
    let mut segments = *robot.segments();
    let o = &grasp.object;
    segments[5].inertia +=
        Inertia::from_com(o.mass, Vec3([0.0, 0.0, 0.05 + 0.0125]), Mat3(o.inertia));
    let loaded = Robot::new(segments, robot.gravity_vector()).expect("loaded model");
    let tau_max: Vec<f64> = robot.limits().iter().map(|l| l.effort).collect();
    let out = out_dir();
    let run = |with_grasp: bool, enforce: LimitsAt| {
        let traj = out.join(format!("grasp-{with_grasp}-{enforce:?}.json"));
        let opts = RobotSolve {
            grasp: with_grasp.then(|| (grasp_file.clone(), None)),
            enforce,
            ..RobotSolve::new(100, SchemeArg::Interpolation)
        };
        let exports = Exports {
            trajectory: Some((traj.clone(), tol::CHECK_DT_S)),
            ..Exports::default()
        };
        let report = solve_robot(&urdf, &path, &opts, &exports).expect("solve");
        let (_, [q, qd, qdd]) = read_export(&traj);
        let _ = std::fs::remove_file(&traj);
        let arr = |v: &[f64]| -> [f64; 6] { core::array::from_fn(|j| v[j]) };
        let (mut grasp_ratio, mut torque_ratio) = (0.0_f64, 0.0_f64);
        for i in 0..q.len() {
            let (a, b, c) = (arr(&q[i]), arr(&qd[i]), arr(&qdd[i]));
            grasp_ratio = grasp_ratio.max(rows.ratio_at(&robot, &a, &b, &c));
            let tau = loaded.inverse_dynamics(&a, &b, &c);
            for j in 0..6 {
                torque_ratio = torque_ratio.max(tau[j].abs() / tau_max[j]);
            }
        }
        (report.duration, grasp_ratio, torque_ratio)
    };
    let most = 1.0 + tol::CONTINUOUS_RATIO_EXCESS;
    let (t_grasp, g, tau) = run(true, LimitsAt::Continuous);
    assert!(g <= most, "with the grasp rows: {g} of the polytope");
    assert!(g >= 1.0 - 1e-6, "the grasp rows do not bind: {g}");
    assert!(
        tau <= most,
        "with the notebook on the flange: {tau} of a torque limit"
    );
    let (t_free, g_free, _) = run(false, LimitsAt::Continuous);
    assert!(
        g_free > 1.1,
        "without the grasp rows the notebook should slip: {g_free}"
    );
    assert!(t_grasp > t_free, "{t_grasp} ≤ {t_free}");
    let (_, g_grid, _) = run(true, LimitsAt::Gridpoints);
    assert!(
        g_grid > most,
        "at the gridpoints only the rows should be exceeded between them"
    );
    eprintln!(
        "thesis grasp: {t_grasp:.4} s, rows {g:.9} (torques {tau:.6}); without: {t_free:.4} s, \
         rows {g_free:.3}; at the gridpoints only: rows {g_grid:.6}"
    );
}

/// The pick-and-place experiment (issue 18 item 5) on its default 20 seeded paths: with the
/// exact grasp rows every trajectory keeps the object (the exact rows within 1 + 1e-6 sampled
/// every 0.1 ms), with the approximation too, never faster than with the exact rows (the
/// approximation lies inside the exact polytope); with joint limits only, paths slip. The
/// waypoints are a path file that `solve --path` reads back.
#[test]
fn the_pick_and_place_experiment_holds_the_object_with_the_exact_rows_on_every_path() {
    use toptrack_tools::experiment::{experiment, path_toml};
    use toptrack_tools::grasp::{Grasp, THESIS_NOTEBOOK_TOML};
    let grasp = Grasp::parse(THESIS_NOTEBOOK_TOML).expect("grasp");
    let report = experiment(&grasp, 20, 1).expect("experiment");
    assert_eq!(report.paths.len(), 20);
    assert_eq!(report.grasp.facets, 570);
    let most = 1.0 + tol::CONTINUOUS_RATIO_EXCESS;
    let mut slipped = 0;
    for (i, p) in report.paths.iter().enumerate() {
        assert!(
            p.max_grasp_ratio_exact <= most,
            "path {i}: {}",
            p.max_grasp_ratio_exact
        );
        assert!(
            p.max_grasp_ratio_approx <= most,
            "path {i}: {}",
            p.max_grasp_ratio_approx
        );
        assert!(
            p.duration_exact_s <= p.duration_approx_s * (1.0 + 1e-9),
            "path {i}: the exact rows are slower than the approximation's: {} > {}",
            p.duration_exact_s,
            p.duration_approx_s
        );
        assert!(
            p.duration_exact_s >= p.duration_no_grasp_s * (1.0 - 1e-9),
            "path {i}"
        );
        if p.max_grasp_ratio_no_grasp > most {
            slipped += 1;
        }
        let waypoints: Vec<[f64; 6]> = p
            .waypoints
            .iter()
            .map(|w| core::array::from_fn(|j| w[j]))
            .collect();
        let file = toptrack_tools::pathfile::PathFile::parse(&path_toml("p", &waypoints))
            .expect("the path file reads back");
        assert_eq!(file.spline.waypoints, p.waypoints, "path {i}");
    }
    assert!(
        slipped >= 10,
        "only {slipped} of 20 paths slip without the grasp rows"
    );
}

/// The retime problems (`experiment::retime_problem`, the exact grasp rows) of the first
/// `paths` paths of the pick-and-place experiment (seed 1).
fn experiment_retimes(paths: usize) -> Vec<toptrack_tools::problem::Problem<6, 12>> {
    use toptrack_tools::experiment::{experiment, path_toml, retime_problem};
    use toptrack_tools::grasp::{Grasp, GraspRows, THESIS_NOTEBOOK_TOML};
    use toptrack_tools::pathfile::PathFile;
    let grasp = Grasp::parse(THESIS_NOTEBOOK_TOML).unwrap();
    let report = experiment(&grasp, paths, 1).unwrap();
    let exact = grasp.exact().unwrap();
    let chain = toptrack_tools::urdf::parse_str(toptrack_tools::defaults::ROBOT_URDF).unwrap();
    let robot = chain.robot::<6>([0.0, 0.0, -9.81]).unwrap();
    let rows = GraspRows::new(&grasp, &chain, &exact, robot.gravity_vector()).unwrap();
    let problem = |waypoints: &[Vec<f64>]| {
        let waypoints: Vec<[f64; 6]> = waypoints
            .iter()
            .map(|w| core::array::from_fn(|j| w[j]))
            .collect();
        let path = PathFile::parse(&path_toml("p", &waypoints)).unwrap();
        retime_problem(&robot, &path, Some(&rows)).unwrap()
    };
    report.paths.iter().map(|p| problem(&p.waypoints)).collect()
}

/// The premise of the check's far band (`topp::continuous::FAR_BAND`), on every path of the
/// pick-and-place experiment: a grasp row whose values at a stage's ends and midpoint, and the
/// quadratic through them, stay below `1 − FAR_BAND` of its limit (the check then does not
/// sample it at the quarter points) does not come within `MODEL_BAND` of its limit there.
#[test]
fn a_grasp_row_far_from_its_limit_at_a_stages_ends_and_midpoint_stays_far_between() {
    use toptrack_core::topp::continuous::{FAR_BAND, MODEL_BAND, stage_sample_x};
    use toptrack_core::topp::general::{ratio, value_at_ratio};
    let (mut screened, mut stages) = (0_usize, 0_usize);
    for (i, problem) in experiment_retimes(20).iter().enumerate() {
        let sol = problem.solve().unwrap();
        let source = problem.rows();
        let polytopes = source.general_polytopes();
        let limit = polytopes.limit;
        let mut w = vec![VectorCoefficients::ZERO; polytopes.vectors()];
        let mut v = vec![vec![0.0; limit.len()]; 5];
        for st in 0..sol.n_stages() {
            let (a, b) = (sol.s[st], sol.s[st + 1]);
            for (j, out) in v.iter_mut().enumerate() {
                let x = stage_sample_x(sol.x[st], sol.x[st + 1], j);
                let s = a + 0.25 * j as f64 * (b - a);
                source.fill_general(s, j == 4, &mut w);
                polytopes.values_at(&w, sol.u[st], x, out);
            }
            for (k, &g) in limit.iter().enumerate() {
                let (f0, fm, f1) = (v[0][k], v[2][k], v[4][k]);
                let bound = f0.max(fm).max(f1) + (f0 - 2.0 * fm + f1).abs() / 8.0;
                stages += 1;
                if bound < value_at_ratio(1.0 - FAR_BAND, g) {
                    screened += 1;
                    let quarter = ratio(v[1][k], g).max(ratio(v[3][k], g));
                    assert!(
                        quarter < 1.0 - MODEL_BAND,
                        "path {i}, stage {st}, row {k}: {quarter} at a quarter point"
                    );
                }
            }
        }
    }
    // Most rows' stages are far (97 % on the bench's path).
    assert!(screened * 10 > stages * 9, "{screened} of {stages}");
}

/// The robust sets' grasp rows (`Solution::general_stages_scaled`: every limit scaled, pruned
/// by the fixed rows) are the rows a build with room for every stage row keeps, whether the
/// first guess of their number (the nominal solve's, a quarter more) holds them or not; at
/// scale 1 they are the nominal solve's own stage rows.
#[test]
fn scaled_grasp_rows_are_those_a_build_with_room_for_every_row_keeps() {
    use toptrack_core::topp::general::rows_per_stage;
    use toptrack_core::topp::general::{GeneralRows, Polytopes, Pruning, build_stages};
    let problem = &experiment_retimes(1)[0];
    let (bounds, scheme) = (problem.row_bounds(), problem.scheme);
    let sol = problem.solve().unwrap();
    let nominal = sol.general.rows.len();
    let mut retried = false;
    for factor in [1.0, 0.7, 0.3, 0.05] {
        let scaled = sol
            .general_stages_scaled(scheme, &bounds, factor)
            .unwrap()
            .expect("grasp rows");
        let g = &sol.general_rows;
        let limit: Vec<f64> = g.limit.iter().map(|l| l * factor).collect();
        let rows = GeneralRows {
            polytopes: Polytopes {
                limit: &limit,
                ..g.polytopes()
            },
            grid: &g.grid,
            mid: &g.mid,
            end: &g.end,
        };
        let n = sol.n_stages();
        let all = n * rows_per_stage(limit.len(), scheme, rows.has_interior());
        let (mut out, mut keys, mut ends) = (vec![Row::ZERO; all], vec![0; all], vec![0; n]);
        let prune = Pruning {
            bounds: &bounds,
            mid: &sol.midpoints,
            end: &sol.ends,
            limit: None,
        };
        let want = build_stages(
            &sol.grid,
            &rows,
            scheme,
            Some(prune),
            &mut out,
            &mut keys,
            &mut ends,
        )
        .unwrap();
        assert_eq!(scaled.rows, want.rows, "factor {factor}");
        assert_eq!(scaled.keys, want.keys, "factor {factor}");
        assert_eq!(scaled.ends, want.ends, "factor {factor}");
        if factor == 1.0 {
            assert_eq!(scaled.rows, sol.general.rows);
            assert_eq!(scaled.keys, sol.general.keys);
        }
        retried |= want.rows.len() > nominal + nominal / 4 + 64;
    }
    assert!(
        retried,
        "no scale outgrew the first guess: the retry went untested"
    );
}

/// A solve whose pruning tests the grasp rows against their limits scaled by the robust sets'
/// margin (`TaskSpace::pruned_for_scale`, what `plan` does) gives the profile of the plain
/// solve, and its stage rows, shifted, are the margin rows a build under the scaled limits
/// keeps (`Solution::general_stages_scaled` then forms no row).
#[test]
fn a_solve_pruned_for_the_margin_gives_the_margin_rows_shifted_and_the_same_profile() {
    let factor = 0.95;
    let plain = &experiment_retimes(1)[0];
    let pruned = toptrack_tools::problem::Problem {
        task: plain.task.clone().map(|t| t.pruned_for_scale(factor)),
        ..plain.clone()
    };
    let (a, b) = (plain.solve().unwrap(), pruned.solve().unwrap());
    assert_eq!(a.s, b.s, "the same grid");
    assert!(
        (a.duration - b.duration).abs() <= 1e-9 * a.duration,
        "{} vs {}",
        a.duration,
        b.duration
    );
    assert!(
        b.general.rows.len() > a.general.rows.len(),
        "no row kept for the margin"
    );
    let (bounds, scheme) = (plain.row_bounds(), plain.scheme);
    let built = a
        .general_stages_scaled(scheme, &bounds, factor)
        .unwrap()
        .unwrap();
    let shifted = b
        .general_stages_scaled(scheme, &bounds, factor)
        .unwrap()
        .unwrap();
    assert_eq!(shifted.keys, built.keys);
    assert_eq!(shifted.ends, built.ends);
    for (j, (s, w)) in shifted.rows.iter().zip(&built.rows).enumerate() {
        // Shifted, the constant is off by the rounding of one subtraction.
        let close = |x: f64, y: f64| (x - y).abs() <= 1e-12 * (1.0 + y.abs());
        assert!(
            s.a == w.a && s.b == w.b && close(s.c, w.c),
            "row {j}: {s:?} vs {w:?}"
        );
    }
}

/// Every notch `Problem::general_notches` adds on an experiment path (the tracking table's
/// extra gridpoints) is strictly inside a stage, one per stage at most, and there a grasp row,
/// evaluated at the notch, changes the sign of its `u` coefficient within the stage, has it near
/// zero there and bounds `x` alone below the chord of the controllable sets' upper ends.
#[test]
fn each_grasp_notch_is_a_row_that_bounds_x_alone_below_the_sets() {
    use toptrack_core::topp::continuous::RowSource;
    let mut notches = 0;
    for (path_index, problem) in experiment_retimes(4).iter().enumerate() {
        let sol = problem.solve().unwrap();
        let found = problem.general_notches(&sol);
        let source = problem.rows();
        let polytopes = source.general_polytopes();
        let mut w = vec![VectorCoefficients::ZERO; polytopes.vectors()];
        let mut last_stage = None;
        for &s_star in &found {
            let i = sol.s.partition_point(|&s| s <= s_star) - 1;
            assert!(
                sol.s[i] < s_star && s_star < sol.s[i + 1],
                "path {path_index}: notch {s_star} on a gridpoint"
            );
            assert!(
                last_stage < Some(i),
                "path {path_index}: two notches in stage {i}"
            );
            last_stage = Some(i);
            let (s0, s1) = (sol.s[i], sol.s[i + 1]);
            let chord = sol.k[i].hi + (sol.k[i + 1].hi - sol.k[i].hi) * (s_star - s0) / (s1 - s0);
            let coefficients_at = |s: f64, w: &mut Vec<VectorCoefficients>| {
                source.fill_general(s, false, w);
                let mut out = Vec::new();
                for (v, block) in polytopes.blocks() {
                    for k in block {
                        out.push((k, w[v].row(&polytopes.normals[k])));
                    }
                }
                out
            };
            let (at0, at1) = (coefficients_at(s0, &mut w), coefficients_at(s1, &mut w));
            let at_mid = coefficients_at(0.5 * (s0 + s1), &mut w);
            let binding = coefficients_at(s_star, &mut w).into_iter().any(|(k, c)| {
                let a = [at0[k].1.a, at_mid[k].1.a, at1[k].1.a];
                let sign_change = a[0] * a[1] < 0.0 || a[1] * a[2] < 0.0;
                // Found by interpolating `a` linearly between two samples half a stage apart,
                // the crossing is off by `a`'s curvature there: a few percent of its range.
                let near_zero = c.a.abs() <= 0.05 * a.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
                sign_change && near_zero && c.b > 0.0 && (polytopes.limit[k] - c.c) / c.b < chord
            });
            assert!(
                binding,
                "path {path_index}: no row at notch {s_star} (stage {i}) bounds x below the chord {chord}"
            );
            notches += 1;
        }
    }
    assert!(
        notches > 0,
        "no notch on these paths: the test checks nothing"
    );
}

/// A continuous solve in the memory of an earlier one (`Problem::solve_reusing`: no fresh
/// pages for an online planner) gives the solve in fresh memory, bit for bit, whatever the
/// earlier problem was: its own, one with fewer stages and no general rows, one with more.
#[test]
fn a_solve_in_reused_memory_is_the_solve_in_fresh_memory() {
    use toptrack_tools::pathfile::PathFile;
    use toptrack_tools::problem::Problem;
    use toptrack_tools::task_space::TaskSpace;
    let chain = toptrack_tools::urdf::parse_str(toptrack_tools::defaults::ROBOT_URDF).unwrap();
    let path = PathFile::parse(toptrack_tools::defaults::PATH_TOML).unwrap();
    let robot = chain.robot::<6>([0.0, 0.0, -9.81]).unwrap();
    let limits = toptrack_tools::limits::robot_constraints(
        &robot.limits(),
        &toptrack_tools::limits::LimitOptions::default(),
    )
    .unwrap();
    let problem = |n: usize, accel: bool| {
        let p =
            Problem::<6, 12>::for_robot(robot.clone(), 6, &path, n, Scheme::Interpolation, limits)
                .unwrap();
        if !accel {
            return p;
        }
        let a = parse_frame_limit("frame-accel", "Flange:0,0,0.05:5", &chain).unwrap();
        let ball = BallPolytope::with_error(DEFAULT_BALL_ERROR).unwrap();
        p.with_task_space(TaskSpace::new(
            robot.clone(),
            Vec::new(),
            vec![a],
            ball,
            None,
        ))
        .unwrap()
    };
    let key = |s: &toptrack_tools::problem::Solution<12>| {
        (
            s.s.clone(),
            s.x.clone(),
            s.u.clone(),
            s.k.clone(),
            s.general.rows.clone(),
            s.general.ends.clone(),
            s.general_rows.grid.clone(),
            s.refinement,
        )
    };
    let target = problem(100, true);
    let fresh = target.solve().unwrap();
    assert!(!fresh.general.rows.is_empty());
    for earlier in [problem(100, true), problem(30, false), problem(250, true)] {
        let memory = earlier.solve().unwrap();
        let again = target.solve_reusing(memory).unwrap();
        assert_eq!(key(&again), key(&fresh));
        assert_eq!(again.duration, fresh.duration);
        // And once more in its own memory.
        assert_eq!(key(&target.solve_reusing(again).unwrap()), key(&fresh));
    }
}
