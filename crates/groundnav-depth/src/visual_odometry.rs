//! Visual odometry on the floor: the camera's planar motion between two frames from how the
//! floor moved.
//!
//! The floor is a plane at the camera's known height, so a floor pixel's inverse perspective
//! ([`crate::floor_geometry::inverse_perspective`]) is a metric point on it: the ground
//! plane's homography between the frames, restricted to planar motion (no roll, pitch or
//! height change), is a 2-D rigid motion of those points, and the camera height gives its
//! scale. [`floor_motion`]:
//!
//! 1. both frames are brought to about [`VoParams::work_width`] pixels across and the dense
//!    Farneback flow is computed from the first to the second, started from the flow a
//!    predicted motion would give on a flat floor (when one is given);
//! 2. on a grid of the first frame's floor pixels (the floor mask eroded, so that no sample
//!    sits on an obstacle's edge; textured, so that the flow is the frames' and not the
//!    smoothing's; nearer than [`VoParams::max_range_m`]), each pixel and where the flow takes
//!    it are put on the floor, `p1` in the first frame's ground frame, `p2` in the second's;
//! 3. `p1 = R(θ) p2 + t` is fitted robustly: RANSAC on pairs of points, then weighted least
//!    squares on the inliers (the weights and the inlier test follow the range: a pixel of
//!    flow error is `r² / (f h)` metres on the floor at range `r`), twice;
//! 4. steps 1-3 again with the flow started from the motion found ([`VoParams::passes`]), so
//!    that the result does not lean on the prediction.
//!
//! `t` is where the second camera's foot point is in the first's ground frame (metres,
//! forward and left) and `θ` its change of heading (radians, positive left).

use crate::floor_geometry::{FloorMask, PriorScene, inverse_perspective, prior_flow};
use crate::flow::{
    FARNEBACK_INCREMENTAL, FarnebackParams, FlowError, FlowField, farneback, farneback_from,
};
use crate::motion::CameraMotion;
use groundnav_core::Plane;
use groundnav_core::camera::{CameraMount, Intrinsics};
use groundnav_core::rng::Xoshiro256;
use nalgebra::{Matrix3, Vector3};

/// A planar motion of the camera: where the second camera's foot point is in the first
/// camera's ground frame, and how much it turned.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PlanarMotion {
    /// Ahead of the first camera's foot point, metres.
    pub forward_m: f64,
    /// To its left, metres.
    pub left_m: f64,
    /// Change of heading, radians (positive turns left).
    pub yaw_rad: f64,
}

impl PlanarMotion {
    /// The same motion as a [`CameraMotion`] of the camera frames, for a camera mounted as
    /// `mount` (the floor stays at the camera's height; the pitch does not change).
    pub fn camera_motion(&self, mount: &CameraMount) -> CameraMotion {
        let g = mount.camera_to_ground();
        let (s, c) = self.yaw_rad.sin_cos();
        let rz = Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0);
        CameraMotion {
            translation_m: g.transpose() * Vector3::new(self.forward_m, self.left_m, 0.0),
            rotation: g.transpose() * rz * g,
        }
    }

    /// A floor point of the second camera's ground frame in the first's, metres.
    pub fn apply(&self, p: [f64; 2]) -> [f64; 2] {
        let (s, c) = self.yaw_rad.sin_cos();
        [
            c * p[0] - s * p[1] + self.forward_m,
            s * p[0] + c * p[1] + self.left_m,
        ]
    }
}

/// Settings of [`floor_motion`]. The defaults are for 640x480 frames of a camera 8-15 cm
/// above the floor.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VoParams {
    /// The frames are averaged down by a whole factor to at most about this width, pixels
    /// (default 320).
    pub work_width: usize,
    /// Spacing of the sampled floor pixels at the working size, pixels (default 4).
    pub grid_step_px: usize,
    /// Floor farther than this from the camera's foot point is not sampled, metres
    /// (default 1.2: beyond, half a pixel of flow is several centimetres on the floor).
    pub max_range_m: f64,
    /// Floor nearer than this is not sampled either, metres (default 0.3: for a camera 10 cm
    /// high, one car step of 6 cm moves the nearest floor a hundred pixels and more, beyond
    /// what the flow follows).
    pub min_range_m: f64,
    /// A sample needs floor this many working pixels around it, every way (default 3).
    pub mask_margin_px: usize,
    /// A sample needs a grey-level gradient at least this large, levels per working pixel
    /// (default 3).
    pub min_gradient: f32,
    /// Flow error, working pixels, that the inlier test and the weights allow (default 0.5).
    pub flow_error_px: f64,
    /// Floor error allowed on top of the flow's, metres (default 0.003).
    pub floor_error_m: f64,
    /// Flow and fit rounds (default 2): the first starts from the prediction (or no flow),
    /// each next one from the motion the last found, so that a wrong prediction does not
    /// bias the result.
    pub passes: usize,
    /// RANSAC draws (default 128; seeded, so the result is repeatable).
    pub ransac_draws: usize,
    /// Fewer inliers than this and the estimate is refused (default 30).
    pub min_inliers: usize,
    /// The flow's settings (OpenCV's defaults; started from the prediction's flow when one
    /// is given).
    pub farneback: FarnebackParams,
}

