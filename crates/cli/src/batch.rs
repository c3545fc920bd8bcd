//! `hillfit analyze DIR`: every work-loop file of a folder, as workloopR's
//! `read_analyze_wl_dir` + `summarize_wl_trials` (+ `time_correct`): `trials.csv`, one
//! row per trial in run order, and each file's `cycles.csv` under `files/<file_id>/`.
//! A file that cannot be read or analysed is reported and skipped; the command then
//! exits with status 2 after writing the others.

use std::collections::HashMap;
use std::fmt::Write as _;
use std::fs;
use std::path::{Path, PathBuf};
use std::time::UNIX_EPOCH;

use anyhow::{Context, Result};
use hillfit_data::batch::{self, Keep, TrialMeta};
use hillfit_data::ddf::ProtocolStep;
use hillfit_data::read_trace;
use hillfit_data::workloop::{self, CycleDef, CycleResult};
use hillfit_model::params::{ForceUnit, LengthUnit};
use indicatif::{ProgressBar, ProgressStyle};
use rayon::prelude::*;

use crate::{Global, bad_input};
use hillfit_data::outdir::Staging;
use hillfit_plot::{self as plot, Chart, Series, Style};

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum SortBy {
    /// File name.
    #[value(name = "file_id", alias = "file-id")]
    FileId,
    /// Modification time (or the `--mtimes` file's), workloopR's default.
    Mtime,
}

/// Flags of `analyze` that apply when DATA is a folder.
#[derive(Debug, Clone, clap::Args)]
pub struct DirArgs {
    /// Folder: file names to analyse, with `*` and `?` wildcards [default: *.ddf].
    #[arg(long)]
    pattern: Option<String>,
    /// Folder: cycles kept for the means, `A:B` (1-based, inclusive) [default: 4:6].
    #[arg(long)]
    keep_cycles: Option<Keep>,
    /// Folder: run order of the trials [default: mtime].
    #[arg(long, value_enum)]
    sort_by: Option<SortBy>,
    /// Folder: add workloopR's time correction (first and last trial share a protocol;
    /// the change between them is removed as linear in mtime).
    #[arg(long)]
    time_correct: bool,
    /// Folder: modification times from a CSV (`file_id,mtime`, seconds or ISO 8601, or
    /// workloopR's `,File_ID,mtime`).
    #[arg(long)]
    mtimes: Option<PathBuf>,
    /// Folder: muscle mass, mg, for mass-specific power (W/kg).
    #[arg(long)]
    mass_mg: Option<f64>,
    /// Folder: phase measured from peak length, not from L0 (workloopR's
    /// `phase_from_peak = TRUE`).
    #[arg(long)]
    phase_from_peak: bool,
}

impl DirArgs {
    /// The first folder-only flag given, if any (they are refused for a single file).
    pub fn given(&self) -> Option<&'static str> {
        [
            (self.pattern.is_some(), "--pattern"),
            (self.keep_cycles.is_some(), "--keep-cycles"),
            (self.sort_by.is_some(), "--sort-by"),
            (self.time_correct, "--time-correct"),
            (self.mtimes.is_some(), "--mtimes"),
            (self.mass_mg.is_some(), "--mass-mg"),
            (self.phase_from_peak, "--phase-from-peak"),
        ]
        .into_iter()
        .find_map(|(on, name)| on.then_some(name))
    }
}

/// What `analyze` passes on for a folder.
pub struct Common<'a> {
    pub dir: &'a Path,
    pub def: CycleDef,
    pub def_name: &'a str,
    pub gear_ratio: f64,
    pub invert_position: bool,
    pub frequency: Option<f64>,
    /// Units of CSV files (a `.ddf` states its own).
    pub length_unit: LengthUnit,
    pub force_unit: ForceUnit,
}

struct Trial {
    file_id: String,
    meta: TrialMeta,
    mtime: f64,
    mean_work: f64,
    mean_power: f64,
    cycles: Vec<CycleResult>,
    protocol: Vec<ProtocolStep>,
    note: Option<String>,
}

