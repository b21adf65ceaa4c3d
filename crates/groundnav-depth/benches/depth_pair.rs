//! The whole pair at 640x480 (floor prior from the true mask, forward and backward Farneback,
//! triangulation, column distances), without and with the prior check
//! (`PairParams::prior_check`, a third Farneback run beside the other two).

use groundnav_core::Plane;
use groundnav_core::camera::Intrinsics;
use groundnav_depth::floor_geometry::FloorMask;
use groundnav_depth::motion::CameraMotion;
use groundnav_depth::pair::{PairInput, PairParams, PriorCheck, depth_from_pair};

fn main() {
    divan::main();
}

/// Simulator scene 0 of seed 11 (a tuning seed): frames, true floor mask, camera and motion.
struct Pair {
    frame0: Plane,
    frame1: Plane,
    floor: FloorMask,
    k: Intrinsics,
    meta: groundnav_core::dataset::SceneMeta,
}

fn pair() -> Pair {
    let k = Intrinsics::raspberry_pi_640x480();
    let scene = groundnav_sim::scene::generate_scene(11, 0, &k);
    let data = scene.data;
    Pair {
        frame0: Plane::from_rgb(&data.frame0),
        frame1: Plane::from_rgb(data.frame1.as_ref().expect("the simulator renders a pair")),
        floor: FloorMask::from_gray(data.floor0.as_ref().expect("the simulator renders a mask")),
        k,
        meta: data.meta,
    }
}

fn run(bencher: divan::Bencher, check: Option<PriorCheck>) {
    let p = pair();
    let t = p
        .meta
        .translation_m()
        .expect("the simulator gives the motion");
    let input = PairInput {
        frame0: &p.frame0,
        frame1: &p.frame1,
        intrinsics: p.k,
        motion: CameraMotion::translation(t),
        mount: Some(p.meta.mount()),
        floor: Some(&p.floor),
    };
    let opts = PairParams {
        prior_check: check,
        ..PairParams::default()
    };
    bencher.bench(|| depth_from_pair(divan::black_box(&input), &opts).expect("valid input"));
}

#[divan::bench(sample_count = 10)]
fn pair_640x480_floor_prior(bencher: divan::Bencher) {
    run(bencher, None);
}

#[divan::bench(sample_count = 10)]
fn pair_640x480_floor_prior_checked(bencher: divan::Bencher) {
    run(bencher, Some(PriorCheck::default()));
}
