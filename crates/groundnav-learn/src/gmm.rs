//! Gaussian mixture with full covariances, fitted by expectation–maximisation.
//!
//! Made for one job per frame: fit a 5-component mixture to the RGBXY values of a mask's pixels
//! and score every pixel, within a few milliseconds. Hence:
//!
//! - a **fixed iteration budget** ([`GmmParams::iterations`]): the model after that many EM
//!   steps is returned with its log-likelihood trace; running out of iterations is not an
//!   error;
//! - **k-means++ seeding** (seeded, optionally followed by Lloyd steps, on a random subset of
//!   at most 4096 of the fit points; the initial model is the M-step of the hard assignment of
//!   that subset), or a **warm start** from a previous model (e.g. the previous frame's);
//! - fitting on a seeded, stratified random **subsample** ([`GmmParams::max_fit_points`]: one
//!   point drawn from each of that many equal runs of consecutive points, so pixels in raster
//!   order are sampled evenly over the image);
//! - **covariance regularisation**: `reg_covar` is added to every covariance diagonal (as
//!   scikit-learn does); if a covariance is still not positive definite, a growing jitter is
//!   added until its Cholesky factorisation succeeds;
//! - **fast scoring**: per component the inverse Cholesky factor `L^-1` and
//!   `ln w - D/2 ln 2 pi - ln |L|` are precomputed, points are processed in blocks of 8 in
//!   single precision with vectorisable `exp`/`ln`, in parallel with rayon. The fit works on the
//!   data centred on the subsample mean, so single precision loses nothing to large offsets
//!   (such as pixel coordinates).
//!
//! A component that loses all its points during EM (total responsibility below 1e-6 points) is
//! reset to the subsample's mean and covariance with weight 1e-6 / n, so the model stays finite.
//! The log-likelihood trace is computed with single-precision responsibilities; it is
//! non-decreasing up to rounding (about 1e-6 per point).

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::error::{LearnError, Result};
use crate::lanes::F8;
use crate::mixture_kernels::{ScoringTables, score_chunk};
use crate::rng::Rng;

mod em;
mod factors;

use em::{
    check_rows_shape, covariance_of, e_step, hard_assignments, kmeans, m_step, stratified_sample,
    to_blocks,
};
use factors::compute_factors;

/// Points per parallel task when scoring.
const SCORE_CHUNK_POINTS: usize = 4096;
/// Points used for seeding (k-means++ and the Lloyd steps) and the fallback covariance.
const SEED_POINTS: usize = 4096;

/// Parameters of [`Gmm::fit`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GmmParams {
    /// Number of mixture components `K` (>= 1). Ignored (taken from the model) with a warm
    /// start.
    pub components: usize,
    /// EM iterations to run (0 returns the initial model).
    pub iterations: usize,
    /// Added to every covariance diagonal (data units squared, >= 0).
    pub reg_covar: f64,
    /// Lloyd (k-means) iterations after k-means++ seeding, before EM (0 = seeding only).
    pub kmeans_iterations: usize,
    /// Fit on a seeded stratified subsample of at most this many points (>= `components`).
    pub max_fit_points: usize,
    /// Seed of subsampling and k-means++.
    pub seed: u64,
}

impl Default for GmmParams {
    /// 5 components, 10 EM iterations, `reg_covar` 1e-6, 2 Lloyd iterations, at most 20,000
    /// fit points, seed 0.
    fn default() -> Self {
        Self {
            components: 5,
            iterations: 10,
            reg_covar: 1e-6,
            kmeans_iterations: 2,
            max_fit_points: 20_000,
            seed: 0,
        }
    }
}

/// The parameters that define a mixture (also its serialised form).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct GmmParts {
    dim: usize,
    weights: Vec<f64>,
    means: Vec<f64>,
    covariances: Vec<f64>,
}

/// Quantities precomputed from [`GmmParts`] for evaluation.
#[derive(Debug, Clone, PartialEq)]
struct Factors {
    /// Lower Cholesky factors `L` of the covariances, K x D x D row-major.
    chol: Vec<f64>,
    /// `ln w_k - D/2 ln(2 pi) - sum ln L_ii` per component.
    log_norm: Vec<f64>,
    /// Single-precision tables of the scoring kernels.
    tables: ScoringTables,
}

/// A Gaussian mixture `p(x) = sum_k w_k N(x; mu_k, Sigma_k)` over `D`-dimensional points.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "GmmParts", into = "GmmParts")]
pub struct Gmm {
    parts: GmmParts,
    factors: Factors,
}

impl From<Gmm> for GmmParts {
    fn from(g: Gmm) -> Self {
        g.parts
    }
}

impl TryFrom<GmmParts> for Gmm {
    type Error = LearnError;
    fn try_from(p: GmmParts) -> Result<Self> {
        Gmm::new(p.dim, p.weights, p.means, p.covariances)
    }
}

/// Result of [`Gmm::fit`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GmmFit {
    /// The mixture after the last EM iteration.
    pub model: Gmm,
    /// Mean per-point natural-log likelihood on the fit points: element 0 for the initial
    /// model, element `i` after `i` EM iterations (length `iterations + 1`).
    pub log_likelihood: Vec<f64>,
    /// Number of points the model was fitted on (after subsampling).
    pub fit_points: usize,
}

