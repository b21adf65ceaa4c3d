//! Floor segmentation for groundnav: which pixels of a frame are floor the car can drive on.
//!
//! One module per stage of the pipeline in DESIGN.md:
//!
//! - [`superpixels`]: SLIC superpixels (CIELAB + xy k-means, sigma-8 pre-blur, connectivity
//!   enforced).
//! - [`features`]: the 41 features per superpixel (colour, histograms, Gabor texture,
//!   position, shape), with the Gabor bank in [`gabor`].
//! - [`edges`], [`hough`], [`polygon`], [`geometry`]: the line-geometry cue Wc (Canny,
//!   probabilistic Hough, vertical / inclined segments, the floor polygon).
//!
//! - [`pipeline`]: the whole segmentation (cues, fusion with a fixed or per-frame
//!   [`threshold`], GMM + graph cut), with [`models`]
//!   holding the trained SVM and KDE, [`training`] building them from DATASET.md scenes,
//!   ([`labelme`]: LabelMe JSON polygon annotations as training labels),
//!   and [`metrics`] scoring masks (IoU, precision, recall, boundary F).
//!
//! Helpers: [`color`] (sRGB to Lab/HSV/grey), [`blur`] (separable Gaussian), [`plane`]
//! (an `f32` image).
//!
//! # Speed (640x480, measured 2026-12-13 on the shared 2-core machine)
//!
//! Single-thread CPU time per call (`RAYON_NUM_THREADS=1`, `examples/inspect.rs` on
//! blender-dev scene 000, process CPU time over 5 runs): SLIC 16–18 ms, features 18 ms,
//! Canny 2–3 ms, Hough + polygon + Wc 15–16 ms, whole segmentation 108 ms (GMM 2 x 13–16 ms,
//! cuts 2 x 9–18 ms, at 320x240). Wall time with both cores (`cargo bench -p
//! groundnav-segment --bench stages`, load average 5–10 from other builds): see the
//! benchmark output; the machine was never idle while these were taken.
//!
//! What made it fast: SLIC clusters at half resolution behind its sigma-8 blur, with the
//! window search written as branch-free, vectorised row loops over bands of rows; sRGB to
//! Lab goes through lookup tables; the Gabor bank is separable (isotropic envelope) and runs
//! at half and quarter resolution; Hough votes in 16.16 fixed point; GMM and cuts run at
//! half resolution.
#![warn(missing_docs)]

pub mod blur;
pub mod color;
pub mod cues;
mod default_models;
pub mod edges;
pub mod error;
pub mod evaluation;
pub mod features;
pub mod fusion;
pub mod gabor;
pub mod geometry;
pub mod hough;
pub mod labelme;
pub mod metrics;
pub mod models;
pub mod overlay;
pub mod pipeline;
pub mod plane;
pub mod polygon;
mod simd;
pub mod superpixels;
pub mod threshold;
pub mod training;

pub use default_models::{DEFAULT_MODELS_JSON, default_models};
pub use error::{Result, SegmentError};
