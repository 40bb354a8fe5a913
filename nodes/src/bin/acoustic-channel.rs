//! `acoustic-channel`: the acoustic medium between the vehicles, and the lockstep's
//! clock. For every control step n it hands each vehicle exactly what
//! `AcousticChannel::deliveries_to(n, receiver, topology_at(t_n))` gives — possibly
//! nothing, still sent: it is the "go" for step n — and sends step n + 1 only once
//! every vehicle's packet n has arrived (docs/distributed.md).
//!
//! Publishes the topology in force (latched) on change, per-link delivery counts
//! periodically, and `/clock` (rosgraph_msgs/Clock). Rejects and counts bad packets.

use anyhow::{Context as _, Result};
use clap::Parser;
use formation::scenario::Scenario;
use formation_nodes::channel_node::{ChannelNode, ChannelOutcome, ChannelTimes};
use formation_nodes::link::{Poll, TimedChannelLink, WallClock};
use formation_nodes::lockstep::Reject;
use formation_nodes::ros::links::DdsChannelLink;
use formation_nodes::ros::{self, log, RosNode, Waiter};
use formation_nodes::{exit, names, percentile};
use ros2_client::ParameterValue;
use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;
use std::time::Duration;

/// The acoustic channel node of a distributed formation run.
#[derive(Parser, Debug)]
#[command(name = "acoustic-channel", version)]
struct Args {
    /// Scenario file (TOML), the same every node of the formation reads.
    #[arg(long)]
    scenario: PathBuf,
    /// DDS domain (default: ROS_DOMAIN_ID, else 0).
    #[arg(long, allow_negative_numbers = true)]
    domain: Option<u16>,
    /// Folder for formation_errors.csv (created if missing).
    #[arg(long)]
    run_dir: Option<PathBuf>,
    /// Seconds to wait for a vehicle's packet before the run is aborted and the
    /// missing vehicle named.
    #[arg(long, default_value_t = 30.0, allow_negative_numbers = true)]
    timeout: f64,
    /// Seconds to wait for every vehicle's first packet (start-up: discovery, followers
    /// waiting for their certified gains).
    #[arg(long, default_value_t = 120.0, allow_negative_numbers = true)]
    startup_timeout: f64,
    /// Pace the run at this multiple of real time (default: as fast as possible).
    #[arg(long, allow_negative_numbers = true)]
    rate: Option<f64>,
    /// Milliseconds after which a "go" is sent again to a vehicle whose packet is late.
    #[arg(long, default_value_t = 20.0, allow_negative_numbers = true)]
    resend_ms: f64,
    /// Publish link statistics every this many steps.
    #[arg(long, default_value_t = 1000, allow_negative_numbers = true)]
    stats_every: u64,
    /// Paced runs only: seconds after which a vehicle whose packet has not come is
    /// marked absent (its links down) while the others go on; it may rejoin (default 1
    /// with --rate). Lockstep runs never drop a vehicle.
    #[arg(long, allow_negative_numbers = true)]
    dropout: Option<f64>,
    /// Paced runs: never drop a vehicle; a missing one aborts the run, as in lockstep.
    #[arg(long, conflicts_with = "dropout")]
    no_rejoin: bool,
    /// Batched lockstep: every go of a step in one message on /formation/acoustic/rx_batch,
    /// packets taken from /formation/acoustic/tx_batch (every auv-node must run with
    /// --batch too); not with --keystore (docs/distributed.md, "Fleet scale").
    #[arg(long)]
    batch: bool,
    /// The recorder is a participant of the run: step 0 waits until it has matched every
    /// topic it records, and the run leads what it has stored of every vehicle's
    /// telemetry by at most --recorder-window steps (formation-recorder --lockstep;
    /// formation.sh sets both when it records).
    #[arg(long)]
    wait_for_recorder: bool,
    /// With --wait-for-recorder: how many steps the run may lead the recorder (1..=1000).
    #[arg(long, default_value_t = ros::RECORDER_WINDOW, value_parser = clap::value_parser!(u64).range(1..=1000), requires = "wait_for_recorder")]
    recorder_window: u64,
    #[command(flatten)]
    lockstep: formation_nodes::ros::LockstepArgs,
    #[command(flatten)]
    security: formation_nodes::ros::SecurityArgs,
    #[command(flatten)]
    launcher: formation_nodes::supervision::LauncherArgs,
}

