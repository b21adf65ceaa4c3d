//! The renderer: one ray per pixel through the room, tiled culling of furniture, procedural
//! shading, edge antialiasing, and a camera model (exposure, white balance, vignetting, blur,
//! sensor noise).
//!
//! Outputs are exact by construction: the floor mask and the depth come from the same primary ray
//! through the pixel centre that colours it, so they agree with a ray–plane intersection computed
//! independently (see the tests).

use crate::geometry::{Ray, Shape, V3, inverse_dir, ray_hits_aabb_inv};
use crate::lighting::Lighting;
use crate::materials::{Material, Rgb, linear_to_srgb};
use crate::noise::hash01;
use crate::room::Room;
use groundnav_core::camera::{CameraPose, Intrinsics};
use image::{GrayImage, RgbImage};
use rayon::prelude::*;

/// How a frame is rendered.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RenderParams {
    /// Standard deviation of the sensor's Gaussian noise, in 8-bit levels (0 = none).
    pub noise_sigma: f32,
    /// Apply a slight optical blur (a 3x3 binomial filter).
    pub blur: bool,
    /// Exposure (a multiplier of linear radiance); `None` picks one from the frame (auto
    /// exposure), which is returned so a second frame can reuse it.
    pub exposure: Option<f32>,
    /// Supersample the pixels on object edges (4 samples).
    pub antialias: bool,
    /// Seed of the sensor noise.
    pub noise_seed: u64,
    /// Rays more than this angle from the optical axis (radians) fall outside the lens's image
    /// circle: black, not floor, depth 0 (the black corners of a wide fisheye). `None` (the
    /// default): the whole image sees.
    pub field_limit_rad: Option<f32>,
}

impl Default for RenderParams {
    fn default() -> Self {
        Self {
            noise_sigma: 2.0,
            blur: false,
            exposure: None,
            antialias: true,
            noise_seed: 0,
            field_limit_rad: None,
        }
    }
}

/// A rendered frame with its exact ground truth.
#[derive(Debug, Clone)]
pub struct Frame {
    /// The image, 8-bit sRGB.
    pub rgb: RgbImage,
    /// 255 where the pixel centre sees the floor (rugs included), 0 elsewhere.
    pub floor: GrayImage,
    /// Depth along the optical axis of each pixel centre, metres, row-major.
    pub depth_m: Vec<f32>,
    /// The exposure used.
    pub exposure: f32,
}

/// What a primary ray met.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Surface {
    Floor,
    Rug(usize),
    Wall(usize),
    Ceiling,
    Solid(usize),
}

impl Surface {
    fn id(self) -> u32 {
        match self {
            Surface::Floor => 0,
            Surface::Ceiling => 1,
            Surface::Rug(i) => 2 + i as u32,
            Surface::Wall(i) => 100 + i as u32,
            Surface::Solid(i) => 1000 + i as u32,
        }
    }

    fn is_floor(self) -> bool {
        matches!(self, Surface::Floor | Surface::Rug(_))
    }
}

#[derive(Debug, Clone, Copy)]
struct Hit {
    t: f32,
    surface: Surface,
    normal: V3,
}

const TILE: usize = 16;

/// Everything fixed for one frame: the camera, and the furniture each screen tile may see.
struct View<'a> {
    room: &'a Room,
    lighting: &'a Lighting,
    k: Intrinsics,
    origin: V3,
    rot: [V3; 3],
    tiles_x: usize,
    tile_objects: Vec<Vec<u32>>,
    all_objects: Vec<u32>,
    /// [`Shape::yaw_sin_cos`] of each solid, computed once per frame rather than per ray.
    solid_sin_cos: Vec<(f32, f32)>,
    /// `yaw.sin_cos()` of each rug.
    rug_sin_cos: Vec<(f32, f32)>,
    /// The tangent of [`RenderParams::field_limit_rad`], squared (infinite without a limit).
    field_limit_tan2: f32,
}

/// [`Surface::id`] of the pixels outside the lens's image circle.
const OUTSIDE_ID: u32 = u32::MAX;

