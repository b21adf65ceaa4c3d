//! Writes the cues of one frame as a picture, for people to look at.
//!
//! `cargo run --release -p groundnav-segment --example cues -- MODELS.json FRAME.png OUT.png`
//! writes one image of four panels, left to right: the SVM cue Wa, the position cue Wb, the
//! geometry cue Wc and the fused score (black 0, white 1, per superpixel), then a second row with
//! the generic mask, the first cut and the final cut (white = floor) and the frame itself.

use groundnav_segment::models::Models;
use groundnav_segment::pipeline::{PipelineParams, Segmenter};
use image::{Rgb, RgbImage};
use std::path::Path;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [models, frame, out] = args.as_slice() else {
        return Err("usage: cues MODELS.json FRAME.png OUT.png".into());
    };
    let models = Models::load(Path::new(models))?;
    let frame = image::open(frame)?.to_rgb8();
    let mut segmenter = Segmenter::new(models, PipelineParams::default())?;
    let seg = segmenter.segment(&frame)?;
    let [w, h] = seg.working_size;
    let labels = seg.superpixels.labels();
    let mut canvas = RgbImage::new(4 * w, 2 * h);
    let per_superpixel = [&seg.wa, &seg.wb, &seg.wc, &seg.fused];
    for (panel, values) in per_superpixel.iter().enumerate() {
        for y in 0..h {
            for x in 0..w {
                let v = values[labels[(y * w + x) as usize] as usize].clamp(0.0, 1.0);
                let g = (v * 255.0).round() as u8;
                canvas.put_pixel(panel as u32 * w + x, y, Rgb([g, g, g]));
            }
        }
    }
    let masks = [
        Some(&seg.generic_mask),
        seg.cut_masks.first(),
        seg.cut_masks.last(),
    ];
    for (panel, mask) in masks.iter().enumerate() {
        let Some(mask) = mask else { continue };
        for y in 0..h {
            for x in 0..w {
                let g = if mask[(y * w + x) as usize] { 255 } else { 0 };
                canvas.put_pixel(panel as u32 * w + x, h + y, Rgb([g, g, g]));
            }
        }
    }
    let working = image::imageops::resize(&frame, w, h, image::imageops::FilterType::Triangle);
    image::imageops::replace(&mut canvas, &working, 3 * w as i64, h as i64);
    canvas.save(out)?;
    Ok(())
}
