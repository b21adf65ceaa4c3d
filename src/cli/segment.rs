//! `groundnav segment IMAGE... [--models FILE] [--out DIR] [--overlay] [--cues] [--json]
//! [--previous FILE [--motion DX,DY,DYAW] [--camera-height M] [--camera-pitch-deg DEG]
//! [--hfov-deg DEG] [--distortion MODEL:K..]]`: floor masks of images (any size, JPEG or PNG)
//! with per-stage timings; with `--previous`, the plane cue of each image against the frame
//! before it is fused too.

use anyhow::{Context, bail};
use clap::Args;
use groundnav_core::Deadline;
use groundnav_core::Plane;
use groundnav_core::camera::{CameraMount, Intrinsics};
use groundnav_core::image_io::{DecodeLimits, read_file};
use groundnav_core::lens::Distortion;
use groundnav_depth::pictures::plane_cue_picture;
use groundnav_depth::visual_odometry::PlanarMotion;
use groundnav_pipeline::plane::{PlaneInput, PlaneOutcome, plane_evidence};
use groundnav_segment::{
    FusionSource, Models, PipelineParams, Segmenter, ThresholdRule, UnaryModel, cue_picture,
    draw_line, tint_mask,
};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// Arguments of `groundnav segment`.
#[derive(Debug, Args)]
pub struct SegmentArgs {
    /// Input images (JPEG or PNG, any size).
    #[arg(required = true)]
    pub images: Vec<PathBuf>,
    /// Model file written by `groundnav train` (default: the models embedded in the binary).
    #[arg(long)]
    pub models: Option<PathBuf>,
    /// Output folder: `<stem>.png` masks (255 = floor) at the input size.
    #[arg(long, default_value = ".")]
    pub out: PathBuf,
    /// Also write `<stem>-overlay.png`: floor tinted green, free-space boundary in yellow.
    #[arg(long)]
    pub overlay: bool,
    /// Also write `<stem>-cues.png` at the working size: Wa, Wb, Wc and the fused score on
    /// the top row (black 0, white 1), the generic mask, the first and the final cut (white =
    /// floor) and the frame below, to see which stage misread a frame.
    #[arg(long)]
    pub cues: bool,
    /// Pipeline options.
    #[command(flatten)]
    pub pipeline: PipelineArgs,
    /// Print one JSON line per image (timings, ground fraction, boundary) on stdout.
    #[arg(long)]
    pub json: bool,
    /// The plane cue (two frames, the floor's homography between them).
    #[command(flatten)]
    pub plane: PlaneArgs,
}

/// The plane cue's options of `groundnav segment`.
#[derive(Debug, Args)]
pub struct PlaneArgs {
    /// The frame before the first IMAGE (the same size): each IMAGE is segmented with the
    /// plane cue against the frame before it (this one, then the IMAGE before it), and with
    /// `--cues` a `<stem>-plane.png` is written (green follows the floor's homography, red
    /// breaks it, black unknown).
    #[arg(long)]
    pub previous: Option<PathBuf>,
    /// The car's motion from one frame to the next, `DX,DY,DYAW`: metres ahead, metres to
    /// the left, radians turned left, in the car's frame at the earlier frame. Default: found
    /// from the near floor (the floor visual odometry's robust fit).
    #[arg(long, requires = "previous", value_parser = parse_motion, allow_hyphen_values = true)]
    pub motion: Option<PlanarMotion>,
    /// Height of the camera's optical centre above the floor, metres (default 0.10).
    #[arg(long, default_value_t = 0.10)]
    pub camera_height: f64,
    /// Downward pitch of the camera, degrees (default 10).
    #[arg(long, default_value_t = 10.0)]
    pub camera_pitch_deg: f64,
    /// Horizontal field of view of the camera, degrees (default 62: the Raspberry Pi camera;
    /// square pixels, principal point at the centre).
    #[arg(long, default_value_t = 62.0)]
    pub hfov_deg: f64,
    /// Lens distortion, `radial_tangential:k1,k2,p1,p2[,k3]` or `fisheye:k1,k2,k3,k4`
    /// (default none).
    #[arg(long, value_parser = crate::cli::depth::parse_distortion)]
    pub distortion: Option<Distortion>,
}

/// `--motion`'s value: three finite numbers.
fn parse_motion(text: &str) -> Result<PlanarMotion, String> {
    let v: Vec<f64> = text
        .split(',')
        .map(|s| s.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|e| format!("{text:?} is not DX,DY,DYAW (metres, metres, radians): {e}"))?;
    match v[..] {
        [dx, dy, dyaw] if v.iter().all(|x| x.is_finite()) => Ok(PlanarMotion {
            forward_m: dx,
            left_m: dy,
            yaw_rad: dyaw,
        }),
        _ => Err(format!(
            "{text:?} is not DX,DY,DYAW: three finite numbers (metres, metres, radians)"
        )),
    }
}

