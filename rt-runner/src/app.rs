//! Start-up and shutdown around the loop (non-RT): table + config → [`Params`], logger, signals,
//! `mlockall`, the RT thread, metrics output. `main.rs` only parses flags and calls [`run`].

use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};

use serde::Serialize;
use toptrack_core::dynamics::Robot;
use toptrack_core::table::TableView;

use crate::bus::Bus;
use crate::bus::can::{CanConfig, socketcan};
use crate::bus::iceoryx2::Iceoryx2Bus;
use crate::config::{Config, Transport, parse_hash};
use crate::controller::Controller;
use crate::cycle::{MonotonicClock, Outcome, Params, RunState, Runner};
use crate::motion::{HoldLaw, Motion};
use crate::telemetry::{LogDrain, MetricsReport, TraceSample, TrackingErrorProbe, TrackingSummary};
use crate::{files, rt, telemetry};

/// Start-up failure (before the loop), with a message for the operator.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct AppError(pub String);

impl core::fmt::Display for AppError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for AppError {}

fn e(s: impl Into<String>) -> AppError {
    AppError(s.into())
}

/// What `--metrics` writes and what is printed at exit.
#[derive(Debug, Clone, Serialize)]
pub struct RunReport {
    /// `"Done"` / `"Fault"`.
    pub final_state: String,
    /// What ended tracking.
    pub trigger: Option<String>,
    /// Process exit code.
    pub exit_code: u8,
    /// Whether the path end was reached.
    pub completed: bool,
    /// Cycles run.
    pub cycles: u64,
    /// Ticks with a clamped torque.
    pub clamped_ticks: u64,
    /// Controller fallback ticks.
    pub fallback_ticks: u64,
    /// Cycles skipped waiting for a lockstep robot (`lockstep = true`).
    pub lockstep_waits: u64,
    /// Last path position.
    pub s: f64,
    /// Whether the RT thread ran SCHED_FIFO.
    pub sched_fifo: bool,
    /// Whether memory was locked.
    pub mlocked: bool,
    /// Tracking error and duration (`max_error_rad`, `final_error_rad`, `duration_s`,
    /// `tracking_steps` at the top level of the JSON).
    #[serde(flatten)]
    pub tracking: TrackingSummary,
    /// The first `trace_cycles` steps (config), absent when not requested.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub trace: Vec<TraceSample>,
    /// Timing.
    pub metrics: MetricsReport,
}

/// The position window when neither `watchdog.q_min`/`q_max` nor a robot model gives one (the
/// hold law without `robot.urdf`) \[rad\].
pub const FALLBACK_Q_WINDOW: f64 = 1e3;

