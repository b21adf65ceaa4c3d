//! The closed-loop simulated drive (`groundnav sim drive`): a simulated car in a simulated
//! room, streaming what its camera sees to a real groundnav server through the car client's
//! own session code, and driving by the server's commands.
//!
//! - [`world`]: the room, its true map at 2 cm, collision and reachability questions;
//! - [`mission`]: the start and the regions `s`, `g1`, `g2`, `g3`, placed from the seed;
//! - [`car`]: the kinematic bicycle with noise, and odometry with drift;
//! - [`odometry`]: what pose the car sends (`--odometry`), and its dead reckoning of commands;
//! - [`link`]: the simulator as the client's `FrameSource` and `Actuator`, in simulated time;
//! - [`rig`]: one simulated car's source, actuator and hello, before its session;
//! - [`server`]: a real server in this process (started, killed, restarted by tests);
//! - [`summary`] and [`picture`]: what the drive writes; [`pose_error`]: the server's pose
//!   error per metre driven;
//! - [`record`]: the drive as an MCAP recording (`--record`), with a shadow pipeline for
//!   the masks, maps and plans the server does not send;
//! - [`rooms`]: many drives at once and their tally (`groundnav eval-drive`).
//!
//! Every frame stands for [`DriveConfig::dt_s`] seconds of driving; the car moves by the
//! command that answered the previous frame. Results depend on the seed, not on how fast the
//! machine renders or segments (only a missing answer, as when the server is gone, leaves the
//! car standing for a step).

pub mod car;
pub mod link;
pub mod mission;
pub mod odometry;
pub mod picture;
pub mod pose_error;
pub mod record;
pub mod rig;
pub mod rooms;
pub mod server;
pub mod summary;
pub mod world;

use car::CarParams;
use groundnav_core::camera::{CameraMount, Intrinsics};
use groundnav_core::grid::OccupancyGrid;
use groundnav_nav::{SessionConfig, camera_spec};
use groundnav_protocol::{Hello, MapSnapshot, MissionSpec, PROTOCOL_VERSION, Rect, VehicleSpec};
use link::{Progress, Record};
use mission::MissionLayout;
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::Path;
use std::sync::Arc;
use std::time::Duration;
use summary::Summary;
use world::World;

/// How a drive runs. [`DriveConfig::new`] gives the defaults.
#[derive(Debug, Clone)]
pub struct DriveConfig {
    /// Room seed.
    pub room: u64,
    /// Mission formula over `s`, `g1`, `g2`, `g3` and `obs`.
    pub formula: String,
    /// Server stream URL; `None` starts a server in this process on 127.0.0.1:0.
    pub server: Option<String>,
    /// The segmentation model file of the server started in this process (`None`: the
    /// embedded default models). Not used with `server`.
    pub models: Option<std::path::PathBuf>,
    /// Bearer token for the server.
    pub token: Option<String>,
    /// How the sessions of the server started in this process map, plan and steer. Not
    /// used with `server`.
    pub session: SessionConfig,
    /// The car.
    pub car: CarParams,
    /// Simulated seconds per frame.
    pub dt_s: f64,
    /// Most frames of the drive.
    pub max_frames: u64,
    /// End after this many server stops in a row (not `done`).
    pub max_stuck_frames: u64,
    /// The client's command watchdog.
    pub deadline: Duration,
    /// Longest real wait for the answer to a frame before the step runs without it.
    pub answer_grace: Duration,
    /// Largest reconnection delay.
    pub backoff_max: Duration,
    /// Give up after this many failed connection attempts in a row.
    pub max_attempts: u32,
    /// Seed of the car's noise.
    pub noise_seed: u64,
    /// Live counters, for a caller that watches the drive.
    pub progress: Option<Arc<Progress>>,
    /// Keep every frame sent and its true floor mask in this folder (created if missing).
    pub keep_frames: Option<std::path::PathBuf>,
    /// Record the drive to MCAP ([`record`]).
    pub record: Option<record::RecordSettings>,
    /// What pose the car sends with its frames (default: its simulated encoders').
    pub odometry: odometry::OdometryMode,
    /// The server started in this process learns the room's colours in its sessions
    /// (`--learn-room`; default off). Not used with `server`.
    pub learn_room: bool,
    /// The server started in this process fuses the plane cue into its sessions' frames
    /// (`--plane-cue`; default off). Not used with `server`.
    pub plane_cue: bool,
}

