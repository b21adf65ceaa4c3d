//! The drive's pictures: the true map with the mission's regions, the true path coloured by
//! time and the collisions marked, beside the map the server built with the odometry path.
//!
//! Both panels share one scale (1 pixel = 1 cm) and one frame (north up), so a cell of one
//! panel lies at the same place in the other.

use super::link::Record;
use super::world::World;
use groundnav_core::grid::{Cell, OccupancyGrid};
use groundnav_plan::render::{draw_line, fill_rect};
use groundnav_protocol::Rect;
use groundnav_sim::truth::MAP_MARGIN_M;
use image::{Rgb, RgbImage};
use std::collections::BTreeMap;

/// Metres per pixel of the pictures.
pub const PX_M: f64 = 0.01;
/// Gap between the two panels, pixels.
const GAP: u32 = 12;

/// Colour of a region by name: `s` blue, `g1` orange, `g2` green, `g3` purple.
pub fn region_colour(name: &str) -> Rgb<u8> {
    match name {
        "s" => Rgb([40, 110, 230]),
        "g1" => Rgb([240, 140, 20]),
        "g2" => Rgb([30, 170, 60]),
        "g3" => Rgb([160, 60, 200]),
        _ => Rgb([120, 120, 120]),
    }
}

/// Time colour: dark blue at the start through teal to yellow at the end (`t` in 0..=1).
pub fn time_colour(t: f64) -> Rgb<u8> {
    let t = t.clamp(0.0, 1.0);
    let stops = [
        [40.0, 20.0, 110.0],
        [20.0, 150.0, 150.0],
        [250.0, 220.0, 30.0],
    ];
    let (a, b, f) = if t < 0.5 {
        (stops[0], stops[1], t * 2.0)
    } else {
        (stops[1], stops[2], (t - 0.5) * 2.0)
    };
    let mix = |i: usize| (a[i] + (b[i] - a[i]) * f) as u8;
    Rgb([mix(0), mix(1), mix(2)])
}

/// Pixel geometry of one panel.
#[derive(Debug, Clone, Copy)]
struct Frame {
    min_x: f64,
    max_y: f64,
    w: u32,
    h: u32,
}

impl Frame {
    fn of(world: &World) -> Self {
        let e = world.sim.room.extent;
        let m = MAP_MARGIN_M as f64;
        let w = ((e[0] as f64 + 2.0 * m) / PX_M).round() as u32;
        let h = ((e[1] as f64 + 2.0 * m) / PX_M).round() as u32;
        Frame {
            min_x: -m,
            max_y: e[1] as f64 + m,
            w,
            h,
        }
    }
    fn room(&self, u: u32, v: u32) -> (f64, f64) {
        (
            self.min_x + (u as f64 + 0.5) * PX_M,
            self.max_y - (v as f64 + 0.5) * PX_M,
        )
    }
    fn px(&self, x: f64, y: f64) -> (f64, f64) {
        ((x - self.min_x) / PX_M, (self.max_y - y) / PX_M)
    }
}

/// The true map alone (free light, obstacles dark), 1 px = 1 cm.
pub fn true_map(world: &World) -> RgbImage {
    let f = Frame::of(world);
    RgbImage::from_fn(f.w, f.h, |u, v| {
        let (x, y) = f.room(u, v);
        match world.cell_of(x, y) {
            Some((c, r)) if world.is_free_cell(c, r) => Rgb([245, 245, 240]),
            _ => Rgb([45, 45, 50]),
        }
    })
}

/// The server's map alone (free light, occupied dark, unknown grey) over the true map's
/// frame, 1 px = 1 cm.
pub fn built_map(world: &World, built: &OccupancyGrid) -> RgbImage {
    let f = Frame::of(world);
    RgbImage::from_fn(f.w, f.h, |u, v| {
        let (x, y) = f.room(u, v);
        match built.cell_at(x, y).and_then(|(c, r)| built.get(c, r)) {
            Some(Cell::Free) => Rgb([245, 245, 240]),
            Some(Cell::Occupied) => Rgb([45, 45, 50]),
            _ => Rgb([160, 160, 165]),
        }
    })
}

