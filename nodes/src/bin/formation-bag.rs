//! formation-bag: look into a recorded formation bag (rosbag2 folder, MCAP storage) and
//! turn it back into the run-folder layout `formation-figures` draws.
//!
//! `info BAG` lists topics, types and message counts (what `ros2 bag info` shows);
//! `export BAG --scenario FILE --out DIR` rebuilds every vehicle's step records from the
//! reliable telemetry (odometry + actuator state of each step, see
//! `convert::record_from_telemetry`), the topology in force from `/formation/topology`,
//! and writes `DIR/<controller>/auvN.csv`, `switches.csv`, `summary.md` (metrics over
//! every recorded step) and `DIR/<controller>/certificate.txt` (the recorded
//! `/formation/certified_gains` message of that law; summary.md says which certificate,
//! or that none was recorded for the law).
//! Export a pd and a baseline bag into the same DIR for the full figure set.
//! `reindex BAG` rebuilds a bag cut short (recorder killed, disk full, file-size limit):
//! every complete message record is kept, the MCAP file is rewritten with its summary and
//! index (the original moves aside to `<file>.broken`) and `metadata.yaml` is rewritten.
//! `foxglove BAG --scenario FILE --out FILE.mcap` writes a companion MCAP with the live
//! view's channels (`/live/scene`, `/live/tf`, `/live/metrics`, composed by the same
//! `live::scene` as `formation-live`), so Foxglove shows the 3-D view of a recording;
//! open it together with the bag (docs/live.md).

use anyhow::{anyhow, bail, Context as _, Result};
use clap::{Parser, Subcommand};
use formation::control::ControlLaw;
use formation::metrics::{summary_markdown, MetricsAccumulator};
use formation::record::{write_vehicle_csv, ChannelState};
use formation::sim::StepRecord;
use formation_nodes::bag::{self, mcap_file};
use formation_nodes::coverage::StepCoverage;
use formation_nodes::{convert, msg, names};
use std::collections::BTreeMap;
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

#[derive(Parser)]
#[command(name = "formation-bag", version, about = "Inspect a formation bag or export it for formation-figures")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Topics, types and message counts of a bag.
    Info { bag: PathBuf },
    /// Rebuild a bag cut short: keep every complete message, rewrite the MCAP file with
    /// summary and index (the original is kept as <file>.broken) and metadata.yaml.
    Reindex { bag: PathBuf },
    /// Rebuild the run folder (CSV per vehicle, switches, summary, certificate).
    Export {
        bag: PathBuf,
        /// Scenario the recorded run used (vehicle model, offsets, delay, metrics).
        #[arg(long)]
        scenario: PathBuf,
        /// Output run folder (formation-figures reads it).
        #[arg(long)]
        out: PathBuf,
        /// Controller the recorded followers ran (names the sub-folder).
        #[arg(long, default_value = "pd")]
        controller: ControlLaw,
        /// Export a bag that lacks some vehicle's step anyway, leaving those steps out
        /// (by default such a bag is refused: it is not the run).
        #[arg(long)]
        allow_incomplete: bool,
    },
    /// Write the live view's Foxglove channels (scene, transforms, metrics) of a recorded
    /// run into a companion MCAP file.
    Foxglove {
        bag: PathBuf,
        /// Scenario the recorded run used (offsets, topologies, delay, hull).
        #[arg(long)]
        scenario: PathBuf,
        /// MCAP file to write (must not exist).
        #[arg(long)]
        out: PathBuf,
        /// Frames per second of simulation time (0.1..=100).
        #[arg(long, default_value_t = 20.0, allow_negative_numbers = true)]
        frame_rate: f64,
    },
}

fn main() -> ExitCode {
    // Unix convention: a closed pipe (`formation-bag info BAG | head -1`) ends the
    // process quietly. Rust ignores SIGPIPE, so println! would panic on EPIPE instead.
    // SAFETY: restoring a signal's default disposition before any thread exists.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(2)
        }
    }
}

