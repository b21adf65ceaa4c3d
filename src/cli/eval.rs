//! `groundnav eval --dataset DIR [--models FILE] [--json]`: per-scene and mean IoU, precision,
//! recall, boundary F-score (2 px) and median time per stage, with the ablations (each cue
//! alone, the generic mask, after each cut). With `--labelme DIR` instead: real frames against
//! LabelMe polygons (see `eval_labelme`); with `--labelme DIR --sequence SEQ`: the labelled
//! frames of a recorded sequence, cold and after the session learnt the room (`eval_sequence`).

use super::segment::PipelineArgs;
use anyhow::Context;
use clap::Args;
use groundnav_core::dataset::Dataset;
use groundnav_segment::{FrameEval, Segmenter, StageTimings, evaluate_frame};
use std::path::PathBuf;
use std::process::ExitCode;

/// Arguments of `groundnav eval`.
#[derive(Debug, Args)]
pub struct EvalArgs {
    /// DATASET.md folder with frame0.png and floor0.png per scene.
    #[arg(
        long,
        required_unless_present_any = ["labelme", "drive_frames"],
        conflicts_with_all = ["labelme", "drive_frames"]
    )]
    pub dataset: Option<PathBuf>,
    /// The frames `sim drive --keep-frames` kept (frame, true floor and place per frame):
    /// each segmented cold and after the frames before it were streamed through a room
    /// learner, both scored against the true floor (see `eval_drive_frames`).
    #[arg(long, conflicts_with = "labelme")]
    pub drive_frames: Option<PathBuf>,
    /// With `--drive-frames`: draw the frame where learning changed the IoU most, cold mask
    /// left and learnt right, to this PNG.
    #[arg(long, requires = "drive_frames")]
    pub picture: Option<PathBuf>,
    /// Folder of LabelMe JSON files (`floor` shapes paint floor, later shapes cut it out,
    /// `ignore` shapes are left out of every score): IoU, boundary F and free-row miss per
    /// image and their means.
    #[arg(long)]
    pub labelme: Option<PathBuf>,
    /// With `--labelme`: write `labelme-summary.json`, `labelme-per-image.csv` and the contact
    /// sheet of the worst frames (`labelme-worst.png`, `labelme-worst.csv`) here.
    #[arg(long, requires = "labelme")]
    pub out: Option<PathBuf>,
    /// With `--labelme`: the recorded sequence (a folder with `records.jsonl`) the labelled
    /// frames come from; each is segmented cold and after its session's earlier frames were
    /// streamed through a room learner, and both are scored (see `eval_sequence`).
    #[arg(long, requires = "labelme")]
    pub sequence: Option<PathBuf>,
    /// With `--sequence` or `--drive-frames`: the room learner's rate (weight of one learnt
    /// frame).
    #[arg(long, default_value_t = 0.1)]
    pub room_rate: f32,
    /// With `--sequence` or `--drive-frames`: the largest weight of the learnt colours in the
    /// cut's unary.
    #[arg(long, default_value_t = 0.5)]
    pub room_blend: f32,
    /// With `--sequence` or `--drive-frames`: the learnt evidence (weight x log ratio) at
    /// which the learnt colours overrule the cut's seed.
    #[arg(long, default_value_t = groundnav_segment::room_colours::SEED_EVIDENCE)]
    pub room_seed_evidence: f32,
    /// With `--labelme --out`: how many of the worst frames (lowest IoU) the sheet shows.
    #[arg(long, default_value_t = 12)]
    pub worst: usize,
    /// Model file written by `groundnav train` (default: the embedded models).
    #[arg(long)]
    pub models: Option<PathBuf>,
    /// Pipeline options.
    #[command(flatten)]
    pub pipeline: PipelineArgs,
    /// Print the summary as JSON (with a `mean_iou` field).
    #[arg(long)]
    pub json: bool,
}

/// The median of `values` (the upper middle one for an even count; 0 when empty).
fn median(mut values: Vec<f64>) -> f64 {
    values.sort_by(f64::total_cmp);
    values.get(values.len() / 2).copied().unwrap_or(0.0)
}

/// One stage's time in a frame's timings, milliseconds.
type StageTime = fn(&StageTimings) -> f64;

/// The per-stage medians over `timings`, milliseconds, in pipeline order: each stage's median
/// on its own (so they need not add up to the median total). `gmm` and `cut` sum each frame's
/// rounds.
fn stage_medians(timings: &[StageTimings]) -> Vec<(&'static str, f64)> {
    let stages: [(&str, StageTime); 12] = [
        ("resize", |t| t.resize_ms),
        ("slic", |t| t.slic_ms),
        ("features", |t| t.features_ms),
        ("svm_kde", |t| t.svm_kde_ms),
        ("geometry", |t| t.geometry_ms),
        ("canny", |t| t.canny_ms),
        ("geometry_after_canny", |t| t.geometry_ms - t.canny_ms),
        ("fusion", |t| t.fusion_ms),
        ("gmm", |t| t.gmm_ms.iter().sum()),
        ("cut", |t| t.cut_ms.iter().sum()),
        ("output", |t| t.output_ms),
        ("total", |t| t.total_ms),
    ];
    stages
        .iter()
        .map(|&(name, f)| (name, median(timings.iter().map(f).collect())))
        .collect()
}

fn mean(v: impl Iterator<Item = f64>) -> f64 {
    let (s, n) = v.fold((0.0, 0usize), |(s, n), x| (s + x, n + 1));
    if n == 0 { 0.0 } else { s / n as f64 }
}

