//! Composition (issue 13): many vehicles in one `auv-node --ids …` process, one DDS
//! participant, one ROS node per vehicle. The runs must equal the in-process run bit for
//! bit, as the one-process-per-vehicle runs do (nodes/tests/it/distributed.rs). Each test on its
//! own private ROS_DOMAIN_ID, every process killed when the test ends, every wait bounded.

use crate::support::*;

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

/// Batched lockstep (`--batch`): one go message per step for the whole formation, one
/// packet message per vehicle process. The same lists and packets as the per-vehicle
/// topics, so the run still equals the in-process run bit for bit — with a stranger
/// publishing forged batches all along (NaN, a vehicle outside the formation, a batch
/// far longer than the formation, goes for vehicles that do not exist), which the
/// channel and the vehicles refuse or ignore.
#[test]
fn batched_lockstep_equals_the_in_process_run_under_forged_batches() {
    use formation_nodes::{msg, names, ros};
    let _one = serial();
    let dir = TempDir::new("compose-batch");
    let scenario = short_scenario(&dir.path, "tree-16", 60.0, 2022);
    let odd: Vec<usize> = (1..=16).step_by(2).collect();
    let even: Vec<usize> = (2..=16).step_by(2).collect();
    let groups = vec![vec![0], odd, even];
    let d = domain(3);
    // Paced (6 s of wall time), never dropping a vehicle: the forgeries overlap the run.
    let f = Formation::start_grouped(
        &dir.path,
        &scenario,
        d,
        &Order::Normal,
        &["--rate", "10", "--no-rejoin"],
        &["lmi-tool"],
        &["--allow-uncertified", "--batch"],
        &groups,
    );
    let forger = std::thread::spawn(move || {
        let mut node = ros::RosNode::new(d, "/test", "batch_forger", &[]).unwrap();
        let tx = node
            .publisher::<msg::PacketBatch>(names::TX_BATCH, ros::lockstep_qos(ros::LockstepQos::BestEffort))
            .unwrap();
        let rx = node
            .publisher::<msg::DeliveryBatch>(names::RX_BATCH, ros::lockstep_qos(ros::LockstepQos::BestEffort))
            .unwrap();
        let header = || msg::Header { stamp: msg::Time::default(), frame_id: "world_ned".into() };
        let packet = |sender: u32, step: u64, x: f64| msg::AcousticPacket {
            header: header(),
            sender,
            step,
            eta: [x, 0.0, 0.0, 0.0, 0.0],
            eta_dot: [0.0; 5],
            eta_ddot: [0.0; 5],
        };
        let go = |receiver: u32| msg::DeliveryList {
            header: header(),
            status: msg::DeliveryList::STATUS_GO,
            receiver,
            step: 7,
            topology: 0,
            delay: 0.0,
            deliveries: Vec::new(),
            reason: String::new(),
            absent: Vec::new(),
            resume: Vec::new(),
        };
        let end = std::time::Instant::now() + std::time::Duration::from_secs(5);
        let mut sent = 0;
        while std::time::Instant::now() < end {
            // Far ahead of any step of the run: refused whenever it comes.
            let long = (0..500).map(|_| packet(1, u64::MAX / 2, 1.0)).collect();
            for packets in [vec![packet(3, 5, f64::NAN), packet(99, 5, 1.0)], long] {
                sent += tx.publish(msg::PacketBatch { packets }).is_ok() as usize;
            }
            // Goes for vehicles 1000 and u32::MAX: ids no process hosts.
            sent += rx.publish(msg::DeliveryBatch { step: 7, lists: vec![go(1000), go(u32::MAX)] }).is_ok() as usize;
            std::thread::sleep(std::time::Duration::from_millis(20));
        }
        sent
    });
    let channel = f.expect_success(240.0);
    assert!(forger.join().unwrap() > 0);
    assert!(assert_equal_to_in_process(&scenario, &dir.path.join("run")), "bit for bit");
    assert!(channel.contains("batched lockstep (--batch)"), "{channel}");
    let rejected = rejected_count(&channel, "not finite") + rejected_count(&channel, "unknown sender");
    assert!(rejected > 0, "the forged packets were refused and counted:\n{channel}");
}
