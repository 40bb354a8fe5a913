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
use formation::channel::{AcousticChannel, Packet};
use formation::topology::{ActiveTopology, SwitchingSchedule};
use formation_nodes::lockstep::{Hub, Reject};
use formation_nodes::msg::{self, DeliveryList};
use formation_nodes::ros::{self, log, RosNode, Waiter};
use formation_nodes::{convert, exit, names, percentile};
use ros2_client::ParameterValue;
use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};

/// The acoustic channel node of a distributed formation run.
#[derive(Parser, Debug)]
#[command(name = "acoustic-channel", version)]
struct Args {
    /// Scenario file (TOML), the same every node of the formation reads.
    #[arg(long)]
    scenario: PathBuf,
    /// DDS domain (default: ROS_DOMAIN_ID, else 0).
    #[arg(long)]
    domain: Option<u16>,
    /// Folder for formation_errors.csv (created if missing).
    #[arg(long)]
    run_dir: Option<PathBuf>,
    /// Seconds to wait for a vehicle's packet before the run is aborted and the
    /// missing vehicle named.
    #[arg(long, default_value_t = 30.0)]
    timeout: f64,
    /// Seconds to wait for every vehicle's first packet (start-up: discovery, followers
    /// waiting for their certified gains).
    #[arg(long, default_value_t = 120.0)]
    startup_timeout: f64,
    /// Pace the run at this multiple of real time (default: as fast as possible).
    #[arg(long)]
    rate: Option<f64>,
    /// Milliseconds after which a "go" is sent again to a vehicle whose packet is late.
    #[arg(long, default_value_t = 20.0)]
    resend_ms: f64,
    /// Publish link statistics every this many steps.
    #[arg(long, default_value_t = 1000)]
    stats_every: u64,
    #[command(flatten)]
    security: formation_nodes::ros::SecurityArgs,
}

fn main() -> ExitCode {
    let args = Args::parse();
    match run(args) {
        Ok(code) => ExitCode::from(code),
        Err(e) => {
            log(&format!("/{}", names::CHANNEL_NODE), &format!("error: {e:#}"));
            ExitCode::from(exit::FAILURE)
        }
    }
}

struct LinkCounter {
    links: Vec<msg::LinkCount>,
}

impl LinkCounter {
    fn count(&mut self, sender: usize, receiver: usize) {
        if let Some(l) = self.links.iter_mut().find(|l| l.sender as usize == sender && l.receiver as usize == receiver)
        {
            l.delivered += 1;
        }
    }
}

