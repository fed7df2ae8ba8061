//! `toptrack-rt`: the real-time runner (stub until the runner issue lands).
#![deny(unsafe_code)]

use std::process::ExitCode;

const USAGE: &str = "\
toptrack-rt — the 1 kHz TOPT runner for a robot controller PC

USAGE:
    toptrack-rt --table <t.topt> --config <runner.toml>

Not implemented yet: this build only prints its usage. Use `toptrack solve` / `toptrack bench`
from host-tools for the TOPP-RA core.";

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    println!("{USAGE}");
    if args.iter().any(|a| a == "--help" || a == "-h") || args.is_empty() {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(2)
    }
}
