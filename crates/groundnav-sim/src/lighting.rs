//! Baked floor lighting: shadows cast on the floor by every light, and ambient occlusion near
//! walls and furniture, on a grid of small cells computed once per room.
//!
//! The floor is where shadows matter for segmentation (a table's shadow is still floor), so the
//! floor gets real shadow rays; walls and furniture get unshadowed direct light and a height-based
//! occlusion term. Visibility is blurred over neighbouring cells to soften the shadow edges, as a
//! light of finite size does.

use crate::geometry::{Ray, V3, inverse_dir, ray_hits_aabb_inv};
use crate::room::Room;
use rayon::prelude::*;

/// Side of a light-map cell, metres.
pub const CELL_M: f32 = 0.03;
/// Lights beyond this many cast no baked shadow (they are lit unshadowed).
pub const MAX_SHADOWED_LIGHTS: usize = 4;

/// Per-cell floor visibility of each light (0..1) and ambient occlusion (0..1).
#[derive(Debug, Clone)]
pub struct Lighting {
    cols: usize,
    rows: usize,
    lights: usize,
    visibility: Vec<f32>,
    ambient_occlusion: Vec<f32>,
}

/// Whether furniture blocks the segment `p`–`q`; `sin_cos[i]` is solid `i`'s
/// [`crate::geometry::Shape::yaw_sin_cos`].
fn segment_blocked(room: &Room, sin_cos: &[(f32, f32)], p: V3, q: V3) -> bool {
    let ray = Ray {
        origin: p,
        dir: q - p,
    };
    let inv = inverse_dir(&ray);
    room.object_parts.iter().any(|(parts, [lo, hi])| {
        ray_hits_aabb_inv(&ray, &inv, lo, hi, 1e-4, 0.999)
            && parts.clone().any(|i| {
                room.solids[i]
                    .shape
                    .intersect_with_sin_cos(&ray, 1e-4, 0.999, sin_cos[i])
                    .is_some()
            })
    })
}

impl Lighting {
    /// Bakes the floor lighting of a room (parallel over rows of cells).
    pub fn bake(room: &Room) -> Self {
        let cols = (room.extent[0] / CELL_M).ceil() as usize + 1;
        let rows = (room.extent[1] / CELL_M).ceil() as usize + 1;
        let lights = room.lights.len().min(MAX_SHADOWED_LIGHTS);
        let mut visibility = vec![1.0f32; cols * rows * lights];
        let mut ambient_occlusion = vec![1.0f32; cols * rows];
        let low_solids: Vec<(usize, f32)> = room
            .solids
            .iter()
            .enumerate()
            .filter(|(_, s)| s.shape.z_range().0 < 0.01)
            .map(|(i, s)| {
                let (z0, z1) = s.shape.z_range();
                (i, (z1.min(0.6) - z0).max(0.02))
            })
            .collect();
        let sin_cos: Vec<(f32, f32)> = room.solids.iter().map(|s| s.shape.yaw_sin_cos()).collect();
        visibility
            .par_chunks_mut(cols * lights.max(1))
            .zip(ambient_occlusion.par_chunks_mut(cols))
            .enumerate()
            .for_each(|(row, (vis_row, ao_row))| {
                let y = row as f32 * CELL_M;
                for col in 0..cols {
                    let x = col as f32 * CELL_M;
                    let p = V3::new(x, y, 0.003);
                    for (l, light) in room.lights.iter().take(lights).enumerate() {
                        let q = V3::new(light.position[0], light.position[1], light.position[2]);
                        if segment_blocked(room, &sin_cos, p, q) {
                            vis_row[col * lights + l] = 0.0;
                        }
                    }
                    let mut occlusion = 0.0;
                    for &(i, h) in &low_solids {
                        let d = room.solids[i].shape.footprint_distance(x, y).max(0.0);
                        occlusion += 0.5 * (-d / (0.02 + 0.12 * h)).exp();
                    }
                    let wd = room.wall_distance(x, y);
                    occlusion += 0.35 * (-wd / 0.08).exp();
                    ao_row[col] = (1.0 - occlusion).clamp(0.3, 1.0);
                }
            });
        let mut out = Self {
            cols,
            rows,
            lights,
            visibility,
            ambient_occlusion,
        };
        out.blur_visibility();
        out.blur_visibility();
        out
    }

