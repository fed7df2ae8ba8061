//! The bad-input suite (issue 16): one table of (command, input, expected exit code, words the
//! message must contain), run against the real binaries (`toptrack` and the runner's CLI as
//! `toptrack runner`, the very code of `toptrack-rt`).
//!
//! Every case runs in a fresh directory holding the fixtures (a URDF, a path file, a table, a
//! runner config, an anchor instance, a samples file, a FIFO, a symlink, …) and must:
//! * exit with its code (never 101 = panic, 134 = abort, nor end by a signal);
//! * finish within [`CASE_TIMEOUT`];
//! * print every listed word on stderr;
//! * leave every byte of its directory as it was (inputs and unnamed outputs), except the
//!   outputs a succeeding control case names, and leave `/dev/null` a character device.
//!
//! The device-node outputs are the case directory's own `null` (a character device made with
//! `mknod` as root, else a symlink to `/dev/null`, which a regression would replace instead of
//! the device): a build that replaces its output with a regular file never breaks the
//! machine's `/dev/null`.
//!
//! The cases cover each defect of the issue and each flag and config key by kind (negative,
//! zero, huge, NaN, wrong count). They run on a few threads; the whole suite takes seconds.
//!
//! `TOPTRACK_BAD_INPUT_EXE=<path>` runs the table against another build of `toptrack` (an older
//! one, to see which cases it fails; cap its memory with `ulimit -v`, some of those inputs make
//! an unbounded build allocate without limit).

mod common;

use std::collections::BTreeMap;
use std::fs;
use std::os::unix::fs::FileTypeExt;
use std::os::unix::process::ExitStatusExt;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::Mutex;
use std::time::{Duration, Instant};

use common::{host, temp_dir};
use toptrack_core::table::{CRC_OFFSET, Crc32c, TableView};

/// No case may run longer than this.
const CASE_TIMEOUT: Duration = Duration::from_secs(10);
/// Parallel runs.
const THREADS: usize = 4;

