//! The certification problem of a scenario, for the lmi-tool node: the topology modes
//! (L₁ = follower Laplacian, L₂ = leader pinning), the rates Λ, the gains, and the delay
//! bounds h_d = τ_max + T (a sampled delay is held up to one period longer, see
//! `formation::channel`) and r = max |τ̇|.

use certify::{CertifyProblem, DelayRate, Gains, TopologyMode};
use formation::scenario::Scenario;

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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_problem_has_four_tdma_modes_and_the_delay_bounds() {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/paper.toml");
        let s = formation::files::load_scenario(&root).unwrap();
        let p = problem(&s);
        assert_eq!(p.modes.len(), 4);
        assert!((p.h_d - 0.85).abs() < 1e-12);
        assert_eq!(p.r, DelayRate::Bounded(0.8));
        // G1 = {0→1}: pinning of follower 1 only, no follower links.
        assert_eq!(p.modes[0].l2[(0, 0)], 1.0);
        assert_eq!(p.modes[0].l1.iter().filter(|x| **x != 0.0).count(), 0);
        // G2 = {1→2}: L₁ row of follower 2 = [−1, 1, 0, 0].
        assert_eq!(p.modes[1].l1[(1, 0)], -1.0);
        assert_eq!(p.modes[1].l1[(1, 1)], 1.0);
        assert!(p.validate().is_ok());
    }
}
