//! `groundnav loadtest`: bounded load generators for the server's benchmarks, in three modes.
//!
//! - [`closed`] (`--concurrency N,..`): N workers, each one keep-alive connection sending its
//!   next request as soon as the previous answer arrived (at most N in flight).
//! - [`open`] (`--rate R,..`): requests sent on a fixed schedule of R per second whatever the
//!   answers, latency measured from each request's intended send time (no coordinated
//!   omission), at most `--max-in-flight` at once (the sends that found the cap full are
//!   counted, not queued).
//! - [`stream`] (`--cars N,..`): N simulated cars over `/v1/stream`, each the car client's own
//!   session with the drive harness's simulated car, sending rendered frames at `--fps`.
//!
//! Every level runs an uncounted warm-up, then a measured window bounded in time
//! (`--duration-s`) and in count (`--max-requests`, or `--max-frames` per car). Traffic goes
//! only to loopback addresses. [`report`] holds the percentiles and tallies all modes share.

mod closed;
mod open;
mod report;
mod stream;

use super::http::{Connection, HttpError, Prepared, Target};
use anyhow::Context;
use clap::Args;
use std::net::SocketAddr;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

/// Flags of `groundnav loadtest`.
#[derive(Debug, Args)]
#[command(
    group(clap::ArgGroup::new("mode").required(true).args(["concurrency", "rate", "cars"])),
    after_long_help = "Load on one URL of a groundnav server on this machine, in one of three modes.\n\n\
Closed loop (--concurrency N,..): N workers, each one keep-alive HTTP/1.1 connection sending \
requests back to back (at most N in flight; after a 503 it pauses --shed-pause-ms).\n\n\
Open loop (--rate R,..): R requests per second on a fixed schedule, whatever the answers; the \
latency of each is measured from its intended send time, so a server slower than the rate shows \
its queueing delay (no coordinated omission). At most --max-in-flight at once: a send that finds \
the cap full is skipped and counted as not sent.\n\n\
Stream (--cars N,..): N simulated cars on --url ws://HOST:PORT/v1/stream, each the car client's \
session (hello, frames, commands, one frame in flight) with a simulated car in a simulated room \
sending rendered 640x480 JPEG frames at --fps. A car whose mission is done starts a new session in \
another room; a car whose upgrade is refused (503) stops. Reports frame->command latency, \
commands by reason, unanswered frames, sessions refused.\n\n\
Each level: a warm-up that is not counted, then a window of --duration-s (or --max-requests / \
--max-frames, whichever ends first). HTTP modes report requests, throughput of 2xx answers, status \
counts, the share shed (503) and latency p50/p90/p99/max (ms). Only loopback targets (127.0.0.0/8, \
::1) are accepted.\n\n\
Examples:\n  groundnav loadtest --url http://127.0.0.1:8080/v1/segment --body frame.jpg \
--content-type image/jpeg --concurrency 1,2,8 --duration-s 10\n  groundnav loadtest --url \
http://127.0.0.1:8080/v1/segment --body frame.jpg --content-type image/jpeg --rate 5,10,20\n  \
groundnav loadtest --url ws://127.0.0.1:8080/v1/stream --cars 8 --fps 10 --duration-s 300"
)]
pub struct LoadtestArgs {
    /// URL to load: plain http:// (closed and open loop) or ws://.../v1/stream (--cars),
    /// loopback only.
    #[arg(long)]
    pub url: String,
    /// File sent as the body of every request (POST); without it, requests are GETs.
    #[arg(long, conflicts_with = "cars")]
    pub body: Option<PathBuf>,
    /// Content-Type of the body.
    #[arg(long, default_value = "application/octet-stream")]
    pub content_type: String,
    /// Bearer token for /v1 routes and the stream. Never printed.
    #[arg(long, env = "GROUNDNAV_TOKEN", hide_env_values = true)]
    pub token: Option<String>,
    /// Closed loop: concurrency levels to run in turn (repeatable or comma-separated, e.g.
    /// 1,2,8).
    #[arg(long, value_delimiter = ',', num_args = 1..)]
    pub concurrency: Vec<usize>,
    /// Open loop: arrival rates to run in turn, requests per second (e.g. 5,10,20).
    #[arg(long, value_delimiter = ',', num_args = 1..)]
    pub rate: Vec<f64>,
    /// Stream: numbers of simulated cars to run in turn (e.g. 1,4,8).
    #[arg(long, value_delimiter = ',', num_args = 1..)]
    pub cars: Vec<usize>,
    /// Measured time per level, seconds.
    #[arg(long, default_value_t = 10.0)]
    pub duration_s: f64,
    /// Uncounted warm-up per level before the measured window, seconds.
    #[arg(long, default_value_t = 1.0)]
    pub warmup_s: f64,
    /// HTTP modes: most requests measured per level (the window ends at this count or at
    /// --duration-s); default 100000. In the open loop the schedule holds min(this, rate x
    /// duration) sends.
    #[arg(long, conflicts_with = "cars")]
    pub max_requests: Option<u64>,
    /// Time allowed for one request (connect, send, whole answer), milliseconds.
    #[arg(long, default_value_t = 30_000)]
    pub timeout_ms: u64,
    /// Closed loop: pause of a worker after a 503 before its next request, milliseconds.
    /// Without it a shed answer (which comes back at once) turns the closed loop into a busy
    /// loop of 503s that takes CPU from the server it measures; 0 turns the pause off.
    #[arg(long, default_value_t = 10)]
    pub shed_pause_ms: u64,
    /// Open loop: most requests in flight at once (one connection each; default 256); a
    /// scheduled send that finds this many in flight is not sent, and counted.
    #[arg(long)]
    pub max_in_flight: Option<usize>,
    /// Stream: frames per second each car sends at most (default 10; one frame in flight: a
    /// server slower than 1/fps makes the car send fewer).
    #[arg(long)]
    pub fps: Option<f64>,
    /// Stream: most frames each car sends in the measured window (default: no limit but
    /// --duration-s).
    #[arg(long)]
    pub max_frames: Option<u64>,
    /// Stream: room seed of the first car's first session (default 1); car i drives room
    /// FIRST + i, and its next sessions rooms FIRST + i + k x cars.
    #[arg(long)]
    pub first_room: Option<u64>,
    /// Stream: the mission formula every car sends, over s, g1, g2, g3 and obs (default the
    /// report's, `[]<>s && <>g1 && <>g2 && <>g3 && []!obs`).
    #[arg(long)]
    pub mission: Option<String>,
    /// Stream: the car client's command watchdog, milliseconds (default 300); also how long a
    /// frame waits for its answer before the car sends the next.
    #[arg(long)]
    pub deadline_ms: Option<u64>,
    /// Print the report as JSON (an array, one object per level).
    #[arg(long)]
    pub json: bool,
}

