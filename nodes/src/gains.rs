//! A follower's gains from /formation/certified_gains, trusted only as far as it can
//! check them (docs/distributed.md, "Followers and certified gains";
//! docs/certification.md §13).
//!
//! Policy, for each message taken from the latched topic while the follower waits:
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
use formation::control::Gains;
use formation::scenario::Scenario;
use ros2_client::qos::History;
use ros2_client::ParameterValue;

use crate::msg::CertifiedGains;
use crate::ros::{self, log, RosNode, Waiter};
use crate::{exit, names};

/// Samples the follower's reader of /formation/certified_gains keeps between takes.
pub const READER_DEPTH: usize = 16;

/// Why a message was not used (counted per cause).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Cause {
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
    pub const ALL: [Cause; 6] = [
        Cause::BadGains,
        Cause::OtherGains,
        Cause::NoProof,
        Cause::ProofFailed,
        Cause::ContradictsOwnCheck,
        Cause::Undecodable,
    ];

    pub fn name(self) -> &'static str {
        match self {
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
    /// Not certified, and the follower's own certification agrees: do not move.
    NotCertified(String),
}

/// The follower's side of the certificate: its own problem and options (from its
/// scenario file), its own verdict (computed on first need) and the rejection counts.
pub struct Gate {
    #[cfg(feature = "lmi")]
    problem: certify::CertifyProblem,
    #[cfg(feature = "lmi")]
    opts: certify::Options,
    /// The scenario, for the fixed-union phase the proof does not cover.
    #[cfg(feature = "lmi")]
    scenario: Scenario,
    own_verdict: Option<std::result::Result<(), String>>,
    #[cfg(feature = "lmi")]
    union_verdict: Option<std::result::Result<(), String>>,
    scenario_gains: Gains,
    rejected: [u64; Cause::ALL.len()],
}

fn usable(g: Gains) -> bool {
    g.alpha.is_finite() && g.alpha > 0.0 && g.beta.is_finite() && g.beta > 0.0 && g.gamma.is_finite() && g.gamma >= 0.0
}

impl Gate {
    pub fn new(scenario: &Scenario) -> Self {
        Gate {
            #[cfg(feature = "lmi")]
            problem: certify::scenario::problem(scenario),
            #[cfg(feature = "lmi")]
            opts: certify::scenario::options(scenario, certify::Options::default()),
            #[cfg(feature = "lmi")]
            scenario: scenario.clone(),
            own_verdict: None,
            #[cfg(feature = "lmi")]
            union_verdict: None,
            scenario_gains: scenario.gains,
            rejected: [0; Cause::ALL.len()],
        }
    }

