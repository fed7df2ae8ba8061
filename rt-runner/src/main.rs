//! `toptrack-rt`: the runner binary; everything is in [`toptrack_rt::cli`].
#![deny(unsafe_code)]

fn main() -> std::process::ExitCode {
    toptrack_rt::cpu::require();
    std::process::ExitCode::from(toptrack_rt::cli::main(std::env::args().skip(1)))
}
