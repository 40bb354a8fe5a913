//! The 5-DOF AUV model of the paper's eq. (1):
//!
//! ```text
//! η̇ = J(η) ν
//! M ν̇ = g'(ν) a − C(ν) ν − D(ν) ν − g(η)
//! ```
//!
//! η = (x, y, z, θ, ψ) in a north-east-down world frame, ν = (u, v, w, q, r) in the
//! forward-right-down body frame, roll φ and roll rate p held at zero (the paper's
//! assumption). The body origin is the centre of gravity, so the rigid-body mass
//! matrix is diagonal. `a` = (T_u, T_v, T_w, δ_s, δ_r) are the actuator inputs:
//! stern main thruster, sway and heave auxiliary thrusters (N), horizontal (stern
//! plane) and vertical rudder angles (rad).
//!
//! The coefficients the paper takes from its ref. [14] are derived here from the hull
//! geometry (a prolate spheroid with the paper's mass, length and water density), in
//! the manner of Fossen's REMUS 100 model; see `docs/vehicle.md` for every step.
//! Functions return derivatives and leave integration to [`crate::integrate`].

use crate::{Matrix5, Vector5};
use serde::{Deserialize, Serialize};

/// Geometry and design choices from which every model coefficient is derived.
/// Units SI; angles in the file are in degrees where the name says so.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HullSpec {
    /// Vehicle mass m (kg). Paper Table 1: 5783.1.
    pub mass: f64,
    /// Hull length L (m). Paper Table 1: 5.
    pub length: f64,
    /// Water density ρ (kg/m³). Paper Table 1: 1025.
    pub water_density: f64,
    /// Gravity (m/s²).
    pub gravity: f64,
    /// Buoyancy over weight, B/W (1 = neutrally buoyant).
    pub buoyancy_ratio: f64,
    /// Vertical distance of the centre of buoyancy above the centre of gravity (m).
    pub metacentric_height: f64,
    /// Top speed (m/s) reached at full surge thrust; calibrates the surge drag. Table 1: 6 kn.
    pub top_speed: f64,
    /// Share of the top-speed surge drag carried by the linear term (0..1).
    pub surge_linear_drag_share: f64,
    /// Cross-flow drag coefficient of the hull section (Hoerner's cylinder value ≈ 1.1).
    pub crossflow_drag_coefficient: f64,
    /// Time constant of the linear sway and heave damping (s), as in Fossen's REMUS 100.
    pub sway_heave_time_constant: f64,
    /// Damping ratio of the linear pitch damping against the metacentric restoring moment.
    pub pitch_damping_ratio: f64,
    /// Time constant of the linear yaw damping (s).
    pub yaw_time_constant: f64,
    /// Planform area of each rudder, both blades of the pair (vertical and horizontal alike) (m²).
    pub fin_area: f64,
    /// Effective aspect ratio of a rudder, for its lift slope.
    pub fin_aspect_ratio: f64,
    /// Distance of the rudders' centre of pressure aft of the centre of gravity (m).
    pub fin_arm: f64,
    /// Thrust limit of each thruster (N). Table 1: 1000.
    pub max_thrust: f64,
    /// Rudder angle limit (deg). Table 1: 35.
    pub max_fin_angle_deg: f64,
    /// Below this surge speed (m/s) the rudders are treated as having the authority
    /// they have at this speed when the linearization is inverted (see `linearization`).
    pub min_fin_speed: f64,
}

/// Coefficients of the 5-DOF model, all derived from a [`HullSpec`]. Magnitudes are
/// positive; signs are applied in the equations.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VehicleParams {
    /// Semi-axes of the equivalent prolate spheroid, a = L/2 and b (m).
    pub semi_axes: [f64; 2],
    pub mass: f64,
    /// Rigid-body inertia about the pitch and yaw axes (kg·m²).
    pub inertia: [f64; 2],
    /// Added mass (−X_u̇, −Y_v̇, −Z_ẇ, −M_q̇, −N_ṙ) from Lamb's k-factors.
    pub added_mass: [f64; 5],
    /// Linear damping (−X_u, −Y_v, −Z_w, −M_q, −N_r).
    pub linear_damping: [f64; 5],
    /// Quadratic damping (−X_u|u|, −Y_v|v|, −Z_w|w|, −M_q|q|, −N_r|r|).
    pub quadratic_damping: [f64; 5],
    /// Weight W and buoyancy B (N).
    pub weight: f64,
    pub buoyancy: f64,
    /// Centre of buoyancy above the centre of gravity (m).
    pub metacentric_height: f64,
    /// Rudder lift per radian per (m/s)², K = ½ ρ A C_Lα (N/(rad·m²/s²)).
    pub fin_lift: f64,
    /// Rudder arm aft of the centre of gravity (m).
    pub fin_arm: f64,
    pub max_thrust: f64,
    /// Rudder limit (rad).
    pub max_fin_angle: f64,
    pub min_fin_speed: f64,
}