fn run(args: Args) -> Result<u8> {
    let me = format!("/{}", names::CHANNEL_NODE);
    let scenario = match formation_nodes::load_scenario(&args.scenario) {
        Ok(s) => s,
        Err(e) => {
            log(&me, &format!("{e}"));
            return Ok(exit::BAD_INPUT);
        }
    };
    if !(args.timeout > 0.0)
        || !(args.startup_timeout > 0.0)
        || args.rate.is_some_and(|r| !(r > 0.0))
        || !(args.resend_ms > 0.0)
    {
        log(&me, "--timeout, --startup-timeout, --rate and --resend-ms must be > 0");
        return Ok(exit::BAD_INPUT);
    }
    let domain = ros::domain_id(args.domain)?;
    let vehicles = scenario.vehicles();
    let period = scenario.run.control_period;
    let steps = scenario.run.steps();
    let schedule = SwitchingSchedule::sample(&scenario.rates, scenario.switching_ends, scenario.run.seed);
    let mut channel = AcousticChannel::new(scenario.channel, vehicles);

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
    let mut waiter = Waiter::new()?;
    let mut tx = Vec::new();
    for v in 0..vehicles {
        let mut s = node.subscription::<msg::AcousticPacket>(&names::tx(v), ros::lockstep_qos())?;
        waiter.register(&mut s, v)?;
        tx.push(s);
    }
    let rx: Vec<_> = (0..vehicles)
        .map(|v| node.publisher::<DeliveryList>(&names::rx(v), ros::lockstep_qos()))
        .collect::<Result<_>>()?;
    let topology_pub = node.publisher::<msg::TopologyState>(names::TOPOLOGY, ros::latched_qos())?;
    let stats_pub = node.publisher::<msg::LinkStatistics>(names::LINK_STATISTICS, ros::telemetry_qos())?;
    let clock_pub = node.publisher::<msg::Clock>(names::CLOCK, ros::clock_qos())?;
    log(
        &me,
        &format!(
            "domain {domain}, scenario {:?}: {vehicles} vehicles, {steps} steps; waiting for every vehicle's packet 0",
            scenario.name
        ),
    );

    let mut links = LinkCounter {
        links: scenario
            .topology
            .union
            .links
            .iter()
            .map(|l| msg::LinkCount { sender: l.from as u32, receiver: l.to as u32, delivered: 0 })
            .collect(),
    };
    let mut hub = Hub::new(vehicles);
    let mut current: Vec<Option<Packet>> = vec![None; vehicles];
    let mut resends = 0u64;
    let mut errors_csv = Vec::new();
    let record_every = scenario.run.record_every;

    // The lists of the step in flight, kept for resends.
    let mut lists: Vec<DeliveryList>;
    let build = |n: u64, channel: &AcousticChannel, links: &mut LinkCounter| -> (ActiveTopology, Vec<DeliveryList>) {
        let t = n as f64 * period;
        let active = schedule.active_at(t);
        let topology = scenario.topology.get(active);
        let delay = scenario.channel.delay.at(t);
        let lists = (0..vehicles)
            .map(|v| {
                let deliveries = channel.deliveries_to(n, v, topology);
                for d in &deliveries {
                    links.count(d.packet.sender, v);
                }
                DeliveryList {
                    header: convert::header(t, convert::WORLD_FRAME),
                    status: DeliveryList::STATUS_GO,
                    receiver: v as u32,
                    step: n,
                    topology: active.number() as u32,
                    delay,
                    deliveries: deliveries.iter().map(|d| convert::delivery_to_msg(d, period)).collect(),
                    reason: String::new(),
                }
            })
            .collect();
        (active, lists)
    };
    let stats = |hub: &Hub, links: &LinkCounter, resends: u64, done: u64| msg::LinkStatistics {
        header: convert::header(done.saturating_sub(1) as f64 * period, convert::WORLD_FRAME),
        steps: done,
        links: links.links.clone(),
        rejected_not_finite: hub.rejected.get(Reject::NotFinite),
        rejected_unknown_sender: hub.rejected.get(Reject::UnknownSender),
        rejected_step_backwards: hub.rejected.get(Reject::StepBackwards),
        rejected_duplicate: hub.rejected.get(Reject::Duplicate),
        rejected_step_ahead: hub.rejected.get(Reject::StepAhead),
        resends,
    };

    let timeout = Duration::from_secs_f64(args.timeout);
    let startup_timeout = Duration::from_secs_f64(args.startup_timeout);
    let resend_after = Duration::from_secs_f64(args.resend_ms / 1000.0);
    let startup_resend = Duration::from_millis(200);
    let mut step_us: Vec<u32> = Vec::with_capacity(steps as usize);
    let mut work_us: Vec<u32> = Vec::with_capacity(steps as usize);
    let mut paced_from: Option<Instant> = None;
    let mut run_start = Instant::now();

    let (active, l) = build(0, &channel, &mut links);
    lists = l;
    publish_topology(&topology_pub, &scenario, active, 0, period);
    let mut last_active = Some(active);
    for (v, m) in lists.iter().enumerate() {
        ros::publish(&rx[v], m.clone());
    }
    let mut sent_at = Instant::now();
    let mut progress_at = Instant::now();

    loop {
        // Take everything that arrived.
        let mut took = false;
        for (v, sub) in tx.iter().enumerate() {
            loop {
                match sub.take() {
                    Ok(Some((m, _))) => {
                        took = true;
                        match hub.offer(v, &m) {
                            Ok(()) => {
                                let p = convert::packet_from_msg(&m);
                                let pushed = channel.push(p);
                                debug_assert!(pushed, "the hub only accepts the next step");
                                current[v] = Some(p);
                                progress_at = Instant::now();
                            }
                            Err(r) if hub.rejected.get(r) == 1 => log(
                                &me,
                                &format!(
                                    "rejected a {} on {} (sender {}, step {}); further ones are only counted",
                                    r.describe(),
                                    names::tx(v),
                                    m.sender,
                                    m.step
                                ),
                            ),
                            Err(_) => {}
                        }
                    }
                    Ok(None) => break,
                    Err(e) => {
                        log(&me, &format!("read error on {}: {e:?}", names::tx(v)));
                        break;
                    }
                }
            }
        }
        if took {
            waiter.progress();
        }

        if hub.complete() {
            let n = hub.step();
            let t0 = Instant::now();
            if n == 0 {
                log(&me, "every vehicle sent packet 0: lockstep started");
                run_start = Instant::now();
            } else {
                step_us.push(t0.duration_since(sent_at).as_micros() as u32);
            }
            if n % record_every == 0 {
                record_errors(&mut errors_csv, &scenario, n as f64 * period, &current);
            }
            hub.advance();
            let next = n + 1;
            if next == steps {
                let wall = run_start.elapsed().as_secs_f64();
                finish(&rx, vehicles, steps, DeliveryList::STATUS_END, "run complete", period);
                ros::publish(&stats_pub, stats(&hub, &links, resends, steps));
                step_us.sort_unstable();
                work_us.sort_unstable();
                let final_errors = formation_errors(&scenario, &current);
                println!(
                    "acoustic-channel: run complete: {steps} steps in {wall:.2} s wall, {:.2} s CPU ({:.0} µs/step; median {} µs, p99 {} µs, max {} µs; channel work median {} µs); resends {resends}; rejected {} (not finite {}, unknown sender {}, backwards {}, duplicate {}, ahead {})",
                    formation_nodes::cpu_seconds(),
                    wall * 1e6 / steps as f64,
                    percentile(&step_us, 50.0),
                    percentile(&step_us, 99.0),
                    step_us.last().copied().unwrap_or(0),
                    percentile(&work_us, 50.0),
                    hub.rejected.total(),
                    hub.rejected.get(Reject::NotFinite),
                    hub.rejected.get(Reject::UnknownSender),
                    hub.rejected.get(Reject::StepBackwards),
                    hub.rejected.get(Reject::Duplicate),
                    hub.rejected.get(Reject::StepAhead),
                );
                let per_link: Vec<String> =
                    links.links.iter().map(|l| format!("{}→{}: {}", l.sender, l.receiver, l.delivered)).collect();
                println!("acoustic-channel: deliveries per link: {}", per_link.join(", "));
                let fe: Vec<String> =
                    final_errors.iter().enumerate().map(|(i, e)| format!("auv{}: {e:.3} m", i + 1)).collect();
                println!("acoustic-channel: final formation error: {}", fe.join(", "));
                if let Some(dir) = &args.run_dir {
                    write_errors(dir, &scenario, &errors_csv)?;
                }
                // Linger: a reliable reader that is behind (the recorder under load) still
                // needs the last statistics repaired from this participant. A fixed sleep
                // because ros2-client 0.12's Publisher does not expose RustDDS's
                // `DataWriter::wait_for_acknowledgments` (its writer field is private).
                std::thread::sleep(Duration::from_millis(1500));
                return Ok(0);
            }
            if let Some(rate) = args.rate {
                let from = *paced_from.get_or_insert_with(Instant::now);
                let due = from + Duration::from_secs_f64(next as f64 * period / rate);
                let now = Instant::now();
                if due > now {
                    std::thread::sleep(due - now);
                }
            }
            let (active, l) = build(next, &channel, &mut links);
            lists = l;
            if last_active != Some(active) {
                publish_topology(&topology_pub, &scenario, active, next, period);
                last_active = Some(active);
            }
            ros::publish(&clock_pub, msg::Clock { clock: msg::Time::from_seconds(next as f64 * period) });
            for (v, m) in lists.iter().enumerate() {
                ros::publish(&rx[v], m.clone());
            }
            if next % args.stats_every == 0 {
                ros::publish(&stats_pub, stats(&hub, &links, resends, next));
            }
            sent_at = Instant::now();
            work_us.push(sent_at.duration_since(t0).as_micros() as u32);
            progress_at = sent_at;
            waiter.progress();
            continue;
        }

        let now = Instant::now();
        let interval = if hub.step() == 0 { startup_resend } else { resend_after };
        if now.duration_since(sent_at) >= interval {
            for v in hub.missing() {
                ros::publish(&rx[v], lists[v].clone());
                resends += 1;
            }
            sent_at = now;
        }
        let limit = if hub.step() == 0 { startup_timeout } else { timeout };
        if now.duration_since(progress_at) >= limit {
            let missing = hub.missing();
            let who: Vec<String> =
                missing.iter().map(|&v| format!("vehicle {v} ({})", names::vehicle_node(v))).collect();
            let reason = format!(
                "{} sent no packet for step {} within {:.1} s; aborting the run",
                who.join(", "),
                hub.step(),
                limit.as_secs_f64()
            );
            log(&me, &reason);
            finish(&rx, vehicles, hub.step(), DeliveryList::STATUS_ABORT, &reason, period);
            if let Some(dir) = &args.run_dir {
                write_errors(dir, &scenario, &errors_csv)?;
            }
            return Ok(exit::TIMEOUT);
        }
        let deadline = (sent_at + interval).min(progress_at + limit);
        waiter.idle(deadline);
    }
}

