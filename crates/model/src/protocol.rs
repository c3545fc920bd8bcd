//! Length inputs and stimulation, MODEL.md §5: the sinusoidal work-loop protocol, and a
//! general sampled length trajectory with a pulse list for measured data.

use crate::activation::Train;
use crate::error::SimError;
use crate::params::Protocol;
use crate::real::Real;

/// An MTU length trajectory. Lengths in `L0` (relative to a reference length),
/// velocities in `L0/s`, **shortening-positive** (MODEL.md §1).
pub trait LengthInput {
    /// `L_MTU(t)`, `L0`.
    fn length(&self, t_s: f64) -> f64;
    /// `V_MTU(t) = −dL_MTU/dt`, `L0/s`; generic so the solver can differentiate it.
    fn velocity<T: Real>(&self, t_s: T) -> T;
    /// Times at which the velocity jumps (an isovelocity ramp's ends, MODEL.md §12): the
    /// run cuts its pieces there. None for a smooth input.
    fn corners(&self) -> Vec<f64> {
        Vec::new()
    }
    /// The velocity on a piece `[s, e]` between corners where it is constant (then the
    /// piece uses it at every stage, its ends included); `None` for an input whose
    /// velocity varies (it is evaluated at each time).
    fn piece_velocity(&self, _s: f64, _e: f64) -> Option<f64> {
        None
    }
}

/// `L_MTU(t) = −(A/2)·cos(2πft)` about the mean length: time zero is the length
/// minimum, shortening runs from `T/2` to `T` (MODEL.md §5).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sinusoid {
    /// Peak-to-peak amplitude `A`, `L0`.
    pub amplitude_pp: f64,
    /// Cycle frequency `f`, Hz.
    pub frequency: f64,
}

impl LengthInput for Sinusoid {
    fn length(&self, t_s: f64) -> f64 {
        -0.5 * self.amplitude_pp * (std::f64::consts::TAU * self.frequency * t_s).cos()
    }
    #[inline(always)]
    fn velocity<T: Real>(&self, t_s: T) -> T {
        let w = std::f64::consts::TAU * self.frequency;
        (t_s * w).sin() * (-0.5 * self.amplitude_pp * w)
    }
}

/// A sampled length trajectory, interpolated by a natural cubic spline so that the
/// velocity is continuous (the solver then needs no stop at every sample).
/// Outside the sampled span the end polynomials extend.
#[derive(Clone, Debug, PartialEq)]
pub struct SampledLength {
    t: Vec<f64>,
    y: Vec<f64>,
    /// Second derivatives at the knots.
    m: Vec<f64>,
    /// `(n − 1)/(t_last − t_first)`: the interval a time falls in, were the samples
    /// evenly spaced (the first guess of [`SampledLength::interval`]).
    per_second: f64,
}

impl SampledLength {
    /// Build the spline. Times must be finite and strictly increasing; at least two.
    pub fn new(t_s: Vec<f64>, length_l0: Vec<f64>) -> Result<Self, SimError> {
        let n = t_s.len();
        if n < 2 || length_l0.len() != n {
            return Err(SimError::LengthSamples { times: n, lengths: length_l0.len() });
        }
        if let Some(i) = (1..n).find(|&i| t_s[i].partial_cmp(&t_s[i - 1]) != Some(std::cmp::Ordering::Greater)) {
            return Err(SimError::LengthTimes { sample: i });
        }
        if let Some(i) = (0..n).find(|&i| !t_s[i].is_finite() || !length_l0[i].is_finite()) {
            return Err(SimError::LengthValue { sample: i });
        }
        // Natural spline: tridiagonal system for the interior second derivatives.
        let mut m = vec![0.0; n];
        if n > 2 {
            let mut c = vec![0.0; n];
            let mut d = vec![0.0; n];
            for i in 1..n - 1 {
                let h0 = t_s[i] - t_s[i - 1];
                let h1 = t_s[i + 1] - t_s[i];
                let rhs = 6.0 * ((length_l0[i + 1] - length_l0[i]) / h1 - (length_l0[i] - length_l0[i - 1]) / h0);
                let diag = 2.0 * (h0 + h1) - h0 * c[i - 1];
                c[i] = h1 / diag;
                d[i] = (rhs - h0 * d[i - 1]) / diag;
            }
            for i in (1..n - 1).rev() {
                m[i] = d[i] - c[i] * m[i + 1];
            }
        }
        let per_second = (n - 1) as f64 / (t_s[n - 1] - t_s[0]);
        Ok(Self { t: t_s, y: length_l0, m, per_second })
    }

