//! Procedural materials: the floors, walls and furniture surfaces of the simulated rooms.
//!
//! A material maps a point of its surface (texture coordinates in metres) and the pixel's
//! footprint on that surface (metres) to a linear-RGB albedo. Patterns have structure at several
//! scales (planks and their grain, tiles and their grout, carpet pile and its mottling) because
//! texture and its absence at a distance are exactly what floor segmentation must cope with.

use crate::noise::{fbm2, hash01, line_coverage, value2};
use crate::rng::Rng;
use serde::Serialize;

/// Linear RGB, each channel in `[0, 1]` for albedos.
pub type Rgb = [f32; 3];

/// Converts an sRGB-encoded colour (0..1) to linear RGB.
pub fn srgb_to_linear(c: Rgb) -> Rgb {
    c.map(|v| {
        if v <= 0.04045 {
            v / 12.92
        } else {
            ((v + 0.055) / 1.055).powf(2.4)
        }
    })
}

/// Converts linear RGB (0..1) to sRGB encoding (0..1).
pub fn linear_to_srgb(v: f32) -> f32 {
    let v = v.clamp(0.0, 1.0);
    if v <= 0.003_130_8 {
        v * 12.92
    } else {
        1.055 * v.powf(1.0 / 2.4) - 0.055
    }
}

/// The surface pattern of a material.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum Pattern {
    /// Wooden planks along the texture's `u`: plank width and length (metres), dark gaps.
    Planks {
        /// Plank width, metres.
        width: f32,
        /// Plank length, metres.
        length: f32,
    },
    /// Square tiles with grout lines.
    Tiles {
        /// Tile side, metres.
        size: f32,
        /// Grout width, metres.
        grout: f32,
        /// Alternate tiles take the second colour (a chequerboard).
        checker: bool,
    },
    /// Carpet pile: fine noise over a slow mottling.
    Carpet,
    /// Concrete: mottled, with small dark pits.
    Concrete,
    /// Linoleum with speckles of the second colour.
    Linoleum,
    /// Paint: nearly flat, a faint roller texture.
    Paint,
    /// Vertical wallpaper stripes of the two colours.
    Stripes {
        /// Stripe width, metres.
        width: f32,
    },
    /// Wallpaper of small squares of the two colours.
    Checks {
        /// Square side, metres.
        size: f32,
    },
    /// A wallpaper motif: a repeating lattice of rounded shapes of the second colour.
    Motif {
        /// Repeat, metres.
        size: f32,
    },
    /// Wood grain along `u`, without gaps (furniture).
    Wood,
    /// Woven fabric (sofas, rugs).
    Fabric,
    /// A smooth surface with faint noise (plastic, metal, painted panels).
    Smooth,
    /// Terrazzo: chips of stone of the second colour and of near-black and near-white, `chip`
    /// metres across, set densely in the main colour.
    Terrazzo {
        /// Chip size, metres.
        chip: f32,
    },
    /// Office carpet tiles `tile` metres square, laid with the pile turned a quarter between
    /// neighbours (alternate tiles a little lighter), with a fine grid of the second colour.
    CarpetTiles {
        /// Tile side, metres.
        tile: f32,
    },
    /// A rug's border of the second colour, `border` metres wide (the texture coordinates are
    /// the rug's own, centred, with half sizes `hx`, `hy`).
    RugBorder {
        /// Border width, metres.
        border: f32,
        /// Half length, metres.
        hx: f32,
        /// Half width, metres.
        hy: f32,
    },
}

/// A material: a pattern, two colours and how shiny it is.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Material {
    /// A short name for metadata (e.g. `"oak_planks"`).
    pub name: &'static str,
    /// The pattern.
    pub pattern: Pattern,
    /// Main colour, linear RGB.
    pub base: Rgb,
    /// Second colour (grout, stripes, speckles, border), linear RGB.
    pub alt: Rgb,
    /// Strength of the per-element colour variation (planks, tiles), 0..1.
    pub variation: f32,
    /// Specular reflectance, 0..1.
    pub specular: f32,
    /// Blinn–Phong exponent.
    pub shininess: f32,
    /// Seed of the pattern's noise.
    pub seed: u32,
    /// Tape lines stuck on the surface (lanes on a lab floor), painted over the pattern.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tape: Option<Tape>,
}

