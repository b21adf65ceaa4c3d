//! `POST /v1/segment` with the frame before it: the plane cue (`groundnav_pipeline::plane`)
//! fused into the segmentation.
//!
//! The body is `multipart/form-data` with the parts
//! - `frame`: the frame to segment (JPEG or PNG);
//! - `previous`: the frame before it (JPEG or PNG, the same size);
//! - optionally `motion`: the car's motion from `previous` to `frame`, `{"forward_m",
//!   "left_m", "yaw_rad"}` (metres ahead, metres to the left, radians turned left, in the car's
//!   frame at `previous`; at most [`MAX_STEP_M`] and [`MAX_TURN_RAD`]). Absent, the motion is
//!   estimated from the near floor (the floor visual odometry's robust fit), as
//!   `groundnav segment --previous` does without `--motion`;
//! - optionally `camera`: `{"intrinsics": {"width", "height", "fx", "fy", "cx", "cy",
//!   "distortion"}, "mount": {"height_m", "pitch_rad"}}`, both optional: without intrinsics a
//!   62° pinhole (the Raspberry Pi camera) at the frame's size, without a mount 0.10 m high
//!   pitched 10° down (the defaults of `groundnav segment --previous`).
//!
//! The answer is `/v1/segment`'s, with `plane_cue` in the JSON: the motion used, whether it
//! was estimated, the cue's coverage and its time.

use crate::error::ApiError;
use crate::routes::body::multipart_parts;
use crate::routes::depth::check_mount;
use axum::extract::Multipart;
use groundnav_core::Plane;
use groundnav_core::camera::{CameraMount, Intrinsics};
use groundnav_depth::visual_odometry::PlanarMotion;
use groundnav_pipeline::plane::{PlaneError, PlaneInput, PlaneOutcome, plane_evidence};
use image::RgbImage;
use serde::Deserialize;
use serde_json::{Value, json};

/// The longest step between the two frames accepted, metres (1: beyond, the views share
/// little floor).
pub const MAX_STEP_M: f64 = 1.0;

/// The largest turn between the two frames accepted, radians (1).
pub const MAX_TURN_RAD: f64 = 1.0;

/// The `motion` part.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct MotionPart {
    forward_m: f64,
    left_m: f64,
    yaw_rad: f64,
}

/// The `camera` part.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct CameraPart {
    #[serde(default)]
    intrinsics: Option<Intrinsics>,
    #[serde(default)]
    mount: Option<CameraMount>,
}

/// A request's two frames (undecoded), motion and camera.
pub struct PairRequest {
    /// The frame to segment.
    pub frame: Vec<u8>,
    /// The frame before it.
    pub previous: Vec<u8>,
    motion: Option<PlanarMotion>,
    camera: CameraPart,
}

/// Reads and checks the parts (the images are decoded later, in the pool).
pub async fn read_pair(multipart: Multipart) -> Result<PairRequest, ApiError> {
    let mut parts = multipart_parts(
        multipart,
        &["frame", "previous", "motion", "camera"],
        "frame, previous, and optionally motion and camera",
    )
    .await?;
    let (Some(frame), Some(previous)) = (parts.remove("frame"), parts.remove("previous")) else {
        return Err(ApiError::bad_request(
            "invalid_multipart",
            "parts \"frame\" and \"previous\" are required",
        ));
    };
    let motion = parts
        .remove("motion")
        .map(|m| motion_from(&m))
        .transpose()?;
    let camera = match parts.remove("camera") {
        Some(c) => camera_from(&c)?,
        None => CameraPart::default(),
    };
    Ok(PairRequest {
        frame,
        previous,
        motion,
        camera,
    })
}

fn motion_from(bytes: &[u8]) -> Result<PlanarMotion, ApiError> {
    let m: MotionPart = serde_json::from_slice(bytes)
        .map_err(|e| ApiError::unprocessable("invalid_motion", format!("motion: {e}")))?;
    let finite = m.forward_m.is_finite() && m.left_m.is_finite() && m.yaw_rad.is_finite();
    if !(finite && m.forward_m.hypot(m.left_m) <= MAX_STEP_M && m.yaw_rad.abs() <= MAX_TURN_RAD) {
        return Err(ApiError::unprocessable(
            "invalid_motion",
            format!(
                "motion: forward_m and left_m must be finite metres with a step of at most {MAX_STEP_M} m, yaw_rad finite radians of at most {MAX_TURN_RAD}"
            ),
        ));
    }
    Ok(PlanarMotion {
        forward_m: m.forward_m,
        left_m: m.left_m,
        yaw_rad: m.yaw_rad,
    })
}

fn camera_from(bytes: &[u8]) -> Result<CameraPart, ApiError> {
    let c: CameraPart = serde_json::from_slice(bytes)
        .map_err(|e| ApiError::unprocessable("invalid_camera", format!("camera: {e}")))?;
    if let Some(m) = &c.mount {
        check_mount(m)?;
    }
    Ok(c)
}

impl PairRequest {
    /// The plane cue of the decoded `frame` against the decoded `previous` (run it in the
    /// pool): 422 `size_mismatch` when their sizes differ, `invalid_camera`,
    /// `invalid_motion`, or `plane_cue_failed` when no motion was given and the floor gave
    /// none.
    pub fn plane_cue(
        &self,
        frame: &RgbImage,
        previous: &RgbImage,
    ) -> Result<PlaneOutcome, ApiError> {
        if frame.dimensions() != previous.dimensions() {
            return Err(ApiError::unprocessable(
                "size_mismatch",
                format!(
                    "frame is {}x{} pixels, previous {}x{}: the plane cue needs frames of one size",
                    frame.width(),
                    frame.height(),
                    previous.width(),
                    previous.height()
                ),
            ));
        }
        let (w, h) = frame.dimensions();
        let camera = self
            .camera
            .intrinsics
            .unwrap_or_else(|| Intrinsics::from_hfov(w, h, 62f64.to_radians()));
        let mount = self.camera.mount.unwrap_or(CameraMount::SIMULATED_CAR);
        let (previous, current) = (Plane::from_rgb(previous), Plane::from_rgb(frame));
        plane_evidence(&PlaneInput {
            previous: &previous,
            current: &current,
            camera: &camera,
            mount: &mount,
            motion: self.motion,
            previous_floor: None,
        })
        .map_err(|e| match e {
            PlaneError::Camera(m) => ApiError::unprocessable("invalid_camera", m),
            e @ PlaneError::Motion(_) => ApiError::unprocessable("invalid_motion", e.to_string()),
            e @ (PlaneError::Cue(_) | PlaneError::Estimate(_) | PlaneError::Evidence(_)) => {
                ApiError::unprocessable("plane_cue_failed", e.to_string())
            }
        })
    }
}

/// The answer's `plane_cue` object.
pub fn plane_json(outcome: &PlaneOutcome) -> Value {
    let m = outcome.motion;
    json!({
        "motion": {"forward_m": m.forward_m, "left_m": m.left_m, "yaw_rad": m.yaw_rad},
        "estimated": outcome.estimate.is_some(),
        "coverage": outcome.cue.coverage(),
        "ms": outcome.ms,
    })
}
