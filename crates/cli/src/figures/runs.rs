//! Figures of single runs: a simulation (force and length against time, the work loop),
//! a measured work loop, an estimate's activation, a fitted trial and a folder of trials.

use std::path::Path;

use hillfit_data::workloop::CycleResult;
use hillfit_inverse::EstimateRow;
use hillfit_inverse::fit::Trial;

use super::safe_name;
use hillfit_plot::{Chart, MARK, PALETTE, Result, Series, Span, Style, write, write_stacked};

/// A simulation sample for the plots: `(t, l_mtu, force, gate)`.
pub type SimSample = (f64, f64, f64, u8);

/// The muscle's scales for figures in SI: `P0` in N, `L0` in mm.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Si {
    pub p0_n: f64,
    pub l0_mm: f64,
}

impl Si {
    /// The factor from P0 and the unit for forces up to `peak` P0: mN below 1 N, else N.
    fn force(&self, peak: f64) -> (f64, &'static str) {
        if (peak * self.p0_n).abs() >= 1.0 { (self.p0_n, "N") } else { (self.p0_n * 1e3, "mN") }
    }
}

/// `simulate --plot`: `time` (force and length against time) and `workloop` (force
/// against length with the gate-open samples marked) in `dir`, from `(t, l_mtu, force,
/// gate)` samples.
/// Forces in mN or N and lengths in mm from the muscle's `si` scales.
pub fn simulation(dir: &Path, name: &str, rows: &[SimSample], pulses: &[f64], si: Si) -> Result<()> {
    let peak = rows.iter().map(|r| r.2.abs()).fold(0.0, f64::max);
    let (fk, fu) = si.force(peak);
    let lk = si.l0_mm;
    let at = |f: &dyn Fn(&SimSample) -> (f64, f64)| rows.iter().map(f).collect::<Vec<_>>();
    let (t0, t1) = (rows.first().map_or(0.0, |r| r.0), rows.last().map_or(0.0, |r| r.0));
    let marks: Vec<(f64, f64)> = pulses.iter().filter(|&&p| p >= t0 && p <= t1).map(|&p| (p, 0.0)).collect();
    // Force over length, each on its own axis and unit.
    write_stacked(
        &dir.join("time"),
        &Chart {
            title: format!("{name}: force and MTU length"),
            x_label: "Time (s)".into(),
            y_label: format!("Force ({fu})"),
            series: vec![
                Series {
                    name: "force".into(),
                    points: at(&|r| (r.0, r.2 * fk)),
                    style: Style::Line,
                    color: PALETTE[1],
                },
                Series { name: "stimulus pulse".into(), points: marks, style: Style::Points, color: MARK },
            ],
        },
        &Chart {
            title: String::new(),
            x_label: "Time (s)".into(),
            y_label: "Length change (mm)".into(),
            series: vec![Series {
                name: String::new(),
                points: at(&|r| (r.0, r.1 * lk)),
                style: Style::Line,
                color: PALETTE[0],
            }],
        },
    )?;
    write(
        &dir.join("workloop"),
        &Chart {
            title: format!("{name}: work loop"),
            x_label: "MTU length change (mm)".into(),
            y_label: format!("Force ({fu})"),
            series: vec![
                Series {
                    name: "force".into(),
                    points: at(&|r| (r.1 * lk, r.2 * fk)),
                    style: Style::Arrows,
                    color: PALETTE[0],
                },
                Series {
                    name: "Ca²⁺ gate open".into(),
                    points: rows.iter().filter(|r| r.3 == 1).map(|r| (r.1 * lk, r.2 * fk)).collect(),
                    style: Style::Points,
                    color: MARK,
                },
            ],
        },
    )
}

/// `analyze`: each cycle's loop of force against length (SI values, drawn in mm and mN,
/// or m and N when large), stimulated samples marked, into `stem`.
pub fn workloops(stem: &Path, title: &str, cycles: &[CycleResult], l: &[f64], f: &[f64], stim: &[bool]) -> Result<()> {
    let big = |v: &[f64], k: f64| v.iter().any(|x| (x * k).abs() >= 1e4);
    let (lk, lu) = if big(l, 1e3) { (1.0, "m") } else { (1e3, "mm") };
    let (fk, fu) = if big(f, 1e3) { (1.0, "N") } else { (1e3, "mN") };
    let mut series: Vec<Series> = cycles
        .iter()
        .enumerate()
        .map(|(k, c)| Series {
            name: format!("cycle {}", c.cycle),
            points: (c.first..=c.last).map(|i| (l[i] * lk, f[i] * fk)).collect(),
            style: Style::Arrows,
            color: PALETTE[k % (PALETTE.len() - 1)],
        })
        .collect();
    series.push(Series {
        name: "stimulus".into(),
        points: (0..l.len())
            .filter(|&i| stim.get(i).copied().unwrap_or(false))
            .map(|i| (l[i] * lk, f[i] * fk))
            .collect(),
        style: Style::Points,
        color: MARK,
    });
    write(
        stem,
        &Chart { title: title.into(), x_label: format!("Length ({lu})"), y_label: format!("Force ({fu})"), series },
    )
}

