//! The whole floor segmentation of one frame (DESIGN.md's pipeline):
//!
//! ```text
//! frame -> working size (640x480) -> SLIC -> 41 features -> calibrated SVM     -> Wa(sp)
//!                                         -> positions    -> KDE table          -> Wb(sp)
//!                                         -> Canny -> HoughP -> polygon         -> Wc(sp)
//!       -> generic mask: a Wa + b Wb + c Wc > T   (learned at training time, or 0.37, 0.29, 0.34; T = 0.5)
//!       -> [ GMM (EM, 5 components) on RGBXY of the mask's pixels -> per-pixel unary
//!            -> min cut on the 4-connected pixel grid ] x 2
//!       -> mask at the input size, free-space boundary per column, ground fraction, timings
//! ```
//!
//! **Wb.** At each of a superpixel's four position points (mean, 10th, 50th, 90th
//! percentile), the probability of floor given the position,
//! `P(floor | p) = prior * f_floor(p) / f_all(p)` (two KDE tables with the same bandwidth:
//! floor superpixels' points and all superpixels' points; `prior` = share of floor points;
//! clamped to `[0, 1]`; where `f_all` is negligible, the prior), averaged over the four
//! points. This makes Wb a probability like Wa and Wc; the report does not say how its
//! density was scaled, and a density divided by its maximum is near 0 almost everywhere
//! once the bandwidth is small.
//!
//! **Fusion weights.** By default ([`FusionSource::Learned`]) the weights and threshold the
//! training chose by image-fold cross-validation ([`crate::fusion`]), stored in the model
//! file; [`FusionSource::Fixed`] (or a model file without them) uses [`PipelineParams::fusion`],
//! the report's 0.37 / 0.29 / 0.34 > 0.5. The default is the learned one because held-out
//! simulator scenes say so: with the default models (trained on seeds 1 and 3), at k = 50,
//! on 20 scenes of seed 2 the final mean IoU is 0.918 learned against 0.902 fixed, on 60 scenes of seed 4
//! 0.934 against 0.928 (on blender-dev, validation only: 0.865 against 0.882); at k = 800, 0.924 against 0.907 on
//! seed 2 and 0.893 against 0.928 on blender-dev.
//!
//! **Per-pixel data of the GMM.** `[r, g, b, x, y]` with colour in `[0, 1]` and position
//! normalised by the working width and height.
//!
//! **Unary term** (source = floor). The default is [`UnaryModel::LikelihoodRatio`], because
//! the evaluation says so: trained on 200 simulator scenes (seeds 1 and 3), on 20 held-out
//! simulator scenes (seed 2) the final mean IoU is 0.896 with the ratio against 0.844 with
//! the faithful unary (generic mask 0.864; on blender-dev, for information only, 0.897
//! against 0.839). `adaptive_k` changed the held-out IoU by +0.002 (noise), so it stays
//! off. [`UnaryModel::GroundOnly`] is the original's: the floor
//! mixture's log-likelihood `l(p)` only, source weight `u`, sink weight `-u`, with
//! `u = l(p) - tau` where `tau` is the `ground_quantile` (0.1) quantile of `l` over the
//! pixels the mixture was fitted on (the original used the raw score; without an offset a
//! log-density, negative for most pixels, sends everything to the sink).
//! [`UnaryModel::LikelihoodRatio`] (the GrabCut-style improvement of DESIGN.md) fits a second
//! mixture to the pixels outside the mask and uses `u = l_floor(p) - l_other(p)`.
//!
//! **Pairwise term.** For 4-neighbours `p, q`: `w = k / (Z e^(2Z))` with `Z = d / mean(d)`,
//! `d = |c_p - c_q|` the Euclidean RGB distance and `mean(d)` its mean over all neighbour
//! pairs of the image (the normalisation GrabCut's beta performs), so `Z` is about 1 for a
//! typical neighbour pair, `w` is large inside smooth regions and small across edges. The
//! original made `w` infinite for equal colours (and put that weight on the wrong edge); here
//! `Z` is floored at `min_colour_distance` (0.02), which caps `w` at about `48 k`. `k = 800` (the seed's 50 smooths too little for
//! the likelihood-ratio unary: chosen on 60 training scenes of seed 1, where the final mean
//! IoU rises with k, 0.923 at 50, 0.942 at 800, 0.950 at 3200, while the max-flow work grows;
//! 800 is a compromise with the frame time: +8 % instructions per frame against +27 % for
//! 3200 on blender-dev scene 000. On the 20 held-out scenes of seed 2: 0.918 at 50, 0.924 at
//! 800, 0.928 at 3200; on blender-dev, validation only: 0.865, 0.893, 0.915). With `adaptive_k` (the report's future work) `k` is chosen per image so that
//! the median pairwise weight equals `adaptive_ratio` times the median `|u|`.
//!
//! **Resolution.** GMM and cuts run on the frame averaged down by `CutParams::downsample`
//! (2: 320x240 at the default working size), and the cut masks are copied back to the
//! working size by nearest neighbour (mask borders move by at most one working pixel;
//! SLIC already clusters at that resolution). This divides the GMM scoring and the max-flow
//! work by four.
//!
//! **Iterations and fallback.** Two rounds of GMM fit and cut; the second mixture is fitted
//! to the first cut's floor pixels (warm-started from the first mixture), and the second
//! cut reuses the first one's flow and search trees. When a cut comes out empty, the
//! original's fallback applies: the next round is seeded from the pixels in the top decile of
//! the unary scores (and the result of an empty last cut is that seed).

