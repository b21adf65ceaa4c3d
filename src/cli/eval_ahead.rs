//! `groundnav eval-ahead --dataset DIR --out DIR`: the free-space score of every image of
//! `DIR/free/` and `DIR/blocked/` (JPEG or PNG), how well it separates blocked from free (AUC,
//! accuracy at the library's threshold), a threshold chosen on one half of the frames and
//! scored on the other, a CSV per image, a JSON summary and a contact sheet of the frames
//! called most wrongly.

use super::eval_labelme::file_name;
use super::segment::{PipelineArgs, load_models};
use super::sheets::{Ranked, write_csv, write_sheet};
use anyhow::{Context, bail};
use clap::Args;
use groundnav_core::image_io::{DecodeLimits, read_file};
use groundnav_segment::sheet::ahead_overlay;
use groundnav_segment::{
    BLOCKED_SCORE_THRESHOLD, Segmenter, accuracy_at, auc, best_threshold, free_space_score,
};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// Arguments of `groundnav eval-ahead`.
#[derive(Debug, Args)]
pub struct EvalAheadArgs {
    /// Folder with `free/` and `blocked/` image folders.
    #[arg(long)]
    pub dataset: PathBuf,
    /// Output folder: `ahead-per-image.csv`, `ahead-summary.json`, `ahead-worst.png` and
    /// `ahead-worst.csv`.
    #[arg(long)]
    pub out: PathBuf,
    /// Model file written by `groundnav train` (default: the embedded models).
    #[arg(long)]
    pub models: Option<PathBuf>,
    /// Pipeline options.
    #[command(flatten)]
    pub pipeline: PipelineArgs,
    /// Score above which a frame is called blocked (default: the library's
    /// `BLOCKED_SCORE_THRESHOLD`).
    #[arg(long)]
    pub threshold: Option<f64>,
    /// How many of the frames called most wrongly go on the contact sheet.
    #[arg(long, default_value_t = 12)]
    pub worst: usize,
    /// Print the summary as JSON.
    #[arg(long)]
    pub json: bool,
}

/// One scored image.
struct Scored {
    path: PathBuf,
    blocked: bool,
    /// Part A (even position in its class's name-sorted list) or B (odd).
    part_a: bool,
    score: f64,
}

/// The images (`.jpg`, `.jpeg`, `.png`, any case) of a folder, sorted by name.
fn images(dir: &Path) -> anyhow::Result<Vec<PathBuf>> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .with_context(|| format!("listing {}", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.is_file()
                && p.extension().is_some_and(|e| {
                    let e = e.to_string_lossy().to_ascii_lowercase();
                    matches!(e.as_str(), "jpg" | "jpeg" | "png")
                })
        })
        .collect();
    v.sort();
    Ok(v)
}

/// The scores of the blocked and of the free frames among `frames` that `keep` selects.
fn split(frames: &[Scored], keep: impl Fn(&Scored) -> bool) -> (Vec<f64>, Vec<f64>) {
    let pick = |b: bool| {
        frames
            .iter()
            .filter(|f| f.blocked == b && keep(f))
            .map(|f| f.score)
            .collect()
    };
    (pick(true), pick(false))
}

