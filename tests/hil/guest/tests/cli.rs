//! The guest program's command line, outside any guest: bad usage exits 2 naming the flag, and
//! the suite does not start without its required options. (This test also makes
//! `cargo test --release` build the `toptrack-hil-guest` binary, which the HIL suite then boots
//! without building anything.)

use std::process::Command;

fn guest(args: &[&str]) -> (Option<i32>, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_toptrack-hil-guest"))
        .args(args)
        .output()
        .expect("the guest binary runs");
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn bad_usage_exits_2_and_names_the_flag() {
    let (code, err) = guest(&["--buses", "vcan0"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains("--buses") && err.contains("<classic>,<fd>"),
        "{err}"
    );
    let (code, err) = guest(&["--protocols", "canopen"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("canopen"), "{err}");
    let (code, err) = guest(&["--unaffected-rel"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("--unaffected-rel needs a value"), "{err}");
}

#[test]
fn the_suite_needs_its_runner_and_table() {
    let (code, err) = guest(&["--buses", "vcan0,vcan1", "--unaffected-rel", "0.05"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("--runner"), "{err}");
}