impl DriveConfig {
    /// Defaults for room `room`: the report's mission, 4 frames per simulated second (the
    /// server simulates each command over 0.25 s when choosing it).
    pub fn new(room: u64) -> Self {
        DriveConfig {
            room,
            formula: mission::REPORT_FORMULA.to_string(),
            server: None,
            models: None,
            token: None,
            session: SessionConfig::default(),
            car: CarParams::default(),
            dt_s: 0.25,
            max_frames: 600,
            max_stuck_frames: 60,
            deadline: Duration::from_millis(groundnav_car::watchdog::DEFAULT_DEADLINE_MS),
            answer_grace: Duration::from_secs(10),
            backoff_max: Duration::from_secs(1),
            max_attempts: 40,
            noise_seed: room,
            progress: None,
            keep_frames: None,
            record: None,
            odometry: odometry::OdometryMode::default(),
            learn_room: false,
            plane_cue: false,
        }
    }
}

/// Why a drive could not run.
#[derive(Debug, thiserror::Error)]
pub enum DriveError {
    /// No mission could be placed, or the formula is unusable.
    #[error(transparent)]
    Mission(#[from] mission::MissionError),
    /// The local server did not start.
    #[error(transparent)]
    Server(#[from] server::ServerError),
    /// A setting is out of range.
    #[error("bad setting: {0}")]
    Config(String),
    /// The recording could not be made.
    #[error("recording the drive: {0}")]
    Record(String),
    /// Writing the outputs failed.
    #[error("writing {path}: {message}")]
    Write {
        /// The file.
        path: String,
        /// What went wrong.
        message: String,
    },
}

/// What `trajectory.json` holds.
#[derive(Debug, Serialize)]
pub struct TrajectoryFile<'a> {
    /// Room seed.
    pub room: u64,
    /// Simulated seconds per frame.
    pub dt_s: f64,
    /// The car.
    pub car: CarParams,
    /// Start pose `[x, y, yaw]`.
    pub start: [f64; 3],
    /// The mission's regions, metres.
    pub regions: &'a BTreeMap<String, Rect>,
    /// Where `map_true.png` lies: cell side and the room coordinates of its top-left corner.
    pub true_map: TrueMapFrame,
    /// One record per frame.
    pub steps: &'a [link::StepRecord],
    /// True poses at every sub-step.
    pub path: &'a [link::PathPoint],
    /// Collision events.
    pub collisions: &'a [link::Collision],
    /// Everything the actuator was told.
    pub events: &'a [link::ActuatorEvent],
    /// Every server command the session accepted.
    pub commands: &'a [link::ObservedCommand],
}

/// The placement of `map_true.png` in room coordinates.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct TrueMapFrame {
    /// Cell side, metres.
    pub resolution_m: f64,
    /// x of the left edge of column 0, metres.
    pub min_x_m: f64,
    /// y of the top edge of row 0, metres.
    pub max_y_m: f64,
}

/// A finished drive.
pub struct DriveOutcome {
    /// The room.
    pub world: Arc<World>,
    /// Start and regions.
    pub layout: MissionLayout,
    /// Regions sent to the server (those the formula names).
    pub regions: BTreeMap<String, Rect>,
    /// Everything recorded.
    pub record: Record,
    /// The server's last map, if it sent one.
    pub built: Option<OccupancyGrid>,
    /// The summary.
    pub summary: Summary,
    /// The settings it ran with.
    pub config: DriveConfig,
    /// What the recording wrote, when the drive was recorded.
    pub recording: Option<record::RecordOutcome>,
}

