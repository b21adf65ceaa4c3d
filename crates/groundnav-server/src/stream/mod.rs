//! `GET /v1/stream`: the car's WebSocket session (protocol: `groundnav-protocol`).
//!
//! # A session
//!
//! 1. The upgrade request passes the `/v1` token check (`Authorization: Bearer TOKEN` when the
//!    server has a token); messages may be as large as the body limit (`max_body_bytes`).
//! 2. The first message must be a text `hello` within [`HELLO_TIMEOUT`]. It is checked
//!    ([`groundnav_nav::validate_hello`]): protocol version (`unsupported_protocol`), the formula with the
//!    codes of `/v1/plan` (`invalid_formula`, `unsatisfiable_mission`, `unknown_region`),
//!    regions inside the area and holding at least one cell, a sane camera and vehicle, an area
//!    of at most 250 000 cells (`bad_hello` for the rest; `hello_timeout` when none comes). The
//!    parse, the check and the session's construction (the mission's translation, the map) run
//!    on the CPU pool; a hello that finds the pool full waits for it (retrying every 20 ms) for
//!    up to 2 s, then is refused with `overloaded`. A
//!    refused hello is answered with an `error` (no `seq`) and the connection is closed (1008).
//!    A good one is answered with `ready {session, protocol, models_version}`.
//! 3. Binary frames (`"GNF1"`, header length, JSON header `{seq, pose}`, JPEG or PNG) are read
//!    as they come. A frame whose header cannot be read is answered with `error bad_frame`
//!    (no `seq`: it is unknown); a `seq` not larger than the last accepted one with
//!    `error stale_seq` (with `seq`); a non-finite pose, or a `camera_pan_rad` that is not
//!    finite or lies outside the hello's `camera.max_pan_rad` (0 when the hello declared no pan
//!    servo), with `error bad_frame` (with `seq`). In every case the session goes on.
//! 4. Accepted frames go into a one-frame slot ([`slot::FrameSlot`]): a frame still waiting
//!    when a newer one arrives is dropped and counted (`frames_dropped` of the next command, and
//!    `groundnav_stream_frames_dropped_total`). So a command answers the newest frame and is
//!    never older than one processing time plus one frame.
//! 5. A processing task takes the newest frame and runs the CPU work on the server's shared
//!    bounded pool, like the HTTP routes: decode (the server's decode limits), segmentation
//!    with the models in service at that moment, then the [`Session`] step (map, mission
//!    run, replanning, control), the map when it is due ([`map_schedule`]) and the command's
//!    JSON. The answer is a `command` tagged with the frame's `seq`; an
//!    image that does not decode is answered with `error bad_frame` with its `seq`. When the pool
//!    sheds the job (full), the task retries every 20 ms for up to 100 ms, switching to a newer
//!    frame if one arrives (the older is counted as dropped); if the pool is still full the
//!    frame is answered with a stop command, reason `overloaded` (the car must not drive on an
//!    old command while the server cannot look).
//! 6. Per-stage times go to `groundnav_stage_duration_seconds` as `stream_decode`,
//!    `stream_segment`, `stream_map`, `stream_plan`, `stream_control` and `stream_frame` (arrival
//!    to command), and `groundnav_stream_sessions` counts open sessions (the gauge is decremented
//!    however the session ends, abrupt disconnects included).
//! 7. A session ends on the client's close or `bye`, on a transport error, or when the server
//!    drains: axum's graceful shutdown does not wait for upgraded connections, so each session
//!    watches `draining` (every [`DRAIN_POLL`]) and closes with 1001 "going away" itself.
//!
//! 8. Each answered frame goes to the session's observation tap ([`crate::observe`]) and,
//!    with `--record` or `--foxglove-port`, to its outlet ([`crate::outlet`]); neither waits.
//!
//! What the session does with a frame and when it stops the car is documented in
//! [`groundnav_nav`].

mod hello;
pub mod map_schedule;
pub mod slot;
mod watchers;

