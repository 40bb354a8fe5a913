//! Scenario files (TOML): everything a run needs, validated once into [`Scenario`].
//!
//! Parsing is strict: unknown keys, missing keys, NaN or out-of-range values, unknown
//! vehicles and topologies without a spanning tree are each a one-line
//! [`ScenarioError`] naming the key and the fix.

use crate::channel::{ChannelTiming, DelayModel};
use crate::control::{ControlLaw, Gains, TrackerGains};
use crate::generate::{Graph, ModeSplit, Shape};
use crate::model::{HullSpec, VehicleParams};
use crate::path::Helix;
use crate::topology::{Link, Topology, TopologySet};
use crate::Vector5;
use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum ScenarioError {
    #[error("{file}: line {line}: {message}")]
    Syntax { file: String, line: usize, message: String },
    #[error("{file}: `{key}` {problem}")]
    Invalid { file: String, key: String, problem: String },
    /// The topology error is part of this message, not its `source`: a source would be
    /// printed a second time by error reporters that walk the chain (`anyhow`'s `{:#}`).
    #[error("{file}: {problem}")]
    Topology { file: String, problem: crate::topology::TopologyError },
    #[error("{file}: [derived] does not match [hull] (`{key}`: file {in_file}, derived {derived}); regenerate it with `formation-sim vehicle --write {file}`")]
    StaleVehicle { file: String, key: String, in_file: f64, derived: f64 },
    #[error("cannot read {path}: {reason}")]
    Io { path: String, reason: String },
}

/// Vehicle file: the hull inputs and the coefficients derived from them.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VehicleFile {
    pub hull: HullSpec,
    pub derived: VehicleParams,
}

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawScenario {
    name: String,
    #[allow(dead_code)] // read by `files::load_scenario` before the full parse
    vehicle: String,
    run: RawRun,
    gains: Gains,
    leader: RawLeader,
    /// Followers one by one, or
    #[serde(default, skip_serializing_if = "Option::is_none")]
    followers: Option<Vec<RawFollower>>,
    /// a count and a shape (exactly one of the two).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    formation: Option<RawFormation>,
    channel: RawChannel,
    topology: RawTopology,
    initial: InitialRanges,
    metrics: MetricSettings,
}

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawRun {
    duration: f64,
    control_period: f64,
    integration_step: f64,
    seed: u64,
    controllers: Vec<ControlLaw>,
    record_every: u64,
}

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawLeader {
    kp: f64,
    kd: f64,
    path: Helix,
}

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawFollower {
    id: usize,
    /// Desired (north, east, down) displacement from the leader (m); a list, not an
    /// array, so that a wrong length is an error rather than silently cut.
    offset: Vec<f64>,
}

/// `[formation]`: N followers at the slots of a shape (docs/model.md, "Generated
/// topologies and shapes").
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawFormation {
    shape: Shape,
    /// Distance between neighbouring slots (m).
    spacing: f64,
    /// N; signed so that a negative count reaches the one-line check.
    followers: i64,
}

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawChannel {
    /// `paper` (τ(t) and the Markov chain of `[topology]`) or `modem` (`[channel.modem]`).
    #[serde(default)]
    model: ChannelModel,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    delay: Option<DelayModel>,
    /// Acceleration playout K in control steps (docs/certification.md §5.1); absent:
    /// eq. (27) as printed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    acceleration_playout_steps: Option<u64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    modem: Option<RawModem>,
}

/// Which channel a scenario runs.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ChannelModel {
    #[default]
    Paper,
    Modem,
}

/// `[channel.modem]` (docs/model.md, "The modem channel": every key with its unit).
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawModem {
    #[serde(default = "default_sound_speed")]
    sound_speed: f64,
    max_range: f64,
    bit_rate: f64,
    /// Signed so that a negative count reaches the one-line check.
    frame_bytes: i64,
    #[serde(default)]
    preamble: f64,
    #[serde(default)]
    separation_margin: f64,
    mac: crate::modem::Mac,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    loss: Option<RawLoss>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    snr: Option<crate::modem::SnrModel>,
}

/// `[channel.modem.loss]`: a Gilbert–Elliott chain, with the bad state's exit given as
/// `bad_to_good` (q, per frame) or as `mean_burst` (frames spent in the bad state on
/// average, 1/q): exactly one of the two.
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawLoss {
    good_to_bad: f64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    bad_to_good: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    mean_burst: Option<f64>,
    #[serde(default)]
    loss_good: f64,
    #[serde(default = "one")]
    loss_bad: f64,
}

fn one() -> f64 {
    1.0
}

fn default_sound_speed() -> f64 {
    1500.0
}

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawTopology {
    /// Each mode a list of links [from, to] or [from, to, weight], or a split of `graph`.
    modes: RawModes,
    /// A generated graph (then `modes` says how to split it).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    graph: Option<RawGraph>,
    /// Uniform transition rate between any two modes (1/s), or
    rate: Option<f64>,
    /// the full transition-rate matrix Λ.
    rates: Option<Vec<Vec<f64>>>,
    /// Required by the paper's channel; the modem channel has no Markov chain.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    switching_ends: Option<f64>,
}

/// `topology.modes`: the modes' links listed (an array) or a split of `topology.graph`
/// (a table).
#[derive(Debug, Serialize)]
#[serde(untagged)]
enum RawModes {
    Listed(Vec<Vec<Vec<f64>>>),
    Generated(RawModeSplit),
}

impl<'de> Deserialize<'de> for RawModes {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        use serde::de::value::{MapAccessDeserializer, SeqAccessDeserializer};
        struct ListOrTable;
        impl<'de> serde::de::Visitor<'de> for ListOrTable {
            type Value = RawModes;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("a list of modes, each a list of [from, to] links, or a table such as { kind = \"round-robin\", count = 4 }")
            }
            fn visit_seq<A: serde::de::SeqAccess<'de>>(self, seq: A) -> Result<RawModes, A::Error> {
                Deserialize::deserialize(SeqAccessDeserializer::new(seq)).map(RawModes::Listed)
            }
            fn visit_map<A: serde::de::MapAccess<'de>>(self, map: A) -> Result<RawModes, A::Error> {
                Deserialize::deserialize(MapAccessDeserializer::new(map)).map(RawModes::Generated)
            }
        }
        d.deserialize_any(ListOrTable)
    }
}

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawModeSplit {
    kind: ModeSplitKind,
    /// K of a round-robin split.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    count: Option<i64>,
}

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
enum ModeSplitKind {
    RoundRobin,
    OnePerLink,
    AllInOne,
}

/// `topology.graph`; the keys a kind does not use must be absent (checked).
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawGraph {
    kind: GraphKind,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    branching: Option<i64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    seed: Option<i64>,
}

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
enum GraphKind {
    Chain,
    Tree,
    BidirectionalPath,
    Ring,
    RandomTree,
}

