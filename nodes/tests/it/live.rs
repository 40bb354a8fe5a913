//! formation-live (docs/live.md) against independent checks: a real WebSocket client
//! (tungstenite, client side) decodes the scene of a paced run and compares it with the
//! in-process run at each message's step; clients that never read or send garbage are
//! closed while another keeps receiving and the run stays bit-identical to in-process;
//! a port in use is one `error:` line and exit 2; Foxglove's official client and schemas
//! (tests/foxglove) validate every message of 30 s; the built-in page, opened in headless
//! Chromium during a paced run, draws every vehicle where the odometry says, and with the
//! default fit every vehicle and slot whole, clear of its legend.

use crate::support::*;
use formation_nodes::live::foxglove::{FrameTransforms, SceneUpdate};
use formation_nodes::live::scene::{Metrics, PALETTE};
use std::io::{Read, Write};
use std::net::TcpStream;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};
use tungstenite::client::IntoClientRequest;
use tungstenite::Message;

const LIVE: &str = env!("CARGO_BIN_EXE_formation-live");

/// formation-live on a free port (`--port 0`), killed on drop; its log in `dir/live.log`.
struct Live {
    child: Child,
    log: PathBuf,
    port: u16,
}

impl Live {
    fn start(dir: &Path, scenario: &Path, domain: u16) -> Live {
        let log = dir.join("live.log");
        let out = std::fs::File::create(&log).unwrap();
        let child = Command::new(LIVE)
            .args(["--scenario", &scenario.display().to_string(), "--port", "0"])
            .env("ROS_DOMAIN_ID", domain.to_string())
            .env("ROS_DISTRO", "kilted")
            .stdin(Stdio::null())
            .stdout(out.try_clone().unwrap())
            .stderr(out)
            .spawn()
            .unwrap();
        let deadline = Instant::now() + Duration::from_secs(30);
        let port = loop {
            let text = std::fs::read_to_string(&log).unwrap_or_default();
            if let Some(at) = text.find(" on port ") {
                let digits: String = text[at + 9..].chars().take_while(|c| c.is_ascii_digit()).collect();
                break digits.parse().unwrap();
            }
            assert!(Instant::now() < deadline, "formation-live did not start:\n{text}");
            std::thread::sleep(Duration::from_millis(20));
        };
        Live { child, log, port }
    }
    fn log(&self) -> String {
        std::fs::read_to_string(&self.log).unwrap_or_default()
    }
    fn wait_for_log(&self, needle: &str, secs: f64) {
        let deadline = Instant::now() + Duration::from_secs_f64(secs);
        while !self.log().contains(needle) {
            assert!(
                Instant::now() < deadline,
                "formation-live did not log {needle:?} within {secs} s:\n{}",
                self.log()
            );
            std::thread::sleep(Duration::from_millis(20));
        }
    }
}