fn main() -> ExitCode {
    let args = Args::parse();
    if let Err(e) = args.launcher.arm({
        let me = format!("/{}", names::CHANNEL_NODE);
        move |m: &str| log(&me, m)
    }) {
        log(&format!("/{}", names::CHANNEL_NODE), &format!("error: {e}"));
        return ExitCode::from(exit::BAD_INPUT);
    }
    match run(args) {
        Ok(code) => ExitCode::from(code),
        Err(e) => {
            log(&format!("/{}", names::CHANNEL_NODE), &format!("error: {e:#}"));
            ExitCode::from(exit::of_error(&e))
        }
    }
}

fn run(args: Args) -> Result<u8> {
    let me = format!("/{}", names::CHANNEL_NODE);
    let (scenario, times, domain) = match check_arguments(&args, &me) {
        Ok(plan) => plan,
        Err(code) => return Ok(code),
    };
    let vehicles = scenario.vehicles();
    let steps = scenario.run.steps();

    // The node is kept alive: it owns the link's endpoints.
    let (_node, mut waiter, mut link) = set_up(&args, &scenario, domain)?;
    log(
        &me,
        &format!(
            "domain {domain}, scenario {:?}: {vehicles} vehicles, {steps} steps{}; waiting for every vehicle's packet 0{}",
            scenario.name,
            if args.batch { ", batched lockstep (--batch)" } else { "" },
            match times.dropout {
                Some(d) => format!(" (paced: a vehicle silent for {:.1} s drops out and may rejoin)", d.as_secs_f64()),
                None => String::new(),
            }
        ),
    );

    let scenario = Arc::new(scenario);
    let clock = WallClock::new();
    let logger = me.clone();
    let mut channel =
        ChannelNode::new(scenario.clone(), times, args.stats_every, clock.now(), Box::new(move |m| log(&logger, m)));
    if args.wait_for_recorder {
        channel.wait_for_recorder(args.recorder_window);
    }
    channel.start(&mut link, clock.now());
    let (outcome, spent) = step_loop(&mut channel, &mut link, &mut waiter, &clock);
    // END / ABORT again a few times over 0.15 s, so a vehicle whose copy got lost hears it.
    for _ in 0..3 {
        std::thread::sleep(Duration::from_millis(50));
        channel.resend_final(&mut link);
    }
    if let Some(dir) = &args.run_dir {
        write_errors(dir, &scenario, &channel.errors)?;
    }
    match outcome {
        ChannelOutcome::Complete => {
            let wall = channel.started_at.map_or(0.0, |t| clock.now().saturating_sub(t).as_secs_f64());
            report(&channel, steps, wall);
            report_time(&link, steps, spent);
            // Linger: a reliable reader that is behind (the recorder under load) still
            // needs the last statistics repaired from this participant. A fixed sleep
            // because ros2-client 0.12's Publisher does not expose RustDDS's
            // `DataWriter::wait_for_acknowledgments` (its writer field is private).
            std::thread::sleep(Duration::from_millis(1500));
            Ok(0)
        }
        ChannelOutcome::Aborted { .. } => Ok(exit::TIMEOUT),
    }
}

/// The channel node on `domain` with its lockstep link (and, with `--wait-for-recorder`,
/// the recorder's topic), registered with the waiter.
fn set_up(
    args: &Args,
    scenario: &Scenario,
    domain: u16,
) -> Result<(RosNode, Waiter, TimedChannelLink<DdsChannelLink>)> {
    let (vehicles, steps) = (scenario.vehicles(), scenario.run.steps());
    let mut node = RosNode::new_secured(
        args.security.keystore(),
        domain,
        "/",
        names::CHANNEL_NODE,
        &[
            ("scenario", ParameterValue::String(args.scenario.display().to_string())),
            ("vehicles", ParameterValue::Integer(vehicles as i64)),
            ("steps", ParameterValue::Integer(steps as i64)),
            ("timeout", ParameterValue::Double(args.timeout)),
            ("rate", ParameterValue::Double(args.rate.unwrap_or(0.0))),
        ],
    )?;
    let mut waiter = Waiter::with(args.lockstep.waiter())?;
    let dds = DdsChannelLink::new(&mut node, vehicles, args.batch, args.lockstep.lockstep_qos, &mut waiter)?;
    let mut link = TimedChannelLink::new(dds);
    if args.wait_for_recorder {
        link.inner.wait_for_recorder(&mut node, &mut waiter, scenario.run.control_period)?;
    }
    Ok((node, waiter, link))
}

