//! The step protocol without DDS: the channel and every vehicle as
//! `ChannelNode` / `VehicleNode` over the in-memory network of `formation_nodes::link`,
//! in simulated time. Losses, forged messages, dead and restarted vehicles and timeouts
//! are scripted, so each case is exact and fast (issue 10), beside the multi-process
//! tests in distributed.rs.

use formation::control::ControllerKind;
use formation::sim::{Agent, StepRecord};
use formation_nodes::channel_node::{ChannelNode, ChannelOutcome, ChannelTimes};
use formation_nodes::link::memory::Network;
use formation_nodes::link::Poll;
use formation_nodes::lockstep::Ignored;
use formation_nodes::msg::{AcousticPacket, DeliveryList, Header};
use formation_nodes::vehicle_node::{VehicleNode, VehicleOutcome, VehicleTimes};
use std::cell::RefCell;
use std::rc::Rc;
use std::sync::Arc;
use std::time::Duration;

fn ms(x: u64) -> Duration {
    Duration::from_millis(x)
}

fn scenario(duration: f64) -> Arc<formation::scenario::Scenario> {
    let dir = crate::support::TempDir::new("protocol");
    let path = crate::support::short_paper(&dir.path, "s.toml", duration, 7);
    Arc::new(formation::files::load_scenario(&path).unwrap())
}

fn lockstep_times() -> ChannelTimes {
    ChannelTimes {
        timeout: Duration::from_secs(3),
        startup_timeout: Duration::from_secs(10),
        resend_after: ms(20),
        startup_resend: ms(200),
        rate: None,
        dropout: None,
    }
}

fn vehicle_times() -> VehicleTimes {
    VehicleTimes {
        startup_silence: Duration::from_secs(16),
        running_silence: Duration::from_secs(6),
        resend_every: ms(20),
    }
}

type Log = Rc<RefCell<Vec<String>>>;

fn logger(log: &Log, who: &str) -> Box<dyn FnMut(&str)> {
    let log = log.clone();
    let who = who.to_string();
    Box::new(move |m| log.borrow_mut().push(format!("{who}: {m}")))
}

/// A formation on the in-memory network, driven in simulated time.
struct Sim {
    s: Arc<formation::scenario::Scenario>,
    net: Network,
    channel: ChannelNode,
    vehicles: Vec<Option<VehicleNode>>,
    records: Vec<Vec<StepRecord>>,
    channel_outcome: Option<ChannelOutcome>,
    vehicle_outcomes: Vec<Option<VehicleOutcome>>,
    log: Log,
}

impl Sim {
    fn new(s: Arc<formation::scenario::Scenario>, times: ChannelTimes) -> Self {
        Self::with(s, times, |_| {})
    }

    /// As `new`, with the channel set up by `setup` before it starts.
    fn with(s: Arc<formation::scenario::Scenario>, times: ChannelTimes, setup: impl FnOnce(&mut ChannelNode)) -> Self {
        let net = Network::new(s.vehicles(), Duration::from_micros(100));
        let log: Log = Rc::default();
        let mut channel = ChannelNode::new(s.clone(), times, 100, net.now(), logger(&log, "channel"));
        setup(&mut channel);
        let vehicles = (0..s.vehicles()).map(|id| Some(Self::vehicle(&s, id, &net, &log))).collect();
        channel.start(&mut net.channel(), net.now());
        Self {
            records: vec![Vec::new(); s.vehicles()],
            vehicle_outcomes: vec![None; s.vehicles()],
            channel_outcome: None,
            s,
            net,
            channel,
            vehicles,
            log,
        }
    }

    fn vehicle(s: &Arc<formation::scenario::Scenario>, id: usize, net: &Network, log: &Log) -> VehicleNode {
        let agent = Agent::new(s.clone(), id, ControllerKind::Pd).unwrap();
        VehicleNode::new(agent, vehicle_times(), net.now(), logger(log, &format!("auv{id}")))
    }

    /// A vehicle's process dies: it stops, and what was in flight to or from it is lost.
    fn kill(&mut self, id: usize) {
        self.vehicles[id] = None;
        self.net.flush(id);
    }

