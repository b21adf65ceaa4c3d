//! `pose_offline REC.mcap...`: the session's pose estimate run again, open loop, over
//! recorded simulator drives (`sim drive --record` / `eval-drive --record` with
//! `--odometry commands|none`), against the recorded true pose.
//!
//! Every answered frame of a recording is given to a fresh
//! [`groundnav_nav::pose_estimate::PoseEstimator`] as the server gave it: the car's pose and
//! `pose_source` from the header, the camera pan, the image's grey levels, the recorded floor
//! mask (the recorder's shadow pipeline's), the hello's camera and mount, and after each frame
//! the recorded command's speed and steering. The path the car drove stays the recorded one
//! (open loop: a better estimate does not change it), so this measures the estimator alone.
//!
//! `sim drive --record` does not write the header's `pose_source`: `--source commands|none`
//! says what the drive's was.
//!
//! Prints, per recording and in total: the true distance driven, the estimate's final and
//! largest position error, the final error per metre, the car's own final error, and the
//! frames whose motion came from the floor. With `--steps`, also the error of every
//! frame's visual, car and fused steps against the true step (mean absolute, metres and
//! radians), split by whether the estimator trusted the visual motion. `--set NAME=VALUE`
//! (repeatable) changes one of the estimator's settings from its default (names in
//! [`set`]), to compare settings on the same recordings.

use groundnav_core::Plane;
use groundnav_depth::floor_geometry::FloorMask;
use groundnav_nav::pose_estimate::{FusionParams, MotionFrom, PoseEstimator, relative};
use groundnav_nav::{HelloLimits, SessionConfig, validate_hello};
use groundnav_plan::control::Vehicle;
use groundnav_protocol::{Pose, PoseSource};
use rayon::prelude::*;
use std::path::PathBuf;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let steps = args.iter().any(|a| a == "--steps");
    let mut params = FusionParams::default();
    let mut source = None;
    let mut files = Vec::new();
    let mut it = args.iter();
    while let Some(a) = it.next() {
        if a == "--source" {
            source = match it.next().map(String::as_str) {
                Some("commands") => Some(PoseSource::Commands),
                Some("none") => Some(PoseSource::None),
                other => {
                    eprintln!("pose_offline: --source {other:?}: expected commands or none");
                    std::process::exit(2);
                }
            };
        } else if a == "--set" {
            let kv = it.next().map(String::as_str).unwrap_or("");
            if let Err(e) = set(&mut params, kv) {
                eprintln!("pose_offline: --set {kv}: {e}");
                std::process::exit(2);
            }
        } else if !a.starts_with("--") {
            files.push(PathBuf::from(a));
        }
    }
    if files.is_empty() {
        eprintln!(
            "usage: pose_offline [--steps] [--source commands|none] [--set NAME=VALUE]... REC.mcap..."
        );
        std::process::exit(2);
    }
    let results: Vec<Result<Outcome, String>> =
        files.par_iter().map(|f| run(f, &params, source)).collect();
    let mut total = Outcome::default();
    for (f, r) in files.iter().zip(&results) {
        match r {
            Ok(o) => {
                println!("{}: {}", f.display(), o.line());
                if steps {
                    println!("  {}", o.steps_line());
                    println!("  calibration {}", o.calibration);
                }
                total.add(o);
            }
            Err(e) => println!("{}: {e}", f.display()),
        }
    }
    println!("all: {}", total.line());
    if steps {
        println!("  {}", total.steps_line());
    }
}

/// Sums of absolute step errors: position (metres) and heading (radians), and their count.
#[derive(Debug, Default, Clone, Copy)]
struct StepErrors {
    n: usize,
    pos_m: f64,
    yaw_rad: f64,
}

impl StepErrors {
    fn add(&mut self, step: &Pose, truth: &Pose) {
        self.n += 1;
        self.pos_m += (step.x_m - truth.x_m).hypot(step.y_m - truth.y_m);
        self.yaw_rad += groundnav_protocol::wrap_angle(step.yaw_rad - truth.yaw_rad).abs();
    }

    fn merge(&mut self, o: &StepErrors) {
        self.n += o.n;
        self.pos_m += o.pos_m;
        self.yaw_rad += o.yaw_rad;
    }

