//! `toptrack inspect <table.topt>`: header, hashes and the summary figures of a table (the
//! same [`TableSummary`] `toptrack plan` printed), and plots of its sets and torques.
//!
//! The limits that are active need the robot's dynamics: `--robot` (checked against the
//! table's model hash), else the shipped models that hash to the table's.
//!
//! `--trajectory FILE [--dt S]` and `--spline FILE.json` export the table's nominal profile
//! as `toptrack plan` does (formats in [`crate::trajectory`]): the path and profile read from
//! the file, `tau` and the URDF's joint names when the robot model is known.

use std::path::PathBuf;

use anyhow::{Context, Result};
use toptrack_core::dynamics::InverseDynamics;
use toptrack_core::table::TableView;

use crate::problem::HostPath;
use crate::trajectory::{self, Profile};
use crate::with_dof_capacity;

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
    /// The trajectory exports.
    #[command(flatten)]
    pub export: crate::trajectory::ExportArgs,
}

/// [`ModelRef`]'s dynamics as the exporters take them (`D` = the model's joint count).
struct ModelDynamics<'m, 'a>(&'m ModelRef<'a>);

impl<const D: usize> InverseDynamics<D> for ModelDynamics<'_, '_> {
    fn inverse_dynamics(&self, q: &[f64; D], qd: &[f64; D], qdd: &[f64; D]) -> [f64; D] {
        let tau = (self.0.inverse_dynamics)(q, qd, qdd);
        core::array::from_fn(|j| tau.get(j).copied().unwrap_or(f64::NAN))
    }
}

/// Write `--trajectory` and `--spline` of the table's nominal profile.
fn export_nominal(
    view: &TableView<'_>,
    model: Option<&ModelRef<'_>>,
    args: &InspectArgs,
    inputs: &[&std::path::Path],
) -> Result<()> {
    let dof = view.dof();
    let n = view.n_stages();
    with_dof_capacity!(dof, D => {
        crate::input::ensure_input!(D == dof, "the table has {dof} joints; at most 8 are supported");
        let raw: Vec<f64> = view.coefficients().iter().collect();
        let coef: Vec<[[f64; D]; 4]> = raw
            .chunks_exact(4 * D)
            .map(|seg| core::array::from_fn(|d| core::array::from_fn(|j| seg[d * D + j])))
            .collect();
        let breakpoints: Vec<f64> = view.breakpoints().iter().collect();
        let path = HostPath::<D>::new(&breakpoints, &coef).map_err(|e| {
            crate::input::bad(format!(
                "the table's path cannot be exported: {e} (at most {} segments)",
                crate::problem::MAX_KNOTS - 1
            ))
        })?;
        let s: Vec<f64> = view.grid().iter().collect();
        let x: Vec<f64> = (0..=n).filter_map(|i| view.x_nominal(i)).collect();
        let u: Vec<f64> = (0..n).filter_map(|i| view.u_nominal(i)).collect();
        let dynamics = model.map(ModelDynamics);
        let profile = Profile {
            dof,
            path: &path,
            s: &s,
            x: &x,
            u: &u,
            joint_names: model.map_or_else(
                || trajectory::default_joint_names(dof),
                |m| m.joint_names.clone(),
            ),
            dynamics: dynamics.as_ref().map(|d| d as &dyn InverseDynamics<D>),
        };
        if let Some(file) = &args.export.trajectory {
            trajectory::write_samples(file, &profile, args.export.dt, inputs)?;
        }
        if let Some(file) = &args.export.spline {
            trajectory::write_spline(file, &profile, inputs)?;
        }
        Ok(())
    }, else Err(crate::input::bad(format!("the table has {dof} joints; at most 8 are supported"))))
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
    let plots: Vec<&std::path::Path> = [&args.plot, &args.torque_plot]
        .into_iter()
        .flatten()
        .map(PathBuf::as_path)
        .collect();
    trajectory::check_requests(&args.export, &plots, &inputs)?;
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
    if args.export.any() {
        export_nominal(&view, model.as_ref(), args, &inputs)?;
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
