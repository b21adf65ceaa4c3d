//! Building the training set from DATASET.md scenes and training the models.
//!
//! Each scene's `frame0.png` is resized to the pipeline's working size (as at run time),
//! cut into superpixels and described by the features of the chosen [`FeatureSet`] (the
//! report's 41 by default); a superpixel is labelled floor
//! when more than half of its pixels are floor in `floor0.png` (resized with nearest
//! neighbour). The calibrated SVM is trained on all superpixels; the KDE on the four
//! position points (mean, 10th, 50th, 90th percentile) of every floor superpixel.

use crate::error::{Result, SegmentError};
use crate::feature_set::FeatureSet;
use crate::fusion::{FUSION_FOLDS, FusionSamples, LearnedFusion, search};
use crate::geometry::geometry_cue;
use crate::hough::HoughWorkspace;
use crate::labelme;
use crate::models::{MODEL_FORMAT_VERSION, Models, TrainingMetadata, position_cue};
use crate::pipeline::PipelineParams;
use crate::superpixels::{Superpixels, slic};
use groundnav_core::dataset::Dataset;
use groundnav_core::image_io::DecodeLimits;
use groundnav_learn::{CalibratedSvm, CalibratedSvmParams, Kde2d, KdeParams};
use image::{GrayImage, RgbImage};
use rayon::prelude::*;
use std::path::Path;

/// Superpixel features with labels, accumulated over images.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TrainingSet {
    /// The features the rows hold.
    pub feature_set: FeatureSet,
    /// Row-major features, [`FeatureSet::count`] of `feature_set` per superpixel.
    pub rows: Vec<f32>,
    /// `true` = floor.
    pub labels: Vec<bool>,
    /// Position points of the floor superpixels (normalised `[x, y]`).
    pub floor_positions: Vec<[f64; 2]>,
    /// Position points of all superpixels (4 per superpixel, in superpixel order).
    pub all_positions: Vec<[f64; 2]>,
    /// Geometry cue Wc of each superpixel (needs no training; used to learn the fusion).
    pub wc: Vec<f32>,
    /// Pixels of each superpixel (working size).
    pub sizes: Vec<u32>,
    /// Floor pixels of each superpixel (working size).
    pub floor_pixels: Vec<u32>,
    /// Image index (from 0, in the order added) of each superpixel.
    pub image_of: Vec<u32>,
    /// Number of images added.
    pub images: usize,
}

impl TrainingSet {
    /// Number of superpixels.
    pub fn len(&self) -> usize {
        self.labels.len()
    }
    /// `true` when empty.
    pub fn is_empty(&self) -> bool {
        self.labels.is_empty()
    }
    /// Appends another set; an error when it holds another feature set (an empty set takes
    /// the other's).
    pub fn extend(&mut self, other: TrainingSet) -> Result<()> {
        if self.is_empty() && self.images == 0 {
            self.feature_set = other.feature_set;
        } else if other.feature_set != self.feature_set && !other.is_empty() {
            return Err(SegmentError::Dataset(format!(
                "cannot join samples of feature sets {:?} and {:?}",
                self.feature_set, other.feature_set
            )));
        }
        let offset = self.images as u32;
        self.image_of
            .extend(other.image_of.iter().map(|&i| i + offset));
        self.wc.extend(other.wc);
        self.sizes.extend(other.sizes);
        self.floor_pixels.extend(other.floor_pixels);
        self.rows.extend(other.rows);
        self.labels.extend(other.labels);
        self.floor_positions.extend(other.floor_positions);
        self.all_positions.extend(other.all_positions);
        self.images += other.images;
        Ok(())
    }

    /// Features per superpixel.
    pub fn dim(&self) -> usize {
        self.feature_set.count()
    }
}

/// Floor label of every superpixel: more than half of its pixels set (> 127) in `floor`.
pub fn superpixel_labels(sp: &Superpixels, floor: &GrayImage) -> Result<Vec<bool>> {
    let hits = floor_counts(sp, floor)?;
    Ok(hits
        .iter()
        .zip(sp.sizes())
        .map(|(&h, s)| 2 * h > s)
        .collect())
}

