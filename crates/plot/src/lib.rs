//! # hillfit-plot
//!
//! Figures of hillfit: line and point charts and heat maps drawn with plotters and the
//! embedded DejaVu Sans font (no system font libraries), written as SVG and PNG side by
//! side. Axis labels carry their units; the callers assemble the data.

use std::path::{Path, PathBuf};
use std::sync::Once;

use plotters::coord::Shift;
use plotters::prelude::*;
pub use plotters::style::RGBColor;
use thiserror::Error;

/// A figure that could not be drawn.
#[derive(Debug, Error)]
pub enum PlotError {
    /// The data span a range no axis can show (e.g. forces near `f64::MAX`): the input's
    /// fault, not the program's.
    #[error("{what}: values from {lo:e} to {hi:e} are too large to plot")]
    Range { what: String, lo: f64, hi: f64 },
    /// The backend failed (a full disk, an unwritable folder).
    #[error("writing {}: {msg}", path.display())]
    Draw { path: PathBuf, msg: String },
}

impl PlotError {
    /// Whether the input, not the program or the machine, is at fault.
    pub fn is_input(&self) -> bool {
        matches!(self, PlotError::Range { .. })
    }
}

type Result<T> = std::result::Result<T, PlotError>;

/// A drawing error as text (the backend's error types differ per backend).
fn drawing<E: std::fmt::Debug>(e: E) -> String {
    format!("drawing: {e:?}")
}

/// Name the file a backend failure happened in.
fn at(path: &Path) -> impl FnOnce(PlotError) -> PlotError + '_ {
    move |e| match e {
        PlotError::Draw { msg, .. } => PlotError::Draw { path: path.to_path_buf(), msg },
        other => other,
    }
}

/// How a series is drawn.
#[derive(Clone, Copy, Debug)]
pub enum Style {
    Line,
    Points,
}

/// One named series of `(x, y)` points.
pub struct Series {
    pub name: String,
    pub points: Vec<(f64, f64)>,
    pub style: Style,
    pub color: RGBColor,
}

/// A two-axis chart; labels carry units.
pub struct Chart {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub series: Vec<Series>,
}

/// Colours for successive series (the last, near-black, is kept for markers).
pub const PALETTE: [RGBColor; 9] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(23, 190, 207),
    RGBColor(23, 23, 23),
];

/// The marker colour.
pub const MARK: RGBColor = PALETTE[8];

fn fonts() {
    static INIT: Once = Once::new();
    INIT.call_once(|| {
        // Registration can only fail on a malformed font, and the bytes are DejaVu's.
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, dejavu::sans::regular());
        let _ = plotters::style::register_font("sans-serif", FontStyle::Bold, dejavu::sans::bold());
    });
}

fn bounds(chart: &Chart) -> ((f64, f64), (f64, f64)) {
    let pts = chart.series.iter().flat_map(|s| s.points.iter()).filter(|(x, y)| x.is_finite() && y.is_finite());
    let (mut x0, mut x1, mut y0, mut y1) = (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
    for &(x, y) in pts {
        x0 = x0.min(x);
        x1 = x1.max(x);
        y0 = y0.min(y);
        y1 = y1.max(y);
    }
    if !x0.is_finite() {
        return ((0.0, 1.0), (0.0, 1.0));
    }
    let pad = |a: f64, b: f64| {
        let d = if b > a { 0.05 * (b - a) } else { 0.5 * a.abs().max(1e-12) };
        (a - d, b + d)
    };
    (pad(x0, x1), pad(y0, y1))
}

/// Axis ranges plotters can draw: finite, with a finite span (the tick search of a
/// range near ±f64::MAX never ends).
fn drawable(what: &str, lo: f64, hi: f64) -> Result<()> {
    if lo.is_finite() && hi.is_finite() && (hi - lo).is_finite() && hi - lo < 1e300 {
        Ok(())
    } else {
        Err(PlotError::Range { what: what.to_owned(), lo, hi })
    }
}

fn draw<DB: DrawingBackend>(root: DrawingArea<DB, Shift>, chart: &Chart) -> Result<()> {
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| PlotError::Draw { path: PathBuf::new(), msg: drawing(e) };
    root.fill(&WHITE).map_err(err)?;
    let ((x0, x1), (y0, y1)) = bounds(chart);
    drawable(&chart.x_label, x0, x1)?;
    drawable(&chart.y_label, y0, y1)?;
    let mut c = ChartBuilder::on(&root)
        .caption(&chart.title, ("sans-serif", 22))
        .margin(12)
        .x_label_area_size(48)
        .y_label_area_size(72)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(err)?;
    c.configure_mesh()
        .x_desc(&chart.x_label)
        .y_desc(&chart.y_label)
        .label_style(("sans-serif", 14))
        .axis_desc_style(("sans-serif", 16))
        .draw()
        .map_err(err)?;
    for s in &chart.series {
        let color = s.color;
        let pts = s.points.iter().copied().filter(|(x, y)| x.is_finite() && y.is_finite());
        let anno = match s.style {
            Style::Line => c.draw_series(LineSeries::new(pts, color.stroke_width(2))).map_err(err)?,
            Style::Points => c.draw_series(pts.map(|p| Circle::new(p, 2, color.filled()))).map_err(err)?,
        };
        if !s.name.is_empty() {
            anno.label(s.name.clone())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], color.stroke_width(3)));
        }
    }
    if chart.series.iter().any(|s| !s.name.is_empty()) {
        c.configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", 14))
            .draw()
            .map_err(err)?;
    }
    root.present().map_err(err)?;
    Ok(())
}

