//! The stream mode (`--cars N,..`): N simulated cars over `/v1/stream` at once.
//!
//! Each car is the car client's own session ([`groundnav_car::run`]: hello, frames, commands,
//! one frame in flight, the watchdog) driving the drive harness's simulated car in a simulated
//! room ([`groundnav_drive::rig::SimRig`]), which renders what its camera sees (640x480 JPEG)
//! and moves by the commands it gets. The session reads a frame at most every 1/`--fps` s; the
//! simulated car waits (up to the watchdog's deadline) for the answer to its previous frame,
//! so a server slower than the frame rate makes the car send fewer frames, as a real car does.
//!
//! Thin wrappers around the harness's source and actuator time every frame: the source tags
//! each frame's `captured_ms` (echoed by the server) with a per-session increasing
//! millisecond stamp and notes when it handed the frame out; the actuator, seeing the command
//! that echoes it, takes the frame→command latency. A car whose mission is done starts a new
//! session in another room; a car whose upgrade is answered 503 stops (counted as refused);
//! a car whose session fails otherwise stops (counted by error).

use super::report::{Latency, latency_of};
use super::{LoadtestArgs, loopback_addrs, render};
use crate::cli::http::Target;
use anyhow::Context;
use groundnav_car::{
    Actuator, ActuatorError, ClientError, DriveCommand, Frame, FrameSource, RunEnd, SourceError,
    StopReason,
};
use groundnav_drive::link::{EndedBy, SimActuator, SimSource};
use groundnav_drive::mission::{self, MissionError};
use groundnav_drive::rig::{SimRig, session_config};
use groundnav_drive::{DriveConfig, DriveError};
use groundnav_protocol::Command;
use serde::Serialize;
use std::collections::{BTreeMap, HashMap};
use std::fmt::Write;
use std::process::ExitCode;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant};

/// Most cars accepted in one level.
const MAX_CARS: usize = 256;
/// Highest frame rate accepted per car, frames per second.
const MAX_FPS: f64 = 100.0;
/// Frames per second per car by default (`--fps`).
const DEFAULT_FPS: f64 = 10.0;
/// The car client's watchdog by default (`--deadline-ms`), milliseconds.
const DEFAULT_DEADLINE_MS: u64 = groundnav_car::watchdog::DEFAULT_DEADLINE_MS;

/// What one level of cars measured.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StreamReport {
    /// Simulated cars streaming at once.
    pub cars: usize,
    /// Frame rate each car sends at most, frames per second.
    pub fps: f64,
    /// Measured window: from the end of the warm-up to the end of the last car's session,
    /// seconds.
    pub window_s: f64,
    /// Sessions the cars started (one per car, plus one per mission done and begun again).
    pub sessions: u64,
    /// Sessions whose upgrade the server refused with 503 (too many sessions).
    pub refused: u64,
    /// Frames the cars handed to their sessions in the window.
    pub frames: u64,
    /// Of those, frames whose command came back.
    pub answered: u64,
    /// Of those, frames the server answered with an error instead of a command, by code.
    pub frame_errors: BTreeMap<String, u64>,
    /// Frames per car per second of the window.
    pub frames_per_car_per_s: f64,
    /// Commands received in the window (stops included), by the server's reason.
    pub reasons: BTreeMap<String, u64>,
    /// Commands received in the window: the sum of `reasons`.
    pub commands: u64,
    /// Times a car's watchdog stopped it in the window (no fresh command within the deadline).
    pub watchdog_stops: u64,
    /// Times a session's link dropped in the window (the car stopped and reconnected).
    pub link_down_stops: u64,
    /// How the sessions ended: `duration`, `mission_done`, `max_frames`, `refused`, `error`.
    pub ended: BTreeMap<String, u64>,
    /// Sessions that ended with an error other than a refusal, by kind.
    pub errors: BTreeMap<String, u64>,
    /// Frame handed out → its command received, of the answered frames, ms.
    pub latency: Option<Latency>,
}

