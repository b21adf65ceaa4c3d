//! The steps of the EM fit: stratified subsampling, the blocked layout of the fit points,
//! k-means++ seeding with Lloyd steps, and the E and M steps with covariance regularisation.

use rayon::prelude::*;

use super::factors::cholesky;
use super::{Factors, GmmParts};
use crate::error::{LearnError, Result};
use crate::lanes::{F8, LANES};
use crate::mixture_kernels::{e_step_chunk, moments_chunk, scatter_chunk};
use crate::rng::Rng;

/// Blocks per parallel task when fitting.
const FIT_CHUNK_BLOCKS: usize = 128;

/// Total responsibility (in points) below which a component counts as dead.
const DEAD_COMPONENT: f64 = 1e-6;

/// Fit data in blocks of 8 points, structure of arrays: block b, dimension d is
/// `x[b * dim + d]`, one value per lane. Padding lanes hold 0.
pub(super) struct Blocked {
    dim: usize,
    n: usize,
    x: Vec<F8>,
}

impl Blocked {
    pub(super) fn blocks(&self) -> usize {
        self.x.len() / self.dim
    }
    /// Valid lanes of block `b`.
    pub(super) fn valid(&self, b: usize) -> usize {
        (self.n - b * LANES).min(LANES)
    }
}

/// `m` indices of `0..n` (m < n), one drawn uniformly from each of `m` consecutive strata
/// `[s n / m, (s + 1) n / m)`: sorted (so gathering them reads memory in order) and spread
/// evenly over the input (for pixels in raster order, over the image).
pub(super) fn stratified_sample(n: usize, m: usize, rng: &mut Rng) -> Vec<usize> {
    (0..m)
        .map(|s| {
            let (a, b) = (s * n / m, (s + 1) * n / m);
            a + rng.below(b - a)
        })
        .collect()
}

/// Number of rows of `data` after checking only its shape (not finiteness).
pub(super) fn check_rows_shape(data: &[f32], dim: usize) -> Result<usize> {
    if dim == 0 {
        return Err(LearnError::ZeroDimension);
    }
    if !data.len().is_multiple_of(dim) {
        return Err(LearnError::RaggedRows {
            len: data.len(),
            dim,
        });
    }
    Ok(data.len() / dim)
}

pub(super) fn to_blocks(rows: &[f32], dim: usize) -> Blocked {
    let n = rows.len() / dim;
    let nb = n.div_ceil(LANES);
    let mut x = vec![F8::default(); nb * dim];
    for (i, p) in rows.chunks_exact(dim).enumerate() {
        let (b, l) = (i / LANES, i % LANES);
        for (d, &v) in p.iter().enumerate() {
            x[b * dim + d].0[l] = v;
        }
    }
    Blocked { dim, n, x }
}

/// Population covariance (D x D) of row-major `rows` (already centred on their mean).
pub(super) fn covariance_of(rows: &[f32], dim: usize) -> Vec<f64> {
    let n = (rows.len() / dim).max(1);
    let mut c = vec![0.0f64; dim * dim];
    for p in rows.chunks_exact(dim) {
        for i in 0..dim {
            for j in 0..=i {
                c[i * dim + j] += p[i] as f64 * p[j] as f64;
            }
        }
    }
    for i in 0..dim {
        for j in 0..=i {
            let v = c[i * dim + j] / n as f64;
            c[i * dim + j] = v;
            c[j * dim + i] = v;
        }
    }
    c
}

pub(super) fn squared_distance(a: &[f32], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(&x, &c)| {
            let d = x as f64 - c;
            d * d
        })
        .sum()
}

pub(super) fn nearest(p: &[f32], centres: &[f64], dim: usize) -> usize {
    let mut best = (0, f64::INFINITY);
    for (c, centre) in centres.chunks_exact(dim).enumerate() {
        let d = squared_distance(p, centre);
        if d < best.1 {
            best = (c, d);
        }
    }
    best.0
}

/// k-means++ seeding (Arthur and Vassilvitskii) followed by `iterations` Lloyd steps.
/// Returns K x D centres.
pub(super) fn kmeans(
    rows: &[f32],
    dim: usize,
    k: usize,
    iterations: usize,
    rng: &mut Rng,
) -> Vec<f64> {
    let n = rows.len() / dim;
    let point = |i: usize| &rows[i * dim..(i + 1) * dim];
    let mut centres: Vec<f64> = point(rng.below(n)).iter().map(|&v| v as f64).collect();
    let mut d2: Vec<f64> = (0..n)
        .map(|i| squared_distance(point(i), &centres[..dim]))
        .collect();
    for _ in 1..k {
        let total: f64 = d2.iter().sum();
        let chosen = if total > 0.0 {
            let r = rng.next_f64() * total;
            let mut acc = 0.0;
            d2.iter()
                .position(|&d| {
                    acc += d;
                    acc >= r
                })
                .unwrap_or(n - 1)
        } else {
            rng.below(n)
        };
        let start = centres.len();
        centres.extend(point(chosen).iter().map(|&v| v as f64));
        for (i, d) in d2.iter_mut().enumerate() {
            *d = d.min(squared_distance(point(i), &centres[start..]));
        }
    }
    for _ in 0..iterations {
        let mut sums = vec![0.0f64; k * dim];
        let mut counts = vec![0usize; k];
        for p in rows.chunks_exact(dim) {
            let c = nearest(p, &centres, dim);
            counts[c] += 1;
            for (s, &v) in sums[c * dim..(c + 1) * dim].iter_mut().zip(p) {
                *s += v as f64;
            }
        }
        for c in 0..k {
            if counts[c] > 0 {
                for d in 0..dim {
                    centres[c * dim + d] = sums[c * dim + d] / counts[c] as f64;
                }
            }
        }
    }
    centres
}

