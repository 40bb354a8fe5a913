//! One source of truth for the messages: the `.msg` files of msgs/ (and the standard
//! definitions quoted below) must list exactly the fields — names, types, order — and
//! constants of the Rust structs in `formation_nodes::msg`, because CDR is positional.

use formation_nodes::msg::{self, RosMessage};
use std::path::{Path, PathBuf};

const PRIMITIVES: &[&str] = &[
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32", "uint32", "int64",
    "uint64", "string", "wstring",
];

type Fields = Vec<(String, String)>;
type Constants = Vec<(String, String, String)>;

/// Parses a `.msg` definition into (fields, constants); nested types are made
/// package-qualified ("pkg/Type") relative to `package`.
fn parse_msg(package: &str, text: &str) -> (Fields, Constants) {
    let mut fields = Vec::new();
    let mut constants = Vec::new();
    for raw in text.lines() {
        let line = raw.split('#').next().unwrap().trim();
        if line.is_empty() {
            continue;
        }
        let (ty, rest) = line.split_once(char::is_whitespace).unwrap_or_else(|| panic!("bad line {raw:?}"));
        let rest = rest.trim();
        let ty = qualify(package, ty);
        if let Some((name, value)) = rest.split_once('=') {
            constants.push((name.trim().to_string(), ty, value.trim().to_string()));
        } else {
            // "float64 w 1": a default value may follow the name.
            let name = rest.split_whitespace().next().unwrap();
            fields.push((name.to_string(), ty));
        }
    }
    (fields, constants)
}

fn qualify(package: &str, ty: &str) -> String {
    let (base, array) = match ty.find('[') {
        Some(i) => (&ty[..i], &ty[i..]),
        None => (ty, ""),
    };
    let base = if PRIMITIVES.contains(&base) {
        base.to_string()
    } else if let Some((pkg, name)) = base.split_once('/') {
        format!("{pkg}/{}", name.trim_start_matches("msg/"))
    } else {
        format!("{package}/{base}")
    };
    format!("{base}{array}")
}

fn msgs_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../msgs")
}

fn rust_fields<M: RosMessage>() -> Fields {
    M::fields().into_iter().map(|(n, t)| (n.to_string(), t)).collect()
}

#[test]
fn package_messages_match_msg_files_field_for_field() {
    let dir = msgs_dir().join("msg");
    let mut on_disk: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .filter(|n| n.ends_with(".msg"))
        .map(|n| n.trim_end_matches(".msg").to_string())
        .collect();
    on_disk.sort();
    let rust = msg::package_messages();
    let mut names: Vec<String> = rust.iter().map(|(n, _, _)| n.to_string()).collect();
    names.sort();
    assert_eq!(on_disk, names, "every msgs/msg/*.msg needs a Rust struct and vice versa");
    for (name, fields, constants) in rust {
        let text = std::fs::read_to_string(dir.join(format!("{name}.msg"))).unwrap();
        let (want_fields, want_constants) = parse_msg("auv_formation_msgs", &text);
        let got: Fields = fields.into_iter().map(|(n, t)| (n.to_string(), t)).collect();
        assert_eq!(got, want_fields, "fields of {name} (Rust vs msgs/msg/{name}.msg)");
        let got: Constants = constants.into_iter().map(|(n, t, v)| (n.to_string(), t, v)).collect();
        assert_eq!(got, want_constants, "constants of {name}");
    }
}

#[test]
fn cmake_lists_every_message_in_rust_order() {
    let cmake = std::fs::read_to_string(msgs_dir().join("CMakeLists.txt")).unwrap();
    let listed: Vec<String> = cmake
        .lines()
        .map(str::trim)
        .filter_map(|l| l.strip_prefix("\"msg/").and_then(|l| l.strip_suffix(".msg\"")))
        .map(String::from)
        .collect();
    let rust: Vec<String> = msg::package_messages().iter().map(|(n, _, _)| n.to_string()).collect();
    assert_eq!(listed, rust);
    let package = std::fs::read_to_string(msgs_dir().join("package.xml")).unwrap();
    assert!(package.contains("<name>auv_formation_msgs</name>") && package.contains("rosidl_interface_packages"));
}

