//! `groundnav depth FRAME0 FRAME1 --baseline 0.10 [--direction right] [--intrinsics meta.json]
//! [--distortion MODEL:K1,K2,..] [--floor MASK] --out DIR [--json]`: depth of FRAME0 from the
//! pair by Farneback flow.

use anyhow::{Context, bail};
use clap::Args;
use groundnav_core::Plane;
use groundnav_core::camera::{CameraMount, Intrinsics};
use groundnav_core::dataset::{SceneMeta, direction_vector};
use groundnav_core::image_io::{DecodeLimits, read_file};
use groundnav_core::lens::Distortion;
use groundnav_depth::floor_geometry::FloorMask;
use groundnav_depth::flow::flow_picture;
use groundnav_depth::motion::CameraMotion;
use groundnav_depth::pair::{PairInput, PairParams, PriorCheck, depth_from_pair};
use groundnav_depth::pictures::{depth_picture, validity_picture};
use std::path::PathBuf;
use std::process::ExitCode;

/// Arguments of `groundnav depth`.
#[derive(Debug, Args)]
pub struct DepthArgs {
    /// The first frame (JPEG or PNG); depth is computed for this one.
    pub frame0: PathBuf,
    /// The second frame, after the camera moved.
    pub frame1: PathBuf,
    /// Length of the camera's move between the frames, metres.
    #[arg(long)]
    pub baseline: f64,
    /// Direction of the move in the camera's own frame: right, left, up, down, forward, backward.
    #[arg(long, default_value = "right")]
    pub direction: String,
    /// Camera intrinsics and mount: a DATASET.md meta.json (default: the Raspberry Pi camera,
    /// 62 degrees, scaled to the frame size, and no mount).
    #[arg(long)]
    pub intrinsics: Option<PathBuf>,
    /// Lens distortion of the frames, `radial_tangential:k1,k2,p1,p2[,k3]` or
    /// `fisheye:k1,k2,k3,k4` (OpenCV's coefficients; replaces a `distortion` in the meta.json).
    /// Default: the meta.json's, else none (a pinhole camera). Pixels are undistorted where
    /// they are back-projected; the frames are not resampled.
    #[arg(long, value_parser = parse_distortion)]
    pub distortion: Option<Distortion>,
    /// Floor mask of FRAME0 (8-bit, 255 = floor), for the floor-boundary distances.
    #[arg(long)]
    pub floor: Option<PathBuf>,
    /// Output folder: depth.png (16-bit mm), depth_colour.png, flow.png, validity.png,
    /// columns.json.
    #[arg(long)]
    pub out: PathBuf,
    /// Also mark pixels invalid whose warped photometric residual (7x7 mean) exceeds 10 grey
    /// levels (off by default).
    #[arg(long)]
    pub photometric_check: bool,
    /// Keep the pixels whose flow the prior decides rather than the frames. By default the
    /// forward flow is found again from a prior with the walls a fifth nearer; pixels whose two
    /// flows stay apart (each at its own prior) are invalid unless they stand within 0.175 of
    /// the image width of a column whose floor boundary the measured pixels confirm (docs/experiments/depth.md
    /// has what it does on each set).
    #[arg(long)]
    pub no_prior_check: bool,
    /// Print the floor-boundary distances per column as JSON on stdout.
    #[arg(long)]
    pub json: bool,
}

/// `--distortion`'s value.
pub fn parse_distortion(text: &str) -> Result<Distortion, String> {
    Distortion::parse(text)
}

