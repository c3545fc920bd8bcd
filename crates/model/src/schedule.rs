//! A run cut into smooth pieces (MODEL.md §4, §6, §11): between gate edges, train onsets
//! and interval boundaries, and where `Act` crosses `act_min`; and the run's peak `Act`
//! from its pieces.

use crate::activation;
use crate::calcium::Track;
use crate::piece::{Model, PieceSpec};

/// Cut the run into smooth pieces: between consecutive `cuts`, and additionally where
/// `Act` crosses `act_min`, the kink of `Act_e = max(Act, act_min)` (MODEL.md §3). The
/// crossing time is exact: `a(t)` is an exponential and `Act(a)` is monotone.
pub(crate) fn plan_pieces(model: &Model, cuts: &[f64], windows: &[(f64, f64)], onsets: &[f64]) -> Vec<PieceSpec> {
    let act = &model.activation;
    // Act·s = act_min (§11.4–11.5; dividing by s = 1 is exact).
    let r = model.fv.act_min / act.act_scale;
    // Activator level at which Act = act_min.
    let a_star = act.k * (r / (1.0 - r)).powf(1.0 / act.n);
    let mut pieces = Vec::with_capacity(cuts.len() + 8);
    let (mut window_idx, mut onset_idx, mut a) = (0, 0, 0.0f64);
    for seg in cuts.windows(2) {
        let (s, e) = (seg[0], seg[1]);
        if e <= s {
            continue;
        }
        while window_idx < windows.len() && windows[window_idx].1 <= s {
            window_idx += 1;
        }
        let gate_open = window_idx < windows.len() && windows[window_idx].0 <= s;
        while onset_idx < onsets.len() && onsets[onset_idx] <= s {
            onset_idx += 1;
        }
        let onset = onset_idx.checked_sub(1).map(|i| onsets[i]);
        let cross = if gate_open && a < a_star {
            -act.tau1 * ((1.0 - a_star) / (1.0 - a)).ln()
        } else if !gate_open && a > a_star {
            act.tau2 * (a / a_star).ln()
        } else {
            f64::INFINITY
        };
        let split = s + cross;
        // Which side of act_min a piece is on, judged at its middle.
        let follows = |a0: f64, s: f64, e: f64| {
            activation::crossbridge(act, activation::activator(act, gate_open, a0, 0.5 * (e - s))) > r
        };
        if cross > 0.0 && split < e && split > s {
            pieces.push(PieceSpec {
                s,
                e: split,
                gate_open,
                a0: a,
                onset,
                follows_act: follows(a, s, split),
                steps: (0, 0),
            });
            let a_mid = activation::activator(act, gate_open, a, split - s);
            pieces.push(PieceSpec {
                s: split,
                e,
                gate_open,
                a0: a_mid,
                onset,
                follows_act: follows(a_mid, split, e),
                steps: (0, 0),
            });
        } else {
            pieces.push(PieceSpec { s, e, gate_open, a0: a, onset, follows_act: follows(a, s, e), steps: (0, 0) });
        }
        a = activation::activator(act, gate_open, a, e - s);
    }
    pieces
}

/// The calcium model's pieces (MODEL.md §11.3): between consecutive `cuts` (which hold
/// every release time), split where `c` crosses the level at which `s·Act = act_min`, and
/// under it at the track's step boundaries, each with the track's steps that cover it.
pub(crate) fn plan_calcium(model: &Model, cuts: &[f64], track: &Track, onsets: &[f64]) -> Vec<PieceSpec> {
    let act = &model.activation;
    let r = model.fv.act_min / act.act_scale;
    let c_star = if r < 1.0 { act.k * (r / (1.0 - r)).powf(1.0 / act.n) } else { f64::INFINITY };
    let mut pieces = Vec::with_capacity(2 * cuts.len());
    let mut onset_idx = 0;
    let mut points = Vec::new();
    for seg in cuts.windows(2) {
        let (s, e) = (seg[0], seg[1]);
        if e <= s {
            continue;
        }
        while onset_idx < onsets.len() && onsets[onset_idx] <= s {
            onset_idx += 1;
        }
        let onset = onset_idx.checked_sub(1).map(|i| onsets[i]);
        points.clear();
        points.push(s);
        if c_star.is_finite() {
            points.extend(track.crossings(c_star, s, e));
        }
        points.push(e);
        for w in points.windows(2) {
            let (a, b) = (w[0], w[1]);
            if b <= a {
                continue;
            }
            let c_mid = track.c(0.5 * (a + b));
            let follows_act = activation::crossbridge(act, c_mid) * act.act_scale > model.fv.act_min;
            // Under act_min the stiff state does not see Act (Act_e = act_min), so its
            // steps grow long, and one carried over from rest into the piece after a
            // release would jump the whole transient of Act: the heat quadrature's error
            // estimate sees it only at the stage times and can miss it. There the piece is
            // cut at the track's step boundaries too, so that no solver step spans more
            // than one Taylor step (about 1.5 of the fastest active time constant of q, c, b).
            let mut from_t = a;
            let inner = if follows_act { &[][..] } else { track.steps.get(track.step_index(a) + 1..).unwrap_or(&[]) };
            for t in inner.iter().map(|st| st.t0).take_while(|&t| t < b).chain([b]) {
                if t <= from_t {
                    continue;
                }
                let from = track.step_index(from_t);
                let to = track.steps.partition_point(|st| st.t0 < t).max(from + 1);
                pieces.push(PieceSpec {
                    s: from_t,
                    e: t,
                    gate_open: false,
                    a0: 0.0,
                    onset,
                    follows_act,
                    steps: (from, to),
                });
                from_t = t;
            }
        }
    }
    pieces
}

/// The largest `Act` over the run where it is a function of time alone (without §9.3):
/// L&W's `a` is monotone on every piece (rising while the gate is open, falling while it
/// is closed), so the ends of the pieces hold it; the calcium model's `c` peaks inside
/// the intervals between releases, where [`Track::max_c`] finds it. `Act = s·aⁿ/(aⁿ + Kⁿ)`
/// is increasing in the activator.
pub(crate) fn peak_activation(model: &Model, track: Option<&Track>, pieces: &[PieceSpec]) -> f64 {
    let act = &model.activation;
    let a_max = match track {
        Some(tr) => match (tr.steps.first(), tr.steps.last()) {
            (Some(f), Some(l)) => tr.max_c(f.t0, l.t1),
            _ => 0.0,
        },
        None => pieces
            .iter()
            .fold(0.0f64, |m, pc| m.max(pc.a0).max(activation::activator(act, pc.gate_open, pc.a0, pc.e - pc.s))),
    };
    activation::crossbridge(act, a_max) * act.act_scale
}
