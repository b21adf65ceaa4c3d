//! The look of a small robot's camera: what cheap camera modules do to a frame after the lens.
//!
//! Real small robots see the floor through Raspberry Pi camera modules, USB webcams and the
//! wide-angle modules of kits such as the JetBot. Their frames differ from a clean render in ways
//! that a colour model trained on clean renders takes for a different floor:
//!
//! - a **colour cast**: modules without an infrared filter (the Pi "NoIR" boards and many kit
//!   cameras) turn daylit and lamp-lit scenes pink to magenta (red and blue high, green low);
//!   a wrong automatic white balance turns them green or blue;
//! - an **exposure error** of the automatic exposure (a dark floor under a bright window);
//! - **motion blur** along the direction the image moved while the shutter was open;
//! - **JPEG compression** at the low qualities that fit a Wi-Fi stream.
//!
//! [`CameraLook::apply`] runs these in that order on a rendered 8-bit sRGB frame; the ground
//! truth (floor mask, depth) is untouched, as a real camera's blur does not move the floor.
//! Lens distortion and vignetting belong to the optics and stay in the renderer.

use crate::materials::{Rgb, linear_to_srgb, srgb_to_linear};
use crate::rng::Rng;
use image::RgbImage;
use image::codecs::jpeg::{JpegDecoder, JpegEncoder};
use serde::Serialize;

/// A colour cast of a camera module, as per-channel gains on linear RGB.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Cast {
    /// A module with a working infrared filter and white balance: no cast.
    Neutral,
    /// A module without an infrared filter: red and blue high, green low (pink to magenta).
    NoInfraredFilter,
    /// A white balance that settled too warm or too green: green high.
    Green,
    /// A white balance that settled too cold: blue high, red low.
    Blue,
}

/// Motion blur: the image slid `length_px` pixels along `angle_rad` (0 = to the right, counter-
/// clockwise positive in image coordinates with `v` down) while the shutter was open.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct MotionBlur {
    /// Length of the slide, pixels (below 1 has no effect).
    pub length_px: f32,
    /// Direction of the slide, radians.
    pub angle_rad: f32,
}

/// Everything a small robot's camera does to a frame after the lens.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CameraLook {
    /// The cast's kind (for metadata; the gains below carry it).
    pub cast: Cast,
    /// Gains on linear red, green and blue: the cast times the white balance's error.
    pub channel_gain: Rgb,
    /// Exposure error in stops (2^stops times the linear light); 0 = as the auto exposure chose.
    pub exposure_stops: f32,
    /// Motion blur, if the camera moved during the exposure.
    pub motion_blur: Option<MotionBlur>,
    /// JPEG quality the frame is compressed at (1..=100), or `None` for a lossless frame.
    pub jpeg_quality: Option<u8>,
}

impl Default for CameraLook {
    /// The identity: no cast, no exposure error, no blur, no compression.
    fn default() -> Self {
        Self {
            cast: Cast::Neutral,
            channel_gain: [1.0; 3],
            exposure_stops: 0.0,
            motion_blur: None,
            jpeg_quality: None,
        }
    }
}

impl CameraLook {
    /// A random look of a small robot's camera, drawn widely: a cast in about half the frames
    /// (most often the pink of a module without an infrared filter), an exposure error within
    /// ±0.8 stops, motion blur up to 12 pixels in a third of them, and JPEG quality 35–95 in
    /// nine in ten.
    pub fn random(rng: &mut Rng) -> Self {
        let r = |rng: &mut Rng, a: f64, b: f64| rng.range(a, b) as f32;
        let pick = rng.unit();
        let (cast, gain) = if pick < 0.5 {
            (Cast::Neutral, [1.0, 1.0, 1.0])
        } else if pick < 0.8 {
            let g = r(rng, 0.65, 0.9);
            (
                Cast::NoInfraredFilter,
                [r(rng, 1.15, 1.6), g, r(rng, 1.0, 1.35)],
            )
        } else if pick < 0.92 {
            (
                Cast::Green,
                [r(rng, 0.8, 0.95), r(rng, 1.1, 1.35), r(rng, 0.8, 0.95)],
            )
        } else {
            (Cast::Blue, [r(rng, 0.75, 0.9), 1.0, r(rng, 1.1, 1.35)])
        };
        // The white balance's own error on top of the cast, a few per cent per channel.
        let wb = [r(rng, 0.94, 1.06), 1.0, r(rng, 0.94, 1.06)];
        let channel_gain = [gain[0] * wb[0], gain[1] * wb[1], gain[2] * wb[2]];
        let exposure_stops = r(rng, -0.8, 0.8);
        let motion_blur = rng.chance(0.33).then(|| MotionBlur {
            length_px: r(rng, 1.5, 12.0),
            angle_rad: r(rng, 0.0, std::f64::consts::PI),
        });
        let jpeg_quality = rng.chance(0.9).then(|| rng.range(35.0, 95.0).round() as u8);
        Self {
            cast,
            channel_gain,
            exposure_stops,
            motion_blur,
            jpeg_quality,
        }
    }

