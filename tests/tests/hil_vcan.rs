//! Hardware-in-the-loop over a real vcan bus (issue 7): the real runner over the Linux SocketCAN
//! stack against emulated drives, with faults injected on the wire.
//!
//! The machines' own kernel has no CAN, so this boots Debian's kernel under qemu (TCG) with an
//! initramfs made here (busybox, the four CAN modules, candump, the runner and
//! `toptrack-hil-guest`); the guest runs every scenario and prints one JSON line each on the
//! serial console, which this test parses into the summary table. Where `ip link add … type
//! vcan` works on the host, the same guest program runs natively instead, without the VM.
//!
//! Ignored by default (it needs qemu and takes minutes); `.ci/run` runs it after the test step
//! with `cargo test --release -- --ignored --exact hil_vcan --test-threads 1 --nocapture` (the
//! same build as `cargo test --release`: nothing is compiled again).
//! `TOPTRACK_HIL_ONLY=nominal,bus-down` selects scenarios, `TOPTRACK_HIL_TIMEOUT_S` bounds the VM
//! run (default 600 s), `TOPTRACK_HIL_KERNEL` picks a kernel image.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use toptrack_core::table::TableView;
use toptrack_tests::hil::{Initramfs, init_script, parse_console, summary_table};
use toptrack_tests::tolerances::{HIL_TOPT_MAX_ERROR_REL, HIL_UNAFFECTED_REL};
use toptrack_tools::pathfile::PathFile;
use toptrack_tools::plan::{PlanOptions, plan_chain};
use toptrack_tools::simulate::{self, Controller, SimConfig, THESIS_INITIAL_ERROR};

/// Every scenario the guest runs, with its protocols (a missing result is a failure).
const EXPECTED: &[(&str, &[&str])] = &[
    ("nominal", &["cia402", "mit"]),
    ("drop-1pct", &["cia402", "mit"]),
    ("drop-10pct", &["cia402", "mit"]),
    ("burst-5", &["cia402", "mit"]),
    ("burst-beyond-watchdog", &["cia402", "mit"]),
    ("stop-answering", &["cia402", "mit"]),
    ("emcy", &["cia402"]),
    ("freeze", &["cia402", "mit"]),
    ("bus-down", &["cia402", "mit"]),
    ("malformed", &["cia402", "mit"]),
    ("runner-killed", &["cia402", "mit"]),
    ("topt-closed-loop", &["cia402", "mit"]),
    ("topt-payload", &["cia402", "mit"]),
    ("topt-far-start", &["cia402", "mit"]),
];

/// Control period of scenario 1 in the guest \[µs\], and of `simulate`'s reference figure: the
/// thesis's 1 ms. Under TCG a round of the 6-DOF robot takes 6.0–6.6 ms of guest time with 10
/// RK4 sub-steps (stalls up to 30 ms), longer than the period; the runner runs with `lockstep =
/// true` and waits for each answer, so the loop stays the one `simulate` computes.
const TOPT_PERIOD_US: u64 = 1000;

/// RK4 sub-steps per period of the guest's plant and of `simulate`'s figure: `simulate`'s own
/// default, so the reference is `toptrack simulate --scenario thesis-ch6`'s TOPT figure.
const TOPT_SUBSTEPS: usize = toptrack_tools::simulate::PLANT_SUBSTEPS;

/// Scenario 1's inputs: the thesis table (planned as `toptrack demo` does), the URDF, and
/// `toptrack simulate`'s TOPT max error for that table with the thesis's initial error.
struct ToptInputs {
    table: Vec<u8>,
    urdf: &'static str,
    simulated_max_error: f64,
}

fn topt_inputs() -> ToptInputs {
    use toptrack_tools::defaults::{PATH_TOML, ROBOT_NAME, ROBOT_URDF};
    let chain = toptrack_tools::urdf::parse_str(ROBOT_URDF)
        .unwrap_or_else(|e| fail(format!("built-in robot: {e}")));
    let path = PathFile::parse(PATH_TOML).unwrap_or_else(|e| fail(format!("built-in path: {e}")));
    let plan = plan_chain(&chain, ROBOT_NAME, &path, &PlanOptions::thesis())
        .unwrap_or_else(|e| fail(format!("planning the thesis table: {e:#}")));
    let view = TableView::parse(&plan.bytes).unwrap_or_else(|e| fail(format!("table: {e}")));
    let robot = chain
        .robot::<6>(view.gravity())
        .unwrap_or_else(|e| fail(format!("built-in robot: {e}")));
    let mut inputs = simulate::table_inputs::<6>(&view).unwrap_or_else(|e| fail(format!("{e:#}")));
    inputs.tick_s = TOPT_PERIOD_US as f64 * 1e-6;
    let cfg = SimConfig {
        controllers: vec![Controller::Topt],
        substeps: TOPT_SUBSTEPS,
        ..SimConfig::thesis_ch6()
    };
    let out = simulate::closed_loop(&cfg, &robot, &inputs)
        .unwrap_or_else(|e| fail(format!("simulate: {e:#}")));
    ToptInputs {
        table: plan.bytes,
        urdf: ROBOT_URDF,
        simulated_max_error: out.report.controllers[Controller::Topt.key()].max_error_rad,
    }
}

