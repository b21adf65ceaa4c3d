//! The session loop: connect, stream frames one at a time, apply commands, keep the car safe.
//!
//! Rules it enforces:
//! - **One frame in flight.** A frame is sent, then the loop waits for the command answering
//!   it (`seq` at least the frame's) or for the deadline, before sending the next; the frame
//!   sent is always the newest the source produced (older ones are dropped in a [`Feed`]).
//! - **Watchdog.** When no fresh command has arrived within `deadline` of the last one, the car
//!   is stopped ([`StopReason::Watchdog`]); when the link drops it is stopped at once
//!   ([`StopReason::LinkDown`]).
//! - **Old commands are ignored** ([`SeqFilter`]): `seq` numbers keep increasing across
//!   reconnections, so a command can never undo a newer one.
//! - **Writes never block the watchdog**: a send is abandoned at the watchdog's deadline and
//!   the link counted as lost.
//! - **Reconnection** with exponential backoff and jitter ([`Backoff`]); the hello is sent
//!   again on every connection.
//! - **Poses.** A source with poses of its own sends them (tagged with its
//!   [`FrameSource::pose_source`]); a live camera's frames get the odometry of the commands
//!   applied so far, with the encoders' distance and the gyro's heading in their place when
//!   [`run_with_sensors`] was given them ([`FusedOdometry`]), from the first frame's pose,
//!   tagged by what it came from (`commands`, `encoders`, `commands_gyro`, `encoders_gyro`).
//!   Frames are stamped when they are read, not when sent ([`crate::pose_stamp`]). When the
//!   server sends its own pose estimate, a new connection (a new server session) continues
//!   from the last one ([`Reanchor`]).
//! - **Recording** ([`SessionConfig::record`]): every frame read, with the pose it was
//!   stamped with, and every command applied ([`crate::record`]).

use crate::actuator::{Actuator, DriveCommand, StopReason};
use crate::backoff::{Backoff, XorShift64};
use crate::connect::{self, Failure};
use crate::error::ClientError;
use crate::pose_stamp::{PoseStamp, SharedStamp};
use crate::reanchor::Reanchor;
use crate::record::{FrameRecorder, RecordingActuator};
use crate::sensors::Sensors;
use crate::seq_filter::SeqFilter;
use crate::slot::{Feed, FeedItem};
use crate::source::{Frame, FrameSource, SourceError};
use crate::watchdog::Watchdog;
use futures_util::{SinkExt, StreamExt};
use groundnav_protocol::{
    ClientMessage, Command, FrameHeader, Hello, PoseSource, ServerMessage, encode_frame,
};
use std::future::Future;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Duration;
use tokio::time::{Instant, MissedTickBehavior, sleep, sleep_until};
use tokio_tungstenite::tungstenite::Message;

/// Settings of a run. [`SessionConfig::new`] gives the defaults.
#[derive(Debug, Clone)]
pub struct SessionConfig {
    /// Server URL, `ws://HOST:PORT/v1/stream` or `wss://...`.
    pub server: String,
    /// Bearer token sent as `Authorization: Bearer <token>` on the upgrade request.
    pub token: Option<String>,
    /// Longest time between fresh commands before the car is stopped (default 300 ms); also
    /// the longest wait for the answer to one frame.
    pub deadline: Duration,
    /// Time between two reads of the frame source (default 100 ms = 10 frames/s).
    pub frame_interval: Duration,
    /// Limit on connecting and on waiting for `ready` (default 5 s).
    pub connect_timeout: Duration,
    /// The connection is dropped and reopened when nothing arrives for this long (default 3 s).
    pub link_timeout: Duration,
    /// First reconnection delay ceiling (default 200 ms).
    pub backoff_initial: Duration,
    /// Largest reconnection delay (default 5 s).
    pub backoff_max: Duration,
    /// Give up after this many consecutive failed connection attempts (`None`: never).
    pub max_attempts: Option<u32>,
    /// Extra CA certificates (PEM) trusted for `wss://`, e.g. a self-signed server's.
    pub ca_file: Option<PathBuf>,
    /// Seed of the backoff jitter (`None`: from the clock).
    pub jitter_seed: Option<u64>,
    /// Record the drive into this folder ([`crate::record`]; `None`, the default: no
    /// recording). A folder holding a recording already is refused before the car moves.
    pub record: Option<PathBuf>,
}

