//! Occupancy grids: square cells of a fixed size in metres, each free, occupied or unknown.
//!
//! Cell `(col, row)` has its centre at room coordinates
//! `x = origin_x + col * resolution`, `y = origin_y + (height - 1 - row) * resolution`:
//! row 0 is the northern edge (largest `y`), so the grid reads like a picture of the room seen
//! from above with north up, exactly as its PNG export shows it.
//!
//! The JSON form (what the mapper writes and the planner reads):
//! ```json
//! {"width": 3, "height": 2, "resolution_m": 0.02, "origin_m": [0.0, 0.0],
//!  "rows": ["..#", "?.."]}
//! ```
//! with `.` free, `#` occupied and `?` unknown; `rows[0]` is row 0 (north).
//! The PNG form is 8-bit grey: 255 free, 0 occupied, 128 unknown (any other value is read as
//! occupied below 64, unknown below 192, free above).

use serde::{Deserialize, Serialize};
use std::path::Path;
use thiserror::Error;

/// The state of one cell.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Cell {
    /// Floor the car may drive on.
    Free,
    /// An obstacle, a wall or outside the room.
    Occupied,
    /// Never observed.
    Unknown,
}

impl Cell {
    /// The character of the JSON form.
    pub fn to_char(self) -> char {
        match self {
            Cell::Free => '.',
            Cell::Occupied => '#',
            Cell::Unknown => '?',
        }
    }

    /// The grey level of the PNG form.
    pub fn to_grey(self) -> u8 {
        match self {
            Cell::Free => 255,
            Cell::Occupied => 0,
            Cell::Unknown => 128,
        }
    }

    /// Reads a grey level of the PNG form.
    pub fn from_grey(g: u8) -> Self {
        match g {
            0..=63 => Cell::Occupied,
            64..=191 => Cell::Unknown,
            _ => Cell::Free,
        }
    }
}

/// Errors of reading or building an occupancy grid.
#[derive(Debug, Error)]
pub enum GridError {
    /// The JSON text is not a grid.
    #[error("occupancy grid JSON is malformed: {0}")]
    Json(#[from] serde_json::Error),
    /// A field has an unusable value.
    #[error("occupancy grid field `{field}` is invalid: {reason}")]
    Invalid {
        /// The field's name.
        field: &'static str,
        /// What is wrong with it.
        reason: String,
    },
    /// The PNG cannot be read or written.
    #[error("occupancy grid image: {0}")]
    Image(#[from] image::ImageError),
    /// A file cannot be read or written.
    #[error("occupancy grid file {path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The cause.
        source: std::io::Error,
    },
}

/// A rectangular occupancy grid.
#[derive(Debug, Clone, PartialEq)]
pub struct OccupancyGrid {
    width: usize,
    height: usize,
    resolution_m: f64,
    origin_m: [f64; 2],
    cells: Vec<Cell>,
}

/// The JSON form of [`OccupancyGrid`].
#[derive(Debug, Serialize, Deserialize)]
struct GridJson {
    width: usize,
    height: usize,
    resolution_m: f64,
    #[serde(default)]
    origin_m: [f64; 2],
    rows: Vec<String>,
}

/// The largest grid side accepted from outside, in cells (a 100 m room at 2 cm).
pub const MAX_GRID_SIDE: usize = 5000;

impl OccupancyGrid {
    /// A grid of `width` x `height` cells of `resolution_m` metres, all in state `fill`, whose
    /// cell `(0, height - 1)` is centred at `origin_m` (room metres).
    pub fn new(
        width: usize,
        height: usize,
        resolution_m: f64,
        origin_m: [f64; 2],
        fill: Cell,
    ) -> Result<Self, GridError> {
        check_size(width, height)?;
        if !(resolution_m.is_finite() && resolution_m > 0.0) {
            return Err(GridError::Invalid {
                field: "resolution_m",
                reason: format!("must be a positive number of metres, got {resolution_m}"),
            });
        }
        if !(origin_m[0].is_finite() && origin_m[1].is_finite()) {
            return Err(GridError::Invalid {
                field: "origin_m",
                reason: "must be finite".into(),
            });
        }
        Ok(Self {
            width,
            height,
            resolution_m,
            origin_m,
            cells: vec![fill; width * height],
        })
    }

    /// Width in cells.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Height in cells.
    pub fn height(&self) -> usize {
        self.height
    }

    /// Side of a cell, metres.
    pub fn resolution_m(&self) -> f64 {
        self.resolution_m
    }

    /// Room coordinates (metres) of the centre of the south-west cell `(0, height - 1)`.
    pub fn origin_m(&self) -> [f64; 2] {
        self.origin_m
    }