/// What the cars of a level count, shared by all of them.
#[derive(Debug, Default)]
struct Tally {
    sessions: u64,
    refused: u64,
    frames: u64,
    answered: u64,
    frame_errors: BTreeMap<String, u64>,
    reasons: BTreeMap<String, u64>,
    watchdog_stops: u64,
    link_down_stops: u64,
    ended: BTreeMap<String, u64>,
    errors: BTreeMap<String, u64>,
    latencies: Vec<Duration>,
}

/// A lock that a panicking holder did not spoil (the counts stay consistent per field).
fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|p| p.into_inner())
}

/// The clock and counters one car's wrappers share.
struct Clock {
    /// Where the level counts.
    tally: Arc<Mutex<Tally>>,
    /// Frames handed out, not yet answered: `captured_ms` → when (measured frames only).
    pending: Mutex<HashMap<u64, Instant>>,
    /// When the measured window opens.
    window_start: Instant,
    /// Frames this car may still hand out in the window.
    remaining: Arc<AtomicU64>,
    /// Stops of this session because its link dropped, in the window (the session's own
    /// final stop after an error included).
    link_down: AtomicU64,
}

/// The harness's source, with every frame timed and counted.
struct TimedSource {
    inner: SimSource,
    clock: Arc<Clock>,
    epoch: Instant,
    last_ms: Option<u64>,
}

impl FrameSource for TimedSource {
    fn next_frame(&mut self) -> Result<Option<Frame>, SourceError> {
        let measured = Instant::now() >= self.clock.window_start;
        if measured && self.clock.remaining.load(Ordering::SeqCst) == 0 {
            return Ok(None);
        }
        let Some(mut frame) = self.inner.next_frame()? else {
            return Ok(None);
        };
        let now = Instant::now();
        // Strictly increasing, so each frame's answer finds its own send time.
        let ms = (now - self.epoch).as_millis() as u64;
        let ms = self.last_ms.map_or(ms, |last| ms.max(last + 1));
        self.last_ms = Some(ms);
        frame.captured_ms = ms;
        if now >= self.clock.window_start {
            let _ = self
                .clock
                .remaining
                .fetch_update(Ordering::SeqCst, Ordering::SeqCst, |r| r.checked_sub(1));
            lock(&self.clock.pending).insert(ms, now);
            lock(&self.clock.tally).frames += 1;
        }
        Ok(Some(frame))
    }
}

/// The harness's actuator, with every command matched to its frame.
struct TimedActuator {
    inner: SimActuator,
    clock: Arc<Clock>,
}

impl Actuator for TimedActuator {
    fn apply(&mut self, command: &DriveCommand) -> Result<(), ActuatorError> {
        self.inner.apply(command)
    }

    fn stop(&mut self, reason: &StopReason) -> Result<(), ActuatorError> {
        if Instant::now() >= self.clock.window_start {
            match reason {
                StopReason::Watchdog { .. } => lock(&self.clock.tally).watchdog_stops += 1,
                StopReason::LinkDown => {
                    self.clock.link_down.fetch_add(1, Ordering::SeqCst);
                }
                _ => {}
            }
        }
        self.inner.stop(reason)
    }

    fn point_camera(&mut self, pan_rad: f64) -> Result<(), ActuatorError> {
        self.inner.point_camera(pan_rad)
    }

    fn observe(&mut self, c: &Command) {
        let now = Instant::now();
        let sent = c
            .captured_ms
            .and_then(|ms| lock(&self.clock.pending).remove(&ms));
        if now >= self.clock.window_start {
            let mut t = lock(&self.clock.tally);
            *t.reasons.entry(c.reason.to_string()).or_insert(0) += 1;
            if let Some(at) = sent {
                t.answered += 1;
                t.latencies.push(now - at);
            }
        }
        self.inner.observe(c);
    }

