//! What the plane cue adds to the segmentation, with and without it on the same frames.
//!
//! ```sh
//! # Simulator pairs: rooms SEED..=SEED_END, FRAMES views each that see something standing on
//! # the floor, the car stepping 6 cm ahead and turning 2.3° (a 0.25 s frame at 0.25 m/s).
//! cargo run --release -p groundnav-pipeline --example plane_cue_eval -- sim 1001 1010 4
//! # Real frames: the LabelMe files of LABELLED whose names carry a frame number of the
//! # Donkey Car sequence SEQUENCE (`...-seq-N_...`), each against the frame GAP before it.
//! cargo run --release -p groundnav-pipeline --example plane_cue_eval -- donkey SEQUENCE LABELLED 1
//! # A picture: the frame, the plane cue, the mask without and with it, of room SEED's first
//! # view (as the sim mode picks it), at half size.
//! cargo run --release -p groundnav-pipeline --example plane_cue_eval -- picture 1001 OUT.png
//! # Speed: one 640x480 simulator pair, the frame with and without the cue, REPEAT times each
//! # (interleaved), known and estimated motion.
//! cargo run --release -p groundnav-pipeline --example plane_cue_eval -- speed 20
//! ```
//!
//! Prints one line per frame and the means (IoU; on labelled frames also the free-row miss).
//! Simulator frames use the drive harness's camera (Raspberry Pi, 62°, 640x480, 10 cm high,
//! pitched 10° down) and the true motion, and also the motion estimated from the near floor.
//! Real frames assume the camera the odometry experiment assumed (no calibration comes with
//! them): 320x240, fx = fy = 160 (90° across, no distortion), 0.15 m high, pitched 0.35 rad.

use groundnav_core::camera::{CameraMount, CameraPose, Intrinsics, Pose2};
use groundnav_core::image_io::{DecodeLimits, read_file};
use groundnav_core::{Deadline, Plane};
use groundnav_depth::pictures::plane_cue_picture;
use groundnav_depth::visual_odometry::PlanarMotion;
use groundnav_pipeline::plane::{PlaneInput, plane_evidence};
use groundnav_segment::{
    FloorEvidence, PipelineParams, Segmenter, default_models, free_row_miss, labelme,
    score_masks_ignoring,
};
use groundnav_sim::{RenderParams, Simulator};
use image::RgbImage;
use std::path::Path;
use std::time::Instant;

const SIM_MOUNT: CameraMount = CameraMount::SIMULATED_CAR;

const STEP: PlanarMotion = PlanarMotion {
    forward_m: 0.062,
    left_m: 0.0012,
    yaw_rad: 0.04,
};

fn main() -> Result<(), String> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let num = |i: usize, what: &str| -> Result<u64, String> {
        args.get(i)
            .ok_or(format!("missing {what}"))?
            .parse()
            .map_err(|e| format!("{what}: {e}"))
    };
    match args.first().map(String::as_str) {
        Some("sim") => sim(num(1, "SEED")?, num(2, "SEED_END")?, num(3, "FRAMES")? as usize),
        Some("donkey") => donkey(
            Path::new(args.get(1).ok_or("missing SEQUENCE")?),
            Path::new(args.get(2).ok_or("missing LABELLED")?),
            num(3, "GAP")? as usize,
        ),
        Some("speed") => speed(num(1, "REPEAT")? as usize),
        Some("picture") => picture(num(1, "SEED")?, Path::new(args.get(2).ok_or("missing OUT")?)),
        _ => Err("usage: plane_cue_eval sim SEED SEED_END FRAMES | donkey SEQUENCE LABELLED GAP | speed REPEAT".into()),
    }
}

/// The default segmenter; the environment's `PLANE_FUSION_WEIGHT` and `PLANE_UNARY_GAIN`
/// (when set) replace the evidence's β and γ, to try other weights.
fn segmenter() -> Result<Segmenter, String> {
    let models = default_models().map_err(|e| e.to_string())?;
    let mut params = PipelineParams::default();
    let env = |name: &str| std::env::var(name).ok().and_then(|v| v.parse::<f32>().ok());
    if let Some(b) = env("PLANE_FUSION_WEIGHT") {
        params.evidence.fusion_weight = b;
    }
    if let Some(g) = env("PLANE_UNARY_GAIN") {
        params.evidence.unary_gain = g;
    }
    Segmenter::new(models, params).map_err(|e| e.to_string())
}

