//! The acoustic channel's side of the step protocol (docs/distributed.md), without DDS
//! and without a clock of its own: [`ChannelNode::poll`] takes the packets that arrived
//! on its [`ChannelLink`], feeds the accepted ones to the library's
//! [`AcousticChannel`] in step order, sends the goes, resends, paces, times out, and in
//! paced runs lets a vehicle that went silent drop out and come back. The
//! `acoustic-channel` binary drives it over DDS; the unit tests over
//! [`crate::link::memory`] with simulated time.
//!
//! Determinism: without dropouts the node calls `AcousticChannel::deliveries_to` and
//! `push` in the in-process order, so the run equals `formation::sim::run` bit for bit.
//! A dropout (paced runs only) changes the run: the absent vehicle's links are down for
//! the steps it missed and it resumes from its last accepted state at the step it is
//! taken back; which steps those are depends on wall-clock timing.

use crate::convert;
use crate::link::{ChannelLink, Poll};
use crate::lockstep::{Hub, Reject};
use crate::msg::{self, DeliveryList};
use formation::channel::{AcousticChannel, Packet};
use formation::scenario::Scenario;
use formation::topology::{ActiveTopology, SwitchingSchedule};
use formation::validation::PacketGate;
use std::sync::Arc;
use std::time::Duration;

/// How the channel's run ended.
#[derive(Clone, Debug, PartialEq)]
pub enum ChannelOutcome {
    Complete,
    /// No packet from `missing` within the limit; every vehicle was sent ABORT.
    Aborted {
        step: u64,
        reason: String,
    },
}

/// The channel's time settings (its command-line flags).
#[derive(Clone, Copy, Debug)]
pub struct ChannelTimes {
    /// Abort when a present vehicle's packet has not come for this long (running).
    pub timeout: Duration,
    /// The same while waiting for every vehicle's packet 0.
    pub startup_timeout: Duration,
    /// Send a go again to a vehicle whose packet is this late.
    pub resend_after: Duration,
    /// Resend interval while waiting for packet 0 (nodes still starting).
    pub startup_resend: Duration,
    /// Pace at this multiple of real time (None: as fast as the messages allow).
    pub rate: Option<f64>,
    /// Paced runs: a vehicle silent this long is marked absent (its links down) and the
    /// others go on; None: never (lockstep waits, then aborts).
    pub dropout: Option<Duration>,
}

/// Per link of the union: the paper channel's counts per step (here), or the modem
/// channel's per frame (the library's, copied in [`ChannelNode::links`]).
struct LinkCounter {
    links: Vec<msg::LinkCount>,
}

impl LinkCounter {
    /// Step n of the paper channel: every union link is due (once a packet of m(n)
    /// exists), delivered when it is among `delivered`, else switched off.
    fn count_step(&mut self, delivered: &[(usize, usize)]) {
        for l in &mut self.links {
            l.sent += 1;
            if delivered.contains(&(l.sender as usize, l.receiver as usize)) {
                l.delivered += 1;
            } else {
                l.lost_switched_off += 1;
            }
        }
    }

    fn copy_modem(&mut self, stats: &[formation::modem::LinkStats]) {
        for (l, s) in self.links.iter_mut().zip(stats) {
            *l = convert::link_count_from_modem(s);
        }
    }
}