/// The guest's scenario-1 options for files at `table`, `urdf`.
fn topt_args(t: &ToptInputs, table: &str, urdf: &str) -> String {
    let e: Vec<String> = THESIS_INITIAL_ERROR
        .iter()
        .map(|x| format!("{x:e}"))
        .collect();
    format!(
        " --topt-table {table} --topt-urdf {urdf} --topt-initial-error {} --topt-substeps \
         {TOPT_SUBSTEPS} --topt-period-us {TOPT_PERIOD_US} --topt-simulated-max-error {:e} --topt-rel {HIL_TOPT_MAX_ERROR_REL}",
        e.join(","),
        t.simulated_max_error
    )
}

/// The kernel modules, in load order (vcan needs can-dev).
const MODULES: &[(&str, &str)] = &[
    ("can", "net/can/can.ko"),
    ("can-raw", "net/can/can-raw.ko"),
    ("can-dev", "drivers/net/can/dev/can-dev.ko"),
    ("vcan", "drivers/net/can/vcan.ko"),
];

fn workspace() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn fail(msg: impl AsRef<str>) -> ! {
    panic!("HIL: {}", msg.as_ref())
}

/// The release binaries `toptrack-rt` and `toptrack-hil-guest`, as `cargo test --release`
/// builds them (both packages have integration tests, so it builds their binaries): the same
/// command with `--no-run` here is a no-op after the test step (CI's order), and builds them
/// on a fresh tree. Same package selection, so the same features and no rebuild. They are
/// linked dynamically; the initramfs carries the shared libraries `ldd` lists, as it does for
/// `candump`, and the guest CPU is QEMU's `max` model, which has the x86-64-v3 features the
/// build targets (QEMU ≥ 7.2 emulates AVX2 and FMA in TCG; the binaries check at start-up).
fn build_binaries() -> PathBuf {
    let t = Instant::now();
    let st = Command::new(std::env::var("CARGO").unwrap_or_else(|_| "cargo".into()))
        .current_dir(workspace())
        .args(["test", "--release", "--no-run"])
        .stdout(Stdio::null())
        .status()
        .unwrap_or_else(|e| fail(format!("cannot run cargo: {e}")));
    if !st.success() {
        fail(format!("building the HIL binaries failed ({st})"));
    }
    eprintln!("HIL: build {:.1} s", t.elapsed().as_secs_f64());
    let target_dir = std::env::var_os("CARGO_TARGET_DIR")
        .map_or_else(|| workspace().join("target"), PathBuf::from);
    let bins = target_dir.join("release");
    for name in ["toptrack-rt", "toptrack-hil-guest"] {
        if !bins.join(name).is_file() {
            fail(format!("{} was not built", bins.join(name).display()));
        }
    }
    bins
}

fn read(p: &Path) -> Vec<u8> {
    std::fs::read(p).unwrap_or_else(|e| fail(format!("cannot read {}: {e}", p.display())))
}

/// The newest `/boot/vmlinuz-*` with its module tree, or `$TOPTRACK_HIL_KERNEL`.
fn kernel() -> (PathBuf, PathBuf) {
    let image = std::env::var("TOPTRACK_HIL_KERNEL")
        .map(PathBuf::from)
        .ok()
        .or_else(|| {
            let mut v: Vec<PathBuf> = std::fs::read_dir("/boot")
                .ok()?
                .flatten()
                .map(|e| e.path())
                .filter(|p| {
                    p.file_name()
                        .is_some_and(|n| n.to_string_lossy().starts_with("vmlinuz-"))
                })
                .collect();
            v.sort();
            v.pop()
        });
    let Some(image) = image else {
        fail(
            "no kernel image in /boot (apt-get install linux-image-amd64, or set TOPTRACK_HIL_KERNEL)",
        )
    };
    let ver = image
        .file_name()
        .and_then(|n| n.to_str())
        .and_then(|n| n.strip_prefix("vmlinuz-"))
        .unwrap_or_else(|| {
            fail(format!(
                "cannot tell the kernel version of {}",
                image.display()
            ))
        })
        .to_string();
    (
        image,
        PathBuf::from("/lib/modules").join(ver).join("kernel"),
    )
}

