//! Rust mirrors of the ROS 2 messages the nodes exchange.
//!
//! CDR is positional: every struct lists its fields in exactly the order of its `.msg`
//! file. Each struct is declared through [`ros_message!`], which also records the
//! field names and ROS types in declaration order ([`RosMessage::fields`]), so
//! `nodes/tests/it/msgs.rs` can check the Rust side against `msgs/msg/*.msg` (and against the
//! standard definitions it quotes): the struct itself is the one Rust-side source.

pub mod auv;
pub mod std_types;

pub use auv::*;
pub use std_types::*;

/// A type with a ROS interface-definition spelling ("float64", "uint32[]", "std_msgs/Header").
pub trait RosType {
    fn ros_type() -> String;
}

macro_rules! primitive {
    ($($t:ty => $name:literal),* $(,)?) => {
        $(impl RosType for $t { fn ros_type() -> String { $name.into() } })*
    };
}
primitive!(bool => "bool", u8 => "uint8", i32 => "int32", u32 => "uint32", u64 => "uint64", f64 => "float64", String => "string");

impl<T: RosType, const N: usize> RosType for [T; N] {
    fn ros_type() -> String {
        format!("{}[{N}]", T::ros_type())
    }
}

impl<T: RosType> RosType for Vec<T> {
    fn ros_type() -> String {
        format!("{}[]", T::ros_type())
    }
}

/// A ROS message: its type name and its fields (and constants) in wire order.
pub trait RosMessage: RosType + serde::Serialize + serde::de::DeserializeOwned {
    /// (package, name), as `MessageTypeName::new` takes them.
    const TYPE: (&'static str, &'static str);
    /// (field name, ROS type) in declaration order.
    fn fields() -> Vec<(&'static str, String)>;
    /// (constant name, ROS type, value as written in the `.msg`).
    fn constants() -> Vec<(&'static str, String, String)> {
        Vec::new()
    }
    fn type_name() -> ros2_client::MessageTypeName {
        ros2_client::MessageTypeName::new(Self::TYPE.0, Self::TYPE.1)
    }
}

/// Declares a message struct (serde, positional CDR) and its [`RosMessage`] impl.
macro_rules! ros_message {
    (
        $(#[$attr:meta])*
        pub struct $name:ident ($pkg:literal) {
            $( $(#[$fattr:meta])* pub $field:ident : $ty:ty ),* $(,)?
        }
        $( consts { $( $cname:ident : $cty:ty = $cval:expr ),* $(,)? } )?
    ) => {
        $(#[$attr])*
        #[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
        pub struct $name {
            $( $(#[$fattr])* pub $field : $ty ),*
        }
        impl $name {
            $( $( pub const $cname: $cty = $cval; )* )?
        }
        impl $crate::msg::RosType for $name {
            fn ros_type() -> String {
                concat!($pkg, "/", stringify!($name)).into()
            }
        }
        impl ros2_client::Message for $name {}
        impl $crate::msg::RosMessage for $name {
            const TYPE: (&'static str, &'static str) = ($pkg, stringify!($name));
            fn fields() -> Vec<(&'static str, String)> {
                vec![ $( (stringify!($field), <$ty as $crate::msg::RosType>::ros_type()) ),* ]
            }
            fn constants() -> Vec<(&'static str, String, String)> {
                vec![ $( $( (stringify!($cname), <$cty as $crate::msg::RosType>::ros_type(), ($cval).to_string()) ),* )? ]
            }
        }
    };
}
pub(crate) use ros_message;

/// One message definition: its type ("pkg/Name"), fields and constants in wire order.
pub struct Definition {
    pub type_name: String,
    pub fields: Vec<(&'static str, String)>,
    pub constants: Vec<(&'static str, String, String)>,
}

impl Definition {
    pub fn of<M: RosMessage>() -> Self {
        Self { type_name: M::ros_type(), fields: M::fields(), constants: M::constants() }
    }

    /// The `.msg` text (constants, then fields; comments and defaults left out), e.g.
    /// "uint8 STATUS_GO=0\nstd_msgs/Header header\n…".
    pub fn text(&self) -> String {
        let constants = self.constants.iter().map(|(n, t, v)| format!("{t} {n}={v}\n"));
        let fields = self.fields.iter().map(|(n, t)| format!("{t} {n}\n"));
        constants.chain(fields).collect()
    }

    /// The message types its fields nest ("std_msgs/Header" for "std_msgs/Header[]").
    pub fn nested(&self) -> impl DoubleEndedIterator<Item = &str> {
        self.fields.iter().map(|(_, t)| t.split('[').next().unwrap_or(t)).filter(|t| t.contains('/'))
    }
}

/// Every message type the nodes know (standard and `auv_formation_msgs`).
pub fn definitions() -> Vec<Definition> {
    vec![
        Definition::of::<Time>(),
        Definition::of::<Header>(),
        Definition::of::<Point>(),
        Definition::of::<Quaternion>(),
        Definition::of::<Vector3>(),
        Definition::of::<Pose>(),
        Definition::of::<PoseWithCovariance>(),
        Definition::of::<Twist>(),
        Definition::of::<TwistWithCovariance>(),
        Definition::of::<Odometry>(),
        Definition::of::<Wrench>(),
        Definition::of::<WrenchStamped>(),
        Definition::of::<Clock>(),
        Definition::of::<AcousticPacket>(),
        Definition::of::<Delivery>(),
        Definition::of::<DeliveryList>(),
        Definition::of::<Link>(),
        Definition::of::<TopologyState>(),
        Definition::of::<LinkCount>(),
        Definition::of::<LinkStatistics>(),
        Definition::of::<ActuatorState>(),
        Definition::of::<CertifiedGains>(),
        Definition::of::<DeliveryBatch>(),
        Definition::of::<PacketBatch>(),
    ]
}

/// The `ros2msg` schema of `M` as rosbag2 stores it in MCAP: M's own definition, then
/// every type it nests (depth first, each once), each after a line of 80 `=` and
/// "MSG: pkg/Name". Readers (rosbag2, Foxglove, mcap-ros2-support) decode CDR from it.
pub fn schema_text<M: RosMessage>() -> String {
    let all = definitions();
    let find = |t: &str| all.iter().find(|d| d.type_name == t);
    let root = Definition::of::<M>();
    let mut text = root.text();
    let mut seen: Vec<String> = Vec::new();
    let mut stack: Vec<String> = root.nested().rev().map(str::to_string).collect();
    while let Some(t) = stack.pop() {
        if seen.contains(&t) {
            continue;
        }
        // Every nested type is one of `definitions()` (nodes/tests/it/msgs.rs checks the set).
        let Some(d) = find(&t) else { continue };
        text.push_str(&"=".repeat(80));
        text.push_str(&format!("\nMSG: {t}\n"));
        text.push_str(&d.text());
        stack.extend(d.nested().rev().map(str::to_string));
        seen.push(t);
    }
    text
}
