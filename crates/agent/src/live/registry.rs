//! The channels advertised so far, the latched messages (the last of each topic; of `/tf`, of
//! each child frame) and the connected viewers, behind one lock that is held only for O(1)
//! work per viewer (never across a socket call or a client's message): [`LiveTap`] publishes
//! through it from the episode's thread, a viewer's own thread takes snapshots of it.

use super::outbox::{Inlet, Pending, ViewerCounts};
use super::LiveStats;
use crate::mcap_log::foxglove::FrameTransform;
use base64::Engine as _;
use prost::Message as _;
use serde_json::json;
use std::collections::{BTreeMap, HashMap};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Instant;

/// An advertised channel.
#[derive(Debug, Clone)]
pub(super) struct ChannelInfo {
    pub id: u32,
    topic: String,
    message_encoding: String,
    schema_name: String,
    schema_encoding: String,
    /// As the protocol sends it: base64 for binary (protobuf) schemas, else the text.
    schema: String,
}

impl ChannelInfo {
    pub fn advert(&self) -> serde_json::Value {
        json!({"id": self.id, "topic": self.topic, "encoding": self.message_encoding,
               "schemaName": self.schema_name, "schema": self.schema,
               "schemaEncoding": self.schema_encoding})
    }
}

/// A connected viewer as the episode's side sees it: its outbox and subscriptions.
pub(super) struct Viewer {
    pub id: u64,
    pub peer: String,
    pub subprotocol: &'static str,
    pub outbox: Inlet,
    /// channel id → subscription id
    pub subscriptions: Mutex<HashMap<u32, u32>>,
}

/// What a viewer's session did, reported when it ends.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize)]
pub struct ViewerReport {
    pub id: u64,
    pub peer: String,
    pub subprotocol: String,
    #[serde(flatten)]
    pub counts: ViewerCounts,
    /// How the session ended, e.g. "closed by the server (1000)", "closed by the viewer".
    pub end: String,
}

/// One channel's latched messages: key (empty, or a `/tf` child frame) → (time, bytes).
type Latched = BTreeMap<Arc<str>, (u64, Arc<[u8]>)>;

#[derive(Default)]
struct Registry {
    channels: Vec<ChannelInfo>,
    /// (topic, schema name) → channel id
    by_topic: HashMap<(String, String), u32>,
    /// channel id → its latched messages
    latched: HashMap<u32, Latched>,
    viewers: Vec<Arc<Viewer>>,
}

/// Reports kept of ended sessions (the first ones; the counts of all are in the totals).
const REPORTS_KEPT: usize = 64;

/// Everything the server's threads and the taps share.
pub(super) struct Shared {
    pub options: super::LiveOptions,
    registry: Mutex<Registry>,
    /// Set when the server stops: the acceptor and handshakes end.
    pub stop: AtomicBool,
    published: AtomicU64,
    publish_nanos: AtomicU64,
    pub connections_seen: AtomicU64,
    pub refused: AtomicU64,
    ended: Mutex<(Vec<ViewerReport>, ViewerCounts, u64)>,
    pub session: String,
}

impl Shared {
    pub fn new(options: super::LiveOptions) -> Self {
        Self {
            options,
            registry: Mutex::new(Registry::default()),
            stop: AtomicBool::new(false),
            published: AtomicU64::new(0),
            publish_nanos: AtomicU64::new(0),
            connections_seen: AtomicU64::new(0),
            refused: AtomicU64::new(0),
            ended: Mutex::new((Vec::new(), ViewerCounts::default(), 0)),
            session: std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map(|d| d.as_millis())
                .unwrap_or(0)
                .to_string(),
        }
    }