impl PlaneArgs {
    /// The camera and its mount these flags describe, for frames of `width` x `height`.
    fn camera(&self, width: u32, height: u32) -> anyhow::Result<(Intrinsics, CameraMount)> {
        if !(self.camera_height.is_finite() && self.camera_height > 0.0) {
            bail!(
                "--camera-height must be a positive number of metres, not {}",
                self.camera_height
            );
        }
        if !(self.camera_pitch_deg.is_finite() && self.camera_pitch_deg.abs() < 80.0) {
            bail!(
                "--camera-pitch-deg must be within -80..80 degrees, not {}",
                self.camera_pitch_deg
            );
        }
        if !(self.hfov_deg.is_finite() && self.hfov_deg > 1.0 && self.hfov_deg < 179.0) {
            bail!(
                "--hfov-deg must be within 1..179 degrees, not {}",
                self.hfov_deg
            );
        }
        let mut k = Intrinsics::from_hfov(width, height, self.hfov_deg.to_radians());
        if let Some(d) = self.distortion {
            k = k.with_distortion(d);
        }
        k.validate()
            .map_err(|e| anyhow::anyhow!("the camera does not fit the frames: {e}"))?;
        let mount = CameraMount {
            height_m: self.camera_height,
            pitch_rad: self.camera_pitch_deg.to_radians(),
        };
        Ok((k, mount))
    }
}

/// The pipeline options shared by `segment` and `eval`.
#[derive(Debug, Args)]
pub struct PipelineArgs {
    /// Use the original's floor-only unary term instead of the likelihood ratio.
    #[arg(long)]
    pub faithful_unary: bool,
    /// Choose the smoothness scale k per image.
    #[arg(long)]
    pub adaptive_k: bool,
    /// Fusion weights of the generic mask: `learned` (chosen at training time by
    /// cross-validation and stored in the model file; the fixed ones if it has none) or
    /// `fixed` (the report's 0.37 / 0.29 / 0.34 > 0.5).
    #[arg(long, value_enum, default_value_t = FusionArg::Learned)]
    pub fusion: FusionArg,
    /// Smoothness scale k of the cut's pairwise term (default: the pipeline's, 800).
    #[arg(long)]
    pub cut_k: Option<f64>,
    /// Set the generic mask's threshold per frame by Otsu's rule on the fused scores, within
    /// `--threshold-max-shift` of the fusion's threshold.
    #[arg(long)]
    pub adaptive_threshold: bool,
    /// With `--adaptive-threshold`: the largest shift from the fusion's threshold (0 to 1).
    #[arg(long, default_value_t = 0.15, requires = "adaptive_threshold")]
    pub threshold_max_shift: f32,
}

impl PipelineArgs {
    /// The pipeline parameters these flags select (the defaults otherwise).
    pub fn params(&self) -> anyhow::Result<PipelineParams> {
        let mut params = PipelineParams::default();
        if self.faithful_unary {
            params.cut.unary = UnaryModel::GroundOnly;
        }
        params.cut.adaptive_k = self.adaptive_k;
        params.fusion_source = self.fusion.into();
        if let Some(k) = self.cut_k {
            if !(k.is_finite() && k > 0.0) {
                bail!("--cut-k must be a positive number, not {k}");
            }
            params.cut.k = k;
        }
        if self.adaptive_threshold {
            let max_shift = self.threshold_max_shift;
            if !(max_shift.is_finite() && (0.0..=1.0).contains(&max_shift)) {
                bail!("--threshold-max-shift must be between 0 and 1, not {max_shift}");
            }
            params.threshold_rule = ThresholdRule::Otsu { max_shift };
        }
        Ok(params)
    }
}

/// `--fusion`: where the generic mask's fusion weights come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum FusionArg {
    /// Learned at training time (stored in the model file).
    Learned,
    /// The report's fixed 0.37 / 0.29 / 0.34 > 0.5.
    Fixed,
}

impl From<FusionArg> for FusionSource {
    fn from(f: FusionArg) -> Self {
        match f {
            FusionArg::Learned => FusionSource::Learned,
            FusionArg::Fixed => FusionSource::Fixed,
        }
    }
}

/// Reads a model file with a readable error, or the embedded default models.
pub fn load_models(path: Option<&Path>) -> anyhow::Result<Models> {
    match path {
        Some(path) => {
            Models::load(path).with_context(|| format!("loading models from {}", path.display()))
        }
        None => {
            groundnav_segment::default_models().context("the embedded default models are invalid")
        }
    }
}

