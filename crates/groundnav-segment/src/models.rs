//! The trained models of the pipeline (calibrated SVM for Wa, position KDE table for Wb),
//! stored as one versioned JSON file with its training metadata.

use crate::error::{Result, SegmentError};
use crate::feature_set::FeatureSet;
use crate::fusion::LearnedFusion;
use groundnav_learn::{CalibratedSvm, DensityTable};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Version of the model file layout; files of another version are refused.
pub const MODEL_FORMAT_VERSION: u32 = 1;

/// P(floor | position) at normalised `(x, y)`: `prior * f_floor / f_all` clamped to
/// `[0, 1]`, or `prior` where `f_all` is below 1e-9 (see [`crate::pipeline`]).
pub fn floor_given_position(
    kde: &DensityTable,
    kde_all: &DensityTable,
    prior: f64,
    x: f64,
    y: f64,
) -> f64 {
    let all = kde_all.density(x, y);
    if all > 1e-9 {
        (prior * kde.density(x, y) / all).clamp(0.0, 1.0)
    } else {
        prior
    }
}

/// Wb of a superpixel: [`floor_given_position`] averaged over its four position points
/// (normalised `[x, y]`).
pub fn position_cue(
    kde: &DensityTable,
    kde_all: &DensityTable,
    prior: f64,
    points: &[[f32; 2]; 4],
) -> f32 {
    let p: f64 = points
        .iter()
        .map(|p| floor_given_position(kde, kde_all, prior, p[0] as f64, p[1] as f64))
        .sum::<f64>()
        / 4.0;
    p as f32
}

/// How a model file was made.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrainingMetadata {
    /// Dataset folders (or LabelMe folders) trained on.
    pub datasets: Vec<String>,
    /// Number of scenes / images used.
    pub images: usize,
    /// Number of superpixels (SVM samples).
    pub superpixels: usize,
    /// Share of superpixels labelled floor.
    pub floor_share: f64,
    /// Seed of the SVM folds / shuffling.
    pub seed: u64,
    /// Cross-validated accuracy of the calibrated SVM (held-out folds).
    pub cv_accuracy: f64,
    /// Cross-validated log-loss of the calibrated SVM.
    pub cv_log_loss: f64,
    /// KDE bandwidth (normalised image units) chosen by cross-validated likelihood.
    pub kde_bandwidth: f64,
    /// Number of floor KDE points (4 per floor superpixel).
    pub kde_points: usize,
    /// Cross-validated mean log-likelihood of each candidate bandwidth.
    pub kde_selection: Vec<(f64, f64)>,
    /// Free text: program and version that trained the model.
    pub created_by: String,
    /// The SVM's training parameters (C, epochs, feature map, folds, ...); absent in files
    /// written before they were recorded, which all used the defaults with the linear map.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub svm_params: Option<groundnav_learn::CalibratedSvmParams>,
}

/// Everything the pipeline needs from training.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Models {
    /// [`MODEL_FORMAT_VERSION`] at the time of writing.
    pub format_version: u32,
    /// The superpixel features the SVM was trained on (absent in files written before there
    /// was a choice: the report's 41).
    #[serde(default)]
    pub feature_set: FeatureSet,
    /// The feature names in order; must equal [`FeatureSet::names`] of `feature_set`.
    pub feature_names: Vec<String>,
    /// Calibrated SVM on the features of `feature_set`: Wa = P(floor | features).
    pub svm: CalibratedSvm,
    /// Density table of the floor-position KDE over `[0, 1]^2`.
    pub kde: DensityTable,
    /// Density table of the KDE of all superpixels' positions (same bandwidth), the
    /// denominator that turns the floor density into P(floor | position).
    pub kde_all: DensityTable,
    /// Share of training position points that belong to floor superpixels.
    pub floor_prior: f64,
    /// Fusion weights learned by cross-validation at training time (absent in files written
    /// before they existed; the pipeline then uses the report's fixed weights).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fusion: Option<LearnedFusion>,
    /// Training facts.
    pub metadata: TrainingMetadata,
}

impl Models {
    /// Checks version, feature layout and dimensions.
    pub fn validate(&self) -> Result<()> {
        if self.format_version != MODEL_FORMAT_VERSION {
            return Err(SegmentError::Model(format!(
                "model format version {} (this program reads version {MODEL_FORMAT_VERSION})",
                self.format_version
            )));
        }
        let names = self.feature_set.names();
        if self.feature_names.len() != names.len()
            || self.feature_names.iter().zip(&names).any(|(a, b)| a != b)
        {
            return Err(SegmentError::Model(format!(
                "the model's feature list is not that of its feature set {:?}",
                self.feature_set
            )));
        }
        let count = self.feature_set.count();
        if self.svm.dim() != count {
            return Err(SegmentError::Model(format!(
                "the SVM expects {} features, not the {count} of its feature set",
                self.svm.dim()
            )));
        }
        for t in [&self.kde, &self.kde_all] {
            if t.max_density().is_nan() || t.max_density() <= 0.0 {
                return Err(SegmentError::Model("a KDE table is empty".into()));
            }
        }
        if !(0.0..=1.0).contains(&self.floor_prior) {
            return Err(SegmentError::Model("floor prior outside [0, 1]".into()));
        }
        Ok(())
    }

    /// Parses and validates a model file's JSON text.
    pub fn from_json(text: &str) -> Result<Self> {
        let m: Models = serde_json::from_str(text)
            .map_err(|e| SegmentError::Model(format!("cannot parse model JSON: {e}")))?;
        m.validate()?;
        Ok(m)
    }

