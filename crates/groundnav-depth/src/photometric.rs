//! Photometric consistency of a flow: how well the second frame, sampled where the flow says
//! each pixel of the first frame went, reproduces the first frame.
//!
//! The residual of pixel `x` is `|frame0(x) - frame1(x + flow(x))|` (grey levels, bilinear
//! sampling); [`window_residual`] averages it over a square window. A flow that matches the
//! frames leaves only noise and interpolation error (a few grey levels on the simulator's
//! frames); a wrong flow on textured surfaces leaves the texture's contrast.

use crate::flow::FlowField;
use groundnav_core::Plane;
use rayon::prelude::*;

/// The per-pixel warped residual `|frame0(x) - frame1(x + flow(x))|`, grey levels; NaN where
/// `x + flow(x)` falls outside `frame1` (no residual can be measured there).
///
/// All three inputs must have the same size (the caller checks it; a mismatch panics).
pub fn warped_residual(frame0: &Plane, frame1: &Plane, flow: &FlowField) -> Plane {
    let (w, h) = (frame0.width(), frame0.height());
    assert_eq!(
        (frame1.width(), frame1.height()),
        (w, h),
        "frame sizes differ"
    );
    assert_eq!((flow.width(), flow.height()), (w, h), "flow size differs");
    let (xmax, ymax) = ((w - 1) as f32, (h - 1) as f32);
    let mut data = vec![f32::NAN; w * h];
    data.par_chunks_mut(w).enumerate().for_each(|(y, row)| {
        for (x, r) in row.iter_mut().enumerate() {
            let [u, v] = flow.at(x, y);
            let (x1, y1) = (x as f32 + u, y as f32 + v);
            if x1 >= 0.0 && y1 >= 0.0 && x1 <= xmax && y1 <= ymax {
                *r = (frame0.at(x, y) - frame1.sample(x1, y1)).abs();
            }
        }
    });
    Plane::from_vec(w, h, data).expect("sizes match")
}

/// The mean of `values` over the `(2 radius + 1)²` window around each pixel, ignoring NaN
/// pixels and the part of the window outside the plane; NaN where the whole window is NaN.
/// Same units as `values`.
pub fn window_mean(values: &Plane, radius: usize) -> Plane {
    let (w, h) = (values.width(), values.height());
    // Integral images of the finite values and of their count, `(w + 1) x (h + 1)`.
    let stride = w + 1;
    let mut sum = vec![0f64; stride * (h + 1)];
    let mut count = vec![0u32; stride * (h + 1)];
    for y in 0..h {
        let (mut rs, mut rc) = (0f64, 0u32);
        for x in 0..w {
            let v = values.at(x, y);
            if v.is_finite() {
                rs += v as f64;
                rc += 1;
            }
            let i = (y + 1) * stride + x + 1;
            sum[i] = sum[i - stride] + rs;
            count[i] = count[i - stride] + rc;
        }
    }
    let mut data = vec![f32::NAN; w * h];
    data.par_chunks_mut(w).enumerate().for_each(|(y, row)| {
        let (y0, y1) = (y.saturating_sub(radius), (y + radius + 1).min(h));
        for (x, out) in row.iter_mut().enumerate() {
            let (x0, x1) = (x.saturating_sub(radius), (x + radius + 1).min(w));
            let at = |yy: usize, xx: usize| (sum[yy * stride + xx], count[yy * stride + xx]);
            let (s11, c11) = at(y1, x1);
            let (s01, c01) = at(y0, x1);
            let (s10, c10) = at(y1, x0);
            let (s00, c00) = at(y0, x0);
            let n = c11 + c00 - c01 - c10;
            if n > 0 {
                *out = ((s11 - s01 - s10 + s00) / n as f64) as f32;
            }
        }
    });
    Plane::from_vec(w, h, data).expect("sizes match")
}

/// [`warped_residual`] averaged over the `(2 radius + 1)²` window around each pixel
/// ([`window_mean`]), grey levels; NaN where no pixel of the window lands inside `frame1`.
pub fn window_residual(frame0: &Plane, frame1: &Plane, flow: &FlowField, radius: usize) -> Plane {
    window_mean(&warped_residual(frame0, frame1, flow), radius)
}

/// The window residual of a flow and how distinct it is along the epipolar line.
#[derive(Debug, Clone)]
pub struct Distinctness {
    /// [`window_residual`] of the flow, grey levels (NaN where unmeasurable).
    pub residual: Plane,
    /// `min(R(f + s e), R(f - s e)) - R(f)`: how much the window residual grows when the match
    /// is moved by `shift_px` either way along the epipolar direction `e`, grey levels (NaN where
    /// unmeasurable). Near 0 (or negative) where the frames cannot tell the match from its
    /// neighbours along the line the depth is read from (untextured surfaces, texture parallel
    /// to the epipolar line): there the flow, and the depth, is what the prior said.
    pub margin: Plane,
}

