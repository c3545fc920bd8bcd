//! Twitch and tetanus kinetics as workloopR's `isometric_timing` (Baliga & Senthivasan
//! 2019), with its definitions kept exactly:
//!
//! * the stimulus is the first sample at which the `Stim` channel is on (`which.max`),
//!   the peak the first sample of maximum force;
//! * a set point at `p` % is the force `p/100 · (F_peak − F_stim) + F_stim`: the force at
//!   the stimulus is the baseline;
//! * a rising set point is the **first** sample of the whole record whose force is
//!   strictly above that force, a relaxing set point the **last** such sample (so the
//!   reported sample lies on or just above the set point, never interpolated);
//! * a tetanus reports no relaxing points;
//! * every sample is used, including the all-zero row an Aurora DMC writes at the end of
//!   a `.ddf` file (workloopR keeps it; it can only matter when the force at the stimulus
//!   is negative, and [`Timing::last_row_used`] tells when it did);
//! * sample `k` (0-based) of a `.ddf` file is timed at `(k + 1)/fs`, as workloopR's
//!   `read_ddf` does, where hillfit's reader gives `k/fs` ([`workloopr_times`]).
//!
//! Beyond workloopR: time to peak, the twitch's half-relaxation time (peak to the last
//! sample above 50 % of the developed force) and the developed force
//! `F_peak − F_stim` used for the twitch/tetanus ratio.

use crate::csvout::Table;
use crate::error::ReadError;
use crate::protocol::Action;
use crate::trace::Trace;

/// Isometric experiment type, as workloopR's classes `twitch` and `tetanus`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    Twitch,
    Tetanus,
}

impl Kind {
    pub fn name(self) -> &'static str {
        match self {
            Kind::Twitch => "twitch",
            Kind::Tetanus => "tetanus",
        }
    }
}

/// What the `.ddf` protocol says the experiment is, as workloopR's `read_ddf` decides
/// it: by the first protocol action that is a stimulus. `Ok(None)` when the trace has no
/// protocol (a CSV); an error for a work-loop (`Stimulus-Train`) protocol.
pub fn protocol_kind(tr: &Trace) -> Result<Option<Kind>, ReadError> {
    for step in &tr.protocol {
        match step.action {
            Action::StimulusTwitch { .. } => return Ok(Some(Kind::Twitch)),
            Action::StimulusTetanus { .. } => return Ok(Some(Kind::Tetanus)),
            Action::StimulusTrain { .. } => {
                return Err(ReadError::file(
                    &tr.source,
                    "the protocol is a work loop (Stimulus-Train), not an isometric twitch or tetanus",
                ));
            }
            _ => {}
        }
    }
    Ok(None)
}

/// The kind of a trace without a protocol, from its stimulus channel: one pulse is a
/// twitch, more are a tetanus (workloopR leaves this to the user, `as_muscle_stim(type=)`).
pub fn kind_from_pulses(tr: &Trace) -> Kind {
    if tr.pulse_times().len() > 1 { Kind::Tetanus } else { Kind::Twitch }
}

/// Whether `tr` came from a `.ddf` file (by its source name).
pub fn is_ddf(tr: &Trace) -> bool {
    std::path::Path::new(&tr.source).extension().and_then(|e| e.to_str()).is_some_and(|e| e.eq_ignore_ascii_case("ddf"))
}

/// Sample times as workloopR reports them: `(k + 1)/fs` for sample `k` of a `.ddf`
/// file (its `read_ddf` numbers rows from 1), the file's own times otherwise (its
/// `as_muscle_stim` keeps a `Time` column as given).
pub fn workloopr_times(tr: &Trace) -> Result<Vec<f64>, ReadError> {
    if !is_ddf(tr) {
        return Ok(tr.time_s.clone());
    }
    let n = tr.time_s.len();
    if n < 2 {
        return Ok(vec![0.0; n]);
    }
    tr.sample_interval()?;
    // The rate the reader divided by: (n − 1) intervals over the record; a whole number
    // of hertz is restored exactly so that times are k/fs as R computes them.
    let mut fs = (n - 1) as f64 / (tr.time_s[n - 1] - tr.time_s[0]);
    if (fs - fs.round()).abs() < 1e-9 * fs {
        fs = fs.round();
    }
    Ok((0..n).map(|k| (k + 1) as f64 / fs).collect())
}

