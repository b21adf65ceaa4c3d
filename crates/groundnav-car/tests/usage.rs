//! The binary: its flags, its errors on bad input, and one end-to-end drive against a fake
//! server (a folder of three images, commands written to a log file).

use futures_util::{SinkExt, StreamExt};
use groundnav_protocol::{ClientMessage, PROTOCOL_VERSION, ServerMessage, decode_frame};
use std::path::Path;
use std::process::{Command, Output};
use tokio_tungstenite::tungstenite::Message;

fn car() -> Command {
    Command::new(env!("CARGO_BIN_EXE_groundnav-car"))
}

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

const MISSION: &str = r#"{
  "camera": {"width":640,"height":480,"fx":532,"fy":532,"cx":320,"cy":240,"height_m":0.1,"pitch_rad":0.1},
  "mission": {"formula":"<>g1","regions":{"g1":{"min_x_m":1,"min_y_m":1,"max_x_m":1.5,"max_y_m":1.5}},
              "area":{"min_x_m":0,"min_y_m":0,"max_x_m":4,"max_y_m":3}}
}"#;

fn setup(dir: &Path, frames: usize) {
    std::fs::write(dir.join("mission.json"), MISSION).unwrap();
    let frames_dir = dir.join("frames");
    std::fs::create_dir(&frames_dir).unwrap();
    let mut csv = String::from("file,x_m,y_m,yaw_rad\n");
    for i in 0..frames {
        let name = format!("{i:04}.jpg");
        std::fs::write(frames_dir.join(&name), b"\xFF\xD8\xFF\xE0fake jpeg").unwrap();
        csv.push_str(&format!("{name},{},0,0\n", i as f64 * 0.5));
    }
    std::fs::write(frames_dir.join("poses.csv"), csv).unwrap();
}

#[test]
fn help_lists_the_flags() {
    let out = car().arg("--help").output().unwrap();
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    for flag in [
        "--server",
        "--token",
        "GROUNDNAV_TOKEN",
        "--car-id",
        "--source",
        "--mission",
        "--actuator",
        "--config",
        "--deadline-ms",
        "--fps",
        "--record",
        "doctor",
        "stdin-mjpeg",
        "robot-hat",
    ] {
        assert!(text.contains(flag), "--help lacks {flag}");
    }
}

#[test]
fn missing_flags_and_bad_inputs_fail_clearly() {
    let out = car()
        .args(["--server", "ws://127.0.0.1:1/v1/stream"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2), "clap's usage error");
    assert!(stderr(&out).contains("--source"));

    let d = tempfile::tempdir().unwrap();
    setup(d.path(), 1);
    let invoke = |mission: &str, source: &str, extra: &[&str]| {
        let mut c = car();
        c.current_dir(d.path())
            .args(["--server", "ws://127.0.0.1:1/v1/stream", "--car-id", "c1"])
            .args(["--source", source, "--mission", mission])
            .args(extra)
            .env_remove("GROUNDNAV_TOKEN");
        c.output().unwrap()
    };
    let base = |extra: &[&str]| invoke("mission.json", "frames", extra);
    let out = invoke("nope.json", "frames", &[]);
    assert_eq!(out.status.code(), Some(1));
    assert!(
        stderr(&out).contains("--mission nope.json"),
        "{}",
        stderr(&out)
    );

    let out = base(&["--actuator", "pca9685"]);
    assert_eq!(out.status.code(), Some(1));
    assert!(stderr(&out).contains("needs --config"), "{}", stderr(&out));

    // A mission declaring more pan than the configured servo turns, or a pan servo the
    // config does not have, is refused before anything moves.
    let example = Path::new(env!("CARGO_MANIFEST_DIR")).join("car.example.json");
    let panned = MISSION.replace(r#""pitch_rad":0.1"#, r#""pitch_rad":0.1,"max_pan_rad":1.2"#);
    std::fs::write(d.path().join("panned.json"), panned).unwrap();
    let mut with_pan: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&example).unwrap()).unwrap();
    with_pan["pca9685"]["pan"] = serde_json::json!({
        "channel": 1, "centre_us": 1500, "left_us": 2100, "right_us": 900, "max_pan_rad": 1.0
    });
    std::fs::write(d.path().join("with-pan.json"), with_pan.to_string()).unwrap();
    let out = invoke(
        "panned.json",
        "frames",
        &["--actuator", "pca9685", "--config", "with-pan.json"],
    );
    assert_eq!(out.status.code(), Some(1));
    assert!(
        stderr(&out).contains("more than the pan servo's max_pan_rad 1"),
        "{}",
        stderr(&out)
    );
    // The example config has no pan servo.
    let out = invoke(
        "panned.json",
        "frames",
        &[
            "--actuator",
            "pca9685",
            "--config",
            example.to_str().unwrap(),
        ],
    );
    assert_eq!(out.status.code(), Some(1));
    assert!(
        stderr(&out).contains("has no pan servo (pca9685.pan)"),
        "{}",
        stderr(&out)
    );

    let out = base(&["--actuator", "servo"]);
    assert!(
        stderr(&out).contains("expected log, log:FILE, pca9685 or robot-hat"),
        "{}",
        stderr(&out)
    );

    let out = base(&["--pose", "1,2"]);
    assert!(
        stderr(&out).contains("three finite numbers"),
        "{}",
        stderr(&out)
    );

    let out = base(&["--fps", "0"]);
    assert!(stderr(&out).contains("--fps"), "{}", stderr(&out));

    if !cfg!(feature = "v4l2") {
        let out = invoke("mission.json", "v4l2:/dev/video0", &[]);
        assert!(stderr(&out).contains("no V4L2 support"), "{}", stderr(&out));
    }

    // Nothing listens on port 1: connection refused, then it gives up after 2 attempts.
    let out = base(&["--max-attempts", "2", "--log-level", "error"]);
    assert_eq!(out.status.code(), Some(1));
    assert!(stderr(&out).contains("gave up after 2"), "{}", stderr(&out));
}

