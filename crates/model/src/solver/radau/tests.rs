use nalgebra::{DMatrix, DVector};

use super::*;

/// Bisection of `g` on `[a, b]` (opposite signs at the ends) to machine precision.
fn bisect(g: impl Fn(f64) -> f64, mut a: f64, mut b: f64) -> f64 {
    let ga = g(a);
    for _ in 0..200 {
        let m = 0.5 * (a + b);
        if m <= a || m >= b {
            break;
        }
        if (g(m) > 0.0) == (ga > 0.0) {
            a = m;
        } else {
            b = m;
        }
    }
    0.5 * (a + b)
}

/// Nodes and weights of `n`-point Gauss–Legendre quadrature on `[−1, 1]`.
fn gauss_legendre(n: usize) -> (Vec<f64>, Vec<f64>) {
    let mut x = Vec::with_capacity(n);
    let mut w = Vec::with_capacity(n);
    for i in 0..n {
        // Newton from the Chebyshev-like first guess.
        let mut u = (std::f64::consts::PI * (i as f64 + 0.75) / (n as f64 + 0.5)).cos();
        for _ in 0..100 {
            let d = n as f64 * (u * legendre(n, u) - legendre(n - 1, u)) / (u * u - 1.0);
            let step = legendre(n, u) / d;
            u -= step;
            if step.abs() < 1e-16 {
                break;
            }
        }
        let d = n as f64 * (u * legendre(n, u) - legendre(n - 1, u)) / (u * u - 1.0);
        x.push(u);
        w.push(2.0 / ((1.0 - u * u) * d * d));
    }
    (x, w)
}

fn legendre(k: usize, u: f64) -> f64 {
    let (mut p0, mut p1) = (1.0, u);
    if k == 0 {
        return 1.0;
    }
    for j in 1..k {
        let p2 = ((2 * j + 1) as f64 * u * p1 - j as f64 * p0) / (j + 1) as f64;
        p0 = p1;
        p1 = p2;
    }
    p1
}

/// A dense solve for the tableau's small systems.
fn solve(rows: Vec<Vec<f64>>, rhs: Vec<f64>) -> Vec<f64> {
    let n = rhs.len();
    let m = DMatrix::from_fn(n, n, |i, j| rows[i][j]);
    m.lu().solve(&DVector::from_vec(rhs)).expect("regular").as_slice().to_vec()
}

/// The `S`-stage Radau IIA tableau (S odd, `1 ≤ S < MAX_COEFFS`): the code that
/// computed [`TABLEAU5`].
fn compute<const S: usize>() -> Tableau<S> {
    assert!(S % 2 == 1 && S < MAX_COEFFS, "Radau IIA tableau for odd S < {MAX_COEFFS}");
    // Nodes.
    let g = |x: f64| legendre(S, 2.0 * x - 1.0) - legendre(S - 1, 2.0 * x - 1.0);
    let mut c = Vec::with_capacity(S);
    let grid = 20_000;
    let mut prev = (1e-7, g(1e-7));
    for i in 1..=grid {
        let x = 1e-7 + (0.999 - 1e-7) * i as f64 / grid as f64;
        let gx = g(x);
        if (gx > 0.0) != (prev.1 > 0.0) {
            c.push(bisect(g, prev.0, x));
        }
        prev = (x, gx);
    }
    c.push(1.0);
    assert_eq!(c.len(), S, "Radau IIA nodes");
    // A from the Lagrange basis in product form, integrated exactly by S-point
    // Gauss–Legendre quadrature (no Vandermonde system, so no lost digits).
    let (gx, gw) = gauss_legendre(S);
    let lagrange = |j: usize, x: f64| (0..S).filter(|&m| m != j).map(|m| (x - c[m]) / (c[j] - c[m])).product::<f64>();
    let mut a = [[0.0; S]; S];
    for i in 0..S {
        for j in 0..S {
            let half = 0.5 * c[i];
            a[i][j] = half * gx.iter().zip(&gw).map(|(&u, &w)| w * lagrange(j, half * (u + 1.0))).sum::<f64>();
        }
    }
    // γ₀: the real eigenvalue of A.
    let char_poly = |l: f64| DMatrix::from_fn(S, S, |i, j| a[i][j] - if i == j { l } else { 0.0 }).determinant();
    let mut gamma0 = f64::NAN;
    let mut prev = (1e-4, char_poly(1e-4));
    for i in 1..=4000 {
        let l = 1e-4 + i as f64 * (1.0 / 4000.0);
        let v = char_poly(l);
        if (v > 0.0) != (prev.1 > 0.0) {
            gamma0 = bisect(char_poly, prev.0, l);
            break;
        }
        prev = (l, v);
    }
    assert!(gamma0.is_finite(), "real eigenvalue of A");
    // Embedded weights b̂ of order S with b̂₀ = γ₀: Σ b̂ᵢ cᵢᵏ = 1/(k+1) − γ₀·[k = 0].
    let vt: Vec<Vec<f64>> = (0..S).map(|k| (0..S).map(|i| ipow(c[i], k)).collect()).collect();
    let rhs = (0..S).map(|k| 1.0 / (k + 1) as f64 - if k == 0 { gamma0 } else { 0.0 }).collect();
    let bhat = solve(vt, rhs);
    let d: [f64; S] = std::array::from_fn(|i| bhat[i] - a[S - 1][i]);
    // e = dᵀA⁻¹: Aᵀe = d.
    let at: Vec<Vec<f64>> = (0..S).map(|i| (0..S).map(|j| a[j][i]).collect()).collect();
    let ev = solve(at, d.to_vec());
    let e = std::array::from_fn(|i| ev[i]);
    // Interpolant through θ = 0, c₁, …, c_S.
    let nodes: Vec<f64> = std::iter::once(0.0).chain(c.iter().copied()).collect();
    let v: Vec<Vec<f64>> = (0..=S).map(|m| (0..=S).map(|k| ipow(nodes[m], k)).collect()).collect();
    let mut basis = [[0.0; MAX_COEFFS]; MAX_COEFFS];
    for m in 0..=S {
        let col = solve(v.clone(), (0..=S).map(|r| if r == m { 1.0 } else { 0.0 }).collect());
        for k in 0..=S {
            basis[k][m] = col[k];
        }
    }
    Tableau { c: std::array::from_fn(|i| c[i]), a, gamma0, e, d, basis }
}

