//! Exact delay margin of eq. (28) for a fixed topology and a *constant* delay
//! (docs §8): the soundness reference for the LMI.
//!
//! Characteristic equation `det(sI − A − (B + sC) e^{−sτ}) = 0`. On `s = jω`,
//! with `A = [0 I; 0 0]`, `B = [0 0; −αH −βH]`, `C = [0 0; 0 −γL1]`,
//! `H = L1 + L2`, the Schur complement of the upper-left block gives
//! ```text
//! det(jωI − A − (B + jωC)z) = (jω)^{2N} det(I − z M(ω)),
//! M(ω) = (αH + jωβH − ω²γL1) / ω²,   z = e^{−jωτ}.
//! ```
//! So `jω` is a root for delay `τ` iff `M(ω)` has an eigenvalue `μ = e^{jωτ}`:
//! `|μ| = 1` and `τ = arg(μ)/ω (mod 2π/ω)`. The margin is the smallest such `τ`
//! over all crossing frequencies, provided the system is stable at `τ = 0`
//! and the difference operator is stable (`ρ(γL1) < 1`). `s = 0` is never a
//! root when `H` is nonsingular (spanning tree).  This needs no commutation
//! of `L1` and `L2`: `M(ω)` is the full matrix.
//!
//! Any `N`: with the followers ordered by the strongly connected blocks of the graph
//! ([`crate::cascade::decompose`]), `H`, `L1` and so the characteristic matrix are block
//! lower triangular, its determinant is the product of the blocks' and the roots are the
//! union of theirs. So the margin is the smallest of the blocks' margins (equal blocks
//! computed once), and stability at `τ = 0` holds iff it holds for every block. This is
//! also what makes it *accurate* for large `N`: a chain's `M(ω)` is bidiagonal with one
//! eigenvalue repeated `N` times (a Jordan block), whose computed eigenvalues scatter by
//! `ε^(1/N)` (0.5 % at `N = 8`), while each block of a chain is a scalar.

use nalgebra::{Complex, DMatrix};
use serde::{Deserialize, Serialize};

use crate::problem::{Gains, TopologyMode};
use crate::system::{a_matrix, bc_matrices};

/// Result of the frequency sweep.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct DelayMargin {
    /// Smallest destabilising constant delay, s (`0` if unstable at `τ = 0`,
    /// `∞` if no crossing exists).
    pub tau: f64,
    /// Crossing frequency, rad/s (`NaN` when none).
    pub omega: f64,
    pub stable_at_zero: bool,
}

/// Eigenvalues via the complex Schur form (T upper triangular); `None` if the
/// QR iteration does not converge.
fn eigs_complex(m: DMatrix<Complex<f64>>) -> Option<Vec<Complex<f64>>> {
    let (_, t) = nalgebra::Schur::try_new(m, f64::EPSILON, 100_000)?.unpack();
    Some(t.diagonal().iter().copied().collect())
}

/// Eigenvalues of `M(ω)`, nudging `ω` by a relative 1e-12 if the iteration stalls.
fn eigs_m(mode: &TopologyMode, g: Gains, w: f64) -> Vec<Complex<f64>> {
    let mut w = w;
    for _ in 0..8 {
        if let Some(e) = eigs_complex(m_omega(mode, g, w)) {
            return e;
        }
        w *= 1.0 + 1e-12;
    }
    // Give up on this frequency: report every eigenvalue outside the circle is
    // wrong, so report NaN moduli (counted as inside).
    vec![Complex::new(f64::NAN, f64::NAN); mode.l1.nrows()]
}

/// `M(ω)` of the module doc.
pub fn m_omega(mode: &TopologyMode, g: Gains, w: f64) -> DMatrix<Complex<f64>> {
    let h = &mode.l1 + &mode.l2;
    let n = h.nrows();
    DMatrix::from_fn(n, n, |i, j| {
        Complex::new((g.alpha * h[(i, j)] - w * w * g.gamma * mode.l1[(i, j)]) / (w * w), g.beta * h[(i, j)] / w)
    })
}

