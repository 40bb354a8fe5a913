//! Campaigns (docs/campaigns.md): one base scenario run many times in-process with
//! parameters varied — seeds, gains, delay, switching rate, formation size — each run
//! classified by its outcome.
//!
//! A campaign file names the base scenario and, under `[vary]`, dotted scenario keys
//! with their values; the runs are the Cartesian product of those value lists (keys in
//! sorted order, the last key varying fastest), numbered from 0. A run's scenario is the
//! base file's TOML with the run's values set, parsed by the same
//! [`crate::scenario::parse_scenario`] as any file, so a value no scenario allows is the
//! same one-line error naming the key. Nothing here touches the file system or a clock.

use std::collections::BTreeMap;

use serde::Deserialize;

use crate::control::ControlLaw;
use crate::rng::{Rng, Stream};
use crate::scenario::{parse_scenario, Scenario, ScenarioError, VehicleFile};
use crate::sim::RunOutput;

/// Most runs one campaign may describe (the product of its value lists).
pub const MAX_RUNS: u64 = 10_000_000;
/// Most values one `[vary]` key may generate.
pub const MAX_VALUES: u64 = 1_000_000;

#[derive(Debug, thiserror::Error)]
pub enum CampaignError {
    #[error("{file}: line {line}: {message}")]
    Syntax { file: String, line: usize, message: String },
    #[error("{file}: `{key}` {problem}")]
    Invalid { file: String, key: String, problem: String },
    /// The error is part of the message, not its `source` (reporters that walk the chain
    /// would print it twice).
    #[error("run {run} ({values}): {error}")]
    Run { run: u64, values: String, error: ScenarioError },
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawCampaign {
    name: String,
    /// Base scenario file, relative to the campaign file.
    scenario: String,
    #[serde(default)]
    controller: Option<String>,
    /// Keys set to one value in every run (e.g. a shorter `run.duration`).
    #[serde(default)]
    set: BTreeMap<String, toml::Value>,
    #[serde(default)]
    vary: BTreeMap<String, toml::Value>,
    #[serde(default)]
    outcome: RawOutcome,
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct RawOutcome {
    diverged_error: Option<f64>,
}

/// When a run counts as diverged (docs/campaigns.md).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OutcomeSettings {
    /// A follower farther than this from its slot (m), or a state that is not finite,
    /// ends the run as diverged at once.
    pub diverged_error: f64,
}

impl Default for OutcomeSettings {
    fn default() -> Self {
        // Ten times the paper's largest initial distance to a slot (≈ 100 m): a formation
        // that got there is not coming back under a bounded-thrust vehicle's law.
        OutcomeSettings { diverged_error: 1000.0 }
    }
}

/// A validated campaign: the base scenario's text and the value list of every key.
#[derive(Clone, Debug, PartialEq)]
pub struct Campaign {
    pub name: String,
    /// The base scenario file as named in the campaign file.
    pub scenario: String,
    pub controller: ControlLaw,
    /// Keys set in every run.
    pub set: Vec<(String, toml::Value)>,
    /// Varied keys, sorted, with their values.
    pub vary: Vec<(String, Vec<toml::Value>)>,
    pub outcome: OutcomeSettings,
}

/// One run of a campaign: its number and its value of every varied key.
#[derive(Clone, Debug, PartialEq)]
pub struct RunSpec {
    pub run: u64,
    pub values: Vec<toml::Value>,
}

fn invalid(file: &str, key: &str, problem: impl Into<String>) -> CampaignError {
    CampaignError::Invalid { file: file.into(), key: key.into(), problem: problem.into() }
}

fn number(v: &toml::Value) -> Option<f64> {
    v.as_float().or_else(|| v.as_integer().map(|i| i as f64))
}

/// The values of one `[vary]` entry: a list, or `{ range = [lo, hi] }` (integers
/// lo..=hi), `{ linspace = [lo, hi, count] }`, `{ uniform = [lo, hi], count, seed }`
/// (seeded draws, docs/campaigns.md).
fn expand(file: &str, key: &str, spec: &toml::Value) -> Result<Vec<toml::Value>, CampaignError> {
    let values = match spec {
        toml::Value::Array(list) => list.clone(),
        toml::Value::Table(t) => expand_table(file, key, t)?,
        _ => return Err(invalid(file, key, "needs a list of values or a table (`range`, `linspace`, `uniform`)")),
    };
    if values.is_empty() {
        return Err(invalid(file, key, "has no values"));
    }
    if values.len() as u64 > MAX_VALUES {
        return Err(invalid(file, key, format!("has {} values, more than {MAX_VALUES}", values.len())));
    }
    Ok(values)
}

/// A `[vary]` table: exactly one of `range`, `linspace`, `uniform`, expanded.
fn expand_table(file: &str, key: &str, t: &toml::Table) -> Result<Vec<toml::Value>, CampaignError> {
    let kinds: Vec<&String> = t.keys().filter(|k| ["range", "linspace", "uniform"].contains(&k.as_str())).collect();
    if kinds.len() != 1 {
        return Err(invalid(file, key, "needs a list of values or exactly one of `range`, `linspace`, `uniform`"));
    }
    let nums = |name: &str, len: usize| -> Result<Vec<f64>, CampaignError> {
        let arr = t.get(name).and_then(|v| v.as_array()).filter(|a| a.len() == len);
        let arr = arr.ok_or_else(|| invalid(file, key, format!("`{name}` must be a list of {len} numbers")))?;
        arr.iter()
            .map(|v| number(v).filter(|x| x.is_finite()))
            .collect::<Option<Vec<f64>>>()
            .ok_or_else(|| invalid(file, key, format!("`{name}` must hold finite numbers")))
    };
    let count = |n: f64| -> Result<u64, CampaignError> {
        if !(n >= 1.0 && n <= MAX_VALUES as f64 && n.fract() == 0.0) {
            return Err(invalid(file, key, format!("count {n} must be a whole number from 1 to {MAX_VALUES}")));
        }
        Ok(n as u64)
    };
    Ok(match kinds[0].as_str() {
        "range" => {
            let arr = t.get("range").and_then(|v| v.as_array()).filter(|a| a.len() == 2);
            let ints: Option<Vec<i64>> = arr.map(|a| a.iter().filter_map(|v| v.as_integer()).collect());
            let (lo, hi) = match ints.as_deref() {
                Some(&[lo, hi]) if lo <= hi => (lo, hi),
                _ => return Err(invalid(file, key, "`range` must be [lo, hi], integers with lo ≤ hi")),
            };
            count((hi - lo + 1) as f64)?;
            (lo..=hi).map(toml::Value::Integer).collect()
        }
        "linspace" => {
            let v = nums("linspace", 3)?;
            let n = count(v[2])?;
            if n == 1 {
                vec![toml::Value::Float(v[0])]
            } else {
                (0..n).map(|i| toml::Value::Float(v[0] + (v[1] - v[0]) * i as f64 / (n - 1) as f64)).collect()
            }
        }
        _ => {
            let v = nums("uniform", 2)?;
            let n = count(t.get("count").and_then(number).unwrap_or(f64::NAN))?;
            let seed = t.get("seed").and_then(|s| s.as_integer()).filter(|s| *s >= 0);
            let seed = seed.ok_or_else(|| invalid(file, key, "`uniform` needs `seed`, an integer ≥ 0"))?;
            if !(v[0] <= v[1]) {
                return Err(invalid(file, key, "`uniform` must be [lo, hi] with lo ≤ hi"));
            }
            let mut rng = Rng::new(seed as u64, Stream::Campaign);
            (0..n).map(|_| toml::Value::Float(rng.range(v[0], v[1]))).collect()
        }
    })
}

/// Parses and validates a campaign file (`file` names it in errors).
pub fn parse_campaign(file: &str, text: &str) -> Result<Campaign, CampaignError> {
    let raw: RawCampaign = toml::from_str(text).map_err(|e| {
        // The scenario's count of lines: `lines()` of the text before the span would be
        // one short when the span starts a line (nothing of that line is before it).
        let (line, message) = crate::scenario::toml_error_line(text, &e);
        CampaignError::Syntax { file: file.into(), line, message }
    })?;
    let controller = match raw.controller.as_deref() {
        None => ControlLaw::Pd,
        Some(name) => {
            name.parse().map_err(|e: crate::control::UnknownLaw| invalid(file, "controller", e.to_string()))?
        }
    };
    let mut vary = Vec::new();
    let mut runs: u64 = 1;
    for (key, spec) in &raw.vary {
        if raw.set.contains_key(key) {
            return Err(invalid(file, key, "is both in [set] and in [vary]; keep it in one"));
        }
        let values = expand(file, &format!("vary.{key}"), spec)?;
        runs = runs.saturating_mul(values.len() as u64);
        vary.push((key.clone(), values));
    }
    if runs > MAX_RUNS {
        return Err(invalid(file, "vary", format!("describes {runs} runs, more than {MAX_RUNS}: split the campaign")));
    }
    let outcome = OutcomeSettings { diverged_error: raw.outcome.diverged_error.unwrap_or(1000.0) };
    if !(outcome.diverged_error.is_finite() && outcome.diverged_error > 0.0) {
        return Err(invalid(file, "outcome.diverged_error", "must be a finite distance > 0 (m)"));
    }
    Ok(Campaign {
        name: raw.name,
        scenario: raw.scenario,
        controller,
        set: raw.set.into_iter().collect(),
        vary,
        outcome,
    })
}

impl Campaign {
    /// Number of runs (the product of the value lists).
    pub fn runs(&self) -> u64 {
        self.vary.iter().map(|(_, v)| v.len() as u64).product()
    }

