//! Controllers on the linearized double integrator η̈ = U: the follower laws as values
//! ([`ControlLaw`], one file each: [`pd`], [`baseline`], [`predictor`]) and the leader's
//! tracker ([`tracker`]).
//!
//! Every follower law takes the same inputs: with σ the pose η (minus the formation
//! offset), v its world-frame rate η̇ and v̇ its world-frame acceleration η̈, all taken at
//! t − τ(t) as the channel delivers them; the follower's own packet of the same delayed
//! step; and [`Present`]: its own state now and the clock, which give every delivered
//! sample its exact age. The PD law and the baseline use the own delayed packet, as in
//! the paper's error system (28), which multiplies the whole E(t − τ), and ignore
//! `Present`; the predictor closes its loop on `Present` and predicts the samples over
//! their ages. Angle differences (θ, ψ) wrap to (−π, π].
//!
//! Each law also states its closed loop in the form the certificate takes
//! ([`ClosedLoop`]: the gains `crates/certify` turns into eq. (28)'s `B_k`, `C_k`), so the
//! certificate is always the certificate of the law that runs. ARCHITECTURE.md, "How to
//! add a law", says what a new law touches.

pub mod baseline;
pub mod pd;
pub mod predictor;
pub mod tracker;

use std::fmt;
use std::str::FromStr;

use crate::channel::{Delivery, Packet};
use crate::{wrap_angle, Vector5};
use serde::{Deserialize, Serialize};

pub use tracker::{tracking_command, TrackerGains};

/// Gains of eq. (27) as the scenario gives them (a law uses those it has: the baseline
/// ignores γ).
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

/// A follower law. Parsed and printed through [`ControlLaw::SPELLINGS`] only (CLI
/// `--controller`, the scenario's `run.controllers`, campaign files, the wire).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(try_from = "String", into = "String")]
pub enum ControlLaw {
    /// The paper's PD law with the acceleration term, eq. (27): [`pd`].
    Pd,
    /// The delayed second-order consensus of ref. [13], eq. (27) without the γ term:
    /// [`baseline`].
    Baseline,
    /// Samples predicted over their exact age, the own present state, the neighbours'
    /// accelerations fed forward (docs/predictor-law.md): [`predictor`]. Not of eq. (28)'s
    /// form: the LMI certificate does not apply (`certify::predictor`).
    Predictor,
}

/// What a follower knows at step n besides the packets: its own present state (its
/// sensors at t_n, never delayed) and the clock. A packet carries its step m, so its
/// age is exactly `(n − m)·T` ([`Present::age`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Present {
    /// The step n being computed.
    pub step: u64,
    /// The control period T, s.
    pub period: f64,
    /// η(t_n).
    pub eta: Vector5,
    /// η̇(t_n) = J(η) ν.
    pub eta_dot: Vector5,
}

impl Present {
    /// The age t_n − t_m of `packet`'s sample, s (negative only for a packet from the
    /// future, which `sim::Agent::check_step` refuses before any law runs).
    pub fn age(&self, packet: &Packet) -> f64 {
        (self.step as f64 - packet.step as f64) * self.period
    }
}

/// The closed loop of a follower law in the form of the error system eq. (28),
/// `Ė = A E + B_k E(t−τ) + C_k Ė(t−τ)` with `B_k = [0 0; −α H_k  −β H_k]`,
/// `H_k = L1k + L2k`, and `C_k = [0 0; 0 −γ L1k]`: the data `crates/certify` builds the
/// matrices from. A law whose closed loop is not of this form needs a new form here and
/// in `certify::system`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ClosedLoop {
    /// α: delayed position errors over `H_k` (leader pinning included).
    pub position: f64,
    /// β: delayed velocity errors over `H_k`.
    pub velocity: f64,
    /// γ: delayed acceleration errors over `L1k` only (between followers; the neutral
    /// term `C_k`). 0 for a law without an acceleration term.
    pub acceleration_between_followers: f64,
}

