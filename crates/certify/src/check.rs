//! Independent a-posteriori check of a returned solution (docs §7).
//!
//! The solver is never trusted: the decision matrices are symmetrised, every
//! `Φ_k` is rebuilt by direct matrix algebra ([`Decision::phi`], not the
//! assembly terms) and its eigenvalues are computed with nalgebra.

use nalgebra::{DMatrix, SymmetricEigen};
use serde::{Deserialize, Serialize};

use crate::functional::{Decision, Layout, Setup};

/// Extreme eigenvalues found by the check.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct CheckReport {
    /// `max_k λ_max(Φ_k)`.
    pub max_eig_phi: f64,
    /// `min_k λ_min(P_k)`.
    pub min_eig_p: f64,
    /// `min λ_min` over `Q1, Q2, S, [R X; Xᵀ R]` (or `R`), those present.
    pub min_eig_psd: f64,
    /// Largest spectral norm among the decision blocks (the scale).
    pub scale: f64,
    /// `max_k ‖C_k‖_S = max_k √λ_max(S⁻¹ C_kᵀ S C_k)`; `< 1` means the neutral
    /// difference operator is contractive (docs §4.4). `None` without `S`.
    pub c_norm_s: Option<f64>,
    /// Thresholds used.
    pub lmi_threshold: f64,
    pub pos_threshold: f64,
    pub passed: bool,
    /// First failed condition, if any.
    pub failure: Option<String>,
}

fn sym(m: &DMatrix<f64>) -> DMatrix<f64> {
    (m + m.transpose()) * 0.5
}

/// `(λ_min, λ_max)`; `(NaN, NaN)` if the matrix is not finite or the
/// iteration does not converge (then every comparison fails: not certified).
pub(crate) fn eig_range(m: &DMatrix<f64>) -> (f64, f64) {
    if !m.iter().all(|v| v.is_finite()) {
        return (f64::NAN, f64::NAN);
    }
    match SymmetricEigen::try_new(sym(m), f64::EPSILON, 100_000) {
        Some(e) => (e.eigenvalues.min(), e.eigenvalues.max()),
        None => (f64::NAN, f64::NAN),
    }
}

fn spectral_norm_sym(m: &DMatrix<f64>) -> f64 {
    let (lo, hi) = eig_range(m);
    lo.abs().max(hi.abs())
}

/// The first condition the check found violated (its text is [`CheckReport::failure`]).
#[derive(Clone, Debug, PartialEq)]
pub enum CheckFailure {
    /// A decision block is not finite, or every block is zero.
    Degenerate,
    /// `λ_max(block) > threshold` for a block that must be negative definite (`Φ_k`).
    NotNegative { block: String, eigenvalue: f64, threshold: f64 },
    /// `λ_min(block) < threshold` for a block that must be positive definite.
    NotPositive { block: String, eigenvalue: f64, threshold: f64 },
}

impl std::fmt::Display for CheckFailure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            CheckFailure::Degenerate => write!(f, "decision matrices are zero or not finite"),
            CheckFailure::NotNegative { block, eigenvalue, threshold } => {
                write!(f, "λ_max({block}) = {eigenvalue:.3e} > {threshold:.3e}")
            }
            CheckFailure::NotPositive { block, eigenvalue, threshold } => {
                write!(f, "λ_min({block}) = {eigenvalue:.3e} < {threshold:.3e}")
            }
        }
    }
}

/// Bound on `|λ(M) − λ̃(M)|` for the eigenvalues nalgebra computes of a symmetric `d × d`
/// floating-point matrix `M`: symmetric QR is backward stable, the computed eigenvalues
/// are exact for `M + E` with `‖E‖₂ ≤ c(d)·ε·‖M‖` (Golub & Van Loan §8.3; Weyl then
/// bounds the eigenvalue error by `‖E‖₂`). `c(d) = d² + 1` is deliberately generous (the
/// textbook constant is `O(d)`; `+1` covers the symmetrisation).
pub(crate) fn eig_rounding(m: &DMatrix<f64>) -> f64 {
    let d = m.nrows() as f64;
    (d * d + 1.0) * f64::EPSILON * m.norm()
}

