//! The nodes' time flags (issue 10): `--timeout 1e300`, `--startup-timeout 1e300` and
//! friends panicked in `Duration::from_secs_f64`; now each is one `error:` line and exit 2,
//! before any DDS participant is made. So is a bad `--ids` list (composition, issue 13).
//! Issue 23: every usage error of every node exits 2 naming the flag or the variable —
//! a domain out of range (`--domain 300`, `ROS_DOMAIN_ID=abc`), a negative number (clap
//! took `-5` for a flag and did not name the one it belongs to), a keystore that is not
//! one; they exited 1 (middleware failure) before.

use std::path::Path;
use std::process::Command;

fn paper() -> String {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/paper.toml").display().to_string()
}

fn refused(bin: &str, args: &[&str], names: &str) {
    refused_with(bin, args, "231", names)
}

/// As [`refused`], with `ROS_DOMAIN_ID` set to `domain`.
fn refused_with(bin: &str, args: &[&str], domain: &str, names: &str) {
    let out = Command::new(bin).args(args).env("ROS_DOMAIN_ID", domain).output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{args:?}: {stderr}");
    assert!(!stderr.contains("panicked"), "{args:?}: {stderr}");
    let errors: Vec<&str> = stderr.lines().filter(|l| l.contains("error")).collect();
    assert_eq!(errors.len(), 1, "{args:?}: one error line: {stderr}");
    assert!(errors[0].contains(names), "{args:?}: names {names}: {stderr}");
}

#[test]
fn vehicle_time_flags_that_are_not_times_are_refused() {
    let auv = env!("CARGO_BIN_EXE_auv-node");
    let s = paper();
    let base = ["--role", "follower", "--id", "1", "--scenario", s.as_str()];
    for (flag, value) in
        [("--timeout", "1e300"), ("--startup-timeout", "1e300"), ("--timeout", "nan"), ("--timeout", "0")]
    {
        let mut args: Vec<&str> = base.to_vec();
        args.extend([flag, value]);
        refused(auv, &args, flag);
    }
}

#[test]
fn channel_flags_that_are_not_times_or_paces_are_refused() {
    let channel = env!("CARGO_BIN_EXE_acoustic-channel");
    let s = paper();
    for (extra, names) in [
        (&["--timeout", "1e300"][..], "--timeout"),
        (&["--startup-timeout", "inf"], "--startup-timeout"),
        (&["--rate", "0"], "--rate"),
        (&["--rate", "nan"], "--rate"),
        (&["--dropout", "1"], "--dropout needs --rate"),
        (&["--rate", "10", "--dropout", "40"], "shorter than --timeout"),
        (&["--resend-ms", "0"], "--resend-ms"),
    ] {
        let mut args = vec!["--scenario", s.as_str()];
        args.extend(extra);
        refused(channel, &args, names);
    }
}

#[test]
fn bad_vehicle_lists_are_refused() {
    let auv = env!("CARGO_BIN_EXE_auv-node");
    let s = paper();
    let keystore = std::env::temp_dir().join("auv-nodes-cli-no-keystore").display().to_string();
    for (extra, names) in [
        (&["--ids", ""][..], "empty"),
        (&["--ids", "1,,3"], "empty"),
        (&["--ids", "4-1"], "reversed"),
        (&["--ids", "1-5"], "vehicle 5 is not in the scenario"),
        (&["--ids", "1-1000000000"], "not in the scenario"),
        (&["--ids", "1,2,2"], "vehicle 2 is listed twice"),
        (&["--ids", "1-4", "--id", "1", "--role", "follower"], "--id and --ids both given"),
        (&["--ids", "1-4", "--role", "follower"], "--role goes with --id"),
        (&[], "no vehicle given"),
        (&["--ids", "1-4", "--keystore", keystore.as_str()], "one enclave"),
    ] {
        let mut args = vec!["--scenario", s.as_str()];
        args.extend(extra);
        refused(auv, &args, names);
    }
}

