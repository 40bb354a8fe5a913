//! The certificate of the predictor law (docs/predictor-law.md §3): exact, no LMI.
//!
//! In error coordinates the predictor law is the same law with the leader at rest,
//! plus a forcing by the change of the leader's acceleration during the age (§2). A
//! follower's command depends on its **own present** state and on its neighbours'
//! **delayed samples** only. If the union graph of the followers has no cycle, order
//! them senders first: the closed loop is block lower triangular, each diagonal block
//! one follower's own sampled loop
//!
//! ```text
//! z(n+1) = F(d) z(n),   z = (e, ė),   F(d) = [1 − ½T²αd   T − ½T²βd]
//!                                              [  −Tαd        1 − Tβd ]
//! ```
//!
//! (ZOH double integrator under −d(α e + β ė), d the follower's in-degree in the mode in
//! force, leader pinning included), and every delayed term couples a follower to
//! earlier ones only. A stable cascade of stable blocks driven by bounded-delay linear
//! functionals of earlier blocks is stable, whatever the delay (§3): so the verdict is
//! (1) the union of the followers' graph is acyclic and has a spanning tree, and
//! (2) every own loop is stable — for a fixed topology `ρ(F(d_i)) < 1`; under the
//! topology switching, sampled on the grid as a discrete Markov chain with
//! `P = exp(Λ T)`, mean-square stability of the jump linear system
//! `z(n+1) = F(d_{i,σ(n)}) z(n)`, whose exact test is the spectral radius of the
//! second-moment operator `𝒜 = (Pᵀ ⊗ I₄) diag(F_k ⊗ F_k)` below 1 (Costa, Fragoso &
//! Marques, *Discrete-Time Markov Jump Linear Systems*, Springer 2005, Thm 3.9).
//! Both conditions are necessary and sufficient for their own model, and neither
//! depends on the delay bound (which must only be finite: every channel's is).

use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};

use crate::cascade::decompose;
use crate::problem::{has_spanning_tree, union_mode, TopologyMode};

/// Radii at or above `1 − RADIUS_MARGIN` are not certified: the computed spectral radius
/// carries rounding error (Gelfand's formula on at most 4K×4K matrices, K ≤ a few dozen
/// modes; the 2×2 own loop in closed form), far below this margin.
pub const RADIUS_MARGIN: f64 = 1e-9;

/// The own sampled loop `F(d)` of a follower with in-degree `d` (module docs).
pub fn own_loop(alpha: f64, beta: f64, d: f64, period: f64) -> DMatrix<f64> {
    let t = period;
    DMatrix::from_row_slice(
        2,
        2,
        &[1.0 - 0.5 * t * t * alpha * d, t - 0.5 * t * t * beta * d, -t * alpha * d, 1.0 - t * beta * d],
    )
}

/// Spectral radius of a real 2×2 matrix in closed form (roots of λ² − tr λ + det).
pub fn radius_2x2(m: &DMatrix<f64>) -> f64 {
    let tr = m[(0, 0)] + m[(1, 1)];
    let det = m[(0, 0)] * m[(1, 1)] - m[(0, 1)] * m[(1, 0)];
    let disc = tr * tr - 4.0 * det;
    if disc >= 0.0 {
        let s = disc.sqrt();
        ((tr + s) / 2.0).abs().max(((tr - s) / 2.0).abs())
    } else {
        det.max(0.0).sqrt()
    }
}

/// The Markov chain of the topology sampled on the control grid: `P = exp(Λ T)`.
pub fn sampled_chain(rates: &DMatrix<f64>, period: f64) -> DMatrix<f64> {
    (rates * period).exp()
}

/// Spectral radius of the second-moment operator of `z(n+1) = F_{σ(n)} z(n)`, σ a
/// discrete Markov chain with transition matrix `p` (`p[(k, j)]` = P(σ(n+1) = j | σ(n) = k)):
/// `Q_j(n+1) = Σ_k p_kj F_k Q_k(n) F_kᵀ`, in `vec` form block (j, k) = p_kj (F_k ⊗ F_k).
/// Mean-square stable iff below 1.
pub fn second_moment_radius(f: &[DMatrix<f64>], p: &DMatrix<f64>) -> f64 {
    let k = f.len();
    let s = f[0].nrows() * f[0].nrows();
    let mut a = DMatrix::<f64>::zeros(k * s, k * s);
    for (kk, fk) in f.iter().enumerate() {
        let kron = fk.kronecker(fk);
        for j in 0..k {
            a.view_mut((j * s, kk * s), (s, s)).copy_from(&(&kron * p[(kk, j)]));
        }
    }
    crate::spectral_radius(&a)
}

