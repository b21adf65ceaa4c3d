//! Explicit feature maps applied before a linear SVM, so that the SVM's decision can be a
//! non-linear function of the input features while training stays LIBLINEAR's linear solver.
//!
//! [`FeatureMap::Quadratic`] is the explicit map of the homogeneous-plus-linear degree-2
//! polynomial kernel: the input is standardised (`z = (x - mean) / scale`) and mapped to
//!
//! ```text
//! phi(z) = [z_1, ..., z_d, z_1 z_1, z_1 z_2, ..., z_1 z_d, z_2 z_2, ..., z_d z_d]
//! ```
//!
//! of length `d + d (d + 1) / 2`, so a linear SVM on `phi(z)` is an SVM with the kernel
//! `z.z' + sum_{i <= j} z_i z_j z'_i z'_j` (a polynomial kernel of degree 2 up to the weights of
//! its cross terms, which the SVM's own standardisation of `phi` rescales anyway). The
//! products let the decision depend on interactions such as "low in the image *and* wall-like
//! colour", which a linear decision over the raw features cannot express.

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::error::{LearnError, Result, check_rows};
use crate::standardize::Standardizer;

/// Which feature map to fit (a training parameter).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FeatureMapKind {
    /// The input features as they are (a linear SVM).
    #[default]
    Linear,
    /// Standardised features and all their pairwise products ([`FeatureMap::Quadratic`]).
    Quadratic,
}

/// A fitted feature map from `input_dim` features to `output_dim` features.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum FeatureMap {
    /// `phi(z) = [z, z_i z_j for i <= j]` with `z` the standardised input.
    Quadratic {
        /// The standardisation of the input, fitted on the training rows.
        standardizer: Standardizer,
    },
}

impl FeatureMap {
    /// Fits the map of `kind` on `rows` (row-major, `dim` features each); `None` for
    /// [`FeatureMapKind::Linear`], which needs no map.
    ///
    /// Errors: empty, ragged or non-finite rows.
    pub fn fit(kind: FeatureMapKind, rows: &[f32], dim: usize) -> Result<Option<Self>> {
        match kind {
            FeatureMapKind::Linear => Ok(None),
            FeatureMapKind::Quadratic => Ok(Some(Self::Quadratic {
                standardizer: Standardizer::fit(rows, dim)?,
            })),
        }
    }

    /// Number of input features.
    pub fn input_dim(&self) -> usize {
        match self {
            Self::Quadratic { standardizer } => standardizer.dim(),
        }
    }

    /// Number of output features: `d + d (d + 1) / 2` for the quadratic map of `d` inputs.
    pub fn output_dim(&self) -> usize {
        match self {
            Self::Quadratic { standardizer } => {
                let d = standardizer.dim();
                d + d * (d + 1) / 2
            }
        }
    }

    /// Checks that the map's parameters are usable (finite means, finite positive scales).
    pub fn validate(&self) -> Result<()> {
        match self {
            Self::Quadratic { standardizer } => {
                let ok = standardizer.dim() > 0
                    && standardizer.scale.len() == standardizer.mean.len()
                    && standardizer.mean.iter().all(|m| m.is_finite())
                    && standardizer.scale.iter().all(|s| s.is_finite() && *s > 0.0);
                if ok {
                    Ok(())
                } else {
                    Err(LearnError::InvalidModel(
                        "quadratic feature map needs >= 1 feature with finite means and finite \
                         positive scales"
                            .into(),
                    ))
                }
            }
        }
    }

    /// Writes `phi(row)` into `out`; `row` has [`Self::input_dim`] values and `out`
    /// [`Self::output_dim`] (the caller checks both).
    pub fn map_into(&self, row: &[f32], out: &mut [f32]) {
        match self {
            Self::Quadratic { standardizer } => {
                let d = standardizer.dim();
                let (linear, products) = out.split_at_mut(d);
                for (((o, &v), &m), &s) in linear
                    .iter_mut()
                    .zip(row)
                    .zip(&standardizer.mean)
                    .zip(&standardizer.scale)
                {
                    *o = ((v as f64 - m) / s) as f32;
                }
                let mut k = 0;
                for i in 0..d {
                    let zi = linear[i];
                    for &zj in &linear[i..] {
                        products[k] = zi * zj;
                        k += 1;
                    }
                }
            }
        }
    }

    /// `phi` of every row of `rows` (row-major), in parallel; the result is row-major with
    /// [`Self::output_dim`] values per row.
    ///
    /// Errors: `rows` not a whole number of rows of [`Self::input_dim`] values.
    pub fn map_rows(&self, rows: &[f32]) -> Result<Vec<f32>> {
        let (d, p) = (self.input_dim(), self.output_dim());
        let n = check_rows(rows, d)?;
        let mut out = vec![0.0f32; n * p];
        out.par_chunks_exact_mut(p)
            .zip(rows.par_chunks_exact(d))
            .for_each(|(o, r)| self.map_into(r, o));
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quadratic_map_lists_standardised_values_then_products_in_order() {
        // Column means 1 and 10, population stds 1 and 2: rows (0, 8) and (2, 12).
        let rows = [0.0f32, 8.0, 2.0, 12.0];
        let map = FeatureMap::fit(FeatureMapKind::Quadratic, &rows, 2)
            .unwrap()
            .unwrap();
        assert_eq!((map.input_dim(), map.output_dim()), (2, 5));
        let mut out = [0.0f32; 5];
        map.map_into(&[3.0, 4.0], &mut out);
        // z = ((3 - 1) / 1, (4 - 10) / 2) = (2, -3): [z1, z2, z1 z1, z1 z2, z2 z2].
        assert_eq!(out, [2.0, -3.0, 4.0, -6.0, 9.0]);
        let all = map.map_rows(&rows).unwrap();
        assert_eq!(
            all,
            vec![-1.0, -1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0]
        );
    }

    #[test]
    fn output_dim_counts_every_pair_once() {
        for d in 1..8 {
            let rows: Vec<f32> = (0..3 * d).map(|i| (i * i % 7) as f32).collect();
            let map = FeatureMap::fit(FeatureMapKind::Quadratic, &rows, d)
                .unwrap()
                .unwrap();
            let pairs = (0..d).flat_map(|i| (i..d).map(move |j| (i, j))).count();
            assert_eq!(map.output_dim(), d + pairs);
        }
    }

    #[test]
    fn linear_kind_has_no_map_and_bad_rows_are_errors() {
        assert!(
            FeatureMap::fit(FeatureMapKind::Linear, &[1.0, 2.0], 2)
                .unwrap()
                .is_none()
        );
        let map = FeatureMap::fit(FeatureMapKind::Quadratic, &[1.0, 2.0, 3.0, 5.0], 2)
            .unwrap()
            .unwrap();
        assert!(map.map_rows(&[1.0, 2.0, 3.0]).is_err());
        let broken = FeatureMap::Quadratic {
            standardizer: Standardizer {
                mean: vec![0.0],
                scale: vec![0.0],
            },
        };
        assert!(broken.validate().is_err());
    }
}