fn draw_regions(img: &mut RgbImage, f: &Frame, x0: u32, regions: &BTreeMap<String, Rect>) {
    for (name, r) in regions {
        let c = region_colour(name);
        let (a, b) = (f.px(r.min_x_m, r.max_y_m), f.px(r.max_x_m, r.min_y_m));
        let (ax, ay, bx, by) = (a.0 + x0 as f64, a.1, b.0 + x0 as f64, b.1);
        // A light fill, then a solid outline.
        for v in ay.max(0.0) as u32..(by as u32).min(img.height()) {
            for u in ax.max(0.0) as u32..(bx as u32).min(img.width()) {
                let p = img.get_pixel_mut(u, v);
                for k in 0..3 {
                    p.0[k] = ((p.0[k] as u16 * 2 + c.0[k] as u16) / 3) as u8;
                }
            }
        }
        for (p, q) in [
            ((ax, ay), (bx, ay)),
            ((bx, ay), (bx, by)),
            ((bx, by), (ax, by)),
            ((ax, by), (ax, ay)),
        ] {
            draw_line(img, p, q, 3, c);
        }
    }
}

fn draw_path(img: &mut RgbImage, f: &Frame, x0: u32, points: &[(f64, f64)]) {
    let n = points.len().max(2) - 1;
    for (i, w) in points.windows(2).enumerate() {
        let (a, b) = (f.px(w[0].0, w[0].1), f.px(w[1].0, w[1].1));
        draw_line(
            img,
            (a.0 + x0 as f64, a.1),
            (b.0 + x0 as f64, b.1),
            3,
            time_colour(i as f64 / n as f64),
        );
    }
}

fn draw_cross(img: &mut RgbImage, at: (f64, f64), c: Rgb<u8>) {
    let s = 7.0;
    draw_line(img, (at.0 - s, at.1 - s), (at.0 + s, at.1 + s), 3, c);
    draw_line(img, (at.0 - s, at.1 + s), (at.0 + s, at.1 - s), 3, c);
}

/// The drive picture: left the true map, regions, the true path (time-coloured: dark blue
/// first, yellow last), collisions as red crosses and the start as a white disc; right the
/// server's map (grey = never seen) with the regions and the odometry path.
pub fn drive_picture(
    world: &World,
    record: &Record,
    regions: &BTreeMap<String, Rect>,
    built: Option<&OccupancyGrid>,
) -> RgbImage {
    let f = Frame::of(world);
    let left = true_map(world);
    let right = match built {
        Some(b) => built_map(world, b),
        None => RgbImage::from_pixel(f.w, f.h, Rgb([160, 160, 165])),
    };
    let mut img = RgbImage::from_pixel(f.w * 2 + GAP, f.h, Rgb([255, 255, 255]));
    image::imageops::replace(&mut img, &left, 0, 0);
    image::imageops::replace(&mut img, &right, (f.w + GAP) as i64, 0);
    draw_regions(&mut img, &f, 0, regions);
    draw_regions(&mut img, &f, f.w + GAP, regions);
    let truth: Vec<(f64, f64)> = record.path.iter().map(|p| (p.x_m, p.y_m)).collect();
    let mut truth_all = Vec::with_capacity(truth.len() + 1);
    if let Some(s) = record.steps.first() {
        truth_all.push((s.truth[0], s.truth[1]));
    }
    truth_all.extend(truth);
    draw_path(&mut img, &f, 0, &truth_all);
    let odo: Vec<(f64, f64)> = record
        .steps
        .iter()
        .map(|s| (s.odometry[0], s.odometry[1]))
        .collect();
    draw_path(&mut img, &f, f.w + GAP, &odo);
    if let Some(s) = record.steps.first() {
        for x0 in [0, f.w + GAP] {
            let (u, v) = f.px(s.truth[0], s.truth[1]);
            fill_rect(
                &mut img,
                (u + x0 as f64) as i64 - 4,
                v as i64 - 4,
                9,
                9,
                Rgb([255, 255, 255]),
            );
            let heading = (
                s.truth[0] + 0.15 * s.truth[2].cos(),
                s.truth[1] + 0.15 * s.truth[2].sin(),
            );
            let (hu, hv) = f.px(heading.0, heading.1);
            draw_line(
                &mut img,
                (u + x0 as f64, v),
                (hu + x0 as f64, hv),
                3,
                Rgb([255, 255, 255]),
            );
        }
    }
    for c in &record.collisions {
        draw_cross(&mut img, f.px(c.x_m, c.y_m), Rgb([230, 20, 20]));
    }
    img
}
