//! `formation-sim`: runs a scenario in one process (the reference the distributed run
//! must reproduce), writes the time series and prints the summary.

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use formation::control::ControlLaw;
use formation::record::ChannelState;
use formation::scenario::Scenario;
use formation::sim::{run_into, RecordSink, RunOptions, RunOutput, StepRecord};
use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

#[path = "../campaign_runner.rs"]
mod campaign_runner;

#[derive(Parser)]
#[command(name = "formation-sim", version, about = "Run an AUV formation scenario in one process")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run a scenario with each controller it lists; write CSV time series and a summary.
    Run {
        /// Scenario file.
        #[arg(default_value = "scenarios/paper.toml")]
        scenario: PathBuf,
        /// Run folder for the output (created).
        #[arg(long, default_value = "runs/latest")]
        out: PathBuf,
        /// Run only this follower law instead of the scenario's list.
        #[arg(long)]
        controller: Option<ControlLaw>,
        /// Print the summary as JSON on stdout instead of a table.
        #[arg(long)]
        json: bool,
        /// Also certify each law's closed loop (every phase of the run, as lmi-tool certify
        /// --scenario) and say in summary.json and summary.md whether it is certified.
        #[arg(long)]
        certify: bool,
    },
    /// Run a campaign: many in-process runs of a base scenario with parameters varied
    /// (docs/campaigns.md). Resumable: the same command continues a stopped campaign.
    Campaign {
        /// Campaign file (TOML).
        file: PathBuf,
        /// Folder of the result file(s) and summary (created).
        #[arg(long, default_value = "runs/campaign")]
        out: PathBuf,
        /// Run only the runs whose number is i modulo n, into results-i-of-n.csv.
        #[arg(long, value_parser = campaign_runner::Shard::parse, default_value = "0/1")]
        shard: campaign_runner::Shard,
        /// Worker threads (default: every core).
        #[arg(long)]
        threads: Option<usize>,
        /// Stop after this many new runs (continue with the same command).
        #[arg(long)]
        max_runs: Option<u64>,
    },
    /// Join the shard result files of one campaign into one file, sorted by run.
    CampaignMerge {
        /// Shard result files (results-*-of-*.csv).
        inputs: Vec<PathBuf>,
        /// Merged result file.
        #[arg(long)]
        out: PathBuf,
    },
    /// Validate a scenario file and say what it holds.
    Check {
        scenario: PathBuf,
        /// Print only the follower laws of its run.controllers, one a line (for scripts).
        #[arg(long)]
        laws: bool,
    },
    /// Show the vehicle coefficients derived from a vehicle file's [hull]; with --write,
    /// (re)write its [derived] section (creates the paper vehicle if the file is missing).
    Vehicle {
        #[arg(default_value = "scenarios/vehicles/paper-auv.toml")]
        file: PathBuf,
        #[arg(long)]
        write: bool,
    },
}

/// Gives SIGPIPE back its default disposition, which Rust's runtime sets to "ignore":
/// then output piped into a reader that closes early (`| head -1`) ends the program
/// quietly by the signal, as for any Unix filter, instead of a panic in `println!`.
fn restore_default_sigpipe() {
    #[cfg(unix)]
    // SAFETY: called first thing in main, before any thread exists; SIG_DFL is a valid
    // disposition for SIGPIPE.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}

fn main() -> ExitCode {
    restore_default_sigpipe();
    match run_cli(Cli::parse()) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(2)
        }
    }
}

fn run_cli(cli: Cli) -> Result<ExitCode> {
    match cli.command {
        Command::Campaign { file, out, shard, threads, max_runs } => {
            let threads = threads.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
            let args = campaign_runner::CampaignArgs { file, out, shard, threads, max_runs };
            Ok(ExitCode::from(campaign_runner::run_campaign(&args)?))
        }
        Command::CampaignMerge { inputs, out } => {
            campaign_runner::merge(&inputs, &out)?;
            Ok(ExitCode::SUCCESS)
        }
        Command::Run { scenario, out, controller, json, certify } => run(&scenario, &out, controller, json, certify),
        Command::Check { scenario, laws } => check(&scenario, laws),
        Command::Vehicle { file, write } => vehicle(&file, write),
    }
}

