//! The session's map with its memory (`MapMemory`): the log-odds map frames are fused into,
//! the obstacle declared in the hello, the contacts the car came too close to, and the cells
//! seen occupied from near.

use crate::geometry::for_disc;
use crate::hello::HelloError;
use crate::{SessionConfig, Setup};
use groundnav_core::camera::Pose2;
use groundnav_core::grid::{Cell, OccupancyGrid};
use groundnav_depth::floor_geometry::FloorPoint;
use groundnav_depth::mapping::{FrameObservation, LogOddsMap, MapParams};

/// The map and what the session remembers beyond it.
pub(crate) struct MapMemory {
    /// The fused log-odds map.
    pub map: LogOddsMap,
    /// How frames are mapped.
    pub params: MapParams,
    /// Cells of a known obstacle given in the hello, row-major.
    pub fixed: Vec<bool>,
    /// Map cells kept occupied because the car came too close to them, row-major
    /// ([`SessionConfig::remember_contacts`]).
    pub contacts: Vec<bool>,
    /// Cells remembered as contacts so far.
    pub contact_cells: u64,
    /// Map cells seen occupied from within
    /// [`SessionConfig::map_clear_keep_seen_within_m`], row-major (empty unless both it and
    /// [`SessionConfig::map_clear_beyond_m`] are set).
    pub seen_near: Vec<bool>,
    /// Times far obstacles were forgotten ([`SessionConfig::map_clear_beyond_m`]).
    pub map_clears: u64,
    /// The car's own cell as free floor points around the car, half a cell apart.
    pub footprint: FrameObservation,
    /// Grid columns.
    pub width: usize,
    /// Grid rows.
    pub height: usize,
    /// Cell side, metres.
    pub cell_m: f64,
    /// The grid's south-west corner, room metres.
    pub origin_m: [f64; 2],
}

impl MapMemory {
    /// An empty map of the hello's area at its cell size.
    pub fn new(setup: &Setup, config: &SessionConfig) -> Result<Self, HelloError> {
        let cell_m = setup.cell_m;
        let params = MapParams {
            resolution_m: cell_m,
            max_range_m: config.max_range_m,
            obstacle_range_m: config.obstacle_range_m,
            // Free samples stay half a cell apart; near the car that is many rows.
            max_row_step_px: 16.0,
            full_weight_within_m: config.map_full_weight_within_m,
            far_weight: config.map_far_weight,
            decay_per_frame: config.map_decay_per_frame,
            ..MapParams::default()
        };
        let a = setup.area;
        let map = LogOddsMap::covering(a.min_x_m, a.min_y_m, a.max_x_m, a.max_y_m, params)
            .map_err(|e| HelloError::bad(format!("mission.area: {e}")))?;
        let grid = map.to_grid();
        let (width, height) = (grid.width(), grid.height());
        // Only the car's own cell: a wider disc would erode obstacles the car grazes.
        let mut footprint = FrameObservation::default();
        let r = 0.5 * cell_m;
        let step = 0.5 * cell_m;
        let n = (r / step).ceil() as i64;
        for i in -n..=n {
            for j in -n..=n {
                let (f, l) = (i as f64 * step, j as f64 * step);
                if f.hypot(l) <= r {
                    footprint.free.push(FloorPoint {
                        forward_m: f,
                        left_m: l,
                    });
                }
            }
        }
        // Only kept when the far obstacles may be forgotten with the near ones kept.
        let seen_near = if config.map_clear_beyond_m.is_some()
            && config.map_clear_keep_seen_within_m.is_some()
        {
            vec![false; width * height]
        } else {
            Vec::new()
        };
        Ok(Self {
            map,
            params,
            fixed: vec![false; width * height],
            contacts: vec![false; width * height],
            contact_cells: 0,
            seen_near,
            map_clears: 0,
            footprint,
            width,
            height,
            cell_m,
            origin_m: grid.origin_m(),
        })
    }

    /// Bytes of the per-cell buffers: the log-odds map (a cell state and an `f32` each) and
    /// the fixed, contact and seen-near flags.
    pub fn buffer_bytes(&self) -> usize {
        self.width * self.height * (1 + 4)
            + self.fixed.capacity()
            + self.contacts.capacity()
            + self.seen_near.capacity()
    }

    /// The map as an occupancy grid with the contacts occupied (row 0 north).
    pub fn grid(&self) -> OccupancyGrid {
        let mut grid = self.map.to_grid();
        for (i, _) in self.contacts.iter().enumerate().filter(|(_, t)| **t) {
            grid.set(i % self.width, i / self.width, Cell::Occupied);
        }
        grid
    }

    /// Marks the cells of `obs` (seen from `pose`) seen occupied from within `range` metres
    /// of the camera. Nothing is marked when the cells are not kept (`seen_near` empty).
    pub fn note_seen_near(&mut self, obs: &FrameObservation, pose: &Pose2, range: Option<f64>) {
        let Some(range) = range else {
            return;
        };
        if self.seen_near.is_empty() {
            return;
        }
        for p in obs.occupied.iter().filter(|p| p.range_m() <= range) {
            let [x, y] = pose.to_world(p.forward_m, p.left_m);
            if let Some(i) = self.map.index_at(x, y) {
                self.seen_near[i] = true;
            }
        }
    }

    /// Fuses a frame's observation seen from `camera_pose`, and the car's own cell at
    /// `car_pose` as free, after one frame's decay of the whole map towards unknown.
    pub fn integrate(&mut self, obs: &FrameObservation, camera_pose: &Pose2, car_pose: &Pose2) {
        self.map.decay();
        self.map.integrate(obs, camera_pose);
        self.map.integrate(&self.footprint, car_pose);
    }

    /// Forgets the obstacles mapped farther than `radius_m` from `at` (room metres), except
    /// those seen from near; the number of cells forgotten.
    pub fn forget_far(&mut self, at: [f64; 2], radius_m: f64) -> usize {
        let seen_near = &self.seen_near;
        self.map.forget_occupied_beyond_except(at, radius_m, |i| {
            seen_near.get(i).copied().unwrap_or(false)
        })
    }

    /// Keeps the mapped obstacles within `reach_m` of `(x, y)` (room metres) occupied for
    /// good, counted in `contact_cells`.
    pub fn remember_contacts(&mut self, x: f64, y: f64, reach_m: f64) {
        let grid = self.map.to_grid();
        let Some((col, row)) = grid.cell_at(x, y) else {
            return;
        };
        let cells = grid.cells();
        let mut added = 0;
        for_disc(
            col,
            row,
            reach_m / self.cell_m,
            self.width,
            self.height,
            |i| {
                if cells[i] == Cell::Occupied && !self.contacts[i] {
                    self.contacts[i] = true;
                    added += 1;
                }
            },
        );
        self.contact_cells += added;
    }
}
