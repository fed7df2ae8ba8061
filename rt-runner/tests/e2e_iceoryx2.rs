//! End-to-end over real iceoryx2 between processes: the runner binary and the test peer binary.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

/// The processes are timing-sensitive (3-cycle watchdog at 1 kHz): one scenario at a time.
static SERIAL: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn serial() -> std::sync::MutexGuard<'static, ()> {
    SERIAL
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
}

fn name(test: &str) -> String {
    format!("e2e_{test}_{}", std::process::id())
}

/// The test peer as robot `robot`, given 100 ms to come up before the runner starts.
fn peer(robot: &str, extra: &[&str]) -> Child {
    let child = Command::new(env!("CARGO_BIN_EXE_toptrack-rt-peer"))
        .args(["--robot", robot, "--dof", "2"])
        .args(extra)
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .expect("peer");
    std::thread::sleep(Duration::from_millis(100));
    child
}

/// The runner binary on table `table` with config `config`, its metrics to `metrics`, its
/// output captured.
fn runner_command(table: &Path, config: &Path, metrics: &Path) -> Command {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_toptrack-rt"));
    cmd.arg("--table")
        .arg(table)
        .arg("--config")
        .arg(config)
        .arg("--metrics")
        .arg(metrics)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    cmd
}

/// The runner on the PD-hold test table, with the PD-hold law unless `args` give another
/// `--controller` (the last one wins).
fn runner(robot: &str, extra_cfg: &str, args: &[&str]) -> (Child, PathBuf) {
    let (dir, t, c) = common::setup(robot, extra_cfg);
    let m = dir.join("metrics.json");
    let child = runner_command(&t, &c, &m)
        .args(["--controller", "hold"])
        .args(args)
        .spawn()
        .expect("runner");
    (child, m)
}

/// Waits for the runner `r` (20 s at the most), then for the peer `p` (5 s).
fn finish(r: Child, p: Child) -> (Output, Output) {
    let ro = wait(r, Duration::from_secs(20));
    let po = wait(p, Duration::from_secs(5));
    (ro, po)
}

/// The peer with `peer_args` and then the runner as in [`runner`], both run to their end; the
/// runner must exit with `code`. The runner's stderr, the peer's output and the runner's metrics.
#[track_caller]
fn scenario(
    robot: &str,
    peer_args: &[&str],
    extra_cfg: &str,
    args: &[&str],
    code: i32,
) -> (String, Output, serde_json::Value) {
    let p = peer(robot, peer_args);
    let (r, m) = runner(robot, extra_cfg, args);
    let (ro, po) = finish(r, p);
    let stderr = assert_exit(&ro, code);
    (stderr, po, json(&m))
}

/// Asserts that `o` exited with `code` (its stderr in the message); its stderr.
#[track_caller]
fn assert_exit(o: &Output, code: i32) -> String {
    let stderr = String::from_utf8_lossy(&o.stderr).into_owned();
    assert_eq!(o.status.code(), Some(code), "{stderr}");
    stderr
}

fn wait(mut c: Child, timeout: Duration) -> Output {
    let t0 = Instant::now();
    while c.try_wait().unwrap().is_none() {
        if t0.elapsed() > timeout {
            let _ = c.kill();
            panic!("process timed out: {:?}", c.wait_with_output().unwrap());
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    c.wait_with_output().unwrap()
}

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).expect("metrics file")).unwrap()
}

fn peer_json(o: &Output) -> serde_json::Value {
    let s = String::from_utf8_lossy(&o.stdout);
    serde_json::from_str(s.lines().last().unwrap_or("{}"))
        .unwrap_or_else(|_| panic!("peer output {s}"))
}

/// A flag value that does not parse is an error naming the flag, not silently the default
/// (`--gravity 9,81` once ran the plant at standard gravity).
#[test]
fn the_peer_refuses_an_unparsable_gravity_naming_the_flag() {
    let urdf = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/two_link.urdf");
    let o = Command::new(env!("CARGO_BIN_EXE_toptrack-rt-peer"))
        .args(["--dof", "2", "--urdf", urdf, "--gravity", "9,81"])
        .output()
        .unwrap();
    let err = assert_exit(&o, 2);
    assert!(
        err.contains("--gravity: `9,81` is not a valid value"),
        "{err}"
    );
}

