//! formation-recorder: records every topic of a running formation into a rosbag2 bag
//! (MCAP storage), what `ros2 bag record -s mcap --use-sim-time <topics>` would write.
//!
//! It subscribes to the documented interface (docs/distributed.md) for the scenario's
//! vehicles, with a QoS each publisher matches and deep reader histories. It counts
//! every vehicle's telemetry steps: a run that ended complete while the bag lacks one
//! exits 7 (`exit::INCOMPLETE`) naming the topics and steps. With `--lockstep` it takes
//! part in the run (the channel's `--wait-for-recorder`): telemetry read reliably, and on
//! /formation/recorder/stored it says when every topic it records has a publisher, then
//! how many steps of every vehicle it holds; the channel never leads that by more than a
//! window, so no sample is lost at any load. It stops
//! once the channel has announced the end of the run (status END) and every per-step
//! topic (telemetry, link statistics) has delivered the last step — reliable samples can trail the END by
//! seconds while lost ones are repaired — or nothing more arrived for `--end-grace`
//! seconds after the END, or `--end-timeout` seconds after it at most; also on
//! SIGINT/SIGTERM, or when nothing arrived for `--idle-timeout` seconds after the run
//! started. Either way the bag is finished (index, summary, `metadata.yaml`).
//!
//! Write failures: SIGXFSZ is ignored, so a file-size limit (`ulimit -f`) makes writes
//! fail with EFBIG instead of killing the process. Under a file-size limit the recorder
//! stops before the file would no longer hold its summary and finishes the bag (readable,
//! the rest of the run not recorded). On any write error (EFBIG, ENOSPC, EIO) it stops
//! writing, writes `metadata.yaml` for the complete messages in the file and says so in
//! one `error:` line naming the file and the OS error; `formation-bag reindex` then
//! rebuilds the MCAP summary and index. Both exit with `bag::EXIT_WRITE_FAILED` (6).

use anyhow::Result;
use clap::Parser;
use formation_nodes::bag::{BagError, BagWriter, OfferedQos, TopicId, EXIT_WRITE_FAILED};
use formation_nodes::coverage::StepCoverage;
use formation_nodes::msg::{self, RosMessage};
use formation_nodes::ros::{self, log, RosNode, Waiter};
use formation_nodes::{exit, names};
use ros2_client::qos::{Durability, History, WhenFull};
use ros2_client::{ParameterValue, Publisher, QosProfile, Subscription};
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

const NODE: &str = "formation_recorder";

#[derive(Parser, Debug)]
#[command(version, about = "Record a running formation into a rosbag2 MCAP bag")]
struct Args {
    /// Scenario the formation runs (for the number of vehicles).
    #[arg(long)]
    scenario: PathBuf,
    /// Bag folder to create (holds <name>_0.mcap and metadata.yaml); must not exist.
    #[arg(long)]
    out: PathBuf,
    /// DDS domain (default: ROS_DOMAIN_ID, else 0).
    #[arg(long, allow_negative_numbers = true)]
    domain: Option<u16>,
    /// Stop when nothing arrived for this many seconds after the first message (> 0).
    #[arg(long, default_value_t = 60.0, value_parser = positive_seconds, allow_negative_numbers = true)]
    idle_timeout: f64,
    /// After the channel's END: stop when nothing arrived for this many seconds (the
    /// last telemetry and link statistics may still be on their way).
    #[arg(long, default_value_t = 2.0, value_parser = seconds, allow_negative_numbers = true)]
    end_grace: f64,
    /// After the channel's END: stop after this many seconds at most.
    #[arg(long, default_value_t = 60.0, value_parser = seconds, allow_negative_numbers = true)]
    end_timeout: f64,
    /// The run is batched (`--batch`): record /formation/acoustic/{rx,tx}_batch instead
    /// of every /auvN/acoustic/{rx,tx} (the topics the run uses, and no others).
    #[arg(long)]
    batch: bool,
    /// Take part in the lockstep (the channel runs with --wait-for-recorder): read the
    /// telemetry reliably, say on /formation/recorder/stored once every topic it records
    /// has a publisher, and then how many steps it holds of every vehicle; the run waits
    /// for it, so no sample is lost (docs/distributed.md, Recording).
    #[arg(long)]
    lockstep: bool,
    // `--lockstep-qos`: the offer of the run's lockstep topics (as given to every node);
    // `--spin-us`: this recorder's waits.
    #[command(flatten)]
    transport: formation_nodes::ros::LockstepArgs,
    #[command(flatten)]
    security: formation_nodes::ros::SecurityArgs,
    #[command(flatten)]
    launcher: formation_nodes::supervision::LauncherArgs,
}

