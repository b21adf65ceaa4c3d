//! `groundnav map --dataset DIR --out DIR [--use-depth]`: an occupancy map of one room from the
//! scenes of a dataset folder taken as a sequence of frames with poses (meta.json) and floor
//! masks (floor0.png). `groundnav map export`: a saved map as ROS map_server's YAML + PGM.

use anyhow::{Context, bail};
use clap::{Args, Subcommand};
use groundnav_core::Plane;
use groundnav_core::dataset::Dataset;
use groundnav_core::grid::OccupancyGrid;
use groundnav_core::ros_map::write_map_server;
use groundnav_depth::floor_geometry::{ColumnParams, FloorMask, column_distances};
use groundnav_depth::mapping::{FrameObservation, LogOddsMap, MapParams, observe_frame};
use groundnav_depth::motion::CameraMotion;
use groundnav_depth::pair::{PairInput, PairParams, depth_from_pair};
use std::path::PathBuf;
use std::process::ExitCode;

/// Arguments of `groundnav map`.
#[derive(Debug, Args)]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
pub struct MapArgs {
    /// Another job on maps.
    #[command(subcommand)]
    pub command: Option<MapCommand>,
    /// A DATASET.md folder whose scenes are frames of one room (meta.json with the camera pose,
    /// floor0.png with the floor mask).
    #[arg(long, required = true)]
    pub dataset: Option<PathBuf>,
    /// Output folder: map.png and map.json (the planner's grid forms), and map.yaml +
    /// map.pgm (ROS map_server's).
    #[arg(long, required = true)]
    pub out: Option<PathBuf>,
    /// Cell size, metres.
    #[arg(long, default_value_t = 0.02)]
    pub resolution: f64,
    /// Largest mapped range, metres.
    #[arg(long, default_value_t = 4.0)]
    pub max_range: f64,
    /// Also compute depth from each scene's frame pair, so that obstacles the flow finds nearer
    /// than the floor boundary (overhangs) are mapped where they are.
    #[arg(long)]
    pub use_depth: bool,
}

/// The subcommands of `groundnav map`.
#[derive(Debug, Subcommand)]
pub enum MapCommand {
    /// Export a saved map as ROS map_server's YAML + PGM (trinary: free 254, occupied 0,
    /// unknown 205, north row first; origin at the south-west corner).
    Export(ExportArgs),
}

/// Arguments of `groundnav map export`.
#[derive(Debug, Args)]
pub struct ExportArgs {
    /// The map: an occupancy grid's JSON (`map.json` of `groundnav map`, `map_built.json` of
    /// `sim drive`) or a recording (`.mcap`, its last map).
    #[arg(value_name = "MAP")]
    pub map: PathBuf,
    /// The YAML to write; the PGM goes beside it with the same stem.
    #[arg(long, default_value = "map.yaml")]
    pub out: PathBuf,
}

/// Runs `groundnav map export`.
fn export(args: ExportArgs) -> anyhow::Result<ExitCode> {
    let is_mcap = args.map.extension().is_some_and(|e| e == "mcap");
    let grid = if is_mcap {
        let rec = groundnav_record::read_files(std::slice::from_ref(&args.map))?;
        rec.last_map()
            .with_context(|| format!("{} holds no map", args.map.display()))?
            .map_err(anyhow::Error::msg)
            .with_context(|| format!("the last map of {}", args.map.display()))?
    } else {
        OccupancyGrid::load_json(&args.map)?
    };
    let pgm = write_map_server(&grid, &args.out)?;
    println!(
        "{}x{} cells of {} m written to {} and {}",
        grid.width(),
        grid.height(),
        grid.resolution_m(),
        args.out.display(),
        pgm.display()
    );
    Ok(ExitCode::SUCCESS)
}

/// Runs `groundnav map`.
pub fn run(args: MapArgs) -> anyhow::Result<ExitCode> {
    if let Some(MapCommand::Export(e)) = args.command {
        return export(e);
    }
    let (Some(dataset), Some(out)) = (args.dataset, args.out) else {
        bail!("--dataset and --out are required");
    };
    if !(args.resolution > 0.0 && args.max_range > 0.0) {
        bail!("--resolution and --max-range must be positive");
    }
    let ds = Dataset::open(&dataset)
        .with_context(|| format!("opening dataset {}", dataset.display()))?;
    let opts = MapParams {
        resolution_m: args.resolution,
        max_range_m: args.max_range,
        ..MapParams::default()
    };
    let mut frames: Vec<(FrameObservation, groundnav_core::camera::Pose2)> = Vec::new();
    for scene in ds.scenes() {
        let meta = scene.meta()?;
        let (k, mount, pose) = (meta.intrinsics(), meta.mount(), meta.pose());
        let mask = FloorMask::from_gray(&scene.floor0()?);
        let depth = if args.use_depth {
            let t = meta
                .translation_m()
                .with_context(|| format!("scene {}: no baseline in meta.json", scene.name()))?;
            let (f0, f1) = (
                Plane::from_rgb(&scene.frame0()?),
                Plane::from_rgb(&scene.frame1()?),
            );
            let input = PairInput {
                frame0: &f0,
                frame1: &f1,
                intrinsics: k,
                motion: CameraMotion::translation(t),
                mount: Some(mount),
                floor: Some(&mask),
            };
            Some(depth_from_pair(&input, &PairParams::default())?.depth)
        } else {
            None
        };
        let cols = column_distances(&k, &mount, &mask, depth.as_ref(), &ColumnParams::default());
        frames.push((observe_frame(&k, &mount, &mask, &cols, &opts), pose));
    }
    // The map covers everything seen, with a margin.
    let mut bb = [
        f64::INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::NEG_INFINITY,
    ];
    for (obs, pose) in &frames {
        for p in obs.free.iter().chain(&obs.occupied) {
            let [x, y] = pose.to_world(p.forward_m, p.left_m);
            bb = [bb[0].min(x), bb[1].min(y), bb[2].max(x), bb[3].max(y)];
        }
    }
    if !bb[0].is_finite() {
        bail!("no scene of {} shows any floor", dataset.display());
    }
    let m = 0.2;
    let mut map = LogOddsMap::covering(bb[0] - m, bb[1] - m, bb[2] + m, bb[3] + m, opts)?;
    for (obs, pose) in &frames {
        map.integrate(obs, pose);
    }
    let grid = map.to_grid();
    std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
    grid.to_image()
        .save(out.join("map.png"))
        .with_context(|| "writing map.png")?;
    grid.save_json(&out.join("map.json"))?;
    write_map_server(&grid, &out.join("map.yaml"))?;
    let (free, occ, unknown) = grid.counts();
    println!(
        "map of {} frames: {}x{} cells of {} m ({free} free, {occ} occupied, {unknown} unknown) written to {}",
        frames.len(),
        grid.width(),
        grid.height(),
        args.resolution,
        out.display()
    );
    Ok(ExitCode::SUCCESS)
}