#[test]
fn completion_then_hold_then_safe_state() {
    let _g = serial();
    let (stderr, po, j) = scenario(&name("complete"), &[], "", &["--controller", "hold:300"], 0);
    assert_eq!(j["final_state"], "Done");
    assert_eq!(j["completed"], true);
    assert_eq!(j["cycles"], 300 + 50);
    assert_eq!(j["clamped_ticks"], 0);
    assert!(
        stderr.contains("Tracking -> Stopping: path finished"),
        "{stderr}"
    );
    let pj = peer_json(&po);
    assert_eq!(pj["safe_state"], true, "{pj}");
    assert!(pj["commands"].as_u64().unwrap() >= 340, "{pj}");
}

#[test]
fn the_topt_law_completes_the_table_over_iceoryx2() {
    let _g = serial();
    let robot = name("topt");
    let urdf = common::law_urdf();
    let urdf = urdf.to_str().unwrap();
    let p = peer(&robot, &["--urdf", urdf, "--q0", "0,0"]);
    let (dir, t, c) = common::setup_law(&robot);
    let m = dir.join("metrics.json");
    let r = runner_command(&t, &c, &m).spawn().expect("runner");
    let (ro, po) = finish(r, p);
    let stderr = assert_exit(&ro, 0);
    assert!(stderr.contains("robust controllable sets"), "{stderr}");
    let j = json(&m);
    assert_eq!(j["completed"], true, "{j}");
    assert_eq!(j["clamped_ticks"], 0, "{j}");
    // The path (≈ 600 cycles in-process) plus the 50-cycle hold; a loaded machine may add
    // duplicate-state cycles, never fewer.
    assert!(j["cycles"].as_u64().unwrap() >= 640, "{j}");
    assert!(j["s"].as_f64().unwrap() >= 1.0 - 1e-5, "{j}");
    assert_eq!(peer_json(&po)["safe_state"], true);
}

#[test]
fn the_topt_law_refuses_a_table_of_another_robot() {
    let _g = serial();
    let robot = name("topt_mismatch");
    // The PD-hold test table (model hash 07…07) with the two-link URDF.
    let (_dir, t, c) = common::setup(&robot, "");
    let text = std::fs::read_to_string(&c).unwrap().replace(
        "[robot]\n",
        &format!("[robot]\nurdf = \"{}\"\n", common::law_urdf().display()),
    );
    std::fs::write(&c, text.replace("model_hash", "# model_hash")).unwrap();
    let o = Command::new(env!("CARGO_BIN_EXE_toptrack-rt"))
        .arg("--table")
        .arg(&t)
        .arg("--config")
        .arg(&c)
        .output()
        .unwrap();
    let stderr = assert_exit(&o, 2);
    assert!(
        stderr.contains(&"07".repeat(32))
            && stderr.contains("707575bc3cd210dddb50253f213a150a0113084d054458a89f7566932a7a790f")
            && stderr.contains("two_link.urdf"),
        "{stderr}"
    );
}

