#![allow(dead_code)] // each target uses one body
//! What each fuzz target does with its bytes, shared by the cargo-fuzz targets
//! (fuzz/fuzz_targets/, nightly, outside the workspace) and the corpus replay on stable
//! (nodes/tests/it/fuzz_replay.rs, in the README's test command), so a kept input is
//! replayed through exactly the code that found it. Each body feeds untrusted bytes to
//! the decoder and the checks the nodes and tools themselves apply, and must neither
//! panic nor allocate without bound; results are ignored (refusing is the right answer
//! to most inputs).

use formation_nodes::msg;

/// The shipped paper vehicle, for scenario files that do not name one.
const VEHICLE: &str = include_str!("../scenarios/vehicles/paper-auv.toml");
/// The paper scenario, for the checks that need one.
const PAPER: &str = include_str!("../scenarios/paper.toml");

fn vehicle() -> formation::scenario::VehicleFile {
    formation::scenario::parse_vehicle("paper-auv.toml", VEHICLE).expect("the shipped vehicle file parses")
}

fn paper() -> formation::scenario::Scenario {
    formation::scenario::parse_scenario("paper.toml", PAPER, vehicle()).expect("the shipped paper scenario parses")
}

/// A scenario file's text, parsed and checked as every tool does.
pub fn scenario(data: &[u8]) {
    if let Ok(text) = std::str::from_utf8(data) {
        if let Ok(s) = formation::scenario::parse_scenario("fuzz.toml", text, vehicle()) {
            // What a parsed scenario must survive: the certificate's problem for its
            // first law and the packet bounds.
            let _ = formation::validation::PhysicalBounds::for_scenario(&s);
        }
    }
}

/// A vehicle file's text.
pub fn vehicle_file(data: &[u8]) {
    if let Ok(text) = std::str::from_utf8(data) {
        let _ = formation::scenario::parse_vehicle("fuzz-vehicle.toml", text);
    }
}

/// A campaign file's text.
pub fn campaign(data: &[u8]) {
    if let Ok(text) = std::str::from_utf8(data) {
        let _ = formation::campaign::parse_campaign("fuzz-campaign.toml", text);
    }
}

fn cdr<T: serde::de::DeserializeOwned>(data: &[u8]) -> Option<T> {
    cdr_encoding::from_bytes::<T, byteorder::LittleEndian>(data).ok().map(|(m, _)| m)
}

/// CDR bytes of one of the formation's message types (the first byte picks which), as a
/// subscriber receives them, then the checks its node applies before using one.
pub fn message(data: &[u8]) {
    let Some((&kind, body)) = data.split_first() else { return };
    let s = paper();
    let vehicles = s.vehicles();
    let bounds = formation::validation::PhysicalBounds::for_scenario(&s);
    let period = s.run.control_period;
    match kind % 12 {
        0 => {
            if let Some(m) = cdr::<msg::AcousticPacket>(body) {
                if formation_nodes::convert::packet_is_finite(&m) {
                    let p = formation_nodes::convert::packet_from_msg(&m);
                    let _ = bounds.check_packet(&p, vehicles);
                    let _ = formation::validation::PacketGate::for_scenario(&s).admit(&p);
                }
            }
        }
        1 => {
            if let Some(m) = cdr::<msg::DeliveryList>(body) {
                // The receiver's checks: finite packets, known senders, then the gate.
                let receiver = (m.receiver as usize).min(vehicles - 1).max(1);
                if m.deliveries.iter().all(|d| formation_nodes::convert::packet_is_finite(&d.packet))
                    && m.absent.iter().all(|&a| (a as usize) < vehicles)
                {
                    let deliveries: Vec<_> =
                        m.deliveries.iter().map(|d| formation_nodes::convert::delivery_from_msg(receiver, d)).collect();
                    let absent: Vec<usize> = m.absent.iter().map(|&a| a as usize).collect();
                    let mut gate = formation::validation::DeliveryGate::new(std::sync::Arc::new(s.clone()), receiver);
                    let _ = gate.admit(m.step, m.topology as u64, &absent, &deliveries);
                }
            }
        }
        2 => {
            if let Some(m) = cdr::<msg::Odometry>(body) {
                for id in 0..vehicles + 1 {
                    let _ = formation_nodes::live::scene::pose_from_odometry(id, &m, vehicles, &bounds, period);
                }
            }
        }
        3 => {
            if let Some(m) = cdr::<msg::TopologyState>(body) {
                let _ = formation_nodes::live::scene::TopologyView::from_msg(&m, vehicles, 8);
            }
        }
        4 => drop(cdr::<msg::CertifiedGains>(body)),
        5 => drop(cdr::<msg::DeliveryBatch>(body)),
        6 => drop(cdr::<msg::PacketBatch>(body)),
        7 => drop(cdr::<msg::LinkStatistics>(body)),
        8 => drop(cdr::<msg::ActuatorState>(body)),
        9 => drop(cdr::<msg::WrenchStamped>(body)),
        10 => drop(cdr::<msg::LinkCount>(body)),
        _ => drop(cdr::<msg::Link>(body)),
    }
}

/// Arbitrary bytes as a bag's MCAP file: the salvaging reader behind `formation-bag`
/// (info, export, reindex).
pub fn bag(data: &[u8]) {
    if let Ok(w) = formation_nodes::bag::walk(data) {
        let _ = w.recovered(std::path::Path::new("fuzz.mcap")).describe();
    }
}

/// Arbitrary bytes as the head of an HTTP request to the live view's port.
pub fn live_request(data: &[u8]) {
    let _ = formation_nodes::live::server::classify(data);
}