/// [`Distinctness`] of `flow` between `frame0` and `frame1`: window residuals over
/// `(2 radius + 1)²` windows of the flow and of the flow moved by `± shift_px` along the unit
/// epipolar directions `dirs` (one `[ex, ey]` per pixel of `frame0`, row-major).
///
/// All inputs must have the same size (a mismatch panics).
pub fn distinctness(
    frame0: &Plane,
    frame1: &Plane,
    flow: &FlowField,
    dirs: &[[f32; 2]],
    shift_px: f32,
    radius: usize,
) -> Distinctness {
    let (w, h) = (frame0.width(), frame0.height());
    assert_eq!(dirs.len(), w * h, "one direction per pixel");
    let shifted = |sign: f32| {
        let data = flow
            .data()
            .iter()
            .zip(dirs)
            .map(|(&[u, v], &[ex, ey])| [u + sign * shift_px * ex, v + sign * shift_px * ey])
            .collect();
        FlowField::from_vec(w, h, data).expect("sizes match")
    };
    let (plus, minus) = (shifted(1.0), shifted(-1.0));
    let residual = window_residual(frame0, frame1, flow, radius);
    let rp = window_residual(frame0, frame1, &plus, radius);
    let rm = window_residual(frame0, frame1, &minus, radius);
    let data = residual
        .data()
        .iter()
        .zip(rp.data().iter().zip(rm.data()))
        .map(|(&r0, (&a, &b))| {
            // A side whose shifted match leaves the frame does not count; NaN if neither does.
            let side = match (a.is_nan(), b.is_nan()) {
                (false, false) => a.min(b),
                (false, true) => a,
                (true, false) => b,
                (true, true) => f32::NAN,
            };
            side - r0
        })
        .collect();
    Distinctness {
        residual,
        margin: Plane::from_vec(w, h, data).expect("sizes match"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A smooth texture with strong gradients in both directions, grey levels.
    fn texture(x: f32, y: f32) -> f32 {
        128.0 + 60.0 * (0.7 * x).sin() * (0.45 * y).cos() + 30.0 * (0.23 * x + 0.31 * y).sin()
    }

    /// A 64 x 48 textured pair with `frame1(x) = frame0(x - (3, 1))` (every pixel moved by
    /// (+3, +1)), and that true flow.
    fn shifted_pair() -> (Plane, Plane, FlowField) {
        let (w, h) = (64, 48);
        let f0 = Plane::from_fn(w, h, |x, y| texture(x as f32, y as f32));
        let f1 = Plane::from_fn(w, h, |x, y| texture(x as f32 - 3.0, y as f32 - 1.0));
        (f0, f1, FlowField::from_fn(w, h, |_, _| [3.0, 1.0]))
    }

    #[test]
    fn the_true_shift_leaves_no_residual_and_a_wrong_one_leaves_the_texture() {
        let (f0, f1, right) = shifted_pair();
        let (w, h) = (f0.width(), f0.height());
        let r = warped_residual(&f0, &f1, &right);
        // Inside, the match lands on whole pixels: the residual is exactly 0.
        for y in 0..h - 1 {
            for x in 0..w - 3 {
                assert!(r.at(x, y).abs() < 1e-3, "({x}, {y}): {}", r.at(x, y));
            }
        }
        // Matches beyond the right or bottom edge have no residual.
        assert!(r.at(w - 1, 10).is_nan());
        assert!(r.at(10, h - 1).is_nan());
        // A flow wrong by 2 px leaves tens of grey levels on this texture.
        let wrong = FlowField::from_fn(w, h, |_, _| [1.0, 1.0]);
        let m = window_residual(&f0, &f1, &wrong, 3);
        assert!(m.at(30, 20) > 10.0, "{}", m.at(30, 20));
        let m = window_residual(&f0, &f1, &right, 3);
        assert!(m.at(30, 20) < 1e-3);
    }

    #[test]
    fn a_textured_match_is_distinct_and_a_flat_one_is_not() {
        let (f0, f1, right) = shifted_pair();
        let (w, h) = (f0.width(), f0.height());
        let dirs = vec![[1.0, 0.0]; w * h];
        let d = distinctness(&f0, &f1, &right, &dirs, 2.0, 3);
        assert!(d.residual.at(30, 20) < 1e-3);
        // Moving the match by 2 px along x costs tens of grey levels on this texture.
        assert!(d.margin.at(30, 20) > 10.0, "{}", d.margin.at(30, 20));
        // A flat frame: every match is as good as its neighbours.
        let flat = Plane::filled(w, h, 90.0);
        let d = distinctness(&flat, &flat, &right, &dirs, 2.0, 3);
        assert!(d.margin.at(30, 20).abs() < 1e-3);
        // Vertical stripes seen along a vertical epipolar line are not distinct either.
        let stripes = Plane::from_fn(w, h, |x, _| texture(x as f32, 0.0));
        let down = vec![[0.0, 1.0]; w * h];
        let zero = FlowField::zeros(w, h);
        let d = distinctness(&stripes, &stripes, &zero, &down, 2.0, 3);
        assert!(d.margin.at(30, 20).abs() < 1e-3);
    }

    #[test]
    fn window_mean_ignores_nan_and_clips_at_the_border() {
        // Values 0..8 in a 3x3 plane with the centre NaN.
        let mut p = Plane::from_fn(3, 3, |x, y| (y * 3 + x) as f32);
        p.data_mut()[4] = f32::NAN;
        let m = window_mean(&p, 1);
        // Centre: mean of the 8 finite values 0+1+2+3+5+6+7+8 = 32.
        assert!((m.at(1, 1) - 4.0).abs() < 1e-6);
        // Corner (0, 0): window {0, 1, 3} (the NaN centre left out).
        assert!((m.at(0, 0) - 4.0 / 3.0).abs() < 1e-6);
        let all_nan = Plane::filled(2, 2, f32::NAN);
        assert!(window_mean(&all_nan, 1).at(0, 0).is_nan());
    }
}