/// `run`: the scenario with each of its laws (or `controller`), the time series of each
/// into `out/<law>/`, the summary into `out/` and on stdout.
fn run(scenario: &Path, out: &Path, controller: Option<ControlLaw>, json: bool, certify: bool) -> Result<ExitCode> {
    let s = formation::files::load_scenario(scenario)?;
    let kinds = controller.map(|k| vec![k]).unwrap_or_else(|| s.run.controllers.clone());
    std::fs::create_dir_all(out).with_context(|| format!("cannot create run folder {}", out.display()))?;
    let mut outputs = Vec::new();
    for kind in kinds {
        outputs.push(run_law(scenario, &s, kind, out)?);
    }
    // The in-process run steps with the scenario's gains; no certificate gates it.
    let certificates: Vec<Certificate> = outputs
        .iter()
        .map(|(o, _)| match certify {
            false => Certificate::NotChecked,
            true => Certificate::Checked(campaign_runner::verdict(&s, o.kind)),
        })
        .collect();
    let summary = summary_json(&s, &outputs, &certificates);
    std::fs::write(out.join("summary.json"), serde_json::to_string_pretty(&summary)?)?;
    let table = summary_table(&s, &outputs, &certificates);
    std::fs::write(out.join("summary.md"), &table)?;
    if json {
        println!("{}", serde_json::to_string_pretty(&summary)?);
    } else {
        print!("{table}");
        println!("\nTime series and summary in {}/", out.display());
    }
    Ok(ExitCode::SUCCESS)
}

/// One law's run: its time series streamed into `out/<law>/` (removed if it diverged:
/// an error), then the run folder's other files. Returns the output and the wall time.
fn run_law(scenario: &Path, s: &Scenario, kind: ControlLaw, out: &Path) -> Result<(RunOutput, f64)> {
    let started = std::time::Instant::now();
    // The rows go to their CSV files as the run makes them: the run's memory
    // does not grow with its length (docs/model.md, Scenario limits).
    let dir = out.join(kind.name());
    let mut sink = CsvSink::create(&dir, s)?;
    let output = run_into(s, kind, RunOptions::default(), &mut sink, progress_printer(s, kind))
        .with_context(|| format!("cannot write the time series in {}", dir.display()))?;
    let written = sink.finish().with_context(|| format!("cannot write the time series in {}", dir.display()));
    let wall = started.elapsed().as_secs_f64();
    if let Some((id, t)) = output.diverged {
        // No partial time series of a diverged run is left behind.
        for path in written? {
            let _ = std::fs::remove_file(path);
        }
        anyhow::bail!(
            "{}: vehicle {id}'s state stopped being finite at t = {t} s under the {} law: the integration diverged; reduce run.integration_step or check the vehicle file",
            scenario.display(),
            kind.name()
        );
    }
    written?;
    write_run(out, s, &output)?;
    Ok((output, wall))
}

/// summary.md: the metrics table, each law's certificate, the modem link statistics.
fn summary_table(s: &Scenario, outputs: &[(RunOutput, f64)], certificates: &[Certificate]) -> String {
    let rows: Vec<_> = outputs.iter().map(|(o, wall)| (o.kind.name(), &o.metrics, Some(*wall))).collect();
    let mut table = formation::metrics::summary_markdown(s, &rows);
    table.push_str("\nCertificates (each law's own closed loop):\n\n");
    for ((o, _), c) in outputs.iter().zip(certificates) {
        table.push_str(&format!("- {} law: {}\n", o.kind, c.describe(o.kind)));
    }
    for (o, _) in outputs {
        if let Some(stats) = &o.link_stats {
            table.push_str(&format!(
                "\nModem link statistics, {} law (frames per listening link; frames.csv has each one):\n\n",
                o.kind.name()
            ));
            table.push_str(&formation::modem::stats_markdown(stats));
        }
    }
    table
}