/// Runs `groundnav eval-ahead`.
pub fn run(args: EvalAheadArgs) -> anyhow::Result<ExitCode> {
    let threshold = args.threshold.unwrap_or(BLOCKED_SCORE_THRESHOLD);
    if !threshold.is_finite() {
        bail!("--threshold must be a finite number, not {threshold}");
    }
    let models = load_models(args.models.as_deref())?;
    let mut seg = Segmenter::new(models, args.pipeline.params()?)?;
    let limits = DecodeLimits::default();
    let mut frames = Vec::new();
    for (class, blocked) in [("free", false), ("blocked", true)] {
        let list = images(&args.dataset.join(class))?;
        if list.is_empty() {
            bail!("{} has no images", args.dataset.join(class).display());
        }
        for (i, path) in list.into_iter().enumerate() {
            let img = read_file(&path, &limits)
                .with_context(|| format!("reading {}", path.display()))?
                .to_rgb8();
            let s = seg
                .segment(&img)
                .with_context(|| format!("segmenting {}", path.display()))?;
            frames.push(Scored {
                score: free_space_score(&s.free_space_rows, s.height),
                path,
                blocked,
                part_a: i % 2 == 0,
            });
        }
    }
    let (pos, neg) = split(&frames, |_| true);
    let (pos_a, neg_a) = split(&frames, |f| f.part_a);
    let (pos_b, neg_b) = split(&frames, |f| !f.part_a);
    let chosen = best_threshold(&pos_a, &neg_a);
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len().max(1) as f64;
    let summary = serde_json::json!({
        "dataset": args.dataset.display().to_string(),
        "free": neg.len(),
        "blocked": pos.len(),
        "auc": auc(&pos, &neg),
        "threshold": threshold,
        "accuracy": accuracy_at(&pos, &neg, threshold),
        "mean_score_free": mean(&neg),
        "mean_score_blocked": mean(&pos),
        "split": {
            "rule": "part A: even positions (0, 2, ..) of each class's name-sorted list; part B: odd",
            "threshold_chosen_on_a": chosen.map(|c| c.0),
            "accuracy_on_a": chosen.map(|c| c.1),
            "accuracy_on_b": chosen.and_then(|c| accuracy_at(&pos_b, &neg_b, c.0)),
            "auc_on_a": auc(&pos_a, &neg_a),
            "auc_on_b": auc(&pos_b, &neg_b),
            "library_threshold_accuracy_on_b": accuracy_at(&pos_b, &neg_b, threshold),
        },
    });
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    std::fs::write(
        args.out.join("ahead-summary.json"),
        serde_json::to_string_pretty(&summary)?,
    )
    .context("writing ahead-summary.json")?;
    let called = |f: &Scored| f.score > threshold;
    let rows: Vec<Vec<String>> = frames
        .iter()
        .map(|f| {
            vec![
                if f.blocked { "blocked" } else { "free" }.to_string(),
                file_name(&f.path),
                if f.part_a { "A" } else { "B" }.to_string(),
                format!("{:.4}", f.score),
                if called(f) { "blocked" } else { "free" }.to_string(),
                (called(f) == f.blocked).to_string(),
            ]
        })
        .collect();
    write_csv(
        &args.out.join("ahead-per-image.csv"),
        &["class", "file", "part", "score", "called", "right"],
        &rows,
    )?;
    // The most wrongly called: by how far the score lies on the wrong side of the threshold.
    let wrongness = |f: &Scored| {
        if f.blocked {
            threshold - f.score
        } else {
            f.score - threshold
        }
    };
    let mut order: Vec<usize> = (0..frames.len()).collect();
    order.sort_by(|&a, &b| wrongness(&frames[b]).total_cmp(&wrongness(&frames[a])));
    let mut ranked = Vec::new();
    for &i in order.iter().take(args.worst) {
        let f = &frames[i];
        let img = read_file(&f.path, &limits)?.to_rgb8();
        let s = seg.segment(&img)?;
        ranked.push(Ranked {
            file: format!(
                "{}/{}",
                if f.blocked { "blocked" } else { "free" },
                file_name(&f.path)
            ),
            key: format!("score {:.3}", f.score),
            picture: ahead_overlay(&img, &s.mask, &s.free_space_rows, f.score),
        });
    }
    write_sheet(&args.out, "ahead-worst", &ranked)?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&summary)?);
    } else {
        let f = |v: &serde_json::Value| v.as_f64().map_or("-".into(), |x| format!("{x:.3}"));
        println!(
            "{} free, {} blocked: AUC {}; accuracy {} at the threshold {threshold}; mean score free {:.3}, blocked {:.3}",
            neg.len(),
            pos.len(),
            f(&summary["auc"]),
            f(&summary["accuracy"]),
            mean(&neg),
            mean(&pos)
        );
        let s = &summary["split"];
        println!(
            "threshold chosen on part A: {} (accuracy {} on A, {} on B); AUC A {}, B {}",
            f(&s["threshold_chosen_on_a"]),
            f(&s["accuracy_on_a"]),
            f(&s["accuracy_on_b"]),
            f(&s["auc_on_a"]),
            f(&s["auc_on_b"])
        );
        println!(
            "wrote {}/ahead-{{summary.json,per-image.csv,worst.png,worst.csv}}",
            args.out.display()
        );
    }
    Ok(ExitCode::SUCCESS)
}