    /// Run `run`'s values (mixed radix, the last key fastest); `None` past the end.
    pub fn spec(&self, run: u64) -> Option<RunSpec> {
        if run >= self.runs() {
            return None;
        }
        let mut rest = run;
        let mut values = vec![toml::Value::Boolean(false); self.vary.len()];
        for (i, (_, list)) in self.vary.iter().enumerate().rev() {
            let n = list.len() as u64;
            values[i] = list[(rest % n) as usize].clone();
            rest /= n;
        }
        Some(RunSpec { run, values })
    }

    /// The varied keys, in column order.
    pub fn keys(&self) -> Vec<&str> {
        self.vary.iter().map(|(k, _)| k.as_str()).collect()
    }

    /// The scenario of one run: the base text with `[set]` and the run's values.
    pub fn scenario(
        &self,
        base_file: &str,
        base_text: &str,
        vehicle: &VehicleFile,
        spec: &RunSpec,
    ) -> Result<Scenario, CampaignError> {
        let mut doc: toml::Table = toml::from_str(base_text)
            .map_err(|e| self.run_error(spec, crate::scenario::syntax(base_file, base_text, e)))?;
        let pairs = self.set.iter().cloned().chain(self.vary.iter().map(|(k, _)| k.clone()).zip(spec.values.clone()));
        for (key, value) in pairs {
            set_dotted(&mut doc, &key, value).map_err(|problem| {
                self.run_error(spec, ScenarioError::Invalid { file: base_file.into(), key: key.clone(), problem })
            })?;
        }
        let text = toml::to_string(&doc).map_err(|e| {
            self.run_error(
                spec,
                ScenarioError::Invalid { file: base_file.into(), key: "(campaign)".into(), problem: e.to_string() },
            )
        })?;
        parse_scenario(base_file, &text, vehicle.clone()).map_err(|e| self.run_error(spec, e))
    }

