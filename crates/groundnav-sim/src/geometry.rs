//! Rays and the solid shapes furniture is made of, with their intersections.
//!
//! All lengths are metres in the room frame (`z` up, the floor is `z = 0`). The hot path is
//! `f32`; ground truth derived from it (depth in millimetres) is far coarser than its precision.

use nalgebra::Vector3;

/// A 3-vector of `f32`.
pub type V3 = Vector3<f32>;

/// A ray `origin + t * dir`. `dir` is not normalised: primary rays use the camera's unit-depth
/// direction, so `t` is the depth along the optical axis.
#[derive(Debug, Clone, Copy)]
pub struct Ray {
    /// Start point, metres.
    pub origin: V3,
    /// Direction (any length).
    pub dir: V3,
}

/// A solid's shape. Boxes and cylinders stand upright (their axis is the room's `z`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Shape {
    /// A box rotated about `z` by `yaw`: centre `(cx, cy)`, half extents `(hx, hy)` along its own
    /// axes, from height `z0` to `z1`.
    Box {
        /// Centre `x`, metres.
        cx: f32,
        /// Centre `y`, metres.
        cy: f32,
        /// Half extent along the box's own first axis, metres.
        hx: f32,
        /// Half extent along the box's own second axis, metres.
        hy: f32,
        /// Rotation about `z`, radians.
        yaw: f32,
        /// Bottom, metres.
        z0: f32,
        /// Top, metres.
        z1: f32,
    },
    /// An upright cylinder: axis at `(cx, cy)`, radius `r`, from `z0` to `z1`.
    Cylinder {
        /// Axis `x`, metres.
        cx: f32,
        /// Axis `y`, metres.
        cy: f32,
        /// Radius, metres.
        r: f32,
        /// Bottom, metres.
        z0: f32,
        /// Top, metres.
        z1: f32,
    },
    /// A sphere of radius `r` centred at `(cx, cy, cz)`.
    Sphere {
        /// Centre `x`, metres.
        cx: f32,
        /// Centre `y`, metres.
        cy: f32,
        /// Centre `z`, metres.
        cz: f32,
        /// Radius, metres.
        r: f32,
    },
}

/// Where a ray meets a shape.
#[derive(Debug, Clone, Copy)]
pub struct ShapeHit {
    /// Ray parameter of the hit.
    pub t: f32,
    /// Outward unit normal at the hit.
    pub normal: V3,
}

impl Shape {
    /// Vertical extent `(bottom, top)`, metres.
    pub fn z_range(&self) -> (f32, f32) {
        match *self {
            Shape::Box { z0, z1, .. } | Shape::Cylinder { z0, z1, .. } => (z0, z1),
            Shape::Sphere { cz, r, .. } => (cz - r, cz + r),
        }
    }

    /// Axis-aligned bounding box `[min, max]`.
    pub fn aabb(&self) -> [V3; 2] {
        match *self {
            Shape::Box {
                cx,
                cy,
                hx,
                hy,
                yaw,
                z0,
                z1,
            } => {
                let (s, c) = yaw.sin_cos();
                let ex = (c * hx).abs() + (s * hy).abs();
                let ey = (s * hx).abs() + (c * hy).abs();
                [V3::new(cx - ex, cy - ey, z0), V3::new(cx + ex, cy + ey, z1)]
            }
            Shape::Cylinder { cx, cy, r, z0, z1 } => {
                [V3::new(cx - r, cy - r, z0), V3::new(cx + r, cy + r, z1)]
            }
            Shape::Sphere { cx, cy, cz, r } => [
                V3::new(cx - r, cy - r, cz - r),
                V3::new(cx + r, cy + r, cz + r),
            ],
        }
    }

    /// Signed distance (metres) in the floor plane from `(x, y)` to the shape's footprint
    /// (negative inside).
    pub fn footprint_distance(&self, x: f32, y: f32) -> f32 {
        match *self {
            Shape::Box {
                cx,
                cy,
                hx,
                hy,
                yaw,
                ..
            } => {
                let (s, c) = yaw.sin_cos();
                let (dx, dy) = (x - cx, y - cy);
                let lx = (c * dx + s * dy).abs() - hx;
                let ly = (-s * dx + c * dy).abs() - hy;
                let outside = (lx.max(0.0).powi(2) + ly.max(0.0).powi(2)).sqrt();
                outside + lx.max(ly).min(0.0)
            }
            Shape::Cylinder { cx, cy, r, .. } | Shape::Sphere { cx, cy, r, .. } => {
                ((x - cx).powi(2) + (y - cy).powi(2)).sqrt() - r
            }
        }
    }

