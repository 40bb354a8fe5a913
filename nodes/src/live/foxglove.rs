//! The Foxglove message types the live view publishes, as serde structs in Foxglove's
//! JSON form (message encoding `json`, schema encoding `jsonschema`): field names and
//! nesting as in Foxglove's schemas (`foxglove.SceneUpdate`, `foxglove.FrameTransforms`),
//! restricted to the primitives used here. The JSON schemas sent with the channels are
//! written from these structs ([`schema`]); Foxglove recognizes the messages by their
//! schema name.

use serde::{Deserialize, Serialize};

#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Time {
    pub sec: u32,
    pub nsec: u32,
}

impl Time {
    /// Simulation seconds (≥ 0; negative or non-finite become 0) as (sec, nsec).
    pub fn from_seconds(t: f64) -> Self {
        let ns = if t.is_finite() && t > 0.0 { (t * 1e9).round() as u64 } else { 0 };
        Self::from_ns(ns)
    }
    pub fn from_ns(ns: u64) -> Self {
        Time { sec: (ns / 1_000_000_000).min(u32::MAX as u64) as u32, nsec: (ns % 1_000_000_000) as u32 }
    }
    pub fn ns(&self) -> u64 {
        self.sec as u64 * 1_000_000_000 + self.nsec as u64
    }
}

#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Vector3 {
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Quaternion {
    pub x: f64,
    pub y: f64,
    pub z: f64,
    pub w: f64,
}

impl Default for Quaternion {
    fn default() -> Self {
        Quaternion { x: 0.0, y: 0.0, z: 0.0, w: 1.0 }
    }
}

#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Pose {
    pub position: Vector3,
    pub orientation: Quaternion,
}

#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Color {
    pub r: f64,
    pub g: f64,
    pub b: f64,
    pub a: f64,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ArrowPrimitive {
    pub pose: Pose,
    pub shaft_length: f64,
    pub shaft_diameter: f64,
    pub head_length: f64,
    pub head_diameter: f64,
    pub color: Color,
}

/// A cube (`foxglove.CubePrimitive`) or a sphere (`foxglove.SpherePrimitive`): same fields.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ShapePrimitive {
    pub pose: Pose,
    pub size: Vector3,
    pub color: Color,
}

