//! `groundnav loadtest` against a tiny axum app of the test's own on 127.0.0.1, whose handlers
//! count what they see: requests, requests in flight at once, client connections (closed and
//! open loop); and the stream mode against a real groundnav server in this process.

use assert_cmd::Command;
use axum::Router;
use axum::extract::{ConnectInfo, State};
use axum::http::{HeaderMap, StatusCode, header};
use axum::response::IntoResponse;
use axum::routing::{get, post};
use serde_json::Value;
use std::collections::HashSet;
use std::net::SocketAddr;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

/// What the test app saw.
#[derive(Default)]
struct Seen {
    requests: AtomicU64,
    in_flight: AtomicUsize,
    max_in_flight: AtomicUsize,
    peers: Mutex<HashSet<SocketAddr>>,
    /// Held by `/serial20` while it sleeps: one request at a time.
    serial: tokio::sync::Mutex<()>,
}

impl Seen {
    fn peers(&self) -> usize {
        self.peers.lock().unwrap().len()
    }
}

type Shared = Arc<Seen>;

fn count(seen: &Seen, peer: SocketAddr) -> u64 {
    seen.peers.lock().unwrap().insert(peer);
    seen.requests.fetch_add(1, Ordering::SeqCst) + 1
}

/// Sleeps 20 ms, tracking how many requests are inside at once.
async fn sleep20(
    State(seen): State<Shared>,
    ConnectInfo(peer): ConnectInfo<SocketAddr>,
) -> &'static str {
    count(&seen, peer);
    let now = seen.in_flight.fetch_add(1, Ordering::SeqCst) + 1;
    seen.max_in_flight.fetch_max(now, Ordering::SeqCst);
    tokio::time::sleep(Duration::from_millis(20)).await;
    seen.in_flight.fetch_sub(1, Ordering::SeqCst);
    "slept"
}

/// Sleeps 20 ms holding a lock, so requests are served one at a time (a server that does
/// 50 requests/s at most, queueing the rest).
async fn serial20(
    State(seen): State<Shared>,
    ConnectInfo(peer): ConnectInfo<SocketAddr>,
) -> &'static str {
    count(&seen, peer);
    let _one = seen.serial.lock().await;
    tokio::time::sleep(Duration::from_millis(20)).await;
    "slept"
}

/// Never answers (for a minute): the client's timeout ends the request.
async fn hang(State(seen): State<Shared>, ConnectInfo(peer): ConnectInfo<SocketAddr>) {
    count(&seen, peer);
    tokio::time::sleep(Duration::from_secs(60)).await;
}

/// 200 at once.
async fn ok(
    State(seen): State<Shared>,
    ConnectInfo(peer): ConnectInfo<SocketAddr>,
) -> &'static str {
    count(&seen, peer);
    "ok"
}

/// Always sheds, as the server does past its queue.
async fn shed(
    State(seen): State<Shared>,
    ConnectInfo(peer): ConnectInfo<SocketAddr>,
) -> impl IntoResponse {
    count(&seen, peer);
    (
        StatusCode::SERVICE_UNAVAILABLE,
        [(header::RETRY_AFTER, "1")],
        r#"{"error":{"code":"overloaded","message":"busy"}}"#,
    )
}

/// 200, 503, 200, 503, ...
async fn alternate(
    State(seen): State<Shared>,
    ConnectInfo(peer): ConnectInfo<SocketAddr>,
) -> StatusCode {
    if count(&seen, peer) % 2 == 1 {
        StatusCode::OK
    } else {
        StatusCode::SERVICE_UNAVAILABLE
    }
}

/// 200 with `Connection: close`: the client must open a new connection for the next request.
async fn close(
    State(seen): State<Shared>,
    ConnectInfo(peer): ConnectInfo<SocketAddr>,
) -> impl IntoResponse {
    count(&seen, peer);
    ([(header::CONNECTION, "close")], "bye")
}

const BODY: &[u8] =
    b"\xff\xd8\xff\xe0 not really a JPEG \x00\x01\x02 but bytes all the same\r\n\r\n";

/// 200 only for the expected body, content type and token.
async fn echo(
    State(seen): State<Shared>,
    ConnectInfo(peer): ConnectInfo<SocketAddr>,
    headers: HeaderMap,
    body: axum::body::Bytes,
) -> StatusCode {
    count(&seen, peer);
    let get = |h| headers.get(h).and_then(|v| v.to_str().ok()).unwrap_or("");
    if get(header::AUTHORIZATION) != "Bearer sekrit" {
        StatusCode::UNAUTHORIZED
    } else if get(header::CONTENT_TYPE) != "image/jpeg" || body.as_ref() != BODY {
        StatusCode::BAD_REQUEST
    } else {
        StatusCode::OK
    }
}

