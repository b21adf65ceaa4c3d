//! The 41 features of each superpixel, exactly the report's list (DESIGN.md).
//!
//! | index | feature | normalisation |
//! |---|---|---|
//! | 0, 1, 2 | mean R, G, B | sRGB channel / 255, so `[0, 1]`; exact means (the original floored them by integer division) |
//! | 3, 4, 5 | mean H, S, V | per-pixel HSV as scikit-image's `rgb2hsv` (hue a fraction of a turn in `[0, 1)`, 0 = red), then the arithmetic mean, as the original (hue is not averaged circularly) |
//! | 6 ..= 10 | 5-bin grey histogram | grey = BT.601 luma / 255 in `[0, 1]`, bins of width 1/5 over the fixed range `[0, 1]`, as fractions of the superpixel's pixels (sum 1) |
//! | 11 | entropy of the 5-bin histogram | `-sum p ln p`, nats (`scipy.stats.entropy`'s default), in `[0, ln 5]` |
//! | 12 ..= 14 | 3-bin grey histogram | as above with 3 bins |
//! | 15 | entropy of the 3-bin histogram | nats, in `[0, ln 3]` |
//! | 16 ..= 21 | small Gabor filters, orientations 0, 30, ..., 150 degrees | mean magnitude over the superpixel of the zero-mean complex Gabor response of the grey image (grey in `[0, 1]`; a grating of amplitude `A` gives about `A/2`); wavelength 8, envelope sigma 4 full-resolution pixels, applied to the grey image averaged down by 2 |
//! | 22 ..= 27 | large Gabor filters, same orientations | wavelength 16, sigma 8 full-resolution pixels (the same kernel applied to the grey image averaged down by 4) |
//! | 28 | mean of the 12 Gabor features | |
//! | 29 | max of the 12 | |
//! | 30 | max minus median of the 12 | median = mean of the 6th and 7th smallest |
//! | 31, 32 | x, y of the mean pixel position | `x_n = (x + 0.5) / width`, `y_n = (y + 0.5) / height`, so `(0, 1)`; y grows downwards |
//! | 33, 34 | x, y 10th percentile | percentiles of the x and of the y coordinates separately, numpy's default linear interpolation, normalised as above |
//! | 35, 36 | x, y 50th percentile | |
//! | 37, 38 | x, y 90th percentile | |
//! | 39 | pixel count | fraction of the frame's pixels |
//! | 40 | height minus width | (bounding-box height − bounding-box width) in pixels / frame height |
//!
//! The Gabor orientations are directions of the wave vector (a grating whose intensity varies
//! along `theta` answers most in filter `theta`); see [`GaborScale`]. The second size is a
//! real second size (the original's second bank repeated the first through a misspelt
//! variable). Gabor magnitudes are averaged over the superpixel's pixels on the half-resolution
//! grid (label of half-resolution pixel `(x, y)` = label of full-resolution pixel `(2x, 2y)`,
//! which is exact for [`crate::superpixels::slic`]'s default half-resolution output); the large
//! scale is sampled from the quarter-resolution plane by nearest neighbour. A superpixel with
//! no pixel on that grid takes the responses at its first pixel.

use crate::color::{grey, hsv};
use crate::error::{Result, SegmentError};
use crate::gabor::{GaborScale, gabor_magnitudes};
use crate::simd::dispatch_avx2;
use crate::superpixels::Superpixels;
use groundnav_core::Plane;
use image::RgbImage;
use rayon::prelude::*;

/// Number of features per superpixel.
pub const FEATURE_COUNT: usize = 41;
/// Number of Gabor orientations per size.
pub const GABOR_ORIENTATIONS: usize = 6;

