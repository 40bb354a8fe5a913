//! The distributed formation against the in-process reference, each test on its own
//! private ROS_DOMAIN_ID, every process killed when a test ends, every wait bounded:
//!
//! - a distributed paper run (60 s) gives the in-process trajectories to 1e-9 (in fact
//!   bit for bit);
//! - the start order of the nodes does not matter (run with an acceleration playout, so
//!   the playout is also checked against the in-process run);
//! - a follower killed mid-run is named by the channel and every node exits non-zero;
//! - two formations on two domains do not interfere;
//! - bad packets injected on a vehicle's tx topic are rejected and counted, and change
//!   nothing.
//!
//! Tests run one at a time (each starts seven processes on a 2-core machine).

use crate::support::*;

#[test]
fn distributed_paper_run_equals_in_process_run() {
    let _one = serial();
    let dir = TempDir::new("equal");
    let scenario = short_paper(&dir.path, "s.toml", 60.0, 2022);
    let f = Formation::start(&dir.path, &scenario, domain(0), &Order::Normal, &[]);
    f.expect_success(120.0);
    assert_equal_to_in_process(&scenario, &dir.path.join("run"));
}

#[test]
fn a_reliable_lockstep_equals_the_in_process_run() {
    // Issue 20: the lockstep QoS is a flag given to every node (`--lockstep-qos`), no
    // longer the AUV_LOCKSTEP_QOS variable; reliable topics give the same numbers.
    let _one = serial();
    let dir = TempDir::new("reliable");
    let scenario = short_paper(&dir.path, "s.toml", 20.0, 2022);
    let every_node = ["--lockstep-qos", "reliable", "--spin-us", "100"];
    let f = Formation::start_with(&dir.path, &scenario, domain(2), &Order::Normal, &[], &[], &every_node);
    f.expect_success(120.0);
    assert!(assert_equal_to_in_process(&scenario, &dir.path.join("run")), "bit for bit");
}

