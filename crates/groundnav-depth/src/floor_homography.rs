//! The floor's homography between two frames, and the previous frame warped by it.
//!
//! The floor is the plane `nᵀ p = d` of the previous camera's frame (`n` the unit normal
//! pointing from the camera down to the floor, `d` the camera's height, metres). With the
//! motion of [`CameraMotion`] (the current camera's centre `t` and axes `R` in the previous
//! camera's frame, so a point goes `p_cur = Rᵀ (p_prev − t)`), a floor point obeys
//! `nᵀ p_prev / d = 1`, hence
//!
//! ```text
//! p_cur = Rᵀ (I − t nᵀ / d) p_prev        H = K Rᵀ (I − t nᵀ / d) K⁻¹
//! ```
//!
//! which is the textbook `K (R' − t' nᵀ / d) K⁻¹` with `R' = Rᵀ` (the previous camera's axes
//! seen from the current one) and `t' = Rᵀ t` (the displacement in the current camera's
//! axes). [`FloorHomography`] holds it on
//! normalised (undistorted) coordinates, so that a lens's distortion is undone on the way in
//! ([`Intrinsics::ray`]) and applied on the way out ([`Intrinsics::project`]): with
//! distortion the map between pixels is not a homography, only between rays.
//!
//! [`WarpMap`] is, for every pixel of the current frame whose ray meets the floor, where that
//! floor point was in the previous frame (pixels), and the *planar parallax* a point standing
//! on that ray at [`WarpParams::probe_height`] times the camera's height above the floor
//! would show instead: how far the previous frame's pixel would move (pixels), the cue's
//! sensitivity there. It is computed exactly on a grid of nodes every [`WarpParams::grid_px`]
//! pixels and bilinearly in between (the map is smooth below the horizon; a cell is left out
//! unless its four nodes see the floor).

use crate::motion::CameraMotion;
use groundnav_core::Plane;
use groundnav_core::camera::{CameraMount, Intrinsics};
use nalgebra::{Matrix3, Vector3};

/// The floor's homography on normalised camera coordinates, previous frame to current.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FloorHomography {
    /// `Rᵀ (I − t nᵀ / d)`: a previous frame's ray (z = 1) to the current frame's, up to scale.
    pub forward: Matrix3<f64>,
    /// Its inverse: a current ray to the previous frame's.
    pub backward: Matrix3<f64>,
    /// The floor's unit normal (pointing down to it) in the current camera's frame.
    pub normal_current: Vector3<f64>,
    /// The current camera's height above the floor, metres.
    pub height_current_m: f64,
    /// The motion it was made from.
    pub motion: CameraMotion,
}

impl FloorHomography {
    /// The homography of the floor of a camera mounted as `mount` (in the previous frame) for
    /// the camera motion `motion`; `None` when the current camera is not above the floor or
    /// the matrix is singular.
    pub fn new(mount: &CameraMount, motion: &CameraMotion) -> Option<Self> {
        let normal = mount.camera_to_ground().transpose() * Vector3::new(0.0, 0.0, -1.0);
        let d = mount.height_m;
        let height_current_m = d - normal.dot(&motion.translation_m);
        if !(d > 0.0 && height_current_m > 1e-6) {
            return None;
        }
        let rt = motion.rotation.transpose();
        let forward = rt * (Matrix3::identity() - motion.translation_m * normal.transpose() / d);
        let backward = forward.try_inverse()?;
        Some(Self {
            forward,
            backward,
            normal_current: rt * normal,
            height_current_m,
            motion: *motion,
        })
    }

    /// The floor point seen at current pixel `(u, v)`, in the current camera's frame
    /// (metres), or `None` when the ray does not descend to the floor.
    pub fn floor_point(&self, k: &Intrinsics, u: f64, v: f64) -> Option<Vector3<f64>> {
        let ray = k.ray(u, v);
        let down = self.normal_current.dot(&ray);
        (down > 1e-9).then(|| ray * (self.height_current_m / down))
    }

    /// Where the floor point seen at current pixel `(u, v)` was in the previous frame
    /// (pixels), through the lens both ways; `None` when the ray misses the floor or the
    /// point was behind the previous camera.
    pub fn previous_pixel(&self, k: &Intrinsics, u: f64, v: f64) -> Option<(f64, f64)> {
        self.floor_point(k, u, v)?;
        k.project(&(self.backward * k.ray(u, v)))
    }
}

