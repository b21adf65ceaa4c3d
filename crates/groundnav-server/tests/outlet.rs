//! A session's frames out of the server: `serve --record DIR` (each session to its own MCAP
//! file, finished on the session's close, the directory kept under its bound) and the
//! Foxglove live view (a client speaking the Foxglove WebSocket protocol sees the session's
//! channels and gets its messages), both while a simulated car drives.

mod support;

use futures_util::{SinkExt, StreamExt};
use groundnav_protocol::Command;
use groundnav_record::topics;
use groundnav_server::ServerConfig;
use groundnav_server::outlet::record::RecordConfig;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Duration;
use support::car::{Encoding, SimCar};
use support::start;
use tokio_tungstenite::tungstenite::Message;
use tokio_tungstenite::tungstenite::client::IntoClientRequest;

/// The `.mcap` files of `dir`, sorted by name.
fn mcap_files(dir: &Path) -> Vec<PathBuf> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "mcap"))
        .collect();
    files.sort();
    files
}

/// A car drives `frames` frames on a server recording to `config`, says bye, and the
/// server stops gracefully; returns the commands the car got.
async fn record_a_drive(
    config: RecordConfig,
    car_id: &str,
    frames: usize,
) -> BTreeMap<u64, Command> {
    let server = start(ServerConfig {
        record: Some(config),
        ..ServerConfig::default()
    })
    .await;
    let mut car = SimCar::start(server.addr, None, car_id, (320, 240), Encoding::Jpeg).await;
    for _ in 0..frames {
        car.drive().await;
    }
    let commands = car.commands.clone();
    car.bye().await;
    let counters = server.state.metrics.outlet().clone();
    // The graceful stop waits for the session to close and its recording to be finished.
    server.stop().await;
    assert_eq!(counters.recorded_frames(), frames as u64);
    assert_eq!(counters.dropped(), 0);
    commands
}

/// Six frames recorded: one file named after the car, finished with its summary, with one
/// message per frame on every per-frame topic (the simulator's true pose aside), for the
/// official reader; the commands recorded are the ones the car got, and the session message
/// names the server, the session and the models.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_served_session_is_recorded_with_the_commands_the_car_got() {
    let dir = tempfile::tempdir().unwrap();
    let rec = dir.path().join("rec");
    let commands = record_a_drive(RecordConfig::new(&rec), "rec-car", 6).await;
    let files = mcap_files(&rec);
    assert_eq!(files.len(), 1, "{files:?}");
    let name = files[0].file_name().unwrap().to_string_lossy().to_string();
    assert!(name.contains("-rec-car-"), "{name}");

    let bytes = std::fs::read(&files[0]).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().expect("a summary");
    let stats = summary.stats.expect("statistics");
    let mut per_topic = BTreeMap::<String, u64>::new();
    for (id, ch) in &summary.channels {
        per_topic.insert(ch.topic.clone(), stats.channel_message_counts[id]);
    }
    for (topic, schema, _) in topics::TOPICS {
        let expected = match topic {
            topics::SESSION => 1,
            topics::TRUE_POSE => 0,
            _ => 6,
        };
        assert_eq!(
            per_topic.get(topic).copied().unwrap_or(0),
            expected,
            "{topic}"
        );
        if expected > 0 {
            let ch = summary
                .channels
                .values()
                .find(|c| c.topic == topic)
                .unwrap();
            assert_eq!(ch.schema.as_ref().unwrap().name, schema, "{topic}");
        }
    }

    let recording = groundnav_record::read_files(&files).unwrap();
    assert!(recording.cut_off.is_empty(), "{:?}", recording.cut_off);
    assert_eq!(recording.session.source, "serve");
    assert!(recording.session.session_id.is_some());
    assert!(recording.session.models_version.is_some());
    assert_eq!(recording.session.hello.car_id, "rec-car");
    assert_eq!(recording.frames.len(), 6);
    for f in &recording.frames {
        let told = Command {
            map: None,
            ..commands[&f.header.seq].clone()
        };
        assert_eq!(f.command.as_ref(), Some(&told), "seq {}", f.header.seq);
        assert!(f.mask_png.is_some(), "seq {}", f.header.seq);
        assert_eq!(&f.image[..2], b"\xff\xd8", "the JPEG as sent");
    }
}

