//! ROS 2 plumbing shared by the nodes: context on an explicit domain, QoS profiles,
//! typed topics, the spinner thread (parameter services, discovery), read-only
//! parameters and the yield-then-block waiter. Nothing here knows the formation.

use crate::msg::RosMessage;
use anyhow::{Context as _, Result};
use ros2_client::{
    qos::{Durability, History, WhenFull},
    Context, ContextOptions, Name, Node, NodeName, NodeOptions, ParameterValue, Publisher, QosProfile, Subscription,
};

pub mod links;
pub mod params;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// The DDS domain: `--domain` if given, else `ROS_DOMAIN_ID`, else 0. (ros2-client does
/// not read the environment itself.) Err is a usage error (exit 2) naming the flag or
/// the variable.
pub fn domain_id(arg: Option<u16>) -> std::result::Result<u16, String> {
    const RANGE: &str = "DDS maps domains 0..=232 to UDP ports; give 0 to 232";
    match arg {
        Some(d) if d > 232 => Err(format!("--domain {d} is out of range: {RANGE}")),
        Some(d) => Ok(d),
        None => match std::env::var("ROS_DOMAIN_ID") {
            Ok(s) if !s.trim().is_empty() => match s.trim().parse::<u16>() {
                Ok(d) if d <= 232 => Ok(d),
                Ok(d) => Err(format!("ROS_DOMAIN_ID={d} is out of range: {RANGE} (or pass --domain)")),
                Err(_) => Err(format!("ROS_DOMAIN_ID={s:?} is not a domain id: {RANGE} (or pass --domain)")),
            },
            Err(std::env::VarError::NotUnicode(_)) => {
                Err(format!("ROS_DOMAIN_ID is not text: {RANGE} (or pass --domain)"))
            }
            _ => Ok(0),
        },
    }
}

/// Reliability of the lockstep topics (/auvN/acoustic/{tx,rx} and the batch topics),
/// `--lockstep-qos`: every node of a run must be given the same (a reliable reader does
/// not match a best-effort writer, and a mixed run would not be the reliable one it
/// claims; docs/distributed.md, "Lockstep QoS").
///
/// BestEffort by default: the step protocol resends on a timeout and its messages are
/// idempotent (see `lockstep`), so a lost sample (about 1 in 10⁵) costs one resend
/// interval, and BestEffort needs about 30 % less CPU per step than Reliable (no
/// heartbeats and acknowledgements), which is what bounds the lockstep on two cores.
#[derive(clap::ValueEnum, Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum LockstepQos {
    #[default]
    BestEffort,
    Reliable,
}

impl LockstepQos {
    /// Whether the lockstep writers offer Reliable (what a recorder reads them with).
    pub fn is_reliable(self) -> bool {
        self == LockstepQos::Reliable
    }
}

/// QoS of the lockstep topics, of the given reliability. The depth covers a few resends
/// in flight; the protocol never has more than one step outstanding.
pub fn lockstep_qos(reliability: LockstepQos) -> QosProfile {
    let base =
        QosProfile::subscription_default().durability(Durability::Volatile).history(History::KeepLast { depth: 32 });
    match reliability {
        LockstepQos::Reliable => base.reliability_reliable(WhenFull::DEFAULT),
        LockstepQos::BestEffort => base.reliability_best_effort(),
    }
}

/// The lockstep QoS for a reader of /formation/acoustic/tx_batch: every vehicle process
/// writes there, and a keyless topic's keep-last depth is shared by all its writers, so
/// the depth grows with the formation (at least two samples per vehicle, as if each had
/// its own topic's resends in flight).
pub fn batch_reader_qos(reliability: LockstepQos, vehicles: usize) -> QosProfile {
    lockstep_qos(reliability).history(History::KeepLast { depth: (2 * vehicles).max(32) })
}

/// The longest yield phase `--spin-us` takes (1 s): longer only burns the cores.
pub const MAX_SPIN_US: u64 = 1_000_000;

