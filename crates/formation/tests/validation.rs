//! The checks of `formation::validation` never refuse what the formation itself sends:
//! every packet and delivery list of the shipped scenarios, in-process, passes them, with
//! a margin of at least 10 between what the runs reach and the physical bounds.

use formation::channel::AcousticChannel;
use formation::control::ControlLaw;
use formation::sim::{initial_states, Agent, StepError};
use formation::topology::SwitchingSchedule;
use formation::validation::{check_deliveries, check_initial, PhysicalBounds, Refusal};
use std::path::Path;
use std::sync::Arc;

fn scenario(name: &str) -> formation::scenario::Scenario {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios").join(name);
    formation::files::load_scenario(&path).unwrap()
}

/// Largest |value| the run reaches: (speed, angular rate, acceleration, angular acceleration).
fn run_checked(name: &str, kind: ControlLaw) -> [f64; 4] {
    let s = Arc::new(scenario(name));
    let bounds = PhysicalBounds::default();
    let vehicles = s.vehicles();
    let mut agents: Vec<Agent> = (0..vehicles).map(|id| Agent::new(s.clone(), id, kind).unwrap()).collect();
    let initial = initial_states(&s);
    let schedule = SwitchingSchedule::sample(&s.rates, s.switching_ends, s.run.seed);
    let mut channel = AcousticChannel::new(s.channel, vehicles);
    let mut last: Vec<Option<formation::channel::Packet>> = vec![None; vehicles];
    let mut reach = [0.0f64; 4];
    for n in 0..s.run.steps() {
        let topology = s.topology.get(schedule.active_at(n as f64 * s.run.control_period));
        let mut packets = Vec::new();
        for agent in agents.iter_mut() {
            let d = channel.deliveries_to(n, agent.id, topology);
            assert_eq!(
                check_deliveries(&bounds, &s.channel, topology, vehicles, n, agent.id, &[], &d),
                Ok(()),
                "{name} n {n}"
            );
            let (p, _) = agent.step(n, &d).unwrap();
            assert_eq!(bounds.check_packet(&p, vehicles), Ok(()), "{name} n {n} vehicle {}", p.sender);
            assert_eq!(check_initial(&p, &initial[p.sender]), Ok(()));
            if let Some(prev) = &last[p.sender] {
                assert_eq!(bounds.check_continuity(prev, &p, s.run.control_period), Ok(()), "{name} n {n}");
            }
            for k in 0..3 {
                reach[0] = reach[0].max(p.eta_dot[k].abs());
                reach[2] = reach[2].max(p.eta_ddot[k].abs());
            }
            for k in 3..5 {
                reach[1] = reach[1].max(p.eta_dot[k].abs());
                reach[3] = reach[3].max(p.eta_ddot[k].abs());
            }
            last[p.sender] = Some(p);
            packets.push(p);
        }
        for p in packets {
            assert!(channel.push(p));
        }
    }
    reach
}

#[test]
fn shipped_scenarios_pass_every_check_with_a_wide_margin() {
    let b = PhysicalBounds::default();
    for (name, kind) in [
        ("paper.toml", ControlLaw::Pd),
        ("paper.toml", ControlLaw::Baseline),
        ("paper-ring.toml", ControlLaw::Pd),
        ("paper-playout.toml", ControlLaw::Pd),
    ] {
        let [v, w, a, alpha] = run_checked(name, kind);
        eprintln!("{name} {kind:?}: max speed {v:.3} m/s, rate {w:.3} rad/s, accel {a:.3} m/s², {alpha:.3} rad/s²");
        assert!(10.0 * v <= b.speed && 10.0 * w <= b.angular_rate, "{name}: {v} {w}");
        assert!(10.0 * a <= b.acceleration && 10.0 * alpha <= b.angular_acceleration, "{name}: {a} {alpha}");
    }
}