use crate::error::{Result, SegmentError, invalid};
use crate::features::{FEATURE_COUNT, compute_features};
use crate::geometry::{GeometryCue, GeometryParams, cue_from_edges, frame_edges};
use crate::hough::HoughWorkspace;
use crate::models::{Models, position_cue};
use crate::simd::dispatch_avx2;
use crate::superpixels::{SlicParams, Superpixels, slic};
use crate::threshold::ThresholdRule;
use groundnav_learn::{Gmm, GmmParams};
use groundnav_maxflow::{GridGraph, Quantizer};
use image::RgbImage;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::time::Instant;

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
    /// The weights learned at training time ([`Models::fusion`]); the fixed ones when the
    /// model file has none.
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
        }
    }
}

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
    /// The threshold the generic mask used on this frame (see [`ThresholdRule`]).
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

fn ms(t: Instant) -> f64 {
    t.elapsed().as_secs_f64() * 1e3
}

/// Runs the pipeline; keeps reusable buffers (Hough workspace, cut graph) between frames.
pub struct Segmenter {
    models: Models,
    params: PipelineParams,
    hough: HoughWorkspace,
    graph: Option<GridGraph<i32>>,
}

impl Segmenter {
    /// A segmenter with validated models.
    pub fn new(models: Models, params: PipelineParams) -> Result<Self> {
        models.validate()?;
        let [w, h] = params.working_size;
        if w < 32 || h < 32 || w > 4096 || h > 4096 {
            return Err(invalid(
                "working_size",
                "each side must be in 32..=4096 pixels",
            ));
        }
        if params.cut.iterations == 0 {
            return Err(invalid("cut.iterations", "at least one round is needed"));
        }
        Ok(Self {
            models,
            params,
            hough: HoughWorkspace::default(),
            graph: None,
        })
    }

    /// The models in use.
    pub fn models(&self) -> &Models {
        &self.models
    }

    /// The parameters in use.
    pub fn params(&self) -> &PipelineParams {
        &self.params
    }

    /// The fusion weights in use: the models' learned ones with [`FusionSource::Learned`]
    /// when the model file has them, otherwise [`PipelineParams::fusion`].
    pub fn fusion(&self) -> FusionParams {
        match (self.params.fusion_source, &self.models.fusion) {
            (FusionSource::Learned, Some(l)) => l.weights,
            _ => self.params.fusion,
        }
    }

    /// Wa and Wb of every superpixel.
    pub fn appearance_cues(
        &self,
        features: &crate::features::Features,
    ) -> Result<(Vec<f32>, Vec<f32>)> {
        let flat: Vec<f32> = features.rows().iter().flatten().copied().collect();
        let wa = self
            .models
            .svm
            .predict_proba_batch(&flat)
            .map_err(|e| SegmentError::Model(format!("SVM: {e}")))?
            .into_iter()
            .map(|p| p as f32)
            .collect();
        let m = &self.models;
        let wb = (0..features.len())
            .map(|l| {
                position_cue(
                    &m.kde,
                    &m.kde_all,
                    m.floor_prior,
                    &features.position_points(l),
                )
            })
            .collect();
        Ok((wa, wb))
    }