    /// A fresh process of vehicle `id` starts (at step 0, as `auv-node` would).
    fn restart(&mut self, id: usize) {
        self.vehicles[id] = Some(Self::vehicle(&self.s, id, &self.net, &self.log));
        self.vehicle_outcomes[id] = None;
    }

    /// Polls every node until everyone is done or `until` (simulated) passes; `script`
    /// runs before each round with the current time.
    fn run(&mut self, until: Duration, mut script: impl FnMut(&mut Sim, Duration)) {
        let mut rounds = 0u64;
        loop {
            rounds += 1;
            assert!(rounds < 50_000_000, "the simulation does not progress");
            let now = self.net.now();
            script(self, now);
            let mut next = until;
            if self.channel_outcome.is_none() {
                match self.channel.poll(&mut self.net.channel(), now) {
                    Poll::Ready(o) => {
                        // As acoustic-channel does: END/ABORT three more times.
                        for _ in 0..3 {
                            self.channel.resend_final(&mut self.net.channel());
                        }
                        self.channel_outcome = Some(o)
                    }
                    Poll::Pending { until } => next = next.min(until),
                }
            }
            for id in 0..self.vehicles.len() {
                if self.vehicle_outcomes[id].is_some() {
                    continue;
                }
                let Some(v) = self.vehicles[id].as_mut() else { continue };
                let records = &mut self.records[id];
                match v.poll(&mut self.net.vehicle(id), now, |st| records.push(*st.record)) {
                    Poll::Ready(o) => self.vehicle_outcomes[id] = Some(o),
                    Poll::Pending { until } => next = next.min(until),
                }
            }
            let running = self.vehicles.iter().zip(&self.vehicle_outcomes).any(|(v, o)| v.is_some() && o.is_none());
            if (self.channel_outcome.is_some() && !running) || now >= until {
                return;
            }
            if let Some(a) = self.net.next_arrival() {
                next = next.min(a);
            }
            // Nothing to do before `next`; a message in flight may arrive earlier.
            self.net.advance_to(next.max(now + Duration::from_micros(1)).min(until));
        }
    }

    fn log_text(&self) -> String {
        self.log.borrow().join("\n")
    }
}

/// The in-process reference: every step record of every vehicle.
fn reference(s: &formation::scenario::Scenario) -> Vec<Vec<StepRecord>> {
    let mut one = s.clone();
    one.run.record_every = 1;
    formation::sim::run(&one, ControllerKind::Pd, |_, _| {}).records
}

fn assert_equal_to_reference(sim: &Sim) {
    let want = reference(&sim.s);
    for (id, got) in sim.records.iter().enumerate() {
        assert_eq!(got.len(), want[id].len(), "vehicle {id} steps");
        assert!(got == &want[id], "vehicle {id} differs from the in-process run");
    }
}

#[test]
fn lockstep_over_memory_equals_in_process_even_with_losses() {
    let s = scenario(30.0);
    let mut sim = Sim::new(s.clone(), lockstep_times());
    // Lose every 7th message in either direction: the resends repair it.
    sim.net.lose_when(|k| k % 7 == 0);
    sim.run(Duration::from_secs(600), |_, _| {});
    assert_eq!(sim.channel_outcome, Some(ChannelOutcome::Complete), "{}", sim.log_text());
    assert!(sim.vehicle_outcomes.iter().all(|o| o == &Some(VehicleOutcome::Complete)));
    assert!(sim.channel.resends > 0, "losses were repaired by resends");
    // The channel's resends repeat the very list taken: none is counted as altered.
    for v in sim.vehicles.iter().flatten() {
        assert_eq!(v.ignored.get(Ignored::Altered), 0, "{:?}\n{}", v.ignored, sim.log_text());
    }
    assert_equal_to_reference(&sim);
}

