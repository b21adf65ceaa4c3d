//! The session's own estimate of the car's pose: the car's odometry fused with the floor's
//! visual odometry ([`groundnav_depth::visual_odometry`]).
//!
//! What it trusts when, per frame (the `pose_source` of the frame header):
//!
//! - `truth`, `encoders`, `encoders_gyro`, or none given (a car from before the field): the
//!   car's pose as it is; no visual odometry runs.
//! - `commands` (dead-reckoned from the commands the car applied; `commands_gyro`: with a
//!   gyro's heading, the distance still commanded) and `none` (the pose is only
//!   where the car started): the first frame's pose is the start; from then on the pose is the
//!   previous estimate moved by the motion between the two frames, taken from the visual
//!   odometry when it is good ([`FusionParams`]: enough inliers, a large enough inlier
//!   fraction, a small residual, a plausible length), else from the car's own pose change
//!   (`commands`), else (`none`) the motion of the session's last command over one period
//!   (the server's own dead reckoning, with the nominal speed; standing still before the
//!   first command). Trusted means: at least 40 inliers making at least 30 % of the floor
//!   samples, an inlier RMS of at most 1 cm, at most 0.5 m, and within half the predicted
//!   motion's length plus 3 cm of the prediction. The visual
//!   odometry's flow starts from the car's motion (`commands`) or the last good visual motion
//!   (`none`), but its result does not lean on it.
//!
//! With `commands`, the trusted frames also teach the estimator the car's calibration error
//! ([`Calibration`]: the floor's distance over the car's, and the floor's extra turn per metre,
//! from 0.3 m of the car's driving on); the car's steps used when the floor gives no motion are
//! corrected by it, so a 15 % speed error and a steering bias do not come back in every frame
//! the floor cannot be read.
//!
//! The quality sent with the estimate is the visual odometry's inlier fraction when it was
//! used, 0 when the motion came from the car's pose alone or from nothing.

use groundnav_core::Plane;
use groundnav_core::camera::{CameraMount, Intrinsics};
use groundnav_depth::floor_geometry::FloorMask;
use groundnav_depth::visual_odometry::{PlanarMotion, VoEstimate, VoParams, floor_motion};
use groundnav_plan::control::Vehicle;
use groundnav_protocol::{Pose, PoseSource};

/// When the visual odometry's motion is trusted over the car's.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FusionParams {
    /// The visual odometry's settings.
    pub vo: VoParams,
    /// Smallest inlier fraction of a trusted estimate (default 0.3).
    pub min_inlier_fraction: f64,
    /// Fewest inliers of a trusted estimate (default 40).
    pub min_inliers: usize,
    /// Largest inlier residual of a trusted estimate, metres RMS (default 0.01).
    pub max_rms_m: f64,
    /// Longest motion between two frames believed, metres (default 0.5).
    pub max_step_m: f64,
    /// A visual motion farther than this fraction of the predicted motion's length, plus
    /// [`FusionParams::agree_m`], from the prediction is not trusted (default 0.5: the
    /// prediction may be 15 % wrong, the floor's flow grossly so on weak texture).
    pub agree_fraction: f64,
    /// See [`FusionParams::agree_fraction`], metres (default 0.03).
    pub agree_m: f64,
}

impl Default for FusionParams {
    fn default() -> Self {
        Self {
            vo: VoParams::default(),
            min_inlier_fraction: 0.3,
            min_inliers: 40,
            max_rms_m: 0.01,
            max_step_m: 0.5,
            agree_fraction: 0.5,
            agree_m: 0.03,
        }
    }
}

/// Where one frame's motion came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MotionFrom {
    /// The first frame of a fused session: no motion yet.
    Start,
    /// The floor's visual odometry.
    Visual,
    /// The car's own pose change (`commands`).
    Car,
    /// The session's last command over one period (`none`), or standing still before any.
    Commanded,
}

/// The session's pose for one fused frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PoseFix {
    /// The estimate, odometry frame (metres, radians).
    pub pose: Pose,
    /// Trust in this frame's motion, in `[0, 1]` (see the module documentation).
    pub quality: f64,
    /// Where the motion came from.
    pub from: MotionFrom,
    /// The visual odometry's result, when it ran and found a motion (trusted or not).
    pub vo: Option<VoEstimate>,
}