    /// Segments one frame of any size.
    pub fn segment(&mut self, frame: &RgbImage) -> Result<Segmentation> {
        let t_total = Instant::now();
        let mut timings = StageTimings::default();
        let (in_w, in_h) = frame.dimensions();
        if in_w < 8 || in_h < 8 {
            return Err(SegmentError::ImageTooSmall {
                width: in_w,
                height: in_h,
                min_width: 8,
                min_height: 8,
            });
        }
        let [ww, wh] = self.params.working_size;
        let t = Instant::now();
        let resized;
        let img: &RgbImage = if (in_w, in_h) == (ww, wh) {
            frame
        } else {
            resized = image::imageops::resize(frame, ww, wh, image::imageops::FilterType::Triangle);
            &resized
        };
        timings.resize_ms = ms(t);

        let t = Instant::now();
        let sp = slic(img, &self.params.slic)?;
        timings.slic_ms = ms(t);

        let t = Instant::now();
        let features = compute_features(img, &sp)?;
        timings.features_ms = ms(t);
        debug_assert_eq!(
            features.rows().first().map_or(FEATURE_COUNT, |r| r.len()),
            FEATURE_COUNT
        );

        let t = Instant::now();
        let (wa, wb) = self.appearance_cues(&features)?;
        timings.svm_kde_ms = ms(t);

        let t = Instant::now();
        let edges = frame_edges(img, &self.params.geometry)?;
        timings.canny_ms = ms(t);
        let geometry = cue_from_edges(edges, &sp, &self.params.geometry, &mut self.hough)?;
        timings.geometry_ms = ms(t);

        let t = Instant::now();
        let f = self.fusion();
        let fused: Vec<f32> = (0..sp.count())
            .map(|l| f.a * wa[l] + f.b * wb[l] + f.c * geometry.wc[l])
            .collect();
        let threshold = self
            .params
            .threshold_rule
            .threshold(f.threshold, &fused, || sp.sizes());
        let sp_floor: Vec<bool> = fused.iter().map(|&s| s > threshold).collect();
        let mut generic_mask: Vec<bool> =
            sp.labels().iter().map(|&l| sp_floor[l as usize]).collect();
        if !generic_mask.iter().any(|&m| m) {
            // No superpixel passes: seed from the top decile of the fused score.
            let per_pixel: Vec<f32> = sp.labels().iter().map(|&l| fused[l as usize]).collect();
            generic_mask = top_decile(&per_pixel);
        }
        timings.fusion_ms = ms(t);

        let f = self.params.cut.downsample.max(1) as usize;
        let (cut_masks, rounds) = if f == 1 {
            self.refine(img, &generic_mask, &mut timings)?
        } else {
            let (w, h) = (ww as usize, wh as usize);
            let (sw, sh) = (w / f, h / f);
            let small = average_down(img, f);
            let seed: Vec<bool> = (0..sw * sh)
                .map(|i| generic_mask[(i / sw) * f * w + (i % sw) * f])
                .collect();
            let (masks, rounds) = self.refine(&small, &seed, &mut timings)?;
            let masks = masks
                .iter()
                .map(|m| resample_mask(m, sw, sh, w, h))
                .collect();
            (masks, rounds)
        };
        let working_mask = cut_masks
            .last()
            .cloned()
            .unwrap_or_else(|| generic_mask.clone());

        let t = Instant::now();
        let mask = if (in_w, in_h) == (ww, wh) {
            working_mask
        } else {
            resample_mask(
                &working_mask,
                ww as usize,
                wh as usize,
                in_w as usize,
                in_h as usize,
            )
        };
        let free = free_space_rows(&mask, in_w as usize, in_h as usize);
        let ground_fraction = mask.iter().filter(|&&m| m).count() as f64 / mask.len() as f64;
        timings.output_ms = ms(t);
        timings.total_ms = ms(t_total);
        Ok(Segmentation {
            width: in_w,
            height: in_h,
            mask,
            working_size: [ww, wh],
            superpixels: sp,
            wa,
            wb,
            wc: geometry.wc.clone(),
            fused,
            threshold,
            generic_mask,
            cut_masks,
            rounds,
            geometry,
            free_space_rows: free,
            ground_fraction,
            timings,
        })
    }

