//! The parameters of `calcOpticalFlowFarneback`, with OpenCV's names, defaults and flags.

use groundnav_core::Deadline;
use serde::{Deserialize, Serialize};

/// OpenCV's `OPTFLOW_USE_INITIAL_FLOW`: start from the flow passed in instead of zero.
pub const OPTFLOW_USE_INITIAL_FLOW: u32 = 4;
/// OpenCV's `OPTFLOW_FARNEBACK_GAUSSIAN`: average the constraints with a Gaussian window
/// (sigma `0.3 * (winsize / 2)`) instead of a box; more accurate, slower.
pub const OPTFLOW_FARNEBACK_GAUSSIAN: u32 = 256;

/// A groundnav extension, not in OpenCV: each iteration solves for the *change* of the flow
/// (the constraint linearised at the current displacement) instead of the whole flow. OpenCV's
/// solve adds `1e-3` to the determinant of the windowed normal equations, which shrinks the
/// whole flow towards zero where texture is weak, erasing an initial flow there; with this flag
/// only the change is shrunk, so a good initial flow (the flat-floor prediction) survives on
/// weakly textured floors. Identical to OpenCV's solve where texture is strong.
pub const FARNEBACK_INCREMENTAL: u32 = 1 << 16;

/// Parameters of [`crate::flow::calc_optical_flow_farneback`], named and defaulted as in
/// OpenCV's `calcOpticalFlowFarneback(prev, next, flow, pyr_scale, levels, winsize, iterations,
/// poly_n, poly_sigma, flags)`, so settings carry over unchanged.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct FarnebackParams {
    /// Scale between pyramid levels, in `(0, 1)`; 0.5 halves the image at each level.
    pub pyr_scale: f64,
    /// Number of pyramid layers below the full-resolution image. As in OpenCV's code, the
    /// images are processed at `levels + 1` scales (`1, pyr_scale, .., pyr_scale^levels`),
    /// stopping early where a side would drop below 32 pixels.
    pub levels: u32,
    /// Side of the averaging window, pixels (odd sizes are centred; OpenCV uses `winsize / 2`
    /// as the radius).
    pub winsize: u32,
    /// Iterations per pyramid level.
    pub iterations: u32,
    /// Side of the pixel neighbourhood of the polynomial expansion, pixels (5 or 7 in OpenCV;
    /// any odd size from 3 to 11 is accepted here).
    pub poly_n: u32,
    /// Standard deviation of the expansion's Gaussian weight, pixels (1.1 for `poly_n = 5`,
    /// 1.5 for 7 are OpenCV's suggestions).
    pub poly_sigma: f64,
    /// Bit set of [`OPTFLOW_USE_INITIAL_FLOW`] and [`OPTFLOW_FARNEBACK_GAUSSIAN`] (and the
    /// extension [`FARNEBACK_INCREMENTAL`]).
    pub flags: u32,
    /// When to give up ([`FlowError::DeadlinePassed`]): polled before each pyramid level and
    /// each iteration. Not serialised; [`Deadline::NEVER`] by default.
    ///
    /// [`FlowError::DeadlinePassed`]: crate::flow::FlowError::DeadlinePassed
    #[serde(skip)]
    pub deadline: Deadline,
}

impl Default for FarnebackParams {
    /// OpenCV's documented example settings: `0.5, 3, 15, 3, 5, 1.2, 0`.
    fn default() -> Self {
        Self {
            pyr_scale: 0.5,
            levels: 3,
            winsize: 15,
            iterations: 3,
            poly_n: 5,
            poly_sigma: 1.2,
            flags: 0,
            deadline: Deadline::NEVER,
        }
    }
}

impl FarnebackParams {
    /// Whether [`OPTFLOW_USE_INITIAL_FLOW`] is set.
    pub fn use_initial_flow(&self) -> bool {
        self.flags & OPTFLOW_USE_INITIAL_FLOW != 0
    }

    /// Whether [`OPTFLOW_FARNEBACK_GAUSSIAN`] is set.
    pub fn gaussian_window(&self) -> bool {
        self.flags & OPTFLOW_FARNEBACK_GAUSSIAN != 0
    }

    /// Whether [`FARNEBACK_INCREMENTAL`] is set.
    pub fn incremental(&self) -> bool {
        self.flags & FARNEBACK_INCREMENTAL != 0
    }

    /// The same parameters with `flag` set or cleared.
    pub fn with_flag(mut self, flag: u32, on: bool) -> Self {
        if on {
            self.flags |= flag;
        } else {
            self.flags &= !flag;
        }
        self
    }

    /// Checks the ranges OpenCV asserts (and a few it silently assumes).
    pub fn validate(&self) -> Result<(), String> {
        if !(self.pyr_scale > 0.0 && self.pyr_scale < 1.0) {
            return Err(format!(
                "pyr_scale must lie in (0, 1), got {}",
                self.pyr_scale
            ));
        }
        if self.levels > 16 {
            return Err(format!("levels must be at most 16, got {}", self.levels));
        }
        if self.winsize < 1 || self.winsize > 101 {
            return Err(format!(
                "winsize must lie in 1..=101 pixels, got {}",
                self.winsize
            ));
        }
        if self.iterations < 1 || self.iterations > 100 {
            return Err(format!(
                "iterations must lie in 1..=100, got {}",
                self.iterations
            ));
        }
        if self.poly_n.is_multiple_of(2) || !(3..=11).contains(&self.poly_n) {
            return Err(format!(
                "poly_n must be odd and in 3..=11, got {}",
                self.poly_n
            ));
        }
        if !(self.poly_sigma.is_finite() && self.poly_sigma >= 0.0) {
            return Err(format!(
                "poly_sigma must be a non-negative number, got {}",
                self.poly_sigma
            ));
        }
        let known = OPTFLOW_USE_INITIAL_FLOW | OPTFLOW_FARNEBACK_GAUSSIAN | FARNEBACK_INCREMENTAL;
        if self.flags & !known != 0 {
            return Err(format!("unknown flag bits {:#x}", self.flags & !known));
        }
        Ok(())
    }
}