/// Index of the first feature of each group (see the module table).
pub mod index {
    /// Mean R, G, B.
    pub const MEAN_RGB: usize = 0;
    /// Mean H, S, V.
    pub const MEAN_HSV: usize = 3;
    /// 5-bin grey histogram (5 values), then its entropy.
    pub const HIST5: usize = 6;
    /// Entropy of the 5-bin histogram.
    pub const ENTROPY5: usize = 11;
    /// 3-bin grey histogram (3 values).
    pub const HIST3: usize = 12;
    /// Entropy of the 3-bin histogram.
    pub const ENTROPY3: usize = 15;
    /// 12 Gabor means: 6 small-size orientations, then 6 large-size ones.
    pub const GABOR: usize = 16;
    /// Mean of the 12 Gabor features.
    pub const GABOR_MEAN: usize = 28;
    /// Max of the 12 Gabor features.
    pub const GABOR_MAX: usize = 29;
    /// Max minus median of the 12 Gabor features.
    pub const GABOR_MAX_MINUS_MEDIAN: usize = 30;
    /// Mean x, mean y.
    pub const MEAN_POS: usize = 31;
    /// 10th percentile x, y; then 50th (35, 36), then 90th (37, 38).
    pub const P10_POS: usize = 33;
    /// 50th percentile x, y.
    pub const P50_POS: usize = 35;
    /// 90th percentile x, y.
    pub const P90_POS: usize = 37;
    /// Pixel count as a fraction of the frame.
    pub const PIXEL_COUNT: usize = 39;
    /// Bounding-box height minus width over frame height.
    pub const HEIGHT_MINUS_WIDTH: usize = 40;
}

/// Short names of the 41 features, in order (for model files and reports).
pub const FEATURE_NAMES: [&str; FEATURE_COUNT] = [
    "mean_r",
    "mean_g",
    "mean_b",
    "mean_h",
    "mean_s",
    "mean_v",
    "grey5_0",
    "grey5_1",
    "grey5_2",
    "grey5_3",
    "grey5_4",
    "grey5_entropy",
    "grey3_0",
    "grey3_1",
    "grey3_2",
    "grey3_entropy",
    "gabor_s_0",
    "gabor_s_30",
    "gabor_s_60",
    "gabor_s_90",
    "gabor_s_120",
    "gabor_s_150",
    "gabor_l_0",
    "gabor_l_30",
    "gabor_l_60",
    "gabor_l_90",
    "gabor_l_120",
    "gabor_l_150",
    "gabor_mean",
    "gabor_max",
    "gabor_max_minus_median",
    "mean_x",
    "mean_y",
    "p10_x",
    "p10_y",
    "p50_x",
    "p50_y",
    "p90_x",
    "p90_y",
    "pixel_count",
    "height_minus_width",
];

/// The Gabor kernel used at both sizes, in pixels of the plane it is applied to (half
/// resolution for the small size, quarter resolution for the large one).
pub const GABOR_KERNEL: GaborScale = GaborScale {
    wavelength_px: 4.0,
    sigma_px: 2.0,
};

/// The 41 features of every superpixel, row `i` for label `i`.
#[derive(Debug, Clone, PartialEq)]
pub struct Features {
    rows: Vec<[f32; FEATURE_COUNT]>,
}

impl Features {
    /// Wraps precomputed rows.
    pub fn from_rows(rows: Vec<[f32; FEATURE_COUNT]>) -> Self {
        Self { rows }
    }
    /// Features of superpixel `label`.
    pub fn row(&self, label: usize) -> &[f32; FEATURE_COUNT] {
        &self.rows[label]
    }
    /// All rows, indexed by label.
    pub fn rows(&self) -> &[[f32; FEATURE_COUNT]] {
        &self.rows
    }
    /// Number of superpixels.
    pub fn len(&self) -> usize {
        self.rows.len()
    }
    /// `true` when there are no superpixels.
    pub fn is_empty(&self) -> bool {
        self.rows.is_empty()
    }
    /// Normalised position points (mean, 10th, 50th and 90th percentile; `[x, y]` in
    /// `(0, 1)`) of superpixel `label`: the points of the position KDE.
    pub fn position_points(&self, label: usize) -> [[f32; 2]; 4] {
        let r = &self.rows[label];
        [
            index::MEAN_POS,
            index::P10_POS,
            index::P50_POS,
            index::P90_POS,
        ]
        .map(|i| [r[i], r[i + 1]])
    }
}

/// Per-superpixel sums gathered in one pass over the full-resolution pixels.
#[derive(Clone, Copy)]
struct Sums {
    rgb: [f64; 3],
    hsv: [f64; 3],
    hist5: [u32; 5],
    hist3: [u32; 3],
    xy: [f64; 2],
    count: u32,
    min: [u32; 2],
    max: [u32; 2],
    first: u32,
}

impl Default for Sums {
    fn default() -> Self {
        Self {
            rgb: [0.0; 3],
            hsv: [0.0; 3],
            hist5: [0; 5],
            hist3: [0; 3],
            xy: [0.0; 2],
            count: 0,
            min: [u32::MAX; 2],
            max: [0; 2],
            first: u32::MAX,
        }
    }
}

