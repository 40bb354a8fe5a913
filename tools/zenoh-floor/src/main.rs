//! `zenoh-floor`: the lockstep floor of `lockstep-floor` (nodes/src/bin/lockstep-floor.rs)
//! over ros2-client's Zenoh backend (rmw_zenoh's key expressions and CDR): a hub sends
//! each of V vehicles a go on its own topic and waits for every answer before the next
//! step; echo processes host the vehicles. The messages have the formation's field
//! layout (`DeliveryList` with no deliveries, `AcousticPacket`), so their CDR sizes are
//! the DDS floor's. Zenoh peers on loopback TCP: the hub listens on `--port`, each echo
//! connects to it (multicast scouting off, so nothing depends on the network);
//! `ZENOH_FLOOR_HUB=ADDR` puts the hub on another address (namespace hosts).
//!
//! usage: zenoh-floor hub VEHICLES STEPS PORT | zenoh-floor echo FIRST LAST PORT
//! Prints `zenoh-floor: S steps in W s wall (X µs/step; median M µs); resends R`.

use ros2_client::{MessageTypeName, Name, NodeName, NodeOptions, QosProfile};
use serde::{Deserialize, Serialize};
use std::time::{Duration, Instant};

#[derive(Clone, Serialize, Deserialize)]
struct Time {
    sec: i32,
    nanosec: u32,
}
#[derive(Clone, Serialize, Deserialize)]
struct Header {
    stamp: Time,
    frame_id: String,
}
#[derive(Clone, Serialize, Deserialize)]
struct AcousticPacket {
    header: Header,
    sender: u32,
    step: u64,
    eta: [f64; 5],
    eta_dot: [f64; 5],
    eta_ddot: [f64; 5],
}
/// `DeliveryList` with its sequences kept empty (as the DDS floor sends it).
#[derive(Clone, Serialize, Deserialize)]
struct DeliveryList {
    header: Header,
    status: u8,
    receiver: u32,
    step: u64,
    topology: u32,
    delay: f64,
    deliveries: Vec<u8>,
    reason: String,
    absent: Vec<u32>,
    resume: Vec<u8>,
}

const GO: u8 = 0;
const END: u8 = 1;

fn config(port: u16, listen: bool) -> zenoh::Config {
    let mut c = zenoh::Config::default();
    c.insert_json5("mode", "\"peer\"").unwrap();
    c.insert_json5("scouting/multicast/enabled", "false").unwrap();
    // ZENOH_FLOOR_HUB: the hub's address (default loopback; a namespace host's address
    // when the floor is spread over hosts).
    let hub = std::env::var("ZENOH_FLOOR_HUB").unwrap_or_else(|_| "127.0.0.1".into());
    if listen {
        c.insert_json5("listen/endpoints", &format!("[\"tcp/{hub}:{port}\"]")).unwrap();
    } else {
        c.insert_json5("listen/endpoints", "[]").unwrap();
        c.insert_json5("connect/endpoints", &format!("[\"tcp/{hub}:{port}\"]")).unwrap();
    }
    c
}

fn qos() -> QosProfile {
    // The lockstep's: best effort, keep-last 32.
    QosProfile::default()
        .reliability_best_effort()
        .history(ros2_client::qos::History::KeepLast { depth: 32 })
}

