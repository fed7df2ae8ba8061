//! The runner's command line, `toptrack-rt --table <t.topt> --config <runner.toml> [overrides]`,
//! as a library function ([`main`]) so that the `toptrack-rt` binary and the host tools
//! (`toptrack runner …`, spawned by `toptrack demo`) run the very same code.

use std::path::PathBuf;

use anyhow::{Context, Result, bail, ensure};
use toptrack_core::table::TableView;

use crate::app::{self, RunReport};
use crate::config::{Config, Transport};
use crate::controller::PdHold;
use crate::files;
use crate::law::{LawInputs, SetKind, TableLaw};
use crate::motion::{HoldLaw, Motion};
use crate::service::MAX_TABLE_BYTES;
use toptrack_core::path::Path as _;

const USAGE: &str = "\
toptrack-rt — the 1 kHz TOPT runner for a robot controller PC

USAGE:
    toptrack-rt --table <t.topt> --config <runner.toml> [OPTIONS]
    toptrack-rt --serve --table <first.topt> --config <runner.toml> [OPTIONS]
        the motion service: the table's motion, then every motion a client submits
        (`toptrack motion send`, iceoryx2 toptrack/<robot>/motion), back to back, each
        from the hold of the one before, until SIGINT/SIGTERM or a fault; exit code: the
        last motion's

OPTIONS (override the config file):
    --transport <iceoryx2|can>   --robot <name>        --period-us <µs>
    --cpu <n>                    --priority <0..99>    (0: no SCHED_FIFO)
    --no-mlock                   --log-level <level>   --metrics <file.json>
    --max-cycles <n>             --hold-ms <ms>        --stale-cycles <n>
    --urdf <robot.urdf>          (robot.urdf; gravity comes from the table)
    --controller topt            the TOPT law (default): robust controllable sets of the table,
                                 computed torque with the URDF's dynamics (robot.urdf, required;
                                 its model hash must equal the table's)
    --controller hold[:<cycles>] test law: PD hold of the first measured position, 'Finished'
                                 after <cycles> (no URDF needed)

EXIT CODES:
    0  path finished (held, then safe state)
    1  stopped by SIGINT/SIGTERM or --max-cycles (path-preserving stop, held)
    2  bad usage, config, URDF or table, or the arm too far from the path's start to arm
       (watchdog.start_tolerance_rad; nothing was commanded)
    3  stopped by a safety trigger (stale/invalid state, sequence, drive fault, lost bus,
       following error, fallback run, the robot's NO_COMMAND; held)
    4  fault: the stop was impossible (no state, the stop lost the path, the robot's brakes set
       while tracking) or the law failed; safe state commanded";

/// Which law drives the robot.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Law {
    /// [`TableLaw`].
    Topt,
    /// [`PdHold`] reporting `Finished` after this many steps.
    Hold(u64),
}

struct Args {
    table: PathBuf,
    config: PathBuf,
    overrides: Vec<(String, String)>,
    /// `--serve`: the table is the first motion of a motion service.
    serve: bool,
}

fn parse_args(mut it: impl Iterator<Item = String>) -> Result<Option<Args>> {
    let (mut table, mut config, mut overrides, mut serve) = (None, None, Vec::new(), false);
    while let Some(a) = it.next() {
        match a.as_str() {
            "-h" | "--help" => return Ok(None),
            "--serve" => serve = true,
            "--no-mlock" => overrides.push((a, String::new())),
            _ if a.starts_with("--") => {
                let v = it.next().with_context(|| format!("{a} needs a value"))?;
                match a.as_str() {
                    "--table" => table = Some(PathBuf::from(v)),
                    "--config" => config = Some(PathBuf::from(v)),
                    _ => overrides.push((a, v)),
                }
            }
            _ => bail!("unexpected argument `{a}`"),
        }
    }
    let table = table.context("--table is required")?;
    let config = config.context("--config is required")?;
    Ok(Some(Args {
        table,
        config,
        overrides,
        serve,
    }))
}

/// The command-line flags that override a config key: a range error of the key names the flag.
const FLAG_KEYS: [(&str, &str); 8] = [
    ("--robot", "robot.name"),
    ("--period-us", "period_us"),
    ("--cpu", "cpu"),
    ("--priority", "priority"),
    ("--log-level", "log_level"),
    ("--metrics", "metrics"),
    ("--hold-ms", "stop.hold_ms"),
    ("--stale-cycles", "watchdog.stale_cycles"),
];