impl Default for VoParams {
    fn default() -> Self {
        Self {
            work_width: 320,
            grid_step_px: 4,
            max_range_m: 1.2,
            min_range_m: 0.3,
            mask_margin_px: 3,
            min_gradient: 3.0,
            flow_error_px: 0.5,
            floor_error_m: 0.003,
            passes: 2,
            ransac_draws: 128,
            min_inliers: 30,
            farneback: FarnebackParams::default(),
        }
    }
}

/// A motion found by [`floor_motion`], and how well the floor agreed on it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VoEstimate {
    /// The motion.
    pub motion: PlanarMotion,
    /// Floor samples tracked into the second frame.
    pub tracked: usize,
    /// Samples that agree with the motion.
    pub inliers: usize,
    /// Root mean square of the inliers' floor residuals, metres.
    pub rms_m: f64,
}

impl VoEstimate {
    /// Inliers over tracked samples, in `[0, 1]`.
    pub fn inlier_fraction(&self) -> f64 {
        self.inliers as f64 / self.tracked.max(1) as f64
    }
}

/// Why no motion came out.
#[derive(Debug, PartialEq, thiserror::Error)]
pub enum VoError {
    /// The two frames differ in size.
    #[error("the frames differ in size: {0}x{1} and {2}x{3}")]
    SizeMismatch(usize, usize, usize, usize),
    /// The flow failed.
    #[error("flow: {0}")]
    Flow(#[from] FlowError),
    /// Too little textured floor, or too few samples agreeing on one motion.
    #[error("{inliers} of {tracked} floor samples agree on a motion; {needed} are needed")]
    TooFewInliers {
        /// Samples tracked.
        tracked: usize,
        /// Samples that agreed on the best motion.
        inliers: usize,
        /// [`VoParams::min_inliers`].
        needed: usize,
    },
}

/// One sampled floor point in both frames, and its weight.
#[derive(Debug, Clone, Copy)]
struct Pair {
    p1: [f64; 2],
    p2: [f64; 2],
    /// Allowed residual, metres.
    tolerance_m: f64,
}

/// The camera's planar motion from `prev` to `next` (grey frames of the size `k` describes,
/// any size of `mask`: it is the first frame's floor, scaled to the frames), for a camera
/// mounted as `mount`. `predicted` (if any) starts the flow from the flat floor's flow under
/// it; the result does not have to agree with it.
pub fn floor_motion(
    prev: &Plane,
    next: &Plane,
    mask: &FloorMask,
    k: &Intrinsics,
    mount: &CameraMount,
    predicted: Option<PlanarMotion>,
    params: &VoParams,
) -> Result<VoEstimate, VoError> {
    if (prev.width(), prev.height()) != (next.width(), next.height()) {
        return Err(VoError::SizeMismatch(
            prev.width(),
            prev.height(),
            next.width(),
            next.height(),
        ));
    }
    let factor = (prev.width() / params.work_width.max(8)).max(1);
    let (a, b) = (prev.downsample(factor), next.downsample(factor));
    let kw = k.scaled_to(a.width() as u32, a.height() as u32);
    let scene = PriorScene::FlatFloor { far_m: 20.0 };
    let mut start = predicted;
    let mut best: Option<VoEstimate> = None;
    for pass in 0..params.passes.max(1) {
        // From the second pass on, the start is this function's own estimate: only the change
        // of the flow is regularised, so weak texture keeps it instead of shrinking to zero.
        let fb = if pass == 0 {
            params.farneback
        } else {
            params.farneback.with_flag(FARNEBACK_INCREMENTAL, true)
        };
        let flow = match start {
            Some(m) => {
                let initial = prior_flow(&kw, mount, &m.camera_motion(mount), &scene);
                farneback_from(&a, &b, &initial, &fb)?
            }
            None => farneback(&a, &b, &fb)?,
        };
        let pairs = floor_pairs(&a, &flow, mask, &kw, mount, params);
        match fit_rigid(&pairs, params) {
            Ok(e) => {
                start = Some(e.motion);
                best = Some(e);
            }
            Err(e) => return best.ok_or(e),
        }
    }
    best.ok_or(VoError::TooFewInliers {
        tracked: 0,
        inliers: 0,
        needed: params.min_inliers,
    })
}

/// The sampled floor points of the first frame and where the flow puts them in the second.
fn floor_pairs(
    a: &Plane,
    flow: &FlowField,
    mask: &FloorMask,
    k: &Intrinsics,
    mount: &CameraMount,
    params: &VoParams,
) -> Vec<Pair> {
    let (w, h) = (a.width(), a.height());
    let (mw, mh) = (mask.width(), mask.height());
    let floor_at = |x: isize, y: isize| {
        if x < 0 || y < 0 || x >= w as isize || y >= h as isize {
            return false;
        }
        let mx = ((x as f64 + 0.5) * mw as f64 / w as f64) as usize;
        let my = ((y as f64 + 0.5) * mh as f64 / h as f64) as usize;
        mask.is_floor(mx.min(mw - 1), my.min(mh - 1))
    };
    let m = params.mask_margin_px as isize;
    let step = params.grid_step_px.max(1);
    let per_px = 1.0 / (k.fy * mount.height_m);
    let mut pairs = Vec::new();
    for y in (1..h - 1).step_by(step) {
        for x in (1..w - 1).step_by(step) {
            let (xi, yi) = (x as isize, y as isize);
            let floor = [(0, 0), (-m, 0), (m, 0), (0, -m), (0, m)]
                .iter()
                .all(|&(dx, dy)| floor_at(xi + dx, yi + dy));
            if !floor {
                continue;
            }
            let gx = (a.at(x + 1, y) - a.at(x - 1, y)) * 0.5;
            let gy = (a.at(x, y + 1) - a.at(x, y - 1)) * 0.5;
            if gx.hypot(gy) < params.min_gradient {
                continue;
            }
            let [du, dv] = flow.at(x, y);
            let (u2, v2) = (x as f64 + du as f64, y as f64 + dv as f64);
            if !(du.is_finite() && dv.is_finite())
                || u2 < 0.0
                || v2 < 0.0
                || u2 > (w - 1) as f64
                || v2 > (h - 1) as f64
            {
                continue;
            }
            let (Some(p1), Some(p2)) = (
                inverse_perspective(k, mount, x as f64, y as f64),
                inverse_perspective(k, mount, u2, v2),
            ) else {
                continue;
            };
            let r = p1.range_m().max(p2.range_m());
            if r > params.max_range_m || p1.range_m().min(p2.range_m()) < params.min_range_m {
                continue;
            }
            pairs.push(Pair {
                p1: [p1.forward_m, p1.left_m],
                p2: [p2.forward_m, p2.left_m],
                tolerance_m: params.floor_error_m + params.flow_error_px * r * r * per_px,
            });
        }
    }
    pairs
}

/// The weighted least-squares rigid motion taking the `p2` of `pairs` onto their `p1`
/// (weights 1 / tolerance²), or `None` for no pairs.
fn least_squares(pairs: &[&Pair]) -> Option<PlanarMotion> {
    let (mut sw, mut c1, mut c2) = (0.0, [0.0; 2], [0.0; 2]);
    for p in pairs {
        let wgt = 1.0 / (p.tolerance_m * p.tolerance_m);
        sw += wgt;
        for i in 0..2 {
            c1[i] += wgt * p.p1[i];
            c2[i] += wgt * p.p2[i];
        }
    }
    if sw <= 0.0 {
        return None;
    }
    let c1 = [c1[0] / sw, c1[1] / sw];
    let c2 = [c2[0] / sw, c2[1] / sw];
    let (mut dot, mut cross) = (0.0, 0.0);
    for p in pairs {
        let wgt = 1.0 / (p.tolerance_m * p.tolerance_m);
        let a = [p.p2[0] - c2[0], p.p2[1] - c2[1]];
        let b = [p.p1[0] - c1[0], p.p1[1] - c1[1]];
        dot += wgt * (a[0] * b[0] + a[1] * b[1]);
        cross += wgt * (a[0] * b[1] - a[1] * b[0]);
    }
    let yaw_rad = cross.atan2(dot);
    let rotated = PlanarMotion {
        yaw_rad,
        ..PlanarMotion::default()
    }
    .apply(c2);
    Some(PlanarMotion {
        forward_m: c1[0] - rotated[0],
        left_m: c1[1] - rotated[1],
        yaw_rad,
    })
}

fn residual(m: &PlanarMotion, p: &Pair) -> f64 {
    let q = m.apply(p.p2);
    (q[0] - p.p1[0]).hypot(q[1] - p.p1[1])
}

fn inliers<'a>(m: &PlanarMotion, pairs: &'a [Pair]) -> Vec<&'a Pair> {
    pairs
        .iter()
        .filter(|p| residual(m, p) <= p.tolerance_m)
        .collect()
}