/// `--lockstep-qos` and `--spin-us`, flattened into the arguments of every node on the
/// lockstep topics or waiting like them: auv-node, acoustic-channel, lockstep-floor, and
/// formation-recorder (which reads the lockstep topics with the offer it is told).
/// Global: lockstep-floor takes them before or after its subcommand.
#[derive(clap::Args, Debug, Clone, Copy)]
pub struct LockstepArgs {
    /// Reliability of the lockstep topics; every node of a run alike (docs/distributed.md,
    /// "Lockstep QoS"). best-effort needs about 30 % less CPU per step; a lost sample
    /// costs one resend interval.
    #[arg(long, global = true, value_enum, value_name = "QOS", default_value_t = LockstepQos::BestEffort)]
    pub lockstep_qos: LockstepQos,
    /// How long (µs) a waiting node yields its thread after the last message before it
    /// blocks on the sockets (`Waiter`): a message that comes sooner is taken with no
    /// wake-up latency. 0 blocks at once. For experiments; 0 to 1000000.
    #[arg(long, global = true, value_name = "MICROSECONDS", default_value_t = DEFAULT_SPIN_US, allow_negative_numbers = true,
          value_parser = clap::value_parser!(u64).range(0..=MAX_SPIN_US))]
    pub spin_us: u64,
}

impl LockstepArgs {
    /// The waiter of the lockstep loop.
    pub fn waiter(&self) -> WaiterConfig {
        WaiterConfig { spin: Duration::from_micros(self.spin_us) }
    }
}

impl Default for LockstepArgs {
    fn default() -> Self {
        Self { lockstep_qos: LockstepQos::default(), spin_us: DEFAULT_SPIN_US }
    }
}

/// "Latched": reliable, transient-local, depth 1 — late joiners get the last sample.
pub fn latched_qos() -> QosProfile {
    QosProfile::subscription_default()
        .reliability_reliable(WhenFull::DEFAULT)
        .durability(Durability::TransientLocal)
        .history(History::KeepLast { depth: 1 })
}

/// Telemetry (odometry, wrench, actuators, link statistics): reliable so default rclpy
/// subscribers match, and a full send window drops instead of blocking the lockstep.
/// Keep-last [`TELEMETRY_DEPTH`]: a reliable reader that lags by more than the writer's
/// history needs samples the writer no longer has, and with depth 10 such readers (the
/// recorder, an rclpy harness) were seen to stop receiving for the rest of the run
/// (RustDDS's handling of unavailable samples; docs/distributed.md, known limits). 2000
/// samples are 5 s of lag at the unpaced 400 steps/s, a few MB per process.
/// Transient local: a reader that matches a writer late (the recorder, whose discovery
/// of a writer does not mean the writer has matched it yet) still gets the samples in the
/// writer's history; readers asking for volatile match as before.
pub fn telemetry_qos() -> QosProfile {
    QosProfile::subscription_default()
        .reliability_reliable(WhenFull::Fail)
        .durability(Durability::TransientLocal)
        .history(History::KeepLast { depth: TELEMETRY_DEPTH })
}

/// /formation/recorder/stored: reliable and latched (keep-last 1), so a channel that
/// starts after the recorder said it is ready still hears it.
pub fn recorder_stored_qos() -> QosProfile {
    latched_qos()
}

/// How many steps the run may lead the recorder by when it waits for it
/// (`acoustic-channel --recorder-window`): well inside the telemetry writers' history
/// ([`TELEMETRY_DEPTH`]), so that the recorder never needs a sample a writer dropped.
pub const RECORDER_WINDOW: u64 = 200;

/// History depth of the telemetry writers (see [`telemetry_qos`]).
pub const TELEMETRY_DEPTH: usize = 2000;

/// /clock: best-effort, keep-last 1, like rclpy's own time source subscription.
pub fn clock_qos() -> QosProfile {
    QosProfile::subscription_default().reliability_best_effort().history(History::KeepLast { depth: 1 })
}