#[test]
fn forged_delivery_lists_after_the_genuine_one_are_ignored_and_counted() {
    // Issue 23: a forged list for the step just taken (it comes after the genuine one,
    // which the gates let through) was answered as a resend request and counted nowhere.
    let s = scenario(20.0);
    let mut sim = Sim::new(s.clone(), lockstep_times());
    let (mut altered, mut stray, mut old) = (0u64, 0u64, 0u64);
    let mut done_at = None;
    sim.run(Duration::from_secs(600), |sim, _| {
        let Some(v) = sim.vehicles[1].as_ref() else { return };
        let n = v.next_step();
        // Once per step from 40 to 49: after vehicle 1 took step n − 1.
        if (41..=50).contains(&n) && done_at != Some(n) {
            done_at = Some(n);
            sim.net.inject_rx(1, forged_list(&sim.s, 1, n - 1, 1)); // a repeat of n − 1, altered
            sim.net.inject_rx(1, forged_list(&sim.s, 2, n, 1)); // another receiver's list
            sim.net.inject_rx(1, forged_list(&sim.s, 1, n - 5, 1)); // an old step
            (altered, stray, old) = (altered + 1, stray + 1, old + 1);
        }
    });
    assert_eq!(sim.channel_outcome, Some(ChannelOutcome::Complete), "{}", sim.log_text());
    let v1 = sim.vehicles[1].as_ref().unwrap();
    assert_eq!(v1.ignored.get(Ignored::Altered), altered, "{:?}\n{}", v1.ignored, sim.log_text());
    assert_eq!(v1.ignored.get(Ignored::NotAddressed), stray);
    assert_eq!(v1.ignored.get(Ignored::OutOfTurn), old);
    assert_eq!(v1.ignored.total(), 30);
    assert_eq!(v1.refused.total(), 0, "no gate saw them");
    assert!(v1.ignored.summary().starts_with("30 ("), "{}", v1.ignored.summary());
    assert!(sim.log_text().contains("auv1: ignored a delivery list for step 40"), "logged once per cause");
    assert_equal_to_reference(&sim);
}

fn forged_list(s: &formation::scenario::Scenario, receiver: u32, step: u64, topology: u32) -> DeliveryList {
    let p = AcousticPacket {
        header: Header { stamp: Default::default(), frame_id: String::new() },
        sender: 7,
        step: step.saturating_sub(2),
        eta: [1.0; 5],
        eta_dot: [0.0; 5],
        eta_ddot: [0.0; 5],
    };
    let _ = s;
    DeliveryList {
        header: Header { stamp: Default::default(), frame_id: String::new() },
        status: DeliveryList::STATUS_GO,
        receiver,
        step,
        topology,
        delay: 0.0,
        deliveries: vec![formation_nodes::msg::Delivery { weight: 1.0, packet: p, acceleration: [0.0; 5] }],
        reason: String::new(),
        absent: vec![],
        resume: vec![],
    }
}

#[test]
fn forged_delivery_lists_are_refused_counted_and_change_nothing() {
    // Issue 10: sender 7 panicked follower 1; NaN was used; an empty list was taken as
    // a step. Here each is put on /auv1/acoustic/rx just before the genuine go.
    let s = scenario(20.0);
    let mut sim = Sim::new(s.clone(), lockstep_times());
    let mut injected = 0;
    let topo_of = |s: &formation::scenario::Scenario, n: u64| {
        let sched = formation::topology::SwitchingSchedule::sample(&s.rates, s.switching_ends, s.run.seed);
        sched.active_at(n as f64 * s.run.control_period).number() as u32
    };
    sim.run(Duration::from_secs(600), |sim, _| {
        let Some(v) = sim.vehicles[1].as_ref() else { return };
        let n = v.next_step();
        if (50..56).contains(&n) && injected < n - 49 {
            injected += 1;
            let t = topo_of(&sim.s, n);
            let mut m = forged_list(&sim.s, 1, n, t);
            match n {
                50 => {}                                 // sender 7
                51 => m.deliveries[0].packet.sender = 0, // wrong step, eta 1.0
                52 => {
                    m.deliveries.clear(); // the empty list
                }
                53 => {
                    m.deliveries[0].packet.sender = 0;
                    m.deliveries[0].packet.eta = [f64::NAN; 5];
                }
                54 => {
                    m.deliveries[0].packet.sender = 0;
                    m.deliveries[0].packet.eta = [1e300; 5];
                }
                _ => m.topology = t + 1, // a topology not in force
            }
            sim.net.inject_rx(1, m);
        }
    });
    assert_eq!(sim.channel_outcome, Some(ChannelOutcome::Complete), "{}", sim.log_text());
    let refused = &sim.vehicles[1].as_ref().unwrap().refused;
    assert!(refused.total() >= 5, "{:?}\n{}", refused, sim.log_text());
    assert!(sim.log_text().contains("auv1: refused a delivery list"), "logged");
    assert_equal_to_reference(&sim);
}

