//! Depth of known scenes, inverse perspective of known points, floor-boundary distances.

mod common;

use common::texture;
use groundnav_core::Plane;
use groundnav_core::camera::{CameraMount, Intrinsics};
use groundnav_depth::floor_geometry::{
    Boundary, ColumnParams, FloorMask, PriorScene, SolidRule, column_distances,
    inverse_perspective, prior_flow,
};
use groundnav_depth::flow::FlowField;
use groundnav_depth::motion::CameraMotion;
use groundnav_depth::pair::{PairInput, PairParams, depth_from_pair};
use groundnav_depth::triangulation::{DepthError, TriangulationParams, Validity, triangulate};

fn small_camera() -> Intrinsics {
    Intrinsics::raspberry_pi_640x480().scaled_to(320, 240)
}

#[test]
fn a_fronto_parallel_plane_at_three_metres_is_measured_at_three_metres() {
    let k = small_camera();
    let (z, b) = (3.0, 0.1);
    // A textured wall at depth z; the camera moves right by b, so the wall moves left by
    // fx b / z = 8.9 px (not more for farther walls: less).
    let d = k.fx * b / z;
    let f0 = Plane::from_fn(320, 240, |x, y| texture(x as f64, y as f64) as f32);
    let f1 = Plane::from_fn(320, 240, |x, y| texture(x as f64 + d, y as f64) as f32);
    let input = PairInput {
        frame0: &f0,
        frame1: &f1,
        intrinsics: k,
        motion: CameraMotion::translation([b, 0.0, 0.0]),
        mount: None,
        floor: None,
    };
    let r = depth_from_pair(&input, &PairParams::default()).unwrap();
    let mut depths = Vec::new();
    let mut interior = 0;
    for y in 20..220 {
        for x in 40..280 {
            interior += 1;
            if let Some(zz) = r.depth.depth(x, y) {
                depths.push(zz as f64);
            }
        }
    }
    let mut why = std::collections::HashMap::new();
    for y in 20..220 {
        for x in 40..280 {
            *why.entry(format!("{:?}", r.depth.validity(x, y)))
                .or_insert(0) += 1;
        }
    }
    assert!(
        depths.len() as f64 > 0.9 * interior as f64,
        "only {} of {interior} valid: {why:?}",
        depths.len()
    );
    let worst = depths
        .iter()
        .map(|zz| (zz - z).abs() / z)
        .fold(0.0, f64::max);
    // 0.1 px of flow error is 1.1 % of depth at 8.9 px of disparity.
    assert!(worst < 0.015, "worst relative depth error {worst}");
    // The pixels whose match leaves the frame are marked so.
    assert_eq!(r.depth.validity(2, 120), Validity::OutOfView);
}

#[test]
fn depth_from_exact_flow_follows_z_equals_f_b_over_d_for_any_motion() {
    let k = small_camera();
    let motion =
        CameraMotion::translation([0.08, -0.01, 0.03]).with_rotation_vector([0.0, 0.01, 0.0]);
    // A slanted plane: depth 1.5 m at the left edge to 2.5 m at the right.
    let depth_at = |x: usize| 1.5 + x as f64 / 319.0;
    let flow = FlowField::from_fn(320, 240, |x, y| {
        let (u1, v1) = motion
            .reproject(&k, x as f64, y as f64, depth_at(x))
            .unwrap();
        [(u1 - x as f64) as f32, (v1 - y as f64) as f32]
    });
    let textured = Plane::from_fn(320, 240, |x, y| texture(x as f64, y as f64) as f32);
    let params = TriangulationParams {
        min_disparity_px: 0.5,
        ..TriangulationParams::default()
    };
    let d = triangulate(&k, &motion, &textured, &flow, None, &params).unwrap();
    for &(x, y) in &[(100usize, 50usize), (200, 200), (160, 120)] {
        let z = d.depth(x, y).expect("valid") as f64;
        assert!(
            (z - depth_at(x)).abs() < 1e-3,
            "({x},{y}): {z} vs {}",
            depth_at(x)
        );
    }
}

#[test]
fn triangulation_marks_flat_regions_and_rejects_a_static_camera() {
    let k = small_camera();
    let flat = Plane::filled(320, 240, 100.0);
    let flow = FlowField::from_fn(320, 240, |_, _| [-10.0, 0.0]);
    let m = CameraMotion::translation([0.1, 0.0, 0.0]);
    let d = triangulate(&k, &m, &flat, &flow, None, &TriangulationParams::default()).unwrap();
    assert_eq!(d.validity(160, 120), Validity::LowTexture);
    assert_eq!(d.valid_fraction(), 0.0);
    let still = CameraMotion::translation([0.0, 0.0, 0.0]);
    assert_eq!(
        triangulate(
            &k,
            &still,
            &flat,
            &flow,
            None,
            &TriangulationParams::default()
        ),
        Err(DepthError::NoBaseline(0.0))
    );
}

