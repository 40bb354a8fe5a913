//! Proof-carrying gains against the real processes (docs/certification.md §13): a
//! stranger on the domain publishes forged latched `CertifiedGains` before and while the
//! lmi-tool node runs — "certified" α = 1e6 without a proof, the genuine proof with α
//! changed to 1e6, NaN gains, and a forged refusal — and the run still ends with the true
//! gains, equal to the in-process run. Also: `lmi-tool-node --exit-after` is validated.

use crate::support::*;
use formation::control::ControlLaw;
use formation_nodes::msg::{self, CertifiedGains};
use formation_nodes::{names, ros};
use std::process::Command;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

const LMI: Option<&str> = option_env!("CARGO_BIN_EXE_lmi-tool-node");

/// This test's DDS domain (the range 190–199 is this slice's).
const DOMAIN: u16 = 193;

/// The message the lmi-tool node would publish for `scenario`, with its proof.
fn genuine(scenario: &std::path::Path) -> CertifiedGains {
    let s = formation::files::load_scenario(scenario).unwrap();
    let (m, proof) =
        formation_nodes::gains::certificate_message(&s, ControlLaw::Pd, certify::Variant::Markov, msg::Time::default());
    assert!(m.certified && proof.is_some(), "{}", m.reason);
    m
}

#[test]
fn forged_certified_gains_change_nothing() {
    let _one = serial();
    if LMI.is_none() {
        eprintln!("lmi-tool-node not built: skipped");
        return;
    }
    let dir = TempDir::new("forged-gains");
    let scenario = short_paper(&dir.path, "s.toml", 30.0, 2022);
    let real = genuine(&scenario);
    let forgeries = vec![
        CertifiedGains {
            alpha: 1e6,
            proof_version: 0,
            witness: Vec::new(),
            witness_layout: String::new(),
            ..real.clone()
        },
        CertifiedGains { alpha: 1e6, ..real.clone() },
        CertifiedGains { alpha: f64::NAN, beta: f64::NAN, gamma: f64::NAN, ..real.clone() },
        CertifiedGains { certified: false, reason: "forged refusal".into(), proof_version: 0, ..real.clone() },
        CertifiedGains { witness: vec![1e300; real.witness.len()], ..real.clone() },
        // The PD law's genuine certificate relabelled for the baseline: the PD followers
        // skip it (another law's), and no baseline follower would verify it.
        CertifiedGains { law: "baseline".into(), ..real.clone() },
    ];
    // One latched writer per forgery (a late joiner gets every writer's last sample),
    // started before the formation, and republishing while it runs.
    let mut node = ros::RosNode::new(DOMAIN, "/test", "forger", &[]).unwrap();
    let writers: Vec<_> = forgeries
        .iter()
        .map(|_| node.publisher::<CertifiedGains>(names::CERTIFIED_GAINS, ros::latched_qos()).unwrap())
        .collect();
    for (w, m) in writers.iter().zip(&forgeries) {
        assert!(ros::publish(w, m.clone()));
    }
    std::thread::sleep(Duration::from_millis(1000));
    let stop = Arc::new(AtomicBool::new(false));
    let republisher = {
        let stop = stop.clone();
        std::thread::spawn(move || {
            let mut sent = 0u64;
            while !stop.load(Ordering::Relaxed) {
                for (w, m) in writers.iter().zip(&forgeries) {
                    sent += ros::publish(w, m.clone()) as u64;
                }
                std::thread::sleep(Duration::from_millis(150));
            }
            sent
        })
    };
    let f = Formation::start(&dir.path, &scenario, DOMAIN, &Order::Normal, &[]);
    // Read the logs before `expect_success` consumes the formation: they are files.
    let logs: Vec<std::path::PathBuf> = (1..=4).map(|i| dir.path.join(format!("auv{i}.log"))).collect();
    f.expect_success(150.0);
    stop.store(true, Ordering::Relaxed);
    let sent = republisher.join().unwrap();
    drop(node);
    assert!(sent > 0, "the forger published");
    // The true gains were used: the run equals the in-process one with the scenario's.
    assert_equal_to_in_process(&scenario, &dir.path.join("run"));
    let mut rejected = 0;
    for path in &logs {
        let log = std::fs::read_to_string(path).unwrap();
        assert!(log.contains("proof verified for this scenario"), "{}:\n{log}", path.display());
        let used = format!("certified gains α={} β={} γ={} ", real.alpha, real.beta, real.gamma);
        assert!(log.contains(&used), "{}: uses the true gains:\n{log}", path.display());
        rejected += log.matches("rejected a message on /formation/certified_gains").count();
        if path.ends_with("auv1.log") {
            log.lines().filter(|l| l.contains("gains")).for_each(|l| eprintln!("auv1| {l}"));
        }
    }
    assert!(rejected > 0, "the forgeries reached the followers and were rejected");
    eprintln!("{sent} forged messages published, {rejected} rejections logged by the followers");
}

