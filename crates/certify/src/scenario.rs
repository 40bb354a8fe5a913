//! Scenario file → [`CertifyProblem`] (docs/certification.md §9): the topology modes
//! (`L1` = follower Laplacian, `L2` = leader pinning), the rates `Λ`, the gains, and the
//! delay bounds `h_d = τ_max + T` (a sampled delay is held up to one control period `T`
//! longer, see `formation::channel`) and `r = max |τ̇|` (`r ≥ 1`: unbounded rate).
//!
//! This is the only module that knows `crates/formation`; errors of a broken file are
//! the formation crate's one-line [`ScenarioError`]s, unchanged.

use std::path::Path;

use formation::scenario::{Scenario, ScenarioError};

use crate::{CertifyProblem, DelayRate, Gains, TopologyMode};

/// The certification problem of a validated scenario.
pub fn problem(s: &Scenario) -> CertifyProblem {
    let modes =
        s.topology.modes.iter().map(|m| TopologyMode { l1: m.follower_laplacian(), l2: m.leader_pinning() }).collect();
    let rate = s.channel.delay.max_rate();
    CertifyProblem {
        modes,
        rates: s.rates.clone(),
        gains: Gains { alpha: s.gains.alpha, beta: s.gains.beta, gamma: s.gains.gamma },
        h_d: s.channel.delay.max() + s.run.control_period,
        r: if rate < 1.0 { DelayRate::Bounded(rate) } else { DelayRate::Unbounded },
    }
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
    fn missing_file_is_a_one_line_error() {
        let e = load(Path::new("/nonexistent/scenario.toml")).unwrap_err();
        assert!(!e.to_string().contains('\n'), "{e}");
        assert!(e.to_string().contains("/nonexistent/scenario.toml"), "{e}");
    }
}
