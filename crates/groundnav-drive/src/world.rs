//! The simulated room the car drives in: the renderer, the true occupancy map at 2 cm, and the
//! geometric questions the drive asks of it (is this footprint in contact, how far is the
//! nearest obstacle, which cells can the car reach).

use groundnav_sim::Simulator;
use groundnav_sim::truth::{MAP_RESOLUTION_M, map_cell_centre, room_to_map_px};
use image::GrayImage;
use std::collections::VecDeque;

/// A room of the simulator with its true map.
pub struct World {
    /// Seed of the room.
    pub seed: u64,
    /// The renderer and the room.
    pub sim: Simulator,
    /// The true occupancy map: 2 cm cells, 255 free, 0 obstacle (row 0 = north).
    pub truth: GrayImage,
    /// Distance from each cell centre to the nearest obstacle cell, metres (row-major).
    clearance_m: Vec<f32>,
}

impl World {
    /// Generates room `seed`, its true map and the map's clearance.
    pub fn new(seed: u64) -> Self {
        let sim = Simulator::new(seed);
        let truth = sim.occupancy_map();
        let clearance_m = distance_to_obstacles(&truth);
        World {
            seed,
            sim,
            truth,
            clearance_m,
        }
    }

    /// Side of a true-map cell, metres.
    pub fn cell_m(&self) -> f64 {
        MAP_RESOLUTION_M as f64
    }

    /// Map cell `(col, row)` containing room point `(x, y)` (metres), if inside the map.
    pub fn cell_of(&self, x: f64, y: f64) -> Option<(u32, u32)> {
        let [c, r] = room_to_map_px(&self.sim.room, x, y);
        let (c, r) = (c.round(), r.round());
        if c < 0.0 || r < 0.0 || c >= self.truth.width() as f64 || r >= self.truth.height() as f64 {
            return None;
        }
        Some((c as u32, r as u32))
    }

    /// Room coordinates (metres) of the centre of cell `(col, row)`.
    pub fn cell_centre(&self, col: u32, row: u32) -> [f64; 2] {
        let [x, y] = map_cell_centre(&self.sim.room, col, row);
        [x as f64, y as f64]
    }

    /// Whether cell `(col, row)` of the true map is free.
    pub fn is_free_cell(&self, col: u32, row: u32) -> bool {
        self.truth.get_pixel(col, row).0[0] != 0
    }

    /// Distance (metres) from room point `(x, y)` to the nearest obstacle cell of the true map,
    /// 0 outside the map or on an obstacle.
    pub fn clearance_at(&self, x: f64, y: f64) -> f64 {
        match self.cell_of(x, y) {
            Some((c, r)) => self.clearance_m[(r * self.truth.width() + c) as usize] as f64,
            None => 0.0,
        }
    }

    /// Whether a disc of `radius_m` centred at `(x, y)` (metres) overlaps an obstacle cell of
    /// the true map (a cell counts when its centre lies within the disc, or the disc leaves
    /// the map).
    pub fn disc_hits(&self, x: f64, y: f64, radius_m: f64) -> bool {
        let res = self.cell_m();
        let Some((c0, r0)) = self.cell_of(x, y) else {
            return true;
        };
        let n = (radius_m / res).ceil() as i64 + 1;
        let (w, h) = (self.truth.width() as i64, self.truth.height() as i64);
        for dr in -n..=n {
            for dc in -n..=n {
                let (c, r) = (c0 as i64 + dc, r0 as i64 + dr);
                if c < 0 || r < 0 || c >= w || r >= h {
                    return true;
                }
                let [cx, cy] = self.cell_centre(c as u32, r as u32);
                if (cx - x).hypot(cy - y) <= radius_m && !self.is_free_cell(c as u32, r as u32) {
                    return true;
                }
            }
        }
        false
    }

