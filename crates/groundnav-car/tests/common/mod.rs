//! Test doubles of the car's session tests: frame sources, a shared log, the hello, and a
//! small fake `/v1/stream` server.
// Each test binary uses a part of them.
#![allow(dead_code)]

use futures_util::{SinkExt, StreamExt};
use groundnav_car::{Frame, FrameSource, SessionConfig, SourceError};
use groundnav_protocol::{
    CameraSpec, ClientMessage, Command, FrameHeader, Hello, MissionSpec, PROTOCOL_VERSION, Pose,
    Rect, ServerMessage, decode_frame,
};
use serde_json::Value;
use std::collections::BTreeMap;
use std::io::Write;
use std::net::SocketAddr;
use std::sync::{Arc, Mutex};
use std::time::Duration;
use tokio::net::TcpListener;
use tokio::sync::Notify;
use tokio_tungstenite::tungstenite::Message;
use tokio_tungstenite::tungstenite::handshake::server::{ErrorResponse, Request, Response};
use tokio_tungstenite::tungstenite::http::StatusCode;

pub const TOKEN: &str = "s3cret";

// ---------------------------------------------------------------- test doubles

/// Frames with pose x = 0.5 m per frame (frame n at x = n/2), tiny fake PNG bytes; endless
/// or `limit` frames.
pub struct CountingSource {
    pub n: u64,
    pub limit: Option<u64>,
}
impl CountingSource {
    pub fn endless() -> Box<Self> {
        Box::new(CountingSource { n: 0, limit: None })
    }
    pub fn finite(limit: u64) -> Box<Self> {
        Box::new(CountingSource {
            n: 0,
            limit: Some(limit),
        })
    }
}
impl FrameSource for CountingSource {
    fn next_frame(&mut self) -> Result<Option<Frame>, SourceError> {
        if self.limit.is_some_and(|l| self.n >= l) {
            return Ok(None);
        }
        self.n += 1;
        Ok(Some(Frame {
            image: b"\x89PNG fake".to_vec(),
            pose: Pose {
                x_m: self.n as f64 * 0.5,
                y_m: 0.0,
                yaw_rad: 0.0,
            },
            captured_ms: self.n * 100,
            camera_pan_rad: None,
        }))
    }
}

/// A live camera: no poses of its own (every frame says the start, (1, 2) heading 0).
pub struct LiveCamera {
    pub left: u64,
}
impl FrameSource for LiveCamera {
    fn next_frame(&mut self) -> Result<Option<Frame>, SourceError> {
        if self.left == 0 {
            return Ok(None);
        }
        self.left -= 1;
        Ok(Some(Frame {
            image: b"\x89PNG fake".to_vec(),
            pose: Pose {
                x_m: 1.0,
                y_m: 2.0,
                yaw_rad: 0.0,
            },
            captured_ms: 0,
            camera_pan_rad: None,
        }))
    }
    fn has_own_poses(&self) -> bool {
        false
    }
}

