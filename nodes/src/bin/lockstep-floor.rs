//! `lockstep-floor`: the DDS floor under the lockstep — the same messages, topics' QoS,
//! waiting and resend as the formation's step protocol, with no simulation, no
//! checks and no telemetry. A `hub` sends each of V "vehicles" a `DeliveryList` go
//! for step n on its own topic and waits for every vehicle's `AcousticPacket` of step
//! n before it sends n + 1; `echo` processes host the vehicles (`--ids`, one DDS
//! participant per process, as `auv-node --ids`) and answer each go at once.
//!
//! What it is for: the formation's lockstep cannot be faster than this on the same
//! machines and the same process layout, so `(formation step time) / (floor step
//! time)` is the protocol's and the simulation's overhead, and the floor itself is
//! what DDS costs (nodes/benches/fleet.rs; docs/distributed.md "Fleet scale"). On
//! real machines it measures the network before a formation is put on it.
//!
//! Topics live under /lockstep_floor/ so a floor can run beside a formation.

use anyhow::Result;
use clap::{Parser, Subcommand};
use formation_nodes::convert;
use formation_nodes::ids;
use formation_nodes::msg::{AcousticPacket, DeliveryBatch, DeliveryList, PacketBatch};
use formation_nodes::ros::{self, log, RosNode, Waiter};
use formation_nodes::{exit, percentile};
use ros2_client::{Publisher, Subscription};
use std::process::ExitCode;
use std::time::{Duration, Instant};

/// The largest formation a floor is run for (the nodes' own scenario bound is larger;
/// this keeps a typo from opening thousands of topics).
const MAX_VEHICLES: usize = 1024;
/// The most steps one floor run may take (bounds its memory: 4 bytes a step).
const MAX_STEPS: u64 = 10_000_000;
/// How long the hub waits for a step's answers once running (the channel's default).
const RUNNING_TIMEOUT: Duration = Duration::from_secs(30);

#[derive(Parser, Debug)]
#[command(name = "lockstep-floor", version)]
struct Args {
    #[command(subcommand)]
    role: Role,
    /// DDS domain (default: ROS_DOMAIN_ID, else 0).
    #[arg(long, global = true, allow_negative_numbers = true)]
    domain: Option<u16>,
    /// Seconds to wait for every vehicle's first answer (discovery).
    #[arg(long, global = true, default_value_t = 120.0, allow_negative_numbers = true)]
    startup_timeout: f64,
    /// Batched, as the formation's --batch: one message with every go of a step, and
    /// one with each echo process's answers (every process of a floor alike).
    #[arg(long, global = true)]
    batch: bool,
    #[command(flatten)]
    lockstep: ros::LockstepArgs,
}

/// The flags of both roles, checked.
struct Floor {
    domain: Option<u16>,
    startup: Duration,
    batch: bool,
    lockstep: ros::LockstepArgs,
}

#[derive(Subcommand, Debug)]
enum Role {
    /// The channel's side: sends the goes, waits for every answer, reports the step time.
    Hub {
        /// How many vehicles answer (ids 0 … V − 1).
        #[arg(long, allow_negative_numbers = true)]
        vehicles: usize,
        /// Lockstep steps to time (after step 0, which waits for discovery).
        #[arg(long, allow_negative_numbers = true)]
        steps: u64,
    },
    /// The vehicles' side: answers every go of the vehicles it hosts.
    Echo {
        /// Vehicle ids hosted by this process, like 0-16 or 1,3,5-8.
        #[arg(long, value_parser = ids::parse_list)]
        ids: ids::List,
    },
}

