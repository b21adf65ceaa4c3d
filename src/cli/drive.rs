//! `groundnav sim drive`: the closed-loop simulated drive.

use super::session_args::SessionArgs;
use anyhow::Context;
use clap::Args;
use groundnav_drive::{self as drive, DriveConfig};
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

/// Flags of `groundnav sim drive`.
#[derive(Debug, Args)]
pub struct DriveArgs {
    /// Seed of the room.
    #[arg(long)]
    pub room: u64,
    /// How the drive runs (shared with `groundnav eval-drive`).
    #[command(flatten)]
    pub settings: DriveSettings,
    /// Output folder (default out/drive-<room>).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Print summary.json on stdout.
    #[arg(long)]
    pub json: bool,
    /// Also keep every frame sent, its true floor mask and where it was taken in <out>/frames
    /// (`frame-NNNN.jpg`, `floor-NNNN.png`, `place-NNNN.json`), to look at what the server saw
    /// (`eval --drive-frames` reads them).
    #[arg(long)]
    pub keep_frames: bool,
    /// Record the drive to this MCAP file (camera, floor mask, map, pose, path, plan,
    /// commands; see docs/guide.md), for Foxglove and `groundnav replay`.
    #[arg(long, value_name = "FILE")]
    pub record: Option<PathBuf>,
    /// Size bound of one recording file, MiB: past it the recording goes on in FILE-001.mcap,
    /// FILE-002.mcap, ...
    #[arg(long, default_value_t = 1024, value_name = "MIB", requires = "record")]
    pub record_max_mib: u64,
}

/// The recording settings of `--record FILE` with files of at most `max_mib` MiB.
pub(super) fn record_settings(
    path: PathBuf,
    max_mib: u64,
) -> anyhow::Result<drive::record::RecordSettings> {
    anyhow::ensure!(max_mib >= 1, "--record-max-mib must be at least 1");
    Ok(drive::record::RecordSettings {
        path,
        options: groundnav_record::RecordOptions {
            max_file_bytes: max_mib.saturating_mul(1 << 20),
            ..groundnav_record::RecordOptions::default()
        },
    })
}

/// The flags of a drive other than its room and outputs (`sim drive`, `eval-drive`).
#[derive(Debug, Clone, Args)]
pub struct DriveSettings {
    /// Mission formula over s, g1, g2, g3 and obs.
    #[arg(long, default_value = drive::mission::REPORT_FORMULA)]
    pub mission: String,
    /// Server stream URL (default: a server started in this process on 127.0.0.1:0).
    #[arg(long)]
    pub server: Option<String>,
    /// Segmentation model file for the server started in this process (default: the models
    /// embedded in the binary); to compare models on the same drive.
    #[arg(long, conflicts_with = "server")]
    pub models: Option<PathBuf>,
    /// How the sessions of the server started in this process map, plan and steer (not
    /// with --server, whose own flags decide).
    #[command(flatten)]
    pub session: SessionArgs,
    /// The simulated car's camera sits on a pan servo that turns this far either way,
    /// degrees (0..=85; the hello declares it, and the server points the camera along its
    /// plan). Default 0: a fixed camera looking straight ahead.
    #[arg(long, default_value_t = 0.0)]
    pub camera_max_pan_deg: f64,
    /// Bearer token for --server.
    #[arg(long, env = "GROUNDNAV_TOKEN", hide_env_values = true)]
    pub token: Option<String>,
    /// Most frames of the drive.
    #[arg(long, default_value_t = 600)]
    pub max_frames: u64,
    /// Simulated frames per second (each frame = 1/fps s of driving).
    #[arg(long, default_value_t = 4.0)]
    pub fps: f64,
    /// Cruise speed, m/s.
    #[arg(long, default_value_t = 0.25)]
    pub speed: f64,
    /// The client's command watchdog, milliseconds.
    #[arg(long, default_value_t = 300)]
    pub deadline_ms: u64,
    /// What pose the simulated car sends: encoders (its simulated wheel encoders and gyro,
    /// the default), truth (the true pose), commands (dead-reckoned from its commands with a
    /// seeded ±15 % speed-calibration error and a steering bias; the server fuses it with its
    /// visual odometry) or none (only the start: the server's visual odometry alone).
    #[arg(
        long,
        default_value = "encoders",
        value_name = "encoders|truth|commands|none"
    )]
    pub odometry: drive::odometry::OdometryMode,
    /// The server started in this process learns each room's floor colours from the frames
    /// its session has seen (default off; docs/guide.md, "Learning the room").
    #[arg(long)]
    pub learn_room: bool,
    /// The server started in this process fuses the plane cue into its sessions' frames, as
    /// `serve --plane-cue` (default off).
    #[arg(long)]
    pub plane_cue: bool,
}