#[test]
fn bounds_follow_what_a_scenario_allows() {
    // A scenario may start its followers faster than the default bounds, or send its
    // leader on a faster path: the bounds widen so that its own packets are never refused.
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios");
    let text = std::fs::read_to_string(dir.join("paper.toml")).unwrap();
    let vehicle_text = std::fs::read_to_string(dir.join("vehicles/paper-auv.toml")).unwrap();
    let vehicle = formation::scenario::parse_vehicle("paper-auv.toml", &vehicle_text).unwrap();
    let fast = text.replacen("surge = [0.0, 0.5]", "surge = [11.0, 12.0]", 1);
    let s = formation::scenario::parse_scenario("fast.toml", &fast, vehicle).unwrap();
    let b = PhysicalBounds::for_scenario(&s);
    assert!(b.speed >= 2.0 * 12.0, "{b:?}");
    let mut gate = formation::validation::PacketGate::for_scenario(&s);
    let s = Arc::new(s);
    // The first 20 s, while the fast starters brake against their drag: every packet passes.
    let mut agents: Vec<Agent> =
        (0..s.vehicles()).map(|id| Agent::new(s.clone(), id, ControlLaw::Pd).unwrap()).collect();
    for n in 0..400 {
        for a in agents.iter_mut() {
            let (p, _) = a.step(n, &[]).unwrap();
            assert_eq!(gate.admit(&p), Ok(()), "vehicle {} step {n}", p.sender);
            gate.accept(&p);
        }
    }
    // The paper scenario keeps the defaults (its scale is far inside them).
    let paper = PhysicalBounds::for_scenario(&scenario("paper.toml"));
    assert_eq!(paper, PhysicalBounds::default(), "{paper:?}");
}

#[test]
fn agent_refuses_steps_it_cannot_take_and_stays_unchanged() {
    let s = Arc::new(scenario("paper.toml"));
    let mut a = Agent::new(s.clone(), 2, ControlLaw::Pd).unwrap();
    let mut others: Vec<Agent> =
        [0, 1, 3, 4].iter().map(|&id| Agent::new(s.clone(), id, ControlLaw::Pd).unwrap()).collect();
    assert_eq!(a.step(3, &[]).unwrap_err(), StepError::OutOfOrder { expected: 0, got: 3 });
    let mut channel = AcousticChannel::new(s.channel, s.vehicles());
    for n in 0..5 {
        for o in others.iter_mut() {
            channel.push(o.step(n, &[]).unwrap().0);
        }
    }
    for n in 0..4 {
        a.step(n, &[]).unwrap();
    }
    // Step 4 delivers step m(4) = 0 (τ(0.2 s) = 0.159 s: a lag of 4 steps).
    let union = &s.topology.union;
    let good = channel.deliveries_to(4, 2, union);
    let before = *a.state();
    let mut bad = good.clone();
    if let Some(d) = bad.first_mut() {
        d.packet.sender = 7;
    } else {
        panic!("the union has a link into 2");
    }
    assert!(matches!(a.step(4, &bad), Err(StepError::UnknownSender(_))), "sender 7 of issue 10: no panic");
    let mut wrong_rx = good.clone();
    wrong_rx[0].receiver = 3;
    assert!(matches!(a.step(4, &wrong_rx), Err(StepError::WrongReceiver { .. })));
    let mut stale = good.clone();
    stale[0].packet.step += 1;
    assert!(matches!(a.step(4, &stale), Err(StepError::WrongStep { .. })));
    let twice = [good[0], good[0]];
    assert!(matches!(a.step(4, &twice), Err(StepError::RepeatedSender { .. })));
    assert_eq!(*a.state(), before, "a refused step leaves the agent as it was");
    assert_eq!(a.next_step(), 4);
    a.step(4, &good).unwrap();
    assert_eq!(a.next_step(), 5);
    // And a forged list shaped like the real one but one link short is the validator's to catch.
    let b = PhysicalBounds::default();
    assert_eq!(
        check_deliveries(&b, &s.channel, union, s.vehicles(), 4, 2, &[], &good[1..]),
        Err(Refusal::WrongDeliveries)
    );
}