fn main() -> ExitCode {
    let args = Args::parse();
    let me = "/lockstep_floor";
    // Checked once for both roles: a flag that is not a time is one line, exit 2.
    let startup = match formation_nodes::seconds("--startup-timeout", args.startup_timeout) {
        Ok(s) => s,
        Err(e) => {
            log(me, &format!("error: {e}"));
            return ExitCode::from(exit::BAD_INPUT);
        }
    };
    let floor = Floor { domain: args.domain, startup, batch: args.batch, lockstep: args.lockstep };
    let r = match args.role {
        Role::Hub { vehicles, steps } => hub(&floor, vehicles, steps),
        Role::Echo { ref ids } => echo(&floor, ids),
    };
    match r {
        Ok(code) => ExitCode::from(code),
        Err(e) => {
            log(me, &format!("error: {e:#}"));
            ExitCode::from(exit::of_error(&e))
        }
    }
}

const RX_BATCH: &str = "/lockstep_floor/rx_batch";
const TX_BATCH: &str = "/lockstep_floor/tx_batch";

/// The hub's side: the goes out, the answers in (per vehicle, or batched).
enum HubRoute {
    PerVehicle { answers: Vec<Subscription<AcousticPacket>>, goes: Vec<Publisher<DeliveryList>> },
    Batched { answers: Subscription<PacketBatch>, goes: Publisher<DeliveryBatch> },
}

impl HubRoute {
    /// The hub's topics for `vehicles`, registered with `waiter`.
    fn new(node: &mut RosNode, vehicles: usize, floor: &Floor, waiter: &mut Waiter) -> Result<Self> {
        let qos = ros::lockstep_qos(floor.lockstep.lockstep_qos);
        Ok(if floor.batch {
            let mut answers = node.subscription::<PacketBatch>(TX_BATCH, qos.clone())?;
            waiter.register(&mut answers, 0)?;
            HubRoute::Batched { answers, goes: node.publisher::<DeliveryBatch>(RX_BATCH, qos)? }
        } else {
            let mut answers: Vec<Subscription<AcousticPacket>> = Vec::with_capacity(vehicles);
            for v in 0..vehicles {
                let mut s = node.subscription::<AcousticPacket>(&tx(v), qos.clone())?;
                waiter.register(&mut s, v)?;
                answers.push(s);
            }
            let goes =
                (0..vehicles).map(|v| node.publisher::<DeliveryList>(&rx(v), qos.clone())).collect::<Result<_>>()?;
            HubRoute::PerVehicle { answers, goes }
        })
    }

    /// Sends the go of step n (or END/ABORT) to the vehicles `to`.
    fn send(&self, to: impl Iterator<Item = usize>, step: u64, status: u8) {
        match self {
            HubRoute::PerVehicle { goes, .. } => {
                for v in to {
                    ros::publish(&goes[v], go(v, step, status));
                }
            }
            HubRoute::Batched { goes, .. } => {
                ros::publish(goes, DeliveryBatch { step, lists: to.map(|v| go(v, step, status)).collect() });
            }
        }
    }
    /// Sends the go of step n again to the vehicles not `answered`; returns how many.
    fn resend(&self, answered: &[bool], n: u64) -> u64 {
        let late: Vec<usize> = (0..answered.len()).filter(|&v| !answered[v]).collect();
        let resent = late.len() as u64;
        self.send(late.into_iter(), n, DeliveryList::STATUS_GO);
        resent
    }

    /// Every answer waiting, as (vehicle of its topic or claimed, step).
    fn take(&self, mut f: impl FnMut(usize, u64)) {
        match self {
            HubRoute::PerVehicle { answers, .. } => {
                for (v, s) in answers.iter().enumerate() {
                    while let Ok(Some((a, _))) = s.take() {
                        if a.sender as usize == v {
                            f(v, a.step);
                        }
                    }
                }
            }
            HubRoute::Batched { answers, .. } => {
                while let Ok(Some((b, _))) = answers.take() {
                    for a in b.packets {
                        f(a.sender as usize, a.step);
                    }
                }
            }
        }
    }
}

fn tx(v: usize) -> String {
    format!("/lockstep_floor/auv{v}/tx")
}
fn rx(v: usize) -> String {
    format!("/lockstep_floor/auv{v}/rx")
}

