//! Work-loop cycle analysis as workloopR's `select_cycles` and `analyze_workloop` do
//! it (Baliga & Senthivasan 2019): cycles from the Butterworth-smoothed position
//! (peaks for `p2p`, troughs for `t2t`, mid-rise crossings for `lo`), work per cycle
//! `−∮F dL` by the trapezoid rule.
//!
//! No loop here depends on a float value for its end: every loop runs over indices
//! (a NaN compares as neither up nor down in [`find_peaks`]), so NaN, infinite or huge
//! input gives NaN or empty results, never a hang or a panic. Keeping
//! values finite is the callers' part: the readers and [`crate::Trace::normalise`]
//! refuse non-finite values.

/// A second-order IIR filter `b`, `a` (`a[0] = 1`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Biquad {
    pub b: [f64; 3],
    pub a: [f64; 3],
}

/// Second-order low-pass Butterworth filter with cutoff `w` as a fraction of the Nyquist
/// frequency (`signal::butter(2, w)`), by the bilinear transform.
pub fn butter2(w: f64) -> Biquad {
    let k = (std::f64::consts::PI * w / 2.0).tan();
    let s2 = std::f64::consts::SQRT_2;
    let norm = 1.0 + s2 * k + k * k;
    let b0 = k * k / norm;
    Biquad { b: [b0, 2.0 * b0, b0], a: [1.0, 2.0 * (k * k - 1.0) / norm, (1.0 - s2 * k + k * k) / norm] }
}

/// Direct-form filtering from a zero state (`filter` in R's signal package).
pub fn filter(f: &Biquad, x: &[f64]) -> Vec<f64> {
    filter_from(f, x, (0.0, 0.0))
}

/// Direct-form (transposed) filtering from the state `(z1, z2)`.
fn filter_from(f: &Biquad, x: &[f64], (mut z1, mut z2): (f64, f64)) -> Vec<f64> {
    x.iter()
        .map(|&v| {
            let y = f.b[0] * v + z1;
            z1 = f.b[1] * v - f.a[1] * y + z2;
            z2 = f.b[2] * v - f.a[2] * y;
            y
        })
        .collect()
}

/// Zero-phase filtering as R's `signal::filtfilt`: the signal padded with
/// `2·max(len a, len b)` zeros is filtered forwards, then backwards, and cut back.
pub fn filtfilt(f: &Biquad, x: &[f64]) -> Vec<f64> {
    let mut padded = x.to_vec();
    padded.extend(std::iter::repeat_n(0.0, 6));
    let mut y = filter(f, &padded);
    y.reverse();
    let mut y = filter(f, &y);
    y.reverse();
    y.truncate(x.len());
    y
}

/// The state of [`filter_from`] in which a constant input `v` gives the constant output
/// `v·G` (`G` the DC gain), as scipy's `lfilter_zi(b, a)·v`: filtering from it has no
/// start-up transient for a signal that starts flat at `v`.
fn steady_state(f: &Biquad, v: f64) -> (f64, f64) {
    let g = f.b.iter().sum::<f64>() / f.a.iter().sum::<f64>();
    let z2 = (f.b[2] - f.a[2] * g) * v;
    let z1 = (f.b[1] - f.a[1] * g) * v + z2;
    (z1, z2)
}

/// Zero-phase low-pass of a measured signal without start-up transients, for the
/// length that drives a fit (`smooth_length`). The line through the first and last
/// samples is taken out; the rest is extended at each end by its odd reflection
/// (`3·max(len a, len b)` samples) and filtered forwards and backwards from the steady
/// state of its first value, as scipy's `filtfilt(b, a, x)` does; then the line is put
/// back. So a constant or a straight line of any offset comes back unchanged at every
/// sample, and adding a constant to the signal adds it to the result. (R's `filtfilt`,
/// [`filtfilt`], starts from rest: a signal far from 0, such as an absolute length,
/// rings at both ends. The cycle analysis keeps it, as workloopR does.)
pub fn smooth(f: &Biquad, x: &[f64]) -> Vec<f64> {
    let n = x.len();
    if n < 2 {
        return x.to_vec();
    }
    let (first, last) = (x[0], x[n - 1]);
    let line = |i: usize| first + (last - first) * (i as f64 / (n - 1) as f64);
    let r: Vec<f64> = x.iter().enumerate().map(|(i, v)| v - line(i)).collect();
    let pad = 9.min(n - 1);
    let mut ext = Vec::with_capacity(n + 2 * pad);
    ext.extend((1..=pad).rev().map(|k| 2.0 * r[0] - r[k]));
    ext.extend_from_slice(&r);
    ext.extend((1..=pad).map(|k| 2.0 * r[n - 1] - r[n - 1 - k]));
    let mut y = filter_from(f, &ext, steady_state(f, ext[0]));
    y.reverse();
    let start = steady_state(f, y[0]);
    let mut y = filter_from(f, &y, start);
    y.reverse();
    (0..n).map(|i| y[i + pad] + line(i)).collect()
}

