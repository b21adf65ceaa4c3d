//! The flat-floor geometry: inverse perspective of floor pixels, the flow the floor would
//! produce (the initial flow for Farneback), and for every image column the distance to the
//! floor's boundary, from the flat-floor geometry and from flow depth, with their agreement.
//!
//! Distances on the floor are horizontal ranges from the camera's foot point, metres.

use crate::flow::FlowField;
use crate::motion::CameraMotion;
use crate::triangulation::DepthMap;
use groundnav_core::camera::{CameraMount, Intrinsics};
use nalgebra::Vector3;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// A floor point in the camera's ground frame (metres: forward, left) and its range.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FloorPoint {
    /// Ahead of the camera's foot point, metres.
    pub forward_m: f64,
    /// To the left of it, metres.
    pub left_m: f64,
}

impl FloorPoint {
    /// Horizontal distance from the camera's foot point, metres.
    pub fn range_m(&self) -> f64 {
        self.forward_m.hypot(self.left_m)
    }
}

/// Inverse perspective: the floor point seen at pixel `(u, v)`, or `None` above the horizon.
pub fn inverse_perspective(
    k: &Intrinsics,
    mount: &CameraMount,
    u: f64,
    v: f64,
) -> Option<FloorPoint> {
    mount
        .pixel_to_floor(k, u, v)
        .map(|[forward_m, left_m]| FloorPoint { forward_m, left_m })
}

/// The floor point under a camera-frame point (metres), i.e. its horizontal position.
pub fn ground_position(mount: &CameraMount, p_cam: &Vector3<f64>) -> FloorPoint {
    let g = mount.camera_to_ground() * p_cam;
    FloorPoint {
        forward_m: g.x,
        left_m: g.y,
    }
}

/// A binary floor mask: `true` where the pixel sees the floor.
#[derive(Debug, Clone, PartialEq)]
pub struct FloorMask {
    width: usize,
    height: usize,
    floor: Vec<bool>,
}

impl FloorMask {
    /// From an 8-bit mask: values of 128 and above are floor (the `floor0.png` convention).
    pub fn from_gray(img: &image::GrayImage) -> Self {
        Self {
            width: img.width() as usize,
            height: img.height() as usize,
            floor: img.as_raw().iter().map(|&g| g >= 128).collect(),
        }
    }

    /// A mask whose pixel `(x, y)` is `f(x, y)`.
    pub fn from_fn(width: usize, height: usize, mut f: impl FnMut(usize, usize) -> bool) -> Self {
        let mut floor = Vec::with_capacity(width * height);
        for y in 0..height {
            for x in 0..width {
                floor.push(f(x, y));
            }
        }
        Self {
            width,
            height,
            floor,
        }
    }

    /// Width in pixels.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Height in pixels.
    pub fn height(&self) -> usize {
        self.height
    }

    /// Whether `(x, y)` sees the floor.
    pub fn is_floor(&self, x: usize, y: usize) -> bool {
        self.floor[y * self.width + x]
    }

    /// For each column, the floor boundary: the lowest non-floor pixel above the bottom run of
    /// floor pixels. [`Boundary::NoFloor`] when the bottom pixel is not floor, and
    /// [`Boundary::Open`] when the floor reaches the top of the image.
    pub fn boundaries(&self) -> Vec<Boundary> {
        self.solid_boundaries(SolidRule::EVERY_PIXEL)
    }

    /// For each column, the floor boundary where isolated non-floor pixels (segmentation
    /// speckle on the floor) do not end the floor: the lowest non-floor pixel `y` such that at
    /// least `rule.min_non_floor_px` of the `rule.window_px` pixels from `y` upwards are not
    /// floor (in proportion where the window is cut by the image's top). [`Boundary::NoFloor`]
    /// when that pixel is the bottom one. With [`SolidRule::EVERY_PIXEL`] this is
    /// [`FloorMask::boundaries`].
    pub fn solid_boundaries(&self, rule: SolidRule) -> Vec<Boundary> {
        let window = rule.window_px.max(1);
        let need = rule.min_non_floor_px.clamp(1, window);
        let h = self.height;
        (0..self.width)
            .map(|x| {
                // `count` = non-floor pixels in rows `y + 1 - window ..= y`, clipped at the top.
                let non_floor = |y: usize| usize::from(!self.is_floor(x, y));
                let mut count: usize = (h.saturating_sub(window)..h).map(non_floor).sum();
                for y in (0..h).rev() {
                    if y + 1 < h {
                        count -= non_floor(y + 1);
                        if y + 1 >= window {
                            count += non_floor(y + 1 - window);
                        }
                    }
                    let available = window.min(y + 1);
                    if non_floor(y) == 1 && count * window >= need * available {
                        return if y == h - 1 {
                            Boundary::NoFloor
                        } else {
                            Boundary::Row(y)
                        };
                    }
                }
                Boundary::Open
            })
            .collect()
    }
}

