//! Occupancy mapping: what one frame says about the floor around the car (free where the floor
//! is seen, occupied at its boundary, unknown elsewhere, within a maximum range), and the fusion
//! of many frames with the car's pose into a room map by bounded log-odds.
//!
//! The car's pose is the pose of the camera's foot point ([`Pose2`]: room metres, heading in
//! radians); observations are in the camera's ground frame (metres: forward, left).

use crate::evidence;
use crate::floor_geometry::{Boundary, ColumnDistance, FloorMask, FloorPoint, inverse_perspective};
use groundnav_core::camera::{CameraMount, Intrinsics, Pose2};
use groundnav_core::grid::{Cell, GridError, OccupancyGrid};
use serde::{Deserialize, Serialize};
use std::collections::HashMap;

/// Options of the mapper.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct MapParams {
    /// Side of a cell, metres.
    pub resolution_m: f64,
    /// Floor farther than this is not mapped, metres.
    pub max_range_m: f64,
    /// The floor's end is marked occupied only this near, metres; a farther end still ends the
    /// free run. A boundary row that is off by a few pixels puts the obstacle a few centimetres
    /// off near the car but tens of centimetres at 2–3 m (the range one image row spans grows
    /// as range² / (fy · camera height)), so far ends map obstacles that are not there.
    pub obstacle_range_m: f64,
    /// Log-odds added to a cell each frame that sees it free (negative).
    pub log_odds_free: f32,
    /// Log-odds added to a cell each frame that sees it occupied (positive).
    pub log_odds_occupied: f32,
    /// Lower bound of a cell's log-odds.
    pub log_odds_min: f32,
    /// Upper bound of a cell's log-odds.
    pub log_odds_max: f32,
    /// Cells above this log-odds are occupied, below its negative free, otherwise unknown.
    pub decision_threshold: f32,
    /// Largest step between two free samples up an image column, pixels. Free samples are
    /// half a cell apart on the floor, but never more than this many rows apart (near the car
    /// a cell spans many rows); a larger value samples the near floor more sparsely.
    pub max_row_step_px: f64,
    /// Sightings within this range of the camera weigh fully, metres (default 0; with
    /// `far_weight` 1 every sighting weighs fully). [`crate::evidence`] has the rule.
    pub full_weight_within_m: f64,
    /// The weight of a sighting at `max_range_m`, between 0 and 1 (default 1: no range
    /// weighting); it falls linearly from 1 at `full_weight_within_m`.
    pub far_weight: f32,
    /// Fraction of every cell's log-odds lost each frame, towards unknown, between 0 and 1
    /// (default 0: no decay; applied by [`LogOddsMap::decay`]).
    pub decay_per_frame: f32,
}

impl Default for MapParams {
    fn default() -> Self {
        Self {
            resolution_m: 0.02,
            max_range_m: 4.0,
            obstacle_range_m: 4.0,
            log_odds_free: -0.4,
            log_odds_occupied: 0.85,
            log_odds_min: -2.0,
            log_odds_max: 3.5,
            decision_threshold: 0.35,
            max_row_step_px: 1.0,
            full_weight_within_m: 0.0,
            far_weight: 1.0,
            decay_per_frame: 0.0,
        }
    }
}

/// What one frame saw, in the camera's ground frame.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct FrameObservation {
    /// Points of floor seen free, metres (sampled densely enough for the map's cells).
    pub free: Vec<FloorPoint>,
    /// Points where the floor ends at an obstacle, metres.
    pub occupied: Vec<FloorPoint>,
}

