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
use formation::control::{ControlLaw, Gains};
use formation::model::Vehicle;
use formation::record::ChannelState;
use formation::scenario::Scenario;
use formation::sim::{Agent, StepRecord};
use formation_nodes::link::{Poll, WallClock};
use formation_nodes::msg;
use formation_nodes::ros::links::{DdsVehicleLink, VehicleBatch};
use formation_nodes::ros::{self, log, RosNode, Waiter};
use formation_nodes::vehicle_node::{Stepped, VehicleNode, VehicleOutcome, VehicleTimes};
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
    #[arg(long, required_unless_present = "list_laws")]
    scenario: Option<PathBuf>,
    /// Print the follower laws --controller takes, one a line, and exit (what the launch
    /// scripts check --controller against).
    #[arg(long, exclusive = true)]
    list_laws: bool,
    /// Follower law (default: the first of the scenario's run.controllers).
    #[arg(long)]
    controller: Option<ControlLaw>,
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
    lockstep: formation_nodes::ros::LockstepArgs,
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
/// what its steps leave behind, and how its run ended.
struct Hosted {
    id: usize,
    me: String,
    node: RosNode,
    link: DdsVehicleLink,
    trail: Trail,
    outcome: Option<VehicleOutcome>,
}

/// What a hosted vehicle's steps leave behind: its telemetry publishers, the records of
/// its CSV, and where the time of a step goes.
struct Trail {
    odometry: Publisher<msg::Odometry>,
    wrench: Publisher<msg::WrenchStamped>,
    actuators: Publisher<msg::ActuatorState>,
    records: Vec<StepRecord>,
    channel_states: Vec<ChannelState>,
    timing: Timing,
    cycle_start: Option<Instant>,
}

/// How often a step is published and recorded.
#[derive(Clone, Copy)]
struct Every {
    /// `--telemetry-every`.
    telemetry: u64,
    /// The scenario's `record_every` when a run folder is written (`--run-dir`), else None.
    record: Option<u64>,
}

impl Trail {
    /// Vehicle `id`'s telemetry publishers on `node`, nothing recorded yet.
    fn new(node: &mut RosNode, id: usize) -> Result<Self> {
        Ok(Trail {
            odometry: node.publisher::<msg::Odometry>(&names::odometry(id), ros::telemetry_qos())?,
            wrench: node.publisher::<msg::WrenchStamped>(&names::wrench(id), ros::telemetry_qos())?,
            actuators: node.publisher::<msg::ActuatorState>(&names::actuators(id), ros::telemetry_qos())?,
            records: Vec::new(),
            channel_states: Vec::new(),
            timing: Timing::default(),
            cycle_start: None,
        })
    }

    /// After step `step` of vehicle `id`: its telemetry (every `every.telemetry` steps),
    /// its record (every `every.record`) and its timing.
    fn on_step(&mut self, id: usize, step: Stepped<'_>, actuator_model: &Vehicle, every: Every) {
        let t0 = Instant::now();
        let r = step.record;
        if r.step % every.telemetry == 0 {
            ros::publish(&self.odometry, convert::odometry(id, r));
            let tau = actuator_model.actuator_force(&r.nu, &r.actuators);
            ros::publish(&self.wrench, convert::wrench(id, r, &tau));
            ros::publish(&self.actuators, convert::actuator_state(id, r));
        }
        if every.record.is_some_and(|k| r.step % k == 0) {
            self.records.push(*r);
            self.channel_states
                .push(ChannelState { active: convert::active_from_number(step.list.topology), delay: step.list.delay });
        }
        self.timing.telemetry.push(t0.elapsed().as_micros() as u32);
        if let Some(c) = self.cycle_start {
            self.timing.cycle.push(t0.duration_since(c).as_micros() as u32);
        }
        self.cycle_start = Some(t0);
    }
}

/// The arguments once checked: what this process runs.
struct Plan {
    scenario_path: PathBuf,
    scenario: Scenario,
    ids: Vec<usize>,
    law: ControlLaw,
    domain: u16,
    timeout: Duration,
    startup_timeout: Duration,
}

