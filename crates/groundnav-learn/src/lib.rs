//! Small learning algorithms for groundnav's floor segmentation, generic over the data (flat
//! row-major `f32` buffers; nothing here knows about images):
//!
//! - [`svm`]: linear SVM with hinge loss by dual coordinate descent (LIBLINEAR's solver).
//! - [`calibration`]: Platt's sigmoid fitted by the Lin–Lin–Weng Newton method.
//! - [`feature_map`]: explicit feature maps before the SVM (the degree-2 polynomial map).
//! - [`calibrated`]: a calibrated SVM as scikit-learn's `CalibratedClassifierCV(cv=3,
//!   method="sigmoid")` builds it, with cross-validated accuracy and log-loss.
//! - [`kde`]: 2-D Gaussian kernel density over [0, 1]^2 with a cross-validated bandwidth and a
//!   precomputed, exact-at-nodes density table.
//! - [`gmm`]: Gaussian mixture by EM (k-means++ seeding, full covariances, fixed iteration
//!   budget, warm start) with fast parallel scoring.
//!
//! Every model is `Serialize`/`Deserialize`; with serde_json's `float_roundtrip` feature the
//! f64 values round-trip exactly.
//!
//! ```
//! use groundnav_learn::{
//!     Bandwidth, CalibratedSvm, CalibratedSvmParams, Gmm, GmmParams, Kde2d, KdeParams,
//! };
//!
//! // Calibrated SVM on 2-D rows: `true` where x0 + x1 > 0, with a margin.
//! let mut rows = Vec::new();
//! let mut labels = Vec::new();
//! for i in 0..200 {
//!     let t = i as f32 / 200.0;
//!     let side = if i % 2 == 0 { 1.0 } else { -1.0 };
//!     rows.extend_from_slice(&[side * (1.0 + t), side * (0.5 - t)]);
//!     labels.push(side > 0.0);
//! }
//! let svm = CalibratedSvm::train(&rows, 2, &labels, &CalibratedSvmParams::default())?;
//! assert!(svm.predict_proba(&[2.0, 0.5])? > 0.9);
//! assert!(svm.predict_proba(&[-2.0, -0.5])? < 0.1);
//!
//! // Position density over [0, 1]^2, evaluated through a 64 x 64 table.
//! let points: Vec<[f64; 2]> = (0..100).map(|i| [0.5, 0.7 + 0.001 * i as f64]).collect();
//! let params = KdeParams { bandwidth: Bandwidth::Fixed(0.05), ..KdeParams::default() };
//! let table = Kde2d::fit(&points, &params)?.table(64)?;
//! assert!(table.density(0.5, 0.75) > 10.0 * table.density(0.1, 0.1));
//!
//! // Two-component mixture of 1-D points around 0 and 10; score new points.
//! let data: Vec<f32> = (0..400).map(|i| if i % 2 == 0 { 0.0 } else { 10.0 } + (i % 7) as f32 * 0.1).collect();
//! let fit = Gmm::fit(&data, 1, &GmmParams { components: 2, ..GmmParams::default() }, None)?;
//! let scores = fit.model.score_all(&[0.3, 10.3, 5.0])?;
//! assert!(scores[0] > scores[2] && scores[1] > scores[2]);
//! # Ok::<(), groundnav_learn::LearnError>(())
//! ```
#![warn(missing_docs)]

pub mod calibrated;
pub mod calibration;
mod error;
mod fastmath;
pub mod feature_map;
pub mod gmm;
pub mod kde;
mod lanes;
mod mixture_kernels;
mod rng;
mod standardize;
pub mod svm;

pub use calibrated::{
    CalibratedMember, CalibratedSvm, CalibratedSvmParams, CrossValidation, stratified_folds,
};
pub use calibration::{PlattFitReport, PlattSigmoid, log_loss};
pub use error::{LearnError, Result};
pub use feature_map::{FeatureMap, FeatureMapKind};
pub use gmm::{Gmm, GmmFit, GmmParams};
pub use kde::{
    Bandwidth, BandwidthScore, DensityTable, Kde2d, KdeParams, TABLE_ABS_ERROR,
    default_bandwidth_grid,
};
pub use rng::Rng;
pub use standardize::Standardizer;
pub use svm::{ClassWeight, LinearSvm, SvmParams, SvmTrainReport};
