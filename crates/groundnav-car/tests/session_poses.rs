//! The poses a session sends and records: a live camera's dead reckoning, the car's sensors in
//! its place, and `--record`; against the fake server, on tokio's paused clock.

mod common;

use common::*;
use groundnav_car::{ClientError, LogActuator};
use groundnav_protocol::{FrameHeader, Pose};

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
