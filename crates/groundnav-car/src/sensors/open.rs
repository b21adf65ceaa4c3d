//! Starting the sensors a config names: the encoders' counting threads on the Pi's GPIO
//! (feature `gpio`), the MPU-6050 on Linux I2C (feature `pca9685`, the crate's I2C bus) with
//! its still bias measured and its integrating thread started.

use super::Sensors;
use super::config::{EncoderConfig, GyroConfig};
use super::gyro::{GyroThread, RateSource, StillReading, YawIntegrator, read_still};
use super::rest_bias::{DEFAULT_SETTLE, DEFAULT_WINDOW, RestBias};
use std::time::Duration;

/// Measures the still bias of `source` as `cfg` says (its `still_s` at its `rate_hz`), refuses
/// a reading taken while the car moved, and starts the integrating thread.
pub fn start_gyro(
    mut source: Box<dyn RateSource>,
    cfg: &GyroConfig,
) -> std::io::Result<(GyroThread, StillReading)> {
    let interval = Duration::from_secs_f64(1.0 / cfg.rate_hz);
    let raw = read_still(source.as_mut(), cfg.still_samples(), interval)?;
    let still = StillReading::of(&raw, source.rad_s_per_lsb())
        .ok_or_else(|| std::io::Error::other("gyro: no still reading"))?;
    if let Some(why) = still.problem() {
        return Err(std::io::Error::other(format!("gyro: {why}")));
    }
    let integrator = YawIntegrator::new(source.rad_s_per_lsb(), still.bias_lsb, cfg.upside_down);
    let rest = cfg
        .rest_bias
        .then(|| RestBias::new(source.rad_s_per_lsb(), DEFAULT_SETTLE, DEFAULT_WINDOW));
    Ok((
        GyroThread::spawn(source, integrator, cfg.rate_hz, rest)?,
        still,
    ))
}

/// Opens the MPU-6050 of `cfg` on `/dev/i2c-N` (checking `WHO_AM_I` and setting it up).
#[cfg(feature = "pca9685")]
pub fn open_mpu6050(cfg: &GyroConfig) -> std::io::Result<Box<dyn RateSource>> {
    use super::mpu6050::{GyroRange, Mpu6050};
    let range = GyroRange::from_dps(cfg.range_dps)
        .ok_or_else(|| std::io::Error::other("gyro.range_dps: expected 250, 500, 1000 or 2000"))?;
    let bus = crate::actuator::pca9685::LinuxI2c::open(cfg.i2c_bus, cfg.address)?;
    Ok(Box::new(Mpu6050::init(bus, range)?))
}

/// Without I2C support: refused in words.
#[cfg(not(feature = "pca9685"))]
pub fn open_mpu6050(_cfg: &GyroConfig) -> std::io::Result<Box<dyn RateSource>> {
    Err(std::io::Error::other(
        "the config has a gyro: this build has no I2C support (build with --features pca9685)",
    ))
}

/// Starts the GPIO poller of `cfg`'s wheels on the Pi and one counting thread per wheel.
#[cfg(feature = "gpio")]
pub fn open_encoders(cfg: &EncoderConfig) -> std::io::Result<super::encoder::Encoders> {
    use super::encoder::{EncoderThread, Encoders};
    let debounce = (cfg.debounce_us > 0).then(|| Duration::from_micros(cfg.debounce_us.into()));
    let pins: Vec<(u8, Option<u8>)> = cfg.wheels.iter().map(|w| (w.a_gpio, w.b_gpio)).collect();
    let mut threads = Vec::new();
    for edges in super::rppal_edges::open_wheels(&pins, cfg.pull, debounce)? {
        threads.push(EncoderThread::spawn(Box::new(edges), cfg.quadrature())?);
    }
    Encoders::new(threads, cfg.ticks_per_m)
}

/// Without GPIO support: refused in words.
#[cfg(not(feature = "gpio"))]
pub fn open_encoders(_cfg: &EncoderConfig) -> std::io::Result<super::encoder::Encoders> {
    Err(std::io::Error::other(
        "the config has encoders: this build has no GPIO (build with --features gpio)",
    ))
}

/// Starts every sensor the config names (none: [`Sensors::default`]) and says what each is
/// in words, for the log: `encoders: 2 quadrature wheels at 1630 ticks/m`, `gyro: MPU-6050 on
/// /dev/i2c-1 at 0x68, bias +0.42 °/s (spread 0.03 °/s)`.
pub fn open_sensors(
    encoders: Option<&EncoderConfig>,
    gyro: Option<&GyroConfig>,
) -> std::io::Result<(Sensors, Vec<String>)> {
    let mut sensors = Sensors::default();
    let mut said = Vec::new();
    if let Some(cfg) = encoders {
        let e = open_encoders(cfg).map_err(|e| context(e, "encoders"))?;
        said.push(format!(
            "encoders: {} {} wheel(s) on GPIO {:?} at {} ticks/m",
            cfg.wheels.len(),
            if cfg.quadrature() {
                "quadrature"
            } else {
                "single-channel"
            },
            cfg.gpio_pins(),
            cfg.ticks_per_m
        ));
        sensors.distance = Some(Box::new(e));
    }
    if let Some(cfg) = gyro {
        let what = format!(
            "MPU-6050 on /dev/i2c-{} at 0x{:02x}",
            cfg.i2c_bus, cfg.address
        );
        let chip = open_mpu6050(cfg).map_err(|e| context(e, &format!("gyro ({what})")))?;
        let (thread, still) = start_gyro(chip, cfg)?;
        said.push(format!(
            "gyro: {what}, bias {:+.2} °/s (spread {:.2} °/s over {} readings)",
            still.bias_dps, still.spread_dps, still.samples
        ));
        sensors.heading = Some(Box::new(thread));
    }
    Ok((sensors, said))
}

fn context(e: std::io::Error, what: &str) -> std::io::Error {
    std::io::Error::new(e.kind(), format!("{what}: {e}"))
}

#[cfg(test)]
mod tests {
    use super::super::HeadingSensor;
    use super::super::mpu6050::{FakeMpuBus, GyroRange, Mpu6050};
    use super::*;

    /// A still fake chip starts (bias from its still readings, heading 0); one whose still
    /// readings spread is refused with the reason.
    #[test]
    fn a_gyro_starts_only_when_still() {
        let cfg: GyroConfig = serde_json::from_str(r#"{"rate_hz": 1000, "still_s": 0.1}"#).unwrap();
        let still = FakeMpuBus::new([7i16.to_be_bytes()]);
        let mpu = Mpu6050::init(still, GyroRange::Dps500).unwrap();
        let (thread, reading) = start_gyro(Box::new(mpu), &cfg).unwrap();
        assert_eq!((reading.samples, reading.bias_lsb), (100, 7.0));
        assert_eq!(thread.heading_rad(), Some(0.0));
        drop(thread);
        let shaken = FakeMpuBus::new((0..100).map(|i| ((i % 7) * 300 - 900i16).to_be_bytes()));
        let mpu = Mpu6050::init(shaken, GyroRange::Dps500).unwrap();
        let e = start_gyro(Box::new(mpu), &cfg).err().unwrap();
        assert!(e.to_string().contains("keep it still"), "{e}");
    }
}