/// Parallel lines of tape along the texture's `u`: `width` metres wide, `spacing` metres apart
/// (centre to centre), the first centred at `v = offset`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Tape {
    /// Width of a line, metres.
    pub width: f32,
    /// Distance between the lines' centres, metres.
    pub spacing: f32,
    /// `v` of one line's centre, metres.
    pub offset: f32,
    /// The tape's colour, linear RGB.
    pub colour: Rgb,
}

impl Material {
    fn new(name: &'static str, pattern: Pattern, base_srgb: Rgb, alt_srgb: Rgb) -> Self {
        Self {
            name,
            pattern,
            base: srgb_to_linear(base_srgb),
            alt: srgb_to_linear(alt_srgb),
            variation: 0.15,
            specular: 0.04,
            shininess: 20.0,
            seed: 1,
            tape: None,
        }
    }

    /// Mean colour, sRGB 0..1 (for metadata).
    pub fn mean_srgb(&self) -> Rgb {
        self.base.map(linear_to_srgb)
    }

    /// Albedo (linear RGB) at texture coordinates `(u, v)` (metres) for a pixel whose footprint
    /// on the surface is `fp` metres.
    pub fn albedo(&self, u: f32, v: f32, fp: f32) -> Rgb {
        let c = self.pattern_albedo(u, v, fp);
        match self.tape {
            None => c,
            Some(t) => {
                let f = (v - t.offset) / t.spacing;
                let d = (f - f.round()).abs() * t.spacing;
                let k = line_coverage(d, t.width * 0.5, fp);
                [0, 1, 2].map(|i| c[i] + (t.colour[i] - c[i]) * k)
            }
        }
    }