    /// The nearest hit with `t` in `(t_min, t_max)`, if any.
    pub fn intersect(&self, ray: &Ray, t_min: f32, t_max: f32) -> Option<ShapeHit> {
        self.intersect_with_sin_cos(ray, t_min, t_max, self.yaw_sin_cos())
    }

    /// `(sin, cos)` of a box's yaw (`(0, 1)` for the other shapes), for
    /// [`Shape::intersect_with_sin_cos`].
    pub fn yaw_sin_cos(&self) -> (f32, f32) {
        match *self {
            Shape::Box { yaw, .. } => yaw.sin_cos(),
            _ => (0.0, 1.0),
        }
    }

    /// [`Shape::intersect`] with the box's `yaw.sin_cos()` computed once by the caller (see
    /// [`Shape::yaw_sin_cos`]) rather than per ray; the result is the same bit for bit.
    /// `sin_cos` is ignored by cylinders and spheres.
    #[inline]
    pub fn intersect_with_sin_cos(
        &self,
        ray: &Ray,
        t_min: f32,
        t_max: f32,
        sin_cos: (f32, f32),
    ) -> Option<ShapeHit> {
        match *self {
            Shape::Box {
                cx,
                cy,
                hx,
                hy,
                z0,
                z1,
                ..
            } => {
                let (s, c) = sin_cos;
                // Into the box's frame: rotate by -yaw about z around the centre.
                let ox = ray.origin.x - cx;
                let oy = ray.origin.y - cy;
                let o = [
                    c * ox + s * oy,
                    -s * ox + c * oy,
                    ray.origin.z - (z0 + z1) * 0.5,
                ];
                let d = [
                    c * ray.dir.x + s * ray.dir.y,
                    -s * ray.dir.x + c * ray.dir.y,
                    ray.dir.z,
                ];
                let h = [hx, hy, (z1 - z0) * 0.5];
                let mut t0 = t_min;
                let mut t1 = t_max;
                let mut axis = usize::MAX;
                let mut sign = 0.0f32;
                for i in 0..3 {
                    if d[i].abs() < 1e-12 {
                        if o[i].abs() > h[i] {
                            return None;
                        }
                        continue;
                    }
                    let inv = 1.0 / d[i];
                    let mut ta = (-h[i] - o[i]) * inv;
                    let mut tb = (h[i] - o[i]) * inv;
                    let mut sgn = -1.0;
                    if ta > tb {
                        std::mem::swap(&mut ta, &mut tb);
                        sgn = 1.0;
                    }
                    if ta > t0 {
                        t0 = ta;
                        axis = i;
                        sign = sgn;
                    }
                    t1 = t1.min(tb);
                    if t0 > t1 {
                        return None;
                    }
                }
                if axis == usize::MAX {
                    return None; // The origin is inside the box.
                }
                let normal = match axis {
                    0 => V3::new(c * sign, s * sign, 0.0),
                    1 => V3::new(-s * sign, c * sign, 0.0),
                    _ => V3::new(0.0, 0.0, sign),
                };
                Some(ShapeHit { t: t0, normal })
            }
            Shape::Cylinder { cx, cy, r, z0, z1 } => {
                let ox = ray.origin.x - cx;
                let oy = ray.origin.y - cy;
                let (dx, dy, dz) = (ray.dir.x, ray.dir.y, ray.dir.z);
                let mut best: Option<ShapeHit> = None;
                let a = dx * dx + dy * dy;
                if a > 1e-12 {
                    let b = ox * dx + oy * dy;
                    let cc = ox * ox + oy * oy - r * r;
                    let disc = b * b - a * cc;
                    if disc >= 0.0 {
                        let t = (-b - disc.sqrt()) / a;
                        if t > t_min && t < t_max {
                            let z = ray.origin.z + t * dz;
                            if z >= z0 && z <= z1 {
                                let n = V3::new(ox + t * dx, oy + t * dy, 0.0) / r;
                                best = Some(ShapeHit { t, normal: n });
                            }
                        }
                    }
                }
                // Caps.
                if dz.abs() > 1e-12 {
                    for (zc, nz) in [(z1, 1.0f32), (z0, -1.0)] {
                        let t = (zc - ray.origin.z) / dz;
                        let limit = best.map(|h| h.t).unwrap_or(t_max);
                        if t > t_min && t < limit {
                            let x = ox + t * dx;
                            let y = oy + t * dy;
                            if x * x + y * y <= r * r {
                                best = Some(ShapeHit {
                                    t,
                                    normal: V3::new(0.0, 0.0, nz),
                                });
                            }
                        }
                    }
                }
                best
            }
            Shape::Sphere { cx, cy, cz, r } => {
                let oc = ray.origin - V3::new(cx, cy, cz);
                let a = ray.dir.norm_squared();
                let b = oc.dot(&ray.dir);
                let cc = oc.norm_squared() - r * r;
                let disc = b * b - a * cc;
                if disc < 0.0 {
                    return None;
                }
                let t = (-b - disc.sqrt()) / a;
                (t > t_min && t < t_max).then(|| ShapeHit {
                    t,
                    normal: (oc + ray.dir * t) / r,
                })
            }
        }
    }
}