/// The previous fused frame.
#[derive(Debug, Clone)]
struct Previous {
    /// Grey levels at the working size.
    gray: Plane,
    mask: FloorMask,
    car: Pose,
    pan_rad: f64,
    fused: Pose,
}

/// What the trusted visual motions say of the car's own (`commands`): how much longer its
/// true path is than its dead reckoning's, and how much more it turns per metre; applied to
/// the car's steps when the floor gives no motion.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Calibration {
    /// Distance by the floor over trusted frames where the car moved, metres.
    visual_m: f64,
    /// The car's own distance over the same frames, metres.
    car_m: f64,
    /// Heading change by the floor minus the car's over those frames, radians.
    extra_turn_rad: f64,
}

/// Car distance learnt from before the calibration is applied, metres.
const CALIBRATION_MIN_M: f64 = 0.3;

impl Calibration {
    fn learn(&mut self, visual: &Pose, car: &Pose) {
        let car_m = car.x_m.hypot(car.y_m);
        if car_m < 0.005 {
            return;
        }
        self.visual_m += visual.x_m.hypot(visual.y_m);
        self.car_m += car_m;
        self.extra_turn_rad += wrap(visual.yaw_rad - car.yaw_rad);
    }

    /// The speed scale (true over believed, 1 until learnt; within 0.5..2).
    pub fn speed_scale(&self) -> f64 {
        if self.car_m < CALIBRATION_MIN_M {
            return 1.0;
        }
        (self.visual_m / self.car_m).clamp(0.5, 2.0)
    }

    /// The extra turn, radians per metre of the car's distance (0 until learnt).
    pub fn turn_per_m(&self) -> f64 {
        if self.car_m < CALIBRATION_MIN_M {
            return 0.0;
        }
        self.extra_turn_rad / self.car_m
    }

    /// The car's step corrected: its length scaled, its turn added to.
    fn correct(&self, car: &Pose) -> Pose {
        let d = car.x_m.hypot(car.y_m);
        let k = self.speed_scale();
        let extra = self.turn_per_m() * d;
        // The chord of the arc turns by half the heading change.
        let (s, c) = (extra / 2.0).sin_cos();
        Pose {
            x_m: k * (c * car.x_m - s * car.y_m),
            y_m: k * (s * car.x_m + c * car.y_m),
            yaw_rad: wrap(car.yaw_rad + extra),
        }
    }
}

/// The pose fusion of one session (see the module documentation).
#[derive(Debug, Clone)]
pub struct PoseEstimator {
    /// The car's calibration as the floor sees it (`commands`).
    calibration: Calibration,
    params: FusionParams,
    previous: Option<Previous>,
    /// The last trusted visual motion of the car (a `none` prediction).
    last_visual: Option<Pose>,
    /// The car's motion over one period by the session's last command (a `none` prediction).
    commanded: Option<Pose>,
    vehicle: Vehicle,
    period_s: f64,
}

impl Default for PoseEstimator {
    /// Default settings, for the server's default car (0.16 m wheelbase) and period (0.25 s).
    fn default() -> Self {
        Self::new(
            FusionParams::default(),
            Vehicle::Bicycle {
                wheelbase_m: 0.16,
                max_steer_rad: 0.52,
                step_rad: 0.035,
            },
            0.25,
        )
    }
}

/// `a ⊕ b` ([`Pose::compose`]).
pub fn compose(a: &Pose, b: &Pose) -> Pose {
    a.compose(b)
}

/// `a⁻¹ ⊕ b` ([`Pose::relative`]).
pub fn relative(a: &Pose, b: &Pose) -> Pose {
    a.relative(b)
}

fn wrap(a: f64) -> f64 {
    groundnav_protocol::wrap_angle(a)
}

fn turn(yaw_rad: f64) -> Pose {
    Pose {
        x_m: 0.0,
        y_m: 0.0,
        yaw_rad,
    }
}

fn as_pose(m: &PlanarMotion) -> Pose {
    Pose {
        x_m: m.forward_m,
        y_m: m.left_m,
        yaw_rad: m.yaw_rad,
    }
}

fn as_motion(p: &Pose) -> PlanarMotion {
    PlanarMotion {
        forward_m: p.x_m,
        left_m: p.y_m,
        yaw_rad: p.yaw_rad,
    }
}

