//! Colour conversions: sRGB to CIELAB (D65) through lookup tables, sRGB to HSV, and grey.
//!
//! The Lab conversion follows scikit-image's `rgb2lab` (sRGB primaries, D65 white point
//! `Xn = 0.95047, Yn = 1, Zn = 1.08883`, CIE 1976 L*a*b*). It is evaluated through two tables
//! with linear interpolation: the sRGB transfer curve (257 entries over 0..=255) and the CIE
//! `f(t)` curve (4097 entries over `t` in `[0, 1.25]`). The largest error against the closed
//! form is below 0.01 Lab units (tested).

use std::sync::OnceLock;

/// White point of D65, 2 degree observer (the one scikit-image uses).
const WHITE: [f32; 3] = [0.95047, 1.0, 1.08883];
/// sRGB (linear) to XYZ.
const RGB_TO_XYZ: [[f32; 3]; 3] = [
    [0.412453, 0.357580, 0.180423],
    [0.212671, 0.715160, 0.072169],
    [0.019334, 0.119193, 0.950227],
];
const F_TABLE_MAX: f32 = 1.25;
const F_TABLE_STEPS: usize = 4096;

/// Converts sRGB to CIELAB with lookup tables.
pub struct LabTable {
    linear: [f32; 257],
    f: Vec<f32>,
}

fn srgb_to_linear_exact(v: f64) -> f64 {
    if v <= 0.04045 {
        v / 12.92
    } else {
        ((v + 0.055) / 1.055).powf(2.4)
    }
}

fn cie_f_exact(t: f64) -> f64 {
    if t > 0.008856 {
        t.cbrt()
    } else {
        7.787 * t + 16.0 / 116.0
    }
}

impl LabTable {
    /// The process-wide table (built on first use, about 20 kB).
    pub fn get() -> &'static LabTable {
        static TABLE: OnceLock<LabTable> = OnceLock::new();
        TABLE.get_or_init(|| {
            let mut linear = [0f32; 257];
            for (i, v) in linear.iter_mut().enumerate() {
                *v = srgb_to_linear_exact(i.min(255) as f64 / 255.0) as f32;
            }
            let f = (0..=F_TABLE_STEPS + 1)
                .map(|i| cie_f_exact(i as f64 * F_TABLE_MAX as f64 / F_TABLE_STEPS as f64) as f32)
                .collect();
            LabTable { linear, f }
        })
    }

    #[inline]
    fn linear(&self, v: f32) -> f32 {
        let v = v.clamp(0.0, 255.0);
        let i = v as usize;
        let frac = v - i as f32;
        let a = self.linear[i];
        let b = self.linear[(i + 1).min(256)];
        a + frac * (b - a)
    }

    #[inline]
    fn f(&self, t: f32) -> f32 {
        let s = (t.max(0.0) * (F_TABLE_STEPS as f32 / F_TABLE_MAX)).min(F_TABLE_STEPS as f32);
        let i = s as usize;
        let frac = s - i as f32;
        let a = self.f[i];
        let b = self.f[i + 1];
        a + frac * (b - a)
    }

    /// CIELAB `[L, a, b]` of an sRGB colour given in `0.0..=255.0` per channel (fractional
    /// values, e.g. after blurring, are interpolated). L is in `0..=100`.
    #[inline]
    pub fn lab(&self, r: f32, g: f32, b: f32) -> [f32; 3] {
        let (r, g, b) = (self.linear(r), self.linear(g), self.linear(b));
        let m = &RGB_TO_XYZ;
        let x = (m[0][0] * r + m[0][1] * g + m[0][2] * b) / WHITE[0];
        let y = (m[1][0] * r + m[1][1] * g + m[1][2] * b) / WHITE[1];
        let z = (m[2][0] * r + m[2][1] * g + m[2][2] * b) / WHITE[2];
        let (fx, fy, fz) = (self.f(x), self.f(y), self.f(z));
        [116.0 * fy - 16.0, 500.0 * (fx - fy), 200.0 * (fy - fz)]
    }
}

/// CIELAB of an sRGB colour (`0..=255` per channel) by the closed form, in f64: the
/// reference the table is tested against.
#[cfg(test)]
pub fn lab_exact(r: f64, g: f64, b: f64) -> [f64; 3] {
    let lin = [r, g, b].map(|v| srgb_to_linear_exact(v / 255.0));
    let m = &RGB_TO_XYZ;
    let xyz: [f64; 3] = std::array::from_fn(|i| {
        (m[i][0] as f64 * lin[0] + m[i][1] as f64 * lin[1] + m[i][2] as f64 * lin[2])
            / WHITE[i] as f64
    });
    let f = xyz.map(cie_f_exact);
    [
        116.0 * f[1] - 16.0,
        500.0 * (f[0] - f[1]),
        200.0 * (f[1] - f[2]),
    ]
}