/// A peak found by [`find_peaks`]: indices (0-based) of the trough before, the peak and
/// the trough after.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Peak {
    pub start: usize,
    pub peak: usize,
    pub end: usize,
}

/// Peaks preceded by at least `nups` rising steps and followed by at least `nups`
/// falling steps (`pracma::findpeaks(x, nups)`): runs are maximal and do not overlap.
pub fn find_peaks(x: &[f64], nups: usize) -> Vec<Peak> {
    let sign: Vec<i8> = x.windows(2).map(|w| (w[1] - w[0]).partial_cmp(&0.0).map_or(0, |o| o as i8)).collect();
    let nups = nups.max(1);
    let mut out = Vec::new();
    let mut i = 0;
    while i < sign.len() {
        // A match of "[+]{nups,}[-]{nups,}" starting at i?
        let mut j = i;
        while j < sign.len() && sign[j] == 1 {
            j += 1;
        }
        let ups = j - i;
        let mut k = j;
        while k < sign.len() && sign[k] == -1 {
            k += 1;
        }
        let downs = k - j;
        if ups >= nups && downs >= nups {
            let (start, end) = (i, k);
            let peak = (start..=end).fold(start, |best, m| if x[m] > x[best] { m } else { best });
            out.push(Peak { start, peak, end });
            i = k;
        } else {
            i += 1;
        }
    }
    out
}

/// Where cycles start and end.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CycleDef {
    /// L0 to L0: from mid-rise to mid-rise of the position.
    Lo,
    /// Peak to peak.
    P2p,
    /// Trough to trough.
    T2t,
}

impl CycleDef {
    /// workloopR's name of the definition (`lo`, `p2p`, `t2t`).
    pub fn name(self) -> &'static str {
        match self {
            CycleDef::Lo => "lo",
            CycleDef::P2p => "p2p",
            CycleDef::T2t => "t2t",
        }
    }
}

/// Cycle boundaries as sample indices `[s_k, s_{k+1})`, workloopR's `select_cycles`:
/// position smoothed by `filtfilt(butter(2, 0.05))`, peaks with at least a quarter
/// cycle of rising samples; `lo` splits at the rounded mid-point of trough and peak
/// (the first at the first trough, the last at the last peak).
pub fn cycle_bounds(position: &[f64], sample_hz: f64, cycle_hz: f64, def: CycleDef) -> Vec<(usize, usize)> {
    let sm = filtfilt(&butter2(0.05), position);
    let nups = ((0.25 / cycle_hz * sample_hz).floor() as i64 - 1).max(1) as usize;
    let peaks = find_peaks(&sm, nups);
    if peaks.is_empty() {
        return Vec::new();
    }
    // 1-based sample numbers as in workloopR; a cycle k is samples splits[k]+1 ..= splits[k+1].
    let splits: Vec<usize> = match def {
        CycleDef::Lo => {
            let mut s: Vec<usize> =
                peaks.iter().map(|p| round_half_even(((p.start + 1) + (p.peak + 1)) as f64 / 2.0)).collect();
            let last = s.len() - 1;
            s[0] = peaks[0].start + 1;
            s[last] = peaks[last].peak + 1;
            s
        }
        CycleDef::P2p => peaks.iter().map(|p| p.peak + 1).collect(),
        CycleDef::T2t => {
            let mut s: Vec<usize> = peaks.iter().map(|p| p.start + 1).collect();
            s.push(peaks[peaks.len() - 1].end + 1);
            s
        }
    };
    // In 0-based half-open terms, cycle k spans [splits[k], splits[k+1]).
    splits.windows(2).map(|w| (w[0], w[1])).filter(|(a, b)| b > a).collect()
}