/// Number of floor pixels (> 127 in `floor`) of every superpixel.
pub fn floor_counts(sp: &Superpixels, floor: &GrayImage) -> Result<Vec<u32>> {
    if floor.dimensions() != (sp.width(), sp.height()) {
        return Err(SegmentError::SizeMismatch {
            what: "floor mask",
            got_width: floor.width(),
            got_height: floor.height(),
            want_width: sp.width(),
            want_height: sp.height(),
        });
    }
    let mut hits = vec![0u32; sp.count()];
    for (&l, &v) in sp.labels().iter().zip(floor.as_raw()) {
        hits[l as usize] += u32::from(v > 127);
    }
    Ok(hits)
}

/// The training samples of one image with its floor mask (any size; both are resized to
/// the working size of `params`), described by `feature_set`.
pub fn image_samples(
    frame: &RgbImage,
    floor: &GrayImage,
    params: &PipelineParams,
    feature_set: FeatureSet,
) -> Result<TrainingSet> {
    let [ww, wh] = params.working_size;
    let frame = if frame.dimensions() == (ww, wh) {
        frame.clone()
    } else {
        image::imageops::resize(frame, ww, wh, image::imageops::FilterType::Triangle)
    };
    let floor = if floor.dimensions() == (ww, wh) {
        floor.clone()
    } else {
        image::imageops::resize(floor, ww, wh, image::imageops::FilterType::Nearest)
    };
    let sp = slic(&frame, &params.slic)?;
    let features = feature_set.compute(&frame, &sp)?;
    let floor_pixels = floor_counts(&sp, &floor)?;
    let labels: Vec<bool> = floor_pixels
        .iter()
        .zip(sp.sizes())
        .map(|(&h, s)| 2 * h > s)
        .collect();
    let geometry = geometry_cue(
        &frame,
        &sp,
        &params.geometry,
        &mut HoughWorkspace::default(),
    )?;
    let mut set = TrainingSet {
        feature_set,
        images: 1,
        wc: geometry.wc,
        sizes: sp.sizes(),
        floor_pixels,
        image_of: vec![0; sp.count()],
        ..TrainingSet::default()
    };
    for (l, &label) in labels.iter().enumerate() {
        set.rows.extend_from_slice(features.row(l));
        set.labels.push(label);
        for p in features.base.position_points(l) {
            let p = [p[0] as f64, p[1] as f64];
            set.all_positions.push(p);
            if label {
                set.floor_positions.push(p);
            }
        }
    }
    Ok(set)
}

/// The training samples of every scene of a DATASET.md folder that has `frame0.png` and
/// `floor0.png` (scenes are processed in parallel; the set keeps scene order). `progress`
/// is called once per finished scene.
pub fn dataset_samples(
    dir: &Path,
    params: &PipelineParams,
    feature_set: FeatureSet,
    progress: &(dyn Fn() + Sync),
) -> Result<TrainingSet> {
    let ds = Dataset::open(dir).map_err(|e| SegmentError::Dataset(e.to_string()))?;
    let parts: Vec<Result<TrainingSet>> = ds
        .scenes()
        .par_iter()
        .map(|scene| {
            let frame = scene
                .frame0()
                .map_err(|e| SegmentError::Dataset(e.to_string()))?;
            let floor = scene
                .floor0()
                .map_err(|e| SegmentError::Dataset(e.to_string()))?;
            let s = image_samples(&frame, &floor, params, feature_set);
            progress();
            s
        })
        .collect();
    let mut set = TrainingSet {
        feature_set,
        ..TrainingSet::default()
    };
    for p in parts {
        set.extend(p?)?;
    }
    Ok(set)
}

/// The training samples of every LabelMe JSON file (`*.json`, sorted by name) of a folder
/// (see [`crate::labelme`] for how the floor mask is made; images are decoded within
/// [`DecodeLimits::default`]). Files are processed in parallel; the set keeps file order.
/// An error names the file. `progress` is called once per finished file.
pub fn labelme_samples(
    dir: &Path,
    params: &PipelineParams,
    feature_set: FeatureSet,
    progress: &(dyn Fn() + Sync),
) -> Result<TrainingSet> {
    let files = labelme::json_files(dir)
        .map_err(|e| SegmentError::Dataset(format!("cannot list {}: {e}", dir.display())))?;
    if files.is_empty() {
        return Err(SegmentError::Dataset(format!(
            "{} has no LabelMe *.json files",
            dir.display()
        )));
    }
    let limits = DecodeLimits::default();
    let parts: Vec<Result<TrainingSet>> = files
        .par_iter()
        .map(|json| {
            let img = labelme::load(json, &limits)
                .map_err(|e| SegmentError::Dataset(format!("LabelMe {e}")))?;
            let s = image_samples(&img.frame, &img.floor, params, feature_set)
                .map_err(|e| SegmentError::Dataset(format!("LabelMe {}: {e}", json.display())));
            progress();
            s
        })
        .collect();
    let mut set = TrainingSet {
        feature_set,
        ..TrainingSet::default()
    };
    for p in parts {
        set.extend(p?)?;
    }
    Ok(set)
}

