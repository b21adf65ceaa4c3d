//! Two-dimensional Gaussian kernel density estimate over normalised positions, with a
//! cross-validated bandwidth and a precomputed density table for request-time evaluation.
//!
//! The estimate over points `p_j`, `j = 1..N`, with isotropic bandwidth `h` is
//!
//! ```text
//! f(x, y) = 1 / (N 2 pi h^2) * sum_j exp(-((x - x_j)^2 + (y - y_j)^2) / (2 h^2))
//! ```
//!
//! a probability density over the plane (units: per unit area of the normalised [0, 1]^2
//! image square, where x = column / width and y = row / height).
//!
//! **Table.** [`Kde2d::table`] evaluates `f` at the `n x n` nodes `(i/(n-1), k/(n-1))` of
//! [0, 1]^2 by direct sums, using the separable factorisation
//! `exp(-(dx^2 + dy^2)/2h^2) = exp(-dx^2/2h^2) exp(-dy^2/2h^2)` and dropping only kernel terms
//! whose x or y factor is below the cut-off of [`TABLE_ABS_ERROR`]: every node of the table is
//! within [`TABLE_ABS_ERROR`] (1e-10, absolute, in density units) of the full direct sum. Rows
//! are computed in parallel, each in a fixed order, so the table is bitwise reproducible.
//! [`DensityTable::density`] interpolates bilinearly between nodes.
//!
//! **Bandwidth.** [`Bandwidth::CrossValidated`] picks, from a candidate grid, the `h` with the
//! largest mean held-out log-likelihood over k folds (folds are contiguous blocks of the input
//! order by default, so points from the same image stay together when the input is grouped by
//! image; see [`KdeParams::shuffle_folds`]). Held-out log-densities are exact sums over the
//! training fold's points near the query (a bucket grid with the same cut-off as the table),
//! falling back to an exact log-sum-exp over all training points when that local sum
//! underflows. The default grid is [`default_bandwidth_grid`]: 0.0025 * 2^(k/2), k = 0..=12,
//! i.e. 0.0025 to 0.16 in steps of sqrt(2). If the chosen bandwidth is at either end of the
//! grid ([`Kde2d::bandwidth_at_grid_edge`]), the optimum may lie outside it.

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::error::{LearnError, Result, check_positive};

mod cross_validation;

use cross_validation::cross_validate;

/// Bound (absolute, density units) on the difference between a table node and the exact
/// direct sum, from dropping negligible kernel terms.
pub const TABLE_ABS_ERROR: f64 = 1e-10;

/// The default candidate bandwidths: 0.0025 * 2^(k/2) for k = 0..=12 (0.0025 to 0.16, in
/// normalised image units). The report's model used 0.01.
pub fn default_bandwidth_grid() -> Vec<f64> {
    (0..=12)
        .map(|k| 0.0025 * 2f64.powf(k as f64 / 2.0))
        .collect()
}

/// How the bandwidth is chosen.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Bandwidth {
    /// A given bandwidth `h` (normalised units, > 0).
    Fixed(f64),
    /// Cross-validated log-likelihood over candidate bandwidths.
    CrossValidated {
        /// Candidate bandwidths (normalised units, each > 0).
        candidates: Vec<f64>,
        /// Number of folds (>= 2).
        folds: usize,
        /// Held-out points evaluated per fold (a seeded random subset when the fold is
        /// larger); bounds the cost of selection.
        max_queries_per_fold: usize,
    },
}

/// Parameters of [`Kde2d::fit`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct KdeParams {
    /// Bandwidth choice.
    pub bandwidth: Bandwidth,
    /// Assign points to folds at random instead of in contiguous blocks of input order.
    pub shuffle_folds: bool,
    /// Seed of fold shuffling and held-out subsampling.
    pub seed: u64,
}

impl Default for KdeParams {
    /// Cross-validated over [`default_bandwidth_grid`], 5 contiguous folds, at most 1000
    /// held-out queries per fold, seed 0.
    fn default() -> Self {
        Self {
            bandwidth: Bandwidth::CrossValidated {
                candidates: default_bandwidth_grid(),
                folds: 5,
                max_queries_per_fold: 1000,
            },
            shuffle_folds: false,
            seed: 0,
        }
    }
}

