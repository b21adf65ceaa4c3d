//! The world the planner searches: a grid of cells, which cells the car may never enter, which
//! it may not plan through (obstacles inflated by a safety margin), and named regions.
//!
//! Frames: cell `(col, row)` with row 0 north, as in [`groundnav_core::grid::OccupancyGrid`];
//! the continuous *grid frame* measures cells with `x = col` (east) and `y = height - 1 - row`
//! (north), so cell centres sit on integer points and the scenario file's `(i, j)` is `(x, y)`;
//! room metres are `origin_m + metres_per_cell * (x, y)`.

mod clearance;
mod inflate;
mod region;
mod scenario;

pub use clearance::Clearance;
pub use inflate::inflate;
pub use region::{Region, RegionShape, point_in_polygon};
pub use scenario::{
    KinematicsSpec, RegionSpec, Scenario, ScenarioError, ScenarioSpec, StartSpec, VehicleSpec,
};

use groundnav_core::grid::{Cell, OccupancyGrid};
use thiserror::Error;

/// Most regions a world can have (region sets are 64-bit masks).
pub const MAX_REGIONS: usize = 64;

/// Why a world cannot be built.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum WorldError {
    /// A parameter is unusable.
    #[error("world parameter `{field}` is invalid: {reason}")]
    Invalid {
        /// The parameter.
        field: &'static str,
        /// What is wrong.
        reason: String,
    },
    /// Two regions share a name.
    #[error("region `{0}` is defined twice")]
    DuplicateRegion(String),
    /// More than [`MAX_REGIONS`] regions.
    #[error("{0} regions given; at most {MAX_REGIONS} are supported")]
    TooManyRegions(usize),
}

/// A planning world (see the module documentation for its frames).
#[derive(Debug, Clone)]
pub struct World {
    width: usize,
    height: usize,
    metres_per_cell: f64,
    origin_m: [f64; 2],
    margin_cells: f64,
    impassable: Vec<bool>,
    blocked: Vec<bool>,
    regions: Vec<Region>,
    region_masks: Vec<u64>,
    classes: Vec<u32>,
    class_masks: Vec<u64>,
    impassable_regions: u64,
    clearance: Option<Clearance>,
}

impl World {
    /// A world of `width` x `height` cells of `metres_per_cell` metres whose cell
    /// `(0, height - 1)` is centred at room point `origin_m`. `impassable` (row-major, row 0
    /// north) marks cells the car may never enter; impassable regions are added to it; then
    /// everything impassable is inflated by `margin_cells` (Euclidean, cells) for planning.
    pub fn new(
        width: usize,
        height: usize,
        metres_per_cell: f64,
        origin_m: [f64; 2],
        impassable: Vec<bool>,
        regions: Vec<Region>,
        margin_cells: f64,
    ) -> Result<Self, WorldError> {
        Self::build(
            width,
            height,
            metres_per_cell,
            origin_m,
            impassable,
            None,
            regions,
            margin_cells,
        )
    }

    /// A world whose planning layer is given rather than inflated here: `blocked` (row-major)
    /// marks the cells the planner avoids and must contain every `impassable` cell (both are
    /// made to: `blocked |= impassable`). Impassable regions are added to both layers without
    /// inflation. For callers that shape the margin themselves, e.g. a stream session that
    /// inflates a live map by the car's radius but frees the cells around the car itself.
    pub fn with_layers(
        width: usize,
        height: usize,
        metres_per_cell: f64,
        origin_m: [f64; 2],
        impassable: Vec<bool>,
        blocked: Vec<bool>,
        regions: Vec<Region>,
    ) -> Result<Self, WorldError> {
        if blocked.len() != impassable.len() {
            return Err(WorldError::Invalid {
                field: "blocked",
                reason: format!(
                    "{} cells for {} impassable cells",
                    blocked.len(),
                    impassable.len()
                ),
            });
        }
        Self::build(
            width,
            height,
            metres_per_cell,
            origin_m,
            impassable,
            Some(blocked),
            regions,
            0.0,
        )
    }

