//! The parameters of the pipeline: the fusion weights of the generic mask, the GMM and cut
//! settings, and the whole [`PipelineParams`].

use crate::evidence::EvidenceParams;
use crate::geometry::GeometryParams;
use crate::superpixels::SlicParams;
use crate::threshold::ThresholdRule;
use groundnav_learn::GmmParams;
use serde::{Deserialize, Serialize};

/// Weights of the generic mask `a Wa + b Wb + c Wc > threshold`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FusionParams {
    /// Weight of the SVM cue Wa.
    pub a: f32,
    /// Weight of the position cue Wb.
    pub b: f32,
    /// Weight of the geometry cue Wc.
    pub c: f32,
    /// Threshold of the fused score.
    pub threshold: f32,
}

impl Default for FusionParams {
    fn default() -> Self {
        Self {
            a: 0.37,
            b: 0.29,
            c: 0.34,
            threshold: 0.5,
        }
    }
}

/// Where the fusion weights of the generic mask come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum FusionSource {
    /// [`PipelineParams::fusion`] (by default the report's 0.37 / 0.29 / 0.34 > 0.5).
    Fixed,
    /// The weights learned at training time ([`Models::fusion`](crate::Models::fusion)); the
    /// fixed ones when the model file has none.
    #[default]
    Learned,
}

/// Which unary term the cut uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum UnaryModel {
    /// The original's: floor mixture log-likelihood only (offset by a quantile).
    GroundOnly,
    /// Floor against non-floor mixture: a log-likelihood ratio.
    LikelihoodRatio,
}

/// Parameters of the GMM + graph-cut refinement.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CutParams {
    /// Smoothness scale `k` of the pairwise term.
    pub k: f64,
    /// Choose `k` per image from the energy's statistics.
    pub adaptive_k: bool,
    /// With `adaptive_k`: median pairwise weight / median |unary|.
    pub adaptive_ratio: f64,
    /// Floor of the normalised colour distance `Z` (caps the pairwise weight).
    pub min_colour_distance: f64,
    /// Unary model.
    pub unary: UnaryModel,
    /// With [`UnaryModel::GroundOnly`]: quantile of the fit pixels' log-likelihood used as
    /// offset.
    pub ground_quantile: f64,
    /// Number of GMM + cut rounds.
    pub iterations: usize,
    /// The mixture fit (5 components, k-means++ seeding).
    pub gmm: GmmParams,
    /// Integer capacity units per energy unit.
    pub quantization_scale: f64,
    /// Run GMM and cuts on the frame averaged down by this factor (1 = working size); the
    /// masks are copied back to the working size by nearest neighbour.
    pub downsample: u32,
}

impl Default for CutParams {
    fn default() -> Self {
        Self {
            k: 800.0,
            adaptive_k: false,
            adaptive_ratio: 1.0,
            min_colour_distance: 0.02,
            unary: UnaryModel::LikelihoodRatio,
            ground_quantile: 0.1,
            iterations: 2,
            gmm: GmmParams {
                components: 5,
                iterations: 5,
                max_fit_points: 8000,
                ..GmmParams::default()
            },
            quantization_scale: 100.0,
            downsample: 2,
        }
    }
}

/// All parameters of the pipeline.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PipelineParams {
    /// Frames are resized to this size (pixels) before segmentation.
    pub working_size: [u32; 2],
    /// Superpixels.
    pub slic: SlicParams,
    /// Geometry cue.
    pub geometry: GeometryParams,
    /// Generic-mask fusion (used as given with [`FusionSource::Fixed`]).
    pub fusion: FusionParams,
    /// Fixed or learned fusion weights.
    #[serde(default)]
    pub fusion_source: FusionSource,
    /// The generic mask's threshold: the fusion's, or set per frame ([`crate::threshold`]).
    #[serde(default)]
    pub threshold_rule: ThresholdRule,
    /// GMM + cut refinement.
    pub cut: CutParams,
    /// How strongly floor evidence from outside the appearance models (the plane cue of two
    /// frames) moves the segmentation, when a frame has some ([`crate::evidence`]).
    #[serde(default)]
    pub evidence: EvidenceParams,
}

impl Default for PipelineParams {
    fn default() -> Self {
        Self {
            working_size: [640, 480],
            slic: SlicParams::default(),
            geometry: GeometryParams::default(),
            fusion: FusionParams::default(),
            fusion_source: FusionSource::default(),
            threshold_rule: ThresholdRule::default(),
            cut: CutParams::default(),
            evidence: EvidenceParams::default(),
        }
    }
}