/// Cross-validation score of one candidate bandwidth.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BandwidthScore {
    /// Candidate bandwidth (normalised units).
    pub bandwidth: f64,
    /// Mean held-out natural-log density over all evaluated held-out points.
    pub mean_log_likelihood: f64,
}

/// A fitted 2-D Gaussian KDE: the points and the bandwidth. Deserialisation checks them.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "Kde2dFields")]
pub struct Kde2d {
    points: Vec<[f64; 2]>,
    bandwidth: f64,
    selection: Vec<BandwidthScore>,
}

/// The serialised form of [`Kde2d`], checked before use.
#[derive(Deserialize)]
struct Kde2dFields {
    points: Vec<[f64; 2]>,
    bandwidth: f64,
    selection: Vec<BandwidthScore>,
}

impl TryFrom<Kde2dFields> for Kde2d {
    type Error = LearnError;
    fn try_from(f: Kde2dFields) -> Result<Self> {
        if f.points.is_empty() || f.points.iter().flatten().any(|v| !v.is_finite()) {
            return Err(LearnError::InvalidModel(
                "KDE without points or with a non-finite point".into(),
            ));
        }
        if !(f.bandwidth.is_finite() && f.bandwidth > 0.0) {
            return Err(LearnError::InvalidModel(format!(
                "KDE bandwidth must be finite and > 0, got {}",
                f.bandwidth
            )));
        }
        Ok(Self {
            points: f.points,
            bandwidth: f.bandwidth,
            selection: f.selection,
        })
    }
}

/// Half-width (normalised units) beyond which one Gaussian factor `exp(-d^2/2h^2)` makes a
/// kernel term contribute less than `TABLE_ABS_ERROR` to a density value.
fn cutoff_radius(h: f64) -> f64 {
    let arg = 1.0 / (2.0 * std::f64::consts::PI * h * h * TABLE_ABS_ERROR);
    if arg <= 1.0 {
        0.0
    } else {
        h * (2.0 * arg.ln()).sqrt()
    }
}

impl Kde2d {
    /// Fits the estimate to `points` (normalised positions `[x, y]`, any finite values;
    /// usually in [0, 1]^2), choosing the bandwidth as `params` says.
    ///
    /// Errors: no points, non-finite points, invalid bandwidths or folds, fewer points than
    /// folds.
    pub fn fit(points: &[[f64; 2]], params: &KdeParams) -> Result<Self> {
        if points.is_empty() {
            return Err(LearnError::TooFewSamples {
                what: "kernel density estimation",
                needed: 1,
                got: 0,
            });
        }
        for (row, p) in points.iter().enumerate() {
            for (column, v) in p.iter().enumerate() {
                if !v.is_finite() {
                    return Err(LearnError::NonFinite { row, column });
                }
            }
        }
        let (bandwidth, selection) = match &params.bandwidth {
            Bandwidth::Fixed(h) => {
                check_positive("bandwidth", *h)?;
                (*h, Vec::new())
            }
            Bandwidth::CrossValidated {
                candidates,
                folds,
                max_queries_per_fold,
            } => {
                let scores = cross_validate(
                    points,
                    candidates,
                    *folds,
                    *max_queries_per_fold,
                    params.shuffle_folds,
                    params.seed,
                )?;
                let best = scores
                    .iter()
                    .copied()
                    .fold(None::<BandwidthScore>, |best, s| match best {
                        Some(b) if b.mean_log_likelihood >= s.mean_log_likelihood => Some(b),
                        _ => Some(s),
                    })
                    .map(|s| s.bandwidth)
                    .ok_or(LearnError::InvalidParameter {
                        name: "candidates",
                        reason: "no candidate bandwidths".into(),
                    })?;
                (best, scores)
            }
        };
        Ok(Self {
            points: points.to_vec(),
            bandwidth,
            selection,
        })
    }