    #[allow(clippy::too_many_arguments)]
    fn build(
        width: usize,
        height: usize,
        metres_per_cell: f64,
        origin_m: [f64; 2],
        mut impassable: Vec<bool>,
        given_blocked: Option<Vec<bool>>,
        regions: Vec<Region>,
        margin_cells: f64,
    ) -> Result<Self, WorldError> {
        if width == 0 || height == 0 || width.saturating_mul(height) > 25_000_000 {
            return Err(WorldError::Invalid {
                field: "size",
                reason: format!("{width} x {height} cells (1 to 25 million cells)"),
            });
        }
        if impassable.len() != width * height {
            return Err(WorldError::Invalid {
                field: "impassable",
                reason: format!("{} cells for a {width} x {height} grid", impassable.len()),
            });
        }
        if !(metres_per_cell.is_finite() && metres_per_cell > 0.0) {
            return Err(WorldError::Invalid {
                field: "metres_per_cell",
                reason: format!("must be positive, got {metres_per_cell}"),
            });
        }
        if !(0.0..1000.0).contains(&margin_cells) {
            return Err(WorldError::Invalid {
                field: "safety margin",
                reason: format!("must be between 0 and 1000 cells, got {margin_cells}"),
            });
        }
        if regions.len() > MAX_REGIONS {
            return Err(WorldError::TooManyRegions(regions.len()));
        }
        for (k, r) in regions.iter().enumerate() {
            if regions[..k].iter().any(|o| o.name == r.name) {
                return Err(WorldError::DuplicateRegion(r.name.clone()));
            }
        }
        let mut region_masks = vec![0u64; width * height];
        let impassable_regions = regions
            .iter()
            .enumerate()
            .filter(|(_, r)| r.impassable)
            .fold(0u64, |m, (k, _)| m | 1 << k);
        for (k, r) in regions.iter().enumerate() {
            r.shape.for_each_cell(width, height, |c, row| {
                region_masks[row * width + c] |= 1 << k;
                if r.impassable {
                    impassable[row * width + c] = true;
                }
            });
        }
        let blocked = match given_blocked {
            Some(mut b) => {
                for (b, &i) in b.iter_mut().zip(&impassable) {
                    *b |= i;
                }
                b
            }
            None => inflate(&impassable, width, height, margin_cells),
        };
        let mut class_of: std::collections::HashMap<u64, u32> = std::collections::HashMap::new();
        let mut class_masks = Vec::new();
        let mut classes = Vec::with_capacity(region_masks.len());
        let mut last: Option<(u64, u32)> = None;
        for &m in &region_masks {
            let id = match last {
                Some((lm, lid)) if lm == m => lid,
                _ => *class_of.entry(m).or_insert_with(|| {
                    class_masks.push(m);
                    (class_masks.len() - 1) as u32
                }),
            };
            last = Some((m, id));
            classes.push(id);
        }
        Ok(Self {
            width,
            height,
            metres_per_cell,
            origin_m,
            margin_cells,
            impassable,
            blocked,
            regions,
            region_masks,
            classes,
            class_masks,
            impassable_regions,
            clearance: None,
        })
    }

    /// This world with point collision checks ([`World::point_impassable`]) measured from the
    /// point itself to obstacle cells' squares rather than looked up in the impassable layer
    /// of the point's cell (the layer, cell to cell, may let a point come half a cell's
    /// diagonal nearer than its radius on each side). Impassable regions stay impassable
    /// where they are, without a radius. The planner's layers are unchanged.
    pub fn with_clearance(mut self, clearance: Clearance) -> Result<Self, WorldError> {
        if (clearance.width(), clearance.height()) != (self.width, self.height) {
            return Err(WorldError::Invalid {
                field: "clearance",
                reason: format!(
                    "{} x {} cells for a {} x {} world",
                    clearance.width(),
                    clearance.height(),
                    self.width,
                    self.height
                ),
            });
        }
        self.clearance = Some(clearance);
        Ok(self)
    }