#[test]
fn killing_the_peer_stops_within_three_cycles_then_faults() {
    let _g = serial();
    // The premise: the peer answers every cycle until it is killed. A stall of the machine (a
    // VM's stolen time: 3 ms wake jitter was seen in CI) can starve it for three cycles
    // first; the runner then rightly stops on stale states, holds and exits 0, before the
    // kill. Such a run says nothing of the kill and is run again, twice at most.
    let mut attempt = 0;
    let (stderr, j) = loop {
        attempt += 1;
        let robot = name(&format!("kill_peer_{attempt}"));
        let p = peer(&robot, &["--die-after", "200"]);
        let (r, m) = runner(&robot, "", &[]);
        let (ro, _) = finish(r, p);
        let stderr = String::from_utf8_lossy(&ro.stderr).into_owned();
        let j = json(&m);
        let starved_before_the_kill =
            ro.status.code() == Some(0) && j["cycles"].as_u64().is_some_and(|c| c < 200);
        if starved_before_the_kill && attempt < 3 {
            eprintln!(
                "attempt {attempt}: stopped before the kill ({}): again",
                j["trigger"]
            );
            continue;
        }
        assert_exit(&ro, 4);
        break (stderr, j);
    };
    assert_eq!(j["final_state"], "Fault");
    assert_eq!(
        j["trigger"], "no fresh joint state for 3 cycles",
        "{stderr}"
    );
    assert!(stderr.contains("-> Fault: no joint state"), "{stderr}");
    // 200 commands answered (plus possibly a cycle or two without an answer), 3 stale cycles to the
    // stop, 3 more to the fault.
    let cycles = j["cycles"].as_u64().unwrap();
    assert!((205..=212).contains(&cycles), "{cycles}");
}

#[test]
fn drive_fault_stops_and_holds() {
    let _g = serial();
    let (_, po, j) = scenario(&name("fault"), &["--fault-after", "100"], "", &[], 3);
    assert!(j["trigger"].as_str().unwrap().starts_with("drive fault"));
    assert_eq!(peer_json(&po)["safe_state"], true);
}

#[test]
fn nan_and_sequence_gap_stop() {
    let _g = serial();
    for (flag, want) in [
        ("--nan-after", "non-finite q/qd at joint 0"),
        ("--gap-after", "sequence gap"),
    ] {
        // A lenient stale watchdog, so that on a loaded machine a late peer answer cannot
        // trigger a stop before the injected fault does (staleness has its own tests).
        let (_, _, j) = scenario(
            &name(&flag[2..5]),
            &[flag, "50"],
            "[watchdog]\nstale_cycles = 50\n",
            &[],
            3,
        );
        assert!(j["trigger"].as_str().unwrap().starts_with(want), "{j}");
    }
}

#[test]
fn sigterm_is_a_path_preserving_stop() {
    let _g = serial();
    let robot = name("sigterm");
    let p = peer(&robot, &[]);
    let (r, m) = runner(&robot, "", &[]);
    std::thread::sleep(Duration::from_millis(400));
    let rc = Command::new("kill")
        .args(["-TERM", &r.id().to_string()])
        .status()
        .unwrap();
    assert!(rc.success());
    let (ro, po) = finish(r, p);
    assert_exit(&ro, 1);
    assert_eq!(json(&m)["trigger"], "SIGINT/SIGTERM");
    assert_eq!(peer_json(&po)["safe_state"], true);
}

#[test]
fn no_peer_at_all_is_a_fault_with_safe_state() {
    let _g = serial();
    let robot = name("nopeer");
    let (r, m) = runner(&robot, "[watchdog]\narm_timeout_ms = 200\n", &[]);
    let ro = wait(r, Duration::from_secs(20));
    assert_exit(&ro, 4);
    assert_eq!(json(&m)["final_state"], "Fault");
}

#[test]
fn killing_the_runner_is_seen_by_the_robot() {
    let _g = serial();
    let robot = name("kill_runner");
    let p = peer(&robot, &["--idle-ms", "100"]);
    let (mut r, _) = runner(&robot, "", &[]);
    std::thread::sleep(Duration::from_millis(400));
    r.kill().unwrap(); // SIGKILL: no stop, no safe state
    let _ = r.wait();
    let po = wait(p, Duration::from_secs(5));
    let pj = peer_json(&po);
    assert_eq!(pj["runner_gone"], true, "{pj}");
    assert_eq!(pj["safe_state"], false);
}

#[test]
fn bad_config_names_the_key() {
    let _g = serial();
    let robot = name("badcfg");
    let (r, _) = runner(&robot, "[watchdog]\nstale_cycles = 0\n", &[]);
    let ro = wait(r, Duration::from_secs(10));
    let stderr = assert_exit(&ro, 2);
    assert!(stderr.contains("watchdog.stale_cycles"), "{stderr}");
}
