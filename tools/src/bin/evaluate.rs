//! Trains on one DATASET.md folder and evaluates on others, printing per-scene IoU, the
//! ablations, the means per configuration, and writing overlays of every test scene.
//!
//! `cargo run --release -p groundnav-tools --bin evaluate -- TRAIN_DIR MODELS_OUT OVERLAY_DIR TEST_DIR...`
//! (if MODELS_OUT exists it is loaded instead of training).

use groundnav_core::dataset::Dataset;
use groundnav_segment::{
    Models, PipelineParams, Segmenter, TrainParams, UnaryModel, dataset_samples, draw_line,
    evaluate_frame, tint_mask, train,
};
use std::path::Path;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.len() < 4 {
        return Err("usage: evaluate TRAIN_DIR MODELS_OUT OVERLAY_DIR TEST_DIR...".into());
    }
    let (train_dir, models_out, overlay_dir) = (&args[0], Path::new(&args[1]), Path::new(&args[2]));
    std::fs::create_dir_all(overlay_dir)?;
    let params = PipelineParams::default();
    let models = if models_out.exists() {
        Models::load(models_out)?
    } else {
        let t = std::time::Instant::now();
        let set = dataset_samples(
            Path::new(train_dir),
            &params,
            groundnav_segment::FeatureSet::Report,
            &|| {},
        )?;
        println!(
            "collected {} superpixels from {} images in {:.1} s",
            set.len(),
            set.images,
            t.elapsed().as_secs_f64()
        );
        let m = train(&set, &TrainParams::default(), vec![train_dir.clone()])?;
        println!(
            "trained in {:.1} s: {:?}",
            t.elapsed().as_secs_f64(),
            m.metadata
        );
        m.save(models_out)?;
        m
    };
    let configs = [
        ("faithful", UnaryModel::GroundOnly, false),
        ("ratio", UnaryModel::LikelihoodRatio, false),
        ("adaptive-k", UnaryModel::GroundOnly, true),
        ("ratio+adaptive-k", UnaryModel::LikelihoodRatio, true),
    ];
    for test_dir in &args[3..] {
        let ds = Dataset::open(Path::new(test_dir))?;
        for (name, unary, adaptive) in configs {
            let mut p = params.clone();
            p.cut.unary = unary;
            p.cut.adaptive_k = adaptive;
            let mut seg = Segmenter::new(models.clone(), p)?;
            let mut sums = [0f64; 7];
            let mut times = Vec::new();
            for scene in ds.scenes() {
                let frame = scene.frame0()?;
                let floor = scene.floor0()?;
                let (e, s) = evaluate_frame(&mut seg, &frame, &floor)?;
                let c1 = e.cuts.first().map_or(0.0, |c| c.iou);
                let c2 = e.cuts.last().map_or(0.0, |c| c.iou);
                let vals = [
                    e.wa_only.iou,
                    e.wb_only.iou,
                    e.wc_only.iou,
                    e.generic.iou,
                    c1,
                    c2,
                    e.final_mask.iou,
                ];
                for (a, v) in sums.iter_mut().zip(vals) {
                    *a += v;
                }
                times.push(e.total_ms);
                let t = &s.timings;
                if name == "ratio" {
                    println!(
                        "  timings ms: slic {:.1} features {:.1} svm+kde {:.1} geometry {:.1} gmm {:?} cut {:?} total {:.1}",
                        t.slic_ms,
                        t.features_ms,
                        t.svm_kde_ms,
                        t.geometry_ms,
                        t.gmm_ms,
                        t.cut_ms,
                        t.total_ms
                    );
                }
                if name == "faithful" || name == "ratio" {
                    println!(
                        "{test_dir} {name} scene {}: Wa {:.3} Wb {:.3} Wc {:.3} generic {:.3} cut1 {:.3} cut2 {:.3} final {:.3} (P {:.3} R {:.3} BF {:.3}) fallbacks {:?} {:.0} ms",
                        scene.name(),
                        vals[0],
                        vals[1],
                        vals[2],
                        vals[3],
                        vals[4],
                        vals[5],
                        vals[6],
                        e.final_mask.precision,
                        e.final_mask.recall,
                        e.final_mask.boundary_f,
                        s.rounds.iter().map(|r| r.fallback).collect::<Vec<_>>(),
                        e.total_ms
                    );
                    let mut o = frame.clone();
                    tint_mask(&mut o, &s.mask, [0, 255, 0], 0.45);
                    let wrong: Vec<bool> = s
                        .mask
                        .iter()
                        .zip(floor.as_raw())
                        .map(|(&m, &f)| m != (f > 127))
                        .collect();
                    tint_mask(&mut o, &wrong, [255, 0, 0], 0.35);
                    for x in 0..s.width as usize {
                        let y = s.free_space_rows[x] as f64;
                        draw_line(&mut o, [x as f64, y], [x as f64, y], [255, 255, 0]);
                    }
                    let tag = Path::new(test_dir)
                        .file_name()
                        .map(|s| s.to_string_lossy().to_string())
                        .unwrap_or_default();
                    o.save(overlay_dir.join(format!("{tag}-{}-{name}.png", scene.name())))?;
                }
            }
            let n = ds.scenes().len() as f64;
            times.sort_by(f64::total_cmp);
            println!(
                "== {test_dir} [{name}] mean IoU over {n} scenes: Wa {:.3} Wb {:.3} Wc {:.3} generic {:.3} cut1 {:.3} cut2 {:.3} final {:.3}; median total {:.1} ms",
                sums[0] / n,
                sums[1] / n,
                sums[2] / n,
                sums[3] / n,
                sums[4] / n,
                sums[5] / n,
                sums[6] / n,
                times[times.len() / 2]
            );
        }
    }
    Ok(())
}