/// When a non-floor pixel ends a column's floor run ([`FloorMask::solid_boundaries`]): at
/// least `min_non_floor_px` of the `window_px` pixels from it upwards are not floor.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct SolidRule {
    /// Rows looked at from the pixel upwards, pixels.
    pub window_px: usize,
    /// Non-floor pixels among them that make the run an obstacle, pixels.
    pub min_non_floor_px: usize,
}

impl SolidRule {
    /// Every non-floor pixel ends the floor run (no speckle tolerance).
    pub const EVERY_PIXEL: SolidRule = SolidRule {
        window_px: 1,
        min_non_floor_px: 1,
    };
}

impl Default for SolidRule {
    fn default() -> Self {
        Self::EVERY_PIXEL
    }
}

/// The floor boundary of one image column.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Boundary {
    /// The boundary pixel (the lowest non-floor pixel above the bottom floor run), row index.
    Row(usize),
    /// The column's bottom pixel is not floor: an obstacle is nearer than the nearest visible
    /// floor.
    NoFloor,
    /// Floor up to the top of the image: no boundary seen.
    Open,
}

/// The distance to the floor boundary in one image column.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ColumnDistance {
    /// Image column, pixels.
    pub column: usize,
    /// The boundary of the column in the mask.
    pub boundary: Boundary,
    /// Flat-floor distance: the range of the floor point at the last floor pixel below the
    /// boundary, metres.
    pub flat_floor_m: Option<f64>,
    /// Where that floor point is (camera ground frame, metres).
    pub flat_floor_point: Option<FloorPoint>,
    /// Distance from flow depth: the horizontal range of the obstacle just above the boundary
    /// (median of the valid depths in the `rows_above` non-floor pixels of the boundary, this
    /// column and its neighbours), metres.
    pub flow_m: Option<f64>,
    /// Relative disagreement `|flow - flat| / flat` where both exist.
    pub relative_difference: Option<f64>,
    /// Whether both exist and agree within the tolerance.
    pub agree: bool,
}

/// Options of [`column_distances`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct ColumnParams {
    /// Non-floor rows above the boundary that the flow distance looks at, pixels.
    pub rows_above: usize,
    /// Relative difference under which the two distances agree.
    pub tolerance: f64,
    /// Which non-floor pixels end a column's floor run (default: every one).
    pub solid: SolidRule,
}

impl Default for ColumnParams {
    fn default() -> Self {
        Self {
            rows_above: 6,
            tolerance: 0.15,
            solid: SolidRule::EVERY_PIXEL,
        }
    }
}

