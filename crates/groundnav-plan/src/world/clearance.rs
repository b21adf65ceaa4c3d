//! Exact clearance of a point from obstacle cells, for collision checks of a continuous pose.
//!
//! An inflated layer answers "is this point's *cell* within the radius of an obstacle cell,
//! centre to centre?". A pose is not at its cell's centre, and an obstacle may reach its cell's
//! edge, so that layer lets a point come nearer than the radius at a diagonal: with the radius
//! and half a cell (2.5 cells for a 10 cm car on 5 cm cells) the cell 2 east and 2 north of an
//! obstacle cell (2.83 cells away) is clear, and its corner nearest the obstacle is 1.41 cells
//! from the obstacle's square, so the car may overlap it by 2.9 cm. [`Clearance`] measures from
//! the point itself to each obstacle cell's square.

use super::WorldError;

/// Obstacle cells and the radius a point must keep from them (grid-frame cells, as
/// [`super::World`]: cell `(col, row)`'s square spans `col ± 0.5` by `height - 1 - row ± 0.5`).
#[derive(Debug, Clone)]
pub struct Clearance {
    width: usize,
    height: usize,
    obstacles: Vec<bool>,
    radius_cells: f64,
    relief: Option<Relief>,
}

/// Near a car that already stands within the radius of an obstacle, the points at least as
/// clear as it stands are allowed, so that it can move away.
#[derive(Debug, Clone, Copy)]
struct Relief {
    centre: [f64; 2],
    window_cells: f64,
    least_cells: f64,
}

impl Clearance {
    /// Obstacle cells (`width` x `height`, row-major, row 0 north) that a point must keep
    /// `radius_cells` (cells, > 0) from: a point is blocked when its distance to the nearest
    /// obstacle square is less than the radius.
    pub fn new(
        width: usize,
        height: usize,
        obstacles: Vec<bool>,
        radius_cells: f64,
    ) -> Result<Self, WorldError> {
        if obstacles.len() != width.saturating_mul(height) {
            return Err(WorldError::Invalid {
                field: "obstacles",
                reason: format!("{} cells for a {width} x {height} grid", obstacles.len()),
            });
        }
        if !(radius_cells.is_finite() && radius_cells > 0.0 && radius_cells < 1000.0) {
            return Err(WorldError::Invalid {
                field: "clearance radius",
                reason: format!("must be between 0 and 1000 cells, got {radius_cells}"),
            });
        }
        Ok(Self {
            width,
            height,
            obstacles,
            radius_cells,
            relief: None,
        })
    }

    /// With a car standing at `centre` (grid-frame cells): when it is nearer than the radius to
    /// an obstacle, points within `window_cells` of it are blocked only when they are nearer
    /// than the car is now (it may move away or along, never nearer).
    pub fn relieved_around(mut self, centre: [f64; 2], window_cells: f64) -> Self {
        let own = self.distance_within(centre, self.radius_cells);
        self.relief = (own < self.radius_cells).then_some(Relief {
            centre,
            window_cells,
            least_cells: own,
        });
        self
    }

    /// Width, cells.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Height, cells.
    pub fn height(&self) -> usize {
        self.height
    }

    /// The radius a point keeps from obstacle squares, cells.
    pub fn radius_cells(&self) -> f64 {
        self.radius_cells
    }

    /// Whether the grid-frame point `(x, y)` is nearer than the radius (or the relief's
    /// distance, near the car) to an obstacle square.
    pub fn blocks(&self, x: f64, y: f64) -> bool {
        let least = match self.relief {
            Some(r) if (x - r.centre[0]).hypot(y - r.centre[1]) <= r.window_cells => {
                r.least_cells - 1e-9
            }
            _ => self.radius_cells,
        };
        self.distance_within([x, y], least) < least
    }