/// Whether the session fuses frames of this pose source.
pub fn fuses(source: Option<PoseSource>) -> bool {
    matches!(
        source,
        Some(
            PoseSource::Commands
                | PoseSource::CommandsGyro
                | PoseSource::None
                | PoseSource::Unknown
        )
    )
}

impl PoseEstimator {
    /// An estimator with these settings, for a car moving as `vehicle` whose commands last
    /// `period_s` seconds.
    pub fn new(params: FusionParams, vehicle: Vehicle, period_s: f64) -> Self {
        Self {
            calibration: Calibration::default(),
            params,
            previous: None,
            last_visual: None,
            commanded: None,
            vehicle,
            period_s,
        }
    }

    /// The session answered with `speed_m_s` (0 when stopping) and `steering_rad`: the next
    /// frame's motion is predicted from it when the car sends no odometry.
    pub fn commanded(&mut self, speed_m_s: f64, steering_rad: f64) {
        let origin = groundnav_plan::control::Pose {
            x_m: 0.0,
            y_m: 0.0,
            heading_rad: 0.0,
        };
        let p = self
            .vehicle
            .step(origin, steering_rad, speed_m_s, self.period_s);
        self.commanded = [p.x_m, p.y_m, p.heading_rad]
            .iter()
            .all(|v| v.is_finite())
            .then_some(Pose {
                x_m: p.x_m,
                y_m: p.y_m,
                yaw_rad: p.heading_rad,
            });
    }

    /// The car's calibration learnt so far.
    pub fn calibration(&self) -> Calibration {
        self.calibration
    }

    /// Bytes held (the previous frame's grey levels and mask).
    pub fn memory_bytes(&self) -> usize {
        self.previous.as_ref().map_or(0, |p| {
            p.gray.data().len() * 4 + p.mask.width() * p.mask.height()
        })
    }

    /// The pose of a frame whose header says `car` came from `source`, taken with the camera
    /// panned `pan_rad`; `gray` gives the frame's grey levels (called only when fusing),
    /// `mask` its floor (any size), `k` the intrinsics of `gray`'s size. `None`: the car's
    /// pose is used as it is (and the estimator forgets its previous frame).
    #[allow(clippy::too_many_arguments)]
    pub fn estimate(
        &mut self,
        car: &Pose,
        source: Option<PoseSource>,
        pan_rad: f64,
        gray: impl FnOnce() -> Plane,
        mask: &FloorMask,
        k: &Intrinsics,
        mount: &CameraMount,
    ) -> Option<PoseFix> {
        if !fuses(source) {
            self.previous = None;
            return None;
        }
        let full = gray();
        let factor = (full.width() / self.params.vo.work_width.max(8)).max(1);
        let small = full.downsample(factor);
        let kw = k.scaled_to(small.width() as u32, small.height() as u32);
        let commands = source != Some(PoseSource::None);
        let Some(prev) = self.previous.take() else {
            self.keep(small, mask, car, pan_rad, *car);
            return Some(PoseFix {
                pose: *car,
                quality: 0.0,
                from: MotionFrom::Start,
                vo: None,
            });
        };
        // The car's motion and the camera's, in the previous car and camera frames.
        let car_step = commands.then(|| relative(&prev.car, car));
        let to_camera = |step: &Pose| compose(&compose(&turn(-prev.pan_rad), step), &turn(pan_rad));
        let guess = car_step.or(self.commanded).or(self.last_visual);
        let predicted = guess.map(|s| as_motion(&to_camera(&s)));
        let vo = if (small.width(), small.height()) == (prev.gray.width(), prev.gray.height()) {
            floor_motion(
                &prev.gray,
                &small,
                &prev.mask,
                &kw,
                mount,
                predicted,
                &self.params.vo,
            )
            .ok()
        } else {
            None
        };
        let p = &self.params;
        let trusted = vo.filter(|e| {
            let m = e.motion;
            let agrees = predicted.is_none_or(|g| {
                let off = (m.forward_m - g.forward_m).hypot(m.left_m - g.left_m);
                off <= p.agree_fraction * g.forward_m.hypot(g.left_m) + p.agree_m
            });
            e.inlier_fraction() >= p.min_inlier_fraction
                && e.inliers >= p.min_inliers
                && e.rms_m <= p.max_rms_m
                && m.forward_m.hypot(m.left_m) <= p.max_step_m
                && agrees
        });
        let (step, quality, from) = match (trusted, car_step) {
            (Some(e), _) => {
                let camera_step = as_pose(&e.motion);
                let visual_step =
                    compose(&compose(&turn(prev.pan_rad), &camera_step), &turn(-pan_rad));
                self.last_visual = Some(visual_step);
                if let Some(own) = &car_step {
                    self.calibration.learn(&visual_step, own);
                }
                (visual_step, e.inlier_fraction(), MotionFrom::Visual)
            }
            (None, Some(s)) => (self.calibration.correct(&s), 0.0, MotionFrom::Car),
            (None, None) => (
                self.commanded.unwrap_or(turn(0.0)),
                0.0,
                MotionFrom::Commanded,
            ),
        };
        let pose = compose(&prev.fused, &step);
        self.keep(small, mask, car, pan_rad, pose);
        Some(PoseFix {
            pose,
            quality,
            from,
            vo,
        })
    }