    /// A world on an occupancy grid: occupied and unknown cells are impassable (the planner
    /// never drives through space it has not seen).
    pub fn from_grid(
        grid: &OccupancyGrid,
        regions: Vec<Region>,
        margin_cells: f64,
    ) -> Result<Self, WorldError> {
        let impassable = grid.cells().iter().map(|&c| c != Cell::Free).collect();
        Self::new(
            grid.width(),
            grid.height(),
            grid.resolution_m(),
            grid.origin_m(),
            impassable,
            regions,
            margin_cells,
        )
    }

    /// Width, cells.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Height, cells.
    pub fn height(&self) -> usize {
        self.height
    }

    /// Side of a cell, metres.
    pub fn metres_per_cell(&self) -> f64 {
        self.metres_per_cell
    }

    /// Room coordinates (metres) of the centre of cell `(0, height - 1)`.
    pub fn origin_m(&self) -> [f64; 2] {
        self.origin_m
    }

    /// The inflation radius, cells.
    pub fn margin_cells(&self) -> f64 {
        self.margin_cells
    }

    /// The regions, in the order of their mask bits.
    pub fn regions(&self) -> &[Region] {
        &self.regions
    }

    /// Index of the region called `name`.
    pub fn region_index(&self, name: &str) -> Option<usize> {
        self.regions.iter().position(|r| r.name == name)
    }

    /// Flat index of cell `(col, row)`.
    #[inline]
    pub fn index(&self, col: usize, row: usize) -> usize {
        row * self.width + col
    }

    /// Cells the car may never enter (obstacles, non-ground, unknown), row-major.
    pub fn impassable(&self) -> &[bool] {
        &self.impassable
    }

    /// Cells the planner avoids: the impassable ones inflated by the margin, row-major.
    pub fn blocked(&self) -> &[bool] {
        &self.blocked
    }

    /// The bit set of regions containing each cell (bit `k` = `regions()[k]`), row-major.
    pub fn region_masks(&self) -> &[u64] {
        &self.region_masks
    }

    /// The region-set class of each cell (row-major): cells with equal region masks share a
    /// class, so per-letter work is done once per class.
    pub fn classes(&self) -> &[u32] {
        &self.classes
    }

    /// The region mask of each class.
    pub fn class_masks(&self) -> &[u64] {
        &self.class_masks
    }

    /// The cell `(col, row)` containing the grid-frame point `(x, y)` (cells), if inside.
    #[inline]
    pub fn cell_of(&self, x: f64, y: f64) -> Option<(usize, usize)> {
        let c = (x + 0.5).floor();
        let j = (y + 0.5).floor();
        if c < 0.0 || j < 0.0 || c >= self.width as f64 || j >= self.height as f64 {
            return None;
        }
        Some((c as usize, self.height - 1 - j as usize))
    }

    /// The grid-frame point (cells) of the centre of cell `(col, row)`.
    #[inline]
    pub fn centre(&self, col: usize, row: usize) -> [f64; 2] {
        [col as f64, (self.height - 1 - row) as f64]
    }

    /// Room metres of a grid-frame point.
    pub fn to_metres(&self, p: [f64; 2]) -> [f64; 2] {
        [
            self.origin_m[0] + p[0] * self.metres_per_cell,
            self.origin_m[1] + p[1] * self.metres_per_cell,
        ]
    }

    /// Grid-frame point of room metres.
    pub fn from_metres(&self, m: [f64; 2]) -> [f64; 2] {
        [
            (m[0] - self.origin_m[0]) / self.metres_per_cell,
            (m[1] - self.origin_m[1]) / self.metres_per_cell,
        ]
    }

    /// Whether the grid-frame point lies in an impassable cell or outside the grid; with a
    /// [`Clearance`] ([`World::with_clearance`]), whether it lies outside the grid, in an
    /// impassable region, or nearer than the clearance's radius to an obstacle cell.
    #[inline]
    pub fn point_impassable(&self, x: f64, y: f64) -> bool {
        let Some((c, r)) = self.cell_of(x, y) else {
            return true;
        };
        let i = self.index(c, r);
        match &self.clearance {
            None => self.impassable[i],
            Some(clearance) => {
                self.region_masks[i] & self.impassable_regions != 0 || clearance.blocks(x, y)
            }
        }
    }