/// A node on its own context, with read-only parameters served over the standard
/// `rcl_interfaces` services by a thread of its own.
///
/// The crate's `Spinner` is not used: besides the parameter services it subscribes
/// `/clock` as `builtin_interfaces/msg/Time` (a known defect), which puts a second type
/// on `/clock` in the ROS graph. The nodes need none of its other work (sim time,
/// match bookkeeping), so [`params`] serves the parameters instead.
pub struct RosNode {
    pub node: Node,
    pub name: String,
    parameters: params::Store,
}

impl RosNode {
    /// `namespace` like "/auv3" or "/", `name` like "auv_node". Without DDS Security.
    pub fn new(domain: u16, namespace: &str, name: &str, parameters: &[(&str, ParameterValue)]) -> Result<Self> {
        Self::new_secured(None, domain, namespace, name, parameters)
    }

    /// As [`RosNode::new`]; with `keystore`, the participant uses DDS Security with the
    /// enclave `KEYSTORE/enclaves/<fully qualified node name>` (docs/security.md).
    pub fn new_secured(
        keystore: Option<&Path>,
        domain: u16,
        namespace: &str,
        name: &str,
        parameters: &[(&str, ParameterValue)],
    ) -> Result<Self> {
        let context = participant(keystore, domain, &full_name(namespace, name))?;
        Self::on_context(&context, true, namespace, name, parameters)
    }

    /// A node on an existing participant: several nodes of one process (composition)
    /// share one DDS participant. `announce`: this node re-announces the participant's
    /// nodes and drains its status events (one node per participant should).
    pub fn on_context(
        context: &Context,
        announce: bool,
        namespace: &str,
        name: &str,
        parameters: &[(&str, ParameterValue)],
    ) -> Result<Self> {
        let full = full_name(namespace, name);
        let options = NodeOptions::new().enable_rosout(true).start_parameter_services(false);
        let mut node = context
            .new_node(
                NodeName::new(namespace, name).with_context(|| format!("bad node name {namespace}/{name}"))?,
                options,
            )
            .with_context(|| format!("cannot create node {namespace}/{name}"))?;
        let mut declared: Vec<(String, ParameterValue)> =
            parameters.iter().map(|(k, v)| (k.to_string(), v.clone())).collect();
        declared.push(("use_sim_time".into(), ParameterValue::Boolean(false)));
        let store = params::Store::new(declared);
        let announcer = announce.then(|| params::Announcer::new(context, &mut node));
        params::serve(&mut node, &full, store.clone(), announcer)?;
        Ok(Self { node, name: full, parameters: store })
    }

    /// Sets one of the node's own (read-only) parameters.
    pub fn set_parameter(&self, name: &str, value: ParameterValue) {
        self.parameters.set(name, value);
    }

    fn topic<M: RosMessage>(&mut self, topic: &str, qos: &QosProfile) -> Result<ros2_client::dds::rustdds::Topic> {
        let (ns, base) = split_topic(topic);
        let name = Name::new(ns, base).with_context(|| format!("bad topic name {topic}"))?;
        self.node.create_topic(&name, M::type_name(), qos).with_context(|| format!("cannot create topic {topic}"))
    }

    pub fn publisher<M: RosMessage>(&mut self, topic: &str, qos: QosProfile) -> Result<Publisher<M>> {
        let t = self.topic::<M>(topic, &qos)?;
        self.node.create_publisher(&t, Some(qos)).with_context(|| format!("cannot publish on {topic}"))
    }

    pub fn subscription<M: RosMessage + 'static>(&mut self, topic: &str, qos: QosProfile) -> Result<Subscription<M>> {
        let t = self.topic::<M>(topic, &qos)?;
        self.node.create_subscription(&t, Some(qos)).with_context(|| format!("cannot subscribe to {topic}"))
    }
}