    /// Applies the look to an 8-bit sRGB frame: cast and exposure (on linear light, clipped at
    /// white), motion blur, then a JPEG round trip. The same look on the same frame gives the
    /// same bytes.
    pub fn apply(&self, frame: &RgbImage) -> RgbImage {
        let mut out = self.tone(frame);
        if let Some(blur) = self.motion_blur {
            out = motion_blur(&out, blur);
        }
        if let Some(q) = self.jpeg_quality {
            out = jpeg_round_trip(&out, q);
        }
        out
    }

    /// Cast, white balance and exposure on linear light, through a table per channel.
    fn tone(&self, frame: &RgbImage) -> RgbImage {
        let scale = 2f32.powf(self.exposure_stops);
        let tables: [[u8; 256]; 3] = std::array::from_fn(|k| {
            std::array::from_fn(|level| {
                let linear = srgb_to_linear([level as f32 / 255.0; 3])[0];
                let lit = (linear * self.channel_gain[k] * scale).clamp(0.0, 1.0);
                (linear_to_srgb(lit) * 255.0).round() as u8
            })
        });
        let mut out = frame.clone();
        for px in out.pixels_mut() {
            for k in 0..3 {
                px.0[k] = tables[k][px.0[k] as usize];
            }
        }
        out
    }
}

/// The mean of the frame along a segment of `blur.length_px` pixels centred on each pixel, in
/// steps of at most one pixel, reading the nearest pixel (clamped at the border).
pub fn motion_blur(frame: &RgbImage, blur: MotionBlur) -> RgbImage {
    let steps = blur.length_px.ceil() as i32;
    if steps < 1 || blur.length_px < 1.0 {
        return frame.clone();
    }
    let (w, h) = (frame.width() as i32, frame.height() as i32);
    let (s, c) = blur.angle_rad.sin_cos();
    let offsets: Vec<(i32, i32)> = (0..=steps)
        .map(|i| {
            let t = blur.length_px * (i as f32 / steps as f32 - 0.5);
            ((t * c).round() as i32, (t * s).round() as i32)
        })
        .collect();
    let n = offsets.len() as u32;
    let mut out = RgbImage::new(w as u32, h as u32);
    for (x, y, px) in out.enumerate_pixels_mut() {
        let mut sum = [0u32; 3];
        for (dx, dy) in &offsets {
            let xx = (x as i32 + dx).clamp(0, w - 1) as u32;
            let yy = (y as i32 + dy).clamp(0, h - 1) as u32;
            let p = frame.get_pixel(xx, yy).0;
            for k in 0..3 {
                sum[k] += p[k] as u32;
            }
        }
        px.0 = sum.map(|v| ((v + n / 2) / n) as u8);
    }
    out
}

/// The frame encoded as JPEG at `quality` (clamped to 1..=100) and decoded again.
pub fn jpeg_round_trip(frame: &RgbImage, quality: u8) -> RgbImage {
    let mut bytes = Vec::new();
    let encoded = JpegEncoder::new_with_quality(&mut bytes, quality.clamp(1, 100))
        .encode_image(frame)
        .is_ok();
    let decoded = encoded
        .then(|| JpegDecoder::new(std::io::Cursor::new(&bytes)).ok())
        .flatten()
        .and_then(|d| image::DynamicImage::from_decoder(d).ok());
    // Encoding an in-memory RGB image cannot fail short of running out of memory; if it ever
    // did, the frame goes on uncompressed rather than lost.
    decoded.map_or_else(|| frame.clone(), |d| d.to_rgb8())
}

#[cfg(test)]
mod tests {
    use super::*;
    use image::Rgb as Px;

    fn grey(level: u8) -> RgbImage {
        RgbImage::from_pixel(32, 24, Px([level; 3]))
    }

