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
use crate::evidence::FloorEvidence;
use crate::feature_set::FrameFeatures;
use crate::geometry::{cue_from_edges, frame_edges};
use crate::hough::HoughWorkspace;
use crate::models::{Models, position_cue};
use crate::room_colours::ColourPrior;
use crate::superpixels::slic;
use groundnav_core::Deadline;
use groundnav_learn::Gmm;
use groundnav_maxflow::{GridGraph, Quantizer};
use image::RgbImage;
use rayon::prelude::*;
use std::time::Instant;

mod cut_data;
mod output;
mod params;

use cut_data::{
    adaptive_k, average_down, colour_distances, quantile, resample_mask, rgbxy, subset, top_decile,
};
pub use output::{CutRound, Segmentation, StageTimings, free_space_rows};
pub use params::{CutParams, FusionParams, FusionSource, PipelineParams, UnaryModel};

fn ms(t: Instant) -> f64 {
    t.elapsed().as_secs_f64() * 1e3
}

/// Runs the pipeline; keeps reusable buffers (Hough workspace, cut graph) between frames.
pub struct Segmenter {
    models: Models,
    params: PipelineParams,
    hough: HoughWorkspace,
    graph: Option<GridGraph<i32>>,
    /// The deadline of the frame being segmented ([`Segmenter::segment_within`]).
    deadline: Deadline,
    /// The room's learnt colours for the frame being segmented
    /// ([`Segmenter::segment_in_room`]; `None`: the frame's own mixtures alone).
    room: Option<ColourPrior>,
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
        params.evidence.validate()?;
        Ok(Self {
            models,
            params,
            hough: HoughWorkspace::default(),
            graph: None,
            deadline: Deadline::NEVER,
            room: None,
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

    /// Wa and Wb of every superpixel, from features of the models' feature set (an error
    /// for another set).
    pub fn appearance_cues(&self, features: &FrameFeatures) -> Result<(Vec<f32>, Vec<f32>)> {
        if features.set != self.models.feature_set {
            return Err(SegmentError::Model(format!(
                "features of set {:?} for a model of set {:?}",
                features.set, self.models.feature_set
            )));
        }
        let wa = self
            .models
            .svm
            .predict_proba_batch(&features.rows)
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
                    &features.base.position_points(l),
                )
            })
            .collect();
        Ok((wa, wb))
    }

    /// Segments one frame of any size.
    pub fn segment(&mut self, frame: &RgbImage) -> Result<Segmentation> {
        self.segment_within(frame, Deadline::NEVER)
    }

    /// Segments one frame, giving up with [`SegmentError::DeadlinePassed`] once `deadline`
    /// has passed: polled after the superpixels and after the features, and before each round
    /// of mixture fit and cut.
    pub fn segment_within(&mut self, frame: &RgbImage, deadline: Deadline) -> Result<Segmentation> {
        self.segment_with(frame, deadline, None, None)
    }

    /// Segments one frame with floor evidence from outside the appearance models (the plane
    /// cue of two frames; [`crate::evidence`] says how it is fused), within `deadline` as
    /// [`Segmenter::segment_within`]. `None` is exactly [`Segmenter::segment_within`].
    pub fn segment_with_evidence(
        &mut self,
        frame: &RgbImage,
        evidence: Option<&FloorEvidence>,
        deadline: Deadline,
    ) -> Result<Segmentation> {
        self.segment_with(frame, deadline, evidence, None)
    }

    /// [`Segmenter::segment_within`] with the room's learnt colours blended into every cut
    /// round's unary term: `u = (1 - w) u_frame + w u_room(c)` ([`crate::room_colours`]).
    /// With `room` `None` it is exactly [`Segmenter::segment_within`].
    pub fn segment_in_room(
        &mut self,
        frame: &RgbImage,
        deadline: Deadline,
        room: Option<&ColourPrior>,
    ) -> Result<Segmentation> {
        self.segment_with(frame, deadline, None, room)
    }

    /// Segments one frame with both: the plane cue's `evidence` fused as in
    /// [`Segmenter::segment_with_evidence`] and the `room`'s learnt colours blended as in
    /// [`Segmenter::segment_in_room`] (the room's blend first, then the evidence's bias on
    /// the cut's unary). Both `None` is exactly [`Segmenter::segment_within`].
    pub fn segment_with(
        &mut self,
        frame: &RgbImage,
        deadline: Deadline,
        evidence: Option<&FloorEvidence>,
        room: Option<&ColourPrior>,
    ) -> Result<Segmentation> {
        self.room = room.cloned();
        let result = self.segment_frame(frame, evidence, deadline);
        self.room = None;
        result
    }

    /// The segmentation of one frame (the prior in `self.room`, if any, blended in).
    fn segment_frame(
        &mut self,
        frame: &RgbImage,
        evidence: Option<&FloorEvidence>,
        deadline: Deadline,
    ) -> Result<Segmentation> {
        self.deadline = deadline;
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
        self.check_deadline("features")?;

        let t = Instant::now();
        let features = self.models.feature_set.compute(img, &sp)?;
        timings.features_ms = ms(t);
        self.check_deadline("cues")?;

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
        let mut fused: Vec<f32> = (0..sp.count())
            .map(|l| f.a * wa[l] + f.b * wb[l] + f.c * geometry.wc[l])
            .collect();
        if let Some(e) = evidence {
            e.fuse(&mut fused, &sp, &self.params.evidence);
        }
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
        // A gain of 0 (the default) biases nothing: no bias plane to make and add.
        let gain = self.params.evidence.unary_gain;
        let bias = |w: usize, h: usize| {
            evidence
                .filter(|_| gain > 0.0)
                .map(|e| e.unary_bias(w, h, &self.params.evidence))
        };
        let (cut_masks, rounds) = if f == 1 {
            let bias = bias(ww as usize, wh as usize);
            self.refine(img, &generic_mask, bias.as_deref(), &mut timings)?
        } else {
            let (w, h) = (ww as usize, wh as usize);
            let (sw, sh) = (w / f, h / f);
            let small = average_down(img, f);
            let seed: Vec<bool> = (0..sw * sh)
                .map(|i| generic_mask[(i / sw) * f * w + (i % sw) * f])
                .collect();
            let bias = bias(sw, sh);
            let (masks, rounds) = self.refine(&small, &seed, bias.as_deref(), &mut timings)?;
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

    /// [`SegmentError::DeadlinePassed`] before `stage` when the frame's deadline has passed.
    fn check_deadline(&self, stage: &'static str) -> Result<()> {
        if self.deadline.passed() {
            Err(SegmentError::DeadlinePassed { stage })
        } else {
            Ok(())
        }
    }

    /// The GMM + cut rounds, starting from `seed_mask`; `bias` (per pixel of `img`) is added
    /// to the unary of every round.
    fn refine(
        &mut self,
        img: &RgbImage,
        seed_mask: &[bool],
        bias: Option<&[f32]>,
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
        if let Some(room) = &self.room {
            room.correct_seed(&mut mask, img.as_raw());
        }
        let mut masks = Vec::new();
        let mut rounds = Vec::new();
        let mut warm: Option<Gmm> = None;
        let mut unary = vec![0f32; n];
        // `(k, right, down)`: the quantised pairwise weights of the last round.
        let mut edge_weights: Option<(f64, Vec<i32>, Vec<i32>)> = None;
        for round in 0..cp.iterations {
            if let Err(e) = self.check_deadline("cut") {
                self.graph = Some(graph);
                return Err(e);
            }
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
            if let Some(room) = &self.room {
                blend_room(&mut unary, img, room);
            }
            if let Some(bias) = bias {
                unary
                    .iter_mut()
                    .zip(bias)
                    .for_each(|(u, b)| *u = (*u + b).clamp(-50.0, 50.0));
            }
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

/// `u = (1 - w) u + w r(c)` per pixel of `img` (the cut's resolution), `r` the room's learnt
/// log ratio at the pixel's colour and `w` its weight.
fn blend_room(unary: &mut [f32], img: &RgbImage, room: &ColourPrior) {
    let w = room.weight();
    unary
        .par_iter_mut()
        .zip(img.as_raw().par_chunks_exact(3))
        .for_each(|(u, p)| *u = (1.0 - w) * *u + w * room.log_ratio([p[0], p[1], p[2]]));
}

#[cfg(test)]
mod tests;