use crate::AppState;
use crate::error::ApiError;
use crate::outlet::Seen;
use axum::extract::State;
use axum::extract::ws::rejection::WebSocketUpgradeRejection;
use axum::extract::ws::{CloseFrame, Message, WebSocket, WebSocketUpgrade};
use axum::http::StatusCode;
use axum::response::{IntoResponse, Response};
use groundnav_core::image_io::DecodeLimits;
use groundnav_nav::{Answer, HelloError, Session};
use groundnav_pipeline::{PlaneContext, PlaneMemory, RoomLearner, Stepped, perceive_with};
use groundnav_protocol::{
    ClientMessage, Command, FrameHeader, PROTOCOL_VERSION, Reason, ServerMessage, decode_frame,
};
use hello::{Opened, open_session, read_hello, refuse};
use map_schedule::MapSchedule;
use slot::FrameSlot;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use tokio::sync::mpsc;
use tracing::Instrument;
use watchers::{Watchers, recorded_session};

/// How long a new connection may take to send its hello.
pub const HELLO_TIMEOUT: Duration = Duration::from_secs(5);
/// How often an open session checks whether the server is draining.
pub const DRAIN_POLL: Duration = Duration::from_millis(100);
/// How long a frame waits for the pool when it is full before the car is told to stop.
const SHED_PATIENCE: Duration = Duration::from_millis(100);
const SHED_RETRY: Duration = Duration::from_millis(20);
/// How long a hello waits for a full pool before it is refused with `overloaded`.
const HELLO_POOL_PATIENCE: Duration = Duration::from_secs(2);
/// `Retry-After` of a stream upgrade refused for too many sessions, seconds.
const TOO_MANY_RETRY_S: u32 = 5;
/// A session logs its frame times at info level on the first frame and every this many.
const LOG_EVERY: u64 = 50;
/// How far a frame's `camera_pan_rad` may lie beyond the hello's range (rounding of a
/// servo's reading), radians.
const PAN_TOLERANCE_RAD: f64 = 1e-3;

/// A frame accepted by the reader.
struct Incoming {
    header: FrameHeader,
    image: axum::body::Bytes,
    arrived: Instant,
    /// The arrival, nanoseconds since the Unix epoch (a recording's time of the frame).
    arrived_unix_ns: u64,
}

/// Admission of stream sessions: at most `max` open at once. Counting and admitting are one
/// atomic step ([`try_open`](Self::try_open)), so concurrent upgrades cannot let `max + 1` in.
#[derive(Debug)]
pub struct SessionSlots {
    open: AtomicUsize,
    max: usize,
}

impl SessionSlots {
    /// Slots for at most `max` sessions open at once (0 refuses every session).
    pub fn new(max: usize) -> Self {
        Self {
            open: AtomicUsize::new(0),
            max,
        }
    }

    /// Sessions open (admitted and not yet ended).
    pub fn open(&self) -> usize {
        self.open.load(Ordering::SeqCst)
    }

    /// The most sessions open at once.
    pub fn max(&self) -> usize {
        self.max
    }

    /// Takes a slot, or `None` when `max` sessions are open. The slot is given back when the
    /// guard drops, however the session ends (upgrade failed, closed, dropped connection).
    pub fn try_open(
        self: &Arc<Self>,
        metrics: Arc<crate::metrics::Metrics>,
    ) -> Option<SessionGuard> {
        let max = self.max;
        self.open
            .fetch_update(Ordering::SeqCst, Ordering::SeqCst, |n| {
                (n < max).then_some(n + 1)
            })
            .ok()?;
        metrics.add_sessions(1);
        Some(SessionGuard {
            slots: self.clone(),
            metrics,
        })
    }
}

/// A session's admission slot; keeps the slot count and `groundnav_stream_sessions` right
/// however the session ends.
#[derive(Debug)]
pub struct SessionGuard {
    slots: Arc<SessionSlots>,
    metrics: Arc<crate::metrics::Metrics>,
}

impl Drop for SessionGuard {
    fn drop(&mut self) {
        self.slots.open.fetch_sub(1, Ordering::SeqCst);
        self.metrics.add_sessions(-1);
    }
}

