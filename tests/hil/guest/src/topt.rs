//! Issue 7, scenario 1 "topt-closed-loop": the thesis scenario (Denso VS-060, thesis path, the
//! thesis's initial error) over vcan with the real TOPT law in the runner (`--controller topt`)
//! against the coupled simulated robot of `toptrack sim-robot --transport can`
//! (`toptrack_rt::sim::can_robot`: one emulated drive per joint, ONE 6-DOF plant, lockstep), in a
//! thread of its own on the real SocketCAN sockets. Joints 0–2 on the classic bus, 3–5 on the FD
//! bus. The runner runs with `lockstep = true`: under qemu the robot's answer can come later
//! than the runner's next cycle, and a lockstep runner waits for it instead of stepping on the
//! last state, so the loop is the one `toptrack simulate` models. Asserts: the path completes
//! (exit 0, final state Done), no command computed from a stale state (`stale_rounds`), no
//! torque outside the table's limits on the wire, the protocol order per round, and the
//! runner's max tracking error within the host's tolerance of `toptrack simulate`'s figure.
//!
//! Two more runs of the same loop check the supervision (issue 17 item 4) end to end:
//! `topt-payload` puts [`PAYLOAD_KG`] at the plant's flange that the runner's model does not
//! know (the runner must stop on "following error", hold, exit 3: `toptrack simulate` and the
//! iceoryx2 demo stop at 0.18 s on ‖e‖ = 1.023 rad and hold), and `topt-far-start` starts the
//! plant [`FAR_START_RAD`] off p(0) on joint 0 (the runner must refuse to arm, exit 2, and put
//! no torque on the wire).

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use serde::Serialize;
use toptrack_core::path::Path as _;
use toptrack_core::table::TableView;
use toptrack_rt::bus::can::CanConfig;
use toptrack_rt::bus::can::socketcan::SocketCanIo;
use toptrack_rt::sim::can_robot::{CanFaults, CanRobot, RobotOptions};
use toptrack_rt::sim::plant::Plant;

use crate::rig::{Protocol, Rig};
use crate::scenario::{RunnerReport, parse_log};
use crate::wire::{self, Capture, WireReport};

/// Scenario name.
pub const NAME: &str = "topt-closed-loop";

/// The unmodelled flange payload of `topt-payload` \[kg\]: lost path, a stop that holds (5 kg
/// would make the stop lose the path too: exit 4, README "Supervision").
pub const PAYLOAD_KG: f64 = 2.0;
/// Joint 0's start offset of `topt-far-start` \[rad\] (start tolerance 0.2 rad).
pub const FAR_START_RAD: f64 = 0.5;

/// The runs of the TOPT loop.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Variant {
    /// The thesis scenario: completes, tracking as `simulate`.
    Nominal,
    /// [`PAYLOAD_KG`] unmodelled: stopped on following error, exit 3.
    Payload,
    /// [`FAR_START_RAD`] off p(0): refused, exit 2.
    FarStart,
}

impl Variant {
    /// All, in the order they run.
    pub const ALL: [Self; 3] = [Self::Nominal, Self::Payload, Self::FarStart];

    /// Scenario name.
    #[must_use]
    pub const fn name(self) -> &'static str {
        match self {
            Self::Nominal => NAME,
            Self::Payload => "topt-payload",
            Self::FarStart => "topt-far-start",
        }
    }
}
/// Joints of the thesis robot.
const DOF: usize = 6;
/// Whole-run limit; a runner still running then is killed and the scenario fails.
const TIMEOUT: Duration = Duration::from_secs(240);

