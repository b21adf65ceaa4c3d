//! The real server on 127.0.0.1 with an ephemeral port, spoken to over raw HTTP/1.1.

mod support;

use groundnav_server::ServerConfig;
use support::{request, start};

#[tokio::test]
async fn probes_answer_and_unknown_routes_are_json_404() {
    let server = start(ServerConfig::default()).await;
    let r = request(server.addr, "GET", "/healthz", &[], b"").await;
    assert_eq!(r.status, 200);
    assert_eq!(r.json()["status"], "ok");
    let r = request(server.addr, "GET", "/readyz", &[], b"").await;
    assert_eq!(
        (r.status, r.json()["status"].as_str()),
        (200, Some("ready"))
    );
    let r = request(server.addr, "GET", "/nope", &[], b"").await;
    assert_eq!(r.status, 404);
    assert_eq!(r.json()["error"]["code"], "not_found");
    server.stop().await;
}

#[tokio::test]
async fn token_is_required_on_v1_only_when_configured() {
    let open = start(ServerConfig::default()).await;
    assert_eq!(
        request(open.addr, "GET", "/v1/status", &[], b"")
            .await
            .status,
        200
    );
    open.stop().await;

    let config = ServerConfig {
        token: Some("s3cret".into()),
        ..ServerConfig::default()
    };
    let closed = start(config).await;
    let r = request(closed.addr, "GET", "/v1/status", &[], b"").await;
    assert_eq!(r.status, 401);
    assert_eq!(r.json()["error"]["code"], "unauthorized");
    assert!(
        !String::from_utf8_lossy(&r.body).contains("s3cret"),
        "the token must not be echoed"
    );
    let r = request(
        closed.addr,
        "GET",
        "/v1/status",
        &[("Authorization", "Bearer wrong!")],
        b"",
    )
    .await;
    assert_eq!(r.status, 401);
    let r = request(
        closed.addr,
        "GET",
        "/v1/status",
        &[("Authorization", "Bearer s3cret")],
        b"",
    )
    .await;
    assert_eq!(r.status, 200);
    // Probes and metrics stay open for the orchestrator.
    assert_eq!(
        request(closed.addr, "GET", "/healthz", &[], b"")
            .await
            .status,
        200
    );
    assert_eq!(
        request(closed.addr, "GET", "/metrics", &[], b"")
            .await
            .status,
        200
    );
    closed.stop().await;
}

#[tokio::test]
async fn metrics_count_requests_by_route_and_status() {
    let server = start(ServerConfig::default()).await;
    for _ in 0..3 {
        request(server.addr, "GET", "/healthz", &[], b"").await;
    }
    request(server.addr, "GET", "/missing", &[], b"").await;
    let r = request(server.addr, "GET", "/metrics", &[], b"").await;
    assert_eq!(r.status, 200);
    assert!(r.header("content-type").unwrap().starts_with("text/plain"));
    let text = String::from_utf8(r.body).unwrap();
    assert!(
        text.contains(
            "groundnav_requests_total{method=\"GET\",route=\"/healthz\",status=\"200\"} 3"
        ),
        "{text}"
    );
    assert!(
        text.contains(
            "groundnav_requests_total{method=\"GET\",route=\"unmatched\",status=\"404\"} 1"
        ),
        "{text}"
    );
    assert!(
        text.contains(
            "groundnav_request_duration_seconds_count{route=\"/healthz\",status=\"200\"} 3"
        )
    );
    assert!(
        text.contains("groundnav_requests_in_flight 1"),
        "the /metrics request itself is in flight"
    );
    server.stop().await;
}

