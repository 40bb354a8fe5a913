//! The shipped 8-, 16- and 64-follower scenarios run in-process with the paper's gains:
//! no divergence, every follower from tens of metres off its slot to below the
//! convergence band, and the steady-state lag each link adds on the leader's circle.

use crate::common::*;
use formation::control::ControlLaw;
use formation::scenario::Scenario;
use formation::sim::run;

fn shipped(name: &str) -> Scenario {
    formation::files::load_scenario(&repo().join(format!("scenarios/{name}.toml")))
        .unwrap_or_else(|e| panic!("{name}: {e}"))
}

/// Steady-state lag of one link on the circle: the PD law (27) has no feed-forward of the
/// leader's acceleration (the γ term acts on differences between followers), so a
/// follower holds the centripetal acceleration r·ω² with a position error of r·ω²/α
/// behind the vehicle it hears; the errors add up along the path from the leader.
fn lag_per_link(s: &Scenario) -> f64 {
    let path = &s.leader.path;
    path.radius * path.angular_rate.powi(2) / s.gains.alpha
}

fn converges(name: &str) {
    let s = shipped(name);
    let out = run(&s, ControlLaw::Pd, |_, _| {});
    assert_eq!(out.diverged, None, "{name}");
    let hops = s.topology.union.hops_from_leader();
    let lag = lag_per_link(&s);
    for f in &out.metrics.followers {
        let errors = &out.errors[f.id - 1];
        let (start, end) = (errors[0], *errors.last().unwrap());
        assert!(end < start / 10.0, "{name}: follower {} error {start} m → {end} m", f.id);
        assert!(f.convergence_time.is_some(), "{name}: follower {} never converges: {f:?}", f.id);
        assert!(f.steady_state_error < s.metrics.convergence_threshold, "{name}: {f:?}");
        let expected = hops[f.id].unwrap() as f64 * lag;
        assert!(
            (f.steady_state_error - expected).abs() < 0.1 * expected,
            "{name}: follower {} ({} links from the leader) ends {} m off, expected ≈ {expected} m",
            f.id,
            hops[f.id].unwrap(),
            f.steady_state_error
        );
    }
    let leader = out.records[0].last().unwrap();
    for id in 1..=s.followers() {
        let heading_error = formation::wrap_angle(out.records[id].last().unwrap().eta[4] - leader.eta[4]);
        assert!(heading_error.abs() < 0.01, "{name}: follower {id} heading error {heading_error}");
    }
}

#[test]
fn random_tree_of_8_converges() {
    converges("random-tree-8");
}

#[test]
fn binary_tree_of_16_converges() {
    converges("tree-16");
}

#[test]
fn tree_of_64_converges() {
    converges("tree-64");
}

#[test]
fn a_chain_deeper_than_the_band_allows_never_converges() {
    // Why the shipped 8-follower scenario is not a chain: follower k of a chain ends
    // k · r·ω²/α ≈ 0.087·k m off its slot, above 0.5 m from k = 6 on, whatever the
    // duration. It gathers (within 2 m), stably.
    let text = std::fs::read_to_string(repo().join("scenarios/random-tree-8.toml"))
        .unwrap()
        .replacen("graph = { kind = \"random-tree\", seed = 7 }", "graph = { kind = \"chain\" }", 1)
        .replacen("shape = \"wedge\"", "shape = \"column\"", 1);
    let s = load_text(&temp_dir("chain-8"), &text).unwrap();
    let out = run(&s, ControlLaw::Pd, |_, _| {});
    assert_eq!(out.diverged, None);
    let lag = lag_per_link(&s);
    let too_deep = (s.metrics.convergence_threshold / lag).ceil() as usize;
    assert_eq!(too_deep, 6);
    for f in &out.metrics.followers {
        assert!(f.gathering_time.is_some(), "follower {} does not gather: {f:?}", f.id);
        assert!((f.steady_state_error - f.id as f64 * lag).abs() < 0.1 * f.id as f64 * lag, "{f:?}");
        assert_eq!(f.convergence_time.is_none(), f.id >= too_deep, "{f:?}");
    }
}
