//! The live view: an episode's log channels served while they are written, over the Foxglove
//! WebSocket protocol (the published `foxglove.websocket.v1`, and its newer name
//! `foxglove.sdk.v1`, which the Foxglove app offers), so that Foxglove or Lichtblick connected
//! to `ws://127.0.0.1:8765` shows the six views, dot images, transforms, pose, trajectory,
//! parses, decisions and memory as the episode runs.
//!
//! [`LiveServer::start`] binds the address and serves clients on threads of its own; the episode
//! publishes through a [`LiveTap`] (attached to an [`crate::mcap_log::EpisodeLog`], which
//! forwards every message it writes). Publishing never waits for a client: each client has a
//! bounded backlog ([`LiveOptions::client_backlog`] messages, [`LiveOptions::client_bytes`]
//! bytes) from which the oldest data messages are dropped, and counted, when the client reads
//! too slowly or not at all; its writer thread is the only one that blocks on its socket. The
//! last message of each topic (of `/tf`, each child frame's) is kept and sent to a client when
//! it subscribes, so a viewer that connects late still gets the camera calibrations, the static
//! camera transforms and the latest views.
//!
//! Wire format (ws-protocol): JSON text messages `serverInfo`, `advertise` (channels with their
//! schemas: protobuf descriptor sets base64-encoded, JSON schemas as text) from the server;
//! `subscribe`/`unsubscribe` from clients; binary `MessageData` frames: opcode 0x01, the
//! subscription id (u32 LE), the log time (u64 LE, ns since the episode's start) and the
//! message bytes.

mod server;

pub use server::{LiveServer, LiveTap};

use std::net::SocketAddr;

/// A Foxglove (and Lichtblick) layout for an episode, live or from its MCAP log: the six views
/// (6 1 2 over 5 4 3, as the directions lie around the agent) with the dot matrices on a second
/// tab, the top-down map with the path so far (`/map/topdown`), the decision, memory and parse
/// records, and a plot of the geodesic distance to the goal. `panonav layout` prints it; import
/// it in the viewer with Layouts, Import from file.
pub const LAYOUT_JSON: &str = include_str!("../../assets/foxglove-layout.json");

/// The subprotocols the server negotiates, preferred first.
pub const SUBPROTOCOLS: &[&str] = &["foxglove.sdk.v1", "foxglove.websocket.v1"];

/// The default address: loopback only, Foxglove's default port.
pub const DEFAULT_ADDR: &str = "127.0.0.1:8765";

/// How the live view serves.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LiveOptions {
    pub addr: SocketAddr,
    /// Data messages waiting for one client before its oldest are dropped.
    pub client_backlog: usize,
    /// Bytes of data messages waiting for one client before its oldest are dropped.
    pub client_bytes: usize,
}

impl LiveOptions {
    pub fn new(addr: SocketAddr) -> Self {
        Self {
            addr,
            client_backlog: 64,
            client_bytes: 32 << 20,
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
#[derive(Debug, Default, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub struct LiveStats {
    /// Messages the episode published.
    pub published: u64,
    /// Message frames written to clients (over all clients).
    pub sent: u64,
    /// Messages dropped from a client's backlog because it read too slowly (over all clients).
    pub dropped: u64,
    /// Clients that connected.
    pub clients: u64,
    /// Time the episode spent publishing (copying, latching, queueing for clients), in ns:
    /// all the live view can cost the episode's thread, with or without viewers.
    pub publish_nanos: u64,
}

impl std::fmt::Display for LiveStats {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} messages published ({:.1} ms), {} sent to {} client(s), {} dropped for slow \
             clients",
            self.published,
            self.publish_nanos as f64 / 1e6,
            self.sent,
            self.clients,
            self.dropped
        )
    }
}

/// Parses `--live`'s value: `HOST:PORT`, `[V6]:PORT` or a bare `PORT` (on 127.0.0.1).
pub fn parse_addr(s: &str) -> Result<SocketAddr, String> {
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
            .ok_or_else(|| format!("'{s}' resolves to no address")),
        Err(_) => Err(format!(
            "'{s}' is not an address: use HOST:PORT (e.g. 127.0.0.1:8765, [::1]:8765, \
             localhost:9000) or a PORT; a scene file goes before --live, or write --live=ADDR"
        )),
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
            assert!(e.contains("not an address"), "{bad}: {e}");
        }
    }
}
