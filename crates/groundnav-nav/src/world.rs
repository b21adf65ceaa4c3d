//! The planning world of the session's map (`Session::world`).
//!
//! Occupied cells (the map's, the remembered contacts, and a hello region named `obs`) are
//! inflated by the car's radius plus half a cell (an obstacle may reach its cell's edge: the
//! collision layer a plan made without the margin keeps off) and by that plus
//! [`crate::SessionConfig::margin_m`] (cells the planner avoids). Unknown cells are free: the
//! car explores optimistically and replans when it sees more. When the car is already within
//! the margin of an obstacle, the cells around it that are at least as far from every obstacle
//! as the car is are freed, so it may plan and drive away but never closer. The proposition
//! `obs` holds on occupied cells. The world's point checks, which the tracker makes, measure
//! the car's radius from the point to each occupied cell's square ([`Clearance`]).

use crate::Session;
use crate::geometry::for_disc;
use groundnav_core::grid::Cell;
use groundnav_plan::world::{Clearance, RegionShape, World, WorldError, inflate};
use groundnav_protocol::Pose;

impl Session {
    /// The planning world of the current map, shaped around the car at `pose`; `tight`
    /// drops the planner's margin (its layer is the car's radius and half a cell). Its point
    /// checks measure the car's radius from the point to each occupied cell's square
    /// ([`Clearance`]), relieved near a car that already stands nearer.
    pub(crate) fn world(&self, pose: &Pose, tight: bool) -> Result<World, WorldError> {
        let m = &self.memory;
        let (w, h) = (m.width, m.height);
        let grid = m.map.to_grid();
        let mut occupied: Vec<bool> = grid
            .cells()
            .iter()
            .zip(&m.fixed)
            .zip(&m.contacts)
            .map(|((&c, &f), &t)| c == Cell::Occupied || f || t)
            .collect();
        // The car's footprint is free (map cells only; a declared obstacle stays).
        let car = grid.cell_at(pose.x_m, pose.y_m);
        // An occupied cell's obstacle may reach its edge: half a cell more than the radius
        // between cell centres.
        let r_cells = self.car.radius_m / m.cell_m + 0.5;
        if let Some((cc, cr)) = car {
            for_disc(cc, cr, 0.5, w, h, |i| occupied[i] &= m.fixed[i]);
        }
        let margin_cells = self.planner_layer_cells();
        // Near a car that already stands within an obstacle's layer, within this many cells of
        // it, the cells (and points) at least as clear as the car are allowed.
        let relief_window = margin_cells.ceil() + 2.0;
        let mut hard = inflate(&occupied, w, h, r_cells);
        let mut soft = if tight {
            hard.clone()
        } else {
            inflate(&occupied, w, h, margin_cells)
        };
        if let Some((cc, cr)) = car
            && soft[cr * w + cc]
        {
            // Free the cells near the car that are at least as clear of obstacles as the car.
            let win = relief_window as isize;
            let reach = win + margin_cells.ceil() as isize + 1;
            let (c0, r0) = (cc as isize, cr as isize);
            let mut near = Vec::new();
            for r in (r0 - reach).max(0)..=(r0 + reach).min(h as isize - 1) {
                for c in (c0 - reach).max(0)..=(c0 + reach).min(w as isize - 1) {
                    if occupied[r as usize * w + c as usize] {
                        near.push((c, r));
                    }
                }
            }
            let clearance = |c: isize, r: isize| {
                near.iter()
                    .map(|&(oc, or)| (((oc - c).pow(2) + (or - r).pow(2)) as f64).sqrt())
                    .fold(f64::INFINITY, f64::min)
            };
            let own = clearance(c0, r0);
            for r in (r0 - win).max(0)..=(r0 + win).min(h as isize - 1) {
                for c in (c0 - win).max(0)..=(c0 + win).min(w as isize - 1) {
                    let i = r as usize * w + c as usize;
                    if !occupied[i] && clearance(c, r) >= own - 1e-9 {
                        hard[i] = false;
                        soft[i] = false;
                    }
                }
            }
        }
        let mut regions = self.progress.regions.clone();
        if let Some(last) = regions.last_mut() {
            last.shape = RegionShape::Cells(
                occupied
                    .iter()
                    .enumerate()
                    .filter(|(_, o)| **o)
                    .map(|(i, _)| [i % w, h - 1 - i / w])
                    .collect(),
            );
        }
        let world = World::with_layers(w, h, m.cell_m, m.origin_m, hard, soft, regions)?;
        let car_point = world.from_metres([pose.x_m, pose.y_m]);
        let clearance = Clearance::new(w, h, occupied, self.car.radius_m / m.cell_m)?
            .relieved_around(car_point, relief_window);
        world.with_clearance(clearance)
    }
}
