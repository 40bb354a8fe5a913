//! Scenario file and follower law → [`CertifyProblem`] (docs/certification.md §9): the
//! topology modes (`L1` = follower Laplacian, `L2` = leader pinning), the rates `Λ`, the
//! gains of the law's closed loop ([`law_gains`]: the baseline's γ is 0), and the
//! delay bounds `h_d = (k_max + 1)·T` (the largest lag of the grid plus the period the
//! control is held, `formation::channel`; 0.85 s for the paper's channel) and
//! `r = max |τ̇|` of the continuous delay (`r ≥ 1`: unbounded rate). With an acceleration
//! playout the sampled channel itself is certified: `r` unbounded (the held positions'
//! sawtooth) and the acceleration term on its constant delay ([`options`]).
//!
//! This is the only module that knows `crates/formation`; errors of a broken file are
//! the formation crate's one-line [`ScenarioError`]s, unchanged.

use std::path::Path;

use formation::control::ControlLaw;
use formation::scenario::{Scenario, ScenarioError};

use crate::{CertifyProblem, ChannelGap, DelayRate, Gains, Options, Reason, RunVerdict, TopologyMode, Variant};

/// A stretch of a scenario's run with one kind of topology, and the condition of the
/// certificate that covers it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Phase {
    /// `switching` (Markov over the modes) or `union` (the union graph, fixed).
    pub name: &'static str,
    pub variant: Variant,
    /// Start and end of the phase, s.
    pub from: f64,
    pub to: f64,
}

/// The phases of a scenario's run: Markov switching until `topology.switching_ends`,
/// then the union graph held fixed to the end of the run. Each needs its own certificate
/// (the Markov one says nothing about the fixed union, which is none of the modes).
pub fn phases(s: &Scenario) -> Vec<Phase> {
    let (ends, duration) = (s.switching_ends.min(s.run.duration), s.run.duration);
    let mut out = Vec::new();
    if ends > 0.0 {
        out.push(Phase { name: "switching", variant: Variant::Markov, from: 0.0, to: ends });
    }
    if ends < duration {
        out.push(Phase { name: "union", variant: Variant::FixedUnion, from: ends, to: duration });
    }
    out
}

/// Why the scenario's modem channel is beyond the certificate, if it is
/// (docs/certification.md §15): `None` for the paper's channel and for a TDMA channel
/// that delivers every listening link every cycle while the vehicles stay within
/// `d_max` = the formation's largest slot-to-slot distance + `separation_margin`. Then
/// the topology is the fixed union and the delay the epoch sawtooth, one to two cycles
/// (slope 1), which the fixed-union certificate with h_d = 2 cycles and an unbounded
/// rate covers. Random losses (Gilbert–Elliott, SNR errors, ALOHA collisions) switch
/// links on cycle boundaries: a discrete-time chain, not the continuous-time Markov
/// switching of the certificate, and no sound bound of one by the other is known here.
pub fn channel_refusal(s: &Scenario) -> Option<ChannelGap> {
    let m = s.modem()?;
    let d_max = formation_diameter(s) + m.separation_margin;
    if let formation::modem::Mac::Aloha { .. } = m.mac {
        return Some(ChannelGap::Aloha);
    }
    if let Some(g) = m.loss.filter(|g| g.loss_rate() > 0.0) {
        return Some(ChannelGap::GilbertElliott { loss_rate: g.loss_rate() });
    }
    if let Some(snr) = &m.snr {
        let per = snr.packet_error(d_max, 8.0 * m.frame_bytes as f64, m.bit_rate);
        if per > 0.0 {
            return Some(ChannelGap::SnrErrors { packet_error: per, d_max });
        }
    }
    if d_max > m.max_range {
        return Some(ChannelGap::BeyondRange { d_max, max_range: m.max_range });
    }
    if let formation::modem::Mac::Tdma { slot, .. } = m.mac {
        let propagation = d_max / m.sound_speed;
        if m.frame_duration() + propagation > slot {
            return Some(ChannelGap::SlotTooShort { frame: m.frame_duration(), propagation, d_max, slot });
        }
        for link in &s.topology.union.links {
            if !m.order.contains(&link.from) {
                return Some(ChannelGap::NoSlot { vehicle: link.from, to: link.to });
            }
        }
    }
    None
}

