//! End to end over iceoryx2, as deployed: `toptrack sim-robot` and `toptrack runner` as separate
//! processes on the thesis table (Denso VS-060, the Chapter 6 path), and `toptrack demo`.
//!
//! Robust on a loaded 2-core machine: the robot runs in lockstep, the assertions are on states,
//! triggers and cycle counts (never on wall-clock time), timeouts are generous, and where the
//! case is not about staleness the runner's watchdog tolerates a late answer.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Child, Output, Stdio};
use std::time::{Duration, Instant};

use common::{toptrack, wait};
use toptrack_tools::demo::runner_config;
use toptrack_tools::pathfile::PathFile;
use toptrack_tools::plan::{PlanOptions, plan_chain};
use toptrack_tools::simulate::THESIS_INITIAL_ERROR;

/// The cases share the machine's two cores: one at a time.
static SERIAL: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn serial() -> std::sync::MutexGuard<'static, ()> {
    SERIAL
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
}

/// A watchdog that a late answer on a loaded machine cannot trip (for the cases that are not
/// about staleness).
const LENIENT: &str = "[watchdog]\nstale_cycles = 50\nmax_seq_gap = 10\n";

struct Setup {
    dir: PathBuf,
    name: String,
    table: PathBuf,
    urdf: PathBuf,
    config: PathBuf,
    metrics: PathBuf,
}

/// The thesis table and a runner.toml (plus `extra` TOML) in a fresh directory.
fn setup(case: &str, extra: &str) -> Setup {
    let name = format!("e2e-{case}-{}", std::process::id());
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(&name);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let chain = toptrack_tools::urdf::parse_str(toptrack_tools::defaults::ROBOT_URDF).unwrap();
    let path = PathFile::parse(toptrack_tools::defaults::PATH_TOML).unwrap();
    let opts = PlanOptions::thesis();
    let plan = plan_chain(&chain, "vs060", &path, &opts).unwrap();
    let table = dir.join("table.topt");
    std::fs::write(&table, &plan.bytes).unwrap();
    let urdf = dir.join("robot.urdf");
    std::fs::write(&urdf, toptrack_tools::defaults::ROBOT_URDF).unwrap();
    let metrics = dir.join("metrics.json");
    let config = dir.join("runner.toml");
    let mut text = runner_config(&name, &urdf, &plan.data.model_hash, &metrics, false);
    text.push_str(extra);
    std::fs::write(&config, text).unwrap();
    Setup {
        dir,
        name,
        table,
        urdf,
        config,
        metrics,
    }
}

fn sim_robot(s: &Setup, extra: &[&str]) -> Child {
    toptrack()
        .arg("sim-robot")
        .args(["--lockstep", "--robot-name", &s.name, "--idle-ms", "300"])
        .arg("--robot")
        .arg(&s.urdf)
        .arg("--table")
        .arg(&s.table)
        .arg(format!(
            "--initial-error={}",
            THESIS_INITIAL_ERROR.map(|e| e.to_string()).join(",")
        ))
        .args(extra)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("sim-robot")
}

/// The runner, its log going to `runner.log` (read with [`runner_log`]).
fn runner(s: &Setup) -> Child {
    toptrack()
        .arg("runner")
        .arg("--table")
        .arg(&s.table)
        .arg("--config")
        .arg(&s.config)
        .stdout(Stdio::null())
        .stderr(std::fs::File::create(s.dir.join("runner.log")).unwrap())
        .spawn()
        .expect("runner")
}

fn runner_log(s: &Setup) -> String {
    std::fs::read_to_string(s.dir.join("runner.log")).unwrap_or_default()
}

/// Wait until the runner has logged that it tracks, then a little more: the path is under way
/// (it takes about 1 s).
fn wait_for_tracking(s: &Setup) {
    let t0 = Instant::now();
    while !runner_log(s).contains("Armed -> Tracking") {
        assert!(
            t0.elapsed() < Duration::from_secs(30),
            "the runner never started tracking: {}",
            runner_log(s)
        );
        std::thread::sleep(Duration::from_millis(10));
    }
    std::thread::sleep(Duration::from_millis(300));
}

fn metrics(s: &Setup) -> serde_json::Value {
    let text = std::fs::read_to_string(&s.metrics)
        .unwrap_or_else(|e| panic!("metrics {}: {e}", s.metrics.display()));
    serde_json::from_str(&text).unwrap()
}

fn report(o: &Output) -> serde_json::Value {
    let out = String::from_utf8_lossy(&o.stdout);
    serde_json::from_str(out.lines().last().unwrap_or("")).unwrap_or_else(|_| {
        panic!(
            "sim-robot printed no report: {out}\n{}",
            String::from_utf8_lossy(&o.stderr)
        )
    })
}

/// The cycle of the runner's logged transition `from -> to`.
fn transition_cycle(log: &str, from_to: &str) -> Option<u64> {
    log.lines().find(|l| l.contains(from_to)).and_then(|l| {
        l.split("cycle ")
            .nth(1)?
            .split(':')
            .next()?
            .trim()
            .parse()
            .ok()
    })
}

