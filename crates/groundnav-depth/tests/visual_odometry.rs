//! The floor's visual odometry on frames rendered by the simulator, whose motion is exact.

use groundnav_core::Plane;
use groundnav_core::camera::{CameraMount, CameraPose, Intrinsics, Pose2};
use groundnav_depth::floor_geometry::FloorMask;
use groundnav_depth::visual_odometry::{PlanarMotion, VoParams, floor_motion};
use groundnav_sim::{RenderParams, Simulator};

/// The drive harness's camera: 10 cm high, pitched 10° down.
const MOUNT: CameraMount = CameraMount::SIMULATED_CAR;

/// Two frames of room 1 (a textured floor) from two poses, the second after one simulated
/// step of the car (6.2 cm ahead, 1.2 mm left, turning 2.3° left, as at 0.25 m/s with a
/// 0.25 s frame), each with its own sensor noise: the motion is found within 3 mm and 0.4°
/// from the first frame's true floor mask, the flow started from a prediction 15 % short and
/// 1.7° off, as a car's wrong calibration gives.
#[test]
fn a_simulated_step_is_recovered_from_two_rendered_frames() {
    let sim = Simulator::new(1);
    let k = Intrinsics::raspberry_pi_640x480();
    let opts = RenderParams {
        noise_sigma: 1.5,
        ..RenderParams::default()
    };
    let truth = PlanarMotion {
        forward_m: 0.062,
        left_m: 0.0012,
        yaw_rad: 0.04,
    };
    let wrong = PlanarMotion {
        forward_m: truth.forward_m * 0.85,
        left_m: 0.0,
        yaw_rad: truth.yaw_rad + 0.03,
    };
    let e = sim.room.extent;
    for (fx, yaw) in [(0.3, 0.0), (0.5, 3.2)] {
        let start = Pose2::new(e[0] as f64 * fx, e[1] as f64 * 0.5, yaw);
        let cam = CameraPose {
            pose: start,
            mount: MOUNT,
        };
        let step = [truth.forward_m, truth.left_m, truth.yaw_rad];
        let (first, second) = sim.render_step(&cam, step, &k, &opts);
        let a = Plane::from_rgb(&first.rgb);
        let b = Plane::from_rgb(&second.rgb);
        let mask = FloorMask::from_gray(&first.floor);
        let est = floor_motion(&a, &b, &mask, &k, &MOUNT, Some(wrong), &VoParams::default())
            .expect("a motion");
        let m = est.motion;
        assert!(
            (m.forward_m - truth.forward_m).abs() < 0.003
                && (m.left_m - truth.left_m).abs() < 0.003
                && (m.yaw_rad - truth.yaw_rad).abs() < 0.4f64.to_radians(),
            "from {start:?}: {est:?} vs {truth:?}"
        );
        assert!(est.inliers >= 40 && est.rms_m < 0.01, "{est:?}");
    }
}
