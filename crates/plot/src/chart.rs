//! Line and point charts.

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::{AXIS, DRAWN, LEGEND, LINE, Result, TICKS, TITLE, drawable, drawing, px, pxi, tick};

/// How a series is drawn.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Style {
    Line,
    Points,
    /// A line with arrowheads showing the direction of travel (work loops).
    Arrows,
}

/// One named series of `(x, y)` points (an empty name keeps it out of the legend).
pub struct Series {
    pub name: String,
    pub points: Vec<(f64, f64)>,
    pub style: Style,
    pub color: RGBColor,
}

/// A shaded band over an interval of x, full height (e.g. where force is negative).
pub struct Span {
    pub name: String,
    pub from: f64,
    pub to: f64,
    pub color: RGBColor,
}

/// A two-axis chart; labels carry units.
pub struct Chart {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub series: Vec<Series>,
}

impl Chart {
    /// The chart with shaded spans drawn under the series.
    pub fn with_spans(self, spans: Vec<Span>) -> SpannedChart {
        SpannedChart { chart: self, spans }
    }
}

/// A chart with shaded x-intervals.
pub struct SpannedChart {
    chart: Chart,
    spans: Vec<Span>,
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

/// The corner of the plot with the fewest data points, for the legend (ties in the
/// order upper right, upper left, lower right, lower left), and whether it holds none
/// (else the legend goes beside the plot, where it covers nothing).
/// `(bw, bh)` is the legend box's size as a fraction of the plot's width and height.
fn emptiest_corner(
    chart: &Chart,
    (x0, x1): (f64, f64),
    (y0, y1): (f64, f64),
    (bw, bh): (f64, f64),
) -> (SeriesLabelPosition, bool) {
    let mut count = [0usize; 4];
    for &(x, y) in chart.series.iter().flat_map(|s| s.points.iter()) {
        let (u, v) = ((x - x0) / (x1 - x0), (y - y0) / (y1 - y0));
        let (left, right, low, high) = (u < bw + 0.02, u > 0.98 - bw, v < bh + 0.03, v > 0.97 - bh);
        for (k, hit) in [high && right, high && left, low && right, low && left].into_iter().enumerate() {
            count[k] += hit as usize;
        }
    }
    let best = (0..4).min_by_key(|&k| (count[k], k)).unwrap_or(0);
    let at = match best {
        0 => SeriesLabelPosition::UpperRight,
        1 => SeriesLabelPosition::UpperLeft,
        2 => SeriesLabelPosition::LowerRight,
        _ => SeriesLabelPosition::LowerLeft,
    };
    (at, count[best] == 0)
}

/// How a legend entry's swatch looks.
#[derive(Clone, Copy)]
enum Swatch {
    /// A pale box (a shaded span).
    Span,
    /// A solid box (a bar).
    Bar,
    /// The series' line or marker.
    Series(Style),
}

/// A legend entry drawn beside the plot: its name, colour and swatch.
type Entry = (String, RGBColor, Swatch);

/// The legend entries of a chart (spans first), named series only.
fn entries(chart: &Chart, spans: &[Span]) -> Vec<Entry> {
    let mut v: Vec<Entry> =
        spans.iter().filter(|s| !s.name.is_empty()).map(|s| (s.name.clone(), s.color, Swatch::Span)).collect();
    v.extend(
        chart.series.iter().filter(|s| !s.name.is_empty()).map(|s| (s.name.clone(), s.color, Swatch::Series(s.style))),
    );
    v
}

/// Width of a legend column beside the plot for `entries` (DejaVu's average advance is
/// about 0.55 em), in drawing units.
fn legend_width(entries: &[Entry]) -> u32 {
    let longest = entries.iter().map(|e| e.0.chars().count()).max().unwrap_or(0) as f64;
    (longest * 0.52 * LEGEND as f64) as u32 + px(48)
}

/// The legend in its own column `area`, from the top.
fn side_legend<DB: DrawingBackend<ErrorType: 'static>>(area: &DrawingArea<DB, Shift>, entries: &[Entry]) -> Result<()> {
    let style = ("sans-serif", LEGEND).into_font();
    for (k, (name, color, how)) in entries.iter().enumerate() {
        let y = pxi(70) + k as i32 * pxi(28);
        let (x, c) = (pxi(6), *color);
        match how {
            Swatch::Span => {
                area.draw(&Rectangle::new([(x, y - pxi(6)), (x + pxi(18), y + pxi(6))], c.mix(0.3).filled()))
            }
            Swatch::Bar => area.draw(&Rectangle::new([(x, y - pxi(7)), (x + pxi(18), y + pxi(7))], c.filled())),
            Swatch::Series(Style::Points) => area.draw(&Circle::new((x + pxi(10), y), px(4), c.filled())),
            Swatch::Series(_) => {
                area.draw(&PathElement::new(vec![(x, y), (x + pxi(20), y)], c.stroke_width(LINE + px(1))))
            }
        }
        .map_err(drawing)?;
        area.draw(&Text::new(name.clone(), (x + pxi(28), y - pxi(9)), style.clone())).map_err(drawing)?;
    }
    Ok(())
}

