//! The single-run baseline of `scripts/bench-campaign.sh` (release: `cargo bench --bench
//! campaign_single`): one paper-scenario run in-process exactly as a campaign runs it
//! (metrics only, no time series), seeds 1..=7, one thread; prints the median wall time.

use formation::control::ControlLaw;
use formation::sim::{run_with, RunOptions};
use std::time::Instant;

fn main() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let paper = formation::files::load_scenario(&root.join("scenarios/paper.toml")).expect("paper scenario");
    let options = RunOptions { record: false, diverged_error: 1000.0 };
    let mut times: Vec<f64> = (1..=7)
        .map(|seed| {
            let mut s = paper.clone();
            s.run.seed = seed;
            let t = Instant::now();
            let out = run_with(&s, ControlLaw::Pd, options, |_, _| {});
            std::hint::black_box(&out);
            t.elapsed().as_secs_f64()
        })
        .collect();
    times.sort_by(f64::total_cmp);
    println!("single run (paper, 1000 s, metrics only, one thread): median {:.4} s of 7 seeds", times[3]);
}
