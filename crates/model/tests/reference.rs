//! An independent, deliberately plain implementation of MODEL.md §4–7 and §11.1–11.2 for
//! the sinusoidal protocol: force `P` itself as the state (not `p = P/Act_e`), libm
//! `powf`, explicit Dormand–Prince 5(4) with its own step control, pulse and gate
//! bookkeeping written out again. Slow (the ODE is stiff at rest, so the explicit steps
//! are stability-limited), but sharing no solver or assembly code with the crate.
//!
//! The calcium model (§11.1) rides in the same explicit solve: `q`, `c` and `b` are three
//! more states, integrated with `P` under the same error control (no Taylor track, no
//! `act_min` crossings located in advance); each release is a jump of `q` at `t_k + d`
//! (a cut), by `r_k = R(t_k⁻)` with `R` in closed form per pulse (§11.2).
//!
//! The branch of the heat rate (MODEL.md §7) is the sign of `V_CE`, except at the tie
//! `V_CE = 0` of an isometric run (Decision f): within [`TIE`] of `p = 1` the branch is
//! shortening while the activation rises (the gate is open; for the calcium model
//! `dc/dt > 0`, §11.3) and `Act > act_min`, lengthening otherwise.
//!
//! The extensions of MODEL.md §9.1 and §9.3 are written from the text: `P` stays the
//! state, `f_L` follows from `L_MTU` and `x(P)`, and with `k_velocity > 0` the
//! `Act`–`V_CE` fixed point is bisected at every evaluation.

use hillfit_model::force_velocity::ForceVelocity;
use hillfit_model::params::{Config, ForceLength, GateModel, Thermoelastic};
use hillfit_model::see::See;

/// The half-width of the tie `p = 1` (Decision f) for the gate models, in `p`.
pub const TIE: f64 = 1e-12;

/// The calcium model's tie. The explicit solve holds `P` to `atol = 1e-14` `P0`, so where
/// `P ≈ act_min·p` sits on the tie, `p` is only known to ~1e-10: a narrower band would let
/// the solver's noise choose the branch. Where the exact `p` relaxes onto 1 it does so in
/// ~1e-5 s, so the band's width moves no total visibly (the tests check 1e-8 against 1e-10).
pub const CALCIUM_TIE: f64 = 1e-9;

/// State: `P`, `W`, `H`, `W_CE`, and the calcium model's `q`, `c`, `b`.
const NS: usize = 7;

pub struct RefRun {
    pub work: f64,
    pub heat: f64,
    pub peak_force: f64,
    #[allow(dead_code)]
    pub final_force: f64,
    pub cycle_work: Vec<f64>,
    /// The largest `Act` over the run (calcium model without §9.3; 0 otherwise).
    #[allow(dead_code)]
    pub peak_act: f64,
}

struct Ctx<'a> {
    cfg: &'a Config,
    see: See,
    fv: ForceVelocity,
    gate_open: bool,
    a0: f64,
    t0: f64,
    onset: Option<f64>,
    tie: f64,
}

