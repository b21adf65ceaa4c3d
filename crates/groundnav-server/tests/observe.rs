//! The observation tap against the real server: `GET /v1/sessions` lists a simulated car's
//! session; an observer of `GET /v1/observe/{session}` gets the session's description, then
//! observations whose commands are the ones the car got, with the frame, the floor mask, the
//! boundary, the plan, the map and the stage times; the token (first message or header); and
//! an observer that reads nothing does not hold the car up.

mod support;

use futures_util::{SinkExt, StreamExt};
use groundnav_protocol::Command;
use groundnav_server::ServerConfig;
use std::time::Duration;
use support::car::{Encoding, SimCar, Ws, connect, next_json};
use support::{request, start};
use tokio_tungstenite::tungstenite::Message;
use tokio_tungstenite::tungstenite::protocol::frame::coding::CloseCode;

const TOKEN: &str = "obs-t0ken";

/// The next `observation` message.
async fn observation(ws: &mut Ws) -> serde_json::Value {
    loop {
        let msg = next_json(ws).await.expect("an observation");
        if msg["type"] == "observation" {
            return msg;
        }
        assert_ne!(msg["type"], "ended", "the session ended early: {msg}");
    }
}

/// `GET /v1/sessions` with the token.
async fn list_sessions(a: std::net::SocketAddr) -> serde_json::Value {
    let auth = ("Authorization", "Bearer obs-t0ken");
    request(a, "GET", "/v1/sessions", &[auth], b"").await.json()
}

