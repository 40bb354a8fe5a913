//! The delay-compensating (predictor) law, docs/predictor-law.md. Every packet carries
//! its step, so at step n the receiver knows the age `a = (n − m)·T` of each sample
//! exactly ([`Present::age`]). It predicts each neighbour's sample to the present with
//! the linearized model η̈ = U — position, rate and the last known acceleration held
//! over the age, eq. (P1):
//!
//! ```text
//! σ̂_j = σ_j(t_m) + a v_j(t_m) + ½ a² v̇_j(t_m),   v̂_j = v_j(t_m) + a v̇_j(t_m),   v̇̂_j = v̇_j(t_m)
//! ```
//!
//! and closes the consensus terms on the follower's **own present** state (σ_i, v_i at
//! t_n: its own sensors, never delayed), with the neighbours' predicted accelerations
//! fed forward as their weighted mean (the leader's included), eq. (P2):
//!
//! ```text
//! U_i = Σ_j w_ij v̇̂_j / d_i − α Σ_j w_ij (σ_i − σ̂_j) − β Σ_j w_ij (v_i − v̂_j),   d_i = Σ_j w_ij
//! ```
//!
//! (j over the step's deliveries, leader pinning included; U_i = 0 with no delivery).
//! The mean makes U_i = v̇ exactly when every neighbour moves with one constant
//! acceleration v̇ and the follower sits in its slot. What stays delayed is only the
//! change of a neighbour's acceleration during the age (eq. P3). The acceleration
//! playout of `channel` plays no part: the prediction uses the delivered packet's own
//! η̈, of the sample's step. γ is not used. Angle differences wrap to (−π, π].
//!
//! Its closed loop is not eq. (28)'s (the own state enters undelayed), so the LMI
//! certificate does not apply to it; `certify::predictor` is its own check.

use super::{offset, pose_difference, ClosedLoop, Gains, Present, UnknownVehicle};
use crate::channel::{Delivery, Packet};
use crate::Vector5;

/// A sample (η, η̇, η̈) predicted over `age` seconds with its acceleration held:
/// (η̂, η̂̇), eq. (P1). Exact for the double integrator under a constant input.
pub fn predict(eta: &Vector5, eta_dot: &Vector5, eta_ddot: &Vector5, age: f64) -> (Vector5, Vector5) {
    (eta + eta_dot * age + eta_ddot * (0.5 * age * age), eta_dot + eta_ddot * age)
}

/// The predictor command of follower `own.sender` (module docs): `present` is its own
/// state at t_n and the clock that gives each delivery its age; `own` only names the
/// follower (its delayed state is not used).
pub fn command(
    gains: &Gains,
    present: &Present,
    own: &Packet,
    deliveries: &[Delivery],
    offsets: &[Vector5],
) -> Result<Vector5, UnknownVehicle> {
    let own_pose = present.eta - offset(offsets, own.sender)?;
    let mut feedback = Vector5::zeros();
    let mut forward = Vector5::zeros();
    let mut weight = 0.0;
    for d in deliveries {
        let p = &d.packet;
        let (eta, eta_dot) = predict(&p.eta, &p.eta_dot, &p.eta_ddot, present.age(p));
        let pose = pose_difference(&own_pose, &(eta - offset(offsets, p.sender)?));
        feedback -= (pose * gains.alpha + (present.eta_dot - eta_dot) * gains.beta) * d.weight;
        forward += p.eta_ddot * d.weight;
        weight += d.weight;
    }
    if weight > 0.0 {
        feedback += forward / weight;
    }
    Ok(feedback)
}