/// The observation of one frame from its floor mask and its column distances (from
/// [`crate::floor_geometry::column_distances`]): in each column the bottom run of floor pixels
/// is free, and its boundary is occupied. Where the flow distance is valid and nearer than the
/// flat-floor one (an overhang, or an obstacle not standing on the floor), the nearer is used.
pub fn observe_frame(
    k: &Intrinsics,
    mount: &CameraMount,
    mask: &FloorMask,
    columns: &[ColumnDistance],
    opts: &MapParams,
) -> FrameObservation {
    let mut obs = FrameObservation::default();
    let h = mask.height();
    let step_m = opts.resolution_m * 0.5;
    for c in columns {
        let x = c.column as f64;
        let top_row = match c.boundary {
            Boundary::NoFloor => continue,
            Boundary::Row(r) => r + 1,
            Boundary::Open => 0,
        };
        // The boundary (contact) point and the range up to which the floor is free.
        let mut limit = opts.max_range_m;
        if let Boundary::Row(r) = c.boundary
            && let Some(p) = inverse_perspective(k, mount, x, r as f64 + 0.5)
        {
            let mut range = p.range_m();
            let mut point = p;
            if let (Some(flow), false) = (c.flow_m, c.agree)
                && flow < range
            {
                let s = flow / range;
                point = FloorPoint {
                    forward_m: p.forward_m * s,
                    left_m: p.left_m * s,
                };
                range = flow;
            }
            if range <= opts.max_range_m.min(opts.obstacle_range_m) {
                obs.occupied.push(point);
            }
            limit = limit.min(range);
        }
        // Walk up the bottom run in sub-pixel steps so that free samples are dense on the floor.
        let mut v = (h - 1) as f64 + 0.5;
        let v_end = top_row as f64 - 0.5;
        while v > v_end {
            let Some(p) = inverse_perspective(k, mount, x, v) else {
                break;
            };
            let range = p.range_m();
            if range > limit {
                break;
            }
            obs.free.push(p);
            // Rows per metre of range here: step so that samples are at most step_m apart.
            let next = inverse_perspective(k, mount, x, v - 0.1)
                .map_or(f64::INFINITY, |q| (q.range_m() - range) / 0.1);
            v -= (step_m / next.max(1e-6)).clamp(0.02, opts.max_row_step_px.max(0.02));
        }
    }
    obs
}

/// The occupancy grid of one frame in the car's frame: the grid's `x` is forward and its `y`
/// left (so row 0 is the leftmost strip), the camera's foot point at `(0, 0)`.
pub fn local_grid(obs: &FrameObservation, opts: &MapParams) -> Result<OccupancyGrid, GridError> {
    let res = opts.resolution_m;
    let cols = (opts.max_range_m / res).ceil() as usize + 1;
    let rows = 2 * cols - 1;
    let origin = [0.0, -((cols - 1) as f64) * res];
    let mut g = OccupancyGrid::new(cols, rows, res, origin, Cell::Unknown)?;
    for p in &obs.free {
        if let Some((c, r)) = g.cell_at(p.forward_m, p.left_m) {
            g.set(c, r, Cell::Free);
        }
    }
    for p in &obs.occupied {
        if let Some((c, r)) = g.cell_at(p.forward_m, p.left_m) {
            g.set(c, r, Cell::Occupied);
        }
    }
    Ok(g)
}

/// A room map being built: bounded log-odds per cell over a fixed rectangle of the room.
#[derive(Debug, Clone, PartialEq)]
pub struct LogOddsMap {
    shape: OccupancyGrid,
    log_odds: Vec<f32>,
    opts: MapParams,
}

impl LogOddsMap {
    /// An empty (all unknown) map of `width` x `height` cells whose south-west cell is centred
    /// at `origin_m` (room metres), cells of `opts.resolution_m`.
    pub fn new(
        width: usize,
        height: usize,
        origin_m: [f64; 2],
        opts: MapParams,
    ) -> Result<Self, GridError> {
        let shape = OccupancyGrid::new(width, height, opts.resolution_m, origin_m, Cell::Unknown)?;
        Ok(Self {
            shape,
            log_odds: vec![0.0; width * height],
            opts,
        })
    }

    /// An empty map covering the room rectangle `[x0, x1] x [y0, y1]` (metres).
    pub fn covering(
        x0: f64,
        y0: f64,
        x1: f64,
        y1: f64,
        opts: MapParams,
    ) -> Result<Self, GridError> {
        let res = opts.resolution_m;
        let w = ((x1 - x0) / res).ceil().max(1.0) as usize;
        let h = ((y1 - y0) / res).ceil().max(1.0) as usize;
        Self::new(w, h, [x0 + 0.5 * res, y0 + 0.5 * res], opts)
    }

    /// Adds one frame's observation seen from `pose`: every cell it sees free moves by
    /// `w · log_odds_free` once, every cell it sees occupied by `w · log_odds_occupied` once
    /// (occupied wins within a frame), bounded to `[log_odds_min, log_odds_max]`; `w` is the
    /// range weight ([`evidence::range_weight`]) of the cell's sample nearest the camera.
    pub fn integrate(&mut self, obs: &FrameObservation, pose: &Pose2) {
        let opts = self.opts;
        let weigh = |points: &[FloorPoint]| {
            let mut cells: HashMap<(usize, usize), f32> = HashMap::new();
            for p in points {
                let [x, y] = pose.to_world(p.forward_m, p.left_m);
                if let Some(cell) = self.shape.cell_at(x, y) {
                    let w = evidence::range_weight(&opts, p.range_m());
                    let e = cells.entry(cell).or_insert(w);
                    *e = e.max(w);
                }
            }
            cells
        };
        let occupied = weigh(&obs.occupied);
        let free = weigh(&obs.free);
        let w = self.shape.width();
        for ((c, r), weight) in free {
            if occupied.contains_key(&(c, r)) {
                continue;
            }
            let l = &mut self.log_odds[r * w + c];
            *l = evidence::updated(&opts, *l, false, weight);
        }
        for ((c, r), weight) in occupied {
            let l = &mut self.log_odds[r * w + c];
            *l = evidence::updated(&opts, *l, true, weight);
        }
    }