/// The longest timeout a flag takes (about 11.6 days): longer ones are typos.
const MAX_SECONDS: f64 = 1e6;

/// A duration flag: finite seconds in [0, MAX_SECONDS].
fn seconds(text: &str) -> Result<f64, String> {
    let x: f64 = text.trim().parse().map_err(|_| format!("{text:?} is not a number of seconds"))?;
    if !x.is_finite() || !(0.0..=MAX_SECONDS).contains(&x) {
        return Err(format!("{text} is not a duration: give seconds from 0 to {MAX_SECONDS:e}"));
    }
    Ok(x)
}

/// A duration flag that must be > 0.
fn positive_seconds(text: &str) -> Result<f64, String> {
    match seconds(text)? {
        x if x > 0.0 => Ok(x),
        _ => Err(format!("{text} is not a duration > 0: give seconds from 0 (excluded) to {MAX_SECONDS:e}")),
    }
}

static STOP: AtomicBool = AtomicBool::new(false);

extern "C" fn on_signal(_: libc::c_int) {
    STOP.store(true, Ordering::SeqCst);
}

/// What the recorder learns about the run from what it records.
struct RunState {
    /// Latest simulation time seen (ns): the log time of unstamped messages.
    latest_ns: u64,
    ended: Option<Instant>,
    aborted: Option<String>,
    /// Steps held of every vehicle's telemetry (odometry, wrench, actuators).
    coverage: StepCoverage,
    control_period_ns: f64,
    /// The channel marked some vehicle absent (a paced run's dropout): its steps of
    /// that time are not in the run either.
    dropouts_seen: bool,
}

impl RunState {
    fn new(steps: u64, coverage_topics: Vec<String>, control_period: f64) -> Self {
        Self {
            latest_ns: 0,
            ended: None,
            aborted: None,
            coverage: StepCoverage::new(steps, coverage_topics),
            control_period_ns: control_period * 1e9,
            dropouts_seen: false,
        }
    }

    /// The step a stamp t_n = n T stands for.
    fn step_of(&self, t_ns: u64) -> u64 {
        (t_ns as f64 / self.control_period_ns).round() as u64
    }
}

/// One recorded topic, type-erased so the loop can drain them all alike.
trait Drain {
    /// Takes everything that arrived; returns how many messages it wrote.
    fn drain(&mut self, bag: &mut BagWriter, run: &mut RunState) -> Result<u64, BagError>;
    fn topic(&self) -> (&str, TopicId, u64);
    /// Whether this topic is published every step and still lacks a step (telemetry:
    /// any step of the run; link statistics: the last one).
    fn behind(&self, run: &RunState) -> bool;
}

struct Recorded<M: RosMessage + 'static> {
    name: String,
    subscription: Subscription<M>,
    topic: TopicId,
    /// Simulation time of the message (ns), if it carries one.
    stamp: fn(&M) -> Option<u64>,
    observe: fn(&M, &mut RunState),
    undecodable: u64,
    /// Published up to the last step (telemetry, link statistics): the recording waits
    /// until it has one stamped `last_step_ns` or later.
    per_step: bool,
    latest_ns: u64,
    last_step_ns: u64,
    /// Its index in `RunState::coverage` (every vehicle's telemetry).
    covered: Option<usize>,
}

