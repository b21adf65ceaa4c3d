//! Mask quality measures: IoU, precision, recall, and the boundary F-score, optionally
//! leaving out pixels whose label is uncertain ([`score_masks_ignoring`]).

use serde::{Deserialize, Serialize};

/// Agreement of a predicted floor mask with the truth.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MaskScores {
    /// |pred ∩ truth| / |pred ∪ truth| (1 when both are empty).
    pub iou: f64,
    /// |pred ∩ truth| / |pred| (1 when pred is empty).
    pub precision: f64,
    /// |pred ∩ truth| / |truth| (1 when truth is empty).
    pub recall: f64,
    /// F-measure of the mask boundaries matched within `tolerance` pixels.
    pub boundary_f: f64,
}

fn ratio(a: usize, b: usize) -> f64 {
    if b == 0 { 1.0 } else { a as f64 / b as f64 }
}

/// Boundary pixels of a mask: set pixels with a 4-neighbour that is not set (the image border
/// does not count as a boundary).
pub fn boundary(mask: &[bool], w: usize, h: usize) -> Vec<bool> {
    let mut b = vec![false; w * h];
    for y in 0..h {
        for x in 0..w {
            let p = y * w + x;
            if !mask[p] {
                continue;
            }
            let off = (x > 0 && !mask[p - 1])
                || (x + 1 < w && !mask[p + 1])
                || (y > 0 && !mask[p - w])
                || (y + 1 < h && !mask[p + w]);
            b[p] = off;
        }
    }
    b
}

/// Pixels within Chebyshev distance `r` of a set pixel.
fn dilate(m: &[bool], w: usize, h: usize, r: usize) -> Vec<bool> {
    let mut tmp = vec![false; w * h];
    for y in 0..h {
        for x in 0..w {
            if m[y * w + x] {
                for xx in x.saturating_sub(r)..(x + r + 1).min(w) {
                    tmp[y * w + xx] = true;
                }
            }
        }
    }
    let mut out = vec![false; w * h];
    for y in 0..h {
        for x in 0..w {
            if tmp[y * w + x] {
                for yy in y.saturating_sub(r)..(y + r + 1).min(h) {
                    out[yy * w + x] = true;
                }
            }
        }
    }
    out
}

/// Scores of `pred` against `truth` (row-major `w x h`), boundary tolerance in pixels.
pub fn score_masks(
    pred: &[bool],
    truth: &[bool],
    w: usize,
    h: usize,
    tolerance: usize,
) -> MaskScores {
    score_masks_ignoring(pred, truth, None, w, h, tolerance)
}

