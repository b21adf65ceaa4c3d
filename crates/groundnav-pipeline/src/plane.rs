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
use groundnav_segment::room_colours::SureLabel;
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

/// When the plane cue is sure enough to teach the room learner
/// ([`crate::room::RoomLearner::after_frame`]'s `sure`): a pixel whose evidence has at least
/// [`SureCue::min_weight`] is sure floor at a floor probability of at least
/// [`SureCue::floor_at_least`], sure not floor at most [`SureCue::not_floor_at_most`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SureCue {
    /// Smallest weight (texture times sensitivity, `[0, 1]`) that counts (default 0.8).
    pub min_weight: f32,
    /// Floor probability from which a pixel is sure floor (default 0.9).
    pub floor_at_least: f32,
    /// Floor probability up to which a pixel is sure not floor (default 0.1).
    pub not_floor_at_most: f32,
}

impl Default for SureCue {
    fn default() -> Self {
        Self {
            min_weight: 0.8,
            floor_at_least: 0.9,
            not_floor_at_most: 0.1,
        }
    }
}

/// The sure labels of `cue` at each pixel of a `width` x `height` frame, row-major (the
/// cue's working pixel under it, nearest neighbour): floor, not floor, or unsure by `rule`.
pub fn sure_labels(cue: &PlaneCue, width: usize, height: usize, rule: &SureCue) -> Vec<SureLabel> {
    let (cw, ch) = (cue.floor.width(), cue.floor.height());
    if cw == 0 || ch == 0 {
        return vec![SureLabel::Unsure; width * height];
    }
    let column: Vec<usize> = (0..width)
        .map(|x| ((2 * x + 1) * cw / (2 * width)).min(cw - 1))
        .collect();
    (0..height)
        .flat_map(|y| {
            let cy = ((2 * y + 1) * ch / (2 * height)).min(ch - 1);
            column.iter().map(move |&cx| {
                let (f, w) = (cue.floor.at(cx, cy), cue.weight.at(cx, cy));
                if w < rule.min_weight {
                    SureLabel::Unsure
                } else if f >= rule.floor_at_least {
                    SureLabel::Floor
                } else if f <= rule.not_floor_at_most {
                    SureLabel::NotFloor
                } else {
                    SureLabel::Unsure
                }
            })
        })
        .collect()
}

/// The longest step between two frames of a stream that the plane cue compares, metres
/// (0.3: beyond, the views share too little floor, or a reconnection jumped the pose).
pub const MAX_STREAM_STEP_M: f64 = 0.3;

/// What a stream session keeps for the plane cue: the previous frame's grey levels and
/// floor mask, and the pose it came with.
#[derive(Debug, Clone, Default)]
pub struct PlaneMemory {
    last: Option<Remembered>,
}

#[derive(Debug, Clone)]
struct Remembered {
    grey: Plane,
    floor: FloorMask,
    pose: groundnav_protocol::Pose,
}

impl PlaneMemory {
    /// The car's motion from the remembered frame to one with `header`: the pose difference
    /// when the session takes the pose as measured (`truth`, `encoders`, `encoders_gyro`, or
    /// no `pose_source`), `None` (estimate it from the floor) when the session fuses it
    /// ([`groundnav_nav::pose_estimate::fuses`]: dead-reckoned or absent).
    fn motion(last: &Remembered, header: &groundnav_protocol::FrameHeader) -> Option<PlanarMotion> {
        if groundnav_nav::pose_estimate::fuses(header.pose_source) {
            return None;
        }
        let d = last.pose.relative(&header.pose);
        Some(PlanarMotion {
            forward_m: d.x_m,
            left_m: d.y_m,
            yaw_rad: d.yaw_rad,
        })
    }

