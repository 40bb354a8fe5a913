//! Helpers of the distributed tests: scenario copies, a formation of node processes that
//! is always killed on drop, bounded waits, and the comparison with the in-process run.
#![allow(dead_code)]

use formation_nodes::msg;
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::{Mutex, MutexGuard};
use std::time::{Duration, Instant};

const AUV: &str = env!("CARGO_BIN_EXE_auv-node");
const CHANNEL: &str = env!("CARGO_BIN_EXE_acoustic-channel");
const LMI: Option<&str> = option_env!("CARGO_BIN_EXE_lmi-tool-node");

pub fn has_lmi_tool() -> bool {
    LMI.is_some()
}

/// One test at a time: each starts seven processes.
pub fn serial() -> MutexGuard<'static, ()> {
    static ONE: Mutex<()> = Mutex::new(());
    ONE.lock().unwrap_or_else(|e| e.into_inner())
}

/// A private DDS domain for test `k` (0..8) of this test process: 100–179, below the fixed
/// domains some tests use (193, 199, 200, 220–222, 231), which run in the same process now
/// that the node tests are one binary.
pub fn domain(k: u16) -> u16 {
    assert!(k < 8, "domain({k}): a test process has eight private domains");
    100 + (std::process::id() % 10) as u16 * 8 + k
}

pub struct TempDir {
    pub path: PathBuf,
}

impl TempDir {
    pub fn new(name: &str) -> Self {
        let nanos = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap().subsec_nanos();
        let path = std::env::temp_dir().join(format!("auv-nodes-{name}-{}-{nanos}", std::process::id()));
        std::fs::create_dir_all(&path).unwrap();
        Self { path }
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        if std::thread::panicking() {
            eprintln!("test files kept in {}", self.path.display());
        } else {
            let _ = std::fs::remove_dir_all(&self.path);
        }
    }
}

/// scenarios/paper.toml shortened to `duration` s (switching for the first 2/3, the
/// union after), with `seed`, written to `dir/name` with an absolute vehicle path.
pub fn short_paper(dir: &Path, name: &str, duration: f64, seed: u64) -> PathBuf {
    shortened(dir, "paper", name, duration, seed)
}

/// A shipped scenario (`scenarios/NAME.toml`, the paper's channel or a modem one)
/// shortened to `duration` s with `seed`: switching (where it has any) for the first
/// 2/3, the union after (as [`short_paper`]).
pub fn short_scenario(dir: &Path, base: &str, duration: f64, seed: u64) -> PathBuf {
    shortened(dir, base, &format!("{base}.toml"), duration, seed)
}

fn shortened(dir: &Path, base: &str, name: &str, duration: f64, seed: u64) -> PathBuf {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..").canonicalize().unwrap();
    let text = std::fs::read_to_string(root.join(format!("scenarios/{base}.toml"))).unwrap();
    let vehicle = root.join("scenarios/vehicles/paper-auv.toml");
    let out: Vec<String> = text
        .lines()
        .map(|l| match l.split('=').next().unwrap_or("").trim() {
            "vehicle" => format!("vehicle = {:?}", vehicle.display().to_string()),
            "duration" => format!("duration = {duration:?}"),
            "seed" => format!("seed = {seed}"),
            "switching_ends" => format!("switching_ends = {:?}", (duration * 2.0 / 3.0).round()),
            "steady_state_window" => format!("steady_state_window = {:?}", (duration / 5.0).round()),
            _ => l.to_string(),
        })
        .collect();
    let path = dir.join(name);
    std::fs::write(&path, out.join("\n")).unwrap();
    path
}

/// Adds an acceleration playout of `steps` to a scenario file (docs/certification.md §5.1).
pub fn with_acceleration_playout(scenario: &Path, steps: u64) {
    let text = std::fs::read_to_string(scenario).unwrap();
    let at = text.find("[channel]").expect("a [channel] section");
    let end = at + text[at..].find('\n').unwrap() + 1;
    let line = format!("acceleration_playout_steps = {steps}\n");
    std::fs::write(scenario, format!("{}{line}{}", &text[..end], &text[end..])).unwrap();
}