impl<'a> View<'a> {
    fn new(
        room: &'a Room,
        lighting: &'a Lighting,
        cam: &CameraPose,
        k: &Intrinsics,
        opts: &RenderParams,
    ) -> Self {
        let r = cam.camera_to_room();
        let col = |i: usize| V3::new(r[(0, i)] as f32, r[(1, i)] as f32, r[(2, i)] as f32);
        let c = cam.centre();
        let origin = V3::new(c.x as f32, c.y as f32, c.z as f32);
        let rot = [col(0), col(1), col(2)];
        let tiles_x = (k.width as usize).div_ceil(TILE);
        let tiles_y = (k.height as usize).div_ceil(TILE);
        let mut tile_objects = vec![Vec::new(); tiles_x * tiles_y];
        // With a distorted lens the culling works on normalised pinhole coordinates (x/z, y/z):
        // a box's corners bound its projection there, and each tile's extent is the hull of
        // the undistorted rays through its border.
        let distorted = !k.distortion.is_none();
        let tile_extent = distorted.then(|| normalised_tile_extents(k, tiles_x, tiles_y));
        for (i, (_, [lo, hi])) in room.object_parts.iter().enumerate() {
            let mut u0 = f32::INFINITY;
            let mut u1 = f32::NEG_INFINITY;
            let mut v0 = f32::INFINITY;
            let mut v1 = f32::NEG_INFINITY;
            let mut behind = 0;
            for corner in 0..8 {
                let p = V3::new(
                    if corner & 1 == 0 { lo.x } else { hi.x },
                    if corner & 2 == 0 { lo.y } else { hi.y },
                    if corner & 4 == 0 { lo.z } else { hi.z },
                ) - origin;
                let (x, y, z) = (p.dot(&rot[0]), p.dot(&rot[1]), p.dot(&rot[2]));
                if z < 0.01 {
                    behind += 1;
                    continue;
                }
                let (u, v) = if distorted {
                    (x / z, y / z)
                } else {
                    (
                        k.fx as f32 * x / z + k.cx as f32,
                        k.fy as f32 * y / z + k.cy as f32,
                    )
                };
                u0 = u0.min(u);
                u1 = u1.max(u);
                v0 = v0.min(v);
                v1 = v1.max(v);
            }
            if behind == 8 {
                continue;
            }
            if behind > 0 {
                // Straddling the camera plane: be conservative.
                u0 = f32::NEG_INFINITY;
                u1 = f32::INFINITY;
                v0 = f32::NEG_INFINITY;
                v1 = f32::INFINITY;
            }
            if let Some(extents) = &tile_extent {
                for (t, [x0, x1, y0, y1]) in extents.iter().enumerate() {
                    if u1 >= *x0 && u0 <= *x1 && v1 >= *y0 && v0 <= *y1 {
                        tile_objects[t].push(i as u32);
                    }
                }
                continue;
            }
            let clamp_t = |v: f32, n: usize| (v.floor().max(0.0) as usize / TILE).min(n - 1);
            if u1 < 0.0 || v1 < 0.0 || u0 > k.width as f32 || v0 > k.height as f32 {
                continue;
            }
            let (tx0, tx1) = (clamp_t(u0 - 1.0, tiles_x), clamp_t(u1 + 1.0, tiles_x));
            let (ty0, ty1) = (clamp_t(v0 - 1.0, tiles_y), clamp_t(v1 + 1.0, tiles_y));
            for ty in ty0..=ty1 {
                for tx in tx0..=tx1 {
                    tile_objects[ty * tiles_x + tx].push(i as u32);
                }
            }
        }
        Self {
            room,
            lighting,
            k: *k,
            origin,
            rot,
            tiles_x,
            tile_objects,
            all_objects: (0..room.object_parts.len() as u32).collect(),
            solid_sin_cos: room.solids.iter().map(|s| s.shape.yaw_sin_cos()).collect(),
            rug_sin_cos: room.rugs.iter().map(|r| r.yaw.sin_cos()).collect(),
            field_limit_tan2: opts
                .field_limit_rad
                .map_or(f32::INFINITY, |a| a.tan().powi(2)),
        }
    }