/// Serves the test app on an ephemeral loopback port from a thread of its own; returns its base
/// URL and what it sees. The thread ends with the test process.
fn serve() -> (String, Shared) {
    let seen: Shared = Arc::default();
    let app = Router::new()
        .route("/sleep20", get(sleep20))
        .route("/serial20", get(serial20))
        .route("/hang", get(hang))
        .route("/ok", get(ok))
        .route("/shed", get(shed))
        .route("/alternate", get(alternate))
        .route("/close", get(close))
        .route("/echo", post(echo))
        .with_state(seen.clone());
    let listener = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    listener.set_nonblocking(true).unwrap();
    let addr = listener.local_addr().unwrap();
    std::thread::spawn(move || {
        let rt = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(2)
            .enable_all()
            .build()
            .unwrap();
        rt.block_on(async move {
            let listener = tokio::net::TcpListener::from_std(listener).unwrap();
            axum::serve(
                listener,
                app.into_make_service_with_connect_info::<SocketAddr>(),
            )
            .await
            .unwrap();
        });
    });
    (format!("http://{addr}"), seen)
}

fn loadtest(args: &[&str]) -> std::process::Output {
    Command::cargo_bin("groundnav")
        .unwrap()
        .arg("loadtest")
        .args(args)
        .env_remove("GROUNDNAV_TOKEN")
        .timeout(Duration::from_secs(120))
        .output()
        .unwrap()
}

/// Runs a loadtest with `--json` and returns its per-level reports.
fn report(args: &[&str]) -> Vec<Value> {
    let mut all = args.to_vec();
    all.push("--json");
    let out = loadtest(&all);
    assert!(
        out.status.success(),
        "loadtest failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    v.as_array().unwrap().clone()
}

/// Runs a loadtest on `--url args[0]` with `args[1..]` and no warm-up, and returns its text
/// report's lines.
fn text_report(args: &[&str]) -> Vec<String> {
    let mut all = vec!["--url", args[0], "--warmup-s", "0"];
    all.extend_from_slice(&args[1..]);
    let out = loadtest(&all);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).unwrap();
    text.lines().map(str::to_string).collect()
}

#[test]
fn closed_loop_keeps_at_most_n_in_flight_on_n_keep_alive_connections() {
    let (base, seen) = serve();
    let url = format!("{base}/sleep20");
    let levels = report(&[
        "--url",
        &url,
        "--concurrency",
        "2",
        "--warmup-s",
        "0",
        "--duration-s",
        "60",
        "--max-requests",
        "40",
    ]);
    assert_eq!(levels.len(), 1);
    let r = &levels[0];
    assert_eq!(r["concurrency"], 2);
    assert_eq!(r["requests"], 40);
    assert_eq!(r["ok"], 40);
    assert_eq!(r["status"], serde_json::json!({"200": 40}));
    assert_eq!(r["errors"], serde_json::json!({}));
    assert_eq!(r["shed_share"], 0.0);
    // The app saw exactly the 40 requests, never more than 2 at once, on 2 connections.
    assert_eq!(seen.requests.load(Ordering::SeqCst), 40);
    assert_eq!(seen.max_in_flight.load(Ordering::SeqCst), 2);
    assert_eq!(seen.peers(), 2);
    // Every answer took the handler's 20 ms at least.
    let lat = &r["latency_ok"];
    assert!(lat["p50_ms"].as_f64().unwrap() >= 20.0, "{lat}");
    assert!(lat["p50_ms"].as_f64() <= lat["p90_ms"].as_f64());
    assert!(lat["p90_ms"].as_f64() <= lat["p99_ms"].as_f64());
    assert!(lat["p99_ms"].as_f64() <= lat["max_ms"].as_f64());
    assert_eq!(r["latency_all"], r["latency_ok"]);
    assert_eq!(r["throughput_vs_first"], 1.0);
}

#[test]
fn max_requests_ends_the_window_at_exactly_that_count() {
    let (base, seen) = serve();
    let url = format!("{base}/sleep20");
    // 37 over 3 workers: no worker's share is whole, so only a shared budget gives 37.
    let levels = report(&[
        "--url",
        &url,
        "--concurrency",
        "3",
        "--warmup-s",
        "0",
        "--duration-s",
        "600",
        "--max-requests",
        "37",
    ]);
    let r = &levels[0];
    assert_eq!(r["requests"], 37);
    assert_eq!(r["status"], serde_json::json!({"200": 37}));
    assert_eq!(seen.requests.load(Ordering::SeqCst), 37);
    assert_eq!(seen.peers(), 3);
}