/// HSV of an sRGB colour with channels in `[0, 1]`, as scikit-image's `rgb2hsv`: hue in
/// `[0, 1)` (fraction of a turn, 0 = red), saturation and value in `[0, 1]`. Grey has hue 0
/// and saturation 0.
#[inline]
pub fn hsv(r: f32, g: f32, b: f32) -> [f32; 3] {
    let max = r.max(g).max(b);
    let min = r.min(g).min(b);
    let delta = max - min;
    let v = max;
    let s = if max > 0.0 { delta / max } else { 0.0 };
    let h = if delta <= 0.0 {
        0.0
    } else if max == r {
        // (g - b) / delta is in [-1, 1], where `rem_euclid(6.0)` is exactly "add 6 when
        // negative" (fmod returns x unchanged for |x| < 6); written out, it costs no call.
        let x = (g - b) / delta;
        (if x < 0.0 { x + 6.0 } else { x }) / 6.0
    } else if max == g {
        ((b - r) / delta + 2.0) / 6.0
    } else {
        ((r - g) / delta + 4.0) / 6.0
    };
    [if h >= 1.0 { 0.0 } else { h }, s, v]
}

/// Grey level in `[0, 1]` of an sRGB colour with channels in `0..=255`, with the ITU-R BT.601
/// weights OpenCV's `cvtColor(RGB2GRAY)` uses (0.299, 0.587, 0.114).
#[inline]
pub fn grey(r: u8, g: u8, b: u8) -> f32 {
    (0.299 * r as f32 + 0.587 * g as f32 + 0.114 * b as f32) / 255.0
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hsv_equals_the_rem_euclid_formula_on_every_colour_step() {
        let reference = |r: f32, g: f32, b: f32| -> [f32; 3] {
            let max = r.max(g).max(b);
            let min = r.min(g).min(b);
            let delta = max - min;
            let s = if max > 0.0 { delta / max } else { 0.0 };
            let h = if delta <= 0.0 {
                0.0
            } else if max == r {
                ((g - b) / delta).rem_euclid(6.0) / 6.0
            } else if max == g {
                ((b - r) / delta + 2.0) / 6.0
            } else {
                ((r - g) / delta + 4.0) / 6.0
            };
            [if h >= 1.0 { 0.0 } else { h }, s, max]
        };
        for r in (0..=255u32).step_by(3) {
            for g in (0..=255u32).step_by(5) {
                for b in 0..=255u32 {
                    let (r, g, b) = (r as f32 / 255.0, g as f32 / 255.0, b as f32 / 255.0);
                    let (a, e) = (hsv(r, g, b), reference(r, g, b));
                    assert_eq!(a.map(f32::to_bits), e.map(f32::to_bits), "{r} {g} {b}");
                }
            }
        }
    }

    #[test]
    fn lab_table_matches_closed_form() {
        let t = LabTable::get();
        let mut worst = 0f64;
        for r in (0..=255).step_by(5) {
            for g in (0..=255).step_by(5) {
                for b in (0..=255).step_by(5) {
                    let fast = t.lab(r as f32, g as f32, b as f32);
                    let exact = lab_exact(r as f64, g as f64, b as f64);
                    for i in 0..3 {
                        worst = worst.max((fast[i] as f64 - exact[i]).abs());
                    }
                }
            }
        }
        assert!(worst < 0.01, "worst Lab error {worst}");
    }

    #[test]
    fn lab_known_colours() {
        // White is L=100, a=b=0; black is 0; pure sRGB red is about (53.24, 80.09, 67.20).
        let w = lab_exact(255.0, 255.0, 255.0);
        assert!((w[0] - 100.0).abs() < 1e-3 && w[1].abs() < 1e-2 && w[2].abs() < 1e-2);
        let k = lab_exact(0.0, 0.0, 0.0);
        assert!(k[0].abs() < 1e-9);
        let red = lab_exact(255.0, 0.0, 0.0);
        assert!((red[0] - 53.24).abs() < 0.05, "{red:?}");
        assert!((red[1] - 80.09).abs() < 0.1, "{red:?}");
        assert!((red[2] - 67.20).abs() < 0.1, "{red:?}");
    }

    #[test]
    fn hsv_known_colours() {
        assert_eq!(hsv(1.0, 0.0, 0.0), [0.0, 1.0, 1.0]);
        let g = hsv(0.0, 1.0, 0.0);
        assert!((g[0] - 1.0 / 3.0).abs() < 1e-6 && g[1] == 1.0 && g[2] == 1.0);
        let b = hsv(0.0, 0.0, 0.5);
        assert!((b[0] - 2.0 / 3.0).abs() < 1e-6 && b[1] == 1.0 && b[2] == 0.5);
        assert_eq!(hsv(0.3, 0.3, 0.3), [0.0, 0.0, 0.3]);
        let m = hsv(1.0, 0.0, 1.0); // magenta: 300 degrees
        assert!((m[0] - 5.0 / 6.0).abs() < 1e-6);
    }
}
