//! Probabilistic Hough transform returning line segments, with OpenCV's `HoughLinesP`
//! semantics (Matas et al., progressive probabilistic Hough), and the adaptive vote
//! threshold of the original code.
//!
//! [`hough_segments`] follows OpenCV's algorithm step by step: the edge points are visited
//! in a random order (drawn without replacement from a seeded generator, so results are
//! deterministic; the order is not bit-identical to OpenCV's RNG); each point votes in a
//! `(rho, theta)` accumulator with 1 px and 1 degree bins; when its best bin reaches the
//! vote threshold, the line through the point at that angle is walked in both directions in
//! 16.16 fixed point, bridging gaps of up to `max_gap` pixels; if the walked segment spans
//! at least `min_length` pixels in x or in y it is output and its points' votes are
//! withdrawn; either way the walked points are removed from further voting.
//!
//! [`adaptive_hough`] searches the vote threshold until the number of segments lies in
//! `[min_segments, max_segments]` (100–400 by default): after a run with too few segments it
//! tries the lowest allowed threshold next (if that still gives too few, the search ends
//! there), otherwise it bisects on integers between the known too-low and too-high
//! thresholds; a run that exceeds `max_segments` stops early, since its threshold is known
//! to be too low.
//!
//! Speed, with the same segments as the plain transcription (tested against it): the votes
//! are 16-bit and only the rho bins a pixel of the image can reach are allocated (518 KB at
//! 640x480 instead of OpenCV's 1.6 MB of 32-bit bins, so the accumulator stays in the L2
//! cache); the best bin of a point is found in a pass after its votes, not while casting
//! them; and when rayon has a second thread, the search's first run and the run it makes
//! next when the first gives too few segments (at the lowest threshold: the common case)
//! run side by side.

use crate::edges::EdgeMap;
use crate::error::{Result, invalid};
use crate::simd::dispatch_avx2;
use groundnav_core::rng::splitmix64;

/// A line segment between two pixel centres (`x` right, `y` down, pixels).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Segment {
    /// First end, `[x, y]`.
    pub a: [i32; 2],
    /// Second end, `[x, y]`.
    pub b: [i32; 2],
}

impl Segment {
    /// Euclidean length, pixels.
    pub fn length(&self) -> f64 {
        let dx = (self.b[0] - self.a[0]) as f64;
        let dy = (self.b[1] - self.a[1]) as f64;
        dx.hypot(dy)
    }
    /// Angle of the segment to the image's horizontal axis, degrees in `[0, 90]`
    /// (0 = horizontal, 90 = vertical).
    pub fn angle_from_horizontal_deg(&self) -> f64 {
        let dx = (self.b[0] - self.a[0]).abs() as f64;
        let dy = (self.b[1] - self.a[1]).abs() as f64;
        dy.atan2(dx).to_degrees()
    }
    /// Midpoint, pixels.
    pub fn midpoint(&self) -> [f64; 2] {
        [
            0.5 * (self.a[0] + self.b[0]) as f64,
            0.5 * (self.a[1] + self.b[1]) as f64,
        ]
    }
    /// The end with the larger `y` (lower in the image).
    pub fn lower_end(&self) -> [i32; 2] {
        if self.a[1] >= self.b[1] {
            self.a
        } else {
            self.b
        }
    }
}

/// Parameters of one probabilistic Hough run.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct HoughParams {
    /// Minimum accumulator votes for a line (OpenCV's `threshold`).
    pub threshold: u32,
    /// Minimum segment extent in x or y, pixels (OpenCV's `minLineLength`).
    pub min_length: u32,
    /// Largest gap bridged along a line, pixels (OpenCV's `maxLineGap`).
    pub max_gap: u32,
    /// Stop after this many segments.
    pub max_segments: usize,
    /// Seed of the point order.
    pub seed: u64,
}

/// The point order's generator: the project's SplitMix64 ([`splitmix64`]).
struct SplitMix(u64);
impl SplitMix {
    fn next(&mut self) -> u64 {
        splitmix64(&mut self.0)
    }
    fn below(&mut self, n: usize) -> usize {
        (((self.next() >> 32) * n as u64) >> 32) as usize
    }
}

const NUM_ANGLES: usize = 180;

