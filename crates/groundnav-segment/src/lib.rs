//! Floor segmentation for groundnav: which pixels of a frame are floor the car can drive on.
//!
//! One module per stage of the pipeline in DESIGN.md:
//!
//! - [`superpixels`]: SLIC superpixels (CIELAB + xy k-means, sigma-8 pre-blur, connectivity
//!   enforced).
//! - [`features`]: the 41 features per superpixel (colour, histograms, Gabor texture,
//!   position, shape), with the Gabor bank of [`GaborScale`]; [`invariant`]: 14 more that a
//!   colour cast or an exposure error leaves unchanged; [`feature_set`]: which of them a
//!   model uses.
//! - [`edges`], [`hough`], [`polygon`], [`geometry`]: the line-geometry cue Wc (Canny,
//!   probabilistic Hough, vertical / inclined segments, the floor polygon).
//!
//! - [`pipeline`]: the whole segmentation (cues, fusion with a fixed or per-frame
//!   [`threshold`], GMM + graph cut), with [`models`]
//!   holding the trained SVM and KDE, [`training`] building them from DATASET.md scenes,
//!   ([`labelme`]: LabelMe JSON polygon annotations as training labels),
//!   and [`metrics`] scoring masks (IoU, precision, recall, boundary F).
//! - [`evidence`]: per-pixel floor evidence from outside the appearance models (the plane
//!   cue of two frames) and its fusion into the generic mask and the cut.
//! - [`room_colours`]: what a stream session learns of the room's floor and non-floor
//!   colours, blended into the cut ([`Segmenter::segment_in_room`]).
//! - [`free_space`]: the free space ahead on real frames (the free-space score of an image,
//!   the free-row miss of a labelled frame, AUC and accuracy of blocked vs free), with
//!   [`sheet`] drawing evaluation overlays and contact sheets.
//!
//! Helpers, private to the crate: sRGB to Lab / HSV / grey, the separable Gaussian blur,
//! the AVX2 dispatch of the vectorised loops. The `f32` image is [`groundnav_core::Plane`].
//!
//! The main types and functions of every stage are re-exported here, so users write
//! `groundnav_segment::Segmenter` or `groundnav_segment::slic`.
//!
//! # Speed
//!
//! Every stage runs at the working size of 640x480; the GMM and the cuts at half that
//! (320x240). SLIC clusters at half resolution behind its sigma-8 blur, with the window
//! search written as branch-free, vectorised row loops over bands of rows; sRGB to Lab goes
//! through lookup tables; the Gabor bank is separable (isotropic envelope) and runs at half
//! and quarter resolution; Hough votes in 16.16 fixed point. Measured times per stage are in
//! `docs/benchmarks.md` (`cargo bench -p groundnav-segment --bench stages`).
#![warn(missing_docs)]

mod blur;
mod color;
pub mod cues;
mod default_models;
pub mod edges;
mod error;
pub mod evaluation;
pub mod evidence;
pub mod feature_set;
pub mod features;
pub mod free_space;
pub mod fusion;
mod gabor;
pub mod geometry;
pub mod hough;
pub mod invariant;
pub mod labelme;
pub mod metrics;
pub mod models;
pub mod overlay;
pub mod pipeline;
pub mod polygon;
pub mod room_colours;
pub mod sheet;
mod simd;
pub mod superpixels;
pub mod threshold;
pub mod training;

pub use cues::{CueLayers, cue_panels, cue_picture};
pub use default_models::{DEFAULT_MODELS_JSON, default_models};
pub use edges::{CannyParams, EdgeMap, canny};
pub use error::{Result, SegmentError};
pub use evaluation::{BOUNDARY_TOLERANCE_PX, FrameEval, evaluate_frame};
pub use evidence::{EvidenceParams, FloorEvidence};
pub use feature_set::{FeatureSet, FrameFeatures};
pub use features::{FEATURE_COUNT, FEATURE_NAMES, Features, compute_features};
pub use free_space::{
    BLOCKED_SCORE_THRESHOLD, FREE_ROW_TOLERANCE, accuracy_at, auc, best_threshold, central_columns,
    free_row_miss, free_space_score, mask_free_space_score,
};
pub use fusion::{FUSION_FOLDS, FusionSamples, LearnedFusion};
pub use gabor::GaborScale;
pub use geometry::{
    GeometryCue, GeometryParams, LineSource, ThresholdLine, cue_from_edges, frame_edges,
    geometry_cue, to_grey,
};
pub use hough::{
    AdaptiveHoughParams, HoughParams, HoughResult, HoughWorkspace, adaptive_hough, hough_segments,
};
pub use invariant::{EDGE_THRESHOLD, INVARIANT_COUNT, INVARIANT_NAMES, invariant_features};
pub use labelme::{LabelmeError, LabelmeFile, LabelmeImage, json_files};
pub use metrics::{MaskScores, score_masks, score_masks_ignoring};
pub use models::{MODEL_FORMAT_VERSION, Models, TrainingMetadata, position_cue};
pub use overlay::{draw_boundaries, draw_line, draw_polygon, tint_by_superpixel, tint_mask};
pub use pipeline::{
    CutParams, CutRound, FusionParams, FusionSource, PipelineParams, Segmentation, Segmenter,
    StageTimings, UnaryModel, free_space_rows,
};
pub use polygon::{fill_polygon, point_in_polygon};
pub use room_colours::{ColourPrior, RoomColourParams, RoomColours, SureLabel, ViewHistogram};
pub use superpixels::{SlicParams, Superpixels, slic};
pub use threshold::{OTSU_BINS, ThresholdRule, otsu_threshold};
pub use training::{
    TrainParams, TrainingSet, dataset_samples, image_samples, labelme_samples, learn_fusion, train,
};