    /// The primary ray through image point `(u, v)`, with the lens distortion undone: unit
    /// depth along the optical axis; `None` outside the lens's image circle.
    fn ray(&self, u: f32, v: f32) -> Option<Ray> {
        let (x, y) = if self.k.distortion.is_none() {
            (
                (u - self.k.cx as f32) / self.k.fx as f32,
                (v - self.k.cy as f32) / self.k.fy as f32,
            )
        } else {
            let r = self.k.ray(u as f64, v as f64);
            (r.x as f32, r.y as f32)
        };
        (x * x + y * y <= self.field_limit_tan2).then(|| Ray {
            origin: self.origin,
            dir: self.rot[0] * x + self.rot[1] * y + self.rot[2],
        })
    }

    fn cast(&self, ray: &Ray, objects: &[u32]) -> Hit {
        let room = self.room;
        let mut best = Hit {
            t: f32::INFINITY,
            surface: Surface::Ceiling,
            normal: V3::new(0.0, 0.0, -1.0),
        };
        if ray.dir.z < -1e-9 {
            best = Hit {
                t: -ray.origin.z / ray.dir.z,
                surface: Surface::Floor,
                normal: V3::new(0.0, 0.0, 1.0),
            };
        } else if ray.dir.z > 1e-9 {
            best.t = (room.height - ray.origin.z) / ray.dir.z;
        }
        for (i, w) in room.walls.iter().enumerate() {
            // origin + t*dir = a + s*(b - a), in the floor plane.
            let e = [w.b[0] - w.a[0], w.b[1] - w.a[1]];
            let denom = ray.dir.x * e[1] - ray.dir.y * e[0];
            if denom.abs() < 1e-12 {
                continue;
            }
            let ao = [w.a[0] - ray.origin.x, w.a[1] - ray.origin.y];
            let t = (ao[0] * e[1] - ao[1] * e[0]) / denom;
            // Only a wall nearer than the best hit needs the position along it.
            if !(t > 1e-5 && t < best.t) {
                continue;
            }
            let s = (ao[0] * ray.dir.y - ao[1] * ray.dir.x) / denom;
            if (0.0..=1.0).contains(&s) {
                best = Hit {
                    t,
                    surface: Surface::Wall(i),
                    normal: V3::new(w.inward[0], w.inward[1], 0.0),
                };
            }
        }
        let inv_dir = inverse_dir(ray);
        for &oi in objects {
            let (parts, [lo, hi]) = &room.object_parts[oi as usize];
            if !ray_hits_aabb_inv(ray, &inv_dir, lo, hi, 1e-5, best.t) {
                continue;
            }
            for si in parts.clone() {
                let shape = &room.solids[si].shape;
                if let Some(h) =
                    shape.intersect_with_sin_cos(ray, 1e-5, best.t, self.solid_sin_cos[si])
                {
                    best = Hit {
                        t: h.t,
                        surface: Surface::Solid(si),
                        normal: h.normal,
                    };
                }
            }
        }
        if best.surface == Surface::Floor {
            let p = ray.origin + ray.dir * best.t;
            if let Some(i) = room
                .rugs
                .iter()
                .zip(&self.rug_sin_cos)
                .position(|(r, &sc)| r.local_with_sin_cos(p.x, p.y, sc).is_some())
            {
                best.surface = Surface::Rug(i);
            }
        }
        best
    }

    /// Linear radiance along `ray`, with the mirror image that a glossy floor adds: the
    /// reflection depends on the viewpoint, so it differs between the two frames of a pair, as
    /// on real polished floors.
    fn radiance(&self, ray: &Ray, hit: &Hit) -> Rgb {
        let direct = self.shade(ray, hit);
        match self.reflection_weight(ray, hit) {
            Some(weight) => compose(direct, self.reflected(ray, hit), weight),
            None => direct,
        }
    }

    /// The share of mirrored light at a glossy floor point, or `None` elsewhere.
    fn reflection_weight(&self, ray: &Ray, hit: &Hit) -> Option<f32> {
        let floor = &self.room.materials[Room::FLOOR];
        if hit.surface != Surface::Floor || floor.specular < 0.12 {
            return None;
        }
        let cos = (-ray.dir.z / ray.dir.norm()).clamp(0.0, 1.0);
        // Schlick's Fresnel term scaled by the material's gloss: strong at grazing angles, which
        // is how a camera 10 cm above the floor sees most of it.
        Some((floor.specular * (0.3 + 2.0 * (1.0 - cos).powi(5))).min(0.4))
    }

