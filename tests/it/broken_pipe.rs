//! Output piped into a reader that closes early (`formation-sim run | head -1`) ends
//! the program quietly, by the Unix convention (death by SIGPIPE), not with a panic.
#![cfg(unix)]

use crate::common::*;
use std::os::unix::process::ExitStatusExt;
use std::process::{Command, Stdio};

/// Runs `cmd` with stdout into a pipe whose reader is closed before the program writes.
fn assert_quiet_on_closed_stdout(mut cmd: Command) {
    let mut child = cmd.stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().unwrap();
    drop(child.stdout.take());
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!stderr.contains("panicked"), "{stderr}");
    let quiet = out.status.signal() == Some(libc::SIGPIPE) || matches!(out.status.code(), Some(0) | Some(141));
    assert!(quiet, "{:?}: {stderr}", out.status);
}

/// The paper scenario shortened to 20 s in a fresh folder; returns its path.
fn short_scenario(name: &str) -> std::path::PathBuf {
    let dir = temp_dir(name);
    let text = paper_text()
        .replace("duration = 1000.0", "duration = 20.0")
        .replace("switching_ends = 800.0", "switching_ends = 10.0");
    load_text(&dir, &text).unwrap();
    dir
}

#[test]
fn formation_sim_run_into_a_closed_pipe_ends_quietly() {
    let dir = short_scenario("pipe-sim");
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_formation-sim"));
    cmd.args(["run", dir.join("scenario.toml").to_str().unwrap(), "--out", dir.join("run").to_str().unwrap()]);
    assert_quiet_on_closed_stdout(cmd);
}

#[test]
fn formation_figures_into_a_closed_pipe_ends_quietly() {
    let dir = short_scenario("pipe-figures");
    let run = dir.join("run");
    let sim = Command::new(env!("CARGO_BIN_EXE_formation-sim"))
        .args(["run", dir.join("scenario.toml").to_str().unwrap(), "--out", run.to_str().unwrap()])
        .args(["--controller", "pd"])
        .output()
        .unwrap();
    assert!(sim.status.success(), "{}", String::from_utf8_lossy(&sim.stderr));
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_formation-figures"));
    cmd.arg(&run);
    assert_quiet_on_closed_stdout(cmd);
}
