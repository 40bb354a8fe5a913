//! What the live view shows, as pure values: vehicle poses (checked), the formation's
//! slots, the links of the topology in force and their state → Foxglove scene entities,
//! frame transforms and the plottable metrics; and the wall-clock throttle. No ROS, no
//! sockets, no clock: the live node and `formation-bag foxglove` feed it alike.

use super::foxglove::{self as fg, Color, Pose, Quaternion, SceneEntity, Vector3};
use formation::scenario::Scenario;
use std::collections::VecDeque;

pub const WORLD_FRAME: &str = crate::convert::WORLD_FRAME;
/// An east-north-up parent of `world_ned`, so Foxglove's z-up 3-D view can show the
/// formation upright (pick `map` as the display frame).
pub const ENU_FRAME: &str = "map";

/// One vehicle's pose at one step, from its odometry.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VehiclePose {
    pub step: u64,
    /// Simulation time (s).
    pub time: f64,
    /// North, east, down (m).
    pub position: [f64; 3],
    /// Pitch θ, yaw ψ (rad); roll is 0 in the 5-DOF model.
    pub pitch: f64,
    pub yaw: f64,
}

/// Why an odometry sample was not drawn.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Refused {
    NotFinite,
    OutOfBounds,
    WrongFrame,
    NotUnitQuaternion,
    OffGrid,
    UnknownVehicle,
}

impl Refused {
    pub const ALL: [Refused; 6] = [
        Refused::NotFinite,
        Refused::OutOfBounds,
        Refused::WrongFrame,
        Refused::NotUnitQuaternion,
        Refused::OffGrid,
        Refused::UnknownVehicle,
    ];
    pub fn describe(self) -> &'static str {
        match self {
            Refused::NotFinite => "not finite",
            Refused::OutOfBounds => "beyond the physical bounds",
            Refused::WrongFrame => "wrong frame ids",
            Refused::NotUnitQuaternion => "not a unit quaternion",
            Refused::OffGrid => "stamp off the control grid",
            Refused::UnknownVehicle => "not a vehicle of the formation",
        }
    }
    pub fn index(self) -> usize {
        Refused::ALL.iter().position(|r| *r == self).expect("listed")
    }
}

/// Unit quaternion (x, y, z, w) of the ZYX Euler angles (φ = 0, θ, ψ): body FRD → NED
/// (the odometry's own, `convert::quaternion`).
pub fn orientation(pitch: f64, yaw: f64) -> Quaternion {
    let q = crate::convert::quaternion(pitch, yaw);
    Quaternion { x: q.x, y: q.y, z: q.z, w: q.w }
}

/// Checks an odometry sample of vehicle `id` and turns it into a pose: frames
/// `world_ned` / `auvN/base_link_frd`, every number finite, position within the
/// scenario's physical bounds, a unit quaternion without roll, a stamp on the control
/// grid. Nothing refused here reaches the scene (a NaN would make the page and Foxglove
/// draw nothing, or garbage).
pub fn pose_from_odometry(
    id: usize,
    m: &crate::msg::Odometry,
    vehicles: usize,
    bounds: &formation::validation::PhysicalBounds,
    period: f64,
) -> Result<VehiclePose, Refused> {
    if id >= vehicles {
        return Err(Refused::UnknownVehicle);
    }
    if m.header.frame_id != WORLD_FRAME || m.child_frame_id != crate::convert::body_frame(id) {
        return Err(Refused::WrongFrame);
    }
    let p = &m.pose.pose.position;
    let q = &m.pose.pose.orientation;
    if ![p.x, p.y, p.z, q.x, q.y, q.z, q.w].iter().all(|x| x.is_finite()) {
        return Err(Refused::NotFinite);
    }
    if [p.x, p.y, p.z].iter().any(|x| x.abs() > bounds.position) {
        return Err(Refused::OutOfBounds);
    }
    let norm = (q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w).sqrt();
    if (norm - 1.0).abs() > 1e-6 {
        return Err(Refused::NotUnitQuaternion);
    }
    let (pitch, yaw) = crate::convert::pitch_yaw(q);
    // Roll-free: the quaternion rebuilt from (θ, ψ) is the one sent (or its negative).
    let back = crate::convert::quaternion(pitch, yaw);
    let dot = back.x * q.x + back.y * q.y + back.z * q.z + back.w * q.w;
    if (dot.abs() - 1.0).abs() > 1e-6 {
        return Err(Refused::NotUnitQuaternion);
    }
    if pitch.abs() > bounds.pitch {
        return Err(Refused::OutOfBounds);
    }
    let time = m.header.stamp.sec as f64 + m.header.stamp.nanosec as f64 * 1e-9;
    let n = time / period;
    if m.header.stamp.sec < 0 || m.header.stamp.nanosec >= 1_000_000_000 || (n - n.round()).abs() > 1e-3 {
        return Err(Refused::OffGrid);
    }
    Ok(VehiclePose { step: n.round() as u64, time, position: [p.x, p.y, p.z], pitch, yaw })
}

