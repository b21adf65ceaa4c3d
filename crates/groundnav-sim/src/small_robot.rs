//! The small-robot style: rooms, cameras and looks as real small robots meet them.
//!
//! The classic style (every other module's default) renders a car camera 8–15 cm above the
//! floor through a clean 62° lens at 640x480. Real small robots differ widely, and a model that
//! only saw the classic style takes their frames for a different world. A small-robot scene is
//! one more random draw of what they meet:
//!
//! - **floors** ([`SMALL_ROBOT_FLOOR_KINDS`]) in three rooms of five: glossy tiles that mirror the
//!   lamps and windows, painted concrete and wood with tape lanes, terrazzo, office carpet tiles;
//! - **clutter** ([`furniture::SMALL_ROBOT_KINDS`]) added to the classic furniture: office chairs
//!   on five spokes and castors, pairs of shoes, cables, bottles, pet-sized things; and at
//!   three doors of five a **threshold** ([`DOOR_THRESHOLD_CHANCE`]): a strip of wood or metal
//!   0.8–2.5 cm high and 4–10 cm deep across the doorway, against the door;
//! - **cameras** 5–30 cm above the floor, pitched 0–30° down, at 224x224, 320x240 or 640x480,
//!   with lenses of 60–110° horizontal field (some with barrel distortion) or equidistant
//!   fisheyes of 140–170° whose image circle leaves black corners;
//! - **looks** ([`CameraLook::random`]): casts of modules without an infrared filter, white
//!   balance and exposure errors, motion blur, JPEG compression.
//!
//! The classic rooms stay as they were: a small-robot room of seed `s` is the classic room of
//! `s` with its changes drawn from a separate stream of the same seed.

use crate::furniture::{self, Kind};
use crate::look::CameraLook;
use crate::materials::{self, Material, Pattern, Tape, srgb_to_linear};
use crate::rng::Rng;
use crate::room::Room;
use crate::scene::{GeneratedScene, View, place_camera_for, random_camera_options, scene_at};
use crate::truth::occupancy_map;
use crate::{Simulator, lighting::Lighting};
use groundnav_core::camera::{CameraMount, Intrinsics};
use groundnav_core::lens::Distortion;

/// The floors of the small-robot style, besides the classic ones.
pub const SMALL_ROBOT_FLOOR_KINDS: [&str; 5] = [
    "glossy_tiles",
    "taped_concrete",
    "terrazzo",
    "office_carpet",
    "taped_wood",
];

/// Image sizes of small robots' cameras (a JetBot's 224x224, a webcam's 320x240, a Pi camera's
/// 640x480).
pub const SMALL_ROBOT_RESOLUTIONS: [(u32, u32); 3] = [(224, 224), (320, 240), (640, 480)];

/// The chance that a door of a small-robot room has a threshold in front of it.
pub const DOOR_THRESHOLD_CHANCE: f64 = 0.6;

/// A random floor of one of the [`SMALL_ROBOT_FLOOR_KINDS`] (`kind`; another name gives glossy
/// tiles).
pub fn small_robot_floor(rng: &mut Rng, kind: &str) -> Material {
    let tape = |rng: &mut Rng| Tape {
        width: rng.range(0.019, 0.05) as f32,
        spacing: rng.range(0.4, 1.5) as f32,
        offset: rng.range(0.0, 1.0) as f32,
        colour: srgb_to_linear(*rng.pick(&[
            [0.95, 0.82, 0.10], // yellow
            [0.92, 0.92, 0.90], // white
            [0.12, 0.12, 0.13], // black
            [0.20, 0.45, 0.85], // blue
            [0.85, 0.20, 0.18], // red
        ])),
    };
    let mut m = match kind {
        "taped_concrete" => {
            let mut m = materials::floor_material(rng, "concrete");
            m.name = "taped_concrete";
            // Painted concrete: smoother and a little shiny.
            m.specular = rng.range(0.12, 0.3) as f32;
            m.shininess = rng.range(30.0, 80.0) as f32;
            m.tape = Some(tape(rng));
            m
        }
        "taped_wood" => {
            let mut m = materials::floor_material(rng, "wood");
            m.name = "taped_wood";
            m.tape = Some(tape(rng));
            m
        }
        "terrazzo" => {
            let mut m = materials::floor_material(rng, "linoleum");
            m.name = "terrazzo";
            m.pattern = Pattern::Terrazzo {
                chip: rng.range(0.006, 0.02) as f32,
            };
            m.specular = rng.range(0.15, 0.4) as f32;
            m.shininess = rng.range(60.0, 150.0) as f32;
            m
        }
        "office_carpet" => {
            let mut m = materials::floor_material(rng, "carpet");
            m.name = "office_carpet";
            m.pattern = Pattern::CarpetTiles {
                tile: rng.range(0.45, 0.62) as f32,
            };
            m.alt = m.base.map(|c| c * rng.range(0.5, 0.8) as f32);
            m
        }
        _ => {
            let mut m = materials::floor_material(rng, "tiles");
            m.name = "glossy_tiles";
            m.specular = rng.range(0.3, 0.55) as f32;
            m.shininess = rng.range(120.0, 300.0) as f32;
            m
        }
    };
    m.seed = rng.next_u64() as u32;
    m
}