fn n_outside(mode: &TopologyMode, g: Gains, w: f64) -> usize {
    eigs_m(mode, g, w).iter().filter(|z| z.norm() > 1.0).count()
}

/// `τ = 0`: `(I − C)Ė = (A + B)E` must be Hurwitz (block by block, module docs).
pub fn stable_at_zero(mode: &TopologyMode, g: Gains) -> bool {
    blocks(mode).iter().all(|b| stable_at_zero_dense(b, g))
}

/// The diagonal blocks of `mode` (module docs), each distinct block once.
fn blocks(mode: &TopologyMode) -> Vec<TopologyMode> {
    let d = crate::cascade::decompose(std::slice::from_ref(mode));
    let mut out: Vec<TopologyMode> = Vec::new();
    for members in &d.blocks {
        let b = crate::cascade::restrict(mode, members);
        if !out.contains(&b) {
            out.push(b);
        }
    }
    out
}

fn stable_at_zero_dense(mode: &TopologyMode, g: Gains) -> bool {
    let n = mode.l1.nrows();
    let a = a_matrix(n, 1);
    let (b, c) = bc_matrices(mode, g, 1);
    let i = DMatrix::<f64>::identity(2 * n, 2 * n);
    match (i - c).try_inverse() {
        Some(inv) => {
            let m = (inv * (a + b)).map(|v| Complex::new(v, 0.0));
            eigs_complex(m).is_some_and(|e| e.iter().all(|z| z.re < 0.0))
        }
        None => false,
    }
}

/// Exact constant-delay margin: the smallest of the diagonal blocks' (module docs),
/// each by a log-spaced frequency sweep with `grid` points and bisection of every
/// change in the number of eigenvalues of `M(ω)` outside the unit circle. Two
/// crossings inside one grid cell that cancel in the count would be missed;
/// `grid = 4000` over 10 decades resolves the default topologies (docs §8).
pub fn delay_margin(mode: &TopologyMode, g: Gains, grid: usize) -> DelayMargin {
    let mut best = DelayMargin { tau: f64::INFINITY, omega: f64::NAN, stable_at_zero: true };
    for b in blocks(mode) {
        let m = dense_delay_margin(&b, g, grid);
        if !m.stable_at_zero {
            return m;
        }
        if m.tau < best.tau {
            best = m;
        }
    }
    best
}

/// The frequency sweep of [`delay_margin`] on the whole of `mode`, without the block
/// decomposition (for a block, and as the reference in the tests).
pub fn dense_delay_margin(mode: &TopologyMode, g: Gains, grid: usize) -> DelayMargin {
    let l1_rad = crate::spectral_radius(&(&mode.l1 * g.gamma));
    if !stable_at_zero_dense(mode, g) || l1_rad >= 1.0 {
        return DelayMargin { tau: 0.0, omega: f64::NAN, stable_at_zero: false };
    }
    let h = &mode.l1 + &mode.l2;
    let hn = h.norm().max(1e-12);
    let ln = (g.gamma * mode.l1.norm()).min(0.999);
    // Above w_hi, ‖M(ω)‖_F < 1 (no eigenvalue on the circle), below w_lo all are outside.
    let slack = (1.0 - ln) / 2.0;
    let w_hi = (2.0 * g.beta * hn / slack).max((2.0 * g.alpha * hn / slack).sqrt()).max(1.0) * 2.0;
    let mut w_lo = 1e-6 * w_hi;
    // Start where every eigenvalue of M(ω) is outside the unit circle (|M| ~ αH/ω²).
    for _ in 0..10 {
        if n_outside(mode, g, w_lo) == mode.l1.nrows() {
            break;
        }
        w_lo *= 1e-3;
    }
    let lw: Vec<f64> = (0..grid).map(|i| w_lo.ln() + (w_hi / w_lo).ln() * i as f64 / (grid - 1) as f64).collect();
    let counts: Vec<usize> = lw.iter().map(|&l| n_outside(mode, g, l.exp())).collect();
    let mut best = DelayMargin { tau: f64::INFINITY, omega: f64::NAN, stable_at_zero: true };
    for k in 1..grid {
        if counts[k] == counts[k - 1] {
            continue;
        }
        let (mut a, mut b) = (lw[k - 1], lw[k]);
        let ca = counts[k - 1];
        for _ in 0..60 {
            let mid = 0.5 * (a + b);
            if n_outside(mode, g, mid.exp()) == ca {
                a = mid;
            } else {
                b = mid;
            }
        }
        let w = (0.5 * (a + b)).exp();
        let ev = eigs_m(mode, g, w);
        let mu = ev.iter().min_by(|x, y| (x.norm() - 1.0).abs().total_cmp(&(y.norm() - 1.0).abs())).copied().unwrap();
        let mut phase = mu.arg();
        if phase < 0.0 {
            phase += 2.0 * std::f64::consts::PI;
        }
        let tau = phase / w;
        if tau < best.tau {
            best = DelayMargin { tau, omega: w, stable_at_zero: true };
        }
    }
    best
}