    /// Cells reachable from `(x, y)` by a disc whose centre keeps at least `clearance_m` from
    /// every obstacle (4-connected flood fill on the true map): a mask, row-major.
    pub fn reachable(&self, x: f64, y: f64, clearance_m: f64) -> Vec<bool> {
        let (w, h) = (self.truth.width() as usize, self.truth.height() as usize);
        let mut seen = vec![false; w * h];
        let Some((c, r)) = self.cell_of(x, y) else {
            return seen;
        };
        let ok = |i: usize| self.clearance_m[i] as f64 >= clearance_m;
        let start = r as usize * w + c as usize;
        if !ok(start) {
            return seen;
        }
        let mut queue = VecDeque::from([start]);
        seen[start] = true;
        while let Some(i) = queue.pop_front() {
            let (c, r) = (i % w, i / w);
            let mut push = |j: usize| {
                if !seen[j] && ok(j) {
                    seen[j] = true;
                    queue.push_back(j);
                }
            };
            if c > 0 {
                push(i - 1);
            }
            if c + 1 < w {
                push(i + 1);
            }
            if r > 0 {
                push(i - w);
            }
            if r + 1 < h {
                push(i + w);
            }
        }
        seen
    }

    /// Clearance of cell index `i` (row-major), metres.
    pub fn clearance_of_index(&self, i: usize) -> f64 {
        self.clearance_m[i] as f64
    }
}

/// Euclidean distance (metres) from every cell centre to the nearest obstacle cell centre
/// (exact two-pass squared-distance transform of Felzenszwalb and Huttenlocher).
fn distance_to_obstacles(map: &GrayImage) -> Vec<f32> {
    let (w, h) = (map.width() as usize, map.height() as usize);
    let inf = 1e12f64;
    let mut f: Vec<f64> = map
        .pixels()
        .map(|p| if p.0[0] == 0 { 0.0 } else { inf })
        .collect();
    // Columns, then rows.
    let mut buf = vec![0.0; w.max(h)];
    for c in 0..w {
        let col: Vec<f64> = (0..h).map(|r| f[r * w + c]).collect();
        edt_1d(&col, &mut buf[..h]);
        for r in 0..h {
            f[r * w + c] = buf[r];
        }
    }
    for r in 0..h {
        let row: Vec<f64> = f[r * w..(r + 1) * w].to_vec();
        edt_1d(&row, &mut buf[..w]);
        f[r * w..(r + 1) * w].copy_from_slice(&buf[..w]);
    }
    let res = MAP_RESOLUTION_M as f64;
    f.iter().map(|d2| (d2.sqrt() * res) as f32).collect()
}

/// One-dimensional squared distance transform of sampled function `f` into `out`.
fn edt_1d(f: &[f64], out: &mut [f64]) {
    let n = f.len();
    let mut v = vec![0usize; n];
    let mut z = vec![0f64; n + 1];
    let mut k = 0usize;
    z[0] = f64::NEG_INFINITY;
    z[1] = f64::INFINITY;
    for q in 1..n {
        let parabola =
            |p: usize| ((f[q] + (q * q) as f64) - (f[p] + (p * p) as f64)) / (2.0 * (q - p) as f64);
        let mut s = parabola(v[k]);
        // z[0] is -inf, so this never runs past k = 0.
        while s <= z[k] {
            k -= 1;
            s = parabola(v[k]);
        }
        k += 1;
        v[k] = q;
        z[k] = s;
        z[k + 1] = f64::INFINITY;
    }
    k = 0;
    for (q, o) in out.iter_mut().enumerate().take(n) {
        while z[k + 1] < q as f64 {
            k += 1;
        }
        let p = v[k];
        *o = (q as f64 - p as f64).powi(2) + f[p];
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use image::Luma;

    #[test]
    fn the_distance_transform_equals_brute_force() {
        let mut map = GrayImage::from_pixel(23, 17, Luma([255]));
        for &(c, r) in &[(3u32, 4u32), (20, 2), (11, 15), (0, 16)] {
            map.put_pixel(c, r, Luma([0]));
        }
        let d = distance_to_obstacles(&map);
        let res = MAP_RESOLUTION_M as f64;
        for r in 0..17u32 {
            for c in 0..23u32 {
                let best = [(3i64, 4i64), (20, 2), (11, 15), (0, 16)]
                    .iter()
                    .map(|&(oc, or)| {
                        (((c as i64 - oc).pow(2) + (r as i64 - or).pow(2)) as f64).sqrt() * res
                    })
                    .fold(f64::INFINITY, f64::min);
                let got = d[(r * 23 + c) as usize] as f64;
                assert!((got - best).abs() < 1e-5, "({c},{r}): {got} vs {best}");
            }
        }
    }
}
