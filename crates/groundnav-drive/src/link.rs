//! The simulator's side of the car client: a [`FrameSource`] that moves the simulated car and
//! renders what its camera sees, and an [`Actuator`] that records what the session tells the
//! car, joined by one shared record.
//!
//! Time is simulated: every frame stands for `dt` seconds of driving. The source hands out a
//! frame, then waits (in real time, up to a grace period) for the session to apply the command
//! answering it, drives the car by that command for `dt`, and renders the next frame. So the
//! drive does not depend on how fast this machine renders or segments; only when no answer
//! comes (the server is gone) does the car stand still for that step, as the session's
//! watchdog or link-down stop left it. Real latencies are measured separately.

use super::car::{Control, SimCar};
use super::odometry::{CommandReckoner, OdometryMode};
use super::record::Tap;
use super::world::World;
use groundnav_car::{
    Actuator, ActuatorError, DriveCommand, Frame, FrameSource, SourceError, StopReason,
};
use groundnav_core::camera::{CameraMount, CameraPose, Intrinsics, Pose2};
use groundnav_protocol::{Command, MapSnapshot, Pose, PoseSource, Reason};
use groundnav_sim::RenderParams;
use serde::Serialize;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::time::{Duration, Instant};

/// Live counters of a drive, for a caller that watches it (the kill test).
#[derive(Debug)]
pub struct Progress {
    /// The drive's real-time epoch: every `real_ms` of the records counts from here.
    pub start: Instant,
    frames: AtomicU64,
    commands: AtomicU64,
}

impl Progress {
    /// Counters starting now.
    pub fn new() -> Self {
        Progress {
            start: Instant::now(),
            frames: AtomicU64::new(0),
            commands: AtomicU64::new(0),
        }
    }
    /// Frames handed to the session so far.
    pub fn frames(&self) -> u64 {
        self.frames.load(Ordering::SeqCst)
    }
    /// Drive commands applied so far.
    pub fn commands(&self) -> u64 {
        self.commands.load(Ordering::SeqCst)
    }
    /// Milliseconds since [`Progress::start`].
    pub fn now_ms(&self) -> f64 {
        self.start.elapsed().as_secs_f64() * 1000.0
    }
}

impl Default for Progress {
    fn default() -> Self {
        Self::new()
    }
}

/// Something the actuator was told, with the real time it happened.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ActuatorEvent {
    /// Real time since the drive's start, milliseconds.
    pub real_ms: f64,
    /// Frames handed out when it happened.
    pub frames: u64,
    /// `apply` or `stop`.
    pub kind: &'static str,
    /// The answered frame, for commands and server stops.
    pub seq: Option<u64>,
    /// Steering, radians (0 for stops).
    pub steering_rad: f64,
    /// Speed, m/s (0 for stops).
    pub speed_m_s: f64,
    /// The server's reason, or the stop's cause (`watchdog`, `link_down`, `startup`, ...).
    pub reason: String,
}

/// One simulation step: the frame rendered at its end and how the car got there.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StepRecord {
    /// Frame index (0 = the start, before any command).
    pub frame: u64,
    /// Simulated time of the frame, seconds.
    pub t_s: f64,
    /// Real time the frame was handed out, milliseconds since the start.
    pub real_ms: f64,
    /// True pose `[x, y, yaw]` (metres, radians).
    pub truth: [f64; 3],
    /// Pose sent with the frame (what `--odometry` says: by default the simulated encoders').
    pub odometry: [f64; 3],
    /// The control driven during the step into this frame.
    pub control: Control,
    /// What decided it: `command`, `server_stop:<why>`, `no_answer`, or `start`.
    pub decided_by: String,
    /// Collision events so far.
    pub collisions: u64,
    /// The camera's pan from the heading when the frame was rendered, radians (0 for a
    /// fixed camera).
    pub camera_pan_rad: f64,
    /// The frame's `captured_ms` (echoed by the command answering it).
    pub captured_ms: u64,
}

/// A true pose at a simulation sub-step.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PathPoint {
    /// Simulated time, seconds.
    pub t_s: f64,
    /// x, metres.
    pub x_m: f64,
    /// y, metres.
    pub y_m: f64,
    /// Heading, radians.
    pub yaw_rad: f64,
}