/// Why isometric timing cannot be read from a trace, or from the set points asked for.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TimingError {
    /// A set point outside (0, 100) percent; `what` is `rising` or `relaxing`.
    #[error("{what} set point {value} must lie strictly between 0 and 100 (percent)")]
    SetPointRange { what: &'static str, value: f64 },
    /// A set point given twice.
    #[error("{what} set point {value} is given twice")]
    SetPointTwice { what: &'static str, value: f64 },
    /// No samples, or times and forces of different lengths.
    #[error("no samples, or times and forces of different lengths")]
    Samples,
    /// No stimulus channel.
    #[error("no stimulus channel: the stimulus time is needed for the baseline")]
    NoStimulus,
    /// A stimulus channel that is never on.
    #[error("the stimulus channel is never on")]
    NeverOn,
}

/// Check set points (percent): each finite, strictly inside (0, 100), no repeats.
///
/// # Errors
///
/// [`TimingError::SetPointRange`] or [`TimingError::SetPointTwice`], naming the point.
pub fn check_set_points(what: &'static str, points: &[f64]) -> Result<(), TimingError> {
    for (i, &p) in points.iter().enumerate() {
        if !(p.is_finite() && p > 0.0 && p < 100.0) {
            return Err(TimingError::SetPointRange { what, value: p });
        }
        if points[..i].contains(&p) {
            return Err(TimingError::SetPointTwice { what, value: p });
        }
    }
    Ok(())
}

/// A set point's column suffix, as R's `paste0` prints the percent (`10`, `12.5`).
pub fn label(percent: f64) -> String {
    format!("{percent}")
}

/// One located set point.
#[derive(Clone, Debug, PartialEq)]
pub struct SetPoint {
    /// Percent of force development (rising) or of relaxation (relaxing).
    pub percent: f64,
    /// The force the sample must exceed.
    pub threshold: f64,
    /// The chosen sample (0-based); `None` when no sample exceeds the threshold.
    pub index: Option<usize>,
    pub time: f64,
    pub force: f64,
}

/// The result of [`isometric_timing`] for one trace.
#[derive(Clone, Debug, PartialEq)]
pub struct Timing {
    pub kind: Kind,
    pub stim_index: usize,
    pub time_stim: f64,
    pub force_stim: f64,
    pub peak_index: usize,
    pub time_peak: f64,
    pub force_peak: f64,
    pub rising: Vec<SetPoint>,
    /// Empty for a tetanus.
    pub relaxing: Vec<SetPoint>,
    /// The 50 % relaxation point (twitch only), whatever the relaxing set points.
    pub half_relaxation: Option<SetPoint>,
    /// Whether any relaxing point (or the half-relaxation point) is the record's last
    /// sample: the force never fell below it, or the final row decided it.
    pub last_row_used: bool,
}

impl Timing {
    /// `time_peak − time_stim`, s.
    pub fn time_to_peak(&self) -> f64 {
        self.time_peak - self.time_stim
    }

    /// Twitch half-relaxation time: from the peak to the last sample above 50 % of the
    /// developed force, s.
    pub fn half_relaxation_time(&self) -> Option<f64> {
        self.half_relaxation.as_ref().filter(|s| s.index.is_some()).map(|s| s.time - self.time_peak)
    }

    /// Developed force `F_peak − F_stim`, in the force's units.
    pub fn developed_force(&self) -> f64 {
        self.force_peak - self.force_stim
    }
}

/// First index of the maximum (R's `which.max`; NaN never wins).
fn which_max(x: &[f64]) -> usize {
    let mut best = 0;
    for (i, &v) in x.iter().enumerate() {
        if v > x[best] || x[best].is_nan() {
            best = i;
        }
    }
    best
}

/// workloopR's `isometric_timing` on `time` (as workloopR gives it, see
/// [`workloopr_times`]), `force` (after the gear ratio) and the stimulus channel.
/// Set points are in percent and must have passed [`check_set_points`]. For a tetanus
/// the relaxing set points are ignored, as in workloopR.
///
/// # Errors
///
/// [`TimingError::Samples`], [`TimingError::NoStimulus`] or [`TimingError::NeverOn`].
pub fn isometric_timing(
    time: &[f64],
    force: &[f64],
    stim: &[bool],
    kind: Kind,
    rising: &[f64],
    relaxing: &[f64],
) -> Result<Timing, TimingError> {
    if force.is_empty() || time.len() != force.len() {
        return Err(TimingError::Samples);
    }
    if stim.len() != force.len() {
        return Err(TimingError::NoStimulus);
    }
    // which.max(Stim) for a 0/1 channel: the first sample that is on. workloopR returns
    // the first sample when the channel is never on; that is refused here.
    let stim_index = stim.iter().position(|&s| s).ok_or(TimingError::NeverOn)?;
    let peak_index = which_max(force);
    let (fs, fp) = (force[stim_index], force[peak_index]);
    let n = force.len();
    let point = |percent: f64, index: Option<usize>, threshold: f64| SetPoint {
        percent,
        threshold,
        index,
        time: index.map_or(f64::NAN, |i| time[i]),
        force: index.map_or(f64::NAN, |i| force[i]),
    };
    // Same arithmetic as R: (p / 100) * (F_peak − F_stim) + F_stim.
    let threshold = |p: f64| p / 100.0 * (fp - fs) + fs;
    let rise: Vec<SetPoint> = rising
        .iter()
        .map(|&p| {
            let t = threshold(p);
            point(p, force.iter().position(|&f| f > t), t)
        })
        .collect();
    let relax_at = |p: f64| {
        let t = threshold(p);
        point(p, force.iter().rposition(|&f| f > t), t)
    };
    let (relax, half) = match kind {
        Kind::Twitch => (relaxing.iter().map(|&p| relax_at(p)).collect::<Vec<_>>(), Some(relax_at(50.0))),
        Kind::Tetanus => (Vec::new(), None),
    };
    let last_row_used = relax.iter().chain(half.iter()).any(|s| s.index == Some(n - 1));
    Ok(Timing {
        kind,
        stim_index,
        time_stim: time[stim_index],
        force_stim: fs,
        peak_index,
        time_peak: time[peak_index],
        force_peak: fp,
        rising: rise,
        relaxing: relax,
        half_relaxation: half,
        last_row_used,
    })
}

/// Read-side convenience: the kind (the protocol's, else `fallback`, else from the
/// pulses), workloopR's times and the force × `gear_ratio`, then [`isometric_timing`].
pub fn analyze_trace(
    tr: &Trace,
    fallback: Option<Kind>,
    gear_ratio: f64,
    rising: &[f64],
    relaxing: &[f64],
) -> Result<Timing, ReadError> {
    let kind = match protocol_kind(tr)? {
        Some(k) => k,
        None => fallback.unwrap_or_else(|| kind_from_pulses(tr)),
    };
    let time = workloopr_times(tr)?;
    let force: Vec<f64> = tr.force.iter().map(|f| f * gear_ratio).collect();
    isometric_timing(&time, &force, &tr.stim, kind, rising, relaxing)
        .map_err(|e| ReadError::file(&tr.source, e.to_string()))
}

/// One file of `hillfit isometric`: its name, force unit, workloopR's times, the force
/// after the gear ratio, and the timing.
pub struct IsometricFile {
    /// The file name (workloopR's `file_id`).
    pub id: String,
    /// `mN`, `N` or `file units`.
    pub unit: &'static str,
    /// The plotted samples: without the `.ddf` artefact row ([`crate::Trace::artefact_rows`]).
    pub time: Vec<f64>,
    pub force: Vec<f64>,
    pub timing: Timing,
    /// Rows of the file's end-of-record artefact the timing reads (as workloopR does)
    /// and the plot leaves out.
    pub artefact_rows: usize,
}

/// Read and time one isometric file ([`analyze_trace`]).
pub fn analyze_file(
    path: &std::path::Path,
    fallback: Option<Kind>,
    gear_ratio: f64,
    rising: &[f64],
    relaxing: &[f64],
) -> Result<IsometricFile, ReadError> {
    use crate::options::ForceUnit;
    let tr = crate::read_trace(path)?;
    let timing = analyze_trace(&tr, fallback, gear_ratio, rising, relaxing)?;
    let unit = match tr.force_unit {
        Some(ForceUnit::MN) => "mN",
        Some(ForceUnit::N) => "N",
        _ => "file units",
    };
    let n = tr.data_len();
    let mut time = workloopr_times(&tr)?;
    time.truncate(n);
    Ok(IsometricFile {
        id: path.file_name().map_or_else(|| path.display().to_string(), |n| n.to_string_lossy().into_owned()),
        unit,
        time,
        force: tr.force[..n].iter().map(|f| f * gear_ratio).collect(),
        timing,
        artefact_rows: tr.time_s.len() - n,
    })
}

impl IsometricFile {
    /// The timing for the terminal (`stem` names its plot).
    pub fn summary_text(&self, stem: &str, gear_ratio: f64) -> String {
        use std::fmt::Write as _;
        let (t, mut o) = (&self.timing, String::new());
        let _ = writeln!(o, "{} ({}, force in {}, gear ratio {gear_ratio}):", self.id, t.kind.name(), self.unit);
        let _ = writeln!(o, "  stimulus        {:>9.4} s  {:>12.4}", t.time_stim, t.force_stim);
        let _ = writeln!(o, "  peak            {:>9.4} s  {:>12.4}", t.time_peak, t.force_peak);
        for s in &t.rising {
            let _ =
                writeln!(o, "  rising {:<8} {:>9.4} s  {:>12.4}", format!("{}%", label(s.percent)), s.time, s.force);
        }
        for s in &t.relaxing {
            let _ =
                writeln!(o, "  relaxing {:<6} {:>9.4} s  {:>12.4}", format!("{}%", label(s.percent)), s.time, s.force);
        }
        let half = t.half_relaxation_time().map_or(String::new(), |h| format!(", half-relaxation {h:.4} s"));
        let (peak, dev) = (t.time_to_peak(), t.developed_force());
        let _ = writeln!(o, "  time to peak {peak:.4} s{half}, developed force {dev:.4}   plot {stem}.svg");
        if t.last_row_used {
            o.push_str("  note: a relaxing point is the record's last sample (force never fell below it)\n");
        }
        if self.artefact_rows > 0 {
            o.push_str(
                "  note: the last row (every channel 0 V) is the DMC software's end-of-record artefact: the plot \
                 leaves it out; the timing reads it, as workloopR does\n",
            );
        }
        o
    }
}

fn cell(x: f64) -> String {
    if x.is_finite() { format!("{x}") } else { String::new() }
}

/// The numeric columns of `isometric.csv` with their names, one value per file, NaN for
/// an empty cell: stimulus and peak, each rising and relaxing set point (relaxing
/// columns when any file is a twitch; a tetanus leaves them empty), time to peak,
/// half-relaxation time and developed force.
pub fn columns(files: &[IsometricFile], rising: &[f64], relaxing: &[f64]) -> (Vec<String>, Vec<Vec<f64>>) {
    let relaxing: &[f64] = if files.iter().any(|f| f.timing.kind == Kind::Twitch) { relaxing } else { &[] };
    let mut names: Vec<String> = ["time_stim", "force_stim", "time_peak", "force_peak"].map(String::from).to_vec();
    for (what, points) in [("rising", rising), ("relaxing", relaxing)] {
        for p in points {
            names.push(format!("time_{what}_{}", label(*p)));
            names.push(format!("force_{what}_{}", label(*p)));
        }
    }
    names.extend(["time_to_peak", "half_relaxation_time", "developed_force"].map(String::from));
    let point = |s: Option<&SetPoint>| match s {
        Some(s) if s.index.is_some() => [s.time, s.force],
        _ => [f64::NAN, f64::NAN],
    };
    let mut cols: Vec<Vec<f64>> = vec![Vec::new(); names.len()];
    for f in files {
        let t = &f.timing;
        let mut v = vec![t.time_stim, t.force_stim, t.time_peak, t.force_peak];
        v.extend(t.rising.iter().flat_map(|s| point(Some(s))));
        v.extend((0..relaxing.len()).flat_map(|i| point(t.relaxing.get(i))));
        v.extend([t.time_to_peak(), t.half_relaxation_time().unwrap_or(f64::NAN), t.developed_force()]);
        for (c, x) in cols.iter_mut().zip(v) {
            c.push(x);
        }
    }
    (names, cols)
}

/// `isometric.csv`: one row per file, `file_id`, workloopR's columns, `type`, then the
/// kinetics of [`columns`] (empty cells for NaN).
pub fn table_csv(files: &[IsometricFile], rising: &[f64], relaxing: &[f64]) -> String {
    let (names, cols) = columns(files, rising, relaxing);
    let at = names.len() - 3;
    let mut header = vec!["file_id"];
    header.extend(names[..at].iter().map(String::as_str));
    header.push("type");
    header.extend(names[at..].iter().map(String::as_str));
    let mut csv = Table::header(header);
    for (i, f) in files.iter().enumerate() {
        let mut row = vec![f.id.clone()];
        row.extend(cols[..at].iter().map(|c| cell(c[i])));
        row.push(f.timing.kind.name().to_owned());
        row.extend(cols[at..].iter().map(|c| cell(c[i])));
        csv.push(row);
    }
    csv.finish()
}

/// Twitch/tetanus ratios of developed force, for every twitch–tetanus pair of files:
/// `(twitch file, tetanus file, twitch force, tetanus force)`.
pub fn ratios(files: &[IsometricFile]) -> Vec<(String, String, f64, f64)> {
    let of = |k: Kind| files.iter().filter(move |f| f.timing.kind == k);
    let mut out = Vec::new();
    for tw in of(Kind::Twitch) {
        for te in of(Kind::Tetanus) {
            out.push((tw.id.clone(), te.id.clone(), tw.timing.developed_force(), te.timing.developed_force()));
        }
    }
    out
}

/// `ratio.csv` of [`ratios`].
pub fn ratio_csv(ratios: &[(String, String, f64, f64)]) -> String {
    let mut r = Table::header(["twitch_file", "tetanus_file", "twitch_force", "tetanus_force", "twitch_tetanus_ratio"]);
    for (a, b, fa, fb) in ratios {
        r.push([a.clone(), b.clone(), fa.to_string(), fb.to_string(), (fa / fb).to_string()]);
    }
    r.finish()
}

/// File names made unique for plot names (characters other than letters, digits and
/// `._-` become `_`; a repeated name gets `-2`, `-3`…).
pub fn plot_stems(files: &[IsometricFile]) -> Vec<String> {
    let mut out: Vec<String> = Vec::new();
    for f in files {
        let base: String =
            f.id.chars().map(|c| if c.is_alphanumeric() || "._-".contains(c) { c } else { '_' }).collect();
        let mut stem = base.clone();
        let mut k = 2;
        while out.contains(&stem) {
            stem = format!("{base}-{k}");
            k += 1;
        }
        out.push(stem);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn set_points_are_first_above_rising_and_last_above_relaxing() {
        let t: Vec<f64> = (0..9).map(|k| k as f64).collect();
        let f = [1.0, 1.0, 2.0, 5.0, 11.0, 8.0, 5.0, 3.0, 1.0];
        let s = [false, true, true, false, false, false, false, false, false];
        let r = isometric_timing(&t, &f, &s, Kind::Twitch, &[50.0], &[50.0]).unwrap();
        assert_eq!((r.stim_index, r.peak_index), (1, 4));
        // Threshold 6: first sample above is index 4 (11), last is index 5 (8).
        assert_eq!(r.rising[0].index, Some(4));
        assert_eq!(r.relaxing[0].index, Some(5));
        assert_eq!(r.half_relaxation_time(), Some(1.0));
        let r = isometric_timing(&t, &f, &s, Kind::Tetanus, &[50.0], &[50.0]).unwrap();
        assert!(r.relaxing.is_empty() && r.half_relaxation.is_none());
    }

    #[test]
    fn set_points_outside_the_open_interval_are_refused() {
        for bad in [0.0, 100.0, -1.0, 101.0, f64::NAN] {
            assert!(check_set_points("rising", &[10.0, bad]).is_err(), "{bad}");
        }
        assert!(check_set_points("rising", &[10.0, 10.0]).is_err());
        assert!(check_set_points("rising", &[0.5, 99.5]).is_ok());
        assert_eq!(label(12.5), "12.5");
        assert_eq!(label(10.0), "10");
    }
}
