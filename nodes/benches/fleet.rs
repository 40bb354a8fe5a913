//! Fleet scale: the lockstep of N = 4, 16 and 64 followers distributed, beside the
//! in-process run and beside the DDS floor of the same process layout (`lockstep-floor`:
//! the same goes and answers, QoS, waiting and resend, and nothing else), in one run
//! so the ratios hold whatever else the machine does. Release:
//! `cargo bench -p formation-nodes --bench fleet` (scripts/bench-fleet.sh).
//!
//! For each case: the in-process `formation::sim::run` (best of 3); the floor; the
//! formation (channel + vehicle processes, uncertified: the speed, not the certificate,
//! is measured here — no lmi-tool process) with telemetry at every step and at 1 Hz;
//! each run checked equal to the in-process one. Then where a step goes, from the
//! nodes' own summaries (`acoustic-channel: per step`, `auv…: per step`), and a CDR
//! micro-benchmark of one step's lockstep messages (how much of publishing is
//! serialisation). Prints one markdown table per part (docs/distributed.md, "Fleet
//! scale").
//!
//! `FLEET_CASES=4,16` limits the cases; `FLEET_REPEAT=k` runs each distributed
//! layout k times (default 1) and reports the median.

#[path = "../tests/it/support/mod.rs"]
mod support;

use formation_nodes::msg;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

const AUV: &str = env!("CARGO_BIN_EXE_auv-node");
const CHANNEL: &str = env!("CARGO_BIN_EXE_acoustic-channel");
const FLOOR: &str = env!("CARGO_BIN_EXE_lockstep-floor");

/// One case: a shipped scenario shortened to `duration` s, and the vehicle process
/// layouts to run it in (each a list of groups of ids, and whether batched).
struct Case {
    followers: usize,
    scenario: &'static str,
    duration: f64,
    layouts: Vec<Layout>,
}

struct Layout {
    name: &'static str,
    groups: Vec<Vec<usize>>,
    /// `--batch` on every node (one go message a step for all, one packet message per
    /// vehicle process).
    batch: bool,
}

fn cases() -> Vec<Case> {
    let one_each = |v: usize| (0..v).map(|i| vec![i]).collect::<Vec<_>>();
    let leader_and_followers = |v: usize| vec![vec![0], (1..v).collect::<Vec<_>>()];
    let sixteen_to_a_process = {
        let mut g = vec![vec![0]];
        g.extend((0..4).map(|k| (1 + 16 * k..17 + 16 * k).collect()));
        g
    };
    let l = |name, groups, batch| Layout { name, groups, batch };
    let all = vec![
        Case {
            followers: 4,
            scenario: "paper",
            duration: 1000.0,
            layouts: vec![
                l("one process per vehicle", one_each(5), false),
                l("followers in one process", leader_and_followers(5), false),
                l("followers in one process, batched", leader_and_followers(5), true),
            ],
        },
        Case {
            followers: 16,
            scenario: "tree-16",
            duration: 200.0,
            layouts: vec![
                l("one process per vehicle", one_each(17), false),
                l("one process per vehicle, batched", one_each(17), true),
                l("followers in one process", leader_and_followers(17), false),
                l("followers in one process, batched", leader_and_followers(17), true),
            ],
        },
        Case {
            followers: 64,
            scenario: "tree-64",
            duration: 100.0,
            layouts: vec![
                l("one process per vehicle", one_each(65), false),
                l("followers 16 to a process", sixteen_to_a_process.clone(), false),
                l("followers 16 to a process, batched", sixteen_to_a_process, true),
                l("followers in one process", leader_and_followers(65), false),
                l("followers in one process, batched", leader_and_followers(65), true),
            ],
        },
    ];
    match std::env::var("FLEET_CASES") {
        Ok(list) => {
            let want: Vec<usize> = list.split(',').filter_map(|x| x.trim().parse().ok()).collect();
            all.into_iter().filter(|c| want.contains(&c.followers)).collect()
        }
        Err(_) => all,
    }
}

/// Children killed on drop, each logging to `dir/<name>.log`.
struct Processes {
    dir: PathBuf,
    children: Vec<(String, Child)>,
}

