//! `groundnav map --dataset DIR --out DIR [--use-depth]`: an occupancy map of one room from the
//! scenes of a dataset folder taken as a sequence of frames with poses (meta.json) and floor
//! masks (floor0.png).

use anyhow::{Context, bail};
use clap::Args;
use groundnav_core::Plane;
use groundnav_core::dataset::Dataset;
use groundnav_depth::floor_geometry::{ColumnParams, FloorMask, column_distances};
use groundnav_depth::mapping::{FrameObservation, LogOddsMap, MapParams, observe_frame};
use groundnav_depth::motion::CameraMotion;
use groundnav_depth::pair::{PairInput, PairParams, depth_from_pair};
use std::path::PathBuf;
use std::process::ExitCode;

/// Arguments of `groundnav map`.
#[derive(Debug, Args)]
pub struct MapArgs {
    /// A DATASET.md folder whose scenes are frames of one room (meta.json with the camera pose,
    /// floor0.png with the floor mask).
    #[arg(long)]
    pub dataset: PathBuf,
    /// Output folder: map.png and map.json (the planner's grid forms).
    #[arg(long)]
    pub out: PathBuf,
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

/// Runs `groundnav map`.
pub fn run(args: MapArgs) -> anyhow::Result<ExitCode> {
    if !(args.resolution > 0.0 && args.max_range > 0.0) {
        bail!("--resolution and --max-range must be positive");
    }
    let ds = Dataset::open(&args.dataset)
        .with_context(|| format!("opening dataset {}", args.dataset.display()))?;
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
        bail!("no scene of {} shows any floor", args.dataset.display());
    }
    let m = 0.2;
    let mut map = LogOddsMap::covering(bb[0] - m, bb[1] - m, bb[2] + m, bb[3] + m, opts)?;
    for (obs, pose) in &frames {
        map.integrate(obs, pose);
    }
    let grid = map.to_grid();
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    grid.to_image()
        .save(args.out.join("map.png"))
        .with_context(|| "writing map.png")?;
    grid.save_json(&args.out.join("map.json"))?;
    let (free, occ, unknown) = grid.counts();
    println!(
        "map of {} frames: {}x{} cells of {} m ({free} free, {occ} occupied, {unknown} unknown) written to {}",
        frames.len(),
        grid.width(),
        grid.height(),
        args.resolution,
        args.out.display()
    );
    Ok(ExitCode::SUCCESS)
}