#[derive(Clone, Default)]
pub struct SharedLog(pub Arc<Mutex<Vec<u8>>>);
impl Write for SharedLog {
    fn write(&mut self, b: &[u8]) -> std::io::Result<usize> {
        self.0.lock().unwrap().extend_from_slice(b);
        Ok(b.len())
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}
impl SharedLog {
    pub fn lines(&self) -> Vec<Value> {
        let text = String::from_utf8(self.0.lock().unwrap().clone()).unwrap();
        text.lines()
            .map(|l| serde_json::from_str(l).unwrap())
            .collect()
    }
}

pub fn hello() -> Hello {
    let r = Rect {
        min_x_m: 0.0,
        min_y_m: 0.0,
        max_x_m: 4.0,
        max_y_m: 3.0,
    };
    Hello {
        protocol: PROTOCOL_VERSION,
        car_id: "car-7".into(),
        camera: CameraSpec {
            width: 640,
            height: 480,
            fx: 532.0,
            fy: 532.0,
            cx: 320.0,
            cy: 240.0,
            height_m: 0.1,
            pitch_rad: 0.1,
            max_pan_rad: None,
            distortion: None,
        },
        mission: MissionSpec {
            formula: "<>g1".into(),
            regions: BTreeMap::from([("g1".to_string(), r)]),
            area: r,
            cell_m: None,
        },
        vehicle: None,
    }
}

/// A command answering frame `seq` (built from JSON, so optional fields the protocol may gain
/// keep their defaults).
pub fn command(seq: u64) -> ServerMessage {
    command_panned(seq, None)
}

/// [`command`] with a camera pan, radians.
pub fn command_panned(seq: u64, pan: Option<f64>) -> ServerMessage {
    let c: Command = serde_json::from_value(serde_json::json!({
        "seq": seq, "steering_rad": seq as f64 * 0.01, "speed_m_s": 0.3, "stop": false,
        "reason": "tracking", "goals_reached": [], "plan_version": 1, "frames_dropped": 0,
        "server_ms": 1.0, "camera_pan_rad": pan
    }))
    .unwrap();
    ServerMessage::Command(c)
}

// ---------------------------------------------------------------- the fake server

/// How the fake server treats one connection.
#[derive(Clone, Copy)]
pub enum Behaviour {
    /// Answer every frame.
    Answer,
    /// Answer this many frames, then read on without answering.
    GoSilentAfter(u64),
    /// Answer this many frames, then drop the connection.
    DropAfter(u64),
    /// Answer the hello with an error.
    RejectHello,
    /// Answer every frame after this many milliseconds instead of 20.
    Slow(u64),
    /// Answer every frame, then send the previous frame's command again (a stale one).
    ResendOld,
    /// Answer every frame with a camera pan of `seq / 10` radians.
    Pan,
    /// Answer frames of even `seq` with an error naming the frame instead of a command.
    FailEven,
}

#[derive(Default)]
pub struct Seen {
    pub auth: Vec<Option<String>>,
    pub car_ids: Vec<Option<String>>,
    pub hellos: Vec<Hello>,
    pub frames: Vec<(FrameHeader, Vec<u8>)>,
    pub byes: u32,
}

pub struct FakeServer {
    pub addr: SocketAddr,
    pub seen: Arc<Mutex<Seen>>,
    pub answered: Arc<Notify>,
    pub task: tokio::task::JoinHandle<()>,
}

impl FakeServer {
    /// Listens on `addr` (port 0 for any) and serves connections with `behaviour`, notifying
    /// `answered` after `notify_after` answered frames (per server).
    pub async fn start(addr: &str, behaviour: Behaviour, notify_after: u64) -> FakeServer {
        let listener = TcpListener::bind(addr).await.unwrap();
        let addr = listener.local_addr().unwrap();
        let seen = Arc::new(Mutex::new(Seen::default()));
        let answered = Arc::new(Notify::new());
        let count = Arc::new(Mutex::new(0u64));
        let task = {
            let (seen, answered) = (seen.clone(), answered.clone());
            tokio::spawn(async move {
                let mut conns = Vec::new();
                while let Ok((tcp, _)) = listener.accept().await {
                    let (seen, answered, count) = (seen.clone(), answered.clone(), count.clone());
                    conns.push(tokio::spawn(async move {
                        serve(tcp, behaviour, seen, answered, count, notify_after).await;
                    }));
                }
            })
        };
        FakeServer {
            addr,
            seen,
            answered,
            task,
        }
    }

    pub fn url(&self) -> String {
        format!("ws://{}/v1/stream", self.addr)
    }

