//! SLIC superpixels (Achanta et al. 2012), as scikit-image's `slic` computes them.
//!
//! What happens, in order (the numbers are the defaults, [`SlicParams::default`]):
//!
//! 1. The frame is averaged down by `downsample` = 2 (640x480 becomes 320x240). SLIC's
//!    output is about 300 regions of about 1000 pixels behind a sigma-8 blur, so clustering at
//!    half resolution changes region borders by at most one full-resolution pixel while
//!    cutting the work by four; `downsample = 1` clusters at full resolution.
//! 2. Gaussian blur of the sRGB channels with `sigma_px` = 8 full-resolution pixels (the
//!    original code's `slic(..., sigma=8)`; scikit-image blurs before converting to Lab),
//!    separable, scipy's `reflect` border, truncated at 4 sigma.
//! 3. Conversion to CIELAB through lookup tables (the crate's private `color::LabTable`).
//! 4. `segments` = 300 cluster centres on a regular grid of step `S = sqrt(N / segments)`;
//!    10 iterations of k-means with the SLIC distance
//!    `D^2 = d_lab^2 / m^2 + d_xy^2 / S^2` (`m` = `compactness` = 15), which is
//!    scikit-image's scaling. Each centre updates only the pixels of its `2S x 2S` window
//!    (the SLIC paper's search region; scikit-image searches `4S x 4S`); a pixel outside
//!    every window keeps its previous cluster. The assignment runs in parallel over bands
//!    of rows (each band visits the centres whose window meets it) with a branch-free,
//!    vectorised inner loop; the centre update is a parallel sum.
//! 5. Connectivity: scikit-image's `_enforce_label_connectivity`. Components are visited in
//!    raster order; each 4-connected component becomes its own label, and a component smaller
//!    than `min_size_factor * N / segments` pixels is merged into the component left of or
//!    above its first pixel. Labels come out dense, `0..count`, numbered in raster order of
//!    their first pixel.
//! 6. Labels are copied back to full resolution (nearest neighbour: each working pixel
//!    becomes a `downsample x downsample` block), which keeps every label one 4-connected
//!    region.

use crate::blur::gaussian_blur;
use crate::color::LabTable;
use crate::error::{Result, SegmentError, invalid};
use crate::simd::dispatch_avx2;
use groundnav_core::Plane;
use image::RgbImage;
use rayon::prelude::*;

/// Parameters of [`slic`].
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SlicParams {
    /// Desired number of superpixels (the result is near it, not equal).
    pub segments: u32,
    /// SLIC compactness `m`: weight of distance in the image plane against Lab distance.
    pub compactness: f32,
    /// Standard deviation of the Gaussian pre-blur, in full-resolution pixels (0 = none).
    pub sigma_px: f32,
    /// Number of k-means iterations.
    pub iterations: u32,
    /// Cluster on a frame averaged down by this integer factor (1 = full resolution).
    pub downsample: u32,
    /// Components smaller than this fraction of the nominal superpixel area are merged.
    pub min_size_factor: f32,
}

impl Default for SlicParams {
    fn default() -> Self {
        Self {
            segments: 300,
            compactness: 15.0,
            sigma_px: 8.0,
            iterations: 10,
            downsample: 2,
            min_size_factor: 0.5,
        }
    }
}

impl SlicParams {
    fn validate(&self) -> Result<()> {
        if self.segments == 0 {
            return Err(invalid("segments", "must be at least 1"));
        }
        if !(self.compactness.is_finite() && self.compactness > 0.0) {
            return Err(invalid("compactness", "must be a positive number"));
        }
        if !(self.sigma_px.is_finite() && self.sigma_px >= 0.0) {
            return Err(invalid("sigma_px", "must be zero or positive"));
        }
        if self.downsample == 0 || self.downsample > 8 {
            return Err(invalid("downsample", "must be in 1..=8"));
        }
        if !(self.min_size_factor.is_finite() && (0.0..1.0).contains(&self.min_size_factor)) {
            return Err(invalid("min_size_factor", "must be in [0, 1)"));
        }
        Ok(())
    }
}

