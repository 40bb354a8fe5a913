//! Proof-carrying gains (docs/certification.md §13): the decision matrices of a solved
//! certificate travel with the gains, and anyone holding the same problem re-checks them
//! by eigenvalues in milliseconds, without the solver and without trusting the sender.
//!
//! The witness is every scalar of every decision block (`P_k`, `Q1`, `Q2`, `S`, `R`, `X`,
//! those the layout has) in [`Layout::blocks`] order: a symmetric `n×n` block as its upper
//! triangle column by column (`X_00, X_01, X_11, X_02, …`), a full block column-major —
//! the solver's own packing before symmetry tying. The margin `t` is not part of it: the
//! check does not use it.
//!
//! A proof names the follower law whose closed loop it certifies
//! (`formation::control::ControlLaw`: eq. (28) differs between laws, the baseline has no
//! γ term); [`verify`] refuses a proof of another law than the verifier's before anything
//! else ([`ProofError::LawMismatch`]).
//!
//! [`verify`] rebuilds the layout from the *verifier's* problem (its modes, rates, `h_d`,
//! rate bound, acceleration playout) with the *received* gains, and runs the independent
//! check of [`crate::check`] with the verifier's tolerances; nothing from the wire but the
//! gains, the variant, the integral bound and the witness enters the LMIs. Every length
//! is compared with the layout before anything is indexed, and every failure is a
//! [`ProofError`], never a panic.

use std::time::Instant;

use formation::control::ControlLaw;
use serde::{Deserialize, Serialize};

use crate::check::{self, CheckFailure, CheckReport};
use crate::functional::{Decision, Layout, Setup, Shape};
use crate::problem::LmiForm;
use crate::problem::{CertifyProblem, DelayRate, Gains, Options, Variant};
use crate::{spectral_radius, variant_system, Certificate, CertifyError};

/// Version of the witness format described in the module docs (2: the proof names its
/// law; a version-1 proof was always of the PD law and is refused, not guessed).
pub const PROOF_VERSION: u32 = 2;

/// Largest witness accepted (8 MB of `f64`; the paper's Markov set needs 180 scalars).
pub const MAX_WITNESS_SCALARS: usize = 1 << 20;

/// Longest layout description accepted.
pub const MAX_LAYOUT_CHARS: usize = 4096;

/// A certificate's evidence, as published with the gains.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Proof {
    /// [`PROOF_VERSION`].
    pub version: u32,
    /// The follower law whose closed loop the witness certifies.
    pub law: ControlLaw,
    pub variant: Variant,
    pub form: LmiForm,
    /// The acceleration term on a constant delay (an acceleration playout, docs §5.1).
    pub acceleration_constant_delay: bool,
    /// The problem it was solved for (checked against the verifier's own).
    pub h_d: f64,
    pub r: DelayRate,
    pub modes: usize,
    /// [`layout_description`] of the layout it fills.
    pub layout: String,
    /// The decision blocks' scalars (module docs).
    pub witness: Vec<f64>,
    /// `Some(s)`: the witness is for the cascade's scaled coordinates (docs §14): follower
    /// `i`'s state scaled by `s^level(i)`, levels from the verifier's own union graph.
    #[serde(default)]
    pub cascade_scaling: Option<f64>,
}

