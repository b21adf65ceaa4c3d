//! Occupancy grids in ROS's conventions, for tools that read ROS maps.
//!
//! - [`occupancy_data`]: the cells as `nav_msgs/OccupancyGrid` holds them: row-major from the
//!   south-west corner (row 0 at the bottom, the smallest `y`), `-1` unknown, `0` free, `100`
//!   occupied; [`corner_origin`] is the grid's `info.origin`, the south-west *corner* of cell
//!   `(0, 0)` (a [`OccupancyGrid`]'s own origin is that cell's centre, half a cell inside).
//! - [`write_map_server`]: the map as ROS `map_server` loads it (`map_saver`'s output): a YAML
//!   file (`image`, `resolution`, `origin`, `negate`, `occupied_thresh`, `free_thresh`,
//!   `mode: trinary`) beside a binary PGM, north row first, free [`PGM_FREE`], occupied
//!   [`PGM_OCCUPIED`], unknown [`PGM_UNKNOWN`]. With `negate: 0` map_server reads a grey level
//!   `g` as occupancy `p = (255 - g) / 255`: occupied above [`OCCUPIED_THRESH`], free below
//!   [`FREE_THRESH`], unknown between, so the three levels come back as the three states.
//!
//! Coordinates stay those of the grid (the odometry frame of the car, metres, REP 103: x
//! forward from the start, y to its left); the map frame of ROS is that frame.

use crate::grid::{Cell, GridError, OccupancyGrid};
use std::path::{Path, PathBuf};

/// `nav_msgs/OccupancyGrid` value of an unknown cell.
pub const ROS_UNKNOWN: i8 = -1;
/// `nav_msgs/OccupancyGrid` value of a free cell.
pub const ROS_FREE: i8 = 0;
/// `nav_msgs/OccupancyGrid` value of an occupied cell.
pub const ROS_OCCUPIED: i8 = 100;

/// PGM grey level of a free cell (map_saver's).
pub const PGM_FREE: u8 = 254;
/// PGM grey level of an occupied cell.
pub const PGM_OCCUPIED: u8 = 0;
/// PGM grey level of an unknown cell.
pub const PGM_UNKNOWN: u8 = 205;
/// Occupancy above which map_server reads a cell as occupied (map_saver's 0.65).
pub const OCCUPIED_THRESH: f64 = 0.65;
/// Occupancy below which map_server reads a cell as free (map_saver's 0.196: 205 reads as
/// `50 / 255 = 0.19608`, just above it, so unknown).
pub const FREE_THRESH: f64 = 0.196;

/// The `nav_msgs/OccupancyGrid` value of a cell.
pub fn ros_value(cell: Cell) -> i8 {
    match cell {
        Cell::Free => ROS_FREE,
        Cell::Occupied => ROS_OCCUPIED,
        Cell::Unknown => ROS_UNKNOWN,
    }
}

/// The PGM grey level of a cell in trinary mode.
pub fn pgm_value(cell: Cell) -> u8 {
    match cell {
        Cell::Free => PGM_FREE,
        Cell::Occupied => PGM_OCCUPIED,
        Cell::Unknown => PGM_UNKNOWN,
    }
}

/// The cells in `nav_msgs/OccupancyGrid` order: `width * height` values, row 0 the southern
/// edge, each row west to east.
pub fn occupancy_data(grid: &OccupancyGrid) -> Vec<i8> {
    let w = grid.width();
    grid.cells()
        .chunks(w)
        .rev()
        .flat_map(|row| row.iter().map(|&c| ros_value(c)))
        .collect()
}

/// Room coordinates (metres) of the south-west corner of the grid: `info.origin` of a
/// `nav_msgs/OccupancyGrid` and `origin` of a map_server YAML (with yaw 0).
pub fn corner_origin(grid: &OccupancyGrid) -> [f64; 2] {
    let [x, y] = grid.origin_m();
    let half = grid.resolution_m() / 2.0;
    [x - half, y - half]
}

