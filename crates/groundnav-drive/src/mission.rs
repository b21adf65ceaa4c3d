//! The drive's mission: where the car starts and where the regions `s`, `g1`, `g2`, `g3` of the
//! formula lie, placed deterministically from the room's seed on free floor that the car can
//! reach from its start.

use super::world::World;
use groundnav_protocol::Rect;
use groundnav_sim::rng::Rng;
use std::collections::BTreeMap;

/// The report's mission: visit `s` again and again, each goal once, never an obstacle.
pub const REPORT_FORMULA: &str = "[]<>s && <>g1 && <>g2 && <>g3 && []!obs";

/// Region names a formula may use (besides `obs`, the server's occupied cells).
pub const REGION_NAMES: [&str; 4] = ["s", "g1", "g2", "g3"];

/// Side of each mission square, metres.
pub const REGION_SIDE_M: f64 = 0.36;

/// Where the car starts and the named squares of the mission.
#[derive(Debug, Clone, PartialEq)]
pub struct MissionLayout {
    /// Start pose: x, y (metres), heading (radians), in room coordinates (= the odometry frame).
    pub start: [f64; 3],
    /// The squares `s` (centred on the start), `g1`, `g2`, `g3`, metres.
    pub regions: BTreeMap<String, Rect>,
    /// Smallest distance between two region centres, metres.
    pub min_spacing_m: f64,
}

/// Why no mission could be placed.
#[derive(Debug, thiserror::Error)]
pub enum MissionError {
    /// The room has no spot with room for the car.
    #[error("room {0}: no free spot with {1:.2} m of clearance for the car")]
    NoStart(u64, f64),
    /// Fewer reachable free spots than goals.
    #[error("room {0}: cannot place three goals on reachable free floor")]
    NoGoals(u64),
    /// The formula names something other than s, g1, g2, g3 and obs.
    #[error("the formula uses `{0}`: only s, g1, g2, g3 and obs are defined in a simulated room")]
    UnknownProposition(String),
}

/// A square of side [`REGION_SIDE_M`] centred at `(x, y)`.
fn square(x: f64, y: f64) -> Rect {
    let h = REGION_SIDE_M / 2.0;
    Rect {
        min_x_m: x - h,
        min_y_m: y - h,
        max_x_m: x + h,
        max_y_m: y + h,
    }
}

/// Places the start and the goals of room `world` (same seed, same layout).
///
/// The start has at least `start_clearance_m` of free floor around it and faces the longest
/// free run; the goals lie on cells reachable from the start with `drive_clearance_m` (the
/// car's radius plus a margin), each centre at least `goal_clearance_m` from any obstacle, and
/// as far apart as the room allows: at least 1 m when possible, relaxed in steps otherwise.
pub fn place(
    world: &World,
    start_clearance_m: f64,
    drive_clearance_m: f64,
    goal_clearance_m: f64,
) -> Result<MissionLayout, MissionError> {
    let mut rng = Rng::derive(world.seed, 0x000D_217E);
    let (w, h) = (world.truth.width(), world.truth.height());
    // The start: the most open of a few random clear spots, facing its longest free run.
    let mut best: Option<(f64, [f64; 3])> = None;
    for _ in 0..600 {
        let c = rng.below(w as usize) as u32;
        let r = rng.below(h as usize) as u32;
        let [x, y] = world.cell_centre(c, r);
        let clear = world.clearance_at(x, y);
        if clear < start_clearance_m {
            continue;
        }
        let (yaw, run) = longest_run(world, x, y, 2.0);
        let score = run + 0.5 * clear.min(1.0);
        if best.is_none_or(|(s, _)| score > s) {
            best = Some((score, [x, y, yaw]));
        }
    }
    let Some((_, start)) = best else {
        return Err(MissionError::NoStart(world.seed, start_clearance_m));
    };
    let reach = world.reachable(start[0], start[1], drive_clearance_m);
    let mut candidates: Vec<[f64; 2]> = Vec::new();
    // Every 3rd cell (6 cm) is plenty of candidates.
    for r in (0..h).step_by(3) {
        for c in (0..w).step_by(3) {
            let i = (r * w + c) as usize;
            if reach[i] && world.clearance_of_index(i) >= goal_clearance_m {
                candidates.push(world.cell_centre(c, r));
            }
        }
    }
    if candidates.len() < 3 {
        return Err(MissionError::NoGoals(world.seed));
    }
    for spacing in [1.2, 1.0, 0.8, 0.6, 0.45] {
        let mut chosen: Vec<[f64; 2]> = vec![[start[0], start[1]]];
        let mut pool = candidates.clone();
        for _ in 0..3 {
            pool.retain(|p| {
                chosen
                    .iter()
                    .all(|q| (p[0] - q[0]).hypot(p[1] - q[1]) >= spacing)
            });
            if pool.is_empty() {
                break;
            }
            let pick = pool[rng.below(pool.len())];
            chosen.push(pick);
        }
        if chosen.len() == 4 {
            let mut regions = BTreeMap::new();
            for (name, p) in REGION_NAMES.iter().zip(&chosen) {
                regions.insert((*name).to_string(), square(p[0], p[1]));
            }
            return Ok(MissionLayout {
                start,
                regions,
                min_spacing_m: spacing,
            });
        }
    }
    Err(MissionError::NoGoals(world.seed))
}

