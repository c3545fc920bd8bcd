//! The Radau IIA tableau and the small dense linear algebra of its stage equations:
//! the iteration matrix `I − h·A·diag(J)` factored by LU with or without pivoting.

// The small dense linear algebra below reads as the matrix formulas it implements.
#![allow(clippy::needless_range_loop)]

use crate::solver::MAX_COEFFS;

/// The coefficients of the `S`-stage method and its error estimate.
#[derive(Clone, Debug)]
pub struct Tableau<const S: usize> {
    /// Nodes `cᵢ` (the zeros of `P_S(2x − 1) − P_{S−1}(2x − 1)`, `c_S = 1`).
    pub c: [f64; S],
    /// `aᵢⱼ = ∫₀^{cᵢ} ℓⱼ(τ) dτ` over the Lagrange basis on the nodes.
    pub a: [[f64; S]; S],
    /// `γ₀`, the real eigenvalue of `A`: the weight of `f(t₀, y₀)` in the embedded
    /// formula and the filter's factor.
    pub gamma0: f64,
    /// Stiff estimate `γ₀·h·f₀ + Σ eᵢ·Zᵢ` (`e = (b̂ − b)ᵀA⁻¹`).
    pub e: [f64; S],
    /// Quadrature estimate `h·(γ₀·f₀ + Σ dᵢ·Fᵢ)` (`d = b̂ − b`).
    pub d: [f64; S],
    /// Interpolant through `θ = 0, c₁, …, c_S`: `coefficient_k = Σₘ basis[k][m]·valueₘ`.
    pub basis: [[f64; MAX_COEFFS]; MAX_COEFFS],
}

