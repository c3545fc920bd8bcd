//! Heat maps over a grid (sweeps: phase × duty), with a colour bar, masked cells, the
//! zero contour of a signed quantity, and marked optima.

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::{AXIS, DRAWN, LEGEND, Result, TICKS, TITLE, drawable, drawing, px, pxi, tick};

/// How values map to colours.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Scale {
    /// A perceptual ramp (dark blue → teal → yellow) over `[lo, hi]`.
    Sequential { lo: f64, hi: f64 },
    /// A diverging ramp for a signed quantity: blue from `lo` (its most negative value)
    /// to white at zero, white to red at `hi` (its largest), each side scaled to its own
    /// extreme so that a small positive region is not washed out by a large negative
    /// one; the zero contour is drawn.
    Diverging { lo: f64, hi: f64 },
}

/// A heat map of `(x, y, value)` cells on a grid. `None` cells are masked (grey) and
/// explained by `mask_label`; `marks` (white dots) and `star` (the global optimum) are
/// drawn on top.
pub struct HeatMap<'a> {
    pub title: &'a str,
    pub x_label: &'a str,
    pub y_label: &'a str,
    /// The colour bar's label, with its unit.
    pub value_label: &'a str,
    pub cells: &'a [(f64, f64, Option<f64>)],
    pub scale: Scale,
    pub mask_label: &'a str,
    pub marks: &'a [(f64, f64)],
    pub star: Option<(f64, f64)>,
}

const MASKED: RGBColor = RGBColor(190, 190, 190);

/// A colour from a perceptual ramp (dark blue → teal → yellow) for `t ∈ [0, 1]`.
fn ramp(t: f64) -> RGBColor {
    const STOPS: [(f64, f64, f64); 5] =
        [(68.0, 1.0, 84.0), (59.0, 82.0, 139.0), (33.0, 145.0, 140.0), (94.0, 201.0, 98.0), (253.0, 231.0, 37.0)];
    mix(&STOPS, t)
}

/// Blue → white → red for `t ∈ [0, 1]` (white at ½).
fn diverging(t: f64) -> RGBColor {
    const STOPS: [(f64, f64, f64); 5] = [
        (33.0, 102.0, 172.0),
        (146.0, 197.0, 222.0),
        (247.0, 247.0, 247.0),
        (244.0, 165.0, 130.0),
        (178.0, 24.0, 43.0),
    ];
    mix(&STOPS, t)
}

fn mix(stops: &[(f64, f64, f64)], t: f64) -> RGBColor {
    let t = if t.is_finite() { t.clamp(0.0, 1.0) } else { 0.5 } * (stops.len() - 1) as f64;
    let i = (t.floor() as usize).min(stops.len() - 2);
    let f = t - i as f64;
    let (a, b) = (stops[i], stops[i + 1]);
    let m = |x: f64, y: f64| (x + (y - x) * f).round() as u8;
    RGBColor(m(a.0, b.0), m(a.1, b.1), m(a.2, b.2))
}

impl Scale {
    fn range(&self) -> (f64, f64) {
        match *self {
            Scale::Sequential { lo, hi } => (lo, if hi > lo { hi } else { lo + 1.0 }),
            Scale::Diverging { lo, hi } => {
                let (lo, hi) = (lo.min(0.0), hi.max(0.0));
                if hi > lo { (lo, hi) } else { (-1.0, 1.0) }
            }
        }
    }

