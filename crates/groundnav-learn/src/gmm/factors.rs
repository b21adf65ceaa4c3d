//! The Cholesky factors of a mixture's covariances and the scoring tables derived from them.

use super::{Factors, GmmParts};
use crate::error::{LearnError, Result};
use crate::mixture_kernels::ScoringTables;

/// Lower Cholesky factor of the symmetric matrix `a` (D x D row-major, lower triangle read).
pub(super) fn cholesky(a: &[f64], d: usize) -> Option<Vec<f64>> {
    let mut l = vec![0.0f64; d * d];
    for i in 0..d {
        for j in 0..=i {
            let mut s = a[i * d + j];
            for k in 0..j {
                s -= l[i * d + k] * l[j * d + k];
            }
            if i == j {
                if !(s > 0.0 && s.is_finite()) {
                    return None;
                }
                l[i * d + i] = s.sqrt();
            } else {
                l[i * d + j] = s / l[j * d + j];
            }
        }
    }
    Some(l)
}

/// Inverse of a lower-triangular matrix with positive diagonal.
pub(super) fn invert_lower(l: &[f64], d: usize) -> Vec<f64> {
    let mut inv = vec![0.0f64; d * d];
    for col in 0..d {
        // Solve L x = e_col by forward substitution.
        for i in col..d {
            let mut s = if i == col { 1.0 } else { 0.0 };
            for k in col..i {
                s -= l[i * d + k] * inv[k * d + col];
            }
            inv[i * d + col] = s / l[i * d + i];
        }
    }
    inv
}

pub(super) fn compute_factors(parts: &GmmParts) -> Result<Factors> {
    let d = parts.dim;
    let k = parts.weights.len();
    let half_log_2pi = 0.5 * (2.0 * std::f64::consts::PI).ln();
    let mut chol = Vec::with_capacity(k * d * d);
    let mut inv_chol32 = Vec::with_capacity(k * d * d);
    let mut log_norm = Vec::with_capacity(k);
    for c in 0..k {
        let cov = &parts.covariances[c * d * d..(c + 1) * d * d];
        let l = cholesky(cov, d).ok_or(LearnError::NotPositiveDefinite { component: c })?;
        let log_det_half: f64 = (0..d).map(|i| l[i * d + i].ln()).sum();
        log_norm.push(parts.weights[c].ln() - d as f64 * half_log_2pi - log_det_half);
        inv_chol32.extend(invert_lower(&l, d).iter().map(|&v| v as f32));
        chol.extend(l);
    }
    Ok(Factors {
        chol,
        tables: ScoringTables::new(
            parts.means.iter().map(|&v| v as f32).collect(),
            inv_chol32,
            log_norm.iter().map(|&v| v as f32).collect(),
        ),
        log_norm,
    })
}
