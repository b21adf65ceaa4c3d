//! The per-pixel data of the GMM and the cuts: the frame averaged down to the cut's
//! resolution, RGBXY rows, neighbour colour distances, the adaptive smoothness scale, the
//! fallback seed, and copying a mask back to the working size.

use crate::simd::dispatch_avx2;
use image::RgbImage;
use rayon::prelude::*;

/// The frame averaged over `f x f` blocks (partial blocks at the right and bottom dropped).
pub(super) fn average_down(img: &RgbImage, f: usize) -> RgbImage {
    let (w, h) = (img.width() as usize, img.height() as usize);
    let (sw, sh) = ((w / f).max(1), (h / f).max(1));
    let raw = img.as_raw();
    let mut out = vec![0u8; sw * sh * 3];
    let n = (f * f) as u32;
    if w < f || h < f {
        // A side shorter than one block: its single block repeats the edge pixels.
        out.par_chunks_mut(sw * 3).enumerate().for_each(|(y, row)| {
            for x in 0..sw {
                let mut acc = [0u32; 3];
                for dy in 0..f {
                    let sy = (y * f + dy).min(h - 1);
                    for dx in 0..f {
                        let sx = (x * f + dx).min(w - 1);
                        let p = (sy * w + sx) * 3;
                        for c in 0..3 {
                            acc[c] += raw[p + c] as u32;
                        }
                    }
                }
                for c in 0..3 {
                    row[x * 3 + c] = ((acc[c] + n / 2) / n) as u8;
                }
            }
        });
    } else {
        // Whole blocks only: the sums of a row of blocks, accumulated source row by source
        // row (integer sums, so the order does not matter).
        out.par_chunks_mut(sw * 3).enumerate().for_each_init(
            || vec![0u32; sw * 3],
            |acc, (y, row)| {
                acc.iter_mut().for_each(|a| *a = 0);
                for sy in y * f..(y + 1) * f {
                    let src = &raw[sy * w * 3..][..sw * f * 3];
                    for (a, block) in acc.chunks_exact_mut(3).zip(src.chunks_exact(f * 3)) {
                        for px in block.chunks_exact(3) {
                            for c in 0..3 {
                                a[c] += px[c] as u32;
                            }
                        }
                    }
                }
                if n.is_power_of_two() {
                    // The same rounded quotient as below, as a shift (vectorised).
                    let shift = n.trailing_zeros();
                    for (o, &a) in row.iter_mut().zip(acc.iter()) {
                        *o = ((a + n / 2) >> shift) as u8;
                    }
                } else {
                    for (o, &a) in row.iter_mut().zip(acc.iter()) {
                        *o = ((a + n / 2) / n) as u8;
                    }
                }
            },
        );
    }
    RgbImage::from_raw(sw as u32, sh as u32, out).unwrap_or_else(|| img.clone())
}

/// `[r, g, b, x, y]` per pixel, colour in `[0, 1]`, position normalised by width / height.
pub(super) fn rgbxy(img: &RgbImage) -> Vec<f32> {
    let (w, h) = (img.width() as usize, img.height() as usize);
    let raw = img.as_raw();
    let mut out = vec![0f32; w * h * 5];
    out.par_chunks_mut(w * 5).enumerate().for_each(|(y, row)| {
        let src = &raw[y * w * 3..(y + 1) * w * 3];
        let yn = (y as f32 + 0.5) / h as f32;
        for x in 0..w {
            let o = &mut row[x * 5..x * 5 + 5];
            o[0] = src[3 * x] as f32 / 255.0;
            o[1] = src[3 * x + 1] as f32 / 255.0;
            o[2] = src[3 * x + 2] as f32 / 255.0;
            o[3] = (x as f32 + 0.5) / w as f32;
            o[4] = yn;
        }
    });
    out
}

/// The rows of `data` (5 values per pixel) whose mask flag equals `want`.
pub(super) fn subset(data: &[f32], mask: &[bool], want: bool) -> Vec<f32> {
    data.chunks_exact(5)
        .zip(mask)
        .filter(|(_, m)| **m == want)
        .flat_map(|(p, _)| p.iter().copied())
        .collect()
}

