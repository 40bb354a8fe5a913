//! LMI certificate for leader-follower AUV formations under time-varying delay
//! and Markov-switching topology (project issue 3; docs/certification.md).
//!
//! Invariants: this crate knows nothing of ROS or of the clock; the certificate
//! itself takes plain matrices ([`CertifyProblem`]) and returns a [`Certificate`].
//! Only [`scenario`] knows `crates/formation` (scenario file → problem). "Certified" is only ever reported when Clarabel returned
//! `Solved`, the margin is positive **and** the independent eigenvalue check of
//! [`check`] passed.
//!
//! Map (follows the maths):
//! - [`problem`]: inputs and validation; [`system`]: eq. (28);
//! - [`paper`]: eq. (29) as printed and why it cannot hold;
//! - [`functional`]: the corrected Lyapunov–Krasovskii functional and LMIs;
//! - [`packing`], [`sdp`]: Clarabel's PSD-triangle packing, assembly, solve;
//! - [`check`]: independent eigenvalue re-check;
//! - [`cascade`]: the scalable certificate: one small LMI per strongly connected block
//!   of the union graph, assembled and checked as one (docs §14);
//! - [`margin`]: exact constant-delay margin (frequency sweep), the soundness reference;
//! - [`sweep`]: max-delay and gain-range searches, (α, β) region map;
//! - [`scenario`]: a scenario file of `crates/formation` → [`CertifyProblem`].
#![allow(confusable_idents, mixed_script_confusables)]
// `!(x <= bound)` is deliberate: it is true for NaN, so NaN never certifies.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod cascade;
pub mod check;
pub mod design;
pub mod functional;
pub mod legendre;
pub mod margin;
pub mod packing;
pub mod paper;
pub mod predictor;
pub mod problem;
pub mod proof;
pub mod sampled;
pub mod scenario;
pub mod sdp;
pub mod sweep;
pub mod system;
pub mod verdict;

use std::time::Instant;

use serde::{Deserialize, Serialize};

pub use check::CheckReport;
pub use problem::LmiForm;
pub use problem::{CertifyProblem, DelayRate, Gains, KktSolver, Method, Options, TopologyMode, Variant};
pub use sdp::SolverStatus;
pub use verdict::{ChannelGap, Reason, Refusal, RunVerdict};

use functional::{Decision, Layout, Setup};
use system::ErrorSystem;

/// Invalid input or solver set-up failure. Each message names the fix.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum CertifyError {
    #[error("no topology modes given: pass at least one mode (l1, l2)")]
    NoModes,
    #[error("{followers} followers are beyond the certificate's size limit of {max} (the cascade's composite check is a dense eigenvalue problem of 5N rows per mode): certify a formation of at most {max} followers, or run larger ones with --allow-uncertified")]
    TooLarge { followers: usize, max: usize },
    #[error("the full LMI is limited to {max} followers ({followers} given; 8 followers take a minute, 16 over 13 minutes and 2.9 GB): use the cascade certificate (--method cascade or auto, docs §14)")]
    FullTooLarge { followers: usize, max: usize },
    #[error("followers {members} form one strongly connected block of {size} in the union graph (a cycle of links through them); the cascade certifies each block with a full LMI, limited to {max} followers: break the cycle (e.g. a tree or chain topology) or use fewer followers")]
    BlockTooLarge { size: usize, max: usize, members: String },
    #[error("the cascade certificate works on one output channel (options.channels = 1, exact by docs §1.1): use --method full for a lifted system")]
    CascadeChannels,
    #[error("{what} has size {got}, expected {expected}: make every matrix match the number of followers / modes")]
    Dimension { what: String, expected: usize, got: usize },
    #[error("{0} contains NaN or infinity: pass finite numbers")]
    NotFinite(String),
    #[error("mode {mode} l1 row {row}: {why}; l1 must be the follower Laplacian (l1[i][i] = Σ_j a_ij, l1[i][j] = −a_ij ≤ 0)")]
    NotLaplacian { mode: usize, row: usize, why: &'static str },
    #[error("mode {mode} l2 is not diagonal: l2 must be diag(c_i0), the leader pinning gains")]
    PinningNotDiagonal { mode: usize },
    #[error("mode {mode} l2[{follower}][{follower}] < 0: leader pinning weights c_i0 must be ≥ 0")]
    NegativePinning { mode: usize, follower: usize },
    #[error("rates Λ[{from}][{to}] = {value} < 0: off-diagonal transition rates must be ≥ 0")]
    NegativeRate { from: usize, to: usize, value: f64 },
    #[error(
        "rates Λ row {row} sums to {sum}, not 0: set the diagonal to minus the sum of the row's off-diagonal rates"
    )]
    RatesRowSum { row: usize, sum: f64 },
    #[error(
        "gain {name} = {value} is NaN, infinite or negative: gains must be finite and ≥ 0 (α, β > 0 for stability)"
    )]
    BadGain { name: &'static str, value: f64 },
    #[error("delay bound h_d = {0} must be finite and > 0")]
    BadDelayBound(f64),
    #[error(
        "delay-rate bound r = {0} must satisfy 0 ≤ r < 1; for a sawtooth/sampled delay use the unbounded rate variant"
    )]
    BadDelayRate(f64),
    #[error("the union of all modes has no spanning tree rooted at the leader: some follower never receives (directly or indirectly) from the leader; add an edge")]
    NoSpanningTree,
    #[error("fixed mode {0} does not exist: pick an index in 0..number of modes")]
    NoSuchMode(usize),
    /// The law's closed loop is not eq. (28)'s ([`scenario::lmi_refusal`]).
    #[error("{why}")]
    NotEq28 { why: String },
    #[error("options.channels must be ≥ 1")]
    BadChannels,
    #[error("bad search parameters: {0}")]
    BadSearch(String),
    #[error("solver set-up failed: {0}; check the problem data for NaN or extreme magnitudes")]
    Solver(String),
}

