//! `[gains]` (the followers' α, β, γ of eq. 27) and `[leader]` (its tracker and path).

use super::checks::{invalid, non_negative, positive};
use super::ScenarioError;
use crate::control::{Gains, TrackerGains};
use crate::path::Helix;
use serde::{Deserialize, Serialize};

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawLeader {
    kp: f64,
    kd: f64,
    path: Helix,
}

#[derive(Clone, Debug, PartialEq)]
pub struct LeaderSettings {
    pub tracker: TrackerGains,
    pub path: Helix,
}

/// `[gains]` checked: each gain finite and ≥ 0.
pub(super) fn check_gains(file: &str, gains: &Gains) -> Result<(), ScenarioError> {
    non_negative(file, "gains.alpha", gains.alpha)?;
    non_negative(file, "gains.beta", gains.beta)?;
    non_negative(file, "gains.gamma", gains.gamma)?;
    Ok(())
}

impl RawLeader {
    /// `[leader]` checked: positive tracker gains and radius, finite rates.
    pub(super) fn check(&self, file: &str) -> Result<LeaderSettings, ScenarioError> {
        positive(file, "leader.kp", self.kp)?;
        positive(file, "leader.kd", self.kd)?;
        positive(file, "leader.path.radius", self.path.radius)?;
        if !self.path.angular_rate.is_finite() {
            return Err(invalid(file, "leader.path.angular_rate", "must be finite (rad/s)".into()));
        }
        if !self.path.dive_rate.is_finite() {
            return Err(invalid(file, "leader.path.dive_rate", "must be finite (m/s, positive down)".into()));
        }
        Ok(LeaderSettings { tracker: TrackerGains { kp: self.kp, kd: self.kd }, path: self.path })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const LEADER: &str = "kp = 0.5\nkd = 1.0\n[path]\nradius = 50.0\nangular_rate = 0.01\ndive_rate = 0.01\n";

    fn key_of(e: ScenarioError) -> String {
        match e {
            ScenarioError::Invalid { key, .. } => key,
            other => panic!("not a key's error: {other}"),
        }
    }

    #[test]
    fn a_good_leader_keeps_its_values() {
        let l = toml::from_str::<RawLeader>(LEADER).unwrap().check("s.toml").unwrap();
        assert_eq!((l.tracker.kp, l.tracker.kd, l.path.radius), (0.5, 1.0, 50.0));
    }

    #[test]
    fn each_bad_value_names_its_key() {
        for (from, to, key) in [
            ("kp = 0.5", "kp = 0.0", "leader.kp"),
            ("kd = 1.0", "kd = nan", "leader.kd"),
            ("radius = 50.0", "radius = -1.0", "leader.path.radius"),
            ("angular_rate = 0.01", "angular_rate = inf", "leader.path.angular_rate"),
            ("dive_rate = 0.01", "dive_rate = -inf", "leader.path.dive_rate"),
        ] {
            let raw: RawLeader = toml::from_str(&LEADER.replace(from, to)).unwrap();
            assert_eq!(key_of(raw.check("s.toml").unwrap_err()), key, "{to}");
        }
    }

    #[test]
    fn a_negative_gain_is_named() {
        let g = Gains { alpha: 0.1, beta: -0.2, gamma: 0.0 };
        let e = check_gains("s.toml", &g).unwrap_err();
        assert_eq!(e.to_string(), "s.toml: `gains.beta` is -0.2; it must be finite and ≥ 0");
        assert!(check_gains("s.toml", &Gains { beta: 0.2, ..g }).is_ok());
    }
}
