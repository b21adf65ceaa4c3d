//! Superpixel features that do not hinge on absolute colour (issue #30 item 3): colour,
//! brightness, texture and edges measured so that a colour cast or an exposure error of the
//! camera leaves them (nearly) unchanged. [`crate::FeatureSet::Invariant`] appends these
//! [`INVARIANT_COUNT`] features to the report's 41.
//!
//! **Why these.** Real small-robot frames differ from the training scenes mostly by a cast
//! (the pink of a camera module without an infrared filter, white-balance errors: to first
//! order a gain per channel, the von Kries model) and by exposure (one gain for all
//! channels), and their floors are ones no training scene had. In log space both are
//! additive: with `ℓ_c = ln(c + 1)` for an 8-bit channel `c`, a gain `k_c` adds `ln k_c`
//! to `ℓ_c` (up to the `+1` that keeps black finite, and up to clipping at 255). So every
//! feature here is a difference of log values, which cancels the gains:
//!
//! - **Log-chromaticity** `u = ℓ_R − ℓ_G`, `v = ℓ_B − ℓ_G` (a cast adds a constant to each)
//!   and **log-brightness** `L = (ℓ_R + ℓ_G + ℓ_B) / 3` (exposure and a cast add a constant).
//! - **Grey-world normalised** (features 0–2): the superpixel's mean `u`, `v`, `L` minus
//!   their means over the whole image (grey world in log space: the image's geometric-mean
//!   colour is taken to be neutral). Cancels any per-channel gain exactly.
//! - **Relative to the near floor** (3–5): the same means minus the means over the
//!   image's bottom-centre region ([`reference_region`]: the middle half of the columns,
//!   the bottom fifth of the rows), which a small robot's camera almost always sees as the
//!   floor it stands on. "Looks like the floor under the car" is the question a floor
//!   classifier asks of a floor it has never seen; this answers it in a cast-free space.
//! - **Colour and brightness spread** (6, 7): the standard deviation inside the superpixel
//!   of `(u, v)` (root of the summed variances) and of `L`: the texture of colour and of
//!   log-contrast, both unchanged by gains.
//! - **Edges** (8–13) on the log-brightness plane, whose gradients gains do not change:
//!   central differences `g_x = (L(x+1) − L(x−1)) / 2` (one-sided, halved, at the border),
//!   likewise `g_y`; a pixel is an *edge pixel* when `|g| > `[`EDGE_THRESHOLD`] (a step of
//!   about 10 % in brightness between two flat regions gives `|g| = ln(1.1)/2 ≈ 0.048` at
//!   the two pixels beside it, so steps of more than about 10.5 % count). Feature 8 is the
//!   share of the superpixel's pixels that are edge pixels (edge density), 9 the mean `|g|`,
//!   and 10–13 the shares of its edge pixels whose gradient direction is nearest 0°, 45°,
//!   90° or 135° (x right, y down; 0° = brightness changes along x, a vertical edge), zero
//!   when it has no edge pixel. Floors seen from a low camera are mostly smooth or carry
//!   the perspective lines of tiles and tape; objects standing on them carry vertical edges.
//!
//! The Gabor and grey-histogram features of the report stay beside these (they are
//! contrast- and exposure-dependent), so the SVM chooses. Costs one pass over the pixels
//! with table look-ups and no transcendental function per pixel (see docs/benchmarks.md).

use crate::error::Result;
use crate::features::check_frame;
use crate::superpixels::Superpixels;
use image::RgbImage;
use std::sync::OnceLock;

/// Number of invariant features per superpixel.
pub const INVARIANT_COUNT: usize = 14;

/// Names of the invariant features, in order (model files list them after the report's 41).
pub const INVARIANT_NAMES: [&str; INVARIANT_COUNT] = [
    "gw_log_rg",
    "gw_log_bg",
    "gw_log_brightness",
    "ref_log_rg",
    "ref_log_bg",
    "ref_log_brightness",
    "log_chroma_std",
    "log_brightness_std",
    "edge_density",
    "log_gradient_mean",
    "edge_share_0",
    "edge_share_45",
    "edge_share_90",
    "edge_share_135",
];

/// An edge pixel has a log-brightness gradient magnitude above this (natural-log units per
/// pixel, central differences): a step of about 10.5 % between flat regions.
pub const EDGE_THRESHOLD: f32 = 0.05;

/// `tan(22.5°)`: the bounds between the four orientation bins.
const TAN_22_5: f32 = 0.414_213_57;

/// The bottom-centre reference region of a `width x height` image: columns
/// `[width/4, 3 width/4)` and rows `[height - height/5, height)` (integer division; at least
/// one row and one column).
pub fn reference_region(
    width: usize,
    height: usize,
) -> (std::ops::Range<usize>, std::ops::Range<usize>) {
    let x0 = width / 4;
    let x1 = (3 * width / 4).max(x0 + 1).min(width);
    let y1 = height;
    let y0 = (height - height / 5).min(height.saturating_sub(1));
    (x0..x1, y0..y1)
}