fn apply(cfg: &mut Config, overrides: &[(String, String)]) -> Result<Law> {
    let mut law = Law::Topt;
    for (k, v) in overrides {
        // Every number flag: an integer of its type, else an error naming the flag and range.
        fn num<T: std::str::FromStr + core::fmt::Display>(
            k: &str,
            v: &str,
            min: T,
            max: T,
        ) -> Result<T> {
            v.parse::<T>()
                .map_err(|_| anyhow::anyhow!("{k}: `{v}` is not an integer in {min}..={max}"))
        }
        match k.as_str() {
            "--transport" => {
                cfg.transport = match v.as_str() {
                    "iceoryx2" => Transport::Iceoryx2,
                    "can" => Transport::Can,
                    _ => bail!("--transport: `{v}` is not iceoryx2|can"),
                }
            }
            "--robot" => cfg.robot.name.clone_from(v),
            "--period-us" => {
                let r = crate::config::PERIOD_US;
                cfg.period_us = num(k, v, *r.start(), *r.end())?;
            }
            "--cpu" => cfg.cpu = Some(num(k, v, 0, crate::config::MAX_CPU)?),
            "--priority" => cfg.priority = num(k, v, 0, 99)?,
            "--no-mlock" => cfg.lock_memory = false,
            "--log-level" => cfg.log_level.clone_from(v),
            "--metrics" => cfg.metrics = Some(PathBuf::from(v)),
            "--max-cycles" => cfg.max_cycles = num(k, v, 0, u64::MAX)?,
            "--hold-ms" => cfg.stop.hold_ms = num(k, v, 0, crate::config::MAX_HOLD_MS)?,
            "--stale-cycles" => cfg.watchdog.stale_cycles = num(k, v, 1, 10_000)?,
            "--urdf" => cfg.robot.urdf = Some(PathBuf::from(v)),
            "--controller" => {
                law = match v.split_once(':') {
                    None if v == "topt" => Law::Topt,
                    None if v == "hold" => Law::Hold(u64::MAX),
                    Some(("hold", n)) => Law::Hold(n.parse().map_err(|_| {
                        anyhow::anyhow!(
                            "--controller: bad cycle count `{n}` (an integer in 0..={})",
                            u64::MAX
                        )
                    })?),
                    _ => bail!("--controller: `{v}` is not topt | hold[:<cycles>]"),
                }
            }
            _ => bail!("unknown option `{k}`"),
        }
    }
    cfg.validate().map_err(|e| {
        match FLAG_KEYS
            .iter()
            .find(|(flag, key)| *key == e.key && overrides.iter().any(|(k, _)| k == flag))
        {
            Some((flag, _)) => anyhow::anyhow!("{flag}: {}", e.message),
            None => anyhow::Error::msg(e),
        }
    })?;
    if let Some(cpu) = cfg.cpu {
        let n = crate::rt::configured_cpus();
        ensure!(
            cpu < n,
            "config key `cpu` (or --cpu): CPU {cpu} does not exist, this machine has {n} CPUs \
             (0..={})",
            n.saturating_sub(1)
        );
    }
    Ok(law)
}

/// The TOPT law for a `DOF`-joint table: robot from the URDF (model hash checked), law inputs,
/// then the loop.
fn run_topt<const DOF: usize>(cfg: &Config, table: &TableView<'_>) -> Result<RunReport> {
    let robot = app::load_robot::<DOF>(cfg, table)?;
    // The watchdog's default position window: the URDF's joint limits of the table's robot.
    let limits = robot.limits();
    let window = core::array::from_fn(|j| [limits[j].lower, limits[j].upper]);
    let inputs = LawInputs::new(table, robot)?;
    let covered = table.coverage().map(|c| c.error_radius_rad);
    let supervision = cfg.watchdog.supervision::<DOF>(covered);
    log::info!(
        "supervision: following error ≤ {} rad (norm), start tolerance {} rad, {} fallback \
         cycles{}",
        supervision.norm_window_rad,
        supervision.start_tolerance_rad,
        supervision.max_fallback_ticks,
        match covered {
            Some(e) if e > 0.0 => format!(
                "; the table's robust sets cover ‖e‖ ≤ {e} rad (the default of the keys \
                 runner.toml leaves out)"
            ),
            _ => String::new(),
        }
    );
    let law = TableLaw::new(
        &inputs,
        cfg.period_us as f64 * 1e-6,
        cfg.law.observer_gain(),
    )?
    .with_supervision(supervision)?;
    let sets = match inputs.set_kind() {
        SetKind::Robust => "robust",
        SetKind::Nominal => "nominal",
    };
    log::info!(
        "TOPT law: {} gridpoints, {sets} controllable sets, robot model {}",
        table.grid().len(),
        app::hex(table.model_hash())
    );
    Ok(app::run::<DOF, _, _>(
        cfg,
        table,
        Some(window),
        move || law,
    )?)
}

