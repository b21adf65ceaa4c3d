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
//!    of at most 250 000 cells (`bad_hello` for the rest; `hello_timeout` when none comes). A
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
//!    run, replanning, control). The answer is a `command` tagged with the frame's `seq`; an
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
//! What the session does with a frame and when it stops the car is documented in
//! [`groundnav_nav`].

pub mod slot;

use crate::AppState;
use crate::error::ApiError;
use crate::observe::SessionTap;
use axum::extract::State;
use axum::extract::ws::rejection::WebSocketUpgradeRejection;
use axum::extract::ws::{CloseFrame, Message, WebSocket, WebSocketUpgrade};
use axum::http::StatusCode;
use axum::response::{IntoResponse, Response};
use groundnav_core::image_io::{DecodeLimits, decode};
use groundnav_depth::floor_geometry::FloorMask;
use groundnav_nav::{Answer, HelloError, HelloLimits, Session, Setup};
use groundnav_protocol::{
    ClientMessage, Command, FrameHeader, PROTOCOL_VERSION, Reason, ServerMessage, decode_frame,
};
use slot::FrameSlot;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use tokio::sync::mpsc;
use tracing::Instrument;

/// How long a new connection may take to send its hello.
pub const HELLO_TIMEOUT: Duration = Duration::from_secs(5);
/// How often an open session checks whether the server is draining.
pub const DRAIN_POLL: Duration = Duration::from_millis(100);
/// How long a frame waits for the pool when it is full before the car is told to stop.
const SHED_PATIENCE: Duration = Duration::from_millis(100);
const SHED_RETRY: Duration = Duration::from_millis(20);
/// `Retry-After` of a stream upgrade refused for too many sessions, seconds.
const TOO_MANY_RETRY_S: u32 = 5;
/// A session logs its frame times at info level on the first frame and every this many.
const LOG_EVERY: u64 = 50;
/// How far a frame's `camera_pan_rad` may lie beyond the hello's range (rounding of a
/// servo's reading), radians.
const PAN_TOLERANCE_RAD: f64 = 1e-3;
/// The fused map rides on the first answered frame, every stop, and every this many frames
/// (the protocol's `MAP_SNAPSHOT_EVERY`).
const MAP_EVERY: u64 = 10;

