//! The live view of a running formation (`formation-live`, docs/live.md): [`scene`]
//! composes what is shown from checked vehicle poses and the topology (pure values),
//! [`foxglove`] holds Foxglove's message types in their JSON form, [`server`] serves
//! them over the Foxglove WebSocket protocol together with the built-in page
//! (`page.html`). `formation-bag foxglove` writes the same channels into an MCAP file.

pub mod foxglove;
pub mod scene;
pub mod server;

/// The built-in page: one self-contained file (no external downloads), a client of the
/// same WebSocket channels.
pub const PAGE: &str = include_str!("page.html");

/// The channels of the view, in the live server and in a companion MCAP alike.
pub const SCENE: u32 = 1;
pub const TRANSFORMS: u32 = 2;
pub const METRICS: u32 = 3;

pub fn channels() -> Vec<server::Channel> {
    vec![
        server::Channel {
            id: SCENE,
            topic: "/live/scene".into(),
            schema_name: "foxglove.SceneUpdate".into(),
            schema: foxglove::schema::scene_update(),
        },
        server::Channel {
            id: TRANSFORMS,
            topic: "/live/tf".into(),
            schema_name: "foxglove.FrameTransforms".into(),
            schema: foxglove::schema::frame_transforms(),
        },
        server::Channel {
            id: METRICS,
            topic: "/live/metrics".into(),
            schema_name: "auv_formation.LiveMetrics".into(),
            schema: foxglove::schema::metrics(),
        },
    ]
}

/// One display frame: (channel, log time in ns of simulation time, JSON payload) for
/// each channel, or nothing before the first pose.
pub fn frame(state: &scene::LiveState) -> Vec<(u32, u64, Vec<u8>)> {
    let Some(snap) = state.snapshot() else { return Vec::new() };
    let t = foxglove::Time::from_seconds(snap.time).ns();
    vec![
        (SCENE, t, json(&state.scene(&snap))),
        (TRANSFORMS, t, json(&state.transforms(&snap))),
        (METRICS, t, json(&state.metrics(&snap))),
    ]
}

/// These types hold only numbers, strings and lists: serialization cannot fail (and
/// the scene never holds NaN, which JSON cannot carry: `scene` takes checked poses).
fn json<T: serde::Serialize>(v: &T) -> Vec<u8> {
    serde_json::to_vec(v).expect("plain data serializes")
}