impl Ctx<'_> {
    fn calcium(&self) -> bool {
        self.cfg.activation.model == GateModel::Calcium
    }

    /// The activator at `t`: L&W's `a` in closed form (§4), or the state `c` (§11.1).
    fn activator(&self, t: f64, y: &[f64; NS]) -> f64 {
        let ac = &self.cfg.activation;
        if self.calcium() {
            y[5]
        } else if self.gate_open {
            1.0 - (1.0 - self.a0) * (-(t - self.t0) / ac.tau1).exp()
        } else {
            self.a0 * (-(t - self.t0) / ac.tau2).exp()
        }
    }

    /// `Act = s·aⁿ/(aⁿ + K_effⁿ)` with `K_eff = K·(1 + kv·max(V_CE, 0)/Vmax)` (§9.3, §11.4).
    fn act_of(&self, a: f64, v_ce: f64) -> f64 {
        let ac = &self.cfg.activation;
        if a <= 0.0 {
            return 0.0;
        }
        let k_eff = ac.k * (1.0 + ac.k_velocity * v_ce.max(0.0) / self.cfg.muscle.vmax);
        let an = a.powf(ac.n);
        ac.act_scale * (an / (an + k_eff.powf(ac.n)))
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
    /// `Act = g(Act)` by bisection on [0, s] (`Act − g(Act)` increases).
    fn act_and_velocity(&self, a: f64, p: f64, fl: f64) -> (f64, f64) {
        let m = &self.cfg.muscle;
        let v_of = |act: f64| m.vmax * self.fv.velocity(p / (act.max(m.act_min) * fl));
        if self.cfg.activation.k_velocity == 0.0 {
            let act = self.act_of(a, 0.0);
            return (act, v_of(act));
        }
        let (mut lo, mut hi) = (0.0f64, self.cfg.activation.act_scale);
        for _ in 0..200 {
            let mid = 0.5 * (lo + hi);
            if mid <= lo || mid >= hi {
                break;
            }
            if mid - self.act_of(a, v_of(mid)) > 0.0 {
                hi = mid;
            } else {
                lo = mid;
            }
        }
        let act = 0.5 * (lo + hi);
        (act, v_of(act))
    }

    /// The calcium model's `[dq/dt, dc/dt, db/dt]` (§11.1).
    fn calcium_rates(&self, y: &[f64; NS]) -> [f64; 3] {
        let ac = &self.cfg.activation;
        let (q, c, b) = (y[4], y[5], y[6]);
        [
            -q / ac.tau_r,
            q / ac.tau_r - c * (1.0 + ac.rho * (1.0 - b)) / ac.tau_d,
            c * (1.0 - b) / ac.tau_on - b / ac.tau_off,
        ]
    }

    /// Whether the activation rises, for Decision (f): the gate is open, or `dc/dt > 0`.
    fn rising(&self, y: &[f64; NS]) -> bool {
        if self.calcium() { self.calcium_rates(y)[1] > 0.0 } else { self.gate_open }
    }

    /// `Act`, `V_CE`, `f_L` and the heat branch at `(t, y)`.
    fn mechanics(&self, t: f64, y: &[f64; NS]) -> (f64, f64, f64, bool) {
        let m = &self.cfg.muscle;
        let pr = &self.cfg.protocol;
        let w = 2.0 * std::f64::consts::PI * pr.frequency;
        let l_mtu = -0.5 * pr.amplitude_pp * (w * t).cos();
        let p = y[0];
        let fl = self.f_l(l_mtu, p);
        let (act, v_ce) = self.act_and_velocity(self.activator(t, y), p, fl);
        let pn = p / (act.max(m.act_min) * fl);
        let lengthening = if pr.amplitude_pp == 0.0 && (pn - 1.0).abs() <= self.tie {
            !(self.rising(y) && act > m.act_min)
        } else {
            v_ce < 0.0
        };
        (act, v_ce, fl, lengthening)
    }

    /// [dP/dt, dW/dt, dH/dt, dWce/dt, dq/dt, dc/dt, db/dt]
    fn rhs(&self, t: f64, y: &[f64; NS]) -> [f64; NS] {
        let m = &self.cfg.muscle;
        let pr = &self.cfg.protocol;
        let w = 2.0 * std::f64::consts::PI * pr.frequency;
        let v_mtu = -0.5 * pr.amplitude_pp * w * (w * t).sin();
        let p = y[0];
        let (act, v_ce, fl, lengthening) = self.mechanics(t, y);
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
        let [dq, dc, db] = if self.calcium() { self.calcium_rates(y) } else { [0.0; 3] };
        [dp, p * v_mtu, heat, p * v_ce, dq, dc, db]
    }

    /// `Act` at `(t, y)` (§9.3 left out: used for the peak of the calcium model only).
    fn act(&self, t: f64, y: &[f64; NS]) -> f64 {
        self.act_of(self.activator(t, y), 0.0)
    }
}