/// Runs `groundnav eval`.
pub fn run(args: EvalArgs) -> anyhow::Result<ExitCode> {
    let models = super::segment::load_models(args.models.as_deref())?;
    let mut seg = Segmenter::new(models, args.pipeline.params()?)?;
    anyhow::ensure!(
        (0.0..=1.0).contains(&args.room_rate) && (0.0..=1.0).contains(&args.room_blend),
        "--room-rate and --room-blend must be in 0..=1"
    );
    anyhow::ensure!(
        args.room_seed_evidence.is_finite() && args.room_seed_evidence > 0.0,
        "--room-seed-evidence must be a positive number"
    );
    let mut learning = groundnav_server::RoomLearning::on();
    learning.colours.rate = args.room_rate;
    learning.colours.blend = args.room_blend;
    learning.colours.seed_evidence = args.room_seed_evidence;
    if let (Some(dir), Some(sequence)) = (&args.labelme, &args.sequence) {
        return super::eval_sequence::run(dir, sequence, &mut seg, learning, args.json);
    }
    if let Some(dir) = &args.drive_frames {
        let picture = args.picture.as_deref();
        return super::eval_drive_frames::run(dir, &mut seg, learning, picture, args.json);
    }
    if let Some(dir) = &args.labelme {
        let output = super::eval_labelme::LabelmeOutput {
            out: args.out.as_deref(),
            worst: args.worst,
            json: args.json,
        };
        return super::eval_labelme::run(dir, &mut seg, &output);
    }
    let fusion = seg.fusion();
    let Some(dataset) = &args.dataset else {
        anyhow::bail!("give --dataset DIR or --labelme DIR");
    };
    let ds = Dataset::open(dataset).with_context(|| format!("opening {}", dataset.display()))?;
    let mut rows: Vec<(String, FrameEval)> = Vec::new();
    let mut timings: Vec<StageTimings> = Vec::new();
    for scene in ds.scenes() {
        let frame = scene.frame0()?;
        let floor = scene.floor0()?;
        let (e, segmentation) = evaluate_frame(&mut seg, &frame, &floor)
            .with_context(|| format!("scene {}", scene.name()))?;
        if !args.json {
            println!(
                "{}: IoU {:.4} P {:.4} R {:.4} BF {:.4} | Wa {:.3} Wb {:.3} Wc {:.3} generic {:.3} cuts {:?} | {:.1} ms",
                scene.name(),
                e.final_mask.iou,
                e.final_mask.precision,
                e.final_mask.recall,
                e.final_mask.boundary_f,
                e.wa_only.iou,
                e.wb_only.iou,
                e.wc_only.iou,
                e.generic.iou,
                e.cuts
                    .iter()
                    .map(|c| (c.iou * 1000.0).round() / 1000.0)
                    .collect::<Vec<_>>(),
                e.total_ms
            );
        }
        rows.push((scene.name().to_string(), e));
        timings.push(segmentation.timings);
    }
    let median_ms = median(rows.iter().map(|(_, e)| e.total_ms).collect());
    let stages = stage_medians(&timings);
    let stage_map: serde_json::Map<String, serde_json::Value> = stages
        .iter()
        .map(|&(k, v)| (k.to_string(), v.into()))
        .collect();
    let m = |f: &dyn Fn(&FrameEval) -> f64| mean(rows.iter().map(|(_, e)| f(e)));
    let cut = |i: usize| m(&|e: &FrameEval| e.cuts.get(i).map_or(0.0, |c| c.iou));
    let summary = serde_json::json!({
        "dataset": dataset.display().to_string(),
        "scenes": rows.len(),
        "mean_iou": m(&|e| e.final_mask.iou),
        "mean_precision": m(&|e| e.final_mask.precision),
        "mean_recall": m(&|e| e.final_mask.recall),
        "mean_boundary_f": m(&|e| e.final_mask.boundary_f),
        "median_total_ms": median_ms,
        "median_stage_ms": stage_map,
        "fusion": fusion,
        "ablation_mean_iou": {
            "wa_only": m(&|e| e.wa_only.iou),
            "wb_only": m(&|e| e.wb_only.iou),
            "wc_only": m(&|e| e.wc_only.iou),
            "generic": m(&|e| e.generic.iou),
            "after_cut_1": cut(0),
            "after_cut_2": cut(1),
        },
        "per_scene": rows.iter().map(|(n, e)| serde_json::json!({"scene": n, "scores": e})).collect::<Vec<_>>(),
    });
    if args.json {
        println!("{}", serde_json::to_string_pretty(&summary)?);
    } else {
        println!(
            "mean IoU {:.4} (precision {:.4}, recall {:.4}, boundary F {:.4}) over {} scenes; median {:.1} ms",
            summary["mean_iou"].as_f64().unwrap_or(0.0),
            summary["mean_precision"].as_f64().unwrap_or(0.0),
            summary["mean_recall"].as_f64().unwrap_or(0.0),
            summary["mean_boundary_f"].as_f64().unwrap_or(0.0),
            rows.len(),
            median_ms
        );
        let stage_line: Vec<String> = stages.iter().map(|(k, v)| format!("{k} {v:.1}")).collect();
        println!("median per stage (ms): {}", stage_line.join(", "));
        println!("ablations (mean IoU): {}", summary["ablation_mean_iou"]);
        println!(
            "fusion: {:.2} Wa + {:.2} Wb + {:.2} Wc > {:.2}",
            fusion.a, fusion.b, fusion.c, fusion.threshold
        );
    }
    Ok(ExitCode::SUCCESS)
}