pub enum Order {
    /// lmi-tool, channel, leader, followers, without pauses.
    Normal,
    /// Followers 4..1, leader, lmi-tool, channel, with pauses between.
    Reversed { pause_ms: u64 },
}

pub struct Formation {
    dir: PathBuf,
    domain: u16,
    children: Vec<(String, Child)>,
    specs: Vec<(String, String, Vec<String>)>,
    codes: HashMap<String, Option<i32>>,
}

fn spawn(dir: &Path, domain: u16, name: &str, bin: &str, args: &[String], append: bool) -> Child {
    let log = std::fs::OpenOptions::new()
        .create(true)
        .write(true)
        .append(append)
        .truncate(!append)
        .open(dir.join(format!("{name}.log")))
        .unwrap();
    Command::new(bin)
        .args(args)
        .env("ROS_DOMAIN_ID", domain.to_string())
        .env("ROS_DISTRO", "kilted")
        .stdin(Stdio::null())
        .stdout(log.try_clone().unwrap())
        .stderr(log)
        .spawn()
        .unwrap()
}

impl Formation {
    /// Starts every node of `scenario` on `domain`, logs in `dir/<node>.log`, outputs in
    /// `dir/run`. Without the lmi-tool node built, followers run uncertified.
    pub fn start(dir: &Path, scenario: &Path, domain: u16, order: &Order, channel_extra: &[&str]) -> Self {
        Self::start_some(dir, scenario, domain, order, channel_extra, &[])
    }

    /// As [`Formation::start`], without the nodes named in `skip` ("auv3", "lmi-tool", …).
    pub fn start_some(
        dir: &Path,
        scenario: &Path,
        domain: u16,
        order: &Order,
        channel_extra: &[&str],
        skip: &[&str],
    ) -> Self {
        Self::start_with(dir, scenario, domain, order, channel_extra, skip, &[])
    }

    /// As [`Formation::start_some`], with `every_node` added to every node's arguments
    /// (`--keystore DIR`); `--allow-uncertified` among them goes to the followers only,
    /// `--lockstep-qos Q` and `--spin-us US` to the channel and the vehicles only.
    pub fn start_with(
        dir: &Path,
        scenario: &Path,
        domain: u16,
        order: &Order,
        channel_extra: &[&str],
        skip: &[&str],
        every_node: &[&str],
    ) -> Self {
        let s = formation::files::load_scenario(scenario).unwrap();
        let one_each: Vec<Vec<usize>> = (0..s.vehicles()).map(|v| vec![v]).collect();
        Self::start_grouped(dir, scenario, domain, order, channel_extra, skip, every_node, &one_each)
    }

    /// Composition: the vehicles of each group in one `auv-node --ids …` process, named
    /// `auvA-B` (its log `auvA-B.log`); a group of one is started as `--role R --id N`
    /// and named `auvN`, as in [`Formation::start_with`].
    #[allow(clippy::too_many_arguments)]
    pub fn start_grouped(
        dir: &Path,
        scenario: &Path,
        domain: u16,
        order: &Order,
        channel_extra: &[&str],
        skip: &[&str],
        every_node: &[&str],
        groups: &[Vec<usize>],
    ) -> Self {
        Self::start_placed(dir, scenario, domain, order, channel_extra, skip, every_node, groups, |_| Vec::new())
    }