/// A collision event: the footprint entered contact with an obstacle of the true map.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Collision {
    /// Simulated time, seconds.
    pub t_s: f64,
    /// x, metres.
    pub x_m: f64,
    /// y, metres.
    pub y_m: f64,
}

/// A server command as the actuator observed it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ObservedCommand {
    /// Real time, milliseconds since the start.
    pub real_ms: f64,
    /// Frames handed out at that time.
    pub frames: u64,
    /// The answered frame.
    pub seq: u64,
    /// Stop?
    pub stop: bool,
    /// The server's reason.
    pub reason: Reason,
    /// Regions reached so far, as the server says.
    pub goals_reached: Vec<String>,
    /// The region it heads for.
    pub next_goal: Option<String>,
    /// Frame handed out to command applied, milliseconds, measured by the client.
    pub latency_ms: Option<f64>,
    /// The server's own processing time, milliseconds.
    pub server_ms: f64,
    /// The answered frame's `captured_ms`, echoed.
    pub captured_ms: Option<u64>,
    /// The server's pose estimate `[x, y, yaw]`, when it sent one (metres, radians).
    pub pose_estimate: Option<[f64; 3]>,
    /// The quality the server gave it.
    pub pose_quality: Option<f64>,
}

/// Why the source stopped handing out frames.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum EndedBy {
    /// The server said the mission is done.
    Done,
    /// The frame budget ran out.
    MaxFrames,
    /// The server kept the car stopped for too many frames in a row.
    Stuck,
}

/// Everything the drive records, shared by the source and the actuator.
#[derive(Debug, Default)]
pub struct Record {
    /// Steps, one per frame.
    pub steps: Vec<StepRecord>,
    /// True poses at every sub-step.
    pub path: Vec<PathPoint>,
    /// Collision events.
    pub collisions: Vec<Collision>,
    /// Everything the actuator was told.
    pub events: Vec<ActuatorEvent>,
    /// Every accepted server command.
    pub commands: Vec<ObservedCommand>,
    /// The newest map the server attached.
    pub map: Option<MapSnapshot>,
    /// Why the source ended.
    pub ended_by: Option<EndedBy>,
    /// The server said `done`.
    pub done: bool,
    current: Option<Control>,
    /// The pan the session last asked the camera for, radians.
    pan_target: f64,
    answer: Option<(Control, String)>,
    handed_out: Option<Instant>,
    frames: u64,
}

/// The record and its wake-up signal.
pub struct Shared {
    record: Mutex<Record>,
    signal: Condvar,
    progress: Arc<Progress>,
    /// The MCAP recording of the drive, when there is one.
    tap: Mutex<Option<Tap>>,
}

impl Shared {
    /// An empty record on `progress`'s clock.
    pub fn new(progress: Arc<Progress>) -> Arc<Self> {
        Arc::new(Shared {
            record: Mutex::new(Record::default()),
            signal: Condvar::new(),
            progress,
            tap: Mutex::new(None),
        })
    }

    /// Records the drive through `tap` from now on.
    pub fn set_tap(&self, tap: Tap) {
        *self.tap.lock().unwrap_or_else(|p| p.into_inner()) = Some(tap);
    }

    /// The recording's tap, taken out (to finish it).
    pub fn take_tap(&self) -> Option<Tap> {
        self.tap.lock().unwrap_or_else(|p| p.into_inner()).take()
    }

    fn with_tap(&self, f: impl FnOnce(&mut Tap)) {
        if let Some(t) = self.tap.lock().unwrap_or_else(|p| p.into_inner()).as_mut() {
            f(t);
        }
    }

    /// The record (a poisoned lock is still read: the data stays consistent per field).
    pub fn lock(&self) -> MutexGuard<'_, Record> {
        self.record.lock().unwrap_or_else(|p| p.into_inner())
    }

    fn now_ms(&self) -> f64 {
        self.progress.now_ms()
    }
}

/// The simulated car's actuator: records and wakes the source.
pub struct SimActuator {
    shared: Arc<Shared>,
}

impl SimActuator {
    /// An actuator writing into `shared`.
    pub fn new(shared: Arc<Shared>) -> Self {
        SimActuator { shared }
    }
}