impl<M: RosMessage + 'static> Drain for Recorded<M> {
    fn drain(&mut self, bag: &mut BagWriter, run: &mut RunState) -> Result<u64, BagError> {
        let mut n = 0;
        loop {
            match self.subscription.take() {
                Ok(Some((m, _))) => {
                    let t = (self.stamp)(&m).unwrap_or(run.latest_ns);
                    run.latest_ns = run.latest_ns.max(t);
                    (self.observe)(&m, run);
                    self.latest_ns = self.latest_ns.max(t);
                    bag.write(self.topic, t, &m)?;
                    if let Some(k) = self.covered {
                        let n = run.step_of(t);
                        run.coverage.mark(k, n);
                    }
                    n += 1;
                }
                Ok(None) => return Ok(n),
                // A sample that is not CDR of this type (someone else's garbage): the
                // middleware drops it; it cannot be stored under this schema.
                Err(_) => self.undecodable += 1,
            }
        }
    }
    fn topic(&self) -> (&str, TopicId, u64) {
        (&self.name, self.topic, self.undecodable)
    }
    fn behind(&self, run: &RunState) -> bool {
        match self.covered {
            Some(k) => !run.coverage.complete_topic(k),
            None => self.per_step && self.latest_ns < self.last_step_ns,
        }
    }
}

fn ignore<M>(_: &M, _: &mut RunState) {}

fn ns(t: &msg::Time) -> Option<u64> {
    Some(t.sec.max(0) as u64 * 1_000_000_000 + t.nanosec as u64)
}

fn main() -> ExitCode {
    // A file-size limit then makes write() fail with EFBIG, which the bag handles, instead
    // of killing the process with no word.
    // SAFETY: setting a signal's disposition before any thread exists.
    unsafe {
        libc::signal(libc::SIGXFSZ, libc::SIG_IGN);
    }
    let args = Args::parse();
    let me = format!("/{NODE}");
    if let Err(e) = args.launcher.arm({
        let me = me.clone();
        move |m: &str| log(&me, m)
    }) {
        log(&me.clone(), &format!("error: {e}"));
        return ExitCode::from(exit::BAD_INPUT);
    }
    match run(args, &me) {
        Ok(code) => ExitCode::from(code),
        Err(e) => {
            log(&me, &format!("error: {e:#}"));
            ExitCode::from(exit::of_error(&e))
        }
    }
}

/// Reader QoS: compatible with the publisher's offer, history deep enough that a busy
/// recorder does not overwrite samples before it takes them. High-rate topics are read
/// best effort even when offered reliable: reliable readers of the 400 Hz telemetry
/// stopped receiving for the rest of a loaded run (all five odometry streams at once,
/// at 598 s and at 832 s of 1000 in two runs; RustDDS), best effort only skips samples.
/// In a lockstep run that waits for the recorder (`--lockstep`) every topic is read
/// with its offer: the run never leads it by more than the writers' history, so it never
/// needs a sample a writer dropped.
fn reader_qos(offer: OfferedQos, high_rate: bool, lockstep: bool) -> QosProfile {
    let base = QosProfile::subscription_default().history(History::KeepLast { depth: 4096 });
    let base = if offer.reliable && (!high_rate || lockstep) {
        base.reliability_reliable(WhenFull::DEFAULT)
    } else {
        base.reliability_best_effort()
    };
    base.durability(if offer.transient_local { Durability::TransientLocal } else { Durability::Volatile })
}

struct Recorder {
    node: RosNode,
    bag: BagWriter,
    waiter: Waiter,
    topics: Vec<Box<dyn Drain>>,
    last_step_ns: u64,
    /// Names of the topics whose every step is checked, in `RunState::coverage` order.
    covered: Vec<String>,
    /// `--lockstep`: the topics that must have a publisher before it says it is ready.
    lockstep: bool,
    awaited_publishers: Vec<String>,
}

/// Whether the recorder waits, after END, for a topic's last step, and how it reads it.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Awaited {
    /// Not stepped (events, latched state, clock): recorded, not awaited.
    No,
    /// One message per step at a low rate: awaited, read with the offered reliability.
    PerStep,
    /// One message per control step (400 Hz unpaced): awaited, every step counted, read
    /// best effort unless `--lockstep` (see `reader_qos`).
    PerStepHighRate,
}

