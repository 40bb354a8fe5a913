//! formation-live: watch a running formation live (docs/live.md). Subscribes to every
//! vehicle's odometry (best effort: it never holds a publisher back) and to the latched
//! topology, and serves the 3-D scene, the frame transforms and the plottable metrics
//! over the Foxglove WebSocket protocol, with a built-in top-view page at
//! `http://HOST:PORT/` on the same port. Frames are composed at most `--display-rate`
//! times per second of wall time, whatever the simulation speed; it publishes nothing on
//! DDS. Runs until SIGINT/SIGTERM.

use anyhow::Result;
use clap::Parser;
use formation_nodes::live::{self, scene};
use formation_nodes::msg;
use formation_nodes::ros::{self, log, RosNode};
use formation_nodes::{exit, names};
use ros2_client::qos::{Durability, History};
use ros2_client::{ParameterValue, QosProfile};
use std::net::{IpAddr, SocketAddr};
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

const NODE: &str = "formation_live";

#[derive(Parser, Debug)]
#[command(version, about = "Serve a running formation to Foxglove (WebSocket) and a built-in page")]
struct Args {
    /// Scenario the formation runs (vehicles, offsets, topologies, delay).
    #[arg(long)]
    scenario: PathBuf,
    /// DDS domain (default: ROS_DOMAIN_ID, else 0).
    #[arg(long, allow_negative_numbers = true)]
    domain: Option<u16>,
    /// TCP port of the Foxglove WebSocket and the page (0: any free port, logged).
    #[arg(long, default_value_t = 8765, allow_negative_numbers = true)]
    port: u16,
    /// Address to listen on; the default serves this machine only. 0.0.0.0 serves
    /// every interface (anyone who can reach it sees the run).
    #[arg(long, default_value = "127.0.0.1")]
    bind: IpAddr,
    /// Frames per second of wall time sent to viewers (0.1..=60).
    #[arg(long, default_value_t = 20.0, value_parser = display_rate, allow_negative_numbers = true)]
    display_rate: f64,
    /// Trail: one point per this many seconds of simulation time (> 0).
    #[arg(long, default_value_t = 1.0, value_parser = trail_spacing, allow_negative_numbers = true)]
    trail_spacing: f64,
    /// Trail: at most this many points per vehicle (1..=100000).
    #[arg(long, default_value_t = 300, value_parser = clap::value_parser!(u32).range(1..=100_000), allow_negative_numbers = true)]
    trail_points: u32,
    #[command(flatten)]
    security: formation_nodes::ros::SecurityArgs,
    #[command(flatten)]
    launcher: formation_nodes::supervision::LauncherArgs,
}

fn display_rate(text: &str) -> Result<f64, String> {
    match text.trim().parse::<f64>() {
        Ok(x) if x.is_finite() && (0.1..=60.0).contains(&x) => Ok(x),
        _ => Err(format!("{text:?} is not a display rate: give frames per second from 0.1 to 60")),
    }
}

fn trail_spacing(text: &str) -> Result<f64, String> {
    match text.trim().parse::<f64>() {
        Ok(x) if x.is_finite() && x > 0.0 && x <= 1e6 => Ok(x),
        _ => Err(format!("{text:?} is not a trail spacing: give seconds > 0 (at most 1e6)")),
    }
}

static STOP: AtomicBool = AtomicBool::new(false);

extern "C" fn on_signal(_: libc::c_int) {
    STOP.store(true, Ordering::SeqCst);
}

fn main() -> ExitCode {
    // A viewer that closes its socket must not kill the node with SIGPIPE.
    // SAFETY: setting a signal's disposition before any thread exists.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_IGN);
    }
    let me = format!("/{NODE}");
    let args = match Args::try_parse() {
        Ok(a) => a,
        Err(e) if e.use_stderr() => {
            // One line, as every node: clap's first line names the flag and the value.
            let text = e.to_string();
            eprintln!("{}", text.lines().next().unwrap_or("error: bad arguments"));
            return ExitCode::from(exit::BAD_INPUT);
        }
        Err(e) => {
            let _ = e.print();
            return ExitCode::SUCCESS;
        }
    };
    if let Err(e) = args.launcher.arm({
        let me = me.clone();
        move |m: &str| log(&me, m)
    }) {
        log(&me, &format!("error: {e}"));
        return ExitCode::from(exit::BAD_INPUT);
    }
    match run(args, &me) {
        Ok(code) => ExitCode::from(code),
        Err(e) => {
            log(&me, &format!("error: {e:#}"));
            ExitCode::from(exit::of_error(&e))
        }
    }
}