/// Stimulus times and train onsets of a config's protocol (MODEL.md §5).
fn pulses_and_onsets(cfg: &Config) -> (Vec<(f64, f64)>, Vec<f64>) {
    let pr = &cfg.protocol;
    let period = 1.0 / pr.frequency;
    let stim: Vec<u32> = match &pr.stimulated_cycles {
        hillfit_model::params::StimulatedCycles::List(v) => v.clone(),
        _ => (0..pr.cycles).collect(),
    };
    let mut trains = Vec::new();
    let mut onsets = Vec::new();
    for c in stim {
        let on = c as f64 * period + period / 2.0 + pr.phase / 100.0 * period;
        onsets.push(on);
        let n_pulses = (0..).take_while(|&j| (j as f64) / pr.stim_frequency < pr.duty * period).count();
        trains.push((on, n_pulses));
    }
    let pulses =
        trains.iter().flat_map(|&(on, n)| (0..n).map(move |j| (on, on + j as f64 / pr.stim_frequency))).collect();
    (pulses, onsets)
}

/// The reference solve of a config's protocol at relative tolerance `rtol`.
pub fn reference(cfg: &Config, rtol: f64) -> RefRun {
    reference_with_tie(cfg, rtol, if cfg.activation.model == GateModel::Calcium { CALCIUM_TIE } else { TIE })
}

/// [`reference`] with the half-width of the tie of Decision (f) given.
pub fn reference_with_tie(cfg: &Config, rtol: f64, tie: f64) -> RefRun {
    let pr = &cfg.protocol;
    let ac = &cfg.activation;
    let period = 1.0 / pr.frequency;
    let t_end = pr.cycles as f64 * period;
    let (pulses, onsets) = pulses_and_onsets(cfg);
    let mut windows = Vec::new();
    // The calcium model's releases (§11.1–11.2): (t_k + d, r_k).
    let mut releases: Vec<(f64, f64)> = Vec::new();
    match ac.model {
        GateModel::Twitch => {
            for &(_, tk) in &pulses {
                windows.push((tk + ac.delay, tk + ac.delay + ac.gate_width));
            }
        }
        GateModel::Block => {
            for &on in &onsets {
                windows.push((on + ac.delay, on + pr.duty * period + ac.delay));
            }
        }
        GateModel::Calcium => {
            let mut times: Vec<f64> = pulses.iter().map(|p| p.1).collect();
            times.sort_by(f64::total_cmp);
            let mut avail = 1.0f64;
            let mut previous: Option<f64> = None;
            for tk in times {
                let r = if ac.release_use > 0.0 {
                    if let Some(tp) = previous {
                        avail = 1.0 - (1.0 - avail) * (-(tk - tp) / ac.release_recovery).exp();
                    }
                    previous = Some(tk);
                    let r = avail;
                    avail *= 1.0 - ac.release_use;
                    r
                } else {
                    1.0
                };
                releases.push((tk + ac.delay, r));
            }
        }
    }
    windows.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut cuts = vec![0.0, t_end];
    for &(a, b) in &windows {
        cuts.push(a);
        cuts.push(b);
    }
    cuts.extend(releases.iter().map(|r| r.0));
    cuts.extend(&onsets);
    cuts.extend((1..pr.cycles).map(|c| c as f64 * period));
    cuts.retain(|&c| (0.0..=t_end).contains(&c));
    cuts.sort_by(f64::total_cmp);
    cuts.dedup();

    let mut y = [0.0f64; NS];
    let mut a = 0.0f64;
    let mut peak = 0.0f64;
    let mut peak_act = 0.0f64;
    let mut h = 1e-7;
    let mut cycle_marks = vec![];
    for seg in cuts.windows(2) {
        let (s, e) = (seg[0], seg[1]);
        // Releases at the start of the segment jump q (§11.1).
        y[4] += releases.iter().filter(|r| r.0 == s).map(|r| r.1).sum::<f64>();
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
            tie,
        };
        dopri5(&ctx, s, e, &mut y, &mut h, rtol, &mut peak, &mut peak_act);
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
    RefRun { work: y[1], heat: y[2], peak_force: peak, final_force: y[0], cycle_work, peak_act }
}