/// `--keystore DIR`, flattened into each node's arguments.
#[derive(clap::Args, Debug, Clone, Default)]
pub struct SecurityArgs {
    /// DDS Security keystore made by scripts/make-keystore.sh: the node authenticates as
    /// the enclave DIR/enclaves/<node name>, and only the nodes the keystore grants a
    /// command topic may write it (docs/security.md). Without it: no DDS Security.
    #[arg(long, value_name = "DIR")]
    pub keystore: Option<PathBuf>,
}

impl SecurityArgs {
    pub fn keystore(&self) -> Option<&Path> {
        self.keystore.as_deref()
    }
}

/// "/auv3" + "auv_node" → "/auv3/auv_node".
fn full_name(namespace: &str, name: &str) -> String {
    if namespace == "/" {
        format!("/{name}")
    } else {
        format!("{namespace}/{name}")
    }
}

/// One DDS participant on `domain`; with `keystore`, secured as the enclave of node
/// `enclave_node` ("/auv1/auv_node"): DDS Security gives a participant one identity.
pub fn participant(keystore: Option<&Path>, domain: u16, enclave_node: &str) -> Result<Context> {
    match keystore {
        None => Context::with_options(ContextOptions::new().domain_id(domain))
            .with_context(|| format!("cannot create the DDS participant on domain {domain}")),
        Some(keystore) => secured_context(keystore, &enclave_dir(keystore, enclave_node)?, domain),
    }
}

/// The files RustDDS reads from an enclave (`with_ros_default_names`).
const ENCLAVE_FILES: [&str; 7] = [
    "identity_ca.cert.pem",
    "cert.pem",
    "key.pem",
    "permissions_ca.cert.pem",
    "governance.p7s",
    "permissions.p7s",
    "permissions.xml",
];

/// The enclave of node `full` ("/auv1/auv_node") in `keystore`, checked for its files.
fn enclave_dir(keystore: &Path, full: &str) -> Result<PathBuf> {
    let fix = format!("make the keystore with scripts/make-keystore.sh {} --followers N", keystore.display());
    if !keystore.join("enclaves").is_dir() {
        return Err(crate::Usage(format!(
            "--keystore {}: not a keystore (no enclaves/ directory); {fix}",
            keystore.display()
        ))
        .into());
    }
    let dir = keystore.join("enclaves").join(full.trim_start_matches('/'));
    let missing: Vec<&str> = ENCLAVE_FILES.iter().copied().filter(|f| !dir.join(f).is_file()).collect();
    if !missing.is_empty() {
        return Err(crate::Usage(format!(
            "--keystore {}: enclave {} of node {full} lacks {}; {fix} (for a vehicle, N ≥ its id)",
            keystore.display(),
            dir.display(),
            missing.join(", ")
        ))
        .into());
    }
    Ok(dir)
}

#[cfg(feature = "security")]
fn secured_context(keystore: &Path, dir: &Path, domain: u16) -> Result<Context> {
    // RustDDS reads only unencrypted keys (make-keystore.sh writes them so): no password.
    Context::with_options(ContextOptions::new().domain_id(domain).enable_security(dir, String::new())).map_err(|e| {
        crate::Usage(format!(
            "--keystore {}: DDS Security refused enclave {} ({}); remake it with scripts/make-keystore.sh {} --followers N",
            keystore.display(),
            dir.display(),
            format!("{e}").replace('\n', " "),
            keystore.display()
        ))
        .into()
    })
}

#[cfg(not(feature = "security"))]
fn secured_context(keystore: &Path, _dir: &Path, _domain: u16) -> Result<Context> {
    Err(crate::Usage(format!(
        "--keystore {}: this build has no DDS Security; build formation-nodes with its default feature `security`",
        keystore.display()
    ))
    .into())
}

