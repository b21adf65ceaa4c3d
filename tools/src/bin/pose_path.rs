//! `pose_path LOG RECORDS OUT.png`: the server's pose estimates of a streamed Donkey Car tub
//! next to the tub's steering record.
//!
//! LOG is the `groundnav-car --actuator log:FILE` log of a run with `--source tub:DIR` (its
//! `pose_estimate` lines, each with the `captured_ms` it answers); RECORDS is the tub's
//! `records.jsonl` (`_timestamp_ms`, `steering`). The picture: on the left the estimated path
//! (x right, y up, equal scales, 0.5 m grid; a dot per frame, red where the recorded steering
//! turns right, blue left, grey straight); on the right, over the frames, the recorded
//! steering (black) and the estimated yaw rate (green), each scaled to its largest magnitude,
//! right turns down (Donkey steering is positive right; yaw is positive left, so the yaw
//! rate is drawn negated). Prints the correlation of steering and negated yaw rate, and how
//! many estimates came from the floor (`quality > 0`).

use image::{Rgb, RgbImage};
use std::collections::HashMap;

const W: u32 = 1200;
const H: u32 = 600;

fn main() {
    if let Err(e) = run() {
        eprintln!("pose_path: {e}");
        std::process::exit(1);
    }
}

fn lines(path: &str) -> Result<Vec<serde_json::Value>, String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{path}: {e}"))?;
    text.lines()
        .filter(|l| !l.trim().is_empty())
        .map(|l| serde_json::from_str(l).map_err(|e| format!("{path}: {e}")))
        .collect()
}

/// One estimate: the pose, its quality and the recorded steering of its frame.
struct Point {
    x: f64,
    y: f64,
    yaw: f64,
    quality: f64,
    steering: f64,
}

fn run() -> Result<(), String> {
    let args: Vec<String> = std::env::args().collect();
    let [_, log, records, out] = &args[..] else {
        return Err("usage: pose_path LOG RECORDS OUT.png".into());
    };
    let steering: HashMap<u64, f64> = lines(records)?
        .iter()
        .filter_map(|r| Some((r["_timestamp_ms"].as_u64()?, r["steering"].as_f64()?)))
        .collect();
    let points: Vec<Point> = lines(log)?
        .iter()
        .filter(|l| l["event"] == "pose_estimate")
        .filter_map(|l| {
            let s = *steering.get(&l["captured_ms"].as_u64()?)?;
            Some(Point {
                x: l["pose"]["x_m"].as_f64()?,
                y: l["pose"]["y_m"].as_f64()?,
                yaw: l["pose"]["yaw_rad"].as_f64()?,
                quality: l["quality"].as_f64().unwrap_or(0.0),
                steering: s,
            })
        })
        .collect();
    if points.len() < 3 {
        return Err(format!(
            "{log}: fewer than 3 pose estimates matched to records"
        ));
    }
    let mut img = RgbImage::from_pixel(W, H, Rgb([255, 255, 255]));
    draw_path(&mut img, &points);
    let (corr, n) = draw_series(&mut img, &points);
    img.save(out).map_err(|e| format!("{out}: {e}"))?;
    let visual = points.iter().filter(|p| p.quality > 0.0).count();
    let length: f64 = points
        .windows(2)
        .map(|w| (w[1].x - w[0].x).hypot(w[1].y - w[0].y))
        .sum();
    println!(
        "{} estimates ({visual} from the floor), path {length:.2} m; correlation of steering \
         and -yaw rate over {n} steps: {corr:.3}; wrote {out}",
        points.len()
    );
    Ok(())
}

fn dot(img: &mut RgbImage, x: i64, y: i64, r: i64, c: Rgb<u8>) {
    for dy in -r..=r {
        for dx in -r..=r {
            let (px, py) = (x + dx, y + dy);
            if dx * dx + dy * dy <= r * r && px >= 0 && py >= 0 && px < W as i64 && py < H as i64 {
                img.put_pixel(px as u32, py as u32, c);
            }
        }
    }
}

fn line(img: &mut RgbImage, a: (f64, f64), b: (f64, f64), c: Rgb<u8>) {
    let n = ((b.0 - a.0).abs().max((b.1 - a.1).abs()).ceil() as usize).max(1);
    for i in 0..=n {
        let t = i as f64 / n as f64;
        dot(
            img,
            (a.0 + (b.0 - a.0) * t).round() as i64,
            (a.1 + (b.1 - a.1) * t).round() as i64,
            0,
            c,
        );
    }
}

