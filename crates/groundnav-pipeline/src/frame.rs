//! One frame of a stream session: [`perceive`] (decode within the server's limits, segment
//! with the models in service) then [`Perceived::step`] (the navigation session's step with
//! the frame's pose and camera pan, the camera scaled to the mask's size); [`hello_limits`]
//! says what hello a session opens with. The two halves are
//! apart so that a caller holding the session behind a lock takes it only for the step.

use crate::models::LoadedModels;
use crate::plane::{PlaneMemory, PlaneOutcome, SureCue, sure_labels};
use crate::room::{FrameLearning, FramePlace, RoomLearner};
use groundnav_core::camera::Pose2;
use groundnav_core::camera::{CameraMount, Intrinsics};
use groundnav_core::image_io::{DecodeLimits, decode};
use groundnav_core::{Deadline, Plane};
use groundnav_depth::floor_geometry::FloorMask;
use groundnav_nav::pose_estimate::PoseFix;
use groundnav_nav::{Answer, HelloLimits, Session};
use groundnav_protocol::FrameHeader;
use groundnav_segment::room_colours::SureLabel;
use groundnav_segment::{ColourPrior, Segmentation};
use image::RgbImage;
use std::sync::Mutex;
use std::time::Instant;

/// Why a frame could not be perceived; [`code`](Self::code) is the stream's error code.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FrameError {
    /// The image does not decode within the limits (`bad_frame`).
    #[error("image: {0}")]
    Image(String),
    /// No segmenter could be made from the models (`internal`).
    #[error("{0}")]
    Segmenter(String),
    /// Segmentation failed on the image (`segment_failed`).
    #[error("{0}")]
    Segment(String),
}

impl FrameError {
    /// The stream's error code for it: `bad_frame`, `internal` or `segment_failed`.
    pub fn code(&self) -> &'static str {
        match self {
            FrameError::Image(_) => "bad_frame",
            FrameError::Segmenter(_) => "internal",
            FrameError::Segment(_) => "segment_failed",
        }
    }
}

/// A frame's image, decoded and segmented.
#[derive(Debug, Clone)]
pub struct Perceived {
    /// The decoded image (the visual odometry reads its grey levels).
    pub rgb: RgbImage,
    /// The segmentation (mask, free-space boundary, size).
    pub seg: Segmentation,
    /// Decoding time, milliseconds.
    pub decode_ms: f64,
    /// Segmentation time, milliseconds (the plane cue's included).
    pub segment_ms: f64,
    /// The plane cue's share of it, milliseconds, when the frame had one.
    pub plane_ms: Option<f64>,
    /// The frame's plane cue, when it had one (the room learner's sure pixels come from it:
    /// [`Perceived::plane_sure`]).
    pub plane: Option<PlaneOutcome>,
}

/// Decodes `image` (JPEG or PNG) within `limits` and segments it with `models`. CPU work:
/// call it on a worker, not on an async runtime.
pub fn perceive(
    models: &LoadedModels,
    limits: &DecodeLimits,
    image: &[u8],
) -> Result<Perceived, FrameError> {
    perceive_with(models, limits, image, None, None)
}

/// What a stream frame's plane cue needs besides the image: the session's memory of the
/// frame before, this frame's header (its pose), the camera and its mount.
#[derive(Debug, Clone, Copy)]
pub struct PlaneContext<'a> {
    /// The session's memory (the previous frame; this frame is remembered in it).
    pub memory: &'a Mutex<PlaneMemory>,
    /// This frame's header.
    pub header: &'a FrameHeader,
    /// The hello's camera.
    pub camera: Intrinsics,
    /// How the camera sits on the car.
    pub mount: CameraMount,
}

/// [`perceive`], with the plane cue against the frame before when `plane` is given
/// ([`PlaneMemory::evidence`]; a frame without one is segmented as by [`perceive`]), and
/// this frame remembered for the next; and with the room's learnt colours blended into the
/// cut when `room` is given ([`groundnav_segment::Segmenter::segment_in_room`]). Both `None`:
/// exactly [`perceive`].
pub fn perceive_with(
    models: &LoadedModels,
    limits: &DecodeLimits,
    image: &[u8],
    plane: Option<PlaneContext<'_>>,
    room: Option<&ColourPrior>,
) -> Result<Perceived, FrameError> {
    let t = Instant::now();
    let rgb = decode(image, limits)
        .map_err(|e| FrameError::Image(e.to_string()))?
        .to_rgb8();
    let decode_ms = ms(t);
    let t = Instant::now();
    let grey = plane.map(|_| Plane::from_rgb(&rgb));
    let mut memory = plane.map(|p| lock(p.memory));
    let outcome = match (&memory, &grey, plane) {
        (Some(m), Some(g), Some(p)) => m.evidence(g, p.header, &p.camera, &p.mount),
        _ => None,
    };
    let seg = models
        .with_segmenter(|s| {
            let evidence = outcome.as_ref().map(|o| &o.evidence);
            s.segment_with(&rgb, Deadline::NEVER, evidence, room)
        })
        .map_err(FrameError::Segmenter)?
        .map_err(|e| FrameError::Segment(e.to_string()))?;
    if let (Some(m), Some(g), Some(p)) = (memory.as_mut(), grey, plane) {
        let (w, h) = (seg.width as usize, seg.height as usize);
        m.remember(
            g,
            FloorMask::from_fn(w, h, |x, y| seg.mask[y * w + x]),
            p.header,
        );
    }
    Ok(Perceived {
        rgb,
        seg,
        decode_ms,
        segment_ms: ms(t),
        plane_ms: outcome.as_ref().map(|o| o.ms),
        plane: outcome,
    })
}

