//! `groundnav serve`: the perception and planning server.

use super::session_args::SessionArgs;
use anyhow::Context;
use clap::Args;
use groundnav_server::pool::LoneJobs;
use groundnav_server::{AppState, ModelSource, ModelStore, ServerConfig};
use std::io::IsTerminal;
use std::net::SocketAddr;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;
use std::time::Duration;

/// Flags of `groundnav serve`; each can also be set by the environment variable named.
#[derive(Debug, Args)]
pub struct ServeArgs {
    /// Address and port to listen on.
    #[arg(long, env = "GROUNDNAV_BIND", default_value = "127.0.0.1:8080")]
    pub bind: SocketAddr,
    /// CPU jobs that run at once (default: the number of cores).
    #[arg(long, env = "GROUNDNAV_WORKERS")]
    pub workers: Option<usize>,
    /// CPU jobs that may wait before requests are shed with 503.
    #[arg(long, env = "GROUNDNAV_QUEUE", default_value_t = 2)]
    pub queue: usize,
    /// A CPU job that starts while no other runs spreads its stages over every core: a lone
    /// car is answered sooner, but the throughput at concurrency 2 grows less over that of one
    /// (by default every job keeps to one core; docs/benchmarks.md has both).
    #[arg(long, env = "GROUNDNAV_SPREAD_LONE_JOBS")]
    pub spread_lone_jobs: bool,
    /// Largest request body, bytes.
    #[arg(long, env = "GROUNDNAV_MAX_BODY_BYTES", default_value_t = 8 * 1024 * 1024)]
    pub max_body_bytes: usize,
    /// Request timeout, seconds.
    #[arg(long, env = "GROUNDNAV_TIMEOUT_S", default_value_t = 10.0)]
    pub timeout_s: f64,
    /// Bearer token required on every /v1 route (unset: no token). Never logged.
    #[arg(long, env = "GROUNDNAV_TOKEN", hide_env_values = true)]
    pub token: Option<String>,
    /// Bearer token required by POST /v1/models/reload instead of --token (which is then not
    /// enough there); unset: reload takes the ordinary token. Never logged.
    #[arg(long, env = "GROUNDNAV_ADMIN_TOKEN", hide_env_values = true)]
    pub admin_token: Option<String>,
    /// Stream sessions open at once; one more upgrade is answered 503 too_many_sessions.
    #[arg(long, env = "GROUNDNAV_MAX_SESSIONS", default_value_t = 16)]
    pub max_sessions: usize,
    /// A stream session that sends no frame for this long is closed, seconds.
    #[arg(long, env = "GROUNDNAV_SESSION_IDLE_TIMEOUT_S", default_value_t = 30.0)]
    pub session_idle_timeout_s: f64,
    /// Log line format: text (for people) or json (one object per line, for collectors).
    /// The level comes from RUST_LOG (default: info).
    #[arg(long, env = "GROUNDNAV_LOG_FORMAT", value_enum, default_value_t = LogFormat::Text)]
    pub log_format: LogFormat,
    /// Allowed CORS origin (repeatable; none: CORS off).
    #[arg(
        long = "cors-origin",
        env = "GROUNDNAV_CORS_ORIGINS",
        value_delimiter = ','
    )]
    pub cors_origins: Vec<String>,
    /// Segmentation model file (default: the models embedded in the binary). Re-read on SIGHUP
    /// and on `POST /v1/models/reload`.
    #[arg(long, env = "GROUNDNAV_MODELS")]
    pub models: Option<PathBuf>,
    /// Largest accepted image side, pixels (larger images are refused before decoding).
    #[arg(long, env = "GROUNDNAV_MAX_IMAGE_SIDE", default_value_t = 4096)]
    pub max_image_side: u32,
    /// How stream sessions map, plan and steer.
    #[command(flatten)]
    pub session: SessionArgs,
    /// Fuse the plane cue into stream frames: each frame against the one before it in its
    /// session, by the floor's homography under the pose difference (`truth`, `encoders` or
    /// no `pose_source`) or under the motion estimated from the near floor (`commands`,
    /// `none`). Off by default (the drive guard was not re-run with it on).
    #[arg(long, env = "GROUNDNAV_PLANE_CUE")]
    pub plane_cue: bool,
    /// Stream sessions learn the room's floor and non-floor colours from the frames they have
    /// seen and blend them into the next frames' cuts (default off; docs/guide.md, "Learning
    /// the room").
    #[arg(long, env = "GROUNDNAV_LEARN_ROOM")]
    pub learn_room: bool,
    /// Record every stream session to its own MCAP file in DIR (created when missing), with
    /// the topics of `sim drive --record`; `groundnav replay` reads them.
    #[arg(long, env = "GROUNDNAV_RECORD", value_name = "DIR")]
    pub record: Option<PathBuf>,
    /// Size bound of one recording file, MiB: past it the session goes on in NAME-001.mcap, ...
    #[arg(
        long,
        env = "GROUNDNAV_RECORD_MAX_MIB",
        default_value_t = 1024,
        value_name = "MIB"
    )]
    pub record_max_mib: u64,
    /// Size bound of every .mcap file in the --record directory together, MiB: past it the
    /// oldest finished files are removed first.
    #[arg(
        long,
        env = "GROUNDNAV_RECORD_MAX_TOTAL_MIB",
        default_value_t = 10240,
        value_name = "MIB"
    )]
    pub record_max_total_mib: u64,
    /// Publish every stream session live over the Foxglove WebSocket protocol on this port
    /// (on the host of --bind; 0: any free port). Read-only, and NOT behind --token: the
    /// protocol has no authentication (default: off).
    #[arg(long, env = "GROUNDNAV_FOXGLOVE_PORT", value_name = "PORT")]
    pub foxglove_port: Option<u16>,
}