/// Reads the bag's MCAP file whole, or says it is cut short and how to repair it.
fn read_bag(bag: &Path) -> Result<(PathBuf, Vec<u8>)> {
    let file = mcap_file(bag)?;
    let bytes = std::fs::read(&file).with_context(|| format!("cannot read {}", file.display()))?;
    // Before the mcap crate's readers see it: they allocate what a record declares.
    if let Err(why) = bag::lengths_fit(&bytes) {
        bail!("{} is damaged ({why}): `formation-bag reindex {}` keeps what is intact", file.display(), bag.display());
    }
    if mcap::Summary::read(&bytes).is_err() || !bytes.ends_with(mcap::MAGIC) {
        let what = match bag::walk(&bytes) {
            Ok(w) => format!("{} recoverable", w.recovered(&file).describe()),
            Err(e) => format!("{e}"),
        };
        bail!(
            "{} is cut short (no summary or footer; {what}): `formation-bag reindex {}` rebuilds it",
            file.display(),
            bag.display()
        );
    }
    Ok((file, bytes))
}

fn decode<M: msg::RosMessage>(topic: &str, schema: &str, data: &[u8]) -> Result<M> {
    let (pkg, name) = M::TYPE;
    let want = format!("{pkg}/msg/{name}");
    if schema != want {
        bail!("{topic} holds {schema}, expected {want}: not a bag of this formation");
    }
    if data.len() < 4 || data[..2] != [0x00, 0x01] {
        bail!("{topic}: a message is not little-endian CDR (encapsulation header {:02x?})", &data[..data.len().min(4)]);
    }
    cdr_encoding::from_bytes::<M, byteorder::LittleEndian>(&data[4..])
        .map(|(m, _)| m)
        .map_err(|e| anyhow!("{topic}: a message does not decode as {want}: {e}"))
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Info { bag } => info(&bag),
        Command::Reindex { bag } => reindex(&bag),
        Command::Export { bag, scenario, out, controller, allow_incomplete } => {
            export(&bag, &scenario, &out, controller.name(), allow_incomplete)
        }
        Command::Foxglove { bag, scenario, out, frame_rate } => foxglove(&bag, &scenario, &out, frame_rate),
    }
}

fn info(bag: &Path) -> Result<()> {
    let (file, bytes) = read_bag(bag)?;
    let mut topics: BTreeMap<String, (String, u64, u64, u64)> = BTreeMap::new();
    for m in mcap::MessageStream::new(&bytes).with_context(|| format!("{} is not an MCAP file", file.display()))? {
        let m = m.with_context(|| format!("{} is damaged", file.display()))?;
        let ty = m.channel.schema.as_ref().map(|s| s.name.clone()).unwrap_or_default();
        let e = topics.entry(m.channel.topic.clone()).or_insert((ty, 0, u64::MAX, 0));
        e.1 += 1;
        e.2 = e.2.min(m.log_time);
        e.3 = e.3.max(m.log_time);
    }
    println!("{}: {} topics, {} messages", file.display(), topics.len(), topics.values().map(|t| t.1).sum::<u64>());
    println!("{:<30} {:<42} {:>9}  {:>9} … {:>9}", "topic", "type", "messages", "from (s)", "to (s)");
    for (topic, (ty, n, a, b)) in &topics {
        println!("{topic:<30} {ty:<42} {n:>9}  {:>9.3} … {:>9.3}", *a as f64 * 1e-9, *b as f64 * 1e-9);
    }
    Ok(())
}

fn reindex(bag: &Path) -> Result<()> {
    let r = bag::reindex(bag)?;
    let file = r.recovered.summary.file.display();
    match &r.broken {
        None => println!("formation-bag: {file} is intact ({}); metadata.yaml rewritten", r.recovered.describe()),
        Some(broken) => println!(
            "formation-bag: {file} rebuilt with summary and index: {}; the original is {}; metadata.yaml rewritten",
            r.recovered.describe(),
            broken.display()
        ),
    }
    Ok(())
}

