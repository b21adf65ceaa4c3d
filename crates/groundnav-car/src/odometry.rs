//! Dead reckoning: the car's pose from the motion it was commanded.
//!
//! A car without wheel encoders knows only what it told its motor and servo. [`DeadReckoning`]
//! integrates those commands with the kinematic bicycle model (rear axle, wheelbase `L`):
//! yaw rate `ω = v tan(δ) / L`, and over a period `dt` the exact arc (`x += (sin(θ + ω dt) −
//! sin θ) v / ω`, `y −= (cos(θ + ω dt) − cos θ) v / ω`), a straight line when `ω` is 0. The
//! commands come as the normalised values hobby controllers use (throttle and steering in
//! `[-1, 1]`), turned into a speed and a steering angle by a [`MotionCalibration`]. Its error
//! grows with the distance (a wrong speed calibration scales the path; a steering bias bends
//! it): the server's own estimate is what corrects it.
//!
//! [`CommandOdometry`] is the live car's use of it without sensors: told each command applied
//! (and each stop) with the time, it gives the pose at any later time. The session uses
//! [`crate::fused_odometry::FusedOdometry`], which is the same with no sensors and takes wheel
//! encoders' distance and a gyro's heading in place of the commanded ones when fitted.

use groundnav_protocol::Pose;
use std::time::Instant;

/// How normalised commands become motion.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MotionCalibration {
    /// Speed at throttle 1.0, metres per second (measure it: the time to drive a known
    /// distance at a fixed throttle). Speed is taken as proportional to throttle.
    pub speed_at_full_throttle_m_s: f64,
    /// Front-wheel angle at steering 1.0, radians.
    pub steer_at_full_rad: f64,
    /// Whether positive steering turns right, as in Donkey Car and most RC transmitters
    /// (`true`), or left, as in this project's commands (`false`).
    pub positive_steering_turns_right: bool,
    /// Distance between the axles, metres.
    pub wheelbase_m: f64,
}

impl MotionCalibration {
    /// The speed (m/s) and steering angle (radians, positive left) of normalised `throttle`
    /// and `steering`, each clamped to `[-1, 1]`; non-finite values count as 0.
    pub fn motion(&self, throttle: f64, steering: f64) -> (f64, f64) {
        let unit = |v: f64| {
            if v.is_finite() {
                v.clamp(-1.0, 1.0)
            } else {
                0.0
            }
        };
        let sign = if self.positive_steering_turns_right {
            -1.0
        } else {
            1.0
        };
        (
            unit(throttle) * self.speed_at_full_throttle_m_s,
            sign * unit(steering) * self.steer_at_full_rad,
        )
    }
}

/// The pose integrated from commanded speed and steering.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DeadReckoning {
    pose: Pose,
    wheelbase_m: f64,
    distance_m: f64,
}

impl DeadReckoning {
    /// Starting at `start`, for a car of wheelbase `wheelbase_m` (metres, positive).
    pub fn new(start: Pose, wheelbase_m: f64) -> Self {
        Self {
            pose: start,
            wheelbase_m: wheelbase_m.max(1e-3),
            distance_m: 0.0,
        }
    }

    /// The pose now.
    pub fn pose(&self) -> Pose {
        self.pose
    }

    /// Path length integrated so far, metres (reversing counts as distance too).
    pub fn distance_m(&self) -> f64 {
        self.distance_m
    }

    /// Drives `dt_s` seconds at `speed_m_s` (negative: reversing) with the front wheels at
    /// `steering_rad` (positive left); non-finite or negative durations move nothing.
    pub fn advance(&mut self, speed_m_s: f64, steering_rad: f64, dt_s: f64) {
        if !(dt_s.is_finite() && dt_s > 0.0 && speed_m_s.is_finite() && steering_rad.is_finite()) {
            return;
        }
        let s = speed_m_s * dt_s;
        self.advance_arc(s, self.yaw_change(s, steering_rad));
    }

    /// The heading change of driving `s_m` metres with the front wheels at `steering_rad`
    /// (the bicycle: `s tan(δ) / L`), radians.
    pub fn yaw_change(&self, s_m: f64, steering_rad: f64) -> f64 {
        s_m * steering_rad.tan() / self.wheelbase_m
    }

