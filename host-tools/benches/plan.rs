//! Planning the thesis scenario end to end (issue 5 target ≤ 20 ms): URDF text parsed, path
//! file parsed, spline, torque coefficients, nominal sets and profile, robust sets, checks,
//! table bytes (validated) and the summary — everything `toptrack plan` does but the disk
//! write. Plus the phases alone.

use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;
use toptrack_core::table::TableView;
use toptrack_tools::pathfile::PathFile;
use toptrack_tools::plan::{PlanOptions, plan_chain};
use toptrack_tools::urdf;

fn bench(c: &mut Criterion) {
    let opts = PlanOptions::thesis();
    c.bench_function("plan/thesis_end_to_end(urdf+path->table bytes)", |b| {
        b.iter(|| {
            let chain = urdf::parse_str(black_box(toptrack_tools::defaults::ROBOT_URDF)).unwrap();
            let path = PathFile::parse(black_box(toptrack_tools::defaults::PATH_TOML)).unwrap();
            plan_chain(&chain, "denso", &path, &opts)
                .unwrap()
                .bytes
                .len()
        })
    });
    let chain = urdf::parse_str(toptrack_tools::defaults::ROBOT_URDF).unwrap();
    let path = PathFile::parse(toptrack_tools::defaults::PATH_TOML).unwrap();
    c.bench_function("plan/thesis_planning_only(parsed inputs)", |b| {
        b.iter(|| {
            plan_chain(&chain, "denso", &path, &opts)
                .unwrap()
                .bytes
                .len()
        })
    });
    c.bench_function("plan/urdf_parse_denso", |b| {
        b.iter(|| urdf::parse_str(black_box(toptrack_tools::defaults::ROBOT_URDF)).unwrap())
    });
    let plan = plan_chain(&chain, "denso", &path, &opts).unwrap();
    println!(
        "thesis table: {} bytes; phases of one plan [ms]: {:?}",
        plan.bytes.len(),
        plan.timing
    );
    c.bench_function("plan/parse_validate_thesis_table(N=100)", |b| {
        b.iter(|| TableView::parse(black_box(&plan.bytes)).map(|v| v.n_stages()))
    });
}

/// A frame acceleration limit (issue 18): the Denso VS-060 on the thesis path, N = 100,
/// interpolation, its torque limits and a 162-facet polytope of `‖a‖ ≤ 5 m/s²` on the
/// flange: setup (coefficients) and solve, at the gridpoints only and in continuous time.
fn bench_task_space(c: &mut Criterion) {
    use toptrack_tools::problem::Problem;
    use toptrack_tools::solve::SchemeArg;
    use toptrack_tools::task_space::{
        BallPolytope, DEFAULT_BALL_ERROR, TaskSpace, parse_frame_limit,
    };
    let chain = urdf::parse_str(toptrack_tools::defaults::ROBOT_URDF).unwrap();
    let path = PathFile::parse(toptrack_tools::defaults::PATH_TOML).unwrap();
    let robot = chain.robot::<6>([0.0, 0.0, -9.81]).unwrap();
    let limits = toptrack_tools::limits::robot_constraints(
        &robot.limits(),
        &toptrack_tools::limits::LimitOptions::default(),
    )
    .unwrap();
    let accel = parse_frame_limit("frame-accel", "Flange:0,0,0.05:5", &chain).unwrap();
    let task = TaskSpace::new(
        robot.clone(),
        Vec::new(),
        vec![accel],
        BallPolytope::with_error(DEFAULT_BALL_ERROR).unwrap(),
        None,
    );
    let scheme = SchemeArg::Interpolation.into();
    let problem = Problem::<6, 12>::for_robot(robot, 6, &path, 100, scheme, limits)
        .unwrap()
        .with_task_space(task)
        .unwrap();
    bench_phases(
        c,
        "solve/frame_accel_162_facets,denso,N=100,interpolation",
        &problem,
    );
}