/// Two old recordings of 1 MB beside a bound of 1.5 MB: when the next session opens its file,
/// the oldest goes and the other stays (with the new one the directory is within the bound).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_total_bound_removes_the_oldest_recording_first() {
    let dir = tempfile::tempdir().unwrap();
    let old: Vec<PathBuf> = ["a-old.mcap", "b-newer.mcap"]
        .iter()
        .enumerate()
        .map(|(i, name)| {
            let p = dir.path().join(name);
            std::fs::write(&p, vec![0u8; 1_000_000]).unwrap();
            let t = std::time::UNIX_EPOCH + Duration::from_secs(1_000_000 + i as u64);
            std::fs::File::options()
                .write(true)
                .open(&p)
                .unwrap()
                .set_modified(t)
                .unwrap();
            p
        })
        .collect();
    let config = RecordConfig {
        max_total_bytes: 1_500_000,
        ..RecordConfig::new(dir.path())
    };
    record_a_drive(config, "bounded-car", 3).await;
    assert!(!old[0].exists(), "the oldest recording is removed");
    assert!(old[1].exists(), "the newer one is kept");
    let files = mcap_files(dir.path());
    assert_eq!(files.len(), 2, "{files:?}");
    let new = files.iter().find(|f| **f != old[1]).unwrap();
    let len = std::fs::metadata(new).unwrap().len();
    assert!(len > 0 && len < 500_000, "the new recording: {len} bytes");
}

/// The next binary message of a Foxglove client, or a text message's JSON.
enum FoxMessage {
    Json(serde_json::Value),
    Binary(Vec<u8>),
}

async fn next_fox(ws: &mut support::car::Ws) -> FoxMessage {
    loop {
        let msg = tokio::time::timeout(Duration::from_secs(30), ws.next())
            .await
            .expect("a Foxglove message in time")
            .expect("the connection open")
            .expect("a message");
        match msg {
            Message::Text(t) => return FoxMessage::Json(serde_json::from_str(t.as_str()).unwrap()),
            Message::Binary(b) => return FoxMessage::Binary(b.to_vec()),
            _ => {}
        }
    }
}

