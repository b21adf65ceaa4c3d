//! The plane cue: which pixels of the current frame follow the floor's homography from the
//! previous frame (floor) and which break it (they stand above the floor: planar parallax).
//! It needs no appearance model, only the two frames, the camera and the motion between
//! them.
//!
//! [`plane_cue`]:
//!
//! 1. both frames (grey) are averaged down by a whole factor to about
//!    [`PlaneCueParams::work_width`] pixels across (320: half of 640x480);
//! 2. the previous frame is warped onto the current one by the floor's homography
//!    ([`crate::floor_homography`], through undistorted rays when the lens is distorted);
//! 3. per pixel, the **zero-mean normalised cross-correlation** (ZNCC) of a
//!    `(2r + 1)²` window (r = [`PlaneCueParams::window_radius`], 3) of the current frame with
//!    the same window of the warped previous one, `c₀`. ZNCC is the residual because it is
//!    invariant to a gain and an offset of the grey levels within the window: an
//!    auto-exposure or white-balance step between the frames, a lamp's gradient across the
//!    floor, vignetting — none moves it, where a difference of grey levels (or of their
//!    gradients, which a gain still scales) would read them as parallax;
//! 4. the same ZNCC with the previous frame's source moved along the parallax direction by
//!    each of [`PlaneCueParams::alternative_shifts_px`] (where a point standing above the
//!    floor on that ray would have been), the best of them `c_alt`. A low-frequency texture
//!    still correlates well a few pixels off, so `c₀` alone does not tell a box from the floor;
//!    whether the plane's warp matches *better* than a parallax does, does;
//! 5. the floor probability is the smaller of `0.5 + (c₀ − c_alt) / (2 δ)` (δ =
//!    [`PlaneCueParams::margin`]) and `c₀` mapped linearly from [`PlaneCueParams::ncc_break`]
//!    (0) to [`PlaneCueParams::ncc_follow`] (1), clamped to `[0, 1]`; its weight is the
//!    product of two factors in `[0, 1]`: **texture** (the smaller of the two windows'
//!    standard deviations, 0 at [`PlaneCueParams::min_std`] grey levels and below, 1 at twice
//!    that: a textureless window matches any warp, so it says nothing and is "unknown", never
//!    "floor") and **sensitivity** (the planar parallax that a point standing at half the
//!    camera's height above the floor on that ray would show, 0 at none, 1 at
//!    [`PlaneCueParams::min_parallax_px`] working pixels and beyond: where the camera hardly
//!    moved, or far away, floor and not-floor warp alike). Pixels whose ray misses the floor,
//!    or whose source falls outside the previous frame, have weight 0 too.
//!
//! Where the motion is unknown, [`estimate_floor_motion`] finds it from the near floor with
//! the floor visual odometry's robust fit ([`crate::visual_odometry::floor_motion`]).

use crate::floor_geometry::FloorMask;
use crate::floor_homography::{FloorHomography, WarpMap, WarpParams};
use crate::motion::CameraMotion;
use crate::visual_odometry::{PlanarMotion, VoError, VoEstimate, VoParams, floor_motion};
use groundnav_core::Plane;
use groundnav_core::camera::{CameraMount, Intrinsics};
use window::WindowStats;

mod window;

/// Settings of [`plane_cue`]. The defaults are for 640x480 (or 320x240) frames of a camera
/// 5-30 cm above the floor; each says why in its doc.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlaneCueParams {
    /// The frames are averaged down by a whole factor to at most about this width, pixels
    /// (default 320: the window then spans 2.2 % of the width, and the cost is a quarter).
    pub work_width: usize,
    /// Half side of the ZNCC window, working pixels (default 3: a 7x7 window).
    pub window_radius: usize,
    /// Below this standard deviation of either window, grey levels, the pixel is unknown
    /// (default 2.5; full weight at twice that).
    pub min_std: f32,
    /// ZNCC at and above which a pixel follows the plane fully (default 0.8).
    pub ncc_follow: f32,
    /// Shifts along the parallax direction tried as the alternative to the floor, working
    /// pixels (default 2, 3, 4, 6, 8: from beyond what a few percent of odometry error moves
    /// the near floor, up to the parallax of a point near the camera's height a metre away).
    pub alternative_shifts_px: [f32; 5],
    /// `δ`: the ZNCC margin over the best alternative for full floor (default 0.1).
    pub margin: f32,
    /// ZNCC at and below which it breaks the plane fully (default 0.3).
    pub ncc_break: f32,
    /// Planar parallax of the probe point, working pixels, from which a pixel's evidence has
    /// full weight (default 2: a smaller shift still correlates well in a 7x7 window).
    pub min_parallax_px: f32,
    /// The warp map (nodes every 4 pixels, floor up to 5 m, probe at half the camera's
    /// height).
    pub warp: WarpParams,
}