/// Largest width or height of an edge map, pixels. The points voting in one `(angle, rho)`
/// bin lie within half a pixel of one line, at most two per row or per column, so a bin's
/// count (which withdrawals can take below zero, as in OpenCV) stays within
/// `2 max(width, height)`, inside the 16-bit accumulator's range. [`adaptive_hough`] refuses
/// larger maps; [`hough_segments`] on one gives unspecified segments (never a panic).
pub const MAX_SIDE: usize = 16383;
const SHIFT: i32 = 16;

/// The `(cos, sin)` table of the 180 one-degree bins.
fn trig_table() -> Vec<[f32; 2]> {
    (0..NUM_ANGLES)
        .map(|n| {
            let t = n as f64 * std::f64::consts::PI / NUM_ANGLES as f64;
            [t.cos() as f32, t.sin() as f32]
        })
        .collect()
}

/// The same table in 16.16 fixed point, for voting: `rho = (x C + y S + 2^15) >> 16`
/// (nearest, halves rounded up), exact for images up to 16k pixels wide.
fn fixed_trig(trig: &[[f32; 2]]) -> ([i32; NUM_ANGLES], [i32; NUM_ANGLES]) {
    let fixed = |v: f32| (v as f64 * 65536.0).round() as i32;
    let mut c = [0; NUM_ANGLES];
    let mut s = [0; NUM_ANGLES];
    for ((c, s), t) in c.iter_mut().zip(&mut s).zip(trig) {
        *c = fixed(t[0]);
        *s = fixed(t[1]);
    }
    (c, s)
}

/// The fixed-point angle table and the accumulator row of each angle bin.
struct VoteTable {
    /// `cos` of each bin, 16.16 fixed point.
    cos: [i32; NUM_ANGLES],
    /// `sin` of each bin, 16.16 fixed point.
    sin: [i32; NUM_ANGLES],
    /// `n * num_rho + rho_offset` for every bin `n` (see [`cell_bases`]).
    base: [u32; NUM_ANGLES],
}

dispatch_avx2! {
    /// Accumulator cell index of every angle bin for point (`x`, `y`), into `out`: bin `n`'s
    /// cell is `base[n] + rho(n)` with `base[n] = n * num_rho + rho_offset` (wrapping `u32`
    /// arithmetic gives the same index as adding the offset to `rho` first).
    fn vote_cells(x: i32, y: i32, table: &VoteTable, out: &mut [u32; NUM_ANGLES]) => vote_cells_body
}

#[inline(always)]
fn vote_cells_body(x: i32, y: i32, table: &VoteTable, out: &mut [u32; NUM_ANGLES]) {
    let trig = table.cos.iter().zip(&table.sin);
    for ((o, &base), (&c, &s)) in out.iter_mut().zip(&table.base).zip(trig) {
        let r = (x * c + y * s + (1 << 15)) >> 16;
        *o = base.wrapping_add(r as u32);
    }
}

/// The rho bins an image of `width x height` pixels can vote in, `(lowest, count)`: the
/// vote of a point is a rounded linear function of its coordinates, so over the image it is
/// smallest and largest at a corner, and the four corners under every angle bound it
/// exactly. (OpenCV allocates `2 (w + h) + 1` bins; only these can receive a vote, and the
/// narrower accumulator fits in the L2 cache at 640x480.)
fn rho_range(width: usize, height: usize, table: &VoteTable) -> (i32, usize) {
    let (xm, ym) = (
        width.saturating_sub(1) as i32,
        height.saturating_sub(1) as i32,
    );
    let (mut lo, mut hi) = (0i32, 0i32);
    for (&c, &s) in table.cos.iter().zip(&table.sin) {
        for (x, y) in [(0, 0), (xm, 0), (0, ym), (xm, ym)] {
            let r = ((x as i64 * c as i64 + y as i64 * s as i64 + (1 << 15)) >> 16) as i32;
            lo = lo.min(r);
            hi = hi.max(r);
        }
    }
    (lo, (hi - lo + 1) as usize)
}

/// `n * num_rho + rho_offset` for every angle bin `n`.
fn cell_bases(num_rho: usize, rho_offset: i32, out: &mut [u32; NUM_ANGLES]) {
    for (n, b) in out.iter_mut().enumerate() {
        *b = (n * num_rho) as u32 + rho_offset as u32;
    }
}

