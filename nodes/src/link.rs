//! What the step protocol needs from the middleware, as two small traits, so the
//! protocol ([`crate::vehicle_node`], [`crate::channel_node`]) runs the same over DDS
//! (`ros::links`) and over the in-memory network of the unit tests ([`memory`]), where
//! time is simulated and losses, delays, deaths and restarts are scripted.
//!
//! Time is a [`Duration`] since an origin the driver chooses; nodes never read a clock
//! themselves: every `poll` is handed `now`, and answers when it wants to be polled
//! again ([`Poll::Pending`]).

use crate::msg::{AcousticPacket, Clock, DeliveryList, LinkStatistics, TopologyState};
use std::time::Duration;

/// A node's answer to one poll.
#[derive(Clone, Debug, PartialEq)]
pub enum Poll<T> {
    /// Poll again when a message arrives or at `until` at the latest.
    Pending { until: Duration },
    /// Done.
    Ready(T),
}

/// A vehicle's side: its rx topic in, its tx topic out.
pub trait VehicleLink {
    /// The next message of /auvN/acoustic/rx, if one is waiting.
    fn take(&mut self) -> Option<DeliveryList>;
    /// Publishes on /auvN/acoustic/tx.
    fn send(&mut self, packet: &AcousticPacket);
}

/// The channel's side: every vehicle's tx topic in; rx topics, topology, statistics and
/// /clock out.
pub trait ChannelLink {
    /// The next packet from any tx topic, with the vehicle whose topic it came on.
    fn take(&mut self) -> Option<(usize, AcousticPacket)>;
    /// Publishes on vehicle `to`'s rx topic.
    fn send(&mut self, to: usize, list: &DeliveryList);
    fn topology(&mut self, state: &TopologyState);
    fn statistics(&mut self, stats: &LinkStatistics);
    fn clock(&mut self, clock: &Clock);
    /// The goes `send` queued are complete for now: a batching link publishes them as
    /// one message here; a link of one topic per vehicle has already sent them.
    fn flush(&mut self) {}
    /// Where a packet of vehicle `v` came from (for log lines).
    fn source(&self, v: usize) -> String {
        crate::names::tx(v)
    }
    /// The recorder's latest word on /formation/recorder/stored: how many steps, from
    /// step 0 on, it holds every vehicle's telemetry of (None: nothing heard yet, it has
    /// not matched every topic it records). Only read when the run waits for it.
    fn recorder_stored(&mut self) -> Option<u64> {
        None
    }
}

/// The monotonic wall clock of a process, from the moment it is made.
pub struct WallClock {
    origin: std::time::Instant,
}

impl WallClock {
    pub fn new() -> Self {
        Self { origin: std::time::Instant::now() }
    }
    pub fn now(&self) -> Duration {
        self.origin.elapsed()
    }
    /// The instant of a time of this clock (for blocking waits).
    pub fn instant(&self, t: Duration) -> std::time::Instant {
        self.origin + t
    }
}

impl Default for WallClock {
    fn default() -> Self {
        Self::new()
    }
}

/// Time spent in the middleware by a [`ChannelLink`]: every call timed, summed.
/// Wraps the DDS link in the channel binary, so its summary can say where a step goes
/// (publishing = serialising + the DDS write, in `send` or, batched, in `flush`;
/// taking = the DDS read + deserialising).
pub struct TimedChannelLink<L> {
    pub inner: L,
    /// Summed time in `send`, `flush`, `topology`, `statistics` and `clock`.
    pub publishing: Duration,
    /// Summed time in `take` (empty takes included: polling an empty reader is a cost
    /// of the design too), and the packets it returned.
    pub taking: Duration,
    pub taken: u64,
}

impl<L> TimedChannelLink<L> {
    pub fn new(inner: L) -> Self {
        Self { inner, publishing: Duration::ZERO, taking: Duration::ZERO, taken: 0 }
    }
    /// Forgets what was summed (the start-up's traffic is not the lockstep's).
    pub fn reset(&mut self) {
        (self.publishing, self.taking, self.taken) = (Duration::ZERO, Duration::ZERO, 0);
    }
    fn publish(&mut self, f: impl FnOnce(&mut L)) {
        let t = std::time::Instant::now();
        f(&mut self.inner);
        self.publishing += t.elapsed();
    }
}

impl<L: ChannelLink> ChannelLink for TimedChannelLink<L> {
    fn take(&mut self) -> Option<(usize, AcousticPacket)> {
        let t = std::time::Instant::now();
        let m = self.inner.take();
        self.taking += t.elapsed();
        self.taken += m.is_some() as u64;
        m
    }
    fn send(&mut self, to: usize, list: &DeliveryList) {
        self.publish(|l| l.send(to, list))
    }
    fn topology(&mut self, state: &TopologyState) {
        self.publish(|l| l.topology(state))
    }
    fn statistics(&mut self, stats: &LinkStatistics) {
        self.publish(|l| l.statistics(stats))
    }
    fn clock(&mut self, clock: &Clock) {
        self.publish(|l| l.clock(clock))
    }
    fn flush(&mut self) {
        // A batching link publishes here; its sends only queued.
        self.publish(|l| l.flush())
    }
    fn source(&self, v: usize) -> String {
        self.inner.source(v)
    }
    fn recorder_stored(&mut self) -> Option<u64> {
        self.inner.recorder_stored()
    }
}

/// An in-memory network for the protocol's unit tests: one queue per topic, a
/// simulated clock, and hooks to lose or forge messages.
pub mod memory {
    use super::*;
    use std::cell::RefCell;
    use std::collections::VecDeque;
    use std::rc::Rc;

