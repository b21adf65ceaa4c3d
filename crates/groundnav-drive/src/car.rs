//! The simulated car: a kinematic bicycle (rear-wheel drive, steering servo) moved by each
//! command for one simulation step, with seeded noise on what the wheels really do, and
//! odometry (wheel distance and heading increments with drift) that gives the pose the car
//! believes and sends with its frames.

use groundnav_core::camera::CameraMount;
use groundnav_plan::control::SeededNoise;
use groundnav_plan::control::{Pose, Vehicle};
use serde::Serialize;

/// The car's build and its noise. Hobby-car numbers by default.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CarParams {
    /// Distance between the axles, metres.
    pub wheelbase_m: f64,
    /// Largest steering angle either way, radians.
    pub max_steer_rad: f64,
    /// Cruise speed the server is told, metres per second.
    pub speed_m_s: f64,
    /// Largest speed the motor gives, metres per second.
    pub max_speed_m_s: f64,
    /// Radius of the car's footprint disc, metres (collisions, and the server's inflation).
    pub radius_m: f64,
    /// Camera height above the floor, metres.
    pub camera_height_m: f64,
    /// Camera downward pitch, radians.
    pub camera_pitch_rad: f64,
    /// How far the camera's pan servo turns either way, radians (0: a fixed camera, the
    /// default; the hello then declares no pan servo).
    pub camera_max_pan_rad: f64,
    /// How fast the pan servo turns, radians per second (an SG90 hobby servo's 0.1 s per 60°
    /// unloaded is about 10; half of that by default).
    pub camera_pan_rate_rad_s: f64,
    /// Standard deviation of the relative speed error, per step (0.05 = 5 %).
    pub speed_noise: f64,
    /// Standard deviation of the steering error, radians, per step.
    pub steer_noise_rad: f64,
    /// Largest constant steering trim of the servo (drawn once per drive), radians.
    pub steer_trim_rad: f64,
    /// Standard deviation of the odometry's distance error, relative (0.02 = 2 %).
    pub odo_distance_noise: f64,
    /// Standard deviation of the odometry's heading drift, radians per metre driven.
    pub odo_heading_noise_rad_per_m: f64,
}

impl Default for CarParams {
    fn default() -> Self {
        CarParams {
            wheelbase_m: 0.14,
            max_steer_rad: 0.5,
            speed_m_s: 0.25,
            max_speed_m_s: 0.4,
            radius_m: 0.1,
            camera_height_m: CameraMount::SIMULATED_CAR.height_m,
            camera_pitch_rad: CameraMount::SIMULATED_CAR.pitch_rad,
            camera_max_pan_rad: 0.0,
            camera_pan_rate_rad_s: 5.0,
            speed_noise: 0.05,
            steer_noise_rad: 0.02,
            steer_trim_rad: 0.01,
            odo_distance_noise: 0.02,
            odo_heading_noise_rad_per_m: 0.01,
        }
    }
}

/// What the car is told to do for a step: steering (radians, + = left) and speed (m/s).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Control {
    /// Steering angle, radians.
    pub steering_rad: f64,
    /// Speed, metres per second (0 = stopped).
    pub speed_m_s: f64,
}

impl Control {
    /// Standing still, wheels straight.
    pub const STOP: Control = Control {
        steering_rad: 0.0,
        speed_m_s: 0.0,
    };
}

/// The car's state: where it truly is, and where its odometry says it is.
#[derive(Debug, Clone)]
pub struct SimCar {
    /// The build.
    pub params: CarParams,
    /// True pose, room metres and radians.
    pub truth: Pose,
    /// Odometry pose (same frame, starts equal to the truth).
    pub odometry: Pose,
    /// The camera's pan from the car's heading, radians, positive to the left (0 straight
    /// ahead; always 0 for a fixed camera).
    pub camera_pan_rad: f64,
    trim_rad: f64,
    noise: SeededNoise,
}

/// Integration sub-step, seconds (the arc is exact; sub-steps resolve collisions).
const SUBSTEP_S: f64 = 0.02;