    /// One frame's decay of every cell towards unknown: `l ← (1 − decay_per_frame) · l`
    /// ([`evidence::decayed`]; nothing with the default decay of 0).
    pub fn decay(&mut self) {
        if self.opts.decay_per_frame <= 0.0 {
            return;
        }
        let opts = self.opts;
        for l in &mut self.log_odds {
            *l = evidence::decayed(&opts, *l);
        }
    }

    /// Forgets the obstacles farther than `radius_m` (metres) from room point `centre_m`:
    /// every cell there with positive log-odds (occupied, or leaning that way) goes back to
    /// unknown (0). Free evidence is kept. Returns how many cells were reset.
    ///
    /// This is the "clear the costmap" recovery of mobile-robot navigation: obstacles mapped
    /// from afar (where one image row spans tens of centimetres) may be phantoms that close a
    /// room off; forgetting them lets the car drive nearer and look again, while everything
    /// within `radius_m` of it stays.
    pub fn forget_occupied_beyond(&mut self, centre_m: [f64; 2], radius_m: f64) -> usize {
        self.forget_occupied_beyond_except(centre_m, radius_m, |_| false)
    }

    /// [`LogOddsMap::forget_occupied_beyond`], but a cell for which `keep` (given the cell's
    /// row-major index) is true stays as it is. Returns how many cells were reset.
    pub fn forget_occupied_beyond_except(
        &mut self,
        centre_m: [f64; 2],
        radius_m: f64,
        keep: impl Fn(usize) -> bool,
    ) -> usize {
        let w = self.shape.width();
        let mut reset = 0;
        for (i, l) in self.log_odds.iter_mut().enumerate() {
            if *l <= 0.0 || keep(i) {
                continue;
            }
            let [x, y] = self.shape.cell_centre(i % w, i / w);
            if (x - centre_m[0]).hypot(y - centre_m[1]) > radius_m {
                *l = 0.0;
                reset += 1;
            }
        }
        reset
    }

    /// The row-major index of the cell containing room point `(x, y)` (metres), or `None`
    /// outside the map.
    pub fn index_at(&self, x: f64, y: f64) -> Option<usize> {
        self.shape
            .cell_at(x, y)
            .map(|(c, r)| r * self.shape.width() + c)
    }

    /// The log-odds of cell `(col, row)`, or `None` outside the map.
    pub fn log_odds(&self, col: usize, row: usize) -> Option<f32> {
        (col < self.shape.width() && row < self.shape.height())
            .then(|| self.log_odds[row * self.shape.width() + col])
    }

    /// The cell containing room point `(x, y)` (metres).
    pub fn cell_at(&self, x: f64, y: f64) -> Option<(usize, usize)> {
        self.shape.cell_at(x, y)
    }