#[test]
fn forged_packets_do_not_displace_the_genuine_ones() {
    // Issue 10: a forged packet with the right sender and step (η + 5 m, or 1e300) was
    // taken and the genuine one dropped as a duplicate.
    let s = scenario(20.0);
    let mut sim = Sim::new(s.clone(), lockstep_times());
    let mut done = [false; 3];
    let mut last: Option<AcousticPacket> = None;
    sim.run(Duration::from_secs(600), |sim, _| {
        let n = sim.channel.hub().step();
        // The genuine packet of step n − 1, for its shape.
        if let Some(r) = sim.records[2].last() {
            let p = formation::channel::Packet {
                sender: 2,
                step: r.step,
                eta: r.eta,
                eta_dot: r.eta_dot,
                eta_ddot: r.eta_ddot,
            };
            last = Some(formation_nodes::convert::packet_to_msg(&p, sim.s.run.control_period));
        }
        for (k, at) in [100u64, 101, 102].iter().enumerate() {
            if n == *at && !done[k] {
                if let Some(mut p) = last.clone() {
                    done[k] = true;
                    p.step = n;
                    match k {
                        0 => p.eta[0] += 5.0,
                        1 => p.eta = [1e300; 5],
                        _ => p.step = 0, // a packet 0 that is not the initial state
                    }
                    sim.net.inject_tx(2, p);
                }
            }
        }
    });
    assert_eq!(sim.channel_outcome, Some(ChannelOutcome::Complete), "{}", sim.log_text());
    assert!(done.iter().all(|&d| d));
    let r = &sim.channel.hub().rejected;
    use formation_nodes::lockstep::Reject;
    assert_eq!(r.get(Reject::Discontinuous), 1, "{}", sim.log_text());
    assert_eq!(r.get(Reject::OutOfBounds), 1);
    assert_eq!(r.get(Reject::NotInitialState), 1);
    assert_equal_to_reference(&sim);
}

#[test]
fn a_restarted_vehicle_is_refused_promptly_in_lockstep() {
    // Issue 10: a follower restarted by hand waited for "the go for step 0" until the
    // run aborted. Now it announces itself and the channel names it at once.
    let s = scenario(30.0);
    let mut sim = Sim::new(s.clone(), lockstep_times());
    let (mut killed, mut restarted) = (None, None);
    sim.run(Duration::from_secs(600), |sim, now| {
        if killed.is_none() && sim.channel.hub().step() == 200 {
            sim.kill(2);
            killed = Some(now);
        }
        if let (Some(k), None) = (killed, restarted) {
            if now >= k + ms(2000) {
                sim.restart(2);
                restarted = Some(now);
            }
        }
    });
    let Some(ChannelOutcome::Aborted { reason, .. }) = &sim.channel_outcome else {
        panic!("aborted expected: {:?}\n{}", sim.channel_outcome, sim.log_text())
    };
    assert!(reason.contains("vehicle 2 (/auv2/auv_node) restarted"), "{reason}");
    // Refused within the restart's first go (well inside the 3 s timeout).
    for id in [0, 1, 3, 4] {
        assert!(
            matches!(&sim.vehicle_outcomes[id], Some(VehicleOutcome::Aborted { reason: r, .. }) if r.contains("restarted"))
        );
    }
    assert!(matches!(&sim.vehicle_outcomes[2], Some(VehicleOutcome::Aborted { .. })), "the restarted one hears it too");
    assert!(sim.log_text().contains("auv2: joined a run in progress"));
}

