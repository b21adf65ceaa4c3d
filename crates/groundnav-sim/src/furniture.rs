//! Furniture: how each kind of object is built from boxes, cylinders and spheres.
//!
//! Every builder takes the object's footprint centre `(x, y)` (metres), its heading `yaw`
//! (radians; the object's front faces `yaw + 90 degrees` for wall pieces) and returns its parts.

use crate::geometry::Shape;
use crate::rng::Rng;

/// The kinds of object the simulator places.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Kind {
    /// A closed box (cardboard, a crate, a storage box).
    Box,
    /// A cabinet against a wall, on a plinth.
    Cabinet,
    /// A table on four thin legs.
    Table,
    /// A chair: four thin legs, a seat, a back.
    Chair,
    /// A sofa against a wall: base on short feet, back, arms.
    Sofa,
    /// A round bin.
    Bin,
    /// Open shelves against a wall, with books.
    Shelf,
    /// A ball on the floor.
    Ball,
    /// Small clutter: a book, a shoe box, a toy block.
    Clutter,
    /// An office chair: five spokes on castors, a gas column, a seat and a back.
    OfficeChair,
    /// A pair of shoes side by side.
    Shoes,
    /// A cable lying on the floor in a few straight runs, about a centimetre thick.
    Cable,
    /// An upright bottle with a neck.
    Bottle,
    /// A pet-sized thing: a curled-up cat or a small dog's bed with a body in it.
    Pet,
    /// A door threshold: a low strip of wood or metal across a doorway, 0.8–2.5 cm high
    /// (placed at doors by `crate::small_robot`, never at random).
    DoorThreshold,
}

/// The kinds the small-robot style adds to a classic room (see `crate::small_robot`).
pub const SMALL_ROBOT_KINDS: [Kind; 5] = [
    Kind::OfficeChair,
    Kind::Shoes,
    Kind::Cable,
    Kind::Bottle,
    Kind::Pet,
];

impl Kind {
    /// Whether the object stands against a wall.
    pub fn against_wall(self) -> bool {
        matches!(self, Kind::Cabinet | Kind::Sofa | Kind::Shelf)
    }
}

/// One part of an object and the role that picks its material.
#[derive(Debug, Clone, Copy)]
pub struct Part {
    /// The part's shape.
    pub shape: Shape,
    /// Which of the object's materials it uses: 0 main, 1 secondary.
    pub material_slot: u8,
}

/// An object's size: footprint length and width (metres, along its own axes) and height.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Size {
    /// Extent along the object's own `x` (its width when it faces the room), metres.
    pub length: f32,
    /// Extent along the object's own `y` (its depth), metres.
    pub depth: f32,
    /// Height, metres.
    pub height: f32,
}

/// Draws a random size for a kind.
pub fn random_size(rng: &mut Rng, kind: Kind) -> Size {
    let r = |rng: &mut Rng, a: f64, b: f64| rng.range(a, b) as f32;
    match kind {
        Kind::Box => Size {
            length: r(rng, 0.2, 0.6),
            depth: r(rng, 0.2, 0.5),
            height: r(rng, 0.12, 0.5),
        },
        Kind::Cabinet => Size {
            length: r(rng, 0.4, 1.1),
            depth: r(rng, 0.35, 0.55),
            height: r(rng, 0.5, 1.0),
        },
        Kind::Table => Size {
            length: r(rng, 0.6, 1.4),
            depth: r(rng, 0.5, 0.9),
            height: r(rng, 0.45, 0.78),
        },
        Kind::Chair => Size {
            length: r(rng, 0.38, 0.48),
            depth: r(rng, 0.38, 0.48),
            height: r(rng, 0.8, 0.95),
        },
        Kind::Sofa => Size {
            length: r(rng, 1.3, 2.1),
            depth: r(rng, 0.75, 0.95),
            height: r(rng, 0.7, 0.9),
        },
        Kind::Bin => {
            let d = r(rng, 0.2, 0.36);
            Size {
                length: d,
                depth: d,
                height: r(rng, 0.25, 0.5),
            }
        }
        Kind::Shelf => Size {
            length: r(rng, 0.6, 1.1),
            depth: r(rng, 0.25, 0.38),
            height: r(rng, 0.8, 1.8),
        },
        Kind::Ball => {
            let d = r(rng, 0.1, 0.24);
            Size {
                length: d,
                depth: d,
                height: d,
            }
        }
        Kind::Clutter => Size {
            length: r(rng, 0.06, 0.3),
            depth: r(rng, 0.05, 0.22),
            height: r(rng, 0.02, 0.15),
        },
        Kind::OfficeChair => {
            let d = 2.0 * r(rng, 0.28, 0.35);
            Size {
                length: d,
                depth: d,
                height: r(rng, 0.85, 1.15),
            }
        }
        Kind::Shoes => Size {
            length: r(rng, 0.22, 0.32),
            depth: r(rng, 0.18, 0.26),
            height: r(rng, 0.06, 0.13),
        },
        Kind::Cable => Size {
            length: r(rng, 0.5, 1.8),
            depth: r(rng, 0.08, 0.3),
            height: r(rng, 0.005, 0.012),
        },
        Kind::Bottle => {
            let d = 2.0 * r(rng, 0.025, 0.045);
            Size {
                length: d,
                depth: d,
                height: r(rng, 0.17, 0.33),
            }
        }
        Kind::Pet => Size {
            length: r(rng, 0.3, 0.55),
            depth: r(rng, 0.22, 0.4),
            height: r(rng, 0.14, 0.3),
        },
        // The length is the door's, set where it is placed.
        Kind::DoorThreshold => Size {
            length: r(rng, 0.77, 0.97),
            depth: r(rng, 0.04, 0.1),
            height: r(rng, 0.008, 0.025),
        },
    }
}