/// What the host passes for scenario 1.
#[derive(Debug, Clone)]
pub struct ToptEnv {
    /// The runner binary.
    pub runner: PathBuf,
    /// The thesis table (planned on the host).
    pub table: PathBuf,
    /// The robot's URDF.
    pub urdf: PathBuf,
    /// Initial joint error e₀ (rad).
    pub initial_error: Vec<f64>,
    /// RK4 sub-steps of the plant (the host computed simulate's figure with the same).
    pub substeps: usize,
    /// Control period of the runner and the plant \[µs\] (the host's figure used the same).
    pub period_us: u64,
    /// `toptrack simulate`'s TOPT max error for the same scenario \[rad\].
    pub simulated_max_error: f64,
    /// Allowed relative deviation from it.
    pub rel: f64,
    /// Scratch directory.
    pub work: PathBuf,
}

/// The robot thread's figures.
#[derive(Debug, Clone, Default, Serialize)]
pub struct RobotFigures {
    /// Command rounds (bring-up included).
    pub rounds: u64,
    /// Plant periods integrated (brakes released).
    pub periods: u64,
    /// Mean guest wall time of a poll that completed a round (plant step + answers) \[µs\].
    pub round_us_mean: f64,
    /// The slowest such poll \[µs\].
    pub round_us_max: f64,
    /// Max |τ| applied per joint \[N·m\].
    pub max_abs_tau: Vec<f64>,
}

/// Scenario 1's result (one JSON line on the console).
#[derive(Debug, Clone, Serialize)]
pub struct ToptResult {
    /// Scenario name.
    pub scenario: String,
    /// Issue 7 scenario number.
    pub issue: u8,
    /// Protocol.
    pub protocol: Protocol,
    /// Passed?
    pub pass: bool,
    /// Why not.
    pub failures: Vec<String>,
    /// Wall time of the scenario \[s\].
    pub wall_s: f64,
    /// The runner's max ‖q − p(s)‖ \[rad\].
    pub max_error_rad: Option<f64>,
    /// `toptrack simulate`'s figure \[rad\] (the nominal run's; `None` for the variants,
    /// which end by design before the path does).
    pub simulated_max_error_rad: Option<f64>,
    /// (runner − simulate) / simulate.
    pub rel_error_diff: Option<f64>,
    /// Tracking duration the runner reports \[s\].
    pub duration_s: Option<f64>,
    /// Rounds whose first command went out before the answer to the previous round was on the
    /// wire (bus 0, its first joint): the runner computed them from a stale state.
    pub stale_rounds: u32,
    /// Runner cycles that waited for the robot (`lockstep_waits` of its metrics).
    pub lockstep_waits: u64,
    /// The robot's side.
    pub robot: RobotFigures,
    /// The runner's side.
    pub runner: RunnerReport,
    /// The capture's verdict.
    pub wire: WireReport,
}

struct RobotThread {
    stop: Arc<AtomicBool>,
    handle: std::thread::JoinHandle<Result<RobotFigures, String>>,
}

fn start_robot(
    can: &CanConfig,
    plant: Plant<DOF>,
    period_s: f64,
    substeps: usize,
) -> Result<RobotThread, String> {
    let mut sockets = Vec::new();
    for b in &can.buses {
        sockets.push(
            SocketCanIo::open(&b.interface, b.fd)
                .map_err(|e| format!("robot socket on {}: {e}", b.interface))?,
        );
    }
    let opts = RobotOptions {
        period_s,
        substeps,
        lockstep: true,
        drive_timeout_ms: 500,
    };
    let mut robot = CanRobot::new(can, sockets, plant, opts, CanFaults::default())
        .map_err(|e| format!("{e:#}"))?;
    let stop = Arc::new(AtomicBool::new(false));
    let flag = stop.clone();
    let handle = std::thread::Builder::new()
        .name("coupled-robot".into())
        .spawn(move || {
            let t0 = Instant::now();
            let (mut busy_us, mut busy_n, mut worst_us) = (0.0, 0u64, 0.0f64);
            while !flag.load(Ordering::Relaxed) {
                let t = Instant::now();
                let n = robot
                    .poll(t0.elapsed().as_nanos() as u64)
                    .map_err(|e| format!("{e:#}"))?;
                if n > 0 {
                    let us = t.elapsed().as_secs_f64() * 1e6 / n as f64;
                    busy_us += us * n as f64;
                    busy_n += n;
                    worst_us = worst_us.max(us);
                }
                std::thread::sleep(Duration::from_micros(20));
            }
            Ok(RobotFigures {
                rounds: robot.rounds(),
                periods: robot.periods(),
                round_us_mean: busy_us / busy_n.max(1) as f64,
                round_us_max: worst_us,
                max_abs_tau: robot.max_abs_tau().to_vec(),
            })
        })
        .map_err(|e| e.to_string())?;
    Ok(RobotThread { stop, handle })
}

