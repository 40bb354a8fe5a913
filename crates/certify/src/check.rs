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
fn eig_range(m: &DMatrix<f64>) -> (f64, f64) {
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

/// Checks `Φ_k ⪯ −lmi_tol·scale`, `P_k ⪰ pos_tol·scale`, the other PSD blocks
/// `⪰ pos_tol·scale` (scale = largest decision-block norm, at least that of Φ).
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
    let lmi_threshold = -lmi_tol * phi_scale;
    let pos_threshold = pos_tol * scale;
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