/// A box part: centre offset `(ox, oy)` in the object's frame, half extents, vertical range.
fn part(
    (x, y, yaw): (f32, f32, f32),
    (ox, oy): (f32, f32),
    (hx, hy): (f32, f32),
    (z0, z1): (f32, f32),
    slot: u8,
) -> Part {
    let (s, c) = yaw.sin_cos();
    Part {
        shape: Shape::Box {
            cx: x + c * ox - s * oy,
            cy: y + s * ox + c * oy,
            hx,
            hy,
            yaw,
            z0,
            z1,
        },
        material_slot: slot,
    }
}

/// Builds the parts of an object of `kind` and `size` at `(x, y)` facing `yaw`.
pub fn build(rng: &mut Rng, kind: Kind, size: Size, x: f32, y: f32, yaw: f32) -> Vec<Part> {
    let (hl, hd, h) = (size.length / 2.0, size.depth / 2.0, size.height);
    let p = |ox, oy, hx, hy, z0, z1, slot| part((x, y, yaw), (ox, oy), (hx, hy), (z0, z1), slot);
    match kind {
        Kind::Box | Kind::Clutter | Kind::DoorThreshold => vec![p(0.0, 0.0, hl, hd, 0.0, h, 0)],
        Kind::Cabinet => {
            let plinth = 0.06;
            let mut parts = vec![
                p(0.0, 0.01, hl - 0.015, hd - 0.02, 0.0, plinth, 1),
                p(0.0, 0.0, hl, hd, plinth, h, 0),
            ];
            // Door fronts: thin slabs standing proud of the front by 1 cm.
            let doors = if size.length > 0.7 { 2 } else { 1 };
            let w = size.length / doors as f32;
            for i in 0..doors {
                let ox = -hl + w * (i as f32 + 0.5);
                parts.push(p(
                    ox,
                    -hd - 0.005,
                    w / 2.0 - 0.006,
                    0.005,
                    plinth + 0.02,
                    h - 0.02,
                    0,
                ));
            }
            parts
        }
        Kind::Table => {
            let leg = rng.range(0.025, 0.05) as f32 / 2.0;
            let inset = leg + 0.03;
            let top = rng.range(0.02, 0.04) as f32;
            let mut parts = vec![p(0.0, 0.0, hl, hd, h - top, h, 0)];
            for (sx, sy) in [(-1.0, -1.0), (1.0, -1.0), (-1.0, 1.0), (1.0, 1.0)] {
                parts.push(p(
                    sx * (hl - inset),
                    sy * (hd - inset),
                    leg,
                    leg,
                    0.0,
                    h - top,
                    1,
                ));
            }
            parts
        }
        Kind::Chair => {
            let leg = 0.015;
            let seat_z = 0.45f32.min(h * 0.55);
            let mut parts = vec![p(0.0, 0.0, hl, hd, seat_z - 0.03, seat_z, 0)];
            for (sx, sy) in [(-1.0, -1.0), (1.0, -1.0), (-1.0, 1.0), (1.0, 1.0)] {
                parts.push(p(
                    sx * (hl - leg - 0.01),
                    sy * (hd - leg - 0.01),
                    leg,
                    leg,
                    0.0,
                    seat_z - 0.03,
                    1,
                ));
            }
            // Back: two posts and a panel at the object's +y side.
            parts.push(p(0.0, hd - 0.015, hl - 0.01, 0.012, seat_z + 0.12, h, 0));
            for sx in [-1.0, 1.0] {
                parts.push(p(
                    sx * (hl - leg - 0.01),
                    hd - 0.015,
                    leg,
                    leg,
                    seat_z,
                    h,
                    1,
                ));
            }
            parts
        }
        Kind::Sofa => {
            let feet = 0.05;
            let seat = 0.42f32.min(h * 0.55);
            let arm = 0.14f32.min(hl / 4.0);
            let mut parts = vec![
                p(0.0, 0.0, hl, hd, feet, seat - 0.1, 0),
                p(0.0, -0.06, hl - arm, hd - 0.06, seat - 0.1, seat, 0),
                p(0.0, hd - 0.09, hl, 0.09, seat - 0.1, h, 0),
                p(
                    -hl + arm / 2.0,
                    0.0,
                    arm / 2.0,
                    hd,
                    seat - 0.1,
                    seat + 0.2,
                    0,
                ),
                p(
                    hl - arm / 2.0,
                    0.0,
                    arm / 2.0,
                    hd,
                    seat - 0.1,
                    seat + 0.2,
                    0,
                ),
            ];
            for (sx, sy) in [(-1.0, -1.0), (1.0, -1.0), (-1.0, 1.0), (1.0, 1.0)] {
                parts.push(p(
                    sx * (hl - 0.05),
                    sy * (hd - 0.05),
                    0.02,
                    0.02,
                    0.0,
                    feet,
                    1,
                ));
            }
            parts
        }
        Kind::Bin => vec![Part {
            shape: Shape::Cylinder {
                cx: x,
                cy: y,
                r: hl,
                z0: 0.0,
                z1: h,
            },
            material_slot: 0,
        }],
        Kind::Ball => vec![Part {
            shape: Shape::Sphere {
                cx: x,
                cy: y,
                cz: hl,
                r: hl,
            },
            material_slot: 0,
        }],
        Kind::Shelf => {
            let t = 0.02;
            let mut parts = vec![
                p(-hl + t / 2.0, 0.0, t / 2.0, hd, 0.0, h, 0),
                p(hl - t / 2.0, 0.0, t / 2.0, hd, 0.0, h, 0),
                p(0.0, hd - 0.005, hl, 0.005, 0.0, h, 0),
            ];
            let levels = ((h / 0.33).floor() as usize).max(2);
            for i in 0..=levels {
                let z = (h - t) * i as f32 / levels as f32;
                parts.push(p(0.0, 0.0, hl - t, hd, z, z + t, 0));
                // Books on all but the top board.
                if i < levels {
                    let mut s = -hl + t + 0.01;
                    while s < hl - t - 0.05 {
                        let bw = rng.range(0.015, 0.05) as f32;
                        let bh = rng
                            .range(0.15, 0.28)
                            .min(((h - t) / levels as f32 - 0.03) as f64)
                            as f32;
                        if rng.chance(0.8) {
                            parts.push(p(
                                s + bw / 2.0,
                                0.02,
                                bw / 2.0,
                                hd - 0.04,
                                z + t,
                                z + t + bh,
                                1,
                            ));
                        }
                        s += bw + 0.003;
                    }
                }
            }
            parts
        }
        Kind::OfficeChair => office_chair(size, x, y, yaw),
        Kind::Shoes => {
            // Two shoes along the object's x, each a sole-and-upper box and a lower toe box.
            let shoe_w = (hd * 0.45).min(0.055);
            let mut parts = Vec::new();
            for sy in [-1.0, 1.0] {
                let oy = sy * (hd - shoe_w);
                let toe = hl * 0.45;
                parts.push(p(
                    -hl + (hl * 2.0 - toe) / 2.0,
                    oy,
                    hl - toe / 2.0,
                    shoe_w,
                    0.0,
                    h,
                    0,
                ));
                parts.push(p(
                    hl - toe / 2.0,
                    oy,
                    toe / 2.0,
                    shoe_w * 0.9,
                    0.0,
                    h * 0.55,
                    0,
                ));
                parts.push(p(0.0, oy, hl, shoe_w, 0.0, 0.012f32.min(h), 1));
            }
            parts
        }
        Kind::Cable => cable(rng, size, x, y, yaw),
        Kind::Bottle => vec![
            Part {
                shape: Shape::Cylinder {
                    cx: x,
                    cy: y,
                    r: hl,
                    z0: 0.0,
                    z1: h * 0.72,
                },
                material_slot: 0,
            },
            Part {
                shape: Shape::Cylinder {
                    cx: x,
                    cy: y,
                    r: (hl * 0.4).max(0.01),
                    z0: h * 0.72,
                    z1: h,
                },
                material_slot: 1,
            },
        ],
        Kind::Pet => {
            // A body of two overlapping spheres and a head, resting on the floor.
            let body = (h / 2.0).min(hd);
            let (s, c) = yaw.sin_cos();
            let at = |o: f32| (x + c * o, y + s * o);
            let mut parts = Vec::new();
            for o in [-(hl - body).max(0.0) / 2.0, (hl - body).max(0.0) / 2.0] {
                let (cx, cy) = at(o);
                parts.push(Part {
                    shape: Shape::Sphere {
                        cx,
                        cy,
                        cz: body,
                        r: body,
                    },
                    material_slot: 0,
                });
            }
            let head = body * 0.55;
            let (cx, cy) = at(hl - head);
            parts.push(Part {
                shape: Shape::Sphere {
                    cx,
                    cy,
                    cz: body * 1.2,
                    r: head,
                },
                material_slot: 0,
            });
            parts
        }
    }
}

