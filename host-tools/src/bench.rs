//! `toptrack bench --instances <dir>`: time every phase of the core on each instance, with
//! fresh objects per repetition and a warm-up first; medians and worst cases.

use std::hint::black_box;
use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use serde::Serialize;
use toptrack_core::topp::profile::BatchSampler;

use crate::anchor::{AnchorInstance, Family};
use crate::input::BadInputExt;
use crate::problem::{Buffers, Problem, SAMPLE_DT_S};
use crate::solve::SchemeArg;
use crate::with_dof_capacity;

/// Arguments of `toptrack bench`.
#[derive(clap::Args, Debug)]
pub struct BenchArgs {
    /// Directory of instance files (`*.json`, reference files `*.toppra.json` are skipped).
    #[arg(long)]
    pub instances: PathBuf,
    /// Only instances whose name contains this.
    #[arg(long)]
    pub filter: Option<String>,
    /// Schemes to run (default: both, interpolation first).
    #[arg(long, value_enum)]
    pub scheme: Option<SchemeArg>,
    /// Timed repetitions per instance, 1 ..= 100000 (after as many warm-up runs, at most 20).
    #[arg(long, allow_negative_numbers = true, default_value_t = 200)]
    pub repeats: usize,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
}

/// The most timed repetitions per instance.
pub const MAX_REPEATS: usize = 100_000;

/// Median and worst of one phase \[µs\].
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Stat {
    /// Median.
    pub median: f64,
    /// Worst.
    pub max: f64,
}

impl Stat {
    fn of(mut v: Vec<f64>) -> Stat {
        v.sort_by(f64::total_cmp);
        let n = v.len();
        let median = if n == 0 {
            f64::NAN
        } else if n % 2 == 1 {
            v[n / 2]
        } else {
            0.5 * (v[n / 2 - 1] + v[n / 2])
        };
        Stat {
            median,
            max: v.last().copied().unwrap_or(f64::NAN),
        }
    }
}

/// Timings of one instance under one scheme.
#[derive(Debug, Clone, Serialize)]
pub struct InstanceBench {
    /// Instance name.
    pub name: String,
    /// Joints.
    pub dof: usize,
    /// Stages.
    #[serde(rename = "N")]
    pub n_stages: usize,
    /// Scheme.
    pub scheme: &'static str,
    /// Constraint coefficients at the gridpoints.
    pub setup_us: Stat,
    /// Backward + forward pass.
    pub solve_us: Stat,
    /// Stage durations.
    pub extract_us: Stat,
    /// The whole solve with limits in continuous time (setup with the stage midpoints, every
    /// round with its check and refinement, extract): what `toptrack solve` does by default.
    pub continuous_us: Stat,
    /// Stages after the refinement.
    pub continuous_n: usize,
    /// Solves the refinement took.
    pub continuous_rounds: usize,
    /// q, q̇, q̈ at 1 ms over the whole trajectory, into one buffer per quantity.
    pub sample_us: Stat,
    /// The same samples through buffers of [`CHUNK_SAMPLES`] samples, refilled until the
    /// trajectory is done (how a 1 kHz consumer reads it: the chunk stays in the L1 cache).
    pub sample_chunked_us: Stat,
    /// The store floor of `sample_us`: setting the three whole-trajectory buffers (18 values
    /// per sample) to zero, a plain memset of the same bytes.
    pub sample_memset_us: Stat,
    /// Samples of the trajectory.
    pub samples: usize,
    /// Median solve time per stage \[µs\].
    pub solve_us_per_stage: f64,
}

/// The report of `toptrack bench --json`.
#[derive(Debug, Clone, Serialize)]
pub struct BenchReport {
    /// One entry per instance and scheme.
    pub instances: Vec<InstanceBench>,
}

/// Samples per buffer of `sample_chunked_us` (64 × 3 × 6 values = 9 KiB at 6 joints).
pub const CHUNK_SAMPLES: usize = 64;

