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
//! `MapParams::default()` has no weighting and no decay (and neither has the navigation
//! session by default). With 5 cm cells, +0.85 / −0.4, bounds −2 / 3.5, threshold 0.35,
//! decay 0.005, far weight 0.4 at 1.5 m and full weight within 0.6 m (the session's
//! `--map-decay-per-frame 0.005 --map-far-weight 0.4`): an obstacle seen once at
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
