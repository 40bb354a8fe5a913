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

use crate::msg::{AcousticPacket, DeliveryList};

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
}

impl Reject {
    pub const ALL: [Reject; 5] =
        [Reject::NotFinite, Reject::UnknownSender, Reject::StepBackwards, Reject::Duplicate, Reject::StepAhead];

    pub fn describe(self) -> &'static str {
        match self {
            Reject::NotFinite => "packet with NaN or infinite state",
            Reject::UnknownSender => "packet from an unknown sender id (or not the vehicle of its topic)",
            Reject::StepBackwards => "packet whose step goes backwards",
            Reject::Duplicate => "duplicate packet (same step twice; expected after a resend)",
            Reject::StepAhead => "packet for a step the channel has not asked for yet",
        }
    }

    fn index(self) -> usize {
        Reject::ALL.iter().position(|&r| r == self).expect("listed")
    }
}

/// Counts of rejected packets by kind.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Rejected {
    counts: [u64; 5],
}

impl Rejected {
    /// Counts one; returns true the first time this kind occurs (log it then).
    pub fn count(&mut self, r: Reject) -> bool {
        let c = &mut self.counts[r.index()];
        *c += 1;
        *c == 1
    }
    pub fn get(&self, r: Reject) -> u64 {
        self.counts[r.index()]
    }
    pub fn total(&self) -> u64 {
        self.counts.iter().sum()
    }
}

/// The channel's lockstep bookkeeping: it has sent the "go" for `step` and waits for
/// every vehicle's packet of that step.
#[derive(Clone, Debug)]
pub struct Hub {
    step: u64,
    got: Vec<bool>,
    last: Vec<Option<u64>>,
    pub rejected: Rejected,
}

impl Hub {
    pub fn new(vehicles: usize) -> Self {
        Self { step: 0, got: vec![false; vehicles], last: vec![None; vehicles], rejected: Rejected::default() }
    }

    /// The step whose packets the hub waits for.
    pub fn step(&self) -> u64 {
        self.step
    }

    /// Checks a packet that came on vehicle `topic_vehicle`'s tx topic. Ok(()) means
    /// accepted: it is the sender's packet of the current step, seen for the first time.
    pub fn offer(&mut self, topic_vehicle: usize, m: &AcousticPacket) -> Result<(), Reject> {
        let verdict = self.check(topic_vehicle, m);
        match verdict {
            Ok(()) => {
                let s = m.sender as usize;
                self.got[s] = true;
                self.last[s] = Some(m.step);
            }
            Err(r) => {
                self.rejected.count(r);
            }
        }
        verdict
    }

    fn check(&self, topic_vehicle: usize, m: &AcousticPacket) -> Result<(), Reject> {
        let s = m.sender as usize;
        if s >= self.got.len() || s != topic_vehicle {
            return Err(Reject::UnknownSender);
        }
        if !crate::convert::packet_is_finite(m) {
            return Err(Reject::NotFinite);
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
        // m.step < self.step cannot reach here: every vehicle's last is step − 1 then.
        Ok(())
    }

    /// True when every vehicle's packet of the current step has arrived.
    pub fn complete(&self) -> bool {
        self.got.iter().all(|&g| g)
    }

    /// Vehicles whose packet of the current step is still missing.
    pub fn missing(&self) -> Vec<usize> {
        self.got.iter().enumerate().filter(|(_, &g)| !g).map(|(v, _)| v).collect()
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
    /// The channel asks again for the packet of the step just taken: send it again.
    Resend(u64),
    /// The run is over and complete.
    End,
    /// The channel gave up; the reason names the node that is missing.
    Abort(String),
    /// Not for this vehicle, or an old repeat: ignore.
    Ignore,
}

/// Decides what vehicle `id`, whose next step is `next` (of `steps`), does with `m`.
pub fn decide(id: usize, next: u64, steps: u64, m: &DeliveryList) -> Go {
    if m.receiver as usize != id {
        return Go::Ignore;
    }
    match m.status {
        DeliveryList::STATUS_ABORT => Go::Abort(m.reason.clone()),
        DeliveryList::STATUS_END if next == steps => Go::End,
        DeliveryList::STATUS_END => Go::Abort(format!(
            "the channel ended the run after {} steps but this vehicle has taken {next} of {steps}: are all nodes on the same scenario?",
            m.step
        )),
        DeliveryList::STATUS_GO if m.step == next && next < steps => Go::Step(next),
        DeliveryList::STATUS_GO if m.step + 1 == next => Go::Resend(m.step),
        _ => Go::Ignore,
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

    #[test]
    fn hub_waits_for_every_vehicle_then_advances() {
        let mut hub = Hub::new(3);
        assert_eq!(hub.offer(0, &packet(0, 0)), Ok(()));
        assert_eq!(hub.offer(2, &packet(2, 0)), Ok(()));
        assert!(!hub.complete());
        assert_eq!(hub.missing(), vec![1]);
        assert_eq!(hub.offer(1, &packet(1, 0)), Ok(()));
        assert!(hub.complete());
        hub.advance();
        assert_eq!(hub.step(), 1);
        assert_eq!(hub.missing(), vec![0, 1, 2]);
    }

    #[test]
    fn hub_rejects_each_kind_and_counts_it() {
        let mut hub = Hub::new(3);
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
        assert_eq!(hub.offer(1, &packet(1, 0)), Err(Reject::StepBackwards));
        assert_eq!(hub.offer(1, &packet(1, 1)), Err(Reject::Duplicate));
        assert_eq!(hub.offer(1, &packet(1, 3)), Err(Reject::StepAhead));
        assert_eq!(hub.missing(), vec![0, 1, 2], "nothing rejected was taken");
        assert_eq!(hub.offer(1, &packet(1, 2)), Ok(()));
        assert_eq!(hub.offer(1, &packet(1, 2)), Err(Reject::Duplicate));
        assert_eq!(hub.rejected.get(Reject::NotFinite), 2);
        assert_eq!(hub.rejected.get(Reject::Duplicate), 2);
        assert_eq!(hub.rejected.total(), 8);
        let mut r = Rejected::default();
        assert!(r.count(Reject::Duplicate) && !r.count(Reject::Duplicate), "first occurrence is flagged once");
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
        }
    }

    #[test]
    fn vehicle_steps_once_resends_and_ends() {
        let g = DeliveryList::STATUS_GO;
        assert_eq!(decide(2, 5, 10, &go(2, g, 5)), Go::Step(5));
        assert_eq!(decide(2, 6, 10, &go(2, g, 5)), Go::Resend(5), "a repeated go is answered, not stepped");
        assert_eq!(decide(2, 7, 10, &go(2, g, 5)), Go::Ignore);
        assert_eq!(decide(2, 5, 10, &go(1, g, 5)), Go::Ignore, "not ours");
        assert_eq!(decide(2, 10, 10, &go(2, DeliveryList::STATUS_END, 10)), Go::End);
        assert!(matches!(decide(2, 4, 10, &go(2, DeliveryList::STATUS_END, 10)), Go::Abort(_)));
        assert_eq!(decide(2, 4, 10, &go(2, DeliveryList::STATUS_ABORT, 4)), Go::Abort("vehicle 3 missing".into()));
        assert_eq!(decide(2, 10, 10, &go(2, g, 10)), Go::Ignore, "no step past the end");
    }
}
