//! The NXP PCA9685 16-channel PWM controller, as on the SunFounder PiCar.
//!
//! [`Pca9685`] speaks the register protocol over any [`I2cBus`] (unit-tested with a fake bus
//! that records the bytes) and is a [`PwmBoard`]; [`PiCarActuator`] (a
//! [`crate::actuator::car::CarActuator`] on it) maps steering angles and speeds to servo and
//! throttle pulses with the calibration of a [`Pca9685Config`]; `LinuxI2c` (feature
//! `pca9685`) is the real `/dev/i2c-N` bus, which the Robot HAT uses too.
//!
//! Registers used (datasheet rev. 4, §7.3): `MODE1` 0x00, `MODE2` 0x01, `LEDn_ON_L` at
//! `0x06 + 4n` (then `ON_H`, `OFF_L`, `OFF_H`), `PRESCALE` 0xFE. The prescaler can only be
//! written while `MODE1.SLEEP` is set; `MODE1.AI` (auto-increment) lets one write set a whole
//! channel.

mod config;
#[cfg(feature = "pca9685")]
mod linux;

use super::board::{ChannelUse, PwmBoard};
pub use super::car::PiCarActuator;
#[cfg(test)]
pub(crate) use config::tests as config_tests;
pub use config::{DirMotor, PanConfig, Pca9685Config, SteeringConfig, ThrottleConfig};
#[cfg(feature = "pca9685")]
pub use linux::LinuxI2c;

use std::time::Duration;

/// `MODE1` register.
pub const MODE1: u8 = 0x00;
/// `MODE2` register.
pub const MODE2: u8 = 0x01;
/// `LED0_ON_L`, the first channel register; channel `n` starts at `LED0_ON_L + 4n`.
pub const LED0_ON_L: u8 = 0x06;
/// `PRESCALE` register.
pub const PRESCALE: u8 = 0xFE;
/// `MODE1.RESTART`.
pub const MODE1_RESTART: u8 = 0x80;
/// `MODE1.AI` (register auto-increment).
pub const MODE1_AI: u8 = 0x20;
/// `MODE1.SLEEP` (oscillator off).
pub const MODE1_SLEEP: u8 = 0x10;
/// `MODE2.OUTDRV` (totem-pole outputs, as servos need).
pub const MODE2_OUTDRV: u8 = 0x04;
/// The internal oscillator, hertz.
pub const OSC_HZ: f64 = 25_000_000.0;
/// Counts per PWM period (12-bit).
pub const COUNTS: u32 = 4096;
/// Default 7-bit I2C address.
pub const DEFAULT_ADDRESS: u16 = 0x40;

/// A device on an I2C bus that accepts plain writes (the address is fixed when it is opened).
pub trait I2cBus: Send {
    /// Writes `bytes` in one I2C transaction: register address first, then data.
    fn write(&mut self, bytes: &[u8]) -> std::io::Result<()>;
}

/// A device on an I2C bus that is also read (a sensor's registers): a write of the register
/// address, then a read, in one transaction with a repeated start.
pub trait I2cReadBus: I2cBus {
    /// Writes `write` (the register address), then reads `read.len()` bytes into `read`.
    fn write_read(&mut self, write: &[u8], read: &mut [u8]) -> std::io::Result<()>;
}

/// The prescaler value for a PWM frequency: `round(25 MHz / (4096 * hz)) - 1`, clamped to the
/// chip's range 3..=255 (about 1526 Hz down to 24 Hz). 50 Hz gives 121.
pub fn prescale_for(pwm_hz: f64) -> u8 {
    let v = (OSC_HZ / (f64::from(COUNTS) * pwm_hz)).round() - 1.0;
    v.clamp(3.0, 255.0) as u8
}

/// The PWM period a prescaler gives, microseconds: `4096 * (prescale + 1) / 25 MHz`.
pub fn period_us(prescale: u8) -> f64 {
    f64::from(COUNTS) * (f64::from(prescale) + 1.0) / OSC_HZ * 1e6
}

/// The counts (0..=4095) of a pulse of `pulse_us` microseconds at a prescaler. At 50 Hz
/// (prescale 121) 1500 µs is 307 counts, 1000 µs 205 and 2000 µs 410.
pub fn counts_for_us(pulse_us: f64, prescale: u8) -> u16 {
    let c = (pulse_us / period_us(prescale) * f64::from(COUNTS)).round();
    c.clamp(0.0, f64::from(COUNTS - 1)) as u16
}

/// A PCA9685 on a bus.
pub struct Pca9685<B: I2cBus> {
    bus: B,
    prescale: u8,
}

impl<B: I2cBus> Pca9685<B> {
    /// Initialises the chip for `pwm_hz`: totem-pole outputs, sleep, prescaler, wake with
    /// auto-increment, then restart after the oscillator's 500 µs start-up.
    pub fn init(mut bus: B, pwm_hz: f64) -> std::io::Result<Self> {
        let prescale = prescale_for(pwm_hz);
        bus.write(&[MODE2, MODE2_OUTDRV])?;
        bus.write(&[MODE1, MODE1_SLEEP | MODE1_AI])?;
        bus.write(&[PRESCALE, prescale])?;
        bus.write(&[MODE1, MODE1_AI])?;
        std::thread::sleep(Duration::from_micros(600));
        bus.write(&[MODE1, MODE1_RESTART | MODE1_AI])?;
        Ok(Pca9685 { bus, prescale })
    }