    /// The light the floor mirrors at `hit` (one ray, slightly rough).
    fn reflected(&self, ray: &Ray, hit: &Hit) -> Rgb {
        let p = ray.origin + ray.dir * hit.t;
        let len = ray.dir.norm();
        let jx = (hash01((p.x * 2000.0) as i32, (p.y * 2000.0) as i32, 5) - 0.5) * 0.06 * len;
        let jy = (hash01((p.x * 2000.0) as i32, (p.y * 2000.0) as i32, 6) - 0.5) * 0.06 * len;
        let mirrored = Ray {
            origin: p + V3::new(0.0, 0.0, 1e-4),
            dir: V3::new(ray.dir.x + jx, ray.dir.y + jy, -ray.dir.z),
        };
        let seen = self.cast(&mirrored, &self.all_objects);
        self.shade(&mirrored, &seen)
    }

    /// Linear radiance along `ray` after it met `hit`.
    fn shade(&self, ray: &Ray, hit: &Hit) -> Rgb {
        let room = self.room;
        let p = ray.origin + ray.dir * hit.t;
        let dist = hit.t * ray.dir.norm();
        let view = -ray.dir / ray.dir.norm();
        let n = hit.normal;
        let cos_view = n.dot(&view).abs().max(0.1);
        let fp = dist / (self.k.fx as f32 * cos_view);
        let (material, albedo, ambient_occlusion, floor_point, emissive): (
            &Material,
            Rgb,
            f32,
            bool,
            Option<Rgb>,
        ) = match hit.surface {
            Surface::Floor => {
                let m = &room.materials[Room::FLOOR];
                let (u, v) = if room.seed.is_multiple_of(2) {
                    (p.x, p.y)
                } else {
                    (p.y, p.x)
                };
                (m, m.albedo(u, v, fp), 1.0, true, None)
            }
            Surface::Rug(i) => {
                let rug = &room.rugs[i];
                let m = &room.materials[rug.material];
                let [u, v] = rug
                    .local_with_sin_cos(p.x, p.y, self.rug_sin_cos[i])
                    .unwrap_or([0.0, 0.0]);
                (m, m.albedo(u, v, fp), 1.0, true, None)
            }
            Surface::Ceiling => {
                let m = &room.materials[Room::CEILING];
                (m, m.albedo(p.x, p.y, fp), 0.9, false, None)
            }
            Surface::Wall(i) => self.wall_albedo(i, p, fp),
            Surface::Solid(i) => {
                let s = &room.solids[i];
                let m = &room.materials[s.material];
                let (u, v) = if n.z.abs() > 0.5 {
                    match s.shape {
                        Shape::Box { .. } => {
                            let (sn, c) = self.solid_sin_cos[i];
                            (c * p.x + sn * p.y, -sn * p.x + c * p.y)
                        }
                        _ => (p.x, p.y),
                    }
                } else {
                    (p.x * -n.y + p.y * n.x, p.z)
                };
                // Occlusion near the floor: the lower part of furniture is darker.
                let ao = 0.55 + 0.45 * (p.z / 0.25).clamp(0.0, 1.0);
                (m, m.albedo(u, v, fp), ao, false, None)
            }
        };
        if let Some(e) = emissive {
            return e;
        }
        // Sky-and-floor ambient: faces turned down still get light bounced off the floor.
        let hemisphere = 0.75 + 0.25 * n.z;
        let mut out = [0.0f32; 3];
        // The floor point's place in the baked light map, located once for all lights.
        let cell = floor_point.then(|| self.lighting.cell(p.x, p.y));
        let floor_ao = match &cell {
            Some(cell) => self.lighting.ambient_occlusion_at(cell),
            None => 1.0,
        };
        let ao = ambient_occlusion * floor_ao;
        for k in 0..3 {
            out[k] = albedo[k] * room.ambient[k] * hemisphere * ao;
        }
        for (li, light) in room.lights.iter().enumerate() {
            let lp = V3::new(light.position[0], light.position[1], light.position[2]);
            let to_light = lp - p;
            let d2 = to_light.norm_squared().max(0.01);
            let l = to_light / d2.sqrt();
            let ndotl = n.dot(&l);
            if ndotl <= 0.0 {
                continue;
            }
            let vis = match &cell {
                Some(cell) => self.lighting.visibility_at(cell, li),
                None => 1.0,
            };
            if vis <= 0.0 {
                continue;
            }
            let spec = if material.specular > 0.0 {
                let nh = n.dot(&(l + view).normalize());
                // Below 0.5 the lobe (shininess >= 20) is under 1e-6: skip the power.
                if nh > 0.5 {
                    material.specular * nh.powf(material.shininess) * (material.shininess + 8.0)
                        / 25.0
                } else {
                    0.0
                }
            } else {
                0.0
            };
            for k in 0..3 {
                out[k] += vis * light.power[k] / d2 * (albedo[k] * ndotl + spec * ndotl);
            }
        }
        out
    }

