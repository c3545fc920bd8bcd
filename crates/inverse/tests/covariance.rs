//! The Gauss–Newton covariance: exact on a linear model, and a parameter the data cannot
//! pin gets no standard error while the others keep theirs.

use hillfit_inverse::fit::Covariance;

/// The columns of the Jacobian of `y = a + b·x + c·x²` at `x = 0, 0.1, …`.
fn quadratic(n: usize) -> Vec<Vec<f64>> {
    let x: Vec<f64> = (0..n).map(|i| i as f64 * 0.1).collect();
    vec![vec![1.0; n], x.clone(), x.iter().map(|v| v * v).collect()]
}

/// `(JᵀJ)⁻¹` of three columns by cofactors, for comparison.
fn inverse3(j: &[Vec<f64>]) -> [[f64; 3]; 3] {
    let g = |a: usize, b: usize| j[a].iter().zip(&j[b]).map(|(x, y)| x * y).sum::<f64>();
    let m: [[f64; 3]; 3] = std::array::from_fn(|a| std::array::from_fn(|b| g(a, b)));
    let c = |r: usize, s: usize| {
        let (r1, r2, s1, s2) = ((r + 1) % 3, (r + 2) % 3, (s + 1) % 3, (s + 2) % 3);
        m[r1][s1] * m[r2][s2] - m[r1][s2] * m[r2][s1]
    };
    let det = (0..3).map(|s| m[0][s] * c(0, s)).sum::<f64>();
    std::array::from_fn(|a| std::array::from_fn(|b| c(b, a) / det))
}

#[test]
fn linear_least_squares_covariance_is_exact() {
    let j = quadratic(21);
    let s2 = 0.04;
    let cov = Covariance::from_jacobian(&j, s2);
    let inv = inverse3(&j);
    assert!(cov.unpinned.is_empty() && cov.rcond > 1e-6, "{cov:?}");
    for i in 0..3 {
        let want = (s2 * inv[i][i]).sqrt();
        let se = cov.se[i].unwrap();
        assert!((se - want).abs() <= 1e-12 * want, "SE {i}: {se} vs {want}");
        for k in 0..3 {
            let want = inv[i][k] / (inv[i][i] * inv[k][k]).sqrt();
            assert!((cov.corr[i][k] - want).abs() <= 1e-12, "corr {i},{k}: {} vs {want}", cov.corr[i][k]);
        }
    }
    assert_eq!(cov.message(&["a", "b", "c"]), None);
}

#[test]
fn a_parameter_the_data_cannot_pin_gets_no_standard_error() {
    // Column 3 is column 1 again (two parameters with one effect), column 4 is zero
    // (a parameter with none); c keeps the SE it has without them.
    let mut j = quadratic(21);
    let (a, b, c) = (j[0].clone(), j[1].clone(), j[2].clone());
    j = vec![a.clone(), b.clone(), c.clone(), b.iter().map(|v| 3.0 * v).collect(), vec![0.0; 21]];
    let cov = Covariance::from_jacobian(&j, 1.0);
    assert_eq!(cov.unpinned, vec![1, 3, 4], "{cov:?}");
    assert_eq!(cov.rcond, 0.0);
    assert!(cov.se[1].is_none() && cov.se[3].is_none() && cov.se[4].is_none(), "{:?}", cov.se);
    assert!(cov.se[0].is_some_and(|v| v > 0.0) && cov.se[2].is_some_and(|v| v > 0.0), "{:?}", cov.se);
    let msg = cov.message(&["a", "b", "c", "b3", "zero"]).unwrap();
    assert!(msg.contains("b, b3, zero"), "{msg}");
    // A column that differs from another by a part in 1e9 is as unpinnable.
    let near: Vec<f64> = c.iter().enumerate().map(|(i, v)| v * (1.0 + 1e-9 * (i % 2) as f64)).collect();
    let cov = Covariance::from_jacobian(&[a, b, c, near], 1.0);
    assert_eq!(cov.unpinned, vec![2, 3], "{cov:?}");
    assert!(cov.se[0].is_some() && cov.se[1].is_some() && cov.se[2].is_none(), "{:?}", cov.se);
}

#[test]
fn a_noise_free_fit_has_zero_standard_errors() {
    let cov = Covariance::from_jacobian(&quadratic(11), 0.0);
    assert_eq!(cov.se, vec![Some(0.0); 3]);
    assert!(cov.corr.iter().flatten().all(|v| v.is_finite()));
}