fn run_hold<const DOF: usize>(
    cfg: &Config,
    table: &TableView<'_>,
    finish: u64,
) -> Result<RunReport> {
    log::warn!("--controller hold: PD hold of the first measured position, not the TOPT law");
    Ok(app::run::<DOF, _, _>(cfg, table, None, move || {
        PdHold::<DOF>::new(50.0, 10.0, finish)
    })?)
}

macro_rules! dispatch {
    ($law:expr, $dof:expr, $cfg:expr, $table:expr, [$($n:literal),*]) => {
        match ($law, $dof) {
            $((Law::Topt, $n) => run_topt::<$n>($cfg, $table),)*
            $((Law::Hold(finish), $n) => run_hold::<$n>($cfg, $table, finish),)*
            (_, d) => unreachable!("dof {d} was checked"),
        }
    };
}

macro_rules! serve_dispatch {
    ($dof:expr, $cfg:expr, $table:expr, $bytes:expr, [$($n:literal),*]) => {
        match $dof {
            $($n => run_serve::<$n>($cfg, $table, $bytes),)*
            d => unreachable!("dof {d} was checked"),
        }
    };
}

/// `--serve`: the table's motion, then every motion a client submits
/// ([`crate::service`]), back to back, until a signal or a fault.
fn run_serve<const DOF: usize>(cfg: &Config, table: &TableView<'_>, bytes: &[u8]) -> Result<u8> {
    let robot = app::load_robot::<DOF>(cfg, table)?;
    let limits = robot.limits();
    let window = core::array::from_fn(|j| [limits[j].lower, limits[j].upper]);
    let mut params = app::params::<DOF>(cfg, table, Some(window))?;
    // Any motion's speeds up to the robot's rated ones, not only the first table's.
    if cfg.watchdog.qd_max.is_none() {
        for (qd, l) in params.qd_max.iter_mut().zip(&limits) {
            if l.velocity.is_finite() && l.velocity > 0.0 {
                *qd = qd.max(l.velocity * cfg.watchdog.velocity_margin);
            }
        }
    }
    let make = |id: u64, bytes: &[u8]| -> Result<Motion<DOF>, String> {
        ensure_motion(bytes.len() <= MAX_TABLE_BYTES, || {
            format!(
                "the table has {} bytes, at most {MAX_TABLE_BYTES}",
                bytes.len()
            )
        })?;
        let t = TableView::parse(bytes).map_err(|e| format!("the table does not parse: {e}"))?;
        ensure_motion(t.dof() == DOF, || {
            format!("the table has {} joints, the runner's robot {DOF}", t.dof())
        })?;
        let robot = app::load_robot::<DOF>(cfg, &t).map_err(|e| e.to_string())?;
        let covered = t.coverage().map(|c| c.error_radius_rad);
        let supervision = cfg.watchdog.supervision::<DOF>(covered);
        Motion::new(id, bytes.to_vec(), robot, supervision).map_err(|e| e.to_string())
    };
    let first = make(0, bytes).map_err(anyhow::Error::msg)?;
    let inputs = LawInputs::new(table, robot.clone())?;
    let (s0, _) = inputs.path().s_range();
    let gains = |v: toptrack_core::table::F64s<'_>| v.to_array::<DOF>().unwrap_or([0.0; DOF]);
    let hold = HoldLaw::new(
        robot,
        (gains(table.kp()), gains(table.kd())),
        inputs.path().eval(s0).q,
        s0,
        cfg.watchdog.supervision::<DOF>(None),
    );
    let report = app::serve_motions(cfg, params, first, hold, make)?;
    eprintln!(
        "motion service ended: {} finished, {} stopped, {} refused; final state {}, {} cycles\n{}",
        report.finished,
        report.stopped,
        report.refused,
        report.final_state,
        report.cycles,
        report.metrics
    );
    Ok(report.exit_code)
}

fn ensure_motion(ok: bool, why: impl FnOnce() -> String) -> Result<(), String> {
    if ok { Ok(()) } else { Err(why()) }
}