/// Settings of [`WarpMap::new`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WarpParams {
    /// Spacing of the exactly computed nodes, pixels (default 4; half that with a lens
    /// distortion).
    pub grid_px: usize,
    /// Floor farther than this from the current camera is left out, metres (default 5).
    pub max_range_m: f64,
    /// Height of the point whose parallax measures the sensitivity, as a fraction of the
    /// camera's height (default 0.5: 5 cm for a camera 10 cm high).
    pub probe_height: f64,
}

impl Default for WarpParams {
    fn default() -> Self {
        Self {
            grid_px: 4,
            max_range_m: 5.0,
            probe_height: 0.5,
        }
    }
}

/// Per current pixel, where its floor point was in the previous frame and the parallax of a
/// point standing above the floor there (module doc).
#[derive(Debug, Clone, PartialEq)]
pub struct WarpMap {
    width: usize,
    height: usize,
    /// `(u, v)` in the previous frame, pixels; NaN where the pixel is not mapped.
    source: Vec<[f32; 2]>,
    /// Planar parallax of the probe point, pixels (0 where not mapped).
    parallax_px: Vec<f32>,
    /// Unit direction in the previous frame from the floor point's pixel towards the probe
    /// point's (where a point above the floor was instead), `[0, 0]` where not mapped.
    direction: Vec<[f32; 2]>,
}

/// One node: the previous pixel, the parallax and its direction, or nothing.
type Node = Option<([f64; 2], f64, [f64; 2])>;

impl WarpMap {
    /// The map for frames of the size `k` describes.
    pub fn new(h: &FloorHomography, k: &Intrinsics, params: &WarpParams) -> Self {
        let (w, ht) = (k.width as usize, k.height as usize);
        // A distorted lens curves the map at the image's sides: nodes twice as dense.
        let g = if k.distortion.is_none() {
            params.grid_px.max(1)
        } else {
            (params.grid_px / 2).max(1)
        };
        let (nx, ny) = ((w - 1).div_ceil(g) + 1, (ht - 1).div_ceil(g) + 1);
        let nodes: Vec<Node> = (0..nx * ny)
            .map(|i| node(h, k, ((i % nx) * g) as f64, ((i / nx) * g) as f64, params))
            .collect();
        let mut source = vec![[f32::NAN; 2]; w * ht];
        let mut parallax_px = vec![0f32; w * ht];
        let mut direction = vec![[0f32; 2]; w * ht];
        let at = |i: usize, j: usize| nodes[(j.min(ny - 1)) * nx + i.min(nx - 1)];
        // Cell by cell: its four nodes once, then its pixels (a cell is left out unless all
        // four see the floor).
        for gy in 0..ht.div_ceil(g) {
            for gx in 0..w.div_ceil(g) {
                let (Some(a), Some(b), Some(c), Some(d)) = (
                    at(gx, gy),
                    at(gx + 1, gy),
                    at(gx, gy + 1),
                    at(gx + 1, gy + 1),
                ) else {
                    continue;
                };
                for y in gy * g..((gy + 1) * g).min(ht) {
                    let fy = (y % g) as f64 / g as f64;
                    for x in gx * g..((gx + 1) * g).min(w) {
                        let fx = (x % g) as f64 / g as f64;
                        let lerp = |a: f64, b: f64, c: f64, d: f64| {
                            (a * (1.0 - fx) + b * fx) * (1.0 - fy) + (c * (1.0 - fx) + d * fx) * fy
                        };
                        let i = y * w + x;
                        source[i] = [
                            lerp(a.0[0], b.0[0], c.0[0], d.0[0]) as f32,
                            lerp(a.0[1], b.0[1], c.0[1], d.0[1]) as f32,
                        ];
                        parallax_px[i] = lerp(a.1, b.1, c.1, d.1) as f32;
                        let (dx, dy) = (
                            lerp(a.2[0], b.2[0], c.2[0], d.2[0]),
                            lerp(a.2[1], b.2[1], c.2[1], d.2[1]),
                        );
                        let n = (dx * dx + dy * dy).sqrt();
                        if n > 1e-9 {
                            direction[i] = [(dx / n) as f32, (dy / n) as f32];
                        }
                    }
                }
            }
        }
        Self {
            width: w,
            height: ht,
            source,
            parallax_px,
            direction,
        }
    }