    /// The GMM + cut rounds, starting from `seed_mask`.
    fn refine(
        &mut self,
        img: &RgbImage,
        seed_mask: &[bool],
        timings: &mut StageTimings,
    ) -> Result<(Vec<Vec<bool>>, Vec<CutRound>)> {
        let cp = self.params.cut.clone();
        let (w, h) = (img.width() as usize, img.height() as usize);
        let n = w * h;
        let data = rgbxy(img);
        let pairwise_z = colour_distances(img, cp.min_colour_distance);
        let graph = match self.graph.take() {
            Some(g) if g.width() == w && g.height() == h => g,
            _ => GridGraph::<i32>::new(w, h)
                .map_err(|e| SegmentError::Model(format!("cut graph: {e}")))?,
        };
        let mut graph = graph;
        let mut mask = seed_mask.to_vec();
        let mut masks = Vec::new();
        let mut rounds = Vec::new();
        let mut warm: Option<Gmm> = None;
        let mut unary = vec![0f32; n];
        // `(k, right, down)`: the quantised pairwise weights of the last round.
        let mut edge_weights: Option<(f64, Vec<i32>, Vec<i32>)> = None;
        for round in 0..cp.iterations {
            let t = Instant::now();
            let fg = subset(&data, &mask, true);
            let fit = Gmm::fit(&fg, 5, &cp.gmm, warm.as_ref())
                .map_err(|e| SegmentError::Model(format!("floor GMM: {e}")))?;
            let ll = fit
                .model
                .score_all(&data)
                .map_err(|e| SegmentError::Model(format!("floor GMM scoring: {e}")))?;
            match cp.unary {
                UnaryModel::GroundOnly => {
                    let mut fit_ll: Vec<f32> = ll
                        .iter()
                        .zip(&mask)
                        .filter(|(_, m)| **m)
                        .map(|(v, _)| *v)
                        .collect();
                    let tau = quantile(&mut fit_ll, cp.ground_quantile);
                    unary
                        .par_iter_mut()
                        .zip(&ll)
                        .for_each(|(u, &l)| *u = l - tau);
                }
                UnaryModel::LikelihoodRatio => {
                    let bg = subset(&data, &mask, false);
                    let other = if bg.len() >= 5 * cp.gmm.components.max(1) * 4 {
                        Some(
                            Gmm::fit(&bg, 5, &cp.gmm, None)
                                .map_err(|e| SegmentError::Model(format!("non-floor GMM: {e}")))?
                                .model
                                .score_all(&data)
                                .map_err(|e| SegmentError::Model(format!("GMM scoring: {e}")))?,
                        )
                    } else {
                        None
                    };
                    match other {
                        Some(lo) => unary
                            .par_iter_mut()
                            .zip(ll.par_iter().zip(&lo))
                            .for_each(|(u, (&a, &b))| *u = a - b),
                        None => {
                            // Everything is floor: nothing to compare against.
                            let mut fit_ll = ll.clone();
                            let tau = quantile(&mut fit_ll, cp.ground_quantile);
                            unary
                                .par_iter_mut()
                                .zip(&ll)
                                .for_each(|(u, &l)| *u = l - tau);
                        }
                    }
                }
            }
            // Non-finite scores (far outside every component) count as strongly non-floor.
            unary.iter_mut().for_each(|u| {
                if !u.is_finite() {
                    *u = if *u > 0.0 { 50.0 } else { -50.0 };
                }
                *u = u.clamp(-50.0, 50.0);
            });
            warm = Some(fit.model);
            timings.gmm_ms.push(ms(t));

            let t = Instant::now();
            let k = if cp.adaptive_k {
                adaptive_k(&unary, &pairwise_z, cp.adaptive_ratio)
            } else {
                cp.k
            };
            let q = Quantizer::new(cp.quantization_scale);
            let source: Vec<i32> = unary
                .iter()
                .map(|&u| q.quantize(u.max(0.0) as f64))
                .collect();
            let sink: Vec<i32> = unary
                .iter()
                .map(|&u| q.quantize((-u).max(0.0) as f64))
                .collect();
            let weight = |z: f32| -> i32 {
                if z < 0.0 {
                    0
                } else {
                    let z = z as f64;
                    q.quantize(k / (z * (2.0 * z).exp()))
                }
            };
            // The pairwise weights depend only on the colour distances and `k`: a round with
            // the previous round's `k` (every round unless `adaptive_k`) reuses them.
            if edge_weights
                .as_ref()
                .is_some_and(|(wk, _, _)| wk.to_bits() != k.to_bits())
            {
                edge_weights = None;
            }
            if round == 0 && graph.is_solved() {
                // The first cut solves from scratch: forgetting the previous frame's solve
                // first spares updating its flow edge by edge (Kohli–Torr), which the fresh
                // solve would discard.
                graph.clear();
            }
            let (_, right, down) = edge_weights.get_or_insert_with(|| {
                let right = pairwise_z.0.par_iter().map(|&z| weight(z)).collect();
                let down = pairwise_z.1.par_iter().map(|&z| weight(z)).collect();
                (k, right, down)
            });
            graph
                .set_symmetric_edges(right, down)
                .and_then(|_| graph.set_all_tweights(&source, &sink))
                .map_err(|e| SegmentError::Model(format!("cut graph: {e}")))?;
            let flow = if round == 0 {
                graph.maxflow()
            } else {
                graph.maxflow_reuse()
            };
            let mut cut = graph.source_mask();
            let floor_pixels = cut.iter().filter(|&&m| m).count();
            let fallback = floor_pixels == 0;
            if fallback {
                cut = top_decile(&unary);
            }
            timings.cut_ms.push(ms(t));
            rounds.push(CutRound {
                k,
                flow: q.to_energy(flow as f64),
                floor_pixels,
                fallback,
            });
            mask = cut;
            masks.push(mask.clone());
        }
        self.graph = Some(graph);
        Ok((masks, rounds))
    }
}

