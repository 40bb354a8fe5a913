//! DDS Security on the real node processes (docs/security.md), with a keystore from
//! scripts/make-keystore.sh:
//!
//! - a secured formation, attacked during the whole run by a participant without
//!   security (forged delivery lists on /auv1/acoustic/rx, forged packets on
//!   /auv1/acoustic/tx, forged latched certified gains), still equals the in-process run
//!   bit for bit, the channel counts no rejected packet and follower 1 refuses no list:
//!   nothing of the forger arrived, where validation alone would have counted it. The same
//!   participant without security still reads /auv1/odometry and /clock;
//! - a missing or broken keystore is one `error:` line naming it and the fix, exit 1.
//!
//! `AUV_TEST_DOMAIN_BASE` overrides the DDS domains (default: crate::support::domain).

use crate::support::*;
use formation_nodes::{msg, names, ros};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

fn test_domain(k: u16) -> u16 {
    match std::env::var("AUV_TEST_DOMAIN_BASE").ok().and_then(|s| s.parse::<u16>().ok()) {
        Some(base) => base + k,
        None => domain(k),
    }
}

/// `scripts/make-keystore.sh DIR/keystore --followers F`.
fn make_keystore(dir: &Path, followers: usize) -> PathBuf {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scripts/make-keystore.sh");
    let keystore = dir.join("keystore");
    let out = Command::new("bash")
        .arg(&script)
        .arg(&keystore)
        .args(["--followers", &followers.to_string()])
        .output()
        .expect("bash runs");
    assert!(out.status.success(), "make-keystore.sh failed:\n{}", String::from_utf8_lossy(&out.stderr));
    keystore
}

/// What the forger did and saw.
#[derive(Debug, Default)]
struct Forged {
    delivery_lists: usize,
    packets: usize,
    gains: usize,
    odometry_received: usize,
    clock_received: usize,
}

fn header() -> msg::Header {
    msg::Header { stamp: msg::Time::default(), frame_id: "world_ned".into() }
}

fn packet(sender: u32, step: u64, eta: [f64; 5]) -> msg::AcousticPacket {
    msg::AcousticPacket { header: header(), sender, step, eta, eta_dot: [0.0; 5], eta_ddot: [0.0; 5] }
}

/// A participant without DDS Security that forges, until `stop`, what issue 10 found
/// harmful: a delivery list for follower 1 with sender 7 and NaN, follower 1's packet of
/// the next step with η + 5 m (and NaN, an unknown sender, a past step, which the channel's
/// validation would count), and latched gains α = 1e6 "certified". It reads
/// /auv1/odometry and /clock (open to it), which also tell it the step and η.
fn forge(domain: u16, period: f64, ready: Arc<AtomicBool>, stop: Arc<AtomicBool>) -> Forged {
    let mut node = ros::RosNode::new(domain, "/", "forger", &[]).unwrap();
    let rx =
        node.publisher::<msg::DeliveryList>(&names::rx(1), ros::lockstep_qos(ros::LockstepQos::BestEffort)).unwrap();
    let tx =
        node.publisher::<msg::AcousticPacket>(&names::tx(1), ros::lockstep_qos(ros::LockstepQos::BestEffort)).unwrap();
    let gains = node.publisher::<msg::CertifiedGains>(names::CERTIFIED_GAINS, ros::latched_qos()).unwrap();
    let clock = node.subscription::<msg::Clock>(names::CLOCK, ros::clock_qos()).unwrap();
    let odometry = node.subscription::<msg::Odometry>(&names::odometry(1), ros::telemetry_qos()).unwrap();
    let forged_gains = msg::CertifiedGains {
        header: header(),
        law: "pd".into(),
        alpha: 1e6,
        beta: 1.0,
        gamma: 1.0,
        h_d: 0.5,
        r: 0.0,
        rate_bounded: false,
        margin: 1.0,
        topology_set: "switching".into(),
        modes: 4,
        variant: "Markov".into(),
        certified: true,
        reason: String::new(),
        reason_kind: String::new(),
        // No proof: even without DDS Security a follower refuses it (gains.rs); secured,
        // it must not arrive at all.
        proof_version: 0,
        lmi_form: String::new(),
        acceleration_constant_delay: false,
        witness_layout: String::new(),
        cascade_scaling: 0.0,
        witness: Vec::new(),
    };
    let mut done = Forged::default();
    let (mut step, mut x) = (0u64, 0.0);
    let mut last_gains = Instant::now() - Duration::from_secs(1);
    ready.store(true, Ordering::SeqCst);
    while !stop.load(Ordering::SeqCst) {
        while let Ok(Some((c, _))) = clock.take() {
            step = ((c.clock.sec as f64 + c.clock.nanosec as f64 * 1e-9) / period).round() as u64;
            done.clock_received += 1;
        }
        while let Ok(Some((o, _))) = odometry.take() {
            x = o.pose.pose.position.x;
            done.odometry_received += 1;
        }
        if last_gains.elapsed() > Duration::from_millis(200) {
            done.gains += gains.publish(forged_gains.clone()).is_ok() as usize;
            last_gains = Instant::now();
        }
        let next = step + 1;
        let mut list = msg::DeliveryList {
            header: header(),
            status: msg::DeliveryList::STATUS_GO,
            receiver: 1,
            step: next,
            topology: 0,
            delay: 0.0,
            deliveries: vec![msg::Delivery {
                weight: 1.0,
                packet: packet(7, step, [f64::NAN; 5]),
                acceleration: [f64::NAN; 5],
            }],
            reason: String::new(),
            absent: Vec::new(),
            resume: Vec::new(),
        };
        done.delivery_lists += rx.publish(list.clone()).is_ok() as usize;
        list.deliveries[0].packet = packet(0, step, [f64::NAN, 0.0, 0.0, 0.0, 0.0]);
        done.delivery_lists += rx.publish(list).is_ok() as usize;
        for p in [
            packet(1, next, [x + 5.0, 0.0, 0.0, 0.0, 0.0]),
            packet(1, next, [f64::NAN; 5]),
            packet(42, next, [x, 0.0, 0.0, 0.0, 0.0]),
            packet(1, 0, [x, 0.0, 0.0, 0.0, 0.0]),
        ] {
            done.packets += tx.publish(p).is_ok() as usize;
        }
        std::thread::sleep(Duration::from_millis(3));
    }
    done
}