    fn observe_error(&mut self, seq: u64, code: &str) {
        // The error names the frame by `seq`, which the source does not know: it answers the
        // frame in flight, the newest handed out (the simulated car hands out no other until
        // an answer or the deadline).
        let mut pending = lock(&self.clock.pending);
        let newest = pending.keys().max().copied();
        if let Some(ms) = newest {
            pending.remove(&ms);
            drop(pending);
            *lock(&self.clock.tally)
                .frame_errors
                .entry(code.to_string())
                .or_insert(0) += 1;
        }
        self.inner.observe_error(seq, code);
    }
}

/// What every car of a run drives with.
#[derive(Debug, Clone)]
struct Settings {
    url: String,
    token: Option<String>,
    fps: f64,
    deadline: Duration,
    mission: String,
    first_room: u64,
    max_frames: Option<u64>,
}

impl Settings {
    /// A session's drive in `room`: the harness's defaults (0.25 s simulated per frame), no
    /// frame budget or stuck limit of its own (the level's window and budget end it), one
    /// connection attempt (a refused or lost link ends the session).
    fn drive(&self, room: u64) -> DriveConfig {
        let mut cfg = DriveConfig::new(room);
        cfg.formula = self.mission.clone();
        cfg.server = Some(self.url.clone());
        cfg.token = self.token.clone();
        cfg.deadline = self.deadline;
        cfg.answer_grace = self.deadline;
        cfg.max_frames = u64::MAX;
        cfg.max_stuck_frames = u64::MAX;
        cfg.max_attempts = 1;
        cfg
    }
}

/// Runs every level of cars of `args` in turn and prints the report.
pub(super) fn run(args: &LoadtestArgs) -> anyhow::Result<ExitCode> {
    anyhow::ensure!(
        args.cars.iter().all(|&c| (1..=MAX_CARS).contains(&c)),
        "--cars values must be from 1 to {MAX_CARS}"
    );
    let fps = args.fps.unwrap_or(DEFAULT_FPS);
    anyhow::ensure!(
        fps.is_finite() && fps > 0.0 && fps <= MAX_FPS,
        "--fps must be frames per second above 0 and at most {MAX_FPS}"
    );
    let deadline_ms = args.deadline_ms.unwrap_or(DEFAULT_DEADLINE_MS);
    anyhow::ensure!(deadline_ms >= 1, "--deadline-ms must be at least 1");
    anyhow::ensure!(
        args.max_frames != Some(0),
        "--max-frames must be at least 1"
    );
    let mission = args
        .mission
        .clone()
        .unwrap_or_else(|| mission::REPORT_FORMULA.to_string());
    mission::formula_regions(&mission).context("--mission")?;
    let rest = args.url.strip_prefix("ws://").with_context(|| {
        format!(
            "--cars needs a plain ws://HOST:PORT/v1/stream URL (TLS ends at the ingress), not {}",
            args.url
        )
    })?;
    let target = Target::parse(&format!("http://{rest}"))?;
    super::super::drive::quiet_logs();
    let settings = Arc::new(Settings {
        url: args.url.clone(),
        token: args.token.clone().filter(|t| !t.is_empty()),
        fps,
        deadline: Duration::from_millis(deadline_ms),
        mission,
        first_room: args.first_room.unwrap_or(1),
        max_frames: args.max_frames,
    });
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .context("starting the async runtime")?;
    let reports = runtime.block_on(async {
        loopback_addrs(&target, &args.url).await?;
        let mut reports = Vec::new();
        for &cars in &args.cars {
            if !args.json {
                eprintln!(
                    "{cars} car(s) at {} fps: {:.1} s warm-up, {:.1} s measured",
                    settings.fps, args.warmup_s, args.duration_s
                );
            }
            reports.push(
                run_level(
                    settings.clone(),
                    cars,
                    Duration::from_secs_f64(args.warmup_s),
                    Duration::from_secs_f64(args.duration_s),
                )
                .await,
            );
        }
        anyhow::Ok(reports)
    })?;
    print!("{}", render(&reports, args.json, table)?);
    Ok(ExitCode::SUCCESS)
}