impl SessionConfig {
    /// Defaults for a server URL.
    pub fn new(server: impl Into<String>) -> Self {
        SessionConfig {
            server: server.into(),
            token: None,
            deadline: Duration::from_millis(crate::watchdog::DEFAULT_DEADLINE_MS),
            frame_interval: Duration::from_millis(100),
            connect_timeout: Duration::from_secs(5),
            link_timeout: Duration::from_secs(3),
            backoff_initial: Duration::from_millis(crate::backoff::DEFAULT_INITIAL_MS),
            backoff_max: Duration::from_millis(crate::backoff::DEFAULT_MAX_MS),
            max_attempts: None,
            ca_file: None,
            jitter_seed: None,
            record: None,
        }
    }

    fn validate(&self) -> Result<(), ClientError> {
        let bad = |m: &str| Err(ClientError::Config(m.into()));
        if self.deadline.is_zero() {
            return bad("the deadline must be > 0 ms");
        }
        if self.frame_interval.is_zero() {
            return bad("the frame interval must be > 0 (fps must be finite)");
        }
        if self.link_timeout < self.deadline {
            return bad("the link timeout must be at least the deadline");
        }
        if self.backoff_initial.is_zero() {
            return bad("the first backoff delay must be > 0");
        }
        Ok(())
    }
}

/// How a run ended without error.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RunEnd {
    /// The frame source ran out (its last frame was answered or timed out).
    SourceEnded,
    /// The shutdown future completed.
    Shutdown,
}

/// Counts of a run.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct RunReport {
    /// Connections that reached `ready`.
    pub connections: u32,
    /// Frames sent.
    pub frames_sent: u64,
    /// Commands applied (server stops included).
    pub commands_applied: u64,
    /// Commands ignored as older than the last applied.
    pub commands_ignored: u64,
    /// Frames the source produced that were replaced by newer ones before being sent.
    pub frames_dropped: u64,
    /// Stops by the watchdog.
    pub watchdog_stops: u64,
    /// Stops because the link dropped.
    pub link_down_stops: u64,
    /// How the run ended (`None` only while running).
    pub end: Option<RunEnd>,
}

/// The state that outlives one connection.
struct Driver {
    actuator: Box<dyn Actuator>,
    watchdog: Watchdog,
    filter: SeqFilter,
    report: RunReport,
    next_seq: u64,
    /// The pan the actuator was last told to point the camera at, radians (`None` until a
    /// command carried one: a fixed camera, or none received yet).
    camera_pan_rad: Option<f64>,
    /// How frames get their poses (shared with the reader, which stamps them).
    poses: SharedStamp,
    /// The server's estimate kept across connections.
    reanchor: Reanchor,
}

impl Driver {
    fn stop(&mut self, reason: StopReason) -> Result<(), ClientError> {
        self.watchdog.disarm();
        match reason {
            StopReason::Watchdog { .. } => self.report.watchdog_stops += 1,
            StopReason::LinkDown => self.report.link_down_stops += 1,
            _ => {}
        }
        self.actuator.stop(&reason)?;
        self.poses.applied(0.0, 0.0, Instant::now().into_std());
        Ok(())
    }