/// `check`: validates a scenario and says what it holds (`laws`: only its laws).
fn check(scenario: &Path, laws: bool) -> Result<ExitCode> {
    let s = formation::files::load_scenario(scenario)?;
    if laws {
        s.run.controllers.iter().for_each(|law| println!("{law}"));
        return Ok(ExitCode::SUCCESS);
    }
    println!(
        "{}: ok — {} followers, {} topology modes, {} steps of {} s, controllers {:?}",
        scenario.display(),
        s.followers(),
        s.topology.modes.len(),
        s.run.steps(),
        s.run.control_period,
        s.run.controllers.iter().map(|k| k.name()).collect::<Vec<_>>()
    );
    print!("{}", topology_and_offsets(&s));
    if let Some(m) = s.modem() {
        println!(
            "modem channel: {:?}; frame {} B = {:.3} s ({} s preamble + {} bit/s); cycle {} s; c = {} m/s, range {} m\n\
             epoch delay: the samples of one cycle are used over the next, so {} s ≤ τ < {} s (slope 1); certificate bound h_d = {} s",
            m.mac,
            m.frame_bytes,
            m.frame_duration(),
            m.preamble,
            m.bit_rate,
            m.cycle(),
            m.sound_speed,
            m.max_range,
            m.cycle(),
            2.0 * m.cycle(),
            s.channel.max_effective_delay()
        );
    }
    Ok(ExitCode::SUCCESS)
}

/// `vehicle`: the coefficients derived from a vehicle file's [hull] (`write`: into it).
fn vehicle(file: &Path, write: bool) -> Result<ExitCode> {
    let hull = if file.exists() {
        let text = std::fs::read_to_string(file)?;
        let table: toml_hull::HullOnly =
            toml_hull::parse(&text).with_context(|| format!("{}: [hull]", file.display()))?;
        table.hull
    } else if write {
        formation::scenario::paper_hull()
    } else {
        anyhow::bail!("{} does not exist; pass --write to create the paper vehicle there", file.display());
    };
    let text = formation::scenario::vehicle_file_text(&hull);
    if write {
        std::fs::write(file, &text)?;
        eprintln!("wrote {}", file.display());
    } else {
        print!("{text}");
    }
    Ok(ExitCode::SUCCESS)
}

/// What `check` shows beyond the first line, so that a generated scenario can be read:
/// each mode's links, the union, and each follower's offset and depth in the union (the
/// steady-state lag grows with it, docs/model.md).
fn topology_and_offsets(s: &Scenario) -> String {
    use std::fmt::Write as _;
    let links = |t: &formation::topology::Topology| {
        t.links
            .iter()
            .map(|l| {
                if l.weight == 1.0 {
                    format!("{}→{}", l.from, l.to)
                } else {
                    format!("{}→{} ({})", l.from, l.to, l.weight)
                }
            })
            .collect::<Vec<_>>()
            .join(" ")
    };
    let mut out = String::from("topology modes (links from→to, weight if not 1):\n");
    for (k, mode) in s.topology.modes.iter().enumerate() {
        let _ = writeln!(out, "  G{}: {}", k + 1, links(mode));
    }
    let _ = writeln!(out, "  union G (from {} s): {} links", s.switching_ends, s.topology.union.links.len());
    let _ =
        writeln!(out, "followers (offset north, east, down from the leader; links on the shortest path from it in G):");
    let hops = s.topology.union.hops_from_leader();
    for (id, d) in s.offsets.iter().enumerate().skip(1) {
        let depth = match hops[id] {
            Some(1) => "1 hop".to_string(),
            Some(h) => format!("{h} hops"),
            None => "unreached".to_string(),
        };
        let _ = writeln!(out, "  {id}: ({}, {}, {}) m, {depth}", d[0], d[1], d[2]);
    }
    out
}

/// Reads only the [hull] of a vehicle file (its [derived] may be stale: that is why one
/// regenerates it).
mod toml_hull {
    #[derive(serde::Deserialize)]
    pub struct HullOnly {
        pub hull: formation::model::HullSpec,
    }
    pub fn parse(text: &str) -> anyhow::Result<HullOnly> {
        #[derive(serde::Deserialize)]
        struct Any {
            hull: formation::model::HullSpec,
            #[allow(dead_code)]
            derived: Option<serde::de::IgnoredAny>,
        }
        let a: Any = formation_toml(text)?;
        Ok(HullOnly { hull: a.hull })
    }
    fn formation_toml<T: serde::de::DeserializeOwned>(text: &str) -> anyhow::Result<T> {
        formation::scenario::from_toml(text).map_err(|e| anyhow::anyhow!(e))
    }
}

