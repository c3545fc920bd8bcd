//! `hillfit analyze DATA`: work-loop analysis of a measured trace, as workloopR does it.

use std::fmt::Write as _;
use std::fs;
use std::path::PathBuf;

use anyhow::{Context, Result};
use hillfit_data::read_trace;
use hillfit_data::workloop::{self, CycleDef};
use hillfit_model::params::{ForceUnit, LengthUnit};

use crate::{Global, bad_input};
use hillfit_data::outdir::Staging;
use hillfit_plot::{self as plot, Chart, Series, Style};

#[derive(Debug, Clone, Copy, clap::ValueEnum)]
pub enum Cycles {
    /// L0 to L0 (mid-rise to mid-rise of the position).
    Lo,
    /// Peak to peak.
    P2p,
    /// Trough to trough.
    T2t,
}

#[derive(Debug, Clone, Copy, clap::ValueEnum)]
pub enum LengthArg {
    Mm,
    M,
}

#[derive(Debug, Clone, Copy, clap::ValueEnum)]
pub enum ForceArg {
    #[value(name = "mN")]
    MN,
    #[value(name = "N")]
    N,
}

/// Fewest samples per cycle for a work-loop analysis: below it the loop is not resolved
/// (and above the Nyquist limit it is noise).
pub const MIN_SAMPLES_PER_CYCLE: f64 = 20.0;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// A `.ddf` file or a CSV (time, length, force, stim), or a folder of them
    /// (workloopR's `read_analyze_wl_dir` + `summarize_wl_trials`: trials.csv).
    data: PathBuf,
    /// Cycle definition.
    #[arg(long, value_enum, default_value = "lo")]
    cycles: Cycles,
    /// Lever gear ratio: position ÷ ratio, force × ratio.
    #[arg(long, default_value_t = 1.0)]
    gear_ratio: f64,
    /// Position × −1, for a rig whose length axis runs the other way (workloopR's
    /// `invert_position`; a `.ddf`'s phase and amplitude are read before it, as there).
    #[arg(long)]
    invert_position: bool,
    /// Cycle frequency, Hz (default: the `.ddf` protocol's sine wave).
    #[arg(long)]
    frequency: Option<f64>,
    /// Length units of a CSV (a `.ddf` states its own).
    #[arg(long, value_enum, default_value = "mm", ignore_case = true)]
    length_unit: LengthArg,
    /// Force units of a CSV.
    #[arg(long, value_enum, default_value = "mN", ignore_case = true)]
    force_unit: ForceArg,
    #[command(flatten)]
    dir: crate::batch::DirArgs,
}