fn go(v: usize, step: u64, status: u8) -> DeliveryList {
    DeliveryList {
        header: convert::header(step as f64, convert::WORLD_FRAME),
        status,
        receiver: v as u32,
        step,
        topology: 0,
        delay: 0.0,
        deliveries: Vec::new(),
        reason: String::new(),
        absent: Vec::new(),
        resume: Vec::new(),
    }
}

fn hub(floor: &Floor, vehicles: usize, steps: u64) -> Result<u8> {
    let me = "/lockstep_floor/hub";
    if vehicles == 0 || vehicles > MAX_VEHICLES {
        log(me, &format!("error: --vehicles {vehicles}: give 1 to {MAX_VEHICLES}"));
        return Ok(exit::BAD_INPUT);
    }
    if steps == 0 || steps > MAX_STEPS {
        log(me, &format!("error: --steps {steps}: give 1 to {MAX_STEPS}"));
        return Ok(exit::BAD_INPUT);
    }
    let domain = match ros::domain_id(floor.domain) {
        Ok(d) => d,
        Err(e) => {
            log(me, &format!("error: {e}"));
            return Ok(exit::BAD_INPUT);
        }
    };
    let mut node = RosNode::new(domain, "/lockstep_floor", "hub", &[])?;
    let mut waiter = Waiter::with(floor.lockstep.waiter())?;
    let route = HubRoute::new(&mut node, vehicles, floor, &mut waiter)?;
    let batch = floor.batch;
    log(
        me,
        &format!(
            "domain {domain}: {vehicles} vehicles, {steps} steps{}; waiting for every answer to step 0",
            if batch { ", batched" } else { "" }
        ),
    );
    let run = match hub_loop(&route, &mut waiter, vehicles, steps, floor.startup) {
        Ok(run) => run,
        Err(failure) => {
            log(me, &failure.line(floor, domain));
            end(&route, vehicles, failure.step, DeliveryList::STATUS_ABORT);
            return Ok(exit::TIMEOUT);
        }
    };
    let wall = run.started.map_or(0.0, |t| t.elapsed().as_secs_f64());
    end(&route, vehicles, steps, DeliveryList::STATUS_END);
    let mut step_us = run.step_us;
    step_us.sort_unstable();
    println!(
        "lockstep-floor: {steps} steps in {wall:.3} s wall, {:.2} s CPU ({:.0} µs/step; median {} µs, p99 {} µs); {vehicles} vehicles{}; resends {}",
        formation_nodes::cpu_seconds(),
        wall * 1e6 / steps as f64,
        percentile(&step_us, 50.0),
        percentile(&step_us, 99.0),
        if batch { ", batched" } else { "" },
        run.resends,
    );
    Ok(0)
}

/// A hub's timed run: when step 0 was answered, each later step's time, resends.
struct HubRun {
    started: Option<Instant>,
    step_us: Vec<u32>,
    resends: u64,
}

/// Vehicles that did not answer step `step` in time.
struct HubFailure {
    step: u64,
    missing: Vec<usize>,
}

impl HubFailure {
    /// The `error:` line naming the vehicles and what to do.
    fn line(&self, floor: &Floor, domain: u16) -> String {
        let (when, fix) = match self.step {
            0 => (
                format!("within {} s", floor.startup.as_secs_f64()),
                format!(
                    "; start their echo processes on domain {domain}{}",
                    if floor.batch { " with --batch" } else { "" }
                ),
            ),
            n => (format!("step {n} within {} s", RUNNING_TIMEOUT.as_secs()), "; aborting".to_string()),
        };
        let who: Vec<String> = self.missing.iter().map(|v| v.to_string()).collect();
        format!("error: vehicles {} did not answer {when}{fix}", who.join(","))
    }
}

