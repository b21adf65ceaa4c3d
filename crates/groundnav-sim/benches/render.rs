//! Render time of one 640x480 frame with its ground truth, and of building a room.
//!
//! Run with `cargo bench -p groundnav-sim --bench render`.

use groundnav_core::camera::Intrinsics;
use groundnav_sim::Simulator;
use groundnav_sim::render::RenderParams;
use groundnav_sim::rng::Rng;
use groundnav_sim::scene::place_camera;

fn main() {
    divan::main();
}

const ROOMS: [u64; 4] = [1, 2, 3, 4];

/// One frame (image, floor mask, depth) with the default options (antialiasing, noise).
#[divan::bench(args = ROOMS, sample_count = 20)]
fn frame_640x480(bencher: divan::Bencher, seed: u64) {
    let sim = Simulator::new(seed);
    let map = sim.occupancy_map();
    let cam = place_camera(&mut Rng::new(seed), &sim.room, &map);
    let k = Intrinsics::raspberry_pi_640x480();
    let opts = RenderParams::default();
    bencher.bench_local(|| sim.render(divan::black_box(&cam), &k, &opts));
}

/// Generating a room and baking its floor lighting (once per room).
#[divan::bench(args = ROOMS, sample_count = 10)]
fn room_and_lighting(seed: u64) -> Simulator {
    Simulator::new(divan::black_box(seed))
}

/// The true occupancy map at 2 cm.
#[divan::bench(args = ROOMS, sample_count = 10)]
fn occupancy_map(bencher: divan::Bencher, seed: u64) {
    let sim = Simulator::new(seed);
    bencher.bench_local(|| sim.occupancy_map());
}
