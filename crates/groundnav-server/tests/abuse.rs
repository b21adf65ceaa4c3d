//! The abuse suite: property-based requests against the real server — random methods, paths,
//! headers, bodies, multipart parts, JSON scenarios up to and past the limits, truncated,
//! huge-dimension and random images. For every case the server answers in time, every error is
//! the JSON error shape with a code, and `/healthz` still answers 200 afterwards.
//!
//! Requests are kept well-formed at the HTTP layer (hyper answers a request line it cannot
//! parse before the application sees it); everything above that is fair game.

mod support;

use groundnav_server::ServerConfig;
use proptest::prelude::*;
use proptest::test_runner::{Config, TestRunner};
use support::{multipart, request};

/// Routes the server has, and some it has not.
const PATHS: &[&str] = &[
    "/v1/segment",
    "/v1/segment?overlay=1",
    "/v1/depth",
    "/v1/plan",
    "/v1/models",
    "/v1/models/reload",
    "/v1/status",
    "/v1/stream",
    "/healthz",
    "/readyz",
    "/metrics",
    "/",
    "/v1",
    "/v2/segment",
    "/v1/segment/extra",
    "/v1/%2e%2e/healthz",
    "/v1/plan?cycles=99999",
];

const METHODS: &[&str] = &[
    "GET", "POST", "PUT", "DELETE", "PATCH", "OPTIONS", "BREW", "PROPFIND", "X",
];

const CONTENT_TYPES: &[&str] = &[
    "application/json",
    "image/png",
    "image/jpeg",
    "multipart/form-data; boundary=groundnav-test-boundary-7MA4YWxkTrZu0gW",
    "multipart/form-data",
    "text/plain",
    "application/octet-stream",
    "image/png; charset=utf-8",
];

/// A PNG signature and an IHDR claiming `w` x `h` pixels, then nothing (a decompression bomb's
/// header, or a truncated image).
fn png_header(w: u32, h: u32) -> Vec<u8> {
    let mut ihdr = b"IHDR".to_vec();
    ihdr.extend_from_slice(&w.to_be_bytes());
    ihdr.extend_from_slice(&h.to_be_bytes());
    ihdr.extend_from_slice(&[8, 2, 0, 0, 0]);
    let mut out = b"\x89PNG\r\n\x1a\n".to_vec();
    out.extend_from_slice(&13u32.to_be_bytes());
    out.extend_from_slice(&ihdr);
    out.extend_from_slice(&[0, 0, 0, 0]); // a wrong CRC: some decoders check it, some do not
    out
}

/// A small real PNG of `w` x `h` pixels of one grey level.
fn small_png(w: u32, h: u32, grey: u8) -> Vec<u8> {
    let img = image::RgbImage::from_pixel(w, h, image::Rgb([grey, grey, grey]));
    let mut out = Vec::new();
    img.write_to(&mut std::io::Cursor::new(&mut out), image::ImageFormat::Png)
        .unwrap();
    out
}

/// A scenario with a grid of `w` x `h` cells and a formula over `goals` regions.
fn scenario(w: u64, h: u64, goals: usize, wrapped: bool) -> Vec<u8> {
    let mut regions = serde_json::Map::new();
    let mut formula = Vec::new();
    for g in 0..goals {
        regions.insert(
            format!("g{g}"),
            serde_json::json!({"rect": [g % 5, g / 5, 1, 1]}),
        );
        formula.push(format!("<> g{g}"));
    }
    let s = serde_json::json!({
        "grid": {"width": w, "height": h},
        "formula": formula.join(" && "),
        "regions": regions,
        "start": {"x": 0, "y": 0, "heading_rad": 0.0},
    });
    let v = if wrapped {
        serde_json::json!({"scenario": s, "cycles": goals})
    } else {
        s
    };
    v.to_string().into_bytes()
}

/// A body of one of the kinds the suite throws.
fn body() -> impl Strategy<Value = Vec<u8>> {
    prop_oneof![
        Just(Vec::new()),
        proptest::collection::vec(any::<u8>(), 0..2048),
        (1u32..200_000, 1u32..200_000).prop_map(|(w, h)| png_header(w, h)),
        (8u32..48, 8u32..48, any::<u8>()).prop_map(|(w, h, g)| small_png(w, h, g)),
        (8u32..48, 8u32..48, any::<u8>(), 1usize..200).prop_map(|(w, h, g, cut)| {
            let mut p = small_png(w, h, g);
            p.truncate(p.len().saturating_sub(cut));
            p
        }),
        (
            prop_oneof![1u64..50, 900u64..1100, 4000u64..6000, Just(u32::MAX as u64)],
            prop_oneof![1u64..50, 900u64..1100, 4000u64..6000],
            0usize..12,
            any::<bool>()
        )
            .prop_map(|(w, h, goals, wrapped)| scenario(w, h, goals, wrapped)),
        (0usize..400).prop_map(|n| {
            let mut s = scenario(20, 20, 3, false);
            s.truncate(n.min(s.len()));
            s
        }),
        proptest::collection::vec(
            (0usize..4, proptest::collection::vec(any::<u8>(), 0..64)),
            0..5
        )
        .prop_map(|parts| {
            let names = ["frame0", "frame1", "meta", "floor", "camera", "motion"];
            let parts: Vec<(&str, Vec<u8>)> =
                parts.into_iter().map(|(i, b)| (names[i], b)).collect();
            let refs: Vec<(&str, &[u8])> = parts.iter().map(|(n, b)| (*n, b.as_slice())).collect();
            multipart(&refs).1
        }),
    ]
}

