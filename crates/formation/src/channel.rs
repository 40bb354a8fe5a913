//! Acoustic channel semantics: which sample of a sender a receiver holds at a step.
//!
//! Time is the control grid t_n = n T. At step n every vehicle sends the packet of its
//! own step n (η, η̇, η̈ at t_n). The receiver at step n holds, over a link that is up
//! in the topology in force at t_n, the sender's packet of step
//!
//! ```text
//! m(n) = n − k(n),   k(n) = max(1, ⌈τ(t_n) / T⌉)
//! ```
//!
//! i.e. the newest packet stamped ≤ t_n − τ(t_n), and never the current one (a packet
//! needs at least one period to cross). Nothing is delivered over a link that is down,
//! nor before the sender's first packet exists (m < 0). The effective delay t_n − t_m
//! is therefore τ(t_n) rounded up to the grid, at least T: it lies in
//! [max(τ, T), τ + T), and between grid points it grows with slope 1. The certificate
//! must cover h_d = τ_max + T (see docs/certification.md).
//!
//! The distributed acoustic-channel node runs this same code.

use crate::Vector5;
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;

/// Time-varying delay τ(t).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum DelayModel {
    /// τ(t) = amplitude · |sin(angular_rate · t)|. The paper prints 0.8 sin t, which is
    /// negative half of the time; a delay cannot be, so the magnitude is taken.
    AbsSine { amplitude: f64, angular_rate: f64 },
    /// τ(t) = value.
    Constant { value: f64 },
}

impl DelayModel {
    pub fn at(&self, t: f64) -> f64 {
        match *self {
            DelayModel::AbsSine { amplitude, angular_rate } => amplitude * (angular_rate * t).sin().abs(),
            DelayModel::Constant { value } => value,
        }
    }

    /// Upper bound h of τ(t).
    pub fn max(&self) -> f64 {
        match *self {
            DelayModel::AbsSine { amplitude, .. } => amplitude,
            DelayModel::Constant { value } => value,
        }
    }

    /// Upper bound of |τ̇(t)| (where it exists).
    pub fn max_rate(&self) -> f64 {
        match *self {
            DelayModel::AbsSine { amplitude, angular_rate } => amplitude * angular_rate,
            DelayModel::Constant { .. } => 0.0,
        }
    }
}

/// Sampling of the delay on the control grid.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ChannelTiming {
    pub period: f64,
    pub delay: DelayModel,
}

impl ChannelTiming {
    /// Steps of lag k(n) ≥ 1 at step n.
    pub fn lag_steps(&self, n: u64) -> u64 {
        let tau = self.delay.at(n as f64 * self.period);
        // The relative slack keeps a delay that is an exact multiple of T from being
        // bumped one step by rounding.
        let k = (tau / self.period - 1e-9).ceil();
        (k.max(1.0)) as u64
    }

    /// The sender step whose packet a receiver holds at step n, if any.
    pub fn delivered_step(&self, n: u64) -> Option<u64> {
        n.checked_sub(self.lag_steps(n))
    }

    /// How many past packets a sender's history must keep.
    pub fn history_len(&self) -> usize {
        (self.delay.max() / self.period).ceil() as usize + 2
    }
}

/// What a vehicle sends over the acoustic channel at one step: its output state in
/// the world frame, which is what the linearized double integrator sees.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Packet {
    pub sender: usize,
    pub step: u64,
    /// η = (x, y, z, θ, ψ), NED, rad.
    pub eta: Vector5,
    /// η̇ = J(η) ν (world-frame rates, not body velocities).
    pub eta_dot: Vector5,
    /// η̈ = J̇ν + J ν̇ under the input applied from this step on.
    pub eta_ddot: Vector5,
}

/// A sender's recent packets, indexed by step.
#[derive(Clone, Debug)]
pub struct PacketHistory {
    packets: VecDeque<Packet>,
    capacity: usize,
}

impl PacketHistory {
    pub fn new(capacity: usize) -> Self {
        Self { packets: VecDeque::with_capacity(capacity), capacity }
    }

    /// Appends the packet of the next step; returns false (and keeps nothing) if its step
    /// does not follow the last one.
    pub fn push(&mut self, packet: Packet) -> bool {
        if let Some(last) = self.packets.back() {
            if packet.step != last.step + 1 {
                return false;
            }
        }
        if self.packets.len() == self.capacity {
            self.packets.pop_front();
        }
        self.packets.push_back(packet);
        true
    }

