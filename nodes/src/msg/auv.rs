//! The project's interface package `auv_formation_msgs` (msgs/msg/*.msg), in the order
//! of msgs/CMakeLists.txt. Units, frames and meanings are documented in the `.msg`
//! files; only what the Rust side adds is said here.

use super::{ros_message, Header};

const PKG: &str = "auv_formation_msgs";

ros_message! {
    /// msgs/msg/AcousticPacket.msg: one vehicle's packet of step n (on /auvN/acoustic/tx).
    pub struct AcousticPacket("auv_formation_msgs") {
        pub header: Header,
        pub sender: u32,
        pub step: u64,
        pub eta: [f64; 5],
        pub eta_dot: [f64; 5],
        pub eta_ddot: [f64; 5],
    }
}

ros_message! {
    /// msgs/msg/Delivery.msg: one delayed packet over one link, and the sender's η̈
    /// the law uses.
    pub struct Delivery("auv_formation_msgs") { pub weight: f64, pub packet: AcousticPacket, pub acceleration: [f64; 5] }
}

ros_message! {
    /// msgs/msg/DeliveryList.msg: all a receiver hears at step n; the lockstep "go".
    pub struct DeliveryList("auv_formation_msgs") {
        pub header: Header,
        pub status: u8,
        pub receiver: u32,
        pub step: u64,
        pub topology: u32,
        pub delay: f64,
        pub deliveries: Vec<Delivery>,
        pub reason: String,
        pub absent: Vec<u32>,
        pub resume: Vec<AcousticPacket>,
    }
    consts { STATUS_GO: u8 = 0, STATUS_END: u8 = 1, STATUS_ABORT: u8 = 2, STATUS_REJOIN: u8 = 3 }
}

ros_message! {
    /// msgs/msg/Link.msg.
    pub struct Link("auv_formation_msgs") { pub sender: u32, pub receiver: u32, pub weight: f64 }
}

ros_message! {
    /// msgs/msg/TopologyState.msg: the graph in force (latched on /formation/topology).
    pub struct TopologyState("auv_formation_msgs") {
        pub header: Header,
        pub step: u64,
        pub mode: u32,
        pub modes: u32,
        pub topology_set: String,
        pub links: Vec<Link>,
    }
}

ros_message! {
    /// msgs/msg/LinkCount.msg.
    pub struct LinkCount("auv_formation_msgs") {
        pub sender: u32,
        pub receiver: u32,
        pub delivered: u64,
        pub sent: u64,
        pub lost_switched_off: u64,
        pub lost_range: u64,
        pub lost_half_duplex: u64,
        pub lost_collision: u64,
        pub lost_late: u64,
        pub lost_noise: u64,
        pub lost_burst: u64,
    }
}

ros_message! {
    /// msgs/msg/LinkStatistics.msg: per-link counts and rejected packets.
    pub struct LinkStatistics("auv_formation_msgs") {
        pub header: Header,
        pub steps: u64,
        pub links: Vec<LinkCount>,
        pub rejected_not_finite: u64,
        pub rejected_unknown_sender: u64,
        pub rejected_step_backwards: u64,
        pub rejected_duplicate: u64,
        pub rejected_step_ahead: u64,
        pub rejected_out_of_bounds: u64,
        pub rejected_discontinuous: u64,
        pub rejected_not_initial_state: u64,
        pub resends: u64,
        pub rejoins: u64,
    }
}

ros_message! {
    /// msgs/msg/ActuatorState.msg: applied actuator inputs and saturation flags.
    pub struct ActuatorState("auv_formation_msgs") {
        pub header: Header,
        pub step: u64,
        pub surge_thrust: f64,
        pub sway_thrust: f64,
        pub heave_thrust: f64,
        pub stern_plane_angle: f64,
        pub rudder_angle: f64,
        pub saturated: u8,
        pub authority: u8,
        pub command: [f64; 5],
        pub heard: u8,
    }
    consts {
        SATURATED_SURGE_THRUST: u8 = 1,
        SATURATED_SWAY_THRUST: u8 = 2,
        SATURATED_HEAVE_THRUST: u8 = 4,
        SATURATED_STERN_PLANE: u8 = 8,
        SATURATED_RUDDER: u8 = 16,
        AUTHORITY_LOW_FIN_SPEED: u8 = 1,
        AUTHORITY_PITCH_SINGULAR: u8 = 2,
    }
}

ros_message! {
    /// msgs/msg/CertifiedGains.msg: gains, certificate and its proof (latched on
    /// /formation/certified_gains; `formation_nodes::gains` reads and writes the proof).
    pub struct CertifiedGains("auv_formation_msgs") {
        pub header: Header,
        pub law: String,
        pub alpha: f64,
        pub beta: f64,
        pub gamma: f64,
        pub h_d: f64,
        pub r: f64,
        pub rate_bounded: bool,
        pub margin: f64,
        pub topology_set: String,
        pub modes: u32,
        pub variant: String,
        pub certified: bool,
        pub reason: String,
        pub reason_kind: String,
        pub proof_version: u32,
        pub lmi_form: String,
        pub acceleration_constant_delay: bool,
        pub witness_layout: String,
        pub cascade_scaling: f64,
        pub witness: Vec<f64>,
    }
}

ros_message! {
    /// msgs/msg/DeliveryBatch.msg: every receiver's list of one step in one message
    /// (/formation/acoustic/rx_batch, batched lockstep: `--batch`).
    pub struct DeliveryBatch("auv_formation_msgs") { pub step: u64, pub lists: Vec<DeliveryList> }
}

ros_message! {
    /// msgs/msg/PacketBatch.msg: the packets of the vehicles one process hosts, in one
    /// message (/formation/acoustic/tx_batch, batched lockstep: `--batch`).
    pub struct PacketBatch("auv_formation_msgs") { pub packets: Vec<AcousticPacket> }
}

/// Every message of the package, by name, with its fields: what `nodes/tests/it/msgs.rs` checks
/// against msgs/msg/*.msg.
pub fn package_messages() -> Vec<(&'static str, Vec<(&'static str, String)>, Vec<(&'static str, String, String)>)> {
    use super::RosMessage;
    fn entry<M: RosMessage>() -> (&'static str, Vec<(&'static str, String)>, Vec<(&'static str, String, String)>) {
        debug_assert_eq!(M::TYPE.0, PKG);
        (M::TYPE.1, M::fields(), M::constants())
    }
    vec![
        entry::<AcousticPacket>(),
        entry::<Delivery>(),
        entry::<DeliveryList>(),
        entry::<Link>(),
        entry::<TopologyState>(),
        entry::<LinkCount>(),
        entry::<LinkStatistics>(),
        entry::<ActuatorState>(),
        entry::<CertifiedGains>(),
        entry::<DeliveryBatch>(),
        entry::<PacketBatch>(),
    ]
}