/// A dense labelling of a frame's pixels into `count` superpixels.
#[derive(Debug, Clone, PartialEq)]
pub struct Superpixels {
    width: u32,
    height: u32,
    labels: Vec<u32>,
    count: u32,
}

impl Superpixels {
    /// Wraps a row-major label map. Labels must be dense: every value in `0..count` occurs,
    /// where `count = max + 1`.
    pub fn from_labels(width: u32, height: u32, labels: Vec<u32>) -> Result<Self> {
        let n = width as usize * height as usize;
        if labels.len() != n || n == 0 {
            return Err(SegmentError::InvalidLabels(format!(
                "{} labels for a {width}x{height} frame",
                labels.len()
            )));
        }
        let count = labels.iter().copied().max().unwrap_or(0) + 1;
        if count as usize > n {
            return Err(SegmentError::InvalidLabels(format!(
                "label {} exceeds the pixel count",
                count - 1
            )));
        }
        let mut seen = vec![false; count as usize];
        for &l in &labels {
            seen[l as usize] = true;
        }
        if let Some(missing) = seen.iter().position(|s| !s) {
            return Err(SegmentError::InvalidLabels(format!(
                "label {missing} is unused; labels must be 0..{count} without gaps"
            )));
        }
        Ok(Self {
            width,
            height,
            labels,
            count,
        })
    }

    /// Frame width, pixels.
    pub fn width(&self) -> u32 {
        self.width
    }
    /// Frame height, pixels.
    pub fn height(&self) -> u32 {
        self.height
    }
    /// Number of superpixels; labels are `0..count`.
    pub fn count(&self) -> usize {
        self.count as usize
    }
    /// Row-major labels, one per pixel.
    pub fn labels(&self) -> &[u32] {
        &self.labels
    }
    /// Label of pixel (`x`, `y`).
    pub fn label(&self, x: u32, y: u32) -> u32 {
        self.labels[y as usize * self.width as usize + x as usize]
    }
    /// Pixel count of each superpixel.
    pub fn sizes(&self) -> Vec<u32> {
        let mut s = vec![0u32; self.count()];
        for &l in &self.labels {
            s[l as usize] += 1;
        }
        s
    }
    /// `true` for pixels whose right or lower neighbour has another label (a 1-pixel
    /// boundary map, for drawing).
    pub fn boundaries(&self) -> Vec<bool> {
        let (w, h) = (self.width as usize, self.height as usize);
        let mut b = vec![false; w * h];
        for y in 0..h {
            for x in 0..w {
                let l = self.labels[y * w + x];
                if (x + 1 < w && self.labels[y * w + x + 1] != l)
                    || (y + 1 < h && self.labels[(y + 1) * w + x] != l)
                {
                    b[y * w + x] = true;
                }
            }
        }
        b
    }
    /// Number of 4-connected components of each label (1 everywhere for SLIC output).
    pub fn components_per_label(&self) -> Vec<u32> {
        let comps =
            connected_components(self.width as usize, self.height as usize, &self.labels, 0);
        let mut per = vec![0u32; self.count()];
        let mut first_label = vec![u32::MAX; comps.1];
        for (i, &c) in comps.0.iter().enumerate() {
            if first_label[c as usize] == u32::MAX {
                first_label[c as usize] = self.labels[i];
                per[self.labels[i] as usize] += 1;
            }
        }
        per
    }
}

#[derive(Clone, Copy, Debug, Default)]
struct Centre {
    l: f32,
    a: f32,
    b: f32,
    x: f32,
    y: f32,
}

