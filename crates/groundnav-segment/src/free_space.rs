//! The free space ahead, measured on real frames: the free-space score of an image, the
//! free-row miss of a labelled frame, and how well the score separates blocked from free
//! (AUC, accuracy at a threshold).
//!
//! Both measures read the per-column free-space rows of [`free_space_rows`] — the same
//! function `/v1/segment` uses for its `free_space_rows` — over the **central half of the
//! columns** ([`central_columns`]): columns `width / 4 .. width - width / 4` (integer
//! division), so 56..168 of a 224-pixel-wide frame.
//!
//! - **Free-space score** ([`free_space_score`]): the median of the free-space rows over the
//!   central half, divided by the image height. 0 means floor from the bottom of the image up
//!   to its top in the middle; 1 means no floor at the bottom of the middle columns. Bigger
//!   means the obstacle ahead is nearer. The median of an even count is the mean of the two
//!   middle values.
//! - **Free-row miss** ([`free_row_miss`]): over the central half of the columns, the share
//!   whose free-space row differs between the mask and the labels by more than
//!   [`FREE_ROW_TOLERANCE`] (10 %) of the image height. In the labels, pixels marked
//!   *ignore* count as floor (so an uncertain strip never ends the labels' floor run).
//!
//! A frame is called **blocked** when its score is above [`BLOCKED_SCORE_THRESHOLD`].

use crate::pipeline::free_space_rows;
use std::ops::Range;

/// How far (share of the image height) the mask's free-space row may differ from the
/// labels' before the column counts as a miss: 0.1.
pub const FREE_ROW_TOLERANCE: f64 = 0.1;

/// The free-space score above which a frame is called blocked: 0.42 (the floor run of the
/// median central column reaches less than 58 % of the way up the image).
///
/// Chosen from data: on part A of `real-robot-dev/free-blocked` (the frames at even positions
/// of each class's name-sorted list, 261 of 521) the accuracy-maximising cut of
/// [`best_threshold`] was 0.4208 (accuracy 0.648 there), rounded to 0.42; part B (the odd
/// positions) is the one to report it on: accuracy 0.650 (`groundnav eval-ahead`,
/// `docs/experiments/2026-12-25-real-robot-dev.md`). A JetBot's frames (about 10 cm high,
/// 160-degree lens); other cameras and mounts will want their own.
pub const BLOCKED_SCORE_THRESHOLD: f64 = 0.42;

/// The central half of `width` columns: `width / 4 .. width - width / 4` (integer division;
/// empty only when `width` is 0).
pub fn central_columns(width: usize) -> Range<usize> {
    width / 4..width - width / 4
}

/// The median of `values` (the mean of the two middle ones for an even count); `None` when
/// empty.
pub fn median(values: &mut [f64]) -> Option<f64> {
    if values.is_empty() {
        return None;
    }
    values.sort_by(f64::total_cmp);
    let n = values.len();
    Some(if n % 2 == 1 {
        values[n / 2]
    } else {
        0.5 * (values[n / 2 - 1] + values[n / 2])
    })
}

/// The free-space score of free-space rows `rows` (one per column, as [`free_space_rows`]
/// gives them) of an image `height` pixels high: their median over [`central_columns`]
/// divided by `height` (see the module docs). 1 for an image without columns or rows.
pub fn free_space_score(rows: &[u32], height: u32) -> f64 {
    let mut central: Vec<f64> = rows[central_columns(rows.len())]
        .iter()
        .map(|&r| f64::from(r))
        .collect();
    match median(&mut central) {
        Some(m) if height > 0 => m / f64::from(height),
        _ => 1.0,
    }
}

/// The free-space score of a row-major floor mask `width x height` (see
/// [`free_space_score`]).
pub fn mask_free_space_score(mask: &[bool], width: usize, height: usize) -> f64 {
    free_space_score(&free_space_rows(mask, width, height), height as u32)
}

/// The free-row miss of `mask` against the labels `truth` (floor) and `ignore` (uncertain,
/// counted as floor), all row-major `width x height`: the share of [`central_columns`] whose
/// free-space rows differ by more than [`FREE_ROW_TOLERANCE`] x `height` (see the module
/// docs). 0 for an image without columns.
pub fn free_row_miss(
    mask: &[bool],
    truth: &[bool],
    ignore: &[bool],
    width: usize,
    height: usize,
) -> f64 {
    let labels: Vec<bool> = truth.iter().zip(ignore).map(|(&t, &i)| t || i).collect();
    let got = free_space_rows(mask, width, height);
    let want = free_space_rows(&labels, width, height);
    let cols = central_columns(width);
    if cols.is_empty() {
        return 0.0;
    }
    let limit = FREE_ROW_TOLERANCE * height as f64;
    let misses = cols
        .clone()
        .filter(|&x| (f64::from(got[x]) - f64::from(want[x])).abs() > limit)
        .count();
    misses as f64 / cols.len() as f64
}

