//! Across hosts (issue 13): the formation spread over four "hosts" — network namespaces
//! made here, each with one veth into a bridge that lives in a namespace of its own, so
//! nothing is added to the root namespace — found by DDS discovery across them, must equal
//! the in-process run bit for bit, also with faults on the wire (2 % random loss on the
//! bridge, a link flap, netem delay where the kernel has it). Names are unique to this
//! test process; a guard removes every namespace (and so every link) and kills every
//! process in them, even on panic; and `launch-scripts/netns-hosts.sh` (one `formation.sh
//! --only/--vehicles` per host). Skipped, with a message, only where namespaces cannot be
//! made (not root, no CAP_NET_ADMIN/CAP_SYS_ADMIN, no `ip`).


use std::process::{Command, Output, Stdio};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};
use crate::support::*;

/// Runs a command; Err only when it cannot be started (not installed).
fn run(cmd: &str, args: &[&str]) -> std::io::Result<Output> {
    Command::new(cmd).args(args).stdin(Stdio::null()).output()
}

/// Runs a command that must succeed once namespaces work; panics with its stderr.
fn must(cmd: &str, args: &[&str]) {
    let out = run(cmd, args).unwrap_or_else(|e| panic!("cannot run {cmd}: {e}"));
    assert!(out.status.success(), "{cmd} {} failed: {}", args.join(" "), String::from_utf8_lossy(&out.stderr).trim());
}

/// Namespaces `auvh<pid>-<k>-br` (the bridge `br0`) and `auvh<pid>-<k>-h<i>` (host i:
/// `eth0` = 10.77.0.(i+1)/24, its peer `p<i>` a port of `br0`, multicast routed to eth0).
struct Hosts {
    bridge: String,
    hosts: Vec<String>,
}

impl Hosts {
    /// Err(reason): this machine cannot make network namespaces (the test is skipped).
    fn create(n: usize) -> Result<Hosts, String> {
        static MADE: AtomicUsize = AtomicUsize::new(0);
        let tag = format!("auvh{}-{}", std::process::id(), MADE.fetch_add(1, Ordering::SeqCst));
        let bridge = format!("{tag}-br");
        match run("ip", &["netns", "add", &bridge]) {
            Err(e) => return Err(format!("`ip` (iproute2) cannot be run: {e}")),
            Ok(o) if !o.status.success() => {
                return Err(format!("`ip netns add` failed: {}", String::from_utf8_lossy(&o.stderr).trim()))
            }
            Ok(_) => {}
        }
        // From here on the guard exists: a failure below panics and Drop cleans up.
        let mut h = Hosts { bridge: bridge.clone(), hosts: Vec::new() };
        // No IGMP snooping: without a querier the bridge would stop flooding SPDP multicast.
        must("ip", &["-n", &bridge, "link", "add", "br0", "type", "bridge", "mcast_snooping", "0"]);
        must("ip", &["-n", &bridge, "link", "set", "br0", "up"]);
        for i in 0..n {
            let ns = format!("{tag}-h{i}");
            must("ip", &["netns", "add", &ns]);
            h.hosts.push(ns.clone());
            let port = format!("p{i}");
            // Made inside the namespaces: the pair never exists in the root namespace.
            must("ip", &["-n", &bridge, "link", "add", &port, "type", "veth", "peer", "name", "eth0", "netns", &ns]);
            must("ip", &["-n", &bridge, "link", "set", &port, "master", "br0", "up"]);
            must("ip", &["-n", &ns, "link", "set", "lo", "up"]);
            must("ip", &["-n", &ns, "addr", "add", &format!("10.77.0.{}/24", i + 1), "dev", "eth0"]);
            h.link_up(i);
        }
        Ok(h)
    }

    /// The prefix that starts a program on host i.
    fn exec(&self, i: usize) -> Vec<String> {
        ["ip", "netns", "exec", &self.hosts[i]].iter().map(|s| s.to_string()).collect()
    }

    fn link_down(&self, i: usize) {
        must("ip", &["-n", &self.hosts[i], "link", "set", "eth0", "down"]);
    }

    /// eth0 up, with its multicast route (a link going down removes the route).
    fn link_up(&self, i: usize) {
        must("ip", &["-n", &self.hosts[i], "link", "set", "eth0", "up"]);
        must("ip", &["-n", &self.hosts[i], "route", "replace", "224.0.0.0/4", "dev", "eth0"]);
    }

