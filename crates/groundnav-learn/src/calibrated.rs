//! A linear SVM with Platt calibration from cross-validation, as scikit-learn's
//! `CalibratedClassifierCV(base, cv=k, method="sigmoid", ensemble=True)` builds it:
//!
//! 1. split the samples into `k` stratified folds (scikit-learn's `StratifiedKFold` without
//!    shuffling: each class's samples, in input order, are cut into `k` contiguous blocks);
//! 2. for each fold, train the SVM on the other `k - 1` folds and fit a Platt sigmoid on its
//!    decision values over the held-out fold;
//! 3. predict by averaging the `k` calibrated probabilities.
//!
//! The held-out probabilities of step 2 give the reported cross-validated accuracy and
//! log-loss. Keeping the input order in the folds means that when samples are grouped by image,
//! each fold holds out whole runs of images, which makes the estimate more honest than a
//! shuffled split.

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::calibration::{PlattSigmoid, log_loss};
use crate::error::{LearnError, Result, check_rows};
use crate::feature_map::{FeatureMap, FeatureMapKind};
use crate::svm::{LinearSvm, SvmParams};

/// Training parameters of [`CalibratedSvm`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CalibratedSvmParams {
    /// Parameters of each fold's SVM (fold `f` uses seed `svm.seed + f`).
    pub svm: SvmParams,
    /// Number of cross-validation folds (>= 2; scikit-learn's `cv`, default 3).
    pub folds: usize,
    /// The feature map fitted on the training rows and applied before every member's SVM
    /// ([`FeatureMapKind::Linear`]: none, a linear SVM on the inputs).
    #[serde(default)]
    pub feature_map: FeatureMapKind,
}

impl Default for CalibratedSvmParams {
    /// Default SVM parameters, 3 folds, no feature map.
    fn default() -> Self {
        Self {
            svm: SvmParams::default(),
            folds: 3,
            feature_map: FeatureMapKind::Linear,
        }
    }
}

/// One member of the ensemble: an SVM trained without one fold and the sigmoid fitted on
/// that fold.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CalibratedMember {
    /// The SVM trained on the other folds.
    pub svm: LinearSvm,
    /// The sigmoid fitted on the held-out fold's decision values.
    pub sigmoid: PlattSigmoid,
}

/// Cross-validated quality: each sample is predicted by the member that did not see it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CrossValidation {
    /// Number of folds.
    pub folds: usize,
    /// Number of samples.
    pub samples: usize,
    /// Share of held-out samples with (probability > 0.5) equal to their label.
    pub accuracy: f64,
    /// Mean held-out log-loss (natural log, probabilities clipped to [1e-15, 1 - 1e-15]).
    pub log_loss: f64,
    /// Held-out accuracy of each fold.
    pub fold_accuracy: Vec<f64>,
    /// Held-out log-loss of each fold.
    pub fold_log_loss: Vec<f64>,
}

/// A calibrated SVM: `predict_proba(x)` is the mean of the members' calibrated probabilities
/// that `phi(x)` is of the `true` class, where `phi` is the optional [`FeatureMap`] (the
/// identity without one: a linear SVM on the inputs). Deserialisation checks that there is at
/// least one member, that all members have the same dimension (the map's output dimension
/// when there is a map) and that every parameter is finite.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "CalibratedSvmFields")]
pub struct CalibratedSvm {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    feature_map: Option<FeatureMap>,
    members: Vec<CalibratedMember>,
    cross_validation: CrossValidation,
}

/// The serialised form of [`CalibratedSvm`], checked before use.
#[derive(Deserialize)]
struct CalibratedSvmFields {
    #[serde(default)]
    feature_map: Option<FeatureMap>,
    members: Vec<CalibratedMember>,
    cross_validation: CrossValidation,
}

impl TryFrom<CalibratedSvmFields> for CalibratedSvm {
    type Error = LearnError;
    fn try_from(f: CalibratedSvmFields) -> Result<Self> {
        let dim = f.members.first().map_or(0, |m| m.svm.dim());
        let consistent = f.members.iter().all(|m| {
            m.svm.dim() == dim
                && m.svm.weights().iter().all(|w| w.is_finite())
                && m.svm.bias().is_finite()
                && m.sigmoid.a.is_finite()
                && m.sigmoid.b.is_finite()
        });
        if dim == 0 || !consistent {
            return Err(LearnError::InvalidModel(
                "calibrated SVM needs at least one member, all of one dimension (>= 1) with \
                 finite weights and sigmoids"
                    .into(),
            ));
        }
        if let Some(map) = &f.feature_map {
            map.validate()?;
            if map.output_dim() != dim {
                return Err(LearnError::InvalidModel(format!(
                    "the feature map gives {} features but the SVMs take {dim}",
                    map.output_dim()
                )));
            }
        }
        Ok(Self {
            feature_map: f.feature_map,
            members: f.members,
            cross_validation: f.cross_validation,
        })
    }
}