/// Lamb's k-factors of a prolate spheroid with semi-axes a > b (Fossen 2021, §8.4.2):
/// (k1 axial, k2 transverse, k' rotational).
pub fn lamb_k_factors(a: f64, b: f64) -> (f64, f64, f64) {
    let e = (1.0 - (b / a).powi(2)).sqrt();
    let log_term = ((1.0 + e) / (1.0 - e)).ln();
    let alpha0 = 2.0 * (1.0 - e * e) / e.powi(3) * (0.5 * log_term - e);
    let beta0 = 1.0 / (e * e) - (1.0 - e * e) / (2.0 * e.powi(3)) * log_term;
    let k1 = alpha0 / (2.0 - alpha0);
    let k2 = beta0 / (2.0 - beta0);
    let k_rot = e.powi(4) * (beta0 - alpha0) / ((2.0 - e * e) * (2.0 * e * e - (2.0 - e * e) * (beta0 - alpha0)));
    (k1, k2, k_rot)
}

impl HullSpec {
    /// Derives every model coefficient; see `docs/vehicle.md` for the equations.
    pub fn derive(&self) -> VehicleParams {
        let m = self.mass;
        let rho = self.water_density;
        let weight = m * self.gravity;
        let buoyancy = self.buoyancy_ratio * weight;
        // Spheroid of the displaced volume ∇ = B/(ρ g), with a = L/2.
        let volume = buoyancy / (rho * self.gravity);
        let a = self.length / 2.0;
        let b = (3.0 * volume / (4.0 * std::f64::consts::PI * a)).sqrt();
        let inertia_transverse = m / 5.0 * (a * a + b * b);
        let (k1, k2, k_rot) = lamb_k_factors(a, b);
        let displaced_mass = rho * volume;
        let added_mass = [
            k1 * displaced_mass,
            k2 * displaced_mass,
            k2 * displaced_mass,
            k_rot * inertia_transverse,
            k_rot * inertia_transverse,
        ];
        let mass_total = [
            m + added_mass[0],
            m + added_mass[1],
            m + added_mass[2],
            inertia_transverse + added_mass[3],
            inertia_transverse + added_mass[4],
        ];
        // Surge: X_u U + X_uu U² = T_max at the top speed U.
        let top = self.top_speed;
        let surge_linear = self.surge_linear_drag_share * self.max_thrust / top;
        let surge_quadratic = (1.0 - self.surge_linear_drag_share) * self.max_thrust / (top * top);
        // Cross-flow drag of the spheroid: ½ρ C_dc ∫ 2R(x) dx = ½ρ C_dc π a b, and for the
        // rotations ½ρ C_dc ∫ 2R(x)|x|³ dx = ½ρ C_dc (8/15) b a⁴.
        let half_rho_cd = 0.5 * rho * self.crossflow_drag_coefficient;
        let crossflow = half_rho_cd * std::f64::consts::PI * a * b;
        let crossflow_rot = half_rho_cd * 8.0 / 15.0 * b * a.powi(4);
        let pitch_stiffness = self.metacentric_height * buoyancy;
        let linear_damping = [
            surge_linear,
            mass_total[1] / self.sway_heave_time_constant,
            mass_total[2] / self.sway_heave_time_constant,
            2.0 * self.pitch_damping_ratio * (pitch_stiffness * mass_total[3]).sqrt(),
            mass_total[4] / self.yaw_time_constant,
        ];
        // Lift slope of a low-aspect-ratio fin (Whicker & Fehlner, as in Fossen's REMUS 100).
        let ar = self.fin_aspect_ratio;
        let lift_slope = 1.8 * std::f64::consts::PI * ar / (1.8 + (ar * ar + 4.0).sqrt());
        VehicleParams {
            semi_axes: [a, b],
            mass: m,
            inertia: [inertia_transverse, inertia_transverse],
            added_mass,
            linear_damping,
            quadratic_damping: [surge_quadratic, crossflow, crossflow, crossflow_rot, crossflow_rot],
            weight,
            buoyancy,
            metacentric_height: self.metacentric_height,
            fin_lift: 0.5 * rho * self.fin_area * lift_slope,
            fin_arm: self.fin_arm,
            max_thrust: self.max_thrust,
            max_fin_angle: self.max_fin_angle_deg.to_radians(),
            min_fin_speed: self.min_fin_speed,
        }
    }
}

