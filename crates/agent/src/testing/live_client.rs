//! A minimal Foxglove WebSocket client for tests of the live view (and a reference for what a
//! viewer does): connect offering the subprotocol, read `serverInfo` and `advertise`,
//! subscribe, receive binary `MessageData` frames.

use std::collections::HashMap;
use std::net::{SocketAddr, TcpStream};
use std::time::{Duration, Instant};
use tungstenite::client::IntoClientRequest;
use tungstenite::Message;

/// An advertised channel as a client sees it.
#[derive(Debug, Clone, PartialEq)]
pub struct ClientChannel {
    pub id: u32,
    pub topic: String,
    pub encoding: String,
    pub schema_name: String,
    pub schema_encoding: String,
    pub schema: String,
}

/// A received message.
#[derive(Debug, Clone, PartialEq)]
pub struct Received {
    pub topic: String,
    pub schema_name: String,
    pub log_time: u64,
    pub data: Vec<u8>,
}

impl Received {
    /// The message as a Protobuf type (e.g. `foxglove::CompressedImage`).
    pub fn decode<M: prost::Message + Default>(&self) -> Result<M, prost::DecodeError> {
        M::decode(self.data.as_slice())
    }
    /// The message as JSON.
    pub fn json(&self) -> Result<serde_json::Value, serde_json::Error> {
        serde_json::from_slice(&self.data)
    }
}