pub struct ChannelNode {
    scenario: Arc<Scenario>,
    times: ChannelTimes,
    schedule: SwitchingSchedule,
    channel: AcousticChannel,
    hub: Hub,
    links: LinkCounter,
    steps: u64,
    period: f64,
    /// The packets of the step in flight (formation errors), and each vehicle's last
    /// accepted packet (what a rejoining vehicle resumes from).
    current: Vec<Option<Packet>>,
    last_accepted: Vec<Option<Packet>>,
    lists: Vec<DeliveryList>,
    last_active: Option<ActiveTopology>,
    /// The links up at the last step built, and whether they changed since the last
    /// topology message (the modem channel changes them per cycle, within one mode).
    last_links: Option<Vec<formation::topology::Link>>,
    topology_changed: bool,
    /// A go held back by the pacing: (step, when it is due).
    held: Option<(u64, Duration)>,
    paced_from: Option<Duration>,
    /// When the goes of the step in flight were first sent, and last (re)sent.
    go_at: Duration,
    sent_at: Duration,
    progress_at: Duration,
    final_lists: Vec<DeliveryList>,
    pub resends: u64,
    pub rejoins: u64,
    pub dropouts: u64,
    /// Per step: µs from sending the goes of n − 1 to every packet n − 1 (wall time of the lockstep).
    pub step_us: Vec<u32>,
    /// (t, formation error of each follower) every record_every steps.
    pub errors: Vec<(f64, Vec<f64>)>,
    pub started_at: Option<Duration>,
    stats_every: u64,
    /// While waiting for every vehicle's packet 0: when to name the missing ones.
    stall: crate::stall::StallReport,
    /// The recorder as a participant of the lockstep (`wait_for_recorder`).
    recorder: Option<RecorderGate>,
    /// Go 0 waits for the recorder's first word (`start` before it came).
    start_pending: bool,
    log: Box<dyn FnMut(&str)>,
}

/// The run waits for the recorder: go 0 only once it has matched every topic it records
/// (its first /formation/recorder/stored), and go n only while n < stored + window, so
/// that it never lags more than `window` steps (and never loses a sample to a writer's
/// history, which holds `ros::TELEMETRY_DEPTH`).
#[derive(Clone, Debug)]
struct RecorderGate {
    window: u64,
    /// The END (go `steps`) waits until it holds every step: a vehicle process exits at
    /// the END, and its last samples must not be in flight then.
    steps: u64,
    stored: Option<u64>,
    /// Since when the run waits for the recorder (None: it does not).
    waiting_since: Option<Duration>,
}

impl RecorderGate {
    fn allows(&self, n: u64) -> bool {
        self.stored.is_some_and(|k| if n >= self.steps { k >= self.steps } else { n < k.saturating_add(self.window) })
    }
}

impl ChannelNode {
    pub fn new(
        scenario: Arc<Scenario>,
        times: ChannelTimes,
        stats_every: u64,
        now: Duration,
        log: Box<dyn FnMut(&str)>,
    ) -> Self {
        let vehicles = scenario.vehicles();
        let schedule = SwitchingSchedule::sample(&scenario.rates, scenario.switching_ends, scenario.run.seed);
        let links = LinkCounter {
            links: scenario
                .topology
                .union
                .links
                .iter()
                .map(|l| {
                    convert::link_count_from_modem(&formation::modem::LinkStats {
                        from: l.from,
                        to: l.to,
                        ..Default::default()
                    })
                })
                .collect(),
        };
        Self {
            times,
            schedule,
            channel: AcousticChannel::for_scenario(&scenario),
            hub: Hub::new(vehicles, PacketGate::for_scenario(&scenario)),
            links,
            steps: scenario.run.steps(),
            period: scenario.run.control_period,
            current: vec![None; vehicles],
            last_accepted: vec![None; vehicles],
            lists: Vec::new(),
            last_active: None,
            last_links: None,
            topology_changed: false,
            held: None,
            paced_from: None,
            go_at: now,
            sent_at: now,
            progress_at: now,
            final_lists: Vec::new(),
            resends: 0,
            rejoins: 0,
            dropouts: 0,
            step_us: Vec::new(),
            errors: Vec::new(),
            started_at: None,
            stats_every,
            stall: crate::stall::StallReport::new(now),
            recorder: None,
            start_pending: false,
            scenario,
            log,
        }
    }

    /// Makes the run wait for the recorder (see [`RecorderGate`]); `window` ≥ 1 steps.
    pub fn wait_for_recorder(&mut self, window: u64) {
        self.recorder =
            Some(RecorderGate { window: window.max(1), steps: self.steps, stored: None, waiting_since: None });
    }

