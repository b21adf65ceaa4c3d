//! Bandwidth selection by k-fold cross-validation: held-out log-densities summed over the
//! training fold's points near each query (a bucket grid with the table's cut-off), with an
//! exact log-sum-exp fallback far from every point.

use rayon::prelude::*;

use super::{BandwidthScore, cutoff_radius};
use crate::error::{LearnError, Result, check_positive};
use crate::fastmath::exp_f64;
use crate::rng::Rng;

/// Points bucketed on a square grid of cell size `cell` for neighbourhood sums.
pub(super) struct Buckets {
    x0: f64,
    y0: f64,
    cell: f64,
    nx: usize,
    ny: usize,
    start: Vec<usize>,
    pts: Vec<[f64; 2]>,
}

impl Buckets {
    pub(super) fn new(points: &[[f64; 2]], cell: f64) -> Self {
        let (mut x0, mut y0, mut x1, mut y1) = (f64::MAX, f64::MAX, f64::MIN, f64::MIN);
        for p in points {
            x0 = x0.min(p[0]);
            y0 = y0.min(p[1]);
            x1 = x1.max(p[0]);
            y1 = y1.max(p[1]);
        }
        // At most 512 cells per side; at least one.
        let cell = cell.max((x1 - x0).max(y1 - y0) / 512.0).max(1e-12);
        let nx = (((x1 - x0) / cell).floor() as usize + 1).min(512);
        let ny = (((y1 - y0) / cell).floor() as usize + 1).min(512);
        let cell_of = |p: &[f64; 2]| {
            let cx = (((p[0] - x0) / cell) as usize).min(nx - 1);
            let cy = (((p[1] - y0) / cell) as usize).min(ny - 1);
            cy * nx + cx
        };
        let mut count = vec![0usize; nx * ny + 1];
        for p in points {
            count[cell_of(p) + 1] += 1;
        }
        for i in 1..count.len() {
            count[i] += count[i - 1];
        }
        let mut fill = count.clone();
        let mut pts = vec![[0.0; 2]; points.len()];
        for p in points {
            let c = cell_of(p);
            pts[fill[c]] = *p;
            fill[c] += 1;
        }
        Self {
            x0,
            y0,
            cell,
            nx,
            ny,
            start: count,
            pts,
        }
    }

    /// Sum of `exp(-d^2/2h^2)` over the points in the cells within `radius` of `q`.
    pub(super) fn local_sum(&self, q: [f64; 2], radius: f64, inv: f64) -> f64 {
        let cells = |c: f64, c0: f64, n: usize| {
            let lo = ((c - radius - c0) / self.cell).floor().max(0.0) as usize;
            let hi = ((c + radius - c0) / self.cell).floor();
            if hi < 0.0 {
                (1, 0)
            } else {
                (lo, (hi as usize).min(n - 1))
            }
        };
        let (cx0, cx1) = cells(q[0], self.x0, self.nx);
        let (cy0, cy1) = cells(q[1], self.y0, self.ny);
        let mut s = 0.0;
        if cx0 > cx1 || cy0 > cy1 {
            return 0.0;
        }
        // Four lane accumulators and the vectorisable exp: this loop is the cost of the
        // bandwidth selection.
        let mut acc = [0.0f64; 4];
        for cy in cy0..=cy1 {
            let a = self.start[cy * self.nx + cx0];
            let b = self.start[cy * self.nx + cx1 + 1];
            let pts = &self.pts[a..b];
            let mut quads = pts.chunks_exact(4);
            for quad in &mut quads {
                for (lane, p) in acc.iter_mut().zip(quad) {
                    let (dx, dy) = (q[0] - p[0], q[1] - p[1]);
                    *lane += exp_f64((dx * dx + dy * dy) * inv);
                }
            }
            for p in quads.remainder() {
                let (dx, dy) = (q[0] - p[0], q[1] - p[1]);
                s += exp_f64((dx * dx + dy * dy) * inv);
            }
        }
        s + (acc[0] + acc[1]) + (acc[2] + acc[3])
    }
}

/// Exact natural-log KDE density at `q` over `train`, using `buckets` for the local sum.
pub(super) fn log_density(q: [f64; 2], train: &[[f64; 2]], buckets: &Buckets, h: f64) -> f64 {
    let inv = -0.5 / (h * h);
    let log_norm = -(train.len() as f64 * 2.0 * std::f64::consts::PI * h * h).ln();
    let s = buckets.local_sum(q, cutoff_radius(h), inv);
    if s > 1e-250 {
        return s.ln() + log_norm;
    }
    // Far from every point: exact log-sum-exp over all of them.
    let mut m = f64::NEG_INFINITY;
    for p in train {
        let (dx, dy) = (q[0] - p[0], q[1] - p[1]);
        m = m.max((dx * dx + dy * dy) * inv);
    }
    let s: f64 = train
        .iter()
        .map(|p| {
            let (dx, dy) = (q[0] - p[0], q[1] - p[1]);
            ((dx * dx + dy * dy) * inv - m).exp()
        })
        .sum();
    m + s.ln() + log_norm
}

pub(super) fn cross_validate(
    points: &[[f64; 2]],
    candidates: &[f64],
    folds: usize,
    max_queries: usize,
    shuffle: bool,
    seed: u64,
) -> Result<Vec<BandwidthScore>> {
    if candidates.is_empty() {
        return Err(LearnError::InvalidParameter {
            name: "candidates",
            reason: "no candidate bandwidths".into(),
        });
    }
    for &h in candidates {
        check_positive("candidates", h)?;
    }
    if folds < 2 {
        return Err(LearnError::InvalidParameter {
            name: "folds",
            reason: format!("must be at least 2, got {folds}"),
        });
    }
    if max_queries == 0 {
        return Err(LearnError::InvalidParameter {
            name: "max_queries_per_fold",
            reason: "must be at least 1".into(),
        });
    }
    let n = points.len();
    if n < folds {
        return Err(LearnError::TooFewSamples {
            what: "bandwidth cross-validation",
            needed: folds,
            got: n,
        });
    }
    let mut rng = Rng::new(seed);
    let mut order: Vec<usize> = (0..n).collect();
    if shuffle {
        rng.shuffle(&mut order);
    }
    // Fold f holds order[f n / folds .. (f+1) n / folds].
    let mut totals = vec![0.0f64; candidates.len()];
    let mut count = 0usize;
    for f in 0..folds {
        let (a, b) = (f * n / folds, (f + 1) * n / folds);
        let held: Vec<[f64; 2]> = order[a..b].iter().map(|&i| points[i]).collect();
        let train: Vec<[f64; 2]> = order[..a]
            .iter()
            .chain(&order[b..])
            .map(|&i| points[i])
            .collect();
        let queries: Vec<[f64; 2]> = if held.len() > max_queries {
            rng.sample_indices(held.len(), max_queries)
                .into_iter()
                .map(|i| held[i])
                .collect()
        } else {
            held
        };
        count += queries.len();
        for (total, &h) in totals.iter_mut().zip(candidates) {
            let buckets = Buckets::new(&train, cutoff_radius(h));
            let s: f64 = queries
                .par_iter()
                .map(|&q| log_density(q, &train, &buckets, h))
                .collect::<Vec<f64>>()
                .iter()
                .sum();
            *total += s;
        }
    }
    Ok(candidates
        .iter()
        .zip(&totals)
        .map(|(&bandwidth, &t)| BandwidthScore {
            bandwidth,
            mean_log_likelihood: t / count as f64,
        })
        .collect())
}