/// A one-connection fake server: checks the token, answers ready, then a command per frame
/// (`steering_rad` = seq / 10). Returns the frame seqs and x poses it saw.
async fn fake_server(listener: tokio::net::TcpListener) -> Vec<(u64, f64)> {
    let (tcp, _) = listener.accept().await.unwrap();
    let check = |req: &tokio_tungstenite::tungstenite::handshake::server::Request, resp| {
        assert_eq!(
            req.headers().get("authorization").unwrap(),
            "Bearer tok-1",
            "token from GROUNDNAV_TOKEN"
        );
        Ok(resp)
    };
    let mut ws = tokio_tungstenite::accept_hdr_async(tcp, check)
        .await
        .unwrap();
    let mut seen = Vec::new();
    while let Some(Ok(msg)) = ws.next().await {
        match msg {
            Message::Text(t) => match serde_json::from_str::<ClientMessage>(t.as_str()).unwrap() {
                ClientMessage::Hello(h) => {
                    assert_eq!(h.car_id, "car-9");
                    let ready = ServerMessage::Ready {
                        session: "s".into(),
                        protocol: PROTOCOL_VERSION,
                        models_version: "t".into(),
                    };
                    ws.send(Message::text(serde_json::to_string(&ready).unwrap()))
                        .await
                        .unwrap();
                }
                ClientMessage::Bye => break,
            },
            Message::Binary(b) => {
                let (h, _) = decode_frame(&b).unwrap();
                seen.push((h.seq, h.pose.x_m));
                let cmd = serde_json::json!({"type":"command","seq":h.seq,
                    "steering_rad": h.seq as f64 / 10.0,"speed_m_s":0.25,"stop":false,
                    "reason":"tracking","goals_reached":[],"plan_version":1,
                    "frames_dropped":0,"server_ms":1.0});
                ws.send(Message::text(cmd.to_string())).await.unwrap();
            }
            _ => {}
        }
    }
    seen
}

