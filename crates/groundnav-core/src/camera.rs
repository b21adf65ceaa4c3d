//! The pinhole camera and the flat-floor geometry.
//!
//! Conventions (those of OpenCV and of `DATASET.md`):
//! - image: pixel centres at integer coordinates, `u` to the right, `v` down, in pixels;
//! - camera frame: `x` right, `y` down, `z` along the optical axis (forward), in metres;
//! - room frame: `x`, `y` horizontal, `z` up, the floor is `z = 0`, in metres; the heading (yaw)
//!   is measured from the room's `+x` towards `+y`, so forward is `(cos yaw, sin yaw, 0)`;
//! - ground frame of the camera: origin on the floor under the camera, `x` forward along the
//!   heading, `y` to the left, in metres. This is the frame in which the mapper places floor cells.
//!
//! The camera has no roll; its pitch is positive when it looks down.
//!
//! Lens distortion ([`Intrinsics::distortion`], see [`crate::lens`]) is undone wherever a pixel
//! is back-projected ([`Intrinsics::ray`], and so every floor distance, depth and map cell) and
//! applied wherever a point is projected ([`Intrinsics::project`]); images themselves are not
//! resampled. A camera given without calibration has no distortion.

use crate::lens::Distortion;
use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

/// Intrinsics of an image of `width` x `height` pixels: a pinhole with an optional lens
/// distortion.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Intrinsics {
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
    /// Focal length along `u`, in pixels.
    pub fx: f64,
    /// Focal length along `v`, in pixels.
    pub fy: f64,
    /// Principal point, `u` coordinate in pixels.
    pub cx: f64,
    /// Principal point, `v` coordinate in pixels.
    pub cy: f64,
    /// Lens distortion in normalised coordinates (default and when absent from JSON: none).
    #[serde(default, skip_serializing_if = "Distortion::is_none")]
    pub distortion: Distortion,
}

impl Intrinsics {
    /// Square-pixel intrinsics from a horizontal field of view (radians), with the principal
    /// point at the image centre (`(width - 1) / 2`, `(height - 1) / 2`).
    pub fn from_hfov(width: u32, height: u32, hfov_rad: f64) -> Self {
        let fx = (width as f64 / 2.0) / (hfov_rad / 2.0).tan();
        Self {
            width,
            height,
            fx,
            fy: fx,
            cx: (width as f64 - 1.0) / 2.0,
            cy: (height as f64 - 1.0) / 2.0,
            distortion: Distortion::None,
        }
    }

    /// The same camera with lens distortion `distortion`.
    pub fn with_distortion(self, distortion: Distortion) -> Self {
        Self { distortion, ..self }
    }

    /// The Raspberry Pi camera of the car as the simulator renders it: 640x480, 62 degrees
    /// horizontal field of view.
    pub fn raspberry_pi_640x480() -> Self {
        Self::from_hfov(640, 480, 62f64.to_radians())
    }

    /// The same camera for an image scaled to `width` x `height` pixels.
    pub fn scaled_to(&self, width: u32, height: u32) -> Self {
        let sx = width as f64 / self.width as f64;
        let sy = height as f64 / self.height as f64;
        Self {
            width,
            height,
            fx: self.fx * sx,
            fy: self.fy * sy,
            cx: (self.cx + 0.5) * sx - 0.5,
            cy: (self.cy + 0.5) * sy - 0.5,
            // Distortion acts on normalised coordinates: the same at any scale.
            distortion: self.distortion,
        }
    }

    /// Direction of the ray through pixel `(u, v)` in the camera frame, scaled so that `z = 1`,
    /// with the lens distortion undone (a fisheye ray is capped just under 90 degrees from the
    /// axis, see [`crate::lens::MAX_FISHEYE_THETA_RAD`]).
    pub fn ray(&self, u: f64, v: f64) -> Vector3<f64> {
        let [x, y] = self
            .distortion
            .undistort((u - self.cx) / self.fx, (v - self.cy) / self.fy);
        Vector3::new(x, y, 1.0)
    }

    /// Projects a point of the camera frame (metres) to pixel coordinates, through the lens
    /// distortion; `None` behind the camera (`z <= 0`).
    pub fn project(&self, p: &Vector3<f64>) -> Option<(f64, f64)> {
        if p.z <= 1e-12 {
            return None;
        }
        let [x, y] = self.distortion.distort(p.x / p.z, p.y / p.z);
        Some((self.fx * x + self.cx, self.fy * y + self.cy))
    }

