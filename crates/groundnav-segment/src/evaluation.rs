//! Scoring the pipeline against labelled frames, with the ablations of issue 3: each single
//! cue, the generic mask, and the mask after each cut.

use crate::error::{Result, SegmentError};
use crate::metrics::{MaskScores, score_masks};
use crate::pipeline::{Segmentation, Segmenter};
use image::{GrayImage, RgbImage};
use serde::{Deserialize, Serialize};

/// Boundary tolerance of the boundary F-score, pixels.
pub const BOUNDARY_TOLERANCE_PX: usize = 2;

/// Scores of one frame, all at the working size except `final_mask` (input size).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FrameEval {
    /// Wa > 0.5 per superpixel.
    pub wa_only: MaskScores,
    /// Wb > 0.5 per superpixel.
    pub wb_only: MaskScores,
    /// Wc > 0.5 per superpixel.
    pub wc_only: MaskScores,
    /// The generic (fused) mask.
    pub generic: MaskScores,
    /// The fused-score threshold the generic mask used on this frame (fixed, or per frame
    /// with `ThresholdRule::Otsu`).
    #[serde(default)]
    pub generic_threshold: f32,
    /// After each cut.
    pub cuts: Vec<MaskScores>,
    /// The final mask at the input size.
    pub final_mask: MaskScores,
    /// Total segmentation time, ms.
    pub total_ms: f64,
}

/// Segments `frame` and scores every stage against `floor` (255 = floor).
pub fn evaluate_frame(
    segmenter: &mut Segmenter,
    frame: &RgbImage,
    floor: &GrayImage,
) -> Result<(FrameEval, Segmentation)> {
    if floor.dimensions() != frame.dimensions() {
        return Err(SegmentError::SizeMismatch {
            what: "floor mask",
            got_width: floor.width(),
            got_height: floor.height(),
            want_width: frame.width(),
            want_height: frame.height(),
        });
    }
    let seg = segmenter.segment(frame)?;
    let [ww, wh] = seg.working_size;
    let (w, h) = (ww as usize, wh as usize);
    let truth_full: Vec<bool> = floor.as_raw().iter().map(|&v| v > 127).collect();
    let truth_work: Vec<bool> = if frame.dimensions() == (ww, wh) {
        truth_full.clone()
    } else {
        let r = image::imageops::resize(floor, ww, wh, image::imageops::FilterType::Nearest);
        r.as_raw().iter().map(|&v| v > 127).collect()
    };
    let tol = BOUNDARY_TOLERANCE_PX;
    let cue = |values: &[f32]| -> MaskScores {
        let m: Vec<bool> = seg
            .superpixels
            .labels()
            .iter()
            .map(|&l| values[l as usize] > 0.5)
            .collect();
        score_masks(&m, &truth_work, w, h, tol)
    };
    let eval = FrameEval {
        wa_only: cue(&seg.wa),
        wb_only: cue(&seg.wb),
        wc_only: cue(&seg.wc),
        generic: score_masks(&seg.generic_mask, &truth_work, w, h, tol),
        generic_threshold: seg.threshold,
        cuts: seg
            .cut_masks
            .iter()
            .map(|m| score_masks(m, &truth_work, w, h, tol))
            .collect(),
        final_mask: score_masks(
            &seg.mask,
            &truth_full,
            frame.width() as usize,
            frame.height() as usize,
            tol,
        ),
        total_ms: seg.timings.total_ms,
    };
    Ok((eval, seg))
}
