//! Pictures for people: coloured depth and validity maps.

use crate::triangulation::{DepthMap, Validity};
use image::{Rgb, RgbImage};

/// A colour picture of the depth: near red, through yellow and green, to far blue at `max_m`
/// metres and beyond; black where invalid.
pub fn depth_picture(depth: &DepthMap, max_m: f32) -> RgbImage {
    RgbImage::from_fn(
        depth.width() as u32,
        depth.height() as u32,
        |x, y| match depth.depth(x as usize, y as usize) {
            Some(z) => {
                let t = (z / max_m.max(1e-6)).clamp(0.0, 1.0);
                // Hue from 0 (red) to 240 degrees (blue).
                let [r, g, b] = crate::flow::hsv_to_rgb(240.0 * t, 1.0, 1.0);
                Rgb([(r * 255.0) as u8, (g * 255.0) as u8, (b * 255.0) as u8])
            }
            None => Rgb([0, 0, 0]),
        },
    )
}

/// Why each pixel is invalid: white valid, black out of view, blue low texture, red
/// forward–backward disagreement, magenta off the epipolar line, green small disparity,
/// yellow out of range, cyan photometric residual too high, grey match not distinct along the
/// epipolar line, slate blue flow decided by the prior rather than the frames.
pub fn validity_picture(depth: &DepthMap) -> RgbImage {
    RgbImage::from_fn(depth.width() as u32, depth.height() as u32, |x, y| {
        Rgb(match depth.validity(x as usize, y as usize) {
            Validity::Valid => [255, 255, 255],
            Validity::OutOfView => [0, 0, 0],
            Validity::LowTexture => [0, 0, 255],
            Validity::ForwardBackward => [255, 0, 0],
            Validity::Epipolar => [255, 0, 255],
            Validity::SmallDisparity => [0, 255, 0],
            Validity::OutOfRange => [255, 255, 0],
            Validity::Photometric => [0, 255, 255],
            Validity::Ambiguous => [128, 128, 128],
            Validity::PriorDependent => [96, 96, 160],
        })
    })
}

/// A picture of the plane cue ([`crate::plane_cue`]): green where a pixel follows the
/// floor's homography, red where it breaks it, mixed in between, brightness by the
/// evidence's weight; black where the cue knows nothing (weight 0).
pub fn plane_cue_picture(cue: &crate::plane_cue::PlaneCue) -> RgbImage {
    RgbImage::from_fn(
        cue.floor.width() as u32,
        cue.floor.height() as u32,
        |x, y| {
            let (x, y) = (x as usize, y as usize);
            let (f, w) = (cue.floor.at(x, y), cue.weight.at(x, y));
            let level = |v: f32| (255.0 * (0.25 + 0.75 * w) * v * w.min(1.0).ceil()) as u8;
            Rgb([level(1.0 - f), level(f), 0])
        },
    )
}