impl Sums {
    fn merge(&mut self, o: &Sums) {
        for i in 0..3 {
            self.rgb[i] += o.rgb[i];
            self.hsv[i] += o.hsv[i];
            self.hist3[i] += o.hist3[i];
        }
        for i in 0..5 {
            self.hist5[i] += o.hist5[i];
        }
        for i in 0..2 {
            self.xy[i] += o.xy[i];
            self.min[i] = self.min[i].min(o.min[i]);
            self.max[i] = self.max[i].max(o.max[i]);
        }
        self.count += o.count;
        self.first = self.first.min(o.first);
    }
}

dispatch_avx2! {
    /// The grey level and the HSV colour of every pixel of an interleaved RGB row.
    fn colour_row(rgb: &[u8], grey_out: &mut [f32], hsv_out: &mut [[f32; 3]]) => colour_row_body
}

#[inline(always)]
fn colour_row_body(rgb: &[u8], grey_out: &mut [f32], hsv_out: &mut [[f32; 3]]) {
    for ((p, gv), hv) in rgb.chunks_exact(3).zip(grey_out).zip(hsv_out) {
        let (r, g, b) = (p[0], p[1], p[2]);
        *gv = grey(r, g, b);
        *hv = hsv(r as f32 / 255.0, g as f32 / 255.0, b as f32 / 255.0);
    }
}

/// Rows per band of the parallel passes. Each band gets its own sums, and the bands are merged
/// one after another in order, so the floating-point sums do not depend on how the bands were
/// shared out among threads.
const BAND: usize = 16;

/// Checks that a label map fits its image and that the image is at least 4x4 pixels (what
/// every superpixel feature pass needs).
pub(crate) fn check_frame(image: &RgbImage, superpixels: &Superpixels) -> Result<()> {
    if (superpixels.width(), superpixels.height()) != image.dimensions() {
        return Err(SegmentError::SizeMismatch {
            what: "superpixel label map",
            got_width: superpixels.width(),
            got_height: superpixels.height(),
            want_width: image.width(),
            want_height: image.height(),
        });
    }
    if image.width() < 4 || image.height() < 4 {
        return Err(SegmentError::ImageTooSmall {
            width: image.width(),
            height: image.height(),
            min_width: 4,
            min_height: 4,
        });
    }
    Ok(())
}

