//! The Foxglove messages of one frame, built from what the recorder is given.

use crate::frame::MaskView;
use crate::topics::{FRAME_BASE, FRAME_CAMERA, FRAME_MAP, FRAME_ODOM, FRAME_OPTICAL};
use foxglove::messages::{
    CameraCalibration, CompressedImage, FrameTransform, FrameTransforms, Grid, PackedElementField,
    Pose as FoxPose, PoseInFrame, PosesInFrame, Quaternion, Timestamp, Vector2, Vector3,
    packed_element_field::NumericType,
};
use groundnav_core::grid::OccupancyGrid;
use groundnav_core::ros_map::{corner_origin, occupancy_data};
use groundnav_protocol::{CameraSpec, LensModel, Pose};

/// A protobuf timestamp of `ns` nanoseconds since the Unix epoch (saturating at 2106).
pub fn timestamp(ns: u64) -> Timestamp {
    let sec = (ns / 1_000_000_000).min(u32::MAX as u64) as u32;
    Timestamp::new(sec, (ns % 1_000_000_000) as u32)
}

/// The rotation of `yaw` radians about +z.
fn yaw_quaternion(yaw: f64) -> Quaternion {
    let h = yaw / 2.0;
    Quaternion {
        x: 0.0,
        y: 0.0,
        z: h.sin(),
        w: h.cos(),
    }
}

/// `a` then `b` (the Hamilton product `a * b`).
fn compose(a: &Quaternion, b: &Quaternion) -> Quaternion {
    Quaternion {
        w: a.w * b.w - a.x * b.x - a.y * b.y - a.z * b.z,
        x: a.w * b.x + a.x * b.w + a.y * b.z - a.z * b.y,
        y: a.w * b.y - a.x * b.z + a.y * b.w + a.z * b.x,
        z: a.w * b.z + a.x * b.y - a.y * b.x + a.z * b.w,
    }
}

const IDENTITY: Quaternion = Quaternion {
    x: 0.0,
    y: 0.0,
    z: 0.0,
    w: 1.0,
};

/// A floor pose as a 3-D pose on the floor (z = 0).
pub fn pose3(p: &Pose) -> FoxPose {
    FoxPose {
        position: Some(Vector3 {
            x: p.x_m,
            y: p.y_m,
            z: 0.0,
        }),
        orientation: Some(yaw_quaternion(p.yaw_rad)),
    }
}

/// `pose` in `frame` at `ns`.
pub fn pose_in_frame(pose: &Pose, frame: &str, ns: u64) -> PoseInFrame {
    PoseInFrame {
        timestamp: Some(timestamp(ns)),
        frame_id: frame.to_string(),
        pose: Some(pose3(pose)),
    }
}

/// Floor poses in `frame` at `ns`.
pub fn poses_in_frame(poses: impl Iterator<Item = Pose>, frame: &str, ns: u64) -> PosesInFrame {
    PosesInFrame {
        timestamp: Some(timestamp(ns)),
        frame_id: frame.to_string(),
        poses: poses.map(|p| pose3(&p)).collect(),
    }
}

/// The plan's points as poses heading along the plan (the last keeps the previous heading).
pub fn plan_poses(points: &[[f64; 2]]) -> impl Iterator<Item = Pose> + '_ {
    let mut yaw = 0.0;
    points.iter().enumerate().map(move |(i, p)| {
        if let Some(n) = points.get(i + 1) {
            yaw = (n[1] - p[1]).atan2(n[0] - p[0]);
        }
        Pose {
            x_m: p[0],
            y_m: p[1],
            yaw_rad: yaw,
        }
    })
}

fn transform(
    parent: &str,
    child: &str,
    t: [f64; 3],
    rotation: Quaternion,
    ns: u64,
) -> FrameTransform {
    FrameTransform {
        timestamp: Some(timestamp(ns)),
        parent_frame_id: parent.to_string(),
        child_frame_id: child.to_string(),
        translation: Some(Vector3 {
            x: t[0],
            y: t[1],
            z: t[2],
        }),
        rotation: Some(rotation),
    }
}