fn stop_name(reason: &StopReason) -> String {
    match reason {
        StopReason::Startup => "startup".into(),
        StopReason::Server { why, .. } => format!("server:{why}"),
        StopReason::Watchdog { .. } => "watchdog".into(),
        StopReason::LinkDown => "link_down".into(),
        StopReason::SourceEnded => "source_ended".into(),
        StopReason::Shutdown => "shutdown".into(),
    }
}

impl Actuator for SimActuator {
    fn apply(&mut self, command: &DriveCommand) -> Result<(), ActuatorError> {
        let now = self.shared.now_ms();
        let mut r = self.shared.lock();
        let control = Control {
            steering_rad: command.steering_rad,
            speed_m_s: command.speed_m_s,
        };
        r.current = Some(control);
        r.answer = Some((control, "command".into()));
        let frames = r.frames;
        r.events.push(ActuatorEvent {
            real_ms: now,
            frames,
            kind: "apply",
            seq: Some(command.seq),
            steering_rad: command.steering_rad,
            speed_m_s: command.speed_m_s,
            reason: command.reason.to_string(),
        });
        drop(r);
        self.shared.progress.commands.fetch_add(1, Ordering::SeqCst);
        self.shared.signal.notify_all();
        Ok(())
    }

    fn stop(&mut self, reason: &StopReason) -> Result<(), ActuatorError> {
        let now = self.shared.now_ms();
        let mut r = self.shared.lock();
        r.current = None;
        let seq = match reason {
            StopReason::Server { seq, why } => {
                r.answer = Some((Control::STOP, format!("server_stop:{why}")));
                Some(*seq)
            }
            _ => None,
        };
        let frames = r.frames;
        r.events.push(ActuatorEvent {
            real_ms: now,
            frames,
            kind: "stop",
            seq,
            steering_rad: 0.0,
            speed_m_s: 0.0,
            reason: stop_name(reason),
        });
        drop(r);
        self.shared.signal.notify_all();
        Ok(())
    }

    fn point_camera(&mut self, pan_rad: f64) -> Result<(), ActuatorError> {
        self.shared.lock().pan_target = pan_rad;
        Ok(())
    }

    fn observe(&mut self, c: &Command) {
        let now = self.shared.now_ms();
        let mut r = self.shared.lock();
        let latency_ms = r.handed_out.map(|t| t.elapsed().as_secs_f64() * 1000.0);
        if c.stop && c.reason == Reason::Done {
            r.done = true;
        }
        if let Some(m) = &c.map {
            r.map = Some(m.clone());
        }
        self.shared.with_tap(|t| t.command(c));
        let frames = r.frames;
        r.commands.push(ObservedCommand {
            real_ms: now,
            frames,
            seq: c.seq,
            stop: c.stop,
            reason: c.reason,
            goals_reached: c.goals_reached.clone(),
            next_goal: c.next_goal.clone(),
            latency_ms,
            server_ms: c.server_ms,
            captured_ms: c.captured_ms,
            pose_estimate: c.pose_estimate.map(|p| [p.x_m, p.y_m, p.yaw_rad]),
            pose_quality: c.pose_quality,
        });
    }
}

/// How the source drives and renders.
#[derive(Debug, Clone)]
pub struct SourceSettings {
    /// Simulated time per frame, seconds.
    pub dt_s: f64,
    /// Frames to hand out at most (the start frame included).
    pub max_frames: u64,
    /// End after this many consecutive server stops (other than `done`).
    pub max_stuck_frames: u64,
    /// Longest real wait for the answer to a frame.
    pub answer_grace: Duration,
    /// The camera's intrinsics.
    pub intrinsics: Intrinsics,
    /// JPEG quality of the frames sent, 1–100.
    pub jpeg_quality: u8,
    /// Sensor noise of the renders, 8-bit levels.
    pub noise_sigma: f32,
    /// Where to keep every frame sent (`frame-NNNN.jpg`, the bytes sent), its true floor
    /// mask (`floor-NNNN.png`, 255 = floor) and where it was taken (`place-NNNN.json`: the
    /// car's true pose, the camera's pose, mount and intrinsics, the car's radius), for looking
    /// at what the server saw.
    pub keep_frames: Option<std::path::PathBuf>,
    /// What pose the car sends ([`OdometryMode`]).
    pub odometry: OdometryMode,
}