#[tokio::test]
async fn cors_is_off_unless_configured() {
    let off = start(ServerConfig::default()).await;
    let r = request(
        off.addr,
        "GET",
        "/healthz",
        &[("Origin", "http://ui.example")],
        b"",
    )
    .await;
    assert!(r.header("access-control-allow-origin").is_none());
    off.stop().await;
    let on = start(ServerConfig {
        cors_origins: vec!["http://ui.example".into()],
        ..ServerConfig::default()
    })
    .await;
    let r = request(
        on.addr,
        "GET",
        "/healthz",
        &[("Origin", "http://ui.example")],
        b"",
    )
    .await;
    assert_eq!(
        r.header("access-control-allow-origin"),
        Some("http://ui.example")
    );
    let r = request(
        on.addr,
        "GET",
        "/healthz",
        &[("Origin", "http://evil.example")],
        b"",
    )
    .await;
    assert!(r.header("access-control-allow-origin").is_none());
    on.stop().await;
}

fn seed_scenario() -> String {
    support::SEED_SCENARIO.to_string()
}

const JSON: (&str, &str) = ("Content-Type", "application/json");

#[tokio::test]
async fn plan_of_the_seed_scenario_visits_every_goal_and_returns() {
    let server = start(ServerConfig::default()).await;
    let r = request(
        server.addr,
        "POST",
        "/v1/plan",
        &[JSON],
        seed_scenario().as_bytes(),
    )
    .await;
    assert_eq!(r.status, 200, "{}", String::from_utf8_lossy(&r.body));
    let v = r.json();
    let visited: Vec<&str> = v["report"]["regions_visited"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_str().unwrap())
        .collect();
    for goal in ["g1", "g2", "g3", "s"] {
        assert!(visited.contains(&goal), "{goal} not visited: {visited:?}");
    }
    assert_eq!(v["report"]["collisions"], 0);
    assert!(!v["path"]["cycle"].as_array().unwrap().is_empty());
    assert!(v["controls"].as_array().unwrap().len() > 10);
    assert!(v["automaton"].is_object());
    // Stage timings reach the metrics.
    let m =
        String::from_utf8(request(server.addr, "GET", "/metrics", &[], b"").await.body).unwrap();
    assert!(
        m.contains("groundnav_stage_duration_seconds_count{stage=\"plan_search\"} 1"),
        "{m}"
    );
    server.stop().await;
}