/// "/auv3/acoustic/tx" → ("/auv3/acoustic", "tx").
fn split_topic(topic: &str) -> (&str, &str) {
    match topic.rfind('/') {
        Some(0) => ("/", &topic[1..]),
        Some(i) => (&topic[..i], &topic[i + 1..]),
        None => ("/", topic),
    }
}

/// Publishes, logging (not failing) when the middleware refuses: telemetry must never
/// stop the run. Returns whether it went out.
pub fn publish<M: RosMessage>(p: &Publisher<M>, m: M) -> bool {
    p.publish(m).is_ok()
}

/// One log line on stderr: "[  12.345] /auv3/auv_node: message" (seconds since start).
pub fn log(node: &str, message: &str) {
    let t = START.get_or_init(Instant::now).elapsed().as_secs_f64();
    eprintln!("[{t:9.3}] {node}: {message}");
}

static START: std::sync::OnceLock<Instant> = std::sync::OnceLock::new();

/// The yield phase of a [`Waiter`] by default (µs; `--spin-us`).
pub const DEFAULT_SPIN_US: u64 = 200;

/// How a [`Waiter`] waits: `spin`, the time it yields the thread after the last
/// progress before it blocks on the subscriptions (`--spin-us`, [`LockstepArgs`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct WaiterConfig {
    pub spin: Duration,
}

impl Default for WaiterConfig {
    fn default() -> Self {
        Self { spin: Duration::from_micros(DEFAULT_SPIN_US) }
    }
}

/// Waiting without burning the cores: after the last progress, yield the thread for up
/// to `spin` (a message that comes soon is taken with no wake-up latency), then block
/// on the subscriptions' mio readiness with a timeout. A busy loop without yielding
/// starves RustDDS's own threads when six processes share two cores.
pub struct Waiter {
    poll: rustdds_mio::Poll,
    events: rustdds_mio::Events,
    idle_since: Instant,
    spin: Duration,
}

use ros2_client::dds::rustdds::mio1 as rustdds_mio;

impl Waiter {
    /// A waiter with the default yield phase ([`DEFAULT_SPIN_US`]): the start-up waits
    /// (certified gains), where a wake-up's latency does not matter.
    pub fn new() -> Result<Self> {
        Self::with(WaiterConfig::default())
    }

    /// A waiter of the given config (the lockstep loops: [`LockstepArgs::waiter`]).
    pub fn with(config: WaiterConfig) -> Result<Self> {
        Ok(Self {
            poll: rustdds_mio::Poll::new().context("cannot create a mio poll")?,
            events: rustdds_mio::Events::with_capacity(16),
            idle_since: Instant::now(),
            spin: config.spin,
        })
    }

    pub fn register<M: serde::de::DeserializeOwned + 'static>(
        &mut self,
        s: &mut Subscription<M>,
        token: usize,
    ) -> Result<()> {
        self.poll
            .registry()
            .register(s, rustdds_mio::Token(token), rustdds_mio::Interest::READABLE)
            .context("cannot register a subscription for polling")
    }

    /// Call when something was taken: the next wait starts yielding again.
    pub fn progress(&mut self) {
        self.idle_since = Instant::now();
    }

    /// Waits a little, at most until `deadline`; the caller then takes what arrived.
    pub fn idle(&mut self, deadline: Instant) {
        let now = Instant::now();
        if now.duration_since(self.idle_since) < self.spin {
            std::thread::yield_now();
            return;
        }
        let timeout = deadline.saturating_duration_since(now).min(Duration::from_millis(20));
        let _ = self.poll.poll(&mut self.events, Some(timeout));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn topics_split_into_namespace_and_base() {
        assert_eq!(split_topic("/auv3/acoustic/tx"), ("/auv3/acoustic", "tx"));
        assert_eq!(split_topic("/clock"), ("/", "clock"));
    }

    #[test]
    fn domain_argument_wins_and_is_checked() {
        assert_eq!(domain_id(Some(7)).unwrap(), 7);
        assert!(domain_id(Some(300)).is_err());
    }
}
