//! The one answer to "may this run" (issue 20, "One verdict"; docs/certification.md
//! §7): [`RunVerdict`] = certified, or not certified with a [`Refusal`] whose
//! [`Reason`] says why as data. Every place that decides it returns this type: the
//! certificate of one phase ([`crate::certify`], [`crate::legendre`], the cascade), a
//! scenario's run ([`crate::scenario::run_verdict`]: its channel and every phase), the
//! sampled channel's exact test ([`crate::sampled::SampledVerdict::run_verdict`]), the
//! lmi-tool node's message and a follower's own check (nodes/src/gains.rs).
//!
//! `Display` gives the one line users read; serde gives the data:
//! `{"verdict": "certified"}` or `{"verdict": "not_certified", "kind": "infeasible",
//! "margin": -1.2e-3, "reason": "LMIs infeasible: …"}` (the reason's fields beside its
//! snake_case `kind`, `phase` / `block` when the refusal is of one, and `reason` the
//! same line as `Display`). Tests match [`Reason`], not the prose.

use std::fmt;

use serde::{Deserialize, Serialize};

use crate::sampled::LawForm;
use crate::sdp::SolverStatus;

/// May this run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "verdict", rename_all = "snake_case")]
pub enum RunVerdict {
    /// Solver `Solved`, margin > 0 and the independent check passed (for every phase and
    /// a channel the certificate covers, where the verdict is a run's).
    Certified,
    /// Anything else; the refusal says which, as data.
    NotCertified(Refusal),
}

impl RunVerdict {
    pub fn is_certified(&self) -> bool {
        matches!(self, RunVerdict::Certified)
    }

    /// The refusal, `None` when certified.
    pub fn refusal(&self) -> Option<&Refusal> {
        match self {
            RunVerdict::Certified => None,
            RunVerdict::NotCertified(r) => Some(r),
        }
    }

    /// The reason's snake_case tag (`""` when certified): what the CertifiedGains
    /// message's `reason_kind` and a campaign row's `refusal` column carry.
    pub fn kind(&self) -> &'static str {
        self.refusal().map_or("", |r| r.reason.kind())
    }

    /// The refusal's one line (`""` when certified): what the CertifiedGains message's
    /// `reason` carries.
    pub fn reason_line(&self) -> String {
        self.refusal().map_or(String::new(), |r| r.to_string())
    }

    /// `Err(refusal)` when not certified.
    pub fn into_result(self) -> Result<(), Refusal> {
        match self {
            RunVerdict::Certified => Ok(()),
            RunVerdict::NotCertified(r) => Err(r),
        }
    }
}

impl From<Reason> for RunVerdict {
    fn from(reason: Reason) -> Self {
        RunVerdict::NotCertified(reason.into())
    }
}

impl From<Refusal> for RunVerdict {
    fn from(r: Refusal) -> Self {
        RunVerdict::NotCertified(r)
    }
}

impl fmt::Display for RunVerdict {
    /// "certified" or "not certified: <refusal>".
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            RunVerdict::Certified => write!(f, "certified"),
            RunVerdict::NotCertified(r) => write!(f, "not certified: {r}"),
        }
    }
}

/// A stretch of a run with its own certificate (`certify::scenario::Phase`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PhaseSpan {
    /// `switching` or `union`.
    pub name: String,
    /// Start and end, s.
    pub from: f64,
    pub to: f64,
}

/// Why not certified: the reason, and where it was found (one phase of the run, one
/// block of a cascade), both as data.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(into = "RefusalRepr", from = "RefusalRepr")]
pub struct Refusal {
    pub reason: Reason,
    /// The phase of the run whose certificate refused (`None`: the whole run, or a
    /// certificate asked for one phase directly).
    pub phase: Option<PhaseSpan>,
    /// The cascade block that refused: its followers, 1-based (docs §14).
    pub block: Option<Vec<usize>>,
}

impl Refusal {
    /// The same refusal, found in `phase` of a run.
    pub fn in_phase(self, name: &str, from: f64, to: f64) -> Self {
        Refusal { phase: Some(PhaseSpan { name: name.into(), from, to }), ..self }
    }

    /// The same refusal, found in the cascade block of `followers` (1-based).
    pub fn in_block(self, followers: Vec<usize>) -> Self {
        Refusal { block: Some(followers), ..self }
    }
}

impl From<Reason> for Refusal {
    fn from(reason: Reason) -> Self {
        Refusal { reason, phase: None, block: None }
    }
}