/// Odometry is read best effort (a best-effort reader never makes a reliable writer
/// wait or resend), keeping enough samples between two display frames that the newest
/// common step of all vehicles is there.
fn odometry_qos() -> QosProfile {
    QosProfile::subscription_default()
        .reliability_best_effort()
        .durability(Durability::Volatile)
        .history(History::KeepLast { depth: 64 })
}

fn run(args: Args, me: &str) -> Result<u8> {
    let scenario = match formation_nodes::load_scenario(&args.scenario) {
        Ok(s) => s,
        Err(e) => {
            log(me, &format!("error: {e}"));
            return Ok(exit::BAD_INPUT);
        }
    };
    let domain = match ros::domain_id(args.domain) {
        Ok(d) => d,
        Err(e) => {
            log(me, &format!("error: {e}"));
            return Ok(exit::BAD_INPUT);
        }
    };
    let server = match start_server(&args, me) {
        Ok(server) => server,
        Err(code) => return Ok(code),
    };
    let vehicles = scenario.vehicles();
    let mut node = RosNode::new_secured(
        args.security.keystore(),
        domain,
        "/",
        NODE,
        &[
            ("scenario", ParameterValue::String(args.scenario.display().to_string())),
            ("port", ParameterValue::Integer(server.local_addr().port() as i64)),
            ("display_rate", ParameterValue::Double(args.display_rate)),
        ],
    )?;
    let mut inputs = Inputs::subscribe(&mut node, &scenario)?;

    // SAFETY: the handler only stores to an atomic, which is async-signal-safe.
    unsafe {
        libc::signal(libc::SIGINT, on_signal as *const () as libc::sighandler_t);
        libc::signal(libc::SIGTERM, on_signal as *const () as libc::sighandler_t);
    }
    let port = server.local_addr().port();
    let host = if args.bind.is_unspecified() { "localhost".to_string() } else { args.bind.to_string() };
    log(
        me,
        &format!(
            "serving {vehicles} vehicles on port {port}: Foxglove → open connection ws://{host}:{port}, page → http://{host}:{port}/ ({} frames/s)",
            args.display_rate
        ),
    );

    let style = scene::Style { trail_spacing: args.trail_spacing, trail_points: args.trail_points as usize };
    let mut state = scene::LiveState::for_scenario(&scenario, style);
    let start = Instant::now();
    let frames = draw_until_stopped(&mut inputs, &mut state, &server, args.display_rate, me);
    server.shutdown(Duration::from_millis(500));
    log_stopped(me, &state, frames, start, inputs.undecodable);
    Ok(0)
}

/// Takes what arrives and sends a frame when the scene changed and the throttle lets
/// it (`--display-rate`), until SIGINT/SIGTERM. Returns the frames sent.
fn draw_until_stopped(
    inputs: &mut Inputs,
    state: &mut scene::LiveState,
    server: &live::server::Server,
    display_rate: f64,
    me: &str,
) -> u64 {
    let mut throttle = scene::Throttle::new(display_rate);
    let start = Instant::now();
    let mut changed = false;
    let mut frames: u64 = 0;
    while !STOP.load(Ordering::SeqCst) {
        changed |= inputs.take(state, me);
        let now = start.elapsed().as_secs_f64();
        if changed && throttle.due(now) {
            let frame = live::frame(state);
            frames += !frame.is_empty() as u64;
            for (channel, t, payload) in frame {
                server.publish(channel, t, payload);
            }
            changed = false;
        }
        let wait = if changed { throttle.wait(now) } else { 1.0 / display_rate };
        std::thread::sleep(Duration::from_secs_f64(wait.clamp(0.001, 0.05)));
    }
    frames
}

