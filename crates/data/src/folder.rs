//! `analyze DIR`'s run over a folder of work-loop files ([`crate::batch`] holds
//! workloopR's pieces): one file's trial ([`trial`]), the trials of the folder put in run
//! order with workloopR's time correction ([`Folder::assemble`]), and the text of
//! `trials.csv` and each file's `cycles.csv`.

use std::collections::HashMap;
use std::fmt::Write as _;
use std::path::Path;
use std::time::UNIX_EPOCH;

use crate::trace::{ForceFlag, LengthFlag};

use crate::batch::{self, Keep, TrialMeta};
use crate::csvout::Table;
use crate::protocol::ProtocolStep;
use crate::read_trace;
use crate::workloop::{self, CycleDef, CycleResult};

/// Run order of the trials.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SortBy {
    /// File name.
    FileId,
    /// Modification time (or the `--mtimes` file's), workloopR's default.
    Mtime,
}

/// How every file of the folder is analysed.
#[derive(Debug, Clone)]
pub struct FolderOptions {
    pub def: CycleDef,
    pub gear_ratio: f64,
    /// Position × −1 after the `.ddf` metadata are read (workloopR's `invert_position`).
    pub invert_position: bool,
    /// Cycle frequency, Hz, for files without a sine-wave protocol.
    pub frequency: Option<f64>,
    /// Units of CSV files whose columns state none (a `.ddf` states its own; so may a
    /// CSV header or a `# hillfit synth:` line); `None` refuses such a file.
    pub length_unit: Option<LengthFlag>,
    pub force_unit: Option<ForceFlag>,
    pub keep: Keep,
    pub phase_from_peak: bool,
    /// Modification times by file name (`--mtimes`), instead of the files'.
    pub mtimes: Option<HashMap<String, f64>>,
}

/// One analysed file.
pub struct FolderTrial {
    pub file_id: String,
    pub meta: TrialMeta,
    pub mtime: f64,
    /// Mean work, J, and mean power (of the cycles' mean `F·v`), W, over the kept cycles.
    pub mean_work: f64,
    pub mean_power: f64,
    pub cycles: Vec<CycleResult>,
    pub protocol: Vec<ProtocolStep>,
    /// Said when fewer cycles than asked for were kept.
    pub note: Option<String>,
}

/// Why a file of the folder, or the folder as a whole, cannot be analysed (the messages
/// name the options of `hillfit analyze DIR` they concern).
#[derive(Debug, thiserror::Error)]
pub enum FolderError {
    /// The file cannot be read.
    #[error(transparent)]
    Read(#[from] crate::ReadError),
    /// The file's protocol is a twitch or a tetanus.
    #[error("not a work loop: the protocol is a {0}")]
    NotWorkLoop(&'static str),
    /// No cycle frequency given and none in the file.
    #[error("no sine-wave protocol; give the cycle frequency with --frequency")]
    NoFrequency,
    /// None of the kept cycles is in the file.
    #[error("no cycle in {keep}: the file has {found} {def} cycle(s)")]
    NoKeptCycle { keep: Keep, found: usize, def: &'static str },
    /// The file is not in the `--mtimes` file.
    #[error("not listed in the --mtimes file")]
    NoMtime,
    /// The file's modification time cannot be read.
    #[error("modification time: {0}")]
    Mtime(std::io::Error),
    /// No file of the folder could be analysed: each file's reason.
    #[error("no file could be analysed:\n  {}", failed.iter().map(|(f, e)| format!("{f}: {e}")).collect::<Vec<_>>().join("\n  "))]
    NoneAnalysed { failed: Vec<(String, FolderError)> },
    /// `--time-correct` with fewer than two trials.
    #[error("--time-correct needs at least two trials")]
    TooFewToCorrect,
    /// `--time-correct` with the first and last trials at one time.
    #[error(
        "--time-correct: the first and last trials ({first}, {last}) have the same mtime; give run times with --mtimes"
    )]
    SameMtime { first: String, last: String },
    /// `--time-correct` with the first and last trials of different protocols.
    #[error(
        "--time-correct: the first and last trials in run order ({first}, {last}) have different protocols; \
         workloopR's correction assumes they repeat the same trial"
    )]
    OtherProtocols { first: String, last: String },
}

/// Seconds since 1970 as an ISO 8601 UTC time, `2014-08-26T00:56:36Z` (milliseconds
/// when the time has a fraction). Days to a civil date by H. Hinnant's algorithm.
pub fn iso_utc(secs: f64) -> String {
    if !secs.is_finite() || secs.abs() > 1e13 {
        return secs.to_string();
    }
    let ms = (secs * 1000.0).round() as i64;
    let (days, rem) = (ms.div_euclid(86_400_000), ms.rem_euclid(86_400_000));
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    let (h, mi, s, frac) = (rem / 3_600_000, rem / 60_000 % 60, rem / 1000 % 60, rem % 1000);
    let frac = if frac == 0 { String::new() } else { format!(".{frac:03}") };
    format!("{y:04}-{m:02}-{d:02}T{h:02}:{mi:02}:{s:02}{frac}Z")
}