/// Which part of a run a verdict is for (`certify::scenario` phases, §14 of
/// docs/certification.md): the Markov switching, or the union graph held.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PredictorPhase {
    Switching,
    Union,
}

/// Why the predictor law is not certified.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, thiserror::Error)]
#[serde(rename_all = "snake_case", tag = "reason")]
pub enum PredictorRefusal {
    #[error("the gains must be finite with α, β > 0 (got α = {alpha}, β = {beta})")]
    BadGains { alpha: f64, beta: f64 },
    #[error("the control period must be finite and > 0 (got {period} s)")]
    BadPeriod { period: f64 },
    #[error("the Markov generator must be {modes}×{modes} with rates ≥ 0 off the diagonal and rows summing to 0")]
    BadRates { modes: usize },
    #[error("followers {followers:?} hear each other in a cycle: the predictor certificate covers acyclic graphs only (a cycle keeps delayed terms inside a block)")]
    Cyclic { followers: Vec<usize> },
    #[error("the union graph has no spanning tree from the leader: some follower never hears it, even indirectly")]
    NoSpanningTree,
    #[error("follower {follower}'s own sampled loop is not stable in the {phase:?} phase: spectral radius {radius:.12} ≥ 1 − {RADIUS_MARGIN:e}")]
    OwnLoop { follower: usize, phase: PredictorPhase, radius: f64 },
    #[error("{why}")]
    Channel { why: String },
}

/// A certified verdict's evidence: the worst own-loop radius (for the switching phase,
/// of the second-moment operator, i.e. a squared rate) and whose it is.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct PredictorCertificate {
    pub phase: PredictorPhase,
    /// 1-based follower.
    pub follower: usize,
    pub radius: f64,
}

/// In-degree `d_i` (leader pinning included) of every follower in `mode`.
pub fn in_degrees(mode: &TopologyMode) -> Vec<f64> {
    (0..mode.l1.nrows()).map(|i| mode.l1[(i, i)] + mode.l2[(i, i)]).collect()
}

/// The verdict for one phase: `Switching` with every mode of `modes` and the generator
/// `rates`, `Union` with the union of `modes` held.
pub fn certify_predictor(
    modes: &[TopologyMode],
    rates: &DMatrix<f64>,
    alpha: f64,
    beta: f64,
    period: f64,
    phase: PredictorPhase,
) -> Result<PredictorCertificate, PredictorRefusal> {
    if !(alpha.is_finite() && beta.is_finite() && alpha > 0.0 && beta > 0.0) {
        return Err(PredictorRefusal::BadGains { alpha, beta });
    }
    if !(period.is_finite() && period > 0.0) {
        return Err(PredictorRefusal::BadPeriod { period });
    }
    let k = modes.len();
    if phase == PredictorPhase::Switching {
        let ok_shape = rates.nrows() == k && rates.ncols() == k;
        let ok_rates = ok_shape
            && (0..k).all(|i| {
                let row: f64 = (0..k).map(|j| rates[(i, j)]).sum();
                row.abs() <= 1e-9 * (1.0 + rates[(i, i)].abs())
                    && (0..k).all(|j| i == j || (rates[(i, j)].is_finite() && rates[(i, j)] >= 0.0))
            });
        if !ok_rates {
            return Err(PredictorRefusal::BadRates { modes: k });
        }
    }
    let union = union_mode(modes);
    let dec = decompose(modes);
    if let Some(b) = dec.blocks.iter().find(|b| b.len() > 1) {
        return Err(PredictorRefusal::Cyclic { followers: b.iter().map(|i| i + 1).collect() });
    }
    if !has_spanning_tree(&union) {
        return Err(PredictorRefusal::NoSpanningTree);
    }
    let n = union.l1.nrows();
    let mut worst = PredictorCertificate { phase, follower: 1, radius: 0.0 };
    for i in 0..n {
        let radius = match phase {
            PredictorPhase::Union => radius_2x2(&own_loop(alpha, beta, in_degrees(&union)[i], period)),
            PredictorPhase::Switching => {
                let f: Vec<_> = modes.iter().map(|m| own_loop(alpha, beta, in_degrees(m)[i], period)).collect();
                second_moment_radius(&f, &sampled_chain(rates, period))
            }
        };
        if !(radius < 1.0 - RADIUS_MARGIN) {
            return Err(PredictorRefusal::OwnLoop { follower: i + 1, phase, radius });
        }
        if radius >= worst.radius {
            worst = PredictorCertificate { phase, follower: i + 1, radius };
        }
    }
    Ok(worst)
}