/// Why a proof does not verify. Each message names what differs or failed.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum ProofError {
    #[error("proof version {got} is not supported (this build checks version {PROOF_VERSION}): run lmi-tool-node and auv-node of the same build")]
    Version { got: u32 },
    #[error("the certificate is for the {certified} law, this follower runs the {running} law: certify the running law (lmi-tool certify --law {running}) or run --controller {certified}")]
    LawMismatch { certified: ControlLaw, running: ControlLaw },
    /// A law whose loop is not eq. (28)'s ([`crate::scenario::lmi_refusal`]).
    #[error("{why}")]
    NotEq28 { why: String },
    #[error("gains α={alpha} β={beta} γ={gamma} are not usable: α and β must be finite and > 0, γ finite and ≥ 0")]
    BadGains { alpha: f64, beta: f64, gamma: f64 },
    #[error("the proof is for another problem: {what} is {got}, this scenario's is {expected}")]
    Mismatch { what: &'static str, expected: String, got: String },
    #[error("a {0} proof does not cover the scenario's switching topology: only markov or common proofs are accepted")]
    VariantNotCovering(String),
    #[error("the witness has {got} scalars, this scenario's layout needs {expected}")]
    WrongLength { expected: usize, got: usize },
    #[error("witness scalar {index} is {value}: every scalar must be finite")]
    NotFinite { index: usize, value: f64 },
    #[error("the problem with these gains is invalid: {0}")]
    Problem(CertifyError),
    #[error("neutral difference operator unstable with these gains: γ·ρ(L1k) = {0:.3} ≥ 1")]
    NeutralUnstable(f64),
    #[error("the neutral term with an unbounded delay rate cannot be certified (docs §5)")]
    NeutralUnboundedRate,
    #[error("cascade scaling s = {0} is not in (0, 1]: the witness's coordinates x̃ = diag(s^level) x need 0 < s ≤ 1")]
    BadScaling(f64),
    #[error("the witness is zero or not finite")]
    Degenerate,
    #[error("{block} is not negative definite: λ_max = {eigenvalue:.3e} > {threshold:.3e}")]
    NotNegativeDefinite { block: String, eigenvalue: f64, threshold: f64 },
    #[error("{block} is not positive definite: λ_min = {eigenvalue:.3e} < {threshold:.3e}")]
    NotPositiveDefinite { block: String, eigenvalue: f64, threshold: f64 },
}

/// A proof that verified: the check's extreme eigenvalues and how long it took.
#[derive(Clone, Debug, PartialEq)]
pub struct Verified {
    pub report: CheckReport,
    /// Wall time of [`verify`], s.
    pub seconds: f64,
}

/// Wire name of a variant: `markov`, `common`, `fixed_union`, `fixed_mode:K`.
pub fn variant_name(v: Variant) -> String {
    match v {
        Variant::Markov => "markov".into(),
        Variant::Common => "common".into(),
        Variant::FixedUnion => "fixed_union".into(),
        Variant::FixedMode(k) => format!("fixed_mode:{k}"),
    }
}

/// Inverse of [`variant_name`].
pub fn parse_variant(s: &str) -> Option<Variant> {
    match s {
        "markov" => Some(Variant::Markov),
        "common" => Some(Variant::Common),
        "fixed_union" => Some(Variant::FixedUnion),
        _ => s.strip_prefix("fixed_mode:")?.parse().ok().map(Variant::FixedMode),
    }
}

/// Wire name of an integral bound: `jensen`, `reciprocally_convex`.
pub fn form_name(f: LmiForm) -> &'static str {
    match f {
        LmiForm::Jensen => "jensen",
        LmiForm::ReciprocallyConvex => "reciprocally_convex",
    }
}

/// Inverse of [`form_name`].
pub fn parse_form(s: &str) -> Option<LmiForm> {
    match s {
        "jensen" => Some(LmiForm::Jensen),
        "reciprocally_convex" => Some(LmiForm::ReciprocallyConvex),
        _ => None,
    }
}

/// The blocks a witness fills, e.g. `P1:sym8 P2:sym8 P3:sym8 P4:sym8 Q1:sym8 S:sym4 R:sym8`.
pub fn layout_description(layout: &Layout) -> String {
    let blocks: Vec<String> = layout
        .blocks
        .iter()
        .map(|b| match b.shape {
            Shape::Sym(n) => format!("{}:sym{n}", b.name),
            Shape::Full(n) => format!("{}:full{n}", b.name),
        })
        .collect();
    blocks.join(" ")
}

/// The witness of a decision: its blocks packed as the module docs say.
fn pack(layout: &Layout, d: &Decision) -> Vec<f64> {
    let mut w = Vec::with_capacity(layout.t_index);
    for (b, m) in layout.blocks.iter().zip(&d.mats) {
        match b.shape {
            Shape::Sym(n) => {
                for j in 0..n {
                    for i in 0..=j {
                        w.push(m[(i, j)]);
                    }
                }
            }
            Shape::Full(_) => w.extend(m.iter().copied()),
        }
    }
    w
}