/// Arrowheads along a path, about every twelfth of its length, pointing the way it runs.
fn arrowheads(points: &[(f64, f64)], sx: f64, sy: f64) -> Vec<[(f64, f64); 3]> {
    let len: f64 = points.windows(2).map(|w| ((w[1].0 - w[0].0) / sx).hypot((w[1].1 - w[0].1) / sy)).sum();
    if len.is_nan() || len <= 0.0 {
        return Vec::new();
    }
    let every = len / 12.0;
    let (mut acc, mut out) = (0.5 * every, Vec::new());
    for w in points.windows(2) {
        let (dx, dy) = ((w[1].0 - w[0].0) / sx, (w[1].1 - w[0].1) / sy);
        let d = dx.hypot(dy);
        acc += d;
        if acc >= every && d > 0.0 {
            acc = 0.0;
            let (ux, uy) = (dx / d, dy / d);
            let (hx, hy, w2) = (0.025, 0.025, 0.012);
            let tip = w[1];
            let back = |s: f64| (tip.0 - (ux * hx - s * uy * w2) * sx, tip.1 - (uy * hy + s * ux * w2) * sy);
            out.push([tip, back(1.0), back(-1.0)]);
        }
    }
    out
}

fn draw<DB: DrawingBackend<ErrorType: 'static>>(
    root: DrawingArea<DB, Shift>,
    chart: &Chart,
    spans: &[crate::chart::Span],
) -> Result<()> {
    root.fill(&WHITE).map_err(drawing)?;
    // The title over the whole figure (a legend beside the plot does not push it off).
    let root = if chart.title.is_empty() {
        root
    } else {
        root.titled(&chart.title, ("sans-serif", TITLE)).map_err(drawing)?
    };
    let ((x0, x1), (y0, y1)) = bounds(chart);
    drawable(&chart.x_label, x0, x1)?;
    drawable(&chart.y_label, y0, y1)?;
    let legend = entries(chart, spans);
    // The legend box in the plot, as fractions of the plot area (about the drawing less
    // its label areas and margins).
    let box_frac =
        (legend_width(&legend) as f64 / (DRAWN.0 - px(130)) as f64, (legend.len() as f64 * 28.0 + 24.0) / 560.0);
    let (corner, empty) = emptiest_corner(chart, (x0, x1), (y0, y1), box_frac);
    // Where every corner holds data, the legend stands beside the plot.
    let beside = !legend.is_empty() && !empty;
    let (w, _) = root.dim_in_pixel();
    let (plot_area, side) = if beside {
        let lw = legend_width(&legend).min(w / 3);
        root.split_horizontally((w - lw) as i32)
    } else {
        root.split_horizontally(w as i32)
    };
    let mut c = ChartBuilder::on(&plot_area)
        .margin(px(14))
        .x_label_area_size(px(60))
        .y_label_area_size(px(90))
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(drawing)?;
    let (xs, ys) = (x1 - x0, y1 - y0);
    // An axis of whole numbers (trials, cycles) is labelled at whole numbers only.
    let whole = chart.series.iter().flat_map(|s| &s.points).all(|p| p.0.fract() == 0.0) && xs <= 60.0;
    let x_tick = |v: &f64| if whole && v.fract() != 0.0 { String::new() } else { tick(*v, xs) };
    let y_tick = |v: &f64| tick(*v, ys);
    let mut mesh = c.configure_mesh();
    mesh.x_desc(&chart.x_label).y_desc(&chart.y_label).x_label_formatter(&x_tick).y_label_formatter(&y_tick);
    house_style(&mut mesh).draw().map_err(drawing)?;
    for s in spans {
        let color = s.color;
        let a = c
            .draw_series(std::iter::once(Rectangle::new([(s.from, y0), (s.to, y1)], color.mix(0.18).filled())))
            .map_err(drawing)?;
        if !s.name.is_empty() && !beside {
            a.label(s.name.clone()).legend(move |(x, y)| {
                Rectangle::new([(x, y - pxi(6)), (x + pxi(18), y + pxi(6))], color.mix(0.3).filled())
            });
        }
    }
    for s in &chart.series {
        let color = s.color;
        let pts: Vec<(f64, f64)> = s.points.iter().copied().filter(|(x, y)| x.is_finite() && y.is_finite()).collect();
        let anno = match s.style {
            Style::Line | Style::Arrows => {
                if s.style == Style::Arrows {
                    c.draw_series(
                        arrowheads(&pts, xs, ys).into_iter().map(|t| Polygon::new(t.to_vec(), color.filled())),
                    )
                    .map_err(drawing)?;
                }
                c.draw_series(LineSeries::new(pts.iter().copied(), color.stroke_width(LINE))).map_err(drawing)?
            }
            Style::Points => {
                c.draw_series(pts.iter().map(|&p| Circle::new(p, px(3), color.filled()))).map_err(drawing)?
            }
        };
        if !s.name.is_empty() && !beside {
            let points = s.style == Style::Points;
            anno.label(s.name.clone()).legend(move |(x, y)| -> DynElement<'static, DB, (i32, i32)> {
                if points {
                    Circle::new((x + pxi(10), y), px(4), color.filled()).into_dyn()
                } else {
                    PathElement::new(vec![(x, y), (x + pxi(20), y)], color.stroke_width(LINE + px(1))).into_dyn()
                }
            });
        }
    }
    if beside {
        side_legend(&side, &legend)?;
    } else if !legend.is_empty() {
        c.configure_series_labels()
            .position(corner)
            .background_style(WHITE.mix(0.9))
            .border_style(RGBColor(160, 160, 160).stroke_width(px(1)))
            .margin(px(10))
            .legend_area_size(px(30))
            .label_font(("sans-serif", LEGEND))
            .draw()
            .map_err(drawing)?;
    }
    // The backend closes the drawing when it is dropped (after every panel is drawn).
    Ok(())
}