fn export(bag: &Path, scenario_path: &Path, out: &Path, controller: &str, allow_incomplete: bool) -> Result<()> {
    let s = formation_nodes::load_scenario(scenario_path)?;
    let vehicles = s.followers() + 1;
    let steps = s.run.steps() as usize;
    let period = s.run.control_period;
    let (file, bytes) = read_bag(bag)?;
    let mut recorded = Recorded::read(&file, &bytes, vehicles, steps, period, controller)?;
    let coverage = recorded.check(&file, allow_incomplete)?;
    let run = rebuild(&s, &recorded);
    if run.missing == steps {
        bail!(
            "{}: no step has odometry and actuator state of every vehicle; is it a bag of {}?",
            file.display(),
            s.name
        );
    }
    let dir = out.join(controller);
    write_run_folder(&dir, &run, &recorded.topology, period)?;
    let missing = run.missing;
    let m = run.metrics.finish();
    let certificate = recorded.gains.take().map(|g| certificate_text(&g));
    let mut summary = summary_markdown(&s, &[(controller, &m, None)]);
    summary += &format!(
        "\nFrom the bag {} ({} steps of {steps} with telemetry of every vehicle).\n",
        file.display(),
        steps - missing
    );
    summary += &match &certificate {
        Some(text) => format!("\nCertificate of the {controller} law: {text}"),
        None => format!(
            "\nCertificate of the {controller} law: none recorded (the followers ran --allow-uncertified, or the lmi-tool did not certify this law)\n"
        ),
    };
    std::fs::write(dir.join("summary.md"), summary)?;
    if let Some(text) = &certificate {
        std::fs::write(dir.join("certificate.txt"), text)?;
    }
    if missing > 0 {
        eprintln!(
            "formation-bag: warning (--allow-incomplete): {}; those steps are left out",
            coverage.describe_missing(8)
        );
    }
    println!(
        "formation-bag: {}{} steps of {vehicles} vehicles from {} → {}/ (CSV every {} steps, summary.md){}",
        if missing == 0 { "every step of every vehicle is in the bag: " } else { "" },
        steps - missing,
        file.display(),
        dir.display(),
        s.run.record_every,
        if certificate.is_some() { ", certificate.txt" } else { "" }
    );
    Ok(())
}

/// What an export takes from a bag: every vehicle's odometry and actuator state by
/// step, the topology switches, and the certificate of the exported law.
struct Recorded {
    odometry: Vec<Vec<Option<msg::Odometry>>>,
    actuators: Vec<Vec<Option<msg::ActuatorState>>>,
    /// (step, mode) of every topology message, sorted and deduplicated by `check`.
    topology: Vec<(u64, u32)>,
    gains: Option<msg::CertifiedGains>,
    odometry_topics: Vec<String>,
    actuator_topics: Vec<String>,
}

impl Recorded {
    /// Reads the MCAP `bytes` of `file` for a formation of `vehicles` over `steps`.
    fn read(file: &Path, bytes: &[u8], vehicles: usize, steps: usize, period: f64, controller: &str) -> Result<Self> {
        let mut r = Recorded {
            odometry: vec![vec![None; steps]; vehicles],
            actuators: vec![vec![None; steps]; vehicles],
            topology: Vec::new(),
            gains: None,
            odometry_topics: (0..vehicles).map(names::odometry).collect(),
            actuator_topics: (0..vehicles).map(names::actuators).collect(),
        };
        for m in mcap::MessageStream::new(bytes).with_context(|| format!("{} is not an MCAP file", file.display()))? {
            let m = m.with_context(|| format!("{} is damaged", file.display()))?;
            let topic = m.channel.topic.as_str();
            let schema = m.channel.schema.as_ref().map(|s| s.name.as_str()).unwrap_or("");
            if let Some(id) = r.odometry_topics.iter().position(|t| t == topic) {
                let o: msg::Odometry = decode(topic, schema, &m.data)?;
                let n = (o.header.stamp.seconds() / period).round() as usize;
                if n < steps {
                    r.odometry[id][n] = Some(o);
                }
            } else if let Some(id) = r.actuator_topics.iter().position(|t| t == topic) {
                let a: msg::ActuatorState = decode(topic, schema, &m.data)?;
                let n = a.step as usize;
                if n < steps {
                    r.actuators[id][n] = Some(a);
                }
            } else if topic == names::TOPOLOGY {
                let t: msg::TopologyState = decode(topic, schema, &m.data)?;
                r.topology.push((t.step, t.mode));
            } else if topic == names::CERTIFIED_GAINS {
                // The certificate of the law these followers ran (one per law is published).
                let g: msg::CertifiedGains = decode(topic, schema, &m.data)?;
                if g.law == controller {
                    r.gains = Some(g);
                }
            }
        }
        Ok(r)
    }