    /// Steps the recorder holds of every vehicle (None: not waited for, or not heard yet).
    pub fn recorder_stored(&self) -> Option<u64> {
        self.recorder.as_ref().and_then(|r| r.stored)
    }

    /// Whether go `n` may go out now as far as the recorder is concerned; if not, when to
    /// look again, or the reason to abort when it has waited too long.
    fn recorder_holds(
        &mut self,
        link: &mut impl ChannelLink,
        n: u64,
        now: Duration,
    ) -> Option<Result<Duration, String>> {
        let limit = if n == 0 { self.times.startup_timeout } else { self.times.timeout };
        let r = self.recorder.as_mut()?;
        if let Some(k) = link.recorder_stored() {
            r.stored = Some(r.stored.map_or(k, |s| s.max(k)));
        }
        if r.allows(n) {
            if r.waiting_since.take().is_some() && n == 0 {
                (self.log)("the recorder (/formation_recorder) has matched every topic it records");
            }
            return None;
        }
        let since = *r.waiting_since.get_or_insert(now);
        if now.saturating_sub(since) >= limit {
            let what = match r.stored {
                None => "has not said it matched every topic it records".to_string(),
                Some(k) => format!(
                    "holds every vehicle's telemetry of steps 0..{k} only (the run may lead it by {} steps)",
                    r.window
                ),
            };
            return Some(Err(format!(
                "the recorder (/formation_recorder) {what}; go {n} waited {:.1} s for it; aborting the run (the bag would not be the run)",
                limit.as_secs_f64()
            )));
        }
        // Its word wakes the driver (a topic it waits on); look again soon regardless.
        Some(Ok((now + Duration::from_millis(20)).min(since + limit)))
    }

    pub fn hub(&self) -> &Hub {
        &self.hub
    }

    /// True while the pacing holds the next go back (nothing is awaited meanwhile).
    pub fn is_holding(&self) -> bool {
        self.held.is_some()
    }

    pub fn links(&self) -> &[msg::LinkCount] {
        &self.links.links
    }

    pub fn vehicles(&self) -> usize {
        self.scenario.vehicles()
    }

    /// Final formation error of each follower, from the last step's packets.
    pub fn final_errors(&self) -> Vec<f64> {
        formation_errors(&self.scenario, &self.current)
    }

    /// Sends the goes of step 0 (call once, when the node is ready); with
    /// [`ChannelNode::wait_for_recorder`], once the recorder is ready (in `poll`).
    pub fn start(&mut self, link: &mut impl ChannelLink, now: Duration) {
        match self.recorder_holds(link, 0, now) {
            None => self.send_step(link, 0, now),
            Some(_) => {
                (self.log)(
                    "waiting for the recorder (/formation_recorder) to match every topic it records before step 0",
                );
                self.start_pending = true;
            }
        }
    }

