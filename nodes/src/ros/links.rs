//! The protocol's links over DDS: the topics of docs/distributed.md behind
//! [`crate::link::VehicleLink`] and [`crate::link::ChannelLink`].
//!
//! Two routes carry the same messages. Per vehicle (the default): each vehicle's goes
//! on /auvN/acoustic/rx and packets on /auvN/acoustic/tx, 2 (N + 1) DDS messages a
//! step, each topic its own DDS Security permission. Batched (`--batch`): the channel
//! puts every go of a step in one `DeliveryBatch` on /formation/acoustic/rx_batch and
//! each vehicle process its vehicles' packets in one `PacketBatch` on
//! /formation/acoustic/tx_batch, so a step is 1 + (vehicle processes) messages. The
//! protocol above the links is the same (the lists and packets are the same values),
//! so a batched run equals the in-process run bit for bit as well. With a shared tx
//! topic, the sender a packet claims is the only identity it has (the hub checks it is
//! a vehicle of the formation); batching is therefore refused with DDS Security, whose
//! per-topic permissions are what makes a topic an identity.

use super::{log, publish, LockstepQos, RosNode, Waiter};
use crate::link::{ChannelLink, VehicleLink};
use crate::msg::{self, AcousticPacket, DeliveryBatch, DeliveryList, PacketBatch};
use crate::names;
use anyhow::Result;
use ros2_client::{Publisher, Subscription};
use std::cell::RefCell;
use std::collections::VecDeque;
use std::rc::Rc;

/// Goes held per hosted vehicle before the oldest is dropped (the protocol has one step
/// outstanding; a few resends fit; a flood cannot grow it).
const INBOX_DEPTH: usize = 8;
/// Batches a vehicle process takes per pass of its loop.
const PUMP_BUDGET: usize = 8;

/// A vehicle's rx and tx: its own topics, or its share of its process's batch topics.
pub struct DdsVehicleLink {
    route: VehicleRoute,
    me: String,
    /// Messages taken so far (the driver's waiter restarts its yield phase on progress).
    pub taken: u64,
}

enum VehicleRoute {
    Own { rx: Subscription<DeliveryList>, tx: Publisher<AcousticPacket>, rx_topic: String },
    Batched { batch: Rc<RefCell<VehicleBatch>>, slot: usize },
}

impl DdsVehicleLink {
    /// Vehicle `id` on its own topics /auvN/acoustic/{rx,tx}, of reliability `qos`.
    pub fn new(node: &mut RosNode, id: usize, qos: LockstepQos, waiter: &mut Waiter) -> Result<Self> {
        let mut rx = node.subscription::<DeliveryList>(&names::rx(id), super::lockstep_qos(qos))?;
        waiter.register(&mut rx, 0)?;
        let tx = node.publisher::<AcousticPacket>(&names::tx(id), super::lockstep_qos(qos))?;
        Ok(Self { route: VehicleRoute::Own { rx, tx, rx_topic: names::rx(id) }, me: names::vehicle_node(id), taken: 0 })
    }

    /// Vehicle `id` of a process's [`VehicleBatch`].
    pub fn batched(batch: &Rc<RefCell<VehicleBatch>>, id: usize) -> Option<Self> {
        let slot = batch.borrow().slot_of(id)?;
        Some(Self {
            route: VehicleRoute::Batched { batch: batch.clone(), slot },
            me: names::vehicle_node(id),
            taken: 0,
        })
    }

    /// The topic its goes come on (for log lines).
    pub fn rx_topic(&self) -> &str {
        match &self.route {
            VehicleRoute::Own { rx_topic, .. } => rx_topic,
            VehicleRoute::Batched { .. } => names::RX_BATCH,
        }
    }
}

