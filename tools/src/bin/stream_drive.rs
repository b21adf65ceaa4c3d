//! A closed-loop check of the stream session without the network: a simulated car in a
//! simulator room, its frames' floor masks (the simulator's true masks, or the segmentation's
//! with `--segment`) fed to a [`Session`], its commands executed with the bicycle model.
//!
//! ```sh
//! cargo run --release -p groundnav-tools --bin stream_drive -- ROOM_SEED [MAX_FRAMES] [--segment]
//! ```
//!
//! Prints one line per frame and a summary: goals reached, frames, collisions (a pose closer
//! than the car's radius to an obstacle of the true map, checked every 5 cm of motion).

use groundnav_core::camera::Intrinsics;
use groundnav_depth::floor_geometry::FloorMask;
use groundnav_nav::{
    HelloLimits, Session, SessionConfig, camera_spec, default_vehicle, validate_hello as validate,
};
use groundnav_plan::control::{Pose as PlanPose, Vehicle};
use groundnav_protocol::{Hello, MissionSpec, PROTOCOL_VERSION, Pose, Rect};
use groundnav_sim::scene::{is_clear, place_camera};
use groundnav_sim::{RenderParams, Simulator};
use std::collections::BTreeMap;

fn rect_around(x: f64, y: f64, half: f64) -> Rect {
    Rect {
        min_x_m: x - half,
        min_y_m: y - half,
        max_x_m: x + half,
        max_y_m: y + half,
    }
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let seed: u64 = args.get(1).and_then(|a| a.parse().ok()).unwrap_or(1);
    let max_frames: usize = args.get(2).and_then(|a| a.parse().ok()).unwrap_or(600);
    let segment = args.iter().any(|a| a == "--segment");
    let sim = Simulator::new(seed);
    let map = sim.occupancy_map();
    let room = &sim.room;
    let mut rng = groundnav_sim::rng::Rng::derive(seed, 0xD21E);
    let cam = place_camera(&mut rng, room, &map);
    let (w, d) = (room.extent[0] as f64, room.extent[1] as f64);
    // Goals: free points at least 1.2 m from the start and from each other.
    let mut points = vec![(cam.pose.x, cam.pose.y)];
    let mut tries = 0;
    while points.len() < 4 && tries < 20_000 {
        tries += 1;
        let (x, y) = (rng.range(0.4, w - 0.4), rng.range(0.4, d - 0.4));
        if is_clear(&map, room, x, y, 0.35)
            && points.iter().all(|&(px, py)| (px - x).hypot(py - y) >= 1.2)
        {
            points.push((x, y));
        }
    }
    let names = ["s", "g1", "g2", "g3"];
    let mut regions = BTreeMap::new();
    for (n, &(x, y)) in names.iter().zip(&points) {
        regions.insert(n.to_string(), rect_around(x, y, 0.2));
    }
    let formula: String = {
        let goals: Vec<String> = names[1..points.len()]
            .iter()
            .map(|g| format!("<> {g}"))
            .collect();
        format!("[]<> s && {} && [] !obs", goals.join(" && "))
    };
    let k = Intrinsics::from_hfov(320, 240, 62f64.to_radians());
    let hello = Hello {
        protocol: PROTOCOL_VERSION,
        car_id: "drive".into(),
        camera: camera_spec(&k, &cam.mount, None),
        mission: MissionSpec {
            formula: formula.clone(),
            regions: regions.clone(),
            area: Rect {
                min_x_m: 0.0,
                min_y_m: 0.0,
                max_x_m: w,
                max_y_m: d,
            },
            cell_m: None,
        },
        vehicle: None,
    };
    println!("room {seed}: {w:.2} x {d:.2} m, {formula}, regions {regions:?}");
    let setup = match validate(&hello, &HelloLimits::default()) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("hello refused: {e}");
            std::process::exit(2);
        }
    };
    let mut session = Session::new(setup, SessionConfig::default()).expect("session");
    let models = groundnav_segment::default_models().expect("models");
    let mut segmenter =
        groundnav_segment::Segmenter::new(models, groundnav_segment::PipelineParams::default())
            .expect("segmenter");
    let v = default_vehicle();
    let bike = Vehicle::Bicycle {
        wheelbase_m: v.wheelbase_m,
        max_steer_rad: v.max_steer_rad,
        step_rad: 0.01,
    };
    let mut pose = cam;
    let opts = RenderParams::default();
    let dt = 0.3;
    let mut collisions = 0usize;
    let mut last_goals = Vec::new();
    let mut end = "frames exhausted";
    let mut frames = 0;
    for f in 0..max_frames {
        frames = f + 1;
        let frame = sim.render(&pose, &k, &opts);
        let mask = if segment {
            let seg = segmenter.segment(&frame.rgb).expect("segment");
            FloorMask::from_fn(320, 240, |x, y| seg.mask[y * 320 + x])
        } else {
            FloorMask::from_gray(&frame.floor)
        };
        if let (Some(dir), Ok(n)) = (
            std::env::var_os("DRIVE_PICTURES"),
            std::env::var("DRIVE_FRAME").map(|v| v.parse::<usize>().unwrap_or(usize::MAX)),
        ) && n == f
        {
            let dir = std::path::PathBuf::from(dir);
            let _ = frame.rgb.save(dir.join(format!("frame-{seed}-{f}.png")));
            let _ = frame.floor.save(dir.join(format!("floor-{seed}-{f}.png")));
        }
        let p = Pose {
            x_m: pose.pose.x,
            y_m: pose.pose.y,
            yaw_rad: pose.pose.yaw,
        };
        let a = session.step(&p, &mask, &k);
        if a.goals_reached != last_goals || f % 10 == 0 || a.stop {
            println!(
                "{f:4} ({:.2}, {:.2}, {:+.2}) {:9} steer {:+.3} v {:.2} plan {} next {:?} goals {:?} map {:.1} plan {:.1} ms",
                p.x_m,
                p.y_m,
                p.yaw_rad,
                a.reason,
                a.steering_rad,
                a.speed_m_s,
                a.plan_version,
                a.next_goal,
                a.goals_reached,
                a.timings.map,
                a.timings.plan
            );
            last_goals = a.goals_reached.clone();
        }
        if a.stop {
            end = a.reason.as_str();
            if std::env::var_os("DRIVE_VERBOSE").is_some() {
                // The session's map around the car (C), north up; T marks true obstacles.
                let g = session.map_grid();
                if let Some((cc, cr)) = g.cell_at(p.x_m, p.y_m) {
                    for r in cr.saturating_sub(12)..(cr + 13).min(g.height()) {
                        let line: String = (cc.saturating_sub(12)..(cc + 13).min(g.width()))
                            .map(|c| {
                                let [x, y] = g.cell_centre(c, r);
                                if (c, r) == (cc, cr) {
                                    'C'
                                } else if !is_clear(&map, room, x, y, 0.0) {
                                    match g.get(c, r) {
                                        Some(groundnav_core::grid::Cell::Occupied) => 'X',
                                        _ => 'T',
                                    }
                                } else {
                                    g.get(c, r).map_or(' ', |k| k.to_char())
                                }
                            })
                            .collect();
                        println!("     {line}");
                    }
                }
            }
            break;
        }
        // Drive the command for one period, checking the true map every 5 cm.
        let steps = ((a.speed_m_s * dt / 0.05).ceil() as usize).max(1);
        let mut q = PlanPose {
            x_m: pose.pose.x,
            y_m: pose.pose.y,
            heading_rad: pose.pose.yaw,
        };
        for _ in 0..steps {
            q = bike.step(q, a.steering_rad, a.speed_m_s, dt / steps as f64);
            if !is_clear(&map, room, q.x_m, q.y_m, v.radius_m) {
                collisions += 1;
                if std::env::var_os("DRIVE_VERBOSE").is_some() {
                    println!("     collision at ({:.2}, {:.2}) frame {f}", q.x_m, q.y_m);
                }
            }
        }
        pose.pose.x = q.x_m;
        pose.pose.y = q.y_m;
        pose.pose.yaw = q.heading_rad;
    }
    if let Some(dir) = std::env::var_os("DRIVE_PICTURES") {
        let dir = std::path::PathBuf::from(dir);
        let _ = session
            .map_grid()
            .to_image()
            .save(dir.join(format!("session-{seed}.png")));
        let _ = map.save(dir.join(format!("truth-{seed}.png")));
    }
    println!(
        "room {seed}: end {end} after {frames} frames, goals {:?}, collision samples {collisions}",
        session.goals_reached()
    );
}
