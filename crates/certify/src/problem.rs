//! Plain inputs of the certificate and their validation (docs/certification.md §2).
//!
//! Nothing here knows the formation library: a problem is a list of topology
//! modes (follower Laplacian `L1k`, leader pinning `L2k`), the Markov generator
//! `Λ`, the PD+acceleration gains of eq. (27) and the delay bounds.

use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};

use crate::CertifyError;

/// Matrices in JSON as a list of rows (`[[1, 0], [0, 1]]`).
pub mod rows {
    use nalgebra::DMatrix;
    use serde::{de::Error, Deserialize, Deserializer, Serialize, Serializer};

    pub fn serialize<S: Serializer>(m: &DMatrix<f64>, s: S) -> Result<S::Ok, S::Error> {
        let v: Vec<Vec<f64>> = m.row_iter().map(|r| r.iter().copied().collect()).collect();
        v.serialize(s)
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<DMatrix<f64>, D::Error> {
        let v: Vec<Vec<f64>> = Vec::deserialize(d)?;
        let nr = v.len();
        let nc = v.first().map_or(0, |r| r.len());
        if v.iter().any(|r| r.len() != nc) {
            return Err(D::Error::custom("matrix rows have different lengths"));
        }
        Ok(DMatrix::from_fn(nr, nc, |i, j| v[i][j]))
    }
}

/// One communication topology `G_k` of the switching set.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TopologyMode {
    /// Follower Laplacian `L1k` (N×N): `l1[i][i] = Σ_j a_ij`, `l1[i][j] = −a_ij`,
    /// where `a_ij > 0` means follower `i` receives from follower `j`.
    #[serde(with = "rows")]
    pub l1: DMatrix<f64>,
    /// Leader pinning `L2k = diag(c_i0)` (N×N): `c_i0 > 0` means follower `i`
    /// receives from the leader.
    #[serde(with = "rows")]
    pub l2: DMatrix<f64>,
}

/// Gains of the control law eq. (27): position `α`, velocity `β`, acceleration `γ`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Gains {
    pub alpha: f64,
    pub beta: f64,
    pub gamma: f64,
}

impl Gains {
    /// The gains of the paper's simulation (§4).
    pub const PAPER: Gains = Gains { alpha: 0.0273, beta: 0.8375, gamma: 0.0848 };
}

/// What is known about the delay derivative `τ̇(t)`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DelayRate {
    /// `τ̇(t) ≤ r` with `0 ≤ r < 1` (the paper's assumption).
    Bounded(f64),
    /// No bound on `τ̇` (e.g. a sampled channel: sawtooth delay of slope 1).
    /// Uses a derivative-independent functional; see docs §5 for why the
    /// neutral term `γ L1 Ė(t−τ)` can then not be certified.
    Unbounded,
}

/// The largest formation the full (dense, mode-dependent) LMI is attempted for
/// (measured: 4 followers 0.13 s, 8 followers 5–71 s, 16 over 13 minutes and 2.9 GB).
/// Larger formations use the cascade certificate (docs §14).
pub const MAX_FULL_FOLLOWERS: usize = 12;

/// The largest formation certified at all: the cascade's composite check is a dense
/// eigenvalue problem of `5N` rows per mode (N = 256: 1280 rows).
pub const MAX_FOLLOWERS: usize = 256;

/// The certification problem (eq. (28) with the Markov chain of Lemma 1).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CertifyProblem {
    pub modes: Vec<TopologyMode>,
    /// Markov generator `Λ` (n×n, off-diagonal `λ_kj ≥ 0`, rows sum to 0), in 1/s.
    #[serde(with = "rows")]
    pub rates: DMatrix<f64>,
    pub gains: Gains,
    /// Delay upper bound `h_d` in s: `0 ≤ τ(t) ≤ h_d`.
    pub h_d: f64,
    pub r: DelayRate,
}

/// Which Lyapunov–Krasovskii condition to test (docs §4).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Variant {
    /// Mode-dependent `P_k` with the generator term `Σ_j λ_kj P_j` (Markov jump).
    #[default]
    Markov,
    /// One common `P` for all modes: stability under arbitrary switching.
    Common,
    /// Fixed topology: the union graph of all modes, held forever.
    FixedUnion,
    /// Fixed topology: mode `k` (0-based) held forever.
    FixedMode(usize),
}

