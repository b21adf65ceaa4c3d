//! Segments the floor of one image and writes the mask.
//!
//! Run with: cargo run --release -p groundnav-segment --example segment_frame -- IMAGE [MASK_OUT] [MODELS]
//!
//! `MASK_OUT` (default `mask.png`) is an 8-bit PNG at the image's size, 255 = floor. `MODELS`
//! is a model file written by `groundnav train`; the default, `models/segment-models.json`, is
//! the one the `groundnav` binary embeds (run from the repository root).

use groundnav_core::image_io::{DecodeLimits, read_file};
use groundnav_segment::{Models, PipelineParams, Segmenter};
use std::path::Path;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let Some(image_path) = args.first() else {
        return Err("usage: segment_frame IMAGE [MASK_OUT] [MODELS]".into());
    };
    let mask_path = args.get(1).map_or("mask.png", String::as_str);
    let models_path = args
        .get(2)
        .map_or("models/segment-models.json", String::as_str);

    let models = Models::load(Path::new(models_path))?;
    let mut segmenter = Segmenter::new(models, PipelineParams::default())?;
    let frame = read_file(Path::new(image_path), &DecodeLimits::default())?.to_rgb8();
    let seg = segmenter.segment(&frame)?;

    let pixels = seg
        .mask
        .iter()
        .map(|&floor| if floor { 255 } else { 0 })
        .collect();
    let mask = image::GrayImage::from_raw(seg.width, seg.height, pixels).ok_or("mask size")?;
    mask.save(mask_path)?;
    println!(
        "{image_path}: {:.1} % floor, {:.1} ms; mask written to {mask_path}",
        100.0 * seg.ground_fraction,
        seg.timings.total_ms
    );
    Ok(())
}