impl fmt::Display for Refusal {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if let Some(p) = &self.phase {
            write!(f, "{} phase ({} – {} s) not certified: ", p.name, p.from, p.to)?;
        }
        if let Some(b) = &self.block {
            write!(f, "block of followers {b:?}: ")?;
        }
        write!(f, "{}", self.reason)
    }
}

/// The serialised form of a [`Refusal`]: the reason's fields flattened beside its
/// `kind`, and the one line as `reason`.
#[derive(Serialize, Deserialize)]
struct RefusalRepr {
    #[serde(flatten)]
    reason: Reason,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    phase: Option<PhaseSpan>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    block: Option<Vec<usize>>,
    /// The one line (written for readers; ignored when read back: it follows from the rest).
    #[serde(rename = "reason", default)]
    line: String,
}

impl From<Refusal> for RefusalRepr {
    fn from(r: Refusal) -> Self {
        let line = r.to_string();
        RefusalRepr { reason: r.reason, phase: r.phase, block: r.block, line }
    }
}

impl From<RefusalRepr> for Refusal {
    fn from(r: RefusalRepr) -> Self {
        Refusal { reason: r.reason, phase: r.phase, block: r.block }
    }
}

/// Why a run may not go, one variant per refusal the code makes (docs/certification.md
/// §5 and §7 for the certificate's, §14 for the cascade's, §15 for the channel's, §18
/// for the sampled test's). A follower's reasons to pass over one *message* (another
/// law's certificate, a proof that does not verify, …) are not verdicts on the run: the
/// follower keeps waiting; they are counted by `formation_nodes::gains::Cause`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Reason {
    /// `ρ(C_k) = γ·ρ(L1k) ≥ 1`: the neutral difference operator is unstable for
    /// arbitrarily small delays (docs §5); the solver is not run.
    NeutralUnstable { radius: f64 },
    /// The neutral term with an unbounded delay rate and no constant-delay acceleration
    /// term: no delay-derivative-independent functional bounds it (docs §5).
    NeutralUnboundedRate,
    /// Clarabel stopped with another status than `Solved` (after its retries, docs §7).
    SolverStatus { status: SolverStatus },
    /// Solved, but the best margin `t*` is not positive.
    Infeasible { margin: f64 },
    /// The independent eigenvalue check of the solver's matrices failed (docs §7).
    CheckFailed { failure: String },
    /// Every block certified, but the assembled certificate failed the check at every
    /// scaling (docs §14).
    AssembledCheckFailed,
    /// The cascade's block order is broken (a bug, never expected).
    BlockOrder,
    /// The certifier refused the problem itself (too large, bad data): its one line.
    CertificationFailed { error: String },
    /// The modem channel is one the certificate does not describe (docs §15).
    ChannelNotCovered { channel: ChannelGap },
    /// The exact test of the sampled channel says not mean-square stable (docs §18).
    SampledUnstable { law: LawForm, radius: f64 },
    /// The predictor law's own check refuses (it has no eq.-(28) loop, so no LMI;
    /// docs/predictor-law.md §3).
    PredictorRefused { refusal: crate::predictor::PredictorRefusal },
}

impl Reason {
    /// The snake_case tag serde writes as `kind`.
    pub fn kind(&self) -> &'static str {
        match self {
            Reason::NeutralUnstable { .. } => "neutral_unstable",
            Reason::NeutralUnboundedRate => "neutral_unbounded_rate",
            Reason::SolverStatus { .. } => "solver_status",
            Reason::Infeasible { .. } => "infeasible",
            Reason::CheckFailed { .. } => "check_failed",
            Reason::AssembledCheckFailed => "assembled_check_failed",
            Reason::BlockOrder => "block_order",
            Reason::CertificationFailed { .. } => "certification_failed",
            Reason::ChannelNotCovered { .. } => "channel_not_covered",
            Reason::SampledUnstable { .. } => "sampled_unstable",
            Reason::PredictorRefused { .. } => "predictor_refused",
        }
    }
}