    /// The JSON text of the models (pretty-printed).
    pub fn to_json(&self) -> Result<String> {
        serde_json::to_string_pretty(self)
            .map_err(|e| SegmentError::Model(format!("cannot serialise models: {e}")))
    }

    /// Reads and validates a model file.
    pub fn load(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| SegmentError::Model(format!("cannot read {}: {e}", path.display())))?;
        Self::from_json(&text)
    }

    /// Writes the model file atomically: the JSON goes to a temporary file in the same
    /// folder, is flushed to disk, and is renamed over `path`, so a crash leaves either the
    /// old file or the new one, never a partial file.
    pub fn save(&self, path: &Path) -> Result<()> {
        use std::io::Write;
        let text = self.to_json()?;
        let fail = |what: &str, e: std::io::Error| {
            SegmentError::Model(format!("cannot write {} ({what}): {e}", path.display()))
        };
        let name = path
            .file_name()
            .ok_or_else(|| SegmentError::Model(format!("{} is not a file path", path.display())))?;
        let mut tmp_name = std::ffi::OsString::from(".");
        tmp_name.push(name);
        tmp_name.push(format!(".tmp-{}", std::process::id()));
        let tmp = path.with_file_name(tmp_name);
        let written = std::fs::File::create(&tmp)
            .and_then(|mut f| {
                f.write_all(text.as_bytes())?;
                f.sync_all()
            })
            .map_err(|e| fail("temporary file", e))
            .and_then(|_| std::fs::rename(&tmp, path).map_err(|e| fail("rename", e)));
        if written.is_err() {
            let _ = std::fs::remove_file(&tmp);
        }
        written
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const DEFAULT: &str = include_str!("../../../models/segment-models.json");

    #[test]
    fn a_file_without_a_feature_set_is_the_report_set_and_checks_its_layout() {
        // The default file predates the field.
        assert!(!DEFAULT.contains("\"feature_set\""));
        let models = Models::from_json(DEFAULT).unwrap();
        assert_eq!(models.feature_set, FeatureSet::Report);
        // Written again, it records the set, and reads back equal.
        let text = models.to_json().unwrap();
        assert!(text.contains("\"feature_set\": \"report\""));
        assert_eq!(Models::from_json(&text).unwrap(), models);
        // Claiming the invariant set with the 41 names or a 41-feature SVM is refused.
        let mut wrong = models.clone();
        wrong.feature_set = FeatureSet::Invariant;
        assert!(
            wrong
                .validate()
                .unwrap_err()
                .to_string()
                .contains("feature list")
        );
        wrong.feature_names = FeatureSet::Invariant
            .names()
            .iter()
            .map(|s| s.to_string())
            .collect();
        assert!(wrong.validate().unwrap_err().to_string().contains("55"));
    }

    #[test]
    fn report_models_give_bit_identical_cues_to_the_41_feature_rows() {
        // Wa as the code before feature sets computed it (the SVM on the 41 features' rows,
        // flattened) against the segmenter's cue from `FeatureSet::Report`, bit for bit.
        use crate::pipeline::{PipelineParams, Segmenter};
        use image::{Rgb, RgbImage};
        let models = Models::from_json(DEFAULT).unwrap();
        let img = RgbImage::from_fn(640, 480, |x, y| {
            if y > 240 {
                Rgb([120 + (x % 7) as u8, 110, 100 + (y % 5) as u8])
            } else {
                Rgb([(x / 3) as u8, 200 - (y / 3) as u8, ((x * y) % 251) as u8])
            }
        });
        let sp = crate::superpixels::slic(&img, &Default::default()).unwrap();
        let base = crate::features::compute_features(&img, &sp).unwrap();
        let flat: Vec<f32> = base.rows().iter().flatten().copied().collect();
        let before: Vec<u32> = models
            .svm
            .predict_proba_batch(&flat)
            .unwrap()
            .into_iter()
            .map(|p| (p as f32).to_bits())
            .collect();
        let seg = Segmenter::new(models.clone(), PipelineParams::default()).unwrap();
        let features = FeatureSet::Report.compute(&img, &sp).unwrap();
        let (wa, _) = seg.appearance_cues(&features).unwrap();
        assert_eq!(wa.iter().map(|v| v.to_bits()).collect::<Vec<_>>(), before);
        assert!(before.len() > 100);
        // Features of another set are refused rather than misread.
        let other = FeatureSet::Invariant.compute(&img, &sp).unwrap();
        assert!(seg.appearance_cues(&other).is_err());
    }

    #[test]
    fn save_replaces_the_file_whole_and_leaves_no_temporary_file() {
        let models =
            Models::from_json(include_str!("../../../models/segment-models.json")).unwrap();
        let dir = std::env::temp_dir().join(format!("models-save-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("segment-models.json");
        std::fs::write(&path, "not a model").unwrap();
        models.save(&path).unwrap();
        let mut changed = models.clone();
        changed.metadata.created_by = "second save".into();
        changed.save(&path).unwrap();
        assert_eq!(Models::load(&path).unwrap(), changed);
        let names: Vec<_> = std::fs::read_dir(&dir)
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(names, ["segment-models.json"]);
        // A folder that does not exist: an error naming the path, nothing written.
        let missing = dir.join("no/such/dir/m.json");
        let e = models.save(&missing).unwrap_err().to_string();
        assert!(e.contains("no/such/dir/m.json"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
