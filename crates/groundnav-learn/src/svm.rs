//! Linear support vector machine with hinge loss, trained by dual coordinate descent.
//!
//! The solver is LIBLINEAR's L1-loss (hinge) dual coordinate descent (Hsieh, Chang, Lin,
//! Keerthi, Sundararajan, "A dual coordinate descent method for large-scale linear SVM", ICML
//! 2008; `solve_l2r_l1l2_svc` in LIBLINEAR) with optional shrinking. It solves
//!
//! ```text
//! min_w  1/2 |w|^2 + sum_i C_i max(0, 1 - y_i w.x_i)
//! ```
//!
//! over standardised features with a constant extra feature `bias_feature` appended (so the
//! bias is `w_last * bias_feature` and is regularised, as in LIBLINEAR with `-B`).
//! `y_i` is +1 for `true` labels and -1 for `false`.

use serde::{Deserialize, Serialize};

use crate::error::{LearnError, Result, check_positive, check_rows};
use crate::rng::Rng;
use crate::standardize::Standardizer;

/// How the hinge-loss weight `C` is split between the classes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
pub enum ClassWeight {
    /// Every sample has weight `C`.
    #[default]
    Uniform,
    /// A sample of class k has weight `C * n / (2 n_k)` (scikit-learn's `"balanced"`).
    Balanced,
}

/// Training parameters of [`LinearSvm`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SvmParams {
    /// Hinge-loss weight `C` (> 0). Larger values fit the training data harder. scikit-learn's
    /// `SGDClassifier(loss="hinge", alpha=a)` minimises the same objective scaled, with
    /// `C = 1 / (a n)` for `n` samples (the default `a = 1e-4` gives `C` = 0.11 at n = 90,000).
    pub c: f64,
    /// Maximum passes over the data (epochs). Stopping early is not an error: see
    /// [`SvmTrainReport::converged`].
    pub max_epochs: usize,
    /// Stopping tolerance on the spread of projected gradients, max(PG) - min(PG) over one
    /// epoch (LIBLINEAR's `eps`, default 0.1 there). Must be > 0.
    pub tolerance: f64,
    /// Also stop when the relative duality gap `(P(w) - D(alpha)) / P(w)` falls below this
    /// (checked every 5 epochs; an upper bound on the primal suboptimality relative to the
    /// optimum). 0 disables the check. With many bounded samples (large `C`, overlapping
    /// classes) the projected-gradient rule can take thousands of epochs while the gap is
    /// already tiny.
    pub gap_tolerance: f64,
    /// Seed of the per-epoch shuffling (the result is deterministic for a seed).
    pub seed: u64,
    /// LIBLINEAR's shrinking heuristic: skip variables stuck at a bound. Same optimum, faster.
    pub shrinking: bool,
    /// Value of the constant feature appended for the bias (LIBLINEAR's `-B`); 0 disables the
    /// bias term. Must be finite and >= 0.
    pub bias_feature: f64,
    /// Standardise the features (mean 0, std 1 on the training data) before training.
    pub standardize: bool,
    /// Class weighting of `C`.
    pub class_weight: ClassWeight,
}

impl Default for SvmParams {
    /// `C = 0.1`, 1000 epochs, tolerance 0.01, gap tolerance 1e-3, seed 0, shrinking, bias
    /// feature 1, standardised features, uniform class weights. (`C = 0.1` is about the
    /// regularisation of scikit-learn's `SGDClassifier` default on 90k samples, and converges
    /// in tens of epochs there; `C = 1`, LIBLINEAR's default, needs hundreds.)
    fn default() -> Self {
        Self {
            c: 0.1,
            max_epochs: 1000,
            tolerance: 0.01,
            gap_tolerance: 1e-3,
            seed: 0,
            shrinking: true,
            bias_feature: 1.0,
            standardize: true,
            class_weight: ClassWeight::Uniform,
        }
    }
}

