//! Random rooms: shape, walls with skirting boards, doors, windows, floor, rugs, furniture and
//! lights, all drawn from one seed.

use crate::furniture::{self, Kind, Size};
use crate::geometry::{Shape, V3, point_in_polygon, segment_distance};
use crate::materials::{self, Material, Pattern, Rgb, coloured_like};
use crate::rng::Rng;
use serde::Serialize;

/// A wall: the room polygon's edge from `a` to `b` (metres), the room on its left.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Wall {
    /// Start, metres.
    pub a: [f32; 2],
    /// End, metres.
    pub b: [f32; 2],
    /// Unit normal pointing into the room.
    pub inward: [f32; 2],
    /// Length, metres.
    pub length: f32,
}

impl Wall {
    /// The unit vector from `a` to `b`.
    pub fn direction(&self) -> [f32; 2] {
        [
            (self.b[0] - self.a[0]) / self.length,
            (self.b[1] - self.a[1]) / self.length,
        ]
    }
}

/// A door or a window in a wall.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Opening {
    /// Index of the wall.
    pub wall: usize,
    /// Start along the wall from its `a` end, metres.
    pub s0: f32,
    /// Width, metres.
    pub width: f32,
    /// Bottom above the floor, metres.
    pub z0: f32,
    /// Height, metres.
    pub height: f32,
    /// `true` for a window (a panel of light), `false` for a door.
    pub window: bool,
}

/// A rug on the floor (it is floor).
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Rug {
    /// Centre, metres.
    pub centre: [f32; 2],
    /// Half length and half width, metres.
    pub half: [f32; 2],
    /// Rotation about `z`, radians.
    pub yaw: f32,
    /// Index into [`Room::materials`].
    pub material: usize,
}

impl Rug {
    /// The rug's own coordinates of floor point `(x, y)`, if it lies on the rug.
    pub fn local(&self, x: f32, y: f32) -> Option<[f32; 2]> {
        self.local_with_sin_cos(x, y, self.yaw.sin_cos())
    }

    /// [`Rug::local`] with `self.yaw.sin_cos()` computed once by the caller; the same result.
    #[inline]
    pub fn local_with_sin_cos(&self, x: f32, y: f32, sin_cos: (f32, f32)) -> Option<[f32; 2]> {
        let (s, c) = sin_cos;
        let (dx, dy) = (x - self.centre[0], y - self.centre[1]);
        let (u, v) = (c * dx + s * dy, -s * dx + c * dy);
        (u.abs() <= self.half[0] && v.abs() <= self.half[1]).then_some([u, v])
    }
}

/// A point light.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Light {
    /// Position, metres.
    pub position: [f32; 3],
    /// Colour times intensity (linear RGB; irradiance at 1 m).
    pub power: Rgb,
    /// `true` for the light coming through a window.
    pub window: bool,
}

/// One solid part of an object.
#[derive(Debug, Clone, Copy)]
pub struct Solid {
    /// The part's shape.
    pub shape: Shape,
    /// Index into [`Room::materials`].
    pub material: usize,
    /// Index into [`Room::objects`].
    pub object: usize,
}

/// An object (a piece of furniture) for metadata and ground truth.
#[derive(Debug, Clone, Serialize)]
pub struct Object {
    /// What it is.
    pub kind: Kind,
    /// Footprint centre, metres.
    pub centre: [f32; 2],
    /// Heading, radians.
    pub yaw: f32,
    /// Size, metres.
    pub size: Size,
    /// Name of its main material.
    pub material: &'static str,
    /// Whether it was given the floor's colours (a hard case).
    pub floor_coloured: bool,
}

/// A rectangle on the floor kept clear: centre, half length and width (metres), yaw (radians).
type Footprint = ([f32; 2], [f32; 2], f32);

/// Most parts in one bounding-box cluster of [`Room::object_parts`].
pub const PARTS_PER_CLUSTER: usize = 6;

