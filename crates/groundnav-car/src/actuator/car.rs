//! Steering angles and speeds to a board's pulses and duty cycles: [`CarActuator`] over any
//! [`PwmBoard`] (the PCA9685, the Robot HAT) with GPIO pins for motor drivers wired to the Pi.

use super::board::{ChannelUse, DigitalPins, PwmBoard};
use super::pca9685::{I2cBus, Pca9685, Pca9685Config, ThrottleConfig};
use crate::actuator::{Actuator, ActuatorError, DriveCommand, StopReason};

/// The servo pulse for a steering angle, µs: linear from `centre_us` to `left_us` for positive
/// (left) angles and to `right_us` for negative ones, clamped at `max_steer_rad`.
pub fn steering_pulse_us(cfg: &super::pca9685::SteeringConfig, steering_rad: f64) -> f64 {
    servo_pulse_us(
        [cfg.right_us, cfg.centre_us, cfg.left_us],
        steering_rad,
        cfg.max_steer_rad,
    )
}

/// The pan servo's pulse for a pan angle, µs, the same way: `left_us` at `+max_pan_rad`
/// (camera turned left), `right_us` at `-max_pan_rad`, clamped.
pub fn pan_pulse_us(cfg: &super::pca9685::PanConfig, pan_rad: f64) -> f64 {
    servo_pulse_us(
        [cfg.right_us, cfg.centre_us, cfg.left_us],
        pan_rad,
        cfg.max_pan_rad,
    )
}

/// A servo's pulse (µs) for `angle_rad`: linear from the centre pulse to the left one for
/// positive angles up to `max_rad`, to the right one for negative angles, clamped; centred for
/// a non-finite angle. `pulses` are right, centre and left, µs.
fn servo_pulse_us(pulses: [f64; 3], angle_rad: f64, max_rad: f64) -> f64 {
    let [right, centre, left] = pulses;
    let f = if angle_rad.is_finite() {
        (angle_rad / max_rad).clamp(-1.0, 1.0)
    } else {
        0.0
    };
    if f >= 0.0 {
        centre + f * (left - centre)
    } else {
        centre + (-f) * (right - centre)
    }
}

/// What the throttle outputs should be.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ThrottleOutput {
    /// An ESC pulse, µs.
    Pulse(f64),
    /// H-bridge duty (0..=1) and direction (`true` forward).
    Duty {
        /// Duty cycle, 0..=1.
        duty: f64,
        /// Forward (IN1 high) or reverse (IN2 high).
        forward: bool,
    },
}

/// The throttle output for a speed, metres per second, clamped at `max_speed_m_s` (and at
/// neutral for reverse when the ESC has no reverse range).
pub fn throttle_output(cfg: &ThrottleConfig, speed_m_s: f64) -> ThrottleOutput {
    let speed = if speed_m_s.is_finite() {
        speed_m_s
    } else {
        0.0
    };
    match cfg {
        ThrottleConfig::Esc {
            neutral_us,
            max_forward_us,
            max_reverse_us,
            max_speed_m_s,
            ..
        } => {
            let f = (speed / max_speed_m_s).clamp(-1.0, 1.0);
            let us = if f >= 0.0 {
                neutral_us + f * (max_forward_us - neutral_us)
            } else {
                neutral_us + (-f) * (max_reverse_us - neutral_us)
            };
            ThrottleOutput::Pulse(us)
        }
        ThrottleConfig::Hbridge {
            max_duty,
            max_speed_m_s,
            ..
        }
        | ThrottleConfig::GpioHbridge {
            max_duty,
            max_speed_m_s,
            ..
        }
        | ThrottleConfig::DirPins {
            max_duty,
            max_speed_m_s,
            ..
        } => {
            let f = (speed / max_speed_m_s).clamp(-1.0, 1.0);
            ThrottleOutput::Duty {
                duty: f.abs() * max_duty,
                forward: f >= 0.0,
            }
        }
    }
}

