//! The service's limits against the real server: stream sessions bounded (`max_sessions`,
//! refused with 503 `too_many_sessions` before the upgrade) and closed when idle, 405 in the
//! JSON error shape with `Allow`, the admin token of the reload route, and the `Bearer`
//! scheme matched case-insensitively.

mod support;

use futures_util::{SinkExt, StreamExt};
use groundnav_protocol::{ClientMessage, FrameHeader, Pose, ServerMessage, encode_frame};
use groundnav_server::ServerConfig;
use std::net::SocketAddr;
use std::time::Duration;
use support::{request, start};
use tokio::net::TcpStream;
use tokio_tungstenite::tungstenite::protocol::frame::coding::CloseCode;
use tokio_tungstenite::tungstenite::{Error as WsError, Message};
use tokio_tungstenite::{MaybeTlsStream, WebSocketStream, connect_async};

type Ws = WebSocketStream<MaybeTlsStream<TcpStream>>;

/// A frame: a flat grey 64x48 PNG at the start, tagged `seq`.
fn frame(seq: u64) -> Vec<u8> {
    let img = image::RgbImage::from_pixel(64, 48, image::Rgb([120, 110, 100]));
    let mut png = Vec::new();
    image::DynamicImage::ImageRgb8(img)
        .write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
        .unwrap();
    let header = FrameHeader {
        seq,
        pose: Pose {
            x_m: 0.4,
            y_m: 0.4,
            yaw_rad: 0.7,
        },
        captured_ms: None,
        camera_pan_rad: None,
        pose_source: None,
    };
    encode_frame(&header, &png)
}

/// Opens an upgrade; the HTTP response when the server refuses it.
async fn connect(addr: SocketAddr) -> Result<Ws, WsError> {
    connect_async(format!("ws://{addr}/v1/stream"))
        .await
        .map(|(ws, _)| ws)
}

/// The next server message that is not a ping: `Ok(text message)` or `Err(close frame)`.
async fn next(ws: &mut Ws) -> Result<ServerMessage, Option<(CloseCode, String)>> {
    loop {
        let msg = tokio::time::timeout(Duration::from_secs(20), ws.next())
            .await
            .expect("a server message in time");
        match msg {
            Some(Ok(Message::Text(t))) => return Ok(serde_json::from_str(t.as_str()).unwrap()),
            Some(Ok(Message::Close(c))) => {
                return Err(c.map(|c| (c.code, c.reason.to_string())));
            }
            None | Some(Err(_)) => return Err(None),
            Some(Ok(_)) => {}
        }
    }
}

/// An upgraded session that sent its hello and got `ready`.
async fn open(addr: SocketAddr) -> Ws {
    let mut ws = connect(addr).await.expect("the upgrade is admitted");
    let hello = serde_json::to_string(&ClientMessage::Hello(Box::new(support::small_hello(
        "limits-car",
    ))))
    .unwrap();
    ws.send(Message::text(hello)).await.unwrap();
    match next(&mut ws).await {
        Ok(ServerMessage::Ready { .. }) => ws,
        other => panic!("expected ready, got {other:?}"),
    }
}

/// Sends frame `seq` and waits for the answer tagged with it (a command, or an error naming
/// the seq: either way the session served the frame).
async fn answers_frame(ws: &mut Ws, seq: u64) {
    ws.send(Message::binary(frame(seq))).await.unwrap();
    match next(ws).await {
        Ok(ServerMessage::Command(c)) => assert_eq!(c.seq, seq),
        Ok(ServerMessage::Error { seq: s, .. }) => assert_eq!(s, Some(seq)),
        other => panic!("expected an answer to frame {seq}, got {other:?}"),
    }
}