impl ControlLaw {
    /// Every law, in the order they are listed and run.
    pub const ALL: [ControlLaw; 3] = [ControlLaw::Pd, ControlLaw::Baseline, ControlLaw::Predictor];

    /// The one spelling table: `--controller`, `run.controllers`, the wire, file names.
    pub const SPELLINGS: [(ControlLaw, &'static str); 3] =
        [(ControlLaw::Pd, "pd"), (ControlLaw::Baseline, "baseline"), (ControlLaw::Predictor, "predictor")];

    /// The law's spelling (`pd`, `baseline`, `predictor`).
    pub fn name(self) -> &'static str {
        Self::SPELLINGS.iter().find(|(l, _)| *l == self).map(|(_, s)| *s).unwrap_or("?")
    }

    /// The spellings, `pd, baseline, predictor`, for messages.
    pub fn names() -> String {
        Self::SPELLINGS.iter().map(|(_, s)| *s).collect::<Vec<_>>().join(", ")
    }

    /// The follower's command for follower `own.sender` from its present state and clock
    /// (`present`, used by the predictor only), its own delayed packet and the deliveries
    /// of the same step; γ terms use `own_acceleration` and each delivery's
    /// `acceleration` (the packets' η̈, or with an acceleration playout those of step
    /// n − K, see `channel`). `offsets[i]` is vehicle i's desired pose offset from the
    /// leader (zero for the leader). Deliveries from sender 0 are the leader pinning
    /// (c_i0 terms). A sender without an offset (not in the formation) is an error, not an
    /// index panic.
    pub fn command(
        self,
        gains: &Gains,
        present: &Present,
        own: &Packet,
        own_acceleration: &Vector5,
        deliveries: &[Delivery],
        offsets: &[Vector5],
    ) -> Result<Vector5, UnknownVehicle> {
        match self {
            ControlLaw::Pd => pd::command(gains, own, own_acceleration, deliveries, offsets),
            ControlLaw::Baseline => baseline::command(gains, own, deliveries, offsets),
            ControlLaw::Predictor => predictor::command(gains, present, own, deliveries, offsets),
        }
    }

    /// The law's closed loop with the scenario's gains, for the certificate. For the
    /// predictor these are only the gains it uses: its loop is not eq. (28)'s and
    /// `certify` refuses the LMI for it ([`ControlLaw::has_eq28_loop`]).
    pub fn closed_loop(self, gains: &Gains) -> ClosedLoop {
        match self {
            ControlLaw::Pd => pd::closed_loop(gains),
            ControlLaw::Baseline => baseline::closed_loop(gains),
            ControlLaw::Predictor => predictor::closed_loop(gains),
        }
    }

    /// Whether the law's closed loop is eq. (28) (the delayed own state), the form the
    /// LMI certificate is about. The predictor's is not (docs/predictor-law.md §2).
    pub fn has_eq28_loop(self) -> bool {
        match self {
            ControlLaw::Pd | ControlLaw::Baseline => true,
            ControlLaw::Predictor => false,
        }
    }
}

impl fmt::Display for ControlLaw {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// A law name that is not in [`ControlLaw::SPELLINGS`].
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("unknown control law `{0}`: use one of {laws}", laws = ControlLaw::names())]
pub struct UnknownLaw(pub String);

impl FromStr for ControlLaw {
    type Err = UnknownLaw;
    fn from_str(s: &str) -> Result<Self, UnknownLaw> {
        Self::SPELLINGS
            .iter()
            .find(|(_, name)| *name == s)
            .map(|(l, _)| *l)
            .ok_or_else(|| UnknownLaw(s.chars().take(40).collect()))
    }
}

impl TryFrom<String> for ControlLaw {
    type Error = UnknownLaw;
    fn try_from(s: String) -> Result<Self, UnknownLaw> {
        s.parse()
    }
}

impl From<ControlLaw> for String {
    fn from(l: ControlLaw) -> String {
        l.name().to_string()
    }
}

/// Pose difference with wrapped angles.
pub(crate) fn pose_difference(a: &Vector5, b: &Vector5) -> Vector5 {
    let mut d = a - b;
    d[3] = wrap_angle(d[3]);
    d[4] = wrap_angle(d[4]);
    d
}

/// Eq. (27)'s sum over the step's deliveries, in one pass (the order of the floating-point
/// operations is the one every run so far used, so results are unchanged to the bit):
/// `−α Σ_j a_ij (σ_i − σ_j) − β Σ_j a_ij (v_i − v_j) − α c_i0 (σ_i − σ_0) − β c_i0 (v_i − v_0)`,
/// and with `acceleration` also `−γ Σ_j a_ij (v̇_i − v̇_j)` between followers.
pub(crate) fn consensus_terms(
    gains: &Gains,
    own: &Packet,
    acceleration: Option<&Vector5>,
    deliveries: &[Delivery],
    offsets: &[Vector5],
) -> Result<Vector5, UnknownVehicle> {
    let own_pose = own.eta - offset(offsets, own.sender)?;
    let mut u = Vector5::zeros();
    for d in deliveries {
        let p = &d.packet;
        let pose = pose_difference(&own_pose, &(p.eta - offset(offsets, p.sender)?));
        u -= (pose * gains.alpha + (own.eta_dot - p.eta_dot) * gains.beta) * d.weight;
        if let Some(own_acceleration) = acceleration.filter(|_| p.sender != 0) {
            u -= (own_acceleration - d.acceleration) * (gains.gamma * d.weight);
        }
    }
    Ok(u)
}

/// Vehicle `id`'s offset, or the error naming it.
pub(crate) fn offset(offsets: &[Vector5], id: usize) -> Result<&Vector5, UnknownVehicle> {
    offsets.get(id).ok_or(UnknownVehicle { id, vehicles: offsets.len() })
}

/// A vehicle index that is not in the formation.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
#[error("vehicle {id} is not in the formation (vehicles 0..{vehicles})")]
pub struct UnknownVehicle {
    pub id: usize,
    pub vehicles: usize,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, Serialize, Deserialize)]
    struct Listed {
        laws: Vec<ControlLaw>,
    }

    #[test]
    fn spellings_round_trip_and_cover_every_law() {
        for law in ControlLaw::ALL {
            assert_eq!(law.to_string().parse::<ControlLaw>(), Ok(law));
            let file: Listed = toml::from_str(&format!("laws = [\"{law}\"]")).unwrap();
            assert_eq!(file.laws, vec![law]);
            assert_eq!(toml::to_string(&file).unwrap().trim(), format!("laws = [\"{law}\"]"));
        }
        assert_eq!(ControlLaw::SPELLINGS.len(), ControlLaw::ALL.len());
        assert_eq!("pd".parse(), Ok(ControlLaw::Pd));
        assert_eq!("baseline".parse(), Ok(ControlLaw::Baseline));
        assert_eq!("pid".parse::<ControlLaw>(), Err(UnknownLaw("pid".into())));
        let e = toml::from_str::<Listed>("laws = [\"pid\"]").unwrap_err().to_string();
        assert!(e.contains("unknown control law `pid`: use one of pd, baseline, predictor"), "{e}");
        assert_eq!("predictor".parse(), Ok(ControlLaw::Predictor));
    }

    #[test]
    fn closed_loops_by_hand() {
        let g = Gains { alpha: 0.5, beta: 0.25, gamma: 0.1 };
        let pd = ControlLaw::Pd.closed_loop(&g);
        assert_eq!((pd.position, pd.velocity, pd.acceleration_between_followers), (0.5, 0.25, 0.1));
        let b = ControlLaw::Baseline.closed_loop(&g);
        assert_eq!((b.position, b.velocity, b.acceleration_between_followers), (0.5, 0.25, 0.0));
        assert!(ControlLaw::Pd.has_eq28_loop() && ControlLaw::Baseline.has_eq28_loop());
        assert!(!ControlLaw::Predictor.has_eq28_loop());
    }
}
