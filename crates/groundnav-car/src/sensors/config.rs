//! The sensors' sections of the car's config file (`encoders`, `gyro`), with their defaults.
//!
//! ```json
//! {"encoders": {"wheels": [{"a_gpio": 6, "b_gpio": 13}], "ticks_per_m": 1630},
//!  "gyro": {"i2c_bus": 1, "address": 104, "range_dps": 500}}
//! ```

use serde::Deserialize;

/// A GPIO input's built-in resistor.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Pull {
    /// Pulled up to 3.3 V (open-collector outputs: LM393 slot sensors, most Hall sensors).
    Up,
    /// Pulled down to ground.
    Down,
    /// Neither (the sensor drives both levels).
    Off,
}

/// One wheel's encoder.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EncoderWheel {
    /// Channel A's input, BCM GPIO number.
    pub a_gpio: u8,
    /// Channel B's input for a quadrature encoder (absent: single channel, the direction
    /// from the commanded throttle's sign).
    #[serde(default)]
    pub b_gpio: Option<u8>,
}

fn default_pull() -> Pull {
    Pull::Up
}

/// The `encoders` section.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EncoderConfig {
    /// The encoders, one per wheel (their travel is averaged: put them on the two rear
    /// wheels, or one on the motor's shaft); all single-channel or all quadrature.
    pub wheels: Vec<EncoderWheel>,
    /// Ticks per metre the car drives: single channel, pulses per metre; quadrature, every
    /// edge of both channels (four per encoder cycle). Measure it: push the car along 2 m
    /// during `groundnav-car doctor` and divide its ticks by 2.
    pub ticks_per_m: f64,
    /// The inputs' resistor (default `up`).
    #[serde(default = "default_pull")]
    pub pull: Pull,
    /// Edges closer than this to the previous one are dropped, microseconds (default 0:
    /// none; try 200 for a bouncing optical slot sensor).
    #[serde(default)]
    pub debounce_us: u32,
}

impl EncoderConfig {
    /// Every GPIO pin the encoders use.
    pub fn gpio_pins(&self) -> Vec<u8> {
        self.wheels
            .iter()
            .flat_map(|w| std::iter::once(w.a_gpio).chain(w.b_gpio))
            .collect()
    }

    /// Whether the encoders are quadrature.
    pub fn quadrature(&self) -> bool {
        self.wheels.first().is_some_and(|w| w.b_gpio.is_some())
    }

    /// Checks the section: one or more wheels, all of one kind, pins distinct, on the Pi's
    /// header (BCM 4..=27: 2 and 3 are the I2C bus), `ticks_per_m` positive.
    pub fn validate(&self) -> Result<(), String> {
        if self.wheels.is_empty() {
            return Err("encoders.wheels is empty".into());
        }
        if self
            .wheels
            .iter()
            .any(|w| w.b_gpio.is_some() != self.quadrature())
        {
            return Err("encoders.wheels: give b_gpio for every wheel or for none".into());
        }
        let pins = self.gpio_pins();
        for (i, p) in pins.iter().enumerate() {
            if !(4..=27).contains(p) {
                return Err(format!(
                    "encoders: GPIO {p} is not a free input (BCM 4..=27; 2 and 3 are I2C)"
                ));
            }
            if pins[..i].contains(p) {
                return Err(format!("encoders: GPIO {p} is used twice"));
            }
        }
        if !(self.ticks_per_m.is_finite() && self.ticks_per_m > 0.0) {
            return Err("encoders.ticks_per_m must be a positive number".into());
        }
        Ok(())
    }
}

fn default_bus() -> u32 {
    1
}
fn default_address() -> u16 {
    super::mpu6050::DEFAULT_ADDRESS
}
fn default_range() -> u32 {
    500
}
fn default_rate() -> f64 {
    100.0
}
fn default_still() -> f64 {
    1.0
}