/// Wall time of one unit of [`Scenario::work`] (about one RK4 substep of one vehicle),
/// measured with the dev profile on the project's 2-core machine (docs/model.md,
/// Scenario limits; a release build is about 3× faster): only for the estimate a long
/// run prints.
const SECONDS_PER_WORK_UNIT: f64 = 1.1e-6;
/// Runs estimated longer than this say so and report progress on stderr even when it
/// is not a terminal (a log file); shorter ones stay silent there.
const LONG_RUN_SECONDS: f64 = 30.0;
/// Interval of the progress lines of a long run when stderr is not a terminal.
const PROGRESS_INTERVAL: std::time::Duration = std::time::Duration::from_secs(10);

/// Progress on stderr: a live percentage on a terminal; for a long run also a line that
/// says so at the start and one every [`PROGRESS_INTERVAL`] in a log.
fn progress_printer(s: &Scenario, kind: ControlLaw) -> impl FnMut(u64, u64) {
    let tty = std::io::stderr().is_terminal();
    let estimate = s.work() as f64 * SECONDS_PER_WORK_UNIT;
    let long = estimate > LONG_RUN_SECONDS;
    if long {
        eprintln!(
            "formation-sim: {}: {} steps × {} vehicles, a long run: about {:.0} min (debug build; a third of that in release)",
            kind.name(),
            s.run.steps(),
            s.vehicles(),
            (estimate / 60.0).ceil()
        );
    }
    let mut last_line = std::time::Instant::now();
    move |n, total| {
        let percent = 100.0 * n as f64 / total as f64;
        if tty {
            eprint!("\r{:>8}: {percent:5.1} %", kind.name());
            if n == total {
                eprintln!();
            }
            let _ = std::io::stderr().flush();
        } else if long && (last_line.elapsed() >= PROGRESS_INTERVAL || n == total) {
            eprintln!("formation-sim: {}: step {n} of {total} ({percent:.1} %)", kind.name());
            last_line = std::time::Instant::now();
        }
    }
}

type CsvFile = std::io::BufWriter<std::fs::File>;

/// The run's time series written as the run makes them: one auvN.csv per vehicle and,
/// for the modem channel, frames.csv (the same bytes `write_vehicle_csv` writes from
/// memory: one row writer for both).
struct CsvSink {
    vehicles: Vec<CsvFile>,
    /// frames.csv, with the frame duration and the cycle (for its derived columns).
    frames: Option<(CsvFile, f64, f64)>,
    paths: Vec<PathBuf>,
}

impl CsvSink {
    fn create(dir: &Path, s: &Scenario) -> Result<Self> {
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
        let mut paths = Vec::new();
        let mut open = |name: String| -> Result<CsvFile> {
            let path = dir.join(name);
            let f = std::fs::File::create(&path).with_context(|| format!("cannot write {}", path.display()))?;
            paths.push(path);
            Ok(std::io::BufWriter::new(f))
        };
        let mut vehicles = Vec::with_capacity(s.vehicles());
        for id in 0..s.vehicles() {
            let mut w = open(format!("auv{id}.csv"))?;
            formation::record::write_vehicle_header(&mut w)?;
            vehicles.push(w);
        }
        // Exactly when the run has a modem channel (`AcousticChannel::for_scenario`).
        let frames = match (s.modem(), s.channel.cycle_steps()) {
            (Some(m), Some(_)) => {
                let mut w = open("frames.csv".into())?;
                // received_at: the end of the frame's arrival (+ the frame duration F).
                // used_from, used_to: when the law uses the cycle's samples (the next cycle).
                writeln!(w, "cycle,from,to,sent_at,arrives_at,received_at,distance,fate,used_from,used_to")?;
                Some((w, m.frame_duration(), m.cycle()))
            }
            _ => None,
        };
        Ok(CsvSink { vehicles, frames, paths })
    }

    /// Flushes every file; the paths written.
    fn finish(self) -> std::io::Result<Vec<PathBuf>> {
        for w in self.vehicles.into_iter().chain(self.frames.map(|(w, _, _)| w)) {
            w.into_inner().map_err(|e| e.into_error())?;
        }
        Ok(self.paths)
    }
}

