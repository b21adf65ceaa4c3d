//! Runs one stage many times on one thread, for instruction counts under callgrind:
//!
//! ```sh
//! cargo build --release -p groundnav-tools --bin stage_profile
//! valgrind --tool=callgrind --toggle-collect='*stage_profile*run_stage*' \
//!     target/release/stage_profile features FRAME.png 3
//! ```
//!
//! Stages: `features` (the 41 features incl. the Gabor bank), `geometry` (Canny + Hough +
//! polygon + Wc, as in the pipeline), `segment` (the whole pipeline with
//! `models/segment-models.json`; an optional 4th argument sets the cut's `k`), `segment-all`
//! (the same run, its checksum covering every output of the segmentation: mask, labels, the
//! three cues, fused scores, generic and cut masks, cut rounds, edges, segments, polygon,
//! free-space rows, ground fraction). The stage runs inside a one-thread rayon pool, so all
//! of its work is on one stack and `--toggle-collect` counts exactly the stage. Prints a
//! checksum of the output so that two builds can be compared for identical results.

use groundnav_segment::{
    GeometryParams, HoughWorkspace, Models, PipelineParams, Segmenter, SlicParams, Superpixels,
    compute_features, geometry_cue, slic,
};
use image::RgbImage;

#[inline(never)]
fn run_stage(
    stage: &str,
    img: &RgbImage,
    sp: &Superpixels,
    ws: &mut HoughWorkspace,
    seg: &mut Option<Segmenter>,
) -> u64 {
    let mut h = 0xcbf2_9ce4_8422_2325u64;
    let mut mix = |v: u32| {
        h ^= u64::from(v);
        h = h.wrapping_mul(0x100_0000_01b3);
    };
    match stage {
        "features" => {
            let f = compute_features(img, sp).expect("features");
            for r in f.rows() {
                r.iter().for_each(|v| mix(v.to_bits()));
            }
        }
        "geometry" => {
            let g = geometry_cue(img, sp, &GeometryParams::default(), ws).expect("geometry");
            g.wc.iter().for_each(|v| mix(v.to_bits()));
        }
        "segment" => {
            let s = seg
                .as_mut()
                .expect("segmenter")
                .segment(img)
                .expect("segment");
            s.mask.iter().for_each(|&m| mix(u32::from(m)));
        }
        "segment-all" => {
            let s = seg
                .as_mut()
                .expect("segmenter")
                .segment(img)
                .expect("segment");
            s.mask.iter().for_each(|&m| mix(u32::from(m)));
            s.superpixels.labels().iter().for_each(|&l| mix(l));
            for v in s.wa.iter().chain(&s.wb).chain(&s.wc).chain(&s.fused) {
                mix(v.to_bits());
            }
            s.generic_mask.iter().for_each(|&m| mix(u32::from(m)));
            for m in &s.cut_masks {
                m.iter().for_each(|&b| mix(u32::from(b)));
            }
            for r in &s.rounds {
                let f = r.flow.to_bits();
                mix(f as u32);
                mix((f >> 32) as u32);
                mix(r.floor_pixels as u32);
                mix(u32::from(r.fallback));
            }
            let g = &s.geometry;
            g.edges.edges.iter().for_each(|&e| mix(u32::from(e)));
            for sg in &g.segments {
                sg.a.iter().chain(&sg.b).for_each(|&v| mix(v as u32));
            }
            mix(g.hough_threshold);
            mix(g.hough_runs);
            g.inside.iter().for_each(|&b| mix(u32::from(b)));
            for p in &g.polygon {
                p.iter().for_each(|v| mix(v.to_bits() as u32));
            }
            s.free_space_rows.iter().for_each(|&v| mix(v));
            mix(s.ground_fraction.to_bits() as u32);
        }
        other => panic!("unknown stage {other}"),
    }
    h
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let stage = args.get(1).map(String::as_str).unwrap_or("features");
    let path = args
        .get(2)
        .cloned()
        .unwrap_or_else(|| "/work/shared/datasets/blender-dev/scenes/000/frame0.png".into());
    let runs: usize = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(3);
    let img = image::open(&path).expect("frame").to_rgb8();
    let img = image::imageops::resize(&img, 640, 480, image::imageops::FilterType::Triangle);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("pool");
    pool.install(|| {
        let sp = slic(&img, &SlicParams::default()).expect("slic");
        let mut ws = HoughWorkspace::default();
        let mut seg = stage.starts_with("segment").then(|| {
            let models = Models::load(std::path::Path::new(concat!(
                env!("CARGO_MANIFEST_DIR"),
                "/../models/segment-models.json"
            )))
            .expect("models");
            let mut params = PipelineParams::default();
            if let Some(k) = args.get(4).and_then(|s| s.parse().ok()) {
                params.cut.k = k;
            }
            Segmenter::new(models, params).expect("segmenter")
        });
        let mut sum = 0u64;
        for _ in 0..runs {
            sum = sum.wrapping_add(run_stage(stage, &img, &sp, &mut ws, &mut seg));
        }
        println!("{stage} x{runs}: checksum {sum:016x}");
    });
}
