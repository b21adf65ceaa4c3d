//! `groundnav sim dataset` and `groundnav sim render`.

use anyhow::{Context, bail};
use clap::Subcommand;
use groundnav_core::camera::{CameraMount, CameraPose, Intrinsics, Pose2};
use groundnav_core::dataset::write_scene;
use groundnav_sim::Simulator;
use groundnav_sim::render::RenderParams;
use groundnav_sim::rng::Rng;
use groundnav_sim::scene::{
    View, depth_to_mm, generate_scene_for, generate_sequence, place_camera,
};
use groundnav_sim::small_robot::{generate_small_robot_scene, small_robot_simulator};
use indicatif::{ProgressBar, ProgressStyle};
use std::path::PathBuf;
use std::process::ExitCode;

/// Simulator subcommands.
#[derive(Debug, Subcommand)]
pub enum SimCommand {
    /// Write N scenes in the DATASET.md format (byte-identical for the same seed).
    Dataset {
        /// Seed of the whole dataset.
        #[arg(long)]
        seed: u64,
        /// Number of scenes.
        #[arg(long)]
        count: u64,
        /// Output folder (scenes go to OUT/scenes/000, 001, ...).
        #[arg(long)]
        out: PathBuf,
        /// Index of the first scene (to extend a dataset).
        #[arg(long, default_value_t = 0)]
        first: u64,
        /// Which views the cameras prefer: `into-room` (at least 1.2 m of free floor ahead)
        /// or `near-obstacle` (a wall or obstacle 0.25–1.0 m ahead, as a driving car sees).
        #[arg(long, value_enum, default_value_t = ViewArg::IntoRoom)]
        view: ViewArg,
        /// What the scenes look like: `classic` (the car camera of the project's own rooms) or
        /// `small-robot` (the floors, clutter, cameras 5–30 cm high, lenses and camera looks of
        /// real small robots; see `groundnav_sim::small_robot`).
        #[arg(long, value_enum, default_value_t = StyleArg::Classic)]
        style: StyleArg,
    },
    /// Write a drive through one room: N scenes from consecutive poses, in the DATASET.md format
    /// (for `groundnav map`).
    Sequence {
        /// Seed of the room.
        #[arg(long)]
        room: u64,
        /// Number of frames.
        #[arg(long, default_value_t = 20)]
        count: u64,
        /// Distance driven between frames, metres.
        #[arg(long, default_value_t = 0.25)]
        step_m: f64,
        /// Output folder (scenes go to OUT/scenes/000, 001, ...).
        #[arg(long)]
        out: PathBuf,
    },
    /// Drive a simulated car through a room in closed loop with a real server: trajectory,
    /// built and true maps, summary (see `groundnav::drive`).
    Drive(Box<super::drive::DriveArgs>),
    /// Render one view of one room: frame.png, floor.png, depth.png (mm) and map.png.
    Render {
        /// Seed of the room.
        #[arg(long)]
        room: u64,
        /// Camera position x in room metres (default: a random free spot).
        #[arg(long, requires = "y")]
        x: Option<f64>,
        /// Camera position y in room metres.
        #[arg(long, requires = "x")]
        y: Option<f64>,
        /// Heading in degrees (forward is (cos yaw, sin yaw)).
        #[arg(long, default_value_t = 0.0)]
        yaw_deg: f64,
        /// Camera height above the floor, metres.
        #[arg(long, default_value_t = 0.1)]
        height_m: f64,
        /// Downward pitch, degrees.
        #[arg(long, default_value_t = 8.0)]
        pitch_deg: f64,
        /// Sensor noise standard deviation in 8-bit levels.
        #[arg(long, default_value_t = 1.5)]
        noise: f32,
        /// Whose room: `classic` or `small-robot` (the room of that seed with a small robot's
        /// floor, clutter and door thresholds; the camera stays the one given here).
        #[arg(long, value_enum, default_value_t = StyleArg::Classic)]
        style: StyleArg,
        /// Output folder.
        #[arg(long)]
        out: PathBuf,
    },
}