    fn color(&self, v: f64) -> RGBColor {
        let (lo, hi) = self.range();
        match self {
            Scale::Sequential { .. } => ramp((v - lo) / (hi - lo)),
            // Each side of zero to its own extreme: [lo, 0] → [0, ½], [0, hi] → [½, 1].
            Scale::Diverging { .. } => diverging(if v < 0.0 {
                if lo < 0.0 { 0.5 - 0.5 * v / lo } else { 0.5 }
            } else if hi > 0.0 {
                0.5 + 0.5 * v / hi
            } else {
                0.5
            }),
        }
    }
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

/// The edges between neighbouring cells of opposite sign: the zero contour on the grid.
fn zero_contour(grid: &[Vec<Option<f64>>], xe: &[f64], ye: &[f64]) -> Vec<[(f64, f64); 2]> {
    let mut out = Vec::new();
    let sign = |v: Option<f64>| v.map(|v| v > 0.0);
    for j in 0..grid.len() {
        for i in 0..grid[j].len() {
            let here = sign(grid[j][i]);
            if i + 1 < grid[j].len() && here.is_some() && sign(grid[j][i + 1]).is_some() && here != sign(grid[j][i + 1])
            {
                out.push([(xe[i + 1], ye[j]), (xe[i + 1], ye[j + 1])]);
            }
            if j + 1 < grid.len() && here.is_some() && sign(grid[j + 1][i]).is_some() && here != sign(grid[j + 1][i]) {
                out.push([(xe[i], ye[j + 1]), (xe[i + 1], ye[j + 1])]);
            }
        }
    }
    out
}

fn draw<DB: DrawingBackend<ErrorType: 'static>>(root: DrawingArea<DB, Shift>, m: &HeatMap) -> Result<()> {
    root.fill(&WHITE).map_err(drawing)?;
    let xs = unique_sorted(m.cells.iter().map(|c| c.0).filter(|v| v.is_finite()));
    let ys = unique_sorted(m.cells.iter().map(|c| c.1).filter(|v| v.is_finite()));
    if xs.is_empty() || ys.is_empty() {
        return Err(crate::PlotError::Range { what: m.title.to_owned(), lo: f64::NAN, hi: f64::NAN });
    }
    let (xe, ye) = (edges(&xs), edges(&ys));
    let (lo, hi) = m.scale.range();
    drawable(m.title, xe[0], xe[xe.len() - 1])?;
    drawable(m.title, ye[0], ye[ye.len() - 1])?;
    drawable(m.value_label, lo, hi)?;
    let mut grid = vec![vec![None; xs.len()]; ys.len()];
    for &(x, y, v) in m.cells {
        let (i, j) = (xs.partition_point(|&u| u < x), ys.partition_point(|&u| u < y));
        if i < xs.len() && j < ys.len() {
            grid[j][i] = v.filter(|v| v.is_finite());
        }
    }
    let (plot_area, bar) = root.split_horizontally(DRAWN.0 as i32 - pxi(170));
    let mut c = ChartBuilder::on(&plot_area)
        .caption(m.title, ("sans-serif", TITLE))
        .margin(px(14))
        .x_label_area_size(px(60))
        .y_label_area_size(px(90))
        .build_cartesian_2d(xe[0]..xe[xe.len() - 1], ye[0]..ye[ye.len() - 1])
        .map_err(drawing)?;
    let (xspan, yspan) = (xe[xe.len() - 1] - xe[0], ye[ye.len() - 1] - ye[0]);
    c.configure_mesh()
        .disable_mesh()
        .x_desc(m.x_label)
        .y_desc(m.y_label)
        .x_label_formatter(&|v| tick(*v, xspan))
        .y_label_formatter(&|v| tick(*v, yspan))
        .label_style(("sans-serif", TICKS))
        .axis_desc_style(("sans-serif", AXIS))
        .axis_style(BLACK.stroke_width(px(1)))
        .set_all_tick_mark_size(px(5))
        .draw()
        .map_err(drawing)?;
    let cell = |i: usize, j: usize| {
        let color = grid[j][i].map_or(MASKED, |v| m.scale.color(v));
        Rectangle::new([(xe[i], ye[j]), (xe[i + 1], ye[j + 1])], color.filled())
    };
    c.draw_series((0..ys.len()).flat_map(|j| (0..xs.len()).map(move |i| (i, j))).map(|(i, j)| cell(i, j)))
        .map_err(drawing)?;
    if matches!(m.scale, Scale::Diverging { .. }) {
        c.draw_series(
            zero_contour(&grid, &xe, &ye).into_iter().map(|s| PathElement::new(s.to_vec(), BLACK.stroke_width(px(2)))),
        )
        .map_err(drawing)?;
    }
    c.draw_series(m.marks.iter().map(|&p| Circle::new(p, px(4), WHITE.filled()))).map_err(drawing)?;
    c.draw_series(m.marks.iter().map(|&p| Circle::new(p, px(4), BLACK.stroke_width(px(1))))).map_err(drawing)?;
    if let Some(p) = m.star {
        c.draw_series([
            Cross::new(p, px(9), BLACK.stroke_width(px(4))),
            Cross::new(p, px(8), WHITE.stroke_width(px(2))),
        ])
        .map_err(drawing)?;
    }
    colour_bar(&bar, m, lo, hi)?;
    // The backend closes the drawing when it is dropped (after every panel is drawn).
    Ok(())
}

