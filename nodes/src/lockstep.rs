//! The step protocol of the distributed run, without ROS (docs/distributed.md):
//! [`Hub`] is the acoustic channel's side (which packets it still waits for, which it
//! rejects), [`decide`] the vehicle's (what to do with a "go" it received). Both are
//! plain state machines so the protocol is tested here, and the nodes only move
//! messages.
//!
//! Invariants: the hub accepts at most one packet per vehicle and step, only for the
//! step it asked for, so what it feeds `AcousticChannel::push` is every vehicle's
//! packets in step order — exactly what the in-process run pushes. A vehicle takes
//! step n only on a "go" for n, once, and answers a repeated "go" for its last step by
//! sending the same packet again (never by stepping again): messages are idempotent,
//! so resending them on a timeout cannot change the run.

use crate::counts::{Cause, CauseCounts};
use crate::msg::{AcousticPacket, DeliveryList};
use formation::channel::Packet;
use formation::validation::{PacketGate, Refusal};

/// Why the hub refused a packet. A refused packet is counted and never used.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Reject {
    /// η, η̇ or η̈ holds NaN or infinity.
    NotFinite,
    /// Sender id not in the formation, or not the vehicle of the topic it came on.
    UnknownSender,
    /// Older than the sender's last accepted step.
    StepBackwards,
    /// Same step as the sender's last accepted packet (normal after a resend).
    Duplicate,
    /// Later than the step the hub asked for (the sender cannot have had a "go").
    StepAhead,
    /// Finite but beyond the physical bounds (`formation::validation::PhysicalBounds`).
    OutOfBounds,
    /// Does not continue the sender's previous packet (a jump no vehicle can make).
    Discontinuous,
    /// A packet of step 0 that is not the sender's initial state.
    NotInitialState,
    /// A valid packet 0 from a vehicle already past step 0: its process restarted.
    /// Not a fault of the packet; the channel decides (take it back or abort).
    Restarted,
    /// An absent vehicle's answer to the previous step's rejoin offer, one step late:
    /// not used, but the vehicle is awaited again from the current step on.
    LateRejoin,
}

impl Reject {
    pub const ALL: [Reject; 10] = [
        Reject::NotFinite,
        Reject::UnknownSender,
        Reject::StepBackwards,
        Reject::Duplicate,
        Reject::StepAhead,
        Reject::OutOfBounds,
        Reject::Discontinuous,
        Reject::NotInitialState,
        Reject::Restarted,
        Reject::LateRejoin,
    ];

    fn from_refusal(r: Refusal) -> Self {
        match r {
            Refusal::UnknownVehicle => Reject::UnknownSender,
            Refusal::NotFinite => Reject::NotFinite,
            Refusal::OutOfBounds => Reject::OutOfBounds,
            Refusal::NotInitialState => Reject::NotInitialState,
            // A packet gate never judges delivery lists; a jump is what is left.
            Refusal::Discontinuous | Refusal::WrongDeliveries => Reject::Discontinuous,
        }
    }

    pub fn describe(self) -> &'static str {
        match self {
            Reject::NotFinite => "packet with NaN or infinite state",
            Reject::UnknownSender => "packet from an unknown sender id (or not the vehicle of its topic)",
            Reject::StepBackwards => "packet whose step goes backwards",
            Reject::Duplicate => "duplicate packet (same step twice; expected after a resend)",
            Reject::StepAhead => "packet for a step the channel has not asked for yet",
            Reject::OutOfBounds => "packet with a state beyond the physical bounds",
            Reject::Discontinuous => "packet whose state jumps from the sender's previous one",
            Reject::NotInitialState => "packet of step 0 that is not the sender's initial state",
            Reject::Restarted => "packet 0 from a vehicle already past step 0 (its process restarted)",
            Reject::LateRejoin => "rejoining vehicle's packet one step late (it is awaited again)",
        }
    }
}

impl Cause for Reject {
    const ALL: &'static [Self] = &Reject::ALL;
    fn describe(self) -> &'static str {
        Reject::describe(self)
    }
}