fn file_mtime(p: &Path) -> Result<f64, String> {
    let m = fs::metadata(p).and_then(|m| m.modified()).map_err(|e| format!("modification time: {e}"))?;
    Ok(match m.duration_since(UNIX_EPOCH) {
        Ok(d) => d.as_secs_f64(),
        Err(e) => -e.duration().as_secs_f64(),
    })
}

fn one(
    path: &Path,
    c: &Common,
    keep: Keep,
    phase_from_peak: bool,
    mtimes: Option<&HashMap<String, f64>>,
) -> Result<Trial, String> {
    let file_id = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let mut tr = read_trace(path).map_err(|e| e.to_string())?;
    batch::check_workloop(&tr)?;
    tr.length_unit.get_or_insert(c.length_unit);
    tr.force_unit.get_or_insert(c.force_unit);
    let dt = tr.sample_interval().map_err(|e| e.to_string())?;
    let meta = batch::trial_meta(&tr, 1.0 / dt, c.gear_ratio, phase_from_peak);
    if c.invert_position {
        tr.invert_position();
    }
    let freq = match c.frequency.or(meta.cycle_frequency) {
        Some(f) if f > 0.0 && f.is_finite() => f,
        _ => return Err("no sine-wave protocol; give the cycle frequency with --frequency".into()),
    };
    let (l, f) = tr.si(c.gear_ratio).map_err(|e| e.to_string())?;
    let cycles = workloop::analyze(&tr.time_s, &l, &f, 1.0 / dt, freq, c.def);
    let (mean_work, mean_power, kept) = batch::summarize(&cycles, keep)
        .ok_or_else(|| format!("no cycle in {keep}: the file has {} {} cycle(s)", cycles.len(), c.def_name))?;
    let want = keep.last - keep.first + 1;
    let note = (kept < want).then(|| format!("only {kept} of cycles {keep} exist ({} in the file)", cycles.len()));
    let mtime = match mtimes {
        Some(m) => *m.get(&file_id).ok_or("not listed in the --mtimes file")?,
        None => file_mtime(path)?,
    };
    Ok(Trial {
        file_id,
        meta: TrialMeta { cycle_frequency: Some(freq), ..meta },
        mtime,
        mean_work,
        mean_power,
        cycles,
        protocol: tr.protocol,
        note,
    })
}

fn opt<T: std::fmt::Display>(x: Option<T>) -> String {
    x.map_or(String::new(), |v| v.to_string())
}