fn run(args: impl Iterator<Item = String>) -> Result<u8> {
    let Some(args) = parse_args(args)? else {
        println!("{USAGE}");
        return Ok(0);
    };
    let mut cfg = Config::load(&args.config).map_err(anyhow::Error::msg)?;
    let law = apply(&mut cfg, &args.overrides)?;
    if cfg.transport == Transport::Can {
        let table = cfg.can.clone().unwrap_or_default();
        crate::bus::can::CanConfig::from_toml_value(toml::Value::Table(table))
            .map_err(|e| anyhow::anyhow!("config {}: [can]: {e}", args.config.display()))?;
    }
    // The metrics file may not be one of the inputs (checked before anything runs).
    let mut inputs = vec![args.table.as_path(), args.config.as_path()];
    if let Some(u) = &cfg.robot.urdf {
        inputs.push(u.as_path());
    }
    if let Some(p) = &cfg.metrics {
        files::check_output(p, &app::metrics_rules(&inputs))?;
    }
    let bytes = files::read_bounded(&args.table, files::InputKind::Table)?;
    let drain = app::start_logging(&cfg)?;
    let urdf = match law {
        Law::Topt => app::UrdfUse::Loaded,
        Law::Hold(_) => app::UrdfUse::Ignored,
    };
    let table = app::check_table(&cfg, &bytes, urdf)?;
    if args.serve {
        ensure!(
            law == Law::Topt,
            "--serve runs the TOPT law: drop --controller hold"
        );
        let code = serve_dispatch!(table.dof(), &cfg, &table, &bytes, [1, 2, 3, 4, 5, 6, 7, 8]);
        drain.finish();
        return code;
    }
    let report = dispatch!(law, table.dof(), &cfg, &table, [1, 2, 3, 4, 5, 6, 7, 8]);
    drain.finish();
    let report = report?;
    eprintln!(
        "final state {} ({}), {} cycles, {} clamped ticks, SCHED_FIFO {}, mlockall {}\n{}",
        report.final_state,
        report.trigger.as_deref().unwrap_or("-"),
        report.cycles,
        report.clamped_ticks,
        report.sched_fifo,
        report.mlocked,
        report.metrics
    );
    // The exit code says what happened to the robot; an unwritable metrics file must not
    // replace it.
    if let Some(p) = &cfg.metrics
        && let Err(err) = app::write_report(p, &report, &inputs)
    {
        eprintln!("toptrack-rt: {err}");
    }
    Ok(report.exit_code)
}

/// The whole runner CLI: `args` are the arguments after the program name (`--table …
/// --config …`); returns the process exit code (see `USAGE`: 0 finished, 1 signal/cycle limit,
/// 2 bad input, 3 safety stop, 4 fault). Errors before the loop are printed to stderr (exit 2),
/// the error first, then where to find the usage.
pub fn main(args: impl Iterator<Item = String>) -> u8 {
    match run(args) {
        Ok(code) => code,
        Err(err) => {
            eprintln!(
                "toptrack-rt: error: {err:#}\n(exit code 2: bad input, nothing was commanded; \
                 `toptrack-rt --help` lists the options)"
            );
            2
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn opt(k: &str, v: &str) -> (String, String) {
        (k.to_string(), v.to_string())
    }

    #[test]
    fn the_controller_flag_selects_the_law() {
        let mut cfg =
            Config::from_toml("transport = \"iceoryx2\"\n[robot]\nname = \"r\"\n").unwrap();
        assert_eq!(apply(&mut cfg, &[]).unwrap(), Law::Topt);
        assert_eq!(
            apply(&mut cfg, &[opt("--controller", "hold:5")]).unwrap(),
            Law::Hold(5)
        );
        assert_eq!(
            apply(
                &mut cfg,
                &[opt("--controller", "hold"), opt("--controller", "topt")]
            )
            .unwrap(),
            Law::Topt
        );
        let e = apply(&mut cfg, &[opt("--controller", "pid")]).unwrap_err();
        assert!(e.to_string().contains("topt | hold"), "{e}");
        apply(&mut cfg, &[opt("--urdf", "a.urdf")]).unwrap();
        assert_eq!(
            cfg.robot.urdf.as_deref(),
            Some(std::path::Path::new("a.urdf"))
        );
        let e = apply(&mut cfg, &[opt("--gravity", "9.8")]).unwrap_err();
        assert!(e.to_string().contains("unknown option `--gravity`"), "{e}");
    }

    #[test]
    fn usage_errors_exit_2_and_help_exits_0() {
        let args = |v: &[&str]| {
            v.iter()
                .map(|s| (*s).to_string())
                .collect::<Vec<_>>()
                .into_iter()
        };
        assert_eq!(main(args(&["--help"])), 0);
        assert_eq!(main(args(&["--table"])), 2);
        assert_eq!(main(args(&["--table", "t.topt"])), 2);
        assert_eq!(main(args(&["stray"])), 2);
    }
}