/// Normalised colour distances `Z = d / mean(d)` to the right and lower neighbours (`-1`
/// where there is no neighbour), floored at `z_min`.
pub(super) fn colour_distances(img: &RgbImage, z_min: f64) -> (Vec<f32>, Vec<f32>) {
    let (w, h) = (img.width() as usize, img.height() as usize);
    let raw = img.as_raw();
    let mut right = vec![-1f32; w * h];
    let mut down = vec![-1f32; w * h];
    right
        .par_chunks_mut(w)
        .zip(down.par_chunks_mut(w))
        .enumerate()
        .for_each(|(y, (r, d))| {
            let row = &raw[y * w * 3..(y + 1) * w * 3];
            colour_distance_row(row, &row[3..], &mut r[..w - 1]);
            if y + 1 < h {
                colour_distance_row(row, &raw[(y + 1) * w * 3..(y + 2) * w * 3], d);
            }
        });
    let (sum, count) = right
        .iter()
        .chain(&down)
        .filter(|&&v| v >= 0.0)
        .fold((0f64, 0usize), |(s, c), &v| (s + v as f64, c + 1));
    let mean = if count > 0 && sum > 0.0 {
        sum / count as f64
    } else {
        1.0
    };
    let inv = (1.0 / mean) as f32;
    let zmin = z_min as f32;
    for v in right.iter_mut().chain(down.iter_mut()) {
        if *v >= 0.0 {
            *v = (*v * inv).max(zmin);
        }
    }
    (right, down)
}

dispatch_avx2! {
    /// `out[x] = |a[x] - b[x]|`, the Euclidean distance of the RGB pixels `x` of two
    /// interleaved rows, colour in `[0, 1]` (channels summed in order).
    pub(super) fn colour_distance_row(a: &[u8], b: &[u8], out: &mut [f32]) => colour_distance_row_body
}

#[inline(always)]
pub(super) fn colour_distance_row_body(a: &[u8], b: &[u8], out: &mut [f32]) {
    for ((o, p), q) in out.iter_mut().zip(a.chunks_exact(3)).zip(b.chunks_exact(3)) {
        let mut d = 0f32;
        for c in 0..3 {
            let v = (p[c] as f32 - q[c] as f32) / 255.0;
            d += v * v;
        }
        *o = d.sqrt();
    }
}

/// `k` such that the median pairwise weight is `ratio` times the median |unary|.
pub(super) fn adaptive_k(unary: &[f32], z: &(Vec<f32>, Vec<f32>), ratio: f64) -> f64 {
    let mut u: Vec<f32> = unary.iter().map(|v| v.abs()).collect();
    let mu = quantile(&mut u, 0.5) as f64;
    let mut base: Vec<f32> =
        z.0.iter()
            .chain(&z.1)
            .filter(|&&v| v >= 0.0)
            .map(|&v| 1.0 / (v * (2.0 * v).exp()))
            .collect();
    let mb = quantile(&mut base, 0.5) as f64;
    if mb > 0.0 && mu > 0.0 {
        ratio * mu / mb
    } else {
        1.0
    }
}

/// The `q`-quantile (nearest rank) of `values` (reordered in place); 0 for no values.
pub(super) fn quantile(values: &mut [f32], q: f64) -> f32 {
    if values.is_empty() {
        return 0.0;
    }
    let i = ((values.len() - 1) as f64 * q.clamp(0.0, 1.0)).round() as usize;
    let (_, v, _) = values.select_nth_unstable_by(i, f32::total_cmp);
    *v
}

/// Pixels whose score is in the top decile.
pub(super) fn top_decile(scores: &[f32]) -> Vec<bool> {
    let mut s = scores.to_vec();
    let t = quantile(&mut s, 0.9);
    scores.iter().map(|&v| v >= t).collect()
}

/// Source index of output sample `i` of `out_n` for nearest-neighbour resampling from `n`
/// samples: the sample under the output sample's centre, `floor((i + 1/2) n / out_n)`,
/// clamped to `0..n`.
#[inline]
pub(super) fn nearest_source(i: usize, n: usize, out_n: usize) -> usize {
    (((i as f64 + 0.5) * n as f64 / out_n as f64) as usize).min(n - 1)
}

/// Nearest-neighbour resampling of a mask. The source column of each output column is
/// computed once, and an output row whose source row is that of the row above is a copy of
/// it.
pub(super) fn resample_mask(
    mask: &[bool],
    w: usize,
    h: usize,
    out_w: usize,
    out_h: usize,
) -> Vec<bool> {
    let columns: Vec<usize> = (0..out_w).map(|x| nearest_source(x, w, out_w)).collect();
    let mut out = Vec::with_capacity(out_w * out_h);
    let mut previous = None;
    for y in 0..out_h {
        let sy = nearest_source(y, h, out_h);
        if previous == Some(sy) {
            out.extend_from_within((y - 1) * out_w..y * out_w);
        } else {
            let row = &mask[sy * w..(sy + 1) * w];
            out.extend(columns.iter().map(|&sx| row[sx]));
        }
        previous = Some(sy);
    }
    out
}