    fn wall_albedo(&self, i: usize, p: V3, fp: f32) -> (&'a Material, Rgb, f32, bool, Option<Rgb>) {
        let room = self.room;
        let w = &room.walls[i];
        let s =
            ((p.x - w.a[0]) * (w.b[0] - w.a[0]) + (p.y - w.a[1]) * (w.b[1] - w.a[1])) / w.length;
        let z = p.z;
        let ao = 0.75 + 0.25 * (z / 0.3).clamp(0.0, 1.0);
        for o in room.openings.iter().filter(|o| o.wall == i) {
            if s < o.s0 || s > o.s0 + o.width || z < o.z0 || z > o.z0 + o.height {
                continue;
            }
            let frame = 0.05;
            let d_edge = (s - o.s0)
                .min(o.s0 + o.width - s)
                .min(z - o.z0)
                .min(o.z0 + o.height - z);
            let trim = &room.materials[Room::SKIRTING];
            if o.window {
                let mid_s = o.s0 + o.width / 2.0;
                let mid_z = o.z0 + o.height / 2.0;
                let mullion = (s - mid_s).abs() < 0.02 || (z - mid_z).abs() < 0.02;
                if d_edge < frame || mullion {
                    return (trim, trim.albedo(s, z, fp), ao, false, None);
                }
                let r = room.window_radiance();
                let sky = 0.85 + 0.15 * ((z - o.z0) / o.height);
                return (
                    trim,
                    [0.0; 3],
                    1.0,
                    false,
                    Some([r.x * sky, r.y * sky, r.z * sky]),
                );
            }
            let door = &room.materials[Room::DOOR];
            if d_edge < frame && z > o.z0 + 0.001 {
                return (trim, trim.albedo(s, z, fp), ao, false, None);
            }
            // Door panels: a recessed line 12 cm inside the door's edge.
            let inner = d_edge - 0.12;
            let mut c = door.albedo(s, z, fp);
            if inner.abs() < 0.008 {
                c = c.map(|x| x * 0.7);
            }
            return (door, c, ao, false, None);
        }
        if z < room.skirting_height {
            let m = &room.materials[Room::SKIRTING];
            let mut c = m.albedo(s, z, fp);
            // The board's top edge catches the light.
            if room.skirting_height - z < 0.006 {
                c = c.map(|x| (x * 1.15).min(1.0));
            }
            return (m, c, ao, false, None);
        }
        let m = &room.materials[Room::WALL];
        (m, m.albedo(s, z, fp), ao, false, None)
    }
}

/// Direct light plus a mirrored share.
fn compose(direct: Rgb, reflected: Rgb, weight: f32) -> Rgb {
    [0, 1, 2].map(|k| direct[k] * (1.0 - 0.5 * weight) + reflected[k] * weight)
}

