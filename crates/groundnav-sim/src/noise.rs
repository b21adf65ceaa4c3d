//! Procedural noise for textures: hashed value noise and band-limited fractal sums.
//!
//! Every function is a pure function of its inputs and a 32-bit seed, so a texture looks the same
//! from both frames of a pair and from every pose of a drive. Fractal sums take the pixel's
//! footprint (the size of a pixel on the surface, in the texture's units) and drop octaves finer
//! than it, replacing them by their mean: a cheap form of mip-mapping that keeps distant floors
//! from turning into aliased salt and pepper.

#[inline]
fn hash2(x: i32, y: i32, seed: u32) -> u32 {
    let mut h = (x as u32).wrapping_mul(0x27d4_eb2d)
        ^ (y as u32).wrapping_mul(0x1656_67b1)
        ^ seed.wrapping_mul(0x9e37_79b9);
    h ^= h >> 15;
    h = h.wrapping_mul(0x2c1b_3c6d);
    h ^= h >> 12;
    h = h.wrapping_mul(0x297a_2d39);
    h ^= h >> 15;
    h
}

/// A hash of an integer lattice point to `[0, 1)`.
#[inline]
pub fn hash01(x: i32, y: i32, seed: u32) -> f32 {
    (hash2(x, y, seed) >> 8) as f32 * (1.0 / (1u32 << 24) as f32)
}

#[inline]
fn smooth(t: f32) -> f32 {
    t * t * (3.0 - 2.0 * t)
}

/// `x.floor()` without the library call: without SSE4.1 (the baseline x86-64 target) `floor`
/// is a function call, and value noise calls it twice per octave per pixel. Equal to
/// `x.floor()` for every input except that `-0.0` gives `0.0`.
#[inline]
pub fn floor_fast(x: f32) -> f32 {
    // Beyond 2^23 every f32 is an integer (and NaN stays NaN).
    if x.abs() < 8_388_608.0 {
        let t = x as i32 as f32;
        if t > x { t - 1.0 } else { t }
    } else {
        x
    }
}

/// Value noise in `[0, 1)` at `(x, y)` with features of size 1.
#[inline]
pub fn value2(x: f32, y: f32, seed: u32) -> f32 {
    value2_with(x, y, seed, corner_hashes)
}

/// [`hash01`] of the four lattice corners `(xi, yi)`, `(xi + 1, yi)`, `(xi, yi + 1)` and
/// `(xi + 1, yi + 1)`, in that order.
#[inline(always)]
fn corner_hashes(xi: i32, yi: i32, seed: u32) -> [f32; 4] {
    [
        hash01(xi, yi, seed),
        hash01(xi.wrapping_add(1), yi, seed),
        hash01(xi, yi.wrapping_add(1), seed),
        hash01(xi.wrapping_add(1), yi.wrapping_add(1), seed),
    ]
}

/// [`corner_hashes`] with the four hashes computed side by side in the lanes of one SSE
/// register (32-bit multiplies need SSE4.1, which AVX2 implies). Integer arithmetic and exact
/// conversions (every hash is below 2^24 after the shift), so the same bits as the scalar code.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
fn corner_hashes_avx2(xi: i32, yi: i32, seed: u32) -> [f32; 4] {
    use std::arch::x86_64::*;
    let (x1, y1) = (xi.wrapping_add(1), yi.wrapping_add(1));
    let xs = _mm_setr_epi32(xi, x1, xi, x1);
    let ys = _mm_setr_epi32(yi, yi, y1, y1);
    let k = |c: u32| _mm_set1_epi32(c as i32);
    let mut h = _mm_xor_si128(
        _mm_xor_si128(
            _mm_mullo_epi32(xs, k(0x27d4_eb2d)),
            _mm_mullo_epi32(ys, k(0x1656_67b1)),
        ),
        k(seed.wrapping_mul(0x9e37_79b9)),
    );
    h = _mm_xor_si128(h, _mm_srli_epi32::<15>(h));
    h = _mm_mullo_epi32(h, k(0x2c1b_3c6d));
    h = _mm_xor_si128(h, _mm_srli_epi32::<12>(h));
    h = _mm_mullo_epi32(h, k(0x297a_2d39));
    h = _mm_xor_si128(h, _mm_srli_epi32::<15>(h));
    let f = _mm_mul_ps(
        _mm_cvtepi32_ps(_mm_srli_epi32::<8>(h)),
        _mm_set1_ps(1.0 / (1u32 << 24) as f32),
    );
    let mut out = [0.0f32; 4];
    // SAFETY: `out` has room for the four lanes; the store is unaligned.
    unsafe { _mm_storeu_ps(out.as_mut_ptr(), f) };
    out
}

