//! A bank of complex Gabor filters, evaluated separably, returning response magnitudes.
//!
//! Filter `k` of a bank with `n` orientations has wave vector direction
//! `theta_k = k * pi / n` (radians from the +x axis, image y pointing down), wavelength
//! `lambda` and an isotropic Gaussian envelope of standard deviation `sigma` (pixels):
//!
//! ```text
//! g(x, y) = G(x) G(y) exp(i 2 pi (x cos theta + y sin theta) / lambda) - c G(x) G(y)
//! ```
//!
//! with `G` the 1-D Gaussian truncated at `3 sigma` and normalised to sum 1, and `c` the
//! complex constant that makes `g` sum to zero, so flat regions respond with exactly 0.
//! A grating `A cos(2 pi (x cos theta + y sin theta) / lambda)` produces a magnitude of about
//! `A / 2` in the matching filter.
//!
//! Why this form and not OpenCV's `getGaborKernel` (which the original code used): with an
//! isotropic envelope the complex kernel is the outer product of two 1-D complex kernels,
//! so one filter costs `6 * (2r + 1)` multiply-adds per pixel instead of `(2r + 1)^2`
//! (about 6x fewer for `r = 6`), and the magnitude of the complex (quadrature) response is
//! a phase-independent texture energy, whose mean over a superpixel measures texture rather
//! than averaging a signed response to nearly zero. The constant `c` is removed by
//! subtracting `c` times the Gaussian-blurred image, which costs one blur per scale.

use crate::blur::{BLOCK, filter_columns, filter_rows, reflect};
use crate::simd::dispatch_avx2;
use groundnav_core::Plane;
use rayon::prelude::*;

/// One scale of the Gabor bank.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct GaborScale {
    /// Carrier wavelength, pixels of the plane the bank is applied to.
    pub wavelength_px: f32,
    /// Standard deviation of the isotropic Gaussian envelope, pixels.
    pub sigma_px: f32,
}

impl GaborScale {
    /// Half-width of the truncated kernel, pixels (`ceil(3 sigma)`).
    pub fn radius(&self) -> usize {
        (3.0 * self.sigma_px).ceil().max(1.0) as usize
    }

    /// The 1-D factors `(G(u) cos(k u), G(u) sin(k u))` for `u = -r..=r` with angular
    /// frequency `k` (radians per pixel), `G` normalised to sum 1.
    fn factor(&self, k: f32) -> (Vec<f32>, Vec<f32>) {
        let r = self.radius() as i64;
        let g: Vec<f32> = (-r..=r)
            .map(|u| (-(u * u) as f32 / (2.0 * self.sigma_px * self.sigma_px)).exp())
            .collect();
        let sum: f32 = g.iter().sum();
        let re = (-r..=r)
            .zip(&g)
            .map(|(u, gv)| gv / sum * (k * u as f32).cos())
            .collect();
        let im = (-r..=r)
            .zip(&g)
            .map(|(u, gv)| gv / sum * (k * u as f32).sin())
            .collect();
        (re, im)
    }

    /// Normalised 1-D Gaussian `G`.
    fn gaussian(&self) -> Vec<f32> {
        self.factor(0.0).0
    }
}

/// The direction of filter `k` of `n`: `k * pi / n` radians.
pub fn orientation(k: usize, n: usize) -> f32 {
    k as f32 * std::f32::consts::PI / n as f32
}

/// Magnitudes of the responses of `orientations` zero-mean complex Gabor filters of one
/// scale, one plane per orientation (same size as `grey`), reflect border.
pub fn gabor_magnitudes(grey: &Plane, scale: GaborScale, orientations: usize) -> Vec<Plane> {
    let (w, h) = (grey.width, grey.height);
    let blurred = {
        let g = scale.gaussian();
        filter_columns(&filter_rows(grey, &g), &g)
    };
    (0..orientations)
        .map(|k| {
            let theta = orientation(k, orientations);
            let kappa = 2.0 * std::f32::consts::PI / scale.wavelength_px;
            let (xr, xi) = scale.factor(kappa * theta.cos());
            let (yr, yi) = scale.factor(kappa * theta.sin());
            // DC coefficient c = (sum gx) (sum gy), complex product.
            let (sxr, sxi): (f32, f32) = (xr.iter().sum(), xi.iter().sum());
            let (syr, syi): (f32, f32) = (yr.iter().sum(), yi.iter().sum());
            let (cr, ci) = (sxr * syr - sxi * syi, sxr * syi + sxi * syr);
            let hr = filter_rows(grey, &xr);
            let hi = filter_rows(grey, &xi);
            let r = yr.len() / 2;
            let mut out = Plane::zeros(w, h);
            out.data.par_chunks_mut(w).enumerate().for_each_init(
                || Vec::with_capacity(2 * yr.len()),
                |rows, (y, row)| {
                    rows.clear();
                    for v in 0..yr.len() {
                        let sy = reflect(y as isize + v as isize - r as isize, h);
                        rows.push((hr.row(sy), hi.row(sy)));
                    }
                    let column = ColumnFactor {
                        re: &yr,
                        im: &yi,
                        dc: [cr, ci],
                    };
                    magnitude_row(rows, &column, blurred.row(y), row);
                },
            );
            out
        })
        .collect()
}

