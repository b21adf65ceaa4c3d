//! How much texture a pixel's neighbourhood has: the smaller eigenvalue of the structure tensor
//! (the windowed mean of `∇I ∇Iᵀ`), in grey levels² per pixel². Where it is small the flow is
//! ill-posed in at least one direction (flat areas, single edges: the aperture problem).

use groundnav_core::Plane;
use rayon::prelude::*;

/// The structure tensor `[Ixx, Ixy, Iyy]` at every pixel, averaged over a `window` x `window`
/// box (clamped at the border; grey levels² / pixel²), gradients by central differences.
pub fn structure_tensor(img: &Plane, window: usize) -> Vec<[f32; 3]> {
    let (w, h) = (img.width(), img.height());
    let r = (window / 2) as isize;
    // Gradient products per pixel.
    let mut prod = vec![[0f32; 3]; w * h];
    prod.par_chunks_mut(w).enumerate().for_each(|(y, row)| {
        let up = img.row(y.saturating_sub(1));
        let down = img.row((y + 1).min(h - 1));
        let cur = img.row(y);
        for (x, p) in row.iter_mut().enumerate() {
            let gx = (cur[(x + 1).min(w - 1)] - cur[x.saturating_sub(1)]) * 0.5;
            let gy = (down[x] - up[x]) * 0.5;
            *p = [gx * gx, gx * gy, gy * gy];
        }
    });
    // Box mean (clamped window).
    let mut out = vec![[0f32; 3]; w * h];
    out.par_chunks_mut(w).enumerate().for_each(|(y, orow)| {
        let mut col = vec![[0f32; 3]; w];
        let y0 = (y as isize - r).max(0) as usize;
        let y1 = (y as isize + r).min(h as isize - 1) as usize;
        for yy in y0..=y1 {
            for (c, p) in col.iter_mut().zip(&prod[yy * w..(yy + 1) * w]) {
                for k in 0..3 {
                    c[k] += p[k];
                }
            }
        }
        let rows = (y1 - y0 + 1) as f32;
        for (x, o) in orow.iter_mut().enumerate() {
            let x0 = (x as isize - r).max(0) as usize;
            let x1 = (x as isize + r).min(w as isize - 1) as usize;
            let mut s = [0f32; 3];
            for c in &col[x0..=x1] {
                for k in 0..3 {
                    s[k] += c[k];
                }
            }
            let n = rows * (x1 - x0 + 1) as f32;
            *o = [s[0] / n, s[1] / n, s[2] / n];
        }
    });
    out
}

/// The smaller eigenvalue of the structure tensor ([`structure_tensor`]) at every pixel,
/// grey levels² / pixel².
pub fn min_eigenvalue(img: &Plane, window: usize) -> Plane {
    let t = structure_tensor(img, window);
    let data = t
        .iter()
        .map(|&[a, b, c]| {
            let half_trace = 0.5 * (a + c);
            let disc = (0.25 * (a - c) * (a - c) + b * b).sqrt();
            (half_trace - disc).max(0.0)
        })
        .collect();
    Plane::from_vec(img.width(), img.height(), data).expect("sizes match")
}

/// The texture along a unit direction `(ex, ey)`: `eᵀ S e`, the mean squared intensity change
/// per pixel along it (grey levels² / pixel²). Along the epipolar line this is what decides
/// whether a match (and so a depth) is determined: vertical stripes fix a horizontal match.
pub fn along(tensor: [f32; 3], ex: f32, ey: f32) -> f32 {
    let [a, b, c] = tensor;
    a * ex * ex + 2.0 * b * ex * ey + c * ey * ey
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stripes_have_texture_across_them_only() {
        // Vertical stripes: I = 10 sin(x / 2), gradient along x only.
        let stripes = Plane::from_fn(30, 30, |x, _| 10.0 * (x as f32 / 2.0).sin());
        let t = structure_tensor(&stripes, 7)[15 * 30 + 15];
        assert!(along(t, 1.0, 0.0) > 5.0);
        assert!(along(t, 0.0, 1.0).abs() < 1e-6);
        assert!(min_eigenvalue(&stripes, 7).at(15, 15).abs() < 1e-4);
    }

    #[test]
    fn flat_and_single_edge_have_no_texture_corners_do() {
        let flat = Plane::filled(20, 20, 7.0);
        assert!(min_eigenvalue(&flat, 5).data().iter().all(|&v| v == 0.0));
        // A ramp in x only: gradient (2, 0) everywhere, tensor diag(4, 0), min eigenvalue 0.
        let ramp = Plane::from_fn(20, 20, |x, _| 2.0 * x as f32);
        assert!(min_eigenvalue(&ramp, 5).at(10, 10).abs() < 1e-4);
        // I = 2x + 3y has rank-one tensor too; I = x^2 + y^2 has gradient (2x, 2y): full rank.
        let bowl = Plane::from_fn(20, 20, |x, y| {
            (x as f32 - 10.0).powi(2) + (y as f32 - 10.0).powi(2)
        });
        // Over a 5x5 window centred at the origin: mean of 4x^2 = 4 * 2 = 8 per axis.
        assert!((min_eigenvalue(&bowl, 5).at(10, 10) - 8.0).abs() < 1e-3);
    }
}
