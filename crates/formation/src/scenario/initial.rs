//! `[initial]` (the ranges of the followers' random initial states) and `[metrics]`
//! (the thresholds the run's metrics use).

use super::checks::{invalid, positive};
use super::ScenarioError;
use serde::{Deserialize, Serialize};

/// Ranges of the followers' random initial states (uniform).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InitialRanges {
    pub north: [f64; 2],
    pub east: [f64; 2],
    /// Depth, positive down (the paper's z ∈ [−10, 0] is depth ∈ [0, 10]).
    pub depth: [f64; 2],
    pub surge: [f64; 2],
    pub heading_deg: [f64; 2],
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MetricSettings {
    /// Formation error below which a follower counts as converged (m).
    pub convergence_threshold: f64,
    /// Coarser band for the "gathered" time (m): when the formation has formed, as the
    /// paper's "converges in about 200 s" reads.
    pub gathering_threshold: f64,
    /// Length of the window at the end of the run for the steady-state error (s).
    pub steady_state_window: f64,
}

impl InitialRanges {
    /// Each range finite, low ≤ high.
    pub(super) fn check(&self, file: &str) -> Result<(), ScenarioError> {
        for (key, [lo, hi]) in [
            ("initial.north", self.north),
            ("initial.east", self.east),
            ("initial.depth", self.depth),
            ("initial.surge", self.surge),
            ("initial.heading_deg", self.heading_deg),
        ] {
            if !(lo.is_finite() && hi.is_finite() && lo <= hi) {
                return Err(invalid(file, key, format!("is [{lo}, {hi}]; give finite [low, high] with low ≤ high")));
            }
        }
        Ok(())
    }
}

impl MetricSettings {
    /// Each threshold and the window finite and > 0.
    pub(super) fn check(&self, file: &str) -> Result<(), ScenarioError> {
        positive(file, "metrics.convergence_threshold", self.convergence_threshold)?;
        positive(file, "metrics.steady_state_window", self.steady_state_window)?;
        positive(file, "metrics.gathering_threshold", self.gathering_threshold)?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const INITIAL: &str = "north = [0.0, 60.0]\neast = [0.0, 50.0]\ndepth = [0.0, 10.0]\nsurge = [0.0, 0.5]\nheading_deg = [-180.0, 180.0]\n";
    const METRICS: &str = "convergence_threshold = 1.0\ngathering_threshold = 5.0\nsteady_state_window = 100.0\n";

    fn key_of(e: ScenarioError) -> String {
        match e {
            ScenarioError::Invalid { key, .. } => key,
            other => panic!("not a key's error: {other}"),
        }
    }

    #[test]
    fn ranges_must_be_ordered_and_finite() {
        let check = |text: &str| toml::from_str::<InitialRanges>(text).unwrap().check("s.toml");
        assert!(check(INITIAL).is_ok());
        assert!(check(&INITIAL.replace("[0.0, 0.5]", "[0.5, 0.5]")).is_ok(), "a single value");
        assert_eq!(key_of(check(&INITIAL.replace("[0.0, 60.0]", "[60.0, 0.0]")).unwrap_err()), "initial.north");
        assert_eq!(
            key_of(check(&INITIAL.replace("[-180.0, 180.0]", "[-inf, 180.0]")).unwrap_err()),
            "initial.heading_deg"
        );
    }

    #[test]
    fn thresholds_must_be_positive() {
        let check = |text: &str| toml::from_str::<MetricSettings>(text).unwrap().check("s.toml");
        assert!(check(METRICS).is_ok());
        let e = check(&METRICS.replace("gathering_threshold = 5.0", "gathering_threshold = 0.0")).unwrap_err();
        assert_eq!(key_of(e), "metrics.gathering_threshold");
    }
}