/// State of one vehicle: pose η (world, NED) and velocity ν (body, FRD).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct State {
    pub eta: Vector5,
    pub nu: Vector5,
}

/// Actuator inputs a = (T_u, T_v, T_w, δ_s, δ_r): thrusts (N), rudder angles (rad).
pub type Actuators = Vector5;

/// The model with its constant matrices precomputed.
#[derive(Clone, Debug)]
pub struct Vehicle {
    pub params: VehicleParams,
    /// Diagonal of M = M_RB + M_A.
    mass_diag: Vector5,
}

impl Vehicle {
    pub fn new(params: VehicleParams) -> Self {
        let p = &params;
        let mass_diag = Vector5::new(
            p.mass + p.added_mass[0],
            p.mass + p.added_mass[1],
            p.mass + p.added_mass[2],
            p.inertia[0] + p.added_mass[3],
            p.inertia[1] + p.added_mass[4],
        );
        Self { params, mass_diag }
    }

    /// Inertia matrix M = M_RB + M_A (diagonal: origin at CG, hull symmetric fore-aft
    /// in the added mass, port-starboard and top-bottom).
    pub fn mass_matrix(&self) -> Matrix5 {
        Matrix5::from_diagonal(&self.mass_diag)
    }

    pub fn mass_diagonal(&self) -> Vector5 {
        self.mass_diag
    }

    /// C(ν)ν, rigid-body plus added-mass Coriolis and centripetal terms. With a diagonal
    /// M this is Kirchhoff's form [ν₂ × p₁; ν₁ × p₁ + ν₂ × p₂] (Fossen eq. 6.43) with
    /// p = 0, the roll row dropped. It contains the Munk moments (m₁₁ − m₃₃)uw and
    /// (m₂₂ − m₁₁)uv. It does no work: νᵀC(ν)ν = 0.
    pub fn coriolis(&self, nu: &Vector5) -> Vector5 {
        let m = &self.mass_diag;
        let (u, v, w, q, r) = (nu[0], nu[1], nu[2], nu[3], nu[4]);
        Vector5::new(
            m[2] * w * q - m[1] * v * r,
            m[0] * u * r,
            -m[0] * u * q,
            (m[0] - m[2]) * u * w,
            (m[1] - m[0]) * u * v,
        )
    }

    /// The matrix C(ν) whose product with ν is [`Self::coriolis`] (skew-symmetric).
    pub fn coriolis_matrix(&self, nu: &Vector5) -> Matrix5 {
        let m = &self.mass_diag;
        let (u, v, w) = (nu[0], nu[1], nu[2]);
        // Rows: surge, sway, heave, pitch, yaw; columns u, v, w, q, r.
        #[rustfmt::skip]
        let c = Matrix5::new(
            0.0,          0.0,          0.0,          m[2] * w,  -m[1] * v,
            0.0,          0.0,          0.0,          0.0,        m[0] * u,
            0.0,          0.0,          0.0,         -m[0] * u,   0.0,
           -m[2] * w,     0.0,          m[0] * u,     0.0,        0.0,
            m[1] * v,    -m[0] * u,     0.0,          0.0,        0.0,
        );
        c
    }