    #[test]
    fn the_default_look_changes_nothing() {
        let mut rng = Rng::new(3);
        let frame = RgbImage::from_fn(40, 30, |x, y| {
            Px([(x * 6) as u8, (y * 8) as u8, rng.below(256) as u8])
        });
        assert_eq!(CameraLook::default().apply(&frame), frame);
    }

    #[test]
    fn a_missing_infrared_filter_turns_grey_pink() {
        let look = CameraLook {
            cast: Cast::NoInfraredFilter,
            channel_gain: [1.4, 0.75, 1.2],
            ..CameraLook::default()
        };
        let p = look.apply(&grey(128)).get_pixel(5, 5).0;
        // Linear 0.2159 (sRGB 128) times 1.4, 0.75, 1.2 is 0.3022, 0.1619, 0.2590 in linear
        // light, which is sRGB 149.37, 111.96, 139.21.
        assert_eq!(p, [149, 112, 139], "{p:?}");
    }

    #[test]
    fn one_stop_more_doubles_linear_light_and_clips_at_white() {
        let look = CameraLook {
            exposure_stops: 1.0,
            ..CameraLook::default()
        };
        // sRGB 100 is linear 0.1274; doubled 0.2549, sRGB 138.1.
        assert_eq!(look.apply(&grey(100)).get_pixel(0, 0).0, [138; 3]);
        assert_eq!(look.apply(&grey(240)).get_pixel(0, 0).0, [255; 3]);
    }

    #[test]
    fn horizontal_blur_spreads_a_vertical_line_over_its_length_only() {
        let mut frame = RgbImage::from_pixel(41, 5, Px([0; 3]));
        for y in 0..5 {
            frame.put_pixel(20, y, Px([255; 3]));
        }
        let blur = MotionBlur {
            length_px: 8.0,
            angle_rad: 0.0,
        };
        let out = motion_blur(&frame, blur);
        // Nine taps at offsets -4..=4: every pixel within 4 of the line sees it once.
        for x in 0..41u32 {
            let expected = if (16..=24).contains(&x) { 28 } else { 0 };
            assert_eq!(out.get_pixel(x, 2).0, [expected; 3], "column {x}");
        }
        // A vertical slide leaves a vertical line as it is.
        let vertical = MotionBlur {
            length_px: 8.0,
            angle_rad: std::f32::consts::FRAC_PI_2,
        };
        assert_eq!(motion_blur(&frame, vertical), frame);
    }

    #[test]
    fn lower_jpeg_quality_loses_more() {
        let mut rng = Rng::new(9);
        let frame = RgbImage::from_fn(64, 48, |x, y| {
            let n = rng.below(40) as u32;
            Px([(x * 3 + n) as u8, (y * 4 + n) as u8, ((x + y) * 2) as u8])
        });
        let error = |q| {
            let out = jpeg_round_trip(&frame, q);
            frame
                .as_raw()
                .iter()
                .zip(out.as_raw())
                .map(|(a, b)| (*a as f64 - *b as f64).abs())
                .sum::<f64>()
                / frame.as_raw().len() as f64
        };
        let (high, low) = (error(95), error(30));
        assert!(high < 3.0, "quality 95 mean error {high}");
        assert!(low > high * 1.5, "quality 30 {low} vs 95 {high}");
    }

    #[test]
    fn random_looks_are_seeded_and_varied() {
        let draw = |seed| {
            let mut rng = Rng::new(seed);
            (0..200)
                .map(|_| CameraLook::random(&mut rng))
                .collect::<Vec<_>>()
        };
        let looks = draw(5);
        assert_eq!(looks, draw(5));
        let count = |c: Cast| looks.iter().filter(|l| l.cast == c).count();
        assert!(
            count(Cast::NoInfraredFilter) > 40,
            "{}",
            count(Cast::NoInfraredFilter)
        );
        assert!(count(Cast::Neutral) > 70 && count(Cast::Green) > 5 && count(Cast::Blue) > 3);
        for l in looks.iter().filter(|l| l.cast == Cast::NoInfraredFilter) {
            assert!(l.channel_gain[0] > l.channel_gain[1] && l.channel_gain[2] > l.channel_gain[1]);
        }
        let blurred = looks.iter().filter(|l| l.motion_blur.is_some()).count();
        let jpeg = looks.iter().filter(|l| l.jpeg_quality.is_some()).count();
        assert!(
            (40..100).contains(&blurred) && jpeg > 160,
            "{blurred} {jpeg}"
        );
    }
}