/// Runs `groundnav segment`.
pub fn run(args: SegmentArgs) -> anyhow::Result<ExitCode> {
    let models = load_models(args.models.as_deref())?;
    let mut segmenter = Segmenter::new(models, args.pipeline.params()?)?;
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    let limits = DecodeLimits::default();
    let mut previous: Option<Plane> = match &args.plane.previous {
        Some(p) => Some(Plane::from_rgb(
            &read_file(p, &limits)
                .with_context(|| format!("reading {}", p.display()))?
                .to_rgb8(),
        )),
        None => None,
    };
    for path in &args.images {
        let img = read_file(path, &limits)
            .with_context(|| format!("reading {}", path.display()))?
            .to_rgb8();
        let grey = previous.as_ref().map(|_| Plane::from_rgb(&img));
        let plane = match (&previous, &grey) {
            (Some(prev), Some(cur)) => Some(plane_for(&args.plane, prev, cur, path)?),
            _ => None,
        };
        let seg = segmenter
            .segment_with_evidence(&img, plane.as_ref().map(|p| &p.evidence), Deadline::NEVER)
            .with_context(|| format!("segmenting {}", path.display()))?;
        if grey.is_some() {
            previous = grey;
        }
        let Some(stem) = path.file_stem().map(|s| s.to_string_lossy().to_string()) else {
            bail!("{} has no file name", path.display());
        };
        let mask = image::GrayImage::from_raw(
            seg.width,
            seg.height,
            seg.mask.iter().map(|&m| if m { 255 } else { 0 }).collect(),
        )
        .context("mask buffer")?;
        let mask_path = args.out.join(format!("{stem}.png"));
        mask.save(&mask_path)
            .with_context(|| format!("writing {}", mask_path.display()))?;
        if args.overlay {
            let mut o = img.clone();
            tint_mask(&mut o, &seg.mask, [0, 220, 0], 0.45);
            for (x, &y) in seg.free_space_rows.iter().enumerate() {
                let (x, y) = (x as f64, y as f64);
                draw_line(&mut o, [x, y], [x, y + 1.0], [255, 230, 0]);
            }
            let p = args.out.join(format!("{stem}-overlay.png"));
            o.save(&p)
                .with_context(|| format!("writing {}", p.display()))?;
        }
        if args.cues {
            let p = args.out.join(format!("{stem}-cues.png"));
            cue_picture(&seg, &img)
                .context("the cue picture")?
                .save(&p)
                .with_context(|| format!("writing {}", p.display()))?;
            if let Some(plane) = &plane {
                let p = args.out.join(format!("{stem}-plane.png"));
                plane_cue_picture(&plane.cue)
                    .save(&p)
                    .with_context(|| format!("writing {}", p.display()))?;
            }
        }
        let plane_json = plane.as_ref().map(|p| {
            serde_json::json!({
                "motion": [p.motion.forward_m, p.motion.left_m, p.motion.yaw_rad],
                "estimated": p.estimate.is_some(),
                "coverage": p.cue.coverage(),
                "ms": p.ms,
            })
        });
        let t = &seg.timings;
        if args.json {
            let line = serde_json::json!({
                "image": path.display().to_string(),
                "mask": mask_path.display().to_string(),
                "ground_fraction": seg.ground_fraction,
                "free_space_rows": seg.free_space_rows,
                "timings_ms": t,
                "rounds": seg.rounds,
                "plane_cue": plane_json,
            });
            println!("{line}");
        } else {
            println!(
                "{}: floor {:.1} %, {:.1} ms (slic {:.1}, features {:.1}, svm+kde {:.1}, geometry {:.1} of which canny {:.1}, gmm {:.1}, cuts {:.1})",
                path.display(),
                100.0 * seg.ground_fraction,
                t.total_ms,
                t.slic_ms,
                t.features_ms,
                t.svm_kde_ms,
                t.geometry_ms,
                t.canny_ms,
                t.gmm_ms.iter().sum::<f64>(),
                t.cut_ms.iter().sum::<f64>()
            );
        }
    }
    Ok(ExitCode::SUCCESS)
}

/// The plane cue of `current` against `previous` with the flags' camera and motion.
fn plane_for(
    args: &PlaneArgs,
    previous: &Plane,
    current: &Plane,
    path: &Path,
) -> anyhow::Result<PlaneOutcome> {
    if (previous.width(), previous.height()) != (current.width(), current.height()) {
        bail!(
            "{} is {}x{}, the frame before it {}x{}: the plane cue needs frames of one size",
            path.display(),
            current.width(),
            current.height(),
            previous.width(),
            previous.height()
        );
    }
    let (k, mount) = args.camera(current.width() as u32, current.height() as u32)?;
    plane_evidence(&PlaneInput {
        previous,
        current,
        camera: &k,
        mount: &mount,
        motion: args.motion,
        previous_floor: None,
    })
    .with_context(|| format!("the plane cue of {}", path.display()))
}