/// `map → odom` (identity), `odom → base_link` (the odometry pose), `base_link → camera`
/// (the camera's height, its pan about z, then its pitch down about y), `camera →
/// camera_optical` (z forward, x right, y down).
pub fn transforms(pose: &Pose, camera: &CameraSpec, pan_rad: f64, ns: u64) -> FrameTransforms {
    let h = camera.pitch_rad / 2.0;
    // A positive rotation about +y turns +x down: the camera's downward pitch.
    let pitch = Quaternion {
        x: 0.0,
        y: h.sin(),
        z: 0.0,
        w: h.cos(),
    };
    let optical = Quaternion {
        x: -0.5,
        y: 0.5,
        z: -0.5,
        w: 0.5,
    };
    FrameTransforms {
        transforms: vec![
            transform(FRAME_MAP, FRAME_ODOM, [0.0; 3], IDENTITY, ns),
            transform(
                FRAME_ODOM,
                FRAME_BASE,
                [pose.x_m, pose.y_m, 0.0],
                yaw_quaternion(pose.yaw_rad),
                ns,
            ),
            transform(
                FRAME_BASE,
                FRAME_CAMERA,
                [0.0, 0.0, camera.height_m],
                compose(&yaw_quaternion(pan_rad), &pitch),
                ns,
            ),
            transform(FRAME_CAMERA, FRAME_OPTICAL, [0.0; 3], optical, ns),
        ],
    }
}

