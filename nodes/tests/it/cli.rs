//! The nodes' time flags (issue 10): `--timeout 1e300`, `--startup-timeout 1e300` and
//! friends panicked in `Duration::from_secs_f64`; now each is one `error:` line and exit 2,
//! before any DDS participant is made. So is a bad `--ids` list (composition, issue 13).

use std::path::Path;
use std::process::Command;

fn paper() -> String {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/paper.toml").display().to_string()
}

fn refused(bin: &str, args: &[&str], names: &str) {
    let out = Command::new(bin).args(args).env("ROS_DOMAIN_ID", "231").output().unwrap();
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