    /// The deliveries of step n for every vehicle, as messages; absent vehicles get a
    /// REJOIN with the state to resume from, and nothing is delivered from them.
    fn build(&mut self, n: u64) -> ActiveTopology {
        let t = n as f64 * self.period;
        let active = self.schedule.active_at(t);
        let s = &*self.scenario;
        // The modems decide the links of the cycle just ended, from the packets pushed
        // so far (all of step n − 1 in a lockstep run: the in-process order).
        self.channel.begin_step(n);
        let topology = self.channel.links_up(s.topology.get(active));
        let delay = s.channel.delay.at(t);
        // Links are down from a vehicle the hub marked absent, and from one back too
        // recently for the channel to hold its packet of m(n). (Never in a lockstep
        // run: every vehicle's history holds every step from 0 on.)
        let marked = self.hub.absent();
        let m = s.channel.delivered_step(n);
        let absent: Vec<usize> = (0..s.vehicles())
            .filter(|&u| {
                marked.contains(&u) || m.is_some_and(|m| self.channel.history(u).and_then(|h| h.at(m)).is_none())
            })
            .collect();
        let absent_msg: Vec<u32> = absent.iter().map(|&v| v as u32).collect();
        let mut delivered = Vec::new();
        self.lists = (0..s.vehicles())
            .map(|v| {
                let mut deliveries = self.channel.deliveries_to(n, v, topology);
                deliveries.retain(|d| !absent.contains(&d.packet.sender));
                delivered.extend(deliveries.iter().map(|d| (d.packet.sender, v)));
                let rejoin = marked.contains(&v);
                DeliveryList {
                    header: convert::header(t, convert::WORLD_FRAME),
                    status: if rejoin { DeliveryList::STATUS_REJOIN } else { DeliveryList::STATUS_GO },
                    receiver: v as u32,
                    step: n,
                    topology: active.number() as u32,
                    delay,
                    deliveries: deliveries.iter().map(|d| convert::delivery_to_msg(d, self.period)).collect(),
                    reason: String::new(),
                    absent: absent_msg.clone(),
                    resume: match (rejoin, self.last_accepted[v]) {
                        (true, Some(p)) => vec![convert::packet_to_msg(&p, self.period)],
                        _ => Vec::new(),
                    },
                }
            })
            .collect();
        match self.channel.modem() {
            Some(modem) => self.links.copy_modem(modem.stats()),
            None if m.is_some() => self.links.count_step(&delivered),
            None => {}
        }
        // What the topology message says: the links up now (modems: per cycle). Copied
        // only when they change.
        if self.last_links.as_deref() != Some(topology.links.as_slice()) {
            self.last_links = Some(topology.links.clone());
            self.topology_changed = true;
        }
        active
    }

    fn send_step(&mut self, link: &mut impl ChannelLink, n: u64, now: Duration) {
        let active = self.build(n);
        if self.last_active != Some(active) || self.topology_changed {
            let links = self.last_links.as_deref().unwrap_or_default();
            link.topology(&topology_state(&self.scenario, active, links, n, self.period));
            self.last_active = Some(active);
            self.topology_changed = false;
        }
        if n > 0 {
            link.clock(&msg::Clock { clock: msg::Time::from_seconds(n as f64 * self.period) });
        }
        for (v, m) in self.lists.iter().enumerate() {
            link.send(v, m);
        }
        link.flush();
        if n > 0 && n % self.stats_every == 0 {
            link.statistics(&self.statistics(n));
        }
        self.go_at = now;
        self.sent_at = now;
        self.progress_at = now;
    }

    /// The link statistics after `done` steps.
    pub fn statistics(&self, done: u64) -> msg::LinkStatistics {
        let r = &self.hub.rejected;
        msg::LinkStatistics {
            header: convert::header(done.saturating_sub(1) as f64 * self.period, convert::WORLD_FRAME),
            steps: done,
            links: self.links.links.clone(),
            rejected_not_finite: r.get(Reject::NotFinite),
            rejected_unknown_sender: r.get(Reject::UnknownSender),
            rejected_step_backwards: r.get(Reject::StepBackwards),
            rejected_duplicate: r.get(Reject::Duplicate),
            rejected_step_ahead: r.get(Reject::StepAhead),
            rejected_out_of_bounds: r.get(Reject::OutOfBounds),
            rejected_discontinuous: r.get(Reject::Discontinuous),
            rejected_not_initial_state: r.get(Reject::NotInitialState),
            resends: self.resends,
            rejoins: self.rejoins,
        }
    }