/// Computes the 41 features (module table) of every superpixel of `image`.
pub fn compute_features(image: &RgbImage, superpixels: &Superpixels) -> Result<Features> {
    check_frame(image, superpixels)?;
    let (w, h) = (image.width() as usize, image.height() as usize);
    let n = superpixels.count();
    let labels = superpixels.labels();
    let raw = image.as_raw();

    // Pass 1 (parallel over bands of BAND rows): colour, histograms, positions, bounding
    // boxes, and the grey image for the Gabor bank.
    let mut grey_full = Plane::zeros(w, h);
    let band_sums: Vec<Vec<Sums>> = grey_full
        .data
        .par_chunks_mut(w * BAND)
        .enumerate()
        .map(|(band, grey_rows)| {
            let mut acc = vec![Sums::default(); n];
            let mut hsv_row = vec![[0f32; 3]; w];
            let y0 = band * BAND;
            for (dy, grey_row) in grey_rows.chunks_mut(w).enumerate() {
                let y = y0 + dy;
                let lrow = &labels[y * w..(y + 1) * w];
                let prow = &raw[y * w * 3..(y + 1) * w * 3];
                colour_row(prow, grey_row, &mut hsv_row);
                // Runs of one label: integer sums (colour, position, counts) and the
                // bounding box per run; the HSV sums are added pixel by pixel.
                let mut x = 0;
                while x < w {
                    let l = lrow[x];
                    let mut x1 = x + 1;
                    while x1 < w && lrow[x1] == l {
                        x1 += 1;
                    }
                    let s = &mut acc[l as usize];
                    let mut rgb = [0u32; 3];
                    let mut hs = s.hsv;
                    for xx in x..x1 {
                        let (r, g, b) = (prow[3 * xx], prow[3 * xx + 1], prow[3 * xx + 2]);
                        let gv = grey_row[xx];
                        rgb[0] += r as u32;
                        rgb[1] += g as u32;
                        rgb[2] += b as u32;
                        let hv = hsv_row[xx];
                        hs[0] += hv[0] as f64;
                        hs[1] += hv[1] as f64;
                        hs[2] += hv[2] as f64;
                        s.hist5[((gv * 5.0) as usize).min(4)] += 1;
                        s.hist3[((gv * 3.0) as usize).min(2)] += 1;
                    }
                    s.hsv = hs;
                    for (sum, v) in s.rgb.iter_mut().zip(rgb) {
                        *sum += v as f64;
                    }
                    let n = (x1 - x) as u64;
                    // x + (x + 1) + ... + (x1 - 1), an integer.
                    s.xy[0] += ((x + x1 - 1) as u64 * n / 2) as f64;
                    s.xy[1] += (y as u64 * n) as f64;
                    s.count += n as u32;
                    let (xu, yu) = (x as u32, y as u32);
                    s.min = [s.min[0].min(xu), s.min[1].min(yu)];
                    s.max = [s.max[0].max(x1 as u32 - 1), s.max[1].max(yu)];
                    s.first = s.first.min((y * w + x) as u32);
                    x = x1;
                }
            }
            acc
        })
        .collect();
    let mut sums = vec![Sums::default(); n];
    for band in &band_sums {
        for (total, part) in sums.iter_mut().zip(band) {
            total.merge(part);
        }
    }

    let percentiles = position_percentiles(w, h, labels, &sums);
    let gabor = gabor_means(&grey_full, superpixels, &sums);

    let (wf, hf) = (w as f64, h as f64);
    let rows = (0..n)
        .map(|l| {
            let s = &sums[l];
            let c = s.count.max(1) as f64;
            let mut f = [0f32; FEATURE_COUNT];
            for i in 0..3 {
                f[index::MEAN_RGB + i] = (s.rgb[i] / c / 255.0) as f32;
                f[index::MEAN_HSV + i] = (s.hsv[i] / c) as f32;
            }
            let hist5 = s.hist5.map(|v| v as f64 / c);
            let hist3 = s.hist3.map(|v| v as f64 / c);
            for i in 0..5 {
                f[index::HIST5 + i] = hist5[i] as f32;
            }
            f[index::ENTROPY5] = entropy(&hist5) as f32;
            for i in 0..3 {
                f[index::HIST3 + i] = hist3[i] as f32;
            }
            f[index::ENTROPY3] = entropy(&hist3) as f32;
            let g = &gabor[l];
            f[index::GABOR..index::GABOR + 12].copy_from_slice(g);
            let mut sorted = *g;
            sorted.sort_by(f32::total_cmp);
            let median = 0.5 * (sorted[5] + sorted[6]);
            f[index::GABOR_MEAN] = g.iter().sum::<f32>() / 12.0;
            f[index::GABOR_MAX] = sorted[11];
            f[index::GABOR_MAX_MINUS_MEDIAN] = sorted[11] - median;
            f[index::MEAN_POS] = ((s.xy[0] / c + 0.5) / wf) as f32;
            f[index::MEAN_POS + 1] = ((s.xy[1] / c + 0.5) / hf) as f32;
            let p = &percentiles[l];
            for (k, base) in [index::P10_POS, index::P50_POS, index::P90_POS]
                .into_iter()
                .enumerate()
            {
                f[base] = ((p[k][0] + 0.5) / wf) as f32;
                f[base + 1] = ((p[k][1] + 0.5) / hf) as f32;
            }
            f[index::PIXEL_COUNT] = (s.count as f64 / (wf * hf)) as f32;
            let bw = s.max[0] as f64 - s.min[0] as f64 + 1.0;
            let bh = s.max[1] as f64 - s.min[1] as f64 + 1.0;
            f[index::HEIGHT_MINUS_WIDTH] = ((bh - bw) / hf) as f32;
            f
        })
        .collect();
    Ok(Features { rows })
}

/// Shannon entropy in nats of a probability vector (zero bins contribute nothing).
pub fn entropy(p: &[f64]) -> f64 {
    p.iter().filter(|&&v| v > 0.0).map(|&v| -v * v.ln()).sum()
}

/// The `q`-quantile (`q` in `[0, 1]`) of the values described by `hist` (`hist[i]` copies of
/// `offset + i`), with numpy's default linear interpolation.
fn hist_quantile(hist: &[u32], offset: u32, q: f64) -> f64 {
    let n: u64 = hist.iter().map(|&c| c as u64).sum();
    if n == 0 {
        return offset as f64;
    }
    let pos = q * (n - 1) as f64;
    let lo = pos.floor() as u64;
    let frac = pos - lo as f64;
    let kth = |k: u64| -> f64 {
        let mut acc = 0u64;
        for (i, &c) in hist.iter().enumerate() {
            acc += c as u64;
            if acc > k {
                return (offset as usize + i) as f64;
            }
        }
        (offset as usize + hist.len() - 1) as f64
    };
    let a = kth(lo);
    if frac == 0.0 {
        a
    } else {
        a + frac * (kth(lo + 1) - a)
    }
}