#[tokio::test]
async fn plan_rejects_bad_input_with_the_right_status_and_code() {
    let server = start(ServerConfig {
        max_body_bytes: 1024 * 1024,
        ..ServerConfig::default()
    })
    .await;
    let a = server.addr;
    let seed = seed_scenario();
    let with_formula = |f: &str| {
        let mut v: serde_json::Value = serde_json::from_str(&seed).unwrap();
        v["formula"] = serde_json::Value::String(f.into());
        v.to_string()
    };
    // (headers, body, expected status, error code, a word of the message)
    type Case<'a> = (Vec<(&'a str, &'a str)>, Vec<u8>, u16, &'a str, &'a str);
    let cases: Vec<Case> = vec![
        (vec![("Content-Type", "text/plain")], seed.clone().into_bytes(), 415, "unsupported_media_type", "application/json"),
        (vec![], seed.clone().into_bytes(), 415, "unsupported_media_type", "nothing"),
        (vec![JSON], Vec::new(), 400, "empty_body", "empty"),
        (vec![JSON], b"{\"formula\": ".to_vec(), 400, "malformed_json", "not valid JSON"),
        (vec![JSON], with_formula("[]<> s && <> (g1 &&").into_bytes(), 422, "invalid_formula", "column"),
        (vec![JSON], with_formula("<> kitchen").into_bytes(), 422, "unknown_region", "kitchen"),
        (vec![JSON], with_formula("<> g1 && [] !g1").into_bytes(), 422, "unsatisfiable_mission", "cannot hold"),
        (vec![JSON], br#"{"formula": "<> a", "grid": {"width": 5, "height": 5}}"#.to_vec(), 422, "invalid_scenario", "start"),
        (
            vec![JSON],
            br#"{"formula": "<> a", "grid": {"width": 5, "height": 5}, "start": {"x": 1, "y": 1, "heading_rad": 0}, "regions": {"a": {"mask": "/etc/passwd"}}}"#.to_vec(),
            422,
            "invalid_scenario",
            "regions.a.mask",
        ),
        (vec![JSON], vec![b' '; 2 * 1024 * 1024], 413, "payload_too_large", "limit"),
    ];
    for (headers, body, status, code, needle) in cases {
        let r = request(a, "POST", "/v1/plan", &headers, &body).await;
        assert_eq!(
            r.status,
            status,
            "{code}: {}",
            String::from_utf8_lossy(&r.body)
        );
        let v = r.json();
        assert_eq!(v["error"]["code"], code);
        let msg = v["error"]["message"].as_str().unwrap();
        assert!(msg.contains(needle), "{code}: {msg:?} lacks {needle:?}");
    }
    // The server is still well after all that.
    assert_eq!(
        request(a, "POST", "/v1/plan", &[JSON], seed.as_bytes())
            .await
            .status,
        200
    );
    server.stop().await;
}

/// Issue #29's attack: a 443-byte scenario whose grid is 5000 x 5000 cells. Before cost
/// admission the planner allocated without bound and a 3 GB container died; now it is refused
/// from the declared size, at once, naming the limit and the value, and the server answers on.
#[tokio::test]
async fn plans_larger_than_the_limits_are_refused_before_any_work() {
    let server = start(ServerConfig::default()).await;
    let a = server.addr;
    let mut huge: serde_json::Value = serde_json::from_str(&seed_scenario()).unwrap();
    huge["grid"] = serde_json::json!({"width": 5000, "height": 5000});
    huge.as_object_mut().unwrap().remove("about");
    let body = huge.to_string();
    assert!(body.len() < 600, "{} bytes", body.len());
    let t = std::time::Instant::now();
    let r = request(a, "POST", "/v1/plan", &[JSON], body.as_bytes()).await;
    assert!(
        t.elapsed() < std::time::Duration::from_secs(1),
        "{:?}",
        t.elapsed()
    );
    assert_eq!(r.status, 422, "{}", String::from_utf8_lossy(&r.body));
    let v = r.json();
    assert_eq!(v["error"]["code"], "too_large");
    let msg = v["error"]["message"].as_str().unwrap();
    assert!(msg.contains("25000000") && msg.contains("1000000"), "{msg}");
    // A map that declares a huge size with a few bytes of rows is refused the same way.
    let map = br#"{"scenario": {"formula": "<> a", "start": {"x": 1, "y": 1, "heading_rad": 0}, "regions": {"a": {"rect": [0, 0, 1, 1]}}}, "map": {"width": 100000, "height": 100000, "resolution_m": 0.05, "origin_m": [0, 0], "rows": []}}"#;
    let r = request(a, "POST", "/v1/plan", &[JSON], map).await;
    assert_eq!(r.status, 422, "{}", String::from_utf8_lossy(&r.body));
    assert_eq!(r.json()["error"]["code"], "too_large");
    // Within the cells' limit, the product with the automaton's states is the bound: six
    // goals need 2^6 = 64 states (the avoidance family's minimum), over 1000 x 1000 cells.
    let mut wide: serde_json::Value = serde_json::from_str(&seed_scenario()).unwrap();
    wide["grid"] = serde_json::json!({"width": 1000, "height": 1000});
    let goals = ["s", "g1", "g2", "g3", "h1", "h2"];
    let regions = wide["regions"].as_object_mut().unwrap();
    regions.insert("h1".into(), serde_json::json!({"rect": [60, 5, 4, 4]}));
    regions.insert("h2".into(), serde_json::json!({"rect": [70, 5, 4, 4]}));
    wide["formula"] = goals
        .iter()
        .map(|g| format!("<> {g}"))
        .collect::<Vec<_>>()
        .join(" && ")
        .into();
    let r = request(a, "POST", "/v1/plan", &[JSON], wide.to_string().as_bytes()).await;
    assert_eq!(r.status, 422, "{}", String::from_utf8_lossy(&r.body));
    let v = r.json();
    assert_eq!(v["error"]["code"], "too_large");
    let msg = v["error"]["message"].as_str().unwrap();
    assert!(
        msg.contains("product nodes") && msg.contains("16000000"),
        "{msg}"
    );
    // The server answers after each.
    assert_eq!(request(a, "GET", "/healthz", &[], b"").await.status, 200);
    assert_eq!(
        request(a, "POST", "/v1/plan", &[JSON], seed_scenario().as_bytes())
            .await
            .status,
        200
    );
    server.stop().await;
}

#[tokio::test]
async fn a_burst_is_shed_with_503_and_retry_after() {
    let config = ServerConfig {
        workers: 1,
        queue: 0,
        ..ServerConfig::default()
    };
    let server = start(config).await;
    // A large all-free grid with far goals: each plan takes long enough for a burst to overlap.
    let big = r#"{"formula": "[]<> a && <> b && <> c", "grid": {"width": 1000, "height": 1000},
        "regions": {"a": {"rect": [0, 0, 3, 3]}, "b": {"rect": [990, 990, 5, 5]}, "c": {"rect": [990, 0, 5, 5]}},
        "start": {"x": 1, "y": 1, "heading_rad": 0.0}}"#;
    let mut tasks = Vec::new();
    for _ in 0..8 {
        let addr = server.addr;
        tasks.push(tokio::spawn(async move {
            request(addr, "POST", "/v1/plan", &[JSON], big.as_bytes()).await
        }));
    }
    let mut statuses = Vec::new();
    for t in tasks {
        let r = t.await.unwrap();
        if r.status == 503 {
            assert_eq!(r.header("retry-after"), Some("1"));
            assert_eq!(r.json()["error"]["code"], "overloaded");
        }
        statuses.push(r.status);
    }
    assert!(statuses.contains(&200), "{statuses:?}");
    assert!(statuses.contains(&503), "{statuses:?}");
    assert!(
        statuses.iter().all(|s| *s == 200 || *s == 503),
        "{statuses:?}"
    );
    server.stop().await;
}