fn go(v: usize, step: u64, status: u8) -> DeliveryList {
    DeliveryList {
        header: Header { stamp: Time { sec: step as i32, nanosec: 0 }, frame_id: "world_ned".into() },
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

fn topic(node: &ros2_client::Node, v: usize, kind: &str, ty: &str) -> ros2_client::Topic {
    node.create_topic(
        &Name::new(&format!("/lockstep_floor/auv{v}"), kind).unwrap(),
        MessageTypeName::new("auv_formation_msgs", ty),
        &qos(),
    )
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let num = |i: usize| -> u64 {
        args.get(i).and_then(|s| s.parse().ok()).unwrap_or_else(|| {
            eprintln!("error: usage: zenoh-floor hub VEHICLES STEPS PORT | zenoh-floor echo FIRST LAST PORT");
            std::process::exit(2)
        })
    };
    match args.get(1).map(String::as_str) {
        Some("hub") => hub(num(2) as usize, num(3), num(4) as u16),
        Some("echo") => echo(num(2) as usize, num(3) as usize, num(4) as u16),
        _ => {
            eprintln!("error: usage: zenoh-floor hub VEHICLES STEPS PORT | zenoh-floor echo FIRST LAST PORT");
            std::process::exit(2)
        }
    }
}

fn hub(vehicles: usize, steps: u64, port: u16) {
    assert!((1..=1024).contains(&vehicles) && steps >= 1, "error: 1..1024 vehicles, ≥ 1 step");
    let ctx = ros2_client::Context::with_options(ros2_client::ContextOptions::new().zenoh_config(config(port, true)))
        .expect("zenoh session");
    let node = ctx.new_node(NodeName::new("/lockstep_floor", "hub").unwrap(), NodeOptions::new()).unwrap();
    let goes: Vec<_> = (0..vehicles)
        .map(|v| node.create_publisher::<DeliveryList>(&topic(&node, v, "rx", "DeliveryList"), None).unwrap())
        .collect();
    let answers: Vec<_> = (0..vehicles)
        .map(|v| node.create_subscription::<AcousticPacket>(&topic(&node, v, "tx", "AcousticPacket"), None).unwrap())
        .collect();
    let mut answered = vec![false; vehicles];
    let (mut n, mut missing, mut resends) = (0u64, vehicles, 0u64);
    let mut step_us: Vec<u32> = Vec::with_capacity(steps as usize);
    let began = Instant::now();
    let (mut go_at, mut sent_at) = (Instant::now(), Instant::now());
    let mut started = None;
    let mut idle_since = Instant::now();
    for (v, p) in goes.iter().enumerate() {
        let _ = p.publish(go(v, 0, GO));
    }
    loop {
        let mut progressed = false;
        for (v, s) in answers.iter().enumerate() {
            while let Ok(Some((a, _))) = s.try_take() {
                progressed = true;
                if a.step == n && a.sender as usize == v && !std::mem::replace(&mut answered[v], true) {
                    missing -= 1;
                }
            }
        }
        let now = Instant::now();
        if progressed {
            idle_since = now;
        }
        if missing == 0 {
            match started {
                None => started = Some(now),
                Some(_) => step_us.push(now.duration_since(go_at).as_micros() as u32),
            }
            if n == steps {
                break;
            }
            n += 1;
            answered.iter_mut().for_each(|a| *a = false);
            missing = vehicles;
            for (v, p) in goes.iter().enumerate() {
                let _ = p.publish(go(v, n, GO));
            }
            (go_at, sent_at) = (now, now);
            continue;
        }
        let interval = Duration::from_millis(if n == 0 { 200 } else { 20 });
        if now.duration_since(sent_at) >= interval {
            for (v, p) in goes.iter().enumerate().filter(|(v, _)| !answered[*v]) {
                let _ = p.publish(go(v, n, GO));
                resends += 1;
            }
            sent_at = now;
        }
        assert!(now.duration_since(began) < Duration::from_secs(600), "error: the floor took over 600 s");
        // The Waiter's policy without mio readiness: yield for 200 µs after progress, then
        // sleep in 50-µs naps (try_take has no blocking wait to register with).
        if now.duration_since(idle_since) < Duration::from_micros(200) {
            std::thread::yield_now();
        } else {
            std::thread::sleep(Duration::from_micros(50));
        }
    }
    let wall = started.map_or(0.0, |t| t.elapsed().as_secs_f64());
    for _ in 0..3 {
        for (v, p) in goes.iter().enumerate() {
            let _ = p.publish(go(v, n, END));
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    step_us.sort_unstable();
    println!(
        "zenoh-floor: {steps} steps in {wall:.3} s wall ({:.0} µs/step; median {} µs); {vehicles} vehicles; resends {resends}",
        wall * 1e6 / steps as f64,
        step_us.get(step_us.len() / 2).copied().unwrap_or(0)
    );
}

fn echo(first: usize, last: usize, port: u16) {
    assert!(first <= last && last < 1024, "error: FIRST ≤ LAST < 1024");
    let ctx = ros2_client::Context::with_options(ros2_client::ContextOptions::new().zenoh_config(config(port, false)))
        .expect("zenoh session");
    let hosted: Vec<_> = (first..=last)
        .map(|v| {
            let node =
                ctx.new_node(NodeName::new(&format!("/lockstep_floor/auv{v}"), "echo").unwrap(), NodeOptions::new()).unwrap();
            let goes = node.create_subscription::<DeliveryList>(&topic(&node, v, "rx", "DeliveryList"), None).unwrap();
            let answers = node.create_publisher::<AcousticPacket>(&topic(&node, v, "tx", "AcousticPacket"), None).unwrap();
            (v, node, goes, answers)
        })
        .collect();
    let mut done = vec![false; hosted.len()];
    let (mut last_go, mut idle_since) = (Instant::now(), Instant::now());
    while done.iter().any(|d| !d) {
        let mut progressed = false;
        for (k, (v, _, goes, answers)) in hosted.iter().enumerate() {
            while let Ok(Some((g, _))) = goes.try_take() {
                progressed = true;
                if g.status != GO {
                    done[k] = true;
                    continue;
                }
                let _ = answers.publish(AcousticPacket {
                    header: g.header.clone(),
                    sender: *v as u32,
                    step: g.step,
                    eta: [0.0; 5],
                    eta_dot: [0.0; 5],
                    eta_ddot: [0.0; 5],
                });
            }
        }
        let now = Instant::now();
        if progressed {
            (last_go, idle_since) = (now, now);
        }
        assert!(now.duration_since(last_go) < Duration::from_secs(60), "error: no go for 60 s");
        if now.duration_since(idle_since) < Duration::from_micros(200) {
            std::thread::yield_now();
        } else {
            std::thread::sleep(Duration::from_micros(50));
        }
    }
}