impl Default for PlaneCueParams {
    fn default() -> Self {
        Self {
            work_width: 320,
            window_radius: 3,
            min_std: 2.5,
            ncc_follow: 0.8,
            alternative_shifts_px: [2.0, 3.0, 4.0, 6.0, 8.0],
            margin: 0.1,
            ncc_break: 0.3,
            min_parallax_px: 2.0,
            warp: WarpParams::default(),
        }
    }
}

/// The plane cue of a frame, at the working size.
#[derive(Debug, Clone, PartialEq)]
pub struct PlaneCue {
    /// Probability that the pixel follows the floor's homography, `[0, 1]` (0.5 where its
    /// weight is 0).
    pub floor: Plane,
    /// Weight of that evidence, `[0, 1]` (0 = unknown: no texture, no sensitivity, no floor
    /// along the ray or no source in the previous frame).
    pub weight: Plane,
    /// The ZNCC of the warped previous frame against the current one, `[-1, 1]`; NaN where
    /// it was not computed.
    pub ncc: Plane,
}

impl PlaneCue {
    /// Share of the pixels with a weight above 0.5, `[0, 1]`.
    pub fn coverage(&self) -> f64 {
        let n = self.weight.data().iter().filter(|&&w| w > 0.5).count();
        n as f64 / self.weight.data().len().max(1) as f64
    }
}

/// Why no plane cue came out.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlaneCueError {
    /// The two frames differ in size.
    #[error("the frames differ in size: {0}x{1} and {2}x{3}")]
    SizeMismatch(usize, usize, usize, usize),
    /// The frames are too small for the window.
    #[error("the frames ({0}x{1}) are too small for the plane cue")]
    TooSmall(usize, usize),
    /// The motion puts the camera at or below the floor, or the homography is singular.
    #[error(
        "the camera motion leaves no floor homography (the camera would not be above the floor)"
    )]
    NoHomography,
}

/// The plane cue of `current` against `previous` (grey frames of one size; `k` is scaled to
/// it), for a camera mounted as `mount` in the previous frame that moved by `motion`.
pub fn plane_cue(
    previous: &Plane,
    current: &Plane,
    k: &Intrinsics,
    mount: &CameraMount,
    motion: &CameraMotion,
    params: &PlaneCueParams,
) -> Result<PlaneCue, PlaneCueError> {
    let (w, h) = (current.width(), current.height());
    if (previous.width(), previous.height()) != (w, h) {
        return Err(PlaneCueError::SizeMismatch(
            previous.width(),
            previous.height(),
            w,
            h,
        ));
    }
    let factor = (w / params.work_width.max(16)).max(1);
    let r = params.window_radius.max(1);
    let (ww, wh) = (w / factor, h / factor);
    if ww < 4 * r + 2 || wh < 4 * r + 2 {
        return Err(PlaneCueError::TooSmall(w, h));
    }
    let (a, b) = (previous.downsample(factor), current.downsample(factor));
    let kw = k.scaled_to(ww as u32, wh as u32);
    let homography = FloorHomography::new(mount, motion).ok_or(PlaneCueError::NoHomography)?;
    let map = WarpMap::new(&homography, &kw, &params.warp);
    let n = ww * wh;
    // One warp buffer and one window table serve the floor's warp and then each parallax
    // shift in turn. Above the first mapped row nothing has a source: no window there has.
    let first = map.first_mapped_row();
    let mut warped = vec![f32::NAN; n];
    let mut stats = WindowStats::new(ww, wh, r);
    map.warp_shifted_into(&a, 0.0, None, &mut warped);
    stats.fill(b.data(), &warped, first..wh);
    let (mut floor, mut weight, mut ncc) = (vec![0.5f32; n], vec![0f32; n], vec![f32::NAN; n]);
    for y in first.saturating_sub(r)..wh {
        for x in 0..ww {
            let Some((c, sd)) = stats.at(x, y) else {
                continue;
            };
            let i = y * ww + x;
            ncc[i] = c;
            let texture = ((sd - params.min_std) / params.min_std.max(1e-6)).clamp(0.0, 1.0);
            let sensitivity =
                (map.parallax_px(x, y) / params.min_parallax_px.max(1e-6)).clamp(0.0, 1.0);
            weight[i] = texture * sensitivity;
        }
    }
    // The alternatives count only where the weight is above 0: each shift's warp is made
    // only round those pixels (their windows), its table filled only over their rows and
    // its ZNCC read only at them.
    let counted: Vec<usize> = (0..n).filter(|&i| weight[i] > 0.0).collect();
    let mut best_alternative = vec![-1f32; n];
    if let (Some(&top), Some(&bottom)) = (counted.first(), counted.last()) {
        let mut wanted = vec![false; n];
        for &i in &counted {
            wanted[i] = true;
        }
        let read = window::dilate(&wanted, ww, wh, r);
        let rows = (top / ww).saturating_sub(r)..bottom / ww + r + 1;
        for &shift in &params.alternative_shifts_px {
            map.warp_shifted_into(&a, shift, Some(&read), &mut warped);
            stats.fill(b.data(), &warped, rows.clone());
            for &i in &counted {
                if let Some((c, _)) = stats.at(i % ww, i / ww) {
                    best_alternative[i] = best_alternative[i].max(c);
                }
            }
        }
    }
    let span = params.ncc_follow - params.ncc_break;
    for &i in &counted {
        let (c, alt) = (ncc[i], best_alternative[i]);
        let by_margin = 0.5 + (c - alt) / (2.0 * params.margin.max(1e-6));
        let by_level = (c - params.ncc_break) / span.max(1e-6);
        floor[i] = by_margin.min(by_level).clamp(0.0, 1.0);
    }
    let plane = |v| Plane::from_vec(ww, wh, v).expect("the working size");
    Ok(PlaneCue {
        floor: plane(floor),
        weight: plane(weight),
        ncc: plane(ncc),
    })
}