/// Renders one frame of `room` from camera pose `cam` with intrinsics `k`.
pub fn render(
    room: &Room,
    lighting: &Lighting,
    cam: &CameraPose,
    k: &Intrinsics,
    opts: &RenderParams,
) -> Frame {
    let view = View::new(room, lighting, cam, k, opts);
    let (w, h) = (k.width as usize, k.height as usize);
    let mut radiance = vec![[0.0f32; 3]; w * h];
    let mut ids = vec![0u32; w * h];
    let mut depth = vec![0.0f32; w * h];
    let mut floor = vec![0u8; w * h];
    // Rows are rendered in pairs so that a glossy floor's reflection, which is blurry anyway, is
    // traced once per 2x2 block and shared by the block's floor pixels.
    radiance
        .par_chunks_mut(2 * w)
        .zip(ids.par_chunks_mut(2 * w))
        .zip(depth.par_chunks_mut(2 * w).zip(floor.par_chunks_mut(2 * w)))
        .enumerate()
        .for_each(|(pair, ((rad, id), (dep, flo)))| {
            let rows = rad.len() / w;
            let mut weights = vec![None; rad.len()];
            let mut anchors: Vec<Option<(Ray, Hit)>> = vec![None; w.div_ceil(2)];
            for r in 0..rows {
                let v = 2 * pair + r;
                let tile_row = (v / TILE) * view.tiles_x;
                for u in 0..w {
                    let i = r * w + u;
                    let objects = &view.tile_objects[tile_row + u / TILE];
                    let Some(ray) = view.ray(u as f32, v as f32) else {
                        (rad[i], id[i], dep[i], flo[i]) = ([0.0; 3], OUTSIDE_ID, 0.0, 0);
                        continue;
                    };
                    let hit = view.cast(&ray, objects);
                    rad[i] = view.shade(&ray, &hit);
                    weights[i] = view.reflection_weight(&ray, &hit);
                    if weights[i].is_some() && anchors[u / 2].is_none() {
                        anchors[u / 2] = Some((ray, hit));
                    }
                    id[i] = hit.surface.id();
                    dep[i] = hit.t;
                    flo[i] = if hit.surface.is_floor() { 255 } else { 0 };
                }
            }
            for (b, anchor) in anchors.iter().enumerate() {
                let Some((ray, hit)) = anchor else { continue };
                let reflected = view.reflected(ray, hit);
                for r in 0..rows {
                    for u in 2 * b..(2 * b + 2).min(w) {
                        let i = r * w + u;
                        if let Some(weight) = weights[i] {
                            rad[i] = compose(rad[i], reflected, weight);
                        }
                    }
                }
            }
        });
    if opts.antialias {
        antialias_edges(&view, &ids, &mut radiance, w, h);
    }
    let exposure = opts
        .exposure
        .unwrap_or_else(|| auto_exposure(room, &radiance));
    let mut rgb = develop(room, &radiance, exposure, w, h);
    if opts.blur {
        rgb = blur3(&rgb, w, h);
    }
    if opts.noise_sigma > 0.0 {
        add_noise(&mut rgb, opts.noise_sigma, opts.noise_seed);
    }
    Frame {
        rgb: RgbImage::from_raw(k.width, k.height, rgb).expect("buffer has the image's size"),
        floor: GrayImage::from_raw(k.width, k.height, floor).expect("buffer has the image's size"),
        depth_m: depth,
        exposure,
    }
}

/// For each screen tile (row-major), the extent `[x0, x1, y0, y1]` of its pixels' rays in
/// normalised pinhole coordinates: the hull of the rays through 9 points along each of its
/// sides, widened by a pixel's worth (the distortion bends the sides between the points).
fn normalised_tile_extents(k: &Intrinsics, tiles_x: usize, tiles_y: usize) -> Vec<[f32; 4]> {
    let mut out = Vec::with_capacity(tiles_x * tiles_y);
    for ty in 0..tiles_y {
        for tx in 0..tiles_x {
            let u0 = (tx * TILE) as f64 - 1.0;
            let v0 = (ty * TILE) as f64 - 1.0;
            let (u1, v1) = (u0 + TILE as f64 + 1.0, v0 + TILE as f64 + 1.0);
            let mut e = [
                f32::INFINITY,
                f32::NEG_INFINITY,
                f32::INFINITY,
                f32::NEG_INFINITY,
            ];
            let mut widen = 0.0f64;
            for i in 0..=8 {
                let t = i as f64 / 8.0;
                let (us, vs) = (u0 + t * (u1 - u0), v0 + t * (v1 - v0));
                for (u, v) in [(us, v0), (us, v1), (u0, vs), (u1, vs)] {
                    let r = k.ray(u, v);
                    let step = k.ray(u + 1.0, v + 1.0);
                    widen = widen.max((step.x - r.x).abs()).max((step.y - r.y).abs());
                    e[0] = e[0].min(r.x as f32);
                    e[1] = e[1].max(r.x as f32);
                    e[2] = e[2].min(r.y as f32);
                    e[3] = e[3].max(r.y as f32);
                }
            }
            let w = widen as f32;
            out.push([e[0] - w, e[1] + w, e[2] - w, e[3] + w]);
        }
    }
    out
}