/// A generated room.
#[derive(Debug, Clone)]
pub struct Room {
    /// The seed it came from.
    pub seed: u64,
    /// `"rectangular"` or `"l_shaped"`.
    pub shape: &'static str,
    /// The floor polygon, counter-clockwise, metres.
    pub polygon: Vec<[f32; 2]>,
    /// Walls (one per polygon edge).
    pub walls: Vec<Wall>,
    /// Ceiling height, metres.
    pub height: f32,
    /// Bounding box of the floor: `[x_max, y_max]` (the polygon starts at the origin).
    pub extent: [f32; 2],
    /// Every material; the fixed ones are at [`Room::FLOOR`] .. [`Room::CEILING`].
    pub materials: Vec<Material>,
    /// Skirting board height, metres.
    pub skirting_height: f32,
    /// Doors and windows.
    pub openings: Vec<Opening>,
    /// Rugs.
    pub rugs: Vec<Rug>,
    /// Solid parts of the furniture, object by object.
    pub solids: Vec<Solid>,
    /// Clusters of up to [`PARTS_PER_CLUSTER`] consecutive parts of one object: their range in
    /// [`Room::solids`] and joint bounding box (`[min, max]`, metres). Rays and shadow rays test
    /// the box before the parts.
    pub object_parts: Vec<(std::ops::Range<usize>, [V3; 2])>,
    /// The furniture.
    pub objects: Vec<Object>,
    /// Lights.
    pub lights: Vec<Light>,
    /// Ambient (indirect) light, linear RGB.
    pub ambient: Rgb,
    /// Camera white balance gains applied to the image (they vary between scenes).
    pub white_balance: Rgb,
    /// Whether the floor was given the walls' colour (a hard case).
    pub floor_like_wall: bool,
}

impl Room {
    /// Index of the floor material.
    pub const FLOOR: usize = 0;
    /// Index of the wall material.
    pub const WALL: usize = 1;
    /// Index of the skirting board material.
    pub const SKIRTING: usize = 2;
    /// Index of the door material.
    pub const DOOR: usize = 3;
    /// Index of the ceiling material.
    pub const CEILING: usize = 4;

    /// Whether `(x, y)` is inside the floor polygon.
    pub fn contains(&self, x: f32, y: f32) -> bool {
        point_in_polygon(&self.polygon, [x, y])
    }

    /// Distance (metres) from `(x, y)` to the nearest wall.
    pub fn wall_distance(&self, x: f32, y: f32) -> f32 {
        self.walls
            .iter()
            .map(|w| segment_distance(w.a, w.b, [x, y]))
            .fold(f32::INFINITY, f32::min)
    }

    /// Generates the room of `seed`.
    pub fn generate(seed: u64) -> Room {
        let mut rng = Rng::derive(seed, 0x5C0E);
        let w = rng.range(3.0, 6.5) as f32;
        let d = rng.range(3.0, 6.5) as f32;
        let (shape, polygon) = if rng.chance(0.35) {
            let cw = w * rng.range(0.3, 0.5) as f32;
            let cd = d * rng.range(0.3, 0.5) as f32;
            // Cut the north-east corner, then rotate the outline by a random quarter turn.
            let base = vec![
                [0.0, 0.0],
                [w, 0.0],
                [w, d - cd],
                [w - cw, d - cd],
                [w - cw, d],
                [0.0, d],
            ];
            let turns = rng.below(4);
            let mut poly: Vec<[f32; 2]> = base;
            let (mut ew, mut ed) = (w, d);
            for _ in 0..turns {
                // Rotate by 90 degrees about the origin and shift back into the first quadrant.
                poly = poly.iter().map(|p| [ed - p[1], p[0]]).collect();
                std::mem::swap(&mut ew, &mut ed);
            }
            ("l_shaped", poly)
        } else {
            ("rectangular", vec![[0.0, 0.0], [w, 0.0], [w, d], [0.0, d]])
        };
        let extent = polygon
            .iter()
            .fold([0.0f32, 0.0], |m, p| [m[0].max(p[0]), m[1].max(p[1])]);
        let walls: Vec<Wall> = (0..polygon.len())
            .map(|i| {
                let a = polygon[i];
                let b = polygon[(i + 1) % polygon.len()];
                let length = ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt();
                let dir = [(b[0] - a[0]) / length, (b[1] - a[1]) / length];
                Wall {
                    a,
                    b,
                    inward: [-dir[1], dir[0]],
                    length,
                }
            })
            .collect();
        let height = rng.range(2.3, 2.9) as f32;

        // Materials: floor, walls (sometimes coloured like the floor), skirting, door, ceiling.
        let floor_kind = *rng.pick(&materials::FLOOR_KINDS);
        let floor = materials::floor_material(&mut rng, floor_kind);
        let floor_like_wall = rng.chance(0.2);
        let wall = if floor_like_wall {
            let mut m = materials::wall_material(&mut rng);
            let mean = floor.base;
            m.base = mean;
            m.alt = mean.map(|x| x * 0.88);
            m
        } else {
            materials::wall_material(&mut rng)
        };
        let skirting = if rng.chance(0.6) {
            let mut m = materials::furniture_material(&mut rng, "painted");
            m.base = materials::srgb_to_linear([0.93, 0.93, 0.91]);
            m
        } else {
            materials::furniture_material(&mut rng, "wood")
        };
        let door_role = if rng.chance(0.5) { "wood" } else { "painted" };
        let door = materials::furniture_material(&mut rng, door_role);
        let mut ceiling = materials::wall_material(&mut rng);
        ceiling.pattern = Pattern::Paint;
        ceiling.base = materials::srgb_to_linear([0.93, 0.93, 0.92]);
        let materials_list = vec![floor, wall, skirting, door, ceiling];
        let mut room = Room {
            seed,
            shape,
            polygon,
            walls,
            height,
            extent,
            materials: materials_list,
            skirting_height: rng.range(0.04, 0.12) as f32,
            openings: Vec::new(),
            rugs: Vec::new(),
            solids: Vec::new(),
            object_parts: Vec::new(),
            objects: Vec::new(),
            lights: Vec::new(),
            ambient: [0.0; 3],
            white_balance: [1.0; 3],
            floor_like_wall,
        };
        room.add_openings(&mut rng);
        room.add_rugs(&mut rng);
        room.add_furniture(&mut rng);
        room.add_lights(&mut rng);
        room
    }