#[test]
fn a_silent_vehicle_drops_out_of_a_paced_run_and_rejoins() {
    let s = scenario(40.0);
    let times = ChannelTimes { rate: Some(10.0), dropout: Some(ms(500)), ..lockstep_times() };
    let mut sim = Sim::new(s.clone(), times);
    let (mut killed, mut restarted) = (None, None);
    let mut absent_seen = false;
    let mut kept = 0;
    sim.run(Duration::from_secs(600), |sim, now| {
        let n = sim.channel.hub().step();
        if killed.is_none() && n == 300 {
            sim.kill(3);
            killed = Some(n);
            kept = sim.records[3].len();
        }
        if killed.is_some() && restarted.is_none() && n >= 400 {
            absent_seen = sim.channel.hub().absent() == vec![3];
            sim.restart(3);
            restarted = Some((n, now));
        }
    });
    assert_eq!(sim.channel_outcome, Some(ChannelOutcome::Complete), "{}", sim.log_text());
    assert!(absent_seen, "vehicle 3 was marked absent while dead");
    assert!(sim.vehicle_outcomes.iter().all(|o| o == &Some(VehicleOutcome::Complete)), "{:?}", sim.vehicle_outcomes);
    assert!(sim.channel.rejoins >= 1 && sim.channel.dropouts >= 1);
    let v3 = sim.vehicles[3].as_ref().unwrap();
    assert_eq!(v3.rejoins, 1);
    // The others went on without it: every step of the run was taken by them.
    let want = reference(&s);
    for id in [0, 1, 2, 4] {
        assert_eq!(sim.records[id].len(), want[id].len());
        // Before the dropout the run is the in-process one, bit for bit.
        assert!(sim.records[id][..300] == want[id][..300], "vehicle {id}");
    }
    // The restarted vehicle resumed from its last accepted state, not from its start.
    let first = &sim.records[3][kept];
    assert!(first.step > 300, "the new process took its first step at {}", first.step);
    let before = sim.records[3][kept - 1];
    assert!((first.eta - before.eta).fixed_rows::<3>(0).norm() < 1.0, "resumed where it was heard last");
    // The leader never waited for it: it kept tracking its path exactly.
    assert!(sim.records[0] == want[0]);
    let text = sim.log_text();
    assert!(text.contains("vehicle 3 (/auv3/auv_node) silent at step"), "{text}");
    assert!(text.contains("auv3: taken back into the run at step"), "{text}");
}

#[test]
fn missing_nodes_time_out_with_names() {
    // A vehicle that never starts: the channel names it after the start-up timeout.
    let s = scenario(10.0);
    let mut sim = Sim::new(s.clone(), lockstep_times());
    sim.kill(4);
    sim.run(Duration::from_secs(600), |_, _| {});
    let Some(ChannelOutcome::Aborted { step: 0, reason }) = &sim.channel_outcome else {
        panic!("{:?}", sim.channel_outcome)
    };
    assert!(reason.contains("vehicle 4 (/auv4/auv_node) sent no packet for step 0 within 10.0 s"), "{reason}");
    // The channel dies mid-run: every vehicle gives up after its running silence.
    let mut sim = Sim::new(s, lockstep_times());
    let mut dead = false;
    sim.run(Duration::from_secs(600), |sim, _| {
        if !dead && sim.channel.hub().step() == 50 {
            dead = true;
            sim.channel_outcome = Some(ChannelOutcome::Aborted { step: 50, reason: "killed by the test".into() });
        }
    });
    for o in &sim.vehicle_outcomes {
        assert!(matches!(o, Some(VehicleOutcome::Silent { waited, .. }) if *waited >= Duration::from_secs(6)), "{o:?}");
    }
}