/// Ranges of the followers' random initial states (uniform).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InitialRanges {
    pub north: [f64; 2],
    pub east: [f64; 2],
    /// Depth, positive down (the paper's z ∈ [−10, 0] is depth ∈ [0, 10]).
    pub depth: [f64; 2],
    pub surge: [f64; 2],
    pub heading_deg: [f64; 2],
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MetricSettings {
    /// Formation error below which a follower counts as converged (m).
    pub convergence_threshold: f64,
    /// Coarser band for the "gathered" time (m): when the formation has formed, as the
    /// paper's "converges in about 200 s" reads.
    pub gathering_threshold: f64,
    /// Length of the window at the end of the run for the steady-state error (s).
    pub steady_state_window: f64,
}

#[derive(Clone, Debug, PartialEq)]
pub struct RunSettings {
    pub duration: f64,
    pub control_period: f64,
    pub integration_step: f64,
    pub seed: u64,
    pub controllers: Vec<ControlLaw>,
    pub record_every: u64,
}

impl RunSettings {
    pub fn steps(&self) -> u64 {
        (self.duration / self.control_period).round() as u64
    }
    pub fn substeps(&self) -> u32 {
        (self.control_period / self.integration_step).round() as u32
    }
}

#[derive(Clone, Debug, PartialEq)]
pub struct LeaderSettings {
    pub tracker: TrackerGains,
    pub path: Helix,
}

/// A validated scenario.
#[derive(Clone, Debug, PartialEq)]
pub struct Scenario {
    pub name: String,
    pub hull: HullSpec,
    pub vehicle: VehicleParams,
    pub run: RunSettings,
    pub gains: Gains,
    pub leader: LeaderSettings,
    /// Desired pose offset from the leader, by vehicle id (index 0, the leader, is zero).
    pub offsets: Vec<Vector5>,
    pub channel: ChannelTiming,
    /// The modem channel's settings (`[channel] model = "modem"`), else `None`: the
    /// paper's channel. With modems the delay is the epoch sawtooth and the links up
    /// come from the MAC and the losses (`crate::modem`), over the union graph.
    pub modem: Option<crate::modem::ModemSpec>,
    pub topology: TopologySet,
    /// Transition-rate matrix Λ of the switching.
    pub rates: DMatrix<f64>,
    pub switching_ends: f64,
    pub initial: InitialRanges,
    pub metrics: MetricSettings,
}

impl Scenario {
    /// Number of followers N (vehicles are 0..=N).
    pub fn followers(&self) -> usize {
        self.offsets.len() - 1
    }
    pub fn vehicles(&self) -> usize {
        self.offsets.len()
    }
}

/// Bounds on the scenario values that size a run's memory or time. Each bound is stated,
/// with its reason, in docs/model.md ("Scenario limits"); the parser names the key that
/// breaks one. Every program (the in-process run, the nodes, the certificate) reads its
/// scenario through [`parse_scenario`], so none of them meets an unbounded value.
pub mod limits {
    /// Control steps of a run (`run.duration / run.control_period`).
    pub const MAX_STEPS: u64 = 100_000_000;
    /// RK4 substeps per control step (`run.control_period / run.integration_step`).
    pub const MAX_SUBSTEPS: u64 = 1_000;
    /// Followers N.
    pub const MAX_FOLLOWERS: usize = 1_024;
    /// Packets held in all histories of a run together: each history keeps the largest
    /// lag ⌈τ_max / T⌉ or the acceleration playout K, + 2 (136 B a packet).
    pub const MAX_HISTORY_PACKETS: u64 = 2_000_000;
    /// Rows the run keeps in memory and writes as CSV (recorded steps × vehicles).
    pub const MAX_RECORDED_ROWS: u64 = 4_000_000;
    /// Work of one run of one controller in [`super::run_work`] units (one unit ≈ one RK4
    /// substep of one vehicle).
    pub const MAX_WORK: u64 = 10_000_000_000;
    /// Links a receiver scans per step that cost as much as one RK4 substep.
    pub const LINK_SCANS_PER_UNIT: u64 = 128;
    /// Topology modes (Λ is modes × modes).
    pub const MAX_MODES: usize = 1_024;
    /// Links of all modes together (the union is built by comparing them pairwise).
    pub const MAX_LINKS: usize = 16_384;
    /// Links into one receiver in one mode: the per-step `heard` count is one byte.
    pub const MAX_IN_DEGREE: usize = 255;
    /// Expected Markov switches before `topology.switching_ends` (the largest exit rate
    /// times the switching time): the schedule keeps each one.
    pub const MAX_EXPECTED_SWITCHES: f64 = 10_000_000.0;
}

/// Work of one run of a scenario for one controller, in units of about one RK4 substep
/// of one vehicle: per control step, every vehicle computes its control (one unit),
/// integrates `substeps` substeps and scans the links of the mode in force for those
/// into it ([`limits::LINK_SCANS_PER_UNIT`] a unit). Saturates instead of overflowing.
pub fn run_work(steps: u64, vehicles: u64, substeps: u64, links: u64) -> u64 {
    let per_vehicle_step = 1u64.saturating_add(substeps).saturating_add(links.div_ceil(limits::LINK_SCANS_PER_UNIT));
    steps.saturating_mul(vehicles).saturating_mul(per_vehicle_step)
}

/// Links of the largest graph of a topology set (a mode or the union).
fn largest_mode_links(topology: &TopologySet) -> usize {
    topology.modes.iter().chain([&topology.union]).map(|m| m.links.len()).max().unwrap_or(0)
}

impl Scenario {
    /// [`run_work`] of this scenario, for one controller.
    pub fn work(&self) -> u64 {
        let links = largest_mode_links(&self.topology) as u64;
        run_work(self.run.steps(), self.vehicles() as u64, self.run.substeps() as u64, links)
    }
}

/// Checks that every array of the file has the length of the value it was read into:
/// serde reads a fixed-length array `[f64; N]` from the first N elements and silently
/// drops the rest.
fn exact_lengths(file: &str, key: &str, in_file: &toml::Value, read: &toml::Value) -> Result<(), ScenarioError> {
    match (in_file, read) {
        (toml::Value::Table(a), toml::Value::Table(b)) => {
            for (k, va) in a {
                if let Some(vb) = b.get(k) {
                    let key = if key.is_empty() { k.clone() } else { format!("{key}.{k}") };
                    exact_lengths(file, &key, va, vb)?;
                }
            }
            Ok(())
        }
        (toml::Value::Array(a), toml::Value::Array(b)) => {
            if a.len() != b.len() {
                return Err(invalid(file, key, format!("has {} values; give exactly {}", a.len(), b.len())));
            }
            a.iter()
                .zip(b)
                .enumerate()
                .try_for_each(|(i, (va, vb))| exact_lengths(file, &format!("{key}[{i}]"), va, vb))
        }
        _ => Ok(()),
    }
}

