//! `hillfit isometric` figures: force against time around a twitch or tetanus with
//! workloopR's timing points marked.

use std::path::Path;

use hillfit_data::isometric::{Kind, Timing, label};

use hillfit_plot::{Chart, PALETTE, Result, Series, Style, write};

/// Force (in `unit`) against time around the contraction of file `id`, with the
/// stimulus, the peak and each set point marked, into `stem`.svg/png.
pub fn kinetics(stem: &Path, id: &str, unit: &str, time: &[f64], force: &[f64], t: &Timing) -> Result<()> {
    let marks: Vec<(String, f64, f64)> = std::iter::once(("stimulus".to_owned(), t.time_stim, t.force_stim))
        .chain(std::iter::once(("peak".to_owned(), t.time_peak, t.force_peak)))
        .chain(
            t.rising
                .iter()
                .filter(|s| s.index.is_some())
                .map(|s| (format!("rising {}%", label(s.percent)), s.time, s.force)),
        )
        .chain(
            t.relaxing
                .iter()
                .filter(|s| s.index.is_some())
                .map(|s| (format!("relaxing {}%", label(s.percent)), s.time, s.force)),
        )
        .collect();
    // A window from a little before the stimulus to well after the last marked point.
    let last = marks.iter().map(|m| m.1).fold(t.time_stim, f64::max);
    let span = (last - t.time_stim).max(1e-3);
    let (t0, t1) = (t.time_stim - 0.3 * span, last + 0.8 * span);
    let trace: Vec<(f64, f64)> =
        time.iter().zip(force).filter(|(x, _)| **x >= t0 && **x <= t1).map(|(x, y)| (*x, *y)).collect();
    let floor = trace.iter().map(|p| p.1).fold(f64::INFINITY, f64::min);
    let tick = 0.012 * (t1 - t0);
    let mut series = vec![Series { name: "force".into(), points: trace, style: Style::Line, color: PALETTE[0] }];
    // Each point: a drop line from the lowest force up to it (in the legend), a short
    // horizontal tick on it, and the sample itself.
    for (k, (name, x, y)) in marks.into_iter().enumerate() {
        let color = PALETTE[1 + k % (PALETTE.len() - 1)];
        let lo = if floor.is_finite() { floor.min(y) } else { y };
        series.push(Series { name, points: vec![(x, lo), (x, y)], style: Style::Line, color });
        series.push(Series {
            name: String::new(),
            points: vec![(x - tick, y), (x + tick, y)],
            style: Style::Line,
            color,
        });
        series.push(Series { name: String::new(), points: vec![(x, y)], style: Style::Points, color });
    }
    let chart = Chart {
        title: format!("{} kinetics: {id}", if t.kind == Kind::Twitch { "Twitch" } else { "Tetanus" }),
        x_label: "Time (s)".into(),
        y_label: format!("Force ({unit})"),
        series,
    };
    write(stem, &chart)
}
