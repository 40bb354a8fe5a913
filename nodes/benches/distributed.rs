//! Distributed vs in-process speed of the 1000-s paper scenario (20,000 steps), in one
//! bench (release: `cargo bench -p formation-nodes --bench distributed`, or
//! launch-scripts/bench-distributed.sh).
//!
//! Runs `formation::sim::run` in this process (best of 3), then the formation as seven
//! processes (lmi-tool, channel, leader, four followers) on a private domain, once with
//! Reliable and once with BestEffort lockstep QoS; checks each distributed run equals
//! the in-process one, and reports wall times and where a step's time goes (from the
//! nodes' own summaries).

#[path = "../tests/it/support/mod.rs"]
mod support;

use std::time::Instant;

fn main() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..").canonicalize().unwrap();
    let dir = support::TempDir::new("bench");
    let scenario = support::short_paper(&dir.path, "paper.toml", 1000.0, 2022);
    // short_paper at 1000 s is the paper scenario itself, with switching to 2/3 of the
    // run: put the paper's own 800 s back.
    let text = std::fs::read_to_string(&scenario)
        .unwrap()
        .replace("switching_ends = 667.0", "switching_ends = 800.0")
        .replace("steady_state_window = 200.0", "steady_state_window = 100.0");
    std::fs::write(&scenario, text).unwrap();
    let s = formation::files::load_scenario(&scenario).unwrap();
    assert_eq!(
        s,
        {
            let mut p = formation::files::load_scenario(&root.join("scenarios/paper.toml")).unwrap();
            p.name = s.name.clone();
            p
        },
        "bench scenario is the paper's"
    );
    let steps = s.run.steps();
    let kind = s.run.controllers[0];

    let in_process = (0..3)
        .map(|_| {
            let t = Instant::now();
            std::hint::black_box(formation::sim::run(&s, kind, |_, _| {}));
            t.elapsed().as_secs_f64()
        })
        .fold(f64::INFINITY, f64::min);
    println!("paper scenario: {} s simulated, {steps} control steps, 5 vehicles", s.run.duration);
    println!(
        "in-process  formation::sim::run            {in_process:8.3} s wall  ({:.1} µs/step)",
        in_process * 1e6 / steps as f64
    );

    for (k, qos) in ["reliable", "best-effort"].iter().enumerate() {
        let run_dir = dir.path.join(format!("run-{qos}"));
        let _ = std::fs::remove_dir_all(dir.path.join("run"));
        let t = Instant::now();
        let f = support::Formation::start_with(
            &dir.path,
            &scenario,
            support::domain(6 + k as u16),
            &support::Order::Normal,
            &[],
            &[],
            &["--lockstep-qos", qos],
        );
        let channel_log = f.expect_success(600.0);
        let total = t.elapsed().as_secs_f64();
        std::fs::rename(dir.path.join("run"), &run_dir).unwrap();
        let vehicle_lines: Vec<String> = (0..s.vehicles())
            .map(|v| std::fs::read_to_string(dir.path.join(format!("auv{v}.log"))).unwrap())
            .flat_map(|l| l.lines().filter(|l| l.contains(": done:")).map(String::from).collect::<Vec<_>>())
            .collect();
        let lockstep = channel_log
            .lines()
            .find(|l| l.starts_with("acoustic-channel: run complete"))
            .and_then(|l| l.split(" steps in ").nth(1))
            .and_then(|r| r.split(' ').next())
            .and_then(|x| x.parse::<f64>().ok())
            .unwrap_or(f64::NAN);
        let cpu: f64 = channel_log
            .lines()
            .chain(vehicle_lines.iter().map(String::as_str))
            .filter_map(|l| l.split(" s CPU").next().filter(|_| l.contains(" s CPU")))
            .filter_map(|head| head.rsplit(' ').next().and_then(|x| x.parse::<f64>().ok()))
            .sum();
        println!(
            "distributed ({qos:>11} lockstep)       {total:8.3} s wall from spawn to exit; lockstep {lockstep:.3} s ({:.0} µs/step) = {:.0}× the in-process run",
            lockstep * 1e6 / steps as f64,
            lockstep / in_process
        );
        println!(
            "    CPU of channel + vehicles {cpu:.2} s = {:.0} µs per step ({:.2} of the 2 cores during the lockstep); {:.0} µs per lockstep message (10 a step)",
            cpu * 1e6 / steps as f64,
            cpu / lockstep,
            cpu * 1e6 / steps as f64 / 10.0
        );
        for l in channel_log.lines().filter(|l| l.starts_with("acoustic-channel:")) {
            println!("    {l}");
        }
        for l in &vehicle_lines {
            println!("    {l}");
        }
        support::assert_equal_to_in_process(&scenario, &run_dir);
    }
}
