//! The Foxglove message types the live view publishes, as serde structs in Foxglove's
//! JSON form (message encoding `json`, schema encoding `jsonschema`): field names and
//! nesting as in Foxglove's schemas (`foxglove.SceneUpdate`, `foxglove.FrameTransforms`).
//! Every field the official schema requires is present, including the primitive arrays
//! this view leaves empty (cylinders, triangles, models). The schemas sent with the
//! Foxglove channels are Foxglove's own, exported from the `@foxglove/schemas` npm package
//! (nodes/src/live/schemas/, tests/foxglove/export-schemas.mjs; the conformance test checks
//! they are still equal to the package's); only the view's own metrics schema is written here.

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

/// `foxglove.CylinderPrimitive` (none drawn here; the entity's array is required).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CylinderPrimitive {
    pub pose: Pose,
    pub size: Vector3,
    pub bottom_scale: f64,
    pub top_scale: f64,
    pub color: Color,
}

/// `foxglove.TrianglePrimitive` (none drawn here; the entity's array is required).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrianglePrimitive {
    pub pose: Pose,
    pub points: Vec<Vector3>,
    pub color: Color,
    pub colors: Vec<Color>,
    pub indices: Vec<u32>,
}

/// `foxglove.ModelPrimitive` (none drawn here; the entity's array is required). `data` is
/// the model's bytes, base64 in Foxglove's JSON form.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ModelPrimitive {
    pub pose: Pose,
    pub scale: Vector3,
    pub color: Color,
    pub override_color: bool,
    pub url: String,
    pub media_type: String,
    pub data: String,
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
    pub cylinders: Vec<CylinderPrimitive>,
    pub lines: Vec<LinePrimitive>,
    pub triangles: Vec<TrianglePrimitive>,
    pub texts: Vec<TextPrimitive>,
    pub models: Vec<ModelPrimitive>,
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

/// JSON schemas of the channels. Foxglove's are Foxglove's own (`@foxglove/schemas` 2.1.0,
/// exported verbatim by tests/foxglove/export-schemas.mjs); the metrics schema is this
/// view's own.
pub mod schema {
    fn num() -> &'static str {
        r#"{"type":"number"}"#
    }
    fn time() -> String {
        r#"{"type":"object","properties":{"sec":{"type":"integer","minimum":0},"nsec":{"type":"integer","minimum":0,"maximum":999999999}}}"#.into()
    }
    fn array(items: &str) -> String {
        format!(r#"{{"type":"array","items":{items}}}"#)
    }

    /// `foxglove.SceneUpdate`, as published in `@foxglove/schemas`.
    pub fn scene_update() -> String {
        include_str!("schemas/foxglove.SceneUpdate.json").trim_end().to_string()
    }

    /// `foxglove.FrameTransforms`, as published in `@foxglove/schemas`.
    pub fn frame_transforms() -> String {
        include_str!("schemas/foxglove.FrameTransforms.json").trim_end().to_string()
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