/// Runs SLIC on an sRGB frame (see the module documentation for the exact steps).
pub fn slic(image: &RgbImage, params: &SlicParams) -> Result<Superpixels> {
    params.validate()?;
    let f = params.downsample as usize;
    let (fw, fh) = (image.width() as usize, image.height() as usize);
    let min = 4 * f;
    if fw < min || fh < min {
        return Err(SegmentError::ImageTooSmall {
            width: image.width(),
            height: image.height(),
            min_width: min as u32,
            min_height: min as u32,
        });
    }
    let lab = working_lab(image, f, params.sigma_px / f as f32);
    let (w, h) = (lab[0].width, lab[0].height);
    let labels = kmeans(&lab, params);
    let min_size =
        (params.min_size_factor as f64 * (w * h) as f64 / params.segments as f64) as usize;
    let (labels, count) = connected_components(w, h, &labels, min_size);

    let full = if f == 1 {
        labels
    } else {
        let mut full = vec![0u32; fw * fh];
        let xmap: Vec<u32> = (0..fw).map(|x| (x / f).min(w - 1) as u32).collect();
        full.par_chunks_mut(fw).enumerate().for_each(|(y, row)| {
            let src = &labels[(y / f).min(h - 1) * w..][..w];
            for (v, &sx) in row.iter_mut().zip(&xmap) {
                *v = src[sx as usize];
            }
        });
        full
    };
    Ok(Superpixels {
        width: image.width(),
        height: image.height(),
        labels: full,
        count: count as u32,
    })
}

/// L, a, b planes of the frame averaged down by `factor` and blurred by `sigma` working
/// pixels.
fn working_lab(image: &RgbImage, factor: usize, sigma: f32) -> [Plane; 3] {
    let (fw, fh) = (image.width() as usize, image.height() as usize);
    let (w, h) = (fw / factor, fh / factor);
    let raw = image.as_raw();
    let inv = 1.0 / (factor * factor) as f32;
    let mut rgb: [Plane; 3] = std::array::from_fn(|_| Plane::zeros(w, h));
    {
        let [r, g, b] = &mut rgb;
        r.data
            .par_chunks_mut(w)
            .zip(g.data.par_chunks_mut(w))
            .zip(b.data.par_chunks_mut(w))
            .enumerate()
            .for_each_init(
                || vec![0u32; w * 3],
                |acc, (y, ((rr, gr), br))| {
                    // Integer block sums: every partial sum is an integer below 2^24, so they
                    // equal the f32 sums pixel by pixel exactly, in any order.
                    acc.iter_mut().for_each(|a| *a = 0);
                    for sy in y * factor..(y + 1) * factor {
                        let src = &raw[sy * fw * 3..][..w * factor * 3];
                        for (a, block) in acc.chunks_exact_mut(3).zip(src.chunks_exact(factor * 3))
                        {
                            for p in block.chunks_exact(3) {
                                for c in 0..3 {
                                    a[c] += p[c] as u32;
                                }
                            }
                        }
                    }
                    for (x, a) in acc.chunks_exact(3).enumerate() {
                        rr[x] = a[0] as f32 * inv;
                        gr[x] = a[1] as f32 * inv;
                        br[x] = a[2] as f32 * inv;
                    }
                },
            );
    }
    let rgb = rgb.map(|p| gaussian_blur(&p, sigma));
    let table = LabTable::get();
    let mut lab: [Plane; 3] = std::array::from_fn(|_| Plane::zeros(w, h));
    {
        let [l, a, b] = &mut lab;
        l.data
            .par_chunks_mut(w)
            .zip(a.data.par_chunks_mut(w))
            .zip(b.data.par_chunks_mut(w))
            .enumerate()
            .for_each(|(y, ((lr, ar), br))| {
                let (r, g, bl) = (rgb[0].row(y), rgb[1].row(y), rgb[2].row(y));
                for x in 0..w {
                    let v = table.lab(r[x], g[x], bl[x]);
                    lr[x] = v[0];
                    ar[x] = v[1];
                    br[x] = v[2];
                }
            });
    }
    lab
}

