//! `groundnav eval --labelme DIR [--out DIR] [--worst N]`: floor segmentation against LabelMe
//! polygons (`floor` paints floor, shapes painted after it cut it out, `ignore` shapes are left
//! out of every score): per image IoU, boundary F and free-row miss, their means, the same for
//! the fixed "bottom 60 % is floor" mask, and a contact sheet of the worst frames by IoU.

use super::sheets::{Ranked, write_csv, write_sheet};
use anyhow::{Context, bail};
use groundnav_core::image_io::DecodeLimits;
use groundnav_segment::labelme::{LabelmeImage, load};
use groundnav_segment::sheet::comparison_overlay;
use groundnav_segment::{
    BOUNDARY_TOLERANCE_PX, MaskScores, Segmenter, free_row_miss, free_space_rows, json_files,
    mask_free_space_score, score_masks_ignoring,
};
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// Share of the image height, from the bottom, that the reference mask calls floor.
const BOTTOM_SHARE: f64 = 0.6;

/// One labelled frame's scores.
#[derive(Debug, Clone, Serialize)]
struct FrameScores {
    /// The JSON file's name.
    file: String,
    /// The pipeline's mask against the labels (ignored pixels left out).
    mask: MaskScores,
    /// Free-row miss of the pipeline's mask (share of central columns).
    free_row_miss: f64,
    /// The pipeline's free-space score.
    free_space_score: f64,
    /// The labels' free-space score (ignore counted as floor).
    label_free_space_score: f64,
    /// The fixed bottom-60 % mask against the labels.
    bottom_mask: MaskScores,
    /// Free-row miss of the bottom-60 % mask.
    bottom_free_row_miss: f64,
}

/// What `--out`, `--worst` and `--json` ask for.
pub struct LabelmeOutput<'a> {
    /// Folder for the CSV, the summary and the contact sheet.
    pub out: Option<&'a Path>,
    /// How many worst frames go on the contact sheet.
    pub worst: usize,
    /// Print the summary as JSON instead of lines.
    pub json: bool,
}

/// The fixed reference mask: the bottom `share` of the rows is floor.
fn bottom_mask(w: usize, h: usize, share: f64) -> Vec<bool> {
    let top = ((1.0 - share) * h as f64).round() as usize;
    (0..w * h).map(|p| p / w >= top).collect()
}

/// The labels of `img`, row-major: floor, ignored, and floor-or-ignored (what the free-space
/// rows of the labels are taken from).
fn label_pixels(img: &LabelmeImage) -> (Vec<bool>, Vec<bool>, Vec<bool>) {
    let truth: Vec<bool> = img.floor.as_raw().iter().map(|&v| v > 127).collect();
    let ignore: Vec<bool> = img.ignore.as_raw().iter().map(|&v| v > 127).collect();
    let labels = truth.iter().zip(&ignore).map(|(&t, &i)| t || i).collect();
    (truth, ignore, labels)
}

fn mean(v: impl Iterator<Item = f64>) -> f64 {
    let (s, n) = v.fold((0.0, 0usize), |(s, n), x| (s + x, n + 1));
    if n == 0 { 0.0 } else { s / n as f64 }
}

