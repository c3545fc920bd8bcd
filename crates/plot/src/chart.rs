//! Line and point charts.

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::{AXIS, LEGEND, LINE, Result, SIZE, TICKS, TITLE, at, drawable, drawing, files, fonts, tick};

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
/// order upper right, upper left, lower right, lower left).
fn emptiest_corner(chart: &Chart, (x0, x1): (f64, f64), (y0, y1): (f64, f64)) -> SeriesLabelPosition {
    let mut count = [0usize; 4];
    for &(x, y) in chart.series.iter().flat_map(|s| s.points.iter()) {
        let (u, v) = ((x - x0) / (x1 - x0), (y - y0) / (y1 - y0));
        let (left, right, low, high) = (u < 0.45, u > 0.55, v < 0.4, v > 0.6);
        for (k, hit) in [high && right, high && left, low && right, low && left].into_iter().enumerate() {
            count[k] += hit as usize;
        }
    }
    let best = (0..4).min_by_key(|&k| (count[k], k)).unwrap_or(0);
    match best {
        0 => SeriesLabelPosition::UpperRight,
        1 => SeriesLabelPosition::UpperLeft,
        2 => SeriesLabelPosition::LowerRight,
        _ => SeriesLabelPosition::LowerLeft,
    }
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
    let ((x0, x1), (y0, y1)) = bounds(chart);
    drawable(&chart.x_label, x0, x1)?;
    drawable(&chart.y_label, y0, y1)?;
    let mut c = ChartBuilder::on(&root)
        .caption(&chart.title, ("sans-serif", TITLE))
        .margin(14)
        .x_label_area_size(60)
        .y_label_area_size(90)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(drawing)?;
    let (xs, ys) = (x1 - x0, y1 - y0);
    c.configure_mesh()
        .x_desc(&chart.x_label)
        .y_desc(&chart.y_label)
        .x_label_formatter(&|v| tick(*v, xs))
        .y_label_formatter(&|v| tick(*v, ys))
        .label_style(("sans-serif", TICKS))
        .axis_desc_style(("sans-serif", AXIS))
        .light_line_style(RGBColor(235, 235, 235))
        .bold_line_style(RGBColor(215, 215, 215))
        .draw()
        .map_err(drawing)?;
    for s in spans {
        let color = s.color;
        let a = c
            .draw_series(std::iter::once(Rectangle::new([(s.from, y0), (s.to, y1)], color.mix(0.18).filled())))
            .map_err(drawing)?;
        if !s.name.is_empty() {
            a.label(s.name.clone())
                .legend(move |(x, y)| Rectangle::new([(x, y - 6), (x + 18, y + 6)], color.mix(0.3).filled()));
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
            Style::Points => c.draw_series(pts.iter().map(|&p| Circle::new(p, 3, color.filled()))).map_err(drawing)?,
        };
        if !s.name.is_empty() {
            anno.label(s.name.clone())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(LINE + 1)));
        }
    }
    if chart.series.iter().any(|s| !s.name.is_empty()) || spans.iter().any(|s| !s.name.is_empty()) {
        c.configure_series_labels()
            .position(emptiest_corner(chart, (x0, x1), (y0, y1)))
            .background_style(WHITE.mix(0.9))
            .border_style(RGBColor(160, 160, 160))
            .label_font(("sans-serif", LEGEND))
            .draw()
            .map_err(drawing)?;
    }
    root.present().map_err(drawing)?;
    Ok(())
}

/// Write `stem.svg` and `stem.png`.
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
    fonts();
    let (svg, png) = files(stem);
    draw(SVGBackend::new(&svg, SIZE).into_drawing_area(), chart, spans).map_err(at(&svg))?;
    draw(BitMapBackend::new(&png, SIZE).into_drawing_area(), chart, spans).map_err(at(&png))?;
    Ok(())
}