    fn run_error(&self, spec: &RunSpec, source: ScenarioError) -> CampaignError {
        CampaignError::Run { run: spec.run, values: self.describe(spec), error: source }
    }

    /// `key = value` pairs of a run, for messages.
    pub fn describe(&self, spec: &RunSpec) -> String {
        let pairs: Vec<String> = self.keys().iter().zip(&spec.values).map(|(k, v)| format!("{k} = {v}")).collect();
        pairs.join(", ")
    }
}

/// Sets `a.b.c = value` in a TOML table, creating tables on the way; refuses to
/// descend into a non-table (a typo such as `gains.alpha.x`).
fn set_dotted(doc: &mut toml::Table, key: &str, value: toml::Value) -> Result<(), String> {
    let parts: Vec<&str> = key.split('.').collect();
    if parts.iter().any(|p| p.is_empty()) {
        return Err("is not a dotted key (e.g. `gains.alpha`)".into());
    }
    let mut table = doc;
    for part in &parts[..parts.len() - 1] {
        let entry = table.entry(part.to_string()).or_insert_with(|| toml::Value::Table(toml::Table::new()));
        table =
            entry.as_table_mut().ok_or_else(|| format!("cannot be set: `{part}` is not a table in the scenario"))?;
    }
    table.insert(parts[parts.len() - 1].to_string(), value);
    Ok(())
}

/// The varied key that only reseeds a run (initial states and switching): runs that
/// differ only in it share one parameter point (one certificate, one point of a map).
pub const SEED_KEY: &str = "run.seed";

/// What a run ended as (docs/campaigns.md), ordered from best to worst (`max` is the
/// worst).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Outcome {
    /// Every follower below the convergence threshold from some time to the end.
    Converged,
    /// Neither converged nor diverged.
    Bounded,
    /// A follower beyond [`OutcomeSettings::diverged_error`] or a state not finite; the
    /// run stopped there.
    Diverged,
}