    /// Takes what arrived, steps the run when every present vehicle's packet of the step
    /// in flight is in, and says when to be polled again. In order: go 0 once the
    /// recorder is ready; the packets; dropouts of silent vehicles (paced runs); the end
    /// of a step; the next go once its pacing and the recorder allow; resends and the
    /// timeout.
    pub fn poll(&mut self, link: &mut impl ChannelLink, now: Duration) -> Poll<ChannelOutcome> {
        if self.start_pending {
            match self.recorder_holds(link, 0, now) {
                None => {
                    self.start_pending = false;
                    self.send_step(link, 0, now);
                }
                Some(Ok(until)) => return Poll::Pending { until },
                Some(Err(reason)) => return self.abort(link, reason),
            }
        }
        let flooded = match self.take_packets(link, now) {
            Ok(flooded) => flooded,
            Err(reason) => return self.abort(link, reason),
        };
        if let Err(reason) = self.drop_silent(now) {
            return self.abort(link, reason);
        }
        if self.held.is_none() && self.hub.complete() {
            self.end_step(now);
        }
        if let Some(poll) = self.release_held(link, now) {
            return poll;
        }
        self.resend_or_time_out(link, now, flooded)
    }

    /// Offers what arrived to the hub, a bounded batch per poll (a flood of forged
    /// packets cannot stall the stepping): a few per vehicle and step; what is left is
    /// taken in the next poll. Ok(whether the budget ran out), or Err(the reason to abort).
    fn take_packets(&mut self, link: &mut impl ChannelLink, now: Duration) -> Result<bool, String> {
        let mut budget = 4 * self.vehicles() + 16;
        let mut flooded = false;
        while let Some((v, m)) = link.take() {
            budget -= 1;
            if budget == 0 {
                flooded = true;
            }
            self.offer(link, v, &m, now)?;
            if flooded {
                break;
            }
        }
        Ok(flooded)
    }

    /// One packet from vehicle `v`'s topic: accepted into the channel, or counted (and
    /// logged the first time of its cause); Err(the reason to abort) for a vehicle that
    /// restarted in a lockstep run.
    fn offer(
        &mut self,
        link: &impl ChannelLink,
        v: usize,
        m: &msg::AcousticPacket,
        now: Duration,
    ) -> Result<(), String> {
        let was_present = self.hub.is_present(v);
        match self.hub.offer(v, m) {
            Ok(p) => {
                if !self.channel.push(p) {
                    // A vehicle back from a dropout starts a new history.
                    self.channel.restart(v);
                    self.channel.push(p);
                }
                self.current[v] = Some(p);
                self.last_accepted[v] = Some(p);
                self.progress_at = now;
                if !was_present {
                    self.rejoins += 1;
                    (self.log)(&format!(
                        "vehicle {v} ({}) is back at step {}; its links come up once its packets are old enough",
                        crate::names::vehicle_node(v),
                        p.step
                    ));
                }
            }
            Err(Reject::Restarted) => {
                if self.times.dropout.is_none() {
                    return Err(format!(
                        "vehicle {v} ({}) restarted at step {}: a lockstep run cannot take a vehicle back without breaking its equality with the in-process run; aborting (pace the run with --rate to let vehicles rejoin)",
                        crate::names::vehicle_node(v),
                        self.hub.step()
                    ));
                }
                if self.hub.is_present(v) {
                    self.mark_absent(v, "restarted");
                }
            }
            Err(Reject::LateRejoin) => {
                self.rejoins += 1;
                (self.log)(&format!(
                    "vehicle {v} ({}) answered its rejoin offer one step late; it is awaited from step {} on",
                    crate::names::vehicle_node(v),
                    self.hub.step()
                ));
            }
            Err(r) if self.hub.rejected.get(r) == 1 => (self.log)(&format!(
                "rejected a {} on {} (sender {}, step {}); further ones are only counted",
                r.describe(),
                link.source(v),
                m.sender,
                m.step
            )),
            Err(_) => {}
        }
        Ok(())
    }