    /// D(ν)ν: linear plus quadratic damping of each degree of freedom, plus the lift of
    /// the tail fins at zero deflection. A fin at x = −l meets the local cross-flow
    /// v − l r (vertical fins) and w + l q (horizontal fins) and pushes against it with
    /// K |u| times that velocity: the weathervane force that keeps a finned hull pointed
    /// into the flow against the Munk moments, and an extra yaw and pitch damping. The
    /// fin term dissipates: its power is −K|u|(v_f² + w_f²) ≤ 0.
    pub fn damping(&self, nu: &Vector5) -> Vector5 {
        let p = &self.params;
        let mut d = Vector5::from_fn(|i, _| (p.linear_damping[i] + p.quadratic_damping[i] * nu[i].abs()) * nu[i]);
        let (k, l) = (p.fin_lift * nu[0].abs(), p.fin_arm);
        let side = k * (nu[1] - l * nu[4]);
        let down = k * (nu[2] + l * nu[3]);
        // Fin forces −side (sway), −down (heave) at x = −l; moments N = −l·Y, M = l·Z.
        d[1] += side;
        d[2] += down;
        d[3] += l * down;
        d[4] -= l * side;
        d
    }

    /// g(η): weight and buoyancy with the centre of buoyancy BG above the CG (Fossen eq. 4.6
    /// with φ = 0): (W−B) sin θ, 0, −(W−B) cos θ, BG·B sin θ, 0.
    pub fn restoring(&self, eta: &Vector5) -> Vector5 {
        let p = &self.params;
        let (s, c) = eta[3].sin_cos();
        let excess = p.weight - p.buoyancy;
        Vector5::new(excess * s, 0.0, -excess * c, p.metacentric_height * p.buoyancy * s, 0.0)
    }

    /// Actuator matrix g'(ν): columns for T_u, T_v, T_w, δ_s, δ_r. The rudders' lift
    /// K u² δ acts at the arm l aft of the CG: the stern plane pushes the stern down
    /// (+Z, nose-up moment +M = l K u² δ_s), the vertical rudder pushes it to port
    /// (−Y, moment +N = l K u² δ_r).
    pub fn actuator_matrix(&self, nu: &Vector5) -> Matrix5 {
        let k = self.params.fin_lift * nu[0] * nu[0];
        let l = self.params.fin_arm;
        #[rustfmt::skip]
        let g = Matrix5::new(
            1.0, 0.0, 0.0, 0.0,    0.0,
            0.0, 1.0, 0.0, 0.0,   -k,
            0.0, 0.0, 1.0, k,      0.0,
            0.0, 0.0, 0.0, l * k,  0.0,
            0.0, 0.0, 0.0, 0.0,    l * k,
        );
        g
    }

    /// Generalized force g'(ν) a, without building the matrix.
    pub fn actuator_force(&self, nu: &Vector5, a: &Actuators) -> Vector5 {
        let k = self.params.fin_lift * nu[0] * nu[0];
        let l = self.params.fin_arm;
        Vector5::new(a[0], a[1] - k * a[4], a[2] + k * a[3], l * k * a[3], l * k * a[4])
    }

    /// Every term of M ν̇ but the actuators: n(η, ν) = C(ν)ν + D(ν)ν + g(η).
    pub fn drift_force(&self, state: &State) -> Vector5 {
        self.coriolis(&state.nu) + self.damping(&state.nu) + self.restoring(&state.eta)
    }

    /// ν̇ = M⁻¹ (g'a − C(ν)ν − D(ν)ν − g(η)).
    pub fn acceleration(&self, state: &State, a: &Actuators) -> Vector5 {
        (self.actuator_force(&state.nu, a) - self.drift_force(state)).component_div(&self.mass_diag)
    }

    /// (η̇, ν̇) of eq. (1).
    pub fn derivative(&self, state: &State, a: &Actuators) -> State {
        State { eta: kinematics(&state.eta) * state.nu, nu: self.acceleration(state, a) }
    }

    /// Clamps actuator commands to their limits and says which were clamped (bit i for
    /// input i).
    pub fn saturate(&self, a: &Actuators) -> (Actuators, u8) {
        let p = &self.params;
        let mut out = *a;
        let mut flags = 0u8;
        for i in 0..5 {
            let limit = if i < 3 { p.max_thrust } else { p.max_fin_angle };
            if out[i].abs() > limit {
                out[i] = limit.copysign(out[i]);
                flags |= 1 << i;
            }
        }
        (out, flags)
    }
}

