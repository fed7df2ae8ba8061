//! `toptrack-rt`: the runner binary; everything is in [`toptrack_rt::cli`].
#![deny(unsafe_code)]

fn main() -> std::process::ExitCode {
    if let Err(e) = toptrack_rt::cpu::check() {
        eprintln!("error: {e}");
        return std::process::ExitCode::FAILURE;
    }
    std::process::ExitCode::from(toptrack_rt::cli::main(std::env::args().skip(1)))
}