#[test]
fn a_timed_window_reports_every_request_the_server_saw_and_no_more_than_fit() {
    let (base, seen) = serve();
    let url = format!("{base}/sleep20");
    let levels = report(&[
        "--url",
        &url,
        "--concurrency",
        "2",
        "--warmup-s",
        "0",
        "--duration-s",
        "1",
    ]);
    let r = &levels[0];
    let n = r["requests"].as_u64().unwrap();
    // Exact: with no warm-up every request sent is measured, so the report's count is the
    // app's. Bounds that hold however slow the machine: each worker starts its first request
    // inside the window (at least 2), and each request starts inside the 1 s window and
    // takes at least 20 ms (at most 2 x 1000 / 20 = 100).
    assert_eq!(seen.requests.load(Ordering::SeqCst), n);
    assert!((2..=100).contains(&n), "{n} requests");
    assert_eq!(r["ok"], n);
    assert_eq!(r["status"]["200"], n);
    assert!(seen.max_in_flight.load(Ordering::SeqCst) <= 2);
}

#[test]
fn answers_503_are_counted_as_shed_at_every_level() {
    let (base, seen) = serve();
    let url = format!("{base}/shed");
    let levels = report(&[
        "--url",
        &url,
        "--concurrency",
        "1,2",
        "--warmup-s",
        "0",
        "--max-requests",
        "10",
    ]);
    assert_eq!(levels.len(), 2);
    for (r, c) in levels.iter().zip([1, 2]) {
        assert_eq!(r["concurrency"], c);
        assert_eq!(r["requests"], 10);
        assert_eq!(r["ok"], 0);
        assert_eq!(r["status"], serde_json::json!({"503": 10}));
        assert_eq!(r["shed_share"], 1.0);
        assert_eq!(r["throughput_ok_per_s"], 0.0);
        assert!(r["latency_ok"].is_null());
        assert!(r["latency_all"]["max_ms"].as_f64().unwrap() > 0.0);
        assert!(r["throughput_vs_first"].is_null());
    }
    assert_eq!(seen.requests.load(Ordering::SeqCst), 20);
}

#[test]
fn a_shed_worker_pauses_before_its_next_request() {
    let (base, seen) = serve();
    let url = format!("{base}/shed");
    let levels = report(&[
        "--url",
        &url,
        "--concurrency",
        "1",
        "--warmup-s",
        "0",
        "--duration-s",
        "1",
        "--shed-pause-ms",
        "50",
    ]);
    // Each 503 comes back at once and is followed by a 50 ms pause, so the one worker starts
    // at most 1000 / 50 = 20 requests in the 1 s window.
    let n = levels[0]["requests"].as_u64().unwrap();
    assert!((1..=20).contains(&n), "{n} requests");
    assert_eq!(levels[0]["status"]["503"], n);
    assert_eq!(seen.requests.load(Ordering::SeqCst), n);
}

#[test]
fn every_other_answer_shed_is_a_half() {
    let (base, _) = serve();
    let url = format!("{base}/alternate");
    let levels = report(&[
        "--url",
        &url,
        "--concurrency",
        "1",
        "--warmup-s",
        "0",
        "--max-requests",
        "20",
    ]);
    let r = &levels[0];
    assert_eq!(r["status"], serde_json::json!({"200": 10, "503": 10}));
    assert_eq!(r["ok"], 10);
    assert_eq!(r["shed_share"], 0.5);
}

#[test]
fn the_text_report_has_one_row_per_level() {
    let (base, _) = serve();
    let url = format!("{base}/alternate");
    let lines = text_report(&[&url, "--concurrency", "1,3", "--max-requests", "6"]);
    assert_eq!(lines.len(), 3, "{lines:?}");
    assert!(lines[0].contains("2xx req/s") && lines[0].contains("shed%"));
    let first: Vec<&str> = lines[1].split_whitespace().collect();
    // conc, requests, 2xx req/s, x1st, 200, 503, other, shed%
    assert_eq!(
        (first[0], first[1], first[4], first[5], first[6], first[7]),
        ("1", "6", "3", "3", "0", "50.0")
    );
    assert_eq!(lines[2].split_whitespace().next(), Some("3"));
}