/// Waits until `open_sessions` reads `n` (sessions end asynchronously after a close).
async fn wait_sessions(server: &support::Server, n: usize) {
    for _ in 0..200 {
        if server.state.sessions.open() == n && server.state.metrics.sessions() == n as i64 {
            return;
        }
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
    panic!(
        "sessions: {} open, gauge {}; expected {n}",
        server.state.sessions.open(),
        server.state.metrics.sessions()
    );
}

/// An upgrade that the server must refuse: its error.
async fn refused(addr: SocketAddr) -> WsError {
    match connect(addr).await {
        Ok(_) => panic!("the upgrade was admitted"),
        Err(e) => e,
    }
}

/// The HTTP response of a refused upgrade.
fn refusal(e: WsError) -> (u16, Option<String>, serde_json::Value) {
    match e {
        WsError::Http(resp) => {
            let status = resp.status().as_u16();
            let retry = resp
                .headers()
                .get("retry-after")
                .map(|v| v.to_str().unwrap().to_string());
            let body = resp.body().clone().unwrap_or_default();
            let json = serde_json::from_slice(&body)
                .unwrap_or_else(|e| panic!("not JSON ({e}): {}", String::from_utf8_lossy(&body)));
            (status, retry, json)
        }
        other => panic!("expected an HTTP refusal, got {other}"),
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_stream_beyond_max_sessions_gets_503_and_the_open_ones_go_on() {
    let server = start(ServerConfig {
        max_sessions: 2,
        ..ServerConfig::default()
    })
    .await;
    let mut first = open(server.addr).await;
    let mut second = open(server.addr).await;
    wait_sessions(&server, 2).await;

    let (status, retry, body) = refusal(refused(server.addr).await);
    assert_eq!(status, 503);
    assert_eq!(retry.as_deref(), Some("5"));
    assert_eq!(body["error"]["code"], "too_many_sessions");
    assert!(
        body["error"]["message"].as_str().unwrap().contains('2'),
        "{body}"
    );
    // The refusal took no slot and ended neither open session: both still serve frames.
    assert_eq!(server.state.sessions.open(), 2);
    answers_frame(&mut first, 1).await;
    answers_frame(&mut second, 1).await;

    // One closes: a new session is admitted, and the limit holds again after it.
    first.close(None).await.unwrap();
    drop(first);
    wait_sessions(&server, 1).await;
    let mut third = open(server.addr).await;
    answers_frame(&mut third, 1).await;
    let (status, _, body) = refusal(refused(server.addr).await);
    assert_eq!(
        (status, body["error"]["code"].as_str()),
        (503, Some("too_many_sessions"))
    );

    let text = server.state.metrics.render();
    assert!(
        text.contains("groundnav_stream_sessions_refused_total 2"),
        "{text}"
    );
    assert!(text.contains("groundnav_stream_sessions 2"), "{text}");
    drop((second, third));
    server.stop().await;
}

/// Eight upgrades at once against a limit of two: exactly two are admitted (the count and the
/// admission are one atomic step).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn concurrent_upgrades_admit_exactly_max_sessions() {
    let server = start(ServerConfig {
        max_sessions: 2,
        ..ServerConfig::default()
    })
    .await;
    let addr = server.addr;
    let attempts: Vec<_> = (0..8)
        .map(|_| tokio::spawn(async move { connect(addr).await }))
        .collect();
    let mut admitted = Vec::new();
    let mut refused = 0;
    for a in attempts {
        match a.await.unwrap() {
            Ok(ws) => admitted.push(ws),
            Err(e) => {
                assert_eq!(refusal(e).0, 503);
                refused += 1;
            }
        }
    }
    assert_eq!((admitted.len(), refused), (2, 6));
    assert_eq!(server.state.sessions.open(), 2);
    drop(admitted);
    wait_sessions(&server, 0).await;
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_idle_session_is_closed_with_a_reason_and_frames_keep_it_open() {
    let server = start(ServerConfig {
        session_idle_timeout: Duration::from_millis(400),
        ..ServerConfig::default()
    })
    .await;
    // Frames every 100 ms (unreadable ones, answered with bad_frame) keep the session open
    // well past the timeout.
    let mut busy = open(server.addr).await;
    let started = std::time::Instant::now();
    for _ in 0..10 {
        busy.send(Message::binary(b"not a frame".to_vec()))
            .await
            .unwrap();
        match next(&mut busy).await {
            Ok(ServerMessage::Error { code, .. }) => assert_eq!(code, "bad_frame"),
            other => panic!("expected bad_frame while frames come, got {other:?}"),
        }
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    assert!(started.elapsed() > Duration::from_millis(1000));
    // Then no frame: closed with 1000 and the reason, after the timeout and not long after.
    let quiet = std::time::Instant::now();
    match next(&mut busy).await {
        Err(Some((code, reason))) => {
            assert_eq!(code, CloseCode::Normal);
            assert!(reason.contains("idle"), "{reason}");
            assert!(reason.contains("0.4 s"), "{reason}");
        }
        other => panic!("expected an idle close, got {other:?}"),
    }
    let waited = quiet.elapsed();
    assert!(
        waited >= Duration::from_millis(250) && waited < Duration::from_secs(3),
        "closed after {waited:?}"
    );
    wait_sessions(&server, 0).await;
    assert!(
        server
            .state
            .metrics
            .render()
            .contains("groundnav_stream_sessions_idle_closed_total 1")
    );
    server.stop().await;
}

fn error_code(r: &support::Resp) -> String {
    r.json()["error"]["code"].as_str().unwrap_or("").to_string()
}

#[tokio::test]
async fn a_wrong_method_is_a_json_405_with_allow() {
    let server = start(ServerConfig::default()).await;
    for (method, path, allow) in [
        ("BREW", "/v1/segment", "POST"),
        ("GET", "/v1/segment", "POST"),
        ("POST", "/healthz", "GET,HEAD"),
        ("PUT", "/metrics", "GET,HEAD"),
        ("DELETE", "/v1/models/reload", "POST"),
        ("POST", "/v1/stream", "GET,HEAD"),
        ("PATCH", "/v1/plan", "POST"),
    ] {
        let r = request(server.addr, method, path, &[], b"").await;
        assert_eq!(r.status, 405, "{method} {path}");
        assert_eq!(error_code(&r), "method_not_allowed", "{method} {path}");
        assert!(
            r.json()["error"]["message"]
                .as_str()
                .unwrap()
                .contains(method),
            "{method} {path}"
        );
        assert_eq!(r.header("allow"), Some(allow), "{method} {path}");
        assert!(
            r.header("content-type")
                .unwrap()
                .starts_with("application/json")
        );
    }
    // An unknown path is still a 404, whatever the method.
    let r = request(server.addr, "BREW", "/nowhere", &[], b"").await;
    assert_eq!((r.status, error_code(&r).as_str()), (404, "not_found"));
    server.stop().await;
}

#[tokio::test]
async fn the_admin_token_guards_reload_and_the_ordinary_token_is_not_enough() {
    let server = start(ServerConfig {
        token: Some("ordinary".into()),
        admin_token: Some("admin-only".into()),
        ..ServerConfig::default()
    })
    .await;
    let reload = |auth: &'static str| async move {
        let headers: Vec<(&str, &str)> = if auth.is_empty() {
            vec![]
        } else {
            vec![("Authorization", auth)]
        };
        request(server.addr, "POST", "/v1/models/reload", &headers, b"").await
    };
    for auth in [
        "",
        "Bearer ordinary",
        "Bearer admin-onl",
        "Bearer admin-only!",
    ] {
        let r = reload(auth).await;
        assert_eq!(
            (r.status, error_code(&r).as_str()),
            (401, "unauthorized"),
            "{auth:?}"
        );
        assert!(
            r.json()["error"]["message"]
                .as_str()
                .unwrap()
                .contains("admin token")
        );
    }
    let r = reload("Bearer admin-only").await;
    assert_eq!(r.status, 200);
    assert_eq!(r.json()["reloaded"], true);
    // The admin token opens only the admin route; the others take the ordinary one.
    let status = |auth: &'static str| async move {
        request(
            server.addr,
            "GET",
            "/v1/status",
            &[("Authorization", auth)],
            b"",
        )
        .await
        .status
    };
    assert_eq!(status("Bearer admin-only").await, 401);
    assert_eq!(status("Bearer ordinary").await, 200);
    server.stop().await;

    // An admin token alone: reload needs it, the rest of /v1 is open as without tokens.
    let server = start(ServerConfig {
        admin_token: Some("admin-only".into()),
        ..ServerConfig::default()
    })
    .await;
    let r = request(server.addr, "POST", "/v1/models/reload", &[], b"").await;
    assert_eq!((r.status, error_code(&r).as_str()), (401, "unauthorized"));
    let r = request(
        server.addr,
        "POST",
        "/v1/models/reload",
        &[("Authorization", "Bearer admin-only")],
        b"",
    )
    .await;
    assert_eq!(r.status, 200);
    assert_eq!(
        request(server.addr, "GET", "/v1/status", &[], b"")
            .await
            .status,
        200
    );
    server.stop().await;
}

#[tokio::test]
async fn the_bearer_scheme_is_case_insensitive_and_nothing_else_passes() {
    let server = start(ServerConfig {
        token: Some("s3cret".into()),
        ..ServerConfig::default()
    })
    .await;
    for (auth, want) in [
        ("Bearer s3cret", 200),
        ("bearer s3cret", 200),
        ("BEARER s3cret", 200),
        ("  Bearer   s3cret ", 200),
        ("Basic s3cret", 401),
        ("Bearers3cret", 401),
        ("s3cret", 401),
        ("Bearer S3CRET", 401),
        ("Bearer s3cre", 401),
        ("Bearer ", 401),
    ] {
        let r = request(
            server.addr,
            "GET",
            "/v1/status",
            &[("Authorization", auth)],
            b"",
        )
        .await;
        assert_eq!(r.status, want, "{auth:?}");
    }
    server.stop().await;
}

#[test]
fn token_matches_only_the_same_token() {
    use groundnav_server::token_matches;
    assert!(token_matches("s3cret", "s3cret"));
    assert!(!token_matches("s3cre", "s3cret"));
    assert!(!token_matches("s3cret0", "s3cret"));
    assert!(!token_matches("", "s3cret"));
    assert!(!token_matches("S3CRET", "s3cret"));
    // A token longer than a digest still compares in full.
    let long = "x".repeat(100);
    assert!(token_matches(&long, &long));
    assert!(!token_matches(&long, &"x".repeat(99)));
}