    /// A message in flight and when it arrives.
    struct InFlight<M> {
        at: Duration,
        message: M,
    }

    #[derive(Default)]
    struct Queues {
        now: Duration,
        latency: Duration,
        rx: Vec<VecDeque<InFlight<DeliveryList>>>,
        tx: VecDeque<InFlight<(usize, AcousticPacket)>>,
        /// Drop every message whose running number k satisfies `lose(k)`.
        lose: Option<Box<dyn FnMut(u64) -> bool>>,
        sent: u64,
        pub topology: Vec<TopologyState>,
        pub statistics: Vec<LinkStatistics>,
        recorder_stored: Option<u64>,
    }

    /// The shared network; clone it to hand it to every node's link.
    #[derive(Clone)]
    pub struct Network {
        q: Rc<RefCell<Queues>>,
    }

    impl Network {
        pub fn new(vehicles: usize, latency: Duration) -> Self {
            let q = Queues { latency, rx: (0..vehicles).map(|_| VecDeque::new()).collect(), ..Default::default() };
            Self { q: Rc::new(RefCell::new(q)) }
        }
        pub fn now(&self) -> Duration {
            self.q.borrow().now
        }
        pub fn advance_to(&self, t: Duration) {
            let mut q = self.q.borrow_mut();
            q.now = q.now.max(t);
        }
        /// The earliest arrival of a message still in flight.
        pub fn next_arrival(&self) -> Option<Duration> {
            let q = self.q.borrow();
            q.rx.iter().flat_map(|r| r.iter().map(|m| m.at)).chain(q.tx.iter().map(|m| m.at)).min()
        }
        pub fn lose_when(&self, f: impl FnMut(u64) -> bool + 'static) {
            self.q.borrow_mut().lose = Some(Box::new(f));
        }
        /// Puts a message on vehicle `to`'s rx topic as a stranger would.
        pub fn inject_rx(&self, to: usize, list: DeliveryList) {
            let mut q = self.q.borrow_mut();
            let at = q.now;
            q.rx[to].push_back(InFlight { at, message: list });
        }
        /// Puts a packet on vehicle `on`'s tx topic as a stranger would.
        pub fn inject_tx(&self, on: usize, packet: AcousticPacket) {
            let mut q = self.q.borrow_mut();
            let at = q.now;
            q.tx.push_back(InFlight { at, message: (on, packet) });
        }
        /// Drops everything queued for or from vehicle `v` (its process died).
        pub fn flush(&self, v: usize) {
            let mut q = self.q.borrow_mut();
            q.rx[v].clear();
            q.tx.retain(|m| m.message.0 != v);
        }
        pub fn topology_messages(&self) -> Vec<TopologyState> {
            self.q.borrow().topology.clone()
        }
        pub fn statistics_messages(&self) -> Vec<LinkStatistics> {
            self.q.borrow().statistics.clone()
        }
        /// What the recorder says it has stored (steps 0..k of every vehicle).
        pub fn set_recorder_stored(&self, k: u64) {
            self.q.borrow_mut().recorder_stored = Some(k);
        }
        pub fn vehicle(&self, id: usize) -> VehicleEnd {
            VehicleEnd { net: self.clone(), id }
        }
        pub fn channel(&self) -> ChannelEnd {
            ChannelEnd { net: self.clone() }
        }

        fn lost(q: &mut Queues) -> bool {
            q.sent += 1;
            let k = q.sent;
            q.lose.as_mut().is_some_and(|f| f(k))
        }
    }

    pub struct VehicleEnd {
        net: Network,
        id: usize,
    }

    impl VehicleLink for VehicleEnd {
        fn take(&mut self) -> Option<DeliveryList> {
            let mut q = self.net.q.borrow_mut();
            let now = q.now;
            let rx = &mut q.rx[self.id];
            if rx.front().is_some_and(|m| m.at <= now) {
                rx.pop_front().map(|m| m.message)
            } else {
                None
            }
        }
        fn send(&mut self, packet: &AcousticPacket) {
            let mut q = self.net.q.borrow_mut();
            if Network::lost(&mut q) {
                return;
            }
            let at = q.now + q.latency;
            q.tx.push_back(InFlight { at, message: (self.id, packet.clone()) });
        }
    }

    pub struct ChannelEnd {
        net: Network,
    }

    impl ChannelLink for ChannelEnd {
        fn take(&mut self) -> Option<(usize, AcousticPacket)> {
            let mut q = self.net.q.borrow_mut();
            let now = q.now;
            if q.tx.front().is_some_and(|m| m.at <= now) {
                q.tx.pop_front().map(|m| m.message)
            } else {
                None
            }
        }
        fn send(&mut self, to: usize, list: &DeliveryList) {
            let mut q = self.net.q.borrow_mut();
            if to >= q.rx.len() || Network::lost(&mut q) {
                return;
            }
            let at = q.now + q.latency;
            q.rx[to].push_back(InFlight { at, message: list.clone() });
        }
        fn topology(&mut self, state: &TopologyState) {
            self.net.q.borrow_mut().topology.push(state.clone());
        }
        fn statistics(&mut self, stats: &LinkStatistics) {
            self.net.q.borrow_mut().statistics.push(stats.clone());
        }
        fn clock(&mut self, _clock: &Clock) {}
        fn recorder_stored(&mut self) -> Option<u64> {
            self.net.q.borrow().recorder_stored
        }
    }
}