/// One row of the table.
struct Case {
    /// The arguments after `toptrack` (split on spaces; `{dir}` is the case directory).
    args: String,
    /// Expected exit code.
    code: i32,
    /// Words stderr must contain.
    words: Vec<&'static str>,
    /// Extra files for this case (name, contents; `{urdf}` is the fixture URDF's path).
    files: Vec<(&'static str, String)>,
    /// Files a succeeding case may change.
    may_change: Vec<&'static str>,
}

fn case(args: &str, code: i32, words: &[&'static str]) -> Case {
    Case {
        args: args.to_string(),
        code,
        words: words.to_vec(),
        files: Vec::new(),
        may_change: Vec::new(),
    }
}

impl Case {
    fn with(mut self, name: &'static str, contents: impl Into<String>) -> Self {
        self.files.push((name, contents.into()));
        self
    }
    fn changes(mut self, name: &'static str) -> Self {
        self.may_change.push(name);
        self
    }
}

/// A runner config for the fixture robot with `top` keys before and `rest` sections after
/// `[robot]`.
fn runner_toml(top: &str, rest: &str) -> String {
    format!(
        "transport = \"iceoryx2\"\nlock_memory = false\npriority = 0\n{top}\n[robot]\nname = \
         \"badinput\"\nurdf = \"{{urdf}}\"\n{rest}"
    )
}

/// The runner on the fixture table and a config made by [`runner_toml`].
fn runner(top: &str, rest: &str, code: i32, words: &[&'static str]) -> Case {
    case(
        "runner --table t.topt --config c.toml --max-cycles 1",
        code,
        words,
    )
    .with("c.toml", runner_toml(top, rest))
}

/// sim-robot with a short wait, so that a value wrongly accepted ends fast (exit 1: no runner).
fn sim_robot(extra: &str, words: &[&'static str]) -> Case {
    let name = if extra.contains("--robot-name") {
        ""
    } else {
        " --robot-name bad-input"
    };
    let wait = if extra.contains("--wait-ms") {
        ""
    } else {
        " --wait-ms 50"
    };
    case(&format!("sim-robot{wait}{name} {extra}"), 2, words)
}

const DENSO: &str = include_str!("../models/denso_vs060.urdf");
const THESIS_PATH: &str = include_str!("../paths/thesis_ch6.toml");
const TWO_LINK_TABLE: &[u8] = include_bytes!("../../rt-runner/tests/data/two_link.topt");

/// A 1-joint kinematic anchor instance (q = s on [0, 1]).
fn instance(n: &str, breakpoints: &str, extra: &str) -> String {
    format!(
        r#"{{"schema": "toppra-anchor-instance/1", "name": "tiny", "family": "kin", "dof": 1,
        "N": {n}, "sd_start": 0.0, "sd_end": 0.0, "ss_waypoints": [0.0, 1.0],
        "waypoints": [[0.0], [1.0]], "vlim": [[-1.0, 1.0]], "alim": [[-1.0, 1.0]],
        "spline": {{"breakpoints": {breakpoints}, "coeffs": [[[0.0]], [[0.0]], [[1.0]], [[0.0]]],
        "bc_type": "not-a-knot"}} {extra}}}"#
    )
}

/// A torq instance with these point masses.
fn torq_instance(masses: &str) -> String {
    r#"{"schema": "toppra-anchor-instance/1", "name": "tq", "family": "torq", "dof": 1,
    "N": 10, "sd_start": 0.0, "sd_end": 0.0, "ss_waypoints": [0.0, 1.0],
    "waypoints": [[0.0], [1.0]], "vlim": [[-1.0, 1.0]], "tau_lim": [[-10.0, 10.0]],
    "spline": {"breakpoints": [0.0, 1.0], "coeffs": [[[0.0]], [[0.0]], [[1.0]], [[0.0]]],
    "bc_type": "not-a-knot"}, "model": {"link_lengths": [1.0], "masses": MASSES, "gravity": 9.81}}"#
        .replace("MASSES", masses)
}

/// The Denso URDF with the first match of `from` replaced by `to`.
fn denso_with(from: &str, to: &str) -> String {
    assert!(DENSO.contains(from), "{from}");
    DENSO.replacen(from, to, 1)
}

fn path_toml(waypoints: &str, extra: &str) -> String {
    format!("[spline]\n{extra}waypoints = {waypoints}\n")
}

/// A URDF of `n` nested elements.
fn nested_urdf(n: usize) -> String {
    format!(
        "<robot name=\"deep\">{}{}</robot>",
        "<a>".repeat(n),
        "</a>".repeat(n)
    )
}

/// The 2-joint test table with the Denso model hash (under its gravity) and a fixed CRC: valid
/// bytes whose header contradicts the model it names.
fn two_joint_table_with_denso_hash() -> Vec<u8> {
    let view = TableView::parse(TWO_LINK_TABLE).unwrap();
    let chain = toptrack_rt::urdf::parse_str(DENSO).unwrap();
    let hash = toptrack_tools::plan::chain_model_hash(&chain, view.gravity()).unwrap();
    let mut bytes = TWO_LINK_TABLE.to_vec();
    bytes[64..96].copy_from_slice(&hash);
    let mut c = Crc32c::new();
    c.update(&bytes[..CRC_OFFSET]);
    c.update(&[0; 4]);
    c.update(&bytes[CRC_OFFSET + 4..]);
    bytes[CRC_OFFSET..CRC_OFFSET + 4].copy_from_slice(&c.finish().to_le_bytes());
    assert!(TableView::parse(&bytes).is_ok());
    bytes
}

#[allow(clippy::too_many_lines)]
fn cases() -> Vec<Case> {
    let nan6 = "NaN,0,0,0,0,0";
    let mut v = vec![
        // ---- Data loss: outputs that are devices, FIFOs, symlinks, inputs, unnamed files.
        case("plan --out null", 2, &["null", "character device"]),
        case("plan --out fifo", 2, &["fifo", "FIFO"]),
        case("plan --out {dir}", 2, &["directory"]),
        case(
            "plan --robot robot.urdf --path path.toml --out path.toml",
            2,
            &["is the input"],
        ),
        case(
            "plan --robot robot.urdf --path path.toml --out robot.urdf",
            2,
            &["is the input"],
        ),
        case(
            "plan --robot robot.urdf --path path.toml --out link.toml",
            2,
            &["is the input"],
        ),
        case(
            "plan --out dangling.topt",
            2,
            &["symlink to a missing file"],
        ),
        // A symlink to a regular file is written through (control: exit 0, the link stays).
        case("plan --out table-link.topt", 0, &[]).changes("old.topt"),
        case("demo --keep keep", 2, &["keep/table.topt", "--force"]),
        // ---- Grasp files and the grasp command.
        case("grasp missing.toml", 2, &["missing.toml"]),
        case(
            "grasp path.toml",
            2,
            &["grasp file path.toml", "unknown field `motion`"],
        ),
        case("grasp --grasp-vertices 7", 2, &["[8, 2000]"]),
        case("grasp --samples 10", 2, &["--samples", "100..=1000000"]),
        case("grasp bad_grasp.toml", 2, &["cup.friction", "[0.001, 2]"]).with(
            "bad_grasp.toml",
            toptrack_tools::grasp::THESIS_NOTEBOOK_TOML.replace("friction = 0.3", "friction = 5"),
        ),
        case(
            "plan --grasp g.toml --grasp-margin 0.7",
            2,
            &["--grasp-margin", "[0, 0.5]"],
        )
        .with("g.toml", toptrack_tools::grasp::THESIS_NOTEBOOK_TOML),
        case("plan --grasp-margin 0.1", 2, &["--grasp"]),
        case("plan --grasp g.toml --out g.toml", 2, &["is the input"])
            .with("g.toml", toptrack_tools::grasp::THESIS_NOTEBOOK_TOML),
        case(
            "plan --grasp bad_grasp.toml",
            2,
            &["cup.friction", "[0.001, 2]"],
        )
        .with(
            "bad_grasp.toml",
            toptrack_tools::grasp::THESIS_NOTEBOOK_TOML.replace("friction = 0.3", "friction = 5"),
        ),
        case(
            "experiment pick-place --paths 0",
            2,
            &["--paths", "1..=200"],
        ),
        case(
            "experiment pick-place --paths 1 --plot a.txt",
            2,
            &[".svg or .png"],
        ),
        case(
            "experiment pick-place --paths 1 --grasp g.svg --plot g.svg",
            2,
            &["is the input"],
        )
        .with("g.svg", toptrack_tools::grasp::THESIS_NOTEBOOK_TOML),
        // ---- Task-space limits: every part of LINK:OFFSET:VALUE checked, the range named.
        case("solve --frame-speed Flange:0,0,0:0", 2, &["(0, 10000]"]),
        case("solve --frame-speed Flange:0,0,0:inf", 2, &["(0, 10000]"]),
        case("solve --frame-speed Flange:0,0,0:x", 2, &["not a number"]),
        case(
            "solve --frame-speed Flange:0,0:1",
            2,
            &["x,y,z", "[-10, 10]"],
        ),
        case("solve --frame-speed Flange:0,0,NaN:1", 2, &["x,y,z"]),
        case("solve --frame-speed Flange:1", 2, &["LINK:OFFSET:VALUE"]),
        case(
            "solve --frame-speed Tool:0,0,0:1",
            2,
            &["no link \"Tool\"", "Flange"],
        ),
        case(
            "solve --frame-accel BASE:0,0,0:1",
            2,
            &["fixed to the base"],
        ),
        case(
            &["solve"]
                .into_iter()
                .chain(std::iter::repeat_n("--frame-speed J5:0,0,0:1", 7))
                .collect::<Vec<_>>()
                .join(" "),
            2,
            &["given 7 times", "at most 6"],
        ),
        case(
            "solve --frame-accel Flange:0,0,0:1 --frame-accel-error 0.001",
            2,
            &["--frame-accel-error", "[0.005, 0.25]"],
        ),
        case("demo --plot plots", 2, &["demo.svg", "--force"]),
        runner("metrics = \"t.topt\"", "", 2, &["metrics", "is the input"]),
        runner("metrics = \"c.toml\"", "", 2, &["metrics", "is the input"]),
        runner("metrics = \"fifo\"", "", 2, &["metrics", "FIFO"]),
        case("simulate --controller tt --plot robot.urdf.svg", 0, &[]).changes("robot.urdf.svg"),
        case("simulate --controller tt --plot fifo.svg", 2, &["FIFO"]),
        case("inspect t.topt --plot t.topt", 2, &["is the input"]),
        case(
            "inspect t.topt --plot a.svg --torque-plot a.svg",
            2,
            &["two outputs"],
        ),
        // ---- The trajectory exports (issue 15): format, --dt, outputs checked before anything
        // is planned or written.
        case(
            "solve --trajectory t.txt",
            2,
            &["--trajectory", ".json or .csv"],
        ),
        case("solve --spline s.csv", 2, &["--spline", ".json"]),
        case("solve --trajectory t.json --dt 0", 2, &["--dt", "(0, 1]"]),
        case(
            "solve --trajectory t.json --dt=-1e-3",
            2,
            &["--dt", "(0, 1]"],
        ),
        case("solve --trajectory t.json --dt NaN", 2, &["--dt", "(0, 1]"]),
        case("solve --trajectory t.json --dt 2", 2, &["--dt", "(0, 1]"]),
        case("solve --dt 0.01", 2, &["--trajectory"]),
        case(
            "solve --trajectory t.json --dt 1e-12",
            2,
            &["samples", "choose a larger --dt"],
        ),
        case(
            "solve --trajectory t.json --spline t.json",
            2,
            &["two outputs"],
        ),
        case("solve --trajectory fifo.csv", 2, &["FIFO"]),
        case(
            "plan --out new.topt --trajectory t.json --dt 1e-12",
            2,
            &["samples", "choose a larger --dt"],
        ),
        case(
            "plan --out new.topt --spline new.topt",
            2,
            &["--spline", ".json"],
        ),
        case(
            "plan --out new.json --trajectory new.json",
            2,
            &["two outputs"],
        ),
        case(
            "plan --robot robot.urdf --path path.toml --out new.topt --trajectory path.csv",
            0,
            &[],
        )
        .changes("new.topt")
        .changes("path.csv"),
        case("inspect t.topt --trajectory t.topt", 2, &[".json or .csv"]),
        case("inspect t.topt --trajectory t.csv --dt 0", 2, &["--dt"]),
        case(
            "inspect t.topt --trajectory a.json --plot a.json",
            2,
            &["two outputs"],
        ),
        case(
            "inspect t.topt --trajectory out.csv --spline out.json",
            0,
            &[],
        )
        .changes("out.csv")
        .changes("out.json"),
        case("solve --limits everywhere", 2, &["--limits", "continuous"]),
        // ---- Crashes, hangs, unbounded memory.
        case("solve --robot deep.urdf", 2, &["deeper than 32"]),
        case(
            "plan --robot deep.urdf --path path.toml",
            2,
            &["deeper than 32"],
        ),
        case(
            "rnea --robot deep.urdf --samples samples.json",
            2,
            &["deeper than 32"],
        ),
        case(
            "sim-robot --robot deep.urdf --wait-ms 50",
            2,
            &["deeper than 32"],
        ),
        runner("", "", 2, &["deeper than 32"])
            .with("c.toml", runner_toml("", "").replace("{urdf}", "deep.urdf")),
        case("solve --N 18446744073709551615", 2, &["--N", "2..=1048576"]),
        case("solve --N 4294967296", 2, &["--N", "2..=1048576"]),
        case("simulate --N 2147483648", 2, &["--N", "2..=1048576"]),
        case(
            "simulate --N 18446744073709551615",
            2,
            &["--N", "2..=1048576"],
        ),
        case("plan --N 18446744073709551615", 2, &["--N", "2..=1048576"]),
        case(
            "solve huge_n.json",
            2,
            &["N = 18446744073709551615", "2..=1048576"],
        ),
        case("solve n40.json", 2, &["N = 1099511627776"]),
        case(
            "bench --instances anchors --repeats 18446744073709551615",
            2,
            &["--repeats", "1..=100000"],
        ),
        runner(
            "trace_cycles = 100000000000",
            "",
            2,
            &["trace_cycles", "0..=600000"],
        ),
        sim_robot("--delay 1000000000", &["--delay", "0..=10000"]),
        case("inspect dof2_denso.topt", 2, &["2 joints", "6 joints"]),
        case(
            "runner --table t.topt --config /dev/zero",
            2,
            &["/dev/zero", "character device"],
        ),
        case("inspect /dev/zero", 2, &["/dev/zero", "character device"]),
        case(
            "simulate --table /dev/zero",
            2,
            &["/dev/zero", "character device"],
        ),
        case("inspect sparse.topt", 2, &["sparse.topt", "128 MiB"]),
        case("simulate --table sparse.topt", 2, &["128 MiB"]),
        case("inspect fifo", 2, &["FIFO"]),
        case("simulate --table fifo", 2, &["FIFO"]),
        case("bench --instances fifo_anchors", 2, &["FIFO"]),
        case("solve fifo", 2, &["FIFO"]),
        case("solve --robot fifo", 2, &["FIFO"]),
        case("solve --path fifo", 2, &["FIFO"]),
        case("runner --table fifo --config r.toml", 2, &["FIFO"]),
        case("runner --table t.topt --config fifo", 2, &["FIFO"]),
        case("rnea --robot robot.urdf --samples fifo", 2, &["FIFO"]),
        // ---- Nonsense accepted silently.
        case("plan --N 1", 2, &["--N", "2..=1048576"]),
        case("solve --N 1", 2, &["--N", "2..=1048576"]),
        runner(
            "",
            "[watchdog]\narm_timeout_ms = 18446744073710",
            2,
            &["watchdog.arm_timeout_ms", "1..=600000"],
        ),
        runner(
            "",
            "[stop]\nhold_ms = 18446744073710",
            2,
            &["stop.hold_ms", "0..=600000"],
        ),
        runner(
            "",
            "[watchdog]\nqd_max = [-1, 1, 1, 1, 1, 1]",
            2,
            &["watchdog.qd_max", "(0, 1000]"],
        ),
        runner(
            "",
            "[watchdog]\nqd_max = [0, 1, 1, 1, 1, 1]",
            2,
            &["watchdog.qd_max", "(0, 1000]"],
        ),
        runner(
            "",
            "[watchdog]\nq_min = [inf, 0, 0, 0, 0, 0]",
            2,
            &["watchdog.q_min", "finite"],
        ),
        runner(
            "",
            "[watchdog]\nvelocity_margin = 1e308",
            2,
            &["velocity_margin", "[1, 10]", "1e308"],
        ),
        runner("cpu = 999", "", 2, &["cpu", "999", "CPUs"]),
        runner(
            "",
            "[can]\nbuses = []",
            2,
            &["[can]", "transport = \"can\""],
        ),
        case(
            "bench --instances anchors --repeats 0",
            2,
            &["--repeats", "1..=100000"],
        ),
        case("solve inst.json --N 7", 2, &["--N", "instance"]),
        case(
            "solve inst.json --gravity 1e6",
            2,
            &["--gravity", "instance"],
        ),
        case(
            "plan --vmax-scale 0.01",
            2,
            &["--vmax-scale", "no velocity limits"],
        ),
        case(
            "plan --robot robot.urdf --path path.toml --no-velocity-limits --vmax-scale 0.5",
            2,
            &["--vmax-scale"],
        ),
        case("solve short_bp.json", 2, &["breakpoints", "[0, 1]"]),
        case("solve neg_mass.json", 2, &["model.masses[0]", "> 0"]),
        case("solve zero_mass.json", 2, &["model.masses[0]", "> 0"]),
        case("solve --robot dup_link.urdf", 2, &["two links", "unique"]),
        case("solve --robot dup_joint.urdf", 2, &["two joints", "unique"]),
        case("solve --robot triangle.urdf", 2, &["triangle inequality"]),
        case("solve --robot neg_inertia.urdf", 2, &["principal moment"]),
        case(
            "simulate --plant-payload-kg=-1",
            2,
            &["--plant-payload-kg", "[0, 10000]"],
        ),
        case("simulate --os-kx=-10", 2, &["--os-kx"]),
        // A lost path: supervision stops it (exit 4: 100 kg falls during the stop too, to the
        // safe state); unsupervised the run fails (exit 1).
        case(
            "simulate --controller topt --plant-payload-kg 100 --json",
            4,
            &["stopped by supervision", "following error", "safe state"],
        ),
        case(
            "simulate --controller topt --plant-payload-kg 100 --supervision off --json",
            1,
            &["no controller reached"],
        ),
        case(
            "simulate --initial-error=0.3,0,0,0,0,0 --controller topt",
            2,
            &[
                "refusing to start",
                "joint 0 is 0.3000 rad off",
                "--start-tolerance",
            ],
        ),
        case(
            "simulate --following-error 0",
            2,
            &["--following-error", "(0, 100]"],
        ),
        case(
            "simulate --start-tolerance NaN",
            2,
            &["--start-tolerance", "(0, 100]"],
        ),
        case(
            "simulate --max-fallback-ticks 10001",
            2,
            &["--max-fallback-ticks", "1..=10000"],
        ),
        case(
            "simulate --supervision off --following-error 0.5",
            2,
            &["--following-error has no effect with --supervision off"],
        ),
        case(
            "demo --plant-payload-kg -1",
            2,
            &["--plant-payload-kg", "[0, 10000]"],
        ),
        case("demo --initial-error 0.1", 2, &["--initial-error"]),
        sim_robot(
            "--period-us 18446744073709551615",
            &["--period-us", "50..=1000000"],
        ),
        sim_robot("--substeps 0", &["--substeps", "1..=1000"]),
        sim_robot("--robot-name a/b", &["--robot-name", "[A-Za-z0-9_-]"]),
        // ---- Unclear errors.
        case(
            "simulate --initial-error -0.02,0,0,0,0,0 --controller tt --json",
            0,
            &[],
        ),
        case(
            "simulate --initial-error -0.02,0,0 --controller tt",
            2,
            &["3 values given", "6 joints"],
        ),
        case(
            "plan --tau-max -120,280,280,120,80,80",
            2,
            &["--tau-max", "joint 0"],
        ),
        case(
            "plan --robot robot.urdf --path path.toml --v-max -1,1,1,1,1,1",
            2,
            &["--v-max", "joint 0"],
        ),
        sim_robot("--q0 -0.1,0,0,0,0,0,0", &["--q0", "7 values"]),
        sim_robot("--initial-error -0.1,0,0", &["--initial-error", "3 values"]),
        case("runner --config", 2, &["--config needs a value"]),
        case(
            "runner --table t.topt --config r.toml --cpu 99999999999999999999",
            2,
            &["--cpu", "0..=1023"],
        ),
        case(
            "runner --table t.topt --config r.toml --stale-cycles -1",
            2,
            &["--stale-cycles"],
        ),
        case(
            "runner --table t.topt --config r.toml --period-us 10",
            2,
            &["--period-us", "50..=1000000"],
        ),
        case(
            "runner --table t.topt --config r.toml --priority 100",
            2,
            &["--priority"],
        ),
        case(
            "runner --table t.topt --config r.toml --gravity 9.8",
            2,
            &["unknown option `--gravity`"],
        ),
        runner(
            "",
            "",
            2,
            &["config key `robot`", "[robot] section is missing"],
        )
        .with("c.toml", "transport = \"iceoryx2\"\n"),
        case("solve --robot nan_mass.urdf", 2, &["link", "mass NaN"]),
        case("solve --robot neg_mass.urdf", 2, &["link", "mass -1"]),
        case("solve --robot model.sdf", 2, &["<sdf>", "not a URDF"]),
        case(
            "solve --robot huge_origin.urdf",
            2,
            &["joint", "origin xyz 1e308"],
        ),
        case(
            "solve --path huge_waypoint.toml",
            2,
            &["spline.waypoints[1][0]", "1e200"],
        ),
        case("solve --path still.toml", 2, &["does not move"]),
        case("plan --tau-scale 1e308", 2, &["--tau-scale", "(0, 1]"]),
        case(
            &format!("simulate --initial-error {nan6}"),
            2,
            &["--initial-error", "joint 0"],
        ),
        case("inspect trailing.topt", 2, &["appended"]),
        case("plan --R 1e308", 2, &["--R", "1e308"]),
        // ---- Issue 15 item 3: the robot's rating, scales, gains.
        case(
            "plan --tau-max 1e308,280,280,120,80,80",
            2,
            &["joint 0", "1e308", "rated 120"],
        ),
        case(
            "plan --robot robot.urdf --path path.toml --v-max 10,1,1,1,1,1",
            2,
            &["--v-max", "rated"],
        ),
        case(
            "plan --tau-max 121,280,280,120,80,80 --allow-above-rated --out above.topt",
            0,
            &[],
        )
        .changes("above.topt"),
        case("plan --tau-scale 1.5", 2, &["--tau-scale", "(0, 1]"]),
        case(
            "plan --robot robot.urdf --path path.toml --vmax-scale 2",
            2,
            &["--vmax-scale", "(0, 1]"],
        ),
        case("plan --kp 1e308", 2, &["--kp", "(0, 1000000]"]),
        case("plan --kd 0", 2, &["--kd"]),
        case("simulate --kp 0", 2, &["--kp"]),
        case("simulate --kp -1", 2, &["--kp"]),
        case("simulate --kd -60", 2, &["--kd"]),
        case("simulate --kd NaN", 2, &["--kd"]),
        case(
            "simulate --observer-gain 0",
            2,
            &["--observer-gain", "(0, 1000]"],
        ),
        case(
            "simulate --observer-gain 1e4",
            2,
            &["--observer-gain", "(0, 1000]"],
        ),
        case("simulate --observer-gain NaN", 2, &["--observer-gain"]),
        case("simulate --observer maybe", 2, &["--observer"]),
        case("demo --kp 1", 2, &["--kp"]),
        // ---- Issue 17 item 3: R from an error radius and a payload.
        case(
            "plan --error-radius 2",
            2,
            &["--error-radius", "[0, 1]", "tracking error"],
        ),
        case("plan --payload-kg -1", 2, &["--payload-kg", "kg"]),
        // The plan's robust sets cannot cover it: infeasible, on its own terms, with the share
        // that could be covered.
        case(
            "plan --error-radius 0.1",
            1,
            &["--error-radius 0.1", "cover less", "%"],
        ),
        // A plan that covers 0.01 rad refuses the thesis's 0.1 rad initial error at the start.
        case(
            "simulate --scenario thesis-ch6 --error-radius 0.01",
            2,
            &["refusing to start", "--error-radius 0.01"],
        ),
        case(
            "simulate --table table.topt --payload-kg 1",
            2,
            &["--payload-kg", "table"],
        ),
        case(
            "simulate --exact --payload-kg 1",
            2,
            &["--exact", "--payload-kg"],
        ),
    ];
    // ---- Every flag by kind: negative, zero, huge, NaN, wrong count.
    for (flag, values) in [
        ("--N", &["-1", "0", "NaN", "1e9"][..]),
        ("--R", &["-1", "NaN", "inf", "1e308"]),
        ("--error-radius", &["-1", "NaN", "inf", "2"]),
        ("--payload-kg", &["-1", "NaN", "inf", "1e308"]),
        ("--kp", &["-1", "0", "NaN", "inf"]),
        ("--kd", &["-1", "0", "NaN", "1e308"]),
        ("--gravity", &["NaN", "inf", "1e308", "-1e6"]),
        ("--tau-scale", &["-1", "0", "NaN", "2"]),
        ("--vmax-scale", &["-1", "0", "NaN", "2"]),
        (
            "--tau-max",
            &["-1,1,1,1,1,1", "0,1,1,1,1,1", "NaN,1,1,1,1,1", "1,1"],
        ),
        (
            "--v-max",
            &[
                "-1,1,1,1,1,1",
                "0,1,1,1,1,1",
                "NaN,1,1,1,1,1",
                "1,1,1,1,1,1,1",
            ],
        ),
    ] {
        for value in values {
            v.push(case(
                &format!("plan --robot robot.urdf --path path.toml {flag} {value}"),
                2,
                &[],
            ));
        }
    }
    for (flag, values) in [
        ("--N", &["-1", "0", "1", "NaN", "99999999999"][..]),
        ("--R", &["-1", "NaN", "inf"]),
        ("--kp", &["0", "NaN"]),
        ("--kd", &["0", "-inf"]),
        ("--gravity", &["NaN", "1e308"]),
        ("--plant-payload-kg", &["-1", "NaN", "1e308"]),
        ("--error-radius", &["-1", "NaN", "1.5"]),
        ("--payload-kg", &["-1", "inf"]),
        ("--os-kx", &["-1", "NaN", "inf"]),
        (
            "--initial-error",
            &["0,0", "NaN,0,0,0,0,0", "1e308,0,0,0,0,0"],
        ),
    ] {
        for value in values {
            v.push(case(
                &format!("simulate --controller tt {flag}={value}"),
                2,
                &[],
            ));
        }
    }
    for (flag, values) in [
        ("--N", &["-1", "0", "1", "NaN", "18446744073709551616"][..]),
        ("--gravity", &["NaN", "inf", "-1e6"]),
    ] {
        for value in values {
            v.push(case(&format!("solve {flag}={value}"), 2, &[]));
        }
    }
    for value in ["-1", "0", "NaN", "1000001"] {
        v.push(case(
            &format!("bench --instances anchors --repeats={value}"),
            2,
            &[],
        ));
    }
    for value in ["NaN", "inf", "1e308"] {
        v.push(case(
            &format!("rnea --robot robot.urdf --samples samples.json --gravity={value}"),
            2,
            &[],
        ));
    }
    for (flag, values) in [
        ("--period-us", &["0", "-1", "18446744073709551615"][..]),
        ("--substeps", &["0", "-1", "1000001"]),
        ("--idle-ms", &["0", "99999999999"]),
        ("--wait-ms", &["0", "99999999999"]),
        ("--drive-timeout-ms", &["0", "99999999999"]),
        ("--priority", &["-1", "100"]),
        ("--drop", &["-0.1", "NaN", "2"]),
        ("--delay", &["-1", "18446744073709551615"]),
        ("--gravity", &["NaN", "1e308"]),
        ("--plant-payload-kg", &["-1", "NaN"]),
        ("--q0", &["0,0", "NaN,0,0,0,0,0", "1e308,0,0,0,0,0"]),
        ("--initial-error", &["0", "inf,0,0,0,0,0"]),
        ("--drop-burst", &["5", "x@1", "-1@5"]),
        ("--drive-fault", &["6@10", "a@b"]),
        ("--robot-name", &["", "a.b", "x".repeat(65).leak()]),
    ] {
        for value in values {
            v.push(sim_robot(&format!("{flag}={value}"), &[]));
        }
    }
    v.push(sim_robot("--transport can", &["--config"]));
    v.push(sim_robot("--transport can --config r.toml", &["[can]"]));
    v.push(sim_robot(
        "--config r.toml",
        &["--config", "--transport can"],
    ));
    v.push(case("demo --force", 2, &["--force", "--keep"]));
    v.push(sim_robot(
        "--table t.topt --gravity 9.8",
        &["--gravity", "--table"],
    ));
    v.push(sim_robot(
        "--table t.topt --robot two_link.urdf",
        &["joints"],
    ));
    for (flag, value) in [
        ("--period-us", "-1"),
        ("--period-us", "0"),
        ("--period-us", "NaN"),
        ("--cpu", "-1"),
        ("--priority", "-1"),
        ("--priority", "1000"),
        ("--hold-ms", "99999999999"),
        ("--hold-ms", "-1"),
        ("--stale-cycles", "0"),
        ("--stale-cycles", "99999999999"),
        ("--max-cycles", "-1"),
        ("--log-level", "loud"),
        ("--transport", "udp"),
        ("--robot", "a/b"),
        ("--controller", "hold:-1"),
        ("--controller", "pid"),
        ("--metrics", "null"),
        ("--metrics", "t.topt"),
    ] {
        v.push(case(
            &format!("runner --table t.topt --config r.toml --max-cycles 1 {flag} {value}"),
            2,
            &[flag],
        ));
    }
    // ---- Every runner.toml key by kind.
    for (top, key) in [
        ("period_us = 0", "period_us"),
        ("period_us = -1", "period_us"),
        ("period_us = 18446744073709551615", "period_us"),
        ("period_us = nan", "period_us"),
        ("cpu = -1", "cpu"),
        ("cpu = 1024", "cpu"),
        ("priority = -1", "priority"),
        ("priority = 100", "priority"),
        ("lock_memory = 1", "lock_memory"),
        ("log_level = \"loud\"", "log_level"),
        ("metrics = \"\"", "metrics"),
        ("max_cycles = -1", "max_cycles"),
        ("trace_cycles = -1", "trace_cycles"),
        ("trace_cycles = 600001", "trace_cycles"),
        ("lockstep = \"yes\"", "lockstep"),
        ("transport = \"udp\"", "transport"),
    ] {
        // `transport` twice is a TOML error naming the key, like every other here.
        v.push(runner(top, "", 2, &[key]));
    }
    for (rest, key) in [
        ("name = \"x\"", "robot.name"),
        ("model_hash = \"ab\"", "robot.model_hash"),
        ("[watchdog]\nstale_cycles = 0", "watchdog.stale_cycles"),
        ("[watchdog]\nstale_cycles = 10001", "watchdog.stale_cycles"),
        ("[watchdog]\nstale_cycles = -1", "watchdog.stale_cycles"),
        (
            "[watchdog]\nstop_stale_cycles = 0",
            "watchdog.stop_stale_cycles",
        ),
        (
            "[watchdog]\nstop_stale_cycles = 4294967296",
            "watchdog.stop_stale_cycles",
        ),
        ("[watchdog]\narm_timeout_ms = 0", "watchdog.arm_timeout_ms"),
        ("[watchdog]\nmax_seq_gap = 1000001", "watchdog.max_seq_gap"),
        ("[watchdog]\nmax_seq_gap = -1", "watchdog.max_seq_gap"),
        ("[watchdog]\nq_min = [nan, 0, 0, 0, 0, 0]", "watchdog.q_min"),
        (
            "[watchdog]\nq_max = [1e308, 0, 0, 0, 0, 0]",
            "watchdog.q_max",
        ),
        ("[watchdog]\nq_min = []", "watchdog.q_min"),
        ("[watchdog]\nq_min = [0.0]", "watchdog.q_min"),
        (
            "[watchdog]\nq_min = [1, 1, 1, 1, 1, 1]\nq_max = [0, 0, 0, 0, 0, 0]",
            "watchdog.q_min",
        ),
        (
            "[watchdog]\nqd_max = [nan, 1, 1, 1, 1, 1]",
            "watchdog.qd_max",
        ),
        ("[watchdog]\nqd_max = [1, 1]", "watchdog.qd_max"),
        (
            "[watchdog]\nvelocity_margin = 0",
            "watchdog.velocity_margin",
        ),
        (
            "[watchdog]\nvelocity_margin = nan",
            "watchdog.velocity_margin",
        ),
        (
            "[watchdog]\nvelocity_margin = -1",
            "watchdog.velocity_margin",
        ),
        (
            "[watchdog]\nfreeze_cycles = 100001",
            "watchdog.freeze_cycles",
        ),
        (
            "[watchdog]\nfreeze_min_speed = 0",
            "watchdog.freeze_min_speed",
        ),
        (
            "[watchdog]\nfreeze_min_speed = inf",
            "watchdog.freeze_min_speed",
        ),
        (
            "[watchdog]\nfreeze_min_speed = nan",
            "watchdog.freeze_min_speed",
        ),
        ("[watchdog]\nbark = 1", "watchdog.bark"),
        ("[stop]\nhold_ms = -1", "stop.hold_ms"),
        ("[stop]\nhold_ms = 600001", "stop.hold_ms"),
        ("[extra]\nx = 1", "extra"),
    ] {
        v.push(runner("", rest, 2, &[key]));
    }
    v.push(
        case("runner --table t.topt --config c.toml", 2, &["can"])
            .with("c.toml", "transport = \"can\"\n[robot]\nname = \"r\"\n"),
    );
    v.push(
        case("runner --table t.topt --config c.toml", 2, &["can"]).with(
            "c.toml",
            "transport = \"can\"\n[robot]\nname = \"r\"\n[can]\nbuses = 3\n",
        ),
    );
    // ---- Usage errors (clap's, exit 2), a subcommand that does not exist.
    v.push(case("solve --bogus", 2, &["--bogus"]));
    v.push(case("frobnicate", 2, &["frobnicate"]));
    v.push(case("plan --scheme bezier", 2, &["bezier"]));
    v.push(case("solve missing.json", 2, &["missing.json"]));
    v.push(case(
        "solve garbage.json",
        2,
        &["garbage.json", "toppra-anchor-instance/1"],
    ));
    v.push(case("solve --robot garbage.json", 2, &["garbage.json"]));
    v.push(case("solve --path garbage.json", 2, &["garbage.json"]));
    v.push(case("inspect garbage.json", 2, &["not a valid table"]));
    v.push(case(
        "rnea --robot robot.urdf --samples garbage.json",
        2,
        &["garbage.json"],
    ));
    v.push(case(
        "rnea --robot robot.urdf --samples short_samples.json",
        2,
        &["samples[0].q"],
    ));
    v.push(case(
        "simulate --table t.topt --N 50",
        2,
        &["--N", "--table"],
    ));
    v.push(case("simulate --table t.topt --exact", 2, &["--exact"]));
    v.push(case(
        "simulate --table t.topt --robot two_link.urdf",
        2,
        &["joints"],
    ));
    v.push(case(
        "simulate --plot x.pdf --controller tt",
        2,
        &[".svg or .png"],
    ));
    v.push(case("inspect t.topt --robot two_link.urdf", 2, &["hash"]));
    v.push(case(
        "solve --robot robot.urdf --path two_link_path.toml",
        2,
        &["joints"],
    ));
    v.push(case(
        "plan --robot robot.urdf --path two_link_path.toml",
        2,
        &["joints"],
    ));
    v.push(case("bench --instances missing_dir", 2, &["missing_dir"]));
    v.push(case(
        "bench --instances empty_dir",
        2,
        &["no instance files"],
    ));
    v.push(case(
        "bench --instances huge_anchors",
        2,
        &["N = 18446744073709551615"],
    ));
    // ---- Runs that fail on their own terms: exit 1, and nothing written.
    v.push(case(
        "plan --tau-max 1,1,1,1,1,1 --out x.topt",
        1,
        &["infeasible"],
    ));
    v.push(case(
        "plan --R 200 --out t.topt",
        1,
        &["infeasible", "lower --R"],
    ));
    v
}

/// Writes the fixtures of every case into `dir`.
fn fixtures(dir: &Path, table: &[u8], extra: &[(&'static str, String)]) {
    let urdf = dir.join("robot.urdf");
    let w = |name: &str, contents: &[u8]| fs::write(dir.join(name), contents).unwrap();
    w("robot.urdf", DENSO.as_bytes());
    w("path.toml", THESIS_PATH.as_bytes());
    w("t.topt", table);
    w(
        "two_link.urdf",
        include_bytes!("../../rt-runner/tests/data/two_link.urdf"),
    );
    w(
        "two_link_path.toml",
        include_bytes!("../../rt-runner/tests/data/two_link_path.toml"),
    );
    w("dof2_denso.topt", &two_joint_table_with_denso_hash());
    let mut trailing = table.to_vec();
    trailing.extend_from_slice(b"junk");
    w("trailing.topt", &trailing);
    fs::File::create(dir.join("sparse.topt"))
        .unwrap()
        .set_len(2 << 30)
        .unwrap();
    w(
        "r.toml",
        runner_toml("", "")
            .replace("{urdf}", &urdf.display().to_string())
            .as_bytes(),
    );
    w("inst.json", instance("10", "[0.0, 1.0]", "").as_bytes());
    w(
        "huge_n.json",
        instance("18446744073709551615", "[0.0, 1.0]", "").as_bytes(),
    );
    w(
        "n40.json",
        instance("1099511627776", "[0.0, 1.0]", "").as_bytes(),
    );
    w("short_bp.json", instance("10", "[0.0, 0.5]", "").as_bytes());
    w("neg_mass.json", torq_instance("[-1.0]").as_bytes());
    w("zero_mass.json", torq_instance("[0.0]").as_bytes());
    w("garbage.json", b"{\"this\": [is not");
    w(
        "samples.json",
        br#"{"samples": [{"q": [0,0,0,0,0,0], "qd": [0,0,0,0,0,0], "qdd": [0,0,0,0,0,0]}]}"#,
    );
    w(
        "short_samples.json",
        br#"{"samples": [{"q": [0], "qd": [0], "qdd": [0]}]}"#,
    );
    w("deep.urdf", nested_urdf(20_000).as_bytes());
    w(
        "model.sdf",
        b"<?xml version=\"1.0\"?><sdf version=\"1.6\"><model name=\"m\"/></sdf>",
    );
    let mass = "<mass value=\"";
    w(
        "nan_mass.urdf",
        denso_with(mass, "<mass value=\"NaN\" x=\"").as_bytes(),
    );
    w(
        "neg_mass.urdf",
        denso_with(mass, "<mass value=\"-1\" x=\"").as_bytes(),
    );
    w(
        "dup_link.urdf",
        denso_with("<link name=\"J2\"", "<link name=\"J1\"").as_bytes(),
    );
    w(
        "dup_joint.urdf",
        denso_with("<joint name=\"j2\"", "<joint name=\"j1\"").as_bytes(),
    );
    w(
        "triangle.urdf",
        denso_with("ixx=\"", "ixx=\"100\" x=\"").as_bytes(),
    );
    w(
        "neg_inertia.urdf",
        denso_with("ixx=\"", "ixx=\"-1\" x=\"").as_bytes(),
    );
    let joint_origin = DENSO.find("<joint").unwrap();
    let at = joint_origin + DENSO[joint_origin..].find("<origin xyz=\"").unwrap();
    let start = at + "<origin xyz=\"".len();
    let end = start + DENSO[start..].find('"').unwrap();
    let huge = format!("{}1e308 0 0{}", &DENSO[..start], &DENSO[end..]);
    w("huge_origin.urdf", huge.as_bytes());
    w(
        "huge_waypoint.toml",
        path_toml(
            "[[0, 0, 0, 0, 0, 0], [1e200, 0, 0, 0, 0, 0], [0, 0, 0, 0, 0, 0]]",
            "",
        )
        .as_bytes(),
    );
    w(
        "still.toml",
        path_toml(
            "[[0, 0, 0, 0, 0, 0], [0, 0, 0, 0, 0, 0], [0, 0, 0, 0, 0, 0]]",
            "knots = [0, 0.5, 1]\n",
        )
        .as_bytes(),
    );
    w("old.topt", b"old table");
    std::os::unix::fs::symlink("old.topt", dir.join("table-link.topt")).unwrap();
    std::os::unix::fs::symlink("path.toml", dir.join("link.toml")).unwrap();
    std::os::unix::fs::symlink("nowhere.topt", dir.join("dangling.topt")).unwrap();
    // A device node of the case's own (/dev/null's numbers), or a link to /dev/null.
    let null = dir.join("null");
    let made = Command::new("mknod")
        .arg(&null)
        .args(["c", "1", "3"])
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success());
    if !made {
        std::os::unix::fs::symlink("/dev/null", &null).unwrap();
    }
    let ok = Command::new("mkfifo")
        .arg(dir.join("fifo"))
        .arg(dir.join("fifo.svg"))
        .arg(dir.join("fifo.csv"))
        .status()
        .unwrap()
        .success();
    assert!(ok, "mkfifo");
    for sub in [
        "keep",
        "plots",
        "anchors",
        "fifo_anchors",
        "empty_dir",
        "huge_anchors",
    ] {
        fs::create_dir(dir.join(sub)).unwrap();
    }
    w("keep/table.topt", b"a table the user keeps");
    w("plots/demo.svg", b"<svg/>");
    w(
        "anchors/inst.json",
        instance("10", "[0.0, 1.0]", "").as_bytes(),
    );
    w(
        "huge_anchors/huge.json",
        instance("18446744073709551615", "[0.0, 1.0]", "").as_bytes(),
    );
    Command::new("mkfifo")
        .arg(dir.join("fifo_anchors/a.json"))
        .status()
        .unwrap();
    for (name, contents) in extra {
        w(
            name,
            contents
                .replace("{urdf}", &urdf.display().to_string())
                .as_bytes(),
        );
    }
}

/// Every entry under `dir`: its type and, for regular files, a digest of its bytes (read only
/// up to 1 MiB: the sparse table is only checked for its length).
fn snapshot(dir: &Path) -> BTreeMap<PathBuf, String> {
    let mut out = BTreeMap::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            let m = fs::symlink_metadata(&p).unwrap();
            let t = m.file_type();
            let what = if t.is_symlink() {
                format!("link {}", fs::read_link(&p).unwrap().display())
            } else if t.is_dir() {
                stack.push(p.clone());
                "dir".to_string()
            } else if t.is_fifo() {
                "fifo".to_string()
            } else if t.is_char_device() {
                "character device".to_string()
            } else if m.len() > 1 << 20 {
                format!("big {}", m.len())
            } else {
                format!("file {:?}", fs::read(&p).unwrap())
            };
            out.insert(p.strip_prefix(dir).unwrap().to_path_buf(), what);
        }
    }
    out
}

