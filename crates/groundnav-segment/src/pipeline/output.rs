//! What segmenting a frame returns: the masks, the per-column free-space boundary, what each
//! cut round did and the [`StageTimings`].

use crate::geometry::GeometryCue;
use crate::superpixels::Superpixels;
use serde::{Deserialize, Serialize};

/// Wall-clock time of each stage, milliseconds.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct StageTimings {
    /// Resize to the working size (0 when none was needed).
    pub resize_ms: f64,
    /// SLIC.
    pub slic_ms: f64,
    /// The 41 features.
    pub features_ms: f64,
    /// SVM and KDE evaluation (Wa, Wb).
    pub svm_kde_ms: f64,
    /// Geometry cue (Canny, Hough, polygon, Wc), Canny included.
    pub geometry_ms: f64,
    /// Canny's share of `geometry_ms` (grey conversion and edges).
    #[serde(default)]
    pub canny_ms: f64,
    /// Fusion into the generic mask.
    pub fusion_ms: f64,
    /// GMM fit and scoring, per round.
    pub gmm_ms: Vec<f64>,
    /// Graph construction and max-flow, per round.
    pub cut_ms: Vec<f64>,
    /// Resampling the mask to the input size, boundary and fraction.
    pub output_ms: f64,
    /// Everything.
    pub total_ms: f64,
}

/// What one round of GMM + cut did.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CutRound {
    /// Smoothness scale used.
    pub k: f64,
    /// Max-flow value in energy units.
    pub flow: f64,
    /// Floor pixels after the cut (working size).
    pub floor_pixels: usize,
    /// The cut came out empty and the fallback seed was used.
    pub fallback: bool,
}

/// The result of segmenting one frame.
#[derive(Debug, Clone)]
pub struct Segmentation {
    /// Input width, pixels.
    pub width: u32,
    /// Input height, pixels.
    pub height: u32,
    /// Final floor mask at the input size, row-major, `true` = floor.
    pub mask: Vec<bool>,
    /// Working size the pipeline ran at, `[width, height]`.
    pub working_size: [u32; 2],
    /// Superpixels (working size).
    pub superpixels: Superpixels,
    /// Wa per superpixel.
    pub wa: Vec<f32>,
    /// Wb per superpixel.
    pub wb: Vec<f32>,
    /// Wc per superpixel.
    pub wc: Vec<f32>,
    /// Fused score per superpixel.
    pub fused: Vec<f32>,
    /// The threshold the generic mask used on this frame (see
    /// [`ThresholdRule`](crate::ThresholdRule)).
    pub threshold: f32,
    /// Generic mask (working size).
    pub generic_mask: Vec<bool>,
    /// Floor mask after each cut (working size).
    pub cut_masks: Vec<Vec<bool>>,
    /// Facts about each cut.
    pub rounds: Vec<CutRound>,
    /// Geometry cue details.
    pub geometry: GeometryCue,
    /// Per input column, the smallest row `y` such that rows `y..height` are all floor
    /// (`height` when the bottom pixel is not floor): the free-space boundary, pixels.
    pub free_space_rows: Vec<u32>,
    /// Share of the input's pixels that are floor.
    pub ground_fraction: f64,
    /// Stage timings.
    pub timings: StageTimings,
}

/// Per-column free-space boundary of a row-major mask (see
/// [`Segmentation::free_space_rows`]).
pub fn free_space_rows(mask: &[bool], width: usize, height: usize) -> Vec<u32> {
    (0..width)
        .map(|x| {
            let mut y = height;
            while y > 0 && mask[(y - 1) * width + x] {
                y -= 1;
            }
            y as u32
        })
        .collect()
}
