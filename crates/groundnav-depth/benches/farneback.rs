//! Farneback flow at 640x480 with OpenCV's default parameters (budget: 40 ms on 2 cores).

use groundnav_core::Plane;
use groundnav_depth::flow::{FarnebackParams, OPTFLOW_FARNEBACK_GAUSSIAN, farneback};

fn main() {
    divan::main();
}

/// A smooth random texture, and the same texture moved by (3.3, -1.7) pixels.
fn pair() -> (Plane, Plane) {
    let tex = |x: f32, y: f32| {
        let mut v = 0.0;
        for (i, (fx, fy, p)) in [
            (0.05, 0.031, 0.3),
            (0.013, 0.07, 1.1),
            (0.11, 0.09, 2.0),
            (0.21, 0.17, 0.7),
        ]
        .iter()
        .enumerate()
        {
            v += (x * fx + y * fy + p).sin() * (40.0 / (i as f32 + 1.0));
        }
        128.0 + v
    };
    let a = Plane::from_fn(640, 480, |x, y| tex(x as f32, y as f32));
    let b = Plane::from_fn(640, 480, |x, y| tex(x as f32 - 3.3, y as f32 + 1.7));
    (a, b)
}

#[divan::bench(sample_count = 20)]
fn farneback_640x480_default(bencher: divan::Bencher) {
    let (a, b) = pair();
    let p = FarnebackParams::default();
    bencher
        .bench(|| farneback(divan::black_box(&a), divan::black_box(&b), &p).expect("valid input"));
}

#[divan::bench(sample_count = 10)]
fn farneback_640x480_gaussian_window(bencher: divan::Bencher) {
    let (a, b) = pair();
    let p = FarnebackParams::default().with_flag(OPTFLOW_FARNEBACK_GAUSSIAN, true);
    bencher
        .bench(|| farneback(divan::black_box(&a), divan::black_box(&b), &p).expect("valid input"));
}