#[test]
fn the_playout_proof_crosses_the_wire_whatever_the_start_order() {
    let _one = serial();
    if LMI.is_none() {
        eprintln!("lmi-tool-node not built: skipped");
        return;
    }
    let dir = TempDir::new("proof-playout");
    let scenario = short_paper(&dir.path, "s.toml", 20.0, 7);
    with_acceleration_playout(&scenario, 17);
    // Followers first: they wait, then verify the proof of the unbounded-rate,
    // constant-delay-acceleration LMIs their own scenario asks for.
    let f = Formation::start(&dir.path, &scenario, DOMAIN + 1, &Order::Reversed { pause_ms: 300 }, &[]);
    let log1 = dir.path.join("auv1.log");
    f.expect_success(150.0);
    let log = std::fs::read_to_string(log1).unwrap();
    assert!(log.contains("proof verified for this scenario") && log.contains("markov jensen"), "{log}");
    assert_equal_to_in_process(&scenario, &dir.path.join("run"));
}

#[test]
fn a_genuine_refusal_still_stops_the_followers() {
    let _one = serial();
    if LMI.is_none() {
        eprintln!("lmi-tool-node not built: skipped");
        return;
    }
    let dir = TempDir::new("proof-refusal");
    let scenario = short_paper(&dir.path, "s.toml", 20.0, 2022);
    // γ = 2: γ·ρ(L₁) ≥ 1, refused by the lmi-tool and by each follower's own check.
    let text = std::fs::read_to_string(&scenario).unwrap().replace("gamma = 0.0848", "gamma = 2.0");
    std::fs::write(&scenario, text).unwrap();
    let mut f =
        Formation::start_some(&dir.path, &scenario, DOMAIN + 2, &Order::Normal, &["--startup-timeout", "8"], &[]);
    let codes = f.wait_all(60.0);
    for v in ["auv1", "auv2", "auv3", "auv4"] {
        let log = f.log(v);
        assert_eq!(codes[v], Some(5), "{v} exits NOT_CERTIFIED:\n{log}");
        assert!(log.contains("NOT certified") && log.contains("own check agrees"), "{v}:\n{log}");
    }
}

#[test]
fn exit_after_is_validated() {
    let Some(lmi) = LMI else {
        eprintln!("lmi-tool-node not built: skipped");
        return;
    };
    let dir = TempDir::new("exit-after");
    let scenario = short_paper(&dir.path, "s.toml", 30.0, 2022);
    for bad in ["nan", "1e300", "-1", "inf"] {
        let out = Command::new(lmi)
            .args(["--scenario", &scenario.display().to_string(), &format!("--exit-after={bad}"), "--domain", "199"])
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "--exit-after {bad}: {err}");
        assert!(err.contains("error: --exit-after") && !err.contains("panicked"), "{err}");
        assert_eq!(err.trim().lines().count(), 1, "one line: {err}");
    }
}

/// A scenario file whose run.controllers is `laws` (the followers run the first).
fn with_laws(scenario: &std::path::Path, laws: &str) {
    let text = std::fs::read_to_string(scenario).unwrap();
    let line = text.lines().find(|l| l.trim_start().starts_with("controllers")).expect("run.controllers").to_string();
    std::fs::write(scenario, text.replace(&line, &format!("controllers = {laws}"))).unwrap();
}

#[test]
fn a_baseline_follower_refuses_the_pd_certificate_in_one_line() {
    // Issue 20: a baseline run used to take the PD law's certificate as its own.
    let _one = serial();
    if LMI.is_none() {
        eprintln!("lmi-tool-node not built: skipped");
        return;
    }
    let dir = TempDir::new("other-law");
    let scenario = short_paper(&dir.path, "s.toml", 30.0, 2022);
    let pd = genuine(&scenario);
    with_laws(&scenario, r#"["baseline"]"#);
    let mut node = ros::RosNode::new(DOMAIN, "/test", "pd_certifier", &[]).unwrap();
    let writer = node.publisher::<CertifiedGains>(names::CERTIFIED_GAINS, ros::latched_qos()).unwrap();
    assert!(ros::publish(&writer, pd));
    let mut f = Formation::start_with(
        &dir.path,
        &scenario,
        DOMAIN,
        &Order::Normal,
        &[],
        &["lmi-tool"],
        &["--startup-timeout", "6"],
    );
    let codes = f.wait_all(60.0);
    drop(node);
    for v in ["auv1", "auv2", "auv3", "auv4"] {
        let log = f.log(v);
        assert_eq!(codes[v], Some(4), "{v} waits out its start-up timeout (exit TIMEOUT):\n{log}");
        let refusals: Vec<&str> = log
            .lines()
            .filter(|l| l.contains("the certificate is for the pd law, this follower runs the baseline law"))
            .collect();
        assert_eq!(refusals.len(), 1, "{v}: one line naming both laws:\n{log}");
        // The cause, by its name in the count (gains::Cause::OtherLaw).
        assert!(log.contains("no certified gains of the baseline law") && log.contains("other law "), "{v}:\n{log}");
        assert!(!log.contains("certified gains α="), "{v} never took the PD law's gains:\n{log}");
    }
}
