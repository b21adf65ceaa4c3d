//! Floor distances through a distorted lens: a floor mask seen by a fisheye camera gives the
//! true distances when the camera's distortion is given, and wrong ones when it is read as a
//! pinhole.

use groundnav_core::camera::{CameraMount, Intrinsics};
use groundnav_core::lens::Distortion;
use groundnav_depth::floor_geometry::{ColumnParams, FloorMask, column_distances};

#[test]
fn free_space_distances_use_the_undistorted_rays() {
    let pinhole = Intrinsics::from_hfov(224, 224, 90f64.to_radians());
    let lens = pinhole.with_distortion(Distortion::from_model("equidistant", &[0.0; 4]).unwrap());
    let mount = CameraMount {
        height_m: 0.1,
        pitch_rad: 0.2,
    };
    // What the fisheye sees: floor nearer than 0.15 m ahead, a wall there.
    let mask = FloorMask::from_fn(224, 224, |x, y| {
        mount
            .pixel_to_floor(&lens, x as f64, y as f64)
            .is_some_and(|[forward, _]| forward < 0.15)
    });
    let params = ColumnParams::default();
    let with_lens = column_distances(&lens, &mount, &mask, None, &params);
    let as_pinhole = column_distances(&pinhole, &mount, &mask, None, &params);
    for x in [40, 111, 180] {
        let f = with_lens[x].flat_floor_point.unwrap().forward_m;
        // One pixel row is about 3 mm of floor there.
        assert!((f - 0.15).abs() < 0.005, "column {x}: {f}");
    }
    // Read as a pinhole, the same columns are 6 mm (centre) to 2 cm (sides) off.
    let off = |x: usize| (as_pinhole[x].flat_floor_point.unwrap().forward_m - 0.15).abs();
    assert!(off(111) > 0.004 && off(40) > 0.015 && off(180) > 0.015);
}