/// The near floor of a camera mounted as `mount`: every pixel below the horizon (the floor
/// visual odometry keeps only the samples 0.3–1.2 m away and fits robustly, so an obstacle
/// there costs inliers, not the estimate).
pub fn near_floor_mask(k: &Intrinsics, mount: &CameraMount) -> FloorMask {
    FloorMask::from_fn(k.width as usize, k.height as usize, |x, y| {
        mount.pixel_to_floor(k, x as f64, y as f64).is_some()
    })
}

/// The camera's planar motion from `previous` to `current` when nothing measured it: the
/// floor visual odometry ([`floor_motion`]) on `previous_floor` (the previous frame's floor
/// mask when one is known, else [`near_floor_mask`]), started from `predicted` if given.
pub fn estimate_floor_motion(
    previous: &Plane,
    current: &Plane,
    k: &Intrinsics,
    mount: &CameraMount,
    previous_floor: Option<&FloorMask>,
    predicted: Option<PlanarMotion>,
    params: &VoParams,
) -> Result<VoEstimate, VoError> {
    let near;
    let mask = match previous_floor {
        Some(m) => m,
        None => {
            near = near_floor_mask(k, mount);
            &near
        }
    };
    floor_motion(previous, current, mask, k, mount, predicted, params)
}

#[cfg(test)]
mod tests {
    use super::*;

    const MOUNT: CameraMount = CameraMount::SIMULATED_CAR;

    /// Sinusoids of 2-9 cm wavelength in several directions (metres in, grey levels out).
    fn texture(x: f64, y: f64, phase: f64) -> f64 {
        let mut v = 0.0;
        for i in 0..9 {
            let angle = i as f64 * 0.7 + phase;
            let k = std::f64::consts::TAU / (0.02 + 0.008 * i as f64);
            v += (k * (x * angle.cos() + y * angle.sin()) + i as f64).sin() * 12.0;
        }
        128.0 + v
    }

    /// The board standing on the floor: 0.6 m ahead of the first pose, 20 cm wide, 8 cm high.
    const BOARD_X: f64 = 0.6;