/// The verdict on a scenario's run under `law` (what a campaign row and `formation-sim
/// run --certify` say): its channel ([`channel_refusal`]), then each phase's certificate
/// ([`phases`]) with `base` options; the first refusal, naming its phase.
pub fn run_verdict(s: &Scenario, law: ControlLaw, base: Options) -> RunVerdict {
    if let Some(channel) = channel_refusal(s) {
        return Reason::ChannelNotCovered { channel }.into();
    }
    if !law.has_eq28_loop() {
        // Not an eq.-(28) loop (the predictor): its own exact check per phase, never the LMI.
        for (phase, v) in predictor_verdicts(s) {
            if let Err(refusal) = v {
                let r: crate::verdict::Refusal = Reason::PredictorRefused { refusal }.into();
                return r.in_phase(phase.name, phase.from, phase.to).into();
            }
        }
        return RunVerdict::Certified;
    }
    let p = problem(s, law);
    for phase in phases(s) {
        let o = options(s, Options { variant: phase.variant, ..base });
        if let Err(r) = phase_verdict(crate::certify(&p, &o)).into_result() {
            return r.in_phase(phase.name, phase.from, phase.to).into();
        }
    }
    RunVerdict::Certified
}

/// The verdict on what a proof of the switching phase does not cover (what the lmi-tool
/// node and every follower add to the proof, docs §13): the channel, and the fixed-union
/// phase after `topology.switching_ends` when the run has one, for problem `p`.
pub fn beyond_proof_verdict(s: &Scenario, p: &CertifyProblem, base: Options) -> RunVerdict {
    if let Some(channel) = channel_refusal(s) {
        return Reason::ChannelNotCovered { channel }.into();
    }
    match union_phase_certificate(s, p, base) {
        None => RunVerdict::Certified,
        Some((phase, result)) => match phase_verdict(result).into_result() {
            Ok(()) => RunVerdict::Certified,
            Err(r) => r.in_phase(phase.name, phase.from, phase.to).into(),
        },
    }
}

/// A certificate's verdict, or the certifier's refusal of the problem as one.
fn phase_verdict(result: Result<crate::Certificate, crate::CertifyError>) -> RunVerdict {
    match result {
        Ok(c) => c.verdict,
        Err(e) => Reason::CertificationFailed { error: e.to_string() }.into(),
    }
}

/// What the certificate takes from a modem channel, in one line (`None`: the paper's
/// channel): the cycle, the frame and d_max, h_d and the rate (docs/certification.md §15).
pub fn channel_derivation(s: &Scenario) -> Option<String> {
    let m = s.modem()?;
    let size = formation_diameter(s);
    let d_max = size + m.separation_margin;
    let mac = match &m.mac {
        formation::modem::Mac::Tdma { slot, .. } => format!("TDMA {} slots × {slot} s", m.order.len()),
        formation::modem::Mac::Aloha { .. } => "ALOHA".to_string(),
    };
    Some(format!(
        "modem, {mac}: cycle {} s; frame {:.3} s + d_max/c {:.3} s (d_max = {size:.0} m formation + {:.0} m margin = {d_max:.0} m); epoch samples used one cycle later: h_d = 2 cycles = {} s, rate unbounded (sawtooth), topology the union (Λ = 0) if nothing is lost",
        m.cycle(),
        m.frame_duration(),
        d_max / m.sound_speed,
        m.separation_margin,
        s.channel.max_effective_delay()
    ))
}