    fn add_openings(&mut self, rng: &mut Rng) {
        let doors = 1 + rng.below(2);
        let windows = rng.below(3);
        for k in 0..doors + windows {
            let window = k >= doors;
            for _attempt in 0..20 {
                let wi = rng.below(self.walls.len());
                let wall = self.walls[wi];
                let width = if window {
                    rng.range(0.6, 1.6)
                } else {
                    rng.range(0.75, 0.95)
                } as f32;
                if wall.length < width + 0.3 {
                    continue;
                }
                let s0 = rng.range(0.15, (wall.length - width - 0.15) as f64) as f32;
                let (z0, h) = if window {
                    (rng.range(0.7, 1.0) as f32, rng.range(0.8, 1.3) as f32)
                } else {
                    (0.0, rng.range(1.95, 2.1) as f32)
                };
                let overlaps = self
                    .openings
                    .iter()
                    .any(|o| o.wall == wi && s0 < o.s0 + o.width + 0.2 && o.s0 < s0 + width + 0.2);
                if overlaps || z0 + h > self.height - 0.1 {
                    continue;
                }
                self.openings.push(Opening {
                    wall: wi,
                    s0,
                    width,
                    z0,
                    height: h,
                    window,
                });
                break;
            }
        }
    }

    fn add_rugs(&mut self, rng: &mut Rng) {
        for _ in 0..rng.below(3) {
            let mut m = materials::furniture_material(rng, "fabric");
            let border = materials::furniture_material(rng, "fabric");
            let half = [rng.range(0.4, 1.3) as f32, rng.range(0.3, 0.9) as f32];
            m.pattern = Pattern::RugBorder {
                border: rng.range(0.03, 0.12) as f32,
                hx: half[0],
                hy: half[1],
            };
            m.alt = border.base;
            m.name = "rug";
            for _attempt in 0..20 {
                let c = [
                    rng.range(0.5, self.extent[0] as f64 - 0.5) as f32,
                    rng.range(0.5, self.extent[1] as f64 - 0.5) as f32,
                ];
                let yaw = if rng.chance(0.7) {
                    0.0
                } else {
                    rng.range(0.0, std::f64::consts::PI) as f32
                };
                let corners = rect_corners(c, half, yaw);
                if corners
                    .iter()
                    .all(|p| self.contains(p[0], p[1]) && self.wall_distance(p[0], p[1]) > 0.05)
                {
                    self.materials.push(m);
                    self.rugs.push(Rug {
                        centre: c,
                        half,
                        yaw,
                        material: self.materials.len() - 1,
                    });
                    break;
                }
            }
        }
    }

