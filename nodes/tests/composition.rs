//! Composition (issue 13): many vehicles in one `auv-node --ids …` process, one DDS
//! participant, one ROS node per vehicle. The runs must equal the in-process run bit for
//! bit, as the one-process-per-vehicle runs do (tests/distributed.rs). Each test on its
//! own private ROS_DOMAIN_ID, every process killed when the test ends, every wait bounded.

mod support;

use support::*;

#[test]
fn paper_followers_in_one_process_equal_the_in_process_run() {
    let _one = serial();
    let dir = TempDir::new("compose-paper");
    let scenario = short_paper(&dir.path, "s.toml", 60.0, 2022);
    // The leader alone, the four followers in one process (each checks the lmi-tool's
    // certified gains itself, when the lmi-tool node is built).
    let groups = vec![vec![0], vec![1, 2, 3, 4]];
    let f = Formation::start_grouped(&dir.path, &scenario, domain(0), &Order::Normal, &[], &[], &[], &groups);
    f.expect_success(150.0);
    assert_equal_to_in_process(&scenario, &dir.path.join("run"));
    let log = std::fs::read_to_string(dir.path.join("auv1-4.log")).unwrap();
    for v in 1..=4 {
        assert!(log.contains(&format!("/auv{v}/auv_node: done:")), "auv{v} ran in the composed process:\n{log}");
    }
}

#[test]
fn tree_16_in_two_processes_of_eight_equals_the_in_process_run() {
    let _one = serial();
    let dir = TempDir::new("compose-tree16");
    let scenario = short_scenario(&dir.path, "tree-16", 30.0, 2022);
    // The odd and the even followers, each eight in one process, as lists (1,3,5,…):
    // every vehicle hears neighbours hosted in the other process and in its own.
    let odd: Vec<usize> = (1..=16).step_by(2).collect();
    let even: Vec<usize> = (2..=16).step_by(2).collect();
    let groups = vec![vec![0], odd, even];
    // Uncertified: the cascade certificate and sixteen proof checks in a debug build
    // would dominate the test; the certified path is the paper test's.
    let f = Formation::start_grouped(
        &dir.path,
        &scenario,
        domain(1),
        &Order::Normal,
        &[],
        &["lmi-tool"],
        &["--allow-uncertified"],
        &groups,
    );
    f.expect_success(240.0);
    assert!(assert_equal_to_in_process(&scenario, &dir.path.join("run")), "bit for bit");
}

#[test]
fn the_leader_and_every_follower_in_one_process_equal_the_in_process_run() {
    let _one = serial();
    let dir = TempDir::new("compose-all");
    let scenario = short_paper(&dir.path, "s.toml", 30.0, 7);
    // --ids 0,1,2,3,4: the leader (no gains wait) hosted beside the followers.
    let groups = vec![vec![0, 1, 2, 3, 4]];
    let f = Formation::start_grouped(&dir.path, &scenario, domain(2), &Order::Normal, &[], &[], &[], &groups);
    f.expect_success(150.0);
    assert!(assert_equal_to_in_process(&scenario, &dir.path.join("run")), "bit for bit");
    let log = std::fs::read_to_string(dir.path.join("auv0-4.log")).unwrap();
    assert!(log.contains("/auv0/auv_node: done:"), "{log}");
}
