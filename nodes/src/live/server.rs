//! The live view's server: the Foxglove WebSocket protocol (`foxglove.websocket.v1`,
//! JSON channels) and the built-in page over plain HTTP, on one TCP port.
//!
//! One thread accepts; one thread per client reads its requests and writes its queue.
//! Publishing never blocks: a frame is put on every subscribed client's bounded queue
//! (the oldest dropped when full), so a slow or stuck client costs only itself. A client
//! that does not read for [`WRITE_TIMEOUT`] is closed; one that sends something that is
//! not the protocol (not HTTP, not a WebSocket upgrade, not JSON, JSON without an op, a
//! binary message, more than [`MAX_MESSAGE`] bytes) is told why (a `status` message
//! when it speaks WebSocket; a close frame with code 1009 and the reason for a message
//! over the limit, 1002 for a frame that breaks the WebSocket protocol, 1007 for text that
//! is not UTF-8) and closed, with one log line. The others go on. An op this
//! server does not offer gets a warning `status` and the client stays.
//!
//! Protocol subset (server side): `serverInfo` and `advertise` on connect; the client's
//! `subscribe` / `unsubscribe`; binary `messageData` frames: opcode 0x01, subscription
//! id (u32 LE), log time (u64 LE, ns of simulation time), JSON payload. A new
//! subscription gets the channel's latest frame at once, so a page opened after the run
//! still shows its end.

use std::collections::{HashMap, VecDeque};
use std::io::{self, Read, Write};
use std::net::{Shutdown, SocketAddr, TcpListener, TcpStream};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use tungstenite::handshake::server::{ErrorResponse, Request, Response};
use tungstenite::protocol::frame::coding::CloseCode;
use tungstenite::protocol::{CloseFrame, WebSocketConfig};
use tungstenite::{Message, WebSocket};

pub const SUBPROTOCOL: &str = "foxglove.websocket.v1";
/// Largest message a client may send (its subscribe requests are a few hundred bytes).
pub const MAX_MESSAGE: usize = 64 * 1024;
/// Frames queued per client before the oldest is dropped (≈ 3 s at 20 Hz × 3 channels).
pub const QUEUE: usize = 180;
/// A client whose socket takes no data for this long is closed.
pub const WRITE_TIMEOUT: Duration = Duration::from_secs(2);
/// Time a connection has to send its request head (HTTP or WebSocket upgrade).
pub const REQUEST_TIMEOUT: Duration = Duration::from_secs(5);
/// Connections served at once; more are refused (HTTP 503).
pub const MAX_CLIENTS: usize = 32;
/// Kernel send buffer per client: bounds what a stuck client holds in the kernel and
/// makes it block (and be closed) within seconds.
const SEND_BUFFER: libc::c_int = 256 * 1024;

/// A channel the server advertises.
#[derive(Clone, Debug)]
pub struct Channel {
    pub id: u32,
    pub topic: String,
    pub schema_name: String,
    pub schema: String,
}

type Log = Arc<dyn Fn(&str) + Send + Sync>;
type Latest = (u64, Arc<Vec<u8>>);

struct Out {
    channel: u32,
    log_time: u64,
    payload: Arc<Vec<u8>>,
}

struct Client {
    peer: SocketAddr,
    /// channel id → the client's subscription id.
    subscriptions: Mutex<HashMap<u32, u32>>,
    queue: Mutex<VecDeque<Out>>,
    closed: AtomicBool,
    dropped: AtomicU64,
}

struct Shared {
    name: String,
    channels: Vec<Channel>,
    page: String,
    clients: Mutex<Vec<Arc<Client>>>,
    /// channel → its latest frame (log time, payload), for new subscribers.
    latest: Mutex<HashMap<u32, Latest>>,
    log: Log,
    stop: AtomicBool,
}

/// A running server; dropping it stops accepting (clients end with their sockets).
pub struct Server {
    shared: Arc<Shared>,
    addr: SocketAddr,
}

impl Server {
    /// Binds `addr` (an error such as `AddrInUse` is returned as is, for the caller to
    /// name the port) and starts accepting.
    pub fn start(addr: SocketAddr, name: &str, channels: Vec<Channel>, page: String, log: Log) -> io::Result<Server> {
        let listener = TcpListener::bind(addr)?;
        let addr = listener.local_addr()?;
        let shared = Arc::new(Shared {
            name: name.into(),
            channels,
            page,
            clients: Mutex::new(Vec::new()),
            latest: Mutex::new(HashMap::new()),
            log,
            stop: AtomicBool::new(false),
        });
        let s = shared.clone();
        std::thread::Builder::new().name("live-accept".into()).spawn(move || accept(listener, s))?;
        Ok(Server { shared, addr })
    }

