//! The scenarios of issue 7 that run against the runner's hold controller (`--controller
//! hold:<n>`) and emulated drives with a lockstep plant, each with the outcome it must show.
//! The closed-loop TOPT scenario (issue 7, 1: max error within 5 % of `toptrack simulate`) needs
//! the simulated robot and the TOPT law in the runner; the host lists it as pending until then.

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use serde::Serialize;
use toptrack_rt::bus::can::frames::CanFrame;
use toptrack_rt::bus::can::io::CanIo;
use toptrack_rt::bus::can::socketcan::SocketCanIo;

use crate::drives::{BusReport, DriveFaults, Drives};
use crate::malformed::Flooder;
use crate::rig::{Protocol, Rig};
use crate::wire::{self, Capture, MARKER_ID, WireReport};

/// Hold-controller cycles until the runner reports the path finished.
pub const HOLD_CYCLES: u64 = 1500;
/// Round at which runtime faults are injected.
const FAULT_ROUND: u64 = 300;
/// Round from which random drops and malformed traffic start. Before the first state the runner
/// sends nothing (it waits in *Armed*), so an answer lost during bring-up or to the priming round
/// would leave it waiting for its arm timeout: the faults of scenarios 2 and 4 are about
/// tracking, so they start once tracking runs.
const TRACKING_ROUND: u64 = 50;
/// Round after which the `freeze` scenario's drive repeats its values. The hold is still
/// settling then: the load sags joint 0 until the PD catches it (0.2 kg·m², 4 N·m, PD 50/10), so
/// it moves at ≈ 0.2 rad/s, four times the runner's `watchdog.freeze_min_speed` (at round 300,
/// ≈ 0.1 rad/s). A drive frozen at rest would be indistinguishable from a joint at rest.
const FREEZE_ROUND: u64 = 150;
/// Whole-scenario limit; a runner still running then is killed and the scenario fails.
const SCENARIO_TIMEOUT: Duration = Duration::from_secs(90);

/// A fault applied during the run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Fault {
    /// Nothing.
    None,
    /// Drive-side faults (drops, silence, EMCY).
    Drives(DriveFaults),
    /// `ip link set <bus 1> down` at [`FAULT_ROUND`].
    BusDown,
    /// Wrong-DLC frames, unknown ids, error frames and floods on every bus.
    Malformed,
    /// SIGKILL to the runner at [`FAULT_ROUND`].
    KillRunner,
}

/// What the run must show.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Expect {
    /// The path completes (exit 0), tracking as in the fault-free run.
    Completes,
    /// The runner stops on a trigger containing `trigger`, exits `exit_code`, and commands the
    /// safe state within `max_rounds` rounds of the injection.
    Stops {
        /// Substring of the runner's trigger.
        trigger: &'static str,
        /// 3 = stopped and held, 4 = fault.
        exit_code: i32,
        /// Bound on the rounds from the marker to the safe state on the wire.
        max_rounds: u32,
    },
    /// The drives reach their own safe state by their timeout (runner gone).
    DrivesSafe,
}

/// One scenario.
#[derive(Debug, Clone, Copy)]
pub struct Scenario {
    /// Short name (`nominal`, `drop-10pct`, …).
    pub name: &'static str,
    /// Issue 7 scenario number.
    pub issue: u8,
    /// Protocol.
    pub protocol: Protocol,
    /// The fault.
    pub fault: Fault,
    /// The outcome.
    pub expect: Expect,
}