/// [`exact_lengths`] of a whole file against what was deserialized from it.
fn check_lengths<T: Serialize>(file: &str, text: &str, read: &T) -> Result<(), ScenarioError> {
    let in_file: toml::Value = toml::from_str(text).map_err(|e| syntax(file, text, e))?;
    match toml::Value::try_from(read) {
        Ok(read) => exact_lengths(file, "", &in_file, &read),
        // Only values TOML cannot hold fail to serialize; they came from TOML.
        Err(_) => Ok(()),
    }
}

pub(crate) fn syntax(file: &str, text: &str, e: toml::de::Error) -> ScenarioError {
    let line = e.span().map(|s| text[..s.start.min(text.len())].matches('\n').count() + 1).unwrap_or(0);
    ScenarioError::Syntax { file: file.into(), line, message: e.message().trim().replace('\n', " ") }
}

/// Parses and checks a vehicle file.
pub fn parse_vehicle(file: &str, text: &str) -> Result<VehicleFile, ScenarioError> {
    let vf: VehicleFile = toml::from_str(text).map_err(|e| syntax(file, text, e))?;
    check_lengths(file, text, &vf)?;
    let h = &vf.hull;
    let checks: [(&str, f64, bool); 17] = [
        ("hull.mass", h.mass, h.mass > 0.0),
        ("hull.length", h.length, h.length > 0.0),
        ("hull.water_density", h.water_density, h.water_density > 0.0),
        ("hull.gravity", h.gravity, h.gravity > 0.0),
        ("hull.buoyancy_ratio", h.buoyancy_ratio, h.buoyancy_ratio > 0.0),
        ("hull.metacentric_height", h.metacentric_height, h.metacentric_height >= 0.0),
        ("hull.top_speed", h.top_speed, h.top_speed > 0.0),
        ("hull.surge_linear_drag_share", h.surge_linear_drag_share, (0.0..=1.0).contains(&h.surge_linear_drag_share)),
        ("hull.crossflow_drag_coefficient", h.crossflow_drag_coefficient, h.crossflow_drag_coefficient >= 0.0),
        ("hull.sway_heave_time_constant", h.sway_heave_time_constant, h.sway_heave_time_constant > 0.0),
        ("hull.pitch_damping_ratio", h.pitch_damping_ratio, h.pitch_damping_ratio >= 0.0),
        ("hull.yaw_time_constant", h.yaw_time_constant, h.yaw_time_constant > 0.0),
        ("hull.fin_area", h.fin_area, h.fin_area > 0.0),
        ("hull.fin_aspect_ratio", h.fin_aspect_ratio, h.fin_aspect_ratio > 0.0),
        ("hull.fin_arm", h.fin_arm, h.fin_arm > 0.0),
        ("hull.max_thrust", h.max_thrust, h.max_thrust > 0.0),
        ("hull.max_fin_angle_deg", h.max_fin_angle_deg, h.max_fin_angle_deg > 0.0 && h.max_fin_angle_deg < 90.0),
    ];
    for (key, value, ok) in checks {
        if !value.is_finite() || !ok {
            return Err(invalid(
                file,
                key,
                format!("is {value}; it must be a finite, physically meaningful value (see docs/vehicle.md)"),
            ));
        }
    }
    if !(h.min_fin_speed.is_finite() && h.min_fin_speed > 0.0) {
        return Err(invalid(file, "hull.min_fin_speed", format!("is {}; it must be > 0 (m/s)", h.min_fin_speed)));
    }
    if 4.0 / 3.0 * std::f64::consts::PI * (h.length / 2.0).powi(3) * h.water_density <= h.mass * h.buoyancy_ratio {
        return Err(invalid(
            file,
            "hull.length",
            "is too short for the mass: the equivalent spheroid would be wider than long".into(),
        ));
    }
    compare_derived(file, &vf.derived, &h.derive())?;
    Ok(vf)
}

fn compare_derived(file: &str, in_file: &VehicleParams, derived: &VehicleParams) -> Result<(), ScenarioError> {
    let a = toml::Value::try_from(in_file).expect("params serialize");
    let b = toml::Value::try_from(derived).expect("params serialize");
    fn walk(key: &str, a: &toml::Value, b: &toml::Value, out: &mut Option<(String, f64, f64)>) {
        match (a, b) {
            (toml::Value::Table(ta), toml::Value::Table(tb)) => {
                for (k, vb) in tb {
                    if let Some(va) = ta.get(k) {
                        walk(&format!("{key}{k}"), va, vb, out);
                    }
                }
            }
            (toml::Value::Array(xa), toml::Value::Array(xb)) => {
                for (i, (va, vb)) in xa.iter().zip(xb).enumerate() {
                    walk(&format!("{key}[{i}]"), va, vb, out);
                }
            }
            _ => {
                let (x, y) = (a.as_float().unwrap_or(f64::NAN), b.as_float().unwrap_or(f64::NAN));
                let ok = (x - y).abs() <= 1e-9 * y.abs().max(1.0) || (x.is_infinite() && x == y);
                if !ok && out.is_none() {
                    *out = Some((key.to_string(), x, y));
                }
            }
        }
    }
    let mut mismatch = None;
    walk("derived.", &a, &b, &mut mismatch);
    match mismatch {
        Some((key, in_file, derived)) => Err(ScenarioError::StaleVehicle { file: file.into(), key, in_file, derived }),
        None => Ok(()),
    }
}

fn invalid(file: &str, key: &str, problem: String) -> ScenarioError {
    ScenarioError::Invalid { file: file.into(), key: key.into(), problem }
}

