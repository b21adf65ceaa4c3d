//! The simulator's ground truth against independent computation.

use groundnav_core::camera::{CameraPose, Intrinsics};
use groundnav_core::dataset::write_scene;
use groundnav_sim::Simulator;
use groundnav_sim::render::RenderParams;
use groundnav_sim::rng::Rng;
use groundnav_sim::scene::{DEFAULT_BASELINE_M, generate_scene, place_camera};
use groundnav_sim::truth::{OBSTACLE_Z_MAX, OBSTACLE_Z_MIN, map_cell_centre};

fn k() -> Intrinsics {
    Intrinsics::raspberry_pi_640x480()
}

fn clean() -> RenderParams {
    RenderParams {
        noise_sigma: 0.0,
        blur: false,
        exposure: Some(1.0),
        antialias: false,
        noise_seed: 0,
        field_limit_rad: None,
    }
}

fn view(seed: u64) -> (Simulator, CameraPose) {
    let sim = Simulator::new(seed);
    let map = sim.occupancy_map();
    let cam = place_camera(&mut Rng::new(seed), &sim.room, &map);
    (sim, cam)
}

/// Floor pixels have exactly the depth of the ray–plane intersection; everything else below the
/// horizon is nearer than the floor it hides.
#[test]
fn depth_and_floor_label_agree_with_ray_plane_intersection() {
    let k = k();
    for seed in [1u64, 2, 3, 4] {
        let (sim, cam) = view(seed);
        let f = sim.render(&cam, &k, &clean());
        let mut floor_px = 0;
        for v in 0..k.height {
            for u in 0..k.width {
                let i = (v * k.width + u) as usize;
                let z = f.depth_m[i] as f64;
                let plane = cam.mount.floor_depth(&k, u as f64, v as f64);
                if f.floor.get_pixel(u, v).0[0] == 255 {
                    let zp = plane.expect("a floor pixel lies below the horizon");
                    assert!(
                        (z - zp).abs() <= 1e-4 * zp + 1e-5,
                        "seed {seed} ({u},{v}): {z} vs {zp}"
                    );
                    floor_px += 1;
                } else if let Some(zp) = plane {
                    assert!(
                        z <= zp * (1.0 + 1e-4),
                        "seed {seed} ({u},{v}): occluder at {z} behind the floor at {zp}"
                    );
                }
            }
        }
        assert!(
            floor_px > 10_000,
            "seed {seed}: only {floor_px} floor pixels"
        );
    }
}

/// Through a fisheye whose image circle leaves black corners, the same holds inside the circle
/// (depth and floor label from the undistorted ray agree with the ray–plane intersection that
/// `CameraMount::floor_depth` computes through the lens model), and outside it every pixel is
/// black, not floor, with depth 0.
#[test]
fn a_fisheye_frame_has_exact_truth_inside_its_circle_and_black_corners() {
    use groundnav_core::lens::Distortion;
    let half_field = 80f64.to_radians();
    let f = 0.55 * 224.0 / half_field;
    let k = Intrinsics {
        width: 224,
        height: 224,
        fx: f,
        fy: f,
        cx: 111.5,
        cy: 111.5,
        distortion: Distortion::from_model("fisheye", &[0.01, 0.0, 0.0, 0.0]).unwrap(),
    };
    k.validate().unwrap();
    let opts = RenderParams {
        field_limit_rad: Some(half_field as f32),
        ..clean()
    };
    let (mut inside, mut outside, mut floor_px) = (0, 0, 0);
    for seed in [2u64, 5] {
        let (sim, cam) = view(seed);
        let frame = sim.render(&cam, &k, &opts);
        for v in 0..k.height {
            for u in 0..k.width {
                let i = (v * k.width + u) as usize;
                let ray = k.ray(u as f64, v as f64);
                let theta = ray.x.hypot(ray.y).atan();
                let floor = frame.floor.get_pixel(u, v).0[0] == 255;
                if theta > half_field + 1e-6 {
                    assert_eq!(frame.rgb.get_pixel(u, v).0, [0, 0, 0], "({u},{v})");
                    assert!(!floor && frame.depth_m[i] == 0.0, "({u},{v})");
                    outside += 1;
                    continue;
                }
                inside += 1;
                let z = frame.depth_m[i] as f64;
                let plane = cam.mount.floor_depth(&k, u as f64, v as f64);
                if floor {
                    let zp = plane.expect("a floor pixel lies below the horizon");
                    assert!((z - zp).abs() <= 1e-4 * zp + 1e-5, "({u},{v}): {z} vs {zp}");
                    floor_px += 1;
                } else if let Some(zp) = plane {
                    assert!(
                        z <= zp * (1.0 + 1e-4),
                        "({u},{v}): {z} behind the floor at {zp}"
                    );
                }
            }
        }
    }
    // The corners outside a circle of radius f θd(80°) = 125.6 px about the centre hold about
    // 5,300 pixels of each frame (5,596 for the circle of 123.2 px without k1, counted).
    assert!(
        outside > 2 * 4500 && outside < 2 * 6000,
        "{outside} outside"
    );
    assert!(
        inside > 2 * 45_000 && floor_px > 10_000,
        "{inside} inside, {floor_px} floor"
    );
}