#[test]
fn a_forged_rejoin_cannot_move_a_vehicle() {
    // Review of issue 10's work: a REJOIN naming every sender absent and carrying a
    // `resume` far away would have put an alive vehicle anywhere (paced, insecure runs).
    let s = scenario(20.0);
    let times = ChannelTimes { rate: Some(10.0), dropout: Some(ms(500)), ..lockstep_times() };
    let mut sim = Sim::new(s.clone(), times);
    let sched = formation::topology::SwitchingSchedule::sample(&s.rates, s.switching_ends, s.run.seed);
    let mut sent = 0;
    sim.run(Duration::from_secs(600), |sim, _| {
        let Some(v) = sim.vehicles[1].as_ref() else { return };
        let k = v.next_step();
        if (100..110).contains(&k) && sent < k - 99 {
            sent += 1;
            let n = k + 1;
            let active = sched.active_at(n as f64 * sim.s.run.control_period);
            let mut m = forged_list(&sim.s, 1, n, active.number() as u32);
            m.status = DeliveryList::STATUS_REJOIN;
            m.deliveries.clear();
            m.absent = (0..sim.s.vehicles() as u32).filter(|&u| u != 1).collect();
            let mut p = m.deliveries.first().map(|d| d.packet.clone()).unwrap_or_else(|| {
                let r = sim.records[1].last().unwrap();
                let p = formation::channel::Packet {
                    sender: 1,
                    step: r.step,
                    eta: r.eta,
                    eta_dot: r.eta_dot,
                    eta_ddot: r.eta_ddot,
                };
                formation_nodes::convert::packet_to_msg(&p, sim.s.run.control_period)
            });
            p.eta[0] += 1000.0;
            m.resume = vec![p];
            sim.net.inject_rx(1, m);
        }
    });
    assert_eq!(sim.channel_outcome, Some(ChannelOutcome::Complete), "{}", sim.log_text());
    let v1 = sim.vehicles[1].as_ref().unwrap();
    assert!(v1.refused.total() >= 1 && v1.rejoins == 0, "{:?}\n{}", v1.refused, sim.log_text());
    assert_eq!(sim.channel.dropouts, 0);
    assert_equal_to_reference(&sim);
}

#[test]
fn a_start_up_stall_is_named_within_15_s_of_simulated_time() {
    // Issue 23: a secured start-up hung for 67 s with nothing named until the timeout.
    // Vehicle 3 never starts: the channel names it at 10 s, the others say what they wait
    // for; the lines are few (10 s, then doubling intervals) until the abort at 60 s.
    let s = scenario(20.0);
    let times = ChannelTimes { startup_timeout: Duration::from_secs(60), ..lockstep_times() };
    let mut sim = Sim::new(s.clone(), times);
    sim.kill(3);
    sim.run(ms(9_900), |_, _| {});
    assert!(!sim.log_text().contains("still waiting"), "not before 10 s:\n{}", sim.log_text());
    sim.run(ms(12_000), |_, _| {});
    let log = sim.log_text();
    assert!(
        log.contains("channel: still waiting for packet 0 after 10 s: 4 of 5 vehicles sent it; missing vehicle 3 (/auv3/auv_node)"),
        "{log}"
    );
    for id in [0, 1, 2, 4] {
        assert!(log.contains(&format!("auv{id}: still waiting for the channel's go for step 1 after 10 s")), "{log}");
    }
    sim.run(Duration::from_secs(120), |_, _| {});
    let log = sim.log_text();
    let lines: Vec<&str> = log.lines().filter(|l| l.starts_with("channel: still waiting")).collect();
    assert_eq!(lines.len(), 2, "at 10 s and 30 s, then the abort at 60 s:\n{log}");
    assert!(lines[1].contains("after 30 s"), "{log}");
    assert!(
        matches!(&sim.channel_outcome, Some(ChannelOutcome::Aborted { reason, .. }) if reason.contains("vehicle 3"))
    );
}

#[test]
fn a_vehicle_without_a_channel_names_what_it_waits_for() {
    let s = scenario(20.0);
    let net = Network::new(s.vehicles(), Duration::from_micros(100));
    let log: Log = Rc::default();
    let mut v = Sim::vehicle(&s, 2, &net, &log);
    let mut lines_at = Vec::new();
    let outcome = loop {
        let now = net.now();
        let before = log.borrow().len();
        match v.poll(&mut net.vehicle(2), now, |_| {}) {
            Poll::Ready(o) => break o,
            Poll::Pending { until } => {
                if log.borrow().len() > before {
                    lines_at.push(now);
                }
                net.advance_to(until.max(now + Duration::from_micros(1)));
            }
        }
    };
    assert!(matches!(outcome, VehicleOutcome::Silent { next: 0, .. }), "{outcome:?}");
    assert_eq!(lines_at, vec![Duration::from_secs(10)], "{:?}", log.borrow());
    assert!(
        log.borrow()[0].starts_with(
            "auv2: still waiting for the channel's go for step 0 after 10 s: nothing usable heard from /acoustic_channel yet"
        ),
        "{:?}",
        log.borrow()
    );
}