impl Recorder {
    fn add<M: RosMessage + 'static>(
        &mut self,
        name: &str,
        offer: OfferedQos,
        stamp: fn(&M) -> Option<u64>,
        observe: fn(&M, &mut RunState),
        awaited: Awaited,
    ) -> Result<()> {
        let high_rate = awaited == Awaited::PerStepHighRate;
        let covered = high_rate.then(|| {
            self.covered.push(name.to_string());
            self.covered.len() - 1
        });
        let mut subscription = self.node.subscription::<M>(name, reader_qos(offer, high_rate, self.lockstep))?;
        if awaited != Awaited::No {
            self.awaited_publishers.push(name.to_string());
        }
        self.waiter.register(&mut subscription, self.topics.len())?;
        let topic = self.bag.add_topic::<M>(name, offer)?;
        self.topics.push(Box::new(Recorded {
            name: name.into(),
            subscription,
            topic,
            stamp,
            observe,
            undecodable: 0,
            per_step: awaited != Awaited::No,
            latest_ns: 0,
            last_step_ns: self.last_step_ns,
            covered,
        }));
        Ok(())
    }
}

fn run(args: Args, me: &str) -> Result<u8> {
    let (scenario, domain, bag) = match check_arguments(&args, me) {
        Ok(x) => x,
        Err(code) => return Ok(code),
    };
    let vehicles = scenario.followers() + 1;
    let mut r = Recorder::new(&args, &scenario, domain, bag)?;
    if let Err(e) = r.add_run_topics(&scenario, &args) {
        // Schemas and channels go into the file as topics are added: a write can fail here.
        return match e.downcast::<BagError>() {
            Ok(stop) => Ok(bag_stopped(r.bag, stop, me, &RunState::new(0, Vec::new(), 1.0))),
            Err(e) => Err(e),
        };
    }

    // SAFETY: the handler only stores to an atomic, which is async-signal-safe.
    unsafe {
        libc::signal(libc::SIGINT, on_signal as *const () as libc::sighandler_t);
        libc::signal(libc::SIGTERM, on_signal as *const () as libc::sighandler_t);
    }
    log(me, &format!("recording {} topics of {vehicles} vehicles into {}", r.topics.len(), args.out.display()));
    // `--lockstep`: what it tells the channel (latched: a channel started later hears it).
    let stored = match args.lockstep {
        true => Some(r.node.publisher::<msg::Clock>(names::RECORDER_STORED, ros::recorder_stored_qos())?),
        false => None,
    };
    let mut telling = stored.map(|topic| Telling {
        topic,
        ready: false,
        told: None,
        steps: scenario.run.steps(),
        period: scenario.run.control_period,
    });
    let mut state = RunState::new(scenario.run.steps(), r.covered.clone(), scenario.run.control_period);
    let limits = Limits {
        idle: Duration::from_secs_f64(args.idle_timeout),
        idle_seconds: args.idle_timeout,
        grace: Duration::from_secs_f64(args.end_grace),
        end_timeout: Duration::from_secs_f64(args.end_timeout),
    };
    match r.record(&mut state, telling.as_mut(), limits, me) {
        Ok(why) => r.finish(&state, &why, me),
        Err(stop) => Ok(bag_stopped(r.bag, stop, me, &state)),
    }
}

/// The scenario, the domain and the new bag, before any DDS participant exists;
/// Err(exit code) after one line naming what is wrong.
fn check_arguments(args: &Args, me: &str) -> std::result::Result<(formation::scenario::Scenario, u16, BagWriter), u8> {
    let scenario = match formation_nodes::load_scenario(&args.scenario) {
        Ok(s) => s,
        Err(e) => {
            log(me, &format!("{e}"));
            return Err(exit::BAD_INPUT);
        }
    };
    let domain = match ros::domain_id(args.domain) {
        Ok(d) => d,
        Err(e) => {
            log(me, &format!("error: {e}"));
            return Err(exit::BAD_INPUT);
        }
    };
    match BagWriter::create(&args.out) {
        Ok(b) => Ok((scenario, domain, b)),
        Err(e) => {
            log(me, &format!("{e:#}"));
            Err(exit::BAD_INPUT)
        }
    }
}

/// When the recording stops (the flags of the same names).
#[derive(Clone, Copy)]
struct Limits {
    idle: Duration,
    /// `--idle-timeout` as given (s), for the line that names it.
    idle_seconds: f64,
    grace: Duration,
    end_timeout: Duration,
}

/// `--lockstep`: what the recorder tells the channel on /formation/recorder/stored —
/// once every topic it records has a publisher, how many steps of every vehicle it holds.
struct Telling {
    topic: Publisher<msg::Clock>,
    /// Every awaited topic has a publisher.
    ready: bool,
    /// The last prefix told, and when.
    told: Option<(u64, Instant)>,
    steps: u64,
    period: f64,
}