/// Longest measured window or warm-up accepted, seconds.
const MAX_SECONDS: f64 = 3600.0;
/// Most requests measured per level by default (`--max-requests`).
const DEFAULT_MAX_REQUESTS: u64 = 100_000;

impl LoadtestArgs {
    /// `--max-requests` or its default.
    fn max_requests(&self) -> u64 {
        self.max_requests.unwrap_or(DEFAULT_MAX_REQUESTS)
    }
}

/// The HTTP request to repeat and where to send it.
#[derive(Debug)]
struct Plan {
    addrs: Vec<SocketAddr>,
    request: Prepared,
    timeout: Duration,
}

impl Plan {
    /// Sends the request on `conn` (opening a connection first if it has none or the server
    /// closed it) within the plan's timeout, and reads the answer: its status, or the kind of
    /// failure. A failed exchange leaves `conn` empty.
    async fn exchange(&self, conn: &mut Option<Connection>) -> Result<u16, &'static str> {
        let attempt = async {
            if conn.as_ref().is_none_or(|c| !c.is_open()) {
                *conn = Some(Connection::connect(&self.addrs).await?);
            }
            let Some(c) = conn.as_mut() else {
                unreachable!("a connection was just opened");
            };
            Ok::<u16, HttpError>(c.send(&self.request).await?.status)
        };
        let outcome = match tokio::time::timeout(self.timeout, attempt).await {
            Ok(Ok(status)) => Ok(status),
            Ok(Err(e)) => Err(e.kind()),
            Err(_) => Err("timeout"),
        };
        if outcome.is_err() {
            *conn = None;
        }
        outcome
    }
}

