//! Server configuration: every limit has a default and can be set by flag or environment
//! (the CLI maps `GROUNDNAV_*` variables onto these fields).

use crate::pool::LoneJobs;
use groundnav_core::image_io::DecodeLimits;
use groundnav_nav::SessionConfig;
use std::net::SocketAddr;
use std::time::Duration;

/// How the server runs.
#[derive(Debug, Clone)]
pub struct ServerConfig {
    /// Address to listen on.
    pub bind: SocketAddr,
    /// CPU jobs (segmentation, depth, planning) that run at once.
    pub workers: usize,
    /// CPU jobs that may wait for a worker before requests are shed with 503.
    pub queue: usize,
    /// Where a job that starts while no other runs does its parallel stages (by default on one
    /// core, as every other job).
    pub lone_jobs: LoneJobs,
    /// Largest request body, bytes.
    pub max_body_bytes: usize,
    /// Time after which a request is answered with 503 `timeout`.
    pub request_timeout: Duration,
    /// Bearer token required on every `/v1` route when set (default: none).
    pub token: Option<String>,
    /// Bearer token required by `POST /v1/models/reload` when set, instead of [`token`](Self::token)
    /// (which is then not enough for that route); default: none, and the reload route takes
    /// the ordinary token as before.
    pub admin_token: Option<String>,
    /// Stream sessions open at once (default 16); one more upgrade is answered 503
    /// `too_many_sessions` with `Retry-After`, before the upgrade.
    pub max_sessions: usize,
    /// A stream session that sends no frame for this long is closed with a close frame
    /// (1000, reason given) (default 30 s).
    pub session_idle_timeout: Duration,
    /// Origins allowed by CORS; empty = CORS off.
    pub cors_origins: Vec<String>,
    /// Largest accepted image, pixels per side, and the decoder's allocation cap.
    pub decode_limits: DecodeLimits,
    /// How stream sessions map, plan and steer.
    pub session: SessionConfig,
    /// Where stream sessions are recorded to MCAP (`serve --record DIR`; default: none).
    pub record: Option<crate::outlet::record::RecordConfig>,
    /// Fuse the plane cue of each stream frame against the one before it
    /// (`serve --plane-cue`; default off: the CI drive guard was not re-run with it on).
    pub plane_cue: bool,
    /// Whether stream sessions learn the room's floor colours from the frames they have seen
    /// (`serve --learn-room`; default off, [`groundnav_pipeline::room`]).
    pub room_learning: groundnav_pipeline::RoomLearning,
}

impl Default for ServerConfig {
    fn default() -> Self {
        Self {
            bind: SocketAddr::from(([127, 0, 0, 1], 8080)),
            workers: std::thread::available_parallelism()
                .map(|n| n.get())
                .unwrap_or(2),
            queue: 2,
            lone_jobs: LoneJobs::default(),
            max_body_bytes: 8 * 1024 * 1024,
            request_timeout: Duration::from_secs(10),
            token: None,
            admin_token: None,
            max_sessions: 16,
            session_idle_timeout: Duration::from_secs(30),
            cors_origins: Vec::new(),
            decode_limits: DecodeLimits::default(),
            session: SessionConfig::default(),
            record: None,
            plane_cue: false,
            room_learning: groundnav_pipeline::RoomLearning::default(),
        }
    }
}
