//! A simulated car for the observer tests: a simulator room, a camera placed in it, a
//! `/v1/stream` session, and a pose moved by each command it gets (the bicycle model of the
//! server's default vehicle over one control period).

use futures_util::{SinkExt, StreamExt};
use groundnav_core::camera::{CameraPose, Intrinsics};
use groundnav_nav::camera_spec;
use groundnav_protocol::{
    ClientMessage, Command, FrameHeader, Hello, MissionSpec, PROTOCOL_VERSION, Pose, Rect,
    ServerMessage, encode_frame,
};
use groundnav_sim::{RenderParams, Simulator};
use std::collections::BTreeMap;
use std::net::SocketAddr;
use std::time::Duration;
use tokio::net::TcpStream;
use tokio_tungstenite::tungstenite::Message;
use tokio_tungstenite::tungstenite::client::IntoClientRequest;
use tokio_tungstenite::{MaybeTlsStream, WebSocketStream, connect_async};

/// A WebSocket client connection.
pub type Ws = WebSocketStream<MaybeTlsStream<TcpStream>>;

/// How frames are encoded.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Encoding {
    /// JPEG (as a camera sends them; small).
    Jpeg,
    /// PNG (lossless; several hundred kB a frame at 640 x 480).
    Png,
}

/// The simulated car.
pub struct SimCar {
    sim: Simulator,
    k: Intrinsics,
    /// The camera, moved by the commands.
    pub cam: CameraPose,
    encoding: Encoding,
    seq: u64,
    ws: Ws,
    /// The session id from `ready`.
    pub session: String,
    /// Every command received, by `seq`.
    pub commands: BTreeMap<u64, Command>,
}

/// The rectangle from `(x0, y0)` to `(x1, y1)`, metres.
pub fn rect(x0: f64, y0: f64, x1: f64, y1: f64) -> Rect {
    Rect {
        min_x_m: x0,
        min_y_m: y0,
        max_x_m: x1,
        max_y_m: y1,
    }
}

/// The start region `s` of the tests' missions: 0.2 m round the point `at`, inside a room
/// of `extent` (metres).
pub fn start_region(at: [f64; 2], extent: [f64; 2]) -> Rect {
    let [x, y] = at;
    rect(
        (x - 0.2).max(0.0),
        (y - 0.2).max(0.0),
        (x + 0.2).min(extent[0]),
        (y + 0.2).min(extent[1]),
    )
}

/// Connects to `ws://addr/v1/stream` (with the bearer `token` when given).
pub async fn connect(addr: SocketAddr, path: &str, token: Option<&str>) -> Ws {
    let mut req = format!("ws://{addr}{path}").into_client_request().unwrap();
    if let Some(t) = token {
        req.headers_mut()
            .insert("authorization", format!("Bearer {t}").parse().unwrap());
    }
    connect_async(req).await.expect("the upgrade").0
}

/// The next text message as JSON, or `None` when the connection closed.
pub async fn next_json(ws: &mut Ws) -> Option<serde_json::Value> {
    loop {
        let msg = tokio::time::timeout(Duration::from_secs(30), ws.next())
            .await
            .expect("a message in time");
        match msg {
            Some(Ok(Message::Text(t))) => return Some(serde_json::from_str(t.as_str()).unwrap()),
            Some(Ok(Message::Close(_))) | None | Some(Err(_)) => return None,
            Some(Ok(_)) => {}
        }
    }
}