    /// Checks that the values describe a usable camera (positive size and focal lengths, finite
    /// numbers, and a distortion that does not fold over inside the image: see
    /// [`Intrinsics::check_distortion_inverts`]).
    pub fn validate(&self) -> Result<(), String> {
        if self.width == 0 || self.height == 0 {
            return Err(format!(
                "image size {}x{} is empty",
                self.width, self.height
            ));
        }
        for (name, v) in [
            ("fx", self.fx),
            ("fy", self.fy),
            ("cx", self.cx),
            ("cy", self.cy),
        ] {
            if !v.is_finite() {
                return Err(format!("{name} is not a finite number"));
            }
        }
        if self.fx <= 0.0 || self.fy <= 0.0 {
            return Err("focal lengths fx and fy must be positive".into());
        }
        if !self.distortion.is_none() {
            self.check_distortion_inverts()?;
        }
        Ok(())
    }
}

impl Intrinsics {
    /// Checks that the lens distortion is one-to-one over the image: on 16 points of each
    /// segment from the principal point to 36 points of the image border (nine a side), the
    /// undistorted point lies in the same direction, farther out than the one before, and
    /// projects back within 0.01 pixel. Points a fisheye puts beyond 90 degrees from the axis
    /// (the black corners of a lens whose image circle is narrower than the image) are not
    /// checked: no ray describes them ([`Distortion::sees`]).
    pub fn check_distortion_inverts(&self) -> Result<(), String> {
        let (w, h) = ((self.width - 1) as f64, (self.height - 1) as f64);
        let fail = |u: f64, v: f64| {
            Err(format!(
                "the {} distortion does not invert at pixel ({u:.0}, {v:.0}): the model folds \
                 over inside the image (coefficients for another image size or lens?)",
                self.distortion.model_name()
            ))
        };
        for i in 0..=8 {
            let t = i as f64 / 8.0;
            for (bu, bv) in [(t * w, 0.0), (t * w, h), (0.0, t * h), (w, t * h)] {
                let mut last_r = 0.0;
                for s in 1..=16 {
                    let f = s as f64 / 16.0;
                    let (u, v) = (self.cx + f * (bu - self.cx), self.cy + f * (bv - self.cy));
                    let ray = self.ray(u, v);
                    let (xd, yd) = ((u - self.cx) / self.fx, (v - self.cy) / self.fy);
                    if !self.distortion.sees(xd, yd) {
                        // Beyond a fisheye's 90 degrees: the black corners outside its circle,
                        // and every point farther out on this segment.
                        break;
                    }
                    let r = ray.x.hypot(ray.y);
                    let same_way = ray.x * xd + ray.y * yd > 0.0 || xd.hypot(yd) < 1e-12;
                    let back = self.project(&ray);
                    let returns = back.is_some_and(|(pu, pv)| (pu - u).hypot(pv - v) <= 0.01);
                    if !(same_way && returns && r >= last_r) {
                        return fail(u, v);
                    }
                    last_r = r;
                }
            }
        }
        Ok(())
    }
}

/// How the camera sits on the car: height of the optical centre above the floor and downward
/// pitch of the optical axis. No roll.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CameraMount {
    /// Height of the optical centre above the floor, metres.
    pub height_m: f64,
    /// Downward pitch of the optical axis, radians (positive looks down).
    pub pitch_rad: f64,
}

impl CameraMount {
    /// The simulated car's camera (`groundnav-drive`'s car, and the mount `/v1/segment` and
    /// `groundnav segment` assume when none is given): 0.10 m above the floor, pitched 10°
    /// down.
    pub const SIMULATED_CAR: CameraMount = CameraMount {
        height_m: 0.10,
        pitch_rad: 10f64.to_radians(),
    };

    /// Rotation from the camera frame to the ground frame of the camera (`x` forward, `y` left,
    /// `z` up). Its columns are the camera's right, down and forward axes in that frame.
    pub fn camera_to_ground(&self) -> Matrix3<f64> {
        let (s, c) = self.pitch_rad.sin_cos();
        let right = Vector3::new(0.0, -1.0, 0.0);
        let down = Vector3::new(-s, 0.0, -c);
        let forward = Vector3::new(c, 0.0, -s);
        Matrix3::from_columns(&[right, down, forward])
    }

    /// Image row (pixels, may be fractional or outside the image) of the horizon: rays above it
    /// never meet the floor. Exact for a camera without distortion; with distortion the
    /// horizon is a curve, and this is its row on the vertical through the principal point.
    pub fn horizon_v(&self, k: &Intrinsics) -> f64 {
        let [_, y] = k.distortion.distort(0.0, -self.pitch_rad.tan());
        k.cy + k.fy * y
    }