/// Training parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct TrainParams {
    /// Calibrated SVM (3 folds by default).
    pub svm: CalibratedSvmParams,
    /// KDE bandwidth selection.
    pub kde: KdeParams,
    /// Nodes per side of the KDE density table.
    pub table_nodes: usize,
}

impl Default for TrainParams {
    /// 3-fold calibrated SVM; KDE bandwidth cross-validated over 0.01 .. 0.16 (the default
    /// grid without the candidates below the report's 0.01: SLIC's regular initial grid puts
    /// superpixels of different frames at nearly the same positions, and those near-duplicate
    /// points make the likelihood favour a degenerate, spiky bandwidth); 129 x 129 table.
    fn default() -> Self {
        let candidates: Vec<f64> = groundnav_learn::default_bandwidth_grid()
            .into_iter()
            .filter(|&h| h >= 0.01 - 1e-12)
            .collect();
        Self {
            svm: CalibratedSvmParams::default(),
            kde: KdeParams {
                bandwidth: groundnav_learn::Bandwidth::CrossValidated {
                    candidates,
                    folds: 5,
                    max_queries_per_fold: 1000,
                },
                ..KdeParams::default()
            },
            table_nodes: 129,
        }
    }
}

/// The three trained cues of a training set: the calibrated SVM, the floor-position KDE
/// (with its bandwidth selection), and the density tables of the floor and all positions.
struct Cues {
    svm: CalibratedSvm,
    kde: Kde2d,
    table: groundnav_learn::DensityTable,
    table_all: groundnav_learn::DensityTable,
    prior: f64,
}

/// Trains the cues on superpixel rows and their position points (4 per superpixel); the
/// KDE bandwidth is cross-validated unless `bandwidth` fixes it.
fn fit_cues(
    rows: &[f32],
    dim: usize,
    labels: &[bool],
    positions: &[[f64; 2]],
    params: &TrainParams,
    bandwidth: Option<f64>,
) -> Result<Cues> {
    let svm = CalibratedSvm::train(rows, dim, labels, &params.svm)
        .map_err(|e| SegmentError::Model(format!("SVM training: {e}")))?;
    let floor_positions: Vec<[f64; 2]> = positions
        .chunks_exact(4)
        .zip(labels)
        .filter(|(_, l)| **l)
        .flat_map(|(p, _)| p.iter().copied())
        .collect();
    let kde_params = match bandwidth {
        Some(h) => KdeParams {
            bandwidth: groundnav_learn::Bandwidth::Fixed(h),
            ..params.kde.clone()
        },
        None => params.kde.clone(),
    };
    let kde = Kde2d::fit(&floor_positions, &kde_params)
        .map_err(|e| SegmentError::Model(format!("KDE fit: {e}")))?;
    let table = kde
        .table(params.table_nodes)
        .map_err(|e| SegmentError::Model(format!("KDE table: {e}")))?;
    let table_all = Kde2d::fit(
        positions,
        &KdeParams {
            bandwidth: groundnav_learn::Bandwidth::Fixed(kde.bandwidth()),
            ..params.kde.clone()
        },
    )
    .and_then(|k| k.table(params.table_nodes))
    .map_err(|e| SegmentError::Model(format!("KDE of all positions: {e}")))?;
    Ok(Cues {
        svm,
        kde,
        table,
        table_all,
        prior: floor_positions.len() as f64 / positions.len().max(1) as f64,
    })
}