/// The plant at `p(s₀) + e₀`, at rest, under the table's gravity (with the variant's payload
/// or start offset).
fn plant(env: &ToptEnv, view: &TableView<'_>, variant: Variant) -> Result<Plant<DOF>, String> {
    use toptrack_core::dynamics::{Inertia, Mat3, Robot, Vec3};
    let chain = toptrack_rt::urdf::load_file(&env.urdf)
        .map_err(|e| format!("{}: {e}", env.urdf.display()))?;
    let mut robot = chain
        .robot::<DOF>(view.gravity())
        .map_err(|e| format!("{}: {e}", env.urdf.display()))?;
    if variant == Variant::Payload {
        // A point mass at the origin of the last link's frame, as `simulate --plant-payload-kg`.
        let mut segments = *robot.segments();
        segments[DOF - 1].inertia += Inertia::from_com(PAYLOAD_KG, Vec3::ZERO, Mat3::ZERO);
        robot = Robot::new(segments, robot.gravity_vector()).map_err(|e| format!("{e}"))?;
    }
    let path = view
        .path::<DOF>()
        .map_err(|e| format!("table path: {e:?}"))?;
    let p0 = path.eval(path.s_range().0).q;
    if env.initial_error.len() != DOF {
        return Err(format!(
            "--topt-initial-error: {} values for {DOF} joints",
            env.initial_error.len()
        ));
    }
    let offset = |j: usize| match variant {
        Variant::FarStart if j == 0 => FAR_START_RAD,
        _ => 0.0,
    };
    let q0 = std::array::from_fn(|j| p0[j] + env.initial_error[j] + offset(j));
    Ok(Plant::new(robot, q0, [0.0; DOF]))
}

/// Run `variant` of scenario 1 for `protocol` on the buses `classic`, `fd`.
pub fn run(
    protocol: Protocol,
    classic: &str,
    fd: &str,
    env: &ToptEnv,
    variant: Variant,
) -> ToptResult {
    let t0 = Instant::now();
    let mut res = ToptResult {
        scenario: variant.name().into(),
        issue: 1,
        protocol,
        pass: false,
        failures: Vec::new(),
        wall_s: 0.0,
        max_error_rad: None,
        simulated_max_error_rad: (variant == Variant::Nominal).then_some(env.simulated_max_error),
        rel_error_diff: None,
        duration_s: None,
        stale_rounds: 0,
        lockstep_waits: 0,
        robot: RobotFigures::default(),
        runner: RunnerReport::default(),
        wire: WireReport::default(),
    };
    if let Err(e) = execute(protocol, classic, fd, env, variant, &mut res) {
        res.failures.push(e);
    }
    res.pass = res.failures.is_empty();
    res.wall_s = t0.elapsed().as_secs_f64();
    res
}

