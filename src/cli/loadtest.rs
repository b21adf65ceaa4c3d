//! `groundnav loadtest`: a bounded, closed-loop HTTP load generator for the server's benchmarks.
//!
//! Each of N workers holds one keep-alive HTTP/1.1 connection and sends its next request as soon
//! as the previous answer has arrived, so at most N requests are ever in flight. Each concurrency
//! level runs for a warm-up, then a measured window bounded both in time (`--duration-s`) and in
//! count (`--max-requests`). Traffic goes only to loopback addresses.

use super::http::{Connection, HttpError, Prepared, Target};
use anyhow::Context;
use clap::Args;
use serde::Serialize;
use std::collections::BTreeMap;
use std::net::SocketAddr;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

/// Flags of `groundnav loadtest`.
#[derive(Debug, Args)]
#[command(
    after_long_help = "Closed-loop load on one URL of a groundnav server on this machine.\n\n\
For each concurrency level N: N workers, each one keep-alive HTTP/1.1 connection sending requests \
back to back (at most N in flight; after a 503 it pauses --shed-pause-ms), a warm-up that is not counted, then a window of --duration-s \
(or --max-requests, whichever ends first). Reports per level: requests, throughput of 2xx answers \
(req/s), status counts, the share shed (503), latency p50/p90/p99/max (ms) of 2xx answers and of \
all answers, and throughput relative to the first level. Only loopback targets (127.0.0.0/8, ::1) \
are accepted.\n\n\
Example: groundnav loadtest --url http://127.0.0.1:8080/v1/segment --body frame.jpg \
--content-type image/jpeg --concurrency 1,2,8 --duration-s 10"
)]
pub struct LoadtestArgs {
    /// URL to load (plain http://, loopback only).
    #[arg(long)]
    pub url: String,
    /// File sent as the body of every request (POST); without it, requests are GETs.
    #[arg(long)]
    pub body: Option<PathBuf>,
    /// Content-Type of the body.
    #[arg(long, default_value = "application/octet-stream")]
    pub content_type: String,
    /// Bearer token for /v1 routes. Never printed.
    #[arg(long, env = "GROUNDNAV_TOKEN", hide_env_values = true)]
    pub token: Option<String>,
    /// Concurrency levels to run in turn (repeatable or comma-separated, e.g. 1,2,8).
    #[arg(long, value_delimiter = ',', required = true, num_args = 1..)]
    pub concurrency: Vec<usize>,
    /// Measured time per level, seconds.
    #[arg(long, default_value_t = 10.0)]
    pub duration_s: f64,
    /// Uncounted warm-up per level before the measured window, seconds.
    #[arg(long, default_value_t = 1.0)]
    pub warmup_s: f64,
    /// Most requests measured per level (the window ends at this count or at --duration-s).
    #[arg(long, default_value_t = 100_000)]
    pub max_requests: u64,
    /// Time allowed for one request (connect, send, whole answer), milliseconds.
    #[arg(long, default_value_t = 30_000)]
    pub timeout_ms: u64,
    /// Pause of a worker after a 503 before its next request, milliseconds. Without it a shed
    /// answer (which comes back at once) turns the closed loop into a busy loop of 503s that
    /// takes CPU from the server it measures; 0 turns the pause off.
    #[arg(long, default_value_t = 10)]
    pub shed_pause_ms: u64,
    /// Print the report as JSON (an array, one object per level).
    #[arg(long)]
    pub json: bool,
}

/// Largest concurrency accepted (one connection per worker).
const MAX_CONCURRENCY: usize = 1024;
/// Longest measured window or warm-up accepted, seconds.
const MAX_SECONDS: f64 = 3600.0;

/// Latency percentiles, milliseconds.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Latency {
    /// Median, ms.
    pub p50_ms: f64,
    /// 90th percentile, ms.
    pub p90_ms: f64,
    /// 99th percentile, ms.
    pub p99_ms: f64,
    /// Largest, ms.
    pub max_ms: f64,
}

/// What one concurrency level measured.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LevelReport {
    /// Workers (connections, requests in flight at most).
    pub concurrency: usize,
    /// Measured window: from the end of the warm-up to the last measured answer, seconds.
    pub window_s: f64,
    /// Requests measured: answers of any status plus transport errors.
    pub requests: u64,
    /// Answers with a 2xx status.
    pub ok: u64,
    /// 2xx answers per second of the window.
    pub throughput_ok_per_s: f64,
    /// Answers of any status per second of the window.
    pub throughput_all_per_s: f64,
    /// Answers by status code ("200", "503", ...).
    pub status: BTreeMap<String, u64>,
    /// Requests that got no answer (refused, reset, timed out, malformed), by kind.
    pub errors: BTreeMap<String, u64>,
    /// Share of requests answered 503 (shed), 0 to 1.
    pub shed_share: f64,
    /// Latency of 2xx answers (None when there were none).
    pub latency_ok: Option<Latency>,
    /// Latency of all answers, any status (transport errors excluded).
    pub latency_all: Option<Latency>,
    /// 2xx throughput divided by the first level's (None when the first had none).
    pub throughput_vs_first: Option<f64>,
}