/// Reusable buffers of the transform, so repeated runs allocate nothing.
pub struct HoughWorkspace {
    trig: Vec<[f32; 2]>,
    table: VoteTable,
    /// Votes per `(angle, rho)` bin, 16-bit (see [`MAX_SIDE`]): half the bytes of 32-bit
    /// counts, so that the accumulator of a 640x480 image (518 KB) stays in the L2 cache.
    accum: Vec<i16>,
    mask: Vec<bool>,
    points: Vec<[i32; 2]>,
    /// Buffers of a second run, for [`adaptive_hough`]'s speculative run (made on first use).
    second: Option<Box<HoughWorkspace>>,
}

impl Default for HoughWorkspace {
    fn default() -> Self {
        let trig = trig_table();
        let (cos, sin) = fixed_trig(&trig);
        Self {
            table: VoteTable {
                cos,
                sin,
                base: [0; NUM_ANGLES],
            },
            trig,
            accum: Vec::new(),
            mask: Vec::new(),
            points: Vec::new(),
            second: None,
        }
    }
}

/// One progressive probabilistic Hough run (OpenCV `HoughLinesP`, rho = 1 px,
/// theta = 1 degree). Returns the segments and whether it stopped at `max_segments`.
pub fn hough_segments(
    edges: &EdgeMap,
    params: &HoughParams,
    ws: &mut HoughWorkspace,
) -> (Vec<Segment>, bool) {
    let (w, h) = (edges.width, edges.height);
    let (rho_lowest, num_rho) = rho_range(w, h, &ws.table);
    let rho_offset = -rho_lowest;
    ws.accum.clear();
    ws.accum.resize(NUM_ANGLES * num_rho, 0);
    ws.mask.clear();
    ws.mask.extend_from_slice(&edges.edges);
    ws.points.clear();
    for (i, &e) in edges.edges.iter().enumerate() {
        if e {
            ws.points.push([(i % w) as i32, (i / w) as i32]);
        }
    }
    cell_bases(num_rho, rho_offset, &mut ws.table.base);
    let table = &ws.table;
    let trig = &ws.trig;
    // A slice, so that its address and length stay in registers in the voting loops.
    let accum = &mut ws.accum[..];
    let mask = &mut ws.mask;
    let points = &mut ws.points;
    let threshold = params.threshold.clamp(1, i16::MAX as u32) as i32;
    let gap_max = params.max_gap as i32;
    let min_len = params.min_length as i32;
    let mut rng = SplitMix(params.seed);
    let mut lines = Vec::new();
    let mut cells = [0u32; NUM_ANGLES];
    let mut votes = [0i16; NUM_ANGLES];

    let mut count = points.len();
    while count > 0 {
        let idx = rng.below(count);
        let [j, i] = points[idx];
        points[idx] = points[count - 1];
        count -= 1;
        if !mask[i as usize * w + j as usize] {
            continue;
        }
        // Vote in all bins (cell indices computed first, vectorised), then take the first
        // bin of the highest count (a separate pass, so the voting loop has no branch).
        vote_cells(j, i, table, &mut cells);
        for (v, &c) in votes.iter_mut().zip(&cells) {
            let cell = &mut accum[c as usize];
            *cell = cell.wrapping_add(1);
            *v = *cell;
        }
        let max_val = votes.iter().copied().max().unwrap_or(0);
        if i32::from(max_val) < threshold {
            continue;
        }
        let max_n = votes.iter().position(|&v| v == max_val).unwrap_or(0);
        // Direction of the line of bin max_n: (a, b) = (-sin, cos).
        let a = -trig[max_n][1];
        let b = trig[max_n][0];
        let (mut x0, mut y0) = (j, i);
        let (xflag, dx0, dy0);
        if a.abs() > b.abs() {
            xflag = true;
            dx0 = if a > 0.0 { 1 } else { -1 };
            dy0 = (b * (1 << SHIFT) as f32 / a.abs()).round() as i32;
            y0 = (y0 << SHIFT) + (1 << (SHIFT - 1));
        } else {
            xflag = false;
            dy0 = if b > 0.0 { 1 } else { -1 };
            dx0 = (a * (1 << SHIFT) as f32 / b.abs()).round() as i32;
            x0 = (x0 << SHIFT) + (1 << (SHIFT - 1));
        }
        let pixel = |x: i32, y: i32| -> (i32, i32) {
            if xflag {
                (x, y >> SHIFT)
            } else {
                (x >> SHIFT, y)
            }
        };
        let mut line_end = [[j, i]; 2];
        for (k, end) in line_end.iter_mut().enumerate() {
            let (mut x, mut y) = (x0, y0);
            let (dx, dy) = if k == 0 { (dx0, dy0) } else { (-dx0, -dy0) };
            let mut gap = 0;
            loop {
                let (j1, i1) = pixel(x, y);
                if j1 < 0 || j1 >= w as i32 || i1 < 0 || i1 >= h as i32 {
                    break;
                }
                if mask[i1 as usize * w + j1 as usize] {
                    gap = 0;
                    *end = [j1, i1];
                } else {
                    gap += 1;
                    if gap > gap_max {
                        break;
                    }
                }
                x += dx;
                y += dy;
            }
        }
        let good = (line_end[1][0] - line_end[0][0]).abs() >= min_len
            || (line_end[1][1] - line_end[0][1]).abs() >= min_len;
        for (k, end) in line_end.iter().enumerate() {
            let (mut x, mut y) = (x0, y0);
            let (dx, dy) = if k == 0 { (dx0, dy0) } else { (-dx0, -dy0) };
            loop {
                let (j1, i1) = pixel(x, y);
                let p = i1 as usize * w + j1 as usize;
                if mask[p] {
                    if good {
                        vote_cells(j1, i1, table, &mut cells);
                        for &c in &cells {
                            accum[c as usize] = accum[c as usize].wrapping_sub(1);
                        }
                    }
                    mask[p] = false;
                }
                if [j1, i1] == *end {
                    break;
                }
                x += dx;
                y += dy;
            }
        }
        if good {
            lines.push(Segment {
                a: line_end[0],
                b: line_end[1],
            });
            if lines.len() >= params.max_segments {
                return (lines, true);
            }
        }
    }
    (lines, false)
}