/// Every scenario for one protocol, the fault-free run first (its hold error is the reference).
pub fn all(protocol: Protocol, rig: &Rig) -> Vec<Scenario> {
    // The runner's hold in cycles (it rounds `hold_ms` up to whole periods, as here).
    let period_us = (rig.period_s * 1e6).round() as u64;
    let hold = u32::try_from((rig.hold_ms * 1000).div_ceil(period_us)).unwrap_or(u32::MAX);
    let stale = rig.stale_cycles;
    let to_fault = stale + rig.stop_stale_cycles;
    let drops = |p: f64| DriveFaults {
        drop_p: p,
        drop_from: TRACKING_ROUND,
        seed: 7,
        ..DriveFaults::default()
    };
    let s = |name, issue, fault, expect| Scenario {
        name,
        issue,
        protocol,
        fault,
        expect,
    };
    let mut v = vec![
        s("nominal", 1, Fault::None, Expect::Completes),
        s(
            "drop-1pct",
            2,
            Fault::Drives(drops(0.01)),
            Expect::Completes,
        ),
        s(
            "drop-10pct",
            2,
            Fault::Drives(drops(0.10)),
            Expect::Completes,
        ),
        s(
            "burst-5",
            2,
            Fault::Drives(DriveFaults {
                burst: Some((FAULT_ROUND, 5)),
                ..DriveFaults::default()
            }),
            Expect::Completes,
        ),
        s(
            "burst-beyond-watchdog",
            2,
            Fault::Drives(DriveFaults {
                burst: Some((FAULT_ROUND, u64::from(stale) + 10)),
                ..DriveFaults::default()
            }),
            Expect::Stops {
                trigger: "no fresh joint state",
                exit_code: 3,
                max_rounds: stale + hold + 20,
            },
        ),
        s(
            "stop-answering",
            3,
            Fault::Drives(DriveFaults {
                stop_answering: Some((1, FAULT_ROUND)),
                ..DriveFaults::default()
            }),
            // Stopping after `stale` silent cycles, holding, then the safe state after the hold
            // (before the fault at `stale + stop_stale`, since hold < stop_stale).
            Expect::Stops {
                trigger: "no fresh joint state",
                exit_code: if hold < rig.stop_stale_cycles { 3 } else { 4 },
                max_rounds: stale + hold + 20,
            },
        ),
        s(
            "bus-down",
            3,
            Fault::BusDown,
            // Lost bus → Stopping at once, holding, safe state (on the bus still up) after the hold.
            Expect::Stops {
                trigger: "bus lost",
                exit_code: if hold < to_fault { 3 } else { 4 },
                max_rounds: hold + 20,
            },
        ),
        s(
            "freeze",
            3,
            Fault::Drives(DriveFaults {
                freeze: Some((0, FREEZE_ROUND)),
                ..DriveFaults::default()
            }),
            // Fresh states with a repeated position while moving: stopped after
            // `freeze_cycles` fresh states, held, then the safe state after the hold. In the
            // TCG guest answers are often a cycle late (a stale cycle), so the fresh states
            // span more rounds: measured 22–31 rounds for 20 (CiA 402 and MIT, idle and with
            // the host's two cores busy), and 62 (132 to the safe state, MIT) with two busy
            // loops and a cargo build on the host's two cores; allowed 5×.
            Expect::Stops {
                trigger: "frozen joint 0",
                exit_code: 3,
                max_rounds: 5 * toptrack_rt::config::Watchdog::default().freeze_cycles + hold + 20,
            },
        ),
        s("malformed", 4, Fault::Malformed, Expect::Completes),
        s("runner-killed", 5, Fault::KillRunner, Expect::DrivesSafe),
    ];
    if protocol == Protocol::Cia402 {
        // MIT actuators have no EMCY; their fault path is "stop answering".
        v.insert(
            6,
            s(
                "emcy",
                3,
                Fault::Drives(DriveFaults {
                    emcy: Some((0, FAULT_ROUND, 0x2310)),
                    ..DriveFaults::default()
                }),
                Expect::Stops {
                    trigger: "drive fault",
                    exit_code: 3,
                    max_rounds: hold + 20,
                },
            ),
        );
    }
    v
}