/// `GET /v1/stream`: upgrades to a WebSocket session, or answers 503 `too_many_sessions`
/// with `Retry-After` (before any upgrade) when `max_sessions` are open.
pub async fn handler(
    State(state): State<AppState>,
    ws: Result<WebSocketUpgrade, WebSocketUpgradeRejection>,
) -> Response {
    // A request that is not a WebSocket upgrade gets the JSON error, as every other error.
    let ws = match ws {
        Ok(ws) => ws,
        Err(rejection) => {
            return ApiError::not_a_websocket_upgrade("/v1/stream", &rejection).into_response();
        }
    };
    let Some(guard) = state.sessions.try_open(state.metrics.clone()) else {
        state.metrics.count_session_refused();
        tracing::info!(
            max_sessions = state.sessions.max(),
            "stream upgrade refused: too many sessions"
        );
        return ApiError {
            retry_after_s: Some(TOO_MANY_RETRY_S),
            ..ApiError::new(
                StatusCode::SERVICE_UNAVAILABLE,
                "too_many_sessions",
                format!(
                    "{} stream sessions are open, the most this server takes; retry later",
                    state.sessions.max()
                ),
            )
        }
        .into_response();
    };
    let max = state.config.max_body_bytes;
    ws.max_message_size(max)
        .max_frame_size(max)
        .on_upgrade(move |socket| connection(state, socket, guard))
}

fn session_id() -> String {
    static NEXT: AtomicU64 = AtomicU64::new(1);
    let n = NEXT.fetch_add(1, Ordering::Relaxed);
    let t = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_nanos() as u64)
        .unwrap_or(0);
    format!("{:08x}-{n}", (t >> 20) as u32)
}

fn text(msg: &ServerMessage) -> Message {
    // ServerMessage holds strings and numbers only: it always serialises.
    Message::Text(serde_json::to_string(msg).unwrap_or_default().into())
}

fn error(code: &str, message: impl Into<String>, seq: Option<u64>) -> ServerMessage {
    ServerMessage::Error {
        code: code.into(),
        message: message.into(),
        seq,
    }
}

/// One connection, from the upgrade to the end of the session; `_slot` is its admission slot,
/// given back when the session ends.
async fn connection(state: AppState, mut socket: WebSocket, _slot: SessionGuard) {
    let limits = groundnav_pipeline::hello_limits(&state.config.decode_limits);
    let config = state.config.session.clone();
    let opened = match read_hello(&mut socket).await {
        Ok(text) => {
            // A full pool is waited for (retried every SHED_RETRY for up to HELLO_POOL_PATIENCE)
            // rather than refused at once: cars busy driving must not shut a new car out.
            let started = Instant::now();
            loop {
                let (text, config) = (text.clone(), config.clone());
                match state
                    .pool
                    .run(&state.metrics, move || open_session(&text, &limits, config))
                    .await
                {
                    Ok(opened) => break opened,
                    Err(e) if e.code == "overloaded" && started.elapsed() < HELLO_POOL_PATIENCE => {
                        tokio::time::sleep(SHED_RETRY).await;
                    }
                    Err(e) => {
                        break Err(HelloError {
                            code: e.code,
                            message: e.message,
                        });
                    }
                }
            }
        }
        Err(e) => Err(e),
    };
    let opened = match opened {
        Ok(s) => s,
        Err(e) => {
            tracing::info!(code = e.code, message = %e.message, "stream hello refused");
            refuse(&mut socket, e).await;
            return;
        }
    };
    // Every line the session logs from here on names its car.
    let span = tracing::info_span!("stream", car_id = %opened.info.car_id);
    session_loop(state, socket, opened).instrument(span).await;
}

