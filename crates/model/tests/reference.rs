//! An independent, deliberately plain implementation of MODEL.md §4–7 for the
//! sinusoidal protocol: force `P` itself as the state (not `p = P/Act_e`), libm `powf`,
//! explicit Dormand–Prince 5(4) with its own step control, pulse and gate bookkeeping
//! written out again. Slow (the ODE is stiff at rest, so the explicit steps are
//! stability-limited), but sharing no solver or assembly code with the crate.
//!
//! The branch of the heat rate (MODEL.md §7) is the sign of `V_CE`, except at the tie
//! `V_CE = 0` of an isometric run (Decision f): within `1e-12` of `p = 1` the branch is
//! shortening while the gate is open and `Act > act_min`, lengthening otherwise.
//!
//! The extensions of MODEL.md §9.1 and §9.3 are written from the text: `P` stays the
//! state, `f_L` follows from `L_MTU` and `x(P)`, and with `k_velocity > 0` the
//! `Act`–`V_CE` fixed point is bisected at every evaluation.

use hillfit_model::force_velocity::ForceVelocity;
use hillfit_model::params::{Config, ForceLength, GateModel, Thermoelastic};
use hillfit_model::see::See;

pub struct RefRun {
    pub work: f64,
    pub heat: f64,
    pub peak_force: f64,
    #[allow(dead_code)]
    pub final_force: f64,
    pub cycle_work: Vec<f64>,
}

struct Ctx<'a> {
    cfg: &'a Config,
    see: See,
    fv: ForceVelocity,
    gate_open: bool,
    a0: f64,
    t0: f64,
    onset: Option<f64>,
}

impl Ctx<'_> {
    /// `Act` at activator `a(t)` with `K_eff = K·(1 + kv·max(V_CE, 0)/Vmax)` (§9.3).
    fn act_at(&self, t: f64, v_ce: f64) -> f64 {
        let ac = &self.cfg.activation;
        let a = if self.gate_open {
            1.0 - (1.0 - self.a0) * (-(t - self.t0) / ac.tau1).exp()
        } else {
            self.a0 * (-(t - self.t0) / ac.tau2).exp()
        };
        let k_eff = ac.k * (1.0 + ac.k_velocity * v_ce.max(0.0) / self.cfg.muscle.vmax);
        let an = a.powf(ac.n);
        an / (an + k_eff.powf(ac.n))
    }

    /// §9.1: `f_L(l_CE)`, `l_CE = 1 + lce_offset + L_MTU − x(P)`.
    fn f_l(&self, l_mtu: f64, p: f64) -> f64 {
        let m = &self.cfg.muscle;
        match m.force_length {
            ForceLength::None => 1.0,
            ForceLength::Gaussian => {
                let l = 1.0 + m.lce_offset + l_mtu - self.see.extension(p);
                (-(l - 1.0).powi(2) / m.fl_gamma).exp()
            }
        }
    }

    /// `Act` and `V_CE` at force `p` (§3, §9.3): with `kv > 0` the fixed point
    /// `Act = g(Act)` by bisection on [0, 1] (`Act − g(Act)` increases).
    fn act_and_velocity(&self, t: f64, p: f64, fl: f64) -> (f64, f64) {
        let m = &self.cfg.muscle;
        let v_of = |act: f64| m.vmax * self.fv.velocity(p / (act.max(m.act_min) * fl));
        if self.cfg.activation.k_velocity == 0.0 {
            let act = self.act_at(t, 0.0);
            return (act, v_of(act));
        }
        let (mut lo, mut hi) = (0.0f64, 1.0f64);
        for _ in 0..200 {
            let mid = 0.5 * (lo + hi);
            if mid <= lo || mid >= hi {
                break;
            }
            if mid - self.act_at(t, v_of(mid)) > 0.0 {
                hi = mid;
            } else {
                lo = mid;
            }
        }
        let act = 0.5 * (lo + hi);
        (act, v_of(act))
    }

    /// [dP/dt, dW/dt, dH/dt, dWce/dt]
    fn rhs(&self, t: f64, p: f64) -> [f64; 4] {
        let m = &self.cfg.muscle;
        let pr = &self.cfg.protocol;
        let w = 2.0 * std::f64::consts::PI * pr.frequency;
        let v_mtu = -0.5 * pr.amplitude_pp * w * (w * t).sin();
        let l_mtu = -0.5 * pr.amplitude_pp * (w * t).cos();
        let fl = self.f_l(l_mtu, p);
        let (act, v_ce) = self.act_and_velocity(t, p, fl);
        let act_e = act.max(m.act_min);
        let v = v_ce / m.vmax;
        let mut dp = self.see.stiffness(p) * (v_ce - v_mtu);
        if p <= 0.0 && dp < 0.0 {
            dp = 0.0;
        }
        // §9.1: heat terms that scale with Act use Act·f_L.
        let h_m = act * fl * m.vmax / (m.g * m.g);
        let h_l = match self.onset {
            Some(on) => h_m * (0.8 * (-0.72 * (t - on)).exp() + 0.175 * (-0.022 * (t - on)).exp()),
            None => 0.0,
        };
        let h_t = -0.014 * dp;
        let pn = p / (act_e * fl);
        let lengthening = if pr.amplitude_pp == 0.0 && (pn - 1.0).abs() <= 1e-12 {
            !(self.gate_open && act > m.act_min)
        } else {
            v_ce < 0.0
        };
        let en = &self.cfg.energetics;
        let heat = if !lengthening {
            h_m + h_l + act * fl * v_ce / m.g + h_t
        } else {
            let f = self.fv.force(v);
            let mut h = h_m * (0.3 + 0.7 * (-8.0 * (f - 1.0)).exp()) + p * v_ce.abs();
            if en.lengthening_adds_labile {
                h += h_l;
            }
            if en.thermoelastic == Thermoelastic::Always {
                h += h_t;
            }
            h
        };
        [dp, p * v_mtu, heat, p * v_ce]
    }
}