/// Spokes of an office chair's base.
pub const OFFICE_CHAIR_SPOKES: usize = 5;

/// An office chair whose base spans `size.length` (castor to castor): five spokes 4–7 cm above
/// the floor on castors (spheres of 2.5 cm radius), a gas column, a seat at 45–50 cm, a back.
fn office_chair(size: Size, x: f32, y: f32, yaw: f32) -> Vec<Part> {
    let reach = size.length / 2.0 - 0.025;
    let mut parts = Vec::new();
    for i in 0..OFFICE_CHAIR_SPOKES {
        let a = yaw + i as f32 * std::f32::consts::TAU / OFFICE_CHAIR_SPOKES as f32;
        let (s, c) = a.sin_cos();
        parts.push(Part {
            shape: Shape::Box {
                cx: x + c * reach / 2.0,
                cy: y + s * reach / 2.0,
                hx: reach / 2.0,
                hy: 0.02,
                yaw: a,
                z0: 0.04,
                z1: 0.07,
            },
            material_slot: 1,
        });
        parts.push(Part {
            shape: Shape::Sphere {
                cx: x + c * reach,
                cy: y + s * reach,
                cz: 0.025,
                r: 0.025,
            },
            material_slot: 1,
        });
    }
    let seat_z = (size.height * 0.45).clamp(0.42, 0.5);
    parts.push(Part {
        shape: Shape::Cylinder {
            cx: x,
            cy: y,
            r: 0.025,
            z0: 0.04,
            z1: seat_z - 0.06,
        },
        material_slot: 1,
    });
    let p = |ox, oy, hx, hy, z0, z1, slot| part((x, y, yaw), (ox, oy), (hx, hy), (z0, z1), slot);
    parts.push(p(0.0, 0.0, 0.24, 0.24, seat_z - 0.06, seat_z, 0));
    parts.push(p(0.0, 0.22, 0.22, 0.025, seat_z + 0.08, size.height, 0));
    parts
}

