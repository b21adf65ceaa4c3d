//! Steering angles and speeds to PCA9685 pulses.

use super::{I2cBus, Pca9685, Pca9685Config, ThrottleConfig};
use crate::actuator::{Actuator, ActuatorError, DriveCommand, StopReason};

/// The servo pulse for a steering angle, µs: linear from `centre_us` to `left_us` for positive
/// (left) angles and to `right_us` for negative ones, clamped at `max_steer_rad`.
pub fn steering_pulse_us(cfg: &super::SteeringConfig, steering_rad: f64) -> f64 {
    servo_pulse_us(
        [cfg.right_us, cfg.centre_us, cfg.left_us],
        steering_rad,
        cfg.max_steer_rad,
    )
}

/// The pan servo's pulse for a pan angle, µs, the same way: `left_us` at `+max_pan_rad`
/// (camera turned left), `right_us` at `-max_pan_rad`, clamped.
pub fn pan_pulse_us(cfg: &super::PanConfig, pan_rad: f64) -> f64 {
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
    match *cfg {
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
        } => {
            let f = (speed / max_speed_m_s).clamp(-1.0, 1.0);
            ThrottleOutput::Duty {
                duty: f.abs() * max_duty,
                forward: f >= 0.0,
            }
        }
    }
}

/// The PiCar on a PCA9685: steering servo plus ESC or H-bridge, and optionally the camera's
/// pan servo.
pub struct PiCarActuator<B: I2cBus> {
    chip: Pca9685<B>,
    cfg: Pca9685Config,
}

impl<B: I2cBus> PiCarActuator<B> {
    /// Initialises the board on `bus` and puts the car at rest (centred, neutral).
    pub fn new(bus: B, cfg: Pca9685Config) -> Result<Self, ActuatorError> {
        cfg.validate()?;
        let chip = Pca9685::init(bus, cfg.pwm_hz)?;
        let mut car = PiCarActuator { chip, cfg };
        car.output(0.0, 0.0)?;
        car.point_camera(0.0)?;
        Ok(car)
    }

    /// The board (tests read the bus).
    pub fn chip(&self) -> &Pca9685<B> {
        &self.chip
    }

    fn output(&mut self, steering_rad: f64, speed_m_s: f64) -> Result<(), ActuatorError> {
        let s = self.cfg.steering;
        self.chip
            .set_pulse_us(s.channel, steering_pulse_us(&s, steering_rad))?;
        match (
            self.cfg.throttle,
            throttle_output(&self.cfg.throttle, speed_m_s),
        ) {
            (ThrottleConfig::Esc { channel, .. }, ThrottleOutput::Pulse(us)) => {
                self.chip.set_pulse_us(channel, us)?;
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
                let counts = (duty * 4095.0).round().clamp(0.0, 4095.0) as u16;
                if counts == 0 {
                    // Both inputs low: the bridge coasts.
                    self.chip.set_counts(pwm_channel, 0)?;
                    self.chip.set_digital(in1_channel, false)?;
                    self.chip.set_digital(in2_channel, false)?;
                } else {
                    self.chip.set_digital(in1_channel, forward)?;
                    self.chip.set_digital(in2_channel, !forward)?;
                    self.chip.set_counts(pwm_channel, counts)?;
                }
            }
            _ => unreachable!("throttle_output follows the config's kind"),
        }
        Ok(())
    }
}

impl<B: I2cBus> Actuator for PiCarActuator<B> {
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
            self.chip
                .set_pulse_us(p.channel, pan_pulse_us(&p, pan_rad))?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::super::{RecordingBus, SteeringConfig};
    use super::*;

    /// The example config with a pan servo on channel 1.
    fn cfg() -> Pca9685Config {
        Pca9685Config::parse(&super::super::config::tests::with_pan().to_string()).unwrap()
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
}
