//! Exact feedback linearization of the 5-DOF model (paper eqs. 2–18).
//!
//! With the output ζ = h(ξ) = η, differentiating twice gives
//! η̈ = J̇ν + J M⁻¹ (g'a − n(η, ν)), n = Cν + Dν + g, so
//! L_f² h = J̇ν − J M⁻¹ n and Γ = L_g L_f h = J M⁻¹ g'. Every channel has relative
//! degree 2 (ρ = 10 = n), and a = Γ⁻¹ (U − L_f² h) makes η̈ = U. Rather than forming Γ
//! and inverting it, the inverse is taken in closed form: the generalized force needed
//! is g'a = M J⁻¹ (U − J̇ν) + n, and g'(ν) is triangular in the rudder columns.
//!
//! Γ is singular where the rudders lose authority (u → 0, their lift goes as u²) and
//! where J is (θ = ±90°). The documented choice, below `min_fin_speed`:
//! - the rudder angles are computed as if the surge speed were `min_fin_speed` (then
//!   saturate), so they stay finite;
//! - the surge channel crosses the dead zone instead of dwelling in it: it keeps the
//!   direction of the exact law's surge acceleration but at least u_min/T_steer in size.
//!   Without it, a vehicle whose position loop wants it to slide broadside holds u ≈ 0
//!   with its surge thruster and can never turn (the rudders have no flow): a stable,
//!   wrong equilibrium of the exact law. (Forcing u back up to +u_min instead fails the
//!   other way: a vehicle that must back up is pinned at u = u_min.)
//! And |cos θ| is floored at cos 80°. Each makes the linearization inexact, never NaN,
//! and is reported in [`Inversion::authority`] so a run shows where it happened.

use crate::model::{kinematics, kinematics_rate_times_nu, rotation, Actuators, State, Vehicle};
use crate::Vector5;

/// |cos θ| floor for the kinematic singularity at θ = ±90° (cos 80°).
pub const MIN_COS_PITCH: f64 = 0.173_648_177_666_930_35;

/// Time constant with which a vehicle below `min_fin_speed` regains steerage way (s).
pub const STEERAGE_TIME_CONSTANT: f64 = 5.0;

/// Why the linearization at a state is not exact (bits may combine).
pub mod authority {
    /// |u| below `min_fin_speed`: rudder angles computed at the floor speed.
    pub const LOW_FIN_SPEED: u8 = 1;
    /// |θ| beyond 80°: cos θ floored in J⁻¹.
    pub const PITCH_SINGULAR: u8 = 2;
}

/// Result of inverting the linearization for one command U.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Inversion {
    /// Actuator inputs that realise U exactly (where the authority allows).
    pub commanded: Actuators,
    /// Inputs after the thrust and rudder limits: what the vehicle applies.
    pub applied: Actuators,
    /// Bit i set: input i was clamped to its limit.
    pub saturated: u8,
    /// [`authority`] bits.
    pub authority: u8,
}

/// L_f² h(ξ) = J̇ν − J M⁻¹ n(η, ν): the output acceleration with no actuator input.
pub fn drift_acceleration(vehicle: &Vehicle, state: &State) -> Vector5 {
    let n = vehicle.drift_force(state).component_div(&vehicle.mass_diagonal());
    kinematics_rate_times_nu(&state.eta, &state.nu) - kinematics(&state.eta) * n
}

/// Γ(ξ) = L_g L_f h = J M⁻¹ g'(ν) (eq. 15), formed explicitly for checks and analysis.
pub fn decoupling_matrix(vehicle: &Vehicle, state: &State) -> crate::Matrix5 {
    let m_inv = crate::Matrix5::from_diagonal(&vehicle.mass_diagonal().map(|m| 1.0 / m));
    kinematics(&state.eta) * m_inv * vehicle.actuator_matrix(&state.nu)
}

/// η̈ = J̇ν + J ν̇ under actuator input `a`: what the linearized model calls U.
pub fn output_acceleration(vehicle: &Vehicle, state: &State, a: &Actuators) -> Vector5 {
    kinematics_rate_times_nu(&state.eta, &state.nu) + kinematics(&state.eta) * vehicle.acceleration(state, a)
}

