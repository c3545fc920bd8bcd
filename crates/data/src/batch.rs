//! A folder of work-loop trials, as workloopR's `read_analyze_wl_dir`,
//! `summarize_wl_trials` and `time_correct` (Baliga & Senthivasan 2019):
//!
//! * the trial's metadata come from the `.ddf` protocol as workloopR's `read_ddf` takes
//!   them: the cycle frequency and amplitude from the first `Sine Wave` row (the
//!   amplitude ÷ gear ratio, as `fix_GR` does), the pulses and pulse frequency from the
//!   first stimulus row, and the phase from the first `Stim` sample and the first
//!   position maximum (see [`phase`]);
//! * mean work and mean power are the means over the kept cycles of the cycle work and of
//!   the mean of `F·v` (workloopR's `Mean_Work`, `Mean_Power`);
//! * the time correction removes the change from the first to the last trial as a
//!   linear function of `mtime` ([`time_correct`]).

use std::path::{Path, PathBuf};

use crate::protocol::Action;
use crate::trace::Trace;
use crate::workloop::CycleResult;

/// Match a file name against a glob with `*` (any run, also empty) and `?` (one
/// character); everything else matches itself.
pub fn glob_match(pattern: &str, name: &str) -> bool {
    let (p, n): (Vec<char>, Vec<char>) = (pattern.chars().collect(), name.chars().collect());
    let (mut i, mut j) = (0, 0);
    let mut star: Option<(usize, usize)> = None;
    while j < n.len() {
        if i < p.len() && (p[i] == '?' || (p[i] != '*' && p[i] == n[j])) {
            i += 1;
            j += 1;
        } else if i < p.len() && p[i] == '*' {
            star = Some((i, j));
            i += 1;
        } else if let Some((si, sj)) = star {
            i = si + 1;
            j = sj + 1;
            star = Some((si, sj + 1));
        } else {
            return false;
        }
    }
    p[i..].iter().all(|&c| c == '*')
}

/// Regular files in `dir` whose names match `pattern`, by name.
pub fn list_dir(dir: &Path, pattern: &str) -> std::io::Result<Vec<PathBuf>> {
    let mut out: Vec<PathBuf> = std::fs::read_dir(dir)?
        .filter_map(|e| e.ok())
        .filter(|e| e.file_type().map(|t| t.is_file() || t.is_symlink()).unwrap_or(false))
        .filter(|e| e.file_name().to_str().is_some_and(|n| glob_match(pattern, n)))
        .map(|e| e.path())
        .filter(|p| p.is_file())
        .collect();
    out.sort();
    Ok(out)
}

/// A trial's experimental parameters; `None` where the file does not state them (a CSV).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TrialMeta {
    pub cycle_frequency: Option<f64>,
    /// Zero-to-peak amplitude after the gear ratio, in the file's length units.
    pub amplitude: Option<f64>,
    /// Percent of a cycle, in [−50, 50).
    pub phase: Option<f64>,
    pub stimulus_pulses: Option<u32>,
    pub stimulus_frequency: Option<f64>,
}

/// workloopR's phase wrap: `(((x + 0.5) %% 1) − 0.5) · 100`, with R's floored `%%`.
pub fn wrap_phase(x: f64) -> f64 {
    ((x + 0.5).rem_euclid(1.0) - 0.5) * 100.0
}

/// workloopR's phase of stimulation (its `workloop()` constructor): the first sample
/// with the stimulus on minus the first sample of maximum (raw) position, in cycles of
/// the stimulus train's repetition frequency, plus a quarter cycle unless measured
/// from the peak, wrapped to [−50, 50) percent.
pub fn phase(tr: &Trace, sample_hz: f64, train_hz: f64, from_peak: bool) -> Option<f64> {
    if tr.length.is_empty() {
        return None;
    }
    // which.max of a 0/1 channel: the first sample that is on (the first sample if none).
    let stim = tr.stim.iter().position(|&s| s).unwrap_or(0);
    let mut peak = 0;
    for (i, &x) in tr.length.iter().enumerate() {
        if x > tr.length[peak] {
            peak = i;
        }
    }
    let mut ph = (stim as f64 - peak as f64) / sample_hz * train_hz;
    if !from_peak {
        ph += 0.25;
    }
    Some(wrap_phase(ph))
}