/// The certificate (or its refusal) with the evidence.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Certificate {
    /// Certified, or the refusal as data ([`verdict`]).
    pub verdict: RunVerdict,
    pub variant: Variant,
    pub h_d: f64,
    pub r: DelayRate,
    pub gains: Gains,
    /// Optimal `t` of the margin SDP (normalised by `Σ tr = 1`); `> 0` needed.
    pub margin: f64,
    pub status: SolverStatus,
    pub iterations: u32,
    /// Clarabel's solve time, s.
    pub solve_time: f64,
    /// Whole call (assembly, solve, check), s.
    pub wall_time: f64,
    /// `None` when the solver was not run.
    pub check: Option<CheckReport>,
    /// Spectral radius `max_k ρ(C_k) = γ max_k ρ(L1k)` (neutral term, must be < 1).
    pub neutral_radius: f64,
    /// Sizes: (number of scalar unknowns, LMI dimension).
    pub size: (usize, usize),
    /// Bound of the integral term used (docs §4.3).
    pub form: LmiForm,
    /// Order of the symmetry group used to reduce the SDP (1 = none; docs §6.1).
    pub symmetry: usize,
    /// The acceleration term was taken on a constant delay (playout, docs §5.1).
    pub acceleration_constant_delay: bool,
    /// The formulation used ([`Method::Full`] or [`Method::Cascade`], never `Auto`).
    pub method: Method,
    /// What the cascade did (`None` for the full LMI).
    pub cascade: Option<cascade::CascadeSummary>,
}

impl Certificate {
    pub fn is_certified(&self) -> bool {
        self.verdict.is_certified()
    }
}

/// The error system and its mode list for a variant.
pub fn variant_system(p: &CertifyProblem, o: &Options) -> Result<ErrorSystem, CertifyError> {
    if o.channels == 0 {
        return Err(CertifyError::BadChannels);
    }
    let modes = match o.variant {
        Variant::Markov | Variant::Common => p.modes.clone(),
        Variant::FixedUnion => vec![problem::union_mode(&p.modes)],
        Variant::FixedMode(k) => vec![p.modes.get(k).cloned().ok_or(CertifyError::NoSuchMode(k))?],
    };
    Ok(ErrorSystem::new(&modes, p.gains, o.channels))
}

/// Spectral radius by Gelfand's formula `ρ = lim ‖M^(2^k)‖^(1/2^k)` with
/// renormalised repeated squaring (robust for the nilpotent / defective `C_k`
/// on which nalgebra's Schur iteration may not converge). An upper bound
/// converging to `ρ`; exact `0` for nilpotent matrices.
pub fn spectral_radius(m: &nalgebra::DMatrix<f64>) -> f64 {
    let mut p = m.clone();
    let mut log_scale = 0.0; // p = M^(2^k) / exp(log_scale)
    let mut k = 0;
    while k < 40 {
        let nrm = p.norm();
        if nrm == 0.0 || !nrm.is_finite() {
            return if nrm == 0.0 { 0.0 } else { f64::INFINITY };
        }
        p /= nrm;
        log_scale += nrm.ln();
        p = &p * &p;
        log_scale *= 2.0;
        k += 1;
    }
    let nrm = p.norm();
    if nrm == 0.0 {
        return 0.0;
    }
    ((log_scale + nrm.ln()) / 2f64.powi(k)).exp()
}