fn execute(
    protocol: Protocol,
    classic: &str,
    fd: &str,
    env: &ToptEnv,
    variant: Variant,
    res: &mut ToptResult,
) -> Result<(), String> {
    let bytes = std::fs::read(&env.table).map_err(|e| format!("{}: {e}", env.table.display()))?;
    let view = TableView::parse(&bytes).map_err(|e| format!("table: {e}"))?;
    let tau_max: Vec<f64> = view.torque_limits().hi.iter().collect();
    let mut rig = Rig::thesis_vs060(protocol, classic, fd, &tau_max);
    rig.period_s = env.period_us as f64 * 1e-6;
    let dir = env
        .work
        .join(format!("{}-{}", variant.name(), protocol.name()));
    std::fs::create_dir_all(&dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let metrics = dir.join("metrics.json");
    let config = dir.join("runner.toml");
    let text = format!(
        "lockstep = true\n{}",
        rig.runner_toml(&metrics.display().to_string())
    )
    .replace(
        "[robot]\nname = \"hil\"\n",
        &format!(
            "[robot]\nname = \"hil\"\nurdf = \"{}\"\n",
            env.urdf.display()
        ),
    );
    std::fs::write(&config, &text).map_err(|e| format!("{}: {e}", config.display()))?;
    // The robot reads the very file the runner reads.
    let cfg = toptrack_rt::config::Config::from_toml(&text).map_err(|e| e.to_string())?;
    let can = CanConfig::from_toml_value(toml::Value::Table(cfg.can.unwrap_or_default()))
        .map_err(|e| e.to_string())?;
    let capture = Capture::start(&rig, &dir.join("capture.log").display().to_string())?;
    let period_s = cfg.period_us as f64 * 1e-6;
    let robot = start_robot(&can, plant(env, &view, variant)?, period_s, env.substeps)?;
    let log_path = dir.join("runner.log");
    let log = std::fs::File::create(&log_path).map_err(|e| e.to_string())?;
    let mut child = Command::new(&env.runner)
        .arg("--table")
        .arg(&env.table)
        .arg("--config")
        .arg(&config)
        .args(["--controller", "topt"])
        .stdout(Stdio::null())
        .stderr(log)
        .spawn()
        .map_err(|e| format!("cannot start {}: {e}", env.runner.display()))?;
    let start = Instant::now();
    let status = loop {
        if let Some(st) = child.try_wait().map_err(|e| e.to_string())? {
            break Some(st);
        }
        if start.elapsed() > TIMEOUT {
            let _ = child.kill();
            let _ = child.wait();
            break None;
        }
        std::thread::sleep(Duration::from_millis(5));
    };
    robot.stop.store(true, Ordering::Relaxed);
    res.robot = robot
        .handle
        .join()
        .map_err(|_| "the robot thread panicked".to_string())??;
    let capture_text = capture.finish()?;
    res.wire = wire::check(&capture_text, &rig);
    let (stale_at, rounds) = stale_rounds(&capture_text, &rig);
    res.stale_rounds = stale_at.len() as u32;
    let log_text = std::fs::read_to_string(&log_path).unwrap_or_default();
    res.runner.exit_code = status.and_then(|s| s.code());
    parse_log(&log_text, &mut res.runner);
    if let Ok(m) = std::fs::read_to_string(&metrics)
        && let Ok(v) = serde_json::from_str::<serde_json::Value>(&m)
    {
        res.runner.final_state = v["final_state"].as_str().map(str::to_string);
        res.runner.trigger = v["trigger"].as_str().map(str::to_string);
        res.runner.completed = v["completed"].as_bool().unwrap_or(false);
        res.runner.cycles = v["cycles"].as_u64().unwrap_or(0);
        res.runner.clamped_ticks = v["clamped_ticks"].as_u64().unwrap_or(0);
        res.max_error_rad = v["max_error_rad"].as_f64();
        res.duration_s = v["duration_s"].as_f64();
        res.lockstep_waits = v["lockstep_waits"].as_u64().unwrap_or(0);
    }
    let failures = &mut res.failures;
    let mut need = |ok: bool, what: String| {
        if !ok {
            failures.push(what);
        }
    };
    let tail = || {
        log_text
            .lines()
            .rev()
            .take(8)
            .map(str::to_string)
            .collect::<Vec<_>>()
    };
    need(
        status.is_some(),
        format!("the runner did not finish within {} s", TIMEOUT.as_secs()),
    );
    let sim = env.simulated_max_error;
    if variant == Variant::Nominal {
        res.rel_error_diff = res.max_error_rad.map(|e| (e - sim) / sim);
    }
    let (exit, trigger) = (res.runner.exit_code, res.runner.trigger.clone());
    match variant {
        Variant::Nominal => {
            need(
                exit == Some(0)
                    && res.runner.completed
                    && res.runner.final_state.as_deref() == Some("Done"),
                format!(
                    "runner did not complete: exit {exit:?}, state {:?}, trigger {trigger:?}, \
                     log {:?}",
                    res.runner.final_state,
                    tail()
                ),
            );
            // The comparison with simulate holds for a lockstep loop: every command computed
            // from the answer to the previous round, which the lockstep runner guarantees.
            need(
                res.stale_rounds == 0,
                format!(
                    "{} commands computed from a stale state (lockstep runner), in rounds \
                     {stale_at:?} of {rounds}",
                    res.stale_rounds
                ),
            );
            need(
                res.rel_error_diff.is_some_and(|d| d.abs() <= env.rel),
                format!(
                    "max tracking error {:?} rad vs simulate's {sim:.5} rad (±{:.0} % allowed)",
                    res.max_error_rad,
                    env.rel * 100.0
                ),
            );
        }
        Variant::Payload => need(
            exit == Some(3)
                && res.runner.final_state.as_deref() == Some("Done")
                && trigger
                    .as_deref()
                    .is_some_and(|t| t.contains("following error")),
            format!(
                "expected a stop on following error, held (exit 3): exit {exit:?}, state {:?}, \
                 trigger {trigger:?}, log {:?}",
                res.runner.final_state,
                tail()
            ),
        ),
        Variant::FarStart => {
            need(
                exit == Some(2)
                    && trigger
                        .as_deref()
                        .is_some_and(|t| t.contains("refusing to arm")),
                format!(
                    "expected a refused start (exit 2): exit {exit:?}, trigger {trigger:?}, log \
                     {:?}",
                    tail()
                ),
            );
            // Zero torque on the wire: CiA 402 encodes it exactly (‰ of the rated torque);
            // MIT's 12-bit t_ff over [t_min, t_max] has no code for zero and sends half a
            // step (measured: 0.0009 of the limit), so one step is allowed.
            let step = match protocol {
                Protocol::Cia402 => 0.0,
                Protocol::Mit => {
                    let limit = tau_max.iter().fold(f64::INFINITY, |m, &t| m.min(t));
                    (rig.mit_limits.t_max - rig.mit_limits.t_min) / 4095.0 / limit
                }
            };
            need(
                res.wire.max_torque_ratio <= step,
                format!(
                    "torque on the wire ({:.4} of the limit, one code step {step:.4}) although \
                     the start was refused",
                    res.wire.max_torque_ratio
                ),
            );
        }
    }
    let w = &res.wire;
    need(
        w.capture_drops == 0,
        format!("candump lost {} lines", w.capture_drops),
    );
    need(
        w.violations.iter().all(|&v| v == 0),
        format!(
            "protocol violations on the wire {:?}; first: {:?}",
            w.violations, w.first_violation
        ),
    );
    need(
        w.max_torque_ratio <= 1.0,
        format!(
            "torque on the wire at {:.4} of the table's limit",
            w.max_torque_ratio
        ),
    );
    need(
        w.rounds.iter().all(|&r| u64::from(r) >= res.runner.cycles),
        format!(
            "{:?} command rounds on the wire for {} runner cycles",
            w.rounds, res.runner.cycles
        ),
    );
    Ok(())
}

/// Rounds on bus 0 in which joint 0's torque command came before its answer to the previous
/// command (CiA 402: an RPDO after a SYNC and before the TPDO1 answering it; MIT: a command
/// before the reply to the previous one), with the rounds counted. Commands of zero torque are
/// not control rounds and are left out: the bring-up's priming round and the exit's safe state
/// (CiA 402 quick stop, MIT zero torque then exit motor mode) go out on the runner's own clock
/// by design. (A control command of exactly zero torque on joint 0 would be missed too.)
fn stale_rounds(capture: &str, rig: &Rig) -> (Vec<u32>, u32) {
    use toptrack_rt::bus::can::cia402::{COB_RPDO1, COB_SYNC, COB_TPDO1};
    use toptrack_rt::bus::can::frames::{RxFrame, parse_candump_line};
    use toptrack_rt::bus::can::{cia402, mit};
    let mit_step = (rig.mit_limits.t_max - rig.mit_limits.t_min) / 4095.0;
    let torque = |f: &toptrack_rt::bus::can::frames::CanFrame| match rig.protocol {
        Protocol::Cia402 => cia402::decode_rpdo1(f)
            .map(|(_, r)| f64::from(r.target_torque_permille))
            .unwrap_or(0.0),
        Protocol::Mit => match mit::decode_actuator_frame(f, &rig.mit_limits) {
            Ok(mit::MitFrame::Command(c)) if c.t_ff.abs() > mit_step => c.t_ff,
            _ => 0.0,
        },
    };
    let node = u32::from(rig.joints[0].node);
    let (mut awaiting, mut stale, mut rounds) = (false, Vec::new(), 0u32);
    for line in capture.lines() {
        let Ok(r) = parse_candump_line(line.trim()) else {
            continue;
        };
        let RxFrame::Data(f) = r.frame else { continue };
        if r.iface != rig.buses[0].iface {
            continue;
        }
        let (command, answer, closes) = match rig.protocol {
            Protocol::Cia402 => (
                f.id == COB_RPDO1 + node,
                f.id == COB_TPDO1 + node,
                f.id == COB_SYNC && f.len == 0,
            ),
            Protocol::Mit => {
                let cmd = f.id == node && f.len == 8 && f.data[..7] != [0xFF; 7];
                (cmd, f.id == 0 && f.data[0] == rig.joints[0].node, cmd)
            }
        };
        if command && awaiting && torque(&f) != 0.0 {
            stale.push(rounds);
            awaiting = false;
        }
        if answer {
            awaiting = false;
        }
        if closes {
            awaiting = true;
            rounds += 1;
        }
    }
    (stale, rounds)
}

/// Where scenario 1's inputs are, from the guest's command line.
pub fn env_from(
    args: &[(String, String)],
    runner: &Path,
    work: &Path,
) -> Result<Option<ToptEnv>, String> {
    let get = |k: &str| args.iter().find(|(a, _)| a == k).map(|(_, v)| v.as_str());
    let Some(table) = get("--topt-table") else {
        return Ok(None);
    };
    let num = |k: &str| -> Result<f64, String> {
        let v = get(k).ok_or(format!("{k} is required with --topt-table"))?;
        v.parse::<f64>().map_err(|e| format!("{k} `{v}`: {e}"))
    };
    let initial_error = get("--topt-initial-error")
        .ok_or("--topt-initial-error is required with --topt-table")?
        .split(',')
        .map(|x| {
            x.parse::<f64>()
                .map_err(|e| format!("--topt-initial-error `{x}`: {e}"))
        })
        .collect::<Result<Vec<_>, _>>()?;
    Ok(Some(ToptEnv {
        runner: runner.to_path_buf(),
        table: PathBuf::from(table),
        urdf: PathBuf::from(get("--topt-urdf").ok_or("--topt-urdf is required with --topt-table")?),
        initial_error,
        substeps: num("--topt-substeps")? as usize,
        period_us: num("--topt-period-us")? as u64,
        simulated_max_error: num("--topt-simulated-max-error")?,
        rel: num("--topt-rel")?,
        work: work.to_path_buf(),
    }))
}
