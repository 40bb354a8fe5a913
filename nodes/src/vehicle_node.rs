//! A vehicle's side of the step protocol (docs/distributed.md), without DDS and without
//! a clock of its own: [`VehicleNode::poll`] takes what arrived on its [`VehicleLink`],
//! checks it, steps the [`Agent`] and answers, and says when to be polled again. The
//! `auv-node` binary drives it over DDS; the unit tests drive it over
//! [`crate::link::memory`] with simulated time.
//!
//! Everything from the wire is checked before it reaches the library: the lockstep
//! decision ([`decide`]), then the list itself ([`DeliveryGate`]: the topology in force,
//! exactly the prescribed links, plausible and continuous states), then
//! [`Agent::check_step`]. A refused list is counted by cause, logged the first time a
//! cause occurs, and never used; the genuine list (or the channel's resend) is taken
//! when it comes. A list no gate sees (for another vehicle, out of turn, or a repeat of
//! the step just taken that differs from the list taken: a forgery arriving after the
//! genuine one) is ignored, counted by cause ([`Ignored`]) and logged the first time.

use crate::convert;
use crate::link::{Poll, VehicleLink};
use crate::lockstep::{decide, Go, Ignored, IgnoredCounts, Refused};
use crate::msg::{AcousticPacket, DeliveryList};
use formation::channel::Packet;
use formation::sim::{Agent, StepRecord};
use formation::validation::{DeliveryGate, Refusal};
use std::time::Duration;

/// How a vehicle's run ended.
#[derive(Clone, Debug, PartialEq)]
pub enum VehicleOutcome {
    /// Every step taken; the channel said END.
    Complete,
    /// The channel aborted the run (the reason names the missing node).
    Aborted { at: u64, reason: String },
    /// No go for step `next` within `waited`.
    Silent { next: u64, waited: Duration },
}

/// Time limits of a vehicle (docs/distributed.md, "Missing nodes").
#[derive(Clone, Copy, Debug)]
pub struct VehicleTimes {
    /// Silence allowed while the run starts (before step 1 is taken).
    pub startup_silence: Duration,
    /// Silence allowed between goes once running.
    pub running_silence: Duration,
    /// Repeated goes for the step just taken are answered at most this often.
    pub resend_every: Duration,
}

/// What one step produced, for the driver's telemetry and records.
pub struct Stepped<'a> {
    pub record: &'a StepRecord,
    pub list: &'a DeliveryList,
}

pub struct VehicleNode {
    id: usize,
    steps: u64,
    period: f64,
    agent: Agent,
    gate: DeliveryGate,
    times: VehicleTimes,
    last_packet: Option<AcousticPacket>,
    resent_at: Option<Duration>,
    heard_at: Duration,
    /// When this process took its first step (the run's start for the wall-time report).
    pub started_at: Option<Duration>,
    /// Delivery lists refused, by cause.
    pub refused: Refused,
    /// Delivery lists ignored, by cause.
    pub ignored: IgnoredCounts,
    /// The list of the last step taken: a repeat of that step must equal it.
    last_list: Option<DeliveryList>,
    /// Times this vehicle was taken back into a paced run from another state.
    pub rejoins: u64,
    late_logged: bool,
    /// While the run starts (next step ≤ 1): when to say that this vehicle still waits.
    stall: crate::stall::StallReport,
    /// The last packets this process sent: a REJOIN may only resume an alive vehicle
    /// from one of its own states (a stranger's `resume` could put it anywhere).
    sent: std::collections::VecDeque<formation::channel::Packet>,
    log: Box<dyn FnMut(&str)>,
}

/// How many of its own last packets a vehicle remembers for a rejoin.
const REMEMBERED: usize = 64;

impl VehicleNode {
    /// `now`: the driver's time when the node starts waiting for its first go.
    pub fn new(agent: Agent, times: VehicleTimes, now: Duration, log: Box<dyn FnMut(&str)>) -> Self {
        let scenario = agent.scenario().clone();
        Self {
            id: agent.id,
            steps: scenario.run.steps(),
            period: scenario.run.control_period,
            gate: DeliveryGate::new(scenario, agent.id),
            agent,
            times,
            last_packet: None,
            resent_at: None,
            heard_at: now,
            started_at: None,
            refused: Refused::default(),
            ignored: IgnoredCounts::default(),
            last_list: None,
            rejoins: 0,
            late_logged: false,
            stall: crate::stall::StallReport::new(now),
            sent: std::collections::VecDeque::with_capacity(REMEMBERED),
            log,
        }
    }