/// One measured request: when its answer came, how long it took, and its status (None: error).
#[derive(Debug, Clone)]
struct Sample {
    done: Instant,
    latency: Duration,
    outcome: Result<u16, &'static str>,
}

/// The request to repeat and where to send it.
#[derive(Debug)]
struct Plan {
    addrs: Vec<SocketAddr>,
    request: Prepared,
    timeout: Duration,
    shed_pause: Duration,
}

/// Runs every level in turn and prints the report.
pub fn run(args: LoadtestArgs) -> anyhow::Result<ExitCode> {
    anyhow::ensure!(
        !args.concurrency.is_empty()
            && args
                .concurrency
                .iter()
                .all(|&c| (1..=MAX_CONCURRENCY).contains(&c)),
        "--concurrency values must be from 1 to {MAX_CONCURRENCY}"
    );
    anyhow::ensure!(
        args.duration_s.is_finite() && args.duration_s > 0.0 && args.duration_s <= MAX_SECONDS,
        "--duration-s must be a number of seconds above 0 and at most {MAX_SECONDS}"
    );
    anyhow::ensure!(
        args.warmup_s.is_finite() && args.warmup_s >= 0.0 && args.warmup_s <= MAX_SECONDS,
        "--warmup-s must be a number of seconds from 0 to {MAX_SECONDS}"
    );
    anyhow::ensure!(args.max_requests >= 1, "--max-requests must be at least 1");
    anyhow::ensure!(args.timeout_ms >= 1, "--timeout-ms must be at least 1");
    let target = Target::parse(&args.url)?;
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
    let request = Prepared {
        method,
        target: target.clone(),
        headers,
        body: body.into(),
    };

    // One thread: the client should take as little CPU from the server as it can.
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .context("starting the async runtime")?;
    let reports = runtime.block_on(async {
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
            .with_context(|| format!("is the server running at {}?", args.url))?;
        let plan = Arc::new(Plan {
            addrs,
            request,
            timeout: Duration::from_millis(args.timeout_ms),
            shed_pause: Duration::from_millis(args.shed_pause_ms),
        });
        let mut reports: Vec<LevelReport> = Vec::new();
        for &concurrency in &args.concurrency {
            if !args.json {
                eprintln!(
                    "concurrency {concurrency}: {:.1} s warm-up, {:.1} s measured",
                    args.warmup_s, args.duration_s
                );
            }
            let samples = run_level(
                plan.clone(),
                concurrency,
                Duration::from_secs_f64(args.warmup_s),
                Duration::from_secs_f64(args.duration_s),
                args.max_requests,
            )
            .await;
            let first = reports.first().map(|r| r.throughput_ok_per_s);
            reports.push(summarise(concurrency, &samples.0, samples.1, first));
        }
        anyhow::Ok(reports)
    })?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&reports)?);
    } else {
        print_table(&reports);
    }
    Ok(ExitCode::SUCCESS)
}

/// Runs one level; returns its measured samples and the instant the window opened.
async fn run_level(
    plan: Arc<Plan>,
    concurrency: usize,
    warmup: Duration,
    duration: Duration,
    max_requests: u64,
) -> (Vec<Sample>, Instant) {
    let start = Instant::now();
    let window_start = start + warmup;
    let end = window_start + duration;
    let budget = Arc::new(AtomicU64::new(max_requests));
    let mut tasks = Vec::with_capacity(concurrency);
    for _ in 0..concurrency {
        tasks.push(tokio::spawn(worker(
            plan.clone(),
            window_start,
            end,
            budget.clone(),
        )));
    }
    let mut samples = Vec::new();
    for task in tasks {
        if let Ok(mut s) = task.await {
            samples.append(&mut s);
        }
    }
    (samples, window_start)
}