    /// Paced runs: a vehicle silent for the dropout time since the go is left behind.
    /// Err(the reason to abort) when every vehicle is.
    fn drop_silent(&mut self, now: Duration) -> Result<(), String> {
        let n = self.hub.step();
        if let (Some(dropout), None) = (self.times.dropout, self.held) {
            if n > 0 && now.saturating_sub(self.go_at) >= dropout {
                for v in self.hub.missing() {
                    self.mark_absent(v, "silent");
                }
                if self.hub.absent().len() == self.vehicles() {
                    return Err("every vehicle is silent; aborting the run".into());
                }
            }
        }
        Ok(())
    }

    /// Every packet of the step in flight is in: its time and formation errors are
    /// kept, the hub moves on, and the next go is held until the pacing lets it out.
    fn end_step(&mut self, now: Duration) {
        let n = self.hub.step();
        if n == 0 {
            (self.log)("every vehicle sent packet 0: lockstep started");
            self.started_at = Some(now);
        } else {
            self.step_us.push(now.saturating_sub(self.go_at).as_micros().min(u32::MAX as u128) as u32);
        }
        if n % self.scenario.run.record_every == 0 {
            self.errors.push((n as f64 * self.period, formation_errors(&self.scenario, &self.current)));
        }
        self.hub.advance();
        let next = n + 1;
        let due = match self.times.rate {
            // The END goes at once (the recorder may still hold it back).
            _ if next == self.steps => now,
            Some(rate) => {
                *self.paced_from.get_or_insert(now) + Duration::from_secs_f64(next as f64 * self.period / rate)
            }
            None => now,
        };
        self.held = Some((next, due));
    }

    /// Sends the held go once it is due and the recorder allows it (the END: the run is
    /// complete). Some(what `poll` returns) when it must return now.
    fn release_held(&mut self, link: &mut impl ChannelLink, now: Duration) -> Option<Poll<ChannelOutcome>> {
        let (next, due) = self.held?;
        if now < due {
            return Some(Poll::Pending { until: due });
        }
        match self.recorder_holds(link, next, now) {
            None => {}
            Some(Ok(until)) => return Some(Poll::Pending { until }),
            Some(Err(reason)) => return Some(self.abort(link, reason)),
        }
        self.held = None;
        if next == self.steps {
            self.final_lists =
                final_lists(self.vehicles(), self.steps, DeliveryList::STATUS_END, "run complete", self.period);
            self.resend_final(link);
            link.statistics(&self.statistics(self.steps));
            return Some(Poll::Ready(ChannelOutcome::Complete));
        }
        self.send_step(link, next, now);
        None
    }

    /// While packets of the step in flight are missing: resends the goes of the late
    /// vehicles, names them while the run starts, aborts after the timeout; else says
    /// when to be polled again (at once after a flood).
    fn resend_or_time_out(
        &mut self,
        link: &mut impl ChannelLink,
        now: Duration,
        flooded: bool,
    ) -> Poll<ChannelOutcome> {
        let n = self.hub.step();
        let interval = if n == 0 { self.times.startup_resend } else { self.times.resend_after };
        if now.saturating_sub(self.sent_at) >= interval {
            for v in self.hub.missing() {
                link.send(v, &self.lists[v]);
                self.resends += 1;
            }
            link.flush();
            self.sent_at = now;
        }
        let limit = if n == 0 { self.times.startup_timeout } else { self.times.timeout };
        if n == 0 {
            if let Some(waiting) = self.stall.due(now) {
                let line = self.startup_wait(waiting, limit);
                (self.log)(&line);
            }
        }
        if now.saturating_sub(self.progress_at) >= limit {
            let who: Vec<String> = self
                .hub
                .missing()
                .iter()
                .map(|&v| format!("vehicle {v} ({})", crate::names::vehicle_node(v)))
                .collect();
            let reason = format!(
                "{} sent no packet for step {n} within {:.1} s; aborting the run",
                who.join(", "),
                limit.as_secs_f64()
            );
            return self.abort(link, reason);
        }
        let mut until = (self.sent_at + interval).min(self.progress_at + limit);
        if n == 0 {
            until = until.min(self.stall.next_due());
        }
        if let (Some(d), true) = (self.times.dropout, n > 0) {
            until = until.min(self.go_at + d);
        }
        if flooded {
            until = now;
        }
        Poll::Pending { until }
    }