    fn keep(&mut self, gray: Plane, mask: &FloorMask, car: &Pose, pan_rad: f64, fused: Pose) {
        self.previous = Some(Previous {
            gray,
            mask: mask.clone(),
            car: *car,
            pan_rad,
            fused,
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MOUNT: CameraMount = CameraMount {
        height_m: 0.1,
        pitch_rad: 0.1745,
    };

    fn pose(x_m: f64, y_m: f64, yaw_rad: f64) -> Pose {
        Pose { x_m, y_m, yaw_rad }
    }

    fn close(a: &Pose, b: &Pose, tol_m: f64, tol_rad: f64) -> bool {
        (a.x_m - b.x_m).hypot(a.y_m - b.y_m) < tol_m && wrap(a.yaw_rad - b.yaw_rad).abs() < tol_rad
    }

    /// A floor texture in metres and the view of it from a car at `at` (room frame), 640x480.
    fn view(k: &Intrinsics, at: &Pose) -> Plane {
        Plane::from_fn(k.width as usize, k.height as usize, |u, v| {
            match MOUNT.pixel_to_floor(k, u as f64, v as f64) {
                Some([f, l]) => {
                    let q = compose(at, &pose(f, l, 0.0));
                    let mut g = 128.0;
                    for i in 0..9 {
                        let a = i as f64 * 0.7;
                        let kk = std::f64::consts::TAU / (0.02 + 0.008 * i as f64);
                        g += (kk * (q.x_m * a.cos() + q.y_m * a.sin()) + i as f64).sin() * 20.0;
                    }
                    g as f32
                }
                None => 128.0,
            }
        })
    }

    /// Trusted steps 15 % longer and turning 0.05 rad/m more than the car's teach the
    /// calibration, which then corrects a car step the floor could not confirm; before 0.3 m
    /// nothing is corrected.
    #[test]
    fn the_calibration_learns_the_cars_error() {
        let mut c = Calibration::default();
        let car = pose(0.05, 0.0, 0.0);
        let seen = pose(0.0575, 0.0, 0.0025);
        assert_eq!(c.correct(&car), car);
        for _ in 0..10 {
            c.learn(&seen, &car);
        }
        assert!((c.speed_scale() - 1.15).abs() < 1e-9);
        assert!((c.turn_per_m() - 0.05).abs() < 1e-9);
        let fixed = c.correct(&pose(0.1, 0.0, 0.01));
        assert!(
            (fixed.x_m.hypot(fixed.y_m) - 0.115).abs() < 1e-9,
            "{fixed:?}"
        );
        assert!((fixed.yaw_rad - 0.015).abs() < 1e-9, "{fixed:?}");
    }

    #[test]
    fn compose_and_relative_undo_each_other() {
        let a = pose(1.0, -2.0, 0.7);
        let b = pose(0.3, 0.1, -0.2);
        let c = compose(&a, &b);
        assert!(close(&relative(&a, &c), &b, 1e-12, 1e-12));
        assert!(close(&compose(&a, &relative(&a, &c)), &c, 1e-12, 1e-12));
    }

    /// Frames from a car driving an arc on a textured floor: with `none` (the car says only
    /// its start; the session's commands, straight on at about the right speed, predict the
    /// flow) the estimate follows the true path to 1 cm over four frames, the quality is the
    /// inlier fraction; with `commands` and a 15 %-short odometry it still follows the
    /// truth, not the odometry; with `truth` or no source it is the car's pose unchanged.
    #[test]
    fn the_estimate_follows_the_floor_not_a_wrong_odometry() {
        let k = Intrinsics::raspberry_pi_640x480();
        let start = pose(1.0, 1.0, 0.3);
        let step = pose(0.06, 0.004, 0.04);
        let mut truth = vec![start];
        for i in 0..4 {
            truth.push(compose(&truth[i], &step));
        }
        let short = pose(0.06 * 0.85, 0.0, 0.03);
        let horizon = MOUNT.horizon_v(&k);
        let mask = FloorMask::from_fn(640, 480, |_, y| y as f64 > horizon + 2.0);
        for source in [PoseSource::None, PoseSource::Commands] {
            let mut est = PoseEstimator::default();
            let mut car = start;
            for (i, t) in truth.iter().enumerate() {
                let told = if source == PoseSource::None {
                    start
                } else {
                    car
                };
                let fix = est
                    .estimate(&told, Some(source), 0.0, || view(&k, t), &mask, &k, &MOUNT)
                    .unwrap();
                // The session's answer: about the step's speed, straight.
                est.commanded(0.24, 0.0);
                if i == 0 {
                    assert_eq!(fix.from, MotionFrom::Start);
                    assert_eq!(fix.pose, start);
                } else {
                    assert_eq!(fix.from, MotionFrom::Visual, "{source}: {fix:?}");
                    assert!(fix.quality > 0.5 && fix.quality <= 1.0);
                }
                assert!(
                    close(&fix.pose, t, 0.01, 0.01),
                    "{source} frame {i}: {fix:?} vs {t:?}"
                );
                car = compose(&car, &short);
            }
        }
        let mut est = PoseEstimator::default();
        for source in [
            None,
            Some(PoseSource::Truth),
            Some(PoseSource::Encoders),
            Some(PoseSource::EncodersGyro),
        ] {
            let fix = est.estimate(&start, source, 0.0, || unreachable!(), &mask, &k, &MOUNT);
            assert_eq!(fix, None, "{source:?}: the car's pose is used");
        }
        // A gyro's heading with the commanded distance is fused like `commands`.
        assert!(fuses(Some(PoseSource::CommandsGyro)));
    }

    /// Without floor to see, `commands` falls back on the car's pose change and `none` on
    /// the session's last command (standing still before one), all with quality 0.
    #[test]
    fn without_floor_the_car_or_nothing() {
        let k = Intrinsics::raspberry_pi_640x480();
        let blank = || Plane::filled(640, 480, 100.0);
        let mask = FloorMask::from_fn(640, 480, |_, _| false);
        let mut est = PoseEstimator::default();
        let a = pose(0.0, 0.0, 0.0);
        let b = pose(0.1, 0.02, 0.05);
        est.estimate(
            &a,
            Some(PoseSource::Commands),
            0.0,
            blank,
            &mask,
            &k,
            &MOUNT,
        );
        let fix = est
            .estimate(
                &b,
                Some(PoseSource::Commands),
                0.0,
                blank,
                &mask,
                &k,
                &MOUNT,
            )
            .unwrap();
        assert_eq!((fix.from, fix.quality), (MotionFrom::Car, 0.0));
        assert!(close(&fix.pose, &b, 1e-12, 1e-12));
        let mut est = PoseEstimator::default();
        est.estimate(&b, Some(PoseSource::None), 0.0, blank, &mask, &k, &MOUNT);
        let fix = est
            .estimate(&b, Some(PoseSource::None), 0.0, blank, &mask, &k, &MOUNT)
            .unwrap();
        assert_eq!((fix.from, fix.quality), (MotionFrom::Commanded, 0.0));
        assert!(
            close(&fix.pose, &b, 1e-12, 1e-12),
            "no command yet: standing"
        );
        // 0.4 m/s straight for the default 0.25 s period: 0.1 m ahead.
        est.commanded(0.4, 0.0);
        let fix = est
            .estimate(&b, Some(PoseSource::None), 0.0, blank, &mask, &k, &MOUNT)
            .unwrap();
        assert_eq!(fix.from, MotionFrom::Commanded);
        assert!(close(
            &fix.pose,
            &compose(&b, &pose(0.1, 0.0, 0.0)),
            1e-9,
            1e-9
        ));
    }
}
