//! `toptrack-rt`: the runner binary; everything is in [`toptrack_rt::cli`].
#![deny(unsafe_code)]

fn main() -> std::process::ExitCode {
    std::process::ExitCode::from(toptrack_rt::cli::main(std::env::args().skip(1)))
}
