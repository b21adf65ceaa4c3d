//! Per-stage benchmarks at 640x480 on a real frame.
//!
//! The frame is `GROUNDNAV_BENCH_FRAME` if set, else
//! `/work/shared/datasets/blender-dev/scenes/000/frame0.png`, else a synthetic frame.
//! The whole-pipeline benchmark needs models: `GROUNDNAV_BENCH_MODELS` (a model JSON file);
//! without it, it trains small models on the benchmark frame and its `floor0.png` (the
//! timing does not depend on what the models learned beyond the masks they produce).
//! Run: `cargo bench -p groundnav-segment --bench stages`.

use groundnav_segment::{
    FeatureSet, GeometryParams, HoughWorkspace, Models, PipelineParams, Segmenter, SlicParams,
    Superpixels, TrainParams, UnaryModel, canny, compute_features, cue_from_edges, image_samples,
    invariant_features, slic, to_grey, train,
};
use image::{GrayImage, RgbImage};
use std::sync::OnceLock;

const DEFAULT_FRAME: &str = "/work/shared/datasets/blender-dev/scenes/000/frame0.png";

fn frame() -> &'static RgbImage {
    static FRAME: OnceLock<RgbImage> = OnceLock::new();
    FRAME.get_or_init(|| {
        let path = std::env::var("GROUNDNAV_BENCH_FRAME").unwrap_or_else(|_| DEFAULT_FRAME.into());
        match image::open(&path) {
            Ok(img) => image::imageops::resize(
                &img.to_rgb8(),
                640,
                480,
                image::imageops::FilterType::Triangle,
            ),
            Err(e) => {
                eprintln!("bench frame {path}: {e}; using a synthetic frame");
                RgbImage::from_fn(640, 480, |x, y| {
                    if y > 240 {
                        image::Rgb([120, 118, (x % 7) as u8 + 120])
                    } else {
                        image::Rgb([(x % 256) as u8, 200, ((x / 20) % 2 * 100) as u8])
                    }
                })
            }
        }
    })
}

fn superpixels() -> &'static Superpixels {
    static SP: OnceLock<Superpixels> = OnceLock::new();
    SP.get_or_init(|| slic(frame(), &SlicParams::default()).expect("slic"))
}

fn models() -> &'static Models {
    static M: OnceLock<Models> = OnceLock::new();
    M.get_or_init(|| {
        if let Ok(p) = std::env::var("GROUNDNAV_BENCH_MODELS") {
            return Models::load(std::path::Path::new(&p)).expect("models");
        }
        let floor_path = std::env::var("GROUNDNAV_BENCH_FRAME")
            .unwrap_or_else(|_| DEFAULT_FRAME.into())
            .replace("frame0.png", "floor0.png");
        let floor = image::open(&floor_path)
            .map(|f| {
                image::imageops::resize(
                    &f.to_luma8(),
                    640,
                    480,
                    image::imageops::FilterType::Nearest,
                )
            })
            .unwrap_or_else(|_| {
                GrayImage::from_fn(640, 480, |_, y| {
                    image::Luma([if y > 240 { 255 } else { 0 }])
                })
            });
        let params = PipelineParams::default();
        let set = image_samples(frame(), &floor, &params, FeatureSet::Report).expect("samples");
        train(&set, &TrainParams::default(), vec![floor_path]).expect("train")
    })
}

#[divan::bench]
fn slic_default() -> usize {
    slic(divan::black_box(frame()), &SlicParams::default())
        .map(|s| s.count())
        .unwrap_or(0)
}

#[divan::bench]
fn features_41() -> usize {
    let sp = superpixels();
    compute_features(divan::black_box(frame()), sp)
        .map(|f| f.len())
        .unwrap_or(0)
}

/// The report's 41 features and the 14 invariant ones ([`FeatureSet::Invariant`]) of the
/// same frame and superpixels: the cost of the invariant set is the ratio to `features_41`.
#[divan::bench]
fn features_41_and_invariant() -> usize {
    let sp = superpixels();
    FeatureSet::Invariant
        .compute(divan::black_box(frame()), sp)
        .map(|f| f.len())
        .unwrap_or(0)
}

/// The 14 invariant features alone (`invariant_features`), on the same superpixels.
#[divan::bench]
fn invariant_14() -> usize {
    invariant_features(divan::black_box(frame()), superpixels())
        .map(|f| f.len())
        .unwrap_or(0)
}

#[divan::bench]
fn canny_50_150(bencher: divan::Bencher) {
    let grey = to_grey(frame());
    bencher.bench(|| canny(divan::black_box(&grey), Default::default()).map(|e| e.count()));
}

#[divan::bench]
fn geometry_cue_after_canny(bencher: divan::Bencher) {
    let grey = to_grey(frame());
    let edges = canny(&grey, Default::default()).expect("canny");
    let sp = superpixels();
    let params = GeometryParams::default();
    let mut ws = HoughWorkspace::default();
    bencher.bench_local(|| {
        cue_from_edges(edges.clone(), sp, &params, &mut ws).map(|c| c.segments.len())
    });
}

/// Wa (the calibrated SVM, with its feature map when the models have one) and Wb (the position
/// tables) of every superpixel of the frame.
#[divan::bench]
fn svm_and_position_cues(bencher: divan::Bencher) {
    let seg = Segmenter::new(models().clone(), PipelineParams::default()).expect("segmenter");
    let features = seg
        .models()
        .feature_set
        .compute(frame(), superpixels())
        .expect("features");
    bencher.bench_local(|| {
        seg.appearance_cues(divan::black_box(&features))
            .map(|(wa, wb)| wa.len() + wb.len())
    });
}

#[divan::bench(args = ["faithful", "ratio"])]
fn whole_segmentation(bencher: divan::Bencher, config: &str) {
    let mut params = PipelineParams::default();
    if config == "ratio" {
        params.cut.unary = UnaryModel::LikelihoodRatio;
    }
    let mut seg = Segmenter::new(models().clone(), params).expect("segmenter");
    bencher.bench_local(|| {
        seg.segment(divan::black_box(frame()))
            .map(|s| s.ground_fraction)
    });
}

fn main() {
    divan::main();
}
