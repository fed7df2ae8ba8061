//! Plots of `toptrack demo`: the runner's tracking error ‖q − p(s)‖, path position s and ṡ²
//! against time, each with `toptrack simulate`'s TOPT run of the same scenario for comparison.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, anyhow};
use plotters::coord::Shift;
use plotters::prelude::*;

use crate::plot::{FAMILY, ensure_font};
use crate::simulate::Trace;

/// The runner's line colour.
const RUNNER: RGBColor = RGBColor(0, 114, 178);
/// The simulator's line colour.
const SIMULATED: RGBColor = RGBColor(213, 94, 0);

/// The plot file `plot_demo` writes into `dir`.
pub fn demo_plot_file(dir: &Path) -> PathBuf {
    dir.join("demo.svg")
}

/// Write `<dir>/demo.svg` (three panels; atomically, under `rules`) and return its path.
pub fn plot_demo(
    dir: &Path,
    runner: &Trace,
    simulated: Option<&Trace>,
    rules: &crate::input::OutputRules<'_>,
) -> Result<PathBuf> {
    ensure_font()?;
    std::fs::create_dir_all(dir)
        .with_context(|| format!("cannot create the plot directory {}", dir.display()))?;
    let file = demo_plot_file(dir);
    crate::input::write_via(&file, rules, |tmp| {
        let root = SVGBackend::new(tmp, (1500, 450)).into_drawing_area();
        draw(&root, runner, simulated)?;
        root.present().map_err(|e| anyhow!("plot: {e}"))
    })?;
    Ok(file)
}

fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    runner: &Trace,
    simulated: Option<&Trace>,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let e = |e: DrawingAreaErrorKind<DB::ErrorType>| anyhow!("plot: {e}");
    root.fill(&WHITE).map_err(e)?;
    let panels = root.split_evenly((1, 3));
    type Pick = fn(&Trace) -> &Vec<f64>;
    let specs: [(&str, &str, Pick); 3] = [
        ("tracking error ‖q − p(s)‖", "error [rad]", |t| {
            &t.error
        }),
        ("path position", "s", |t| &t.s),
        ("path velocity", "ṡ² [1/s²]", |t| &t.x),
    ];
    let traces: Vec<(&Trace, &str, RGBColor)> = std::iter::once((runner, "runner", RUNNER))
        .chain(simulated.map(|s| (s, "simulate (TOPT)", SIMULATED)))
        .collect();
    let t_end = traces
        .iter()
        .flat_map(|(t, _, _)| t.t.last().copied())
        .fold(1e-3, f64::max);
    for (area, (title, ylabel, pick)) in panels.iter().zip(specs) {
        let y_top = traces
            .iter()
            .flat_map(|(t, _, _)| pick(t).iter().copied())
            .filter(|v| v.is_finite())
            .fold(0.0f64, f64::max)
            * 1.1;
        let y_top = if y_top > 0.0 { y_top } else { 1.0 };
        let mut chart = ChartBuilder::on(area)
            .caption(title, (FAMILY, 20))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d(0.0..t_end, 0.0..y_top)
            .map_err(e)?;
        chart
            .configure_mesh()
            .x_desc("t [s]")
            .y_desc(ylabel)
            .label_style((FAMILY, 14))
            .light_line_style(WHITE)
            .draw()
            .map_err(e)?;
        for &(trace, label, colour) in &traces {
            chart
                .draw_series(LineSeries::new(
                    trace.t.iter().copied().zip(pick(trace).iter().copied()),
                    colour.stroke_width(2),
                ))
                .map_err(e)?
                .label(label)
                .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], colour));
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .label_font((FAMILY, 14))
            .draw()
            .map_err(e)?;
    }
    Ok(())
}
