//! Depth from optical flow with a known camera motion.
//!
//! Each pixel `p = (u, v)` of the first frame with its match `p' = p + flow(p)` in the second
//! gives two linear equations in its depth `Z` (along the optical axis): with `r = K⁻¹ (u, v, 1)`,
//! `a = Rᵀ r`, `b = Rᵀ t` and the normalised match `(x', y')`, the point `Z a - b` must project
//! to `(x', y')`: `(x' a_z - a_x) Z = x' b_z - b_x` and the same in `y`. Their least-squares
//! solution is the depth along the epipolar line; the perpendicular part of the flow is the
//! residual (the epipolar error).
//!
//! For a lateral move by a baseline `B` the match moves by `d = f_x B / Z` pixels, so
//! **`Z = f_x B / d`: near points move more, far points less** (the report had it backwards).

use crate::flow::FlowField;
use crate::motion::CameraMotion;
use crate::photometric;
use crate::texture;
use groundnav_core::Plane;
use groundnav_core::camera::Intrinsics;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use thiserror::Error;

/// Thresholds of [`triangulate`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct TriangulationParams {
    /// Pixels whose parallax (the flow along the epipolar line, minus the rotation's part) is
    /// smaller than this are invalid, pixels.
    pub min_disparity_px: f32,
    /// Pixels with less texture than this are invalid (grey levels² / pixel², over
    /// `texture_window`): the structure tensor along the epipolar direction (`eᵀ S e`, the
    /// direction the match is searched along), or its smaller eigenvalue with
    /// `texture_min_eigenvalue`.
    pub min_texture: f32,
    /// Use the structure tensor's smaller eigenvalue (texture in every direction) instead of
    /// the texture along the epipolar direction.
    pub texture_min_eigenvalue: bool,
    /// Side of the structure tensor's window, pixels.
    pub texture_window: usize,
    /// Largest forward–backward disagreement `|f(p) + b(p + f(p))|`, pixels.
    pub max_fb_error_px: f32,
    /// Largest distance of the match from the epipolar line, pixels.
    pub max_epipolar_error_px: f32,
    /// Depths outside `[min_depth_m, max_depth_m]` are invalid, metres.
    pub min_depth_m: f32,
    /// See `min_depth_m`, metres.
    pub max_depth_m: f32,
    /// Apply the photometric tests of [`triangulate_checked`] (ignored by [`triangulate`],
    /// which does not see the second frame). Off by default: see [`Default`].
    pub photometric_check: bool,
    /// Pixels whose window-averaged warped residual `|frame0(x) - frame1(x + flow(x))|` exceeds
    /// this are invalid ([`Validity::Photometric`]), grey levels (0-255 scale): a flow that
    /// does not carry the first frame's window onto the second (e.g. a wall pixel that a wrong
    /// floor label put on the floor plane, beyond the wall, where the flow could not recover).
    pub max_photometric_residual: f32,
    /// When set, pixels whose match is not distinct along the epipolar line are invalid
    /// ([`Validity::Ambiguous`]): the window residual must grow by at least this much when the
    /// match moves by `photometric_shift_px` either way along the line, grey levels. Such
    /// pixels' flow, and depth, is the prior's rather than the frames'. Off by default: on the
    /// simulator's weakly textured frames it leaves only 5-14% of the pixels valid.
    pub min_photometric_margin: Option<f32>,
    /// The shift of the distinctness test, pixels.
    pub photometric_shift_px: f32,
    /// Radius of the residual's averaging window (side `2 r + 1`), pixels.
    pub photometric_radius: usize,
}