/// `topology.graph` checked: each kind with exactly the keys it uses.
fn generated_graph(file: &str, g: &RawGraph) -> Result<Graph, ScenarioError> {
    let kind = match g.kind {
        GraphKind::Chain => "chain",
        GraphKind::Tree => "tree",
        GraphKind::BidirectionalPath => "bidirectional-path",
        GraphKind::Ring => "ring",
        GraphKind::RandomTree => "random-tree",
    };
    let unused =
        |key: &str, only: &str| invalid(file, key, format!("is only for kind = \"{only}\", not \"{kind}\"; remove it"));
    if g.kind != GraphKind::Tree && g.branching.is_some() {
        return Err(unused("topology.graph.branching", "tree"));
    }
    if g.kind != GraphKind::RandomTree && g.seed.is_some() {
        return Err(unused("topology.graph.seed", "random-tree"));
    }
    Ok(match g.kind {
        GraphKind::Chain => Graph::Chain,
        GraphKind::BidirectionalPath => Graph::BidirectionalPath,
        GraphKind::Ring => Graph::Ring,
        GraphKind::Tree => match g.branching {
            Some(b) if b >= 1 => Graph::Tree { branching: usize::try_from(b).unwrap_or(usize::MAX) },
            Some(b) => {
                return Err(invalid(
                    file,
                    "topology.graph.branching",
                    format!("is {b}; give the children per vehicle, a whole number ≥ 1"),
                ))
            }
            None => {
                return Err(invalid(
                    file,
                    "topology.graph.branching",
                    "is missing; kind = \"tree\" needs branching = b ≥ 1 (children per vehicle)".into(),
                ))
            }
        },
        GraphKind::RandomTree => match g.seed {
            Some(seed) if seed >= 0 => Graph::RandomTree { seed: seed as u64 },
            Some(seed) => {
                return Err(invalid(
                    file,
                    "topology.graph.seed",
                    format!("is {seed}; give a whole number 0..={} (the tree's own seed, not run.seed)", i64::MAX),
                ))
            }
            None => {
                return Err(invalid(
                    file,
                    "topology.graph.seed",
                    "is missing; kind = \"random-tree\" needs seed = s (0 or more)".into(),
                ))
            }
        },
    })
}

/// `topology.modes = { kind = … }` checked against the `links` the graph has.
fn mode_split(file: &str, m: &RawModeSplit, links: usize) -> Result<ModeSplit, ScenarioError> {
    match (m.kind, m.count) {
        (ModeSplitKind::RoundRobin, Some(k)) if k >= 1 && k as u64 <= links as u64 => {
            Ok(ModeSplit::RoundRobin { count: k as usize })
        }
        (ModeSplitKind::RoundRobin, Some(k)) => Err(invalid(
            file,
            "topology.modes.count",
            format!("is {k}, but the graph has {links} links; give 1..={links} so that every mode holds a link"),
        )),
        (ModeSplitKind::RoundRobin, None) => Err(invalid(
            file,
            "topology.modes.count",
            "is missing; kind = \"round-robin\" needs count = K, the number of modes".into(),
        )),
        (_, Some(_)) => Err(invalid(
            file,
            "topology.modes.count",
            "is only for kind = \"round-robin\"; remove it (\"one-per-link\" and \"all-in-one\" fix the count)".into(),
        )),
        (ModeSplitKind::OnePerLink, None) => Ok(ModeSplit::OnePerLink),
        (ModeSplitKind::AllInOne, None) => Ok(ModeSplit::AllInOne),
    }
}

/// `v` if it is finite and > 0, else the one-line error naming `key`.
fn positive(file: &str, key: &str, v: f64) -> Result<f64, ScenarioError> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(invalid(file, key, format!("is {v}; it must be finite and > 0")))
    }
}

/// `v` if it is finite and ≥ 0, else the one-line error naming `key`.
fn non_negative(file: &str, key: &str, v: f64) -> Result<f64, ScenarioError> {
    if v.is_finite() && v >= 0.0 {
        Ok(v)
    } else {
        Err(invalid(file, key, format!("is {v}; it must be finite and ≥ 0")))
    }
}

/// Most bytes a modem frame may have (a frame's duration is bounded by it).
const MAX_FRAME_BYTES: i64 = 65_536;

/// `[channel.modem]` → a validated [`crate::modem::ModemSpec`] for vehicles 0..=n and
/// control period `period`.
fn modem_spec(file: &str, m: &RawModem, n: usize, period: f64) -> Result<crate::modem::ModemSpec, ScenarioError> {
    use crate::modem::Mac;
    let bad = |key: &str, problem: String| invalid(file, key, problem);
    let positive = |key: &str, v: f64| positive(file, key, v);
    let non_negative = |key: &str, v: f64| non_negative(file, key, v);
    let probability = |key: &str, v: f64| {
        if (0.0..=1.0).contains(&v) {
            Ok(v)
        } else {
            Err(bad(key, format!("is {v}; a probability must lie in [0, 1]")))
        }
    };
    positive("channel.modem.sound_speed", m.sound_speed)?;
    positive("channel.modem.max_range", m.max_range)?;
    positive("channel.modem.bit_rate", m.bit_rate)?;
    non_negative("channel.modem.preamble", m.preamble)?;
    non_negative("channel.modem.separation_margin", m.separation_margin)?;
    if !(1..=MAX_FRAME_BYTES).contains(&m.frame_bytes) {
        return Err(bad(
            "channel.modem.frame_bytes",
            format!("is {}; give the bytes of one frame, 1 to {MAX_FRAME_BYTES}", m.frame_bytes),
        ));
    }
    let loss = match &m.loss {
        None => None,
        Some(l) => {
            let bad_to_good = match (l.bad_to_good, l.mean_burst) {
                (Some(q), None) => q,
                (None, Some(b)) if b.is_finite() && b >= 1.0 => 1.0 / b,
                (None, Some(b)) => {
                    return Err(bad(
                        "channel.modem.loss.mean_burst",
                        format!("is {b}; give the bad state's mean length in frames, ≥ 1"),
                    ))
                }
                _ => {
                    return Err(bad(
                        "channel.modem.loss",
                        "needs exactly one of bad_to_good (per frame) or mean_burst (frames, = 1/bad_to_good)".into(),
                    ))
                }
            };
            Some(crate::modem::GilbertElliott {
                good_to_bad: l.good_to_bad,
                bad_to_good,
                loss_good: l.loss_good,
                loss_bad: l.loss_bad,
            })
        }
    };
    if let Some(g) = &loss {
        probability("channel.modem.loss.good_to_bad", g.good_to_bad)?;
        probability("channel.modem.loss.bad_to_good", g.bad_to_good)?;
        probability("channel.modem.loss.loss_good", g.loss_good)?;
        probability("channel.modem.loss.loss_bad", g.loss_bad)?;
        if g.good_to_bad + g.bad_to_good == 0.0 {
            return Err(bad(
                "channel.modem.loss",
                "has good_to_bad = bad_to_good = 0: the chain never moves and has no long-run loss rate; give one of them > 0".into(),
            ));
        }
    }
    if let Some(snr) = &m.snr {
        for (key, v) in [
            ("channel.modem.snr.source_level_db", snr.source_level_db),
            ("channel.modem.snr.noise_level_db", snr.noise_level_db),
        ] {
            if !v.is_finite() {
                return Err(bad(key, format!("is {v}; give a finite level in dB re 1 µPa")));
            }
        }
        positive("channel.modem.snr.frequency_khz", snr.frequency_khz)?;
        positive("channel.modem.snr.bandwidth_hz", snr.bandwidth_hz)?;
        non_negative("channel.modem.snr.spreading", snr.spreading)?;
    }
    let mut spec = crate::modem::ModemSpec {
        sound_speed: m.sound_speed,
        max_range: m.max_range,
        bit_rate: m.bit_rate,
        frame_bytes: m.frame_bytes as u32,
        preamble: m.preamble,
        mac: m.mac.clone(),
        order: Vec::new(),
        loss,
        snr: m.snr,
        separation_margin: m.separation_margin,
    };
    let frame = spec.frame_duration();
    match &m.mac {
        Mac::Tdma { slot, guard, order } => {
            positive("channel.modem.mac.slot", *slot)?;
            non_negative("channel.modem.mac.guard", *guard)?;
            if frame + guard > *slot {
                return Err(bad(
                    "channel.modem.mac.slot",
                    format!(
                        "is {slot} s, but a frame takes {frame} s (preamble + 8·frame_bytes / bit_rate) and the guard {guard} s; lengthen the slot, shorten the frame or raise the bit rate"
                    ),
                ));
            }
            let order = order.clone().unwrap_or_else(|| (0..=n).collect());
            if order.is_empty() {
                return Err(bad(
                    "channel.modem.mac.order",
                    "is empty; list the vehicles that send, in slot order".into(),
                ));
            }
            let mut seen = vec![false; n + 1];
            for &v in &order {
                if v > n {
                    return Err(bad(
                        "channel.modem.mac.order",
                        format!("names vehicle {v}, but the formation has vehicles 0..={n}"),
                    ));
                }
                if std::mem::replace(&mut seen[v], true) {
                    return Err(bad(
                        "channel.modem.mac.order",
                        format!("lists vehicle {v} twice; give each sender one slot"),
                    ));
                }
            }
            spec.order = order;
        }
        Mac::Aloha { cycle } => {
            positive("channel.modem.mac.cycle", *cycle)?;
            if spec.aloha_window() <= 0.0 {
                return Err(bad(
                    "channel.modem.mac.cycle",
                    format!(
                        "is {cycle} s, but a frame takes {frame} s and crosses max_range in {} s: no send time lets it arrive within its cycle; lengthen the cycle",
                        m.max_range / m.sound_speed
                    ),
                ));
            }
            spec.order = (0..=n).collect();
        }
    }
    let cycle = spec.cycle();
    let steps = cycle / period;
    if (steps - steps.round()).abs() > 1e-9 * steps || steps.round() < 1.0 {
        return Err(bad(
            "channel.modem.mac",
            format!(
                "gives a cycle of {cycle} s, not a whole number of control periods ({period} s): the epochs must fall on the control grid; change the slot (or cycle) or run.control_period"
            ),
        ));
    }
    Ok(spec)
}