/// Learns the fusion weights by image-fold cross-validation (see [`crate::fusion`]), with the
/// KDE bandwidth fixed at `bandwidth`. `None` when there are fewer than [`FUSION_FOLDS`]
/// images or a fold's training part has fewer than 3 superpixels of a class.
pub fn learn_fusion(
    set: &TrainingSet,
    params: &TrainParams,
    bandwidth: f64,
) -> Result<Option<LearnedFusion>> {
    let n = set.len();
    let d = set.dim();
    if set.images < FUSION_FOLDS || set.wc.len() != n || set.image_of.len() != n {
        return Ok(None);
    }
    let mut samples = FusionSamples {
        wa: vec![0.0; n],
        wb: vec![0.0; n],
        wc: set.wc.clone(),
        size: set.sizes.clone(),
        floor: set.floor_pixels.clone(),
        image: set.image_of.clone(),
    };
    for fold in 0..FUSION_FOLDS {
        let held = |i: usize| set.image_of[i] as usize % FUSION_FOLDS == fold;
        let (mut rows, mut labels, mut positions) = (Vec::new(), Vec::new(), Vec::new());
        for i in (0..n).filter(|&i| !held(i)) {
            rows.extend_from_slice(&set.rows[i * d..(i + 1) * d]);
            labels.push(set.labels[i]);
            positions.extend_from_slice(&set.all_positions[4 * i..4 * i + 4]);
        }
        let floor = labels.iter().filter(|&&l| l).count();
        if floor < 3 || labels.len() - floor < 3 {
            return Ok(None);
        }
        let cues = fit_cues(&rows, d, &labels, &positions, params, Some(bandwidth))?;
        let held_idx: Vec<usize> = (0..n).filter(|&i| held(i)).collect();
        let held_rows: Vec<f32> = held_idx
            .iter()
            .flat_map(|&i| set.rows[i * d..(i + 1) * d].iter().copied())
            .collect();
        let wa = cues
            .svm
            .predict_proba_batch(&held_rows)
            .map_err(|e| SegmentError::Model(format!("SVM: {e}")))?;
        for (&i, p) in held_idx.iter().zip(wa) {
            samples.wa[i] = p as f32;
            let pts = &set.all_positions[4 * i..4 * i + 4];
            let pts = [0, 1, 2, 3].map(|k| [pts[k][0] as f32, pts[k][1] as f32]);
            samples.wb[i] = position_cue(&cues.table, &cues.table_all, cues.prior, &pts);
        }
    }
    let (weights, cv_mean_iou) = search(&samples);
    let faithful = crate::pipeline::FusionParams::default();
    let wa_only = crate::pipeline::FusionParams {
        a: 1.0,
        b: 0.0,
        c: 0.0,
        threshold: 0.5,
    };
    Ok(Some(LearnedFusion {
        weights,
        folds: FUSION_FOLDS,
        cv_mean_iou,
        cv_mean_iou_faithful: samples.score(&faithful),
        cv_mean_iou_wa: samples.score(&wa_only),
    }))
}

