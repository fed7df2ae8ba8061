//! `toptrack inspect <table.topt>`: header, hashes and the summary figures of a table (the
//! same [`TableSummary`] `toptrack plan` printed), and plots of its sets and torques.
//!
//! The limits that are active need the robot's dynamics: `--robot` (checked against the
//! table's model hash), else the shipped models that hash to the table's.

use std::path::PathBuf;

use anyhow::{Context, Result};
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
        let (chain, label) = crate::input::load_robot(Some(urdf))?;
        let m = chain_model(&chain, view.gravity(), &label)?;
        crate::input::ensure_input!(
            m.hash == *view.model_hash() && m.dof == view.dof(),
            "the table was planned for robot hash {}, this robot model ({label}) hashes to \
                 {}: re-plan with `toptrack plan --robot {label} …`",
            hex(view.model_hash()),
            hex(&m.hash)
        );
        return Ok(Some(m));
    }
    let Some(m) = shipped_models(view.gravity())
        .into_iter()
        .find(|m| m.hash == *view.model_hash())
    else {
        return Ok(None);
    };
    // The hash covers the joint count: a table whose header disagrees was not written by
    // `toptrack plan` for that robot (its CRC was recomputed over altered bytes).
    crate::input::ensure_input!(
        m.dof == view.dof(),
        "the table has {} joints but carries the model hash of {} ({} joints): its header is \
         inconsistent, it was not planned for that robot; re-plan",
        view.dof(),
        m.label,
        m.dof
    );
    Ok(Some(m))
}

/// Run `toptrack inspect`.
pub fn run(args: &InspectArgs) -> Result<()> {
    // The plots may not replace the table, the URDF, or each other.
    let mut inputs = vec![args.table.as_path()];
    inputs.extend(args.robot.as_deref());
    let rules = crate::input::named_output("plot", &inputs);
    for out in [&args.plot, &args.torque_plot].into_iter().flatten() {
        crate::input::check_output(out, &rules)?;
    }
    crate::input::ensure_input!(
        args.plot.is_none() || args.plot != args.torque_plot,
        "--plot and --torque-plot name the same file: give two file names"
    );
    let bytes = read_table(&args.table)?;
    let view = TableView::parse(&bytes)?;
    let model = model_for(&view, args.robot.as_deref())?;
    let summary = TableSummary::from_view(&view, model.as_ref())?;
    if let Some(out) = &args.plot {
        crate::plot_table::plot_phase(&view, out, &rules)
            .with_context(|| format!("phase plot {}", out.display()))?;
    }
    if let Some(out) = &args.torque_plot {
        let Some(m) = &model else {
            return Err(crate::input::bad(format!(
                "--torque-plot needs the robot model: give --robot <urdf> (no shipped model \
                 hashes to {})",
                hex(view.model_hash())
            )));
        };
        crate::plot_table::plot_torques(&view, m, out, &rules)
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