    /// Width of the current frame, pixels.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Height of the current frame, pixels.
    pub fn height(&self) -> usize {
        self.height
    }

    /// Where current pixel `(x, y)`'s floor point was in the previous frame, or `None`.
    pub fn source(&self, x: usize, y: usize) -> Option<[f32; 2]> {
        let s = self.source[y * self.width + x];
        s[0].is_finite().then_some(s)
    }

    /// The planar parallax of the probe point at current pixel `(x, y)`, pixels.
    pub fn parallax_px(&self, x: usize, y: usize) -> f32 {
        self.parallax_px[y * self.width + x]
    }

    /// The unit direction of the parallax at current pixel `(x, y)` in the previous frame
    /// (`[0, 0]` where not mapped or without parallax).
    pub fn direction(&self, x: usize, y: usize) -> [f32; 2] {
        self.direction[y * self.width + x]
    }

    /// The previous frame warped onto the current one (bilinear; NaN where the pixel is not
    /// mapped or its source falls outside `previous`).
    pub fn warp(&self, previous: &Plane) -> Plane {
        self.warp_shifted(previous, 0.0)
    }

    /// The same with every source moved `shift_px` pixels along its parallax direction: the
    /// warp that a point standing above the floor there would follow.
    pub fn warp_shifted(&self, previous: &Plane, shift_px: f32) -> Plane {
        let mut data = vec![f32::NAN; self.width * self.height];
        self.warp_shifted_into(previous, shift_px, None, &mut data);
        Plane::from_vec(self.width, self.height, data).expect("the map's own size")
    }

    /// [`Self::warp_shifted`] into `out` (row-major, the map's size), computed only where
    /// `only` is true (everywhere when `None`; NaN elsewhere), so that a caller who needs the
    /// warp round a few pixels pays only for those. The values are the same as
    /// [`Self::warp_shifted`]'s.
    pub fn warp_shifted_into(
        &self,
        previous: &Plane,
        shift_px: f32,
        only: Option<&[bool]>,
        out: &mut [f32],
    ) {
        let (pw, ph) = (previous.width() as f32, previous.height() as f32);
        for (i, o) in out.iter_mut().enumerate().take(self.source.len()) {
            *o = f32::NAN;
            if only.is_some_and(|m| !m[i]) {
                continue;
            }
            let ([u, v], [du, dv]) = (self.source[i], self.direction[i]);
            let (u, v) = (u + shift_px * du, v + shift_px * dv);
            if u >= 0.0 && v >= 0.0 && u <= pw - 1.0 && v <= ph - 1.0 {
                *o = previous.sample(u, v);
            }
        }
    }

    /// The first row with a mapped pixel (the height when none is mapped): above it, every
    /// warp is NaN.
    pub fn first_mapped_row(&self) -> usize {
        self.source
            .iter()
            .position(|s| s[0].is_finite())
            .map_or(self.height, |i| i / self.width)
    }
}

