//! Standard ROS 2 messages used as they are: `builtin_interfaces/Time`,
//! `std_msgs/Header`, the `geometry_msgs` the odometry and wrench need,
//! `nav_msgs/Odometry`, `geometry_msgs/WrenchStamped` and `rosgraph_msgs/Clock`.
//! (Their definitions are quoted in `nodes/tests/it/msgs.rs`.)

use super::ros_message;
use serde_big_array::BigArray;

ros_message! {
    /// `builtin_interfaces/msg/Time`: seconds and nanoseconds.
    pub struct Time("builtin_interfaces") { pub sec: i32, pub nanosec: u32 }
}

impl Default for Time {
    fn default() -> Self {
        Self { sec: 0, nanosec: 0 }
    }
}

impl Time {
    /// Time of `seconds` ≥ 0, rounded to the nanosecond.
    pub fn from_seconds(seconds: f64) -> Self {
        let nanos = (seconds.max(0.0) * 1e9).round() as i64;
        Self { sec: (nanos / 1_000_000_000) as i32, nanosec: (nanos % 1_000_000_000) as u32 }
    }
    pub fn seconds(&self) -> f64 {
        self.sec as f64 + self.nanosec as f64 * 1e-9
    }
    /// Wall-clock time now (for messages not on the simulation clock).
    pub fn now() -> Self {
        let d = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap_or_default();
        Self { sec: d.as_secs() as i32, nanosec: d.subsec_nanos() }
    }
}

ros_message! {
    /// `std_msgs/msg/Header`.
    pub struct Header("std_msgs") { pub stamp: Time, pub frame_id: String }
}

ros_message! {
    /// `geometry_msgs/msg/Point` (m).
    pub struct Point("geometry_msgs") { pub x: f64, pub y: f64, pub z: f64 }
}

ros_message! {
    /// `geometry_msgs/msg/Quaternion` (x, y, z, w).
    pub struct Quaternion("geometry_msgs") { pub x: f64, pub y: f64, pub z: f64, pub w: f64 }
}

ros_message! {
    /// `geometry_msgs/msg/Vector3`.
    pub struct Vector3("geometry_msgs") { pub x: f64, pub y: f64, pub z: f64 }
}

ros_message! {
    /// `geometry_msgs/msg/Pose`.
    pub struct Pose("geometry_msgs") { pub position: Point, pub orientation: Quaternion }
}

ros_message! {
    /// `geometry_msgs/msg/PoseWithCovariance`; row-major 6×6 over (x, y, z, rotX, rotY, rotZ).
    pub struct PoseWithCovariance("geometry_msgs") {
        pub pose: Pose,
        #[serde(with = "BigArray")]
        pub covariance: [f64; 36],
    }
}

ros_message! {
    /// `geometry_msgs/msg/Twist`.
    pub struct Twist("geometry_msgs") { pub linear: Vector3, pub angular: Vector3 }
}

ros_message! {
    /// `geometry_msgs/msg/TwistWithCovariance`.
    pub struct TwistWithCovariance("geometry_msgs") {
        pub twist: Twist,
        #[serde(with = "BigArray")]
        pub covariance: [f64; 36],
    }
}

ros_message! {
    /// `nav_msgs/msg/Odometry`: pose in `header.frame_id`, twist in `child_frame_id`.
    pub struct Odometry("nav_msgs") {
        pub header: Header,
        pub child_frame_id: String,
        pub pose: PoseWithCovariance,
        pub twist: TwistWithCovariance,
    }
}

ros_message! {
    /// `geometry_msgs/msg/Wrench` (N, N·m).
    pub struct Wrench("geometry_msgs") { pub force: Vector3, pub torque: Vector3 }
}

ros_message! {
    /// `geometry_msgs/msg/WrenchStamped`.
    pub struct WrenchStamped("geometry_msgs") { pub header: Header, pub wrench: Wrench }
}

ros_message! {
    /// `rosgraph_msgs/msg/Clock`: the simulation time on `/clock`.
    pub struct Clock("rosgraph_msgs") { pub clock: Time }
}
