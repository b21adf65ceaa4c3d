//! The drive's summary: goals, collisions, frames, latencies, how well the server's map agrees
//! with the true map.

use super::link::{EndedBy, Record};
use super::world::World;
use groundnav_core::grid::{Cell, OccupancyGrid};
use groundnav_protocol::Rect;
use serde::Serialize;
use std::collections::BTreeMap;

/// Percentiles of a set of latencies, milliseconds.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Latency {
    /// Median, ms.
    pub p50_ms: f64,
    /// 95th percentile, ms.
    pub p95_ms: f64,
    /// Largest, ms.
    pub max_ms: f64,
    /// How many.
    pub count: usize,
}

impl Latency {
    /// Of `values` (ms); `None` when empty.
    pub fn of(values: &[f64]) -> Option<Self> {
        if values.is_empty() {
            return None;
        }
        let mut v = values.to_vec();
        v.sort_by(f64::total_cmp);
        let at = |q: f64| v[((v.len() - 1) as f64 * q).round() as usize];
        Some(Latency {
            p50_ms: at(0.5),
            p95_ms: at(0.95),
            max_ms: v[v.len() - 1],
            count: v.len(),
        })
    }
}

/// What `summary.json` holds.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Summary {
    /// Room seed.
    pub room: u64,
    /// The mission formula.
    pub formula: String,
    /// Regions of the formula (s, g1, ...) the mission must visit.
    pub goals_total: usize,
    /// Regions of the formula the server reported reached.
    pub goals_reached: usize,
    /// Their names, in the order the server first reported them.
    pub goals_reached_names: Vec<String>,
    /// Regions the car's true position entered, in the order of first entry (the start
    /// region `s` counts only when re-entered after leaving it).
    pub regions_entered: Vec<String>,
    /// The server said the mission is done.
    pub mission_done: bool,
    /// Collision events (the footprint entering contact with an obstacle of the true map).
    pub collisions: usize,
    /// Frames sent to the server.
    pub frames: u64,
    /// Simulated time driven, seconds.
    pub sim_time_s: f64,
    /// Distance driven (true), metres.
    pub distance_m: f64,
    /// Frame handed to the session to command applied, measured by the client, ms.
    pub latency: Option<Latency>,
    /// The server's own processing time per frame, ms.
    pub server_time: Option<Latency>,
    /// IoU of free cells between the server's map and the true map, over the cells the
    /// server observed (`None` without a map from the server).
    pub map_iou_free: Option<f64>,
    /// Cells of the server's map compared (observed cells inside the true map).
    pub map_cells_compared: usize,
    /// Why the drive ended: `done`, `max_frames`, `stuck`, or an error.
    pub ended_by: String,
    /// Distance between the true and the odometry position at the end, metres.
    pub odometry_error_m: f64,
    /// Stops by cause (`server:done`, `watchdog`, `link_down`, ...).
    pub stops: BTreeMap<String, usize>,
    /// Frames driven without an answer (the server was gone).
    pub frames_without_answer: usize,
    /// What pose the car sent (`--odometry`).
    pub odometry: String,
    /// The server's pose error against the truth, per metre driven (`None` without an
    /// answered frame).
    pub pose_error: Option<crate::pose_error::PoseError>,
}

/// Whether `(x, y)` lies in `r` grown by `margin_m` on every side.
pub fn rect_contains(r: &Rect, x: f64, y: f64, margin_m: f64) -> bool {
    x >= r.min_x_m - margin_m
        && x <= r.max_x_m + margin_m
        && y >= r.min_y_m - margin_m
        && y <= r.max_y_m + margin_m
}

/// Regions the true path entered, in order of first entry; `s` (where the car starts) only
/// once the car has left it and come back.
pub fn regions_entered(record: &Record, regions: &BTreeMap<String, Rect>) -> Vec<String> {
    let mut out: Vec<String> = Vec::new();
    let mut left_start = false;
    for p in &record.path {
        for (name, r) in regions {
            let inside = rect_contains(r, p.x_m, p.y_m, 0.0);
            if name == "s" {
                if !inside {
                    left_start = true;
                    continue;
                }
                if !left_start {
                    continue;
                }
            }
            if inside && !out.iter().any(|n| n == name) {
                out.push(name.clone());
            }
        }
    }
    out
}