/// A car on a PWM board: a steering servo, a throttle (ESC, H-bridge on board channels or on
/// GPIO pins, or motors with direction pins), and optionally the camera's pan servo. GPIO
/// pins, when the throttle uses them, come from `pins`.
pub struct CarActuator<P: PwmBoard> {
    board: P,
    pins: Option<Box<dyn DigitalPins>>,
    cfg: Pca9685Config,
}

/// The SunFounder PiCar's PCA9685 board as a [`CarActuator`] (the name this crate had for it).
pub type PiCarActuator<B> = CarActuator<Pca9685<B>>;

impl<B: I2cBus> CarActuator<Pca9685<B>> {
    /// Initialises the PCA9685 on `bus` and puts the car at rest (centred, neutral). A
    /// throttle on GPIO pins needs [`CarActuator::with_board`].
    pub fn new(bus: B, cfg: Pca9685Config) -> Result<Self, ActuatorError> {
        cfg.validate()?;
        let chip = Pca9685::init(bus, cfg.pwm_hz)?;
        Self::with_board(chip, None, cfg)
    }

    /// The board (tests read the bus).
    pub fn chip(&self) -> &Pca9685<B> {
        &self.board
    }
}

impl<P: PwmBoard> CarActuator<P> {
    /// Prepares the channels of `board` the config uses, drives `pins` for a throttle on GPIO,
    /// and puts the car at rest (centred, neutral, camera centred).
    pub fn with_board(
        mut board: P,
        pins: Option<Box<dyn DigitalPins>>,
        cfg: Pca9685Config,
    ) -> Result<Self, ActuatorError> {
        cfg.validate()?;
        if !cfg.throttle.gpio_pins().is_empty() && pins.is_none() {
            return Err(ActuatorError::Config(
                "the throttle's direction pins are GPIO pins: this build or setup has no GPIO \
                 (build with --features gpio)"
                    .into(),
            ));
        }
        board.prepare(cfg.steering.channel, ChannelUse::Servo)?;
        if let Some(p) = &cfg.pan {
            board.prepare(p.channel, ChannelUse::Servo)?;
        }
        match &cfg.throttle {
            ThrottleConfig::Esc { channel, .. } => board.prepare(*channel, ChannelUse::Servo)?,
            ThrottleConfig::Hbridge { pwm_channel, .. }
            | ThrottleConfig::GpioHbridge { pwm_channel, .. } => {
                board.prepare(*pwm_channel, ChannelUse::Motor)?
            }
            ThrottleConfig::DirPins { motors, .. } => {
                for m in motors {
                    board.prepare(m.pwm_channel, ChannelUse::Motor)?;
                }
            }
        }
        let mut car = CarActuator { board, pins, cfg };
        car.output(0.0, 0.0)?;
        car.point_camera(0.0)?;
        Ok(car)
    }

    /// The board.
    pub fn board(&self) -> &P {
        &self.board
    }

    fn pin(&mut self, pin: u8, high: bool) -> Result<(), ActuatorError> {
        match &mut self.pins {
            Some(p) => Ok(p.set_pin(pin, high)?),
            None => Err(ActuatorError::Config("no GPIO pins".into())),
        }
    }

