//! The generic mask's threshold per image: Otsu's threshold of the fused score.
//!
//! The fused score `a Wa + b Wb + c Wc` is a number in `[0, 1]` per superpixel. Its fixed
//! threshold (the report's 0.5, or the one learned at training time) assumes the cues are as
//! well calibrated on the frame at hand as on the training images. On frames unlike the
//! training images the scores shift as a whole, and a fixed cut lets too much or too little
//! through. [`ThresholdRule::Otsu`] puts the threshold where the frame's own scores split best
//! into two groups: Otsu's rule, the threshold that maximises the between-group variance of a
//! histogram of the scores, each superpixel counted by its number of pixels. It is kept within
//! `±max_shift` of the fixed threshold, so that a frame whose scores form one group (all floor
//! or no floor) keeps a threshold near the fixed one.

use serde::{Deserialize, Serialize};

/// How the generic mask's threshold is set for each frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub enum ThresholdRule {
    /// The fusion's threshold, the same for every frame.
    #[default]
    Fixed,
    /// Otsu's threshold of the frame's fused scores, within `max_shift` of the fusion's.
    Otsu {
        /// Largest distance from the fusion's threshold (score units, 0–1).
        max_shift: f32,
    },
}

/// Number of histogram bins over `[0, 1]` of Otsu's rule.
pub const OTSU_BINS: usize = 64;

/// Otsu's threshold of `scores` (each in `[0, 1]`, weighted by `weights`, e.g. pixel counts):
/// the upper edge of the histogram bin after which splitting maximises
/// `w0 w1 (m0 - m1)^2` (`w` the groups' weights, `m` their means, bin centres as values).
/// `None` when fewer than two bins are occupied (no split exists). Scores outside `[0, 1]`
/// count in the end bins; non-finite scores are skipped.
pub fn otsu_threshold(scores: &[f32], weights: &[u32]) -> Option<f32> {
    let mut hist = [0f64; OTSU_BINS];
    for (&s, &w) in scores.iter().zip(weights) {
        if !s.is_finite() {
            continue;
        }
        let bin = ((s.clamp(0.0, 1.0) * OTSU_BINS as f32) as usize).min(OTSU_BINS - 1);
        hist[bin] += f64::from(w);
    }
    let total: f64 = hist.iter().sum();
    if hist.iter().filter(|&&h| h > 0.0).count() < 2 {
        return None;
    }
    let centre = |k: usize| (k as f64 + 0.5) / OTSU_BINS as f64;
    let total_moment: f64 = hist.iter().enumerate().map(|(k, &h)| h * centre(k)).sum();
    let (mut w0, mut moment0) = (0f64, 0f64);
    let mut best: Option<(f64, usize)> = None;
    for (k, &h) in hist.iter().enumerate().take(OTSU_BINS - 1) {
        w0 += h;
        moment0 += h * centre(k);
        let w1 = total - w0;
        if w0 <= 0.0 || w1 <= 0.0 {
            continue;
        }
        let (m0, m1) = (moment0 / w0, (total_moment - moment0) / w1);
        let between = w0 * w1 * (m0 - m1) * (m0 - m1);
        if best.is_none_or(|(b, _)| between > b) {
            best = Some((between, k));
        }
    }
    best.map(|(_, k)| (k + 1) as f32 / OTSU_BINS as f32)
}

impl ThresholdRule {
    /// The threshold of one frame whose superpixels have fused `scores` and sizes `weights()`
    /// (pixels; only counted by the rules that need them), given the fusion's `fixed`
    /// threshold.
    pub fn threshold(&self, fixed: f32, scores: &[f32], weights: impl FnOnce() -> Vec<u32>) -> f32 {
        match *self {
            ThresholdRule::Fixed => fixed,
            ThresholdRule::Otsu { max_shift } => otsu_threshold(scores, &weights())
                .map_or(fixed, |t| t.clamp(fixed - max_shift, fixed + max_shift)),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Brute force: the between-group variance of every split of the raw values, with the
    /// same binning, maximised directly.
    fn brute_force(scores: &[f32], weights: &[u32]) -> Option<f32> {
        let bin = |s: f32| ((s.clamp(0.0, 1.0) * OTSU_BINS as f32) as usize).min(OTSU_BINS - 1);
        let centre = |k: usize| (k as f64 + 0.5) / OTSU_BINS as f64;
        let mut best: Option<(f64, usize)> = None;
        for split in 0..OTSU_BINS - 1 {
            let (mut w0, mut s0, mut w1, mut s1) = (0f64, 0f64, 0f64, 0f64);
            for (&s, &w) in scores.iter().zip(weights) {
                let (k, w) = (bin(s), f64::from(w));
                if k <= split {
                    w0 += w;
                    s0 += w * centre(k);
                } else {
                    w1 += w;
                    s1 += w * centre(k);
                }
            }
            if w0 == 0.0 || w1 == 0.0 {
                continue;
            }
            let v = w0 * w1 * (s0 / w0 - s1 / w1).powi(2);
            if best.is_none_or(|(b, _)| v > b) {
                best = Some((v, split));
            }
        }
        best.map(|(_, k)| (k + 1) as f32 / OTSU_BINS as f32)
    }

    #[test]
    fn two_separated_groups_are_split_between_them() {
        // Floor near 0.8, the rest near 0.3, with different sizes.
        let scores = [0.28, 0.31, 0.33, 0.79, 0.81, 0.83, 0.8];
        let weights = [500, 300, 200, 900, 100, 400, 250];
        let t = otsu_threshold(&scores, &weights).unwrap();
        assert!(t > 0.33 && t <= 0.79, "{t}");
        // Every split in the gap is equally good; the first is taken: just above 0.33's bin.
        assert_eq!(t, 22.0 / 64.0);
    }

    #[test]
    fn equals_the_brute_force_split_on_random_scores() {
        let mut state = 12345u64;
        let mut next = || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (state >> 33) as u32
        };
        for _ in 0..200 {
            let n = 2 + (next() % 40) as usize;
            let scores: Vec<f32> = (0..n).map(|_| (next() % 1000) as f32 / 999.0).collect();
            let weights: Vec<u32> = (0..n).map(|_| 1 + next() % 2000).collect();
            assert_eq!(
                otsu_threshold(&scores, &weights),
                brute_force(&scores, &weights),
                "{scores:?} {weights:?}"
            );
        }
    }

    #[test]
    fn one_group_has_no_split_and_keeps_the_fixed_threshold() {
        assert_eq!(otsu_threshold(&[0.9, 0.905], &[10, 20]), None);
        assert_eq!(otsu_threshold(&[], &[]), None);
        assert_eq!(otsu_threshold(&[f32::NAN, 0.5], &[1, 1]), None);
        let rule = ThresholdRule::Otsu { max_shift: 0.1 };
        assert_eq!(rule.threshold(0.42, &[0.9, 0.905], || vec![10, 20]), 0.42);
    }

    #[test]
    fn the_shift_from_the_fixed_threshold_is_bounded() {
        // Otsu alone would split at about 0.9; the rule stops at 0.5 + 0.15.
        let scores = [0.85, 0.95];
        let weights = [1, 1];
        let t = otsu_threshold(&scores, &weights).unwrap();
        assert!(t > 0.85 && t <= 0.95, "{t}");
        let rule = ThresholdRule::Otsu { max_shift: 0.15 };
        assert_eq!(rule.threshold(0.5, &scores, || weights.to_vec()), 0.65);
        let unused = || -> Vec<u32> { unreachable!("a fixed threshold counts no pixels") };
        assert_eq!(ThresholdRule::Fixed.threshold(0.5, &scores, unused), 0.5);
    }
}