/// The final mask of `frame`, with `evidence` when given.
fn mask(
    s: &mut Segmenter,
    frame: &RgbImage,
    evidence: Option<&FloorEvidence>,
) -> Result<Vec<bool>, String> {
    s.segment_with_evidence(frame, evidence, Deadline::NEVER)
        .map(|seg| seg.mask)
        .map_err(|e| e.to_string())
}

/// A pair of the simulator: the first frame, the second after [`STEP`], the second's floor.
fn render_pair(sim: &Simulator, start: Pose2, k: &Intrinsics) -> (RgbImage, RgbImage, Vec<bool>) {
    let cam = CameraPose {
        pose: start,
        mount: SIM_MOUNT,
    };
    let step = [STEP.forward_m, STEP.left_m, STEP.yaw_rad];
    let (first, second) = sim.render_step(&cam, step, k, &RenderParams::default());
    let floor = second.floor.as_raw().iter().map(|&v| v > 127).collect();
    (first.rgb, second.rgb, floor)
}

/// Views of room `seed` that see something standing on the floor: of a grid of poses, those
/// where between 30 % and 85 % of the pixels below the horizon are floor.
fn views(sim: &Simulator, k: &Intrinsics, count: usize) -> Vec<Pose2> {
    let e = sim.room.extent;
    let horizon = SIM_MOUNT.horizon_v(k).max(0.0) as usize;
    let mut out = Vec::new();
    for i in 0..64 {
        let (fx, fy) = (
            0.2 + 0.6 * ((i * 5) % 8) as f64 / 7.0,
            0.2 + 0.6 * ((i * 3) % 8) as f64 / 7.0,
        );
        let pose = Pose2::new(e[0] as f64 * fx, e[1] as f64 * fy, i as f64 * 0.9);
        let f = sim.render(
            &CameraPose {
                pose,
                mount: SIM_MOUNT,
            },
            &k.scaled_to(160, 120),
            &RenderParams::default(),
        );
        let below: Vec<u8> = f
            .floor
            .rows()
            .skip(horizon / 4 + 1)
            .flatten()
            .map(|p| p.0[0])
            .collect();
        let share = below.iter().filter(|&&v| v > 127).count() as f64 / below.len().max(1) as f64;
        if (0.30..=0.85).contains(&share) {
            out.push(pose);
            if out.len() == count {
                break;
            }
        }
    }
    out
}

fn sim(first: u64, last: u64, frames: usize) -> Result<(), String> {
    let k = Intrinsics::raspberry_pi_640x480();
    let mut s = segmenter()?;
    let mut rows: Vec<[f64; 3]> = Vec::new();
    for seed in first..=last {
        let sim = Simulator::new(seed);
        for pose in views(&sim, &k, frames) {
            let (a, b, truth) = render_pair(&sim, pose, &k);
            let (pa, pb) = (Plane::from_rgb(&a), Plane::from_rgb(&b));
            let iou = |m: &[bool]| score_masks_ignoring(m, &truth, None, 640, 480, 2).iou;
            let without = iou(&mask(&mut s, &b, None)?);
            let mut with = [0.0; 2];
            for (j, motion) in [Some(STEP), None].into_iter().enumerate() {
                let input = PlaneInput {
                    previous: &pa,
                    current: &pb,
                    camera: &k,
                    mount: &SIM_MOUNT,
                    motion,
                    previous_floor: None,
                };
                with[j] = match plane_evidence(&input) {
                    Ok(p) => iou(&mask(&mut s, &b, Some(&p.evidence))?),
                    Err(e) => {
                        eprintln!("seed {seed} {pose:?}: {e}; scored without the cue");
                        without
                    }
                };
            }
            println!(
                "seed {seed} pose ({:.2}, {:.2}, {:.2}): IoU without {without:.3}, with (true motion) {:.3}, with (estimated) {:.3}",
                pose.x, pose.y, pose.yaw, with[0], with[1]
            );
            rows.push([without, with[0], with[1]]);
        }
    }
    let n = rows.len().max(1) as f64;
    let mean = |j: usize| rows.iter().map(|r| r[j]).sum::<f64>() / n;
    println!(
        "{} frames: mean IoU without {:.4}, with (true motion) {:.4}, with (estimated motion) {:.4}",
        rows.len(),
        mean(0),
        mean(1),
        mean(2)
    );
    Ok(())
}