/// [`value2`] with the corner hashes from `corners` (the scalar or the vector version).
#[inline(always)]
fn value2_with(x: f32, y: f32, seed: u32, corners: impl Fn(i32, i32, u32) -> [f32; 4]) -> f32 {
    let (xf, yf) = (floor_fast(x), floor_fast(y));
    let (xi, yi) = (xf as i32, yf as i32);
    let (tx, ty) = (smooth(x - xf), smooth(y - yf));
    let [a, b, c, d] = corners(xi, yi, seed);
    let top = a + (b - a) * tx;
    let bottom = c + (d - c) * tx;
    top + (bottom - top) * ty
}

/// Fractal sum of value noise, in `[0, 1)`, mean 0.5: `octaves` octaves starting at feature
/// size 1, each half the size and `gain` times the amplitude of the one before. Octaves whose
/// features are smaller than `footprint` fade to their mean.
///
/// On x86-64 processors with AVX2 the four corner hashes of each octave are computed in one
/// vector register; the result is bit-identical to the scalar code.
pub fn fbm2(x: f32, y: f32, seed: u32, octaves: u32, gain: f32, footprint: f32) -> f32 {
    #[cfg(target_arch = "x86_64")]
    {
        #[target_feature(enable = "avx2")]
        fn with_avx2(x: f32, y: f32, seed: u32, octaves: u32, gain: f32, footprint: f32) -> f32 {
            if let Some(v) = fbm2_octave_lanes(x, y, seed, octaves, gain, footprint) {
                return v;
            }
            fbm2_with(x, y, seed, octaves, gain, footprint, |xi, yi, s| {
                corner_hashes_avx2(xi, yi, s)
            })
        }
        if std::is_x86_feature_detected!("avx2") {
            // SAFETY: the processor supports AVX2 (checked just above), the only requirement
            // of calling a `target_feature` function.
            return unsafe { with_avx2(x, y, seed, octaves, gain, footprint) };
        }
    }
    fbm2_with(x, y, seed, octaves, gain, footprint, corner_hashes)
}