/// Which bound of the integral term `−h ∫_{t−h}^t ẋᵀRẋ` (docs §4.3).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LmiForm {
    /// Jensen on `[t−τ, t]` only (eq. (ΦJ)): `ξ` without `x(t−h)`, no `Q2`, no `X`.
    /// LMI dimension `2n + n/2` instead of `3n + n/2`; more conservative.
    #[default]
    Jensen,
    /// Jensen on both sub-intervals + reciprocally convex lemma (eq. (Φ)): `Q2`, `X`,
    /// `[R X; Xᵀ R] ⪰ 0`.
    ReciprocallyConvex,
}

/// Tolerances of the solve and of the independent check.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Options {
    pub variant: Variant,
    /// Number of decoupled output channels the error system is lifted to
    /// (`⊗ I_channels`); 1 is exact (docs §3), larger values only for tests.
    pub channels: usize,
    /// The check requires `λ_max(Φ_k) ≤ −lmi_tol · scale`.
    pub lmi_tol: f64,
    /// The check requires `λ_min(P_k) ≥ pos_tol · scale` and the other
    /// positive-semidefinite blocks `≥ pos_tol · scale`.
    pub pos_tol: f64,
    /// Model variant of the channel: the acceleration term `γ L1 Ė` is played
    /// out with a constant delay (`Ė(t − h_n)`, e.g. a 0.85 s buffer) while
    /// positions and velocities keep `τ(t)` (docs §5.1). Default `false`
    /// (eq. (28) as printed).
    pub neutral_constant_delay: bool,
    /// Clarabel iteration limit.
    pub max_iter: u32,
    /// Clarabel's gap and feasibility tolerances (`tol_gap_abs`, `tol_gap_rel`, `tol_feas`).
    pub tol: f64,
    /// Clarabel's KKT solver.
    pub kkt: KktSolver,
    /// Threads for the KKT factorisation (0 = Clarabel's choice). Sweeps that
    /// run one solve per core set 1.
    pub solver_threads: u32,
    /// Clarabel's chordal decomposition of the PSD cones (pays off on the
    /// sparse Markov LMIs, docs §11).
    pub chordal: bool,
    /// Print Clarabel's iteration log.
    pub verbose: bool,
    /// Print every point a sweep evaluates to stderr (`lmi-tool --trace`); not part of
    /// a problem's identity, so not serialised.
    #[serde(default, skip_serializing)]
    pub trace: bool,
    /// Bound of the integral term: Jensen (smaller LMI, default) or reciprocally
    /// convex (docs §4.3).
    pub form: LmiForm,
    /// Use the symmetries of the mode set: tie the unknowns and keep one `Φ_k` per
    /// orbit of modes (docs §6.1; exact, Markov variant only).
    pub symmetry: bool,
    /// How the LMIs are built: the full LMI, the cascade of its diagonal blocks, or the
    /// choice by size (docs §14).
    #[serde(default)]
    pub method: Method,
    /// Clarabel without equilibration and iterative refinement (≈ 30 % less time per
    /// solve on the paper set, docs §11); a solve that does not end `Solved` is retried
    /// with Clarabel's defaults. The verdict never depends on it (independent check).
    pub lean_solver: bool,
}

/// Which formulation of the certificate (docs §14).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Method {
    /// The full LMI up to [`AUTO_FULL_FOLLOWERS`] followers (the paper's exact structure,
    /// unchanged figures), the cascade above.
    #[default]
    Auto,
    /// One LMI over all followers with dense decision matrices (docs §4).
    Full,
    /// One small LMI per strongly connected block of the union graph, assembled into a
    /// certificate of the whole formation and checked as one (docs §14).
    Cascade,
}

/// Up to this many followers [`Method::Auto`] uses the full LMI.
pub const AUTO_FULL_FOLLOWERS: usize = 4;