#[test]
fn it_drives_a_folder_against_a_server_and_logs_every_command() {
    let d = tempfile::tempdir().unwrap();
    setup(d.path(), 3);
    // The server runs on its own thread and runtime while this thread waits for the binary.
    let listener = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    listener.set_nonblocking(true).unwrap();
    let port = listener.local_addr().unwrap().port();
    let server = std::thread::spawn(move || {
        let rt = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()
            .unwrap();
        rt.block_on(async {
            let listener = tokio::net::TcpListener::from_std(listener).unwrap();
            fake_server(listener).await
        })
    });
    let out = car()
        .current_dir(d.path())
        .args(["--server", &format!("ws://127.0.0.1:{port}/v1/stream")])
        .args([
            "--car-id",
            "car-9",
            "--source",
            "frames",
            "--mission",
            "mission.json",
        ])
        .args(["--actuator", "log:commands.jsonl", "--fps", "20"])
        .args(["--record", "rec"])
        .env("GROUNDNAV_TOKEN", "tok-1")
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", stderr(&out));
    let seen = server.join().unwrap();
    assert_eq!(seen, vec![(1, 0.0), (2, 0.5), (3, 1.0)]);
    let log = std::fs::read_to_string(d.path().join("commands.jsonl")).unwrap();
    let lines: Vec<serde_json::Value> = log
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    let events: Vec<(String, String)> = lines
        .iter()
        .map(|l| {
            (
                l["event"].as_str().unwrap().to_string(),
                l["reason"].as_str().unwrap().to_string(),
            )
        })
        .collect();
    assert_eq!(
        events,
        [
            ("stop", "startup"),
            ("apply", "tracking"),
            ("apply", "tracking"),
            ("apply", "tracking"),
            ("stop", "source_ended"),
        ]
        .map(|(a, b)| (a.to_string(), b.to_string()))
    );
    assert_eq!(lines[2]["steering_rad"], 0.2);
    assert_eq!(lines[2]["speed_m_s"], 0.25);
    // --record wrote the same commands, and frames and poses that replay as the source's.
    let recorded = std::fs::read_to_string(d.path().join("rec/commands.jsonl")).unwrap();
    assert_eq!(recorded.lines().count(), 5);
    let origin = groundnav_protocol::Pose {
        x_m: 9.0,
        y_m: 9.0,
        yaw_rad: 9.0,
    };
    let original =
        groundnav_car::FolderSource::open(&d.path().join("frames"), origin, false).unwrap();
    let replay = groundnav_car::FolderSource::open(&d.path().join("rec"), origin, false).unwrap();
    let poses = |s: &groundnav_car::FolderSource| -> Vec<groundnav_protocol::Pose> {
        s.files().iter().map(|(_, p)| *p).collect()
    };
    assert_eq!(poses(&replay), poses(&original));
    for ((a, _), (b, _)) in replay.files().iter().zip(original.files()) {
        assert_eq!(std::fs::read(a).unwrap(), std::fs::read(b).unwrap());
    }
}

#[test]
fn doctor_says_what_works_and_what_fails() {
    let d = tempfile::tempdir().unwrap();
    setup(d.path(), 1);
    // Nothing listens on port 1: the server checks fail; the folder and the log actuator work.
    let run = |first: &str| {
        car()
            .current_dir(d.path())
            .args([
                first,
                "--server",
                "ws://127.0.0.1:1/v1/stream",
                "--car-id",
                "c1",
            ])
            .args(["--source", "frames", "--mission", "mission.json"])
            .output()
            .unwrap()
    };
    let out = run("doctor");
    assert_eq!(out.status.code(), Some(1), "{}", stderr(&out));
    let text = String::from_utf8_lossy(&out.stdout).into_owned();
    let tags: Vec<&str> = text.lines().map(|l| &l[..12]).collect();
    assert_eq!(
        tags,
        [
            "ok   camera ",
            "ok   bus    ",
            "skip servos ",
            "skip gyro   ",
            "skip encoder",
            "FAIL server ",
            "FAIL hello  ",
            "WARN clock  "
        ],
        "{text}"
    );
    assert!(text.contains("is `groundnav serve` running"), "{text}");
    assert!(
        stderr(&out).contains("2 check(s) failed"),
        "{}",
        stderr(&out)
    );
    let out = run("--sweep");
    assert!(stderr(&out).contains("--sweep is for `groundnav-car doctor`"));

    // A config with a gyro and an encoder on a machine with neither bus: both fail, in words.
    std::fs::write(
        d.path().join("car.json"),
        r#"{"gyro": {}, "encoders": {"wheels": [{"a_gpio": 6}], "ticks_per_m": 500}}"#,
    )
    .unwrap();
    let out = car()
        .current_dir(d.path())
        .args([
            "doctor",
            "--server",
            "ws://127.0.0.1:1/v1/stream",
            "--car-id",
            "c1",
        ])
        .args([
            "--source",
            "frames",
            "--mission",
            "mission.json",
            "--config",
            "car.json",
        ])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout).into_owned();
    let line = |tag: &str| {
        text.lines()
            .find(|l| l.starts_with(tag))
            .unwrap_or("")
            .to_string()
    };
    assert!(line("FAIL gyro").to_lowercase().contains("i2c"), "{text}");
    assert!(line("FAIL encoder").contains("GPIO"), "{text}");
}