fn donkey(sequence: &Path, labelled: &Path, gap: usize) -> Result<(), String> {
    let k = Intrinsics {
        fx: 160.0,
        fy: 160.0,
        cx: 159.5,
        cy: 119.5,
        ..Intrinsics::from_hfov(320, 240, 1.0)
    };
    let mount = CameraMount {
        height_m: 0.15,
        pitch_rad: 0.35,
    };
    let limits = DecodeLimits::default();
    let mut s = segmenter()?;
    let files = labelme::json_files(labelled).map_err(|e| e.to_string())?;
    let mut rows: Vec<[f64; 4]> = Vec::new();
    for json in files {
        let name = json
            .file_name()
            .map(|n| n.to_string_lossy().to_string())
            .unwrap_or_default();
        let Some(n) = name
            .split("-seq-")
            .nth(1)
            .and_then(|r| r.split('_').next())
            .and_then(|n| n.parse::<usize>().ok())
        else {
            continue;
        };
        if n < gap {
            continue;
        }
        let img = labelme::load(&json, &limits).map_err(|e| e.to_string())?;
        let prev_path = sequence
            .join("images")
            .join(format!("{}_cam_image_array_.jpg", n - gap));
        let prev = read_file(&prev_path, &limits)
            .map_err(|e| format!("{}: {e}", prev_path.display()))?
            .to_rgb8();
        let (w, h) = img.frame.dimensions();
        let truth: Vec<bool> = img.floor.as_raw().iter().map(|&v| v > 127).collect();
        let ignore: Vec<bool> = img.ignore.as_raw().iter().map(|&v| v > 127).collect();
        let score = |m: &[bool]| {
            let iou = score_masks_ignoring(m, &truth, Some(&ignore), w as usize, h as usize, 2).iou;
            (
                iou,
                free_row_miss(m, &truth, &ignore, w as usize, h as usize),
            )
        };
        let without = score(&mask(&mut s, &img.frame, None)?);
        let (pa, pb) = (Plane::from_rgb(&prev), Plane::from_rgb(&img.frame));
        let input = PlaneInput {
            previous: &pa,
            current: &pb,
            camera: &k,
            mount: &mount,
            motion: None,
            previous_floor: None,
        };
        let (with, note) = match plane_evidence(&input) {
            Ok(p) => (
                score(&mask(&mut s, &img.frame, Some(&p.evidence))?),
                format!(
                    "motion ({:.3} m, {:.3} m, {:.3} rad), coverage {:.3}",
                    p.motion.forward_m,
                    p.motion.left_m,
                    p.motion.yaw_rad,
                    p.cue.coverage()
                ),
            ),
            Err(e) => (without, format!("no cue: {e}")),
        };
        println!(
            "frame {n} (previous {}): IoU {:.3} -> {:.3}, free-row miss {:.3} -> {:.3}; {note}",
            n - gap,
            without.0,
            with.0,
            without.1,
            with.1
        );
        rows.push([without.0, with.0, without.1, with.1]);
    }
    let c = rows.len().max(1) as f64;
    let mean = |j: usize| rows.iter().map(|r| r[j]).sum::<f64>() / c;
    println!(
        "{} frames: mean IoU {:.4} -> {:.4}, free-row miss {:.4} -> {:.4}",
        rows.len(),
        mean(0),
        mean(1),
        mean(2),
        mean(3)
    );
    Ok(())
}