    /// Stops listening and drops every connection (aborting the accept task aborts nothing
    /// else, so connection tasks are tracked through the socket drop below).
    pub fn kill(self) -> Arc<Mutex<Seen>> {
        self.task.abort();
        self.seen
    }
}

pub async fn serve(
    tcp: tokio::net::TcpStream,
    behaviour: Behaviour,
    seen: Arc<Mutex<Seen>>,
    answered: Arc<Notify>,
    count: Arc<Mutex<u64>>,
    notify_after: u64,
) {
    let seen2 = seen.clone();
    let check = move |req: &Request, resp: Response| -> Result<Response, ErrorResponse> {
        let auth = req
            .headers()
            .get("authorization")
            .and_then(|v| v.to_str().ok())
            .map(str::to_string);
        let car_id = req
            .headers()
            .get("x-car-id")
            .and_then(|v| v.to_str().ok())
            .map(str::to_string);
        seen2.lock().unwrap().car_ids.push(car_id);
        seen2.lock().unwrap().auth.push(auth.clone());
        if auth.as_deref() == Some(&format!("Bearer {TOKEN}")) {
            Ok(resp)
        } else {
            let mut r = ErrorResponse::new(Some("unauthorized".into()));
            *r.status_mut() = StatusCode::UNAUTHORIZED;
            Err(r)
        }
    };
    let Ok(mut ws) = tokio_tungstenite::accept_hdr_async(tcp, check).await else {
        return;
    };
    let mut answered_here = 0u64;
    while let Some(Ok(msg)) = ws.next().await {
        match msg {
            Message::Text(t) => match serde_json::from_str::<ClientMessage>(t.as_str()).unwrap() {
                ClientMessage::Hello(h) => {
                    seen.lock().unwrap().hellos.push(*h);
                    let reply = if matches!(behaviour, Behaviour::RejectHello) {
                        ServerMessage::Error {
                            code: "bad_hello".into(),
                            message: "no such region".into(),
                            seq: None,
                        }
                    } else {
                        ServerMessage::Ready {
                            session: "s1".into(),
                            protocol: PROTOCOL_VERSION,
                            models_version: "test".into(),
                        }
                    };
                    let _ = ws
                        .send(Message::text(serde_json::to_string(&reply).unwrap()))
                        .await;
                }
                ClientMessage::Bye => seen.lock().unwrap().byes += 1,
            },
            Message::Binary(b) => {
                let (header, image) = decode_frame(&b).unwrap();
                seen.lock().unwrap().frames.push((header, image.to_vec()));
                let limit = match behaviour {
                    Behaviour::GoSilentAfter(n) | Behaviour::DropAfter(n) => n,
                    _ => u64::MAX,
                };
                if answered_here >= limit {
                    if matches!(behaviour, Behaviour::DropAfter(_)) {
                        return; // drops the socket without a close frame
                    }
                    continue;
                }
                // A little server time, on the virtual clock.
                let delay = match behaviour {
                    Behaviour::Slow(ms) => ms,
                    _ => 20,
                };
                tokio::time::sleep(Duration::from_millis(delay)).await;
                let pan = matches!(behaviour, Behaviour::Pan).then_some(header.seq as f64 / 10.0);
                let reply = if matches!(behaviour, Behaviour::FailEven) && header.seq % 2 == 0 {
                    ServerMessage::Error {
                        code: "bad_image".into(),
                        message: "not an image".into(),
                        seq: Some(header.seq),
                    }
                } else {
                    command_panned(header.seq, pan)
                };
                let text = serde_json::to_string(&reply).unwrap();
                if ws.send(Message::text(text)).await.is_err() {
                    return;
                }
                if matches!(behaviour, Behaviour::ResendOld) && header.seq > 1 {
                    let old = serde_json::to_string(&command(header.seq - 1)).unwrap();
                    if ws.send(Message::text(old)).await.is_err() {
                        return;
                    }
                }
                answered_here += 1;
                let mut c = count.lock().unwrap();
                *c += 1;
                if *c == notify_after {
                    answered.notify_one();
                }
            }
            _ => {}
        }
    }
}

pub fn config(url: String) -> SessionConfig {
    let mut c = SessionConfig::new(url);
    c.token = Some(TOKEN.into());
    c.jitter_seed = Some(7);
    c
}

pub fn events<'a>(log: &'a [Value], event: &str) -> Vec<&'a Value> {
    log.iter().filter(|l| l["event"] == event).collect()
}
