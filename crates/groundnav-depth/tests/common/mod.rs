//! Synthetic textures for the tests: band-limited, so that exact sub-pixel warps are known.
#![allow(dead_code)]

use groundnav_core::Plane;

/// A smooth random texture: a sum of sinusoids of wavelengths 6 to 40 pixels in various
/// directions, grey levels about 128 +- 100. Defined on the whole plane, so any warp of it is
/// known exactly.
pub fn texture(x: f64, y: f64) -> f64 {
    let mut state = 0x2545F491u64;
    let mut next = || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state % 10_000) as f64 / 10_000.0
    };
    let mut v = 0.0;
    for _ in 0..14 {
        let angle = next() * std::f64::consts::PI;
        let wavelength = 6.0 + 34.0 * next();
        let phase = next() * std::f64::consts::TAU;
        let k = std::f64::consts::TAU / wavelength;
        v += (k * (x * angle.cos() + y * angle.sin()) + phase).sin() * 14.0;
    }
    128.0 + v
}

/// `texture` sampled on a `w` x `h` grid after the map `(x, y) -> src(x, y)`: the returned
/// plane at pixel `p` shows the texture at `src(p)`.
pub fn render(w: usize, h: usize, src: impl Fn(f64, f64) -> (f64, f64)) -> Plane {
    Plane::from_fn(w, h, |x, y| {
        let (sx, sy) = src(x as f64, y as f64);
        texture(sx, sy) as f32
    })
}