/// What the trace's protocol is when it is not a work loop: `"twitch"` or `"tetanus"`
/// when its first stimulus action is one (workloopR's `read_analyze_wl` refuses those);
/// `None` for a work loop and for a trace without a protocol.
pub fn not_a_work_loop(tr: &Trace) -> Option<&'static str> {
    for s in &tr.protocol {
        match s.action {
            Action::StimulusTrain { .. } => return None,
            Action::StimulusTwitch { .. } => return Some("twitch"),
            Action::StimulusTetanus { .. } => return Some("tetanus"),
            _ => {}
        }
    }
    None
}

/// The trial's metadata from its protocol (see the module notes).
pub fn trial_meta(tr: &Trace, sample_hz: f64, gear_ratio: f64, phase_from_peak: bool) -> TrialMeta {
    let mut m = TrialMeta::default();
    if let Some(Action::SineWave { frequency_hz, amplitude, .. }) =
        tr.protocol.iter().map(|s| &s.action).find(|a| matches!(a, Action::SineWave { .. }))
    {
        m.cycle_frequency = Some(*frequency_hz);
        m.amplitude = Some(amplitude / gear_ratio);
    }
    let first_stim = tr.protocol.iter().map(|s| &s.action).find(|a| {
        matches!(a, Action::StimulusTrain { .. } | Action::StimulusTwitch { .. } | Action::StimulusTetanus { .. })
    });
    if let Some(Action::StimulusTrain { pulse_hz, pulses, train_hz, .. }) = first_stim {
        m.stimulus_pulses = Some(*pulses);
        m.stimulus_frequency = Some(*pulse_hz);
        m.phase = phase(tr, sample_hz, *train_hz, phase_from_peak);
    }
    m
}

/// `meta` completed from a file's stimulus channel, for a file without a protocol (a
/// CSV): the pulses of the first train (those within one cycle of the first pulse, one
/// train per cycle; without a cycle frequency, pulses more than 2.5 intervals apart
/// start a new train, MODEL.md §8), their frequency, and workloopR's phase with the
/// cycle frequency as the train's repetition frequency.
pub fn meta_from_stim(
    tr: &Trace,
    sample_hz: f64,
    cycle_hz: Option<f64>,
    from_peak: bool,
    mut meta: TrialMeta,
) -> TrialMeta {
    let pulses = tr.pulse_times();
    let Some(&first) = pulses.first() else { return meta };
    let cycle_hz = cycle_hz.filter(|f| *f > 0.0 && f.is_finite());
    let in_train = match cycle_hz {
        // Within one period of the first pulse (less a sample, so that the next
        // cycle's first pulse is not counted).
        Some(f) => pulses.iter().take_while(|&&t| t < first + 1.0 / f - 0.5 / sample_hz).count(),
        None => {
            let gaps: Vec<f64> = pulses.windows(2).map(|w| w[1] - w[0]).collect();
            let shortest = gaps.iter().copied().fold(f64::INFINITY, f64::min);
            1 + gaps.iter().take_while(|&&g| g <= 2.5 * shortest).count()
        }
    };
    meta.stimulus_pulses = Some(in_train as u32);
    if in_train > 1 {
        let last = pulses[in_train - 1];
        meta.stimulus_frequency = Some((in_train - 1) as f64 / (last - first));
    }
    if let Some(f) = cycle_hz {
        meta.phase = phase(tr, sample_hz, f, from_peak);
    }
    meta
}

/// Kept cycles, 1-based and inclusive (`--keep-cycles A:B`, workloopR's `keep_cycles`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Keep {
    pub first: usize,
    pub last: usize,
}

impl Default for Keep {
    /// workloopR's default `keep_cycles = 4:6`.
    fn default() -> Self {
        Keep { first: 4, last: 6 }
    }
}

/// A `--keep-cycles` value that is not `A:B` (or `A`) with 1 ≤ A ≤ B.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum KeepError {
    /// A part that is not a whole number.
    #[error("{0:?}: cycles are whole numbers from 1, as A:B or A")]
    NotWhole(String),
    /// `A` is 0 or larger than `B`.
    #[error("{0:?}: need 1 ≤ A ≤ B in A:B")]
    Order(String),
}

impl std::str::FromStr for Keep {
    type Err = KeepError;
    fn from_str(s: &str) -> Result<Self, KeepError> {
        let num = |t: &str| t.trim().parse::<usize>().map_err(|_| KeepError::NotWhole(s.to_owned()));
        let (a, b) = match s.split_once(':') {
            Some((a, b)) => (num(a)?, num(b)?),
            None => {
                let a = num(s)?;
                (a, a)
            }
        };
        if a == 0 || b < a {
            return Err(KeepError::Order(s.to_owned()));
        }
        Ok(Keep { first: a, last: b })
    }
}