/// In the frame pair, floor pixels move left by fx*B/Z: checked by where the floor point
/// projects in the second camera, and by matching the rendered texture along image rows.
#[test]
fn floor_moves_by_fx_b_over_z_in_the_second_frame() {
    let k = k();
    let (sim, cam) = view(11);
    let cam1 = cam.translated(DEFAULT_BASELINE_M, 0.0, 0.0);
    let f0 = sim.render(&cam, &k, &clean());
    let f1 = sim.render(&cam1, &k, &clean());
    let w = k.width as usize;
    let mut rows_checked = 0;
    for v in (300..k.height).step_by(30) {
        let floor_row: Vec<usize> = (0..w)
            .filter(|&u| f0.floor.get_pixel(u as u32, v).0[0] == 255)
            .collect();
        if floor_row.len() < w / 2 {
            continue;
        }
        let z = f0.depth_m[v as usize * w + floor_row[floor_row.len() / 2]] as f64;
        let expected = k.fx * DEFAULT_BASELINE_M / z;
        // Geometry: project the floor point seen at (u, v) into the second camera.
        let u = floor_row[floor_row.len() / 2] as f64;
        let [fwd, left] = cam.mount.pixel_to_floor(&k, u, v as f64).unwrap();
        let [wx, wy] = cam.pose.to_world(fwd, left);
        let [f1w, l1w] = cam1.pose.to_local(wx, wy);
        let (u1, v1) = cam1.mount.floor_to_pixel(&k, f1w, l1w).unwrap();
        assert!(
            (u1 - (u - expected)).abs() < 0.5 && (v1 - v as f64).abs() < 0.5,
            "row {v}: {u1} vs {}",
            u - expected
        );
        // Appearance: the shift that best aligns the two rows' floor texture.
        let grey = |img: &image::RgbImage, x: f64| {
            let x0 = x.floor() as u32;
            let t = x - x0 as f64;
            let g = |xx: u32| {
                img.get_pixel(xx, v)
                    .0
                    .iter()
                    .map(|&c| c as f64)
                    .sum::<f64>()
            };
            g(x0) * (1.0 - t) + g(x0 + 1) * t
        };
        let lo = (expected.ceil() as usize + 2).max(floor_row[0]);
        let hi = *floor_row.last().unwrap() - 2;
        let mut best = (f64::INFINITY, 0.0);
        let mut d = expected - 3.0;
        while d <= expected + 3.0 {
            let mut ssd = 0.0;
            let mut n = 0.0;
            for u in lo..hi {
                let x1 = u as f64 - d;
                if x1 < 0.0 || x1 >= (w - 1) as f64 || f1.floor.get_pixel(x1 as u32, v).0[0] != 255
                {
                    continue;
                }
                let a = f0
                    .rgb
                    .get_pixel(u as u32, v)
                    .0
                    .iter()
                    .map(|&c| c as f64)
                    .sum::<f64>();
                ssd += (a - grey(&f1.rgb, x1)).powi(2);
                n += 1.0;
            }
            if n > 50.0 && ssd / n < best.0 {
                best = (ssd / n, d);
            }
            d += 0.1;
        }
        assert!(
            (best.1 - expected).abs() < 0.5,
            "row {v}: texture moved {} px, expected {expected}",
            best.1
        );
        rows_checked += 1;
    }
    assert!(
        rows_checked >= 3,
        "only {rows_checked} rows had enough floor"
    );
}

/// The map's obstacles are the footprints of the parts that reach into [0.005, 0.20] m.
#[test]
fn map_obstacles_agree_with_furniture_footprints() {
    for seed in [5u64, 6, 7] {
        let sim = Simulator::new(seed);
        let map = sim.occupancy_map();
        let room = &sim.room;
        let blocking: Vec<_> = room
            .solids
            .iter()
            .filter(|s| {
                let (z0, z1) = s.shape.z_range();
                z1 >= OBSTACLE_Z_MIN && z0 <= OBSTACLE_Z_MAX
            })
            .collect();
        let (mut free, mut blocked) = (0, 0);
        for row in 0..map.height() {
            for col in 0..map.width() {
                let [x, y] = map_cell_centre(room, col, row);
                let d_obj = blocking
                    .iter()
                    .map(|s| s.shape.footprint_distance(x, y))
                    .fold(f32::INFINITY, f32::min);
                let inside = room.contains(x, y);
                let d_wall = room.wall_distance(x, y);
                let value = map.get_pixel(col, row).0[0];
                if d_obj < -0.001 || !inside {
                    assert_eq!(
                        value, 0,
                        "seed {seed}: ({x:.3},{y:.3}) is inside a footprint or outside the room"
                    );
                    blocked += 1;
                } else if d_obj > 0.02 && d_wall > 0.02 {
                    assert_eq!(
                        value, 255,
                        "seed {seed}: ({x:.3},{y:.3}) is clear of every footprint"
                    );
                    free += 1;
                }
            }
        }
        assert!(
            free > 1000 && blocked > 100,
            "seed {seed}: {free} free, {blocked} blocked"
        );
        // A table top alone (above 0.20 m) does not block: only its legs.
        for s in room
            .solids
            .iter()
            .filter(|s| s.shape.z_range().0 > OBSTACLE_Z_MAX)
        {
            let [lo, hi] = s.shape.aabb();
            let (cx, cy) = ((lo.x + hi.x) / 2.0, (lo.y + hi.y) / 2.0);
            let under = blocking
                .iter()
                .map(|b| b.shape.footprint_distance(cx, cy))
                .fold(f32::INFINITY, f32::min);
            if under > 0.05 && room.wall_distance(cx, cy) > 0.05 {
                let [c, r] = groundnav_sim::truth::room_to_map_px(room, cx as f64, cy as f64);
                assert_eq!(
                    map.get_pixel(c.round() as u32, r.round() as u32).0[0],
                    255,
                    "seed {seed}: under a raised part"
                );
            }
        }
    }
}