/// The small-robot room of `seed`: the classic room of `seed`, with a small robot's floor in
/// three of five, door thresholds ([`DOOR_THRESHOLD_CHANCE`]) and 2–6 more objects of
/// [`furniture::SMALL_ROBOT_KINDS`] (more in larger rooms).
pub fn small_robot_room(seed: u64) -> Room {
    let mut room = Room::generate(seed);
    // Drawn from a stream of their own, so the rest of the room is as it was without them.
    add_door_thresholds(&mut room, &mut Rng::derive(seed, 0x7E5D));
    let mut rng = Rng::derive(seed, 0x5B0B);
    if rng.chance(0.6) {
        let kind = *rng.pick(&SMALL_ROBOT_FLOOR_KINDS);
        room.materials[Room::FLOOR] = small_robot_floor(&mut rng, kind);
    }
    let area = room.extent[0] * room.extent[1];
    let extra = 2 + (area / 6.0) as usize + rng.below(3);
    room.add_objects(&mut rng, &furniture::SMALL_ROBOT_KINDS, extra);
    room
}

/// Puts a [`Kind::DoorThreshold`] across each door of `room` at [`DOOR_THRESHOLD_CHANCE`]:
/// as wide as the door plus 1 cm on each side, touching the wall inside the room. Doors keep
/// the floor in front of them clear of other objects, so a threshold never overlaps one.
fn add_door_thresholds(room: &mut Room, rng: &mut Rng) {
    let doors: Vec<_> = room
        .openings
        .iter()
        .filter(|o| !o.window)
        .copied()
        .collect();
    for door in doors {
        if !rng.chance(DOOR_THRESHOLD_CHANCE) {
            continue;
        }
        let wall = room.walls[door.wall];
        let dir = wall.direction();
        let mut size = furniture::random_size(rng, Kind::DoorThreshold);
        size.length = door.width + 0.02;
        let along = door.s0 + door.width / 2.0;
        let off = size.depth / 2.0 + 0.002;
        let centre = [
            wall.a[0] + dir[0] * along + wall.inward[0] * off,
            wall.a[1] + dir[1] * along + wall.inward[1] * off,
        ];
        room.push_object(rng, Kind::DoorThreshold, size, centre, dir[1].atan2(dir[0]));
    }
}

/// [`small_robot_room`] ready to render.
pub fn small_robot_simulator(seed: u64) -> Simulator {
    let room = small_robot_room(seed);
    let lighting = Lighting::bake(&room);
    Simulator { room, lighting }
}

/// A small robot's camera: its lens and image size, and its mount on the robot.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SmallRobotCamera {
    /// Lens (with its distortion) and image size.
    pub intrinsics: Intrinsics,
    /// Half the field of the lens's image circle, radians, for a fisheye whose circle does not
    /// cover the whole image (black corners); `None` when the image is covered.
    pub field_limit_rad: Option<f32>,
    /// Height above the floor and downward pitch.
    pub mount: CameraMount,
    /// What the camera module does after the lens.
    pub look: CameraLook,
}