/// Runs `groundnav eval --labelme DIR` with a ready segmenter.
pub fn run(dir: &Path, seg: &mut Segmenter, output: &LabelmeOutput) -> anyhow::Result<ExitCode> {
    let files = json_files(dir).with_context(|| format!("listing {}", dir.display()))?;
    if files.is_empty() {
        bail!("{} has no LabelMe *.json files", dir.display());
    }
    let limits = DecodeLimits::default();
    let mut rows: Vec<FrameScores> = Vec::new();
    for json in &files {
        let img = load(json, &limits)?;
        let s = seg
            .segment(&img.frame)
            .with_context(|| format!("segmenting {}", json.display()))?;
        let (w, h) = (s.width as usize, s.height as usize);
        let (truth, ignore, labels) = label_pixels(&img);
        let bottom = bottom_mask(w, h, BOTTOM_SHARE);
        let tol = BOUNDARY_TOLERANCE_PX;
        let r = FrameScores {
            file: file_name(json),
            mask: score_masks_ignoring(&s.mask, &truth, Some(&ignore), w, h, tol),
            free_row_miss: free_row_miss(&s.mask, &truth, &ignore, w, h),
            free_space_score: mask_free_space_score(&s.mask, w, h),
            label_free_space_score: mask_free_space_score(&labels, w, h),
            bottom_mask: score_masks_ignoring(&bottom, &truth, Some(&ignore), w, h, tol),
            bottom_free_row_miss: free_row_miss(&bottom, &truth, &ignore, w, h),
        };
        if !output.json {
            println!(
                "{}: IoU {:.3} BF {:.3} free-row miss {:.3} (score {:.3}, labels {:.3})",
                r.file,
                r.mask.iou,
                r.mask.boundary_f,
                r.free_row_miss,
                r.free_space_score,
                r.label_free_space_score
            );
        }
        rows.push(r);
    }
    let m = |f: &dyn Fn(&FrameScores) -> f64| mean(rows.iter().map(f));
    let summary = serde_json::json!({
        "labelme": dir.display().to_string(),
        "frames": rows.len(),
        "mean_iou": m(&|r| r.mask.iou),
        "mean_boundary_f": m(&|r| r.mask.boundary_f),
        "mean_free_row_miss": m(&|r| r.free_row_miss),
        "bottom_60": {
            "mean_iou": m(&|r| r.bottom_mask.iou),
            "mean_boundary_f": m(&|r| r.bottom_mask.boundary_f),
            "mean_free_row_miss": m(&|r| r.bottom_free_row_miss),
        },
        "per_image": rows,
    });
    if output.json {
        println!("{}", serde_json::to_string_pretty(&summary)?);
    } else {
        println!(
            "mean over {} frames: IoU {:.3}, boundary F {:.3}, free-row miss {:.3} | bottom 60 % is floor: IoU {:.3}, boundary F {:.3}, free-row miss {:.3}",
            rows.len(),
            summary["mean_iou"].as_f64().unwrap_or(0.0),
            summary["mean_boundary_f"].as_f64().unwrap_or(0.0),
            summary["mean_free_row_miss"].as_f64().unwrap_or(0.0),
            summary["bottom_60"]["mean_iou"].as_f64().unwrap_or(0.0),
            summary["bottom_60"]["mean_boundary_f"]
                .as_f64()
                .unwrap_or(0.0),
            summary["bottom_60"]["mean_free_row_miss"]
                .as_f64()
                .unwrap_or(0.0),
        );
    }
    if let Some(out) = output.out {
        std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
        std::fs::write(
            out.join("labelme-summary.json"),
            serde_json::to_string_pretty(&summary)?,
        )
        .context("writing labelme-summary.json")?;
        let csv: Vec<Vec<String>> = rows
            .iter()
            .map(|r| {
                vec![
                    r.file.clone(),
                    format!("{:.4}", r.mask.iou),
                    format!("{:.4}", r.mask.boundary_f),
                    format!("{:.4}", r.free_row_miss),
                    format!("{:.4}", r.free_space_score),
                    format!("{:.4}", r.label_free_space_score),
                ]
            })
            .collect();
        let header = [
            "file",
            "iou",
            "boundary_f",
            "free_row_miss",
            "free_space_score",
            "label_free_space_score",
        ];
        write_csv(&out.join("labelme-per-image.csv"), &header, &csv)?;
        // The worst by IoU (the lower first), drawn again from their files.
        let mut order: Vec<usize> = (0..rows.len()).collect();
        order.sort_by(|&a, &b| rows[a].mask.iou.total_cmp(&rows[b].mask.iou));
        let mut ranked = Vec::new();
        for &i in order.iter().take(output.worst) {
            let json: &PathBuf = &files[i];
            let img = load(json, &limits)?;
            let s = seg.segment(&img.frame)?;
            let (w, h) = (s.width as usize, s.height as usize);
            let (truth, ignore, labels) = label_pixels(&img);
            let picture = comparison_overlay(
                &img.frame,
                &s.mask,
                &truth,
                &ignore,
                &s.free_space_rows,
                &free_space_rows(&labels, w, h),
            );
            ranked.push(Ranked {
                file: rows[i].file.clone(),
                key: format!(
                    "iou {:.3} miss {:.3}",
                    rows[i].mask.iou, rows[i].free_row_miss
                ),
                picture,
            });
        }
        write_sheet(out, "labelme-worst", &ranked)?;
        if !output.json {
            println!(
                "wrote {}/labelme-{{summary.json,per-image.csv,worst.png,worst.csv}}",
                out.display()
            );
        }
    }
    Ok(ExitCode::SUCCESS)
}

/// The last component of `path`, as text.
pub fn file_name(path: &Path) -> String {
    path.file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| path.display().to_string())
}
