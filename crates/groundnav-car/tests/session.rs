//! The session against a small fake `/v1/stream` server, on tokio's paused clock: every time
//! below is virtual, so the assertions on the watchdog's timing are exact, not timed.

use futures_util::{SinkExt, StreamExt};
use groundnav_car::{
    ClientError, Frame, FrameSource, LogActuator, RunEnd, RunReport, SessionConfig, SourceError,
    run,
};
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

const TOKEN: &str = "s3cret";

// ---------------------------------------------------------------- test doubles

/// Frames with pose x = 0.5 m per frame (frame n at x = n/2), tiny fake PNG bytes; endless
/// or `limit` frames.
struct CountingSource {
    n: u64,
    limit: Option<u64>,
}
impl CountingSource {
    fn endless() -> Box<Self> {
        Box::new(CountingSource { n: 0, limit: None })
    }
    fn finite(limit: u64) -> Box<Self> {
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
struct LiveCamera {
    left: u64,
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
struct SharedLog(Arc<Mutex<Vec<u8>>>);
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
    fn lines(&self) -> Vec<Value> {
        let text = String::from_utf8(self.0.lock().unwrap().clone()).unwrap();
        text.lines()
            .map(|l| serde_json::from_str(l).unwrap())
            .collect()
    }
}

fn hello() -> Hello {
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
fn command(seq: u64) -> ServerMessage {
    command_panned(seq, None)
}

/// [`command`] with a camera pan, radians.
fn command_panned(seq: u64, pan: Option<f64>) -> ServerMessage {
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
enum Behaviour {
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
struct Seen {
    auth: Vec<Option<String>>,
    car_ids: Vec<Option<String>>,
    hellos: Vec<Hello>,
    frames: Vec<(FrameHeader, Vec<u8>)>,
    byes: u32,
}

struct FakeServer {
    addr: SocketAddr,
    seen: Arc<Mutex<Seen>>,
    answered: Arc<Notify>,
    task: tokio::task::JoinHandle<()>,
}

impl FakeServer {
    /// Listens on `addr` (port 0 for any) and serves connections with `behaviour`, notifying
    /// `answered` after `notify_after` answered frames (per server).
    async fn start(addr: &str, behaviour: Behaviour, notify_after: u64) -> FakeServer {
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

    fn url(&self) -> String {
        format!("ws://{}/v1/stream", self.addr)
    }

    /// Stops listening and drops every connection (aborting the accept task aborts nothing
    /// else, so connection tasks are tracked through the socket drop below).
    fn kill(self) -> Arc<Mutex<Seen>> {
        self.task.abort();
        self.seen
    }
}

async fn serve(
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

fn config(url: String) -> SessionConfig {
    let mut c = SessionConfig::new(url);
    c.token = Some(TOKEN.into());
    c.jitter_seed = Some(7);
    c
}

fn events<'a>(log: &'a [Value], event: &str) -> Vec<&'a Value> {
    log.iter().filter(|l| l["event"] == event).collect()
}

// ---------------------------------------------------------------- tests

/// Runs a session against `server` with `frames` frames and the log actuator; the report and
/// the log.
async fn run_logged(server: &FakeServer, frames: u64) -> (RunReport, SharedLog) {
    let log = SharedLog::default();
    let report = run(
        config(server.url()),
        hello(),
        CountingSource::finite(frames),
        Box::new(LogActuator::new(Box::new(log.clone()))),
        std::future::pending(),
    )
    .await
    .unwrap();
    (report, log)
}

#[tokio::test(flavor = "current_thread", start_paused = true)]
async fn commands_are_applied_in_order_and_frames_carry_seq_and_pose() {
    let server = FakeServer::start("127.0.0.1:0", Behaviour::Answer, u64::MAX).await;
    let (report, log) = run_logged(&server, 5).await;
    assert_eq!(report.end, Some(RunEnd::SourceEnded));
    assert_eq!(report.connections, 1);
    assert_eq!(report.frames_sent, 5);
    assert_eq!(report.commands_applied, 5);
    assert_eq!(report.watchdog_stops, 0);

    // The server reads the bye after the client has gone: give it (virtual) time.
    for _ in 0..100 {
        if server.seen.lock().unwrap().byes > 0 {
            break;
        }
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
    let seen = server.kill();
    let seen = seen.lock().unwrap();
    assert_eq!(seen.auth, vec![Some(format!("Bearer {TOKEN}"))]);
    // The upgrade names the car for sticky routing, with the hello's car id.
    assert_eq!(seen.car_ids, vec![Some(seen.hellos[0].car_id.clone())]);
    assert_eq!(seen.hellos, vec![hello()]);
    let seqs: Vec<u64> = seen.frames.iter().map(|(h, _)| h.seq).collect();
    assert_eq!(seqs, [1, 2, 3, 4, 5]);
    assert_eq!(seen.frames[2].0.pose.x_m, 1.5);
    assert_eq!(seen.frames[2].0.captured_ms, Some(300));
    assert_eq!(
        seen.frames[2].0.pose_source, None,
        "a source's own poses go untagged, as before pose_source"
    );
    assert_eq!(seen.frames[0].1, b"\x89PNG fake");
    assert_eq!(seen.byes, 1, "a finished source says bye");

    let log = log.lines();
    assert_eq!(log[0]["event"], "stop");
    assert_eq!(log[0]["reason"], "startup");
    let applied = events(&log, "apply");
    let applied_seqs: Vec<u64> = applied.iter().map(|l| l["seq"].as_u64().unwrap()).collect();
    assert_eq!(applied_seqs, [1, 2, 3, 4, 5]);
    assert_eq!(applied[3]["steering_rad"], 0.04);
    assert_eq!(applied[3]["speed_m_s"], 0.3);
    assert_eq!(log.last().unwrap()["reason"], "source_ended");
    // One frame in flight: each frame waits for the previous answer (20 ms server time) and
    // the 100 ms frame interval, so frames are 100 ms apart, each applied 20 ms after.
    let t: Vec<f64> = applied
        .iter()
        .map(|l| l["t_ms"].as_f64().unwrap())
        .collect();
    for w in t.windows(2) {
        assert!((w[1] - w[0] - 100.0).abs() < 1.0, "{t:?}");
    }
}

/// The headers of the five frames a live camera (start pose (1, 2, 0)) sends to an answering
/// fake server, on a car with `sensors`.
async fn live_camera_headers(sensors: groundnav_car::sensors::Sensors) -> Vec<FrameHeader> {
    let server = FakeServer::start("127.0.0.1:0", Behaviour::Answer, u64::MAX).await;
    let report = groundnav_car::run_with_sensors(
        config(server.url()),
        hello(),
        Box::new(LiveCamera { left: 5 }),
        Box::new(LogActuator::new(Box::new(SharedLog::default()))),
        sensors,
        std::future::pending(),
    )
    .await
    .unwrap();
    assert_eq!(report.frames_sent, 5);
    let seen = server.kill();
    let seen = seen.lock().unwrap();
    seen.frames.iter().map(|(h, _)| *h).collect()
}

/// A live camera's frames carry the dead reckoning of the commands applied: the first frame
/// the start pose, then the path driven at the commanded 0.3 m/s from 20 ms after the first
/// frame (the fake server's answer time) to each frame's sending, 100 ms apart, turning left
/// (the commands steer +0.01 rad per seq); every frame tagged `commands`.
#[tokio::test(flavor = "current_thread", start_paused = true)]
async fn a_live_cameras_frames_carry_the_dead_reckoning_of_the_commands_applied() {
    let headers = live_camera_headers(groundnav_car::sensors::Sensors::default()).await;
    assert!(
        headers
            .iter()
            .all(|h| h.pose_source == Some(groundnav_protocol::PoseSource::Commands)),
        "{headers:?}"
    );
    let p0 = headers[0].pose;
    assert_eq!((p0.x_m, p0.y_m, p0.yaw_rad), (1.0, 2.0, 0.0));
    for (k, h) in headers.iter().enumerate().skip(1) {
        let driven = (h.pose.x_m - 1.0).hypot(h.pose.y_m - 2.0);
        let expected = 0.3 * (0.1 * k as f64 - 0.02);
        assert!(
            (driven - expected).abs() < 0.003,
            "frame {k}: {driven} m from the start, expected {expected}"
        );
        assert!(
            h.pose.y_m > 2.0 && h.pose.yaw_rad > 0.0,
            "a left turn: {h:?}"
        );
    }
}

/// `record`: a live camera's recording holds every frame with the pose it was sent with (the
/// dead reckoning, not the camera's fixed start pose), numbered as read, beside the commands
/// applied; a folder holding a recording is refused before the car is driven.
#[tokio::test(flavor = "current_thread", start_paused = true)]
async fn a_recorded_live_drive_holds_the_odometry_poses_it_sent() {
    let d = tempfile::tempdir().unwrap();
    let dir = d.path().join("drive");
    // Five live frames to `server`, recorded into `dir`.
    let drive = |server: &FakeServer| {
        let mut cfg = config(server.url());
        cfg.record = Some(dir.clone());
        groundnav_car::run(
            cfg,
            hello(),
            Box::new(LiveCamera { left: 5 }),
            Box::new(LogActuator::new(Box::new(SharedLog::default()))),
            std::future::pending(),
        )
    };
    let server = FakeServer::start("127.0.0.1:0", Behaviour::Answer, u64::MAX).await;
    let report = drive(&server).await.unwrap();
    assert_eq!((report.frames_sent, report.frames_dropped), (5, 0));
    let seen = server.kill();
    let sent: Vec<Pose> = seen
        .lock()
        .unwrap()
        .frames
        .iter()
        .map(|(h, _)| h.pose)
        .collect();
    let text = std::fs::read_to_string(dir.join("poses.csv")).unwrap();
    let recorded: Vec<(String, Pose)> = text
        .lines()
        .skip(1)
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            let n = |i: usize| f[i].parse::<f64>().unwrap();
            let pose = Pose {
                x_m: n(1),
                y_m: n(2),
                yaw_rad: n(3),
            };
            (f[0].to_string(), pose)
        })
        .collect();
    let names: Vec<&str> = recorded.iter().map(|(n, _)| n.as_str()).collect();
    assert_eq!(
        names,
        [
            "000001.png",
            "000002.png",
            "000003.png",
            "000004.png",
            "000005.png"
        ]
    );
    let poses: Vec<Pose> = recorded.iter().map(|(_, p)| *p).collect();
    assert_eq!(poses, sent, "the recording holds the poses sent");
    let last = poses[4];
    let driven = (last.x_m - 1.0).hypot(last.y_m - 2.0);
    assert!(
        driven > 0.1 && last.yaw_rad > 0.0,
        "the odometry moved the car, not the fixed start pose: {last:?}"
    );
    let commands = std::fs::read_to_string(dir.join("commands.jsonl")).unwrap();
    assert!(
        commands.lines().filter(|l| l.contains("\"apply\"")).count() >= 4,
        "{commands}"
    );
    // A second drive into the same folder is refused before connecting: nothing overwritten.
    let server = FakeServer::start("127.0.0.1:0", Behaviour::Answer, u64::MAX).await;
    let e = drive(&server).await.unwrap_err();
    assert!(matches!(e, ClientError::Record(_)), "{e}");
    assert!(e.to_string().contains("already holds a recording"), "{e}");
    assert!(server.kill().lock().unwrap().frames.is_empty());
    assert_eq!(
        std::fs::read_to_string(dir.join("poses.csv")).unwrap(),
        text
    );
}

/// What [`Observed`] kept: the `seq` of every command seen, and every frame error.
#[derive(Clone, Default)]
struct ObservedLog {
    commands: Vec<u64>,
    errors: Vec<(u64, String)>,
}

/// An actuator that keeps what the session tells it: commands seen and frame errors.
#[derive(Clone, Default)]
struct Observed(Arc<Mutex<ObservedLog>>);
impl groundnav_car::Actuator for Observed {
    fn apply(
        &mut self,
        _: &groundnav_car::DriveCommand,
    ) -> Result<(), groundnav_car::ActuatorError> {
        Ok(())
    }
    fn stop(&mut self, _: &groundnav_car::StopReason) -> Result<(), groundnav_car::ActuatorError> {
        Ok(())
    }
    fn observe(&mut self, c: &Command) {
        self.0.lock().unwrap().commands.push(c.seq);
    }
    fn observe_error(&mut self, seq: u64, code: &str) {
        self.0.lock().unwrap().errors.push((seq, code.to_string()));
    }
}

#[tokio::test(flavor = "current_thread", start_paused = true)]
async fn a_server_error_about_a_frame_reaches_the_actuator_and_the_next_frame_follows() {
    let server = FakeServer::start("127.0.0.1:0", Behaviour::FailEven, u64::MAX).await;
    let seen = Observed::default();
    let report = run(
        config(server.url()),
        hello(),
        CountingSource::finite(5),
        Box::new(seen.clone()),
        std::future::pending(),
    )
    .await
    .unwrap();
    assert_eq!(report.frames_sent, 5);
    assert_eq!(report.commands_applied, 3);
    let log = seen.0.lock().unwrap().clone();
    assert_eq!(log.commands, [1, 3, 5]);
    assert_eq!(
        log.errors,
        [(2, "bad_image".to_string()), (4, "bad_image".to_string())]
    );
}

#[tokio::test(flavor = "current_thread", start_paused = true)]
async fn a_commanded_pan_points_the_camera_and_the_next_frames_carry_it() {
    let server = FakeServer::start("127.0.0.1:0", Behaviour::Pan, u64::MAX).await;
    let (_, log) = run_logged(&server, 4).await;
    let seen = server.kill();
    let seen = seen.lock().unwrap();
    // The first frame goes before any command; each later one carries the pan of the
    // command answering the frame before it (seq / 10 radians).
    let pans: Vec<Option<f64>> = seen.frames.iter().map(|(h, _)| h.camera_pan_rad).collect();
    assert_eq!(pans, [None, Some(0.1), Some(0.2), Some(0.3)]);
    let log = log.lines();
    let pointed: Vec<f64> = events(&log, "pan")
        .iter()
        .map(|l| l["pan_rad"].as_f64().unwrap())
        .collect();
    assert_eq!(pointed, [0.1, 0.2, 0.3, 0.4]);
}

#[tokio::test(flavor = "current_thread", start_paused = true)]
async fn a_slow_server_is_sent_the_newest_frame_and_older_ones_are_dropped() {
    // Frames every 100 ms, answers 230 ms after each frame: frame n=1 goes at t=0, its answer
    // comes at 230 when n=2 (t=100) was replaced by n=3 (t=200), so n=3 goes next; then n=5
    // (answer at 460), n=7 (690).
    let server = FakeServer::start("127.0.0.1:0", Behaviour::Slow(230), 4).await;
    let log = SharedLog::default();
    let answered = server.answered.clone();
    let shutdown = async move {
        answered.notified().await;
        tokio::time::sleep(Duration::from_millis(10)).await;
    };
    let report = run(
        config(server.url()),
        hello(),
        CountingSource::endless(),
        Box::new(LogActuator::new(Box::new(log.clone()))),
        shutdown,
    )
    .await
    .unwrap();
    let seen = server.kill();
    let n: Vec<u64> = seen
        .lock()
        .unwrap()
        .frames
        .iter()
        .map(|(h, _)| (h.pose.x_m * 2.0) as u64)
        .collect();
    assert_eq!(n[..4], [1, 3, 5, 7], "{n:?}");
    let seqs: Vec<u64> = seen
        .lock()
        .unwrap()
        .frames
        .iter()
        .map(|(h, _)| h.seq)
        .collect();
    assert_eq!(
        seqs[..4],
        [1, 2, 3, 4],
        "seq counts frames sent, not frames read"
    );
    assert!(report.frames_dropped >= 3, "{report:?}");
    assert_eq!(
        report.watchdog_stops, 0,
        "an answer every 230 ms is within 300 ms"
    );
    assert_eq!(report.commands_applied, 4);
}

// On the real clock: with the paused clock, a socket wake-up that comes with two queued
// messages can be seen only after tokio auto-advances to the next timer (tokio's time driver
// advances when nothing woke it from outside, even if I/O readied a task in the same park).
// Nothing here depends on timing; the long deadline keeps a loaded machine from mattering.
#[tokio::test(flavor = "current_thread")]
async fn a_command_older_than_the_last_applied_is_ignored() {
    let server = FakeServer::start("127.0.0.1:0", Behaviour::ResendOld, u64::MAX).await;
    let log = SharedLog::default();
    let mut c = config(server.url());
    c.deadline = Duration::from_secs(5);
    c.link_timeout = Duration::from_secs(10);
    let report = run(
        c,
        hello(),
        CountingSource::finite(4),
        Box::new(LogActuator::new(Box::new(log.clone()))),
        std::future::pending(),
    )
    .await
    .unwrap();
    // Frames 2, 3, 4 are each followed by a repeat of the previous command: 3 ignored.
    let lines = log.lines();
    assert_eq!(report.commands_applied, 4, "{report:?} {lines:?}");
    assert_eq!(report.commands_ignored, 3);
    let seqs: Vec<u64> = events(&log.lines(), "apply")
        .iter()
        .map(|l| l["seq"].as_u64().unwrap())
        .collect();
    assert_eq!(seqs, [1, 2, 3, 4]);
    server.kill();
}

#[tokio::test(flavor = "current_thread", start_paused = true)]
async fn a_silent_server_gets_the_car_stopped_within_the_deadline() {
    let server = FakeServer::start("127.0.0.1:0", Behaviour::GoSilentAfter(3), u64::MAX).await;
    let log = SharedLog::default();
    let shutdown = tokio::time::sleep(Duration::from_secs(2));
    let report = run(
        config(server.url()),
        hello(),
        CountingSource::endless(),
        Box::new(LogActuator::new(Box::new(log.clone()))),
        shutdown,
    )
    .await
    .unwrap();
    assert_eq!(report.end, Some(RunEnd::Shutdown));
    assert_eq!(report.commands_applied, 3);
    assert_eq!(report.watchdog_stops, 1, "one silence, one stop");
    assert_eq!(
        report.connections, 1,
        "2 s of silence is below the 3 s link timeout"
    );

    let log = log.lines();
    let last_apply = events(&log, "apply").last().unwrap()["t_ms"]
        .as_f64()
        .unwrap();
    let stops = events(&log, "stop");
    let wd: Vec<_> = stops.iter().filter(|l| l["reason"] == "watchdog").collect();
    assert_eq!(wd.len(), 1);
    assert_eq!(wd[0]["deadline_ms"], 300);
    let gap = wd[0]["t_ms"].as_f64().unwrap() - last_apply;
    assert!(
        (300.0..330.0).contains(&gap),
        "stop {gap} ms after the last command"
    );
    // After the silence starts, frames keep going out one per deadline (no answer to wait for).
    let seen = server.kill();
    let sent = seen.lock().unwrap().frames.len();
    assert!((6..=12).contains(&sent), "{sent} frames in 2 s");
}

#[tokio::test(flavor = "current_thread", start_paused = true)]
async fn the_client_reconnects_to_a_restarted_server_and_drives_again() {
    let first = FakeServer::start("127.0.0.1:0", Behaviour::DropAfter(3), u64::MAX).await;
    let addr = first.addr;
    let log = SharedLog::default();
    let restarted = Arc::new(Notify::new());
    let second_seen: Arc<Mutex<Option<Arc<Mutex<Seen>>>>> = Arc::default();
    // The server dies after 3 answers (first connection dropped, listener closed), stays down
    // for 1 s, then comes back on the same port; the run ends after 3 answers from it.
    let orchestrate = {
        let (restarted, second_seen) = (restarted.clone(), second_seen.clone());
        async move {
            loop {
                tokio::time::sleep(Duration::from_millis(50)).await;
                if first.seen.lock().unwrap().frames.len() >= 4 {
                    break;
                }
            }
            let first_seen = first.kill();
            tokio::time::sleep(Duration::from_secs(1)).await;
            let second = FakeServer::start(&addr.to_string(), Behaviour::Answer, 3).await;
            *second_seen.lock().unwrap() = Some(second.seen.clone());
            second.answered.notified().await;
            // Let the client apply the third answer before it is told to stop.
            tokio::time::sleep(Duration::from_millis(10)).await;
            restarted.notify_one();
            (first_seen, second)
        }
    };
    let orchestrator = tokio::spawn(orchestrate);
    let shutdown = async move { restarted.notified().await };
    let report = run(
        config(format!("ws://{addr}/v1/stream")),
        hello(),
        CountingSource::endless(),
        Box::new(LogActuator::new(Box::new(log.clone()))),
        shutdown,
    )
    .await
    .unwrap();
    let (first_seen, second) = orchestrator.await.unwrap();
    assert_eq!(report.connections, 2);
    assert!(report.commands_applied >= 6, "{report:?}");
    assert!(report.link_down_stops >= 1);

    let log = log.lines();
    let down = log
        .iter()
        .position(|l| l["reason"] == "link_down")
        .expect("a link_down stop");
    let applied_after = log[down..].iter().filter(|l| l["event"] == "apply").count();
    assert!(applied_after >= 3, "commands applied after the restart");
    // Sequence numbers keep increasing across the reconnection.
    let seqs: Vec<u64> = events(&log, "apply")
        .iter()
        .map(|l| l["seq"].as_u64().unwrap())
        .collect();
    assert!(seqs.windows(2).all(|w| w[1] > w[0]), "{seqs:?}");
    // The hello went out again, with the token.
    let second_seen = second.seen.lock().unwrap();
    assert_eq!(second_seen.hellos, vec![hello()]);
    assert_eq!(second_seen.auth[0], Some(format!("Bearer {TOKEN}")));
    let first_last = first_seen.lock().unwrap().frames.last().unwrap().0.seq;
    assert!(second_seen.frames[0].0.seq > first_last);
}

#[tokio::test(flavor = "current_thread", start_paused = true)]
async fn a_wrong_token_and_a_rejected_hello_are_fatal_and_leave_the_car_stopped() {
    let server = FakeServer::start("127.0.0.1:0", Behaviour::Answer, u64::MAX).await;
    let mut c = config(server.url());
    c.token = Some("wrong".into());
    let log = SharedLog::default();
    let err = run(
        c,
        hello(),
        CountingSource::endless(),
        Box::new(LogActuator::new(Box::new(log.clone()))),
        std::future::pending(),
    )
    .await
    .unwrap_err();
    assert!(matches!(err, ClientError::Unauthorized(401)), "{err}");
    let lines = log.lines();
    assert_eq!(lines.last().unwrap()["event"], "stop");
    assert!(events(&lines, "apply").is_empty());

    let server = FakeServer::start("127.0.0.1:0", Behaviour::RejectHello, u64::MAX).await;
    let err = run(
        config(server.url()),
        hello(),
        CountingSource::endless(),
        Box::new(LogActuator::new(Box::new(SharedLog::default()))),
        std::future::pending(),
    )
    .await
    .unwrap_err();
    match err {
        ClientError::HelloRejected { code, message } => {
            assert_eq!(code, "bad_hello");
            assert_eq!(message, "no such region");
        }
        other => panic!("expected a rejected hello, got {other}"),
    }
}

#[tokio::test(flavor = "current_thread", start_paused = true)]
async fn no_server_at_all_gives_up_after_max_attempts_with_backoff() {
    // Bind then drop a listener to get a port nobody listens on.
    let port = TcpListener::bind("127.0.0.1:0")
        .await
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let mut c = config(format!("ws://127.0.0.1:{port}/v1/stream"));
    c.max_attempts = Some(4);
    let start = tokio::time::Instant::now();
    let err = run(
        c,
        hello(),
        CountingSource::endless(),
        Box::new(LogActuator::new(Box::new(SharedLog::default()))),
        std::future::pending(),
    )
    .await
    .unwrap_err();
    assert!(
        matches!(err, ClientError::GaveUp { attempts: 4, .. }),
        "{err}"
    );
    // Three backoff delays between four attempts: ceilings 200 + 400 + 800 ms, each at least
    // half its ceiling.
    let waited = start.elapsed();
    assert!(
        waited >= Duration::from_millis(700) && waited <= Duration::from_millis(1400),
        "{waited:?}"
    );
}

#[tokio::test(flavor = "current_thread", start_paused = true)]
async fn bad_urls_are_refused_before_connecting() {
    for url in ["http://127.0.0.1:1/v1/stream", "127.0.0.1:1"] {
        let err = run(
            config(url.into()),
            hello(),
            CountingSource::endless(),
            Box::new(LogActuator::new(Box::new(SharedLog::default()))),
            std::future::pending(),
        )
        .await
        .unwrap_err();
        assert!(matches!(err, ClientError::BadUrl { .. }), "{url}: {err}");
    }
}

/// Encoders that measure 0.2 m/s (the commands say 0.3) and a gyro that says the car holds
/// its heading (the commands steer left): a live camera's frames carry the measured path,
/// straight at 0.2 m/s from the first frame, tagged `encoders_gyro`.
#[tokio::test(flavor = "current_thread", start_paused = true)]
async fn a_cars_sensors_replace_the_commanded_motion_on_its_frames() {
    use groundnav_car::sensors::{DistanceSensor, HeadingSensor, Sensors, Travel};
    struct Wheels(tokio::time::Instant);
    impl DistanceSensor for Wheels {
        fn travel(&self) -> Option<Travel> {
            Some(Travel {
                metres: 0.2 * self.0.elapsed().as_secs_f64(),
                signed: true,
            })
        }
    }
    struct Gyro;
    impl HeadingSensor for Gyro {
        fn heading_rad(&self) -> Option<f64> {
            Some(0.25)
        }
    }
    let sensors = Sensors {
        distance: Some(Box::new(Wheels(tokio::time::Instant::now()))),
        heading: Some(Box::new(Gyro)),
    };
    let headers = live_camera_headers(sensors).await;
    assert!(
        headers
            .iter()
            .all(|h| h.pose_source == Some(groundnav_protocol::PoseSource::EncodersGyro)),
        "{headers:?}"
    );
    for (k, h) in headers.iter().enumerate() {
        let expected = 1.0 + 0.2 * 0.1 * k as f64;
        assert!(
            (h.pose.x_m - expected).abs() < 1e-6 && h.pose.y_m == 2.0 && h.pose.yaw_rad == 0.0,
            "frame {k}: {:?}, expected x {expected}",
            h.pose
        );
    }
}