/// How `serve` writes its log lines.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum LogFormat {
    /// Plain text, one line per event (colours only on a terminal).
    Text,
    /// One JSON object per line, with the spans' fields (request_id, car_id).
    Json,
}

/// The log filter: `RUST_LOG` when set and valid, else `info`.
fn log_filter() -> tracing_subscriber::EnvFilter {
    tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info"))
}

/// Runs the server until Ctrl-C or SIGTERM, then drains.
pub fn run(args: ServeArgs) -> anyhow::Result<ExitCode> {
    let builder = tracing_subscriber::fmt()
        .with_target(false)
        .with_env_filter(log_filter());
    let _ = match args.log_format {
        // Colour codes only on a terminal: a container's or a service manager's log stays plain.
        LogFormat::Text => builder
            .with_ansi(std::io::stdout().is_terminal())
            .try_init(),
        LogFormat::Json => builder
            .json()
            .with_current_span(true)
            .with_span_list(false)
            .try_init(),
    };
    let models = args.models.clone();
    let record = record_config(&args)?;
    let foxglove_port = args.foxglove_port;
    anyhow::ensure!(
        (16..=16384).contains(&args.max_image_side),
        "--max-image-side must be in 16..=16384 pixels"
    );
    let mut config = ServerConfig {
        bind: args.bind,
        queue: args.queue,
        lone_jobs: if args.spread_lone_jobs {
            LoneJobs::Spread
        } else {
            LoneJobs::OneCore
        },
        max_body_bytes: args.max_body_bytes,
        token: args.token.filter(|t| !t.is_empty()),
        admin_token: args.admin_token.filter(|t| !t.is_empty()),
        max_sessions: args.max_sessions,
        cors_origins: args.cors_origins,
        decode_limits: groundnav_core::image_io::DecodeLimits {
            max_width: args.max_image_side,
            max_height: args.max_image_side,
            ..Default::default()
        },
        plane_cue: args.plane_cue,
        ..ServerConfig::default()
    };
    if let Some(w) = args.workers {
        anyhow::ensure!(w >= 1, "--workers must be at least 1");
        config.workers = w;
    }
    anyhow::ensure!(
        args.timeout_s > 0.0 && args.timeout_s.is_finite(),
        "--timeout-s must be a positive number of seconds"
    );
    config.request_timeout = Duration::from_secs_f64(args.timeout_s);
    anyhow::ensure!(args.max_sessions >= 1, "--max-sessions must be at least 1");
    anyhow::ensure!(
        args.session_idle_timeout_s > 0.0
            && args.session_idle_timeout_s.is_finite()
            && args.session_idle_timeout_s <= 86_400.0,
        "--session-idle-timeout-s must be a positive number of seconds (at most 86400)"
    );
    config.session_idle_timeout = Duration::from_secs_f64(args.session_idle_timeout_s);
    config.session = args.session.config()?;
    config.record = record;
    config.room_learning.enabled = args.learn_room;
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
        .context("starting the async runtime")?;
    runtime.block_on(async move {
        let listener = tokio::net::TcpListener::bind(config.bind)
            .await
            .with_context(|| format!("binding {}", config.bind))?;
        let local = listener.local_addr()?;
        tracing::info!(
            addr = %local,
            workers = config.workers,
            queue = config.queue,
            lone_jobs = ?config.lone_jobs,
            token = config.token.is_some(),
            admin_token = config.admin_token.is_some(),
            max_sessions = config.max_sessions,
            session_idle_timeout_s = config.session_idle_timeout.as_secs_f64(),
            "groundnav serving"
        );
        println!("groundnav listening on http://{local}");
        let source = match &models {
            Some(path) => ModelSource::File(path.clone()),
            None => ModelSource::Embedded(groundnav_segment::DEFAULT_MODELS_JSON),
        };
        let store = ModelStore::load(source).context("loading the segmentation models")?;
        tracing::info!(version = %store.current().info().version, source = %store.current().info().source, "models loaded");
        let host = config.bind.ip().to_string();
        let token = config.token.is_some();
        let state = AppState::new(config, store);
        if let Some(port) = foxglove_port {
            let port = state
                .outlets
                .start_live(&host, port)
                .await
                .map_err(anyhow::Error::msg)
                .context("starting the Foxglove server")?;
            if token {
                tracing::warn!("the Foxglove port is not behind --token: anyone who reaches it sees every session");
            }
            tracing::info!(port, "Foxglove live view (read-only)");
            println!("groundnav Foxglove live view on ws://{host}:{port}");
        }
        reload_on_sighup(state.models.clone());
        groundnav_server::serve(listener, state, shutdown_signal())
            .await
            .context("serving")?;
        anyhow::Ok(())
    })?;
    Ok(ExitCode::SUCCESS)
}