    fn output(&mut self, steering_rad: f64, speed_m_s: f64) -> Result<(), ActuatorError> {
        let s = self.cfg.steering;
        self.board
            .set_pulse_us(s.channel, steering_pulse_us(&s, steering_rad))?;
        let out = throttle_output(&self.cfg.throttle, speed_m_s);
        match (self.cfg.throttle.clone(), out) {
            (ThrottleConfig::Esc { channel, .. }, ThrottleOutput::Pulse(us)) => {
                self.board.set_pulse_us(channel, us)?;
            }
            (
                ThrottleConfig::Hbridge {
                    pwm_channel,
                    in1_channel,
                    in2_channel,
                    ..
                },
                ThrottleOutput::Duty { duty, forward },
            ) => {
                if duty_counts(duty) == 0 {
                    // Both inputs low: the bridge coasts.
                    self.board.set_duty(pwm_channel, 0.0)?;
                    self.board.set_digital(in1_channel, false)?;
                    self.board.set_digital(in2_channel, false)?;
                } else {
                    self.board.set_digital(in1_channel, forward)?;
                    self.board.set_digital(in2_channel, !forward)?;
                    self.board.set_duty(pwm_channel, duty)?;
                }
            }
            (
                ThrottleConfig::GpioHbridge {
                    pwm_channel,
                    in1_gpio,
                    in2_gpio,
                    ..
                },
                ThrottleOutput::Duty { duty, forward },
            ) => {
                if duty_counts(duty) == 0 {
                    self.board.set_duty(pwm_channel, 0.0)?;
                    self.pin(in1_gpio, false)?;
                    self.pin(in2_gpio, false)?;
                } else {
                    self.pin(in1_gpio, forward)?;
                    self.pin(in2_gpio, !forward)?;
                    self.board.set_duty(pwm_channel, duty)?;
                }
            }
            (ThrottleConfig::DirPins { motors, .. }, ThrottleOutput::Duty { duty, forward }) => {
                for m in motors {
                    // Direction first, so the motor never spins the old way at the new duty.
                    self.pin(m.dir_gpio, forward == m.forward_high)?;
                    self.board.set_duty(m.pwm_channel, duty)?;
                }
            }
            _ => unreachable!("throttle_output follows the config's kind"),
        }
        Ok(())
    }
}

/// A duty cycle's 12-bit counts: 0 means the motor is off.
fn duty_counts(duty: f64) -> u16 {
    (duty * 4095.0).round().clamp(0.0, 4095.0) as u16
}

impl<P: PwmBoard> Actuator for CarActuator<P> {
    fn apply(&mut self, command: &DriveCommand) -> Result<(), ActuatorError> {
        self.output(command.steering_rad, command.speed_m_s)
    }

    fn stop(&mut self, _reason: &StopReason) -> Result<(), ActuatorError> {
        self.output(0.0, 0.0)
    }