#[derive(Debug, Clone)]
struct Case {
    method: &'static str,
    path: &'static str,
    content_type: Option<&'static str>,
    accept: Option<&'static str>,
    auth: Option<&'static str>,
    body: Vec<u8>,
}

fn headers() -> impl Strategy<Value = (Option<&'static str>, Option<&'static str>)> {
    (
        proptest::option::of(proptest::sample::select(
            &["application/json", "image/png", "*/*", "text/html"][..],
        )),
        proptest::option::of(proptest::sample::select(
            &["Bearer nope", "bearer ", "Basic Zm9vOmJhcg==", "Bearer"][..],
        )),
    )
}

/// Anything: a random method, path, content type and body.
fn random_case() -> impl Strategy<Value = Case> {
    (
        proptest::sample::select(METHODS),
        proptest::sample::select(PATHS),
        proptest::option::of(proptest::sample::select(CONTENT_TYPES)),
        headers(),
        body(),
    )
        .prop_map(|(method, path, content_type, (accept, auth), body)| Case {
            method,
            path,
            content_type,
            accept,
            auth,
            body,
        })
}

/// A route's own method with a body of the kind it takes (or nearly), so that the cases reach
/// the routes' checks rather than the router's.
fn routed_case() -> impl Strategy<Value = Case> {
    let route = prop_oneof![
        Just(("POST", "/v1/segment", Some("image/png"))),
        Just(("POST", "/v1/segment?overlay=1", Some("image/jpeg"))),
        Just(("POST", "/v1/segment", None)),
        Just(("POST", "/v1/plan", Some("application/json"))),
        Just(("POST", "/v1/depth", Some(CONTENT_TYPES[3]))),
        Just(("POST", "/v1/models/reload", None)),
        Just(("GET", "/v1/models", None)),
        Just(("GET", "/v1/status", None)),
        Just(("GET", "/metrics", None)),
        Just(("GET", "/readyz", None)),
    ];
    (route, headers(), body()).prop_map(|((method, path, content_type), (accept, auth), body)| {
        Case {
            method,
            path,
            content_type,
            accept,
            auth,
            body,
        }
    })
}

fn case() -> impl Strategy<Value = Case> {
    prop_oneof![3 => routed_case(), 1 => random_case()]
}

#[test]
fn no_request_takes_the_server_down_and_every_error_is_json() {
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .unwrap();
    let server = runtime.block_on(support::start(ServerConfig {
        max_body_bytes: 256 * 1024,
        request_timeout: std::time::Duration::from_secs(5),
        ..ServerConfig::default()
    }));
    let addr = server.addr;
    let cases: u32 = std::env::var("GROUNDNAV_ABUSE_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(2000);
    let mut runner = TestRunner::new(Config {
        cases,
        failure_persistence: None,
        ..Config::default()
    });
    let statuses = std::sync::Mutex::new(std::collections::BTreeMap::<u16, u32>::new());
    runner
        .run(&case(), |c| {
            let r = runtime.block_on(async {
                let mut headers = Vec::new();
                if let Some(t) = c.content_type {
                    headers.push(("Content-Type", t));
                }
                if let Some(a) = c.accept {
                    headers.push(("Accept", a));
                }
                if let Some(a) = c.auth {
                    headers.push(("Authorization", a));
                }
                request(addr, c.method, c.path, &headers, &c.body).await
            });
            *statuses.lock().unwrap().entry(r.status).or_default() += 1;
            prop_assert!((100..600).contains(&r.status), "status {}", r.status);
            if r.status >= 400 {
                let v: serde_json::Value = serde_json::from_slice(&r.body).map_err(|e| {
                    TestCaseError::fail(format!(
                        "{} {} -> {}: not JSON ({e}): {:?}",
                        c.method,
                        c.path,
                        r.status,
                        String::from_utf8_lossy(&r.body)
                    ))
                })?;
                prop_assert!(
                    v["error"]["code"].as_str().is_some_and(|s| !s.is_empty()),
                    "{} {} -> {}: {v}",
                    c.method,
                    c.path,
                    r.status
                );
                prop_assert!(v["error"]["message"].is_string(), "{v}");
            }
            let health = runtime.block_on(request(addr, "GET", "/healthz", &[], b""));
            prop_assert_eq!(health.status, 200);
            Ok(())
        })
        .unwrap();
    // The cases reached the routes' own checks, not only the router's 404/405.
    let statuses = statuses.into_inner().unwrap();
    let handled: u32 = statuses
        .iter()
        .filter(|(s, _)| ![404, 405].contains(*s))
        .map(|(_, n)| n)
        .sum();
    assert!(handled > cases / 10, "{statuses:?}");
    eprintln!("statuses over {cases} cases: {statuses:?}");
    runtime.block_on(server.stop());
}
