//! Single-channel `f32` images stored row-major (grey levels in `0..=255`, or any per-pixel
//! quantity): the working type of the segmentation's filters and of the optical flow.

use image::{GrayImage, RgbImage};

/// A `width x height` grid of `f32` samples, row-major, row 0 at the top.
///
/// The fields are public for the filters that build and walk planes directly; the accessors
/// ([`Plane::width`], [`Plane::data`], ...) give the same values.
#[derive(Debug, Clone, PartialEq)]
pub struct Plane {
    /// Width, pixels.
    pub width: usize,
    /// Height, pixels.
    pub height: usize,
    /// `width * height` samples, row-major.
    pub data: Vec<f32>,
}

impl Plane {
    /// A plane of zeros.
    pub fn zeros(width: usize, height: usize) -> Self {
        Self {
            width,
            height,
            data: vec![0.0; width * height],
        }
    }

    /// A plane of `width` x `height` pixels, all `value`.
    pub fn filled(width: usize, height: usize, value: f32) -> Self {
        Self {
            width,
            height,
            data: vec![value; width * height],
        }
    }

    /// Wraps row-major data; `None` when `data.len() != width * height`.
    pub fn from_vec(width: usize, height: usize, data: Vec<f32>) -> Option<Self> {
        (data.len() == width * height).then_some(Self {
            width,
            height,
            data,
        })
    }

    /// A plane whose pixel `(x, y)` is `f(x, y)`.
    pub fn from_fn(width: usize, height: usize, mut f: impl FnMut(usize, usize) -> f32) -> Self {
        let mut data = Vec::with_capacity(width * height);
        for y in 0..height {
            for x in 0..width {
                data.push(f(x, y));
            }
        }
        Self {
            width,
            height,
            data,
        }
    }

    /// The grey levels of an 8-bit grey image (`0..=255`).
    pub fn from_gray(img: &GrayImage) -> Self {
        let data = img.as_raw().iter().map(|&g| g as f32).collect();
        Self {
            width: img.width() as usize,
            height: img.height() as usize,
            data,
        }
    }

    /// The grey levels of an 8-bit RGB image with OpenCV's `COLOR_RGB2GRAY` weights
    /// (ITU-R BT.601: `0.299 R + 0.587 G + 0.114 B`), unrounded.
    pub fn from_rgb(img: &RgbImage) -> Self {
        let data = img
            .pixels()
            .map(|p| 0.299 * p.0[0] as f32 + 0.587 * p.0[1] as f32 + 0.114 * p.0[2] as f32)
            .collect();
        Self {
            width: img.width() as usize,
            height: img.height() as usize,
            data,
        }
    }

    /// Width in pixels.
    #[inline]
    pub fn width(&self) -> usize {
        self.width
    }

    /// Height in pixels.
    #[inline]
    pub fn height(&self) -> usize {
        self.height
    }

    /// All values, row by row.
    #[inline]
    pub fn data(&self) -> &[f32] {
        &self.data
    }

    /// All values, row by row, mutable.
    #[inline]
    pub fn data_mut(&mut self) -> &mut [f32] {
        &mut self.data
    }

    /// Row `y` as a slice.
    #[inline]
    pub fn row(&self, y: usize) -> &[f32] {
        &self.data[y * self.width..(y + 1) * self.width]
    }

    /// The sample at column `x`, row `y`; panics outside the plane (callers index inside
    /// their own loops).
    #[inline]
    pub fn at(&self, x: usize, y: usize) -> f32 {
        self.data[y * self.width + x]
    }

    /// Bilinear sample at `(x, y)` (pixels), clamping to the border.
    #[inline]
    pub fn sample(&self, x: f32, y: f32) -> f32 {
        let xf = x.clamp(0.0, (self.width - 1) as f32);
        let yf = y.clamp(0.0, (self.height - 1) as f32);
        let x0 = (xf.floor() as usize).min(self.width.saturating_sub(2));
        let y0 = (yf.floor() as usize).min(self.height.saturating_sub(2));
        let x1 = (x0 + 1).min(self.width - 1);
        let y1 = (y0 + 1).min(self.height - 1);
        let ax = xf - x0 as f32;
        let ay = yf - y0 as f32;
        let top = self.at(x0, y0) * (1.0 - ax) + self.at(x1, y0) * ax;
        let bottom = self.at(x0, y1) * (1.0 - ax) + self.at(x1, y1) * ax;
        top * (1.0 - ay) + bottom * ay
    }

    /// The plane as an 8-bit grey image, values rounded and clamped to `0..=255`.
    pub fn to_gray(&self) -> GrayImage {
        GrayImage::from_fn(self.width as u32, self.height as u32, |x, y| {
            image::Luma([self.at(x as usize, y as usize).round().clamp(0.0, 255.0) as u8])
        })
    }

    /// Averages `factor x factor` blocks (the last partial row/column of blocks is dropped);
    /// `factor = 1` returns a copy.
    pub fn downsample(&self, factor: usize) -> Plane {
        if factor <= 1 {
            return self.clone();
        }
        let w = self.width / factor;
        let h = self.height / factor;
        let mut out = Plane::zeros(w, h);
        let inv = 1.0 / (factor * factor) as f32;
        for y in 0..h {
            for dy in 0..factor {
                let src = self.row(y * factor + dy);
                let dst = &mut out.data[y * w..(y + 1) * w];
                // Each block row's samples are summed first (the same sum, with the block
                // length known to the compiler, so the loop unrolls and vectorises).
                if factor == 2 {
                    for (d, s) in dst.iter_mut().zip(src.chunks_exact(2)) {
                        *d += [s[0], s[1]].iter().sum::<f32>();
                    }
                } else {
                    for (d, s) in dst.iter_mut().zip(src.chunks_exact(factor)) {
                        *d += s.iter().sum::<f32>();
                    }
                }
            }
            for d in &mut out.data[y * w..(y + 1) * w] {
                *d *= inv;
            }
        }
        out
    }
}
