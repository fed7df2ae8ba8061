//! Plots of `toptrack simulate` (plotters): the (s, ṡ²) plane with the nominal and robust
//! controllable sets and the controllers' paths (thesis Fig. 6.3B), and the joint position error
//! norm against time (thesis Fig. 6.3A). SVG or PNG by the file's extension.
//!
//! Text is laid out with ab_glyph from a TrueType font read at run time: `$TOPTRACK_FONT`, or
//! the first of [`FONT_CANDIDATES`] that exists (DejaVu Sans ships with the Debian package
//! `fonts-dejavu-core`). No fontconfig is involved.

use std::ops::Range;
use std::path::Path;
use std::sync::OnceLock;

use anyhow::{Context, Result, anyhow};
use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use plotters::style::FontStyle;

use crate::simulate::{Controller, SimOutcome};

/// TrueType fonts tried in order when `$TOPTRACK_FONT` is not set.
pub const FONT_CANDIDATES: [&str; 4] = [
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/truetype/liberation/LiberationSans-Regular.ttf",
];

/// Font family name the plots use.
pub const FAMILY: &str = "sans-serif";

static FONT: OnceLock<Result<(), String>> = OnceLock::new();

/// Register the plot font once (the bytes are kept for the life of the process, as plotters'
/// registry needs `'static` data).
pub fn ensure_font() -> Result<()> {
    FONT.get_or_init(|| {
        let candidates: Vec<String> = match std::env::var("TOPTRACK_FONT") {
            Ok(p) => vec![p],
            Err(_) => FONT_CANDIDATES.iter().map(|s| s.to_string()).collect(),
        };
        for c in &candidates {
            if let Ok(bytes) = std::fs::read(c) {
                let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
                return plotters::style::register_font(FAMILY, FontStyle::Normal, bytes)
                    .map_err(|_| format!("{c} is not a usable TrueType font"));
            }
        }
        Err(format!(
            "no TrueType font for the plot labels: tried {}; set TOPTRACK_FONT to a .ttf \
             file or install fonts-dejavu-core",
            candidates.join(", ")
        ))
    })
    .clone()
    .map_err(|e| anyhow!(e))
}

fn color(kind: Controller) -> RGBColor {
    match kind {
        Controller::Topt => RGBColor(0, 114, 178),
        Controller::Os => RGBColor(213, 94, 0),
        Controller::Tt => RGBColor(0, 158, 115),
    }
}

fn label(kind: Controller) -> &'static str {
    match kind {
        Controller::Topt => "TOPT",
        Controller::Os => "OS",
        Controller::Tt => "TT (reference s(t))",
    }
}

/// Write both panels to `file` (`.svg` or `.png`), atomically under `rules`.
pub fn plot_simulation(
    file: &Path,
    out: &SimOutcome,
    rules: &crate::input::OutputRules<'_>,
) -> Result<()> {
    write_figure(file, rules, &Simulation(out))
}

/// A two-panel figure of 1400 × 600 pixels, drawn on any plotters backend.
trait Figure {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()>
    where
        DB::ErrorType: 'static;
}

/// `figure` into `file` (`.svg` or `.png` by extension), atomically under `rules`.
fn write_figure(
    file: &Path,
    rules: &crate::input::OutputRules<'_>,
    figure: &impl Figure,
) -> Result<()> {
    ensure_font()?;
    let png = plot_format(file)?;
    let size = (1400, 600);
    crate::input::write_via(file, rules, |tmp| {
        if png {
            let root = BitMapBackend::new(tmp, size).into_drawing_area();
            figure.draw(&root)?;
            root.present().map_err(|e| anyhow!("{e}"))
        } else {
            let root = SVGBackend::new(tmp, size).into_drawing_area();
            figure.draw(&root)?;
            root.present().map_err(|e| anyhow!("{e}"))
        }
    })
}

/// `toptrack simulate --plot`.
struct Simulation<'a>(&'a SimOutcome);

impl Figure for Simulation<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        draw(root, self.0)
    }
}

/// `toptrack experiment pick-place --plot`.
struct PickPlace<'a>(&'a [crate::experiment::Trace; 2]);

impl Figure for PickPlace<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        draw_pick_place(root, self.0)
    }
}

/// Whether a `--plot` file is a PNG (`true`) or an SVG (`false`), by its extension; any other
/// extension is bad input.
pub fn plot_format(file: &Path) -> Result<bool> {
    let ext = file
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    match ext.as_deref() {
        Some("svg") => Ok(false),
        Some("png") => Ok(true),
        _ => Err(crate::input::bad(format!(
            "--plot {}: give a .svg or .png file name",
            file.display()
        ))),
    }
}

