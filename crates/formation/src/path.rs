//! The leader's reference path, paper eq. (40), in NED.
//!
//! The paper writes x = 60 cos(0.002πt), y = 60 sin(0.002πt), z = −0.03t with z negative
//! under water; in NED that is a depth growing at 0.03 m/s. Its text says the formation
//! moves at 1.5 m/s, but eq. (40) gives 60 · 0.002π ≈ 0.377 m/s horizontally: we follow
//! the equation. The heading reference is the course (tangent) and the pitch reference
//! zero: the vehicle dives on its heave thruster and keeps level, because at 0.38 m/s the
//! stern planes cannot hold the −4.5° flight-path angle against the metacentric moment.

use crate::Vector5;
use serde::{Deserialize, Serialize};

/// A reference: η_d, η̇_d, η̈_d at one time.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Reference {
    pub eta: Vector5,
    pub eta_dot: Vector5,
    pub eta_ddot: Vector5,
}

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Helix {
    /// Radius (m). Paper: 60.
    pub radius: f64,
    /// Angular rate (rad/s). Paper: 0.002π.
    pub angular_rate: f64,
    /// Depth rate (m/s, positive down). Paper: 0.03.
    pub dive_rate: f64,
}

impl Helix {
    pub fn at(&self, t: f64) -> Reference {
        let (r, w) = (self.radius, self.angular_rate);
        let (s, c) = (w * t).sin_cos();
        // Course of a counter-clockwise (seen from above, x north y east) circle.
        let course = w * t + std::f64::consts::FRAC_PI_2 * w.signum();
        Reference {
            eta: Vector5::new(r * c, r * s, self.dive_rate * t, 0.0, course),
            eta_dot: Vector5::new(-r * w * s, r * w * c, self.dive_rate, 0.0, w),
            eta_ddot: Vector5::new(-r * w * w * c, -r * w * w * s, 0.0, 0.0, 0.0),
        }
    }

    /// Horizontal speed along the path (m/s).
    pub fn speed(&self) -> f64 {
        (self.radius * self.angular_rate).abs()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn derivatives_match_finite_differences() {
        let h = Helix { radius: 60.0, angular_rate: 0.002 * std::f64::consts::PI, dive_rate: 0.03 };
        let t = 123.4;
        let dt = 1e-3;
        let (a, b, c) = (h.at(t - dt), h.at(t), h.at(t + dt));
        assert!(((c.eta - a.eta) / (2.0 * dt) - b.eta_dot).norm() < 1e-7);
        assert!(((c.eta_dot - a.eta_dot) / (2.0 * dt) - b.eta_ddot).norm() < 1e-9);
        // Heading is the course: the velocity points along ψ.
        let psi = b.eta[4];
        let v = b.eta_dot;
        assert!((v[1].atan2(v[0]) - crate::wrap_angle(psi)).abs() < 1e-12);
        assert!((h.speed() - 0.37699).abs() < 1e-4);
    }
}