impl Default for TriangulationParams {
    /// Thresholds chosen on simulator pairs only (`groundnav sim dataset --seed 11 --count 8`,
    /// swept with `tools`' `validity_sweep`): the most permissive texture and
    /// forward–backward thresholds whose AbsRel stays within 10% of that of the earlier,
    /// stricter defaults (texture 0.1, forward–backward 1.5 px: coverage 0.547, AbsRel 0.047;
    /// these: coverage 0.618, AbsRel 0.050 on the simulator pairs).
    ///
    /// The photometric residual bar (10 grey levels over 7x7 windows) was chosen on simulator
    /// pairs only, with the floor segmentation's masks as the prior (seeds 11 and 12, 20 and 40
    /// scenes, swept with `tools`' `photometric_sweep`): the strictest of 3, 4, 5, 6, 8, 10,
    /// 12 and 20 that keeps at least 95% of the unchecked coverage on each set (seed 11:
    /// coverage 0.563 to 0.546, AbsRel 0.121 to 0.116; seed 12: 0.562 to 0.539, 0.196 to
    /// 0.190). The check is nevertheless off (`photometric_check: false`): on blender-dev it
    /// takes the coverage from 0.525 to 0.478, below issue #4's bar of 0.5, and on the
    /// simulator report sets it gains little AbsRel (seed 2: 0.114 to 0.113). The frames'
    /// texture is too weak for the residual to tell a wrong prior from the right one: most
    /// wrongly placed pixels are untextured walls whose flow is the prior's.
    fn default() -> Self {
        Self {
            min_disparity_px: 2.0,
            min_texture: 0.01,
            texture_window: 7,
            texture_min_eigenvalue: false,
            max_fb_error_px: 2.0,
            max_epipolar_error_px: 1.5,
            min_depth_m: 0.05,
            max_depth_m: 20.0,
            photometric_check: false,
            max_photometric_residual: 10.0,
            min_photometric_margin: None,
            photometric_shift_px: 2.0,
            photometric_radius: 3,
        }
    }
}

/// Why a pixel has no depth.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Validity {
    /// The depth is trusted.
    Valid,
    /// The match falls outside the second frame.
    OutOfView,
    /// Too little texture for the flow to be trusted.
    LowTexture,
    /// The backward flow does not lead back to the pixel.
    ForwardBackward,
    /// The match is too far from the epipolar line.
    Epipolar,
    /// The parallax is too small for a useful depth.
    SmallDisparity,
    /// The depth is negative or outside the accepted range.
    OutOfRange,
    /// The second frame, sampled at the match, does not reproduce the first frame's window
    /// ([`TriangulationParams::max_photometric_residual`]).
    Photometric,
    /// The frames cannot tell the match from its neighbours along the epipolar line
    /// ([`TriangulationParams::min_photometric_margin`]).
    Ambiguous,
    /// The flow follows the prior rather than the frames: started from a second hypothesis
    /// about the walls, it ends elsewhere ([`crate::pair::PriorCheck`]).
    PriorDependent,
}

/// Per-pixel depth with its validity and confidence.
#[derive(Debug, Clone, PartialEq)]
pub struct DepthMap {
    width: usize,
    height: usize,
    depth_m: Vec<f32>,
    confidence: Vec<f32>,
    validity: Vec<Validity>,
}

impl DepthMap {
    /// Width in pixels.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Height in pixels.
    pub fn height(&self) -> usize {
        self.height
    }

    /// Marks pixel `(x, y)` invalid for `why` (a later test than the triangulation's own);
    /// an already invalid pixel keeps its first reason. Outside the map nothing changes.
    pub fn invalidate(&mut self, x: usize, y: usize, why: Validity) {
        if x >= self.width || y >= self.height {
            return;
        }
        let i = y * self.width + x;
        if self.validity[i] == Validity::Valid && why != Validity::Valid {
            self.validity[i] = why;
            self.confidence[i] = 0.0;
        }
    }

    /// Depth along the optical axis at `(x, y)`, metres, or `None` where invalid.
    pub fn depth(&self, x: usize, y: usize) -> Option<f32> {
        let i = y * self.width + x;
        (self.validity[i] == Validity::Valid).then_some(self.depth_m[i])
    }

    /// The raw depth estimate at `(x, y)` even where invalid (metres; NaN where none exists).
    pub fn raw_depth(&self, x: usize, y: usize) -> f32 {
        self.depth_m[y * self.width + x]
    }