    /// All cells, row by row from row 0 (north).
    pub fn cells(&self) -> &[Cell] {
        &self.cells
    }

    /// The cell at `(col, row)`, or `None` outside the grid.
    pub fn get(&self, col: usize, row: usize) -> Option<Cell> {
        (col < self.width && row < self.height).then(|| self.cells[row * self.width + col])
    }

    /// Sets the cell at `(col, row)`; does nothing outside the grid.
    pub fn set(&mut self, col: usize, row: usize, cell: Cell) {
        if col < self.width && row < self.height {
            self.cells[row * self.width + col] = cell;
        }
    }

    /// Room coordinates (metres) of the centre of cell `(col, row)`.
    pub fn cell_centre(&self, col: usize, row: usize) -> [f64; 2] {
        [
            self.origin_m[0] + col as f64 * self.resolution_m,
            self.origin_m[1] + (self.height as f64 - 1.0 - row as f64) * self.resolution_m,
        ]
    }

    /// The cell containing room point `(x, y)` (metres), or `None` outside the grid.
    pub fn cell_at(&self, x: f64, y: f64) -> Option<(usize, usize)> {
        let col = ((x - self.origin_m[0]) / self.resolution_m + 0.5).floor();
        let row_from_south = ((y - self.origin_m[1]) / self.resolution_m + 0.5).floor();
        let row = self.height as f64 - 1.0 - row_from_south;
        if col < 0.0 || row < 0.0 || col >= self.width as f64 || row >= self.height as f64 {
            return None;
        }
        Some((col as usize, row as usize))
    }

    /// Counts of (free, occupied, unknown) cells.
    pub fn counts(&self) -> (usize, usize, usize) {
        self.cells.iter().fold((0, 0, 0), |(f, o, u), c| match c {
            Cell::Free => (f + 1, o, u),
            Cell::Occupied => (f, o + 1, u),
            Cell::Unknown => (f, o, u + 1),
        })
    }

    /// The JSON form (see the module documentation).
    pub fn to_json(&self) -> String {
        let rows = self
            .cells
            .chunks(self.width)
            .map(|r| r.iter().map(|c| c.to_char()).collect())
            .collect();
        let j = GridJson {
            width: self.width,
            height: self.height,
            resolution_m: self.resolution_m,
            origin_m: self.origin_m,
            rows,
        };
        serde_json::to_string(&j).expect("a grid always serialises")
    }

    /// Reads the JSON form; every inconsistency is an error naming the field.
    pub fn from_json(text: &str) -> Result<Self, GridError> {
        let j: GridJson = serde_json::from_str(text)?;
        // The rows' count is checked before the grid is allocated: the text pays for the cells.
        if j.rows.len() != j.height {
            return Err(GridError::Invalid {
                field: "rows",
                reason: format!("{} rows for a height of {}", j.rows.len(), j.height),
            });
        }
        if let Some((row, r)) = j.rows.iter().enumerate().find(|(_, r)| r.len() < j.width) {
            return Err(GridError::Invalid {
                field: "rows",
                reason: format!(
                    "row {row} has {} cells for a width of {}",
                    r.chars().count(),
                    j.width
                ),
            });
        }
        let mut g = Self::new(j.width, j.height, j.resolution_m, j.origin_m, Cell::Unknown)?;
        for (row, text) in j.rows.iter().enumerate() {
            let chars: Vec<char> = text.chars().collect();
            if chars.len() != j.width {
                return Err(GridError::Invalid {
                    field: "rows",
                    reason: format!(
                        "row {row} has {} cells for a width of {}",
                        chars.len(),
                        j.width
                    ),
                });
            }
            for (col, ch) in chars.into_iter().enumerate() {
                let cell = match ch {
                    '.' => Cell::Free,
                    '#' => Cell::Occupied,
                    '?' => Cell::Unknown,
                    other => {
                        return Err(GridError::Invalid {
                            field: "rows",
                            reason: format!(
                                "row {row} column {col}: unknown cell {other:?} (use . # ?)"
                            ),
                        });
                    }
                };
                g.set(col, row, cell);
            }
        }
        Ok(g)
    }

    /// The PNG form as an 8-bit grey image.
    pub fn to_image(&self) -> image::GrayImage {
        image::GrayImage::from_fn(self.width as u32, self.height as u32, |c, r| {
            image::Luma([self.cells[r as usize * self.width + c as usize].to_grey()])
        })
    }

