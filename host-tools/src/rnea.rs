//! `toptrack rnea` (to be implemented).

/// Arguments of `toptrack rnea`.
#[derive(clap::Args, Debug)]
pub struct RneaArgs {}

/// Run `toptrack rnea`.
pub fn run(args: &RneaArgs) -> anyhow::Result<()> {
    let _ = args;
    anyhow::bail!("toptrack rnea: not implemented yet")
}