    /// The pattern's albedo without tape.
    fn pattern_albedo(&self, u: f32, v: f32, fp: f32) -> Rgb {
        let s = self.seed;
        let mix = |a: Rgb, b: Rgb, t: f32| -> Rgb { [0, 1, 2].map(|i| a[i] + (b[i] - a[i]) * t) };
        let scale = |c: Rgb, k: f32| -> Rgb { c.map(|x| (x * k).clamp(0.0, 1.0)) };
        match self.pattern {
            Pattern::Planks { width, length } => {
                let row = (v / width).floor();
                let offset = hash01(row as i32, 7, s) * length;
                let col = ((u + offset) / length).floor();
                let id_var = hash01(row as i32, col as i32, s ^ 0x55);
                let tone = 1.0 + self.variation * (id_var - 0.5) * 2.0;
                let vv = v - row * width;
                let grain = fbm2(
                    u * 1.5,
                    vv * 45.0 + id_var * 10.0,
                    s + 3,
                    5,
                    0.55,
                    fp * 45.0,
                );
                let rings = (vv * 140.0 + 8.0 * value2(u * 2.0, row, s + 9)).sin() * 0.5 + 0.5;
                let ring_vis = (1.0 - fp * 140.0 / 3.0).clamp(0.0, 1.0);
                let k = tone * (0.78 + 0.4 * grain) * (1.0 - 0.12 * rings * ring_vis);
                let mut c = scale(self.base, k);
                let d_side = vv.min(width - vv);
                let uu = u + offset - col * length;
                let d_end = uu.min(length - uu);
                let gap = line_coverage(d_side, 0.0012, fp).max(line_coverage(d_end, 0.0012, fp));
                c = mix(c, scale(self.base, 0.35), gap);
                c
            }
            Pattern::Tiles {
                size,
                grout,
                checker,
            } => {
                let (tx, ty) = ((u / size).floor(), (v / size).floor());
                let id_var = hash01(tx as i32, ty as i32, s);
                let base = if checker && ((tx + ty) as i64).rem_euclid(2) == 1 {
                    self.alt
                } else {
                    self.base
                };
                let mottle = fbm2(u * 6.0, v * 6.0, s + 1, 4, 0.5, fp * 6.0);
                let c = scale(
                    base,
                    (1.0 + self.variation * (id_var - 0.5)) * (0.9 + 0.2 * mottle),
                );
                let fx = u - tx * size;
                let fy = v - ty * size;
                let d = fx.min(size - fx).min(fy).min(size - fy);
                let grout_colour = if checker {
                    srgb_to_linear([0.55, 0.55, 0.53])
                } else {
                    self.alt
                };
                mix(c, grout_colour, line_coverage(d, grout * 0.5, fp))
            }
            Pattern::Carpet => {
                let pile = fbm2(u * 250.0, v * 250.0, s, 3, 0.6, fp * 250.0);
                let mottle = fbm2(u * 1.2, v * 1.2, s + 5, 3, 0.5, fp * 1.2);
                scale(self.base, (0.75 + 0.5 * pile) * (0.88 + 0.24 * mottle))
            }
            Pattern::Concrete => {
                let mottle = fbm2(u * 2.5, v * 2.5, s, 6, 0.55, fp * 2.5);
                let pits = value2(u * 180.0, v * 180.0, s + 2);
                let pit_vis = (1.0 - fp * 180.0 / 2.0).clamp(0.0, 1.0);
                let pit = ((pits - 0.86) * 10.0).clamp(0.0, 1.0) * pit_vis;
                let c = scale(self.base, 0.8 + 0.4 * mottle);
                mix(c, scale(self.base, 0.55), pit)
            }
            Pattern::Linoleum => {
                let mottle = fbm2(u * 3.0, v * 3.0, s, 4, 0.5, fp * 3.0);
                let dots = value2(u * 260.0, v * 260.0, s + 4);
                let vis = (1.0 - fp * 260.0 / 2.0).clamp(0.0, 1.0);
                let speck = ((dots - 0.86) * 10.0).clamp(0.0, 1.0);
                let c = scale(self.base, 0.94 + 0.12 * mottle);
                // Far away the speckles blend into their mean share (about 4 % of the surface).
                mix(c, self.alt, speck * vis + 0.04 * (1.0 - vis))
            }
            Pattern::Paint => {
                let roller = fbm2(u * 4.0, v * 4.0, s, 4, 0.5, fp * 4.0);
                scale(self.base, 0.96 + 0.08 * roller)
            }
            Pattern::Stripes { width } => {
                let p = u / width;
                let f = p - p.floor();
                let d = (f - 0.5).abs() * width; // distance from the stripe's centre
                let t = line_coverage(d, width * 0.25, fp);
                let roller = fbm2(u * 4.0, v * 4.0, s, 3, 0.5, fp * 4.0);
                scale(mix(self.base, self.alt, t), 0.96 + 0.08 * roller)
            }
            Pattern::Checks { size } => {
                let (a, b) = (u / size, v / size);
                let (fa, fb) = (a - a.floor(), b - b.floor());
                let da = (fa - 0.5).abs() * size;
                let db = (fb - 0.5).abs() * size;
                let ta = line_coverage(da, size * 0.25, fp);
                let tb = line_coverage(db, size * 0.25, fp);
                let t = ta * (1.0 - tb) + tb * (1.0 - ta);
                mix(self.base, self.alt, t)
            }
            Pattern::Motif { size } => {
                let (a, b) = (u / size, v / size);
                let row = b.floor();
                let a = a + 0.5 * (row as i64).rem_euclid(2) as f32;
                let (fa, fb) = (a - a.floor() - 0.5, b - row - 0.5);
                let d = ((fa * fa * 1.6 + fb * fb).sqrt() - 0.22).abs() * size;
                mix(self.base, self.alt, line_coverage(d, size * 0.04, fp) * 0.8)
            }
            Pattern::Wood => {
                let grain = fbm2(u * 1.5, v * 40.0, s, 5, 0.55, fp * 40.0);
                let rings = (v * 90.0 + 10.0 * value2(u * 1.5, v * 3.0, s + 1)).sin() * 0.5 + 0.5;
                let vis = (1.0 - fp * 90.0 / 3.0).clamp(0.0, 1.0);
                scale(self.base, (0.8 + 0.35 * grain) * (1.0 - 0.15 * rings * vis))
            }
            Pattern::Fabric => {
                let weave = ((u * 600.0).sin() * (v * 600.0).sin()) * 0.5 + 0.5;
                let vis = (1.0 - fp * 600.0 / 6.0).clamp(0.0, 1.0);
                let slub = fbm2(u * 20.0, v * 20.0, s, 4, 0.5, fp * 20.0);
                scale(self.base, (0.85 + 0.3 * slub) * (1.0 - 0.12 * weave * vis))
            }
            Pattern::Smooth => {
                let n = fbm2(u * 3.0, v * 3.0, s, 3, 0.5, fp * 3.0);
                scale(self.base, 0.95 + 0.1 * n)
            }
            Pattern::Terrazzo { chip } => {
                let (a, b) = (u / chip, v / chip);
                // A chip per cell, offset within it, of one of three stones.
                let (ca, cb) = (a.floor(), b.floor());
                let h = |k: u32| hash01(ca as i32, cb as i32, s.wrapping_add(k));
                let (fa, fb) = (a - ca - 0.2 - 0.6 * h(1), b - cb - 0.2 - 0.6 * h(2));
                let r = (0.18 + 0.22 * h(3)) * chip;
                let d = (fa * fa + fb * fb).sqrt() * chip;
                let stone = match (h(4) * 3.0) as u32 {
                    0 => self.alt,
                    1 => srgb_to_linear([0.12, 0.12, 0.12]),
                    _ => srgb_to_linear([0.92, 0.91, 0.88]),
                };
                let vis = (1.0 - fp / chip).clamp(0.0, 1.0);
                let inside = ((r - d) / fp.max(1e-4) + 0.5).clamp(0.0, 1.0) * vis;
                let mottle = fbm2(u * 3.0, v * 3.0, s + 6, 3, 0.5, fp * 3.0);
                let c = scale(self.base, 0.92 + 0.16 * mottle);
                // Far away the chips blend into their mean share (about a fifth of the surface).
                let mean = [0, 1, 2].map(|i| (self.alt[i] + 0.014 + 0.83) / 3.0);
                mix(mix(c, mean, 0.2 * (1.0 - vis)), stone, inside)
            }
            Pattern::CarpetTiles { tile } => {
                let (tx, ty) = ((u / tile).floor(), (v / tile).floor());
                let turned = ((tx + ty) as i64).rem_euclid(2) == 1;
                let (pu, pv) = if turned { (v, u) } else { (u, v) };
                let pile = fbm2(pu * 300.0, pv * 60.0, s, 3, 0.6, fp * 300.0);
                let tone = if turned { 1.08 } else { 0.94 };
                let c = scale(self.base, tone * (0.8 + 0.4 * pile));
                let grid = tile / 8.0;
                let (gu, gv) = (u / grid, v / grid);
                let d = ((gu - gu.round()).abs().min((gv - gv.round()).abs())) * grid;
                mix(c, self.alt, line_coverage(d, grid * 0.06, fp) * 0.7)
            }
            Pattern::RugBorder { border, hx, hy } => {
                let d = (hx - u.abs()).min(hy - v.abs());
                let inner = Material {
                    pattern: Pattern::Carpet,
                    ..*self
                };
                let c = inner.albedo(u, v, fp);
                let edge = ((border - d) / fp.max(1e-4) + 0.5).clamp(0.0, 1.0);
                mix(c, self.alt, edge)
            }
        }
    }
}