    /// The floor point seen at pixel `(u, v)`, in the ground frame (metres: forward, left), or
    /// `None` when the ray does not descend to the floor.
    pub fn pixel_to_floor(&self, k: &Intrinsics, u: f64, v: f64) -> Option<[f64; 2]> {
        let d = self.camera_to_ground() * k.ray(u, v);
        if d.z >= -1e-9 {
            return None;
        }
        let t = self.height_m / -d.z;
        Some([t * d.x, t * d.y])
    }

    /// Depth along the optical axis (metres) of the floor point seen at pixel `(u, v)`, or `None`
    /// above the horizon.
    pub fn floor_depth(&self, k: &Intrinsics, u: f64, v: f64) -> Option<f64> {
        let d = self.camera_to_ground() * k.ray(u, v);
        if d.z >= -1e-9 {
            return None;
        }
        // The ray is scaled so that its camera z is 1, so the parameter is the depth.
        Some(self.height_m / -d.z)
    }

    /// The pixel at which a floor point of the ground frame (metres: forward, left) appears, or
    /// `None` when it lies behind the camera.
    pub fn floor_to_pixel(
        &self,
        k: &Intrinsics,
        forward_m: f64,
        left_m: f64,
    ) -> Option<(f64, f64)> {
        let p_ground = Vector3::new(forward_m, left_m, -self.height_m);
        let p_cam = self.camera_to_ground().transpose() * p_ground;
        k.project(&p_cam)
    }
}

/// A pose of the car on the floor of a room: position (metres) and heading (radians, from the
/// room's `+x` towards `+y`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct Pose2 {
    /// Position along the room's `x`, metres.
    pub x: f64,
    /// Position along the room's `y`, metres.
    pub y: f64,
    /// Heading, radians.
    pub yaw: f64,
}

impl Pose2 {
    /// Makes a pose from a position (metres) and a heading (radians).
    pub fn new(x: f64, y: f64, yaw: f64) -> Self {
        Self { x, y, yaw }
    }

    /// Maps a point of this pose's frame (metres: forward, left) into the room frame.
    pub fn to_world(&self, forward_m: f64, left_m: f64) -> [f64; 2] {
        let (s, c) = self.yaw.sin_cos();
        [
            self.x + c * forward_m - s * left_m,
            self.y + s * forward_m + c * left_m,
        ]
    }

    /// Maps a point of the room frame into this pose's frame (metres: forward, left).
    pub fn to_local(&self, x: f64, y: f64) -> [f64; 2] {
        let (s, c) = self.yaw.sin_cos();
        let (dx, dy) = (x - self.x, y - self.y);
        [c * dx + s * dy, -s * dx + c * dy]
    }
}

/// A full camera pose in a room: where the car stands, and how the camera is mounted.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CameraPose {
    /// Position and heading of the camera's foot point on the floor.
    pub pose: Pose2,
    /// Height and pitch of the camera.
    pub mount: CameraMount,
}

impl CameraPose {
    /// Rotation from the camera frame to the room frame (columns: right, down, forward).
    pub fn camera_to_room(&self) -> Matrix3<f64> {
        let (sy, cy) = self.pose.yaw.sin_cos();
        // Ground frame (forward, left, up) to room frame: a rotation by yaw about z.
        let ground_to_room = Matrix3::new(cy, -sy, 0.0, sy, cy, 0.0, 0.0, 0.0, 1.0);
        ground_to_room * self.mount.camera_to_ground()
    }

    /// Position of the optical centre in the room frame, metres.
    pub fn centre(&self) -> Vector3<f64> {
        Vector3::new(self.pose.x, self.pose.y, self.mount.height_m)
    }