/// The lockstep of the floor: the goes of step n to every vehicle, resent to the late
/// ones, until every vehicle answered n; then n + 1, up to `steps`.
fn hub_loop(
    route: &HubRoute,
    waiter: &mut Waiter,
    vehicles: usize,
    steps: u64,
    startup: Duration,
) -> std::result::Result<HubRun, HubFailure> {
    let me = "/lockstep_floor/hub";
    let mut answered = vec![false; vehicles];
    let mut run = HubRun { started: None, step_us: Vec::with_capacity(steps as usize), resends: 0 };
    let (mut n, mut missing) = (0u64, vehicles);
    let began = Instant::now();
    // The first go of the step in flight (its time), and its last (re)send.
    let (mut go_at, mut sent_at) = (Instant::now(), Instant::now());
    route.send(0..vehicles, 0, DeliveryList::STATUS_GO);
    loop {
        let mut progressed = false;
        route.take(|v, step| {
            progressed = true;
            if v < vehicles && step == n && !std::mem::replace(&mut answered[v], true) {
                missing -= 1;
            }
        });
        if progressed {
            waiter.progress();
        }
        let now = Instant::now();
        if missing == 0 {
            match run.started {
                None => {
                    log(me, "every vehicle answered step 0: timing starts");
                    run.started = Some(now);
                }
                Some(_) => run.step_us.push(now.duration_since(go_at).as_micros().min(u32::MAX as u128) as u32),
            }
            if n == steps {
                return Ok(run);
            }
            n += 1;
            answered.iter_mut().for_each(|a| *a = false);
            missing = vehicles;
            route.send(0..vehicles, n, DeliveryList::STATUS_GO);
            (go_at, sent_at) = (now, now);
            continue;
        }
        // The protocol's resend (the lockstep's 20 ms; 200 ms while nodes start).
        let interval = Duration::from_millis(if n == 0 { 200 } else { 20 });
        if now.duration_since(sent_at) >= interval {
            run.resends += route.resend(&answered, n);
            sent_at = now;
        }
        // Running: an echo gone for the lockstep's default timeout ends the floor.
        let late =
            (n > 0 && now.duration_since(go_at) > RUNNING_TIMEOUT) || (n == 0 && now.duration_since(began) > startup);
        if late {
            return Err(HubFailure { step: n, missing: (0..vehicles).filter(|&v| !answered[v]).collect() });
        }
        waiter.idle(sent_at + interval);
    }
}

/// END (or ABORT) a few times over 0.15 s, so an echo whose copy got lost hears it.
fn end(route: &HubRoute, vehicles: usize, n: u64, status: u8) {
    for _ in 0..3 {
        route.send(0..vehicles, n, status);
        std::thread::sleep(Duration::from_millis(50));
    }
}

fn echo(floor: &Floor, list: &ids::List) -> Result<u8> {
    let me = "/lockstep_floor/echo";
    let vehicles = match ids::expand(&list.0, MAX_VEHICLES) {
        Ok(v) => v,
        Err(e) => {
            log(me, &format!("error: {e} (a floor has at most {MAX_VEHICLES} vehicles)"));
            return Ok(exit::BAD_INPUT);
        }
    };
    let domain = match ros::domain_id(floor.domain) {
        Ok(d) => d,
        Err(e) => {
            log(me, &format!("error: {e}"));
            return Ok(exit::BAD_INPUT);
        }
    };
    let context = ros::participant(None, domain, me)?;
    let mut waiter = Waiter::with(floor.lockstep.waiter())?;
    let topics = EchoTopics::new(&context, &vehicles, floor, &mut waiter)?;
    let batch = floor.batch;
    log(me, &format!("domain {domain}: answering for vehicles {:?}{}", list.0, if batch { ", batched" } else { "" }));
    let mut done = vec![false; topics.hosted.len()];
    let mut aborted = false;
    let mut last = Instant::now();
    let silence = floor.startup.max(Duration::from_secs(10));
    while done.iter().any(|d| !d) {
        let progressed = topics.answer(&mut done, &mut aborted);
        let now = Instant::now();
        if progressed {
            waiter.progress();
            last = now;
        } else if now.duration_since(last) > silence {
            log(
                me,
                &format!("error: no go for {:.0} s; is the hub running on domain {domain}?", silence.as_secs_f64()),
            );
            return Ok(exit::TIMEOUT);
        }
        waiter.idle(now + Duration::from_millis(20));
    }
    if aborted {
        log(me, "the hub aborted the floor");
        return Ok(exit::ABORTED);
    }
    Ok(0)
}