/// Perturbs an sRGB colour's brightness and hue slightly.
fn jitter(rng: &mut Rng, c: Rgb, amount: f32) -> Rgb {
    let k = 1.0 + amount * (rng.unit() as f32 - 0.5) * 2.0;
    c.map(|x| (x * k * (1.0 + 0.3 * amount * (rng.unit() as f32 - 0.5))).clamp(0.0, 1.0))
}

/// The kinds of floor the simulator lays.
pub const FLOOR_KINDS: [&str; 5] = ["wood", "tiles", "carpet", "concrete", "linoleum"];

/// A random floor material of the given kind.
pub fn floor_material(rng: &mut Rng, kind: &str) -> Material {
    let mut m = match kind {
        "wood" => {
            let (name, c) = *rng.pick(&[
                ("oak_planks", [0.66, 0.48, 0.30]),
                ("walnut_planks", [0.38, 0.25, 0.16]),
                ("pine_planks", [0.80, 0.64, 0.44]),
                ("greywash_planks", [0.62, 0.59, 0.54]),
                ("cherry_planks", [0.55, 0.30, 0.20]),
            ]);
            let mut m = Material::new(
                name,
                Pattern::Planks {
                    width: rng.range(0.09, 0.2) as f32,
                    length: rng.range(0.8, 1.8) as f32,
                },
                c,
                c,
            );
            m.specular = rng.range(0.04, 0.2) as f32;
            m.shininess = rng.range(20.0, 80.0) as f32;
            m.variation = rng.range(0.1, 0.3) as f32;
            m
        }
        "tiles" => {
            let (name, c, g, checker) = *rng.pick(&[
                ("white_tiles", [0.88, 0.88, 0.86], [0.62, 0.62, 0.60], false),
                ("beige_tiles", [0.80, 0.73, 0.60], [0.55, 0.50, 0.44], false),
                (
                    "terracotta_tiles",
                    [0.68, 0.36, 0.24],
                    [0.75, 0.70, 0.62],
                    false,
                ),
                ("slate_tiles", [0.30, 0.32, 0.34], [0.50, 0.50, 0.48], false),
                (
                    "checker_tiles",
                    [0.90, 0.90, 0.88],
                    [0.12, 0.12, 0.13],
                    true,
                ),
            ]);
            let mut m = Material::new(
                name,
                Pattern::Tiles {
                    size: rng.range(0.2, 0.6) as f32,
                    grout: rng.range(0.003, 0.008) as f32,
                    checker,
                },
                c,
                g,
            );
            m.specular = rng.range(0.1, 0.35) as f32;
            m.shininess = rng.range(40.0, 120.0) as f32;
            m.variation = 0.08;
            m
        }
        "carpet" => {
            let (name, c) = *rng.pick(&[
                ("grey_carpet", [0.50, 0.50, 0.52]),
                ("beige_carpet", [0.72, 0.66, 0.55]),
                ("blue_carpet", [0.30, 0.36, 0.50]),
                ("red_carpet", [0.55, 0.22, 0.20]),
                ("green_carpet", [0.35, 0.45, 0.32]),
            ]);
            let mut m = Material::new(name, Pattern::Carpet, c, c);
            m.specular = 0.0;
            m
        }
        "concrete" => {
            let (name, c) = *rng.pick(&[
                ("light_concrete", [0.64, 0.63, 0.60]),
                ("dark_concrete", [0.45, 0.45, 0.44]),
                ("warm_concrete", [0.60, 0.56, 0.50]),
            ]);
            let mut m = Material::new(name, Pattern::Concrete, c, c);
            m.specular = rng.range(0.02, 0.12) as f32;
            m
        }
        _ => {
            let (name, c, a) = *rng.pick(&[
                ("grey_linoleum", [0.80, 0.80, 0.79], [0.35, 0.35, 0.36]),
                ("green_linoleum", [0.45, 0.58, 0.48], [0.85, 0.88, 0.85]),
                ("cream_linoleum", [0.88, 0.82, 0.68], [0.50, 0.45, 0.38]),
                ("blue_linoleum", [0.40, 0.50, 0.62], [0.85, 0.86, 0.88]),
            ]);
            let mut m = Material::new(name, Pattern::Linoleum, c, a);
            m.specular = rng.range(0.08, 0.3) as f32;
            m.shininess = rng.range(30.0, 90.0) as f32;
            m
        }
    };
    let j = jitter(rng, m.mean_srgb(), 0.08);
    m.base = srgb_to_linear(j);
    m.seed = rng.next_u64() as u32;
    m
}