impl Outcome {
    pub const ALL: [Outcome; 3] = [Outcome::Converged, Outcome::Bounded, Outcome::Diverged];

    /// Inverse of [`Outcome::name`].
    pub fn parse(name: &str) -> Option<Outcome> {
        Outcome::ALL.into_iter().find(|o| o.name() == name)
    }

    pub fn name(self) -> &'static str {
        match self {
            Outcome::Converged => "converged",
            Outcome::Bounded => "bounded",
            Outcome::Diverged => "diverged",
        }
    }
}

/// One row of the result file.
#[derive(Clone, Debug, PartialEq)]
pub struct RunResult {
    pub run: u64,
    pub values: Vec<toml::Value>,
    pub certified: bool,
    /// Why not certified, as the verdict's snake_case kind (`certify::Reason::kind`:
    /// `infeasible`, `channel_not_covered`, …); `None` when certified.
    pub refusal: Option<String>,
    pub outcome: Outcome,
    /// Formation convergence time (s), if converged.
    pub convergence_time: Option<f64>,
    /// Largest over followers of the RMS error over the final window (m); none if diverged.
    pub steady_state_error: Option<f64>,
    /// Largest over followers of the error at the end (m); none if diverged.
    pub final_error: Option<f64>,
    /// Largest error of any follower at any time (m).
    pub max_error: f64,
    /// Time the run was stopped as diverged (s).
    pub diverged_at: Option<f64>,
}

/// Classifies a finished (or stopped) run.
pub fn classify(out: &RunOutput) -> Outcome {
    if out.diverged.is_some() {
        Outcome::Diverged
    } else if out.metrics.formation_convergence_time.is_some() {
        Outcome::Converged
    } else {
        Outcome::Bounded
    }
}

/// A value as the result file writes it: integers and floats in Rust's shortest
/// round-trip form, strings bare (a comma or quote would break the CSV: refused).
pub fn cell(v: &toml::Value) -> String {
    match v {
        toml::Value::Integer(i) => i.to_string(),
        toml::Value::Float(f) => f.to_string(),
        toml::Value::Boolean(b) => b.to_string(),
        toml::Value::String(s) => s.replace([',', '"', '\n'], "_"),
        other => other.to_string().replace([',', '"', '\n'], "_"),
    }
}

fn opt(v: Option<f64>) -> String {
    v.map_or(String::new(), |x| x.to_string())
}

/// The result file's columns after `run` and the varied keys, in [`RunResult::line`]'s order.
pub const METRIC_COLUMNS: [&str; 8] = [
    "certified",
    "outcome",
    "convergence_time_s",
    "steady_state_error_m",
    "final_error_m",
    "max_error_m",
    "diverged_at_s",
    "refusal",
];

impl RunResult {
    /// The CSV header for a campaign's keys.
    pub fn header(keys: &[&str]) -> String {
        let cols: Vec<&str> = ["run"].into_iter().chain(keys.iter().copied()).chain(METRIC_COLUMNS).collect();
        cols.join(",")
    }

    /// One CSV line (no newline).
    pub fn line(&self) -> String {
        let mut cols = vec![self.run.to_string()];
        cols.extend(self.values.iter().map(cell));
        cols.push(self.certified.to_string());
        cols.push(self.outcome.name().into());
        cols.push(opt(self.convergence_time));
        cols.push(opt(self.steady_state_error));
        cols.push(opt(self.final_error));
        cols.push(self.max_error.to_string());
        cols.push(opt(self.diverged_at));
        cols.push(self.refusal.as_deref().map_or(String::new(), |k| cell(&toml::Value::String(k.into()))));
        cols.join(",")
    }
}

