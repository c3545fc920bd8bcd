//! The criteria on small symmetric information matrices, and greedy selection with
//! exchange.

use nalgebra::DMatrix;
use rayon::prelude::*;

use super::error::{Criterion, DesignError, bad};

// ---------------------------------------------------------------------------------------
// Linear algebra on small symmetric matrices.

pub(crate) fn to_dmatrix(a: &[Vec<f64>]) -> DMatrix<f64> {
    let n = a.len();
    DMatrix::from_fn(n, n, |i, j| a[i][j])
}

pub(crate) fn from_dmatrix(m: &DMatrix<f64>) -> Vec<Vec<f64>> {
    (0..m.nrows()).map(|i| (0..m.ncols()).map(|j| m[(i, j)]).collect()).collect()
}

/// Inverse of a symmetric positive definite matrix by Cholesky; `None` if it is not
/// (numerically) positive definite.
pub fn inverse(a: &[Vec<f64>]) -> Option<Vec<Vec<f64>>> {
    let m = to_dmatrix(a);
    let inv = m.cholesky()?.inverse();
    inv.iter().all(|v| v.is_finite()).then(|| from_dmatrix(&inv))
}

/// A design's figure of merit: higher rank first, then the higher `value`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Score {
    pub rank: usize,
    /// D: `log det(I + ε𝟙)`; A: `−tr (I + ε𝟙)⁻¹`, with `ε = 1e-9·tr(I)/p`.
    pub value: f64,
}

impl Score {
    /// Whether `self` beats `other` by more than `margin` (relative) in value.
    fn beats(&self, other: &Score, margin: f64) -> bool {
        self.rank > other.rank
            || (self.rank == other.rank && self.value > other.value + margin * (1.0 + other.value.abs()))
    }
}

/// Rank of a symmetric positive semidefinite matrix (eigenvalues above 1e-10 of the
/// largest).
pub fn rank(m: &DMatrix<f64>) -> usize {
    let eig = m.clone().symmetric_eigenvalues();
    let max = eig.iter().fold(0.0f64, |a, &b| a.max(b));
    if !(max > 0.0 && max.is_finite()) {
        return 0;
    }
    eig.iter().filter(|&&e| e > 1e-10 * max).count()
}

/// The score of information matrix `m` under `crit`.
pub fn score(m: &DMatrix<f64>, crit: Criterion) -> Score {
    let p = m.nrows();
    let tr = m.trace();
    if !(tr > 0.0 && tr.is_finite()) {
        return Score { rank: 0, value: f64::NEG_INFINITY };
    }
    let reg = m + DMatrix::identity(p, p) * (1e-9 * tr / p as f64);
    let value = match reg.cholesky() {
        Some(c) => match crit {
            Criterion::D => 2.0 * c.l().diagonal().iter().map(|d| d.ln()).sum::<f64>(),
            Criterion::A => -c.inverse().trace(),
        },
        None => f64::NEG_INFINITY,
    };
    Score { rank: rank(m), value }
}

/// The result of [`select`].
#[derive(Clone, Debug, PartialEq)]
pub struct Selection {
    /// The chosen candidates in order of choice (an exchanged-in trial takes the place of
    /// the one it replaced).
    pub chosen: Vec<usize>,
    /// The greedy choice before exchange.
    pub greedy: Vec<usize>,
    /// Exchanges made.
    pub swaps: usize,
    pub score: Score,
}

pub(crate) fn sum_of(infos: &[DMatrix<f64>], set: &[usize], p: usize) -> DMatrix<f64> {
    set.iter().fold(DMatrix::zeros(p, p), |acc, &i| acc + &infos[i])
}

/// Choose `n` of the candidates' information matrices `infos`: greedy without
/// replacement, then best-improvement exchange while the score rises. Deterministic:
/// ties go to the earlier candidate (and, in exchange, to the earlier position).
pub fn select(infos: &[DMatrix<f64>], n: usize, crit: Criterion) -> Result<Selection, DesignError> {
    if n == 0 || n > infos.len() {
        return Err(bad(format!("n_trials = {n}: must be in 1..={} (the number of candidates)", infos.len())));
    }
    let p = infos[0].nrows();
    let mut chosen: Vec<usize> = Vec::with_capacity(n);
    let mut taken = vec![false; infos.len()];
    let mut current = DMatrix::zeros(p, p);
    for _ in 0..n {
        let scores: Vec<Score> = infos
            .par_iter()
            .enumerate()
            .map(
                |(i, m)| {
                    if taken[i] { Score { rank: 0, value: f64::NEG_INFINITY } } else { score(&(&current + m), crit) }
                },
            )
            .collect();
        let mut best: Option<(usize, Score)> = None;
        for (i, s) in scores.iter().enumerate() {
            if taken[i] {
                continue;
            }
            if best.is_none_or(|(_, b)| s.beats(&b, 0.0)) {
                best = Some((i, *s));
            }
        }
        let Some((i, _)) = best else { break };
        taken[i] = true;
        chosen.push(i);
        current += &infos[i];
    }
    let greedy = chosen.clone();
    let mut now = score(&current, crit);
    let mut swaps = 0;
    // Best-improvement exchange; each swap raises the score strictly, so this ends.
    while swaps < 10_000 {
        let trials: Vec<Option<(usize, usize, Score)>> = (0..chosen.len())
            .into_par_iter()
            .map(|pos| {
                let without = &current - &infos[chosen[pos]];
                let mut best: Option<(usize, usize, Score)> = None;
                for (c, m) in infos.iter().enumerate() {
                    if taken[c] {
                        continue;
                    }
                    let s = score(&(&without + m), crit);
                    if best.is_none_or(|(_, _, b)| s.beats(&b, 0.0)) {
                        best = Some((pos, c, s));
                    }
                }
                best
            })
            .collect();
        let mut best: Option<(usize, usize, Score)> = None;
        for t in trials.into_iter().flatten() {
            if best.is_none_or(|(_, _, b)| t.2.beats(&b, 0.0)) {
                best = Some(t);
            }
        }
        match best {
            Some((pos, c, s)) if s.beats(&now, 1e-10) => {
                taken[chosen[pos]] = false;
                taken[c] = true;
                chosen[pos] = c;
                current = sum_of(infos, &chosen, p);
                now = score(&current, crit);
                swaps += 1;
            }
            _ => break,
        }
    }
    Ok(Selection { chosen, greedy, swaps, score: now })
}