/// The simulator as a frame source.
pub struct SimSource {
    world: Arc<World>,
    car: SimCar,
    settings: SourceSettings,
    shared: Arc<Shared>,
    exposure: Option<f32>,
    in_contact: bool,
    stuck: u64,
    frames: u64,
    /// The last frame's `captured_ms` (each frame's is larger, so commands echo a unique one).
    last_captured_ms: u64,
    /// Where the car started (the `none` mode's pose).
    start: Pose,
    /// The `commands` mode's dead reckoning.
    reckoner: CommandReckoner,
}

impl SimSource {
    /// A source that drives `car` in `world`, recording into `shared`.
    pub fn new(
        world: Arc<World>,
        car: SimCar,
        settings: SourceSettings,
        shared: Arc<Shared>,
    ) -> Self {
        let in_contact = world.disc_hits(car.truth.x_m, car.truth.y_m, car.params.radius_m);
        let start = Pose {
            x_m: car.truth.x_m,
            y_m: car.truth.y_m,
            yaw_rad: car.truth.heading_rad,
        };
        let reckoner = CommandReckoner::new(start, car.params.wheelbase_m, world.seed);
        SimSource {
            start,
            reckoner,
            world,
            car,
            settings,
            shared,
            exposure: None,
            in_contact,
            stuck: 0,
            frames: 0,
            last_captured_ms: 0,
        }
    }

    /// Waits for the answer to the last frame handed out; the control to drive and what
    /// decided it.
    fn wait_answer(&self) -> (Control, String) {
        let mut r = self.shared.lock();
        let until = r.handed_out.unwrap_or_else(Instant::now) + self.settings.answer_grace;
        loop {
            if let Some(a) = r.answer.take() {
                return a;
            }
            let now = Instant::now();
            if now >= until {
                let c = r.current.unwrap_or(Control::STOP);
                return (c, "no_answer".into());
            }
            r = self
                .shared
                .signal
                .wait_timeout(r, until - now)
                .map(|(g, _)| g)
                .unwrap_or_else(|p| p.into_inner().0);
        }
    }

    fn render(&mut self) -> Result<Vec<u8>, SourceError> {
        let p = self.car.params;
        let cam = CameraPose {
            pose: Pose2::new(
                self.car.truth.x_m,
                self.car.truth.y_m,
                self.car.truth.heading_rad + self.car.camera_pan_rad,
            ),
            mount: CameraMount {
                height_m: p.camera_height_m,
                pitch_rad: p.camera_pitch_rad,
            },
        };
        let opts = RenderParams {
            noise_sigma: self.settings.noise_sigma,
            exposure: self.exposure,
            noise_seed: self
                .world
                .seed
                .wrapping_mul(100_003)
                .wrapping_add(self.frames),
            ..RenderParams::default()
        };
        let frame = self
            .world
            .sim
            .render(&cam, &self.settings.intrinsics, &opts);
        self.exposure = Some(frame.exposure);
        let mut jpeg = Vec::with_capacity(80_000);
        image::codecs::jpeg::JpegEncoder::new_with_quality(&mut jpeg, self.settings.jpeg_quality)
            .encode_image(&frame.rgb)
            .map_err(|e| SourceError::Other(format!("encoding a frame: {e}")))?;
        if let Some(dir) = &self.settings.keep_frames {
            let n = self.frames;
            std::fs::write(dir.join(format!("frame-{n:04}.jpg")), &jpeg)
                .map_err(|e| SourceError::Other(format!("keeping frame {n}: {e}")))?;
            frame
                .floor
                .save(dir.join(format!("floor-{n:04}.png")))
                .map_err(|e| SourceError::Other(format!("keeping floor mask {n}: {e}")))?;
            let place = serde_json::json!({
                "car": { "x_m": self.car.truth.x_m, "y_m": self.car.truth.y_m, "yaw_rad": self.car.truth.heading_rad },
                "camera_pose": cam.pose,
                "mount": cam.mount,
                "intrinsics": self.settings.intrinsics,
                "car_radius_m": p.radius_m,
            });
            std::fs::write(dir.join(format!("place-{n:04}.json")), place.to_string())
                .map_err(|e| SourceError::Other(format!("keeping the place of frame {n}: {e}")))?;
        }
        Ok(jpeg)
    }