/// Runs `cars` cars at once until the window closes (or each car's frame budget is spent).
async fn run_level(
    settings: Arc<Settings>,
    cars: usize,
    warmup: Duration,
    duration: Duration,
) -> StreamReport {
    let start = Instant::now();
    let window_start = start + warmup;
    let end = window_start + duration;
    let tally: Arc<Mutex<Tally>> = Arc::default();
    let tasks: Vec<_> = (0..cars)
        .map(|slot| {
            let car = Car {
                settings: settings.clone(),
                slot,
                cars,
                tally: tally.clone(),
                epoch: start,
                window_start,
                end,
            };
            tokio::spawn(car.drive())
        })
        .collect();
    for task in tasks {
        let _ = task.await;
    }
    let finished = Instant::now().min(end);
    let t = std::mem::take(&mut *lock(&tally));
    let window_s = finished
        .saturating_duration_since(window_start)
        .as_secs_f64();
    StreamReport {
        cars,
        fps: settings.fps,
        window_s,
        sessions: t.sessions,
        refused: t.refused,
        frames: t.frames,
        answered: t.answered,
        frame_errors: t.frame_errors,
        frames_per_car_per_s: if window_s > 0.0 {
            t.frames as f64 / window_s / cars as f64
        } else {
            0.0
        },
        commands: t.reasons.values().sum(),
        reasons: t.reasons,
        watchdog_stops: t.watchdog_stops,
        link_down_stops: t.link_down_stops,
        ended: t.ended,
        errors: t.errors,
        latency: latency_of(t.latencies),
    }
}

/// One car of a level.
struct Car {
    settings: Arc<Settings>,
    /// Its index among the level's cars.
    slot: usize,
    /// The level's cars.
    cars: usize,
    tally: Arc<Mutex<Tally>>,
    /// The level's start: the epoch of the frames' `captured_ms`.
    epoch: Instant,
    window_start: Instant,
    end: Instant,
}

impl Car {
    /// Sessions one after the other (car `slot` of `cars` drives room `first_room + slot`,
    /// then `+ cars` after each mission done) until the level's end, its frame budget, a
    /// refusal or an error.
    async fn drive(self) {
        let tally = &self.tally;
        let remaining = Arc::new(AtomicU64::new(self.settings.max_frames.unwrap_or(u64::MAX)));
        let mut room = self.settings.first_room.wrapping_add(self.slot as u64);
        while Instant::now() < self.end && remaining.load(Ordering::SeqCst) > 0 {
            let cfg = self.settings.drive(room);
            room = room.wrapping_add(self.cars as u64);
            let built = {
                let cfg = cfg.clone();
                tokio::task::spawn_blocking(move || SimRig::new(&cfg)).await
            };
            let rig = match built {
                Ok(Ok(rig)) => rig,
                // A room without room for the mission: the next one.
                Ok(Err(DriveError::Mission(
                    MissionError::NoStart(..) | MissionError::NoGoals(_),
                ))) => continue,
                Ok(Err(e)) => return count_end(tally, "error", Some(format!("drive: {e}"))),
                Err(e) => {
                    return count_end(tally, "error", Some(format!("building the car: {e}")));
                }
            };
            lock(tally).sessions += 1;
            let clock = Arc::new(Clock {
                tally: tally.clone(),
                pending: Mutex::default(),
                window_start: self.window_start,
                remaining: remaining.clone(),
                link_down: AtomicU64::new(0),
            });
            let source = TimedSource {
                inner: rig.source,
                clock: clock.clone(),
                epoch: self.epoch,
                last_ms: None,
            };
            let actuator = TimedActuator {
                inner: rig.actuator,
                clock: clock.clone(),
            };
            let mut session = session_config(&cfg, self.settings.url.clone());
            session.frame_interval = Duration::from_secs_f64(1.0 / self.settings.fps);
            let result = groundnav_car::run(
                session,
                rig.hello,
                Box::new(source),
                Box::new(actuator),
                tokio::time::sleep_until(self.end.into()),
            )
            .await;
            // A session that ends with an error (other than its source's) stops the car as
            // if its link dropped, once more: that stop is the session's end, not a drop.
            let final_stop = matches!(&result, Err(e) if !matches!(e, ClientError::Source(_)));
            let drops = clock.link_down.load(Ordering::SeqCst);
            lock(tally).link_down_stops += drops.saturating_sub(u64::from(final_stop));
            match result {
                Ok(report) if report.end == Some(RunEnd::Shutdown) => {
                    count_end(tally, "duration", None)
                }
                Ok(_) if rig.shared.lock().ended_by == Some(EndedBy::Done) => {
                    count_end(tally, "mission_done", None)
                }
                Ok(_) => count_end(tally, "max_frames", None),
                Err(ClientError::GaveUp { last, .. }) if last == "HTTP 503" => {
                    lock(tally).refused += 1;
                    return count_end(tally, "refused", None);
                }
                Err(e) => return count_end(tally, "error", Some(error_kind(&e))),
            }
        }
    }
}

