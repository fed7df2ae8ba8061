//! The motion service end to end over iceoryx2 (issue 19): `toptrack sim-robot` and `toptrack
//! runner --serve` as separate processes on the runner's 2-joint test robot (its path ends where
//! it starts, so the same table runs again from each hold), and `toptrack motion` as the client:
//! motions sent one after the other run back to back and end held (exit 0 each), a table of
//! another robot is refused with the reason (exit 2), a client killed while its motion runs
//! disturbs nothing, a cancel stops the running motion along its path (its client exits 1), a
//! motion that starts away from the hold is refused (exit 2), the state is reported, and SIGINT
//! ends the service from the hold (exit code: the last motion's).
//!
//! Robust on a loaded 2-core machine as `e2e_sim_robot.rs`: lockstep robot and runner, a
//! lenient watchdog, assertions on replies and exit codes only.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Child, Output, Stdio};
use std::time::{Duration, Instant};

use common::{toptrack, wait};

fn data(file: &str) -> PathBuf {
    common::repo_root().join("rt-runner/tests/data").join(file)
}

/// A child killed when the test ends early: a failed assertion must not leave a serving runner
/// and a lockstep robot behind, which never exit on their own.
struct Reaped(Option<Child>);

impl Reaped {
    fn take(&mut self) -> Child {
        self.0.take().expect("taken once")
    }
}

