//! The evidence rule of the occupancy map ([`crate::mapping::LogOddsMap`]): how much one
//! frame's sighting of a cell moves its log-odds, and how fast what is no longer seen fades.
//!
//! Each frame, first every cell decays towards unknown (0):
//! `l ← (1 − decay_per_frame) · l`; then every cell the frame saw moves by
//! `w(r) · log_odds_occupied` (seen occupied) or `w(r) · log_odds_free` (seen free, on a
//! column's free run), bounded to `[log_odds_min, log_odds_max]`. `r` is the distance from
//! the camera of the nearest sample of the frame in that cell, and the range weight `w(r)` is 1
//! within `full_weight_within_m` and falls linearly to `far_weight` at `max_range_m`
//! (one image row spans range² / (fy · camera height) on the floor, so a far sighting is a
//! coarse one). A cell is occupied above `decision_threshold`, free below its negative.
//!
//! With the session's settings (5 cm cells, +0.85 / −0.4, bounds −2 / 3.5, threshold 0.35,
//! decay 0.005, far weight 0.4 at 1.5 m, full weight within 0.6 m): an obstacle seen once at
//! 1.5 m is not yet occupied (0.34), seen twice it is; a phantom at the upper bound seen free
//! from near is cleared (no longer occupied) after 8 frames ([`frames_until_below`]); a cell
//! no frame sees any more falls from the upper bound to unknown in 460 frames (115 s at 4
//! frames per second).

use crate::mapping::MapParams;

/// The weight of a sighting `range_m` metres from the camera: 1 within
/// `p.full_weight_within_m`, falling linearly to `p.far_weight` at `p.max_range_m`, and
/// `p.far_weight` beyond.
pub fn range_weight(p: &MapParams, range_m: f64) -> f32 {
    let near = p.full_weight_within_m;
    let far = p.max_range_m;
    if range_m <= near || far <= near {
        return 1.0;
    }
    let t = ((range_m - near) / (far - near)).min(1.0) as f32;
    1.0 - t * (1.0 - p.far_weight)
}

/// A cell's log-odds `l` after one frame's decay towards unknown.
pub fn decayed(p: &MapParams, l: f32) -> f32 {
    (1.0 - p.decay_per_frame) * l
}

/// A cell's log-odds `l` after one sighting (occupied when `hit`, free otherwise) of weight
/// `weight`, bounded.
pub fn updated(p: &MapParams, l: f32, hit: bool, weight: f32) -> f32 {
    let step = if hit {
        p.log_odds_occupied
    } else {
        p.log_odds_free
    };
    (l + weight * step).clamp(p.log_odds_min, p.log_odds_max)
}

/// How many frames of the update `l ← (1 − decay) · l + step` (bounded) take a cell from
/// log-odds `from` to at most `below`, or `None` if it never gets there (within 100 000
/// frames). `step` is the weighted increment of one frame (0 for a cell no frame sees).
pub fn frames_until_below(p: &MapParams, from: f32, step: f32, below: f32) -> Option<u32> {
    let mut l = from;
    for n in 0..100_000 {
        if l <= below {
            return Some(n);
        }
        l = (decayed(p, l) + step).clamp(p.log_odds_min, p.log_odds_max);
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    fn session_like() -> MapParams {
        MapParams {
            resolution_m: 0.05,
            max_range_m: 1.5,
            obstacle_range_m: 1.5,
            full_weight_within_m: 0.6,
            far_weight: 0.4,
            decay_per_frame: 0.005,
            ..MapParams::default()
        }
    }

    #[test]
    fn the_weight_is_one_near_and_the_far_weight_at_the_maximum_range() {
        let p = session_like();
        assert_eq!(range_weight(&p, 0.2), 1.0);
        assert_eq!(range_weight(&p, 0.6), 1.0);
        assert!((range_weight(&p, 1.05) - 0.7).abs() < 1e-6);
        assert!((range_weight(&p, 1.5) - 0.4).abs() < 1e-6);
        assert!((range_weight(&p, 3.0) - 0.4).abs() < 1e-6);
    }

    #[test]
    fn the_documented_figures_hold() {
        let p = session_like();
        let t = p.decision_threshold;
        // Seen once at 1.5 m: 0.34, not occupied; twice: occupied.
        let once = updated(&p, 0.0, true, range_weight(&p, 1.5));
        assert!(once <= t, "{once}");
        let twice = updated(&p, decayed(&p, once), true, range_weight(&p, 1.5));
        assert!(twice > t, "{twice}");
        // A phantom at the bound seen free from near: 8 frames to leave "occupied".
        let n = frames_until_below(&p, p.log_odds_max, p.log_odds_free, t);
        assert_eq!(n, Some(8));
        // Not seen at all: 460 frames from the bound to unknown (3.5 · 0.995^n ≤ 0.35).
        let fade = frames_until_below(&p, p.log_odds_max, 0.0, t).unwrap();
        let closed = ((t / p.log_odds_max).ln() / (1.0 - p.decay_per_frame).ln()).ceil();
        assert_eq!(fade as f32, closed);
        assert_eq!(fade, 460);
    }

    #[test]
    fn a_cell_hit_every_frame_stays_at_the_bound_under_decay() {
        let p = session_like();
        let mut l = 0.0;
        for _ in 0..2000 {
            l = updated(&p, decayed(&p, l), true, 1.0);
        }
        assert_eq!(l, p.log_odds_max);
        // Even at the far weight the increment outweighs the decay at the bound.
        let mut l = 0.0;
        for _ in 0..2000 {
            l = updated(&p, decayed(&p, l), true, p.far_weight);
        }
        assert_eq!(l, p.log_odds_max);
    }
}
