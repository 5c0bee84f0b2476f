//! The live view: an episode's log channels served while they are written, over the Foxglove
//! WebSocket protocol (the published `foxglove.websocket.v1`, and its newer name
//! `foxglove.sdk.v1`, which the Foxglove app offers), so that Foxglove or Lichtblick connected
//! to `ws://127.0.0.1:8765` shows the six views, dot images, transforms, pose, trajectory,
//! parses, decisions and memory as the episode runs.
//!
//! [`LiveServer::start`] binds the address and serves viewers on threads of its own; the
//! episode publishes through a [`LiveTap`] (attached to an [`crate::mcap_log::EpisodeLog`],
//! which forwards every message it writes). The episode never waits for a viewer: publishing
//! takes one lock that no viewer's thread holds across a socket call or a client's message, and
//! queues each message for the subscribed viewers in O(1). A viewer that falls behind loses
//! superseded messages first (the latest of every topic stays queued: `outbox.rs`), counted per
//! viewer. Everything a stranger on the port can make the server hold is bounded: the whole
//! handshake ([`HANDSHAKE_DEADLINE`], [`handshake::MAX_REQUEST_HEAD`]), a client message or
//! frame ([`MAX_CLIENT_MESSAGE`]), the connections ([`LiveOptions::max_viewers`], refused with
//! `503` over it), each viewer's queue ([`LiveOptions::client_backlog`] messages,
//! [`LiveOptions::client_bytes`] bytes, plus one write batch in the socket's buffer), and
//! shutdown ([`LiveServer::SHUTDOWN_BOUND`]); each connection's thread ends with it. A request
//! that is not a WebSocket upgrade gets an HTTP 400 with a sentence; a session ends with a
//! Close frame (1000 when the episode or evaluation ends).
//!
//! The last message of each topic (of `/tf`, each child frame's) is kept and sent to a viewer
//! when it subscribes, so a viewer that connects late still gets the camera calibrations, the
//! static camera transforms and the latest views.
//!
//! Wire format (ws-protocol's `foxglove.websocket.v1`; the Foxglove SDK's `foxglove.sdk.v1` is
//! the same message set under a new name, which its server negotiates alone): JSON text
//! messages `serverInfo`, `advertise` (channels with their schemas: protobuf descriptor sets
//! base64-encoded, JSON schemas as text) from the server; `subscribe`/`unsubscribe` from
//! viewers; binary `MessageData` frames: opcode 0x01, the subscription id (u32 LE), the log
//! time (u64 LE, ns since the episode's start) and the message bytes.

mod handshake;
mod outbox;
mod registry;
mod server;
mod session;

pub use handshake::MAX_REQUEST_HEAD;
pub use outbox::ViewerCounts;
pub use registry::{LiveTap, ViewerReport};
pub use server::LiveServer;

use std::net::SocketAddr;

/// A Foxglove (and Lichtblick) layout for an episode, live or from its MCAP log: the six views
/// (6 1 2 over 5 4 3, as the directions lie around the agent) with the dot matrices on a second
/// tab, the top-down map with the path so far (`/map/topdown`), the decision, memory and parse
/// records, and a plot of the geodesic distance to the goal. `panonav layout` prints it; import
/// it in the viewer with Layouts, Import from file.
pub const LAYOUT_JSON: &str = include_str!("../../assets/foxglove-layout.json");

/// The subprotocols the server negotiates, preferred first. Both name the same messages (the
/// Foxglove SDK's server speaks ws-protocol's v1 set under `foxglove.sdk.v1`, and accepts only
/// that name, so the current Foxglove app offers it); Lichtblick (since its PR #819) offers
/// both, `foxglove.websocket.v1` first; the npm `@foxglove/ws-protocol` client offers whatever
/// its socket was opened with.
pub const SUBPROTOCOLS: &[&str] = &["foxglove.sdk.v1", "foxglove.websocket.v1"];

/// A connection must complete its HTTP upgrade request within this time, or it is answered
/// `408` and closed (a slowloris handshake cannot hold a thread or the shutdown).
pub const HANDSHAKE_DEADLINE: std::time::Duration = std::time::Duration::from_secs(3);

/// The largest message (and frame) a viewer may send: a `subscribe` to every channel of an
/// episode is about 2 KiB. A larger one ends the session with close code 1009.
pub const MAX_CLIENT_MESSAGE: usize = 256 << 10;

/// The default of [`LiveOptions::max_viewers`] (`--live-max-viewers`).
pub const DEFAULT_MAX_VIEWERS: usize = 16;

/// The default address: loopback only, Foxglove's default port.
pub const DEFAULT_ADDR: &str = "127.0.0.1:8765";

/// How the live view serves.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LiveOptions {
    pub addr: SocketAddr,
    /// Data messages waiting for one viewer beyond which it is behind: its superseded messages
    /// are dropped, then its oldest.
    pub client_backlog: usize,
    /// Bytes of data messages waiting for one viewer beyond which it is behind (the same).
    pub client_bytes: usize,
    /// Connections served at once, handshaking or connected; more are answered `503`.
    pub max_viewers: usize,
}

