//! The one place where the maths types of `formation` meet the messages. Every f64 is
//! copied as it is (CDR carries IEEE doubles exactly), so a packet that crosses DDS is
//! bit-identical to the one the in-process run hands over.

use crate::msg;
use formation::channel::{Delivery, Packet};
use formation::sim::StepRecord;
use formation::Vector5;

/// World frame of every pose: north-east-down (draft REP-156 maritime convention).
pub const WORLD_FRAME: &str = "world_ned";

/// Body frame of vehicle `id`: forward-right-down.
pub fn body_frame(id: usize) -> String {
    format!("auv{id}/base_link_frd")
}

pub fn header(seconds: f64, frame: &str) -> msg::Header {
    msg::Header { stamp: msg::Time::from_seconds(seconds), frame_id: frame.to_string() }
}

fn array(v: &Vector5) -> [f64; 5] {
    [v[0], v[1], v[2], v[3], v[4]]
}

fn vector(a: &[f64; 5]) -> Vector5 {
    Vector5::from_column_slice(a)
}

pub fn packet_to_msg(p: &Packet, period: f64) -> msg::AcousticPacket {
    msg::AcousticPacket {
        header: header(p.step as f64 * period, WORLD_FRAME),
        sender: p.sender as u32,
        step: p.step,
        eta: array(&p.eta),
        eta_dot: array(&p.eta_dot),
        eta_ddot: array(&p.eta_ddot),
    }
}

pub fn packet_from_msg(m: &msg::AcousticPacket) -> Packet {
    Packet {
        sender: m.sender as usize,
        step: m.step,
        eta: vector(&m.eta),
        eta_dot: vector(&m.eta_dot),
        eta_ddot: vector(&m.eta_ddot),
    }
}

/// True when every number of the packet is finite.
pub fn packet_is_finite(m: &msg::AcousticPacket) -> bool {
    m.eta.iter().chain(&m.eta_dot).chain(&m.eta_ddot).all(|x| x.is_finite())
}

pub fn delivery_to_msg(d: &Delivery, period: f64) -> msg::Delivery {
    msg::Delivery {
        weight: d.weight,
        packet: packet_to_msg(&d.packet, period),
        acceleration: d.acceleration.as_slice().try_into().expect("a Vector5 has 5 entries"),
    }
}

pub fn delivery_from_msg(receiver: usize, m: &msg::Delivery) -> Delivery {
    Delivery { receiver, weight: m.weight, packet: packet_from_msg(&m.packet), acceleration: vector(&m.acceleration) }
}

/// Unit quaternion (x, y, z, w) of the ZYX Euler angles (φ = 0, θ, ψ): body FRD → NED.
pub fn quaternion(theta: f64, psi: f64) -> msg::Quaternion {
    let (st, ct) = (theta / 2.0).sin_cos();
    let (sp, cp) = (psi / 2.0).sin_cos();
    msg::Quaternion { x: -sp * st, y: cp * st, z: ct * sp, w: cp * ct }
}

/// (θ, ψ) of a roll-free ZYX quaternion: the inverse of [`quaternion`].
pub fn pitch_yaw(q: &msg::Quaternion) -> (f64, f64) {
    let theta = (2.0 * (q.w * q.y - q.z * q.x)).clamp(-1.0, 1.0).asin();
    let psi = (2.0 * (q.w * q.z + q.x * q.y)).atan2(1.0 - 2.0 * (q.y * q.y + q.z * q.z));
    (theta, psi)
}

