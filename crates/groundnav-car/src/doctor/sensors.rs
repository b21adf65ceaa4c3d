//! The doctor's sensor checks: the encoders (ticks while someone turns the wheels) and the
//! gyro (`WHO_AM_I`, a still reading near zero).

use super::{Check, Status};
use crate::sensors::config::{EncoderConfig, GyroConfig};
use crate::sensors::encoder::TickSnapshot;
use crate::sensors::gyro::{MAX_BIAS_DPS, RateSource, STILL_SPREAD_DPS, StillReading, read_still};
use std::time::Duration;

/// What the encoders counted while the doctor watched for `watched` (each wheel's counts at
/// the start and the end), in words: the ticks and the metres they make, or which wheel and
/// which channel saw nothing.
pub fn encoder_check(
    cfg: &EncoderConfig,
    before: &[TickSnapshot],
    after: &[TickSnapshot],
    watched: Duration,
) -> Check {
    let secs = watched.as_secs_f64();
    let mut lines = Vec::new();
    let mut status = Status::Ok;
    for (i, ((w, b), a)) in cfg.wheels.iter().zip(before).zip(after).enumerate() {
        let ticks = a.ticks - b.ticks;
        let (edges_a, edges_b) = (a.edges_a - b.edges_a, a.edges_b - b.edges_b);
        let missed = a.invalid - b.invalid;
        if a.failed {
            status = Status::Fail;
            lines.push(format!(
                "wheel {i}: its counting thread stopped on a GPIO error (see the log)"
            ));
            continue;
        }
        if edges_a == 0 && edges_b == 0 {
            status = Status::Fail;
            lines.push(format!(
                "wheel {i}: no ticks seen on GPIO {} in {secs:.0} s: turn the wheel by hand while \
                 the doctor waits; check the sensor's power (3.3 V: 5 V outputs harm the Pi), its \
                 ground, the signal on GPIO {} and the `pull` (open-collector sensors need `up`)",
                w.a_gpio, w.a_gpio
            ));
            continue;
        }
        if let Some(b_pin) = w.b_gpio.filter(|_| edges_a == 0 || edges_b == 0) {
            let (dead, alive) = if edges_a == 0 {
                (w.a_gpio, b_pin)
            } else {
                (b_pin, w.a_gpio)
            };
            status = Status::Fail;
            lines.push(format!(
                "wheel {i}: edges on GPIO {alive} but none on GPIO {dead}: check that channel's \
                 wire (a quadrature encoder needs both)"
            ));
            continue;
        }
        let mut line = format!(
            "wheel {i}: {ticks:+} ticks ({:+.3} m)",
            ticks as f64 / cfg.ticks_per_m
        );
        if missed > 0 {
            status = status.max_with(Status::Warn);
            line.push_str(&format!(
                ", {missed} missed edge(s): try a `debounce_us`, or shorter wires"
            ));
        }
        lines.push(line);
    }
    let mut message = lines.join("; ");
    if status == Status::Ok {
        message.push_str(&format!(
            " in {secs:.0} s (pushed forward the count should grow{}; push 1 m to check \
             ticks_per_m)",
            if cfg.quadrature() {
                ": if it falls, swap a_gpio and b_gpio"
            } else {
                ""
            }
        ));
    }
    Check::new("encoder", status, message)
}

impl Status {
    /// The worse of two statuses (`Fail` over `Warn` over `Ok`).
    fn max_with(self, other: Status) -> Status {
        let rank = |s: Status| match s {
            Status::Ok | Status::Skipped => 0,
            Status::Warn => 1,
            Status::Fail => 2,
        };
        if rank(other) > rank(self) {
            other
        } else {
            self
        }
    }
}

/// Reads the gyro still for `cfg.still_s` and says whether it is an MPU-6050 reading near
/// zero. `open` gives the chip (its `WHO_AM_I` is checked when it is opened) or why not.
pub fn gyro_check(cfg: &GyroConfig, open: std::io::Result<Box<dyn RateSource>>) -> Check {
    let at = format!("/dev/i2c-{} at 0x{:02x}", cfg.i2c_bus, cfg.address);
    let mut chip = match open {
        Ok(c) => c,
        Err(e) => return Check::new("gyro", Status::Fail, explain_i2c(&at, &e)),
    };
    let interval = Duration::from_secs_f64(1.0 / cfg.rate_hz);
    let raw = match read_still(chip.as_mut(), cfg.still_samples(), interval) {
        Ok(r) => r,
        Err(e) => {
            return Check::new("gyro", Status::Fail, explain_i2c(&at, &e));
        }
    };
    let Some(still) = StillReading::of(&raw, chip.rad_s_per_lsb()) else {
        return Check::new("gyro", Status::Fail, "no reading");
    };
    match still.problem() {
        Some(why) => Check::new("gyro", Status::Fail, format!("MPU-6050 on {at}: {why}")),
        None => Check::new(
            "gyro",
            Status::Ok,
            format!(
                "MPU-6050 on {at} (WHO_AM_I 0x68): still reading {:+.2} °/s (within ±{MAX_BIAS_DPS}; \
                 removed at start), spread {:.2} °/s (under {STILL_SPREAD_DPS}) over {} readings",
                still.bias_dps, still.spread_dps, still.samples
            ),
        ),
    }
}