/// Parameters of the threshold search of [`adaptive_hough`].
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct AdaptiveHoughParams {
    /// Minimum segment extent, pixels (70 in the original).
    pub min_length: u32,
    /// Largest bridged gap, pixels (50 in the original).
    pub max_gap: u32,
    /// Fewest segments wanted (100).
    pub min_segments: usize,
    /// Most segments wanted (400).
    pub max_segments: usize,
    /// First vote threshold tried.
    pub start_threshold: u32,
    /// Lowest vote threshold allowed.
    pub min_threshold: u32,
    /// Highest vote threshold allowed.
    pub max_threshold: u32,
    /// Most Hough runs.
    pub max_runs: u32,
    /// Seed of the point order.
    pub seed: u64,
}

impl Default for AdaptiveHoughParams {
    fn default() -> Self {
        Self {
            min_length: 70,
            max_gap: 50,
            min_segments: 100,
            max_segments: 400,
            start_threshold: 50,
            min_threshold: 10,
            max_threshold: 500,
            max_runs: 8,
            seed: 0x5eed,
        }
    }
}

/// Result of [`adaptive_hough`].
#[derive(Debug, Clone, PartialEq)]
pub struct HoughResult {
    /// The segments of the chosen run.
    pub segments: Vec<Segment>,
    /// The vote threshold of that run.
    pub threshold: u32,
    /// How many Hough runs the search took.
    pub runs: u32,
}

