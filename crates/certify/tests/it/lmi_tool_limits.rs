//! The lmi-tool CLI against scenario limits and a closed stdout: a delay too long for
//! the packet history is a one-line input error (it used to overflow into h_d = 0 and
//! certify), and output into a reader that closed (`| head -1`) ends quietly.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// scenarios/paper.toml with `from` replaced by `to`, next to a copy of its vehicle.
fn scenario_with(name: &str, from: &str, to: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("lmi-tool-limits-{}-{name}", std::process::id()));
    std::fs::create_dir_all(dir.join("vehicles")).unwrap();
    std::fs::copy(repo().join("scenarios/vehicles/paper-auv.toml"), dir.join("vehicles/paper-auv.toml")).unwrap();
    let text = std::fs::read_to_string(repo().join("scenarios/paper.toml")).unwrap();
    assert!(text.contains(from), "test setup: `{from}` not in paper.toml");
    let path = dir.join("scenario.toml");
    std::fs::write(&path, text.replacen(from, to, 1)).unwrap();
    path
}

#[test]
fn overlong_delay_is_bad_input_not_a_zero_delay_bound() {
    for amplitude in ["1e9", "1e18"] {
        let path = scenario_with(amplitude, "amplitude = 0.8", &format!("amplitude = {amplitude}"));
        let out = Command::new(env!("CARGO_BIN_EXE_lmi-tool"))
            .args(["certify", "--scenario", path.to_str().unwrap()])
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "amplitude {amplitude}: {stderr}");
        assert_eq!(stderr.lines().count(), 1, "{stderr}");
        assert!(stderr.starts_with("error: ") && stderr.contains("`channel.delay.amplitude`"), "{stderr}");
        assert!(out.stdout.is_empty(), "no certificate printed: {}", String::from_utf8_lossy(&out.stdout));
    }
}

#[cfg(unix)]
#[test]
fn certify_into_a_closed_pipe_ends_quietly() {
    use std::os::unix::process::ExitStatusExt;
    let mut child = Command::new(env!("CARGO_BIN_EXE_lmi-tool"))
        .args(["certify", "--scenario", repo().join("scenarios/paper.toml").to_str().unwrap()])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // The reader closes before the tool has solved and printed anything.
    drop(child.stdout.take());
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!stderr.contains("panicked"), "{stderr}");
    const SIGPIPE: i32 = 13;
    let quiet = out.status.signal() == Some(SIGPIPE) || matches!(out.status.code(), Some(0) | Some(141));
    assert!(quiet, "{:?}: {stderr}", out.status);
}
