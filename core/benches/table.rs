//! Benchmarks of the `table` module (criterion): parse + validate an N = 1000, dof 6 table
//! (issue 5 target: ≤ 50 µs), the per-tick lookups, and the writer.

#[path = "../tests/common/table_gen.rs"]
mod table_gen;

use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;
use table_gen::{OwnedTable, Rng, Shape};
use toptrack_core::path::Path;
use toptrack_core::table::{self, TableView};

fn bench(c: &mut Criterion) {
    // dof 6, N = 1000, 50 path segments, robust sets, acceleration limits.
    let t = OwnedTable::random(&mut Rng(1), Shape::full(6, 1000, 50));
    let bytes = t.encode();
    println!("table N=1000 dof=6 m=50: {} bytes", bytes.len());

    c.bench_function("table/parse_validate_N1000_dof6", |b| {
        b.iter(|| TableView::parse(black_box(&bytes)).map(|v| v.n_stages()))
    });
    c.bench_function("table/crc32c_only", |b| {
        b.iter(|| table::crc32c(black_box(&bytes)))
    });

    let v = TableView::parse(&bytes).unwrap();
    let p = v.path::<6>().unwrap();
    let (s0, s1) = p.s_range();
    let mut s = s0;
    let mut cursor = 0;
    c.bench_function(
        "table/tick_lookup(gridpoint_after+K+robust+path_cursor)",
        |b| {
            b.iter(|| {
                s += (s1 - s0) * 1e-4;
                if s > s1 {
                    s = s0;
                }
                let j = v.gridpoint_after(black_box(s)).unwrap_or(v.n_stages());
                let k = v.k(j).map_or(0.0, |k| k.hi) + v.robust_k(j).map_or(0.0, |k| k.lo);
                let pt = p.eval_with_cursor(s, &mut cursor);
                k + pt.q[0] + pt.ddq[5]
            })
        },
    );
    c.bench_function("table/path_eval_binary_search", |b| {
        b.iter(|| p.eval(black_box(0.5 * (s0 + s1))))
    });

    let data = t.data();
    let mut out = vec![0u8; table::encoded_len(&data).unwrap()];
    c.bench_function("table/write_N1000_dof6", |b| {
        b.iter(|| table::write(black_box(&data), &mut out))
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
