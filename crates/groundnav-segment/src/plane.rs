//! A single-channel `f32` image stored row-major: the working type of the filters.

/// A `width x height` grid of `f32` samples, row-major, row 0 at the top.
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

    /// The sample at column `x`, row `y` (panics when out of range; for tests and small loops).
    #[inline]
    pub fn at(&self, x: usize, y: usize) -> f32 {
        self.data[y * self.width + x]
    }

    /// Row `y` as a slice.
    #[inline]
    pub fn row(&self, y: usize) -> &[f32] {
        &self.data[y * self.width..(y + 1) * self.width]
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