#[test]
fn secured_formation_ignores_a_forger_without_security_and_stays_readable() {
    let _one = serial();
    let dir = TempDir::new("secured");
    let scenario = short_paper(&dir.path, "s.toml", 20.0, 2022);
    let s = formation::files::load_scenario(&scenario).unwrap();
    let keystore = make_keystore(&dir.path, s.vehicles() - 1);
    let d = test_domain(0);

    let (ready, stop) = (Arc::new(AtomicBool::new(false)), Arc::new(AtomicBool::new(false)));
    let period = s.run.control_period;
    let forger = {
        let (ready, stop) = (ready.clone(), stop.clone());
        std::thread::spawn(move || forge(d, period, ready, stop))
    };
    // The forged latched gains are out before the lmi-tool starts (issue 10's case).
    let deadline = Instant::now() + Duration::from_secs(30);
    while !ready.load(Ordering::SeqCst) {
        assert!(Instant::now() < deadline && !forger.is_finished(), "the forger did not start");
        std::thread::sleep(Duration::from_millis(20));
    }
    std::thread::sleep(Duration::from_millis(500));

    let ks = keystore.display().to_string();
    // Handshakes take seconds per pair under load: generous start-up timeouts.
    let f = Formation::start_with(
        &dir.path,
        &scenario,
        d,
        &Order::Normal,
        &["--startup-timeout", "240"],
        &[],
        &["--keystore", &ks],
    );
    let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| f.expect_success(400.0)));
    stop.store(true, Ordering::SeqCst);
    let forged = forger.join().expect("the forger ran");
    let channel_log = result.unwrap_or_else(|e| std::panic::resume_unwind(e));
    eprintln!("forger: {forged:?}");

    assert!(
        forged.delivery_lists > 0 && forged.packets > 0 && forged.gains > 0,
        "the forger published nothing: {forged:?}"
    );
    // The forger ran while the lockstep did (/clock comes only from a running channel),
    // and a participant without security reads the secured telemetry.
    assert!(forged.clock_received > 0, "the forger never saw /clock: {forged:?}");
    assert!(forged.odometry_received > 0, "no /auv1/odometry reached a reader without security: {forged:?}");
    // Nothing of the forger reached the channel: validation would have counted these.
    for kind in
        ["not finite", "unknown sender", "backwards", "ahead", "out of bounds", "discontinuous", "not initial state"]
    {
        assert_eq!(rejected_count(&channel_log, kind), 0, "{kind} packets arrived:\n{channel_log}");
    }
    // Nor did any forged delivery list reach follower 1 (its validation would refuse them).
    let auv1 = std::fs::read_to_string(dir.path.join("auv1.log")).unwrap();
    assert!(!auv1.contains("refused delivery lists"), "forged lists reached auv1:\n{auv1}");
    assert!(
        assert_equal_to_in_process(&scenario, &dir.path.join("run")),
        "the secured run under attack is not bit for bit the in-process run"
    );
}

/// Runs the acoustic-channel with `--keystore keystore`; returns (exit code, log).
fn channel_with_keystore(dir: &Path, keystore: &Path, domain: u16) -> (Option<i32>, String) {
    let scenario = short_paper(dir, "s.toml", 20.0, 2022);
    let out = Command::new(env!("CARGO_BIN_EXE_acoustic-channel"))
        .args(["--scenario".as_ref(), scenario.as_os_str(), "--keystore".as_ref(), keystore.as_os_str()])
        .args(["--startup-timeout", "5"])
        .env("ROS_DOMAIN_ID", domain.to_string())
        .env("ROS_DISTRO", "kilted")
        .output()
        .unwrap();
    let log = format!("{}{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    (out.status.code(), log)
}

#[test]
fn missing_or_broken_keystore_is_one_error_line_and_exit_2() {
    let _one = serial();
    let dir = TempDir::new("keystore-errors");
    let missing = dir.path.join("no-such-keystore");
    let keystore = make_keystore(&dir.path, 1);
    std::fs::write(keystore.join("enclaves/acoustic_channel/permissions.p7s"), "not a signature\n").unwrap();
    let no_enclave = dir.path.join("no-enclave");
    std::fs::create_dir_all(no_enclave.join("enclaves")).unwrap();
    for (ks, needle) in
        [(&missing, "not a keystore"), (&no_enclave, "lacks"), (&keystore, "DDS Security refused enclave")]
    {
        let (code, log) = channel_with_keystore(&dir.path, ks, test_domain(1));
        assert_eq!(code, Some(2), "a usage error (exit 2) for {}:\n{log}", ks.display());
        let errors: Vec<&str> = log.lines().filter(|l| l.contains("error:")).collect();
        assert_eq!(errors.len(), 1, "one error line for {}:\n{log}", ks.display());
        let e = errors[0];
        assert!(
            e.contains(&ks.display().to_string()) && e.contains("scripts/make-keystore.sh") && e.contains(needle),
            "the error names the keystore, the problem and the fix:\n{e}"
        );
    }
}