/// The binary under test: this build's `toptrack`, or `TOPTRACK_BAD_INPUT_EXE`.
fn exe() -> PathBuf {
    std::env::var_os("TOPTRACK_BAD_INPUT_EXE").map_or_else(
        || PathBuf::from(env!("CARGO_BIN_EXE_toptrack")),
        PathBuf::from,
    )
}

/// Runs one case; `Err` says what went wrong.
fn run_case(i: usize, c: &Case, table: &[u8], root: &Path) -> Result<Duration, String> {
    let dir = root.join(format!("case{i}"));
    fs::create_dir_all(&dir).unwrap();
    fixtures(&dir, table, &c.files);
    let before = snapshot(&dir);
    let args: Vec<String> = c
        .args
        .replace("{dir}", &dir.display().to_string())
        .split(' ')
        .map(str::to_string)
        .collect();
    let t0 = Instant::now();
    let mut child = Command::new(exe())
        .args(&args)
        .current_dir(&dir)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        if t0.elapsed() > CASE_TIMEOUT {
            let _ = child.kill();
            let _ = child.wait();
            return Err(format!("ran past {CASE_TIMEOUT:?}"));
        }
        std::thread::sleep(Duration::from_millis(5));
    };
    let elapsed = t0.elapsed();
    let mut stderr = String::new();
    std::io::Read::read_to_string(&mut child.stderr.take().unwrap(), &mut stderr).unwrap();
    let mut problems = Vec::new();
    match (status.code(), status.signal()) {
        (_, Some(sig)) => problems.push(format!("killed by signal {sig}")),
        (Some(code), _) if code != c.code => {
            problems.push(format!("exit {code}, expected {}", c.code));
        }
        _ => {}
    }
    for w in &c.words {
        if !stderr.contains(w) {
            problems.push(format!("stderr lacks {w:?}"));
        }
    }
    let mut after = snapshot(&dir);
    let mut before = before;
    for name in &c.may_change {
        before.remove(Path::new(name));
        after.remove(Path::new(name));
    }
    // Files a succeeding control case creates.
    after.retain(|p, _| before.contains_key(p) || c.code != 0);
    if before != after {
        let changed: Vec<String> = before
            .keys()
            .chain(after.keys())
            .filter(|k| before.get(*k) != after.get(*k))
            .map(|k| k.display().to_string())
            .collect();
        problems.push(format!("files changed: {changed:?}"));
    }
    if !fs::metadata("/dev/null")
        .unwrap()
        .file_type()
        .is_char_device()
    {
        problems.push("/dev/null is no longer a character device".to_string());
    }
    let _ = fs::remove_dir_all(&dir);
    if problems.is_empty() {
        Ok(elapsed)
    } else {
        Err(format!("{}\nstderr: {stderr}", problems.join("; ")))
    }
}

