//! Savitzky–Golay smoothing differentiation: the derivative at each sample of a
//! least-squares polynomial fitted to the window around it (shifted windows at the ends).

use hillfit_model::linalg::solve;

/// Weights `w` such that `Σ wᵢ·y(uᵢ)` is the derivative at `e` of the degree-`k`
/// least-squares polynomial through the points at abscissae `u`.
fn derivative_weights(u: &[f64], e: f64, k: usize) -> Option<Vec<f64>> {
    // Normal equations G c = Vᵀ y; the derivative is dᵀc with d_j = j e^{j−1}; so the
    // weights are V G⁻¹ d.
    let m = k + 1;
    let g: Vec<Vec<f64>> =
        (0..m).map(|i| (0..m).map(|j| u.iter().map(|&x| x.powi((i + j) as i32)).sum()).collect()).collect();
    let d: Vec<f64> = (0..m).map(|j| if j == 0 { 0.0 } else { j as f64 * e.powi(j as i32 - 1) }).collect();
    let z = solve(g, d)?;
    Some(u.iter().map(|&x| (0..m).map(|j| z[j] * x.powi(j as i32)).sum()).collect())
}

/// `dy/dt` at every sample by Savitzky–Golay with an odd `window` and polynomial order
/// `order`. Uniform sampling uses precomputed weights; otherwise each window is fitted
/// in its own abscissae. Needs at least `window` samples.
pub fn derivative(t: &[f64], y: &[f64], window: usize, order: usize) -> Option<Vec<f64>> {
    derivative_with_cuts(t, y, window, order, &[])
}

/// [`derivative`] with windows that do not straddle the times in `cuts` (ascending):
/// where the signal has a kink, each side is differentiated from its own samples. A
/// piece shorter than the window is fitted whole when it has more samples than
/// `order + 1`, else across the cut.
pub fn derivative_with_cuts(t: &[f64], y: &[f64], window: usize, order: usize, cuts: &[f64]) -> Option<Vec<f64>> {
    let n = y.len();
    if n < window || window < order + 1 || window % 2 == 0 || t.len() != n {
        return None;
    }
    let m = window / 2;
    let dt = (t[n - 1] - t[0]) / (n - 1) as f64;
    let uniform = t.windows(2).all(|w| ((w[1] - w[0]) - dt).abs() <= 1e-9 * dt.abs());
    // Piece boundaries as sample indices.
    let mut bounds: Vec<usize> = vec![0];
    bounds.extend(cuts.iter().map(|&c| t.partition_point(|&x| x < c)).filter(|&b| b > 0 && b < n));
    bounds.push(n);
    bounds.dedup();
    // Precomputed weights for the full window at each evaluation position (uniform).
    let full: Option<Vec<Vec<f64>>> = if uniform {
        let u: Vec<f64> = (0..window).map(|i| i as f64 - m as f64).collect();
        (0..window).map(|e| derivative_weights(&u, e as f64 - m as f64, order)).collect()
    } else {
        None
    };
    let mut out = vec![0.0; n];
    for piece in bounds.windows(2) {
        let (lo, hi) = (piece[0], piece[1]);
        let len = hi - lo;
        for i in lo..hi {
            let (start, w) = if len >= window {
                ((i.saturating_sub(m)).clamp(lo, hi - window), window)
            } else if len > order + 1 {
                (lo, len)
            } else {
                (i.saturating_sub(m).min(n - window), window)
            };
            let ys = &y[start..start + w];
            out[i] = match (&full, w == window) {
                (Some(full), true) => full[i - start].iter().zip(ys).map(|(a, b)| a * b).sum::<f64>() / dt,
                _ => {
                    let span = &t[start..start + w];
                    let scale = (span[w - 1] - span[0]) / (w - 1) as f64;
                    let u: Vec<f64> = span.iter().map(|&x| (x - t[i]) / scale).collect();
                    let wts = derivative_weights(&u, 0.0, order)?;
                    wts.iter().zip(ys).map(|(a, b)| a * b).sum::<f64>() / scale
                }
            };
        }
    }
    Some(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exact_for_polynomials_up_to_the_order() {
        let t: Vec<f64> = (0..50).map(|i| i as f64 * 0.01).collect();
        let y: Vec<f64> = t.iter().map(|x| 1.0 - 2.0 * x + 3.0 * x * x - 0.5 * x * x * x).collect();
        let d = derivative(&t, &y, 7, 3).unwrap();
        for (x, v) in t.iter().zip(&d) {
            assert!((v - (-2.0 + 6.0 * x - 1.5 * x * x)).abs() < 1e-9, "{x}: {v}");
        }
        // Non-uniform times: the same exactness.
        let t2: Vec<f64> = (0..50).map(|i| i as f64 * 0.01 + 0.002 * ((i * 7 % 5) as f64)).collect();
        let y2: Vec<f64> = t2.iter().map(|x| 1.0 - 2.0 * x + 3.0 * x * x - 0.5 * x * x * x).collect();
        let d2 = derivative(&t2, &y2, 7, 3).unwrap();
        for (x, v) in t2.iter().zip(&d2) {
            assert!((v - (-2.0 + 6.0 * x - 1.5 * x * x)).abs() < 1e-8, "{x}: {v}");
        }
        assert!(derivative(&t[..5], &y[..5], 7, 3).is_none());
    }

    #[test]
    fn cuts_keep_windows_on_one_side_of_a_kink() {
        // |t − 0.25|: slope −1 then +1. Without the cut the samples next to the kink are
        // smeared; with it both sides are exact.
        let t: Vec<f64> = (0..51).map(|i| i as f64 * 0.01).collect();
        let y: Vec<f64> = t.iter().map(|x| (x - 0.25).abs()).collect();
        let plain = derivative(&t, &y, 7, 3).unwrap();
        let cut = derivative_with_cuts(&t, &y, 7, 3, &[0.25]).unwrap();
        assert!((plain[24] + 1.0).abs() > 0.1);
        for (i, v) in cut.iter().enumerate() {
            let want = if i < 25 { -1.0 } else { 1.0 };
            assert!((v - want).abs() < 1e-9, "{i}: {v}");
        }
    }

    #[test]
    fn error_shrinks_with_finer_sampling() {
        let err = |dt: f64| {
            let t: Vec<f64> = (0..(1.0 / dt) as usize).map(|i| i as f64 * dt).collect();
            let y: Vec<f64> = t.iter().map(|x| (7.0 * x).sin()).collect();
            let d = derivative(&t, &y, 7, 3).unwrap();
            t.iter().zip(&d).map(|(x, v)| (v - 7.0 * (7.0 * x).cos()).abs()).fold(0.0, f64::max)
        };
        let (a, b) = (err(0.01), err(0.005));
        // O(h⁴) inside, O(h³) in the shifted end windows, which set the maximum.
        assert!(b < a / 5.0, "{a} {b}");
    }
}
