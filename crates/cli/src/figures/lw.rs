//! The Lichtwark & Wilson (2005) analogues of `hillfit reproduce`: each section runs the
//! forward model on configs it is handed (or takes a sweep's or fit's results), writes
//! its CSV and figure into the report folder and appends its part of `report.md`.

use std::fmt::Write as _;
use std::fs;
use std::path::Path;

use hillfit_data::csvout::Table;
use hillfit_inverse::plan::{GroupOut, readable};
use hillfit_model::activation::crossbridge;
use hillfit_model::params::{Config, StimulatedCycles};
use hillfit_model::{TraceRow, simulate, simulate_summary};
use hillfit_study::optima::FrequencyBest;
use thiserror::Error;

use crate::figures::line;
use hillfit_plot::{Chart, PlotError, write};

/// A report section that could not be made.
#[derive(Debug, Error)]
pub enum LwError {
    /// A bundled config the model cannot run: the input's fault.
    #[error("{what}: {msg}")]
    Model { what: String, msg: String },
    #[error(transparent)]
    Plot(#[from] PlotError),
    #[error("writing {what}: {source}")]
    Io { what: String, source: std::io::Error },
}

type Result<T> = std::result::Result<T, LwError>;

fn put(dir: &Path, name: &str, text: &str) -> Result<()> {
    fs::write(dir.join(name), text).map_err(|source| LwError::Io { what: name.into(), source })
}

/// L&W Table 1's dogfish activation constants per frequency (MODEL.md §4).
pub const LW_TABLE1: [(&str, [(&str, f64); 4]); 3] = [
    ("0.71", [("tau1", 0.035), ("tau2", 0.1), ("k", 0.16), ("n", 2.2)]),
    ("1.25", [("tau1", 0.035), ("tau2", 0.1), ("k", 0.19), ("n", 2.8)]),
    ("5", [("tau1", 0.035), ("tau2", 0.1), ("k", 0.25), ("n", 6.0)]),
];

/// Fig. 2: twitch against block activation, from `[(name, config)]` of the two gates.
pub fn fig2(dir: &Path, configs: &[(&str, Config); 2], md: &mut String) -> Result<()> {
    let mut runs = Vec::new();
    for (name, cfg) in configs {
        let mut rows: Vec<TraceRow> = Vec::new();
        let s = simulate(cfg, true, &mut |r| rows.push(*r))
            .map_err(|e| LwError::Model { what: (*name).into(), msg: e.to_string() })?;
        runs.push((*name, rows, s));
    }
    let mut csv = Table::header(["t", "act_twitch", "force_twitch", "act_block", "force_block"]);
    for (a, b) in runs[0].1.iter().zip(&runs[1].1) {
        csv.push([a.t, a.act, a.force, b.act, b.force].map(|x| x.to_string()));
    }
    put(dir, "fig2.csv", &csv.finish())?;
    let a = &configs[0].1.activation;
    let window = |rows: &[TraceRow], f: fn(&TraceRow) -> f64| -> Vec<(f64, f64)> {
        rows.iter().filter(|r| r.t >= 0.4 && r.t <= 0.9).map(|r| (r.t, f(r))).collect()
    };
    write(
        &dir.join("fig2"),
        &Chart {
            title: format!(
                "Fig. 2: twitch and block activation (τ1 {} s, τ2 {} s, K {}, n {})",
                a.tau1, a.tau2, a.k, a.n
            ),
            x_label: "Time (s)".into(),
            y_label: "Act (0–1); force (P0)".into(),
            series: vec![
                line("Act, twitch gate", window(&runs[0].1, |r| r.act), 0),
                line("force, twitch gate", window(&runs[0].1, |r| r.force), 1),
                line("Act, block gate", window(&runs[1].1, |r| r.act), 2),
                line("force, block gate", window(&runs[1].1, |r| r.force), 3),
            ],
        },
    )?;
    md.push_str("## Fig. 2 — twitch and block activation\n\n![Act and force against time with L&W's twitch-by-twitch gate and Curtin et al.'s (1998) block gate, the Fig. 2 parameter set on the dogfish 1.25 Hz protocol (analogue of L&W Fig. 2).](fig2.png)\n\nRegenerate: `hillfit simulate configs/fig2_twitch.toml --plot` and `configs/fig2_block.toml`; values in `fig2.csv`.\n\n");
    md.push_str("| gate | work (P0·L0) | heat (P0·L0) | efficiency | peak force (P0) |\n|---|---|---|---|---|\n");
    for (name, _, s) in &runs {
        let e = s.efficiency.map_or("—".into(), |e| format!("{e:.4}"));
        let gate = name.trim_start_matches("fig2_");
        let _ = writeln!(md, "| {gate} | {:.5} | {:.5} | {e} | {:.4} |", s.work, s.heat, s.peak_force);
    }
    md.push('\n');
    Ok(())
}

/// Fig. 5: `Act` against `a` for each config's `K` and `n`.
pub fn fig5(dir: &Path, configs: &[(&str, Config)], md: &mut String) -> Result<()> {
    let mut header = vec!["a".to_owned()];
    let mut series = Vec::new();
    for (k, (name, c)) in configs.iter().enumerate() {
        header.push(format!("act_{name}"));
        let act = |a: f64| crossbridge(&c.activation, a);
        series.push(line(
            &format!("{} (K {}, n {})", c.muscle.name, c.activation.k, c.activation.n),
            (0..=200).map(|i| (i as f64 / 200.0, act(i as f64 / 200.0))).collect(),
            k,
        ));
    }
    let mut csv = Table::header(header);
    for i in 0..=200 {
        let a = i as f64 / 200.0;
        let mut row = vec![a.to_string()];
        row.extend(configs.iter().map(|(_, c)| crossbridge(&c.activation, a).to_string()));
        csv.push(row);
    }
    put(dir, "fig5.csv", &csv.finish())?;
    write(
        &dir.join("fig5"),
        &Chart {
            title: "Fig. 5: crossbridge activation against activator (Act = aⁿ/(aⁿ + Kⁿ))".into(),
            x_label: "Activator a (free Ca²⁺, 0–1)".into(),
            y_label: "Act (0–1)".into(),
            series,
        },
    )?;
    md.push_str("## Fig. 5 — Act against a per frequency\n\n![Crossbridge activation Act = aⁿ/(aⁿ + Kⁿ) against the activator a for each L&W Table 1 row: K and n rise with cycle frequency (analogue of L&W Fig. 5).](fig5.png)\n\nValues in `fig5.csv`.\n\n");
    Ok(())
}

/// Fig. 7's section from a finished sweep in `dir/fig7/` (its best-phase figures are
/// copied beside the report) and the best condition of each frequency.
pub fn fig7(dir: &Path, best: &[FrequencyBest], md: &mut String) -> Result<()> {
    for f in ["fig7_power", "fig7_efficiency"] {
        for ext in ["png", "svg"] {
            let name = format!("{f}.{ext}");
            fs::copy(dir.join("fig7").join(&name), dir.join(&name))
                .map_err(|source| LwError::Io { what: name, source })?;
        }
    }
    md.push_str("## Fig. 7 — power and efficiency against duty at the best phase\n\n");
    md.push_str("From `configs/sweep_dogfish.toml` (3 × 20 × 40 conditions; full grid in `fig7/sweep.csv`).\n\n");
    md.push_str("![Maximum power against duty at the best phase of each duty, one line per frequency (analogue of L&W Fig. 7A).](fig7_power.png)\n\n![Maximum efficiency (W/E) against duty at the best phase (analogue of L&W Fig. 7B).](fig7_efficiency.png)\n\n");
    for b in best {
        let f = b.frequency;
        let _ = writeln!(
            md,
            "![Power over phase × duty at {f} Hz on a diverging scale, zero contour in black; dots mark the best phase of each duty, the cross the maximum.](fig7/heatmap_power_{f}Hz.png)\n\n![Efficiency over phase × duty at {f} Hz; grey where it is undefined (work ≤ 0 or energy below 1 % of the map's largest).](fig7/heatmap_efficiency_{f}Hz.png)\n"
        );
    }
    md.push_str("Regenerate: `hillfit sweep configs/sweep_dogfish.toml`.\n\n");
    md.push_str("| frequency (Hz) | duty of max power | max power (P0·L0/s) | its phase (%) | duty of max efficiency | max efficiency | its phase (%) |\n|---|---|---|---|---|---|---|\n");
    for b in best {
        let nan = (f64::NAN, f64::NAN, f64::NAN);
        let ((pw, pd, pp), (ee, ed, ep)) = (b.power.unwrap_or(nan), b.efficiency.unwrap_or(nan));
        let _ = writeln!(md, "| {} | {pd:.3} | {pw:.5} | {pp} | {ed:.3} | {ee:.4} | {ep} |", b.frequency);
    }
    md.push('\n');
    Ok(())
}

/// Fig. 8B: the mouse config with every cycle stimulated, power and heat rate against
/// cycle frequency.
pub fn fig8b(dir: &Path, base: &Config, md: &mut String) -> Result<()> {
    let freqs = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 8.0, 10.0];
    let mut csv = Table::header(["frequency", "power", "heat_rate", "efficiency", "power_w", "heat_rate_w"]);
    let (mut power, mut heat) = (Vec::new(), Vec::new());
    let scale = base.muscle.p0 * base.muscle.l0 * 1e-3;
    for f in freqs {
        let mut c: Config = base.clone();
        c.protocol.frequency = f;
        c.protocol.stimulated_cycles = StimulatedCycles::Keyword("all".into());
        let model = |msg: String| LwError::Model { what: format!("mouse at {f} Hz"), msg };
        c.validate().map_err(|e| model(e.to_string()))?;
        let s = simulate_summary(&c).map_err(|e| model(e.to_string()))?;
        let hr = s.heat * f / c.protocol.cycles as f64;
        // A work loop's power is always defined (MODEL.md §7).
        let pw = s.power.unwrap_or(f64::NAN);
        let e = s.efficiency.map_or(String::new(), |e| e.to_string());
        csv.push([
            f.to_string(),
            pw.to_string(),
            hr.to_string(),
            e,
            (pw * scale).to_string(),
            (hr * scale).to_string(),
        ]);
        power.push((f, pw));
        heat.push((f, hr));
    }
    put(dir, "fig8b.csv", &csv.finish())?;
    write(
        &dir.join("fig8b"),
        &Chart {
            title: "Fig. 8B: mouse soleus, power and heat rate against frequency".into(),
            x_label: "Cycle frequency (Hz)".into(),
            y_label: "Rate (P0·L0/s)".into(),
            series: vec![line("power", power, 0), line("heat rate", heat, 1)],
        },
    )?;
    md.push_str("## Fig. 8B — mouse soleus: power and heat rate against frequency\n\n![Mouse soleus (L&W Table 1, 3 Hz constants) with every cycle stimulated: net power and heat rate against cycle frequency (analogue of L&W Fig. 8B).](fig8b.png)\n\n");
    md.push_str("Every cycle stimulated (duty and phase of `configs/mouse_3.toml`); values in `fig8b.csv`.\n\n");
    Ok(())
}