/// `estimate`: force and `Act` against time; where force is negative (baseline removal)
/// is shaded and samples with `Act` clamped at 1 are marked.
pub fn activation(stem: &Path, name: &str, rows: &[EstimateRow], (clamped, samples): (usize, usize)) -> Result<()> {
    let mut spans: Vec<Span> = Vec::new();
    for w in rows.windows(2) {
        if w[0].force < 0.0 {
            match spans.last_mut() {
                Some(s) if s.to == w[0].t => s.to = w[1].t,
                _ => spans.push(Span {
                    name: if spans.is_empty() { "force < 0".into() } else { String::new() },
                    from: w[0].t,
                    to: w[1].t,
                    color: PALETTE[3],
                }),
            }
        }
    }
    let at = |f: fn(&EstimateRow) -> (f64, f64)| rows.iter().map(f).collect::<Vec<_>>();
    // Which bound each clamp hit (MODEL.md §8): P/P′ > 1 at 1; P/P′ < 0 (a negative
    // force, P′ > 0) at 0.
    let high: Vec<(f64, f64)> = rows.iter().filter(|r| r.act >= 1.0).map(|r| (r.t, r.act)).collect();
    let low: Vec<(f64, f64)> = rows.iter().filter(|r| r.force < 0.0).map(|r| (r.t, r.act)).collect();
    let mut series = vec![
        Series { name: "force P/P0".into(), points: at(|r| (r.t, r.force)), style: Style::Line, color: PALETTE[0] },
        Series { name: "Act = P/P′".into(), points: at(|r| (r.t, r.act)), style: Style::Line, color: PALETTE[1] },
    ];
    if !high.is_empty() {
        let n = high.len();
        series.push(Series {
            name: format!("Act clamped at 1 ({n})"),
            points: high,
            style: Style::Points,
            color: MARK,
        });
    }
    if !low.is_empty() {
        let n = low.len();
        series.push(Series {
            name: format!("Act clamped at 0, P < 0 ({n})"),
            points: low,
            style: Style::Points,
            color: PALETTE[4],
        });
    }
    Chart {
        title: format!("Estimated activation: {name} ({clamped} of {samples} samples clamped)"),
        x_label: "Time (s)".into(),
        y_label: "Force (P0), activation (0–1)".into(),
        series,
    }
    .with_spans(spans)
    .write(stem)
}

/// `fit`: a trial's measured force and the `model`'s, into `dir/<kind>_<name>`; with
/// the trial's `length` (a work loop), also force against length, `<kind>_<name>_loops`.
/// Forces in mN or N and lengths in mm from the muscle's `si` scales.
pub fn trial(
    dir: &Path,
    t: &Trial,
    model: &[f64],
    (kind, label): (&str, &str),
    length: Option<&[f64]>,
    si: Si,
) -> Result<()> {
    let safe = safe_name(&t.name);
    let peak = t.force_p0.iter().chain(model).map(|f| f.abs()).filter(|f| f.is_finite()).fold(0.0, f64::max);
    let (fk, fu) = si.force(peak);
    let lk = si.l0_mm;
    let pair = |x: &[f64], xk: f64, y: &[f64]| x.iter().zip(y).map(|(a, b)| (a * xk, b * fk)).collect::<Vec<_>>();
    if let Some(length) = length {
        // Arrowheads show the way round each loop.
        let series = |name: &str, f: &[f64], color| Series {
            name: name.into(),
            points: pair(length, lk, f),
            style: Style::Arrows,
            color,
        };
        let chart = Chart {
            title: format!("{} (group {}): work loops", t.name, t.group),
            x_label: "Length change (mm, from the mean)".into(),
            y_label: format!("Force ({fu})"),
            series: vec![series("measured", &t.force_p0, PALETTE[0]), series(label, model, PALETTE[1])],
        };
        write(&dir.join(format!("{kind}_{safe}_loops")), &chart)?;
    }
    // The stimulus pulses as marks on the zero line, and the residual under the trace.
    let pulses: Vec<(f64, f64)> = t.trains.iter().flat_map(|tr| &tr.pulses).map(|&p| (p, 0.0)).collect();
    let residual: Vec<(f64, f64)> =
        t.time_s.iter().zip(t.force_p0.iter().zip(model)).map(|(&s, (m, f))| (s, (m - f) * fk)).collect();
    write_stacked(
        &dir.join(format!("{kind}_{safe}")),
        &Chart {
            title: format!("{} (group {}): measured and fitted force", t.name, t.group),
            x_label: "Time (s)".into(),
            y_label: format!("Force ({fu})"),
            series: vec![
                Series {
                    name: "measured".into(),
                    points: pair(&t.time_s, 1.0, &t.force_p0),
                    style: Style::Line,
                    color: PALETTE[0],
                },
                Series {
                    name: label.into(),
                    points: pair(&t.time_s, 1.0, model),
                    style: Style::Line,
                    color: PALETTE[1],
                },
                Series { name: "stimulus pulse".into(), points: pulses, style: Style::Points, color: MARK },
            ],
        },
        &Chart {
            title: String::new(),
            x_label: "Time (s)".into(),
            y_label: format!("Residual ({fu})"),
            series: vec![Series { name: String::new(), points: residual, style: Style::Line, color: PALETTE[7] }],
        },
    )
}

/// `analyze DIR`: mean power of each trial against time since the first, and the
/// time-corrected power when given.
pub fn trials(
    stem: &Path,
    title: &str,
    files: &[String],
    (power, corrected): (&[f64], Option<&[f64]>),
    unit: &str,
) -> Result<()> {
    let mut groups = vec![("mean power".to_owned(), PALETTE[0], power.iter().map(|p| Some(*p)).collect())];
    if let Some(p) = corrected {
        groups.push(("time-corrected".to_owned(), PALETTE[1], p.iter().map(|p| Some(*p)).collect()));
    }
    hillfit_plot::bars(
        stem,
        &hillfit_plot::Bars {
            title: title.into(),
            x_label: "Trial, in run order".into(),
            y_label: format!("Mean power ({unit})"),
            categories: files.to_vec(),
            groups,
        },
    )
}