/// Bound on `‖Φ_k − fl(Φ_k)‖₂`, the rounding of forming `Φ_k` ([`Decision::phi`]) from the
/// decision matrices and the data: every entry is a sum of products along at most
/// `m = 4·dim + 32` operations, so its error is at most `γ_m = mε/(1 − mε)` times the
/// same sum taken over absolute values (Higham, *Accuracy and Stability*, §3.5), whose
/// Frobenius norm is at most `s_F·coef`, `s_F` the largest Frobenius norm of a decision
/// block and `coef` the sum over the terms of [Φ] of the norms of their data factors
/// (`‖A‖, ‖B_k‖, ‖C_k‖, Σ_j|λ_kj|, ‖Γ_k‖²(1 + h²)` and 25 for the plain blocks, counted
/// generously). The same bound covers the rounding of `B_k, C_k` from the gains (relative
/// `ε` per entry, once more through the same terms).
fn phi_rounding(setup: &Setup, layout: &Layout, d: &Decision, lmi_mode: usize) -> f64 {
    let (k, _, markov) = &layout.modes[lmi_mode];
    let (b, c) = &setup.sys.modes[*k];
    let (a, b, c) = (setup.sys.a.norm(), b.norm(), c.norm());
    let gamma = a + b + c; // ≥ ‖[A B C Jᵀ]‖_F
    let rates: f64 = markov.iter().map(|&(_, l)| l.abs()).sum();
    let coef = 2.0 * (a + b + c) + rates + 25.0 + gamma * gamma * (1.0 + setup.h * setup.h);
    let s_f = d.mats.iter().map(|m| m.norm()).fold(0.0, f64::max);
    let ops = 4.0 * layout.xi.dim() as f64 + 32.0;
    let gamma_m = ops * f64::EPSILON / (1.0 - ops * f64::EPSILON);
    2.0 * gamma_m * s_f * coef
}

/// Checks `Φ_k ⪯ −lmi_tol·scale`, `P_k ⪰ pos_tol·scale`, the other PSD blocks
/// `⪰ pos_tol·scale` (scale = largest decision-block norm, at least that of Φ).
///
/// Whatever the tolerances (even 0), each threshold is at least the rounding error of
/// the computed eigenvalue ([`eig_rounding`]) and, for `Φ_k`, of forming `Φ_k`
/// ([`phi_rounding`]): a passed check then proves `λ_max(Φ_k) < 0` and `λ_min(P_k) > 0`
/// for the exact matrices, not only for their floating-point images.
pub fn check(setup: &Setup, layout: &Layout, d: &Decision, lmi_tol: f64, pos_tol: f64) -> CheckReport {
    check_detailed(setup, layout, d, lmi_tol, pos_tol).0
}

