//! `serve --foxglove-port PORT`: every stream session's topics published live over the
//! Foxglove WebSocket protocol (subprotocol `foxglove.websocket.v1`), the server of the
//! `foxglove` crate on a port of its own, so the Foxglove app can open
//! `ws://HOST:PORT` and show the camera, floor mask, map, pose, path, plan and commands.
//!
//! Read-only: the server advertises no capability (no client publishing, services or
//! parameters). It is **not** behind the server's token: the protocol has no authentication,
//! so it is off by default and binds the host of `--bind`.
//!
//! Each session's channels are the recording's topics ([`groundnav_record::topics`], the
//! same schemas and the same encoded bytes as the MCAP file) under the prefix `/CAR` (the
//! hello's car id reduced to letters, digits, `-` and `_`), or `/CAR/SESSION` while another
//! session of the same car is live. They are advertised when the session opens and
//! unadvertised when it ends. The session's frames are only encoded while a client is
//! connected; the `foxglove` crate queues each client's messages (1024) and drops the oldest
//! for a slow client.

use super::record::file_safe;
use foxglove::{Context, PartialMetadata, RawChannel, WebSocketServer, WebSocketServerHandle};
use groundnav_record::messages::topic_schema;
use groundnav_record::{Message, SessionInfo, topics};
use std::collections::{BTreeMap, BTreeSet};
use std::sync::{Arc, Mutex};

/// The topics a served session publishes live: the recording's per-frame topics, less the
/// simulator's true pose.
pub const LIVE_TOPICS: [&str; 10] = [
    topics::CAR_FRAME,
    topics::CAMERA_IMAGE,
    topics::CAMERA_CALIBRATION,
    topics::FLOOR_MASK,
    topics::MAP,
    topics::POSE,
    topics::TF,
    topics::PATH,
    topics::PLAN,
    topics::COMMAND,
];

fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|p| p.into_inner())
}

/// The live server: its context (the channels) and handle.
pub struct Live {
    context: Arc<Context>,
    handle: Arc<WebSocketServerHandle>,
    prefixes: Arc<Mutex<BTreeSet<String>>>,
}

impl std::fmt::Debug for Live {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Live")
            .field("port", &self.port())
            .finish_non_exhaustive()
    }
}

impl Live {
    /// Starts the server on `host:port` (0: a free port) on the current tokio runtime.
    pub async fn start(host: &str, port: u16) -> Result<Self, String> {
        let context = Context::new();
        let handle = WebSocketServer::new()
            .name(concat!("groundnav ", env!("CARGO_PKG_VERSION")))
            .context(&context)
            .bind(host, port)
            .start()
            .await
            .map_err(|e| format!("the Foxglove server on {host}:{port}: {e}"))?;
        Ok(Self {
            context,
            handle: Arc::new(handle),
            prefixes: Arc::default(),
        })
    }

    /// The port it listens on.
    pub fn port(&self) -> u16 {
        self.handle.port()
    }

    /// Clients connected now.
    pub fn clients(&self) -> usize {
        self.handle.client_count()
    }

    /// Advertises `session`'s channels (see the module documentation for their names).
    pub fn open(&self, session: &SessionInfo) -> LiveSession {
        let car = file_safe(&session.hello.car_id);
        let prefix = {
            let mut taken = lock(&self.prefixes);
            let mut prefix = format!("/{car}");
            if taken.contains(&prefix) {
                let id = file_safe(session.session_id.as_deref().unwrap_or("session"));
                prefix = format!("/{car}/{id}");
            }
            taken.insert(prefix.clone());
            prefix
        };
        let mut channels = BTreeMap::new();
        for topic in LIVE_TOPICS {
            let Some((schema, encoding)) = topic_schema(topic) else {
                continue;
            };
            let built = self
                .context
                .channel_builder(format!("{prefix}{topic}"))
                .schema(schema)
                .message_encoding(encoding)
                .build_raw();
            match built {
                Ok(c) => {
                    channels.insert(topic, c);
                }
                Err(e) => tracing::warn!(topic, error = %e, "Foxglove channel not advertised"),
            }
        }
        LiveSession {
            prefix,
            channels,
            handle: self.handle.clone(),
            prefixes: self.prefixes.clone(),
        }
    }
}

/// Whether a Foxglove client is connected (cheap: read per frame by the pool job).
#[derive(Clone)]
pub struct WatchedFlag(Arc<WebSocketServerHandle>);

impl std::fmt::Debug for WatchedFlag {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_tuple("WatchedFlag").field(&self.watched()).finish()
    }
}

impl WatchedFlag {
    /// Whether a client is connected now.
    pub fn watched(&self) -> bool {
        self.0.client_count() > 0
    }
}

/// One session's live channels; unadvertised when dropped.
pub struct LiveSession {
    prefix: String,
    channels: BTreeMap<&'static str, Arc<RawChannel>>,
    handle: Arc<WebSocketServerHandle>,
    prefixes: Arc<Mutex<BTreeSet<String>>>,
}

impl std::fmt::Debug for LiveSession {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LiveSession")
            .field("prefix", &self.prefix)
            .finish_non_exhaustive()
    }
}

impl LiveSession {
    /// The topics' prefix (`/CAR` or `/CAR/SESSION`).
    pub fn prefix(&self) -> &str {
        &self.prefix
    }

    /// The flag the session's pool jobs read.
    pub fn watched_flag(&self) -> WatchedFlag {
        WatchedFlag(self.handle.clone())
    }

    /// Logs a frame's messages on their channels at `ns` (each goes only to the clients
    /// subscribed to it). Returns whether any client is connected.
    pub fn publish(&self, messages: &[Message], ns: u64) -> bool {
        if self.handle.client_count() == 0 {
            return false;
        }
        let at = PartialMetadata { log_time: Some(ns) };
        for m in messages {
            if let Some(c) = self.channels.get(m.topic) {
                c.log_with_meta(&m.data, at);
            }
        }
        true
    }
}

impl Drop for LiveSession {
    fn drop(&mut self) {
        for c in self.channels.values() {
            c.close();
        }
        lock(&self.prefixes).remove(&self.prefix);
    }
}