/// Closed form for one follower pinned with weight `c` (no neutral term):
/// `ω⁴ = c²(α² + β²ω²)`, `τ* = atan2(βω, α)/ω`.
pub fn scalar_margin(c: f64, g: Gains) -> f64 {
    let b2 = c * c * g.beta * g.beta;
    let w2 = 0.5 * (b2 + (b2 * b2 + 4.0 * c * c * g.alpha * g.alpha).sqrt());
    let w = w2.sqrt();
    (g.beta * w).atan2(g.alpha) / w
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::problem::mode_from_edges;

    #[test]
    fn scalar_case_matches_closed_form() {
        let md = mode_from_edges(1, &[(0, 1)]);
        for g in
            [Gains::PAPER, Gains { alpha: 1.0, beta: 1.0, gamma: 0.0 }, Gains { alpha: 0.2, beta: 2.0, gamma: 0.0 }]
        {
            let m = delay_margin(&md, g, 2000);
            let want = scalar_margin(1.0, g);
            assert!((m.tau - want).abs() < 1e-6 * want.max(1.0), "{g:?}: {} vs {want}", m.tau);
        }
    }

    #[test]
    fn blocks_give_the_dense_margin_and_stay_accurate_on_long_chains() {
        // A graph with a 2-cycle (one non-scalar block) and a tail: the block minimum
        // equals the sweep over the whole matrix.
        let md = mode_from_edges(4, &[(0, 1), (1, 2), (2, 1), (2, 3), (0, 4)]);
        let g = Gains { alpha: 0.3, beta: 0.9, gamma: 0.2 };
        let (a, b) = (delay_margin(&md, g, 4000), dense_delay_margin(&md, g, 4000));
        assert!((a.tau - b.tau).abs() < 1e-6 * a.tau, "{a:?} vs {b:?}");
        // A chain of 8 pinned at its head: every block is one follower, either pinned
        // (closed form) or hearing its predecessor (scalar with the neutral term). The
        // margin is the smaller of the two kinds, whatever N is.
        let chain = |n: usize| {
            let e: Vec<(usize, usize)> = (0..n).map(|i| (i, i + 1)).collect();
            mode_from_edges(n, &e)
        };
        let g = Gains::PAPER;
        let two = delay_margin(&chain(2), g, 4000).tau;
        for n in [8, 64] {
            let m = delay_margin(&chain(n), g, 4000).tau;
            assert!((m - two).abs() < 1e-9 * two, "N = {n}: {m} vs {two}");
        }
        assert!(delay_margin(&chain(2), g, 4000).tau <= scalar_margin(1.0, g) + 1e-9);
    }

    #[test]
    fn unstable_without_leader_path() {
        // α = 0: s = 0 is a root; the τ = 0 system is not Hurwitz.
        let md = mode_from_edges(1, &[(0, 1)]);
        assert!(!stable_at_zero(&md, Gains { alpha: 0.0, beta: 1.0, gamma: 0.0 }));
    }
}
