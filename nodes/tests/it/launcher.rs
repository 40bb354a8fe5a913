//! launch-scripts/formation.sh against the binaries of this build (BIN_DIR = the folder
//! of `CARGO_BIN_EXE_auv-node`), each test on its own DDS domain (200–205), every
//! process it started stopped when a test ends:
//!
//! - bad launcher arguments are refused at once, with one `error:` line naming the flag,
//!   before anything is started;
//! - kill -9 of the channel mid-run: the launcher names /acoustic_channel and stops every
//!   node within seconds (not after the recorder's 60 s idle timeout); the bag is finished;
//! - a follower that exits at once with an error, and a recorder killed mid-run: named,
//!   the rest stopped promptly;
//! - a complete short run still exits 0 with the summary and a finished bag;
//! - SIGTERM to the launcher stops every node (exit 130), the bag finished;
//! - SIGKILL to the launcher: every node ends by itself within seconds (`--launcher-pid`).
//!
//! Tests that start nodes run one at a time (a formation is seven processes on 2 cores).

use crate::support::*;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..").canonicalize().unwrap()
}

/// The folder that holds this build's node binaries.
fn bin_dir() -> PathBuf {
    Path::new(env!("CARGO_BIN_EXE_auv-node")).parent().unwrap().to_path_buf()
}

/// One formation.sh process; stdout and stderr in files of the test folder. On drop it
/// is sent SIGTERM (its trap stops the nodes), and whatever still mentions the test
/// folder is killed.
struct Launch {
    child: Child,
    dir: PathBuf,
    started: Instant,
    status: Option<ExitStatus>,
}

impl Launch {
    fn start(dir: &Path, bin_dir: &Path, args: &[&str]) -> Self {
        let out = std::fs::File::create(dir.join("launch.out")).unwrap();
        let err = std::fs::File::create(dir.join("launch.err")).unwrap();
        let child = Command::new(root().join("launch-scripts/formation.sh"))
            .args(args)
            .env("BIN_DIR", bin_dir)
            .env_remove("ROS_DOMAIN_ID")
            .stdin(Stdio::null())
            .stdout(out)
            .stderr(err)
            .spawn()
            .unwrap();
        Launch { child, dir: dir.to_path_buf(), started: Instant::now(), status: None }
    }

    /// A formation of `scenario` on `domain`, run folder `dir/run`, certified unless the
    /// lmi-tool is not built, with `extra` launcher flags.
    fn formation(dir: &Path, bin_dir: &Path, scenario: &Path, domain: u16, extra: &[&str]) -> Self {
        let run = dir.join("run").display().to_string();
        let domain = domain.to_string();
        let mut args = vec!["--run-dir", &run, "--domain", &domain];
        if !has_lmi_tool() {
            args.push("--allow-uncertified");
        }
        args.extend_from_slice(extra);
        let scenario = scenario.display().to_string();
        args.push(&scenario);
        Self::start(dir, bin_dir, &args)
    }

    fn stdout(&self) -> String {
        std::fs::read_to_string(self.dir.join("launch.out")).unwrap_or_default()
    }

    fn stderr(&self) -> String {
        std::fs::read_to_string(self.dir.join("launch.err")).unwrap_or_default()
    }

    fn node_log(&self, name: &str) -> String {
        std::fs::read_to_string(self.dir.join("run").join(format!("{name}.log"))).unwrap_or_default()
    }

    fn everything(&self) -> String {
        let mut s = format!("----- stdout -----\n{}\n----- stderr -----\n{}", self.stdout(), self.stderr());
        for name in ["recorder", "lmi-tool", "acoustic-channel", "auv0", "auv1", "auv2", "auv3", "auv4"] {
            s += &format!("\n----- {name}.log -----\n{}", self.node_log(name));
        }
        s
    }

    /// Its exit status, waiting at most `secs`; None if it still runs then.
    fn wait(&mut self, secs: f64) -> Option<ExitStatus> {
        let deadline = Instant::now() + Duration::from_secs_f64(secs);
        while self.status.is_none() && Instant::now() < deadline {
            self.status = self.child.try_wait().unwrap();
            if self.status.is_none() {
                std::thread::sleep(Duration::from_millis(20));
            }
        }
        self.status
    }

