//! `toptrack demo`: the whole system on the built-in default, as it is deployed.
//!
//! 1. Plan the thesis table (Denso VS-060, the Chapter 6 path, [`PlanOptions::thesis`]) with
//!    the planner's API into a working directory, and write a `runner.toml` for it.
//! 2. Start two processes of this executable: `toptrack sim-robot --lockstep` (the plant, with
//!    the thesis scenario's initial error and gravity) and `toptrack runner` (the 1 kHz runner),
//!    talking over iceoryx2.
//! 3. Wait for both (with timeouts; children are killed on every error path), read the runner's
//!    metrics JSON and the simulated robot's JSON line, and compare with `toptrack simulate`'s
//!    TOPT figure for the same scenario ([`simulate::simulate`]).
//!
//! **Why lockstep.** The runner keeps real 1 kHz time either way (its jitter and compute figures
//! are real). In lockstep the plant advances exactly one period per command and answers at once,
//! so the closed loop is the one `simulate` computes — measure at the tick, hold τ for the tick —
//! and the tracking error does not depend on how the two processes' clocks happen to be phased
//! or on machine load. In real time the plant samples the newest command on its own clock: each
//! command lands 0–1 period late, a varying delay the law never modelled (measured: see the
//! README's demo section).

use std::io::Read as _;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, anyhow, bail};
use serde::{Deserialize, Serialize};

use crate::input::BadInputExt;
use crate::pathfile::PathFile;
use crate::plan::{PlanOptions, plan_chain};
use crate::simulate::{self, Controller, SimConfig, THESIS_INITIAL_ERROR};
use crate::table_io::hex;

/// The runner must finish the path (≈ 1 s) plus its hold within this.
pub const RUNNER_TIMEOUT: Duration = Duration::from_secs(60);
/// After the runner has exited, the simulated robot reports within this.
pub const SIM_ROBOT_TIMEOUT: Duration = Duration::from_secs(15);
/// The simulated robot calls the runner gone after this long without a command \[ms\].
pub const SIM_ROBOT_IDLE_MS: u64 = 300;
/// Cycles of the runner's trace kept for the plots (20 s at 1 kHz).
pub const TRACE_CYCLES: usize = 20_000;
/// The demo's watchdog, appended to [`runner_config`]: on a shared machine the robot process
/// is sometimes late by a few periods; then the runner sees no fresh state for those cycles
/// (two answers that queue up meanwhile are no sequence gap: the runner judges gaps at the
/// oldest state it drains). Deployment keeps the default (3 cycles); the watchdog cases have
/// their own end-to-end tests.
pub const DEMO_WATCHDOG: &str = "\n[watchdog]\nstale_cycles = 20\n";
/// The figure the issue asks for: the runner's max error within this fraction of the
/// simulator's. The demo also holds the max error after [`TRANSIENT_S`], the final error and
/// the duration to it ([`comparison_failures`]).
pub const MAX_ERROR_REL_TOLERANCE: f64 = 0.05;
/// Both runs start from p(0) plus the same initial error (`THESIS_INITIAL_ERROR`, norm
/// 0.1 rad), which is the max error of both and so makes the figure agree whatever
/// the loop does; the errors after this time \[s\] are what the loop made of it.
pub const TRANSIENT_S: f64 = 0.05;