#[test]
fn batching_with_dds_security_and_bad_floor_flags_are_refused() {
    let s = paper();
    let keystore = std::env::temp_dir().join("auv-nodes-cli-no-keystore").display().to_string();
    let k = keystore.as_str();
    refused(
        env!("CARGO_BIN_EXE_auv-node"),
        &["--scenario", s.as_str(), "--ids", "1-4", "--batch", "--keystore", k],
        "one enclave",
    );
    refused(
        env!("CARGO_BIN_EXE_auv-node"),
        &["--scenario", s.as_str(), "--id", "1", "--role", "follower", "--batch", "--keystore", k],
        "--batch with --keystore",
    );
    refused(
        env!("CARGO_BIN_EXE_acoustic-channel"),
        &["--scenario", s.as_str(), "--batch", "--keystore", k],
        "--batch with --keystore",
    );
    let floor = env!("CARGO_BIN_EXE_lockstep-floor");
    refused(floor, &["hub", "--vehicles", "0", "--steps", "10"], "--vehicles");
    refused(floor, &["hub", "--vehicles", "100000", "--steps", "10"], "--vehicles");
    refused(floor, &["hub", "--vehicles", "5", "--steps", "0"], "--steps");
    refused(floor, &["echo", "--ids", "0-5000"], "not in the scenario");
    refused(floor, &["--startup-timeout", "inf", "hub", "--vehicles", "5", "--steps", "10"], "--startup-timeout");
}

#[test]
fn lockstep_flags_that_are_not_a_qos_or_a_spin_are_refused_naming_the_flag() {
    // Issue 20: the lockstep QoS and the waiter's yield phase are flags (they were the
    // AUV_LOCKSTEP_QOS and AUV_SPIN_US variables, read silently).
    let s = paper();
    let dir = std::env::temp_dir().join(format!("auv-nodes-cli-lockstep-{}", std::process::id()));
    let out = dir.join("bag").display().to_string();
    let nodes: [(&str, Vec<&str>); 4] = [
        (env!("CARGO_BIN_EXE_auv-node"), vec!["--role", "follower", "--id", "1", "--scenario", &s]),
        (env!("CARGO_BIN_EXE_acoustic-channel"), vec!["--scenario", &s]),
        (env!("CARGO_BIN_EXE_formation-recorder"), vec!["--scenario", &s, "--out", &out]),
        (env!("CARGO_BIN_EXE_lockstep-floor"), vec!["hub", "--vehicles", "5", "--steps", "10"]),
    ];
    for (bin, args) in &nodes {
        for (flag, value) in [("--lockstep-qos", "sometimes"), ("--spin-us", "2000000"), ("--spin-us", "-1")] {
            let mut a = args.clone();
            a.extend([flag, value]);
            refused(bin, &a, flag);
        }
    }
    assert!(!dir.join("bag").exists(), "nothing recorded");
}

/// Every node binary with the arguments it needs to get as far as its domain check.
fn every_node(dir: &std::path::Path) -> Vec<(&'static str, Vec<String>)> {
    let s = paper();
    let out = dir.join("bag").display().to_string();
    let mut nodes = vec![
        (env!("CARGO_BIN_EXE_auv-node"), vec!["--role", "follower", "--id", "1", "--scenario", &s]),
        (env!("CARGO_BIN_EXE_acoustic-channel"), vec!["--scenario", &s]),
        (env!("CARGO_BIN_EXE_formation-recorder"), vec!["--scenario", &s, "--out", &out]),
        (env!("CARGO_BIN_EXE_formation-live"), vec!["--scenario", &s, "--port", "0"]),
        (env!("CARGO_BIN_EXE_lockstep-floor"), vec!["hub", "--vehicles", "5", "--steps", "10"]),
    ];
    if let Some(lmi) = option_env!("CARGO_BIN_EXE_lmi-tool-node") {
        nodes.push((lmi, vec!["--scenario", &s]));
    }
    nodes.into_iter().map(|(b, a)| (b, a.into_iter().map(String::from).collect())).collect()
}