/// A session after its hello: ready, frames in, commands out, until it ends.
async fn session_loop(state: AppState, mut socket: WebSocket, opened: Opened) {
    let Opened {
        session,
        max_pan_rad,
        mut info,
        hello,
    } = opened;
    let id = session_id();
    let mission = info.mission.clone();
    // Observers see the session through its tap until the session ends (the guard drops).
    info.session = id.clone();
    let observed = state.observers.open(info);
    let models_version = state.models.current().info().version.clone();
    let ready = ServerMessage::Ready {
        session: id.clone(),
        protocol: PROTOCOL_VERSION,
        models_version,
    };
    // The recording and the Foxglove view, when on: a thread of their own, fed without waiting.
    let outlet = state
        .outlets
        .open(recorded_session(&state, &id, hello))
        .map(Arc::new);
    if socket.send(text(&ready)).await.is_err() {
        return;
    }
    tracing::info!(session = %id, mission = %mission, "stream session opened");
    let session = Arc::new(Mutex::new(session));
    let slot = Arc::new(FrameSlot::<Incoming>::new());
    let (tx, mut rx) = mpsc::channel::<Message>(16);
    let worker = tokio::spawn(
        process(
            state.clone(),
            id.clone(),
            session.clone(),
            slot.clone(),
            tx.clone(),
            Watchers {
                tap: observed.tap().clone(),
                outlet,
            },
        )
        .in_current_span(),
    );
    let idle_timeout = state.config.session_idle_timeout;
    let idle = tokio::time::sleep(idle_timeout);
    tokio::pin!(idle);
    let mut last_seq: Option<u64> = None;
    let mut frames = 0u64;
    let mut drain = tokio::time::interval(DRAIN_POLL);
    let end = loop {
        tokio::select! {
            msg = socket.recv() => match msg {
                Some(Ok(Message::Binary(bytes))) => {
                    frames += 1;
                    idle.as_mut().reset(tokio::time::Instant::now() + idle_timeout);
                    if let Some(reply) = accept_frame(&state, &slot, &mut last_seq, max_pan_rad, bytes)
                        && socket.send(text(&reply)).await.is_err()
                    {
                        break "send failed";
                    }
                }
                Some(Ok(Message::Text(t))) => {
                    let reply = match serde_json::from_str::<ClientMessage>(t.as_str()) {
                        Ok(ClientMessage::Bye) => break "bye",
                        Ok(ClientMessage::Hello(_)) => error("unexpected_hello", "the session already has its hello", None),
                        Err(e) => error("bad_message", format!("not a client message: {e}"), None),
                    };
                    if socket.send(text(&reply)).await.is_err() {
                        break "send failed";
                    }
                }
                Some(Ok(Message::Close(_))) | None => break "closed by the client",
                Some(Ok(_)) => {}
                Some(Err(_)) => break "transport error",
            },
            out = rx.recv() => match out {
                Some(m) => if socket.send(m).await.is_err() { break "send failed" },
                None => break "processing ended",
            },
            _ = &mut idle => {
                state.metrics.count_session_idle_closed();
                let _ = socket.send(Message::Close(Some(CloseFrame {
                    code: 1000,
                    reason: format!("idle: no frame for {:.1} s", idle_timeout.as_secs_f64()).into(),
                }))).await;
                break "idle timeout";
            },
            _ = drain.tick() => if state.draining.load(Ordering::SeqCst) {
                let _ = socket.send(Message::Close(Some(CloseFrame {
                    code: 1001,
                    reason: "server shutting down".into(),
                }))).await;
                break "server draining";
            },
        }
    };
    slot.close();
    worker.abort();
    drop(tx);
    tracing::info!(session = %id, frames, dropped = slot.dropped(), end, "stream session closed");
}

/// Reads a binary frame message; puts an acceptable frame into the slot, or returns the error
/// to answer. `max_pan_rad` is the hello's pan range (0 for a fixed camera).
fn accept_frame(
    state: &AppState,
    slot: &FrameSlot<Incoming>,
    last_seq: &mut Option<u64>,
    max_pan_rad: f64,
    bytes: axum::body::Bytes,
) -> Option<ServerMessage> {
    let arrived = Instant::now();
    let (header, image_len) = match decode_frame(&bytes) {
        Ok((h, img)) => (h, img.len()),
        Err(e) => return Some(error("bad_frame", e.to_string(), None)),
    };
    if let Some(last) = *last_seq
        && header.seq <= last
    {
        return Some(error(
            "stale_seq",
            format!("seq {} is not above the last frame's {last}", header.seq),
            Some(header.seq),
        ));
    }
    *last_seq = Some(header.seq);
    let p = header.pose;
    if !(p.x_m.is_finite() && p.y_m.is_finite() && p.yaw_rad.is_finite()) {
        return Some(error(
            "bad_frame",
            "the pose must be finite",
            Some(header.seq),
        ));
    }
    if let Some(pan) = header.camera_pan_rad
        && !(pan.is_finite() && pan.abs() <= max_pan_rad + PAN_TOLERANCE_RAD)
    {
        return Some(error(
            "bad_frame",
            format!(
                "camera_pan_rad: {pan} is outside the hello's camera.max_pan_rad ({max_pan_rad})"
            ),
            Some(header.seq),
        ));
    }
    let image = bytes.slice(bytes.len() - image_len..);
    if slot.put(Incoming {
        header,
        image,
        arrived,
        arrived_unix_ns: groundnav_record::unix_ns_now(),
    }) {
        state.metrics.count_frame_dropped();
    }
    None
}