/// The gains the predictor uses (α, β; no γ). Its closed loop is NOT of eq. (28)'s
/// form: `certify` refuses the LMI certificate for it and checks it with
/// `certify::predictor` (docs/predictor-law.md §3).
pub fn closed_loop(gains: &Gains) -> ClosedLoop {
    ClosedLoop { position: gains.alpha, velocity: gains.beta, acceleration_between_followers: 0.0 }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::ControlLaw;

    const T: f64 = 0.05;

    fn delivery(sender: usize, step: u64, w: f64, eta: Vector5, eta_dot: Vector5, eta_ddot: Vector5) -> Delivery {
        let packet = Packet { sender, step, eta, eta_dot, eta_ddot };
        Delivery { receiver: 1, weight: w, packet, acceleration: eta_ddot }
    }

    fn x(v: f64) -> Vector5 {
        Vector5::new(v, 0.0, 0.0, 0.0, 0.0)
    }

    #[test]
    fn prediction_is_the_double_integrator_under_a_constant_input() {
        // Second method: the ZOH double integrator stepped k times with the input held
        // (x' = x + T v + ½T² a, v' = v + T a), against the closed form over a = kT.
        let (x0, v0, a) = (
            Vector5::new(1.5, -2.0, 3.0, 0.1, -3.0),
            Vector5::new(-0.3, 0.2, 0.0, 0.01, 0.02),
            Vector5::new(0.02, -0.01, 0.003, 0.0, 0.001),
        );
        for k in [0u32, 1, 37, 800] {
            let (mut xs, mut vs) = (x0, v0);
            for _ in 0..k {
                xs += vs * T + a * (0.5 * T * T);
                vs += a * T;
            }
            let (xp, vp) = predict(&x0, &v0, &a, k as f64 * T);
            assert!((xp - xs).norm() < 1e-9 * (1.0 + xs.norm()) && (vp - vs).norm() < 1e-12, "k = {k}");
        }
    }

    #[test]
    fn the_age_is_the_packets_step_against_the_clock() {
        let present = Present { step: 1000, period: T, eta: x(0.0), eta_dot: x(0.0) };
        let p = Packet { sender: 2, step: 600, eta: x(0.0), eta_dot: x(0.0), eta_ddot: x(0.0) };
        assert!((present.age(&p) - 20.0).abs() < 1e-12);
    }

    #[test]
    fn law_by_hand() {
        // One axis, ages from the steps: leader sample of step 960 (age 2 s at step 1000),
        // x = 0, v = 0, a = −0.3 → x̂ = −0.6, v̂ = −0.6; neighbour sample of step 980
        // (age 1 s), x = 2, v = 0.5, a = 0.1 → x̂ = 2.55, v̂ = 0.6. Own present x = 1,
        // v = 0.2 (offsets 0). Weights: leader 2, neighbour 1:
        // U = (2·(−0.3) + 0.1)/3 − α[2(1 + 0.6) + (1 − 2.55)] − β[2(0.2 + 0.6) + (0.2 − 0.6)].
        let offsets = vec![Vector5::zeros(); 3];
        let own = Packet { sender: 1, step: 960, eta: x(50.0), eta_dot: x(9.0), eta_ddot: x(4.0) };
        let leader = delivery(0, 960, 2.0, x(0.0), x(0.0), x(-0.3));
        let nb = delivery(2, 980, 1.0, x(2.0), x(0.5), x(0.1));
        let present = Present { step: 1000, period: T, eta: x(1.0), eta_dot: x(0.2) };
        let gains = Gains { alpha: 0.5, beta: 0.25, gamma: 7.0 };
        let u = ControlLaw::Predictor.command(&gains, &present, &own, &own.eta_ddot, &[leader, nb], &offsets).unwrap();
        let want = (2.0 * -0.3 + 0.1) / 3.0 - 0.5 * (2.0 * 1.6 + (1.0 - 2.55)) - 0.25 * (2.0 * 0.8 + (0.2 - 0.6));
        assert!((u[0] - want).abs() < 1e-12, "{} vs {want}", u[0]);
        assert!(u.rows(1, 4).norm() < 1e-15);
        // Nothing delivered: no command; a stranger: an error, not a panic.
        let none = ControlLaw::Predictor.command(&gains, &present, &own, &own.eta_ddot, &[], &offsets);
        assert_eq!(none, Ok(Vector5::zeros()));
        let stranger = delivery(7, 990, 1.0, x(0.0), x(0.0), x(0.0));
        let e = ControlLaw::Predictor.command(&gains, &present, &own, &own.eta_ddot, &[stranger], &offsets);
        assert_eq!(e, Err(UnknownVehicle { id: 7, vehicles: 3 }));
    }

    #[test]
    fn in_slot_with_a_common_acceleration_commands_it() {
        // Leader and neighbour accelerate with one constant a; their samples are 30 s old
        // and the follower sits in its slot at the present: the feedback vanishes and U = a.
        let offsets =
            vec![Vector5::zeros(), Vector5::new(-10.0, 0.0, 0.0, 0.0, 0.0), Vector5::new(10.0, 0.0, 0.0, 0.0, 0.0)];
        let a = Vector5::new(0.01, -0.02, 0.0, 0.0, 0.001);
        let (x0, v0) = (Vector5::new(5.0, 6.0, 7.0, 0.0, 0.2), Vector5::new(1.0, 0.5, 0.0, 0.0, 0.01));
        let (now, now_v) = predict(&x0, &v0, &a, 30.0);
        let leader = delivery(0, 400, 2.0, x0, v0, a);
        let nb = delivery(2, 400, 1.0, x0 + offsets[2], v0, a);
        let present = Present { step: 1000, period: T, eta: now + offsets[1], eta_dot: now_v };
        let own = Packet { sender: 1, step: 400, eta: x0, eta_dot: v0, eta_ddot: a };
        let gains = Gains { alpha: 0.03, beta: 0.8, gamma: 0.0 };
        let u = command(&gains, &present, &own, &[leader, nb], &offsets).unwrap();
        assert!((u - a).norm() < 1e-12, "{u}");
    }

    #[test]
    fn at_zero_age_it_is_the_baseline_plus_the_mean_acceleration() {
        // Zero age and the present equal to the own packet: the prediction is the sample
        // itself, so the feedback is the baseline's (eq. 27 without γ, a second code path:
        // `consensus_terms`) and the rest is the weighted mean of the neighbours' η̈.
        let offsets =
            vec![Vector5::zeros(), Vector5::new(-10.0, 3.0, 0.0, 0.0, 0.0), Vector5::new(10.0, -2.0, 1.0, 0.0, 0.0)];
        let own = Packet {
            sender: 1,
            step: 500,
            eta: Vector5::new(-8.0, 4.0, 2.0, 0.05, 3.0),
            eta_dot: Vector5::new(1.0, 0.1, 0.0, 0.0, 0.02),
            eta_ddot: Vector5::new(0.2, 0.0, 0.0, 0.0, 0.0),
        };
        let (ld, nd) = (Vector5::new(0.03, -0.01, 0.0, 0.0, 0.002), Vector5::new(-0.02, 0.05, 0.01, 0.0, 0.0));
        let leader =
            delivery(0, 500, 1.5, Vector5::new(1.0, 0.5, 0.0, 0.0, -3.0), Vector5::new(0.5, 0.0, 0.0, 0.0, 0.0), ld);
        let nb =
            delivery(2, 500, 0.5, Vector5::new(11.0, -1.0, 1.5, 0.0, 2.9), Vector5::new(0.2, 0.3, 0.0, 0.0, 0.0), nd);
        let present = Present { step: 500, period: T, eta: own.eta, eta_dot: own.eta_dot };
        let gains = Gains { alpha: 0.0273, beta: 0.8375, gamma: 0.5 };
        let deliveries = [leader, nb];
        let u = ControlLaw::Predictor.command(&gains, &present, &own, &own.eta_ddot, &deliveries, &offsets).unwrap();
        let baseline =
            ControlLaw::Baseline.command(&gains, &present, &own, &own.eta_ddot, &deliveries, &offsets).unwrap();
        let mean = (ld * 1.5 + nd * 0.5) / 2.0;
        assert!((u - (baseline + mean)).norm() < 1e-12, "{u} vs {}", baseline + mean);
    }

    #[test]
    fn one_follower_behind_a_uniformly_accelerating_leader_settles_in_its_slot() {
        // The closed loop of one follower on the linearized model (ZOH double integrator),
        // leader with a constant acceleration, a constant lag of 400 steps (20 s): the
        // prediction is exact (eq. P3: no acceleration change) and the fed-forward η̈ is
        // the leader's, so the error decays to zero at the own loop's rate.
        let (k, steps) = (400usize, 60_000usize);
        let gains = Gains { alpha: 0.003, beta: 0.1, gamma: 0.0 };
        let offsets = vec![Vector5::zeros(), x(-10.0)];
        let acc = 1e-4;
        let law = ControlLaw::Predictor;
        let (mut leader, mut follower) = (Vec::<Packet>::new(), Vec::<Packet>::new());
        let (mut xl, mut vl, mut xf, mut vf) = (0.0, 1.0, -30.0, 0.0);
        for n in 0..steps {
            leader.push(Packet { sender: 0, step: n as u64, eta: x(xl), eta_dot: x(vl), eta_ddot: x(acc) });
            let own_now = Packet { sender: 1, step: n as u64, eta: x(xf), eta_dot: x(vf), eta_ddot: x(0.0) };
            let u = if n >= k {
                let m = n - k;
                let l = leader[m];
                let d = Delivery { receiver: 1, weight: 1.0, packet: l, acceleration: l.eta_ddot };
                let own = follower[m];
                let present = Present { step: n as u64, period: T, eta: x(xf), eta_dot: x(vf) };
                law.command(&gains, &present, &own, &own.eta_ddot, &[d], &offsets).unwrap()[0]
            } else {
                0.0
            };
            follower.push(Packet { eta_ddot: x(u), ..own_now });
            xl += T * vl + 0.5 * T * T * acc;
            vl += T * acc;
            xf += T * vf + 0.5 * T * T * u;
            vf += T * u;
        }
        let error = (xf - (xl - 10.0)).abs();
        assert!(error < 1e-6, "predictor: {error} m");
    }
}
