//! Node and topic names (the table in docs/distributed.md lists them with types and QoS).
//! Each vehicle lives in its own namespace /auvN; the formation-wide topics under
//! /formation.

pub fn vehicle_namespace(id: usize) -> String {
    format!("/auv{id}")
}
pub const VEHICLE_NODE: &str = "auv_node";
pub const CHANNEL_NODE: &str = "acoustic_channel";
pub const LMI_NODE: &str = "lmi_tool";

/// Fully qualified vehicle node name, "/auv3/auv_node".
pub fn vehicle_node(id: usize) -> String {
    format!("/auv{id}/{VEHICLE_NODE}")
}
pub fn tx(id: usize) -> String {
    format!("/auv{id}/acoustic/tx")
}
pub fn rx(id: usize) -> String {
    format!("/auv{id}/acoustic/rx")
}
pub fn odometry(id: usize) -> String {
    format!("/auv{id}/odometry")
}
pub fn wrench(id: usize) -> String {
    format!("/auv{id}/wrench")
}
pub fn actuators(id: usize) -> String {
    format!("/auv{id}/actuators")
}
pub const CERTIFIED_GAINS: &str = "/formation/certified_gains";
pub const TOPOLOGY: &str = "/formation/topology";
pub const LINK_STATISTICS: &str = "/formation/link_statistics";
pub const CLOCK: &str = "/clock";
/// The recorder's word to the channel (a `rosgraph_msgs/Clock`): it holds every vehicle's
/// telemetry of every step before this simulation time (docs/distributed.md, Recording).
pub const RECORDER_STORED: &str = "/formation/recorder/stored";
/// Batched lockstep (`--batch`): every go of a step in one message, and each vehicle
/// process's packets in one.
pub const RX_BATCH: &str = "/formation/acoustic/rx_batch";
pub const TX_BATCH: &str = "/formation/acoustic/tx_batch";