/// The loop parameters for a table and a config. `position_limits` are the robot's own joint
/// position limits `[lower, upper]` (the URDF of the table's robot): the watchdog's position
/// window where `watchdog.q_min` / `q_max` are absent (±[`FALLBACK_Q_WINDOW`] without a model).
///
/// # Errors
/// Table limits of the wrong size, or a per-joint config array of the wrong length.
pub fn params<const DOF: usize>(
    cfg: &Config,
    table: &TableView<'_>,
    position_limits: Option<[[f64; 2]; DOF]>,
) -> Result<Params<DOF>, AppError> {
    cfg.check_dof(DOF).map_err(|x| e(x.to_string()))?;
    let arr = |v: &toptrack_core::table::F64s<'_>, what: &str| -> Result<[f64; DOF], AppError> {
        v.to_array::<DOF>()
            .ok_or_else(|| e(format!("table: {what} has the wrong length")))
    };
    let tl = table.torque_limits();
    let vl = table.velocity_limits();
    let (vlo, vhi) = (
        arr(&vl.lo, "velocity limits")?,
        arr(&vl.hi, "velocity limits")?,
    );
    let w = &cfg.watchdog;
    let window = position_limits.unwrap_or([[-FALLBACK_Q_WINDOW, FALLBACK_Q_WINDOW]; DOF]);
    let from_cfg = |v: &Option<Vec<f64>>, side: usize| -> [f64; DOF] {
        let mut out: [f64; DOF] = core::array::from_fn(|j| window[j][side]);
        if let Some(v) = v {
            out.copy_from_slice(v);
        }
        out
    };
    let mut qd_max = [0.0; DOF];
    for j in 0..DOF {
        qd_max[j] = vlo[j].abs().max(vhi[j].abs()) * w.velocity_margin;
    }
    if let Some(v) = &w.qd_max {
        qd_max.copy_from_slice(v);
    }
    let period_ns = cfg.period_us * 1000;
    Ok(Params {
        period_ns,
        stale_cycles: w.stale_cycles,
        stop_stale_cycles: w.stop_stale_cycles,
        arm_timeout_cycles: (w.arm_timeout_ms * 1_000_000).div_ceil(period_ns).max(1),
        max_seq_gap: w.max_seq_gap,
        freeze_cycles: w.freeze_cycles,
        freeze_min_speed: w.freeze_min_speed,
        q_min: from_cfg(&w.q_min, 0),
        q_max: from_cfg(&w.q_max, 1),
        qd_max,
        tau_min: arr(&tl.lo, "torque limits")?,
        tau_max: arr(&tl.hi, "torque limits")?,
        hold_cycles: (cfg.stop.hold_ms * 1_000_000).div_ceil(period_ns).max(1),
        max_cycles: cfg.max_cycles,
        lockstep: cfg.lockstep,
    })
}

/// Whether the law loads `robot.urdf` and so checks the table's robot model against it
/// ([`load_robot`] refuses a model-hash mismatch).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum UrdfUse {
    /// The TOPT law: the URDF is loaded and its model hash compared with the table's.
    Loaded,
    /// A law without a model (`--controller hold`): a `robot.urdf` is not even read.
    Ignored,
}

/// The warning when nothing checks that the table was planned for this robot: the model is
/// checked by `robot.model_hash`, or by a law that loads `robot.urdf` ([`UrdfUse::Loaded`]);
/// a `robot.urdf` the law ignores checks nothing.
#[must_use]
pub fn unchecked_model_warning(cfg: &Config, urdf: UrdfUse) -> Option<&'static str> {
    if cfg.robot.model_hash.is_some() || (urdf == UrdfUse::Loaded && cfg.robot.urdf.is_some()) {
        None
    } else if cfg.robot.urdf.is_some() {
        Some(
            "robot.model_hash is not set and this law does not load robot.urdf: the table's robot \
             model is not checked (set robot.model_hash to the table's hash, see `toptrack inspect`)",
        )
    } else {
        Some(
            "neither robot.model_hash nor robot.urdf is set: the table's robot model is not checked",
        )
    }
}

/// Parse the table and check it against the config (model hash; [`unchecked_model_warning`]
/// when nothing checks it).
///
/// # Errors
/// Parse errors, a model mismatch, more joints than [`MAX_DOF`](crate::messages::MAX_DOF).
pub fn check_table<'a>(
    cfg: &Config,
    bytes: &'a [u8],
    urdf: UrdfUse,
) -> Result<TableView<'a>, AppError> {
    let t = TableView::parse(bytes).map_err(|x| e(format!("table: {x}")))?;
    if let Some(h) = cfg.robot.model_hash.as_deref().and_then(parse_hash) {
        t.check_model_hash(&h)
            .map_err(|x| e(format!("table was planned for another robot: {x}")))?;
    }
    if let Some(w) = unchecked_model_warning(cfg, urdf) {
        log::warn!("{w}");
    }
    if t.dof() == 0 || t.dof() > crate::messages::MAX_DOF {
        return Err(e(format!(
            "table has {} joints; the runner supports 1..={}",
            t.dof(),
            crate::messages::MAX_DOF
        )));
    }
    Ok(t)
}