    pub fn at(&self, step: u64) -> Option<&Packet> {
        let first = self.packets.front()?.step;
        let idx = step.checked_sub(first)? as usize;
        self.packets.get(idx)
    }

    pub fn latest_step(&self) -> Option<u64> {
        self.packets.back().map(|p| p.step)
    }
}

/// One delivery to a receiver at a step: a link weight and the delayed packet.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Delivery {
    pub receiver: usize,
    pub weight: f64,
    pub packet: Packet,
}

/// The channel between all vehicles: packet histories and the delivery rule.
#[derive(Clone, Debug)]
pub struct AcousticChannel {
    pub timing: ChannelTiming,
    histories: Vec<PacketHistory>,
}

impl AcousticChannel {
    pub fn new(timing: ChannelTiming, vehicles: usize) -> Self {
        let cap = timing.history_len();
        Self { timing, histories: (0..vehicles).map(|_| PacketHistory::new(cap)).collect() }
    }

    pub fn push(&mut self, packet: Packet) -> bool {
        match self.histories.get_mut(packet.sender) {
            Some(h) => h.push(packet),
            None => false,
        }
    }

    pub fn history(&self, vehicle: usize) -> &PacketHistory {
        &self.histories[vehicle]
    }

    /// Deliveries to `receiver` at step n over the links of `topology` (in link order).
    pub fn deliveries_to(&self, n: u64, receiver: usize, topology: &crate::topology::Topology) -> Vec<Delivery> {
        let Some(m) = self.timing.delivered_step(n) else { return Vec::new() };
        topology
            .links_into(receiver)
            .filter_map(|link| {
                let packet = *self.histories.get(link.from)?.at(m)?;
                Some(Delivery { receiver, weight: link.weight, packet })
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn timing() -> ChannelTiming {
        ChannelTiming { period: 0.05, delay: DelayModel::AbsSine { amplitude: 0.8, angular_rate: 1.0 } }
    }

    #[test]
    fn delivered_sample_is_newest_before_delayed_time() {
        let t = timing();
        for n in 0..2000u64 {
            let tn = n as f64 * 0.05;
            let tau = t.delay.at(tn);
            if let Some(m) = t.delivered_step(n) {
                let tm = m as f64 * 0.05;
                let eff = tn - tm;
                // Newest grid sample stamped at or before t − τ, and at least one period old.
                assert!(eff >= tau - 1e-9 && eff >= 0.05 - 1e-12, "n {n}");
                assert!(eff < tau.max(0.05) + 0.05 + 1e-9, "n {n}");
                if n > 1 && tau > 0.05 {
                    assert!(tm + 0.05 > tn - tau - 1e-9, "not the newest at n {n}");
                }
            }
        }
    }

    #[test]
    fn hand_computed_lags() {
        let t = timing();
        // t = 0: τ = 0, lag = 1 (minimum one period).
        assert_eq!(t.lag_steps(0), 1);
        assert_eq!(t.delivered_step(0), None);
        // t = 1.55: τ = 0.8 sin 1.55 = 0.79993…, /0.05 = 15.9986 → 16 steps.
        assert_eq!(t.lag_steps(31), 16);
        // Constant 0.1 s (exact multiple of T): 2 steps, not 3.
        let c = ChannelTiming { period: 0.05, delay: DelayModel::Constant { value: 0.1 } };
        assert_eq!(c.lag_steps(100), 2);
    }

    #[test]
    fn paper_delay_is_never_negative() {
        let d = timing().delay;
        assert!((0..10_000).all(|i| d.at(i as f64 * 0.013) >= 0.0));
        assert_eq!(d.max(), 0.8);
    }

    #[test]
    fn history_refuses_gaps_and_evicts_oldest() {
        let p = |step| Packet {
            sender: 0,
            step,
            eta: Vector5::zeros(),
            eta_dot: Vector5::zeros(),
            eta_ddot: Vector5::zeros(),
        };
        let mut h = PacketHistory::new(3);
        assert!(h.push(p(0)) && h.push(p(1)) && h.push(p(2)) && h.push(p(3)));
        assert!(!h.push(p(5)));
        assert!(h.at(0).is_none());
        assert_eq!(h.at(3).unwrap().step, 3);
    }
}