impl VehicleLink for DdsVehicleLink {
    fn take(&mut self) -> Option<DeliveryList> {
        let m = match &mut self.route {
            VehicleRoute::Own { rx, rx_topic, .. } => match rx.take() {
                Ok(Some((m, _))) => Some(m),
                Ok(None) => None,
                Err(e) => {
                    log(&self.me, &format!("read error on {rx_topic}: {e:?}"));
                    None
                }
            },
            // The process's loop pumps the batch topic once per pass (VehicleBatch::pump).
            VehicleRoute::Batched { batch, slot } => batch.borrow_mut().inbox[*slot].pop_front(),
        };
        self.taken += m.is_some() as u64;
        m
    }
    fn send(&mut self, packet: &AcousticPacket) {
        match &mut self.route {
            VehicleRoute::Own { tx, .. } => {
                publish(tx, packet.clone());
            }
            VehicleRoute::Batched { batch, .. } => batch.borrow_mut().outbox.push(packet.clone()),
        }
    }
}

/// The batch topics of one vehicle process: every go of the formation comes in one
/// `DeliveryBatch` and is routed to the hosted vehicle it is for; the packets the
/// hosted vehicles send during one pass of the process's loop go out as one
/// `PacketBatch` at [`VehicleBatch::flush`].
pub struct VehicleBatch {
    rx: Subscription<DeliveryBatch>,
    tx: Publisher<PacketBatch>,
    /// Hosted slot of each vehicle id of the formation (None: not hosted here).
    slot: Vec<Option<usize>>,
    inbox: Vec<VecDeque<DeliveryList>>,
    outbox: Vec<AcousticPacket>,
    /// Batches refused for holding more lists than the formation has vehicles.
    pub refused: u64,
}

impl VehicleBatch {
    /// For the vehicles `hosted` (ids < `vehicles`, checked by the caller) of a
    /// formation of `vehicles`, on `node` (one node of the process owns the topics), of
    /// reliability `qos`.
    pub fn new(
        node: &mut RosNode,
        hosted: &[usize],
        vehicles: usize,
        qos: LockstepQos,
        waiter: &mut Waiter,
    ) -> Result<Self> {
        let mut rx = node.subscription::<DeliveryBatch>(names::RX_BATCH, super::lockstep_qos(qos))?;
        waiter.register(&mut rx, 0)?;
        let tx = node.publisher::<PacketBatch>(names::TX_BATCH, super::lockstep_qos(qos))?;
        let mut slot = vec![None; vehicles];
        for (k, &id) in hosted.iter().enumerate() {
            slot[id] = Some(k);
        }
        Ok(Self { rx, tx, slot, inbox: vec![VecDeque::new(); hosted.len()], outbox: Vec::new(), refused: 0 })
    }

    fn slot_of(&self, id: usize) -> Option<usize> {
        self.slot.get(id).copied().flatten()
    }

    /// Routes every batch waiting (the reader's history bounds how many) to the hosted
    /// vehicles' inboxes; lists for vehicles hosted elsewhere, or for none, are ignored.
    /// Call once per pass of the process's loop, before polling the vehicles (one DDS
    /// read for all of them). Returns how many batches it took.
    pub fn pump(&mut self, me: &str) -> usize {
        let mut batches = 0;
        // A bounded batch per pass (a flood cannot keep the process from its
        // deadlines); what is left is taken in the next pass.
        while batches < PUMP_BUDGET {
            match self.rx.take() {
                Ok(Some((batch, _))) => {
                    batches += 1;
                    if batch.lists.len() > self.slot.len() {
                        // More lists than the formation has vehicles: not the channel's.
                        self.refused += 1;
                        if self.refused == 1 {
                            log(me, &format!("refused a batch of {} lists on {} (the formation has {} vehicles); further ones are only counted", batch.lists.len(), names::RX_BATCH, self.slot.len()));
                        }
                        continue;
                    }
                    for list in batch.lists {
                        if let Some(k) = self.slot_of(list.receiver as usize) {
                            let inbox = &mut self.inbox[k];
                            if inbox.len() == INBOX_DEPTH {
                                inbox.pop_front();
                            }
                            inbox.push_back(list);
                        }
                    }
                }
                Ok(None) => return batches,
                Err(e) => {
                    log(me, &format!("read error on {}: {e:?}", names::RX_BATCH));
                    return batches;
                }
            }
        }
        batches
    }

