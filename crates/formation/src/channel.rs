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
//! [max(τ, T), τ + T); the control computed from it is held for one more period, so
//! in continuous time the delay grows with slope 1 between grid points up to
//! (k_max + 1)·T, k_max = max(1, ⌈τ_max / T⌉) ([`ChannelTiming::max_effective_delay`],
//! 0.85 s for the paper's channel): the bound the certificate must cover
//! (docs/certification.md §5, §9).
//!
//! Acceleration playout (optional, docs/certification.md §5.1): the η̈ terms of eq. (27)
//! (the neighbours' and the receiver's own) are then taken from step n − K for a fixed
//! K ≥ k_max, not from m(n). Each vehicle holds its input over a period, so η̈ of the
//! linearized model is piecewise constant on the grid and η̈(t_{n−K}) held over
//! [t_n, t_{n+1}) *is* η̈(t − K·T): a constant delay, no sawtooth, which is what lets the
//! delay-rate-free certificate cover the sampled channel with the paper's γ > 0.
//!
//! The modem channel (`[channel] model = "modem"`, [`crate::modem`]) keeps these
//! semantics with its own delay, [`DelayModel::Epoch`] (m(n) = (⌊n/C⌋ − 1)·C, in
//! integers), and its own links: [`AcousticChannel::begin_step`] lets the modems decide
//! each cycle's fates, [`AcousticChannel::links_up`] says which links delivered.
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
    /// The modem channel's epochs (`crate::modem`): the samples of the cycle that began
    /// at E_k = k·cycle are used from E_{k+1} to E_{k+2}, so τ(t) = t − E_{⌊t/cycle⌋−1},
    /// a sawtooth of slope 1 from one cycle to two. Derived from `[channel.modem]`,
    /// never written in a scenario's `delay`.
    #[serde(skip)]
    Epoch { cycle: f64 },
}

impl DelayModel {
    pub fn at(&self, t: f64) -> f64 {
        match *self {
            DelayModel::AbsSine { amplitude, angular_rate } => amplitude * (angular_rate * t).sin().abs(),
            DelayModel::Constant { value } => value,
            DelayModel::Epoch { cycle } => {
                // The slack keeps t = k·cycle on the grid from falling one cycle short.
                let k = (t / cycle + 1e-9).floor();
                t - (k - 1.0) * cycle
            }
        }
    }

    /// Upper bound h of τ(t).
    pub fn max(&self) -> f64 {
        match *self {
            DelayModel::AbsSine { amplitude, .. } => amplitude,
            DelayModel::Constant { value } => value,
            DelayModel::Epoch { cycle } => 2.0 * cycle,
        }
    }

    /// Upper bound of |τ̇(t)| (where it exists).
    pub fn max_rate(&self) -> f64 {
        match *self {
            DelayModel::AbsSine { amplitude, angular_rate } => amplitude * angular_rate,
            DelayModel::Constant { .. } => 0.0,
            DelayModel::Epoch { .. } => 1.0,
        }
    }
}

/// Sampling of the delay on the control grid.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ChannelTiming {
    pub period: f64,
    pub delay: DelayModel,
    /// Acceleration playout K (steps): the η̈ terms use step n − K (module docs);
    /// `None`: η̈ of the delivered packet, eq. (27) as printed.
    pub acceleration_playout: Option<u64>,
}

impl ChannelTiming {
    /// Control steps per modem cycle C, for the epoch delay (an integer: `scenario`
    /// checks that the cycle is a whole number of periods).
    pub fn cycle_steps(&self) -> Option<u64> {
        match self.delay {
            DelayModel::Epoch { cycle } => Some((cycle / self.period).round() as u64),
            _ => None,
        }
    }

