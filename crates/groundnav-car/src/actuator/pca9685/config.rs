//! Calibration of the PCA9685 actuator, read from a JSON file (see `car.example.json` in the
//! crate).

use super::DEFAULT_ADDRESS;
use crate::actuator::ActuatorError;
use serde::Deserialize;

/// Where the board is and how the car is wired and calibrated: the `pca9685` or `robot_hat`
/// section of the car's config file ([`crate::car_config`]).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Pca9685Config {
    /// Linux I2C bus number: `/dev/i2c-N` (1 on a Raspberry Pi).
    #[serde(default = "default_bus")]
    pub i2c_bus: u32,
    /// 7-bit I2C address (64 = 0x40).
    #[serde(default = "default_address")]
    pub address: u16,
    /// PWM frequency, hertz (servos and ESCs want 50).
    #[serde(default = "default_hz")]
    pub pwm_hz: f64,
    /// The steering servo.
    pub steering: SteeringConfig,
    /// The drive motor.
    pub throttle: ThrottleConfig,
    /// The camera's pan servo, when the camera sits on one (the SunFounder car's pan/tilt
    /// mount). With it the hello declares `camera.max_pan_rad` and the server points the
    /// camera along its plan; without it the camera is taken to look straight ahead.
    #[serde(default)]
    pub pan: Option<PanConfig>,
    /// A GPIO (BCM) pulsed low for 10 ms at start to reset the board's MCU (the Robot HAT's is
    /// BCM 5; feature `gpio`). Default: none.
    #[serde(default)]
    pub reset_gpio: Option<u8>,
}

fn default_bus() -> u32 {
    1
}
fn default_address() -> u16 {
    DEFAULT_ADDRESS
}
fn default_hz() -> f64 {
    50.0
}

/// The steering servo's channel and pulses, microseconds.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SteeringConfig {
    /// PCA9685 channel, 0..=15.
    pub channel: u8,
    /// Pulse for straight ahead, µs.
    pub centre_us: f64,
    /// Pulse for full left (`+max_steer_rad`), µs.
    pub left_us: f64,
    /// Pulse for full right (`-max_steer_rad`), µs.
    pub right_us: f64,
    /// Steering angle of `left_us` / `right_us`, radians; larger commands are clamped.
    pub max_steer_rad: f64,
}

/// The camera's pan servo: channel and pulses, microseconds.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PanConfig {
    /// PCA9685 channel, 0..=15.
    pub channel: u8,
    /// Pulse for the camera straight ahead, µs.
    pub centre_us: f64,
    /// Pulse for the camera turned `max_pan_rad` to the left, µs.
    pub left_us: f64,
    /// Pulse for the camera turned `max_pan_rad` to the right, µs.
    pub right_us: f64,
    /// Pan angle of `left_us` / `right_us`, radians (0..=1.5); larger commands are clamped.
    pub max_pan_rad: f64,
}

/// The drive motor: an ESC driven like a servo, an H-bridge (PWM duty plus two direction
/// inputs, all on board channels, as on the Adafruit/TB6612 motor boards), an H-bridge whose
/// direction inputs are Raspberry Pi GPIO pins (TB6612, L298N wired to the Pi), or motors with
/// one direction pin each (the PiCar-X Robot HAT's TC1508S).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum ThrottleConfig {
    /// An ESC: a servo-like pulse, `neutral_us` stopped.
    Esc {
        /// PCA9685 channel, 0..=15.
        channel: u8,
        /// Pulse for stopped, µs.
        neutral_us: f64,
        /// Pulse for full forward (`max_speed_m_s`), µs.
        max_forward_us: f64,
        /// Pulse for full reverse (`-max_speed_m_s`), µs; equal to `neutral_us` forbids reverse.
        max_reverse_us: f64,
        /// Speed at full forward, metres per second; larger commands are clamped.
        max_speed_m_s: f64,
    },
    /// An H-bridge: duty on `pwm_channel`, direction on `in1_channel` / `in2_channel`.
    Hbridge {
        /// Channel of the PWM (enable) input.
        pwm_channel: u8,
        /// Channel of IN1 (high for forward).
        in1_channel: u8,
        /// Channel of IN2 (high for reverse).
        in2_channel: u8,
        /// Largest duty cycle, 0..=1.
        max_duty: f64,
        /// Speed at `max_duty`, metres per second.
        max_speed_m_s: f64,
    },
    /// An H-bridge (TB6612 `PWMA`/`AIN1`/`AIN2`, L298N `ENA`/`IN1`/`IN2`): duty on a board
    /// channel, direction on two GPIO pins (BCM numbers; feature `gpio`).
    GpioHbridge {
        /// Board channel of the PWM (enable) input.
        pwm_channel: u8,
        /// GPIO (BCM) of IN1, high for forward.
        in1_gpio: u8,
        /// GPIO (BCM) of IN2, high for reverse.
        in2_gpio: u8,
        /// Largest duty cycle, 0..=1.
        max_duty: f64,
        /// Speed at `max_duty`, metres per second.
        max_speed_m_s: f64,
    },
    /// Motors with a speed channel and one direction pin each, all driven alike (the PiCar-X:
    /// left P13 + BCM 23 forward low, right P12 + BCM 24 forward high).
    DirPins {
        /// The motors.
        motors: Vec<DirMotor>,
        /// Largest duty cycle, 0..=1.
        max_duty: f64,
        /// Speed at `max_duty`, metres per second.
        max_speed_m_s: f64,
    },
}