/// The runner's side of a run: its exit, report and log.
#[derive(Debug, Clone, Default, Serialize)]
pub struct RunnerReport {
    /// Exit status (`None`: killed).
    pub exit_code: Option<i32>,
    /// From the metrics JSON.
    pub final_state: Option<String>,
    /// From the metrics JSON.
    pub trigger: Option<String>,
    /// From the metrics JSON.
    pub completed: bool,
    /// From the metrics JSON.
    pub cycles: u64,
    /// From the metrics JSON.
    pub clamped_ticks: u64,
    /// State transitions from the log (`cycle N: A -> B: why`).
    pub transitions: Vec<String>,
    /// `CAN counters` lines from the log, as `iface → key → value`.
    pub counters: Vec<(String, Vec<(String, u64)>)>,
    /// The log's last lines when something went wrong.
    pub log_tail: Vec<String>,
}

/// One scenario's result (one JSON line on the console).
#[derive(Debug, Clone, Serialize)]
pub struct ScenarioResult {
    /// Scenario name.
    pub scenario: String,
    /// Issue 7 scenario number.
    pub issue: u8,
    /// Protocol.
    pub protocol: Protocol,
    /// Passed?
    pub pass: bool,
    /// Why not (empty when passed).
    pub failures: Vec<String>,
    /// Wall time of the scenario \[s\].
    pub wall_s: f64,
    /// Max |q − q0| over both joints \[rad\].
    pub max_hold_error_rad: f64,
    /// Rounds from the injection to the safe state on the wire.
    pub stop_latency_rounds: Option<u32>,
    /// Cyclic answers the drives dropped on purpose.
    pub dropped_answers: u64,
    /// The runner's side.
    pub runner: RunnerReport,
    /// The capture's verdict.
    pub wire: WireReport,
    /// The drives' side, per bus.
    pub drives: Vec<DriveSummary>,
}

/// Per-bus drive figures.
#[derive(Debug, Clone, Serialize)]
pub struct DriveSummary {
    /// Joints on the bus.
    pub joints: Vec<usize>,
    /// Drives in their own safe state at the end.
    pub safe_at_end: Vec<bool>,
    /// Drives whose own command timeout fired.
    pub timed_out: Vec<bool>,
    /// Command rounds seen.
    pub rounds: u64,
    /// Frames the drives could not decode.
    pub bad_frames: u32,
}

impl From<&BusReport> for DriveSummary {
    fn from(b: &BusReport) -> Self {
        Self {
            joints: b.joints.clone(),
            safe_at_end: b.safe_at_end.clone(),
            timed_out: b.timed_out.clone(),
            rounds: b.rounds,
            bad_frames: b.bad_frames,
        }
    }
}

/// The transitions and the transport counters from the runner's log.
pub(crate) fn parse_log(log: &str, rep: &mut RunnerReport) {
    for line in log.lines() {
        if let Some(at) = line.find("cycle ")
            && line[at..].contains(" -> ")
        {
            rep.transitions.push(line[at..].trim().to_string());
        }
        if let Some(at) = line.find("CAN counters ") {
            let rest = &line[at + "CAN counters ".len()..];
            if let Some((iface, kv)) = rest.split_once(": ") {
                let vals = kv
                    .split_whitespace()
                    .filter_map(|p| {
                        let (k, v) = p.split_once('=')?;
                        Some((k.to_string(), v.parse().ok()?))
                    })
                    .collect();
                rep.counters.push((iface.to_string(), vals));
            }
        }
    }
}

/// A counter of the runner's transport for `iface`.
fn counter(rep: &RunnerReport, iface: &str, key: &str) -> Option<u64> {
    rep.counters
        .iter()
        .find(|(i, _)| i == iface)
        .and_then(|(_, kv)| kv.iter().find(|(k, _)| k == key).map(|(_, v)| *v))
}

fn ip_link(iface: &str, up: bool) -> Result<(), String> {
    let st = Command::new("ip")
        .args(["link", "set", iface, if up { "up" } else { "down" }])
        .status()
        .map_err(|e| format!("ip link: {e}"))?;
    if st.success() {
        Ok(())
    } else {
        Err(format!("ip link set {iface} failed ({st})"))
    }
}