/// Lowercase hex of a hash.
#[must_use]
pub fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

/// The robot model the law computes torques with: `robot.urdf` under the gravity vector the
/// table records ([`TableView::gravity`]), built exactly as `toptrack plan` builds it, and refused
/// unless its [`Robot::model_hash`] (every segment and the gravity) equals the table's.
///
/// # Errors
/// No `robot.urdf`, an unreadable or unsupported URDF, a joint count other than the table's, or
/// a model-hash mismatch (the message names both hashes and the URDF).
pub fn load_robot<const DOF: usize>(
    cfg: &Config,
    table: &TableView<'_>,
) -> Result<Robot<DOF>, AppError> {
    let Some(path) = &cfg.robot.urdf else {
        return Err(e(
            "config key `robot.urdf` is required by --controller topt: the computed-torque law \
             (thesis Eq. 6.5) needs the robot's dynamics, which the table does not carry",
        ));
    };
    let shown = path.display();
    let chain = crate::urdf::load_file(path).map_err(|x| e(format!("robot.urdf {shown}: {x}")))?;
    if chain.dof() != DOF {
        return Err(e(format!(
            "robot.urdf {shown} has {} moving joints, the table has {DOF}",
            chain.dof()
        )));
    }
    let mut robot = chain
        .robot::<DOF>(table.gravity())
        .map_err(|x| e(format!("robot.urdf {shown}: {x}")))?;
    if let Some(g) = table.grasp() {
        // The planner's model holds the grasped object on the cup's link.
        robot = g
            .object
            .robot_holding(&robot, g.frame)
            .map_err(|x| e(format!("the table's grasp on robot.urdf {shown}: {x}")))?;
    }
    let hash = robot.model_hash();
    if table.check_model_hash(&hash).is_ok() {
        return Ok(robot);
    }
    Err(e(format!(
        "the table was planned for robot model hash {}, but robot.urdf {shown} (under the \
         table's gravity {:?} m/s²) hashes to {}: the table belongs to another robot model (the \
         hash covers every joint, link inertia and limit); re-plan with `toptrack plan --robot \
         {shown} …`, or set robot.urdf to the URDF the table was planned with",
        hex(table.model_hash()),
        table.gravity(),
        hex(&hash)
    )))
}

/// Open the configured transport (inside the RT thread).
///
/// # Errors
/// Transport creation failed or is not built.
pub fn open_bus(cfg: &Config, dof: usize) -> Result<Box<dyn Bus>, AppError> {
    match cfg.transport {
        Transport::Iceoryx2 => Iceoryx2Bus::open(&cfg.robot.name, dof)
            .map(|b| Box::new(b) as Box<dyn Bus>)
            .map_err(|x| e(format!("iceoryx2: {x}"))),
        Transport::Can => {
            let table = cfg.can.clone().unwrap_or_default();
            let can = CanConfig::from_toml_value(toml::Value::Table(table))
                .map_err(|x| e(x.to_string()))?;
            if can.joints.len() != dof {
                return Err(e(format!(
                    "config key `can.joints`: {} joints configured, the table has {dof}",
                    can.joints.len()
                )));
            }
            socketcan::open_bus(can)
                .map(|b| Box::new(b) as Box<dyn Bus>)
                .map_err(|x| e(format!("SocketCAN: {x}")))
        }
        Transport::Replay => Err(e("transport = \"replay\" is for tests only")),
    }
}