impl SimCar {
    /// A car at `start` (x, y metres, heading radians), its noise seeded by `seed`.
    pub fn new(params: CarParams, start: [f64; 3], seed: u64) -> Self {
        let mut noise = SeededNoise::new(seed ^ 0xC0FF_EE11_D21E);
        let trim_rad = (noise.uniform() * 2.0 - 1.0) * params.steer_trim_rad;
        let pose = Pose {
            x_m: start[0],
            y_m: start[1],
            heading_rad: start[2],
        };
        SimCar {
            params,
            truth: pose,
            odometry: pose,
            camera_pan_rad: 0.0,
            trim_rad,
            noise,
        }
    }

    fn model(&self) -> Vehicle {
        Vehicle::Bicycle {
            wheelbase_m: self.params.wheelbase_m,
            max_steer_rad: self.params.max_steer_rad,
            step_rad: 0.01,
        }
    }

    /// Turns the camera's pan servo towards `target_rad` (radians from the heading, positive
    /// to the left) for `dt_s` seconds at [`CarParams::camera_pan_rate_rad_s`], within
    /// `±`[`CarParams::camera_max_pan_rad`]. A non-finite target is ignored.
    pub fn turn_camera(&mut self, target_rad: f64, dt_s: f64) {
        let p = self.params;
        if !target_rad.is_finite() {
            return;
        }
        let target = target_rad.clamp(-p.camera_max_pan_rad, p.camera_max_pan_rad);
        let reach = (p.camera_pan_rate_rad_s * dt_s).max(0.0);
        let delta = (target - self.camera_pan_rad).clamp(-reach, reach);
        self.camera_pan_rad += delta;
    }

    /// Drives `control` for `dt_s` seconds; `visit` sees the true pose after every sub-step
    /// (for collision checks). The wheels' real steering and speed carry the noise; the
    /// odometry integrates measured distance and heading increments with their own errors.
    pub fn step(&mut self, control: Control, dt_s: f64, mut visit: impl FnMut(&Pose)) {
        let p = self.params;
        let steer_cmd = control
            .steering_rad
            .clamp(-p.max_steer_rad, p.max_steer_rad);
        let speed_cmd = control.speed_m_s.clamp(-p.max_speed_m_s, p.max_speed_m_s);
        if speed_cmd == 0.0 {
            visit(&self.truth);
            return;
        }
        let steer = (steer_cmd + self.trim_rad + p.steer_noise_rad * self.noise.normal())
            .clamp(-p.max_steer_rad, p.max_steer_rad);
        let speed = speed_cmd * (1.0 + p.speed_noise * self.noise.normal());
        let model = self.model();
        let n = (dt_s / SUBSTEP_S).ceil().max(1.0) as usize;
        let h = dt_s / n as f64;
        let before = self.truth;
        for _ in 0..n {
            self.truth = model.step(self.truth, steer, speed, h);
            visit(&self.truth);
        }
        // Odometry: the wheel encoder measures the distance, the gyro the heading change.
        let dist =
            (self.truth.x_m - before.x_m).hypot(self.truth.y_m - before.y_m) * speed.signum();
        let dh = wrap(self.truth.heading_rad - before.heading_rad);
        let dist_meas = dist * (1.0 + p.odo_distance_noise * self.noise.normal());
        let dh_meas = dh + p.odo_heading_noise_rad_per_m * dist.abs().sqrt() * self.noise.normal();
        let mid = self.odometry.heading_rad + dh_meas / 2.0;
        self.odometry = Pose {
            x_m: self.odometry.x_m + dist_meas * mid.cos(),
            y_m: self.odometry.y_m + dist_meas * mid.sin(),
            heading_rad: wrap(self.odometry.heading_rad + dh_meas),
        };
        self.truth.heading_rad = wrap(self.truth.heading_rad);
    }
}

/// An angle wrapped to (-pi, pi].
pub fn wrap(a: f64) -> f64 {
    let t = std::f64::consts::TAU;
    let mut a = a % t;
    if a > std::f64::consts::PI {
        a -= t;
    } else if a <= -std::f64::consts::PI {
        a += t;
    }
    a
}