/// Linear solver for Clarabel's KKT systems.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum KktSolver {
    /// faer's supernodal LDLᵀ (dense kernels; ~4× faster than qdldl here).
    #[default]
    Faer,
    /// Clarabel's default qdldl.
    Qdldl,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            variant: Variant::Markov,
            channels: 1,
            lmi_tol: 1e-7,
            pos_tol: 1e-9,
            neutral_constant_delay: false,
            max_iter: 200,
            tol: 1e-8,
            kkt: KktSolver::Faer,
            // One: the KKT systems are small (≈ 600 rows), faer's threads cost more than
            // they give (lmi-tool certify 0.071 / 0.088 s vs 0.084 / 0.108 s per process
            // with Clarabel's choice, 10 runs each, docs §11).
            solver_threads: 1,
            chordal: true,
            verbose: false,
            trace: false,
            form: LmiForm::default(),
            symmetry: true,
            method: Method::Auto,
            lean_solver: true,
        }
    }
}

/// Graph union: entrywise maximum of adjacency weights of all modes.
pub fn union_mode(modes: &[TopologyMode]) -> TopologyMode {
    let n = modes[0].l1.nrows();
    let mut adj = DMatrix::<f64>::zeros(n, n);
    let mut pin = DMatrix::<f64>::zeros(n, n);
    for m in modes {
        for i in 0..n {
            pin[(i, i)] = pin[(i, i)].max(m.l2[(i, i)]);
            for j in 0..n {
                if i != j {
                    adj[(i, j)] = adj[(i, j)].max(-m.l1[(i, j)]);
                }
            }
        }
    }
    laplacian_from_adjacency(&adj, &pin)
}

/// `L1 = D − A` and `L2 = diag(c)` from a follower adjacency (`adj[(i,j)] = a_ij`,
/// receiver `i`, sender `j`) and a diagonal pinning matrix.
pub fn laplacian_from_adjacency(adj: &DMatrix<f64>, pin: &DMatrix<f64>) -> TopologyMode {
    let n = adj.nrows();
    let deg: Vec<f64> = (0..n).map(|i| (0..n).filter(|&j| j != i).map(|j| adj[(i, j)]).sum()).collect();
    let l1 = DMatrix::from_fn(n, n, |i, j| {
        if i == j {
            deg[i]
        } else if adj[(i, j)] != 0.0 {
            -adj[(i, j)]
        } else {
            0.0
        }
    });
    let l2 = DMatrix::from_diagonal(&pin.diagonal());
    TopologyMode { l1, l2 }
}

/// Mode from an edge list `(sender, receiver)` over nodes `0..=n_followers`,
/// node 0 the leader, weight 1 (the convention of the issue).
pub fn mode_from_edges(n_followers: usize, edges: &[(usize, usize)]) -> TopologyMode {
    let mut adj = DMatrix::<f64>::zeros(n_followers, n_followers);
    let mut pin = DMatrix::<f64>::zeros(n_followers, n_followers);
    for &(s, r) in edges {
        assert!(r >= 1 && r <= n_followers && s <= n_followers && s != r, "bad edge {s}->{r}");
        if s == 0 {
            pin[(r - 1, r - 1)] = 1.0;
        } else {
            adj[(r - 1, s - 1)] = 1.0;
        }
    }
    laplacian_from_adjacency(&adj, &pin)
}

/// Uniform generator: rate `q` between any two of `n` modes (diagonal `−(n−1)q`); the
/// one of `formation::graph`, which holds the graph maths of both crates.
pub use formation::graph::uniform_rates;

/// The issue's default sets (leader 0, followers 1..4).
pub mod sets {
    use super::*;
    /// Set A ("TDMA"): G1={0→1}, G2={1→2}, G3={0→4}, G4={4→3}. No single mode
    /// has a spanning tree; the union {0→1,1→2,0→4,4→3} does.
    pub fn tdma() -> Vec<TopologyMode> {
        [&[(0, 1)][..], &[(1, 2)], &[(0, 4)], &[(4, 3)]].iter().map(|e| mode_from_edges(4, e)).collect()
    }
    /// Set B: G1={0→1,1→2}, G2={2→3,3→4}, G3={0→4,4→3}, G4={3→2,2→1}.
    pub fn pairs() -> Vec<TopologyMode> {
        [&[(0, 1), (1, 2)][..], &[(2, 3), (3, 4)], &[(0, 4), (4, 3)], &[(3, 2), (2, 1)]]
            .iter()
            .map(|e| mode_from_edges(4, e))
            .collect()
    }
    /// The paper's setting on a given set: Λ with 0.5 /s between modes,
    /// paper gains, `h_d = 0.8`, `τ̇ ≤ 0.8`.
    pub fn paper_problem(modes: Vec<TopologyMode>) -> CertifyProblem {
        let n = modes.len();
        CertifyProblem {
            modes,
            rates: uniform_rates(n, 0.5),
            gains: Gains::PAPER,
            h_d: 0.8,
            r: DelayRate::Bounded(0.8),
        }
    }
}