/// [`fbm2`] with up to 8 octaves' value noise computed at once, one octave per lane of an AVX2
/// register: every lane performs the scalar code's operations in the scalar code's order (no
/// FMA), and the octaves are then summed one by one as in [`fbm2_with`], so the result has the
/// same bits. `None` (use the scalar loop) for more than 8 octaves, or when a noise coordinate
/// is so large (or NaN) that the vector float-to-integer conversion would differ from Rust's
/// saturating `as i32`.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn fbm2_octave_lanes(
    x: f32,
    y: f32,
    seed: u32,
    octaves: u32,
    gain: f32,
    footprint: f32,
) -> Option<f32> {
    use std::arch::x86_64::*;
    const LANES: usize = 8;
    if octaves as usize > LANES {
        return None;
    }
    let (mut px, mut py, mut seeds) = ([0.0f32; LANES], [0.0f32; LANES], [0u32; LANES]);
    let mut freq = 1.0f32;
    for o in 0..octaves {
        let i = o as usize;
        px[i] = x * freq + o as f32 * 17.31;
        py[i] = y * freq - o as f32 * 9.73;
        seeds[i] = seed.wrapping_add(o * 101).wrapping_mul(0x9e37_79b9);
        // Far inside i32's range, where truncation cannot saturate (NaN fails too).
        if !(px[i].abs() < 1e9 && py[i].abs() < 1e9) {
            return None;
        }
        freq *= 2.0;
    }
    // SAFETY: the arrays hold the 8 lanes of each unaligned load.
    let (vx, vy, vseed) = unsafe {
        (
            _mm256_loadu_ps(px.as_ptr()),
            _mm256_loadu_ps(py.as_ptr()),
            _mm256_loadu_si256(seeds.as_ptr().cast()),
        )
    };
    // floor_fast, lane by lane.
    let floor = |v: __m256| {
        let abs = _mm256_andnot_ps(_mm256_set1_ps(-0.0), v);
        let small = _mm256_cmp_ps::<_CMP_LT_OQ>(abs, _mm256_set1_ps(8_388_608.0));
        let t = _mm256_cvtepi32_ps(_mm256_cvttps_epi32(v));
        let above = _mm256_cmp_ps::<_CMP_GT_OQ>(t, v);
        let t = _mm256_blendv_ps(t, _mm256_sub_ps(t, _mm256_set1_ps(1.0)), above);
        _mm256_blendv_ps(v, t, small)
    };
    let smooth = |t: __m256| {
        _mm256_mul_ps(
            _mm256_mul_ps(t, t),
            _mm256_sub_ps(_mm256_set1_ps(3.0), _mm256_mul_ps(_mm256_set1_ps(2.0), t)),
        )
    };
    let (xf, yf) = (floor(vx), floor(vy));
    let (xi, yi) = (_mm256_cvttps_epi32(xf), _mm256_cvttps_epi32(yf));
    let (tx, ty) = (smooth(_mm256_sub_ps(vx, xf)), smooth(_mm256_sub_ps(vy, yf)));
    let one = _mm256_set1_epi32(1);
    let (x1, y1) = (_mm256_add_epi32(xi, one), _mm256_add_epi32(yi, one));
    let k = |c: u32| _mm256_set1_epi32(c as i32);
    let (hx0, hx1) = (
        _mm256_mullo_epi32(xi, k(0x27d4_eb2d)),
        _mm256_mullo_epi32(x1, k(0x27d4_eb2d)),
    );
    let (hy0, hy1) = (
        _mm256_mullo_epi32(yi, k(0x1656_67b1)),
        _mm256_mullo_epi32(y1, k(0x1656_67b1)),
    );
    let hash01 = |hx: __m256i, hy: __m256i| {
        let mut h = _mm256_xor_si256(_mm256_xor_si256(hx, hy), vseed);
        h = _mm256_xor_si256(h, _mm256_srli_epi32::<15>(h));
        h = _mm256_mullo_epi32(h, k(0x2c1b_3c6d));
        h = _mm256_xor_si256(h, _mm256_srli_epi32::<12>(h));
        h = _mm256_mullo_epi32(h, k(0x297a_2d39));
        h = _mm256_xor_si256(h, _mm256_srli_epi32::<15>(h));
        _mm256_mul_ps(
            _mm256_cvtepi32_ps(_mm256_srli_epi32::<8>(h)),
            _mm256_set1_ps(1.0 / (1u32 << 24) as f32),
        )
    };
    let (a, b) = (hash01(hx0, hy0), hash01(hx1, hy0));
    let (c, d) = (hash01(hx0, hy1), hash01(hx1, hy1));
    let lerp =
        |p: __m256, q: __m256, t: __m256| _mm256_add_ps(p, _mm256_mul_ps(_mm256_sub_ps(q, p), t));
    let n = lerp(lerp(a, b, tx), lerp(c, d, tx), ty);
    let mut noise = [0.0f32; LANES];
    // SAFETY: `noise` has room for the 8 lanes; the store is unaligned.
    unsafe { _mm256_storeu_ps(noise.as_mut_ptr(), n) };
    // The sum, octave by octave, exactly as in `fbm2_with`.
    let mut acc = OctaveSum::new();
    for &n in &noise[..octaves as usize] {
        acc.add(footprint, gain, |_| n);
    }
    Some(acc.value())
}

/// fbm's running sum over the octaves, one [`OctaveSum::add`] per octave in order: shared by
/// the scalar and the 8-lane variant, so that both round every operation the same way.
struct OctaveSum {
    sum: f32,
    norm: f32,
    freq: f32,
    amp: f32,
}

impl OctaveSum {
    fn new() -> Self {
        Self {
            sum: 0.0,
            norm: 0.0,
            freq: 1.0,
            amp: 1.0,
        }
    }

    /// Adds the next octave; `noise(freq)` is its value noise in `[0, 1]` at that octave's
    /// frequency, evaluated only when the pixel resolves part of the octave.
    #[inline(always)]
    fn add(&mut self, footprint: f32, gain: f32, noise: impl FnOnce(f32) -> f32) {
        // Fraction of this octave that the pixel resolves: 1 when features span >= 2 pixels.
        let resolved = (1.0 - (footprint * self.freq - 0.5) * 2.0).clamp(0.0, 1.0);
        if resolved > 0.0 {
            self.sum += self.amp * (0.5 + (noise(self.freq) - 0.5) * resolved);
        } else {
            self.sum += self.amp * 0.5;
        }
        self.norm += self.amp;
        self.freq *= 2.0;
        self.amp *= gain;
    }

    /// The normalised sum.
    fn value(&self) -> f32 {
        self.sum / self.norm
    }
}

