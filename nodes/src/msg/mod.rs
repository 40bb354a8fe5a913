//! Rust mirrors of the ROS 2 messages the nodes exchange.
//!
//! CDR is positional: every struct lists its fields in exactly the order of its `.msg`
//! file. Each struct is declared through [`ros_message!`], which also records the
//! field names and ROS types in declaration order ([`RosMessage::fields`]), so
//! `tests/msgs.rs` can check the Rust side against `msgs/msg/*.msg` (and against the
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
