//! Per-pixel floor evidence that does not come from the appearance models — the plane cue of
//! two frames (`groundnav_depth::plane_cue`: pixels that follow the floor's homography are
//! floor, pixels that break it stand above the floor) — and how the segmentation fuses it.
//!
//! The evidence is a floor probability `f` and a weight `w` per pixel (`w = 0`: unknown), at
//! any size; the pipeline samples it at its own sizes by nearest neighbour. It enters twice:
//!
//! - **generic mask**: per superpixel, `p` = the weighted mean of `f` over its pixels and
//!   `q` = the mean of `w`; the fused score `s` of `a Wa + b Wb + c Wc` becomes
//!   `(1 − β q) s + β q p` with `β` = [`EvidenceParams::fusion_weight`], so a superpixel the
//!   cue knows nothing about keeps its score, and one it is sure of moves `β` of the way to
//!   the cue's word;
//! - **cut**: the unary of each pixel gains `γ w (2 f − 1)` (γ =
//!   [`EvidenceParams::unary_gain`], in the unary's log-likelihood-ratio units), so the cut
//!   does not simply paint an object the colour of the floor back as floor.
//!
//! Without evidence (one frame), neither step runs and the segmentation is bit-identical to
//! the one-frame pipeline's.

use crate::error::{Result, invalid};
use crate::superpixels::Superpixels;
use groundnav_core::Plane;
use serde::{Deserialize, Serialize};

/// How strongly [`FloorEvidence`] moves the segmentation.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct EvidenceParams {
    /// `β`: share of the way a superpixel fully covered by sure evidence moves its fused
    /// score towards the evidence (default 0.25: chosen on simulator rooms 501–506, see
    /// docs/experiments/2026-12-25-plane-cue.md).
    pub fusion_weight: f32,
    /// `γ`: unary gain per pixel of sure evidence, log-likelihood-ratio units (default 0:
    /// on the tuning rooms every gain tried lowered the IoU, so the cue reaches the cut only
    /// through the generic mask that seeds its colour mixtures).
    pub unary_gain: f32,
}

impl Default for EvidenceParams {
    fn default() -> Self {
        Self {
            fusion_weight: 0.25,
            unary_gain: 0.0,
        }
    }
}

impl EvidenceParams {
    /// Checks that both numbers are finite, `β` in `[0, 1]` and `γ` not negative.
    pub fn validate(&self) -> Result<()> {
        if !(self.fusion_weight.is_finite() && (0.0..=1.0).contains(&self.fusion_weight)) {
            return Err(invalid("evidence.fusion_weight", "must be in 0..=1"));
        }
        if !(self.unary_gain.is_finite() && self.unary_gain >= 0.0) {
            return Err(invalid("evidence.unary_gain", "must be a number >= 0"));
        }
        Ok(())
    }
}

/// Per-pixel floor probability and weight of one frame (module doc).
#[derive(Debug, Clone, PartialEq)]
pub struct FloorEvidence {
    floor: Plane,
    weight: Plane,
}

impl FloorEvidence {
    /// Evidence from a floor probability and a weight plane of one size, both in `[0, 1]`
    /// (a clear error otherwise).
    pub fn new(floor: Plane, weight: Plane) -> Result<Self> {
        if (floor.width(), floor.height()) != (weight.width(), weight.height()) {
            return Err(invalid(
                "evidence",
                format!(
                    "floor is {}x{}, weight {}x{}",
                    floor.width(),
                    floor.height(),
                    weight.width(),
                    weight.height()
                ),
            ));
        }
        if floor.width() == 0 || floor.height() == 0 {
            return Err(invalid("evidence", "the planes are empty"));
        }
        let in_unit = |p: &Plane| p.data().iter().all(|v| (0.0..=1.0).contains(v));
        if !(in_unit(&floor) && in_unit(&weight)) {
            return Err(invalid("evidence", "values must be in 0..=1"));
        }
        Ok(Self { floor, weight })
    }

    /// The floor probability plane.
    pub fn floor(&self) -> &Plane {
        &self.floor
    }

    /// The weight plane.
    pub fn weight(&self) -> &Plane {
        &self.weight
    }