/// The recording settings of `--record DIR` and its bounds (none without `--record`).
fn record_config(
    args: &ServeArgs,
) -> anyhow::Result<Option<groundnav_server::outlet::record::RecordConfig>> {
    let Some(dir) = &args.record else {
        return Ok(None);
    };
    anyhow::ensure!(
        args.record_max_mib >= 1,
        "--record-max-mib must be at least 1"
    );
    anyhow::ensure!(
        args.record_max_total_mib >= args.record_max_mib,
        "--record-max-total-mib must be at least --record-max-mib"
    );
    Ok(Some(groundnav_server::outlet::record::RecordConfig {
        dir: dir.clone(),
        max_file_bytes: args.record_max_mib.saturating_mul(1 << 20),
        max_total_bytes: args.record_max_total_mib.saturating_mul(1 << 20),
    }))
}

/// Reloads the models on every SIGHUP; a failed reload keeps the old models and is logged.
fn reload_on_sighup(store: Arc<ModelStore>) {
    #[cfg(unix)]
    tokio::spawn(async move {
        let Ok(mut hup) = tokio::signal::unix::signal(tokio::signal::unix::SignalKind::hangup())
        else {
            tracing::warn!("cannot listen for SIGHUP: model reload only by the admin route");
            return;
        };
        while hup.recv().await.is_some() {
            let store = store.clone();
            match tokio::task::spawn_blocking(move || store.reload()).await {
                Ok(Ok(info)) => tracing::info!(version = %info.version, "models reloaded (SIGHUP)"),
                Ok(Err(e)) => {
                    tracing::error!(error = %e, "model reload failed; the old models stay")
                }
                Err(e) => tracing::error!(error = %e, "model reload task failed"),
            }
        }
    });
    #[cfg(not(unix))]
    drop(store);
}

async fn shutdown_signal() {
    let ctrl_c = async {
        let _ = tokio::signal::ctrl_c().await;
    };
    #[cfg(unix)]
    let term = async {
        match tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()) {
            Ok(mut s) => {
                s.recv().await;
            }
            Err(_) => std::future::pending::<()>().await,
        }
    };
    #[cfg(not(unix))]
    let term = std::future::pending::<()>();
    tokio::select! {
        _ = ctrl_c => {},
        _ = term => {},
    }
}
