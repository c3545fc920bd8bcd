//! `hillfit reproduce`: the L&W analogues from the bundled configs — Fig. 2 (block vs
//! twitch activation), Fig. 5 (Act against a), Fig. 7 (power and efficiency against
//! duty at the best phase), Fig. 8B (mouse power and heat rate against frequency) and
//! Table 1 re-fitted from synthetic traces — as CSV, SVG/PNG, `report.md` and a static
//! `report.html`.

use std::fmt::Write as _;
use std::fs;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use hillfit_model::params::{Config, StimulatedCycles};
use hillfit_model::{TraceRow, simulate, simulate_summary};
use indicatif::{ProgressBar, ProgressStyle};

use crate::simulate::load_config;
use crate::{Global, bad_input, fit, sweep};
use hillfit_data::outdir::Staging;
use hillfit_inverse::plan::FitPlan;
use hillfit_plot::{self as plot, Chart, Series, Style};

#[derive(Debug, clap::Args)]
pub struct Args {
    /// The folder of bundled configs (default: `./configs`, else the checkout this
    /// binary was built from).
    #[arg(long)]
    configs: Option<PathBuf>,
}

/// The bundled configs: `--configs`, else `./configs`, else the `configs/` folder of the
/// source tree this binary was built from (so `reproduce` works from any folder).
fn configs_dir(given: Option<&Path>) -> Result<PathBuf> {
    let is_bundle = |d: &Path| d.join("fig2_twitch.toml").is_file();
    if let Some(d) = given {
        return if is_bundle(d) {
            Ok(d.to_path_buf())
        } else {
            Err(bad_input(format!(
                "--configs {}: not the bundled configs folder (no fig2_twitch.toml); name hillfit's configs/ folder",
                d.display()
            )))
        };
    }
    let built = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs");
    [PathBuf::from("configs"), built].into_iter().find(|d| is_bundle(d)).ok_or_else(|| {
        bad_input(
            "no bundled configs here (./configs) or in the source tree this binary was built from; \
             name the folder with --configs PATH/TO/hillfit/configs",
        )
    })
}

fn line(name: &str, points: Vec<(f64, f64)>, k: usize) -> Series {
    Series { name: name.into(), points, style: Style::Line, color: plot::PALETTE[k % 8] }
}