/// Rotation body → NED with roll zero: R = R_z(ψ) R_y(θ).
pub fn rotation(theta: f64, psi: f64) -> nalgebra::Matrix3<f64> {
    let (st, ct) = theta.sin_cos();
    let (sp, cp) = psi.sin_cos();
    nalgebra::Matrix3::new(cp * ct, -sp, cp * st, sp * ct, cp, sp * st, -st, 0.0, ct)
}

/// J(η) of eq. (1) for the 5-DOF model: diag(R_z(ψ)R_y(θ), T) with θ̇ = q and
/// ψ̇ = r / cos θ (φ = p = 0). Singular at θ = ±90°.
pub fn kinematics(eta: &Vector5) -> Matrix5 {
    let mut j = Matrix5::zeros();
    j.fixed_view_mut::<3, 3>(0, 0).copy_from(&rotation(eta[3], eta[4]));
    j[(3, 3)] = 1.0;
    j[(4, 4)] = 1.0 / eta[3].cos();
    j
}

/// J̇(η, ν) ν, computed exactly from ∂J/∂θ θ̇ + ∂J/∂ψ ψ̇ with θ̇ = q, ψ̇ = r/cos θ.
pub fn kinematics_rate_times_nu(eta: &Vector5, nu: &Vector5) -> Vector5 {
    let (theta, psi) = (eta[3], eta[4]);
    let (st, ct) = theta.sin_cos();
    let (sp, cp) = psi.sin_cos();
    let (u, v, w, q, r) = (nu[0], nu[1], nu[2], nu[3], nu[4]);
    let theta_dot = q;
    let psi_dot = r / ct;
    // ∂R/∂θ and ∂R/∂ψ applied to ν₁.
    let d_theta = nalgebra::Vector3::new(-cp * st * u + cp * ct * w, -sp * st * u + sp * ct * w, -ct * u - st * w);
    let d_psi = nalgebra::Vector3::new(-sp * ct * u - cp * v - sp * st * w, cp * ct * u - sp * v + cp * st * w, 0.0);
    let lin = d_theta * theta_dot + d_psi * psi_dot;
    // d/dt (r / cos θ) = ṙ/cos θ + r q sin θ / cos² θ: the second term is J̇ν.
    Vector5::new(lin[0], lin[1], lin[2], 0.0, r * q * st / (ct * ct))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::paper_hull;

    fn vehicle() -> Vehicle {
        Vehicle::new(paper_hull().derive())
    }

    #[test]
    fn lamb_factors_match_tabulated_values() {
        // Fossen (2021), Table 8.2 / Imlay (1961): L/D = 5 gives k1 ≈ 0.059, k2 ≈ 0.895,
        // k' ≈ 0.699; a sphere (limit) gives k1 = k2 = 0.5, k' = 0.
        let (k1, k2, kr) = lamb_k_factors(5.0, 1.0);
        assert!((k1 - 0.059).abs() < 2e-3, "k1 {k1}");
        assert!((k2 - 0.895).abs() < 2e-3, "k2 {k2}");
        assert!((kr - 0.699).abs() < 3e-3, "k' {kr}");
        let (k1, k2, kr) = lamb_k_factors(1.0, 0.9999);
        assert!((k1 - 0.5).abs() < 1e-3 && (k2 - 0.5).abs() < 1e-3 && kr.abs() < 1e-3);
    }

    #[test]
    fn spheroid_displaces_the_mass_when_neutral() {
        let p = paper_hull().derive();
        let [a, b] = p.semi_axes;
        let volume = 4.0 / 3.0 * std::f64::consts::PI * a * b * b;
        assert!((volume * 1025.0 - 5783.1).abs() < 1e-6);
    }

    #[test]
    fn coriolis_does_no_work_and_matches_its_matrix() {
        let veh = vehicle();
        let nu = Vector5::new(1.3, -0.4, 0.2, 0.05, -0.08);
        let c = veh.coriolis(&nu);
        assert!(nu.dot(&c).abs() < 1e-9 * c.norm());
        let cm = veh.coriolis_matrix(&nu);
        assert!((cm * nu - c).norm() < 1e-9 * c.norm());
        assert!((cm + cm.transpose()).norm() < 1e-12, "C(ν) skew-symmetric");
    }

    #[test]
    fn kinetic_energy_is_conserved_without_forces() {
        // With no damping, fin lift, restoring force or thrust, only C(ν) acts; ½νᵀMν is constant.
        let mut params = paper_hull().derive();
        params.linear_damping = [0.0; 5];
        params.quadratic_damping = [0.0; 5];
        params.metacentric_height = 0.0;
        params.fin_lift = 0.0;
        let veh = Vehicle::new(params);
        let m = veh.mass_matrix();
        let mut s = State { eta: Vector5::zeros(), nu: Vector5::new(1.0, 0.3, -0.2, 0.02, 0.04) };
        let e0 = 0.5 * s.nu.dot(&(m * s.nu));
        let zero = Vector5::zeros();
        for _ in 0..2000 {
            s = crate::integrate::rk4_step(|x| veh.derivative(x, &zero), &s, 0.01);
        }
        let e1 = 0.5 * s.nu.dot(&(m * s.nu));
        assert!(((e1 - e0) / e0).abs() < 1e-8, "energy drift {}", (e1 - e0) / e0);
    }

    #[test]
    fn kinematics_rate_matches_finite_difference() {
        let eta = Vector5::new(1.0, 2.0, 3.0, 0.3, -1.1);
        let nu = Vector5::new(1.2, -0.3, 0.25, 0.07, -0.05);
        let eta_dot = kinematics(&eta) * nu;
        let h = 1e-6;
        let j_plus = kinematics(&(eta + eta_dot * h));
        let j_minus = kinematics(&(eta - eta_dot * h));
        let fd = (j_plus - j_minus) * nu / (2.0 * h);
        assert!((fd - kinematics_rate_times_nu(&eta, &nu)).norm() < 1e-8);
    }

    #[test]
    fn full_thrust_settles_at_six_knots() {
        let veh = vehicle();
        let mut s = State { eta: Vector5::zeros(), nu: Vector5::zeros() };
        let a = Vector5::new(veh.params.max_thrust, 0.0, 0.0, 0.0, 0.0);
        for _ in 0..6000 {
            s = crate::integrate::rk4_step(|x| veh.derivative(x, &a), &s, 0.1);
        }
        let knots = s.nu[0] / 0.514_444;
        assert!((knots - 6.0).abs() < 1e-3, "top speed {knots} kn");
    }

    #[test]
    fn damping_dissipates() {
        let veh = vehicle();
        for nu in [
            Vector5::new(1.3, -0.4, 0.2, 0.05, -0.08),
            Vector5::new(-0.5, 0.3, -0.2, -0.1, 0.2),
            Vector5::new(0.0, 0.4, 0.0, 0.0, 0.1),
        ] {
            assert!(nu.dot(&veh.damping(&nu)) > 0.0, "D(ν)ν must oppose ν: {nu}");
        }
    }

    #[test]
    fn fins_make_the_hull_weathervane() {
        // Directional stability: the fins' yaw moment per unit u·v beats the Munk moment
        // (m22 − m11) u v, so a hull sliding sideways turns into the flow.
        let veh = vehicle();
        let m = veh.mass_diagonal();
        assert!(veh.params.fin_lift * veh.params.fin_arm > m[1] - m[0]);
        let nu = Vector5::new(0.3, 0.3, 0.0, 0.0, 0.0);
        // Net yaw acceleration towards the velocity (positive r turns the nose to starboard,
        // where the vehicle is sliding).
        let s = State { eta: Vector5::zeros(), nu };
        assert!(veh.acceleration(&s, &Vector5::zeros())[4] > 0.0);
    }

    #[test]
    fn actuator_force_matches_matrix() {
        let veh = vehicle();
        let nu = Vector5::new(1.5, 0.1, 0.0, 0.0, 0.0);
        let a = Vector5::new(100.0, -50.0, 20.0, 0.1, -0.2);
        assert!((veh.actuator_matrix(&nu) * a - veh.actuator_force(&nu, &a)).norm() < 1e-9);
    }

    #[test]
    fn saturation_clamps_and_flags() {
        let veh = vehicle();
        let (a, flags) = veh.saturate(&Vector5::new(1500.0, -10.0, -2000.0, 1.0, 0.1));
        assert_eq!(flags, 0b01101);
        assert_eq!(a[0], 1000.0);
        assert_eq!(a[2], -1000.0);
        assert!((a[3] - 35f64.to_radians()).abs() < 1e-15);
        assert_eq!(a[4], 0.1);
    }
}