fn finite_matrix(m: &DMatrix<f64>) -> bool {
    m.iter().all(|v| v.is_finite())
}

/// `true` iff every follower is reachable from the leader in the given mode
/// (the directed graph has a spanning tree rooted at the leader):
/// [`formation::graph::has_spanning_tree`] over the mode's links.
pub fn has_spanning_tree(mode: &TopologyMode) -> bool {
    use formation::graph::{has_spanning_tree, links_of_laplacians};
    has_spanning_tree(mode.l1.nrows(), links_of_laplacians(&mode.l1, &mode.l2))
}

impl CertifyProblem {
    /// Number of followers `N`.
    pub fn followers(&self) -> usize {
        self.modes.first().map_or(0, |m| m.l1.nrows())
    }

    /// Checks every input once; each failure is one line naming the fix.
    /// Checks the problem before anything is allocated for the SDP.
    pub fn validate(&self) -> Result<(), CertifyError> {
        if self.modes.is_empty() {
            return Err(CertifyError::NoModes);
        }
        let n = self.followers();
        if n == 0 {
            return Err(CertifyError::Dimension { what: "mode 0 l1".into(), expected: 1, got: 0 });
        }
        if n > MAX_FOLLOWERS {
            return Err(CertifyError::TooLarge { followers: n, max: MAX_FOLLOWERS });
        }
        for (k, m) in self.modes.iter().enumerate() {
            validate_mode(k, m, n)?;
        }
        let nm = self.modes.len();
        if self.rates.nrows() != nm || self.rates.ncols() != nm {
            return Err(CertifyError::Dimension {
                what: "rates Λ".into(),
                expected: nm,
                got: if self.rates.nrows() != nm { self.rates.nrows() } else { self.rates.ncols() },
            });
        }
        use formation::graph::{check_rates, RatesError};
        check_rates(&self.rates).map_err(|e| match e {
            RatesError::NotFinite { .. } => CertifyError::NotFinite("rates Λ".into()),
            RatesError::Negative { from, to, value } => CertifyError::NegativeRate { from, to, value },
            RatesError::RowSum { row, sum } => CertifyError::RatesRowSum { row, sum },
            // Checked above against the modes.
            RatesError::NotSquare { rows, .. } => {
                CertifyError::Dimension { what: "rates Λ".into(), expected: nm, got: rows }
            }
        })?;
        let g = self.gains;
        for (name, v) in [("alpha", g.alpha), ("beta", g.beta), ("gamma", g.gamma)] {
            if !v.is_finite() || v < 0.0 {
                return Err(CertifyError::BadGain { name, value: v });
            }
        }
        if !(self.h_d.is_finite() && self.h_d > 0.0) {
            return Err(CertifyError::BadDelayBound(self.h_d));
        }
        if let DelayRate::Bounded(r) = self.r {
            if !(r.is_finite() && (0.0..1.0).contains(&r)) {
                return Err(CertifyError::BadDelayRate(r));
            }
        }
        if !has_spanning_tree(&union_mode(&self.modes)) {
            return Err(CertifyError::NoSpanningTree);
        }
        Ok(())
    }
}

