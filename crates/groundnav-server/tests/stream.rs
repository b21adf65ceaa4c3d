//! `GET /v1/stream` against the real server: hello and ready, simulator frames answered with
//! commands tagged with their `seq`, stale frames dropped in a burst, bad input answered
//! without ending the session, the token on the upgrade, and draining.

mod support;

use futures_util::SinkExt;
use groundnav_core::camera::{CameraPose, Intrinsics};
use groundnav_nav::camera_spec;
use groundnav_protocol::{
    ClientMessage, Command, FrameHeader, Hello, MissionSpec, PROTOCOL_VERSION, Pose, ServerMessage,
    decode_frame, encode_frame,
};
use groundnav_server::ServerConfig;
use groundnav_sim::{RenderParams, Simulator};
use std::collections::BTreeMap;
use std::net::SocketAddr;
use std::sync::OnceLock;
use std::time::Duration;
use support::car::rect;
use tokio::net::TcpStream;
use tokio_tungstenite::tungstenite::Message;
use tokio_tungstenite::tungstenite::client::IntoClientRequest;
use tokio_tungstenite::{MaybeTlsStream, WebSocketStream, connect_async};

type Ws = WebSocketStream<MaybeTlsStream<TcpStream>>;

/// A simulator room, a free camera pose in it, and two JPEG frames: at the pose and 5 cm on.
struct Scene {
    cam: CameraPose,
    extent: [f64; 2],
    k: Intrinsics,
    jpegs: [Vec<u8>; 2],
}

fn scene() -> &'static Scene {
    static SCENE: OnceLock<Scene> = OnceLock::new();
    SCENE.get_or_init(|| {
        let seed = 3;
        let sim = Simulator::new(seed);
        let map = sim.occupancy_map();
        let mut rng = groundnav_sim::rng::Rng::derive(seed, 0xCA3E);
        let cam = groundnav_sim::scene::place_camera(&mut rng, &sim.room, &map);
        let k = Intrinsics::raspberry_pi_640x480();
        let opts = RenderParams::default();
        let mut moved = cam;
        moved.pose.x += 0.05 * cam.pose.yaw.cos();
        moved.pose.y += 0.05 * cam.pose.yaw.sin();
        let jpeg = |c: &CameraPose| {
            let frame = sim.render(c, &k, &opts);
            let mut out = std::io::Cursor::new(Vec::new());
            image::DynamicImage::ImageRgb8(frame.rgb)
                .write_to(&mut out, image::ImageFormat::Jpeg)
                .unwrap();
            out.into_inner()
        };
        Scene {
            cam,
            extent: [sim.room.extent[0] as f64, sim.room.extent[1] as f64],
            jpegs: [jpeg(&cam), jpeg(&moved)],
            k,
        }
    })
}

/// The seed mission in the scene's room: `s` around the camera, goals in three corners.
fn hello(formula: &str) -> Hello {
    let s = scene();
    let [w, d] = s.extent;
    let (x, y) = (s.cam.pose.x, s.cam.pose.y);
    let mut regions = BTreeMap::new();
    regions.insert("s".to_string(), support::car::start_region([x, y], [w, d]));
    regions.insert("g1".into(), rect(0.3, 0.3, 0.8, 0.8));
    regions.insert("g2".into(), rect(w - 0.8, 0.3, w - 0.3, 0.8));
    regions.insert("g3".into(), rect(w - 0.8, d - 0.8, w - 0.3, d - 0.3));
    Hello {
        protocol: PROTOCOL_VERSION,
        car_id: "sim-car".into(),
        camera: camera_spec(&s.k, &s.cam.mount, None),
        mission: MissionSpec {
            formula: formula.into(),
            regions,
            area: rect(0.0, 0.0, w, d),
            cell_m: None,
        },
        vehicle: None,
    }
}

const SEED_MISSION: &str = "[]<> s && <> g1 && <> g2 && <> g3 && [] !obs";