fn draw<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, out: &SimOutcome) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let e = |e: DrawingAreaErrorKind<DB::ErrorType>| anyhow!("plot: {e}");
    root.fill(&WHITE).map_err(e)?;
    let (left, right) = root.split_horizontally(700);

    // (s, ṡ²) plane.
    let x_top = out
        .traces
        .values()
        .flat_map(|t| t.x.iter())
        .chain(&out.x_nominal)
        .fold(0.0f64, |a, &b| a.max(b))
        * 1.3;
    let x_top = if x_top > 0.0 { x_top } else { 1.0 };
    let s_end = out.grid.last().copied().unwrap_or(1.0);
    let mut chart = panel(
        &left,
        "path velocity: (s, ṡ²)",
        (out.grid[0]..s_end, "s"),
        (0.0..x_top, "ṡ² [1/s²]"),
    )?;
    let clip = |v: f64| v.min(x_top);
    chart
        .draw_series(LineSeries::new(
            out.grid
                .iter()
                .zip(&out.k_nominal)
                .map(|(&s, k)| (s, clip(k.hi))),
            BLACK.mix(0.6).stroke_width(2),
        ))
        .map_err(e)?
        .label("K nominal (upper end)")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK.mix(0.6)));
    chart
        .draw_series(DashedLineSeries::new(
            out.grid
                .iter()
                .zip(&out.k_robust)
                .map(|(&s, k)| (s, clip(k.hi))),
            6,
            4,
            RGBColor(120, 0, 160).stroke_width(2),
        ))
        .map_err(e)?
        .label("K robust (upper end)")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], RGBColor(120, 0, 160)));
    chart
        .draw_series(LineSeries::new(
            out.grid.iter().zip(&out.x_nominal).map(|(&s, &x)| (s, x)),
            BLACK.stroke_width(1),
        ))
        .map_err(e)?
        .label("nominal TOPP profile")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK));
    for (&kind, tr) in &out.traces {
        let c = color(kind);
        chart
            .draw_series(LineSeries::new(
                tr.s.iter().zip(&tr.x).map(|(&s, &x)| (s, clip(x))),
                c.stroke_width(2),
            ))
            .map_err(e)?
            .label(label(kind))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2)));
    }
    legend(&mut chart)?;

    // Error norm against time.
    let t_end = out
        .traces
        .values()
        .filter_map(|t| t.t.last().copied())
        .fold(0.0f64, f64::max)
        .max(1e-3);
    let e_top = out
        .traces
        .values()
        .flat_map(|t| t.error.iter())
        .fold(0.0f64, |a, &b| a.max(b))
        .max(1e-3)
        * 1.1;
    let mut chart = panel(
        &right,
        "joint position error ‖e‖",
        (0.0..t_end, "t [s]"),
        (0.0..e_top, "‖e‖ [rad]"),
    )?;
    for (&kind, tr) in &out.traces {
        let c = color(kind);
        let name = match kind {
            Controller::Tt => "TT",
            k => label(k),
        };
        chart
            .draw_series(LineSeries::new(
                tr.t.iter().zip(&tr.error).map(|(&t, &v)| (t, v)),
                c.stroke_width(2),
            ))
            .map_err(e)?
            .label(name)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2)));
    }
    legend(&mut chart)?;
    Ok(())
}

/// Both panels' coordinates: `f64` on each axis.
pub(crate) type Axes = Cartesian2d<RangedCoordf64, RangedCoordf64>;

/// A chart of both panels' style on `area`: `caption` on top, the axes over the ranges of `x`
/// and `y`, each described by its text, and a mesh.
pub(crate) fn panel<'a, DB: DrawingBackend>(
    area: &'a DrawingArea<DB, Shift>,
    caption: &str,
    x: (Range<f64>, &str),
    y: (Range<f64>, &str),
) -> Result<ChartContext<'a, DB, Axes>>
where
    DB::ErrorType: 'static,
{
    let e = |e: DrawingAreaErrorKind<DB::ErrorType>| anyhow!("plot: {e}");
    let mut chart = ChartBuilder::on(area)
        .caption(caption, (FAMILY, 22))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(x.0, y.0)
        .map_err(e)?;
    chart
        .configure_mesh()
        .x_desc(x.1)
        .y_desc(y.1)
        .label_style((FAMILY, 14))
        .light_line_style(WHITE)
        .draw()
        .map_err(e)?;
    Ok(chart)
}

