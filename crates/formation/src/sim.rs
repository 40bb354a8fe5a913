//! Stepping the formation. [`Agent`] is one vehicle with its controller: the unit both
//! the in-process [`run`] and the distributed auv node step, so the two produce the same
//! numbers. One control step n of an agent:
//!
//! 1. take the deliveries of step n (packets of step m(n), see [`crate::channel`]);
//! 2. compute U (leader: tracker at t_n; follower: eq. 27, or zero while it has no own
//!    delayed packet yet, i.e. at n = 0);
//! 3. invert the linearization, saturate, and publish packet n (η, η̇, η̈ at t_n);
//! 4. integrate the model over one control period with the input held (RK4 substeps).

use crate::channel::{AcousticChannel, Delivery, Packet, PacketHistory};
use crate::control::{tracking_command, ControlLaw, Present};
use crate::integrate::rk4_step;
use crate::linearization::{invert, output_acceleration};
use crate::metrics::{Metrics, MetricsAccumulator};
use crate::model::{kinematics, State, Vehicle};
use crate::rng::{Rng, Stream};
use crate::scenario::Scenario;
use crate::Vector5;

/// Re-exported: the record lives in [`crate::record`], below both this module and
/// [`crate::metrics`], so that neither imports the other for it.
pub use crate::record::StepRecord;

#[derive(Clone, Debug)]
enum Role {
    Leader,
    Follower { own: PacketHistory },
}

/// One vehicle and its controller.
#[derive(Clone, Debug)]
pub struct Agent {
    pub id: usize,
    role: Role,
    vehicle: Vehicle,
    state: State,
    kind: ControlLaw,
    scenario: std::sync::Arc<Scenario>,
    /// The step this agent takes next: steps go 0, 1, 2, … exactly once each.
    next: u64,
}

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum AgentError {
    #[error("vehicle {id} is not in the scenario: it has vehicles 0 (leader) to {max}")]
    UnknownVehicle { id: usize, max: usize },
}

/// Why [`Agent::step`] refused a step; the agent is then unchanged.
#[derive(Clone, Copy, Debug, thiserror::Error, PartialEq)]
pub enum StepError {
    #[error("step {got} asked of a vehicle whose next step is {expected}")]
    OutOfOrder { expected: u64, got: u64 },
    #[error("a delivery for vehicle {receiver} handed to vehicle {id}")]
    WrongReceiver { id: usize, receiver: usize },
    #[error("a delivery from {0}")]
    UnknownSender(#[from] crate::control::UnknownVehicle),
    #[error("a delivery from vehicle {sender} to itself")]
    FromItself { sender: usize },
    #[error("a delivery of sender {sender}'s step {step} at step {n}, which delivers step {expected:?}")]
    WrongStep { sender: usize, step: u64, n: u64, expected: Option<u64> },
    #[error("two deliveries from sender {sender} in one step")]
    RepeatedSender { sender: usize },
    #[error("cannot resume from a state where the kinematics is singular (pitch ±90°)")]
    SingularResume,
}

/// Initial states of all vehicles: the leader on its path, followers drawn from the
/// scenario's ranges with the scenario seed (the same for every controller).
pub fn initial_states(s: &Scenario) -> Vec<State> {
    let mut rng = Rng::new(s.run.seed, Stream::InitialStates);
    let lead = s.leader.path.at(0.0);
    let j = kinematics(&lead.eta);
    let leader = State { eta: lead.eta, nu: j.lu().solve(&lead.eta_dot).expect("J invertible at θ = 0") };
    let mut out = vec![leader];
    let i = &s.initial;
    for _ in 0..s.followers() {
        let north = rng.range(i.north[0], i.north[1]);
        let east = rng.range(i.east[0], i.east[1]);
        let depth = rng.range(i.depth[0], i.depth[1]);
        let surge = rng.range(i.surge[0], i.surge[1]);
        let heading = rng.range(i.heading_deg[0], i.heading_deg[1]).to_radians();
        out.push(State {
            eta: Vector5::new(north, east, depth, 0.0, heading),
            nu: Vector5::new(surge, 0.0, 0.0, 0.0, 0.0),
        });
    }
    out
}

impl Agent {
    pub fn new(scenario: std::sync::Arc<Scenario>, id: usize, kind: ControlLaw) -> Result<Self, AgentError> {
        if id >= scenario.vehicles() {
            return Err(AgentError::UnknownVehicle { id, max: scenario.followers() });
        }
        let state = initial_states(&scenario)[id];
        let role = if id == 0 {
            Role::Leader
        } else {
            Role::Follower { own: PacketHistory::new(scenario.channel.history_len()) }
        };
        Ok(Self { id, role, vehicle: Vehicle::new(scenario.vehicle.clone()), state, kind, scenario, next: 0 })
    }