/// The server's snapshot as an occupancy grid (`None` if malformed).
pub fn snapshot_grid(m: &MapSnapshot) -> Option<OccupancyGrid> {
    let text = serde_json::to_string(m).ok()?;
    OccupancyGrid::from_json(&text).ok()
}

/// The hello of a drive.
pub fn hello(cfg: &DriveConfig, world: &World, regions: &BTreeMap<String, Rect>) -> Hello {
    let k = Intrinsics::raspberry_pi_640x480();
    let e = world.sim.room.extent;
    Hello {
        protocol: PROTOCOL_VERSION,
        car_id: format!("sim-room-{}", cfg.room),
        camera: camera_spec(
            &k,
            &CameraMount {
                height_m: cfg.car.camera_height_m,
                pitch_rad: cfg.car.camera_pitch_rad,
            },
            (cfg.car.camera_max_pan_rad > 0.0).then_some(cfg.car.camera_max_pan_rad),
        ),
        mission: MissionSpec {
            formula: cfg.formula.clone(),
            regions: regions.clone(),
            area: Rect {
                min_x_m: -0.1,
                min_y_m: -0.1,
                max_x_m: e[0] as f64 + 0.1,
                max_y_m: e[1] as f64 + 0.1,
            },
            cell_m: None,
        },
        vehicle: Some(VehicleSpec {
            wheelbase_m: cfg.car.wheelbase_m,
            max_steer_rad: cfg.car.max_steer_rad,
            speed_m_s: cfg.car.speed_m_s,
            radius_m: cfg.car.radius_m,
        }),
    }
}

/// Runs one drive to its end (mission done, frame budget, stuck, or the client gave up).
pub fn run(cfg: &DriveConfig) -> Result<DriveOutcome, DriveError> {
    let rig = rig::SimRig::new(cfg)?;
    let (world, layout, goal_names, regions) = (rig.world, rig.layout, rig.goal_names, rig.regions);
    let (hello, shared, source, actuator) = (rig.hello, rig.shared, rig.source, rig.actuator);
    if cfg.server.is_some() && cfg.models.is_some() {
        return Err(DriveError::Config(
            "models are for the server started in this process, not for a given server".into(),
        ));
    }
    let models = cfg
        .models
        .as_ref()
        .map_or_else(server::LocalServer::default_models, |f| {
            groundnav_server::ModelSource::File(f.clone())
        });
    let local = match &cfg.server {
        Some(_) => None,
        None => {
            let models = models.clone();
            let config = groundnav_server::ServerConfig {
                session: cfg.session.clone(),
                room_learning: groundnav_server::RoomLearning {
                    enabled: cfg.learn_room,
                    ..groundnav_server::RoomLearning::default()
                },
                plane_cue: cfg.plane_cue,
                ..groundnav_server::ServerConfig::default()
            };
            Some(server::LocalServer::start_with(
                ([127, 0, 0, 1], 0).into(),
                models,
                config,
            )?)
        }
    };
    let url = match (&cfg.server, &local) {
        (Some(u), _) => u.clone(),
        (None, Some(l)) => l.stream_url(),
        (None, None) => return Err(DriveError::Config("no server".into())),
    };
    let session = rig::session_config(cfg, url);
    if let Some(settings) = &cfg.record {
        if let Some(dir) = settings.path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|e| write_err(dir, e))?;
        }
        let loaded = groundnav_replay::load_models(models.clone())
            .map_err(|e| DriveError::Record(e.to_string()))?;
        let start_ns = groundnav_record::unix_ns_now();
        let source = Some(cfg.odometry.pose_source());
        let tap = record::Tap::start(settings, &hello, &cfg.session, loaded, start_ns, source)
            .map_err(DriveError::Record)?;
        shared.set_tap(tap);
    }
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .map_err(|e| DriveError::Config(format!("client runtime: {e}")))?;
    let result = runtime.block_on(groundnav_car::run(
        session,
        hello,
        Box::new(source),
        Box::new(actuator),
        std::future::pending::<()>(),
    ));
    drop(runtime);
    drop(local);
    let recording = shared
        .take_tap()
        .map(record::Tap::finish)
        .transpose()
        .map_err(DriveError::Record)?;
    let record = std::mem::take(&mut *shared.lock());
    let (frames_sent, error) = match &result {
        Ok(report) => (report.frames_sent, None),
        Err(e) => (record.steps.len() as u64, Some(e.to_string())),
    };
    let built = record.map.as_ref().and_then(snapshot_grid);
    let summary = summary::summarise(
        &record,
        &world,
        &cfg.formula,
        &goal_names,
        &regions,
        built.as_ref(),
        frames_sent,
        error.as_deref(),
        cfg.odometry,
    );
    Ok(DriveOutcome {
        world,
        layout,
        regions,
        record,
        built,
        summary,
        config: cfg.clone(),
        recording,
    })
}