    /// The spline interval of `t`: `i` with `t_i ≤ t < t_{i+1}`, the first one before
    /// the samples (and for NaN) and the last one after. The solver asks at every
    /// evaluation, so the interval is guessed from the mean spacing and walked at most
    /// a few samples to the exact one (a rig's clock is even to a few samples); a guess
    /// further off (uneven sampling) falls back to bisection. Either way the same
    /// interval as a bisection over all samples.
    #[inline]
    fn interval(&self, t: f64) -> usize {
        let n = self.t.len();
        // NaN counts as before every sample.
        if t.is_nan() || t < self.t[0] {
            return 0;
        }
        if t >= self.t[n - 1] {
            return n - 2;
        }
        // Here t_0 ≤ t < t_{n−1}: the interval lies in 0..=n−2.
        let mut i = (((t - self.t[0]) * self.per_second) as usize).min(n - 2);
        for _ in 0..4 {
            if self.t[i] > t {
                i -= 1;
            } else if self.t[i + 1] <= t {
                i += 1;
            } else {
                return i;
            }
        }
        self.t.partition_point(|&x| x <= t) - 1
    }

    /// First and last sample times, s.
    pub fn span(&self) -> (f64, f64) {
        (self.t[0], self.t[self.t.len() - 1])
    }
}

impl LengthInput for SampledLength {
    fn length(&self, t_s: f64) -> f64 {
        let i = self.interval(t_s);
        let h = self.t[i + 1] - self.t[i];
        let (a, b) = (self.t[i + 1] - t_s, t_s - self.t[i]);
        (self.m[i] * a * a * a + self.m[i + 1] * b * b * b) / (6.0 * h)
            + (self.y[i] / h - self.m[i] * h / 6.0) * a
            + (self.y[i + 1] / h - self.m[i + 1] * h / 6.0) * b
    }
    fn velocity<T: Real>(&self, t_s: T) -> T {
        let i = self.interval(t_s.value());
        let h = self.t[i + 1] - self.t[i];
        let a = -t_s + self.t[i + 1];
        let b = t_s - self.t[i];
        let dl = -(a * a * (self.m[i] / (2.0 * h)))
            + b * b * (self.m[i + 1] / (2.0 * h))
            + ((self.y[i + 1] - self.y[i]) / h - (self.m[i + 1] - self.m[i]) * h / 6.0);
        -dl
    }
}

/// Cycle period `T = 1/f`, s (of the sinusoidal protocol).
pub fn period(p: &Protocol) -> f64 {
    1.0 / p.frequency
}