/// Parses a scenario; `vehicle` is the already parsed vehicle file it names.
pub fn parse_scenario(file: &str, text: &str, vehicle: VehicleFile) -> Result<Scenario, ScenarioError> {
    let raw: RawScenario = toml::from_str(text).map_err(|e| syntax(file, text, e))?;
    check_lengths(file, text, &raw)?;
    let bad = |key: &str, problem: String| invalid(file, key, problem);
    let positive = |key: &str, v: f64| positive(file, key, v);
    let non_negative = |key: &str, v: f64| non_negative(file, key, v);

    let r = &raw.run;
    positive("run.duration", r.duration)?;
    positive("run.control_period", r.control_period)?;
    positive("run.integration_step", r.integration_step)?;
    let ratio = r.control_period / r.integration_step;
    if (ratio - ratio.round()).abs() > 1e-9 * ratio || ratio.round() < 1.0 {
        return Err(bad(
            "run.integration_step",
            format!(
                "is {}; it must divide run.control_period ({}) a whole number of times",
                r.integration_step, r.control_period
            ),
        ));
    }
    if ratio.round() > limits::MAX_SUBSTEPS as f64 {
        return Err(bad(
            "run.integration_step",
            format!(
                "is {} s: {} RK4 substeps per control period of {} s, more than the {} allowed (the run's time grows with them); give a step of at least {} s",
                r.integration_step,
                ratio.round(),
                r.control_period,
                limits::MAX_SUBSTEPS,
                r.control_period / limits::MAX_SUBSTEPS as f64
            ),
        ));
    }
    let steps = r.duration / r.control_period;
    if steps.round() < 1.0 {
        return Err(bad(
            "run.duration",
            format!("is {} s; a run must last at least one control period ({} s)", r.duration, r.control_period),
        ));
    }
    if steps.round() > limits::MAX_STEPS as f64 {
        return Err(bad(
            "run.duration",
            format!(
                "is {} s: {:e} control steps of {} s, more than the {} a run may have; shorten it to at most {} s",
                r.duration,
                steps.round(),
                r.control_period,
                limits::MAX_STEPS,
                limits::MAX_STEPS as f64 * r.control_period
            ),
        ));
    }
    if (steps - steps.round()).abs() > 1e-6 {
        return Err(bad(
            "run.duration",
            format!("is {}; it must be a whole number of control periods ({} s)", r.duration, r.control_period),
        ));
    }
    let steps = steps.round() as u64;
    if r.controllers.is_empty() {
        return Err(bad("run.controllers", format!("is empty; list one or more of {}", ControlLaw::names())));
    }
    for (i, kind) in r.controllers.iter().enumerate() {
        if r.controllers[..i].contains(kind) {
            return Err(bad(
                "run.controllers",
                format!("lists \"{}\" twice; each law runs once (its output folder is named after it)", kind.name()),
            ));
        }
    }
    if r.record_every == 0 {
        return Err(bad("run.record_every", "is 0; record every n-th step with n ≥ 1".into()));
    }
    if r.record_every > steps {
        return Err(bad(
            "run.record_every",
            format!(
                "is {} but the run has {steps} steps: only step 0 would be recorded; give 1..={steps}",
                r.record_every
            ),
        ));
    }
    non_negative("gains.alpha", raw.gains.alpha)?;
    non_negative("gains.beta", raw.gains.beta)?;
    non_negative("gains.gamma", raw.gains.gamma)?;
    positive("leader.kp", raw.leader.kp)?;
    positive("leader.kd", raw.leader.kd)?;
    positive("leader.path.radius", raw.leader.path.radius)?;
    if !raw.leader.path.angular_rate.is_finite() {
        return Err(bad("leader.path.angular_rate", "must be finite (rad/s)".into()));
    }
    if !raw.leader.path.dive_rate.is_finite() {
        return Err(bad("leader.path.dive_rate", "must be finite (m/s, positive down)".into()));
    }

    // Followers: listed with ids 1..=N, each once, or N at the slots of a shape.
    let (n, offsets): (usize, Vec<Vector5>) = match (&raw.followers, &raw.formation) {
        (Some(list), None) => {
            let n = list.len();
            if n == 0 {
                return Err(bad("followers", "is empty; add [[followers]] entries with id 1..=N".into()));
            }
            if n > limits::MAX_FOLLOWERS {
                return Err(bad(
                    "followers",
                    format!(
                        "has {n} entries, more than the {} followers a formation may have (docs/model.md, Scenario limits)",
                        limits::MAX_FOLLOWERS
                    ),
                ));
            }
            let mut offsets = vec![None; n + 1];
            offsets[0] = Some(Vector5::zeros());
            for f in list {
                if f.id == 0 || f.id > n {
                    return Err(bad(
                        "followers.id",
                        format!("{} is not a follower id: with {n} followers the ids are 1..={n} (0 is the leader)", f.id),
                    ));
                }
                if offsets[f.id].is_some() {
                    return Err(bad("followers.id", format!("{} appears twice; give each follower one entry", f.id)));
                }
                let [north, east, down] = f.offset[..] else {
                    return Err(bad(
                        "followers.offset",
                        format!("of follower {} has {} values; give exactly 3: [north, east, down] in m", f.id, f.offset.len()),
                    ));
                };
                if f.offset.iter().any(|x| !x.is_finite()) {
                    return Err(bad("followers.offset", format!("of follower {} is not finite", f.id)));
                }
                offsets[f.id] = Some(Vector5::new(north, east, down, 0.0, 0.0));
            }
            (n, offsets.into_iter().map(|o| o.expect("all ids seen")).collect())
        }
        (None, Some(f)) => {
            if f.followers < 1 || f.followers as u64 > limits::MAX_FOLLOWERS as u64 {
                return Err(bad(
                    "formation.followers",
                    format!(
                        "is {}; give the number of followers N, 1..={} (docs/model.md, Scenario limits)",
                        f.followers,
                        limits::MAX_FOLLOWERS
                    ),
                ));
            }
            let n = f.followers as usize;
            let spacing = f.spacing;
            if !(spacing.is_finite() && spacing > 0.0) {
                return Err(bad("formation.spacing", format!("is {spacing}; it must be finite and > 0 (m)")));
            }
            let offsets = f.shape.offsets(n, spacing);
            if offsets.iter().any(|d| !d.iter().all(|x| x.is_finite())) {
                return Err(bad(
                    "formation.spacing",
                    format!("is {spacing:e} m: the farthest of {n} slots would not be a finite offset; give a smaller spacing"),
                ));
            }
            (n, offsets)
        }
        (Some(_), Some(_)) => {
            return Err(bad(
                "formation",
                "and [[followers]] are both given; describe the followers one way: [[followers]] tables (id, offset) or [formation] (shape, spacing, followers)".into(),
            ))
        }
        (None, None) => {
            return Err(bad(
                "followers",
                "are missing; add [[followers]] tables (id, offset) or a [formation] section (shape, spacing, followers)".into(),
            ))
        }
    };

    // Channel.
    let (delay, modem) = match raw.channel.model {
        ChannelModel::Paper => {
            if raw.channel.modem.is_some() {
                return Err(bad(
                    "channel.modem",
                    "is set, but channel.model is \"paper\"; add model = \"modem\" to [channel] or remove [channel.modem]".into(),
                ));
            }
            let Some(delay) = raw.channel.delay else {
                return Err(bad(
                    "channel.delay",
                    "is missing; give delay = { kind = \"abs-sine\", amplitude = 0.8, angular_rate = 1.0 } (or kind = \"constant\", value = …), or model = \"modem\"".into(),
                ));
            };
            (delay, None)
        }
        ChannelModel::Modem => {
            let Some(m) = &raw.channel.modem else {
                return Err(bad(
                    "channel.modem",
                    "is missing; model = \"modem\" needs [channel.modem] (max_range, bit_rate, frame_bytes, mac; docs/model.md)".into(),
                ));
            };
            if raw.channel.delay.is_some() {
                return Err(bad(
                    "channel.delay",
                    "is set, but the modem channel derives its delay from the MAC (one to two cycles, docs/model.md); remove it".into(),
                ));
            }
            if raw.channel.acceleration_playout_steps.is_some() {
                return Err(bad(
                    "channel.acceleration_playout_steps",
                    "is set, but a modem frame carries one epoch's sample, not the history a playout needs; remove it"
                        .into(),
                ));
            }
            let spec = modem_spec(file, m, n, r.control_period)?;
            let cycle = spec.cycle();
            (DelayModel::Epoch { cycle }, Some(spec))
        }
    };
    let delay_key = match delay {
        DelayModel::AbsSine { amplitude, angular_rate } => {
            non_negative("channel.delay.amplitude", amplitude)?;
            non_negative("channel.delay.angular_rate", angular_rate)?;
            "channel.delay.amplitude"
        }
        DelayModel::Constant { value } => {
            non_negative("channel.delay.value", value)?;
            "channel.delay.value"
        }
        DelayModel::Epoch { .. } => "channel.modem.mac",
    };
    // Every vehicle's packets are kept for the largest lag (or the playout) in the
    // channel, and each follower keeps its own: 2N + 1 histories of that length + 2.
    let histories = 2 * n as u64 + 1;
    let longest_history = limits::MAX_HISTORY_PACKETS / histories - 2;
    // As `ChannelTiming::history_len` counts it, in floats: a cast would saturate.
    let lag = (delay.max() / r.control_period).ceil();
    if lag > longest_history as f64 {
        return Err(bad(
            delay_key,
            format!(
                "is {} s: a lag of up to {lag:e} steps of {} s, but the {histories} packet histories of {n} followers may hold at most {} packets together, i.e. {longest_history} steps ({} s) of delay; shorten the delay or lengthen run.control_period",
                delay.max(),
                r.control_period,
                limits::MAX_HISTORY_PACKETS,
                longest_history as f64 * r.control_period
            ),
        ));
    }
    if let Some(k) = raw.channel.acceleration_playout_steps {
        if k > longest_history {
            return Err(bad(
                "channel.acceleration_playout_steps",
                format!(
                    "is {k}, but the {histories} packet histories of {n} followers may hold at most {} packets together, i.e. a playout of at most {longest_history} steps",
                    limits::MAX_HISTORY_PACKETS
                ),
            ));
        }
    }

    let channel =
        ChannelTiming { period: r.control_period, delay, acceleration_playout: raw.channel.acceleration_playout_steps };
    if let Some(k) = channel.acceleration_playout {
        let lag = channel.max_lag_steps();
        if k < lag {
            return Err(bad(
                "channel.acceleration_playout_steps",
                format!("is {k} but the channel's lag reaches {lag} steps; give at least {lag} (a sample must have arrived to be played out)"),
            ));
        }
    }

    // Topology.
    let t = &raw.topology;
    let sizes = |modes: usize, total_links: usize| {
        if modes > limits::MAX_MODES {
            return Err(bad(
                "topology.modes",
                format!("has {modes} modes, more than the {} allowed (Λ is modes × modes)", limits::MAX_MODES),
            ));
        }
        if total_links > limits::MAX_LINKS {
            return Err(bad(
                "topology.modes",
                format!("has {total_links} links in all, more than the {} allowed", limits::MAX_LINKS),
            ));
        }
        Ok(())
    };
    // No link twice in a mode, at most MAX_IN_DEGREE into one vehicle.
    let check_mode = |k: usize, links: &[Link]| {
        let key = format!("topology.modes[{k}]");
        let mut seen = std::collections::HashSet::new();
        let mut in_degree = std::collections::HashMap::<usize, usize>::new();
        for link in links {
            if !seen.insert((link.from, link.to)) {
                return Err(bad(
                    &key,
                    format!(
                        "lists link [{}, {}] twice; give each link once (with the summed weight if that is meant)",
                        link.from, link.to
                    ),
                ));
            }
            let degree = in_degree.entry(link.to).or_default();
            *degree += 1;
            if *degree > limits::MAX_IN_DEGREE {
                return Err(bad(
                    &key,
                    format!(
                        "has more than {} links into vehicle {}; a vehicle hears at most {} others in one mode",
                        limits::MAX_IN_DEGREE,
                        link.to,
                        limits::MAX_IN_DEGREE
                    ),
                ));
            }
        }
        Ok(())
    };
    let mut modes = Vec::new();
    match (&t.graph, &t.modes) {
        (None, RawModes::Listed(listed)) => {
            sizes(listed.len(), listed.iter().map(Vec::len).sum())?;
            for (k, mode) in listed.iter().enumerate() {
                let mut links: Vec<Link> = Vec::new();
                for link in mode {
                    let key = format!("topology.modes[{k}]");
                    let whole = |x: f64| x.is_finite() && x >= 0.0 && x.fract() == 0.0;
                    match link.as_slice() {
                        [from, to] | [from, to, _] if whole(*from) && whole(*to) => {
                            let weight = link.get(2).copied().unwrap_or(1.0);
                            links.push(Link { from: *from as usize, to: *to as usize, weight });
                        }
                        _ => {
                            return Err(bad(
                                &key,
                                format!("has link {link:?}; write [from, to] or [from, to, weight] with vehicle ids"),
                            ))
                        }
                    }
                }
                check_mode(k, &links)?;
                modes.push(Topology { followers: n, links });
            }
        }
        (Some(graph), RawModes::Generated(split)) => {
            let links = generated_graph(file, graph)?.links(n);
            let split = mode_split(file, split, links.len())?;
            let generated = split.modes(&links);
            sizes(generated.len(), links.len())?;
            for (k, links) in generated.into_iter().enumerate() {
                check_mode(k, &links)?;
                modes.push(Topology { followers: n, links });
            }
        }
        (Some(_), RawModes::Listed(_)) => {
            return Err(bad(
                "topology.modes",
                "lists links, but topology.graph generates them; split the graph with modes = { kind = \"round-robin\", count = K } (or \"one-per-link\", \"all-in-one\"), or remove topology.graph".into(),
            ))
        }
        (None, RawModes::Generated(_)) => {
            return Err(bad(
                "topology.graph",
                "is missing: modes = { kind = … } splits a generated graph; add graph = { kind = \"chain\" } (or \"tree\", \"bidirectional-path\", \"ring\", \"random-tree\"), or list each mode's links".into(),
            ))
        }
    }
    let topology = TopologySet::new(modes).map_err(|problem| ScenarioError::Topology { file: file.into(), problem })?;
    let m = topology.modes.len();
    if modem.is_some() {
        if let Some(key) = [
            t.rate.map(|_| "topology.rate"),
            t.rates.as_ref().map(|_| "topology.rates"),
            t.switching_ends.map(|_| "topology.switching_ends"),
        ]
        .into_iter()
        .flatten()
        .next()
        {
            return Err(bad(
                key,
                "is set, but with model = \"modem\" the MAC and the losses decide which links are up, over the union of the modes; remove it".into(),
            ));
        }
    }
    let rates = match (&t.rate, &t.rates) {
        _ if modem.is_some() => DMatrix::zeros(m, m),
        (Some(rate), None) => crate::topology::uniform_rates(m, non_negative("topology.rate", *rate)?),
        (None, Some(rows)) => {
            if rows.len() != m || rows.iter().any(|r| r.len() != m) {
                return Err(bad("topology.rates", format!("must be a {m}×{m} matrix, one row and column per mode")));
            }
            let lam = DMatrix::from_fn(m, m, |i, j| rows[i][j]);
            for i in 0..m {
                for j in 0..m {
                    if !lam[(i, j)].is_finite() || (i != j && lam[(i, j)] < 0.0) {
                        return Err(bad(
                            "topology.rates",
                            format!("[{i}][{j}] is {}; off-diagonal rates must be finite and ≥ 0", lam[(i, j)]),
                        ));
                    }
                }
                let sum: f64 = lam.row(i).sum();
                if sum.abs() > 1e-9 * lam.row(i).abs().sum().max(1.0) {
                    return Err(bad(
                        "topology.rates",
                        format!("row {i} sums to {sum}; each row of Λ must sum to 0 (diagonal = −sum of the others)"),
                    ));
                }
            }
            lam
        }
        _ => return Err(bad("topology", "needs exactly one of `rate` (uniform) or `rates` (matrix Λ)".into())),
    };
    let switching_ends =
        match (t.switching_ends, &modem) {
            (_, Some(_)) => 0.0,
            (Some(ends), None) => non_negative("topology.switching_ends", ends)?,
            (None, None) => return Err(bad(
                "topology.switching_ends",
                "is missing; give the time (s) from which the union graph is fixed (the run's duration or more: never)"
                    .into(),
            )),
        };
    let fastest_exit = (0..m).map(|i| -rates[(i, i)]).fold(0.0, f64::max);
    if fastest_exit * switching_ends > limits::MAX_EXPECTED_SWITCHES {
        return Err(bad(
            "topology.switching_ends",
            format!(
                "is {} s and the fastest mode is left at {fastest_exit} /s (topology.rate or rates): about {:e} switches, more than the {:e} a switching schedule may hold; lower the rate or end switching earlier",
                switching_ends,
                fastest_exit * switching_ends,
                limits::MAX_EXPECTED_SWITCHES
            ),
        ));
    }

    let i = &raw.initial;
    for (key, [lo, hi]) in [
        ("initial.north", i.north),
        ("initial.east", i.east),
        ("initial.depth", i.depth),
        ("initial.surge", i.surge),
        ("initial.heading_deg", i.heading_deg),
    ] {
        if !(lo.is_finite() && hi.is_finite() && lo <= hi) {
            return Err(bad(key, format!("is [{lo}, {hi}]; give finite [low, high] with low ≤ high")));
        }
    }
    positive("metrics.convergence_threshold", raw.metrics.convergence_threshold)?;
    positive("metrics.steady_state_window", raw.metrics.steady_state_window)?;
    positive("metrics.gathering_threshold", raw.metrics.gathering_threshold)?;

    // What the run keeps and what it costs, now that its size is known.
    let vehicles = n as u64 + 1;
    let recorded_rows = steps.div_ceil(r.record_every).saturating_mul(vehicles);
    if recorded_rows > limits::MAX_RECORDED_ROWS {
        let every = (steps * vehicles).div_ceil(limits::MAX_RECORDED_ROWS);
        return Err(bad(
            "run.record_every",
            format!(
                "is {}: the run would keep {recorded_rows} rows ({steps} steps / {} × {vehicles} vehicles), more than the {} allowed; record every {every} steps or more",
                r.record_every,
                r.record_every,
                limits::MAX_RECORDED_ROWS
            ),
        ));
    }
    if let (Some(m), Some(c)) = (&modem, channel.cycle_steps()) {
        // The modems' work and record per cycle: every pair of vehicles (arrivals and
        // interference) and one frame per listening link.
        let cycles = steps / c;
        let pairs = vehicles * vehicles;
        let links = topology.union.links.len() as u64;
        if cycles.saturating_mul(pairs) > limits::MAX_WORK || cycles.saturating_mul(links) > limits::MAX_RECORDED_ROWS {
            return Err(bad(
                "channel.modem.mac",
                format!(
                    "gives a cycle of {} s: {cycles} cycles × {vehicles}² vehicle pairs and {links} links per cycle exceed the bounds ({:e} pair checks, {} recorded frames; docs/model.md, Scenario limits); lengthen the cycle or shorten the run",
                    m.cycle(),
                    limits::MAX_WORK as f64,
                    limits::MAX_RECORDED_ROWS
                ),
            ));
        }
    }
    let largest_mode = largest_mode_links(&topology);
    let substeps = ratio.round() as u64;
    let work = run_work(steps, vehicles, substeps, largest_mode as u64);
    if work > limits::MAX_WORK {
        return Err(bad(
            "run.duration",
            format!(
                "is {} s: {steps} steps × {vehicles} vehicles with {substeps} substeps and up to {largest_mode} links are {work:e} units of work per controller (about one RK4 substep each), more than the {:e} allowed (docs/model.md, Scenario limits); shorten the run or use fewer followers or links",
                r.duration,
                limits::MAX_WORK as f64
            ),
        ));
    }

    Ok(Scenario {
        name: raw.name,
        hull: vehicle.hull,
        vehicle: vehicle.derived,
        run: RunSettings {
            duration: r.duration,
            control_period: r.control_period,
            integration_step: r.integration_step,
            seed: r.seed,
            controllers: r.controllers.clone(),
            record_every: r.record_every,
        },
        gains: raw.gains,
        leader: LeaderSettings {
            tracker: TrackerGains { kp: raw.leader.kp, kd: raw.leader.kd },
            path: raw.leader.path,
        },
        offsets,
        channel,
        modem,
        topology,
        rates,
        switching_ends,
        initial: raw.initial,
        metrics: raw.metrics,
    })
}