/// A directed link of the union graph and whether the topology in force has it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LinkView {
    pub sender: usize,
    pub receiver: usize,
    pub up: bool,
}

/// The topology in force, as announced on /formation/topology.
#[derive(Clone, Debug, PartialEq)]
pub struct TopologyView {
    pub step: u64,
    pub mode: u32,
    pub links: Vec<(usize, usize)>,
}

impl TopologyView {
    /// The topology in force, if every link is between vehicles of the formation (into a
    /// follower) and the mode is one of the scenario's `modes` (0: the union).
    pub fn from_msg(m: &crate::msg::TopologyState, vehicles: usize, modes: u32) -> Option<Self> {
        if m.mode > modes || m.links.len() > vehicles * vehicles {
            return None;
        }
        let mut links = Vec::with_capacity(m.links.len());
        for l in &m.links {
            let (s, r) = (l.sender as usize, l.receiver as usize);
            if s >= vehicles || r == 0 || r >= vehicles || s == r || !l.weight.is_finite() {
                return None;
            }
            links.push((s, r));
        }
        // A link listed twice is not a topology (and would cost the drawing twice).
        let mut sorted = links.clone();
        sorted.sort_unstable();
        if sorted.windows(2).any(|w| w[0] == w[1]) {
            return None;
        }
        Some(TopologyView { step: m.step, mode: m.mode, links })
    }
}

/// Display settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Style {
    /// Trail: one point per this many seconds of simulation time…
    pub trail_spacing: f64,
    /// …and at most this many points.
    pub trail_points: usize,
}

impl Default for Style {
    fn default() -> Self {
        Style { trail_spacing: 1.0, trail_points: 300 }
    }
}

/// How many poses per vehicle are kept to find a step every vehicle has reported.
const HISTORY: usize = 256;

/// Everything the view knows: the scenario's constants and what came from the wire.
pub struct LiveState {
    vehicles: usize,
    offsets: Vec<[f64; 3]>,
    union: Vec<(usize, usize)>,
    hull_length: f64,
    period: f64,
    delay: formation::channel::ChannelTiming,
    style: Style,
    history: Vec<VecDeque<VehiclePose>>,
    trails: Vec<VecDeque<[f64; 3]>>,
    trail_slot: Vec<Option<i64>>,
    topology: Option<TopologyView>,
    pub refused: [u64; 6],
}

/// One instant of the formation: the poses of one step (when every vehicle seen has it).
#[derive(Clone, Debug, PartialEq)]
pub struct Snapshot {
    pub step: u64,
    pub time: f64,
    /// By vehicle id; `None` until its first odometry.
    pub poses: Vec<Option<VehiclePose>>,
    /// Whether every pose is of `step` (else each vehicle's latest).
    pub same_step: bool,
}

/// The plottable values of an instant (channel `/live/metrics`).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Metrics {
    pub timestamp: fg::Time,
    pub step: u64,
    pub time: f64,
    /// ‖p_i − (p_0 + d_i)‖ of followers 1, 2, … (index i − 1), up to the first one
    /// without a pose yet (no NaN placeholder: JSON has none).
    pub formation_error: Vec<f64>,
    pub max_formation_error: f64,
    /// τ(t) of the channel (s), as in the delivery lists.
    pub delay: f64,
    /// Age of the delivered state, k(n)·T (s).
    pub lag: f64,
    pub mode: u32,
    pub links_up: u32,
    pub links: Vec<LinkMetric>,
}

#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct LinkMetric {
    pub sender: u32,
    pub receiver: u32,
    pub state: String,
    pub up: u8,
    /// Delay of what the link delivers (s); 0 when dropped.
    pub delay: f64,
}

impl LiveState {
    pub fn for_scenario(s: &Scenario, style: Style) -> Self {
        let v = s.vehicles();
        let mut union: Vec<(usize, usize)> = s.topology.union.links.iter().map(|l| (l.from, l.to)).collect();
        union.sort_unstable();
        union.dedup();
        LiveState {
            vehicles: v,
            offsets: s.offsets.iter().map(|d| [d[0], d[1], d[2]]).collect(),
            union,
            hull_length: s.hull.length,
            period: s.run.control_period,
            delay: s.channel,
            style,
            history: vec![VecDeque::new(); v],
            trails: vec![VecDeque::new(); v],
            trail_slot: vec![None; v],
            topology: None,
            refused: [0; 6],
        }
    }

