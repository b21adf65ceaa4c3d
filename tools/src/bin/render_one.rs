//! Renders one 640x480 frame of a room, for profiling (e.g. under `valgrind --tool=callgrind`,
//! which counts instructions whatever else the machine is doing), and prints a checksum of the
//! frame's RGB bytes, floor mask and depth so that two builds can be compared bit for bit.
//!
//! `cargo run --release -p groundnav-tools --bin render_one -- [ROOM_SEED] [FRAMES] [POSE]`
//!
//! `POSE` (default 0) picks another random camera placement in the same room (pose 0 is the
//! placement seeded by the room seed, as before).

use groundnav_core::camera::Intrinsics;
use groundnav_sim::Simulator;
use groundnav_sim::render::RenderParams;
use groundnav_sim::rng::Rng;
use groundnav_sim::scene::place_camera;

/// Folds bytes into a running 64-bit polynomial hash.
fn fold(h: u64, bytes: impl IntoIterator<Item = u8>) -> u64 {
    bytes
        .into_iter()
        .fold(h, |h, b| h.wrapping_mul(31).wrapping_add(b as u64))
}

fn main() {
    let mut args = std::env::args().skip(1);
    let seed: u64 = args.next().and_then(|s| s.parse().ok()).unwrap_or(1);
    let frames: usize = args.next().and_then(|s| s.parse().ok()).unwrap_or(1);
    let pose: u64 = args.next().and_then(|s| s.parse().ok()).unwrap_or(0);
    let sim = Simulator::new(seed);
    let map = sim.occupancy_map();
    let pose_seed = if pose == 0 {
        seed
    } else {
        seed.wrapping_add(pose.wrapping_mul(0x9e37_79b9_7f4a_7c15))
    };
    let cam = place_camera(&mut Rng::new(pose_seed), &sim.room, &map);
    let k = Intrinsics::raspberry_pi_640x480();
    let opts = RenderParams::default();
    let (mut rgb, mut floor, mut depth) = (0u64, 0u64, 0u64);
    for _ in 0..frames {
        let frame = sim.render(&cam, &k, &opts);
        rgb = fold(rgb, frame.rgb.as_raw().iter().copied());
        floor = fold(floor, frame.floor.as_raw().iter().copied());
        depth = fold(
            depth,
            frame.depth_m.iter().flat_map(|d| d.to_bits().to_le_bytes()),
        );
    }
    println!(
        "room {seed} pose {pose}: {frames} frame(s), rgb {rgb:016x} floor {floor:016x} depth {depth:016x}"
    );
}