/// Counts of rejected packets by kind.
pub type Rejected = CauseCounts<Reject>;

/// A vehicle's counts of refused delivery lists, by cause (`formation::validation`).
pub type Refused = CauseCounts<Refusal>;

/// Why a vehicle did not act on a delivery list that passed no gate (counted, never used;
/// the refusals of the gates are [`Refused`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Ignored {
    /// Addressed to another receiver, on this vehicle's own topic.
    NotAddressed,
    /// For a step that is neither the next one nor the last one taken (an old repeat,
    /// a step beyond the run, an END or REJOIN that does not fit).
    OutOfTurn,
    /// A repeat of the last step taken that differs from the list taken for it: the
    /// channel resends the very same list, so this one is forged or corrupted (it
    /// arrived after the genuine one, which the gates let through first). Not answered.
    Altered,
}

impl Ignored {
    pub const ALL: [Ignored; 3] = [Ignored::NotAddressed, Ignored::OutOfTurn, Ignored::Altered];

    pub fn describe(self) -> &'static str {
        match self {
            Ignored::NotAddressed => "list addressed to another vehicle",
            Ignored::OutOfTurn => "list for a step neither next nor just taken",
            Ignored::Altered => "repeat of the step just taken that differs from the list taken (forged or corrupted)",
        }
    }
}

impl Cause for Ignored {
    const ALL: &'static [Self] = &Ignored::ALL;
    fn describe(self) -> &'static str {
        Ignored::describe(self)
    }
}

/// A vehicle's counts of ignored delivery lists, by [`Ignored`] cause.
pub type IgnoredCounts = CauseCounts<Ignored>;

/// The channel's lockstep bookkeeping: it has sent the "go" for `step` and waits for
/// every vehicle's packet of that step. What it accepts passes the packet gate too
/// (bounds, initial state, continuity: `formation::validation`).
#[derive(Clone, Debug)]
pub struct Hub {
    step: u64,
    got: Vec<bool>,
    /// False for a vehicle marked absent (paced runs): not waited for.
    present: Vec<bool>,
    last: Vec<Option<u64>>,
    gate: PacketGate,
    pub rejected: Rejected,
}

impl Hub {
    pub fn new(vehicles: usize, gate: PacketGate) -> Self {
        Self {
            step: 0,
            got: vec![false; vehicles],
            present: vec![true; vehicles],
            last: vec![None; vehicles],
            gate,
            rejected: Rejected::default(),
        }
    }

    /// The step whose packets the hub waits for.
    pub fn step(&self) -> u64 {
        self.step
    }

    /// Checks a packet that came on vehicle `topic_vehicle`'s tx topic. Ok(packet) means
    /// accepted: it is the sender's packet of the current step, seen for the first time,
    /// and a state the sender can have.
    pub fn offer(&mut self, topic_vehicle: usize, m: &AcousticPacket) -> Result<Packet, Reject> {
        let verdict = self.check(topic_vehicle, m);
        match verdict {
            Ok(p) => {
                let s = p.sender;
                self.got[s] = true;
                self.present[s] = true;
                self.last[s] = Some(p.step);
                self.gate.accept(&p);
            }
            Err(Reject::LateRejoin) => {
                // Awaited from the current step on; its next packet continues this one.
                let s = m.sender as usize;
                self.present[s] = true;
                self.got[s] = false;
                self.last[s] = Some(m.step);
                self.gate.accept(&crate::convert::packet_from_msg(m));
                self.rejected.count(Reject::LateRejoin);
            }
            Err(r) => {
                self.rejected.count(r);
            }
        }
        verdict
    }