#[test]
fn the_baseline_runs_on_its_own_certificate_and_equals_the_in_process_run() {
    // Issue 20: the lmi-tool certifies the baseline's own closed loop (γ = 0, no γ term
    // between followers); the followers verify that proof, run the baseline, and say so.
    let _one = serial();
    let dir = TempDir::new("baseline");
    let scenario = short_paper(&dir.path, "s.toml", 30.0, 2022);
    let text = std::fs::read_to_string(&scenario).unwrap();
    let line = text.lines().find(|l| l.trim_start().starts_with("controllers")).unwrap().to_string();
    std::fs::write(&scenario, text.replace(&line, r#"controllers = ["baseline"]"#)).unwrap();
    let f = Formation::start(&dir.path, &scenario, domain(5), &Order::Normal, &[]);
    f.expect_success(120.0);
    assert!(assert_equal_to_in_process(&scenario, &dir.path.join("run")), "bit for bit");
    if has_lmi_tool() {
        let lmi = std::fs::read_to_string(dir.path.join("lmi-tool.log")).unwrap();
        assert!(lmi.contains("baseline law: CERTIFIED") && !lmi.contains("pd law"), "{lmi}");
        for v in 1..=4 {
            let log = std::fs::read_to_string(dir.path.join(format!("auv{v}.log"))).unwrap();
            assert!(
                log.contains("ran the baseline law with gains certified for the baseline law"),
                "auv{v} names its law and certificate:\n{log}"
            );
        }
    }
}

#[test]
fn the_predictor_runs_uncertified_and_equals_the_in_process_run_on_the_paper_and_tdma_channels() {
    // Issue 21: the predictor law (docs/predictor-law.md) takes each packet's exact age
    // from its step and the follower's own present state; distributed it must give the
    // in-process trajectories bit for bit. Its check is not an LMI certificate, so the
    // lmi-tool node does not certify it and the followers run --allow-uncertified.
    let _one = serial();
    for (base, duration, d) in [("paper", 30.0, 2), ("paper-tdma-modem", 60.0, 3)] {
        let dir = TempDir::new(&format!("predictor-{base}"));
        let scenario = short_scenario(&dir.path, base, duration, 2022);
        let text = std::fs::read_to_string(&scenario).unwrap();
        let line = text.lines().find(|l| l.trim_start().starts_with("controllers")).unwrap().to_string();
        std::fs::write(&scenario, text.replace(&line, r#"controllers = ["predictor"]"#)).unwrap();
        let f = Formation::start_with(
            &dir.path,
            &scenario,
            domain(d),
            &Order::Normal,
            &[],
            &["lmi-tool"],
            &["--allow-uncertified"],
        );
        f.expect_success(120.0);
        assert!(assert_equal_to_in_process(&scenario, &dir.path.join("run")), "{base}: bit for bit");
    }
}

#[test]
fn distributed_modem_runs_equal_in_process_runs() {
    // The modem channel (issue 15) in the channel node: TDMA (certified: the lmi-tool
    // node's proof, checked by every follower) and ALOHA with bursty losses and SNR
    // errors (not certifiable: the followers run --allow-uncertified). 100 s = five
    // 20 s cycles of fates decided from the vehicles' own packets.
    let _one = serial();
    let dir = TempDir::new("modem-tdma");
    let tdma = short_scenario(&dir.path, "paper-tdma-modem", 100.0, 2022);
    let f = Formation::start(&dir.path, &tdma, domain(6), &Order::Normal, &[]);
    let log = f.expect_success(120.0);
    assert!(log.contains("delivered of sent"), "{log}");
    assert_equal_to_in_process(&tdma, &dir.path.join("run"));
    let dir = TempDir::new("modem-aloha");
    let aloha = short_scenario(&dir.path, "paper-aloha-modem", 100.0, 7);
    let f = Formation::start_with(
        &dir.path,
        &aloha,
        domain(7),
        &Order::Normal,
        &[],
        &["lmi-tool"],
        &["--allow-uncertified"],
    );
    let log = f.expect_success(120.0);
    assert!(log.contains("lost:"), "ALOHA loses frames in 100 s:\n{log}");
    assert_equal_to_in_process(&aloha, &dir.path.join("run"));
}

#[test]
fn start_order_does_not_matter() {
    let _one = serial();
    let dir = TempDir::new("order");
    let scenario = short_paper(&dir.path, "s.toml", 30.0, 2022);
    // With an acceleration playout, so that this run also checks that the channel node
    // hands every vehicle the same 17-step-old accelerations as the in-process channel.
    with_acceleration_playout(&scenario, 17);
    // Followers first, the leader, the lmi-tool, and the channel last; with pauses longer
    // than discovery so that early messages really are sent before anyone listens.
    let f = Formation::start(&dir.path, &scenario, domain(1), &Order::Reversed { pause_ms: 400 }, &[]);
    f.expect_success(120.0);
    assert_equal_to_in_process(&scenario, &dir.path.join("run"));
}

#[test]
fn killed_follower_is_named_and_every_node_exits_non_zero() {
    let _one = serial();
    let dir = TempDir::new("kill");
    let scenario = short_paper(&dir.path, "s.toml", 600.0, 2022);
    // Paced at 20× real time, so the run is surely in progress when the follower dies;
    // --no-rejoin: abort as lockstep does (a paced run would let it drop out and rejoin).
    let mut f = Formation::start(&dir.path, &scenario, domain(2), &Order::Normal, &["--rate", "20", "--no-rejoin"]);
    f.wait_for_log("acoustic-channel", "lockstep started", 60.0);
    std::thread::sleep(std::time::Duration::from_millis(800));
    f.kill("auv3");
    let codes = f.wait_all(40.0);
    let channel_log = f.log("acoustic-channel");
    assert_eq!(codes["acoustic-channel"], Some(4), "channel exits with TIMEOUT:\n{channel_log}");
    assert!(
        channel_log.contains("vehicle 3 (/auv3/auv_node) sent no packet for step"),
        "the channel names the missing node:\n{channel_log}"
    );
    for v in ["auv0", "auv1", "auv2", "auv4"] {
        let log = f.log(v);
        assert_eq!(codes[v], Some(3), "{v} exits with ABORTED:\n{log}");
        assert!(log.contains("aborted the run") && log.contains("/auv3/auv_node"), "{v} says who is missing:\n{log}");
    }
}

#[test]
fn a_restarted_follower_rejoins_a_paced_run() {
    // Issue 10: a follower killed and restarted by hand was neither let back in nor refused.
    let _one = serial();
    let dir = TempDir::new("rejoin");
    let scenario = short_paper(&dir.path, "s.toml", 200.0, 2022);
    let mut f = Formation::start(&dir.path, &scenario, domain(0), &Order::Normal, &["--rate", "20"]);
    f.wait_for_log("acoustic-channel", "lockstep started", 60.0);
    std::thread::sleep(std::time::Duration::from_millis(1000));
    f.kill("auv2");
    std::thread::sleep(std::time::Duration::from_millis(2000));
    f.restart("auv2");
    let channel_log = f.expect_success(120.0);
    assert!(channel_log.contains("vehicle 2 (/auv2/auv_node) silent at step"), "{channel_log}");
    assert!(
        channel_log.contains("vehicle 2 (/auv2/auv_node) is back at step")
            || channel_log.contains("vehicle 2 (/auv2/auv_node) answered its rejoin offer one step late"),
        "{channel_log}"
    );
    assert!(channel_log.contains("dropouts 1, rejoins 1"), "{channel_log}");
    let auv2 = std::fs::read_to_string(dir.path.join("auv2.log")).unwrap();
    assert!(auv2.contains("taken back into the run at step"), "{auv2}");
}

#[test]
fn a_restarted_follower_is_refused_at_once_in_lockstep() {
    let _one = serial();
    let dir = TempDir::new("restart-lockstep");
    let scenario = short_paper(&dir.path, "s.toml", 1000.0, 2022);
    // A long channel timeout: the refusal must come from the restart, not the timeout.
    let mut f = Formation::start(&dir.path, &scenario, domain(1), &Order::Normal, &["--timeout", "20"]);
    f.wait_for_log("acoustic-channel", "lockstep started", 60.0);
    // Let the run get well past step 1 first: a follower killed between its packets 0 and
    // 1 restarts with the very same packet 0, which the channel cannot tell from a resend
    // (seen once on a loaded CI machine: the run then aborts on the timeout instead).
    std::thread::sleep(std::time::Duration::from_secs(2));
    f.kill("auv2");
    let killed = std::time::Instant::now();
    f.restart("auv2");
    let codes = f.wait_all(60.0);
    let channel_log = f.log("acoustic-channel");
    assert_eq!(codes["acoustic-channel"], Some(4), "{channel_log}");
    assert!(channel_log.contains("vehicle 2 (/auv2/auv_node) restarted at step"), "{channel_log}");
    assert!(killed.elapsed().as_secs_f64() < 20.0, "refused before the timeout");
    let auv2 = f.log("auv2");
    assert!(auv2.contains("joined a run in progress"), "{auv2}");
    assert_eq!(codes["auv2"], Some(3), "the restarted follower hears why:\n{auv2}");
}

#[test]
fn two_formations_on_two_domains_do_not_interfere() {
    let _one = serial();
    let dir_a = TempDir::new("domain-a");
    let dir_b = TempDir::new("domain-b");
    // Different seeds: different initial states and switching, so crosstalk would show.
    let a = short_paper(&dir_a.path, "a.toml", 30.0, 2022);
    let b = short_paper(&dir_b.path, "b.toml", 30.0, 7);
    let fa = Formation::start(&dir_a.path, &a, domain(3), &Order::Normal, &[]);
    let fb = Formation::start(&dir_b.path, &b, domain(4), &Order::Normal, &[]);
    fa.expect_success(180.0);
    fb.expect_success(180.0);
    assert_equal_to_in_process(&a, &dir_a.path.join("run"));
    assert_equal_to_in_process(&b, &dir_b.path.join("run"));
}

#[test]
fn bad_packets_are_rejected_counted_and_change_nothing() {
    let _one = serial();
    let dir = TempDir::new("bad");
    let scenario = short_paper(&dir.path, "s.toml", 60.0, 2022);
    let d = domain(5);
    let f = Formation::start(&dir.path, &scenario, d, &Order::Normal, &["--rate", "20"]);
    f.wait_for_log("acoustic-channel", "lockstep started", 60.0);
    let sent = inject_bad_packets(d, 1, std::time::Duration::from_millis(1500));
    assert!(sent > 0);
    // Issue 10's forgeries, aimed at the step vehicle 2 waits for.
    let (lists, packets) = inject_forgeries(d, 2, std::time::Duration::from_millis(1500));
    assert!(lists > 0 && packets > 0);
    let channel_log = f.expect_success(120.0);
    for kind in ["not finite", "unknown sender", "not initial state", "out of bounds", "discontinuous"] {
        let count = rejected_count(&channel_log, kind);
        assert!(count > 0, "no {kind} packet was counted:\n{channel_log}");
    }
    let auv2 = std::fs::read_to_string(dir.path.join("auv2.log")).unwrap();
    assert!(auv2.contains("refused a delivery list"), "the forged lists were refused:\n{auv2}");
    assert!(auv2.contains("refused delivery lists: "), "and counted:\n{auv2}");
    assert!(channel_log.contains("rejected a packet with NaN"), "logged once:\n{channel_log}");
    assert_eq!(channel_log.matches("rejected a packet with NaN").count(), 1, "logged once per kind");
    assert_equal_to_in_process(&scenario, &dir.path.join("run"));
}

#[test]
fn a_vehicle_that_never_comes_is_named() {
    let _one = serial();
    let dir = TempDir::new("absent");
    let scenario = short_paper(&dir.path, "s.toml", 30.0, 2022);
    // The channel's start-up timeout also covers the followers' wait for certification
    // (up to 12 s seen in a debug build on a loaded machine): long enough that only
    // auv3 is missing when it expires.
    let mut f =
        Formation::start_some(&dir.path, &scenario, domain(6), &Order::Normal, &["--startup-timeout", "14"], &["auv3"]);
    let codes = f.wait_all(60.0);
    let channel_log = f.log("acoustic-channel");
    assert_eq!(codes["acoustic-channel"], Some(4), "{channel_log}");
    assert!(
        channel_log.contains(": vehicle 3 (/auv3/auv_node) sent no packet for step 0 within 14.0 s"),
        "{channel_log}"
    );
    for v in ["auv0", "auv1", "auv2", "auv4"] {
        assert_eq!(codes[v], Some(3), "{v}:\n{}", f.log(v));
    }
}

#[test]
fn followers_do_not_move_with_uncertified_gains() {
    let _one = serial();
    let dir = TempDir::new("uncertified");
    let scenario = short_paper(&dir.path, "s.toml", 30.0, 2022);
    // γ = 2: the neutral term γ·ρ(L₁) ≥ 1 cannot be certified (refused before solving).
    let text = std::fs::read_to_string(&scenario).unwrap().replace("gamma = 0.0848", "gamma = 2.0");
    std::fs::write(&scenario, text).unwrap();
    let mut f =
        Formation::start_some(&dir.path, &scenario, domain(7), &Order::Normal, &["--startup-timeout", "8"], &[]);
    if !has_lmi_tool() {
        eprintln!("lmi-tool-node not built: skipped");
        return;
    }
    let codes = f.wait_all(60.0);
    for v in ["auv1", "auv2", "auv3", "auv4"] {
        let log = f.log(v);
        assert_eq!(codes[v], Some(5), "{v} exits NOT_CERTIFIED:\n{log}");
        assert!(log.contains("NOT certified") && log.contains("--allow-uncertified"), "{v}:\n{log}");
    }
    assert_eq!(codes["acoustic-channel"], Some(4), "the channel names the followers that never sent packet 0");
    assert_eq!(codes["auv0"], Some(3), "the leader is told");
}