/// Write `stem.svg` and `stem.png`.
pub fn write(stem: &Path, chart: &Chart) -> Result<()> {
    fonts();
    // Append (not replace) the extension: stems may contain dots ("dogfish_0.71").
    let svg = std::path::PathBuf::from(format!("{}.svg", stem.display()));
    let png = std::path::PathBuf::from(format!("{}.png", stem.display()));
    draw(SVGBackend::new(&svg, (900, 600)).into_drawing_area(), chart).map_err(at(&svg))?;
    draw(BitMapBackend::new(&png, (900, 600)).into_drawing_area(), chart).map_err(at(&png))?;
    Ok(())
}

/// A colour from a perceptual ramp (dark blue → teal → yellow) for `t ∈ [0, 1]`.
fn ramp(t: f64) -> RGBColor {
    const STOPS: [(f64, f64, f64); 5] =
        [(68.0, 1.0, 84.0), (59.0, 82.0, 139.0), (33.0, 145.0, 140.0), (94.0, 201.0, 98.0), (253.0, 231.0, 37.0)];
    let t = t.clamp(0.0, 1.0) * (STOPS.len() - 1) as f64;
    let i = (t.floor() as usize).min(STOPS.len() - 2);
    let f = t - i as f64;
    let (a, b) = (STOPS[i], STOPS[i + 1]);
    let mix = |x: f64, y: f64| (x + (y - x) * f).round() as u8;
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

fn unique_sorted(v: impl Iterator<Item = f64>) -> Vec<f64> {
    let mut u: Vec<f64> = v.collect();
    u.sort_by(f64::total_cmp);
    u.dedup();
    u
}

/// Cell edges around sorted centres (half-way between neighbours).
fn edges(c: &[f64]) -> Vec<f64> {
    let n = c.len();
    if n == 1 {
        return vec![c[0] - 0.5, c[0] + 0.5];
    }
    let mut e = vec![c[0] - 0.5 * (c[1] - c[0])];
    e.extend(c.windows(2).map(|w| 0.5 * (w[0] + w[1])));
    e.push(c[n - 1] + 0.5 * (c[n - 1] - c[n - 2]));
    e
}

fn draw_heatmap<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    title: &str,
    x_label: &str,
    y_label: &str,
    cells: &[(f64, f64, Option<f64>)],
) -> Result<()> {
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| PlotError::Draw { path: PathBuf::new(), msg: drawing(e) };
    root.fill(&WHITE).map_err(err)?;
    let xs = unique_sorted(cells.iter().map(|c| c.0));
    let ys = unique_sorted(cells.iter().map(|c| c.1));
    let (xe, ye) = (edges(&xs), edges(&ys));
    let vals: Vec<f64> = cells.iter().filter_map(|c| c.2).filter(|v| v.is_finite()).collect();
    let (lo, hi) = vals.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| (a.min(v), b.max(v)));
    let span = if hi > lo { hi - lo } else { 1.0 };
    drawable(title, xe[0], xe[xe.len() - 1])?;
    drawable(title, ye[0], ye[ye.len() - 1])?;
    if !vals.is_empty() {
        drawable(title, lo, lo + span)?;
    }
    let (plot_area, bar) = root.split_horizontally(780);
    let mut c = ChartBuilder::on(&plot_area)
        .caption(title, ("sans-serif", 22))
        .margin(12)
        .x_label_area_size(48)
        .y_label_area_size(72)
        .build_cartesian_2d(xe[0]..xe[xe.len() - 1], ye[0]..ye[ye.len() - 1])
        .map_err(err)?;
    c.configure_mesh()
        .disable_mesh()
        .x_desc(x_label)
        .y_desc(y_label)
        .label_style(("sans-serif", 14))
        .axis_desc_style(("sans-serif", 16))
        .draw()
        .map_err(err)?;
    c.draw_series(cells.iter().map(|&(x, y, v)| {
        let i = xs.partition_point(|&u| u < x);
        let j = ys.partition_point(|&u| u < y);
        let color = match v {
            Some(v) if v.is_finite() => ramp((v - lo) / span).filled(),
            _ => RGBColor(200, 200, 200).filled(),
        };
        Rectangle::new([(xe[i], ye[j]), (xe[i + 1], ye[j + 1])], color)
    }))
    .map_err(err)?;
    // Colour bar with its range.
    let mut b = ChartBuilder::on(&bar)
        .margin_top(52)
        .margin_bottom(60)
        .margin_right(8)
        .y_label_area_size(56)
        .build_cartesian_2d(0.0..1.0, lo..(lo + span))
        .map_err(err)?;
    b.configure_mesh().disable_mesh().disable_x_axis().label_style(("sans-serif", 12)).draw().map_err(err)?;
    b.draw_series((0..100).map(|k| {
        let (v0, v1) = (lo + span * k as f64 / 100.0, lo + span * (k + 1) as f64 / 100.0);
        Rectangle::new([(0.0, v0), (1.0, v1)], ramp(k as f64 / 99.0).filled())
    }))
    .map_err(err)?;
    root.present().map_err(err)?;
    Ok(())
}

/// A heat map of `(x, y, value)` cells on a grid; missing values are grey.
pub fn heatmap(
    stem: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    cells: &[(f64, f64, Option<f64>)],
) -> Result<()> {
    fonts();
    let svg = std::path::PathBuf::from(format!("{}.svg", stem.display()));
    let png = std::path::PathBuf::from(format!("{}.png", stem.display()));
    draw_heatmap(SVGBackend::new(&svg, (900, 600)).into_drawing_area(), title, x_label, y_label, cells)
        .map_err(at(&svg))?;
    draw_heatmap(BitMapBackend::new(&png, (900, 600)).into_drawing_area(), title, x_label, y_label, cells)
        .map_err(at(&png))?;
    Ok(())
}