/// Table 1's section from the fit of `configs/fit_dogfish.toml` (`table` is its
/// Markdown table, `trials` its trials' `(name, group)`, plots in `table1/`).
pub fn table1(md: &mut String, table: &str, outputs: &[GroupOut], trials: &[(String, String)]) {
    md.push_str("## Table 1 — re-fitted from synthetic traces\n\n");
    md.push_str("`configs/fit_dogfish.toml`: nine synthetic traces (three conditions at each frequency, force noise SD 0.01 P0), every group started 30 % off. Truth: τ1 = 0.035 s, τ2 = 0.1 s; K, n = 0.16, 2.2 / 0.19, 2.8 / 0.25, 6 at 0.71 / 1.25 / 5 Hz.\n\n");
    md.push_str(table);
    md.push('\n');
    // Beside each fitted value, the value of L&W Table 1 (the truth of the synthetic traces).
    md.push_str("| group | parameter | hillfit | ± SE | L&W Table 1 |\n|---|---|---|---|---|\n");
    for o in outputs {
        let lw = LW_TABLE1.iter().find(|(g, _)| *g == o.group).map(|(_, v)| v);
        for (q, v) in o.values.iter() {
            let k = q.name();
            let truth = lw.and_then(|t| t.iter().find(|(n, _)| *n == k)).map_or("—".into(), |(_, x)| x.to_string());
            let se = o.se.get(q).copied().flatten().map_or("—".into(), readable);
            let _ = writeln!(md, "| {} | {k} | {} | {se} | {truth} |", o.group, readable(*v));
        }
    }
    md.push('\n');
    for (name, group) in trials {
        let safe = crate::figures::safe_name(name);
        let _ = writeln!(
            md,
            "![Measured (synthetic, noise SD 0.01 P0) and fitted force of {name} (group {group} Hz).](table1/trial_{safe}.png)\n\n\
             ![Work loops of {name}: measured and fitted force against MTU length (group {group} Hz).](table1/trial_{safe}_loops.png)\n"
        );
    }
    md.push_str("Regenerate: `hillfit fit configs/fit_dogfish.toml`.\n\n");
}
