//! `toptrack-hil-guest`: the HIL suite on a kernel with vcan — inside the qemu guest (started by
//! its `/init`) or natively where `ip link add … type vcan` works. For every protocol and
//! scenario it captures the buses with `candump -L`, runs the emulated drives with a lockstep
//! plant, runs the real `toptrack-rt` over SocketCAN, injects the fault, checks runner, drives
//! and capture, and prints one `HIL-RESULT {json}` line per scenario, then `HIL PASS` or
//! `HIL FAIL`.
//!
//! ```text
//! toptrack-hil-guest --runner <toptrack-rt> --table <t.topt> --buses <classic>,<fd>
//!                    --unaffected-rel <x> [--work <dir>] [--only <scenario>[,…]]
//!                    [--protocols cia402,mit]
//!                    [--topt-table <thesis.topt> --topt-urdf <vs060.urdf> --topt-initial-error <e,…>
//!                     --topt-substeps <n> --topt-simulated-max-error <rad> --topt-rel <x>]
//! ```

mod drives;
mod malformed;
mod rig;
mod scenario;
mod topt;
mod wire;

use std::path::PathBuf;
use std::process::ExitCode;

use rig::{Protocol, Rig};

struct Args {
    runner: PathBuf,
    table: PathBuf,
    buses: (String, String),
    work: PathBuf,
    only: Option<Vec<String>>,
    protocols: Vec<Protocol>,
    unaffected_rel: f64,
    /// `--topt-*` options (scenario 1), as given.
    topt: Vec<(String, String)>,
}

fn parse_args() -> Result<Args, String> {
    let mut it = std::env::args().skip(1);
    let (mut runner, mut table, mut buses) = (None, None, None);
    let mut work = PathBuf::from("/tmp/hil");
    let mut only = None;
    let mut protocols = vec![Protocol::Cia402, Protocol::Mit];
    let mut unaffected_rel = None;
    let mut topt = Vec::new();
    while let Some(a) = it.next() {
        let mut val = || it.next().ok_or(format!("{a} needs a value"));
        match a.as_str() {
            "--runner" => runner = Some(PathBuf::from(val()?)),
            "--table" => table = Some(PathBuf::from(val()?)),
            "--buses" => {
                let v = val()?;
                let (c, f) = v
                    .split_once(',')
                    .ok_or(format!("--buses `{v}`: give <classic>,<fd>"))?;
                buses = Some((c.to_string(), f.to_string()));
            }
            "--unaffected-rel" => {
                let v = val()?;
                unaffected_rel = Some(
                    v.parse::<f64>()
                        .map_err(|e| format!("--unaffected-rel `{v}`: {e}"))?,
                );
            }
            "--work" => work = PathBuf::from(val()?),
            "--only" => {
                let v = val()?;
                if !v.is_empty() && v != "all" {
                    only = Some(v.split(',').map(str::to_string).collect());
                }
            }
            "--protocols" => {
                protocols = val()?
                    .split(',')
                    .map(|p| match p {
                        "cia402" => Ok(Protocol::Cia402),
                        "mit" => Ok(Protocol::Mit),
                        _ => Err(format!("--protocols: `{p}` is not cia402|mit")),
                    })
                    .collect::<Result<_, _>>()?;
            }
            k if k.starts_with("--topt-") => topt.push((k.to_string(), val()?)),
            _ => return Err(format!("unknown argument `{a}`")),
        }
    }
    Ok(Args {
        runner: runner.ok_or("--runner is required")?,
        table: table.ok_or("--table is required")?,
        buses: buses.ok_or("--buses is required")?,
        work,
        only,
        protocols,
        unaffected_rel: unaffected_rel.ok_or("--unaffected-rel is required")?,
        topt,
    })
}

fn main() -> ExitCode {
    let args = match parse_args() {
        Ok(a) => a,
        Err(e) => {
            eprintln!("toptrack-hil-guest: {e}");
            println!("HIL FAIL");
            return ExitCode::from(2);
        }
    };
    let env = scenario::Env {
        runner: &args.runner,
        table: &args.table,
        work: &args.work,
        unaffected_rel: args.unaffected_rel,
    };
    let mut all_pass = true;
    let mut ran = 0;
    for &p in &args.protocols {
        let rig = Rig::bench_2dof(p, &args.buses.0, &args.buses.1);
        let mut reference = None;
        for sc in scenario::all(p, &rig) {
            let wanted = args
                .only
                .as_ref()
                .is_none_or(|o| o.iter().any(|n| n == sc.name));
            // The fault-free run is the reference of "tracking unaffected": run it even when
            // not selected.
            let as_reference = sc.name == "nominal" && reference.is_none();
            if !(wanted || as_reference) {
                continue;
            }
            let r = scenario::run(&sc, &rig, &env, reference);
            if sc.name == "nominal" && r.pass {
                reference = Some(r.max_hold_error_rad);
            }
            if !wanted {
                continue;
            }
            ran += 1;
            let printed = print_result(&r, sc.name);
            all_pass &= r.pass && printed;
        }
    }
    let topt_env = match topt::env_from(&args.topt, &args.runner, &args.work) {
        Ok(e) => e,
        Err(e) => {
            eprintln!("toptrack-hil-guest: {e}");
            println!("HIL FAIL");
            return ExitCode::from(2);
        }
    };
    if let Some(env) = topt_env {
        for variant in topt::Variant::ALL {
            let wanted = args
                .only
                .as_ref()
                .is_none_or(|o| o.iter().any(|n| n == variant.name()));
            if !wanted {
                continue;
            }
            for &p in &args.protocols {
                let r = topt::run(p, &args.buses.0, &args.buses.1, &env, variant);
                ran += 1;
                let printed = print_result(&r, variant.name());
                all_pass &= r.pass && printed;
            }
        }
    }
    if ran == 0 {
        eprintln!("toptrack-hil-guest: no scenario matched {:?}", args.only);
        all_pass = false;
    }
    println!("{}", if all_pass { "HIL PASS" } else { "HIL FAIL" });
    if all_pass {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    }
}

/// One `HIL-RESULT` JSON line on the console; `false` (and a failed result line) when the
/// result cannot be serialized.
fn print_result(r: &impl serde::Serialize, scenario: &str) -> bool {
    match serde_json::to_string(r) {
        Ok(line) => {
            println!("HIL-RESULT {line}");
            true
        }
        Err(e) => {
            println!(
                "HIL-RESULT {{\"scenario\":\"{scenario}\",\"pass\":false,\"failures\":[\"{e}\"]}}"
            );
            false
        }
    }
}