fn file_mtime(p: &Path) -> Result<f64, FolderError> {
    let m = std::fs::metadata(p).and_then(|m| m.modified()).map_err(FolderError::Mtime)?;
    Ok(match m.duration_since(UNIX_EPOCH) {
        Ok(d) => d.as_secs_f64(),
        Err(e) => -e.duration().as_secs_f64(),
    })
}

/// Read and analyse one work-loop file of the folder; the message says why it failed.
///
/// # Errors
///
/// A [`FolderError`] saying why the file cannot be analysed.
pub fn trial(path: &Path, o: &FolderOptions) -> Result<FolderTrial, FolderError> {
    let file_id = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let mut tr = read_trace(path)?;
    if let Some(kind) = batch::not_a_work_loop(&tr) {
        return Err(FolderError::NotWorkLoop(kind));
    }
    tr.resolve_units(o.length_unit, o.force_unit, ("--length-unit", "--force-unit"))?;
    let dt = tr.sample_interval()?;
    let mut meta = batch::trial_meta(&tr, 1.0 / dt, o.gear_ratio, o.phase_from_peak);
    if meta.stimulus_pulses.is_none() {
        // A file without a protocol (a CSV): pulses, pulse frequency and phase from its
        // stimulus channel, one train per cycle of the given frequency.
        meta = batch::meta_from_stim(&tr, 1.0 / dt, o.frequency.or(meta.cycle_frequency), o.phase_from_peak, meta);
    }
    if o.invert_position {
        tr.invert_position();
    }
    let freq = match o.frequency.or(meta.cycle_frequency) {
        Some(f) if f > 0.0 && f.is_finite() => f,
        _ => return Err(FolderError::NoFrequency),
    };
    let (l, f) = tr.si(o.gear_ratio)?;
    let cycles = workloop::analyze(&tr.time_s, &l, &f, 1.0 / dt, freq, o.def);
    let keep = o.keep;
    let (mean_work, mean_power, kept) = batch::summarize(&cycles, keep).ok_or_else(|| FolderError::NoKeptCycle {
        keep,
        found: cycles.len(),
        def: o.def.name(),
    })?;
    let want = keep.last - keep.first + 1;
    let note = (kept < want).then(|| format!("only {kept} of cycles {keep} exist ({} in the file)", cycles.len()));
    let mtime = match &o.mtimes {
        Some(m) => *m.get(&file_id).ok_or(FolderError::NoMtime)?,
        None => file_mtime(path)?,
    };
    let meta = TrialMeta { cycle_frequency: Some(freq), ..meta };
    Ok(FolderTrial { file_id, meta, mtime, mean_work, mean_power, cycles, protocol: tr.protocol, note })
}

/// The folder's trials in run order, with the files that failed.
pub struct Folder {
    pub trials: Vec<FolderTrial>,
    /// `(file name, why)` of each file that could not be analysed.
    pub failed: Vec<(String, FolderError)>,
    /// Time-corrected mean work and power per trial (`--time-correct`).
    pub corrected: Option<(Vec<f64>, Vec<f64>)>,
}

impl Folder {
    /// Put the files' results in run order (a stable sort: equal mtimes keep the name
    /// order, as R's `order()`), and apply workloopR's time correction when asked; the
    /// message says why the folder cannot be summarised.
    ///
    /// # Errors
    ///
    /// [`FolderError::NoneAnalysed`] when no file could be, and the time correction's
    /// refusals.
    pub fn assemble(
        results: Vec<(String, Result<FolderTrial, FolderError>)>,
        sort_by: SortBy,
        time_correct: bool,
    ) -> Result<Folder, FolderError> {
        let (mut trials, mut failed) = (Vec::new(), Vec::new());
        for (name, r) in results {
            match r {
                Ok(t) => trials.push(t),
                Err(e) => failed.push((name, e)),
            }
        }
        if trials.is_empty() {
            return Err(FolderError::NoneAnalysed { failed });
        }
        match sort_by {
            SortBy::FileId => trials.sort_by(|a, b| a.file_id.cmp(&b.file_id)),
            SortBy::Mtime => trials.sort_by(|a, b| a.mtime.total_cmp(&b.mtime)),
        }
        let corrected = if time_correct { Some(corrections(&trials)?) } else { None };
        Ok(Folder { trials, failed, corrected })
    }