/// The frame averaged over `f x f` blocks (partial blocks at the right and bottom dropped).
fn average_down(img: &RgbImage, f: usize) -> RgbImage {
    let (w, h) = (img.width() as usize, img.height() as usize);
    let (sw, sh) = ((w / f).max(1), (h / f).max(1));
    let raw = img.as_raw();
    let mut out = vec![0u8; sw * sh * 3];
    let n = (f * f) as u32;
    if w < f || h < f {
        // A side shorter than one block: its single block repeats the edge pixels.
        out.par_chunks_mut(sw * 3).enumerate().for_each(|(y, row)| {
            for x in 0..sw {
                let mut acc = [0u32; 3];
                for dy in 0..f {
                    let sy = (y * f + dy).min(h - 1);
                    for dx in 0..f {
                        let sx = (x * f + dx).min(w - 1);
                        let p = (sy * w + sx) * 3;
                        for c in 0..3 {
                            acc[c] += raw[p + c] as u32;
                        }
                    }
                }
                for c in 0..3 {
                    row[x * 3 + c] = ((acc[c] + n / 2) / n) as u8;
                }
            }
        });
    } else {
        // Whole blocks only: the sums of a row of blocks, accumulated source row by source
        // row (integer sums, so the order does not matter).
        out.par_chunks_mut(sw * 3).enumerate().for_each_init(
            || vec![0u32; sw * 3],
            |acc, (y, row)| {
                acc.iter_mut().for_each(|a| *a = 0);
                for sy in y * f..(y + 1) * f {
                    let src = &raw[sy * w * 3..][..sw * f * 3];
                    for (a, block) in acc.chunks_exact_mut(3).zip(src.chunks_exact(f * 3)) {
                        for px in block.chunks_exact(3) {
                            for c in 0..3 {
                                a[c] += px[c] as u32;
                            }
                        }
                    }
                }
                if n.is_power_of_two() {
                    // The same rounded quotient as below, as a shift (vectorised).
                    let shift = n.trailing_zeros();
                    for (o, &a) in row.iter_mut().zip(acc.iter()) {
                        *o = ((a + n / 2) >> shift) as u8;
                    }
                } else {
                    for (o, &a) in row.iter_mut().zip(acc.iter()) {
                        *o = ((a + n / 2) / n) as u8;
                    }
                }
            },
        );
    }
    RgbImage::from_raw(sw as u32, sh as u32, out).unwrap_or_else(|| img.clone())
}

/// `[r, g, b, x, y]` per pixel, colour in `[0, 1]`, position normalised by width / height.
fn rgbxy(img: &RgbImage) -> Vec<f32> {
    let (w, h) = (img.width() as usize, img.height() as usize);
    let raw = img.as_raw();
    let mut out = vec![0f32; w * h * 5];
    out.par_chunks_mut(w * 5).enumerate().for_each(|(y, row)| {
        let src = &raw[y * w * 3..(y + 1) * w * 3];
        let yn = (y as f32 + 0.5) / h as f32;
        for x in 0..w {
            let o = &mut row[x * 5..x * 5 + 5];
            o[0] = src[3 * x] as f32 / 255.0;
            o[1] = src[3 * x + 1] as f32 / 255.0;
            o[2] = src[3 * x + 2] as f32 / 255.0;
            o[3] = (x as f32 + 0.5) / w as f32;
            o[4] = yn;
        }
    });
    out
}

/// The rows of `data` (5 values per pixel) whose mask flag equals `want`.
fn subset(data: &[f32], mask: &[bool], want: bool) -> Vec<f32> {
    data.chunks_exact(5)
        .zip(mask)
        .filter(|(_, m)| **m == want)
        .flat_map(|(p, _)| p.iter().copied())
        .collect()
}

/// Normalised colour distances `Z = d / mean(d)` to the right and lower neighbours (`-1`
/// where there is no neighbour), floored at `z_min`.
fn colour_distances(img: &RgbImage, z_min: f64) -> (Vec<f32>, Vec<f32>) {
    let (w, h) = (img.width() as usize, img.height() as usize);
    let raw = img.as_raw();
    let mut right = vec![-1f32; w * h];
    let mut down = vec![-1f32; w * h];
    right
        .par_chunks_mut(w)
        .zip(down.par_chunks_mut(w))
        .enumerate()
        .for_each(|(y, (r, d))| {
            let row = &raw[y * w * 3..(y + 1) * w * 3];
            colour_distance_row(row, &row[3..], &mut r[..w - 1]);
            if y + 1 < h {
                colour_distance_row(row, &raw[(y + 1) * w * 3..(y + 2) * w * 3], d);
            }
        });
    let (sum, count) = right
        .iter()
        .chain(&down)
        .filter(|&&v| v >= 0.0)
        .fold((0f64, 0usize), |(s, c), &v| (s + v as f64, c + 1));
    let mean = if count > 0 && sum > 0.0 {
        sum / count as f64
    } else {
        1.0
    };
    let inv = (1.0 / mean) as f32;
    let zmin = z_min as f32;
    for v in right.iter_mut().chain(down.iter_mut()) {
        if *v >= 0.0 {
            *v = (*v * inv).max(zmin);
        }
    }
    (right, down)
}

