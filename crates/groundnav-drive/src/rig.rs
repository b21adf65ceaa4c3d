//! One simulated car ready to stream to a server: its room, its mission, its hello, and the
//! frame source and actuator that drive it, sharing one record. [`crate::run`] builds one per
//! drive; `groundnav loadtest --cars` builds many against one server.

use super::car::SimCar;
use super::link::{Shared, SimActuator, SimSource, SourceSettings};
use super::mission::{self, MissionLayout};
use super::world::World;
use super::{DriveConfig, DriveError, hello};
use groundnav_car::SessionConfig as CarSessionConfig;
use groundnav_core::camera::Intrinsics;
use groundnav_protocol::{Hello, Rect};
use std::collections::BTreeMap;
use std::sync::Arc;
use std::time::Duration;

/// A simulated car before its session: everything a drive needs but the server.
pub struct SimRig {
    /// The room.
    pub world: Arc<World>,
    /// Start and regions.
    pub layout: MissionLayout,
    /// The regions the formula names.
    pub goal_names: Vec<String>,
    /// Regions sent to the server (those the formula names).
    pub regions: BTreeMap<String, Rect>,
    /// The session's hello.
    pub hello: Hello,
    /// The record the source and the actuator write.
    pub shared: Arc<Shared>,
    /// The simulator as the client's frame source.
    pub source: SimSource,
    /// The simulator as the client's actuator.
    pub actuator: SimActuator,
}

impl SimRig {
    /// Checks `cfg`, places the mission of its room and builds the car (the folder of
    /// `keep_frames` is created).
    pub fn new(cfg: &DriveConfig) -> Result<Self, DriveError> {
        if !(cfg.dt_s > 0.0 && cfg.dt_s <= 1.0) {
            return Err(DriveError::Config("dt must be in (0, 1] s".into()));
        }
        if cfg.max_frames == 0 {
            return Err(DriveError::Config("max frames must be at least 1".into()));
        }
        let goal_names = mission::formula_regions(&cfg.formula)?;
        let world = Arc::new(World::new(cfg.room));
        let layout = mission::place(&world, 0.35, cfg.car.radius_m + 0.06, 0.3)?;
        let regions: BTreeMap<String, Rect> = layout
            .regions
            .iter()
            .filter(|(n, _)| goal_names.contains(n))
            .map(|(n, r)| (n.clone(), *r))
            .collect();
        let shared = Shared::new(cfg.progress.clone().unwrap_or_default());
        let car = SimCar::new(cfg.car, layout.start, cfg.noise_seed);
        let settings = SourceSettings {
            dt_s: cfg.dt_s,
            max_frames: cfg.max_frames,
            max_stuck_frames: cfg.max_stuck_frames,
            answer_grace: cfg.answer_grace,
            intrinsics: Intrinsics::raspberry_pi_640x480(),
            jpeg_quality: 90,
            noise_sigma: 1.5,
            keep_frames: cfg.keep_frames.clone(),
            odometry: cfg.odometry,
        };
        if let Some(dir) = &cfg.keep_frames {
            std::fs::create_dir_all(dir).map_err(|e| DriveError::Write {
                path: dir.display().to_string(),
                message: e.to_string(),
            })?;
        }
        let source = SimSource::new(world.clone(), car, settings, shared.clone());
        let actuator = SimActuator::new(shared.clone());
        let hello = hello(cfg, &world, &regions);
        Ok(SimRig {
            world,
            layout,
            goal_names,
            regions,
            hello,
            shared,
            source,
            actuator,
        })
    }
}

/// The car client's session settings of a drive to the stream `url`: the token, watchdog,
/// link timeout, backoff and attempts of `cfg`, the room as the jitter seed, and a 5 ms
/// frame interval (the source itself waits for each frame's answer, so a drive runs as fast
/// as the server answers).
pub fn session_config(cfg: &DriveConfig, url: String) -> CarSessionConfig {
    let mut session = CarSessionConfig::new(url);
    session.token = cfg.token.clone();
    session.deadline = cfg.deadline;
    session.frame_interval = Duration::from_millis(5);
    session.link_timeout = cfg.deadline.max(Duration::from_secs(5));
    session.backoff_max = cfg.backoff_max;
    session.max_attempts = Some(cfg.max_attempts);
    session.jitter_seed = Some(cfg.room);
    session
}