/// The value behind a mutex, also when a job panicked while holding it.
fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    match m.lock() {
        Ok(g) => g,
        Err(poisoned) => poisoned.into_inner(),
    }
}

/// What a session's step answered.
#[derive(Debug, Clone)]
pub struct Stepped {
    /// The session's answer.
    pub answer: Answer,
    /// The session's own estimate of the pose it stepped at, when it made one (frames whose
    /// pose came from `commands` or `none`, see [`Session::estimate_pose`]); the command
    /// carries it.
    pub fix: Option<PoseFix>,
}

impl Perceived {
    /// Steps `session` with this frame's floor mask at its pose and camera pan (0 when
    /// absent), the hello's camera scaled to the mask's size when they differ. The pose is the
    /// session's fused estimate where it makes one ([`Session::estimate_pose`]), else
    /// `header`'s.
    pub fn step(&self, session: &mut Session, header: &FrameHeader) -> Stepped {
        let seg = &self.seg;
        let (w, h) = (seg.width as usize, seg.height as usize);
        let mask = FloorMask::from_fn(w, h, |x, y| seg.mask[y * w + x]);
        let declared = *session.camera();
        let camera = if (declared.width, declared.height) == (seg.width, seg.height) {
            declared
        } else {
            declared.scaled_to(seg.width, seg.height)
        };
        let pan_rad = header.camera_pan_rad.unwrap_or(0.0);
        let fix = session.estimate_pose(
            &header.pose,
            header.pose_source,
            pan_rad,
            || Plane::from_rgb(&self.rgb),
            &mask,
        );
        let pose = fix.map_or(header.pose, |f| f.pose);
        let answer = session.step_looking(&pose, pan_rad, &mask, &camera);
        Stepped { answer, fix }
    }
}

impl Perceived {
    /// Where this frame was taken, for the room learner: the pose the session `stepped` at
    /// (its estimate, else `header`'s), the camera panned by `header`'s pan, the hello's
    /// camera at the frame's size, the mount and the car's radius.
    pub fn place(&self, session: &Session, header: &FrameHeader, stepped: &Stepped) -> FramePlace {
        let pose = stepped.fix.map_or(header.pose, |f| f.pose);
        let pan = header.camera_pan_rad.unwrap_or(0.0);
        let declared = *session.camera();
        let camera = if (declared.width, declared.height) == (self.seg.width, self.seg.height) {
            declared
        } else {
            declared.scaled_to(self.seg.width, self.seg.height)
        };
        FramePlace {
            camera_pose: Pose2::new(pose.x_m, pose.y_m, pose.yaw_rad + pan),
            car_pose: Pose2::new(pose.x_m, pose.y_m, pose.yaw_rad),
            camera,
            mount: *session.mount(),
            car_radius_m: session.car_radius_m(),
        }
    }

    /// Where this frame's plane cue is sure ([`sure_labels`] with [`SureCue::default`]),
    /// per pixel of the frame, row-major: `None` when the frame had no plane cue.
    pub fn plane_sure(&self) -> Option<Vec<SureLabel>> {
        let (w, h) = (self.seg.width as usize, self.seg.height as usize);
        self.plane
            .as_ref()
            .map(|p| sure_labels(&p.cue, w, h, &SureCue::default()))
    }

    /// [`Perceived::teach`] with this frame's plane cue's sure pixels
    /// ([`Perceived::plane_sure`]) as the sure labels: what a stream session (and its replay)
    /// does after each frame. Nothing when learning is off.
    pub fn teach_room(
        &self,
        learner: &mut RoomLearner,
        session: &Session,
        header: &FrameHeader,
        stepped: &Stepped,
    ) -> FrameLearning {
        let sure = learner.enabled().then(|| self.plane_sure()).flatten();
        self.teach(learner, session, header, stepped, sure.as_deref())
    }

    /// Gives this frame to the session's room `learner` ([`RoomLearner::after_frame`]) once
    /// `session` stepped with it; `sure`: a caller's per-pixel sure labels (e.g. a plane
    /// cue), row-major at the frame's size. Poses from `none` (no pose at all) give no
    /// footprints.
    pub fn teach(
        &self,
        learner: &mut RoomLearner,
        session: &Session,
        header: &FrameHeader,
        stepped: &Stepped,
        sure: Option<&[SureLabel]>,
    ) -> FrameLearning {
        if !learner.enabled() {
            return FrameLearning::default();
        }
        let known = header.pose_source != Some(groundnav_protocol::PoseSource::None)
            || stepped.fix.is_some();
        let place = known.then(|| self.place(session, header, stepped));
        learner.after_frame(&self.rgb, &self.seg, place, sure)
    }
}

/// The hello limits the server derives from its decode limits: images up to the decoder's
/// largest side, the rest [`HelloLimits::default`].
pub fn hello_limits(limits: &DecodeLimits) -> HelloLimits {
    HelloLimits {
        max_image_side: limits.max_width.max(limits.max_height),
        ..HelloLimits::default()
    }
}

fn ms(t: Instant) -> f64 {
    t.elapsed().as_secs_f64() * 1e3
}
