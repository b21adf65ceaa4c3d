//! Canny edge detection with OpenCV's `cv2.Canny(grey, low, high)` semantics (aperture 3,
//! L1 gradient norm), which the original code called with thresholds 50 and 150.
//!
//! Steps: 3x3 Sobel derivatives (replicated border); magnitude `|dx| + |dy|`; non-maximum
//! suppression along the gradient quantised to 0, 45, 90 or 135 degrees with OpenCV's
//! fixed-point `tan(22.5)` test and its asymmetric comparisons (`>` against one neighbour,
//! `>=` against the other on the horizontal and vertical directions); a pixel is a
//! candidate when its magnitude is above `low`, strong when above `high`; hysteresis keeps
//! candidates 8-connected to a strong pixel.
//!
//! Sobel and the suppression run in parallel over bands of 16 rows, each with buffers of its
//! own (small, so no page faults); hysteresis grows from the strong pixels the bands
//! collected. The result is that of the pixel-by-pixel definition (tested against it).
//! Measured against imageproc's `canny` (19.5 ms in CRATES.md, with a fixed sigma-1.4 blur
//! this version does not do): see the crate benchmarks.

use crate::error::{Result, invalid};
use crate::simd::dispatch_avx2;
use image::GrayImage;
use rayon::prelude::*;

/// Canny thresholds on the L1 gradient magnitude of an 8-bit grey image.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CannyParams {
    /// Hysteresis low threshold.
    pub low: f32,
    /// Hysteresis high threshold.
    pub high: f32,
}

impl Default for CannyParams {
    fn default() -> Self {
        Self {
            low: 50.0,
            high: 150.0,
        }
    }
}

/// A binary edge map, row-major, `true` = edge pixel.
#[derive(Debug, Clone, PartialEq)]
pub struct EdgeMap {
    /// Width, pixels.
    pub width: usize,
    /// Height, pixels.
    pub height: usize,
    /// `width * height` flags.
    pub edges: Vec<bool>,
}

impl EdgeMap {
    /// Number of edge pixels.
    pub fn count(&self) -> usize {
        self.edges.iter().filter(|&&e| e).count()
    }
    /// Edge flag of pixel (`x`, `y`).
    pub fn at(&self, x: usize, y: usize) -> bool {
        self.edges[y * self.width + x]
    }
}

const SHIFT: u32 = 15;
const TG22: i64 = 13573; // round(tan(22.5 deg) * 2^15)

/// Runs Canny on an 8-bit grey image.
pub fn canny(grey: &GrayImage, params: CannyParams) -> Result<EdgeMap> {
    if !(params.low.is_finite() && params.high.is_finite() && params.low >= 0.0) {
        return Err(invalid("low", "thresholds must be finite and non-negative"));
    }
    let (low, high) = if params.low > params.high {
        (params.high, params.low) // OpenCV swaps them too
    } else {
        (params.low, params.high)
    };
    let (w, h) = (grey.width() as usize, grey.height() as usize);
    if w == 0 || h == 0 {
        return Ok(EdgeMap {
            width: w,
            height: h,
            edges: vec![],
        });
    }
    let low_i = low.floor() as i32; // m > low  <=>  m > floor(low) for integer m
    let high_i = high.floor() as i32;

    // Sobel and non-maximum suppression by bands of rows, in parallel: each band computes
    // the derivatives of its rows and the magnitudes of one more row on each side into
    // buffers of its own (small, so no page faults), then classifies its pixels.
    // Classes: 0 = none, 1 = weak candidate, 2 = strong.
    let mut class = vec![0u8; w * h];
    let strong: Vec<Vec<usize>> = class
        .par_chunks_mut(w * BAND_ROWS)
        .enumerate()
        .map(|(band, cls)| nms_band(grey, band * BAND_ROWS, (low_i, high_i), cls))
        .collect();

    // Hysteresis: grow from strong pixels through 8-connected candidates.
    let mut edges = vec![false; w * h];
    let mut stack: Vec<usize> = Vec::new();
    for &i in strong.iter().flatten() {
        if edges[i] {
            continue;
        }
        edges[i] = true;
        stack.push(i);
        while let Some(p) = stack.pop() {
            let (x, y) = ((p % w) as isize, (p / w) as isize);
            for dyy in -1..=1isize {
                for dxx in -1..=1isize {
                    let (nx, ny) = (x + dxx, y + dyy);
                    if nx < 0 || ny < 0 || nx >= w as isize || ny >= h as isize {
                        continue;
                    }
                    let q = ny as usize * w + nx as usize;
                    if class[q] != 0 && !edges[q] {
                        edges[q] = true;
                        stack.push(q);
                    }
                }
            }
        }
    }
    Ok(EdgeMap {
        width: w,
        height: h,
        edges,
    })
}

