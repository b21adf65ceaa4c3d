//! The plane cue of a frame from the frame before it, as every caller uses it (the CLI's
//! `segment --previous`, `/v1/segment` with a previous frame, stream sessions): the car's
//! motion between the frames (given, or estimated from the near floor when nothing measured
//! it), the floor's homography, the ZNCC residual, and the floor evidence the segmentation
//! fuses ([`groundnav_segment::evidence`]).
//!
//! The motion is the car's, in the previous frame's car frame: `forward_m` ahead, `left_m`
//! to the left (metres), `yaw_rad` turned left (radians). The camera is taken to sit over the
//! car's reference point, looking ahead ([`PlanarMotion::camera_motion`]); a camera mounted
//! off the axle sees a turn as a small extra sideways move, which the cue's ZNCC window
//! absorbs at a car's speeds.

use groundnav_core::Plane;
use groundnav_core::camera::{CameraMount, Intrinsics};
use groundnav_depth::floor_geometry::FloorMask;
use groundnav_depth::plane_cue::{
    PlaneCue, PlaneCueError, PlaneCueParams, estimate_floor_motion, plane_cue,
};
use groundnav_depth::visual_odometry::{PlanarMotion, VoEstimate, VoParams};
use groundnav_segment::FloorEvidence;
use std::time::Instant;

/// What the plane cue of one frame needs.
#[derive(Debug, Clone, Copy)]
pub struct PlaneInput<'a> {
    /// The previous frame, grey levels.
    pub previous: &'a Plane,
    /// The current frame, grey levels, the same size.
    pub current: &'a Plane,
    /// The camera (scaled to the frames' size here when it differs).
    pub camera: &'a Intrinsics,
    /// How the camera sits on the car.
    pub mount: &'a CameraMount,
    /// The car's motion from the previous frame to this one; `None`: estimate it.
    pub motion: Option<PlanarMotion>,
    /// The previous frame's floor, for the estimate (else the near floor below the horizon).
    pub previous_floor: Option<&'a FloorMask>,
}

/// The plane cue of a frame and how it was made.
#[derive(Debug, Clone)]
pub struct PlaneOutcome {
    /// The evidence the segmentation fuses.
    pub evidence: FloorEvidence,
    /// The cue itself (floor probability, weight, ZNCC at the cue's working size).
    pub cue: PlaneCue,
    /// The motion used.
    pub motion: PlanarMotion,
    /// The estimate, when the motion was estimated.
    pub estimate: Option<VoEstimate>,
    /// Time taken (estimate included), milliseconds.
    pub ms: f64,
}

/// Why a frame has no plane cue.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlaneError {
    /// The camera does not describe the frames.
    #[error("camera: {0}")]
    Camera(String),
    /// The motion has a non-finite number.
    #[error("the motion must be finite numbers (metres, metres, radians), got {0:?}")]
    Motion([f64; 3]),
    /// The cue could not be computed.
    #[error("plane cue: {0}")]
    Cue(#[from] PlaneCueError),
    /// No motion was given and the floor did not give one.
    #[error("no motion given, and none estimated from the floor: {0}")]
    Estimate(String),
    /// The evidence was refused by the segmentation.
    #[error("evidence: {0}")]
    Evidence(String),
}

/// The plane cue of `input.current` against `input.previous`.
pub fn plane_evidence(input: &PlaneInput<'_>) -> Result<PlaneOutcome, PlaneError> {
    let t = Instant::now();
    let (w, h) = (input.current.width() as u32, input.current.height() as u32);
    let k = if (input.camera.width, input.camera.height) == (w, h) {
        *input.camera
    } else {
        input.camera.scaled_to(w, h)
    };
    k.validate().map_err(PlaneError::Camera)?;
    let (motion, estimate) = match input.motion {
        Some(m) => {
            if !(m.forward_m.is_finite() && m.left_m.is_finite() && m.yaw_rad.is_finite()) {
                return Err(PlaneError::Motion([m.forward_m, m.left_m, m.yaw_rad]));
            }
            (m, None)
        }
        None => {
            let e = estimate_floor_motion(
                input.previous,
                input.current,
                &k,
                input.mount,
                input.previous_floor,
                None,
                &VoParams::default(),
            )
            .map_err(|e| PlaneError::Estimate(e.to_string()))?;
            (e.motion, Some(e))
        }
    };
    let cue = plane_cue(
        input.previous,
        input.current,
        &k,
        input.mount,
        &motion.camera_motion(input.mount),
        &PlaneCueParams::default(),
    )?;
    let evidence = FloorEvidence::new(cue.floor.clone(), cue.weight.clone())
        .map_err(|e| PlaneError::Evidence(e.to_string()))?;
    Ok(PlaneOutcome {
        evidence,
        cue,
        motion,
        estimate,
        ms: t.elapsed().as_secs_f64() * 1e3,
    })
}