/// A bar chart over named categories (parameters, trials in run order): in each
/// category one bar per group, side by side; a missing value draws no bar.
pub struct Bars {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub categories: Vec<String>,
    /// `(name, colour, one value per category)`; names go to the legend (beside the
    /// plot) when there are several groups.
    pub groups: Vec<(String, RGBColor, Vec<Option<f64>>)>,
}

fn draw_bars<DB: DrawingBackend<ErrorType: 'static>>(root: DrawingArea<DB, Shift>, b: &Bars) -> Result<()> {
    root.fill(&WHITE).map_err(drawing)?;
    let root = root.titled(&b.title, ("sans-serif", TITLE)).map_err(drawing)?;
    let vals = b.groups.iter().flat_map(|g| g.2.iter().flatten().copied()).filter(|v| v.is_finite());
    let (lo, hi) = vals.fold((0.0f64, 0.0f64), |(a, c), v| (a.min(v), c.max(v)));
    let (lo, hi) = if hi > lo {
        (lo - 0.05 * (hi - lo) * f64::from(u8::from(lo < 0.0)), hi + 0.08 * (hi - lo))
    } else {
        (0.0, 1.0)
    };
    drawable(&b.y_label, lo, hi)?;
    let n = b.categories.len().max(1) as f64;
    let legend: Vec<Entry> = if b.groups.len() > 1 {
        b.groups.iter().map(|g| (g.0.clone(), g.1, Swatch::Bar)).collect()
    } else {
        Vec::new()
    };
    let (w, _) = root.dim_in_pixel();
    let lw = if legend.is_empty() { 0 } else { legend_width(&legend).min(w / 3) };
    let (plot_area, side) = root.split_horizontally((w - lw) as i32);
    // Long category names lie in a taller label area.
    let longest = b.categories.iter().map(|c| c.chars().count()).max().unwrap_or(0);
    let every = (b.categories.len() / 24).max(1);
    let mut c = ChartBuilder::on(&plot_area)
        .margin(px(14))
        .x_label_area_size(px(84))
        .y_label_area_size(px(90))
        .build_cartesian_2d(0.0..n, lo..hi)
        .map_err(drawing)?;
    let ys = hi - lo;
    let y_tick = |v: &f64| tick(*v, ys);
    let mut mesh = c.configure_mesh();
    mesh.disable_x_mesh().x_labels(0).x_desc(&b.x_label).y_desc(&b.y_label).y_label_formatter(&y_tick);
    house_style(&mut mesh).draw().map_err(drawing)?;
    let g = b.groups.len().max(1) as f64;
    for (k, (_, colour, values)) in b.groups.iter().enumerate() {
        let colour = *colour;
        c.draw_series(values.iter().enumerate().filter_map(|(i, v)| {
            let v = (*v).filter(|v| v.is_finite())?;
            let left = i as f64 + 0.1 + 0.8 * k as f64 / g;
            Some(Rectangle::new([(left, 0.0), (left + 0.8 / g, v)], colour.filled()))
        }))
        .map_err(drawing)?;
    }
    // Category names under their bars (every few when there are many).
    let size = if longest > 14 || b.categories.len() > 8 { TICKS - px(4) } else { TICKS };
    let style =
        ("sans-serif", size).into_font().into_text_style(&plot_area).pos(plotters::style::text_anchor::Pos::new(
            plotters::style::text_anchor::HPos::Center,
            plotters::style::text_anchor::VPos::Top,
        ));
    for (i, name) in b.categories.iter().enumerate().filter(|(i, _)| i % every == 0) {
        let (x, y) = c.backend_coord(&(i as f64 + 0.5, lo));
        plot_area.draw(&Text::new(name.clone(), (x, y + pxi(8)), style.clone())).map_err(drawing)?;
    }
    if !legend.is_empty() {
        side_legend(&side, &legend)?;
    }
    // The backend closes the drawing when it is dropped (after every panel is drawn).
    Ok(())
}