    pub fn vehicles(&self) -> usize {
        self.vehicles
    }

    pub fn refuse(&mut self, why: Refused) {
        self.refused[why.index()] += 1;
    }

    /// Takes a checked pose. Older than the vehicle's latest (best effort reorders
    /// nothing, but a restarted vehicle starts again at 0): a step back clears its history.
    pub fn pose(&mut self, id: usize, p: VehiclePose) {
        let h = &mut self.history[id];
        if h.back().is_some_and(|last| p.step < last.step) {
            h.clear();
            self.trails[id].clear();
            self.trail_slot[id] = None;
        }
        if h.back().is_some_and(|last| p.step == last.step) {
            return;
        }
        h.push_back(p);
        if h.len() > HISTORY {
            h.pop_front();
        }
        // One trail point per spacing of simulation time (the first pose of each slot).
        let slot = (p.time / self.style.trail_spacing).floor() as i64;
        if self.trail_slot[id] != Some(slot) {
            self.trail_slot[id] = Some(slot);
            let trail = &mut self.trails[id];
            trail.push_back(p.position);
            if trail.len() > self.style.trail_points {
                trail.pop_front();
            }
        }
    }

    pub fn topology(&mut self, t: TopologyView) {
        self.topology = Some(t);
    }

    /// The latest step every vehicle seen so far has reported (so the formation error is
    /// that of one instant, as in-process); else each vehicle's latest pose.
    pub fn snapshot(&self) -> Option<Snapshot> {
        let seen: Vec<&VecDeque<VehiclePose>> = self.history.iter().filter(|h| !h.is_empty()).collect();
        if seen.is_empty() {
            return None;
        }
        let common = seen.iter().map(|h| h.back().expect("seen").step).min().expect("seen");
        let at: Vec<Option<VehiclePose>> =
            self.history.iter().map(|h| h.iter().rev().find(|p| p.step == common).copied()).collect();
        let all = self.history.iter().zip(&at).all(|(h, p)| h.is_empty() || p.is_some());
        let poses: Vec<Option<VehiclePose>> =
            if all { at } else { self.history.iter().map(|h| h.back().copied()).collect() };
        let step = poses.iter().flatten().map(|p| p.step).max().expect("seen");
        Some(Snapshot { step, time: step as f64 * self.period, poses, same_step: all })
    }

    /// Slot of vehicle `id` at the snapshot: p_0 + d_i (needs the leader's pose).
    pub fn slot(&self, snap: &Snapshot, id: usize) -> Option<[f64; 3]> {
        let p0 = snap.poses.first().copied().flatten()?.position;
        let d = self.offsets.get(id)?;
        Some([p0[0] + d[0], p0[1] + d[1], p0[2] + d[2]])
    }

    /// ‖p_i − (p_0 + d_i)‖ (`formation::metrics::formation_error`, position part).
    pub fn formation_error(&self, snap: &Snapshot, id: usize) -> Option<f64> {
        let s = self.slot(snap, id)?;
        let p = snap.poses.get(id).copied().flatten()?.position;
        Some(((p[0] - s[0]).powi(2) + (p[1] - s[1]).powi(2) + (p[2] - s[2]).powi(2)).sqrt())
    }

    /// Every link of the union graph, up when the topology in force has it. Before the
    /// first topology message every link is shown dropped (nothing is known to be up).
    pub fn links(&self) -> Vec<LinkView> {
        // Sets: a formation of many vehicles has many links, drawn 20 times a second.
        let in_force: std::collections::HashSet<&(usize, usize)> =
            self.topology.iter().flat_map(|t| t.links.iter()).collect();
        let union: std::collections::HashSet<&(usize, usize)> = self.union.iter().collect();
        let up = |l: &(usize, usize)| in_force.contains(l);
        let mut all: Vec<(usize, usize)> = self.union.clone();
        // A topology link outside the union (the channel's, e.g. a modem) is shown too.
        if let Some(t) = &self.topology {
            all.extend(t.links.iter().filter(|l| !union.contains(l)));
        }
        all.iter().map(|l| LinkView { sender: l.0, receiver: l.1, up: up(l) }).collect()
    }

    pub fn delay_at(&self, time: f64) -> f64 {
        self.delay.delay.at(time)
    }

    pub fn lag_at(&self, step: u64) -> f64 {
        self.delay.lag_steps(step) as f64 * self.period
    }