    /// Every vehicle's odometry and actuator state of every step, or the bag is not the
    /// run (unless `allow_incomplete`); the topology from step 0. Returns which steps
    /// are held.
    fn check(&mut self, file: &Path, allow_incomplete: bool) -> Result<StepCoverage> {
        let (vehicles, steps) = (self.odometry.len(), self.odometry.first().map_or(0, Vec::len));
        let topics = self.odometry_topics.iter().chain(&self.actuator_topics).cloned();
        let mut coverage = StepCoverage::new(steps as u64, topics);
        for id in 0..vehicles {
            for n in 0..steps {
                if self.odometry[id][n].is_some() {
                    coverage.mark(id, n as u64);
                }
                if self.actuators[id][n].is_some() {
                    coverage.mark(vehicles + id, n as u64);
                }
            }
        }
        if !coverage.complete() && !allow_incomplete {
            bail!(
                "{}: the bag is incomplete, not the run: {}; export it anyway, without those steps, with --allow-incomplete",
                file.display(),
                coverage.describe_missing(8)
            );
        }
        self.topology.sort();
        self.topology.dedup();
        if self.topology.first().map(|t| t.0) != Some(0) {
            bail!(
                "{}: /formation/topology does not start at step 0; was the recorder started before the run?",
                file.display()
            );
        }
        Ok(coverage)
    }
}

/// The run rebuilt from a recording, as the in-process run keeps it.
struct Rebuilt {
    metrics: MetricsAccumulator,
    /// Every `record_every`-th step, per vehicle.
    rows: Vec<Vec<StepRecord>>,
    /// Formation errors of those steps, per follower.
    errors: Vec<Vec<f64>>,
    channel: Vec<ChannelState>,
    /// Steps without telemetry of every vehicle (left out).
    missing: usize,
}

/// Every step all vehicles reported in full; metrics over those, CSV rows every
/// record_every-th one, as the in-process run keeps them.
fn rebuild(s: &formation::scenario::Scenario, recorded: &Recorded) -> Rebuilt {
    let (odometry, actuators, topology) = (&recorded.odometry, &recorded.actuators, &recorded.topology);
    let vehicles = s.followers() + 1;
    let steps = s.run.steps() as usize;
    let period = s.run.control_period;
    let vehicle = formation::model::Vehicle::new(s.vehicle.clone());
    let mut run = Rebuilt {
        metrics: MetricsAccumulator::new(s),
        rows: vec![Vec::new(); vehicles],
        errors: vec![Vec::new(); vehicles - 1],
        channel: Vec::new(),
        missing: 0,
    };
    let mut active = 0usize;
    // The quaternion gives ψ in (−π, π]; the simulation's ψ is continuous (the helix
    // turns many times). Unwrap against the previous step (|Δψ| per step ≪ π).
    let mut last_psi: Vec<Option<f64>> = vec![None; vehicles];
    for n in 0..steps {
        let step: Option<Vec<StepRecord>> = (0..vehicles)
            .map(|id| match (&odometry[id][n], &actuators[id][n]) {
                (Some(o), Some(a)) => Some(convert::record_from_telemetry(&vehicle, period, o, a)),
                _ => None,
            })
            .collect();
        let Some(mut records) = step else {
            run.missing += 1;
            continue;
        };
        for (r, last) in records.iter_mut().zip(last_psi.iter_mut()) {
            if let Some(prev) = *last {
                r.eta[4] = prev + formation::wrap_angle(r.eta[4] - prev);
            }
            *last = Some(r.eta[4]);
        }
        let e = run.metrics.add(&records);
        if n as u64 % s.run.record_every == 0 {
            while active + 1 < topology.len() && topology[active + 1].0 <= n as u64 {
                active += 1;
            }
            let t = n as f64 * period;
            run.channel.push(ChannelState {
                active: convert::active_from_number(topology[active].1),
                delay: s.channel.delay.at(t),
            });
            for (id, r) in records.into_iter().enumerate() {
                run.rows[id].push(r);
            }
            for (k, x) in e.into_iter().enumerate() {
                run.errors[k].push(x);
            }
        }
    }
    run
}