    pub fn state(&self) -> &State {
        &self.state
    }

    /// False once the integration has blown up (a NaN or infinite state).
    pub fn is_finite(&self) -> bool {
        self.state.eta.iter().chain(self.state.nu.iter()).all(|x| x.is_finite())
    }

    pub fn vehicle(&self) -> &Vehicle {
        &self.vehicle
    }

    pub fn scenario(&self) -> &std::sync::Arc<Scenario> {
        &self.scenario
    }

    /// The step this agent takes next.
    pub fn next_step(&self) -> u64 {
        self.next
    }

    /// Puts the agent back into a run at step `n` with the state of `packet` (its own
    /// last packet the channel accepted): η as sent, ν = J(η)⁻¹ η̇. A follower's own
    /// history restarts, so until its own packet of m(n') exists its command is zero, as
    /// at the start of a run. Refused (agent unchanged) for another vehicle's packet or a
    /// pitch where J is singular.
    pub fn resume(&mut self, n: u64, packet: &Packet) -> Result<(), StepError> {
        if packet.sender != self.id {
            return Err(StepError::WrongReceiver { id: self.id, receiver: packet.sender });
        }
        let nu = kinematics(&packet.eta).lu().solve(&packet.eta_dot).ok_or(StepError::SingularResume)?;
        self.state = State { eta: packet.eta, nu };
        if let Role::Follower { own } = &mut self.role {
            *own = PacketHistory::new(self.scenario.channel.history_len());
        }
        self.next = n;
        Ok(())
    }

    /// Checks that `deliveries` can be the input of step n: the next step, each for
    /// this vehicle, from another vehicle of the formation, of the delivered step m(n),
    /// one per sender. (Whether they are the *right* deliveries — the topology's links,
    /// plausible values — is [`crate::validation::check_deliveries`].)
    pub fn check_step(&self, n: u64, deliveries: &[Delivery]) -> Result<(), StepError> {
        if n != self.next {
            return Err(StepError::OutOfOrder { expected: self.next, got: n });
        }
        let vehicles = self.scenario.vehicles();
        let expected = self.scenario.channel.delivered_step(n);
        for (k, d) in deliveries.iter().enumerate() {
            let sender = d.packet.sender;
            if d.receiver != self.id {
                return Err(StepError::WrongReceiver { id: self.id, receiver: d.receiver });
            }
            if sender >= vehicles {
                return Err(crate::control::UnknownVehicle { id: sender, vehicles }.into());
            }
            if sender == self.id {
                return Err(StepError::FromItself { sender });
            }
            if Some(d.packet.step) != expected {
                return Err(StepError::WrongStep { sender, step: d.packet.step, n, expected });
            }
            if deliveries[..k].iter().any(|e| e.packet.sender == sender) {
                return Err(StepError::RepeatedSender { sender });
            }
        }
        Ok(())
    }