/// The step record a vehicle published as telemetry, rebuilt from its odometry and
/// actuator state of the same step (what a recording holds). Position, ν, U, the
/// applied inputs and the flags come back exactly; θ, ψ through the quaternion (to
/// rounding), and η̇ = J(η)ν, η̈ = J̇ν + Jν̇ are recomputed with the vehicle's model,
/// as `Agent::step` computes them.
pub fn record_from_telemetry(
    vehicle: &formation::model::Vehicle,
    period: f64,
    odometry: &msg::Odometry,
    actuators: &msg::ActuatorState,
) -> StepRecord {
    let p = &odometry.pose.pose.position;
    let (theta, psi) = pitch_yaw(&odometry.pose.pose.orientation);
    let eta = Vector5::new(p.x, p.y, p.z, theta, psi);
    let t = &odometry.twist.twist;
    let nu = Vector5::new(t.linear.x, t.linear.y, t.linear.z, t.angular.y, t.angular.z);
    let a = Vector5::new(
        actuators.surge_thrust,
        actuators.sway_thrust,
        actuators.heave_thrust,
        actuators.stern_plane_angle,
        actuators.rudder_angle,
    );
    let state = formation::model::State { eta, nu };
    StepRecord {
        step: actuators.step,
        time: actuators.step as f64 * period,
        eta,
        eta_dot: formation::model::kinematics(&eta) * nu,
        eta_ddot: formation::linearization::output_acceleration(vehicle, &state, &a),
        nu,
        u_cmd: vector(&actuators.command),
        actuators: a,
        saturated: actuators.saturated,
        authority: actuators.authority,
        heard: actuators.heard,
    }
}

/// Odometry of a step: pose in NED, twist (body velocities ν) in the FRD body frame.
/// The simulation is exact, so the covariances are zero.
pub fn odometry(id: usize, r: &StepRecord) -> msg::Odometry {
    let e = &r.eta;
    let nu = &r.nu;
    msg::Odometry {
        header: header(r.time, WORLD_FRAME),
        child_frame_id: body_frame(id),
        pose: msg::PoseWithCovariance {
            pose: msg::Pose { position: msg::Point { x: e[0], y: e[1], z: e[2] }, orientation: quaternion(e[3], e[4]) },
            covariance: [0.0; 36],
        },
        twist: msg::TwistWithCovariance {
            twist: msg::Twist {
                linear: msg::Vector3 { x: nu[0], y: nu[1], z: nu[2] },
                // Roll rate p is not modelled (5-DOF).
                angular: msg::Vector3 { x: 0.0, y: nu[3], z: nu[4] },
            },
            covariance: [0.0; 36],
        },
    }
}

/// Generalized actuator force τ = g'(ν) a in the body frame (X, Y, Z; K = 0, M, N).
pub fn wrench(id: usize, r: &StepRecord, tau: &Vector5) -> msg::WrenchStamped {
    msg::WrenchStamped {
        header: header(r.time, &body_frame(id)),
        wrench: msg::Wrench {
            force: msg::Vector3 { x: tau[0], y: tau[1], z: tau[2] },
            torque: msg::Vector3 { x: 0.0, y: tau[3], z: tau[4] },
        },
    }
}

pub fn actuator_state(id: usize, r: &StepRecord) -> msg::ActuatorState {
    let a = &r.actuators;
    msg::ActuatorState {
        header: header(r.time, &body_frame(id)),
        step: r.step,
        surge_thrust: a[0],
        sway_thrust: a[1],
        heave_thrust: a[2],
        stern_plane_angle: a[3],
        rudder_angle: a[4],
        saturated: r.saturated,
        authority: r.authority,
        command: array(&r.u_cmd),
        heard: r.heard,
    }
}

/// The topology number of the messages (Markov mode 1..M, 0 = the union G).
pub fn active_from_number(n: u32) -> formation::topology::ActiveTopology {
    match n {
        0 => formation::topology::ActiveTopology::Union,
        k => formation::topology::ActiveTopology::Mode(k as usize - 1),
    }
}

pub fn link_to_msg(l: &formation::topology::Link) -> msg::Link {
    msg::Link { sender: l.from as u32, receiver: l.to as u32, weight: l.weight }
}

