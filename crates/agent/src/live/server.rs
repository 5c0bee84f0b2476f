//! The server: an acceptor thread, one thread per client (handshake, then writing its backlog
//! and reading its subscriptions), and the registry of channels, clients and latched messages
//! that [`LiveTap::publish`] updates from the episode's thread without waiting on any socket.

use super::{LiveError, LiveOptions, LiveStats, SUBPROTOCOLS};
use crate::mcap_log::foxglove::FrameTransform;
use base64::Engine as _;
use prost::Message as _;
use serde_json::json;
use std::collections::{BTreeMap, HashMap, VecDeque};
use std::net::{SocketAddr, TcpListener, TcpStream};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Condvar, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};
use tungstenite::handshake::server::{ErrorResponse, Request, Response};
use tungstenite::Message;

/// An advertised channel.
#[derive(Debug, Clone)]
struct ChannelInfo {
    id: u32,
    topic: String,
    message_encoding: String,
    schema_name: String,
    schema_encoding: String,
    /// As the protocol sends it: base64 for binary (protobuf) schemas, else the text.
    schema: String,
}

impl ChannelInfo {
    fn advert(&self) -> serde_json::Value {
        json!({"id": self.id, "topic": self.topic, "encoding": self.message_encoding,
               "schemaName": self.schema_name, "schema": self.schema,
               "schemaEncoding": self.schema_encoding})
    }
}

/// What waits to be written to one client.
enum Out {
    Text(String),
    Data {
        subscription: u32,
        t_ns: u64,
        payload: Arc<[u8]>,
    },
}

/// One client's backlog: control messages (never dropped; few) and data (bounded, oldest
/// dropped first).
struct Outbox {
    queue: Mutex<OutQueue>,
    ready: Condvar,
}

#[derive(Default)]
struct OutQueue {
    control: VecDeque<String>,
    data: VecDeque<(u32, u64, Arc<[u8]>)>,
    data_bytes: usize,
    closed: bool,
}

struct ClientHandle {
    id: u64,
    outbox: Outbox,
    /// channel id → subscription id
    subscriptions: Mutex<HashMap<u32, u32>>,
    /// To unblock its thread on shutdown.
    stream: TcpStream,
}

/// One channel's latched messages: key (empty, or a `/tf` child frame) → (time, bytes).
type Latched = BTreeMap<String, (u64, Arc<[u8]>)>;

#[derive(Default)]
struct Registry {
    channels: Vec<ChannelInfo>,
    /// (topic, schema name) → channel id
    by_topic: HashMap<(String, String), u32>,
    /// channel id → the latched messages (key → (time, bytes)): the last of the topic, or of
    /// each `/tf` child frame
    latched: HashMap<u32, Latched>,
    clients: Vec<Arc<ClientHandle>>,
}

struct Shared {
    options: LiveOptions,
    registry: Mutex<Registry>,
    stop: AtomicBool,
    published: AtomicU64,
    sent: AtomicU64,
    dropped: AtomicU64,
    clients_seen: AtomicU64,
    publish_nanos: AtomicU64,
    session: String,
}

/// The running live view. Dropping it stops it (clients are disconnected).
pub struct LiveServer {
    shared: Arc<Shared>,
    addr: SocketAddr,
    acceptor: Option<JoinHandle<()>>,
    workers: Arc<Mutex<Vec<JoinHandle<()>>>>,
}

/// What an episode publishes through: cheap to clone, never blocks.
#[derive(Clone)]
pub struct LiveTap {
    shared: Arc<Shared>,
}

impl std::fmt::Debug for LiveTap {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LiveTap").finish_non_exhaustive()
    }
}

impl std::fmt::Debug for LiveServer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LiveServer")
            .field("addr", &self.addr)
            .field("stats", &self.stats())
            .finish()
    }
}