/// The reference solve of a config's protocol at relative tolerance `rtol`.
pub fn reference(cfg: &Config, rtol: f64) -> RefRun {
    let pr = &cfg.protocol;
    let ac = &cfg.activation;
    let period = 1.0 / pr.frequency;
    let t_end = pr.cycles as f64 * period;
    // Trains per MODEL.md §5.
    let stim: Vec<u32> = match &pr.stimulated_cycles {
        hillfit_model::params::StimulatedCycles::List(v) => v.clone(),
        _ => (0..pr.cycles).collect(),
    };
    let mut windows = Vec::new();
    let mut onsets = Vec::new();
    for c in stim {
        let on = c as f64 * period + period / 2.0 + pr.phase / 100.0 * period;
        onsets.push(on);
        let n_pulses = (0..).take_while(|&j| (j as f64) / pr.stim_frequency < pr.duty * period).count();
        match ac.model {
            GateModel::Twitch => {
                for j in 0..n_pulses {
                    let tk = on + j as f64 / pr.stim_frequency;
                    windows.push((tk + ac.delay, tk + ac.delay + ac.gate_width));
                }
            }
            GateModel::Block => windows.push((on + ac.delay, on + pr.duty * period + ac.delay)),
            GateModel::Calcium => panic!("this reference solves L&W's gates (MODEL.md §4) only"),
        }
    }
    windows.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut cuts = vec![0.0, t_end];
    for &(a, b) in &windows {
        cuts.push(a);
        cuts.push(b);
    }
    cuts.extend(&onsets);
    cuts.extend((1..pr.cycles).map(|c| c as f64 * period));
    cuts.retain(|&c| (0.0..=t_end).contains(&c));
    cuts.sort_by(f64::total_cmp);
    cuts.dedup();

    let mut y = [0.0f64; 4];
    let mut a = 0.0f64;
    let mut peak = 0.0f64;
    let mut h = 1e-7;
    let mut cycle_marks = vec![];
    for seg in cuts.windows(2) {
        let (s, e) = (seg[0], seg[1]);
        let mid = 0.5 * (s + e);
        let gate_open = windows.iter().any(|&(o, c)| o <= mid && mid < c);
        let onset = onsets.iter().copied().filter(|&o| o <= s).reduce(f64::max);
        let ctx = Ctx {
            cfg,
            see: See::from_muscle(&cfg.muscle),
            fv: ForceVelocity::from_muscle(&cfg.muscle),
            gate_open,
            a0: a,
            t0: s,
            onset,
        };
        dopri5(&ctx, s, e, &mut y, &mut h, rtol, &mut peak);
        a = if gate_open { 1.0 - (1.0 - a) * (-(e - s) / ac.tau1).exp() } else { a * (-(e - s) / ac.tau2).exp() };
        if ((e / period).round() * period - e).abs() < 1e-12 {
            cycle_marks.push(y[1]);
        }
    }
    let mut cycle_work = vec![];
    let mut last = 0.0;
    for w in cycle_marks {
        cycle_work.push(w - last);
        last = w;
    }
    RefRun { work: y[1], heat: y[2], peak_force: peak, final_force: y[0], cycle_work }
}