/// Whether the ray meets the axis-aligned box `[lo, hi]` for some `t` in `(t_min, t_max)`.
#[inline]
pub fn ray_hits_aabb(ray: &Ray, lo: &V3, hi: &V3, t_min: f32, t_max: f32) -> bool {
    ray_hits_aabb_inv(ray, &inverse_dir(ray), lo, hi, t_min, t_max)
}

/// `1 / ray.dir`, component by component (infinite where a component is zero), for
/// [`ray_hits_aabb_inv`].
#[inline]
pub fn inverse_dir(ray: &Ray) -> V3 {
    V3::new(1.0 / ray.dir.x, 1.0 / ray.dir.y, 1.0 / ray.dir.z)
}

/// [`ray_hits_aabb`] with the ray's [`inverse_dir`] computed once by the caller, for a ray
/// tested against many boxes; the answer is the same.
#[inline]
pub fn ray_hits_aabb_inv(
    ray: &Ray,
    inv_dir: &V3,
    lo: &V3,
    hi: &V3,
    t_min: f32,
    t_max: f32,
) -> bool {
    let mut t0 = t_min;
    let mut t1 = t_max;
    for i in 0..3 {
        let inv = inv_dir[i];
        let mut ta = (lo[i] - ray.origin[i]) * inv;
        let mut tb = (hi[i] - ray.origin[i]) * inv;
        if ta > tb {
            std::mem::swap(&mut ta, &mut tb);
        }
        // NaN (a zero direction exactly on a face) compares false and leaves the bounds alone.
        if ta > t0 {
            t0 = ta;
        }
        if tb < t1 {
            t1 = tb;
        }
        if t0 > t1 {
            return false;
        }
    }
    true
}

/// Whether point `p` lies inside polygon `poly` (even–odd rule).
pub fn point_in_polygon(poly: &[[f32; 2]], p: [f32; 2]) -> bool {
    let mut inside = false;
    let n = poly.len();
    for i in 0..n {
        let a = poly[i];
        let b = poly[(i + 1) % n];
        if (a[1] > p[1]) != (b[1] > p[1]) {
            let x = a[0] + (p[1] - a[1]) / (b[1] - a[1]) * (b[0] - a[0]);
            if p[0] < x {
                inside = !inside;
            }
        }
    }
    inside
}