    /// One control step (see the module doc), refused unchanged by [`Agent::check_step`].
    pub fn step(&mut self, n: u64, deliveries: &[Delivery]) -> Result<(Packet, StepRecord), StepError> {
        self.check_step(n, deliveries)?;
        let s = &*self.scenario;
        let period = s.run.control_period;
        let t = n as f64 * period;
        let eta_dot = kinematics(&self.state.eta) * self.state.nu;
        let mut heard = 0u8;
        let u_cmd = match &self.role {
            Role::Leader => tracking_command(&s.leader.tracker, &s.leader.path.at(t), &self.state.eta, &eta_dot),
            Role::Follower { own } => {
                let delayed = s.channel.delivered_step(n);
                match delayed.and_then(|m| own.at(m)) {
                    Some(own_packet) => {
                        heard = deliveries.len().min(u8::MAX as usize) as u8;
                        // The own η̈ on the same schedule as the neighbours' (channel docs).
                        let own_acceleration = s.channel.acceleration(n, own_packet, own);
                        // Its own state now and the clock: the predictor's inputs.
                        let present = Present { step: n, period, eta: self.state.eta, eta_dot };
                        self.kind.command(&s.gains, &present, own_packet, &own_acceleration, deliveries, &s.offsets)?
                    }
                    None => Vector5::zeros(),
                }
            }
        };
        let inv = invert(&self.vehicle, &self.state, &u_cmd);
        let eta_ddot = output_acceleration(&self.vehicle, &self.state, &inv.applied);
        let packet = Packet { sender: self.id, step: n, eta: self.state.eta, eta_dot, eta_ddot };
        if let Role::Follower { own } = &mut self.role {
            own.push(packet);
        }
        let record = StepRecord {
            step: n,
            time: t,
            eta: self.state.eta,
            eta_dot,
            eta_ddot,
            nu: self.state.nu,
            u_cmd,
            actuators: inv.applied,
            saturated: inv.saturated,
            authority: inv.authority,
            heard,
        };
        let h = s.run.integration_step;
        let a = inv.applied;
        for _ in 0..s.run.substeps() {
            self.state = rk4_step(|x| self.vehicle.derivative(x, &a), &self.state, h);
        }
        self.next = n + 1;
        Ok((packet, record))
    }
}

/// What a run keeps: every `record_every`-th step of every vehicle, the topology in
/// force at those steps, and the metrics over all steps.
#[derive(Clone, Debug)]
pub struct RunOutput {
    pub kind: ControlLaw,
    /// records[vehicle][k]
    pub records: Vec<Vec<StepRecord>>,
    /// Topology in force and delay τ(t) at the recorded steps.
    pub channel: Vec<crate::record::ChannelState>,
    pub switches: Vec<(f64, usize)>,
    pub metrics: Metrics,
    /// Set if a vehicle's state stopped being finite: (vehicle, time). The run stops there.
    pub diverged: Option<(usize, f64)>,
    /// Formation error of each follower at the recorded steps: errors[follower-1][k].
    pub errors: Vec<Vec<f64>>,
    /// The modem channel's frames per listening link, by fate (`None`: the paper's channel).
    pub link_stats: Option<Vec<crate::modem::LinkStats>>,
    /// The modem channel's frames of every cycle (when recording), for the link figures.
    pub frames: Vec<crate::modem::Frame>,
}

/// What [`run_with`] keeps and when it stops early.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RunOptions {
    /// Keep every `record_every`-th step (time series); `false` keeps only the metrics
    /// (a campaign's runs).
    pub record: bool,
    /// Stop as diverged once a follower's formation error exceeds this (m); a state that
    /// is not finite always stops the run.
    pub diverged_error: f64,
}

impl Default for RunOptions {
    fn default() -> Self {
        RunOptions { record: true, diverged_error: f64::INFINITY }
    }
}

/// Runs the whole scenario in one process with the given follower law.
pub fn run(scenario: &Scenario, kind: ControlLaw, progress: impl FnMut(u64, u64)) -> RunOutput {
    run_with(scenario, kind, RunOptions::default(), progress)
}

/// Where a run's recorded steps go as they are made: kept in memory ([`run_with`]) or
/// streamed (`formation-sim run` writes each row to its CSV at once, so its memory does
/// not grow with the run's length).
pub trait RecordSink {
    type Error;
    /// One recorded step (every `record_every`-th): each vehicle's record in id order,
    /// the channel state, and each follower's formation error.
    fn step(
        &mut self,
        records: &[StepRecord],
        channel: crate::record::ChannelState,
        errors: &[f64],
    ) -> Result<(), Self::Error>;
    /// The modem channel's frames of the cycle just ended.
    fn frames(&mut self, frames: &[crate::modem::Frame]) -> Result<(), Self::Error>;
}

/// The sink of [`run_with`]: everything in memory, as [`RunOutput`] holds it.
struct Kept {
    records: Vec<Vec<StepRecord>>,
    channel: Vec<crate::record::ChannelState>,
    errors: Vec<Vec<f64>>,
    frames: Vec<crate::modem::Frame>,
}

