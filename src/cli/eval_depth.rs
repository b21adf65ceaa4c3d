//! `groundnav eval-depth --dataset DIR [--prior segment|mask|flat|none] [--json]`.

use anyhow::Context;
use clap::{Args, ValueEnum};
use groundnav_core::dataset::Dataset;
use groundnav_depth::eval::{DepthSums, PriorMode, evaluate_scene_with_prior_mask};
use groundnav_depth::floor_geometry::FloorMask;
use groundnav_depth::pair::{PairParams, PriorCheck};
use groundnav_segment::{PipelineParams, Segmenter};
use std::path::PathBuf;
use std::process::ExitCode;

/// The prior Farneback starts from.
#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum PriorArg {
    /// Zero flow (plain Farneback).
    None,
    /// The flat floor below the horizon, 3 m above it (no mask).
    Flat,
    /// Floor and vertical walls from the scene's floor0.png (the true mask: depth given a
    /// perfect segmentation).
    Mask,
    /// Floor and vertical walls from the floor segmentation of frame0 (the default models,
    /// or `--models`): what the running system does.
    Segment,
}

/// Arguments of `groundnav eval-depth`.
#[derive(Debug, Args)]
pub struct EvalDepthArgs {
    /// A DATASET.md folder whose scenes have frame0, frame1, depth0, floor0 and meta.json.
    #[arg(long)]
    pub dataset: PathBuf,
    /// The prior flow.
    #[arg(long, value_enum, default_value = "mask")]
    pub prior: PriorArg,
    /// Also mark pixels invalid whose warped photometric residual (7x7 mean) exceeds 10 grey
    /// levels (off by default: docs/experiments/depth.md has what it does on each set).
    #[arg(long)]
    pub photometric_check: bool,
    /// Keep the pixels whose flow the prior decides rather than the frames. By default the
    /// forward flow is found again from a prior with the walls a fifth nearer; pixels whose two
    /// flows stay apart (each at its own prior) are invalid unless they stand within 0.175 of
    /// the image width of a column whose floor boundary the measured pixels confirm (docs/experiments/depth.md
    /// has what it does on each set).
    #[arg(long)]
    pub no_prior_check: bool,
    /// Segmentation model file for `--prior segment` (default: the models embedded in the
    /// binary).
    #[arg(long)]
    pub models: Option<PathBuf>,
    /// Print the metrics as JSON.
    #[arg(long)]
    pub json: bool,
}

/// Runs `groundnav eval-depth`.
pub fn run(args: EvalDepthArgs) -> anyhow::Result<ExitCode> {
    if args.models.is_some() && !matches!(args.prior, PriorArg::Segment) {
        anyhow::bail!("--models is for --prior segment");
    }
    let ds = Dataset::open(&args.dataset)
        .with_context(|| format!("opening dataset {}", args.dataset.display()))?;
    let prior = match args.prior {
        PriorArg::None => PriorMode::None,
        PriorArg::Flat => PriorMode::FlatFloor,
        PriorArg::Mask | PriorArg::Segment => PriorMode::FloorMask,
    };
    let mut segmenter = match args.prior {
        PriorArg::Segment => Some(Segmenter::new(
            super::segment::load_models(args.models.as_deref())?,
            PipelineParams::default(),
        )?),
        _ => None,
    };
    let mut opts = PairParams::default();
    opts.triangulation.photometric_check = args.photometric_check;
    opts.prior_check = (!args.no_prior_check).then(PriorCheck::default);
    let mut total = DepthSums::default();
    let mut scenes = Vec::new();
    for scene in ds.scenes() {
        let predicted = match segmenter.as_mut() {
            Some(seg) => {
                let out = seg
                    .segment(&scene.frame0()?)
                    .with_context(|| format!("segmenting scene {}", scene.name()))?;
                let w = out.width as usize;
                Some(FloorMask::from_fn(w, out.height as usize, |x, y| {
                    out.mask[y * w + x]
                }))
            }
            None => None,
        };
        let (eval, _, _) = evaluate_scene_with_prior_mask(scene, &opts, prior, predicted.as_ref())?;
        total.add(&eval.metrics.sums);
        if !args.json {
            let m = &eval.metrics;
            println!(
                "scene {}: abs_rel {:.3}, rmse {:.3} m, delta1 {:.3}, coverage {:.3}, EPE {:.2} px, boundary columns valid {:.2}, flat-floor within 5% {:.2}",
                eval.scene,
                m.abs_rel,
                m.rmse_m,
                m.delta1,
                m.coverage,
                m.epe_px,
                m.boundary_valid_fraction,
                m.flat_floor_within_5pct
            );
        }
        scenes.push(eval);
    }
    let all = total.metrics();
    if args.json {
        println!(
            "{}",
            serde_json::to_string_pretty(
                &serde_json::json!({ "prior": format!("{prior:?}"), "all": all, "scenes": scenes })
            )?
        );
    } else {
        println!(
            "all {} scenes (pooled, truth within 4 m): abs_rel {:.3}, rmse {:.3} m, delta1 {:.3}, coverage {:.3}, EPE {:.2} px, boundary columns valid {:.2} (agree {:.2}), flat-floor within 5% at 1-3 m {:.3}",
            scenes.len(),
            all.abs_rel,
            all.rmse_m,
            all.delta1,
            all.coverage,
            all.epe_px,
            all.boundary_valid_fraction,
            all.boundary_agree_fraction,
            all.flat_floor_within_5pct
        );
    }
    Ok(ExitCode::SUCCESS)
}