    /// The evidence's index under each pixel of a `width` x `height` image, row-major
    /// (nearest neighbour: the evidence pixel whose centre is nearest the pixel's centre).
    fn indices(&self, width: usize, height: usize) -> impl Iterator<Item = usize> + '_ {
        let (ew, eh) = (self.floor.width(), self.floor.height());
        let column: Vec<usize> = (0..width)
            .map(|x| ((x * 2 + 1) * ew / (2 * width)).min(ew - 1))
            .collect();
        (0..height).flat_map(move |y| {
            let row = ((y * 2 + 1) * eh / (2 * height)).min(eh - 1) * ew;
            column.clone().into_iter().map(move |ex| row + ex)
        })
    }

    /// Per superpixel of `sp`: `(p, q)`, the weighted mean floor probability (0.5 without
    /// weight) and the mean weight.
    pub fn per_superpixel(&self, sp: &Superpixels) -> Vec<(f32, f32)> {
        let (w, h) = (sp.width() as usize, sp.height() as usize);
        let n = sp.count();
        let (mut wf, mut ws, mut count) = (vec![0f64; n], vec![0f64; n], vec![0u32; n]);
        let (floor, weight) = (self.floor.data(), self.weight.data());
        for (&l, e) in sp.labels().iter().zip(self.indices(w, h)) {
            let (f, wt) = (floor[e], weight[e]);
            let l = l as usize;
            wf[l] += f64::from(wt * f);
            ws[l] += f64::from(wt);
            count[l] += 1;
        }
        (0..n)
            .map(|l| {
                let p = if ws[l] > 0.0 { wf[l] / ws[l] } else { 0.5 };
                (p as f32, (ws[l] / f64::from(count[l].max(1))) as f32)
            })
            .collect()
    }

    /// `fused` moved towards the evidence of each superpixel (module doc).
    pub fn fuse(&self, fused: &mut [f32], sp: &Superpixels, params: &EvidenceParams) {
        for (s, (p, q)) in fused.iter_mut().zip(self.per_superpixel(sp)) {
            let t = params.fusion_weight * q;
            *s = (1.0 - t) * *s + t * p;
        }
    }

    /// The unary bias `γ w (2 f − 1)` of each pixel of a `width` x `height` image.
    pub fn unary_bias(&self, width: usize, height: usize, params: &EvidenceParams) -> Vec<f32> {
        let (floor, weight) = (self.floor.data(), self.weight.data());
        self.indices(width, height)
            .map(|e| params.unary_gain * weight[e] * (2.0 * floor[e] - 1.0))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sp_halves() -> Superpixels {
        // 8x4 pixels: label 0 on the left half, 1 on the right.
        Superpixels::from_labels(8, 4, (0..32).map(|i| u32::from(i % 8 >= 4)).collect()).unwrap()
    }

    /// Evidence of 4x2 pixels: the left half sure floor, the right half unknown; a
    /// superpixel with sure evidence moves β of the way, one without keeps its score.
    #[test]
    fn sure_evidence_moves_a_superpixel_and_unknown_keeps_it() {
        let floor = Plane::from_fn(4, 2, |x, _| if x < 2 { 1.0 } else { 0.0 });
        let weight = Plane::from_fn(4, 2, |x, _| if x < 2 { 1.0 } else { 0.0 });
        let e = FloorEvidence::new(floor, weight).unwrap();
        let sp = sp_halves();
        assert_eq!(e.per_superpixel(&sp), vec![(1.0, 1.0), (0.5, 0.0)]);
        let params = EvidenceParams {
            fusion_weight: 0.5,
            unary_gain: 3.0,
        };
        let mut fused = vec![0.2, 0.2];
        e.fuse(&mut fused, &sp, &params);
        assert_eq!(fused, vec![0.6, 0.2]);
        let bias = e.unary_bias(8, 4, &params);
        assert_eq!(bias[0], 3.0);
        assert_eq!(bias[7], 0.0);
    }

    #[test]
    fn bad_evidence_is_refused() {
        let p = Plane::filled(4, 2, 0.5);
        assert!(FloorEvidence::new(p.clone(), Plane::filled(4, 3, 0.5)).is_err());
        assert!(FloorEvidence::new(p.clone(), Plane::filled(4, 2, 1.5)).is_err());
        assert!(FloorEvidence::new(Plane::filled(4, 2, f32::NAN), p).is_err());
        let bad = EvidenceParams {
            fusion_weight: 2.0,
            ..EvidenceParams::default()
        };
        assert!(bad.validate().is_err());
    }
}