/// The shared libraries `ldd` lists for `bin`.
fn libraries(bin: &Path) -> Vec<PathBuf> {
    let out = Command::new("ldd")
        .arg(bin)
        .output()
        .unwrap_or_else(|e| fail(format!("ldd {}: {e}", bin.display())));
    String::from_utf8_lossy(&out.stdout)
        .split_whitespace()
        .filter(|w| w.starts_with('/'))
        .map(PathBuf::from)
        .collect()
}

fn which(name: &str) -> PathBuf {
    std::env::var_os("PATH")
        .and_then(|p| {
            std::env::split_paths(&p)
                .map(|d| d.join(name))
                .find(|c| c.is_file())
        })
        .unwrap_or_else(|| {
            fail(format!(
                "`{name}` not found (apt-get install can-utils busybox-static qemu-system-x86)"
            ))
        })
}

fn guest_args(runner: &str, table: &str) -> String {
    format!("--runner {runner} --table {table} --unaffected-rel {HIL_UNAFFECTED_REL}")
}

fn make_initramfs(bins: &Path, modules: &Path, out: &Path, topt: &ToptInputs) {
    let mut a = Initramfs::new();
    for d in ["proc", "sys", "dev", "tmp", "usr/bin", "hil"] {
        a.dir(d);
    }
    a.file("bin/busybox", 0o755, &read(&which("busybox")));
    let candump = which("candump");
    a.file("usr/bin/candump", 0o755, &read(&candump));
    for lib in libraries(&candump) {
        a.file(&lib.to_string_lossy(), 0o755, &read(&lib));
    }
    for (name, rel) in MODULES {
        let p = modules.join(rel);
        if !p.is_file() {
            fail(format!(
                "kernel module {} missing (compressed modules are not supported; Debian 12 ships plain .ko)",
                p.display()
            ));
        }
        a.file(&format!("lib/modules/{name}.ko"), 0o644, &read(&p));
    }
    for name in ["toptrack-rt", "toptrack-hil-guest"] {
        let bin = bins.join(name);
        a.file(&format!("bin/{name}"), 0o755, &read(&bin));
        for lib in libraries(&bin) {
            a.file(&lib.to_string_lossy(), 0o755, &read(&lib));
        }
    }
    a.file(
        "hil/bench-2dof.topt",
        0o644,
        &read(&workspace().join("rt-runner/data/bench-2dof.topt")),
    );
    a.file("hil/thesis.topt", 0o644, &topt.table);
    a.file("hil/vs060.urdf", 0o644, topt.urdf.as_bytes());
    let names: Vec<&str> = MODULES.iter().map(|m| m.0).collect();
    let init = init_script(
        &names,
        &(guest_args("/bin/toptrack-rt", "/hil/bench-2dof.topt")
            + &topt_args(topt, "/hil/thesis.topt", "/hil/vs060.urdf")),
    );
    a.file("init", 0o755, init.as_bytes());
    std::fs::write(out, a.finish()).unwrap_or_else(|e| fail(format!("{}: {e}", out.display())));
}

fn ip(args: &[&str]) -> bool {
    Command::new("ip")
        .args(args)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success())
}

/// Run natively if this kernel has vcan: returns the suite's stdout.
fn try_native(bins: &Path, only: &str, topt: &ToptInputs) -> Option<String> {
    let (b0, b1) = ("tthil0", "tthil1");
    if !ip(&["link", "add", "dev", b0, "type", "vcan"]) {
        return None;
    }
    let ok = ip(&["link", "set", b0, "mtu", "16"])
        && ip(&["link", "set", "up", b0])
        && ip(&["link", "add", "dev", b1, "type", "vcan"])
        && ip(&["link", "set", "up", b1]);
    let out = ok.then(|| {
        let table = workspace().join("rt-runner/data/bench-2dof.topt");
        let runner = bins.join("toptrack-rt");
        let files =
            std::env::temp_dir().join(format!("toptrack-hil-native-{}", std::process::id()));
        let _ = std::fs::create_dir_all(&files);
        let (t, u) = (files.join("thesis.topt"), files.join("vs060.urdf"));
        let _ = std::fs::write(&t, &topt.table);
        let _ = std::fs::write(&u, topt.urdf);
        let args = guest_args(&runner.to_string_lossy(), &table.to_string_lossy())
            + &topt_args(topt, &t.to_string_lossy(), &u.to_string_lossy());
        Command::new(bins.join("toptrack-hil-guest"))
            .args(["--buses", &format!("{b0},{b1}"), "--only", only])
            .args(args.split_whitespace())
            .stderr(Stdio::inherit())
            .output()
            .map(|o| String::from_utf8_lossy(&o.stdout).into_owned())
            .unwrap_or_else(|e| format!("cannot run the suite natively: {e}"))
    });
    ip(&["link", "del", b0]);
    ip(&["link", "del", b1]);
    Some(out.unwrap_or_else(|| fail("vcan exists natively but the buses could not be set up")))
}