    /// Sets the pan servo's pulse (nothing without a pan servo in the config). [`Actuator::stop`]
    /// leaves the camera where it points (a server's stop command carries its own pan, 0).
    fn point_camera(&mut self, pan_rad: f64) -> Result<(), ActuatorError> {
        if let Some(p) = self.cfg.pan {
            self.board
                .set_pulse_us(p.channel, pan_pulse_us(&p, pan_rad))?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::super::pca9685::{RecordingBus, SteeringConfig};
    use super::*;

    /// The example config with a pan servo on channel 1.
    fn cfg() -> Pca9685Config {
        Pca9685Config::parse(&super::super::pca9685::config_tests::with_pan().to_string()).unwrap()
    }

    #[test]
    fn steering_and_throttle_map_linearly_and_clamp() {
        let s = SteeringConfig {
            channel: 0,
            centre_us: 1500.0,
            left_us: 1900.0,
            right_us: 1100.0,
            max_steer_rad: 0.5,
        };
        assert_eq!(steering_pulse_us(&s, 0.0), 1500.0);
        assert_eq!(steering_pulse_us(&s, 0.25), 1700.0);
        assert_eq!(steering_pulse_us(&s, -0.5), 1100.0);
        assert_eq!(steering_pulse_us(&s, 3.0), 1900.0);
        assert_eq!(steering_pulse_us(&s, f64::NAN), 1500.0);
        let esc = ThrottleConfig::Esc {
            channel: 4,
            neutral_us: 1500.0,
            max_forward_us: 1700.0,
            max_reverse_us: 1300.0,
            max_speed_m_s: 1.0,
        };
        assert_eq!(throttle_output(&esc, 0.5), ThrottleOutput::Pulse(1600.0));
        assert_eq!(throttle_output(&esc, -2.0), ThrottleOutput::Pulse(1300.0));
        let hb = ThrottleConfig::Hbridge {
            pwm_channel: 4,
            in1_channel: 5,
            in2_channel: 6,
            max_duty: 0.8,
            max_speed_m_s: 0.5,
        };
        assert_eq!(
            throttle_output(&hb, -0.25),
            ThrottleOutput::Duty {
                duty: 0.4,
                forward: false
            }
        );
    }

    #[test]
    fn commands_become_the_expected_register_writes() {
        let mut car = PiCarActuator::new(RecordingBus::default(), cfg()).unwrap();
        // Init (5 writes), then rest: steering 1500 µs = 307, throttle 1500 µs = 307, and the
        // pan servo (channel 1, registers from 0x0A) centred at 1500 µs.
        let w = &car.chip().bus().writes;
        assert_eq!(w.len(), 8);
        assert_eq!(w[5], vec![0x06, 0, 0, 0x33, 0x01]);
        assert_eq!(w[6], vec![0x16, 0, 0, 0x33, 0x01]);
        assert_eq!(w[7], vec![0x0A, 0, 0, 0x33, 0x01]);
        car.apply(&DriveCommand {
            seq: 1,
            steering_rad: 0.225, // half of 0.45 left: 1500 + 0.5 * 400 = 1700 µs = 348 counts
            speed_m_s: 0.5,      // half of 1.0 m/s: 1500 + 0.5 * 200 = 1600 µs = 328 counts
            reason: groundnav_protocol::Reason::Tracking,
        })
        .unwrap();
        car.stop(&StopReason::Watchdog { deadline_ms: 300 })
            .unwrap();
        // Half of 1.0 rad to the left: 1500 + 0.5 * 600 = 1800 µs = 369 counts; beyond the
        // range to the right: clamped at 900 µs = 184 counts.
        car.point_camera(0.5).unwrap();
        car.point_camera(-4.0).unwrap();
        let w = &car.chip().bus().writes;
        assert_eq!(w[8], vec![0x06, 0, 0, 0x5C, 0x01]); // 348 = 0x15C
        assert_eq!(w[9], vec![0x16, 0, 0, 0x48, 0x01]); // 328 = 0x148
        assert_eq!(w[10], vec![0x06, 0, 0, 0x33, 0x01]);
        assert_eq!(w[11], vec![0x16, 0, 0, 0x33, 0x01]);
        assert_eq!(w[12], vec![0x0A, 0, 0, 0x71, 0x01]); // 369 = 0x171
        assert_eq!(w[13], vec![0x0A, 0, 0, 0xB8, 0x00]); // 184 = 0xB8
        assert_eq!(w.len(), 14);
        // Without a pan servo in the config, pointing the camera writes nothing.
        let mut fixed = cfg();
        fixed.pan = None;
        let mut car = PiCarActuator::new(RecordingBus::default(), fixed).unwrap();
        car.point_camera(0.5).unwrap();
        assert_eq!(car.chip().bus().writes.len(), 7);
    }

    #[test]
    fn a_picar_x_on_the_robot_hat_writes_the_hats_registers_and_pins() {
        use super::super::board::SharedPins;
        use super::super::robot_hat::RobotHat;
        let text = r#"{"robot_hat": {
            "steering": {"channel": 2, "centre_us": 1500, "left_us": 1800, "right_us": 1200, "max_steer_rad": 0.5},
            "throttle": {"kind": "dir_pins", "max_duty": 0.8, "max_speed_m_s": 0.8, "motors": [
                {"pwm_channel": 13, "dir_gpio": 23, "forward_high": false},
                {"pwm_channel": 12, "dir_gpio": 24, "forward_high": true}]}}}"#;
        let (_, cfg) = crate::car_config::CarConfig::parse(text)
            .unwrap()
            .board
            .unwrap();
        let pins = SharedPins::default();
        let mut car = CarActuator::with_board(
            RobotHat::new(RecordingBus::default()),
            Some(Box::new(pins.clone())),
            cfg,
        )
        .unwrap();
        car.apply(&DriveCommand {
            seq: 1,
            steering_rad: -0.25, // half right: 1350 µs = round(1350 / 20 025 * 4096) = 276
            speed_m_s: 0.4,      // half of 0.8 m/s: duty 0.4 of 4095 = 1638 = 0x0666
            reason: groundnav_protocol::Reason::Tracking,
        })
        .unwrap();
        car.apply(&DriveCommand {
            seq: 2,
            steering_rad: 0.0,
            speed_m_s: -0.2, // a quarter back: duty 0.2 = 819 = 0x0333
            reason: groundnav_protocol::Reason::Reversing,
        })
        .unwrap();
        assert_eq!(
            car.board().bus().writes,
            vec![
                vec![0x40, 0x01, 0x5F], // timer 0 (P2 steering): prescaler 352
                vec![0x44, 0x0F, 0xFF],
                vec![0x43, 0x00, 0x09], // timer 3 (P12, P13 motors): prescaler 10
                vec![0x47, 0x0F, 0xFF],
                vec![0x22, 0x01, 0x33], // rest: steering 1500 µs = 307
                vec![0x2D, 0x00, 0x00], // P13 off
                vec![0x2C, 0x00, 0x00], // P12 off
                vec![0x22, 0x01, 0x14], // 276
                vec![0x2D, 0x06, 0x66],
                vec![0x2C, 0x06, 0x66],
                vec![0x22, 0x01, 0x33],
                vec![0x2D, 0x03, 0x33],
                vec![0x2C, 0x03, 0x33],
            ]
        );
        // Forward: left (23) low, right (24) high, as picarx.py's forward; reverse the other way.
        assert_eq!(
            pins.sets(),
            vec![
                (23, false),
                (24, true),
                (23, false),
                (24, true),
                (23, true),
                (24, false)
            ]
        );
    }