/// [`crate::certify`], and the proof of the solution when the solver ran (a proof of a
/// refused certificate does not verify; publish only certified ones). `problem` is
/// `law`'s closed loop (`crate::scenario::problem`); the proof is labelled with it.
pub fn certify_with_proof(
    problem: &CertifyProblem,
    opts: &Options,
    law: ControlLaw,
) -> Result<(Certificate, Option<Proof>), CertifyError> {
    if let Some(why) = crate::scenario::lmi_refusal(law) {
        return Err(CertifyError::NotEq28 { why });
    }
    let (certificate, solution) = crate::certify_solution(problem, opts)?;
    let proof = solution.map(|sol| Proof {
        version: PROOF_VERSION,
        law,
        variant: opts.variant,
        form: opts.form,
        acceleration_constant_delay: opts.neutral_constant_delay,
        h_d: problem.h_d,
        r: problem.r,
        modes: problem.modes.len(),
        layout: layout_description(&sol.layout),
        witness: pack(&sol.layout, &sol.decision),
        cascade_scaling: sol.cascade_scaling,
    });
    Ok((certificate, proof))
}

fn same(a: f64, b: f64) -> bool {
    a == b || (a - b).abs() <= 1e-12 * a.abs().max(b.abs())
}

fn rate_text(r: DelayRate) -> String {
    match r {
        DelayRate::Bounded(r) => format!("bounded {r}"),
        DelayRate::Unbounded => "unbounded".into(),
    }
}