/// The column factor of one filter: `re + i im` for the offsets `-r..=r`, and the DC
/// constant `c = dc[0] + i dc[1]`.
struct ColumnFactor<'a> {
    re: &'a [f32],
    im: &'a [f32],
    dc: [f32; 2],
}

dispatch_avx2! {
    /// One output row of a filter: `out[x] = |sum_v f[v] (a_v[x] + i b_v[x]) - c blurred[x]|`
    /// over the rows `(a_v, b_v)` of the real and imaginary row-filtered planes at offsets
    /// `v`, the terms added in the order of `v` starting from 0.
    fn magnitude_row(
        rows: &[(&[f32], &[f32])],
        column: &ColumnFactor,
        blurred: &[f32],
        out: &mut [f32],
    ) => magnitude_row_body
}

#[inline(always)]
fn magnitude_row_body(
    rows: &[(&[f32], &[f32])],
    column: &ColumnFactor,
    blurred: &[f32],
    out: &mut [f32],
) {
    /// Output samples per block: two sums each, kept in registers.
    const B: usize = BLOCK / 2;
    let [cr, ci] = column.dc;
    let factors = column.re.iter().zip(column.im);
    let mut blocks = out.chunks_exact_mut(B);
    let mut x0 = 0;
    for block in &mut blocks {
        let mut re = [0f32; B];
        let mut im = [0f32; B];
        for (&(a, b), (&kr, &ki)) in rows.iter().zip(factors.clone()) {
            let (a, b) = (&a[x0..x0 + B], &b[x0..x0 + B]);
            for x in 0..B {
                re[x] += a[x] * kr - b[x] * ki;
                im[x] += a[x] * ki + b[x] * kr;
            }
        }
        let bl = &blurred[x0..x0 + B];
        for x in 0..B {
            let zr = re[x] - cr * bl[x];
            let zi = im[x] - ci * bl[x];
            block[x] = (zr * zr + zi * zi).sqrt();
        }
        x0 += B;
    }
    for (i, o) in blocks.into_remainder().iter_mut().enumerate() {
        let x = x0 + i;
        let (mut re, mut im) = (0f32, 0f32);
        for (&(a, b), (&kr, &ki)) in rows.iter().zip(factors.clone()) {
            re += a[x] * kr - b[x] * ki;
            im += a[x] * ki + b[x] * kr;
        }
        let zr = re - cr * blurred[x];
        let zi = im - ci * blurred[x];
        *o = (zr * zr + zi * zi).sqrt();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Direct 2-D correlation with the explicit zero-mean complex kernel.
    fn brute(grey: &Plane, scale: GaborScale, theta: f32) -> Plane {
        let r = scale.radius() as isize;
        let kappa = 2.0 * std::f64::consts::PI / scale.wavelength_px as f64;
        let s2 = 2.0 * (scale.sigma_px as f64).powi(2);
        let g1: Vec<f64> = (-r..=r).map(|u| (-(u * u) as f64 / s2).exp()).collect();
        let gsum: f64 = g1.iter().sum();
        let mut kr = vec![0f64; ((2 * r + 1) * (2 * r + 1)) as usize];
        let mut ki = kr.clone();
        let mut gg = kr.clone();
        let (c, s) = ((theta as f64).cos(), (theta as f64).sin());
        for v in -r..=r {
            for u in -r..=r {
                let i = ((v + r) * (2 * r + 1) + u + r) as usize;
                let g = g1[(u + r) as usize] * g1[(v + r) as usize] / (gsum * gsum);
                let ph = kappa * (u as f64 * c + v as f64 * s);
                kr[i] = g * ph.cos();
                ki[i] = g * ph.sin();
                gg[i] = g;
            }
        }
        let (sr, si) = (kr.iter().sum::<f64>(), ki.iter().sum::<f64>());
        for i in 0..kr.len() {
            kr[i] -= sr * gg[i];
            ki[i] -= si * gg[i];
        }
        let mut out = Plane::zeros(grey.width, grey.height);
        for y in 0..grey.height {
            for x in 0..grey.width {
                let (mut zr, mut zi) = (0f64, 0f64);
                for v in -r..=r {
                    for u in -r..=r {
                        let i = ((v + r) * (2 * r + 1) + u + r) as usize;
                        let p = grey.at(
                            reflect(x as isize + u, grey.width),
                            reflect(y as isize + v, grey.height),
                        ) as f64;
                        zr += kr[i] * p;
                        zi += ki[i] * p;
                    }
                }
                out.data[y * grey.width + x] = (zr * zr + zi * zi).sqrt() as f32;
            }
        }
        out
    }

    #[test]
    fn separable_bank_equals_direct_correlation() {
        let (w, h) = (31, 26);
        let mut grey = Plane::zeros(w, h);
        for (i, v) in grey.data.iter_mut().enumerate() {
            *v = ((i * 2654435761usize) % 1000) as f32 / 1000.0;
        }
        let scale = GaborScale {
            wavelength_px: 4.0,
            sigma_px: 2.0,
        };
        let fast = gabor_magnitudes(&grey, scale, 6);
        for (k, plane) in fast.iter().enumerate() {
            let slow = brute(&grey, scale, orientation(k, 6));
            for (a, b) in plane.data.iter().zip(&slow.data) {
                assert!((a - b).abs() < 1e-4, "orientation {k}: {a} vs {b}");
            }
        }
    }

    #[test]
    fn blocked_magnitudes_equal_the_in_order_sums_bit_for_bit() {
        // 45 columns: two blocks of 16 and a remainder of 13.
        let (w, h) = (45, 20);
        let mut grey = Plane::zeros(w, h);
        for (i, v) in grey.data.iter_mut().enumerate() {
            *v = ((i * 2654435761usize) % 1000) as f32 / 1000.0;
        }
        let scale = GaborScale {
            wavelength_px: 5.0,
            sigma_px: 1.5,
        };
        let planes = gabor_magnitudes(&grey, scale, 4);
        let g = scale.gaussian();
        let blurred = filter_columns(&filter_rows(&grey, &g), &g);
        for (k, plane) in planes.iter().enumerate() {
            let theta = orientation(k, 4);
            let kappa = 2.0 * std::f32::consts::PI / scale.wavelength_px;
            let (xr, xi) = scale.factor(kappa * theta.cos());
            let (yr, yi) = scale.factor(kappa * theta.sin());
            let (sxr, sxi): (f32, f32) = (xr.iter().sum(), xi.iter().sum());
            let (syr, syi): (f32, f32) = (yr.iter().sum(), yi.iter().sum());
            let (cr, ci) = (sxr * syr - sxi * syi, sxr * syi + sxi * syr);
            let (hr, hi) = (filter_rows(&grey, &xr), filter_rows(&grey, &xi));
            let r = yr.len() / 2;
            let mut rows = Vec::new();
            for y in 0..h {
                rows.clear();
                for x in 0..w {
                    let (mut re, mut im) = (0f32, 0f32);
                    for v in 0..yr.len() {
                        let sy = reflect(y as isize + v as isize - r as isize, h);
                        let (a, b) = (hr.at(x, sy), hi.at(x, sy));
                        re += a * yr[v] - b * yi[v];
                        im += a * yi[v] + b * yr[v];
                    }
                    let zr = re - cr * blurred.at(x, y);
                    let zi = im - ci * blurred.at(x, y);
                    let want = (zr * zr + zi * zi).sqrt();
                    assert_eq!(plane.at(x, y).to_bits(), want.to_bits(), "{k} ({x}, {y})");
                }
                // The baseline kernel gives the same row as the dispatched one.
                for v in 0..yr.len() {
                    let sy = reflect(y as isize + v as isize - r as isize, h);
                    rows.push((hr.row(sy), hi.row(sy)));
                }
                let column = ColumnFactor {
                    re: &yr,
                    im: &yi,
                    dc: [cr, ci],
                };
                let mut base = vec![0f32; w];
                magnitude_row_body(&rows, &column, blurred.row(y), &mut base);
                assert_eq!(base, plane.row(y));
            }
        }
    }

    #[test]
    fn flat_image_gives_zero_and_matched_grating_gives_half_amplitude() {
        let scale = GaborScale {
            wavelength_px: 4.0,
            sigma_px: 2.0,
        };
        let flat = Plane {
            width: 40,
            height: 40,
            data: vec![0.7; 1600],
        };
        for p in gabor_magnitudes(&flat, scale, 6) {
            assert!(p.data.iter().all(|v| v.abs() < 1e-5));
        }
        // A vertical-stripe grating (wave vector along +x, orientation 0) of amplitude 0.4.
        let mut g = Plane::zeros(64, 64);
        for y in 0..64 {
            for x in 0..64 {
                g.data[y * 64 + x] =
                    0.5 + 0.4 * (2.0 * std::f32::consts::PI * x as f32 / 4.0).cos();
            }
        }
        let m = gabor_magnitudes(&g, scale, 6);
        let centre = m[0].at(32, 32);
        assert!((centre - 0.2).abs() < 0.01, "{centre}");
        for (k, p) in m.iter().enumerate().skip(1) {
            assert!(
                p.at(32, 32) < 0.5 * centre,
                "orientation {k}: {}",
                p.at(32, 32)
            );
        }
    }
}
