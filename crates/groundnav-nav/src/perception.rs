//! One frame's perception (`Perception::observe`): the floor mask's columns into free floor
//! and obstacles' feet, with overhangs seen by motion parallax mapped at their distance.
//!
//! The floor mask's bottom run in each column is free floor and its top is an obstacle's foot
//! (flat-floor inverse perspective, `observe_frame`; free floor up to
//! [`SessionConfig::max_range_m`], feet only up to [`SessionConfig::obstacle_range_m`]). A
//! non-floor pixel ends the run only when most of the pixels above it are not floor either
//! ([`SessionConfig::solid`]). A boundary whose motion parallax against an earlier frame says
//! it is an overhang's lower edge is mapped at its true distance, and the floor seen beyond it
//! is not mapped free ([`SessionConfig::overhang_min_factor`]).

use crate::SessionConfig;
use crate::config::PARALLAX_BASELINE_M;
use groundnav_core::camera::{CameraMount, Intrinsics, Pose2};
use groundnav_depth::floor_geometry::{
    Boundary, ColumnDistance, ColumnParams, FloorMask, column_distances,
};
use groundnav_depth::mapping::{FrameObservation, MapParams, observe_frame};
use groundnav_depth::parallax::{BoundaryTrace, ParallaxParams, height_factors};
use std::collections::VecDeque;

/// Earlier frames' boundaries kept for [`SessionConfig::overhang_min_factor`].
const PARALLAX_HISTORY: usize = 8;

/// One frame as perception sees it: its floor mask, the intrinsics at the mask's size, and
/// the camera's pose (room metres and radians, the heading turned by the pan).
pub(crate) struct FrameView<'a> {
    /// The floor mask.
    pub mask: &'a FloorMask,
    /// The intrinsics at the mask's size.
    pub camera: &'a Intrinsics,
    /// The camera's pose.
    pub pose: Pose2,
}

/// What perception keeps between frames: the last boundaries, for the parallax.
#[derive(Debug, Default)]
pub(crate) struct Perception {
    /// The last frames' floor boundaries ([`SessionConfig::overhang_min_factor`]).
    traces: VecDeque<BoundaryTrace>,
    /// Boundary columns mapped nearer as overhangs so far.
    pub overhang_columns: u64,
}

impl Perception {
    /// The observation of `frame` (through a camera on `mount`), mapped with `map_params`
    /// and cells of `cell_m`.
    pub fn observe(
        &mut self,
        frame: FrameView<'_>,
        mount: &CameraMount,
        cell_m: f64,
        config: &SessionConfig,
        map_params: &MapParams,
    ) -> FrameObservation {
        let camera_pose = &frame.pose;
        let (mask, camera) = decimate_columns(frame.mask, frame.camera, cell_m, config.max_range_m);
        let column_opts = ColumnParams {
            solid: config.solid,
            ..ColumnParams::default()
        };
        let mut columns = column_distances(&camera, mount, &mask, None, &column_opts);
        if let Some(min_factor) = config.overhang_min_factor {
            self.correct_overhangs(&mut columns, camera_pose, &camera, mount, min_factor);
        }
        observe_frame(&camera, mount, &mask, &columns, map_params)
    }

    /// Maps the overhangs among this frame's boundary `columns` (seen from `pose` through
    /// `camera`) nearer ([`SessionConfig::overhang_min_factor`]), and keeps the frame's
    /// boundary for the next frames. A column counts when the median factor of it and its
    /// two neighbours on each side (at least three found) is at least `min_factor`, and the
    /// estimate moved more than twice what one image row of error would give at its range
    /// (`range^2 / (h fy)`) plus a centimetre.
    fn correct_overhangs(
        &mut self,
        columns: &mut [ColumnDistance],
        pose: &Pose2,
        camera: &Intrinsics,
        mount: &CameraMount,
        min_factor: f64,
    ) {
        let trace = BoundaryTrace {
            camera_m: [pose.x, pose.y],
            points_m: columns
                .iter()
                .map(|c| match c.boundary {
                    Boundary::Row(_) => c
                        .flat_floor_point
                        .map(|p| pose.to_world(p.forward_m, p.left_m)),
                    _ => None,
                })
                .collect(),
        };
        let moved = |t: &BoundaryTrace| (t.camera_m[0] - pose.x).hypot(t.camera_m[1] - pose.y);
        if let Some(previous) = self
            .traces
            .iter()
            .rev()
            .find(|t| moved(t) >= PARALLAX_BASELINE_M)
        {
            let baseline = moved(previous);
            let factors = height_factors(&trace, previous, &ParallaxParams::default());
            let n = columns.len();
            for (i, column) in columns.iter_mut().enumerate() {
                let mut window: Vec<f64> = factors[i.saturating_sub(2)..(i + 3).min(n)]
                    .iter()
                    .flatten()
                    .copied()
                    .collect();
                let Some(range) = column.flat_floor_m else {
                    continue;
                };
                if window.len() < 3 {
                    continue;
                }
                window.sort_by(f64::total_cmp);
                let k = window[window.len() / 2];
                let row_error_m = range * range / (mount.height_m * camera.fy.max(1.0));
                if k >= min_factor && (k - 1.0) * baseline >= 2.0 * row_error_m + 0.01 {
                    let corrected = range / k;
                    if column.flow_m.is_none_or(|f| f > corrected) {
                        column.flow_m = Some(corrected);
                        column.agree = false;
                        self.overhang_columns += 1;
                    }
                }
            }
        }
        self.traces.push_back(trace);
        if self.traces.len() > PARALLAX_HISTORY {
            self.traces.pop_front();
        }
    }
}

/// Every `s`-th column of `mask` (the middle one of each block of `s`, `s` odd) and the
/// intrinsics of that narrower image, with `s` as large as keeps neighbouring columns within
/// half a cell of each other at `max_range_m` (at most 9). Mapping cost is per column, and a
/// 640-pixel-wide frame has about five columns per 5 cm cell at 2.5 m.
pub(crate) fn decimate_columns(
    mask: &FloorMask,
    k: &Intrinsics,
    cell_m: f64,
    max_range_m: f64,
) -> (FloorMask, Intrinsics) {
    let fit = (0.5 * cell_m * k.fx / max_range_m.max(1e-3)).floor() as usize;
    let mut s = fit.clamp(1, 9);
    if s.is_multiple_of(2) {
        s -= 1;
    }
    let w = mask.width() / s;
    if s == 1 || w < 2 {
        return (mask.clone(), *k);
    }
    let half = (s - 1) / 2;
    let narrow = FloorMask::from_fn(w, mask.height(), |i, y| mask.is_floor(s * i + half, y));
    let kn = Intrinsics {
        width: w as u32,
        height: k.height,
        fx: k.fx / s as f64,
        fy: k.fy,
        cx: (k.cx - half as f64) / s as f64,
        cy: k.cy,
        // Column i of the narrow mask is column s i + half: the same normalised coordinates.
        distortion: k.distortion,
    };
    (narrow, kn)
}