fn colour_bar<DB: DrawingBackend<ErrorType: 'static>>(
    bar: &DrawingArea<DB, Shift>,
    m: &HeatMap,
    lo: f64,
    hi: f64,
) -> Result<()> {
    // A diverging bar runs in colour position t ∈ [0, 1], zero at its middle, each half
    // labelled in its side's values; a sequential one in value.
    let diverging = matches!(m.scale, Scale::Diverging { .. });
    let (b0, b1) = if diverging { (0.0, 1.0) } else { (lo, hi) };
    let value = |t: f64| {
        if !diverging {
            t
        } else if t < 0.5 {
            (0.5 - t) * 2.0 * lo
        } else {
            (t - 0.5) * 2.0 * hi
        }
    };
    let mut b = ChartBuilder::on(bar)
        .margin_top(px(60))
        .margin_bottom(px(150))
        .margin_right(px(10))
        .y_label_area_size(px(80))
        .build_cartesian_2d(0.0..1.0, b0..b1)
        .map_err(drawing)?;
    let span = hi - lo;
    b.configure_mesh()
        .disable_mesh()
        .disable_x_axis()
        .y_desc(m.value_label)
        .y_label_formatter(&|t| tick(value(*t), if diverging { lo.abs().max(hi) } else { span }))
        .label_style(("sans-serif", TICKS - px(2)))
        .axis_desc_style(("sans-serif", TICKS - px(2)))
        .axis_style(BLACK.stroke_width(px(1)))
        .set_all_tick_mark_size(px(5))
        .draw()
        .map_err(drawing)?;
    b.draw_series((0..100).map(|k| {
        let (t0, t1) = (b0 + (b1 - b0) * k as f64 / 100.0, b0 + (b1 - b0) * (k + 1) as f64 / 100.0);
        Rectangle::new([(0.0, t0), (1.0, t1)], m.scale.color(value(0.5 * (t0 + t1))).filled())
    }))
    .map_err(drawing)?;
    // What grey, dots and the cross mean, under the bar.
    let (w, h) = bar.dim_in_pixel();
    let style = ("sans-serif", LEGEND - px(3)).into_font();
    let y0 = h as i32 - pxi(135);
    bar.draw(&Rectangle::new([(pxi(10), y0), (pxi(26), y0 + pxi(16))], MASKED.filled())).map_err(drawing)?;
    let mut line = 0;
    for chunk in wrap(m.mask_label, 16) {
        bar.draw(&Text::new(chunk, (pxi(32), y0 + pxi(1 + 18 * line)), style.clone())).map_err(drawing)?;
        line += 1;
    }
    if !m.marks.is_empty() {
        let y = y0 + pxi(18 * line + 10);
        bar.draw(&Circle::new((pxi(18), y + pxi(7)), px(4), BLACK.stroke_width(px(1)))).map_err(drawing)?;
        bar.draw(&Text::new("best phase", (pxi(32), y), style.clone())).map_err(drawing)?;
        line += 1;
    }
    if m.star.is_some() {
        let y = y0 + pxi(18 * line + 14);
        bar.draw(&Cross::new((pxi(18), y + pxi(7)), px(6), BLACK.stroke_width(px(3)))).map_err(drawing)?;
        bar.draw(&Text::new("maximum", (pxi(32), y), style)).map_err(drawing)?;
    }
    let _ = w;
    Ok(())
}

/// Words of `text` in lines of at most `width` characters.
fn wrap(text: &str, width: usize) -> Vec<String> {
    let mut lines: Vec<String> = Vec::new();
    for word in text.split_whitespace() {
        match lines.last_mut() {
            Some(l) if l.chars().count() + 1 + word.chars().count() <= width => {
                l.push(' ');
                l.push_str(word);
            }
            _ => lines.push(word.to_owned()),
        }
    }
    lines
}

/// Write `stem.svg` and `stem.png` of a heat map.
pub fn heatmap(stem: &Path, m: &HeatMap) -> Result<()> {
    // Cells meet edge to edge: drawn without antialiasing, no hairline shows between them.
    crate::output::emit_crisp(stem, |area| draw(area, m))
}
