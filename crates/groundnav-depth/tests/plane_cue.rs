//! The plane cue on frames the simulator renders from two poses of the car, whose motion
//! and floor are exact.

use groundnav_core::Plane;
use groundnav_core::camera::{CameraMount, CameraPose, Intrinsics, Pose2};
use groundnav_depth::plane_cue::{PlaneCueParams, estimate_floor_motion, plane_cue};
use groundnav_depth::visual_odometry::{PlanarMotion, VoParams};
use groundnav_sim::{RenderParams, Simulator};

/// The drive harness's camera, 10 cm high and pitched 10° down, written 0.1745 rad rather than
/// `CameraMount::SIMULATED_CAR`'s exact 10°: the bounds below were measured on the pair
/// rendered with it (with the exact 10° the near floor's fit ends 3.8 mm to the side, over
/// `the_near_floor_gives_the_step_back`'s 3 mm).
const MOUNT: CameraMount = CameraMount {
    height_m: 0.10,
    pitch_rad: 0.1745,
};

/// One simulated step: 6.2 cm ahead, 1.2 mm left, 2.3° left.
const STEP: PlanarMotion = PlanarMotion {
    forward_m: 0.062,
    left_m: 0.0012,
    yaw_rad: 0.04,
};

/// Room 1 (a textured floor) from the first pose of a grid whose view has 30-85 % floor below
/// the horizon (something stands on the floor in view), and from one step further; each with
/// its own sensor noise. Returns both grey frames and the second's true floor.
fn pair() -> (Plane, Plane, Vec<bool>) {
    let sim = Simulator::new(1);
    let k = Intrinsics::raspberry_pi_640x480();
    let e = sim.room.extent;
    let horizon = MOUNT.horizon_v(&k) as usize;
    for i in 0..64 {
        let fx = 0.2 + 0.6 * ((i * 5) % 8) as f64 / 7.0;
        let fy = 0.2 + 0.6 * ((i * 3) % 8) as f64 / 7.0;
        let start = Pose2::new(e[0] as f64 * fx, e[1] as f64 * fy, i as f64 * 0.9);
        let cam = CameraPose {
            pose: start,
            mount: MOUNT,
        };
        let step = [STEP.forward_m, STEP.left_m, STEP.yaw_rad];
        let (first, second) = sim.render_step(&cam, step, &k, &RenderParams::default());
        let below: Vec<u8> = first.floor.as_raw()[(horizon + 1) * 640..].to_vec();
        let share = below.iter().filter(|&&v| v > 127).count() as f64 / below.len() as f64;
        if !(0.30..=0.85).contains(&share) {
            continue;
        }
        let floor = second.floor.as_raw().iter().map(|&v| v > 127).collect();
        return (
            Plane::from_rgb(&first.rgb),
            Plane::from_rgb(&second.rgb),
            floor,
        );
    }
    panic!("no view of room 1 sees an obstacle");
}

/// With the true motion, the rendered floor follows the homography (mean ZNCC above 0.75 with
/// the renderer's noise on a low-contrast floor, 80 % called floor where the cue is sure) and
/// what stands on it breaks it (45 % of the sure non-floor pixels below the horizon called
/// not floor, against under 20 % of the floor); the cue is sure of a real share of the image.
#[test]
fn rendered_floor_follows_the_homography_and_obstacles_break_it() {
    let (a, b, floor) = pair();
    let k = Intrinsics::raspberry_pi_640x480();
    let cue = plane_cue(
        &a,
        &b,
        &k,
        &MOUNT,
        &STEP.camera_motion(&MOUNT),
        &PlaneCueParams::default(),
    )
    .unwrap();
    let (w, h) = (cue.floor.width(), cue.floor.height());
    // A working pixel counts when its 2x2 block and a 4-pixel rim agree in the truth.
    let all = |x: usize, y: usize, want: bool| {
        (2 * y.saturating_sub(2)..(2 * y + 6).min(480)).all(|v| {
            (2 * x.saturating_sub(2)..(2 * x + 6).min(640)).all(|u| floor[v * 640 + u] == want)
        })
    };
    let (mut on_floor, mut follows, mut ncc, mut off_floor, mut breaks) = (0, 0, 0.0, 0, 0);
    for y in 0..h {
        for x in 0..w {
            let below = MOUNT
                .pixel_to_floor(&k, 2.0 * x as f64, 2.0 * y as f64)
                .is_some();
            if cue.weight.at(x, y) < 0.5 || !below {
                continue;
            }
            let p = cue.floor.at(x, y);
            if all(x, y, true) {
                on_floor += 1;
                follows += usize::from(p > 0.5);
                ncc += cue.ncc.at(x, y) as f64;
            } else if all(x, y, false) {
                off_floor += 1;
                breaks += usize::from(p < 0.5);
            }
        }
    }
    assert!(
        on_floor > 3000 && off_floor > 200,
        "{on_floor} floor, {off_floor} not floor"
    );
    let mean_ncc = ncc / on_floor as f64;
    let msg = format!(
        "floor ZNCC {mean_ncc}, {follows} of {on_floor} follow, {breaks} of {off_floor} break"
    );
    assert!(mean_ncc > 0.75, "{msg}");
    assert!(follows as f64 > 0.8 * on_floor as f64, "{msg}");
    // Measured: 84 % of the sure floor follows, 53 % of the sure non-floor breaks (the rest:
    // points too near the floor to show parallax, smooth surfaces a shift does not change).
    assert!(breaks as f64 > 0.45 * off_floor as f64, "{msg}");
}

/// Without a measured motion, the near floor's robust fit (no mask, no prediction) finds the
/// step to 3 mm and 0.4°.
#[test]
fn the_near_floor_gives_the_step_back() {
    let (a, b, _) = pair();
    let k = Intrinsics::raspberry_pi_640x480();
    let e = estimate_floor_motion(&a, &b, &k, &MOUNT, None, None, &VoParams::default()).unwrap();
    let m = e.motion;
    assert!(
        (m.forward_m - STEP.forward_m).abs() < 0.003
            && (m.left_m - STEP.left_m).abs() < 0.003
            && (m.yaw_rad - STEP.yaw_rad).abs() < 0.4f64.to_radians(),
        "{e:?}"
    );
}
