//! The protocol's links over DDS: the topics of docs/distributed.md behind
//! [`crate::link::VehicleLink`] and [`crate::link::ChannelLink`].

use super::{log, publish, RosNode, Waiter};
use crate::link::{ChannelLink, VehicleLink};
use crate::msg::{self, AcousticPacket, DeliveryList};
use crate::names;
use anyhow::Result;
use ros2_client::{Publisher, Subscription};

/// A vehicle's rx subscription and tx publisher.
pub struct DdsVehicleLink {
    rx: Subscription<DeliveryList>,
    tx: Publisher<AcousticPacket>,
    me: String,
    rx_topic: String,
    /// Messages taken so far (the driver's waiter restarts its yield phase on progress).
    pub taken: u64,
}

impl DdsVehicleLink {
    pub fn new(node: &mut RosNode, id: usize, waiter: &mut Waiter) -> Result<Self> {
        let mut rx = node.subscription::<DeliveryList>(&names::rx(id), super::lockstep_qos())?;
        waiter.register(&mut rx, 0)?;
        let tx = node.publisher::<AcousticPacket>(&names::tx(id), super::lockstep_qos())?;
        Ok(Self { rx, tx, me: names::vehicle_node(id), rx_topic: names::rx(id), taken: 0 })
    }
}

impl VehicleLink for DdsVehicleLink {
    fn take(&mut self) -> Option<DeliveryList> {
        match self.rx.take() {
            Ok(Some((m, _))) => {
                self.taken += 1;
                Some(m)
            }
            Ok(None) => None,
            Err(e) => {
                log(&self.me, &format!("read error on {}: {e:?}", self.rx_topic));
                None
            }
        }
    }
    fn send(&mut self, packet: &AcousticPacket) {
        publish(&self.tx, packet.clone());
    }
}

/// The channel's subscriptions and publishers.
pub struct DdsChannelLink {
    tx: Vec<Subscription<AcousticPacket>>,
    rx: Vec<Publisher<DeliveryList>>,
    topology: Publisher<msg::TopologyState>,
    statistics: Publisher<msg::LinkStatistics>,
    clock: Publisher<msg::Clock>,
    /// Next tx topic to read (round robin, so one flooded topic cannot starve the others).
    cursor: usize,
    /// Packets taken so far.
    pub taken: u64,
}

impl DdsChannelLink {
    pub fn new(node: &mut RosNode, vehicles: usize, waiter: &mut Waiter) -> Result<Self> {
        let mut tx = Vec::new();
        for v in 0..vehicles {
            let mut s = node.subscription::<AcousticPacket>(&names::tx(v), super::lockstep_qos())?;
            waiter.register(&mut s, v)?;
            tx.push(s);
        }
        let rx = (0..vehicles)
            .map(|v| node.publisher::<DeliveryList>(&names::rx(v), super::lockstep_qos()))
            .collect::<Result<_>>()?;
        Ok(Self {
            tx,
            rx,
            topology: node.publisher(names::TOPOLOGY, super::latched_qos())?,
            statistics: node.publisher(names::LINK_STATISTICS, super::telemetry_qos())?,
            clock: node.publisher(names::CLOCK, super::clock_qos())?,
            cursor: 0,
            taken: 0,
        })
    }
}

impl ChannelLink for DdsChannelLink {
    fn take(&mut self) -> Option<(usize, AcousticPacket)> {
        for k in 0..self.tx.len() {
            let v = (self.cursor + k) % self.tx.len();
            if let Ok(Some((m, _))) = self.tx[v].take() {
                self.cursor = (v + 1) % self.tx.len();
                self.taken += 1;
                return Some((v, m));
            }
        }
        None
    }
    fn send(&mut self, to: usize, list: &DeliveryList) {
        if let Some(p) = self.rx.get(to) {
            publish(p, list.clone());
        }
    }
    fn topology(&mut self, state: &msg::TopologyState) {
        publish(&self.topology, state.clone());
    }
    fn statistics(&mut self, stats: &msg::LinkStatistics) {
        publish(&self.statistics, stats.clone());
    }
    fn clock(&mut self, clock: &msg::Clock) {
        publish(&self.clock, clock.clone());
    }
}