fn speed(repeat: usize) -> Result<(), String> {
    let k = Intrinsics::raspberry_pi_640x480();
    let sim = Simulator::new(1001);
    let pose = views(&sim, &k, 1).first().copied().ok_or("no view")?;
    let (a, b, _) = render_pair(&sim, pose, &k);
    let (pa, pb) = (Plane::from_rgb(&a), Plane::from_rgb(&b));
    let mut s = segmenter()?;
    let (mut plain, mut known, mut estimated) = (Vec::new(), Vec::new(), Vec::new());
    let mut cue_alone = Vec::new();
    let input = |motion| PlaneInput {
        previous: &pa,
        current: &pb,
        camera: &k,
        mount: &SIM_MOUNT,
        motion,
        previous_floor: None,
    };
    for _ in 0..repeat {
        let t = Instant::now();
        plane_evidence(&input(Some(STEP))).map_err(|e| e.to_string())?;
        cue_alone.push(t.elapsed().as_secs_f64() * 1e3);
        let t = Instant::now();
        mask(&mut s, &b, None)?;
        plain.push(t.elapsed().as_secs_f64() * 1e3);
        for (motion, out) in [(Some(STEP), &mut known), (None, &mut estimated)] {
            let t = Instant::now();
            let p = plane_evidence(&input(motion)).map_err(|e| e.to_string())?;
            mask(&mut s, &b, Some(&p.evidence))?;
            out.push(t.elapsed().as_secs_f64() * 1e3);
        }
    }
    let median = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let (p, kn, es) = (
        median(&mut plain),
        median(&mut known),
        median(&mut estimated),
    );
    let alone = median(&mut cue_alone);
    println!(
        "640x480, {repeat} runs each, medians: frame {p:.1} ms; with the cue (known motion) {kn:.1} ms = {:.3}x; (estimated motion) {es:.1} ms = {:.3}x; the cue alone (known motion) {alone:.1} ms = {:.3}x",
        kn / p,
        es / p,
        alone / p
    );
    Ok(())
}

fn picture(seed: u64, out: &Path) -> Result<(), String> {
    let k = Intrinsics::raspberry_pi_640x480();
    let sim = Simulator::new(seed);
    let pose = views(&sim, &k, 1).first().copied().ok_or("no view")?;
    let (a, b, truth) = render_pair(&sim, pose, &k);
    let (pa, pb) = (Plane::from_rgb(&a), Plane::from_rgb(&b));
    let input = PlaneInput {
        previous: &pa,
        current: &pb,
        camera: &k,
        mount: &SIM_MOUNT,
        motion: Some(STEP),
        previous_floor: None,
    };
    let p = plane_evidence(&input).map_err(|e| e.to_string())?;
    let mut s = segmenter()?;
    let without = mask(&mut s, &b, None)?;
    let with = mask(&mut s, &b, Some(&p.evidence))?;
    let iou = |m: &[bool]| score_masks_ignoring(m, &truth, None, 640, 480, 2).iou;
    println!(
        "seed {seed}: IoU without {:.3}, with {:.3}",
        iou(&without),
        iou(&with)
    );
    let half = |img: &RgbImage| {
        image::imageops::resize(img, 320, 240, image::imageops::FilterType::Triangle)
    };
    // Mask pictures: floor green, and where it disagrees with the truth red (called floor) or
    // blue (missed floor).
    let mask_picture = |m: &[bool]| {
        RgbImage::from_fn(640, 480, |x, y| {
            let i = (y * 640 + x) as usize;
            image::Rgb(match (m[i], truth[i]) {
                (true, true) => [40, 170, 60],
                (true, false) => [230, 40, 40],
                (false, true) => [40, 80, 230],
                (false, false) => [30, 30, 30],
            })
        })
    };
    let panels = [
        half(&b),
        plane_cue_picture(&p.cue),
        half(&mask_picture(&without)),
        half(&mask_picture(&with)),
    ];
    let mut sheet = RgbImage::new(4 * 320 + 3 * 4, 240);
    for (i, panel) in panels.iter().enumerate() {
        image::imageops::replace(&mut sheet, panel, (i * 324) as i64, 0);
    }
    sheet.save(out).map_err(|e| e.to_string())
}