/// A frame accepted by the reader.
struct Incoming {
    header: FrameHeader,
    image: axum::body::Bytes,
    arrived: Instant,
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

/// Reads and checks the hello; gives the checked setup and the hello's `car_id`.
async fn read_hello(
    state: &AppState,
    socket: &mut WebSocket,
) -> Result<(Setup, String), HelloError> {
    let deadline = tokio::time::Instant::now() + HELLO_TIMEOUT;
    loop {
        let msg = match tokio::time::timeout_at(deadline, socket.recv()).await {
            Err(_) => {
                return Err(HelloError {
                    code: "hello_timeout",
                    message: format!("no hello within {} s", HELLO_TIMEOUT.as_secs()),
                });
            }
            Ok(None) | Ok(Some(Err(_))) | Ok(Some(Ok(Message::Close(_)))) => {
                return Err(HelloError::bad("the connection closed before the hello"));
            }
            Ok(Some(Ok(m))) => m,
        };
        match msg {
            Message::Text(t) => {
                return match serde_json::from_str::<ClientMessage>(t.as_str()) {
                    Ok(ClientMessage::Hello(h)) => {
                        let limits = HelloLimits {
                            max_image_side: state
                                .config
                                .decode_limits
                                .max_width
                                .max(state.config.decode_limits.max_height),
                            ..HelloLimits::default()
                        };
                        groundnav_nav::validate_hello(&h, &limits).map(|s| (s, h.car_id.clone()))
                    }
                    Ok(ClientMessage::Bye) => Err(HelloError::bad("bye before hello")),
                    Err(e) => Err(HelloError::bad(format!(
                        "the first message is not a hello: {e}"
                    ))),
                };
            }
            Message::Binary(_) => {
                return Err(HelloError::bad(
                    "the first message must be a text hello, not a frame",
                ));
            }
            _ => {}
        }
    }
}

/// One connection, from the upgrade to the end of the session; `_slot` is its admission slot,
/// given back when the session ends.
async fn connection(state: AppState, mut socket: WebSocket, _slot: SessionGuard) {
    let (setup, car_id) = match read_hello(&state, &mut socket).await {
        Ok(s) => s,
        Err(e) => {
            tracing::info!(code = e.code, message = %e.message, "stream hello refused");
            refuse(&mut socket, e).await;
            return;
        }
    };
    // Every line the session logs from here on names its car.
    let span = tracing::info_span!("stream", car_id = %car_id);
    session_loop(state, socket, setup, car_id)
        .instrument(span)
        .await;
}

/// A session after its hello: ready, frames in, commands out, until it ends.
async fn session_loop(state: AppState, mut socket: WebSocket, setup: Setup, car_id: String) {
    let formula = setup.mission.text.clone();
    let id = session_id();
    // Observers see the session through its tap until the session ends (the guard drops).
    let observed = state
        .observers
        .open(crate::observe::SessionInfo::new(&id, &car_id, &setup));
    let config = state.config.session.clone();
    let max_pan_rad = setup.max_pan_rad;
    let session = match Session::new(setup, config) {
        Ok(s) => s,
        Err(e) => {
            refuse(&mut socket, e).await;
            return;
        }
    };
    let models_version = state.models.current().info().version.clone();
    let ready = ServerMessage::Ready {
        session: id.clone(),
        protocol: PROTOCOL_VERSION,
        models_version,
    };
    if socket.send(text(&ready)).await.is_err() {
        return;
    }
    tracing::info!(session = %id, mission = %formula, "stream session opened");
    let session = Arc::new(Mutex::new(session));
    let slot = Arc::new(FrameSlot::<Incoming>::new());
    let (tx, mut rx) = mpsc::channel::<ServerMessage>(16);
    let worker = tokio::spawn(
        process(
            state.clone(),
            id.clone(),
            session.clone(),
            slot.clone(),
            tx.clone(),
            observed.tap().clone(),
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
                Some(m) => if socket.send(text(&m)).await.is_err() { break "send failed" },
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

async fn refuse(socket: &mut WebSocket, e: HelloError) {
    let _ = socket.send(text(&error(e.code, e.message, None))).await;
    let _ = socket
        .send(Message::Close(Some(CloseFrame {
            code: 1008,
            reason: e.code.into(),
        })))
        .await;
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

/// The CPU work of one frame: decode, segment, session step; what observers see is kept in
/// `tap` (only while someone watches).
fn process_frame(
    session: &Mutex<Session>,
    models: &crate::models::LoadedModels,
    limits: &DecodeLimits,
    header: &FrameHeader,
    image: &[u8],
    tap: &SessionTap,
) -> Result<(Answer, FrameMs), FrameFailure> {
    let mut times = FrameMs::default();
    let t = Instant::now();
    let rgb = decode(image, limits)
        .map_err(|e| FrameFailure {
            code: "bad_frame",
            message: format!("image: {e}"),
        })?
        .to_rgb8();
    times.decode = ms(t);
    let t = Instant::now();
    let seg = models
        .with_segmenter(|s| s.segment(&rgb))
        .map_err(|e| FrameFailure {
            code: "internal",
            message: e,
        })?
        .map_err(|e| FrameFailure {
            code: "segment_failed",
            message: e.to_string(),
        })?;
    let (w, h) = (seg.width as usize, seg.height as usize);
    let mask = FloorMask::from_fn(w, h, |x, y| seg.mask[y * w + x]);
    times.segment = ms(t);
    let mut session = match session.lock() {
        Ok(g) => g,
        Err(poisoned) => poisoned.into_inner(),
    };
    let declared = *session.camera();
    let camera = if (declared.width, declared.height) == (seg.width, seg.height) {
        declared
    } else {
        declared.scaled_to(seg.width, seg.height)
    };
    let pan_rad = header.camera_pan_rad.unwrap_or(0.0);
    let answer = session.step_looking(&header.pose, pan_rad, &mask, &camera);
    tap.keep(
        header.seq,
        &seg,
        (times.decode, times.segment),
        &answer,
        &session,
    );
    Ok((answer, times))
}

fn ms(t: Instant) -> f64 {
    t.elapsed().as_secs_f64() * 1e3
}

/// The processing loop: newest frame, CPU pool, command out.
async fn process(
    state: AppState,
    id: String,
    session: Arc<Mutex<Session>>,
    slot: Arc<FrameSlot<Incoming>>,
    tx: mpsc::Sender<ServerMessage>,
    tap: Arc<SessionTap>,
) {
    // Server time per answered frame, for one log line every LOG_EVERY frames.
    let (mut count, mut sum_ms, mut max_ms) = (0u64, 0.0f64, 0.0f64);
    while let Some(mut frame) = slot.take().await {
        let started = Instant::now();
        let outcome = loop {
            let models = state.models.current();
            let limits = state.config.decode_limits;
            let (session, header, image) = (session.clone(), frame.header, frame.image.clone());
            let tap = tap.clone();
            let job = move || process_frame(&session, &models, &limits, &header, &image, &tap);
            match state.pool.run(&state.metrics, job).await {
                Ok(r) => break Some(r),
                Err(e) if e.code == "overloaded" && started.elapsed() < SHED_PATIENCE => {
                    tokio::time::sleep(SHED_RETRY).await;
                    if let Some(newer) = slot.try_take() {
                        slot.count_dropped();
                        state.metrics.count_frame_dropped();
                        frame = newer;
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
            Some(Ok((answer, times))) => {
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
                let answer_ms = (
                    answer.timings.map,
                    answer.timings.plan,
                    answer.timings.control,
                );
                count += 1;
                // The fused map (for `groundnav sim drive`), on every stop and every
                // MAP_EVERY answered frames (the first included).
                let map = (answer.stop || count % MAP_EVERY == 1).then(|| {
                    let grid = match session.lock() {
                        Ok(g) => g.map_grid(),
                        Err(p) => p.into_inner().map_grid(),
                    };
                    serde_json::from_str::<serde_json::Value>(&grid.to_json())
                        .unwrap_or(serde_json::Value::Null)
                });
                let command = match to_command(&frame, answer, slot.dropped(), map) {
                    Ok(c) => c,
                    Err(e) => {
                        let _ = tx
                            .send(error("internal", format!("command: {e}"), Some(seq)))
                            .await;
                        continue;
                    }
                };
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
                        map_ms = format!("{:.1}", answer_ms.0),
                        plan_ms = format!("{:.1}", answer_ms.1),
                        control_ms = format!("{:.1}", answer_ms.2),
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
                ServerMessage::Command(command)
            }
            Some(Err(f)) => error(f.code, f.message, Some(seq)),
            None => {
                let answer = match session.lock() {
                    Ok(g) => g.stop_answer(Reason::Overloaded),
                    Err(p) => p.into_inner().stop_answer(Reason::Overloaded),
                };
                match to_command(&frame, answer, slot.dropped(), None) {
                    Ok(c) => ServerMessage::Command(c),
                    Err(e) => error("internal", format!("command: {e}"), Some(seq)),
                }
            }
        };
        // The observation tap: never waits, and keeps nothing while nobody watches.
        if let ServerMessage::Command(c) = &msg {
            tap.publish(&frame.header, &frame.image, c);
        }
        if tx.send(msg).await.is_err() {
            return;
        }
    }
}

/// The command answering `frame`. Built through JSON so that optional fields the protocol
/// gains later (with serde defaults) need no change here; `map` (the fused map in the JSON
/// form of an occupancy grid) is attached when given and ignored by a protocol without it.
fn to_command(
    frame: &Incoming,
    a: Answer,
    frames_dropped: u64,
    map: Option<serde_json::Value>,
) -> Result<Command, serde_json::Error> {
    let mut v = serde_json::json!({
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
    });
    if let (Some(m), Some(obj)) = (map, v.as_object_mut()) {
        obj.insert("map".into(), m);
    }
    serde_json::from_value(v)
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