/// The area under the ROC curve of scores that should be high (`positive`, e.g. blocked
/// frames) against scores that should be low (`negative`): the share of (positive, negative)
/// pairs in which the positive scores higher, ties counting one half (the Mann–Whitney U
/// divided by the number of pairs). `None` when either side is empty. O(n log n) by ranks.
pub fn auc(positive: &[f64], negative: &[f64]) -> Option<f64> {
    if positive.is_empty() || negative.is_empty() {
        return None;
    }
    let mut all: Vec<(f64, bool)> = positive
        .iter()
        .map(|&s| (s, true))
        .chain(negative.iter().map(|&s| (s, false)))
        .collect();
    all.sort_by(|a, b| a.0.total_cmp(&b.0));
    // Sum of the positives' ranks (1-based, ties get their mean rank).
    let mut rank_sum = 0.0;
    let mut i = 0;
    while i < all.len() {
        let mut j = i;
        while j < all.len() && all[j].0.total_cmp(&all[i].0).is_eq() {
            j += 1;
        }
        let mean_rank = (i + 1 + j) as f64 / 2.0;
        rank_sum += mean_rank * all[i..j].iter().filter(|e| e.1).count() as f64;
        i = j;
    }
    let (np, nn) = (positive.len() as f64, negative.len() as f64);
    Some((rank_sum - np * (np + 1.0) / 2.0) / (np * nn))
}

/// The share of frames called right by `threshold`: positives with a score above it, and
/// negatives at or below it. `None` when there are no frames.
pub fn accuracy_at(positive: &[f64], negative: &[f64], threshold: f64) -> Option<f64> {
    let n = positive.len() + negative.len();
    if n == 0 {
        return None;
    }
    let right = positive.iter().filter(|&&s| s > threshold).count()
        + negative.iter().filter(|&&s| s <= threshold).count();
    Some(right as f64 / n as f64)
}