/// Setup and solve at the gridpoints, and the continuous solve (in fresh memory, and in the
/// memory of the last solve), of one problem.
fn bench_phases(c: &mut Criterion, name: &str, problem: &toptrack_tools::problem::Problem<6, 12>) {
    use toptrack_tools::problem::{Buffers, LimitsAt};
    let bounds = problem.row_bounds();
    let mut buf = Buffers::new(problem);
    let mut group = c.benchmark_group(name);
    group.bench_function("setup_at_gridpoints", |b| {
        b.iter(|| {
            problem.setup(&mut buf.grid);
            problem.setup_general(&mut buf.general);
        })
    });
    // The solve reads the setup's coefficients (also when the setup bench is filtered out).
    problem.setup(&mut buf.grid);
    problem.setup_general(&mut buf.general);
    group.bench_function("solve_at_gridpoints", |b| {
        b.iter(|| problem.solve_into(&bounds, &mut buf).unwrap())
    });
    group.bench_function("setup_and_solve_continuous", |b| {
        b.iter(|| problem.solve_with(LimitsAt::Continuous).unwrap().duration)
    });
    // As an online planner retimes: in the memory of its last solve (no fresh pages).
    let mut memory = problem.solve().ok();
    group.bench_function("setup_and_solve_continuous_reused_memory", |b| {
        b.iter(|| {
            let sol = match memory.take() {
                Some(m) => problem.solve_reusing(m),
                None => problem.solve(),
            }
            .unwrap();
            let duration = sol.duration;
            memory = Some(sol);
            duration
        })
    });
    group.finish();
}

/// Retiming one path of `toptrack experiment pick-place` (issue 18: target ≤ 1 ms): N = 100,
/// interpolation, the Denso's joint velocity and acceleration limits and the thesis grasp's
/// rows (exact: 570; the 60-vertex approximation: 1 999), setup (coefficients) and solve at
/// the gridpoints, and the whole continuous solve; plus building the exact polytope.
fn bench_grasp(c: &mut Criterion) {
    use toptrack_tools::experiment::{experiment, path_toml, retime_problem};
    use toptrack_tools::grasp::{DEFAULT_GUIDING_SAMPLES, Grasp, GraspRows, THESIS_NOTEBOOK_TOML};
    let grasp = Grasp::parse(THESIS_NOTEBOOK_TOML).unwrap();
    let mut group = c.benchmark_group("grasp");
    group.sample_size(10);
    group.bench_function("exact_polytope_thesis_cup", |b| {
        b.iter(|| grasp.exact().unwrap().facets.len())
    });
    group.finish();
    let exact = grasp.exact().unwrap();
    let approx = grasp
        .approximate(&exact, 60, DEFAULT_GUIDING_SAMPLES, 1)
        .unwrap()
        .polytope;
    let report = experiment(&grasp, 1, 1).unwrap();
    let waypoints: Vec<[f64; 6]> = report.paths[0]
        .waypoints
        .iter()
        .map(|w| core::array::from_fn(|j| w[j]))
        .collect();
    let path = PathFile::parse(&path_toml("bench", &waypoints)).unwrap();
    let chain = urdf::parse_str(toptrack_tools::defaults::ROBOT_URDF).unwrap();
    let robot = chain.robot::<6>([0.0, 0.0, -9.81]).unwrap();
    for (name, polytope) in [
        ("exact_570_rows", &exact),
        ("approx_60_vertices_1999_rows", &approx),
    ] {
        let rows = GraspRows::new(&grasp, &chain, polytope, robot.gravity_vector()).unwrap();
        let problem = retime_problem(&robot, &path, Some(&rows)).unwrap();
        bench_phases(c, &format!("retime_pick_place_path/{name},N=100"), &problem);
    }
}

criterion_group!(benches, bench, bench_task_space, bench_grasp);
criterion_main!(benches);