/// Run one table with controller `make_ctrl()` (constructed in the RT thread). Logger, signals,
/// `mlockall`, RT thread, metrics. `position_limits`: see [`params`].
///
/// # Errors
/// Start-up failures; a run that ends in `Fault` is an `Ok` report with a non-zero exit code.
pub fn run<const DOF: usize, C, F>(
    cfg: &Config,
    table: &TableView<'_>,
    position_limits: Option<[[f64; 2]; DOF]>,
    make_ctrl: F,
) -> Result<RunReport, AppError>
where
    C: Controller<DOF>,
    F: FnOnce() -> C + Send,
{
    let params = params::<DOF>(cfg, table, position_limits)?;
    let path = table
        .path::<DOF>()
        .map_err(|x| e(format!("table: path: {x:?}")))?;
    let dt_s = params.period_ns as f64 * 1e-9;
    let trace_cycles = cfg.trace_cycles;
    if let Err(errno) = rt::install_stop_signals() {
        log::warn!("cannot install SIGINT/SIGTERM handlers (errno {errno})");
    }
    let mlocked = if cfg.lock_memory {
        match rt::lock_memory() {
            Ok(()) => true,
            Err(errno) => {
                log::warn!(
                    "mlockall failed (errno {errno}: needs CAP_IPC_LOCK / RLIMIT_MEMLOCK): running best-effort, page faults possible"
                );
                false
            }
        }
    } else {
        false
    };
    let stop: &'static AtomicBool = &rt::STOP_REQUESTED;
    let (cpu, prio) = (cfg.cpu, cfg.priority);
    let result = std::thread::scope(|scope| {
        std::thread::Builder::new()
            .name("toptrack-rt".into())
            .stack_size(1 << 20)
            .spawn_scoped(scope, move || -> Result<(Outcome, MetricsReport, TrackingSummary, Vec<TraceSample>, bool), AppError> {
                let fifo = setup_rt_thread(cpu, prio);
                let bus = open_bus(cfg, DOF)?;
                let ctrl = TrackingErrorProbe::new(make_ctrl(), path, dt_s, trace_cycles);
                let mut runner = Runner::new(bus, ctrl, MonotonicClock, params, stop);
                log::info!(
                    "running {} joints over {} every {} µs (SCHED_FIFO: {fifo}, mlockall: {mlocked})",
                    DOF,
                    runner.bus.name(),
                    cfg.period_us
                );
                let outcome = runner.run();
                Ok((
                    outcome,
                    runner.metrics.report(),
                    runner.ctrl.summary(),
                    runner.ctrl.trace().to_vec(),
                    fifo,
                ))
            })
            .map_err(|x| e(format!("cannot spawn the RT thread: {x}")))?
            .join()
            .map_err(|_| e("the RT thread panicked"))?
    });
    let (outcome, metrics, tracking, trace, fifo) = result?;
    Ok(RunReport {
        final_state: format!("{:?}", outcome.final_state),
        trigger: outcome.trigger.map(|r| format!("{r}")),
        exit_code: outcome.exit_code(),
        completed: outcome.final_state == RunState::Done && outcome.exit_code() == 0,
        cycles: outcome.cycles,
        clamped_ticks: outcome.clamped_ticks,
        fallback_ticks: outcome.fallback_ticks,
        lockstep_waits: outcome.lockstep_waits,
        s: outcome.s,
        sched_fifo: fifo,
        mlocked,
        tracking,
        trace,
        metrics,
    })
}

/// SCHED_FIFO at `prio` and the pin to `cpu` for the calling (RT) thread, each refusal
/// warned about once; whether the thread runs SCHED_FIFO.
fn setup_rt_thread(cpu: Option<usize>, prio: i32) -> bool {
    let rep = rt::setup_current_thread(cpu, prio);
    if let Err(errno) = rep.fifo {
        log::warn!(
            "SCHED_FIFO priority {prio} refused (errno {errno}: needs CAP_SYS_NICE / \
             RLIMIT_RTPRIO): running best-effort at normal priority"
        );
    }
    if let (Err(errno), Some(c)) = (rep.pinned, cpu) {
        log::warn!("cannot pin to CPU {c} (errno {errno}): running unpinned");
    }
    rt::current_policy() == libc::SCHED_FIFO
}