/// What can go wrong in a test client.
#[derive(Debug, thiserror::Error)]
pub enum LiveClientError {
    #[error("websocket")]
    Ws(#[from] tungstenite::Error),
    #[error("io")]
    Io(#[from] std::io::Error),
    #[error("protocol: {0}")]
    Protocol(String),
    /// The server sent a Close frame (its code, if it gave one, and reason).
    #[error("closed by the server ({code:?}: {reason})")]
    Closed { code: Option<u16>, reason: String },
}

/// A connected client.
pub struct LiveClient {
    ws: tungstenite::WebSocket<TcpStream>,
    /// The subprotocol the server chose.
    pub subprotocol: String,
    /// The server's `serverInfo`.
    pub server_info: Option<serde_json::Value>,
    /// Advertised channels by id.
    pub channels: HashMap<u32, ClientChannel>,
    /// Subscription id → channel id.
    subscriptions: HashMap<u32, u32>,
    next_subscription: u32,
}

impl LiveClient {
    /// Connects to `ws://addr`, offering `subprotocol` (e.g. "foxglove.websocket.v1").
    pub fn connect(addr: SocketAddr, subprotocol: &str) -> Result<Self, LiveClientError> {
        let stream = TcpStream::connect_timeout(&addr, Duration::from_secs(5))?;
        stream.set_read_timeout(Some(Duration::from_secs(5)))?;
        let mut req = format!("ws://{addr}/").into_client_request()?;
        req.headers_mut().insert(
            "Sec-WebSocket-Protocol",
            subprotocol
                .parse()
                .map_err(|_| LiveClientError::Protocol("bad subprotocol".into()))?,
        );
        let (ws, resp) = tungstenite::client(req, stream).map_err(|e| match e {
            tungstenite::HandshakeError::Failure(e) => LiveClientError::Ws(e),
            tungstenite::HandshakeError::Interrupted(_) => {
                LiveClientError::Protocol("handshake interrupted".into())
            }
        })?;
        let chosen = resp
            .headers()
            .get("Sec-WebSocket-Protocol")
            .and_then(|v| v.to_str().ok())
            .unwrap_or("")
            .to_string();
        Ok(Self {
            ws,
            subprotocol: chosen,
            server_info: None,
            channels: HashMap::new(),
            subscriptions: HashMap::new(),
            next_subscription: 1,
        })
    }

    /// Subscribes to channels (by id) not subscribed yet.
    pub fn subscribe(&mut self, channel_ids: &[u32]) -> Result<(), LiveClientError> {
        let mut subs = Vec::new();
        for &c in channel_ids {
            if self.subscriptions.values().any(|&v| v == c) {
                continue;
            }
            let id = self.next_subscription;
            self.next_subscription += 1;
            self.subscriptions.insert(id, c);
            subs.push(serde_json::json!({"id": id, "channelId": c}));
        }
        if !subs.is_empty() {
            let msg = serde_json::json!({"op": "subscribe", "subscriptions": subs});
            self.ws.send(Message::text(msg.to_string()))?;
        }
        Ok(())
    }

    /// Subscribes to every channel advertised so far.
    pub fn subscribe_all(&mut self) -> Result<(), LiveClientError> {
        let ids: Vec<u32> = self.channels.keys().copied().collect();
        self.subscribe(&ids)
    }

    /// Reads for up to `timeout`: handles `serverInfo` and `advertise` (subscribing to new
    /// channels when `auto_subscribe`), and returns the first data message, if one came.
    pub fn next_message(
        &mut self,
        timeout: Duration,
        auto_subscribe: bool,
    ) -> Result<Option<Received>, LiveClientError> {
        let t0 = Instant::now();
        while t0.elapsed() < timeout {
            let left = timeout
                .saturating_sub(t0.elapsed())
                .max(Duration::from_millis(1));
            self.ws.get_ref().set_read_timeout(Some(left))?;
            let msg = match self.ws.read() {
                Ok(m) => m,
                Err(tungstenite::Error::Io(e))
                    if matches!(
                        e.kind(),
                        std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                    ) =>
                {
                    return Ok(None)
                }
                Err(e) => return Err(e.into()),
            };
            match msg {
                Message::Text(t) => {
                    let v: serde_json::Value = serde_json::from_str(t.as_str())
                        .map_err(|e| LiveClientError::Protocol(e.to_string()))?;
                    match v["op"].as_str() {
                        Some("serverInfo") => self.server_info = Some(v),
                        Some("advertise") => {
                            let mut new = Vec::new();
                            for c in v["channels"].as_array().into_iter().flatten() {
                                let ch = ClientChannel {
                                    id: c["id"].as_u64().unwrap_or(0) as u32,
                                    topic: c["topic"].as_str().unwrap_or("").into(),
                                    encoding: c["encoding"].as_str().unwrap_or("").into(),
                                    schema_name: c["schemaName"].as_str().unwrap_or("").into(),
                                    schema_encoding: c["schemaEncoding"]
                                        .as_str()
                                        .unwrap_or("")
                                        .into(),
                                    schema: c["schema"].as_str().unwrap_or("").into(),
                                };
                                new.push(ch.id);
                                self.channels.insert(ch.id, ch);
                            }
                            if auto_subscribe {
                                self.subscribe(&new)?;
                            }
                        }
                        _ => {}
                    }
                }
                Message::Binary(b) => {
                    if b.len() < 13 || b[0] != 0x01 {
                        continue;
                    }
                    let sub = u32::from_le_bytes([b[1], b[2], b[3], b[4]]);
                    let mut t = [0u8; 8];
                    t.copy_from_slice(&b[5..13]);
                    let ch = self
                        .subscriptions
                        .get(&sub)
                        .and_then(|c| self.channels.get(c))
                        .ok_or_else(|| {
                            LiveClientError::Protocol(format!(
                                "data for unknown subscription {sub}"
                            ))
                        })?;
                    return Ok(Some(Received {
                        topic: ch.topic.clone(),
                        schema_name: ch.schema_name.clone(),
                        log_time: u64::from_le_bytes(t),
                        data: b[13..].to_vec(),
                    }));
                }
                Message::Close(f) => {
                    return Err(LiveClientError::Closed {
                        code: f.as_ref().map(|f| u16::from(f.code)),
                        reason: f.map(|f| f.reason.to_string()).unwrap_or_default(),
                    })
                }
                _ => {}
            }
        }
        Ok(None)
    }

    /// The underlying socket (e.g. to stop reading and see what the server does).
    pub fn socket(&self) -> &TcpStream {
        self.ws.get_ref()
    }
}