#[test]
fn every_bad_input_is_refused_cleanly() {
    let root = temp_dir("bad-input");
    // The fixture table: the thesis scenario, planned once.
    let table_path = root.join("base.topt");
    let ok = Command::new(env!("CARGO_BIN_EXE_toptrack"))
        .args(["plan", "--out"])
        .arg(&table_path)
        .stdout(Stdio::null())
        .status()
        .unwrap()
        .success();
    assert!(ok, "planning the fixture table");
    let table = fs::read(&table_path).unwrap();
    let cases = cases();
    let next = Mutex::new(0usize);
    let failures = Mutex::new(Vec::new());
    let slowest = Mutex::new((Duration::ZERO, String::new()));
    let t0 = Instant::now();
    std::thread::scope(|s| {
        for _ in 0..THREADS {
            s.spawn(|| {
                loop {
                    let i = {
                        let mut n = next.lock().unwrap();
                        let i = *n;
                        *n += 1;
                        i
                    };
                    let Some(c) = cases.get(i) else { break };
                    match run_case(i, c, &table, &root) {
                        Ok(d) => {
                            let mut s = slowest.lock().unwrap();
                            if d > s.0 {
                                *s = (d, c.args.clone());
                            }
                        }
                        Err(e) => failures
                            .lock()
                            .unwrap()
                            .push(format!("`toptrack {}`: {e}", c.args)),
                    }
                }
            });
        }
    });
    let _ = fs::remove_dir_all(&root);
    let failures = failures.into_inner().unwrap();
    let (d, slow) = slowest.into_inner().unwrap();
    eprintln!(
        "{} cases in {:.1} s; slowest {:.2} s: {slow}",
        cases.len(),
        t0.elapsed().as_secs_f64(),
        d.as_secs_f64()
    );
    assert!(
        failures.is_empty(),
        "{} of {} cases failed:\n{}",
        failures.len(),
        cases.len(),
        failures.join("\n\n")
    );
    // The fixture files exist where the suite expects them.
    assert!(host().join("models/denso_vs060.urdf").is_file());
}
