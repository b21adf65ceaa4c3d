//! `groundnav eval --drive-frames DIR [--picture FILE]`: does the room teach the session, on
//! a simulated drive? DIR holds the frames `sim drive --keep-frames` kept (`frame-NNNN.jpg`,
//! the true floor `floor-NNNN.png` and `place-NNNN.json`, where the frame was taken). The
//! frames are streamed in order through a room learner (`groundnav_pipeline::room`, with the
//! footprints of the car's later true poses and the cues' agreement); each is segmented warm
//! (with what was learnt from the frames before it) and cold, and both are scored against the
//! true floor. `--picture` draws the frame where learning changed the IoU most: the cold mask
//! left, the warm one right (green agreed floor, red false floor, blue missed floor).

use anyhow::{Context, bail};
use groundnav_core::Deadline;
use groundnav_core::camera::{CameraMount, Intrinsics, Pose2};
use groundnav_core::image_io::{DecodeLimits, read_file};
use groundnav_segment::sheet::comparison_overlay;
use groundnav_segment::{Segmenter, free_space_rows, score_masks};
use groundnav_server::room::{FramePlace, RoomLearner, RoomLearning};
use image::RgbImage;
use serde::Deserialize;
use std::path::Path;
use std::process::ExitCode;

/// `place-NNNN.json`.
#[derive(Deserialize)]
struct Place {
    car: CarPose,
    camera_pose: Pose2,
    mount: CameraMount,
    intrinsics: Intrinsics,
    car_radius_m: f64,
}

#[derive(Deserialize)]
struct CarPose {
    x_m: f64,
    y_m: f64,
    yaw_rad: f64,
}

/// The frame whose IoU learning changed most: the change, the frame, both masks, the truth.
struct Changed {
    gain: f64,
    rgb: RgbImage,
    cold: Vec<bool>,
    warm: Vec<bool>,
    truth: Vec<bool>,
}

/// Frames counted as "after the session learnt": from this frame on.
const WARMED_FROM: usize = 40;

fn mean(v: &[f64]) -> f64 {
    if v.is_empty() {
        0.0
    } else {
        v.iter().sum::<f64>() / v.len() as f64
    }
}

/// Runs `groundnav eval --drive-frames DIR`.
pub fn run(
    dir: &Path,
    seg: &mut Segmenter,
    learning: RoomLearning,
    picture: Option<&Path>,
    json: bool,
) -> anyhow::Result<ExitCode> {
    let limits = DecodeLimits::default();
    let mut learner = RoomLearner::new(learning);
    let (mut cold_iou, mut warm_iou) = (Vec::new(), Vec::new());
    let mut best: Option<Changed> = None;
    for n in 0.. {
        let frame = dir.join(format!("frame-{n:04}.jpg"));
        if !frame.exists() {
            break;
        }
        let rgb = read_file(&frame, &limits)
            .with_context(|| format!("reading {}", frame.display()))?
            .to_rgb8();
        let floor = read_file(&dir.join(format!("floor-{n:04}.png")), &limits)
            .with_context(|| format!("reading floor-{n:04}.png"))?
            .to_luma8();
        let text = std::fs::read_to_string(dir.join(format!("place-{n:04}.json")))
            .with_context(|| format!("reading place-{n:04}.json"))?;
        let place: Place =
            serde_json::from_str(&text).with_context(|| format!("place-{n:04}.json"))?;
        let (w, h) = (rgb.width() as usize, rgb.height() as usize);
        if floor.dimensions() != rgb.dimensions() {
            bail!("floor-{n:04}.png is not the size of its frame");
        }
        let truth: Vec<bool> = floor.as_raw().iter().map(|&v| v > 127).collect();
        let prior = learner.prior();
        let cold = seg.segment(&rgb)?;
        let warm = seg.segment_in_room(&rgb, Deadline::NEVER, prior.as_ref())?;
        let c = score_masks(&cold.mask, &truth, w, h, 2).iou;
        let wi = score_masks(&warm.mask, &truth, w, h, 2).iou;
        cold_iou.push(c);
        warm_iou.push(wi);
        if picture.is_some() && best.as_ref().is_none_or(|b| (wi - c).abs() > b.gain.abs()) {
            best = Some(Changed {
                gain: wi - c,
                rgb: rgb.clone(),
                cold: cold.mask.clone(),
                warm: warm.mask.clone(),
                truth,
            });
        }
        let camera = if (place.intrinsics.width, place.intrinsics.height) == (w as u32, h as u32) {
            place.intrinsics
        } else {
            place.intrinsics.scaled_to(w as u32, h as u32)
        };
        let at = FramePlace {
            camera_pose: place.camera_pose,
            car_pose: Pose2::new(place.car.x_m, place.car.y_m, place.car.yaw_rad),
            camera,
            mount: place.mount,
            car_radius_m: place.car_radius_m,
        };
        learner.after_frame(&rgb, &warm, Some(at), None);
    }
    if cold_iou.is_empty() {
        bail!(
            "{} has no frame-0000.jpg (see `sim drive --keep-frames`)",
            dir.display()
        );
    }
    let late = |v: &[f64]| mean(v.get(WARMED_FROM..).unwrap_or(&[]));
    let summary = serde_json::json!({
        "frames": cold_iou.len(),
        "cold_mean_iou": mean(&cold_iou),
        "warm_mean_iou": mean(&warm_iou),
        "warmed_from": WARMED_FROM,
        "cold_mean_iou_late": late(&cold_iou),
        "warm_mean_iou_late": late(&warm_iou),
        "learnt_frames": learner.colours().learnt_frames(),
        "resets": learner.colours().resets(),
    });
    if json {
        println!("{}", serde_json::to_string_pretty(&summary)?);
    } else {
        println!(
            "{} frames: mean IoU {:.3} cold -> {:.3} warm; from frame {WARMED_FROM}: {:.3} -> {:.3}; {} frames learnt from, {} resets",
            cold_iou.len(),
            mean(&cold_iou),
            mean(&warm_iou),
            late(&cold_iou),
            late(&warm_iou),
            learner.colours().learnt_frames(),
            learner.colours().resets()
        );
    }
    if let (
        Some(path),
        Some(Changed {
            rgb,
            cold,
            warm,
            truth,
            ..
        }),
    ) = (picture, best)
    {
        let (w, h) = (rgb.width() as usize, rgb.height() as usize);
        let none = vec![false; truth.len()];
        let rows = free_space_rows(&truth, w, h);
        let left = comparison_overlay(
            &rgb,
            &cold,
            &truth,
            &none,
            &free_space_rows(&cold, w, h),
            &rows,
        );
        let right = comparison_overlay(
            &rgb,
            &warm,
            &truth,
            &none,
            &free_space_rows(&warm, w, h),
            &rows,
        );
        let mut both = RgbImage::new(2 * w as u32 + 8, h as u32);
        image::imageops::replace(&mut both, &left, 0, 0);
        image::imageops::replace(&mut both, &right, w as i64 + 8, 0);
        both.save(path)
            .with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(ExitCode::SUCCESS)
}