fn steering_colour(s: f64) -> Rgb<u8> {
    if s > 0.1 {
        Rgb([220, 40, 40])
    } else if s < -0.1 {
        Rgb([40, 80, 220])
    } else {
        Rgb([150, 150, 150])
    }
}

/// The left half: the path, fitted with equal scales and a 0.5 m grid.
fn draw_path(img: &mut RgbImage, points: &[Point]) {
    let (x0, x1) = points
        .iter()
        .fold((f64::MAX, f64::MIN), |(a, b), p| (a.min(p.x), b.max(p.x)));
    let (y0, y1) = points
        .iter()
        .fold((f64::MAX, f64::MIN), |(a, b), p| (a.min(p.y), b.max(p.y)));
    let side = (W / 2 - 40) as f64;
    let scale = side / (x1 - x0).max(y1 - y0).max(0.5);
    let to_px = |x: f64, y: f64| (20.0 + (x - x0) * scale, H as f64 - 20.0 - (y - y0) * scale);
    let grey = Rgb([225, 225, 225]);
    let mut g = (x0 / 0.5).floor() * 0.5;
    while g <= x1 + 0.5 {
        line(img, to_px(g, y0 - 0.5), to_px(g, y1 + 0.5), grey);
        g += 0.5;
    }
    let mut g = (y0 / 0.5).floor() * 0.5;
    while g <= y1 + 0.5 {
        line(img, to_px(x0 - 0.5, g), to_px(x1 + 0.5, g), grey);
        g += 0.5;
    }
    for w in points.windows(2) {
        line(
            img,
            to_px(w[0].x, w[0].y),
            to_px(w[1].x, w[1].y),
            Rgb([0, 0, 0]),
        );
    }
    for p in points {
        let (u, v) = to_px(p.x, p.y);
        dot(img, u as i64, v as i64, 2, steering_colour(p.steering));
    }
    let (u, v) = to_px(points[0].x, points[0].y);
    dot(img, u as i64, v as i64, 6, Rgb([0, 160, 0]));
}

/// The right half: steering and negated yaw rate over the frames; their correlation.
fn draw_series(img: &mut RgbImage, points: &[Point]) -> (f64, usize) {
    let rate: Vec<f64> = points
        .windows(2)
        .map(|w| {
            let d = (w[1].yaw - w[0].yaw + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU)
                - std::f64::consts::PI;
            -d
        })
        .collect();
    let steer: Vec<f64> = points[1..].iter().map(|p| p.steering).collect();
    let max_abs = |v: &[f64]| v.iter().fold(1e-9f64, |m, x| m.max(x.abs()));
    let (ms, mr) = (max_abs(&steer), max_abs(&rate));
    let left = (W / 2 + 20) as f64;
    let width = (W / 2 - 40) as f64;
    let mid = H as f64 / 2.0;
    let amp = H as f64 / 2.0 - 30.0;
    line(img, (left, mid), (left + width, mid), Rgb([200, 200, 200]));
    let n = steer.len();
    let to_px = |i: usize, v: f64| (left + width * i as f64 / n.max(2) as f64, mid + v * amp);
    for i in 1..n {
        line(
            img,
            to_px(i - 1, steer[i - 1] / ms),
            to_px(i, steer[i] / ms),
            Rgb([0, 0, 0]),
        );
        line(
            img,
            to_px(i - 1, rate[i - 1] / mr),
            to_px(i, rate[i] / mr),
            Rgb([0, 170, 60]),
        );
    }
    (correlation(&steer, &rate), n)
}

fn correlation(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len() as f64;
    let (ma, mb) = (a.iter().sum::<f64>() / n, b.iter().sum::<f64>() / n);
    let (mut sab, mut saa, mut sbb) = (0.0, 0.0, 0.0);
    for (x, y) in a.iter().zip(b) {
        sab += (x - ma) * (y - mb);
        saa += (x - ma) * (x - ma);
        sbb += (y - mb) * (y - mb);
    }
    sab / (saa * sbb).sqrt().max(1e-12)
}
