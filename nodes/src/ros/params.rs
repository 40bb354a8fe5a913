//! The `rcl_interfaces` parameter services of a node (get, get types, set, set
//! atomically, list, describe), served from a thread of the node's process.
//!
//! The parameters report what the node uses (id, role, gains in use): the node sets
//! them, a remote set request is refused with a reason.

use anyhow::{Context as _, Result};
use ros2_client::parameters::{raw, ParameterDescriptor};
use ros2_client::rcl_interfaces::*;
use ros2_client::{Message, Name, Node, ParameterValue, QosProfile, Server, ServiceMapping, ServiceTypeName};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use ros2_client::dds::rustdds::mio1 as mio;

/// The node's parameters in declaration order, shared with the service thread.
#[derive(Clone)]
pub struct Store(Arc<Mutex<Vec<(String, ParameterValue)>>>);

impl Store {
    pub fn new(declared: Vec<(String, ParameterValue)>) -> Self {
        Self(Arc::new(Mutex::new(declared)))
    }

    pub fn set(&self, name: &str, value: ParameterValue) {
        let mut v = self.0.lock().unwrap_or_else(|e| e.into_inner());
        match v.iter_mut().find(|(n, _)| n == name) {
            Some(entry) => entry.1 = value,
            None => v.push((name.to_string(), value)),
        }
    }

    pub fn get(&self, name: &str) -> Option<ParameterValue> {
        self.0.lock().unwrap_or_else(|e| e.into_inner()).iter().find(|(n, _)| n == name).map(|(_, v)| v.clone())
    }

    fn names(&self) -> Vec<String> {
        self.0.lock().unwrap_or_else(|e| e.into_inner()).iter().map(|(n, _)| n.clone()).collect()
    }

    fn refuse(&self, name: &str) -> raw::SetParametersResult {
        let reason = if self.get(name).is_some() {
            format!("parameter {name} is read-only: it reports what this node uses")
        } else {
            format!("no parameter {name} on this node")
        };
        raw::SetParametersResult { successful: false, reason }
    }
}

fn server<Req: Message + Clone + 'static, Resp: Message + 'static>(
    node: &mut Node,
    full_name: &str,
    service: &str,
    type_name: &str,
) -> Result<Server<Req, Resp>> {
    // The QoS ros2-client's own parameter services use (matched by rclpy's clients).
    let qos = QosProfile::publisher_default().history(ros2_client::qos::History::KeepLast { depth: 1 });
    node.create_server(
        ServiceMapping::Enhanced,
        &Name::new(full_name, service).with_context(|| format!("bad service name {full_name}/{service}"))?,
        &ServiceTypeName::new("rcl_interfaces", type_name),
        qos.clone(),
        qos,
    )
    .with_context(|| format!("cannot create the service {full_name}/{service}"))
}

/// Announces this participant's nodes on `ros_discovery_info` again a few times after
/// start-up (intervals 0.5, 1, 2, 4, 8 s, then every 10 s, each plus a per-process
/// jitter of up to 0.7 s). ros2-client publishes that sample only when an entity is
/// created; a ROS participant that was already running when the formation started
/// (rclpy, Fast DDS) then listed all topics but only some of the nodes (1 to 6 of 7
/// missing, for good): its graph reader keeps one sample of that keyless topic, so
/// announcements of processes that start together overwrite each other. Spreading
/// repeats in time lets each one through.
pub struct Announcer {
    context: ros2_client::Context,
    writer: Option<ros2_client::Publisher<ros2_client::entities_info::ParticipantEntitiesInfo>>,
    next: std::time::Instant,
    interval: Duration,
    ticks: u64,
}

impl Announcer {
    pub fn new(context: &ros2_client::Context, node: &mut Node) -> Self {
        let qos = QosProfile::subscription_default()
            .reliability_reliable(ros2_client::qos::WhenFull::Fail)
            .durability(ros2_client::qos::Durability::TransientLocal)
            .history(ros2_client::qos::History::KeepLast { depth: 1 });
        let writer = context
            .create_topic(
                "ros_discovery_info".into(),
                ros2_client::MessageTypeName::new("rmw_dds_common", "ParticipantEntitiesInfo"),
                &qos,
            )
            .ok()
            .and_then(|t| node.create_publisher(&t, Some(qos)).ok());
        let mut a = Self {
            context: context.clone(),
            writer,
            next: std::time::Instant::now(),
            interval: Duration::from_millis(500),
            ticks: 0,
        };
        a.next += a.interval + a.jitter();
        a
    }

    /// 0–0.7 s, different per process and per repeat.
    fn jitter(&self) -> Duration {
        let x = (std::process::id() as u64).wrapping_mul(7919).wrapping_add(self.ticks.wrapping_mul(104_729));
        Duration::from_millis(x % 700)
    }

    /// Discards the participant's DDS status events (matches, losses). ros2-client's
    /// spinner would consume them; nobody here needs them, and unread they pile up in a
    /// 2048-deep channel whose every send also signals a waker.
    fn drain_status(&self) {
        use ros2_client::dds::rustdds::StatusEvented;
        let listener = self.context.domain_participant().status_listener();
        while listener.try_recv_status().is_some() {}
    }