/// A vehicle's own go and answer topics.
type OwnTopics = (Subscription<DeliveryList>, Publisher<AcousticPacket>);

/// An echo process's vehicles: per vehicle its id, its node (kept alive) and its own
/// topics unless batched; the process's batch topics when batched.
struct EchoTopics {
    hosted: Vec<(usize, RosNode, Option<OwnTopics>)>,
    /// Hosted slot of each vehicle id.
    slot: Vec<Option<usize>>,
    batch: Option<(Subscription<DeliveryBatch>, Publisher<PacketBatch>)>,
}

impl EchoTopics {
    fn new(context: &ros2_client::Context, vehicles: &[usize], floor: &Floor, waiter: &mut Waiter) -> Result<Self> {
        let qos = ros::lockstep_qos(floor.lockstep.lockstep_qos);
        let mut topics =
            EchoTopics { hosted: Vec::with_capacity(vehicles.len()), slot: vec![None; MAX_VEHICLES], batch: None };
        for (k, &v) in vehicles.iter().enumerate() {
            let mut node = RosNode::on_context(context, k == 0, &format!("/lockstep_floor/auv{v}"), "echo", &[])?;
            topics.slot[v] = Some(k);
            let own = if floor.batch {
                if topics.batch.is_none() {
                    let mut goes = node.subscription::<DeliveryBatch>(RX_BATCH, qos.clone())?;
                    waiter.register(&mut goes, 0)?;
                    topics.batch = Some((goes, node.publisher::<PacketBatch>(TX_BATCH, qos.clone())?));
                }
                None
            } else {
                let mut goes = node.subscription::<DeliveryList>(&rx(v), qos.clone())?;
                waiter.register(&mut goes, k)?;
                Some((goes, node.publisher::<AcousticPacket>(&tx(v), qos.clone())?))
            };
            topics.hosted.push((v, node, own));
        }
        Ok(topics)
    }

    /// Answers every go waiting; marks the hosted vehicles told END or ABORT `done`
    /// (and `aborted` on an ABORT). Returns whether anything was taken.
    fn answer(&self, done: &mut [bool], aborted: &mut bool) -> bool {
        let answer = |g: &DeliveryList, v: usize| AcousticPacket {
            header: g.header.clone(),
            sender: v as u32,
            step: g.step,
            eta: [0.0; 5],
            eta_dot: [0.0; 5],
            eta_ddot: [0.0; 5],
        };
        let mut progressed = false;
        if let Some((goes, answers)) = &self.batch {
            let mut out = Vec::new();
            while let Ok(Some((b, _))) = goes.take() {
                progressed = true;
                for g in &b.lists {
                    let Some(k) = self.slot.get(g.receiver as usize).copied().flatten() else { continue };
                    if g.status == DeliveryList::STATUS_ABORT {
                        *aborted = true;
                    }
                    if g.status != DeliveryList::STATUS_GO {
                        done[k] = true;
                    } else {
                        out.push(answer(g, self.hosted[k].0));
                    }
                }
            }
            if !out.is_empty() {
                ros::publish(answers, PacketBatch { packets: out });
            }
        }
        for (k, (v, _, own)) in self.hosted.iter().enumerate() {
            let Some((goes, answers)) = own else { continue };
            while let Ok(Some((g, _))) = goes.take() {
                progressed = true;
                if g.status == DeliveryList::STATUS_ABORT {
                    *aborted = true;
                }
                if g.status != DeliveryList::STATUS_GO {
                    done[k] = true;
                    continue;
                }
                ros::publish(answers, answer(&g, *v));
            }
        }
        progressed
    }
}