#[cfg(test)]
mod tests {
    use super::*;

    fn quiet() -> CarParams {
        CarParams {
            speed_noise: 0.0,
            steer_noise_rad: 0.0,
            steer_trim_rad: 0.0,
            odo_distance_noise: 0.0,
            odo_heading_noise_rad_per_m: 0.0,
            ..CarParams::default()
        }
    }

    #[test]
    fn a_noiseless_car_drives_the_bicycle_arc_and_odometry_agrees() {
        let mut car = SimCar::new(quiet(), [1.0, 2.0, 0.0], 1);
        let c = Control {
            steering_rad: 0.3,
            speed_m_s: 0.25,
        };
        for _ in 0..5 {
            car.step(c, 0.2, |_| {});
        }
        // 0.25 m along an arc of radius L / tan(0.3).
        let r = 0.14 / 0.3f64.tan();
        let turn = 0.25 / r;
        assert!((car.truth.heading_rad - turn).abs() < 1e-9);
        assert!((car.truth.x_m - (1.0 + r * turn.sin())).abs() < 1e-9);
        assert!((car.truth.y_m - (2.0 + r * (1.0 - turn.cos()))).abs() < 1e-9);
        assert!((car.odometry.x_m - car.truth.x_m).abs() < 1e-3);
        assert!((car.odometry.y_m - car.truth.y_m).abs() < 1e-3);
    }

    #[test]
    fn steering_is_limited_and_stop_does_not_move() {
        let mut car = SimCar::new(quiet(), [0.0, 0.0, 0.0], 1);
        car.step(Control::STOP, 1.0, |_| {});
        assert_eq!((car.truth.x_m, car.truth.y_m), (0.0, 0.0));
        let mut a = SimCar::new(quiet(), [0.0, 0.0, 0.0], 1);
        let mut b = a.clone();
        a.step(
            Control {
                steering_rad: 3.0,
                speed_m_s: 0.2,
            },
            1.0,
            |_| {},
        );
        b.step(
            Control {
                steering_rad: 0.5,
                speed_m_s: 0.2,
            },
            1.0,
            |_| {},
        );
        assert_eq!(a.truth, b.truth);
    }

    #[test]
    fn the_camera_pans_at_the_servo_rate_within_its_range() {
        let params = CarParams {
            camera_max_pan_rad: 1.0,
            camera_pan_rate_rad_s: 4.0,
            ..quiet()
        };
        let mut car = SimCar::new(params, [0.0, 0.0, 0.0], 1);
        car.turn_camera(0.7, 0.1);
        assert!(
            (car.camera_pan_rad - 0.4).abs() < 1e-12,
            "{}",
            car.camera_pan_rad
        );
        car.turn_camera(0.7, 0.1);
        assert!((car.camera_pan_rad - 0.7).abs() < 1e-12);
        car.turn_camera(-3.0, 1.0);
        assert_eq!(car.camera_pan_rad, -1.0, "clamped to the servo's range");
        car.turn_camera(f64::NAN, 1.0);
        assert_eq!(car.camera_pan_rad, -1.0);
        let mut fixed = SimCar::new(quiet(), [0.0, 0.0, 0.0], 1);
        fixed.turn_camera(0.5, 1.0);
        assert_eq!(fixed.camera_pan_rad, 0.0, "a fixed camera never pans");
    }

    #[test]
    fn noise_is_seeded() {
        let run = |seed| {
            let mut car = SimCar::new(CarParams::default(), [0.0, 0.0, 0.0], seed);
            for _ in 0..20 {
                car.step(
                    Control {
                        steering_rad: 0.1,
                        speed_m_s: 0.25,
                    },
                    0.2,
                    |_| {},
                );
            }
            (car.truth, car.odometry)
        };
        assert_eq!(run(4), run(4));
        assert_ne!(run(4), run(5));
        let (t, o) = run(4);
        assert!(
            (t.x_m - o.x_m).hypot(t.y_m - o.y_m) > 1e-6,
            "odometry drifts"
        );
    }
}