/// For each column of `mask`, the distance to the floor boundary from the flat-floor geometry
/// and (when `depth` is given) from flow depth, and their agreement.
pub fn column_distances(
    k: &Intrinsics,
    mount: &CameraMount,
    mask: &FloorMask,
    depth: Option<&DepthMap>,
    opts: &ColumnParams,
) -> Vec<ColumnDistance> {
    let boundaries = mask.solid_boundaries(opts.solid);
    boundaries
        .iter()
        .enumerate()
        .map(|(x, &boundary)| {
            let mut out = ColumnDistance {
                column: x,
                boundary,
                flat_floor_m: None,
                flat_floor_point: None,
                flow_m: None,
                relative_difference: None,
                agree: false,
            };
            let Boundary::Row(row) = boundary else {
                return out;
            };
            out.flat_floor_point = inverse_perspective(k, mount, x as f64, (row + 1) as f64);
            out.flat_floor_m = out.flat_floor_point.map(|p| p.range_m());
            if let Some(d) = depth {
                let mut ranges = Vec::new();
                let top = row.saturating_sub(opts.rows_above.saturating_sub(1));
                for xx in x.saturating_sub(1)..=(x + 1).min(mask.width() - 1) {
                    for y in top..=row {
                        if mask.is_floor(xx, y) {
                            continue;
                        }
                        if let Some(z) = d.depth(xx, y) {
                            let p = k.ray(xx as f64, y as f64) * z as f64;
                            ranges.push(ground_position(mount, &p).range_m());
                        }
                    }
                }
                if !ranges.is_empty() {
                    ranges.sort_by(f64::total_cmp);
                    out.flow_m = Some(ranges[ranges.len() / 2]);
                }
            }
            if let (Some(flat), Some(flow)) = (out.flat_floor_m, out.flow_m) {
                let rel = (flow - flat).abs() / flat.max(1e-9);
                out.relative_difference = Some(rel);
                out.agree = rel <= opts.tolerance;
            }
            out
        })
        .collect()
}

/// What the flat-floor prior assumes about pixels that are not on the floor.
#[derive(Debug, Clone, Copy)]
pub enum PriorScene<'a> {
    /// Floor below the horizon (clamped to `far_m`); every other pixel at depth `far_m`.
    FlatFloor {
        /// Depth assumed where the floor is farther or not seen, metres.
        far_m: f64,
    },
    /// Floor where the mask says floor; other pixels on a vertical surface standing on the
    /// nearest floor boundary below them in their column (depth `far_m` where there is none).
    FloorAndWalls {
        /// The floor mask of the first frame.
        mask: &'a FloorMask,
        /// Depth assumed where nothing better is known, metres.
        far_m: f64,
    },
}

/// The depth (along the optical axis, metres) that the prior scene gives pixel `(u, v)`.
pub fn prior_depth(
    k: &Intrinsics,
    mount: &CameraMount,
    scene: &PriorScene,
    boundary: &[Boundary],
    u: usize,
    v: usize,
) -> f64 {
    prior_point(k, mount, scene, boundary, u, v).0
}

/// [`prior_depth`] of pixel `(u, v)`, metres, and whether the prior puts it on the floor
/// (nearer than `far_m` on the flat floor; where the mask says floor).
fn prior_point(
    k: &Intrinsics,
    mount: &CameraMount,
    scene: &PriorScene,
    boundary: &[Boundary],
    u: usize,
    v: usize,
) -> (f64, bool) {
    let floor = |far_m: f64| {
        mount
            .floor_depth(k, u as f64, v as f64)
            .map_or((far_m, false), |z| (z.min(far_m), z < far_m))
    };
    match *scene {
        PriorScene::FlatFloor { far_m } => floor(far_m),
        PriorScene::FloorAndWalls { mask, far_m } => {
            if mask.is_floor(u, v) {
                return (floor(far_m).0, true);
            }
            // The floor point where this column's floor ends below the pixel.
            let foot = match boundary[u] {
                Boundary::Row(row) if v <= row => {
                    inverse_perspective(k, mount, u as f64, row as f64 + 0.5)
                }
                _ => {
                    // Below the bottom run's boundary (a hole in the mask or no floor): the
                    // first floor pixel below, if any.
                    (v + 1..mask.height())
                        .find(|&y| mask.is_floor(u, y))
                        .and_then(|y| inverse_perspective(k, mount, u as f64, y as f64 - 0.5))
                }
            };
            let Some(foot) = foot else {
                return (far_m, false);
            };
            // Intersect the ray with the vertical plane through the foot point, facing the
            // camera (normal along the horizontal direction to the foot point).
            let range = foot.range_m();
            let d = mount.camera_to_ground() * k.ray(u as f64, v as f64);
            let along = (d.x * foot.forward_m + d.y * foot.left_m) / range.max(1e-9);
            if along <= 1e-9 {
                return (far_m, false);
            }
            ((range / along).min(far_m), false)
        }
    }
}