/// One closed-loop worker: a request, its answer, the next request, until the window closes or
/// the level's request budget is spent.
async fn worker(
    plan: Arc<Plan>,
    window_start: Instant,
    end: Instant,
    budget: Arc<AtomicU64>,
) -> Vec<Sample> {
    let mut samples = Vec::new();
    let mut conn: Option<Connection> = None;
    loop {
        let started = Instant::now();
        if started >= end {
            break;
        }
        let measured = started >= window_start;
        if measured
            && budget
                .fetch_update(Ordering::SeqCst, Ordering::SeqCst, |b| b.checked_sub(1))
                .is_err()
        {
            break;
        }
        let result = tokio::time::timeout(plan.timeout, exchange(&plan, &mut conn)).await;
        let done = Instant::now();
        let outcome = match result {
            Ok(Ok(status)) => Ok(status),
            Ok(Err(e)) => {
                conn = None;
                Err(error_kind(&e))
            }
            Err(_) => {
                conn = None;
                Err("timeout")
            }
        };
        if measured {
            samples.push(Sample {
                done,
                latency: done - started,
                outcome,
            });
        }
        match outcome {
            // A refused or broken connection fails at once: don't spin on it.
            Err(_) => tokio::time::sleep(Duration::from_millis(10)).await,
            Ok(503) if !plan.shed_pause.is_zero() => tokio::time::sleep(plan.shed_pause).await,
            Ok(_) => {}
        }
    }
    samples
}

/// Sends the request on the open connection (opening one if needed) and reads the answer.
async fn exchange(plan: &Plan, conn: &mut Option<Connection>) -> Result<u16, HttpError> {
    if conn.as_ref().is_none_or(|c| !c.is_open()) {
        *conn = Some(Connection::connect(&plan.addrs).await?);
    }
    let Some(c) = conn.as_mut() else {
        unreachable!("a connection was just opened");
    };
    Ok(c.send(&plan.request).await?.status)
}

fn error_kind(e: &HttpError) -> &'static str {
    e.kind()
}

/// The nearest-rank percentile `p` (0 < p <= 100) of `sorted` (ascending): the smallest value
/// with at least p % of the values at or below it. None when empty.
pub fn percentile(sorted: &[Duration], p: f64) -> Option<Duration> {
    if sorted.is_empty() {
        return None;
    }
    let n = sorted.len();
    // p * n first, so whole percentages of whole counts stay exact.
    let rank = ((p * n as f64) / 100.0).ceil() as usize;
    Some(sorted[rank.clamp(1, n) - 1])
}

fn latency_of(mut values: Vec<Duration>) -> Option<Latency> {
    values.sort_unstable();
    // Milliseconds with microsecond resolution (no float noise in the JSON).
    let ms = |p: f64| percentile(&values, p).map(|d| d.as_micros() as f64 / 1e3);
    Some(Latency {
        p50_ms: ms(50.0)?,
        p90_ms: ms(90.0)?,
        p99_ms: ms(99.0)?,
        max_ms: ms(100.0)?,
    })
}

/// The report of one level from its samples.
fn summarise(
    concurrency: usize,
    samples: &[Sample],
    window_start: Instant,
    first_throughput: Option<f64>,
) -> LevelReport {
    let mut status = BTreeMap::new();
    let mut errors = BTreeMap::new();
    let mut ok_lat = Vec::new();
    let mut all_lat = Vec::new();
    let mut last = window_start;
    for s in samples {
        last = last.max(s.done);
        match s.outcome {
            Ok(code) => {
                *status.entry(code.to_string()).or_insert(0u64) += 1;
                all_lat.push(s.latency);
                if (200..300).contains(&code) {
                    ok_lat.push(s.latency);
                }
            }
            Err(kind) => *errors.entry(kind.to_string()).or_insert(0u64) += 1,
        }
    }
    let requests = samples.len() as u64;
    let ok = ok_lat.len() as u64;
    let answers = all_lat.len() as u64;
    let window_s = (last - window_start).as_secs_f64();
    let per_s = |n: u64| {
        if window_s > 0.0 {
            n as f64 / window_s
        } else {
            0.0
        }
    };
    let shed = status.get("503").copied().unwrap_or(0);
    let throughput_ok_per_s = per_s(ok);
    LevelReport {
        concurrency,
        window_s,
        requests,
        ok,
        throughput_ok_per_s,
        throughput_all_per_s: per_s(answers),
        status,
        errors,
        shed_share: if requests > 0 {
            shed as f64 / requests as f64
        } else {
            0.0
        },
        latency_ok: latency_of(ok_lat),
        latency_all: latency_of(all_lat),
        throughput_vs_first: match first_throughput {
            None => Some(1.0).filter(|_| throughput_ok_per_s > 0.0),
            Some(f) if f > 0.0 => Some(throughput_ok_per_s / f),
            Some(_) => None,
        },
    }
}

