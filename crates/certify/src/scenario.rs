//! Scenario file → [`CertifyProblem`] (docs/certification.md §9): the topology modes
//! (`L1` = follower Laplacian, `L2` = leader pinning), the rates `Λ`, the gains, and the
//! delay bounds `h_d = (k_max + 1)·T` (the largest lag of the grid plus the period the
//! control is held, `formation::channel`; 0.85 s for the paper's channel) and
//! `r = max |τ̇|` of the continuous delay (`r ≥ 1`: unbounded rate). With an acceleration
//! playout the sampled channel itself is certified: `r` unbounded (the held positions'
//! sawtooth) and the acceleration term on its constant delay ([`options`]).
//!
//! This is the only module that knows `crates/formation`; errors of a broken file are
//! the formation crate's one-line [`ScenarioError`]s, unchanged.

use std::path::Path;

use formation::scenario::{Scenario, ScenarioError};

use crate::{CertifyProblem, DelayRate, Gains, Options, TopologyMode};

/// The certification problem of a validated scenario.
pub fn problem(s: &Scenario) -> CertifyProblem {
    let modes =
        s.topology.modes.iter().map(|m| TopologyMode { l1: m.follower_laplacian(), l2: m.leader_pinning() }).collect();
    let rate = s.channel.delay.max_rate();
    CertifyProblem {
        modes,
        rates: s.rates.clone(),
        gains: Gains { alpha: s.gains.alpha, beta: s.gains.beta, gamma: s.gains.gamma },
        h_d: s.channel.max_effective_delay(),
        r: if rate < 1.0 && s.channel.acceleration_playout.is_none() {
            DelayRate::Bounded(rate)
        } else {
            DelayRate::Unbounded
        },
    }
}

/// The scenario's part of the options: the acceleration term on a constant delay iff
/// the channel plays accelerations out (docs §5.1).
pub fn options(s: &Scenario, base: Options) -> Options {
    Options { neutral_constant_delay: base.neutral_constant_delay || s.channel.acceleration_playout.is_some(), ..base }
}

/// Loads a scenario file (and the vehicle file it names) and converts it.
pub fn load(path: &Path) -> Result<(Scenario, CertifyProblem), ScenarioError> {
    let s = formation::files::load_scenario(path)?;
    let p = problem(&s);
    Ok((s, p))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_problem_has_four_tdma_modes_and_the_delay_bounds() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/paper.toml");
        let (_, p) = load(&root).unwrap();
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
        let (s, p) = load(&root).unwrap();
        assert!((p.h_d - 0.85).abs() < 1e-12);
        assert_eq!(p.r, DelayRate::Unbounded);
        let o = options(&s, Options::default());
        assert!(o.neutral_constant_delay);
        assert!(crate::certify(&p, &o).unwrap().is_certified());
        let without = crate::certify(&p, &Options::default()).unwrap();
        assert!(!without.is_certified(), "the neutral term with an unbounded rate must be refused");
    }

    #[test]
    fn missing_file_is_a_one_line_error() {
        let e = load(Path::new("/nonexistent/scenario.toml")).unwrap_err();
        assert!(!e.to_string().contains('\n'), "{e}");
        assert!(e.to_string().contains("/nonexistent/scenario.toml"), "{e}");
    }
}