/// The k-means part of SLIC: returns one (not yet connected) cluster index per working pixel.
fn kmeans(lab: &[Plane; 3], params: &SlicParams) -> Vec<u32> {
    let (w, h) = (lab[0].width, lab[0].height);
    let step = ((w * h) as f64 / params.segments as f64).sqrt().max(1.0);
    let nx = ((w as f64 / step).round() as usize).max(1);
    let ny = ((h as f64 / step).round() as usize).max(1);
    let mut centres: Vec<Centre> = Vec::with_capacity(nx * ny);
    for j in 0..ny {
        for i in 0..nx {
            let x = ((i as f64 + 0.5) * w as f64 / nx as f64) as usize;
            let y = ((j as f64 + 0.5) * h as f64 / ny as f64) as usize;
            let p = y * w + x;
            centres.push(Centre {
                l: lab[0].data[p],
                a: lab[1].data[p],
                b: lab[2].data[p],
                x: x as f32,
                y: y as f32,
            });
        }
    }
    let s = step as f32;
    let inv_m2 = 1.0 / (params.compactness * params.compactness);
    let inv_s2 = 1.0 / (s * s);
    let xs: Vec<f32> = (0..w).map(|x| x as f32).collect();
    let mut labels = vec![0u32; w * h];
    let mut dist = vec![f32::INFINITY; w * h];
    // Bands of rows processed in parallel; each band visits the centres whose window
    // meets it, so no two threads write the same pixel.
    let band_rows = h.div_ceil(rayon::current_num_threads().max(1) * 4).max(1);

    for _ in 0..params.iterations.max(1) {
        // Assignment: every centre updates the pixels of its 2S x 2S window (the SLIC
        // paper's search region) whose current distance is larger. The inner loop over a
        // window row is branch-free and vectorised.
        let centres_ref = &centres;
        labels
            .par_chunks_mut(w * band_rows)
            .zip(dist.par_chunks_mut(w * band_rows))
            .enumerate()
            .for_each(|(band, (lab_band, dist_band))| {
                let window = Window {
                    lab,
                    xs: &xs,
                    s,
                    inv_m2,
                    inv_s2,
                };
                assign_band(&window, centres_ref, band * band_rows, lab_band, dist_band);
            });

        // Update: mean Lab and position of each cluster (empty clusters keep their centre).
        let k = centres.len();
        let sums = labels
            .par_chunks(w)
            .enumerate()
            .fold(
                || vec![[0f64; 6]; k],
                |mut acc, (y, row)| {
                    accumulate_row(&mut acc, row, lab, y);
                    acc
                },
            )
            .reduce(
                || vec![[0f64; 6]; k],
                |mut a, b| {
                    for (x, y) in a.iter_mut().zip(&b) {
                        for i in 0..6 {
                            x[i] += y[i];
                        }
                    }
                    a
                },
            );
        for (c, s) in centres.iter_mut().zip(&sums) {
            if s[5] > 0.0 {
                let n = s[5];
                *c = Centre {
                    l: (s[0] / n) as f32,
                    a: (s[1] / n) as f32,
                    b: (s[2] / n) as f32,
                    x: (s[3] / n) as f32,
                    y: (s[4] / n) as f32,
                };
            }
        }
    }
    labels
}

dispatch_avx2! {
    /// Adds the L, a, b, x, y and count of each pixel of row `y` (cluster indices `row`) to
    /// its cluster's sums in `acc`, pixel by pixel (the six sums of a pixel are independent,
    /// so they are added as one vector).
    fn accumulate_row(acc: &mut [[f64; 6]], row: &[u32], lab: &[Plane; 3], y: usize) =>
        accumulate_row_body
}

#[inline(always)]
fn accumulate_row_body(acc: &mut [[f64; 6]], row: &[u32], lab: &[Plane; 3], y: usize) {
    let (l, a, b) = (lab[0].row(y), lab[1].row(y), lab[2].row(y));
    let yf = y as f64;
    for (x, ((&lbl, &lv), (&av, &bv))) in row.iter().zip(l).zip(a.iter().zip(b)).enumerate() {
        let v = [lv as f64, av as f64, bv as f64, x as f64, yf, 1.0];
        for (s, v) in acc[lbl as usize].iter_mut().zip(v) {
            *s += v;
        }
    }
}

/// What the assignment step of [`kmeans`] reads besides the centres.
struct Window<'a> {
    /// The L, a, b planes.
    lab: &'a [Plane; 3],
    /// `x` of every column as `f32`, pixels.
    xs: &'a [f32],
    /// Grid step `S`, pixels: a centre's window is `2S x 2S`.
    s: f32,
    /// `1 / m^2`.
    inv_m2: f32,
    /// `1 / S^2`.
    inv_s2: f32,
}

