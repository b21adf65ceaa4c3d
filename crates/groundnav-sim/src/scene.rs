//! Scenes of a dataset: a room, a camera placed on its free floor, the frame pair and all the
//! ground truth, in the format of `DATASET.md`.

use crate::Simulator;
use crate::render::{Frame, RenderParams, render};
use crate::rng::Rng;
use crate::room::Room;
use crate::truth::{MAP_MARGIN_M, MAP_RESOLUTION_M, occupancy_map, room_to_map_px};
use groundnav_core::camera::{CameraMount, CameraPose, Intrinsics, Pose2};
use groundnav_core::dataset::{DepthImage, SceneData, SceneMeta};
use image::{GrayImage, Luma};
use serde_json::json;

/// The lateral move between the two frames of a pair, metres (to the camera's right).
pub const DEFAULT_BASELINE_M: f64 = 0.10;

/// Room seed of scene `index` of the dataset with seed `seed`.
pub fn scene_room_seed(seed: u64, index: u64) -> u64 {
    seed.wrapping_mul(1_000_003).wrapping_add(index)
}

/// Whether a camera of the car may stand at `(x, y)`: every map cell within `clearance_m` is
/// free.
pub fn is_clear(map: &GrayImage, room: &Room, x: f64, y: f64, clearance_m: f64) -> bool {
    let [c, r] = room_to_map_px(room, x, y);
    let rad = (clearance_m / MAP_RESOLUTION_M as f64).ceil() as i64;
    for dr in -rad..=rad {
        for dc in -rad..=rad {
            if ((dr * dr + dc * dc) as f64).sqrt() > rad as f64 {
                continue;
            }
            let (cc, rr) = (c.round() as i64 + dc, r.round() as i64 + dr);
            if cc < 0 || rr < 0 || cc >= map.width() as i64 || rr >= map.height() as i64 {
                return false;
            }
            if map.get_pixel(cc as u32, rr as u32).0[0] == 0 {
                return false;
            }
        }
    }
    true
}

/// Free distance (metres) from `(x, y)` along heading `yaw` on the map, up to `max_m`.
fn free_run(map: &GrayImage, room: &Room, x: f64, y: f64, yaw: f64, max_m: f64) -> f64 {
    let step = MAP_RESOLUTION_M as f64;
    let mut d = 0.0;
    while d < max_m {
        let [c, r] = room_to_map_px(room, x + d * yaw.cos(), y + d * yaw.sin());
        let (c, r) = (c.round() as i64, r.round() as i64);
        if c < 0
            || r < 0
            || c >= map.width() as i64
            || r >= map.height() as i64
            || map.get_pixel(c as u32, r as u32).0[0] == 0
        {
            break;
        }
        d += step;
    }
    d
}

/// Which views a dataset's cameras prefer.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum View {
    /// At least 1.2 m of free floor ahead: most views look into the room.
    #[default]
    IntoRoom,
    /// An obstacle or wall 0.25–1.0 m ahead: the views a driving car has when it comes close
    /// to something (a wall or a piece of furniture filling the lower part of the image).
    NearObstacle,
}

/// Draws a camera pose on free floor: height 0.08–0.15 m, pitch 0–20 degrees down, any heading
/// preferring at least 1.2 m of free floor ahead (so that most views look into the room), both
/// frames' positions at least 0.15 m from any obstacle.
pub fn place_camera(rng: &mut Rng, room: &Room, map: &GrayImage) -> CameraPose {
    place_camera_for(rng, room, map, View::IntoRoom)
}

/// [`place_camera`] with a choice of views: with [`View::NearObstacle`] the heading must meet
/// an obstacle 0.25–1.0 m ahead (the same random draws, only the acceptance differs).
pub fn place_camera_for(rng: &mut Rng, room: &Room, map: &GrayImage, view: View) -> CameraPose {
    let mount = CameraMount {
        height_m: rng.range(0.08, 0.15),
        pitch_rad: rng.range(0.0, 20.0f64.to_radians()),
    };
    let mut fallback = None;
    for attempt in 0..400 {
        let x = rng.range(0.0, room.extent[0] as f64);
        let y = rng.range(0.0, room.extent[1] as f64);
        let yaw = rng.range(-std::f64::consts::PI, std::f64::consts::PI);
        if !is_clear(map, room, x, y, 0.15) {
            continue;
        }
        let cam = CameraPose {
            pose: Pose2::new(x, y, yaw),
            mount,
        };
        let moved = cam.translated(DEFAULT_BASELINE_M, 0.0, 0.0);
        if !is_clear(map, room, moved.pose.x, moved.pose.y, 0.15) {
            continue;
        }
        fallback.get_or_insert(cam);
        let accept = match view {
            View::IntoRoom => {
                free_run(map, room, x, y, yaw, 1.2) >= 1.2
                    || (attempt > 300 && free_run(map, room, x, y, yaw, 0.5) >= 0.5)
            }
            View::NearObstacle => (0.25..1.0).contains(&free_run(map, room, x, y, yaw, 1.0)),
        };
        if accept {
            return cam;
        }
    }
    // A room with no free spot would be a generator bug; stand in the middle of the first cell
    // that was clear, or the room's bounding-box centre.
    fallback.unwrap_or(CameraPose {
        pose: Pose2::new(
            room.extent[0] as f64 / 2.0,
            room.extent[1] as f64 / 2.0,
            0.0,
        ),
        mount,
    })
}