/// Runs a simulator subcommand.
pub fn run(cmd: SimCommand) -> anyhow::Result<ExitCode> {
    let k = Intrinsics::raspberry_pi_640x480();
    match cmd {
        SimCommand::Drive(args) => super::drive::run(*args),
        SimCommand::Dataset {
            seed,
            count,
            out,
            first,
            view,
            style,
        } => {
            if count == 0 {
                bail!("--count must be at least 1");
            }
            let scenes = out.join("scenes");
            std::fs::create_dir_all(&scenes)
                .with_context(|| format!("creating {}", scenes.display()))?;
            let bar = ProgressBar::new(count);
            bar.set_style(
                ProgressStyle::with_template("{bar:40} {pos}/{len} scenes {elapsed} (eta {eta})")
                    .expect("valid template"),
            );
            for index in first..first + count {
                let scene = match style {
                    StyleArg::Classic => generate_scene_for(seed, index, &k, view.into()),
                    StyleArg::SmallRobot => generate_small_robot_scene(seed, index, view.into()),
                };
                let dir = scenes.join(format!("{index:03}"));
                write_scene(&dir, &scene.data)
                    .with_context(|| format!("writing scene {}", dir.display()))?;
                bar.inc(1);
            }
            bar.finish_and_clear();
            println!("wrote {count} scenes to {}", scenes.display());
            Ok(ExitCode::SUCCESS)
        }
        SimCommand::Sequence {
            room,
            count,
            step_m,
            out,
        } => {
            if count == 0 {
                bail!("--count must be at least 1");
            }
            if !(step_m > 0.0 && step_m <= 2.0) {
                bail!("--step-m must be between 0 and 2 metres, got {step_m}");
            }
            let scenes = out.join("scenes");
            std::fs::create_dir_all(&scenes)
                .with_context(|| format!("creating {}", scenes.display()))?;
            for (index, scene) in generate_sequence(room, count, step_m, &k)
                .into_iter()
                .enumerate()
            {
                let dir = scenes.join(format!("{index:03}"));
                write_scene(&dir, &scene.data)
                    .with_context(|| format!("writing scene {}", dir.display()))?;
            }
            println!(
                "wrote a {count}-frame drive through room {room} to {}",
                scenes.display()
            );
            Ok(ExitCode::SUCCESS)
        }
        SimCommand::Render {
            room,
            x,
            y,
            yaw_deg,
            height_m,
            pitch_deg,
            noise,
            style,
            out,
        } => {
            if !(0.01..=2.0).contains(&height_m) {
                bail!("--height-m must be between 0.01 and 2 metres, got {height_m}");
            }
            if !(-60.0..=60.0).contains(&pitch_deg) {
                bail!("--pitch-deg must be between -60 and 60 degrees, got {pitch_deg}");
            }
            let sim = match style {
                StyleArg::Classic => Simulator::new(room),
                StyleArg::SmallRobot => small_robot_simulator(room),
            };
            let map = sim.occupancy_map();
            let cam = match (x, y) {
                (Some(x), Some(y)) => {
                    if !sim.room.contains(x as f32, y as f32) {
                        bail!(
                            "({x}, {y}) is outside room {room} (bounding box {:.2} x {:.2} m)",
                            sim.room.extent[0],
                            sim.room.extent[1]
                        );
                    }
                    CameraPose {
                        pose: Pose2::new(x, y, yaw_deg.to_radians()),
                        mount: CameraMount {
                            height_m,
                            pitch_rad: pitch_deg.to_radians(),
                        },
                    }
                }
                _ => place_camera(&mut Rng::derive(room, 0xCA3E), &sim.room, &map),
            };
            let frame = sim.render(
                &cam,
                &k,
                &RenderParams {
                    noise_sigma: noise,
                    noise_seed: room,
                    ..RenderParams::default()
                },
            );
            std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
            frame.rgb.save(out.join("frame.png"))?;
            frame.floor.save(out.join("floor.png"))?;
            depth_to_mm(&frame.depth_m, k.width, k.height).save(out.join("depth.png"))?;
            map.save(out.join("map.png"))?;
            println!(
                "room {room}: camera at ({:.2}, {:.2}) m, yaw {:.1} deg, height {:.3} m, pitch {:.1} deg; wrote {}",
                cam.pose.x,
                cam.pose.y,
                cam.pose.yaw.to_degrees(),
                cam.mount.height_m,
                cam.mount.pitch_rad.to_degrees(),
                out.display()
            );
            Ok(ExitCode::SUCCESS)
        }
    }
}

/// `--style`: what a dataset's scenes look like.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum StyleArg {
    /// The project's own rooms through a clean 62° car camera at 640x480.
    Classic,
    /// Real small robots' floors, clutter, cameras and looks.
    SmallRobot,
}

/// `--view`: which views a dataset's cameras prefer.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ViewArg {
    /// At least 1.2 m of free floor ahead.
    IntoRoom,
    /// A wall or obstacle 0.25–1.0 m ahead.
    NearObstacle,
}

impl From<ViewArg> for View {
    fn from(v: ViewArg) -> Self {
        match v {
            ViewArg::IntoRoom => View::IntoRoom,
            ViewArg::NearObstacle => View::NearObstacle,
        }
    }
}