impl DriveSettings {
    /// The configuration of a drive in `room` with these flags, checked.
    pub fn config(&self, room: u64) -> anyhow::Result<DriveConfig> {
        anyhow::ensure!(
            self.fps.is_finite() && (1.0..=50.0).contains(&self.fps),
            "--fps must be in 1..=50"
        );
        anyhow::ensure!(
            self.speed.is_finite() && self.speed > 0.0 && self.speed <= 0.4,
            "--speed must be in (0, 0.4] m/s"
        );
        anyhow::ensure!(self.deadline_ms >= 1, "--deadline-ms must be at least 1");
        anyhow::ensure!(
            self.camera_max_pan_deg.is_finite() && (0.0..=85.0).contains(&self.camera_max_pan_deg),
            "--camera-max-pan-deg must be in 0..=85"
        );
        anyhow::ensure!(self.max_frames >= 1, "--max-frames must be at least 1");
        let mut cfg = DriveConfig::new(room);
        cfg.formula = self.mission.clone();
        cfg.server = self.server.clone();
        cfg.models = self.models.clone();
        anyhow::ensure!(
            self.server.is_none() || self.session == SessionArgs::default(),
            "the session flags are for the server started in this process, not for --server"
        );
        cfg.session = self.session.config()?;
        cfg.token = self.token.clone().filter(|t| !t.is_empty());
        cfg.max_frames = self.max_frames;
        cfg.dt_s = 1.0 / self.fps;
        cfg.car.speed_m_s = self.speed;
        cfg.car.camera_max_pan_rad = self.camera_max_pan_deg.to_radians();
        cfg.deadline = Duration::from_millis(self.deadline_ms);
        cfg.odometry = self.odometry;
        anyhow::ensure!(
            self.server.is_none() || !self.learn_room,
            "--learn-room is for the server started in this process, not for --server"
        );
        cfg.learn_room = self.learn_room;
        anyhow::ensure!(
            self.server.is_none() || !self.plane_cue,
            "--plane-cue is for the server started in this process, not for --server"
        );
        cfg.plane_cue = self.plane_cue;
        Ok(cfg)
    }
}

/// Errors go to stderr, at level ERROR (the drives' own output is on stdout).
pub(super) fn quiet_logs() {
    let _ = tracing_subscriber::fmt()
        .with_target(false)
        .with_writer(std::io::stderr)
        .with_max_level(tracing::Level::ERROR)
        .try_init();
}

/// Runs a drive and writes its outputs.
pub fn run(args: DriveArgs) -> anyhow::Result<ExitCode> {
    quiet_logs();
    let mut cfg = args.settings.config(args.room)?;
    let out = args
        .out
        .unwrap_or_else(|| PathBuf::from(format!("out/drive-{}", args.room)));
    if args.keep_frames {
        cfg.keep_frames = Some(out.join("frames"));
    }
    if let Some(path) = args.record {
        cfg.record = Some(record_settings(path, args.record_max_mib)?);
    }
    let outcome = drive::run(&cfg).context("running the drive")?;
    drive::write_outputs(&outcome, &out).context("writing the drive's outputs")?;
    if let Some(r) = &outcome.recording {
        report_recording(r);
    }
    let s = &outcome.summary;
    if args.json {
        println!("{}", serde_json::to_string_pretty(s)?);
    } else {
        println!(
            "room {}: goals {}/{} ({}), collisions {}, frames {}, {:.1} s simulated, map IoU(free) {}, ended by {}",
            s.room,
            s.goals_reached,
            s.goals_total,
            s.goals_reached_names.join(" "),
            s.collisions,
            s.frames,
            s.sim_time_s,
            s.map_iou_free
                .map_or("n/a".to_string(), |v| format!("{v:.3}")),
            s.ended_by
        );
        if let Some(e) = &s.pose_error {
            println!(
                "pose error of the server's estimate (--odometry {}): {:.3} m after {:.2} m driven ({:.2} %), largest {:.3} m",
                s.odometry, e.final_m, e.distance_m, e.final_pct, e.max_m
            );
        }
        if let Some(l) = &s.latency {
            println!(
                "latency frame->command (client): p50 {:.0} ms, p95 {:.0} ms, max {:.0} ms",
                l.p50_ms, l.p95_ms, l.max_ms
            );
        }
        println!("wrote {}", out.display());
    }
    Ok(ExitCode::SUCCESS)
}

/// One line on stderr for the recording, and a warning when its shadow disagreed.
pub(super) fn report_recording(r: &drive::record::RecordOutcome) {
    let files: Vec<String> = r
        .summary
        .files
        .iter()
        .map(|f| f.display().to_string())
        .collect();
    eprintln!(
        "recorded {} frames to {}",
        r.summary.frames,
        files.join(", ")
    );
    if let Some(seq) = r.first_shadow_differing {
        eprintln!(
            "warning: the recording's shadow session answered {} frames differently from the server (first: seq {seq}); its masks and maps may not be the server's",
            r.shadow_differing
        );
    }
}

#[cfg(test)]
mod tests {
    use super::DriveSettings;
    use clap::Parser;

    #[derive(Parser)]
    struct Cli {
        #[command(flatten)]
        settings: DriveSettings,
    }

    fn settings(args: &[&str]) -> DriveSettings {
        Cli::try_parse_from(std::iter::once("drive").chain(args.iter().copied()))
            .unwrap()
            .settings
    }

    #[test]
    fn the_cue_flags_reach_the_drive_and_are_refused_with_an_outside_server() {
        let plain = settings(&[]).config(1).unwrap();
        assert!(!plain.plane_cue && !plain.learn_room);
        let both = settings(&["--plane-cue", "--learn-room"])
            .config(1)
            .unwrap();
        assert!(both.plane_cue && both.learn_room);
        for flag in ["--plane-cue", "--learn-room"] {
            let err = settings(&["--server", "ws://127.0.0.1:9/v1/stream", flag])
                .config(1)
                .unwrap_err()
                .to_string();
            assert!(err.contains(flag) && err.contains("--server"), "{err}");
        }
    }
}