/// The scenario, the channel's times and the domain, checked before any DDS participant
/// exists; Err(exit code) after one line naming the flag.
fn check_arguments(args: &Args, me: &str) -> std::result::Result<(Scenario, ChannelTimes, u16), u8> {
    let scenario = match formation_nodes::load_scenario(&args.scenario) {
        Ok(s) => s,
        Err(e) => {
            log(me, &format!("{e}"));
            return Err(exit::BAD_INPUT);
        }
    };
    let times = match channel_times(args) {
        Ok(t) => t,
        Err(e) => {
            log(me, &format!("error: {e}"));
            return Err(exit::BAD_INPUT);
        }
    };
    if args.stats_every == 0 {
        log(me, "error: --stats-every must be ≥ 1");
        return Err(exit::BAD_INPUT);
    }
    if args.batch && args.security.keystore().is_some() {
        log(me, "error: --batch with --keystore: the batch topics are shared by every vehicle, so DDS Security's per-topic permissions cannot tell the vehicles apart; run secured without --batch, or batched without --keystore");
        return Err(exit::BAD_INPUT);
    }
    match ros::domain_id(args.domain) {
        Ok(d) => Ok((scenario, times, d)),
        Err(e) => {
            log(me, &format!("error: {e}"));
            Err(exit::BAD_INPUT)
        }
    }
}

/// Where the lockstep's time went, summed from step 0's start: in `poll` (of which the
/// link's publishing and taking are the middleware's share), and waiting.
struct Spent {
    polling: Duration,
    waiting: Duration,
    /// Messages the link had published before step 0 started.
    published_before: u64,
}

/// Polls the channel until the run ends; between polls, waits on the topics (or sleeps
/// through a pacing hold).
fn step_loop(
    channel: &mut ChannelNode,
    link: &mut TimedChannelLink<DdsChannelLink>,
    waiter: &mut Waiter,
    clock: &WallClock,
) -> (ChannelOutcome, Spent) {
    let mut spent = Spent { polling: Duration::ZERO, waiting: Duration::ZERO, published_before: 0 };
    let mut timing = false;
    loop {
        let taken = link.taken;
        let t0 = std::time::Instant::now();
        let poll = channel.poll(link, clock.now());
        spent.polling += t0.elapsed();
        if !timing && channel.started_at.is_some() {
            timing = true;
            (spent.polling, spent.waiting) = (Duration::ZERO, Duration::ZERO);
            spent.published_before = link.inner.published;
            link.reset();
        }
        if link.taken != taken {
            waiter.progress();
        }
        match poll {
            Poll::Ready(o) => return (o, spent),
            Poll::Pending { until } => {
                // A pacing hold is slept through exactly (a mio poll timeout has 1 ms
                // resolution); waits for messages block on the topics.
                let t1 = std::time::Instant::now();
                let left = until.saturating_sub(clock.now());
                if channel.is_holding() && left <= Duration::from_millis(2) {
                    std::thread::sleep(left);
                } else {
                    waiter.idle(clock.instant(until));
                }
                spent.waiting += t1.elapsed();
            }
        }
    }
}

/// The summary lines of where a complete run's time went (and refused batches).
fn report_time(link: &TimedChannelLink<DdsChannelLink>, steps: u64, spent: Spent) {
    if link.inner.refused_batches() > 0 {
        println!(
            "acoustic-channel: refused {} batches on {} holding more packets than a vehicle process sends",
            link.inner.refused_batches(),
            names::TX_BATCH
        );
    }
    let per_step = |d: Duration| d.as_secs_f64() * 1e6 / steps as f64;
    let middleware = link.publishing + link.taking;
    println!(
        "acoustic-channel: per step (mean): channel work {:.1} µs (library, checks, building messages), publishing {:.1} µs ({:.1} messages: serialise + DDS write), taking {:.1} µs ({:.1} packets: DDS read + deserialise, empty reads included), waiting {:.1} µs",
        per_step(spent.polling.saturating_sub(middleware)),
        per_step(link.publishing),
        (link.inner.published - spent.published_before) as f64 / steps as f64,
        per_step(link.taking),
        link.taken as f64 / steps as f64,
        per_step(spent.waiting),
    );
}