/// Stage times of one frame, ms.
#[derive(Debug, Default, Clone, Copy)]
struct FrameMs {
    decode: f64,
    segment: f64,
}

/// Why a frame could not be processed.
struct FrameFailure {
    code: &'static str,
    message: String,
}

/// A frame answered by its pool job: the session's answer (for metrics and logs), the
/// command sent (without its map) and the command's text, map included, ready to send.
struct Processed {
    answer: Answer,
    times: FrameMs,
    /// The session's memory after the frame ([`Session::memory_bytes`]).
    memory_bytes: usize,
    command: Command,
    text: Message,
    /// What the frame's outlet gets besides (only when it wants it).
    seen: Option<Seen>,
}

/// The CPU work of one frame: decode, segment, session step (`groundnav_pipeline`'s, which
/// the replay runs too), the map when it is due ([`map_schedule`]), the command and its JSON;
/// what observers see is kept in the tap (only while someone watches), the mask, map and plan
/// for the outlet (only while it wants them).
#[allow(clippy::too_many_arguments)] // the session's parts, each behind its own lock
fn process_frame(
    session: &Mutex<Session>,
    room: &Mutex<RoomLearner>,
    schedule: &Mutex<MapSchedule>,
    plane: Option<&Mutex<PlaneMemory>>,
    models: &crate::models::LoadedModels,
    limits: &DecodeLimits,
    frame: &Incoming,
    frames_dropped: u64,
    watchers: &Watchers,
) -> Result<Processed, FrameFailure> {
    let header = &frame.header;
    let plane = plane.map(|memory| {
        let s = lock(session);
        PlaneContext {
            memory,
            header,
            camera: *s.camera(),
            mount: *s.mount(),
        }
    });
    let prior = lock(room).prior();
    let seen = perceive_with(models, limits, &frame.image, plane, prior.as_ref()).map_err(|e| {
        FrameFailure {
            code: e.code(),
            message: e.to_string(),
        }
    })?;
    let times = FrameMs {
        decode: seen.decode_ms,
        segment: seen.segment_ms,
    };
    let mut session = lock(session);
    let stepped = seen.step(&mut session, header);
    // The plane cue's sure pixels teach the room too (when both are on).
    seen.teach_room(&mut lock(room), &session, header, &stepped);
    let Stepped { answer, fix } = stepped;
    let seg = &seen.seg;
    watchers.tap.keep(
        header.seq,
        seg,
        (times.decode, times.segment),
        &answer,
        &session,
    );
    let seen = watchers
        .outlet
        .as_ref()
        .filter(|o| o.wants_frame())
        .map(|_| Seen {
            width: seg.width,
            height: seg.height,
            floor: seg.mask.clone(),
            map: session.map_grid(),
            plan_m: session.plan_path_m(),
        });
    let map = {
        let mut schedule = lock(schedule);
        if schedule.frame(answer.stop) {
            schedule.offer(&session.map_grid())
        } else {
            None
        }
    };
    let memory_bytes = session.memory_bytes();
    drop(session);
    let internal = |e: serde_json::Error| FrameFailure {
        code: "internal",
        message: format!("command: {e}"),
    };
    let mut command = to_command(frame, &answer, frames_dropped).map_err(internal)?;
    command.map = map;
    command.pose_estimate = fix.map(|f| f.pose);
    command.pose_quality = fix.map(|f| f.quality);
    let text = serde_json::to_string(&ServerMessage::Command(command.clone()))
        .map_err(internal)?
        .into();
    Ok(Processed {
        answer,
        times,
        memory_bytes,
        command,
        text: Message::Text(text),
        seen,
    })
}

/// The value behind a mutex, also when a job panicked while holding it (the session's state
/// stays usable: each step starts from what the last one left).
fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    match m.lock() {
        Ok(g) => g,
        Err(poisoned) => poisoned.into_inner(),
    }
}