/// Re-renders pixels whose neighbours see another surface with 4 rotated-grid samples.
fn antialias_edges(view: &View, ids: &[u32], radiance: &mut [Rgb], w: usize, h: usize) {
    let offsets = [
        (-0.125, -0.375),
        (0.375, -0.125),
        (0.125, 0.375),
        (-0.375, 0.125),
    ];
    radiance.par_chunks_mut(w).enumerate().for_each(|(v, row)| {
        for (u, px) in row.iter_mut().enumerate() {
            let i = v * w + u;
            let edge = (u + 1 < w && ids[i + 1] != ids[i])
                || (v + 1 < h && ids[i + w] != ids[i])
                || (u > 0 && ids[i - 1] != ids[i])
                || (v > 0 && ids[i - w] != ids[i]);
            if !edge {
                continue;
            }
            let solids = &view.tile_objects[(v / TILE) * view.tiles_x + u / TILE];
            let mut acc = [0.0f32; 3];
            for (du, dv) in offsets {
                let Some(ray) = view.ray(u as f32 + du, v as f32 + dv) else {
                    continue;
                };
                // Subsamples near a tile border may see solids of the neighbouring tile; the
                // tile lists are padded by a pixel, so they are included.
                let hit = view.cast(&ray, solids);
                let c = view.radiance(&ray, &hit);
                for k in 0..3 {
                    acc[k] += c[k] * 0.25;
                }
            }
            *px = acc;
        }
    });
}

fn luminance(c: &Rgb) -> f32 {
    0.2126 * c[0] + 0.7152 * c[1] + 0.0722 * c[2]
}

/// Exposure that brings the frame's mean log luminance to a mid grey that varies by room.
fn auto_exposure(room: &Room, radiance: &[Rgb]) -> f32 {
    // Every 7th pixel is plenty for a mean (and 7 is prime to the image width).
    let sampled = radiance.iter().step_by(7);
    let n = sampled.len().max(1) as f32;
    let mean_log = sampled.map(|c| (luminance(c) + 1e-4).ln()).sum::<f32>() / n;
    let key = 0.16 + 0.12 * hash01(room.seed as i32, 11, 3);
    key / mean_log.exp()
}

/// Exposure, white balance, a soft shoulder, vignetting and sRGB encoding.
fn develop(room: &Room, radiance: &[Rgb], exposure: f32, w: usize, h: usize) -> Vec<u8> {
    let mut out = vec![0u8; w * h * 3];
    let (cx, cy) = (w as f32 / 2.0, h as f32 / 2.0);
    let r2max = cx * cx + cy * cy;
    // sRGB encoding through a table of 8192 steps of the tone-mapped value: within 0.4 of an
    // 8-bit level of the exact curve, without a power per channel.
    const STEPS: usize = 8192;
    let table: Vec<u8> = (0..=STEPS)
        .map(|i| (linear_to_srgb(i as f32 / STEPS as f32) * 255.0 + 0.5) as u8)
        .collect();
    out.par_chunks_mut(w * 3).enumerate().for_each(|(v, row)| {
        for u in 0..w {
            let c = radiance[v * w + u];
            let r2 = ((u as f32 - cx).powi(2) + (v as f32 - cy).powi(2)) / r2max;
            let vignette = 1.0 - 0.22 * r2;
            for k in 0..3 {
                let x = c[k] * exposure * room.white_balance[k] * vignette;
                // Extended Reinhard with white point 3: linear at the bottom, soft at the top.
                let toned = x * (1.0 + x / 9.0) / (1.0 + x);
                row[u * 3 + k] = table[(toned.clamp(0.0, 1.0) * STEPS as f32 + 0.5) as usize];
            }
        }
    });
    out
}