/// The time flags, checked (one line naming the flag when one is not a time).
fn channel_times(args: &Args) -> std::result::Result<ChannelTimes, String> {
    let timeout = formation_nodes::seconds("--timeout", args.timeout)?;
    let startup_timeout = formation_nodes::seconds("--startup-timeout", args.startup_timeout)?;
    if !(args.resend_ms >= 1.0) {
        return Err(format!("--resend-ms {} must be at least 1 (milliseconds)", args.resend_ms));
    }
    let resend_after = formation_nodes::seconds("--resend-ms (as seconds)", args.resend_ms / 1000.0)?;
    let rate = match args.rate {
        Some(r) if !(r >= 1e-3 && r <= 1e6) => {
            return Err(format!(
                "--rate {r} is not a pace: give a multiple of real time from 0.001 to 1e6 (e.g. 1, 25)"
            ))
        }
        r => r,
    };
    let dropout = match (rate, args.dropout) {
        _ if args.no_rejoin => None,
        (None, Some(_)) => {
            return Err("--dropout needs --rate: only paced runs let a vehicle drop out and rejoin (lockstep runs must stay equal to the in-process run)".into())
        }
        (None, None) => None,
        (Some(_), d) => {
            let d = formation_nodes::seconds("--dropout", d.unwrap_or(1.0))?;
            if d >= timeout {
                return Err(format!(
                    "--dropout {} must be shorter than --timeout {}: a vehicle drops out before the run is aborted",
                    d.as_secs_f64(),
                    timeout.as_secs_f64()
                ));
            }
            Some(d)
        }
    };
    Ok(ChannelTimes {
        timeout,
        startup_timeout,
        resend_after,
        startup_resend: Duration::from_millis(200),
        rate,
        dropout,
    })
}

fn report(channel: &ChannelNode, steps: u64, wall: f64) {
    let mut step_us = channel.step_us.clone();
    step_us.sort_unstable();
    let r = &channel.hub().rejected;
    println!(
        "acoustic-channel: run complete: {steps} steps in {wall:.2} s wall, {:.2} s CPU ({:.0} µs/step; median {} µs, p99 {} µs, max {} µs); resends {}; rejected {} (not finite {}, unknown sender {}, backwards {}, duplicate {}, ahead {}, out of bounds {}, discontinuous {}, not initial state {}); dropouts {}, rejoins {}",
        formation_nodes::cpu_seconds(),
        wall * 1e6 / steps as f64,
        percentile(&step_us, 50.0),
        percentile(&step_us, 99.0),
        step_us.last().copied().unwrap_or(0),
        channel.resends,
        r.total(),
        r.get(Reject::NotFinite),
        r.get(Reject::UnknownSender),
        r.get(Reject::StepBackwards),
        r.get(Reject::Duplicate),
        r.get(Reject::StepAhead),
        r.get(Reject::OutOfBounds),
        r.get(Reject::Discontinuous),
        r.get(Reject::NotInitialState),
        channel.dropouts,
        channel.rejoins,
    );
    let per_link: Vec<String> = channel
        .links()
        .iter()
        .map(|l| {
            let causes = [
                ("switched off", l.lost_switched_off),
                ("range", l.lost_range),
                ("half-duplex", l.lost_half_duplex),
                ("collision", l.lost_collision),
                ("late", l.lost_late),
                ("noise", l.lost_noise),
                ("burst", l.lost_burst),
            ];
            let lost: Vec<String> = causes.iter().filter(|c| c.1 > 0).map(|(k, v)| format!("{k} {v}")).collect();
            let lost = if lost.is_empty() { String::new() } else { format!(" (lost: {})", lost.join(", ")) };
            format!("{}→{}: {} of {}{lost}", l.sender, l.receiver, l.delivered, l.sent)
        })
        .collect();
    println!("acoustic-channel: deliveries per link (delivered of sent): {}", per_link.join(", "));
    let fe: Vec<String> =
        channel.final_errors().iter().enumerate().map(|(i, e)| format!("auv{}: {e:.3} m", i + 1)).collect();
    println!("acoustic-channel: final formation error: {}", fe.join(", "));
}

fn write_errors(dir: &std::path::Path, s: &Scenario, rows: &[(f64, Vec<f64>)]) -> Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let path = dir.join("formation_errors.csv");
    let mut w = std::io::BufWriter::new(
        std::fs::File::create(&path).with_context(|| format!("cannot write {}", path.display()))?,
    );
    let header: Vec<String> = (1..=s.followers()).map(|i| format!("auv{i}")).collect();
    writeln!(w, "t,{}", header.join(","))?;
    for (t, e) in rows {
        write!(w, "{t}")?;
        for x in e {
            write!(w, ",{x}")?;
        }
        writeln!(w)?;
    }
    Ok(())
}