impl std::fmt::Display for Keep {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}:{}", self.first, self.last)
    }
}

impl Keep {
    pub fn contains(&self, cycle: usize) -> bool {
        (self.first..=self.last).contains(&cycle)
    }
}

/// Mean work, J, and mean power (of the cycles' mean `F·v`), W, over the kept cycles,
/// with their count; `None` when no cycle is kept.
pub fn summarize(cycles: &[CycleResult], keep: Keep) -> Option<(f64, f64, usize)> {
    let kept: Vec<&CycleResult> = cycles.iter().filter(|c| keep.contains(c.cycle)).collect();
    if kept.is_empty() {
        return None;
    }
    let n = kept.len() as f64;
    Some((
        kept.iter().map(|c| c.work_j).sum::<f64>() / n,
        kept.iter().map(|c| c.mean_fv_power_w).sum::<f64>() / n,
        kept.len(),
    ))
}

/// workloopR's `time_correct` on one column, trials in run order:
/// `y_i − (y_last − y_first)/(t_last − t_first) · (t_i − t_first)`.
pub fn time_correct(y: &[f64], mtime: &[f64]) -> Vec<f64> {
    let (Some(&y0), Some(&y1), Some(&t0), Some(&t1)) = (y.first(), y.last(), mtime.first(), mtime.last()) else {
        return Vec::new();
    };
    y.iter().zip(mtime).map(|(v, t)| v - (y1 - y0) / (t1 - t0) * (t - t0)).collect()
}

/// Seconds since 1970-01-01 UTC of an ISO 8601 date-time: `YYYY-MM-DD`, then
/// optionally `T` or a space, `hh:mm[:ss[.fff]]` and `Z` or `±hh[:mm]`. Without a zone
/// the time is taken as UTC.
pub fn parse_iso8601(s: &str) -> Option<f64> {
    let s = s.trim();
    let b = s.as_bytes();
    let digits = |r: std::ops::Range<usize>| -> Option<i64> {
        let t = s.get(r)?;
        if t.bytes().all(|c| c.is_ascii_digit()) && !t.is_empty() { t.parse().ok() } else { None }
    };
    if b.len() < 10 || b[4] != b'-' || b[7] != b'-' {
        return None;
    }
    let (y, mo, d) = (digits(0..4)?, digits(5..7)?, digits(8..10)?);
    if !(1..=12).contains(&mo) || !(1..=31).contains(&d) {
        return None;
    }
    let mut secs = days_from_civil(y, mo, d) as f64 * 86_400.0;
    let mut rest = &s[10..];
    if rest.is_empty() {
        return Some(secs);
    }
    rest = rest.strip_prefix('T').or_else(|| rest.strip_prefix('t')).or_else(|| rest.strip_prefix(' '))?;
    // Time of day up to the zone.
    let zone_at = rest.find(['Z', 'z', '+', '-']).unwrap_or(rest.len());
    let (tod, zone) = rest.split_at(zone_at);
    let parts: Vec<&str> = tod.split(':').collect();
    if parts.len() < 2 || parts.len() > 3 || parts[..2].iter().any(|p| p.len() != 2) {
        return None;
    }
    let num = |p: &str| -> Option<f64> {
        if p.is_empty() || !p.bytes().all(|c| c.is_ascii_digit() || c == b'.') {
            return None;
        }
        p.parse().ok()
    };
    let (h, mi) = (num(parts[0])?, num(parts[1])?);
    let sec = if parts.len() == 3 { num(parts[2])? } else { 0.0 };
    if h > 24.0 || mi >= 60.0 || sec >= 61.0 {
        return None;
    }
    secs += h * 3600.0 + mi * 60.0 + sec;
    match zone {
        "" | "Z" | "z" => {}
        z => {
            let sign = if z.starts_with('-') { -1.0 } else { 1.0 };
            let z = &z[1..];
            let (zh, zm) = match z.split_once(':') {
                Some((a, b)) => (a, b),
                None if z.len() == 4 => z.split_at(2),
                None => (z, "0"),
            };
            let (zh, zm): (f64, f64) = (zh.parse().ok()?, zm.parse().ok()?);
            secs -= sign * (zh * 3600.0 + zm * 60.0);
        }
    }
    Some(secs)
}