/// Fold index (0-based) of each sample, as scikit-learn's `StratifiedKFold(shuffle=False)`
/// assigns them. Requires at least `folds` samples of each class.
pub fn stratified_folds(labels: &[bool], folds: usize) -> Result<Vec<usize>> {
    if folds < 2 {
        return Err(LearnError::InvalidParameter {
            name: "folds",
            reason: format!("must be at least 2, got {folds}"),
        });
    }
    let positives = labels.iter().filter(|&&l| l).count();
    let negatives = labels.len() - positives;
    let fewest = positives.min(negatives);
    if fewest < folds {
        return Err(LearnError::TooFewSamples {
            what: "each class in stratified cross-validation",
            needed: folds,
            got: fewest,
        });
    }
    // Labels sorted (all negatives, then all positives); fold f gets sorted positions
    // f, f + folds, f + 2 folds, ...: count how many of each class that gives.
    let count_in_fold = |f: usize, class_start: usize, class_len: usize| -> usize {
        // Positions p in [class_start, class_start + class_len) with p % folds == f.
        let end = class_start + class_len;
        let first = class_start + (f + folds - class_start % folds) % folds;
        if first >= end {
            0
        } else {
            (end - 1 - first) / folds + 1
        }
    };
    let mut assignment = vec![0usize; labels.len()];
    for (class, start, len) in [(false, 0, negatives), (true, negatives, positives)] {
        let sizes: Vec<usize> = (0..folds).map(|f| count_in_fold(f, start, len)).collect();
        let mut fold = 0;
        let mut used = 0;
        for (slot, _) in assignment
            .iter_mut()
            .zip(labels)
            .filter(|&(_, &l)| l == class)
        {
            while used == sizes[fold] {
                fold += 1;
                used = 0;
            }
            *slot = fold;
            used += 1;
        }
    }
    Ok(assignment)
}

impl CalibratedSvm {
    /// Trains the calibrated ensemble on `rows` (row-major, `dim` features per row) with
    /// `labels` (`true` = positive class). The folds are trained in parallel.
    ///
    /// Errors: as [`LinearSvm::train`], plus fewer than `folds` samples of a class.
    pub fn train(
        rows: &[f32],
        dim: usize,
        labels: &[bool],
        params: &CalibratedSvmParams,
    ) -> Result<Self> {
        let n = check_rows(rows, dim)?;
        if labels.len() != n {
            return Err(LearnError::LabelCountMismatch {
                rows: n,
                labels: labels.len(),
            });
        }
        let assignment = stratified_folds(labels, params.folds)?;
        let feature_map = FeatureMap::fit(params.feature_map, rows, dim)?;
        let mapped;
        let (rows, dim) = match &feature_map {
            Some(map) => {
                mapped = map.map_rows(rows)?;
                (mapped.as_slice(), map.output_dim())
            }
            None => (rows, dim),
        };
        let outcomes: Vec<(CalibratedMember, Vec<usize>, Vec<f64>)> = (0..params.folds)
            .into_par_iter()
            .map(|fold| -> Result<_> {
                let mut train_rows = Vec::with_capacity(rows.len());
                let mut train_labels = Vec::with_capacity(n);
                let mut held_out = Vec::new();
                for (i, (row, &l)) in rows.chunks_exact(dim).zip(labels).enumerate() {
                    if assignment[i] == fold {
                        held_out.push(i);
                    } else {
                        train_rows.extend_from_slice(row);
                        train_labels.push(l);
                    }
                }
                let svm_params = SvmParams {
                    seed: params.svm.seed.wrapping_add(fold as u64),
                    ..params.svm.clone()
                };
                let svm = LinearSvm::train(&train_rows, dim, &train_labels, &svm_params)?;
                let decisions: Vec<f64> = held_out
                    .iter()
                    .map(|&i| svm.decision_unchecked(&rows[i * dim..(i + 1) * dim]))
                    .collect();
                let held_labels: Vec<bool> = held_out.iter().map(|&i| labels[i]).collect();
                let (sigmoid, _) = PlattSigmoid::fit(&decisions, &held_labels)?;
                let probs = decisions.iter().map(|&d| sigmoid.probability(d)).collect();
                Ok((CalibratedMember { svm, sigmoid }, held_out, probs))
            })
            .collect::<Result<_>>()?;

        let mut held_prob = vec![0.0f64; n];
        let mut fold_accuracy = Vec::with_capacity(params.folds);
        let mut fold_log_loss = Vec::with_capacity(params.folds);
        let mut members = Vec::with_capacity(params.folds);
        for (member, held_out, probs) in outcomes {
            let held_labels: Vec<bool> = held_out.iter().map(|&i| labels[i]).collect();
            fold_accuracy.push(accuracy(&probs, &held_labels));
            fold_log_loss.push(log_loss(&probs, &held_labels)?);
            for (&i, &p) in held_out.iter().zip(&probs) {
                held_prob[i] = p;
            }
            members.push(member);
        }
        let cross_validation = CrossValidation {
            folds: params.folds,
            samples: n,
            accuracy: accuracy(&held_prob, labels),
            log_loss: log_loss(&held_prob, labels)?,
            fold_accuracy,
            fold_log_loss,
        };
        Ok(Self {
            feature_map,
            members,
            cross_validation,
        })
    }