    /// Judges one message (module docs).
    pub fn judge(&mut self, m: &CertifiedGains) -> Judgement {
        let g = Gains { alpha: m.alpha, beta: m.beta, gamma: m.gamma };
        if !m.certified {
            return match self.own_verdict() {
                Ok(()) => self.reject(
                    Cause::ContradictsOwnCheck,
                    format!(
                        "a message says the gains α={} β={} γ={} are NOT certified ({}), but this follower's own certification of its scenario's gains α={} β={} γ={} says certified",
                        g.alpha, g.beta, g.gamma, m.reason, self.scenario_gains.alpha, self.scenario_gains.beta, self.scenario_gains.gamma
                    ),
                ),
                Err(own) => Judgement::NotCertified(format!(
                    "the gains α={} β={} γ={} are NOT certified ({}); this follower's own check agrees ({own})",
                    g.alpha, g.beta, g.gamma, m.reason
                )),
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
        let cg = certify::Gains { alpha: g.alpha, beta: g.beta, gamma: g.gamma };
        match certify::proof::verify(&self.problem, &self.opts, cg, &proof) {
            Ok(_) if self.union_verdict().is_err() => Judgement::NotCertified(format!(
                "the proof verifies for the switching phase, but this follower's own check of the rest of the run says: {}",
                self.union_verdict().err().unwrap_or_default()
            )),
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
    fn own_verdict(&mut self) -> std::result::Result<(), String> {
        if self.own_verdict.is_none() {
            self.own_verdict = Some(self.certify_own());
        }
        self.own_verdict.clone().unwrap_or(Ok(()))
    }

    /// The fixed-union phase (after the switching), computed once.
    #[cfg(feature = "lmi")]
    fn union_verdict(&mut self) -> std::result::Result<(), String> {
        if self.union_verdict.is_none() {
            self.union_verdict = Some(union_phase_verdict(&self.scenario, &self.problem));
        }
        self.union_verdict.clone().unwrap_or(Ok(()))
    }

    #[cfg(feature = "lmi")]
    fn certify_own(&mut self) -> std::result::Result<(), String> {
        match certify::certify(&self.problem, &self.opts) {
            Ok(c) => match c.verdict {
                certify::Verdict::Certified => self.union_verdict(),
                certify::Verdict::NotCertified(why) => Err(format!("not certified: {why}")),
            },
            Err(e) => Err(format!("certification failed: {e}")),
        }
    }

    /// Without the certifier the follower cannot tell: it believes the refusal (the
    /// behaviour before proofs; a forged refusal can then stop it).
    #[cfg(not(feature = "lmi"))]
    fn certify_own(&mut self) -> std::result::Result<(), String> {
        Err("built without the `lmi` feature: own check not available".into())
    }

    fn reject(&mut self, cause: Cause, why: String) -> Judgement {
        self.count(cause);
        Judgement::Reject(cause, why)
    }

    fn count(&mut self, cause: Cause) {
        self.rejected[cause as usize] += 1;
    }

    /// How many messages were rejected for `cause`.
    pub fn rejected(&self, cause: Cause) -> u64 {
        self.rejected[cause as usize]
    }

    /// "rejected 3 messages (bad gains 1, proof failed 2)", or "" when none was.
    pub fn summary(&self) -> String {
        let total: u64 = self.rejected.iter().sum();
        if total == 0 {
            return String::new();
        }
        let parts: Vec<String> = Cause::ALL
            .iter()
            .filter(|&&c| self.rejected(c) > 0)
            .map(|&c| format!("{} {}", c.name(), self.rejected(c)))
            .collect();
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
    Ok(certify::proof::Proof {
        version: m.proof_version,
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

/// The verdict on what a proof of the LMI does not cover: a modem channel beyond the
/// certificate (`certify::scenario::channel_refusal`), and the scenario's fixed-union
/// phase (after `topology.switching_ends`), if its run has one. `Err` says why.
#[cfg(feature = "lmi")]
pub fn union_phase_verdict(scenario: &Scenario, problem: &certify::CertifyProblem) -> std::result::Result<(), String> {
    if let Some(why) = certify::scenario::channel_refusal(scenario) {
        return Err(format!("the modem channel is beyond the certificate: {why}"));
    }
    let Some((phase, result)) =
        certify::scenario::union_phase_certificate(scenario, problem, certify::Options::default())
    else {
        return Ok(());
    };
    let why = match result {
        Ok(c) => match c.verdict {
            certify::Verdict::Certified => return Ok(()),
            certify::Verdict::NotCertified(why) => why,
        },
        Err(e) => format!("certification failed: {e}"),
    };
    Err(format!("the fixed union topology after {} s is not certified: {why}", phase.from))
}

/// Writes a proof into a message (the lmi-tool node's side of [`proof_of`]).
/// What the lmi-tool node publishes for a scenario: its certificate of the scenario's
/// gains under `variant`, stamped `stamp`, with the proof when certified (also returned,
/// for the node's log). The one place this message is built.
#[cfg(feature = "lmi")]
pub fn certificate_message(
    scenario: &Scenario,
    variant: certify::Variant,
    stamp: crate::msg::Time,
) -> (CertifiedGains, Option<certify::proof::Proof>) {
    let problem = certify::scenario::problem(scenario);
    let opts = certify::scenario::options(scenario, certify::Options { variant, ..certify::Options::default() });
    let (mut certified, margin, mut reason, mut proof) = match certify::proof::certify_with_proof(&problem, &opts) {
        Ok((c, proof)) => {
            let reason = match &c.verdict {
                certify::Verdict::Certified => String::new(),
                certify::Verdict::NotCertified(why) => why.clone(),
            };
            (c.is_certified(), c.margin, reason, proof.filter(|_| c.is_certified()))
        }
        Err(e) => (false, f64::NAN, format!("certification failed: {e}"), None),
    };
    // The proof covers the switching phase; the fixed union after it is certified here
    // (and by every follower itself), and the gains are certified only if both are.
    if certified && matches!(variant, certify::Variant::Markov | certify::Variant::Common) {
        if let Err(why) = union_phase_verdict(scenario, &problem) {
            (certified, reason, proof) = (false, why, None);
        }
    }
    let (r, rate_bounded) = match problem.r {
        certify::DelayRate::Bounded(r) => (r, true),
        certify::DelayRate::Unbounded => (f64::NAN, false),
    };
    let mut m = CertifiedGains {
        header: crate::msg::Header { stamp, frame_id: String::new() },
        alpha: problem.gains.alpha,
        beta: problem.gains.beta,
        gamma: problem.gains.gamma,
        h_d: problem.h_d,
        r,
        rate_bounded,
        margin,
        topology_set: scenario.name.clone(),
        modes: problem.modes.len() as u32,
        variant: certify::proof::variant_name(variant),
        certified,
        reason,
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
    startup_timeout: f64,
    me: &str,
) -> Result<std::result::Result<Gains, u8>> {
    let qos = ros::latched_qos().history(History::KeepLast { depth: READER_DEPTH });
    let mut sub = node.subscription::<CertifiedGains>(names::CERTIFIED_GAINS, qos)?;
    let mut waiter = Waiter::new()?;
    waiter.register(&mut sub, 0)?;
    let mut gate = Gate::new(scenario);
    log(me, &format!("waiting for certified gains on {} (latched); each proof is re-checked", names::CERTIFIED_GAINS));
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
                    if should_log(n) {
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
                Judgement::NotCertified(why) => {
                    log(me, &format!("{why}; not moving. Pass --allow-uncertified to run anyway"));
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
                    "no certified gains on {} from /{} within {startup_timeout:.1} s{rejected}: is lmi-tool-node running on the same domain with the same scenario?",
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
        let (m, proof) = certificate_message(s, certify::Variant::Markov, crate::msg::Time::default());
        assert!(m.certified && proof.is_some(), "{}", m.reason);
        m
    }

    fn blank(g: Gains, certified: bool) -> CertifiedGains {
        CertifiedGains {
            header: crate::msg::Header { stamp: crate::msg::Time::default(), frame_id: String::new() },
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
            let mut gate = Gate::new(&s);
            assert!(matches!(gate.judge(&m), Judgement::Use(..)), "{name}: {:?}", gate.judge(&m));
            // A scaling the proof was not made for fails the follower's check.
            let wrong = CertifiedGains { cascade_scaling: 1.0, ..m.clone() };
            assert!(matches!(gate.judge(&wrong), Judgement::Reject(Cause::ProofFailed, _)));
            assert_eq!(union_phase_verdict(&s, &certify::scenario::problem(&s)), Ok(()));
        }
    }

    #[test]
    fn the_genuine_message_is_used_and_forgeries_are_counted() {
        let s = scenario("paper.toml");
        let mut gate = Gate::new(&s);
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
        let mut gate = Gate::new(&s);
        let refusal = blank(s.gains, false);
        assert!(matches!(gate.judge(&refusal), Judgement::NotCertified(_)));
    }

    #[test]
    fn the_playout_scenario_proof_round_trips_through_the_message() {
        let s = scenario("paper-playout.toml");
        let real = genuine(&s);
        assert!(real.acceleration_constant_delay && !real.rate_bounded);
        assert!(matches!(Gate::new(&s).judge(&real), Judgement::Use(..)));
        // …and is no proof for the paper scenario (rate bound and playout differ).
        let paper = scenario("paper.toml");
        assert!(matches!(Gate::new(&paper).judge(&real), Judgement::Reject(Cause::ProofFailed, _)));
    }
}