    /// How many processes run in host i's namespace.
    fn processes(&self, i: usize) -> usize {
        run("ip", &["netns", "pids", &self.hosts[i]]).map_or(0, |o| String::from_utf8_lossy(&o.stdout).lines().count())
    }
}

impl Drop for Hosts {
    fn drop(&mut self) {
        for ns in self.hosts.iter().chain([&self.bridge]) {
            // Only this test's nodes run in its namespaces (normally already killed by
            // the Formation's own drop).
            if let Ok(o) = run("ip", &["netns", "pids", ns]) {
                for pid in String::from_utf8_lossy(&o.stdout).lines().filter_map(|l| l.trim().parse::<i32>().ok()) {
                    send_signal(pid, libc::SIGKILL);
                }
            }
            // Deleting a host namespace deletes its veth pair, and the bridge with its own.
            let _ = run("ip", &["netns", "del", ns]);
        }
    }
}

/// The placement of both tests: the lmi-tool and the channel on host 0, the leader and
/// follower 1 on host 1, followers 2 and 3 on host 2, follower 4 on host 3.
fn host_of(name: &str) -> usize {
    match name {
        "lmi-tool" | "acoustic-channel" => 0,
        "auv0" | "auv1" => 1,
        "auv2" | "auv3" => 2,
        "auv4" => 3,
        other => panic!("no host for {other}"),
    }
}

fn start(hosts: &Hosts, dir: &TempDir, scenario: &std::path::Path, domain: u16) -> Formation {
    let one_each: Vec<Vec<usize>> = (0..5).map(|v| vec![v]).collect();
    let f = Formation::start_placed(&dir.path, scenario, domain, &Order::Normal, &[], &[], &[], &one_each, |name| {
        hosts.exec(host_of(name))
    });
    // Every node really runs on its host (`ip netns exec` execs the node itself).
    let mut want = [0usize; 4];
    for name in ["acoustic-channel", "auv0", "auv1", "auv2", "auv3", "auv4"] {
        want[host_of(name)] += 1;
    }
    if has_lmi_tool() {
        want[0] += 1;
    }
    let deadline = Instant::now() + Duration::from_secs(10);
    while (0..4).any(|i| hosts.processes(i) != want[i]) {
        let got: Vec<usize> = (0..4).map(|i| hosts.processes(i)).collect();
        assert!(Instant::now() < deadline, "processes per host {got:?}, expected {want:?}");
        std::thread::sleep(Duration::from_millis(20));
    }
    f
}

/// The channel's "run complete: N steps in W s wall, … (X µs/step …); resends R" line.
fn run_complete(log: &str) -> &str {
    log.lines().find(|l| l.starts_with("acoustic-channel: run complete")).expect("summary line")
}

fn resends(line: &str) -> u64 {
    let at = line.find("resends ").expect("resends") + "resends ".len();
    line[at..].chars().take_while(|c| c.is_ascii_digit()).collect::<String>().parse().unwrap()
}

macro_rules! hosts_or_skip {
    ($n:expr) => {
        match Hosts::create($n) {
            Ok(h) => h,
            Err(reason) => {
                eprintln!(
                    "SKIPPED: cannot create network namespaces on this machine ({reason}); the hosts tests need root (CAP_NET_ADMIN, CAP_SYS_ADMIN) and iproute2"
                );
                return;
            }
        }
    };
}

#[test]
fn formation_spread_over_four_hosts_equals_the_in_process_run() {
    let _one = serial();
    let hosts = hosts_or_skip!(4);
    let dir = TempDir::new("hosts-clean");
    let scenario = short_paper(&dir.path, "s.toml", 60.0, 2022);
    // Certified (when the lmi-tool is built): the latched gains cross the bridge too.
    let f = start(&hosts, &dir, &scenario, domain(0));
    let log = f.expect_success(150.0);
    assert!(assert_equal_to_in_process(&scenario, &dir.path.join("run")), "bit for bit");
    eprintln!("across four hosts: {}", run_complete(&log));
}