impl RecordSink for CsvSink {
    type Error = std::io::Error;

    fn step(&mut self, records: &[StepRecord], channel: ChannelState, errors: &[f64]) -> std::io::Result<()> {
        for (id, (w, r)) in self.vehicles.iter_mut().zip(records).enumerate() {
            let error = if id == 0 { None } else { Some(errors[id - 1]) };
            formation::record::write_vehicle_row(w, r, channel, error)?;
        }
        Ok(())
    }

    fn frames(&mut self, frames: &[formation::modem::Frame]) -> std::io::Result<()> {
        let Some((w, frame, cycle)) = &mut self.frames else { return Ok(()) };
        for f in frames {
            writeln!(
                w,
                "{},{},{},{},{},{},{},{},{},{}",
                f.cycle,
                f.from,
                f.to,
                f.sent_at,
                f.arrives_at,
                f.arrives_at + *frame,
                f.distance,
                f.fate.name(),
                (f.cycle + 1) as f64 * *cycle,
                (f.cycle + 2) as f64 * *cycle
            )?;
        }
        Ok(())
    }
}

/// What is left to write once the time series are on disk ([`CsvSink`]): the switches
/// and the modem's link statistics.
fn write_run(out: &Path, s: &Scenario, o: &RunOutput) -> Result<()> {
    let dir = out.join(o.kind.name());
    std::fs::create_dir_all(&dir)?;
    let mut w = std::io::BufWriter::new(std::fs::File::create(dir.join("switches.csv"))?);
    writeln!(w, "t,mode")?;
    for (t, m) in &o.switches {
        writeln!(w, "{t:.6},{}", m + 1)?;
    }
    writeln!(w, "{:.6},0", s.switching_ends)?;
    if let Some(stats) = &o.link_stats {
        let mut w = std::io::BufWriter::new(std::fs::File::create(dir.join("link_statistics.csv"))?);
        writeln!(w, "from,to,sent,delivered,range,half_duplex,collision,late,noise,burst")?;
        for l in stats {
            writeln!(
                w,
                "{},{},{},{},{},{},{},{},{},{}",
                l.from, l.to, l.sent, l.delivered, l.out_of_range, l.half_duplex, l.collision, l.late, l.noise, l.burst
            )?;
        }
    }
    Ok(())
}

/// What `formation-sim run` says of a law's certificate.
enum Certificate {
    /// Without `--certify`.
    NotChecked,
    /// With `--certify`: the verdict on the run (`certify::scenario::run_verdict`).
    Checked(certify::RunVerdict),
}

impl Certificate {
    fn describe(&self, law: ControlLaw) -> String {
        match self {
            Certificate::NotChecked => "not checked (in-process run; pass --certify)".into(),
            Certificate::Checked(certify::RunVerdict::Certified) => {
                format!("certified for the {law} law (every phase of the run)")
            }
            Certificate::Checked(certify::RunVerdict::NotCertified(why)) => {
                format!("NOT certified for the {law} law: {why}")
            }
        }
    }

    /// `{"law", "verdict": "not_checked"}`, or the verdict as data (`certify::verdict`)
    /// with the law beside it.
    fn json(&self, law: ControlLaw) -> serde_json::Value {
        let mut v = match self {
            Certificate::NotChecked => serde_json::json!({ "verdict": "not_checked" }),
            Certificate::Checked(v) => serde_json::to_value(v).unwrap_or_default(),
        };
        v["law"] = serde_json::json!(law);
        v
    }
}

fn summary_json(s: &Scenario, outputs: &[(RunOutput, f64)], certificates: &[Certificate]) -> serde_json::Value {
    serde_json::json!({
        "scenario": s.name,
        "gains": s.gains,
        "steps": s.run.steps(),
        "controllers": outputs.iter().zip(certificates).map(|((o, wall), c)| serde_json::json!({
            "controller": o.kind.name(),
            "law": o.kind,
            "certificate": c.json(o.kind),
            "wall_seconds": wall,
            "metrics": o.metrics,
            "link_statistics": o.link_stats,
        })).collect::<Vec<_>>(),
    })
}