impl Processes {
    fn new(dir: &Path) -> Self {
        std::fs::create_dir_all(dir).unwrap();
        Self { dir: dir.to_path_buf(), children: Vec::new() }
    }
    fn spawn(&mut self, name: &str, bin: &str, args: &[String], domain: u16) {
        let log = std::fs::File::create(self.dir.join(format!("{name}.log"))).unwrap();
        let child = Command::new(bin)
            .args(args)
            .env("ROS_DOMAIN_ID", domain.to_string())
            .env("ROS_DISTRO", "kilted")
            .stdin(Stdio::null())
            .stdout(log.try_clone().unwrap())
            .stderr(log)
            .spawn()
            .unwrap();
        self.children.push((name.to_string(), child));
    }
    /// Waits for every child to exit 0 within `secs`; panics with the logs otherwise.
    fn wait_success(&mut self, secs: f64) {
        let deadline = Instant::now() + Duration::from_secs_f64(secs);
        for (name, child) in self.children.iter_mut() {
            loop {
                if let Some(status) = child.try_wait().unwrap() {
                    assert!(status.success(), "{name} exited {status}:\n{}", read(&self.dir, name));
                    break;
                }
                assert!(Instant::now() < deadline, "{name} still running after {secs} s:\n{}", read(&self.dir, name));
                std::thread::sleep(Duration::from_millis(20));
            }
        }
    }
    fn log(&self, name: &str) -> String {
        read(&self.dir, name)
    }
    fn names(&self) -> Vec<String> {
        self.children.iter().map(|(n, _)| n.clone()).collect()
    }
}