/// 10th, 50th and 90th percentiles of x and of y for every superpixel, in pixels.
fn position_percentiles(w: usize, h: usize, labels: &[u32], sums: &[Sums]) -> Vec<[[f64; 2]; 3]> {
    // Histograms of x and y inside each bounding box, in one flat buffer.
    let mut offsets = Vec::with_capacity(sums.len() + 1);
    let mut total = 0usize;
    for s in sums {
        offsets.push(total);
        if s.count > 0 {
            total += (s.max[0] - s.min[0] + 1) as usize + (s.max[1] - s.min[1] + 1) as usize;
        }
    }
    let mut hist = vec![0u32; total];
    for y in 0..h {
        for (x, &l) in labels[y * w..(y + 1) * w].iter().enumerate() {
            let s = &sums[l as usize];
            let o = offsets[l as usize];
            let bw = (s.max[0] - s.min[0] + 1) as usize;
            hist[o + x - s.min[0] as usize] += 1;
            hist[o + bw + y - s.min[1] as usize] += 1;
        }
    }
    sums.iter()
        .enumerate()
        .map(|(l, s)| {
            if s.count == 0 {
                return [[0.0; 2]; 3];
            }
            let o = offsets[l];
            let bw = (s.max[0] - s.min[0] + 1) as usize;
            let bh = (s.max[1] - s.min[1] + 1) as usize;
            let hx = &hist[o..o + bw];
            let hy = &hist[o + bw..o + bw + bh];
            [0.1, 0.5, 0.9].map(|q| {
                [
                    hist_quantile(hx, s.min[0], q),
                    hist_quantile(hy, s.min[1], q),
                ]
            })
        })
        .collect()
}

/// Mean Gabor magnitudes (6 small then 6 large orientations) of every superpixel.
fn gabor_means(grey_full: &Plane, sp: &Superpixels, sums: &[Sums]) -> Vec<[f32; 12]> {
    let half = grey_full.downsample(2);
    let quarter = half.downsample(2);
    let small = gabor_magnitudes(&half, GABOR_KERNEL, GABOR_ORIENTATIONS);
    let large = gabor_magnitudes(&quarter, GABOR_KERNEL, GABOR_ORIENTATIONS);
    let (hw, hh) = (half.width, half.height);
    let (qw, qh) = (quarter.width, quarter.height);
    let n = sp.count();
    let full_w = sp.width() as usize;
    let labels = sp.labels();
    let sample = |x: usize, y: usize| -> [f32; 12] {
        let mut v = [0f32; 12];
        let (qx, qy) = ((x / 2).min(qw - 1), (y / 2).min(qh - 1));
        for k in 0..GABOR_ORIENTATIONS {
            v[k] = small[k].data[y * hw + x];
            v[6 + k] = large[k].data[qy * qw + qx];
        }
        v
    };
    let bands: Vec<(Vec<[f32; 12]>, Vec<u32>)> = (0..hh.div_ceil(BAND))
        .into_par_iter()
        .map(|band| {
            let (mut acc, mut counts) = (vec![[0f32; 12]; n], vec![0u32; n]);
            for y in band * BAND..((band + 1) * BAND).min(hh) {
                for x in 0..hw {
                    let l = labels[2 * y * full_w + 2 * x] as usize;
                    let v = sample(x, y);
                    for k in 0..12 {
                        acc[l][k] += v[k];
                    }
                    counts[l] += 1;
                }
            }
            (acc, counts)
        })
        .collect();
    let (mut acc, mut counts) = (vec![[0f32; 12]; n], vec![0u32; n]);
    for (band_acc, band_counts) in &bands {
        for i in 0..n {
            for k in 0..12 {
                acc[i][k] += band_acc[i][k];
            }
            counts[i] += band_counts[i];
        }
    }
    acc.into_iter()
        .zip(counts)
        .zip(sums)
        .map(|((a, c), s)| {
            if c > 0 {
                a.map(|v| v / c as f32)
            } else {
                let p = s.first as usize;
                let (x, y) = ((p % full_w) / 2, (p / full_w) / 2);
                sample(x.min(hw - 1), y.min(hh - 1))
            }
        })
        .collect()
}

#[cfg(test)]
mod tests;