    /// Steps of lag k(n) ≥ 1 at step n.
    pub fn lag_steps(&self, n: u64) -> u64 {
        if let Some(c) = self.cycle_steps() {
            // In integers: m(n) = (⌊n/C⌋ − 1)·C; before the first epoch is in, a lag
            // past n (nothing delivered).
            return n % c + c;
        }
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

    /// The largest lag k(n) any step can have, max(1, ⌈τ_max / T⌉) (epochs: 2C − 1).
    pub fn max_lag_steps(&self) -> u64 {
        if let Some(c) = self.cycle_steps() {
            return 2 * c - 1;
        }
        let k = (self.delay.max() / self.period - 1e-9).ceil();
        (k.max(1.0)) as u64
    }

    /// Supremum of the continuous-time delay of what the control uses: the largest lag
    /// plus the period over which the control is held, (k_max + 1)·T.
    pub fn max_effective_delay(&self) -> f64 {
        (self.max_lag_steps() + 1) as f64 * self.period
    }

    /// The step whose η̈ the law uses at step n: n − K with a playout, else m(n); `None`
    /// before that step exists (the term is then taken as 0: zero initial acceleration).
    pub fn acceleration_step(&self, n: u64) -> Option<u64> {
        match self.acceleration_playout {
            Some(k) => n.checked_sub(k),
            None => self.delivered_step(n),
        }
    }

    /// The η̈ of a sender the law uses at step n, given its delivered packet and its
    /// history: the packet's own, or with a playout that of step n − K (0 before it).
    pub fn acceleration(&self, n: u64, delivered: &Packet, history: &PacketHistory) -> Vector5 {
        match self.acceleration_playout {
            None => delivered.eta_ddot,
            Some(_) => self.acceleration_step(n).and_then(|k| history.at(k)).map_or(Vector5::zeros(), |p| p.eta_ddot),
        }
    }

    /// How many past packets a sender's history must keep.
    pub fn history_len(&self) -> usize {
        let lag = (self.delay.max() / self.period).ceil() as usize;
        lag.max(self.acceleration_playout.unwrap_or(0) as usize) + 2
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

/// One delivery to a receiver at a step: a link weight, the delayed packet, and the
/// sender's η̈ the law uses (the packet's, or with a playout that of step n − K).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Delivery {
    pub receiver: usize,
    pub weight: f64,
    pub packet: Packet,
    pub acceleration: Vector5,
}

/// The channel between all vehicles: packet histories and the delivery rule, and with
/// the modem model ([`crate::modem`]) the modems that decide which links are up.
#[derive(Clone, Debug)]
pub struct AcousticChannel {
    pub timing: ChannelTiming,
    histories: Vec<PacketHistory>,
    modem: Option<crate::modem::ModemChannel>,
}

impl AcousticChannel {
    /// The paper's channel: links up as the topology in force says.
    pub fn new(timing: ChannelTiming, vehicles: usize) -> Self {
        let cap = timing.history_len();
        Self { timing, histories: (0..vehicles).map(|_| PacketHistory::new(cap)).collect(), modem: None }
    }

    /// This channel with its modems deciding which links are up (the scenario's
    /// `AcousticChannel::for_scenario`, in `crate::scenario`, builds them).
    pub(crate) fn with_modems(mut self, modem: crate::modem::ModemChannel) -> Self {
        self.modem = Some(modem);
        self
    }

    pub fn modem(&self) -> Option<&crate::modem::ModemChannel> {
        self.modem.as_ref()
    }

    /// Call once at each step n before its deliveries: the modems decide the fates of
    /// the cycle that ended at t_n (if one did), from the vehicles' packets.
    pub fn begin_step(&mut self, n: u64) {
        let histories = &self.histories;
        if let Some(m) = &mut self.modem {
            m.begin_step(n, |v, step| histories.get(v)?.at(step).map(|p| [p.eta[0], p.eta[1], p.eta[2]]));
        }
    }

    /// The links up at this step: the modems' (links whose epoch frame arrived), else
    /// `scheduled`, the topology in force.
    pub fn links_up<'a>(&'a self, scheduled: &'a crate::topology::Topology) -> &'a crate::topology::Topology {
        match &self.modem {
            Some(m) => m.links_up(),
            None => scheduled,
        }
    }

    pub fn push(&mut self, packet: Packet) -> bool {
        match self.histories.get_mut(packet.sender) {
            Some(h) => h.push(packet),
            None => false,
        }
    }

    pub fn history(&self, vehicle: usize) -> Option<&PacketHistory> {
        self.histories.get(vehicle)
    }

    /// Forgets a sender's packets: it left the run and comes back at a later step, whose
    /// packet [`AcousticChannel::push`] then takes as a new start.
    pub fn restart(&mut self, sender: usize) {
        if let Some(h) = self.histories.get_mut(sender) {
            *h = PacketHistory::new(self.timing.history_len());
        }
    }

    /// Deliveries to `receiver` at step n over the links of `topology` (in link order).
    pub fn deliveries_to(&self, n: u64, receiver: usize, topology: &crate::topology::Topology) -> Vec<Delivery> {
        let Some(m) = self.timing.delivered_step(n) else { return Vec::new() };
        topology
            .links_into(receiver)
            .filter_map(|link| {
                let history = self.histories.get(link.from)?;
                let packet = *history.at(m)?;
                let acceleration = self.timing.acceleration(n, &packet, history);
                Some(Delivery { receiver, weight: link.weight, packet, acceleration })
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn timing() -> ChannelTiming {
        ChannelTiming {
            period: 0.05,
            delay: DelayModel::AbsSine { amplitude: 0.8, angular_rate: 1.0 },
            acceleration_playout: None,
        }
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
        let c = ChannelTiming { period: 0.05, delay: DelayModel::Constant { value: 0.1 }, acceleration_playout: None };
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

    #[test]
    fn effective_delay_bound_is_lag_plus_hold() {
        // Paper channel: τ_max = 0.8 = 16 T, so k_max = 16 and the bound is 17 T = 0.85 s.
        assert_eq!(timing().max_lag_steps(), 16);
        assert!((timing().max_effective_delay() - 0.85).abs() < 1e-12);
        // τ_max = 0.81 s: k_max = 17, bound 0.90 s (τ_max + T would undercount).
        let t = ChannelTiming { delay: DelayModel::AbsSine { amplitude: 0.81, angular_rate: 1.0 }, ..timing() };
        assert_eq!(t.max_lag_steps(), 17);
        assert!((t.max_effective_delay() - 0.9).abs() < 1e-12);
        // Every sampled lag stays within k_max, and the held delay below the bound.
        for n in 0..20_000u64 {
            assert!(t.lag_steps(n) <= t.max_lag_steps());
            assert!(((t.lag_steps(n) + 1) as f64) * t.period <= t.max_effective_delay() + 1e-12);
        }
    }

    #[test]
    fn playout_takes_acceleration_exactly_k_steps_old() {
        use crate::topology::{Link, Topology};
        let timing = ChannelTiming { acceleration_playout: Some(17), ..timing() };
        assert_eq!(timing.history_len(), 19);
        let mut ch = AcousticChannel::new(timing, 2);
        let p = |sender, step: u64| Packet {
            sender,
            step,
            eta: Vector5::repeat(step as f64),
            eta_dot: Vector5::zeros(),
            eta_ddot: Vector5::repeat(1000.0 + step as f64),
        };
        let topo = Topology { followers: 1, links: vec![Link { from: 0, to: 1, weight: 1.0 }] };
        for n in 0..40u64 {
            let d = ch.deliveries_to(n, 1, &topo);
            if let Some(m) = timing.delivered_step(n) {
                assert_eq!(d.len(), 1, "n {n}");
                assert_eq!(d[0].packet.step, m);
                // η̈ of step n − 17, or 0 before that step exists.
                let want = if n >= 17 { 1000.0 + (n - 17) as f64 } else { 0.0 };
                assert_eq!(d[0].acceleration, Vector5::repeat(want), "n {n}");
            } else {
                assert!(d.is_empty());
            }
            assert!(ch.push(p(0, n)));
        }
        // Without a playout the acceleration is the delivered packet's.
        let mut ch = AcousticChannel::new(ChannelTiming { acceleration_playout: None, ..timing }, 2);
        for n in 0..40u64 {
            for d in ch.deliveries_to(n, 1, &topo) {
                assert_eq!(d.acceleration, d.packet.eta_ddot);
            }
            ch.push(p(0, n));
        }
    }
}