    /// Publishes the packets queued since the last flush, as one message.
    pub fn flush(&mut self) {
        if !self.outbox.is_empty() {
            publish(&self.tx, PacketBatch { packets: std::mem::take(&mut self.outbox) });
        }
    }
}

/// The channel's subscriptions and publishers.
pub struct DdsChannelLink {
    route: ChannelRoute,
    topology: Publisher<msg::TopologyState>,
    statistics: Publisher<msg::LinkStatistics>,
    clock: Publisher<msg::Clock>,
    /// Packets taken so far.
    pub taken: u64,
    /// DDS messages published so far (a batch counts once).
    pub published: u64,
    /// /formation/recorder/stored and the control period T (its stamps are t_k = k T),
    /// when the run waits for the recorder.
    recorder: Option<(Subscription<msg::Clock>, f64)>,
    recorder_stored: Option<u64>,
}

enum ChannelRoute {
    PerVehicle {
        tx: Vec<Subscription<AcousticPacket>>,
        rx: Vec<Publisher<DeliveryList>>,
        /// Next tx topic to read (round robin, so one flooded topic cannot starve the others).
        cursor: usize,
    },
    Batched {
        tx: Subscription<PacketBatch>,
        rx: Publisher<DeliveryBatch>,
        vehicles: usize,
        /// Packets of the batch being taken (at most 2 × vehicles; a longer batch is
        /// refused whole and counted in `refused`).
        inbox: VecDeque<AcousticPacket>,
        refused: u64,
        /// Goes queued by `send` until `flush`.
        outbox: Vec<DeliveryList>,
    },
}

impl DdsChannelLink {
    /// `batch`: the batch topics instead of one pair per vehicle (`--batch`); `qos`: the
    /// lockstep topics' reliability (`--lockstep-qos`).
    pub fn new(
        node: &mut RosNode,
        vehicles: usize,
        batch: bool,
        qos: LockstepQos,
        waiter: &mut Waiter,
    ) -> Result<Self> {
        let route = if batch {
            let mut tx = node.subscription::<PacketBatch>(names::TX_BATCH, super::batch_reader_qos(qos, vehicles))?;
            waiter.register(&mut tx, 0)?;
            ChannelRoute::Batched {
                tx,
                rx: node.publisher::<DeliveryBatch>(names::RX_BATCH, super::lockstep_qos(qos))?,
                vehicles,
                inbox: VecDeque::with_capacity(2 * vehicles),
                refused: 0,
                outbox: Vec::with_capacity(vehicles),
            }
        } else {
            let mut tx = Vec::new();
            for v in 0..vehicles {
                let mut s = node.subscription::<AcousticPacket>(&names::tx(v), super::lockstep_qos(qos))?;
                waiter.register(&mut s, v)?;
                tx.push(s);
            }
            let rx = (0..vehicles)
                .map(|v| node.publisher::<DeliveryList>(&names::rx(v), super::lockstep_qos(qos)))
                .collect::<Result<_>>()?;
            ChannelRoute::PerVehicle { tx, rx, cursor: 0 }
        };
        Ok(Self {
            route,
            topology: node.publisher(names::TOPOLOGY, super::latched_qos())?,
            statistics: node.publisher(names::LINK_STATISTICS, super::telemetry_qos())?,
            clock: node.publisher(names::CLOCK, super::clock_qos())?,
            taken: 0,
            published: 0,
            recorder: None,
            recorder_stored: None,
        })
    }