async fn connect(addr: SocketAddr, token: Option<&str>) -> Result<Ws, String> {
    let mut req = format!("ws://{addr}/v1/stream")
        .into_client_request()
        .map_err(|e| e.to_string())?;
    if let Some(t) = token {
        req.headers_mut()
            .insert("authorization", format!("Bearer {t}").parse().unwrap());
    }
    connect_async(req)
        .await
        .map(|(ws, _)| ws)
        .map_err(|e| e.to_string())
}

async fn send_json(ws: &mut Ws, msg: &ClientMessage) {
    ws.send(Message::text(serde_json::to_string(msg).unwrap()))
        .await
        .unwrap();
}

/// The next server message (text), or `None` when the server closed.
async fn next(ws: &mut Ws) -> Option<ServerMessage> {
    support::car::next_json(ws)
        .await
        .map(|v| serde_json::from_value(v).unwrap())
}

async fn open(addr: SocketAddr) -> Ws {
    let mut ws = connect(addr, None).await.unwrap();
    send_json(
        &mut ws,
        &ClientMessage::Hello(Box::new(hello(SEED_MISSION))),
    )
    .await;
    match next(&mut ws).await {
        Some(ServerMessage::Ready {
            protocol,
            models_version,
            session,
        }) => {
            assert_eq!(protocol, PROTOCOL_VERSION);
            assert_eq!(models_version.len(), 16);
            assert!(!session.is_empty());
        }
        other => panic!("expected ready, got {other:?}"),
    }
    ws
}

fn frame(seq: u64, which: usize) -> Vec<u8> {
    let s = scene();
    let mut p = s.cam.pose;
    if which == 1 {
        p.x += 0.05 * p.yaw.cos();
        p.y += 0.05 * p.yaw.sin();
    }
    let header = FrameHeader {
        seq,
        pose: Pose {
            x_m: p.x,
            y_m: p.y,
            yaw_rad: p.yaw,
        },
        captured_ms: Some(1000 + seq),
        camera_pan_rad: None,
        pose_source: None,
    };
    encode_frame(&header, &s.jpegs[which])
}

/// [`frame`] with a pose source.
fn frame_from(seq: u64, which: usize, source: Option<groundnav_protocol::PoseSource>) -> Vec<u8> {
    let bytes = frame(seq, which);
    let (mut header, image) = groundnav_protocol::decode_frame(&bytes).unwrap();
    header.pose_source = source;
    encode_frame(&header, image)
}

/// A car that says nothing of its pose's source (an older client) gets commands without the
/// session's estimate; one whose pose is dead-reckoned from commands gets the estimate and a
/// quality in every command, the first estimate its own first pose (the start).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn commands_carry_the_sessions_pose_only_for_fused_sources() {
    use groundnav_protocol::PoseSource;
    scene();
    let server = support::start(ServerConfig::default()).await;
    let mut old = open(server.addr).await;
    for (seq, which) in [(1u64, 0usize), (2, 1)] {
        old.send(Message::binary(frame(seq, which))).await.unwrap();
        let c = command(&mut old).await;
        assert_eq!((c.pose_estimate, c.pose_quality), (None, None));
    }
    let mut fused = open(server.addr).await;
    let start = groundnav_protocol::decode_frame(&frame(1, 0))
        .unwrap()
        .0
        .pose;
    for (seq, which) in [(1u64, 0usize), (2, 1)] {
        let bytes = frame_from(seq, which, Some(PoseSource::Commands));
        fused.send(Message::binary(bytes)).await.unwrap();
        let c = command(&mut fused).await;
        let pose = c.pose_estimate.expect("an estimate");
        let quality = c.pose_quality.expect("a quality");
        assert!((0.0..=1.0).contains(&quality), "{quality}");
        if seq == 1 {
            assert_eq!(pose, start);
        } else {
            let moved = (pose.x_m - start.x_m).hypot(pose.y_m - start.y_m);
            assert!(
                moved < 0.5,
                "a frame's step is believed at most 0.5 m: {moved}"
            );
        }
    }
}