    #[test]
    fn a_gpio_h_bridge_takes_its_direction_from_pins_and_its_duty_from_the_board() {
        use super::super::board::SharedPins;
        let mut v = super::super::pca9685::config_tests::with_pan();
        v["pca9685"]["throttle"] = serde_json::json!({"kind": "gpio_hbridge", "pwm_channel": 4,
            "in1_gpio": 17, "in2_gpio": 27, "max_duty": 1.0, "max_speed_m_s": 1.0});
        let cfg = Pca9685Config::parse(&v.to_string()).unwrap();
        let chip = super::super::pca9685::Pca9685::init(RecordingBus::default(), 50.0).unwrap();
        assert!(
            CarActuator::with_board(chip.clone_for_test(), None, cfg.clone())
                .err()
                .unwrap()
                .to_string()
                .contains("--features gpio")
        );
        let pins = SharedPins::default();
        let mut car = CarActuator::with_board(chip, Some(Box::new(pins.clone())), cfg).unwrap();
        car.apply(&DriveCommand {
            seq: 1,
            steering_rad: 0.0,
            speed_m_s: -0.5, // duty 0.5 = 2048 counts = 0x0800 on channel 4 (0x16)
            reason: groundnav_protocol::Reason::Reversing,
        })
        .unwrap();
        car.stop(&StopReason::LinkDown).unwrap();
        // Rest at start: coast (both low); reverse: IN1 low, IN2 high; stop: coast again.
        assert_eq!(
            pins.sets(),
            vec![
                (17, false),
                (27, false),
                (17, false),
                (27, true),
                (17, false),
                (27, false)
            ]
        );
        let w = &car.board().bus().writes;
        assert!(w.contains(&vec![0x16, 0, 0, 0x00, 0x08]), "{w:?}");
        assert_eq!(
            w.last().unwrap(),
            &vec![0x16, 0, 0, 0, 0],
            "duty 0 at the stop"
        );
    }
}