/// The flow that the prior scene would produce under `motion` (pixels), the initial flow for
/// Farneback (`OPTFLOW_USE_INITIAL_FLOW`): for a lateral move by `B` it is `f_x B / Z` to the
/// left on the floor, hundreds of pixels at the bottom of the image for a low camera.
pub fn prior_flow(
    k: &Intrinsics,
    mount: &CameraMount,
    motion: &CameraMotion,
    scene: &PriorScene,
) -> FlowField {
    prior_flow_scaled(k, mount, motion, scene, 1.0)
}

/// [`prior_flow`] with every pixel the prior does not put on the floor moved to
/// `off_floor_scale` times its prior depth (floor pixels keep theirs): a second hypothesis
/// about the walls, for telling which pixels' flow the frames decide and which the prior does.
pub fn prior_flow_scaled(
    k: &Intrinsics,
    mount: &CameraMount,
    motion: &CameraMotion,
    scene: &PriorScene,
    off_floor_scale: f64,
) -> FlowField {
    let (w, h) = (k.width as usize, k.height as usize);
    let boundary = match scene {
        PriorScene::FloorAndWalls { mask, .. } => mask.boundaries(),
        PriorScene::FlatFloor { .. } => Vec::new(),
    };
    let mut data = vec![[0f32; 2]; w * h];
    data.par_chunks_mut(w).enumerate().for_each(|(v, row)| {
        for (u, f) in row.iter_mut().enumerate() {
            let (z, on_floor) = prior_point(k, mount, scene, &boundary, u, v);
            let z = if on_floor { z } else { z * off_floor_scale };
            if let Some((u1, v1)) = motion.reproject(k, u as f64, v as f64, z) {
                *f = [(u1 - u as f64) as f32, (v1 - v as f64) as f32];
            }
        }
    });
    FlowField::from_vec(w, h, data).expect("sizes match")
}

/// The backward counterpart of a forward prior flow: the field `b` on the second frame with
/// `b(q) = -f(q + b(q))`, found by fixed-point iteration from `start` (pixels). Where the
/// iteration leaves the first frame, `start` is kept.
pub fn invert_flow(forward: &FlowField, start: &FlowField, iterations: usize) -> FlowField {
    let (w, h) = (forward.width(), forward.height());
    let mut data = start.data().to_vec();
    data.par_chunks_mut(w).enumerate().for_each(|(y, row)| {
        for (x, b) in row.iter_mut().enumerate() {
            let mut cur = *b;
            for _ in 0..iterations {
                match forward.sample(x as f32 + cur[0], y as f32 + cur[1]) {
                    Some([fu, fv]) => cur = [-fu, -fv],
                    None => break,
                }
            }
            *b = cur;
        }
    });
    FlowField::from_vec(w, h, data).expect("sizes match")
}

/// The flat-floor flow from the second frame back to the first (pixels): the floor plane moved
/// into the second camera's frame, depth `far_m` above its horizon or beyond `far_m`.
pub fn prior_flow_backward(
    k: &Intrinsics,
    mount: &CameraMount,
    motion: &CameraMotion,
    far_m: f64,
) -> FlowField {
    // The floor plane n·P = h in the first camera's frame, with n the floor's downward normal.
    let n0 = -(mount.camera_to_ground().transpose() * Vector3::new(0.0, 0.0, 1.0));
    let n1 = motion.rotation.transpose() * n0;
    let d1 = mount.height_m - n0.dot(&motion.translation_m);
    let back = motion.inverse();
    let (w, h) = (k.width as usize, k.height as usize);
    let mut data = vec![[0f32; 2]; w * h];
    data.par_chunks_mut(w).enumerate().for_each(|(v, row)| {
        for (u, f) in row.iter_mut().enumerate() {
            let r = k.ray(u as f64, v as f64);
            let denom = n1.dot(&r);
            let z = if denom > 1e-9 {
                (d1 / denom).min(far_m)
            } else {
                far_m
            };
            if let Some((u0, v0)) = back.reproject(k, u as f64, v as f64, z) {
                *f = [(u0 - u as f64) as f32, (v0 - v as f64) as f32];
            }
        }
    });
    FlowField::from_vec(w, h, data).expect("sizes match")
}