/// a = Γ⁻¹ (U − L_f² h), then saturation.
pub fn invert(vehicle: &Vehicle, state: &State, u_cmd: &Vector5) -> Inversion {
    let p = &vehicle.params;
    let (eta, nu) = (&state.eta, &state.nu);
    let mut flags = 0u8;
    let mut cos_theta = eta[3].cos();
    if cos_theta.abs() < MIN_COS_PITCH {
        cos_theta = MIN_COS_PITCH.copysign(cos_theta);
        flags |= authority::PITCH_SINGULAR;
    }
    // ν̇ needed: J⁻¹ (U − J̇ν), with J⁻¹ = diag(Rᵀ, 1, cos θ).
    let rhs = u_cmd - kinematics_rate_times_nu(eta, nu);
    let lin = rotation(eta[3], eta[4]).transpose() * rhs.fixed_rows::<3>(0);
    let mut nu_dot = Vector5::new(lin[0], lin[1], lin[2], rhs[3], rhs[4] * cos_theta);
    let mut speed_sq = nu[0] * nu[0];
    if nu[0].abs() < p.min_fin_speed {
        speed_sq = p.min_fin_speed * p.min_fin_speed;
        // Cross the dead zone in the direction U asks for, at least at u_min/T_steer,
        // so no state inside it is an equilibrium.
        let wanted = nu_dot[0];
        let direction = if wanted != 0.0 {
            wanted.signum()
        } else if nu[0] != 0.0 {
            nu[0].signum()
        } else {
            1.0
        };
        nu_dot[0] = direction * wanted.abs().max(p.min_fin_speed / STEERAGE_TIME_CONSTANT);
        flags |= authority::LOW_FIN_SPEED;
    }
    let force = nu_dot.component_mul(&vehicle.mass_diagonal()) + vehicle.drift_force(state);

    // Invert g'(ν): rudders from the moments, then thrusters take the rest of Y and Z,
    // including the lift the (possibly clamped) rudders actually produce.
    let moment_gain = p.fin_lift * p.fin_arm * speed_sq;
    let delta_s = force[3] / moment_gain;
    let delta_r = force[4] / moment_gain;
    let lift_now = p.fin_lift * nu[0] * nu[0];
    let commanded =
        Vector5::new(force[0], force[1] + lift_now * delta_r, force[2] - lift_now * delta_s, delta_s, delta_r);
    let (mut applied, mut saturated) = vehicle.saturate(&commanded);
    // Thrusters compensate the lift of the clamped rudders, not of the commanded ones.
    if saturated & 0b11000 != 0 {
        let mut redo = commanded;
        redo[1] = force[1] + lift_now * applied[4];
        redo[2] = force[2] - lift_now * applied[3];
        redo[3] = applied[3];
        redo[4] = applied[4];
        let (a2, s2) = vehicle.saturate(&redo);
        applied = a2;
        saturated = s2 | (saturated & 0b11000);
    }
    Inversion { commanded, applied, saturated, authority: flags }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::paper_hull;

    fn setup() -> (Vehicle, State) {
        let mut params = paper_hull().derive();
        // No limits: the linearization must then be exact.
        params.max_thrust = f64::INFINITY;
        params.max_fin_angle = f64::INFINITY;
        let veh = Vehicle::new(params);
        let s = State { eta: Vector5::new(10.0, -5.0, 3.0, 0.2, 2.5), nu: Vector5::new(1.4, -0.2, 0.15, 0.03, -0.06) };
        (veh, s)
    }

    #[test]
    fn inversion_makes_output_acceleration_equal_u() {
        let (veh, s) = setup();
        let u_cmd = Vector5::new(0.05, -0.02, 0.01, -0.004, 0.003);
        let inv = invert(&veh, &s, &u_cmd);
        assert_eq!((inv.saturated, inv.authority), (0, 0));
        let achieved = output_acceleration(&veh, &s, &inv.applied);
        assert!((achieved - u_cmd).norm() < 1e-9, "{}", (achieved - u_cmd).norm());
    }

    #[test]
    fn inversion_agrees_with_the_explicit_decoupling_matrix() {
        // a = Γ⁻¹ (U − L_f² h) by a general LU solve: an independent route to the same a.
        let (veh, s) = setup();
        let u_cmd = Vector5::new(0.05, -0.02, 0.01, -0.004, 0.003);
        let gamma = decoupling_matrix(&veh, &s);
        let a = gamma.lu().solve(&(u_cmd - drift_acceleration(&veh, &s))).unwrap();
        let inv = invert(&veh, &s, &u_cmd);
        assert!((a - inv.applied).norm() < 1e-9 * a.norm());
    }

    #[test]
    fn finite_difference_along_trajectory_gives_u() {
        // Integrate with the held actuator input; the central second difference of η
        // along the trajectory approximates η̈ = U to O(h²).
        let (veh, s0) = setup();
        let u_cmd = Vector5::new(0.05, -0.02, 0.01, -0.004, 0.003);
        let a = invert(&veh, &s0, &u_cmd).applied;
        let h = 1e-3;
        let f = |x: &State| veh.derivative(x, &a);
        let plus = crate::integrate::rk4_step(f, &s0, h);
        let minus = crate::integrate::rk4_step(f, &s0, -h);
        let fd = (plus.eta - s0.eta * 2.0 + minus.eta) / (h * h);
        assert!((fd - u_cmd).norm() < 1e-5, "{}", (fd - u_cmd).norm());
    }

    #[test]
    fn decoupling_matrix_loses_rank_as_surge_vanishes() {
        let (veh, mut s) = setup();
        let det_at = |s: &State| decoupling_matrix(&veh, s).determinant();
        let d1 = det_at(&s);
        s.nu[0] *= 0.5;
        // Two rudder columns, each ∝ u²: det ∝ u⁴.
        assert!((det_at(&s) / d1 - 1.0 / 16.0).abs() < 1e-9);
    }

    #[test]
    fn zero_surge_gives_finite_flagged_command() {
        let (veh, mut s) = setup();
        s.nu[0] = 0.0;
        let inv = invert(&veh, &s, &Vector5::new(0.0, 0.0, 0.0, 0.01, 0.01));
        assert!(inv.applied.iter().all(|x| x.is_finite()));
        assert_eq!(inv.authority & authority::LOW_FIN_SPEED, authority::LOW_FIN_SPEED);
        // At u = 0 the rudders produce no moment at all: η̈ in pitch is then only drift.
        let achieved = output_acceleration(&veh, &s, &inv.applied);
        assert!((achieved[3] - drift_acceleration(&veh, &s)[3]).abs() < 1e-12);
        // And the surge channel crosses the dead zone instead of dwelling in it: in the
        // direction the exact law asks for, at least at u_min / T_steer. The exact law's
        // surge acceleration comes from the same state with the floor switched off.
        let floor = veh.params.min_fin_speed / STEERAGE_TIME_CONSTANT;
        for u_cmd in [Vector5::new(-1.0, 0.0, 0.0, 0.0, 0.0), Vector5::new(0.3, 0.2, 0.0, 0.0, 0.0), Vector5::zeros()] {
            let mut exact_params = veh.params.clone();
            exact_params.min_fin_speed = 0.0;
            let exact = Vehicle::new(exact_params);
            let s_moving = State { nu: Vector5::new(1e-9, s.nu[1], s.nu[2], s.nu[3], s.nu[4]), ..s };
            let wanted = exact.acceleration(&s_moving, &invert(&exact, &s_moving, &u_cmd).applied)[0];
            let got = veh.acceleration(&s, &invert(&veh, &s, &u_cmd).applied)[0];
            let expected = wanted.signum() * wanted.abs().max(floor);
            assert!(
                (got - expected).abs() < 1e-6 * expected.abs().max(1e-3),
                "U {u_cmd}: got {got}, expected {expected}"
            );
        }
    }

    #[test]
    fn vertical_pitch_is_floored_not_nan() {
        let (veh, mut s) = setup();
        s.eta[3] = std::f64::consts::FRAC_PI_2;
        let inv = invert(&veh, &s, &Vector5::repeat(0.01));
        assert!(inv.applied.iter().all(|x| x.is_finite()));
        assert_ne!(inv.authority & authority::PITCH_SINGULAR, 0);
    }

    #[test]
    fn saturated_rudder_lift_is_compensated_by_thrusters() {
        let veh = Vehicle::new(paper_hull().derive());
        // At 0.8 m/s the clamped rudder's side force (734 N) is within the sway thruster's reach.
        let s = State { eta: Vector5::zeros(), nu: Vector5::new(0.8, 0.0, 0.0, 0.0, 0.0) };
        let inv = invert(&veh, &s, &Vector5::new(0.0, 0.0, 0.0, 0.0, 2.0));
        assert_eq!(inv.saturated, 0b10000, "only the rudder clamps");
        let force = veh.actuator_force(&s.nu, &inv.applied);
        // Sway force: only what the thruster needs to cancel the rudder lift (≈ zero net).
        let wanted = veh.drift_force(&s)[1];
        assert!((force[1] - wanted).abs() < 1e-9);
    }
}
