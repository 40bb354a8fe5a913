//! Scenario files (TOML): everything a run needs, validated once into [`Scenario`].
//!
//! Parsing is strict: unknown keys, missing keys, NaN or out-of-range values, unknown
//! vehicles and topologies without a spanning tree are each a one-line
//! [`ScenarioError`] naming the key and the fix.

use crate::channel::{ChannelTiming, DelayModel};
use crate::control::{ControllerKind, Gains, TrackerGains};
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
    #[error("{file}: {source}")]
    Topology { file: String, source: crate::topology::TopologyError },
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

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawScenario {
    name: String,
    #[allow(dead_code)] // read by `files::load_scenario` before the full parse
    vehicle: String,
    run: RawRun,
    gains: Gains,
    leader: RawLeader,
    followers: Vec<RawFollower>,
    channel: RawChannel,
    topology: RawTopology,
    initial: InitialRanges,
    metrics: MetricSettings,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawRun {
    duration: f64,
    control_period: f64,
    integration_step: f64,
    seed: u64,
    controllers: Vec<ControllerKind>,
    record_every: u64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawLeader {
    kp: f64,
    kd: f64,
    path: Helix,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawFollower {
    id: usize,
    /// Desired (north, east, down) displacement from the leader (m).
    offset: [f64; 3],
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawChannel {
    delay: DelayModel,
    /// Acceleration playout K in control steps (docs/certification.md §5.1); absent:
    /// eq. (27) as printed.
    #[serde(default)]
    acceleration_playout_steps: Option<u64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawTopology {
    /// Each mode a list of links [from, to] or [from, to, weight].
    modes: Vec<Vec<Vec<f64>>>,
    /// Uniform transition rate between any two modes (1/s), or
    rate: Option<f64>,
    /// the full transition-rate matrix Λ.
    rates: Option<Vec<Vec<f64>>>,
    switching_ends: f64,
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
    pub controllers: Vec<ControllerKind>,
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

pub(crate) fn syntax(file: &str, text: &str, e: toml::de::Error) -> ScenarioError {
    let line = e.span().map(|s| text[..s.start.min(text.len())].matches('\n').count() + 1).unwrap_or(0);
    ScenarioError::Syntax { file: file.into(), line, message: e.message().trim().replace('\n', " ") }
}

/// Parses and checks a vehicle file.
pub fn parse_vehicle(file: &str, text: &str) -> Result<VehicleFile, ScenarioError> {
    let vf: VehicleFile = toml::from_str(text).map_err(|e| syntax(file, text, e))?;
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

/// Parses a scenario; `vehicle` is the already parsed vehicle file it names.
pub fn parse_scenario(file: &str, text: &str, vehicle: VehicleFile) -> Result<Scenario, ScenarioError> {
    let raw: RawScenario = toml::from_str(text).map_err(|e| syntax(file, text, e))?;
    let bad = |key: &str, problem: String| invalid(file, key, problem);
    let positive = |key: &str, v: f64| {
        if v.is_finite() && v > 0.0 {
            Ok(v)
        } else {
            Err(bad(key, format!("is {v}; it must be finite and > 0")))
        }
    };
    let non_negative = |key: &str, v: f64| {
        if v.is_finite() && v >= 0.0 {
            Ok(v)
        } else {
            Err(bad(key, format!("is {v}; it must be finite and ≥ 0")))
        }
    };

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
    let steps = r.duration / r.control_period;
    if (steps - steps.round()).abs() > 1e-6 {
        return Err(bad(
            "run.duration",
            format!("is {}; it must be a whole number of control periods ({} s)", r.duration, r.control_period),
        ));
    }
    if r.controllers.is_empty() {
        return Err(bad("run.controllers", "is empty; list \"pd\", \"baseline\" or both".into()));
    }
    if r.record_every == 0 {
        return Err(bad("run.record_every", "is 0; record every n-th step with n ≥ 1".into()));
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

    // Followers: ids 1..=N, each once.
    let n = raw.followers.len();
    if n == 0 {
        return Err(bad("followers", "is empty; add [[followers]] entries with id 1..=N".into()));
    }
    let mut offsets = vec![None; n + 1];
    offsets[0] = Some(Vector5::zeros());
    for f in &raw.followers {
        if f.id == 0 || f.id > n {
            return Err(bad(
                "followers.id",
                format!("{} is not a follower id: with {n} followers the ids are 1..={n} (0 is the leader)", f.id),
            ));
        }
        if offsets[f.id].is_some() {
            return Err(bad("followers.id", format!("{} appears twice; give each follower one entry", f.id)));
        }
        if f.offset.iter().any(|x| !x.is_finite()) {
            return Err(bad("followers.offset", format!("of follower {} is not finite", f.id)));
        }
        offsets[f.id] = Some(Vector5::new(f.offset[0], f.offset[1], f.offset[2], 0.0, 0.0));
    }
    let offsets: Vec<Vector5> = offsets.into_iter().map(|o| o.expect("all ids seen")).collect();

    // Channel.
    match raw.channel.delay {
        DelayModel::AbsSine { amplitude, angular_rate } => {
            non_negative("channel.delay.amplitude", amplitude)?;
            non_negative("channel.delay.angular_rate", angular_rate)?;
        }
        DelayModel::Constant { value } => {
            non_negative("channel.delay.value", value)?;
        }
    }

    let channel = ChannelTiming {
        period: r.control_period,
        delay: raw.channel.delay,
        acceleration_playout: raw.channel.acceleration_playout_steps,
    };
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
    let mut modes = Vec::new();
    for (k, mode) in t.modes.iter().enumerate() {
        let mut links = Vec::new();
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
        modes.push(Topology { followers: n, links });
    }
    let topology = TopologySet::new(modes).map_err(|source| ScenarioError::Topology { file: file.into(), source })?;
    let m = topology.modes.len();
    let rates = match (&t.rate, &t.rates) {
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
    non_negative("topology.switching_ends", t.switching_ends)?;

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
        topology,
        rates,
        switching_ends: t.switching_ends,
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