    /// What the channel says while it waits for packet 0: who sent it, who not, and what
    /// each missing one may wait for itself.
    fn startup_wait(&self, waiting: Duration, limit: Duration) -> String {
        let missing = self.hub.missing();
        let names: Vec<String> =
            missing.iter().map(|&v| format!("vehicle {v} ({})", crate::names::vehicle_node(v))).collect();
        format!(
            "still waiting for packet 0 after {:.0} s: {} of {} vehicles sent it; missing {} (a node not started or not yet discovered, DDS Security authentication in a secured run, or a follower still waiting for its certified gains); the run is aborted once no packet 0 came for {:.0} s",
            waiting.as_secs_f64(),
            self.vehicles() - missing.len(),
            self.vehicles(),
            names.join(", "),
            limit.as_secs_f64()
        )
    }

    /// Sends the END or ABORT lists again (the driver repeats them a few times over
    /// ~0.2 s so that a vehicle whose first copy was lost still hears it).
    pub fn resend_final(&self, link: &mut impl ChannelLink) {
        for (v, m) in self.final_lists.iter().enumerate() {
            link.send(v, m);
        }
        link.flush();
    }

    fn abort(&mut self, link: &mut impl ChannelLink, reason: String) -> Poll<ChannelOutcome> {
        (self.log)(&reason);
        let step = self.hub.step();
        self.final_lists = final_lists(self.vehicles(), step, DeliveryList::STATUS_ABORT, &reason, self.period);
        self.resend_final(link);
        Poll::Ready(ChannelOutcome::Aborted { step, reason })
    }

    fn mark_absent(&mut self, v: usize, why: &str) {
        self.hub.leave(v);
        self.dropouts += 1;
        // Its formation error is unknown (NaN in formation_errors.csv) until it is back.
        self.current[v] = None;
        let n = self.hub.step();
        (self.log)(&format!(
            "vehicle {v} ({}) {why} at step {n}: marked absent, its links are down; the others go on, and it is offered to rejoin",
            crate::names::vehicle_node(v)
        ));
    }
}

fn final_lists(vehicles: usize, step: u64, status: u8, reason: &str, period: f64) -> Vec<DeliveryList> {
    (0..vehicles)
        .map(|v| DeliveryList {
            header: convert::header(step as f64 * period, convert::WORLD_FRAME),
            status,
            receiver: v as u32,
            step,
            topology: 0,
            delay: 0.0,
            deliveries: Vec::new(),
            reason: reason.to_string(),
            absent: Vec::new(),
            resume: Vec::new(),
        })
        .collect()
}

fn topology_state(
    s: &Scenario,
    active: ActiveTopology,
    links: &[formation::topology::Link],
    step: u64,
    period: f64,
) -> msg::TopologyState {
    msg::TopologyState {
        header: convert::header(step as f64 * period, convert::WORLD_FRAME),
        step,
        mode: active.number() as u32,
        modes: s.topology.modes.len() as u32,
        topology_set: s.name.clone(),
        links: links.iter().map(convert::link_to_msg).collect(),
    }
}

/// Formation error of each follower at a step, from the packets of that step (the
/// library's `metrics::formation_error`, as the in-process metrics evaluate it).
fn formation_errors(s: &Scenario, packets: &[Option<Packet>]) -> Vec<f64> {
    let Some(leader) = packets[0] else { return vec![f64::NAN; s.followers()] };
    (1..packets.len())
        .map(|i| match packets[i] {
            Some(p) => formation::metrics::formation_error(&leader.eta, &p.eta, &s.offsets[i]),
            None => f64::NAN,
        })
        .collect()
}