    pub fn metrics(&self, snap: &Snapshot) -> Metrics {
        let errors: Vec<f64> = (1..self.vehicles).map_while(|i| self.formation_error(snap, i)).collect();
        let delay = self.delay_at(snap.time);
        let links = self.links();
        Metrics {
            timestamp: fg::Time::from_seconds(snap.time),
            step: snap.step,
            time: snap.time,
            max_formation_error: errors.iter().copied().fold(0.0, f64::max),
            formation_error: errors,
            delay,
            lag: self.lag_at(snap.step),
            mode: self.topology.as_ref().map_or(0, |t| t.mode),
            links_up: links.iter().filter(|l| l.up).count() as u32,
            links: links
                .iter()
                .map(|l| LinkMetric {
                    sender: l.sender as u32,
                    receiver: l.receiver as u32,
                    state: if l.up { "up" } else { "dropped" }.into(),
                    up: l.up as u8,
                    delay: if l.up { delay } else { 0.0 },
                })
                .collect(),
        }
    }

    /// The 3-D scene of the snapshot. Entities (ids): `auvN` (hull-sized arrow at the
    /// pose, label with the formation error) and `trail/auvN` for every vehicle seen,
    /// `slot/auvN` for every follower once the leader is seen, and one `links` entity
    /// (a line per union link, coloured by state) once two vehicles are seen.
    pub fn scene(&self, snap: &Snapshot) -> fg::SceneUpdate {
        let mut entities = Vec::new();
        for (id, pose) in snap.poses.iter().enumerate() {
            let Some(p) = pose else { continue };
            entities.push(self.vehicle_entity(snap, id, p));
            entities.push(self.trail_entity(snap, id, p));
        }
        for id in 1..self.vehicles {
            let Some(s) = self.slot(snap, id) else { continue };
            let mut e = entity(snap, format!("slot/auv{id}"));
            let ghost = Color { a: 0.3, ..vehicle_colour(id) };
            let leader = snap.poses[0].expect("a slot needs the leader");
            let l = self.hull_length;
            e.cubes.push(fg::ShapePrimitive {
                pose: Pose {
                    position: Vector3 { x: s[0], y: s[1], z: s[2] },
                    orientation: orientation(leader.pitch, leader.yaw),
                },
                size: Vector3 { x: l, y: 0.3 * l, z: 0.3 * l },
                color: ghost,
            });
            entities.push(e);
        }
        if snap.poses.iter().flatten().count() >= 2 {
            entities.push(self.links_entity(snap));
        }
        fg::SceneUpdate { deletions: vec![], entities }
    }

    /// `auvN`: a hull-sized arrow at the pose, and a label with the formation error.
    fn vehicle_entity(&self, snap: &Snapshot, id: usize, p: &VehiclePose) -> SceneEntity {
        let l = self.hull_length;
        let colour = vehicle_colour(id);
        let position = Vector3 { x: p.position[0], y: p.position[1], z: p.position[2] };
        let mut e = entity(snap, format!("auv{id}"));
        // The arrow's tail is its pose: put it half a hull behind the centre so the
        // arrow spans the hull.
        let q = orientation(p.pitch, p.yaw);
        let (ct, st) = (p.pitch.cos(), p.pitch.sin());
        let forward = [ct * p.yaw.cos(), ct * p.yaw.sin(), -st];
        let tail = Vector3 {
            x: p.position[0] - forward[0] * l / 2.0,
            y: p.position[1] - forward[1] * l / 2.0,
            z: p.position[2] - forward[2] * l / 2.0,
        };
        e.arrows.push(fg::ArrowPrimitive {
            pose: Pose { position: tail, orientation: q },
            shaft_length: 0.7 * l,
            shaft_diameter: 0.15 * l,
            head_length: 0.3 * l,
            head_diameter: 0.3 * l,
            color: colour,
        });
        let error = if id == 0 { None } else { self.formation_error(snap, id) };
        let text = match error {
            Some(e) => format!("auv{id}  e = {e:.2} m"),
            None => format!("auv{id}"),
        };
        e.texts.push(fg::TextPrimitive {
            pose: Pose { position: Vector3 { z: position.z - l, ..position }, orientation: Quaternion::default() },
            billboard: true,
            font_size: 14.0,
            scale_invariant: true,
            color: Color { r: 1.0, g: 1.0, b: 1.0, a: 1.0 },
            text,
        });
        e.metadata.push(fg::KeyValuePair { key: "step".into(), value: p.step.to_string() });
        if let Some(err) = error {
            e.metadata.push(fg::KeyValuePair { key: "formation_error_m".into(), value: format!("{err}") });
        }
        e
    }

