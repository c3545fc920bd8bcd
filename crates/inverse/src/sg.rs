//! Savitzky–Golay smoothing differentiation: the derivative at each sample of a
//! least-squares polynomial fitted to the window around it (shifted windows at the ends).

use nalgebra::{DMatrix, DVector};

/// The least-squares fit of a degree-`k` polynomial at abscissae `u`, by QR of the
/// Vandermonde matrix in `x = u/s` with `s = max|u|` (so `|x| ≤ 1`): normal equations
/// would square its condition number, which grows fast with the order and the window.
struct PolyFit {
    /// Orthonormal columns spanning the polynomials at the abscissae (rows × `k + 1`).
    q: DMatrix<f64>,
    /// `V = Q·R`.
    r: DMatrix<f64>,
    /// The abscissae's scale.
    s: f64,
}

impl PolyFit {
    /// `None` when the abscissae cannot pin a degree-`k` polynomial.
    fn new(u: &[f64], k: usize) -> Option<Self> {
        let m = k + 1;
        let s = u.iter().fold(0.0f64, |a, &x| a.max(x.abs()));
        if u.len() < m || !(s > 0.0 && s.is_finite()) {
            return None;
        }
        // Powers by repeated multiplication, column by column.
        let mut v = DMatrix::zeros(u.len(), m);
        for (i, &x) in u.iter().enumerate() {
            let x = x / s;
            let mut p = 1.0;
            for j in 0..m {
                v[(i, j)] = p;
                p *= x;
            }
        }
        let qr = v.qr();
        let r = qr.r();
        // A numerically rank-deficient fit has a negligible diagonal in R.
        let big = r.diagonal().iter().fold(0.0f64, |a, d| a.max(d.abs()));
        if !big.is_finite() || r.diagonal().iter().any(|d| !d.is_finite() || d.abs() <= 1e-12 * big) {
            return None;
        }
        Some(Self { q: qr.q(), r, s })
    }

    /// `z` with `Q·z` the weights of the derivative at `e` (in the units of `u`): the
    /// derivative is `dᵀc` with `c = R⁻¹Qᵀy` and `d_j = j·(e/s)^(j−1)/s`, so
    /// `z = R⁻ᵀd`.
    fn derivative_z(&self, e: f64) -> Option<DVector<f64>> {
        let m = self.r.nrows();
        let x = e / self.s;
        let mut d = DVector::zeros(m);
        let mut p = 1.0 / self.s;
        for j in 1..m {
            d[j] = j as f64 * p;
            p *= x;
        }
        self.r.tr_solve_upper_triangular(&d)
    }

    /// Weights `w` such that `Σ wᵢ·y(uᵢ)` is the derivative at `e` of the fitted
    /// polynomial.
    fn derivative_weights(&self, e: f64) -> Option<Vec<f64>> {
        Some((&self.q * self.derivative_z(e)?).as_slice().to_vec())
    }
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
    // Uniform sampling: one fit of the full window (abscissae in samples from its
    // centre) and its centre weights; off-centre positions (the shifted windows at the
    // ends) use the window's projection `Qᵀy`, computed once per window.
    let full = if uniform {
        let u: Vec<f64> = (0..window).map(|i| i as f64 - m as f64).collect();
        let fit = PolyFit::new(&u, order)?;
        let centre = fit.derivative_weights(0.0)?;
        Some((fit, centre))
    } else {
        None
    };
    let mut projected: Option<(usize, DVector<f64>)> = None;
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
                (Some((_, centre)), true) if i - start == m => {
                    centre.iter().zip(ys).map(|(a, b)| a * b).sum::<f64>() / dt
                }
                (Some((fit, _)), true) => {
                    if projected.as_ref().is_none_or(|(s, _)| *s != start) {
                        projected = Some((start, fit.q.tr_mul(&DVector::from_column_slice(ys))));
                    }
                    let qty = &projected.as_ref()?.1;
                    fit.derivative_z((i - start) as f64 - m as f64)?.dot(qty) / dt
                }
                _ => {
                    let span = &t[start..start + w];
                    let scale = (span[w - 1] - span[0]) / (w - 1) as f64;
                    let u: Vec<f64> = span.iter().map(|&x| (x - t[i]) / scale).collect();
                    let wts = PolyFit::new(&u, order)?.derivative_weights(0.0)?;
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

    /// `n` samples on `[0, 1]` (uniform, or jittered) of a degree-`k` polynomial with
    /// roots spread over the interval, and its derivative.
    fn poly_samples(n: usize, k: usize, jitter: bool) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
        let roots: Vec<f64> = (0..k).map(|j| (j as f64 + 0.5) / k as f64).collect();
        let p = |x: f64| roots.iter().map(|r| x - r).product::<f64>();
        let dp = |x: f64| {
            (0..k).map(|i| roots.iter().enumerate().filter(|&(j, _)| j != i).map(|(_, r)| x - r).product::<f64>()).sum()
        };
        let dt = 1.0 / (n - 1) as f64;
        let t: Vec<f64> = (0..n).map(|i| i as f64 * dt + if jitter && i % 3 == 1 { 0.3 * dt } else { 0.0 }).collect();
        let y = t.iter().map(|&x| p(x)).collect();
        let dy = t.iter().map(|&x| dp(x)).collect();
        (t, y, dy)
    }

    #[test]
    fn exact_for_a_degree_8_polynomial_over_a_window_of_100_001() {
        // The largest window and order the config allows: the QR of the scaled
        // Vandermonde matrix keeps the weights accurate (normal equations in raw sample
        // offsets would have entries up to 5e4^16).
        let (window, order) = (100_001, 8);
        let (t, y, dy) = poly_samples(window + 200, order, false);
        let d = derivative(&t, &y, window, order).unwrap();
        let big = dy.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let worst = d.iter().zip(&dy).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max) / big;
        assert!(worst < 1e-12, "largest error {worst:e} of the largest derivative");
    }

    #[test]
    fn exact_for_high_orders_on_jittered_times() {
        for (window, order) in [(9, 8), (51, 8), (1001, 8), (201, 5)] {
            let (t, y, dy) = poly_samples(window + 100, order, true);
            let d = derivative(&t, &y, window, order).unwrap();
            let big = dy.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            let worst = d.iter().zip(&dy).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max) / big;
            assert!(worst < 1e-10, "window {window}, order {order}: largest error {worst:e} of the largest derivative");
        }
    }
}