pub fn run(args: &Args, global: &Global) -> Result<()> {
    let src = args.data.display().to_string();
    if !(args.gear_ratio > 0.0 && args.gear_ratio.is_finite()) {
        return Err(bad_input(format!("--gear-ratio {} must be > 0", args.gear_ratio)));
    }
    let def = match args.cycles {
        Cycles::Lo => CycleDef::Lo,
        Cycles::P2p => CycleDef::P2p,
        Cycles::T2t => CycleDef::T2t,
    };
    if args.data.is_dir() {
        let common = crate::batch::Common {
            dir: &args.data,
            def,
            def_name: match args.cycles {
                Cycles::Lo => "lo",
                Cycles::P2p => "p2p",
                Cycles::T2t => "t2t",
            },
            gear_ratio: args.gear_ratio,
            invert_position: args.invert_position,
            frequency: args.frequency,
            length_unit: match args.length_unit {
                LengthArg::Mm => LengthUnit::Mm,
                LengthArg::M => LengthUnit::M,
            },
            force_unit: match args.force_unit {
                ForceArg::MN => ForceUnit::MN,
                ForceArg::N => ForceUnit::N,
            },
        };
        return crate::batch::run(&common, &args.dir, global);
    }
    if let Some(flag) = args.dir.given() {
        return Err(bad_input(format!("{flag} applies when DATA is a folder; {src} is a file")));
    }
    let mut tr = read_trace(&args.data).map_err(|e| bad_input(e.to_string()))?;
    if args.invert_position {
        tr.invert_position();
    }
    // A unit the file states (a .ddf, a CSV header) wins over the flags' defaults.
    tr.length_unit.get_or_insert(match args.length_unit {
        LengthArg::Mm => LengthUnit::Mm,
        LengthArg::M => LengthUnit::M,
    });
    tr.force_unit.get_or_insert(match args.force_unit {
        ForceArg::MN => ForceUnit::MN,
        ForceArg::N => ForceUnit::N,
    });
    let freq = match args.frequency.or(tr.cycle_frequency()) {
        Some(f) if f > 0.0 && f.is_finite() => f,
        Some(f) => return Err(bad_input(format!("--frequency {f} must be > 0"))),
        None => {
            return Err(bad_input(format!("{src}: no sine-wave protocol; give the cycle frequency with --frequency")));
        }
    };
    let dt = tr.sample_interval().map_err(|e| bad_input(e.to_string()))?;
    let rate = 1.0 / dt;
    if freq * MIN_SAMPLES_PER_CYCLE > rate {
        return Err(bad_input(format!(
            "{src}: a cycle frequency of {freq} Hz gives {:.3} samples per cycle at the file's {rate} Hz; \
             at least {MIN_SAMPLES_PER_CYCLE} are needed (cycle frequency at most {} Hz)",
            rate / freq,
            rate / MIN_SAMPLES_PER_CYCLE
        )));
    }
    let (l, f) = tr.si(args.gear_ratio).map_err(|e| bad_input(e.to_string()))?;
    // Plotted in mm and mN: every value must stay finite there (and in the integrals).
    if let Some(v) = l.iter().chain(&f).find(|v| !(**v * 1e3).is_finite() || v.abs() > 1e100) {
        return Err(bad_input(format!("{src}: a length or force of {v:e} (SI units) is out of any usable range")));
    }
    let cycles = workloop::analyze(&tr.time_s, &l, &f, 1.0 / dt, freq, def);
    if cycles.is_empty() {
        return Err(bad_input(format!("{src}: no length cycles found at {freq} Hz")));
    }
    for c in &cycles {
        crate::input::finite(
            &src,
            &[
                (&format!("cycle {} work_j", c.cycle), c.work_j),
                (&format!("cycle {} net_power_w", c.cycle), c.net_power_w),
                (&format!("cycle {} mean_fv_power_w", c.cycle), c.mean_fv_power_w),
            ],
        )?;
    }
    let stage = Staging::new(&global.out_dir("analyze"), global.force, std::slice::from_ref(&args.data))?;
    let mut csv = String::from("cycle,t_start,t_end,work_j,net_power_w,mean_fv_power_w\n");
    for c in &cycles {
        writeln!(csv, "{},{},{},{},{},{}", c.cycle, c.t_start, c.t_end, c.work_j, c.net_power_w, c.mean_fv_power_w)?;
    }
    fs::write(stage.path("cycles.csv"), csv).context("writing cycles.csv")?;
    let run = crate::input::Provenance::of(None, None::<&()>)?;
    fs::write(stage.path("run.json"), run.run_json("analyze", &[&args.data])?).context("writing run.json")?;
    let stim = |i: usize| tr.stim.get(i).copied().unwrap_or(false);
    // Axes in mm and mN, switching to m and N for large values.
    let big = |v: &[f64], k: f64| v.iter().any(|x| (x * k).abs() >= 1e4);
    let (lk, lu) = if big(&l, 1e3) { (1.0, "m") } else { (1e3, "mm") };
    let (fk, fu) = if big(&f, 1e3) { (1.0, "N") } else { (1e3, "mN") };
    let mut series: Vec<Series> = cycles
        .iter()
        .enumerate()
        .map(|(k, c)| Series {
            name: format!("cycle {}", c.cycle),
            points: (c.first..=c.last).map(|i| (l[i] * lk, f[i] * fk)).collect(),
            style: Style::Arrows,
            color: plot::PALETTE[k % (plot::PALETTE.len() - 1)],
        })
        .collect();
    series.push(Series {
        name: "stimulus".into(),
        points: (0..l.len()).filter(|&i| stim(i)).map(|i| (l[i] * lk, f[i] * fk)).collect(),
        style: Style::Points,
        color: plot::MARK,
    });
    let name = args.data.file_name().map_or(src.clone(), |n| n.to_string_lossy().into_owned());
    plot::write(
        &stage.path("workloop"),
        &Chart {
            title: format!("Work loops: {name} (gear ratio {})", args.gear_ratio),
            x_label: format!("Length ({lu})"),
            y_label: format!("Force ({fu})"),
            series,
        },
    )?;
    let dir = stage.commit()?;
    say!("{name}: {} cycle(s) at {freq} Hz ({:?} definition)", cycles.len(), args.cycles)?;
    for n in &tr.notes {
        say!("  note: {n}")?;
    }
    say!("  cycle   work (J)       net power (W)  mean F·v (W)")?;
    for c in &cycles {
        say!("  {:>5}   {:<13.6e}  {:<13.6e}  {:<13.6e}", c.cycle, c.work_j, c.net_power_w, c.mean_fv_power_w)?;
    }
    say!("wrote {}/cycles.csv and workloop.svg/png", dir.display())?;
    Ok(())
}