/// Where the scenario's files go and what it runs.
pub struct Env<'a> {
    /// The runner binary.
    pub runner: &'a Path,
    /// The table.
    pub table: &'a Path,
    /// Scratch directory.
    pub work: &'a Path,
    /// "Tracking unaffected": max hold error within this fraction of the fault-free run's
    /// (the host passes `toptrack_tests::tolerances::HIL_UNAFFECTED_REL`).
    pub unaffected_rel: f64,
}

/// Run one scenario. `reference_error` is the fault-free run's max hold error (same protocol).
pub fn run(
    sc: &Scenario,
    rig: &Rig,
    env: &Env<'_>,
    reference_error: Option<f64>,
) -> ScenarioResult {
    let t0 = Instant::now();
    let mut failures = Vec::new();
    let backlog_before = crate::wire::kernel_backlog_drops();
    let (runner, mut wire, drives) = match execute(sc, rig, env) {
        Ok(x) => x,
        Err(e) => {
            failures.push(e);
            (RunnerReport::default(), WireReport::default(), Vec::new())
        }
    };
    if let (Some(a), Some(b)) = (backlog_before, crate::wire::kernel_backlog_drops()) {
        wire.kernel_backlog_drops = b.saturating_sub(a);
    }
    let max_hold_error_rad = drives
        .iter()
        .flat_map(|d| d.max_hold_error.iter().copied())
        .fold(0.0, f64::max);
    let dropped_answers = drives.iter().map(|d| d.dropped).sum();
    if !drives.is_empty() {
        let reference = reference_error.map(|r| (r, env.unaffected_rel));
        evaluate(
            sc,
            rig,
            &runner,
            &wire,
            &drives,
            max_hold_error_rad,
            reference,
            &mut failures,
        );
    }
    ScenarioResult {
        scenario: sc.name.into(),
        issue: sc.issue,
        protocol: sc.protocol,
        pass: failures.is_empty(),
        failures,
        wall_s: t0.elapsed().as_secs_f64(),
        max_hold_error_rad,
        stop_latency_rounds: match sc.expect {
            Expect::Stops { .. } => wire.safe_state_after_marker_rounds,
            _ => None,
        },
        dropped_answers,
        runner,
        wire,
        drives: drives.iter().map(DriveSummary::from).collect(),
    }
}

type Outcome = (RunnerReport, WireReport, Vec<BusReport>);

fn send_marker(rig: &Rig) -> Result<(), String> {
    let mut s = SocketCanIo::open(&rig.buses[0].iface, false).map_err(|e| e.to_string())?;
    let f = CanFrame::new(MARKER_ID, &[0x4D]).map_err(|e| e.to_string())?;
    s.send(&f).map_err(|e| format!("marker: {e}"))
}