impl LiveServer {
    /// Binds `options.addr` (port 0 picks a free port: see [`LiveServer::addr`]) and starts
    /// serving.
    pub fn start(options: LiveOptions) -> Result<Self, LiveError> {
        let listener = TcpListener::bind(options.addr).map_err(|source| LiveError::Bind {
            addr: options.addr,
            source,
        })?;
        let addr = listener.local_addr().map_err(|source| LiveError::Bind {
            addr: options.addr,
            source,
        })?;
        listener
            .set_nonblocking(true)
            .map_err(|source| LiveError::Bind { addr, source })?;
        let shared = Arc::new(Shared {
            options,
            registry: Mutex::new(Registry::default()),
            stop: AtomicBool::new(false),
            published: AtomicU64::new(0),
            sent: AtomicU64::new(0),
            dropped: AtomicU64::new(0),
            clients_seen: AtomicU64::new(0),
            publish_nanos: AtomicU64::new(0),
            session: std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map(|d| d.as_millis())
                .unwrap_or(0)
                .to_string(),
        });
        let workers: Arc<Mutex<Vec<JoinHandle<()>>>> = Arc::default();
        let acceptor = {
            let shared = shared.clone();
            let workers = workers.clone();
            std::thread::Builder::new()
                .name("live-accept".into())
                .spawn(move || accept_loop(listener, shared, workers))
                .map_err(LiveError::Thread)?
        };
        Ok(Self {
            shared,
            addr,
            acceptor: Some(acceptor),
            workers,
        })
    }

    /// The address it listens on.
    pub fn addr(&self) -> SocketAddr {
        self.addr
    }

    /// A tap for an episode log.
    pub fn tap(&self) -> LiveTap {
        LiveTap {
            shared: self.shared.clone(),
        }
    }

    /// Clients connected now.
    pub fn clients(&self) -> usize {
        lock(&self.shared.registry).clients.len()
    }

