//! Times the two cuts of the segmentation pipeline on real frames with a stand-in for the
//! pipeline's colour model: a diagonal Gaussian fitted to the truth floor for the first cut,
//! re-fitted to the first cut's source side for the second cut (as the GMM iteration does).
//!
//! Input: a directory of `NNN.ppm` frames with `NNN.floor.ppm` masks (white = floor), e.g.
//! made from ../shared/datasets/blender-dev with `convert scenes/000/frame0.png ppm:- >
//! 000.ppm` and `convert scenes/000/floor0.png ppm:- > 000.floor.ppm`.
//!
//! `cargo run --release -p groundnav-tools --bin real_frames -- DIR`

#[path = "../../../crates/groundnav-maxflow/benches/energy/mod.rs"]
mod energy;

use std::time::Instant;

use groundnav_maxflow::{Algorithm, GridGraph};

fn ms(t: Instant) -> f64 {
    t.elapsed().as_secs_f64() * 1e3
}

fn main() -> Result<(), String> {
    let dir = std::env::args()
        .nth(1)
        .ok_or("usage: real_frames DIR [--half]")?;
    let halve = std::env::args().any(|a| a == "--half");
    let mut names: Vec<_> = std::fs::read_dir(&dir)
        .map_err(|e| format!("{dir}: {e}"))?
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().to_string())
        .filter(|n| n.ends_with(".ppm") && !n.ends_with(".floor.ppm"))
        .collect();
    names.sort();
    for name in names {
        let stem = name.trim_end_matches(".ppm");
        let path = std::path::Path::new(&dir);
        let f = energy::frame_from_ppm(&path.join(&name), &path.join(format!("{stem}.floor.ppm")))?;
        let f = if halve { energy::half(&f) } else { f };
        let fraction = f.floor.iter().filter(|&&b| b).count() as f64 / f.floor.len() as f64;
        let floor_model = energy::ColourModel::fit(&f, &f.floor);
        let not_floor: Vec<bool> = f.floor.iter().map(|b| !b).collect();
        let other_model = energy::ColourModel::fit(&f, &not_floor);
        type Make<'a> = Box<dyn Fn(&energy::ColourModel) -> energy::Energy + 'a>;
        let variants: [(&str, Make); 3] = [
            (
                "seed-strong",
                Box::new(|m| energy::seed_energy_with_model(&f, m, fraction, 50.0, 1000.0, false)),
            ),
            (
                "seed-normalised",
                Box::new(|m| energy::seed_energy_with_model(&f, m, fraction, 50.0, 1000.0, true)),
            ),
            (
                "contrast",
                Box::new(|m| energy::contrast_energy_with_models(&f, m, &other_model, 50.0)),
            ),
        ];
        for (variant, make) in &variants {
            let q1 = energy::quantize(&f, &make(&floor_model), 100.0);
            for algorithm in [
                Algorithm::BoykovKolmogorov,
                Algorithm::Ibfs,
                Algorithm::CapacityScaling,
                Algorithm::PushRelabel,
                Algorithm::Auto,
            ] {
                let mut g = GridGraph::<i32>::new(f.width, f.height).map_err(|e| e.to_string())?;
                let t = Instant::now();
                energy::load(&mut g, &q1);
                let load = ms(t);
                let t = Instant::now();
                g.maxflow_with(algorithm);
                let first = ms(t);
                let acc1 = energy::accuracy(&g, &f);
                let stats1 = g.stats();
                // Re-fit the floor model to the first cut's source side.
                let mask = g.source_mask();
                let refit = energy::ColourModel::fit(&f, &mask);
                let q2 = energy::quantize(&f, &make(&refit), 100.0);
                let mut fresh = g.clone();
                let mut parallel = g.clone();
                let t = Instant::now();
                g.set_all_tweights(&q2.source, &q2.sink)
                    .map_err(|e| e.to_string())?;
                g.maxflow_reuse_with(algorithm);
                let reuse = ms(t);
                let t = Instant::now();
                fresh.clear();
                energy::load(&mut fresh, &q2);
                fresh.maxflow_with(algorithm);
                let second_fresh = ms(t);
                let t = Instant::now();
                parallel.clear();
                energy::load(&mut parallel, &q2);
                parallel.maxflow_parallel(2, algorithm);
                let second_parallel = ms(t);
                assert_eq!(g.flow(), fresh.flow());
                assert_eq!(g.flow(), parallel.flow());
                assert_eq!(g.source_mask(), fresh.source_mask());
                println!(
                    "{stem} {variant:16} {algorithm:?}: load {load:.1} ms, cut 1 {first:.1} ms (pixel accuracy {acc1:.3}, {stats1:?}); \
                     cut 2: reuse {reuse:.1} ms | fresh {second_fresh:.1} ms | 2 bands {second_parallel:.1} ms (accuracy {:.3})",
                    energy::accuracy(&g, &f)
                );
            }
        }
    }
    Ok(())
}