    /// `trail/auvN`: the vehicle's trail up to its pose.
    fn trail_entity(&self, snap: &Snapshot, id: usize, p: &VehiclePose) -> SceneEntity {
        let mut t = entity(snap, format!("trail/auv{id}"));
        let mut points: Vec<Vector3> = self.trails[id].iter().map(|q| Vector3 { x: q[0], y: q[1], z: q[2] }).collect();
        points.push(Vector3 { x: p.position[0], y: p.position[1], z: p.position[2] });
        let colour = vehicle_colour(id);
        t.lines.push(line(fg::LINE_STRIP, points, 0.2 * self.hull_length, Color { a: 0.6, ..colour }));
        t
    }

    /// `links`: a line per union link between vehicles seen, coloured by state.
    fn links_entity(&self, snap: &Snapshot) -> SceneEntity {
        let l = self.hull_length;
        let mut e = entity(snap, "links".into());
        let delay = self.delay_at(snap.time);
        let max = self.delay.delay.max().max(self.period);
        for link in self.links() {
            let (Some(a), Some(b)) = (snap.poses[link.sender], snap.poses[link.receiver]) else { continue };
            let colour = link_colour(link.up, delay / max);
            let pts = vec![
                Vector3 { x: a.position[0], y: a.position[1], z: a.position[2] },
                Vector3 { x: b.position[0], y: b.position[1], z: b.position[2] },
            ];
            e.lines.push(line(fg::LINE_LIST, pts, if link.up { 0.08 * l } else { 0.04 * l }, colour));
            e.metadata.push(fg::KeyValuePair {
                key: format!("{}->{}", link.sender, link.receiver),
                value: if link.up { format!("up, delay {delay:.3} s") } else { "dropped".into() },
            });
        }
        e
    }

    /// `world_ned → auvN/base_link_frd` for every vehicle seen, and `map` (ENU) →
    /// `world_ned` (x north → y, y east → x, z down → −z).
    pub fn transforms(&self, snap: &Snapshot) -> fg::FrameTransforms {
        let stamp = fg::Time::from_seconds(snap.time);
        let h = std::f64::consts::FRAC_1_SQRT_2;
        let mut transforms = vec![fg::FrameTransform {
            timestamp: stamp,
            parent_frame_id: ENU_FRAME.into(),
            child_frame_id: WORLD_FRAME.into(),
            translation: Vector3::default(),
            rotation: Quaternion { x: h, y: h, z: 0.0, w: 0.0 },
        }];
        for (id, p) in snap.poses.iter().enumerate() {
            let Some(p) = p else { continue };
            transforms.push(fg::FrameTransform {
                timestamp: stamp,
                parent_frame_id: WORLD_FRAME.into(),
                child_frame_id: crate::convert::body_frame(id),
                translation: Vector3 { x: p.position[0], y: p.position[1], z: p.position[2] },
                rotation: orientation(p.pitch, p.yaw),
            });
        }
        fg::FrameTransforms { transforms }
    }
}

/// An empty entity `id` of the snapshot's time in the world frame.
fn entity(snap: &Snapshot, id: String) -> SceneEntity {
    SceneEntity {
        timestamp: fg::Time::from_seconds(snap.time),
        frame_id: WORLD_FRAME.into(),
        id,
        lifetime: fg::Time::default(),
        frame_locked: false,
        metadata: vec![],
        arrows: vec![],
        cubes: vec![],
        spheres: vec![],
        cylinders: vec![],
        lines: vec![],
        triangles: vec![],
        texts: vec![],
        models: vec![],
    }
}

fn line(kind: u8, points: Vec<Vector3>, thickness: f64, color: Color) -> fg::LinePrimitive {
    fg::LinePrimitive {
        kind,
        pose: Pose::default(),
        thickness,
        scale_invariant: false,
        points,
        color,
        colors: vec![],
        indices: vec![],
    }
}

/// Vehicle colours: the leader red, the followers from a qualitative palette (the page
/// uses the same list, `PALETTE` in page.html).
pub const PALETTE: [[u8; 3]; 8] = [
    [228, 26, 28],
    [55, 126, 184],
    [77, 175, 74],
    [152, 78, 163],
    [255, 127, 0],
    [166, 86, 40],
    [247, 129, 191],
    [0, 190, 190],
];

pub fn vehicle_colour(id: usize) -> Color {
    let [r, g, b] = PALETTE[id % PALETTE.len()];
    Color { r: r as f64 / 255.0, g: g as f64 / 255.0, b: b as f64 / 255.0, a: 1.0 }
}

/// Up: green at no delay to amber at the largest delay; dropped: grey-red, thin.
pub fn link_colour(up: bool, delay_fraction: f64) -> Color {
    if !up {
        return Color { r: 0.7, g: 0.2, b: 0.2, a: 0.5 };
    }
    let f = delay_fraction.clamp(0.0, 1.0);
    Color { r: 0.1 + 0.9 * f, g: 0.8 - 0.2 * f, b: 0.1, a: 0.9 }
}