    fn show(&self) -> String {
        let n = self.n.max(1) as f64;
        format!(
            "{} steps {:.1} mm {:.2} deg",
            self.n,
            1000.0 * self.pos_m / n,
            (self.yaw_rad / n).to_degrees()
        )
    }
}

#[derive(Debug, Default, Clone)]
struct Outcome {
    recordings: usize,
    frames: usize,
    visual: usize,
    /// Frames after the first where the visual odometry found no motion.
    no_motion: usize,
    distance_m: f64,
    final_m: f64,
    max_m: f64,
    car_final_m: f64,
    /// The calibration learnt at the end, and its windows kept and thrown away.
    calibration: String,
    /// Visual steps the estimator trusted / did not, car steps, fused steps.
    vo_trusted: StepErrors,
    vo_refused: StepErrors,
    car: StepErrors,
    fused: StepErrors,
}

impl Outcome {
    fn add(&mut self, o: &Outcome) {
        self.recordings += o.recordings;
        self.frames += o.frames;
        self.visual += o.visual;
        self.no_motion += o.no_motion;
        self.distance_m += o.distance_m;
        self.final_m += o.final_m;
        self.max_m = self.max_m.max(o.max_m);
        self.car_final_m += o.car_final_m;
        self.vo_trusted.merge(&o.vo_trusted);
        self.vo_refused.merge(&o.vo_refused);
        self.car.merge(&o.car);
        self.fused.merge(&o.fused);
    }

    fn line(&self) -> String {
        format!(
            "{} frames ({} visual, {} without a visual motion), {:.1} m driven, final error {:.2} m ({:.1} %), largest {:.2} m, car's own final {:.2} m ({:.1} %)",
            self.frames,
            self.visual,
            self.no_motion,
            self.distance_m,
            self.final_m,
            100.0 * self.final_m / self.distance_m.max(1e-9),
            self.max_m,
            self.car_final_m,
            100.0 * self.car_final_m / self.distance_m.max(1e-9),
        )
    }

    fn steps_line(&self) -> String {
        format!(
            "visual trusted: {}; visual refused: {}; car: {}; fused: {}",
            self.vo_trusted.show(),
            self.vo_refused.show(),
            self.car.show(),
            self.fused.show()
        )
    }
}

/// Sets one named setting of `p` from `NAME=VALUE`.
fn set(p: &mut FusionParams, kv: &str) -> Result<(), String> {
    let (name, value) = kv.split_once('=').ok_or("expected NAME=VALUE")?;
    let v: f64 = value.parse().map_err(|e| format!("{value}: {e}"))?;
    match name {
        "min_inliers" => p.min_inliers = v as usize,
        "min_inlier_fraction" => p.min_inlier_fraction = v,
        "max_rms_m" => p.max_rms_m = v,
        "agree_fraction" => p.agree_fraction = v,
        "agree_m" => p.agree_m = v,
        "agree_turn_fraction" => p.agree_turn_fraction = v,
        "agree_rad" => p.agree_rad = v,
        "vo.min_gradient" => p.vo.min_gradient = v as f32,
        "vo.min_inliers" => p.vo.min_inliers = v as usize,
        "vo.min_range_m" => p.vo.min_range_m = v,
        "vo.max_range_m" => p.vo.max_range_m = v,
        "vo.grid_step_px" => p.vo.grid_step_px = v as usize,
        "window_m" => p.calibration.window_m = v,
        "min_windows" => p.calibration.min_windows = v as usize,
        "max_scale_sd" => p.calibration.max_scale_sd = v,
        "vo_floor_m" => p.noise.vo_floor_m = v,
        "vo_floor_rad" => p.noise.vo_floor_rad = v,
        "car_scale_sd" => p.noise.car_scale_sd = v,
        "car_turn_sd" => p.noise.car_turn_sd = v,
        "command_scale_sd" => p.noise.command_scale_sd = v,
        "command_turn_sd" => p.noise.command_turn_sd = v,
        "command_base_m" => p.noise.command_base_m = v,
        _ => return Err(format!("no setting {name}")),
    }
    Ok(())
}