/// The errno of an I/O error, also when it was wrapped with context (its text then ends in
/// `(os error N)`).
fn errno(e: &std::io::Error) -> Option<i32> {
    e.raw_os_error().or_else(|| {
        let text = e.to_string();
        let tail = text.rsplit_once("(os error ")?.1;
        tail.trim_end_matches(')').parse().ok()
    })
}

/// A gyro's I2C error with what to do about it.
fn explain_i2c(at: &str, e: &std::io::Error) -> String {
    let advice = match errno(e) {
        Some(2) => {
            ": enable I2C (`sudo raspi-config nonint do_i2c 0`, then reboot) or fix gyro.i2c_bus"
        }
        Some(13) => ": add the user to group i2c (`sudo usermod -aG i2c $USER`, log in again)",
        Some(6) | Some(121) => {
            ": no device answered: check the board's power and wiring and `i2cdetect -y 1` (an \
             MPU-6050 is at 0x68, or 0x69 with AD0 high)"
        }
        _ => "",
    };
    format!("gyro on {at}: {e}{advice}")
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sensors::mpu6050::{FakeMpuBus, GyroRange, Mpu6050};

    fn quad() -> EncoderConfig {
        serde_json::from_str(r#"{"wheels": [{"a_gpio": 6, "b_gpio": 13}, {"a_gpio": 19, "b_gpio": 26}], "ticks_per_m": 1000}"#)
            .unwrap()
    }

    fn snap(ticks: i64, a: u64, b: u64) -> TickSnapshot {
        TickSnapshot {
            ticks,
            edges_a: a,
            edges_b: b,
            ..TickSnapshot::default()
        }
    }

    #[test]
    fn encoders_say_what_they_saw() {
        let zero = [snap(0, 0, 0), snap(0, 0, 0)];
        let w = Duration::from_secs(5);
        let ok = encoder_check(
            &quad(),
            &zero,
            &[snap(500, 250, 250), snap(480, 240, 240)],
            w,
        );
        assert_eq!(ok.status, Status::Ok, "{ok}");
        assert!(
            ok.message.contains("wheel 0: +500 ticks (+0.500 m)"),
            "{ok}"
        );
        assert!(ok.message.contains("swap a_gpio and b_gpio"));
        let none = encoder_check(&quad(), &zero, &[snap(0, 0, 0), snap(480, 240, 240)], w);
        assert_eq!(none.status, Status::Fail);
        assert!(
            none.message
                .contains("wheel 0: no ticks seen on GPIO 6 in 5 s"),
            "{none}"
        );
        let one_channel = encoder_check(&quad(), &zero, &[snap(0, 40, 0), snap(480, 240, 240)], w);
        assert!(
            one_channel
                .message
                .contains("edges on GPIO 6 but none on GPIO 13"),
            "{one_channel}"
        );
        let mut bouncy = snap(480, 240, 240);
        bouncy.invalid = 12;
        let warn = encoder_check(&quad(), &zero, &[snap(500, 250, 250), bouncy], w);
        assert_eq!(warn.status, Status::Warn);
        assert!(warn.message.contains("12 missed edge(s)"));
    }

    #[test]
    fn the_gyro_is_checked_still_and_in_words() {
        let cfg: GyroConfig = serde_json::from_str(r#"{"rate_hz": 1000, "still_s": 0.1}"#).unwrap();
        let still = FakeMpuBus::new([33i16.to_be_bytes()]);
        let chip = Mpu6050::init(still, GyroRange::Dps500).unwrap();
        let c = gyro_check(&cfg, Ok(Box::new(chip)));
        assert_eq!(c.status, Status::Ok, "{c}");
        assert!(c.message.contains("still reading +0.50 °/s"), "{c}");
        let mut other = FakeMpuBus::new([]);
        other.registers[0x75] = 0x70;
        let e = Mpu6050::init(other, GyroRange::Dps500).map(|m| Box::new(m) as Box<dyn RateSource>);
        let c = gyro_check(&cfg, e);
        assert_eq!(c.status, Status::Fail);
        assert!(c.message.contains("reads 0x70"), "{c}");
        let absent = std::io::Error::from_raw_os_error(121);
        let c = gyro_check(&cfg, Err(absent));
        assert!(c.message.contains("0x69 with AD0 high"), "{c}");
        // Wrapped with the device's path, as the Linux bus does: still explained.
        let raw = std::io::Error::from_raw_os_error(2);
        let wrapped = std::io::Error::new(raw.kind(), format!("/dev/i2c-1: {raw}"));
        let c = gyro_check(&cfg, Err(wrapped));
        assert!(c.message.contains("enable I2C"), "{c}");
        let turning = FakeMpuBus::new([3000i16.to_be_bytes()]);
        let chip = Mpu6050::init(turning, GyroRange::Dps500).unwrap();
        let c = gyro_check(&cfg, Ok(Box::new(chip)));
        assert_eq!(c.status, Status::Fail);
        assert!(c.message.contains("zero-rate tolerance"), "{c}");
    }
}
