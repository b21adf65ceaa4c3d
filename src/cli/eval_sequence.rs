//! `groundnav eval --labelme DIR --sequence SEQ`: does the room teach the session? The
//! frames of a recorded sequence (SEQ holds `records.jsonl`, one JSON object a line with
//! `_index`, `_session_id` and the image file `cam/image_array`, and the images beside it or
//! in `images/`) are streamed session by session through a room learner
//! (`groundnav_pipeline::room`, no poses: the cues' agreement teaches); each frame that has a
//! LabelMe file in DIR is segmented twice, warm (with what the session learnt from the frames
//! before it) and cold (without), and both are scored against its labels.
//!
//! A LabelMe file belongs to the sequence frame whose image name is what follows `-seq-` in
//! its name, with the image's extension: `DonkeyCar1328-seq-308_cam_image_array_.json` is
//! frame `308_cam_image_array_.jpg`.

use super::eval_labelme::file_name;
use anyhow::{Context, bail};
use groundnav_core::Deadline;
use groundnav_core::image_io::{DecodeLimits, read_file};
use groundnav_segment::labelme::{LabelmeImage, load};
use groundnav_segment::{
    BOUNDARY_TOLERANCE_PX, Segmenter, free_row_miss, json_files, score_masks_ignoring,
};
use groundnav_server::room::{RoomLearner, RoomLearning};
use serde::Serialize;
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// One frame of the sequence.
struct Record {
    index: u64,
    session: String,
    image: String,
}

/// Reads `records.jsonl` of `dir`, in file order.
fn read_records(dir: &Path) -> anyhow::Result<Vec<Record>> {
    let path = dir.join("records.jsonl");
    let text =
        std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
    let mut out = Vec::new();
    for (n, line) in text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
    {
        let v: serde_json::Value = serde_json::from_str(line)
            .with_context(|| format!("{} line {}: not JSON", path.display(), n + 1))?;
        let field = |k: &str| v.get(k).cloned().unwrap_or(serde_json::Value::Null);
        let (Some(index), Some(session), Some(image)) = (
            field("_index").as_u64(),
            field("_session_id").as_str().map(str::to_string),
            field("cam/image_array").as_str().map(str::to_string),
        ) else {
            bail!(
                "{} line {}: needs _index, _session_id and cam/image_array",
                path.display(),
                n + 1
            );
        };
        out.push(Record {
            index,
            session,
            image,
        });
    }
    Ok(out)
}

/// The sequence image a LabelMe file names (see the module docs), without extension.
fn labelled_stem(json: &Path) -> Option<String> {
    let stem = json.file_stem()?.to_string_lossy().into_owned();
    let at = stem.find("-seq-")?;
    Some(stem[at + 5..].to_string())
}

/// The image of `record`: next to `records.jsonl` or in `images/`.
fn image_path(dir: &Path, record: &Record) -> PathBuf {
    let beside = dir.join(&record.image);
    if beside.exists() {
        beside
    } else {
        dir.join("images").join(&record.image)
    }
}

/// Scores of one mask against a labelled frame.
#[derive(Debug, Clone, Copy, Serialize)]
struct Scores {
    iou: f64,
    free_row_miss: f64,
}

fn score(mask: &[bool], img: &LabelmeImage) -> Scores {
    let (w, h) = (img.frame.width() as usize, img.frame.height() as usize);
    let truth: Vec<bool> = img.floor.as_raw().iter().map(|&v| v > 127).collect();
    let ignore: Vec<bool> = img.ignore.as_raw().iter().map(|&v| v > 127).collect();
    Scores {
        iou: score_masks_ignoring(mask, &truth, Some(&ignore), w, h, BOUNDARY_TOLERANCE_PX).iou,
        free_row_miss: free_row_miss(mask, &truth, &ignore, w, h),
    }
}

/// One labelled frame, cold and warm.
#[derive(Debug, Clone, Serialize)]
struct FrameRow {
    file: String,
    session: String,
    index: u64,
    /// Frames of its session streamed before it.
    frames_before: usize,
    /// Frames the learner learnt from, and its resets, before it.
    learnt_frames: u64,
    resets: u64,
    /// The blend weight the warm cut used (0: nothing learnt).
    weight: f32,
    cold: Scores,
    warm: Scores,
}

fn mean(v: impl Iterator<Item = f64>) -> f64 {
    let (s, n) = v.fold((0.0, 0usize), |(s, n), x| (s + x, n + 1));
    if n == 0 { 0.0 } else { s / n as f64 }
}