/// Counts a session's end, and its error if it had one.
fn count_end(tally: &Mutex<Tally>, how: &str, error: Option<String>) {
    let mut t = lock(tally);
    *t.ended.entry(how.to_string()).or_insert(0) += 1;
    if let Some(e) = error {
        *t.errors.entry(e).or_insert(0) += 1;
    }
}

/// A short name of a session's error for the report.
fn error_kind(e: &ClientError) -> String {
    match e {
        ClientError::BadUrl { .. } => "bad_url".into(),
        ClientError::Unauthorized(s) => format!("unauthorized_{s}"),
        ClientError::Refused(s) => format!("refused_{s}"),
        ClientError::HelloRejected { code, .. } => format!("hello_rejected:{code}"),
        ClientError::Tls(_) => "tls".into(),
        ClientError::Config(m) => format!("config: {m}"),
        ClientError::Actuator(_) => "actuator".into(),
        ClientError::Record(_) => "record".into(),
        ClientError::Source(_) => "source".into(),
        ClientError::GaveUp { last, .. } => format!("gave_up: {last}"),
    }
}

/// A map as `key n, key n`.
fn counts(m: &BTreeMap<String, u64>) -> String {
    let list: Vec<String> = m.iter().map(|(k, v)| format!("{k} {v}")).collect();
    list.join(", ")
}

/// One row per level, then its commands by reason, how sessions ended, and errors.
fn table(reports: &[StreamReport]) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "{:>4} {:>8} {:>8} {:>7} {:>8} {:>8} {:>8} {:>8}  {:>24} {:>8} {:>9}",
        "cars",
        "sessions",
        "refused",
        "frames",
        "answered",
        "fps/car",
        "commands",
        "window s",
        "p50/p90/p99/max ms",
        "watchdog",
        "link down"
    );
    for r in reports {
        let _ = writeln!(
            out,
            "{:>4} {:>8} {:>8} {:>7} {:>8} {:>8.2} {:>8} {:>8.1}  {:>24} {:>8} {:>9}",
            r.cars,
            r.sessions,
            r.refused,
            r.frames,
            r.answered,
            r.frames_per_car_per_s,
            r.commands,
            r.window_s,
            Latency::text(&r.latency),
            r.watchdog_stops,
            r.link_down_stops
        );
        let _ = writeln!(out, "     reasons: {}", counts(&r.reasons));
        let _ = writeln!(out, "     sessions ended: {}", counts(&r.ended));
        if !r.errors.is_empty() {
            let _ = writeln!(out, "     errors: {}", counts(&r.errors));
        }
    }
    out
}
