//! In-process speed of the paper scenario (release build: `cargo bench --bench in_process`).
//!
//! Reports the wall time of the 1000-s run (20,000 control steps) for the paper's four
//! followers and for 16 and 64 followers, and each as a ratio to the 4-follower run
//! measured in the same process, plus the real-time factor. Best of several repeats.

use formation::control::ControlLaw;
use formation::generate::{Graph, ModeSplit, Shape};
use formation::scenario::Scenario;
use formation::topology::{Topology, TopologySet};
use std::time::Instant;

/// The paper scenario with `n` followers, as a scenario file would generate it
/// (`[formation] shape = "centred-column"`, `spacing = 10.0`; `graph = { kind = "chain" }`,
/// `modes = { kind = "round-robin", count = 4 }`): offsets every 10 m along north,
/// alternately behind and ahead; the chain 0→1→…→n, link into follower i in mode (i − 1) mod 4.
fn with_followers(base: &Scenario, n: usize) -> Scenario {
    let mut s = base.clone();
    s.offsets = Shape::CentredColumn.offsets(n, 10.0);
    let links = Graph::Chain.links(n);
    let modes = ModeSplit::RoundRobin { count: 4 }.modes(&links);
    s.topology = TopologySet::new(modes.into_iter().map(|links| Topology { followers: n, links }).collect())
        .expect("chain has a spanning tree");
    s
}

fn time_run(s: &Scenario, repeats: usize) -> f64 {
    (0..repeats)
        .map(|_| {
            let t = Instant::now();
            let out = formation::sim::run(s, ControlLaw::Pd, |_, _| {});
            std::hint::black_box(&out);
            t.elapsed().as_secs_f64()
        })
        .fold(f64::INFINITY, f64::min)
}

fn main() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let paper = formation::files::load_scenario(&root.join("scenarios/paper.toml")).expect("paper scenario");
    let simulated = paper.run.duration;
    println!(
        "in-process run of `{}` ({} s simulated, {} steps), best of runs:",
        paper.name,
        simulated,
        paper.run.steps()
    );
    println!("{:>10} {:>12} {:>16} {:>18}", "followers", "wall (s)", "× 4-follower", "× real time");
    let mut base = None;
    for (n, repeats) in [(4, 7), (16, 3), (64, 2)] {
        let s = with_followers(&paper, n);
        let wall = time_run(&s, repeats);
        let b = *base.get_or_insert(wall);
        println!("{n:>10} {wall:>12.3} {:>16.2} {:>18.0}", wall / b, simulated / wall);
    }
}
