//! Test harness shared by the server's integration tests: the real server on 127.0.0.1 with an
//! ephemeral port and the embedded default models, and a raw HTTP/1.1 client.
#![allow(dead_code)]

pub mod car;

use groundnav_server::{AppState, ModelSource, ModelStore, ServerConfig};
use std::net::SocketAddr;
use std::time::Duration;
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::TcpStream;

/// The default models, as the binary embeds them.
pub const MODELS_JSON: &str = include_str!("../../../../models/segment-models.json");

/// A running server.
pub struct Server {
    /// Where it listens.
    pub addr: SocketAddr,
    /// Its state (metrics, models), shared with the running server.
    pub state: AppState,
    stop: Option<tokio::sync::oneshot::Sender<()>>,
    task: tokio::task::JoinHandle<std::io::Result<()>>,
}

/// Starts the server with the embedded models.
pub async fn start(config: ServerConfig) -> Server {
    start_with(config, ModelSource::Embedded(MODELS_JSON)).await
}

/// Starts the server with models from `source`.
pub async fn start_with(config: ServerConfig, source: ModelSource) -> Server {
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let addr = listener.local_addr().unwrap();
    let (tx, rx) = tokio::sync::oneshot::channel::<()>();
    let state = AppState::new(config, ModelStore::load(source).expect("models load"));
    let task = tokio::spawn(groundnav_server::serve(
        listener,
        state.clone(),
        async move {
            let _ = rx.await;
        },
    ));
    Server {
        addr,
        state,
        stop: Some(tx),
        task,
    }
}

impl Server {
    /// Asks the server to stop and waits until it has drained.
    pub async fn stop(mut self) {
        if let Some(tx) = self.stop.take() {
            let _ = tx.send(());
        }
        tokio::time::timeout(Duration::from_secs(5), self.task)
            .await
            .expect("server stops")
            .unwrap()
            .unwrap();
    }
}

/// A response: status, lower-case headers, body.
pub struct Resp {
    /// Status code.
    pub status: u16,
    /// Headers, names in lower case.
    pub headers: Vec<(String, String)>,
    /// Body (de-chunked).
    pub body: Vec<u8>,
}

impl Resp {
    /// A header's value.
    pub fn header(&self, name: &str) -> Option<&str> {
        self.headers
            .iter()
            .find(|(k, _)| k == name)
            .map(|(_, v)| v.as_str())
    }
    /// The body as JSON (panics with the body when it is not).
    pub fn json(&self) -> serde_json::Value {
        serde_json::from_slice(&self.body)
            .unwrap_or_else(|e| panic!("not JSON ({e}): {}", String::from_utf8_lossy(&self.body)))
    }
}

/// One request on a fresh connection (`Connection: close`), answered within 20 s.
pub async fn request(
    addr: SocketAddr,
    method: &str,
    path: &str,
    headers: &[(&str, &str)],
    body: &[u8],
) -> Resp {
    request_within(addr, method, path, headers, body, Duration::from_secs(20)).await
}

/// [`request`], answered within `patience`.
pub async fn request_within(
    addr: SocketAddr,
    method: &str,
    path: &str,
    headers: &[(&str, &str)],
    body: &[u8],
    patience: Duration,
) -> Resp {
    let mut s = TcpStream::connect(addr).await.unwrap();
    let mut head = format!(
        "{method} {path} HTTP/1.1\r\nHost: {addr}\r\nConnection: close\r\nContent-Length: {}\r\n",
        body.len()
    );
    for (k, v) in headers {
        head.push_str(&format!("{k}: {v}\r\n"));
    }
    head.push_str("\r\n");
    s.write_all(head.as_bytes()).await.unwrap();
    let _ = s.write_all(body).await;
    let mut raw = Vec::new();
    tokio::time::timeout(patience, read_response(&mut s, &mut raw))
        .await
        .expect("response in time");
    let split = raw
        .windows(4)
        .position(|w| w == b"\r\n\r\n")
        .expect("a complete response head");
    let head = String::from_utf8_lossy(&raw[..split]).to_string();
    let mut lines = head.lines();
    let status: u16 = lines
        .next()
        .unwrap()
        .split_whitespace()
        .nth(1)
        .unwrap()
        .parse()
        .unwrap();
    let headers: Vec<(String, String)> = lines
        .filter_map(|l| l.split_once(':'))
        .map(|(k, v)| (k.trim().to_ascii_lowercase(), v.trim().to_string()))
        .collect();
    let mut body = raw[split + 4..].to_vec();
    if headers
        .iter()
        .any(|(k, v)| k == "transfer-encoding" && v == "chunked")
    {
        body = dechunk(&body);
    }
    Resp {
        status,
        headers,
        body,
    }
}

