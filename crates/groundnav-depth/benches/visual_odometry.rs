//! The floor's visual odometry on one 640x480 frame pair rendered by the simulator (room 3,
//! one car step apart: 6 cm ahead, 2.3° left), with the first frame's true floor mask: the
//! server's cost per fused frame (grey levels made and halved, Farneback at 320x240, the
//! floor samples and the robust fit).

use groundnav_core::Plane;
use groundnav_core::camera::{CameraMount, CameraPose, Intrinsics, Pose2};
use groundnav_depth::floor_geometry::FloorMask;
use groundnav_depth::visual_odometry::{PlanarMotion, VoParams, floor_motion};
use groundnav_sim::{RenderParams, Simulator};

fn main() {
    divan::main();
}

const MOUNT: CameraMount = CameraMount::SIMULATED_CAR;

fn pair() -> (Plane, Plane, FloorMask) {
    let sim = Simulator::new(3);
    let k = Intrinsics::raspberry_pi_640x480();
    let e = sim.room.extent;
    let a = Pose2::new(e[0] as f64 * 0.35, e[1] as f64 * 0.4, 0.5);
    let [x, y] = a.to_world(0.062, 0.0012);
    let b = Pose2::new(x, y, a.yaw + 0.04);
    let opts = RenderParams::default();
    let fa = sim.render(
        &CameraPose {
            pose: a,
            mount: MOUNT,
        },
        &k,
        &opts,
    );
    let fb = sim.render(
        &CameraPose {
            pose: b,
            mount: MOUNT,
        },
        &k,
        &opts,
    );
    (
        Plane::from_rgb(&fa.rgb),
        Plane::from_rgb(&fb.rgb),
        FloorMask::from_gray(&fa.floor),
    )
}

#[divan::bench(sample_count = 20)]
fn floor_motion_640x480(bencher: divan::Bencher) {
    let (a, b, mask) = pair();
    let k = Intrinsics::raspberry_pi_640x480();
    let p = VoParams::default();
    let guess = Some(PlanarMotion {
        forward_m: 0.05,
        left_m: 0.0,
        yaw_rad: 0.0,
    });
    bencher.bench(|| {
        floor_motion(divan::black_box(&a), &b, &mask, &k, &MOUNT, guess, &p).map(|e| e.inliers)
    });
}