#[test]
fn connection_close_is_followed_by_a_new_connection() {
    let (base, seen) = serve();
    let url = format!("{base}/close");
    let levels = report(&[
        "--url",
        &url,
        "--concurrency",
        "1",
        "--warmup-s",
        "0",
        "--max-requests",
        "10",
    ]);
    assert_eq!(levels[0]["status"], serde_json::json!({"200": 10}));
    assert_eq!(levels[0]["errors"], serde_json::json!({}));
    assert_eq!(seen.peers(), 10);
}

#[test]
fn the_body_content_type_and_token_are_sent() {
    let (base, seen) = serve();
    let url = format!("{base}/echo");
    let dir = tempfile::tempdir().unwrap();
    let body = dir.path().join("frame.jpg");
    std::fs::write(&body, BODY).unwrap();
    let body = body.to_str().unwrap();
    let common = [
        "--url",
        &url,
        "--body",
        body,
        "--content-type",
        "image/jpeg",
        "--concurrency",
        "1",
        "--warmup-s",
        "0",
        "--max-requests",
        "5",
    ];
    let mut with_token = common.to_vec();
    with_token.extend(["--token", "sekrit"]);
    assert_eq!(
        report(&with_token)[0]["status"],
        serde_json::json!({"200": 5})
    );
    assert_eq!(report(&common)[0]["status"], serde_json::json!({"401": 5}));
    assert_eq!(seen.requests.load(Ordering::SeqCst), 10);
    // One keep-alive connection per run.
    assert_eq!(seen.peers(), 2);
}

#[test]
fn only_loopback_targets_are_accepted() {
    // 192.0.2.1 is TEST-NET-1: refused before any connection is tried.
    let out = loadtest(&[
        "--url",
        "http://192.0.2.1:8080/v1/segment",
        "--concurrency",
        "1",
    ]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("only to loopback addresses"), "{err}");
}

#[test]
fn a_missing_server_is_an_error_not_a_report() {
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let url = format!("http://127.0.0.1:{port}/v1/segment");
    let out = loadtest(&["--url", &url, "--concurrency", "1", "--json"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(out.stdout.is_empty());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("is the server running"), "{err}");
}

#[test]
fn bad_flags_are_refused_with_a_reason() {
    for (args, why) in [
        (
            vec!["--url", "http://127.0.0.1:1/", "--concurrency", "0"],
            "--concurrency",
        ),
        (
            vec![
                "--url",
                "http://127.0.0.1:1/",
                "--concurrency",
                "1",
                "--duration-s",
                "0",
            ],
            "--duration-s",
        ),
        (
            vec!["--url", "https://127.0.0.1:1/", "--concurrency", "1"],
            "https is not supported",
        ),
        (
            vec![
                "--url",
                "http://127.0.0.1:1/",
                "--concurrency",
                "1",
                "--body",
                "/nonexistent/frame.jpg",
            ],
            "reading the body",
        ),
        (
            vec!["--url", "http://127.0.0.1:1/", "--rate", "0"],
            "--rate values must be",
        ),
        (
            vec![
                "--url",
                "http://127.0.0.1:1/",
                "--concurrency",
                "1",
                "--rate",
                "5",
            ],
            "cannot be used with",
        ),
        (
            vec![
                "--url",
                "http://127.0.0.1:1/",
                "--concurrency",
                "1",
                "--max-in-flight",
                "5",
            ],
            "--max-in-flight is a flag of the open loop",
        ),
        (
            vec!["--url", "http://127.0.0.1:1/", "--rate", "5", "--fps", "5"],
            "--fps is a flag of the stream mode",
        ),
        (
            vec!["--url", "http://127.0.0.1:1/v1/stream", "--cars", "1"],
            "needs a plain ws://",
        ),
        (
            vec!["--url", "ws://127.0.0.1:1/v1/stream", "--cars", "0"],
            "--cars values must be",
        ),
        (
            vec![
                "--url",
                "ws://127.0.0.1:1/v1/stream",
                "--cars",
                "1",
                "--mission",
                "<>kitchen",
            ],
            "--mission",
        ),
        (
            vec![
                "--url",
                "ws://127.0.0.1:1/v1/stream",
                "--cars",
                "1",
                "--max-requests",
                "5",
            ],
            "cannot be used with",
        ),
        (vec!["--url", "http://127.0.0.1:1/"], "--concurrency"),
    ] {
        let out = loadtest(&args);
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(why), "{args:?}: {err}");
    }
}