    /// Reads the PNG form (an 8-bit grey image) with the given cell size and origin.
    pub fn from_image(
        img: &image::GrayImage,
        resolution_m: f64,
        origin_m: [f64; 2],
    ) -> Result<Self, GridError> {
        let mut g = Self::new(
            img.width() as usize,
            img.height() as usize,
            resolution_m,
            origin_m,
            Cell::Unknown,
        )?;
        for (c, r, p) in img.enumerate_pixels() {
            g.set(c as usize, r as usize, Cell::from_grey(p.0[0]));
        }
        Ok(g)
    }

    /// Writes the JSON form to a file (through a temporary file, so a failure never leaves a
    /// half-written map).
    pub fn save_json(&self, path: &Path) -> Result<(), GridError> {
        crate::dataset::write_atomically(path, self.to_json().as_bytes()).map_err(|source| {
            GridError::Io {
                path: path.display().to_string(),
                source,
            }
        })
    }

    /// Reads the JSON form from a file.
    pub fn load_json(path: &Path) -> Result<Self, GridError> {
        let text = std::fs::read_to_string(path).map_err(|source| GridError::Io {
            path: path.display().to_string(),
            source,
        })?;
        Self::from_json(&text)
    }
}

fn check_size(width: usize, height: usize) -> Result<(), GridError> {
    for (field, v) in [("width", width), ("height", height)] {
        if v == 0 || v > MAX_GRID_SIDE {
            return Err(GridError::Invalid {
                field,
                reason: format!("must be between 1 and {MAX_GRID_SIDE} cells, got {v}"),
            });
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> OccupancyGrid {
        let mut g = OccupancyGrid::new(3, 2, 0.02, [1.0, 2.0], Cell::Free).unwrap();
        g.set(2, 0, Cell::Occupied);
        g.set(0, 1, Cell::Unknown);
        g
    }

    #[test]
    fn json_form_is_the_documented_one_and_round_trips() {
        let g = sample();
        let text = g.to_json();
        assert!(text.contains(r#""rows":["..#","?.."]"#), "{text}");
        assert_eq!(OccupancyGrid::from_json(&text).unwrap(), g);
    }

    #[test]
    fn png_form_round_trips() {
        let g = sample();
        let img = g.to_image();
        assert_eq!(img.get_pixel(2, 0).0[0], 0);
        assert_eq!(img.get_pixel(0, 1).0[0], 128);
        assert_eq!(
            OccupancyGrid::from_image(&img, 0.02, [1.0, 2.0]).unwrap(),
            g
        );
    }

    #[test]
    fn row_zero_is_north() {
        let g = sample();
        // Cell (0, 1) is the south-west cell, at the origin; row 0 lies one cell further north.
        assert_eq!(g.cell_centre(0, 1), [1.0, 2.0]);
        let [x, y] = g.cell_centre(2, 0);
        assert!((x - 1.04).abs() < 1e-12 && (y - 2.02).abs() < 1e-12);
        assert_eq!(g.cell_at(1.04, 2.02), Some((2, 0)));
        assert_eq!(g.cell_at(1.0 - 0.011, 2.0), None);
    }

    #[test]
    fn malformed_json_names_the_field() {
        let bad_row = r#"{"width":2,"height":1,"resolution_m":0.1,"rows":["..."]}"#;
        let e = OccupancyGrid::from_json(bad_row).unwrap_err().to_string();
        assert!(e.contains("`rows`") && e.contains("width of 2"), "{e}");
        let bad_res = r#"{"width":2,"height":1,"resolution_m":-1,"rows":[".."]}"#;
        let e = OccupancyGrid::from_json(bad_res).unwrap_err().to_string();
        assert!(e.contains("resolution_m"), "{e}");
        let bad_char = r#"{"width":2,"height":1,"resolution_m":0.1,"rows":[".x"]}"#;
        assert!(
            OccupancyGrid::from_json(bad_char)
                .unwrap_err()
                .to_string()
                .contains("'x'")
        );
        // A size the rows do not pay for is refused before the grid is allocated.
        let huge = r#"{"width":100000,"height":100000,"resolution_m":0.1,"rows":[]}"#;
        assert!(
            OccupancyGrid::from_json(huge)
                .unwrap_err()
                .to_string()
                .contains("0 rows for a height of 100000")
        );
        let short = r#"{"width":100000,"height":1,"resolution_m":0.1,"rows":["..."]}"#;
        assert!(
            OccupancyGrid::from_json(short)
                .unwrap_err()
                .to_string()
                .contains("row 0 has 3 cells for a width of 100000")
        );
    }

    #[test]
    fn counts_add_up() {
        assert_eq!(sample().counts(), (4, 1, 1));
    }
}