/// One motor of [`ThrottleConfig::DirPins`].
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DirMotor {
    /// Board channel of the speed (PWM) input.
    pub pwm_channel: u8,
    /// GPIO (BCM) of the direction input.
    pub dir_gpio: u8,
    /// The direction pin's level for forward.
    pub forward_high: bool,
}

impl ThrottleConfig {
    /// The GPIO pins (BCM) this throttle drives, if any.
    pub fn gpio_pins(&self) -> Vec<u8> {
        match self {
            ThrottleConfig::GpioHbridge {
                in1_gpio, in2_gpio, ..
            } => vec![*in1_gpio, *in2_gpio],
            ThrottleConfig::DirPins { motors, .. } => motors.iter().map(|m| m.dir_gpio).collect(),
            _ => Vec::new(),
        }
    }
}

pub(crate) fn bad(msg: impl Into<String>) -> ActuatorError {
    ActuatorError::Config(msg.into())
}

fn check_pulse(name: &str, us: f64) -> Result<(), ActuatorError> {
    if !(500.0..=2500.0).contains(&us) {
        return Err(bad(format!("{name} = {us} µs is outside 500..=2500 µs")));
    }
    Ok(())
}

fn check_speed(max_speed_m_s: f64) -> Result<(), ActuatorError> {
    if !(max_speed_m_s.is_finite() && max_speed_m_s > 0.0) {
        return Err(bad("throttle.max_speed_m_s must be > 0"));
    }
    Ok(())
}

fn check_duty_and_speed(max_duty: f64, max_speed_m_s: f64) -> Result<(), ActuatorError> {
    if !(max_duty > 0.0 && max_duty <= 1.0) {
        return Err(bad("throttle.max_duty must be in (0, 1]"));
    }
    check_speed(max_speed_m_s)
}

impl Pca9685Config {
    /// Parses and checks the text of a config file with a `pca9685` section.
    pub fn parse(text: &str) -> Result<Self, ActuatorError> {
        let file = crate::car_config::CarConfig::parse(text)?;
        match file.board {
            Some((crate::car_config::Board::Pca9685, drive)) => Ok(drive),
            _ => Err(bad("the config has no pca9685 section")),
        }
    }