/// `foxglove.LinePrimitive` type: 0 line strip, 1 line loop, 2 line list.
pub const LINE_STRIP: u8 = 0;
pub const LINE_LIST: u8 = 2;

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LinePrimitive {
    #[serde(rename = "type")]
    pub kind: u8,
    pub pose: Pose,
    pub thickness: f64,
    pub scale_invariant: bool,
    pub points: Vec<Vector3>,
    pub color: Color,
    pub colors: Vec<Color>,
    pub indices: Vec<u32>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TextPrimitive {
    pub pose: Pose,
    pub billboard: bool,
    pub font_size: f64,
    pub scale_invariant: bool,
    pub color: Color,
    pub text: String,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct KeyValuePair {
    pub key: String,
    pub value: String,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SceneEntity {
    pub timestamp: Time,
    pub frame_id: String,
    pub id: String,
    /// Zero: shown until replaced (every update replaces every entity by id).
    pub lifetime: Time,
    pub frame_locked: bool,
    pub metadata: Vec<KeyValuePair>,
    pub arrows: Vec<ArrowPrimitive>,
    pub cubes: Vec<ShapePrimitive>,
    pub spheres: Vec<ShapePrimitive>,
    pub lines: Vec<LinePrimitive>,
    pub texts: Vec<TextPrimitive>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SceneEntityDeletion {
    pub timestamp: Time,
    #[serde(rename = "type")]
    pub kind: u8,
    pub id: String,
}

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SceneUpdate {
    pub deletions: Vec<SceneEntityDeletion>,
    pub entities: Vec<SceneEntity>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FrameTransform {
    pub timestamp: Time,
    pub parent_frame_id: String,
    pub child_frame_id: String,
    pub translation: Vector3,
    pub rotation: Quaternion,
}

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct FrameTransforms {
    pub transforms: Vec<FrameTransform>,
}

/// JSON schemas of the channels, written here (not copied): what each field is, in the
/// JSON Schema vocabulary Foxglove reads for `jsonschema` channels.
pub mod schema {
    fn num() -> &'static str {
        r#"{"type":"number"}"#
    }
    fn time() -> String {
        r#"{"type":"object","properties":{"sec":{"type":"integer","minimum":0},"nsec":{"type":"integer","minimum":0,"maximum":999999999}}}"#.into()
    }
    fn vector3() -> String {
        format!(r#"{{"type":"object","properties":{{"x":{n},"y":{n},"z":{n}}}}}"#, n = num())
    }
    fn quaternion() -> String {
        format!(r#"{{"type":"object","properties":{{"x":{n},"y":{n},"z":{n},"w":{n}}}}}"#, n = num())
    }
    fn pose() -> String {
        format!(r#"{{"type":"object","properties":{{"position":{},"orientation":{}}}}}"#, vector3(), quaternion())
    }
    fn color() -> String {
        format!(r#"{{"type":"object","properties":{{"r":{n},"g":{n},"b":{n},"a":{n}}}}}"#, n = num())
    }
    fn array(items: &str) -> String {
        format!(r#"{{"type":"array","items":{items}}}"#)
    }

    pub fn scene_update() -> String {
        let arrow = format!(
            r#"{{"type":"object","properties":{{"pose":{},"shaft_length":{n},"shaft_diameter":{n},"head_length":{n},"head_diameter":{n},"color":{}}}}}"#,
            pose(),
            color(),
            n = num()
        );
        let shape = format!(
            r#"{{"type":"object","properties":{{"pose":{},"size":{},"color":{}}}}}"#,
            pose(),
            vector3(),
            color()
        );
        let line = format!(
            r#"{{"type":"object","properties":{{"type":{{"type":"integer","description":"0 line strip, 1 line loop, 2 line list"}},"pose":{},"thickness":{n},"scale_invariant":{{"type":"boolean"}},"points":{},"color":{},"colors":{},"indices":{}}}}}"#,
            pose(),
            array(&vector3()),
            color(),
            array(&color()),
            array(r#"{"type":"integer","minimum":0}"#),
            n = num()
        );
        let text = format!(
            r#"{{"type":"object","properties":{{"pose":{},"billboard":{{"type":"boolean"}},"font_size":{n},"scale_invariant":{{"type":"boolean"}},"color":{},"text":{{"type":"string"}}}}}}"#,
            pose(),
            color(),
            n = num()
        );
        let kv = r#"{"type":"object","properties":{"key":{"type":"string"},"value":{"type":"string"}}}"#;
        let entity = format!(
            r#"{{"type":"object","properties":{{"timestamp":{t},"frame_id":{{"type":"string"}},"id":{{"type":"string"}},"lifetime":{t},"frame_locked":{{"type":"boolean"}},"metadata":{},"arrows":{},"cubes":{},"spheres":{},"lines":{},"texts":{}}}}}"#,
            array(kv),
            array(&arrow),
            array(&shape),
            array(&shape),
            array(&line),
            array(&text),
            t = time()
        );
        let deletion = format!(
            r#"{{"type":"object","properties":{{"timestamp":{},"type":{{"type":"integer","description":"0 matching id, 1 all"}},"id":{{"type":"string"}}}}}}"#,
            time()
        );
        format!(
            r#"{{"title":"foxglove.SceneUpdate","type":"object","properties":{{"deletions":{},"entities":{}}}}}"#,
            array(&deletion),
            array(&entity)
        )
    }

    pub fn frame_transforms() -> String {
        let tf = format!(
            r#"{{"type":"object","properties":{{"timestamp":{},"parent_frame_id":{{"type":"string"}},"child_frame_id":{{"type":"string"}},"translation":{},"rotation":{}}}}}"#,
            time(),
            vector3(),
            quaternion()
        );
        format!(
            r#"{{"title":"foxglove.FrameTransforms","type":"object","properties":{{"transforms":{}}}}}"#,
            array(&tf)
        )
    }

    /// The plottable values (`auv_formation.LiveMetrics`, [`crate::live::scene::Metrics`]).
    pub fn metrics() -> String {
        let link = format!(
            r#"{{"type":"object","properties":{{"sender":{{"type":"integer"}},"receiver":{{"type":"integer"}},"state":{{"type":"string","enum":["up","dropped"]}},"up":{{"type":"integer","description":"1 up, 0 dropped"}},"delay":{n}}}}}"#,
            n = num()
        );
        format!(
            r#"{{"title":"auv_formation.LiveMetrics","type":"object","properties":{{"timestamp":{},"step":{{"type":"integer"}},"time":{n},"formation_error":{},"max_formation_error":{n},"delay":{n},"lag":{n},"mode":{{"type":"integer"}},"links_up":{{"type":"integer"}},"links":{}}}}}"#,
            time(),
            array(num()),
            array(&link),
            n = num()
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn schemas_are_json() {
        for s in [schema::scene_update(), schema::frame_transforms(), schema::metrics()] {
            let v: serde_json::Value = serde_json::from_str(&s).unwrap();
            assert_eq!(v["type"], "object");
        }
    }

    #[test]
    fn time_splits_seconds() {
        let t = Time::from_seconds(12.345);
        assert_eq!((t.sec, t.nsec), (12, 345_000_000));
        assert_eq!(Time::from_seconds(f64::NAN), Time::default());
        assert_eq!(Time::from_ns(t.ns()), t);
    }
}