fn print_table(reports: &[LevelReport]) {
    println!(
        "{:>4} {:>8} {:>9} {:>6} {:>6} {:>6} {:>6} {:>6}  {:>24}  {:>24}",
        "conc",
        "requests",
        "2xx req/s",
        "x1st",
        "200",
        "503",
        "other",
        "shed%",
        "2xx p50/p90/p99/max ms",
        "all p50/p90/p99/max ms"
    );
    let lat = |l: &Option<Latency>| match l {
        Some(l) => format!(
            "{:.1}/{:.1}/{:.1}/{:.1}",
            l.p50_ms, l.p90_ms, l.p99_ms, l.max_ms
        ),
        None => "-".to_string(),
    };
    for r in reports {
        let s200 = r.status.get("200").copied().unwrap_or(0);
        let s503 = r.status.get("503").copied().unwrap_or(0);
        let other = r.requests - s200 - s503;
        println!(
            "{:>4} {:>8} {:>9.1} {:>6} {:>6} {:>6} {:>6} {:>6.1}  {:>24}  {:>24}",
            r.concurrency,
            r.requests,
            r.throughput_ok_per_s,
            r.throughput_vs_first
                .map_or("-".to_string(), |x| format!("{x:.2}")),
            s200,
            s503,
            other,
            r.shed_share * 100.0,
            lat(&r.latency_ok),
            lat(&r.latency_all)
        );
        if !r.errors.is_empty() {
            let list: Vec<String> = r.errors.iter().map(|(k, v)| format!("{k} {v}")).collect();
            println!("     errors: {}", list.join(", "));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ms(v: &[u64]) -> Vec<Duration> {
        v.iter().map(|&m| Duration::from_millis(m)).collect()
    }

    #[test]
    fn nearest_rank_percentiles_of_1_to_100() {
        let v = ms(&(1..=100).collect::<Vec<_>>());
        let at = |p| percentile(&v, p).unwrap().as_millis();
        assert_eq!(
            (at(50.0), at(90.0), at(99.0), at(100.0), at(1.0)),
            (50, 90, 99, 100, 1)
        );
        assert_eq!(at(99.5), 100);
        assert_eq!(at(0.1), 1);
    }

    #[test]
    fn nearest_rank_percentiles_of_small_sets() {
        assert_eq!(percentile(&[], 50.0), None);
        let one = ms(&[7]);
        assert_eq!(percentile(&one, 50.0), Some(Duration::from_millis(7)));
        assert_eq!(percentile(&one, 99.0), Some(Duration::from_millis(7)));
        let four = ms(&[10, 20, 30, 40]);
        assert_eq!(percentile(&four, 50.0), Some(Duration::from_millis(20)));
        assert_eq!(percentile(&four, 75.0), Some(Duration::from_millis(30)));
        assert_eq!(percentile(&four, 76.0), Some(Duration::from_millis(40)));
        assert_eq!(percentile(&four, 99.0), Some(Duration::from_millis(40)));
        // p99 of 1000 values is the 990th: one slow answer in a hundred shows, one in 2000 not.
        let mut many = vec![Duration::from_millis(5); 1000];
        many[999] = Duration::from_millis(900);
        many.sort();
        assert_eq!(percentile(&many, 99.0), Some(Duration::from_millis(5)));
        assert_eq!(percentile(&many, 100.0), Some(Duration::from_millis(900)));
    }

    #[test]
    fn latency_sorts_before_ranking() {
        let l = latency_of(ms(&[40, 10, 30, 20])).unwrap();
        assert_eq!(
            (l.p50_ms, l.p90_ms, l.p99_ms, l.max_ms),
            (20.0, 40.0, 40.0, 40.0)
        );
        assert_eq!(latency_of(Vec::new()), None);
    }

    #[test]
    fn summary_counts_statuses_shed_share_and_throughput() {
        let t0 = Instant::now();
        let sample = |at_ms: u64, lat_ms: u64, outcome| Sample {
            done: t0 + Duration::from_millis(at_ms),
            latency: Duration::from_millis(lat_ms),
            outcome,
        };
        let samples = vec![
            sample(100, 10, Ok(200)),
            sample(200, 20, Ok(200)),
            sample(300, 1, Ok(503)),
            sample(400, 2, Ok(404)),
            sample(500, 30, Ok(201)),
            sample(1000, 5, Err("refused")),
        ];
        let r = summarise(2, &samples, t0, Some(1.5));
        assert_eq!((r.requests, r.ok), (6, 3));
        assert!((r.window_s - 1.0).abs() < 1e-9);
        assert!((r.throughput_ok_per_s - 3.0).abs() < 1e-9);
        assert!((r.throughput_all_per_s - 5.0).abs() < 1e-9);
        assert!((r.throughput_vs_first.unwrap() - 2.0).abs() < 1e-9);
        assert_eq!(r.status.get("200"), Some(&2));
        assert_eq!(r.status.get("503"), Some(&1));
        assert_eq!(r.errors.get("refused"), Some(&1));
        assert!((r.shed_share - 1.0 / 6.0).abs() < 1e-12);
        assert_eq!(r.latency_ok.unwrap().p50_ms, 20.0);
        assert_eq!(r.latency_all.unwrap().max_ms, 30.0);
        let first = summarise(1, &samples, t0, None);
        assert_eq!(first.throughput_vs_first, Some(1.0));
    }
}