/// Decides when to compose and send a frame: at most `rate` frames per second of wall
/// time, whatever the simulation speed. Time is handed in (seconds on any monotonic
/// clock), so it is tested without one.
#[derive(Clone, Copy, Debug)]
pub struct Throttle {
    period: f64,
    next: Option<f64>,
}

impl Throttle {
    pub fn new(rate: f64) -> Self {
        Throttle { period: 1.0 / rate, next: None }
    }

    /// Whether a frame is due at `now`; if so, the next is due one period later (or now
    /// plus a period after a stall, so a stall is not followed by a burst).
    pub fn due(&mut self, now: f64) -> bool {
        match self.next {
            Some(t) if now < t => false,
            Some(t) => {
                self.next = Some(if now - t >= self.period { now + self.period } else { t + self.period });
                true
            }
            None => {
                self.next = Some(now + self.period);
                true
            }
        }
    }

    /// Seconds from `now` until the next frame is due (0 when due).
    pub fn wait(&self, now: f64) -> f64 {
        self.next.map_or(0.0, |t| (t - now).max(0.0))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::msg;

    fn scenario() -> Scenario {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/paper.toml");
        formation::files::load_scenario(&root).unwrap()
    }

    fn pose(step: u64, period: f64, x: f64, y: f64) -> VehiclePose {
        VehiclePose { step, time: step as f64 * period, position: [x, y, 10.0], pitch: 0.1, yaw: 0.5 }
    }

    /// R = Rz(ψ) Ry(θ) (roll 0), written out from the elementary rotations.
    fn rotation(theta: f64, psi: f64) -> [[f64; 3]; 3] {
        let rz = [[psi.cos(), -psi.sin(), 0.0], [psi.sin(), psi.cos(), 0.0], [0.0, 0.0, 1.0]];
        let ry = [[theta.cos(), 0.0, theta.sin()], [0.0, 1.0, 0.0], [-theta.sin(), 0.0, theta.cos()]];
        let mut r = [[0.0; 3]; 3];
        for i in 0..3 {
            for j in 0..3 {
                r[i][j] = (0..3).map(|k| rz[i][k] * ry[k][j]).sum();
            }
        }
        r
    }

    /// The matrix of a unit quaternion (the standard formula).
    fn matrix(q: &Quaternion) -> [[f64; 3]; 3] {
        let (x, y, z, w) = (q.x, q.y, q.z, q.w);
        [
            [1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - w * z), 2.0 * (x * z + w * y)],
            [2.0 * (x * y + w * z), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - w * x)],
            [2.0 * (x * z - w * y), 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y)],
        ]
    }

    #[test]
    fn orientation_is_the_zyx_rotation() {
        for &(theta, psi) in &[(0.0, 0.0), (0.3, -2.0), (-1.2, 3.0), (0.7, 1.0), (0.0, std::f64::consts::PI)] {
            let q = orientation(theta, psi);
            let (a, b) = (matrix(&q), rotation(theta, psi));
            for i in 0..3 {
                for j in 0..3 {
                    assert!((a[i][j] - b[i][j]).abs() < 1e-12, "θ {theta} ψ {psi} R[{i}][{j}]");
                }
            }
            // The body x axis (forward) in NED has down-component −sin θ: nose up (θ > 0)
            // points towards decreasing depth.
            assert!((a[2][0] + theta.sin()).abs() < 1e-12);
        }
    }

    #[test]
    fn enu_parent_maps_ned_axes() {
        let s = scenario();
        let mut st = LiveState::for_scenario(&s, Style::default());
        st.pose(0, pose(0, s.run.control_period, 0.0, 0.0));
        let snap = st.snapshot().unwrap();
        let tf = st.transforms(&snap);
        let r = matrix(&tf.transforms[0].rotation);
        // NED x (north) → ENU y; NED y (east) → ENU x; NED z (down) → ENU −z.
        assert_eq!(tf.transforms[0].child_frame_id, "world_ned");
        let col = |j: usize| [r[0][j], r[1][j], r[2][j]];
        for (got, want) in [(col(0), [0.0, 1.0, 0.0]), (col(1), [1.0, 0.0, 0.0]), (col(2), [0.0, 0.0, -1.0])] {
            for k in 0..3 {
                assert!((got[k] - want[k]).abs() < 1e-12);
            }
        }
        assert_eq!(tf.transforms[1].child_frame_id, "auv0/base_link_frd");
    }

    fn odometry(id: usize, t: f64, x: f64) -> msg::Odometry {
        let z = formation::Vector5::zeros();
        let r = formation::sim::StepRecord {
            step: 0,
            time: t,
            eta: formation::Vector5::new(x, 2.0, 3.0, 0.2, -1.0),
            eta_dot: z,
            eta_ddot: z,
            nu: z,
            u_cmd: z,
            actuators: z,
            saturated: 0,
            authority: 0,
            heard: 0,
        };
        crate::convert::odometry(id, &r)
    }

    #[test]
    fn odometry_is_checked() {
        let s = scenario();
        let b = formation::validation::PhysicalBounds::for_scenario(&s);
        let v = s.vehicles();
        let t = s.run.control_period * 40.0;
        let p = pose_from_odometry(1, &odometry(1, t, 5.0), v, &b, s.run.control_period).unwrap();
        assert_eq!(p.step, 40);
        assert_eq!(p.position, [5.0, 2.0, 3.0]);
        assert!((p.pitch - 0.2).abs() < 1e-12 && (p.yaw + 1.0).abs() < 1e-12);
        let check = |m: &msg::Odometry, id| pose_from_odometry(id, m, v, &b, s.run.control_period);
        assert_eq!(check(&odometry(1, t, f64::NAN), 1), Err(Refused::NotFinite));
        assert_eq!(check(&odometry(1, t, 1e300), 1), Err(Refused::OutOfBounds));
        assert_eq!(check(&odometry(1, t, 1.0), 2), Err(Refused::WrongFrame));
        assert_eq!(check(&odometry(v, t, 1.0), v), Err(Refused::UnknownVehicle));
        assert_eq!(check(&odometry(1, t + 0.3 * s.run.control_period, 1.0), 1), Err(Refused::OffGrid));
        let mut m = odometry(1, t, 1.0);
        m.pose.pose.orientation.w *= 2.0;
        assert_eq!(check(&m, 1), Err(Refused::NotUnitQuaternion));
        // A roll: a unit quaternion the 5-DOF model cannot produce.
        let mut m = odometry(1, t, 1.0);
        m.pose.pose.orientation = msg::Quaternion { x: 0.6, y: 0.0, z: 0.0, w: 0.8 };
        assert_eq!(check(&m, 1), Err(Refused::NotUnitQuaternion));
    }

    #[test]
    fn scene_has_one_entity_set_per_vehicle_and_the_slots() {
        let s = scenario();
        let t = s.run.control_period;
        let mut st = LiveState::for_scenario(&s, Style::default());
        assert!(st.snapshot().is_none());
        for id in 0..s.vehicles() {
            st.pose(id, pose(7, t, 10.0 * id as f64, 1.0));
        }
        let snap = st.snapshot().unwrap();
        assert!(snap.same_step);
        let scene = st.scene(&snap);
        let v = s.vehicles();
        // auvN + trail/auvN each, slot/auvN per follower, one links entity.
        assert_eq!(scene.entities.len(), 2 * v + (v - 1) + 1);
        let auv2 = scene.entities.iter().find(|e| e.id == "auv2").unwrap();
        let arrow = &auv2.arrows[0];
        // The arrow spans the hull: tail + half a hull forward = the odometry position.
        let q = matrix(&arrow.pose.orientation);
        let l = s.hull.length;
        let mid = [
            arrow.pose.position.x + q[0][0] * l / 2.0,
            arrow.pose.position.y + q[1][0] * l / 2.0,
            arrow.pose.position.z + q[2][0] * l / 2.0,
        ];
        for (a, b) in mid.iter().zip([20.0, 1.0, 10.0]) {
            assert!((a - b).abs() < 1e-9);
        }
        assert!((arrow.shaft_length + arrow.head_length - l).abs() < 1e-12);
        // Slot = p_0 + d_i, and the label's error is the distance to it.
        let slot = scene.entities.iter().find(|e| e.id == "slot/auv2").unwrap();
        let c = slot.cubes[0].pose.position;
        let d = s.offsets[2];
        assert_eq!([c.x, c.y, c.z], [d[0], 1.0 + d[1], 10.0 + d[2]]);
        let e = ((20.0 - c.x).powi(2) + (1.0 - c.y).powi(2) + (10.0 - c.z).powi(2)).sqrt();
        let reference = formation::metrics::formation_error(
            &formation::Vector5::new(0.0, 1.0, 10.0, 0.1, 0.5),
            &formation::Vector5::new(20.0, 1.0, 10.0, 0.1, 0.5),
            &s.offsets[2],
        );
        assert!((e - reference).abs() < 1e-12);
        assert_eq!(auv2.texts[0].text, format!("auv2  e = {reference:.2} m"));
        let m = st.metrics(&snap);
        assert_eq!(m.formation_error.len(), v - 1);
        assert!((m.formation_error[1] - reference).abs() < 1e-12);
        // The whole scene is JSON without NaN (serde_json writes NaN as null).
        assert!(!serde_json::to_string(&scene).unwrap().contains("null"));
    }

    #[test]
    fn snapshot_takes_the_latest_common_step() {
        let s = scenario();
        let t = s.run.control_period;
        let mut st = LiveState::for_scenario(&s, Style::default());
        for step in 0..10 {
            st.pose(0, pose(step, t, step as f64, 0.0));
        }
        for step in 0..7 {
            st.pose(1, pose(step, t, 100.0 + step as f64, 0.0));
        }
        let snap = st.snapshot().unwrap();
        assert!(snap.same_step);
        assert_eq!(snap.step, 6);
        assert_eq!(snap.poses[0].unwrap().position[0], 6.0);
        assert_eq!(snap.poses[1].unwrap().position[0], 106.0);
        // Only the leader and follower 1 are seen: their entities, slots of every follower.
        let scene = st.scene(&snap);
        assert_eq!(scene.entities.iter().filter(|e| e.id.starts_with("auv")).count(), 2);
        assert_eq!(scene.entities.iter().filter(|e| e.id.starts_with("slot/")).count(), s.vehicles() - 1);
        // Metrics list the followers with poses only: no NaN.
        assert_eq!(st.metrics(&snap).formation_error.len(), 1);
    }

    #[test]
    fn links_follow_the_topology_in_force() {
        let s = scenario();
        let t = s.run.control_period;
        let mut st = LiveState::for_scenario(&s, Style::default());
        for id in 0..s.vehicles() {
            st.pose(id, pose(3, t, id as f64 * 5.0, 0.0));
        }
        assert!(st.links().iter().all(|l| !l.up), "nothing is up before the first topology");
        let first = s.topology.modes[0].links.iter().map(|l| (l.from, l.to)).collect::<Vec<_>>();
        st.topology(TopologyView { step: 0, mode: 1, links: first.clone() });
        let links = st.links();
        assert_eq!(links.len(), {
            let mut u: Vec<_> = s.topology.union.links.iter().map(|l| (l.from, l.to)).collect();
            u.sort_unstable();
            u.dedup();
            u.len()
        });
        for l in &links {
            assert_eq!(l.up, first.contains(&(l.sender, l.receiver)));
        }
        let snap = st.snapshot().unwrap();
        let m = st.metrics(&snap);
        assert_eq!(m.links_up as usize, first.len());
        assert_eq!(m.mode, 1);
        assert_eq!(m.delay, s.channel.delay.at(snap.time));
        let scene = st.scene(&snap);
        let e = scene.entities.iter().find(|e| e.id == "links").unwrap();
        assert_eq!(e.lines.len(), links.len());
        // Up links are drawn green-to-amber, dropped ones red.
        for (line, l) in e.lines.iter().zip(&links) {
            assert_eq!(line.color == link_colour(false, 0.0), !l.up);
        }
    }

    #[test]
    fn trails_sample_simulation_time_and_are_bounded() {
        let s = scenario();
        let t = s.run.control_period;
        let style = Style { trail_spacing: 1.0, trail_points: 5 };
        let mut st = LiveState::for_scenario(&s, style);
        let per_second = (1.0 / t).round() as u64;
        for step in 0..=(3 * per_second) {
            st.pose(0, pose(step, t, step as f64, 0.0));
        }
        // One point at t = 0 and one per second boundary crossed (1, 2, 3 s).
        assert_eq!(st.trails[0].len(), 4);
        for step in (3 * per_second + 1)..=(20 * per_second) {
            st.pose(0, pose(step, t, step as f64, 0.0));
        }
        assert_eq!(st.trails[0].len(), 5);
        // A restart (step back) clears the vehicle's history and trail.
        st.pose(0, pose(0, t, 0.0, 0.0));
        assert_eq!(st.trails[0].len(), 1);
        assert_eq!(st.snapshot().unwrap().step, 0);
    }

    #[test]
    fn throttle_holds_the_display_rate() {
        let mut th = Throttle::new(20.0);
        // Polled every millisecond for 2 s: 40 frames, whatever the poll rate.
        let frames = (0..2000).filter(|k| th.due(*k as f64 * 1e-3)).count();
        assert!((40..=41).contains(&frames), "{frames}");
        // After a 1-s stall one frame, not a burst of 20.
        let burst = (0..10).filter(|k| th.due(3.0 + *k as f64 * 1e-3)).count();
        assert_eq!(burst, 1);
        assert!(th.wait(3.0) > 0.04 && th.wait(3.0) <= 0.05);
    }
}