fn bench_sized<const D: usize>(
    inst: &AnchorInstance,
    scheme: SchemeArg,
    repeats: usize,
) -> Result<InstanceBench> {
    let warmup = repeats.min(20);
    let mut t = [const { Vec::new() }; 7];
    let (mut continuous_n, mut continuous_rounds) = (0, 0);
    // The sample buffers are the caller's, allocated once (as a controller would): timing
    // their first-touch page faults would measure the allocator, not the sampler.
    let (mut q, mut qd, mut qdd) = (Vec::new(), Vec::new(), Vec::new());
    let mut chunk = [[[0.0; D]; CHUNK_SAMPLES]; 3];
    let mut samples = 0;
    for rep in 0..warmup + repeats {
        // Fresh objects every repetition: nothing carries over but the caches.
        let problem = Problem::<D, D>::from_anchor(inst, scheme.into())?;
        let bounds = problem.row_bounds();
        let mut buf = Buffers::new(&problem);
        let t0 = Instant::now();
        problem.setup(black_box(&mut buf.grid));
        let t1 = Instant::now();
        problem
            .solve_into(&bounds, black_box(&mut buf))
            .with_context(|| format!("instance {}", inst.name))?;
        let t2 = Instant::now();
        black_box(problem.extract_into(&mut buf)?);
        let t3 = Instant::now();
        let sampler = || {
            BatchSampler::new(
                &problem.path,
                &problem.s,
                &buf.t,
                &buf.sd,
                &buf.u,
                SAMPLE_DT_S,
            )
        };
        let count = sampler()?.sample_count();
        samples = count;
        if q.len() < count {
            q.resize(count, [0.0; D]);
            qd.resize(count, [0.0; D]);
            qdd.resize(count, [0.0; D]);
        }
        let t3_sample = Instant::now();
        black_box(sampler()?.fill(&mut q, &mut qd, &mut qdd)?);
        black_box((&q, &qd, &qdd));
        let t4 = Instant::now();
        let mut chunked = sampler()?;
        let [cq, cqd, cqdd] = &mut chunk;
        while chunked.fill(cq, cqd, cqdd)? > 0 {
            black_box((&*cq, &*cqd, &*cqdd));
        }
        let t5 = Instant::now();
        for buf in [&mut q, &mut qd, &mut qdd] {
            buf[..count].fill([0.0; D]);
        }
        black_box((&q, &qd, &qdd));
        let t6 = Instant::now();
        let refined = problem
            .solve()
            .with_context(|| format!("instance {} (limits in continuous time)", inst.name))?;
        let t7 = Instant::now();
        black_box(&refined);
        if let Some(r) = refined.refinement {
            (continuous_n, continuous_rounds) = (r.n_stages, r.rounds);
        }
        if rep >= warmup {
            let phases = [
                (t0, t1),
                (t1, t2),
                (t2, t3),
                (t3_sample, t4),
                (t4, t5),
                (t5, t6),
                (t6, t7),
            ];
            for (k, (a, b)) in phases.into_iter().enumerate() {
                t[k].push((b - a).as_secs_f64() * 1e6);
            }
        }
    }
    let [
        setup,
        solve,
        extract,
        sample,
        sample_chunked,
        sample_memset,
        continuous,
    ] = t.map(Stat::of);
    Ok(InstanceBench {
        name: inst.name.clone(),
        dof: inst.dof,
        n_stages: inst.n_stages,
        scheme: scheme.name(),
        solve_us_per_stage: solve.median / inst.n_stages as f64,
        setup_us: setup,
        solve_us: solve,
        extract_us: extract,
        continuous_us: continuous,
        continuous_n,
        continuous_rounds,
        sample_us: sample,
        sample_chunked_us: sample_chunked,
        sample_memset_us: sample_memset,
        samples,
    })
}

/// The instance files of `dir` (sorted, reference files skipped).
pub fn instance_files(dir: &std::path::Path, filter: Option<&str>) -> Result<Vec<PathBuf>> {
    let entries = std::fs::read_dir(dir)
        .with_context(|| format!("cannot list instance directory {}", dir.display()))?;
    let mut files = Vec::new();
    for entry in entries {
        let path = entry?.path();
        let name = path
            .file_name()
            .and_then(|n| n.to_str())
            .unwrap_or_default();
        if !name.ends_with(".json") || name.ends_with(".toppra.json") {
            continue;
        }
        if filter.is_some_and(|f| !name.contains(f)) {
            continue;
        }
        files.push(path);
    }
    files.sort();
    Ok(files)
}

/// Run `toptrack bench`.
pub fn run(args: &BenchArgs) -> Result<()> {
    crate::input::in_range("--repeats", args.repeats, 1..=MAX_REPEATS)?;
    let files = instance_files(&args.instances, args.filter.as_deref()).bad_input()?;
    crate::input::ensure_input!(
        !files.is_empty(),
        "no instance files (*.json) in {}{}",
        args.instances.display(),
        args.filter
            .as_ref()
            .map(|f| format!(" matching {f:?}"))
            .unwrap_or_default()
    );
    let mut report = BenchReport {
        instances: Vec::new(),
    };
    for (i, file) in files.iter().enumerate() {
        let inst = AnchorInstance::load(file)?;
        let schemes: Vec<SchemeArg> = match (args.scheme, inst.family) {
            (Some(s), _) => vec![s],
            (None, Family::Kin) => vec![SchemeArg::Interpolation, SchemeArg::Collocation],
            (None, Family::Torq) => vec![SchemeArg::Interpolation, SchemeArg::Collocation],
        };
        for scheme in schemes {
            if !args.json {
                eprint!(
                    "[{}/{}] {} {} …\r",
                    i + 1,
                    files.len(),
                    inst.name,
                    scheme.name()
                );
            }
            let b = with_dof_capacity!(inst.dof, D => bench_sized::<D>(&inst, scheme, args.repeats),
                else bail!("instance {} has {} joints; at most 32 are supported", inst.name, inst.dof))?;
            report.instances.push(b);
        }
    }
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        eprintln!();
        println!(
            "{:<18} {:>3} {:>5} {:<13} {:>15} {:>15} {:>11} {:>15} {:>15} {:>15} {:>9} {:>17} {:>9}",
            "instance",
            "dof",
            "N",
            "scheme",
            "setup µs",
            "solve µs",
            "extract µs",
            "sample 1ms µs",
            "chunks of 64",
            "memset floor",
            "solve/stg",
            "continuous µs",
            "N/rounds"
        );
        for b in &report.instances {
            let f = |s: Stat| format!("{:.1}/{:.1}", s.median, s.max);
            println!(
                "{:<18} {:>3} {:>5} {:<13} {:>15} {:>15} {:>11} {:>15} {:>15} {:>15} {:>9.3} {:>17} {:>9}",
                b.name,
                b.dof,
                b.n_stages,
                b.scheme,
                f(b.setup_us),
                f(b.solve_us),
                f(b.extract_us),
                f(b.sample_us),
                f(b.sample_chunked_us),
                f(b.sample_memset_us),
                b.solve_us_per_stage,
                f(b.continuous_us),
                format!("{}/{}", b.continuous_n, b.continuous_rounds)
            );
        }
        println!(
            "(median/worst; setup/solve/extract: constraints at the gridpoints only, as toppra; continuous: the default solve, limits between gridpoints too; sampling: {CHUNK_SAMPLES}-sample chunks; memset: the store floor of the whole-trajectory buffers)"
        );
    }
    Ok(())
}
