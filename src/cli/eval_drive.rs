//! `groundnav eval-drive`: closed-loop drives through many simulated rooms, and their tally.

use super::drive::{DriveSettings, quiet_logs};
use anyhow::Context;
use clap::Args;
use groundnav_drive::rooms::{self, RoomResult, Tally};
use groundnav_drive::{self as drive, DriveConfig};
use serde::Serialize;
use std::path::PathBuf;
use std::process::ExitCode;

/// Flags of `groundnav eval-drive`.
#[derive(Debug, Args)]
pub struct EvalDriveArgs {
    /// Room seeds: comma-separated seeds and inclusive ranges, e.g. `1-5` or `6-10,12`.
    #[arg(long)]
    pub rooms: String,
    /// How every drive runs (as `groundnav sim drive`).
    #[command(flatten)]
    pub settings: DriveSettings,
    /// Drives at once, each with its own server unless --server (default: one per core).
    /// Outcomes do not depend on it, latencies do.
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Output folder: `room-<N>/` with each drive's outputs (as `sim drive`) and
    /// `eval-drive.json` with every summary and the tally.
    #[arg(long, default_value = "out/eval-drive")]
    pub out: PathBuf,
    /// Print eval-drive.json on stdout instead of the table.
    #[arg(long)]
    pub json: bool,
    /// Also keep every frame sent and its true floor mask in each `room-<N>/frames`.
    #[arg(long)]
    pub keep_frames: bool,
    /// Also record each drive to MCAP, `room-<N>/drive.mcap` (as `sim drive --record`).
    #[arg(long)]
    pub record: bool,
    /// Exit with 1 unless at least this many rooms are clean (every goal, no collision): a
    /// bar for scripts and CI, e.g. `--rooms 1-5 --require-clean 4`.
    #[arg(long)]
    pub require_clean: Option<usize>,
}

/// What `eval-drive.json` holds.
#[derive(Debug, Serialize)]
struct Report {
    /// The mission formula every drive ran.
    formula: String,
    /// What pose the cars sent (`--odometry`).
    odometry: String,
    /// One entry per room, in the order given.
    rooms: Vec<RoomResult>,
    /// The tally over them.
    tally: Tally,
}

/// Runs the drives, writes their outputs and prints the tally.
pub fn run(args: EvalDriveArgs) -> anyhow::Result<ExitCode> {
    quiet_logs();
    let seeds = rooms::parse_rooms(&args.rooms).context("--rooms")?;
    if let Some(k) = args.require_clean {
        anyhow::ensure!(
            k <= seeds.len(),
            "--require-clean {k} asks for more clean rooms than the {} the list names",
            seeds.len()
        );
    }
    let jobs = match args.jobs {
        Some(0) => anyhow::bail!("--jobs must be at least 1"),
        Some(n) => n,
        None => std::thread::available_parallelism().map_or(1, |n| n.get()),
    };
    let configs = seeds
        .iter()
        .map(|&room| {
            let mut cfg = args.settings.config(room)?;
            if args.keep_frames {
                cfg.keep_frames = Some(room_dir(&args.out, room).join("frames"));
            }
            if args.record {
                let path = room_dir(&args.out, room).join("drive.mcap");
                cfg.record = Some(super::drive::record_settings(path, 1024)?);
            }
            Ok(cfg)
        })
        .collect::<anyhow::Result<Vec<DriveConfig>>>()?;
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    eprintln!(
        "driving {} room(s), {} at once, into {}",
        configs.len(),
        jobs.min(configs.len()),
        args.out.display()
    );
    let results = rooms::run_all(&configs, jobs, |cfg, outcome, alone| {
        if alone {
            eprintln!(
                "room {}: frames driven without an answer beside other drives; drove it again alone",
                cfg.room
            );
        }
        let result = match outcome {
            Ok(o) => match drive::write_outputs(&o, &room_dir(&args.out, cfg.room)) {
                Ok(()) => RoomResult::of(o.summary),
                Err(e) => RoomResult {
                    error: Some(e.to_string()),
                    ..RoomResult::of(o.summary)
                },
            },
            Err(e) => RoomResult::failed(cfg.room, e),
        };
        eprintln!(
            "{}{}",
            room_line(&result),
            if alone { " (alone)" } else { "" }
        );
        result
    });
    let report = Report {
        formula: args.settings.mission.clone(),
        odometry: args.settings.odometry.to_string(),
        tally: rooms::tally(&results),
        rooms: results,
    };
    let text = serde_json::to_string_pretty(&report)?;
    let path = args.out.join("eval-drive.json");
    std::fs::write(&path, &text).with_context(|| format!("writing {}", path.display()))?;
    if args.json {
        println!("{text}");
    } else {
        print_table(&report);
        println!("wrote {}", args.out.display());
    }
    if report.tally.frames_without_answer > 0 {
        eprintln!(
            "warning: {} frame(s) were driven without an answer (the server was gone, or answered \
             later than the client's link timeout even alone); those drives may differ from \
             drives that had every answer",
            report.tally.frames_without_answer
        );
    }
    let failed = report.rooms.iter().any(|r| r.error.is_some());
    let short = args.require_clean.is_some_and(|k| {
        let short = report.tally.clean < k;
        eprintln!(
            "{}: {} of {} rooms clean, {k} required",
            if short { "bar not met" } else { "bar met" },
            report.tally.clean,
            report.tally.rooms
        );
        short
    });
    Ok(if failed || short {
        ExitCode::FAILURE
    } else {
        ExitCode::SUCCESS
    })
}