fn dopri5(ctx: &Ctx, t0: f64, t1: f64, y: &mut [f64; 4], h: &mut f64, rtol: f64, peak: &mut f64) {
    const C: [f64; 7] = [0.0, 0.2, 0.3, 0.8, 8.0 / 9.0, 1.0, 1.0];
    const A: [[f64; 6]; 7] = [
        [0.0; 6],
        [0.2, 0.0, 0.0, 0.0, 0.0, 0.0],
        [3.0 / 40.0, 9.0 / 40.0, 0.0, 0.0, 0.0, 0.0],
        [44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0, 0.0, 0.0, 0.0],
        [19372.0 / 6561.0, -25360.0 / 2187.0, 64448.0 / 6561.0, -212.0 / 729.0, 0.0, 0.0],
        [9017.0 / 3168.0, -355.0 / 33.0, 46732.0 / 5247.0, 49.0 / 176.0, -5103.0 / 18656.0, 0.0],
        [35.0 / 384.0, 0.0, 500.0 / 1113.0, 125.0 / 192.0, -2187.0 / 6784.0, 11.0 / 84.0],
    ];
    const E: [f64; 7] = [
        35.0 / 384.0 - 5179.0 / 57600.0,
        0.0,
        500.0 / 1113.0 - 7571.0 / 16695.0,
        125.0 / 192.0 - 393.0 / 640.0,
        -2187.0 / 6784.0 + 92097.0 / 339200.0,
        11.0 / 84.0 - 187.0 / 2100.0,
        -1.0 / 40.0,
    ];
    let atol = 1e-14;
    let mut t = t0;
    let mut k0 = ctx.rhs(t, y[0]);
    while t < t1 {
        let last = *h >= t1 - t;
        let hh = if last { t1 - t } else { *h };
        let mut k = [[0.0; 4]; 7];
        k[0] = k0;
        for s in 1..7 {
            let mut u = *y;
            for (j, kj) in k.iter().enumerate().take(s) {
                for i in 0..4 {
                    u[i] += hh * A[s][j] * kj[i];
                }
            }
            k[s] = ctx.rhs(t + C[s] * hh, u[0]);
        }
        let mut ynew = *y;
        for (j, kj) in k.iter().enumerate().take(6) {
            for i in 0..4 {
                ynew[i] += hh * A[6][j] * kj[i];
            }
        }
        let mut err = 0.0f64;
        for i in 0..3 {
            let e: f64 = (0..7).map(|j| E[j] * k[j][i]).sum::<f64>() * hh;
            err = err.max(e.abs() / (atol + rtol * y[i].abs().max(ynew[i].abs())));
        }
        if err <= 1.0 {
            if ynew[0] < 0.0 {
                ynew[0] = 0.0;
            }
            // Peak: cubic Hermite on (P, P') at both ends.
            let (p0, p1, d0, d1) = (y[0], ynew[0], k[0][0], k[6][0]);
            *peak = peak.max(p0.max(p1));
            if d0 > 0.0 && d1 < 0.0 {
                for i in 1..200 {
                    let s = i as f64 / 200.0;
                    let h00 = 2.0 * s * s * s - 3.0 * s * s + 1.0;
                    let h10 = s * s * s - 2.0 * s * s + s;
                    let h01 = -2.0 * s * s * s + 3.0 * s * s;
                    let h11 = s * s * s - s * s;
                    *peak = peak.max(h00 * p0 + h10 * hh * d0 + h01 * p1 + h11 * hh * d1);
                }
            }
            *y = ynew;
            t += hh;
            k0 = ctx.rhs(t, y[0]);
            *h = hh * (0.9 * err.max(1e-10).powf(-0.2)).clamp(0.2, 5.0);
            if last {
                *h = h.max(hh);
            }
        } else {
            *h = hh * (0.9 * err.powf(-0.2)).clamp(0.1, 1.0);
        }
    }
}