/// Depth in metres to the 16-bit millimetres of `depth0.png` (0 = invalid, beyond 65.535 m).
pub fn depth_to_mm(depth_m: &[f32], width: u32, height: u32) -> DepthImage {
    DepthImage::from_fn(width, height, |u, v| {
        let d = depth_m[(v * width + u) as usize];
        let mm = (d as f64 * 1000.0).round();
        Luma([if d.is_finite() && (1.0..=65535.0).contains(&mm) {
            mm as u16
        } else {
            0
        }])
    })
}

/// Everything the simulator knows of one scene.
pub struct GeneratedScene {
    /// The files of the scene.
    pub data: SceneData,
    /// The first frame with its truth in metres.
    pub frame0: Frame,
}

/// Generates scene `index` of the dataset with seed `seed`.
pub fn generate_scene(seed: u64, index: u64, k: &Intrinsics) -> GeneratedScene {
    generate_scene_for(seed, index, k, View::IntoRoom)
}

/// [`generate_scene`] with the cameras' choice of views.
pub fn generate_scene_for(seed: u64, index: u64, k: &Intrinsics, view: View) -> GeneratedScene {
    let room_seed = scene_room_seed(seed, index);
    let sim = Simulator::new(room_seed);
    let mut rng = Rng::derive(room_seed, 0xCA3E);
    let map = occupancy_map(&sim.room);
    let cam = place_camera_for(&mut rng, &sim.room, &map, view);
    let opts = random_camera_options(&mut rng, room_seed);
    scene_at(&sim, &map, seed, index, k, &cam, &opts, None)
}

/// Sensor noise and blur drawn per scene (or per sequence).
pub(crate) fn random_camera_options(rng: &mut Rng, noise_seed: u64) -> RenderParams {
    let noise_sigma = if rng.chance(0.7) {
        rng.range(0.5, 3.0) as f32
    } else {
        0.0
    };
    RenderParams {
        noise_sigma,
        blur: rng.chance(0.25),
        exposure: None,
        antialias: true,
        noise_seed,
        field_limit_rad: None,
    }
}

/// Renders the frame pair of camera `cam` in `sim`'s room with all its truth.
#[allow(clippy::too_many_arguments)]
pub(crate) fn scene_at(
    sim: &Simulator,
    map: &GrayImage,
    seed: u64,
    index: u64,
    k: &Intrinsics,
    cam: &CameraPose,
    opts: &RenderParams,
    exposure: Option<f32>,
) -> GeneratedScene {
    let opts0 = RenderParams {
        exposure,
        noise_seed: opts.noise_seed ^ index.wrapping_mul(0x9E37),
        ..*opts
    };
    let f0 = render(&sim.room, &sim.lighting, cam, k, &opts0);
    let cam1 = cam.translated(DEFAULT_BASELINE_M, 0.0, 0.0);
    let opts1 = RenderParams {
        exposure: Some(f0.exposure),
        noise_seed: opts0.noise_seed ^ 0xF1,
        ..opts0
    };
    let f1 = render(&sim.room, &sim.lighting, &cam1, k, &opts1);
    let meta = scene_meta(&sim.room, seed, index, k, cam, &cam1, &opts0, &f0);
    let data = SceneData {
        frame0: f0.rgb.clone(),
        frame1: Some(f1.rgb),
        floor0: Some(f0.floor.clone()),
        depth0: Some(depth_to_mm(&f0.depth_m, k.width, k.height)),
        map: Some(map.clone()),
        meta,
    };
    GeneratedScene { data, frame0: f0 }
}

/// A drive through one room: `count` scenes of room `room_seed` seen from consecutive poses of
/// a car that moves `step_m` metres forward when the floor ahead is clear and turns otherwise,
/// with the camera's exposure locked after the first frame. Every scene has the room's true map
/// and its pose in room coordinates, so the frames can be fused into one map.
pub fn generate_sequence(
    room_seed: u64,
    count: u64,
    step_m: f64,
    k: &Intrinsics,
) -> Vec<GeneratedScene> {
    let sim = Simulator::new(room_seed);
    let mut rng = Rng::derive(room_seed, 0x5E0);
    let map = occupancy_map(&sim.room);
    let mut cam = place_camera(&mut rng, &sim.room, &map);
    let opts = random_camera_options(&mut rng, room_seed);
    let mut exposure = None;
    let mut scenes = Vec::new();
    for index in 0..count {
        let scene = scene_at(&sim, &map, room_seed, index, k, &cam, &opts, exposure);
        exposure = Some(scene.frame0.exposure);
        scenes.push(scene);
        // The next pose: forward if clear (and a little steering), else turn on the spot.
        let turn = rng.range(-0.35, 0.35);
        let mut next = cam;
        next.pose.yaw += turn;
        let (x, y) = (
            next.pose.x + step_m * next.pose.yaw.cos(),
            next.pose.y + step_m * next.pose.yaw.sin(),
        );
        let ahead_clear = free_run(&map, &sim.room, x, y, next.pose.yaw, 0.4) >= 0.4;
        let moved = next.translated(DEFAULT_BASELINE_M, 0.0, 0.0);
        if ahead_clear
            && is_clear(&map, &sim.room, x, y, 0.15)
            && is_clear(
                &map,
                &sim.room,
                moved.pose.x + x - next.pose.x,
                moved.pose.y + y - next.pose.y,
                0.15,
            )
        {
            next.pose.x = x;
            next.pose.y = y;
        } else {
            next.pose.yaw += rng.range(0.8, 2.0) * if rng.chance(0.5) { 1.0 } else { -1.0 };
        }
        cam = next;
    }
    scenes
}