    /// Confidence at `(x, y)` in `[0, 1]` (0 where invalid): the product of
    /// `exp(-2 (fb / max_fb)^2)` (forward–backward agreement), `λ / (λ + min_texture)` (texture)
    /// and `d / (d + min_disparity)` (parallax), and from [`triangulate_checked`] the photometric
    /// terms (see there).
    pub fn confidence(&self, x: usize, y: usize) -> f32 {
        self.confidence[y * self.width + x]
    }

    /// Why `(x, y)` is or is not valid.
    pub fn validity(&self, x: usize, y: usize) -> Validity {
        self.validity[y * self.width + x]
    }

    /// Fraction of valid pixels.
    pub fn valid_fraction(&self) -> f64 {
        self.validity
            .iter()
            .filter(|v| **v == Validity::Valid)
            .count() as f64
            / self.validity.len() as f64
    }

    /// The depth as a 16-bit image of millimetres along the optical axis, 0 = invalid (the
    /// format of `depth0.png`).
    pub fn to_millimetres(&self) -> image::ImageBuffer<image::Luma<u16>, Vec<u16>> {
        image::ImageBuffer::from_fn(self.width as u32, self.height as u32, |x, y| {
            let mm = self
                .depth(x as usize, y as usize)
                .map_or(0.0, |z| (z * 1000.0).round());
            image::Luma([mm.clamp(0.0, 65535.0) as u16])
        })
    }
}

/// [`triangulate`], then the photometric tests of [`TriangulationParams`] (when
/// `photometric_check` is set): valid pixels whose window residual `r` exceeds
/// `max_photometric_residual` become [`Validity::Photometric`], and with
/// `min_photometric_margin` those whose match is not distinct along the epipolar line
/// [`Validity::Ambiguous`]. The confidence of the others is multiplied by
/// `1 / (1 + (r / max_photometric_residual)²)` (and by `m / (m + min_photometric_margin)`, `m`
/// the margin, with the distinctness test).
pub fn triangulate_checked(
    k: &Intrinsics,
    motion: &CameraMotion,
    frames: (&Plane, &Plane),
    forward: &FlowField,
    backward: Option<&FlowField>,
    params: &TriangulationParams,
) -> Result<DepthMap, DepthError> {
    let (frame0, frame1) = frames;
    let mut depth = triangulate(k, motion, frame0, forward, backward, params)?;
    if !params.photometric_check {
        return Ok(depth);
    }
    let (w, h) = (frame0.width(), frame0.height());
    check_size("the second frame", frame1.width(), frame1.height(), w, h)?;
    let (residual, margin) = match params.min_photometric_margin {
        Some(_) => {
            let dirs = epipolar_directions(k, motion, w, h);
            let d = photometric::distinctness(
                frame0,
                frame1,
                forward,
                &dirs,
                params.photometric_shift_px,
                params.photometric_radius,
            );
            (d.residual, Some(d.margin))
        }
        None => (
            photometric::window_residual(frame0, frame1, forward, params.photometric_radius),
            None,
        ),
    };
    let max_r = params.max_photometric_residual.max(1e-6);
    for (i, v) in depth.validity.iter_mut().enumerate() {
        if *v != Validity::Valid {
            continue;
        }
        let r = residual.data()[i];
        // NaN (unmeasurable) fails both tests.
        if r.is_nan() || r > params.max_photometric_residual {
            *v = Validity::Photometric;
            depth.confidence[i] = 0.0;
            continue;
        }
        depth.confidence[i] /= 1.0 + (r / max_r).powi(2);
        if let (Some(min_m), Some(margin)) = (params.min_photometric_margin, &margin) {
            let m = margin.data()[i];
            if m.is_nan() || m < min_m {
                *v = Validity::Ambiguous;
                depth.confidence[i] = 0.0;
            } else {
                depth.confidence[i] *= m / (m + min_m.max(1e-6));
            }
        }
    }
    Ok(depth)
}

