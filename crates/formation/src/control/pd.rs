//! The paper's follower law, eq. (27):
//!
//! ```text
//! U_i = −α Σ_j a_ij (σ_i − σ_j) − β Σ_j a_ij (v_i − v_j)
//!       −α c_i0 (σ_i − σ_0) − β c_i0 (v_i − v_0)
//!       −γ Σ_j a_ij (v̇_i − v̇_j)
//! ```
//!
//! As printed, the acceleration term acts between followers only (C = −γ L₁ in eq. 28),
//! not against the leader; we keep that.

use super::{consensus_terms, ClosedLoop, Gains, UnknownVehicle};
use crate::channel::{Delivery, Packet};
use crate::Vector5;

/// Eq. (27) (see [`super::ControlLaw::command`] for the inputs).
pub fn command(
    gains: &Gains,
    own: &Packet,
    own_acceleration: &Vector5,
    deliveries: &[Delivery],
    offsets: &[Vector5],
) -> Result<Vector5, UnknownVehicle> {
    consensus_terms(gains, own, Some(own_acceleration), deliveries, offsets)
}

/// Eq. (28) as printed: α, β over `H_k`, γ over `L1k`.
pub fn closed_loop(gains: &Gains) -> ClosedLoop {
    ClosedLoop { position: gains.alpha, velocity: gains.beta, acceleration_between_followers: gains.gamma }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::{ControlLaw, Present};

    /// The follower's present as its own packet at zero age (pd and baseline ignore it).
    fn present(own: &Packet) -> Present {
        Present { step: own.step, period: 0.05, eta: own.eta, eta_dot: own.eta_dot }
    }

    pub(crate) fn packet(sender: usize, eta: [f64; 5], eta_dot: [f64; 5], eta_ddot: [f64; 5]) -> Packet {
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
        let u = ControlLaw::Pd
            .command(&gains, &present(&own), &own, &own.eta_ddot, &[d(leader, 2.0), d(nb, 1.0)], &offsets)
            .unwrap();
        // x: leader: σ̃ diff = (12−10) − 1 = 1 → −2(0.5·1 + 0.25·0.5) = −1.25 (no γ for the leader);
        //    neighbour: (12−10) − (−9+10) = 1 → −(0.5 + 0.25·1 + 0.1·0.1) = −0.76.
        assert!((u[0] - (-1.25 - 0.76)).abs() < 1e-12, "{}", u[0]);
        // y: both differences 1 and 1: −2·0.5 − 0.5 = −1.5.
        assert!((u[1] + 1.5).abs() < 1e-12);
        // ψ: own 3, leader −3: wrapped difference 6 − 2π = −0.2832 → −2·0.5·(−0.2832).
        let wrapped = 6.0 - 2.0 * std::f64::consts::PI;
        assert!((u[4] - (-2.0 * 0.5 * wrapped)).abs() < 1e-12);
        let b = ControlLaw::Baseline.command(
            &gains,
            &present(&own),
            &own,
            &own.eta_ddot,
            &[d(leader, 2.0), d(nb, 1.0)],
            &offsets,
        );
        assert!((b.unwrap()[0] - (-1.25 - 0.75)).abs() < 1e-12);
        // With a playout the γ term uses the accelerations handed in, not the packets':
        // own 0.5, neighbour 0.3 → −0.1·(0.5 − 0.3) instead of −0.1·(0.2 − 0.1).
        let played = Delivery { acceleration: Vector5::new(0.3, 0.0, 0.0, 0.0, 0.0), ..d(nb, 1.0) };
        let own_acc = Vector5::new(0.5, 0.0, 0.0, 0.0, 0.0);
        let p = ControlLaw::Pd
            .command(&gains, &present(&own), &own, &own_acc, &[d(leader, 2.0), played], &offsets)
            .unwrap();
        assert!((p[0] - (-1.25 - 0.75 - 0.1 * 0.2)).abs() < 1e-12, "{}", p[0]);
    }

    #[test]
    fn in_formation_gives_zero_command() {
        let gains = Gains { alpha: 0.03, beta: 0.8, gamma: 0.08 };
        let offsets = vec![Vector5::zeros(), Vector5::new(-10.0, 0.0, 0.0, 0.0, 0.0)];
        let leader = packet(0, [5.0, 6.0, 7.0, 0.1, 1.0], [0.3, 0.1, 0.03, 0.0, 0.01], [0.0; 5]);
        let own =
            packet(1, [-5.0, 6.0, 7.0, 0.1, 1.0 + 2.0 * std::f64::consts::PI], [0.3, 0.1, 0.03, 0.0, 0.01], [0.0; 5]);
        let deliveries = [Delivery { receiver: 1, weight: 1.0, packet: leader, acceleration: leader.eta_ddot }];
        for law in ControlLaw::ALL {
            let u = law.command(&gains, &present(&own), &own, &own.eta_ddot, &deliveries, &offsets).unwrap();
            assert!(u.norm() < 1e-12, "{law}");
        }
    }

    #[test]
    fn a_sender_outside_the_formation_is_an_error_not_a_panic() {
        // Issue 10: a forged delivery from "sender 7" indexed past the offsets.
        let gains = Gains { alpha: 0.03, beta: 0.8, gamma: 0.08 };
        let offsets = vec![Vector5::zeros(), Vector5::new(-10.0, 0.0, 0.0, 0.0, 0.0)];
        let own = packet(1, [0.0; 5], [0.0; 5], [0.0; 5]);
        let stranger = packet(7, [0.0; 5], [0.0; 5], [0.0; 5]);
        let d = Delivery { receiver: 1, weight: 1.0, packet: stranger, acceleration: stranger.eta_ddot };
        let lost = packet(9, [0.0; 5], [0.0; 5], [0.0; 5]);
        for law in ControlLaw::ALL {
            let r = law.command(&gains, &present(&own), &own, &own.eta_ddot, &[d], &offsets);
            assert_eq!(r, Err(UnknownVehicle { id: 7, vehicles: 2 }), "{law}");
            assert!(law.command(&gains, &present(&lost), &lost, &lost.eta_ddot, &[], &offsets).is_err(), "{law}");
        }
    }
}