/// What a motion service run did ([`serve_motions`]).
#[derive(Debug, Clone, Serialize)]
pub struct ServeReport {
    /// Motions that ran to their end, held (exit code 0).
    pub finished: u64,
    /// Motions that ended otherwise (a stop, a fault).
    pub stopped: u64,
    /// Motions refused (at submission or at their start).
    pub refused: u64,
    /// `"Done"` / `"Fault"` at the end.
    pub final_state: String,
    /// The process exit code: the last motion's, as a single table's run.
    pub exit_code: u8,
    /// Cycles run.
    pub cycles: u64,
    /// Timing.
    pub metrics: MetricsReport,
}

/// Runs `first`, then every motion a client submits over the motion service
/// ([`crate::service`]), back to back ([`crate::motion::serve`]), until a signal or a fault.
/// `make` turns a submitted table into a motion (off the RT thread: this thread answers the
/// service). `params` are the loop's (the torque clamp follows each motion's table).
///
/// # Errors
/// Start-up failures (the RT thread, the service).
pub fn serve_motions<const DOF: usize>(
    cfg: &Config,
    params: Params<DOF>,
    first: Motion<DOF>,
    hold: HoldLaw<DOF>,
    mut make: impl FnMut(u64, &[u8]) -> Result<Motion<DOF>, String>,
) -> Result<ServeReport, AppError> {
    if let Err(errno) = rt::install_stop_signals() {
        log::warn!("cannot install SIGINT/SIGTERM handlers (errno {errno})");
    }
    if cfg.lock_memory
        && let Err(errno) = rt::lock_memory()
    {
        log::warn!("mlockall failed (errno {errno}): running best-effort, page faults possible");
    }
    let mut server =
        crate::service::MotionServer::open(&cfg.robot.name).map_err(|x| e(x.to_string()))?;
    let (mut queue, mut feed) = crate::motion::handoff::<DOF>(MOTION_QUEUE_DEPTH);
    let (mut events_tx, mut events_rx) = rtrb::RingBuffer::new(4 * MOTION_QUEUE_DEPTH + 8);
    let first_id = first.id;
    queue
        .submit(Box::new(first))
        .map_err(|_| e("the motion queue refused the first motion"))?;
    let settings = crate::motion::LawSettings {
        dt_s: cfg.period_us as f64 * 1e-6,
        observer_gain: cfg.law.observer_gain(),
    };
    let stop: &'static AtomicBool = &rt::STOP_REQUESTED;
    let rt_done = AtomicBool::new(false);
    let cancel = AtomicBool::new(false);
    let (cpu, prio) = (cfg.cpu, cfg.priority);
    let mut counts = (0u64, 0u64, 0u64);
    let result = std::thread::scope(|scope| {
        let rt_thread = std::thread::Builder::new()
            .name("toptrack-rt".into())
            .stack_size(1 << 20)
            .spawn_scoped(
                scope,
                || -> Result<(crate::cycle::Outcome, MetricsReport), AppError> {
                    setup_rt_thread(cpu, prio);
                    let bus = match open_bus(cfg, DOF) {
                        Ok(bus) => bus,
                        Err(x) => {
                            rt_done.store(true, Ordering::Release);
                            return Err(x);
                        }
                    };
                    let runner = Runner::new(bus, hold, MonotonicClock, params, stop);
                    let runner = crate::motion::serve(
                        runner,
                        &mut feed,
                        &cancel,
                        settings,
                        |_| !stop.load(Ordering::Relaxed),
                        |event| {
                            // Wait-free; a full ring loses a reply, never a cycle.
                            let _ = events_tx.push(event);
                        },
                    );
                    rt_done.store(true, Ordering::Release);
                    Ok((runner.outcome(), runner.metrics.report()))
                },
            )
            .map_err(|x| e(format!("cannot spawn the RT thread: {x}")))?;
        log::info!(
            "serving motions on {} (first motion {first_id})",
            crate::service::motion_service(&cfg.robot.name)
        );
        loop {
            let over = rt_done.load(Ordering::Acquire);
            let polled = server.poll(
                |id, bytes| {
                    let queued = make(id, bytes).and_then(|motion| {
                        queue.submit(Box::new(motion)).map_err(|m| {
                            format!(
                                "the queue is full ({MOTION_QUEUE_DEPTH} motions wait): motion {} \
                             refused, send it again when one has started",
                                m.id
                            )
                        })
                    });
                    if let Err(why) = &queued {
                        log::warn!("motion {id} refused: {why}");
                        counts.2 += 1;
                    }
                    queued
                },
                &cancel,
            );
            if let Err(x) = polled {
                log::error!("{x}");
            }
            while let Ok(event) = events_rx.pop() {
                match event {
                    crate::motion::MotionEvent::Ended { outcome, .. } => {
                        if outcome.exit_code() == 0 {
                            counts.0 += 1;
                        } else {
                            counts.1 += 1;
                        }
                    }
                    crate::motion::MotionEvent::Refused { .. } => counts.2 += 1,
                    crate::motion::MotionEvent::Started { .. } => {}
                }
                server.report(&event);
            }
            drop(queue.reclaim());
            if over {
                server.close("the runner stopped (signal or fault): the motion did not run");
                break;
            }
            std::thread::sleep(std::time::Duration::from_millis(1));
        }
        rt_thread.join().map_err(|_| e("the RT thread panicked"))?
    });
    let (outcome, metrics) = result?;
    Ok(ServeReport {
        finished: counts.0,
        stopped: counts.1,
        refused: counts.2,
        final_state: format!("{:?}", outcome.final_state),
        exit_code: outcome.exit_code(),
        cycles: outcome.cycles,
        metrics,
    })
}