/// Rows per band of the parallel Sobel and non-maximum suppression.
const BAND_ROWS: usize = 16;

/// Sobel derivatives and non-maximum suppression of the rows from `y0` of `grey` that
/// `class` holds (whole rows): their classes into `class` under the integer `(low, high)`
/// thresholds; returns the image indices of their strong pixels, in row-major order.
fn nms_band(grey: &GrayImage, y0: usize, (low, high): (i32, i32), class: &mut [u8]) -> Vec<usize> {
    let (w, h) = (grey.width() as usize, grey.height() as usize);
    let src = grey.as_raw();
    let rows = class.len() / w;
    let mut strong = Vec::new();
    // Magnitudes of rows y0-1 ..= y0+rows, padded by one zero column on each side; rows
    // outside the image stay zero (OpenCV's border for the suppression).
    let pw = w + 2;
    let mut mag = vec![0i32; pw * (rows + 2)];
    let mut dx = vec![0i16; w * rows];
    let mut dy = vec![0i16; w * rows];
    let (mut scratch_x, mut scratch_y) = (vec![0i16; w], vec![0i16; w]);
    for k in 0..rows + 2 {
        let Some(y) = (y0 + k).checked_sub(1).filter(|&y| y < h) else {
            continue;
        };
        let sobel_rows = SobelRows {
            up: &src[y.saturating_sub(1) * w..][..w],
            mid: &src[y * w..][..w],
            dn: &src[(y + 1).min(h - 1) * w..][..w],
        };
        let m = &mut mag[k * pw..][..pw][1..=w];
        if (1..=rows).contains(&k) {
            let (dxr, dyr) = (&mut dx[(k - 1) * w..][..w], &mut dy[(k - 1) * w..][..w]);
            sobel_row(&sobel_rows, dxr, dyr, m);
        } else {
            sobel_row(&sobel_rows, &mut scratch_x, &mut scratch_y, m);
        }
    }
    for r in 0..rows {
        let prev = &mag[r * pw..][..pw];
        let cur = &mag[(r + 1) * pw..][..pw];
        let next = &mag[(r + 2) * pw..][..pw];
        let cr = &mut class[r * w..][..w];
        for x in 0..w {
            let m = cur[x + 1];
            if m <= low {
                continue;
            }
            let xs = dx[r * w + x] as i64;
            let ys = dy[r * w + x] as i64;
            let ax = xs.abs();
            let ay = ys.abs() << SHIFT;
            let tg22x = ax * TG22;
            let keep = if ay < tg22x {
                m > cur[x] && m >= cur[x + 2]
            } else {
                let tg67x = tg22x + ((ax + ax) << SHIFT);
                if ay > tg67x {
                    m > prev[x + 1] && m >= next[x + 1]
                } else {
                    let s: isize = if (xs ^ ys) < 0 { -1 } else { 1 };
                    let xi = x as isize + 1;
                    m > prev[(xi - s) as usize] && m > next[(xi + s) as usize]
                }
            };
            if keep {
                if m > high {
                    cr[x] = 2;
                    strong.push((y0 + r) * w + x);
                } else {
                    cr[x] = 1;
                }
            }
        }
    }
    strong
}