    /// Waits until the node's log holds `needle`; panics after `secs` or if the launcher ended.
    fn wait_for_log(&mut self, name: &str, needle: &str, secs: f64) {
        let deadline = Instant::now() + Duration::from_secs_f64(secs);
        while !self.node_log(name).contains(needle) {
            if let Some(status) = self.wait(0.0) {
                panic!("formation.sh ended ({status}) before {name} logged {needle:?}\n{}", self.everything());
            }
            if Instant::now() > deadline {
                panic!("{name} did not log {needle:?} within {secs} s\n{}", self.everything());
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    /// The pid of the running node `program` (its binary's name) of this test.
    fn pid_of(&self, program: &str) -> i32 {
        let pids = pids_of(program, &self.dir);
        assert_eq!(pids.len(), 1, "one {program} running: {:?}", processes_mentioning(&self.dir));
        pids[0]
    }

    /// No process of this test is left, once formation.sh has ended.
    fn assert_nothing_left(&self) {
        let left = processes_mentioning(&self.dir);
        assert!(left.is_empty(), "processes left behind by formation.sh: {left:?}\n{}", self.everything());
    }
}

impl Drop for Launch {
    fn drop(&mut self) {
        if self.wait(0.0).is_none() {
            send_signal(self.child.id() as i32, libc::SIGTERM);
            if self.wait(10.0).is_none() {
                let _ = self.child.kill();
                let _ = self.child.wait();
            }
        }
        for (pid, _) in processes_mentioning(&self.dir) {
            send_signal(pid, libc::SIGKILL);
        }
    }
}

#[test]
fn bad_arguments_are_refused_at_once_with_one_error_line() {
    let dir = TempDir::new("launch-args");
    let scenario = short_paper(&dir.path, "s.toml", 10.0, 2022);
    let sc = scenario.display().to_string();
    let cases: &[(&[&str], &str)] = &[
        (&["--rate", "0"], "--rate"),
        (&["--rate", "-1"], "--rate"),
        (&["--rate", "nan"], "--rate"),
        (&["--controller", "lqr"], "--controller"),
        (&["--timeout", "0"], "--timeout"),
        (&["--timeout", "-5"], "--timeout"),
        (&["--startup-timeout", "1e300"], "--startup-timeout"),
        (&["--domain", "233"], "--domain"),
        (&["--no-such-flag"], "--no-such-flag"),
        // One host's part of a formation spread over several (docs/distributed.md).
        (&["--only", "channel,lmi"], "--only"),
        (&["--only", "lmi-tool"], "--only"),
        (&["--vehicles", "0-9"], "--vehicles"),
        (&["--vehicles", "3-1"], "--vehicles"),
        (&["--vehicles", "1,1"], "--vehicles"),
        (&["--only", "vehicles", "--vehicles", "1"], "--vehicles"),
        (&["--keystore", "/nonexistent"], "--keystore"),
        (&["--lockstep-qos", "sometimes"], "--lockstep-qos"),
        // Without a value, last on the line.
        (&["--domain"], "--domain"),
        (&["--rate"], "--rate"),
    ];
    for (k, (flags, named)) in cases.iter().enumerate() {
        let case = dir.path.join(format!("case{k}"));
        std::fs::create_dir_all(&case).unwrap();
        let run = case.join("run").display().to_string();
        let mut args = vec![sc.as_str(), "--run-dir", &run];
        if *named != "--domain" {
            args.extend(["--domain", "200"]);
        }
        args.extend_from_slice(flags);
        let mut launch = Launch::start(&case, &bin_dir(), &args);
        let status = launch.wait(10.0);
        let took = launch.started.elapsed().as_secs_f64();
        let stderr = launch.stderr();
        assert_eq!(status.and_then(|s| s.code()), Some(2), "{flags:?}: exit 2 at once\n{}", launch.everything());
        assert!(took < 3.0, "{flags:?}: refused after {took:.1} s");
        let lines: Vec<&str> = stderr.lines().filter(|l| !l.trim().is_empty()).collect();
        assert_eq!(lines.len(), 1, "{flags:?}: one line on stderr:\n{stderr}");
        assert!(lines[0].starts_with("error: ") && lines[0].contains(named), "{flags:?}: names {named}: {stderr}");
        assert!(!case.join("run").exists(), "{flags:?}: nothing started, no run folder made");
        launch.assert_nothing_left();
    }
    // A domain variable that is not a domain (issue 23): named, exit 2.
    let case = dir.path.join("env");
    std::fs::create_dir_all(&case).unwrap();
    let run = case.join("run").display().to_string();
    let out = Command::new(root().join("launch-scripts/formation.sh"))
        .args([sc.as_str(), "--run-dir", &run])
        .env("BIN_DIR", bin_dir())
        .env("ROS_DOMAIN_ID", "abc")
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(stderr.starts_with("error: ROS_DOMAIN_ID must be a DDS domain id") && stderr.contains("'abc'"), "{stderr}");
    assert!(!case.join("run").exists());
    // A scenario that is not there.
    let mut launch = Launch::start(&dir.path, &bin_dir(), &["--domain", "200", "/nonexistent/s.toml"]);
    assert_eq!(launch.wait(10.0).and_then(|s| s.code()), Some(2));
    assert!(launch.stderr().starts_with("error: scenario /nonexistent/s.toml"), "{}", launch.stderr());
}

#[test]
fn killed_channel_is_named_and_every_node_stops_within_seconds() {
    let _one = serial();
    let dir = TempDir::new("launch-kill-channel");
    // Paced at 5× real time: 120 s of lockstep, surely in progress when the channel dies.
    let scenario = short_paper(&dir.path, "s.toml", 600.0, 2022);
    let mut launch = Launch::formation(&dir.path, &bin_dir(), &scenario, 201, &["--rate", "5"]);
    launch.wait_for_log("acoustic-channel", "lockstep started", 90.0);
    std::thread::sleep(Duration::from_millis(500));
    send_signal(launch.pid_of("acoustic-channel"), libc::SIGKILL);
    let killed = Instant::now();
    let status = launch.wait(30.0);
    let took = killed.elapsed().as_secs_f64();
    eprintln!("formation.sh ended {took:.2} s after the channel was killed");
    let (stdout, stderr) = (launch.stdout(), launch.stderr());
    assert!(status.is_some(), "formation.sh still runs 30 s after the channel died\n{}", launch.everything());
    assert!(took < 15.0, "formation.sh exited {took:.1} s after the channel died\n{}", launch.everything());
    assert_eq!(status.unwrap().code(), Some(1), "a failed run\n{}", launch.everything());
    assert!(
        stderr.contains("FAILED: /acoustic_channel killed by signal SIGKILL (9)"),
        "names the channel and how it ended:\n{stderr}"
    );
    assert!(stderr.contains("its last log line: "), "quotes its log:\n{stderr}");
    for v in ["auv0", "auv1", "auv2", "auv3", "auv4", "recorder"] {
        assert!(
            stdout.lines().any(|l| l.trim_start().starts_with(v) && l.contains("stopped by formation.sh")),
            "{v} was stopped by the launcher:\n{stdout}"
        );
    }
    launch.assert_nothing_left();
    // The recorder was asked to finish the bag (SIGINT) rather than killed.
    assert!(launch.node_log("recorder").contains("done: stopped by a signal"), "{}", launch.node_log("recorder"));
    assert!(dir.path.join("run/bag/metadata.yaml").exists(), "the bag is finished");
}

/// A BIN_DIR with this build's binaries, where auv-node is a wrapper that gives
/// follower `id` an argument it does not know (so it exits 2 at once).
fn bin_dir_with_bad_follower(dir: &Path, id: u32) -> PathBuf {
    let bins = dir.join("bin");
    std::fs::create_dir_all(&bins).unwrap();
    for entry in std::fs::read_dir(bin_dir()).unwrap().flatten() {
        let name = entry.file_name();
        let name = name.to_str().unwrap();
        if ["acoustic-channel", "lmi-tool-node", "formation-recorder"].contains(&name) {
            std::os::unix::fs::symlink(entry.path(), bins.join(name)).unwrap();
        }
    }
    let real = bin_dir().join("auv-node");
    let wrapper = format!(
        "#!/bin/sh\ncase \" $* \" in\n  *\" --id {id} \"*) exec '{real}' \"$@\" --no-such-argument ;;\nesac\nexec '{real}' \"$@\"\n",
        real = real.display()
    );
    let path = bins.join("auv-node");
    std::fs::write(&path, wrapper).unwrap();
    use std::os::unix::fs::PermissionsExt;
    std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o755)).unwrap();
    bins
}

#[test]
fn a_follower_that_fails_at_once_is_named_and_the_rest_stopped() {
    let _one = serial();
    let dir = TempDir::new("launch-bad-follower");
    let scenario = short_paper(&dir.path, "s.toml", 30.0, 2022);
    let bins = bin_dir_with_bad_follower(&dir.path, 2);
    let mut launch = Launch::formation(&dir.path, &bins, &scenario, 202, &[]);
    // Without supervision the others would wait for auv2 for the channel's 120 s
    // start-up timeout.
    let status = launch.wait(40.0);
    let took = launch.started.elapsed().as_secs_f64();
    let (stdout, stderr) = (launch.stdout(), launch.stderr());
    assert!(status.is_some(), "formation.sh still runs 40 s after auv2 failed\n{}", launch.everything());
    assert!(took < 15.0, "formation.sh ended {took:.1} s after its start\n{}", launch.everything());
    assert_eq!(status.unwrap().code(), Some(1), "{}", launch.everything());
    assert!(launch.node_log("auv2").contains("--no-such-argument"), "auv2 got the bad argument");
    assert!(
        stderr.contains("FAILED: /auv2/auv_node exit 2 (bad arguments or scenario)"),
        "names the follower and its exit code:\n{stderr}"
    );
    assert!(stderr.contains("its last error line: error: unexpected argument '--no-such-argument'"), "{stderr}");
    for node in ["acoustic-channel", "auv0", "auv1", "auv3", "auv4", "recorder"] {
        assert!(
            stdout.lines().any(|l| l.trim_start().starts_with(node) && l.contains("stopped by formation.sh")),
            "{node} was stopped by the launcher:\n{stdout}"
        );
    }
    launch.assert_nothing_left();
}

#[test]
fn killed_recorder_is_named_and_the_rest_stopped() {
    let _one = serial();
    let dir = TempDir::new("launch-kill-recorder");
    let scenario = short_paper(&dir.path, "s.toml", 600.0, 2022);
    let mut launch = Launch::formation(&dir.path, &bin_dir(), &scenario, 203, &["--rate", "5"]);
    launch.wait_for_log("acoustic-channel", "lockstep started", 90.0);
    std::thread::sleep(Duration::from_millis(500));
    send_signal(launch.pid_of("formation-recorder"), libc::SIGKILL);
    let killed = Instant::now();
    let status = launch.wait(30.0);
    let took = killed.elapsed().as_secs_f64();
    let stderr = launch.stderr();
    assert!(status.is_some(), "formation.sh still runs 30 s after the recorder died\n{}", launch.everything());
    assert!(took < 10.0, "formation.sh exited {took:.1} s after the recorder died\n{}", launch.everything());
    assert_eq!(status.unwrap().code(), Some(1), "{}", launch.everything());
    assert!(stderr.contains("FAILED: /formation_recorder killed by signal SIGKILL (9)"), "{stderr}");
    launch.assert_nothing_left();
}

#[test]
fn a_complete_short_run_exits_0_with_the_summary_and_a_finished_bag() {
    let _one = serial();
    let dir = TempDir::new("launch-complete");
    let scenario = short_paper(&dir.path, "s.toml", 10.0, 2022);
    let mut launch = Launch::formation(&dir.path, &bin_dir(), &scenario, 204, &[]);
    let status = launch.wait(180.0);
    let (stdout, stderr) = (launch.stdout(), launch.stderr());
    assert_eq!(status.and_then(|s| s.code()), Some(0), "{}", launch.everything());
    assert!(stdout.contains("formation: finished in "), "{stdout}");
    for node in ["acoustic-channel", "auv0", "auv1", "auv2", "auv3", "auv4", "recorder"] {
        assert!(
            stdout.lines().any(|l| l.trim_start().starts_with(node) && l.trim_end().ends_with("exit 0")),
            "{node} exit 0 in the summary:\n{stdout}"
        );
    }
    assert!(stdout.contains("acoustic-channel: run complete: 200 steps"), "{stdout}");
    assert!(stdout.contains("done: the run ended"), "the recorder saw the END:\n{stdout}");
    assert!(!stderr.contains("FAILED"), "{stderr}");
    assert!(dir.path.join("run/bag/metadata.yaml").exists(), "the bag is finished");
    assert!(dir.path.join("run/auv4.csv").exists() && dir.path.join("run/formation_errors.csv").exists());
    launch.assert_nothing_left();
}

#[test]
fn sigterm_to_the_launcher_stops_every_node_and_finishes_the_bag() {
    let _one = serial();
    let dir = TempDir::new("launch-sigterm");
    let scenario = short_paper(&dir.path, "s.toml", 600.0, 2022);
    let mut launch = Launch::formation(&dir.path, &bin_dir(), &scenario, 205, &["--rate", "5"]);
    launch.wait_for_log("acoustic-channel", "lockstep started", 90.0);
    send_signal(launch.child.id() as i32, libc::SIGTERM);
    let status = launch.wait(15.0);
    assert_eq!(status.and_then(|s| s.code()), Some(130), "{}", launch.everything());
    assert!(launch.stderr().contains("interrupted: stopping all nodes"), "{}", launch.stderr());
    launch.assert_nothing_left();
    assert!(dir.path.join("run/bag/metadata.yaml").exists(), "the recorder finished the bag");
}

/// kill -9 of the launcher: no trap runs, so it cannot stop its nodes; each ends by itself
/// (`--launcher-pid`, nodes/src/supervision.rs) within seconds. The lmi-tool, which serves
/// until stopped, was left running with parent 1 before (issue 23).
#[test]
fn sigkill_to_the_launcher_leaves_no_process_of_the_run() {
    let _one = serial();
    let dir = TempDir::new("launch-sigkill");
    let scenario = short_paper(&dir.path, "s.toml", 600.0, 2022);
    let mut launch = Launch::formation(&dir.path, &bin_dir(), &scenario, 206, &["--rate", "5"]);
    launch.wait_for_log("acoustic-channel", "lockstep started", 90.0);
    let running: Vec<String> = processes_mentioning(&dir.path)
        .into_iter()
        .filter_map(|(_, cmd)| {
            cmd.split(' ').next().and_then(|a| Path::new(a).file_name()).map(|n| n.to_string_lossy().into_owned())
        })
        .collect();
    let mut programs = vec!["acoustic-channel", "auv-node", "formation-recorder"];
    if has_lmi_tool() {
        programs.push("lmi-tool-node");
    }
    for p in programs {
        assert!(running.iter().any(|r| r == p), "{p} runs before the kill: {running:?}");
    }
    send_signal(launch.child.id() as i32, libc::SIGKILL);
    let killed = Instant::now();
    assert!(launch.wait(5.0).is_some(), "formation.sh is gone after kill -9");
    let mut left = processes_mentioning(&dir.path);
    while !left.is_empty() && killed.elapsed() < Duration::from_secs(20) {
        std::thread::sleep(Duration::from_millis(50));
        left = processes_mentioning(&dir.path);
    }
    let took = killed.elapsed().as_secs_f64();
    eprintln!("every node of the run ended {took:.2} s after kill -9 of formation.sh");
    assert!(
        left.is_empty(),
        "processes left {took:.1} s after kill -9 of formation.sh: {left:?}\n{}",
        launch.everything()
    );
    assert!(took < 5.0, "the nodes took {took:.1} s to end after kill -9 of formation.sh");
    // The recorder ended on SIGTERM: it finished the bag.
    assert!(launch.node_log("recorder").contains("done: stopped by a signal"), "{}", launch.node_log("recorder"));
    assert!(dir.path.join("run/bag/metadata.yaml").exists(), "the bag is finished");
}

/// A launcher that is not the node's direct parent (a subshell between them), killed with
/// SIGKILL and left a zombie (not reaped): the node's watch thread sees it gone and the
/// node ends. lmi-tool-node is the one that serves until stopped.
#[test]
fn a_node_ends_with_its_launcher_through_a_subshell_and_a_zombie() {
    let Some(lmi) = option_env!("CARGO_BIN_EXE_lmi-tool-node") else { return };
    let dir = TempDir::new("launch-subshell");
    let scenario = short_paper(&dir.path, "s.toml", 10.0, 2022);
    // `; true` keeps bash from exec'ing the node in place of the subshell.
    let script = format!("( '{lmi}' --scenario '{}' --launcher-pid $$; true ) & wait", scenario.display());
    let mut launcher = Command::new("bash")
        .args(["-c", &script])
        .env("ROS_DOMAIN_ID", "207")
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(std::fs::File::create(dir.path.join("lmi.log")).unwrap())
        .spawn()
        .unwrap();
    let deadline = Instant::now() + Duration::from_secs(60);
    while !std::fs::read_to_string(dir.path.join("lmi.log")).unwrap_or_default().contains("publishing on") {
        assert!(
            Instant::now() < deadline,
            "lmi-tool-node did not start: {:?}",
            std::fs::read_to_string(dir.path.join("lmi.log"))
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    let node = pids_of("lmi-tool-node", &dir.path);
    assert_eq!(node.len(), 1, "{:?}", processes_mentioning(&dir.path));
    let parent = std::fs::read_to_string(format!("/proc/{}/stat", node[0])).unwrap();
    let ppid: u32 = parent[parent.rfind(')').unwrap() + 2..].split(' ').nth(1).unwrap().parse().unwrap();
    assert_ne!(ppid, launcher.id(), "a subshell is the node's parent, not the launcher");
    send_signal(launcher.id() as i32, libc::SIGKILL);
    let killed = Instant::now();
    // Not reaped: the launcher stays a zombie, which the node must tell from a live one.
    while !processes_mentioning(&dir.path).is_empty() && killed.elapsed() < Duration::from_secs(10) {
        std::thread::sleep(Duration::from_millis(20));
    }
    let took = killed.elapsed().as_secs_f64();
    let left = processes_mentioning(&dir.path);
    for (pid, _) in &left {
        send_signal(*pid, libc::SIGKILL);
    }
    launcher.wait().unwrap();
    let log = std::fs::read_to_string(dir.path.join("lmi.log")).unwrap_or_default();
    assert!(left.is_empty(), "left {took:.1} s after kill -9 of the launcher: {left:?}\n{log}");
    assert!(took < 3.0, "the node took {took:.1} s to end");
    assert!(log.contains("the launcher (pid") && log.contains("is gone: stopping"), "{log}");
}

/// `formation.sh --batch --followers-per-process 4 --insecure`: the batched lockstep
/// launched and recorded; the bag holds the batch topics (and not the silent per-vehicle
/// lockstep topics), and its recorder saw the END in a batch.
#[test]
fn a_batched_composed_run_is_launched_and_recorded() {
    let _one = serial();
    let dir = TempDir::new("launch-batch");
    let scenario = short_paper(&dir.path, "s.toml", 10.0, 2022);
    let extra = ["--batch", "--followers-per-process", "4", "--insecure"];
    let mut launch = Launch::formation(&dir.path, &bin_dir(), &scenario, 212, &extra);
    let status = launch.wait(180.0);
    let stdout = launch.stdout();
    assert_eq!(status.and_then(|s| s.code()), Some(0), "{}", launch.everything());
    assert!(stdout.contains("acoustic-channel: run complete: 200 steps"), "{stdout}");
    assert!(stdout.contains("done: the run ended"), "the recorder saw the END:\n{stdout}");
    let bag = dir.path.join("run/bag/metadata.yaml");
    let meta = std::fs::read_to_string(&bag).unwrap_or_else(|e| panic!("{}: {e}", bag.display()));
    assert!(meta.contains("/formation/acoustic/rx_batch") && meta.contains("/formation/acoustic/tx_batch"), "{meta}");
    assert!(!meta.contains("/auv1/acoustic/rx"), "{meta}");
    assert!(crate::support::assert_equal_to_in_process(&scenario, &dir.path.join("run")), "bit for bit");
    launch.assert_nothing_left();
}

/// A BIN_DIR with this build's binaries where formation-recorder starts `delay_s`
/// seconds late (after formation.sh has stopped waiting for it and started the rest).
fn bin_dir_with_late_recorder(dir: &Path, delay_s: u32) -> PathBuf {
    let bins = dir.join("bin");
    std::fs::create_dir_all(&bins).unwrap();
    for entry in std::fs::read_dir(bin_dir()).unwrap().flatten() {
        let name = entry.file_name();
        let name = name.to_str().unwrap();
        if ["acoustic-channel", "lmi-tool-node", "auv-node", "formation-bag"].contains(&name) {
            std::os::unix::fs::symlink(entry.path(), bins.join(name)).unwrap();
        }
    }
    let real = bin_dir().join("formation-recorder");
    let wrapper = format!("#!/bin/sh\nsleep {delay_s}\nexec '{}' \"$@\"\n", real.display());
    let path = bins.join("formation-recorder");
    std::fs::write(&path, wrapper).unwrap();
    use std::os::unix::fs::PermissionsExt;
    std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o755)).unwrap();
    bins
}

/// CPU hogs (`yes > /dev/null`) beside a test, killed (by their ids) when dropped.
struct Hogs(Vec<Child>);

impl Hogs {
    fn start(n: usize) -> Self {
        Hogs((0..n).map(|_| Command::new("yes").stdout(Stdio::null()).stdin(Stdio::null()).spawn().unwrap()).collect())
    }
}

impl Drop for Hogs {
    fn drop(&mut self) {
        for c in &mut self.0 {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

/// Issue 23: a recorded run with CPU hogs beside it and the recorder started
/// late on purpose: the run waits for the recorder (step 0 once it has matched every
/// topic; never more than the window ahead of what it stored), so every step of every
/// vehicle is in the bag, and its export is the run (scripts/bench-bags.sh: the long one).
#[test]
fn a_recorded_run_under_load_with_a_late_recorder_has_every_step_and_its_export_is_the_run() {
    let _one = serial();
    let dir = TempDir::new("launch-late-recorder");
    let scenario = short_paper(&dir.path, "s.toml", 20.0, 2025);
    let bins = bin_dir_with_late_recorder(&dir.path, 12);
    let hogs = Hogs::start(2);
    // Insecure: a secured start-up under these hogs once hung on a follower's gains for
    // 120 s (issue 23, "start-up stalls", not the recorder's); the bench runs it secured.
    let mut launch = Launch::formation(&dir.path, &bins, &scenario, 206, &["--insecure"]);
    let status = launch.wait(240.0);
    drop(hogs);
    let stdout = launch.stdout();
    assert_eq!(status.and_then(|s| s.code()), Some(0), "{}", launch.everything());
    let channel = launch.node_log("acoustic-channel");
    assert!(channel.contains("waiting for the recorder (/formation_recorder)"), "{channel}");
    assert!(channel.contains("the recorder (/formation_recorder) has matched every topic it records"), "{channel}");
    assert!(
        stdout.contains("every step of every vehicle is in the bag (400 steps × 15 telemetry topics)"),
        "{stdout}\n{}",
        launch.node_log("recorder")
    );
    let out = dir.path.join("exported");
    let o = Command::new(bins.join("formation-bag"))
        .arg("export")
        .arg(dir.path.join("run/bag"))
        .arg("--scenario")
        .arg(&scenario)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stdout).contains("every step of every vehicle is in the bag: 400 steps"));
    assert_export_equals_in_process(&scenario, &out.join("pd"));
    launch.assert_nothing_left();
}