impl SvmParams {
    /// Checks the parameters as [`LinearSvm::train`] does before training: `c` and `tolerance`
    /// finite and > 0, `gap_tolerance` and `bias_feature` finite and >= 0, at least one epoch.
    pub fn validate(&self) -> Result<()> {
        check_positive("c", self.c)?;
        check_positive("tolerance", self.tolerance)?;
        if !(self.gap_tolerance.is_finite() && self.gap_tolerance >= 0.0) {
            return Err(LearnError::InvalidParameter {
                name: "gap_tolerance",
                reason: format!("must be finite and >= 0, got {}", self.gap_tolerance),
            });
        }
        if self.max_epochs == 0 {
            return Err(LearnError::InvalidParameter {
                name: "max_epochs",
                reason: "must be at least 1".into(),
            });
        }
        if !(self.bias_feature.is_finite() && self.bias_feature >= 0.0) {
            return Err(LearnError::InvalidParameter {
                name: "bias_feature",
                reason: format!("must be finite and >= 0, got {}", self.bias_feature),
            });
        }
        Ok(())
    }
}

/// What training did, measured on the training data in the standardised feature space.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SvmTrainReport {
    /// Number of training samples.
    pub samples: usize,
    /// Epochs run.
    pub epochs: usize,
    /// Whether the projected-gradient rule or the duality-gap rule was met within
    /// `max_epochs`.
    pub converged: bool,
    /// Primal objective `1/2 |w|^2 + sum_i C_i max(0, 1 - y_i w.x_i)` at the returned `w`.
    pub primal_objective: f64,
    /// Dual objective `sum_i alpha_i - 1/2 |w(alpha)|^2` at the returned `alpha`
    /// (<= the optimum <= `primal_objective`; the difference is the duality gap).
    pub dual_objective: f64,
    /// Samples with `alpha_i > 0`.
    pub support_vectors: usize,
    /// Samples with `alpha_i = C_i` (margin violators or on the margin at the bound).
    pub bounded_support_vectors: usize,
    /// Share of training samples classified correctly (decision > 0 for `true`).
    pub train_accuracy: f64,
}

/// A trained linear SVM: `decision(x) = weights . x + bias` in input units, positive for the
/// `true` class.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LinearSvm {
    standardizer: Standardizer,
    standardized_weights: Vec<f64>,
    standardized_bias: f64,
    weights: Vec<f64>,
    bias: f64,
    report: SvmTrainReport,
}

impl LinearSvm {
    /// Trains on `rows` (row-major, `dim` features per row; one row per label). `labels[i]`
    /// is `true` for the positive class.
    ///
    /// Errors: ragged or non-finite data, label count mismatch, a single class, invalid
    /// parameters.
    pub fn train(rows: &[f32], dim: usize, labels: &[bool], params: &SvmParams) -> Result<Self> {
        params.validate()?;
        let n = check_rows(rows, dim)?;
        if labels.len() != n {
            return Err(LearnError::LabelCountMismatch {
                rows: n,
                labels: labels.len(),
            });
        }
        let positives = labels.iter().filter(|&&l| l).count();
        let negatives = n - positives;
        if positives == 0 || negatives == 0 {
            return Err(LearnError::SingleClass {
                positives,
                negatives,
            });
        }
        let standardizer = if params.standardize {
            Standardizer::fit(rows, dim)?
        } else {
            Standardizer::identity(dim)
        };
        let with_bias = params.bias_feature > 0.0;
        let p = dim + usize::from(with_bias);
        let mut x = vec![0.0f64; n * p];
        for (row, out) in rows.chunks_exact(dim).zip(x.chunks_exact_mut(p)) {
            standardizer.transform_into(row, &mut out[..dim]);
            if with_bias {
                out[dim] = params.bias_feature;
            }
        }
        let y: Vec<f64> = labels.iter().map(|&l| if l { 1.0 } else { -1.0 }).collect();
        let (c_pos, c_neg) = match params.class_weight {
            ClassWeight::Uniform => (params.c, params.c),
            ClassWeight::Balanced => (
                params.c * n as f64 / (2.0 * positives as f64),
                params.c * n as f64 / (2.0 * negatives as f64),
            ),
        };
        let upper: Vec<f64> = labels
            .iter()
            .map(|&l| if l { c_pos } else { c_neg })
            .collect();
        let mut rng = Rng::new(params.seed);
        let sol = solve_hinge_dual(
            &x,
            p,
            &y,
            &upper,
            params.max_epochs,
            params.tolerance,
            params.gap_tolerance,
            params.shrinking,
            &mut rng,
        );

        // Objectives and accuracy on the standardised training data.
        let w_sq: f64 = sol.w.iter().map(|v| v * v).sum();
        let mut hinge = 0.0;
        let mut correct = 0usize;
        for ((xi, &yi), &ui) in x.chunks_exact(p).zip(&y).zip(&upper) {
            let f = dot(&sol.w, xi);
            hinge += ui * (1.0 - yi * f).max(0.0);
            if (f > 0.0) == (yi > 0.0) {
                correct += 1;
            }
        }
        let alpha_sum: f64 = sol.alpha.iter().sum();
        let support_vectors = sol.alpha.iter().filter(|&&a| a > 0.0).count();
        let bounded_support_vectors = sol
            .alpha
            .iter()
            .zip(&upper)
            .filter(|&(&a, &u)| a >= u)
            .count();
        let report = SvmTrainReport {
            samples: n,
            epochs: sol.epochs,
            converged: sol.converged,
            primal_objective: 0.5 * w_sq + hinge,
            dual_objective: alpha_sum - 0.5 * w_sq,
            support_vectors,
            bounded_support_vectors,
            train_accuracy: correct as f64 / n as f64,
        };

        let standardized_weights = sol.w[..dim].to_vec();
        let standardized_bias = if with_bias {
            sol.w[dim] * params.bias_feature
        } else {
            0.0
        };
        // Fold the standardisation into the weights: w.(x - m)/s + b = (w/s).x + (b - w.m/s).
        let weights: Vec<f64> = standardized_weights
            .iter()
            .zip(&standardizer.scale)
            .map(|(w, s)| w / s)
            .collect();
        let bias = standardized_bias
            - weights
                .iter()
                .zip(&standardizer.mean)
                .map(|(w, m)| w * m)
                .sum::<f64>();
        Ok(Self {
            standardizer,
            standardized_weights,
            standardized_bias,
            weights,
            bias,
            report,
        })
    }