/// The processing loop: newest frame, CPU pool, command out.
async fn process(
    state: AppState,
    id: String,
    session: Arc<Mutex<Session>>,
    slot: Arc<FrameSlot<Incoming>>,
    tx: mpsc::Sender<Message>,
    watchers: Watchers,
) {
    let watchers = Arc::new(watchers);
    let schedule = Arc::new(Mutex::new(MapSchedule::default()));
    // The previous frame for the plane cue (`serve --plane-cue`), kept per session.
    let plane = state
        .config
        .plane_cue
        .then(|| Arc::new(Mutex::new(PlaneMemory::default())));
    let room = Arc::new(Mutex::new(RoomLearner::new(state.config.room_learning)));
    // This session's share of `groundnav_stream_session_memory_bytes`, taken back however the
    // task ends (it is aborted when the session closes).
    let mut memory = MemoryShare::new(state.metrics.clone());
    // Server time per answered frame, for one log line every LOG_EVERY frames.
    let (mut count, mut sum_ms, mut max_ms) = (0u64, 0.0f64, 0.0f64);
    while let Some(frame) = slot.take().await {
        let started = Instant::now();
        let mut frame = Arc::new(frame);
        let outcome = loop {
            let models = state.models.current();
            let limits = state.config.decode_limits;
            let (session, schedule, job_frame) = (session.clone(), schedule.clone(), frame.clone());
            let (dropped, watchers, plane) = (slot.dropped(), watchers.clone(), plane.clone());
            let room = room.clone();
            let job = move || {
                process_frame(
                    &session,
                    &room,
                    &schedule,
                    plane.as_deref(),
                    &models,
                    &limits,
                    &job_frame,
                    dropped,
                    &watchers,
                )
            };
            match state.pool.run(&state.metrics, job).await {
                Ok(r) => break Some(r),
                Err(e) if e.code == "overloaded" && started.elapsed() < SHED_PATIENCE => {
                    tokio::time::sleep(SHED_RETRY).await;
                    if let Some(newer) = slot.try_take() {
                        slot.count_dropped();
                        state.metrics.count_frame_dropped();
                        frame = Arc::new(newer);
                    }
                }
                Err(e) if e.code == "overloaded" => break None,
                Err(e) => {
                    break Some(Err(FrameFailure {
                        code: e.code,
                        message: e.message,
                    }));
                }
            }
        };
        let seq = frame.header.seq;
        let msg = match outcome {
            Some(Ok(done)) => {
                let Processed {
                    answer,
                    times,
                    memory_bytes,
                    command,
                    text: msg,
                    seen,
                } = done;
                memory.set(memory_bytes);
                let m = &state.metrics;
                m.record_stage("stream_decode", times.decode / 1e3);
                m.record_stage("stream_segment", times.segment / 1e3);
                m.record_stage("stream_map", answer.timings.map / 1e3);
                if answer.map_cleared {
                    m.count_map_clear();
                }
                m.count_contact_cells(answer.contact_cells_added);
                if answer.partial_plan {
                    m.count_partial_plan();
                }
                if answer.approach_plan {
                    m.count_approach_plan();
                }
                if answer.timings.plan > 0.0 {
                    m.record_stage("stream_plan", answer.timings.plan / 1e3);
                }
                m.record_stage("stream_control", answer.timings.control / 1e3);
                count += 1;
                m.record_stage("stream_frame", command.server_ms / 1e3);
                sum_ms += command.server_ms;
                max_ms = max_ms.max(command.server_ms);
                if count == 1 || count % LOG_EVERY == 0 {
                    tracing::info!(
                        session = %id,
                        seq,
                        frames = count,
                        server_ms = format!("{:.1}", command.server_ms),
                        mean_ms = format!("{:.1}", sum_ms / count as f64),
                        max_ms = format!("{max_ms:.1}"),
                        decode_ms = format!("{:.1}", times.decode),
                        segment_ms = format!("{:.1}", times.segment),
                        map_ms = format!("{:.1}", answer.timings.map),
                        plan_ms = format!("{:.1}", answer.timings.plan),
                        control_ms = format!("{:.1}", answer.timings.control),
                        reason = %command.reason,
                        "stream frame times"
                    );
                }
                tracing::debug!(
                    seq,
                    server_ms = command.server_ms,
                    decode_ms = times.decode,
                    segment_ms = times.segment,
                    reason = %command.reason,
                    plan_version = command.plan_version,
                    "stream frame"
                );
                // The observation tap: never waits, and keeps nothing while nobody watches.
                watchers.tap.publish(&frame.header, &frame.image, &command);
                watchers.offer(&frame, seen, &command);
                msg
            }
            Some(Err(f)) => text(&error(f.code, f.message, Some(seq))),
            None => {
                let answer = lock(&session).stop_answer(Reason::Overloaded);
                match to_command(&frame, &answer, slot.dropped()) {
                    Ok(c) => {
                        watchers.tap.publish(&frame.header, &frame.image, &c);
                        watchers.offer(&frame, None, &c);
                        text(&ServerMessage::Command(c))
                    }
                    Err(e) => text(&error("internal", format!("command: {e}"), Some(seq))),
                }
            }
        };
        if tx.send(msg).await.is_err() {
            return;
        }
    }
}