    /// The prescaler in use.
    pub fn prescale(&self) -> u8 {
        self.prescale
    }

    /// The bus (tests read what was written).
    pub fn bus(&self) -> &B {
        &self.bus
    }

    /// A copy of the chip on a copy of its bus, for tests.
    #[cfg(test)]
    pub(crate) fn clone_for_test(&self) -> Self
    where
        B: Clone,
    {
        Pca9685 {
            bus: self.bus.clone(),
            prescale: self.prescale,
        }
    }

    fn channel_reg(channel: u8) -> std::io::Result<u8> {
        if channel > 15 {
            return Err(std::io::Error::new(
                std::io::ErrorKind::InvalidInput,
                format!("PCA9685 channel {channel} out of 0..=15"),
            ));
        }
        Ok(LED0_ON_L + 4 * channel)
    }

    /// Sets a channel to go high at count 0 and low at `off` (0..=4095).
    pub fn set_counts(&mut self, channel: u8, off: u16) -> std::io::Result<()> {
        let reg = Self::channel_reg(channel)?;
        let off = off.min(4095);
        self.bus
            .write(&[reg, 0, 0, (off & 0xFF) as u8, (off >> 8) as u8])
    }

    /// Sets a channel to a pulse of `pulse_us` microseconds per period.
    pub fn set_pulse_us(&mut self, channel: u8, pulse_us: f64) -> std::io::Result<()> {
        self.set_counts(channel, counts_for_us(pulse_us, self.prescale))
    }

    /// Sets a channel fully on (`true`, bit 4 of `ON_H`) or fully off (bit 4 of `OFF_H`): a
    /// digital output, for H-bridge direction pins.
    pub fn set_digital(&mut self, channel: u8, high: bool) -> std::io::Result<()> {
        let reg = Self::channel_reg(channel)?;
        if high {
            self.bus.write(&[reg, 0, 0x10, 0, 0])
        } else {
            self.bus.write(&[reg, 0, 0, 0, 0x10])
        }
    }
}

impl<B: I2cBus> PwmBoard for Pca9685<B> {
    /// One frequency serves every channel: nothing to prepare.
    fn prepare(&mut self, channel: u8, _usage: ChannelUse) -> std::io::Result<()> {
        Self::channel_reg(channel).map(|_| ())
    }
    fn set_pulse_us(&mut self, channel: u8, pulse_us: f64) -> std::io::Result<()> {
        Pca9685::set_pulse_us(self, channel, pulse_us)
    }
    fn set_duty(&mut self, channel: u8, duty: f64) -> std::io::Result<()> {
        let d = if duty.is_finite() {
            duty.clamp(0.0, 1.0)
        } else {
            0.0
        };
        self.set_counts(channel, (d * 4095.0).round() as u16)
    }
    fn set_digital(&mut self, channel: u8, high: bool) -> std::io::Result<()> {
        Pca9685::set_digital(self, channel, high)
    }
}

/// A fake bus that records every write, for tests.
#[derive(Debug, Default, Clone)]
pub struct RecordingBus {
    /// Every write, in order.
    pub writes: Vec<Vec<u8>>,
}

impl I2cBus for RecordingBus {
    fn write(&mut self, bytes: &[u8]) -> std::io::Result<()> {
        self.writes.push(bytes.to_vec());
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn known_prescales_and_counts() {
        assert_eq!(prescale_for(50.0), 121);
        assert_eq!(prescale_for(60.0), 101);
        assert_eq!(prescale_for(1.0), 255);
        assert_eq!(prescale_for(10_000.0), 3);
        assert!((period_us(121) - 19_988.48).abs() < 1e-6);
        assert_eq!(counts_for_us(1500.0, 121), 307);
        assert_eq!(counts_for_us(1000.0, 121), 205);
        assert_eq!(counts_for_us(2000.0, 121), 410);
        assert_eq!(counts_for_us(0.0, 121), 0);
        assert_eq!(counts_for_us(1e9, 121), 4095);
    }

    #[test]
    fn init_writes_the_datasheet_sequence() {
        let chip = Pca9685::init(RecordingBus::default(), 50.0).unwrap();
        assert_eq!(
            chip.bus().writes,
            vec![
                vec![0x01, 0x04],
                vec![0x00, 0x30],
                vec![0xFE, 121],
                vec![0x00, 0x20],
                vec![0x00, 0xA0],
            ]
        );
    }

    #[test]
    fn a_channel_write_is_one_auto_incremented_transaction() {
        let mut chip = Pca9685::init(RecordingBus::default(), 50.0).unwrap();
        chip.bus.writes.clear();
        chip.set_pulse_us(0, 1500.0).unwrap(); // 307 = 0x0133
        chip.set_pulse_us(15, 2000.0).unwrap(); // 410 = 0x019A, reg 0x06 + 60 = 0x42
        chip.set_digital(5, true).unwrap();
        chip.set_digital(5, false).unwrap();
        assert_eq!(
            chip.bus().writes,
            vec![
                vec![0x06, 0, 0, 0x33, 0x01],
                vec![0x42, 0, 0, 0x9A, 0x01],
                vec![0x1A, 0, 0x10, 0, 0],
                vec![0x1A, 0, 0, 0, 0x10],
            ]
        );
        assert!(chip.set_counts(16, 0).is_err());
    }
}