    /// Number of input features.
    pub fn dim(&self) -> usize {
        self.weights.len()
    }

    /// Signed decision value `weights . row + bias` (unitless; > 0 means the `true` class,
    /// |value| = 1 on the margin). Errors when `row` has the wrong length.
    pub fn decision(&self, row: &[f32]) -> Result<f64> {
        if row.len() != self.weights.len() {
            return Err(LearnError::DimensionMismatch {
                expected: self.weights.len(),
                got: row.len(),
            });
        }
        Ok(self.decision_unchecked(row))
    }

    /// Decision values of every row of `rows` (row-major, [`Self::dim`] values per row).
    pub fn decisions(&self, rows: &[f32]) -> Result<Vec<f64>> {
        let dim = self.dim();
        check_rows(rows, dim)?;
        Ok(rows
            .chunks_exact(dim)
            .map(|r| self.decision_unchecked(r))
            .collect())
    }

    pub(crate) fn decision_unchecked(&self, row: &[f32]) -> f64 {
        self.weights
            .iter()
            .zip(row)
            .map(|(w, &x)| w * x as f64)
            .sum::<f64>()
            + self.bias
    }

    /// Weights in input units (one per feature): `decision = weights . x + bias`.
    pub fn weights(&self) -> &[f64] {
        &self.weights
    }

    /// Bias of the decision in input units.
    pub fn bias(&self) -> f64 {
        self.bias
    }

    /// Weights over the standardised features (the vector the solver found, without the bias).
    pub fn standardized_weights(&self) -> &[f64] {
        &self.standardized_weights
    }

    /// Bias over the standardised features (`w_bias * bias_feature`).
    pub fn standardized_bias(&self) -> f64 {
        self.standardized_bias
    }

    /// The standardisation fitted on the training data (identity when disabled).
    pub fn standardizer(&self) -> &Standardizer {
        &self.standardizer
    }

    /// Training statistics.
    pub fn report(&self) -> &SvmTrainReport {
        &self.report
    }
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    // Four accumulators so the compiler can keep several additions in flight.
    let mut acc = [0.0f64; 4];
    let mut ca = a.chunks_exact(4);
    let mut cb = b.chunks_exact(4);
    for (x, y) in (&mut ca).zip(&mut cb) {
        for k in 0..4 {
            acc[k] += x[k] * y[k];
        }
    }
    let mut s = (acc[0] + acc[1]) + (acc[2] + acc[3]);
    for (x, y) in ca.remainder().iter().zip(cb.remainder()) {
        s += x * y;
    }
    s
}