fn execute(sc: &Scenario, rig: &Rig, env: &Env<'_>) -> Result<Outcome, String> {
    let dir = env.work.join(format!("{}-{}", sc.name, sc.protocol.name()));
    std::fs::create_dir_all(&dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let metrics = dir.join("metrics.json");
    let config = dir.join("runner.toml");
    std::fs::write(&config, rig.runner_toml(&metrics.display().to_string()))
        .map_err(|e| format!("{}: {e}", config.display()))?;
    let capture = Capture::start(rig, &dir.join("capture.log").display().to_string())?;
    let faults = match sc.fault {
        Fault::Drives(f) => f,
        _ => DriveFaults::default(),
    };
    let drives = Drives::start(rig, faults)?;
    let mut flooder = None;
    let log_path = dir.join("runner.log");
    let log = std::fs::File::create(&log_path).map_err(|e| e.to_string())?;
    let mut child = Command::new(env.runner)
        .arg("--table")
        .arg(env.table)
        .arg("--config")
        .arg(&config)
        .args(["--controller", &format!("hold:{HOLD_CYCLES}")])
        .stdout(Stdio::null())
        .stderr(log)
        .spawn()
        .map_err(|e| format!("cannot start {}: {e}", env.runner.display()))?;
    let start = Instant::now();
    let mut injected = false;
    let mut timed_out = false;
    let status = loop {
        if let Some(st) = child.try_wait().map_err(|e| e.to_string())? {
            break Some(st);
        }
        let round = drives.rounds.load(std::sync::atomic::Ordering::Relaxed);
        let step = inject(sc, rig, round, &mut injected, &mut flooder, &mut child);
        if let Err(e) = step {
            let _ = child.kill();
            let _ = child.wait();
            return Err(e);
        }
        if start.elapsed() > SCENARIO_TIMEOUT {
            let _ = child.kill();
            let _ = child.wait();
            timed_out = true;
            break None;
        }
        std::thread::sleep(Duration::from_micros(200));
    };
    if sc.fault == Fault::KillRunner {
        let _ = child.wait();
        // Let the drives' own timeout fire (plus the guest's scheduling slop).
        std::thread::sleep(Duration::from_millis(rig.drive_timeout_ms + 500));
    }
    if let Some(f) = flooder {
        f.finish();
    }
    if sc.fault == Fault::BusDown {
        ip_link(&rig.buses[1].iface, true)?;
    }
    let drive_reports = drives.finish()?;
    let text = capture.finish()?;
    let wire = wire::check(&text, rig);
    let mut rep = RunnerReport {
        exit_code: status.and_then(|s| s.code()),
        ..RunnerReport::default()
    };
    let log_text = std::fs::read_to_string(&log_path).unwrap_or_default();
    parse_log(&log_text, &mut rep);
    if let Ok(m) = std::fs::read_to_string(&metrics)
        && let Ok(v) = serde_json::from_str::<serde_json::Value>(&m)
    {
        rep.final_state = v["final_state"].as_str().map(str::to_string);
        rep.trigger = v["trigger"].as_str().map(str::to_string);
        rep.completed = v["completed"].as_bool().unwrap_or(false);
        rep.cycles = v["cycles"].as_u64().unwrap_or(0);
        rep.clamped_ticks = v["clamped_ticks"].as_u64().unwrap_or(0);
    }
    if timed_out {
        rep.log_tail = log_text.lines().rev().take(8).map(str::to_string).collect();
        return Err(format!(
            "the runner did not finish within {} s (log tail: {:?})",
            SCENARIO_TIMEOUT.as_secs(),
            rep.log_tail
        ));
    }
    if status.and_then(|s| s.code()).is_none_or(|c| c == 2) && sc.fault != Fault::KillRunner {
        rep.log_tail = log_text.lines().rev().take(8).map(str::to_string).collect();
    }
    Ok((rep, wire, drive_reports))
}

/// Runtime faults and the marker, at their round.
fn inject(
    sc: &Scenario,
    rig: &Rig,
    round: u64,
    injected: &mut bool,
    flooder: &mut Option<Flooder>,
    child: &mut std::process::Child,
) -> Result<(), String> {
    if sc.fault == Fault::Malformed && flooder.is_none() && round >= TRACKING_ROUND {
        *flooder = Some(Flooder::start(rig)?);
    }
    if *injected || round < FAULT_ROUND {
        return Ok(());
    }
    *injected = true;
    match sc.fault {
        // The marker goes out once `ip` has taken the bus down: the stop latency counts from
        // the lost bus, not from the (guest-speed dependent) start of the `ip` process.
        Fault::BusDown => {
            ip_link(&rig.buses[1].iface, false)?;
            send_marker(rig)
        }
        Fault::KillRunner => {
            send_marker(rig)?;
            child
                .kill()
                .map_err(|e| format!("cannot kill the runner: {e}"))
        }
        // Drive faults: the drive thread sends the marker in the round the fault starts.
        _ => Ok(()),
    }
}

#[allow(clippy::too_many_arguments)]
fn evaluate(
    sc: &Scenario,
    rig: &Rig,
    runner: &RunnerReport,
    wire: &WireReport,
    drives: &[BusReport],
    max_err: f64,
    reference: Option<(f64, f64)>,
    failures: &mut Vec<String>,
) {
    let mut need = |ok: bool, what: String| {
        if !ok {
            failures.push(what);
        }
    };
    need(
        wire.capture_drops == 0,
        format!(
            "candump lost {} lines: the capture is incomplete",
            wire.capture_drops
        ),
    );
    // A bus taken down drops what is in flight on it; everywhere else nothing may be lost.
    need(
        sc.fault == Fault::BusDown || wire.kernel_backlog_drops == 0,
        format!(
            "the guest kernel's input backlog dropped {} frames (net.core.netdev_max_backlog): \
             frames sent never reached the drives or the capture",
            wire.kernel_backlog_drops
        ),
    );
    need(
        wire.violations.iter().all(|&v| v == 0),
        format!(
            "protocol violations on the wire {:?}; first: {:?}",
            wire.violations, wire.first_violation
        ),
    );
    need(
        wire.max_torque_ratio <= 1.0,
        format!(
            "torque on the wire at {:.3} of its limit",
            wire.max_torque_ratio
        ),
    );
    let tail = || format!("{:?}", runner.log_tail);
    match sc.expect {
        Expect::Completes => {
            need(
                runner.exit_code == Some(0) && runner.completed,
                format!(
                    "runner did not complete: exit {:?}, state {:?}, trigger {:?}, log {}",
                    runner.exit_code,
                    runner.final_state,
                    runner.trigger,
                    tail()
                ),
            );
            // Every command round the runner sent reached the drives, and the runner sent one in
            // every cycle of the hold, or counted what the kernel refused (under the flood a
            // slow guest's socket queue can fill: ENOBUFS, counted as `rounds_failed`). Judged
            // against the runner's own counts in this run, not a guest speed.
            for (b, bus) in rig.buses.iter().enumerate() {
                let sent = counter(runner, &bus.iface, "rounds");
                let failed = counter(runner, &bus.iface, "rounds_failed").unwrap_or(0);
                // vcan hands every frame to every socket, so a round one receiver saw was on
                // the bus. Under the malformed-traffic flood on a TCG guest either receiver can
                // fall behind and lose frames at its own socket without reporting it: candump
                // saw 1390 of 1550 SYNCs (the drives all of them), and in another run the drives
                // 1546 of 1550 (candump all of them). So the bound is on the better of the two.
                let received = drives.get(b).map(|d| d.rounds);
                let on_wire = wire.rounds.get(b).copied();
                let seen = received.max(on_wire.map(u64::from));
                need(
                    sent.is_some_and(|n| seen.is_some_and(|r| r >= n)),
                    format!(
                        "{}: the drives received {received:?} rounds, the runner sent {sent:?} \
                         (the capture saw {on_wire:?})",
                        bus.iface
                    ),
                );
                need(
                    sent.is_some_and(|n| n + failed >= HOLD_CYCLES),
                    format!(
                        "{}: the runner sent {sent:?} rounds and had {failed} refused, fewer \
                         than the {HOLD_CYCLES} cycles of the hold",
                        bus.iface
                    ),
                );
            }
            // One-sided: a fault must not make tracking worse. The fault-free run's own hold
            // error varies with the guest's timing at bring-up (the load sags joint 0 before
            // the PD catches it), so a faulted run may track better than it (tolerances.rs).
            if let Some((r, rel)) = reference {
                need(
                    max_err - r <= rel * r,
                    format!(
                        "tracking affected: max hold error {max_err:.5} rad vs {r:.5} rad fault-free"
                    ),
                );
            }
            if sc.fault == Fault::Malformed {
                for (i, b) in rig.buses.iter().enumerate() {
                    for key in ["bad_dlc", "unknown_ids", "error_frames"] {
                        let n = counter(runner, &b.iface, key);
                        need(
                            n.is_some_and(|n| n > 0),
                            format!("{}: runner counter {key} = {n:?}, expected > 0", b.iface),
                        );
                    }
                    // The poll budget against what the capture saw. The capture counts frames
                    // between two SYNCs (kernel receive stamps, the same for every socket on
                    // vcan); the runner's poll windows are those rounds shifted by its compute
                    // time, so a round's frames can be read by two polls. Hence, soundly: more
                    // than twice the budget in one round means some poll met the budget, and a
                    // poll that met it read at least the budget within one poll window, so
                    // some round had at least half the budget. A bare "more than the budget"
                    // failed: 257, 264 and 330 frames in one round with no hit, every round
                    // captured (two of them idle), and 240 with a hit.
                    let most = wire.max_rx_per_round.get(i).copied().unwrap_or(0);
                    let hits = counter(runner, &b.iface, "rx_budget_hits");
                    let every_round = counter(runner, &b.iface, "rounds")
                        .is_some_and(|n| wire.rounds.get(i).is_some_and(|&w| u64::from(w) >= n));
                    if every_round && most > 2 * rig.rx_budget {
                        need(
                            hits.is_some_and(|n| n > 0),
                            format!(
                                "{}: {most} frames arrived within one round (over twice the \
                                 budget {}), but rx_budget_hits = {hits:?}",
                                b.iface, rig.rx_budget
                            ),
                        );
                    }
                    if hits.is_some_and(|n| n > 0) {
                        need(
                            2 * most >= rig.rx_budget,
                            format!(
                                "{}: the poll budget {} was hit {hits:?} times, but the capture \
                                 saw at most {most} frames in one round",
                                b.iface, rig.rx_budget
                            ),
                        );
                    }
                }
            }
        }
        Expect::Stops {
            trigger,
            exit_code,
            max_rounds,
        } => {
            need(
                runner
                    .trigger
                    .as_deref()
                    .is_some_and(|t| t.contains(trigger)),
                format!("trigger {:?}, expected “{trigger}”", runner.trigger),
            );
            need(
                runner.exit_code == Some(exit_code),
                format!("exit {:?}, expected {exit_code}", runner.exit_code),
            );
            need(
                runner
                    .transitions
                    .iter()
                    .any(|t| t.contains("-> Stopping") || t.contains("-> Fault")),
                format!(
                    "no Stopping/Fault transition in the log: {:?}",
                    runner.transitions
                ),
            );
            need(
                wire.safe_state_after_marker_rounds
                    .is_some_and(|n| n <= max_rounds),
                format!(
                    "safe state {:?} rounds after the injection (≤ {max_rounds} allowed)",
                    wire.safe_state_after_marker_rounds
                ),
            );
        }
        Expect::DrivesSafe => {
            need(
                runner.exit_code.is_none(),
                format!("the runner was not killed (exit {:?})", runner.exit_code),
            );
            need(
                drives.iter().all(|d| d.safe_at_end.iter().all(|&s| s)),
                "a drive still applies torque after the runner died".into(),
            );
            need(
                drives.iter().all(|d| d.timed_out.iter().all(|&s| s)),
                "a drive's own command timeout did not fire".into(),
            );
            if sc.protocol == Protocol::Cia402 {
                let bound = rig.drive_timeout_ms as f64 + 250.0;
                need(
                    wire.drive_timeout_emcy_ms
                        .iter()
                        .all(|t| t.is_some_and(|t| t <= bound)),
                    format!(
                        "drive timeout EMCY (0x8250) after {:?} ms (≤ {bound} ms allowed)",
                        wire.drive_timeout_emcy_ms
                    ),
                );
            }
        }
    }
}