/// The five-stage tableau (order 9). Computed once by the code in this module's tests
/// (`tests::compute`, which checks these against it) and printed with `{:?}`, the shortest
/// decimal that reads back to the same `f64`, so the constants are that computation's
/// values bit for bit. The interpolation basis carries that computation's rounding
/// (e.g. `basis[0][1]` ≈ −6e-14 where the exact value is 0).
pub static TABLEAU5: Tableau<5> = Tableau {
    c: [0.0571041961145177, 0.2768430136381238, 0.5835904323689167, 0.8602401356562195, 1.0],
    a: [
        [
            0.07299886431790334,
            -0.026735331107945588,
            0.018676929763984357,
            -0.012879106093306437,
            0.0050428392338820165,
        ],
        [0.15377523147918243, 0.14621486784749338, -0.036444568905128066, 0.021233063119304688, -0.007935579902728768],
        [0.14006304568480984, 0.2989671294912834, 0.16758507013524884, -0.03396910168661769, 0.01094428874419225],
        [0.1448943081095347, 0.2765000687601592, 0.32579792291042103, 0.1287567532549098, -0.015708917378805365],
        [0.14371356079122585, 0.281356015149462, 0.3118265229757413, 0.22310390108357084, 0.039999999999999855],
    ],
    gamma0: 0.15906584442746918,
    e: [-4.4189977167963645, 0.5792348522566612, -0.1992375609534625, 0.09416748369194097, -0.03181316888549165],
    d: [-0.2523433122495462, 0.1603571221029692, -0.11627313434096201, 0.08100664894556328, -0.031813168885493445],
    basis: [
        [1.0, -5.684341886080802e-14, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        [
            -25.00000000000054,
            27.780933944065453,
            -3.64147849804948,
            1.252547721169293,
            -0.5920031671846573,
            0.20000000000004903,
            0.0,
            0.0,
        ],
        [
            150.00000000000546,
            -208.0278573009094,
            77.8833760551217,
            -29.16741431783176,
            14.111895563614423,
            -4.80000000000046,
            0.0,
            0.0,
        ],
        [
            -350.00000000001666,
            524.1878839695166,
            -264.89491356823874,
            137.90290440414145,
            -72.39587480540413,
            25.20000000000143,
            0.0,
            0.0,
        ],
        [
            350.00000000001955,
            -543.8283560361617,
            317.67586907996747,
            -202.09087094361547,
            123.04335789979181,
            -44.8000000000017,
            0.0,
            0.0,
        ],
        [
            -126.00000000000782,
            199.88739542348907,
            -127.02285306880094,
            92.10283313613648,
            -64.16737549081745,
            25.20000000000068,
            0.0,
            0.0,
        ],
        [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    ],
};

/// The five-stage tableau (order 9).
pub fn tableau5() -> &'static Tableau<5> {
    &TABLEAU5
}

/// `xᵏ` by repeated multiplication: `powi` may round differently between builds, and
/// results must not depend on the optimisation level.
pub(super) fn ipow(x: f64, k: usize) -> f64 {
    (0..k).fold(1.0, |acc, _| acc * x)
}

/// LU factors of `M = I − h·A·diag(J)`, `J` the stiff Jacobian at each stage: `L` below
/// the diagonal (unit), `U` on and above it with reciprocal pivots on the diagonal, and
/// the row order. Elimination runs without row exchanges when every pivot is healthy
/// (the usual case: `M` is the identity plus a stable matrix), else with partial
/// pivoting; `None` if singular.
///
/// Hand-written rather than nalgebra's fixed-size LU because this is the solver's hot
/// loop, and there nalgebra is slower: `Matrix5::lu().try_inverse()` in place of
/// `inverse(&factor_m(..))` took 157.0 µs against 139.8 µs here for dogfish_1.25
/// (`cargo bench -p hillfit-model --bench simulate -- dogfish_1.25`, divan, medians of 7
/// alternating runs in one session), and its always-pivoting arithmetic moved the
/// outputs by up to 1.3e-12 relative.
#[inline(always)]
pub(super) fn factor_m<const S: usize>(
    tab: &Tableau<S>,
    h: f64,
    jac: &[f64; S],
) -> Option<([[f64; S]; S], [usize; S])> {
    let mut m = [[0.0; S]; S];
    for i in 0..S {
        for j in 0..S {
            m[i][j] = if i == j { 1.0 } else { 0.0 } - h * tab.a[i][j] * jac[j];
        }
    }
    let plain = eliminate(m, false);
    if plain.is_some() { plain } else { eliminate(m, true) }
}

#[inline(always)]
pub(super) fn eliminate<const S: usize>(mut m: [[f64; S]; S], pivoting: bool) -> Option<([[f64; S]; S], [usize; S])> {
    let mut perm: [usize; S] = std::array::from_fn(|i| i);
    for col in 0..S {
        if pivoting {
            let mut piv = col;
            for r in col + 1..S {
                if m[r][col].abs() > m[piv][col].abs() {
                    piv = r;
                }
            }
            m.swap(col, piv);
            perm.swap(col, piv);
        }
        let d = m[col][col];
        // Without exchanges, a pivot much smaller than its column calls for them.
        let healthy = d.is_finite() && d != 0.0 && (pivoting || (col + 1..S).all(|r| m[r][col].abs() <= 1e3 * d.abs()));
        if !healthy {
            return None;
        }
        let inv = 1.0 / d;
        m[col][col] = inv;
        for r in col + 1..S {
            let f = m[r][col] * inv;
            m[r][col] = f;
            for k in col + 1..S {
                m[r][k] -= f * m[col][k];
            }
        }
    }
    Some((m, perm))
}

/// `M⁻¹` from the factors of [`factor_m`]: each Newton iteration is then a
/// matrix–vector product, whose rows are independent (a triangular solve is a chain).
#[inline(always)]
pub(super) fn inverse<const S: usize>(lu: &([[f64; S]; S], [usize; S])) -> [[f64; S]; S] {
    let mut inv = [[0.0; S]; S];
    for j in 0..S {
        let mut e = [0.0; S];
        e[j] = 1.0;
        let col = lu_solve(lu, e);
        for i in 0..S {
            inv[i][j] = col[i];
        }
    }
    inv
}

/// Solve with the factors of [`factor_m`].
#[inline(always)]
pub(super) fn lu_solve<const S: usize>(lu: &([[f64; S]; S], [usize; S]), r: [f64; S]) -> [f64; S] {
    let (m, perm) = lu;
    let mut x: [f64; S] = std::array::from_fn(|i| r[perm[i]]);
    for i in 1..S {
        let mut v = x[i];
        for k in 0..i {
            v -= m[i][k] * x[k];
        }
        x[i] = v;
    }
    for i in (0..S).rev() {
        let mut v = x[i];
        for k in i + 1..S {
            v -= m[i][k] * x[k];
        }
        x[i] = v * m[i][i];
    }
    x
}
