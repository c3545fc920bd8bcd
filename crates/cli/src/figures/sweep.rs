//! `hillfit sweep` figures: heat maps of power and efficiency over phase × duty, and
//! L&W Fig. 7's best-phase curves.

use std::path::Path;

use hillfit_study::optima::{Block, Optimum, Point};

use hillfit_plot::{Chart, HeatMap, PALETTE, Result, Scale, Series, Style, heatmap, write};

/// Share of the largest energy below which a condition's efficiency is not shown: `W/E`
/// of a run that hardly spent energy is noise (−406 at 5 Hz with `E` = 1.2e-4).
pub const NEGLIGIBLE_ENERGY: f64 = 0.01;

/// Heat maps (power on a diverging scale with its zero contour; efficiency where it is
/// meaningful) with the best phase per duty and the maximum marked, and Fig. 7-style
/// curves, from the rows of a sweep, into `dir`.
pub fn plots(dir: &Path, points: &[Point], blocks: &[Block], freqs: &[f64]) -> Result<()> {
    for &f in freqs {
        heatmaps(dir, f, points, blocks)?;
    }
    fig7(dir, blocks, freqs)
}

/// A title's note when the optimum `star` lies on the grid's edge (the lowest or highest
/// phase or duty swept): the true optimum may lie beyond it.
fn on_edge(star: Option<(f64, f64)>, pts: &[&Point]) -> &'static str {
    let Some((phase, duty)) = star else { return "" };
    let ext = |v: &dyn Fn(&Point) -> f64| {
        pts.iter().map(|p| v(p)).fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| (a.min(x), b.max(x)))
    };
    let ((p0, p1), (d0, d1)) = (ext(&|p| p.phase), ext(&|p| p.duty));
    if phase == p0 || phase == p1 || duty == d0 || duty == d1 {
        " (optimum on the grid's edge: widen the grid)"
    } else {
        ""
    }
}

fn heatmaps(dir: &Path, f: f64, points: &[Point], blocks: &[Block]) -> Result<()> {
    let pts: Vec<&Point> = points.iter().filter(|p| p.frequency == f).collect();
    let here: Vec<&Block> = blocks.iter().filter(|b| b.frequency == f).collect();
    let marks = |pick: fn(&Optimum) -> Option<f64>| -> Vec<(f64, f64)> {
        here.iter().filter_map(|b| pick(&b.optimum).map(|ph| (ph, b.duty))).collect()
    };
    let best = |v: &dyn Fn(&Point) -> Option<f64>| {
        pts.iter().filter_map(|p| v(p).map(|x| (x, (p.phase, p.duty)))).max_by(|a, b| a.0.total_cmp(&b.0))
    };
    let lo = pts.iter().map(|p| p.power).fold(0.0, f64::min);
    let hi = pts.iter().map(|p| p.power).fold(0.0, f64::max);
    let cells: Vec<(f64, f64, Option<f64>)> = pts.iter().map(|p| (p.phase, p.duty, Some(p.power))).collect();
    let star = best(&|p| Some(p.power)).map(|b| b.1);
    heatmap(
        &dir.join(format!("heatmap_power_{f}Hz")),
        &HeatMap {
            title: &format!("Power at {f} Hz{}", on_edge(star, &pts)),
            x_label: "Phase (% of cycle)",
            y_label: "Duty (fraction of cycle)",
            value_label: "Power (P0·L0/s)",
            cells: &cells,
            scale: Scale::Diverging { lo, hi },
            mask_label: "no result",
            marks: &marks(|o| o.best_power.map(|b| b.0)),
            star,
        },
    )?;
    let e_max = pts.iter().map(|p| p.energy).fold(0.0, f64::max);
    let shown = |p: &Point| p.efficiency.filter(|_| p.work > 0.0 && p.energy > NEGLIGIBLE_ENERGY * e_max);
    let cells: Vec<(f64, f64, Option<f64>)> = pts.iter().map(|p| (p.phase, p.duty, shown(p))).collect();
    let hi = pts.iter().filter_map(|p| shown(p)).fold(0.0, f64::max);
    let star = best(&|p| shown(p)).map(|b| b.1);
    heatmap(
        &dir.join(format!("heatmap_efficiency_{f}Hz")),
        &HeatMap {
            title: &format!("Efficiency at {f} Hz{}", on_edge(star, &pts)),
            x_label: "Phase (% of cycle)",
            y_label: "Duty (fraction of cycle)",
            value_label: "Efficiency (W/E)",
            cells: &cells,
            scale: Scale::Sequential { lo: 0.0, hi },
            mask_label: "undefined: work <= 0 or energy < 1 % of max",
            marks: &marks(|o| o.best_eff.map(|b| b.0)),
            star,
        },
    )
}

