//! `toptrack solve` (to be implemented).

/// Arguments of `toptrack solve`.
#[derive(clap::Args, Debug)]
pub struct SolveArgs {}

/// Run `toptrack solve`.
pub fn run(args: &SolveArgs) -> anyhow::Result<()> {
    let _ = args;
    anyhow::bail!("toptrack solve: not implemented yet")
}