dispatch_avx2! {
    /// `out[x] = |a[x] - b[x]|`, the Euclidean distance of the RGB pixels `x` of two
    /// interleaved rows, colour in `[0, 1]` (channels summed in order).
    fn colour_distance_row(a: &[u8], b: &[u8], out: &mut [f32]) => colour_distance_row_body
}

#[inline(always)]
fn colour_distance_row_body(a: &[u8], b: &[u8], out: &mut [f32]) {
    for ((o, p), q) in out.iter_mut().zip(a.chunks_exact(3)).zip(b.chunks_exact(3)) {
        let mut d = 0f32;
        for c in 0..3 {
            let v = (p[c] as f32 - q[c] as f32) / 255.0;
            d += v * v;
        }
        *o = d.sqrt();
    }
}

/// `k` such that the median pairwise weight is `ratio` times the median |unary|.
fn adaptive_k(unary: &[f32], z: &(Vec<f32>, Vec<f32>), ratio: f64) -> f64 {
    let mut u: Vec<f32> = unary.iter().map(|v| v.abs()).collect();
    let mu = quantile(&mut u, 0.5) as f64;
    let mut base: Vec<f32> =
        z.0.iter()
            .chain(&z.1)
            .filter(|&&v| v >= 0.0)
            .map(|&v| 1.0 / (v * (2.0 * v).exp()))
            .collect();
    let mb = quantile(&mut base, 0.5) as f64;
    if mb > 0.0 && mu > 0.0 {
        ratio * mu / mb
    } else {
        1.0
    }
}

/// The `q`-quantile (nearest rank) of `values` (reordered in place); 0 for no values.
fn quantile(values: &mut [f32], q: f64) -> f32 {
    if values.is_empty() {
        return 0.0;
    }
    let i = ((values.len() - 1) as f64 * q.clamp(0.0, 1.0)).round() as usize;
    let (_, v, _) = values.select_nth_unstable_by(i, f32::total_cmp);
    *v
}

/// Pixels whose score is in the top decile.
fn top_decile(scores: &[f32]) -> Vec<bool> {
    let mut s = scores.to_vec();
    let t = quantile(&mut s, 0.9);
    scores.iter().map(|&v| v >= t).collect()
}

/// Source index of output sample `i` of `out_n` for nearest-neighbour resampling from `n`
/// samples: the sample under the output sample's centre, `floor((i + 1/2) n / out_n)`,
/// clamped to `0..n`.
#[inline]
fn nearest_source(i: usize, n: usize, out_n: usize) -> usize {
    (((i as f64 + 0.5) * n as f64 / out_n as f64) as usize).min(n - 1)
}