/// The standard definitions (ROS 2 common_interfaces / rcl_interfaces, comments left out).
const STANDARD: &[(&str, &str, &str)] = &[
    ("builtin_interfaces", "Time", "int32 sec\nuint32 nanosec"),
    ("std_msgs", "Header", "builtin_interfaces/Time stamp\nstring frame_id"),
    ("geometry_msgs", "Point", "float64 x\nfloat64 y\nfloat64 z"),
    ("geometry_msgs", "Quaternion", "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1"),
    ("geometry_msgs", "Vector3", "float64 x\nfloat64 y\nfloat64 z"),
    ("geometry_msgs", "Pose", "Point position\nQuaternion orientation"),
    ("geometry_msgs", "PoseWithCovariance", "Pose pose\nfloat64[36] covariance"),
    ("geometry_msgs", "Twist", "Vector3  linear\nVector3  angular"),
    ("geometry_msgs", "TwistWithCovariance", "Twist twist\nfloat64[36] covariance"),
    (
        "nav_msgs",
        "Odometry",
        "std_msgs/Header header\nstring child_frame_id\ngeometry_msgs/PoseWithCovariance pose\ngeometry_msgs/TwistWithCovariance twist",
    ),
    ("geometry_msgs", "Wrench", "Vector3  force\nVector3  torque"),
    ("geometry_msgs", "WrenchStamped", "std_msgs/Header header\nWrench wrench"),
    ("rosgraph_msgs", "Clock", "builtin_interfaces/Time clock"),
];

#[test]
fn standard_messages_match_their_definitions() {
    let rust: Vec<((&str, &str), Fields)> = vec![
        (msg::Time::TYPE, rust_fields::<msg::Time>()),
        (msg::Header::TYPE, rust_fields::<msg::Header>()),
        (msg::Point::TYPE, rust_fields::<msg::Point>()),
        (msg::Quaternion::TYPE, rust_fields::<msg::Quaternion>()),
        (msg::Vector3::TYPE, rust_fields::<msg::Vector3>()),
        (msg::Pose::TYPE, rust_fields::<msg::Pose>()),
        (msg::PoseWithCovariance::TYPE, rust_fields::<msg::PoseWithCovariance>()),
        (msg::Twist::TYPE, rust_fields::<msg::Twist>()),
        (msg::TwistWithCovariance::TYPE, rust_fields::<msg::TwistWithCovariance>()),
        (msg::Odometry::TYPE, rust_fields::<msg::Odometry>()),
        (msg::Wrench::TYPE, rust_fields::<msg::Wrench>()),
        (msg::WrenchStamped::TYPE, rust_fields::<msg::WrenchStamped>()),
        (msg::Clock::TYPE, rust_fields::<msg::Clock>()),
    ];
    assert_eq!(rust.len(), STANDARD.len());
    for (((pkg, name), got), (spkg, sname, def)) in rust.into_iter().zip(STANDARD) {
        assert_eq!((pkg, name), (*spkg, *sname));
        let (want, _) = parse_msg(pkg, def);
        assert_eq!(got, want, "fields of {pkg}/{name}");
    }
}

#[test]
fn parser_reads_constants_defaults_and_arrays() {
    let (f, c) = parse_msg("p", "uint8 A = 3 # c\nfloat64[5] x  # m\nQ[] qs\nother/T t\nfloat64 w 1\n");
    assert_eq!(c, vec![("A".to_string(), "uint8".to_string(), "3".to_string())]);
    let want: Fields = [("x", "float64[5]"), ("qs", "p/Q[]"), ("t", "other/T"), ("w", "float64")]
        .iter()
        .map(|(a, b)| (a.to_string(), b.to_string()))
        .collect();
    assert_eq!(f, want);
}

#[test]
fn every_nested_type_has_a_definition() {
    let all = msg::definitions();
    for d in &all {
        for t in d.nested() {
            assert!(all.iter().any(|x| x.type_name == t), "{} nests {t}, which has no definition", d.type_name);
        }
    }
}

#[test]
fn bag_schema_lists_every_nested_type_once_in_rosbag2_layout() {
    let text = msg::schema_text::<msg::Odometry>();
    let sections: Vec<&str> = text.lines().filter_map(|l| l.strip_prefix("MSG: ")).collect();
    let mut sorted = sections.clone();
    sorted.sort();
    let mut want = vec![
        "builtin_interfaces/Time",
        "geometry_msgs/Point",
        "geometry_msgs/Pose",
        "geometry_msgs/PoseWithCovariance",
        "geometry_msgs/Quaternion",
        "geometry_msgs/Twist",
        "geometry_msgs/TwistWithCovariance",
        "geometry_msgs/Vector3",
        "std_msgs/Header",
    ];
    want.sort();
    assert_eq!(sorted, want);
    // The root definition comes first, each section after a line of 80 '='.
    assert!(text.starts_with("std_msgs/Header header\nstring child_frame_id\n"));
    assert_eq!(text.matches(&"=".repeat(80)).count(), want.len());
    // Constants are written NAME=value, as rosidl parsers read them.
    assert!(msg::schema_text::<msg::DeliveryList>().starts_with("uint8 STATUS_GO=0\nuint8 STATUS_END=1\n"));
}
