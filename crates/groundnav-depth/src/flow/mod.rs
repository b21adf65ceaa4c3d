//! Farneback dense optical flow, a faithful re-implementation of OpenCV's
//! `calcOpticalFlowFarneback` (G. Farnebäck, "Two-frame motion estimation based on polynomial
//! expansion", SCIA 2003), parallel with rayon, in `f32`.
//!
//! Per pyramid level (coarse to fine) both images are Gaussian-smoothed at full resolution with
//! `sigma = (1 / scale - 1) / 2`, resized to the level (`INTER_LINEAR`) and expanded into
//! quadratic polynomials; the flow from the coarser level is upsampled and refined by
//! `iterations` rounds of windowed least squares. See [`FarnebackParams`] for the parameters.

mod field;
mod params;
mod picture;
mod poly;
#[cfg(test)]
mod reference;
mod resample;
mod solve;

pub use field::FlowField;
pub use params::{
    FARNEBACK_INCREMENTAL, FarnebackParams, OPTFLOW_FARNEBACK_GAUSSIAN, OPTFLOW_USE_INITIAL_FLOW,
};
pub use picture::{flow_picture, hsv_to_rgb};

use groundnav_core::Plane;
use thiserror::Error;

/// Why the flow cannot be computed.
#[derive(Debug, Error, PartialEq)]
pub enum FlowError {
    /// The two images differ in size.
    #[error("the frames differ in size: {0}x{1} and {2}x{3} pixels")]
    SizeMismatch(usize, usize, usize, usize),
    /// The initial flow does not have the frames' size.
    #[error("the initial flow is {0}x{1} pixels, the frames are {2}x{3}")]
    InitialFlowSize(usize, usize, usize, usize),
    /// The frames are too small to work on.
    #[error("the frames are {0}x{1} pixels; at least 8x8 are needed")]
    TooSmall(usize, usize),
    /// The parameters' deadline passed before the flow was done.
    #[error("the flow stopped at its deadline")]
    DeadlinePassed,
    /// A parameter is out of range.
    #[error("invalid Farneback parameters: {0}")]
    Params(String),
}

/// The smallest side OpenCV lets a pyramid level have, pixels.
const MIN_LEVEL_SIDE: f64 = 32.0;

/// Dense optical flow from `prev` to `next` (grey levels, same size) with OpenCV's
/// semantics: `flow` is read as the initial estimate when `params.flags` contains
/// [`OPTFLOW_USE_INITIAL_FLOW`] and is overwritten with the result (pixels; `prev(x, y)`
/// corresponds to `next(x + du, y + dv)`).
pub fn calc_optical_flow_farneback(
    prev: &Plane,
    next: &Plane,
    flow: &mut FlowField,
    params: &FarnebackParams,
) -> Result<(), FlowError> {
    calc_with(prev, next, flow, params, solve::update_matrices)
}

/// The matrix update kernel (see [`solve::update_matrices`]); a parameter of [`calc_with`] so
/// that tests can run the whole pipeline with the earlier implementation of the kernel.
type UpdateMatrices =
    fn(&[poly::Coeffs], &[poly::Coeffs], &[[f32; 2]], usize, usize, &mut [solve::Normal], bool);

/// [`calc_optical_flow_farneback`] with the given matrix update kernel.
fn calc_with(
    prev: &Plane,
    next: &Plane,
    flow: &mut FlowField,
    params: &FarnebackParams,
    update_matrices: UpdateMatrices,
) -> Result<(), FlowError> {
    params.validate().map_err(FlowError::Params)?;
    let (w, h) = (prev.width(), prev.height());
    if (next.width(), next.height()) != (w, h) {
        return Err(FlowError::SizeMismatch(w, h, next.width(), next.height()));
    }
    if w < 8 || h < 8 {
        return Err(FlowError::TooSmall(w, h));
    }
    if params.use_initial_flow() && (flow.width(), flow.height()) != (w, h) {
        return Err(FlowError::InitialFlowSize(
            flow.width(),
            flow.height(),
            w,
            h,
        ));
    }

    let mut levels = 0u32;
    let mut scale = 1.0f64;
    while levels < params.levels {
        scale *= params.pyr_scale;
        if w as f64 * scale < MIN_LEVEL_SIDE || h as f64 * scale < MIN_LEVEL_SIDE {
            break;
        }
        levels += 1;
    }

    let n = (params.poly_n / 2) as usize;
    let winsize = params.winsize as usize;
    // Work buffers sized for the finest level (the largest) and reused by every level, so the
    // coarser levels allocate and zero nothing; every kernel overwrites its whole output.
    let mut r0_buf = vec![[0f32; 5]; w * h];
    let mut r1_buf = vec![[0f32; 5]; w * h];
    let mut m_buf = vec![[0f32; 5]; w * h];
    let mut prev_level: Option<(Vec<[f32; 2]>, usize, usize)> = None;
    for k in (0..=levels).rev() {
        if params.deadline.passed() {
            return Err(FlowError::DeadlinePassed);
        }
        let scale = params.pyr_scale.powi(k as i32);
        let sigma = (1.0 / scale - 1.0) * 0.5;
        let smooth = ((resample::cv_round(sigma * 5.0) | 1) as usize).max(3);
        let lw = resample::cv_round(w as f64 * scale) as usize;
        let lh = resample::cv_round(h as f64 * scale) as usize;

        // Initial flow of this level.
        let mut pairs: Vec<[f32; 2]> = match &prev_level {
            None if params.use_initial_flow() => {
                let f = resample::resize_area::<2>(flow.flat(), w, h, lw, lh);
                to_pairs(&f, scale as f32)
            }
            None => vec![[0.0; 2]; lw * lh],
            Some((pf, pw, ph)) => {
                let f = resample::resize_linear::<2>(pf.as_flattened(), *pw, *ph, lw, lh);
                to_pairs(&f, (1.0 / params.pyr_scale) as f32)
            }
        };

        let kernel = resample::gaussian_kernel(smooth, sigma);
        let expand = |img: &Plane, out: &mut [poly::Coeffs]| {
            let small = resample::blur_then_resize(img.data(), w, h, &kernel, lw, lh);
            poly::poly_expand_into(&small, lw, lh, n, params.poly_sigma, out);
        };
        let (r0, r1) = (&mut r0_buf[..lw * lh], &mut r1_buf[..lw * lh]);
        rayon::join(|| expand(prev, r0), || expand(next, r1));
        let (r0, r1) = (&*r0, &*r1);

        let m = &mut m_buf[..lw * lh];
        update_matrices(r0, r1, &pairs, lw, lh, m, params.incremental());
        for it in 0..params.iterations {
            if params.deadline.passed() {
                return Err(FlowError::DeadlinePassed);
            }
            if params.gaussian_window() {
                solve::flow_from_gaussian(m, lw, lh, winsize, &mut pairs, params.incremental());
            } else {
                solve::flow_from_box(m, lw, lh, winsize, &mut pairs, params.incremental());
            }
            if it + 1 < params.iterations {
                update_matrices(r0, r1, &pairs, lw, lh, m, params.incremental());
            }
        }
        prev_level = Some((pairs, lw, lh));
    }

    let (pairs, _, _) = prev_level.expect("the finest level always runs");
    *flow = FlowField::from_vec(w, h, pairs).expect("the finest level has the frame size");
    Ok(())
}