    /// Probability in (0, 1) that `row` ([`Self::dim`] features) is of the `true` class: the
    /// mean of the members' calibrated probabilities.
    pub fn predict_proba(&self, row: &[f32]) -> Result<f64> {
        let expected = self.dim();
        if row.len() != expected {
            return Err(LearnError::DimensionMismatch {
                expected,
                got: row.len(),
            });
        }
        Ok(self.proba_unchecked(row))
    }

    /// [`Self::predict_proba`] of every row of `rows` (row-major).
    pub fn predict_proba_batch(&self, rows: &[f32]) -> Result<Vec<f64>> {
        let dim = self.dim();
        check_rows(rows, dim)?;
        let mut scratch = Vec::new();
        Ok(rows
            .chunks_exact(dim)
            .map(|r| self.proba_with(r, &mut scratch))
            .collect())
    }

    fn proba_unchecked(&self, row: &[f32]) -> f64 {
        self.proba_with(row, &mut Vec::new())
    }

    /// The probability of an input row of the right length; `scratch` holds the mapped row.
    fn proba_with(&self, row: &[f32], scratch: &mut Vec<f32>) -> f64 {
        let row = match &self.feature_map {
            Some(map) => {
                scratch.resize(map.output_dim(), 0.0);
                map.map_into(row, scratch);
                scratch.as_slice()
            }
            None => row,
        };
        self.members_proba(row)
    }

    /// The mean calibrated probability of the members on an already mapped row.
    fn members_proba(&self, row: &[f32]) -> f64 {
        let sum: f64 = self
            .members
            .iter()
            .map(|m| m.sigmoid.probability(m.svm.decision_unchecked(row)))
            .sum();
        sum / self.members.len() as f64
    }

    /// Number of input features (before the feature map).
    pub fn dim(&self) -> usize {
        match &self.feature_map {
            Some(map) => map.input_dim(),
            None => self.members.first().map_or(0, |m| m.svm.dim()),
        }
    }

    /// The feature map applied before the members' SVMs (`None`: a linear SVM on the inputs).
    pub fn feature_map(&self) -> Option<&FeatureMap> {
        self.feature_map.as_ref()
    }

    /// The ensemble members, one per fold.
    pub fn members(&self) -> &[CalibratedMember] {
        &self.members
    }

    /// Cross-validated accuracy and log-loss measured during training.
    pub fn cross_validation(&self) -> &CrossValidation {
        &self.cross_validation
    }
}