impl SmallRobotCamera {
    /// A random small robot's camera: one of [`SMALL_ROBOT_RESOLUTIONS`]; in three of five a
    /// pinhole-like lens of 60–110° horizontal field (half of them with the barrel distortion
    /// of a cheap wide lens, radial `k1` from −0.15 to −0.03), in two of five an equidistant
    /// fisheye whose image circle (140–170° across) spans 1.0–1.4 image widths, so that a
    /// circle narrower than the diagonal leaves black corners; 5–30 cm above the floor,
    /// pitched 0–30° down, and a random [`CameraLook`].
    pub fn random(rng: &mut Rng) -> Self {
        let (w, h) = *rng.pick(&SMALL_ROBOT_RESOLUTIONS);
        let (intrinsics, field_limit_rad) = if rng.chance(0.6) {
            let hfov = rng.range(60.0, 110.0).to_radians();
            let k = Intrinsics::from_hfov(w, h, hfov);
            if rng.chance(0.5) {
                let barrel = Distortion::RadialTangential {
                    k1: rng.range(-0.15, -0.03),
                    k2: 0.0,
                    p1: 0.0,
                    p2: 0.0,
                    k3: 0.0,
                };
                let lens = k.with_distortion(barrel);
                // A strong barrel on a wide lens can fold over inside the image: keep the
                // pinhole then.
                (if lens.validate().is_ok() { lens } else { k }, None)
            } else {
                (k, None)
            }
        } else {
            let half_field = rng.range(70.0, 85.0).to_radians();
            let circle_radius_px = rng.range(0.5, 0.7) * w as f64;
            let f = circle_radius_px / half_field;
            let fisheye = Distortion::Fisheye {
                k1: rng.range(-0.03, 0.03),
                k2: 0.0,
                k3: 0.0,
                k4: 0.0,
            };
            let k = Intrinsics {
                width: w,
                height: h,
                fx: f,
                fy: f,
                cx: (w as f64 - 1.0) / 2.0,
                cy: (h as f64 - 1.0) / 2.0,
                distortion: fisheye,
            };
            (k, Some(half_field as f32))
        };
        Self {
            intrinsics,
            field_limit_rad,
            mount: CameraMount {
                height_m: rng.range(0.05, 0.30),
                pitch_rad: rng.range(0.0, 30.0f64.to_radians()),
            },
            look: CameraLook::random(rng),
        }
    }
}

