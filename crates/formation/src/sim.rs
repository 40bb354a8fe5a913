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
use crate::control::{consensus_command, tracking_command, ControllerKind};
use crate::integrate::rk4_step;
use crate::linearization::{invert, output_acceleration};
use crate::metrics::{Metrics, MetricsAccumulator};
use crate::model::{kinematics, Actuators, State, Vehicle};
use crate::rng::{Rng, Stream};
use crate::scenario::Scenario;
use crate::Vector5;

/// What one agent did at one step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepRecord {
    pub step: u64,
    pub time: f64,
    pub eta: Vector5,
    pub eta_dot: Vector5,
    pub eta_ddot: Vector5,
    /// Body velocity ν.
    pub nu: Vector5,
    /// Linearized control input U.
    pub u_cmd: Vector5,
    /// Applied actuator inputs (T_u, T_v, T_w in N; δ_s, δ_r in rad).
    pub actuators: Actuators,
    pub saturated: u8,
    pub authority: u8,
    /// Deliveries used (links heard) at this step.
    pub heard: u8,
}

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
    kind: ControllerKind,
    scenario: std::sync::Arc<Scenario>,
}

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum AgentError {
    #[error("vehicle {id} is not in the scenario: it has vehicles 0 (leader) to {max}")]
    UnknownVehicle { id: usize, max: usize },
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
    pub fn new(scenario: std::sync::Arc<Scenario>, id: usize, kind: ControllerKind) -> Result<Self, AgentError> {
        if id >= scenario.vehicles() {
            return Err(AgentError::UnknownVehicle { id, max: scenario.followers() });
        }
        let state = initial_states(&scenario)[id];
        let role = if id == 0 {
            Role::Leader
        } else {
            Role::Follower { own: PacketHistory::new(scenario.channel.history_len()) }
        };
        Ok(Self { id, role, vehicle: Vehicle::new(scenario.vehicle.clone()), state, kind, scenario })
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

    /// One control step (see the module doc). Deliveries of another step than m(n) or
    /// to another receiver are ignored.
    pub fn step(&mut self, n: u64, deliveries: &[Delivery]) -> (Packet, StepRecord) {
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
                        let used: Vec<Delivery> = deliveries
                            .iter()
                            .filter(|d| d.receiver == self.id && Some(d.packet.step) == delayed)
                            .copied()
                            .collect();
                        heard = used.len() as u8;
                        // The own η̈ on the same schedule as the neighbours' (channel docs).
                        let own_acceleration = s.channel.acceleration(n, own_packet, own);
                        consensus_command(self.kind, &s.gains, own_packet, &own_acceleration, &used, &s.offsets)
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
        (packet, record)
    }
}

/// What a run keeps: every `record_every`-th step of every vehicle, the topology in
/// force at those steps, and the metrics over all steps.
#[derive(Clone, Debug)]
pub struct RunOutput {
    pub kind: ControllerKind,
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
}

/// Runs the whole scenario in one process with the given follower law.
pub fn run(scenario: &Scenario, kind: ControllerKind, mut progress: impl FnMut(u64, u64)) -> RunOutput {
    let shared = std::sync::Arc::new(scenario.clone());
    let mut agents: Vec<Agent> =
        (0..scenario.vehicles()).map(|id| Agent::new(shared.clone(), id, kind).expect("ids in range")).collect();
    let schedule =
        crate::topology::SwitchingSchedule::sample(&scenario.rates, scenario.switching_ends, scenario.run.seed);
    let mut channel = AcousticChannel::new(scenario.channel, scenario.vehicles());
    let steps = scenario.run.steps();
    let every = scenario.run.record_every;
    let mut out = RunOutput {
        kind,
        records: vec![Vec::new(); scenario.vehicles()],
        channel: Vec::new(),
        switches: schedule.switches.clone(),
        metrics: Metrics::default(),
        diverged: None,
        errors: vec![Vec::new(); scenario.followers()],
    };
    let mut acc = MetricsAccumulator::new(scenario);
    let mut step_records = Vec::with_capacity(agents.len());
    for n in 0..steps {
        let t = n as f64 * scenario.run.control_period;
        let active = schedule.active_at(t);
        let topology = scenario.topology.get(active);
        step_records.clear();
        let mut packets = Vec::with_capacity(agents.len());
        for agent in agents.iter_mut() {
            let deliveries = channel.deliveries_to(n, agent.id, topology);
            let (packet, record) = agent.step(n, &deliveries);
            packets.push(packet);
            step_records.push(record);
        }
        for p in packets {
            channel.push(p);
        }
        let errors = acc.add(&step_records);
        if n % every == 0 {
            for (v, r) in step_records.iter().enumerate() {
                out.records[v].push(*r);
            }
            for (f, e) in errors.iter().enumerate() {
                out.errors[f].push(*e);
            }
            out.channel.push(crate::record::ChannelState { active, delay: scenario.channel.delay.at(t) });
        }
        if n % 1000 == 0 {
            progress(n, steps);
        }
        if let Some(agent) = agents.iter().find(|a| !a.is_finite()) {
            out.diverged = Some((agent.id, t + scenario.run.control_period));
            break;
        }
    }
    progress(steps, steps);
    out.metrics = acc.finish();
    out
}