/// Arguments of `toptrack demo`.
#[derive(clap::Args, Debug, Clone, Default)]
pub struct DemoArgs {
    /// Print exactly the summary object as JSON.
    #[arg(long)]
    pub json: bool,
    /// Write the plots (tracking error, s and ṡ² against time) into this directory.
    #[arg(long)]
    pub plot: Option<PathBuf>,
    /// Work in this directory and keep it (table, runner.toml, metrics.json, sim-robot.json,
    /// logs); default: a temporary directory, removed at the end.
    #[arg(long)]
    pub keep: Option<PathBuf>,
    /// Pace the simulated robot in real time instead of lockstep (see the module docs).
    #[arg(long)]
    pub real_time: bool,
    /// Replace the files a previous demo left in the --keep or --plot directory (refused
    /// otherwise: the demo never overwrites a file that was not named on the command line).
    #[arg(long)]
    pub force: bool,
    /// Point mass (kg) at the flange of the simulated robot that the runner's model does not
    /// know, in [0, 10000] (default: 0).
    #[arg(long, allow_negative_numbers = true, default_value_t = 0.0)]
    pub plant_payload_kg: f64,
    /// The simulated robot's start q(0) − p(0) (rad), one value per joint, comma separated
    /// (default: the thesis's error of norm 0.1). The runner refuses to arm beyond its start
    /// tolerance (0.2 rad).
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    pub initial_error: Option<Vec<f64>>,
    /// Plan robust sets that cover an unknown payload at the flange up to this mass \[kg\], on
    /// top of the thesis's R = 0.5 (as `plan --payload-kg`).
    #[arg(long, allow_negative_numbers = true)]
    pub payload_kg: Option<f64>,
    /// Plan robust sets that cover a tracking error up to this norm \[rad\] (as `plan
    /// --error-radius`); the runner's following-error windows and start tolerance then
    /// default to it.
    #[arg(long, allow_negative_numbers = true)]
    pub error_radius: Option<f64>,
}

/// The files the demo writes into its working directory (`--keep`).
pub const WORK_FILES: [&str; 7] = [
    "robot.urdf",
    "path.toml",
    "table.topt",
    "runner.toml",
    "metrics.json",
    "sim-robot.log",
    "runner.log",
];

/// Percentiles in µs (the runner's histograms).
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq)]
pub struct Percentiles {
    /// Median.
    pub p50: f64,
    /// 99th percentile.
    pub p99: f64,
    /// 99.9th percentile.
    pub p999: f64,
    /// Maximum.
    pub max: f64,
}

/// `toptrack demo --json` (the object of issue 6).
#[derive(Debug, Clone, Serialize)]
pub struct DemoReport {
    /// The runner reached the path end and held (`final_state` Done, exit 0).
    pub completed: bool,
    /// The runner's final state.
    pub final_state: String,
    /// Tracking duration \[s\].
    pub duration_s: f64,
    /// Max ‖q − p(s)‖ the runner measured \[rad\].
    pub max_error_rad: f64,
    /// Ticks with a clamped torque.
    pub clamped_ticks: u64,
    /// Cycles that overran their deadline.
    pub overruns: u64,
    /// Cycles run.
    pub cycles: u64,
    /// Wake-up jitter \[µs\].
    pub jitter_us: Percentiles,
    /// Compute time per cycle \[µs\].
    pub compute_us: Percentiles,
    /// `toptrack simulate`'s TOPT max error on the same scenario \[rad\].
    pub simulated_max_error_rad: f64,
    /// Max ‖q − p(s)‖ the runner measured at t ≥ [`TRANSIENT_S`] up to the path end \[rad\].
    pub max_error_after_50ms_rad: f64,
    /// The same for `toptrack simulate` \[rad\].
    pub simulated_max_error_after_50ms_rad: f64,
    /// ‖q − p(s)‖ when the runner reached the path end \[rad\].
    pub final_error_rad: f64,
    /// The same for `toptrack simulate` \[rad\].
    pub simulated_final_error_rad: f64,
    /// `toptrack simulate`'s TOPT duration \[s\].
    pub simulated_duration_s: f64,
    /// The runner's exit code (0 done, 2 refused to arm, 3 safety stop, 4 fault).
    pub exit_code: Option<i32>,
    /// What ended tracking when it was not the path end (a following error, a refused start,
    /// a watchdog), else `null`.
    pub stop_reason: Option<String>,
    /// The simulated robot's unmodelled payload \[kg\].
    pub plant_payload_kg: f64,
    /// ‖q(0) − p(0)‖ of the simulated robot \[rad\].
    pub initial_error_rad: f64,
    /// What the table's robust sets were derived to cover (`--payload-kg`, `--error-radius`),
    /// `null` for the thesis's bare R.
    pub coverage: Option<crate::coverage::CoverageInputs>,
}

/// The error figures of one TOPT run, from its trace (the error at each step, at the step's
/// start time) and its tracking duration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ErrorFigures {
    /// Max error over `TRANSIENT_S ≤ t ≤ duration` \[rad\].
    pub max_after_transient_rad: f64,
    /// The error of the first sample at `t ≥ duration` (the path end), else of the last \[rad\].
    pub final_rad: f64,
}