/// A random wall material (paint or wallpaper).
pub fn wall_material(rng: &mut Rng) -> Material {
    let (name, c) = *rng.pick(&[
        ("white_paint", [0.92, 0.91, 0.88]),
        ("cream_paint", [0.93, 0.88, 0.76]),
        ("pale_green", [0.80, 0.86, 0.76]),
        ("pale_blue", [0.76, 0.83, 0.90]),
        ("light_grey", [0.78, 0.78, 0.78]),
        ("beige", [0.84, 0.77, 0.66]),
        ("sage", [0.62, 0.68, 0.58]),
        ("terracotta_wall", [0.78, 0.55, 0.45]),
        ("pale_yellow", [0.95, 0.90, 0.65]),
    ]);
    let c = jitter(rng, c, 0.06);
    let darker = c.map(|x| x * rng.range(0.75, 0.92) as f32);
    let pattern = match rng.below(5) {
        0 | 1 => Pattern::Paint,
        2 => Pattern::Stripes {
            width: rng.range(0.03, 0.15) as f32,
        },
        3 => Pattern::Checks {
            size: rng.range(0.04, 0.12) as f32,
        },
        _ => Pattern::Motif {
            size: rng.range(0.12, 0.3) as f32,
        },
    };
    let mut m = Material::new(name, pattern, c, darker);
    m.seed = rng.next_u64() as u32;
    m
}

/// A material with the same colours and noise as `like`, but a different pattern: an object or
/// wall coloured like the floor (the hard cases).
pub fn coloured_like(like: &Material, pattern: Pattern, name: &'static str) -> Material {
    Material {
        name,
        pattern,
        ..*like
    }
}