/// The sampled closed loop of a modem scenario for one follower law
/// (docs/certification.md §18; `None` for the paper's channel): the union graph's links,
/// the cycle, the gains, and the arrival process of the MAC and the losses at the slot
/// geometry (the vehicles at p₀ + dᵢ: the linearization's operating point).
pub fn sampled_problem(s: &Scenario, law: crate::sampled::LawForm) -> Option<crate::sampled::SampledProblem> {
    use crate::sampled::{Arrivals, BurstChain, MacGeometry, MacTiming, SampledLink, SampledProblem};
    use formation::modem::Mac;
    let m = s.modem()?;
    let links: Vec<SampledLink> =
        s.topology.union.links.iter().map(|l| SampledLink { from: l.from, to: l.to, weight: l.weight }).collect();
    let positions: Vec<[f64; 3]> = s.offsets.iter().map(|o| [o[0], o[1], o[2]]).collect();
    let timing = match &m.mac {
        Mac::Tdma { slot, .. } => MacTiming::Tdma {
            offsets: (0..s.vehicles()).map(|v| m.order.iter().position(|&x| x == v).map(|i| i as f64 * slot)).collect(),
        },
        Mac::Aloha { .. } => MacTiming::Aloha { window: m.aloha_window() },
    };
    let geometry = MacGeometry {
        positions: positions.clone(),
        sound_speed: m.sound_speed,
        max_range: m.max_range,
        frame: m.frame_duration(),
        cycle: m.cycle(),
        timing,
    };
    let (pass, joint) = geometry.survival(&links);
    let bits = 8.0 * m.frame_bytes as f64;
    let survive: Vec<f64> = links
        .iter()
        .map(|l| {
            m.snr.map_or(1.0, |snr| {
                let d = geometry_distance(&positions[l.from], &positions[l.to]);
                1.0 - snr.packet_error(d, bits, m.bit_rate)
            })
        })
        .collect();
    let (pass, joint) = crate::sampled::with_noise(pass, joint, &survive);
    let burst = m.loss.map(|g| BurstChain {
        good_to_bad: g.good_to_bad,
        bad_to_good: g.bad_to_good,
        loss_good: g.loss_good,
        loss_bad: g.loss_bad,
    });
    Some(SampledProblem {
        followers: s.followers(),
        links,
        cycle: m.cycle(),
        alpha: s.gains.alpha,
        beta: s.gains.beta,
        gamma: s.gains.gamma,
        law,
        arrivals: Arrivals { pass, joint, burst },
    })
}

/// The law form of a controller of the formation crate for the sampled verdict of §18;
/// `None` for a law it has no per-cycle form of: the predictor (its own loop runs on the
/// present state, docs/predictor-law.md §3 (b) says what that verdict would need).
pub fn law_form(kind: formation::control::ControlLaw) -> Option<crate::sampled::LawForm> {
    match kind {
        formation::control::ControlLaw::Pd => Some(crate::sampled::LawForm::Pd),
        formation::control::ControlLaw::Baseline => Some(crate::sampled::LawForm::Baseline),
        formation::control::ControlLaw::Predictor => None,
    }
}

/// Why the LMI certificate (eq. 28) does not apply to `law`, if it does not: the
/// predictor's loop closes on the present own state (docs/predictor-law.md §2), so an
/// eq.-(28) certificate of its gains would be a certificate of another system. Every
/// path that certifies or verifies a law by the LMI refuses with this line.
pub fn lmi_refusal(law: ControlLaw) -> Option<String> {
    (!law.has_eq28_loop()).then(|| {
        format!(
            "the {law} law's closed loop is not eq. (28)'s (it uses its own present state and predicted samples, docs/predictor-law.md §2): the LMI certificate does not apply; its own check is `lmi-tool certify --scenario FILE --law {law}` (certify::predictor, §3), and distributed followers run it only with --allow-uncertified"
        )
    })
}