    /// Checks ranges: channels 0..=15 and distinct, pulses 500..=2500 µs, positive limits.
    pub fn validate(&self) -> Result<(), ActuatorError> {
        if self.address > 0x7F {
            return Err(bad(format!(
                "address {} is not a 7-bit address",
                self.address
            )));
        }
        if !(24.0..=1526.0).contains(&self.pwm_hz) {
            return Err(bad(format!("pwm_hz {} is outside 24..=1526", self.pwm_hz)));
        }
        let s = &self.steering;
        check_pulse("steering.centre_us", s.centre_us)?;
        check_pulse("steering.left_us", s.left_us)?;
        check_pulse("steering.right_us", s.right_us)?;
        if !(s.max_steer_rad.is_finite() && s.max_steer_rad > 0.0) {
            return Err(bad("steering.max_steer_rad must be > 0"));
        }
        if let Some(p) = self.reset_gpio
            && p > 27
        {
            return Err(bad(format!("reset_gpio {p} is outside BCM 0..=27")));
        }
        let mut channels = vec![s.channel];
        if let Some(p) = &self.pan {
            check_pulse("pan.centre_us", p.centre_us)?;
            check_pulse("pan.left_us", p.left_us)?;
            check_pulse("pan.right_us", p.right_us)?;
            if !(p.max_pan_rad.is_finite() && p.max_pan_rad > 0.0 && p.max_pan_rad <= 1.5) {
                return Err(bad("pan.max_pan_rad must be in (0, 1.5] radians"));
            }
            channels.push(p.channel);
        }
        match &self.throttle {
            ThrottleConfig::Esc {
                channel,
                neutral_us,
                max_forward_us,
                max_reverse_us,
                max_speed_m_s,
            } => {
                channels.push(*channel);
                check_pulse("throttle.neutral_us", *neutral_us)?;
                check_pulse("throttle.max_forward_us", *max_forward_us)?;
                check_pulse("throttle.max_reverse_us", *max_reverse_us)?;
                if max_forward_us == neutral_us {
                    return Err(bad("throttle.max_forward_us equals neutral_us"));
                }
                check_speed(*max_speed_m_s)?;
            }
            ThrottleConfig::Hbridge {
                pwm_channel,
                in1_channel,
                in2_channel,
                max_duty,
                max_speed_m_s,
            } => {
                channels.extend([*pwm_channel, *in1_channel, *in2_channel]);
                check_duty_and_speed(*max_duty, *max_speed_m_s)?;
            }
            ThrottleConfig::GpioHbridge {
                pwm_channel,
                max_duty,
                max_speed_m_s,
                ..
            } => {
                channels.push(*pwm_channel);
                check_duty_and_speed(*max_duty, *max_speed_m_s)?;
            }
            ThrottleConfig::DirPins {
                motors,
                max_duty,
                max_speed_m_s,
            } => {
                if motors.is_empty() {
                    return Err(bad("throttle.motors is empty"));
                }
                channels.extend(motors.iter().map(|m| m.pwm_channel));
                check_duty_and_speed(*max_duty, *max_speed_m_s)?;
            }
        }
        let pins = self.throttle.gpio_pins();
        for (i, p) in pins.iter().enumerate() {
            if *p > 27 {
                return Err(bad(format!("GPIO {p} is outside BCM 0..=27")));
            }
            if pins[..i].contains(p) || self.reset_gpio == Some(*p) {
                return Err(bad(format!("GPIO {p} is used twice")));
            }
        }
        for (i, c) in channels.iter().enumerate() {
            if *c > 15 {
                return Err(bad(format!("channel {c} is outside 0..=15")));
            }
            if channels[..i].contains(c) {
                return Err(bad(format!("channel {c} is used twice")));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    const EXAMPLE: &str = include_str!("../../../car.example.json");

    #[test]
    fn the_example_file_parses_with_its_documented_values() {
        let c = Pca9685Config::parse(EXAMPLE).unwrap();
        assert_eq!(c.i2c_bus, 1);
        assert_eq!(c.address, 0x40);
        assert_eq!(c.pwm_hz, 50.0);
        assert_eq!(c.steering.channel, 0);
        assert_eq!(c.steering.centre_us, 1500.0);
        assert!(matches!(c.throttle, ThrottleConfig::Esc { channel: 4, .. }));
        assert!(c.pan.is_none(), "the example's camera is fixed");
    }

    /// The example with a pan servo on channel 1 (1500 µs centred, 2100 / 900 µs at 1 rad
    /// left / right).
    pub(crate) fn with_pan() -> serde_json::Value {
        let mut v: serde_json::Value = serde_json::from_str(EXAMPLE).unwrap();
        v["pca9685"]["pan"] = serde_json::json!({
            "channel": 1, "centre_us": 1500, "left_us": 2100, "right_us": 900, "max_pan_rad": 1.0
        });
        v
    }

    #[test]
    fn a_pan_servo_parses_and_bad_ones_are_refused_with_the_field_named() {
        let c = Pca9685Config::parse(&with_pan().to_string()).unwrap();
        let pan = c.pan.expect("a pan servo");
        assert_eq!(
            (pan.channel, pan.centre_us, pan.max_pan_rad),
            (1, 1500.0, 1.0)
        );
        let bad = |field: &str, v: serde_json::Value| {
            let mut b = with_pan();
            b["pca9685"]["pan"][field] = v;
            Pca9685Config::parse(&b.to_string())
                .unwrap_err()
                .to_string()
        };
        assert!(bad("channel", 0.into()).contains("used twice"));
        assert!(bad("right_us", 400.into()).contains("pan.right_us"));
        assert!(bad("max_pan_rad", 2.0.into()).contains("pan.max_pan_rad"));
        assert!(bad("tilt", 1.into()).contains("unknown field"));
    }

    #[test]
    fn bad_configs_are_refused_with_the_field_named() {
        let base: serde_json::Value = serde_json::from_str(EXAMPLE).unwrap();
        let with = |path: &[&str], v: serde_json::Value| {
            let mut b = base.clone();
            let mut cur = &mut b;
            for p in &path[..path.len() - 1] {
                cur = &mut cur[*p];
            }
            cur[path[path.len() - 1]] = v;
            Pca9685Config::parse(&b.to_string())
                .unwrap_err()
                .to_string()
        };
        assert!(
            with(&["pca9685", "steering", "left_us"], 3000.into()).contains("steering.left_us")
        );
        assert!(with(&["pca9685", "throttle", "channel"], 0.into()).contains("used twice"));
        assert!(with(&["pca9685", "steering", "channel"], 16.into()).contains("outside 0..=15"));
        assert!(with(&["pca9685", "address"], 200.into()).contains("7-bit"));
        assert!(with(&["pca9685", "bogus"], 1.into()).contains("unknown field"));
        let hb = r#"{"pca9685":{"steering":{"channel":0,"centre_us":1500,"left_us":1800,"right_us":1200,"max_steer_rad":0.5},
            "throttle":{"kind":"hbridge","pwm_channel":4,"in1_channel":5,"in2_channel":6,"max_duty":0.8,"max_speed_m_s":0.5}}}"#;
        let c = Pca9685Config::parse(hb).unwrap();
        assert_eq!(c.i2c_bus, 1, "defaults apply");
        assert_eq!(c.address, 0x40);
        assert!(c.pan.is_none(), "no pan servo unless configured");
    }
}
