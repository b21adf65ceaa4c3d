//! A session's frames out of the server: recorded to MCAP (`serve --record DIR`, [`record`])
//! and published live over the Foxglove WebSocket protocol (`serve --foxglove-port`,
//! [`live`]).
//!
//! Neither may slow the car's session. After a frame is answered, the session's processing
//! loop offers a [`FrameOut`] (the frame as received, the command sent, and what the pool job
//! kept: mask, map, plan) to the session's [`SessionOutlet`] with a non-blocking send into a
//! bounded queue of [`QUEUE_FRAMES`]. A thread of the session's own (not the async runtime,
//! not the CPU pool) encodes each frame once ([`groundnav_record::FrameEncoder`]), writes the
//! messages to the recording and publishes the same bytes live. When the queue is full, the
//! frame is dropped and counted (`groundnav_outlet_frames_dropped_total`); the car's command
//! has long gone out. When the session ends, its outlet's queue closes, the thread writes what
//! is queued and finishes the file (its summary); on a graceful shutdown the server waits for
//! these threads ([`Outlets::wait_finished`]).

pub mod live;
pub mod record;

use groundnav_core::grid::OccupancyGrid;
use groundnav_protocol::{Command, FrameHeader};
use groundnav_record::{FrameEncoder, FrameRecord, MaskView, SessionInfo};
use prometheus_client::metrics::counter::Counter;
use prometheus_client::registry::Registry;
use std::sync::mpsc::{SyncSender, TrySendError};
use std::sync::{Arc, Condvar, Mutex, OnceLock};
use std::time::Duration;

/// Frames a session's outlet holds waiting for its thread; one more is dropped.
pub const QUEUE_FRAMES: usize = 16;

/// What the pool job kept of a frame for the outlet (only when it is wanted).
#[derive(Debug, Clone)]
pub struct Seen {
    /// The mask's columns.
    pub width: u32,
    /// The mask's rows.
    pub height: u32,
    /// The floor mask, row-major, `true` = floor.
    pub floor: Vec<bool>,
    /// The session's map after the frame.
    pub map: OccupancyGrid,
    /// The plan followed after the frame, metres.
    pub plan_m: Vec<[f64; 2]>,
}

/// One answered frame for the outlet.
#[derive(Debug, Clone)]
pub struct FrameOut {
    /// The frame's header as the car sent it.
    pub header: FrameHeader,
    /// When the frame arrived, nanoseconds since the Unix epoch.
    pub stamp_ns: u64,
    /// The image as the car sent it.
    pub image: axum::body::Bytes,
    /// What the pool job kept (`None` for a frame the server was too busy to look at).
    pub seen: Option<Seen>,
    /// The command the car got.
    pub command: Command,
}

/// The outlets' counters, registered with the server's metrics.
#[derive(Debug, Clone, Default)]
pub struct OutletCounters {
    recorded_frames: Counter,
    recorded_messages: Counter,
    published_frames: Counter,
    dropped: Counter,
    failed: Counter,
}

impl OutletCounters {
    /// Counters registered in `registry`.
    pub fn register(registry: &mut Registry) -> Self {
        let c = Self::default();
        let entries = [
            (
                "groundnav_recorded_frames",
                "Stream frames written to a recording (serve --record)",
                &c.recorded_frames,
            ),
            (
                "groundnav_recorded_messages",
                "MCAP messages written to recordings (one per topic per frame)",
                &c.recorded_messages,
            ),
            (
                "groundnav_foxglove_frames_published",
                "Stream frames published over the Foxglove WebSocket protocol",
                &c.published_frames,
            ),
            (
                "groundnav_outlet_frames_dropped",
                "Stream frames neither recorded nor published because the session's outlet thread was behind",
                &c.dropped,
            ),
            (
                "groundnav_record_failures",
                "Recordings stopped by a write error (the session goes on unrecorded)",
                &c.failed,
            ),
        ];
        for (name, help, counter) in entries {
            registry.register(name, help, counter.clone());
        }
        c
    }

    /// Frames written to recordings so far.
    pub fn recorded_frames(&self) -> u64 {
        self.recorded_frames.get()
    }

    /// Frames dropped by full outlet queues so far.
    pub fn dropped(&self) -> u64 {
        self.dropped.get()
    }
}

/// Outlet threads running, and a wait for them to end.
#[derive(Debug, Default)]
struct Running {
    count: Mutex<usize>,
    ended: Condvar,
}

impl Running {
    fn lock(&self) -> std::sync::MutexGuard<'_, usize> {
        self.count.lock().unwrap_or_else(|p| p.into_inner())
    }
}

/// Decrements the running count when an outlet thread ends, however it ends.
struct RunningGuard(Arc<Running>);

impl Drop for RunningGuard {
    fn drop(&mut self) {
        *self.0.lock() -= 1;
        self.0.ended.notify_all();
    }
}

/// The server's outlets: recordings and the live Foxglove server, both optional.
#[derive(Debug, Default)]
pub struct Outlets {
    record: Option<record::Recordings>,
    live: OnceLock<live::Live>,
    counters: OutletCounters,
    running: Arc<Running>,
}

impl Outlets {
    /// Outlets recording per `record` (if any), counting in `counters`; the live server is
    /// started apart ([`start_live`](Self::start_live)).
    pub fn new(record: Option<record::RecordConfig>, counters: OutletCounters) -> Self {
        Self {
            record: record.map(record::Recordings::new),
            live: OnceLock::new(),
            counters,
            running: Arc::default(),
        }
    }