fn axpy(alpha: f64, x: &[f64], y: &mut [f64]) {
    for (yi, xi) in y.iter_mut().zip(x) {
        *yi += alpha * xi;
    }
}

/// Epochs between duality-gap checks.
const GAP_CHECK_EPOCHS: usize = 5;

/// Primal `1/2 |w|^2 + sum C_i max(0, 1 - y_i w.x_i)` and dual `sum alpha - 1/2 |w|^2`.
fn objectives(
    x: &[f64],
    p: usize,
    y: &[f64],
    upper: &[f64],
    w: &[f64],
    alpha: &[f64],
) -> (f64, f64) {
    let w_sq = dot(w, w);
    let hinge: f64 = x
        .chunks_exact(p)
        .zip(y)
        .zip(upper)
        .map(|((xi, &yi), &ui)| ui * (1.0 - yi * dot(w, xi)).max(0.0))
        .sum();
    (0.5 * w_sq + hinge, alpha.iter().sum::<f64>() - 0.5 * w_sq)
}

struct DualSolution {
    w: Vec<f64>,
    alpha: Vec<f64>,
    epochs: usize,
    converged: bool,
}

/// LIBLINEAR's dual coordinate descent for the L1-loss (hinge) SVM.
/// `x`: n rows of `p` values; `y`: +-1; `upper`: per-sample bound C_i.
#[allow(clippy::too_many_arguments)]
fn solve_hinge_dual(
    x: &[f64],
    p: usize,
    y: &[f64],
    upper: &[f64],
    max_epochs: usize,
    tolerance: f64,
    gap_tolerance: f64,
    shrinking: bool,
    rng: &mut Rng,
) -> DualSolution {
    let n = y.len();
    let qd: Vec<f64> = x.chunks_exact(p).map(|r| dot(r, r)).collect();
    let mut alpha = vec![0.0f64; n];
    let mut w = vec![0.0f64; p];
    let mut index: Vec<usize> = (0..n).collect();
    let mut active = n;
    let mut pg_max_old = f64::INFINITY;
    let mut pg_min_old = f64::NEG_INFINITY;
    let mut epochs = 0;
    let mut converged = false;
    while epochs < max_epochs {
        epochs += 1;
        let mut pg_max_new = f64::NEG_INFINITY;
        let mut pg_min_new = f64::INFINITY;
        rng.shuffle(&mut index[..active]);
        let mut s = 0;
        while s < active {
            let i = index[s];
            let xi = &x[i * p..(i + 1) * p];
            let yi = y[i];
            let ci = upper[i];
            let g = yi * dot(&w, xi) - 1.0;
            let mut pg = 0.0;
            if alpha[i] == 0.0 {
                if shrinking && g > pg_max_old {
                    active -= 1;
                    index.swap(s, active);
                    continue;
                } else if g < 0.0 {
                    pg = g;
                }
            } else if alpha[i] == ci {
                if shrinking && g < pg_min_old {
                    active -= 1;
                    index.swap(s, active);
                    continue;
                } else if g > 0.0 {
                    pg = g;
                }
            } else {
                pg = g;
            }
            pg_max_new = pg_max_new.max(pg);
            pg_min_new = pg_min_new.min(pg);
            if pg.abs() > 1e-12 && qd[i] > 0.0 {
                let old = alpha[i];
                alpha[i] = (old - g / qd[i]).clamp(0.0, ci);
                axpy((alpha[i] - old) * yi, xi, &mut w);
            }
            s += 1;
        }
        if pg_max_new - pg_min_new <= tolerance {
            if active == n {
                converged = true;
                break;
            }
            // Shrunk variables may have become violators: check them all once more.
            active = n;
            pg_max_old = f64::INFINITY;
            pg_min_old = f64::NEG_INFINITY;
            continue;
        }
        if gap_tolerance > 0.0 && epochs % GAP_CHECK_EPOCHS == 0 {
            let (primal, dual) = objectives(x, p, y, upper, &w, &alpha);
            if primal - dual <= gap_tolerance * primal.abs() {
                converged = true;
                break;
            }
        }
        if shrinking {
            pg_max_old = if pg_max_new <= 0.0 {
                f64::INFINITY
            } else {
                pg_max_new
            };
            pg_min_old = if pg_min_new >= 0.0 {
                f64::NEG_INFINITY
            } else {
                pg_min_new
            };
        }
    }
    DualSolution {
        w,
        alpha,
        epochs,
        converged,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn exact_params(c: f64) -> SvmParams {
        SvmParams {
            c,
            max_epochs: 100_000,
            tolerance: 1e-9,
            gap_tolerance: 0.0,
            standardize: false,
            ..SvmParams::default()
        }
    }

    /// Two Gaussian blobs in `dim` dimensions, centres at +-shift on every axis.
    pub(crate) fn blobs(n: usize, dim: usize, shift: f64, seed: u64) -> (Vec<f32>, Vec<bool>) {
        let mut rng = Rng::new(seed);
        let mut rows = Vec::with_capacity(n * dim);
        let mut labels = Vec::with_capacity(n);
        for i in 0..n {
            let pos = i % 2 == 0;
            let c = if pos { shift } else { -shift };
            for _ in 0..dim {
                rows.push((c + rng.normal()) as f32);
            }
            labels.push(pos);
        }
        (rows, labels)
    }

    #[test]
    fn two_points_without_bias_hand_solved() {
        // x = -1 (false), x = +1 (true): dual optimum alpha = 1/2 each, w = 1.
        let svm = LinearSvm::train(
            &[-1.0, 1.0],
            1,
            &[false, true],
            &SvmParams {
                bias_feature: 0.0,
                ..exact_params(10.0)
            },
        )
        .unwrap();
        assert!((svm.weights()[0] - 1.0).abs() < 1e-9);
        assert_eq!(svm.bias(), 0.0);
        // With C = 0.1 the alphas stop at the bound: w = 2 * 0.1 = 0.2.
        let svm = LinearSvm::train(
            &[-1.0, 1.0],
            1,
            &[false, true],
            &SvmParams {
                bias_feature: 0.0,
                ..exact_params(0.1)
            },
        )
        .unwrap();
        assert!((svm.weights()[0] - 0.2).abs() < 1e-12);
        assert_eq!(svm.report().bounded_support_vectors, 2);
    }

    #[test]
    fn symmetric_separable_data_gives_the_known_max_margin_plane() {
        // Positives have x0 >= 1 (one at exactly (1, 0)); negatives are their mirror images.
        // The hard-margin solution is w = (1, 0), bias 0: half-margin 1.
        let pos = [
            [1.0f32, 0.0],
            [1.5, 2.0],
            [2.0, -1.0],
            [3.0, 0.5],
            [1.2, -2.5],
        ];
        let mut rows = Vec::new();
        let mut labels = Vec::new();
        for p in pos {
            rows.extend_from_slice(&p);
            labels.push(true);
            rows.extend_from_slice(&[-p[0], -p[1]]);
            labels.push(false);
        }
        let svm = LinearSvm::train(&rows, 2, &labels, &exact_params(1000.0)).unwrap();
        assert!((svm.weights()[0] - 1.0).abs() < 1e-6, "{:?}", svm.weights());
        assert!(svm.weights()[1].abs() < 1e-6);
        assert!(svm.bias().abs() < 1e-6);
        assert_eq!(svm.report().train_accuracy, 1.0);
    }

    #[test]
    fn separates_separable_blobs_with_margin() {
        // Blobs at +-4 per axis in 5-D, clipped to be separable by the plane sum(x) = 0 with
        // margin: drop points with |sum x| < 2.
        let (raw, raw_labels) = blobs(2000, 5, 2.0, 1);
        let mut rows = Vec::new();
        let mut labels = Vec::new();
        for (r, &l) in raw.chunks_exact(5).zip(&raw_labels) {
            let s: f32 = r.iter().sum();
            if (s > 2.0 && l) || (s < -2.0 && !l) {
                rows.extend_from_slice(r);
                labels.push(l);
            }
        }
        let params = SvmParams {
            c: 1000.0,
            tolerance: 1e-6,
            gap_tolerance: 0.0,
            max_epochs: 20_000,
            ..SvmParams::default()
        };
        let svm = LinearSvm::train(&rows, 5, &labels, &params).unwrap();
        assert_eq!(svm.report().train_accuracy, 1.0);
        // Hard margin reached: every functional margin y f(x) >= 1 (up to the tolerance).
        let min_margin = rows
            .chunks_exact(5)
            .zip(&labels)
            .map(|(r, &l)| {
                let f = svm.decision(r).unwrap();
                if l { f } else { -f }
            })
            .fold(f64::INFINITY, f64::min);
        assert!(min_margin > 1.0 - 1e-4, "min margin {min_margin}");
        // No sample violates the margin, so the solution has no bounded support vectors.
        assert_eq!(svm.report().bounded_support_vectors, 0);
    }

    #[test]
    fn duality_gap_closes_on_overlapping_data() {
        let (rows, labels) = blobs(3000, 8, 0.4, 2);
        for shrinking in [true, false] {
            let params = SvmParams {
                c: 0.5,
                tolerance: 1e-5,
                gap_tolerance: 0.0,
                max_epochs: 10_000,
                shrinking,
                ..SvmParams::default()
            };
            let svm = LinearSvm::train(&rows, 8, &labels, &params).unwrap();
            let r = svm.report();
            assert!(r.converged);
            let gap = r.primal_objective - r.dual_objective;
            assert!(gap >= -1e-9, "negative gap {gap}");
            assert!(
                gap / r.primal_objective < 1e-5,
                "relative gap {}",
                gap / r.primal_objective
            );
        }
    }

    #[test]
    fn duality_gap_rule_stops_at_the_requested_gap() {
        // Large C on overlapping data: the projected-gradient rule is slow, the gap rule stops
        // as soon as the certified suboptimality is below 1e-3.
        let (rows, labels) = blobs(4000, 6, 0.3, 12);
        let params = SvmParams {
            c: 10.0,
            tolerance: 1e-6,
            gap_tolerance: 1e-3,
            max_epochs: 5000,
            ..SvmParams::default()
        };
        let svm = LinearSvm::train(&rows, 6, &labels, &params).unwrap();
        let r = svm.report();
        assert!(r.converged);
        assert_eq!(r.epochs % 5, 0, "stopped by the gap check");
        let gap = (r.primal_objective - r.dual_objective) / r.primal_objective;
        assert!((0.0..=1e-3).contains(&gap), "gap {gap}");
        // The exact optimum lies between dual and primal: compare with a tight solve.
        let tight = LinearSvm::train(
            &rows,
            6,
            &labels,
            &SvmParams {
                gap_tolerance: 1e-7,
                max_epochs: 100_000,
                ..params.clone()
            },
        )
        .unwrap();
        let opt = tight.report().primal_objective;
        assert!(r.primal_objective >= opt * (1.0 - 1e-6));
        assert!(r.primal_objective <= opt * (1.0 + 1e-3));
    }

    #[test]
    fn matches_brute_force_primal_minimum_on_small_data() {
        // 12 overlapping 2-D samples; reference optimum by a long subgradient descent with
        // averaged iterates on the primal objective over (w0, w1, w_bias).
        let (rows, labels) = blobs(12, 2, 0.5, 3);
        let c = 0.7;
        let svm = LinearSvm::train(&rows, 2, &labels, &exact_params(c)).unwrap();
        let primal = |w: &[f64; 3]| {
            let mut v = 0.5 * (w[0] * w[0] + w[1] * w[1] + w[2] * w[2]);
            for (r, &l) in rows.chunks_exact(2).zip(&labels) {
                let y = if l { 1.0 } else { -1.0 };
                let f = w[0] * r[0] as f64 + w[1] * r[1] as f64 + w[2];
                v += c * (1.0 - y * f).max(0.0);
            }
            v
        };
        let mut w = [0.0f64; 3];
        let mut best = f64::INFINITY;
        for t in 1..=400_000usize {
            let mut g = w;
            for (r, &l) in rows.chunks_exact(2).zip(&labels) {
                let y = if l { 1.0 } else { -1.0 };
                let f = w[0] * r[0] as f64 + w[1] * r[1] as f64 + w[2];
                if y * f < 1.0 {
                    g[0] -= c * y * r[0] as f64;
                    g[1] -= c * y * r[1] as f64;
                    g[2] -= c * y;
                }
            }
            let step = 0.5 / (t as f64).sqrt();
            for k in 0..3 {
                w[k] -= step * g[k];
            }
            best = best.min(primal(&w));
        }
        let ours = svm.report().primal_objective;
        let ours_direct = primal(&[svm.weights()[0], svm.weights()[1], svm.bias()]);
        assert!((ours - ours_direct).abs() < 1e-9);
        assert!(ours <= best + 1e-9, "ours {ours} brute {best}");
        assert!(best - ours < 1e-3, "ours {ours} brute {best}");
    }

    #[test]
    fn deterministic_for_a_seed() {
        let (rows, labels) = blobs(1000, 4, 0.5, 4);
        let p = SvmParams {
            seed: 42,
            ..SvmParams::default()
        };
        let a = LinearSvm::train(&rows, 4, &labels, &p).unwrap();
        let b = LinearSvm::train(&rows, 4, &labels, &p).unwrap();
        assert_eq!(a, b);
        let c = LinearSvm::train(
            &rows,
            4,
            &labels,
            &SvmParams {
                seed: 43,
                ..p.clone()
            },
        )
        .unwrap();
        assert_ne!(a.weights(), c.weights());
    }

    #[test]
    fn folded_decision_equals_standardised_decision() {
        let (mut rows, labels) = blobs(500, 3, 0.7, 5);
        // Put the features on very different scales.
        for r in rows.chunks_exact_mut(3) {
            r[0] = r[0] * 100.0 + 50.0;
            r[2] *= 0.01;
        }
        let svm = LinearSvm::train(&rows, 3, &labels, &SvmParams::default()).unwrap();
        let mut z = [0.0f64; 3];
        for r in rows.chunks_exact(3).take(50) {
            svm.standardizer().transform_into(r, &mut z);
            let reference: f64 = svm
                .standardized_weights()
                .iter()
                .zip(&z)
                .map(|(w, v)| w * v)
                .sum::<f64>()
                + svm.standardized_bias();
            assert!((svm.decision(r).unwrap() - reference).abs() < 1e-9);
        }
    }

    #[test]
    fn balanced_weights_raise_minority_recall() {
        // 10% positives, overlapping: balanced weighting must classify more positives right.
        let mut rng = Rng::new(9);
        let mut rows = Vec::new();
        let mut labels = Vec::new();
        for i in 0..2000 {
            let pos = i % 10 == 0;
            rows.push((if pos { 1.0 } else { -1.0 } + 1.5 * rng.normal()) as f32);
            labels.push(pos);
        }
        let recall = |cw| {
            let svm = LinearSvm::train(
                &rows,
                1,
                &labels,
                &SvmParams {
                    class_weight: cw,
                    ..SvmParams::default()
                },
            )
            .unwrap();
            let hits = rows
                .iter()
                .zip(&labels)
                .filter(|&(&x, &l)| l && svm.decision(&[x]).unwrap() > 0.0)
                .count();
            hits as f64 / 200.0
        };
        let uniform = recall(ClassWeight::Uniform);
        let balanced = recall(ClassWeight::Balanced);
        assert!(uniform < 0.2, "uniform recall {uniform}");
        assert!(balanced > 0.6, "balanced recall {balanced}");
    }

    #[test]
    fn rejects_bad_input() {
        let p = SvmParams::default();
        assert!(matches!(
            LinearSvm::train(&[1.0, 2.0], 1, &[true, true], &p),
            Err(LearnError::SingleClass { .. })
        ));
        assert!(matches!(
            LinearSvm::train(&[1.0, 2.0], 1, &[true], &p),
            Err(LearnError::LabelCountMismatch { .. })
        ));
        assert!(matches!(
            LinearSvm::train(&[1.0, f32::INFINITY], 1, &[true, false], &p),
            Err(LearnError::NonFinite { row: 1, column: 0 })
        ));
        assert!(matches!(
            LinearSvm::train(
                &[1.0, 2.0],
                1,
                &[true, false],
                &SvmParams {
                    c: 0.0,
                    ..p.clone()
                }
            ),
            Err(LearnError::InvalidParameter { name: "c", .. })
        ));
        let svm = LinearSvm::train(&[1.0, 2.0], 1, &[true, false], &p).unwrap();
        assert!(matches!(
            svm.decision(&[1.0, 2.0]),
            Err(LearnError::DimensionMismatch {
                expected: 1,
                got: 2
            })
        ));
    }

    #[test]
    fn json_round_trip_is_exact() {
        let (rows, labels) = blobs(300, 4, 0.5, 6);
        let svm = LinearSvm::train(&rows, 4, &labels, &SvmParams::default()).unwrap();
        let text = serde_json::to_string(&svm).unwrap();
        let back: LinearSvm = serde_json::from_str(&text).unwrap();
        assert_eq!(svm, back);
    }
}
