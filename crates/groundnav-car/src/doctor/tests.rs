use super::*;
use crate::actuator::ActuatorError;
use crate::source::FolderSource;
use futures_util::StreamExt;
use groundnav_protocol::Pose;

fn jpeg(w: u16, h: u16) -> Vec<u8> {
    let mut out = Vec::new();
    let pixels = vec![90u8; usize::from(w) * usize::from(h) * 3];
    jpeg_encoder::Encoder::new(&mut out, 80)
        .encode(&pixels, w, h, jpeg_encoder::ColorType::Rgb)
        .unwrap();
    out
}

const ORIGIN: Pose = Pose {
    x_m: 0.0,
    y_m: 0.0,
    yaw_rad: 0.0,
};

#[test]
fn the_camera_check_reads_one_frame_and_its_size() {
    assert_eq!(jpeg_size(&jpeg(64, 48)), Some((64, 48)));
    assert_eq!(jpeg_size(b"\xFF\xD8\xFF\xD9"), None);
    let d = tempfile::tempdir().unwrap();
    std::fs::write(d.path().join("a.jpg"), jpeg(64, 48)).unwrap();
    let mut s = FolderSource::open(d.path(), ORIGIN, true).unwrap();
    let ok = check_camera(&mut s, 64, 48);
    assert_eq!(ok.status, Status::Ok, "{ok}");
    assert!(ok.message.starts_with("one 64x48 JPEG frame"), "{ok}");
    let wrong = check_camera(&mut s, 640, 480);
    assert_eq!(wrong.status, Status::Fail);
    assert!(
        wrong
            .message
            .contains("gives 64x48 but the mission's camera is 640x480"),
        "{wrong}"
    );
    std::fs::write(d.path().join("a.jpg"), b"not an image").unwrap();
    let bad = check_camera(&mut s, 64, 48);
    assert_eq!(bad.status, Status::Fail);
    assert!(bad.message.contains("not a JPEG or PNG"), "{bad}");
}

#[test]
fn io_errors_become_advice() {
    let e = std::io::Error::from_raw_os_error(121);
    let m = explain_io("/dev/i2c-1 at 0x14", &e);
    assert!(m.starts_with("/dev/i2c-1 at 0x14: "), "{m}");
    assert!(m.contains("no device answered"), "{m}");
    let m = explain_io("/dev/i2c-1", &std::io::Error::from_raw_os_error(13));
    assert!(m.contains("usermod -aG i2c"), "{m}");
    let m = explain_io("x", &std::io::Error::other("odd"));
    assert_eq!(m, "x: odd");
}