/// Motions a client may queue behind the running one.
pub const MOTION_QUEUE_DEPTH: usize = 8;

/// Start the logger thread at the config's level.
///
/// # Errors
/// If the thread cannot be spawned.
pub fn start_logging(cfg: &Config) -> Result<LogDrain, AppError> {
    telemetry::init_logger(cfg.level());
    LogDrain::spawn().map_err(|x| e(format!("cannot spawn the logger thread: {x}")))
}

/// Write the report as JSON, atomically ([`files::write_output`]); `inputs` are the run's
/// input files (table, config, URDF), which the metrics file may not be.
///
/// # Errors
/// A metrics path that is not a regular file or is an input, or I/O.
pub fn write_report(path: &Path, report: &RunReport, inputs: &[&Path]) -> Result<(), AppError> {
    let text = serde_json::to_string_pretty(report).map_err(|x| e(x.to_string()))?;
    files::write_output(path, (text + "\n").as_bytes(), &metrics_rules(inputs))
        .map_err(|x| e(x.to_string()))
}

/// The output rules of the metrics file: the user named it (`metrics`), and it may not be one
/// of the run's `inputs`.
#[must_use]
pub fn metrics_rules<'a>(inputs: &'a [&'a Path]) -> files::OutputRules<'a> {
    files::OutputRules {
        role: "metrics file (config key `metrics` / --metrics)",
        inputs,
        replace: files::Replace::Named,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const TABLE: &[u8] = include_bytes!("../tests/data/two_link.topt");

    fn cfg(robot: &str) -> Config {
        let urdf = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/two_link.urdf");
        Config::from_toml(&format!(
            "transport = \"replay\"\n[robot]\nname = \"t\"\nurdf = \"{urdf}\"\n{robot}"
        ))
        .unwrap()
    }

    #[test]
    fn the_model_is_unchecked_unless_a_hash_or_a_loaded_urdf_checks_it() {
        let hash = format!("model_hash = \"{}\"\n", "ab".repeat(32));
        let with_urdf = cfg("");
        let mut bare = cfg("");
        bare.robot.urdf = None;
        let mut hash_only = cfg(&hash);
        hash_only.robot.urdf = None;
        for (c, urdf, warns) in [
            (&with_urdf, UrdfUse::Loaded, false),
            (&with_urdf, UrdfUse::Ignored, true), // the hold law never reads the URDF
            (&bare, UrdfUse::Loaded, true),
            (&bare, UrdfUse::Ignored, true),
            (&hash_only, UrdfUse::Ignored, false),
            (&cfg(&hash), UrdfUse::Ignored, false),
        ] {
            let w = unchecked_model_warning(c, urdf);
            assert_eq!(w.is_some(), warns, "{urdf:?} {:?}: {w:?}", c.robot);
        }
        let w = unchecked_model_warning(&with_urdf, UrdfUse::Ignored).unwrap();
        assert!(w.contains("robot.model_hash"), "{w}");
    }

    #[test]
    fn the_default_q_window_is_the_urdfs_position_limits() {
        let t = TableView::parse(TABLE).unwrap();
        let robot = load_robot::<2>(&cfg(""), &t).unwrap();
        let l = robot.limits();
        let window = core::array::from_fn(|j| [l[j].lower, l[j].upper]);
        let p = params::<2>(&cfg(""), &t, Some(window)).unwrap();
        for (j, lim) in l.iter().enumerate() {
            assert!(lim.lower.is_finite() && lim.lower > -FALLBACK_Q_WINDOW);
            assert_eq!((p.q_min[j], p.q_max[j]), (lim.lower, lim.upper));
        }
        // The config's window wins; without a model the fallback applies.
        let own = cfg("[watchdog]\nq_min = [-1.0, -2.0]\nq_max = [1.0, 2.0]\n");
        let p = params::<2>(&own, &t, Some(window)).unwrap();
        assert_eq!((p.q_min, p.q_max), ([-1.0, -2.0], [1.0, 2.0]));
        let p = params::<2>(&cfg(""), &t, None).unwrap();
        assert_eq!(p.q_max, [FALLBACK_Q_WINDOW; 2]);
    }

    #[test]
    fn the_robot_is_built_as_plan_built_it() {
        let t = TableView::parse(TABLE).unwrap();
        let robot = load_robot::<2>(&cfg(""), &t).unwrap();
        assert_eq!(robot.model_hash(), *t.model_hash());
        assert_eq!(robot.gravity_vector(), t.gravity());
    }

    #[test]
    fn a_model_mismatch_names_both_hashes_and_the_fix() {
        let t = TableView::parse(TABLE).unwrap();
        // The same arm with a heavier second link.
        let urdf = std::fs::read_to_string(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/tests/data/two_link.urdf"
        ))
        .unwrap();
        let heavier = urdf.replacen("<mass value=\"", "<mass value=\"1", 1);
        assert_ne!(heavier, urdf, "the test URDF has a <mass value=\"…\">");
        let dir = std::env::temp_dir().join(format!("toptrack-rt-model-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("heavier.urdf");
        std::fs::write(&path, heavier).unwrap();
        let mut other = cfg("");
        other.robot.urdf = Some(path);
        let err = load_robot::<2>(&other, &t).unwrap_err();
        std::fs::remove_dir_all(&dir).unwrap();
        let msg = err.to_string();
        assert!(msg.contains(&hex(t.model_hash())), "{msg}");
        assert!(msg.contains("heavier.urdf"), "{msg}");
        assert!(msg.contains("re-plan with `toptrack plan --robot"), "{msg}");
        let err = load_robot::<3>(&cfg(""), &t).unwrap_err();
        assert!(err.to_string().contains("has 2 moving joints"), "{err}");
        let mut no_urdf = cfg("");
        no_urdf.robot.urdf = None;
        let err = load_robot::<2>(&no_urdf, &t).unwrap_err();
        assert!(err.to_string().contains("robot.urdf"), "{err}");
    }
}
