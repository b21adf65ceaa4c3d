//! Separable Gaussian blur with scipy's `reflect` border (`d c b a | a b c d | d c b a`),
//! kernel truncated at 4 sigma like `scipy.ndimage.gaussian_filter`'s default.
//!
//! Both passes compute blocks of 32 output samples at a time, each sum kept in a register
//! while the kernel's terms are added in order, so the results equal the plain in-order sums
//! bit for bit (the compiler vectorises the block, with AVX2 when the processor has it: see
//! the crate's `simd` module); rows are processed in parallel with rayon.

use crate::simd::dispatch_avx2;
use groundnav_core::Plane;
use rayon::prelude::*;

/// Normalised Gaussian weights for offsets `-r..=r`, `r = ceil(truncate * sigma)`.
pub fn gaussian_kernel(sigma: f32, truncate: f32) -> Vec<f32> {
    let r = (truncate * sigma).ceil().max(0.0) as i64;
    let mut k: Vec<f32> = (-r..=r)
        .map(|i| (-(i * i) as f32 / (2.0 * sigma * sigma)).exp())
        .collect();
    let s: f32 = k.iter().sum();
    k.iter_mut().for_each(|v| *v /= s);
    k
}

/// Index of `i` reflected into `0..n` with scipy's `reflect` (half-sample symmetric) rule.
#[inline]
pub fn reflect(i: isize, n: usize) -> usize {
    let n = n as isize;
    if n == 1 {
        return 0;
    }
    let period = 2 * n;
    let mut m = i.rem_euclid(period);
    if m >= n {
        m = period - 1 - m;
    }
    m as usize
}

/// Fills `padded` (length `src.len() + 2 r`) with `src` extended by `r` reflected samples
/// on each side.
#[inline]
fn pad_row(src: &[f32], r: usize, padded: &mut [f32]) {
    let w = src.len();
    padded[r..r + w].copy_from_slice(src);
    if r <= w {
        for i in 0..r {
            padded[r - 1 - i] = src[i];
            padded[r + w + i] = src[w - 1 - i];
        }
    } else {
        for (i, p) in padded.iter_mut().enumerate() {
            *p = src[reflect(i as isize - r as isize, w)];
        }
    }
}

/// Output samples computed together by the filters: their sums stay in registers while the
/// kernel is applied (four 256-bit or eight 128-bit registers).
pub(crate) const BLOCK: usize = 32;

/// Correlates every row of `plane` with `kernel` (odd length, centred), reflect border.
pub fn filter_rows(plane: &Plane, kernel: &[f32]) -> Plane {
    let r = kernel.len() / 2;
    let w = plane.width;
    let mut out = Plane::zeros(w, plane.height);
    if w == 0 {
        return out;
    }
    out.data.par_chunks_mut(w).enumerate().for_each_init(
        || vec![0f32; w + 2 * r],
        |padded, (y, row)| {
            pad_row(plane.row(y), r, padded);
            correlate_row(padded, kernel, row);
        },
    );
    out
}

dispatch_avx2! {
    /// `out[x] = sum_k kernel[k] * padded[x + k]`, the terms added in the order of `k`
    /// starting from 0 (`padded` holds `out.len() + kernel.len() - 1` samples).
    fn correlate_row(padded: &[f32], kernel: &[f32], out: &mut [f32]) => correlate_row_body
}

#[inline(always)]
fn correlate_row_body(padded: &[f32], kernel: &[f32], out: &mut [f32]) {
    let mut blocks = out.chunks_exact_mut(BLOCK);
    let mut x0 = 0;
    for block in &mut blocks {
        let mut acc = [0f32; BLOCK];
        for (k, &wk) in kernel.iter().enumerate() {
            let src = &padded[x0 + k..x0 + k + BLOCK];
            for (a, &v) in acc.iter_mut().zip(src) {
                *a += wk * v;
            }
        }
        block.copy_from_slice(&acc);
        x0 += BLOCK;
    }
    for (i, o) in blocks.into_remainder().iter_mut().enumerate() {
        let mut acc = 0f32;
        for (&wk, &v) in kernel.iter().zip(&padded[x0 + i..]) {
            acc += wk * v;
        }
        *o = acc;
    }
}

/// Correlates every column of `plane` with `kernel` (odd length, centred), reflect border.
pub fn filter_columns(plane: &Plane, kernel: &[f32]) -> Plane {
    let r = kernel.len() / 2;
    let (w, h) = (plane.width, plane.height);
    let mut out = Plane::zeros(w, h);
    if w == 0 {
        return out;
    }
    out.data.par_chunks_mut(w).enumerate().for_each_init(
        || Vec::with_capacity(kernel.len()),
        |rows, (y, row)| {
            rows.clear();
            rows.extend(
                (0..kernel.len())
                    .map(|k| plane.row(reflect(y as isize + k as isize - r as isize, h))),
            );
            correlate_rows(rows, kernel, row);
        },
    );
    out
}

dispatch_avx2! {
    /// `out[x] = sum_k kernel[k] * rows[k][x]`, the terms added in the order of `k` starting
    /// from 0.
    fn correlate_rows(rows: &[&[f32]], kernel: &[f32], out: &mut [f32]) => correlate_rows_body
}