/// B(2S−1): Σ bᵢ cᵢ^(k−1) = 1/k; C(S): Σⱼ aᵢⱼ cⱼ^(k−1) = cᵢᵏ/k; and the interpolation
/// basis reproduces the nodes.
fn check_order_conditions<const S: usize>(t: &Tableau<S>, tol: f64) {
    for k in 1..=2 * S - 1 {
        let s: f64 = (0..S).map(|i| t.a[S - 1][i] * t.c[i].powi(k as i32 - 1)).sum();
        assert!((s - 1.0 / k as f64).abs() < tol, "S = {S}: B({k}) off by {}", s - 1.0 / k as f64);
    }
    for i in 0..S {
        for k in 1..=S {
            let s: f64 = (0..S).map(|j| t.a[i][j] * t.c[j].powi(k as i32 - 1)).sum();
            assert!((s - t.c[i].powi(k as i32) / k as f64).abs() < tol, "S = {S}: C({k}) at node {i}");
        }
    }
    let nodes: Vec<f64> = std::iter::once(0.0).chain(t.c.iter().copied()).collect();
    for (n, &th) in nodes.iter().enumerate() {
        for m in 0..=S {
            let p: f64 = (0..=S).map(|k| t.basis[k][m] * ipow(th, k)).sum();
            let want = if m == n { 1.0 } else { 0.0 };
            assert!((p - want).abs() < 1e3 * tol, "S = {S}: basis {m} at node {n}: {p}");
        }
    }
}

#[test]
fn tableaus_satisfy_their_order_conditions() {
    check_order_conditions(&TABLEAU5, 1e-14);
    let t3 = compute::<3>();
    check_order_conditions(&t3, 1e-14);
    check_order_conditions(&compute::<5>(), 1e-14);
    check_order_conditions(&compute::<7>(), 1e-14);
    // Hairer's RADAU5: 1/γ₀ = 3.637834252744496 for S = 3.
    assert!((1.0 / t3.gamma0 - 3.637_834_252_744_496).abs() < 1e-11);
}

#[test]
fn the_constant_tableau_is_the_computed_one() {
    let t = compute::<5>();
    let close = |what: &str, x: f64, y: f64, scale: f64| {
        assert!((x - y).abs() <= 1e-13 * scale.max(1.0), "{what}: constant {x} vs computed {y}");
    };
    for i in 0..5 {
        close("c", TABLEAU5.c[i], t.c[i], 1.0);
        close("e", TABLEAU5.e[i], t.e[i], 1.0);
        close("d", TABLEAU5.d[i], t.d[i], 1.0);
        for j in 0..5 {
            close("a", TABLEAU5.a[i][j], t.a[i][j], 1.0);
        }
    }
    close("gamma0", TABLEAU5.gamma0, t.gamma0, 1.0);
    // The basis solves a Vandermonde system with entries up to ~500: its rounding
    // is relative to the row's size.
    for k in 0..MAX_COEFFS {
        let row = TABLEAU5.basis[k].iter().fold(0.0f64, |m, v| m.max(v.abs()));
        for m in 0..MAX_COEFFS {
            close("basis", TABLEAU5.basis[k][m], t.basis[k][m], 10.0 * row);
        }
    }
}