#[test]
fn inverse_perspective_of_known_points() {
    let k = Intrinsics::raspberry_pi_640x480();
    let pitch = 10f64.to_radians();
    let mount = CameraMount {
        height_m: 0.1,
        pitch_rad: pitch,
    };
    // A floor point 1 m straight ahead is seen at an angle atan(0.1 / 1) below the horizontal,
    // i.e. atan(0.1) - pitch below the optical axis, in the centre column.
    let v = k.cy + k.fy * (0.1f64.atan() - pitch).tan();
    let p = inverse_perspective(&k, &mount, k.cx, v).unwrap();
    assert!(
        (p.forward_m - 1.0).abs() < 1e-9 && p.left_m.abs() < 1e-9,
        "{p:?}"
    );
    // Off-axis points round-trip through the projection.
    for &(f, l) in &[(0.5, 0.2), (2.0, -0.6), (3.0, 1.0)] {
        let (u, v) = mount.floor_to_pixel(&k, f, l).unwrap();
        let p = inverse_perspective(&k, &mount, u, v).unwrap();
        assert!((p.forward_m - f).abs() < 1e-9 && (p.left_m - l).abs() < 1e-9);
        assert!((p.range_m() - f64::hypot(f, l)).abs() < 1e-9);
    }
    // Above the horizon there is no floor.
    assert!(inverse_perspective(&k, &mount, k.cx, mount.horizon_v(&k) - 1.0).is_none());
}

#[test]
fn the_flat_floor_prior_is_the_true_floor_flow() {
    let k = Intrinsics::raspberry_pi_640x480();
    let mount = CameraMount {
        height_m: 0.1,
        pitch_rad: 8f64.to_radians(),
    };
    let motion = CameraMotion::translation([0.1, 0.0, 0.0]);
    let f = prior_flow(&k, &mount, &motion, &PriorScene::FlatFloor { far_m: 3.0 });
    // At the bottom row the floor is ~0.19 m away: fx B / Z ~ 280 px to the left.
    let z = mount.floor_depth(&k, 320.0, 479.0).unwrap();
    let [du, dv] = f.at(320, 479);
    assert!(
        (du as f64 + k.fx * 0.1 / z).abs() < 1e-3 && dv.abs() < 1e-4,
        "{du} {dv}"
    );
    assert!(du < -250.0);
    // Above the horizon the prior assumes 3 m.
    let [du, _] = f.at(320, 0);
    assert!((du as f64 + k.fx * 0.1 / 3.0).abs() < 1e-3);
}

#[test]
fn column_distances_come_from_the_last_floor_pixel() {
    let k = Intrinsics::raspberry_pi_640x480();
    let mount = CameraMount {
        height_m: 0.12,
        pitch_rad: 0.1,
    };
    // Floor below row 300 in the left half, no floor in column 400, floor everywhere at 600.
    let mask = FloorMask::from_fn(640, 480, |x, y| match x {
        400 => false,
        600 => true,
        _ => y > 300,
    });
    let cols = column_distances(&k, &mount, &mask, None, &ColumnParams::default());
    assert_eq!(cols[100].boundary, Boundary::Row(300));
    let expect = inverse_perspective(&k, &mount, 100.0, 301.0)
        .unwrap()
        .range_m();
    assert!((cols[100].flat_floor_m.unwrap() - expect).abs() < 1e-12);
    assert_eq!(cols[400].boundary, Boundary::NoFloor);
    assert_eq!(cols[600].boundary, Boundary::Open);
    assert!(cols[100].flow_m.is_none() && !cols[100].agree);
}

