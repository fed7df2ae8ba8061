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

criterion_group!(benches, bench);
criterion_main!(benches);
