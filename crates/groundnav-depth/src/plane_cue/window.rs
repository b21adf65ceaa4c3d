//! The plane cue's window sums: summed-area tables of a frame pair for the ZNCC of every
//! `(2r + 1)²` window, built once per pair of images into buffers that are reused for the
//! next (the five parallax shifts of one cue fill the same tables in turn), and the box
//! dilation that says which pixels a set of windows reads.

/// Box sums over the windows whose pixels both images have (the warped one is NaN outside
/// its source), for the ZNCC.
pub(super) struct WindowStats {
    width: usize,
    height: usize,
    radius: usize,
    /// Summed-area table (one row and column of zeros in front), per entry the sums of
    /// count, I, J, I², J², IJ (kept together: a window reads four entries, not 24).
    table: Vec<[f64; 6]>,
}

impl WindowStats {
    /// Empty tables for `width` x `height` images and windows of half side `radius`.
    pub(super) fn new(width: usize, height: usize, radius: usize) -> Self {
        Self {
            width,
            height,
            radius,
            table: vec![[0f64; 6]; (width + 1) * (height + 1)],
        }
    }

    /// Fills the table's rows for the image rows `rows` from `current` and `warped`
    /// (row-major, the tables' size; `warped` NaN where it has no source). Only the windows
    /// that lie within `rows` read right afterwards: a window's sum is the difference of two
    /// table rows, so what the rows before `rows` hold from an earlier fill cancels out.
    /// Filled from the image's first row with a source, the sums are the same, to the last
    /// bit, as a table built over every row (the rows before add zeros).
    pub(super) fn fill(&mut self, current: &[f32], warped: &[f32], rows: std::ops::Range<usize>) {
        let (w, stride) = (self.width, self.width + 1);
        for y in rows.start..rows.end.min(self.height) {
            let mut row = [0f64; 6];
            let (cur, war) = (&current[y * w..(y + 1) * w], &warped[y * w..(y + 1) * w]);
            let at = (y + 1) * stride + 1;
            for x in 0..w {
                let (i, j) = (cur[x] as f64, war[x] as f64);
                if j.is_finite() {
                    row[0] += 1.0;
                    row[1] += i;
                    row[2] += j;
                    row[3] += i * i;
                    row[4] += j * j;
                    row[5] += i * j;
                }
                let up = self.table[at + x - stride];
                self.table[at + x] = std::array::from_fn(|k| up[k] + row[k]);
            }
        }
    }

    /// `(ZNCC, smaller standard deviation)` of the window around `(x, y)`, or `None` when it
    /// reaches outside the image or fewer than 80 % of its pixels have a source.
    pub(super) fn at(&self, x: usize, y: usize) -> Option<(f32, f32)> {
        let r = self.radius;
        if x < r || y < r || x + r >= self.width || y + r >= self.height {
            return None;
        }
        let stride = self.width + 1;
        let (x0, y0, x1, y1) = (x - r, y - r, x + r + 1, y + r + 1);
        let (a, b) = (self.table[y1 * stride + x1], self.table[y0 * stride + x1]);
        let (c, d) = (self.table[y1 * stride + x0], self.table[y0 * stride + x0]);
        let [n, si, sj, sii, sjj, sij]: [f64; 6] =
            std::array::from_fn(|k| a[k] - b[k] - c[k] + d[k]);
        let full = ((2 * r + 1) * (2 * r + 1)) as f64;
        if n < 0.8 * full {
            return None;
        }
        let (mi, mj) = (si / n, sj / n);
        let vi = (sii / n - mi * mi).max(0.0);
        let vj = (sjj / n - mj * mj).max(0.0);
        let cov = sij / n - mi * mj;
        let sd = vi.sqrt().min(vj.sqrt());
        let c = if vi * vj > 1e-12 {
            (cov / (vi * vj).sqrt()).clamp(-1.0, 1.0)
        } else {
            0.0
        };
        Some((c as f32, sd as f32))
    }
}

/// `mask` (row-major, `width` x `height`) dilated by a square of half side `radius`: true
/// wherever some true pixel is at most `radius` away in both directions.
pub(super) fn dilate(mask: &[bool], width: usize, height: usize, radius: usize) -> Vec<bool> {
    // Along each row by a prefix count, then down the columns by a running count of the
    // rows' results over a sliding band of 2 radius + 1 rows.
    let mut rows = vec![false; mask.len()];
    let mut prefix = vec![0u32; width + 1];
    for (line, out) in mask.chunks(width).zip(rows.chunks_mut(width)) {
        for (x, &v) in line.iter().enumerate() {
            prefix[x + 1] = prefix[x] + u32::from(v);
        }
        for (x, o) in out.iter_mut().enumerate() {
            *o = prefix[(x + radius + 1).min(width)] > prefix[x.saturating_sub(radius)];
        }
    }
    let mut out = vec![false; mask.len()];
    let mut band = vec![0u32; width];
    let add = |band: &mut [u32], y: usize, sign: bool| {
        for (b, &v) in band.iter_mut().zip(&rows[y * width..(y + 1) * width]) {
            if v {
                *b = if sign { *b + 1 } else { *b - 1 };
            }
        }
    };
    for y in 0..=radius.min(height.saturating_sub(1)) {
        add(&mut band, y, true);
    }
    for y in 0..height {
        for (o, &b) in out[y * width..(y + 1) * width].iter_mut().zip(&band) {
            *o = b > 0;
        }
        if y + radius + 1 < height {
            add(&mut band, y + radius + 1, true);
        }
        if y >= radius {
            add(&mut band, y - radius, false);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A lone pixel grows to a square of side 2r + 1, clipped at the image's edge.
    #[test]
    fn dilation_is_a_square_round_each_true_pixel() {
        let (w, h) = (9, 7);
        let mut mask = vec![false; w * h];
        mask[3 * w + 4] = true;
        mask[6 * w + 8] = true;
        let d = dilate(&mask, w, h, 2);
        for y in 0..h {
            for x in 0..w {
                let near = |cx: usize, cy: usize| x.abs_diff(cx) <= 2 && y.abs_diff(cy) <= 2;
                assert_eq!(d[y * w + x], near(4, 3) || near(8, 6), "({x}, {y})");
            }
        }
    }
}