fn write_err(path: &Path, e: impl std::fmt::Display) -> DriveError {
    DriveError::Write {
        path: path.display().to_string(),
        message: e.to_string(),
    }
}

/// Writes `trajectory.json`, `summary.json`, `map_true.png`, `drive.png` and, when the server
/// sent a map, `map_built.png`, `map_built.json` (the occupancy grid's JSON form) and the
/// same map for ROS's map_server, `map.yaml` + `map.pgm`, into `dir`.
pub fn write_outputs(o: &DriveOutcome, dir: &Path) -> Result<(), DriveError> {
    std::fs::create_dir_all(dir).map_err(|e| write_err(dir, e))?;
    let e = o.world.sim.room.extent;
    let margin = groundnav_sim::truth::MAP_MARGIN_M as f64;
    let traj = TrajectoryFile {
        room: o.config.room,
        dt_s: o.config.dt_s,
        car: o.config.car,
        start: o.layout.start,
        regions: &o.regions,
        true_map: TrueMapFrame {
            resolution_m: o.world.cell_m(),
            min_x_m: -margin,
            max_y_m: e[1] as f64 + margin,
        },
        steps: &o.record.steps,
        path: &o.record.path,
        collisions: &o.record.collisions,
        events: &o.record.events,
        commands: &o.record.commands,
    };
    let write_json = |name: &str, v: &dyn erased::Json| -> Result<(), DriveError> {
        let path = dir.join(name);
        let text = v.to_json().map_err(|e| write_err(&path, e))?;
        std::fs::write(&path, text).map_err(|e| write_err(&path, e))
    };
    write_json("trajectory.json", &traj)?;
    write_json("summary.json", &o.summary)?;
    let path = dir.join("map_true.png");
    o.world.truth.save(&path).map_err(|e| write_err(&path, e))?;
    if let Some(b) = &o.built {
        let path = dir.join("map_built.png");
        b.to_image().save(&path).map_err(|e| write_err(&path, e))?;
        let path = dir.join("map_built.json");
        b.save_json(&path).map_err(|e| write_err(&path, e))?;
        let path = dir.join("map.yaml");
        groundnav_core::ros_map::write_map_server(b, &path).map_err(|e| write_err(&path, e))?;
    }
    let path = dir.join("drive.png");
    picture::drive_picture(&o.world, &o.record, &o.regions, o.built.as_ref())
        .save(&path)
        .map_err(|e| write_err(&path, e))?;
    Ok(())
}

/// Pretty JSON of anything serialisable, behind a small object-safe trait.
mod erased {
    /// Serialises itself as pretty JSON.
    pub trait Json {
        /// The JSON text.
        fn to_json(&self) -> Result<String, serde_json::Error>;
    }
    impl<T: serde::Serialize> Json for T {
        fn to_json(&self) -> Result<String, serde_json::Error> {
            serde_json::to_string_pretty(self)
        }
    }
}
