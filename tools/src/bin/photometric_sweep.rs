//! How coverage and AbsRel respond to the photometric thresholds of [`TriangulationParams`]
//! (`min_photometric_margin`, `max_photometric_residual`): for choosing them on simulator data.
//!
//! `cargo run --release -p groundnav-tools --bin photometric_sweep -- DATASET [MASKS]
//! [margin residual shift radius ...]`: `MASKS` is a folder of predicted floor masks
//! `MASKS/<scene>/frame0.png` (as written by `groundnav segment --out MASKS/<scene>`) used for
//! the prior instead of the scene's true `floor0.png` (`-` for the true mask); then
//! quadruples of `min_photometric_margin max_photometric_residual photometric_shift_px
//! photometric_radius` to try (grey levels or `off`, grey levels, pixels, pixels). Without the
//! photometric check and with it at the default thresholds are always tried.

use groundnav_core::dataset::Dataset;
use groundnav_depth::eval::{DepthSums, PairScene, PriorMode, evaluate_pair_scene, score_pair};
use groundnav_depth::floor_geometry::FloorMask;
use groundnav_depth::pair::PairParams;
use groundnav_depth::triangulation::{TriangulationParams, triangulate_checked};
use std::error::Error;
use std::path::Path;

fn main() -> Result<(), Box<dyn Error>> {
    let args: Vec<String> = std::env::args().collect();
    let usage = "usage: photometric_sweep DATASET [MASKS|-] [margin residual shift radius ...]";
    let dir = args.get(1).ok_or(usage)?;
    let masks = args.get(2).filter(|m| m.as_str() != "-");
    let checked = TriangulationParams {
        photometric_check: true,
        ..TriangulationParams::default()
    };
    let mut settings = vec![
        TriangulationParams {
            photometric_check: false,
            ..TriangulationParams::default()
        },
        checked,
    ];
    for pair in args.get(3..).unwrap_or_default().chunks_exact(4) {
        settings.push(TriangulationParams {
            min_photometric_margin: match pair[0].as_str() {
                "off" => None,
                m => Some(m.parse()?),
            },
            max_photometric_residual: pair[1].parse()?,
            photometric_shift_px: pair[2].parse()?,
            photometric_radius: pair[3].parse()?,
            ..checked
        });
    }
    let ds = Dataset::open(Path::new(dir))?;
    let opts = PairParams::default();
    let mut totals = vec![DepthSums::default(); settings.len()];
    for scene in ds.scenes() {
        let predicted = match masks {
            Some(m) => {
                let path = Path::new(m).join(scene.name()).join("frame0.png");
                Some(FloorMask::from_gray(&image::open(path)?.to_luma8()))
            }
            None => None,
        };
        let pair = PairScene::read(scene)?;
        let (_, mut result) =
            evaluate_pair_scene(&pair, &opts, PriorMode::FloorMask, predicted.as_ref())?;
        let (k, mount, motion, mask) = (pair.intrinsics, pair.mount, pair.motion, &pair.floor);
        for (s, total) in settings.iter().zip(&mut totals) {
            result.depth = triangulate_checked(
                &k,
                &motion,
                (&pair.frame0, &pair.frame1),
                &result.forward,
                Some(&result.backward),
                s,
            )?;
            // The floor-boundary columns read the depth: recompute them.
            result.columns = Some(groundnav_depth::floor_geometry::column_distances(
                &k,
                &mount,
                predicted.as_ref().unwrap_or(mask),
                Some(&result.depth),
                &opts.columns,
            ));
            total.add(&score_pair(
                &k,
                Some(&mount),
                &motion,
                &result,
                &pair.truth_m,
                Some(mask),
            ));
        }
    }
    println!("{dir}: {} scenes", ds.scenes().len());
    for (s, total) in settings.iter().zip(&totals) {
        let m = total.metrics();
        println!(
            "  check {:5} margin {:?} residual {:8} shift {:3} radius {:2}: coverage {:.3} abs_rel {:.4} delta1 {:.3} boundary valid {:.3}",
            s.photometric_check,
            s.min_photometric_margin,
            s.max_photometric_residual,
            s.photometric_shift_px,
            s.photometric_radius,
            m.coverage,
            m.abs_rel,
            m.delta1,
            m.boundary_valid_fraction
        );
    }
    Ok(())
}
