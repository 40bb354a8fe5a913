//! The leader's undelayed tracker: U = η̈_d + K_d (η̇_d − η̇) + K_p (η_d − η).

use serde::{Deserialize, Serialize};

use super::pose_difference;
use crate::path::Reference;
use crate::Vector5;

/// Gains of the leader's tracker.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrackerGains {
    pub kp: f64,
    pub kd: f64,
}

pub fn tracking_command(gains: &TrackerGains, reference: &Reference, eta: &Vector5, eta_dot: &Vector5) -> Vector5 {
    reference.eta_ddot + (reference.eta_dot - eta_dot) * gains.kd + pose_difference(&reference.eta, eta) * gains.kp
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tracker_by_hand() {
        let g = TrackerGains { kp: 2.0, kd: 3.0 };
        let reference = Reference {
            eta: Vector5::new(1.0, 0.0, 0.0, 0.0, 3.0),
            eta_dot: Vector5::new(0.5, 0.0, 0.0, 0.0, 0.0),
            eta_ddot: Vector5::new(0.1, 0.0, 0.0, 0.0, 0.0),
        };
        let eta = Vector5::new(0.0, 0.0, 0.0, 0.0, -3.0);
        let eta_dot = Vector5::new(0.25, 0.0, 0.0, 0.0, 0.0);
        let u = tracking_command(&g, &reference, &eta, &eta_dot);
        // x: 0.1 + 3·(0.5 − 0.25) + 2·(1 − 0) = 2.85.
        assert!((u[0] - 2.85).abs() < 1e-12, "{}", u[0]);
        // ψ: the difference 3 − (−3) = 6 wraps to 6 − 2π: 2·(6 − 2π).
        assert!((u[4] - 2.0 * (6.0 - 2.0 * std::f64::consts::PI)).abs() < 1e-12, "{}", u[4]);
    }
}
