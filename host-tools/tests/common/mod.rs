//! Helpers shared by the CLI tests: the `toptrack` binary, scratch directories, and runs that
//! must succeed or fail, with the output that says why in the failure message.
#![allow(dead_code)]

use std::path::PathBuf;
use std::process::{Command, Output};

/// The `toptrack` binary under test.
pub fn toptrack() -> Command {
    Command::new(env!("CARGO_BIN_EXE_toptrack"))
}

/// The host-tools package directory.
pub fn host() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The repository root (where `toptrack` finds its default files).
pub fn repo_root() -> PathBuf {
    host().join("..")
}

/// A scratch directory for `tag`, named after this test binary and its process.
pub fn temp_dir(tag: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!(
        "toptrack-{}-{tag}-{}",
        env!("CARGO_CRATE_NAME"),
        std::process::id()
    ));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Waits for `c` to exit within `timeout` (killed and a panic with its output otherwise).
pub fn wait(mut c: std::process::Child, timeout: std::time::Duration) -> Output {
    let t0 = std::time::Instant::now();
    while c.try_wait().unwrap().is_none() {
        if t0.elapsed() > timeout {
            let _ = c.kill();
            panic!("process timed out: {:?}", c.wait_with_output().unwrap());
        }
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
    c.wait_with_output().unwrap()
}

fn run(cmd: &mut Command) -> Output {
    cmd.output()
        .unwrap_or_else(|e| panic!("cannot run {cmd:?}: {e}"))
}

/// Runs `cmd`, which must succeed (its stdout and stderr in the message otherwise); its stdout.
#[track_caller]
pub fn succeeds(cmd: &mut Command) -> String {
    let out = run(cmd);
    assert!(
        out.status.success(),
        "{cmd:?}\nstdout:\n{}\nstderr:\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

/// [`succeeds`], its stdout parsed as JSON.
#[track_caller]
pub fn succeeds_json(cmd: &mut Command) -> serde_json::Value {
    let stdout = succeeds(cmd);
    serde_json::from_str(&stdout).unwrap_or_else(|e| panic!("not JSON ({e}): {stdout}"))
}

/// Runs `cmd`, which must fail (its stdout in the message otherwise); its stderr.
#[track_caller]
pub fn fails(cmd: &mut Command) -> String {
    let out = run(cmd);
    assert!(
        !out.status.success(),
        "{cmd:?} succeeded:\n{}",
        String::from_utf8_lossy(&out.stdout)
    );
    String::from_utf8_lossy(&out.stderr).into_owned()
}