    /// The plane cue of `grey` (the frame of `header`) against the remembered frame, for a
    /// camera `camera` mounted as `mount`; `None` without a remembered frame of the same size,
    /// after a measured step longer than [`MAX_STREAM_STEP_M`], or when the cue fails (the
    /// frame is then segmented as one frame alone).
    pub fn evidence(
        &self,
        grey: &Plane,
        header: &groundnav_protocol::FrameHeader,
        camera: &Intrinsics,
        mount: &CameraMount,
    ) -> Option<PlaneOutcome> {
        let last = self.last.as_ref()?;
        if (last.grey.width(), last.grey.height()) != (grey.width(), grey.height()) {
            return None;
        }
        let motion = Self::motion(last, header);
        if motion.is_some_and(|m| m.forward_m.hypot(m.left_m) > MAX_STREAM_STEP_M) {
            return None;
        }
        plane_evidence(&PlaneInput {
            previous: &last.grey,
            current: grey,
            camera,
            mount,
            motion,
            previous_floor: Some(&last.floor),
        })
        .ok()
    }

    /// Remembers a frame: its grey levels, its floor mask and its header's pose.
    pub fn remember(
        &mut self,
        grey: Plane,
        floor: FloorMask,
        header: &groundnav_protocol::FrameHeader,
    ) {
        self.last = Some(Remembered {
            grey,
            floor,
            pose: header.pose,
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use groundnav_core::camera::{CameraPose, Pose2};
    use groundnav_protocol::{FrameHeader, Pose, PoseSource};
    use groundnav_sim::{RenderParams, Simulator};

    const MOUNT: CameraMount = CameraMount::SIMULATED_CAR;

    fn header(seq: u64, pose: Pose, source: Option<PoseSource>) -> FrameHeader {
        FrameHeader {
            seq,
            pose,
            captured_ms: None,
            camera_pan_rad: None,
            pose_source: source,
        }
    }

    /// Two frames of simulator room 1 from the room poses `a` and `b`.
    fn frames(a: Pose, b: Pose) -> (Plane, Plane) {
        let sim = Simulator::new(1);
        let k = Intrinsics::raspberry_pi_640x480();
        let e = sim.room.extent;
        let (x0, y0) = (e[0] as f64 * 0.3, e[1] as f64 * 0.5);
        let render = |p: Pose, seed| {
            let pose = Pose2::new(x0 + p.x_m, y0 + p.y_m, p.yaw_rad);
            let f = sim.render(
                &CameraPose { pose, mount: MOUNT },
                &k,
                &RenderParams {
                    noise_seed: seed,
                    exposure: Some(1.0),
                    ..RenderParams::default()
                },
            );
            Plane::from_rgb(&f.rgb)
        };
        (render(a, 0), render(b, 1))
    }

    /// A cue of 4x2 working pixels (left column pairs sure floor, then sure not floor, an
    /// undecided one and a weak one) labels an 8x4 frame block by block.
    #[test]
    fn the_cue_is_sure_where_its_weight_and_probability_are_high_or_low() {
        let floor = Plane::from_vec(4, 2, vec![1.0, 0.0, 0.5, 1.0, 0.95, 0.05, 0.5, 1.0]).unwrap();
        let weight = Plane::from_vec(4, 2, vec![1.0, 1.0, 1.0, 0.5, 0.8, 0.9, 1.0, 0.79]).unwrap();
        let cue = PlaneCue {
            floor,
            weight,
            ncc: Plane::zeros(4, 2),
        };
        let labels = sure_labels(&cue, 8, 4, &SureCue::default());
        use SureLabel::{Floor, NotFloor, Unsure};
        let row = [
            Floor, Floor, NotFloor, NotFloor, Unsure, Unsure, Unsure, Unsure,
        ];
        for y in 0..4 {
            assert_eq!(labels[y * 8..(y + 1) * 8], row, "row {y}");
        }
    }

    /// A stream frame perceived with the plane cue carries it, and its sure pixels (what the
    /// room learner is taught) are thousands, every one below the horizon, where rays meet
    /// the floor; the first frame, with nothing before it, has none.
    #[test]
    fn a_perceived_stream_frame_carries_the_cues_sure_pixels() {
        use crate::frame::{PlaneContext, perceive_with};
        use crate::models::{LoadedModels, ModelSource};
        use groundnav_core::image_io::DecodeLimits;
        use std::sync::Mutex;
        let text = groundnav_segment::DEFAULT_MODELS_JSON;
        let models = LoadedModels::parse(text, &ModelSource::Embedded(text)).unwrap();
        let k = Intrinsics::raspberry_pi_640x480();
        let start = Pose {
            x_m: 0.0,
            y_m: 0.0,
            yaw_rad: 0.0,
        };
        let next = Pose { x_m: 0.05, ..start };
        let (a, b) = frames(start, next);
        let memory = Mutex::new(PlaneMemory::default());
        let mut sure = None;
        for (seq, (grey, pose)) in [(a, start), (b, next)].into_iter().enumerate() {
            let img = grey.to_gray();
            let mut png = Vec::new();
            img.write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
                .unwrap();
            let header = header(seq as u64, pose, Some(PoseSource::Truth));
            let plane = PlaneContext {
                memory: &memory,
                header: &header,
                camera: k,
                mount: MOUNT,
            };
            let seen =
                perceive_with(&models, &DecodeLimits::default(), &png, Some(plane), None).unwrap();
            assert_eq!(seen.plane.is_some(), seq == 1, "frame {seq}");
            sure = seen.plane_sure();
        }
        let sure = sure.expect("the second frame's sure pixels");
        assert_eq!(sure.len(), 640 * 480);
        let horizon = MOUNT.horizon_v(&k);
        let labelled: Vec<usize> = (0..sure.len())
            .filter(|&i| sure[i] != SureLabel::Unsure)
            .collect();
        assert!(labelled.len() > 2_000, "{} sure pixels", labelled.len());
        assert!(labelled.iter().all(|&i| (i / 640) as f64 > horizon));
    }

    /// A stream's memory: no cue for the first frame; for the next, the pose difference in
    /// the previous car frame when the pose is measured, the floor's estimate of it when the
    /// pose is not (`none`), and nothing after a jump longer than the longest step.
    #[test]
    fn the_memory_gives_the_next_frame_its_cue() {
        let k = Intrinsics::raspberry_pi_640x480();
        let start = Pose {
            x_m: 0.0,
            y_m: 0.0,
            yaw_rad: 0.0,
        };
        let next = Pose {
            x_m: 0.05,
            y_m: 0.002,
            yaw_rad: 0.03,
        };
        let (a, b) = frames(start, next);
        let mut memory = PlaneMemory::default();
        let first = header(1, start, Some(PoseSource::Truth));
        assert!(memory.evidence(&a, &first, &k, &MOUNT).is_none());
        let floor = groundnav_depth::plane_cue::near_floor_mask(&k, &MOUNT);
        memory.remember(a, floor, &first);
        let measured = memory
            .evidence(&b, &header(2, next, Some(PoseSource::Truth)), &k, &MOUNT)
            .expect("a cue");
        let m = measured.motion;
        assert!((m.forward_m - 0.05).abs() < 1e-9 && (m.left_m - 0.002).abs() < 1e-9);
        assert!((m.yaw_rad - 0.03).abs() < 1e-9 && measured.estimate.is_none());
        assert!(
            measured.cue.coverage() > 0.05,
            "{}",
            measured.cue.coverage()
        );
        // Encoders with a gyro are measured too, as the session's pose estimate takes them.
        let gyro = memory
            .evidence(
                &b,
                &header(2, next, Some(PoseSource::EncodersGyro)),
                &k,
                &MOUNT,
            )
            .expect("a cue");
        assert!(gyro.estimate.is_none() && (gyro.motion.forward_m - 0.05).abs() < 1e-9);
        let estimated = memory
            .evidence(&b, &header(2, start, Some(PoseSource::None)), &k, &MOUNT)
            .expect("a cue from the estimate");
        let m = estimated.motion;
        assert!(estimated.estimate.is_some());
        assert!(
            (m.forward_m - 0.05).abs() < 0.005 && (m.yaw_rad - 0.03).abs() < 0.01,
            "{m:?}"
        );
        let far = Pose { x_m: 0.5, ..next };
        assert!(
            memory
                .evidence(&b, &header(2, far, None), &k, &MOUNT)
                .is_none()
        );
    }
}