    /// Waits until a client is connected, or `timeout` passes; whether one is.
    pub fn wait_for_client(&self, timeout: Duration) -> bool {
        let t0 = Instant::now();
        loop {
            if self.clients() > 0 {
                return true;
            }
            if t0.elapsed() >= timeout || self.shared.stop.load(Ordering::Relaxed) {
                return false;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    pub fn stats(&self) -> LiveStats {
        self.shared.stats()
    }

    /// Stops serving: gives the clients up to `LiveServer::DRAIN` to receive what waits for
    /// them (the end of the episode: its trajectory and result), then disconnects them and
    /// joins the threads; the final counts.
    pub fn shutdown(mut self) -> LiveStats {
        let t0 = Instant::now();
        while t0.elapsed() < Self::DRAIN && self.backlog() > 0 {
            std::thread::sleep(Duration::from_millis(10));
        }
        self.stop_inner();
        self.stats()
    }

    /// How long [`LiveServer::shutdown`] waits for clients to take what is queued for them.
    pub const DRAIN: Duration = Duration::from_secs(1);

    /// Messages queued for clients and not yet written.
    fn backlog(&self) -> usize {
        lock(&self.shared.registry)
            .clients
            .iter()
            .map(|c| {
                let q = lock(&c.outbox.queue);
                q.data.len() + q.control.len()
            })
            .sum()
    }

    fn stop_inner(&mut self) {
        self.shared.stop.store(true, Ordering::Relaxed);
        // ask each client's thread to end (it finishes the write in progress and sends a
        // close frame); those still blocked on a stalled socket after a moment are cut off
        let clients: Vec<Arc<ClientHandle>> = lock(&self.shared.registry).clients.clone();
        for c in &clients {
            mark_closed(c);
        }
        let t0 = Instant::now();
        while t0.elapsed() < Duration::from_millis(300) && self.clients() > 0 {
            std::thread::sleep(Duration::from_millis(10));
        }
        for c in lock(&self.shared.registry).clients.drain(..) {
            close(&c);
        }
        if let Some(a) = self.acceptor.take() {
            let _ = a.join();
        }
        let workers: Vec<_> = lock(&self.workers).drain(..).collect();
        for w in workers {
            let _ = w.join();
        }
    }
}

impl Drop for LiveServer {
    fn drop(&mut self) {
        self.stop_inner();
    }
}

/// Tells a client's thread to end once its current write is done.
fn mark_closed(c: &ClientHandle) {
    let mut q = lock(&c.outbox.queue);
    q.closed = true;
    drop(q);
    c.outbox.ready.notify_all();
}

/// Ends a client now: its socket is shut, which also ends a write blocked on it.
fn close(c: &ClientHandle) {
    mark_closed(c);
    let _ = c.stream.shutdown(std::net::Shutdown::Both);
}

fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    // a panicking client thread must not take the episode down with it
    m.lock().unwrap_or_else(|p| p.into_inner())
}

impl Shared {
    fn stats(&self) -> LiveStats {
        LiveStats {
            published: self.published.load(Ordering::Relaxed),
            sent: self.sent.load(Ordering::Relaxed),
            dropped: self.dropped.load(Ordering::Relaxed),
            clients: self.clients_seen.load(Ordering::Relaxed),
            publish_nanos: self.publish_nanos.load(Ordering::Relaxed),
        }
    }

    fn push_data(&self, c: &ClientHandle, subscription: u32, t_ns: u64, payload: Arc<[u8]>) {
        let mut q = lock(&c.outbox.queue);
        if q.closed {
            return;
        }
        let (max_n, max_bytes) = (
            self.options.client_backlog.max(1),
            self.options.client_bytes.max(1),
        );
        while !q.data.is_empty()
            && (q.data.len() >= max_n || q.data_bytes + payload.len() > max_bytes)
        {
            if let Some((_, _, old)) = q.data.pop_front() {
                q.data_bytes -= old.len();
                self.dropped.fetch_add(1, Ordering::Relaxed);
            }
        }
        q.data_bytes += payload.len();
        q.data.push_back((subscription, t_ns, payload));
        drop(q);
        c.outbox.ready.notify_one();
    }

    fn push_control(&self, c: &ClientHandle, text: String) {
        let mut q = lock(&c.outbox.queue);
        if !q.closed {
            q.control.push_back(text);
            drop(q);
            c.outbox.ready.notify_one();
        }
    }
}

impl LiveTap {
    /// The channel for `topic` with this schema (advertised to every client on first use).
    /// A schema that is not UTF-8 text (a protobuf descriptor set) is sent base64-encoded.
    pub fn advertise(
        &self,
        topic: &str,
        schema_name: &str,
        schema_encoding: &str,
        schema: &[u8],
        message_encoding: &str,
    ) -> u32 {
        let mut reg = lock(&self.shared.registry);
        let key = (topic.to_string(), schema_name.to_string());
        if let Some(&id) = reg.by_topic.get(&key) {
            return id;
        }
        let id = reg.channels.len() as u32 + 1;
        let schema = if schema_encoding == "protobuf" || schema_encoding == "ros2msg-binary" {
            base64::engine::general_purpose::STANDARD.encode(schema)
        } else {
            String::from_utf8_lossy(schema).into_owned()
        };
        let ch = ChannelInfo {
            id,
            topic: topic.into(),
            message_encoding: message_encoding.into(),
            schema_name: schema_name.into(),
            schema_encoding: schema_encoding.into(),
            schema,
        };
        let advert = json!({"op": "advertise", "channels": [ch.advert()]}).to_string();
        reg.channels.push(ch);
        reg.by_topic.insert(key, id);
        for c in &reg.clients {
            self.shared.push_control(c, advert.clone());
        }
        id
    }

    /// One message on a channel of [`LiveTap::advertise`]: latched, and queued for every
    /// client subscribed to it (a full backlog drops its oldest message). Never blocks on a
    /// client.
    pub fn publish(&self, channel: u32, t_ns: u64, data: &[u8]) {
        let t0 = Instant::now();
        self.publish_inner(channel, t_ns, data);
        self.shared
            .publish_nanos
            .fetch_add(t0.elapsed().as_nanos() as u64, Ordering::Relaxed);
    }

    fn publish_inner(&self, channel: u32, t_ns: u64, data: &[u8]) {
        self.shared.published.fetch_add(1, Ordering::Relaxed);
        let payload: Arc<[u8]> = Arc::from(data);
        let mut reg = lock(&self.shared.registry);
        let Some(ch) = reg.channels.get(channel.wrapping_sub(1) as usize) else {
            return;
        };
        let key = if ch.schema_name == "foxglove.FrameTransform" {
            FrameTransform::decode(data)
                .map(|t| t.child_frame_id)
                .unwrap_or_default()
        } else {
            String::new()
        };
        reg.latched
            .entry(channel)
            .or_default()
            .insert(key, (t_ns, payload.clone()));
        let targets: Vec<(Arc<ClientHandle>, u32)> = reg
            .clients
            .iter()
            .filter_map(|c| {
                let sub = *lock(&c.subscriptions).get(&channel)?;
                Some((c.clone(), sub))
            })
            .collect();
        drop(reg);
        for (c, sub) in targets {
            self.shared.push_data(&c, sub, t_ns, payload.clone());
        }
    }

    pub fn stats(&self) -> LiveStats {
        self.shared.stats()
    }
}

fn accept_loop(
    listener: TcpListener,
    shared: Arc<Shared>,
    workers: Arc<Mutex<Vec<JoinHandle<()>>>>,
) {
    let mut next_id = 1u64;
    while !shared.stop.load(Ordering::Relaxed) {
        match listener.accept() {
            Ok((stream, _peer)) => {
                let id = next_id;
                next_id += 1;
                let shared = shared.clone();
                let spawned = std::thread::Builder::new()
                    .name(format!("live-client-{id}"))
                    .spawn(move || serve_client(stream, id, shared));
                if let Ok(h) = spawned {
                    let mut w = lock(&workers);
                    w.retain(|h| !h.is_finished());
                    w.push(h);
                }
            }
            Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => {
                std::thread::sleep(Duration::from_millis(20));
            }
            Err(_) => std::thread::sleep(Duration::from_millis(20)),
        }
    }
}

/// The subprotocol to answer a client's offer with.
fn choose_subprotocol(offered: Option<&str>) -> Option<&'static str> {
    let offered: Vec<&str> = offered.unwrap_or("").split(',').map(str::trim).collect();
    SUBPROTOCOLS.iter().copied().find(|p| offered.contains(p))
}

fn serve_client(stream: TcpStream, id: u64, shared: Arc<Shared>) {
    let _ = stream.set_nonblocking(false);
    let _ = stream.set_nodelay(true);
    let _ = stream.set_read_timeout(Some(Duration::from_secs(5)));
    let Ok(handle_stream) = stream.try_clone() else {
        return;
    };
    let callback = |req: &Request, mut resp: Response| -> Result<Response, ErrorResponse> {
        let offered = req
            .headers()
            .get("Sec-WebSocket-Protocol")
            .and_then(|v| v.to_str().ok());
        match choose_subprotocol(offered) {
            Some(p) => {
                resp.headers_mut().insert(
                    "Sec-WebSocket-Protocol",
                    tungstenite::http::HeaderValue::from_static(p),
                );
                Ok(resp)
            }
            None => {
                let mut e = ErrorResponse::new(Some(format!(
                    "offer one of the subprotocols {SUBPROTOCOLS:?}"
                )));
                *e.status_mut() = tungstenite::http::StatusCode::BAD_REQUEST;
                Err(e)
            }
        }
    };
    let Ok(mut ws) = tungstenite::accept_hdr(stream, callback) else {
        return;
    };
    // from here: short read timeouts, so that the loop alternates writing and reading
    let _ = ws
        .get_ref()
        .set_read_timeout(Some(Duration::from_millis(2)));
    let client = Arc::new(ClientHandle {
        id,
        outbox: Outbox {
            queue: Mutex::new(OutQueue::default()),
            ready: Condvar::new(),
        },
        subscriptions: Mutex::new(HashMap::new()),
        stream: handle_stream,
    });
    {
        let mut reg = lock(&shared.registry);
        if shared.stop.load(Ordering::Relaxed) {
            return;
        }
        let info = json!({"op": "serverInfo", "name": "panonav",
            "capabilities": [], "supportedEncodings": [], "metadata": {},
            "sessionId": shared.session});
        shared.push_control(&client, info.to_string());
        if !reg.channels.is_empty() {
            let adverts: Vec<_> = reg.channels.iter().map(ChannelInfo::advert).collect();
            shared.push_control(
                &client,
                json!({"op": "advertise", "channels": adverts}).to_string(),
            );
        }
        reg.clients.push(client.clone());
        shared.clients_seen.fetch_add(1, Ordering::Relaxed);
    }
    let _ = client_loop(&mut ws, &client, &shared);
    close(&client);
    lock(&shared.registry).clients.retain(|c| c.id != id);
    let _ = ws.close(None);
    let _ = ws.flush();
}

fn client_loop(
    ws: &mut tungstenite::WebSocket<TcpStream>,
    client: &Arc<ClientHandle>,
    shared: &Arc<Shared>,
) -> Result<(), tungstenite::Error> {
    loop {
        // write what waits (control first), blocking on the socket if the client is slow:
        // only this thread waits, the backlog meanwhile drops its oldest data
        let batch: Vec<Out> = {
            let mut q = lock(&client.outbox.queue);
            if q.control.is_empty() && q.data.is_empty() && !q.closed {
                q = client
                    .outbox
                    .ready
                    .wait_timeout(q, Duration::from_millis(10))
                    .map(|(g, _)| g)
                    .unwrap_or_else(|p| p.into_inner().0);
            }
            if q.closed {
                return Ok(());
            }
            let mut out: Vec<Out> = q.control.drain(..).map(Out::Text).collect();
            let n = q.data.len().min(16);
            for (subscription, t_ns, payload) in q.data.drain(..n) {
                out.push(Out::Data {
                    subscription,
                    t_ns,
                    payload,
                });
            }
            q.data_bytes = q.data.iter().map(|d| d.2.len()).sum();
            out
        };
        let wrote = !batch.is_empty();
        for m in batch {
            let msg = match m {
                Out::Text(t) => Message::text(t),
                Out::Data {
                    subscription,
                    t_ns,
                    payload,
                } => {
                    let mut b = Vec::with_capacity(13 + payload.len());
                    b.push(0x01);
                    b.extend_from_slice(&subscription.to_le_bytes());
                    b.extend_from_slice(&t_ns.to_le_bytes());
                    b.extend_from_slice(&payload);
                    shared.sent.fetch_add(1, Ordering::Relaxed);
                    Message::binary(b)
                }
            };
            ws.write(msg)?;
        }
        if wrote {
            ws.flush()?;
        }
        // read what the client sent
        loop {
            match ws.read() {
                Ok(Message::Text(t)) => on_client_text(t.as_str(), client, shared),
                Ok(Message::Close(_)) => return Ok(()),
                Ok(_) => {}
                Err(tungstenite::Error::Io(e))
                    if matches!(
                        e.kind(),
                        std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                    ) =>
                {
                    break
                }
                Err(e) => return Err(e),
            }
        }
    }
}

/// `subscribe` and `unsubscribe`; anything else is ignored (the server advertises no
/// capabilities).
fn on_client_text(text: &str, client: &Arc<ClientHandle>, shared: &Arc<Shared>) {
    let Ok(v) = serde_json::from_str::<serde_json::Value>(text) else {
        return;
    };
    match v.get("op").and_then(|o| o.as_str()) {
        Some("subscribe") => {
            let reg = lock(&shared.registry);
            for s in v
                .get("subscriptions")
                .and_then(|s| s.as_array())
                .into_iter()
                .flatten()
            {
                let (Some(sub), Some(ch)) = (
                    s.get("id").and_then(|x| x.as_u64()),
                    s.get("channelId").and_then(|x| x.as_u64()),
                ) else {
                    continue;
                };
                let (sub, ch) = (sub as u32, ch as u32);
                if ch == 0 || ch as usize > reg.channels.len() {
                    continue;
                }
                lock(&client.subscriptions).insert(ch, sub);
                // what the channel last carried, so that a late viewer has it at once
                if let Some(latched) = reg.latched.get(&ch) {
                    for (t, data) in latched.values() {
                        shared.push_data(client, sub, *t, data.clone());
                    }
                }
            }
        }
        Some("unsubscribe") => {
            let ids: Vec<u64> = v
                .get("subscriptionIds")
                .and_then(|s| s.as_array())
                .into_iter()
                .flatten()
                .filter_map(|x| x.as_u64())
                .collect();
            lock(&client.subscriptions).retain(|_, sub| !ids.contains(&(*sub as u64)));
        }
        _ => {}
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_newer_subprotocol_is_preferred_and_unknown_ones_refused() {
        assert_eq!(
            choose_subprotocol(Some("foxglove.websocket.v1, foxglove.sdk.v1")),
            Some("foxglove.sdk.v1")
        );
        assert_eq!(
            choose_subprotocol(Some("foxglove.websocket.v1")),
            Some("foxglove.websocket.v1")
        );
        assert_eq!(choose_subprotocol(Some("chat")), None);
        assert_eq!(choose_subprotocol(None), None);
    }
}