    /// The map as an occupancy grid (the planner's form; `to_json` / `to_image` export it).
    pub fn to_grid(&self) -> OccupancyGrid {
        let mut g = self.shape.clone();
        let t = self.opts.decision_threshold;
        let w = g.width();
        for (i, &l) in self.log_odds.iter().enumerate() {
            let cell = if l > t {
                Cell::Occupied
            } else if l < -t {
                Cell::Free
            } else {
                Cell::Unknown
            };
            g.set(i % w, i / w, cell);
        }
        g
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 2 m x 2 m map of 10 cm cells from (0, 0).
    fn map_2m() -> LogOddsMap {
        let opts = MapParams {
            resolution_m: 0.1,
            ..MapParams::default()
        };
        LogOddsMap::covering(0.0, 0.0, 2.0, 2.0, opts).unwrap()
    }

    fn at(x: f64, y: f64) -> FloorPoint {
        FloorPoint {
            forward_m: x,
            left_m: y,
        }
    }

    /// The log-odds of the cell at room point `(x, y)`.
    fn lo(m: &LogOddsMap, x: f64, y: f64) -> f32 {
        let (c, r) = m.cell_at(x, y).unwrap();
        m.log_odds(c, r).unwrap()
    }

    #[test]
    fn forgetting_far_obstacles_resets_only_occupied_cells_beyond_the_radius() {
        let mut m = map_2m();
        let seen = FrameObservation {
            // Free near and far; occupied at 0.3 m, at 1.2 m, and a weak one (log-odds 0.45
            // after a free frame) at 1.5 m from (0.05, 0.05).
            free: vec![at(0.55, 0.05), at(1.85, 0.05), at(1.55, 0.05)],
            occupied: vec![at(0.35, 0.05), at(0.05, 1.25)],
        };
        let pose = Pose2::new(0.0, 0.0, 0.0);
        m.integrate(&seen, &pose);
        m.integrate(
            &FrameObservation {
                free: vec![],
                occupied: vec![at(1.55, 0.05)],
            },
            &pose,
        );
        assert!((lo(&m, 1.55, 0.05) - 0.45).abs() < 1e-6);
        assert_eq!(m.forget_occupied_beyond([0.05, 0.05], 1.0), 2);
        assert_eq!(lo(&m, 0.35, 0.05), 0.85);
        assert_eq!(lo(&m, 0.05, 1.25), 0.0);
        assert_eq!(lo(&m, 1.55, 0.05), 0.0);
        assert_eq!(lo(&m, 0.55, 0.05), -0.4);
        assert_eq!(lo(&m, 1.85, 0.05), -0.4);
        // Nothing is left to forget.
        assert_eq!(m.forget_occupied_beyond([0.05, 0.05], 1.0), 0);
    }

    #[test]
    fn forgetting_far_obstacles_keeps_the_cells_asked_for() {
        let mut m = map_2m();
        // Occupied at 0.3 m, 1.2 m and 1.5 m from (0.05, 0.05); the one at 1.2 m is kept.
        let seen = FrameObservation {
            free: vec![],
            occupied: vec![at(0.35, 0.05), at(0.05, 1.25), at(1.55, 0.05)],
        };
        m.integrate(&seen, &Pose2::new(0.0, 0.0, 0.0));
        let kept = m.index_at(0.05, 1.25).unwrap();
        let (c, r) = m.cell_at(0.05, 1.25).unwrap();
        assert_eq!(kept, r * m.to_grid().width() + c);
        assert_eq!(m.index_at(2.5, 0.5), None);
        assert_eq!(
            m.forget_occupied_beyond_except([0.05, 0.05], 1.0, |i| i == kept),
            1
        );
        assert_eq!(lo(&m, 0.35, 0.05), 0.85);
        assert_eq!(lo(&m, 0.05, 1.25), 0.85);
        assert_eq!(lo(&m, 1.55, 0.05), 0.0);
    }

    /// Capping the row step higher only skips samples near the car, where the floor is
    /// sampled far more densely than half a cell.
    #[test]
    fn a_larger_row_step_sees_the_same_free_cells_with_fewer_samples() {
        let k = Intrinsics::raspberry_pi_640x480();
        let mount = CameraMount {
            height_m: 0.1,
            pitch_rad: 0.2,
        };
        let mask = FloorMask::from_fn(640, 480, |_, y| y >= 200);
        let columns = crate::floor_geometry::column_distances(
            &k,
            &mount,
            &mask,
            None,
            &crate::floor_geometry::ColumnParams::default(),
        );
        let fine = MapParams {
            resolution_m: 0.05,
            ..MapParams::default()
        };
        let coarse = MapParams {
            max_row_step_px: 16.0,
            ..fine
        };
        let a = observe_frame(&k, &mount, &mask, &columns, &fine);
        let b = observe_frame(&k, &mount, &mask, &columns, &coarse);
        assert!(
            b.free.len() * 2 < a.free.len(),
            "{} vs {}",
            b.free.len(),
            a.free.len()
        );
        let grid = |obs: &FrameObservation| {
            let mut m = LogOddsMap::covering(-1.0, -3.0, 4.0, 3.0, fine).unwrap();
            m.integrate(obs, &Pose2::new(0.0, 0.0, 0.0));
            m.to_grid()
        };
        // Samples still half a cell apart only differ in cells a column's line clips at a
        // corner: the free cells agree but for a few at the wedge's edges.
        let (ga, gb) = (grid(&a), grid(&b));
        let fa = ga.counts().0;
        let differ = ga
            .cells()
            .iter()
            .zip(gb.cells())
            .filter(|(x, y)| (**x == Cell::Free) != (**y == Cell::Free))
            .count();
        // Measured: 8 of 156 cells of 5 cm.
        assert!(differ * 10 <= fa, "{differ} of {fa} free cells differ");
        assert_eq!(a.occupied, b.occupied);
    }
}
