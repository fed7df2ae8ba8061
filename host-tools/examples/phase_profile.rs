//! One setup, solve and sample of an anchor instance, and one solve with limits in continuous
//! time (`phase_continuous`), each in its own non-inlined function, for
//! instruction counting under callgrind (`valgrind --tool=callgrind`, then
//! `callgrind_annotate --inclusive=yes` and read the `phase_*` lines):
//!
//! ```text
//! cargo build --release -p toptrack-tools --example phase_profile
//! valgrind --tool=callgrind --callgrind-out-file=/tmp/cg.out \
//!     target/release/examples/phase_profile /work/shared/anchors/instances/kin_n6_N500_s0.json
//! callgrind_annotate --inclusive=yes /tmp/cg.out | grep phase_
//! ```
//!
//! Optional second argument: `interpolation` (default collocation). Only 6-joint instances.

use std::hint::black_box;

use anyhow::{Context, Result};
use toptrack_core::topp::Scheme;
use toptrack_core::topp::profile::Sampler;
use toptrack_tools::anchor::AnchorInstance;
use toptrack_tools::problem::{Buffers, HostPath, Problem, SAMPLE_DT_S};

const D: usize = 6;

/// Order-sensitive hash of the exact bits of `v` (any changed bit of any result shows).
fn bit_hash(h: u64, v: f64) -> u64 {
    (h.rotate_left(7) ^ v.to_bits()).wrapping_mul(0x9E37_79B9_7F4A_7C15)
}

/// The 1 ms sampler over the gridpoint solve in `buf`.
fn sampler<'a>(
    problem: &'a Problem<D, D>,
    buf: &'a Buffers<D>,
) -> Result<Sampler<'a, D, HostPath<D>>> {
    Ok(Sampler::new(
        &problem.path,
        &problem.s,
        &buf.x,
        &buf.u,
        SAMPLE_DT_S,
    )?)
}

#[inline(never)]
fn phase_continuous(problem: &Problem<D, D>) -> Result<usize> {
    Ok(black_box(problem.solve()?).n_stages())
}

#[inline(never)]
fn phase_setup(problem: &Problem<D, D>, buf: &mut Buffers<D>) {
    problem.setup(black_box(&mut buf.grid));
}

#[inline(never)]
fn phase_solve(problem: &Problem<D, D>, buf: &mut Buffers<D>) -> Result<()> {
    let bounds = problem.row_bounds();
    problem.solve_into(&bounds, black_box(buf))?;
    Ok(())
}

#[inline(never)]
fn phase_sample(problem: &Problem<D, D>, buf: &Buffers<D>) -> Result<(usize, f64)> {
    // Every field of every sample is used, so nothing of it can be optimized away.
    let mut n = 0;
    let mut acc = 0.0;
    for smp in sampler(problem, buf)? {
        acc += smp.t + smp.s + smp.sd + smp.sdd;
        for j in 0..D {
            acc += smp.q[j] + smp.qd[j] + smp.qdd[j];
        }
        n += 1;
    }
    Ok((n, black_box(acc)))
}

/// The exact bits of every field of every sample, hashed (outside the counted phases).
fn sample_hash(problem: &Problem<D, D>, buf: &Buffers<D>) -> Result<u64> {
    let mut hash = 0u64;
    for smp in sampler(problem, buf)? {
        let head = [smp.t, smp.s, smp.sd, smp.sdd];
        for v in head.iter().chain(&smp.q).chain(&smp.qd).chain(&smp.qdd) {
            hash = bit_hash(hash, *v);
        }
    }
    Ok(hash)
}

fn main() -> Result<()> {
    let mut args = std::env::args().skip(1);
    let file = args
        .next()
        .context("usage: phase_profile <instance.json> [interpolation]")?;
    let scheme = match args.next().as_deref() {
        Some("interpolation") => Scheme::Interpolation,
        _ => Scheme::Collocation,
    };
    let inst = AnchorInstance::load(std::path::Path::new(&file))?;
    let problem = Problem::<D, D>::from_anchor(&inst, scheme)?;
    let mut buf = Buffers::new(&problem);
    phase_setup(&problem, &mut buf);
    phase_solve(&problem, &mut buf)?;
    let (n, _) = phase_sample(&problem, &buf)?;
    let refined = phase_continuous(&problem)?;
    let acc = sample_hash(&problem, &buf)?;
    let solved = buf
        .k
        .iter()
        .flat_map(|k| [k.lo, k.hi])
        .chain(buf.x.iter().copied());
    let solve_hash = solved.chain(buf.u.iter().copied()).fold(0, bit_hash);
    println!(
        "samples {n}, sample hash {acc:016x}, solve hash {solve_hash:016x}, continuous N {refined}"
    );
    Ok(())
}