/// The result of a run from its output; `refusal` is the verdict's kind when the run's
/// parameter point is not certified (`None`: certified).
pub fn result(spec: &RunSpec, refusal: Option<&str>, out: &RunOutput) -> RunResult {
    let outcome = classify(out);
    let worst =
        |f: fn(&crate::metrics::FollowerMetrics) -> f64| out.metrics.followers.iter().map(f).fold(0.0f64, f64::max);
    let finished = outcome != Outcome::Diverged;
    RunResult {
        run: spec.run,
        values: spec.values.clone(),
        certified: refusal.is_none(),
        refusal: refusal.map(str::to_string),
        outcome,
        convergence_time: out.metrics.formation_convergence_time,
        steady_state_error: finished.then(|| worst(|m| m.steady_state_error)),
        final_error: finished.then(|| worst(|m| m.final_error)),
        max_error: worst(|m| m.max_error),
        diverged_at: out.diverged.map(|(_, t)| t),
    }
}

/// The agreement of certificate and simulation over a set of results: counts of
/// (certified, outcome).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Agreement {
    pub certified_converged: u64,
    pub certified_bounded: u64,
    pub certified_diverged: u64,
    pub uncertified_converged: u64,
    pub uncertified_bounded: u64,
    pub uncertified_diverged: u64,
}

impl Agreement {
    pub fn add(&mut self, r: &RunResult) {
        let slot = match (r.certified, r.outcome) {
            (true, Outcome::Converged) => &mut self.certified_converged,
            (true, Outcome::Bounded) => &mut self.certified_bounded,
            (true, Outcome::Diverged) => &mut self.certified_diverged,
            (false, Outcome::Converged) => &mut self.uncertified_converged,
            (false, Outcome::Bounded) => &mut self.uncertified_bounded,
            (false, Outcome::Diverged) => &mut self.uncertified_diverged,
        };
        *slot += 1;
    }

    /// Certified runs that did not converge: a soundness question to chase (docs).
    pub fn certified_not_converged(&self) -> u64 {
        self.certified_bounded + self.certified_diverged
    }