#[inline(always)]
fn correlate_rows_body(rows: &[&[f32]], kernel: &[f32], out: &mut [f32]) {
    let mut blocks = out.chunks_exact_mut(BLOCK);
    let mut x0 = 0;
    for block in &mut blocks {
        let mut acc = [0f32; BLOCK];
        for (&wk, row) in kernel.iter().zip(rows) {
            for (a, &v) in acc.iter_mut().zip(&row[x0..x0 + BLOCK]) {
                *a += wk * v;
            }
        }
        block.copy_from_slice(&acc);
        x0 += BLOCK;
    }
    for (i, o) in blocks.into_remainder().iter_mut().enumerate() {
        let mut acc = 0f32;
        for (&wk, row) in kernel.iter().zip(rows) {
            acc += wk * row[x0 + i];
        }
        *o = acc;
    }
}

/// Blurs `plane` with a Gaussian of standard deviation `sigma` pixels (no-op for
/// `sigma <= 0`).
pub fn gaussian_blur(plane: &Plane, sigma: f32) -> Plane {
    if sigma <= 0.0 || plane.data.is_empty() {
        return plane.clone();
    }
    let kernel = gaussian_kernel(sigma, 4.0);
    filter_columns(&filter_rows(plane, &kernel), &kernel)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reflect_matches_scipy_rule() {
        // n = 4: ... 1 0 | 0 1 2 3 | 3 2 ...
        let got: Vec<usize> = (-3..8).map(|i| reflect(i, 4)).collect();
        assert_eq!(got, vec![2, 1, 0, 0, 1, 2, 3, 3, 2, 1, 0]);
    }

    /// Direct 2-D sum with the same kernel and border rule.
    fn brute_blur(p: &Plane, sigma: f32) -> Plane {
        let k = gaussian_kernel(sigma, 4.0);
        let r = (k.len() / 2) as isize;
        let mut out = Plane::zeros(p.width, p.height);
        for y in 0..p.height {
            for x in 0..p.width {
                let mut s = 0.0f64;
                for dy in -r..=r {
                    for dx in -r..=r {
                        let sx = reflect(x as isize + dx, p.width);
                        let sy = reflect(y as isize + dy, p.height);
                        s += (k[(dy + r) as usize] * k[(dx + r) as usize]) as f64
                            * p.at(sx, sy) as f64;
                    }
                }
                out.data[y * p.width + x] = s as f32;
            }
        }
        out
    }

    #[test]
    fn separable_blur_equals_direct_sum() {
        let (w, h) = (23, 17);
        let mut p = Plane::zeros(w, h);
        for (i, v) in p.data.iter_mut().enumerate() {
            *v = ((i * 7919) % 101) as f32;
        }
        let a = gaussian_blur(&p, 2.5);
        let b = brute_blur(&p, 2.5);
        for (x, y) in a.data.iter().zip(&b.data) {
            assert!((x - y).abs() < 1e-3, "{x} vs {y}");
        }
    }

    /// 75 x 40 samples of a fixed pseudo-random pattern: rows of two blocks and a remainder.
    fn pattern() -> Plane {
        let (w, h) = (75, 40);
        let mut p = Plane::zeros(w, h);
        for (i, v) in p.data.iter_mut().enumerate() {
            *v = ((i * 2654435761usize) % 1000) as f32 / 7.0;
        }
        p
    }

    #[test]
    fn blocked_filters_equal_the_in_order_sums_bit_for_bit() {
        let p = pattern();
        let k = gaussian_kernel(2.5, 4.0);
        let r = k.len() / 2;
        let (rows, cols) = (filter_rows(&p, &k), filter_columns(&p, &k));
        let mut padded = vec![0f32; p.width + 2 * r];
        for y in 0..p.height {
            pad_row(p.row(y), r, &mut padded);
            for x in 0..p.width {
                let (mut sr, mut sc) = (0f32, 0f32);
                for (i, &wk) in k.iter().enumerate() {
                    sr += wk * padded[x + i];
                    let sy = reflect(y as isize + i as isize - r as isize, p.height);
                    sc += wk * p.at(x, sy);
                }
                assert_eq!(rows.at(x, y).to_bits(), sr.to_bits(), "rows ({x}, {y})");
                assert_eq!(cols.at(x, y).to_bits(), sc.to_bits(), "columns ({x}, {y})");
            }
        }
    }

    #[test]
    fn baseline_and_dispatched_kernels_agree_bit_for_bit() {
        let p = pattern();
        let k = gaussian_kernel(1.5, 4.0);
        let r = k.len() / 2;
        let mut padded = vec![0f32; p.width + 2 * r];
        pad_row(p.row(3), r, &mut padded);
        let (mut a, mut b) = (vec![0f32; p.width], vec![0f32; p.width]);
        correlate_row_body(&padded, &k, &mut a);
        correlate_row(&padded, &k, &mut b);
        assert_eq!(a, b);
        let rows: Vec<&[f32]> = (0..k.len()).map(|i| p.row(i)).collect();
        correlate_rows_body(&rows, &k, &mut a);
        correlate_rows(&rows, &k, &mut b);
        assert_eq!(a, b);
    }

    #[test]
    fn blur_keeps_constant_and_mean() {
        let p = Plane {
            width: 9,
            height: 5,
            data: vec![3.5; 45],
        };
        let b = gaussian_blur(&p, 8.0);
        assert!(b.data.iter().all(|v| (v - 3.5).abs() < 1e-4));
    }

    #[test]
    fn downsample_averages_blocks() {
        let p = Plane {
            width: 5,
            height: 4,
            data: (0..20).map(|v| v as f32).collect(),
        };
        let d = p.downsample(2);
        assert_eq!((d.width, d.height), (2, 2));
        // Block (0,0): 0,1,5,6 -> 3; block (1,0): 2,3,7,8 -> 5; block (0,1): 10,11,15,16 -> 13.
        assert_eq!(d.data, vec![3.0, 5.0, 13.0, 15.0]);
    }
}