    pub fn local_addr(&self) -> SocketAddr {
        self.addr
    }

    /// Clients connected over WebSocket or HTTP now.
    pub fn clients(&self) -> usize {
        self.shared.clients.lock().unwrap_or_else(|e| e.into_inner()).len()
    }

    /// Sends a frame to every client subscribed to `channel`; never blocks on a client.
    pub fn publish(&self, channel: u32, log_time: u64, payload: Vec<u8>) {
        let payload = Arc::new(payload);
        lock(&self.shared.latest).insert(channel, (log_time, payload.clone()));
        for c in lock(&self.shared.clients).iter() {
            if lock(&c.subscriptions).contains_key(&channel) {
                c.push(Out { channel, log_time, payload: payload.clone() });
            }
        }
    }
}

impl Server {
    /// Stops: every viewer is sent a WebSocket close (within its 20-ms poll), waiting up
    /// to `grace` for them to go, so viewers see an orderly end rather than a reset.
    pub fn shutdown(self, grace: Duration) {
        self.shared.stop.store(true, Ordering::SeqCst);
        let until = Instant::now() + grace;
        while self.clients() > 0 && Instant::now() < until {
            std::thread::sleep(Duration::from_millis(10));
        }
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        self.shared.stop.store(true, Ordering::SeqCst);
        // Wake the accept loop.
        let _ = TcpStream::connect_timeout(&self.addr, Duration::from_millis(100));
    }
}

fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|e| e.into_inner())
}

impl Client {
    fn push(&self, out: Out) {
        let mut q = lock(&self.queue);
        if q.len() >= QUEUE {
            q.pop_front();
            self.dropped.fetch_add(1, Ordering::Relaxed);
        }
        q.push_back(out);
    }
}

fn accept(listener: TcpListener, shared: Arc<Shared>) {
    for stream in listener.incoming() {
        if shared.stop.load(Ordering::SeqCst) {
            return;
        }
        let stream = match stream {
            Ok(s) => s,
            Err(e) => {
                (shared.log)(&format!("accept failed: {e}"));
                std::thread::sleep(Duration::from_millis(50));
                continue;
            }
        };
        let Ok(peer) = stream.peer_addr() else { continue };
        let client = Arc::new(Client {
            peer,
            subscriptions: Mutex::new(HashMap::new()),
            queue: Mutex::new(VecDeque::new()),
            closed: AtomicBool::new(false),
            dropped: AtomicU64::new(0),
        });
        {
            let mut clients = lock(&shared.clients);
            if clients.len() >= MAX_CLIENTS {
                drop(clients);
                let mut s = stream;
                let _ = s.set_write_timeout(Some(Duration::from_millis(200)));
                let _ = s.write_all(
                    b"HTTP/1.1 503 Service Unavailable\r\nContent-Length: 0\r\nConnection: close\r\nRetry-After: 5\r\n\r\n",
                );
                (shared.log)(&format!("client {peer} refused: already {MAX_CLIENTS} connections"));
                continue;
            }
            clients.push(client.clone());
        }
        let s = shared.clone();
        let spawned = std::thread::Builder::new().name(format!("live-{peer}")).spawn(move || {
            let why = serve(stream, &client, &s);
            client.closed.store(true, Ordering::SeqCst);
            lock(&s.clients).retain(|c| !Arc::ptr_eq(c, &client));
            if let Some(why) = why {
                (s.log)(&format!("client {peer}: {why}; closed (others unaffected)"));
            }
        });
        if spawned.is_err() {
            (shared.log)("cannot start a client thread; connection dropped");
        }
    }
}

/// What a connection asked for, from its request head.
#[derive(Debug, PartialEq)]
pub enum Request0 {
    /// A WebSocket upgrade (handed to tungstenite).
    Upgrade,
    /// A plain HTTP GET of this path.
    Get(String),
    /// Not an HTTP request this server serves.
    Bad(String),
}

