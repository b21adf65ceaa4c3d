//! `/metrics` and request ids against the real server: bounded method labels under made-up
//! methods, the latency histogram's status label, build and models info, process and pool
//! gauges, and `x-request-id` on every response.

mod support;

use groundnav_server::ServerConfig;
use std::collections::BTreeSet;
use support::{request, start};

fn metric(text: &str, line_start: &str) -> f64 {
    text.lines()
        .find_map(|l| {
            l.strip_prefix(line_start)
                .and_then(|r| r.trim().parse().ok())
        })
        .unwrap_or_else(|| panic!("no {line_start} in\n{text}"))
}

async fn scrape(addr: std::net::SocketAddr) -> String {
    let r = request(addr, "GET", "/metrics", &[], b"").await;
    assert_eq!(r.status, 200);
    String::from_utf8(r.body).unwrap()
}

/// A tiny xorshift generator: the same method tokens on every run.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        self.0
    }
    /// A random upper-case method token of 3 to 10 letters.
    fn method(&mut self) -> String {
        let len = 3 + (self.next() % 8) as usize;
        (0..len)
            .map(|_| (b'A' + (self.next() % 26) as u8) as char)
            .collect()
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_thousand_made_up_methods_leave_a_dozen_method_labels_at_most() {
    let server = start(ServerConfig::default()).await;
    let mut rng = Rng(0x9E37_79B9_7F4A_7C15);
    let paths = ["/v1/segment", "/healthz", "/nowhere"];
    let mut sent = BTreeSet::new();
    for i in 0..1000 {
        let method = if i % 10 == 0 {
            "BREW".to_string()
        } else {
            rng.method()
        };
        let r = request(server.addr, &method, paths[i % 3], &[], b"").await;
        assert!(r.status == 405 || r.status == 404, "{method}: {}", r.status);
        sent.insert(method);
    }
    assert!(sent.len() > 500, "the test sends many distinct methods");
    let text = scrape(server.addr).await;
    let methods: BTreeSet<&str> = text
        .lines()
        .filter_map(|l| l.strip_prefix("groundnav_requests_total{method=\""))
        .filter_map(|l| l.split('"').next())
        .collect();
    assert!(methods.len() <= 12, "{methods:?}");
    assert!(methods.contains("other"), "{methods:?}");
    assert!(!text.contains("BREW"));
    // All 1000 are counted, under `other` (a random token may spell a real method: none does
    // with this seed, checked by the sum).
    let other: f64 = text
        .lines()
        .filter(|l| l.starts_with("groundnav_requests_total{method=\"other\""))
        .filter_map(|l| l.rsplit(' ').next()?.parse::<f64>().ok())
        .sum();
    assert_eq!(other, 1000.0);
    assert_eq!(
        metric(
            &text,
            "groundnav_requests_total{method=\"other\",route=\"/v1/segment\",status=\"405\"}"
        ),
        334.0
    );
    assert_eq!(
        metric(
            &text,
            "groundnav_requests_total{method=\"other\",route=\"unmatched\",status=\"404\"}"
        ),
        333.0
    );
    server.stop().await;
}

#[tokio::test]
async fn metrics_carry_status_build_models_process_and_pool() {
    let server = start(ServerConfig::default()).await;
    for _ in 0..2 {
        request(server.addr, "GET", "/healthz", &[], b"").await;
    }
    request(server.addr, "POST", "/healthz", &[], b"").await;
    let models = request(server.addr, "GET", "/v1/models", &[], b"").await;
    let version = models.json()["segmentation"]["version"]
        .as_str()
        .unwrap()
        .to_string();
    let r = request(server.addr, "GET", "/metrics", &[], b"").await;
    assert!(r.header("content-type").unwrap().starts_with("text/plain"));
    let text = String::from_utf8(r.body).unwrap();
    let count = |status: u16| {
        metric(
            &text,
            &format!(
                "groundnav_request_duration_seconds_count{{route=\"/healthz\",status=\"{status}\"}}"
            ),
        )
    };
    assert_eq!((count(200), count(405)), (2.0, 1.0));
    assert_eq!(
        metric(
            &text,
            &format!(
                "groundnav_build_info{{version=\"{}\"}}",
                env!("CARGO_PKG_VERSION")
            )
        ),
        1.0
    );
    assert_eq!(
        metric(
            &text,
            &format!("groundnav_models_info{{version=\"{version}\"}}")
        ),
        1.0
    );
    assert_eq!(metric(&text, "groundnav_pool_queue_depth"), 0.0);
    assert_eq!(metric(&text, "groundnav_pool_running"), 0.0);
    assert_eq!(metric(&text, "groundnav_stream_sessions "), 0.0);
    if cfg!(target_os = "linux") {
        assert!(metric(&text, "process_resident_memory_bytes") > 1e6);
        assert!(metric(&text, "process_open_fds") >= 3.0);
        assert!(metric(&text, "process_cpu_seconds_total") > 0.0);
    }
    server.stop().await;
}

#[tokio::test]
async fn every_response_has_a_request_id_unique_or_echoed() {
    let server = start(ServerConfig::default()).await;
    let mut ids = BTreeSet::new();
    for (method, path, status) in [
        ("GET", "/healthz", 200),
        ("GET", "/nowhere", 404),
        ("BREW", "/v1/segment", 405),
        ("POST", "/v1/plan", 415),
    ] {
        for _ in 0..5 {
            let r = request(server.addr, method, path, &[], b"").await;
            assert_eq!(r.status, status, "{method} {path}");
            let id = r.header("x-request-id").expect("x-request-id").to_string();
            assert!(!id.is_empty());
            ids.insert(id);
        }
    }
    assert_eq!(ids.len(), 20, "ids are unique: {ids:?}");
    let r = request(
        server.addr,
        "GET",
        "/healthz",
        &[("X-Request-Id", "car-7/frame-42")],
        b"",
    )
    .await;
    assert_eq!(r.header("x-request-id"), Some("car-7/frame-42"));
    server.stop().await;
}