/// Mode k over n followers: n × n, finite, L₁ a Laplacian (off-diagonal ≤ 0, rows
/// summing to 0), L₂ diagonal and ≥ 0.
fn validate_mode(k: usize, m: &TopologyMode, n: usize) -> Result<(), CertifyError> {
    for (name, mat) in [("l1", &m.l1), ("l2", &m.l2)] {
        if mat.nrows() != n || mat.ncols() != n {
            return Err(CertifyError::Dimension {
                what: format!("mode {k} {name}"),
                expected: n,
                got: if mat.nrows() != n { mat.nrows() } else { mat.ncols() },
            });
        }
        if !finite_matrix(mat) {
            return Err(CertifyError::NotFinite(format!("mode {k} {name}")));
        }
    }
    let scale = m.l1.amax().max(1.0);
    for i in 0..n {
        for j in 0..n {
            if i != j && m.l1[(i, j)] > 0.0 {
                return Err(CertifyError::NotLaplacian { mode: k, row: i, why: "positive off-diagonal" });
            }
            if i != j && m.l2[(i, j)] != 0.0 {
                return Err(CertifyError::PinningNotDiagonal { mode: k });
            }
        }
        if m.l1.row(i).sum().abs() > 1e-9 * scale {
            return Err(CertifyError::NotLaplacian { mode: k, row: i, why: "row does not sum to 0" });
        }
        if m.l2[(i, i)] < 0.0 {
            return Err(CertifyError::NegativePinning { mode: k, follower: i });
        }
    }
    Ok(())
}

#[cfg(test)]
mod size_tests {
    use super::*;

    #[test]
    fn formations_beyond_the_size_limit_are_refused_before_any_allocation() {
        // A chain 0 → 1 → … → N in one mode.
        let chain = |n: usize| {
            let edges: Vec<(usize, usize)> = (0..n).map(|i| (i, i + 1)).collect();
            sets::paper_problem(vec![mode_from_edges(n, &edges)])
        };
        assert!(chain(MAX_FOLLOWERS).validate().is_ok());
        let e = chain(MAX_FOLLOWERS + 1).validate().unwrap_err();
        assert_eq!(e, CertifyError::TooLarge { followers: MAX_FOLLOWERS + 1, max: MAX_FOLLOWERS });
        assert!(e.to_string().contains("--allow-uncertified"), "{e}");
        assert!(matches!(chain(1024).validate(), Err(CertifyError::TooLarge { followers: 1024, .. })));
    }
}

#[cfg(test)]
mod graph_tests {
    use super::*;

    #[test]
    fn spanning_tree_of_the_issue_sets_by_hand() {
        // Set A: no mode alone reaches all four followers ({0→1} reaches 1 only), the
        // union {0→1, 1→2, 0→4, 4→3} reaches all.
        let tdma = sets::tdma();
        assert!(tdma.iter().all(|m| !has_spanning_tree(m)));
        assert!(has_spanning_tree(&union_mode(&tdma)));
        // Set B's G4 = {3→2, 2→1} never hears the leader; the union does.
        let pairs = sets::pairs();
        assert!(!has_spanning_tree(&pairs[3]));
        assert!(has_spanning_tree(&union_mode(&pairs)));
        // A cycle 1 ⇄ 2 hears the leader only once pinned.
        assert!(!has_spanning_tree(&mode_from_edges(2, &[(1, 2), (2, 1)])));
        assert!(has_spanning_tree(&mode_from_edges(2, &[(1, 2), (2, 1), (0, 2)])));
    }

    #[test]
    fn the_rates_checks_keep_their_certify_errors() {
        let mut p = sets::paper_problem(sets::tdma());
        assert!(p.validate().is_ok());
        // Row 2 of the uniform Λ (−1.5, 0.5, 0.5, 0.5) with −1.0 on the diagonal sums to 0.5.
        p.rates[(2, 2)] = -1.0;
        assert_eq!(p.validate(), Err(CertifyError::RatesRowSum { row: 2, sum: 0.5 }));
        p.rates = uniform_rates(4, 0.5);
        p.rates[(0, 1)] = -0.5;
        p.rates[(0, 0)] = -0.5;
        assert_eq!(p.validate(), Err(CertifyError::NegativeRate { from: 0, to: 1, value: -0.5 }));
        p.rates[(3, 3)] = f64::NAN;
        assert!(matches!(p.validate(), Err(CertifyError::NegativeRate { .. })), "row 0 first, row by row");
        p.rates = uniform_rates(4, 0.5);
        p.rates[(3, 3)] = f64::INFINITY;
        assert_eq!(p.validate(), Err(CertifyError::NotFinite("rates Λ".into())));
    }
}