    /// Drives `s_m` metres along the rear axle's path (negative: reversing) while the heading
    /// turns by `dtheta_rad`, as an arc of constant curvature (a straight line when the turn
    /// is below 1e-9 rad; a turn on the spot when `s_m` is 0). Non-finite values move nothing.
    pub fn advance_arc(&mut self, s_m: f64, dtheta_rad: f64) {
        if !(s_m.is_finite() && dtheta_rad.is_finite()) {
            return;
        }
        let p = &mut self.pose;
        if dtheta_rad.abs() < 1e-9 {
            p.x_m += s_m * p.yaw_rad.cos();
            p.y_m += s_m * p.yaw_rad.sin();
        } else {
            let r = s_m / dtheta_rad;
            p.x_m += r * ((p.yaw_rad + dtheta_rad).sin() - p.yaw_rad.sin());
            p.y_m -= r * ((p.yaw_rad + dtheta_rad).cos() - p.yaw_rad.cos());
            p.yaw_rad = wrap(p.yaw_rad + dtheta_rad);
        }
        self.distance_m += s_m.abs();
    }
}

/// Dead reckoning of a live car from the commands its session applied, on the monotonic
/// clock: between two changes the car is taken to drive the last applied speed and steering
/// (speed 0 after a stop, a watchdog stop included). Speeds are the commanded metres per
/// second as the actuator's calibration turns them into throttle (so a wrong calibration
/// scales the path); steering is clamped to `±max_steer_rad`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CommandOdometry {
    /// The pose at `since`.
    at_change: DeadReckoning,
    /// When the current motion began.
    since: Instant,
    speed_m_s: f64,
    steering_rad: f64,
    max_steer_rad: f64,
}

impl CommandOdometry {
    /// Standing at `start` at time `now`, for a car of wheelbase `wheelbase_m` (metres) whose
    /// steering turns at most `max_steer_rad` either way (radians).
    pub fn new(start: Pose, wheelbase_m: f64, max_steer_rad: f64, now: Instant) -> Self {
        Self {
            at_change: DeadReckoning::new(start, wheelbase_m),
            since: now,
            speed_m_s: 0.0,
            steering_rad: 0.0,
            max_steer_rad: max_steer_rad.abs(),
        }
    }

    /// From `now` on the car drives at `speed_m_s` (negative: reversing) with its wheels at
    /// `steering_rad` (positive left); a non-finite value counts as 0. A time before the last
    /// change counts as that change's time.
    pub fn apply(&mut self, speed_m_s: f64, steering_rad: f64, now: Instant) {
        let now = now.max(self.since);
        self.at_change = self.dead_reckoning_at(now);
        self.since = now;
        let finite = |v: f64| if v.is_finite() { v } else { 0.0 };
        self.speed_m_s = finite(speed_m_s);
        self.steering_rad = finite(steering_rad).clamp(-self.max_steer_rad, self.max_steer_rad);
    }

    /// The car stopped at `now`.
    pub fn stop(&mut self, now: Instant) {
        self.apply(0.0, 0.0, now);
    }

    /// The pose at time `at` (at the last change if `at` is earlier).
    pub fn pose_at(&self, at: Instant) -> Pose {
        self.dead_reckoning_at(at).pose()
    }

    /// Path length driven by time `at`, metres.
    pub fn distance_at(&self, at: Instant) -> f64 {
        self.dead_reckoning_at(at).distance_m()
    }

    fn dead_reckoning_at(&self, at: Instant) -> DeadReckoning {
        let mut d = self.at_change;
        let dt = at.saturating_duration_since(self.since).as_secs_f64();
        d.advance(self.speed_m_s, self.steering_rad, dt);
        d
    }
}