    /// Whether the grid-frame point lies in a blocked (inflated) cell or outside the grid.
    #[inline]
    pub fn point_blocked(&self, x: f64, y: f64) -> bool {
        self.cell_of(x, y)
            .is_none_or(|(c, r)| self.blocked[self.index(c, r)])
    }

    /// The region mask at a grid-frame point (0 outside the grid).
    #[inline]
    pub fn point_regions(&self, x: f64, y: f64) -> u64 {
        self.cell_of(x, y)
            .map_or(0, |(c, r)| self.region_masks[self.index(c, r)])
    }

    /// The names of the regions in a mask, in region order.
    pub fn region_names(&self, mask: u64) -> Vec<String> {
        self.regions
            .iter()
            .enumerate()
            .filter(|(k, _)| mask >> k & 1 == 1)
            .map(|(_, r)| r.name.clone())
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn regions_mark_cells_and_obstacles_are_inflated() {
        let regions = vec![
            Region {
                name: "goal".into(),
                shape: RegionShape::Rect {
                    x: 0.0,
                    y: 0.0,
                    width: 1.0,
                    height: 1.0,
                },
                impassable: false,
            },
            Region {
                name: "box".into(),
                shape: RegionShape::Rect {
                    x: 5.0,
                    y: 5.0,
                    width: 0.0,
                    height: 0.0,
                },
                impassable: true,
            },
        ];
        let w = World::new(10, 10, 0.1, [0.0, 0.0], vec![false; 100], regions, 2.0).unwrap();
        // goal covers (i, j) in 0..=1 x 0..=1, i.e. rows 9 and 8.
        assert_eq!(w.region_masks()[w.index(1, 8)], 1);
        assert_eq!(w.region_masks()[w.index(2, 8)], 0);
        // box at (5, 5) = row 4: impassable; blocked within 2 cells.
        assert!(w.impassable()[w.index(5, 4)]);
        assert!(!w.impassable()[w.index(6, 4)]);
        assert!(w.blocked()[w.index(7, 4)] && !w.blocked()[w.index(8, 4)]);
        assert!(w.blocked()[w.index(6, 3)] && !w.blocked()[w.index(7, 2)]);
        assert_eq!(w.cell_of(5.4, 5.4), Some((5, 4)));
        assert_eq!(w.centre(5, 4), [5.0, 5.0]);
        assert!(w.point_impassable(5.2, 4.8) && w.point_impassable(-1.0, 0.0));
        assert_eq!(w.to_metres([5.0, 5.0]), [0.5, 0.5]);
        assert_eq!(w.region_names(1), vec!["goal".to_string()]);
    }

    #[test]
    fn given_layers_are_kept_and_blocked_covers_impassable() {
        let mut imp = vec![false; 12];
        imp[5] = true;
        let mut blocked = vec![false; 12];
        blocked[0] = true;
        let w = World::with_layers(4, 3, 0.05, [0.0; 2], imp, blocked, vec![]).unwrap();
        assert!(w.impassable()[5] && !w.impassable()[0]);
        // Not inflated: only the given cell and the impassable one are blocked.
        let blocked: Vec<usize> = (0..12).filter(|&i| w.blocked()[i]).collect();
        assert_eq!(blocked, vec![0, 5]);
        assert!(
            World::with_layers(
                4,
                3,
                0.05,
                [0.0; 2],
                vec![false; 12],
                vec![false; 11],
                vec![]
            )
            .is_err()
        );
    }

    #[test]
    fn bad_parameters_are_errors() {
        let r = |n: &str| Region {
            name: n.into(),
            shape: RegionShape::Cells(vec![]),
            impassable: false,
        };
        assert!(matches!(
            World::new(2, 2, 0.1, [0.0; 2], vec![false; 4], vec![r("a"), r("a")], 0.0),
            Err(WorldError::DuplicateRegion(n)) if n == "a"
        ));
        assert!(World::new(2, 2, 0.0, [0.0; 2], vec![false; 4], vec![], 0.0).is_err());
        assert!(World::new(2, 2, 0.1, [0.0; 2], vec![false; 3], vec![], 0.0).is_err());
        assert!(World::new(0, 2, 0.1, [0.0; 2], vec![], vec![], 0.0).is_err());
    }
}
