//! Plots of a table for `toptrack inspect`: the (s, ṡ²) phase plane with the nominal and
//! robust controllable sets and the nominal profile, and the joint torques along the nominal
//! profile against their limits. SVG or PNG by the file extension.
//!
//! Text needs a TrueType font (plotters' `ab_glyph` renderer): the first of
//! `$TOPTRACK_FONT` and the usual DejaVu / Liberation / Noto paths that exists is used. Without
//! one the plots are drawn without text (a warning says so).

use std::path::Path;
use std::sync::OnceLock;

use anyhow::{Result, anyhow};
use plotters::coord::Shift;
use plotters::prelude::*;
use toptrack_core::table::TableView;

use crate::input::{OutputRules, write_via};
use crate::plan::X_CAP;
use crate::table_summary::{ModelRef, nominal_torques};

const FONT_CANDIDATES: [&str; 8] = [
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/truetype/liberation/LiberationSans-Regular.ttf",
    "/usr/share/fonts/liberation/LiberationSans-Regular.ttf",
    "/usr/share/fonts/truetype/noto/NotoSans-Regular.ttf",
    "/usr/share/fonts/noto/NotoSans-Regular.ttf",
    "/System/Library/Fonts/Supplemental/Arial.ttf",
];

/// Register a system font as plotters' "sans-serif" once; whether text can be drawn.
pub fn fonts_available() -> bool {
    static OK: OnceLock<bool> = OnceLock::new();
    *OK.get_or_init(|| {
        let env = std::env::var("TOPTRACK_FONT").ok();
        let paths = env.iter().map(String::as_str).chain(FONT_CANDIDATES);
        for p in paths {
            if let Ok(bytes) = std::fs::read(p) {
                let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
                if plotters::style::register_font("sans-serif", FontStyle::Normal, bytes).is_ok() {
                    return true;
                }
            }
        }
        eprintln!(
            "warning: no TrueType font found (set TOPTRACK_FONT=/path/to/font.ttf): plots are \
             drawn without text"
        );
        false
    })
}

enum Kind {
    Svg,
    Png,
}

fn kind_of(out: &Path) -> Result<Kind> {
    match out
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase)
        .as_deref()
    {
        Some("svg") => Ok(Kind::Svg),
        Some("png") => Ok(Kind::Png),
        _ => Err(crate::input::bad(format!(
            "{}: plot files end in .svg or .png",
            out.display()
        ))),
    }
}

const SIZE: (u32, u32) = (1000, 640);

/// Draw into an SVG or PNG file chosen by `out`'s extension, written atomically under
/// `rules` ([`write_via`]).
fn render(
    out: &Path,
    rules: &OutputRules<'_>,
    draw: impl Fn(DrawingArea<SVGBackend<'_>, Shift>) -> Result<()>,
    draw_png: impl Fn(DrawingArea<BitMapBackend<'_>, Shift>) -> Result<()>,
) -> Result<()> {
    let _ = fonts_available();
    let kind = kind_of(out)?;
    write_via(out, rules, |tmp| match kind {
        Kind::Svg => draw(SVGBackend::new(tmp, SIZE).into_drawing_area()),
        Kind::Png => draw_png(BitMapBackend::new(tmp, SIZE).into_drawing_area()),
    })
}

fn e<E: std::fmt::Display>(err: E) -> anyhow::Error {
    anyhow!("plot: {err}")
}

/// Phase-plane data: s, nominal K, robust K, x*.
struct Phase {
    s: Vec<f64>,
    k: Vec<(f64, f64)>,
    rk: Option<Vec<(f64, f64)>>,
    x: Vec<f64>,
}

fn phase_data(view: &TableView<'_>) -> Phase {
    let s: Vec<f64> = view.grid().iter().collect();
    let k: Vec<(f64, f64)> = view
        .controllable_sets()
        .iter()
        .map(|i| (i.lo, i.hi))
        .collect();
    let rk = view
        .robust_sets()
        .map(|r| r.iter().map(|i| (i.lo, i.hi)).collect());
    let x = (0..view.n_gridpoints())
        .map(|i| view.x_nominal(i).unwrap_or(0.0))
        .collect();
    Phase { s, k, rk, x }
}

fn draw_phase<DB: DrawingBackend>(root: DrawingArea<DB, Shift>, p: &Phase) -> Result<()> {
    let text = fonts_available();
    root.fill(&WHITE).map_err(e)?;
    // y range: the largest finite (uncapped) upper end, with the profile.
    let y_max =
        p.k.iter()
            .map(|(_, hi)| *hi)
            .filter(|hi| *hi < X_CAP)
            .chain(p.x.iter().copied())
            .fold(0.0_f64, f64::max)
            * 1.08;
    let y_max = if y_max > 0.0 { y_max } else { 1.0 };
    let (s0, s1) = (
        p.s.first().copied().unwrap_or(0.0),
        p.s.last().copied().unwrap_or(1.0),
    );
    let mut b = ChartBuilder::on(&root);
    b.margin(16);
    if text {
        b.caption(
            "phase plane: controllable sets and nominal profile",
            ("sans-serif", 24),
        )
        .x_label_area_size(44)
        .y_label_area_size(64);
    }
    let mut chart = b.build_cartesian_2d(s0..s1, 0.0..y_max).map_err(e)?;
    let mut mesh = chart.configure_mesh();
    if text {
        mesh.x_desc("s").y_desc("x = ṡ²");
    } else {
        mesh.x_labels(0).y_labels(0);
    }
    mesh.draw().map_err(e)?;
    let clip = |v: f64| v.min(y_max);
    let band = |sets: &[(f64, f64)]| -> Vec<(f64, f64)> {
        let mut poly: Vec<(f64, f64)> =
            p.s.iter()
                .zip(sets)
                .map(|(s, (_, hi))| (*s, clip(*hi)))
                .collect();
        poly.extend(
            p.s.iter()
                .zip(sets)
                .rev()
                .map(|(s, (lo, _))| (*s, clip(*lo))),
        );
        poly
    };
    let blue = RGBColor(70, 110, 200);
    let orange = RGBColor(235, 140, 40);
    chart
        .draw_series(std::iter::once(Polygon::new(band(&p.k), blue.mix(0.25))))
        .map_err(e)?
        .label("nominal K_i")
        .legend(move |(x, y)| {
            Rectangle::new([(x, y - 5), (x + 16, y + 5)], blue.mix(0.4).filled())
        });
    chart
        .draw_series(LineSeries::new(
            p.s.iter().zip(&p.k).map(|(s, (_, hi))| (*s, clip(*hi))),
            blue.stroke_width(2),
        ))
        .map_err(e)?;
    if let Some(rk) = &p.rk {
        chart
            .draw_series(std::iter::once(Polygon::new(band(rk), orange.mix(0.45))))
            .map_err(e)?
            .label("robust K_i")
            .legend(move |(x, y)| {
                Rectangle::new([(x, y - 5), (x + 16, y + 5)], orange.mix(0.6).filled())
            });
        chart
            .draw_series(LineSeries::new(
                p.s.iter().zip(rk).map(|(s, (_, hi))| (*s, clip(*hi))),
                orange.stroke_width(2),
            ))
            .map_err(e)?;
    }
    chart
        .draw_series(LineSeries::new(
            p.s.iter().zip(&p.x).map(|(s, x)| (*s, clip(*x))),
            BLACK.stroke_width(2),
        ))
        .map_err(e)?
        .label("nominal x*_i")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], BLACK.stroke_width(2)));
    if text {
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .position(SeriesLabelPosition::UpperRight)
            .label_font(("sans-serif", 16))
            .draw()
            .map_err(e)?;
    }
    root.present().map_err(e)?;
    Ok(())
}