/// auvN.csv of every vehicle and switches.csv into `dir` (created).
fn write_run_folder(dir: &Path, run: &Rebuilt, topology: &[(u64, u32)], period: f64) -> Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    for (id, records) in run.rows.iter().enumerate() {
        let path = dir.join(format!("auv{id}.csv"));
        let mut w = std::io::BufWriter::new(
            std::fs::File::create(&path).with_context(|| format!("cannot write {}", path.display()))?,
        );
        let e = if id == 0 { None } else { Some(run.errors[id - 1].as_slice()) };
        write_vehicle_csv(&mut w, records, &run.channel, e)?;
    }
    let mut w = std::io::BufWriter::new(std::fs::File::create(dir.join("switches.csv"))?);
    writeln!(w, "t,mode")?;
    for (step, mode) in topology {
        writeln!(w, "{:.6},{mode}", *step as f64 * period)?;
    }
    Ok(())
}

/// The recorded certificate in one line (certificate.txt, summary.md).
fn certificate_text(g: &msg::CertifiedGains) -> String {
    format!(
        "{} for the {} law with α = {}, β = {}, γ = {}: h_d = {} s, r = {}, {} modes of {}, variant {}, margin {:e}{}\n",
        if g.certified { "certified" } else { "NOT certified" },
        g.law,
        g.alpha,
        g.beta,
        g.gamma,
        g.h_d,
        if g.rate_bounded { g.r.to_string() } else { "unbounded".into() },
        g.modes,
        g.topology_set,
        g.variant,
        g.margin,
        if g.reason.is_empty() { String::new() } else { format!(" ({})", g.reason) }
    )
}

/// What the live view draws from a recording, in log-time order.
enum LiveInput {
    Pose(usize, Box<msg::Odometry>),
    Topology(msg::TopologyState),
}

impl LiveInput {
    /// Into the live state, checked as `formation-live` checks it.
    fn apply(
        &self,
        state: &mut formation_nodes::live::scene::LiveState,
        s: &formation::scenario::Scenario,
        bounds: &formation::validation::PhysicalBounds,
    ) {
        use formation_nodes::live::scene;
        let vehicles = s.vehicles();
        match self {
            LiveInput::Pose(id, o) => match scene::pose_from_odometry(*id, o, vehicles, bounds, s.run.control_period) {
                Ok(p) => state.pose(*id, p),
                Err(why) => state.refuse(why),
            },
            LiveInput::Topology(t) => {
                if let Some(t) = scene::TopologyView::from_msg(t, vehicles, s.topology.modes.len() as u32) {
                    state.topology(t);
                }
            }
        }
    }
}

/// Every odometry and topology message of the MCAP `bytes` of `file`, by log time.
fn live_inputs(file: &Path, bytes: &[u8], vehicles: usize) -> Result<Vec<(u64, LiveInput)>> {
    let odometry_topics: Vec<String> = (0..vehicles).map(names::odometry).collect();
    let mut inputs: Vec<(u64, LiveInput)> = Vec::new();
    for m in mcap::MessageStream::new(bytes).with_context(|| format!("{} is not an MCAP file", file.display()))? {
        let m = m.with_context(|| format!("{} is damaged", file.display()))?;
        let topic = m.channel.topic.as_str();
        let schema = m.channel.schema.as_ref().map(|s| s.name.as_str()).unwrap_or("");
        if let Some(id) = odometry_topics.iter().position(|t| t == topic) {
            inputs.push((m.log_time, LiveInput::Pose(id, Box::new(decode(topic, schema, &m.data)?))));
        } else if topic == names::TOPOLOGY {
            inputs.push((m.log_time, LiveInput::Topology(decode(topic, schema, &m.data)?)));
        }
    }
    inputs.sort_by_key(|(t, _)| *t);
    Ok(inputs)
}

