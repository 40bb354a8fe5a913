//! The paper scenario in one process: physics checks, not picture matching.

use crate::common::*;
use formation::control::ControlLaw;
use formation::sim::run;

#[test]
fn paper_gains_converge_and_leader_tracks_helix() {
    let s = paper();
    let out = run(&s, ControlLaw::Pd, |_, _| {});
    let m = &out.metrics;
    assert!(m.leader_tracking_rms < 1e-3, "leader RMS {}", m.leader_tracking_rms);
    for f in &m.followers {
        assert!(f.convergence_time.is_some(), "follower {} never converges: {f:?}", f.id);
        assert!(f.steady_state_error < 0.3, "follower {}: {f:?}", f.id);
        assert!(f.last_saturated.unwrap_or(0.0) < 400.0, "follower {} still saturating: {f:?}", f.id);
    }
    // Attitude consensus: every follower ends on the leader's heading and level.
    let leader = out.records[0].last().unwrap();
    for id in 1..=4 {
        let r = out.records[id].last().unwrap();
        let heading_error = formation::wrap_angle(r.eta[4] - leader.eta[4]);
        assert!(heading_error.abs() < 0.01, "follower {id} heading error {heading_error}");
        assert!(r.eta[3].abs() < 0.01, "follower {id} pitch {}", r.eta[3]);
    }
    // Formation offsets hold at the end: follower i sits at leader + d_i.
    for id in 1..=4 {
        let d = (out.records[id].last().unwrap().eta - leader.eta - s.offsets[id]).fixed_rows::<3>(0).norm();
        assert!(d < 0.3, "follower {id} off its slot by {d} m");
    }
}

#[test]
fn baseline_runs_on_the_same_seed() {
    let s = paper();
    let pd = run(&s, ControlLaw::Pd, |_, _| {});
    let base = run(&s, ControlLaw::Baseline, |_, _| {});
    // Same initial states and the same switching sequence.
    for id in 0..5 {
        assert_eq!(pd.records[id][0].eta, base.records[id][0].eta);
    }
    assert_eq!(pd.switches, base.switches);
    // But different laws: the γ term changes the followers' commands.
    let differs = (1..5).any(|id| pd.records[id].iter().zip(&base.records[id]).any(|(a, b)| a.u_cmd != b.u_cmd));
    assert!(differs);
}

#[test]
fn same_seed_gives_identical_output_and_another_seed_does_not() {
    let mut s = paper();
    s.run.duration = 100.0;
    let a = run(&s, ControlLaw::Pd, |_, _| {});
    let b = run(&s, ControlLaw::Pd, |_, _| {});
    assert_eq!(a.records, b.records);
    assert_eq!(a.switches, b.switches);
    s.run.seed += 1;
    let c = run(&s, ControlLaw::Pd, |_, _| {});
    assert_ne!(a.records[1][0].eta, c.records[1][0].eta);
    assert_ne!(a.switches, c.switches);
}

#[test]
fn integration_step_is_small_enough() {
    // Halving the RK4 step changes the state after 100 s of the paper scenario by less
    // than 1e-4 m (positions) and 1e-5 rad (attitudes); measured: 9.0e-6 m, 1.4e-6 rad.
    // Control is held on the same 0.05 s grid in both runs, so only the integration
    // error differs (it is larger than RK4's h⁴ alone because the low-speed switch of
    // the linearization is decided on the grid and amplifies tiny differences).
    let mut s = paper();
    s.run.duration = 100.0;
    s.run.record_every = 1;
    let coarse = run(&s, ControlLaw::Pd, |_, _| {});
    s.run.integration_step /= 2.0;
    let fine = run(&s, ControlLaw::Pd, |_, _| {});
    let mut worst = (0.0f64, 0.0f64);
    for id in 0..5 {
        let (a, b) = (coarse.records[id].last().unwrap(), fine.records[id].last().unwrap());
        let d = a.eta - b.eta;
        worst.0 = worst.0.max(d.fixed_rows::<3>(0).norm());
        worst.1 = worst.1.max(d[3].abs().max(d[4].abs()));
    }
    eprintln!("step halving: Δposition {:.3e} m, Δangle {:.3e} rad", worst.0, worst.1);
    assert!(worst.0 < 1e-4 && worst.1 < 1e-5, "{worst:?}");
}

#[test]
fn topology_switches_then_union() {
    let s = paper();
    let out = run(&s, ControlLaw::Pd, |_, _| {});
    let before: Vec<usize> = out.channel.iter().filter(|c| c.active.number() != 0).map(|c| c.active.number()).collect();
    assert!(before.iter().all(|&m| (1..=4).contains(&m)));
    for m in 1..=4 {
        assert!(before.contains(&m), "mode {m} never active");
    }
    // Only the union after 800 s, and only there.
    for (k, c) in out.channel.iter().enumerate() {
        let t = out.records[0][k].time;
        assert_eq!(c.active.number() == 0, t >= 800.0, "t = {t}");
    }
}

#[test]
fn acceleration_playout_converges_and_changes_only_the_gamma_term() {
    // scenarios/paper-playout.toml: the γ terms use 17-step-old accelerations (the
    // certified sampled channel, docs/certification.md §5.1). Same start and switching as
    // the paper run, different commands, and it converges as well.
    let s = formation::files::load_scenario(&repo().join("scenarios/paper-playout.toml")).unwrap();
    assert_eq!(s.channel.acceleration_playout, Some(17));
    let played = run(&s, ControlLaw::Pd, |_, _| {});
    let paper_run = run(&paper(), ControlLaw::Pd, |_, _| {});
    assert_eq!(played.switches, paper_run.switches);
    for id in 0..5 {
        assert_eq!(played.records[id][0].eta, paper_run.records[id][0].eta);
    }
    let differs =
        (1..5).any(|id| played.records[id].iter().zip(&paper_run.records[id]).any(|(a, b)| a.u_cmd != b.u_cmd));
    assert!(differs, "the playout must change the followers' commands");
    for f in &played.metrics.followers {
        assert!(f.convergence_time.is_some(), "follower {} never converges: {f:?}", f.id);
        assert!(f.steady_state_error < 0.3, "follower {}: {f:?}", f.id);
    }
}