/// The largest value of the cubic Hermite interpolant of `(x0, d0)`, `(x1, d1)` over a
/// step of length `h` where it has an interior maximum (`d0 > 0 > d1`): the root of its
/// derivative, bisected.
fn hermite_max(x0: f64, x1: f64, d0: f64, d1: f64, h: f64) -> f64 {
    let value = |s: f64| {
        let h00 = 2.0 * s * s * s - 3.0 * s * s + 1.0;
        let h10 = s * s * s - 2.0 * s * s + s;
        let h01 = -2.0 * s * s * s + 3.0 * s * s;
        let h11 = s * s * s - s * s;
        h00 * x0 + h10 * h * d0 + h01 * x1 + h11 * h * d1
    };
    let slope = |s: f64| {
        let h00 = 6.0 * s * s - 6.0 * s;
        let h10 = 3.0 * s * s - 4.0 * s + 1.0;
        let h01 = -6.0 * s * s + 6.0 * s;
        let h11 = 3.0 * s * s - 2.0 * s;
        h00 * x0 + h10 * h * d0 + h01 * x1 + h11 * h * d1
    };
    let (mut lo, mut hi) = (0.0f64, 1.0f64);
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if slope(mid) > 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    value(lo).max(value(hi))
}

#[allow(clippy::too_many_arguments)]
fn dopri5(ctx: &Ctx, t0: f64, t1: f64, y: &mut [f64; NS], h: &mut f64, rtol: f64, peak: &mut f64, peak_act: &mut f64) {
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
    let calcium = ctx.calcium();
    // Error control on P, W, H (and q, c, b for the calcium model); W_CE is a diagnostic.
    let controlled: &[usize] = if calcium { &[0, 1, 2, 4, 5, 6] } else { &[0, 1, 2] };
    let mut t = t0;
    let mut k0 = ctx.rhs(t, y);
    if calcium {
        *peak_act = peak_act.max(ctx.act(t, y));
    }
    while t < t1 {
        let last = *h >= t1 - t;
        let hh = if last { t1 - t } else { *h };
        let mut k = [[0.0; NS]; 7];
        k[0] = k0;
        for s in 1..7 {
            let mut u = *y;
            for (j, kj) in k.iter().enumerate().take(s) {
                for i in 0..NS {
                    u[i] += hh * A[s][j] * kj[i];
                }
            }
            k[s] = ctx.rhs(t + C[s] * hh, &u);
        }
        let mut ynew = *y;
        for (j, kj) in k.iter().enumerate().take(6) {
            for i in 0..NS {
                ynew[i] += hh * A[6][j] * kj[i];
            }
        }
        let mut err = 0.0f64;
        for &i in controlled {
            let e: f64 = (0..7).map(|j| E[j] * k[j][i]).sum::<f64>() * hh;
            err = err.max(e.abs() / (atol + rtol * y[i].abs().max(ynew[i].abs())));
        }
        if err <= 1.0 {
            if ynew[0] < 0.0 {
                ynew[0] = 0.0;
            }
            // Peaks: cubic Hermite on (x, x') at both ends of the step.
            let (p0, p1, d0, d1) = (y[0], ynew[0], k[0][0], k[6][0]);
            *peak = peak.max(p0.max(p1));
            if d0 > 0.0 && d1 < 0.0 {
                *peak = peak.max(hermite_max(p0, p1, d0, d1, hh));
            }
            if calcium {
                // Act is increasing in c (without §9.3): the peak of c is the peak of Act.
                let (c0, c1, e0, e1) = (y[5], ynew[5], k[0][5], k[6][5]);
                let mut c_max = c0.max(c1);
                if e0 > 0.0 && e1 < 0.0 {
                    c_max = c_max.max(hermite_max(c0, c1, e0, e1, hh));
                }
                let mut at = ynew;
                at[5] = c_max;
                *peak_act = peak_act.max(ctx.act(t + hh, &at));
            }
            *y = ynew;
            t += hh;
            k0 = ctx.rhs(t, y);
            *h = hh * (0.9 * err.max(1e-10).powf(-0.2)).clamp(0.2, 5.0);
            if last {
                *h = h.max(hh);
            }
        } else {
            *h = hh * (0.9 * err.powf(-0.2)).clamp(0.1, 1.0);
        }
    }
}
