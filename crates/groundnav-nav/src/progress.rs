//! The mission's progress (`MissionProgress`): the automaton run along the car's motion,
//! the regions reached, and which goals are still ahead.
//!
//! The run ([`MissionRun`]) reads the letter of every cell the car entered since the last
//! frame (along the straight segment between the two poses). The car's own cells read `obs` as
//! false. A region of the mission is *reached* when the car enters it for the first time, or
//! again with the run's state changing (back in `s` after the goals).

use crate::hello::OBS;
use groundnav_plan::mission::Mission;
use groundnav_plan::run::{MissionRun, RunStep};
use groundnav_plan::world::{Region, RegionShape, World};
use groundnav_protocol::Rect;
use std::collections::BTreeSet;

/// Where the mission stands.
pub(crate) struct MissionProgress {
    /// The translated mission.
    pub mission: Mission,
    /// Regions in world order; the last is `obs` (its cells are filled per frame).
    pub regions: Vec<Region>,
    /// The regions the mission must visit (positive atoms other than `obs`).
    pub positive: BTreeSet<String>,
    /// The automaton run, from the first frame inside the area.
    pub run: Option<MissionRun>,
    /// The car's last point, grid coordinates.
    pub last_point: Option<[f64; 2]>,
    /// The region mask of the last cell entered.
    last_mask: u64,
    /// Regions reached so far, in order.
    pub goals_reached: Vec<String>,
    /// Regions entered at least once.
    seen: BTreeSet<String>,
}

/// A rectangle in metres as a region of the grid (cells whose centre lies inside).
pub(crate) fn rect_region(name: &str, r: &Rect, origin_m: [f64; 2], cell_m: f64) -> Region {
    Region {
        name: name.to_string(),
        shape: RegionShape::Rect {
            x: (r.min_x_m - origin_m[0]) / cell_m,
            y: (r.min_y_m - origin_m[1]) / cell_m,
            width: (r.max_x_m - r.min_x_m) / cell_m,
            height: (r.max_y_m - r.min_y_m) / cell_m,
        },
        impassable: false,
    }
}

impl MissionProgress {
    /// The progress of `mission` over the named regions (room metres) of a grid at
    /// `origin_m` with cells of `cell_m`: nothing reached yet.
    pub fn new(
        mission: Mission,
        regions: &[(String, Rect)],
        origin_m: [f64; 2],
        cell_m: f64,
    ) -> Self {
        let mut regions: Vec<Region> = regions
            .iter()
            .map(|(n, r)| rect_region(n, r, origin_m, cell_m))
            .collect();
        regions.push(Region {
            name: OBS.into(),
            shape: RegionShape::Cells(Vec::new()),
            impassable: false,
        });
        let positive = mission
            .positive_regions()
            .into_iter()
            .filter(|n| n != OBS)
            .collect();
        Self {
            mission,
            regions,
            positive,
            run: None,
            last_point: None,
            last_mask: 0,
            goals_reached: Vec::new(),
            seen: BTreeSet::new(),
        }
    }

    /// The bit of `obs` in a world's region masks.
    pub fn obs_bit(&self) -> u64 {
        1u64 << (self.regions.len() - 1)
    }

    fn note_entry(&mut self, world: &World, prev: u64, now: u64, changed: bool) {
        for (k, r) in world.regions().iter().enumerate() {
            let bit = 1u64 << k;
            if now & bit != 0
                && prev & bit == 0
                && self.positive.contains(&r.name)
                && (changed || !self.seen.contains(&r.name))
            {
                self.goals_reached.push(r.name.clone());
                self.seen.insert(r.name.clone());
            }
        }
    }

    /// Steps the mission run along the car's motion to `point` (grid coordinates), reading
    /// each cell's letter with `mask_of`; true when its state changed.
    pub fn advance(
        &mut self,
        world: &World,
        point: [f64; 2],
        mask_of: impl Fn(usize) -> u64,
    ) -> bool {
        let cell_index = |p: [f64; 2]| world.cell_of(p[0], p[1]).map(|(c, r)| world.index(c, r));
        let Some(here) = cell_index(point) else {
            return false;
        };
        let Some(run) = self.run.as_mut() else {
            let run = match MissionRun::new(&self.mission.automaton, world, mask_of(here)) {
                Ok(r) => r,
                Err(_) => return false,
            };
            self.run = Some(run);
            let m = mask_of(here);
            self.note_entry(world, 0, m, true);
            self.last_mask = m;
            return true;
        };
        let from = self.last_point.unwrap_or(point);
        let len = ((point[0] - from[0]).powi(2) + (point[1] - from[1]).powi(2)).sqrt();
        let samples = ((len / 0.25).ceil() as usize).clamp(1, 4000);
        let mut last = cell_index(from);
        let mut changed_any = false;
        let mut entries = Vec::new();
        for s in 1..=samples {
            let t = s as f64 / samples as f64;
            let p = [
                from[0] + t * (point[0] - from[0]),
                from[1] + t * (point[1] - from[1]),
            ];
            let Some(c) = cell_index(p) else { continue };
            if Some(c) == last {
                continue;
            }
            last = Some(c);
            let m = mask_of(c);
            let step = run.step(m);
            if step == RunStep::Violated {
                tracing::debug!(
                    cell = c,
                    "the trajectory violates the mission here; letter ignored"
                );
            }
            let changed = step == RunStep::Changed;
            changed_any |= changed;
            entries.push((m, changed));
        }
        for (m, changed) in entries {
            let prev = self.last_mask;
            self.note_entry(world, prev, m, changed);
            self.last_mask = m;
        }
        changed_any
    }

    /// The cells of the mission's regions not reached yet (of all of them once every one has
    /// been), one flag per cell of `world`.
    pub fn unreached_goal_cells(&self, world: &World) -> Vec<bool> {
        let bits = |all: bool| -> u64 {
            world
                .regions()
                .iter()
                .enumerate()
                .filter(|(_, r)| {
                    self.positive.contains(&r.name) && (all || !self.seen.contains(&r.name))
                })
                .fold(0, |m, (k, _)| m | 1u64 << k)
        };
        let wanted = match bits(false) {
            0 => bits(true),
            some => some,
        };
        world
            .region_masks()
            .iter()
            .map(|m| m & wanted != 0)
            .collect()
    }

    /// The first mission region among the gate masks still ahead on a plan.
    pub fn next_goal<'g>(
        &self,
        world: &World,
        gates: impl IntoIterator<Item = &'g u64>,
    ) -> Option<String> {
        gates.into_iter().find_map(|&mask| {
            world
                .region_names(mask & !self.obs_bit())
                .into_iter()
                .find(|n| self.positive.contains(n))
        })
    }
}
