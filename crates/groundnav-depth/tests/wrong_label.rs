//! A wall band that the floor mask calls floor: the prior puts it on the floor plane, beyond
//! the wall, and the photometric check of the triangulation (`photometric_check`, off by
//! default) must not report that depth. Above such a band, a plain wall's flow is the prior's
//! (its foot too far away): the prior check (`prior_check`, off in `PairParams::default()`,
//! on in the CLI) must not report that depth either, while a textured wall keeps its measured
//! depth, and a plain wall beside a textured one whose foot the frames confirm keeps the
//! prior's (right) depth within the confirmed columns' reach.

mod common;

use common::texture;
use groundnav_core::Plane;
use groundnav_core::camera::{CameraMount, Intrinsics};
use groundnav_depth::floor_geometry::FloorMask;
use groundnav_depth::motion::CameraMotion;
use groundnav_depth::pair::{PairInput, PairParams, PairResult, PriorCheck, depth_from_pair};
use groundnav_depth::triangulation::Validity;

/// Camera 10 cm above a textured floor, pitched down 12°, facing a textured wall 0.8 m ahead.
struct Room {
    k: Intrinsics,
    mount: CameraMount,
    wall_m: f64,
    /// A wall without texture: only the sensor's noise (+-3 grey levels, new in every frame).
    plain_wall: bool,
    /// Also plain: the wall to the right of this lateral position (metres, + = left).
    plain_right_of_m: Option<f64>,
}

/// Sensor noise of pixel `(u, v)` in frame `frame`, grey levels in [-3, 3].
fn noise(u: usize, v: usize, frame: u64) -> f64 {
    let mut x = (u as u64) << 32 ^ (v as u64) << 8 ^ frame ^ 0x9E37_79B9_7F4A_7C15;
    x ^= x >> 33;
    x = x.wrapping_mul(0xff51_afd7_ed55_8ccd);
    x ^= x >> 33;
    (x % 6001) as f64 / 1000.0 - 3.0
}

/// What a pixel sees: the floor point (forward, left) or the wall point (left, height), metres,
/// and its depth along the optical axis.
enum Hit {
    Floor(f64, f64, f64),
    Wall(f64, f64, f64),
}

impl Room {
    /// The camera 10 cm high, pitched down 12°, the wall 0.8 m ahead.
    fn new(plain_wall: bool) -> Self {
        Room {
            k: Intrinsics::raspberry_pi_640x480(),
            mount: CameraMount {
                height_m: 0.1,
                pitch_rad: 12f64.to_radians(),
            },
            wall_m: 0.8,
            plain_wall,
            plain_right_of_m: None,
        }
    }

    /// Depth of the pair seen before and after a 10 cm move to the right, with the mask that
    /// calls the lowest `band_m` of the wall floor.
    fn depth(&self, band_m: f64, opts: &PairParams) -> PairResult {
        let b = 0.1;
        let (f0, f1) = (self.render(0.0), self.render(b));
        let mask = self.band_mask(band_m);
        let input = PairInput {
            frame0: &f0,
            frame1: &f1,
            intrinsics: self.k,
            motion: CameraMotion::translation([b, 0.0, 0.0]),
            mount: Some(self.mount),
            floor: Some(&mask),
        };
        depth_from_pair(&input, opts).unwrap()
    }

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
        let frame = right_m.to_bits();
        Plane::from_fn(w, h, |u, v| {
            let grey = match self.hit(u as f64, v as f64) {
                Hit::Floor(f, l, _) => texture((l - right_m) * 300.0, f * 300.0),
                Hit::Wall(..) if self.plain_wall => 128.0,
                Hit::Wall(l, ..) if self.plain_right_of_m.is_some_and(|m| l < m) => 128.0,
                Hit::Wall(l, z, _) => texture((l - right_m) * 300.0 + 777.0, z * 300.0),
            };
            (grey + noise(u, v, frame)) as f32
        })
    }

    /// The mask that calls the lowest `band_m` of the wall floor (a skirting board taken for
    /// floor).
    fn band_mask(&self, band_m: f64) -> FloorMask {
        FloorMask::from_fn(640, 480, |u, v| match self.hit(u as f64, v as f64) {
            Hit::Floor(..) => true,
            Hit::Wall(_, z, _) => z < band_m,
        })
    }
}