/// IoU of free cells of `built` against the true map over `built`'s observed cells (the
/// truth of a built cell is the true cell at its centre); and the number of cells compared.
pub fn map_iou_free(built: &OccupancyGrid, world: &World) -> (Option<f64>, usize) {
    let (mut both, mut either, mut compared) = (0usize, 0usize, 0usize);
    for row in 0..built.height() {
        for col in 0..built.width() {
            let Some(cell) = built.get(col, row) else {
                continue;
            };
            if cell == Cell::Unknown {
                continue;
            }
            let [x, y] = built.cell_centre(col, row);
            let Some((c, r)) = world.cell_of(x, y) else {
                continue;
            };
            compared += 1;
            let b = cell == Cell::Free;
            let t = world.is_free_cell(c, r);
            if b && t {
                both += 1;
            }
            if b || t {
                either += 1;
            }
        }
    }
    let iou = (either > 0).then(|| both as f64 / either as f64);
    (iou, compared)
}

/// Builds the summary of a finished drive.
#[allow(clippy::too_many_arguments)]
pub fn summarise(
    record: &Record,
    world: &World,
    formula: &str,
    goal_names: &[String],
    regions: &BTreeMap<String, Rect>,
    built: Option<&OccupancyGrid>,
    frames_sent: u64,
    error: Option<&str>,
    odometry: crate::odometry::OdometryMode,
) -> Summary {
    let mut reached: Vec<String> = Vec::new();
    for c in &record.commands {
        for g in &c.goals_reached {
            if goal_names.contains(g) && !reached.contains(g) {
                reached.push(g.clone());
            }
        }
    }
    let latencies: Vec<f64> = record
        .commands
        .iter()
        .filter_map(|c| c.latency_ms)
        .collect();
    let server: Vec<f64> = record.commands.iter().map(|c| c.server_ms).collect();
    let mut stops = BTreeMap::new();
    for e in record.events.iter().filter(|e| e.kind == "stop") {
        *stops.entry(e.reason.clone()).or_insert(0) += 1;
    }
    let distance_m = record
        .path
        .windows(2)
        .map(|w| (w[1].x_m - w[0].x_m).hypot(w[1].y_m - w[0].y_m))
        .sum();
    let odometry_error_m = record.steps.last().map_or(0.0, |s| {
        (s.truth[0] - s.odometry[0]).hypot(s.truth[1] - s.odometry[1])
    });
    let (map_iou_free, map_cells_compared) = match built {
        Some(b) => map_iou_free(b, world),
        None => (None, 0),
    };
    let ended_by = match (error, record.ended_by) {
        (Some(e), _) => format!("error: {e}"),
        (None, Some(EndedBy::Done)) => "done".into(),
        (None, Some(EndedBy::MaxFrames)) => "max_frames".into(),
        (None, Some(EndedBy::Stuck)) => "stuck".into(),
        (None, None) => "unknown".into(),
    };
    Summary {
        room: world.seed,
        formula: formula.to_string(),
        goals_total: goal_names.len(),
        goals_reached: reached.len(),
        goals_reached_names: reached,
        regions_entered: regions_entered(record, regions),
        mission_done: record.done,
        collisions: record.collisions.len(),
        frames: frames_sent,
        sim_time_s: record.steps.last().map_or(0.0, |s| s.t_s),
        distance_m,
        latency: Latency::of(&latencies),
        server_time: Latency::of(&server),
        map_iou_free,
        map_cells_compared,
        ended_by,
        odometry_error_m,
        stops,
        frames_without_answer: record
            .steps
            .iter()
            .filter(|s| s.decided_by == "no_answer")
            .count(),
        odometry: odometry.to_string(),
        pose_error: crate::pose_error::pose_error(record),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentiles_of_known_values() {
        let v: Vec<f64> = (1..=100).map(f64::from).collect();
        let l = Latency::of(&v).unwrap();
        assert_eq!(
            (l.p50_ms, l.p95_ms, l.max_ms, l.count),
            (51.0, 95.0, 100.0, 100)
        );
        assert!(Latency::of(&[]).is_none());
    }

    #[test]
    fn a_rect_grows_by_its_margin() {
        let r = Rect {
            min_x_m: 0.0,
            min_y_m: 0.0,
            max_x_m: 1.0,
            max_y_m: 1.0,
        };
        assert!(rect_contains(&r, 1.0, 0.5, 0.0));
        assert!(!rect_contains(&r, 1.05, 0.5, 0.0));
        assert!(rect_contains(&r, 1.05, 0.5, 0.1));
    }
}