/// The companion MCAP file's writer.
type Companion = mcap::Writer<std::io::BufWriter<std::fs::File>>;

/// The companion MCAP at `out` (a new file) with the live view's channels; their ids.
fn create_companion(out: &Path) -> Result<(Companion, BTreeMap<u32, u16>)> {
    let writer_file = std::fs::File::create_new(out).with_context(|| format!("cannot create {}", out.display()))?;
    let mut w = mcap::WriteOptions::new()
        .profile("")
        .library(concat!("auv-formation ", env!("CARGO_PKG_VERSION")))
        .compression(None)
        .create(std::io::BufWriter::new(writer_file))
        .with_context(|| format!("cannot write {}", out.display()))?;
    let mut ids = BTreeMap::new();
    for c in formation_nodes::live::channels() {
        let schema = w.add_schema(&c.schema_name, "jsonschema", c.schema.as_bytes())?;
        ids.insert(c.id, w.add_channel(schema, &c.topic, "json", &BTreeMap::new())?);
    }
    Ok((w, ids))
}

/// The live view of a recording: odometry and topology in log-time order through
/// `live::scene` (the checks and the composition of `formation-live`), one frame per
/// 1/`frame_rate` s of simulation time, at a step every vehicle has reported.
fn foxglove(bag: &Path, scenario_path: &Path, out: &Path, frame_rate: f64) -> Result<()> {
    use formation_nodes::live::{self, scene};
    if !(frame_rate.is_finite() && (0.1..=100.0).contains(&frame_rate)) {
        bail!(
            "--frame-rate {frame_rate} is not a frame rate: give frames per second of simulation time from 0.1 to 100"
        );
    }
    if out.exists() {
        bail!("{} exists; give a new file to --out", out.display());
    }
    let s = formation_nodes::load_scenario(scenario_path)?;
    let vehicles = s.vehicles();
    let bounds = formation::validation::PhysicalBounds::for_scenario(&s);
    let (file, bytes) = read_bag(bag)?;
    let inputs = live_inputs(&file, &bytes, vehicles)?;
    let mut state = scene::LiveState::for_scenario(&s, scene::Style::default());
    let (mut w, ids) = create_companion(out)?;
    let step = 1.0 / frame_rate;
    let mut next = 0.0;
    let mut last_step: Option<u64> = None;
    let (mut frames, mut sequence) = (0u64, 0u32);
    for (_, input) in &inputs {
        input.apply(&mut state, &s, &bounds);
        let Some(snap) = state.snapshot() else { continue };
        // A frame once every vehicle has reported the step (all vehicles seen), one per step
        // at most.
        let new = last_step.is_none_or(|l| snap.step > l);
        if !new || !snap.same_step || snap.poses.iter().any(|p| p.is_none()) || snap.time + 1e-9 < next {
            continue;
        }
        last_step = Some(snap.step);
        for (channel, t, payload) in live::frame(&state) {
            sequence += 1;
            let header =
                mcap::records::MessageHeader { channel_id: ids[&channel], sequence, log_time: t, publish_time: t };
            w.write_to_known_channel(&header, &payload)?;
        }
        frames += 1;
        next = (snap.time / step + 1e-9).floor() * step + step;
    }
    w.finish().with_context(|| format!("cannot finish {}", out.display()))?;
    let refused: u64 = state.refused.iter().sum();
    println!(
        "formation-bag: {frames} frames of the live view ({} channels) in {}; {refused} odometry samples refused",
        ids.len(),
        out.display()
    );
    if frames == 0 {
        // An empty companion would block the rerun ("exists"): take it away.
        let _ = std::fs::remove_file(out);
        bail!("{} has no odometry of all {vehicles} vehicles at one step: nothing to draw", bag.display());
    }
    Ok(())
}