fn accuracy(probs: &[f64], labels: &[bool]) -> f64 {
    let correct = probs
        .iter()
        .zip(labels)
        .filter(|&(&p, &l)| (p > 0.5) == l)
        .count();
    correct as f64 / labels.len().max(1) as f64
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Rng;

    /// Features x in R^dim ~ N(0, I); labels from P(true | x) = 1/(1 + exp(-(beta.x + b0))).
    fn logistic_data(
        n: usize,
        beta: &[f64],
        b0: f64,
        seed: u64,
    ) -> (Vec<f32>, Vec<bool>, Vec<f64>) {
        let mut rng = Rng::new(seed);
        let mut rows = Vec::new();
        let mut labels = Vec::new();
        let mut truth = Vec::new();
        for _ in 0..n {
            let mut z = b0;
            for &b in beta {
                let x = rng.normal();
                rows.push(x as f32);
                z += b * x as f32 as f64;
            }
            let p = 1.0 / (1.0 + (-z).exp());
            truth.push(p);
            labels.push(rng.next_f64() < p);
        }
        (rows, labels, truth)
    }

    #[test]
    fn stratified_folds_match_scikit_learn() {
        // StratifiedKFold(3) on y = [1,0,1,0,0,0,1,0,0,1,0] gives test folds
        // [0,0,1,0,0,1,1,1,2,2,2] (worked out from scikit-learn's allocation rule).
        let y = [
            true, false, true, false, false, false, true, false, false, true, false,
        ];
        assert_eq!(
            stratified_folds(&y, 3).unwrap(),
            vec![0, 0, 1, 0, 0, 1, 1, 1, 2, 2, 2]
        );
        assert!(stratified_folds(&[true, true, false, false], 3).is_err());
        assert!(stratified_folds(&[true, false], 1).is_err());
    }

    #[test]
    fn recovers_the_true_probabilities_of_a_logistic_model() {
        // The truth is logistic in an affine function of x, which is exactly the family
        // sigmoid(SVM decision) spans: calibrated probabilities must approach the truth.
        let beta = [1.5, -1.0, 0.5];
        let (rows, labels, _) = logistic_data(30_000, &beta, 0.3, 1);
        let model =
            CalibratedSvm::train(&rows, 3, &labels, &CalibratedSvmParams::default()).unwrap();
        let (test_rows, _, test_truth) = logistic_data(5000, &beta, 0.3, 2);
        let probs = model.predict_proba_batch(&test_rows).unwrap();
        let mean_abs: f64 = probs
            .iter()
            .zip(&test_truth)
            .map(|(p, t)| (p - t).abs())
            .sum::<f64>()
            / probs.len() as f64;
        assert!(mean_abs < 0.02, "mean |p - truth| = {mean_abs}");
    }

    #[test]
    fn cross_validated_metrics_approach_the_bayes_values() {
        let beta = [2.0, 1.0];
        let (rows, labels, truth) = logistic_data(30_000, &beta, -0.5, 3);
        let model =
            CalibratedSvm::train(&rows, 2, &labels, &CalibratedSvmParams::default()).unwrap();
        let cv = model.cross_validation();
        // Bayes accuracy E[max(p, 1 - p)] and Bayes log-loss E[H(p)] of the known model,
        // estimated on the same sample (their standard errors are ~0.002).
        let n = truth.len() as f64;
        let bayes_acc = truth.iter().map(|p| p.max(1.0 - p)).sum::<f64>() / n;
        let bayes_ll = truth
            .iter()
            .map(|p| -(p * p.ln() + (1.0 - p) * (1.0 - p).ln()))
            .sum::<f64>()
            / n;
        assert_eq!(cv.samples, 30_000);
        assert_eq!(cv.fold_accuracy.len(), 3);
        assert!(
            (cv.accuracy - bayes_acc).abs() < 0.015,
            "{} vs {bayes_acc}",
            cv.accuracy
        );
        assert!(
            (cv.log_loss - bayes_ll).abs() < 0.015,
            "{} vs {bayes_ll}",
            cv.log_loss
        );
    }

    #[test]
    fn probabilities_are_monotone_along_the_decision_direction() {
        let (rows, labels, _) = logistic_data(5000, &[1.0], 0.0, 4);
        let model =
            CalibratedSvm::train(&rows, 1, &labels, &CalibratedSvmParams::default()).unwrap();
        let mut prev = 0.0;
        for i in 0..=400 {
            let p = model.predict_proba(&[-4.0 + 0.02 * i as f32]).unwrap();
            assert!(p > prev);
            prev = p;
        }
    }

    #[test]
    fn reliability_on_held_out_data() {
        let beta = [1.2, 0.8, -0.6, 0.3];
        let (rows, labels, _) = logistic_data(40_000, &beta, 0.2, 5);
        let model =
            CalibratedSvm::train(&rows, 4, &labels, &CalibratedSvmParams::default()).unwrap();
        let (test_rows, test_labels, _) = logistic_data(100_000, &beta, 0.2, 6);
        let probs = model.predict_proba_batch(&test_rows).unwrap();
        let mut sum_p = [0.0f64; 10];
        let mut hits = [0.0f64; 10];
        let mut count = [0usize; 10];
        for (&p, &y) in probs.iter().zip(&test_labels) {
            let k = ((p * 10.0) as usize).min(9);
            sum_p[k] += p;
            hits[k] += f64::from(u8::from(y));
            count[k] += 1;
        }
        for k in 0..10 {
            if count[k] < 2000 {
                continue;
            }
            let (mp, fr) = (sum_p[k] / count[k] as f64, hits[k] / count[k] as f64);
            assert!(
                (mp - fr).abs() < 0.025,
                "bin {k}: predicted {mp}, observed {fr}"
            );
        }
    }

    #[test]
    fn deterministic_and_round_trips() {
        let (rows, labels, _) = logistic_data(2000, &[1.0, -2.0], 0.1, 7);
        let p = CalibratedSvmParams::default();
        let a = CalibratedSvm::train(&rows, 2, &labels, &p).unwrap();
        let b = CalibratedSvm::train(&rows, 2, &labels, &p).unwrap();
        assert_eq!(a, b);
        let back: CalibratedSvm =
            serde_json::from_str(&serde_json::to_string(&a).unwrap()).unwrap();
        assert_eq!(a, back);
        assert!(a.predict_proba(&[1.0]).is_err());
        let mut value: serde_json::Value = serde_json::to_value(&a).unwrap();
        value["members"] = serde_json::json!([]);
        assert!(serde_json::from_value::<CalibratedSvm>(value).is_err());
    }

    /// Points uniform on [-2, 2]^2, `true` inside the disc of radius 1.2 centred at (0.3, -0.2).
    fn disc_data(n: usize, seed: u64) -> (Vec<f32>, Vec<bool>) {
        let mut rng = Rng::new(seed);
        let mut rows = Vec::with_capacity(2 * n);
        let mut labels = Vec::with_capacity(n);
        for _ in 0..n {
            let (x, y) = (4.0 * rng.next_f64() - 2.0, 4.0 * rng.next_f64() - 2.0);
            rows.extend_from_slice(&[x as f32, y as f32]);
            labels.push((x - 0.3).powi(2) + (y + 0.2).powi(2) < 1.44);
        }
        (rows, labels)
    }

    #[test]
    fn quadratic_features_learn_a_disc_that_no_line_separates() {
        let (rows, labels) = disc_data(6000, 11);
        let (test_rows, test_labels) = disc_data(4000, 12);
        let share_inside = test_labels.iter().filter(|&&l| l).count() as f64 / 4000.0;
        let score = |map: FeatureMapKind| {
            let params = CalibratedSvmParams {
                svm: SvmParams {
                    c: 1.0,
                    ..SvmParams::default()
                },
                feature_map: map,
                ..CalibratedSvmParams::default()
            };
            let model = CalibratedSvm::train(&rows, 2, &labels, &params).unwrap();
            let probs = model.predict_proba_batch(&test_rows).unwrap();
            (accuracy(&probs, &test_labels), model)
        };
        let (linear, _) = score(FeatureMapKind::Linear);
        let (quadratic, model) = score(FeatureMapKind::Quadratic);
        // The disc covers ~28 % of the square: a line can do little better than "outside".
        assert!(linear < 1.0 - share_inside + 0.03, "linear {linear}");
        assert!(quadratic > 0.98, "quadratic {quadratic}");
        assert_eq!(model.dim(), 2);
        assert_eq!(model.feature_map().map(FeatureMap::output_dim), Some(5));
        assert!(model.predict_proba(&[0.3, -0.2]).unwrap() > 0.95);
        assert!(model.predict_proba(&[-1.9, 1.9]).unwrap() < 0.05);
        assert!(model.predict_proba(&[0.3]).is_err());
    }

    #[test]
    fn quadratic_models_round_trip_and_a_mismatched_map_is_refused() {
        let (rows, labels) = disc_data(1500, 13);
        let params = CalibratedSvmParams {
            feature_map: FeatureMapKind::Quadratic,
            ..CalibratedSvmParams::default()
        };
        let model = CalibratedSvm::train(&rows, 2, &labels, &params).unwrap();
        let text = serde_json::to_string(&model).unwrap();
        let back: CalibratedSvm = serde_json::from_str(&text).unwrap();
        assert_eq!(model, back);
        // A map for three inputs gives 9 features, the members take 5.
        let mut value: serde_json::Value = serde_json::from_str(&text).unwrap();
        value["feature_map"]["standardizer"] = serde_json::json!({
            "mean": [0.0, 0.0, 0.0], "scale": [1.0, 1.0, 1.0]
        });
        let err = serde_json::from_value::<CalibratedSvm>(value).unwrap_err();
        assert!(err.to_string().contains("9 features"), "{err}");
        // A linear model is written without the field, as files from before the map were.
        let linear =
            CalibratedSvm::train(&rows, 2, &labels, &CalibratedSvmParams::default()).unwrap();
        assert!(
            !serde_json::to_string(&linear)
                .unwrap()
                .contains("feature_map")
        );
    }
}