/// Certifies `problem` (docs §4): validate → build LMIs → Clarabel → check.
pub fn certify(problem: &CertifyProblem, opts: &Options) -> Result<Certificate, CertifyError> {
    certify_solution(problem, opts).map(|(c, _)| c)
}

/// The solver's decision matrices and the layout they fill, for [`proof`]: in the
/// coordinates of the cascade's scaling when `cascade_scaling` is set (docs §14).
#[derive(Clone, Debug)]
pub(crate) struct Solution {
    pub layout: Layout,
    pub decision: Decision,
    pub cascade_scaling: Option<f64>,
}

/// The formulation `opts.method` asks for on this problem ([`Method::Auto`] resolved).
pub fn resolve_method(problem: &CertifyProblem, opts: &Options) -> Method {
    match opts.method {
        Method::Auto if opts.channels != 1 || problem.followers() <= problem::AUTO_FULL_FOLLOWERS => Method::Full,
        Method::Auto => Method::Cascade,
        m => m,
    }
}

/// Problems whose delay bound exceeds this (s) are solved in time units of h_d
/// ([`time_unit`]); the paper-scale problems (h_d ≤ 5 s) are solved as given.
pub const TIME_SCALING_ABOVE: f64 = 5.0;

/// The time unit `s` (s) a problem with delay bound `h_d` is solved in: h_d itself above
/// [`TIME_SCALING_ABOVE`], else none. Why (docs/certification.md §15): with h_d = 40 s
/// the certified gains are ~10⁻⁴ and the LMI is so badly scaled that Clarabel's
/// matrices miss the independent check by ~2·10⁻⁸; in time t/s the same problem is of
/// order one.
pub fn time_unit(h_d: f64) -> Option<f64> {
    (h_d > TIME_SCALING_ABOVE).then_some(h_d)
}

/// The same problem in time t' = t/s, which has the same (mean-square) stability: with
/// x'(t') = x(s t'), ẍ = −αLx(t−τ) − βLẋ(t−τ) − γLẍ(t−τ) becomes
/// x'' = −(αs²)Lx'(t'−τ/s) − (βs)Lx''(t'−τ/s)… with γ unchanged, the delay τ/s
/// (h_d/s, its rate dτ'/dt' = τ̇ unchanged) and the Markov rates Λ·s.
pub fn in_time_unit(p: &CertifyProblem, s: f64) -> CertifyProblem {
    CertifyProblem {
        modes: p.modes.clone(),
        rates: &p.rates * s,
        gains: Gains { alpha: p.gains.alpha * s * s, beta: p.gains.beta * s, gamma: p.gains.gamma },
        h_d: p.h_d / s,
        r: p.r,
    }
}

/// [`certify`], also returning the decision matrices when the solver ran (what
/// [`proof::certify_with_proof`] publishes; in the time unit of [`time_unit`]).
pub(crate) fn certify_solution(
    problem: &CertifyProblem,
    opts: &Options,
) -> Result<(Certificate, Option<Solution>), CertifyError> {
    problem.validate()?;
    if let Some(s) = time_unit(problem.h_d) {
        // Solved in time t/s; reported in the problem's own units.
        let (c, sol) = certify_in_given_time(&in_time_unit(problem, s), opts)?;
        return Ok((Certificate { h_d: problem.h_d, gains: problem.gains, ..c }, sol));
    }
    certify_in_given_time(problem, opts)
}

fn certify_in_given_time(
    problem: &CertifyProblem,
    opts: &Options,
) -> Result<(Certificate, Option<Solution>), CertifyError> {
    let t0 = Instant::now();
    problem.validate()?;
    match resolve_method(problem, opts) {
        Method::Cascade => cascade::certify(problem, opts, t0),
        _ => {
            let n = problem.followers();
            if n > problem::MAX_FULL_FOLLOWERS {
                return Err(CertifyError::FullTooLarge { followers: n, max: problem::MAX_FULL_FOLLOWERS });
            }
            let sys = variant_system(problem, opts)?;
            let (c, sol) = solve_system(problem, &sys, opts, sys.is_neutral(), t0)?;
            Ok((c, sol.map(|(layout, decision)| Solution { layout, decision, cascade_scaling: None })))
        }
    }
}