/// Runs `groundnav eval --labelme DIR --sequence SEQ` with a ready segmenter and the
/// learner's parameters.
pub fn run(
    labelme: &Path,
    sequence: &Path,
    seg: &mut Segmenter,
    learning: RoomLearning,
    json: bool,
) -> anyhow::Result<ExitCode> {
    let records = read_records(sequence)?;
    let files = json_files(labelme).with_context(|| format!("listing {}", labelme.display()))?;
    let by_stem: HashMap<String, &PathBuf> = files
        .iter()
        .filter_map(|f| labelled_stem(f).map(|s| (s, f)))
        .collect();
    let limits = DecodeLimits::default();
    let mut rows = Vec::new();
    let mut learner = RoomLearner::new(learning);
    let mut session: Option<&str> = None;
    let mut frames_before = 0usize;
    for record in &records {
        if session != Some(record.session.as_str()) {
            learner = RoomLearner::new(learning);
            session = Some(record.session.as_str());
            frames_before = 0;
        }
        let stem = Path::new(&record.image)
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        let path = image_path(sequence, record);
        let rgb = read_file(&path, &limits)
            .with_context(|| format!("reading {}", path.display()))?
            .to_rgb8();
        let prior = learner.prior();
        let warm = seg
            .segment_in_room(&rgb, Deadline::NEVER, prior.as_ref())
            .with_context(|| format!("segmenting {}", path.display()))?;
        if let Some(json_path) = by_stem.get(&stem) {
            let img = load(json_path, &limits)?;
            if img.frame.dimensions() != rgb.dimensions() {
                bail!(
                    "{}: its image is {:?}, the sequence's {} {:?}",
                    json_path.display(),
                    img.frame.dimensions(),
                    path.display(),
                    rgb.dimensions()
                );
            }
            let cold = seg.segment(&img.frame)?;
            let labelled_warm = seg.segment_in_room(&img.frame, Deadline::NEVER, prior.as_ref())?;
            let row = FrameRow {
                file: file_name(json_path),
                session: record.session.clone(),
                index: record.index,
                frames_before,
                learnt_frames: learner.colours().learnt_frames(),
                resets: learner.colours().resets(),
                weight: prior.as_ref().map_or(0.0, |p| p.weight()),
                cold: score(&cold.mask, &img),
                warm: score(&labelled_warm.mask, &img),
            };
            if !json {
                println!(
                    "{} (session {}, {} frames before, {} learnt, {} resets, weight {:.2}): IoU {:.3} -> {:.3}, free-row miss {:.3} -> {:.3}",
                    row.file,
                    row.session,
                    row.frames_before,
                    row.learnt_frames,
                    row.resets,
                    row.weight,
                    row.cold.iou,
                    row.warm.iou,
                    row.cold.free_row_miss,
                    row.warm.free_row_miss
                );
            }
            rows.push(row);
        }
        learner.after_frame(&rgb, &warm, None, None);
        frames_before += 1;
    }
    if rows.is_empty() {
        bail!(
            "no LabelMe file of {} names a frame of {} (see `groundnav eval --help`)",
            labelme.display(),
            sequence.display()
        );
    }
    let m = |f: &dyn Fn(&FrameRow) -> f64| mean(rows.iter().map(f));
    let summary = serde_json::json!({
        "sequence": sequence.display().to_string(),
        "labelme": labelme.display().to_string(),
        "frames": rows.len(),
        "cold": { "mean_iou": m(&|r| r.cold.iou), "mean_free_row_miss": m(&|r| r.cold.free_row_miss) },
        "warm": { "mean_iou": m(&|r| r.warm.iou), "mean_free_row_miss": m(&|r| r.warm.free_row_miss) },
        "per_image": rows,
    });
    if json {
        println!("{}", serde_json::to_string_pretty(&summary)?);
    } else {
        println!(
            "mean over {} labelled frames: IoU {:.3} cold -> {:.3} after the session, free-row miss {:.3} -> {:.3}",
            rows.len(),
            summary["cold"]["mean_iou"].as_f64().unwrap_or(0.0),
            summary["warm"]["mean_iou"].as_f64().unwrap_or(0.0),
            summary["cold"]["mean_free_row_miss"]
                .as_f64()
                .unwrap_or(0.0),
            summary["warm"]["mean_free_row_miss"]
                .as_f64()
                .unwrap_or(0.0),
        );
    }
    Ok(ExitCode::SUCCESS)
}
