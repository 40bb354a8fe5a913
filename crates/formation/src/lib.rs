//! The maths of the project, in the order of the paper and of the data flow:
//! [`model`] (eq. 1) → [`linearization`] (eqs. 2–18) → [`control`] (eq. 27) →
//! [`channel`] (delay and sampling) and [`topology`] (Markov-switching graphs) →
//! [`sim`] (one process runs the whole formation) → [`metrics`].
//!
//! Invariants: nothing here knows of ROS, async runtimes, wall-clock time or the
//! environment; randomness comes from the scenario's seed; only [`files`] touches
//! the file system.
#![allow(confusable_idents, mixed_script_confusables)]

pub mod campaign;
pub mod channel;
pub mod control;
pub mod files;
pub mod generate;
pub mod graph;
pub mod integrate;
pub mod linearization;
pub mod metrics;
pub mod model;
pub mod modem;
pub mod path;
pub mod record;
pub mod rng;
pub mod scenario;
pub mod sim;
pub mod topology;
pub mod validation;

/// Five-vector of the 5-DOF model: (x, y, z, θ, ψ) or (u, v, w, q, r) or forces.
pub type Vector5 = nalgebra::SVector<f64, 5>;
/// 5 × 5 matrix of the 5-DOF model.
pub type Matrix5 = nalgebra::SMatrix<f64, 5, 5>;

/// Smallest signed angle: wraps to (−π, π] (Fossen's `ssa`).
pub fn wrap_angle(angle: f64) -> f64 {
    use std::f64::consts::PI;
    let wrapped = (angle + PI).rem_euclid(2.0 * PI) - PI;
    // rem_euclid maps to [−π, π); the half-open side we want is (−π, π].
    if wrapped == -PI {
        PI
    } else {
        wrapped
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    #[test]
    fn wrap_angle_is_half_open_at_minus_pi() {
        assert_eq!(wrap_angle(PI), PI);
        assert_eq!(wrap_angle(-PI), PI);
        assert!((wrap_angle(3.0 * PI / 2.0) + PI / 2.0).abs() < 1e-12);
        assert!((wrap_angle(-7.0) - (-7.0 + 2.0 * PI)).abs() < 1e-12);
        assert_eq!(wrap_angle(0.25), 0.25);
    }
}
