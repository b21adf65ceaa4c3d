//! The SunFounder Robot HAT (PiCar-X): its PWM comes from an on-board MCU at I2C 0x14, not a
//! PCA9685.
//!
//! The register protocol, as SunFounder's own library speaks it (`sunfounder/robot-hat`,
//! `robot_hat/pwm.py`, `servo.py`, `motor.py` and `i2c.py`; the PiCar-X pins from
//! `sunfounder/picar-x`'s `picarx.py`):
//!
//! - Every write is three bytes: a register, then a 16-bit value high byte first
//!   (`pwm.py` `_i2c_write` sends `[reg, value >> 8, value & 0xFF]`).
//! - Channel `n` (P0..P15) has its compare value at `0x20 + n` (`REG_CHN`) and belongs to
//!   timer `n / 4`; timer `t` has its prescaler at `0x40 + t` (`REG_PSC`, the value written is
//!   the prescaler minus 1) and its period (auto-reload) at `0x44 + t` (`REG_ARR`). The MCU's
//!   clock is 72 MHz. (Channels 16-19 of the newest boards use other timer registers; they
//!   are not used here.)
//! - Servos (`servo.py`): period 4095 and prescaler `round(72 MHz / 50 Hz / 4095)` = 352
//!   (351 written), so 4096 counts span 20.02 ms; a pulse of `us` is
//!   `round(us / 20 025 µs * 4096)` counts (SunFounder rounds down `us / 20 000 * 4095`: the
//!   two agree within a count over 500-2500 µs).
//! - Motors (`picarx.py`): period 4095, prescaler 10 (9 written), about 1.76 kHz; the duty is
//!   `duty * 4095` counts. A PiCar-X's rear motors take their speed on P13 (left) and P12
//!   (right) and their direction on GPIO D4 = BCM 23 and D5 = BCM 24 (a TC1508S driver: one
//!   direction pin per motor); `picarx.py`'s `forward` drives the left direction pin low and
//!   the right one high. A channel's timer serves one use: a servo and a motor channel on one
//!   timer (P12 and a servo on P14, say) are refused.
//! - The MCU is reset by pulsing BCM 5 low for 10 ms (`utils.reset_mcu`); the actuator does it
//!   at start when the config names `reset_gpio`.
//!
//! Not supported: the newer HAT whose MCU answers at 0x17 (`PWM_NEW_HAT` in the same library):
//! it has 12 channels and another register map (prescalers from 0x40, periods from 0x50,
//! compare values from 0x60). `i2cdetect -y 1` tells the two apart (14 or 17).

use super::board::{ChannelUse, PwmBoard};
use super::pca9685::I2cBus;

/// The HAT's default 7-bit I2C address.
pub const DEFAULT_ADDRESS: u16 = 0x14;
/// First channel compare register (`REG_CHN`).
pub const REG_CHN: u8 = 0x20;
/// First timer prescaler register (`REG_PSC`).
pub const REG_PSC: u8 = 0x40;
/// First timer period register (`REG_ARR`).
pub const REG_ARR: u8 = 0x44;
/// The MCU's timer clock, hertz.
pub const CLOCK_HZ: f64 = 72_000_000.0;
/// The period (auto-reload value) used for every timer.
pub const PERIOD: u16 = 4095;
/// Servo timers' prescaler: `round(72 MHz / 50 Hz / 4095)`.
pub const SERVO_PRESCALER: u16 = 352;
/// Motor timers' prescaler (`picarx.py`'s `PRESCALER`).
pub const MOTOR_PRESCALER: u16 = 10;
/// Channels served (P0..P15, timers 0-3).
pub const CHANNELS: u8 = 16;

/// The Robot HAT's MCU on a bus.
pub struct RobotHat<B: I2cBus> {
    bus: B,
    /// What each of the four timers was prepared for.
    timers: [Option<ChannelUse>; 4],
}

fn check(channel: u8) -> std::io::Result<()> {
    if channel >= CHANNELS {
        return Err(std::io::Error::new(
            std::io::ErrorKind::InvalidInput,
            format!("Robot HAT channel P{channel} out of P0..=P15"),
        ));
    }
    Ok(())
}

/// The counts of a servo pulse of `pulse_us` microseconds (0..=4095).
pub fn servo_counts(pulse_us: f64) -> u16 {
    let period_us = f64::from(SERVO_PRESCALER) * (f64::from(PERIOD) + 1.0) / CLOCK_HZ * 1e6;
    let c = (pulse_us / period_us * (f64::from(PERIOD) + 1.0)).round();
    if c.is_finite() {
        c.clamp(0.0, f64::from(PERIOD)) as u16
    } else {
        0
    }
}

