//! The web page in a real headless Chromium, driven over the WebDriver protocol (chromedriver,
//! plain HTTP): while a simulated car drives, the page at `/` (token in its fragment) lists
//! the car, shows its frame with the floor tinted and the boundary drawn, the map with the
//! car, and a command that updates and matches one the car got, read from the page's DOM and
//! canvas pixels; the segmentation page shows the overlay and the ground fraction the API
//! gives for a chosen file. Screenshots are kept in `target/browser/`.
//!
//! Needs the Debian packages `chromium` and `chromium-driver` (`.ci/run` installs them);
//! without them the test fails, unless `GROUNDNAV_SKIP_BROWSER=1` is set.

mod support;

use serde_json::{Value, json};
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::process::{Child, Command as Process, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use support::car::{Encoding, SimCar};
use support::{request, request_within, start};

const TOKEN: &str = "web-t0ken";

/// An executable on `PATH` (or the path in environment variable `env`).
fn find(env: &str, names: &[&str]) -> Option<PathBuf> {
    if let Ok(p) = std::env::var(env) {
        return Some(PathBuf::from(p));
    }
    let path = std::env::var_os("PATH")?;
    std::env::split_paths(&path)
        .flat_map(|dir| names.iter().map(move |n| dir.join(n)))
        .find(|p| p.is_file())
}

/// Where screenshots go: `target/browser/` of the workspace (or of `CARGO_TARGET_DIR`).
fn artifacts() -> PathBuf {
    let target = std::env::var_os("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("../../target"));
    let dir = target.join("browser");
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// chromedriver, stopped (by its own handle) when dropped.
struct Driver {
    child: Child,
    addr: SocketAddr,
    session: String,
    _profile: tempfile::TempDir,
}

impl Drop for Driver {
    /// Ends the browser session (chromedriver then stops Chromium), then chromedriver.
    fn drop(&mut self) {
        use std::io::{Read, Write};
        if !self.session.is_empty()
            && let Ok(mut s) = std::net::TcpStream::connect(self.addr)
        {
            let _ = s.set_read_timeout(Some(Duration::from_secs(10)));
            let _ = write!(
                s,
                "DELETE /session/{} HTTP/1.1\r\nHost: {}\r\nConnection: close\r\n\r\n",
                self.session, self.addr
            );
            let _ = s.read_to_end(&mut Vec::new());
        }
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

impl Driver {
    /// One WebDriver command; its `value`, or a panic naming the WebDriver error.
    async fn call(&self, method: &str, path: &str, body: Value) -> Value {
        let body = if method == "GET" || method == "DELETE" {
            Vec::new()
        } else {
            body.to_string().into_bytes()
        };
        let ct = ("Content-Type", "application/json");
        // Starting Chromium on a busy machine can take a while.
        let patience = Duration::from_secs(90);
        let r = request_within(self.addr, method, path, &[ct], &body, patience).await;
        let v = r.json();
        assert_eq!(r.status, 200, "WebDriver {method} {path}: {v}");
        v["value"].clone()
    }

    async fn session_call(&self, method: &str, path: &str, body: Value) -> Value {
        let path = format!("/session/{}{path}", self.session);
        self.call(method, &path, body).await
    }

    async fn open(&self, url: &str) {
        self.session_call("POST", "/url", json!({ "url": url }))
            .await;
    }

    async fn run(&self, script: &str) -> Value {
        self.session_call(
            "POST",
            "/execute/sync",
            json!({"script": script, "args": []}),
        )
        .await
    }

    async fn screenshot(&self, name: &str) -> PathBuf {
        use base64::Engine;
        let png = self.session_call("GET", "/screenshot", Value::Null).await;
        let bytes = base64::engine::general_purpose::STANDARD
            .decode(png.as_str().unwrap())
            .unwrap();
        let path = artifacts().join(name);
        std::fs::write(&path, bytes).unwrap();
        path
    }
}

/// Starts chromedriver and a headless Chromium session (flags that need no network).
async fn launch(chromedriver: &Path, chromium: Option<&Path>) -> Driver {
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let child = Process::new(chromedriver)
        .arg(format!("--port={port}"))
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap_or_else(|e| panic!("{} could not start: {e}", chromedriver.display()));
    let profile = tempfile::tempdir().unwrap();
    let mut driver = Driver {
        child,
        addr: SocketAddr::from(([127, 0, 0, 1], port)),
        session: String::new(),
        _profile: profile,
    };
    let started = Instant::now();
    while tokio::net::TcpStream::connect(driver.addr).await.is_err() {
        assert!(
            started.elapsed() < Duration::from_secs(20),
            "chromedriver did not listen"
        );
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    let mut options = json!({
        "args": [
            "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
            "--disable-background-networking", "--disable-component-update", "--disable-sync",
            "--disable-dev-shm-usage", "--window-size=1400,1150",
            format!("--user-data-dir={}", driver._profile.path().display()),
        ]
    });
    if let Some(binary) = chromium {
        options["binary"] = json!(binary.display().to_string());
    }
    let caps = json!({"capabilities": {"alwaysMatch": {
        "browserName": "chrome", "goog:chromeOptions": options
    }}});
    let v = driver.call("POST", "/session", caps).await;
    driver.session = v["sessionId"].as_str().expect("a session id").to_string();
    driver
}

/// What the live page shows: the command's text and data, the sessions table, and pixel
/// counts of the canvases.
const READ_LIVE: &str = r#"
const count = (id, test) => {
  const c = document.getElementById(id);
  const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
  let n = 0;
  for (let i = 0; i < d.length; i += 4) if (test(d[i], d[i + 1], d[i + 2])) n++;
  return n;
};
const colours = (id) => {
  const c = document.getElementById(id);
  const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
  const seen = new Set();
  for (let i = 0; i < d.length; i += 4) seen.add((d[i] >> 4) << 8 | (d[i + 1] >> 4) << 4 | (d[i + 2] >> 4));
  return seen.size;
};
const cmd = document.getElementById('command');
return {
  text: cmd.textContent,
  seq: cmd.dataset.seq ? Number(cmd.dataset.seq) : null,
  reason: cmd.dataset.reason || null,
  steering: cmd.dataset.steering || null,
  sessions: document.getElementById('sessions').textContent,
  live_car: document.getElementById('live-car').textContent,
  frame_colours: colours('frame'),
  frame_boundary: count('frame', (r, g, b) => r === 255 && g === 220 && b === 0),
  frame_tinted: count('frame', (r, g, b) => g > r + 40 && g > b + 40),
  map_free: count('map', (r, g, b) => r === 235 && g === 238 && b === 242),
  map_car: count('map', (r, g, b) => r === 230 && g === 40 && b === 40),
  latency_frame: document.querySelector('#latency td[data-stage="frame"]').textContent,
};
"#;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_page_shows_a_driving_car_live() {
    let Some(chromedriver) = find("GROUNDNAV_CHROMEDRIVER", &["chromedriver"]) else {
        if std::env::var("GROUNDNAV_SKIP_BROWSER").as_deref() == Ok("1") {
            eprintln!("skipped: no chromedriver and GROUNDNAV_SKIP_BROWSER=1");
            return;
        }
        panic!(
            "the browser test needs Chromium and chromedriver: `apt-get install -y chromium \
             chromium-driver` (or GROUNDNAV_CHROMEDRIVER=PATH); set GROUNDNAV_SKIP_BROWSER=1 \
             to skip it on a machine without them"
        );
    };
    let chromium = find("GROUNDNAV_CHROMIUM", &["chromium", "chromium-browser"]);
    let server = start(groundnav_server::ServerConfig {
        token: Some(TOKEN.into()),
        ..Default::default()
    })
    .await;
    let a = server.addr;

    // The car drives until told to stop; its commands are shared with the test.
    let told = Arc::new(Mutex::new(std::collections::BTreeMap::new()));
    let (stop_tx, mut stop_rx) = tokio::sync::watch::channel(false);
    // The browser first: starting it beside a driving car is slow on a small machine.
    let driver = launch(&chromedriver, chromium.as_deref()).await;
    let mut car = SimCar::start(a, Some(TOKEN), "browser-car", (320, 240), Encoding::Jpeg).await;
    let segment_file = tempfile::Builder::new().suffix(".jpg").tempfile().unwrap();
    std::fs::write(segment_file.path(), car.image()).unwrap();
    let car_task = {
        let told = told.clone();
        tokio::spawn(async move {
            while !*stop_rx.borrow_and_update() {
                let c = car.drive().await;
                told.lock().unwrap().insert(c.seq, c);
            }
            car.bye().await;
        })
    };

    driver.open(&format!("http://{a}/#token={TOKEN}")).await;
    let started = Instant::now();
    let mut first = None::<Value>;
    let state = loop {
        let state = driver.run(READ_LIVE).await;
        if first.is_none() && state["seq"].is_u64() {
            first = Some(state.clone());
        }
        let updated = first
            .as_ref()
            .is_some_and(|f| f["seq"] != state["seq"] && f["text"] != state["text"]);
        let drawn = state["frame_colours"].as_u64().unwrap() > 200
            && state["frame_boundary"].as_u64().unwrap() > 50
            && state["frame_tinted"].as_u64().unwrap() > 500
            && state["map_free"].as_u64().unwrap() > 100
            && state["map_car"].as_u64().unwrap() > 10;
        if updated && drawn {
            break state;
        }
        assert!(
            started.elapsed() < Duration::from_secs(40),
            "the page did not show the car live; last read: {state:#}"
        );
        tokio::time::sleep(Duration::from_millis(250)).await;
    };
    let live_png = driver.screenshot("live.png").await;
    // The command shown is one the car got, as it got it.
    let seq = state["seq"].as_u64().unwrap();
    let c = told.lock().unwrap()[&seq].clone();
    assert_eq!(state["reason"], c.reason.to_string(), "{state:#}");
    assert_eq!(
        state["steering"],
        format!("{:.4}", c.steering_rad),
        "{state:#}"
    );
    assert!(
        state["sessions"].as_str().unwrap().contains("browser-car"),
        "{state:#}"
    );
    assert_eq!(state["live_car"], "browser-car");
    assert!(
        state["latency_frame"]
            .as_str()
            .unwrap()
            .parse::<f64>()
            .is_ok(),
        "{state:#}"
    );

    // The segmentation page: a chosen file gives the overlay and the API's ground fraction.
    driver.open(&format!("http://{a}/ui/segment.html")).await;
    let input = driver
        .session_call(
            "POST",
            "/element",
            json!({"using": "css selector", "value": "#file"}),
        )
        .await;
    let element = input
        .as_object()
        .unwrap()
        .values()
        .next()
        .unwrap()
        .as_str()
        .unwrap()
        .to_string();
    let path = segment_file.path().display().to_string();
    driver
        .session_call(
            "POST",
            &format!("/element/{element}/value"),
            json!({ "text": path }),
        )
        .await;
    let read_segment = "const img = document.getElementById('overlay'); \
        return {width: img.naturalWidth, height: img.naturalHeight, \
        fraction: document.getElementById('result').dataset.groundFraction || null, \
        status: document.getElementById('status').textContent};";
    let started = Instant::now();
    let shown = loop {
        let s = driver.run(read_segment).await;
        if s["width"].as_u64() > Some(0) && s["fraction"].is_string() {
            break s;
        }
        assert!(
            started.elapsed() < Duration::from_secs(30),
            "no overlay shown: {s:#}"
        );
        tokio::time::sleep(Duration::from_millis(200)).await;
    };
    let segment_png = driver.screenshot("segment.png").await;
    assert_eq!(
        (shown["width"].as_u64(), shown["height"].as_u64()),
        (Some(320), Some(240))
    );
    let body = std::fs::read(segment_file.path()).unwrap();
    let auth = ("Authorization", "Bearer web-t0ken");
    let direct = request(
        a,
        "POST",
        "/v1/segment",
        &[auth, ("Content-Type", "image/jpeg")],
        &body,
    )
    .await
    .json();
    let fraction: f64 = shown["fraction"].as_str().unwrap().parse().unwrap();
    assert_eq!(
        fraction,
        direct["ground_fraction"].as_f64().unwrap(),
        "{shown:#}"
    );

    drop(driver);
    stop_tx.send(true).unwrap();
    car_task.await.unwrap();
    server.stop().await;
    eprintln!(
        "screenshots: {} {}",
        live_png.display(),
        segment_png.display()
    );
}