impl Drop for Live {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

type Ws = tungstenite::WebSocket<TcpStream>;

/// A Foxglove WebSocket client: connects with the subprotocol, reads serverInfo and
/// advertise, subscribes to the topics given (subscription id = index + 1).
fn foxglove_client(port: u16, topics: &[&str]) -> (Ws, Vec<serde_json::Value>) {
    let stream = TcpStream::connect(("127.0.0.1", port)).unwrap();
    stream.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
    let mut req = format!("ws://127.0.0.1:{port}/").into_client_request().unwrap();
    req.headers_mut().insert("Sec-WebSocket-Protocol", "foxglove.websocket.v1".parse().unwrap());
    let (mut ws, resp) = tungstenite::client(req, stream).unwrap();
    assert_eq!(resp.headers().get("sec-websocket-protocol").unwrap(), "foxglove.websocket.v1");
    let text = |ws: &mut Ws| match ws.read().unwrap() {
        Message::Text(t) => serde_json::from_str::<serde_json::Value>(t.as_str()).unwrap(),
        m => panic!("expected a text message, got {m:?}"),
    };
    let info = text(&mut ws);
    assert_eq!(info["op"], "serverInfo");
    let adv = text(&mut ws);
    assert_eq!(adv["op"], "advertise");
    let channels = adv["channels"].as_array().unwrap().clone();
    let subs: Vec<serde_json::Value> = topics
        .iter()
        .enumerate()
        .map(|(k, t)| {
            let c = channels.iter().find(|c| c["topic"] == *t).unwrap_or_else(|| panic!("{t} advertised"));
            assert_eq!(c["encoding"], "json");
            assert_eq!(c["schemaEncoding"], "jsonschema");
            serde_json::json!({"id": k + 1, "channelId": c["id"]})
        })
        .collect();
    ws.send(Message::text(serde_json::json!({"op": "subscribe", "subscriptions": subs}).to_string())).unwrap();
    (ws, channels)
}

/// One decoded messageData frame.
struct Frame {
    subscription: u32,
    log_time: u64,
    payload: serde_json::Value,
    at: Instant,
}

fn decode_frame(b: &[u8]) -> (u32, u64, serde_json::Value) {
    assert_eq!(b[0], 0x01, "messageData opcode");
    let sub = u32::from_le_bytes(b[1..5].try_into().unwrap());
    let t = u64::from_le_bytes(b[5..13].try_into().unwrap());
    (sub, t, serde_json::from_slice(&b[13..]).unwrap())
}

/// Reads frames on a thread until `stop`; `latest` holds the newest log time (ns).
fn record(
    ws: Ws,
    stop: std::sync::Arc<std::sync::atomic::AtomicBool>,
    latest: std::sync::Arc<std::sync::atomic::AtomicU64>,
) -> std::thread::JoinHandle<Vec<Frame>> {
    record_until(ws, stop, latest, true)
}

/// As [`record`]; with `panic_on_reset` false a server that vanishes ends the recording.
fn record_until(
    mut ws: Ws,
    stop: std::sync::Arc<std::sync::atomic::AtomicBool>,
    latest: std::sync::Arc<std::sync::atomic::AtomicU64>,
    panic_on_reset: bool,
) -> std::thread::JoinHandle<Vec<Frame>> {
    ws.get_ref().set_read_timeout(Some(Duration::from_millis(200))).unwrap();
    std::thread::spawn(move || {
        let mut frames = Vec::new();
        while !stop.load(std::sync::atomic::Ordering::SeqCst) {
            match ws.read() {
                Ok(Message::Binary(b)) => {
                    let (subscription, log_time, payload) = decode_frame(&b);
                    latest.fetch_max(log_time, std::sync::atomic::Ordering::SeqCst);
                    frames.push(Frame { subscription, log_time, payload, at: Instant::now() });
                }
                Ok(_) => {}
                Err(tungstenite::Error::Io(e))
                    if matches!(e.kind(), std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut) => {}
                // The server's orderly close (formation-live stopped), or its end (killed).
                Err(tungstenite::Error::ConnectionClosed) => break,
                Err(tungstenite::Error::Protocol(tungstenite::error::ProtocolError::ResetWithoutClosingHandshake))
                    if !panic_on_reset =>
                {
                    break
                }
                Err(e) => panic!("the reading client lost its connection: {e}"),
            }
        }
        frames
    })
}

/// A client that upgrades and subscribes to the scene, then never reads again, with a
/// small receive buffer so that its socket fills within seconds.
fn stuck_client(port: u16) -> TcpStream {
    use std::os::fd::AsRawFd;
    let s = TcpStream::connect(("127.0.0.1", port)).unwrap();
    let small: libc::c_int = 16 * 1024;
    // SAFETY: setsockopt on a socket this test owns, with a value of the size given.
    unsafe {
        libc::setsockopt(
            s.as_raw_fd(),
            libc::SOL_SOCKET,
            libc::SO_RCVBUF,
            &small as *const libc::c_int as *const libc::c_void,
            std::mem::size_of::<libc::c_int>() as libc::socklen_t,
        );
    }
    let (mut ws, _) = foxglove_client_on(s, port);
    ws.send(Message::text(r#"{"op":"subscribe","subscriptions":[{"id":1,"channelId":1}]}"#)).unwrap();
    ws.into_inner()
}

fn foxglove_client_on(stream: TcpStream, port: u16) -> (Ws, tungstenite::handshake::client::Response) {
    let mut req = format!("ws://127.0.0.1:{port}/").into_client_request().unwrap();
    req.headers_mut().insert("Sec-WebSocket-Protocol", "foxglove.websocket.v1".parse().unwrap());
    tungstenite::client(req, stream).unwrap()
}

/// The in-process run of the scenario: every vehicle's records and the formation errors.
fn in_process(scenario: &Path) -> formation::sim::RunOutput {
    let s = formation::files::load_scenario(scenario).unwrap();
    formation::sim::run(&s, s.run.controllers[0], |_, _| {})
}

/// Index of step `n` in the in-process run's records (it keeps every
/// `record_every`-th step), if it is recorded.
fn recorded(reference: &formation::sim::RunOutput, n: usize) -> Option<usize> {
    reference.records[0].binary_search_by_key(&(n as u64), |r| r.step).ok()
}

/// The hull centre of the vehicle arrow of entity `auvN` (the arrow's tail is half a
/// hull behind it, along the body x axis of its quaternion).
fn arrow_centre(e: &formation_nodes::live::foxglove::SceneEntity) -> [f64; 3] {
    let a = &e.arrows[0];
    let q = a.pose.orientation;
    let f = [1.0 - 2.0 * (q.y * q.y + q.z * q.z), 2.0 * (q.x * q.y + q.w * q.z), 2.0 * (q.x * q.z - q.w * q.y)];
    let l = a.shaft_length + a.head_length;
    let p = a.pose.position;
    [p.x + f[0] * l / 2.0, p.y + f[1] * l / 2.0, p.z + f[2] * l / 2.0]
}

#[test]
fn scene_matches_the_odometry_and_bad_clients_do_not_disturb() {
    let _one = serial();
    let dir = TempDir::new("live");
    // 64 s of simulated time at 2× real time: about 32 s of wall time, for Foxglove's own
    // client to judge 30 s of it.
    let scenario = short_paper(&dir.path, "s.toml", 64.0, 2022);
    let d = domain(0);
    let live = Live::start(&dir.path, &scenario, d);
    let official = OfficialClient::start(&dir.path, live.port, 30);
    let f = Formation::start(&dir.path, &scenario, d, &Order::Normal, &["--rate", "2"]);

    let (ws, _) = foxglove_client(live.port, &["/live/scene", "/live/tf", "/live/metrics"]);
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let reader = record(ws, stop.clone(), Default::default());

    // The page over plain HTTP on the same port.
    let mut http = TcpStream::connect(("127.0.0.1", live.port)).unwrap();
    http.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
    http.write_all(b"GET / HTTP/1.1\r\nHost: localhost\r\n\r\n").unwrap();
    let mut page = String::new();
    http.read_to_string(&mut page).unwrap();
    assert!(page.starts_with("HTTP/1.1 200 OK"), "{}", &page[..page.len().min(200)]);
    assert!(page.contains("<canvas") && page.contains("foxglove.websocket.v1"));
    assert!(!page.contains("http://") && !page.contains("https://"), "the page loads nothing from elsewhere");

    // Garbage before any HTTP: closed, one log line.
    let mut junk = TcpStream::connect(("127.0.0.1", live.port)).unwrap();
    junk.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
    junk.write_all(&[0x16, 0x03, 0x01, 0x02, 0x00, 0x01, 0xfc, 0x03, 0x03, 0xff, 0x00, 0x9a]).unwrap();
    let mut rest = Vec::new();
    let _ = junk.read_to_end(&mut rest); // the server closes: EOF (or a reset)
    live.wait_for_log("sent bytes that are not an HTTP request; closed", 10.0);

    // Garbage over WebSocket: a status message naming it, then the close.
    let (mut bad, _) = foxglove_client(live.port, &["/live/scene"]);
    bad.send(Message::text("{\"op\": subscribe nonsense")).unwrap();
    let mut status = None;
    let deadline = Instant::now() + Duration::from_secs(10);
    while Instant::now() < deadline {
        match bad.read() {
            Ok(Message::Text(t)) => {
                let v: serde_json::Value = serde_json::from_str(t.as_str()).unwrap();
                if v["op"] == "status" {
                    status = Some(v);
                }
            }
            Ok(Message::Close(_)) | Err(_) => break,
            Ok(_) => {}
        }
    }
    let status = status.expect("a status message before the close");
    assert_eq!(status["level"], 2);
    assert!(status["message"].as_str().unwrap().contains("not JSON"), "{status}");
    live.wait_for_log("sent text that is not JSON", 10.0);

    // A well-formed op the server does not offer: a warning, and the client stays served.
    let (mut polite, _) = foxglove_client(live.port, &["/live/scene"]);
    polite.send(Message::text(r#"{"op":"getParameters","parameterNames":[],"id":"x"}"#)).unwrap();
    let (mut warned, mut served) = (false, false);
    let deadline = Instant::now() + Duration::from_secs(20);
    while !(warned && served) && Instant::now() < deadline {
        match polite.read().unwrap() {
            Message::Text(t) => {
                let v: serde_json::Value = serde_json::from_str(t.as_str()).unwrap();
                warned |= v["op"] == "status" && v["level"] == 1;
            }
            Message::Binary(b) => served |= warned && decode_frame(&b).0 == 1,
            _ => {}
        }
    }
    assert!(warned && served, "warned {warned}, then served {served}");
    drop(polite);

    // A client that never reads.
    let stuck = stuck_client(live.port);
    let stuck_at = Instant::now();

    let channel_log = f.expect_success(120.0);
    assert!(channel_log.contains("run complete"), "{channel_log}");
    std::thread::sleep(Duration::from_millis(500));
    stop.store(true, std::sync::atomic::Ordering::SeqCst);
    let frames = reader.join().unwrap();
    drop(stuck);

    // The formation is unaffected: the distributed run equals the in-process one.
    assert!(assert_equal_to_in_process(&scenario, &dir.path.join("run")), "bit for bit");
    let reference = in_process(&scenario);
    let s = formation::files::load_scenario(&scenario).unwrap();
    let v = s.vehicles();

    let scenes: Vec<(&Frame, SceneUpdate)> = frames
        .iter()
        .filter(|f| f.subscription == 1)
        .map(|f| (f, serde_json::from_value(f.payload.clone()).unwrap()))
        .collect();
    let full: Vec<&(&Frame, SceneUpdate)> =
        scenes.iter().filter(|(_, u)| u.entities.len() == 2 * v + (v - 1) + 1).collect();
    assert!(full.len() >= 50, "{} full scenes of {} (≈ 20 per second expected over ~32 s)", full.len(), scenes.len());
    let mut checked = 0;
    for (frame, update) in &full {
        let t = frame.log_time;
        for e in &update.entities {
            assert_eq!(e.timestamp.sec as u64 * 1_000_000_000 + e.timestamp.nsec as u64, t);
        }
        let step = (t as f64 * 1e-9 / s.run.control_period).round() as usize;
        let Some(k) = recorded(&reference, step) else { continue };
        for id in 0..v {
            let e = update.entities.iter().find(|e| e.id == format!("auv{id}")).unwrap();
            assert_eq!(e.frame_id, "world_ned");
            let r = &reference.records[id][k];
            assert_eq!(r.step as usize, step);
            let c = arrow_centre(e);
            for k in 0..3 {
                assert!((c[k] - r.eta[k]).abs() < 1e-9, "auv{id} step {step} axis {k}: {} vs {}", c[k], r.eta[k]);
            }
            // The quaternion is the odometry's: pitch and yaw come back.
            let q = e.arrows[0].pose.orientation;
            let m = formation_nodes::msg::Quaternion { x: q.x, y: q.y, z: q.z, w: q.w };
            let (theta, psi) = formation_nodes::convert::pitch_yaw(&m);
            assert!((theta - r.eta[3]).abs() < 1e-9 && (psi - r.eta[4]).abs() < 1e-9);
            if id > 0 {
                let slot = update.entities.iter().find(|e| e.id == format!("slot/auv{id}")).unwrap();
                let p = slot.cubes[0].pose.position;
                let l0 = &reference.records[0][k].eta;
                let want = [l0[0] + s.offsets[id][0], l0[1] + s.offsets[id][1], l0[2] + s.offsets[id][2]];
                assert!((p.x - want[0]).abs() < 1e-9 && (p.y - want[1]).abs() < 1e-9 && (p.z - want[2]).abs() < 1e-9);
            }
        }
        checked += 1;
    }
    assert!(checked >= 12, "{checked} scenes at recorded steps compared");
    // The metrics of the same instants: the formation errors of the in-process run.
    let metrics: Vec<Metrics> = frames
        .iter()
        .filter(|f| f.subscription == 3)
        .map(|f| serde_json::from_value(f.payload.clone()).unwrap())
        .collect();
    let mut compared = 0;
    for m in metrics.iter().filter(|m| m.formation_error.len() == v - 1) {
        let Some(k) = recorded(&reference, m.step as usize) else { continue };
        let step = m.step;
        for (i, e) in m.formation_error.iter().enumerate() {
            let want = reference.errors[i][k];
            assert!((e - want).abs() < 1e-9, "follower {} step {step}: {e} vs {want}", i + 1);
        }
        assert!(m.delay.is_finite() && m.delay >= 0.0 && m.links.len() == m.links.len());
        compared += 1;
    }
    assert!(compared >= 12, "{compared} metrics compared");
    // Transforms: world_ned → auvN/base_link_frd at the odometry pose.
    let tfs: Vec<FrameTransforms> = frames
        .iter()
        .filter(|f| f.subscription == 2)
        .map(|f| serde_json::from_value(f.payload.clone()).unwrap())
        .collect();
    let mut tf_checked = 0;
    for tf in tfs.iter().filter(|tf| tf.transforms.len() == v + 1) {
        let step = (tf.transforms[1].timestamp.ns() as f64 * 1e-9 / s.run.control_period).round() as usize;
        let Some(k) = recorded(&reference, step) else { continue };
        for id in 0..v {
            let t = tf.transforms.iter().find(|t| t.child_frame_id == format!("auv{id}/base_link_frd")).unwrap();
            assert_eq!(t.parent_frame_id, "world_ned");
            let eta = reference.records[id][k].eta;
            let tr = [t.translation.x, t.translation.y, t.translation.z];
            assert!((0..3).all(|a| (tr[a] - eta[a]).abs() < 1e-9), "auv{id} transform at step {step}");
        }
        tf_checked += 1;
    }
    assert!(tf_checked >= 12, "{tf_checked} transforms compared");

    // Throttled to the display rate (20 Hz of wall time), and the reading client kept
    // receiving after the stuck one connected.
    let times: Vec<Instant> = scenes.iter().map(|(f, _)| f.at).collect();
    for w in times.windows(21) {
        let span = w[20].duration_since(w[0]).as_secs_f64();
        assert!(span > 0.8, "21 scene frames within {span:.3} s: more than the display rate");
    }
    let after: Vec<&Instant> = times.iter().filter(|t| **t > stuck_at + Duration::from_secs(3)).collect();
    assert!(after.len() >= 20, "only {} scene frames after the stuck client connected", after.len());
    live.wait_for_log("did not read", 30.0);
    let judged = official.map(|c| c.verdict(60.0));
    eprintln!("{checked} scenes and {compared} metrics equal the in-process run; {}", live.log());
    if let Some(judged) = judged {
        // Every message of 30 s on every channel, validated by Foxglove's own code.
        let channels = &judged["channels"];
        for (topic, schema) in [
            ("/live/scene", "foxglove.SceneUpdate"),
            ("/live/tf", "foxglove.FrameTransforms"),
            ("/live/metrics", "auv_formation.LiveMetrics"),
        ] {
            assert_eq!(channels[topic]["schemaName"], schema, "{judged}");
            // ≤ 20 frames a wall second for ~30 s; at least a third of that arrived.
            let n = channels[topic]["messages"].as_u64().unwrap();
            assert!(n >= 200, "{topic}: only {n} messages in 30 s: {judged}");
        }
        eprintln!("Foxglove's client and schemas: {judged}");
    }
}

/// Foxglove's official WebSocket client (`@foxglove/ws-protocol`) validating every message
/// against Foxglove's official JSON schemas (`@foxglove/schemas`): tests/foxglove/
/// conformance.mjs, installed by scripts/setup.sh. `None` (SKIPPED) only where Node.js is
/// not on the PATH.
struct OfficialClient {
    child: Child,
    out: PathBuf,
}

impl OfficialClient {
    fn start(dir: &Path, port: u16, seconds: u32) -> Option<OfficialClient> {
        let root = foxglove_tools()?;
        let out = dir.join("official-client.json");
        let child = Command::new("node")
            .arg(root.join("conformance.mjs"))
            .args(["--port", &port.to_string(), "--seconds", &seconds.to_string()])
            .stdin(Stdio::null())
            .stdout(std::fs::File::create(&out).unwrap())
            .stderr(std::fs::File::create(dir.join("official-client.log")).unwrap())
            .spawn()
            .unwrap();
        Some(OfficialClient { child, out })
    }

    /// Waits for the verdict line; panics (with what the client said) unless it passed.
    fn verdict(mut self, secs: f64) -> serde_json::Value {
        let deadline = Instant::now() + Duration::from_secs_f64(secs);
        let status = loop {
            if let Some(st) = self.child.try_wait().unwrap() {
                break st;
            }
            assert!(Instant::now() < deadline, "Foxglove's client did not finish within {secs} s");
            std::thread::sleep(Duration::from_millis(100));
        };
        let text = std::fs::read_to_string(&self.out).unwrap_or_default();
        let log = std::fs::read_to_string(self.out.with_file_name("official-client.log")).unwrap_or_default();
        assert!(status.success(), "Foxglove's client and schemas refused the live view ({status}): {text}{log}");
        serde_json::from_str(text.trim()).unwrap_or_else(|e| panic!("its verdict is not JSON ({e}): {text}{log}"))
    }
}

impl Drop for OfficialClient {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

#[test]
fn port_in_use_is_one_error_line_and_exit_2() {
    let dir = TempDir::new("live-port");
    let scenario = short_paper(&dir.path, "s.toml", 10.0, 1);
    let taken = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let port = taken.local_addr().unwrap().port();
    let out = Command::new(LIVE)
        .args(["--scenario", &scenario.display().to_string(), "--port", &port.to_string()])
        .env("ROS_DISTRO", "kilted")
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    let lines: Vec<&str> = err.lines().collect();
    assert_eq!(lines.len(), 1, "{err}");
    assert!(lines[0].contains(&format!("error: port {port} ")) && lines[0].contains("--port"), "{err}");
    for bad in [["--display-rate", "nan"], ["--port", "70000"], ["--bind", "nowhere"]] {
        let out =
            Command::new(LIVE).args(["--scenario", &scenario.display().to_string(), bad[0], bad[1]]).output().unwrap();
        assert_eq!(out.status.code(), Some(2), "{bad:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(err.lines().count(), 1, "{bad:?}: {err}");
        assert!(err.starts_with("error:"), "{err}");
    }
}

/// Debian's Chromium (scripts/setup.sh installs it), if it is on the PATH.
fn chromium() -> Option<String> {
    ["chromium", "chromium-browser"].iter().find_map(|name| {
        let ok = Command::new(name).arg("--version").stdout(Stdio::null()).stderr(Stdio::null()).status();
        ok.ok().filter(|s| s.success()).map(|_| name.to_string())
    })
}

#[test]
fn page_in_headless_chromium_draws_the_vehicles_where_the_odometry_says() {
    let Some(browser) = chromium() else {
        eprintln!("SKIPPED: no chromium on the PATH (scripts/setup.sh installs Debian's chromium package)");
        return;
    };
    let _one = serial();
    let dir = TempDir::new("live-page");
    // 44 s at 2× real time: the run still goes on while Chromium loads the page twice.
    let scenario = short_paper(&dir.path, "s.toml", 44.0, 2022);
    let d = domain(1);
    let live = Live::start(&dir.path, &scenario, d);
    // Chromium's start-up takes both cores for a moment: with the paced default (a vehicle
    // silent for 1 s drops out) every vehicle once went silent together and the run
    // aborted. Here no vehicle drops out and a stall of up to 10 s is waited out.
    let paced = ["--rate", "2", "--no-rejoin", "--timeout", "10"];
    let f = Formation::start(&dir.path, &scenario, d, &Order::Normal, &paced);
    let (ws, _) = foxglove_client(live.port, &["/live/scene"]);
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    // This client sees the frames the page can get, and when.
    let latest = std::sync::Arc::new(std::sync::atomic::AtomicU64::new(0));
    let reader = record(ws, stop.clone(), latest.clone());
    let s = formation::files::load_scenario(&scenario).unwrap();
    let reference = in_process(&scenario);
    let v = s.vehicles();
    // A still at t ≥ 12 s of the 30-s run: the view maps the in-process positions at 12 s
    // into the middle of an 800 × 600 page (scale and centre as query parameters).
    let (w, h) = (800usize, 600usize);
    let until = 12.0;
    let k = recorded(&reference, (until / s.run.control_period).round() as usize).expect("a recorded step");
    let (mut n0, mut n1, mut e0, mut e1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for id in 0..v {
        let eta = reference.records[id][k].eta;
        n0 = n0.min(eta[0]);
        n1 = n1.max(eta[0]);
        e0 = e0.min(eta[1]);
        e1 = e1.max(eta[1]);
    }
    let (north, east) = ((n0 + n1) / 2.0, (e0 + e1) / 2.0);
    let scale = (0.5 * h as f64 / (n1 - n0).max(e1 - e0).max(20.0)).floor().max(1.0);
    // Chromium opens the page once the run is past the still's time, during the run: the
    // page freezes on the first frame it gets.
    let deadline = Instant::now() + Duration::from_secs(120);
    while (latest.load(std::sync::atomic::Ordering::SeqCst) as f64) * 1e-9 < until + 1.0 {
        assert!(Instant::now() < deadline, "the run did not reach {until} s");
        std::thread::sleep(Duration::from_millis(50));
    }
    let launched = Instant::now();
    let url = format!("http://127.0.0.1:{}/?scale={scale}&north={north}&east={east}&until={until}", live.port);
    let Some((shot, dom)) = chromium_shot(&browser, &dir.path, "live-page", &url, (w, h)) else { return };
    // The same page fitted by itself (no scale, centre): every vehicle and slot drawn
    // whole, none under the legend.
    let fit_url = format!("http://127.0.0.1:{}/?until={until}", live.port);
    let Some((fit_shot, fit_dom)) = chromium_shot(&browser, &dir.path, "live-page-fit", &fit_url, (w, h)) else {
        return;
    };
    // The legend says what a user needs, in words: no query syntax. Chromium dumps the
    // DOM when its virtual-time budget ends, which once (CI, 1 of 4 runs) came before the
    // page's first frame: the legend still said "connecting…". A page that has not
    // connected yet is loaded again (at most twice more), not judged.
    for (name, url, first) in [("live-page", &url, dom), ("live-page-fit", &fit_url, fit_dom)] {
        let mut d = first;
        for again in 1..=2 {
            if !element_text(&d, "info").starts_with("connecting") {
                break;
            }
            eprintln!("{name}: the DOM was dumped before the page's first frame; loading it again ({again} of 2)");
            let Some((_, next)) = chromium_shot(&browser, &dir.path, &format!("{name}-dom{again}"), url, (w, h)) else {
                return;
            };
            d = next;
        }
        let legend = element_text(&d, "info");
        assert!(legend.starts_with("t = ") && legend.contains("(paused)"), "legend: {legend:?}");
        assert!(legend.contains("formation error max") && legend.contains("links up"), "legend: {legend:?}");
        assert!(!legend.contains('?') && !legend.contains("until"), "legend shows query syntax: {legend:?}");
    }
    f.expect_success(120.0);
    stop.store(true, std::sync::atomic::Ordering::SeqCst);
    let frames = reader.join().unwrap();

    let png = decode_png(&shot, (w, h));
    let drawn: Vec<(f64, f64, usize)> = (0..v)
        .map(|id| {
            png.centroid(PALETTE[id]).unwrap_or_else(|| panic!("auv{id}'s colour is nowhere in {}", shot.display()))
        })
        .collect();
    for (id, d) in drawn.iter().enumerate() {
        assert!(d.2 >= 100, "auv{id}: only {} pixels of its colour (a disc of radius 7 has ~150)", d.2);
    }
    // The scene the page shows: one sent after chromium started, with every vehicle at
    // its drawn place (x = W/2 + (east − E)·scale, y = H/2 − (north − N)·scale) within
    // 1.5 px; its positions are the in-process run's at its step.
    let mut best: Option<(f64, u64)> = None;
    for fr in frames.iter().filter(|fr| fr.at >= launched) {
        let u: SceneUpdate = serde_json::from_value(fr.payload.clone()).unwrap();
        if u.entities.len() != 2 * v + (v - 1) + 1 {
            continue;
        }
        let mut worst: f64 = 0.0;
        for id in 0..v {
            let e = u.entities.iter().find(|e| e.id == format!("auv{id}")).unwrap();
            let c = arrow_centre(e);
            // The scene's pose is the odometry's (compared with the in-process run in
            // the test above).
            let r = [c[0], c[1]];
            let x = w as f64 / 2.0 + (r[1] - east) * scale;
            let y = h as f64 / 2.0 - (r[0] - north) * scale;
            worst = worst.max(((x - drawn[id].0).powi(2) + (y - drawn[id].1).powi(2)).sqrt());
        }
        if best.is_none_or(|(b, _)| worst < b) {
            best = Some((worst, fr.log_time));
        }
    }
    let (worst, t) = best.expect("scenes after chromium started");
    assert!(worst <= 1.5, "no scene matches the screenshot: best is {worst:.1} px off (t = {} s)", t as f64 * 1e-9);
    assert!(t as f64 * 1e-9 >= until, "the page froze at {} s, before ?until={until}", t as f64 * 1e-9);
    // The fitted page: each vehicle's disc whole (≥ 100 of its ~150 px, radius 7: a disc
    // clipped by the frame or under the legend's translucent box loses its exact colour),
    // and each follower's slot outline drawn (≥ 20 px of its colour at the page's 0.9
    // alpha over the background: a whole 12-px square with its 1.5-px stroke has 25–48
    // such pixels, by its sub-pixel alignment; less than half of one has fewer).
    let fitted = decode_png(&fit_shot, (w, h));
    for id in 0..v {
        let (x, y, n) = fitted.centroid(PALETTE[id]).unwrap_or_else(|| panic!("fitted page: auv{id} is not drawn"));
        assert!(n >= 100, "fitted page: auv{id} has only {n} px of its disc at ({x:.0}, {y:.0}): clipped or covered");
        if id > 0 {
            let bg = [14.0, 26.0, 36.0];
            let slot: [u8; 3] = std::array::from_fn(|k| (0.9 * PALETTE[id][k] as f64 + 0.1 * bg[k]).round() as u8);
            let (sx, sy, m) =
                fitted.centroid(slot).unwrap_or_else(|| panic!("fitted page: slot of auv{id} is not drawn"));
            assert!(m >= 20, "fitted page: slot of auv{id} has only {m} px at ({sx:.0}, {sy:.0}): clipped or covered");
        }
    }
    let keep = Path::new(env!("CARGO_TARGET_TMPDIR")).join("live-page.png");
    std::fs::copy(&shot, &keep).unwrap();
    std::fs::copy(&fit_shot, keep.with_file_name("live-page-fit.png")).unwrap();
    eprintln!(
        "page screenshot: every vehicle within {worst:.2} px of its odometry at t = {:.2} s (scale {scale} px/m); kept in {}",
        t as f64 * 1e-9,
        keep.display()
    );
}

/// One headless Chromium load of `url` at `size`: its screenshot and its DOM once the page
/// has run (`--virtual-time-budget`). `None` (SKIPPED, said) when Chromium cannot start.
fn chromium_shot(
    browser: &str,
    dir: &Path,
    name: &str,
    url: &str,
    (w, h): (usize, usize),
) -> Option<(PathBuf, String)> {
    let shot = dir.join(format!("{name}.png"));
    let profile = dir.join(format!("{name}-profile"));
    let log = dir.join(format!("{name}-chromium.log"));
    let mut child = Command::new(browser)
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-quic",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--hide-scrollbars",
            "--force-color-profile=srgb",
            &format!("--user-data-dir={}", profile.display()),
            &format!("--window-size={w},{h}"),
            "--virtual-time-budget=3000",
            &format!("--screenshot={}", shot.display()),
            "--dump-dom",
            url,
        ])
        .stdin(Stdio::null())
        .stdout(std::fs::File::create(dir.join(format!("{name}.html"))).unwrap())
        .stderr(std::fs::File::create(&log).unwrap())
        .spawn()
        .unwrap();
    let deadline = Instant::now() + Duration::from_secs(60);
    let status = loop {
        if let Some(st) = child.try_wait().unwrap() {
            break st;
        }
        if Instant::now() > deadline {
            let _ = child.kill();
            let _ = child.wait();
            panic!("chromium did not finish its screenshot of {url} within 60 s");
        }
        std::thread::sleep(Duration::from_millis(50));
    };
    if !status.success() || !shot.exists() {
        let log = std::fs::read_to_string(&log).unwrap_or_default();
        eprintln!("SKIPPED: chromium could not start or take a screenshot ({status}):\n{log}");
        return None;
    }
    Some((shot, std::fs::read_to_string(dir.join(format!("{name}.html"))).unwrap()))
}

/// The text of the element with this id in a dumped DOM (entities decoded).
fn element_text(dom: &str, id: &str) -> String {
    let open = format!("id=\"{id}\"");
    let at = dom.find(&open).unwrap_or_else(|| panic!("no element #{id} in the page's DOM"));
    let body = &dom[at + dom[at..].find('>').unwrap() + 1..];
    let text = &body[..body.find("</").unwrap()];
    text.replace("&lt;", "<").replace("&gt;", ">").replace("&quot;", "\"").replace("&amp;", "&")
}

/// A decoded screenshot, RGB(A) rows.
struct Screenshot {
    buf: Vec<u8>,
    line: usize,
    channels: usize,
    size: (usize, usize),
}

fn decode_png(path: &Path, size: (usize, usize)) -> Screenshot {
    let decoder = png::Decoder::new(std::fs::File::open(path).unwrap());
    let mut png = decoder.read_info().unwrap();
    let mut buf = vec![0; png.output_buffer_size()];
    let info = png.next_frame(&mut buf).unwrap();
    assert_eq!((info.width as usize, info.height as usize), size, "{}", path.display());
    Screenshot { channels: info.line_size / info.width as usize, line: info.line_size, buf, size }
}

impl Screenshot {
    fn pixel(&self, x: usize, y: usize) -> [u8; 3] {
        let at = y * self.line + x * self.channels;
        [self.buf[at], self.buf[at + 1], self.buf[at + 2]]
    }
    /// Where a vehicle is drawn: the centroid of its exact colour (only its disc has it;
    /// tick, trail and slot are translucent, labels grey), and how many pixels have it.
    fn centroid(&self, c: [u8; 3]) -> Option<(f64, f64, usize)> {
        let (mut sx, mut sy, mut n) = (0.0, 0.0, 0usize);
        for y in 0..self.size.1 {
            for x in 0..self.size.0 {
                let p = self.pixel(x, y);
                if (0..3).all(|k| (p[k] as i32 - c[k] as i32).abs() <= 6) {
                    sx += x as f64;
                    sy += y as f64;
                    n += 1;
                }
            }
        }
        (n > 0).then(|| (sx / n as f64, sy / n as f64, n))
    }
}

#[test]
fn formation_bag_foxglove_writes_the_live_scene_of_a_recording() {
    use formation_nodes::bag::{BagWriter, OfferedQos};
    use formation_nodes::{convert, msg, names};
    let dir = TempDir::new("live-bag");
    let scenario = short_paper(&dir.path, "s.toml", 20.0, 7);
    let s = formation::files::load_scenario(&scenario).unwrap();
    let reference = in_process(&scenario);
    let v = s.vehicles();
    // A bag as the recorder writes it: every recorded step's odometry of every vehicle
    // (as auv-node publishes it) and the topology in force from t = 0.
    let bag = dir.path.join("bag");
    let mut w = BagWriter::create(&bag).unwrap();
    let qos = OfferedQos { reliable: true, transient_local: false, depth: 2000 };
    let topics: Vec<_> = (0..v).map(|id| w.add_topic::<msg::Odometry>(&names::odometry(id), qos).unwrap()).collect();
    let latched = OfferedQos { reliable: true, transient_local: true, depth: 1 };
    let topo = w.add_topic::<msg::TopologyState>(names::TOPOLOGY, latched).unwrap();
    let first = &s.topology.modes[0];
    let state = msg::TopologyState {
        header: convert::header(0.0, convert::WORLD_FRAME),
        step: 0,
        mode: 1,
        modes: s.topology.modes.len() as u32,
        topology_set: s.name.clone(),
        links: first.links.iter().map(convert::link_to_msg).collect(),
    };
    w.write(topo, 0, &state).unwrap();
    for k in 0..reference.records[0].len() {
        for id in 0..v {
            let r = &reference.records[id][k];
            w.write(topics[id], (r.time * 1e9).round() as u64, &convert::odometry(id, r)).unwrap();
        }
    }
    // A forged sample (NaN) among them: refused, never drawn.
    let mut nan = convert::odometry(2, &reference.records[2][5]);
    nan.pose.pose.position.x = f64::NAN;
    w.write(topics[2], (reference.records[2][5].time * 1e9) as u64 + 1, &nan).unwrap();
    w.finish().unwrap();

    let out = dir.path.join("live.mcap");
    let run = Command::new(env!("CARGO_BIN_EXE_formation-bag"))
        .args(["foxglove", &bag.display().to_string(), "--scenario", &scenario.display().to_string()])
        .args(["--out", &out.display().to_string(), "--frame-rate", "2"])
        .output()
        .unwrap();
    let said = String::from_utf8_lossy(&run.stdout);
    assert!(run.status.success(), "{said}{}", String::from_utf8_lossy(&run.stderr));
    assert!(said.contains("1 odometry samples refused"), "{said}");
    // Refuses to overwrite.
    let again = Command::new(env!("CARGO_BIN_EXE_formation-bag"))
        .args(["foxglove", &bag.display().to_string(), "--scenario", &scenario.display().to_string()])
        .args(["--out", &out.display().to_string()])
        .output()
        .unwrap();
    assert_eq!(again.status.code(), Some(2));

    let bytes = std::fs::read(&out).unwrap();
    let mut scenes = 0;
    let mut by_topic = std::collections::BTreeMap::<String, u64>::new();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        let schema = m.channel.schema.as_ref().unwrap();
        assert_eq!(schema.encoding, "jsonschema");
        assert_eq!(m.channel.message_encoding, "json");
        *by_topic.entry(m.channel.topic.clone()).or_default() += 1;
        if m.channel.topic != "/live/scene" {
            continue;
        }
        assert_eq!(schema.name, "foxglove.SceneUpdate");
        let u: SceneUpdate = serde_json::from_slice(&m.data).unwrap();
        assert_eq!(u.entities.len(), 2 * v + (v - 1) + 1);
        let step = (m.log_time as f64 * 1e-9 / s.run.control_period).round() as usize;
        let k = recorded(&reference, step).expect("frames at recorded steps");
        for id in 0..v {
            let e = u.entities.iter().find(|e| e.id == format!("auv{id}")).unwrap();
            let c = arrow_centre(e);
            let eta = reference.records[id][k].eta;
            assert!((0..3).all(|a| (c[a] - eta[a]).abs() < 1e-9), "auv{id} at step {step}");
        }
        let links = u.entities.iter().find(|e| e.id == "links").unwrap();
        assert_eq!(links.lines.len(), {
            let mut u: Vec<_> = s.topology.union.links.iter().map(|l| (l.from, l.to)).collect();
            u.sort_unstable();
            u.dedup();
            u.len()
        });
        scenes += 1;
    }
    // 2 frames per simulated second: one in each half second that holds a recorded step
    // (the first of them).
    let mut slots: Vec<i64> = reference.records[0].iter().map(|r| (r.time / 0.5 + 1e-9).floor() as i64).collect();
    slots.dedup();
    assert_eq!(scenes, slots.len() as u64, "{by_topic:?}");
    assert_eq!(by_topic["/live/tf"], scenes);
    assert_eq!(by_topic["/live/metrics"], scenes);
    // The same file read by Foxglove's own MCAP reader, every message validated against
    // Foxglove's own schemas.
    if let Some(judged) = validate_mcap(&out) {
        for topic in ["/live/scene", "/live/tf", "/live/metrics"] {
            assert_eq!(judged["channels"][topic]["messages"], scenes, "{topic}: {judged}");
        }
        assert_eq!(judged["channels"]["/live/scene"]["schemaName"], "foxglove.SceneUpdate");
        eprintln!("Foxglove's MCAP reader and schemas: {judged}");
    }
}

/// tests/foxglove/validate-mcap.mjs on `file`: Foxglove's `@mcap/core` reader and
/// `@foxglove/schemas`; panics unless every message is valid. `None` (SKIPPED) only where
/// Node.js is not on the PATH.
fn validate_mcap(file: &Path) -> Option<serde_json::Value> {
    let root = foxglove_tools()?;
    let out = Command::new("node").arg(root.join("validate-mcap.mjs")).arg(file).output().unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "Foxglove's MCAP reader and schemas refused {}: {text}{}",
        file.display(),
        String::from_utf8_lossy(&out.stderr)
    );
    Some(serde_json::from_str(text.trim()).unwrap_or_else(|e| panic!("its verdict is not JSON ({e}): {text}")))
}

/// tests/foxglove with its npm packages installed (scripts/setup.sh runs `npm ci` there);
/// `None`, said, only where Node.js is not on the PATH.
fn foxglove_tools() -> Option<PathBuf> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/foxglove");
    if Command::new("node").arg("--version").stdout(Stdio::null()).status().is_err() {
        eprintln!("SKIPPED Foxglove's official client and schemas: no `node` on the PATH (Node.js ≥ 18 runs them)");
        return None;
    }
    assert!(
        root.join("node_modules/@foxglove/ws-protocol").is_dir() && root.join("node_modules/@mcap/core").is_dir(),
        "{}/node_modules is missing or stale: run `bash scripts/setup.sh` (it runs npm ci there)",
        root.display()
    );
    Some(root)
}

/// Runs `cmd` to its end, killed after `secs`; returns (exit code, stdout + stderr).
fn run_bounded(cmd: &mut Command, secs: f64) -> (Option<i32>, String) {
    let dir = std::env::temp_dir().join(format!("live-out-{}-{}", std::process::id(), line!()));
    let out = std::fs::File::create(&dir).unwrap();
    let mut child = cmd.stdin(Stdio::null()).stdout(out.try_clone().unwrap()).stderr(out).spawn().unwrap();
    let deadline = Instant::now() + Duration::from_secs_f64(secs);
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        if Instant::now() > deadline {
            // SIGTERM: the launcher's trap stops its nodes.
            crate::support::send_signal(child.id() as i32, libc::SIGTERM);
            let _ = child.wait();
            panic!("{cmd:?} still running after {secs} s:\n{}", std::fs::read_to_string(&dir).unwrap_or_default());
        }
        std::thread::sleep(Duration::from_millis(50));
    };
    let text = std::fs::read_to_string(&dir).unwrap_or_default();
    let _ = std::fs::remove_file(&dir);
    (status.code(), text)
}

#[test]
fn formation_sh_live_serves_the_run_a_port_in_use_stops_the_launch_a_dead_viewer_does_not() {
    let _one = serial();
    let dir = TempDir::new("live-launch");
    let scenario = short_paper(&dir.path, "s.toml", 20.0, 3);
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let bin = Path::new(LIVE).parent().unwrap().to_path_buf();
    let d = domain(2).to_string();
    let launch = |port: u16, run: &str| {
        let mut c = Command::new(root.join("launch-scripts/formation.sh"));
        c.args(["--live-port", &port.to_string(), "--insecure", "--no-record", "--allow-uncertified", "--rate", "4"])
            .args(["--domain", &d, "--run-dir", &dir.path.join(run).display().to_string()])
            .arg(&scenario)
            .env("BIN_DIR", &bin);
        c
    };

    // A port in use: the launch stops before any vehicle starts, naming the node and why.
    let taken = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let port = taken.local_addr().unwrap().port();
    let (code, said) = run_bounded(&mut launch(port, "busy"), 60.0);
    assert_eq!(code, Some(1), "{said}");
    assert!(said.contains("FAILED: /formation_live exit 2"), "{said}");
    assert!(said.contains(&format!("error: port {port} on 127.0.0.1 is in use")), "{said}");
    assert!(!dir.path.join("busy/auv0.log").exists(), "a vehicle started:\n{said}");
    drop(taken);

    // A free port: a viewer sees the run's scene while the launcher runs it to the end.
    let port = std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
    let mut c = launch(port, "run");
    let out = std::fs::File::create(dir.path.join("launch.out")).unwrap();
    let mut child = c.stdin(Stdio::null()).stdout(out.try_clone().unwrap()).stderr(out).spawn().unwrap();
    let deadline = Instant::now() + Duration::from_secs(30);
    let stream = loop {
        if let Ok(s) = TcpStream::connect(("127.0.0.1", port)) {
            break s;
        }
        assert!(Instant::now() < deadline, "formation-live did not listen on {port} within 30 s");
        std::thread::sleep(Duration::from_millis(50));
    };
    stream.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
    let (mut ws, _) = foxglove_client_on(stream, port);
    let _info = ws.read().unwrap();
    let _adv = ws.read().unwrap();
    ws.send(Message::text(r#"{"op":"subscribe","subscriptions":[{"id":9,"channelId":1}]}"#)).unwrap();
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let latest = std::sync::Arc::new(std::sync::atomic::AtomicU64::new(0));
    let reader = record_until(ws, stop.clone(), latest.clone(), false);
    // Once the viewer has seen 10 s of the 20-s run, the live node is killed: the run
    // goes on without it.
    let deadline = Instant::now() + Duration::from_secs(60);
    while (latest.load(std::sync::atomic::Ordering::SeqCst) as f64) * 1e-9 < 10.0 {
        assert!(Instant::now() < deadline, "the viewer saw no 10 s of the run within 60 s");
        std::thread::sleep(Duration::from_millis(20));
    }
    let pids = crate::support::pids_of("formation-live", &scenario);
    assert_eq!(pids.len(), 1, "one formation-live of this run");
    crate::support::send_signal(pids[0], libc::SIGKILL);
    let deadline = Instant::now() + Duration::from_secs(120);
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        if Instant::now() > deadline {
            crate::support::send_signal(child.id() as i32, libc::SIGTERM);
            let _ = child.wait();
            panic!("formation.sh --live still running after 120 s");
        }
        std::thread::sleep(Duration::from_millis(50));
    };
    stop.store(true, std::sync::atomic::Ordering::SeqCst);
    let said = std::fs::read_to_string(dir.path.join("launch.out")).unwrap();
    assert!(status.success(), "{said}");
    assert!(said.contains(&format!("live view: Foxglove → open connection ws://localhost:{port}")), "{said}");
    assert!(said.contains("warning: /formation_live ended during the run (killed by signal SIGKILL"), "{said}");
    assert!(said.contains("run complete"), "{said}");
    let frames = reader.join().unwrap();
    let v = formation::files::load_scenario(&scenario).unwrap().vehicles();
    let full = frames
        .iter()
        .filter(|f| f.subscription == 9)
        .filter(|f| serde_json::from_value::<SceneUpdate>(f.payload.clone()).unwrap().entities.len() == 2 * v + v)
        .count();
    assert!(full >= 20, "{full} full scenes of {} frames\n{said}", frames.len());
    // The run without its viewer still equals the in-process run.
    assert!(assert_equal_to_in_process(&scenario, &dir.path.join("run")), "bit for bit");
    assert!(crate::support::processes_mentioning(&dir.path).is_empty(), "processes left behind");
}

/// A WebSocket client of a server started in this process (no DDS): handshake done,
/// serverInfo and advertise read.
fn raw_client(port: u16) -> Ws {
    let stream = TcpStream::connect(("127.0.0.1", port)).unwrap();
    stream.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
    let (mut ws, _) = foxglove_client_on(stream, port);
    for op in ["serverInfo", "advertise"] {
        match ws.read().unwrap() {
            Message::Text(t) => assert!(t.as_str().contains(op), "{t}"),
            m => panic!("expected {op}, got {m:?}"),
        }
    }
    ws
}

/// The close frame the server sends next (messages before it skipped).
fn close_frame(ws: &mut Ws) -> tungstenite::protocol::CloseFrame {
    loop {
        match ws.read() {
            Ok(Message::Close(Some(f))) => return f,
            Ok(Message::Close(None)) => panic!("a close frame without a code"),
            Ok(_) => continue,
            Err(e) => panic!("no close frame, the connection ended with: {e}"),
        }
    }
}

/// Masked client frame: FIN + `opcode` (and `rsv` bits), `payload` masked with 0 (a
/// valid mask that leaves the bytes as they are).
fn raw_frame(first: u8, payload: &[u8], masked: bool) -> Vec<u8> {
    assert!(payload.len() < 126);
    let mut b = vec![first, payload.len() as u8 | if masked { 0x80 } else { 0 }];
    if masked {
        b.extend([0u8; 4]);
    }
    b.extend_from_slice(payload);
    b
}

#[test]
fn oversized_and_malformed_messages_get_a_close_code_and_reason() {
    // Issue 23: a message over the limit ended the connection with 1006 (no close frame),
    // although docs/live.md promises the reason. Now: 1009 for a message over the limit,
    // 1002 for a frame that breaks the protocol, 1007 for text that is not UTF-8.
    use formation_nodes::live::{self, server};
    use tungstenite::protocol::frame::coding::CloseCode;
    let logged = std::sync::Arc::new(std::sync::Mutex::new(Vec::<String>::new()));
    let log = {
        let logged = logged.clone();
        std::sync::Arc::new(move |m: &str| logged.lock().unwrap().push(m.to_string()))
    };
    let addr = "127.0.0.1:0".parse().unwrap();
    let srv = server::Server::start(addr, "test", live::channels(), String::new(), log).unwrap();
    let port = srv.local_addr().port();

    let mut ws = raw_client(port);
    ws.send(Message::text("x".repeat(server::MAX_MESSAGE + 1))).unwrap();
    let f = close_frame(&mut ws);
    assert_eq!(f.code, CloseCode::Size, "{f:?}");
    assert!(f.reason.as_str().contains("over the limit of 65536 bytes"), "{f:?}");
    assert!(f.reason.len() <= 123);

    let cases: [(&str, Vec<u8>, CloseCode, &str); 3] = [
        ("reserved bits set", raw_frame(0x80 | 0x70 | 0x1, b"{}", true), CloseCode::Protocol, "Reserved bits"),
        ("an unmasked frame", raw_frame(0x80 | 0x1, b"{}", false), CloseCode::Protocol, "unmasked"),
        ("text that is not UTF-8", raw_frame(0x80 | 0x1, &[0xff, 0xfe, 0xfd], true), CloseCode::Invalid, "UTF-8"),
    ];
    for (what, bytes, code, reason) in cases {
        let mut ws = raw_client(port);
        ws.get_mut().write_all(&bytes).unwrap();
        let f = close_frame(&mut ws);
        assert_eq!(f.code, code, "{what}: {f:?}");
        assert!(f.reason.as_str().contains(reason), "{what}: {f:?}");
    }
    // Every one was logged, once, and a well-behaved client still connects.
    let deadline = Instant::now() + Duration::from_secs(10);
    while logged.lock().unwrap().len() < 4 && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(20));
    }
    let lines = logged.lock().unwrap().clone();
    assert_eq!(lines.len(), 4, "{lines:?}");
    // (In any order: the oversized client's line comes after its close and drain.)
    assert!(lines.iter().any(|l| l.contains("over the limit of 65536 bytes")), "{lines:?}");
    assert!(lines.iter().all(|l| l.ends_with("closed (others unaffected)")), "{lines:?}");
    let mut ok = raw_client(port);
    ok.send(Message::text(r#"{"op":"subscribe","subscriptions":[{"id":1,"channelId":1}]}"#)).unwrap();
    ok.close(None).unwrap();
}