fn round_half_even(x: f64) -> usize {
    let r = x.round();
    let r = if (x - x.trunc()).abs() == 0.5 && r % 2.0 != 0.0 { r - 1.0 } else { r };
    r as usize
}

/// Work of one cycle, `−Σ ½(L[i+1] − L[i])(F[i+1] + F[i])`, in J for L in m and F in N.
pub fn cycle_work(length_m: &[f64], force_n: &[f64]) -> f64 {
    -length_m.windows(2).zip(force_n.windows(2)).map(|(l, f)| 0.5 * (l[1] - l[0]) * (f[1] + f[0])).sum::<f64>()
}

/// workloopR's net power: the mean over the cycle of `F·v`, with `v` the shortening
/// velocity from sample differences low-pass filtered by `filtfilt(butter(2, 0.05))`.
pub fn mean_fv_power(length_m: &[f64], force_n: &[f64], sample_hz: f64) -> f64 {
    if length_m.len() < 2 {
        return f64::NAN;
    }
    let v: Vec<f64> = length_m.windows(2).map(|w| -(w[1] - w[0]) * sample_hz).collect();
    let vf = filtfilt(&butter2(0.05), &v);
    let p: f64 = force_n.get(1..).unwrap_or(&[]).iter().zip(&vf).map(|(f, v)| f * v).sum();
    p / vf.len() as f64
}

/// One analysed cycle.
#[derive(Clone, Debug, PartialEq)]
pub struct CycleResult {
    /// 1-based cycle number.
    pub cycle: usize,
    pub t_start: f64,
    pub t_end: f64,
    pub first: usize,
    pub last: usize,
    /// `−∮F dL`, J.
    pub work_j: f64,
    /// Work × cycle frequency, W.
    pub net_power_w: f64,
    /// workloopR's mean of `F·v`, W.
    pub mean_fv_power_w: f64,
}

/// Analyse every cycle of a trace in SI units. Slices of unequal length are cut to the
/// shortest.
pub fn analyze(
    time_s: &[f64],
    length_m: &[f64],
    force_n: &[f64],
    sample_hz: f64,
    cycle_hz: f64,
    def: CycleDef,
) -> Vec<CycleResult> {
    let n = time_s.len().min(length_m.len()).min(force_n.len());
    let (time_s, length_m, force_n) = (&time_s[..n], &length_m[..n], &force_n[..n]);
    cycle_bounds(length_m, sample_hz, cycle_hz, def)
        .into_iter()
        .enumerate()
        .map(|(i, (a, b))| {
            let (l, f) = (&length_m[a..b], &force_n[a..b]);
            let work_j = cycle_work(l, f);
            CycleResult {
                cycle: i + 1,
                t_start: time_s[a],
                t_end: time_s[b - 1],
                first: a,
                last: b - 1,
                work_j,
                net_power_w: work_j * cycle_hz,
                mean_fv_power_w: mean_fv_power(l, f, sample_hz),
            }
        })
        .collect()
}

/// Fewest samples per cycle for a work-loop analysis: below it the loop is not resolved
/// (and above the Nyquist limit it is noise).
pub const MIN_SAMPLES_PER_CYCLE: f64 = 20.0;

/// A checked work-loop analysis of a trace ([`analyze_trace`]).
pub struct Analysis {
    /// Cycle frequency, Hz (given, else the `.ddf` protocol's sine wave).
    pub frequency: f64,
    /// Sample rate, Hz.
    pub sample_rate: f64,
    /// Length and force after the gear ratio, SI units.
    pub length_m: Vec<f64>,
    pub force_n: Vec<f64>,
    pub cycles: Vec<CycleResult>,
}

