//! Server configuration: every limit has a default and can be set by flag or environment
//! (the CLI maps `GROUNDNAV_*` variables onto these fields).

use crate::pool::LoneJobs;
use groundnav_core::image_io::DecodeLimits;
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
    /// Bearer token required on every `/v1` route when set.
    pub token: Option<String>,
    /// Origins allowed by CORS; empty = CORS off.
    pub cors_origins: Vec<String>,
    /// Largest accepted image, pixels per side, and the decoder's allocation cap.
    pub decode_limits: DecodeLimits,
    /// Stream sessions with no plan forget the obstacles mapped farther than this from the
    /// car and plan again, metres (`None`: never; the stream session's `clear_beyond_m`).
    pub map_clear_beyond_m: Option<f64>,
    /// With `map_clear_beyond_m`: obstacles seen at least once from within this range of the
    /// camera are kept when far obstacles are forgotten, metres (`None`: none is kept; the
    /// stream session's `clear_keep_seen_within_m`).
    pub map_clear_keep_seen_within_m: Option<f64>,
    /// Stream sessions map a floor boundary whose motion parallax gives a height factor of
    /// at least this at its true distance (`None`: never; the stream session's
    /// `overhang_min_factor`, 1.6 by default).
    pub overhang_min_factor: Option<f64>,
    /// Stream sessions keep the obstacles a car came too close to occupied for good (the
    /// stream session's `remember_contacts`; on by default).
    pub remember_contacts: bool,
    /// Stream sessions with no plan for the whole mission plan for the part the map allows
    /// (the stream session's `partial_plans`; off by default).
    pub partial_plans: bool,
    /// Stream sessions with still no plan drive towards the goals not reached, to look at
    /// what closes them off from nearer (the stream session's `approach_closed_goals`; on by
    /// default).
    pub approach_closed_goals: bool,
    /// Stream sessions back off towards their plan's aim: a three-point turn instead of an arc
    /// retraced (the stream session's `back_off_toward_aim`; off by default).
    pub back_off_toward_aim: bool,
    /// Stream sessions turn a back-off towards the plan's aim when it starts where a recent
    /// one started (the stream session's `turn_on_repeated_back_off`; on by default).
    pub turn_on_repeated_back_off: bool,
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
            cors_origins: Vec::new(),
            decode_limits: DecodeLimits::default(),
            map_clear_beyond_m: None,
            map_clear_keep_seen_within_m: None,
            overhang_min_factor: Some(crate::stream::session::DEFAULT_OVERHANG_MIN_FACTOR),
            remember_contacts: true,
            partial_plans: false,
            approach_closed_goals: true,
            back_off_toward_aim: false,
            turn_on_repeated_back_off: true,
        }
    }
}