/// A cable of four straight runs through points spread along the object's `x`, each a box as
/// thick as it is high (`size.height`), wandering within `size.depth` across.
fn cable(rng: &mut Rng, size: Size, x: f32, y: f32, yaw: f32) -> Vec<Part> {
    let (hl, hd, t) = (size.length / 2.0, size.depth / 2.0, size.height);
    let runs = 4;
    let points: Vec<(f32, f32)> = (0..=runs)
        .map(|i| {
            let u = -hl + size.length * i as f32 / runs as f32;
            (u, rng.range(-hd as f64 * 0.9, hd as f64 * 0.9) as f32)
        })
        .collect();
    let (s, c) = yaw.sin_cos();
    points
        .windows(2)
        .map(|w| {
            let ((u0, v0), (u1, v1)) = (w[0], w[1]);
            let (mu, mv) = ((u0 + u1) / 2.0, (v0 + v1) / 2.0);
            let len = ((u1 - u0).powi(2) + (v1 - v0).powi(2)).sqrt();
            Part {
                shape: Shape::Box {
                    cx: x + c * mu - s * mv,
                    cy: y + s * mu + c * mv,
                    // Half a thickness longer at each end so the runs meet without a gap.
                    hx: len / 2.0 + t / 2.0,
                    hy: t / 2.0,
                    yaw: yaw + (v1 - v0).atan2(u1 - u0),
                    z0: 0.0,
                    z1: t,
                },
                material_slot: 0,
            }
        })
        .collect()
}