/// Probabilistic Hough with the vote threshold searched until the segment count lies in
/// `[min_segments, max_segments]`. When no threshold in range achieves that (few edges),
/// the run with the most segments not above `max_segments` is returned.
pub fn adaptive_hough(
    edges: &EdgeMap,
    params: &AdaptiveHoughParams,
    ws: &mut HoughWorkspace,
) -> Result<HoughResult> {
    if params.min_segments > params.max_segments || params.max_segments == 0 {
        return Err(invalid(
            "min_segments",
            "must be at most max_segments, which must be > 0",
        ));
    }
    if params.min_threshold == 0 || params.min_threshold > params.max_threshold {
        return Err(invalid("min_threshold", "must be in 1..=max_threshold"));
    }
    if edges.width.max(edges.height) > MAX_SIDE {
        return Err(invalid(
            "edges",
            "the edge map must be at most 16383 pixels wide and high",
        ));
    }
    // Invariants: thresholds <= lo give too many segments, >= hi too few.
    let mut lo = params.min_threshold - 1;
    let mut hi = params.max_threshold + 1;
    let mut t = params
        .start_threshold
        .clamp(params.min_threshold, params.max_threshold);
    let mut best: Option<(Vec<Segment>, u32)> = None;
    let run_params = |threshold| HoughParams {
        threshold,
        min_length: params.min_length,
        max_gap: params.max_gap,
        max_segments: params.max_segments + 1,
        seed: params.seed,
    };
    // The run the search would make second when the first gives too few segments (the
    // common case), made beside the first when rayon has a second thread: the search and
    // its result are the same, and the two runs take the time of one.
    let mut speculative: Option<(u32, (Vec<Segment>, bool))> = None;
    let mut runs = 0;
    while runs < params.max_runs.max(1) {
        runs += 1;
        let (segs, overflow) = match speculative.take() {
            Some((threshold, result)) if threshold == t => result,
            _ if runs == 1
                && t > params.min_threshold
                && params.max_runs > 1
                && rayon::current_num_threads() > 1 =>
            {
                let mut second = ws.second.take().unwrap_or_default();
                let low = params.min_threshold;
                let (first, other) = rayon::join(
                    || hough_segments(edges, &run_params(t), ws),
                    || hough_segments(edges, &run_params(low), &mut second),
                );
                ws.second = Some(second);
                speculative = Some((low, other));
                first
            }
            _ => hough_segments(edges, &run_params(t), ws),
        };
        if overflow {
            lo = t;
        } else if segs.len() < params.min_segments {
            hi = t;
            // Among the runs with too few segments keep the lowest threshold.
            if best.as_ref().is_none_or(|(b, _)| b.len() <= segs.len()) {
                best = Some((segs, t));
            }
        } else {
            return Ok(HoughResult {
                segments: segs,
                threshold: t,
                runs,
            });
        }
        if hi - lo <= 1 {
            break;
        }
        t = if hi > params.max_threshold {
            (t * 2).min(params.max_threshold).max(lo + 1)
        } else if lo < params.min_threshold && t > params.min_threshold {
            // Too few segments and no threshold known to give too many: try the lowest
            // threshold at once. Sparse frames (the common case of too few) then cost two
            // runs instead of a whole bisection down to the minimum.
            params.min_threshold
        } else {
            lo + (hi - lo) / 2
        };
        if t <= lo || t >= hi {
            break;
        }
    }
    match best {
        Some((segments, threshold)) => Ok(HoughResult {
            segments,
            threshold,
            runs,
        }),
        None => {
            // Every run overflowed, even at max_threshold: keep the first max_segments of a
            // run at the highest threshold.
            let hp = HoughParams {
                threshold: params.max_threshold,
                min_length: params.min_length,
                max_gap: params.max_gap,
                max_segments: params.max_segments,
                seed: params.seed,
            };
            let (segments, _) = hough_segments(edges, &hp, ws);
            Ok(HoughResult {
                segments,
                threshold: params.max_threshold,
                runs: runs + 1,
            })
        }
    }
}

/// Sets the pixels of the digital line from `a` to `b` (Bresenham) in `edges`; pixels
/// outside the map are skipped. For synthetic tests and drawing.
pub fn draw_line(edges: &mut EdgeMap, a: [i32; 2], b: [i32; 2]) {
    let (mut x, mut y) = (a[0], a[1]);
    let dx = (b[0] - a[0]).abs();
    let dy = -(b[1] - a[1]).abs();
    let sx = if a[0] < b[0] { 1 } else { -1 };
    let sy = if a[1] < b[1] { 1 } else { -1 };
    let mut err = dx + dy;
    loop {
        if x >= 0 && y >= 0 && (x as usize) < edges.width && (y as usize) < edges.height {
            edges.edges[y as usize * edges.width + x as usize] = true;
        }
        if x == b[0] && y == b[1] {
            break;
        }
        let e2 = 2 * err;
        if e2 >= dy {
            err += dy;
            x += sx;
        }
        if e2 <= dx {
            err += dx;
            y += sy;
        }
    }
}

#[cfg(test)]
mod tests;