/// Plot the (s, ṡ²) plane of `view` into `out` (.svg or .png).
pub fn plot_phase(view: &TableView<'_>, out: &Path, rules: &OutputRules<'_>) -> Result<()> {
    let p = phase_data(view);
    render(out, rules, |r| draw_phase(r, &p), |r| draw_phase(r, &p))
}

struct Torques {
    s: Vec<f64>,
    /// `[joint][gridpoint]` as a fraction of the limit (signed: τ/hi above 0, τ/|lo| below).
    ratio: Vec<Vec<f64>>,
}

fn draw_torques<DB: DrawingBackend>(root: DrawingArea<DB, Shift>, t: &Torques) -> Result<()> {
    let text = fonts_available();
    root.fill(&WHITE).map_err(e)?;
    let (s0, s1) = (
        t.s.first().copied().unwrap_or(0.0),
        t.s.last().copied().unwrap_or(1.0),
    );
    let peak = t
        .ratio
        .iter()
        .flatten()
        .fold(1.0_f64, |a, r| a.max(r.abs()))
        * 1.1;
    let mut b = ChartBuilder::on(&root);
    b.margin(16);
    if text {
        b.caption(
            "joint torques along the nominal profile (fraction of the limit)",
            ("sans-serif", 24),
        )
        .x_label_area_size(44)
        .y_label_area_size(64);
    }
    let mut chart = b.build_cartesian_2d(s0..s1, -peak..peak).map_err(e)?;
    let mut mesh = chart.configure_mesh();
    if text {
        mesh.x_desc("s").y_desc("τ_j / limit_j");
    } else {
        mesh.x_labels(0).y_labels(0);
    }
    mesh.draw().map_err(e)?;
    for lim in [-1.0, 1.0] {
        chart
            .draw_series(LineSeries::new(
                [(s0, lim), (s1, lim)],
                BLACK.stroke_width(1),
            ))
            .map_err(e)?;
    }
    for (j, r) in t.ratio.iter().enumerate() {
        let color = Palette99::pick(j).to_rgba();
        chart
            .draw_series(LineSeries::new(
                t.s.iter().zip(r).map(|(s, v)| (*s, *v)),
                color.stroke_width(2),
            ))
            .map_err(e)?
            .label(format!("joint {j}"))
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 16, y)], color.stroke_width(2))
            });
    }
    if text {
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .position(SeriesLabelPosition::LowerRight)
            .label_font(("sans-serif", 16))
            .draw()
            .map_err(e)?;
    }
    root.present().map_err(e)?;
    Ok(())
}

/// Plot the joint torques τ = ID(p, p' ṡ, p'' ṡ² + p' s̈) of the nominal profile at the
/// gridpoints, each as a fraction of its limit (±1 = the limit), into `out`.
pub fn plot_torques(
    view: &TableView<'_>,
    model: &ModelRef<'_>,
    out: &Path,
    rules: &OutputRules<'_>,
) -> Result<()> {
    let taus = nominal_torques(view, model);
    let lim = view.torque_limits();
    let dof = view.dof();
    let ratio = (0..dof)
        .map(|j| {
            let (lo, hi) = (lim.lo.get(j).unwrap_or(-1.0), lim.hi.get(j).unwrap_or(1.0));
            taus.iter()
                .map(|tau| {
                    let v = tau[j];
                    if v >= 0.0 { v / hi } else { -v / lo }
                })
                .collect()
        })
        .collect();
    let t = Torques {
        s: view.grid().iter().take(view.n_stages()).collect(),
        ratio,
    };
    render(out, rules, |r| draw_torques(r, &t), |r| draw_torques(r, &t))
}