impl<B: I2cBus> RobotHat<B> {
    /// A HAT on `bus` (the address was chosen when the bus was opened). Nothing is written
    /// until a channel is prepared.
    pub fn new(bus: B) -> Self {
        RobotHat {
            bus,
            timers: [None; 4],
        }
    }

    /// The bus (tests read what was written).
    pub fn bus(&self) -> &B {
        &self.bus
    }

    fn write(&mut self, reg: u8, value: u16) -> std::io::Result<()> {
        self.bus
            .write(&[reg, (value >> 8) as u8, (value & 0xFF) as u8])
    }
}

impl<B: I2cBus> PwmBoard for RobotHat<B> {
    fn prepare(&mut self, channel: u8, usage: ChannelUse) -> std::io::Result<()> {
        check(channel)?;
        let timer = channel / 4;
        match self.timers[timer as usize] {
            Some(u) if u == usage => Ok(()),
            Some(u) => Err(std::io::Error::new(
                std::io::ErrorKind::InvalidInput,
                format!(
                    "Robot HAT channel P{channel} is on timer {timer} (P{}-P{}), already set up \
                     for {u:?}: a timer serves servos or motors, not both",
                    timer * 4,
                    timer * 4 + 3
                ),
            )),
            None => {
                let prescaler = match usage {
                    ChannelUse::Servo => SERVO_PRESCALER,
                    ChannelUse::Motor => MOTOR_PRESCALER,
                };
                self.write(REG_PSC + timer, prescaler - 1)?;
                self.write(REG_ARR + timer, PERIOD)?;
                self.timers[timer as usize] = Some(usage);
                Ok(())
            }
        }
    }

    fn set_pulse_us(&mut self, channel: u8, pulse_us: f64) -> std::io::Result<()> {
        check(channel)?;
        self.write(REG_CHN + channel, servo_counts(pulse_us))
    }

    fn set_duty(&mut self, channel: u8, duty: f64) -> std::io::Result<()> {
        check(channel)?;
        let d = if duty.is_finite() {
            duty.clamp(0.0, 1.0)
        } else {
            0.0
        };
        self.write(REG_CHN + channel, (d * f64::from(PERIOD)).round() as u16)
    }

    fn set_digital(&mut self, channel: u8, high: bool) -> std::io::Result<()> {
        check(channel)?;
        self.write(REG_CHN + channel, if high { PERIOD + 1 } else { 0 })
    }
}

#[cfg(test)]
mod tests {
    use super::super::pca9685::RecordingBus;
    use super::*;

    #[test]
    fn servo_counts_match_sunfounders_within_a_count() {
        assert_eq!(servo_counts(1500.0), 307);
        assert_eq!(servo_counts(500.0), 102);
        assert_eq!(servo_counts(2500.0), 511);
        for us in (500..=2500).step_by(10) {
            let theirs = (f64::from(us) / 20_000.0 * 4095.0).floor();
            assert!(
                (f64::from(servo_counts(f64::from(us))) - theirs).abs() <= 1.0,
                "{us}"
            );
        }
        assert_eq!(servo_counts(f64::NAN), 0);
    }

    #[test]
    fn timers_are_set_once_per_use_and_channels_are_three_byte_writes() {
        let mut hat = RobotHat::new(RecordingBus::default());
        hat.prepare(2, ChannelUse::Servo).unwrap(); // timer 0
        hat.prepare(0, ChannelUse::Servo).unwrap(); // timer 0 again: nothing written
        hat.prepare(13, ChannelUse::Motor).unwrap(); // timer 3
        hat.set_pulse_us(2, 1500.0).unwrap(); // 307 = 0x0133
        hat.set_duty(13, 0.5).unwrap(); // 2048 = 0x0800
        hat.set_digital(4, true).unwrap();
        assert_eq!(
            hat.bus().writes,
            vec![
                vec![0x40, 0x01, 0x5F], // PSC timer 0: 351
                vec![0x44, 0x0F, 0xFF], // ARR timer 0: 4095
                vec![0x43, 0x00, 0x09], // PSC timer 3: 9
                vec![0x47, 0x0F, 0xFF], // ARR timer 3: 4095
                vec![0x22, 0x01, 0x33],
                vec![0x2D, 0x08, 0x00],
                vec![0x24, 0x10, 0x00],
            ]
        );
        let e = hat.prepare(14, ChannelUse::Servo).unwrap_err();
        assert!(e.to_string().contains("timer 3 (P12-P15)"), "{e}");
        assert!(hat.set_pulse_us(16, 1500.0).is_err());
    }
}