/// The unit direction, per pixel of the first frame, in which its match moves in the second
/// as its depth decreases (the epipolar line's direction), from the image of the pixel's ray
/// at infinity to its image at 1 m; `[1, 0]` where either does not project.
pub fn epipolar_directions(
    k: &Intrinsics,
    motion: &CameraMotion,
    w: usize,
    h: usize,
) -> Vec<[f32; 2]> {
    let mut dirs = vec![[1f32, 0.0]; w * h];
    dirs.par_chunks_mut(w).enumerate().for_each(|(y, row)| {
        for (x, e) in row.iter_mut().enumerate() {
            let (u, v) = (x as f64, y as f64);
            if let (Some(inf), Some(near)) = (
                motion.reproject_at_infinity(k, u, v),
                motion.reproject(k, u, v, 1.0),
            ) {
                let (dx, dy) = (near.0 - inf.0, near.1 - inf.1);
                let n = dx.hypot(dy);
                if n > 1e-9 {
                    *e = [(dx / n) as f32, (dy / n) as f32];
                }
            }
        }
    });
    dirs
}

/// Why depth cannot be computed.
#[derive(Debug, Error, PartialEq)]
pub enum DepthError {
    /// Inputs of different sizes.
    #[error("{what} is {got_w}x{got_h} pixels, expected {want_w}x{want_h}")]
    Size {
        /// Which input.
        what: &'static str,
        /// Its width.
        got_w: usize,
        /// Its height.
        got_h: usize,
        /// The expected width.
        want_w: usize,
        /// The expected height.
        want_h: usize,
    },
    /// The camera does not move, so there is no parallax.
    #[error("the camera motion has no translation (baseline {0} m): depth is unobservable")]
    NoBaseline(f64),
    /// The intrinsics are unusable.
    #[error("invalid intrinsics: {0}")]
    Intrinsics(String),
}

fn check_size(
    what: &'static str,
    w: usize,
    h: usize,
    want_w: usize,
    want_h: usize,
) -> Result<(), DepthError> {
    if (w, h) != (want_w, want_h) {
        return Err(DepthError::Size {
            what,
            got_w: w,
            got_h: h,
            want_w,
            want_h,
        });
    }
    Ok(())
}

