//! Twitch-by-twitch calcium activation, MODEL.md §4 (L&W Eqs. 2–3).

use crate::params::{Activation, GateModel};
use crate::real::Real;

/// A stimulus train: its onset (first pulse), its nominal duration and its pulses, s.
#[derive(Clone, Debug, PartialEq)]
pub struct Train {
    /// Time of the first pulse, s; the heat model's `τ` counts from here (§7).
    pub onset: f64,
    /// Duration of the train, s (`D·T` for the sinusoidal protocol); the `block` gate
    /// stays open this long.
    pub duration: f64,
    /// Pulse times, s, ascending.
    pub pulses: Vec<f64>,
}

/// The intervals `[open, close)` on which the Ca²⁺ gate is open, merged and sorted.
///
/// `twitch`: each pulse `t_k` opens `[t_k + d, t_k + d + w)`; `block`: each train opens
/// `[t_on + d, t_on + duration + d)`. Overlapping or touching windows merge.
pub fn gate_windows(act: &Activation, trains: &[Train]) -> Vec<(f64, f64)> {
    let mut w: Vec<(f64, f64)> = match act.model {
        GateModel::Twitch => trains
            .iter()
            .flat_map(|tr| tr.pulses.iter().map(|&t| (t + act.delay, t + act.delay + act.gate_width)))
            .collect(),
        GateModel::Block => {
            trains.iter().map(|tr| (tr.onset + act.delay, tr.onset + tr.duration + act.delay)).collect()
        }
        // MODEL.md §11.1: no gate; releases drive the activator (`crate::calcium`).
        GateModel::Calcium => Vec::new(),
    };
    w.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut merged: Vec<(f64, f64)> = Vec::with_capacity(w.len());
    for (open, close) in w {
        match merged.last_mut() {
            Some(last) if open <= last.1 => last.1 = last.1.max(close),
            _ => merged.push((open, close)),
        }
    }
    merged
}

/// The activator `a` after `dt` seconds from `a0` with the gate constant (§4, exact):
/// `1 − (1 − a0)·e^(−dt/τ1)` while open, `a0·e^(−dt/τ2)` while closed.
#[inline(always)]
pub fn activator<T: Real>(act: &Activation, gate_open: bool, a0: f64, dt: T) -> T {
    if gate_open { -((dt * (-1.0 / act.tau1)).exp() * (1.0 - a0)) + 1.0 } else { (dt * (-1.0 / act.tau2)).exp() * a0 }
}

/// `da/dt` at activator level `a`: `(1 − a)/τ1` while open, `−a/τ2` while closed.
#[inline(always)]
pub fn activator_rate<T: Real>(act: &Activation, gate_open: bool, a: T) -> T {
    if gate_open { (-a + 1.0) / act.tau1 } else { -a / act.tau2 }
}

/// Crossbridge activation `Act = aⁿ/(aⁿ + Kⁿ)` (L&W Eq. 3), in [0, 1].
#[inline(always)]
pub fn crossbridge<T: Real>(act: &Activation, a: T) -> T {
    if a.value() <= 0.0 {
        return T::cst(0.0);
    }
    let r = (a / act.k).powf(act.n);
    if r.value().is_infinite() {
        return T::cst(1.0);
    }
    r / (r + 1.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn activator_follows_its_exponentials() {
        let act = Activation::default();
        // da/dt = (1 − a)/τ1 while open, −a/τ2 while closed: check the exact forms
        // against a fine classical Runge–Kutta march of the ODE.
        let march = |open: bool, a0: f64| {
            let rate = |a: f64| activator_rate(&act, open, a);
            let (mut a, h) = (a0, 1e-5);
            for _ in 0..1000 {
                let k1 = rate(a);
                let k2 = rate(a + 0.5 * h * k1);
                let k3 = rate(a + 0.5 * h * k2);
                let k4 = rate(a + h * k3);
                a += h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
            }
            a
        };
        let exact: f64 = activator(&act, true, 0.2, 0.01);
        assert!((march(true, 0.2) - exact).abs() < 1e-13, "open: {exact}");
        let exact: f64 = activator(&act, false, 0.9, 0.01);
        assert!((march(false, 0.9) - exact).abs() < 1e-13, "closed: {exact}");
        assert!((activator(&act, true, 0.3, 0.0f64) - 0.3).abs() < 1e-15);
    }

    #[test]
    fn crossbridge_is_half_at_k() {
        let act = Activation::default();
        assert!((crossbridge(&act, act.k) - 0.5f64).abs() < 1e-15);
        assert_eq!(crossbridge(&act, 0.0f64), 0.0);
        let x: f64 = crossbridge(&act, 1.0);
        assert!(x > 0.98 && x < 1.0);
    }

    #[test]
    fn windows_merge_and_follow_the_model() {
        let mut act = Activation { delay: 0.01, gate_width: 0.02, ..Default::default() };
        let tr = Train { onset: 0.0, duration: 0.1, pulses: vec![0.0, 0.015, 0.1] };
        let w = gate_windows(&act, std::slice::from_ref(&tr));
        assert_eq!(w.len(), 2);
        assert!((w[0].0 - 0.01).abs() < 1e-15 && (w[0].1 - 0.045).abs() < 1e-15);
        assert!((w[1].0 - 0.11).abs() < 1e-15 && (w[1].1 - 0.13).abs() < 1e-15);
        act.model = GateModel::Block;
        let w = gate_windows(&act, &[tr]);
        assert_eq!(w, vec![(0.01, 0.11)]);
    }
}
