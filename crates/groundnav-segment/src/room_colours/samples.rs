//! A segmented frame sampled for learning the room ([`RoomSamples`]): the colours on a coarse
//! grid and where the frame's own cues agree strongly ([`agreement_labels`]).

use super::SureLabel;
use crate::pipeline::Segmentation;
use image::RgbImage;

/// When the frame's cues count as agreeing (on the SVM's Wa, the position model's Wb and the
/// final mask).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Agreement {
    /// Sure floor: Wa and Wb both at least this, and the final mask floor (default 0.8).
    pub floor_min: f32,
    /// Sure not floor: Wa and Wb both at most this, and the final mask not floor (default
    /// 0.2).
    pub other_max: f32,
}

impl Default for Agreement {
    fn default() -> Self {
        Self {
            floor_min: 0.8,
            other_max: 0.2,
        }
    }
}

/// A frame on a `width x height` learning grid: each cell's colour (the mean of the 2x2
/// input pixels at its centre) and what the frame's cues agree on there.
#[derive(Debug, Clone, PartialEq)]
pub struct RoomSamples {
    /// Grid width, cells.
    pub width: usize,
    /// Grid height, cells.
    pub height: usize,
    /// The input frame's size, pixels.
    pub frame_size: [u32; 2],
    /// Colour per cell, row-major.
    pub colours: Vec<[u8; 3]>,
    /// The cues' agreement per cell ([`agreement_labels`]).
    pub agreement: Vec<SureLabel>,
}

impl RoomSamples {
    /// The input pixel at the centre of cell `(gx, gy)`.
    pub fn pixel_of(&self, gx: usize, gy: usize) -> (u32, u32) {
        let [w, h] = self.frame_size;
        let x = ((gx as f64 + 0.5) * w as f64 / self.width as f64) as u32;
        let y = ((gy as f64 + 0.5) * h as f64 / self.height as f64) as u32;
        (x.min(w - 1), y.min(h - 1))
    }

    /// The cell holding input pixel `(u, v)` (pixels, fractional), `None` outside the frame.
    pub fn cell_of(&self, u: f64, v: f64) -> Option<usize> {
        let [w, h] = self.frame_size;
        if !(u >= 0.0 && v >= 0.0 && u < w as f64 && v < h as f64) {
            return None;
        }
        let gx = ((u * self.width as f64 / w as f64) as usize).min(self.width - 1);
        let gy = ((v * self.height as f64 / h as f64) as usize).min(self.height - 1);
        Some(gy * self.width + gx)
    }

    /// Per-pixel labels of the input frame (row-major at its size, e.g. a plane cue's sure
    /// floor / not floor) sampled on the grid; `None` when `labels` has another size.
    pub fn sample_labels(&self, labels: &[SureLabel]) -> Option<Vec<SureLabel>> {
        let [w, _] = self.frame_size;
        if labels.len() != (self.frame_size[0] * self.frame_size[1]) as usize {
            return None;
        }
        Some(
            (0..self.width * self.height)
                .map(|i| {
                    let (x, y) = self.pixel_of(i % self.width, i / self.width);
                    labels[y as usize * w as usize + x as usize]
                })
                .collect(),
        )
    }
}

/// `frame` (the image `seg` segmented) sampled on a grid of `width x height` cells (each at
/// least 1, at most the frame's size).
pub fn sample_frame(
    frame: &RgbImage,
    seg: &Segmentation,
    width: usize,
    height: usize,
    agreement: &Agreement,
) -> RoomSamples {
    let (fw, fh) = frame.dimensions();
    let width = width.clamp(1, fw as usize);
    let height = height.clamp(1, fh as usize);
    let mut samples = RoomSamples {
        width,
        height,
        frame_size: [fw, fh],
        colours: Vec::with_capacity(width * height),
        agreement: Vec::with_capacity(width * height),
    };
    let [ww, wh] = seg.working_size;
    let labels = seg.superpixels.labels();
    for gy in 0..height {
        for gx in 0..width {
            let (x, y) = samples.pixel_of(gx, gy);
            let (x1, y1) = ((x + 1).min(fw - 1), (y + 1).min(fh - 1));
            let mut acc = [0u32; 3];
            for (px, py) in [(x, y), (x1, y), (x, y1), (x1, y1)] {
                let p = frame.get_pixel(px, py).0;
                for c in 0..3 {
                    acc[c] += p[c] as u32;
                }
            }
            samples
                .colours
                .push(acc.map(|a| ((a + 2) / 4).min(255) as u8));
            let sx = ((x as u64 * ww as u64) / fw as u64).min(ww as u64 - 1) as usize;
            let sy = ((y as u64 * wh as u64) / fh as u64).min(wh as u64 - 1) as usize;
            let sp = labels[sy * ww as usize + sx] as usize;
            let floor = seg.mask[y as usize * fw as usize + x as usize];
            samples
                .agreement
                .push(agreement_label(seg.wa[sp], seg.wb[sp], floor, agreement));
        }
    }
    samples
}

/// What the cues say together: [`SureLabel::Floor`] when Wa and Wb are at least
/// `floor_min` and the mask is floor, [`SureLabel::NotFloor`] when both are at most
/// `other_max` and the mask is not floor, else [`SureLabel::Unsure`].
pub fn agreement_label(wa: f32, wb: f32, mask_floor: bool, a: &Agreement) -> SureLabel {
    if mask_floor && wa >= a.floor_min && wb >= a.floor_min {
        SureLabel::Floor
    } else if !mask_floor && wa <= a.other_max && wb <= a.other_max {
        SureLabel::NotFloor
    } else {
        SureLabel::Unsure
    }
}

/// The labels of every cell, combined from the frame's agreement and `extra` sources (each a
/// label per cell, e.g. the car's footprint, a plane cue) with [`SureLabel::combine`]:
/// a cell the sources disagree on is unsure.
pub fn combined_labels(samples: &RoomSamples, extra: &[&[SureLabel]]) -> Vec<SureLabel> {
    (0..samples.agreement.len())
        .map(|i| {
            SureLabel::combine(
                std::iter::once(samples.agreement[i])
                    .chain(extra.iter().filter_map(|e| e.get(i).copied())),
            )
        })
        .collect()
}