    fn step(&mut self, control: Control) {
        let t0 = self.frames.saturating_sub(1) as f64 * self.settings.dt_s;
        let dt = self.settings.dt_s;
        let radius = self.car.params.radius_m;
        let world = self.world.clone();
        let mut points = Vec::new();
        self.car.step(control, dt, |pose| points.push(*pose));
        let n = points.len().max(1) as f64;
        let mut r = self.shared.lock();
        self.car.turn_camera(r.pan_target, dt);
        for (i, pose) in points.iter().enumerate() {
            let t_s = t0 + dt * (i + 1) as f64 / n;
            r.path.push(PathPoint {
                t_s,
                x_m: pose.x_m,
                y_m: pose.y_m,
                yaw_rad: pose.heading_rad,
            });
            let hit = world.disc_hits(pose.x_m, pose.y_m, radius);
            if hit && !self.in_contact {
                r.collisions.push(Collision {
                    t_s,
                    x_m: pose.x_m,
                    y_m: pose.y_m,
                });
            }
            self.in_contact = hit;
        }
    }
}

fn pose3(p: &groundnav_plan::control::Pose) -> [f64; 3] {
    [p.x_m, p.y_m, p.heading_rad]
}

impl FrameSource for SimSource {
    fn next_frame(&mut self) -> Result<Option<Frame>, SourceError> {
        let (control, decided_by) = if self.frames == 0 {
            (Control::STOP, "start".to_string())
        } else {
            self.wait_answer()
        };
        {
            let mut r = self.shared.lock();
            let end = if r.done {
                Some(EndedBy::Done)
            } else if self.frames >= self.settings.max_frames {
                Some(EndedBy::MaxFrames)
            } else if self.stuck >= self.settings.max_stuck_frames {
                Some(EndedBy::Stuck)
            } else {
                None
            };
            if let Some(e) = end {
                r.ended_by = Some(e);
                return Ok(None);
            }
        }
        if decided_by.starts_with("server_stop") {
            self.stuck += 1;
        } else if decided_by == "command" {
            self.stuck = 0;
        }
        if self.frames > 0 {
            self.step(control);
            self.reckoner
                .advance(control, &self.car.params, self.settings.dt_s);
        }
        let image = self.render()?;
        let now_ms = self.shared.now_ms();
        let t_s = self.frames as f64 * self.settings.dt_s;
        let odo = match self.settings.odometry {
            OdometryMode::Encoders => self.car.odometry,
            OdometryMode::Truth => self.car.truth,
            OdometryMode::Commands => {
                let p = self.reckoner.pose();
                groundnav_plan::control::Pose {
                    x_m: p.x_m,
                    y_m: p.y_m,
                    heading_rad: p.yaw_rad,
                }
            }
            OdometryMode::None => groundnav_plan::control::Pose {
                x_m: self.start.x_m,
                y_m: self.start.y_m,
                heading_rad: self.start.yaw_rad,
            },
        };
        let captured_ms = groundnav_car::source::unix_ms().max(self.last_captured_ms + 1);
        self.last_captured_ms = captured_ms;
        {
            let mut r = self.shared.lock();
            let collisions = r.collisions.len() as u64;
            r.steps.push(StepRecord {
                frame: self.frames,
                t_s,
                real_ms: now_ms,
                truth: pose3(&self.car.truth),
                odometry: pose3(&odo),
                control,
                decided_by,
                collisions,
                camera_pan_rad: self.car.camera_pan_rad,
                captured_ms,
            });
            r.answer = None;
            r.handed_out = Some(Instant::now());
            r.frames = self.frames + 1;
        }
        self.frames += 1;
        self.shared.progress.frames.fetch_add(1, Ordering::SeqCst);
        let pose = Pose {
            x_m: odo.x_m,
            y_m: odo.y_m,
            yaw_rad: odo.heading_rad,
        };
        let camera_pan_rad =
            (self.car.params.camera_max_pan_rad > 0.0).then_some(self.car.camera_pan_rad);
        let truth = Pose {
            x_m: self.car.truth.x_m,
            y_m: self.car.truth.y_m,
            yaw_rad: self.car.truth.heading_rad,
        };
        self.shared.with_tap(|tap| {
            tap.frame(captured_ms, &image, pose, camera_pan_rad, truth, t_s);
        });
        Ok(Some(Frame {
            image,
            pose,
            captured_ms,
            camera_pan_rad,
        }))
    }

    fn pose_source(&self) -> Option<PoseSource> {
        Some(self.settings.odometry.pose_source())
    }
}
