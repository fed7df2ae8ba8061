//! `toptrack bench` (to be implemented).

/// Arguments of `toptrack bench`.
#[derive(clap::Args, Debug)]
pub struct BenchArgs {}

/// Run `toptrack bench`.
pub fn run(args: &BenchArgs) -> anyhow::Result<()> {
    let _ = args;
    anyhow::bail!("toptrack bench: not implemented yet")
}