/// The predictor law's verdict for each phase of a scenario's run (docs/predictor-law.md
/// §3): the switching phase over the scenario's modes and rates, the union held after.
/// A modem channel: the fixed union, and the channel must deliver every link every
/// cycle ([`channel_refusal`]; random link fates are outside the check, §3 (b)).
pub fn predictor_verdicts(
    s: &Scenario,
) -> Vec<(Phase, Result<crate::predictor::PredictorCertificate, crate::predictor::PredictorRefusal>)> {
    use crate::predictor::{certify_predictor, PredictorPhase, PredictorRefusal};
    let mode = |t: &formation::topology::Topology| TopologyMode { l1: t.follower_laplacian(), l2: t.leader_pinning() };
    let (alpha, beta, period) = (s.gains.alpha, s.gains.beta, s.run.control_period);
    let union = vec![mode(&s.topology.union)];
    let fixed = nalgebra::DMatrix::zeros(1, 1);
    if s.modem().is_some() {
        let phase = Phase { name: "union", variant: Variant::FixedUnion, from: 0.0, to: s.run.duration };
        let verdict = match channel_refusal(s) {
            Some(gap) => Err(PredictorRefusal::Channel { why: gap.to_string() }),
            None => certify_predictor(&union, &fixed, alpha, beta, period, PredictorPhase::Union),
        };
        return vec![(phase, verdict)];
    }
    let modes: Vec<TopologyMode> = s.topology.modes.iter().map(mode).collect();
    phases(s)
        .into_iter()
        .map(|phase| {
            let verdict = match phase.variant {
                Variant::FixedUnion => certify_predictor(&union, &fixed, alpha, beta, period, PredictorPhase::Union),
                _ => certify_predictor(&modes, &s.rates, alpha, beta, period, PredictorPhase::Switching),
            };
            (phase, verdict)
        })
        .collect()
}

