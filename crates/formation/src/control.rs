//! Controllers on the linearized double integrator η̈ = U.
//!
//! The follower law is the paper's eq. (27): with σ the pose η (minus the formation
//! offset), v its world-frame rate η̇ and v̇ its world-frame acceleration η̈, all taken at
//! t − τ(t) as the channel delivers them,
//!
//! ```text
//! U_i = −α Σ_j a_ij (σ_i − σ_j) − β Σ_j a_ij (v_i − v_j)
//!       −α c_i0 (σ_i − σ_0) − β c_i0 (v_i − v_0)
//!       −γ Σ_j a_ij (v̇_i − v̇_j)
//! ```
//!
//! The follower's own terms σ_i, v_i, v̇_i are its own packet of the same delayed step,
//! as in the paper's error system (28), which multiplies the whole E(t − τ). As printed,
//! the acceleration term acts between followers only (C = −γ L₁ in eq. 28), not against
//! the leader; we keep that. Angle differences (θ, ψ) wrap to (−π, π].
//! The baseline of the paper's ref. [13] is the same law without the γ term.

use crate::channel::{Delivery, Packet};
use crate::path::Reference;
use crate::{wrap_angle, Vector5};
use serde::{Deserialize, Serialize};

/// PD consensus gains of eq. (27).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Gains {
    /// Position gain α.
    pub alpha: f64,
    /// Velocity gain β.
    pub beta: f64,
    /// Acceleration gain γ.
    pub gamma: f64,
}

/// Which follower law.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ControllerKind {
    /// The paper's PD law with the acceleration term, eq. (27).
    Pd,
    /// The delayed second-order consensus of ref. [13]: eq. (27) without the γ term.
    Baseline,
}

impl ControllerKind {
    pub fn name(self) -> &'static str {
        match self {
            ControllerKind::Pd => "pd",
            ControllerKind::Baseline => "baseline",
        }
    }
}

/// Pose difference with wrapped angles.
fn pose_difference(a: &Vector5, b: &Vector5) -> Vector5 {
    let mut d = a - b;
    d[3] = wrap_angle(d[3]);
    d[4] = wrap_angle(d[4]);
    d
}

/// Eq. (27) for follower `own.sender`, from its own delayed packet and the deliveries of
/// the same step; the γ terms use `own_acceleration` and each delivery's `acceleration`
/// (the packets' η̈, or with an acceleration playout those of step n − K, see
/// `channel`). `offsets[i]` is vehicle i's desired pose offset from the leader (zero for
/// the leader). Deliveries from sender 0 are the leader pinning (c_i0 terms). A sender
/// without an offset (not in the formation) is an error, not an index panic.
pub fn consensus_command(
    kind: ControllerKind,
    gains: &Gains,
    own: &Packet,
    own_acceleration: &Vector5,
    deliveries: &[Delivery],
    offsets: &[Vector5],
) -> Result<Vector5, UnknownVehicle> {
    let offset = |id: usize| offsets.get(id).ok_or(UnknownVehicle { id, vehicles: offsets.len() });
    let own_pose = own.eta - offset(own.sender)?;
    let mut u = Vector5::zeros();
    for d in deliveries {
        let p = &d.packet;
        let pose = pose_difference(&own_pose, &(p.eta - offset(p.sender)?));
        u -= (pose * gains.alpha + (own.eta_dot - p.eta_dot) * gains.beta) * d.weight;
        if p.sender != 0 && kind == ControllerKind::Pd {
            u -= (own_acceleration - d.acceleration) * (gains.gamma * d.weight);
        }
    }
    Ok(u)
}

/// A vehicle index that is not in the formation.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
#[error("vehicle {id} is not in the formation (vehicles 0..{vehicles})")]
pub struct UnknownVehicle {
    pub id: usize,
    pub vehicles: usize,
}