fn run_vm(bins: &Path, only: &str, topt: &ToptInputs) -> String {
    let (image, modules) = kernel();
    let work = std::env::temp_dir().join(format!("toptrack-hil-{}", std::process::id()));
    std::fs::create_dir_all(&work).unwrap_or_else(|e| fail(format!("{}: {e}", work.display())));
    let initrd = work.join("initramfs.cpio");
    make_initramfs(bins, &modules, &initrd, topt);
    let console = work.join("console.log");
    let timeout = Duration::from_secs(
        std::env::var("TOPTRACK_HIL_TIMEOUT_S")
            .ok()
            .and_then(|v| v.parse().ok())
            .unwrap_or(600),
    );
    let log = std::fs::File::create(&console).unwrap_or_else(|e| fail(e.to_string()));
    let t = Instant::now();
    let mut qemu = Command::new(which("qemu-system-x86_64"))
        .args([
            "-accel",
            "tcg",
            "-cpu",
            "max",
            "-smp",
            "2",
            "-m",
            "512M",
            "-nographic",
            "-no-reboot",
        ])
        .arg("-kernel")
        .arg(&image)
        .arg("-initrd")
        .arg(&initrd)
        .args([
            "-append",
            &format!("console=ttyS0 panic=-1 quiet hil.only={only}"),
        ])
        .stdin(Stdio::null())
        .stdout(log)
        .stderr(Stdio::null())
        .spawn()
        .unwrap_or_else(|e| fail(format!("cannot start qemu: {e}")));
    let status = loop {
        if let Some(st) = qemu.try_wait().unwrap_or_else(|e| fail(e.to_string())) {
            break Some(st);
        }
        if t.elapsed() > timeout {
            let _ = qemu.kill();
            let _ = qemu.wait();
            break None;
        }
        std::thread::sleep(Duration::from_millis(200));
    };
    let text = std::fs::read_to_string(&console).unwrap_or_default();
    let tail: Vec<&str> = text
        .lines()
        .rev()
        .take(30)
        .collect::<Vec<_>>()
        .into_iter()
        .rev()
        .collect();
    eprintln!(
        "HIL: VM run {:.1} s (qemu {status:?}), console {}",
        t.elapsed().as_secs_f64(),
        console.display()
    );
    if status.is_none() {
        fail(format!(
            "the VM did not power off within {} s (TOPTRACK_HIL_TIMEOUT_S); console tail:\n{}",
            timeout.as_secs(),
            tail.join("\n")
        ));
    }
    if !parse_console(&text).booted {
        fail(format!(
            "the VM did not boot (no `HIL-VM booted` line); console tail:\n{}",
            tail.join("\n")
        ));
    }
    let _ = std::fs::remove_file(&initrd);
    text
}

#[test]
#[ignore = "needs qemu; .ci/run runs it"]
fn hil_vcan() {
    let only = std::env::var("TOPTRACK_HIL_ONLY").unwrap_or_else(|_| "all".into());
    let t = Instant::now();
    let bins = build_binaries();
    let topt = topt_inputs();
    let (text, mode) = match try_native(&bins, &only, &topt) {
        Some(out) => (out, "native vcan"),
        None => (
            run_vm(&bins, &only, &topt),
            "qemu guest (host kernel has no vcan)",
        ),
    };
    let c = parse_console(&text);
    println!(
        "\nHIL suite ({mode}; buses {})",
        c.buses.as_deref().unwrap_or("?")
    );
    print!("{}", summary_table(&c.results));
    println!("HIL total {:.1} s", t.elapsed().as_secs_f64());
    assert!(
        c.bad_lines.is_empty(),
        "unparsable result lines: {:?}",
        c.bad_lines
    );
    let Some(verdict) = c.verdict else {
        fail("the suite printed neither `HIL PASS` nor `HIL FAIL`")
    };
    if only == "all" {
        for (name, protos) in EXPECTED {
            for p in *protos {
                assert!(
                    c.results
                        .iter()
                        .any(|r| r["scenario"] == *name && r["protocol"] == *p),
                    "no result for scenario {name} ({p})"
                );
            }
        }
    }
    let failed: Vec<String> = c
        .results
        .iter()
        .filter(|r| r["pass"] != true)
        .map(|r| format!("{} ({}): {}", r["scenario"], r["protocol"], r["failures"]))
        .collect();
    assert!(
        failed.is_empty(),
        "HIL scenarios failed:\n{}",
        failed.join("\n")
    );
    assert!(
        !c.results.is_empty(),
        "no scenario ran (TOPTRACK_HIL_ONLY={only})"
    );
    assert!(verdict, "the suite reported HIL FAIL");
}