async fn command(ws: &mut Ws) -> Command {
    match next(ws).await {
        Some(ServerMessage::Command(c)) => c,
        other => panic!("expected a command, got {other:?}"),
    }
}

fn metric(text: &str, name: &str) -> f64 {
    text.lines()
        .find_map(|l| l.strip_prefix(name).and_then(|r| r.trim().parse().ok()))
        .unwrap_or_else(|| panic!("no {name} in\n{text}"))
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn frames_are_answered_with_commands_and_a_burst_keeps_the_newest() {
    scene();
    let server = support::start(ServerConfig::default()).await;
    let mut ws = open(server.addr).await;
    assert_eq!(
        metric(&server.state.metrics.render(), "groundnav_stream_sessions"),
        1.0
    );
    // One frame at a time: each command answers its frame.
    for (seq, which) in [(1u64, 0usize), (2, 1)] {
        ws.send(Message::binary(frame(seq, which))).await.unwrap();
        let c = command(&mut ws).await;
        assert_eq!(c.seq, seq);
        assert_eq!(c.captured_ms, Some(1000 + seq));
        assert!(
            c.steering_rad.is_finite() && c.steering_rad.abs() <= 0.53,
            "{c:?}"
        );
        assert!(c.speed_m_s.is_finite() && c.speed_m_s >= 0.0);
        assert!(c.server_ms > 0.0 && c.server_ms.is_finite());
        assert_eq!(c.frames_dropped, 0);
        assert!(c.plan_version >= 1 || c.stop, "{c:?}");
        assert_eq!(
            c.goals_reached,
            vec!["s".to_string()],
            "the car starts in s"
        );
        println!(
            "seq {seq}: server {:.1} ms, steering {:.3} rad, speed {} m/s, {}",
            c.server_ms, c.steering_rad, c.speed_m_s, c.reason
        );
    }
    // A burst of six frames sent without waiting: the first is processed, the ones that
    // arrive while it is are overwritten by newer ones, the newest is answered last.
    for seq in 10..16u64 {
        ws.send(Message::binary(frame(seq, (seq % 2) as usize)))
            .await
            .unwrap();
    }
    let mut answered = Vec::new();
    let last = loop {
        let c = command(&mut ws).await;
        answered.push(c.seq);
        if c.seq == 15 {
            break c;
        }
    };
    assert!(answered.len() < 6, "answered {answered:?}");
    assert!(answered.windows(2).all(|w| w[0] < w[1]), "{answered:?}");
    assert_eq!(last.frames_dropped, 6 - answered.len() as u64);
    let text = server.state.metrics.render();
    assert_eq!(
        metric(&text, "groundnav_stream_frames_dropped_total"),
        last.frames_dropped as f64
    );
    // Nothing in this open room needed the map forgotten, nor came too close to anything,
    // and the whole mission could be planned.
    assert_eq!(metric(&text, "groundnav_stream_map_clears_total"), 0.0);
    assert_eq!(metric(&text, "groundnav_stream_contact_cells_total"), 0.0);
    assert_eq!(metric(&text, "groundnav_stream_partial_plans_total"), 0.0);
    assert_eq!(metric(&text, "groundnav_stream_approach_plans_total"), 0.0);
    for stage in ["decode", "segment", "map", "plan", "control", "frame"] {
        let line = format!("groundnav_stage_duration_seconds_count{{stage=\"stream_{stage}\"}}");
        let n = metric(&text, &line);
        assert!(n >= 1.0, "{stage}");
        let sum = metric(
            &text,
            &format!("groundnav_stage_duration_seconds_sum{{stage=\"stream_{stage}\"}}"),
        );
        println!("stream_{stage}: {n} frames, mean {:.1} ms", 1e3 * sum / n);
    }
    // Bye ends the session; the gauge goes back to 0.
    send_json(&mut ws, &ClientMessage::Bye).await;
    assert!(next(&mut ws).await.is_none());
    wait_for_sessions(&server, 0.0).await;
    assert_eq!(
        support::request(server.addr, "GET", "/healthz", &[], b"")
            .await
            .status,
        200
    );
    server.stop().await;
}

async fn wait_for_sessions(server: &support::Server, n: f64) {
    for _ in 0..200 {
        if metric(&server.state.metrics.render(), "groundnav_stream_sessions") == n {
            return;
        }
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
    panic!("the sessions gauge never came back to {n}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn bad_frames_are_answered_and_the_session_goes_on() {
    scene();
    let server = support::start(ServerConfig::default()).await;
    let mut ws = open(server.addr).await;
    // Garbage: no header, so no seq.
    ws.send(Message::binary(b"not a frame at all".to_vec()))
        .await
        .unwrap();
    match next(&mut ws).await {
        Some(ServerMessage::Error { code, seq, .. }) => {
            assert_eq!((code.as_str(), seq), ("bad_frame", None));
        }
        other => panic!("{other:?}"),
    }
    // A good header with bytes that are not an image: an error naming the frame.
    let header = FrameHeader {
        seq: 5,
        pose: Pose {
            x_m: 1.0,
            y_m: 1.0,
            yaw_rad: 0.0,
        },
        captured_ms: None,
        camera_pan_rad: None,
        pose_source: None,
    };
    ws.send(Message::binary(encode_frame(&header, b"\xff\xd8garbage")))
        .await
        .unwrap();
    match next(&mut ws).await {
        Some(ServerMessage::Error { code, seq, .. }) => {
            assert_eq!((code.as_str(), seq), ("bad_frame", Some(5)));
        }
        other => panic!("{other:?}"),
    }
    // A seq that does not increase is refused.
    ws.send(Message::binary(frame(5, 0))).await.unwrap();
    match next(&mut ws).await {
        Some(ServerMessage::Error { code, seq, .. }) => {
            assert_eq!((code.as_str(), seq), ("stale_seq", Some(5)));
        }
        other => panic!("{other:?}"),
    }
    // A camera pan either way from a car whose hello declared a fixed camera (JSON has no
    // non-finite numbers: serde writes them as null, which reads as no pan).
    for (seq, pan) in [(6, 0.2), (7, -0.3)] {
        let header = FrameHeader {
            camera_pan_rad: Some(pan),
            ..decode_frame(&frame(seq, 0)).unwrap().0
        };
        let image = &scene().jpegs[0];
        ws.send(Message::binary(encode_frame(&header, image)))
            .await
            .unwrap();
        match next(&mut ws).await {
            Some(ServerMessage::Error {
                code,
                seq: got,
                message,
            }) => {
                assert_eq!((code.as_str(), got), ("bad_frame", Some(seq)));
                assert!(message.contains("camera_pan_rad"), "{message}");
            }
            other => panic!("{other:?}"),
        }
    }
    // The session still answers a good frame, and a fixed camera gets no pan.
    ws.send(Message::binary(frame(8, 0))).await.unwrap();
    let c = command(&mut ws).await;
    assert_eq!(c.seq, 8);
    assert_eq!(c.camera_pan_rad, None);
    // An abrupt disconnect (no close) still brings the gauge back.
    drop(ws);
    wait_for_sessions(&server, 0.0).await;
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn bad_hellos_are_refused_with_a_code_and_closed() {
    let server = support::start(ServerConfig::default()).await;
    for (formula, code) in [
        ("<> g1 &&", "invalid_formula"),
        ("<> kitchen", "unknown_region"),
        ("<> g1 && [] !g1", "unsatisfiable_mission"),
    ] {
        let mut ws = connect(server.addr, None).await.unwrap();
        send_json(&mut ws, &ClientMessage::Hello(Box::new(hello(formula)))).await;
        match next(&mut ws).await {
            Some(ServerMessage::Error { code: got, seq, .. }) => {
                assert_eq!((got.as_str(), seq), (code, None));
            }
            other => panic!("{formula}: {other:?}"),
        }
        assert!(next(&mut ws).await.is_none(), "closed after the error");
    }
    // A frame before any hello.
    let mut ws = connect(server.addr, None).await.unwrap();
    ws.send(Message::binary(vec![1, 2, 3])).await.unwrap();
    assert!(matches!(
        next(&mut ws).await,
        Some(ServerMessage::Error { code, .. }) if code == "bad_hello"
    ));
    assert!(next(&mut ws).await.is_none());
    wait_for_sessions(&server, 0.0).await;
    assert_eq!(
        support::request(server.addr, "GET", "/healthz", &[], b"")
            .await
            .status,
        200
    );
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_token_is_required_on_the_upgrade() {
    let server = support::start(ServerConfig {
        token: Some("s3cret".into()),
        ..ServerConfig::default()
    })
    .await;
    let refused = connect(server.addr, None).await.err().unwrap();
    assert!(refused.contains("401"), "{refused}");
    let wrong = connect(server.addr, Some("nope")).await.err().unwrap();
    assert!(wrong.contains("401"), "{wrong}");
    let mut ws = connect(server.addr, Some("s3cret")).await.unwrap();
    send_json(
        &mut ws,
        &ClientMessage::Hello(Box::new(hello(SEED_MISSION))),
    )
    .await;
    assert!(matches!(
        next(&mut ws).await,
        Some(ServerMessage::Ready { .. })
    ));
    // Draining closes the open session, and the server stops without waiting for the client.
    server.stop().await;
    assert!(
        next(&mut ws).await.is_none(),
        "closed by the draining server"
    );
}

/// A car that keeps sending the same view: the first command carries the session's map, of
/// the hello's area; later maps come only when the map changed (each differs from the one
/// before it) and never closer than 3 answered frames apart.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_map_rides_on_the_first_command_then_only_when_it_changed() {
    scene();
    let server = support::start(ServerConfig::default()).await;
    let mut ws = open(server.addr).await;
    let mut maps = Vec::new();
    for seq in 1..=24u64 {
        ws.send(Message::binary(frame(seq, 0))).await.unwrap();
        let c = command(&mut ws).await;
        assert_eq!(c.seq, seq);
        if let Some(m) = c.map {
            maps.push((seq, m));
        }
    }
    let (first, map) = &maps[0];
    assert_eq!(*first, 1, "the first command carries the map");
    let [w, d] = scene().extent;
    let cell = map.resolution_m;
    assert_eq!(map.rows.len(), map.height);
    assert!(map.rows.iter().all(|r| r.chars().count() == map.width));
    assert!(
        (map.width as f64 * cell - w).abs() <= cell + 1e-9,
        "{} cells",
        map.width
    );
    assert!(
        (map.height as f64 * cell - d).abs() <= cell + 1e-9,
        "{} cells",
        map.height
    );
    assert!(
        map.rows.iter().any(|r| r.contains('.')),
        "the first frame saw floor"
    );
    for pair in maps.windows(2) {
        let ((a, ma), (b, mb)) = (&pair[0], &pair[1]);
        assert!(b - a >= 3, "maps at {a} and {b}");
        assert_ne!(ma, mb, "the map at {b} is the one sent at {a}");
    }
    assert!(maps.len() <= 24 / 3, "{} maps", maps.len());
    // The session's memory is in the metrics: at least its map's per-cell buffers (5 bytes a
    // cell) and its planner's (12 bytes per product node), and nothing once it has closed.
    let cells = (map.width * map.height) as f64;
    let held = metric(
        &server.state.metrics.render(),
        "groundnav_stream_session_memory_bytes",
    );
    assert!(
        held >= cells * (5.0 + 12.0),
        "{held} bytes for {cells} cells"
    );
    send_json(&mut ws, &ClientMessage::Bye).await;
    assert!(next(&mut ws).await.is_none());
    wait_for_sessions(&server, 0.0).await;
    for _ in 0..200 {
        if server.state.metrics.session_memory() == 0 {
            break;
        }
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
    assert_eq!(server.state.metrics.session_memory(), 0);
    server.stop().await;
}
