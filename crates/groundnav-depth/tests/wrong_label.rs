//! A wall band that the floor mask calls floor: the prior puts it on the floor plane, beyond
//! the wall, and the photometric check of the triangulation (`photometric_check`, off by
//! default) must not report that depth.

mod common;

use common::texture;
use groundnav_core::camera::{CameraMount, Intrinsics};
use groundnav_depth::floor_geometry::FloorMask;
use groundnav_depth::motion::CameraMotion;
use groundnav_depth::pair::{PairInput, PairOptions, depth_from_pair};
use groundnav_depth::plane::Plane;

/// Camera 10 cm above a textured floor, pitched down 12°, facing a textured wall 0.8 m ahead.
struct Room {
    k: Intrinsics,
    mount: CameraMount,
    wall_m: f64,
}

/// What a pixel sees: the floor point (forward, left) or the wall point (left, height), metres,
/// and its depth along the optical axis.
enum Hit {
    Floor(f64, f64, f64),
    Wall(f64, f64, f64),
}

impl Room {
    fn hit(&self, u: f64, v: f64) -> Hit {
        let d = self.mount.camera_to_ground() * self.k.ray(u, v);
        let t_wall = if d.x > 1e-9 {
            self.wall_m / d.x
        } else {
            f64::INFINITY
        };
        let t_floor = if d.z < -1e-9 {
            self.mount.height_m / -d.z
        } else {
            f64::INFINITY
        };
        // The ray's camera z is 1, so its parameter is the depth.
        if t_floor < t_wall {
            Hit::Floor(t_floor * d.x, t_floor * d.y, t_floor)
        } else {
            Hit::Wall(t_wall * d.y, self.mount.height_m + t_wall * d.z, t_wall)
        }
    }

    /// The frame seen with the camera moved `right_m` to the right.
    fn render(&self, right_m: f64) -> Plane {
        let (w, h) = (self.k.width as usize, self.k.height as usize);
        Plane::from_fn(w, h, |u, v| match self.hit(u as f64, v as f64) {
            Hit::Floor(f, l, _) => texture((l - right_m) * 300.0, f * 300.0) as f32,
            Hit::Wall(l, z, _) => texture((l - right_m) * 300.0 + 777.0, z * 300.0) as f32,
        })
    }
}

#[test]
fn a_wall_band_labelled_floor_is_invalid_or_at_the_wall_and_the_floor_keeps_its_depth() {
    let room = Room {
        k: Intrinsics::raspberry_pi_640x480(),
        mount: CameraMount {
            height_m: 0.1,
            pitch_rad: 12f64.to_radians(),
        },
        wall_m: 0.8,
    };
    let b = 0.1;
    let (f0, f1) = (room.render(0.0), room.render(b));
    // The mask calls the lowest 5 cm of the wall floor (a skirting board taken for floor).
    let band_m = 0.05;
    let mask = FloorMask::from_fn(640, 480, |u, v| match room.hit(u as f64, v as f64) {
        Hit::Floor(..) => true,
        Hit::Wall(_, z, _) => z < band_m,
    });
    let input = PairInput {
        frame0: &f0,
        frame1: &f1,
        intrinsics: room.k,
        motion: CameraMotion::translation([b, 0.0, 0.0]),
        mount: Some(room.mount),
        floor: Some(&mask),
    };
    let unchecked = PairOptions::default();
    let mut checked = unchecked;
    checked.triangulation.photometric_check = true;
    let checked = depth_from_pair(&input, &checked).unwrap();
    let unchecked = depth_from_pair(&input, &unchecked).unwrap();
    // Band pixels whose match stays well inside the second frame (flow ~ fx b / 0.8 = 67 px).
    let (mut band, mut band_wrong_unchecked, mut band_wrong_checked) = (0, 0, 0);
    let (mut floor, mut floor_valid, mut floor_valid_unchecked, mut floor_worst) = (0, 0, 0, 0f64);
    for v in (150..470).step_by(2) {
        for u in (100..620).step_by(2) {
            let wrong =
                |est: Option<f32>, z: f64| est.is_some_and(|e| (e as f64 - z).abs() > 0.1 * z);
            match room.hit(u as f64, v as f64) {
                Hit::Wall(_, h, z) if h > 0.01 && h < band_m - 0.01 => {
                    band += 1;
                    band_wrong_unchecked += usize::from(wrong(unchecked.depth.depth(u, v), z));
                    band_wrong_checked += usize::from(wrong(checked.depth.depth(u, v), z));
                }
                // Floor nearer than 0.6 m (well below the wall's foot) whose match stays in view.
                Hit::Floor(f, _, z) if f < 0.6 && u as f64 > room.k.fx * b / z + 10.0 => {
                    floor += 1;
                    floor_valid_unchecked += usize::from(unchecked.depth.depth(u, v).is_some());
                    if let Some(e) = checked.depth.depth(u, v) {
                        floor_valid += 1;
                        floor_worst = floor_worst.max((e as f64 - z).abs() / z);
                    }
                }
                _ => {}
            }
        }
    }
    assert!(band > 500, "{band} band pixels");
    // Without the check, part of the band is reported on the floor plane, beyond the wall
    // (231 of 2600 pixels when written; Farneback recovers the rest on this strong texture).
    assert!(
        band_wrong_unchecked * 20 > band,
        "unchecked: {band_wrong_unchecked} of {band} band pixels more than 10% off"
    );
    // With it, at most a tenth of those, under 1% of the band (6 when written).
    assert!(
        band_wrong_checked * 10 <= band_wrong_unchecked && band_wrong_checked * 100 < band,
        "checked: {band_wrong_checked} of {band} band pixels more than 10% off"
    );
    // The floor keeps its valid pixels (at least 95% of those valid without the check) and
    // their depth.
    assert!(
        floor_valid * 100 >= floor_valid_unchecked * 95 && floor_valid * 10 > floor * 8,
        "{floor_valid} of {floor} floor pixels valid ({floor_valid_unchecked} unchecked)"
    );
    assert!(floor_worst < 0.03, "worst floor error {floor_worst}");
}