/// The heading (of 32) with the longest free run from `(x, y)`, and that run, metres (capped at
/// `max_m`; "free" keeps 0.15 m from obstacles).
fn longest_run(world: &World, x: f64, y: f64, max_m: f64) -> (f64, f64) {
    let mut best = (0.0, 0.0);
    for k in 0..32 {
        let yaw = -std::f64::consts::PI + k as f64 * std::f64::consts::TAU / 32.0;
        let mut d = 0.0;
        while d < max_m {
            let (px, py) = (x + d * yaw.cos(), y + d * yaw.sin());
            if world.clearance_at(px, py) < 0.15 {
                break;
            }
            d += 0.02;
        }
        if d > best.1 {
            best = (yaw, d);
        }
    }
    best
}

/// The region names a formula uses, checked against [`REGION_NAMES`] and `obs`; in the order
/// of [`REGION_NAMES`].
pub fn formula_regions(formula: &str) -> Result<Vec<String>, MissionError> {
    let mut used = Vec::new();
    let mut word = String::new();
    let flush = |word: &mut String, used: &mut Vec<String>| -> Result<(), MissionError> {
        if word.is_empty() {
            return Ok(());
        }
        let w = std::mem::take(word);
        match w.as_str() {
            "obs" | "true" | "false" | "U" | "R" | "X" | "F" | "G" | "W" => Ok(()),
            name if REGION_NAMES.contains(&name) => {
                if !used.iter().any(|u| u == name) {
                    used.push(name.to_string());
                }
                Ok(())
            }
            other => Err(MissionError::UnknownProposition(other.to_string())),
        }
    };
    for ch in formula.chars() {
        if ch.is_ascii_alphanumeric() || ch == '_' {
            word.push(ch);
        } else {
            flush(&mut word, &mut used)?;
        }
    }
    flush(&mut word, &mut used)?;
    used.sort_by_key(|n| REGION_NAMES.iter().position(|r| r == n));
    Ok(used)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_report_formula_uses_the_four_regions() {
        assert_eq!(
            formula_regions(REPORT_FORMULA).unwrap(),
            vec!["s", "g1", "g2", "g3"]
        );
        assert_eq!(formula_regions("<>g2 && []!obs").unwrap(), vec!["g2"]);
        assert!(matches!(
            formula_regions("<>kitchen"),
            Err(MissionError::UnknownProposition(p)) if p == "kitchen"
        ));
    }

    #[test]
    fn goals_are_reachable_clear_and_apart() {
        let world = World::new(3);
        let m = place(&world, 0.3, 0.15, 0.3).unwrap();
        assert_eq!(m.regions.len(), 4);
        let reach = world.reachable(m.start[0], m.start[1], 0.15);
        let centres: Vec<[f64; 2]> = m
            .regions
            .values()
            .map(|r| [(r.min_x_m + r.max_x_m) / 2.0, (r.min_y_m + r.max_y_m) / 2.0])
            .collect();
        for (i, c) in centres.iter().enumerate() {
            assert!(world.clearance_at(c[0], c[1]) >= 0.3 - 0.03);
            let (col, row) = world.cell_of(c[0], c[1]).unwrap();
            assert!(reach[(row * world.truth.width() + col) as usize]);
            for d in &centres[i + 1..] {
                assert!((c[0] - d[0]).hypot(c[1] - d[1]) >= m.min_spacing_m - 1e-9);
            }
        }
        assert_eq!(place(&world, 0.3, 0.15, 0.3).unwrap(), m, "deterministic");
    }
}