impl fmt::Display for Reason {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Reason::NeutralUnstable { radius } => write!(
                f,
                "neutral difference operator unstable: ρ(C_k) = γ·ρ(L1k) = {radius:.3} ≥ 1 (unstable for arbitrarily small delays; reduce γ)"
            ),
            Reason::NeutralUnboundedRate => write!(
                f,
                "neutral term γ·L1·Ė(t−τ) with unbounded delay rate: no delay-derivative-independent functional can bound Ė(t−τ) \
                 (the LMI block of Ė(t−τ) is ⪰ 0, docs §5); use γ = 0, a rate bound r < 1, or a constant-delay acceleration term"
            ),
            Reason::SolverStatus { status } => write!(f, "solver status {status}"),
            Reason::Infeasible { margin } => write!(f, "LMIs infeasible: best margin t* = {margin:.3e} ≤ 0"),
            Reason::CheckFailed { failure } => write!(f, "independent check failed: {failure}"),
            Reason::AssembledCheckFailed => write!(f, "the assembled certificate failed the check for every scaling"),
            Reason::BlockOrder => write!(f, "internal: a link runs against the block order"),
            Reason::CertificationFailed { error } => write!(f, "certification failed: {error}"),
            Reason::ChannelNotCovered { channel } => write!(f, "the modem channel is beyond the certificate: {channel}"),
            Reason::SampledUnstable { law, radius } => write!(
                f,
                "the sampled channel is NOT mean-square stable under the {} law: spectral radius ρ = {radius:.6} ≥ 1 of the second-moment operator (exact test, docs §18)",
                law.name()
            ),
            Reason::PredictorRefused { refusal } => write!(f, "the predictor check refuses: {refusal}"),
        }
    }
}

/// Why a modem channel is beyond the LMI certificate (docs/certification.md §15;
/// [`crate::scenario::channel_refusal`]).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "gap", rename_all = "snake_case")]
pub enum ChannelGap {
    /// ALOHA collisions lose frames at random.
    Aloha,
    /// Gilbert–Elliott losses with this long-run rate.
    GilbertElliott { loss_rate: f64 },
    /// SNR packet errors, with the error rate at `d_max` (m).
    SnrErrors { packet_error: f64, d_max: f64 },
    /// `d_max` (m) beyond the modem's range.
    BeyondRange { d_max: f64, max_range: f64 },
    /// A frame and its propagation over `d_max` outlast the TDMA slot (all s, `d_max` m).
    SlotTooShort { frame: f64, propagation: f64, d_max: f64, slot: f64 },
    /// A sender without a TDMA slot, so its link to `to` is never up.
    NoSlot { vehicle: usize, to: usize },
}

impl fmt::Display for ChannelGap {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ChannelGap::Aloha => write!(
                f,
                "the ALOHA channel loses frames to random collisions, so links switch at random on cycle boundaries: a discrete-time chain the continuous-time Markov certificate does not cover (docs/certification.md §15); use TDMA without losses"
            ),
            ChannelGap::GilbertElliott { loss_rate } => write!(
                f,
                "the Gilbert–Elliott losses (long-run rate {loss_rate:.3}) switch links at random on cycle boundaries: a discrete-time chain the continuous-time Markov certificate does not cover (docs/certification.md §15); remove [channel.modem.loss]"
            ),
            ChannelGap::SnrErrors { packet_error, d_max } => write!(
                f,
                "SNR packet errors lose frames at random (PER {packet_error:.3e} at d_max = {d_max:.0} m): links switch on cycle boundaries, which the certificate does not cover (docs/certification.md §15)"
            ),
            ChannelGap::BeyondRange { d_max, max_range } => write!(
                f,
                "d_max = {d_max:.0} m (formation size + channel.modem.separation_margin) exceeds max_range = {max_range} m: links beyond range are down"
            ),
            ChannelGap::SlotTooShort { frame, propagation, d_max, slot } => write!(
                f,
                "a frame ({frame:.3} s) and its propagation over d_max = {d_max:.0} m ({propagation:.3} s) outlast the {slot} s slot: it may meet the next sender's frame; lengthen channel.modem.mac.slot to at least {:.3} s",
                frame + propagation
            ),
            ChannelGap::NoSlot { vehicle, to } => write!(
                f,
                "vehicle {vehicle} has no TDMA slot (channel.modem.mac.order), so its link to {to} is never up; give it a slot or drop the link"
            ),
        }
    }
}

/// The verdict of one solve, shared by every functional (docs §7): certified only when
/// the solver says `Solved`, the margin `t*` is positive (NaN is not) and the
/// independent check passed, in that order of blame.
pub fn of_solve(status: SolverStatus, margin: f64, check: &crate::CheckReport) -> RunVerdict {
    if status != SolverStatus::Solved {
        Reason::SolverStatus { status }.into()
    } else if !(margin > 0.0) {
        Reason::Infeasible { margin }.into()
    } else if !check.passed {
        Reason::CheckFailed { failure: check.failure.clone().unwrap_or_default() }.into()
    } else {
        RunVerdict::Certified
    }
}