fn scene_bytes(seed: u64, index: u64) -> Vec<(String, Vec<u8>)> {
    let tmp = tempfile::tempdir().unwrap();
    let scene = generate_scene(seed, index, &k());
    write_scene(tmp.path(), &scene.data).unwrap();
    let mut files: Vec<(String, Vec<u8>)> = std::fs::read_dir(tmp.path())
        .unwrap()
        .map(|e| {
            let e = e.unwrap();
            (
                e.file_name().to_string_lossy().into_owned(),
                std::fs::read(e.path()).unwrap(),
            )
        })
        .collect();
    files.sort();
    files
}

#[test]
fn same_seed_same_bytes_different_seed_different_room() {
    let a = scene_bytes(3, 0);
    let b = scene_bytes(3, 0);
    assert_eq!(a.len(), 6);
    for ((na, ba), (nb, bb)) in a.iter().zip(&b) {
        assert_eq!(na, nb);
        assert!(ba == bb, "{na} differs between two runs of the same seed");
    }
    let c = scene_bytes(4, 0);
    let frame =
        |s: &Vec<(String, Vec<u8>)>| s.iter().find(|(n, _)| n == "frame0.png").unwrap().1.clone();
    let map =
        |s: &Vec<(String, Vec<u8>)>| s.iter().find(|(n, _)| n == "map.png").unwrap().1.clone();
    assert_ne!(frame(&a), frame(&c));
    assert_ne!(
        map(&a),
        map(&c),
        "different seeds must give different rooms"
    );
}

/// A drive stays in one room on free floor and moves between frames.
#[test]
fn a_sequence_drives_through_one_room_on_free_floor() {
    let k = Intrinsics::from_hfov(160, 120, 62f64.to_radians());
    let scenes = groundnav_sim::scene::generate_sequence(9, 12, 0.25, &k);
    assert_eq!(scenes.len(), 12);
    let map = scenes[0].data.map.clone().unwrap();
    let sim = Simulator::new(9);
    let mut moved = 0;
    for pair in scenes.windows(2) {
        assert_eq!(
            pair[1].data.map.as_ref().unwrap(),
            &map,
            "every frame has the room's map"
        );
        let (a, b) = (pair[0].data.meta.pose(), pair[1].data.meta.pose());
        if ((a.x - b.x).powi(2) + (a.y - b.y).powi(2)).sqrt() > 0.2 {
            moved += 1;
        }
    }
    for s in &scenes {
        let p = s.data.meta.pose();
        assert!(
            groundnav_sim::scene::is_clear(&map, &sim.room, p.x, p.y, 0.14),
            "pose {p:?} is not on free floor"
        );
    }
    assert!(moved >= 4, "the car moved in only {moved} of 11 steps");
}

/// Near-obstacle views: straight ahead (the image's centre column), the floor ends 0.25–1.0 m
/// from the camera, measured on the rendered floor mask and depth, not on the map the
/// placement used.
#[test]
fn near_obstacle_views_meet_an_obstacle_within_a_metre() {
    use groundnav_sim::scene::{View, place_camera_for};
    let k = k();
    let u = k.cx.round() as u32;
    for seed in 1u64..=6 {
        let sim = Simulator::new(seed);
        let map = sim.occupancy_map();
        let cam = place_camera_for(&mut Rng::new(seed), &sim.room, &map, View::NearObstacle);
        let f = sim.render(&cam, &k, &clean());
        // The last floor pixel of the centre column's bottom run.
        let mut v = k.height - 1;
        assert_eq!(
            f.floor.get_pixel(u, v).0[0],
            255,
            "seed {seed}: no floor below"
        );
        while v > 0 && f.floor.get_pixel(u, v - 1).0[0] == 255 {
            v -= 1;
        }
        assert!(v > 0, "seed {seed}: floor up to the top of the image");
        let z = f.depth_m[(v * k.width + u) as usize] as f64;
        let y = (v as f64 - k.cy) / k.fy * z;
        let p = cam.mount.pitch_rad;
        let forward = z * p.cos() - y * p.sin();
        assert!(
            (0.2..=1.05).contains(&forward),
            "seed {seed}: the floor ends {forward:.3} m ahead"
        );
    }
}