/// The full LMI of one error system (the whole formation, or one block of a cascade
/// with `neutral` forced to the formation's): set up, solve with retries, check.
/// `problem` gives the rates, delay bounds and gains; its modes are not read.
pub(crate) fn solve_system(
    problem: &CertifyProblem,
    sys: &ErrorSystem,
    opts: &Options,
    neutral: bool,
    t0: Instant,
) -> Result<(Certificate, Option<(Layout, Decision)>), CertifyError> {
    let neutral_radius = sys.modes.iter().map(|(_, c)| spectral_radius(c)).fold(0.0, f64::max);
    let mut setup = Setup::new(problem, sys, opts);
    setup.neutral = neutral;
    let layout = setup.layout();
    let size = (layout.n_scalars(), layout.lmis[0].dim);
    let refuse = |why: Reason| Certificate {
        verdict: why.into(),
        variant: opts.variant,
        h_d: problem.h_d,
        r: problem.r,
        gains: problem.gains,
        margin: f64::NAN,
        status: SolverStatus::NotRun,
        iterations: 0,
        solve_time: 0.0,
        wall_time: t0.elapsed().as_secs_f64(),
        check: None,
        neutral_radius,
        size,
        form: opts.form,
        symmetry: layout.group_order,
        acceleration_constant_delay: opts.neutral_constant_delay,
        method: Method::Full,
        cascade: None,
    };
    // Only a rate bound or a constant-delay acceleration term bounds the neutral term.
    let bounded = problem.r != DelayRate::Unbounded || opts.neutral_constant_delay;
    if let Some(why) = verdict::before_solve(neutral_radius, neutral, bounded) {
        return Ok((refuse(why), None));
    }
    let data = sdp::assemble(&layout);
    let mut res = sdp::solve(&data, opts)?;
    // Retries after a numerical hiccup (seen on the TDMA set at small α, 0.0035–0.0039,
    // where t* > 0 but Clarabel stops `AlmostSolved` with any one setting): a 10× looser
    // tolerance (AlmostSolved is usually one decade short; cheapest), the other KKT
    // factorisation, Clarabel's default equilibration and refinement (if the lean profile
    // was used), chordal decomposition toggled. A hiccup must not end a search early; the
    // verdict still needs `Solved` and the independent check (docs §7).
    let other_kkt = match opts.kkt {
        KktSolver::Faer => KktSolver::Qdldl,
        KktSolver::Qdldl => KktSolver::Faer,
    };
    let retries = [
        Options { tol: 10.0 * opts.tol, ..*opts },
        Options { kkt: other_kkt, ..*opts },
        Options { lean_solver: false, ..*opts },
        Options { chordal: !opts.chordal, lean_solver: false, ..*opts },
    ];
    let retries = if opts.lean_solver { &retries[..] } else { &[retries[0], retries[1], retries[3]][..] };
    for retry in retries {
        if !matches!(
            res.status,
            SolverStatus::AlmostSolved | SolverStatus::InsufficientProgress | SolverStatus::NumericalError
        ) {
            break;
        }
        let before = res.solve_time;
        res = sdp::solve(&data, retry)?;
        res.solve_time += before;
    }
    let dec = Decision::from_x(&layout, &res.x);
    let report = check::check(&setup, &layout, &dec, opts.lmi_tol, opts.pos_tol);
    let verdict = verdict::of_solve(res.status, dec.t, &report);
    let certificate = Certificate {
        verdict,
        variant: opts.variant,
        h_d: problem.h_d,
        r: problem.r,
        gains: problem.gains,
        margin: dec.t,
        status: res.status,
        iterations: res.iterations,
        solve_time: res.solve_time,
        wall_time: t0.elapsed().as_secs_f64(),
        check: Some(report),
        neutral_radius,
        size,
        form: opts.form,
        symmetry: layout.group_order,
        acceleration_constant_delay: opts.neutral_constant_delay,
        method: Method::Full,
        cascade: None,
    };
    Ok((certificate, Some((layout, dec))))
}