    /// The bandwidth `h` (normalised units).
    pub fn bandwidth(&self) -> f64 {
        self.bandwidth
    }

    /// The training points.
    pub fn points(&self) -> &[[f64; 2]] {
        &self.points
    }

    /// Cross-validation scores of every candidate (empty for a fixed bandwidth).
    pub fn selection(&self) -> &[BandwidthScore] {
        &self.selection
    }

    /// Whether cross-validation chose the smallest or largest candidate (so the likelihood's
    /// maximum may lie outside the grid). `false` for a fixed bandwidth.
    pub fn bandwidth_at_grid_edge(&self) -> bool {
        let (lo, hi) = self
            .selection
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), s| {
                (lo.min(s.bandwidth), hi.max(s.bandwidth))
            });
        !self.selection.is_empty() && (self.bandwidth == lo || self.bandwidth == hi)
    }

    /// Exact density at `(x, y)` by the direct sum over all points (O(N); use a
    /// [`DensityTable`] at request time).
    pub fn density(&self, x: f64, y: f64) -> f64 {
        let h = self.bandwidth;
        let inv = -0.5 / (h * h);
        let s: f64 = self
            .points
            .iter()
            .map(|p| {
                let (dx, dy) = (x - p[0], y - p[1]);
                ((dx * dx + dy * dy) * inv).exp()
            })
            .sum();
        s / (self.points.len() as f64 * 2.0 * std::f64::consts::PI * h * h)
    }

    /// Builds the `nodes x nodes` table of exact densities over [0, 1]^2 (see the module
    /// documentation). `nodes` must be in 2..=4096; 256 is a good default.
    pub fn table(&self, nodes: usize) -> Result<DensityTable> {
        if !(2..=4096).contains(&nodes) {
            return Err(LearnError::InvalidParameter {
                name: "nodes",
                reason: format!("must be in 2..=4096, got {nodes}"),
            });
        }
        let h = self.bandwidth;
        let inv = -0.5 / (h * h);
        let radius = cutoff_radius(h);
        let step = 1.0 / (nodes - 1) as f64;
        let mut pts = self.points.clone();
        pts.sort_by(|a, b| a[1].total_cmp(&b[1]).then(a[0].total_cmp(&b[0])));
        // Per point: the node columns within the cut-off and their x factors.
        let mut col_start = Vec::with_capacity(pts.len());
        let mut gx_offset = Vec::with_capacity(pts.len() + 1);
        let mut gx = Vec::new();
        gx_offset.push(0usize);
        for p in &pts {
            let (lo, hi) = node_range(p[0], radius, step, nodes);
            col_start.push(lo);
            for i in lo..hi {
                let dx = i as f64 * step - p[0];
                gx.push((dx * dx * inv).exp());
            }
            gx_offset.push(gx.len());
        }
        let norm = 1.0 / (pts.len() as f64 * 2.0 * std::f64::consts::PI * h * h);
        let mut values = vec![0.0f64; nodes * nodes];
        values
            .par_chunks_mut(nodes)
            .enumerate()
            .for_each(|(k, row)| {
                let y = k as f64 * step;
                let first = pts.partition_point(|p| p[1] < y - radius);
                let last = pts.partition_point(|p| p[1] <= y + radius);
                for j in first..last {
                    let dy = y - pts[j][1];
                    let gy = (dy * dy * inv).exp();
                    let factors = &gx[gx_offset[j]..gx_offset[j + 1]];
                    let lo = col_start[j];
                    for (v, &g) in row[lo..lo + factors.len()].iter_mut().zip(factors) {
                        *v += gy * g;
                    }
                }
                for v in row.iter_mut() {
                    *v *= norm;
                }
            });
        Ok(DensityTable {
            nodes,
            bandwidth: h,
            points: pts.len(),
            values,
        })
    }
}