/// One-hot responsibilities of the nearest centre, in the blocked layout.
pub(super) fn hard_assignments(x: &Blocked, centres: &[f64], k: usize) -> Vec<F8> {
    let dim = x.dim;
    let mut resp = vec![F8::default(); x.blocks() * k];
    let mut p = vec![0.0f32; dim];
    for b in 0..x.blocks() {
        for l in 0..x.valid(b) {
            for (d, v) in p.iter_mut().enumerate() {
                *v = x.x[b * dim + d].0[l];
            }
            resp[b * k + nearest(&p, centres, dim)].0[l] = 1.0;
        }
    }
    resp
}

/// E-step: responsibilities into `resp` (when given) and the summed log-likelihood.
pub(super) fn e_step(f: &Factors, x: &Blocked, k: usize, resp: Option<&mut [F8]>) -> f64 {
    let dim = x.dim;
    let chunk_points = FIT_CHUNK_BLOCKS * LANES;
    let valid = |c: usize| x.n.saturating_sub(c * chunk_points).min(chunk_points);
    let blocks = x.x.par_chunks(FIT_CHUNK_BLOCKS * dim);
    let parts: Vec<f64> = match resp {
        Some(resp) => blocks
            .zip(resp.par_chunks_mut(FIT_CHUNK_BLOCKS * k))
            .enumerate()
            .map(|(c, (xc, rc))| e_step_chunk(dim, &f.tables, xc, valid(c), Some(rc)))
            .collect(),
        None => blocks
            .enumerate()
            .map(|(c, xc)| e_step_chunk(dim, &f.tables, xc, valid(c), None))
            .collect(),
    };
    parts.iter().sum()
}

/// M-step: weights, means and regularised covariances from responsibilities (two passes:
/// means, then centred second moments), in the data's (centred) coordinates.
pub(super) fn m_step(
    x: &Blocked,
    resp: &[F8],
    k: usize,
    reg: f64,
    global_cov: &[f64],
) -> Result<GmmParts> {
    let dim = x.dim;
    // Pass 1: N_k and sum_i r_ik x_i.
    let first: Vec<(Vec<f64>, Vec<f64>)> =
        x.x.par_chunks(FIT_CHUNK_BLOCKS * dim)
            .zip(resp.par_chunks(FIT_CHUNK_BLOCKS * k))
            .map(|(xc, rc)| moments_chunk(dim, k, xc, rc))
            .collect();
    let mut nk = vec![0.0f64; k];
    let mut sx = vec![0.0f64; k * dim];
    for (a, b) in &first {
        for (t, v) in nk.iter_mut().zip(a) {
            *t += v;
        }
        for (t, v) in sx.iter_mut().zip(b) {
            *t += v;
        }
    }
    let dead: Vec<bool> = nk.iter().map(|&v| v < DEAD_COMPONENT).collect();
    let mut means = vec![0.0f64; k * dim];
    for comp in 0..k {
        if !dead[comp] {
            for d in 0..dim {
                means[comp * dim + d] = sx[comp * dim + d] / nk[comp];
            }
        }
    }
    let means32: Vec<f32> = means.iter().map(|&v| v as f32).collect();
    // Pass 2: centred second moments, lower triangle packed (T = D(D+1)/2 values).
    let tri = dim * (dim + 1) / 2;
    let second: Vec<Vec<f64>> =
        x.x.par_chunks(FIT_CHUNK_BLOCKS * dim)
            .zip(resp.par_chunks(FIT_CHUNK_BLOCKS * k))
            .map(|(xc, rc)| scatter_chunk(dim, k, xc, rc, &means32))
            .collect();
    let mut sq = vec![0.0f64; k * tri];
    for part in &second {
        for (t, v) in sq.iter_mut().zip(part) {
            *t += v;
        }
    }
    let n = x.n as f64;
    let mut weights = Vec::with_capacity(k);
    let mut covariances = vec![0.0f64; k * dim * dim];
    for comp in 0..k {
        let cov = &mut covariances[comp * dim * dim..(comp + 1) * dim * dim];
        if dead[comp] {
            cov.copy_from_slice(global_cov);
            weights.push(DEAD_COMPONENT / n);
        } else {
            let mut t = 0;
            for i in 0..dim {
                for j in 0..=i {
                    let v = sq[comp * tri + t] / nk[comp];
                    cov[i * dim + j] = v;
                    cov[j * dim + i] = v;
                    t += 1;
                }
            }
            weights.push(nk[comp] / n);
        }
        regularise(cov, dim, reg, comp)?;
    }
    let total: f64 = weights.iter().sum();
    for w in &mut weights {
        *w /= total;
    }
    Ok(GmmParts {
        dim,
        weights,
        means,
        covariances,
    })
}

/// Adds `reg` to the diagonal; if the matrix is still not positive definite, adds a jitter
/// growing tenfold from 1e-10 of the mean diagonal until it is.
pub(super) fn regularise(cov: &mut [f64], dim: usize, reg: f64, component: usize) -> Result<()> {
    for i in 0..dim {
        cov[i * dim + i] += reg;
    }
    if cholesky(cov, dim).is_some() {
        return Ok(());
    }
    let scale = (0..dim).map(|i| cov[i * dim + i].abs()).sum::<f64>() / dim as f64;
    let mut jitter = 1e-10 * scale.max(1e-30);
    for _ in 0..40 {
        let mut trial = cov.to_vec();
        for i in 0..dim {
            trial[i * dim + i] += jitter;
        }
        if cholesky(&trial, dim).is_some() {
            cov.copy_from_slice(&trial);
            return Ok(());
        }
        jitter *= 10.0;
    }
    Err(LearnError::NotPositiveDefinite { component })
}