/// Records the steering, speed and pan it is given.
#[derive(Default)]
struct Recorder {
    calls: Vec<(&'static str, f64, f64)>,
}

impl Actuator for Recorder {
    fn apply(&mut self, c: &DriveCommand) -> Result<(), ActuatorError> {
        self.calls.push(("apply", c.steering_rad, c.speed_m_s));
        Ok(())
    }
    fn stop(&mut self, _: &StopReason) -> Result<(), ActuatorError> {
        self.calls.push(("stop", 0.0, 0.0));
        Ok(())
    }
    fn point_camera(&mut self, pan_rad: f64) -> Result<(), ActuatorError> {
        self.calls.push(("pan", pan_rad, 0.0));
        Ok(())
    }
}

#[test]
fn the_sweep_goes_left_then_right_at_rest_and_stops() {
    let a = sweep_angles(0.8);
    let want = [
        0.0, 0.1, 0.2, 0.3, 0.4, 0.3, 0.2, 0.1, 0.0, -0.1, -0.2, -0.3, -0.4, -0.3, -0.2, -0.1, 0.0,
    ];
    assert_eq!(a.len(), want.len());
    for (x, y) in a.iter().zip(want) {
        assert!((x - y).abs() < 1e-12, "{a:?}");
    }
    let mut r = Recorder::default();
    let c = sweep(&mut r, 0.8, Some(1.0), Duration::ZERO);
    assert_eq!(c.status, Status::Ok, "{c}");
    assert_eq!(r.calls.len(), 2 * want.len() + 1);
    assert_eq!(
        r.calls[8],
        ("pan", 0.5, 0.0),
        "pan follows at 0.4 / 0.8 of 1 rad"
    );
    assert_eq!(r.calls[9], ("apply", 0.4, 0.0), "speed 0 throughout");
    assert!(r.calls.iter().all(|c| c.2 == 0.0));
    assert_eq!(r.calls.last().unwrap().0, "stop");
}

#[test]
fn http_dates_and_the_clock() {
    assert_eq!(parse_http_date("Thu, 01 Jan 1970 00:00:00 GMT"), Some(0));
    assert_eq!(
        parse_http_date("Fri, 25 Dec 2026 02:03:00 GMT"),
        Some(1_798_164_180_000)
    );
    assert_eq!(parse_http_date("Fri, 25 Dec 2026 02:03:00 CET"), None);
    assert_eq!(parse_http_date("yesterday"), None);
    let now = 1_798_164_180_000;
    assert_eq!(check_clock(now + 1500, Some(now)).status, Status::Ok);
    let off = check_clock(now - 5000, Some(now));
    assert_eq!(off.status, Status::Warn);
    assert!(off.message.contains("-5.0 s from the server's"), "{off}");
    assert_eq!(check_clock(1000, Some(now)).status, Status::Fail);
    assert_eq!(check_clock(now, None).status, Status::Warn);
}

#[tokio::test]
async fn healthz_is_fetched_with_the_servers_date_and_a_dead_port_is_named() {
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let addr = listener.local_addr().unwrap();
    let server = tokio::spawn(async move {
        let (mut tcp, _) = listener.accept().await.unwrap();
        let mut req = vec![0u8; 1024];
        let n = tcp.read(&mut req).await.unwrap();
        let req = String::from_utf8_lossy(&req[..n]).into_owned();
        tcp.write_all(
            b"HTTP/1.1 200 OK\r\ncontent-length: 2\r\ndate: Fri, 25 Dec 2026 02:03:00 GMT\r\n\r\nok",
        )
        .await
        .unwrap();
        req
    });
    let url = format!("ws://{addr}/v1/stream");
    let (check, h) = check_healthz(&url, Duration::from_secs(5)).await;
    assert_eq!(check.status, Status::Ok, "{check}");
    assert_eq!(
        h,
        Some(Healthz {
            status: 200,
            server_unix_ms: Some(1_798_164_180_000)
        })
    );
    assert!(
        server
            .await
            .unwrap()
            .starts_with("GET /healthz HTTP/1.1\r\n")
    );
    // Nothing listens there any more.
    let (dead, _) = check_healthz(&url, Duration::from_secs(5)).await;
    assert_eq!(dead.status, Status::Fail);
    assert!(
        dead.message.contains("is `groundnav serve` running"),
        "{dead}"
    );
    let (skip, _) = check_healthz("wss://example.org/v1/stream", Duration::from_secs(1)).await;
    assert_eq!(skip.status, Status::Skipped);
}

/// A one-connection stream server: reads the hello, answers `answer`, and returns the text
/// messages it got.
async fn fake_stream(answer: &'static str) -> (String, tokio::task::JoinHandle<Vec<String>>) {
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let url = format!("ws://{}/v1/stream", listener.local_addr().unwrap());
    let task = tokio::spawn(async move {
        let (tcp, _) = listener.accept().await.unwrap();
        let mut ws = tokio_tungstenite::accept_async(tcp).await.unwrap();
        let mut got = Vec::new();
        while let Some(Ok(msg)) = ws.next().await {
            if let tokio_tungstenite::tungstenite::Message::Text(t) = msg {
                got.push(t.to_string());
                if got.len() == 1 {
                    ws.send(tokio_tungstenite::tungstenite::Message::text(answer))
                        .await
                        .unwrap();
                }
            }
        }
        got
    });
    (url, task)
}

#[tokio::test]
async fn the_hello_check_opens_a_session_and_says_bye_or_names_the_refusal() {
    let hello = r#"{"type":"hello","protocol":1,"car_id":"c1"}"#;
    let (url, server) =
        fake_stream(r#"{"type":"ready","session":"s-7","protocol":1,"models_version":"m"}"#).await;
    let check = check_hello(&SessionConfig::new(url), "c1", hello).await;
    assert_eq!(check.status, Status::Ok, "{check}");
    assert!(check.message.contains("session s-7"), "{check}");
    let got = server.await.unwrap();
    assert_eq!(
        got,
        vec![hello.to_string(), r#"{"type":"bye"}"#.to_string()]
    );

    let (url, _server) = fake_stream(
        r#"{"type":"error","code":"bad_hello","message":"region g1 outside the area"}"#,
    )
    .await;
    let check = check_hello(&SessionConfig::new(url), "c1", hello).await;
    assert_eq!(check.status, Status::Fail);
    assert!(
        check
            .message
            .contains("rejected the hello: bad_hello: region g1 outside the area"),
        "{check}"
    );
}