/// [`check`] with the first failed condition as a value (for [`crate::proof`]).
pub fn check_detailed(
    setup: &Setup,
    layout: &Layout,
    d: &Decision,
    lmi_tol: f64,
    pos_tol: f64,
) -> (CheckReport, Option<CheckFailure>) {
    let mut scale: f64 = 0.0;
    for i in 0..layout.blocks.len() {
        let m = &d.mats[i];
        let nrm = if Some(i) == layout.x { m.norm() } else { spectral_norm_sym(m) };
        scale = scale.max(nrm);
    }
    let mut failure = None;
    let finite = d.mats.iter().all(|m| m.iter().all(|v| v.is_finite()));
    if !finite || scale == 0.0 {
        failure = Some(CheckFailure::Degenerate);
    }
    let phis: Vec<DMatrix<f64>> = (0..layout.modes.len()).map(|k| d.phi(setup, layout, k)).collect();
    let phi_scale = phis.iter().map(spectral_norm_sym).fold(scale, f64::max);
    // One threshold for every mode (the report has one): the largest rounding bound.
    let rounding = phis
        .iter()
        .enumerate()
        .map(|(k, phi)| phi_rounding(setup, layout, d, k) + eig_rounding(phi))
        .fold(0.0, f64::max);
    let lmi_threshold = -(lmi_tol * phi_scale).max(rounding);
    let pos_rounding = layout.p.iter().map(|&p| eig_rounding(&d.mats[p])).fold(0.0, f64::max);
    let pos_rounding = d.psd_blocks(layout).iter().map(|(_, m)| eig_rounding(m)).fold(pos_rounding, f64::max);
    let pos_threshold = (pos_tol * scale).max(pos_rounding);
    let mut max_eig_phi = f64::NEG_INFINITY;
    for (k, phi) in phis.iter().enumerate() {
        let (_, hi) = eig_range(phi);
        max_eig_phi = max_eig_phi.max(hi);
        if !(hi <= lmi_threshold) && failure.is_none() {
            failure = Some(CheckFailure::NotNegative {
                block: format!("Phi{}", layout.modes[k].0 + 1),
                eigenvalue: hi,
                threshold: lmi_threshold,
            });
        }
    }
    let mut min_eig_p = f64::INFINITY;
    for &p in &layout.p {
        let (lo, _) = eig_range(&d.mats[p]);
        min_eig_p = min_eig_p.min(lo);
        if !(lo >= pos_threshold) && failure.is_none() {
            failure = Some(CheckFailure::NotPositive {
                block: layout.blocks[p].name.clone(),
                eigenvalue: lo,
                threshold: pos_threshold,
            });
        }
    }
    let n = setup.sys.dim();
    let psd = d.psd_blocks(layout);
    let mut min_eig_psd = f64::INFINITY;
    for (name, m) in &psd {
        let (lo, _) = eig_range(m);
        min_eig_psd = min_eig_psd.min(lo);
        if !(lo >= pos_threshold) && failure.is_none() {
            failure = Some(CheckFailure::NotPositive { block: name.clone(), eigenvalue: lo, threshold: pos_threshold });
        }
    }
    let c_norm_s = layout.s.and_then(|s| {
        let s = sym(&d.mats[s]);
        let chol = s.clone().cholesky()?;
        let mut worst: f64 = 0.0;
        let jv = crate::functional::vel_sel(n);
        for (_, c) in &setup.sys.modes {
            // Velocity block C_vv = J C Jᵀ; λ_max(S⁻¹ C_vvᵀ S C_vv) = ‖L⁻¹ C_vvᵀ S C_vv L⁻ᵀ‖, S = L Lᵀ.
            let c = &jv * c * jv.transpose();
            let l = chol.l();
            let linv = l.clone().try_inverse()?;
            let m = &linv * c.transpose() * &s * &c * linv.transpose();
            worst = worst.max(eig_range(&m).1.max(0.0).sqrt());
        }
        Some(worst)
    });
    let report = CheckReport {
        max_eig_phi,
        min_eig_p,
        min_eig_psd,
        scale,
        c_norm_s,
        lmi_threshold,
        pos_threshold,
        passed: failure.is_none(),
        failure: failure.as_ref().map(ToString::to_string),
    };
    (report, failure)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::problem::sets;
    use crate::Options;

    #[test]
    fn zero_tolerances_still_demand_a_margin_above_rounding() {
        // With lmi_tol = pos_tol = 0 the thresholds used to be exactly 0, so a Φ_k whose
        // computed λ_max is −10⁻¹⁷ (rounding noise) passed. Now they are at least the
        // rounding bounds: strictly negative / positive, and far below the solver's
        // margins (so the floor costs no certificate at these sizes).
        let p = sets::paper_problem(sets::tdma());
        let o = Options::default();
        let (c, solution) = crate::certify_solution(&p, &o).unwrap();
        assert!(c.is_certified(), "{:?}", c.verdict);
        let crate::Solution { layout, decision: dec, .. } = solution.unwrap();
        let sys = crate::variant_system(&p, &o).unwrap();
        let setup = Setup::new(&p, &sys, &o);
        let report = check(&setup, &layout, &dec, 0.0, 0.0);
        let phi = dec.phi(&setup, &layout, 0);
        assert!(report.lmi_threshold <= -eig_rounding(&phi), "{report:?}");
        assert!(report.lmi_threshold < 0.0 && report.pos_threshold > 0.0, "{report:?}");
        assert!(report.lmi_threshold > -1e-10 && report.pos_threshold < 1e-12, "{report:?}");
        assert!(report.passed, "{report:?}");
        eprintln!("rounding floors: Φ {:e}, P and PSD {:e}", report.lmi_threshold, report.pos_threshold);
    }
}