/// Verifies that `proof` certifies `gains` for `problem` (the verifier's own, from its
/// scenario file and the `law` it runs; its gains are ignored). `gains` are the closed
/// loop's (`crate::scenario::law_gains`). `opts` gives the verifier's tolerances and the
/// acceleration playout (`certify::scenario::options`); its variant, form and symmetry
/// are not used (the proof says which variant and form it proves).
pub fn verify(
    problem: &CertifyProblem,
    opts: &Options,
    law: ControlLaw,
    gains: Gains,
    proof: &Proof,
) -> Result<Verified, ProofError> {
    let t0 = Instant::now();
    if proof.version != PROOF_VERSION {
        return Err(ProofError::Version { got: proof.version });
    }
    if proof.law != law {
        return Err(ProofError::LawMismatch { certified: proof.law, running: law });
    }
    if let Some(why) = crate::scenario::lmi_refusal(law) {
        return Err(ProofError::NotEq28 { why });
    }
    let Gains { alpha, beta, gamma } = gains;
    if !(alpha.is_finite() && alpha > 0.0 && beta.is_finite() && beta > 0.0 && gamma.is_finite() && gamma >= 0.0) {
        return Err(ProofError::BadGains { alpha, beta, gamma });
    }
    if !matches!(proof.variant, Variant::Markov | Variant::Common) {
        return Err(ProofError::VariantNotCovering(variant_name(proof.variant)));
    }
    let mismatch = |what, expected: String, got: String| Err(ProofError::Mismatch { what, expected, got });
    if proof.modes != problem.modes.len() {
        return mismatch("the number of topology modes", problem.modes.len().to_string(), proof.modes.to_string());
    }
    if !same(proof.h_d, problem.h_d) {
        return mismatch("the delay bound h_d", format!("{} s", problem.h_d), format!("{} s", proof.h_d));
    }
    let rate_same = match (proof.r, problem.r) {
        (DelayRate::Bounded(a), DelayRate::Bounded(b)) => same(a, b),
        (DelayRate::Unbounded, DelayRate::Unbounded) => true,
        _ => false,
    };
    if !rate_same {
        return mismatch("the delay-rate bound r", rate_text(problem.r), rate_text(proof.r));
    }
    if proof.acceleration_constant_delay != opts.neutral_constant_delay {
        let text = |b: bool| if b { "a constant delay (playout)" } else { "the varying delay" }.to_string();
        return mismatch(
            "the acceleration term's delay",
            text(opts.neutral_constant_delay),
            text(proof.acceleration_constant_delay),
        );
    }
    if proof.witness.len() > MAX_WITNESS_SCALARS {
        return Err(ProofError::WrongLength { expected: MAX_WITNESS_SCALARS, got: proof.witness.len() });
    }
    if let Some((index, &value)) = proof.witness.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        return Err(ProofError::NotFinite { index, value });
    }
    let p = CertifyProblem { gains, ..problem.clone() };
    p.validate().map_err(ProofError::Problem)?;
    // The witness is in the time unit the certifier solved in, which follows from h_d
    // (checked equal above): the verifier scales its own problem the same way.
    let p = match crate::time_unit(p.h_d) {
        Some(s) => crate::in_time_unit(&p, s),
        None => p,
    };
    let o = Options { variant: proof.variant, form: proof.form, symmetry: false, ..*opts };
    let sys = match proof.cascade_scaling {
        None => variant_system(&p, &o).map_err(ProofError::Problem)?,
        // The verifier's own decomposition and levels; only `s` comes from the wire.
        Some(s) => {
            if !(s.is_finite() && s > 0.0 && s <= 1.0) {
                return Err(ProofError::BadScaling(s));
            }
            let modes = crate::cascade::variant_modes(&p, proof.variant).map_err(ProofError::Problem)?;
            let levels = crate::cascade::decompose(&modes).follower_levels(p.followers());
            crate::cascade::scaled_system(&modes, p.gains, &levels, s).ok_or(ProofError::BadScaling(s))?
        }
    };
    let radius = sys.modes.iter().map(|(_, c)| spectral_radius(c)).fold(0.0, f64::max);
    if !(radius < 1.0) {
        return Err(ProofError::NeutralUnstable(radius));
    }
    if sys.is_neutral() && p.r == DelayRate::Unbounded && !o.neutral_constant_delay {
        return Err(ProofError::NeutralUnboundedRate);
    }
    let setup = Setup::new(&p, &sys, &o);
    let layout = setup.check_layout();
    let description = layout_description(&layout);
    if proof.layout.len() > MAX_LAYOUT_CHARS || proof.layout != description {
        let got: String = proof.layout.chars().take(200).collect();
        return mismatch("the witness layout", description, got);
    }
    if proof.witness.len() != layout.t_index {
        return Err(ProofError::WrongLength { expected: layout.t_index, got: proof.witness.len() });
    }
    // Without symmetry tying every scalar is its own column: x = witness, then t.
    debug_assert!(layout.cols.iter().enumerate().all(|(i, &c)| i == c));
    let mut x = proof.witness.clone();
    x.push(0.0);
    let dec = Decision::from_x(&layout, &x);
    let (report, failure) = check::check_detailed(&setup, &layout, &dec, o.lmi_tol, o.pos_tol);
    match failure {
        None => Ok(Verified { report, seconds: t0.elapsed().as_secs_f64() }),
        Some(CheckFailure::Degenerate) => Err(ProofError::Degenerate),
        Some(CheckFailure::NotNegative { block, eigenvalue, threshold }) => {
            Err(ProofError::NotNegativeDefinite { block, eigenvalue, threshold })
        }
        Some(CheckFailure::NotPositive { block, eigenvalue, threshold }) => {
            Err(ProofError::NotPositiveDefinite { block, eigenvalue, threshold })
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    fn scenario(name: &str) -> (CertifyProblem, Options) {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios").join(name);
        let (s, p) = crate::scenario::load(&path, ControlLaw::Pd).unwrap();
        let o = crate::scenario::options(&s, Options::default());
        (p, o)
    }

    fn genuine(p: &CertifyProblem, o: &Options) -> Proof {
        let (c, proof) = certify_with_proof(p, o, ControlLaw::Pd).unwrap();
        assert!(c.is_certified(), "{:?}", c.verdict);
        proof.expect("the solver ran")
    }

    /// A tiny deterministic generator (xorshift64*), so the fuzz loop needs no crate.
    struct Rng(u64);
    impl Rng {
        fn next(&mut self) -> u64 {
            self.0 ^= self.0 >> 12;
            self.0 ^= self.0 << 25;
            self.0 ^= self.0 >> 27;
            self.0.wrapping_mul(0x2545_f491_4f6c_dd1d)
        }
        fn below(&mut self, n: usize) -> usize {
            (self.next() % n as u64) as usize
        }
        fn value(&mut self) -> f64 {
            match self.below(8) {
                0 => f64::NAN,
                1 => f64::INFINITY,
                2 => 0.0,
                3 => -1e300,
                4 => f64::from_bits(self.next()),
                _ => (self.next() as f64 / u64::MAX as f64 - 0.5) * 10f64.powi(self.below(30) as i32 - 15),
            }
        }
    }

    #[test]
    fn genuine_proofs_of_both_paper_scenarios_verify_in_milliseconds() {
        for name in ["paper.toml", "paper-playout.toml"] {
            let (p, o) = scenario(name);
            let proof = genuine(&p, &o);
            assert_eq!(proof.layout.split(' ').next(), Some("P1:sym8"), "{name}: {}", proof.layout);
            let v = verify(&p, &o, ControlLaw::Pd, p.gains, &proof).unwrap_or_else(|e| panic!("{name}: {e}"));
            assert!(v.report.passed && v.report.max_eig_phi < 0.0 && v.report.min_eig_p > 0.0);
            // Debug build; release is faster still. The budget is the brief's "milliseconds".
            assert!(v.seconds < 0.05, "{name}: verify took {} s", v.seconds);
            eprintln!("{name}: {} scalars, verified in {:.2} ms", proof.witness.len(), v.seconds * 1e3);
        }
    }

    #[test]
    fn tampered_gains_and_witness_entries_are_refused() {
        let (p, o) = scenario("paper.toml");
        let proof = genuine(&p, &o);
        let forged = Gains { alpha: 1e6, ..p.gains };
        assert!(matches!(verify(&p, &o, ControlLaw::Pd, forged, &proof), Err(ProofError::NotNegativeDefinite { .. })));
        let nan = Gains { beta: f64::NAN, ..p.gains };
        assert!(matches!(verify(&p, &o, ControlLaw::Pd, nan, &proof), Err(ProofError::BadGains { .. })));
        let zero = Gains { alpha: 0.0, ..p.gains };
        assert!(matches!(verify(&p, &o, ControlLaw::Pd, zero, &proof), Err(ProofError::BadGains { .. })));
        // Flipping the sign of one diagonal entry of P1 (scalar 0) breaks P1 ≻ 0 or Φ ≺ 0.
        let mut t = proof.clone();
        t.witness[0] = -t.witness[0];
        let e = verify(&p, &o, ControlLaw::Pd, p.gains, &t).unwrap_err();
        assert!(matches!(e, ProofError::NotNegativeDefinite { .. } | ProofError::NotPositiveDefinite { .. }), "{e}");
        // Every scalar, one at a time, scaled up 100×: R or the Φ_k break (the check's
        // margins are relative, so only such gross changes are bound to fail).
        let mut refused = 0;
        for i in 0..proof.witness.len() {
            let mut t = proof.clone();
            t.witness[i] = if t.witness[i] == 0.0 { 1.0 } else { 100.0 * t.witness[i] };
            refused += verify(&p, &o, ControlLaw::Pd, p.gains, &t).is_err() as usize;
        }
        eprintln!("{refused} of {} tampered scalars refused", proof.witness.len());
        assert!(
            refused > proof.witness.len() / 2,
            "only {refused} of {} tampered scalars refused",
            proof.witness.len()
        );
        let mut t = proof.clone();
        t.witness[7] = f64::NAN;
        assert!(matches!(verify(&p, &o, ControlLaw::Pd, p.gains, &t), Err(ProofError::NotFinite { index: 7, .. })));
        let mut t = proof.clone();
        t.witness.iter_mut().for_each(|v| *v = 0.0);
        assert_eq!(verify(&p, &o, ControlLaw::Pd, p.gains, &t), Err(ProofError::Degenerate));
    }

    #[test]
    fn wrong_lengths_layouts_and_versions_are_refused() {
        let (p, o) = scenario("paper.toml");
        let proof = genuine(&p, &o);
        let n = proof.witness.len();
        for len in [0, 1, n - 1, n + 1, 2 * n] {
            let mut t = proof.clone();
            t.witness.resize(len, 0.5);
            assert_eq!(
                verify(&p, &o, ControlLaw::Pd, p.gains, &t),
                Err(ProofError::WrongLength { expected: n, got: len })
            );
        }
        let mut t = proof.clone();
        t.witness = vec![0.0; MAX_WITNESS_SCALARS + 1];
        assert!(matches!(verify(&p, &o, ControlLaw::Pd, p.gains, &t), Err(ProofError::WrongLength { .. })));
        let mut t = proof.clone();
        t.layout = "P1:sym1000000000".into();
        assert!(matches!(
            verify(&p, &o, ControlLaw::Pd, p.gains, &t),
            Err(ProofError::Mismatch { what: "the witness layout", .. })
        ));
        let mut t = proof.clone();
        t.version = 1;
        assert_eq!(verify(&p, &o, ControlLaw::Pd, p.gains, &t), Err(ProofError::Version { got: 1 }));
        // A PD proof handed to a baseline follower: refused for the law, naming both.
        assert_eq!(
            verify(&p, &o, ControlLaw::Baseline, p.gains, &proof),
            Err(ProofError::LawMismatch { certified: ControlLaw::Pd, running: ControlLaw::Baseline })
        );
        let mut t = proof.clone();
        t.variant = Variant::FixedUnion;
        assert!(matches!(verify(&p, &o, ControlLaw::Pd, p.gains, &t), Err(ProofError::VariantNotCovering(_))));
        let mut t = proof.clone();
        t.form = LmiForm::ReciprocallyConvex;
        assert!(matches!(
            verify(&p, &o, ControlLaw::Pd, p.gains, &t),
            Err(ProofError::Mismatch { what: "the witness layout", .. })
        ));
    }

    #[test]
    fn a_proof_for_another_scenario_or_delay_bound_is_refused() {
        let (paper, po) = scenario("paper.toml");
        let (playout, plo) = scenario("paper-playout.toml");
        let paper_proof = genuine(&paper, &po);
        let playout_proof = genuine(&playout, &plo);
        // paper-playout: same modes and h_d, unbounded rate and the constant-delay term.
        let e = verify(&playout, &plo, ControlLaw::Pd, playout.gains, &paper_proof).unwrap_err();
        assert!(matches!(e, ProofError::Mismatch { what: "the delay-rate bound r", .. }), "{e}");
        let e = verify(&paper, &po, ControlLaw::Pd, paper.gains, &playout_proof).unwrap_err();
        assert!(matches!(e, ProofError::Mismatch { .. }), "{e}");
        // A smaller delay bound, honestly solved: the metadata says so.
        let short = CertifyProblem { h_d: 0.5, ..paper.clone() };
        let short_proof = genuine(&short, &po);
        let e = verify(&paper, &po, ControlLaw::Pd, paper.gains, &short_proof).unwrap_err();
        assert!(matches!(e, ProofError::Mismatch { what: "the delay bound h_d", .. }), "{e}");
        // Lying about h_d does not help: the LMIs are rebuilt with the verifier's h_d.
        // At 1.5 s (beyond the certified maximum 0.978 s of docs §10.2) they have no
        // solution at all, so the genuine matrices relabelled for 1.5 s must fail.
        let long = CertifyProblem { h_d: 1.5, ..paper.clone() };
        assert!(!crate::certify(&long, &po).unwrap().is_certified());
        let lie = Proof { h_d: 1.5, ..paper_proof.clone() };
        let e = verify(&long, &po, ControlLaw::Pd, paper.gains, &lie).unwrap_err();
        assert!(matches!(e, ProofError::NotNegativeDefinite { .. }), "{e}");
        // Another topology set (pairs, same sizes): the witness of TDMA fails its LMIs.
        let pairs = CertifyProblem { modes: crate::problem::sets::pairs(), ..paper.clone() };
        let e = verify(&pairs, &po, ControlLaw::Pd, paper.gains, &paper_proof).unwrap_err();
        assert!(matches!(e, ProofError::NotNegativeDefinite { .. } | ProofError::NotPositiveDefinite { .. }), "{e}");
    }

    #[test]
    fn verification_agrees_with_the_certifier_inside_and_outside_the_gain_ranges() {
        // Gain sets around the certified intervals of docs §10.4 (h_d = 0.85 here).
        let (p, o) = scenario("paper.toml");
        let sets = [
            (0.0273, 0.8375, 0.0848),
            (0.05, 0.6, 0.05),
            (0.015, 0.4, 0.0),
            (0.2, 0.8375, 0.0848),
            (0.0273, 1.5, 0.0848),
            (0.0273, 0.8375, 0.3),
        ];
        let mut verdicts = Vec::new();
        for (alpha, beta, gamma) in sets {
            let g = Gains { alpha, beta, gamma };
            let q = CertifyProblem { gains: g, ..p.clone() };
            let (c, proof) = certify_with_proof(&q, &o, ControlLaw::Pd).unwrap();
            let verified = proof.as_ref().is_some_and(|pr| verify(&p, &o, ControlLaw::Pd, g, pr).is_ok());
            assert_eq!(verified, c.is_certified(), "{g:?}: certify says {:?}", c.verdict);
            verdicts.push(c.is_certified());
        }
        eprintln!("certified: {verdicts:?}");
        assert!(verdicts.iter().any(|&v| v) && verdicts.iter().any(|&v| !v), "both kinds covered: {verdicts:?}");
        // The genuine proof is for the paper's gains only: other certified gains need
        // their own (the P_k depend on the gains).
        let proof = genuine(&p, &o);
        assert!(verify(&p, &o, ControlLaw::Pd, Gains { alpha: 0.05, beta: 0.6, gamma: 0.05 }, &proof).is_err());
    }

    #[test]
    fn random_proofs_never_panic() {
        let (p, o) = scenario("paper.toml");
        let proof = genuine(&p, &o);
        let mut rng = Rng(0x5eed_1234_abcd_0001);
        let forms = [LmiForm::Jensen, LmiForm::ReciprocallyConvex];
        let variants = [Variant::Markov, Variant::Common, Variant::FixedUnion, Variant::FixedMode(usize::MAX)];
        let mut accepted = 0;
        for round in 0..400 {
            let mut t = proof.clone();
            match round % 4 {
                // Entries changed.
                0 => (0..1 + rng.below(5)).for_each(|_| {
                    let i = rng.below(t.witness.len());
                    t.witness[i] = rng.value();
                }),
                // Random length, random content.
                1 => t.witness = (0..rng.below(400)).map(|_| rng.value()).collect(),
                // Random metadata.
                2 => {
                    t.variant = variants[rng.below(4)];
                    t.form = forms[rng.below(2)];
                    t.modes = rng.below(6);
                    t.h_d = rng.value();
                    t.r = if rng.below(2) == 0 { DelayRate::Unbounded } else { DelayRate::Bounded(rng.value()) };
                    t.acceleration_constant_delay = rng.below(2) == 0;
                    t.version = rng.below(3) as u32;
                }
                // Genuine witness, random gains.
                _ => {}
            }
            let g = if round % 4 == 3 {
                Gains { alpha: rng.value(), beta: rng.value(), gamma: rng.value() }
            } else {
                p.gains
            };
            // A few changed entries may leave a valid proof (a tiny entry replaced by
            // another tiny one); random lengths, metadata and gains must all fail.
            if verify(&p, &o, ControlLaw::Pd, g, &t).is_ok() && round % 4 != 0 {
                accepted += 1;
            }
        }
        assert_eq!(accepted, 0, "random proofs accepted");
    }
}