/// Write a bar chart as `stem.svg`, `.png`, `.pdf` ([`crate::formats`]).
pub fn bars(stem: &Path, b: &Bars) -> Result<()> {
    crate::output::emit(stem, |area| draw_bars(area, b))
}

/// Write `top` over a smaller `bottom` panel sharing its width (e.g. a trace and its
/// residuals), as `stem.svg`, `.png`, `.pdf`.
pub fn write_stacked(stem: &Path, top: &Chart, bottom: &Chart) -> Result<()> {
    crate::output::emit(stem, |area| {
        area.fill(&WHITE).map_err(drawing)?;
        let (_, h) = area.dim_in_pixel();
        let (a, b) = area.split_vertically((h as f64 * 0.68) as i32);
        draw(a, top, &[])?;
        draw(b, bottom, &[])
    })
}

/// Write the chart as `stem.svg`, `.png`, `.pdf` ([`crate::formats`]).
pub fn write(stem: &Path, chart: &Chart) -> Result<()> {
    write_spanned(stem, chart, &[])
}

impl SpannedChart {
    /// Write `stem.svg` and `stem.png`.
    pub fn write(&self, stem: &Path) -> Result<()> {
        write_spanned(stem, &self.chart, &self.spans)
    }
}

fn write_spanned(stem: &Path, chart: &Chart, spans: &[Span]) -> Result<()> {
    crate::output::emit(stem, |area| draw(area, chart, spans))
}

/// The look every chart's mesh shares: tick and axis fonts, grid lines, axes, tick marks.
fn house_style<'m, 'a, 'b, X, Y, DB>(
    mesh: &'m mut plotters::chart::MeshStyle<'a, 'b, X, Y, DB>,
) -> &'m mut plotters::chart::MeshStyle<'a, 'b, X, Y, DB>
where
    X: plotters::coord::ranged1d::Ranged<ValueType = f64>,
    Y: plotters::coord::ranged1d::Ranged<ValueType = f64>,
    DB: DrawingBackend,
{
    mesh.label_style(("sans-serif", TICKS))
        .axis_desc_style(("sans-serif", AXIS))
        .light_line_style(RGBColor(235, 235, 235).stroke_width(px(1)))
        .bold_line_style(RGBColor(215, 215, 215).stroke_width(px(1)))
        .axis_style(BLACK.stroke_width(px(1)))
        .set_all_tick_mark_size(px(5))
}