fn run(
    path: &PathBuf,
    params: &FusionParams,
    source: Option<PoseSource>,
) -> Result<Outcome, String> {
    let rec =
        groundnav_record::read_files(std::slice::from_ref(path)).map_err(|e| e.to_string())?;
    let setup =
        validate_hello(&rec.session.hello, &HelloLimits::default()).map_err(|e| e.to_string())?;
    let v = setup.vehicle;
    let vehicle = Vehicle::Bicycle {
        wheelbase_m: v.wheelbase_m,
        max_steer_rad: v.max_steer_rad,
        step_rad: (v.max_steer_rad / 15.0).max(1e-3),
    };
    let mut est = PoseEstimator::new(*params, vehicle, SessionConfig::default().period_s);
    let mut out = Outcome {
        recordings: 1,
        ..Outcome::default()
    };
    let mut last: Option<(Pose, Pose, Pose)> = None;
    let mut prev_image: Option<Vec<u8>> = None;
    for f in &rec.frames {
        let (Some(command), Some(truth)) = (&f.command, f.true_pose) else {
            continue;
        };
        let rgb = image::load_from_memory(&f.image)
            .map_err(|e| format!("seq {}: {e}", f.header.seq))?
            .to_rgb8();
        let mask_png = f.mask_png.as_ref().ok_or("a frame without a mask")?;
        let m = image::load_from_memory(mask_png)
            .map_err(|e| format!("seq {} mask: {e}", f.header.seq))?
            .to_luma8();
        let mask = FloorMask::from_fn(m.width() as usize, m.height() as usize, |x, y| {
            m.get_pixel(x as u32, y as u32)[0] > 127
        });
        let pan = f.header.camera_pan_rad.unwrap_or(0.0);
        let Some(fix) = est.estimate(
            &f.header.pose,
            f.header.pose_source.or(source),
            pan,
            || Plane::from_rgb(&rgb),
            &mask,
            &setup.camera,
            &setup.mount,
        ) else {
            return Err("the recording's pose source is not fused".into());
        };
        let speed = if command.stop { 0.0 } else { command.speed_m_s };
        est.commanded(speed, command.steering_rad);
        out.frames += 1;
        out.visual += usize::from(fix.from == MotionFrom::Visual);
        if let Some((t0, car0, fused0)) = last {
            let true_step = relative(&t0, &truth);
            out.distance_m += true_step.x_m.hypot(true_step.y_m);
            out.car.add(&relative(&car0, &f.header.pose), &true_step);
            out.fused.add(&relative(&fused0, &fix.pose), &true_step);
            out.no_motion += usize::from(fix.vo_step.is_none());
            if let (Some(s), Some(e), Ok(_)) = (fix.vo_step, fix.vo, std::env::var("POSE_CSV")) {
                let c = relative(&car0, &f.header.pose);
                println!(
                    "csv,{},{},{},{},{},{:.5},{:.5},{:.5},{:.5},{:.5},{:.5},{:.5},{},{:.4},{:.4}",
                    path.display(),
                    f.header.seq,
                    u8::from(fix.from == MotionFrom::Visual),
                    e.inliers,
                    e.tracked,
                    e.rms_m,
                    (s.x_m - true_step.x_m).hypot(s.y_m - true_step.y_m),
                    groundnav_protocol::wrap_angle(s.yaw_rad - true_step.yaw_rad),
                    (c.x_m - true_step.x_m).hypot(c.y_m - true_step.y_m),
                    groundnav_protocol::wrap_angle(c.yaw_rad - true_step.yaw_rad),
                    true_step.x_m.hypot(true_step.y_m),
                    true_step.yaw_rad,
                    u8::from(prev_image.as_deref() == Some(&f.image[..])),
                    e.motion.forward_m,
                    e.motion.yaw_rad,
                );
            }
            if let Some(s) = fix.vo_step {
                if fix.from == MotionFrom::Visual {
                    out.vo_trusted.add(&s, &true_step);
                } else {
                    out.vo_refused.add(&s, &true_step);
                }
            }
        }
        let err = (fix.pose.x_m - truth.x_m).hypot(fix.pose.y_m - truth.y_m);
        out.max_m = out.max_m.max(err);
        out.final_m = err;
        out.car_final_m = (f.header.pose.x_m - truth.x_m).hypot(f.header.pose.y_m - truth.y_m);
        last = Some((truth, f.header.pose, fix.pose));
        prev_image = Some(f.image.clone());
    }
    let (kept, thrown) = est.calibration().window_counts();
    out.calibration = format!(
        "{:?}, windows kept {kept}, thrown away {thrown}",
        est.calibration().learnt()
    );
    Ok(out)
}