    fn blur_visibility(&mut self) {
        let (c, r, l) = (self.cols, self.rows, self.lights);
        if l == 0 {
            return;
        }
        let src = self.visibility.clone();
        self.visibility
            .par_chunks_mut(c * l)
            .enumerate()
            .for_each(|(row, out)| {
                for col in 0..c {
                    for k in 0..l {
                        let mut sum = 0.0;
                        let mut w = 0.0;
                        for dr in -1i32..=1 {
                            for dc in -1i32..=1 {
                                let rr = row as i32 + dr;
                                let cc = col as i32 + dc;
                                if rr >= 0 && cc >= 0 && (rr as usize) < r && (cc as usize) < c {
                                    let weight = if dr == 0 && dc == 0 {
                                        4.0
                                    } else if dr == 0 || dc == 0 {
                                        2.0
                                    } else {
                                        1.0
                                    };
                                    sum += weight * src[(rr as usize * c + cc as usize) * l + k];
                                    w += weight;
                                }
                            }
                        }
                        out[col * l + k] = sum / w;
                    }
                }
            });
    }

    /// Bilinear sample of light `light`'s visibility and of the ambient occlusion at floor point
    /// `(x, y)` (metres): `(visibility, ao)`.
    pub fn sample(&self, x: f32, y: f32, light: usize) -> (f32, f32) {
        let cell = self.cell(x, y);
        (
            self.visibility_at(&cell, light),
            self.ambient_occlusion_at(&cell),
        )
    }

    /// Where floor point `(x, y)` (metres) falls in the light map: locate a point once, then
    /// read its occlusion and each light's visibility with [`Lighting::ambient_occlusion_at`]
    /// and [`Lighting::visibility_at`] (the same values as [`Lighting::sample`]).
    #[inline]
    pub fn cell(&self, x: f32, y: f32) -> MapCell {
        let fx = (x / CELL_M).clamp(0.0, (self.cols - 1) as f32);
        let fy = (y / CELL_M).clamp(0.0, (self.rows - 1) as f32);
        // fx, fy >= 0 after the clamp, so truncation is the floor.
        let (c0, r0) = (fx as usize, fy as usize);
        let (c1, r1) = ((c0 + 1).min(self.cols - 1), (r0 + 1).min(self.rows - 1));
        MapCell {
            i00: r0 * self.cols + c0,
            i10: r0 * self.cols + c1,
            i01: r1 * self.cols + c0,
            i11: r1 * self.cols + c1,
            tx: fx - c0 as f32,
            ty: fy - r0 as f32,
        }
    }

    /// Bilinear ambient occlusion (0..1) at `cell`.
    #[inline]
    pub fn ambient_occlusion_at(&self, cell: &MapCell) -> f32 {
        cell.bilinear(|i| self.ambient_occlusion[i])
    }

    /// Bilinear visibility (0..1) of light `light` at `cell`; 1 for lights without a baked
    /// shadow (`light >= MAX_SHADOWED_LIGHTS` or beyond the room's lights).
    #[inline]
    pub fn visibility_at(&self, cell: &MapCell, light: usize) -> f32 {
        if light < self.lights {
            cell.bilinear(|i| self.visibility[i * self.lights + light])
        } else {
            1.0
        }
    }
}

/// A floor point's four neighbouring light-map cells (as indices of cells, row-major) and its
/// fractional position between them (0..1), from [`Lighting::cell`].
#[derive(Debug, Clone, Copy)]
pub struct MapCell {
    i00: usize,
    i10: usize,
    i01: usize,
    i11: usize,
    tx: f32,
    ty: f32,
}

impl MapCell {
    /// Bilinear interpolation of the per-cell values `get(cell index)`.
    #[inline]
    fn bilinear(&self, get: impl Fn(usize) -> f32) -> f32 {
        let (v00, v10, v01, v11) = (get(self.i00), get(self.i10), get(self.i01), get(self.i11));
        let a = v00 + (v10 - v00) * self.tx;
        let b = v01 + (v11 - v01) * self.tx;
        a + (b - a) * self.ty
    }
}