    fn add_furniture(&mut self, rng: &mut Rng) {
        let area = self.extent[0] * self.extent[1];
        let wanted = (3.0 + area / 3.5 + rng.range(0.0, 4.0) as f32) as usize;
        let kinds = [
            Kind::Box,
            Kind::Box,
            Kind::Cabinet,
            Kind::Table,
            Kind::Chair,
            Kind::Chair,
            Kind::Sofa,
            Kind::Bin,
            Kind::Shelf,
            Kind::Ball,
            Kind::Clutter,
            Kind::Clutter,
        ];
        let mut footprints = self.door_footprints();
        self.place_objects(rng, &kinds, wanted, &mut footprints);
    }

    /// Rectangles (centre, half size, yaw) kept clear in front of every door.
    fn door_footprints(&self) -> Vec<Footprint> {
        let mut footprints: Vec<Footprint> = Vec::new();
        // Keep the space in front of doors clear.
        for o in self.openings.iter().filter(|o| !o.window) {
            let w = self.walls[o.wall];
            let dir = w.direction();
            let s = o.s0 + o.width / 2.0;
            let c = [
                w.a[0] + dir[0] * s + w.inward[0] * 0.45,
                w.a[1] + dir[1] * s + w.inward[1] * 0.45,
            ];
            footprints.push((c, [o.width / 2.0 + 0.1, 0.45], dir[1].atan2(dir[0])));
        }
        footprints
    }

    /// Adds `extra` objects of the given kinds where they fit, clear of the doors and of the
    /// furniture already there (the small-robot style's clutter, drawn from `rng`).
    pub(crate) fn add_objects(&mut self, rng: &mut Rng, kinds: &[Kind], extra: usize) {
        let mut footprints = self.door_footprints();
        footprints.extend(
            self.objects
                .iter()
                .map(|o| (o.centre, [o.size.length / 2.0, o.size.depth / 2.0], o.yaw)),
        );
        self.place_objects(rng, kinds, extra, &mut footprints);
    }

    /// Up to `wanted` objects of random `kinds`, each tried at 40 random places that keep clear
    /// of `footprints` (which each placed object joins), with their materials and parts.
    fn place_objects(
        &mut self,
        rng: &mut Rng,
        kinds: &[Kind],
        wanted: usize,
        footprints: &mut Vec<Footprint>,
    ) {
        for _ in 0..wanted {
            let kind = *rng.pick(kinds);
            let size = furniture::random_size(rng, kind);
            let half = [size.length / 2.0, size.depth / 2.0];
            let mut placed = None;
            for _attempt in 0..40 {
                let (c, yaw) = if kind.against_wall() {
                    let w = self.walls[rng.below(self.walls.len())];
                    if w.length < size.length + 0.1 {
                        continue;
                    }
                    let s =
                        rng.range(half[0] as f64 + 0.02, (w.length - half[0] - 0.02) as f64) as f32;
                    let dir = w.direction();
                    let off = half[1] + 0.012;
                    let c = [
                        w.a[0] + dir[0] * s + w.inward[0] * off,
                        w.a[1] + dir[1] * s + w.inward[1] * off,
                    ];
                    // The object's +y (its back) points at the wall.
                    (c, dir[1].atan2(dir[0]) + std::f32::consts::PI)
                } else {
                    let c = [
                        rng.range(0.2, self.extent[0] as f64 - 0.2) as f32,
                        rng.range(0.2, self.extent[1] as f64 - 0.2) as f32,
                    ];
                    (c, rng.range(0.0, std::f64::consts::TAU) as f32)
                };
                let corners = rect_corners(c, half, yaw);
                let inside =
                    corners.iter().all(|p| self.contains(p[0], p[1])) && self.contains(c[0], c[1]);
                let clear_of_walls = kind.against_wall()
                    || corners
                        .iter()
                        .all(|p| self.wall_distance(p[0], p[1]) > 0.05);
                let free = footprints
                    .iter()
                    .all(|f| !rects_overlap((c, [half[0] + 0.06, half[1] + 0.06], yaw), *f));
                if inside && clear_of_walls && free {
                    placed = Some((c, yaw));
                    break;
                }
            }
            let Some((c, yaw)) = placed else { continue };
            footprints.push((c, half, yaw));
            self.push_object(rng, kind, size, c, yaw);
        }
    }