/// The modem channel's counts of one link, as the link-statistics message carries them.
pub fn link_count_from_modem(s: &formation::modem::LinkStats) -> msg::LinkCount {
    msg::LinkCount {
        sender: s.from as u32,
        receiver: s.to as u32,
        delivered: s.delivered,
        sent: s.sent,
        lost_switched_off: 0,
        lost_range: s.out_of_range,
        lost_half_duplex: s.half_duplex,
        lost_collision: s.collision,
        lost_late: s.late,
        lost_noise: s.noise,
        lost_burst: s.burst,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn telemetry_gives_back_the_step_record() {
        // A real step of the paper's scenario: through the messages and back.
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/paper.toml");
        let s = std::sync::Arc::new(formation::files::load_scenario(&root).unwrap());
        let mut agent = formation::sim::Agent::new(s.clone(), 2, formation::control::ControlLaw::Pd).unwrap();
        let mut record = None;
        for n in 0..40 {
            record = Some(agent.step(n, &[]).unwrap().1);
        }
        let r = record.unwrap();
        let back =
            record_from_telemetry(agent.vehicle(), s.run.control_period, &odometry(2, &r), &actuator_state(2, &r));
        assert_eq!((back.step, back.time), (r.step, r.time));
        assert_eq!(back.eta.fixed_rows::<3>(0), r.eta.fixed_rows::<3>(0));
        assert_eq!((back.nu, back.u_cmd, back.actuators), (r.nu, r.u_cmd, r.actuators));
        assert_eq!((back.saturated, back.authority, back.heard), (r.saturated, r.authority, r.heard));
        assert!((back.eta - r.eta).amax() < 1e-14, "θ, ψ through the quaternion");
        assert!((back.eta_dot - r.eta_dot).amax() < 1e-12);
        assert!((back.eta_ddot - r.eta_ddot).amax() < 1e-12);
    }

    #[test]
    fn pitch_yaw_inverts_the_quaternion() {
        for &(theta, psi) in &[(0.0, 0.0), (0.3, -2.9), (-1.2, 3.1), (0.01, 1.0)] {
            let (t, p) = pitch_yaw(&quaternion(theta, psi));
            assert!((t - theta).abs() < 1e-14 && (p - psi).abs() < 1e-14, "{theta} {psi} -> {t} {p}");
        }
    }

    #[test]
    fn quaternion_matches_rotation_matrix() {
        // Heading 90° (east), no pitch: body x (forward) maps to world y (east).
        let q = quaternion(0.0, std::f64::consts::FRAC_PI_2);
        let (x, y, z, w) = (q.x, q.y, q.z, q.w);
        // First column of R(q): image of the body x axis.
        let col = [1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y + z * w), 2.0 * (x * z - y * w)];
        assert!((col[0]).abs() < 1e-12 && (col[1] - 1.0).abs() < 1e-12 && col[2].abs() < 1e-12);
        // Nose up 30° (θ > 0) heading north: forward points up, i.e. negative down.
        let q = quaternion(30f64.to_radians(), 0.0);
        let (x, y, z, w) = (q.x, q.y, q.z, q.w);
        let col = [1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y + z * w), 2.0 * (x * z - y * w)];
        assert!((col[0] - 30f64.to_radians().cos()).abs() < 1e-12 && col[2] < 0.0);
    }

    #[test]
    fn packet_round_trip_is_exact() {
        let p = Packet {
            sender: 3,
            step: 12345,
            eta: Vector5::new(1.0 / 3.0, -2e-300, 7.5, 0.1, -3.0),
            eta_dot: Vector5::new(f64::MIN_POSITIVE, 1.0, 2.0, 3.0, 4.0),
            eta_ddot: Vector5::repeat(std::f64::consts::PI),
        };
        assert_eq!(packet_from_msg(&packet_to_msg(&p, 0.05)), p);
    }

    #[test]
    fn stamps_are_on_the_grid() {
        assert_eq!(msg::Time::from_seconds(0.05 * 3.0), msg::Time { sec: 0, nanosec: 150_000_000 });
        assert_eq!(msg::Time::from_seconds(999.95), msg::Time { sec: 999, nanosec: 950_000_000 });
    }
}
