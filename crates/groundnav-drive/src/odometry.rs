//! The pose the simulated car sends with its frames (`--odometry`), and the dead reckoning of
//! a car whose speed calibration is wrong.
//!
//! - `encoders` (the default, as before the flag): the simulated wheel encoder and gyro
//!   ([`crate::car::SimCar::odometry`]: 2 % distance noise, heading drift), tagged `encoders`;
//!   the server uses it as it is.
//! - `truth`: the true pose, tagged `truth`.
//! - `commands`: the commands the car applied, dead-reckoned by the car client's
//!   [`DeadReckoning`] with a calibration that is wrong by a seeded
//!   [`SPEED_CALIBRATION_ERROR`] (sign from the seed) and a seeded steering bias of
//!   [`STEERING_BIAS_RAD`]; tagged `commands`, which the server fuses with its visual odometry.
//! - `none`: the start pose in every frame, tagged `none`: the server's visual odometry alone.

use crate::car::{CarParams, Control};
use groundnav_car::odometry::DeadReckoning;
use groundnav_core::rng::Xoshiro256;
use groundnav_protocol::{Pose, PoseSource};
use serde::Serialize;

/// Relative error of the `commands` car's speed calibration (0.15 = its speeds are 15 % too
/// high or too low).
pub const SPEED_CALIBRATION_ERROR: f64 = 0.15;

/// Steering bias of the `commands` car's dead reckoning, radians (either way).
pub const STEERING_BIAS_RAD: f64 = 0.03;

/// What the simulated car sends as its pose.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum OdometryMode {
    /// The simulated wheel encoders and gyro.
    #[default]
    Encoders,
    /// The true pose.
    Truth,
    /// Dead reckoning of the commands, with a wrong calibration.
    Commands,
    /// No pose: the start only.
    None,
}

impl OdometryMode {
    /// The flag's word.
    pub fn as_str(self) -> &'static str {
        match self {
            OdometryMode::Encoders => "encoders",
            OdometryMode::Truth => "truth",
            OdometryMode::Commands => "commands",
            OdometryMode::None => "none",
        }
    }

    /// The frame header's `pose_source` for this mode.
    pub fn pose_source(self) -> PoseSource {
        match self {
            OdometryMode::Encoders => PoseSource::Encoders,
            OdometryMode::Truth => PoseSource::Truth,
            OdometryMode::Commands => PoseSource::Commands,
            OdometryMode::None => PoseSource::None,
        }
    }
}

impl std::str::FromStr for OdometryMode {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "encoders" => Ok(OdometryMode::Encoders),
            "truth" => Ok(OdometryMode::Truth),
            "commands" => Ok(OdometryMode::Commands),
            "none" => Ok(OdometryMode::None),
            _ => Err(format!(
                "odometry {s}: expected encoders, truth, commands or none"
            )),
        }
    }
}

impl std::fmt::Display for OdometryMode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// The `commands` car's dead reckoning: the controls it applied, integrated with a wrong
/// speed calibration and a steering bias.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CommandReckoner {
    reckoning: DeadReckoning,
    /// The believed speed over the commanded one (1 ± [`SPEED_CALIBRATION_ERROR`]).
    pub speed_scale: f64,
    /// Added to every commanded steering angle, radians.
    pub steer_bias_rad: f64,
}

impl CommandReckoner {
    /// Starting at `start` (metres, radians) for a car of wheelbase `wheelbase_m`; the signs
    /// of the calibration error and the bias come from `seed`.
    pub fn new(start: Pose, wheelbase_m: f64, seed: u64) -> Self {
        let mut rng = Xoshiro256::derive(seed, 0x00D0_4E7A);
        let sign = |r: &mut Xoshiro256| if r.next_u64() & 1 == 0 { 1.0 } else { -1.0 };
        Self {
            reckoning: DeadReckoning::new(start, wheelbase_m),
            speed_scale: 1.0 + sign(&mut rng) * SPEED_CALIBRATION_ERROR,
            steer_bias_rad: sign(&mut rng) * STEERING_BIAS_RAD,
        }
    }

    /// The car drove `control` for `dt_s` seconds, within `car`'s limits (as the simulated
    /// car clamps it); standing still moves nothing, bias or not.
    pub fn advance(&mut self, control: Control, car: &CarParams, dt_s: f64) {
        let speed = control
            .speed_m_s
            .clamp(-car.max_speed_m_s, car.max_speed_m_s);
        if speed == 0.0 {
            return;
        }
        let steer = control
            .steering_rad
            .clamp(-car.max_steer_rad, car.max_steer_rad);
        self.reckoning.advance(
            speed * self.speed_scale,
            (steer + self.steer_bias_rad).clamp(-car.max_steer_rad, car.max_steer_rad),
            dt_s,
        );
    }

    /// The pose it believes.
    pub fn pose(&self) -> Pose {
        self.reckoning.pose()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The calibration error and the bias have the documented sizes, their signs vary with
    /// the seed, and one second straight at 0.25 m/s is believed as 0.25 m times the scale.
    #[test]
    fn the_reckoner_is_wrong_by_the_seeded_calibration() {
        let start = Pose {
            x_m: 1.0,
            y_m: 1.0,
            yaw_rad: 0.0,
        };
        let mut scales = Vec::new();
        for seed in 0..8 {
            let r = CommandReckoner::new(start, 0.14, seed);
            assert!((r.speed_scale - 1.0).abs() - SPEED_CALIBRATION_ERROR < 1e-12);
            assert!((r.steer_bias_rad.abs() - STEERING_BIAS_RAD).abs() < 1e-12);
            scales.push(r.speed_scale);
        }
        assert!(scales.iter().any(|&s| s > 1.0) && scales.iter().any(|&s| s < 1.0));
        let mut r = CommandReckoner::new(start, 0.14, 3);
        r.steer_bias_rad = 0.0;
        let go = Control {
            steering_rad: 0.0,
            speed_m_s: 0.25,
        };
        r.advance(go, &CarParams::default(), 1.0);
        assert!((r.pose().x_m - 1.0 - 0.25 * r.speed_scale).abs() < 1e-12);
        let before = r.pose();
        let mut biased = CommandReckoner::new(start, 0.14, 3);
        biased.advance(Control::STOP, &CarParams::default(), 1.0);
        assert_eq!(biased.pose(), start, "standing still");
        assert_ne!(before, start);
        assert_eq!(
            "commands".parse::<OdometryMode>(),
            Ok(OdometryMode::Commands)
        );
        assert!("gps".parse::<OdometryMode>().is_err());
    }
}
