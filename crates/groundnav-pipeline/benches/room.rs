//! What learning the room costs a frame, at 640x480 with the default models: the whole
//! segmentation cold, the same with a learnt prior blended in, and the learner's update
//! after a frame (sampling, agreement, the view histogram, the footprint projected into the
//! 10 waiting frames, one learnt frame).
//!
//! The frame is `GROUNDNAV_BENCH_FRAME` if set, else
//! `/work/shared/datasets/blender-dev/scenes/000/frame0.png`, else a synthetic frame.
//! Run: `cargo bench -p groundnav-pipeline --bench room`.

use groundnav_core::Deadline;
use groundnav_core::camera::{CameraMount, Intrinsics, Pose2};
use groundnav_pipeline::room::{FramePlace, RoomLearner, RoomLearning};
use groundnav_segment::room_colours::RoomColourParams;
use groundnav_segment::{ColourPrior, PipelineParams, Segmentation, Segmenter, default_models};
use image::RgbImage;
use image::imageops::FilterType;
use std::sync::OnceLock;

const DEFAULT_FRAME: &str = "/work/shared/datasets/blender-dev/scenes/000/frame0.png";

/// The benchmark frame at 640x480 (see the module docs).
fn frame() -> &'static RgbImage {
    static FRAME: OnceLock<RgbImage> = OnceLock::new();
    FRAME.get_or_init(|| {
        let path = std::env::var("GROUNDNAV_BENCH_FRAME").unwrap_or_else(|_| DEFAULT_FRAME.into());
        let resize = |i: image::DynamicImage| {
            image::imageops::resize(&i.to_rgb8(), 640, 480, FilterType::Triangle)
        };
        image::open(&path).map(resize).unwrap_or_else(|e| {
            eprintln!("bench frame {path}: {e}; a grey floor under a striped wall instead");
            RgbImage::from_fn(640, 480, |x, y| {
                let wall = [
                    (x % 256) as u8,
                    200,
                    if (x / 20) % 2 == 0 { 0 } else { 100 },
                ];
                image::Rgb(if y > 240 {
                    [120, 118, 120 + (x % 7) as u8]
                } else {
                    wall
                })
            })
        })
    })
}

fn segmenter() -> Segmenter {
    Segmenter::new(default_models().expect("models"), PipelineParams::default()).expect("segmenter")
}

fn segmentation() -> &'static Segmentation {
    static S: OnceLock<Segmentation> = OnceLock::new();
    S.get_or_init(|| segmenter().segment(frame()).expect("segment"))
}

fn place(k: usize) -> FramePlace {
    FramePlace {
        camera_pose: Pose2::new(0.02 * k as f64, 0.0, 0.0),
        car_pose: Pose2::new(0.02 * k as f64, 0.0, 0.0),
        camera: Intrinsics::raspberry_pi_640x480(),
        mount: CameraMount {
            height_m: 0.1,
            pitch_rad: 0.2,
        },
        car_radius_m: 0.1,
    }
}

/// A learner that has learnt from 20 frames (the blender frame's own agreement).
fn learnt() -> RoomLearner {
    let mut learner = RoomLearner::new(RoomLearning {
        colours: RoomColourParams {
            still_distance: 0.0,
            min_pixels: 1,
            ..RoomColourParams::default()
        },
        ..RoomLearning::on()
    });
    for k in 0..30 {
        learner.after_frame(frame(), segmentation(), Some(place(k)), None);
    }
    learner
}

fn prior() -> &'static ColourPrior {
    static P: OnceLock<ColourPrior> = OnceLock::new();
    P.get_or_init(|| {
        learnt().prior().unwrap_or_else(|| {
            ColourPrior::new(vec![0.0; groundnav_segment::room_colours::BINS], 0.5).expect("prior")
        })
    })
}

#[divan::bench]
fn segment_cold(bencher: divan::Bencher) {
    let mut seg = segmenter();
    bencher.bench_local(|| {
        seg.segment(divan::black_box(frame()))
            .map(|s| s.ground_fraction)
    });
}

#[divan::bench]
fn segment_in_room(bencher: divan::Bencher) {
    let mut seg = segmenter();
    let prior = prior();
    bencher.bench_local(|| {
        seg.segment_in_room(divan::black_box(frame()), Deadline::NEVER, Some(prior))
            .map(|s| s.ground_fraction)
    });
}

#[divan::bench]
fn learner_update(bencher: divan::Bencher) {
    let mut learner = learnt();
    let mut k = 30;
    bencher.bench_local(|| {
        k += 1;
        learner.after_frame(
            divan::black_box(frame()),
            segmentation(),
            Some(place(k)),
            None,
        )
    });
}

fn main() {
    divan::main();
}