impl RecordSink for Kept {
    type Error = std::convert::Infallible;
    fn step(
        &mut self,
        records: &[StepRecord],
        channel: crate::record::ChannelState,
        errors: &[f64],
    ) -> Result<(), Self::Error> {
        for (v, r) in records.iter().enumerate() {
            self.records[v].push(*r);
        }
        for (f, e) in errors.iter().enumerate() {
            self.errors[f].push(*e);
        }
        self.channel.push(channel);
        Ok(())
    }
    fn frames(&mut self, frames: &[crate::modem::Frame]) -> Result<(), Self::Error> {
        self.frames.extend_from_slice(frames);
        Ok(())
    }
}

/// [`run`] with what to keep and when to stop ([`RunOptions`]).
pub fn run_with(
    scenario: &Scenario,
    kind: ControlLaw,
    options: RunOptions,
    progress: impl FnMut(u64, u64),
) -> RunOutput {
    let mut kept = Kept {
        records: vec![Vec::new(); scenario.vehicles()],
        channel: Vec::new(),
        errors: vec![Vec::new(); scenario.followers()],
        frames: Vec::new(),
    };
    let mut out = match run_into(scenario, kind, options, &mut kept, progress) {
        Ok(out) => out,
        Err(never) => match never {},
    };
    (out.records, out.channel, out.errors, out.frames) = (kept.records, kept.channel, kept.errors, kept.frames);
    out
}

/// [`run_with`], the recorded steps (and modem frames) handed to `sink` as they are made
/// instead of kept: the [`RunOutput`] returned has empty `records`, `channel`, `errors`
/// and `frames`. Stops at the sink's first error.
pub fn run_into<S: RecordSink>(
    scenario: &Scenario,
    kind: ControlLaw,
    options: RunOptions,
    sink: &mut S,
    mut progress: impl FnMut(u64, u64),
) -> Result<RunOutput, S::Error> {
    let shared = std::sync::Arc::new(scenario.clone());
    let mut agents: Vec<Agent> =
        (0..scenario.vehicles()).map(|id| Agent::new(shared.clone(), id, kind).expect("ids in range")).collect();
    let schedule =
        crate::topology::SwitchingSchedule::sample(&scenario.rates, scenario.switching_ends, scenario.run.seed);
    let mut channel = AcousticChannel::for_scenario(scenario);
    let steps = scenario.run.steps();
    let every = scenario.run.record_every;
    let mut out = RunOutput {
        kind,
        records: Vec::new(),
        channel: Vec::new(),
        switches: schedule.switches.clone(),
        metrics: Metrics::default(),
        diverged: None,
        errors: Vec::new(),
        link_stats: None,
        frames: Vec::new(),
    };
    let mut acc = MetricsAccumulator::new(scenario);
    let mut step_records = Vec::with_capacity(agents.len());
    for n in 0..steps {
        let t = n as f64 * scenario.run.control_period;
        let active = schedule.active_at(t);
        channel.begin_step(n);
        if options.record {
            if let Some(m) =
                channel.modem().filter(|_| scenario.channel.cycle_steps().is_some_and(|c| n > 0 && n % c == 0))
            {
                sink.frames(m.frames())?;
            }
        }
        let topology = channel.links_up(scenario.topology.get(active));
        step_records.clear();
        let mut packets = Vec::with_capacity(agents.len());
        for agent in agents.iter_mut() {
            let deliveries = channel.deliveries_to(n, agent.id, topology);
            let (packet, record) = agent.step(n, &deliveries).expect("the channel's own deliveries fit the step");
            packets.push(packet);
            step_records.push(record);
        }
        for p in packets {
            channel.push(p);
        }
        let errors = acc.add(&step_records);
        if options.record && n % every == 0 {
            sink.step(
                &step_records,
                crate::record::ChannelState { active, delay: scenario.channel.delay.at(t) },
                &errors,
            )?;
        }
        if n % 1000 == 0 {
            progress(n, steps);
        }
        if let Some(agent) = agents.iter().find(|a| !a.is_finite()) {
            out.diverged = Some((agent.id, t + scenario.run.control_period));
            break;
        }
        // `!(e <= bound)`: a NaN error stops the run too.
        if let Some(k) = errors.iter().position(|e| !(*e <= options.diverged_error)) {
            out.diverged = Some((k + 1, t));
            break;
        }
    }
    progress(steps, steps);
    out.metrics = acc.finish();
    out.link_stats = channel.modem().map(|m| m.stats().to_vec());
    Ok(out)
}