/// Both panels' legend: upper right, framed, on translucent white.
pub(crate) fn legend<'a, DB: DrawingBackend + 'a>(
    chart: &mut ChartContext<'a, DB, Axes>,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    chart
        .configure_series_labels()
        .label_font((FAMILY, 14))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .position(SeriesLabelPosition::UpperRight)
        .draw()
        .map_err(|e| anyhow!("plot: {e}"))
}

/// Render `text` into a 300 × 60 RGB buffer and count the pixels it darkened: a check that
/// the font is found and glyphs are drawn (0 means text does not render).
pub fn text_pixels(text: &str) -> Result<usize> {
    ensure_font()?;
    let (w, h) = (300u32, 60u32);
    let mut buf = vec![255u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        root.draw(&Text::new(text.to_string(), (10, 20), (FAMILY, 20)))
            .map_err(|e| anyhow!("{e}"))?;
        root.present()
            .map_err(|e| anyhow!("{e}"))
            .context("text check")?;
    }
    Ok(buf.chunks(3).filter(|p| p.iter().all(|&c| c < 128)).count())
}

/// The experiment's first path (`toptrack experiment pick-place --plot`): joint speeds against
/// time (solid with the exact grasp rows, dashed without) and the exact grasp rows' largest
/// ratio (above 1 the object slips), both trajectories; `.svg` or `.png`, atomically.
pub fn plot_pick_place(
    file: &Path,
    traces: &[crate::experiment::Trace; 2],
    rules: &crate::input::OutputRules<'_>,
) -> Result<()> {
    write_figure(file, rules, &PickPlace(traces))
}

fn draw_pick_place<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    traces: &[crate::experiment::Trace; 2],
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let e = |e: DrawingAreaErrorKind<DB::ErrorType>| anyhow!("plot: {e}");
    root.fill(&WHITE).map_err(e)?;
    let (left, right) = root.split_horizontally(700);
    let t_end = traces
        .iter()
        .filter_map(|t| t.t.last().copied())
        .fold(1e-3, f64::max);
    let v_top = traces
        .iter()
        .flat_map(|t| t.qd.iter().flatten())
        .fold(1e-3, |a: f64, b| a.max(b.abs()))
        * 1.1;
    let mut chart = panel(
        &left,
        "joint speeds: with the grasp rows (solid), without (dashed)",
        (0.0..t_end, "t [s]"),
        (0.0..v_top, "|q̇_j| [rad/s]"),
    )?;
    for j in 0..6 {
        let c = Palette99::pick(j).to_rgba();
        let [free, exact] = traces;
        chart
            .draw_series(LineSeries::new(
                exact.t.iter().zip(&exact.qd).map(|(&t, q)| (t, q[j].abs())),
                c.stroke_width(2),
            ))
            .map_err(e)?
            .label(format!("joint {}", j + 1))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2)));
        chart
            .draw_series(DashedLineSeries::new(
                free.t.iter().zip(&free.qd).map(|(&t, q)| (t, q[j].abs())),
                5,
                4,
                c.stroke_width(1),
            ))
            .map_err(e)?;
    }
    legend(&mut chart)?;
    let r_top = traces
        .iter()
        .flat_map(|t| t.ratio.iter())
        .fold(1.0, |a: f64, &b| a.max(b))
        * 1.1;
    let mut chart = panel(
        &right,
        "exact grasp rows: largest ratio (> 1: the object slips)",
        (0.0..t_end, "t [s]"),
        (0.0..r_top, "ratio"),
    )?;
    chart
        .draw_series(DashedLineSeries::new(
            [(0.0, 1.0), (t_end, 1.0)],
            6,
            4,
            BLACK.mix(0.5).stroke_width(1),
        ))
        .map_err(e)?;
    let styles = [
        ("joint limits only", RGBColor(213, 94, 0)),
        ("with the exact grasp rows", RGBColor(0, 114, 178)),
    ];
    for (trace, (name, c)) in traces.iter().zip(styles) {
        chart
            .draw_series(LineSeries::new(
                // Width 1: the ratio jumps where the largest facet changes, and wider lines
                // draw miter spikes at such corners.
                trace.t.iter().zip(&trace.ratio).map(|(&t, &r)| (t, r)),
                c.stroke_width(1),
            ))
            .map_err(e)?
            .label(name)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2)));
    }
    legend(&mut chart)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn text_renders_with_the_runtime_font() {
        let dark = text_pixels("TOPT 0.10 rad").unwrap_or_else(|e| panic!("{e:#}"));
        assert!(dark > 50, "only {dark} dark pixels: glyphs are not drawn");
        assert_eq!(text_pixels("").unwrap_or(1), 0);
    }
}