fn geometry_distance(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

/// The largest distance between two vehicles' slots p₀ + dᵢ (m): the formation's size.
pub fn formation_diameter(s: &Scenario) -> f64 {
    let mut d: f64 = 0.0;
    for a in &s.offsets {
        for b in &s.offsets {
            d = d.max((a.fixed_rows::<3>(0) - b.fixed_rows::<3>(0)).norm());
        }
    }
    d
}

/// The gains of `law`'s closed loop in eq. (28) (`formation::control::ClosedLoop`): α, β
/// over `H_k`, γ over `L1k` (0 for the baseline, which has no acceleration term).
pub fn law_gains(law: ControlLaw, g: &formation::control::Gains) -> Gains {
    let c = law.closed_loop(g);
    Gains { alpha: c.position, beta: c.velocity, gamma: c.acceleration_between_followers }
}

/// [`law_gains`] of gains already in the certificate's form (`--alpha/--beta/--gamma`, a
/// problem file): the law's closed loop of those gains.
pub fn closed_loop_of(law: ControlLaw, g: Gains) -> Gains {
    law_gains(law, &formation::control::Gains { alpha: g.alpha, beta: g.beta, gamma: g.gamma })
}

/// The certification problem of a validated scenario under `law`. With the modem
/// channel: the union graph alone (fixed, Λ = 0), h_d = two cycles, an unbounded rate
/// ([`channel_refusal`] says whether that describes the channel).
pub fn problem(s: &Scenario, law: ControlLaw) -> CertifyProblem {
    if s.modem().is_some() {
        let u = &s.topology.union;
        return CertifyProblem {
            modes: vec![TopologyMode { l1: u.follower_laplacian(), l2: u.leader_pinning() }],
            rates: nalgebra::DMatrix::zeros(1, 1),
            gains: law_gains(law, &s.gains),
            h_d: s.channel.max_effective_delay(),
            r: DelayRate::Unbounded,
        };
    }
    let modes =
        s.topology.modes.iter().map(|m| TopologyMode { l1: m.follower_laplacian(), l2: m.leader_pinning() }).collect();
    let rate = s.channel.delay.max_rate();
    CertifyProblem {
        modes,
        rates: s.rates.clone(),
        gains: law_gains(law, &s.gains),
        h_d: s.channel.max_effective_delay(),
        r: if rate < 1.0 && s.channel.acceleration_playout.is_none() {
            DelayRate::Bounded(rate)
        } else {
            DelayRate::Unbounded
        },
    }
}

/// The certificate of the fixed-union phase that follows the switching one, when the
/// run has both (what a Markov or common proof of the switching phase does not cover):
/// `None` when there is no such phase. `base` as for [`options`].
pub fn union_phase_certificate(
    s: &Scenario,
    p: &CertifyProblem,
    base: Options,
) -> Option<(Phase, Result<crate::Certificate, crate::CertifyError>)> {
    let ph = phases(s);
    let union = ph.iter().find(|x| x.variant == Variant::FixedUnion).copied()?;
    (ph.len() > 1).then(|| (union, crate::certify(p, &Options { variant: Variant::FixedUnion, ..options(s, base) })))
}

/// The scenario's part of the options: the acceleration term on a constant delay iff
/// the channel plays accelerations out (docs §5.1).
pub fn options(s: &Scenario, base: Options) -> Options {
    Options { neutral_constant_delay: base.neutral_constant_delay || s.channel.acceleration_playout.is_some(), ..base }
}

/// Loads a scenario file (and the vehicle file it names) and converts it for `law`.
pub fn load(path: &Path, law: ControlLaw) -> Result<(Scenario, CertifyProblem), ScenarioError> {
    let s = formation::files::load_scenario(path)?;
    let p = problem(&s, law);
    Ok((s, p))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_problem_has_four_tdma_modes_and_the_delay_bounds() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/paper.toml");
        let (_, p) = load(&root, ControlLaw::Pd).unwrap();
        assert_eq!(p.modes.len(), 4);
        assert!((p.h_d - 0.85).abs() < 1e-12);
        assert_eq!(p.r, DelayRate::Bounded(0.8));
        assert_eq!(p.gains, Gains::PAPER);
        // G1 = {0→1}: pinning of follower 1 only, no follower links.
        assert_eq!(p.modes[0].l2[(0, 0)], 1.0);
        assert_eq!(p.modes[0].l1.iter().filter(|x| **x != 0.0).count(), 0);
        // G2 = {1→2}: L₁ row of follower 2 = [−1, 1, 0, 0].
        assert_eq!(p.modes[1].l1[(1, 0)], -1.0);
        assert_eq!(p.modes[1].l1[(1, 1)], 1.0);
        // The built-in TDMA set is the same graph set, Λ = 0.5 s⁻¹ between any two modes.
        assert_eq!(p.modes, crate::problem::sets::tdma());
        assert_eq!(p.rates, crate::problem::uniform_rates(4, 0.5));
        assert!(p.validate().is_ok());
    }

    #[test]
    fn playout_scenario_certifies_the_sampled_channel() {
        // Same modes, gains and h_d as paper.toml, but the rate unbounded (the held
        // positions' sawtooth) and the acceleration term on its constant delay: certified
        // (docs §10.3), while the same problem without the playout is refused.
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/paper-playout.toml");
        let (s, p) = load(&root, ControlLaw::Pd).unwrap();
        assert!((p.h_d - 0.85).abs() < 1e-12);
        assert_eq!(p.r, DelayRate::Unbounded);
        let o = options(&s, Options::default());
        assert!(o.neutral_constant_delay);
        assert!(crate::certify(&p, &o).unwrap().is_certified());
        let without = crate::certify(&p, &Options::default()).unwrap();
        assert!(!without.is_certified(), "the neutral term with an unbounded rate must be refused");
    }

    #[test]
    fn paper_run_has_a_switching_and_a_union_phase_and_both_are_certified() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/paper.toml");
        let (s, p) = load(&root, ControlLaw::Pd).unwrap();
        let ph = phases(&s);
        assert_eq!(ph.len(), 2);
        assert_eq!((ph[0].variant, ph[0].from, ph[0].to), (Variant::Markov, 0.0, 800.0));
        assert_eq!((ph[1].variant, ph[1].from, ph[1].to), (Variant::FixedUnion, 800.0, 1000.0));
        for phase in ph {
            let o = Options { variant: phase.variant, ..options(&s, Options::default()) };
            assert!(crate::certify(&p, &o).unwrap().is_certified(), "{phase:?}");
        }
        let never = Scenario { switching_ends: 2000.0, ..s.clone() };
        assert_eq!(phases(&never).len(), 1);
        let fixed = Scenario { switching_ends: 0.0, ..s };
        assert_eq!(phases(&fixed)[0].variant, Variant::FixedUnion);
    }

    fn shipped(name: &str) -> (Scenario, CertifyProblem) {
        load(&Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("../../scenarios/{name}.toml")), ControlLaw::Pd)
            .unwrap()
    }

    #[test]
    fn tdma_modem_is_the_fixed_union_with_a_two_cycle_sawtooth_and_is_certified_below_the_exact_margin() {
        let (s, p) = shipped("paper-tdma-modem");
        assert_eq!(channel_refusal(&s), None);
        // One mode (the union), no switching, h_d = 2 cycles of 20 s, the rate unbounded.
        assert_eq!((p.modes.len(), p.rates.shape()), (1, (1, 1)));
        assert!((p.h_d - 40.0).abs() < 1e-12, "{}", p.h_d);
        assert_eq!(p.r, DelayRate::Unbounded);
        let ph = phases(&s);
        assert_eq!(ph.len(), 1);
        assert_eq!(ph[0].variant, Variant::FixedUnion);
        let cert =
            crate::certify(&p, &Options { variant: Variant::FixedUnion, ..options(&s, Options::default()) }).unwrap();
        assert!(cert.is_certified(), "{:?}", cert.verdict);
        // Sound against the exact constant-delay margin of the same loop: τ* > h_d.
        let m = crate::margin::delay_margin(&p.modes[0], p.gains, 400);
        assert!(m.stable_at_zero && m.tau > p.h_d, "{m:?}");
        // The paper's gains on this channel: far beyond their margin, refused.
        let paper = CertifyProblem { gains: Gains::PAPER, ..p.clone() };
        assert!(!crate::certify(&paper, &Options { variant: Variant::FixedUnion, ..Options::default() })
            .unwrap()
            .is_certified());
        assert!(crate::margin::delay_margin(&paper.modes[0], Gains::PAPER, 400).tau < 40.0);
    }

    #[test]
    fn long_delays_are_solved_in_their_own_time_unit_and_stay_below_the_exact_margin() {
        // At h_d = 40 s these gains failed the independent check by ~2e-8 when solved in
        // seconds; in time units of h_d they are certified (docs/certification.md §15).
        let (s, p) = shipped("paper-tdma-modem");
        let o = Options { variant: Variant::FixedUnion, ..options(&s, Options::default()) };
        for (alpha, beta) in [(1e-4, 0.01), (1e-4, 0.02), (5e-5, 0.02), (1.4e-4, 0.02)] {
            let g = Gains { alpha, beta, gamma: 0.0 };
            let q = CertifyProblem { gains: g, ..p.clone() };
            let c = crate::certify(&q, &o).unwrap();
            assert!(c.is_certified(), "({alpha}, {beta}): {:?}", c.verdict);
            assert_eq!((c.h_d, c.gains), (40.0, g), "reported in the problem's units");
            // Sound: below the exact constant-delay margin, and refused beyond it.
            let m = crate::margin::delay_margin(&q.modes[0], g, 400);
            assert!(m.tau > 40.0, "({alpha}, {beta}): τ* = {}", m.tau);
            let beyond = CertifyProblem { h_d: 1.05 * m.tau, ..q.clone() };
            assert!(!crate::certify(&beyond, &o).unwrap().is_certified(), "({alpha}, {beta}) beyond τ*");
            // The proof verifies for a verifier that scales its own problem.
            let mo = Options { variant: Variant::Markov, ..o };
            let (c, proof) = crate::proof::certify_with_proof(&q, &mo, ControlLaw::Pd).unwrap();
            assert!(c.is_certified());
            crate::proof::verify(&q, &mo, ControlLaw::Pd, g, &proof.unwrap()).unwrap();
        }
        // The rescaled problem, by hand: α s², β s, γ, h_d / s, Λ s.
        let q = crate::in_time_unit(
            &CertifyProblem { rates: nalgebra::DMatrix::from_element(1, 1, -0.5), ..p.clone() },
            40.0,
        );
        assert_eq!((q.gains.alpha, q.gains.beta, q.gains.gamma, q.h_d), (1e-4 * 1600.0, 0.015 * 40.0, 0.0, 1.0));
        assert_eq!(q.rates[(0, 0)], -20.0);
        assert_eq!(crate::time_unit(0.85), None);
    }

    #[test]
    fn lossy_modem_channels_are_refused_with_the_reason() {
        let (s, _) = shipped("paper-aloha-modem");
        assert_eq!(channel_refusal(&s), Some(ChannelGap::Aloha));
        // TDMA with a Gilbert–Elliott chain, or with SNR errors that can strike at d_max.
        let (t, _) = shipped("paper-tdma-modem");
        let mut lossy = t.clone();
        let m = lossy.modem_mut().unwrap();
        m.loss = Some(formation::modem::GilbertElliott {
            good_to_bad: 0.1,
            bad_to_good: 0.5,
            loss_good: 0.0,
            loss_bad: 1.0,
        });
        assert!(matches!(channel_refusal(&lossy), Some(ChannelGap::GilbertElliott { loss_rate }) if loss_rate > 0.0));
        let mut noisy = t.clone();
        noisy.modem_mut().unwrap().snr = Some(formation::modem::SnrModel {
            source_level_db: 150.0,
            frequency_khz: 25.0,
            noise_level_db: 90.0,
            bandwidth_hz: 5000.0,
            spreading: 1.5,
        });
        assert!(
            matches!(channel_refusal(&noisy), Some(ChannelGap::SnrErrors { packet_error, .. }) if packet_error > 0.0)
        );
        // A slot too short for the frame plus propagation over d_max; a range below d_max.
        let mut far = t.clone();
        far.modem_mut().unwrap().separation_margin = 5000.0;
        assert!(matches!(channel_refusal(&far), Some(ChannelGap::BeyondRange { .. })), "{:?}", channel_refusal(&far));
        let mut tight = t.clone();
        tight.modem_mut().unwrap().separation_margin = 1500.0;
        assert!(
            matches!(channel_refusal(&tight), Some(ChannelGap::SlotTooShort { .. })),
            "{:?}",
            channel_refusal(&tight)
        );
        // A sender without a slot.
        let mut silent = t;
        silent.modem_mut().unwrap().order = vec![0, 1, 2, 3];
        assert_eq!(
            channel_refusal(&silent),
            Some(ChannelGap::NoSlot { vehicle: 4, to: 3 }),
            "{:?}",
            channel_refusal(&silent)
        );
        // The diameter: offsets from −20 to +20 m north.
        assert!((formation_diameter(&silent) - 40.0).abs() < 1e-12);
    }

    #[test]
    fn the_baseline_is_certified_on_its_own_closed_loop_below_the_exact_margin() {
        // Issue 20: eq. (28) of the baseline has no neutral term (C_k = 0): the same
        // modes, rates and delay bounds as the PD law's problem, γ = 0.
        let (s, pd) = shipped("paper");
        let b = problem(&s, ControlLaw::Baseline);
        assert_eq!(b.gains, Gains { gamma: 0.0, ..pd.gains });
        assert_eq!((&b.modes, &b.rates, b.h_d, b.r), (&pd.modes, &pd.rates, pd.h_d, pd.r));
        let sys = crate::system::ErrorSystem::new(&b.modes, b.gains, 1);
        assert!(!sys.is_neutral() && crate::system::ErrorSystem::new(&pd.modes, pd.gains, 1).is_neutral());
        // The largest delay the fixed-union LMI certifies for the baseline is below the
        // exact constant-delay margin of that same loop (the union graph held fixed).
        let u = crate::problem::union_mode(&b.modes);
        let exact = crate::margin::delay_margin(&u, b.gains, 4000);
        let o = Options { variant: Variant::FixedUnion, ..options(&s, Options::default()) };
        let certified = crate::sweep::max_delay(&b, &o, 0.01, 20.0, 1).unwrap();
        eprintln!(
            "baseline: exact margin τ* = {:.4} s, fixed-union LMI certifies h_d ≤ {:?} s",
            exact.tau, certified.h_d
        );
        assert!(exact.stable_at_zero);
        if let Some(h) = certified.h_d {
            assert!(h < exact.tau, "certified {h} s ≥ exact margin {} s", exact.tau);
        }
    }

    #[test]
    fn missing_file_is_a_one_line_error() {
        let e = load(Path::new("/nonexistent/scenario.toml"), ControlLaw::Pd).unwrap_err();
        assert!(!e.to_string().contains('\n'), "{e}");
        assert!(e.to_string().contains("/nonexistent/scenario.toml"), "{e}");
    }
}