/// Fig. 7: at each duty, the best phase; one line per frequency.
fn fig7(dir: &Path, blocks: &[Block], freqs: &[f64]) -> Result<()> {
    let mut power = Vec::new();
    let mut eff = Vec::new();
    for (k, &f) in freqs.iter().enumerate() {
        let mut by_duty: Vec<(f64, Optimum)> =
            blocks.iter().filter(|b| b.frequency == f).map(|b| (b.duty, b.optimum)).collect();
        by_duty.sort_by(|a, b| a.0.total_cmp(&b.0));
        let color = PALETTE[k % (PALETTE.len() - 1)];
        power.push(Series {
            name: format!("{f} Hz"),
            points: by_duty.iter().filter_map(|(d, m)| m.best_power.map(|(_, p, _)| (*d, p))).collect(),
            style: Style::Line,
            color,
        });
        eff.push(Series {
            name: format!("{f} Hz"),
            points: by_duty.iter().filter_map(|(d, m)| m.best_eff.map(|(_, e, _)| (*d, e))).collect(),
            style: Style::Line,
            color,
        });
    }
    write(
        &dir.join("fig7_power"),
        &Chart {
            title: "Maximum power against duty (best phase)".into(),
            x_label: "Duty (fraction of cycle)".into(),
            y_label: "Power (P0·L0/s)".into(),
            series: power,
        },
    )?;
    write(
        &dir.join("fig7_efficiency"),
        &Chart {
            title: "Maximum efficiency against duty (best phase)".into(),
            x_label: "Duty (fraction of cycle)".into(),
            y_label: "Efficiency (W/E)".into(),
            series: eff,
        },
    )
}

/// A ramp sweep's force–velocity figure (MODEL.md §12), into `dir/force_velocity`:
/// `ramp_force` against the imposed `ramp_velocity` (per pulse frequency when several),
/// from `(stim_frequency, ramp_velocity, ramp_force)` rows, with the steady
/// `Act·f(v/Vmax)` at the plateau `Act` beside it, `(stim_frequency, curve)`.
pub fn force_velocity(dir: &Path, rows: &[(f64, f64, f64)], steady: &[(f64, Vec<(f64, f64)>)]) -> Result<()> {
    let mut stims: Vec<f64> = rows.iter().map(|r| r.0).collect();
    stims.sort_by(f64::total_cmp);
    stims.dedup();
    let several = stims.len() > 1;
    let mut series = Vec::new();
    for (k, &s) in stims.iter().enumerate() {
        let mut here: Vec<&(f64, f64, f64)> = rows.iter().filter(|r| r.0 == s).collect();
        here.sort_by(|a, b| a.1.total_cmp(&b.1));
        let at = if several { format!(" at {s} Hz") } else { String::new() };
        let color = PALETTE[(2 * k) % (PALETTE.len() - 1)];
        series.push(Series {
            name: format!("force at the ramp's end{at}"),
            points: here.iter().map(|r| (r.1, r.2)).collect(),
            style: Style::Points,
            color,
        });
        series.push(Series {
            name: String::new(),
            points: here.iter().map(|r| (r.1, r.2)).collect(),
            style: Style::Line,
            color,
        });
        series.push(Series {
            name: format!("Act·f(v/Vmax){at}"),
            points: steady.iter().find(|c| c.0 == s).map(|c| c.1.clone()).unwrap_or_default(),
            style: Style::Line,
            color: PALETTE[(2 * k + 1) % (PALETTE.len() - 1)],
        });
    }
    write(
        &dir.join("force_velocity"),
        &Chart {
            title: "Isovelocity ramps: force against imposed velocity".into(),
            x_label: "Ramp velocity v_r (L0/s, shortening positive)".into(),
            y_label: "Force (P0)".into(),
            series,
        },
    )
}