impl Telling {
    /// Tells the channel the steps held (`prefix`), when due.
    fn tell(&mut self, r: &Recorder, prefix: u64, now: Instant, me: &str) {
        if !self.ready {
            // Discovered writers (SEDP): a sample a writer sends before it matched this
            // reader is still in its transient-local history, and the run cannot lead by more.
            let missing: Vec<&String> =
                r.awaited_publishers.iter().filter(|t| r.node.node.publisher_count(t) == 0).collect();
            if missing.is_empty() {
                self.ready = true;
                log(me, "every topic it records has a publisher: the run may start");
            }
        }
        // Told every 16 steps, at the end, or 10 ms after a smaller gain: a few messages
        // a window (the channel's is 200 steps), not one a step.
        let k = prefix;
        let due = match self.told {
            None => true,
            Some((t, at)) => {
                k != t && (k >= t + 16 || k == self.steps || now.duration_since(at) >= Duration::from_millis(10))
            }
        };
        if self.ready && due {
            let clock = msg::Clock { clock: msg::Time::from_seconds(k as f64 * self.period) };
            if self.topic.publish(clock).is_ok() {
                self.told = Some((k, now));
            }
        }
    }

    /// How soon to wake to tell of a smaller gain than the last told, if one is waiting.
    fn wake(&self, prefix: u64, now: Instant) -> Option<Duration> {
        match self.told {
            Some((t, at)) if prefix != t => Some(Duration::from_millis(10).saturating_sub(now.duration_since(at))),
            _ => None,
        }
    }
}

impl Recorder {
    /// The recorder's node on `domain`, writing into `bag`, no topic yet.
    fn new(args: &Args, scenario: &formation::scenario::Scenario, domain: u16, bag: BagWriter) -> Result<Self> {
        let node = RosNode::new_secured(
            args.security.keystore(),
            domain,
            "/",
            NODE,
            &[
                ("scenario", ParameterValue::String(args.scenario.display().to_string())),
                ("out", ParameterValue::String(args.out.display().to_string())),
            ],
        )?;
        let last_step_ns =
            (scenario.run.steps().saturating_sub(1) as f64 * scenario.run.control_period * 1e9).round() as u64;
        Ok(Recorder {
            node,
            bag,
            waiter: Waiter::with(args.transport.waiter())?,
            topics: Vec::new(),
            last_step_ns,
            covered: Vec::new(),
            lockstep: args.lockstep,
            awaited_publishers: Vec::new(),
        })
    }

    /// Every topic of the run (docs/distributed.md, topics table), with the offers its
    /// publishers make.
    fn add_run_topics(&mut self, scenario: &formation::scenario::Scenario, args: &Args) -> Result<()> {
        let lockstep =
            OfferedQos { reliable: args.transport.lockstep_qos.is_reliable(), transient_local: false, depth: 32 };
        let telemetry = OfferedQos { reliable: true, transient_local: true, depth: ros::TELEMETRY_DEPTH as u32 };
        let latched = OfferedQos { reliable: true, transient_local: true, depth: 1 };
        let clock = OfferedQos { reliable: false, transient_local: false, depth: 1 };
        for id in 0..scenario.followers() + 1 {
            if !args.batch {
                self.add::<msg::AcousticPacket>(
                    &names::tx(id),
                    lockstep,
                    |m| ns(&m.header.stamp),
                    ignore,
                    Awaited::No,
                )?;
                let rx = names::rx(id);
                self.add::<msg::DeliveryList>(&rx, lockstep, |m| ns(&m.header.stamp), observe_list, Awaited::No)?;
            }
            let high = Awaited::PerStepHighRate;
            self.add::<msg::Odometry>(&names::odometry(id), telemetry, |m| ns(&m.header.stamp), ignore, high)?;
            self.add::<msg::WrenchStamped>(&names::wrench(id), telemetry, |m| ns(&m.header.stamp), ignore, high)?;
            self.add::<msg::ActuatorState>(&names::actuators(id), telemetry, |m| ns(&m.header.stamp), ignore, high)?;
        }
        // Batched lockstep (`--batch`): the same lists and packets, grouped per step.
        if args.batch {
            self.add::<msg::PacketBatch>(
                names::TX_BATCH,
                lockstep,
                |m| m.packets.first().and_then(|p| ns(&p.header.stamp)),
                ignore,
                Awaited::No,
            )?;
            self.add::<msg::DeliveryBatch>(
                names::RX_BATCH,
                lockstep,
                |m| m.lists.first().and_then(|l| ns(&l.header.stamp)),
                |m, run| m.lists.iter().for_each(|l| observe_list(l, run)),
                Awaited::No,
            )?;
        }
        // Gains are stamped with wall time (certified before the run): log them at the
        // simulation time they arrive.
        // One latched sample per law the lmi-tool certifies (it offers that depth).
        let certificates = OfferedQos { depth: scenario.run.controllers.len() as u32, ..latched };
        self.add::<msg::CertifiedGains>(names::CERTIFIED_GAINS, certificates, |_| None, ignore, Awaited::No)?;
        self.add::<msg::TopologyState>(names::TOPOLOGY, latched, |m| ns(&m.header.stamp), ignore, Awaited::No)?;
        // The channel's last statistics come after the last step: awaited like the telemetry,
        // but low-rate, so read reliably.
        let stats = names::LINK_STATISTICS;
        self.add::<msg::LinkStatistics>(stats, telemetry, |m| ns(&m.header.stamp), ignore, Awaited::PerStep)?;
        self.add::<msg::Clock>(names::CLOCK, clock, |m| ns(&m.clock), ignore, Awaited::No)?;
        Ok(())
    }