/// The recorder as a lockstep participant (`--wait-for-recorder`): a recorder that is
/// late and slower than the run. No vehicle steps before it is ready; the run never
/// leads what it has stored by more than the window; the run is still the in-process run.
#[test]
fn the_run_waits_for_a_late_and_slow_recorder_and_never_leads_it_by_more_than_the_window() {
    let s = scenario(10.0);
    let window = 7;
    let mut sim = Sim::with(s.clone(), lockstep_times(), |c| c.wait_for_recorder(window));
    let ready_at = Duration::from_secs(2);
    // The recorder stores one step of every vehicle per 3 ms of (simulated) time, from
    // what the vehicles have published (their records), once it is ready.
    let mut worst_lead = 0u64;
    sim.run(Duration::from_secs(600), |sim, now| {
        let taken = sim.records.iter().map(|r| r.len() as u64).max().unwrap_or(0);
        if now < ready_at {
            assert_eq!(taken, 0, "a vehicle stepped before the recorder was ready");
            return;
        }
        let published = sim.records.iter().map(|r| r.len() as u64).min().unwrap_or(0);
        let stored = published.min(((now - ready_at).as_micros() / 3000) as u64);
        assert!(taken <= stored + window, "the run leads the recorder by {} > {window} steps", taken - stored);
        worst_lead = worst_lead.max(taken - stored);
        sim.net.set_recorder_stored(stored);
    });
    assert_eq!(sim.channel_outcome, Some(ChannelOutcome::Complete), "{}", sim.log_text());
    assert_eq!(worst_lead, window, "the window was used to the full, not more");
    assert!(sim.log_text().contains("waiting for the recorder"), "{}", sim.log_text());
    assert_equal_to_reference(&sim);
}

#[test]
fn a_recorder_that_never_answers_or_stalls_aborts_the_run_naming_it() {
    let s = scenario(10.0);
    // Never ready: aborted after the start-up timeout, before any step.
    let mut sim = Sim::with(s.clone(), lockstep_times(), |c| c.wait_for_recorder(5));
    sim.run(Duration::from_secs(60), |_, _| {});
    let Some(ChannelOutcome::Aborted { step, reason }) = sim.channel_outcome.clone() else {
        panic!("not aborted: {:?}\n{}", sim.channel_outcome, sim.log_text())
    };
    assert_eq!(step, 0);
    assert!(reason.contains("the recorder (/formation_recorder) has not said it matched every topic"), "{reason}");
    assert!(sim.records.iter().all(|r| r.is_empty()));
    // Stalled at 40 steps: aborted after the running timeout, having led by the window.
    let mut sim = Sim::with(s.clone(), lockstep_times(), |c| c.wait_for_recorder(5));
    sim.run(Duration::from_secs(60), |sim, _| {
        let published = sim.records.iter().map(|r| r.len() as u64).min().unwrap_or(0);
        sim.net.set_recorder_stored(published.min(40));
    });
    let Some(ChannelOutcome::Aborted { step, reason }) = sim.channel_outcome.clone() else {
        panic!("not aborted: {:?}\n{}", sim.channel_outcome, sim.log_text())
    };
    assert_eq!(step, 45, "steps 0..45 taken (40 stored + a window of 5), go 45 held");
    assert!(sim.records.iter().all(|r| r.len() == 45));
    assert!(reason.contains("holds every vehicle's telemetry of steps 0..40 only"), "{reason}");
    assert!(
        sim.vehicle_outcomes.iter().all(|o| matches!(o, Some(VehicleOutcome::Aborted { .. }))),
        "{:?}",
        sim.vehicle_outcomes
    );
}
