//! The closed-loop simulated drive against a real server on 127.0.0.1: the summary agrees with
//! the trajectory it wrote, and a server killed mid-drive stops the car, which drives on once
//! the server is back.

use groundnav_drive::{self as drive, DriveConfig, link::Progress, server::LocalServer};
use serde_json::Value;
use std::sync::Arc;
use std::time::Duration;

fn read_json(path: &std::path::Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

fn f(v: &Value) -> f64 {
    v.as_f64().unwrap()
}

/// Collision events recomputed from the written files alone: the footprint disc against the
/// cells of `map_true.png` (a cell counts when its centre lies within the disc), counting the
/// sub-steps where contact begins.
fn recount_collisions(traj: &Value, map: &image::GrayImage) -> usize {
    let res = f(&traj["true_map"]["resolution_m"]);
    let (min_x, max_y) = (
        f(&traj["true_map"]["min_x_m"]),
        f(&traj["true_map"]["max_y_m"]),
    );
    let radius = f(&traj["car"]["radius_m"]);
    let hits = |x: f64, y: f64| {
        let (w, h) = (map.width() as i64, map.height() as i64);
        let n = (radius / res).ceil() as i64 + 1;
        let (c0, r0) = (
            ((x - min_x) / res).floor() as i64,
            ((max_y - y) / res).floor() as i64,
        );
        for r in r0 - n..=r0 + n {
            for c in c0 - n..=c0 + n {
                let cx = min_x + (c as f64 + 0.5) * res;
                let cy = max_y - (r as f64 + 0.5) * res;
                if (cx - x).hypot(cy - y) > radius {
                    continue;
                }
                if c < 0 || r < 0 || c >= w || r >= h {
                    return true;
                }
                if map.get_pixel(c as u32, r as u32).0[0] == 0 {
                    return true;
                }
            }
        }
        false
    };
    let start = &traj["steps"][0]["truth"];
    let mut contact = hits(f(&start[0]), f(&start[1]));
    let mut events = 0;
    for p in traj["path"].as_array().unwrap() {
        let now = hits(f(&p["x_m"]), f(&p["y_m"]));
        if now && !contact {
            events += 1;
        }
        contact = now;
    }
    events
}

#[test]
fn a_short_drive_writes_a_summary_consistent_with_its_trajectory() {
    let dir = tempfile::tempdir().unwrap();
    let mut cfg = DriveConfig::new(2);
    cfg.max_frames = 40;
    cfg.keep_frames = Some(dir.path().join("frames"));
    let outcome = drive::run(&cfg).unwrap();
    drive::write_outputs(&outcome, dir.path()).unwrap();
    let summary = read_json(&dir.path().join("summary.json"));
    let traj = read_json(&dir.path().join("trajectory.json"));
    let map = image::open(dir.path().join("map_true.png"))
        .unwrap()
        .to_luma8();
    for name in ["drive.png", "map_true.png"] {
        assert!(dir.path().join(name).is_file(), "{name} written");
    }
    let steps = traj["steps"].as_array().unwrap();
    assert!(!steps.is_empty() && steps.len() <= 40);
    // Frames: every frame handed out was sent (one in flight, none dropped while waiting).
    assert_eq!(summary["frames"].as_u64().unwrap(), steps.len() as u64);
    let dt = f(&traj["dt_s"]);
    assert!((f(&summary["sim_time_s"]) - (steps.len() - 1) as f64 * dt).abs() < 1e-9);
    // Every frame sent was kept, as the 640x480 JPEG sent and its true floor mask.
    let frames = dir.path().join("frames");
    for (n, step) in steps.iter().enumerate() {
        let jpeg = image::open(frames.join(format!("frame-{n:04}.jpg"))).unwrap();
        let floor = image::open(frames.join(format!("floor-{n:04}.png")))
            .unwrap()
            .to_luma8();
        assert_eq!((jpeg.width(), jpeg.height()), (640, 480));
        assert_eq!(floor.dimensions(), (640, 480));
        assert!(floor.pixels().all(|p| p[0] == 0 || p[0] == 255));
        let place = read_json(&frames.join(format!("place-{n:04}.json")));
        // Where the frame was taken: the car's true pose of the step that sent it.
        let truth = &step["truth"];
        let car = &place["car"];
        assert!(
            (f(&car["x_m"]) - f(&truth[0])).abs() < 1e-9
                && (f(&car["y_m"]) - f(&truth[1])).abs() < 1e-9,
            "place-{n:04}.json {car} against the step's truth {truth}"
        );
    }
    // A JPEG, a floor mask and a place per frame, nothing else.
    assert_eq!(std::fs::read_dir(&frames).unwrap().count(), 3 * steps.len());
    // The report's mission: s, g1, g2, g3.
    assert_eq!(summary["goals_total"], 4);
    // Collisions recomputed from trajectory.json against map_true.png.
    let recount = recount_collisions(&traj, &map);
    assert_eq!(summary["collisions"].as_u64().unwrap() as usize, recount);
    assert_eq!(traj["collisions"].as_array().unwrap().len(), recount);
    // The car drove (the server answered with commands that move it).
    assert!(f(&summary["distance_m"]) > 0.2, "{summary}");
    let applied = traj["events"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|e| e["kind"] == "apply")
        .count();
    assert!(applied >= 10, "{applied} commands applied");
    // Every goal the server reports reached was entered by the true pose of the frame it
    // answered, within that frame's odometry error (the server only knows odometry) + 2 cm.
    let names = summary["goals_reached_names"].as_array().unwrap();
    assert_eq!(
        summary["goals_reached"].as_u64().unwrap() as usize,
        names.len()
    );
    for name in names {
        let name = name.as_str().unwrap();
        let first = traj["commands"]
            .as_array()
            .unwrap()
            .iter()
            .find(|c| {
                c["goals_reached"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .any(|g| g == name)
            })
            .unwrap();
        let step = &steps[first["frames"].as_u64().unwrap() as usize - 1];
        let (t, o) = (&step["truth"], &step["odometry"]);
        let err = (f(&t[0]) - f(&o[0])).hypot(f(&t[1]) - f(&o[1]));
        let r = &traj["regions"][name];
        let m = err + 0.02;
        let (x, y) = (f(&t[0]), f(&t[1]));
        assert!(
            x >= f(&r["min_x_m"]) - m
                && x <= f(&r["max_x_m"]) + m
                && y >= f(&r["min_y_m"]) - m
                && y <= f(&r["max_y_m"]) + m,
            "{name} reported at ({x:.2}, {y:.2}), region {r}"
        );
    }
}

#[test]
fn a_server_killed_mid_drive_stops_the_car_which_drives_on_when_it_returns() {
    let server = LocalServer::start(([127, 0, 0, 1], 0).into()).unwrap();
    let addr = server.addr();
    let progress = Arc::new(Progress::new());
    let mut cfg = DriveConfig::new(3);
    cfg.server = Some(server.stream_url());
    cfg.max_frames = 45;
    cfg.answer_grace = Duration::from_millis(800);
    cfg.backoff_max = Duration::from_millis(300);
    cfg.progress = Some(progress.clone());
    let deadline_ms = cfg.deadline.as_millis() as f64;
    let handle = std::thread::spawn(move || drive::run(&cfg).unwrap());
    while progress.commands() < 6 && !handle.is_finished() {
        std::thread::sleep(Duration::from_millis(20));
    }
    assert!(!handle.is_finished(), "the drive ended before the kill");
    let kill_ms = progress.now_ms();
    server.kill();
    std::thread::sleep(Duration::from_millis(1500));
    let restart_ms = progress.now_ms();
    let _server = LocalServer::start(addr).unwrap();
    let outcome = handle.join().unwrap();
    let r = &outcome.record;
    // Stopped within the watchdog deadline of the kill (measured on the real clock; the link
    // drops at once, so this is generous slack).
    let stop = r
        .events
        .iter()
        .find(|e| e.kind == "stop" && e.real_ms >= kill_ms)
        .expect("a stop after the kill");
    let stopped_after = stop.real_ms - kill_ms;
    assert!(
        stopped_after <= deadline_ms + 200.0,
        "stopped {stopped_after:.0} ms after the kill ({})",
        stop.reason
    );
    assert!(matches!(stop.reason.as_str(), "link_down" | "watchdog"));
    // While the server was gone the car stood still.
    let down: Vec<_> = r
        .steps
        .iter()
        .filter(|s| s.real_ms > stop.real_ms + 50.0 && s.real_ms < restart_ms)
        .collect();
    assert!(
        !down.is_empty(),
        "frames were taken while the server was down"
    );
    // (The first of them may still carry the last command answered before the kill.)
    for s in down.iter().skip(1) {
        assert_eq!(s.decided_by, "no_answer");
        assert_eq!(s.control.speed_m_s, 0.0);
    }
    // Commands again after the restart, and the car moves by them.
    let resumed = r
        .events
        .iter()
        .find(|e| e.kind == "apply" && e.real_ms > restart_ms)
        .expect("commands after the restart");
    let at_resume = r
        .steps
        .iter()
        .find(|s| s.real_ms >= resumed.real_ms)
        .expect("frames after the restart");
    let last = r.steps.last().unwrap();
    let moved = (last.truth[0] - at_resume.truth[0]).hypot(last.truth[1] - at_resume.truth[1]);
    assert!(moved > 0.1, "moved {moved:.3} m after the restart");
    assert!(outcome.summary.stops.get("link_down").copied().unwrap_or(0) >= 1);
}

/// `models`: the server started in the drive's process uses the given model file. The default
/// models written to a file drive exactly as the embedded ones; a file that is not a model is an
/// error naming it; models with a given server are refused.
#[test]
fn a_drive_can_use_a_model_file_for_its_own_server() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("models.json");
    std::fs::write(&file, groundnav_segment::DEFAULT_MODELS_JSON).unwrap();
    let poses = |models: Option<std::path::PathBuf>| {
        let mut cfg = DriveConfig::new(4);
        cfg.max_frames = 8;
        cfg.models = models;
        let outcome = drive::run(&cfg).unwrap();
        outcome
            .record
            .steps
            .iter()
            .map(|s| s.truth)
            .collect::<Vec<_>>()
    };
    let embedded = poses(None);
    assert_eq!(embedded.len(), 8);
    assert!(
        embedded[7] != embedded[0],
        "the car did not move: {embedded:?}"
    );
    assert_eq!(poses(Some(file.clone())), embedded);

    let bad = dir.path().join("not-models.json");
    std::fs::write(&bad, "{\"format_version\": 1}").unwrap();
    let err = LocalServer::start_with(
        ([127, 0, 0, 1], 0).into(),
        groundnav_server::ModelSource::File(bad.clone()),
        groundnav_server::ServerConfig::default(),
    )
    .err()
    .expect("not a model file");
    assert!(err.to_string().contains("local server models"), "{err}");

    let mut cfg = DriveConfig::new(4);
    cfg.server = Some("ws://127.0.0.1:9/v1/stream".into());
    cfg.models = Some(file);
    let err = drive::run(&cfg).err().expect("models with a given server");
    assert!(
        err.to_string().contains("models are for the server"),
        "{err}"
    );
}