/// Sends END or ABORT to every vehicle a few times over 0.2 s, so a vehicle whose
/// first copy got lost still hears it before the channel leaves.
fn finish(
    rx: &[ros2_client::Publisher<DeliveryList>],
    vehicles: usize,
    step: u64,
    status: u8,
    reason: &str,
    period: f64,
) {
    for round in 0..4 {
        for (v, p) in rx.iter().enumerate().take(vehicles) {
            let m = DeliveryList {
                header: convert::header(step as f64 * period, convert::WORLD_FRAME),
                status,
                receiver: v as u32,
                step,
                topology: 0,
                delay: 0.0,
                deliveries: Vec::new(),
                reason: reason.to_string(),
            };
            ros::publish(p, m);
        }
        if round < 3 {
            std::thread::sleep(Duration::from_millis(50));
        }
    }
}

fn publish_topology(
    p: &ros2_client::Publisher<msg::TopologyState>,
    s: &formation::scenario::Scenario,
    active: ActiveTopology,
    step: u64,
    period: f64,
) {
    let graph = s.topology.get(active);
    ros::publish(
        p,
        msg::TopologyState {
            header: convert::header(step as f64 * period, convert::WORLD_FRAME),
            step,
            mode: active.number() as u32,
            modes: s.topology.modes.len() as u32,
            topology_set: s.name.clone(),
            links: graph.links.iter().map(convert::link_to_msg).collect(),
        },
    );
}

/// Formation error of each follower at a step, from the packets of that step: the same
/// expression as `formation::metrics` evaluates on the true states.
fn formation_errors(s: &formation::scenario::Scenario, packets: &[Option<Packet>]) -> Vec<f64> {
    let Some(leader) = packets[0] else { return Vec::new() };
    (1..packets.len())
        .map(|i| match packets[i] {
            Some(p) => {
                let slot = leader.eta + s.offsets[i];
                (p.eta.fixed_rows::<3>(0) - slot.fixed_rows::<3>(0)).norm()
            }
            None => f64::NAN,
        })
        .collect()
}

fn record_errors(
    out: &mut Vec<(f64, Vec<f64>)>,
    s: &formation::scenario::Scenario,
    t: f64,
    packets: &[Option<Packet>],
) {
    out.push((t, formation_errors(s, packets)));
}

fn write_errors(dir: &std::path::Path, s: &formation::scenario::Scenario, rows: &[(f64, Vec<f64>)]) -> Result<()> {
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