#[test]
fn demo_completes_within_five_percent_of_the_simulator_without_clamps() {
    let _g = serial();
    let out = toptrack().args(["demo", "--json"]).output().unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    for key in [
        "completed",
        "final_state",
        "duration_s",
        "max_error_rad",
        "clamped_ticks",
        "overruns",
        "cycles",
        "jitter_us",
        "compute_us",
        "simulated_max_error_rad",
    ] {
        assert!(!v[key].is_null(), "{key} missing: {v}");
    }
    for p in ["p50", "p99", "p999", "max"] {
        assert!(v["jitter_us"][p].is_number(), "{v}");
    }
    assert_eq!(v["completed"], true, "{v}");
    assert_eq!(v["final_state"], "Done", "{v}");
    assert_eq!(v["clamped_ticks"], 0, "{v}");
    let (e, sim) = (
        v["max_error_rad"].as_f64().unwrap(),
        v["simulated_max_error_rad"].as_f64().unwrap(),
    );
    assert!(
        (e - sim).abs() <= 0.05 * sim,
        "runner {e} rad vs simulate {sim} rad"
    );
    // Both start with the same initial error, which is the max error of both: the figures
    // after the transient, at the path end and the duration are what the loop decides.
    for (runner, simulated) in [
        (
            "max_error_after_50ms_rad",
            "simulated_max_error_after_50ms_rad",
        ),
        ("final_error_rad", "simulated_final_error_rad"),
        ("duration_s", "simulated_duration_s"),
    ] {
        let (r, s) = (v[runner].as_f64().unwrap(), v[simulated].as_f64().unwrap());
        assert!(
            (r - s).abs() <= 0.05 * s,
            "{runner} {r} vs {simulated} {s}: {v}"
        );
    }
}

#[test]
fn killing_the_robot_mid_path_stops_within_three_cycles_then_faults() {
    let _g = serial();
    let s = setup("kill-robot", "");
    let mut robot = sim_robot(&s, &[]);
    let r = runner(&s);
    wait_for_tracking(&s);
    robot.kill().unwrap();
    let _ = robot.wait();
    let ro = wait(r, Duration::from_secs(60));
    let log = runner_log(&s);
    assert_eq!(ro.status.code(), Some(4), "{log}");
    let m = metrics(&s);
    assert_eq!(m["final_state"], "Fault", "{log}");
    assert_eq!(m["trigger"], "no fresh joint state for 3 cycles", "{log}");
    // The stop itself: without states it cannot complete, so stop_stale_cycles (3) later the
    // runner commands the safe state (from Stopping, or from Done when the stop had already
    // come to rest).
    let stop = transition_cycle(&log, "Tracking -> Stopping").expect("stop logged");
    let fault = transition_cycle(&log, "-> Fault: no joint state").expect("fault logged");
    assert_eq!(fault - stop, 3, "{log}");
}

#[test]
fn killing_the_runner_is_reported_by_the_robot() {
    let _g = serial();
    let s = setup("kill-runner", LENIENT);
    let robot = sim_robot(&s, &[]);
    let mut r = runner(&s);
    wait_for_tracking(&s);
    r.kill().unwrap();
    let _ = r.wait();
    let po = wait(robot, Duration::from_secs(30));
    assert!(
        po.status.success(),
        "{}",
        String::from_utf8_lossy(&po.stderr)
    );
    let j = report(&po);
    assert_eq!(j["runner_gone"], true, "{j}");
    assert_eq!(j["exit_reason"], "runner gone", "{j}");
    // Killed mid-path: the last command was a torque, not the orderly safe state.
    assert_eq!(j["last_mode"], "Torque", "{j}");
    assert!(j["commands"].as_u64().unwrap() > 0, "{j}");
}

#[test]
fn a_drive_fault_stops_the_runner_and_the_robot_ends_braked() {
    let _g = serial();
    let s = setup("drive-fault", LENIENT);
    let robot = sim_robot(&s, &["--drive-fault", "2@300"]);
    let r = runner(&s);
    let ro = wait(r, Duration::from_secs(60));
    let po = wait(robot, Duration::from_secs(30));
    let log = runner_log(&s);
    // The faulted drive (joint 2) applies no torque: the stop brings the path to rest, and
    // the hold keeps the arm there (exit 3) unless the unpowered joint sags beyond twice the
    // following-error window first; then supervision sends the safe state (exit 4; measured:
    // 2.0 rad 167 ms into the hold).
    let code = ro.status.code();
    assert!(
        code == Some(3)
            || (code == Some(4) && log.contains("Done -> Fault: the stop lost the path")),
        "exit {code:?}: {log}"
    );
    let m = metrics(&s);
    let trigger = m["trigger"].as_str().unwrap();
    assert!(
        trigger.starts_with("drive fault (joints 0b100"),
        "{trigger}"
    );
    let stop = transition_cycle(&log, "Tracking -> Stopping").expect("stop logged");
    assert!(stop >= 299, "stopped at {stop}, before the fault: {log}");
    let j = report(&po);
    assert_eq!(j["last_mode"], "SafeState", "{j}");
    assert_eq!(j["brakes_engaged"], true, "{j}");
    assert!(
        j["injected"]["drive_fault_cycles"].as_u64().unwrap() > 0,
        "{j}"
    );
}