/// The hull of the paper's vehicle (Table 1 plus the documented assumptions). The
/// shipped `scenarios/vehicles/paper-auv.toml` must hold exactly this.
pub fn paper_hull() -> HullSpec {
    HullSpec {
        mass: 5783.1,
        length: 5.0,
        water_density: 1025.0,
        gravity: 9.81,
        buoyancy_ratio: 1.0,
        metacentric_height: 0.1,
        top_speed: 6.0 * 1852.0 / 3600.0,
        surge_linear_drag_share: 0.1,
        crossflow_drag_coefficient: 1.1,
        sway_heave_time_constant: 20.0,
        pitch_damping_ratio: 0.8,
        yaw_time_constant: 5.0,
        fin_area: 1.5,
        fin_aspect_ratio: 2.0,
        fin_arm: 2.25,
        max_thrust: 1000.0,
        max_fin_angle_deg: 35.0,
        min_fin_speed: 0.2,
    }
}

/// The vehicle file for a hull, as `formation-sim vehicle --write` produces it.
pub fn vehicle_file_text(hull: &HullSpec) -> String {
    let vf = VehicleFile { hull: hull.clone(), derived: hull.derive() };
    format!(
        "# AUV model coefficients. [hull] holds the inputs (paper Table 1 and documented\n\
         # assumptions); [derived] is computed from it by `formation-sim vehicle --write`\n\
         # and checked on every load. Derivation: docs/vehicle.md. SI units, angles in rad\n\
         # unless the key says _deg.\n\n{}",
        toml::to_string(&vf).expect("vehicle serializes")
    )
}