/// The refusals decided before solving, shared by every functional (docs §5): the
/// neutral difference operator unstable (`radius` = max ρ(C_k) ≥ 1), or a neutral term
/// (`neutral`) that the functional cannot bound (`bounded` false: no `v̇(t−τ)` block).
pub fn before_solve(radius: f64, neutral: bool, bounded: bool) -> Option<Reason> {
    if radius >= 1.0 {
        Some(Reason::NeutralUnstable { radius })
    } else if neutral && !bounded {
        Some(Reason::NeutralUnboundedRate)
    } else {
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn refusal() -> Refusal {
        Refusal::from(Reason::Infeasible { margin: -1.5e-3 }).in_phase("union", 800.0, 1000.0)
    }

    #[test]
    fn a_refusal_is_data_with_its_line_beside_it() {
        let v = RunVerdict::NotCertified(refusal());
        let json = serde_json::to_value(&v).unwrap();
        assert_eq!(json["verdict"], "not_certified");
        assert_eq!(json["kind"], "infeasible");
        assert_eq!(json["margin"], -1.5e-3);
        assert_eq!(json["phase"]["name"], "union");
        assert_eq!(
            json["reason"],
            "union phase (800 – 1000 s) not certified: LMIs infeasible: best margin t* = -1.500e-3 ≤ 0"
        );
        assert!(json.get("block").is_none());
        let back: RunVerdict = serde_json::from_value(json).unwrap();
        assert_eq!(back, v);
        assert_eq!(serde_json::to_value(RunVerdict::Certified).unwrap(), serde_json::json!({"verdict": "certified"}));
        let back: RunVerdict = serde_json::from_str(r#"{"verdict": "certified"}"#).unwrap();
        assert_eq!(back, RunVerdict::Certified);
    }

    #[test]
    fn the_kind_is_serdes_tag_for_every_reason() {
        let reasons = [
            Reason::NeutralUnstable { radius: 1.2 },
            Reason::NeutralUnboundedRate,
            Reason::SolverStatus { status: SolverStatus::MaxIterations },
            Reason::Infeasible { margin: -1.0 },
            Reason::CheckFailed { failure: "λ".into() },
            Reason::AssembledCheckFailed,
            Reason::BlockOrder,
            Reason::CertificationFailed { error: "too large".into() },
            Reason::ChannelNotCovered { channel: ChannelGap::NoSlot { vehicle: 4, to: 3 } },
            Reason::SampledUnstable { law: LawForm::Baseline, radius: 1.01 },
        ];
        for r in reasons {
            let v = RunVerdict::from(r.clone());
            let json = serde_json::to_value(&v).unwrap();
            assert_eq!(json["kind"], r.kind(), "{json}");
            assert_eq!(v.kind(), r.kind());
            assert_eq!(json["reason"], r.to_string());
            assert!(!r.to_string().contains('\n'), "{r}");
            assert_eq!(serde_json::from_value::<RunVerdict>(json).unwrap(), v);
        }
    }

    #[test]
    fn each_line_reads_as_before() {
        // The wording users saw before the enum (crates/certify lib.rs, cascade.rs,
        // scenario.rs channel_refusal, nodes gains.rs).
        assert_eq!(
            Reason::SolverStatus { status: SolverStatus::AlmostSolved }.to_string(),
            "solver status AlmostSolved"
        );
        assert_eq!(
            Reason::CheckFailed { failure: "λ_max(Phi1) = 1e-3 > -1e-9".into() }.to_string(),
            "independent check failed: λ_max(Phi1) = 1e-3 > -1e-9"
        );
        assert_eq!(
            Refusal::from(Reason::SolverStatus { status: SolverStatus::MaxIterations })
                .in_block(vec![1, 2])
                .to_string(),
            "block of followers [1, 2]: solver status MaxIterations"
        );
        assert_eq!(
            Reason::NeutralUnstable { radius: 1.2 }.to_string(),
            "neutral difference operator unstable: ρ(C_k) = γ·ρ(L1k) = 1.200 ≥ 1 (unstable for arbitrarily small delays; reduce γ)"
        );
        let slot = ChannelGap::SlotTooShort { frame: 0.64, propagation: 1.0, d_max: 1500.0, slot: 1.5 };
        assert_eq!(
            slot.to_string(),
            "a frame (0.640 s) and its propagation over d_max = 1500 m (1.000 s) outlast the 1.5 s slot: it may meet the next sender's frame; lengthen channel.modem.mac.slot to at least 1.640 s"
        );
        assert_eq!(RunVerdict::Certified.to_string(), "certified");
        assert_eq!(RunVerdict::Certified.kind(), "");
    }
}