impl Gmm {
    /// A mixture from its parameters: `weights` (K values, each >= 0, summing to 1 within
    /// 1e-6), `means` (K x D, row-major) and `covariances` (K matrices of D x D, row-major;
    /// the lower triangle is used, so they must be symmetric positive definite).
    ///
    /// Errors: inconsistent lengths, non-finite values, bad weights, a covariance that is not
    /// positive definite.
    pub fn new(
        dim: usize,
        weights: Vec<f64>,
        means: Vec<f64>,
        covariances: Vec<f64>,
    ) -> Result<Self> {
        if dim == 0 {
            return Err(LearnError::ZeroDimension);
        }
        let k = weights.len();
        if k == 0 || means.len() != k * dim || covariances.len() != k * dim * dim {
            return Err(LearnError::InvalidModel(format!(
                "{k} weights, {} mean values and {} covariance values do not fit dimension {dim}",
                means.len(),
                covariances.len()
            )));
        }
        if weights
            .iter()
            .chain(&means)
            .chain(&covariances)
            .any(|v| !v.is_finite())
        {
            return Err(LearnError::InvalidModel("non-finite parameter".into()));
        }
        let total: f64 = weights.iter().sum();
        if weights.iter().any(|&w| w < 0.0) || (total - 1.0).abs() > 1e-6 {
            return Err(LearnError::InvalidModel(format!(
                "weights must be >= 0 and sum to 1, they sum to {total}"
            )));
        }
        let parts = GmmParts {
            dim,
            weights,
            means,
            covariances,
        };
        let factors = compute_factors(&parts)?;
        Ok(Self { parts, factors })
    }

    /// Point dimension `D`.
    pub fn dim(&self) -> usize {
        self.parts.dim
    }

    /// Number of components `K`.
    pub fn components(&self) -> usize {
        self.parts.weights.len()
    }

    /// Mixture weights (K values summing to 1).
    pub fn weights(&self) -> &[f64] {
        &self.parts.weights
    }

    /// Mean of component `k` (D values), `None` if `k >= K`.
    pub fn mean(&self, k: usize) -> Option<&[f64]> {
        let d = self.parts.dim;
        self.parts.means.get(k * d..(k + 1) * d)
    }

    /// Covariance of component `k` (D x D, row-major, data units squared), `None` if
    /// `k >= K`.
    pub fn covariance(&self, k: usize) -> Option<&[f64]> {
        let d = self.parts.dim;
        self.parts.covariances.get(k * d * d..(k + 1) * d * d)
    }

    /// Natural-log density `ln p(x)` of one point, in double precision.
    pub fn log_likelihood(&self, point: &[f32]) -> Result<f64> {
        let d = self.parts.dim;
        if point.len() != d {
            return Err(LearnError::DimensionMismatch {
                expected: d,
                got: point.len(),
            });
        }
        let mut terms = Vec::with_capacity(self.components());
        let mut z = vec![0.0f64; d];
        for c in 0..self.components() {
            let l = &self.factors.chol[c * d * d..(c + 1) * d * d];
            let mu = &self.parts.means[c * d..(c + 1) * d];
            // Solve L z = x - mu.
            let mut q = 0.0;
            for i in 0..d {
                let mut s = point[i] as f64 - mu[i];
                for j in 0..i {
                    s -= l[i * d + j] * z[j];
                }
                z[i] = s / l[i * d + i];
                q += z[i] * z[i];
            }
            terms.push(self.factors.log_norm[c] - 0.5 * q);
        }
        let m = terms.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        if m == f64::NEG_INFINITY {
            return Ok(m);
        }
        Ok(m + terms.iter().map(|t| (t - m).exp()).sum::<f64>().ln())
    }

    /// `ln p(x)` of every point of `data` (row-major, [`Self::dim`] values per point) into
    /// `out` (one value per point), in single precision, in parallel. Absolute error against
    /// [`Self::log_likelihood`] is about 1e-5 for points within a few standard deviations of a
    /// component. Non-finite inputs give non-finite outputs (not checked, for speed).
    ///
    /// Errors: `data.len() != out.len() * dim`.
    pub fn score_into(&self, data: &[f32], out: &mut [f32]) -> Result<()> {
        let d = self.parts.dim;
        if data.len() != out.len() * d {
            return Err(LearnError::InvalidParameter {
                name: "out",
                reason: format!(
                    "{} data values of dimension {d} need {} outputs, got {}",
                    data.len(),
                    data.len() / d,
                    out.len()
                ),
            });
        }
        let tables = &self.factors.tables;
        out.par_chunks_mut(SCORE_CHUNK_POINTS)
            .zip(data.par_chunks(SCORE_CHUNK_POINTS * d))
            .for_each(|(o, x)| score_chunk(d, tables, x, o));
        Ok(())
    }

