//! A picture of why a frame was segmented as it was: the three cues, their fusion and the
//! masks side by side with the frame, so that a misread frame shows which stage misread it.
//!
//! ```text
//! +-------+-------+-------+-------+
//! |  Wa   |  Wb   |  Wc   | fused |   per-superpixel scores, 0 = black, 1 = white
//! +-------+-------+-------+-------+
//! |generic| first | final | frame |   masks, white = floor; the frame at the working size
//! +-------+-------+-------+-------+
//! ```
//!
//! Every panel is at the working size, separated by [`GUTTER_PX`] pixels of mid grey; the
//! "first" and "final" panels are the first and the last cut (the generic mask again when the
//! pipeline made no cut).

use crate::error::{Result, SegmentError};
use crate::pipeline::Segmentation;
use crate::superpixels::Superpixels;
use image::imageops::{FilterType, resize};
use image::{Rgb, RgbImage};

/// Width of the mid-grey bands between the panels, pixels.
pub const GUTTER_PX: u32 = 4;

/// The colour of the gutters.
const GUTTER: Rgb<u8> = Rgb([128, 128, 128]);

/// What the picture shows, all at the superpixels' size.
#[derive(Debug, Clone, Copy)]
pub struct CueLayers<'a> {
    /// The superpixels the scores belong to.
    pub superpixels: &'a Superpixels,
    /// Wa, Wb, Wc and the fused score per superpixel, each in `[0, 1]` (clamped when drawn).
    pub scores: [&'a [f32]; 4],
    /// The generic mask, the first cut and the last cut, row-major, `true` = floor.
    pub masks: [&'a [bool]; 3],
    /// The frame at the superpixels' size.
    pub frame: &'a RgbImage,
}

impl<'a> CueLayers<'a> {
    /// The layers of a segmentation, with `working_frame` its frame at the working size.
    pub fn of(seg: &'a Segmentation, working_frame: &'a RgbImage) -> Self {
        let generic = &seg.generic_mask[..];
        CueLayers {
            superpixels: &seg.superpixels,
            scores: [&seg.wa, &seg.wb, &seg.wc, &seg.fused],
            masks: [
                generic,
                seg.cut_masks.first().map_or(generic, |m| &m[..]),
                seg.cut_masks.last().map_or(generic, |m| &m[..]),
            ],
            frame: working_frame,
        }
    }
}

/// The picture of the module documentation for `seg`, the segmentation of `frame` (any size:
/// it is resized to the working size for its panel).
pub fn cue_picture(seg: &Segmentation, frame: &RgbImage) -> Result<RgbImage> {
    let [w, h] = seg.working_size;
    let resized;
    let working = if frame.dimensions() == (w, h) {
        frame
    } else {
        resized = resize(frame, w, h, FilterType::Triangle);
        &resized
    };
    cue_panels(&CueLayers::of(seg, working))
}

/// The 4 x 2 panels of the module documentation from their layers.
pub fn cue_panels(layers: &CueLayers<'_>) -> Result<RgbImage> {
    let sp = layers.superpixels;
    let (w, h) = (sp.width(), sp.height());
    let n = w as usize * h as usize;
    let refuse = |reason: String| SegmentError::InvalidParameter {
        name: "cue layers",
        reason,
    };
    if let Some(m) = layers.masks.iter().find(|m| m.len() != n) {
        return Err(refuse(format!(
            "a mask has {} pixels, the superpixels {n}",
            m.len()
        )));
    }
    if let Some(s) = layers.scores.iter().find(|s| s.len() != sp.count()) {
        return Err(refuse(format!(
            "a score has {} values for {} superpixels",
            s.len(),
            sp.count()
        )));
    }
    if layers.frame.dimensions() != (w, h) {
        return Err(SegmentError::SizeMismatch {
            what: "frame of the cue picture",
            got_width: layers.frame.width(),
            got_height: layers.frame.height(),
            want_width: w,
            want_height: h,
        });
    }
    let mut out = RgbImage::from_pixel(4 * w + 3 * GUTTER_PX, 2 * h + GUTTER_PX, GUTTER);
    let origin = |col: u32, row: u32| (col * (w + GUTTER_PX), row * (h + GUTTER_PX));
    let labels = sp.labels();
    for y in 0..h {
        for x in 0..w {
            let i = (y * w + x) as usize;
            let l = labels[i] as usize;
            for (col, score) in layers.scores.iter().enumerate() {
                let g = (score[l].clamp(0.0, 1.0) * 255.0).round() as u8;
                let (ox, oy) = origin(col as u32, 0);
                out.put_pixel(ox + x, oy + y, Rgb([g, g, g]));
            }
            for (col, mask) in layers.masks.iter().enumerate() {
                let g = if mask[i] { 255 } else { 0 };
                let (ox, oy) = origin(col as u32, 1);
                out.put_pixel(ox + x, oy + y, Rgb([g, g, g]));
            }
            let (ox, oy) = origin(3, 1);
            out.put_pixel(ox + x, oy + y, *layers.frame.get_pixel(x, y));
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two superpixels side by side on a 4x2 frame: the left two columns are label 0.
    fn two_superpixels() -> Superpixels {
        Superpixels::from_labels(4, 2, vec![0, 0, 1, 1, 0, 0, 1, 1]).unwrap()
    }

    #[test]
    fn every_panel_shows_its_layer_where_the_module_doc_puts_it() {
        let sp = two_superpixels();
        let (wa, wb, wc, fused) = ([0.0, 1.0], [0.5, 0.25], [1.0, 0.0], [0.2, 2.0]);
        let generic = [true, false, true, false, false, true, false, true];
        let first = [false, false, false, true, true, true, true, true];
        let last = [true; 8];
        let frame = RgbImage::from_fn(4, 2, |x, y| Rgb([x as u8, y as u8, 7]));
        let pic = cue_panels(&CueLayers {
            superpixels: &sp,
            scores: [&wa, &wb, &wc, &fused],
            masks: [&generic, &first, &last],
            frame: &frame,
        })
        .unwrap();
        let g = GUTTER_PX;
        assert_eq!(pic.dimensions(), (4 * 4 + 3 * g, 2 * 2 + g));
        let at = |col: u32, row: u32, x: u32, y: u32| {
            pic.get_pixel(x + col * (4 + g), y + row * (2 + g)).0
        };
        let grey = |v: u8| [v, v, v];
        for y in 0..2 {
            // Wa: 0 on the left superpixel, 1 on the right.
            assert_eq!([at(0, 0, 0, y), at(0, 0, 3, y)], [grey(0), grey(255)]);
            // Wb: 0.5 and 0.25, rounded.
            assert_eq!([at(1, 0, 1, y), at(1, 0, 2, y)], [grey(128), grey(64)]);
            // Wc: 1 and 0.
            assert_eq!([at(2, 0, 0, y), at(2, 0, 3, y)], [grey(255), grey(0)]);
            // Fused 0.2 and a value above 1, clamped.
            assert_eq!([at(3, 0, 0, y), at(3, 0, 3, y)], [grey(51), grey(255)]);
        }
        for (col, mask) in [&generic, &first, &last].iter().enumerate() {
            for (i, &m) in mask.iter().enumerate() {
                let (x, y) = (i as u32 % 4, i as u32 / 4);
                let want = grey(if m { 255 } else { 0 });
                assert_eq!(at(col as u32, 1, x, y), want, "mask {col} at {x},{y}");
            }
        }
        for (x, y, p) in frame.enumerate_pixels() {
            assert_eq!(at(3, 1, x, y), p.0, "frame at {x},{y}");
        }
        // The gutters stay mid grey.
        assert_eq!(pic.get_pixel(4, 0).0, grey(128));
        assert_eq!(pic.get_pixel(0, 2).0, grey(128));
    }

    #[test]
    fn layers_of_other_sizes_are_refused() {
        let sp = two_superpixels();
        let scores: [f32; 2] = [0.0, 1.0];
        let short: [f32; 1] = [0.0];
        let mask = [true; 8];
        let frame = RgbImage::new(4, 2);
        let layers = CueLayers {
            superpixels: &sp,
            scores: [&scores, &scores, &short, &scores],
            masks: [&mask; 3],
            frame: &frame,
        };
        let err = cue_panels(&layers).unwrap_err();
        assert!(
            err.to_string().contains("1 values for 2 superpixels"),
            "{err}"
        );
        let err = cue_panels(&CueLayers {
            scores: [&scores; 4],
            masks: [&mask, &mask[..7], &mask],
            ..layers
        })
        .unwrap_err();
        assert!(err.to_string().contains("a mask has 7 pixels"), "{err}");
        let wide = RgbImage::new(5, 2);
        let err = cue_panels(&CueLayers {
            scores: [&scores; 4],
            frame: &wide,
            ..layers
        })
        .unwrap_err();
        assert!(err.to_string().contains("is 5x2 pixels"), "{err}");
    }
}