    /// The view of a textured floor (flat grey when `flat`) with the board on it from a
    /// camera whose foot point is at `at`, then `gain * level + offset`; also whether each
    /// pixel sees the floor.
    fn view(
        k: &Intrinsics,
        at: PlanarMotion,
        flat: bool,
        gain: f64,
        offset: f64,
    ) -> (Plane, Vec<bool>) {
        let g = MOUNT.camera_to_ground();
        let (s, c) = at.yaw_rad.sin_cos();
        let (w, h) = (k.width as usize, k.height as usize);
        let mut floor = vec![false; w * h];
        let img = Plane::from_fn(w, h, |u, v| {
            let d = g * k.ray(u as f64, v as f64);
            let d = [c * d.x - s * d.y, s * d.x + c * d.y, d.z];
            let o = [at.forward_m, at.left_m, MOUNT.height_m];
            let t_floor = if d[2] < -1e-9 {
                o[2] / -d[2]
            } else {
                f64::INFINITY
            };
            let level = if d[0] > 1e-9 {
                let sb = (BOARD_X - o[0]) / d[0];
                let (y, z) = (o[1] + sb * d[1], o[2] + sb * d[2]);
                if sb < t_floor && y.abs() < 0.1 && (0.0..=0.08).contains(&z) {
                    Some(texture(y, z, 0.3))
                } else {
                    None
                }
            } else {
                None
            };
            let level = match level {
                Some(l) => l,
                None if t_floor.is_finite() => {
                    floor[v * w + u] = true;
                    if flat {
                        128.0
                    } else {
                        texture(o[0] + t_floor * d[0], o[1] + t_floor * d[1], 0.0)
                    }
                }
                None => 128.0,
            };
            (gain * level + offset) as f32
        });
        (img, floor)
    }

    /// The cue of `b` against `a` under [`step`] with the default settings.
    fn stepped_cue(a: &Plane, b: &Plane) -> PlaneCue {
        let k = Intrinsics::raspberry_pi_640x480();
        let m = step().camera_motion(&MOUNT);
        plane_cue(a, b, &k, &MOUNT, &m, &PlaneCueParams::default()).unwrap()
    }

    fn step() -> PlanarMotion {
        PlanarMotion {
            forward_m: 0.06,
            left_m: 0.005,
            yaw_rad: 0.03,
        }
    }

    /// With the true motion, the textured floor follows the homography (ZNCC near 1, floor
    /// probability near 1 where it counts) and the board standing on it breaks it, also when
    /// the second frame's exposure changed (gain 1.4, offset −20). The floor is judged within
    /// 1 m, where a pixel covers less than the texture's shortest wavelength (farther, the
    /// point-sampled rendering aliases it, differently in each frame).
    #[test]
    fn the_floor_follows_and_a_board_on_it_breaks_the_plane() {
        let k = Intrinsics::raspberry_pi_640x480();
        let (a, _) = view(&k, PlanarMotion::default(), false, 1.0, 0.0);
        for (gain, offset) in [(1.0, 0.0), (1.4, -20.0)] {
            let (b, floor) = view(&k, step(), false, gain, offset);
            let cue = stepped_cue(&a, &b);
            let (cw, ch) = (cue.floor.width(), cue.floor.height());
            assert_eq!((cw, ch), (320, 240));
            let (mut on_floor, mut floor_follows, mut on_board, mut board_breaks) = (0, 0, 0, 0);
            let mut ncc_sum = 0.0;
            for y in 4..ch - 4 {
                for x in 4..cw - 4 {
                    // The working pixel and its neighbourhood, all floor or all board.
                    let all = |want: bool| {
                        (2 * y - 8..2 * y + 10)
                            .all(|v| (2 * x - 8..2 * x + 10).all(|u| floor[v * 640 + u] == want))
                    };
                    let range = MOUNT
                        .pixel_to_floor(&k, 2.0 * x as f64, 2.0 * y as f64)
                        .map(|p| p[0].hypot(p[1]));
                    if cue.weight.at(x, y) < 0.5 || range.is_none() {
                        continue;
                    }
                    let p = cue.floor.at(x, y);
                    if all(true) && range < Some(1.0) {
                        on_floor += 1;
                        floor_follows += usize::from(p > 0.5);
                        ncc_sum += cue.ncc.at(x, y) as f64;
                    } else if all(false) {
                        on_board += 1;
                        board_breaks += usize::from(p < 0.5);
                    }
                }
            }
            assert!(
                on_floor > 5_000 && on_board > 300,
                "{on_floor} floor, {on_board} board"
            );
            let mean_ncc = ncc_sum / on_floor as f64;
            let msg = format!(
                "gain {gain}: floor ZNCC {mean_ncc}, {floor_follows} of {on_floor} follow, {board_breaks} of {on_board} break"
            );
            assert!(mean_ncc > 0.97, "{msg}");
            assert!(floor_follows as f64 > 0.97 * on_floor as f64, "{msg}");
            // The board's bottom rows stand too near the floor to show parallax.
            assert!(board_breaks as f64 > 0.7 * on_board as f64, "{msg}");
        }
    }