#[test]
fn a_wall_band_labelled_floor_is_invalid_or_at_the_wall_and_the_floor_keeps_its_depth() {
    let room = Room::new(false);
    let b = 0.1;
    // The mask calls the lowest 5 cm of the wall floor (a skirting board taken for floor).
    let band_m = 0.05;
    let unchecked = PairParams::default();
    let mut checked = unchecked;
    checked.triangulation.photometric_check = true;
    let checked = room.depth(band_m, &checked);
    let unchecked = room.depth(band_m, &unchecked);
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

/// Depth of the wall pixels 8-30 cm above the floor (above the band) whose match stays in view,
/// for one wall and a mask that calls its lowest `band_m` floor: (wall pixels, valid ones,
/// valid ones more than 10% off, prior-dependent ones).
fn wall_above_the_band(
    plain_wall: bool,
    band_m: f64,
    check: Option<PriorCheck>,
) -> (usize, usize, usize, usize) {
    let room = Room::new(plain_wall);
    let opts = PairParams {
        prior_check: check,
        ..PairParams::default()
    };
    let r = room.depth(band_m, &opts);
    let (mut wall, mut valid, mut wrong, mut prior_dependent) = (0, 0, 0, 0);
    for v in (0..480).step_by(2) {
        for u in (100..620).step_by(2) {
            if let Hit::Wall(_, h, z) = room.hit(u as f64, v as f64)
                && (0.08..0.3).contains(&h)
            {
                wall += 1;
                if let Some(e) = r.depth.depth(u, v) {
                    valid += 1;
                    wrong += usize::from((e as f64 - z).abs() > 0.1 * z);
                }
                prior_dependent += usize::from(r.depth.validity(u, v) == Validity::PriorDependent);
            }
        }
    }
    (wall, valid, wrong, prior_dependent)
}

#[test]
fn a_plain_wall_whose_depth_is_the_priors_guess_is_invalid_with_the_prior_check() {
    let (wall, valid, wrong, _) = wall_above_the_band(true, 0.05, None);
    assert!(wall > 5000, "{wall} wall pixels");
    // Unchecked, the noise passes the texture test, the flow stays at the prior, and the
    // prior stands the wall on the band's top, a floor point beyond the wall: most valid
    // pixels are more than 10% off (when written: 18200 of 18460 valid, all of them off).
    assert!(valid * 2 > wall, "unchecked: {valid} of {wall} valid");
    assert!(
        wrong * 2 > valid,
        "unchecked: {wrong} of {valid} valid pixels wrong"
    );
    // Checked: no wrong depth is reported but for a handful of pixels (when written: none
    // valid, 18200 prior-dependent).
    let (_, valid_c, wrong_c, dependent) =
        wall_above_the_band(true, 0.05, Some(PriorCheck::default()));
    assert!(
        wrong_c * 100 <= wall,
        "checked: {wrong_c} of {wall} wrong ({valid_c} valid)"
    );
    assert!(
        dependent * 10 > wall * 9,
        "{dependent} of {wall} prior-dependent"
    );
}

#[test]
fn a_textured_wall_keeps_its_measured_depth_with_the_prior_check() {
    // The true mask: the prior stands the wall on its foot, the second hypothesis a fifth
    // nearer (84 px of flow instead of 67), and the texture pulls both to the wall.
    let (wall, valid, wrong, _) = wall_above_the_band(false, 0.0, None);
    let (_, valid_c, wrong_c, dependent) =
        wall_above_the_band(false, 0.0, Some(PriorCheck::default()));
    assert!(wall > 5000, "{wall} wall pixels");
    // The frames decide this wall's flow from either prior: the check keeps (nearly) every
    // valid pixel, and their depth is right (when written: 18209 valid either way, none off).
    assert!(valid * 10 > wall * 8, "unchecked: {valid} of {wall} valid");
    assert!(
        valid_c * 100 >= valid * 99,
        "checked: {valid_c} valid of {valid} unchecked ({dependent} prior-dependent)"
    );
    assert!(
        wrong_c * 100 <= valid_c && wrong * 100 <= valid,
        "{wrong_c} / {wrong} wrong"
    );
}

#[test]
fn prior_dependent_pixels_beside_a_confirmed_wall_are_kept() {
    // The true mask; the wall textured on the left and plain right of 10 cm left of the
    // optical axis. Plain columns' flow is the prior's (a wall on its true foot, so right);
    // the textured columns confirm their boundary, and the check keeps the plain columns
    // within reach of them and drops the others.
    let mut room = Room::new(false);
    room.plain_right_of_m = Some(0.1);
    let reach = 0.1;
    let depth = |check: Option<PriorCheck>| {
        room.depth(
            0.0,
            &PairParams {
                prior_check: check,
                ..PairParams::default()
            },
        )
    };
    let with_reach = |confirmed_reach| {
        Some(PriorCheck {
            confirmed_reach,
            ..PriorCheck::default()
        })
    };
    let unchecked = depth(None);
    let (strict, kept) = (depth(with_reach(None)), depth(with_reach(Some(reach))));
    // The confirmed columns end a little right of where the plain wall begins (the texture's
    // flow reaches a few pixels into it).
    let confirmed = |r: &PairResult| {
        r.columns.as_ref().map_or(0, |c| {
            c.iter()
                .filter(|c| c.agree)
                .map(|c| c.column)
                .max()
                .unwrap_or(0)
        })
    };
    let last_confirmed = confirmed(&strict);
    let reach_px = (reach * 640.0) as usize;
    let (mut near, mut near_strict, mut near_kept, mut far, mut far_kept) = (0, 0, 0, 0, 0);
    for v in (0..480).step_by(2) {
        for u in (100..620).step_by(2) {
            let Hit::Wall(l, z, d) = room.hit(u as f64, v as f64) else {
                continue;
            };
            // Plain wall pixels 5-30 cm up that are valid without the check.
            if l >= 0.1 || !(0.05..0.3).contains(&z) || unchecked.depth.depth(u, v).is_none() {
                continue;
            }
            let right = |e: Option<f32>| e.is_some_and(|e| (e as f64 - d).abs() <= 0.1 * d);
            if u > last_confirmed + 4 && u + 4 < last_confirmed + reach_px {
                near += 1;
                near_strict += usize::from(strict.depth.depth(u, v).is_some());
                near_kept += usize::from(right(kept.depth.depth(u, v)));
            } else if u > last_confirmed + reach_px + 24 {
                far += 1;
                far_kept += usize::from(kept.depth.depth(u, v).is_some());
            }
        }
    }
    assert!(
        near > 300 && far > 300,
        "{near} near, {far} far plain wall pixels"
    );
    // Of the plain wall's pixels valid without the check: strictly checked, most near the
    // texture are dropped; with the reach they are kept, within 10% of the wall's depth; the far ones
    // are dropped either way.
    assert!(
        near_strict * 2 < near,
        "strict: {near_strict} of {near} valid"
    );
    assert!(
        near_kept * 10 > near * 9,
        "kept: {near_kept} of {near} right"
    );
    assert!(far_kept * 10 < far, "far: {far_kept} of {far} valid");
}
