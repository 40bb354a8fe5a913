//! The delayed second-order consensus of the paper's ref. [13]: eq. (27) without the γ
//! term,
//!
//! ```text
//! U_i = −α Σ_j a_ij (σ_i − σ_j) − β Σ_j a_ij (v_i − v_j) − α c_i0 (σ_i − σ_0) − β c_i0 (v_i − v_0)
//! ```
//!
//! Its closed loop is eq. (28) with `C_k = 0`: a retarded (not neutral) system, certified
//! on its own (γ of the scenario plays no part).

use super::{consensus_terms, ClosedLoop, Gains, UnknownVehicle};
use crate::channel::{Delivery, Packet};
use crate::Vector5;

/// The baseline command (see [`super::ControlLaw::command`] for the inputs).
pub fn command(
    gains: &Gains,
    own: &Packet,
    deliveries: &[Delivery],
    offsets: &[Vector5],
) -> Result<Vector5, UnknownVehicle> {
    consensus_terms(gains, own, None, deliveries, offsets)
}

/// Eq. (28) with γ = 0: no acceleration term between followers.
pub fn closed_loop(gains: &Gains) -> ClosedLoop {
    ClosedLoop { position: gains.alpha, velocity: gains.beta, acceleration_between_followers: 0.0 }
}