// ---- Open loop ----

#[test]
fn open_loop_latency_counts_the_queue_of_a_server_slower_than_the_rate() {
    let (base, seen) = serve();
    let url = format!("{base}/serial20");
    // 20 requests scheduled 10 ms apart (100/s) to a server that serves one at a time in at
    // least 20 ms (50/s at most).
    let levels = report(&[
        "--url",
        &url,
        "--rate",
        "100",
        "--warmup-s",
        "0",
        "--duration-s",
        "60",
        "--max-requests",
        "20",
    ]);
    let r = &levels[0];
    assert_eq!(r["rate_per_s"], 100.0);
    assert_eq!(r["scheduled"], 20);
    assert_eq!(r["requests"], 20);
    assert_eq!(r["not_sent"], 0);
    assert_eq!(r["status"], serde_json::json!({"200": 20}));
    assert_eq!(seen.requests.load(Ordering::SeqCst), 20);
    // Known answer: serving all 20 takes at least 20 x 20 = 400 ms from the first intended
    // send, and the request served last was meant to be sent at 190 ms at the latest, so
    // measured from intended send times the largest latency is at least 210 ms however the
    // machine runs. A client that waited for answers (or timed from the server's start of
    // work) would see about 20 ms.
    let max = r["latency_ok"]["max_ms"].as_f64().unwrap();
    assert!(max >= 210.0, "max latency {max} ms");
    let lat = &r["latency_ok"];
    assert!(lat["p50_ms"].as_f64() <= lat["p99_ms"].as_f64());
    assert!(lat["p99_ms"].as_f64() <= lat["max_ms"].as_f64());
    // The client did not wait for answers: it had more than one request out at a time.
    assert!(r["peak_in_flight"].as_u64().unwrap() >= 2, "{r}");
}

#[test]
fn open_loop_skips_and_counts_sends_beyond_the_in_flight_cap() {
    let (base, seen) = serve();
    let url = format!("{base}/hang");
    // 20 sends over 190 ms; the first two hang until the 3 s timeout, so every later send
    // finds the cap of 2 full.
    let levels = report(&[
        "--url",
        &url,
        "--rate",
        "100",
        "--max-in-flight",
        "2",
        "--timeout-ms",
        "3000",
        "--warmup-s",
        "0",
        "--max-requests",
        "20",
    ]);
    let r = &levels[0];
    assert_eq!(r["scheduled"], 20);
    assert_eq!(r["requests"], 2);
    assert_eq!(r["not_sent"], 18);
    assert_eq!(r["peak_in_flight"], 2);
    assert_eq!(r["errors"], serde_json::json!({"timeout": 2}));
    assert_eq!(r["status"], serde_json::json!({}));
    assert!(r["latency_all"].is_null());
    assert_eq!(seen.requests.load(Ordering::SeqCst), 2);
}

#[test]
fn open_loop_warm_up_is_sent_but_not_counted_and_connections_are_reused() {
    let (base, seen) = serve();
    let url = format!("{base}/ok");
    // 0.2 s of warm-up at 50/s is 10 sends, then 15 measured.
    let levels = report(&[
        "--url",
        &url,
        "--rate",
        "50",
        "--warmup-s",
        "0.2",
        "--max-requests",
        "15",
    ]);
    let r = &levels[0];
    assert_eq!(
        (r["scheduled"].as_u64(), r["requests"].as_u64()),
        (Some(15), Some(15))
    );
    assert_eq!(r["status"], serde_json::json!({"200": 15}));
    assert_eq!(seen.requests.load(Ordering::SeqCst), 25);
    // A connection is opened only when every pooled one is busy: never more connections
    // than requests in flight at once.
    let peak = r["peak_in_flight"].as_u64().unwrap() as usize;
    let connections = seen.peers();
    assert!(
        (1..=peak).contains(&connections),
        "{connections} connections, peak {peak}"
    );
    let lag = &r["send_lag"];
    assert!(lag["p50_ms"].as_f64() <= lag["max_ms"].as_f64(), "{lag}");
}

#[test]
fn the_open_loop_text_report_has_one_row_per_rate() {
    let (base, _) = serve();
    let url = format!("{base}/alternate");
    let lines = text_report(&[&url, "--rate", "100,200", "--max-requests", "6"]);
    assert_eq!(lines.len(), 3, "{lines:?}");
    assert!(lines[0].contains("not sent") && lines[0].contains("lag p99"));
    let first: Vec<&str> = lines[1].split_whitespace().collect();
    // rate, scheduled, sent, not sent, 2xx req/s, 200, 503, other, shed%
    assert_eq!(
        (
            first[0], first[1], first[2], first[3], first[5], first[6], first[8]
        ),
        ("100", "6", "6", "0", "3", "3", "50.0")
    );
    assert_eq!(lines[2].split_whitespace().next(), Some("200"));
}