/// [`fbm2`] with the corner hashes of each octave from `corners`.
#[inline(always)]
fn fbm2_with(
    x: f32,
    y: f32,
    seed: u32,
    octaves: u32,
    gain: f32,
    footprint: f32,
    corners: impl Fn(i32, i32, u32) -> [f32; 4] + Copy,
) -> f32 {
    let mut acc = OctaveSum::new();
    for o in 0..octaves {
        acc.add(footprint, gain, |freq| {
            value2_with(
                x * freq + o as f32 * 17.31,
                y * freq - o as f32 * 9.73,
                seed.wrapping_add(o * 101),
                corners,
            )
        });
    }
    acc.value()
}

/// Antialiased line coverage: 1 inside a line of half-width `half_width` centred on 0 in `d`,
/// 0 outside, blended over one `footprint`.
#[inline]
pub fn line_coverage(d: f32, half_width: f32, footprint: f32) -> f32 {
    let w = footprint.max(1e-4);
    (((half_width - d.abs()) / w) + 0.5).clamp(0.0, 1.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn floor_fast_is_floor() {
        let mut x = -70_000.0f32;
        while x < 70_000.0 {
            for v in [x, x + 0.25, x + 0.5, x + 0.999, -x - 0.001] {
                assert_eq!(floor_fast(v), v.floor(), "{v}");
            }
            x += 13.7;
        }
        for v in [1e9f32, -1e9, 8_388_607.5, -8_388_607.5, f32::MAX, f32::MIN] {
            assert_eq!(floor_fast(v), v.floor(), "{v}");
        }
        assert!(floor_fast(f32::NAN).is_nan());
    }

    #[cfg(target_arch = "x86_64")]
    #[test]
    fn vector_corner_hashes_equal_the_scalar_ones() {
        if !std::is_x86_feature_detected!("avx2") {
            return;
        }
        let mut rng = crate::rng::Rng::new(3);
        for _ in 0..10_000 {
            let x = rng.range(-1e6, 1e6) as i32;
            let y = rng.range(-1e6, 1e6) as i32;
            let seed = (rng.unit() * u32::MAX as f64) as u32;
            // SAFETY: AVX2 is supported (checked above).
            let v = unsafe { corner_hashes_avx2(x, y, seed) };
            assert_eq!(
                v.map(f32::to_bits),
                corner_hashes(x, y, seed).map(f32::to_bits)
            );
        }
        // And the whole fractal sum (one octave per lane), scalar against the dispatched one,
        // for every octave count up to beyond the 8 lanes, and large coordinates.
        for i in 0..20_000 {
            let scale = [1.0f32, 250.0, 1e5, 3e8][i % 4];
            let x = rng.range(-1.0, 1.0) as f32 * scale;
            let y = rng.range(-1.0, 1.0) as f32 * scale;
            let octaves = 1 + (i % 10) as u32;
            let fp = (i % 13) as f32 * 0.01;
            let scalar = fbm2_with(x, y, 9, octaves, 0.55, fp, corner_hashes);
            assert_eq!(fbm2(x, y, 9, octaves, 0.55, fp).to_bits(), scalar.to_bits());
        }
    }

    #[test]
    fn value_noise_is_continuous_and_in_range() {
        let mut prev = value2(0.0, 0.3, 7);
        for i in 1..1000 {
            let v = value2(i as f32 * 0.01, 0.3, 7);
            assert!((0.0..1.0).contains(&v));
            assert!((v - prev).abs() < 0.05, "jump at {i}");
            prev = v;
        }
        // At lattice points it equals the hash.
        assert_eq!(value2(3.0, 4.0, 7), hash01(3, 4, 7));
    }

    #[test]
    fn unresolved_octaves_fade_to_the_mean() {
        // With a footprint far larger than every feature, the sum is exactly its mean.
        assert!((fbm2(1.3, 2.7, 1, 5, 0.5, 100.0) - 0.5).abs() < 1e-6);
        // With a tiny footprint it varies.
        let vals: Vec<f32> = (0..50)
            .map(|i| fbm2(i as f32 * 0.37, 0.0, 1, 5, 0.5, 0.0))
            .collect();
        let spread = vals.iter().cloned().fold(0.0f32, f32::max)
            - vals.iter().cloned().fold(1.0f32, f32::min);
        assert!(spread > 0.2);
    }

    #[test]
    fn line_coverage_is_one_inside_zero_outside() {
        assert_eq!(line_coverage(0.0, 0.01, 0.001), 1.0);
        assert_eq!(line_coverage(0.05, 0.01, 0.001), 0.0);
        let edge = line_coverage(0.01, 0.01, 0.002);
        assert!((edge - 0.5).abs() < 1e-6);
    }
}