/// The last line: frames sent, CPU, what was refused or did not decode.
fn log_stopped(me: &str, state: &scene::LiveState, frames: u64, start: Instant, undecodable: u64) {
    let refused: Vec<String> = scene::Refused::ALL
        .iter()
        .filter(|r| state.refused[r.index()] > 0)
        .map(|r| format!("{} {}", state.refused[r.index()], r.describe()))
        .collect();
    log(
        me,
        &format!(
            "stopped: {frames} frames sent in {:.1} s, {:.2} s of CPU; odometry refused: {}; undecodable samples: {undecodable}",
            start.elapsed().as_secs_f64(),
            formation_nodes::cpu_seconds(),
            if refused.is_empty() { "none".into() } else { refused.join(", ") },
        ),
    );
}

/// The page and WebSocket server on `--bind`:`--port`; Err(exit code) after one line
/// naming the flag when it cannot listen.
fn start_server(args: &Args, me: &str) -> std::result::Result<live::server::Server, u8> {
    let addr = SocketAddr::new(args.bind, args.port);
    let logger: Arc<dyn Fn(&str) + Send + Sync> = {
        let me = me.to_string();
        Arc::new(move |m: &str| log(&me, m))
    };
    match live::server::Server::start(addr, NODE, live::channels(), live::PAGE.to_string(), logger) {
        Ok(s) => Ok(s),
        Err(e) if e.kind() == std::io::ErrorKind::AddrInUse => {
            log(
                me,
                &format!(
                    "error: port {} on {} is in use (another formation-live or Foxglove bridge?); pick a free one with --port",
                    args.port, args.bind
                ),
            );
            Err(exit::BAD_INPUT)
        }
        Err(e) => {
            log(me, &format!("error: cannot listen on {addr}: {e}; give another --bind or --port"));
            Err(exit::BAD_INPUT)
        }
    }
}

/// What the live view reads: every vehicle's odometry and the topology, each checked
/// (`scene`) before it is drawn.
struct Inputs {
    odometry: Vec<ros2_client::Subscription<msg::Odometry>>,
    topology: ros2_client::Subscription<msg::TopologyState>,
    bounds: formation::validation::PhysicalBounds,
    period: f64,
    modes: u32,
    undecodable: u64,
    /// Whether a refusal of each kind is still to be logged (the first of each is).
    first_refusal: [bool; 6],
}

impl Inputs {
    /// Subscribes to the odometry of every vehicle of `scenario` and to the topology.
    fn subscribe(node: &mut RosNode, scenario: &formation::scenario::Scenario) -> Result<Self> {
        let mut odometry = Vec::new();
        for id in 0..scenario.vehicles() {
            odometry.push(node.subscription::<msg::Odometry>(&names::odometry(id), odometry_qos())?);
        }
        Ok(Inputs {
            odometry,
            topology: node.subscription::<msg::TopologyState>(names::TOPOLOGY, ros::latched_qos())?,
            bounds: formation::validation::PhysicalBounds::for_scenario(scenario),
            period: scenario.run.control_period,
            modes: scenario.topology.modes.len() as u32,
            undecodable: 0,
            first_refusal: [true; scene::Refused::ALL.len()],
        })
    }

    /// Takes everything that arrived into `state`; returns whether the scene changed.
    fn take(&mut self, state: &mut scene::LiveState, me: &str) -> bool {
        let vehicles = self.odometry.len();
        let mut changed = false;
        for (id, sub) in self.odometry.iter().enumerate() {
            loop {
                match sub.take() {
                    Ok(Some((m, _))) => match scene::pose_from_odometry(id, &m, vehicles, &self.bounds, self.period) {
                        Ok(p) => {
                            state.pose(id, p);
                            changed = true;
                        }
                        Err(why) => {
                            state.refuse(why);
                            if std::mem::take(&mut self.first_refusal[why.index()]) {
                                log(
                                    me,
                                    &format!("odometry of auv{id} not drawn: {} (first of its kind)", why.describe()),
                                );
                            }
                        }
                    },
                    Ok(None) => break,
                    Err(_) => self.undecodable += 1,
                }
            }
        }
        loop {
            match self.topology.take() {
                Ok(Some((m, _))) => match scene::TopologyView::from_msg(&m, vehicles, self.modes) {
                    Some(t) => {
                        state.topology(t);
                        changed = true;
                    }
                    None => log(me, "a topology message with links or a mode outside the formation: not drawn"),
                },
                Ok(None) => break,
                Err(_) => self.undecodable += 1,
            }
        }
        changed
    }
}
