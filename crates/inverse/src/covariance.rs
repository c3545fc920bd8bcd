//! The Gauss–Newton covariance of a least-squares fit, from the Jacobian's columns.

use nalgebra::DMatrix;

/// Below this reciprocal condition number (1-norm) of the column-scaled information
/// matrix `D⁻¹JᵀJD⁻¹` (`D` the column norms of `J`) the Cholesky inverse is not trusted
/// and the eigen-decomposition decides which parameters the data pin; also the
/// eigenvalue, relative to the largest, below which a direction counts as unpinned
/// (a singular value of the scaled `J` below 1e-6 of the largest: the forward model's
/// own noise, at its tolerance of about 1e-6, hides it).
pub const SINGULAR_RCOND: f64 = 1e-12;

/// A parameter whose direction lies more than this fraction (squared) in the unpinned
/// directions gets no standard error.
const UNPINNED_WEIGHT: f64 = 1e-6;

/// The Gauss–Newton covariance `s²·(JᵀJ)⁻¹` of a least-squares fit.
#[derive(Clone, Debug, PartialEq)]
pub struct Covariance {
    /// Standard errors; `None` for a parameter the data cannot pin (its direction lies
    /// in the null space of `JᵀJ`, or its column of `J` is zero).
    pub se: Vec<Option<f64>>,
    /// Correlation matrix; rows and columns of unpinned parameters are NaN.
    pub corr: Vec<Vec<f64>>,
    /// Indices of the parameters the data cannot pin.
    pub unpinned: Vec<usize>,
    /// Reciprocal condition number (1-norm) of the column-scaled information matrix; 0
    /// when it is singular.
    pub rcond: f64,
}

impl Covariance {
    /// From the Jacobian's columns (`jac[i]`: the residuals' derivatives with respect
    /// to parameter `i`) and the residual variance `s2`. The information matrix is
    /// scaled to a unit diagonal and inverted by Cholesky; when that fails or is
    /// ill-conditioned (`rcond < SINGULAR_RCOND`), by its eigen-decomposition, as a
    /// pseudo-inverse over the directions the data pin.
    pub fn from_jacobian(jac: &[Vec<f64>], s2: f64) -> Self {
        let k = jac.len();
        let rows = jac.first().map_or(0, Vec::len);
        let j = DMatrix::from_fn(rows, k, |r, c| jac[c][r]);
        let norms: Vec<f64> = (0..k).map(|c| j.column(c).norm()).collect();
        let usable = |c: usize| norms[c] > 0.0 && norms[c].is_finite();
        // The columns the data can say anything about, scaled to unit norm.
        let kept: Vec<usize> = (0..k).filter(|&c| usable(c)).collect();
        let js = DMatrix::from_fn(rows, kept.len(), |r, c| j[(r, kept[c])] / norms[kept[c]]);
        let info = js.tr_mul(&js);
        let (inv_s, rcond, null) = scaled_inverse(&info);
        let mut unpinned: Vec<usize> = (0..k).filter(|&c| !usable(c)).collect();
        unpinned.extend(null.iter().map(|&c| kept[c]));
        unpinned.sort_unstable();
        // (JᵀJ)⁻¹ over the pinned parameters.
        let mut inv = vec![vec![f64::NAN; k]; k];
        for (a, &ca) in kept.iter().enumerate() {
            for (b, &cb) in kept.iter().enumerate() {
                if !null.contains(&a) && !null.contains(&b) {
                    inv[ca][cb] = inv_s[(a, b)] / (norms[ca] * norms[cb]);
                }
            }
        }
        let se = (0..k).map(|i| (inv[i][i] > 0.0).then(|| (s2 * inv[i][i]).sqrt())).collect();
        let corr = (0..k).map(|a| (0..k).map(|b| inv[a][b] / (inv[a][a] * inv[b][b]).sqrt()).collect()).collect();
        Self { se, corr, unpinned, rcond: if null.is_empty() { rcond } else { 0.0 } }
    }

    /// A sentence naming the parameters the data cannot pin, if any (`names[i]` is
    /// parameter `i`'s name).
    pub fn message(&self, names: &[&str]) -> Option<String> {
        if self.unpinned.is_empty() {
            return None;
        }
        let list: Vec<&str> = self.unpinned.iter().map(|&i| names.get(i).copied().unwrap_or("?")).collect();
        Some(format!(
            "the data cannot pin {} (the information matrix JᵀJ is singular in {}): no standard error",
            list.join(", "),
            if list.len() == 1 { "its direction" } else { "their directions" }
        ))
    }
}

/// Inverse of a unit-diagonal information matrix, its reciprocal condition number and
/// the indices of the parameters in its (near-)null space. Cholesky first; when that
/// fails or the result is ill-conditioned, the pseudo-inverse from the symmetric
/// eigen-decomposition over the eigenvalues above `SINGULAR_RCOND` of the largest.
fn scaled_inverse(info: &DMatrix<f64>) -> (DMatrix<f64>, f64, Vec<usize>) {
    let k = info.nrows();
    let norm1 = |m: &DMatrix<f64>| (0..m.ncols()).map(|c| m.column(c).lp_norm(1)).fold(0.0, f64::max);
    if k == 0 {
        return (DMatrix::zeros(0, 0), 1.0, vec![]);
    }
    if let Some(ch) = info.clone().cholesky() {
        let inv = ch.inverse();
        let rcond = 1.0 / (norm1(info) * norm1(&inv));
        if rcond >= SINGULAR_RCOND && inv.iter().all(|v| v.is_finite()) {
            return (inv, rcond, vec![]);
        }
    }
    let eig = info.clone().symmetric_eigen();
    let top = eig.eigenvalues.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let mut inv = DMatrix::zeros(k, k);
    let mut null_weight = vec![0.0; k];
    for (n, &l) in eig.eigenvalues.iter().enumerate() {
        let v = eig.eigenvectors.column(n);
        if l > SINGULAR_RCOND * top {
            inv += v * v.transpose() / l;
        } else {
            for i in 0..k {
                null_weight[i] += v[i] * v[i];
            }
        }
    }
    let null = (0..k).filter(|&i| null_weight[i] > UNPINNED_WEIGHT || null_weight[i].is_nan()).collect();
    (inv, 0.0, null)
}