#[test]
fn faults_on_the_wire_still_finish_bit_for_bit() {
    let _one = serial();
    let hosts = hosts_or_skip!(4);
    let nft = run("nft", &["--version"]);
    assert!(
        nft.as_ref().is_ok_and(|o| o.status.success()),
        "nft (nftables) is needed for the loss rules: run scripts/setup.sh (apt-get install nftables)"
    );
    let dir = TempDir::new("hosts-faults");
    let scenario = short_paper(&dir.path, "s.toml", 120.0, 7);
    let d = domain(1);
    lose_two_percent(&hosts, &dir, d);
    // Delay and jitter on every host's eth0, where the kernel has netem.
    let mut netem = false;
    for (i, ns) in hosts.hosts.iter().enumerate() {
        match run("tc", &["-n", ns, "qdisc", "add", "dev", "eth0", "root", "netem", "delay", "1ms", "500us"]) {
            Ok(o) if o.status.success() => netem = true,
            Ok(o) if i == 0 => {
                let said = String::from_utf8_lossy(&o.stderr);
                let why = if said.contains("qdisc kind is unknown") { " (this kernel has no sch_netem)" } else { "" };
                eprintln!(
                    "SKIPPED netem delay/jitter only (loss and flap still run): `tc qdisc add … netem` failed: {}{why}",
                    said.trim()
                );
                break;
            }
            Ok(o) => panic!("netem on host 0 but not on host {i}: {}", String::from_utf8_lossy(&o.stderr).trim()),
            Err(e) => {
                eprintln!("SKIPPED netem delay/jitter only (loss and flap still run): tc cannot be run: {e}");
                break;
            }
        }
    }
    let f = start(&hosts, &dir, &scenario, d);
    f.wait_for_log("acoustic-channel", "lockstep started", 120.0);
    std::thread::sleep(Duration::from_millis(300));
    // The flap: host 1 (the leader and follower 1) off the bridge for 1 s mid-run, shorter
    // than the channel's --timeout 3; the resends carry the lockstep over it.
    assert!(!f.log("acoustic-channel").contains("run complete"), "the run ended before the flap");
    hosts.link_down(1);
    std::thread::sleep(Duration::from_secs(1));
    hosts.link_up(1);
    let log = f.expect_success(170.0);
    assert!(assert_equal_to_in_process(&scenario, &dir.path.join("run")), "bit for bit");
    let line = run_complete(&log);
    let dropped = dropped_by_the_bridge(&hosts);
    assert!(resends(line) > 0, "losses and the flap cost no resend? {line}");
    eprintln!(
        "under 2 % loss on the bridge, a 1-s link flap{}: {line}; the bridge dropped {dropped} datagrams",
        if netem { " and netem delay 1 ms ± 0.5 ms" } else { " (no netem)" }
    );
}

/// 2 % of domain `d`'s RTPS datagrams lost on every bridge port (a datagram crosses the
/// bridge once, so each cross-host message is lost with 2 %).
fn lose_two_percent(hosts: &Hosts, dir: &TempDir, d: u16) {
    let nft = run("nft", &["--version"]);
    assert!(
        nft.as_ref().is_ok_and(|o| o.status.success()),
        "nft (nftables) is needed for the loss rules: run scripts/setup.sh (apt-get install nftables)"
    );
    let (lo, hi) = (7400 + 250 * d as u32, 7400 + 250 * d as u32 + 249);
    let rules = format!(
        "table bridge loss {{\n chain lossy {{\n  type filter hook forward priority 0; policy accept;\n  udp dport {lo}-{hi} numgen random mod 100 < 2 counter drop\n }}\n}}\n"
    );
    let path = dir.path.join("loss.nft");
    std::fs::write(&path, rules).unwrap();
    must("ip", &["netns", "exec", &hosts.bridge, "nft", "-f", &path.display().to_string()]);
}

/// What the loss rule dropped (asserted > 0: the faults really happened).
fn dropped_by_the_bridge(hosts: &Hosts) -> u64 {
    let counters = run("ip", &["netns", "exec", &hosts.bridge, "nft", "list", "ruleset"]).unwrap();
    let counters = String::from_utf8_lossy(&counters.stdout);
    let dropped: u64 = counters
        .split("counter packets ")
        .nth(1)
        .and_then(|s| s.split(' ').next())
        .and_then(|s| s.parse().ok())
        .expect("the loss rule's counter");
    assert!(dropped > 0, "the loss rule dropped nothing:\n{counters}");
    dropped
}

