//! `hillfit analyze DATA`: work-loop analysis of a measured trace, as workloopR does it.

use std::fs;
use std::path::PathBuf;

use anyhow::{Context, Result};
use hillfit_data::read_trace;
use hillfit_data::workloop::{self, CycleDef};
use hillfit_data::{ForceFlag, LengthFlag};

use crate::outdir::Staging;
use crate::{Global, bad_input};
use hillfit_data::folder::{self, FolderOptions};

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
    /// µm (converted to mm).
    Um,
}

#[derive(Debug, Clone, Copy, clap::ValueEnum)]
pub enum ForceArg {
    #[value(name = "mN")]
    MN,
    #[value(name = "N")]
    N,
    /// Grams-force (converted to mN, × 9.80665).
    #[value(name = "g")]
    G,
}

impl LengthArg {
    pub fn flag(self) -> LengthFlag {
        match self {
            LengthArg::Mm => LengthFlag::Mm,
            LengthArg::M => LengthFlag::M,
            LengthArg::Um => LengthFlag::Um,
        }
    }
}

impl ForceArg {
    pub fn flag(self) -> ForceFlag {
        match self {
            ForceArg::MN => ForceFlag::MN,
            ForceArg::N => ForceFlag::N,
            ForceArg::G => ForceFlag::Gf,
        }
    }
}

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
    /// Cycle frequency of the length change, Hz: needed for a CSV (a `.ddf` gives its
    /// protocol's sine wave, which this overrides); cycles are cut at this period.
    #[arg(long)]
    frequency: Option<f64>,
    /// Length unit of a CSV whose length column states none (a header like
    /// "length (mm)", a `.ddf` and hillfit's own files state theirs): no unit is assumed.
    #[arg(long, value_enum, ignore_case = true)]
    length_unit: Option<LengthArg>,
    /// Force unit of a CSV whose force column states none (no unit is assumed).
    #[arg(long, value_enum, ignore_case = true)]
    force_unit: Option<ForceArg>,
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
    let length_unit = args.length_unit.map(LengthArg::flag);
    let force_unit = args.force_unit.map(ForceArg::flag);
    if args.data.is_dir() {
        let base = FolderOptions {
            def,
            gear_ratio: args.gear_ratio,
            invert_position: args.invert_position,
            frequency: args.frequency,
            length_unit,
            force_unit,
            keep: Default::default(),
            phase_from_peak: false,
            mtimes: None,
        };
        return crate::batch::run(&args.data, base, &args.dir, global);
    }
    if let Some(flag) = args.dir.given() {
        return Err(bad_input(format!("{flag} applies when DATA is a folder; {src} is a file")));
    }
    let mut tr = read_trace(&args.data).map_err(|e| bad_input(e.to_string()))?;
    if args.invert_position {
        tr.invert_position();
    }
    // The file's own units (a .ddf, a CSV header, a `# hillfit synth:` line), else the
    // flags'; a column with neither is refused.
    tr.resolve_units(length_unit, force_unit, ("--length-unit", "--force-unit"))
        .map_err(|e| bad_input(e.to_string()))?;
    let an = workloop::analyze_trace(&tr, args.frequency, args.gear_ratio, def)
        .map_err(|e| bad_input(e.message("--frequency")))?;
    let (freq, cycles) = (an.frequency, &an.cycles);
    let stage = Staging::new(&global.out_dir("analyze"), global.force, std::slice::from_ref(&args.data))?;
    fs::write(stage.path("cycles.csv"), folder::cycles_csv(cycles, None)).context("writing cycles.csv")?;
    fs::write(stage.path("run.json"), crate::input::run_json("analyze", &[&args.data])?).context("writing run.json")?;
    let name = args.data.file_name().map_or(src.clone(), |n| n.to_string_lossy().into_owned());
    let title = format!("Work loops: {name} (gear ratio {})", args.gear_ratio);
    // The cycles read every row, as workloopR does; the plot leaves out a `.ddf`'s
    // end-of-record artefact row.
    let n = tr.data_len();
    let shown: Vec<workloop::CycleResult> = cycles
        .iter()
        .filter(|c| c.first < n)
        .map(|c| workloop::CycleResult { last: c.last.min(n - 1), ..c.clone() })
        .collect();
    let stim = &tr.stim[..tr.stim.len().min(n)];
    crate::figures::runs::workloops(
        &stage.path("workloop"),
        &title,
        &shown,
        &an.length_m[..n],
        &an.force_n[..n],
        stim,
    )?;
    let dir = stage.commit()?;
    say!("{name}: {} cycle(s) at {freq} Hz ({:?} definition)", cycles.len(), args.cycles)?;
    for n in &tr.notes {
        say!("  note: {n}")?;
    }
    if n < tr.time_s.len() {
        say!(
            "  note: the last row (every channel 0 V) is the DMC software's end-of-record artefact: the plot leaves \
             it out; the cycles read it, as workloopR does"
        )?;
    }
    say!("  cycle   work (J)       net power (W)  mean F·v (W)")?;
    for c in cycles {
        say!("  {:>5}   {:<13.6e}  {:<13.6e}  {:<13.6e}", c.cycle, c.work_j, c.net_power_w, c.mean_fv_power_w)?;
    }
    say!("wrote {}/cycles.csv and workloop.{}", dir.display(), hillfit_plot::formats().names())?;
    Ok(())
}
