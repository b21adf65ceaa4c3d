//! The room teaches the session ([`RoomLearner`]): a stream session's floor and non-floor
//! colour models ([`groundnav_segment::room_colours`]), learnt from the frames it has seen
//! and blended into the next frames' cuts.
//!
//! **What it trusts.** A pixel of a frame is learnt as floor or not floor when some source is
//! sure and no source says the opposite ([`SureLabel::combine`]):
//! - the floor the car later drove over: the car's footprint (a disc of
//!   [`RoomLearning::footprint_share`] of the car's radius round its pose) at each of its
//!   next [`RoomLearning::delay_frames`] poses, projected into the frame with the frame's
//!   camera pose, the hello's intrinsics and the mount (floor points 5 cm to
//!   [`RoomLearning::footprint_max_m`] ahead of the camera);
//! - where the frame's own cues agree strongly (SVM and position model both at least 0.8 on
//!   a floor pixel of the final mask, both at most 0.2 on a non-floor one:
//!   [`groundnav_segment::room_colours::Agreement`]);
//! - a caller's per-pixel sure floor / sure not floor / unsure input (the hook for a plane
//!   cue: [`RoomLearner::after_frame`]'s `sure`).
//!
//! A frame is learnt from when [`RoomLearning::delay_frames`] newer frames have come (so that
//! the footprints of those poses are in), on a [`RoomLearning::grid`] of cells. The guards
//! (bounded rate, reset on an abrupt change of view, no relearning of a still view) are the
//! model's ([`groundnav_segment::room_colours`]).

use groundnav_core::camera::{CameraMount, Intrinsics, Pose2};
use groundnav_segment::room_colours::{
    Agreement, RoomColourParams, RoomColours, RoomSamples, SureLabel, ViewHistogram,
    combined_labels, sample_frame,
};
use groundnav_segment::{ColourPrior, Segmentation};
use image::RgbImage;
use std::collections::VecDeque;

/// Whether and how a session learns the room's colours.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RoomLearning {
    /// Learn at all (default off: see docs/experiments/2026-12-25-session-learning.md).
    pub enabled: bool,
    /// The colour models' rate, blend and guards.
    pub colours: RoomColourParams,
    /// When the frame's cues count as agreeing.
    pub agreement: Agreement,
    /// Learning grid, cells `[width, height]` (default 160 x 120).
    pub grid: [usize; 2],
    /// Newer frames awaited before a frame is learnt from (default 10).
    pub delay_frames: usize,
    /// Share of the car's radius the footprint disc covers (default 0.6).
    pub footprint_share: f64,
    /// Farthest footprint point ahead of the camera that is projected, metres (default 1.5).
    pub footprint_max_m: f64,
}

impl Default for RoomLearning {
    fn default() -> Self {
        Self {
            enabled: false,
            colours: RoomColourParams::default(),
            agreement: Agreement::default(),
            grid: [160, 120],
            delay_frames: 10,
            footprint_share: 0.6,
            footprint_max_m: 1.5,
        }
    }
}

impl RoomLearning {
    /// The default parameters, learning on.
    pub fn on() -> Self {
        Self {
            enabled: true,
            ..Self::default()
        }
    }
}

/// Where a frame was taken: the camera's pose on the floor (the car's pose, its heading
/// turned by the camera's pan), the intrinsics at the frame's size, the mount and the car's
/// radius.
#[derive(Debug, Clone, Copy)]
pub struct FramePlace {
    /// The camera's foot point and heading, room metres and radians.
    pub camera_pose: Pose2,
    /// The car's pose (its footprint's centre).
    pub car_pose: Pose2,
    /// Intrinsics at the frame's size.
    pub camera: Intrinsics,
    /// The camera's mount.
    pub mount: CameraMount,
    /// The car's radius, metres.
    pub car_radius_m: f64,
}

/// A frame waiting to be learnt from.
struct Pending {
    samples: RoomSamples,
    view: ViewHistogram,
    place: Option<FramePlace>,
    footprint: Vec<SureLabel>,
    sure: Option<Vec<SureLabel>>,
}

/// What [`RoomLearner::after_frame`] did.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct FrameLearning {
    /// The view changed abruptly: the model was reset.
    pub reset: bool,
    /// A frame was learnt from.
    pub learnt: bool,
    /// Cells of earlier frames marked as driven over by this frame's pose.
    pub footprint_cells: usize,
}