/// RANSAC over pairs of samples, then least squares on the inliers, twice.
fn fit_rigid(pairs: &[Pair], params: &VoParams) -> Result<VoEstimate, VoError> {
    let refused = |inliers: usize| VoError::TooFewInliers {
        tracked: pairs.len(),
        inliers,
        needed: params.min_inliers,
    };
    if pairs.len() < params.min_inliers.max(2) {
        return Err(refused(0));
    }
    let mut rng = Xoshiro256::new(0x05EE_D0D0);
    let mut best: Option<(usize, PlanarMotion)> = None;
    for _ in 0..params.ransac_draws {
        let i = (rng.next_u64() % pairs.len() as u64) as usize;
        let j = (rng.next_u64() % pairs.len() as u64) as usize;
        let (a, b) = (&pairs[i], &pairs[j]);
        let apart = (a.p1[0] - b.p1[0]).hypot(a.p1[1] - b.p1[1]);
        if i == j || apart < 0.05 {
            continue;
        }
        let Some(m) = least_squares(&[a, b]) else {
            continue;
        };
        let n = inliers(&m, pairs).len();
        if best.is_none_or(|(k, _)| n > k) {
            best = Some((n, m));
        }
    }
    let Some((_, mut motion)) = best else {
        return Err(refused(0));
    };
    for _ in 0..2 {
        let set = inliers(&motion, pairs);
        if set.len() < params.min_inliers {
            return Err(refused(set.len()));
        }
        motion = least_squares(&set).ok_or_else(|| refused(0))?;
    }
    let set = inliers(&motion, pairs);
    if set.len() < params.min_inliers {
        return Err(refused(set.len()));
    }
    let rms_m = (set
        .iter()
        .map(|p| residual(&motion, p).powi(2))
        .sum::<f64>()
        / set.len() as f64)
        .sqrt();
    Ok(VoEstimate {
        motion,
        tracked: pairs.len(),
        inliers: set.len(),
        rms_m,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const MOUNT: CameraMount = CameraMount::SIMULATED_CAR;

    fn texture(x: f64, y: f64) -> f64 {
        // A floor texture in metres: sinusoids of 2-9 cm wavelength in several directions.
        let mut v = 0.0;
        for i in 0..9 {
            let angle = i as f64 * 0.7;
            let wl = 0.02 + 0.008 * i as f64;
            let k = std::f64::consts::TAU / wl;
            v += (k * (x * angle.cos() + y * angle.sin()) + i as f64).sin() * 20.0;
        }
        128.0 + v
    }

    /// The view of the textured floor from a camera whose foot point is at `at` in the floor's
    /// frame (metres, forward, left, heading), 640x480; above the horizon a flat grey.
    fn view(k: &Intrinsics, at: PlanarMotion) -> Plane {
        Plane::from_fn(k.width as usize, k.height as usize, |u, v| {
            match MOUNT.pixel_to_floor(k, u as f64, v as f64) {
                Some(p) => {
                    let q = at.apply(p);
                    texture(q[0], q[1]) as f32
                }
                None => 128.0,
            }
        })
    }

    fn all_floor(k: &Intrinsics) -> FloorMask {
        let horizon = MOUNT.horizon_v(k);
        FloorMask::from_fn(k.width as usize, k.height as usize, |_, y| {
            y as f64 > horizon + 2.0
        })
    }

    /// A synthetic pair with a known motion (6 cm ahead, 1 cm left, 3° left): recovered to
    /// 1 mm and 0.1° from a right prediction and from a wrong one (15 % short, no turn: the
    /// second pass does not lean on it), with nearly every sample an inlier. Without a
    /// prediction the flow cannot reach that far at the bottom of the image, but a small
    /// motion (2 cm, 1°) is found from no flow at all.
    #[test]
    fn a_known_planar_motion_is_recovered_from_a_synthetic_pair() {
        let k = Intrinsics::raspberry_pi_640x480();
        let mask = all_floor(&k);
        let a = view(&k, PlanarMotion::default());
        let truth = PlanarMotion {
            forward_m: 0.06,
            left_m: 0.01,
            yaw_rad: 3f64.to_radians(),
        };
        let b = view(&k, truth);
        let wrong = PlanarMotion {
            forward_m: 0.06 * 0.85,
            left_m: 0.0,
            yaw_rad: 0.0,
        };
        let small = PlanarMotion {
            forward_m: 0.02,
            left_m: 0.0,
            yaw_rad: 1f64.to_radians(),
        };
        let c = view(&k, small);
        for (next, truth, predicted) in [
            (&b, truth, Some(truth)),
            (&b, truth, Some(wrong)),
            (&c, small, None),
        ] {
            let e =
                floor_motion(&a, next, &mask, &k, &MOUNT, predicted, &VoParams::default()).unwrap();
            let m = e.motion;
            assert!(
                (m.forward_m - truth.forward_m).abs() < 0.001
                    && (m.left_m - truth.left_m).abs() < 0.001
                    && (m.yaw_rad - truth.yaw_rad).abs() < 0.1f64.to_radians(),
                "predicted {predicted:?}: {e:?} vs {truth:?}"
            );
            assert!(e.inlier_fraction() > 0.8, "{e:?}");
        }
    }

    /// Standing still gives no motion; samples outside the mask are not used (a mask with no
    /// floor refuses the estimate with a clear error).
    #[test]
    fn no_motion_and_no_floor() {
        let k = Intrinsics::raspberry_pi_640x480();
        let a = view(&k, PlanarMotion::default());
        let e = floor_motion(
            &a,
            &a,
            &all_floor(&k),
            &k,
            &MOUNT,
            None,
            &VoParams::default(),
        )
        .unwrap();
        assert!(e.motion.forward_m.abs() < 1e-3 && e.motion.yaw_rad.abs() < 1e-3);
        let none = FloorMask::from_fn(640, 480, |_, _| false);
        let err = floor_motion(&a, &a, &none, &k, &MOUNT, None, &VoParams::default());
        assert!(
            matches!(err, Err(VoError::TooFewInliers { tracked: 0, .. })),
            "{err:?}"
        );
    }

    /// The rigid fit ignores a third of the samples moved at random (outliers: obstacles'
    /// edges, wrong flow) and finds the motion of the rest exactly.
    #[test]
    fn the_fit_is_robust_to_outliers() {
        let truth = PlanarMotion {
            forward_m: 0.05,
            left_m: -0.02,
            yaw_rad: -0.1,
        };
        let mut rng = Xoshiro256::new(3);
        let pairs: Vec<Pair> = (0..300)
            .map(|i| {
                let p2 = [0.2 + rng.next_f64(), rng.next_f64() - 0.5];
                let mut p1 = truth.apply(p2);
                if i % 3 == 0 {
                    p1[0] += 0.1 + rng.next_f64() * 0.3;
                    p1[1] -= rng.next_f64() * 0.2;
                }
                Pair {
                    p1,
                    p2,
                    tolerance_m: 0.01,
                }
            })
            .collect();
        let e = fit_rigid(&pairs, &VoParams::default()).unwrap();
        assert_eq!(e.inliers, 200);
        let m = e.motion;
        assert!((m.forward_m - 0.05).abs() < 1e-9 && (m.left_m + 0.02).abs() < 1e-9);
        assert!((m.yaw_rad + 0.1).abs() < 1e-9);
    }

    /// The camera motion of a planar motion moves floor pixels where the planar motion says:
    /// a floor point seen from the second camera, put back in the first camera's ground frame.
    #[test]
    fn planar_and_camera_motions_agree() {
        let k = Intrinsics::raspberry_pi_640x480();
        let m = PlanarMotion {
            forward_m: 0.1,
            left_m: 0.03,
            yaw_rad: 0.2,
        };
        let cm = m.camera_motion(&MOUNT);
        let (u, v) = (300.0, 400.0);
        let z = MOUNT.floor_depth(&k, u, v).unwrap();
        let (u2, v2) = cm.reproject(&k, u, v, z).unwrap();
        let p1 = MOUNT.pixel_to_floor(&k, u, v).unwrap();
        let p2 = MOUNT.pixel_to_floor(&k, u2, v2).unwrap();
        let back = m.apply(p2);
        assert!((back[0] - p1[0]).abs() < 1e-9 && (back[1] - p1[1]).abs() < 1e-9);
    }
}
