//! `groundnav replay FILE.mcap`: a recording's frames through today's pipeline, and how the
//! masks and commands differ from the recorded ones; exit 1 beyond the tolerance.

use super::session_args::SessionArgs;
use anyhow::Context;
use clap::Args;
use groundnav_record::{read_files, writer::part_path};
use groundnav_replay::{Pipeline, ReplayTolerance, embedded_models, load_models};
use std::path::PathBuf;
use std::process::ExitCode;

/// Flags of `groundnav replay`.
#[derive(Debug, Args)]
pub struct ReplayArgs {
    /// The recording: its first file (the rotated parts FILE-001.mcap, ... beside it are
    /// read after it), or every file in order.
    #[arg(required = true, value_name = "FILE.mcap")]
    pub files: Vec<PathBuf>,
    /// Segmentation model file (default: the models embedded in the binary).
    #[arg(long)]
    pub models: Option<PathBuf>,
    /// How the replayed session maps, plans and steers (as `serve`); give the flags the
    /// recording was made with.
    #[command(flatten)]
    pub session: SessionArgs,
    /// Largest difference of steering (rad), speed (m/s) or camera pan (rad) that still
    /// counts as the same command (default 0: identical).
    #[arg(long, default_value_t = 0.0)]
    pub tolerance: f64,
    /// Smallest IoU of a replayed floor mask with the recorded one that passes.
    #[arg(long, default_value_t = 1.0)]
    pub min_mask_iou: f64,
    /// Print the whole report (every frame) as JSON on stdout.
    #[arg(long)]
    pub json: bool,
    /// Run the plane cue against the frame before, as `serve --plane-cue` (give it when the
    /// recording was made with it).
    #[arg(long)]
    pub plane_cue: bool,
    /// Learn the room's colours as the session goes, as `serve --learn-room` (give it when
    /// the recording was made with it).
    #[arg(long)]
    pub learn_room: bool,
}

/// The files of the recording: as given, or the first and its rotated parts.
fn recording_files(given: &[PathBuf]) -> Vec<PathBuf> {
    if given.len() != 1 {
        return given.to_vec();
    }
    let mut files = vec![given[0].clone()];
    for part in 1.. {
        let p = part_path(&given[0], part);
        if !p.is_file() {
            break;
        }
        files.push(p);
    }
    files
}

/// Runs `groundnav replay`.
pub fn run(args: ReplayArgs) -> anyhow::Result<ExitCode> {
    anyhow::ensure!(
        args.tolerance.is_finite() && args.tolerance >= 0.0,
        "--tolerance must be a number at least 0"
    );
    anyhow::ensure!(
        (0.0..=1.0).contains(&args.min_mask_iou),
        "--min-mask-iou must be in 0..=1"
    );
    let files = recording_files(&args.files);
    let recording = read_files(&files).context("reading the recording")?;
    for (file, why) in &recording.cut_off {
        eprintln!(
            "warning: {} ends early ({why}); its complete frames are replayed",
            file.display()
        );
    }
    let source = args
        .models
        .clone()
        .map_or_else(embedded_models, groundnav_server::ModelSource::File);
    let models = load_models(source).context("loading the models")?;
    let config = args.session.config()?;
    let session = &recording.session;
    let room = groundnav_pipeline::RoomLearning {
        enabled: args.learn_room,
        ..groundnav_pipeline::RoomLearning::default()
    };
    let mut pipeline = Pipeline::new(&session.hello, config.clone(), models)
        .context("opening the session")?
        .with_cues(args.plane_cue, room);
    if let Some(v) = &session.models_version
        && v != pipeline.models_version()
    {
        eprintln!(
            "note: recorded with models {v}, replaying with {}",
            pipeline.models_version()
        );
    }
    if let Some(s) = &session.session_settings
        && *s != format!("{config:?}")
    {
        eprintln!(
            "note: the recording's session settings differ from these flags'; commands may differ for that reason"
        );
    }
    let tolerance = ReplayTolerance {
        command: args.tolerance,
        min_mask_iou: args.min_mask_iou,
    };
    let report = groundnav_replay::replay(&recording, &mut pipeline, tolerance);
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        let iou = match (report.mask_iou_min, report.mask_iou_mean) {
            (Some(min), Some(mean)) => format!("min {min:.4}, mean {mean:.4}"),
            _ => "none recorded".to_string(),
        };
        println!(
            "replayed {} of {} frames ({}, car {}): commands {} of {} identical{}, masks IoU {iou} ({} below {})",
            report.stepped,
            report.frames,
            files
                .iter()
                .map(|f| f.display().to_string())
                .collect::<Vec<_>>()
                .join(", "),
            session.hello.car_id,
            report.commands_compared - report.commands_differing,
            report.commands_compared,
            report
                .first_differing_seq
                .map_or(String::new(), |s| format!(", first differing at seq {s}")),
            report.masks_below,
            args.min_mask_iou,
        );
        if let Some(f) = report
            .first_differing_seq
            .and_then(|s| report.per_frame.iter().find(|f| f.seq == s))
        {
            println!("  recorded: {:?}", f.recorded);
            println!("  replayed: {:?}", f.replayed);
            if let Some(e) = &f.error {
                println!("  error: {e}");
            }
        }
        println!("{}", if report.passed() { "same" } else { "DIFFERENT" });
    }
    Ok(if report.passed() {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}