/// The camera's model at `width` x `height` (the declared intrinsics scaled) with the hello's
/// lens distortion in Foxglove's names: `plumb_bob` (`k1 k2 p1 p2 k3`; zeros for a camera
/// without distortion) or `kannala_brandt` (`k1 k2 k3 k4`, OpenCV's fisheye). Distortion acts
/// on normalised coordinates, so scaling leaves it as it is.
pub fn calibration(camera: &CameraSpec, width: u32, height: u32, ns: u64) -> CameraCalibration {
    let sx = width as f64 / camera.width.max(1) as f64;
    let sy = height as f64 / camera.height.max(1) as f64;
    let (fx, fy, cx, cy) = (
        camera.fx * sx,
        camera.fy * sy,
        camera.cx * sx,
        camera.cy * sy,
    );
    let (model, d) = match camera.distortion {
        None => ("plumb_bob", vec![0.0; 5]),
        Some(l) => match l.model {
            LensModel::RadialTangential => ("plumb_bob", vec![l.k1, l.k2, l.p1, l.p2, l.k3]),
            LensModel::Fisheye => ("kannala_brandt", vec![l.k1, l.k2, l.k3, l.k4]),
        },
    };
    CameraCalibration {
        timestamp: Some(timestamp(ns)),
        frame_id: FRAME_OPTICAL.to_string(),
        width,
        height,
        distortion_model: model.to_string(),
        d,
        k: vec![fx, 0.0, cx, 0.0, fy, cy, 0.0, 0.0, 1.0],
        r: vec![1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
        p: vec![fx, 0.0, cx, 0.0, 0.0, fy, cy, 0.0, 0.0, 0.0, 1.0, 0.0],
    }
}

/// An image file's bytes in the optical frame.
pub fn compressed_image(data: Vec<u8>, format: &str, ns: u64) -> CompressedImage {
    CompressedImage {
        timestamp: Some(timestamp(ns)),
        frame_id: FRAME_OPTICAL.to_string(),
        data: data.into(),
        format: format.to_string(),
    }
}

/// The PNG (8-bit grey, 255 floor, 0 not) of a floor mask.
pub fn mask_png(mask: &MaskView<'_>) -> Result<Vec<u8>, image::ImageError> {
    let pixels: Vec<u8> = mask
        .floor
        .iter()
        .map(|&f| if f { 255 } else { 0 })
        .collect();
    let img = image::GrayImage::from_raw(mask.width, mask.height, pixels).ok_or_else(|| {
        image::ImageError::Parameter(image::error::ParameterError::from_kind(
            image::error::ParameterErrorKind::DimensionMismatch,
        ))
    })?;
    let mut out = Vec::new();
    img.write_to(&mut std::io::Cursor::new(&mut out), image::ImageFormat::Png)?;
    Ok(out)
}

/// The map as a Grid in the map frame: its south-west corner at the grid's pose, one INT8
/// field `occupancy` per cell in `nav_msgs/OccupancyGrid` values and order.
pub fn grid(map: &OccupancyGrid, ns: u64) -> Grid {
    let [x, y] = corner_origin(map);
    let r = map.resolution_m();
    Grid {
        timestamp: Some(timestamp(ns)),
        frame_id: FRAME_MAP.to_string(),
        pose: Some(FoxPose {
            position: Some(Vector3 { x, y, z: 0.0 }),
            orientation: Some(IDENTITY),
        }),
        column_count: map.width() as u32,
        cell_size: Some(Vector2 { x: r, y: r }),
        row_stride: map.width() as u32,
        cell_stride: 1,
        fields: vec![PackedElementField {
            name: "occupancy".to_string(),
            offset: 0,
            r#type: NumericType::Int8 as i32,
        }],
        data: occupancy_data(map)
            .into_iter()
            .map(|v| v as u8)
            .collect::<Vec<u8>>()
            .into(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use groundnav_protocol::LensDistortion;

    fn rotate(q: &Quaternion, v: [f64; 3]) -> [f64; 3] {
        let p = Quaternion {
            x: v[0],
            y: v[1],
            z: v[2],
            w: 0.0,
        };
        let conj = Quaternion {
            x: -q.x,
            y: -q.y,
            z: -q.z,
            w: q.w,
        };
        let r = compose(&compose(q, &p), &conj);
        [r.x, r.y, r.z]
    }

    fn close(a: [f64; 3], b: [f64; 3]) -> bool {
        a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-9)
    }

    #[test]
    fn the_calibration_carries_the_lens_in_foxgloves_names() {
        let mut spec = CameraSpec {
            width: 320,
            height: 240,
            fx: 250.0,
            fy: 250.0,
            cx: 159.5,
            cy: 119.5,
            height_m: 0.1,
            pitch_rad: 0.0,
            max_pan_rad: None,
            distortion: None,
        };
        let plain = calibration(&spec, 640, 480, 0);
        assert_eq!(
            (plain.distortion_model.as_str(), plain.d),
            ("plumb_bob", vec![0.0; 5])
        );
        assert_eq!(plain.k[0], 500.0);
        spec.distortion = Some(LensDistortion::radial_tangential(
            -0.1, 0.01, 0.001, 0.002, 0.0,
        ));
        let radtan = calibration(&spec, 320, 240, 0);
        assert_eq!(radtan.distortion_model, "plumb_bob");
        assert_eq!(radtan.d, vec![-0.1, 0.01, 0.001, 0.002, 0.0]);
        spec.distortion = Some(LensDistortion {
            model: LensModel::Fisheye,
            k1: -0.02,
            k2: 0.004,
            p1: 0.0,
            p2: 0.0,
            k3: 0.0,
            k4: 0.0001,
        });
        let fisheye = calibration(&spec, 320, 240, 0);
        assert_eq!(fisheye.distortion_model, "kannala_brandt");
        assert_eq!(fisheye.d, vec![-0.02, 0.004, 0.0, 0.0001]);
    }

    #[test]
    fn the_optical_frame_looks_along_the_camera_with_x_right_and_y_down() {
        let spec = CameraSpec {
            width: 640,
            height: 480,
            fx: 500.0,
            fy: 500.0,
            cx: 320.0,
            cy: 240.0,
            height_m: 0.1,
            pitch_rad: 0.0,
            max_pan_rad: None,
            distortion: None,
        };
        let pose = Pose {
            x_m: 0.0,
            y_m: 0.0,
            yaw_rad: 0.0,
        };
        let tf = transforms(&pose, &spec, 0.0, 0);
        let optical = tf.transforms[3].rotation.unwrap();
        assert!(close(rotate(&optical, [0.0, 0.0, 1.0]), [1.0, 0.0, 0.0]));
        assert!(close(rotate(&optical, [1.0, 0.0, 0.0]), [0.0, -1.0, 0.0]));
        assert!(close(rotate(&optical, [0.0, 1.0, 0.0]), [0.0, 0.0, -1.0]));
    }

    #[test]
    fn a_pitched_panned_camera_looks_down_and_to_the_left() {
        let mount = compose(
            &yaw_quaternion(std::f64::consts::FRAC_PI_2),
            &Quaternion {
                x: 0.0,
                y: (0.25f64).sin(),
                z: 0.0,
                w: (0.25f64).cos(),
            },
        );
        // Pitched 0.5 rad down, panned 90 degrees left: the axis points to +y and down.
        let axis = rotate(&mount, [1.0, 0.0, 0.0]);
        assert!(
            close(axis, [0.0, 0.5f64.cos(), -(0.5f64.sin())]),
            "{axis:?}"
        );
    }

    #[test]
    fn the_grid_starts_at_the_south_west_corner() {
        let text = r##"{"width":2,"height":2,"resolution_m":0.5,"origin_m":[1.0,1.0],"rows":["#?",".."]}"##;
        let g = grid(&OccupancyGrid::from_json(text).unwrap(), 0);
        let p = g.pose.unwrap().position.unwrap();
        assert_eq!((p.x, p.y), (0.75, 0.75));
        assert_eq!(&g.data[..], &[0u8, 0, 100, 255]);
    }
}