/// The `gyro` section (an MPU-6050).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GyroConfig {
    /// The I2C bus, `/dev/i2c-N` (default 1).
    #[serde(default = "default_bus")]
    pub i2c_bus: u32,
    /// Its 7-bit address, decimal in JSON (default 104 = 0x68; 105 = 0x69 with AD0 high).
    #[serde(default = "default_address")]
    pub address: u16,
    /// Full scale, degrees per second: 250, 500, 1000 or 2000 (default 500: a small car
    /// turns at most about 200 °/s).
    #[serde(default = "default_range")]
    pub range_dps: u32,
    /// Readings per second integrated into the heading (default 100; 1..=1000).
    #[serde(default = "default_rate")]
    pub rate_hz: f64,
    /// Seconds the car stands still at start while the bias is measured (default 1).
    #[serde(default = "default_still")]
    pub still_s: f64,
    /// The chip's top faces the floor (default `false`: faces up); turns the yaw's sign.
    #[serde(default)]
    pub upside_down: bool,
    /// Measure the bias again whenever the car stands still during the drive (default
    /// `true`; `sensors::rest_bias`: 0.5 s after a stop, over 1 s of still readings).
    #[serde(default = "default_true")]
    pub rest_bias: bool,
}

fn default_true() -> bool {
    true
}

impl GyroConfig {
    /// Checks the section.
    pub fn validate(&self) -> Result<(), String> {
        if super::mpu6050::GyroRange::from_dps(self.range_dps).is_none() {
            return Err(format!(
                "gyro.range_dps {}: expected 250, 500, 1000 or 2000",
                self.range_dps
            ));
        }
        if !(self.rate_hz.is_finite() && (1.0..=1000.0).contains(&self.rate_hz)) {
            return Err("gyro.rate_hz: expected a number in 1..=1000".into());
        }
        if !(self.still_s.is_finite() && (0.1..=10.0).contains(&self.still_s)) {
            return Err("gyro.still_s: expected seconds in 0.1..=10".into());
        }
        if self.address > 0x7F {
            return Err(format!(
                "gyro.address {}: not a 7-bit address",
                self.address
            ));
        }
        Ok(())
    }

    /// Readings taken while standing still (at least 10).
    pub fn still_samples(&self) -> usize {
        ((self.still_s * self.rate_hz).round() as usize).max(10)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_and_checks() {
        let g: GyroConfig = serde_json::from_str("{}").unwrap();
        assert_eq!(
            (
                g.i2c_bus,
                g.address,
                g.range_dps,
                g.rate_hz,
                g.still_s,
                g.upside_down
            ),
            (1, 0x68, 500, 100.0, 1.0, false)
        );
        assert_eq!(g.still_samples(), 100);
        g.validate().unwrap();
        let bad: GyroConfig = serde_json::from_str(r#"{"range_dps": 300}"#).unwrap();
        assert!(bad.validate().unwrap_err().contains("250, 500"));
        let e: EncoderConfig =
            serde_json::from_str(r#"{"wheels": [{"a_gpio": 6}], "ticks_per_m": 100}"#).unwrap();
        assert_eq!(
            (e.pull, e.debounce_us, e.quadrature()),
            (Pull::Up, 0, false)
        );
        e.validate().unwrap();
        let check = |text: &str| {
            serde_json::from_str::<EncoderConfig>(text)
                .unwrap()
                .validate()
                .unwrap_err()
        };
        assert!(check(r#"{"wheels": [{"a_gpio": 2}], "ticks_per_m": 100}"#).contains("I2C"));
        assert!(
            check(r#"{"wheels": [{"a_gpio": 6, "b_gpio": 6}], "ticks_per_m": 100}"#)
                .contains("used twice")
        );
        assert!(
            check(r#"{"wheels": [{"a_gpio": 6, "b_gpio": 13}, {"a_gpio": 19}], "ticks_per_m": 1}"#)
                .contains("every wheel or for none")
        );
        assert!(check(r#"{"wheels": [{"a_gpio": 6}], "ticks_per_m": 0}"#).contains("positive"));
        assert!(check(r#"{"wheels": [], "ticks_per_m": 10}"#).contains("empty"));
    }
}