fn fig2(stage: &Staging, dir: &Path, md: &mut String) -> Result<()> {
    let mut runs = Vec::new();
    for name in ["fig2_twitch", "fig2_block"] {
        let cfg = load_config(&dir.join(format!("{name}.toml")))?;
        let mut rows: Vec<TraceRow> = Vec::new();
        let s = simulate(&cfg, true, &mut |r| rows.push(*r)).map_err(|e| bad_input(format!("{name}: {e}")))?;
        runs.push((name, rows, s, cfg.activation.clone()));
    }
    let mut csv = String::from("t,act_twitch,force_twitch,act_block,force_block\n");
    for (a, b) in runs[0].1.iter().zip(&runs[1].1) {
        writeln!(csv, "{},{},{},{},{}", a.t, a.act, a.force, b.act, b.force)?;
    }
    fs::write(stage.path("fig2.csv"), csv).context("writing fig2.csv")?;
    let a = runs[0].3.clone();
    let window = |rows: &[TraceRow], f: fn(&TraceRow) -> f64| -> Vec<(f64, f64)> {
        rows.iter().filter(|r| r.t >= 0.4 && r.t <= 0.9).map(|r| (r.t, f(r))).collect()
    };
    plot::write(
        &stage.path("fig2"),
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
    writeln!(
        md,
        "## Fig. 2 — twitch and block activation\n\n![Act and force against time with L&W's twitch-by-twitch gate and Curtin et al.'s (1998) block gate, the Fig. 2 parameter set on the dogfish 1.25 Hz protocol (analogue of L&W Fig. 2).](fig2.png)\n\nRegenerate: `hillfit simulate configs/fig2_twitch.toml --plot` and `configs/fig2_block.toml`; values in `fig2.csv`.\n"
    )?;
    writeln!(md, "| gate | work (P0·L0) | heat (P0·L0) | efficiency | peak force (P0) |\n|---|---|---|---|---|")?;
    for (name, _, s, _) in &runs {
        writeln!(
            md,
            "| {} | {:.5} | {:.5} | {} | {:.4} |",
            name.trim_start_matches("fig2_"),
            s.work,
            s.heat,
            s.efficiency.map_or("—".into(), |e| format!("{e:.4}")),
            s.peak_force
        )?;
    }
    md.push('\n');
    Ok(())
}

fn fig5(stage: &Staging, dir: &Path, md: &mut String) -> Result<()> {
    let rows = ["dogfish_0.71", "dogfish_1.25", "dogfish_5", "mouse_3"];
    let mut csv = String::from("a");
    let mut series = Vec::new();
    let mut cfgs = Vec::new();
    for (k, name) in rows.iter().enumerate() {
        let c = load_config(&dir.join(format!("{name}.toml")))?;
        write!(csv, ",act_{name}")?;
        let act = |a: f64| hillfit_model::activation::crossbridge(&c.activation, a);
        series.push(line(
            &format!("{} (K {}, n {})", c.muscle.name, c.activation.k, c.activation.n),
            (0..=200).map(|i| (i as f64 / 200.0, act(i as f64 / 200.0))).collect(),
            k,
        ));
        cfgs.push(c);
    }
    csv.push('\n');
    for i in 0..=200 {
        let a = i as f64 / 200.0;
        write!(csv, "{a}")?;
        for c in &cfgs {
            write!(csv, ",{}", hillfit_model::activation::crossbridge(&c.activation, a))?;
        }
        csv.push('\n');
    }
    fs::write(stage.path("fig5.csv"), csv).context("writing fig5.csv")?;
    plot::write(
        &stage.path("fig5"),
        &Chart {
            title: "Fig. 5: crossbridge activation against activator (Act = aⁿ/(aⁿ + Kⁿ))".into(),
            x_label: "Activator a (free Ca²⁺, 0–1)".into(),
            y_label: "Act (0–1)".into(),
            series,
        },
    )?;
    writeln!(
        md,
        "## Fig. 5 — Act against a per frequency\n\n![Crossbridge activation Act = aⁿ/(aⁿ + Kⁿ) against the activator a for each L&W Table 1 row: K and n rise with cycle frequency (analogue of L&W Fig. 5).](fig5.png)\n\nValues in `fig5.csv`.\n"
    )?;
    Ok(())
}

/// Fig. 7 from the bundled sweep, run into `fig7/` beside the report.
fn fig7(stage: &Staging, dir: &Path, md: &mut String) -> Result<()> {
    let out = stage.path("fig7");
    fs::create_dir_all(&out).context("creating fig7")?;
    let cfg = dir.join("sweep_dogfish.toml");
    let g = sweep::load(&cfg, hillfit_study::MAX_CONDITIONS)?;
    sweep::write_sweep(&out, &g, (0, g.len()), &cfg.display().to_string(), &indicatif::ProgressBar::hidden())?;
    let (_, best) = sweep::finish(&out)?;
    for f in ["fig7_power", "fig7_efficiency"] {
        for ext in ["png", "svg"] {
            fs::copy(out.join(format!("{f}.{ext}")), stage.path(&format!("{f}.{ext}")))?;
        }
    }
    writeln!(md, "## Fig. 7 — power and efficiency against duty at the best phase\n")?;
    writeln!(md, "From `configs/sweep_dogfish.toml` (3 × 20 × 40 conditions; full grid in `fig7/sweep.csv`).\n")?;
    writeln!(
        md,
        "![Maximum power against duty at the best phase of each duty, one line per frequency (analogue of L&W Fig. 7A).](fig7_power.png)\n\n![Maximum efficiency (W/E) against duty at the best phase (analogue of L&W Fig. 7B).](fig7_efficiency.png)\n"
    )?;
    for b in &best {
        let f = b.frequency;
        writeln!(
            md,
            "![Power over phase × duty at {f} Hz on a diverging scale, zero contour in black; dots mark the best phase of each duty, the cross the maximum.](fig7/heatmap_power_{f}Hz.png)\n\n![Efficiency over phase × duty at {f} Hz; grey where it is undefined (work ≤ 0 or energy below 1 % of the map's largest).](fig7/heatmap_efficiency_{f}Hz.png)\n"
        )?;
    }
    writeln!(md, "Regenerate: `hillfit sweep configs/sweep_dogfish.toml`.\n")?;
    writeln!(
        md,
        "| frequency (Hz) | duty of max power | max power (P0·L0/s) | its phase (%) | duty of max efficiency | max efficiency | its phase (%) |\n|---|---|---|---|---|---|---|"
    )?;
    for b in &best {
        let nan = (f64::NAN, f64::NAN, f64::NAN);
        let ((pw, pd, pp), (ee, ed, ep)) = (b.power.unwrap_or(nan), b.efficiency.unwrap_or(nan));
        writeln!(md, "| {} | {pd:.3} | {pw:.5} | {pp} | {ed:.3} | {ee:.4} | {ep} |", b.frequency)?;
    }
    md.push('\n');
    Ok(())
}

fn fig8b(stage: &Staging, dir: &Path, md: &mut String) -> Result<()> {
    let base = load_config(&dir.join("mouse_3.toml"))?;
    let freqs = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 8.0, 10.0];
    let mut csv = String::from("frequency,power,heat_rate,efficiency,power_w,heat_rate_w\n");
    let (mut power, mut heat) = (Vec::new(), Vec::new());
    let scale = base.muscle.p0 * base.muscle.l0 * 1e-3;
    for f in freqs {
        let mut c: Config = base.clone();
        c.protocol.frequency = f;
        c.protocol.stimulated_cycles = StimulatedCycles::Keyword("all".into());
        c.validate().map_err(|e| bad_input(format!("mouse at {f} Hz: {e}")))?;
        let s = simulate_summary(&c).map_err(|e| bad_input(format!("mouse at {f} Hz: {e}")))?;
        let hr = s.heat * f / c.protocol.cycles as f64;
        writeln!(
            csv,
            "{f},{},{hr},{},{},{}",
            s.power,
            s.efficiency.map_or(String::new(), |e| e.to_string()),
            s.power * scale,
            hr * scale
        )?;
        power.push((f, s.power));
        heat.push((f, hr));
    }
    fs::write(stage.path("fig8b.csv"), csv).context("writing fig8b.csv")?;
    plot::write(
        &stage.path("fig8b"),
        &Chart {
            title: "Fig. 8B: mouse soleus, power and heat rate against frequency".into(),
            x_label: "Cycle frequency (Hz)".into(),
            y_label: "Rate (P0·L0/s)".into(),
            series: vec![line("power", power, 0), line("heat rate", heat, 1)],
        },
    )?;
    writeln!(
        md,
        "## Fig. 8B — mouse soleus: power and heat rate against frequency\n\n![Mouse soleus (L&W Table 1, 3 Hz constants) with every cycle stimulated: net power and heat rate against cycle frequency (analogue of L&W Fig. 8B).](fig8b.png)\n"
    )?;
    writeln!(md, "Every cycle stimulated (duty and phase of `configs/mouse_3.toml`); values in `fig8b.csv`.\n")?;
    Ok(())
}