/// The stimulus trains of the sinusoidal protocol (MODEL.md §5): in each stimulated
/// cycle `c`, onset `t_on = c·T + T/2 + (φ/100)·T`, pulses at `t_on + j/f_stim` for
/// every `j ≥ 0` with `j/f_stim < D·T` (at least one), duration `D·T`.
pub fn protocol_trains(p: &Protocol) -> Vec<Train> {
    let t = period(p);
    let span = p.duty * t;
    p.stimulated_cycles
        .indices(p.cycles)
        .into_iter()
        .map(|c| {
            let onset = c as f64 * t + 0.5 * t + p.phase / 100.0 * t;
            let mut pulses = vec![onset];
            let mut j = 1u64;
            while (j as f64) / p.stim_frequency < span {
                pulses.push(onset + j as f64 / p.stim_frequency);
                j += 1;
            }
            Train { onset, duration: span, pulses }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The guessed-and-walked interval is the bisection's, on even, jittered and very
    /// uneven sampling, at the knots, between them and outside the span.
    #[test]
    fn the_interval_is_the_bisections_however_the_samples_are_spaced() {
        let bisect = |t: &[f64], x: f64| match t.partition_point(|&v| v <= x) {
            0 => 0,
            i if i >= t.len() => t.len() - 2,
            i => i - 1,
        };
        let even: Vec<f64> = (0..2001).map(|i| 0.1 + i as f64 * 5e-4).collect();
        let jitter: Vec<f64> = (0..2001).map(|i| 0.1 + (i as f64 + 0.3 * (i as f64 * 1.7).sin()) * 5e-4).collect();
        let uneven: Vec<f64> = (0..300).map(|i| (i as f64 / 299.0).powi(3) * 2.0).collect();
        for t in [even, jitter, uneven, vec![0.0, 1.0], vec![0.0, 1e-9, 1.0]] {
            let s = SampledLength::new(t.clone(), vec![0.0; t.len()]).unwrap();
            let (a, b) = (t[0], t[t.len() - 1]);
            let mut probes = vec![f64::NAN, f64::NEG_INFINITY, f64::INFINITY, a - 1.0, b + 1.0];
            probes.extend(t.iter().copied());
            probes.extend(t.windows(2).map(|w| 0.5 * (w[0] + w[1])));
            probes.extend(t.iter().map(|&v| v.next_down()));
            probes.extend((0..5000).map(|k| a + (b - a) * k as f64 / 4999.0));
            for x in probes {
                assert_eq!(s.interval(x), bisect(&t, x), "t = {x} on {} samples", t.len());
            }
        }
    }

    #[test]
    fn sinusoid_starts_at_its_minimum_and_shortens_in_the_second_half() {
        let s = Sinusoid { amplitude_pp: 0.12, frequency: 1.25 };
        assert!((s.length(0.0) + 0.06).abs() < 1e-15);
        assert!((s.length(0.4) - 0.06).abs() < 1e-15);
        assert!(s.velocity(0.2) < 0.0, "lengthening in the first half");
        assert!(s.velocity(0.6) > 0.0, "shortening in the second half");
        // V = −dL/dt
        let h = 1e-6;
        let num = -(s.length(0.3 + h) - s.length(0.3 - h)) / (2.0 * h);
        assert!((num - s.velocity(0.3)).abs() < 1e-8);
    }

    #[test]
    fn spline_reproduces_a_cubic_inside_and_its_slope() {
        // A natural spline reproduces a straight line exactly and a smooth curve closely.
        let t: Vec<f64> = (0..=200).map(|i| i as f64 * 0.005).collect();
        let line: Vec<f64> = t.iter().map(|&x| 0.3 - 0.2 * x).collect();
        let s = SampledLength::new(t.clone(), line).unwrap();
        assert!((s.length(0.4321) - (0.3 - 0.2 * 0.4321)).abs() < 1e-13);
        assert!((s.velocity(0.4321) - 0.2).abs() < 1e-12);
        let sine: Vec<f64> = t.iter().map(|&x| (3.0 * x).sin()).collect();
        let s = SampledLength::new(t, sine).unwrap();
        for &x in &[0.1, 0.37, 0.5, 0.81] {
            assert!((s.length(x) - (3.0 * x).sin()).abs() < 1e-8);
            assert!((s.velocity(x) + 3.0 * (3.0 * x).cos()).abs() < 1e-5);
        }
    }

    #[test]
    fn spline_rejects_bad_times() {
        assert!(SampledLength::new(vec![0.0, 0.0], vec![1.0, 2.0]).is_err());
        assert!(SampledLength::new(vec![0.0], vec![1.0]).is_err());
        assert!(SampledLength::new(vec![0.0, f64::NAN], vec![1.0, 2.0]).is_err());
    }

    #[test]
    fn pulses_follow_duty_and_phase() {
        let p = Protocol { frequency: 1.25, phase: 5.0, duty: 0.121, stim_frequency: 22.0, ..Default::default() };
        let tr = protocol_trains(&p);
        assert_eq!(tr.len(), 1);
        // T = 0.8 s: onset = 0.4 + 0.04; D·T = 0.0968 s → j/22 < 0.0968 → j = 0, 1, 2.
        assert!((tr[0].onset - 0.44).abs() < 1e-15);
        assert_eq!(tr[0].pulses.len(), 3);
        assert!((tr[0].pulses[2] - (0.44 + 2.0 / 22.0)).abs() < 1e-15);
        let all =
            Protocol { stimulated_cycles: crate::params::StimulatedCycles::Keyword("all".into()), cycles: 3, ..p };
        let tr = protocol_trains(&all);
        assert_eq!(tr.len(), 3);
        assert!((tr[2].onset - (1.6 + 0.44)).abs() < 1e-12);
        // A very short duty still gives one pulse.
        let short = Protocol { duty: 1e-6, ..Default::default() };
        assert_eq!(protocol_trains(&short)[0].pulses.len(), 1);
    }
}