#[test]
fn a_domain_out_of_range_is_a_usage_error_naming_the_flag_or_the_variable() {
    let dir = std::env::temp_dir().join(format!("auv-nodes-cli-domain-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for (bin, args) in every_node(&dir) {
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        let mut with_flag = args.clone();
        with_flag.extend(["--domain", "300"]);
        refused(bin, &with_flag, "--domain 300");
        with_flag.pop();
        with_flag.push("-1");
        refused(bin, &with_flag, "--domain");
        refused_with(bin, &args, "abc", "ROS_DOMAIN_ID=\"abc\"");
        refused_with(bin, &args, "233", "ROS_DOMAIN_ID=233");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn negative_numbers_are_refused_naming_their_flag() {
    let s = paper();
    let auv = env!("CARGO_BIN_EXE_auv-node");
    let base = ["--role", "follower", "--id", "1", "--scenario", s.as_str()];
    for flag in ["--timeout", "--startup-timeout", "--telemetry-every"] {
        let mut args = base.to_vec();
        args.extend([flag, "-5"]);
        refused(auv, &args, flag);
    }
    refused(auv, &["--role", "follower", "--id", "-1", "--scenario", s.as_str()], "--id");
    let channel = env!("CARGO_BIN_EXE_acoustic-channel");
    for flag in ["--timeout", "--startup-timeout", "--rate", "--resend-ms", "--stats-every", "--dropout"] {
        let mut args = vec!["--scenario", s.as_str()];
        if flag == "--dropout" {
            args.extend(["--rate", "1"]); // --dropout needs a paced run
        }
        args.extend([flag, "-5"]);
        refused(channel, &args, flag);
    }
    let dir = std::env::temp_dir().join(format!("auv-nodes-cli-negative-{}", std::process::id()));
    let out = dir.join("bag").display().to_string();
    let recorder = env!("CARGO_BIN_EXE_formation-recorder");
    for flag in ["--idle-timeout", "--end-grace", "--end-timeout"] {
        refused(recorder, &["--scenario", s.as_str(), "--out", out.as_str(), flag, "-5"], flag);
    }
    let live = env!("CARGO_BIN_EXE_formation-live");
    for flag in ["--port", "--display-rate", "--trail-spacing", "--trail-points"] {
        refused(live, &["--scenario", s.as_str(), flag, "-5"], flag);
    }
    if let Some(lmi) = option_env!("CARGO_BIN_EXE_lmi-tool-node") {
        refused(lmi, &["--scenario", s.as_str(), "--exit-after", "-5"], "--exit-after");
    }
    let floor = env!("CARGO_BIN_EXE_lockstep-floor");
    refused(floor, &["hub", "--vehicles", "-5", "--steps", "10"], "--vehicles");
    refused(floor, &["--startup-timeout", "-5", "hub", "--vehicles", "5", "--steps", "10"], "--startup-timeout");
    assert!(!dir.join("bag").exists(), "no bag made for a refused flag");
}

#[test]
fn a_keystore_that_is_not_one_is_a_usage_error() {
    let s = paper();
    let keystore = std::env::temp_dir().join("auv-nodes-cli-no-keystore").display().to_string();
    let k = keystore.as_str();
    refused(
        env!("CARGO_BIN_EXE_auv-node"),
        &["--role", "follower", "--id", "1", "--scenario", &s, "--keystore", k],
        "--keystore",
    );
    refused(env!("CARGO_BIN_EXE_acoustic-channel"), &["--scenario", &s, "--keystore", k], "--keystore");
}

#[test]
fn a_launcher_that_is_gone_is_refused() {
    // A pid that is surely not running: the highest the kernel would give, plus one.
    let max: u32 = std::fs::read_to_string("/proc/sys/kernel/pid_max").unwrap().trim().parse().unwrap();
    let gone = (max + 1).to_string();
    refused(
        env!("CARGO_BIN_EXE_acoustic-channel"),
        &["--scenario", &paper(), "--launcher-pid", &gone],
        "--launcher-pid",
    );
}