/// Days from 1970-01-01 of a proleptic Gregorian date (H. Hinnant's algorithm).
fn days_from_civil(y: i64, m: i64, d: i64) -> i64 {
    let y = if m <= 2 { y - 1 } else { y };
    let era = y.div_euclid(400);
    let yoe = y - era * 400;
    let mp = (m + 9) % 12;
    let doy = (153 * mp + 2) / 5 + d - 1;
    let doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
    era * 146_097 + doe - 719_468
}

/// An `mtime` cell: seconds since the epoch, or ISO 8601.
pub fn parse_mtime(s: &str) -> Option<f64> {
    let t = s.trim().trim_matches('"');
    match t.parse::<f64>() {
        Ok(v) if v.is_finite() => Some(v),
        _ => parse_iso8601(t),
    }
}

/// Modification times from a CSV: a header naming `file_id` and `mtime` (any case,
/// `File_ID` too, so workloopR's `,File_ID,mtime` layout with its unnamed row-number
/// column reads as is), then one row per file. Returns `(file_id, seconds)`.
pub fn parse_mtimes(text: &str) -> Result<Vec<(String, f64)>, String> {
    let mut lines = text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty() && !l.starts_with('#'));
    let (_, header) = lines.next().ok_or("empty file")?;
    let cols: Vec<String> =
        header.split(',').map(|c| c.trim().trim_matches('"').trim_start_matches('\u{feff}').to_lowercase()).collect();
    let fi = cols.iter().position(|c| c == "file_id").ok_or_else(|| {
        format!("header {header:?} has no file_id column (expected file_id,mtime or workloopR's ,File_ID,mtime)")
    })?;
    let mi = cols.iter().position(|c| c == "mtime").ok_or_else(|| format!("header {header:?} has no mtime column"))?;
    let mut out = Vec::new();
    for (n, l) in lines {
        let f: Vec<&str> = l.split(',').collect();
        let id = f.get(fi).map(|s| s.trim().trim_matches('"').to_owned()).unwrap_or_default();
        let cell = f.get(mi).copied().unwrap_or("");
        let t = parse_mtime(cell)
            .ok_or_else(|| format!("line {}: mtime {:?} is neither seconds nor ISO 8601", n + 1, cell.trim()))?;
        if id.is_empty() {
            return Err(format!("line {}: empty file_id", n + 1));
        }
        if out.iter().any(|(o, _): &(String, f64)| *o == id) {
            return Err(format!("line {}: {id} is listed twice", n + 1));
        }
        out.push((id, t));
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn globs() {
        assert!(glob_match("*.ddf", "01_4pulse.ddf"));
        assert!(!glob_match("*.ddf", "ddfmtimes.csv"));
        assert!(glob_match("0?_*pulse.ddf", "03_6pulse.ddf"));
        assert!(!glob_match("0?_*pulse.ddf", "03_6pulse.ddf.bak"));
        assert!(glob_match("*", ""));
        assert!(glob_match("a*b*c", "aXXbYYc"));
        assert!(!glob_match("a*b*c", "aXXbYY"));
    }

    #[test]
    fn phase_wraps_like_r_modulo() {
        assert!((wrap_phase(0.2) - 20.0).abs() < 1e-12);
        assert!((wrap_phase(0.7) + 30.0).abs() < 1e-12);
        assert!((wrap_phase(-0.7) - 30.0).abs() < 1e-12);
    }

    #[test]
    fn iso_dates() {
        assert_eq!(parse_iso8601("1970-01-01"), Some(0.0));
        assert_eq!(parse_iso8601("2014-08-26T00:56:36Z"), Some(1_409_014_596.0));
        assert_eq!(parse_iso8601("2014-08-26 02:56:36+02:00"), Some(1_409_014_596.0));
        assert_eq!(parse_iso8601("2014-08-26T00:56:36.5"), Some(1_409_014_596.5));
        assert_eq!(parse_iso8601("2014-13-26"), None);
        assert_eq!(parse_iso8601("yesterday"), None);
    }

    #[test]
    fn keep_cycles_parse() {
        assert_eq!("2:4".parse::<Keep>(), Ok(Keep { first: 2, last: 4 }));
        assert_eq!("3".parse::<Keep>(), Ok(Keep { first: 3, last: 3 }));
        assert!("0:2".parse::<Keep>().is_err() && "4:2".parse::<Keep>().is_err() && "a".parse::<Keep>().is_err());
    }
}