    /// Adds an object of `kind` and `size` at `c` facing `yaw` (no check that it fits): its
    /// main and secondary materials (the main one sometimes in the floor's colours), its parts
    /// and their bounding-box clusters.
    pub(crate) fn push_object(
        &mut self,
        rng: &mut Rng,
        kind: Kind,
        size: Size,
        c: [f32; 2],
        yaw: f32,
    ) {
        // Materials: main and secondary; sometimes the floor's colours.
        let floor_coloured = rng.chance(0.2);
        let main_role = match kind {
            Kind::Sofa => "fabric",
            Kind::Bin => *rng.pick(&["metal", "plastic"]),
            Kind::Ball => "plastic",
            Kind::Box => *rng.pick(&["cardboard", "cardboard", "painted", "wood", "plastic"]),
            Kind::Clutter => *rng.pick(&["cardboard", "plastic", "painted", "fabric"]),
            Kind::OfficeChair | Kind::Shoes | Kind::Pet => "fabric",
            Kind::Cable | Kind::Bottle => "plastic",
            Kind::DoorThreshold => *rng.pick(&["wood", "metal", "wood"]),
            _ => *rng.pick(&["wood", "wood", "painted"]),
        };
        let mut main = materials::furniture_material(rng, main_role);
        if floor_coloured {
            let floor = self.materials[Room::FLOOR];
            main = coloured_like(
                &floor,
                if matches!(floor.pattern, Pattern::Planks { .. }) {
                    Pattern::Wood
                } else {
                    floor.pattern
                },
                "floor_coloured",
            );
        }
        let second_role = *rng.pick(&["wood", "metal", "painted"]);
        let second = materials::furniture_material(rng, second_role);
        self.materials.push(main);
        self.materials.push(second);
        let (mi, si) = (self.materials.len() - 2, self.materials.len() - 1);
        let object = self.objects.len();
        let first = self.solids.len();
        for p in furniture::build(rng, kind, size, c[0], c[1], yaw) {
            let material = if p.material_slot == 0 { mi } else { si };
            self.solids.push(Solid {
                shape: p.shape,
                material,
                object,
            });
        }
        // Clusters of a few consecutive parts (a table, a shelf board and its books), each
        // with its own box, keep rays from testing every book of a shelf.
        let end = self.solids.len();
        for start in (first..end).step_by(PARTS_PER_CLUSTER) {
            let range = start..(start + PARTS_PER_CLUSTER).min(end);
            let bounds = self.solids[range.clone()].iter().fold(
                [V3::repeat(f32::INFINITY), V3::repeat(f32::NEG_INFINITY)],
                |[lo, hi], s| {
                    let [a, b] = s.shape.aabb();
                    [lo.inf(&a), hi.sup(&b)]
                },
            );
            self.object_parts.push((range, bounds));
        }
        self.objects.push(Object {
            kind,
            centre: c,
            yaw,
            size,
            material: main.name,
            floor_coloured,
        });
    }

    fn add_lights(&mut self, rng: &mut Rng) {
        let n = 1 + rng.below(3);
        let warmth = rng.range(0.0, 1.0) as f32;
        for _ in 0..n {
            for _attempt in 0..50 {
                let p = [
                    rng.range(0.3, self.extent[0] as f64 - 0.3) as f32,
                    rng.range(0.3, self.extent[1] as f64 - 0.3) as f32,
                ];
                if !self.contains(p[0], p[1]) {
                    continue;
                }
                let (z, power) = if rng.chance(0.75) {
                    (self.height - 0.05, rng.range(2.0, 6.0) as f32)
                } else {
                    (rng.range(1.2, 1.7) as f32, rng.range(0.8, 2.5) as f32)
                };
                let tint = [1.0, 0.92 - 0.1 * warmth, 0.82 - 0.25 * warmth];
                self.lights.push(Light {
                    position: [p[0], p[1], z],
                    power: tint.map(|t| t * power),
                    window: false,
                });
                break;
            }
        }
        for o in self.openings.clone().iter().filter(|o| o.window) {
            let w = self.walls[o.wall];
            let dir = w.direction();
            let s = o.s0 + o.width / 2.0;
            let pos = [
                w.a[0] + dir[0] * s + w.inward[0] * 0.4,
                w.a[1] + dir[1] * s + w.inward[1] * 0.4,
                o.z0 + o.height / 2.0,
            ];
            let power = rng.range(0.6, 1.6) as f32 * o.width * o.height;
            self.lights.push(Light {
                position: pos,
                power: [0.85 * power, 0.92 * power, power],
                window: true,
            });
        }
        let a = rng.range(0.08, 0.25) as f32;
        self.ambient = [a, a * 0.98, a * (0.92 + 0.1 * warmth)];
        let wb = rng.range(-0.12, 0.12) as f32;
        let tint = rng.range(-0.05, 0.05) as f32;
        self.white_balance = [1.0 + wb, 1.0 + tint, 1.0 - wb];
    }