    fn reg(&self) -> std::sync::MutexGuard<'_, Registry> {
        super::lock(&self.registry)
    }

    /// Adds a viewer after its handshake, with `serverInfo` and the channels advertised so far
    /// queued for it (what is advertised after this reaches it through [`LiveTap::advertise`]).
    /// `None` once the server is stopping.
    pub fn join(&self, viewer: Arc<Viewer>) -> Option<Arc<Viewer>> {
        let info = json!({"op": "serverInfo", "name": "panonav",
            "capabilities": [], "supportedEncodings": [],
            "metadata": {"fg-library": concat!("panonav ", env!("CARGO_PKG_VERSION"))},
            "sessionId": self.session});
        let mut reg = self.reg();
        if self.stop.load(Ordering::Relaxed) {
            return None;
        }
        viewer.outbox.push_control(info.to_string());
        if !reg.channels.is_empty() {
            let adverts: Vec<_> = reg.channels.iter().map(ChannelInfo::advert).collect();
            viewer
                .outbox
                .push_control(json!({"op": "advertise", "channels": adverts}).to_string());
        }
        reg.viewers.push(viewer.clone());
        Some(viewer)
    }

    /// Removes a viewer whose session ended, keeping its report.
    pub fn leave(&self, viewer: &Viewer, end: String) {
        self.reg().viewers.retain(|v| v.id != viewer.id);
        let counts = viewer.outbox.counts();
        let mut ended = super::lock(&self.ended);
        ended.1.sent += counts.sent;
        ended.1.superseded += counts.superseded;
        ended.1.dropped += counts.dropped;
        ended.1.unsent += counts.unsent;
        ended.2 += 1;
        if ended.0.len() < REPORTS_KEPT {
            ended.0.push(ViewerReport {
                id: viewer.id,
                peer: viewer.peer.clone(),
                subprotocol: viewer.subprotocol.to_string(),
                counts,
                end,
            });
        }
    }

    /// The connected viewers now (a snapshot).
    pub fn viewers(&self) -> Vec<Arc<Viewer>> {
        self.reg().viewers.clone()
    }

    /// Subscribes `viewer` to each channel of `subscriptions` (channel id → subscription id;
    /// unknown channels skipped) and queues what those channels latched, in one step under the
    /// lock, so that no message published meanwhile is missed or comes twice. O(the channels
    /// named, each at most once, and their latched messages: one each, or one per `/tf` child
    /// frame), whatever the size of the viewer's message.
    pub fn subscribe(&self, viewer: &Viewer, subscriptions: &BTreeMap<u32, u32>) {
        let reg = self.reg();
        let mut subs = super::lock(&viewer.subscriptions);
        for (&channel, &subscription) in subscriptions {
            if channel == 0 || channel as usize > reg.channels.len() {
                continue;
            }
            subs.insert(channel, subscription);
            for (k, (t_ns, payload)) in reg.latched.get(&channel).into_iter().flatten() {
                viewer.outbox.push_data(Pending {
                    subscription,
                    key: (channel, k.clone()),
                    t_ns: *t_ns,
                    payload: payload.clone(),
                });
            }
        }
    }

    pub fn stats(&self) -> LiveStats {
        let ended = super::lock(&self.ended);
        let mut totals = ended.1;
        let mut viewers = ended.0.clone();
        drop(ended);
        for v in self.viewers() {
            let c = v.outbox.counts();
            totals.sent += c.sent;
            totals.superseded += c.superseded;
            totals.dropped += c.dropped;
            totals.unsent += c.unsent;
            if viewers.len() < REPORTS_KEPT {
                viewers.push(ViewerReport {
                    id: v.id,
                    peer: v.peer.clone(),
                    subprotocol: v.subprotocol.to_string(),
                    counts: c,
                    end: "connected".into(),
                });
            }
        }
        viewers.sort_by_key(|v| v.id);
        LiveStats {
            published: self.published.load(Ordering::Relaxed),
            sent: totals.sent,
            superseded: totals.superseded,
            dropped: totals.dropped,
            unsent: totals.unsent,
            clients: self.connections_seen.load(Ordering::Relaxed)
                - self.refused.load(Ordering::Relaxed),
            refused: self.refused.load(Ordering::Relaxed),
            publish_nanos: self.publish_nanos.load(Ordering::Relaxed),
            viewers,
        }
    }
}

/// What an episode publishes through: cheap to clone, never blocks on a viewer.
#[derive(Clone)]
pub struct LiveTap {
    pub(super) shared: Arc<Shared>,
}

impl std::fmt::Debug for LiveTap {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LiveTap").finish_non_exhaustive()
    }
}

impl LiveTap {
    /// The channel for `topic` with this schema (advertised to every viewer on first use).
    /// A schema that is not UTF-8 text (a protobuf descriptor set) is sent base64-encoded.
    pub fn advertise(
        &self,
        topic: &str,
        schema_name: &str,
        schema_encoding: &str,
        schema: &[u8],
        message_encoding: &str,
    ) -> u32 {
        let mut reg = self.shared.reg();
        let key = (topic.to_string(), schema_name.to_string());
        if let Some(&id) = reg.by_topic.get(&key) {
            return id;
        }
        let id = reg.channels.len() as u32 + 1;
        let schema = if matches!(
            schema_encoding,
            "protobuf" | "flatbuffer" | "ros2msg-binary"
        ) {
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
        for v in &reg.viewers {
            v.outbox.push_control(advert.clone());
        }
        id
    }

    /// One message on a channel of [`LiveTap::advertise`]: latched, and queued for every
    /// viewer subscribed to it (a viewer behind loses superseded messages first). The lock it
    /// takes is held for a map insert and one O(1) queue push per subscribed viewer.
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
        let mut reg = self.shared.reg();
        let Some(ch) = reg.channels.get(channel.wrapping_sub(1) as usize) else {
            return;
        };
        let frame: Arc<str> = if ch.schema_name == "foxglove.FrameTransform" {
            FrameTransform::decode(data)
                .map(|t| Arc::from(t.child_frame_id))
                .unwrap_or_else(|_| Arc::from(""))
        } else {
            Arc::from("")
        };
        reg.latched
            .entry(channel)
            .or_default()
            .insert(frame.clone(), (t_ns, payload.clone()));
        let targets: Vec<(Arc<Viewer>, u32)> = reg
            .viewers
            .iter()
            .filter_map(|v| {
                let sub = *super::lock(&v.subscriptions).get(&channel)?;
                Some((v.clone(), sub))
            })
            .collect();
        drop(reg);
        for (v, subscription) in targets {
            v.outbox.push_data(Pending {
                subscription,
                key: (channel, frame.clone()),
                t_ns,
                payload: payload.clone(),
            });
        }
    }

    pub fn stats(&self) -> LiveStats {
        self.shared.stats()
    }
}