/// Runs `groundnav depth`.
pub fn run(args: DepthArgs) -> anyhow::Result<ExitCode> {
    let limits = DecodeLimits::default();
    let f0 = read_file(&args.frame0, &limits)
        .with_context(|| format!("reading {}", args.frame0.display()))?;
    let f1 = read_file(&args.frame1, &limits)
        .with_context(|| format!("reading {}", args.frame1.display()))?;
    if f0.width() != f1.width() || f0.height() != f1.height() {
        bail!(
            "the frames differ in size: {}x{} and {}x{}",
            f0.width(),
            f0.height(),
            f1.width(),
            f1.height()
        );
    }
    let (k, mount): (Intrinsics, Option<CameraMount>) = match &args.intrinsics {
        Some(path) => {
            let text = std::fs::read_to_string(path)
                .with_context(|| format!("reading {}", path.display()))?;
            let meta = SceneMeta::from_json(&text)
                .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
            let k = meta.intrinsics();
            (k.scaled_to(f0.width(), f0.height()), Some(meta.mount()))
        }
        None => (
            Intrinsics::raspberry_pi_640x480().scaled_to(f0.width(), f0.height()),
            None,
        ),
    };
    let k = match args.distortion {
        Some(d) => k.with_distortion(d),
        None => k,
    };
    k.validate()
        .map_err(|e| anyhow::anyhow!("the camera does not fit the frames: {e}"))?;
    if !(args.baseline.is_finite() && args.baseline > 0.0) {
        bail!(
            "--baseline must be a positive number of metres, got {}",
            args.baseline
        );
    }
    let Some(dir) = direction_vector(&args.direction) else {
        bail!(
            "--direction {:?} is not one of right, left, up, down, forward, backward",
            args.direction
        );
    };
    let motion = CameraMotion::translation(dir.map(|d| d * args.baseline));
    let mask = match &args.floor {
        Some(p) => {
            let m = read_file(p, &limits)
                .with_context(|| format!("reading {}", p.display()))?
                .to_luma8();
            if m.dimensions() != (f0.width(), f0.height()) {
                bail!(
                    "the floor mask {} is {}x{}, the frames {}x{}",
                    p.display(),
                    m.width(),
                    m.height(),
                    f0.width(),
                    f0.height()
                );
            }
            Some(FloorMask::from_gray(&m))
        }
        None => None,
    };
    let (p0, p1) = (
        Plane::from_rgb(&f0.to_rgb8()),
        Plane::from_rgb(&f1.to_rgb8()),
    );
    let input = PairInput {
        frame0: &p0,
        frame1: &p1,
        intrinsics: k,
        motion,
        mount,
        floor: mask.as_ref(),
    };
    let t = std::time::Instant::now();
    let mut opts = PairParams::default();
    opts.triangulation.photometric_check = args.photometric_check;
    opts.prior_check = (!args.no_prior_check).then(PriorCheck::default);
    let result = depth_from_pair(&input, &opts)?;
    let elapsed = t.elapsed();
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    let save = |name: &str, r: Result<(), image::ImageError>| -> anyhow::Result<()> {
        r.with_context(|| format!("writing {}", args.out.join(name).display()))
    };
    save(
        "depth.png",
        result
            .depth
            .to_millimetres()
            .save(args.out.join("depth.png")),
    )?;
    save(
        "depth_colour.png",
        depth_picture(&result.depth, 4.0).save(args.out.join("depth_colour.png")),
    )?;
    save(
        "flow.png",
        flow_picture(&result.forward, 0.0).save(args.out.join("flow.png")),
    )?;
    save(
        "validity.png",
        validity_picture(&result.depth).save(args.out.join("validity.png")),
    )?;
    let columns = serde_json::json!({
        "valid_fraction": result.depth.valid_fraction(),
        "seconds": elapsed.as_secs_f64(),
        "columns": result.columns,
    });
    std::fs::write(
        args.out.join("columns.json"),
        serde_json::to_string_pretty(&columns)?,
    )
    .with_context(|| format!("writing {}", args.out.join("columns.json").display()))?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&columns)?);
    } else {
        println!(
            "depth of {} written to {}: {:.1} % of pixels valid, {:.0} ms{}",
            args.frame0.display(),
            args.out.display(),
            100.0 * result.depth.valid_fraction(),
            elapsed.as_secs_f64() * 1000.0,
            if result.columns.is_none() {
                " (no floor distances: give --intrinsics meta.json and --floor)"
            } else {
                ""
            }
        );
    }
    Ok(ExitCode::SUCCESS)
}
