//! A follower's gains from /formation/certified_gains, trusted only as far as it can
//! check them (docs/distributed.md, "Followers and certified gains";
//! docs/certification.md §13).
//!
//! Policy, for each message taken from the latched topic while the follower waits:
//! - a message names its law (`law`): one for another law than the follower runs is not
//!   its certificate (the lmi-tool node publishes one per law of the scenario's
//!   `run.controllers`, docs/distributed.md): counted as [`Cause::OtherLaw`], logged once
//!   in one line naming both laws, and the follower keeps waiting for its own law's;
//! - `certified = true`: used only if its gains are finite (α, β > 0, γ ≥ 0), are the
//!   follower's scenario's gains (what the lmi-tool certifies; followers with mixed
//!   gains would be a system no certificate covers), and its proof verifies ([`certify::proof::verify`]) for the follower's *own* scenario
//!   problem; otherwise rejected, counted by cause, logged (rate-limited), and the
//!   follower keeps waiting;
//! - `certified = false`: the follower certifies its own scenario's gains itself (once,
//!   ≈ 0.1 s) and stops (exit 5) only if that also says not certified; otherwise the
//!   message contradicts its own check and is rejected like a bad proof.
//!
//! A stray or forged message can therefore neither make a follower move with
//! unproven gains nor stop it; at worst the follower waits out its start-up timeout.
//! The reader keeps [`READER_DEPTH`] samples, so a forged latched sample that arrives
//! together with the genuine one (a late joiner receives both writers' samples at
//! once) does not push the genuine one out before it is read.

use std::time::{Duration, Instant};

use anyhow::Result;
use formation::control::{ControlLaw, Gains};
use formation::scenario::Scenario;
use ros2_client::qos::History;
use ros2_client::ParameterValue;

use crate::counts::{self, CauseCounts};
use crate::msg::CertifiedGains;
use crate::ros::{self, log, RosNode, Waiter};
use crate::{exit, names};

/// Samples the follower's reader of /formation/certified_gains keeps between takes.
pub const READER_DEPTH: usize = 16;

/// Why a message was not used (counted per cause).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Cause {
    /// A certificate for another follower law than the one this follower runs (or a law
    /// name this build does not know).
    OtherLaw,
    /// Gains NaN, infinite, or not positive where the law needs it.
    BadGains,
    /// Other gains than the follower's scenario's: the lmi-tool certifies the scenario's
    /// gains, and a follower stepping with other gains than the rest would make the
    /// formation heterogeneous, which no certificate covers (even if each set had a proof).
    OtherGains,
    /// `certified = true` without a proof (`proof_version = 0`) or with an unreadable one.
    NoProof,
    /// The proof does not verify for this follower's scenario.
    ProofFailed,
    /// `certified = false`, but the follower's own certification says certified.
    ContradictsOwnCheck,
    /// The sample could not be decoded.
    Undecodable,
}

impl Cause {
    pub const ALL: [Cause; 7] = [
        Cause::OtherLaw,
        Cause::BadGains,
        Cause::OtherGains,
        Cause::NoProof,
        Cause::ProofFailed,
        Cause::ContradictsOwnCheck,
        Cause::Undecodable,
    ];

    pub fn name(self) -> &'static str {
        counts::Cause::describe(self)
    }
}

impl counts::Cause for Cause {
    const ALL: &'static [Self] = &Cause::ALL;
    fn describe(self) -> &'static str {
        match self {
            Cause::OtherLaw => "other law",
            Cause::BadGains => "bad gains",
            Cause::OtherGains => "not the scenario's gains",
            Cause::NoProof => "no proof",
            Cause::ProofFailed => "proof failed",
            Cause::ContradictsOwnCheck => "contradicts own check",
            Cause::Undecodable => "undecodable",
        }
    }
}