    pub fn markdown(&self) -> String {
        format!(
            "| | converged | bounded, not converged | diverged |\n| --- | --- | --- | --- |\n\
             | certified | {} | {} | {} |\n| not certified | {} | {} | {} |\n",
            self.certified_converged,
            self.certified_bounded,
            self.certified_diverged,
            self.uncertified_converged,
            self.uncertified_bounded,
            self.uncertified_diverged
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const FILE: &str = r#"
name = "t"
scenario = "paper.toml"
[set]
"run.duration" = 50.0
[vary]
"run.seed" = { range = [1, 3] }
"gains.alpha" = [0.01, 0.0273]
"gains.beta" = { linspace = [0.5, 1.0, 3] }
"#;

    #[test]
    fn runs_are_the_product_last_key_fastest() {
        let c = parse_campaign("c.toml", FILE).unwrap();
        assert_eq!(c.keys(), vec!["gains.alpha", "gains.beta", "run.seed"]);
        assert_eq!(c.runs(), 2 * 3 * 3);
        let s = c.spec(0).unwrap();
        assert_eq!(s.values, vec![toml::Value::Float(0.01), toml::Value::Float(0.5), toml::Value::Integer(1)]);
        let s = c.spec(4).unwrap();
        assert_eq!(s.values, vec![toml::Value::Float(0.01), toml::Value::Float(0.75), toml::Value::Integer(2)]);
        assert_eq!(c.spec(17).unwrap().values[0], toml::Value::Float(0.0273));
        assert!(c.spec(18).is_none());
    }

    #[test]
    fn uniform_draws_are_seeded_and_in_range() {
        let text = "name = \"u\"\nscenario = \"p.toml\"\n[vary]\n\"gains.alpha\" = { uniform = [0.01, 0.2], count = 50, seed = 9 }\n";
        let a = parse_campaign("c", text).unwrap();
        let b = parse_campaign("c", text).unwrap();
        assert_eq!(a, b);
        let v: Vec<f64> = a.vary[0].1.iter().map(|v| v.as_float().unwrap()).collect();
        assert!(v.iter().all(|x| (0.01..=0.2).contains(x)));
        assert!(v.windows(2).any(|w| w[0] != w[1]));
    }

    #[test]
    fn bad_campaigns_are_one_line_errors_naming_the_key() {
        let cases = [
            ("[vary]\n\"gains.alpha\" = []", "vary.gains.alpha"),
            ("[vary]\n\"run.seed\" = { range = [5, 1] }", "vary.run.seed"),
            ("[vary]\n\"gains.beta\" = { linspace = [0, 1, 0] }", "vary.gains.beta"),
            ("[vary]\n\"gains.beta\" = { uniform = [0, 1], count = 3 }", "vary.gains.beta"),
            ("[vary]\n\"gains.beta\" = 3", "vary.gains.beta"),
            ("[vary]\n\"run.seed\" = { range = [0, 999999] }\n\"gains.alpha\" = { range = [0, 19] }", "vary"),
            ("[outcome]\ndiverged_error = -1", "outcome.diverged_error"),
            ("controller = \"pid\"", "controller"),
            ("[set]\n\"run.seed\" = 1\n[vary]\n\"run.seed\" = [1, 2]", "run.seed"),
        ];
        for (extra, key) in cases {
            let text = format!("name = \"x\"\nscenario = \"p.toml\"\n{extra}\n");
            let e = parse_campaign("c.toml", &text).unwrap_err().to_string();
            assert!(e.contains(&format!("`{key}`")) && !e.contains('\n'), "{extra}: {e}");
        }
        let e = parse_campaign("c.toml", "name = \"x\"\nscenario = \"p\"\nbogus = 1\n").unwrap_err();
        assert!(matches!(e, CampaignError::Syntax { .. }), "{e}");
    }

    /// The line a text editor shows for `needle`: counted here by splitting on line
    /// feeds, independently of the parser's span arithmetic.
    fn editor_line(text: &str, needle: &str) -> usize {
        text.split('\n').position(|l| l.contains(needle)).expect("needle in text") + 1
    }

    #[test]
    fn a_bad_line_is_reported_where_an_editor_shows_it_in_campaign_and_scenario() {
        // A bad key at the start of a line (the case `lines()` counted one short) and a
        // bad value in the middle of one.
        let campaign = "name = \"x\"\nscenario = \"p\"\nbogus = 1\n";
        let broken_value = "name = \"x\"\n\nscenario = p\n";
        for (text, needle) in [(campaign, "bogus"), (broken_value, "scenario")] {
            match parse_campaign("c.toml", text).unwrap_err() {
                CampaignError::Syntax { line, .. } => assert_eq!(line, editor_line(text, needle), "{text:?}"),
                other => panic!("not a syntax error: {other}"),
            }
        }
        let scenario = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenarios/paper.toml"))
            .unwrap()
            .replacen("alpha", "bogus = 1\nalpha", 1);
        let vehicle = crate::scenario::vehicle_file_text(&crate::scenario::paper_hull());
        let vehicle = crate::scenario::parse_vehicle("v.toml", &vehicle).unwrap();
        match parse_scenario("s.toml", &scenario, vehicle).unwrap_err() {
            ScenarioError::Syntax { line, .. } => assert_eq!(line, editor_line(&scenario, "bogus")),
            other => panic!("not a syntax error: {other}"),
        }
    }

    #[test]
    fn dotted_keys_create_tables_and_refuse_non_tables() {
        let mut doc: toml::Table = toml::from_str("[gains]\nalpha = 1.0\n").unwrap();
        set_dotted(&mut doc, "gains.alpha", toml::Value::Float(2.0)).unwrap();
        set_dotted(&mut doc, "channel.delay.amplitude", toml::Value::Float(0.5)).unwrap();
        assert_eq!(doc["gains"]["alpha"].as_float(), Some(2.0));
        assert_eq!(doc["channel"]["delay"]["amplitude"].as_float(), Some(0.5));
        assert!(set_dotted(&mut doc, "gains.alpha.x", toml::Value::Float(1.0)).is_err());
        assert!(set_dotted(&mut doc, "gains..x", toml::Value::Float(1.0)).is_err());
    }
}
