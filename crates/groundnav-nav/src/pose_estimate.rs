//! The session's own estimate of the car's pose: the car's odometry fused with the floor's
//! visual odometry ([`groundnav_depth::visual_odometry`]).
//!
//! What it trusts when, per frame (the `pose_source` of the frame header):
//!
//! - `truth`, `encoders`, `encoders_gyro`, or none given (a car from before the field): the
//!   car's pose as it is; no visual odometry runs.
//! - `commands` (dead-reckoned from the commands the car applied; `commands_gyro`: with a
//!   gyro's heading, the distance still commanded) and `none` (the pose is only where the
//!   car started): the first frame's pose is the start; from then on the pose is the
//!   previous estimate moved by the step between the two frames, which combines two
//!   sources ([`crate::pose_fusion`]):
//!   - **the car's own step**: its pose change (`commands`), or the motion of the session's
//!     last command over one period (`none`: the server's own dead reckoning with the
//!     nominal speed; standing still before the first command), corrected by the
//!     calibration the floor taught ([`crate::pose_calibration`]: speed scale and turn per
//!     metre, medians over 0.4 m windows, used only once confident);
//!   - **the floor's visual step**, when trusted ([`FusionParams`]): at least 40 inliers
//!     making at least 30 % of the floor samples, an inlier RMS of at most 1 cm, at most
//!     0.5 m, within a quarter of the predicted step's length plus 1.5 cm of the
//!     prediction (the corrected own step) and its turn within 30 % of the predicted turn
//!     plus 0.03 rad (on weak texture the flow often says the car stood while it drove a
//!     turning step: a 6 cm, 0.2 rad step seen as none passed the older, wider gate). The
//!     flow starts from that prediction, but its result does not
//!     lean on it.
//!
//!   Trusted, the two are combined by inverse variance (the floor's deviation from its
//!   residual and inlier fraction, the car's from its length and the calibration's
//!   confidence: uncalibrated, a 15 % speed error and 0.25 rad/m are assumed); untrusted,
//!   the car's corrected step is used alone. The trusted visual steps (raw, against the
//!   car's raw step) teach the calibration; a step implausible for a calibration error is
//!   not learnt from.
//!
//! The quality sent with the estimate is the floor's share of the step's position weight
//! when it was used (in `(0, 1]`; 1 when nothing else was known), 0 when the step came from
//! the car or the command alone.

use crate::pose_calibration::{Calibration, CalibrationParams};
use crate::pose_fusion::{NoiseParams, OwnStep, fuse};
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
    /// [`FusionParams::agree_m`], from the prediction is not trusted (default 0.25: the
    /// prediction may be 15 % wrong; the floor's flow on weak texture often says the car
    /// stood, a whole step off).
    pub agree_fraction: f64,
    /// See [`FusionParams::agree_fraction`], metres (default 0.015).
    pub agree_m: f64,
    /// A visual turn farther than this fraction of the predicted turn, plus
    /// [`FusionParams::agree_rad`], from the prediction is not trusted (default 0.3).
    pub agree_turn_fraction: f64,
    /// See [`FusionParams::agree_turn_fraction`], radians (default 0.03).
    pub agree_rad: f64,
    /// How the car's calibration is learnt.
    pub calibration: CalibrationParams,
    /// The deviations the steps are combined by.
    pub noise: NoiseParams,
}

impl Default for FusionParams {
    fn default() -> Self {
        Self {
            vo: VoParams::default(),
            min_inlier_fraction: 0.3,
            min_inliers: 40,
            max_rms_m: 0.01,
            max_step_m: 0.5,
            agree_fraction: 0.25,
            agree_m: 0.015,
            agree_turn_fraction: 0.3,
            agree_rad: 0.03,
            calibration: CalibrationParams::default(),
            noise: NoiseParams::default(),
        }
    }
}

impl FusionParams {
    /// Whether the visual odometry's estimate `e` is trusted, against the `predicted` motion
    /// of the camera when there is one (see the fields).
    pub fn trusts(&self, e: &VoEstimate, predicted: Option<&PlanarMotion>) -> bool {
        let m = e.motion;
        let agrees = predicted.is_none_or(|g| {
            let off = (m.forward_m - g.forward_m).hypot(m.left_m - g.left_m);
            let turn_off = groundnav_protocol::wrap_angle(m.yaw_rad - g.yaw_rad).abs();
            off <= self.agree_fraction * g.forward_m.hypot(g.left_m) + self.agree_m
                && turn_off <= self.agree_turn_fraction * g.yaw_rad.abs() + self.agree_rad
        });
        e.inlier_fraction() >= self.min_inlier_fraction
            && e.inliers >= self.min_inliers
            && e.rms_m <= self.max_rms_m
            && m.forward_m.hypot(m.left_m) <= self.max_step_m
            && agrees
    }
}

/// Where one frame's motion came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MotionFrom {
    /// The first frame of a fused session: no motion yet.
    Start,
    /// The floor's visual odometry (combined with the car's or the command's step when
    /// there was one).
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
    /// That motion as the car's step (the camera's pan turned out), in the previous car
    /// frame (metres, radians).
    pub vo_step: Option<Pose>,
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