/// What to do with one message.
#[derive(Clone, Debug, PartialEq)]
pub enum Judgement {
    /// Verified: move with these gains. The text says what was checked.
    Use(Gains, String),
    /// Not used; keep waiting.
    Reject(Cause, String),
    /// Not certified, and the follower's own certification agrees: do not move. `line`
    /// says what the message and the own check said; `kind` is the own check's verdict
    /// as data (`certify::Reason::kind`, e.g. `neutral_unstable`; empty when this build
    /// has no certifier and believes the message).
    NotCertified { line: String, kind: &'static str },
}

/// The follower's own check: `Ok` certified, `Err((line, kind))` not, with the verdict's
/// one line and its kind (`certify::Reason::kind`; empty without the certifier).
type OwnCheck = std::result::Result<(), (String, &'static str)>;

/// A verdict as an [`OwnCheck`].
#[cfg(feature = "lmi")]
fn own_check(v: certify::RunVerdict) -> OwnCheck {
    v.into_result().map_err(|r| (r.to_string(), r.reason.kind()))
}

/// The follower's side of the certificate: its own problem and options (from its
/// scenario file), its own verdict (computed on first need) and the rejection counts.
pub struct Gate {
    /// The law this follower runs: only a certificate of its closed loop is used.
    law: ControlLaw,
    #[cfg(feature = "lmi")]
    problem: certify::CertifyProblem,
    #[cfg(feature = "lmi")]
    opts: certify::Options,
    /// The scenario, for the fixed-union phase the proof does not cover.
    #[cfg(feature = "lmi")]
    scenario: Scenario,
    own_verdict: Option<OwnCheck>,
    #[cfg(feature = "lmi")]
    union_verdict: Option<OwnCheck>,
    scenario_gains: Gains,
    rejected: CauseCounts<Cause>,
}

fn usable(g: Gains) -> bool {
    g.alpha.is_finite() && g.alpha > 0.0 && g.beta.is_finite() && g.beta > 0.0 && g.gamma.is_finite() && g.gamma >= 0.0
}

impl Gate {
    pub fn new(scenario: &Scenario, law: ControlLaw) -> Self {
        Gate {
            law,
            #[cfg(feature = "lmi")]
            problem: certify::scenario::problem(scenario, law),
            #[cfg(feature = "lmi")]
            opts: certify::scenario::options(scenario, certify::Options::default()),
            #[cfg(feature = "lmi")]
            scenario: scenario.clone(),
            own_verdict: None,
            #[cfg(feature = "lmi")]
            union_verdict: None,
            scenario_gains: scenario.gains,
            rejected: CauseCounts::default(),
        }
    }

    /// Judges one message (module docs).
    pub fn judge(&mut self, m: &CertifiedGains) -> Judgement {
        let g = Gains { alpha: m.alpha, beta: m.beta, gamma: m.gamma };
        // First: a verdict on another law's closed loop says nothing about this one's,
        // neither a certificate nor a refusal.
        match m.law.parse::<ControlLaw>() {
            Ok(law) if law == self.law => {}
            Ok(law) => {
                return self.reject(
                    Cause::OtherLaw,
                    format!(
                        "the certificate is for the {law} law, this follower runs the {} law: list {} in the scenario's run.controllers (the lmi-tool certifies each) or run --controller {law}",
                        self.law, self.law
                    ),
                )
            }
            Err(e) => return self.reject(Cause::OtherLaw, format!("the certificate names no law this build runs: {e}")),
        }
        if !m.certified {
            return match self.own_verdict() {
                Ok(()) => self.reject(
                    Cause::ContradictsOwnCheck,
                    format!(
                        "a message says the gains α={} β={} γ={} are NOT certified ({}), but this follower's own certification of its scenario's gains α={} β={} γ={} says certified",
                        g.alpha, g.beta, g.gamma, m.reason, self.scenario_gains.alpha, self.scenario_gains.beta, self.scenario_gains.gamma
                    ),
                ),
                Err((own, kind)) => Judgement::NotCertified {
                    line: format!(
                        "the gains α={} β={} γ={} are NOT certified ({}); this follower's own check agrees ({own})",
                        g.alpha, g.beta, g.gamma, m.reason
                    ),
                    kind,
                },
            };
        }
        if !usable(g) {
            return self.reject(
                Cause::BadGains,
                format!(
                    "gains α={} β={} γ={}: α and β must be finite and > 0, γ finite and ≥ 0",
                    g.alpha, g.beta, g.gamma
                ),
            );
        }
        if g != self.scenario_gains {
            let s = self.scenario_gains;
            return self.reject(
                Cause::OtherGains,
                format!(
                    "gains α={} β={} γ={} are not this scenario's α={} β={} γ={}: every follower must step with the same certified gains",
                    g.alpha, g.beta, g.gamma, s.alpha, s.beta, s.gamma
                ),
            );
        }
        self.check_proof(m, g)
    }

    #[cfg(feature = "lmi")]
    fn check_proof(&mut self, m: &CertifiedGains, g: Gains) -> Judgement {
        let proof = match proof_of(m) {
            Ok(p) => p,
            Err(why) => {
                return self.reject(Cause::NoProof, format!("gains α={} β={} γ={}: {why}", g.alpha, g.beta, g.gamma))
            }
        };
        // The closed loop of the law this follower runs, with the received gains.
        let cg = certify::scenario::law_gains(self.law, &g);
        match certify::proof::verify(&self.problem, &self.opts, self.law, cg, &proof) {
            Ok(_) if self.union_verdict().is_err() => {
                let (why, kind) = self.union_verdict().err().unwrap_or_default();
                Judgement::NotCertified {
                    line: format!(
                        "the proof verifies for the switching phase, but this follower's own check of the rest of the run says: {why}"
                    ),
                    kind,
                }
            }
            Ok(v) => Judgement::Use(
                g,
                format!(
                    "proof verified for this scenario in {:.1} ms ({} {} LMIs, {} scalars; max λ(Φ) = {:.3e}, min λ(P) = {:.3e})",
                    v.seconds * 1e3,
                    m.variant,
                    m.lmi_form,
                    proof.witness.len(),
                    v.report.max_eig_phi,
                    v.report.min_eig_p
                ),
            ),
            Err(e) => self.reject(
                Cause::ProofFailed,
                format!("gains α={} β={} γ={}: the proof does not verify: {e}", g.alpha, g.beta, g.gamma),
            ),
        }
    }

    #[cfg(not(feature = "lmi"))]
    fn check_proof(&mut self, _m: &CertifiedGains, g: Gains) -> Judgement {
        self.reject(
            Cause::NoProof,
            format!(
                "gains α={} β={} γ={}: built without the `lmi` feature, this node cannot verify proofs; build with default features or pass --allow-uncertified",
                g.alpha, g.beta, g.gamma
            ),
        )
    }

    /// The follower's own verdict on its scenario's gains, computed once.
    fn own_verdict(&mut self) -> OwnCheck {
        if self.own_verdict.is_none() {
            self.own_verdict = Some(self.certify_own());
        }
        self.own_verdict.clone().unwrap_or(Ok(()))
    }

    /// The fixed-union phase (after the switching), computed once.
    #[cfg(feature = "lmi")]
    fn union_verdict(&mut self) -> OwnCheck {
        if self.union_verdict.is_none() {
            let v = certify::scenario::beyond_proof_verdict(&self.scenario, &self.problem, certify::Options::default());
            self.union_verdict = Some(own_check(v));
        }
        self.union_verdict.clone().unwrap_or(Ok(()))
    }

    #[cfg(feature = "lmi")]
    fn certify_own(&mut self) -> OwnCheck {
        let v = match certify::certify(&self.problem, &self.opts) {
            Ok(c) => c.verdict,
            Err(e) => certify::Reason::CertificationFailed { error: e.to_string() }.into(),
        };
        match v {
            certify::RunVerdict::Certified => self.union_verdict(),
            certify::RunVerdict::NotCertified(r) => Err((format!("not certified: {r}"), r.reason.kind())),
        }
    }

    /// Without the certifier the follower cannot tell: it believes the refusal (the
    /// behaviour before proofs; a forged refusal can then stop it).
    #[cfg(not(feature = "lmi"))]
    fn certify_own(&mut self) -> OwnCheck {
        Err(("built without the `lmi` feature: own check not available".into(), ""))
    }

    fn reject(&mut self, cause: Cause, why: String) -> Judgement {
        self.count(cause);
        Judgement::Reject(cause, why)
    }

    fn count(&mut self, cause: Cause) {
        self.rejected.count(cause);
    }

    /// How many messages were rejected for `cause`.
    pub fn rejected(&self, cause: Cause) -> u64 {
        self.rejected.get(cause)
    }

    /// "rejected 3 messages (bad gains 1, proof failed 2)", or "" when none was.
    pub fn summary(&self) -> String {
        let total = self.rejected.total();
        if total == 0 {
            return String::new();
        }
        let parts: Vec<String> = self.rejected.nonzero().map(|(c, n)| format!("{} {n}", c.name())).collect();
        format!("rejected {total} message{} ({})", if total == 1 { "" } else { "s" }, parts.join(", "))
    }
}

/// The proof carried by a message.
#[cfg(feature = "lmi")]
pub fn proof_of(m: &CertifiedGains) -> std::result::Result<certify::proof::Proof, String> {
    use certify::proof::{parse_form, parse_variant};
    use certify::DelayRate;
    if m.proof_version == 0 {
        return Err("certified = true but no proof (proof_version 0)".into());
    }
    // Bounded before anything is copied; verify compares them with the layout.
    if m.witness.len() > certify::proof::MAX_WITNESS_SCALARS
        || m.witness_layout.len() > certify::proof::MAX_LAYOUT_CHARS
    {
        return Err(format!(
            "proof of {} scalars and a layout of {} bytes: too large (at most {} and {})",
            m.witness.len(),
            m.witness_layout.len(),
            certify::proof::MAX_WITNESS_SCALARS,
            certify::proof::MAX_LAYOUT_CHARS
        ));
    }
    let clip = |s: &str| s.chars().take(40).collect::<String>();
    let variant = parse_variant(&m.variant).ok_or_else(|| format!("unknown variant {:?}", clip(&m.variant)))?;
    let form = parse_form(&m.lmi_form).ok_or_else(|| format!("unknown lmi_form {:?}", clip(&m.lmi_form)))?;
    let law = m.law.parse().map_err(|e| format!("{e}"))?;
    Ok(certify::proof::Proof {
        version: m.proof_version,
        law,
        variant,
        form,
        acceleration_constant_delay: m.acceleration_constant_delay,
        h_d: m.h_d,
        r: if m.rate_bounded { DelayRate::Bounded(m.r) } else { DelayRate::Unbounded },
        modes: m.modes as usize,
        layout: m.witness_layout.clone(),
        witness: m.witness.clone(),
        // 0 on the wire = none; anything else is checked by `verify` (0 < s ≤ 1).
        cascade_scaling: (m.cascade_scaling != 0.0).then_some(m.cascade_scaling),
    })
}

/// Writes a proof into a message (the lmi-tool node's side of [`proof_of`]).
/// What the lmi-tool node publishes for a scenario: its certificate of the scenario's
/// gains under `variant`, stamped `stamp`, with the proof when certified (also returned,
/// for the node's log). The one place this message is built.
#[cfg(feature = "lmi")]
pub fn certificate_message(
    scenario: &Scenario,
    law: ControlLaw,
    variant: certify::Variant,
    stamp: crate::msg::Time,
) -> (CertifiedGains, Option<certify::proof::Proof>) {
    let problem = certify::scenario::problem(scenario, law);
    let opts = certify::scenario::options(scenario, certify::Options { variant, ..certify::Options::default() });
    let (mut verdict, margin, mut proof) = match certify::proof::certify_with_proof(&problem, &opts, law) {
        Ok((c, proof)) => {
            let proof = proof.filter(|_| c.is_certified());
            (c.verdict, c.margin, proof)
        }
        Err(e) => (certify::Reason::CertificationFailed { error: e.to_string() }.into(), f64::NAN, None),
    };
    // The proof covers the switching phase; the channel and the fixed union after it are
    // certified here (and by every follower itself), and the gains are certified only if
    // all are.
    if verdict.is_certified() && matches!(variant, certify::Variant::Markov | certify::Variant::Common) {
        let beyond = certify::scenario::beyond_proof_verdict(scenario, &problem, certify::Options::default());
        if !beyond.is_certified() {
            (verdict, proof) = (beyond, None);
        }
    }
    let (r, rate_bounded) = match problem.r {
        certify::DelayRate::Bounded(r) => (r, true),
        certify::DelayRate::Unbounded => (f64::NAN, false),
    };
    let mut m = CertifiedGains {
        header: crate::msg::Header { stamp, frame_id: String::new() },
        law: law.to_string(),
        // The scenario's gains (what the followers step with and compare); the
        // certificate is of the law's closed loop of them (the baseline ignores γ).
        alpha: scenario.gains.alpha,
        beta: scenario.gains.beta,
        gamma: scenario.gains.gamma,
        h_d: problem.h_d,
        r,
        rate_bounded,
        margin,
        topology_set: scenario.name.clone(),
        modes: problem.modes.len() as u32,
        variant: certify::proof::variant_name(variant),
        certified: verdict.is_certified(),
        reason: verdict.reason_line(),
        reason_kind: verdict.kind().into(),
        proof_version: 0,
        lmi_form: certify::proof::form_name(opts.form).into(),
        acceleration_constant_delay: opts.neutral_constant_delay,
        witness_layout: String::new(),
        cascade_scaling: 0.0,
        witness: Vec::new(),
    };
    if let Some(p) = &proof {
        set_proof(&mut m, p);
    }
    (m, proof)
}

#[cfg(feature = "lmi")]
pub fn set_proof(m: &mut CertifiedGains, p: &certify::proof::Proof) {
    m.law = p.law.to_string();
    m.proof_version = p.version;
    m.variant = certify::proof::variant_name(p.variant);
    m.lmi_form = certify::proof::form_name(p.form).into();
    m.acceleration_constant_delay = p.acceleration_constant_delay;
    m.witness_layout = p.layout.clone();
    m.cascade_scaling = p.cascade_scaling.unwrap_or(0.0);
    m.witness = p.witness.clone();
}

/// Logs the first few rejections of each cause, then every 100th.
fn should_log(count: u64) -> bool {
    count <= 3 || count.rem_euclid(100) == 0
}

/// Waits up to `startup_timeout` s on /formation/certified_gains for gains this
/// follower can verify (module docs). `Ok(Ok(gains))`: move with them (the `gains`
/// and `gains_certified` parameters are set); `Ok(Err(code))`: exit with `code`
/// (5 not certified, 4 nothing usable in time).
pub fn await_certified_gains(
    node: &mut RosNode,
    scenario: &Scenario,
    law: ControlLaw,
    startup_timeout: f64,
    me: &str,
) -> Result<std::result::Result<Gains, u8>> {
    let qos = ros::latched_qos().history(History::KeepLast { depth: READER_DEPTH });
    let mut sub = node.subscription::<CertifiedGains>(names::CERTIFIED_GAINS, qos)?;
    let mut waiter = Waiter::new()?;
    waiter.register(&mut sub, 0)?;
    let mut gate = Gate::new(scenario, law);
    log(
        me,
        &format!(
            "waiting for certified gains of the {law} law on {} (latched); each proof is re-checked",
            names::CERTIFIED_GAINS
        ),
    );
    // Clamped (a year) so that no timeout value can overflow the clock; callers check > 0.
    let wait =
        Duration::try_from_secs_f64(startup_timeout).unwrap_or(Duration::MAX).min(Duration::from_secs(365 * 86_400));
    let started = Instant::now();
    let deadline = started + wait;
    let mut stall = crate::stall::StallReport::new(Duration::ZERO);
    loop {
        loop {
            let m = match sub.take() {
                Ok(Some((m, _))) => m,
                Ok(None) => break,
                Err(e) => {
                    gate.count(Cause::Undecodable);
                    if should_log(gate.rejected(Cause::Undecodable)) {
                        log(me, &format!("rejected an undecodable message on {}: {e:?}", names::CERTIFIED_GAINS));
                    }
                    break;
                }
            };
            waiter.progress();
            match gate.judge(&m) {
                Judgement::Use(g, how) => {
                    let rejected = gate.summary();
                    let rejected = if rejected.is_empty() { String::new() } else { format!("; {rejected}") };
                    log(
                        me,
                        &format!(
                            "certified gains α={} β={} γ={} (h_d = {} s, margin {:.3e}, topology set {:?}): {how}{rejected}",
                            g.alpha, g.beta, g.gamma, m.h_d, m.margin, m.topology_set
                        ),
                    );
                    node.set_parameter("gains", ParameterValue::DoubleArray(vec![g.alpha, g.beta, g.gamma]));
                    node.set_parameter("gains_certified", ParameterValue::Boolean(true));
                    return Ok(Ok(g));
                }
                Judgement::Reject(cause, why) => {
                    let n = gate.rejected(cause);
                    // Another law's certificate is expected when the scenario runs several
                    // laws: said once, not as an alarm.
                    if cause == Cause::OtherLaw {
                        if n == 1 {
                            log(me, &format!("not this follower's certificate on {}: {why}", names::CERTIFIED_GAINS));
                        }
                    } else if should_log(n) {
                        log(
                            me,
                            &format!(
                                "rejected a message on {} ({}, {n} so far): {why}; still waiting",
                                names::CERTIFIED_GAINS,
                                cause.name()
                            ),
                        );
                    }
                }
                Judgement::NotCertified { line, .. } => {
                    log(me, &format!("{line}; not moving. Pass --allow-uncertified to run anyway"));
                    return Ok(Err(exit::NOT_CERTIFIED));
                }
            }
        }
        if let Some(waiting) = stall.due(started.elapsed()) {
            let rejected = gate.summary();
            let heard = if rejected.is_empty() {
                "nothing received yet".to_string()
            } else {
                format!("nothing usable yet ({rejected})")
            };
            log(
                me,
                &format!(
                    "still waiting for certified gains on {} after {:.0} s: {heard}; is /{} running on this domain (it certifies in seconds)? In a secured run the participants authenticate first. Gives up after {startup_timeout:.0} s",
                    names::CERTIFIED_GAINS,
                    waiting.as_secs_f64(),
                    names::LMI_NODE,
                ),
            );
        }
        if Instant::now() >= deadline {
            let rejected = gate.summary();
            let rejected = if rejected.is_empty() { String::new() } else { format!(" ({rejected})") };
            log(
                me,
                &format!(
                    "no certified gains of the {law} law on {} from /{} within {startup_timeout:.1} s{rejected}: is lmi-tool-node running on the same domain with the same scenario, and does its run.controllers list {law}?",
                    names::CERTIFIED_GAINS,
                    names::LMI_NODE,
                ),
            );
            return Ok(Err(exit::TIMEOUT));
        }
        waiter.idle(deadline);
    }
}

#[cfg(all(test, feature = "lmi"))]
mod tests {
    use super::*;
    use std::path::Path;

    fn scenario(name: &str) -> Scenario {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios").join(name);
        formation::files::load_scenario(&root).unwrap()
    }

    /// The message the lmi-tool node publishes for `s` (its certify + set_proof path).
    fn genuine(s: &Scenario) -> CertifiedGains {
        genuine_for(s, ControlLaw::Pd)
    }

    fn genuine_for(s: &Scenario, law: ControlLaw) -> CertifiedGains {
        let (m, proof) = certificate_message(s, law, certify::Variant::Markov, crate::msg::Time::default());
        assert!(m.certified && proof.is_some(), "{law}: {}", m.reason);
        m
    }

    #[test]
    fn a_certificate_of_another_law_is_refused_in_one_line_naming_both() {
        let s = scenario("paper.toml");
        let pd = genuine(&s);
        assert_eq!(pd.law, "pd");
        let mut gate = Gate::new(&s, ControlLaw::Baseline);
        let Judgement::Reject(Cause::OtherLaw, why) = gate.judge(&pd) else { panic!("{:?}", gate.judge(&pd)) };
        assert!(!why.contains('\n') && why.contains("pd law") && why.contains("baseline law"), "{why}");
        // Neither does another law's refusal stop it.
        let refusal = CertifiedGains { reason: "not certified".into(), ..blank(s.gains, false) };
        assert!(matches!(gate.judge(&refusal), Judgement::Reject(Cause::OtherLaw, _)));
        // A law this build does not know.
        let unknown = CertifiedGains { law: "lqr".into(), ..pd.clone() };
        assert!(matches!(gate.judge(&unknown), Judgement::Reject(Cause::OtherLaw, _)));
        // The PD proof relabelled for the baseline: checked against the baseline's own
        // closed loop (no γ term), where it is no proof.
        let relabelled = CertifiedGains { law: "baseline".into(), ..pd.clone() };
        assert!(matches!(gate.judge(&relabelled), Judgement::Reject(Cause::ProofFailed, _)));
        assert_eq!(gate.rejected(Cause::OtherLaw), 3);
        // And the PD follower takes it.
        assert!(matches!(Gate::new(&s, ControlLaw::Pd).judge(&pd), Judgement::Use(..)));
    }

    fn blank(g: Gains, certified: bool) -> CertifiedGains {
        CertifiedGains {
            header: crate::msg::Header { stamp: crate::msg::Time::default(), frame_id: String::new() },
            law: "pd".into(),
            alpha: g.alpha,
            beta: g.beta,
            gamma: g.gamma,
            h_d: 0.0,
            r: 0.0,
            rate_bounded: false,
            margin: 0.0,
            topology_set: String::new(),
            modes: 0,
            variant: String::new(),
            certified,
            reason: String::new(),
            reason_kind: String::new(),
            proof_version: 0,
            lmi_form: String::new(),
            acceleration_constant_delay: false,
            witness_layout: String::new(),
            cascade_scaling: 0.0,
            witness: Vec::new(),
        }
    }

    #[test]
    fn followers_of_larger_formations_verify_the_cascade_proof() {
        // Both phases are certified by the cascade (docs/certification.md §14); the proof
        // is in scaled coordinates and each follower re-checks it with its own levels.
        for name in ["random-tree-8.toml", "tree-16.toml"] {
            let s = scenario(name);
            let m = genuine(&s);
            assert!(m.cascade_scaling > 0.0 && m.cascade_scaling <= 0.1, "{name}: {}", m.cascade_scaling);
            let mut gate = Gate::new(&s, ControlLaw::Pd);
            assert!(matches!(gate.judge(&m), Judgement::Use(..)), "{name}: {:?}", gate.judge(&m));
            // A scaling the proof was not made for fails the follower's check.
            let wrong = CertifiedGains { cascade_scaling: 1.0, ..m.clone() };
            assert!(matches!(gate.judge(&wrong), Judgement::Reject(Cause::ProofFailed, _)));
            let p = certify::scenario::problem(&s, ControlLaw::Pd);
            assert_eq!(
                certify::scenario::beyond_proof_verdict(&s, &p, certify::Options::default()),
                certify::RunVerdict::Certified
            );
        }
    }

    #[test]
    fn the_genuine_message_is_used_and_forgeries_are_counted() {
        let s = scenario("paper.toml");
        let mut gate = Gate::new(&s, ControlLaw::Pd);
        let real = genuine(&s);
        let forged = CertifiedGains { alpha: 1e6, ..real.clone() };
        assert!(matches!(gate.judge(&forged), Judgement::Reject(Cause::OtherGains, _)));
        let bare = blank(s.gains, true);
        assert!(matches!(gate.judge(&bare), Judgement::Reject(Cause::NoProof, _)));
        // The scenario's gains with a genuine proof's numbers tampered: the proof fails.
        let mut tampered = real.clone();
        tampered.witness[0] = -tampered.witness[0] - 1.0;
        assert!(matches!(gate.judge(&tampered), Judgement::Reject(Cause::ProofFailed, _)));
        // A genuine proof of *other* certified gains (a replay from another formation):
        // each set alone is stable, but followers with mixed gains are covered by none.
        let mut other = s.clone();
        other.gains.alpha *= 0.9;
        let replay = genuine(&other);
        assert!(matches!(gate.judge(&replay), Judgement::Reject(Cause::OtherGains, _)));
        let nan = CertifiedGains { alpha: f64::NAN, ..real.clone() };
        assert!(matches!(gate.judge(&nan), Judgement::Reject(Cause::BadGains, _)));
        let garbage = CertifiedGains { witness: vec![1.0; 10_000], ..real.clone() };
        assert!(matches!(gate.judge(&garbage), Judgement::Reject(Cause::ProofFailed, _)));
        // A refusal of gains the follower itself certifies is not believed.
        let refusal = CertifiedGains { reason: "forged".into(), ..blank(s.gains, false) };
        assert!(matches!(gate.judge(&refusal), Judgement::Reject(Cause::ContradictsOwnCheck, _)));
        match gate.judge(&real) {
            Judgement::Use(g, _) => assert_eq!(g, s.gains),
            other => panic!("{other:?}"),
        }
        assert_eq!(
            gate.summary(),
            "rejected 7 messages (bad gains 1, not the scenario's gains 2, no proof 1, proof failed 2, contradicts own check 1)"
        );
    }

    #[test]
    fn a_refusal_stops_the_follower_only_if_its_own_check_agrees() {
        let mut s = scenario("paper.toml");
        s.gains.gamma = 2.0; // γ·ρ(L1) ≥ 1: refused before solving
        let mut gate = Gate::new(&s, ControlLaw::Pd);
        let refusal = blank(s.gains, false);
        let judged = gate.judge(&refusal);
        assert!(matches!(judged, Judgement::NotCertified { kind: "neutral_unstable", .. }), "{judged:?}");
        // The lmi-tool node's message says the same, as data beside the line.
        let (m, proof) = certificate_message(&s, ControlLaw::Pd, certify::Variant::Markov, crate::msg::Time::default());
        assert!(!m.certified && proof.is_none());
        assert_eq!(m.reason_kind, "neutral_unstable", "{}", m.reason);
        assert!(m.reason.starts_with("neutral difference operator unstable"), "{}", m.reason);
    }

    #[test]
    fn the_playout_scenario_proof_round_trips_through_the_message() {
        let s = scenario("paper-playout.toml");
        let real = genuine(&s);
        assert!(real.acceleration_constant_delay && !real.rate_bounded);
        assert!(matches!(Gate::new(&s, ControlLaw::Pd).judge(&real), Judgement::Use(..)));
        // …and is no proof for the paper scenario (rate bound and playout differ).
        let paper = scenario("paper.toml");
        assert!(matches!(Gate::new(&paper, ControlLaw::Pd).judge(&real), Judgement::Reject(Cause::ProofFailed, _)));
    }
}