    /// The same camera moved by `(right_m, down_m, forward_m)` along its own axes, with the
    /// same orientation (the frame-pair move of `DATASET.md`).
    pub fn translated(&self, right_m: f64, down_m: f64, forward_m: f64) -> Self {
        let r = self.camera_to_room();
        let delta = r * Vector3::new(right_m, down_m, forward_m);
        Self {
            pose: Pose2::new(self.pose.x + delta.x, self.pose.y + delta.y, self.pose.yaw),
            mount: CameraMount {
                height_m: self.mount.height_m + delta.z,
                pitch_rad: self.mount.pitch_rad,
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const EPS: f64 = 1e-9;

    #[test]
    fn hfov_gives_the_raspberry_pi_focal_length() {
        let k = Intrinsics::raspberry_pi_640x480();
        // 320 / tan(31 degrees), the value in the blender-dev scenes' meta.json.
        assert!((k.fx - 532.5694).abs() < 1e-3, "fx = {}", k.fx);
        assert_eq!((k.cx, k.cy), (319.5, 239.5));
    }

    #[test]
    fn floor_point_round_trips_through_the_image() {
        let k = Intrinsics::raspberry_pi_640x480();
        let m = CameraMount {
            height_m: 0.12,
            pitch_rad: 10f64.to_radians(),
        };
        for &(u, v) in &[(0.0, 479.0), (319.5, 300.0), (600.0, 250.0), (10.0, 400.0)] {
            let [f, l] = m.pixel_to_floor(&k, u, v).expect("below the horizon");
            let (u2, v2) = m.floor_to_pixel(&k, f, l).expect("in front");
            assert!(
                (u - u2).abs() < 1e-6 && (v - v2).abs() < 1e-6,
                "{u},{v} -> {u2},{v2}"
            );
        }
    }

    #[test]
    fn centre_pixel_of_a_level_camera_never_meets_the_floor() {
        let k = Intrinsics::raspberry_pi_640x480();
        let m = CameraMount {
            height_m: 0.1,
            pitch_rad: 0.0,
        };
        assert_eq!(m.pixel_to_floor(&k, k.cx, k.cy), None);
        assert!((m.horizon_v(&k) - k.cy).abs() < EPS);
    }

    #[test]
    fn floor_distance_matches_trigonometry_on_the_optical_axis() {
        let k = Intrinsics::raspberry_pi_640x480();
        let pitch = 15f64.to_radians();
        let m = CameraMount {
            height_m: 0.1,
            pitch_rad: pitch,
        };
        // The optical axis meets the floor at h / tan(pitch) ahead, at depth h / sin(pitch).
        let [f, l] = m.pixel_to_floor(&k, k.cx, k.cy).unwrap();
        assert!((f - 0.1 / pitch.tan()).abs() < 1e-9 && l.abs() < 1e-12);
        let z = m.floor_depth(&k, k.cx, k.cy).unwrap();
        assert!((z - 0.1 / pitch.sin()).abs() < 1e-9);
    }

    #[test]
    fn pixels_left_of_centre_see_floor_to_the_left() {
        let k = Intrinsics::raspberry_pi_640x480();
        let m = CameraMount {
            height_m: 0.1,
            pitch_rad: 0.1,
        };
        let [_, left] = m.pixel_to_floor(&k, 100.0, 400.0).unwrap();
        assert!(left > 0.0);
    }

    #[test]
    fn pose_transforms_are_inverse() {
        let p = Pose2::new(1.5, -2.0, 0.7);
        let [x, y] = p.to_world(0.3, -0.4);
        let [f, l] = p.to_local(x, y);
        assert!((f - 0.3).abs() < EPS && (l + 0.4).abs() < EPS);
        // Facing +y, forward is +y and left is -x.
        let q = Pose2::new(0.0, 0.0, std::f64::consts::FRAC_PI_2);
        let [x, y] = q.to_world(1.0, 1.0);
        assert!((x + 1.0).abs() < EPS && (y - 1.0).abs() < EPS);
    }

    #[test]
    fn moving_right_moves_along_the_cameras_x_axis() {
        let cam = CameraPose {
            pose: Pose2::new(1.0, 1.0, 0.0),
            mount: CameraMount {
                height_m: 0.1,
                pitch_rad: 0.2,
            },
        };
        let moved = cam.translated(0.1, 0.0, 0.0);
        // Facing +x, the camera's right is -y; a pitch does not tilt the right axis.
        assert!((moved.pose.x - 1.0).abs() < EPS);
        assert!((moved.pose.y - 0.9).abs() < EPS);
        assert!((moved.mount.height_m - 0.1).abs() < EPS);
    }

    #[test]
    fn scaled_intrinsics_keep_the_field_of_view() {
        let k = Intrinsics::raspberry_pi_640x480();
        let h = k.scaled_to(320, 240);
        assert!((h.fx - k.fx / 2.0).abs() < EPS);
        assert!((h.cx - 159.5).abs() < EPS && (h.cy - 119.5).abs() < EPS);
    }

    #[test]
    fn distorted_pixels_back_project_to_their_true_floor_points() {
        let pinhole = Intrinsics::from_hfov(224, 224, 90f64.to_radians());
        let fisheye = pinhole.with_distortion(
            Distortion::from_model("fisheye", &[-0.02, 0.004, -0.001, 0.0002]).unwrap(),
        );
        fisheye.validate().unwrap();
        let mount = CameraMount {
            height_m: 0.1,
            pitch_rad: 0.3,
        };
        // A floor point 0.2 m ahead, 0.15 m to the left: where the fisheye sees it, it
        // back-projects to exactly that point again; the pinhole reading of the same pixel
        // puts it elsewhere.
        let (u, v) = mount.floor_to_pixel(&fisheye, 0.2, 0.15).unwrap();
        let (pu, pv) = mount.floor_to_pixel(&pinhole, 0.2, 0.15).unwrap();
        assert!((u - pu).hypot(v - pv) > 1.0, "the lens moves the point");
        let [f, l] = mount.pixel_to_floor(&fisheye, u, v).unwrap();
        assert!((f - 0.2).abs() < 1e-9 && (l - 0.15).abs() < 1e-9, "{f} {l}");
        let [f0, l0] = mount.pixel_to_floor(&pinhole, u, v).unwrap();
        assert!((f0 - 0.2).hypot(l0 - 0.15) > 0.01, "{f0} {l0}");
        // Depth along the axis is that of the undistorted ray.
        let d = mount.floor_depth(&fisheye, u, v).unwrap();
        let p = mount.camera_to_ground().transpose() * Vector3::new(0.2, 0.15, -0.1);
        assert!((d - p.z).abs() < 1e-9);
        // On the principal vertical the horizon row is where the lens puts the horizon.
        let hv = mount.horizon_v(&fisheye);
        let ray = fisheye.ray(fisheye.cx, hv);
        assert!((ray.y + mount.pitch_rad.tan()).abs() < 1e-9);
        // Scaling keeps the distortion.
        assert_eq!(fisheye.scaled_to(448, 448).distortion, fisheye.distortion);
    }

    #[test]
    fn a_fisheye_whose_circle_leaves_black_corners_is_valid() {
        // 224x224, an equidistant lens of 80 degrees at 0.55 widths: the corners lie at 103
        // degrees, beyond what a ray can describe, and are not checked; the rest inverts.
        let f = 0.55 * 224.0 / 80f64.to_radians();
        let k = Intrinsics {
            width: 224,
            height: 224,
            fx: f,
            fy: f,
            cx: 111.5,
            cy: 111.5,
            distortion: Distortion::from_model("fisheye", &[0.0; 4]).unwrap(),
        };
        k.validate().unwrap();
        assert!(!k.distortion.sees(-111.5 / f, -111.5 / f));
        assert!(k.distortion.sees(0.0, -111.5 / f));
    }

    #[test]
    fn a_distortion_that_folds_over_inside_the_image_is_refused() {
        // k1 = -1 folds the radial map back at r = 1/sqrt(3), well inside a 120-degree image.
        let k = Intrinsics::from_hfov(64, 48, 120f64.to_radians())
            .with_distortion(Distortion::from_model("radtan", &[-1.0, 0.0, 0.0, 0.0]).unwrap());
        assert!(k.validate().unwrap_err().contains("does not invert"));
        // Old JSON without a distortion still parses, and pinhole JSON has no such field.
        let json = r#"{"width":64,"height":48,"fx":50,"fy":50,"cx":31.5,"cy":23.5}"#;
        let old: Intrinsics = serde_json::from_str(json).unwrap();
        assert!(old.distortion.is_none());
        assert!(!serde_json::to_string(&old).unwrap().contains("distortion"));
    }

    #[test]
    fn the_guides_equidistant_example() {
        // docs/guide.md, "Lens distortion": 224x224, fx = fy = 112, an equidistant lens, 0.10 m
        // high, pitched 0.2 rad; floor points against a pinhole reading of the same pixels.
        let pinhole = Intrinsics {
            width: 224,
            height: 224,
            fx: 112.0,
            fy: 112.0,
            cx: 111.5,
            cy: 111.5,
            distortion: Distortion::None,
        };
        let lens =
            pinhole.with_distortion(Distortion::from_model("equidistant", &[0.0; 4]).unwrap());
        let mount = CameraMount {
            height_m: 0.1,
            pitch_rad: 0.2,
        };
        let at = |k: &Intrinsics, u: f64, v: f64| mount.pixel_to_floor(k, u, v).unwrap();
        let near =
            |a: [f64; 2], b: [f64; 2]| (a[0] - b[0]).abs() < 1e-3 && (a[1] - b[1]).abs() < 1e-3;
        assert!(near(at(&lens, 111.5, 150.0), [0.165, 0.0]));
        assert!(near(at(&pinhole, 111.5, 150.0), [0.170, 0.0]));
        assert!(near(at(&lens, 111.5, 200.0), [0.066, 0.0]));
        assert!(near(at(&pinhole, 111.5, 200.0), [0.085, 0.0]));
        assert!(near(at(&lens, 20.0, 200.0), [0.041, 0.093]));
        assert!(near(at(&pinhole, 20.0, 200.0), [0.085, 0.084]));
    }
}
