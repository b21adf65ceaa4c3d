//! Why pixels within 4 m are invalid, and how coverage and AbsRel respond to the validity
//! thresholds: for choosing the thresholds of [`TriangulationParams`] on simulator data.
//!
//! `cargo run --release -p groundnav-tools --bin validity_sweep -- DATASET [texture fb ...]`
//! (pairs of `min_texture max_fb_error_px` values to try; the defaults are always tried).

use groundnav_core::dataset::Dataset;
use groundnav_depth::eval::{
    DepthSums, MAX_EVAL_DEPTH_M, PairScene, PriorMode, evaluate_pair_scene, score_pair,
};
use groundnav_depth::pair::PairParams;
use groundnav_depth::triangulation::{TriangulationParams, triangulate};
use std::collections::BTreeMap;
use std::error::Error;
use std::path::Path;

fn main() -> Result<(), Box<dyn Error>> {
    let args: Vec<String> = std::env::args().collect();
    let dir = args
        .get(1)
        .ok_or("usage: validity_sweep DATASET [texture fb ...]")?;
    let mut settings = vec![TriangulationParams::default()];
    for pair in args[2..].chunks_exact(2) {
        settings.push(TriangulationParams {
            min_texture: pair[0].parse()?,
            max_fb_error_px: pair[1].parse()?,
            ..TriangulationParams::default()
        });
    }
    let ds = Dataset::open(Path::new(dir))?;
    let opts = PairParams::default();
    let mut totals = vec![DepthSums::default(); settings.len()];
    let mut reasons: BTreeMap<String, usize> = BTreeMap::new();
    let mut near = 0usize;
    for scene in ds.scenes() {
        let pair = PairScene::read(scene)?;
        let (_, mut result) = evaluate_pair_scene(&pair, &opts, PriorMode::FloorMask, None)?;
        let (k, mount, motion, mask) = (pair.intrinsics, pair.mount, pair.motion, &pair.floor);
        let truth = &pair.truth_m;
        let w = result.depth.width();
        for (i, &z) in truth.iter().enumerate() {
            if z > 0.0 && (z as f64) <= MAX_EVAL_DEPTH_M {
                near += 1;
                let v = result.depth.validity(i % w, i / w);
                *reasons.entry(format!("{v:?}")).or_default() += 1;
            }
        }
        for (s, total) in settings.iter().zip(&mut totals) {
            result.depth = triangulate(
                &k,
                &motion,
                &pair.frame0,
                &result.forward,
                Some(&result.backward),
                s,
            )?;
            total.add(&score_pair(
                &k,
                Some(&mount),
                &motion,
                &result,
                truth,
                Some(mask),
            ));
        }
    }
    println!(
        "{dir}: {} scenes, {near} truth pixels within 4 m",
        ds.scenes().len()
    );
    for (r, n) in &reasons {
        println!("  {r:16} {:.3}", *n as f64 / near.max(1) as f64);
    }
    for (s, total) in settings.iter().zip(&totals) {
        let m = total.metrics();
        println!(
            "  texture {:5} fb {:4} px: coverage {:.3} abs_rel {:.4} delta1 {:.3} boundary valid {:.3}",
            s.min_texture,
            s.max_fb_error_px,
            m.coverage,
            m.abs_rel,
            m.delta1,
            m.boundary_valid_fraction
        );
    }
    Ok(())
}