    /// The step the vehicle takes next.
    pub fn next_step(&self) -> u64 {
        self.agent.next_step()
    }

    pub fn agent(&self) -> &Agent {
        &self.agent
    }

    fn refuse(&mut self, r: Refusal, m: &DeliveryList) {
        if self.refused.count(r) {
            (self.log)(&format!(
                "refused a delivery list for step {} ({}: {} deliveries, topology {}); further ones are only counted",
                m.step,
                r.describe(),
                m.deliveries.len(),
                m.topology
            ));
        }
    }

    fn ignore(&mut self, why: Ignored, m: &DeliveryList) {
        if self.ignored.count(why) {
            (self.log)(&format!(
                "ignored a delivery list for step {} (receiver {}, status {}: {}); further ones are only counted",
                m.step,
                m.receiver,
                m.status,
                why.describe()
            ));
        }
    }

    /// Takes everything that arrived, steps when a valid go came, and says when to be
    /// polled again. `on_step` publishes telemetry and keeps records.
    pub fn poll(
        &mut self,
        link: &mut impl VehicleLink,
        now: Duration,
        mut on_step: impl FnMut(Stepped<'_>),
    ) -> Poll<VehicleOutcome> {
        // At most this many messages per poll, so a flood cannot keep the node from its
        // own deadlines; the rest waits for the next poll, which comes at once.
        let mut budget = 64usize;
        while let Some(m) = link.take() {
            budget -= 1;
            let next = self.agent.next_step();
            match decide(self.id, next, self.steps, &m) {
                Go::Step(n) => {
                    if self.try_step(link, now, n, &m, None, &mut on_step) {
                        self.heard_at = now;
                        self.last_list = Some(m);
                    }
                }
                Go::Rejoin(n) => {
                    if self.try_step(link, now, n, &m, m.resume.first(), &mut on_step) {
                        self.heard_at = now;
                        self.last_list = Some(m);
                    }
                }
                Go::Resend(_) if self.last_list.as_ref().is_some_and(|l| *l != m) => {
                    self.ignore(Ignored::Altered, &m);
                }
                Go::Resend(_) => {
                    self.heard_at = now;
                    // Repeats queued while this vehicle was busy (e.g. waiting for its
                    // gains) are answered once, not once each.
                    if let Some(p) = &self.last_packet {
                        if self.resent_at.map_or(true, |t| now.saturating_sub(t) >= self.times.resend_every) {
                            link.send(p);
                            self.resent_at = Some(now);
                        }
                    }
                }
                Go::Late(n) => self.announce_restart(link, now, n),
                Go::End => return Poll::Ready(VehicleOutcome::Complete),
                Go::Abort(reason) => return Poll::Ready(VehicleOutcome::Aborted { at: next, reason }),
                Go::Ignore(why) => self.ignore(why, &m),
            }
            if budget == 0 {
                return Poll::Pending { until: now };
            }
        }
        self.wait(now)
    }

    /// Nothing more to take: silent for too long (the outcome), or when to be polled
    /// again (naming what it waits for while the run starts).
    fn wait(&mut self, now: Duration) -> Poll<VehicleOutcome> {
        let next = self.agent.next_step();
        let silence = if next <= 1 { self.times.startup_silence } else { self.times.running_silence };
        let waited = now.saturating_sub(self.heard_at);
        if waited >= silence {
            return Poll::Ready(VehicleOutcome::Silent { next, waited });
        }
        let mut until = self.heard_at + silence;
        if next <= 1 {
            if let Some(waiting) = self.stall.due(now) {
                let line = self.startup_wait(next, waiting);
                (self.log)(&line);
            }
            until = until.min(self.stall.next_due());
        }
        Poll::Pending { until }
    }

    /// What a vehicle still waiting at start-up says: what it waits for, since when.
    fn startup_wait(&self, next: u64, waiting: Duration) -> String {
        let s = waiting.as_secs_f64();
        if next == 0 {
            format!(
                "still waiting for the channel's go for step 0 after {s:.0} s: nothing usable heard from /{} yet (is it running on this domain? discovery, or DDS Security authentication in a secured run)",
                crate::names::CHANNEL_NODE
            )
        } else {
            format!(
                "still waiting for the channel's go for step 1 after {s:.0} s: this vehicle sent its packet 0; the channel waits for every vehicle's (its log names the missing ones; a follower first waits for its certified gains)"
            )
        }
    }

    /// A fresh process (next step 0) hears a go for a later step: it joined a run in
    /// progress. It tells the channel by sending its packet 0 (its initial state, from a
    /// copy of the agent, which stays at step 0): a paced run then takes it back, a
    /// lockstep run aborts naming it.
    fn announce_restart(&mut self, link: &mut impl VehicleLink, now: Duration, n: u64) {
        if !self.late_logged {
            (self.log)(&format!(
                "joined a run in progress (the channel is at step {n}, this vehicle at step 0): asking to be taken back (paced runs let a vehicle rejoin; a lockstep run aborts)"
            ));
            self.late_logged = true;
        }
        if self.resent_at.map_or(true, |t| now.saturating_sub(t) >= Duration::from_millis(200)) {
            let mut copy = self.agent.clone();
            if let Ok((p, _)) = copy.step(0, &[]) {
                link.send(&convert::packet_to_msg(&p, self.period));
                self.resent_at = Some(now);
            }
        }
    }

    /// The state a vehicle not at step `n` resumes from: only a REJOIN may move it to
    /// another step, and only with its own state. Ok(None): it is at step n already.
    fn resume_from(&self, n: u64, resume: Option<&AcousticPacket>) -> Result<Option<Packet>, Refusal> {
        if self.agent.next_step() == n {
            return Ok(None);
        }
        let p = resume.map(convert::packet_from_msg).ok_or(Refusal::WrongDeliveries)?;
        let vehicles = self.agent.scenario().vehicles();
        self.gate.bounds.check_packet(&p, vehicles)?;
        if p.sender != self.id || p.step >= n {
            return Err(Refusal::UnknownVehicle);
        }
        // A process that has stepped knows its own states: it resumes only from one of
        // them. (A fresh process cannot check; docs/distributed.md says so.)
        if self.agent.next_step() > 0 && !self.sent.contains(&p) {
            return Err(Refusal::Discontinuous);
        }
        Ok(Some(p))
    }

    /// Checks and takes step n of list `m`, resuming first from `resume` when this
    /// vehicle is not at step n (a rejoin). Returns whether the list was used.
    fn try_step(
        &mut self,
        link: &mut impl VehicleLink,
        now: Duration,
        n: u64,
        m: &DeliveryList,
        resume: Option<&AcousticPacket>,
        on_step: &mut impl FnMut(Stepped<'_>),
    ) -> bool {
        let deliveries: Vec<_> = m.deliveries.iter().map(|d| convert::delivery_from_msg(self.id, d)).collect();
        let absent: Vec<usize> = m.absent.iter().map(|&v| v as usize).collect();
        // Bounded lengths first: a list longer than the formation is refused unread.
        let vehicles = self.agent.scenario().vehicles();
        if m.absent.len() > vehicles || m.resume.len() > 1 {
            self.refuse(Refusal::WrongDeliveries, m);
            return false;
        }
        let resume = match self.resume_from(n, resume) {
            Ok(p) => p,
            Err(r) => {
                self.refuse(r, m);
                return false;
            }
        };
        if let Err(r) = self.gate.admit(n, m.topology as u64, &absent, &deliveries) {
            self.refuse(r, m);
            return false;
        }
        if let Some(p) = resume {
            if self.agent.resume(n, &p).is_err() {
                self.refuse(Refusal::OutOfBounds, m);
                return false;
            }
            self.rejoins += 1;
            (self.log)(&format!(
                "taken back into the run at step {n}, from the state of its step {} (the channel's last packet of it)",
                p.step
            ));
        }
        let (packet, record) = match self.agent.step(n, &deliveries) {
            Ok(x) => x,
            Err(_) => {
                // The gate checks more than check_step; this is belt and braces.
                self.refuse(Refusal::WrongDeliveries, m);
                return false;
            }
        };
        self.answer(link, now, packet);
        on_step(Stepped { record: &record, list: m });
        true
    }

    /// Sends the packet of the step just taken, and remembers it (for resends and rejoins).
    fn answer(&mut self, link: &mut impl VehicleLink, now: Duration, packet: Packet) {
        if self.started_at.is_none() {
            self.started_at = Some(now);
        }
        self.stall.restart(now);
        if self.sent.len() == REMEMBERED {
            self.sent.pop_front();
        }
        self.sent.push_back(packet);
        let pm = convert::packet_to_msg(&packet, self.period);
        link.send(&pm);
        self.last_packet = Some(pm);
        self.resent_at = Some(now);
    }
}