    /// Records until the run is over (or a signal, or silence): Ok(why it stopped), or
    /// Err when the bag takes no more messages.
    fn record(
        &mut self,
        state: &mut RunState,
        mut telling: Option<&mut Telling>,
        limits: Limits,
        me: &str,
    ) -> Result<String, BagError> {
        let mut last_message: Option<Instant> = None;
        loop {
            let mut took = 0;
            for t in self.topics.iter_mut() {
                took += t.drain(&mut self.bag, state)?;
            }
            let now = Instant::now();
            if took > 0 {
                self.waiter.progress();
                last_message = Some(now);
            }
            if let Some(t) = telling.as_deref_mut() {
                t.tell(self, state.coverage.prefix(), now, me);
            }
            if let Some(why) = self.stop(state, last_message, now, limits) {
                return Ok(why);
            }
            // Waiting to tell the channel of a smaller gain (above): wake for it.
            let wake = telling
                .as_deref()
                .and_then(|t| t.wake(state.coverage.prefix(), now))
                .unwrap_or(Duration::from_millis(50));
            self.waiter.idle(now + wake.max(Duration::from_millis(1)));
        }
    }

    /// Why the recording stops now, if it does.
    fn stop(&self, state: &RunState, last_message: Option<Instant>, now: Instant, limits: Limits) -> Option<String> {
        if STOP.load(Ordering::SeqCst) {
            return Some("stopped by a signal".to_string());
        }
        if let Some(t) = state.ended {
            if let Some(reason) = &state.aborted {
                if now.duration_since(t) >= limits.grace {
                    return Some(format!("the channel aborted the run ({reason})"));
                }
            } else {
                let behind: Vec<&str> = self.topics.iter().filter(|t| t.behind(state)).map(|t| t.topic().0).collect();
                let quiet = last_message.is_some_and(|m| now.duration_since(m) >= limits.grace);
                if behind.is_empty() {
                    return Some("the run ended and every per-step topic holds every step".to_string());
                }
                if quiet || now.duration_since(t) >= limits.end_timeout {
                    return Some(format!(
                        "the run ended; still without some step after {:.1} s: {}",
                        now.duration_since(t).as_secs_f64(),
                        behind.join(", ")
                    ));
                }
            }
        }
        if last_message.is_some_and(|t| now.duration_since(t) >= limits.idle) {
            return Some(format!("nothing arrived for {:.0} s", limits.idle_seconds));
        }
        None
    }