/// The exact node at current pixel `(u, v)`.
fn node(h: &FloorHomography, k: &Intrinsics, u: f64, v: f64, params: &WarpParams) -> Node {
    let p = h.floor_point(k, u, v)?;
    if p.norm() > params.max_range_m {
        return None;
    }
    let m = &h.motion;
    // Back to the previous camera's frame: p_prev = R p_cur + t.
    let to_prev = |q: Vector3<f64>| m.rotation * q + m.translation_m;
    let floor = k.project(&to_prev(p))?;
    let probe = k.project(&to_prev(p * (1.0 - params.probe_height)))?;
    let d = [probe.0 - floor.0, probe.1 - floor.1];
    Some(([floor.0, floor.1], d[0].hypot(d[1]), d))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::visual_odometry::PlanarMotion;
    use groundnav_core::lens::Distortion;

    const MOUNT: CameraMount = CameraMount::SIMULATED_CAR;

    /// Brute force: the current pixel's ray put in the room (ground frame of the previous
    /// camera), intersected with the floor `z = 0`, and the point projected by the previous
    /// camera.
    fn brute_force(k: &Intrinsics, m: &PlanarMotion, u: f64, v: f64) -> Option<(f64, f64)> {
        let g = MOUNT.camera_to_ground();
        let (s, c) = m.yaw_rad.sin_cos();
        let yaw = Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0);
        let centre = Vector3::new(m.forward_m, m.left_m, MOUNT.height_m);
        let dir = yaw * g * k.ray(u, v);
        if dir.z >= -1e-9 {
            return None;
        }
        let hit = centre + dir * (centre.z / -dir.z);
        let prev_cam = g.transpose() * (hit - Vector3::new(0.0, 0.0, MOUNT.height_m));
        k.project(&prev_cam)
    }

    /// The homography's previous pixel agrees with the ray–plane intersection to 1e-6 pixel
    /// over the floor of the image, for a pinhole and a fisheye lens, turning and not; the
    /// interpolated map within 0.05 pixel (pinhole) and 0.5 pixel (a 120° fisheye, whose map
    /// curves at the image's sides: 0.31 at most there), a small share of the cue's 7-pixel
    /// window, where the floor is nearer than 2 m.
    #[test]
    fn the_homography_is_the_ray_plane_intersection() {
        let pinhole = Intrinsics::raspberry_pi_640x480();
        let fisheye = Intrinsics::from_hfov(640, 480, 120f64.to_radians())
            .with_distortion(Distortion::from_model("fisheye", &[0.05, -0.01, 0.0, 0.0]).unwrap());
        let motions = [
            PlanarMotion {
                forward_m: 0.06,
                left_m: 0.01,
                yaw_rad: 0.05,
            },
            PlanarMotion {
                forward_m: -0.03,
                left_m: 0.0,
                yaw_rad: -0.2,
            },
        ];
        for (k, tolerance) in [(pinhole, 0.05), (fisheye, 0.5)] {
            for m in &motions {
                let h = FloorHomography::new(&MOUNT, &m.camera_motion(&MOUNT)).unwrap();
                let map = WarpMap::new(&h, &k, &WarpParams::default());
                let mut checked = 0;
                for v in (0..480).step_by(7) {
                    for u in (0..640).step_by(9) {
                        let (uf, vf) = (u as f64, v as f64);
                        let want = brute_force(&k, m, uf, vf);
                        let got = h.previous_pixel(&k, uf, vf);
                        match (want, got) {
                            (Some(a), Some(b)) => {
                                assert!((a.0 - b.0).hypot(a.1 - b.1) < 1e-6, "{a:?} {b:?}");
                                let near = h.floor_point(&k, uf, vf).unwrap().norm() < 2.0;
                                if let (true, Some(s)) = (near, map.source(u, v)) {
                                    let e = (s[0] as f64 - a.0).hypot(s[1] as f64 - a.1);
                                    assert!(e < tolerance, "({u}, {v}): map off by {e}");
                                    checked += 1;
                                }
                            }
                            (None, None) => {}
                            other => panic!("({u}, {v}): {other:?}"),
                        }
                    }
                }
                assert!(checked > 500, "{checked} map pixels checked");
            }
        }
    }

    /// Standing still maps every floor pixel to itself with no parallax; above the horizon
    /// nothing is mapped; a forward step gives the near floor more parallax than the far.
    #[test]
    fn no_motion_is_the_identity_and_parallax_grows_near() {
        let k = Intrinsics::raspberry_pi_640x480();
        let still =
            FloorHomography::new(&MOUNT, &PlanarMotion::default().camera_motion(&MOUNT)).unwrap();
        let map = WarpMap::new(&still, &k, &WarpParams::default());
        let s = map.source(100, 400).unwrap();
        assert_eq!(map.direction(100, 400), [0.0, 0.0]);
        assert!((s[0] - 100.0).abs() < 1e-3 && (s[1] - 400.0).abs() < 1e-3);
        assert_eq!(map.parallax_px(100, 400), 0.0);
        assert!(map.source(100, 10).is_none());
        let step = PlanarMotion {
            forward_m: 0.05,
            ..PlanarMotion::default()
        };
        let h = FloorHomography::new(&MOUNT, &step.camera_motion(&MOUNT)).unwrap();
        let map = WarpMap::new(&h, &k, &WarpParams::default());
        let (near, far) = (map.parallax_px(320, 470), map.parallax_px(320, 170));
        assert!(near > 5.0 * far && far > 0.0, "near {near}, far {far}");
        // Driving ahead, a point above the floor is nearer than the floor point behind it on
        // the same ray, so its image moved more since the previous frame: there it was nearer
        // the focus of expansion, higher up. The direction points up the image.
        let [du, dv] = map.direction(320, 400);
        assert!(dv < -0.99 && du.abs() < 0.1, "{du} {dv}");
    }
}