/// A client connects with the protocol's subprotocol while a car drives (the older name
/// `foxglove.websocket.v1` alone is refused with 400): the server names
/// itself, advertises the car's channels (`/CAR/...` with Foxglove's schema names), and
/// after a subscription sends the camera's frames as `foxglove.CompressedImage` messages
/// (binary opcode 1: subscription id, log time, the protobuf) holding the very JPEG the car
/// sent, and the commands as the JSON the car got.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_foxglove_client_sees_the_cars_channels_and_frames() {
    use foxglove::Decode;
    let server = start(ServerConfig::default()).await;
    let port = server
        .state
        .outlets
        .start_live("127.0.0.1", 0)
        .await
        .unwrap();
    let mut car = SimCar::start(server.addr, None, "fox-car", (320, 240), Encoding::Jpeg).await;

    // The crate speaks `foxglove.sdk.v1` (and v1.1); the protocol's older name alone is refused.
    let mut old = format!("ws://127.0.0.1:{port}")
        .into_client_request()
        .unwrap();
    old.headers_mut().insert(
        "sec-websocket-protocol",
        "foxglove.websocket.v1".parse().unwrap(),
    );
    match tokio_tungstenite::connect_async(old).await {
        Err(tokio_tungstenite::tungstenite::Error::Http(r)) => assert_eq!(r.status(), 400),
        other => panic!("foxglove.websocket.v1 alone: {:?}", other.map(|_| ())),
    }
    let mut req = format!("ws://127.0.0.1:{port}")
        .into_client_request()
        .unwrap();
    req.headers_mut()
        .insert("sec-websocket-protocol", "foxglove.sdk.v1".parse().unwrap());
    let (mut fox, resp) = tokio_tungstenite::connect_async(req)
        .await
        .expect("upgrade");
    assert_eq!(
        resp.headers().get("sec-websocket-protocol").unwrap(),
        "foxglove.sdk.v1"
    );
    let mut channels = BTreeMap::<String, (u64, String, String)>::new();
    while channels.len() < 10 {
        let FoxMessage::Json(m) = next_fox(&mut fox).await else {
            panic!("a binary message before any subscription");
        };
        match m["op"].as_str() {
            Some("serverInfo") => assert!(m["name"].as_str().unwrap().starts_with("groundnav")),
            Some("advertise") => {
                for c in m["channels"].as_array().unwrap() {
                    channels.insert(
                        c["topic"].as_str().unwrap().to_string(),
                        (
                            c["id"].as_u64().unwrap(),
                            c["schemaName"].as_str().unwrap().to_string(),
                            c["encoding"].as_str().unwrap().to_string(),
                        ),
                    );
                }
            }
            _ => {}
        }
    }
    for (topic, schema, encoding) in topics::TOPICS {
        let live = channels.get(&format!("/fox-car{topic}"));
        if topic == topics::SESSION || topic == topics::TRUE_POSE {
            assert!(live.is_none(), "{topic}");
            continue;
        }
        let (_, s, e) = live.unwrap_or_else(|| panic!("{topic} advertised: {channels:?}"));
        assert_eq!((s.as_str(), e.as_str()), (schema, encoding), "{topic}");
    }
    let camera = channels["/fox-car/camera/image"].0;
    let command = channels["/fox-car/command"].0;
    let subscribe = serde_json::json!({
        "op": "subscribe",
        "subscriptions": [{"id": 1, "channelId": camera}, {"id": 2, "channelId": command}],
    });
    fox.send(Message::text(subscribe.to_string()))
        .await
        .unwrap();
    // The server takes the subscription on its own task: drive until a frame comes back.
    let mut images = BTreeMap::new();
    let (mut image_seen, mut command_seen) = (None, None);
    for _ in 0..20 {
        let image = car.image();
        let c = car.send(&image).await;
        images.insert(c.seq, (image, c));
        let got = tokio::time::timeout(Duration::from_secs(2), next_fox(&mut fox)).await;
        if let Ok(FoxMessage::Binary(b)) = got {
            assert_eq!(b[0], 1, "opcode: message data");
            let sub = u32::from_le_bytes(b[1..5].try_into().unwrap());
            let payload = b[13..].to_vec();
            match sub {
                1 => image_seen = Some(payload),
                2 => command_seen = Some(payload),
                other => panic!("subscription {other}"),
            }
        }
        // Both may have come with one frame: read whatever else is there.
        while let Ok(FoxMessage::Binary(b)) =
            tokio::time::timeout(Duration::from_millis(300), next_fox(&mut fox)).await
        {
            match u32::from_le_bytes(b[1..5].try_into().unwrap()) {
                1 => image_seen = Some(b[13..].to_vec()),
                _ => command_seen = Some(b[13..].to_vec()),
            }
        }
        if image_seen.is_some() && command_seen.is_some() {
            break;
        }
    }
    let image = image_seen.expect("a camera message");
    let msg = foxglove::messages::CompressedImage::decode(image.as_slice()).unwrap();
    assert_eq!(msg.format, "jpeg");
    assert_eq!(msg.frame_id, topics::FRAME_OPTICAL);
    assert!(
        images.values().any(|(sent, _)| *sent == msg.data.to_vec()),
        "the JPEG the car sent"
    );
    let c: Command = serde_json::from_slice(&command_seen.expect("a command message")).unwrap();
    let told = Command {
        map: None,
        ..images[&c.seq].1.clone()
    };
    assert_eq!(c, told);
    car.bye().await;
    server.stop().await;
}