#[allow(clippy::too_many_arguments)]
fn scene_meta(
    room: &Room,
    seed: u64,
    index: u64,
    k: &Intrinsics,
    cam: &CameraPose,
    cam1: &CameraPose,
    opts: &RenderParams,
    f0: &Frame,
) -> SceneMeta {
    let px0 = room_to_map_px(room, cam.pose.x, cam.pose.y);
    let px1 = room_to_map_px(room, cam1.pose.x, cam1.pose.y);
    let floor = &room.materials[Room::FLOOR];
    let wall = &room.materials[Room::WALL];
    let floor_px = f0.floor.iter().filter(|&&v| v == 255).count();
    let mut value = json!({
        "scene": format!("{index:03}"),
        "generator": "groundnav sim",
        "generator_seed": seed,
        "scene_rng_seed": scene_room_seed(seed, index),
        "width": k.width, "height": k.height,
        "fx": k.fx, "fy": k.fy, "cx": k.cx, "cy": k.cy,
        "pixel_convention": "pixel (u,v) centre is at integer coordinates, u right, v down (OpenCV)",
        "hfov_deg": (2.0 * (k.width as f64 / 2.0 / k.fx).atan()).to_degrees(),
        "camera": {
            "height_m": cam.mount.height_m,
            "pitch_deg": cam.mount.pitch_rad.to_degrees(),
            "pitch_convention": "positive = looking down; roll = 0",
            "x": cam.pose.x, "y": cam.pose.y, "yaw_deg": cam.pose.yaw.to_degrees(),
            "yaw_convention": "forward direction (cos yaw, sin yaw) in room xy; room z up",
            "map_px": px0,
        },
        "frame1": {
            "baseline_m": DEFAULT_BASELINE_M, "direction": "right",
            "x": cam1.pose.x, "y": cam1.pose.y, "map_px": px1,
            "note": "same orientation, camera moved 0.10 m along its own +x (image right); disparity in pixels = fx * 0.10 / Z (points move left in frame1)",
        },
        "baseline_m": DEFAULT_BASELINE_M,
        "direction": "right",
        "room": {
            "width_x_m": room.extent[0], "depth_y_m": room.extent[1], "height_m": room.height,
            "shape": room.shape,
            "polygon": room.polygon,
            "origin": "room corner; floor is z = 0, room spans x in [0,W], y in [0,D]",
            "wall": {"name": wall.name, "pattern": wall.pattern, "mean_srgb": wall.mean_srgb()},
            "skirting_height_m": room.skirting_height,
            "openings": room.openings,
        },
        "floor_material": floor.name,
        "floor": {"name": floor.name, "pattern": floor.pattern, "mean_srgb": floor.mean_srgb(), "coloured_like_walls": room.floor_like_wall},
        "rugs": room.rugs.iter().map(|r| json!({"centre": r.centre, "half_size_m": r.half, "yaw_rad": r.yaw})).collect::<Vec<_>>(),
        "objects": room.objects,
        "lights": room.lights,
        "render": {"noise_sigma": opts.noise_sigma, "blur": opts.blur, "antialias": opts.antialias, "exposure": f0.exposure, "white_balance": room.white_balance},
        "map": {
            "file": "map.png", "resolution_m": MAP_RESOLUTION_M, "margin_m": MAP_MARGIN_M,
            "to_px": "col = (x + margin)/res - 0.5, row = (D + margin - y)/res - 0.5 (pixel centres at integers)",
            "free": 255, "obstacle": 0,
            "obstacle_rule": "cells whose centre is outside the room, within half a cell of a wall, or within half a cell of the footprint of any part whose z-range meets [0.005, 0.20] m; rugs are free",
        },
        "stats": {"floor_fraction": floor_px as f64 / (k.width * k.height) as f64},
    });
    if !k.distortion.is_none()
        && let (Some(map), Ok(lens)) = (value.as_object_mut(), serde_json::to_value(k.distortion))
    {
        map.insert("distortion".into(), lens);
    }
    SceneMeta::from_json(&value.to_string()).expect("the simulator writes valid metadata")
}