/// The leader's undelayed tracker: U = η̈_d + K_d (η̇_d − η̇) + K_p (η_d − η).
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

    fn packet(sender: usize, eta: [f64; 5], eta_dot: [f64; 5], eta_ddot: [f64; 5]) -> Packet {
        Packet { sender, step: 10, eta: eta.into(), eta_dot: eta_dot.into(), eta_ddot: eta_ddot.into() }
    }

    #[test]
    fn eq27_by_hand() {
        let gains = Gains { alpha: 0.5, beta: 0.25, gamma: 0.1 };
        let offsets =
            vec![Vector5::zeros(), Vector5::new(-10.0, 0.0, 0.0, 0.0, 0.0), Vector5::new(10.0, 0.0, 0.0, 0.0, 0.0)];
        let own = packet(2, [12.0, 1.0, 0.0, 0.0, 3.0], [1.0, 0.0, 0.0, 0.0, 0.0], [0.2, 0.0, 0.0, 0.0, 0.0]);
        let leader = packet(0, [1.0, 0.0, 0.0, 0.0, -3.0], [0.5, 0.0, 0.0, 0.0, 0.0], [9.0, 0.0, 0.0, 0.0, 0.0]);
        let nb = packet(1, [-9.0, 0.0, 0.0, 0.0, 3.0], [0.0, 0.0, 0.0, 0.0, 0.0], [0.1, 0.0, 0.0, 0.0, 0.0]);
        let d = |p: Packet, w| Delivery { receiver: 2, weight: w, packet: p, acceleration: p.eta_ddot };
        let u =
            consensus_command(ControllerKind::Pd, &gains, &own, &own.eta_ddot, &[d(leader, 2.0), d(nb, 1.0)], &offsets)
                .unwrap();
        // x: leader: σ̃ diff = (12−10) − 1 = 1 → −2(0.5·1 + 0.25·0.5) = −1.25 (no γ for the leader);
        //    neighbour: (12−10) − (−9+10) = 1 → −(0.5 + 0.25·1 + 0.1·0.1) = −0.76.
        assert!((u[0] - (-1.25 - 0.76)).abs() < 1e-12, "{}", u[0]);
        // y: both differences 1 and 1: −2·0.5 − 0.5 = −1.5.
        assert!((u[1] + 1.5).abs() < 1e-12);
        // ψ: own 3, leader −3: wrapped difference 6 − 2π = −0.2832 → −2·0.5·(−0.2832).
        let wrapped = 6.0 - 2.0 * std::f64::consts::PI;
        assert!((u[4] - (-2.0 * 0.5 * wrapped)).abs() < 1e-12);
        let b = consensus_command(
            ControllerKind::Baseline,
            &gains,
            &own,
            &own.eta_ddot,
            &[d(leader, 2.0), d(nb, 1.0)],
            &offsets,
        )
        .unwrap();
        assert!((b[0] - (-1.25 - 0.75)).abs() < 1e-12);
        // With a playout the γ term uses the accelerations handed in, not the packets':
        // own 0.5, neighbour 0.3 → −0.1·(0.5 − 0.3) instead of −0.1·(0.2 − 0.1).
        let played = Delivery { acceleration: Vector5::new(0.3, 0.0, 0.0, 0.0, 0.0), ..d(nb, 1.0) };
        let own_acc = Vector5::new(0.5, 0.0, 0.0, 0.0, 0.0);
        let p =
            consensus_command(ControllerKind::Pd, &gains, &own, &own_acc, &[d(leader, 2.0), played], &offsets).unwrap();
        assert!((p[0] - (-1.25 - 0.75 - 0.1 * 0.2)).abs() < 1e-12, "{}", p[0]);
    }

    #[test]
    fn in_formation_gives_zero_command() {
        let gains = Gains { alpha: 0.03, beta: 0.8, gamma: 0.08 };
        let offsets = vec![Vector5::zeros(), Vector5::new(-10.0, 0.0, 0.0, 0.0, 0.0)];
        let leader = packet(0, [5.0, 6.0, 7.0, 0.1, 1.0], [0.3, 0.1, 0.03, 0.0, 0.01], [0.0; 5]);
        let own =
            packet(1, [-5.0, 6.0, 7.0, 0.1, 1.0 + 2.0 * std::f64::consts::PI], [0.3, 0.1, 0.03, 0.0, 0.01], [0.0; 5]);
        let u = consensus_command(
            ControllerKind::Pd,
            &gains,
            &own,
            &own.eta_ddot,
            &[Delivery { receiver: 1, weight: 1.0, packet: leader, acceleration: leader.eta_ddot }],
            &offsets,
        )
        .unwrap();
        assert!(u.norm() < 1e-12);
    }

    #[test]
    fn a_sender_outside_the_formation_is_an_error_not_a_panic() {
        // Issue 10: a forged delivery from "sender 7" indexed past the offsets.
        let gains = Gains { alpha: 0.03, beta: 0.8, gamma: 0.08 };
        let offsets = vec![Vector5::zeros(), Vector5::new(-10.0, 0.0, 0.0, 0.0, 0.0)];
        let own = packet(1, [0.0; 5], [0.0; 5], [0.0; 5]);
        let stranger = packet(7, [0.0; 5], [0.0; 5], [0.0; 5]);
        let d = Delivery { receiver: 1, weight: 1.0, packet: stranger, acceleration: stranger.eta_ddot };
        let r = consensus_command(ControllerKind::Pd, &gains, &own, &own.eta_ddot, &[d], &offsets);
        assert_eq!(r, Err(UnknownVehicle { id: 7, vehicles: 2 }));
        let lost = packet(9, [0.0; 5], [0.0; 5], [0.0; 5]);
        assert!(consensus_command(ControllerKind::Pd, &gains, &lost, &lost.eta_ddot, &[], &offsets).is_err());
    }
}