impl Drop for Processes {
    fn drop(&mut self) {
        for (_, c) in self.children.iter_mut() {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

fn read(dir: &Path, name: &str) -> String {
    std::fs::read_to_string(dir.join(format!("{name}.log"))).unwrap_or_default()
}

fn ids(group: &[usize]) -> String {
    group.iter().map(|v| v.to_string()).collect::<Vec<_>>().join(",")
}

/// The number after `key` in `line` (`"… 12.5 s wall"` with key " s wall" → the token
/// before it; with a leading key `"channel work "` → the token after it).
fn before(line: &str, key: &str) -> Option<f64> {
    line.split(key).next().filter(|_| line.contains(key))?.rsplit(' ').next()?.parse().ok()
}
fn after(line: &str, key: &str) -> Option<f64> {
    line.split(key).nth(1)?.split(' ').next()?.parse().ok()
}

/// The floor of one layout: wall µs per step.
fn floor(dir: &Path, vehicles: usize, layout: &Layout, steps: u64, domain: u16) -> f64 {
    let mut p = Processes::new(dir);
    let batch: &[String] = if layout.batch { &["--batch".to_string()] } else { &[] };
    for (k, g) in layout.groups.iter().enumerate() {
        let mut a = vec!["echo".to_string(), "--ids".into(), ids(g)];
        a.extend_from_slice(batch);
        p.spawn(&format!("echo{k}"), FLOOR, &a, domain);
    }
    let mut a = vec!["hub".to_string(), "--vehicles".into(), vehicles.to_string(), "--steps".into(), steps.to_string()];
    a.extend_from_slice(batch);
    p.spawn("hub", FLOOR, &a, domain);
    p.wait_success(600.0);
    let log = p.log("hub");
    let line = log.lines().find(|l| l.starts_with("lockstep-floor:")).expect("the hub's summary");
    before(line, " s wall").unwrap() * 1e6 / steps as f64
}

/// One distributed run's numbers.
#[derive(Clone, Copy, Default)]
struct Run {
    step_us: f64,
    cpu_s: f64,
    work: f64,
    publishing: f64,
    messages: f64,
    taking: f64,
    waiting: f64,
    vehicle_work: f64,
    telemetry: f64,
}

fn formation(dir: &Path, scenario: &Path, layout: &Layout, telemetry_every: u64, domain: u16) -> Run {
    let _ = std::fs::remove_dir_all(dir);
    let mut p = Processes::new(dir);
    let run = dir.join("run");
    let common = |a: &mut Vec<String>| {
        a.extend(["--scenario".into(), scenario.display().to_string(), "--run-dir".into(), run.display().to_string()])
    };
    let batch: &[String] = if layout.batch { &["--batch".to_string()] } else { &[] };
    let mut ch = vec!["--timeout".to_string(), "10".into()];
    ch.extend_from_slice(batch);
    common(&mut ch);
    p.spawn("acoustic-channel", CHANNEL, &ch, domain);
    for (k, g) in layout.groups.iter().enumerate() {
        let mut a = vec!["--ids".to_string(), ids(g), "--timeout".into(), "20".into()];
        a.extend_from_slice(batch);
        a.extend(["--telemetry-every".into(), telemetry_every.to_string(), "--allow-uncertified".into()]);
        common(&mut a);
        p.spawn(&format!("auv-group{k}"), AUV, &a, domain);
    }
    p.wait_success(900.0);
    support::assert_equal_to_in_process(scenario, &run);
    let channel = p.log("acoustic-channel");
    let done = channel.lines().find(|l| l.starts_with("acoustic-channel: run complete")).expect("run complete");
    let steps = after(done, "run complete: ").unwrap();
    let per = channel.lines().find(|l| l.starts_with("acoustic-channel: per step")).expect("channel breakdown");
    let mut r = Run {
        step_us: before(done, " s wall").unwrap() * 1e6 / steps,
        cpu_s: before(done, " s CPU").unwrap(),
        work: after(per, "channel work ").unwrap(),
        publishing: after(per, "publishing ").unwrap(),
        messages: after(per.split("publishing ").nth(1).unwrap(), "µs (").unwrap(),
        taking: after(per, "taking ").unwrap(),
        waiting: after(per, "waiting ").unwrap(),
        ..Default::default()
    };
    for name in p.names().iter().filter(|n| n.starts_with("auv-group")) {
        let log = p.log(name);
        // The process's CPU (its first vehicle's summary), and its breakdown line.
        let cpu = log.lines().find(|l| l.contains(": done:")).and_then(|l| before(l, " s CPU")).unwrap();
        let per = log.lines().find(|l| l.contains(": per step (mean, this process")).expect("vehicle breakdown");
        r.cpu_s += cpu;
        r.vehicle_work += after(per, "vehicle work ").unwrap();
        r.telemetry += after(per, "telemetry ").unwrap();
    }
    r
}

/// µs to CDR-serialise one step's lockstep messages (a go with each receiver's union
/// in-neighbours' deliveries, and every vehicle's packet), as RustDDS does on write.
fn serialisation_us(s: &formation::scenario::Scenario) -> f64 {
    let packet = |v: usize| msg::AcousticPacket {
        header: formation_nodes::convert::header(1.0, formation_nodes::convert::WORLD_FRAME),
        sender: v as u32,
        step: 20,
        eta: [1.0; 5],
        eta_dot: [0.5; 5],
        eta_ddot: [0.25; 5],
    };
    let lists: Vec<msg::DeliveryList> = (0..s.vehicles())
        .map(|v| msg::DeliveryList {
            header: formation_nodes::convert::header(1.0, formation_nodes::convert::WORLD_FRAME),
            status: msg::DeliveryList::STATUS_GO,
            receiver: v as u32,
            step: 20,
            topology: 1,
            delay: 0.5,
            deliveries: s
                .topology
                .union
                .links
                .iter()
                .filter(|l| l.to == v)
                .map(|l| msg::Delivery { weight: 1.0, packet: packet(l.from), acceleration: [0.1; 5] })
                .collect(),
            reason: String::new(),
            absent: Vec::new(),
            resume: Vec::new(),
        })
        .collect();
    let packets: Vec<msg::AcousticPacket> = (0..s.vehicles()).map(packet).collect();
    let reps = 2000;
    let mut buf = Vec::with_capacity(4096);
    let t = Instant::now();
    for _ in 0..reps {
        for l in &lists {
            buf.clear();
            cdr_encoding::to_writer::<_, byteorder::LittleEndian, _>(&mut buf, std::hint::black_box(l)).unwrap();
        }
        for p in &packets {
            buf.clear();
            cdr_encoding::to_writer::<_, byteorder::LittleEndian, _>(&mut buf, std::hint::black_box(p)).unwrap();
        }
    }
    t.elapsed().as_secs_f64() * 1e6 / reps as f64
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    let dir = support::TempDir::new("fleet");
    let repeat: usize = std::env::var("FLEET_REPEAT").ok().and_then(|s| s.parse().ok()).unwrap_or(1).max(1);
    let mut speed = vec![
        "| followers | layout (vehicle processes) | steps | in-process µs/step | floor µs/step | formation µs/step (telemetry every step) | ÷ floor | × real time | formation µs/step (telemetry 1 Hz) | ÷ floor | × real time | CPU s (every step) |".to_string(),
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |".to_string(),
    ];
    let mut breakdown = vec![
        "| followers | layout | telemetry | channel work | publishing (msgs) | of which CDR | taking | channel waiting | vehicles' work (sum over processes) | vehicles' telemetry (sum) |".to_string(),
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |".to_string(),
    ];
    // A fresh private domain per run (nothing discovered from the last one), cycling
    // through four of this process's own.
    let mut runs = 0u16;
    let mut next_domain = || {
        runs += 1;
        200 + (std::process::id() % 8) as u16 * 4 + runs % 4
    };
    for case in cases() {
        let scenario = support::short_scenario(&dir.path, case.scenario, case.duration, 2022);
        let s = formation::files::load_scenario(&scenario).unwrap();
        assert_eq!(s.followers(), case.followers);
        let steps = s.run.steps();
        let period = s.run.control_period;
        let kind = s.run.controllers[0];
        let in_process = (0..3)
            .map(|_| {
                let t = Instant::now();
                std::hint::black_box(formation::sim::run(&s, kind, |_, _| {}));
                t.elapsed().as_secs_f64()
            })
            .fold(f64::INFINITY, f64::min);
        let cdr = serialisation_us(&s);
        eprintln!("N = {}: {} s, {steps} steps; in-process {in_process:.3} s", case.followers, case.duration);
        for (li, layout) in case.layouts.iter().enumerate() {
            let mut floors = Vec::new();
            let mut every = Vec::new();
            let mut slow = Vec::new();
            for rep in 0..repeat {
                let tag = format!("n{}-layout{li}-{rep}", case.followers);
                floors.push(floor(&dir.path.join(format!("floor-{tag}")), s.vehicles(), layout, steps, next_domain()));
                every.push(formation(&dir.path.join(format!("every-{tag}")), &scenario, layout, 1, next_domain()));
                let hz = (1.0 / period).round().max(1.0) as u64;
                slow.push(formation(&dir.path.join(format!("slow-{tag}")), &scenario, layout, hz, next_domain()));
                eprintln!(
                    "  {}: floor {:.0} µs, formation {:.0} µs (telemetry every step), {:.0} µs (1 Hz)",
                    layout.name, floors[rep], every[rep].step_us, slow[rep].step_us
                );
            }
            let floor_us = median(floors);
            let pick = |runs: &[Run]| {
                let m = median(runs.iter().map(|r| r.step_us).collect());
                *runs.iter().find(|r| r.step_us == m).unwrap()
            };
            let (e, l) = (pick(&every), pick(&slow));
            let rt = |us: f64| period * 1e6 / us;
            speed.push(format!(
                "| {} | {} ({}) | {steps} | {:.1} | {floor_us:.0} | {:.0} | {:.2} | {:.0} | {:.0} | {:.2} | {:.0} | {:.1} |",
                case.followers,
                layout.name,
                layout.groups.len(),
                in_process * 1e6 / steps as f64,
                e.step_us,
                e.step_us / floor_us,
                rt(e.step_us),
                l.step_us,
                l.step_us / floor_us,
                rt(l.step_us),
                e.cpu_s,
            ));
            for (what, r) in [("every step", e), ("1 Hz", l)] {
                breakdown.push(format!(
                    "| {} | {} | {what} | {:.0} | {:.0} ({:.1}) | {cdr:.0} | {:.0} | {:.0} | {:.0} | {:.0} |",
                    case.followers,
                    layout.name,
                    r.work,
                    r.publishing,
                    r.messages,
                    r.taking,
                    r.waiting,
                    r.vehicle_work,
                    r.telemetry
                ));
            }
        }
    }
    println!("\nLockstep step time (µs per control step of 0.05 s; one run each unless FLEET_REPEAT):\n");
    println!("{}", speed.join("\n"));
    println!("\nWhere a step goes (µs per step, means; the channel's from its own timers, the vehicles' summed over their processes):\n");
    println!("{}", breakdown.join("\n"));
}