/// [`ErrorFigures`] of the trace `(t, error)` of a run that reached the path end at `duration_s`.
pub fn error_figures(t: &[f64], error: &[f64], duration_s: f64) -> ErrorFigures {
    // Steps are at multiples of the period: compare times with a margin far below it.
    const EPS: f64 = 1e-9;
    let samples = || t.iter().copied().zip(error.iter().copied());
    let max_after_transient_rad = samples()
        .filter(|&(ti, _)| ti >= TRANSIENT_S - EPS && ti <= duration_s + EPS)
        .map(|(_, e)| e)
        .fold(0.0, f64::max);
    let final_rad = samples()
        .find(|&(ti, _)| ti >= duration_s - EPS)
        .or_else(|| samples().next_back())
        .map_or(f64::NAN, |(_, e)| e);
    ErrorFigures {
        max_after_transient_rad,
        final_rad,
    }
}

/// The part of the runner's metrics JSON the demo reads.
#[derive(Debug, Clone, Deserialize)]
struct RunnerMetrics {
    final_state: String,
    trigger: Option<String>,
    completed: bool,
    cycles: u64,
    clamped_ticks: u64,
    max_error_rad: f64,
    duration_s: f64,
    sched_fifo: bool,
    #[serde(default)]
    trace: Vec<TracePoint>,
    metrics: RunnerTiming,
}

#[derive(Debug, Clone, Deserialize)]
struct RunnerTiming {
    overruns: u64,
    jitter_us: Percentiles,
    compute_us: Percentiles,
}

/// One runner trace sample (`rt-runner` telemetry `TraceSample`).
#[derive(Debug, Clone, Copy, Deserialize)]
struct TracePoint {
    t: f64,
    s: f64,
    sd: f64,
    error_rad: f64,
}

/// A child process that is killed (and reaped) when dropped: no path out of the demo leaves
/// one running.
struct ChildGuard {
    name: &'static str,
    child: Option<Child>,
}

impl ChildGuard {
    fn spawn(name: &'static str, cmd: &mut Command) -> Result<Self> {
        let child = cmd
            .spawn()
            .with_context(|| format!("cannot start the {name} process"))?;
        Ok(ChildGuard {
            name,
            child: Some(child),
        })
    }

    /// Wait up to `timeout`; on timeout kill it and fail naming it.
    fn wait(&mut self, timeout: Duration, log: &Path) -> Result<(ExitStatus, String)> {
        let t0 = Instant::now();
        let child = self.child.as_mut().expect("waited once");
        loop {
            if let Some(status) = child.try_wait()? {
                let mut out = String::new();
                if let Some(mut o) = child.stdout.take() {
                    o.read_to_string(&mut out)?;
                }
                self.child = None;
                return Ok((status, out));
            }
            if t0.elapsed() > timeout {
                bail!(
                    "the {} process did not finish within {} s: killed (its log: {})",
                    self.name,
                    timeout.as_secs(),
                    log.display()
                );
            }
            std::thread::sleep(Duration::from_millis(10));
        }
    }
}