/// The surfaces furniture is made of.
pub fn furniture_material(rng: &mut Rng, role: &str) -> Material {
    let mut m = match role {
        "wood" => {
            let c = *rng.pick(&[
                [0.60, 0.42, 0.26],
                [0.35, 0.22, 0.14],
                [0.78, 0.64, 0.46],
                [0.85, 0.80, 0.70],
                [0.25, 0.18, 0.12],
            ]);
            let mut m = Material::new("wood", Pattern::Wood, c, c);
            m.specular = 0.08;
            m
        }
        "painted" => {
            let c = *rng.pick(&[
                [0.92, 0.92, 0.90],
                [0.15, 0.15, 0.16],
                [0.55, 0.62, 0.70],
                [0.70, 0.25, 0.22],
                [0.30, 0.45, 0.35],
                [0.85, 0.75, 0.40],
            ]);
            let mut m = Material::new("painted", Pattern::Smooth, c, c);
            m.specular = 0.12;
            m.shininess = 40.0;
            m
        }
        "fabric" => {
            let c = *rng.pick(&[
                [0.35, 0.38, 0.45],
                [0.60, 0.55, 0.48],
                [0.45, 0.25, 0.22],
                [0.25, 0.35, 0.30],
                [0.70, 0.70, 0.68],
                [0.20, 0.20, 0.22],
            ]);
            let mut m = Material::new("fabric", Pattern::Fabric, c, c);
            m.specular = 0.0;
            m
        }
        "plastic" => {
            let c = *rng.pick(&[
                [0.85, 0.20, 0.15],
                [0.15, 0.45, 0.80],
                [0.95, 0.80, 0.15],
                [0.20, 0.60, 0.30],
                [0.90, 0.90, 0.90],
                [0.10, 0.10, 0.10],
            ]);
            let mut m = Material::new("plastic", Pattern::Smooth, c, c);
            m.specular = 0.3;
            m.shininess = 60.0;
            m
        }
        "metal" => {
            let c = *rng.pick(&[[0.60, 0.60, 0.62], [0.30, 0.30, 0.32], [0.75, 0.72, 0.65]]);
            let mut m = Material::new("metal", Pattern::Smooth, c, c);
            m.specular = 0.5;
            m.shininess = 90.0;
            m
        }
        _ => {
            let c = *rng.pick(&[[0.66, 0.50, 0.33], [0.72, 0.58, 0.40], [0.58, 0.44, 0.30]]);
            let mut m = Material::new("cardboard", Pattern::Fabric, c, c);
            m.specular = 0.0;
            m
        }
    };
    m.base = srgb_to_linear(jitter(rng, m.mean_srgb(), 0.08));
    m.seed = rng.next_u64() as u32;
    m
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn srgb_round_trip() {
        for v in [0.0f32, 0.01, 0.2, 0.5, 0.9, 1.0] {
            let l = srgb_to_linear([v, v, v])[0];
            assert!((linear_to_srgb(l) - v).abs() < 1e-5);
        }
    }

    #[test]
    fn every_pattern_gives_albedos_in_range_and_texture_up_close() {
        let mut rng = Rng::new(3);
        let mut mats: Vec<Material> = FLOOR_KINDS
            .iter()
            .map(|k| floor_material(&mut rng, k))
            .collect();
        mats.extend((0..6).map(|_| wall_material(&mut rng)));
        for role in ["wood", "painted", "fabric", "plastic", "metal", "cardboard"] {
            mats.push(furniture_material(&mut rng, role));
        }
        for m in &mats {
            let mut lo = [1.0f32; 3];
            let mut hi = [0.0f32; 3];
            for i in 0..400 {
                let c = m.albedo(i as f32 * 0.0137, (i % 37) as f32 * 0.0291, 0.0005);
                for k in 0..3 {
                    assert!((0.0..=1.0).contains(&c[k]), "{} {:?}", m.name, c);
                    lo[k] = lo[k].min(c[k]);
                    hi[k] = hi[k].max(c[k]);
                }
            }
            let spread = (hi[1] - lo[1]) / (hi[1] + lo[1]).max(1e-3) * 2.0;
            assert!(spread > 0.03, "{} is flat up close ({spread})", m.name);
        }
    }

    #[test]
    fn distant_texture_is_smoother_than_near_texture() {
        let mut rng = Rng::new(9);
        let m = floor_material(&mut rng, "carpet");
        let var = |fp: f32| {
            let v: Vec<f32> = (0..500)
                .map(|i| m.albedo(i as f32 * 0.003, 0.5, fp)[1])
                .collect();
            let mean = v.iter().sum::<f32>() / v.len() as f32;
            v.iter().map(|x| (x - mean).powi(2)).sum::<f32>() / v.len() as f32
        };
        assert!(
            var(0.05) < 0.5 * var(0.0005),
            "{} vs {}",
            var(0.05),
            var(0.0005)
        );
    }
}