/// A trace that cannot give a meaningful work-loop analysis; messages name the trace's
/// source. The front end names its own frequency argument ([`AnalysisError::message`]).
#[derive(Debug, thiserror::Error)]
pub enum AnalysisError {
    /// A given cycle frequency that is not positive.
    #[error("the cycle frequency {value} must be > 0")]
    BadFrequency { value: f64 },
    /// No frequency given and none in the file.
    #[error("{src}: no sine-wave protocol; give the cycle frequency")]
    NoFrequency { src: String },
    /// The trace's sampling or units.
    #[error(transparent)]
    Read(#[from] crate::ReadError),
    /// Fewer than [`MIN_SAMPLES_PER_CYCLE`] samples per cycle.
    #[error(
        "{src}: a cycle frequency of {freq} Hz gives {:.3} samples per cycle at the file's {rate} Hz; at least \
         {MIN_SAMPLES_PER_CYCLE} are needed (cycle frequency at most {} Hz)",
        rate / freq,
        rate / MIN_SAMPLES_PER_CYCLE
    )]
    TooFewSamples { src: String, freq: f64, rate: f64 },
    /// A length or force out of any usable range.
    #[error("{src}: a length or force of {value:e} (SI units) is out of any usable range")]
    OutOfRange { src: String, value: f64 },
    /// No complete cycle.
    #[error("{src}: no length cycles found at {freq} Hz")]
    NoCycles { src: String, freq: f64 },
    /// A cycle's result that is not finite.
    #[error(
        "{src}: the result cycle {cycle} {what} is not finite ({value}); the input's values or units are out of a \
         usable range"
    )]
    NotFinite { src: String, cycle: usize, what: &'static str, value: f64 },
}

impl AnalysisError {
    /// The message, with `flag` the front end's name for the cycle frequency
    /// (`--frequency`, `frequency =`).
    pub fn message(&self, flag: &str) -> String {
        match self {
            AnalysisError::BadFrequency { value } => format!("{flag} {value} must be > 0"),
            AnalysisError::NoFrequency { src } => {
                format!("{src}: no sine-wave protocol; give the cycle frequency with {flag}")
            }
            e => e.to_string(),
        }
    }
}