#[test]
fn a_textured_floor_seen_by_a_low_camera_is_measured_through_the_floor_prior() {
    // A camera 10 cm above a textured floor moves 10 cm to the right: the nearest floor moves
    // by ~280 px, far beyond the pyramid; the flat-floor prior brings it within reach.
    let k = Intrinsics::raspberry_pi_640x480();
    let mount = CameraMount {
        height_m: 0.1,
        pitch_rad: 12f64.to_radians(),
    };
    let b = 0.1;
    // Texture in floor coordinates (wavelengths 2 to 13 cm); grey above the horizon.
    let floor_tex = |f: f64, l: f64| texture(l * 300.0, f * 300.0) as f32;
    let render = |shift_left_m: f64| {
        Plane::from_fn(640, 480, |u, v| {
            match mount.pixel_to_floor(&k, u as f64, v as f64) {
                Some([f, l]) => floor_tex(f, l + shift_left_m),
                None => 128.0,
            }
        })
    };
    let f0 = render(0.0);
    // After moving right by b, the camera's foot point is b further right (-left).
    let f1 = render(-b);
    let mask = FloorMask::from_fn(640, 480, |u, v| {
        mount.pixel_to_floor(&k, u as f64, v as f64).is_some()
    });
    let input = PairInput {
        frame0: &f0,
        frame1: &f1,
        intrinsics: k,
        motion: CameraMotion::translation([b, 0.0, 0.0]),
        mount: Some(mount),
        floor: Some(&mask),
    };
    let r = depth_from_pair(&input, &PairParams::default()).unwrap();
    let (mut scored, mut valid, mut worst) = (0, 0, 0f64);
    for v in (260..470).step_by(3) {
        for u in (20..620).step_by(3) {
            let z = mount.floor_depth(&k, u as f64, v as f64).unwrap();
            // Only floor within 2 m whose match stays in the second frame.
            if z > 2.0 || (u as f64) < k.fx * b / z + 10.0 {
                continue;
            }
            scored += 1;
            if let Some(est) = r.depth.depth(u, v) {
                valid += 1;
                worst = worst.max((est as f64 - z).abs() / z);
            }
        }
    }
    assert!(
        valid as f64 > 0.8 * scored as f64,
        "{valid} of {scored} valid"
    );
    assert!(worst < 0.03, "worst relative depth error {worst}");
}

/// The rule of `FloorMask::solid_boundaries`, written out directly: scan up from the bottom,
/// count the window of every non-floor pixel.
fn solid_boundaries_reference(mask: &FloorMask, rule: SolidRule) -> Vec<Boundary> {
    let (w, h) = (mask.width(), mask.height());
    let window = rule.window_px.max(1);
    let need = rule.min_non_floor_px.clamp(1, window);
    (0..w)
        .map(|x| {
            for y in (0..h).rev() {
                if mask.is_floor(x, y) {
                    continue;
                }
                let top = (y + 1).saturating_sub(window);
                let count = (top..=y).filter(|&yy| !mask.is_floor(x, yy)).count();
                if count * window >= need * (y + 1 - top) {
                    return if y == h - 1 {
                        Boundary::NoFloor
                    } else {
                        Boundary::Row(y)
                    };
                }
            }
            Boundary::Open
        })
        .collect()
}

#[test]
fn solid_boundaries_skip_speckle_and_match_a_direct_count() {
    // Column 0: floor below row 20, one speckle pixel at row 30 and a two-pixel speckle at
    // rows 25-26. Column 1: a solid obstacle from row 20 up. Column 2: no floor at the bottom.
    // Column 3: floor everywhere but a speckle at the bottom row.
    let mask = FloorMask::from_fn(4, 40, |x, y| match x {
        0 => y >= 20 && y != 30 && y != 25 && y != 26,
        1 => y >= 20,
        2 => y < 39,
        _ => y != 39,
    });
    assert_eq!(
        mask.boundaries(),
        vec![
            Boundary::Row(30),
            Boundary::Row(19),
            Boundary::NoFloor,
            Boundary::NoFloor
        ]
    );
    let rule = SolidRule {
        window_px: 8,
        min_non_floor_px: 6,
    };
    assert_eq!(
        mask.solid_boundaries(rule),
        vec![
            Boundary::Row(19),
            Boundary::Row(19),
            Boundary::Open,
            Boundary::Open
        ]
    );
    // The same rule as the direct count, on pseudo-random masks of every density.
    let mut state = 0x2545_f491_4f6c_dd1du64;
    for density in [0.05, 0.2, 0.5, 0.8] {
        let mask = FloorMask::from_fn(30, 50, |_, _| {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state % 1000) as f64 / 1000.0 >= density
        });
        for (window_px, min_non_floor_px) in [(1, 1), (3, 2), (8, 6), (8, 8), (60, 10)] {
            let rule = SolidRule {
                window_px,
                min_non_floor_px,
            };
            assert_eq!(
                mask.solid_boundaries(rule),
                solid_boundaries_reference(&mask, rule),
                "density {density}, rule {rule:?}"
            );
        }
    }
    // EVERY_PIXEL is the plain rule.
    assert_eq!(
        mask.solid_boundaries(SolidRule::EVERY_PIXEL),
        mask.boundaries()
    );
}