/// Distance (metres) from `p` to the segment `a`–`b`.
pub fn segment_distance(a: [f32; 2], b: [f32; 2], p: [f32; 2]) -> f32 {
    let (abx, aby) = (b[0] - a[0], b[1] - a[1]);
    let len2 = abx * abx + aby * aby;
    let t = if len2 > 0.0 {
        (((p[0] - a[0]) * abx + (p[1] - a[1]) * aby) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let (qx, qy) = (a[0] + t * abx, a[1] + t * aby);
    ((p[0] - qx).powi(2) + (p[1] - qy).powi(2)).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ray(o: [f32; 3], d: [f32; 3]) -> Ray {
        Ray {
            origin: V3::new(o[0], o[1], o[2]),
            dir: V3::new(d[0], d[1], d[2]),
        }
    }

    #[test]
    fn axis_box_hit_distance_and_normal() {
        let b = Shape::Box {
            cx: 2.0,
            cy: 0.0,
            hx: 0.5,
            hy: 0.5,
            yaw: 0.0,
            z0: 0.0,
            z1: 1.0,
        };
        let h = b
            .intersect(&ray([0.0, 0.0, 0.5], [1.0, 0.0, 0.0]), 0.0, 100.0)
            .unwrap();
        assert!((h.t - 1.5).abs() < 1e-6);
        assert!((h.normal - V3::new(-1.0, 0.0, 0.0)).norm() < 1e-6);
        // Over the top.
        assert!(
            b.intersect(&ray([0.0, 0.0, 1.5], [1.0, 0.0, 0.0]), 0.0, 100.0)
                .is_none()
        );
        // Beyond t_max.
        assert!(
            b.intersect(&ray([0.0, 0.0, 0.5], [1.0, 0.0, 0.0]), 0.0, 1.0)
                .is_none()
        );
    }

    #[test]
    fn rotated_box_is_hit_on_its_rotated_face() {
        // A unit square turned by 45 degrees: its corner points at the ray.
        let b = Shape::Box {
            cx: 3.0,
            cy: 0.0,
            hx: 0.5,
            hy: 0.5,
            yaw: std::f32::consts::FRAC_PI_4,
            z0: 0.0,
            z1: 1.0,
        };
        let h = b
            .intersect(&ray([0.0, 0.0, 0.5], [1.0, 0.0, 0.0]), 0.0, 100.0)
            .unwrap();
        assert!((h.t - (3.0 - 0.5 * 2f32.sqrt())).abs() < 1e-5, "{}", h.t);
        assert!(h.normal.x < 0.0 && h.normal.z == 0.0);
    }

    #[test]
    fn cylinder_side_and_cap() {
        let c = Shape::Cylinder {
            cx: 0.0,
            cy: 2.0,
            r: 0.25,
            z0: 0.0,
            z1: 0.5,
        };
        let side = c
            .intersect(&ray([0.0, 0.0, 0.2], [0.0, 1.0, 0.0]), 0.0, 10.0)
            .unwrap();
        assert!((side.t - 1.75).abs() < 1e-6 && (side.normal.y + 1.0).abs() < 1e-6);
        let cap = c
            .intersect(&ray([0.0, 2.1, 2.0], [0.0, 0.0, -1.0]), 0.0, 10.0)
            .unwrap();
        assert!((cap.t - 1.5).abs() < 1e-6 && cap.normal.z == 1.0);
    }

    #[test]
    fn aabb_test_agrees_with_box_intersection() {
        let b = Shape::Box {
            cx: 1.0,
            cy: 2.0,
            hx: 0.3,
            hy: 0.2,
            yaw: 0.0,
            z0: 0.0,
            z1: 0.5,
        };
        let [lo, hi] = b.aabb();
        let mut rng = crate::rng::Rng::new(1);
        for _ in 0..2000 {
            let r = ray(
                [0.0, 0.0, 0.1],
                [
                    rng.range(-1.0, 2.0) as f32,
                    rng.range(-1.0, 4.0) as f32,
                    rng.range(-0.2, 0.3) as f32,
                ],
            );
            let exact = b.intersect(&r, 0.0, 100.0).is_some();
            assert_eq!(ray_hits_aabb(&r, &lo, &hi, 0.0, 100.0), exact);
        }
    }

    #[test]
    fn sphere_hit() {
        let s = Shape::Sphere {
            cx: 0.0,
            cy: 0.0,
            cz: 5.0,
            r: 1.0,
        };
        let h = s
            .intersect(&ray([0.0, 0.0, 0.0], [0.0, 0.0, 1.0]), 0.0, 10.0)
            .unwrap();
        assert!((h.t - 4.0).abs() < 1e-6 && (h.normal.z + 1.0).abs() < 1e-6);
    }

    #[test]
    fn footprint_distance_of_box_and_polygon_tests() {
        let b = Shape::Box {
            cx: 0.0,
            cy: 0.0,
            hx: 1.0,
            hy: 0.5,
            yaw: 0.0,
            z0: 0.0,
            z1: 1.0,
        };
        assert!((b.footprint_distance(2.0, 0.0) - 1.0).abs() < 1e-6);
        assert!((b.footprint_distance(0.0, 0.0) + 0.5).abs() < 1e-6);
        let l_shape = [
            [0.0, 0.0],
            [2.0, 0.0],
            [2.0, 1.0],
            [1.0, 1.0],
            [1.0, 2.0],
            [0.0, 2.0],
        ];
        assert!(point_in_polygon(&l_shape, [0.5, 1.5]));
        assert!(!point_in_polygon(&l_shape, [1.5, 1.5]));
        assert!((segment_distance([0.0, 0.0], [1.0, 0.0], [0.5, 0.3]) - 0.3).abs() < 1e-6);
    }
}