/// The pose fusion of one session (see the module documentation).
#[derive(Debug, Clone)]
pub struct PoseEstimator {
    /// The car's (or the commands') calibration as the floor sees it.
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
            calibration: Calibration::new(params.calibration),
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
    pub fn calibration(&self) -> &Calibration {
        &self.calibration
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
                vo_step: None,
            });
        };
        // The car's own step and the camera's, in the previous car and camera frames.
        let gyro = source == Some(PoseSource::CommandsGyro);
        let (own_from, raw_own) = if commands {
            (OwnStep::Car, Some(relative(&prev.car, car)))
        } else {
            (OwnStep::Command, self.commanded)
        };
        let learnt = self.calibration.learnt();
        let own = raw_own.map(|s| learnt.map_or(s, |l| l.correct(&s, !gyro)));
        let to_camera = |step: &Pose| compose(&compose(&turn(-prev.pan_rad), step), &turn(pan_rad));
        let guess = own.or(self.last_visual);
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
        let vo_step = vo.map(|e| {
            compose(
                &compose(&turn(prev.pan_rad), &as_pose(&e.motion)),
                &turn(-pan_rad),
            )
        });
        let p = &self.params;
        let trusted = vo.filter(|e| p.trusts(e, predicted.as_ref()));
        let (step, quality, from) = match (trusted.zip(vo_step), own) {
            (Some((e, visual)), own) => {
                self.last_visual = Some(visual);
                let seen = p.noise.visual(visual, &e);
                match (own, raw_own) {
                    (Some(o), Some(raw)) => {
                        self.calibration.learn(&visual, &raw);
                        let (step, share) = fuse(&seen, &p.noise.own(o, own_from, learnt.as_ref()));
                        (step, share, MotionFrom::Visual)
                    }
                    _ => (visual, 1.0, MotionFrom::Visual),
                }
            }
            (None, Some(o)) if commands => (o, 0.0, MotionFrom::Car),
            (None, o) => (o.unwrap_or(turn(0.0)), 0.0, MotionFrom::Commanded),
        };
        let pose = compose(&prev.fused, &step);
        self.keep(small, mask, car, pan_rad, pose);
        Some(PoseFix {
            pose,
            quality,
            from,
            vo,
            vo_step,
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

    const MOUNT: CameraMount = CameraMount::SIMULATED_CAR;

    fn pose(x_m: f64, y_m: f64, yaw_rad: f64) -> Pose {
        Pose { x_m, y_m, yaw_rad }
    }

    fn close(a: &Pose, b: &Pose, tol_m: f64, tol_rad: f64) -> bool {
        (a.x_m - b.x_m).hypot(a.y_m - b.y_m) < tol_m
            && groundnav_protocol::wrap_angle(a.yaw_rad - b.yaw_rad).abs() < tol_rad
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

    #[test]
    fn compose_and_relative_undo_each_other() {
        let a = pose(1.0, -2.0, 0.7);
        let b = pose(0.3, 0.1, -0.2);
        let c = compose(&a, &b);
        assert!(close(&relative(&a, &c), &b, 1e-12, 1e-12));
        assert!(close(&compose(&a, &relative(&a, &c)), &c, 1e-12, 1e-12));
    }

    /// Frames from a car driving an arc on a textured floor: with `none` (the car says only
    /// its start; the session's commands, about the right speed and turn, predict the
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
                // The session's answer: about the step's speed and turn (0.06 m at 0.24 m/s
                // over 0.25 s; tan(0.106) * 0.06 / 0.16 = 0.04 rad).
                est.commanded(0.24, 0.106);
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

    /// The floor saying "stood still" with every sample agreeing, while the prediction is a
    /// 6 cm step turning 0.2 rad (what the recorded drives showed on weak texture), is not
    /// trusted; the older gate (half the length plus 3 cm, no turn test) let exactly it
    /// through. A motion near the prediction (8 % short, 0.01 rad off) is trusted, and so is
    /// standing still when standing was predicted; too few inliers are not.
    #[test]
    fn a_floor_that_says_stood_still_is_not_trusted_against_a_turning_step() {
        let seen = |forward_m, left_m, yaw_rad, inliers| VoEstimate {
            motion: PlanarMotion {
                forward_m,
                left_m,
                yaw_rad,
            },
            tracked: 300,
            inliers,
            rms_m: 0.003,
        };
        let turning = PlanarMotion {
            forward_m: 0.06,
            left_m: 0.006,
            yaw_rad: 0.2,
        };
        let standing = PlanarMotion::default();
        let p = FusionParams::default();
        let older = FusionParams {
            agree_fraction: 0.5,
            agree_m: 0.03,
            agree_rad: f64::INFINITY,
            ..p
        };
        let still = seen(0.0003, 0.0, 0.01, 280);
        assert!(!p.trusts(&still, Some(&turning)));
        assert!(older.trusts(&still, Some(&turning)), "the older gate");
        assert!(p.trusts(&seen(0.055, 0.004, 0.19, 200), Some(&turning)));
        assert!(p.trusts(&still, Some(&standing)));
        assert!(p.trusts(&still, None), "nothing to agree with");
        assert!(!p.trusts(&seen(0.055, 0.004, 0.19, 30), Some(&turning)));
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