    fn on_command(&mut self, c: Command) -> Result<(), ClientError> {
        if !self.filter.accept(c.seq) {
            self.report.commands_ignored += 1;
            tracing::debug!(seq = c.seq, "ignored an old command");
            return Ok(());
        }
        self.report.commands_applied += 1;
        self.reanchor.answered(c.seq, c.pose_estimate);
        self.actuator.observe(&c);
        if let Some(pan) = c.camera_pan_rad.filter(|p| p.is_finite()) {
            self.actuator.point_camera(pan)?;
            self.camera_pan_rad = Some(pan);
        }
        if c.stop {
            self.stop(StopReason::Server {
                seq: c.seq,
                why: c.reason,
            })
        } else {
            self.actuator.apply(&DriveCommand {
                seq: c.seq,
                steering_rad: c.steering_rad,
                speed_m_s: c.speed_m_s,
                reason: c.reason,
            })?;
            self.poses
                .applied(c.speed_m_s, c.steering_rad, Instant::now().into_std());
            self.watchdog.feed(Instant::now());
            Ok(())
        }
    }
}

/// Why one connection's loop ended.
enum SessionEnd {
    Lost(String),
    Shutdown,
    SourceEnded(Result<(), SourceError>),
}

async fn sleep_until_opt(at: Option<Instant>) {
    match at {
        Some(at) => sleep_until(at).await,
        None => std::future::pending().await,
    }
}

/// A frame as read: its pose stamped ([`SharedStamp`]), and where the pose came from.
struct Stamped {
    frame: Frame,
    pose_source: Option<PoseSource>,
}

/// Reads the source at most once per `interval` on a blocking thread, stamps each frame with
/// the pose at its reading, records it when asked, and puts it into the feed.
async fn produce(
    mut source: Box<dyn FrameSource>,
    interval: Duration,
    stamp: SharedStamp,
    mut recorder: Option<FrameRecorder>,
    feed: Arc<Feed<Stamped, SourceError>>,
) {
    let mut ticker = tokio::time::interval(interval);
    ticker.set_missed_tick_behavior(MissedTickBehavior::Delay);
    loop {
        ticker.tick().await;
        let read = tokio::task::spawn_blocking(move || {
            let r = source.next_frame();
            (source, r)
        })
        .await;
        let mut frame = match read {
            Ok((s, Ok(Some(frame)))) => {
                source = s;
                frame
            }
            Ok((_, Ok(None))) => return feed.end(Ok(())),
            Ok((_, Err(e))) => return feed.end(Err(e)),
            Err(e) => return feed.end(Err(SourceError::Other(format!("source panicked: {e}")))),
        };
        // The clock the session's commands are timed by (tokio's, so paused in tests).
        let pose_source = stamp.stamp(&mut frame, Instant::now().into_std());
        if let Some(mut r) = recorder.take() {
            let written = tokio::task::spawn_blocking(move || {
                let w = r.write(&frame);
                (r, frame, w)
            })
            .await;
            match written {
                Ok((r, f, Ok(()))) => {
                    recorder = Some(r);
                    frame = f;
                }
                Ok((_, _, Err(e))) => return feed.end(Err(e)),
                Err(e) => {
                    return feed.end(Err(SourceError::Other(format!("recording panicked: {e}"))));
                }
            }
        }
        feed.put(Stamped { frame, pose_source });
    }
}

/// Aborts a task when dropped.
struct AbortOnDrop(tokio::task::JoinHandle<()>);
impl Drop for AbortOnDrop {
    fn drop(&mut self) {
        self.0.abort();
    }
}

/// What woke the connection loop.
enum Event {
    Shutdown,
    WatchdogDue,
    Message(Option<Result<Message, tokio_tungstenite::tungstenite::Error>>),
    FlightExpired,
    LinkSilent,
    Feed(FeedItem<Stamped, SourceError>),
}

/// Sends one message, but gives up at `limit`: a send that cannot complete by the watchdog's
/// deadline means the link is stalled, and must not keep the watchdog from firing.
async fn send_by(ws: &mut connect::Ws, msg: Message, limit: Instant) -> Result<(), String> {
    match tokio::time::timeout_at(limit, ws.send(msg)).await {
        Ok(Ok(())) => Ok(()),
        Ok(Err(e)) => Err(format!("send failed: {e}")),
        Err(_) => Err("send stalled".into()),
    }
}