dispatch_avx2! {
    /// The assignment step for one band of rows starting at row `y0`: every centre updates
    /// the pixels of its window in the band whose current distance is larger (the band's
    /// distances are reset first).
    fn assign_band(
        window: &Window,
        centres: &[Centre],
        y0: usize,
        lab_band: &mut [u32],
        dist_band: &mut [f32],
    ) => assign_band_body
}

#[inline(always)]
fn assign_band_body(
    window: &Window,
    centres: &[Centre],
    y0: usize,
    lab_band: &mut [u32],
    dist_band: &mut [f32],
) {
    let &Window {
        lab,
        xs,
        s,
        inv_m2,
        inv_s2,
    } = window;
    let w = xs.len();
    dist_band.iter_mut().for_each(|d| *d = f32::INFINITY);
    let y1 = y0 + lab_band.len() / w;
    for (k, c) in centres.iter().enumerate() {
        let wy0 = ((c.y - s).ceil().max(0.0) as usize).max(y0);
        let wy1 = (((c.y + s).floor() as isize + 1).max(0) as usize).min(y1);
        if wy0 >= wy1 {
            continue;
        }
        let wx0 = (c.x - s).ceil().max(0.0) as usize;
        let wx1 = (((c.x + s).floor() as isize + 1).max(0) as usize).min(w);
        if wx0 >= wx1 {
            continue;
        }
        let kk = k as u32;
        for y in wy0..wy1 {
            let dy = y as f32 - c.y;
            let dy2 = dy * dy * inv_s2;
            let off = (y - y0) * w;
            let lrow = &lab[0].row(y)[wx0..wx1];
            let arow = &lab[1].row(y)[wx0..wx1];
            let brow = &lab[2].row(y)[wx0..wx1];
            let xrow = &xs[wx0..wx1];
            let drow = &mut dist_band[off + wx0..off + wx1];
            let orow = &mut lab_band[off + wx0..off + wx1];
            let inputs = lrow.iter().zip(arow).zip(brow.iter().zip(xrow));
            for ((d, o), ((&lv, &av), (&bv, &xv))) in
                drow.iter_mut().zip(orow.iter_mut()).zip(inputs)
            {
                let dl = lv - c.l;
                let da = av - c.a;
                let db = bv - c.b;
                let dx = xv - c.x;
                let dist = (dl * dl + da * da + db * db) * inv_m2 + dx * dx * inv_s2 + dy2;
                let better = dist < *d;
                *d = if better { dist } else { *d };
                *o = if better { kk } else { *o };
            }
        }
    }
}

/// Relabels `labels` so that each 4-connected component is one label, merging components
/// smaller than `min_size` pixels into the component left of / above their first pixel
/// (scikit-image's rule). Returns the new labels and their count.
pub(crate) fn connected_components(
    w: usize,
    h: usize,
    labels: &[u32],
    min_size: usize,
) -> (Vec<u32>, usize) {
    const UNSET: u32 = u32::MAX;
    let mut out = vec![UNSET; w * h];
    let mut stack: Vec<usize> = Vec::new();
    let mut members: Vec<usize> = Vec::new();
    let mut next = 0u32;
    for start in 0..w * h {
        if out[start] != UNSET {
            continue;
        }
        let lbl = labels[start];
        let (sx, sy) = (start % w, start / w);
        // In raster order the left and upper neighbours are already labelled.
        let adjacent = if sx > 0 {
            Some(out[start - 1])
        } else if sy > 0 {
            Some(out[start - w])
        } else {
            None
        };
        members.clear();
        stack.clear();
        stack.push(start);
        out[start] = next;
        while let Some(p) = stack.pop() {
            members.push(p);
            let (x, y) = (p % w, p / w);
            let mut visit = |q: usize| {
                if out[q] == UNSET && labels[q] == lbl {
                    out[q] = next;
                    stack.push(q);
                }
            };
            if x > 0 {
                visit(p - 1);
            }
            if x + 1 < w {
                visit(p + 1);
            }
            if y > 0 {
                visit(p - w);
            }
            if y + 1 < h {
                visit(p + w);
            }
        }
        match adjacent {
            Some(adj) if members.len() < min_size => {
                for &p in &members {
                    out[p] = adj;
                }
            }
            _ => next += 1,
        }
    }
    (out, next as usize)
}

#[cfg(test)]
mod tests;