/// Analyse every cycle of `tr` (units set) at `frequency` (else the protocol's) after
/// `gear_ratio`, refusing what cannot give a meaningful loop.
///
/// # Errors
///
/// An [`AnalysisError`]: no or a non-positive frequency, fewer than
/// [`MIN_SAMPLES_PER_CYCLE`] samples per cycle, values out of any usable range, no
/// cycles, non-finite results.
pub fn analyze_trace(
    tr: &crate::Trace,
    frequency: Option<f64>,
    gear_ratio: f64,
    def: CycleDef,
) -> Result<Analysis, AnalysisError> {
    let src = || tr.source.clone();
    let freq = match frequency.or(tr.cycle_frequency()) {
        Some(f) if f > 0.0 && f.is_finite() => f,
        Some(value) => return Err(AnalysisError::BadFrequency { value }),
        None => return Err(AnalysisError::NoFrequency { src: src() }),
    };
    let rate = 1.0 / tr.sample_interval()?;
    if freq * MIN_SAMPLES_PER_CYCLE > rate {
        return Err(AnalysisError::TooFewSamples { src: src(), freq, rate });
    }
    let (l, f) = tr.si(gear_ratio)?;
    // Plotted in mm and mN: every value must stay finite there (and in the integrals).
    if let Some(v) = l.iter().chain(&f).find(|v| !(**v * 1e3).is_finite() || v.abs() > 1e100) {
        return Err(AnalysisError::OutOfRange { src: src(), value: *v });
    }
    let cycles = analyze(&tr.time_s, &l, &f, rate, freq, def);
    if cycles.is_empty() {
        return Err(AnalysisError::NoCycles { src: src(), freq });
    }
    for c in &cycles {
        for (what, v) in [("work_j", c.work_j), ("net_power_w", c.net_power_w), ("mean_fv_power_w", c.mean_fv_power_w)]
        {
            if !v.is_finite() {
                return Err(AnalysisError::NotFinite { src: src(), cycle: c.cycle, what, value: v });
            }
        }
    }
    Ok(Analysis { frequency: freq, sample_rate: rate, length_m: l, force_n: f, cycles })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn butterworth_has_unit_dc_gain_and_half_power_at_cutoff() {
        let f = butter2(0.05);
        assert!(((f.b.iter().sum::<f64>()) / (f.a.iter().sum::<f64>()) - 1.0).abs() < 1e-12);
        // |H(e^{jω})| at ω = 0.05π is 1/√2.
        let w = 0.05 * std::f64::consts::PI;
        let h = |c: &[f64; 3]| {
            let re: f64 = (0..3).map(|k| c[k] * (k as f64 * w).cos()).sum();
            let im: f64 = (0..3).map(|k| -c[k] * (k as f64 * w).sin()).sum();
            (re * re + im * im).sqrt()
        };
        assert!((h(&f.b) / h(&f.a) - std::f64::consts::FRAC_1_SQRT_2).abs() < 1e-12);
    }

    #[test]
    fn smoothing_keeps_constants_and_lines_of_any_offset_at_every_sample() {
        for w in [0.01, 0.05, 0.3] {
            let f = butter2(w);
            for n in [2, 3, 10, 500] {
                for (offset, slope) in [(0.0, 0.0), (7.3, 0.0), (-1e6, 0.0), (7.3, 1e-3), (1e3, -2.5), (0.0, 1.0)] {
                    let x: Vec<f64> = (0..n).map(|i| offset + slope * i as f64).collect();
                    let y = smooth(&f, &x);
                    let scale = x.iter().fold(1e-300f64, |m, v| m.max(v.abs()));
                    for (i, (a, b)) in x.iter().zip(&y).enumerate() {
                        assert!((a - b).abs() <= 1e-12 * scale, "w {w} n {n} {offset}+{slope}·i at {i}: {b} for {a}");
                    }
                }
            }
        }
        // R's filtfilt starts from rest: far from 0 it rings at the ends.
        let x = vec![7.3; 200];
        assert!((filtfilt(&butter2(0.05), &x)[0] - 7.3).abs() > 1.0);
    }

    #[test]
    fn smoothing_commutes_with_an_offset_and_still_smooths() {
        let f = butter2(0.05);
        let x: Vec<f64> = (0..400).map(|i| (i as f64 * 0.02).sin() + if i % 2 == 0 { 0.05 } else { -0.05 }).collect();
        let y = smooth(&f, &x);
        let shifted: Vec<f64> = x.iter().map(|v| v + 7.3).collect();
        for (a, b) in y.iter().zip(smooth(&f, &shifted)) {
            assert!((a + 7.3 - b).abs() < 1e-12, "{a} {b}");
        }
        // The alternating ±0.05 is well above the cutoff: gone inside.
        for (i, v) in y.iter().enumerate().skip(40).take(320) {
            assert!((v - (i as f64 * 0.02).sin()).abs() < 0.01, "{i}: {v}");
        }
    }

    #[test]
    fn peaks_of_a_sine() {
        let x: Vec<f64> = (0..1000).map(|i| (i as f64 * 0.01 * std::f64::consts::TAU).sin()).collect();
        let p = find_peaks(&x, 10);
        assert_eq!(p.iter().map(|p| p.peak).collect::<Vec<_>>(), vec![25, 125, 225, 325, 425, 525, 625, 725, 825, 925]);
        assert_eq!(p[1].start, 75);
        assert_eq!(p[1].end, 175);
    }

    #[test]
    fn work_of_a_closed_loop_is_its_area() {
        // F = cos, L = −sin over a period: −∮F dL = ∮ cos² dθ = π.
        let n = 10_000;
        let th: Vec<f64> = (0..=n).map(|i| i as f64 / n as f64 * std::f64::consts::TAU).collect();
        let l: Vec<f64> = th.iter().map(|t| -t.sin()).collect();
        let f: Vec<f64> = th.iter().map(|t| t.cos()).collect();
        assert!((cycle_work(&l, &f) - std::f64::consts::PI).abs() < 1e-6);
    }

    #[test]
    fn rounding_is_half_to_even_like_r() {
        assert_eq!(round_half_even(2.5), 2);
        assert_eq!(round_half_even(3.5), 4);
        assert_eq!(round_half_even(3.4), 3);
    }
}