/// One session's learner (see the module docs).
pub struct RoomLearner {
    config: RoomLearning,
    colours: RoomColours,
    pending: VecDeque<Pending>,
}

impl RoomLearner {
    /// A learner with nothing learnt.
    pub fn new(config: RoomLearning) -> Self {
        Self {
            config,
            colours: RoomColours::new(config.colours),
            pending: VecDeque::new(),
        }
    }

    /// Whether it learns.
    pub fn enabled(&self) -> bool {
        self.config.enabled
    }

    /// The learnt colours.
    pub fn colours(&self) -> &RoomColours {
        &self.colours
    }

    /// The prior to segment the next frame with: `None` when learning is off or nothing of
    /// both classes was learnt yet.
    pub fn prior(&self) -> Option<ColourPrior> {
        if self.config.enabled {
            self.colours.prior()
        } else {
            None
        }
    }

    /// Takes in a frame `rgb` after it was segmented (`seg`), taken at `place` (`None`:
    /// pose unknown, no footprints), with a caller's sure labels per pixel of the frame
    /// (`sure`, row-major at the frame's size; ignored when of another size). Does nothing
    /// when learning is off.
    pub fn after_frame(
        &mut self,
        rgb: &RgbImage,
        seg: &Segmentation,
        place: Option<FramePlace>,
        sure: Option<&[SureLabel]>,
    ) -> FrameLearning {
        let mut out = FrameLearning::default();
        if !self.config.enabled || rgb.dimensions() != (seg.width, seg.height) {
            return out;
        }
        let view = ViewHistogram::of_image(rgb, 4);
        if self.colours.observe_view(&view) {
            self.pending.clear();
            out.reset = true;
        }
        if let Some(now) = &place {
            for p in self.pending.iter_mut() {
                if let Some(then) = &p.place {
                    out.footprint_cells += mark_footprint(
                        &p.samples,
                        then,
                        now.car_pose,
                        now.car_radius_m * self.config.footprint_share,
                        self.config.footprint_max_m,
                        &mut p.footprint,
                    );
                }
            }
        }
        let [gw, gh] = self.config.grid;
        let samples = sample_frame(rgb, seg, gw, gh, &self.config.agreement);
        let sure = sure.and_then(|s| samples.sample_labels(s));
        let cells = samples.width * samples.height;
        self.pending.push_back(Pending {
            samples,
            view,
            place,
            footprint: vec![SureLabel::Unsure; cells],
            sure,
        });
        while self.pending.len() > self.config.delay_frames {
            if let Some(p) = self.pending.pop_front() {
                let mut extra: Vec<&[SureLabel]> = vec![&p.footprint];
                if let Some(s) = &p.sure {
                    extra.push(s);
                }
                let labels = combined_labels(&p.samples, &extra);
                let o = self.colours.learn(&p.view, &p.samples.colours, &labels);
                out.learnt |= o.floor || o.other;
            }
        }
        out
    }
}

/// Marks as [`SureLabel::Floor`] the cells of `samples` (a frame taken at `then`) that see
/// the floor within `radius_m` of `car` (room metres), for floor points between 5 cm and
/// `max_m` ahead of the camera. Returns the cells newly marked.
pub fn mark_footprint(
    samples: &RoomSamples,
    then: &FramePlace,
    car: Pose2,
    radius_m: f64,
    max_m: f64,
    footprint: &mut [SureLabel],
) -> usize {
    const STEP_M: f64 = 0.01;
    let n = (radius_m / STEP_M).ceil() as i64;
    let mut marked = 0;
    for i in -n..=n {
        for j in -n..=n {
            let (dx, dy) = (i as f64 * STEP_M, j as f64 * STEP_M);
            if dx * dx + dy * dy > radius_m * radius_m {
                continue;
            }
            let [x, y] = [car.x + dx, car.y + dy];
            let [forward, left] = then.camera_pose.to_local(x, y);
            if !(0.05..=max_m).contains(&forward) {
                continue;
            }
            let Some((u, v)) = then.mount.floor_to_pixel(&then.camera, forward, left) else {
                continue;
            };
            if let Some(c) = samples.cell_of(u, v)
                && let Some(l) = footprint.get_mut(c)
                && *l != SureLabel::Floor
            {
                *l = SureLabel::Floor;
                marked += 1;
            }
        }
    }
    marked
}

#[cfg(test)]
mod tests;
