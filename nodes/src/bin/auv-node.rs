//! `auv-node`: one vehicle of the formation, in its own process and namespace /auvN.
//! It integrates its own vehicle with `formation::sim::Agent` and hears the others only
//! through the acoustic channel: it takes step n when the channel's delivery list for n
//! (its "go") arrives, and answers with its packet n. Followers first wait for certified
//! gains from the lmi-tool node (docs/distributed.md).
//!
//! `--ids LIST` hosts several vehicles in one process (ROS 2 composition): one DDS
//! participant, one node per vehicle with the names and topics it has alone, each
//! vehicle its own `VehicleNode`, all polled by one thread.

use anyhow::{Context as _, Result};
use clap::{Parser, ValueEnum};
use formation::control::{ControllerKind, Gains};
use formation::record::ChannelState;
use formation::sim::{Agent, StepRecord};
use formation_nodes::link::{Poll, WallClock};
use formation_nodes::msg;
use formation_nodes::ros::links::{DdsVehicleLink, VehicleBatch};
use formation_nodes::ros::{self, log, RosNode, Waiter};
use formation_nodes::vehicle_node::{VehicleNode, VehicleOutcome, VehicleTimes};
use formation_nodes::{convert, exit, names, percentile};
use ros2_client::{ParameterValue, Publisher};
use std::cell::RefCell;
use std::path::PathBuf;
use std::process::ExitCode;
use std::rc::Rc;
use std::sync::Arc;
use std::time::{Duration, Instant};

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
enum Role {
    Leader,
    Follower,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
enum Controller {
    Pd,
    Baseline,
}

/// One AUV of a distributed formation run.
#[derive(Parser, Debug)]
#[command(name = "auv-node", version)]
struct Args {
    /// leader (id 0) or follower (id 1..N); with --id.
    #[arg(long, value_enum)]
    role: Option<Role>,
    /// Vehicle id (one vehicle in this process; needs --role).
    #[arg(long, allow_negative_numbers = true)]
    id: Option<usize>,
    /// Several vehicles in this process, one ROS node each on one DDS participant:
    /// ids and ranges like 1-16 or 1,3,5-8 (0 is the leader, the others followers).
    #[arg(long, value_name = "LIST", value_parser = formation_nodes::ids::parse_list)]
    ids: Option<formation_nodes::ids::List>,
    /// Scenario file (TOML), the same every node of the formation reads.
    #[arg(long)]
    scenario: PathBuf,
    /// Follower law (default: the first of the scenario's run.controllers).
    #[arg(long, value_enum)]
    controller: Option<Controller>,
    /// DDS domain (default: ROS_DOMAIN_ID, else 0).
    #[arg(long, allow_negative_numbers = true)]
    domain: Option<u16>,
    /// Folder for auvN.csv (created if missing).
    #[arg(long)]
    run_dir: Option<PathBuf>,
    /// Move without certified gains (uses the scenario's gains; logged loudly).
    #[arg(long)]
    allow_uncertified: bool,
    /// Seconds to wait for the channel (and for the gains) before giving up. Waits for
    /// the channel's next "go" last 1.5 × this + 1 s, so that when another vehicle is
    /// missing the channel, which names it, reports first.
    #[arg(long, default_value_t = 30.0, allow_negative_numbers = true)]
    timeout: f64,
    /// Seconds to wait for the certified gains and for the channel's first two goes
    /// (start-up: discovery, certification; the go for step 1 needs every vehicle's
    /// packet 0, which the channel awaits under its own start-up timeout). These waits
    /// last 1.5 × this + 1 s.
    #[arg(long, default_value_t = 120.0, allow_negative_numbers = true)]
    startup_timeout: f64,
    /// Publish odometry, wrench and actuator state every this many steps (1 = every step).
    #[arg(long, default_value_t = 1, allow_negative_numbers = true)]
    telemetry_every: u64,
    /// Batched lockstep: every go of a step in one message on /formation/acoustic/rx_batch,
    /// this process's packets in one on /formation/acoustic/tx_batch (the channel must
    /// run with --batch too). Fewer DDS messages a step for large formations; not with
    /// --keystore (docs/distributed.md, "Fleet scale").
    #[arg(long)]
    batch: bool,
    #[command(flatten)]
    security: formation_nodes::ros::SecurityArgs,
    #[command(flatten)]
    launcher: formation_nodes::supervision::LauncherArgs,
}

fn main() -> ExitCode {
    let args = Args::parse();
    let me = match (args.id, &args.ids) {
        (Some(id), None) => names::vehicle_node(id),
        _ => "auv-node".to_string(),
    };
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

/// Where the time of a step goes (µs per step).
#[derive(Default)]
struct Timing {
    telemetry: Vec<u32>,
    cycle: Vec<u32>,
}

/// How long a vehicle keeps its participant after its last step (see its use).
const EXIT_LINGER: std::time::Duration = std::time::Duration::from_millis(500);

/// The vehicles this process hosts, from `--role/--id` or `--ids`; Err(message) for a
/// combination that names no vehicles or contradicts itself.
fn hosted_ids(args: &Args, vehicles: usize, followers: usize) -> std::result::Result<Vec<usize>, String> {
    match (args.id, &args.ids, args.role) {
        (Some(_), Some(_), _) => Err("error: --id and --ids both given: use --role R --id N for one vehicle or --ids LIST for several in one process, not both".into()),
        (None, Some(_), Some(_)) => Err("error: --role goes with --id: with --ids each vehicle's role follows from its id (0 leader, the others followers); drop --role".into()),
        (None, None, _) => Err("error: no vehicle given: use --role leader|follower --id N, or --ids LIST (e.g. 1-4)".into()),
        (Some(_), None, None) => Err("error: --id needs --role (leader for id 0, follower for the others), or use --ids N".into()),
        (Some(id), None, Some(role)) => {
            if id >= vehicles {
                return Err(format!("--id {id} is not in the scenario: it has vehicles 0 (leader) to {followers}"));
            }
            if (role == Role::Leader) != (id == 0) {
                return Err("the leader is vehicle 0 and every other id a follower: use --role leader --id 0 or --role follower --id 1..N".into());
            }
            Ok(vec![id])
        }
        (None, Some(list), None) => formation_nodes::ids::expand(&list.0, vehicles).map_err(|e| format!("error: {e}")),
    }
}

/// One vehicle of this process: its node (kept alive: it owns the endpoints), links,
/// telemetry publishers, protocol state machine and records.
struct Hosted {
    id: usize,
    me: String,
    node: RosNode,
    link: DdsVehicleLink,
    odometry: Publisher<msg::Odometry>,
    wrench: Publisher<msg::WrenchStamped>,
    actuators: Publisher<msg::ActuatorState>,
    records: Vec<StepRecord>,
    channel_states: Vec<ChannelState>,
    timing: Timing,
    cycle_start: Option<Instant>,
    outcome: Option<VehicleOutcome>,
}

fn run(args: Args, me: &str) -> Result<u8> {
    let scenario = match formation_nodes::load_scenario(&args.scenario) {
        Ok(s) => s,
        Err(e) => {
            log(me, &format!("{e}"));
            return Ok(exit::BAD_INPUT);
        }
    };
    let ids = match hosted_ids(&args, scenario.vehicles(), scenario.followers()) {
        Ok(ids) => ids,
        Err(e) => {
            log(me, &e);
            return Ok(exit::BAD_INPUT);
        }
    };
    if ids.len() > 1 && args.security.keystore().is_some() {
        // The keystore (scripts/make-keystore.sh) has one enclave per vehicle node, and
        // each enclave's permissions let it write only its own vehicle's topics; a DDS
        // participant authenticates as exactly one enclave.
        log(me, "error: --keystore with several --ids: DDS Security gives a participant one enclave, and the keystore grants each vehicle node only its own topics, so vehicles cannot share a secured participant; run one vehicle per process (--id) when secured, or pass no --keystore");
        return Ok(exit::BAD_INPUT);
    }
    if args.batch && args.security.keystore().is_some() {
        log(me, "error: --batch with --keystore: the batch topics are shared by every vehicle, so DDS Security's per-topic permissions cannot tell the vehicles apart; run secured without --batch, or batched without --keystore");
        return Ok(exit::BAD_INPUT);
    }
    let (timeout, startup_timeout) = match (
        formation_nodes::seconds("--timeout", args.timeout),
        formation_nodes::seconds("--startup-timeout", args.startup_timeout),
    ) {
        (Ok(t), Ok(s)) => (t, s),
        (Err(e), _) | (_, Err(e)) => {
            log(me, &format!("error: {e}"));
            return Ok(exit::BAD_INPUT);
        }
    };
    if args.telemetry_every == 0 {
        log(me, "error: --telemetry-every must be ≥ 1 (1 = every step)");
        return Ok(exit::BAD_INPUT);
    }
    let kind = match args.controller {
        Some(Controller::Pd) => ControllerKind::Pd,
        Some(Controller::Baseline) => ControllerKind::Baseline,
        None => scenario.run.controllers[0],
    };
    let domain = match ros::domain_id(args.domain) {
        Ok(d) => d,
        Err(e) => {
            log(me, &format!("error: {e}"));
            return Ok(exit::BAD_INPUT);
        }
    };
    let steps = scenario.run.steps();

    // One participant for every hosted vehicle (secured as the one vehicle's enclave).
    let context = ros::participant(args.security.keystore(), domain, &names::vehicle_node(ids[0]))?;
    let mut waiter = Waiter::new()?;
    let mut hosted = Vec::with_capacity(ids.len());
    // With --batch, the first vehicle's node owns the process's batch topics.
    let mut batch: Option<Rc<RefCell<VehicleBatch>>> = None;
    for (k, &id) in ids.iter().enumerate() {
        let role = if id == 0 { "leader" } else { "follower" };
        let mut node = RosNode::on_context(
            &context,
            k == 0,
            &names::vehicle_namespace(id),
            names::VEHICLE_NODE,
            &[
                ("id", ParameterValue::Integer(id as i64)),
                ("role", ParameterValue::String(role.into())),
                ("controller", ParameterValue::String(kind.name().into())),
                ("scenario", ParameterValue::String(args.scenario.display().to_string())),
                // α, β, γ in use; empty until a follower holds its gains (the leader uses none).
                ("gains", ParameterValue::DoubleArray(Vec::new())),
                ("gains_certified", ParameterValue::Boolean(false)),
            ],
        )?;
        let link = if args.batch {
            if batch.is_none() {
                let b = VehicleBatch::new(&mut node, &ids, scenario.vehicles(), &mut waiter)?;
                batch = Some(Rc::new(RefCell::new(b)));
            }
            DdsVehicleLink::batched(batch.as_ref().context("made above")?, id).context("a hosted id")?
        } else {
            DdsVehicleLink::new(&mut node, id, &mut waiter)?
        };
        let odometry = node.publisher::<msg::Odometry>(&names::odometry(id), ros::telemetry_qos())?;
        let wrench = node.publisher::<msg::WrenchStamped>(&names::wrench(id), ros::telemetry_qos())?;
        let actuators = node.publisher::<msg::ActuatorState>(&names::actuators(id), ros::telemetry_qos())?;
        let me = names::vehicle_node(id);
        let hosts =
            if ids.len() > 1 { format!(", one of {} vehicles in this process", ids.len()) } else { String::new() };
        log(
            &me,
            &format!(
                "domain {domain}, {role}{hosts}, controller {}, scenario {:?} ({steps} steps)",
                kind.name(),
                scenario.name
            ),
        );
        hosted.push(Hosted {
            id,
            me,
            node,
            link,
            odometry,
            wrench,
            actuators,
            records: Vec::new(),
            channel_states: Vec::new(),
            timing: Timing::default(),
            cycle_start: None,
            outcome: None,
        });
    }

    // Followers move only with certified gains, each checked by its own node (one
    // after the other: the formation waits at step 0 for all of them anyway).
    let mut gains = None;
    for h in hosted.iter_mut().filter(|h| h.id != 0) {
        match obtain_gains(&mut h.node, &scenario, &args, &h.me)? {
            // Always the scenario's own gains (nodes/src/gains.rs refuses others).
            Ok(g) => gains = Some(g),
            Err(code) => return Ok(code),
        }
    }
    let mut scenario = scenario;
    if let Some(g) = gains {
        scenario.gains = g;
    }
    let scenario = Arc::new(scenario);

    let clock = WallClock::new();
    let times = VehicleTimes {
        startup_silence: startup_timeout.mul_f64(1.5) + Duration::from_secs(1),
        running_silence: timeout.mul_f64(1.5) + Duration::from_secs(1),
        resend_every: Duration::from_millis(20),
    };
    let mut vehicles = Vec::with_capacity(hosted.len());
    for h in &hosted {
        let agent = Agent::new(scenario.clone(), h.id, kind).context("vehicle id checked above")?;
        let actuator_model = agent.vehicle().clone();
        let logger = h.me.clone();
        vehicles
            .push((VehicleNode::new(agent, times, clock.now(), Box::new(move |m| log(&logger, m))), actuator_model));
        log(&h.me, "waiting for the channel's go for step 0");
    }
    let record_every = scenario.run.record_every;

    // Where the process's time goes once every hosted vehicle has started: polling
    // (taking, checks, Agent::step, the packet, telemetry) and waiting.
    let (mut polling, mut waiting, mut timing) = (Duration::ZERO, Duration::ZERO, false);
    // One loop polls every hosted vehicle; each steps only on its own go, so the
    // order in which they are polled changes nothing but latency.
    loop {
        if !timing && vehicles.iter().all(|(v, _)| v.started_at.is_some()) {
            (timing, polling, waiting) = (true, Duration::ZERO, Duration::ZERO);
        }
        let t0 = Instant::now();
        let now = clock.now();
        let mut until: Option<Duration> = None;
        let mut progressed = false;
        if let Some(b) = &batch {
            progressed |= b.borrow_mut().pump(me) > 0;
        }
        for (h, (vehicle, actuator_model)) in hosted.iter_mut().zip(vehicles.iter_mut()) {
            if h.outcome.is_some() {
                continue;
            }
            let Hosted { id, link, odometry, wrench, actuators, records, channel_states, timing, cycle_start, .. } =
                &mut *h;
            let id = *id;
            let taken = link.taken;
            let poll = vehicle.poll(link, now, |step| {
                let t0 = Instant::now();
                let r = step.record;
                if r.step % args.telemetry_every == 0 {
                    ros::publish(odometry, convert::odometry(id, r));
                    let tau = actuator_model.actuator_force(&r.nu, &r.actuators);
                    ros::publish(wrench, convert::wrench(id, r, &tau));
                    ros::publish(actuators, convert::actuator_state(id, r));
                }
                if args.run_dir.is_some() && r.step % record_every == 0 {
                    records.push(*r);
                    channel_states.push(ChannelState {
                        active: convert::active_from_number(step.list.topology),
                        delay: step.list.delay,
                    });
                }
                timing.telemetry.push(t0.elapsed().as_micros() as u32);
                if let Some(c) = *cycle_start {
                    timing.cycle.push(t0.duration_since(c).as_micros() as u32);
                }
                *cycle_start = Some(t0);
            });
            progressed |= link.taken != taken;
            match poll {
                Poll::Ready(o) => h.outcome = Some(o),
                Poll::Pending { until: u } => until = Some(until.map_or(u, |t| t.min(u))),
            }
        }
        if let Some(b) = &batch {
            b.borrow_mut().flush();
        }
        if progressed {
            waiter.progress();
        }
        polling += t0.elapsed();
        match until {
            None => break,
            Some(u) => {
                let t1 = Instant::now();
                waiter.idle(clock.instant(u));
                waiting += t1.elapsed();
            }
        }
    }
    if hosted.iter().all(|h| matches!(h.outcome, Some(VehicleOutcome::Complete))) {
        let per_step = |d: Duration| d.as_secs_f64() * 1e6 / steps as f64;
        let telemetry: u64 = hosted.iter().flat_map(|h| h.timing.telemetry.iter()).map(|&us| us as u64).sum();
        let telemetry = Duration::from_micros(telemetry);
        println!(
            "{me}: per step (mean, this process's {} vehicle(s)): vehicle work {:.1} µs (taking, checks, Agent::step, the packet), telemetry {:.1} µs (odometry, wrench, actuators), waiting {:.1} µs",
            hosted.len(),
            per_step(polling.saturating_sub(telemetry)),
            per_step(telemetry),
            per_step(waiting),
        );
    }

    let mut code = 0;
    let mut complete = false;
    for (h, (vehicle, _)) in hosted.iter_mut().zip(&vehicles) {
        let (id, me) = (h.id, h.me.as_str());
        if vehicle.refused.total() > 0 {
            log(me, &format!("refused delivery lists: {}", vehicle.refused.summary()));
        }
        if vehicle.ignored.total() > 0 {
            log(me, &format!("ignored delivery lists: {}", vehicle.ignored.summary()));
        }
        let (refused, ignored) = (vehicle.refused.total(), vehicle.ignored.total());
        let this = match h.outcome.take().context("every vehicle ends with an outcome")? {
            VehicleOutcome::Complete => {
                let wall = vehicle.started_at.map_or(0.0, |t| clock.now().saturating_sub(t).as_secs_f64());
                if let Some(dir) = &args.run_dir {
                    write_csv(dir, id, &h.records, &h.channel_states)?;
                }
                report(me, steps, wall, &mut h.timing, vehicle.rejoins, ids.len(), (refused, ignored));
                complete = true;
                0
            }
            VehicleOutcome::Aborted { at, reason } => {
                log(me, &format!("the channel aborted the run at step {at}: {reason}"));
                exit::ABORTED
            }
            VehicleOutcome::Silent { next, waited } => {
                log(
                    me,
                    &format!(
                        "no go for step {next} on {} from /{} within {:.1} s: is the acoustic-channel node running on domain {domain}?",
                        h.link.rx_topic(),
                        names::CHANNEL_NODE,
                        waited.as_secs_f64()
                    ),
                );
                exit::TIMEOUT
            }
        };
        // The process's code: the first hosted vehicle's failure, in --ids order.
        if code == 0 {
            code = this;
        }
    }
    if complete {
        // RustDDS sends from its event-loop thread: samples of the last steps can
        // still be queued when `write` returns, and exiting at once lost the last
        // 1.7 s of best-effort telemetry of several vehicles in a recorded run (CI,
        // session 5). Give the event loop time to send them.
        std::thread::sleep(EXIT_LINGER);
    }
    Ok(code)
}

/// A follower's gains: certified ones from the lmi-tool topic whose proof verifies for
/// this scenario (`formation_nodes::gains`), or (with `--allow-uncertified`) the
/// scenario's. Err(exit code) when it must not move.
fn obtain_gains(
    node: &mut RosNode,
    scenario: &formation::scenario::Scenario,
    args: &Args,
    me: &str,
) -> Result<std::result::Result<Gains, u8>> {
    if args.allow_uncertified {
        log(
            me,
            &format!(
                "!!! --allow-uncertified: moving with the scenario's gains {:?} WITHOUT waiting for an LMI certificate !!!",
                scenario.gains
            ),
        );
        node.set_parameter(
            "gains",
            ParameterValue::DoubleArray(vec![scenario.gains.alpha, scenario.gains.beta, scenario.gains.gamma]),
        );
        return Ok(Ok(scenario.gains));
    }
    formation_nodes::gains::await_certified_gains(node, scenario, args.startup_timeout, me)
}

fn write_csv(dir: &std::path::Path, id: usize, records: &[StepRecord], channel: &[ChannelState]) -> Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let path = dir.join(format!("auv{id}.csv"));
    let mut w = std::io::BufWriter::new(
        std::fs::File::create(&path).with_context(|| format!("cannot write {}", path.display()))?,
    );
    // A vehicle does not know the others' true states: the formation error column is
    // left 0 here; the channel writes formation_errors.csv.
    formation::record::write_vehicle_csv(&mut w, records, channel, None)
        .with_context(|| format!("cannot write {}", path.display()))?;
    Ok(())
}

/// `hosted`: vehicles in this process (the CPU time is the process's, for all of them);
/// `lists`: delivery lists (refused by a gate, ignored), counted in the last line.
fn report(me: &str, steps: u64, wall: f64, t: &mut Timing, rejoins: u64, hosted: usize, lists: (u64, u64)) {
    for v in [&mut t.telemetry, &mut t.cycle] {
        v.sort_unstable();
    }
    let med = |v: &Vec<u32>| percentile(v, 50.0);
    let cycle = med(&t.cycle);
    let rejoined = if rejoins > 0 { format!("; rejoined the run {rejoins} time(s)") } else { String::new() };
    let (refused, ignored) = lists;
    println!(
        "{me}: done: {steps} steps in {wall:.2} s wall, {:.2} s CPU{}; per step (median) cycle {cycle} µs (go to go: the step, its checks, the packet, telemetry {} µs, and waiting for the channel){rejoined}; delivery lists refused {refused}, ignored {ignored}",
        formation_nodes::cpu_seconds(),
        if hosted > 1 { format!(" (the process's, {hosted} vehicles)") } else { String::new() },
        med(&t.telemetry),
    );
}