/// One connection: frames out, commands in, until the link is lost or the run ends. One task
/// does both reads and writes (no split halves, so no wake-up can be lost between them).
async fn drive<S: Future<Output = ()>>(
    mut ws: connect::Ws,
    driver: &mut Driver,
    feed: &Feed<Stamped, SourceError>,
    cfg: &SessionConfig,
    shutdown: &mut std::pin::Pin<&mut S>,
) -> Result<SessionEnd, ClientError> {
    driver.reanchor.new_connection();
    let mut in_flight: Option<(u64, Instant)> = None;
    let mut source_done: Option<Result<(), SourceError>> = None;
    let mut last_rx = Instant::now();
    let end = loop {
        if in_flight.is_none()
            && let Some(done) = source_done.take()
        {
            break SessionEnd::SourceEnded(done);
        }
        let wd_at = driver.watchdog.expires_at();
        let flight_at = in_flight.map(|(_, t)| t + cfg.deadline);
        let event = tokio::select! {
            biased;
            _ = shutdown.as_mut() => Event::Shutdown,
            _ = sleep_until_opt(wd_at) => Event::WatchdogDue,
            msg = ws.next() => Event::Message(msg),
            _ = sleep_until_opt(flight_at) => Event::FlightExpired,
            _ = sleep_until(last_rx + cfg.link_timeout) => Event::LinkSilent,
            item = feed.next(), if in_flight.is_none() && source_done.is_none() => Event::Feed(item),
        };
        match event {
            Event::Shutdown => break SessionEnd::Shutdown,
            Event::WatchdogDue => {
                if driver.watchdog.check(Instant::now()) {
                    let deadline_ms = cfg.deadline.as_millis() as u64;
                    tracing::warn!(deadline_ms, "no fresh command: stopping");
                    driver.stop(StopReason::Watchdog { deadline_ms })?;
                }
            }
            Event::Message(msg) => {
                last_rx = Instant::now();
                match msg {
                    Some(Ok(Message::Text(text))) => {
                        match serde_json::from_str::<ServerMessage>(text.as_str()) {
                            Ok(ServerMessage::Command(c)) => {
                                let seq = c.seq;
                                driver.on_command(c)?;
                                if in_flight.is_some_and(|(s, _)| seq >= s) {
                                    in_flight = None;
                                }
                            }
                            Ok(ServerMessage::Error {
                                code,
                                message,
                                seq: Some(seq),
                            }) => {
                                tracing::warn!(seq, code, message, "server could not use a frame");
                                driver.actuator.observe_error(seq, &code);
                                if in_flight.is_some_and(|(s, _)| seq >= s) {
                                    in_flight = None;
                                }
                            }
                            Ok(ServerMessage::Error {
                                code,
                                message,
                                seq: None,
                            }) => {
                                break SessionEnd::Lost(format!("server error {code}: {message}"));
                            }
                            Ok(ServerMessage::Ready { .. }) => {}
                            Err(e) => tracing::warn!("unreadable server message: {e}"),
                        }
                    }
                    Some(Ok(Message::Close(_))) | None => {
                        break SessionEnd::Lost("closed by the server".into());
                    }
                    Some(Ok(_)) => {}
                    Some(Err(e)) => break SessionEnd::Lost(e.to_string()),
                }
            }
            Event::FlightExpired => {
                tracing::debug!("no answer to the frame in flight within the deadline");
                in_flight = None;
            }
            Event::LinkSilent => {
                break SessionEnd::Lost(format!(
                    "nothing from the server for {} ms",
                    cfg.link_timeout.as_millis()
                ));
            }
            Event::Feed(FeedItem::Ended(done)) => source_done = Some(done),
            Event::Feed(FeedItem::Item(Stamped { frame, pose_source })) => {
                let pose = driver.reanchor.sent(driver.next_seq, frame.pose);
                let header = FrameHeader {
                    seq: driver.next_seq,
                    pose,
                    captured_ms: Some(frame.captured_ms),
                    // The source's own reading when it has one, else the pan last commanded.
                    camera_pan_rad: frame.camera_pan_rad.or(driver.camera_pan_rad),
                    pose_source,
                };
                let bytes = encode_frame(&header, &frame.image);
                let now = Instant::now();
                let limit = driver
                    .watchdog
                    .expires_at()
                    .unwrap_or(now + cfg.deadline)
                    .max(now + Duration::from_millis(1));
                if let Err(why) = send_by(&mut ws, Message::binary(bytes), limit).await {
                    if driver.watchdog.check(Instant::now()) {
                        let deadline_ms = cfg.deadline.as_millis() as u64;
                        driver.stop(StopReason::Watchdog { deadline_ms })?;
                    }
                    break SessionEnd::Lost(why);
                }
                in_flight = Some((header.seq, now));
                driver.next_seq += 1;
                driver.report.frames_sent += 1;
            }
        }
    };
    if matches!(end, SessionEnd::Shutdown | SessionEnd::SourceEnded(_)) {
        let limit = Instant::now() + Duration::from_secs(1);
        if let Ok(bye) = serde_json::to_string(&ClientMessage::Bye) {
            let _ = send_by(&mut ws, Message::text(bye), limit).await;
        }
        let _ = tokio::time::timeout_at(limit, ws.close(None)).await;
    }
    Ok(end)
}