/// Trains the SVM (with calibration) and the KDE on `set`, and learns the fusion weights
/// (see [`learn_fusion`]).
pub fn train(set: &TrainingSet, params: &TrainParams, datasets: Vec<String>) -> Result<Models> {
    if set.is_empty() {
        return Err(SegmentError::Dataset("no training superpixels".into()));
    }
    let cues = fit_cues(
        &set.rows,
        set.dim(),
        &set.labels,
        &set.all_positions,
        params,
        None,
    )?;
    let fusion = learn_fusion(set, params, cues.kde.bandwidth())?;
    let Cues {
        svm,
        kde,
        table,
        table_all,
        prior,
    } = cues;
    let cv = svm.cross_validation().clone();
    let floor = set.labels.iter().filter(|&&l| l).count();
    Ok(Models {
        format_version: MODEL_FORMAT_VERSION,
        feature_set: set.feature_set,
        feature_names: set
            .feature_set
            .names()
            .iter()
            .map(|s| s.to_string())
            .collect(),
        svm,
        kde: table,
        kde_all: table_all,
        floor_prior: prior,
        fusion,
        metadata: TrainingMetadata {
            datasets,
            images: set.images,
            superpixels: set.len(),
            floor_share: floor as f64 / set.len() as f64,
            seed: params.svm.svm.seed,
            cv_accuracy: cv.accuracy,
            cv_log_loss: cv.log_loss,
            kde_bandwidth: kde.bandwidth(),
            kde_points: set.floor_positions.len(),
            kde_selection: kde
                .selection()
                .iter()
                .map(|b| (b.bandwidth, b.mean_log_likelihood))
                .collect(),
            created_by: format!("groundnav-segment {}", env!("CARGO_PKG_VERSION")),
            svm_params: Some(params.svm.clone()),
        },
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use image::{Luma, Rgb};

    /// A 160x120 frame: a striped wall (stripes 8 px wide, shifted and tinted by `k`) over
    /// rows 0..60, a flat floor below, its grey shifted by `k`.
    fn striped_wall_frame(k: u32) -> RgbImage {
        RgbImage::from_fn(160, 120, |x, y| {
            if y < 60 {
                let v = if (x / 8 + k).is_multiple_of(2) {
                    200
                } else {
                    120
                };
                Rgb([v, v / 2 + 20 * k as u8, 60])
            } else {
                Rgb([90 + 5 * k as u8, 90, 95])
            }
        })
    }

    #[test]
    fn majority_labels() {
        // Two superpixels (left/right halves of 8x4); floor covers columns 0..=5: left
        // superpixel all floor, right one 2 of 4 columns = half, which is not a majority.
        let labels: Vec<u32> = (0..32).map(|i| u32::from(i % 8 >= 4)).collect();
        let sp = Superpixels::from_labels(8, 4, labels).unwrap();
        let floor = GrayImage::from_fn(8, 4, |x, _| Luma([if x <= 5 { 255 } else { 0 }]));
        assert_eq!(superpixel_labels(&sp, &floor).unwrap(), vec![true, false]);
        let floor = GrayImage::from_fn(8, 4, |x, _| Luma([if x <= 6 { 255 } else { 0 }]));
        assert_eq!(superpixel_labels(&sp, &floor).unwrap(), vec![true, true]);
    }

    #[test]
    fn trained_models_separate_a_synthetic_floor() {
        // Frames: top half striped wall (varying colour), bottom half flat grey floor.
        let params = PipelineParams {
            working_size: [160, 120],
            ..PipelineParams::default()
        };
        let mut set = TrainingSet::default();
        for k in 0..6u32 {
            let frame = striped_wall_frame(k);
            let floor = GrayImage::from_fn(160, 120, |_, y| Luma([if y >= 60 { 255 } else { 0 }]));
            set.extend(image_samples(&frame, &floor, &params, FeatureSet::Report).unwrap())
                .unwrap();
        }
        let models = train(&set, &TrainParams::default(), vec!["synthetic".into()]).unwrap();
        assert!(models.metadata.cv_accuracy > 0.95, "{:?}", models.metadata);
        // The KDE puts floor positions in the lower half: density higher at y = 0.8 than 0.2,
        // and the all-positions KDE covers both; the floor prior is the floor share (1/2).
        assert!(models.kde.density(0.5, 0.8) > 10.0 * models.kde.density(0.5, 0.2));
        assert!(models.kde_all.density(0.5, 0.2) > 0.3 * models.kde_all.density(0.5, 0.8));
        assert!(
            (models.floor_prior - 0.5).abs() < 0.1,
            "{}",
            models.floor_prior
        );
        // Round trip through JSON.
        let back = Models::from_json(&models.to_json().unwrap()).unwrap();
        assert_eq!(back, models);
    }

    #[test]
    fn invariant_models_record_their_set_and_segment_with_it() {
        // Striped wall over a flat floor, as above, with the invariant set.
        let params = PipelineParams {
            working_size: [160, 120],
            ..PipelineParams::default()
        };
        let frame = striped_wall_frame;
        let floor = GrayImage::from_fn(160, 120, |_, y| Luma([if y >= 60 { 255 } else { 0 }]));
        let mut set = TrainingSet::default();
        for k in 0..6u32 {
            set.extend(image_samples(&frame(k), &floor, &params, FeatureSet::Invariant).unwrap())
                .unwrap();
        }
        assert_eq!((set.feature_set, set.dim()), (FeatureSet::Invariant, 55));
        assert_eq!(set.rows.len(), 55 * set.len());
        // Samples of the other set do not join.
        let report = image_samples(&frame(0), &floor, &params, FeatureSet::Report).unwrap();
        assert!(set.extend(report).is_err());
        let models = train(&set, &TrainParams::default(), vec!["synthetic".into()]).unwrap();
        assert_eq!(models.feature_set, FeatureSet::Invariant);
        assert_eq!(models.feature_names.len(), 55);
        assert_eq!(models.svm.dim(), 55);
        let back = Models::from_json(&models.to_json().unwrap()).unwrap();
        assert_eq!(back, models);
        // The segmenter computes the 55 features the model needs: the floor comes out.
        let mut seg = crate::pipeline::Segmenter::new(models, params).unwrap();
        let out = seg.segment(&frame(7)).unwrap();
        let truth: Vec<bool> = (0..160 * 120).map(|i| i / 160 >= 60).collect();
        let iou = crate::metrics::score_masks(&out.mask, &truth, 160, 120, 2).iou;
        assert!(iou > 0.9, "{iou}");
    }
}