/// Runs every level of the chosen mode in turn and prints the report.
pub fn run(args: LoadtestArgs) -> anyhow::Result<ExitCode> {
    anyhow::ensure!(
        args.duration_s.is_finite() && args.duration_s > 0.0 && args.duration_s <= MAX_SECONDS,
        "--duration-s must be a number of seconds above 0 and at most {MAX_SECONDS}"
    );
    anyhow::ensure!(
        args.warmup_s.is_finite() && args.warmup_s >= 0.0 && args.warmup_s <= MAX_SECONDS,
        "--warmup-s must be a number of seconds from 0 to {MAX_SECONDS}"
    );
    anyhow::ensure!(
        args.max_requests != Some(0),
        "--max-requests must be at least 1"
    );
    anyhow::ensure!(args.timeout_ms >= 1, "--timeout-ms must be at least 1");
    check_mode_flags(&args)?;
    if !args.cars.is_empty() {
        return stream::run(&args);
    }
    if args.rate.is_empty() {
        closed::check(&args)?;
    } else {
        open::check(&args)?;
    }
    let target = Target::parse(&args.url)?;
    let request = prepare(&args, &target)?;
    // One thread: the client should take as little CPU from the server as it can.
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .context("starting the async runtime")?;
    let text = runtime.block_on(async {
        let addrs = loopback_addrs(&target, &args.url).await?;
        let plan = Plan {
            addrs,
            request,
            timeout: Duration::from_millis(args.timeout_ms),
        };
        if args.rate.is_empty() {
            closed::run(plan, &args).await
        } else {
            open::run(plan, &args).await
        }
    })?;
    print!("{text}");
    Ok(ExitCode::SUCCESS)
}

/// Refuses a flag of one mode given in another.
fn check_mode_flags(args: &LoadtestArgs) -> anyhow::Result<()> {
    let stream_only = [
        ("--fps", args.fps.is_some()),
        ("--max-frames", args.max_frames.is_some()),
        ("--first-room", args.first_room.is_some()),
        ("--mission", args.mission.is_some()),
        ("--deadline-ms", args.deadline_ms.is_some()),
    ];
    if args.cars.is_empty()
        && let Some((flag, _)) = stream_only.iter().find(|(_, given)| *given)
    {
        anyhow::bail!("{flag} is a flag of the stream mode (--cars)");
    }
    anyhow::ensure!(
        args.max_in_flight.is_none() || !args.rate.is_empty(),
        "--max-in-flight is a flag of the open loop (--rate)"
    );
    Ok(())
}

/// The request of the HTTP modes: a POST of `--body` (with its content type) or a GET, with
/// the bearer token when one is given.
fn prepare(args: &LoadtestArgs, target: &Target) -> anyhow::Result<Prepared> {
    let body = match &args.body {
        Some(path) => {
            std::fs::read(path).with_context(|| format!("reading the body {}", path.display()))?
        }
        None => Vec::new(),
    };
    let method = if args.body.is_some() {
        hyper::Method::POST
    } else {
        hyper::Method::GET
    };
    let mut headers = vec![("Accept".to_string(), "*/*".to_string())];
    if args.body.is_some() {
        headers.push(("Content-Type".into(), args.content_type.clone()));
    }
    if let Some(t) = args.token.as_deref().filter(|t| !t.is_empty()) {
        headers.push(("Authorization".into(), format!("Bearer {t}")));
    }
    Ok(Prepared {
        method,
        target: target.clone(),
        headers,
        body: body.into(),
    })
}

/// The addresses of `target`, refused unless every one is a loopback address, and checked by
/// one connection (`url` names the server in the error when nothing listens).
async fn loopback_addrs(target: &Target, url: &str) -> anyhow::Result<Vec<SocketAddr>> {
    let addrs = target.resolve().await?;
    if let Some(bad) = addrs.iter().find(|a| !a.ip().is_loopback()) {
        anyhow::bail!(
            "loadtest sends traffic only to loopback addresses (127.0.0.0/8, ::1): {} is {}",
            target.host,
            bad.ip()
        );
    }
    Connection::connect(&addrs)
        .await
        .with_context(|| format!("is the server running at {url}?"))?;
    Ok(addrs)
}

/// The report as text: JSON of `reports` with `--json`, else `table(reports)`.
fn render<T: serde::Serialize>(
    reports: &[T],
    json: bool,
    table: fn(&[T]) -> String,
) -> anyhow::Result<String> {
    Ok(if json {
        format!("{}\n", serde_json::to_string_pretty(reports)?)
    } else {
        table(reports)
    })
}