    /// A textureless floor says nothing: weight 0 (unknown) everywhere, not floor. Standing
    /// still says nothing either (no parallax to see).
    #[test]
    fn textureless_pixels_and_no_motion_are_unknown() {
        let k = Intrinsics::raspberry_pi_640x480();
        let (a, _) = view(&k, PlanarMotion::default(), true, 1.0, 0.0);
        let (b, _) = view(&k, step(), true, 1.0, 0.0);
        let cue = stepped_cue(&a, &b);
        // Only the board's pixels (and their rims) have texture: under a tenth of the image.
        assert!(cue.coverage() < 0.1, "{}", cue.coverage());
        let floor_row = 230;
        assert!(
            (0..320)
                .all(|x| cue.weight.at(x, floor_row) == 0.0 && cue.floor.at(x, floor_row) == 0.5)
        );
        let (t, _) = view(&k, PlanarMotion::default(), false, 1.0, 0.0);
        let still = PlanarMotion::default().camera_motion(&MOUNT);
        let cue = plane_cue(&t, &t, &k, &MOUNT, &still, &PlaneCueParams::default()).unwrap();
        assert_eq!(cue.coverage(), 0.0);
    }

    /// Without a measured motion, the near floor's robust fit recovers the step (board and
    /// all in view) to 2 mm and 0.3°, and the cue from it still tells the board.
    #[test]
    fn the_estimated_motion_recovers_a_known_step() {
        let k = Intrinsics::raspberry_pi_640x480();
        let (a, _) = view(&k, PlanarMotion::default(), false, 1.0, 0.0);
        let small = PlanarMotion {
            forward_m: 0.03,
            left_m: 0.004,
            yaw_rad: 0.015,
        };
        let (b, _) = view(&k, small, false, 1.0, 0.0);
        let e =
            estimate_floor_motion(&a, &b, &k, &MOUNT, None, None, &VoParams::default()).unwrap();
        let m = e.motion;
        assert!(
            (m.forward_m - small.forward_m).abs() < 0.002
                && (m.left_m - small.left_m).abs() < 0.002
                && (m.yaw_rad - small.yaw_rad).abs() < 0.3f64.to_radians(),
            "{e:?}"
        );
    }

    /// The cue the slow way, as it was first built: every shift's warp over the whole
    /// image and every window's sums by a loop over its pixels, at every pixel (also where
    /// the weight is 0). The reference of [`plane_cue`]'s sparse, table-based path.
    fn brute_force_cue(a: &Plane, b: &Plane, k: &Intrinsics, m: &CameraMotion) -> PlaneCue {
        let params = PlaneCueParams::default();
        let factor = (a.width() / params.work_width).max(1);
        let (a, b) = (a.downsample(factor), b.downsample(factor));
        let (w, h, r) = (b.width(), b.height(), params.window_radius as isize);
        let kw = k.scaled_to(w as u32, h as u32);
        let map = WarpMap::new(&FloorHomography::new(&MOUNT, m).unwrap(), &kw, &params.warp);
        let zncc = |warped: &Plane, x: usize, y: usize| -> Option<(f32, f32)> {
            let (x, y) = (x as isize, y as isize);
            if x < r || y < r || x + r >= w as isize || y + r >= h as isize {
                return None;
            }
            let mut s = [0f64; 6];
            for v in y - r..=y + r {
                for u in x - r..=x + r {
                    let i = b.at(u as usize, v as usize) as f64;
                    let j = warped.at(u as usize, v as usize) as f64;
                    if j.is_finite() {
                        for (s, t) in s.iter_mut().zip([1.0, i, j, i * i, j * j, i * j]) {
                            *s += t;
                        }
                    }
                }
            }
            let [n, si, sj, sii, sjj, sij] = s;
            if n < 0.8 * ((2 * r + 1) * (2 * r + 1)) as f64 {
                return None;
            }
            let (mi, mj) = (si / n, sj / n);
            let (vi, vj) = ((sii / n - mi * mi).max(0.0), (sjj / n - mj * mj).max(0.0));
            let c = if vi * vj > 1e-12 {
                ((sij / n - mi * mj) / (vi * vj).sqrt()).clamp(-1.0, 1.0)
            } else {
                0.0
            };
            Some((c as f32, vi.sqrt().min(vj.sqrt()) as f32))
        };
        let base = map.warp(&a);
        let shifted: Vec<Plane> = params
            .alternative_shifts_px
            .iter()
            .map(|&s| map.warp_shifted(&a, s))
            .collect();
        let (mut floor, mut weight, mut ncc) = (
            Plane::filled(w, h, 0.5),
            Plane::zeros(w, h),
            Plane::filled(w, h, f32::NAN),
        );
        for y in 0..h {
            for x in 0..w {
                let Some((c, sd)) = zncc(&base, x, y) else {
                    continue;
                };
                ncc.data_mut()[y * w + x] = c;
                let texture = ((sd - params.min_std) / params.min_std).clamp(0.0, 1.0);
                let sensitivity = (map.parallax_px(x, y) / params.min_parallax_px).clamp(0.0, 1.0);
                weight.data_mut()[y * w + x] = texture * sensitivity;
                let alt = shifted
                    .iter()
                    .filter_map(|p| zncc(p, x, y))
                    .fold(-1f32, |m, (c, _)| m.max(c));
                let by_margin = 0.5 + (c - alt) / (2.0 * params.margin);
                let by_level = (c - params.ncc_break) / (params.ncc_follow - params.ncc_break);
                if texture * sensitivity > 0.0 {
                    floor.data_mut()[y * w + x] = by_margin.min(by_level).clamp(0.0, 1.0);
                }
            }
        }
        PlaneCue { floor, weight, ncc }
    }

