//! Which superpixel features the SVM sees: chosen at training time and recorded in the model
//! file ([`crate::Models::feature_set`]), so that segmenting computes what the model was
//! trained on.

use crate::error::Result;
use crate::features::{FEATURE_COUNT, FEATURE_NAMES, Features, compute_features};
use crate::invariant::{INVARIANT_COUNT, INVARIANT_NAMES, invariant_features};
use crate::superpixels::Superpixels;
use image::RgbImage;
use serde::{Deserialize, Serialize};

/// The feature set of a model. Model files written before it existed have no
/// `feature_set` field and mean [`FeatureSet::Report`].
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum FeatureSet {
    /// The report's 41 features ([`crate::features`]); the default.
    #[default]
    Report,
    /// The report's 41 followed by the 14 cast- and exposure-invariant features of
    /// [`crate::invariant`] (55 in all).
    Invariant,
}

impl FeatureSet {
    /// Number of features per superpixel.
    pub fn count(self) -> usize {
        match self {
            Self::Report => FEATURE_COUNT,
            Self::Invariant => FEATURE_COUNT + INVARIANT_COUNT,
        }
    }

    /// The feature names in order.
    pub fn names(self) -> Vec<&'static str> {
        let mut names = FEATURE_NAMES.to_vec();
        if self == Self::Invariant {
            names.extend(INVARIANT_NAMES);
        }
        names
    }

    /// The features of every superpixel of `image`: the report's 41 (which also carry the
    /// position points of the KDE cue) and the SVM's input rows of [`FeatureSet::count`]
    /// values each.
    pub fn compute(self, image: &RgbImage, superpixels: &Superpixels) -> Result<FrameFeatures> {
        let base = compute_features(image, superpixels)?;
        let rows = match self {
            Self::Report => base.rows().iter().flatten().copied().collect(),
            Self::Invariant => {
                let extra = invariant_features(image, superpixels)?;
                base.rows()
                    .iter()
                    .zip(&extra)
                    .flat_map(|(b, e)| b.iter().chain(e).copied())
                    .collect()
            }
        };
        Ok(FrameFeatures {
            set: self,
            base,
            rows,
        })
    }
}

/// The features of one frame's superpixels under a [`FeatureSet`].
#[derive(Debug, Clone, PartialEq)]
pub struct FrameFeatures {
    /// The set the rows follow.
    pub set: FeatureSet,
    /// The report's 41 features of every superpixel.
    pub base: Features,
    /// Row-major SVM input, [`FeatureSet::count`] values per superpixel.
    pub rows: Vec<f32>,
}

impl FrameFeatures {
    /// Number of superpixels.
    pub fn len(&self) -> usize {
        self.base.len()
    }
    /// `true` when there are no superpixels.
    pub fn is_empty(&self) -> bool {
        self.base.is_empty()
    }
    /// The SVM input row of superpixel `label`.
    pub fn row(&self, label: usize) -> &[f32] {
        let d = self.set.count();
        &self.rows[label * d..(label + 1) * d]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use image::Rgb;

    #[test]
    fn report_rows_are_the_41_features_and_invariant_rows_append_14() {
        let img = RgbImage::from_fn(32, 16, |x, y| Rgb([(x * 7) as u8, (y * 11) as u8, 90]));
        let labels = (0..32 * 16).map(|i| u32::from(i % 32 >= 16)).collect();
        let sp = Superpixels::from_labels(32, 16, labels).unwrap();
        let report = FeatureSet::Report.compute(&img, &sp).unwrap();
        let invariant = FeatureSet::Invariant.compute(&img, &sp).unwrap();
        let extra = invariant_features(&img, &sp).unwrap();
        for (l, e) in extra.iter().enumerate() {
            assert_eq!(report.row(l), report.base.row(l).as_slice());
            assert_eq!(&invariant.row(l)[..41], report.base.row(l).as_slice());
            assert_eq!(&invariant.row(l)[41..], e.as_slice());
        }
        assert_eq!(extra.len(), 2);
        assert_eq!(report.rows.len(), 2 * 41);
        assert_eq!(invariant.rows.len(), 2 * 55);
        assert_eq!(FeatureSet::Invariant.names().len(), 55);
        assert_eq!(FeatureSet::Invariant.names()[41], "gw_log_rg");
        assert_eq!(
            serde_json::to_string(&FeatureSet::Invariant).unwrap(),
            "\"invariant\""
        );
    }
}