/// The binary PGM (`P5`, 8-bit) of the grid in trinary levels, north row first as map_server
/// expects (it flips the image so that the last row becomes row 0).
pub fn pgm_bytes(grid: &OccupancyGrid) -> Vec<u8> {
    let header = format!(
        "P5\n# CREATOR: groundnav {:.3} m/pix\n{} {}\n255\n",
        grid.resolution_m(),
        grid.width(),
        grid.height()
    );
    let mut out = Vec::with_capacity(header.len() + grid.cells().len());
    out.extend_from_slice(header.as_bytes());
    out.extend(grid.cells().iter().map(|&c| pgm_value(c)));
    out
}

/// The map_server YAML of the grid whose PGM is the file `image` (a path relative to the
/// YAML's folder, as map_server resolves it).
pub fn map_yaml(grid: &OccupancyGrid, image: &str) -> String {
    let [x, y] = corner_origin(grid);
    format!(
        "image: {image}\nmode: trinary\nresolution: {}\norigin: [{x}, {y}, 0.0]\nnegate: 0\noccupied_thresh: {OCCUPIED_THRESH}\nfree_thresh: {FREE_THRESH}\n",
        grid.resolution_m()
    )
}

/// Writes the map_server pair: `yaml` and, beside it, the PGM of the same stem
/// (`map.yaml` → `map.pgm`). Returns the PGM's path.
pub fn write_map_server(grid: &OccupancyGrid, yaml: &Path) -> Result<PathBuf, GridError> {
    let pgm = yaml.with_extension("pgm");
    let name = pgm
        .file_name()
        .and_then(|n| n.to_str())
        .ok_or_else(|| GridError::Invalid {
            field: "path",
            reason: format!("{} has no usable file name", yaml.display()),
        })?
        .to_string();
    let io = |path: &Path| {
        let path = path.display().to_string();
        move |source| GridError::Io { path, source }
    };
    std::fs::write(&pgm, pgm_bytes(grid)).map_err(io(&pgm))?;
    std::fs::write(yaml, map_yaml(grid, &name)).map_err(io(yaml))?;
    Ok(pgm)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// 3 x 2 cells of 0.1 m, centre of the south-west cell at (1, 2): north row `. # ?`,
    /// south row `# . .`.
    fn grid() -> OccupancyGrid {
        let text = r##"{"width":3,"height":2,"resolution_m":0.1,"origin_m":[1.0,2.0],"rows":[".#?","#.."]}"##;
        OccupancyGrid::from_json(text).unwrap()
    }

    #[test]
    fn occupancy_data_starts_at_the_south_row() {
        assert_eq!(occupancy_data(&grid()), vec![100, 0, 0, 0, 100, -1]);
    }

    #[test]
    fn the_origin_is_the_south_west_corner() {
        let [x, y] = corner_origin(&grid());
        assert!(
            (x - 0.95).abs() < 1e-12 && (y - 1.95).abs() < 1e-12,
            "{x} {y}"
        );
    }

    #[test]
    fn the_pgm_is_north_first_in_trinary_levels() {
        let bytes = pgm_bytes(&grid());
        let text = String::from_utf8_lossy(&bytes);
        assert!(text.starts_with("P5\n"));
        assert!(text.contains("\n3 2\n255\n"));
        assert_eq!(&bytes[bytes.len() - 6..], &[254, 0, 205, 0, 254, 254]);
    }

    #[test]
    fn map_server_reads_the_levels_back_as_the_states() {
        // map_server's trinary rule with negate 0.
        let read = |g: u8| {
            let p = (255.0 - g as f64) / 255.0;
            if p > OCCUPIED_THRESH {
                Cell::Occupied
            } else if p < FREE_THRESH {
                Cell::Free
            } else {
                Cell::Unknown
            }
        };
        for c in [Cell::Free, Cell::Occupied, Cell::Unknown] {
            assert_eq!(read(pgm_value(c)), c);
        }
    }

    #[test]
    fn the_yaml_names_the_pgm_and_every_field() {
        let y = map_yaml(&grid(), "map.pgm");
        for line in [
            "image: map.pgm",
            "mode: trinary",
            "resolution: 0.1",
            "negate: 0",
            "occupied_thresh: 0.65",
            "free_thresh: 0.196",
        ] {
            assert!(y.lines().any(|l| l == line), "{line} missing from\n{y}");
        }
        assert!(y.contains("origin: [0.95"), "{y}");
    }
}