fn table1(stage: &Staging, dir: &Path, md: &mut String) -> Result<()> {
    let out = stage.path("table1");
    fs::create_dir_all(&out).context("creating table1")?;
    let path = dir.join("fit_dogfish.toml");
    let plan = FitPlan::from_file(&path, &crate::input::read_text(&path)?).map_err(|e| bad_input(e.0))?;
    let outputs = plan.run(&|_| {}).map_err(|e| bad_input(e.0))?;
    let (table, _) = fit::write_fit(&out, &plan, &outputs)?;
    writeln!(md, "## Table 1 — re-fitted from synthetic traces\n")?;
    writeln!(
        md,
        "`configs/fit_dogfish.toml`: nine synthetic traces (three conditions at each frequency, force noise SD 0.01 P0), every group started 30 % off. Truth: τ1 = 0.035 s, τ2 = 0.1 s; K, n = 0.16, 2.2 / 0.19, 2.8 / 0.25, 6 at 0.71 / 1.25 / 5 Hz.\n"
    )?;
    md.push_str(&table);
    md.push('\n');
    // Beside each fitted value, the value of L&W Table 1 (the truth of the synthetic traces).
    writeln!(md, "| group | parameter | hillfit | ± SE | L&W Table 1 |\n|---|---|---|---|---|")?;
    for o in &outputs {
        let lw = LW_TABLE1.iter().find(|(g, _)| *g == o.group).map(|(_, v)| v);
        for (k, v) in &o.values {
            let truth = lw.and_then(|t| t.iter().find(|(n, _)| n == k)).map_or("—".into(), |(_, x)| x.to_string());
            let se = o.se.get(k).copied().flatten().map_or("—".into(), fit::readable);
            writeln!(md, "| {} | {k} | {} | {se} | {truth} |", o.group, fit::readable(*v))?;
        }
    }
    md.push('\n');
    for t in &plan.trials {
        let safe: String =
            t.name.chars().map(|c| if c.is_ascii_alphanumeric() || c == '.' || c == '-' { c } else { '_' }).collect();
        writeln!(
            md,
            "![Measured (synthetic, noise SD 0.01 P0) and fitted force of {} (group {} Hz).](table1/trial_{safe}.png)\n",
            t.name, t.group
        )?;
    }
    writeln!(md, "Regenerate: `hillfit fit configs/fit_dogfish.toml`.\n")?;
    Ok(())
}