// ---- Stream ----

/// Frames the server answered with an error, of every code.
fn frame_errors(r: &Value) -> u64 {
    r["frame_errors"]
        .as_object()
        .unwrap()
        .values()
        .map(|v| v.as_u64().unwrap())
        .sum()
}

/// A real groundnav server in this process (embedded models) taking `max_sessions` sessions.
fn stream_server(max_sessions: usize) -> groundnav_drive::server::LocalServer {
    let config = groundnav_server::ServerConfig {
        max_sessions,
        ..groundnav_server::ServerConfig::default()
    };
    groundnav_drive::server::LocalServer::start_with(
        ([127, 0, 0, 1], 0).into(),
        groundnav_drive::server::LocalServer::default_models(),
        config,
    )
    .unwrap()
}

/// The stream flags of `cars` cars sending `frames` frames each with no warm-up; a deadline
/// long enough that every frame of an unoptimised server gets its answer.
fn stream_report(url: &str, cars: &str, frames: &str) -> Value {
    let levels = report(&[
        "--url",
        url,
        "--cars",
        cars,
        "--fps",
        "10",
        "--max-frames",
        frames,
        "--warmup-s",
        "0",
        "--duration-s",
        "600",
        "--deadline-ms",
        "30000",
    ]);
    assert_eq!(levels.len(), 1);
    levels[0].clone()
}

#[test]
fn stream_cars_get_one_command_per_frame() {
    let server = stream_server(16);
    let r = stream_report(&server.stream_url(), "2", "5");
    assert_eq!(r["cars"], 2);
    // 5 frames each, one in flight, each answered by one command (or, should the loaded
    // server fail on one, by an error naming it). Five frames (1.25 s of simulated driving)
    // cannot finish the mission, so each car had one session.
    assert_eq!(r["frames"], 10, "{r}");
    assert_eq!(
        r["answered"].as_u64().unwrap() + frame_errors(&r),
        10,
        "{r}"
    );
    assert_eq!(r["commands"], r["answered"], "{r}");
    let by_reason: u64 = r["reasons"]
        .as_object()
        .unwrap()
        .values()
        .map(|v| v.as_u64().unwrap())
        .sum();
    assert_eq!(r["commands"], by_reason);
    assert_eq!(r["sessions"], 2);
    assert_eq!(r["refused"], 0);
    assert_eq!(r["ended"], serde_json::json!({"max_frames": 2}));
    assert_eq!(r["errors"], serde_json::json!({}));
    assert_eq!(
        (r["watchdog_stops"].as_u64(), r["link_down_stops"].as_u64()),
        (Some(0), Some(0))
    );
    let lat = &r["latency"];
    assert!(lat["p50_ms"].as_f64().unwrap() > 0.0, "{lat}");
    assert!(lat["p50_ms"].as_f64() <= lat["p90_ms"].as_f64());
    assert!(lat["p99_ms"].as_f64() <= lat["max_ms"].as_f64());
}

#[test]
fn a_car_beyond_max_sessions_is_refused_while_the_others_stream() {
    let server = stream_server(2);
    // Each admitted session lasts at least 19 frame intervals (1.9 s) at 10 fps; the third
    // car asks within a few hundred ms of the others.
    let r = stream_report(&server.stream_url(), "3", "20");
    assert_eq!(r["sessions"], 3, "{r}");
    assert_eq!(r["refused"], 1, "{r}");
    assert_eq!(
        r["ended"],
        serde_json::json!({"max_frames": 2, "refused": 1})
    );
    // The two admitted cars send 20 frames each, every one answered. A car's client may read
    // one frame more from its source than it gets answered (the refused car's while its
    // upgrade is refused, an admitted car's as its session ends): at most one a car.
    let frames = r["frames"].as_u64().unwrap();
    assert!((40..=43).contains(&frames), "{r}");
    assert_eq!(
        r["answered"].as_u64().unwrap() + frame_errors(&r),
        40,
        "{r}"
    );
    assert_eq!(r["commands"], r["answered"], "{r}");
    assert_eq!(r["errors"], serde_json::json!({}));
}