fn decode_b64(s: &serde_json::Value) -> Vec<u8> {
    use base64::Engine;
    base64::engine::general_purpose::STANDARD
        .decode(s.as_str().expect("base64 text"))
        .expect("valid base64")
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_observer_sees_what_the_car_was_told() {
    let server = start(ServerConfig {
        token: Some(TOKEN.into()),
        ..ServerConfig::default()
    })
    .await;
    let a = server.addr;
    let mut car = SimCar::start(a, Some(TOKEN), "watched-car", (320, 240), Encoding::Jpeg).await;
    car.drive().await;

    // The session is listed, with its car and frames.
    let auth = ("Authorization", "Bearer t0ken-wrong");
    assert_eq!(
        request(a, "GET", "/v1/sessions", &[auth], b"").await.status,
        401
    );
    let list = list_sessions(a).await;
    let sessions = list["sessions"].as_array().unwrap();
    assert_eq!(sessions.len(), 1, "{list}");
    assert_eq!(sessions[0]["car_id"], "watched-car");
    assert_eq!(sessions[0]["session"], car.session.as_str());
    assert_eq!(sessions[0]["frames"], 1);
    assert_eq!(sessions[0]["observers"], 0);

    // A browser cannot send the header: the token comes as the first message.
    let mut obs = connect(a, &format!("/v1/observe/{}", car.session), None).await;
    obs.send(Message::text(format!(r#"{{"token": "{TOKEN}"}}"#)))
        .await
        .unwrap();
    let hello = next_json(&mut obs).await.expect("the session message");
    assert_eq!(hello["type"], "session", "{hello}");
    assert_eq!(hello["car_id"], "watched-car");
    assert_eq!(hello["mission"], "<> g1 && [] !obs");
    assert!(
        hello["regions"]["g1"]["max_x_m"].as_f64().is_some(),
        "{hello}"
    );
    assert!(hello["cell_m"].as_f64().unwrap() > 0.0);

    // Twelve frames more: the tenth answered frame carries the map.
    for _ in 0..12 {
        car.drive().await;
    }
    let last = *car.commands.keys().last().unwrap();
    let (mut seen, mut with_mask, mut with_map, mut with_plan) = (0, 0, 0, 0);
    loop {
        let o = observation(&mut obs).await;
        let seq = o["seq"].as_u64().unwrap();
        let told = Command {
            map: None,
            ..car.commands[&seq].clone()
        };
        let got: Command = serde_json::from_value(o["command"].clone()).unwrap();
        assert_eq!(got, told, "observation {seq}");
        assert_eq!(o["latency_ms"]["frame"].as_f64().unwrap(), told.server_ms);
        assert!(
            o["latency_ms"]["segment"].as_f64().unwrap() > 0.0,
            "{}",
            o["latency_ms"]
        );
        let frame = image::load_from_memory(&decode_b64(&o["frame"]["data_base64"])).unwrap();
        assert_eq!((frame.width(), frame.height()), (320, 240));
        assert_eq!(o["frame"]["media_type"], "image/jpeg");
        if o["mask"].is_object() {
            with_mask += 1;
            let mask = image::load_from_memory(&decode_b64(&o["mask"]["png_base64"])).unwrap();
            assert_eq!((mask.width(), mask.height()), (320, 240));
            let alpha: Vec<u8> = mask.to_luma_alpha8().pixels().map(|p| p[1]).collect();
            let floor = alpha.iter().filter(|&&v| v == 255).count();
            assert!(
                floor > 0 && floor < alpha.len(),
                "a floor and something else"
            );
            assert_eq!(o["mask"]["boundary_rows"].as_array().unwrap().len(), 320);
        }
        if let Some(map) = o.get("map") {
            with_map += 1;
            let rows = map["rows"].as_array().unwrap();
            assert_eq!(rows.len(), map["height"].as_u64().unwrap() as usize);
            assert!(
                rows.iter().any(|r| r.as_str().unwrap().contains('.')),
                "free cells"
            );
        }
        if !o["plan_m"].as_array().unwrap().is_empty() {
            with_plan += 1;
        }
        assert!(!o["trail_m"].as_array().unwrap().is_empty());
        seen += 1;
        if seq == last {
            break;
        }
    }
    assert!(
        seen >= 1 && with_mask >= 1,
        "{seen} observations, {with_mask} with a mask"
    );
    assert!(with_map >= 1, "the map reached the observer");
    assert!(with_plan >= 1, "a plan reached the observer");

    // Listed with its observer; when the car leaves, the observer is told and closed.
    let list = list_sessions(a).await;
    assert_eq!(list["sessions"][0]["observers"], 1, "{list}");
    assert_eq!(list["sessions"][0]["frames"], 13);
    car.bye().await;
    loop {
        match next_json(&mut obs).await {
            Some(m) if m["type"] == "ended" => break,
            Some(_) => continue,
            None => panic!("closed without `ended`"),
        }
    }
    let list = list_sessions(a).await;
    assert_eq!(list["sessions"].as_array().unwrap().len(), 0, "{list}");
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn observers_need_the_token_and_a_session_in_service() {
    let server = start(ServerConfig {
        token: Some(TOKEN.into()),
        ..ServerConfig::default()
    })
    .await;
    let a = server.addr;
    let car = SimCar::start(a, Some(TOKEN), "guarded-car", (160, 120), Encoding::Jpeg).await;
    let path = format!("/v1/observe/{}", car.session);

    // A wrong first message: an `unauthorized` error, then close 1008.
    let mut obs = connect(a, &path, None).await;
    obs.send(Message::text(r#"{"token": "guess"}"#))
        .await
        .unwrap();
    let refusal = next_json(&mut obs).await.expect("a refusal");
    assert_eq!(refusal["type"], "error");
    assert_eq!(refusal["code"], "unauthorized");
    let close = loop {
        match tokio::time::timeout(Duration::from_secs(10), obs.next())
            .await
            .unwrap()
        {
            Some(Ok(Message::Close(frame))) => break frame,
            Some(Ok(_)) => continue,
            other => panic!("expected a close frame, got {other:?}"),
        }
    };
    assert_eq!(close.map(|f| f.code), Some(CloseCode::Policy));

    // The header works for clients that can send it; a wrong one is refused before the upgrade.
    let upgrade = |auth: Option<&'static str>| {
        let mut headers = vec![
            ("Connection", "Upgrade"),
            ("Upgrade", "websocket"),
            ("Sec-WebSocket-Version", "13"),
            ("Sec-WebSocket-Key", "dGhlIHNhbXBsZSBub25jZQ=="),
        ];
        headers.extend(auth.map(|v| ("Authorization", v)));
        headers
    };
    let wrong = request(a, "GET", &path, &upgrade(Some("Bearer guess")), b"").await;
    assert_eq!(wrong.status, 401);
    assert_eq!(wrong.json()["error"]["code"], "unauthorized");
    let mut obs = connect(a, &path, Some(TOKEN)).await;
    assert_eq!(next_json(&mut obs).await.unwrap()["type"], "session");

    // Eight observers at most: the ninth is refused before the upgrade, with Retry-After.
    let mut more = Vec::new();
    for _ in 1..groundnav_server::observe::socket::MAX_OBSERVERS {
        let mut o = connect(a, &path, Some(TOKEN)).await;
        assert_eq!(next_json(&mut o).await.unwrap()["type"], "session");
        more.push(o);
    }
    let refused = request(a, "GET", &path, &upgrade(Some("Bearer obs-t0ken")), b"").await;
    assert_eq!(refused.status, 503);
    assert_eq!(refused.json()["error"]["code"], "too_many_observers");
    assert!(refused.header("retry-after").is_some());
    drop(more);

    // An unknown session is a 404 before any upgrade; a plain GET is not an upgrade.
    let unknown = request(a, "GET", "/v1/observe/nope", &upgrade(None), b"").await;
    assert_eq!(unknown.status, 404);
    assert_eq!(unknown.json()["error"]["code"], "unknown_session");
    let plain = request(a, "GET", &path, &[], b"").await;
    assert_eq!(plain.json()["error"]["code"], "not_a_websocket_upgrade");
    car.bye().await;
    server.stop().await;
}

/// An observer that reads nothing while the car sends 20 PNG frames of 640 x 480 (each
/// observation several hundred kB, far more than the sockets' buffers hold): every frame is
/// answered; when the observer starts reading it gets fewer observations than frames and the
/// last is the newest frame's. A tap that waited for its observer would stall the car once the
/// buffers were full.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_observer_that_reads_nothing_does_not_hold_the_car_up() {
    let server = start(ServerConfig::default()).await;
    let a = server.addr;
    let mut car = SimCar::start(a, None, "busy-car", (640, 480), Encoding::Png).await;
    let image = car.image();
    assert!(
        image.len() > 200_000,
        "a PNG frame of {} bytes",
        image.len()
    );
    let mut obs = connect(a, &format!("/v1/observe/{}", car.session), None).await;
    assert_eq!(next_json(&mut obs).await.unwrap()["type"], "session");
    let frames = 20;
    let started = std::time::Instant::now();
    for _ in 0..frames {
        car.send(&image).await;
    }
    // Beyond the server's SEND_TIMEOUT (30 s) a stuck observer is let go; stay well within it.
    assert!(
        started.elapsed().as_secs() < 25,
        "the frames took {:?}",
        started.elapsed()
    );
    assert_eq!(car.commands.len(), frames as usize);
    let (mut received, mut last) = (0, 0);
    while last < frames {
        let o = observation(&mut obs).await;
        last = o["seq"].as_u64().unwrap();
        let got: Command = serde_json::from_value(o["command"].clone()).unwrap();
        assert_eq!(got.steering_rad, car.commands[&last].steering_rad);
        received += 1;
    }
    assert_eq!(last, frames);
    eprintln!("the observer got {received} observations of {frames} frames");
    assert!(
        received < frames,
        "{received} observations of {frames} frames: none skipped"
    );
    car.bye().await;
    server.stop().await;
}