/// The batched lockstep (`--batch`) across hosts under 2 % loss: a lost batch is every
/// vehicle's go of a step, so the resends of batches (only the lists still awaited), the
/// vehicle processes' routing and the END repeats all run. Followers 2 and 3 share a
/// process on host 2.
#[test]
fn batched_lockstep_under_loss_finishes_bit_for_bit() {
    let _one = serial();
    let hosts = hosts_or_skip!(4);
    let dir = TempDir::new("hosts-batch");
    let scenario = short_paper(&dir.path, "s.toml", 60.0, 11);
    let d = domain(3);
    lose_two_percent(&hosts, &dir, d);
    let groups = vec![vec![0], vec![1], vec![2, 3], vec![4]];
    let place = |name: &str| match name {
        "auv2-3" => 2,
        other => host_of(other),
    };
    let f = Formation::start_placed(
        &dir.path,
        &scenario,
        d,
        &Order::Normal,
        &[],
        &["lmi-tool"],
        &["--allow-uncertified", "--batch"],
        &groups,
        |name| hosts.exec(place(name)),
    );
    let log = f.expect_success(170.0);
    assert!(assert_equal_to_in_process(&scenario, &dir.path.join("run")), "bit for bit");
    assert!(log.contains("batched lockstep (--batch)"), "{log}");
    let line = run_complete(&log);
    let dropped = dropped_by_the_bridge(&hosts);
    assert!(resends(line) > 0, "2 % loss cost no resend? {line}");
    eprintln!("batched, under 2 % loss on the bridge: {line}; the bridge dropped {dropped} datagrams");
}

/// `netns-hosts.sh down` for a prefix of this test process, even on panic.
struct ScriptHosts {
    prefix: String,
}

impl ScriptHosts {
    fn script(&self, args: &[&str]) -> Command {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
        let mut c = Command::new(root.join("launch-scripts/netns-hosts.sh"));
        c.args(args).env("NETNS_PREFIX", &self.prefix).env_remove("ROS_DOMAIN_ID").stdin(Stdio::null());
        c
    }
}

impl Drop for ScriptHosts {
    fn drop(&mut self) {
        let _ = self.script(&["down"]).output();
    }
}

#[test]
fn netns_hosts_script_runs_one_launcher_per_host() {
    let _one = serial();
    drop(hosts_or_skip!(0));
    let hosts = ScriptHosts { prefix: format!("t{}", std::process::id() % 1_000_000) };
    let up = hosts.script(&["up", "4"]).output().unwrap();
    assert!(up.status.success(), "up 4: {}", String::from_utf8_lossy(&up.stderr));
    let dir = TempDir::new("hosts-script");
    let scenario = short_paper(&dir.path, "s.toml", 30.0, 5);
    let run_dir = dir.path.join("run");
    let bin_dir = std::path::Path::new(env!("CARGO_BIN_EXE_auv-node")).parent().unwrap().to_path_buf();
    // Secured (one keystore shared by the hosts) and certified when the lmi-tool is built.
    // Not recorded: the recorder once missed participants across these hosts
    // (docs/distributed.md, Across hosts), which this test is not about.
    let mut args = vec!["run".to_string(), "--domain".into(), domain(2).to_string(), "--no-record".into()];
    args.extend(["--run-dir".into(), run_dir.display().to_string()]);
    if !has_lmi_tool() {
        args.push("--allow-uncertified".into());
    }
    args.push(scenario.display().to_string());
    let args: Vec<&str> = args.iter().map(|s| s.as_str()).collect();
    let out = std::fs::File::create(dir.path.join("script.out")).unwrap();
    let mut child =
        hosts.script(&args).env("BIN_DIR", &bin_dir).stdout(out.try_clone().unwrap()).stderr(out).spawn().unwrap();
    let deadline = Instant::now() + Duration::from_secs(170);
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break Some(s);
        }
        if Instant::now() > deadline {
            let _ = child.kill();
            let _ = child.wait();
            break None;
        }
        std::thread::sleep(Duration::from_millis(50));
    };
    let text = std::fs::read_to_string(dir.path.join("script.out")).unwrap_or_default();
    assert_eq!(status.and_then(|s| s.code()), Some(0), "netns-hosts.sh run:\n{text}");
    for (host, part) in
        [(0, "--only recorder,lmi-tool,channel"), (1, "--vehicles 0-1"), (2, "--vehicles 2-3"), (3, "--vehicles 4-4")]
    {
        assert!(text.contains(&format!("{}-{host}: formation.sh {part}", hosts.prefix)), "host {host} {part}:\n{text}");
    }
    assert!(text.contains("secured (DDS Security"), "{text}");
    assert!(!has_lmi_tool() || text.contains("lmi-tool          served the gains until the end"), "{text}");
    assert!(assert_equal_to_in_process(&scenario, &run_dir), "bit for bit");
}