    /// As [`Formation::start_grouped`], each node started through the command prefix
    /// `place(name)` (e.g. `ip netns exec HOST`, which execs the node, so the child is
    /// the node itself); an empty prefix starts it directly.
    #[allow(clippy::too_many_arguments)]
    pub fn start_placed(
        dir: &Path,
        scenario: &Path,
        domain: u16,
        order: &Order,
        channel_extra: &[&str],
        skip: &[&str],
        every_node: &[&str],
        groups: &[Vec<usize>],
        place: impl Fn(&str) -> Vec<String>,
    ) -> Self {
        let uncertified = every_node.contains(&"--allow-uncertified");
        let mut every_node: Vec<&str> = every_node.iter().copied().filter(|a| *a != "--allow-uncertified").collect();
        // `--lockstep-qos Q` and `--spin-us US` go to the nodes on the lockstep topics
        // (channel, vehicles), not to the lmi-tool.
        let mut lockstep_qos: Vec<String> = Vec::new();
        for flag in ["--lockstep-qos", "--spin-us"] {
            if let Some(k) = every_node.iter().position(|a| *a == flag) {
                lockstep_qos.extend(every_node.drain(k..k + 2).map(String::from));
            }
        }
        let run = dir.join("run");
        let sc = scenario.display().to_string();
        let rd = run.display().to_string();
        let mut specs: Vec<(String, String, Vec<String>)> = Vec::new();
        if let Some(lmi) = LMI {
            specs.push(("lmi-tool".into(), lmi.into(), vec!["--scenario".into(), sc.clone()]));
        }
        let mut ch = vec!["--scenario".into(), sc.clone(), "--run-dir".into(), rd.clone()];
        if !channel_extra.contains(&"--timeout") {
            ch.extend(["--timeout".into(), "3".into()]);
        }
        ch.extend(channel_extra.iter().map(|s| s.to_string()));
        ch.extend(lockstep_qos.iter().cloned());
        specs.push(("acoustic-channel".into(), CHANNEL.into(), ch));
        for group in groups {
            let (name, mut a): (String, Vec<String>) = match group[..] {
                [id] => {
                    let role = if id == 0 { "leader" } else { "follower" };
                    (format!("auv{id}"), vec!["--role".into(), role.into(), "--id".into(), id.to_string()])
                }
                _ => {
                    let list = group.iter().map(|v| v.to_string()).collect::<Vec<_>>().join(",");
                    (format!("auv{}-{}", group[0], group[group.len() - 1]), vec!["--ids".into(), list])
                }
            };
            a.extend(["--scenario", &sc, "--run-dir", &rd, "--timeout", "10"].iter().map(|s| s.to_string()));
            a.extend(lockstep_qos.iter().cloned());
            if (LMI.is_none() || uncertified) && group.iter().any(|&id| id > 0) {
                a.push("--allow-uncertified".into());
            }
            specs.push((name, AUV.into(), a));
        }
        specs.retain(|(name, _, _)| !skip.contains(&name.as_str()));
        for (name, bin, args) in specs.iter_mut() {
            args.extend(every_node.iter().map(|s| s.to_string()));
            let mut prefix = place(name);
            if !prefix.is_empty() {
                prefix.push(std::mem::take(bin));
                *bin = prefix.remove(0);
                prefix.append(args);
                *args = prefix;
            }
        }
        let pause = match order {
            Order::Normal => 0,
            Order::Reversed { pause_ms } => {
                specs.reverse();
                *pause_ms
            }
        };
        let mut f = Formation {
            dir: dir.to_path_buf(),
            domain,
            children: Vec::new(),
            specs: specs.clone(),
            codes: HashMap::new(),
        };
        for (name, bin, args) in specs {
            let child = spawn(dir, domain, &name, &bin, &args, false);
            f.children.push((name, child));
            if pause > 0 {
                std::thread::sleep(Duration::from_millis(pause));
            }
        }
        f
    }

    /// Starts node `name` again, as by hand (its log goes on in the same file).
    pub fn restart(&mut self, name: &str) {
        let (_, bin, args) = self.specs.iter().find(|(n, _, _)| n == name).expect("node started").clone();
        let child = spawn(&self.dir, self.domain, name, &bin, &args, true);
        let slot = self.children.iter_mut().find(|(n, _)| n == name).expect("node started");
        let _ = slot.1.kill();
        let _ = slot.1.wait();
        slot.1 = child;
        self.codes.remove(name);
    }

    pub fn log(&self, name: &str) -> String {
        std::fs::read_to_string(self.dir.join(format!("{name}.log"))).unwrap_or_default()
    }

    fn all_logs(&self) -> String {
        self.children.iter().map(|(n, _)| format!("----- {n} -----\n{}", self.log(n))).collect::<Vec<_>>().join("\n")
    }