/// L&W Table 1's dogfish activation constants per frequency (MODEL.md §4).
const LW_TABLE1: [(&str, [(&str, f64); 4]); 3] = [
    ("0.71", [("tau1", 0.035), ("tau2", 0.1), ("k", 0.16), ("n", 2.2)]),
    ("1.25", [("tau1", 0.035), ("tau2", 0.1), ("k", 0.19), ("n", 2.8)]),
    ("5", [("tau1", 0.035), ("tau2", 0.1), ("k", 0.25), ("n", 6.0)]),
];

pub fn run(args: &Args, global: &Global) -> Result<()> {
    let dir = &configs_dir(args.configs.as_deref())?;
    let stage = Staging::new(&global.out_dir("reproduce"), global.force, std::slice::from_ref(dir))?;
    let started = std::time::Instant::now();
    let mut md = String::from(
        "# hillfit: Lichtwark & Wilson (2005) analogues\n\nRegenerated by `hillfit reproduce` from the bundled configs. Units are normalised (P0, L0, s) unless stated.\n\n",
    );
    let pb = if global.quiet { ProgressBar::hidden() } else { ProgressBar::new(5) };
    pb.set_style(
        ProgressStyle::with_template("{bar:30} {pos}/{len} {msg} [{elapsed}]")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    pb.set_message("Fig. 2");
    fig2(&stage, dir, &mut md)?;
    pb.inc(1);
    pb.set_message("Fig. 5");
    fig5(&stage, dir, &mut md)?;
    pb.inc(1);
    pb.set_message("Fig. 7 (sweep of 2400 conditions)");
    fig7(&stage, dir, &mut md)?;
    pb.inc(1);
    pb.set_message("Fig. 8B");
    fig8b(&stage, dir, &mut md)?;
    pb.inc(1);
    pb.set_message("Table 1 (nine-trial fit)");
    table1(&stage, dir, &mut md)?;
    pb.finish_and_clear();
    fs::write(stage.path("report.md"), &md).context("writing report.md")?;
    let mut summary = vec![
        format!("Made by `hillfit reproduce` (hillfit {}) from the bundled configs in `{}`.", env!("CARGO_PKG_VERSION"), dir.display()),
        format!("Run time {:.1} s on {} thread(s).", started.elapsed().as_secs_f64(), rayon::current_num_threads()),
        "Units are normalised (P0, L0, s) unless stated; every figure links to its full-size PNG (an SVG lies beside it).".into(),
    ];
    for name in [
        "fig2_twitch",
        "fig2_block",
        "dogfish_0.71",
        "dogfish_1.25",
        "dogfish_5",
        "mouse_3",
        "sweep_dogfish",
        "fit_dogfish",
    ] {
        let path = dir.join(format!("{name}.toml"));
        summary.push(format!("`configs/{name}.toml`: SHA-256 `{}`", crate::input::sha256_file(&path)?));
    }
    let html = hillfit_plot::report::html("hillfit: Lichtwark & Wilson (2005) analogues", &summary, &md);
    fs::write(stage.path("report.html"), html).context("writing report.html")?;
    let out = stage.commit()?;
    say!("wrote {}/report.md and report.html with Fig. 2, 5, 7, 8B and Table 1", out.display())?;
    Ok(())
}