    /// [`Self::score_into`] into a new vector. Errors: ragged `data`.
    pub fn score_all(&self, data: &[f32]) -> Result<Vec<f32>> {
        let d = self.parts.dim;
        if !data.len().is_multiple_of(d) {
            return Err(LearnError::RaggedRows {
                len: data.len(),
                dim: d,
            });
        }
        let mut out = vec![0.0f32; data.len() / d];
        self.score_into(data, &mut out)?;
        Ok(out)
    }

    /// Fits a mixture to `data` (row-major, `dim` values per point) by EM, starting from
    /// k-means++ seeds or from `warm` (whose component count is then used). See the module
    /// documentation.
    ///
    /// Errors: ragged data, a non-finite value among the (subsampled) fit points, fewer points
    /// than components, invalid parameters, a warm model of another dimension, a covariance
    /// that cannot be regularised.
    pub fn fit(data: &[f32], dim: usize, params: &GmmParams, warm: Option<&Gmm>) -> Result<GmmFit> {
        // Shape only: finiteness is checked on the subsampled fit points below.
        let n_all = check_rows_shape(data, dim)?;
        let k = warm.map_or(params.components, Gmm::components);
        if k == 0 {
            return Err(LearnError::InvalidParameter {
                name: "components",
                reason: "must be at least 1".into(),
            });
        }
        if !(params.reg_covar.is_finite() && params.reg_covar >= 0.0) {
            return Err(LearnError::InvalidParameter {
                name: "reg_covar",
                reason: format!("must be finite and >= 0, got {}", params.reg_covar),
            });
        }
        if params.max_fit_points < k {
            return Err(LearnError::InvalidParameter {
                name: "max_fit_points",
                reason: format!("must be at least the number of components {k}"),
            });
        }
        if let Some(w) = warm
            && w.dim() != dim
        {
            return Err(LearnError::WarmStartMismatch {
                components: k,
                dim,
                got_components: w.components(),
                got_dim: w.dim(),
            });
        }
        if n_all < k {
            return Err(LearnError::TooFewSamples {
                what: "a Gaussian mixture (one per component)",
                needed: k,
                got: n_all,
            });
        }
        let mut rng = Rng::new(params.seed);
        let selected: Vec<usize> = if n_all > params.max_fit_points {
            stratified_sample(n_all, params.max_fit_points, &mut rng)
        } else {
            (0..n_all).collect()
        };
        let n = selected.len();
        // Centre on the subsample mean.
        let mut offset = vec![0.0f64; dim];
        for &i in &selected {
            for (j, (o, &v)) in offset
                .iter_mut()
                .zip(&data[i * dim..(i + 1) * dim])
                .enumerate()
            {
                if !v.is_finite() {
                    return Err(LearnError::NonFinite { row: i, column: j });
                }
                *o += v as f64;
            }
        }
        for o in &mut offset {
            *o /= n as f64;
        }
        let mut rows = Vec::with_capacity(n * dim);
        for &i in &selected {
            for (&v, &o) in data[i * dim..(i + 1) * dim].iter().zip(&offset) {
                rows.push((v as f64 - o) as f32);
            }
        }
        let blocked = to_blocks(&rows, dim);
        // Seeding (k-means++, Lloyd steps, hard assignment, first M-step) and the fallback
        // covariance use a random subset of at most SEED_POINTS fit points.
        let seed_rows: Vec<f32> = if n > SEED_POINTS {
            rng.sample_indices(n, SEED_POINTS)
                .into_iter()
                .flat_map(|i| rows[i * dim..(i + 1) * dim].iter().copied())
                .collect()
        } else {
            rows.clone()
        };
        let global_cov = covariance_of(&seed_rows, dim);

        let mut model = match warm {
            Some(w) => {
                let mut means = w.parts.means.clone();
                for (m, o) in means.iter_mut().zip(offset.iter().cycle()) {
                    *m -= o;
                }
                GmmParts {
                    dim,
                    weights: w.parts.weights.clone(),
                    means,
                    covariances: w.parts.covariances.clone(),
                }
            }
            None => {
                let centres = kmeans(&seed_rows, dim, k, params.kmeans_iterations, &mut rng);
                let seed_blocks = to_blocks(&seed_rows, dim);
                let resp = hard_assignments(&seed_blocks, &centres, k);
                m_step(&seed_blocks, &resp, k, params.reg_covar, &global_cov)?
            }
        };
        let mut factors = compute_factors(&model)?;
        let mut resp = vec![F8::default(); blocked.blocks() * k];
        let mut trace = Vec::with_capacity(params.iterations + 1);
        for _ in 0..params.iterations {
            trace.push(e_step(&factors, &blocked, k, Some(&mut resp)) / n as f64);
            model = m_step(&blocked, &resp, k, params.reg_covar, &global_cov)?;
            factors = compute_factors(&model)?;
        }
        trace.push(e_step(&factors, &blocked, k, None) / n as f64);
        for (m, o) in model.means.iter_mut().zip(offset.iter().cycle()) {
            *m += o;
        }
        let factors = compute_factors(&model)?;
        Ok(GmmFit {
            model: Gmm {
                parts: model,
                factors,
            },
            log_likelihood: trace,
            fit_points: n,
        })
    }
}

#[cfg(test)]
mod tests;