    pub fn kill(&mut self, name: &str) {
        let (_, child) = self.children.iter_mut().find(|(n, _)| n == name).expect("node started");
        child.kill().unwrap();
    }

    pub fn wait_for_log(&self, name: &str, needle: &str, secs: f64) {
        let deadline = Instant::now() + Duration::from_secs_f64(secs);
        while !self.log(name).contains(needle) {
            if Instant::now() > deadline {
                panic!("{name} did not log {needle:?} within {secs} s\n{}", self.all_logs());
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    /// Waits for every node but the lmi-tool (which serves until stopped) to exit;
    /// returns their exit codes (None: killed by a signal). Panics on the deadline.
    pub fn wait_all(&mut self, secs: f64) -> HashMap<String, Option<i32>> {
        let deadline = Instant::now() + Duration::from_secs_f64(secs);
        loop {
            for (name, child) in self.children.iter_mut() {
                if name != "lmi-tool" && !self.codes.contains_key(name) {
                    if let Some(status) = child.try_wait().unwrap() {
                        self.codes.insert(name.clone(), status.code());
                    }
                }
            }
            let waited = self.children.iter().filter(|(n, _)| n != "lmi-tool").count();
            if self.codes.len() == waited {
                return self.codes.clone();
            }
            if Instant::now() > deadline {
                let running: Vec<&String> = self
                    .children
                    .iter()
                    .map(|(n, _)| n)
                    .filter(|n| *n != "lmi-tool" && !self.codes.contains_key(*n))
                    .collect();
                panic!("nodes {running:?} still running after {secs} s (hang?)\n{}", self.all_logs());
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    /// Waits for the run; every node must exit 0. Returns the channel's log.
    pub fn expect_success(mut self, secs: f64) -> String {
        let codes = self.wait_all(secs);
        if codes.values().any(|c| *c != Some(0)) {
            panic!("a node failed: {codes:?}\n{}", self.all_logs());
        }
        self.log("acoustic-channel")
    }
}

impl Drop for Formation {
    fn drop(&mut self) {
        for (_, child) in self.children.iter_mut() {
            let _ = child.kill();
            let _ = child.wait();
        }
    }
}

fn parse_csv(text: &str) -> (String, Vec<Vec<f64>>) {
    let mut lines = text.lines();
    let header = lines.next().unwrap_or("").to_string();
    let rows = lines.map(|l| l.split(',').map(|x| x.parse::<f64>().unwrap()).collect()).collect();
    (header, rows)
}

/// Largest |a − b| over all cells; panics on a shape mismatch. Also counts cells that
/// differ at all.
fn compare(what: &str, a: &[Vec<f64>], b: &[Vec<f64>], skip_last: bool) -> (f64, usize) {
    assert_eq!(a.len(), b.len(), "{what}: row count");
    let mut worst = 0.0f64;
    let mut differ = 0;
    for (k, (ra, rb)) in a.iter().zip(b).enumerate() {
        assert_eq!(ra.len(), rb.len(), "{what}: row {k} width");
        let n = if skip_last { ra.len() - 1 } else { ra.len() };
        for c in 0..n {
            let d = (ra[c] - rb[c]).abs();
            if ra[c].to_bits() != rb[c].to_bits() {
                differ += 1;
            }
            worst = worst.max(if d.is_nan() { f64::INFINITY } else { d });
        }
    }
    (worst, differ)
}

/// The distributed outputs in `run_dir` equal `formation::sim::run` of the scenario:
/// every vehicle's time series (all columns but the formation error, which a vehicle
/// cannot know) and the channel's formation errors, to 1e-9. Returns whether they are
/// equal bit for bit.
pub fn assert_equal_to_in_process(scenario: &Path, run_dir: &Path) -> bool {
    let s = formation::files::load_scenario(scenario).unwrap();
    let kind = s.run.controllers[0];
    let out = formation::sim::run(&s, kind, |_, _| {});
    let mut exact = true;
    for v in 0..s.vehicles() {
        let mut reference = Vec::new();
        formation::record::write_vehicle_csv(&mut reference, &out.records[v], &out.channel, None).unwrap();
        let (h_ref, r_ref) = parse_csv(std::str::from_utf8(&reference).unwrap());
        let got = std::fs::read_to_string(run_dir.join(format!("auv{v}.csv"))).unwrap();
        let (h_got, r_got) = parse_csv(&got);
        assert_eq!(h_got, h_ref);
        let (worst, differ) = compare(&format!("auv{v}"), &r_got, &r_ref, true);
        assert!(worst <= 1e-9, "auv{v}: distributed differs from in-process by {worst:e} ({differ} cells)");
        exact &= differ == 0;
    }
    let errors = std::fs::read_to_string(run_dir.join("formation_errors.csv")).unwrap();
    let (_, rows) = parse_csv(&errors);
    let reference: Vec<Vec<f64>> = (0..out.channel.len())
        .map(|k| {
            let mut row = vec![out.records[0][k].time];
            row.extend(out.errors.iter().map(|e| e[k]));
            row
        })
        .collect();
    let (worst, differ) = compare("formation errors", &rows, &reference, false);
    assert!(worst <= 1e-9, "formation errors differ by {worst:e}");
    exact &= differ == 0;
    eprintln!(
        "distributed run of {} equals the in-process run {}",
        scenario.display(),
        if exact { "bit for bit" } else { "to 1e-9" }
    );
    exact
}

/// Publishes bad packets on vehicle `v`'s tx topic for `how_long`: NaN state, an unknown
/// sender id, and a step from the past. Returns how many were sent.
pub fn inject_bad_packets(domain: u16, v: usize, how_long: Duration) -> usize {
    use formation_nodes::{names, ros};
    let mut node = ros::RosNode::new(domain, "/test", "injector", &[]).unwrap();
    let p =
        node.publisher::<msg::AcousticPacket>(&names::tx(v), ros::lockstep_qos(ros::LockstepQos::BestEffort)).unwrap();
    std::thread::sleep(Duration::from_millis(500)); // matching
    let packet = |sender: u32, step: u64, x: f64| msg::AcousticPacket {
        header: msg::Header { stamp: msg::Time::default(), frame_id: "world_ned".into() },
        sender,
        step,
        eta: [x, 0.0, 0.0, 0.0, 0.0],
        eta_dot: [0.0; 5],
        eta_ddot: [0.0; 5],
    };
    let end = Instant::now() + how_long;
    let mut sent = 0;
    while Instant::now() < end {
        for m in [
            packet(v as u32, 5, f64::NAN),
            packet(42, 5, 1.0),
            packet(v as u32, 0, 1.0),
            packet(v as u32, 3, f64::INFINITY),
        ] {
            if p.publish(m).is_ok() {
                sent += 1;
            }
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    sent
}

/// What a hostile participant on the same domain does to vehicle `v` for `how_long`
/// (issue 10): it watches `v`'s packets and, for the step `v` waits for next, sends it
/// forged delivery lists (a sender 7, NaN, an empty list, values of 1e300) and sends the
/// channel forged packets of `v` (η + 5 m, every value 1e300). Returns (lists, packets) sent.
pub fn inject_forgeries(domain: u16, v: usize, how_long: Duration) -> (usize, usize) {
    use formation_nodes::{names, ros};
    let mut node = ros::RosNode::new(domain, "/test", "forger", &[]).unwrap();
    let rx =
        node.publisher::<msg::DeliveryList>(&names::rx(v), ros::lockstep_qos(ros::LockstepQos::BestEffort)).unwrap();
    let tx =
        node.publisher::<msg::AcousticPacket>(&names::tx(v), ros::lockstep_qos(ros::LockstepQos::BestEffort)).unwrap();
    let watch = node
        .subscription::<msg::AcousticPacket>(&names::tx(v), ros::lockstep_qos(ros::LockstepQos::BestEffort))
        .unwrap();
    std::thread::sleep(Duration::from_millis(500)); // matching
    let header = || msg::Header { stamp: msg::Time::default(), frame_id: "world_ned".into() };
    let end = Instant::now() + how_long;
    let (mut lists, mut packets) = (0, 0);
    let mut last_step = None;
    while Instant::now() < end {
        let mut newest: Option<msg::AcousticPacket> = None;
        while let Ok(Some((m, _))) = watch.take() {
            if m.sender as usize == v && newest.as_ref().map_or(true, |n| m.step > n.step) {
                newest = Some(m);
            }
        }
        let Some(p) = newest else {
            std::thread::sleep(Duration::from_micros(200));
            continue;
        };
        if last_step == Some(p.step) {
            std::thread::sleep(Duration::from_micros(200));
            continue;
        }
        last_step = Some(p.step);
        let n = p.step + 1;
        for k in 0..4 {
            let mut d = msg::Delivery { weight: 1.0, packet: p.clone(), acceleration: [0.0; 5] };
            d.packet.sender = 0;
            let deliveries = match k {
                0 => {
                    d.packet.sender = 7;
                    vec![d]
                }
                1 => {
                    d.packet.eta = [f64::NAN; 5];
                    vec![d]
                }
                2 => vec![],
                _ => {
                    d.packet.eta = [1e300; 5];
                    vec![d]
                }
            };
            let m = msg::DeliveryList {
                header: header(),
                status: msg::DeliveryList::STATUS_GO,
                receiver: v as u32,
                step: n,
                topology: 0,
                delay: 0.0,
                deliveries,
                reason: String::new(),
                absent: vec![],
                resume: vec![],
            };
            lists += rx.publish(m).is_ok() as usize;
        }
        let mut jump = p.clone();
        jump.step = n;
        jump.eta[0] += 5.0;
        let mut huge = p.clone();
        huge.step = n;
        huge.eta = [1e300; 5];
        huge.eta_dot = [1e300; 5];
        huge.eta_ddot = [1e300; 5];
        for m in [jump, huge] {
            packets += tx.publish(m).is_ok() as usize;
        }
    }
    (lists, packets)
}

/// The count after `kind` in the channel's "rejected N (not finite a, …)" summary.
pub fn rejected_count(log: &str, kind: &str) -> u64 {
    let line = log.lines().find(|l| l.starts_with("acoustic-channel: run complete")).expect("summary line");
    let at = line.find(&format!("{kind} ")).unwrap_or_else(|| panic!("{kind} in {line}"));
    line[at + kind.len() + 1..].chars().take_while(|c| c.is_ascii_digit()).collect::<String>().parse().unwrap()
}

/// Processes (pid, command line) whose command line mentions `path`, e.g. the nodes of a
/// run whose scenario or run folder is in a test's temporary folder; not this process.
pub fn processes_mentioning(path: &Path) -> Vec<(i32, String)> {
    let needle = path.display().to_string();
    let me = std::process::id() as i32;
    let mut found = Vec::new();
    for entry in std::fs::read_dir("/proc").into_iter().flatten().flatten() {
        let Some(pid) = entry.file_name().to_str().and_then(|s| s.parse::<i32>().ok()) else { continue };
        let Ok(raw) = std::fs::read(entry.path().join("cmdline")) else { continue };
        let cmdline = String::from_utf8_lossy(&raw).replace('\0', " ");
        if pid != me && cmdline.contains(&needle) {
            found.push((pid, cmdline.trim_end().to_string()));
        }
    }
    found
}

/// The pids of the running programs named `program` (the file name of argv[0]) whose
/// command line mentions `path`.
pub fn pids_of(program: &str, path: &Path) -> Vec<i32> {
    processes_mentioning(path)
        .into_iter()
        .filter(|(_, cmd)| {
            let argv0 = cmd.split(' ').next().unwrap_or("");
            Path::new(argv0).file_name().is_some_and(|n| n == program)
        })
        .map(|(pid, _)| pid)
        .collect()
}

/// Sends `signal` (libc::SIGKILL, …) to `pid`.
pub fn send_signal(pid: i32, signal: i32) {
    // SAFETY: kill(2) has no memory effects on this process.
    unsafe {
        libc::kill(pid, signal);
    }
}

/// How `formation-bag export`'s CSV compares with the in-process run's (see
/// [`assert_export_equals_in_process`]).
#[derive(Debug)]
pub struct ExportMatch {
    pub rows: usize,
    /// Largest |Δ| of θ, ψ (rad), through the quaternion and back.
    pub worst_angle: f64,
    /// Largest |Δ| / max(1, |x|) of η̇ and η̈ (recomputed from η and ν with the model).
    pub worst_rate: f64,
}

/// The bound on θ, ψ after quaternion → Euler (docs/distributed.md, Recording).
pub const EXPORT_ANGLE_BOUND: f64 = 1e-12;
/// The bound on η̇, η̈ (relative, for |x| > 1), recomputed from the exported θ, ψ.
pub const EXPORT_RATE_BOUND: f64 = 1e-12;

/// `formation-bag export`'s CSV in `exported` (DIR/<controller>/auvN.csv) reproduces
/// `formation::sim::run` of the scenario: every row, and bit for bit (as text) every
/// column the messages carry as the same f64 — t, x, y, z, ν, U, the inputs, the flags,
/// topology, delay and the formation error (from positions only); θ, ψ to
/// [`EXPORT_ANGLE_BOUND`] rad (the odometry carries a quaternion), η̇ and η̈ to
/// [`EXPORT_RATE_BOUND`] relative (recomputed from them).
pub fn assert_export_equals_in_process(scenario: &Path, exported: &Path) -> ExportMatch {
    let s = formation::files::load_scenario(scenario).unwrap();
    let kind = s.run.controllers[0];
    let out = formation::sim::run(&s, kind, |_, _| {});
    let mut m = ExportMatch { rows: 0, worst_angle: 0.0, worst_rate: 0.0 };
    for v in 0..s.vehicles() {
        let mut reference = Vec::new();
        let errors = if v == 0 { None } else { Some(out.errors[v - 1].as_slice()) };
        formation::record::write_vehicle_csv(&mut reference, &out.records[v], &out.channel, errors).unwrap();
        let reference = String::from_utf8(reference).unwrap();
        let got = std::fs::read_to_string(exported.join(format!("auv{v}.csv"))).unwrap();
        let (want, got): (Vec<&str>, Vec<&str>) = (reference.lines().collect(), got.lines().collect());
        assert_eq!(got[0], want[0], "auv{v}: header");
        assert_eq!(got.len(), want.len(), "auv{v}: rows (every recorded step)");
        for (k, (a, b)) in got.iter().zip(&want).enumerate().skip(1) {
            let (a, b): (Vec<&str>, Vec<&str>) = (a.split(',').collect(), b.split(',').collect());
            assert_eq!(a.len(), b.len(), "auv{v} row {k}: width");
            for c in 0..a.len() {
                match c {
                    4 | 5 => {
                        let d = (a[c].parse::<f64>().unwrap() - b[c].parse::<f64>().unwrap()).abs();
                        assert!(d <= EXPORT_ANGLE_BOUND, "auv{v} row {k} column {c}: θ/ψ off by {d:e} rad");
                        m.worst_angle = m.worst_angle.max(d);
                    }
                    6..=15 => {
                        let (x, y) = (a[c].parse::<f64>().unwrap(), b[c].parse::<f64>().unwrap());
                        let d = (x - y).abs() / y.abs().max(1.0);
                        assert!(d <= EXPORT_RATE_BOUND, "auv{v} row {k} column {c}: η̇/η̈ off by {d:e} (relative)");
                        m.worst_rate = m.worst_rate.max(d);
                    }
                    _ => assert_eq!(a[c], b[c], "auv{v} row {k} column {c}: not bit for bit"),
                }
            }
        }
        m.rows += want.len() - 1;
    }
    eprintln!(
        "export of {} equals the in-process run: {} rows; θ, ψ within {:e} rad, η̇, η̈ within {:e} (relative); the rest bit for bit",
        scenario.display(),
        m.rows,
        m.worst_angle,
        m.worst_rate
    );
    m
}