    /// The light of the window openings' glass (emitted radiance, linear RGB).
    pub fn window_radiance(&self) -> V3 {
        V3::new(2.4, 2.6, 2.9)
    }
}

/// The four corners of a rectangle of half extents `half` centred at `c`, turned by `yaw`.
pub fn rect_corners(c: [f32; 2], half: [f32; 2], yaw: f32) -> [[f32; 2]; 4] {
    let (s, co) = yaw.sin_cos();
    [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)].map(|(sx, sy): (f32, f32)| {
        let (lx, ly) = (sx * half[0], sy * half[1]);
        [c[0] + co * lx - s * ly, c[1] + s * lx + co * ly]
    })
}

/// Whether two turned rectangles `(centre, half extents, yaw)` overlap (separating axes).
pub fn rects_overlap(a: ([f32; 2], [f32; 2], f32), b: ([f32; 2], [f32; 2], f32)) -> bool {
    let ca = rect_corners(a.0, a.1, a.2);
    let cb = rect_corners(b.0, b.1, b.2);
    for yaw in [a.2, b.2] {
        let (s, c) = yaw.sin_cos();
        for axis in [[c, s], [-s, c]] {
            let proj = |pts: &[[f32; 2]; 4]| {
                pts.iter()
                    .map(|p| p[0] * axis[0] + p[1] * axis[1])
                    .fold((f32::INFINITY, f32::NEG_INFINITY), |(lo, hi), v| {
                        (lo.min(v), hi.max(v))
                    })
            };
            let (a0, a1) = proj(&ca);
            let (b0, b1) = proj(&cb);
            if a1 < b0 || b1 < a0 {
                return false;
            }
        }
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rooms_are_deterministic_and_differ_by_seed() {
        let a = Room::generate(5);
        let b = Room::generate(5);
        let c = Room::generate(6);
        assert_eq!(a.polygon, b.polygon);
        assert_eq!(a.solids.len(), b.solids.len());
        assert!(a.polygon != c.polygon || a.solids.len() != c.solids.len());
    }

    #[test]
    fn furniture_stays_inside_and_apart() {
        for seed in 0..40 {
            let r = Room::generate(seed);
            assert!(!r.objects.is_empty(), "seed {seed} has no furniture");
            for o in &r.objects {
                for p in rect_corners(o.centre, [o.size.length / 2.0, o.size.depth / 2.0], o.yaw) {
                    assert!(
                        r.contains(p[0], p[1]),
                        "seed {seed}: {:?} pokes out of the room",
                        o.kind
                    );
                }
            }
            for (i, a) in r.objects.iter().enumerate() {
                for b in &r.objects[i + 1..] {
                    let fa = (a.centre, [a.size.length / 2.0, a.size.depth / 2.0], a.yaw);
                    let fb = (b.centre, [b.size.length / 2.0, b.size.depth / 2.0], b.yaw);
                    assert!(
                        !rects_overlap(fa, fb),
                        "seed {seed}: {:?} and {:?} overlap",
                        a.kind,
                        b.kind
                    );
                }
            }
            assert!(!r.lights.is_empty());
        }
    }

    #[test]
    fn both_room_shapes_occur() {
        let shapes: Vec<&str> = (0..30).map(|s| Room::generate(s).shape).collect();
        assert!(shapes.contains(&"rectangular") && shapes.contains(&"l_shaped"));
    }

    #[test]
    fn separating_axes_agree_with_simple_cases() {
        assert!(rects_overlap(
            ([0.0, 0.0], [1.0, 1.0], 0.0),
            ([1.5, 0.0], [1.0, 1.0], 0.0)
        ));
        assert!(!rects_overlap(
            ([0.0, 0.0], [1.0, 1.0], 0.0),
            ([2.5, 0.0], [1.0, 1.0], 0.0)
        ));
        // A diamond whose corner stops short of the square's edge.
        assert!(!rects_overlap(
            ([0.0, 0.0], [1.0, 1.0], 0.0),
            ([2.0 + 0.5, 0.0], [0.7, 0.7], std::f32::consts::FRAC_PI_4)
        ));
    }
}