/// A plan that outlives its request's deadline is answered 503 `timeout`, and its job stops
/// at the deadline instead of running to the end: the search counts the stop in
/// `groundnav_jobs_stopped_at_deadline_total`, and the one worker takes the next request.
#[tokio::test]
async fn a_timed_out_plan_stops_its_search_and_frees_the_worker() {
    let config = ServerConfig {
        workers: 1,
        queue: 0,
        request_timeout: std::time::Duration::from_millis(30),
        ..ServerConfig::default()
    };
    let server = start(config).await;
    // A large all-free grid with far goals: the search alone takes far longer than 30 ms.
    let big = r#"{"formula": "[]<> a && <> b && <> c", "grid": {"width": 1000, "height": 1000},
        "regions": {"a": {"rect": [0, 0, 3, 3]}, "b": {"rect": [990, 990, 5, 5]}, "c": {"rect": [990, 0, 5, 5]}},
        "start": {"x": 1, "y": 1, "heading_rad": 0.0}}"#;
    let r = request(server.addr, "POST", "/v1/plan", &[JSON], big.as_bytes()).await;
    assert_eq!(r.status, 503, "{}", String::from_utf8_lossy(&r.body));
    assert_eq!(r.json()["error"]["code"], "timeout");
    let stopped = || {
        server
            .state
            .metrics
            .render()
            .lines()
            .find_map(|l| {
                l.strip_prefix("groundnav_jobs_stopped_at_deadline_total ")
                    .and_then(|v| v.trim().parse::<f64>().ok())
            })
            .unwrap_or(-1.0)
    };
    let mut waited = 0;
    while stopped() != 1.0 && waited < 600 {
        tokio::time::sleep(std::time::Duration::from_millis(50)).await;
        waited += 1;
    }
    assert_eq!(stopped(), 1.0, "the job never saw its deadline");
    while server.state.pool.running() > 0 && waited < 600 {
        tokio::time::sleep(std::time::Duration::from_millis(50)).await;
        waited += 1;
    }
    assert_eq!(server.state.pool.running(), 0);
    assert_eq!(
        request(server.addr, "GET", "/healthz", &[], b"")
            .await
            .status,
        200
    );
    server.stop().await;
}