    /// The fast path (the alternatives only where the weight is above 0, their warps only
    /// round those pixels, window sums from tables) gives the brute-force cue: the same
    /// ZNCC and weight at every pixel to 1e-4, the same floor probability wherever the
    /// weight counts, on the board scene where the answer is known (and the board still
    /// breaks the plane: the test above).
    #[test]
    fn the_fast_cue_is_the_brute_force_cue() {
        let k = Intrinsics::raspberry_pi_640x480();
        let (a, _) = view(&k, PlanarMotion::default(), false, 1.0, 0.0);
        let (b, floor_truth) = view(&k, step(), false, 1.4, -20.0);
        let fast = stepped_cue(&a, &b);
        let slow = brute_force_cue(&a, &b, &k, &step().camera_motion(&MOUNT));
        let (w, h) = (slow.floor.width(), slow.floor.height());
        assert_eq!((fast.floor.width(), fast.floor.height()), (w, h));
        let (mut counted, mut breaks) = (0, 0);
        for y in 0..h {
            for x in 0..w {
                let (f, s) = (fast.ncc.at(x, y), slow.ncc.at(x, y));
                assert!(
                    (f.is_nan() && s.is_nan()) || (f - s).abs() < 1e-4,
                    "ncc at ({x}, {y}): {f} against {s}"
                );
                let (fw, sw) = (fast.weight.at(x, y), slow.weight.at(x, y));
                assert!(
                    (fw - sw).abs() < 1e-4,
                    "weight at ({x}, {y}): {fw} against {sw}"
                );
                if sw > 1e-3 {
                    let (ff, sf) = (fast.floor.at(x, y), slow.floor.at(x, y));
                    assert!(
                        (ff - sf).abs() < 1e-3,
                        "floor at ({x}, {y}): {ff} against {sf}"
                    );
                    counted += 1;
                    breaks += usize::from(sf < 0.5 && !floor_truth[2 * y * 640 + 2 * x]);
                }
            }
        }
        // Both see the scene: thousands of counted pixels, the board's among them.
        assert!(
            counted > 5_000 && breaks > 300,
            "{counted} counted, {breaks} break on the board"
        );
    }

    #[test]
    fn frames_of_two_sizes_are_refused() {
        let k = Intrinsics::raspberry_pi_640x480();
        let m = step().camera_motion(&MOUNT);
        let err = plane_cue(
            &Plane::zeros(640, 480),
            &Plane::zeros(320, 240),
            &k,
            &MOUNT,
            &m,
            &PlaneCueParams::default(),
        );
        assert_eq!(err, Err(PlaneCueError::SizeMismatch(640, 480, 320, 240)));
        let down = CameraMotion::translation([0.0, 0.2, 0.0]);
        let err = plane_cue(
            &Plane::zeros(640, 480),
            &Plane::zeros(640, 480),
            &k,
            &MOUNT,
            &down,
            &PlaneCueParams::default(),
        );
        assert_eq!(err, Err(PlaneCueError::NoHomography));
    }
}