    fn check(&self, topic_vehicle: usize, m: &AcousticPacket) -> Result<Packet, Reject> {
        let s = m.sender as usize;
        if s >= self.got.len() || s != topic_vehicle {
            return Err(Reject::UnknownSender);
        }
        if !crate::convert::packet_is_finite(m) {
            return Err(Reject::NotFinite);
        }
        if m.step == 0 && self.last[s].is_some_and(|l| l >= 1) {
            let p = crate::convert::packet_from_msg(m);
            self.gate.admit(&p).map_err(Reject::from_refusal)?;
            return Err(Reject::Restarted);
        }
        if let Some(last) = self.last[s] {
            if m.step < last {
                return Err(Reject::StepBackwards);
            }
            if m.step == last {
                return Err(Reject::Duplicate);
            }
        }
        if m.step > self.step {
            return Err(Reject::StepAhead);
        }
        let p = crate::convert::packet_from_msg(m);
        if m.step < self.step {
            // Only from a vehicle that was absent and answers a rejoin too late.
            if !self.present[s] && m.step + 1 == self.step {
                self.gate.admit(&p).map_err(Reject::from_refusal)?;
                return Err(Reject::LateRejoin);
            }
            return Err(Reject::StepBackwards);
        }
        self.gate.admit(&p).map_err(Reject::from_refusal)?;
        Ok(p)
    }

    /// True when every present vehicle's packet of the current step has arrived.
    pub fn complete(&self) -> bool {
        self.got.iter().zip(&self.present).all(|(&g, &p)| g || !p)
    }

    /// Present vehicles whose packet of the current step is still missing.
    pub fn missing(&self) -> Vec<usize> {
        (0..self.got.len()).filter(|&v| self.present[v] && !self.got[v]).collect()
    }

    pub fn is_present(&self, v: usize) -> bool {
        self.present.get(v).copied().unwrap_or(false)
    }

    /// Vehicles marked absent, in id order.
    pub fn absent(&self) -> Vec<usize> {
        (0..self.present.len()).filter(|&v| !self.present[v]).collect()
    }

    /// Stops waiting for vehicle `v` (it went silent in a paced run). Its next accepted
    /// packet, of the step in flight, brings it back; that packet must resume from its
    /// last accepted pose exactly (`PacketGate::expect_resume`), since it comes back from
    /// another time.
    pub fn leave(&mut self, v: usize) {
        if v < self.present.len() {
            self.present[v] = false;
            self.got[v] = false;
            self.gate.expect_resume(v);
        }
    }

    /// Moves to the next step (call once [`Hub::complete`]).
    pub fn advance(&mut self) {
        debug_assert!(self.complete());
        self.step += 1;
        self.got.iter_mut().for_each(|g| *g = false);
    }
}

/// What a vehicle does with a message from its rx topic.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Go {
    /// Take step n with these deliveries.
    Step(u64),
    /// Taken back into a paced run at step n: resume there (from the list's `resume`
    /// state unless the vehicle is at step n already), then take it.
    Rejoin(u64),
    /// The channel asks again for the packet of the step just taken: send it again.
    Resend(u64),
    /// A vehicle at step 0 hears a go for a later step: it joined a run in progress.
    Late(u64),
    /// The run is over and complete.
    End,
    /// The channel gave up; the reason names the node that is missing.
    Abort(String),
    /// Not for this vehicle, or not for its turn: ignore (and count).
    Ignore(Ignored),
}

