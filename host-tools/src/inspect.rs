//! `toptrack inspect <table.topt>`: header, hashes and the summary figures of a table (the
//! same [`TableSummary`] `toptrack plan` printed), and plots of its sets and torques.
//!
//! The limits that are active need the robot's dynamics: `--robot` (checked against the
//! table's model hash), else the shipped models that hash to the table's.

use std::path::PathBuf;

use anyhow::{Context, Result, anyhow, bail};
use toptrack_core::table::TableView;

use crate::table_io::{hex, read_table};
use crate::table_summary::{ModelRef, TableSummary, chain_model, shipped_models};

/// Arguments of `toptrack inspect`.
#[derive(clap::Args, Debug, Clone)]
pub struct InspectArgs {
    /// The table file.
    pub table: PathBuf,
    /// Print the summary as JSON.
    #[arg(long)]
    pub json: bool,
    /// Write the (s, ṡ²) phase plane (nominal and robust sets, nominal profile) to this .svg
    /// or .png file.
    #[arg(long)]
    pub plot: Option<PathBuf>,
    /// Write the joint torques of the nominal profile against their limits to this .svg or
    /// .png file (needs the robot model: --robot or a shipped model with the table's hash).
    #[arg(long)]
    pub torque_plot: Option<PathBuf>,
    /// Robot URDF the table was planned for (its model hash, under the table's gravity, must
    /// match).
    #[arg(long)]
    pub robot: Option<PathBuf>,
}

/// The robot model for `view`, under the table's gravity: `--robot` (must match), else the
/// first shipped model with the table's hash, else none.
pub fn model_for(
    view: &TableView<'_>,
    robot: Option<&std::path::Path>,
) -> Result<Option<ModelRef<'static>>> {
    if let Some(urdf) = robot {
        let chain =
            crate::urdf::load_file(urdf).map_err(|e| anyhow!("robot {}: {e}", urdf.display()))?;
        let label = urdf.display().to_string();
        let m = chain_model(&chain, view.gravity(), &label)?;
        if m.hash != *view.model_hash() {
            bail!(
                "the table was planned for robot hash {}, this robot model ({label}) hashes to \
                 {}: re-plan with `toptrack plan --robot {label} …`",
                hex(view.model_hash()),
                hex(&m.hash)
            );
        }
        return Ok(Some(m));
    }
    Ok(shipped_models(view.gravity())
        .into_iter()
        .find(|m| m.hash == *view.model_hash()))
}

/// Run `toptrack inspect`.
pub fn run(args: &InspectArgs) -> Result<()> {
    let bytes = read_table(&args.table)?;
    let view = TableView::parse(&bytes)?;
    let model = model_for(&view, args.robot.as_deref())?;
    let summary = TableSummary::from_view(&view, model.as_ref())?;
    if let Some(out) = &args.plot {
        crate::plot_table::plot_phase(&view, out)
            .with_context(|| format!("phase plot {}", out.display()))?;
    }
    if let Some(out) = &args.torque_plot {
        let Some(m) = &model else {
            bail!(
                "--torque-plot needs the robot model: give --robot <urdf> (no shipped model \
                 hashes to {})",
                hex(view.model_hash())
            );
        };
        crate::plot_table::plot_torques(&view, m, out)
            .with_context(|| format!("torque plot {}", out.display()))?;
    }
    if args.json {
        println!("{}", serde_json::to_string(&summary)?);
    } else {
        print!("{}", summary.render());
        if let Some(m) = &model {
            println!("robot model: {}", m.label);
        }
    }
    Ok(())
}