/// Reads a response into `raw`: until the end of the connection, or once the head and a
/// body of its `Content-Length` are in (a server may keep the connection open after a
/// response despite `Connection: close`; chromedriver does).
async fn read_response(s: &mut TcpStream, raw: &mut Vec<u8>) {
    let mut buf = [0u8; 64 * 1024];
    loop {
        match s.read(&mut buf).await {
            Ok(0) | Err(_) => return,
            Ok(n) => raw.extend_from_slice(&buf[..n]),
        }
        let Some(split) = raw.windows(4).position(|w| w == b"\r\n\r\n") else {
            continue;
        };
        let head = String::from_utf8_lossy(&raw[..split]).to_ascii_lowercase();
        let length = head
            .lines()
            .filter_map(|l| l.split_once(':'))
            .find(|(k, _)| k.trim() == "content-length")
            .and_then(|(_, v)| v.trim().parse::<usize>().ok());
        if length.is_some_and(|len| raw.len() >= split + 4 + len) {
            return;
        }
    }
}

fn dechunk(mut data: &[u8]) -> Vec<u8> {
    let mut out = Vec::new();
    while let Some(eol) = data.windows(2).position(|w| w == b"\r\n") {
        let size =
            usize::from_str_radix(String::from_utf8_lossy(&data[..eol]).trim(), 16).unwrap_or(0);
        if size == 0 {
            break;
        }
        out.extend_from_slice(&data[eol + 2..eol + 2 + size]);
        data = &data[eol + 2 + size + 2..];
    }
    out
}

/// A `multipart/form-data` body with the given parts: (Content-Type header value, body).
pub fn multipart(parts: &[(&str, &[u8])]) -> (String, Vec<u8>) {
    let boundary = "groundnav-test-boundary-7MA4YWxkTrZu0gW";
    let mut body = Vec::new();
    for (name, data) in parts {
        body.extend_from_slice(
            format!(
                "--{boundary}\r\nContent-Disposition: form-data; name=\"{name}\"; filename=\"{name}\"\r\nContent-Type: application/octet-stream\r\n\r\n"
            )
            .as_bytes(),
        );
        body.extend_from_slice(data);
        body.extend_from_slice(b"\r\n");
    }
    body.extend_from_slice(format!("--{boundary}--\r\n").as_bytes());
    (format!("multipart/form-data; boundary={boundary}"), body)
}

/// A simulator scene in the DATASET.md format (frame0.png, frame1.png, floor0.png, depth0.png,
/// map.png, meta.json), rendered once per test process: scene `index` of seed 2, a seed the
/// default models were not trained on (models/README.md). The tests need nothing beside the
/// repository.
#[allow(dead_code)]
pub fn held_out_scene(index: u64) -> std::path::PathBuf {
    use std::collections::BTreeMap;
    use std::sync::{Mutex, OnceLock};
    static DIRS: OnceLock<Mutex<BTreeMap<u64, tempfile::TempDir>>> = OnceLock::new();
    let mut dirs = DIRS
        .get_or_init(|| Mutex::new(BTreeMap::new()))
        .lock()
        .unwrap_or_else(|p| p.into_inner());
    let dir = dirs.entry(index).or_insert_with(|| {
        let dir = tempfile::tempdir().unwrap();
        let k = groundnav_core::camera::Intrinsics::raspberry_pi_640x480();
        let scene = groundnav_sim::scene::generate_scene_for(
            2,
            index,
            &k,
            groundnav_sim::scene::View::IntoRoom,
        );
        groundnav_core::dataset::write_scene(dir.path(), &scene.data).unwrap();
        dir
    });
    dir.path().to_path_buf()
}

/// The seed scenario of the report's planning map (the planner's own test data).
#[allow(dead_code)]
pub const SEED_SCENARIO: &str = include_str!("../../../groundnav-plan/tests/data/seed-map.json");

/// A valid hello from car `car_id`: a 64x48 camera looking down at the floor, start `s` and
/// goal `g1` in a 3 m room, the mission `<> g1 && [] !obs`.
#[allow(dead_code)]
pub fn small_hello(car_id: &str) -> groundnav_protocol::Hello {
    use groundnav_protocol::{CameraSpec, Hello, MissionSpec, PROTOCOL_VERSION, Rect};
    let rect = |x0, y0, x1, y1| Rect {
        min_x_m: x0,
        min_y_m: y0,
        max_x_m: x1,
        max_y_m: y1,
    };
    let mut regions = std::collections::BTreeMap::new();
    regions.insert("s".to_string(), rect(0.2, 0.2, 0.6, 0.6));
    regions.insert("g1".to_string(), rect(2.2, 2.2, 2.7, 2.7));
    Hello {
        protocol: PROTOCOL_VERSION,
        car_id: car_id.into(),
        camera: CameraSpec {
            width: 64,
            height: 48,
            fx: 60.0,
            fy: 60.0,
            cx: 32.0,
            cy: 24.0,
            height_m: 0.12,
            pitch_rad: 0.2,
            max_pan_rad: None,
            distortion: None,
        },
        mission: MissionSpec {
            formula: "<> g1 && [] !obs".into(),
            regions,
            area: rect(0.0, 0.0, 3.0, 3.0),
            cell_m: None,
        },
        vehicle: None,
    }
}