    /// Finishes the bag, says what it holds, and returns the exit code: a complete run
    /// whose bag lacks a step is exit 7.
    fn finish(self, state: &RunState, why: &str, me: &str) -> Result<u8> {
        let undecodable: Vec<String> = self
            .topics
            .iter()
            .filter(|t| t.topic().2 > 0)
            .map(|t| format!("{} on {}", t.topic().2, t.topic().0))
            .collect();
        let covered = match (state.ended, &state.aborted) {
            (Some(_), None) if state.coverage.complete() => format!(
                "; every step of every vehicle is in the bag ({} steps × {} telemetry topics)",
                state.coverage.steps(),
                self.covered.len()
            ),
            (Some(_), None) => {
                format!("; {} of {} steps incomplete", state.coverage.incomplete_steps(), state.coverage.steps())
            }
            _ => String::new(),
        };
        let summary = self.bag.finish()?;
        log(
            me,
            &format!(
                "done: {why}; {} messages on {} topics, simulation time {:.3}–{:.3} s, in {}{covered}",
                summary.messages,
                summary.topics.len(),
                summary.start_ns as f64 * 1e-9,
                summary.end_ns as f64 * 1e-9,
                summary.file.display(),
            ),
        );
        if !undecodable.is_empty() {
            log(me, &format!("samples that did not decode (not recorded): {}", undecodable.join(", ")));
        }
        // A complete run's bag must hold every step of every vehicle: anything less is not
        // the run, and says so (exit 7) instead of leaving `formation-bag export` to skip it.
        let incomplete = state.aborted.is_none() && state.ended.is_some() && !state.coverage.complete();
        if incomplete {
            log(
                me,
                &format!(
                    "error: the bag is incomplete: {}{}",
                    state.coverage.describe_missing(8),
                    if state.dropouts_seen {
                        " (the channel marked vehicles absent in this paced run: a dropped-out vehicle takes no steps until it rejoins)"
                    } else {
                        ""
                    }
                ),
            );
        }
        Ok(match (&state.aborted, state.ended) {
            (Some(_), _) => exit::ABORTED,
            _ if incomplete => exit::INCOMPLETE,
            _ => 0,
        })
    }
}

/// What a delivery list tells of the run: dropouts, its END or ABORT.
fn observe_list(m: &msg::DeliveryList, run: &mut RunState) {
    run.dropouts_seen |= !m.absent.is_empty();
    if m.status == msg::DeliveryList::STATUS_END && run.ended.is_none() {
        run.ended = Some(Instant::now());
    }
    if m.status == msg::DeliveryList::STATUS_ABORT && run.aborted.is_none() {
        run.aborted = Some(m.reason.clone());
        run.ended = Some(Instant::now());
    }
}

/// The bag took no more messages: finish what can be finished, say it in one `error:`
/// line (the launcher shows a node's last line), and return the exit code.
fn bag_stopped(bag: BagWriter, stop: BagError, me: &str, state: &RunState) -> u8 {
    let file = bag.file();
    let dir = file.parent().map(|d| d.display().to_string()).unwrap_or_default();
    let at = format!("after {} messages (simulation time {:.3} s)", bag.messages(), state.latest_ns as f64 * 1e-9);
    match stop {
        BagError::Full { .. } => {
            let line = match bag.finish() {
                Ok(s) => format!(
                    "error: {stop}: stopped recording {at}; the bag is finished and readable ({} messages, metadata.yaml written), the rest of the run is not in it",
                    s.messages
                ),
                Err(e) => format!("error: {stop}: stopped recording {at}; finishing the bag failed: {e:#}"),
            };
            log(me, &line);
            EXIT_WRITE_FAILED
        }
        BagError::Write { .. } => {
            let line = match bag.salvage() {
                Ok(r) => format!(
                    "error: {stop}; stopped recording {at}; the file holds {}; metadata.yaml written; `formation-bag reindex {dir}` rebuilds the MCAP summary and index (needs room for a {:.1} MB copy)",
                    r.describe(),
                    r.kept_bytes as f64 * 1e-6
                ),
                Err(e) => format!(
                    "error: {stop}; stopped recording {at}; metadata.yaml not written ({e:#}); `formation-bag reindex {dir}` recovers the complete messages"
                ),
            };
            log(me, &line);
            EXIT_WRITE_FAILED
        }
        BagError::Encode(_) => {
            log(me, &format!("error: {stop}"));
            if let Err(e) = bag.finish() {
                log(me, &format!("error: cannot finish the bag: {e:#}"));
            }
            exit::FAILURE
        }
    }
}