fn run(args: Args, me: &str) -> Result<u8> {
    let Some(scenario_path) = args.scenario.clone() else {
        // --list-laws (clap requires --scenario otherwise).
        for (_, name) in ControlLaw::SPELLINGS {
            println!("{name}");
        }
        return Ok(0);
    };
    let plan = match check_arguments(&args, scenario_path, me) {
        Ok(plan) => plan,
        Err(code) => return Ok(code),
    };
    let steps = plan.scenario.run.steps();
    // One participant for every hosted vehicle (secured as the one vehicle's enclave).
    let context = ros::participant(args.security.keystore(), plan.domain, &names::vehicle_node(plan.ids[0]))?;
    let mut waiter = Waiter::with(args.lockstep.waiter())?;
    let (mut hosted, batch) = host_vehicles(&args, &plan, &context, &mut waiter)?;
    let law = plan.law;
    let (timeout, startup_timeout, domain, in_process) =
        (plan.timeout, plan.startup_timeout, plan.domain, plan.ids.len());
    let scenario = match wait_for_gains(&mut hosted, plan.scenario, law, &args)? {
        Ok(s) => Arc::new(s),
        Err(code) => return Ok(code),
    };
    let clock = WallClock::new();
    let times = VehicleTimes {
        startup_silence: startup_timeout.mul_f64(1.5) + Duration::from_secs(1),
        running_silence: timeout.mul_f64(1.5) + Duration::from_secs(1),
        resend_every: Duration::from_millis(20),
    };
    let mut vehicles = start_vehicles(&hosted, &scenario, law, times, &clock)?;
    let every =
        Every { telemetry: args.telemetry_every, record: args.run_dir.is_some().then_some(scenario.run.record_every) };
    let (polling, waiting) = step_loop(&mut hosted, &mut vehicles, batch.as_ref(), &mut waiter, &clock, every, me);
    if hosted.iter().all(|h| matches!(h.outcome, Some(VehicleOutcome::Complete))) {
        report_time(me, &hosted, steps, polling, waiting);
    }
    let ended = Ended { steps, law, domain, hosted: in_process, clock: &clock };
    let mut code = 0;
    let mut complete = false;
    for (h, (vehicle, _)) in hosted.iter_mut().zip(&vehicles) {
        let this = summarize(h, vehicle, &args, &ended)?;
        complete |= this == 0;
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

/// The protocol state machine of every hosted vehicle, each with its vehicle model (for
/// the wrench it publishes), waiting for its go for step 0.
fn start_vehicles(
    hosted: &[Hosted],
    scenario: &Arc<Scenario>,
    law: ControlLaw,
    times: VehicleTimes,
    clock: &WallClock,
) -> Result<Vec<(VehicleNode, Vehicle)>> {
    let mut vehicles = Vec::with_capacity(hosted.len());
    for h in hosted {
        let agent = Agent::new(scenario.clone(), h.id, law).context("vehicle id checked above")?;
        let actuator_model = agent.vehicle().clone();
        let logger = h.me.clone();
        vehicles
            .push((VehicleNode::new(agent, times, clock.now(), Box::new(move |m| log(&logger, m))), actuator_model));
        log(&h.me, "waiting for the channel's go for step 0");
    }
    Ok(vehicles)
}

/// Where a complete run's time went in this process, per step.
fn report_time(me: &str, hosted: &[Hosted], steps: u64, polling: Duration, waiting: Duration) {
    let per_step = |d: Duration| d.as_secs_f64() * 1e6 / steps as f64;
    let telemetry: u64 = hosted.iter().flat_map(|h| h.trail.timing.telemetry.iter()).map(|&us| us as u64).sum();
    let telemetry = Duration::from_micros(telemetry);
    println!(
        "{me}: per step (mean, this process's {} vehicle(s)): vehicle work {:.1} µs (taking, checks, Agent::step, the packet), telemetry {:.1} µs (odometry, wrench, actuators), waiting {:.1} µs",
        hosted.len(),
        per_step(polling.saturating_sub(telemetry)),
        per_step(telemetry),
        per_step(waiting),
    );
}

/// Checks the arguments against the scenario, before any DDS participant exists.
/// Err(exit code) after one line naming the flag.
fn check_arguments(args: &Args, scenario_path: PathBuf, me: &str) -> std::result::Result<Plan, u8> {
    let scenario = match formation_nodes::load_scenario(&scenario_path) {
        Ok(s) => s,
        Err(e) => {
            log(me, &format!("{e}"));
            return Err(exit::BAD_INPUT);
        }
    };
    let ids = match hosted_ids(args, scenario.vehicles(), scenario.followers()) {
        Ok(ids) => ids,
        Err(e) => {
            log(me, &e);
            return Err(exit::BAD_INPUT);
        }
    };
    if ids.len() > 1 && args.security.keystore().is_some() {
        // The keystore (scripts/make-keystore.sh) has one enclave per vehicle node, and
        // each enclave's permissions let it write only its own vehicle's topics; a DDS
        // participant authenticates as exactly one enclave.
        log(me, "error: --keystore with several --ids: DDS Security gives a participant one enclave, and the keystore grants each vehicle node only its own topics, so vehicles cannot share a secured participant; run one vehicle per process (--id) when secured, or pass no --keystore");
        return Err(exit::BAD_INPUT);
    }
    if args.batch && args.security.keystore().is_some() {
        log(me, "error: --batch with --keystore: the batch topics are shared by every vehicle, so DDS Security's per-topic permissions cannot tell the vehicles apart; run secured without --batch, or batched without --keystore");
        return Err(exit::BAD_INPUT);
    }
    let (timeout, startup_timeout) = match (
        formation_nodes::seconds("--timeout", args.timeout),
        formation_nodes::seconds("--startup-timeout", args.startup_timeout),
    ) {
        (Ok(t), Ok(s)) => (t, s),
        (Err(e), _) | (_, Err(e)) => {
            log(me, &format!("error: {e}"));
            return Err(exit::BAD_INPUT);
        }
    };
    if args.telemetry_every == 0 {
        log(me, "error: --telemetry-every must be ≥ 1 (1 = every step)");
        return Err(exit::BAD_INPUT);
    }
    let law = args.controller.unwrap_or(scenario.run.controllers[0]);
    let domain = match ros::domain_id(args.domain) {
        Ok(d) => d,
        Err(e) => {
            log(me, &format!("error: {e}"));
            return Err(exit::BAD_INPUT);
        }
    };
    Ok(Plan { scenario_path, scenario, ids, law, domain, timeout, startup_timeout })
}

/// The batch topics of a process (`--batch`), shared by its hosted vehicles' links.
type SharedBatch = Rc<RefCell<VehicleBatch>>;

/// One node per hosted vehicle on `context`, with its links and telemetry publishers;
/// with `--batch`, also the process's batch topics (owned by the first vehicle's node).
fn host_vehicles(
    args: &Args,
    plan: &Plan,
    context: &ros2_client::Context,
    waiter: &mut Waiter,
) -> Result<(Vec<Hosted>, Option<SharedBatch>)> {
    let (ids, scenario, law) = (&plan.ids, &plan.scenario, plan.law);
    let qos = args.lockstep.lockstep_qos;
    let mut hosted = Vec::with_capacity(ids.len());
    let mut batch: Option<Rc<RefCell<VehicleBatch>>> = None;
    for (k, &id) in ids.iter().enumerate() {
        let role = if id == 0 { "leader" } else { "follower" };
        let mut node = RosNode::on_context(
            context,
            k == 0,
            &names::vehicle_namespace(id),
            names::VEHICLE_NODE,
            &[
                ("id", ParameterValue::Integer(id as i64)),
                ("role", ParameterValue::String(role.into())),
                ("controller", ParameterValue::String(law.name().into())),
                ("scenario", ParameterValue::String(plan.scenario_path.display().to_string())),
                // α, β, γ in use; empty until a follower holds its gains (the leader uses none).
                ("gains", ParameterValue::DoubleArray(Vec::new())),
                ("gains_certified", ParameterValue::Boolean(false)),
            ],
        )?;
        let link = if args.batch {
            if batch.is_none() {
                let b = VehicleBatch::new(&mut node, ids, scenario.vehicles(), qos, waiter)?;
                batch = Some(Rc::new(RefCell::new(b)));
            }
            DdsVehicleLink::batched(batch.as_ref().context("made above")?, id).context("a hosted id")?
        } else {
            DdsVehicleLink::new(&mut node, id, qos, waiter)?
        };
        let trail = Trail::new(&mut node, id)?;
        let me = names::vehicle_node(id);
        let hosts =
            if ids.len() > 1 { format!(", one of {} vehicles in this process", ids.len()) } else { String::new() };
        log(
            &me,
            &format!(
                "domain {}, {role}{hosts}, controller {}, scenario {:?} ({} steps)",
                plan.domain,
                law.name(),
                scenario.name,
                scenario.run.steps()
            ),
        );
        hosted.push(Hosted { id, me, node, link, trail, outcome: None });
    }
    Ok((hosted, batch))
}

/// Followers move only with certified gains, each checked by its own node (one after
/// the other: the formation waits at step 0 for all of them anyway). The scenario with
/// the gains to run, or Err(exit code).
fn wait_for_gains(
    hosted: &mut [Hosted],
    scenario: Scenario,
    law: ControlLaw,
    args: &Args,
) -> Result<std::result::Result<Scenario, u8>> {
    let mut gains = None;
    for h in hosted.iter_mut().filter(|h| h.id != 0) {
        match obtain_gains(&mut h.node, &scenario, law, args, &h.me)? {
            // Always the scenario's own gains (nodes/src/gains.rs refuses others).
            Ok(g) => gains = Some(g),
            Err(code) => return Ok(Err(code)),
        }
    }
    let mut scenario = scenario;
    if let Some(g) = gains {
        scenario.gains = g;
    }
    Ok(Ok(scenario))
}

/// The lockstep: one loop polls every hosted vehicle until each has an outcome; each
/// steps only on its own go, so the order in which they are polled changes nothing but
/// latency. Returns where the process's time went once every hosted vehicle had
/// started: polling (taking, checks, `Agent::step`, the packet, telemetry) and waiting.
fn step_loop(
    hosted: &mut [Hosted],
    vehicles: &mut [(VehicleNode, Vehicle)],
    batch: Option<&Rc<RefCell<VehicleBatch>>>,
    waiter: &mut Waiter,
    clock: &WallClock,
    every: Every,
    me: &str,
) -> (Duration, Duration) {
    let (mut polling, mut waiting, mut timing) = (Duration::ZERO, Duration::ZERO, false);
    loop {
        if !timing && vehicles.iter().all(|(v, _)| v.started_at.is_some()) {
            (timing, polling, waiting) = (true, Duration::ZERO, Duration::ZERO);
        }
        let t0 = Instant::now();
        let now = clock.now();
        let mut until: Option<Duration> = None;
        let mut progressed = false;
        if let Some(b) = batch {
            progressed |= b.borrow_mut().pump(me) > 0;
        }
        for (h, (vehicle, actuator_model)) in hosted.iter_mut().zip(vehicles.iter_mut()) {
            if h.outcome.is_some() {
                continue;
            }
            let Hosted { id, link, trail, .. } = &mut *h;
            let id = *id;
            let taken = link.taken;
            let poll = vehicle.poll(link, now, |step| trail.on_step(id, step, actuator_model, every));
            progressed |= link.taken != taken;
            match poll {
                Poll::Ready(o) => h.outcome = Some(o),
                Poll::Pending { until: u } => until = Some(until.map_or(u, |t| t.min(u))),
            }
        }
        if let Some(b) = batch {
            b.borrow_mut().flush();
        }
        if progressed {
            waiter.progress();
        }
        polling += t0.elapsed();
        match until {
            None => return (polling, waiting),
            Some(u) => {
                let t1 = Instant::now();
                waiter.idle(clock.instant(u));
                waiting += t1.elapsed();
            }
        }
    }
}

/// What every hosted vehicle's summary needs to know of the run.
struct Ended<'a> {
    steps: u64,
    law: ControlLaw,
    domain: u16,
    /// Vehicles in this process.
    hosted: usize,
    clock: &'a WallClock,
}

/// Says how vehicle `h`'s run ended (writing its CSV when complete) and returns its
/// exit code.
fn summarize(h: &mut Hosted, vehicle: &VehicleNode, args: &Args, run: &Ended) -> Result<u8> {
    let (id, me) = (h.id, h.me.as_str());
    if vehicle.refused.total() > 0 {
        log(me, &format!("refused delivery lists: {}", vehicle.refused.summary()));
    }
    if vehicle.ignored.total() > 0 {
        log(me, &format!("ignored delivery lists: {}", vehicle.ignored.summary()));
    }
    let (refused, ignored) = (vehicle.refused.total(), vehicle.ignored.total());
    Ok(match h.outcome.take().context("every vehicle ends with an outcome")? {
        VehicleOutcome::Complete => {
            let wall = vehicle.started_at.map_or(0.0, |t| run.clock.now().saturating_sub(t).as_secs_f64());
            if let Some(dir) = &args.run_dir {
                write_csv(dir, id, &h.trail.records, &h.trail.channel_states)?;
            }
            report(me, run.steps, wall, &mut h.trail.timing, vehicle.rejoins, run.hosted, (refused, ignored));
            if id != 0 {
                let law = run.law;
                let certificate = if args.allow_uncertified {
                    "UNCERTIFIED gains (--allow-uncertified)".to_string()
                } else {
                    format!("gains certified for the {law} law (proof verified by this follower)")
                };
                log(me, &format!("ran the {law} law with {certificate}"));
            }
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
                    "no go for step {next} on {} from /{} within {:.1} s: is the acoustic-channel node running on domain {}?",
                    h.link.rx_topic(),
                    names::CHANNEL_NODE,
                    waited.as_secs_f64(),
                    run.domain
                ),
            );
            exit::TIMEOUT
        }
    })
}

/// A follower's gains: certified ones from the lmi-tool topic whose proof verifies for
/// this scenario (`formation_nodes::gains`), or (with `--allow-uncertified`) the
/// scenario's. Err(exit code) when it must not move.
fn obtain_gains(
    node: &mut RosNode,
    scenario: &Scenario,
    law: ControlLaw,
    args: &Args,
    me: &str,
) -> Result<std::result::Result<Gains, u8>> {
    if args.allow_uncertified {
        log(
            me,
            &format!(
                "!!! --allow-uncertified: the {law} law moves with the scenario's gains {:?} WITHOUT an LMI certificate !!!",
                scenario.gains
            ),
        );
        node.set_parameter(
            "gains",
            ParameterValue::DoubleArray(vec![scenario.gains.alpha, scenario.gains.beta, scenario.gains.gamma]),
        );
        return Ok(Ok(scenario.gains));
    }
    formation_nodes::gains::await_certified_gains(node, scenario, law, args.startup_timeout, me)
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