/// The threshold with the best [`accuracy_at`] among the candidate cuts between consecutive
/// distinct scores (and below the lowest), with that accuracy; the lowest such threshold on a
/// tie. `None` when there are no frames.
pub fn best_threshold(positive: &[f64], negative: &[f64]) -> Option<(f64, f64)> {
    let mut scores: Vec<f64> = positive.iter().chain(negative).copied().collect();
    scores.sort_by(f64::total_cmp);
    scores.dedup();
    let first = *scores.first()?;
    let mut candidates = vec![first - 1e-9];
    candidates.extend(scores.windows(2).map(|w| 0.5 * (w[0] + w[1])));
    candidates.push(*scores.last()?);
    let mut best: Option<(f64, f64)> = None;
    for t in candidates {
        let a = accuracy_at(positive, negative, t)?;
        if best.is_none_or(|(_, b)| a > b) {
            best = Some((t, a));
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A `w x h` mask whose column `x` is floor from row `rows[x]` down.
    fn mask_from_rows(rows: &[usize], h: usize) -> Vec<bool> {
        let w = rows.len();
        (0..w * h).map(|i| i / w >= rows[i % w]).collect()
    }

    #[test]
    fn central_half_of_the_columns() {
        assert_eq!(central_columns(224), 56..168);
        assert_eq!(central_columns(8), 2..6);
        assert_eq!(central_columns(7), 1..6);
        assert_eq!(central_columns(1), 0..1);
        assert!(central_columns(0).is_empty());
    }

    #[test]
    fn score_is_the_median_central_row_over_the_height() {
        // 8 columns x 10 rows; central columns 2..6 have free-space rows 3, 5, 6, 9; the outer
        // ones (0 and 10) must not count.
        let m = mask_from_rows(&[0, 10, 3, 5, 6, 9, 10, 0], 10);
        // Median of 3, 5, 6, 9 = (5 + 6) / 2 = 5.5; / 10.
        assert!((mask_free_space_score(&m, 8, 10) - 0.55).abs() < 1e-12);
        // An odd count: 7 columns, central 1..6 rows 2, 2, 7, 8, 8 -> 7.
        let m = mask_from_rows(&[9, 2, 2, 7, 8, 8, 0], 10);
        assert!((mask_free_space_score(&m, 7, 10) - 0.7).abs() < 1e-12);
        // A column with no floor at the bottom has row = height: score 1 when all do.
        assert_eq!(mask_free_space_score(&[false; 40], 4, 10), 1.0);
        assert_eq!(mask_free_space_score(&[true; 40], 4, 10), 0.0);
        // A hole above the bottom run ends the run: column 0 floor only in the last 2 rows.
        let mut m = vec![true; 10];
        m[7] = false;
        assert_eq!(free_space_rows(&m, 1, 10), vec![8]);
        assert!((mask_free_space_score(&m, 1, 10) - 0.8).abs() < 1e-12);
    }

    #[test]
    fn free_row_miss_counts_central_columns_off_by_more_than_a_tenth() {
        // 8 columns x 20 rows: the tolerance is 2 rows. Central columns 2..6.
        let truth = mask_from_rows(&[0, 0, 10, 10, 10, 10, 0, 0], 20);
        // Off by 0, 2 (not a miss: not more than 2), 3 (miss), 10 (miss); outer columns far
        // off but outside the central half.
        let pred = mask_from_rows(&[20, 20, 10, 12, 7, 20, 20, 20], 20);
        let none = vec![false; 160];
        assert_eq!(free_row_miss(&pred, &truth, &none, 8, 20), 0.5);
        // Ignore counts as floor in the labels: an ignored strip in rows 7..10 of column 4
        // lets the labels' run there reach row 7.
        let mut ignore = none.clone();
        for y in 7..10 {
            ignore[y * 8 + 4] = true;
        }
        // Column 4: labels now reach row 7, prediction 7: no miss. Column 5 still misses.
        assert_eq!(free_row_miss(&pred, &truth, &ignore, 8, 20), 0.25);
        assert_eq!(free_row_miss(&truth, &truth, &none, 8, 20), 0.0);
    }

    /// Brute force: every (positive, negative) pair, ties one half.
    fn auc_by_pairs(pos: &[f64], neg: &[f64]) -> f64 {
        let mut s = 0.0;
        for &p in pos {
            for &n in neg {
                s += if p > n {
                    1.0
                } else if p == n {
                    0.5
                } else {
                    0.0
                };
            }
        }
        s / (pos.len() * neg.len()) as f64
    }

    #[test]
    fn auc_equals_the_pair_count() {
        assert_eq!(auc(&[0.9, 0.8], &[0.1, 0.2]), Some(1.0));
        assert_eq!(auc(&[0.1], &[0.9]), Some(0.0));
        assert_eq!(auc(&[0.5, 0.5], &[0.5]), Some(0.5));
        assert_eq!(auc(&[], &[0.5]), None);
        // Hand count: pos {0.3, 0.6, 0.6}, neg {0.2, 0.6}: 0.3 beats 0.2 (1) loses to 0.6 (0);
        // each 0.6 beats 0.2 (1) and ties 0.6 (0.5): (1 + 1.5 + 1.5) / 6.
        assert_eq!(auc(&[0.3, 0.6, 0.6], &[0.2, 0.6]), Some(4.0 / 6.0));
        // Pseudo-random scores on a coarse grid (many ties) against the brute force.
        let mut rng = groundnav_core::rng::Xoshiro256::new(30);
        let mut next = move || (rng.next_u64() % 21) as f64 / 20.0;
        for case in 0..50 {
            let pos: Vec<f64> = (0..1 + case % 17).map(|_| next()).collect();
            let neg: Vec<f64> = (0..1 + case % 11).map(|_| next()).collect();
            let got = auc(&pos, &neg).unwrap();
            assert!(
                (got - auc_by_pairs(&pos, &neg)).abs() < 1e-12,
                "case {case}"
            );
        }
    }

    #[test]
    fn accuracy_and_the_best_threshold() {
        let pos = [0.7, 0.6, 0.4];
        let neg = [0.1, 0.3, 0.5];
        // At 0.5: positives 0.7, 0.6 above (2 of 3), negatives all at or below (3): 5 / 6.
        assert_eq!(accuracy_at(&pos, &neg, 0.5), Some(5.0 / 6.0));
        assert_eq!(accuracy_at(&[], &[], 0.5), None);
        // The best cut: between 0.3 and 0.4 (0.35) or between 0.5 and 0.6 (0.55) both give
        // 5 / 6; the lowest wins.
        let (t, a) = best_threshold(&pos, &neg).unwrap();
        assert!(
            (t - 0.35).abs() < 1e-12 && (a - 5.0 / 6.0).abs() < 1e-12,
            "{t} {a}"
        );
        let (t, a) = best_threshold(&[0.9], &[0.1]).unwrap();
        assert!((t - 0.5).abs() < 1e-12 && a == 1.0);
        assert_eq!(median(&mut []), None);
    }
}