/// Where room `room`'s outputs go.
fn room_dir(out: &std::path::Path, room: u64) -> PathBuf {
    out.join(format!("room-{room}"))
}

/// One line per finished room, for stderr as drives end.
fn room_line(r: &RoomResult) -> String {
    match (&r.summary, &r.error) {
        (Some(s), error) => format!(
            "room {}: {}, goals {}/{}, collisions {}, {} frames, ended by {}{}",
            r.room,
            if r.clean { "clean" } else { "not clean" },
            s.goals_reached,
            s.goals_total,
            s.collisions,
            s.frames,
            s.ended_by,
            error
                .as_ref()
                .map_or(String::new(), |e| format!(" (outputs: {e})"))
        ),
        (None, error) => format!(
            "room {}: the drive failed: {}",
            r.room,
            error.as_deref().unwrap_or("unknown")
        ),
    }
}

fn print_table(report: &Report) {
    println!(
        "| room | regions reached | mission done | collisions | frames | map IoU (free) | pose error (final, % of distance) | ended by | clean |"
    );
    println!("|---|---|---|---|---|---|---|---|---|");
    for r in &report.rooms {
        match &r.summary {
            Some(s) => println!(
                "| {} | {} | {} | {} | {} | {} | {} | {} | {} |",
                r.room,
                s.goals_reached_names.join(" "),
                if s.mission_done { "yes" } else { "no" },
                s.collisions,
                s.frames,
                s.map_iou_free
                    .map_or("n/a".to_string(), |v| format!("{v:.3}")),
                s.pose_error.as_ref().map_or("n/a".to_string(), |e| format!(
                    "{:.3} m / {:.1} m = {:.2} %",
                    e.final_m, e.distance_m, e.final_pct
                )),
                if r.rerun_alone {
                    format!("{} (driven again alone)", s.ended_by)
                } else {
                    s.ended_by.clone()
                },
                if r.clean { "yes" } else { "no" }
            ),
            None => println!(
                "| {} | — | no | — | — | — | — | failed: {} | no |",
                r.room,
                r.error.as_deref().unwrap_or("unknown")
            ),
        }
    }
    let t = &report.tally;
    println!(
        "clean rooms (every goal, no collision): {} of {}{}; collision events {} in {} room(s); not done {}; map IoU (free) {}",
        t.clean,
        t.rooms,
        if t.clean_rooms.is_empty() {
            String::new()
        } else {
            format!(
                " ({})",
                t.clean_rooms
                    .iter()
                    .map(u64::to_string)
                    .collect::<Vec<_>>()
                    .join(", ")
            )
        },
        t.collision_events,
        t.rooms_with_collisions,
        t.not_done,
        match (t.map_iou_free_min, t.map_iou_free_mean) {
            (Some(min), Some(mean)) => format!("min {min:.3}, mean {mean:.3}"),
            _ => "n/a".to_string(),
        }
    );
    if let Some(worst) = t.pose_error_pct_max {
        println!(
            "server's pose error at the end of each drive: largest {worst:.2} % of the distance driven (--odometry {})",
            report.odometry
        );
    }
}