/// Interleaved `(du, dv)` values as displacement pairs, multiplied by `scale`.
fn to_pairs(flat: &[f32], scale: f32) -> Vec<[f32; 2]> {
    flat.chunks_exact(2)
        .map(|c| [c[0] * scale, c[1] * scale])
        .collect()
}

/// Dense optical flow from `prev` to `next` starting from zero (the flag
/// [`OPTFLOW_USE_INITIAL_FLOW`] is ignored).
pub fn farneback(
    prev: &Plane,
    next: &Plane,
    params: &FarnebackParams,
) -> Result<FlowField, FlowError> {
    let mut flow = FlowField::zeros(prev.width(), prev.height());
    let p = params.with_flag(OPTFLOW_USE_INITIAL_FLOW, false);
    calc_optical_flow_farneback(prev, next, &mut flow, &p)?;
    Ok(flow)
}

/// Dense optical flow from `prev` to `next` refining `initial` (pixels), as OpenCV does with
/// [`OPTFLOW_USE_INITIAL_FLOW`].
pub fn farneback_from(
    prev: &Plane,
    next: &Plane,
    initial: &FlowField,
    params: &FarnebackParams,
) -> Result<FlowField, FlowError> {
    let mut flow = initial.clone();
    let p = params.with_flag(OPTFLOW_USE_INITIAL_FLOW, true);
    calc_optical_flow_farneback(prev, next, &mut flow, &p)?;
    Ok(flow)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The frame pair of a photo-like simulator scene (scene 0 of seed 2: the camera moved
    /// 0.10 m to its right between the frames).
    fn rendered_pair() -> (Plane, Plane) {
        let k = groundnav_core::camera::Intrinsics::raspberry_pi_640x480();
        let scene = groundnav_sim::scene::generate_scene_for(
            2,
            0,
            &k,
            groundnav_sim::scene::View::IntoRoom,
        );
        let frame1 = scene.data.frame1.expect("the simulator renders a pair");
        (
            Plane::from_rgb(&scene.data.frame0),
            Plane::from_rgb(&frame1),
        )
    }

    #[test]
    fn optimised_pipeline_equals_the_earlier_kernels_on_a_real_frame_pair() {
        let (a, b) = rendered_pair();
        for params in [
            FarnebackParams::default(),
            FarnebackParams::default().with_flag(FARNEBACK_INCREMENTAL, true),
        ] {
            let mut fast = FlowField::zeros(a.width(), a.height());
            let mut earlier = fast.clone();
            calc_with(&a, &b, &mut fast, &params, solve::update_matrices).unwrap();
            calc_with(
                &a,
                &b,
                &mut earlier,
                &params,
                reference::update_matrices_two_pass,
            )
            .unwrap();
            let worst = fast
                .data()
                .iter()
                .zip(earlier.data())
                .map(|(p, q)| (p[0] - q[0]).hypot(p[1] - q[1]))
                .fold(0f32, f32::max);
            assert!(worst <= 1e-3, "flags {}: {worst} px apart", params.flags);
            // The pair has real motion, so the comparison is not between two zero fields.
            let moving = fast
                .data()
                .iter()
                .filter(|d| d[0].hypot(d[1]) > 0.5)
                .count();
            assert!(moving > fast.data().len() / 10, "{moving} moving pixels");
        }
    }
}