impl Drop for Reaped {
    fn drop(&mut self) {
        if let Some(c) = &mut self.0 {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

fn motion(name: &str, args: &[&str]) -> Output {
    toptrack()
        .arg("motion")
        .args(args)
        .args(["--robot", name])
        .output()
        .unwrap()
}

fn text(o: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

#[test]
fn motions_sent_to_the_service_run_back_to_back_and_another_robots_table_is_refused() {
    let name = format!("svc-{}", std::process::id());
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(&name);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let (table, urdf) = (data("two_link.topt"), data("two_link.urdf"));
    let config = dir.join("runner.toml");
    std::fs::write(
        &config,
        format!(
            "transport = \"iceoryx2\"\nlockstep = true\nlog_level = \"info\"\n[robot]\nname = \
             \"{name}\"\nurdf = \"{}\"\n[watchdog]\nstale_cycles = 50\nmax_seq_gap = 10\n[stop]\n\
             hold_ms = 100\n",
            urdf.display()
        ),
    )
    .unwrap();
    let mut sim = Reaped(Some(
        toptrack()
            .arg("sim-robot")
            .args(["--lockstep", "--robot-name", &name, "--idle-ms", "2000"])
            .arg("--robot")
            .arg(&urdf)
            .arg("--table")
            .arg(&table)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap(),
    ));
    let log = dir.join("runner.log");
    let mut runner = Reaped(Some(
        toptrack()
            .args(["runner", "--serve", "--table"])
            .arg(&table)
            .arg("--config")
            .arg(&config)
            .stdout(Stdio::null())
            .stderr(std::fs::File::create(&log).unwrap())
            .spawn()
            .unwrap(),
    ));
    let runner_log = || std::fs::read_to_string(&log).unwrap_or_default();

    // The first motion (the table the service started with) ends held.
    let t0 = Instant::now();
    loop {
        let o = motion(&name, &["status", "--timeout-s", "2"]);
        if o.status.success() && text(&o).contains("runner holding") {
            break;
        }
        assert!(
            t0.elapsed() < Duration::from_secs(60),
            "the service never held after its first motion: {}\n{}",
            text(&o),
            runner_log()
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    let table_arg = table.to_str().unwrap();
    for id in ["11", "12"] {
        let o = motion(
            &name,
            &[
                "send",
                "--table",
                table_arg,
                "--id",
                id,
                "--wait",
                "--timeout-s",
                "60",
            ],
        );
        let t = text(&o);
        assert_eq!(
            o.status.code(),
            Some(0),
            "motion {id}: {t}\n{}",
            runner_log()
        );
        assert!(
            t.contains(&format!("motion {id}: accepted"))
                && t.contains(&format!("motion {id}: started"))
                && t.contains(&format!("motion {id}: ended, exit code 0 (path finished)")),
            "{t}"
        );
    }
    let denso = dir.join("denso.topt");
    let out = toptrack()
        .current_dir(common::repo_root())
        .args(["plan", "--N", "20", "--R", "0", "--out"])
        .arg(&denso)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", text(&out));
    let o = motion(
        &name,
        &[
            "send",
            "--table",
            denso.to_str().unwrap(),
            "--id",
            "13",
            "--wait",
        ],
    );
    let t = text(&o);
    assert_eq!(o.status.code(), Some(2), "{t}");
    assert!(
        t.contains("motion 13: refused")
            && t.contains("the table has 6 joints, the runner's robot 2"),
        "{t}"
    );

    // A client killed while its motion runs: the motion ends held all the same, and the next
    // one runs.
    let mut killed = toptrack()
        .args([
            "motion", "send", "--table", table_arg, "--id", "14", "--wait", "--robot", &name,
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    // Its motion started: the third "next motion" of the log (11, 12, 14).
    while runner_log().matches("next motion").count() < 3 {
        assert!(t0.elapsed() < Duration::from_secs(60), "{}", runner_log());
        std::thread::sleep(Duration::from_millis(5));
    }
    killed.kill().unwrap();
    let _ = killed.wait();
    let o = motion(
        &name,
        &[
            "send",
            "--table",
            table_arg,
            "--id",
            "15",
            "--wait",
            "--timeout-s",
            "60",
        ],
    );
    assert_eq!(o.status.code(), Some(0), "{}\n{}", text(&o), runner_log());

    // A cancel stops the running motion along its path; its waiting client exits 1. The motion
    // is the test path at 0.5 rad/s (6.9 s), so that the cancel lands while it runs however
    // slowly the clients start on a loaded machine.
    let slow = dir.join("slow.topt");
    let out = toptrack()
        .args(["plan", "--N", "50", "--v-max", "0.5,0.5", "--robot"])
        .arg(&urdf)
        .arg("--path")
        .arg(data("two_link_path.toml"))
        .arg("--out")
        .arg(&slow)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", text(&out));
    let mut waiting = toptrack()
        .args([
            "motion",
            "send",
            "--table",
            slow.to_str().unwrap(),
            "--wait",
            "--id",
            "16",
        ])
        .args(["--robot", &name])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    while !text(&motion(&name, &["status"])).contains("runner tracking; motion 16") {
        assert!(waiting.try_wait().unwrap().is_none(), "{}", runner_log());
        assert!(t0.elapsed() < Duration::from_secs(60), "{}", runner_log());
    }
    let o = motion(&name, &["cancel"]);
    assert!(
        o.status.success() && text(&o).contains("motion 16: accepted, stopping along the path"),
        "{}",
        text(&o)
    );
    let out = wait(waiting, Duration::from_secs(60));
    assert_eq!(out.status.code(), Some(1), "{}", text(&out));
    assert!(
        text(&out).contains("motion 16: ended, exit code 1 (cancelled by a client)"),
        "{}",
        text(&out)
    );
    let o = motion(&name, &["cancel"]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(
        text(&o).contains("no motion runs (runner holding)"),
        "{}",
        text(&o)
    );

    // A motion that starts away from the hold is refused there, and the hold goes on: it starts
    // at (−1, 1) rad, more than 1 rad from every point of the test path, wherever the cancel
    // stopped it.
    let away = dir.join("away.toml");
    std::fs::write(
        &away,
        "name = \"away\"\n[spline]\nend = \"not-a-knot\"\nwaypoints = [[-1.0, 1.0], [-0.5, \
         0.5], [0.0, 0.0]]\n[motion]\nsd_start = 0.0\nsd_end = 0.0\n",
    )
    .unwrap();
    let away_table = dir.join("away.topt");
    let out = toptrack()
        .args(["plan", "--N", "20", "--no-velocity-limits", "--robot"])
        .arg(&urdf)
        .arg("--path")
        .arg(&away)
        .arg("--out")
        .arg(&away_table)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", text(&out));
    let o = motion(
        &name,
        &[
            "send",
            "--table",
            away_table.to_str().unwrap(),
            "--id",
            "20",
            "--wait",
        ],
    );
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(
        text(&o).contains("motion 20: refused: refusing to start")
            && text(&o).contains("move it to p(s_0) first"),
        "{}",
        text(&o)
    );
    assert!(text(&motion(&name, &["status"])).contains("runner holding"));

    let runner = runner.take();
    let pid = runner.id().to_string();
    assert!(
        std::process::Command::new("kill")
            .args(["-INT", &pid])
            .status()
            .unwrap()
            .success()
    );
    let out = wait(runner, Duration::from_secs(30));
    let log = runner_log();
    // The last motion's exit code: the cancelled one's.
    assert_eq!(out.status.code(), Some(1), "{log}");
    assert!(log.contains("5 finished, 1 stopped, 2 refused"), "{log}");
    let _ = wait(sim.take(), Duration::from_secs(30));
    let _ = std::fs::remove_dir_all(&dir);
}
