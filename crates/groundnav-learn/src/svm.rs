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
mod tests;