    /// Starts the Foxglove WebSocket server on `host:port` (0: any free port) on the current
    /// runtime; returns the port it listens on.
    pub async fn start_live(&self, host: &str, port: u16) -> Result<u16, String> {
        let started = live::Live::start(host, port).await?;
        let port = started.port();
        self.live
            .set(started)
            .map_err(|_| "the Foxglove server is already started".to_string())?;
        Ok(port)
    }

    /// The live server, when started.
    pub fn live(&self) -> Option<&live::Live> {
        self.live.get()
    }

    /// The recordings, when `--record` is set.
    pub fn recordings(&self) -> Option<&record::Recordings> {
        self.record.as_ref()
    }

    /// The outlets' counters.
    pub fn counters(&self) -> &OutletCounters {
        &self.counters
    }

    /// An outlet for a session (`None` when neither recording nor live view is on). The
    /// thread starts now; the recording's file is created on it.
    pub fn open(&self, session: SessionInfo) -> Option<SessionOutlet> {
        let recording = self.record.as_ref().map(|r| r.session_file(&session));
        let live = self.live.get().map(|l| l.open(&session));
        if recording.is_none() && live.is_none() {
            return None;
        }
        let watched = live.as_ref().map(|l| l.watched_flag());
        let (tx, rx) = std::sync::mpsc::sync_channel::<FrameOut>(QUEUE_FRAMES);
        *self.running.lock() += 1;
        let guard = RunningGuard(self.running.clone());
        let counters = self.counters.clone();
        let id = session.session_id.clone().unwrap_or_default();
        let spawned = std::thread::Builder::new()
            .name("groundnav-outlet".into())
            .spawn(move || {
                let _guard = guard;
                run(rx, session, recording, live, &counters);
            });
        if let Err(e) = spawned {
            // The closure (and its guard) is dropped with the error: the count stays right.
            tracing::warn!(session = %id, error = %e, "no outlet thread: the session goes unrecorded");
            return None;
        }
        Some(SessionOutlet {
            tx,
            recording: self.record.is_some(),
            watched,
            counters: self.counters.clone(),
        })
    }

    /// Waits up to `timeout` for every outlet thread to end (each ends once its session has
    /// closed and its queue is written); returns whether they all did.
    pub fn wait_finished(&self, timeout: Duration) -> bool {
        let guard = self.running.lock();
        let (guard, _) = self
            .running
            .ended
            .wait_timeout_while(guard, timeout, |n| *n > 0)
            .unwrap_or_else(|p| p.into_inner());
        *guard == 0
    }
}

/// A session's side of its outlet: frames offered without waiting.
#[derive(Debug)]
pub struct SessionOutlet {
    tx: SyncSender<FrameOut>,
    recording: bool,
    watched: Option<live::WatchedFlag>,
    counters: OutletCounters,
}

impl SessionOutlet {
    /// Whether the next frame's mask, map and plan are wanted: always while recording, else
    /// while a Foxglove client is connected.
    pub fn wants_frame(&self) -> bool {
        self.recording || self.watched.as_ref().is_some_and(|w| w.watched())
    }

    /// Offers a frame to the outlet's thread; never waits (a full queue drops it, counted).
    pub fn offer(&self, frame: FrameOut) {
        if !self.wants_frame() {
            return;
        }
        match self.tx.try_send(frame) {
            Ok(()) => {}
            Err(TrySendError::Full(_)) | Err(TrySendError::Disconnected(_)) => {
                self.counters.dropped.inc();
            }
        }
    }
}

/// The outlet's thread: every frame encoded once, recorded and published, until the session's
/// side closes; then the recording is finished.
fn run(
    rx: std::sync::mpsc::Receiver<FrameOut>,
    session: SessionInfo,
    mut recording: Option<record::SessionFile>,
    live: Option<live::LiveSession>,
    counters: &OutletCounters,
) {
    let mut encoder = FrameEncoder::new();
    let id = session.session_id.clone().unwrap_or_default();
    if let Some(r) = recording.as_mut()
        && let Err(e) = r.create()
    {
        tracing::warn!(session = %id, error = %e, "recording not started");
        counters.failed.inc();
        recording = None;
    }
    for frame in rx {
        let mask = frame.seen.as_ref().map(|s| MaskView {
            width: s.width,
            height: s.height,
            floor: &s.floor,
        });
        let record = FrameRecord {
            header: frame.header,
            stamp_ns: frame.stamp_ns,
            image: &frame.image,
            mask,
            map: frame.seen.as_ref().map(|s| &s.map),
            plan_m: frame.seen.as_ref().map(|s| s.plan_m.as_slice()),
            command: Some(&frame.command),
            true_pose: None,
        };
        let messages = match encoder.encode(&record, &session) {
            Ok(m) => m,
            Err(e) => {
                tracing::warn!(session = %id, seq = frame.header.seq, error = %e, "frame not encoded");
                counters.dropped.inc();
                continue;
            }
        };
        if let Some(r) = recording.as_mut() {
            match r.write(&messages, frame.stamp_ns, frame.header.seq) {
                Ok(()) => {
                    counters.recorded_frames.inc();
                    counters.recorded_messages.inc_by(messages.len() as u64);
                }
                Err(e) => {
                    tracing::warn!(session = %id, error = %e, "recording stopped");
                    counters.failed.inc();
                    recording = None;
                }
            }
        }
        if let Some(l) = &live
            && l.publish(&messages, frame.stamp_ns)
        {
            counters.published_frames.inc();
        }
    }
    if let Some(r) = recording
        && let Err(e) = r.finish()
    {
        tracing::warn!(session = %id, error = %e, "recording not finished");
        counters.failed.inc();
    }
}
