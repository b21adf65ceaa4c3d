//! When the session's fused map rides on a command.
//!
//! The map is for the car's display and for `groundnav sim drive`'s pictures; a car needs it
//! when it changed, not with every frame. A map of 250 000 cells is about 250 kB of JSON, so a
//! parked car at 10 fps answered with the map on every stop would be sent 2.5 MB/s of the same
//! map. The rule:
//!
//! - the map is *looked at* on the first answered frame, on a stop command, and once
//!   [`MAP_EVERY`] answered frames have passed since the last map sent;
//! - a map that is looked at is *sent* only when its cells differ from the last map sent
//!   (compared by a 64-bit digest of the cells and the grid's geometry), and never sooner than
//!   [`MAP_MIN_GAP`] answered frames after the last one.
//!
//! So a parked car whose map no longer changes gets no more maps, a car stopping and starting
//! every frame gets at most one map in [`MAP_MIN_GAP`] frames, and a driving car one in
//! [`MAP_EVERY`]. The work (building the grid, the digest, the snapshot's rows) runs in the
//! frame's pool job.

use groundnav_core::grid::OccupancyGrid;
use groundnav_protocol::MapSnapshot;
use std::hash::{Hash, Hasher};

/// A driving car's map rides on one command in this many answered frames (the protocol's
/// `MAP_SNAPSHOT_EVERY`), when it changed.
pub const MAP_EVERY: u64 = groundnav_protocol::MAP_SNAPSHOT_EVERY;

/// Fewest answered frames between two maps sent, stops included.
pub const MAP_MIN_GAP: u64 = 3;

/// The map-sending state of one session.
#[derive(Debug, Default)]
pub struct MapSchedule {
    /// Frames answered so far.
    answered: u64,
    /// The answered-frame count and the digest of the last map sent.
    last_sent: Option<(u64, u64)>,
}

impl MapSchedule {
    /// Counts one answered frame and says whether its command should look at the map
    /// (`stop`: the command stops the car).
    pub fn frame(&mut self, stop: bool) -> bool {
        self.answered += 1;
        match self.last_sent {
            None => true,
            Some((at, _)) => {
                let since = self.answered - at;
                since >= MAP_EVERY || (stop && since >= MAP_MIN_GAP)
            }
        }
    }

    /// The map to attach to this frame's command: `grid`'s snapshot when it differs from the
    /// last map sent, else `None`.
    pub fn offer(&mut self, grid: &OccupancyGrid) -> Option<MapSnapshot> {
        let digest = digest(grid);
        if self.last_sent.is_some_and(|(_, d)| d == digest) {
            return None;
        }
        self.last_sent = Some((self.answered, digest));
        Some(snapshot(grid))
    }
}

/// A digest of the grid's geometry and cells.
fn digest(grid: &OccupancyGrid) -> u64 {
    let mut h = std::collections::hash_map::DefaultHasher::new();
    (grid.width(), grid.height()).hash(&mut h);
    grid.resolution_m().to_bits().hash(&mut h);
    grid.origin_m().map(f64::to_bits).hash(&mut h);
    grid.cells().hash(&mut h);
    h.finish()
}

/// The grid in the protocol's snapshot form (the same fields and row order as
/// [`OccupancyGrid::to_json`]), built directly rather than through JSON text.
pub fn snapshot(grid: &OccupancyGrid) -> MapSnapshot {
    MapSnapshot {
        width: grid.width(),
        height: grid.height(),
        resolution_m: grid.resolution_m(),
        origin_m: grid.origin_m(),
        rows: grid
            .cells()
            .chunks(grid.width().max(1))
            .map(|row| row.iter().map(|c| c.to_char()).collect())
            .collect(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use groundnav_core::grid::Cell;

    fn grid_with(occupied: &[(usize, usize)]) -> OccupancyGrid {
        let mut g = OccupancyGrid::new(6, 4, 0.1, [0.5, -0.2], Cell::Unknown).unwrap();
        for &(c, r) in occupied {
            g.set(c, r, Cell::Occupied);
        }
        g
    }

    /// The snapshot is the grid's JSON form, field for field.
    #[test]
    fn the_snapshot_equals_the_grids_json_form() {
        let mut g = grid_with(&[(1, 0), (5, 3)]);
        g.set(2, 2, Cell::Free);
        let from_json: MapSnapshot = serde_json::from_str(&g.to_json()).unwrap();
        assert_eq!(snapshot(&g), from_json);
    }

    /// A driving car: the first frame, then one in MAP_EVERY when the map changed; a map
    /// that did not change is not sent again.
    #[test]
    fn a_driving_car_gets_a_changed_map_every_map_every_frames() {
        let mut s = MapSchedule::default();
        let mut sent = Vec::new();
        for frame in 1..=40u64 {
            // The map changes on every frame.
            let g = grid_with(&[((frame % 6) as usize, (frame % 4) as usize)]);
            if s.frame(false) && s.offer(&g).is_some() {
                sent.push(frame);
            }
        }
        assert_eq!(sent, vec![1, 11, 21, 31]);

        let mut s = MapSchedule::default();
        let g = grid_with(&[(1, 1)]);
        let sent: Vec<u64> = (1..=40u64)
            .filter(|_| s.frame(false) && s.offer(&g).is_some())
            .collect();
        assert_eq!(sent, vec![1], "an unchanged map is sent once");
    }

    /// A parked car (a stop every frame): its map is sent when it changes, at most once in
    /// MAP_MIN_GAP frames, and not at all once it stops changing.
    #[test]
    fn a_parked_car_gets_a_map_only_when_it_changed_and_not_more_often_than_the_gap() {
        let mut s = MapSchedule::default();
        let mut sent = Vec::new();
        for frame in 1..=30u64 {
            // Changes on frames 1..=8, then stays as it is.
            let k = frame.min(8) as usize;
            let g = grid_with(&[(k % 6, k % 4)]);
            if s.frame(true) && s.offer(&g).is_some() {
                sent.push(frame);
            }
        }
        assert_eq!(sent, vec![1, 4, 7, 10]);
    }
}