/// Depth of every pixel of `frame0` from the forward flow (and the backward flow, for the
/// forward–backward check; without it that check is skipped).
pub fn triangulate(
    k: &Intrinsics,
    motion: &CameraMotion,
    frame0: &Plane,
    forward: &FlowField,
    backward: Option<&FlowField>,
    params: &TriangulationParams,
) -> Result<DepthMap, DepthError> {
    k.validate().map_err(DepthError::Intrinsics)?;
    let (w, h) = (frame0.width(), frame0.height());
    check_size("the intrinsics", k.width as usize, k.height as usize, w, h)?;
    check_size("the forward flow", forward.width(), forward.height(), w, h)?;
    if let Some(b) = backward {
        check_size("the backward flow", b.width(), b.height(), w, h)?;
    }
    if motion.baseline_m() < 1e-9 {
        return Err(DepthError::NoBaseline(motion.baseline_m()));
    }
    let tensor = texture::structure_tensor(frame0, params.texture_window.max(3));
    let rt = motion.rotation.transpose();
    let b = rt * motion.translation_m;
    let mut depth_m = vec![f32::NAN; w * h];
    let mut confidence = vec![0f32; w * h];
    let mut validity = vec![Validity::OutOfView; w * h];
    depth_m
        .par_chunks_mut(w)
        .zip(confidence.par_chunks_mut(w))
        .zip(validity.par_chunks_mut(w))
        .enumerate()
        .for_each(|(y, ((drow, crow), vrow))| {
            for x in 0..w {
                let [du, dv] = forward.at(x, y);
                let (u1, v1) = (x as f64 + du as f64, y as f64 + dv as f64);
                if !(u1 >= 0.0 && v1 >= 0.0 && u1 <= (w - 1) as f64 && v1 <= (h - 1) as f64) {
                    vrow[x] = Validity::OutOfView;
                    continue;
                }
                let a = rt * k.ray(x as f64, y as f64);
                // The undistorted normalised coordinates of the matched pixel.
                let r1 = k.ray(u1, v1);
                let (x1, y1) = (r1.x, r1.y);
                let cx_ = k.fx * (x1 * a.z - a.x);
                let cy_ = k.fy * (y1 * a.z - a.y);
                let dx_ = k.fx * (x1 * b.z - b.x);
                let dy_ = k.fy * (y1 * b.z - b.y);
                let den = cx_ * cx_ + cy_ * cy_;
                let z = if den > 1e-12 {
                    (cx_ * dx_ + cy_ * dy_) / den
                } else {
                    f64::NAN
                };
                drow[x] = z as f32;
                // Parallax and epipolar error, from the reprojection of the estimate.
                let p1 = a * z - b;
                let (Some(inf), Some(proj)) = (k.project(&a), k.project(&p1)) else {
                    vrow[x] = Validity::OutOfRange;
                    continue;
                };
                let disparity = (proj.0 - inf.0).hypot(proj.1 - inf.1) as f32;
                let epi = (proj.0 - u1).hypot(proj.1 - v1) as f32;
                let fb = match backward {
                    Some(bw) => match bw.sample(u1 as f32, v1 as f32) {
                        Some([bu, bv]) => (du + bu).hypot(dv + bv),
                        None => f32::INFINITY,
                    },
                    None => 0.0,
                };
                let t = tensor[y * w + x];
                let lambda = if params.texture_min_eigenvalue {
                    let half_trace = 0.5 * (t[0] + t[2]);
                    (half_trace - (0.25 * (t[0] - t[2]).powi(2) + t[1] * t[1]).sqrt()).max(0.0)
                } else if disparity > 1e-6 {
                    let (ex, ey) = (
                        (proj.0 - inf.0) as f32 / disparity,
                        (proj.1 - inf.1) as f32 / disparity,
                    );
                    texture::along(t, ex, ey)
                } else {
                    // No parallax: the epipolar direction is that of the motion's image.
                    texture::along(t, 1.0, 0.0).min(texture::along(t, 0.0, 1.0))
                };
                vrow[x] = if lambda < params.min_texture {
                    Validity::LowTexture
                } else if fb > params.max_fb_error_px {
                    Validity::ForwardBackward
                } else if epi > params.max_epipolar_error_px {
                    Validity::Epipolar
                } else if z.is_nan() || z <= 0.0 {
                    Validity::OutOfRange
                } else if disparity < params.min_disparity_px {
                    Validity::SmallDisparity
                } else if z < params.min_depth_m as f64 || z > params.max_depth_m as f64 {
                    Validity::OutOfRange
                } else {
                    Validity::Valid
                };
                if vrow[x] == Validity::Valid {
                    let fb_term = (-2.0 * (fb / params.max_fb_error_px.max(1e-6)).powi(2)).exp();
                    let tex_term = lambda / (lambda + params.min_texture.max(1e-6));
                    let disp_term = disparity / (disparity + params.min_disparity_px.max(1e-6));
                    crow[x] = fb_term * tex_term * disp_term;
                }
            }
        });
    Ok(DepthMap {
        width: w,
        height: h,
        depth_m,
        confidence,
        validity,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_move_to_the_right_moves_matches_left_and_a_move_forward_moves_them_outwards() {
        let k = Intrinsics::raspberry_pi_640x480().scaled_to(64, 48);
        let right = epipolar_directions(&k, &CameraMotion::translation([0.1, 0.0, 0.0]), 64, 48);
        for e in &right {
            assert!((e[0] + 1.0).abs() < 1e-6 && e[1].abs() < 1e-6, "{e:?}");
        }
        // Forward: away from the principal point (the epipole).
        let fwd = epipolar_directions(&k, &CameraMotion::translation([0.0, 0.0, 0.1]), 64, 48);
        let e = fwd[5 * 64 + 60];
        let (dx, dy) = (60.0 - k.cx, 5.0 - k.cy);
        let n = (dx * dx + dy * dy).sqrt();
        assert!((e[0] as f64 - dx / n).abs() < 1e-5 && (e[1] as f64 - dy / n).abs() < 1e-5);
    }
}