impl Drop for ChildGuard {
    fn drop(&mut self) {
        if let Some(c) = &mut self.child {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

/// The working directory: `--keep`, or a fresh temporary one removed on drop.
struct WorkDir {
    path: PathBuf,
    remove: bool,
}

impl WorkDir {
    fn new(keep: Option<&Path>) -> Result<Self> {
        let (path, remove) = match keep {
            Some(p) => (p.to_path_buf(), false),
            None => (
                std::env::temp_dir().join(format!("toptrack-demo-{}", std::process::id())),
                true,
            ),
        };
        std::fs::create_dir_all(&path)
            .with_context(|| format!("cannot create the demo directory {}", path.display()))
            .bad_input()?;
        Ok(WorkDir { path, remove })
    }
}

impl Drop for WorkDir {
    fn drop(&mut self) {
        if self.remove {
            let _ = std::fs::remove_dir_all(&self.path);
        }
    }
}

/// `runner.toml` for the demo's table (top-level keys, `[robot]` and `[stop]`; callers may
/// append other sections). `lockstep`: the robot is `sim-robot --lockstep`, and the runner
/// waits for each of its answers instead of stepping on a late one's predecessor.
pub fn runner_config(
    robot_name: &str,
    urdf: &Path,
    model_hash: &[u8; 32],
    metrics: &Path,
    lockstep: bool,
) -> String {
    format!(
        "# Written by `toptrack demo`.\n\
         transport = \"iceoryx2\"\n\
         period_us = 1000\n\
         log_level = \"info\"\n\
         metrics = \"{}\"\n\
         trace_cycles = {TRACE_CYCLES}\n\
         lockstep = {lockstep}\n\
         \n\
         [robot]\n\
         name = \"{robot_name}\"\n\
         urdf = \"{}\"\n\
         model_hash = \"{}\"\n\
         \n\
         [stop]\n\
         hold_ms = 200\n",
        metrics.display(),
        urdf.display(),
        hex(model_hash)
    )
}

fn join(v: &[f64]) -> String {
    v.iter()
        .map(|x| format!("{x:e}"))
        .collect::<Vec<_>>()
        .join(",")
}

/// Everything a demo run produced.
#[derive(Debug, Clone)]
pub struct DemoOutcome {
    /// The summary.
    pub report: DemoReport,
    /// The simulated robot's JSON line.
    pub sim_robot: serde_json::Value,
    /// What ended the runner's tracking.
    pub trigger: Option<String>,
    /// Whether the runner got SCHED_FIFO.
    pub sched_fifo: bool,
    /// Where the files are (gone after the run unless `--keep`).
    pub dir: PathBuf,
}

/// Run the demo (see the module docs); `exe` is the `toptrack` executable to start the two
/// processes from.
pub fn run_demo(args: &DemoArgs, exe: &Path) -> Result<DemoOutcome> {
    crate::input::refuse_flag(
        "--force",
        args.force && args.keep.is_none() && args.plot.is_none(),
        "it replaces files in the --keep or --plot directory, and neither is given",
    )?;
    crate::input::finite_in(
        "--plant-payload-kg",
        args.plant_payload_kg,
        0.0,
        crate::input::MAX_PAYLOAD_KG,
        " kg",
    )?;
    let coverage = crate::plan::coverage_inputs(
        args.error_radius,
        args.payload_kg,
        PlanOptions::thesis().radius,
    );
    if let Some(c) = &coverage {
        c.validate()?;
    }
    let initial_error = args
        .initial_error
        .clone()
        .unwrap_or_else(|| THESIS_INITIAL_ERROR.to_vec());
    crate::input::check_joint_list(
        "--initial-error",
        &initial_error,
        THESIS_INITIAL_ERROR.len(),
        |e| e.abs() <= simulate::MAX_INITIAL_ERROR_RAD,
        &format!(
            "[-{m}, {m}] rad (the built-in robot)",
            m = simulate::MAX_INITIAL_ERROR_RAD
        ),
    )?;
    let work = WorkDir::new(args.keep.as_deref())?;
    let dir = &work.path;
    // Nothing the user did not name is replaced without --force: every file is checked before
    // the first is written (a fresh temporary directory has none).
    let rules = crate::input::OutputRules {
        role: "demo file",
        inputs: &[],
        replace: crate::input::Replace::Forced(args.force || args.keep.is_none()),
    };
    let plot_rules = crate::input::OutputRules {
        role: "demo plot",
        replace: crate::input::Replace::Forced(args.force),
        ..rules
    };
    for name in WORK_FILES {
        crate::input::check_output(&dir.join(name), &rules)?;
    }
    if let Some(plot_dir) = &args.plot {
        crate::input::check_output(&crate::demo_plot::demo_plot_file(plot_dir), &plot_rules)?;
    }
    let urdf = dir.join("robot.urdf");
    let path_toml = dir.join("path.toml");
    crate::input::write_output(&urdf, crate::defaults::ROBOT_URDF.as_bytes(), &rules)?;
    crate::input::write_output(&path_toml, crate::defaults::PATH_TOML.as_bytes(), &rules)?;

    // 1. Plan.
    let chain = crate::urdf::parse_str(crate::defaults::ROBOT_URDF)
        .map_err(|e| anyhow!("built-in robot: {e}"))?;
    let path_file = PathFile::parse(crate::defaults::PATH_TOML).context("built-in path")?;
    let mut opts = PlanOptions::thesis();
    opts.coverage = coverage;
    let plan = plan_chain(&chain, crate::defaults::ROBOT_NAME, &path_file, &opts)
        .context("planning the default table")?;
    let table = dir.join("table.topt");
    crate::input::write_output(&table, &plan.bytes, &rules)?;
    let metrics = dir.join("metrics.json");
    let config = dir.join("runner.toml");
    let robot_name = format!("demo-{}", std::process::id());
    let runner_toml = runner_config(
        &robot_name,
        &urdf,
        &plan.data.model_hash,
        &metrics,
        !args.real_time,
    ) + DEMO_WATCHDOG;
    crate::input::write_output(&config, runner_toml.as_bytes(), &rules)?;

    // The simulator's figure first: computing it while the two processes run would load the
    // machine under them. Unsupervised: it is the law's figure for the comparison, whatever
    // the runner's supervision then does with the run.
    let sim_cfg = SimConfig {
        robot: urdf.clone(),
        path: path_toml.clone(),
        controllers: vec![Controller::Topt],
        plant_payload_kg: args.plant_payload_kg,
        coverage,
        initial_error: initial_error.clone(),
        supervision: None,
        ..SimConfig::thesis_ch6()
    };
    let simulated = simulate::simulate(&sim_cfg).context("the simulator's reference run")?;
    let simulated_topt = simulated
        .report
        .controllers
        .get(Controller::Topt.key())
        .ok_or_else(|| anyhow!("simulate returned no TOPT run"))?
        .clone();
    let simulated_trace = simulated
        .traces
        .get(&Controller::Topt)
        .ok_or_else(|| anyhow!("simulate returned no TOPT trace"))?;
    let simulated_figures = error_figures(
        &simulated_trace.t,
        &simulated_trace.error,
        simulated_topt.duration_s,
    );

    // 2. The two processes.
    let sim_log = dir.join("sim-robot.log");
    let runner_log = dir.join("runner.log");
    let mut sim = Command::new(exe);
    sim.arg("sim-robot")
        .args(["--transport", "iceoryx2", "--robot-name", &robot_name])
        .arg("--robot")
        .arg(&urdf)
        .arg("--table")
        .arg(&table)
        .arg(format!("--initial-error={}", join(&initial_error)))
        .arg(format!("--plant-payload-kg={:e}", args.plant_payload_kg))
        .args(["--idle-ms", &SIM_ROBOT_IDLE_MS.to_string()])
        .stdout(Stdio::piped())
        .stderr(std::fs::File::create(&sim_log)?);
    if !args.real_time {
        sim.arg("--lockstep");
    }
    let mut sim = ChildGuard::spawn("sim-robot", &mut sim)?;
    let mut runner = Command::new(exe);
    runner
        .arg("runner")
        .arg("--table")
        .arg(&table)
        .arg("--config")
        .arg(&config)
        .stdout(Stdio::null())
        .stderr(std::fs::File::create(&runner_log)?);
    let mut runner = ChildGuard::spawn("runner", &mut runner)?;

    // 3. Collect.
    let (runner_status, _) = runner.wait(RUNNER_TIMEOUT, &runner_log)?;
    let (sim_status, sim_out) = sim.wait(SIM_ROBOT_TIMEOUT, &sim_log)?;
    let read_log = |p: &Path| std::fs::read_to_string(p).unwrap_or_default();
    let m: RunnerMetrics = match std::fs::read_to_string(&metrics) {
        Ok(text) => serde_json::from_str(&text)
            .with_context(|| format!("the runner's metrics {}", metrics.display()))?,
        Err(_) => bail!(
            "the runner ({runner_status}) wrote no metrics to {}; its log:\n{}",
            metrics.display(),
            read_log(&runner_log)
        ),
    };
    let sim_robot: serde_json::Value = serde_json::from_str(sim_out.lines().last().unwrap_or(""))
        .map_err(|_| {
        anyhow!(
            "the sim-robot ({sim_status}) printed no report; its log:\n{}",
            read_log(&sim_log)
        )
    })?;
    let (trace_t, trace_error): (Vec<f64>, Vec<f64>) =
        m.trace.iter().map(|p| (p.t, p.error_rad)).unzip();
    let figures = error_figures(&trace_t, &trace_error, m.duration_s);
    let report = DemoReport {
        completed: m.completed && runner_status.success(),
        final_state: m.final_state.clone(),
        duration_s: m.duration_s,
        max_error_rad: m.max_error_rad,
        clamped_ticks: m.clamped_ticks,
        overruns: m.metrics.overruns,
        cycles: m.cycles,
        jitter_us: m.metrics.jitter_us,
        compute_us: m.metrics.compute_us,
        simulated_max_error_rad: simulated_topt.max_error_rad,
        max_error_after_50ms_rad: figures.max_after_transient_rad,
        simulated_max_error_after_50ms_rad: simulated_figures.max_after_transient_rad,
        final_error_rad: figures.final_rad,
        simulated_final_error_rad: simulated_figures.final_rad,
        simulated_duration_s: simulated_topt.duration_s,
        exit_code: runner_status.code(),
        stop_reason: m.trigger.clone().filter(|_| !m.completed),
        plant_payload_kg: args.plant_payload_kg,
        initial_error_rad: initial_error.iter().map(|e| e * e).sum::<f64>().sqrt(),
        coverage,
    };
    if let Some(plot_dir) = &args.plot {
        let topt = simulated.traces.get(&Controller::Topt);
        crate::demo_plot::plot_demo(plot_dir, &trace_of(&m.trace), topt, &plot_rules)?;
    }
    Ok(DemoOutcome {
        report,
        sim_robot,
        trigger: m.trigger,
        sched_fifo: m.sched_fifo,
        dir: dir.clone(),
    })
}

fn trace_of(points: &[TracePoint]) -> simulate::Trace {
    let mut t = simulate::Trace::default();
    for p in points {
        t.t.push(p.t);
        t.s.push(p.s);
        t.x.push(p.sd * p.sd);
        t.error.push(p.error_rad);
    }
    t
}

/// Which of the runner's figures are not within [`MAX_ERROR_REL_TOLERANCE`] of the
/// simulator's: the max error (the figure), the max error after [`TRANSIENT_S`], the
/// final error and the duration. Empty when all are.
pub fn comparison_failures(r: &DemoReport) -> Vec<String> {
    [
        ("max error", r.max_error_rad, r.simulated_max_error_rad),
        (
            "max error after 50 ms",
            r.max_error_after_50ms_rad,
            r.simulated_max_error_after_50ms_rad,
        ),
        (
            "final error",
            r.final_error_rad,
            r.simulated_final_error_rad,
        ),
        ("duration", r.duration_s, r.simulated_duration_s),
    ]
    .into_iter()
    .filter(|&(_, runner, simulated)| {
        // Written so that a NaN figure counts as a failure.
        let within = (runner - simulated).abs() <= MAX_ERROR_REL_TOLERANCE * simulated.abs();
        !within
    })
    .map(|(what, runner, simulated)| format!("{what} {runner:.5} vs simulate {simulated:.5}"))
    .collect()
}

/// Run `toptrack demo`: fails (non-zero exit) unless the path completed.
pub fn run(args: &DemoArgs) -> Result<()> {
    let exe = std::env::current_exe().context("cannot locate the toptrack executable")?;
    let out = run_demo(args, &exe)?;
    let r = &out.report;
    if args.json {
        println!("{}", serde_json::to_string_pretty(r)?);
    } else {
        println!(
            "runner: {} ({}), {} cycles, SCHED_FIFO {}",
            r.final_state,
            out.trigger.as_deref().unwrap_or("-"),
            r.cycles,
            out.sched_fifo
        );
        let failures = comparison_failures(r);
        println!(
            "path: completed {}, duration {:.3} s (simulate: {:.3} s), max error {:.4} rad \
             (simulate: {:.4} rad), after 50 ms {:.5} rad (simulate: {:.5} rad), final {:.5} rad \
             (simulate: {:.5} rad): {}; {} clamped ticks",
            r.completed,
            r.duration_s,
            r.simulated_duration_s,
            r.max_error_rad,
            r.simulated_max_error_rad,
            r.max_error_after_50ms_rad,
            r.simulated_max_error_after_50ms_rad,
            r.final_error_rad,
            r.simulated_final_error_rad,
            if failures.is_empty() {
                "all within 5 %".to_string()
            } else {
                format!("NOT within 5 %: {}", failures.join(", "))
            },
            r.clamped_ticks
        );
        let p = |x: &Percentiles| format!("{:.1}/{:.1}/{:.1}/{:.1}", x.p50, x.p99, x.p999, x.max);
        println!(
            "timing [µs p50/p99/p99.9/max]: wake-up jitter {}, compute {}; {} overruns",
            p(&r.jitter_us),
            p(&r.compute_us),
            r.overruns
        );
        println!("sim-robot: {}", out.sim_robot);
        if let Some(d) = &args.plot {
            println!("plots written to {}", d.display());
        }
        if args.keep.is_some() {
            println!("files kept in {}", out.dir.display());
        }
    }
    if r.completed {
        return Ok(());
    }
    let message = format!(
        "the demo did not complete: runner {} ({}), exit {}",
        r.final_state,
        out.trigger.as_deref().unwrap_or("-"),
        r.exit_code
            .map_or_else(|| "by a signal".to_string(), |c| c.to_string())
    );
    // The runner's own verdict is the demo's: a refused start is bad input, a safety stop 3,
    // a fault 4; anything else failed (1).
    match r.exit_code.and_then(|c| u8::try_from(c).ok()) {
        Some(crate::input::EXIT_BAD_INPUT) => Err(crate::input::bad(message)),
        Some(code @ (crate::input::EXIT_SAFETY_STOP | crate::input::EXIT_FAULT)) => {
            Err(anyhow::Error::new(crate::input::EndedRun { code, message }))
        }
        _ => bail!(message),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn report(after_transient: f64, final_error: f64, duration_s: f64) -> DemoReport {
        let p = Percentiles {
            p50: 1.0,
            p99: 2.0,
            p999: 3.0,
            max: 4.0,
        };
        DemoReport {
            completed: true,
            final_state: "Done".into(),
            duration_s,
            max_error_rad: 0.1,
            clamped_ticks: 0,
            overruns: 0,
            cycles: 1200,
            jitter_us: p,
            compute_us: p,
            simulated_max_error_rad: 0.1,
            max_error_after_50ms_rad: after_transient,
            simulated_max_error_after_50ms_rad: 0.02,
            final_error_rad: final_error,
            simulated_final_error_rad: 0.004,
            simulated_duration_s: 1.0,
            exit_code: Some(0),
            stop_reason: None,
            plant_payload_kg: 0.0,
            initial_error_rad: 0.1,
            coverage: None,
        }
    }

    #[test]
    fn figures_skip_the_initial_transient_and_take_the_error_at_the_path_end() {
        // 1 ms steps: the initial error 0.1 decays to 0.01 by 20 ms, a bump of 0.03 at 0.5 s,
        // the path end at 1 s (0.004), hold steps after it (0.5, ignored).
        let t: Vec<f64> = (0..1200).map(|k| k as f64 * 1e-3).collect();
        let error: Vec<f64> = t
            .iter()
            .map(|&ti| match ti {
                _ if ti < 0.02 => 0.1 - 4.5 * ti,
                _ if (ti - 0.5).abs() < 1e-6 => 0.03,
                _ if (ti - 1.0).abs() < 1e-6 => 0.004,
                _ if ti > 1.0 => 0.5,
                _ => 0.01,
            })
            .collect();
        let f = error_figures(&t, &error, 1.0);
        assert_eq!(f.max_after_transient_rad, 0.03);
        assert_eq!(f.final_rad, 0.004);
    }

    /// Both runs share the initial error, so the figure matches whatever the loop does:
    /// the other figures are what can tell them apart.
    #[test]
    fn the_comparison_fails_on_the_figures_the_initial_error_hides() {
        assert!(comparison_failures(&report(0.0201, 0.0041, 1.001)).is_empty());
        let off = comparison_failures(&report(0.03, 0.004, 1.0));
        assert_eq!(off.len(), 1, "{off:?}");
        assert!(off[0].starts_with("max error after 50 ms"), "{off:?}");
        assert!(comparison_failures(&report(0.02, 0.008, 1.0))[0].starts_with("final error"));
        assert!(comparison_failures(&report(0.02, 0.004, 1.2))[0].starts_with("duration"));
    }
}
