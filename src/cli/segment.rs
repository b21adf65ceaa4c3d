//! `groundnav segment IMAGE... [--models FILE] [--out DIR] [--overlay] [--cues] [--json]`: floor masks
//! of images (any size, JPEG or PNG) with per-stage timings.

use anyhow::{Context, bail};
use clap::Args;
use groundnav_core::image_io::{DecodeLimits, read_file};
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
    for path in &args.images {
        let img = read_file(path, &limits)
            .with_context(|| format!("reading {}", path.display()))?
            .to_rgb8();
        let seg = segmenter
            .segment(&img)
            .with_context(|| format!("segmenting {}", path.display()))?;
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
        }
        let t = &seg.timings;
        if args.json {
            let line = serde_json::json!({
                "image": path.display().to_string(),
                "mask": mask_path.display().to_string(),
                "ground_fraction": seg.ground_fraction,
                "free_space_rows": seg.free_space_rows,
                "timings_ms": t,
                "rounds": seg.rounds,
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