/// Decides what vehicle `id`, whose next step is `next` (of `steps`), does with `m`.
pub fn decide(id: usize, next: u64, steps: u64, m: &DeliveryList) -> Go {
    if m.receiver as usize != id {
        return Go::Ignore(Ignored::NotAddressed);
    }
    match m.status {
        DeliveryList::STATUS_ABORT => Go::Abort(m.reason.clone()),
        DeliveryList::STATUS_END if next == steps => Go::End,
        DeliveryList::STATUS_END => Go::Abort(format!(
            "the channel ended the run after {} steps but this vehicle has taken {next} of {steps}: are all nodes on the same scenario?",
            m.step
        )),
        // (`next − 1`, not `m.step + 1`: a step of u64::MAX from the wire must not overflow.)
        DeliveryList::STATUS_GO | DeliveryList::STATUS_REJOIN if next.checked_sub(1) == Some(m.step) => {
            Go::Resend(m.step)
        }
        DeliveryList::STATUS_GO if m.step == next && next < steps => Go::Step(next),
        DeliveryList::STATUS_GO if next == 0 && m.step > 0 && m.step < steps => Go::Late(m.step),
        DeliveryList::STATUS_REJOIN if m.step < steps => Go::Rejoin(m.step),
        _ => Go::Ignore(Ignored::OutOfTurn),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::msg::Header;

    fn packet(sender: u32, step: u64) -> AcousticPacket {
        AcousticPacket {
            header: Header { stamp: Default::default(), frame_id: String::new() },
            sender,
            step,
            eta: [0.0; 5],
            eta_dot: [0.0; 5],
            eta_ddot: [0.0; 5],
        }
    }

    fn hub(vehicles: usize) -> Hub {
        Hub::new(vehicles, PacketGate::new(Default::default(), 0.05, vehicles))
    }

    #[test]
    fn hub_waits_for_every_vehicle_then_advances() {
        let mut hub = hub(3);
        assert!(hub.offer(0, &packet(0, 0)).is_ok());
        assert!(hub.offer(2, &packet(2, 0)).is_ok());
        assert!(!hub.complete());
        assert_eq!(hub.missing(), vec![1]);
        assert!(hub.offer(1, &packet(1, 0)).is_ok());
        assert!(hub.complete());
        hub.advance();
        assert_eq!(hub.step(), 1);
        assert_eq!(hub.missing(), vec![0, 1, 2]);
    }

    #[test]
    fn hub_rejects_each_kind_and_counts_it() {
        let mut hub = hub(3);
        for v in 0..3 {
            hub.offer(v, &packet(v as u32, 0)).unwrap();
        }
        hub.advance();
        for v in 0..3 {
            hub.offer(v, &packet(v as u32, 1)).unwrap();
        }
        hub.advance();
        let mut nan = packet(1, 2);
        nan.eta_dot[3] = f64::NAN;
        assert_eq!(hub.offer(1, &nan), Err(Reject::NotFinite));
        let mut inf = packet(1, 2);
        inf.eta[0] = f64::INFINITY;
        assert_eq!(hub.offer(1, &inf), Err(Reject::NotFinite));
        assert_eq!(hub.offer(1, &packet(7, 2)), Err(Reject::UnknownSender));
        assert_eq!(hub.offer(1, &packet(2, 2)), Err(Reject::UnknownSender), "sender must match its topic");
        assert_eq!(hub.offer(1, &packet(1, 0)), Err(Reject::Restarted), "a valid packet 0 past step 0");
        assert_eq!(hub.offer(1, &packet(1, 1)), Err(Reject::Duplicate));
        assert_eq!(hub.offer(1, &packet(1, 3)), Err(Reject::StepAhead));
        assert_eq!(hub.missing(), vec![0, 1, 2], "nothing rejected was taken");
        // Issue 10: a forged packet of the right sender and step, η + 5 m or 1e300, was
        // taken and the genuine one then dropped as a duplicate.
        let mut jump = packet(1, 2);
        jump.eta[0] += 5.0;
        assert_eq!(hub.offer(1, &jump), Err(Reject::Discontinuous));
        let mut huge = packet(1, 2);
        huge.eta = [1e300; 5];
        assert_eq!(hub.offer(1, &huge), Err(Reject::OutOfBounds));
        assert!(hub.offer(1, &packet(1, 2)).is_ok(), "the genuine packet is still taken");
        assert_eq!(hub.offer(1, &packet(1, 2)), Err(Reject::Duplicate));
        assert_eq!(hub.rejected.get(Reject::NotFinite), 2);
        assert_eq!(hub.rejected.get(Reject::Duplicate), 2);
        assert_eq!(hub.rejected.get(Reject::Discontinuous), 1);
        assert_eq!(hub.rejected.get(Reject::OutOfBounds), 1);
        assert_eq!(hub.rejected.total(), 10);
        let mut r = Rejected::default();
        assert!(r.count(Reject::Duplicate) && !r.count(Reject::Duplicate), "first occurrence is flagged once");
    }

    #[test]
    fn hub_rejects_old_steps_and_takes_back_a_late_rejoin() {
        let mut hub = hub(2);
        for n in 0..3 {
            for v in 0..2 {
                hub.offer(v, &packet(v as u32, n)).unwrap();
            }
            hub.advance();
        }
        assert_eq!(hub.offer(1, &packet(1, 1)), Err(Reject::StepBackwards));
        // Vehicle 1 drops out at step 3; its answer to the rejoin offer of step 3 comes
        // when the hub is at 4: not used, but vehicle 1 is awaited again from step 4.
        hub.leave(1);
        assert_eq!(hub.absent(), vec![1]);
        hub.offer(0, &packet(0, 3)).unwrap();
        assert!(hub.complete(), "the absent vehicle is not waited for");
        hub.advance();
        assert_eq!(hub.offer(1, &packet(1, 3)), Err(Reject::LateRejoin));
        assert_eq!(hub.absent(), Vec::<usize>::new());
        assert_eq!(hub.missing(), vec![0, 1]);
        assert!(hub.offer(1, &packet(1, 4)).is_ok());
    }

    fn go(receiver: u32, status: u8, step: u64) -> DeliveryList {
        DeliveryList {
            header: Header { stamp: Default::default(), frame_id: String::new() },
            status,
            receiver,
            step,
            topology: 1,
            delay: 0.0,
            deliveries: vec![],
            reason: "vehicle 3 missing".into(),
            absent: vec![],
            resume: vec![],
        }
    }

    #[test]
    fn vehicle_steps_once_resends_and_ends() {
        let g = DeliveryList::STATUS_GO;
        assert_eq!(decide(2, 5, 10, &go(2, g, 5)), Go::Step(5));
        assert_eq!(decide(2, 6, 10, &go(2, g, 5)), Go::Resend(5), "a repeated go is answered, not stepped");
        assert_eq!(decide(2, 7, 10, &go(2, g, 5)), Go::Ignore(Ignored::OutOfTurn));
        assert_eq!(decide(2, 5, 10, &go(1, g, 5)), Go::Ignore(Ignored::NotAddressed), "not ours");
        assert_eq!(decide(2, 10, 10, &go(2, DeliveryList::STATUS_END, 10)), Go::End);
        assert!(matches!(decide(2, 4, 10, &go(2, DeliveryList::STATUS_END, 10)), Go::Abort(_)));
        assert_eq!(decide(2, 4, 10, &go(2, DeliveryList::STATUS_ABORT, 4)), Go::Abort("vehicle 3 missing".into()));
        assert_eq!(decide(2, 10, 10, &go(2, g, 10)), Go::Ignore(Ignored::OutOfTurn), "no step past the end");
        assert_eq!(decide(2, 0, 10, &go(2, g, 6)), Go::Late(6), "a restarted vehicle hears a run in progress");
        let r = DeliveryList::STATUS_REJOIN;
        assert_eq!(decide(2, 0, 10, &go(2, r, 6)), Go::Rejoin(6));
        assert_eq!(decide(2, 6, 10, &go(2, r, 6)), Go::Rejoin(6), "at step n already: taken as a go");
        assert_eq!(decide(2, 7, 10, &go(2, r, 6)), Go::Resend(6));
        assert_eq!(decide(2, 0, 10, &go(2, r, 10)), Go::Ignore(Ignored::OutOfTurn));
        assert_eq!(
            decide(2, 3, 10, &go(2, g, u64::MAX)),
            Go::Ignore(Ignored::OutOfTurn),
            "no overflow on a step from the wire"
        );
        assert_eq!(decide(2, 0, 10, &go(2, r, u64::MAX)), Go::Ignore(Ignored::OutOfTurn));
    }
}