/// An angle in `(-π, π]`.
pub(crate) fn wrap(a: f64) -> f64 {
    let t = a.rem_euclid(std::f64::consts::TAU);
    if t > std::f64::consts::PI {
        t - std::f64::consts::TAU
    } else {
        t
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    const ORIGIN: Pose = Pose {
        x_m: 0.0,
        y_m: 0.0,
        yaw_rad: 0.0,
    };

    /// Straight ahead: the distance along the heading.
    #[test]
    fn straight_motion_follows_the_heading() {
        let mut d = DeadReckoning::new(
            Pose {
                yaw_rad: PI / 2.0,
                ..ORIGIN
            },
            0.2,
        );
        d.advance(0.5, 0.0, 2.0);
        let p = d.pose();
        assert!(p.x_m.abs() < 1e-12 && (p.y_m - 1.0).abs() < 1e-12, "{p:?}");
        assert!((d.distance_m() - 1.0).abs() < 1e-12);
    }

    /// A constant left turn traces the circle of radius L / tan(δ): a quarter of it ends at
    /// (R, R) heading +90°, and many small steps give the same as one large one (the arc is
    /// exact, not Euler).
    #[test]
    fn a_constant_turn_traces_the_exact_circle() {
        let (l, delta, v) = (0.25, 0.3f64, 0.8);
        let r = l / delta.tan();
        let quarter_s = (PI / 2.0) * r / v;
        let mut one = DeadReckoning::new(ORIGIN, l);
        one.advance(v, delta, quarter_s);
        let mut many = DeadReckoning::new(ORIGIN, l);
        for _ in 0..1000 {
            many.advance(v, delta, quarter_s / 1000.0);
        }
        for p in [one.pose(), many.pose()] {
            assert!((p.x_m - r).abs() < 1e-9, "{p:?} vs R {r}");
            assert!((p.y_m - r).abs() < 1e-9, "{p:?} vs R {r}");
            assert!((p.yaw_rad - PI / 2.0).abs() < 1e-9, "{p:?}");
        }
        // A full circle comes back to the start, heading wrapped.
        let mut full = DeadReckoning::new(ORIGIN, l);
        full.advance(v, delta, 4.0 * quarter_s);
        let p = full.pose();
        assert!(p.x_m.abs() < 1e-9 && p.y_m.abs() < 1e-9 && p.yaw_rad.abs() < 1e-9);
    }

    /// Right turns go to negative y; reversing drives backwards; nonsense moves nothing.
    #[test]
    fn signs_reversing_and_bad_input() {
        let mut d = DeadReckoning::new(ORIGIN, 0.2);
        d.advance(0.5, -0.2, 1.0);
        assert!(d.pose().y_m < 0.0 && d.pose().yaw_rad < 0.0);
        let mut back = DeadReckoning::new(ORIGIN, 0.2);
        back.advance(-0.5, 0.0, 1.0);
        assert!((back.pose().x_m + 0.5).abs() < 1e-12);
        assert!((back.distance_m() - 0.5).abs() < 1e-12);
        let before = back;
        back.advance(f64::NAN, 0.0, 1.0);
        back.advance(0.5, 0.0, -1.0);
        back.advance(0.5, f64::INFINITY, 1.0);
        assert_eq!(back, before);
    }

    /// Live dead reckoning: 2 s at 0.5 m/s straight, a stop, then time passes without
    /// motion; a turn is clamped to the steering lock; a frame older than the last change gets
    /// the pose of that change.
    #[test]
    fn command_odometry_integrates_what_was_applied_over_time() {
        use std::time::Duration;
        let t0 = Instant::now();
        let at = |s: f64| t0 + Duration::from_secs_f64(s);
        let mut o = CommandOdometry::new(ORIGIN, 0.2, 0.4, t0);
        assert_eq!(o.pose_at(at(5.0)), ORIGIN, "standing until a command");
        o.apply(0.5, 0.0, at(1.0));
        let p = o.pose_at(at(2.0));
        assert!((p.x_m - 0.5).abs() < 1e-9 && p.y_m.abs() < 1e-12, "{p:?}");
        o.stop(at(3.0));
        let p = o.pose_at(at(10.0));
        assert!((p.x_m - 1.0).abs() < 1e-9, "{p:?}");
        assert!((o.distance_at(at(10.0)) - 1.0).abs() < 1e-9);
        // Older than the stop: the stop's pose.
        assert!((o.pose_at(at(2.5)).x_m - 1.0).abs() < 1e-9);
        // A turn asked beyond the lock drives the lock's circle: yaw rate v tan(0.4) / L.
        o.apply(0.5, 2.0, at(10.0));
        let yaw = o.pose_at(at(11.0)).yaw_rad;
        assert!((yaw - 0.5 * 0.4f64.tan() / 0.2).abs() < 1e-9, "{yaw}");
        // Nonsense speeds stand still.
        o.apply(f64::NAN, 0.0, at(11.0));
        assert_eq!(o.pose_at(at(11.0)), o.pose_at(at(20.0)));
    }

    /// Donkey-style commands: positive steering turns right, throttle scales the speed.
    #[test]
    fn calibration_maps_normalised_commands() {
        let c = MotionCalibration {
            speed_at_full_throttle_m_s: 2.0,
            steer_at_full_rad: 0.4,
            positive_steering_turns_right: true,
            wheelbase_m: 0.2,
        };
        assert_eq!(c.motion(0.5, 1.0), (1.0, -0.4));
        assert_eq!(c.motion(2.0, -3.0), (2.0, 0.4), "clamped to [-1, 1]");
        assert_eq!(c.motion(f64::NAN, f64::NAN), (0.0, 0.0));
        let left = MotionCalibration {
            positive_steering_turns_right: false,
            ..c
        };
        assert_eq!(left.motion(0.5, 1.0), (1.0, 0.4));
    }
}