fn blur3(rgb: &[u8], w: usize, h: usize) -> Vec<u8> {
    let mut out = vec![0u8; rgb.len()];
    out.par_chunks_mut(w * 3).enumerate().for_each(|(v, row)| {
        for u in 0..w {
            for k in 0..3 {
                let mut sum = 0u32;
                let mut wsum = 0u32;
                for dv in -1i32..=1 {
                    for du in -1i32..=1 {
                        let (uu, vv) = (u as i32 + du, v as i32 + dv);
                        if uu < 0 || vv < 0 || uu >= w as i32 || vv >= h as i32 {
                            continue;
                        }
                        let wt = (2 - du.abs()) as u32 * (2 - dv.abs()) as u32;
                        sum += wt * rgb[(vv as usize * w + uu as usize) * 3 + k] as u32;
                        wsum += wt;
                    }
                }
                row[u * 3 + k] = ((sum + wsum / 2) / wsum) as u8;
            }
        }
    });
    out
}

fn add_noise(rgb: &mut [u8], sigma: f32, seed: u64) {
    let seed32 = (seed ^ (seed >> 32)) as u32;
    rgb.par_chunks_mut(3 * 64)
        .enumerate()
        .for_each(|(chunk, px)| {
            for (j, value) in px.iter_mut().enumerate() {
                let i = (chunk * 3 * 64 + j) as i32;
                // Sum of three uniforms: close enough to Gaussian for sensor noise, and cheap.
                let n = hash01(i, 1, seed32) + hash01(i, 2, seed32) + hash01(i, 3, seed32) - 1.5;
                let noisy = *value as f32 + n * 2.0 * sigma;
                *value = noisy.round().clamp(0.0, 255.0) as u8;
            }
        });
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Simulator;
    use crate::scene::place_camera;
    use groundnav_core::lens::Distortion;

    /// Every pixel's ray meets the same surface at the same distance whether it is tested
    /// against its tile's culled list or against every object (the brute-force reference),
    /// through distorted lenses.
    #[test]
    fn culling_through_distorted_lenses_loses_no_object() {
        let fisheye = Intrinsics {
            width: 224,
            height: 224,
            fx: 90.0,
            fy: 90.0,
            cx: 111.5,
            cy: 111.5,
            distortion: Distortion::from_model("fisheye", &[0.02, 0.0, 0.0, 0.0]).unwrap(),
        };
        let barrel = Intrinsics::from_hfov(320, 240, 80f64.to_radians())
            .with_distortion(Distortion::from_model("radtan", &[-0.1, 0.0, 0.0, 0.0]).unwrap());
        let opts = RenderParams {
            field_limit_rad: Some(85f32.to_radians()),
            ..RenderParams::default()
        };
        let mut compared = 0;
        for (seed, k) in [(3u64, fisheye), (8, fisheye), (3, barrel), (12, barrel)] {
            k.validate().unwrap();
            let sim = Simulator::new(seed);
            let cam = place_camera(
                &mut crate::rng::Rng::new(seed),
                &sim.room,
                &sim.occupancy_map(),
            );
            let view = View::new(&sim.room, &sim.lighting, &cam, &k, &opts);
            for v in 0..k.height as usize {
                for u in 0..k.width as usize {
                    let Some(ray) = view.ray(u as f32, v as f32) else {
                        continue;
                    };
                    let tile = &view.tile_objects[(v / TILE) * view.tiles_x + u / TILE];
                    let culled = view.cast(&ray, tile);
                    let every = view.cast(&ray, &view.all_objects);
                    assert_eq!(
                        (culled.surface, culled.t),
                        (every.surface, every.t),
                        "seed {seed} pixel ({u}, {v})"
                    );
                    compared += 1;
                }
            }
        }
        assert!(compared > 150_000, "{compared}");
    }
}
