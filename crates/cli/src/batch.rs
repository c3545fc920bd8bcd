//! `hillfit analyze DIR`: every work-loop file of a folder, as workloopR's
//! `read_analyze_wl_dir` + `summarize_wl_trials` (+ `time_correct`), by
//! [`hillfit_data::folder`]: `trials.csv`, one row per trial in run order, and each
//! file's `cycles.csv` under `files/<file_id>/`. A file that cannot be read or analysed
//! is reported and skipped; the command then exits with status 2 after writing the others.

use std::fs;
use std::path::{Path, PathBuf};

use crate::outdir::Staging;
use anyhow::{Context, Result};
use hillfit_data::batch::{self, Keep};
use hillfit_data::folder::{self, Folder, FolderOptions, SortBy};
use rayon::prelude::*;

use crate::{Global, bad_input};

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum SortArg {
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
    sort_by: Option<SortArg>,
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

    /// The options of every file's analysis, from `analyze`'s own (`base`, whose
    /// `keep`, `phase_from_peak` and `mtimes` this sets).
    fn options(&self, mut base: FolderOptions) -> Result<FolderOptions> {
        base.keep = self.keep_cycles.unwrap_or_default();
        base.phase_from_peak = self.phase_from_peak;
        if let Some(p) = &self.mtimes {
            let text = fs::read_to_string(p).map_err(|e| bad_input(format!("{}: {e}", p.display())))?;
            let rows = batch::parse_mtimes(&text).map_err(|e| bad_input(format!("{}: {e}", p.display())))?;
            base.mtimes = Some(rows.into_iter().collect());
        }
        Ok(base)
    }
}

pub fn run(dir: &Path, base: FolderOptions, d: &DirArgs, global: &Global) -> Result<()> {
    let pattern = d.pattern.as_deref().unwrap_or("*.ddf");
    if let Some(m) = d.mass_mg
        && !(m > 0.0 && m.is_finite())
    {
        return Err(bad_input(format!("--mass-mg {m} must be > 0")));
    }
    let o = d.options(base)?;
    let paths = batch::list_dir(dir, pattern).map_err(|e| bad_input(format!("{}: {e}", dir.display())))?;
    if paths.is_empty() {
        return Err(bad_input(format!("{}: no file matches {pattern:?}", dir.display())));
    }
    let template = "{bar:30} {pos}/{len} files {msg} [{elapsed}]";
    let pb = crate::term::bar(global.quiet || global.nested, paths.len() as u64, template);
    let name = |p: &Path| p.file_name().map_or_else(|| p.display().to_string(), |n| n.to_string_lossy().into());
    let results: Vec<_> = paths
        .par_iter()
        .map(|p| {
            let r = folder::trial(p, &o);
            pb.inc(1);
            (name(p), r)
        })
        .collect();
    pb.finish_and_clear();
    let sort_by = if d.sort_by == Some(SortArg::FileId) { SortBy::FileId } else { SortBy::Mtime };
    let f =
        Folder::assemble(results, sort_by, d.time_correct).map_err(|e| bad_input(format!("{}: {e}", dir.display())))?;
    let per_kg = d.mass_mg.map(|m| 1.0 / (m * 1e-6));

    // The folder and its trial files are inputs; an --out inside the folder is fine.
    let mut inputs = vec![dir.to_path_buf()];
    inputs.extend(paths.iter().cloned());
    inputs.extend(d.mtimes.iter().cloned());
    let stage = Staging::new(&global.out_dir("analyze"), global.force, &inputs)?;
    fs::write(stage.path("trials.csv"), f.trials_csv(per_kg)).context("writing trials.csv")?;
    let files: Vec<&Path> = inputs.iter().map(PathBuf::as_path).collect();
    fs::write(stage.path("run.json"), crate::input::run_json("analyze DIR", &files)?).context("writing run.json")?;
    for t in &f.trials {
        let sub = format!("files/{}", t.file_id);
        fs::create_dir_all(stage.path(&sub)).with_context(|| format!("creating {sub}"))?;
        let cc = folder::cycles_csv(&t.cycles, Some(o.keep));
        fs::write(stage.path(&format!("{sub}/cycles.csv")), cc).with_context(|| format!("writing {sub}/cycles.csv"))?;
    }
    // By file, in the table's order (run order unless --sort-by file_id).
    let names: Vec<String> = f.trials.iter().map(|t| t.file_id.clone()).collect();
    // In W/kg of muscle with --mass-mg, else W.
    let k = per_kg.unwrap_or(1.0);
    let power: Vec<f64> = f.trials.iter().map(|t| t.mean_power * k).collect();
    let title = format!("Trials in {} (cycles {}, {})", dir.display(), o.keep, o.def.name());
    let corrected: Option<Vec<f64>> = f.corrected.as_ref().map(|c| c.1.iter().map(|p| p * k).collect());
    let unit = if per_kg.is_some() { "W/kg" } else { "W" };
    crate::figures::runs::trials(&stage.path("trials"), &title, &names, (&power, corrected.as_deref()), unit)?;
    let out = stage.commit()?;
    if !global.nested {
        let order = if sort_by == SortBy::Mtime { "mtime" } else { "file_id" };
        let (n, keep, def, gr) = (f.trials.len(), o.keep, o.def.name(), o.gear_ratio);
        say!("{}: {n} trial(s), cycles {keep} ({def} definition), gear ratio {gr}, sorted by {order}", dir.display())?;
        say!("{}", f.table_text(per_kg).trim_end())?;
        say!(
            "wrote {}/trials.csv, trials.{} and files/<file_id>/cycles.csv",
            out.display(),
            hillfit_plot::formats().names()
        )?;
    }
    if !f.failed.is_empty() {
        let names: Vec<&str> = f.failed.iter().map(|(f, _)| f.as_str()).collect();
        let (bad, all) = (f.failed.len(), f.failed.len() + f.trials.len());
        return Err(bad_input(format!("{bad} of {all} file(s) could not be analysed: {}", names.join(", "))));
    }
    Ok(())
}