    /// The distance (cells) from `p` to the nearest obstacle square, or `limit` when none is
    /// nearer than `limit`.
    fn distance_within(&self, p: [f64; 2], limit: f64) -> f64 {
        let (w, h) = (self.width as isize, self.height as isize);
        // Square of cell (c, j) in grid-frame x/y: [c - 0.5, c + 0.5] x [j - 0.5, j + 0.5].
        let reach = limit.ceil() as isize + 1;
        let (pc, pj) = (p[0].round() as isize, p[1].round() as isize);
        let mut best2 = limit * limit;
        for j in (pj - reach).max(0)..=(pj + reach).min(h - 1) {
            let row = (h - 1 - j) as usize;
            let dy = ((j as f64 - p[1]).abs() - 0.5).max(0.0);
            if dy * dy >= best2 {
                continue;
            }
            for c in (pc - reach).max(0)..=(pc + reach).min(w - 1) {
                if !self.obstacles[row * self.width + c as usize] {
                    continue;
                }
                let dx = ((c as f64 - p[0]).abs() - 0.5).max(0.0);
                best2 = best2.min(dx * dx + dy * dy);
            }
        }
        best2.sqrt()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Distance from `p` to the nearest obstacle square, by sampling every obstacle's square
    /// finely (a brute-force reference, independent of the closed form).
    fn sampled_distance(w: usize, h: usize, obstacles: &[bool], p: [f64; 2]) -> f64 {
        let mut best = f64::INFINITY;
        let n = 40;
        for row in 0..h {
            for col in 0..w {
                if !obstacles[row * w + col] {
                    continue;
                }
                let (cx, cy) = (col as f64, (h - 1 - row) as f64);
                for a in 0..=n {
                    for b in 0..=n {
                        let x = cx - 0.5 + a as f64 / n as f64;
                        let y = cy - 0.5 + b as f64 / n as f64;
                        best = best.min((x - p[0]).hypot(y - p[1]));
                    }
                }
            }
        }
        best
    }

    #[test]
    fn blocks_exactly_the_points_nearer_than_the_radius_to_an_obstacle_square() {
        let (w, h) = (12, 9);
        let mut noise = crate::control::SeededNoise::new(7);
        let mut rng = || noise.uniform();
        for trial in 0..30 {
            let obstacles: Vec<bool> = (0..w * h).map(|_| rng() < 0.06).collect();
            let radius = 0.5 + 3.0 * rng();
            let c = Clearance::new(w, h, obstacles.clone(), radius).unwrap();
            for _ in 0..60 {
                let p = [rng() * (w as f64 - 1.0), rng() * (h as f64 - 1.0)];
                let d = sampled_distance(w, h, &obstacles, p);
                // The sampled distance is within 1/40 cell of the true one; skip the band
                // where that matters.
                if (d - radius).abs() < 0.03 {
                    continue;
                }
                assert_eq!(
                    c.blocks(p[0], p[1]),
                    d < radius,
                    "trial {trial} {p:?} d {d}"
                );
            }
        }
    }

    #[test]
    fn a_diagonal_obstacle_blocks_a_point_whose_cell_centre_is_clear_of_it() {
        // The room-2 pole: an obstacle cell 2 cells east and 2 north of the car's cell, the car
        // 0.25 cells north-east of its cell's centre. Centre to centre 2.83 cells (clear of a
        // 2.5-cell inflated layer); from the car to the obstacle's square 1.77 cells, less than
        // the car's 2-cell radius.
        let (w, h) = (8, 8);
        let mut obstacles = vec![false; w * h];
        let (col, j) = (5usize, 5usize);
        obstacles[(h - 1 - j) * w + col] = true;
        let c = Clearance::new(w, h, obstacles, 2.0).unwrap();
        let p = [3.25, 3.25];
        assert!(c.blocks(p[0], p[1]));
        assert!(!c.blocks(2.9, 2.9), "2.26 cells from the square");
        assert!(
            !c.blocks(5.0, 2.4) && c.blocks(5.0, 2.6),
            "straight below: 2.0 at y = 2.5"
        );
    }

    #[test]
    fn a_car_within_the_radius_may_move_away_but_not_nearer() {
        let (w, h) = (10, 5);
        let mut obstacles = vec![false; w * h];
        obstacles[2 * w + 6] = true; // cell (6, row 2): grid-frame (6, 2), square x 5.5..6.5
        let car = [4.5, 2.0]; // 1.0 cell from the square
        let c = Clearance::new(w, h, obstacles, 2.0)
            .unwrap()
            .relieved_around(car, 3.0);
        assert!(!c.blocks(car[0], car[1]));
        assert!(!c.blocks(4.2, 2.0), "farther: allowed");
        assert!(!c.blocks(4.5, 2.3), "along the face: as clear, allowed");
        assert!(c.blocks(4.8, 2.0), "nearer: blocked");
        assert!(
            !c.blocks(6.0, 4.4),
            "1.9 cells above the square, within the window"
        );
        // Outside the window the radius holds.
        assert!(
            c.blocks(7.9, 2.0),
            "1.4 cells east of the square, 3.4 from the car"
        );
        // A car clear of every obstacle gets no relief.
        let mut one = vec![false; w * h];
        one[2 * w + 6] = true;
        let c = Clearance::new(w, h, one, 2.0)
            .unwrap()
            .relieved_around([1.0, 2.0], 3.0);
        assert!(c.blocks(4.0, 2.0));
    }

    #[test]
    fn bad_sizes_and_radii_are_errors() {
        assert!(Clearance::new(3, 3, vec![false; 8], 1.0).is_err());
        assert!(Clearance::new(3, 3, vec![false; 9], 0.0).is_err());
        assert!(Clearance::new(3, 3, vec![false; 9], f64::NAN).is_err());
        assert!(Clearance::new(3, 3, vec![false; 9], 1.5).is_ok());
    }
}