/// Strict TOML deserialization with the library's one-line error (for tools that read
/// parts of the project's files).
pub fn from_toml<T: serde::de::DeserializeOwned>(text: &str) -> Result<T, ScenarioError> {
    toml::from_str(text).map_err(|e| syntax("input", text, e))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn run_work_counts_control_substeps_and_link_scans_and_saturates() {
        // The paper: 20 000 steps × 5 vehicles × (1 control + 2 substeps + ⌈4 links / 128⌉).
        assert_eq!(run_work(20_000, 5, 2, 4), 20_000 * 5 * 4);
        assert_eq!(run_work(1, 1, 0, 129), 1 + 2);
        assert_eq!(run_work(u64::MAX, 2, 1, 0), u64::MAX);
        assert_eq!(run_work(3, 2, u64::MAX, u64::MAX), u64::MAX);
    }

    #[test]
    fn exact_lengths_names_the_nested_key() {
        let in_file: toml::Value = toml::from_str("[a]\nb = [[1.0, 2.0], [1.0, 2.0, 3.0]]").unwrap();
        let read: toml::Value = toml::from_str("[a]\nb = [[1.0, 2.0], [1.0, 2.0]]").unwrap();
        let e = exact_lengths("f.toml", "", &in_file, &read).unwrap_err().to_string();
        assert_eq!(e, "f.toml: `a.b[1]` has 3 values; give exactly 2");
        assert!(exact_lengths("f.toml", "", &read, &read).is_ok());
    }
}
