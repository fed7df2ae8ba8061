//! `toptrack-rt --table <t.topt> --config <runner.toml> [overrides]`: thin CLI over
//! [`toptrack_rt::app`].
#![deny(unsafe_code)]

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result, bail};
use toptrack_rt::app;
use toptrack_rt::config::{Config, Transport};
use toptrack_rt::controller::PdHold;

const USAGE: &str = "\
toptrack-rt — the 1 kHz TOPT runner for a robot controller PC

USAGE:
    toptrack-rt --table <t.topt> --config <runner.toml> [OPTIONS]

OPTIONS (override the config file):
    --transport <iceoryx2|can>   --robot <name>        --period-us <µs>
    --cpu <n>                    --priority <0..99>    (0: no SCHED_FIFO)
    --no-mlock                   --log-level <level>   --metrics <file.json>
    --max-cycles <n>             --hold-ms <ms>        --stale-cycles <n>
    --controller hold[:<cycles>] (placeholder law until core::tracking lands: PD hold of the
                                  first measured position; 'Finished' after <cycles>)

EXIT CODES: 0 path finished · 1 stopped by signal/cycle limit · 2 bad usage/config/table ·
            3 stopped by a safety trigger (held) · 4 fault (safe state)";

struct Args {
    table: PathBuf,
    config: PathBuf,
    overrides: Vec<(String, String)>,
}

fn parse_args() -> Result<Option<Args>> {
    let mut it = std::env::args().skip(1);
    let (mut table, mut config, mut overrides) = (None, None, Vec::new());
    while let Some(a) = it.next() {
        match a.as_str() {
            "-h" | "--help" => return Ok(None),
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
    }))
}

fn apply(cfg: &mut Config, overrides: &[(String, String)]) -> Result<u64> {
    let mut hold_finish = u64::MAX;
    for (k, v) in overrides {
        let num = || {
            v.parse::<u64>()
                .with_context(|| format!("{k}: `{v}` is not a number"))
        };
        match k.as_str() {
            "--transport" => {
                cfg.transport = match v.as_str() {
                    "iceoryx2" => Transport::Iceoryx2,
                    "can" => Transport::Can,
                    _ => bail!("--transport: `{v}` is not iceoryx2|can"),
                }
            }
            "--robot" => cfg.robot.name.clone_from(v),
            "--period-us" => cfg.period_us = num()?,
            "--cpu" => cfg.cpu = Some(usize::try_from(num()?)?),
            "--priority" => cfg.priority = i32::try_from(num()?)?,
            "--no-mlock" => cfg.lock_memory = false,
            "--log-level" => cfg.log_level.clone_from(v),
            "--metrics" => cfg.metrics = Some(PathBuf::from(v)),
            "--max-cycles" => cfg.max_cycles = num()?,
            "--hold-ms" => cfg.stop.hold_ms = num()?,
            "--stale-cycles" => cfg.watchdog.stale_cycles = u32::try_from(num()?)?,
            "--controller" => match v.split_once(':') {
                None if v == "hold" => {}
                Some(("hold", n)) => {
                    hold_finish = n
                        .parse()
                        .with_context(|| format!("--controller: bad cycle count `{n}`"))?
                }
                _ => bail!("--controller: `{v}` is not hold[:<cycles>]"),
            },
            _ => bail!("unknown option `{k}`\n\n{USAGE}"),
        }
    }
    cfg.validate().map_err(anyhow::Error::msg)?;
    Ok(hold_finish)
}

macro_rules! dispatch {
    ($dof:expr, $cfg:expr, $table:expr, $finish:expr, [$($n:literal),*]) => {
        match $dof {
            $($n => app::run::<$n, _, _>($cfg, $table, move || PdHold::<$n>::new(50.0, 10.0, $finish)),)*
            d => unreachable!("dof {d} was checked"),
        }
    };
}

fn real_main() -> Result<u8> {
    let Some(args) = parse_args().context(USAGE)? else {
        println!("{USAGE}");
        return Ok(0);
    };
    let mut cfg = Config::load(&args.config).map_err(anyhow::Error::msg)?;
    let finish = apply(&mut cfg, &args.overrides)?;
    let drain = app::start_logging(&cfg)?;
    let bytes = std::fs::read(&args.table)
        .with_context(|| format!("cannot read table {}", args.table.display()))?;
    let table = app::check_table(&cfg, &bytes)?;
    log::warn!("no TOPT law linked yet (core::tracking): using the PD-hold placeholder controller");
    let report = dispatch!(table.dof(), &cfg, &table, finish, [1, 2, 3, 4, 5, 6, 7, 8]);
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
    if let Some(p) = &cfg.metrics {
        app::write_report(p, &report)?;
    }
    Ok(report.exit_code)
}

fn main() -> ExitCode {
    match real_main() {
        Ok(code) => ExitCode::from(code),
        Err(err) => {
            eprintln!("toptrack-rt: {err:#}");
            ExitCode::from(2)
        }
    }
}