    /// `trials.csv`, with mass-specific power columns when `per_kg` (1 / mass in kg).
    pub fn trials_csv(&self, per_kg: Option<f64>) -> String {
        let opt = |x: Option<String>| x.unwrap_or_default();
        let mut header = vec![
            "file_id",
            "cycle_frequency",
            "amplitude",
            "phase",
            "stimulus_pulses",
            "stimulus_frequency",
            "mtime",
            "mean_work",
            "mean_power",
        ];
        if self.corrected.is_some() {
            header.extend(["time_corrected_work", "time_corrected_power"]);
        }
        if per_kg.is_some() {
            header.push("mean_power_w_per_kg");
            if self.corrected.is_some() {
                header.push("time_corrected_power_w_per_kg");
            }
        }
        // The run time as a reader sees it (the `mtime` column keeps workloopR's seconds).
        header.push("mtime_utc");
        let mut csv = Table::header(header);
        for (i, t) in self.trials.iter().enumerate() {
            let m = &t.meta;
            let s = |x: Option<f64>| opt(x.map(|v| v.to_string()));
            let pulses = opt(m.stimulus_pulses.map(|v| v.to_string()));
            let mut row = vec![
                t.file_id.clone(),
                s(m.cycle_frequency),
                s(m.amplitude),
                s(m.phase),
                pulses,
                s(m.stimulus_frequency),
                t.mtime.to_string(),
                t.mean_work.to_string(),
                t.mean_power.to_string(),
            ];
            if let Some((w, p)) = &self.corrected {
                row.extend([w[i].to_string(), p[i].to_string()]);
            }
            if let Some(k) = per_kg {
                row.push((t.mean_power * k).to_string());
                if let Some((_, p)) = &self.corrected {
                    row.push((p[i] * k).to_string());
                }
            }
            row.push(iso_utc(t.mtime));
            csv.push(row);
        }
        csv.finish()
    }

    /// The trials as a table for the terminal (with a line per note and per failed file).
    pub fn table_text(&self, per_kg: Option<f64>) -> String {
        let mut out = String::from(
            "  file_id               pulses  phase %   run time (UTC)        mean work (J)   mean power (W)",
        );
        if self.corrected.is_some() {
            out.push_str("  corr. work (J)   corr. power (W)");
        }
        if per_kg.is_some() {
            out.push_str("  power (W/kg)");
        }
        out.push('\n');
        for (i, t) in self.trials.iter().enumerate() {
            let pulses = t.meta.stimulus_pulses.map_or(String::new(), |p| p.to_string());
            let phase = t.meta.phase.map_or(String::new(), |p| format!("{p:.2}"));
            let mtime = iso_utc(t.mtime);
            let mut line = format!(
                "  {:<20}  {pulses:>6}  {phase:>7}  {mtime:<20}  {:<14.7e}  {:<14.7e}",
                t.file_id, t.mean_work, t.mean_power
            );
            if let Some((w, p)) = &self.corrected {
                let _ = write!(line, "  {:<15.7e}  {:<15.7e}", w[i], p[i]);
            }
            if let Some(k) = per_kg {
                let _ = write!(line, "  {:<12.5}", t.mean_power * k);
            }
            out.push_str(line.trim_end());
            out.push('\n');
            if let Some(n) = &t.note {
                let _ = writeln!(out, "    note: {n}");
            }
        }
        for (name, e) in &self.failed {
            let _ = writeln!(out, "  FAILED {name}: {e}");
        }
        out
    }
}

/// workloopR's `time_correct` of mean work and power, after checking that the first
/// and last trials repeat one protocol at different times.
fn corrections(trials: &[FolderTrial]) -> Result<(Vec<f64>, Vec<f64>), FolderError> {
    let (first, last) = (&trials[0], &trials[trials.len() - 1]);
    if trials.len() < 2 {
        return Err(FolderError::TooFewToCorrect);
    }
    let names = || (first.file_id.clone(), last.file_id.clone());
    if first.mtime == last.mtime {
        let (first, last) = names();
        return Err(FolderError::SameMtime { first, last });
    }
    if first.protocol != last.protocol {
        let (first, last) = names();
        return Err(FolderError::OtherProtocols { first, last });
    }
    let mt: Vec<f64> = trials.iter().map(|t| t.mtime).collect();
    let w: Vec<f64> = trials.iter().map(|t| t.mean_work).collect();
    let p: Vec<f64> = trials.iter().map(|t| t.mean_power).collect();
    Ok((batch::time_correct(&w, &mt), batch::time_correct(&p, &mt)))
}

/// A file's `cycles.csv`: every cycle, and whether it is among the kept ones.
pub fn cycles_csv(cycles: &[CycleResult], keep: Option<Keep>) -> String {
    let mut header = vec!["cycle", "t_start", "t_end", "work_j", "net_power_w", "mean_fv_power_w"];
    if keep.is_some() {
        header.push("kept");
    }
    let mut cc = Table::header(header);
    for y in cycles {
        let mut row = vec![y.cycle.to_string()];
        row.extend([y.t_start, y.t_end, y.work_j, y.net_power_w, y.mean_fv_power_w].map(|x| x.to_string()));
        if let Some(k) = keep {
            row.push(k.contains(y.cycle).to_string());
        }
        cc.push(row);
    }
    cc.finish()
}

#[cfg(test)]
mod iso_tests {
    use super::iso_utc;

    #[test]
    fn unix_seconds_read_as_utc_dates() {
        assert_eq!(iso_utc(0.0), "1970-01-01T00:00:00Z");
        assert_eq!(iso_utc(1_409_014_596.0), "2014-08-26T00:56:36Z");
        assert_eq!(iso_utc(951_782_400.0), "2000-02-29T00:00:00Z");
        assert_eq!(iso_utc(1_735_689_599.5), "2024-12-31T23:59:59.500Z");
        assert_eq!(iso_utc(-1.0), "1969-12-31T23:59:59Z");
    }
}