/// Classifies a request head (the bytes up to the blank line).
pub fn classify(head: &[u8]) -> Request0 {
    let Ok(text) = std::str::from_utf8(head) else { return Request0::Bad("a request that is not text".into()) };
    let mut lines = text.split("\r\n");
    let first = lines.next().unwrap_or("");
    let mut parts = first.split(' ');
    let (method, path, version) = (parts.next(), parts.next(), parts.next());
    let (Some(method), Some(path), Some(version)) = (method, path, version) else {
        return Request0::Bad("a request line that is not HTTP".into());
    };
    if !version.starts_with("HTTP/1.") {
        return Request0::Bad("a request line that is not HTTP/1.x".into());
    }
    if method != "GET" {
        return Request0::Bad(format!("method {method:.16} (only GET is served)"));
    }
    let upgrade = lines.any(|l| {
        let mut kv = l.splitn(2, ':');
        let k = kv.next().unwrap_or("").trim();
        let v = kv.next().unwrap_or("").trim();
        k.eq_ignore_ascii_case("upgrade") && v.eq_ignore_ascii_case("websocket")
    });
    if upgrade {
        Request0::Upgrade
    } else {
        Request0::Get(path.to_string())
    }
}

/// Waits for the request head without consuming it (tungstenite reads it again).
fn peek_head(stream: &TcpStream) -> Result<Vec<u8>, String> {
    let deadline = Instant::now() + REQUEST_TIMEOUT;
    let mut buf = vec![0u8; 8192];
    loop {
        let n = match stream.peek(&mut buf) {
            Ok(0) => return Err("closed before sending a request".into()),
            Ok(n) => n,
            Err(e) if matches!(e.kind(), io::ErrorKind::WouldBlock | io::ErrorKind::TimedOut) => 0,
            Err(e) => return Err(format!("read failed: {e}")),
        };
        if let Some(end) = buf[..n].windows(4).position(|w| w == b"\r\n\r\n") {
            return Ok(buf[..end + 4].to_vec());
        }
        if n == buf.len() {
            return Err("a request head over 8 KiB".into());
        }
        if n >= 4 && !buf[..n].iter().all(|b| b.is_ascii_graphic() || b.is_ascii_whitespace()) {
            return Err("sent bytes that are not an HTTP request".into());
        }
        if Instant::now() > deadline {
            return Err(format!("no complete request within {} s", REQUEST_TIMEOUT.as_secs()));
        }
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// Serves one connection; returns why it ended abnormally (None: a normal end).
fn serve(stream: TcpStream, client: &Client, shared: &Shared) -> Option<String> {
    let _ = stream.set_nodelay(true);
    set_send_buffer(&stream);
    let _ = stream.set_read_timeout(Some(Duration::from_millis(100)));
    let _ = stream.set_write_timeout(Some(WRITE_TIMEOUT));
    let head = match peek_head(&stream) {
        Ok(h) => h,
        Err(why) => {
            let _ = stream.shutdown(Shutdown::Both);
            return Some(why);
        }
    };
    match classify(&head) {
        Request0::Bad(why) => {
            let mut s = stream;
            let _ = s.read(&mut vec![0; head.len()]);
            let _ = s.write_all(b"HTTP/1.1 400 Bad Request\r\nContent-Length: 0\r\nConnection: close\r\n\r\n");
            Some(format!("sent {why}"))
        }
        Request0::Get(path) => {
            let mut s = stream;
            let _ = s.read_exact(&mut vec![0; head.len()]);
            let path = path.split('?').next().unwrap_or("");
            let reply = if path == "/" || path == "/index.html" {
                format!(
                    "HTTP/1.1 200 OK\r\nContent-Type: text/html; charset=utf-8\r\nContent-Length: {}\r\nCache-Control: no-store\r\nConnection: close\r\n\r\n{}",
                    shared.page.len(),
                    shared.page
                )
            } else {
                let body = "not found: the page is at /, the Foxglove WebSocket at ws://HOST:PORT/\n";
                format!(
                    "HTTP/1.1 404 Not Found\r\nContent-Type: text/plain\r\nContent-Length: {}\r\nConnection: close\r\n\r\n{body}",
                    body.len()
                )
            };
            match s.write_all(reply.as_bytes()) {
                Ok(()) => None,
                Err(e) => Some(format!("HTTP reply failed: {e}")),
            }
        }
        Request0::Upgrade => websocket(stream, client, shared),
    }
}

fn set_send_buffer(stream: &TcpStream) {
    use std::os::fd::AsRawFd;
    // SAFETY: setsockopt on a socket this thread owns, with a value of the size given.
    unsafe {
        libc::setsockopt(
            stream.as_raw_fd(),
            libc::SOL_SOCKET,
            libc::SO_SNDBUF,
            &SEND_BUFFER as *const libc::c_int as *const libc::c_void,
            std::mem::size_of::<libc::c_int>() as libc::socklen_t,
        );
    }
}

/// Serves one Foxglove client until it goes or the server stops: the queued frames out,
/// its requests in. Returns why it ended, when not normally.
fn websocket(stream: TcpStream, client: &Client, shared: &Shared) -> Option<String> {
    let mut ws = match handshake(stream, shared) {
        Ok(ws) => ws,
        Err(why) => return Some(why),
    };
    let mut reported_drops = 0;
    loop {
        if let Err(why) = send_queued(&mut ws, client) {
            return Some(why);
        }
        let dropped = client.dropped.load(Ordering::Relaxed);
        if dropped >= reported_drops + 100 {
            (shared.log)(&format!("client {}: reads slowly, {dropped} frames dropped so far", client.peer));
            reported_drops = dropped;
        }
        if shared.stop.load(Ordering::SeqCst) {
            let _ = ws.close(None);
            let _ = ws.flush();
            return None;
        }
        match read_once(&mut ws, client, shared) {
            Heard::Going => {}
            Heard::Ended(why) => return why,
            Heard::Broke(code, why) => return Some(close_failed(ws, code, why)),
        }
    }
}

/// The WebSocket handshake (the Foxglove subprotocol required) and the server's hello.
fn handshake(stream: TcpStream, shared: &Shared) -> Result<WebSocket<TcpStream>, String> {
    let config = WebSocketConfig::default()
        .max_message_size(Some(MAX_MESSAGE))
        .max_frame_size(Some(MAX_MESSAGE))
        .max_write_buffer_size(8 * 1024 * 1024);
    let choose = |req: &Request, mut resp: Response| -> Result<Response, ErrorResponse> {
        let offered = req
            .headers()
            .get_all("sec-websocket-protocol")
            .iter()
            .filter_map(|v| v.to_str().ok())
            .flat_map(|v| v.split(','))
            .any(|p| p.trim() == SUBPROTOCOL);
        if !offered {
            let mut e = ErrorResponse::new(Some(format!("offer the WebSocket subprotocol {SUBPROTOCOL}\n")));
            *e.status_mut() = tungstenite::http::StatusCode::BAD_REQUEST;
            return Err(e);
        }
        resp.headers_mut().insert("sec-websocket-protocol", SUBPROTOCOL.parse().expect("a valid header value"));
        Ok(resp)
    };
    let _ = stream.set_read_timeout(Some(REQUEST_TIMEOUT));
    let mut ws = match tungstenite::accept_hdr_with_config(stream, choose, Some(config)) {
        Ok(ws) => ws,
        Err(e) => return Err(format!("WebSocket handshake failed: {e}")),
    };
    let _ = ws.get_ref().set_read_timeout(Some(Duration::from_millis(20)));
    let hello = [server_info(shared), advertise(&shared.channels)];
    for text in hello {
        if let Err(e) = ws.send(Message::text(text)) {
            return Err(format!("cannot send the server info: {e}"));
        }
    }
    Ok(ws)
}

/// Outgoing: everything queued for the client's subscriptions, then one flush.
fn send_queued(ws: &mut WebSocket<TcpStream>, client: &Client) -> Result<(), String> {
    let batch: Vec<Out> = lock(&client.queue).drain(..).collect();
    if batch.is_empty() {
        return Ok(());
    }
    for out in batch {
        let Some(sub) = lock(&client.subscriptions).get(&out.channel).copied() else { continue };
        ws.write(Message::binary(message_data(sub, out.log_time, &out.payload))).map_err(write_failure)?;
    }
    ws.flush().map_err(write_failure)
}

/// What one read from a client leads to.
enum Heard {
    /// Nothing, or a request answered: go on.
    Going,
    /// The connection ended: normally (None) or why.
    Ended(Option<String>),
    /// The client broke the protocol or a limit: close with this code and reason.
    Broke(CloseCode, String),
}

/// Incoming: the client's requests (a read timeout of 20 ms bounds the latency of the
/// queue, [`send_queued`]).
fn read_once(ws: &mut WebSocket<TcpStream>, client: &Client, shared: &Shared) -> Heard {
    match ws.read() {
        Ok(Message::Text(t)) => {
            if let Err(why) = request(ws, client, shared, t.as_str()) {
                let status = serde_json::json!({"op": "status", "level": 2, "message": why}).to_string();
                let _ = ws.send(Message::text(status));
                let _ = ws.close(None);
                let _ = ws.flush();
                return Heard::Ended(Some(why));
            }
            Heard::Going
        }
        Ok(Message::Binary(_)) => {
            let why = "sent a binary message (client publishing is not offered)".to_string();
            let status = serde_json::json!({"op": "status", "level": 2, "message": why}).to_string();
            let _ = ws.send(Message::text(status));
            let _ = ws.close(None);
            Heard::Ended(Some(why))
        }
        Ok(Message::Close(_)) => {
            let _ = ws.flush();
            Heard::Ended(None)
        }
        Ok(_) => Heard::Going, // ping / pong (tungstenite answers pings)
        Err(tungstenite::Error::Io(e)) if matches!(e.kind(), io::ErrorKind::WouldBlock | io::ErrorKind::TimedOut) => {
            Heard::Going
        }
        Err(tungstenite::Error::ConnectionClosed) | Err(tungstenite::Error::AlreadyClosed) => Heard::Ended(None),
        // A viewer that just went away (a tab closed, a killed client): a normal end.
        Err(tungstenite::Error::Protocol(tungstenite::error::ProtocolError::ResetWithoutClosingHandshake)) => {
            Heard::Ended(None)
        }
        Err(tungstenite::Error::Capacity(e)) => {
            Heard::Broke(CloseCode::Size, format!("sent a message over the limit of {MAX_MESSAGE} bytes ({e})"))
        }
        Err(tungstenite::Error::Protocol(e)) => {
            Heard::Broke(CloseCode::Protocol, format!("broke the WebSocket protocol: {e}"))
        }
        Err(tungstenite::Error::Utf8(e)) => {
            Heard::Broke(CloseCode::Invalid, format!("sent a text message that is not UTF-8: {e}"))
        }
        Err(e) => Heard::Ended(Some(format!("read failed: {e}"))),
    }
}

/// Longest reason a close frame carries (RFC 6455 §5.5: a control frame's payload is at
/// most 125 bytes, 2 of them the code).
const MAX_CLOSE_REASON: usize = 123;

/// Ends a connection whose client broke the protocol or the size limit: a close frame
/// with `code` and the reason (cut to [`MAX_CLOSE_REASON`] bytes at a character), then
/// the write side shut and what the client still sends read and dropped for up to
/// [`CLOSE_DRAIN`], so that the kernel does not answer its unread bytes with a reset
/// that would destroy the close frame before the client reads it. Returns `why`.
fn close_failed(mut ws: WebSocket<TcpStream>, code: CloseCode, why: String) -> String {
    let mut end = why.len().min(MAX_CLOSE_REASON);
    while !why.is_char_boundary(end) {
        end -= 1;
    }
    let frame = CloseFrame { code, reason: why[..end].to_string().into() };
    let _ = ws.close(Some(frame));
    let _ = ws.flush();
    let stream = ws.get_mut();
    let _ = stream.shutdown(Shutdown::Write);
    let _ = stream.set_read_timeout(Some(Duration::from_millis(50)));
    let until = Instant::now() + CLOSE_DRAIN;
    let mut sink = [0u8; 16 * 1024];
    while Instant::now() < until {
        match stream.read(&mut sink) {
            Ok(0) => break,
            Ok(_) => {}
            Err(e) if matches!(e.kind(), io::ErrorKind::WouldBlock | io::ErrorKind::TimedOut) => {}
            Err(_) => break,
        }
    }
    why
}

/// How long a failed connection's remaining input is drained after its close frame.
const CLOSE_DRAIN: Duration = Duration::from_secs(2);

fn write_failure(e: tungstenite::Error) -> String {
    match e {
        tungstenite::Error::Io(e) if matches!(e.kind(), io::ErrorKind::WouldBlock | io::ErrorKind::TimedOut) => {
            format!("did not read for {} s", WRITE_TIMEOUT.as_secs())
        }
        tungstenite::Error::WriteBufferFull(_) => "did not read (write buffer full)".into(),
        e => format!("write failed: {e}"),
    }
}

/// Handles one JSON request; Err: why the client is closed.
fn request(ws: &mut WebSocket<TcpStream>, client: &Client, shared: &Shared, text: &str) -> Result<(), String> {
    let v: serde_json::Value = serde_json::from_str(text).map_err(|e| format!("sent text that is not JSON ({e})"))?;
    match v.get("op").and_then(|o| o.as_str()) {
        Some("subscribe") => {
            let subs =
                v.get("subscriptions").and_then(|s| s.as_array()).ok_or("sent subscribe without subscriptions")?;
            for s in subs {
                let (Some(id), Some(ch)) =
                    (s.get("id").and_then(|x| x.as_u64()), s.get("channelId").and_then(|x| x.as_u64()))
                else {
                    return Err("sent a subscription without a numeric id and channelId".into());
                };
                let (Ok(id), Ok(ch)) = (u32::try_from(id), u32::try_from(ch)) else {
                    return Err("sent a subscription id or channelId over u32".into());
                };
                if !shared.channels.iter().any(|c| c.id == ch) {
                    let msg = format!("no channel {ch}");
                    let status = serde_json::json!({"op": "status", "level": 1, "message": msg}).to_string();
                    ws.send(Message::text(status)).map_err(write_failure)?;
                    continue;
                }
                lock(&client.subscriptions).insert(ch, id);
                if let Some((t, payload)) = lock(&shared.latest).get(&ch).cloned() {
                    client.push(Out { channel: ch, log_time: t, payload });
                }
            }
            Ok(())
        }
        Some("unsubscribe") => {
            let ids = v
                .get("subscriptionIds")
                .and_then(|s| s.as_array())
                .ok_or("sent unsubscribe without subscriptionIds")?;
            let ids: Vec<u64> = ids.iter().filter_map(|x| x.as_u64()).collect();
            lock(&client.subscriptions).retain(|_, sub| !ids.contains(&(*sub as u64)));
            Ok(())
        }
        // A well-formed request this server does not offer (it advertises no
        // capabilities): the client is told, and stays connected.
        Some(op) => {
            let msg = format!("op {op:.32} is not supported (this server takes subscribe and unsubscribe)");
            let status = serde_json::json!({"op": "status", "level": 1, "message": msg}).to_string();
            ws.send(Message::text(status)).map_err(write_failure)
        }
        None => Err("sent JSON without an op".into()),
    }
}

fn server_info(shared: &Shared) -> String {
    serde_json::json!({
        "op": "serverInfo",
        "name": shared.name,
        "capabilities": [],
        "supportedEncodings": [],
        "metadata": {},
        "sessionId": format!("{}", std::process::id()),
    })
    .to_string()
}

fn advertise(channels: &[Channel]) -> String {
    let list: Vec<serde_json::Value> = channels
        .iter()
        .map(|c| {
            serde_json::json!({
                "id": c.id,
                "topic": c.topic,
                "encoding": "json",
                "schemaName": c.schema_name,
                "schema": c.schema,
                "schemaEncoding": "jsonschema",
            })
        })
        .collect();
    serde_json::json!({"op": "advertise", "channels": list}).to_string()
}

/// A `messageData` frame: 0x01, subscription id (u32 LE), log time (u64 LE), payload.
pub fn message_data(subscription: u32, log_time: u64, payload: &[u8]) -> Vec<u8> {
    let mut b = Vec::with_capacity(13 + payload.len());
    b.push(0x01);
    b.extend_from_slice(&subscription.to_le_bytes());
    b.extend_from_slice(&log_time.to_le_bytes());
    b.extend_from_slice(payload);
    b
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn requests_are_told_apart() {
        let ws = b"GET / HTTP/1.1\r\nHost: x\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n\r\n";
        assert_eq!(classify(ws), Request0::Upgrade);
        assert_eq!(classify(b"GET /?scale=2 HTTP/1.1\r\nHost: x\r\n\r\n"), Request0::Get("/?scale=2".into()));
        assert!(matches!(classify(b"POST / HTTP/1.1\r\n\r\n"), Request0::Bad(_)));
        assert!(matches!(classify(b"hello there\r\n\r\n"), Request0::Bad(_)));
        assert!(matches!(classify(&[0xff, 0xfe, b'\r', b'\n', b'\r', b'\n']), Request0::Bad(_)));
    }

    #[test]
    fn message_data_layout() {
        let b = message_data(7, 0x0102_0304_0506_0708, b"{}");
        assert_eq!(b[0], 1);
        assert_eq!(u32::from_le_bytes(b[1..5].try_into().unwrap()), 7);
        assert_eq!(u64::from_le_bytes(b[5..13].try_into().unwrap()), 0x0102_0304_0506_0708);
        assert_eq!(&b[13..], b"{}");
    }
}