/// One session's bytes in `groundnav_stream_session_memory_bytes`: updated after each frame,
/// taken back when dropped.
struct MemoryShare {
    metrics: Arc<crate::metrics::Metrics>,
    bytes: i64,
}

impl MemoryShare {
    fn new(metrics: Arc<crate::metrics::Metrics>) -> Self {
        Self { metrics, bytes: 0 }
    }

    fn set(&mut self, bytes: usize) {
        let bytes = i64::try_from(bytes).unwrap_or(i64::MAX);
        self.metrics.add_session_memory(bytes - self.bytes);
        self.bytes = bytes;
    }
}

impl Drop for MemoryShare {
    fn drop(&mut self) {
        self.metrics.add_session_memory(-self.bytes);
    }
}

/// The command answering `frame`, without a map. Built through JSON so that optional fields
/// the protocol gains later (with serde defaults) need no change here.
fn to_command(
    frame: &Incoming,
    a: &Answer,
    frames_dropped: u64,
) -> Result<Command, serde_json::Error> {
    serde_json::from_value(serde_json::json!({
        "seq": frame.header.seq,
        "steering_rad": a.steering_rad,
        "speed_m_s": a.speed_m_s,
        "stop": a.stop,
        "reason": a.reason,
        "goals_reached": a.goals_reached,
        "next_goal": a.next_goal,
        "plan_version": a.plan_version,
        "frames_dropped": frames_dropped,
        "server_ms": frame.arrived.elapsed().as_secs_f64() * 1e3,
        "captured_ms": frame.header.captured_ms,
        "camera_pan_rad": a.camera_pan_rad,
    }))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::metrics::Metrics;

    /// Eight threads taking and giving back slots 20 000 times each against a limit of 1: the
    /// count never passes 1, every slot comes back, and the gauge follows the count. (A
    /// check-then-increment admission let two in on one run of three when tried.)
    #[test]
    fn slots_never_admit_more_than_max_under_contention() {
        let slots = Arc::new(SessionSlots::new(1));
        let metrics = Arc::new(Metrics::default());
        let peak = Arc::new(AtomicUsize::new(0));
        let admitted = Arc::new(AtomicUsize::new(0));
        let threads: Vec<_> = (0..8)
            .map(|_| {
                let (slots, metrics, peak, admitted) = (
                    slots.clone(),
                    metrics.clone(),
                    peak.clone(),
                    admitted.clone(),
                );
                std::thread::spawn(move || {
                    for _ in 0..20_000 {
                        if let Some(guard) = slots.try_open(metrics.clone()) {
                            admitted.fetch_add(1, Ordering::Relaxed);
                            peak.fetch_max(slots.open(), Ordering::Relaxed);
                            std::hint::spin_loop();
                            peak.fetch_max(slots.open(), Ordering::Relaxed);
                            drop(guard);
                        }
                    }
                })
            })
            .collect();
        for t in threads {
            t.join().unwrap();
        }
        assert_eq!(peak.load(Ordering::Relaxed), 1);
        assert!(admitted.load(Ordering::Relaxed) > 0);
        assert_eq!(slots.open(), 0);
        assert_eq!(metrics.sessions(), 0);
    }

    #[test]
    fn a_full_set_of_slots_refuses_until_one_is_given_back() {
        let slots = Arc::new(SessionSlots::new(2));
        let metrics = Arc::new(Metrics::default());
        let a = slots.try_open(metrics.clone()).expect("first");
        let _b = slots.try_open(metrics.clone()).expect("second");
        assert!(slots.try_open(metrics.clone()).is_none());
        assert_eq!((slots.open(), metrics.sessions()), (2, 2));
        drop(a);
        assert_eq!((slots.open(), metrics.sessions()), (1, 1));
        assert!(slots.try_open(metrics.clone()).is_some());
        assert!(Arc::new(SessionSlots::new(0)).try_open(metrics).is_none());
    }
}