impl LiveOptions {
    pub fn new(addr: SocketAddr) -> Self {
        Self {
            addr,
            client_backlog: 4096,
            client_bytes: 32 << 20,
            max_viewers: DEFAULT_MAX_VIEWERS,
        }
    }
}

/// Why the live view could not start.
#[derive(Debug, thiserror::Error)]
pub enum LiveError {
    #[error("cannot serve the live view on {addr}{}", bind_hint(.source))]
    Bind {
        addr: SocketAddr,
        #[source]
        source: std::io::Error,
    },
    #[error("cannot start the live view's thread")]
    Thread(#[source] std::io::Error),
}

fn bind_hint(e: &std::io::Error) -> &'static str {
    if e.kind() == std::io::ErrorKind::AddrInUse {
        " (in use: another `panonav run --live`, or a Foxglove bridge? choose another address \
         with --live HOST:PORT)"
    } else {
        " (choose another address with --live HOST:PORT)"
    }
}

/// What the live view did, for the summary line.
#[derive(Debug, Default, Clone, PartialEq, Eq, serde::Serialize)]
pub struct LiveStats {
    /// Messages the episode published.
    pub published: u64,
    /// Message frames written to viewers (over all viewers).
    pub sent: u64,
    /// Messages left out for a viewer behind because a newer one of the same topic replaced
    /// them (over all viewers).
    pub superseded: u64,
    /// Messages left out for a viewer behind with no newer one of their topic (over all).
    pub dropped: u64,
    /// Messages still queued for a viewer when its session closed (over all).
    pub unsent: u64,
    /// Connections that were served (handshake attempted).
    pub clients: u64,
    /// Connections refused over the cap.
    pub refused: u64,
    /// Time the episode spent publishing (copying, latching, queueing for viewers), in ns:
    /// all the live view can cost the episode's thread, with or without viewers.
    pub publish_nanos: u64,
    /// Each viewer's session (the first 64).
    pub viewers: Vec<ViewerReport>,
}

impl std::fmt::Display for LiveStats {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} messages published ({:.1} ms), {} sent to {} client(s), {} superseded and {} \
             dropped for viewers behind, {} unsent at close",
            self.published,
            self.publish_nanos as f64 / 1e6,
            self.sent,
            self.viewers.len(),
            self.superseded,
            self.dropped,
            self.unsent
        )?;
        if self.refused > 0 {
            write!(f, ", {} connections refused over the cap", self.refused)?;
        }
        for v in self.viewers.iter().take(8) {
            write!(
                f,
                "\n         viewer {} {} ({}): {} sent, {} superseded, {} dropped, {} unsent; {}",
                v.id,
                v.peer,
                v.subprotocol,
                v.counts.sent,
                v.counts.superseded,
                v.counts.dropped,
                v.counts.unsent,
                v.end
            )?;
        }
        if self.viewers.len() > 8 {
            write!(f, "\n         ... {} more viewers", self.viewers.len() - 8)?;
        }
        Ok(())
    }
}

fn lock<T>(m: &std::sync::Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    // a panicking viewer thread must not take the episode down with it
    m.lock().unwrap_or_else(|p| p.into_inner())
}

/// Parses `--live`'s value: `HOST:PORT`, `[V6]:PORT` or a bare `PORT` (on 127.0.0.1).
pub fn parse_addr(s: &str) -> Result<SocketAddr, panonav_sim::InvalidValue> {
    let s = s.trim();
    if let Ok(port) = s.parse::<u16>() {
        return Ok(SocketAddr::from(([127, 0, 0, 1], port)));
    }
    if let Ok(a) = s.parse::<SocketAddr>() {
        return Ok(a);
    }
    use std::net::ToSocketAddrs;
    match s.to_socket_addrs() {
        Ok(mut it) => it
            .next()
            .ok_or_else(|| format!("'{s}' resolves to no address").into()),
        Err(_) => Err(panonav_sim::InvalidValue(format!(
            "'{s}' is not an address: use HOST:PORT (e.g. 127.0.0.1:8765, [::1]:8765, \
             localhost:9000) or a PORT; a scene file goes before --live, or write --live=ADDR"
        ))),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn addresses_parse_and_bad_ones_say_why() {
        assert_eq!(
            parse_addr("9000").unwrap(),
            "127.0.0.1:9000".parse().unwrap()
        );
        assert_eq!(
            parse_addr("0.0.0.0:1").unwrap(),
            "0.0.0.0:1".parse().unwrap()
        );
        assert_eq!(parse_addr("[::1]:80").unwrap(), "[::1]:80".parse().unwrap());
        assert!(parse_addr("localhost:8765").unwrap().ip().is_loopback());
        for bad in ["scene.glb", "1.2.3.4", "99999", "host:port", ""] {
            let e = parse_addr(bad).unwrap_err();
            assert!(e.0.contains("not an address"), "{bad}: {e}");
        }
    }
}