/// Runs the car: connects to `config.server`, sends `hello`, streams `source`'s frames and
/// applies the server's commands through `actuator`, reconnecting when the link drops, until
/// the source ends, `shutdown` completes, or a fatal error (bad token, rejected hello,
/// actuator failure, source failure, `max_attempts` reached). The car is stopped on every way
/// out.
///
/// Spawns tasks on the current tokio runtime (either flavour); the source is read on tokio's
/// blocking threads.
pub async fn run<S>(
    config: SessionConfig,
    hello: Hello,
    source: Box<dyn FrameSource>,
    actuator: Box<dyn Actuator>,
    shutdown: S,
) -> Result<RunReport, ClientError>
where
    S: Future<Output = ()> + Send,
{
    run_with_sensors(
        config,
        hello,
        source,
        actuator,
        Sensors::default(),
        shutdown,
    )
    .await
}

/// [`run`] on a car with motion sensors: a live camera's frames carry the odometry of the
/// applied commands with the encoders' distance and the gyro's heading in their place
/// ([`FusedOdometry`]). A source with poses of its own sends those; the sensors are unused.
pub async fn run_with_sensors<S>(
    config: SessionConfig,
    hello: Hello,
    source: Box<dyn FrameSource>,
    actuator: Box<dyn Actuator>,
    sensors: Sensors,
    shutdown: S,
) -> Result<RunReport, ClientError>
where
    S: Future<Output = ()> + Send,
{
    config.validate()?;
    let connector = connect::prepare(&config)?;
    let car_id = hello.car_id.clone();
    let hello_vehicle = hello.vehicle;
    let hello_json = serde_json::to_string(&ClientMessage::Hello(Box::new(hello)))
        .map_err(|e| ClientError::Config(format!("hello: {e}")))?;
    let poses = if source.has_own_poses() {
        PoseStamp::Own(source.pose_source())
    } else {
        // The server's defaults when the hello names no vehicle (groundnav-nav).
        let (wheelbase_m, max_steer_rad) = hello_vehicle.map_or((0.16, 30f64.to_radians()), |v| {
            (v.wheelbase_m, v.max_steer_rad)
        });
        PoseStamp::Odometry {
            wheelbase_m,
            max_steer_rad,
            sensors: Some(sensors),
            odometry: None,
        }
    };
    let poses = SharedStamp::new(poses);
    let (recorder, actuator) = match &config.record {
        Some(dir) => {
            let recorder =
                FrameRecorder::new(dir).map_err(|e| ClientError::Record(e.to_string()))?;
            let actuator: Box<dyn Actuator> = Box::new(
                RecordingActuator::new(actuator, dir)
                    .map_err(|e| ClientError::Record(format!("{}: {e}", dir.display())))?,
            );
            (Some(recorder), actuator)
        }
        None => (None, actuator),
    };
    let feed: Arc<Feed<Stamped, SourceError>> = Arc::new(Feed::default());
    let _producer = AbortOnDrop(tokio::spawn(produce(
        source,
        config.frame_interval,
        poses.clone(),
        recorder,
        feed.clone(),
    )));
    let mut driver = Driver {
        actuator,
        watchdog: Watchdog::new(config.deadline),
        filter: SeqFilter::new(),
        report: RunReport::default(),
        next_seq: 1,
        camera_pan_rad: None,
        poses,
        reanchor: Reanchor::default(),
    };
    driver.stop(StopReason::Startup)?;
    let rng = config
        .jitter_seed
        .map_or_else(XorShift64::from_entropy, XorShift64::new);
    let mut backoff = Backoff::new(config.backoff_initial, config.backoff_max, rng);
    let mut failures = 0u32;
    let shutdown = std::pin::pin!(shutdown);
    let mut shutdown = shutdown;
    let result: Result<RunEnd, ClientError> = loop {
        let attempt = tokio::select! {
            biased;
            _ = shutdown.as_mut() => break Ok(RunEnd::Shutdown),
            a = connect::open(&config, &connector, &car_id, &hello_json) => a,
        };
        match attempt {
            Ok((ws, session)) => {
                tracing::info!(session, server = config.server, "session ready");
                backoff.reset();
                failures = 0;
                driver.report.connections += 1;
                match drive(ws, &mut driver, &feed, &config, &mut shutdown).await {
                    Err(e) => break Err(e),
                    Ok(SessionEnd::Shutdown) => break Ok(RunEnd::Shutdown),
                    Ok(SessionEnd::SourceEnded(Ok(()))) => break Ok(RunEnd::SourceEnded),
                    Ok(SessionEnd::SourceEnded(Err(e))) => break Err(e.into()),
                    Ok(SessionEnd::Lost(why)) => {
                        tracing::warn!(why, "link lost: stopping and reconnecting");
                        if let Err(e) = driver.stop(StopReason::LinkDown) {
                            break Err(e);
                        }
                    }
                }
            }
            Err(Failure::Fatal(e)) => break Err(e),
            Err(Failure::Retry(why)) => {
                failures += 1;
                tracing::warn!(why, failures, "connection failed");
                if config.max_attempts.is_some_and(|max| failures >= max) {
                    break Err(ClientError::GaveUp {
                        attempts: failures,
                        last: why,
                    });
                }
            }
        }
        let delay = backoff.next_delay();
        tracing::debug!(delay_ms = delay.as_millis() as u64, "reconnecting after");
        tokio::select! {
            biased;
            _ = shutdown.as_mut() => break Ok(RunEnd::Shutdown),
            _ = sleep(delay) => {}
        }
    };
    let final_reason = match &result {
        Ok(RunEnd::Shutdown) => StopReason::Shutdown,
        Ok(RunEnd::SourceEnded) | Err(ClientError::Source(_)) => StopReason::SourceEnded,
        Err(_) => StopReason::LinkDown,
    };
    let stopped = driver.stop(final_reason);
    driver.report.frames_dropped = feed.dropped();
    let end = result?;
    stopped?;
    driver.report.end = Some(end);
    Ok(driver.report)
}
