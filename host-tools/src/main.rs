//! `toptrack`: offline tools for time-optimal path tracking.

fn main() -> anyhow::Result<()> {
    Ok(())
}