    /// Subscribes to the recorder's /formation/recorder/stored (the run waits for it).
    pub fn wait_for_recorder(&mut self, node: &mut RosNode, waiter: &mut Waiter, control_period: f64) -> Result<()> {
        let mut s = node.subscription::<msg::Clock>(names::RECORDER_STORED, super::recorder_stored_qos())?;
        waiter.register(&mut s, usize::MAX - 1)?;
        self.recorder = Some((s, control_period));
        Ok(())
    }

    /// Batches refused for holding more packets than a vehicle process sends (batched only).
    pub fn refused_batches(&self) -> u64 {
        match self.route {
            ChannelRoute::Batched { refused, .. } => refused,
            ChannelRoute::PerVehicle { .. } => 0,
        }
    }
}

impl ChannelLink for DdsChannelLink {
    fn take(&mut self) -> Option<(usize, AcousticPacket)> {
        let m = match &mut self.route {
            ChannelRoute::PerVehicle { tx, cursor, .. } => (0..tx.len()).find_map(|k| {
                let v = (*cursor + k) % tx.len();
                let m = tx[v].take().ok().flatten()?.0;
                *cursor = (v + 1) % tx.len();
                Some((v, m))
            }),
            ChannelRoute::Batched { tx, vehicles, inbox, refused, .. } => {
                // Empty or refused batches are skipped, a bounded number per take.
                for _ in 0..PUMP_BUDGET {
                    if !inbox.is_empty() {
                        break;
                    }
                    let Ok(Some((batch, _))) = tx.take() else { break };
                    // A process sends at most one packet per hosted vehicle per pass (a
                    // resend and a new step's packet can share one): more than twice the
                    // formation is not a vehicle process's.
                    if batch.packets.len() > 2 * *vehicles {
                        *refused += 1;
                        continue;
                    }
                    inbox.extend(batch.packets);
                }
                // The sender it claims (the hub refuses one outside the formation).
                inbox.pop_front().map(|m| (m.sender as usize, m))
            }
        };
        self.taken += m.is_some() as u64;
        m
    }
    fn send(&mut self, to: usize, list: &DeliveryList) {
        match &mut self.route {
            ChannelRoute::PerVehicle { rx, .. } => {
                if let Some(p) = rx.get(to) {
                    publish(p, list.clone());
                    self.published += 1;
                }
            }
            ChannelRoute::Batched { outbox, .. } => outbox.push(list.clone()),
        }
    }
    fn flush(&mut self) {
        if let ChannelRoute::Batched { rx, outbox, .. } = &mut self.route {
            if let Some(first) = outbox.first() {
                let step = first.step;
                publish(rx, DeliveryBatch { step, lists: std::mem::take(outbox) });
                self.published += 1;
            }
        }
    }
    fn source(&self, v: usize) -> String {
        match self.route {
            ChannelRoute::PerVehicle { .. } => names::tx(v),
            ChannelRoute::Batched { .. } => format!("{} (claiming vehicle {v})", names::TX_BATCH),
        }
    }
    fn topology(&mut self, state: &msg::TopologyState) {
        publish(&self.topology, state.clone());
        self.published += 1;
    }
    fn statistics(&mut self, stats: &msg::LinkStatistics) {
        publish(&self.statistics, stats.clone());
        self.published += 1;
    }
    fn clock(&mut self, clock: &msg::Clock) {
        publish(&self.clock, clock.clone());
        self.published += 1;
    }
    fn recorder_stored(&mut self) -> Option<u64> {
        if let Some((s, period)) = &mut self.recorder {
            // Bounded: a flood on the topic cannot stall the stepping.
            for _ in 0..PUMP_BUDGET {
                let Ok(Some((m, _))) = s.take() else { break };
                let t = m.clock.seconds();
                // Untrusted: a stamp that is not a step time is ignored.
                if t.is_finite() && t >= 0.0 {
                    let k = (t / *period).round() as u64;
                    self.recorder_stored = Some(self.recorder_stored.map_or(k, |s| s.max(k)));
                }
            }
        }
        self.recorder_stored
    }
}