/// Scene `index` of the small-robot dataset with seed `seed`: a small-robot room, a random
/// [`SmallRobotCamera`] placed as `view` asks, the frame pair rendered and given the camera's
/// look. `meta.json` says `"style": "small_robot"` and carries the look.
pub fn generate_small_robot_scene(seed: u64, index: u64, view: View) -> GeneratedScene {
    let room_seed = crate::scene::scene_room_seed(seed, index);
    let sim = small_robot_simulator(room_seed);
    let mut rng = Rng::derive(room_seed, 0x5B0C);
    let camera = SmallRobotCamera::random(&mut rng);
    let map = occupancy_map(&sim.room);
    let mut cam = place_camera_for(&mut rng, &sim.room, &map, view);
    cam.mount = camera.mount;
    let mut opts = random_camera_options(&mut rng, room_seed);
    opts.field_limit_rad = camera.field_limit_rad;
    // Small sensors are noisier than the classic camera.
    opts.noise_sigma = rng.range(1.0, 6.0) as f32;
    let mut scene = scene_at(
        &sim,
        &map,
        seed,
        index,
        &camera.intrinsics,
        &cam,
        &opts,
        None,
    );
    scene.data.frame0 = camera.look.apply(&scene.data.frame0);
    if let Some(f1) = &scene.data.frame1 {
        scene.data.frame1 = Some(camera.look.apply(f1));
    }
    scene.frame0.rgb = scene.data.frame0.clone();
    let extra = &mut scene.data.meta.extra;
    extra.insert("style".into(), "small_robot".into());
    if let Ok(look) = serde_json::to_value(camera.look) {
        extra.insert("look".into(), look);
    }
    scene
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::truth::{OBSTACLE_Z_MAX, OBSTACLE_Z_MIN};

    #[test]
    fn a_small_robot_room_keeps_the_classic_room_and_adds_clutter_that_fits() {
        for seed in [1u64, 7, 42, 1234] {
            let classic = Room::generate(seed);
            let room = small_robot_room(seed);
            // The classic furniture, unchanged and first.
            assert!(room.objects.len() > classic.objects.len(), "seed {seed}");
            for (a, b) in classic.objects.iter().zip(&room.objects) {
                assert_eq!((a.kind, a.centre, a.yaw), (b.kind, b.centre, b.yaw));
            }
            let added = &room.objects[classic.objects.len()..];
            // Thresholds first (at doors), then the clutter.
            let thresholds = added
                .iter()
                .take_while(|o| o.kind == Kind::DoorThreshold)
                .count();
            assert!(
                added[thresholds..]
                    .iter()
                    .all(|o| furniture::SMALL_ROBOT_KINDS.contains(&o.kind))
            );
            // Every added object lies inside the room and clear of every other footprint.
            for (i, o) in added.iter().enumerate() {
                let corners = crate::room::rect_corners(
                    o.centre,
                    [o.size.length / 2.0, o.size.depth / 2.0],
                    o.yaw,
                );
                assert!(corners.iter().all(|p| room.contains(p[0], p[1])), "{o:?}");
                for (j, other) in room.objects.iter().enumerate() {
                    if j == classic.objects.len() + i {
                        continue;
                    }
                    assert!(!crate::room::rects_overlap(
                        (o.centre, [o.size.length / 2.0, o.size.depth / 2.0], o.yaw),
                        (
                            other.centre,
                            [other.size.length / 2.0, other.size.depth / 2.0],
                            other.yaw
                        )
                    ));
                }
            }
        }
    }

    /// Over 60 rooms, about three doors of five get a threshold; each spans its door (1 cm
    /// beyond each side), touches the wall from inside, is 0.8–2.5 cm high, and is an obstacle
    /// in the room's truth map; windows never get one.
    #[test]
    fn door_thresholds_lie_across_doors_against_the_wall_and_block_the_car() {
        let (mut doors, mut thresholds) = (0usize, 0usize);
        for seed in 0..60u64 {
            let room = small_robot_room(seed);
            let map = occupancy_map(&room);
            let door_list: Vec<_> = room.openings.iter().filter(|o| !o.window).collect();
            doors += door_list.len();
            for t in room
                .objects
                .iter()
                .filter(|o| o.kind == Kind::DoorThreshold)
            {
                thresholds += 1;
                assert!(
                    (0.008..=0.025).contains(&t.size.height) && t.size.height > OBSTACLE_Z_MIN,
                    "{t:?}"
                );
                // Its door: the one whose middle it stands in front of.
                let door = door_list
                    .iter()
                    .find(|d| {
                        let w = room.walls[d.wall];
                        let s = d.s0 + d.width / 2.0;
                        let m = [
                            w.a[0] + (w.b[0] - w.a[0]) / w.length * s,
                            w.a[1] + (w.b[1] - w.a[1]) / w.length * s,
                        ];
                        let off = [t.centre[0] - m[0], t.centre[1] - m[1]];
                        let into = off[0] * w.inward[0] + off[1] * w.inward[1];
                        (off[0].hypot(off[1]) - into).abs() < 1e-4
                            && (into - (t.size.depth / 2.0 + 0.002)).abs() < 1e-4
                    })
                    .unwrap_or_else(|| panic!("seed {seed}: a threshold at no door: {t:?}"));
                assert!((t.size.length - (door.width + 0.02)).abs() < 1e-5, "{t:?}");
                let [px, py] = crate::truth::room_to_map_px(
                    &room,
                    f64::from(t.centre[0]),
                    f64::from(t.centre[1]),
                );
                assert_eq!(
                    map.get_pixel(px.round() as u32, py.round() as u32).0[0],
                    0,
                    "seed {seed}: the threshold is an obstacle in the truth map"
                );
            }
        }
        let share = thresholds as f64 / doors as f64;
        assert!(
            doors > 60 && (0.45..=0.75).contains(&share),
            "{thresholds} thresholds at {doors} doors"
        );
    }

    #[test]
    fn office_chairs_stand_on_five_spokes_that_block_the_car_and_a_seat_that_does_not() {
        let mut rng = Rng::new(2);
        let size = furniture::random_size(&mut rng, Kind::OfficeChair);
        let parts = furniture::build(&mut rng, Kind::OfficeChair, size, 1.0, 2.0, 0.3);
        let low: Vec<_> = parts
            .iter()
            .filter(|p| {
                let (z0, z1) = p.shape.z_range();
                z1 >= OBSTACLE_Z_MIN && z0 <= OBSTACLE_Z_MAX
            })
            .collect();
        // Five spokes, five castors and the column reach the car's height; seat and back do not.
        assert_eq!(low.len(), 2 * furniture::OFFICE_CHAIR_SPOKES + 1);
        assert_eq!(parts.len(), low.len() + 2);
        // The castors sit on the base's circle, 72° apart.
        let castors: Vec<[f32; 2]> = parts
            .iter()
            .filter_map(|p| match p.shape {
                crate::geometry::Shape::Sphere { cx, cy, .. } => Some([cx - 1.0, cy - 2.0]),
                _ => None,
            })
            .collect();
        assert_eq!(castors.len(), 5);
        for (i, c) in castors.iter().enumerate() {
            let r = (c[0] * c[0] + c[1] * c[1]).sqrt();
            assert!((r - (size.length / 2.0 - 0.025)).abs() < 1e-4, "{r}");
            let a = c[1].atan2(c[0]);
            let want = 0.3 + i as f32 * std::f32::consts::TAU / 5.0;
            // The angle between them, folded into [0, pi].
            let diff = (a - want).sin().atan2((a - want).cos()).abs();
            assert!(diff < 1e-3, "{a} {want}");
        }
    }

    #[test]
    fn a_cable_is_a_connected_run_about_a_centimetre_high() {
        let mut rng = Rng::new(11);
        for _ in 0..20 {
            let size = furniture::random_size(&mut rng, Kind::Cable);
            let parts = furniture::build(&mut rng, Kind::Cable, size, 0.0, 0.0, 0.0);
            assert_eq!(parts.len(), 4);
            let mut total = 0.0;
            for p in &parts {
                let (z0, z1) = p.shape.z_range();
                assert!(z0 == 0.0 && (0.005..=0.012).contains(&z1), "{z1}");
                if let crate::geometry::Shape::Box { hx, .. } = p.shape {
                    total += 2.0 * hx - z1;
                }
                // Within the footprint's envelope (half a thickness of slack at the ends).
                let [lo, hi] = p.shape.aabb();
                assert!(lo.x >= -size.length / 2.0 - 0.02 && hi.x <= size.length / 2.0 + 0.02);
                assert!(lo.y >= -size.depth / 2.0 - 0.02 && hi.y <= size.depth / 2.0 + 0.02);
            }
            // The runs span the cable's length at least (straight or wandering).
            assert!(total >= size.length - 1e-3, "{total} {}", size.length);
        }
    }

    #[test]
    fn tape_lines_paint_the_floor_at_their_spacing() {
        let mut rng = Rng::new(4);
        let mut m = small_robot_floor(&mut rng, "taped_concrete");
        let tape = m.tape.expect("taped concrete has tape");
        m.tape = Some(Tape {
            colour: [1.0, 1.0, 0.0],
            ..tape
        });
        // On a line's centre (one spacing away from the offset) the colour is the tape's.
        let on = m.albedo(0.3, tape.offset + tape.spacing, 0.001);
        assert!((on[0] - 1.0).abs() < 1e-3 && on[2].abs() < 1e-3, "{on:?}");
        // Half a spacing away it is the concrete's.
        let off = m.albedo(0.3, tape.offset + tape.spacing * 0.5, 0.001);
        let bare =
            Material { tape: None, ..m }.albedo(0.3, tape.offset + tape.spacing * 0.5, 0.001);
        assert_eq!(off, bare);
    }

    #[test]
    fn small_robot_scenes_are_seeded_and_carry_their_camera() {
        let a = generate_small_robot_scene(3, 1, View::IntoRoom);
        let b = generate_small_robot_scene(3, 1, View::IntoRoom);
        assert_eq!(a.data.frame0, b.data.frame0);
        let m = &a.data.meta;
        assert_eq!(m.extra["style"], "small_robot");
        assert!(m.extra.contains_key("look"));
        assert!(SMALL_ROBOT_RESOLUTIONS.contains(&(m.width, m.height)));
        assert_eq!(a.data.frame0.dimensions(), (m.width, m.height));
        let floor = a.data.floor0.as_ref().expect("floor truth");
        assert_eq!(floor.dimensions(), (m.width, m.height));
        assert!(
            (0.05..=0.30).contains(&m.camera.height_m),
            "{}",
            m.camera.height_m
        );
    }
}