/// `ln(c + 1)` for every 8-bit value `c`.
fn log_table() -> &'static [f32; 256] {
    static TABLE: OnceLock<[f32; 256]> = OnceLock::new();
    TABLE.get_or_init(|| std::array::from_fn(|c| ((c + 1) as f64).ln() as f32))
}

/// Per-superpixel sums of the invariant pass.
#[derive(Clone, Copy, Default)]
struct Sums {
    /// Sums of u, v, L.
    mean: [f64; 3],
    /// Sums of u², v², L².
    square: [f64; 3],
    /// Sum of the gradient magnitude.
    gradient: f64,
    /// Edge pixels per orientation bin.
    edges: [u32; 4],
    count: u32,
}

/// The [`INVARIANT_COUNT`] invariant features (module table) of every superpixel of
/// `image`, row `i` for label `i`.
pub fn invariant_features(
    image: &RgbImage,
    superpixels: &Superpixels,
) -> Result<Vec<[f32; INVARIANT_COUNT]>> {
    check_frame(image, superpixels)?;
    let (w, h) = (image.width() as usize, image.height() as usize);
    let table = log_table();
    let raw = image.as_raw();
    // Per-pixel u, v and L.
    let mut uv = vec![[0f32; 2]; w * h];
    let mut lum = vec![0f32; w * h];
    for ((p, o), l) in raw.chunks_exact(3).zip(&mut uv).zip(&mut lum) {
        let (r, g, b) = (
            table[p[0] as usize],
            table[p[1] as usize],
            table[p[2] as usize],
        );
        *o = [r - g, b - g];
        *l = (r + g + b) / 3.0;
    }
    let image_mean = region_mean(&uv, &lum, w, 0..w, 0..h);
    let (rx, ry) = reference_region(w, h);
    let reference = region_mean(&uv, &lum, w, rx, ry);

    let n = superpixels.count();
    let labels = superpixels.labels();
    let mut sums = vec![Sums::default(); n];
    for y in 0..h {
        let (ym, yp) = (y.saturating_sub(1), (y + 1).min(h - 1));
        let row = &lum[y * w..(y + 1) * w];
        let (up, down) = (&lum[ym * w..(ym + 1) * w], &lum[yp * w..(yp + 1) * w]);
        for x in 0..w {
            let (xm, xp) = (x.saturating_sub(1), (x + 1).min(w - 1));
            let gx = 0.5 * (row[xp] - row[xm]);
            let gy = 0.5 * (down[x] - up[x]);
            let magnitude = (gx * gx + gy * gy).sqrt();
            let i = y * w + x;
            let s = &mut sums[labels[i] as usize];
            let [u, v] = uv[i];
            let l = lum[i];
            for (k, value) in [u, v, l].into_iter().enumerate() {
                s.mean[k] += value as f64;
                s.square[k] += (value * value) as f64;
            }
            s.gradient += magnitude as f64;
            s.count += 1;
            if magnitude > EDGE_THRESHOLD {
                s.edges[orientation_bin(gx, gy)] += 1;
            }
        }
    }
    Ok(sums
        .iter()
        .map(|s| {
            let c = s.count.max(1) as f64;
            let mean = s.mean.map(|v| v / c);
            let var: [f64; 3] =
                std::array::from_fn(|k| (s.square[k] / c - mean[k] * mean[k]).max(0.0));
            let edges: u32 = s.edges.iter().sum();
            let mut f = [0f32; INVARIANT_COUNT];
            for (k, m) in mean.iter().enumerate() {
                f[k] = (m - image_mean[k]) as f32;
                f[3 + k] = (m - reference[k]) as f32;
            }
            f[6] = (var[0] + var[1]).sqrt() as f32;
            f[7] = var[2].sqrt() as f32;
            f[8] = (edges as f64 / c) as f32;
            f[9] = (s.gradient / c) as f32;
            for (share, &e) in f[10..].iter_mut().zip(&s.edges) {
                *share = if edges > 0 {
                    (e as f64 / edges as f64) as f32
                } else {
                    0.0
                };
            }
            f
        })
        .collect())
}

/// Mean `u`, `v`, `L` over the pixels of columns `xs` and rows `ys`.
fn region_mean(
    uv: &[[f32; 2]],
    lum: &[f32],
    w: usize,
    xs: std::ops::Range<usize>,
    ys: std::ops::Range<usize>,
) -> [f64; 3] {
    let mut sum = [0f64; 3];
    let mut count = 0usize;
    for y in ys {
        for x in xs.clone() {
            let i = y * w + x;
            sum[0] += uv[i][0] as f64;
            sum[1] += uv[i][1] as f64;
            sum[2] += lum[i] as f64;
            count += 1;
        }
    }
    sum.map(|v| v / count.max(1) as f64)
}

/// Orientation bin of a gradient: 0 (nearest 0°, brightness changing along x), 1 (45°:
/// x and y grow together), 2 (90°), 3 (135°).
fn orientation_bin(gx: f32, gy: f32) -> usize {
    let (ax, ay) = (gx.abs(), gy.abs());
    if ay <= TAN_22_5 * ax {
        0
    } else if ax <= TAN_22_5 * ay {
        2
    } else if (gx > 0.0) == (gy > 0.0) {
        1
    } else {
        3
    }
}

#[cfg(test)]
mod tests;
