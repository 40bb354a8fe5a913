//! Scenario files (TOML): everything a run needs, validated once into [`Scenario`].
//!
//! Parsing is strict: unknown keys, missing keys, NaN or out-of-range values, unknown
//! vehicles and topologies without a spanning tree are each a one-line
//! [`ScenarioError`] naming the key and the fix.
//!
//! A scenario is a composition of sections, each parsed and checked in its own file:
//! [`run`] (`[run]`), [`leader`] (`[gains]`, `[leader]`), [`fleet`] (`[[followers]]` or
//! `[formation]`), [`channel`] (`[channel]`, and [`modem`] for `[channel.modem]`),
//! [`topology`] (`[topology]`), [`initial`] (`[initial]`, `[metrics]`), then
//! [`budget`]: what the whole run keeps and costs, against [`limits`]. The vehicle file
//! a scenario names is [`vehicle`]; [`checks`] holds what every section uses.

mod budget;
mod channel;
mod checks;
mod fleet;
mod initial;
mod leader;
pub mod limits;
mod modem;
mod run;
mod topology;
mod vehicle;

pub use budget::run_work;
pub use channel::ChannelModel;
pub(crate) use checks::{syntax, toml_error_line};
pub use initial::{InitialRanges, MetricSettings};
pub use leader::LeaderSettings;
pub use run::RunSettings;
pub use vehicle::{paper_hull, parse_vehicle, vehicle_file_text, VehicleFile};

use crate::channel::ChannelTiming;
use crate::control::Gains;
use crate::model::{HullSpec, VehicleParams};
use crate::topology::TopologySet;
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

/// The file as written: one field per section, each section's own raw type.
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawScenario {
    name: String,
    #[allow(dead_code)] // read by `files::load_scenario` before the full parse
    vehicle: String,
    run: run::RawRun,
    gains: Gains,
    leader: leader::RawLeader,
    /// Followers one by one, or
    #[serde(default, skip_serializing_if = "Option::is_none")]
    followers: Option<Vec<fleet::RawFollower>>,
    /// a count and a shape (exactly one of the two).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    formation: Option<fleet::RawFormation>,
    channel: channel::RawChannel,
    topology: topology::RawTopology,
    initial: InitialRanges,
    metrics: MetricSettings,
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
    /// The paper's channel or the modems (`[channel] model = "modem"`). With modems the
    /// delay is the epoch sawtooth and the links up come from the MAC and the losses
    /// (`crate::modem`), over the union graph.
    pub channel_model: ChannelModel,
    pub topology: TopologySet,
    /// Transition-rate matrix Λ of the switching (zero with modems: no Markov chain).
    pub rates: DMatrix<f64>,
    /// From this time the union graph is in force (0 with modems: from the start).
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
    /// The modems' settings, if the scenario runs the modem channel.
    pub fn modem(&self) -> Option<&crate::modem::ModemSpec> {
        self.channel_model.modem()
    }
    /// The modems' settings to change (tests and studies that vary one key).
    pub fn modem_mut(&mut self) -> Option<&mut crate::modem::ModemSpec> {
        match &mut self.channel_model {
            ChannelModel::Paper => None,
            ChannelModel::Modem(m) => Some(m),
        }
    }
}

/// Parses a scenario; `vehicle` is the already parsed vehicle file it names. Each
/// section checks itself, in the order of the file; the later ones take the sizes the
/// earlier ones fixed (N from the followers, the grid from `[run]`).
pub fn parse_scenario(file: &str, text: &str, vehicle: VehicleFile) -> Result<Scenario, ScenarioError> {
    let raw: RawScenario = toml::from_str(text).map_err(|e| syntax(file, text, e))?;
    checks::check_lengths(file, text, &raw)?;
    let run = raw.run.check(file)?;
    leader::check_gains(file, &raw.gains)?;
    let leader = raw.leader.check(file)?;
    let offsets = fleet::offsets(file, raw.followers.as_deref(), raw.formation.as_ref())?;
    let n = offsets.len() - 1;
    let (channel, channel_model) = raw.channel.check(file, n, run.control_period)?;
    let modem = matches!(channel_model, ChannelModel::Modem(_));
    let topology = raw.topology.check(file, n, modem)?;
    raw.initial.check(file)?;
    raw.metrics.check(file)?;
    let size = budget::RunSize {
        run: &run,
        followers: n,
        channel: &channel,
        model: &channel_model,
        topology: &topology.topology,
    };
    size.check(file)?;
    Ok(Scenario {
        name: raw.name,
        hull: vehicle.hull,
        vehicle: vehicle.derived,
        run,
        gains: raw.gains,
        leader,
        offsets,
        channel,
        channel_model,
        topology: topology.topology,
        rates: topology.rates,
        switching_ends: topology.switching_ends,
        initial: raw.initial,
        metrics: raw.metrics,
    })
}

/// Strict TOML deserialization with the library's one-line error (for tools that read
/// parts of the project's files).
pub fn from_toml<T: serde::de::DeserializeOwned>(text: &str) -> Result<T, ScenarioError> {
    toml::from_str(text).map_err(|e| syntax("input", text, e))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn paper_text() -> String {
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenarios/paper.toml")).unwrap()
    }

    fn paper_vehicle() -> VehicleFile {
        parse_vehicle("v.toml", &vehicle_file_text(&paper_hull())).unwrap()
    }

    #[test]
    fn the_paper_scenario_composes_its_sections() {
        let s = parse_scenario("paper.toml", &paper_text(), paper_vehicle()).unwrap();
        assert_eq!((s.followers(), s.run.steps(), s.topology.modes.len()), (4, 20_000, 4));
        assert_eq!((s.channel_model.clone(), s.modem()), (ChannelModel::Paper, None));
        assert_eq!(s.rates, crate::graph::uniform_rates(4, 0.5));
    }

    #[test]
    fn a_bad_line_is_the_line_an_editor_shows() {
        let text = paper_text();
        // Break the line that opens [gains]; find its number by counting lines.
        let line = text.lines().position(|l| l.starts_with("[gains]")).unwrap() + 1;
        let bad = text.replacen("[gains]", "[gains", 1);
        let e = parse_scenario("paper.toml", &bad, paper_vehicle()).unwrap_err();
        assert!(matches!(&e, ScenarioError::Syntax { line: l, .. } if *l == line), "{e} (want line {line})");
        // An unknown key at the very start of a line (a span right after a line feed).
        let at = text.lines().position(|l| l.starts_with("alpha")).unwrap() + 1;
        let bad = text.replacen("alpha", "alpah = 1.0\nalpha", 1);
        let e = parse_scenario("paper.toml", &bad, paper_vehicle()).unwrap_err();
        assert!(matches!(&e, ScenarioError::Syntax { line: l, .. } if *l == at), "{e} (want line {at})");
    }

    #[test]
    fn sections_are_checked_in_the_order_of_the_file() {
        // Two faults: the one of the earlier section is named.
        let text = paper_text().replace("duration = 1000.0", "duration = -1.0").replace("kp = 0.04", "kp = -1.0");
        let e = parse_scenario("paper.toml", &text, paper_vehicle()).unwrap_err();
        assert!(matches!(&e, ScenarioError::Invalid { key, .. } if key == "run.duration"), "{e}");
    }
}