/// Node indices `lo..hi` whose coordinate `i * step` lies within `radius` of `c`.
fn node_range(c: f64, radius: f64, step: f64, nodes: usize) -> (usize, usize) {
    let lo = ((c - radius) / step).ceil().max(0.0);
    let hi = ((c + radius) / step).floor() + 1.0;
    let lo = (lo as usize).min(nodes);
    let hi = if hi <= 0.0 {
        0
    } else {
        (hi as usize).min(nodes)
    };
    (lo, hi.max(lo))
}

/// Densities of a [`Kde2d`] at the nodes of a regular grid over [0, 1]^2, with bilinear
/// interpolation between nodes. Deserialisation checks the shape and values.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "DensityTableFields")]
pub struct DensityTable {
    nodes: usize,
    bandwidth: f64,
    points: usize,
    values: Vec<f64>,
}

/// The serialised form of [`DensityTable`], checked before use.
#[derive(Deserialize)]
struct DensityTableFields {
    nodes: usize,
    bandwidth: f64,
    points: usize,
    values: Vec<f64>,
}

impl TryFrom<DensityTableFields> for DensityTable {
    type Error = LearnError;
    fn try_from(f: DensityTableFields) -> Result<Self> {
        if !(2..=4096).contains(&f.nodes) || f.values.len() != f.nodes * f.nodes {
            return Err(LearnError::InvalidModel(format!(
                "density table of {} nodes per side has {} values",
                f.nodes,
                f.values.len()
            )));
        }
        if !(f.bandwidth.is_finite() && f.bandwidth > 0.0)
            || f.values.iter().any(|v| !(v.is_finite() && *v >= 0.0))
        {
            return Err(LearnError::InvalidModel(
                "density table with a non-positive bandwidth or a negative or non-finite value"
                    .into(),
            ));
        }
        Ok(Self {
            nodes: f.nodes,
            bandwidth: f.bandwidth,
            points: f.points,
            values: f.values,
        })
    }
}

impl DensityTable {
    /// Density at normalised position `(x, y)` (x = column / width, y = row / height), by
    /// bilinear interpolation between the four surrounding nodes. Positions outside [0, 1] are
    /// clamped to the border; non-finite positions give 0. Constant time.
    pub fn density(&self, x: f64, y: f64) -> f64 {
        if !(x.is_finite() && y.is_finite()) || self.nodes < 2 {
            return 0.0;
        }
        let n = self.nodes;
        let last = (n - 1) as f64;
        let fx = x.clamp(0.0, 1.0) * last;
        let fy = y.clamp(0.0, 1.0) * last;
        let ix = (fx.floor() as usize).min(n - 2);
        let iy = (fy.floor() as usize).min(n - 2);
        let (tx, ty) = (fx - ix as f64, fy - iy as f64);
        let v = |i: usize, k: usize| self.values.get(k * n + i).copied().unwrap_or(0.0);
        let top = v(ix, iy) * (1.0 - tx) + v(ix + 1, iy) * tx;
        let bottom = v(ix, iy + 1) * (1.0 - tx) + v(ix + 1, iy + 1) * tx;
        top * (1.0 - ty) + bottom * ty
    }

    /// Density at node `(i, k)`, i.e. at position `(i/(n-1), k/(n-1))`; `None` outside the
    /// table.
    pub fn node(&self, i: usize, k: usize) -> Option<f64> {
        if i < self.nodes && k < self.nodes {
            self.values.get(k * self.nodes + i).copied()
        } else {
            None
        }
    }

    /// Nodes per side.
    pub fn nodes(&self) -> usize {
        self.nodes
    }

    /// The bandwidth the table was built with (normalised units).
    pub fn bandwidth(&self) -> f64 {
        self.bandwidth
    }

    /// Number of training points behind the table.
    pub fn points(&self) -> usize {
        self.points
    }

    /// Largest node value (density units): divide by it to map densities to [0, 1].
    pub fn max_density(&self) -> f64 {
        self.values.iter().copied().fold(0.0, f64::max)
    }

    /// Node values, row-major: `values[k * nodes + i]` is the density at `(i/(n-1), k/(n-1))`.
    pub fn values(&self) -> &[f64] {
        &self.values
    }
}

#[cfg(test)]
mod tests;