pub fn run(c: &Common, d: &DirArgs, global: &Global) -> Result<()> {
    let keep = d.keep_cycles.unwrap_or_default();
    let pattern = d.pattern.as_deref().unwrap_or("*.ddf");
    let sort_by = d.sort_by.unwrap_or(SortBy::Mtime);
    if let Some(m) = d.mass_mg
        && !(m > 0.0 && m.is_finite())
    {
        return Err(bad_input(format!("--mass-mg {m} must be > 0")));
    }
    let mtimes: Option<HashMap<String, f64>> = match &d.mtimes {
        None => None,
        Some(p) => {
            let text = fs::read_to_string(p).map_err(|e| bad_input(format!("{}: {e}", p.display())))?;
            let rows = batch::parse_mtimes(&text).map_err(|e| bad_input(format!("{}: {e}", p.display())))?;
            Some(rows.into_iter().collect())
        }
    };
    let paths = batch::list_dir(c.dir, pattern).map_err(|e| bad_input(format!("{}: {e}", c.dir.display())))?;
    if paths.is_empty() {
        return Err(bad_input(format!("{}: no file matches {pattern:?}", c.dir.display())));
    }

    let pb = if global.quiet || global.nested { ProgressBar::hidden() } else { ProgressBar::new(paths.len() as u64) };
    pb.set_style(
        ProgressStyle::with_template("{bar:30} {pos}/{len} files {msg} [{elapsed}]")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let results: Vec<(PathBuf, Result<Trial, String>)> = paths
        .par_iter()
        .map(|p| {
            let r = one(p, c, keep, d.phase_from_peak, mtimes.as_ref());
            pb.inc(1);
            (p.clone(), r)
        })
        .collect();
    pb.finish_and_clear();

    let mut trials = Vec::new();
    let mut failed: Vec<(String, String)> = Vec::new();
    for (p, r) in results {
        match r {
            Ok(t) => trials.push(t),
            Err(e) => {
                failed.push((p.file_name().map_or_else(|| p.display().to_string(), |n| n.to_string_lossy().into()), e))
            }
        }
    }
    if trials.is_empty() {
        let list: Vec<String> = failed.iter().map(|(f, e)| format!("{f}: {e}")).collect();
        return Err(bad_input(format!("no file in {} could be analysed:\n  {}", c.dir.display(), list.join("\n  "))));
    }
    // Run order; the sort is stable, so equal mtimes keep the name order (as R's order()).
    match sort_by {
        SortBy::FileId => trials.sort_by(|a, b| a.file_id.cmp(&b.file_id)),
        SortBy::Mtime => trials.sort_by(|a, b| a.mtime.total_cmp(&b.mtime)),
    }

    let corrected = if d.time_correct {
        let (first, last) = (&trials[0], &trials[trials.len() - 1]);
        if trials.len() < 2 {
            return Err(bad_input("--time-correct needs at least two trials"));
        }
        if first.mtime == last.mtime {
            return Err(bad_input(format!(
                "--time-correct: the first and last trials ({}, {}) have the same mtime; give run times with --mtimes",
                first.file_id, last.file_id
            )));
        }
        if first.protocol != last.protocol {
            return Err(bad_input(format!(
                "--time-correct: the first and last trials in run order ({}, {}) have different protocols; \
                 workloopR's correction assumes they repeat the same trial",
                first.file_id, last.file_id
            )));
        }
        let mt: Vec<f64> = trials.iter().map(|t| t.mtime).collect();
        let w: Vec<f64> = trials.iter().map(|t| t.mean_work).collect();
        let p: Vec<f64> = trials.iter().map(|t| t.mean_power).collect();
        Some((batch::time_correct(&w, &mt), batch::time_correct(&p, &mt)))
    } else {
        None
    };
    let per_kg = d.mass_mg.map(|m| 1.0 / (m * 1e-6));

    // The folder and its trial files are inputs; an --out inside the folder is fine.
    let mut inputs = vec![c.dir.to_path_buf()];
    inputs.extend(paths.iter().cloned());
    if let Some(m) = &d.mtimes {
        inputs.push(m.clone());
    }
    let stage = Staging::new(&global.out_dir("analyze"), global.force, &inputs)?;
    let mut csv = String::from(
        "file_id,cycle_frequency,amplitude,phase,stimulus_pulses,stimulus_frequency,mtime,mean_work,mean_power",
    );
    if corrected.is_some() {
        csv.push_str(",time_corrected_work,time_corrected_power");
    }
    if per_kg.is_some() {
        csv.push_str(",mean_power_w_per_kg");
        if corrected.is_some() {
            csv.push_str(",time_corrected_power_w_per_kg");
        }
    }
    csv.push('\n');
    for (i, t) in trials.iter().enumerate() {
        let m = &t.meta;
        write!(
            csv,
            "{},{},{},{},{},{},{},{},{}",
            t.file_id,
            opt(m.cycle_frequency),
            opt(m.amplitude),
            opt(m.phase),
            opt(m.stimulus_pulses),
            opt(m.stimulus_frequency),
            t.mtime,
            t.mean_work,
            t.mean_power
        )?;
        if let Some((w, p)) = &corrected {
            write!(csv, ",{},{}", w[i], p[i])?;
        }
        if let Some(k) = per_kg {
            write!(csv, ",{}", t.mean_power * k)?;
            if let Some((_, p)) = &corrected {
                write!(csv, ",{}", p[i] * k)?;
            }
        }
        csv.push('\n');
    }
    fs::write(stage.path("trials.csv"), csv).context("writing trials.csv")?;
    let run = crate::input::Provenance::of(None, None::<&()>)?;
    let files: Vec<&Path> = inputs.iter().map(PathBuf::as_path).collect();
    fs::write(stage.path("run.json"), run.run_json("analyze DIR", &files)?).context("writing run.json")?;
    for t in &trials {
        let sub = format!("files/{}", t.file_id);
        fs::create_dir_all(stage.path(&sub)).with_context(|| format!("creating {sub}"))?;
        let mut cc = String::from("cycle,t_start,t_end,work_j,net_power_w,mean_fv_power_w,kept\n");
        for y in &t.cycles {
            writeln!(
                cc,
                "{},{},{},{},{},{},{}",
                y.cycle,
                y.t_start,
                y.t_end,
                y.work_j,
                y.net_power_w,
                y.mean_fv_power_w,
                keep.contains(y.cycle)
            )?;
        }
        fs::write(stage.path(&format!("{sub}/cycles.csv")), cc).with_context(|| format!("writing {sub}/cycles.csv"))?;
    }
    // Mean power in run order (time since the first trial).
    let t0 = trials[0].mtime;
    let mut series = vec![Series {
        name: "mean power".into(),
        points: trials.iter().map(|t| (t.mtime - t0, t.mean_power)).collect(),
        style: Style::Points,
        color: plot::PALETTE[0],
    }];
    if let Some((_, p)) = &corrected {
        series.push(Series {
            name: "time-corrected".into(),
            points: trials.iter().zip(p).map(|(t, p)| (t.mtime - t0, *p)).collect(),
            style: Style::Points,
            color: plot::PALETTE[1],
        });
    }
    plot::write(
        &stage.path("trials"),
        &Chart {
            title: format!("Trials in {} (cycles {keep}, {})", c.dir.display(), c.def_name),
            x_label: "Time since the first trial (s)".into(),
            y_label: "Mean power (W)".into(),
            series,
        },
    )?;
    let dir = stage.commit()?;

    if !global.nested {
        println!(
            "{}: {} trial(s), cycles {keep} ({} definition), gear ratio {}, sorted by {}",
            c.dir.display(),
            trials.len(),
            c.def_name,
            c.gear_ratio,
            if sort_by == SortBy::Mtime { "mtime" } else { "file_id" }
        );
        let mut head =
            String::from("  file_id               pulses  phase %   mtime (s)      mean work (J)   mean power (W)");
        if corrected.is_some() {
            head.push_str("  corr. work (J)   corr. power (W)");
        }
        if per_kg.is_some() {
            head.push_str("  power (W/kg)");
        }
        println!("{head}");
        for (i, t) in trials.iter().enumerate() {
            let mut line = format!(
                "  {:<20}  {:>6}  {:>7}  {:<13}  {:<14.7e}  {:<14.7e}",
                t.file_id,
                opt(t.meta.stimulus_pulses),
                t.meta.phase.map_or(String::new(), |p| format!("{p:.2}")),
                if t.mtime.fract() == 0.0 { format!("{:.0}", t.mtime) } else { format!("{:.3}", t.mtime) },
                t.mean_work,
                t.mean_power
            );
            if let Some((w, p)) = &corrected {
                write!(line, "  {:<15.7e}  {:<15.7e}", w[i], p[i])?;
            }
            if let Some(k) = per_kg {
                write!(line, "  {:<12.5}", t.mean_power * k)?;
            }
            println!("{}", line.trim_end());
            if let Some(n) = &t.note {
                println!("    note: {n}");
            }
        }
        for (f, e) in &failed {
            println!("  FAILED {f}: {e}");
        }
        println!("wrote {}/trials.csv, trials.svg/png and files/<file_id>/cycles.csv", dir.display());
    }
    if !failed.is_empty() {
        let names: Vec<&str> = failed.iter().map(|(f, _)| f.as_str()).collect();
        return Err(bad_input(format!(
            "{} of {} file(s) could not be analysed: {}",
            failed.len(),
            failed.len() + trials.len(),
            names.join(", ")
        )));
    }
    Ok(())
}