impl SimCar {
    /// A car `car_id` in the room of simulator seed 3 with a `width` x `height` camera,
    /// connected and past `ready`, on the mission `<> g1 && [] !obs` (`g1` a corner of the
    /// room, `s` round the start).
    pub async fn start(
        addr: SocketAddr,
        token: Option<&str>,
        car_id: &str,
        (width, height): (u32, u32),
        encoding: Encoding,
    ) -> SimCar {
        let seed = 3;
        let sim = Simulator::new(seed);
        let map = sim.occupancy_map();
        let mut rng = groundnav_sim::rng::Rng::derive(seed, 0xCA3E);
        let cam = groundnav_sim::scene::place_camera(&mut rng, &sim.room, &map);
        let k = Intrinsics::raspberry_pi_640x480().scaled_to(width, height);
        let [w, d] = [sim.room.extent[0] as f64, sim.room.extent[1] as f64];
        let (x, y) = (cam.pose.x, cam.pose.y);
        let mut regions = BTreeMap::new();
        regions.insert("s".to_string(), start_region([x, y], [w, d]));
        regions.insert("g1".into(), rect(w - 0.8, d - 0.8, w - 0.3, d - 0.3));
        let hello = Hello {
            protocol: PROTOCOL_VERSION,
            car_id: car_id.into(),
            camera: camera_spec(&k, &cam.mount, None),
            mission: MissionSpec {
                formula: "<> g1 && [] !obs".into(),
                regions,
                area: rect(0.0, 0.0, w, d),
                cell_m: None,
            },
            vehicle: None,
        };
        let mut ws = connect(addr, "/v1/stream", token).await;
        let hello = ClientMessage::Hello(Box::new(hello));
        ws.send(Message::text(serde_json::to_string(&hello).unwrap()))
            .await
            .unwrap();
        let ready: ServerMessage =
            serde_json::from_value(next_json(&mut ws).await.expect("ready")).unwrap();
        let ServerMessage::Ready { session, .. } = ready else {
            panic!("expected ready, got {ready:?}");
        };
        SimCar {
            sim,
            k,
            cam,
            encoding,
            seq: 0,
            ws,
            session,
            commands: BTreeMap::new(),
        }
    }

    /// The image of the current view, encoded.
    pub fn image(&self) -> Vec<u8> {
        let frame = self
            .sim
            .render(&self.cam, &self.k, &RenderParams::default());
        let format = match self.encoding {
            Encoding::Jpeg => image::ImageFormat::Jpeg,
            Encoding::Png => image::ImageFormat::Png,
        };
        let mut out = std::io::Cursor::new(Vec::new());
        image::DynamicImage::ImageRgb8(frame.rgb)
            .write_to(&mut out, format)
            .unwrap();
        out.into_inner()
    }

    /// Sends `image` as the next frame from the current pose and waits for its command.
    pub async fn send(&mut self, image: &[u8]) -> Command {
        self.seq += 1;
        let p = self.cam.pose;
        let header = FrameHeader {
            seq: self.seq,
            pose: Pose {
                x_m: p.x,
                y_m: p.y,
                yaw_rad: p.yaw,
            },
            captured_ms: Some(self.seq),
            camera_pan_rad: None,
            pose_source: None,
        };
        self.ws
            .send(Message::Binary(encode_frame(&header, image).into()))
            .await
            .unwrap();
        loop {
            let msg: ServerMessage =
                serde_json::from_value(next_json(&mut self.ws).await.expect("a command")).unwrap();
            match msg {
                ServerMessage::Command(c) if c.seq == self.seq => {
                    self.commands.insert(c.seq, c.clone());
                    return c;
                }
                ServerMessage::Error { code, message, .. } => {
                    panic!("the server answered a frame with {code}: {message}")
                }
                _ => {}
            }
        }
    }

    /// Renders the view, sends it, and moves by the command (one control period of 0.25 s).
    pub async fn drive(&mut self) -> Command {
        let image = self.image();
        let c = self.send(&image).await;
        let (dt, wheelbase) = (0.25, 0.16);
        let p = &mut self.cam.pose;
        p.x += c.speed_m_s * dt * p.yaw.cos();
        p.y += c.speed_m_s * dt * p.yaw.sin();
        p.yaw += c.speed_m_s * dt * c.steering_rad.tan() / wheelbase;
        c
    }

    /// Ends the session with `bye`.
    pub async fn bye(mut self) {
        let bye = serde_json::to_string(&ClientMessage::Bye).unwrap();
        let _ = self.ws.send(Message::text(bye)).await;
        let _ = self.ws.close(None).await;
    }
}