/// Scores of `pred` against `truth` (row-major `w x h`) leaving out the pixels set in
/// `ignore` (labels marked uncertain): they count in neither mask's area, and the boundary
/// pixels of either mask that are ignored or touch an ignored pixel (8-neighbourhood) are
/// left out of the boundary F-score (so the edge of an ignored patch is no boundary).
/// `None` ignores nothing, as [`score_masks`].
pub fn score_masks_ignoring(
    pred: &[bool],
    truth: &[bool],
    ignore: Option<&[bool]>,
    w: usize,
    h: usize,
    tolerance: usize,
) -> MaskScores {
    let near_ignored = ignore.map(|i| dilate(i, w, h, 1));
    let kept = |p: usize| ignore.is_none_or(|i| !i[p]);
    let boundary_kept = |p: usize| near_ignored.as_ref().is_none_or(|n| !n[p]);
    let count = |f: &dyn Fn(usize) -> bool| (0..w * h).filter(|&p| kept(p) && f(p)).count();
    let inter = count(&|p| pred[p] && truth[p]);
    let np = count(&|p| pred[p]);
    let nt = count(&|p| truth[p]);
    let keep_boundary = |mut b: Vec<bool>| {
        b.iter_mut()
            .enumerate()
            .for_each(|(p, v)| *v = *v && boundary_kept(p));
        b
    };
    let bp = keep_boundary(boundary(pred, w, h));
    let bt = keep_boundary(boundary(truth, w, h));
    let dp = dilate(&bp, w, h, tolerance);
    let dt = dilate(&bt, w, h, tolerance);
    let nbp = bp.iter().filter(|&&v| v).count();
    let nbt = bt.iter().filter(|&&v| v).count();
    let bprec = ratio(bp.iter().zip(&dt).filter(|(a, b)| **a && **b).count(), nbp);
    let brec = ratio(bt.iter().zip(&dp).filter(|(a, b)| **a && **b).count(), nbt);
    let boundary_f = if bprec + brec > 0.0 {
        2.0 * bprec * brec / (bprec + brec)
    } else {
        0.0
    };
    MaskScores {
        iou: ratio(inter, np + nt - inter),
        precision: ratio(inter, np),
        recall: ratio(inter, nt),
        boundary_f,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scores_of_known_masks() {
        // 10x10; truth = rows 5..10 (50 px), prediction = rows 4..10 (60 px).
        let truth: Vec<bool> = (0..100).map(|i| i / 10 >= 5).collect();
        let pred: Vec<bool> = (0..100).map(|i| i / 10 >= 4).collect();
        let s = score_masks(&pred, &truth, 10, 10, 2);
        assert!((s.iou - 50.0 / 60.0).abs() < 1e-12);
        assert!((s.precision - 50.0 / 60.0).abs() < 1e-12);
        assert_eq!(s.recall, 1.0);
        // Boundaries one row apart: within 2 px both ways.
        assert_eq!(s.boundary_f, 1.0);
        let s0 = score_masks(&pred, &truth, 10, 10, 0);
        assert_eq!(s0.boundary_f, 0.0);
        let same = score_masks(&truth, &truth, 10, 10, 0);
        assert_eq!((same.iou, same.boundary_f), (1.0, 1.0));
    }

    #[test]
    fn ignored_pixels_count_in_no_score() {
        // 10x10; truth = rows 5..10 (50 px); prediction = rows 5..10 plus row 4 in columns
        // 0..5 (5 false floor pixels) minus column 9 of rows 5..10 (5 missed pixels).
        let truth: Vec<bool> = (0..100).map(|i| i / 10 >= 5).collect();
        let pred: Vec<bool> = (0..100)
            .map(|i| (i / 10 >= 5 && i % 10 != 9) || (i / 10 == 4 && i % 10 < 5))
            .collect();
        let s = score_masks(&pred, &truth, 10, 10, 0);
        assert!((s.iou - 45.0 / 55.0).abs() < 1e-12);
        // Ignoring the false floor: IoU 45 / 50, precision 1.
        let ignore: Vec<bool> = (0..100).map(|i| i / 10 == 4 && i % 10 < 5).collect();
        let s = score_masks_ignoring(&pred, &truth, Some(&ignore), 10, 10, 0);
        assert!((s.iou - 0.9).abs() < 1e-12 && s.precision == 1.0 && s.recall == 0.9);
        // Ignoring column 9 too: a perfect score, boundaries included (the prediction's
        // boundary left along column 8 touches the ignored column).
        let ignore: Vec<bool> = (0..100)
            .map(|i| (i / 10 == 4 && i % 10 < 5) || i % 10 == 9)
            .collect();
        let s = score_masks_ignoring(&pred, &truth, Some(&ignore), 10, 10, 0);
        assert_eq!((s.iou, s.precision, s.recall), (1.0, 1.0, 1.0));
        // The boundary pixels within one pixel of an ignored one are left out: of the
        // prediction's (row 4 columns 0..5, row 5 columns 5..9, column 8) and the truth's (row
        // 5) only row 5 columns 6 and 7 remain, on both sides: they coincide.
        assert_eq!(s.boundary_f, 1.0);
        assert_eq!(
            score_masks_ignoring(&pred, &truth, None, 10, 10, 0),
            score_masks(&pred, &truth, 10, 10, 0)
        );
    }
}