/// The source rows above, at and below the row being differentiated (replicated at the
/// image's top and bottom), `w` pixels each.
struct SobelRows<'a> {
    up: &'a [u8],
    mid: &'a [u8],
    dn: &'a [u8],
}

dispatch_avx2! {
    /// The 3x3 Sobel derivatives `dx`, `dy` and the magnitude `|dx| + |dy|` of one row, the
    /// left and right borders replicated.
    fn sobel_row(rows: &SobelRows, dx: &mut [i16], dy: &mut [i16], mag: &mut [i32]) =>
        sobel_row_body
}

/// The Sobel derivatives `(dx, dy)` of a 3x3 neighbourhood: the row above (left, centre,
/// right), the centre row's left and right, and the row below.
#[inline(always)]
fn sobel(up: [u8; 3], mid: [u8; 2], dn: [u8; 3]) -> (i32, i32) {
    let [a, b, c] = up.map(i32::from);
    let [d, f] = mid.map(i32::from);
    let [g, h, i] = dn.map(i32::from);
    let gx = (c + 2 * f + i) - (a + 2 * d + g);
    let gy = (g + 2 * h + i) - (a + 2 * b + c);
    (gx, gy)
}

#[inline(always)]
fn sobel_row_body(rows: &SobelRows, dx: &mut [i16], dy: &mut [i16], mag: &mut [i32]) {
    let (up, mid, dn) = (rows.up, rows.mid, rows.dn);
    let w = mid.len();
    // One pixel from its left, centre and right columns (indices into the rows).
    let mut pixel = |x: usize, xl: usize, xr: usize| {
        let (gx, gy) = sobel(
            [up[xl], up[x], up[xr]],
            [mid[xl], mid[xr]],
            [dn[xl], dn[x], dn[xr]],
        );
        dx[x] = gx as i16;
        dy[x] = gy as i16;
        mag[x] = gx.abs() + gy.abs();
    };
    if w < 3 {
        for x in 0..w {
            pixel(x, x.saturating_sub(1), (x + 1).min(w - 1));
        }
        return;
    }
    pixel(0, 0, 1);
    pixel(w - 1, w - 2, w - 1);
    // Interior pixels 1..w-1: the same sums on shifted slices, vectorised.
    let n = w - 2;
    let (ul, uc, ur) = (&up[..n], &up[1..n + 1], &up[2..n + 2]);
    let (ml, mr) = (&mid[..n], &mid[2..n + 2]);
    let (dl, dc, dr) = (&dn[..n], &dn[1..n + 1], &dn[2..n + 2]);
    let (dx, dy, mag) = (&mut dx[1..n + 1], &mut dy[1..n + 1], &mut mag[1..n + 1]);
    for x in 0..n {
        let (gx, gy) = sobel([ul[x], uc[x], ur[x]], [ml[x], mr[x]], [dl[x], dc[x], dr[x]]);
        dx[x] = gx as i16;
        dy[x] = gy as i16;
        mag[x] = gx.abs() + gy.abs();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use image::Luma;

    #[test]
    fn sobel_rows_equal_the_clamped_formula_at_every_width() {
        for w in [1usize, 2, 3, 4, 37] {
            let row =
                |k: usize| -> Vec<u8> { (0..w).map(|x| ((x * 71 + k * 13) % 256) as u8).collect() };
            let (up, mid, dn) = (row(0), row(1), row(2));
            let rows = SobelRows {
                up: &up,
                mid: &mid,
                dn: &dn,
            };
            let (mut dx, mut dy, mut mag) = (vec![0i16; w], vec![0i16; w], vec![0i32; w]);
            sobel_row(&rows, &mut dx, &mut dy, &mut mag);
            let (mut bx, mut by, mut bm) = (vec![0i16; w], vec![0i16; w], vec![0i32; w]);
            sobel_row_body(&rows, &mut bx, &mut by, &mut bm);
            assert_eq!((&dx, &dy, &mag), (&bx, &by, &bm), "width {w}");
            for x in 0..w {
                let (xl, xr) = (x.saturating_sub(1), (x + 1).min(w - 1));
                let p = |r: &[u8], i: usize| r[i] as i32;
                let gx = (p(&up, xr) + 2 * p(&mid, xr) + p(&dn, xr))
                    - (p(&up, xl) + 2 * p(&mid, xl) + p(&dn, xl));
                let gy = (p(&dn, xl) + 2 * p(&dn, x) + p(&dn, xr))
                    - (p(&up, xl) + 2 * p(&up, x) + p(&up, xr));
                assert_eq!(
                    (dx[x], dy[x], mag[x]),
                    (gx as i16, gy as i16, gx.abs() + gy.abs())
                );
            }
        }
    }

    /// Canny transcribed pixel by pixel from OpenCV's definition (replicated border for
    /// Sobel, zero magnitudes outside the image for the suppression, hysteresis by flood
    /// fill): the reference for the banded, parallel [`canny`].
    fn reference_canny(img: &GrayImage, low: i32, high: i32) -> Vec<bool> {
        let (w, h) = (img.width() as i64, img.height() as i64);
        let px = |x: i64, y: i64| {
            img.get_pixel(x.clamp(0, w - 1) as u32, y.clamp(0, h - 1) as u32)
                .0[0] as i64
        };
        let grad = |x: i64, y: i64| {
            let gx = px(x + 1, y - 1) + 2 * px(x + 1, y) + px(x + 1, y + 1)
                - px(x - 1, y - 1)
                - 2 * px(x - 1, y)
                - px(x - 1, y + 1);
            let gy = px(x - 1, y + 1) + 2 * px(x, y + 1) + px(x + 1, y + 1)
                - px(x - 1, y - 1)
                - 2 * px(x, y - 1)
                - px(x + 1, y - 1);
            (gx, gy)
        };
        let mag = |x: i64, y: i64| {
            if x < 0 || y < 0 || x >= w || y >= h {
                return 0;
            }
            let (gx, gy) = grad(x, y);
            gx.abs() + gy.abs()
        };
        let mut class = vec![0u8; (w * h) as usize];
        for y in 0..h {
            for x in 0..w {
                let m = mag(x, y);
                if m <= low as i64 {
                    continue;
                }
                let (gx, gy) = grad(x, y);
                let (ax, ay) = (gx.abs(), gy.abs() << SHIFT);
                let tg22x = ax * TG22;
                let keep = if ay < tg22x {
                    m > mag(x - 1, y) && m >= mag(x + 1, y)
                } else if ay > tg22x + ((ax + ax) << SHIFT) {
                    m > mag(x, y - 1) && m >= mag(x, y + 1)
                } else {
                    let s = if (gx ^ gy) < 0 { -1 } else { 1 };
                    m > mag(x - s, y - 1) && m > mag(x + s, y + 1)
                };
                if keep {
                    class[(y * w + x) as usize] = if m > high as i64 { 2 } else { 1 };
                }
            }
        }
        let mut edges = vec![false; class.len()];
        let mut todo: Vec<(i64, i64)> = (0..w * h)
            .filter(|&i| class[i as usize] == 2)
            .map(|i| (i % w, i / w))
            .collect();
        while let Some((x, y)) = todo.pop() {
            let i = (y * w + x) as usize;
            if edges[i] {
                continue;
            }
            edges[i] = true;
            for (nx, ny) in (-1..=1).flat_map(|dy| (-1..=1).map(move |dx| (x + dx, y + dy))) {
                if (0..w).contains(&nx)
                    && (0..h).contains(&ny)
                    && class[(ny * w + nx) as usize] != 0
                {
                    todo.push((nx, ny));
                }
            }
        }
        edges
    }

    #[test]
    fn banded_canny_equals_the_pixel_by_pixel_reference() {
        // Sizes around the band height (16 rows), one-row and one-column images, and a
        // 640x480 frame; smooth blobs plus noise so there are strong, weak and lone edges.
        let mut seed = 0x9e37_79b9u32;
        for (w, h) in [
            (1, 1),
            (1, 20),
            (20, 1),
            (7, 15),
            (33, 16),
            (40, 17),
            (64, 50),
            (640, 480),
        ] {
            let noise: Vec<u8> = (0..w * h)
                .map(|_| {
                    seed ^= seed << 13;
                    seed ^= seed >> 17;
                    seed ^= seed << 5;
                    (seed % 40) as u8
                })
                .collect();
            let img = GrayImage::from_fn(w, h, |x, y| {
                let (fx, fy) = (x as f32 / 9.0, y as f32 / 7.0);
                let blob =
                    100.0 + 80.0 * (fx.sin() * fy.cos()) + if x > w / 2 { 40.0 } else { 0.0 };
                Luma([(blob as u8).saturating_add(noise[(y * w + x) as usize])])
            });
            let e = canny(&img, CannyParams::default()).unwrap();
            assert_eq!(e.edges, reference_canny(&img, 50, 150), "{w}x{h}");
            assert!(
                w * h < 1000 || e.count() > 100,
                "{w}x{h}: {} edges",
                e.count()
            );
        }
    }

    #[test]
    fn vertical_step_gives_one_thin_edge_column() {
        // Step from 0 to 200 between columns 19 and 20: Sobel |dx| = 800 at columns 19 and 20
        // (tie); NMS keeps the first (strict > to the left, >= to the right): column 19.
        let img = GrayImage::from_fn(40, 30, |x, _| Luma([if x < 20 { 0 } else { 200 }]));
        let e = canny(&img, CannyParams::default()).unwrap();
        for y in 0..30 {
            for x in 0..40 {
                assert_eq!(e.at(x, y), x == 19, "({x}, {y})");
            }
        }
    }

    #[test]
    fn weak_step_below_low_threshold_gives_nothing_and_hysteresis_links_weak_edges() {
        // Step of 10 grey levels: |dx| = 40 < 50: no edge.
        let img = GrayImage::from_fn(30, 30, |x, _| Luma([if x < 15 { 100 } else { 110 }]));
        assert_eq!(canny(&img, CannyParams::default()).unwrap().count(), 0);
        // Step of 30 (|dx| = 120: weak everywhere) in the top half, 100 (strong) in the
        // bottom half: the weak part is kept because it touches the strong part.
        let img = GrayImage::from_fn(30, 30, |x, y| {
            let hi = if y < 15 { 130 } else { 200 };
            Luma([if x < 15 { 100 } else { hi }])
        });
        let e = canny(&img, CannyParams::default()).unwrap();
        assert!(e.at(14, 2) && e.at(14, 27));
        // A weak-only step is dropped.
        let img = GrayImage::from_fn(30, 30, |x, _| Luma([if x < 15 { 100 } else { 130 }]));
        assert_eq!(canny(&img, CannyParams::default()).unwrap().count(), 0);
    }

    #[test]
    fn diagonal_edge_is_one_pixel_thick() {
        // Half-plane x > y is bright. Every row has exactly one edge pixel near the diagonal.
        let img = GrayImage::from_fn(40, 40, |x, y| Luma([if x > y { 220 } else { 20 }]));
        let e = canny(&img, CannyParams::default()).unwrap();
        for y in 3..37 {
            let xs: Vec<usize> = (0..40).filter(|&x| e.at(x, y)).collect();
            assert!(!xs.is_empty() && xs.len() <= 2, "row {y}: {xs:?}");
            assert!(
                xs.iter().all(|&x| (x as isize - y as isize).abs() <= 1),
                "row {y}: {xs:?}"
            );
        }
    }
}