/// Nearest-neighbour resampling of a mask. The source column of each output column is
/// computed once, and an output row whose source row is that of the row above is a copy of
/// it.
fn resample_mask(mask: &[bool], w: usize, h: usize, out_w: usize, out_h: usize) -> Vec<bool> {
    let columns: Vec<usize> = (0..out_w).map(|x| nearest_source(x, w, out_w)).collect();
    let mut out = Vec::with_capacity(out_w * out_h);
    let mut previous = None;
    for y in 0..out_h {
        let sy = nearest_source(y, h, out_h);
        if previous == Some(sy) {
            out.extend_from_within((y - 1) * out_w..y * out_w);
        } else {
            let row = &mask[sy * w..(sy + 1) * w];
            out.extend(columns.iter().map(|&sx| row[sx]));
        }
        previous = Some(sy);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn free_space_boundary_per_column() {
        // 3 columns, 4 rows: column 0 floor in rows 2..4, column 1 none at the bottom,
        // column 2 all floor.
        #[rustfmt::skip]
        let m = [
            false, false, true,
            true,  false, true,
            true,  true,  true,
            true,  false, true,
        ];
        assert_eq!(free_space_rows(&m, 3, 4), vec![1, 4, 0]);
    }

    #[test]
    fn quantiles_and_top_decile() {
        let mut v: Vec<f32> = (0..101).map(|i| i as f32).collect();
        assert_eq!(quantile(&mut v, 0.1), 10.0);
        assert_eq!(quantile(&mut v, 0.5), 50.0);
        let s: Vec<f32> = (0..100).map(|i| i as f32).collect();
        let top = top_decile(&s);
        assert_eq!(top.iter().filter(|&&t| t).count(), 11); // values 89..=99 (nearest rank)
        assert!(top[99] && !top[50]);
    }

    fn synthetic_frame(k: u32, w: u32, h: u32) -> (RgbImage, Vec<bool>) {
        // Wall (vertical stripes, warm colours) above a row that moves with k; floor (grey
        // with mild texture) below.
        let horizon = h / 2 + (k % 3) * h / 20;
        let img = RgbImage::from_fn(w, h, |x, y| {
            if y < horizon {
                let v: u8 = if (x / 10 + k).is_multiple_of(2) {
                    210
                } else {
                    150
                };
                image::Rgb([v, v - 40, 70])
            } else {
                let t = ((x * 7 + y * 13 + k) % 9) as u8;
                image::Rgb([100 + t, 104 + t, 112 + t])
            }
        });
        let truth = (0..w * h).map(|i| i / w >= horizon).collect();
        (img, truth)
    }

    #[test]
    fn whole_pipeline_finds_the_floor_of_synthetic_frames() {
        let params = PipelineParams {
            working_size: [200, 150],
            ..PipelineParams::default()
        };
        let mut set = crate::training::TrainingSet::default();
        for k in 0..6 {
            let (img, truth) = synthetic_frame(k, 200, 150);
            let floor = image::GrayImage::from_fn(200, 150, |x, y| {
                image::Luma([if truth[(y * 200 + x) as usize] {
                    255
                } else {
                    0
                }])
            });
            set.extend(crate::training::image_samples(&img, &floor, &params).unwrap());
        }
        let models =
            crate::training::train(&set, &crate::training::TrainParams::default(), vec![]).unwrap();
        for unary in [UnaryModel::GroundOnly, UnaryModel::LikelihoodRatio] {
            let mut p = params.clone();
            p.cut.unary = unary;
            let mut seg = Segmenter::new(models.clone(), p).unwrap();
            // A frame not trained on, at twice the working size (resized in and out).
            let (img, truth) = synthetic_frame(7, 400, 300);
            let out = seg.segment(&img).unwrap();
            assert_eq!(out.mask.len(), 400 * 300);
            let s = crate::metrics::score_masks(&out.mask, &truth, 400, 300, 2);
            assert!(s.iou > 0.95, "{unary:?}: {s:?}, rounds {:?}", out.rounds);
            assert_eq!(out.rounds.len(), 2);
            assert_eq!(out.timings.cut_ms.len(), 2);
            // Free space: every column is floor from the horizon (row 165 at this size) down.
            let median = {
                let mut f = out.free_space_rows.clone();
                f.sort();
                f[200]
            };
            assert!((median as i32 - 165).abs() <= 3, "{median}");
            // The next frame through the same segmenter (its cut graph reused) gives exactly
            // what a fresh segmenter gives.
            let (next, _) = synthetic_frame(8, 400, 300);
            let reused = seg.segment(&next).unwrap();
            let fresh = Segmenter::new(models.clone(), seg.params().clone())
                .unwrap()
                .segment(&next)
                .unwrap();
            assert_eq!(reused.mask, fresh.mask);
            assert_eq!(reused.cut_masks, fresh.cut_masks);
            assert_eq!(reused.rounds, fresh.rounds);
        }
        // The per-frame threshold: Otsu's split of this frame's fused scores, kept within the
        // shift of the fusion's threshold, and the generic mask is the fused score above it.
        let fixed = Segmenter::new(models.clone(), params.clone()).unwrap();
        let fusion_threshold = fixed.fusion().threshold;
        let rule = ThresholdRule::Otsu { max_shift: 0.15 };
        let mut seg = Segmenter::new(
            models,
            PipelineParams {
                threshold_rule: rule,
                ..params
            },
        )
        .unwrap();
        let (img, _) = synthetic_frame(7, 200, 150);
        let out = seg.segment(&img).unwrap();
        assert_eq!(
            out.threshold,
            rule.threshold(fusion_threshold, &out.fused, || out.superpixels.sizes())
        );
        assert!((out.threshold - fusion_threshold).abs() <= 0.15 + 1e-6);
        let expected: Vec<bool> = out
            .superpixels
            .labels()
            .iter()
            .map(|&l| out.fused[l as usize] > out.threshold)
            .collect();
        assert_eq!(out.generic_mask, expected);
    }

    #[test]
    fn colour_distances_of_known_pixels() {
        // 3x2 frame; right neighbours of (0, 0): distance sqrt(3) * 51 / 255, then 0; lower
        // neighbour of (2, 0): 255 / 255 in one channel. Mean over the 7 pairs normalises.
        let px = [
            [0u8, 0, 0],
            [51, 51, 51],
            [51, 51, 51],
            [0, 0, 0],
            [0, 0, 0],
            [51, 51, 51],
        ];
        let img = RgbImage::from_fn(3, 2, |x, y| image::Rgb(px[(y * 3 + x) as usize]));
        let mut img = img;
        img.put_pixel(2, 1, image::Rgb([51, 51, 51 + 204]));
        let (r, d) = colour_distances(&img, 0.0);
        let raw = [
            (3f32 * 0.04).sqrt(),       // (0,0)-(1,0)
            0.0,                        // (1,0)-(2,0)
            0.0,                        // (0,1)-(1,1)
            (2f32 * 0.04 + 1.0).sqrt(), // (1,1)-(2,1)
            0.0,                        // (0,0)-(0,1)
            (3f32 * 0.04).sqrt(),       // (1,0)-(1,1)
            0.8,                        // (2,0)-(2,1)
        ];
        let mean = raw.iter().map(|&v| v as f64).sum::<f64>() / 7.0;
        let z = |v: f32| v * (1.0 / mean) as f32;
        assert_eq!(
            r,
            vec![z(raw[0]), z(raw[1]), -1.0, z(raw[2]), z(raw[3]), -1.0]
        );
        assert_eq!(d, vec![z(raw[4]), z(raw[5]), z(raw[6]), -1.0, -1.0, -1.0]);
    }

    #[test]
    fn average_down_drops_partial_blocks_and_handles_short_sides() {
        // 5x3 frame, factor 2: blocks (0..2, 0..2) and (2..4, 0..2); column 4 and row 2 dropped.
        let img = RgbImage::from_fn(5, 3, |x, y| image::Rgb([(10 * x + y) as u8, 7, 200]));
        let d = average_down(&img, 2);
        assert_eq!(d.dimensions(), (2, 1));
        // (0 + 10 + 1 + 11) / 4 = 5.5 -> 6; (20 + 30 + 21 + 31) / 4 = 25.5 -> 26.
        assert_eq!(d.get_pixel(0, 0).0, [6, 7, 200]);
        assert_eq!(d.get_pixel(1, 0).0, [26, 7, 200]);
        // Factor 3 (9 pixels per block, a division rather than a shift): 0..=8 -> 4, 9..=17 -> 13.
        let img = RgbImage::from_fn(6, 3, |x, y| {
            let v = (y * 3 + x % 3 + 9 * (x / 3)) as u8;
            image::Rgb([v, 0, 1])
        });
        let d = average_down(&img, 3);
        assert_eq!(d.dimensions(), (2, 1));
        assert_eq!(d.get_pixel(0, 0).0, [4, 0, 1]);
        assert_eq!(d.get_pixel(1, 0).0, [13, 0, 1]);
        // A 1-pixel-high frame: the block repeats the row.
        let img = RgbImage::from_fn(4, 1, |x, _| image::Rgb([x as u8 * 4, 0, 0]));
        let d = average_down(&img, 2);
        assert_eq!(d.dimensions(), (2, 1));
        assert_eq!(d.get_pixel(0, 0).0, [2, 0, 0]);
        assert_eq!(d.get_pixel(1, 0).0, [10, 0, 0]);
    }

    #[test]
    fn average_down_of_known_blocks() {
        // 4x2 frame: left block grey levels 0, 10, 20, 31 -> 15.25 -> 15; right block 100.
        let vals = [0u8, 10, 100, 100, 20, 31, 100, 100];
        let img = RgbImage::from_fn(4, 2, |x, y| {
            let v = vals[(y * 4 + x) as usize];
            image::Rgb([v, v, 255 - v])
        });
        let d = average_down(&img, 2);
        assert_eq!(d.dimensions(), (2, 1));
        assert_eq!(d.get_pixel(0, 0).0, [15, 15, 240]);
        assert_eq!(d.get_pixel(1, 0).0, [100, 100, 155]);
    }

    #[test]
    fn resampling_picks_the_sample_under_each_output_centre() {
        for (w, h, ow, oh) in [(7, 5, 16, 11), (16, 11, 7, 5), (320, 240, 640, 480)] {
            let m: Vec<bool> = (0..w * h).map(|i| (i * 7919) % 3 == 0).collect();
            let r = resample_mask(&m, w, h, ow, oh);
            for y in 0..oh {
                let sy = ((y as f64 + 0.5) * h as f64 / oh as f64) as usize;
                for x in 0..ow {
                    let sx = ((x as f64 + 0.5) * w as f64 / ow as f64) as usize;
                    assert_eq!(r[y * ow + x], m[sy.min(h - 1) * w + sx.min(w - 1)]);
                }
            }
        }
    }

    #[test]
    fn resampling_keeps_blocks() {
        let m = vec![true, false, false, true];
        let r = resample_mask(&m, 2, 2, 4, 4);
        assert!(r[0]);
        assert!(!r[3]);
        assert!(r[15]);
        assert!(!r[12]);
    }
}