#[test]
fn a_dropped_burst_longer_than_the_watchdog_stops_the_runner() {
    let _g = serial();
    // A 10-sample burst against a 5-cycle watchdog (a 5-cycle stall of the machine before the
    // burst is rare enough not to be mistaken for it); shorter than the 5 + 30 cycles after
    // which the stop itself would give up.
    let s = setup(
        "drop-burst",
        "[watchdog]\nstale_cycles = 5\nstop_stale_cycles = 30\nmax_seq_gap = 40\n",
    );
    let robot = sim_robot(&s, &["--drop-burst", "10@200"]);
    let r = runner(&s);
    let ro = wait(r, Duration::from_secs(60));
    let po = wait(robot, Duration::from_secs(30));
    let log = runner_log(&s);
    let m = metrics(&s);
    assert_eq!(m["trigger"], "no fresh joint state for 5 cycles", "{log}");
    let stop = transition_cycle(&log, "Tracking -> Stopping").expect("stop logged");
    assert!((200..=215).contains(&stop), "stopped at {stop}: {log}");
    // The states come back after the burst: the path-preserving stop completes and holds.
    assert_eq!(ro.status.code(), Some(3), "{log}");
    assert_eq!(m["final_state"], "Done", "{log}");
    // The robot answers each poll once: when it was late and several commands had come since
    // the last one, one sample answers them all (`sim_robot`'s lockstep loop), so a burst of
    // 10 periods can take fewer than 10 samples with it (9 seen under load). The stop above
    // is the burst's effect; here, that it was injected and no more than it.
    let j = report(&po);
    let dropped = j["injected"]["dropped"].as_u64().expect("dropped count");
    assert!((1..=10).contains(&dropped), "{j}");
}

/// `toptrack demo <args> --json`: its exit code and its JSON.
fn demo_json(args: &[&str]) -> (Option<i32>, serde_json::Value) {
    let out = toptrack()
        .arg("demo")
        .args(args)
        .arg("--json")
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    let v: serde_json::Value = serde_json::from_str(&stdout)
        .unwrap_or_else(|e| panic!("{e}: {stdout}\n{}", String::from_utf8_lossy(&out.stderr)));
    (out.status.code(), v)
}

/// Supervision end to end over iceoryx2 (issue 17 item 4): an unmodelled 2 kg at the flange
/// makes the runner stop on following error and hold (the demo exits 3 with the reason in its
/// JSON); an arm 0.5 rad from p(0) is refused before any torque (exit 2).
#[test]
fn demo_stops_on_following_error_and_refuses_a_far_start() {
    let _g = serial();
    let (code, v) = demo_json(&["--plant-payload-kg", "2"]);
    assert_eq!(code, Some(3), "{v}");
    assert_eq!(
        (v["exit_code"].as_i64(), v["completed"].as_bool()),
        (Some(3), Some(false))
    );
    assert_eq!(v["final_state"], "Done", "held, then the safe state: {v}");
    assert_eq!(v["plant_payload_kg"], 2.0, "{v}");
    let why = v["stop_reason"].as_str().unwrap_or_default();
    assert!(why.starts_with("following error"), "{v}");

    let (code, v) = demo_json(&["--initial-error=0.5,0,0,0,0,0"]);
    assert_eq!(code, Some(2), "{v}");
    let why = v["stop_reason"].as_str().unwrap_or_default();
    assert!(
        why.contains("refusing to arm") && why.contains("joint 0 is 0.5000 rad off"),
        "{v}"
    );
    assert_eq!(v["duration_s"], 0.0, "no tracking: {v}");
}

/// R from what the user knows, end to end over iceoryx2 (issue 17 item 3): a table planned to
/// cover a 1 kg payload (`--payload-kg 1`) runs with that payload unmodelled on the robot and no
/// torque clamp; a table planned to cover ‖e‖ ≤ 0.01 rad makes the runner's start tolerance
/// 0.01 rad (runner.toml is silent), so the thesis's 0.1 rad initial error is refused (exit 2).
#[test]
fn demo_runs_a_table_that_covers_its_payload_and_derives_the_windows_from_its_error_radius() {
    let _g = serial();
    let (code, v) = demo_json(&["--plant-payload-kg", "1", "--payload-kg", "1"]);
    assert_eq!(code, Some(0), "{v}");
    assert_eq!(v["completed"], true, "{v}");
    assert_eq!(v["clamped_ticks"], 0, "{v}");
    assert_eq!(v["coverage"]["payload_kg"], 1.0, "{v}");

    let (code, v) = demo_json(&["--error-radius", "0.01"]);
    assert_eq!(code, Some(2), "{v}");
    let why = v["stop_reason"].as_str().unwrap_or_default();
    assert!(
        why.contains("refusing to arm") && why.contains("0.01"),
        "{v}"
    );
}