    fn tick(&mut self) {
        self.drain_status();
        let now = std::time::Instant::now();
        if now < self.next {
            return;
        }

        if let Some(w) = &self.writer {
            let _ = w.publish(self.context.participant_entities_info());
        }
        self.ticks += 1;
        self.interval = (self.interval * 2).min(Duration::from_secs(10));
        self.next = now + self.interval + self.jitter();
    }
}

/// Creates the six services and answers them on a thread until the process ends;
/// `announcer`: the participant's re-announcements, if this node makes them.
pub fn serve(node: &mut Node, full_name: &str, store: Store, mut announcer: Option<Announcer>) -> Result<()> {
    let mut services = Services::create(node, full_name)?;
    let mut poll = mio::Poll::new().context("cannot create a mio poll")?;
    services.register(&poll)?;
    std::thread::Builder::new()
        .name("parameters".into())
        .spawn(move || {
            let mut events = mio::Events::with_capacity(8);
            loop {
                services.answer(&store);
                if let Some(a) = announcer.as_mut() {
                    a.tick();
                }
                let _ = poll.poll(&mut events, Some(Duration::from_millis(200)));
            }
        })
        .context("cannot start the parameter thread")?;
    Ok(())
}

/// The six `rcl_interfaces` parameter services of one node.
struct Services {
    get: Server<GetParametersRequest, GetParametersResponse>,
    types: Server<GetParameterTypesRequest, GetParameterTypesResponse>,
    set: Server<SetParametersRequest, SetParametersResponse>,
    atomic: Server<SetParametersRequest, SetParametersAtomicallyResponse>,
    list: Server<ListParametersRequest, ListParametersResponse>,
    describe: Server<DescribeParametersRequest, DescribeParametersResponse>,
}

impl Services {
    fn create(node: &mut Node, full_name: &str) -> Result<Self> {
        Ok(Services {
            get: server(node, full_name, "get_parameters", "GetParameters")?,
            types: server(node, full_name, "get_parameter_types", "GetParameterTypes")?,
            set: server(node, full_name, "set_parameters", "SetParameters")?,
            atomic: server(node, full_name, "set_parameters_atomically", "SetParametersAtomically")?,
            list: server(node, full_name, "list_parameters", "ListParameters")?,
            describe: server(node, full_name, "describe_parameters", "DescribeParameters")?,
        })
    }

    /// Registers every service with `poll` (token = its index).
    fn register(&mut self, poll: &mio::Poll) -> Result<()> {
        let Services { get, types, set, atomic, list, describe } = self;
        for (k, s) in [get as &mut dyn mio::event::Source, types, set, atomic, list, describe].into_iter().enumerate() {
            poll.registry()
                .register(s, mio::Token(k), mio::Interest::READABLE)
                .context("cannot poll a parameter service")?;
        }
        Ok(())
    }

    /// Answers every request waiting, from `store` (read-only: a set is refused).
    fn answer(&mut self, store: &Store) {
        while let Ok(Some((id, req))) = self.get.receive_request() {
            let values = req
                .names
                .iter()
                .map(|n| raw::ParameterValue::from(store.get(n).unwrap_or(ParameterValue::NotSet)))
                .collect();
            let _ = self.get.send_response(id, GetParametersResponse { values });
        }
        while let Ok(Some((id, req))) = self.types.receive_request() {
            let values = req
                .names
                .iter()
                .map(|n| ParameterValue::to_parameter_type_raw(&store.get(n).unwrap_or(ParameterValue::NotSet)))
                .collect();
            let _ = self.types.send_response(id, GetParameterTypesResponse { values });
        }
        while let Ok(Some((id, req))) = self.set.receive_request() {
            let results = req.parameter.iter().map(|p| store.refuse(&p.name)).collect();
            let _ = self.set.send_response(id, SetParametersResponse { results });
        }
        while let Ok(Some((id, req))) = self.atomic.receive_request() {
            let name = req.parameter.first().map(|p| p.name.clone()).unwrap_or_default();
            let _ = self.atomic.send_response(id, SetParametersAtomicallyResponse { result: store.refuse(&name) });
        }
        while let Ok(Some((id, req))) = self.list.receive_request() {
            let names = store
                .names()
                .into_iter()
                .filter(|n| {
                    req.prefixes.is_empty() || req.prefixes.iter().any(|p| n == p || n.starts_with(&format!("{p}.")))
                })
                .collect();
            let result = ListParametersResult { names, prefixes: vec![] };
            let _ = self.list.send_response(id, ListParametersResponse { result });
        }
        while let Ok(Some((id, req))) = self.describe.receive_request() {
            let values = req.names.iter().map(|n| describe(store, n)).collect();
            let _ = self.describe.send_response(id, DescribeParametersResponse { values });
        }
    }
}

/// The descriptor of parameter `n`: read-only, or unknown.
fn describe(store: &Store, n: &str) -> raw::ParameterDescriptor {
    match store.get(n) {
        Some(v) => {
            let mut d: raw::ParameterDescriptor = ParameterDescriptor::from_value(n, &v).into();
            d.read_only = true;
            d
        }
        None => ParameterDescriptor::unknown(n).into(),
    }
}
