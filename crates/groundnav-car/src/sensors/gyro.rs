//! A gyro's yaw rate turned into a heading: the bias measured while the car stands still at
//! start, then the rate integrated by a thread of its own.
//!
//! - **Bias** ([`StillReading`]): the mean of the raw rate over the still time (default
//!   1 s); the spread of the readings says whether the car really stood still (above
//!   [`STILL_SPREAD_DPS`] it is refused: a bias taken while moving would turn every later
//!   heading).
//! - **Heading** ([`YawIntegrator`]): `(raw − bias) × scale`, integrated with the trapezoid
//!   rule over the measured time between readings.
//! - [`GyroThread`] reads a [`RateSource`] (the MPU-6050, or a script in tests) at
//!   `rate_hz` and keeps the heading for the odometry (a [`HeadingSensor`]); given a
//!   [`RestBias`], it takes a new bias from the readings whenever the car stands still.

use super::HeadingSensor;
use super::mpu6050::Mpu6050;
use super::rest_bias::RestBias;
use super::worker::Worker;
use crate::actuator::pca9685::I2cReadBus;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

/// Largest standard deviation of a still gyro's readings, degrees per second. The
/// MPU-6050's noise is 0.05 °/s rms at 100 Hz (datasheet §6.1); a car being pushed or
/// carried shows degrees per second.
pub const STILL_SPREAD_DPS: f64 = 0.5;

/// Largest bias of a still MPU-6050, degrees per second: its zero-rate output is within
/// ±20 °/s at 25 °C (datasheet §6.1). More means a fault (or the car turning).
pub const MAX_BIAS_DPS: f64 = 20.0;

/// A gyro axis read as raw counts.
pub trait RateSource: Send {
    /// One raw reading of the yaw axis (counts).
    fn read_raw(&mut self) -> std::io::Result<i16>;
    /// Radians per second of one count.
    fn rad_s_per_lsb(&self) -> f64;
}

impl<B: I2cReadBus> RateSource for Mpu6050<B> {
    fn read_raw(&mut self) -> std::io::Result<i16> {
        self.read_z_raw()
    }
    fn rad_s_per_lsb(&self) -> f64 {
        self.range().rad_s_per_lsb()
    }
}

/// The statistics of readings taken while the car stood still.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StillReading {
    /// Readings taken.
    pub samples: usize,
    /// Their mean, counts: the bias.
    pub bias_lsb: f64,
    /// The mean in degrees per second.
    pub bias_dps: f64,
    /// Their standard deviation, degrees per second.
    pub spread_dps: f64,
}

impl StillReading {
    /// The statistics of `raw` readings (counts) at `rad_s_per_lsb`; `None` for no reading.
    pub fn of(raw: &[i16], rad_s_per_lsb: f64) -> Option<Self> {
        if raw.is_empty() {
            return None;
        }
        let n = raw.len() as f64;
        let mean = raw.iter().map(|&r| f64::from(r)).sum::<f64>() / n;
        let var = raw
            .iter()
            .map(|&r| (f64::from(r) - mean).powi(2))
            .sum::<f64>()
            / n;
        let dps = rad_s_per_lsb.to_degrees();
        Some(StillReading {
            samples: raw.len(),
            bias_lsb: mean,
            bias_dps: mean * dps,
            spread_dps: var.sqrt() * dps,
        })
    }

    /// Why this reading cannot serve as the bias, in words (`None`: it can).
    pub fn problem(&self) -> Option<String> {
        if self.spread_dps > STILL_SPREAD_DPS {
            return Some(format!(
                "the readings spread {:.2} °/s (a still gyro: under {STILL_SPREAD_DPS}): the car \
                 moved or shook while the bias was measured; keep it still at start",
                self.spread_dps
            ));
        }
        if self.bias_dps.abs() > MAX_BIAS_DPS {
            return Some(format!(
                "a still reading of {:+.1} °/s, beyond the chip's ±{MAX_BIAS_DPS} °/s zero-rate \
                 tolerance: the car turned, or the chip is faulty",
                self.bias_dps
            ));
        }
        None
    }
}

/// Reads `samples` raw readings `interval` apart.
pub fn read_still(
    source: &mut dyn RateSource,
    samples: usize,
    interval: Duration,
) -> std::io::Result<Vec<i16>> {
    let mut out = Vec::with_capacity(samples);
    for i in 0..samples {
        if i > 0 {
            std::thread::sleep(interval);
        }
        out.push(source.read_raw()?);
    }
    Ok(out)
}

/// The heading integrated from bias-corrected rate readings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct YawIntegrator {
    rad_s_per_lsb: f64,
    bias_lsb: f64,
    sign: f64,
    heading_rad: f64,
    last: Option<(Duration, f64)>,
}

impl YawIntegrator {
    /// Heading 0, for readings of `rad_s_per_lsb` with `bias_lsb` subtracted; `upside_down`
    /// (the chip's top facing the floor) turns the sign.
    pub fn new(rad_s_per_lsb: f64, bias_lsb: f64, upside_down: bool) -> Self {
        YawIntegrator {
            rad_s_per_lsb,
            bias_lsb,
            sign: if upside_down { -1.0 } else { 1.0 },
            heading_rad: 0.0,
            last: None,
        }
    }

    /// Adds a reading `raw` taken at `at` (any fixed origin): the heading grows by the mean
    /// of this rate and the previous one times the time between them (the first reading only
    /// starts the clock; a reading not after the previous one is ignored). Returns the
    /// heading, radians.
    pub fn sample(&mut self, raw: i16, at: Duration) -> f64 {
        let rate = self.sign * (f64::from(raw) - self.bias_lsb) * self.rad_s_per_lsb;
        match self.last {
            Some((t, _)) if at <= t => return self.heading_rad,
            Some((t, previous)) => {
                self.heading_rad += 0.5 * (previous + rate) * (at - t).as_secs_f64();
            }
            None => {}
        }
        self.last = Some((at, rate));
        self.heading_rad
    }

    /// The heading so far, radians (positive left, not wrapped).
    pub fn heading_rad(&self) -> f64 {
        self.heading_rad
    }

    /// Subtracts `bias_lsb` from the readings from now on, the last reading included (the
    /// next step's trapezoid starts from it); the heading so far is kept.
    pub fn set_bias(&mut self, bias_lsb: f64) {
        if let Some((_, rate)) = &mut self.last {
            *rate += self.sign * (self.bias_lsb - bias_lsb) * self.rad_s_per_lsb;
        }
        self.bias_lsb = bias_lsb;
    }

    /// The bias subtracted, counts.
    pub fn bias_lsb(&self) -> f64 {
        self.bias_lsb
    }
}

/// A thread reading a gyro at a fixed rate into a heading; stopped when dropped.
pub struct GyroThread {
    heading_bits: Arc<AtomicU64>,
    failed: Arc<AtomicBool>,
    at_rest: Arc<AtomicBool>,
    /// New biases taken at rest so far.
    rebiased: Arc<AtomicU64>,
    worker: Worker,
}

impl GyroThread {
    /// Starts reading `source` every `1 / rate_hz` seconds into `integrator`, taking a new
    /// bias from `rest` whenever the car is at rest ([`HeadingSensor::set_at_rest`]; it starts
    /// at rest; `None`: the start's bias throughout). A read error stops the thread and makes
    /// the heading unknown (`None`), so the odometry falls back to the steering.
    pub fn spawn(
        mut source: Box<dyn RateSource>,
        mut integrator: YawIntegrator,
        rate_hz: f64,
        mut rest: Option<RestBias>,
    ) -> std::io::Result<Self> {
        let period = Duration::from_secs_f64(1.0 / rate_hz.clamp(1.0, 1000.0));
        let heading_bits = Arc::new(AtomicU64::new(0f64.to_bits()));
        let failed = Arc::new(AtomicBool::new(false));
        let at_rest = Arc::new(AtomicBool::new(true));
        let rebiased = Arc::new(AtomicU64::new(0));
        let (h, f, still, n) = (
            heading_bits.clone(),
            failed.clone(),
            at_rest.clone(),
            rebiased.clone(),
        );
        let worker = Worker::spawn("gyro", move |stop| {
            let start = Instant::now();
            let mut next = start;
            while !stop.load(Ordering::Relaxed) {
                match source.read_raw() {
                    Ok(raw) => {
                        let at = start.elapsed();
                        let heading = integrator.sample(raw, at);
                        h.store(heading.to_bits(), Ordering::Relaxed);
                        let resting = still.load(Ordering::Relaxed);
                        if let Some(s) = rest.as_mut().and_then(|r| r.observe(raw, at, resting)) {
                            integrator.set_bias(s.bias_lsb);
                            n.fetch_add(1, Ordering::Relaxed);
                        }
                    }
                    Err(e) => {
                        f.store(true, Ordering::Relaxed);
                        return Some(e);
                    }
                }
                next += period;
                let now = Instant::now();
                if next > now {
                    std::thread::sleep(next - now);
                } else {
                    next = now;
                }
            }
            None
        })?;
        Ok(GyroThread {
            heading_bits,
            failed,
            at_rest,
            rebiased,
            worker,
        })
    }

    /// New biases taken at rest so far.
    pub fn rebiased(&self) -> u64 {
        self.rebiased.load(Ordering::Relaxed)
    }

    /// Stops the thread and returns the error it stopped on, if any.
    pub fn stop(mut self) -> Option<std::io::Error> {
        self.worker.stop()
    }
}

impl HeadingSensor for GyroThread {
    fn heading_rad(&self) -> Option<f64> {
        if self.failed.load(Ordering::Relaxed) {
            return None;
        }
        Some(f64::from_bits(self.heading_bits.load(Ordering::Relaxed)))
    }

    fn set_at_rest(&self, at_rest: bool) {
        self.at_rest.store(at_rest, Ordering::Relaxed);
    }
}

#[cfg(test)]
mod tests {
    use super::super::mpu6050::{FakeMpuBus, GyroRange};
    use super::*;

    /// A gyro turning at a constant 30 °/s (3930 counts at ±250 °/s) for 3 s, read at
    /// 100 Hz, gives 90° of heading; at the same rate upside down, -90°.
    #[test]
    fn a_constant_rate_for_a_known_time_gives_the_known_heading() {
        let scale = GyroRange::Dps250.rad_s_per_lsb();
        for (upside_down, want) in [(false, 90.0), (true, -90.0)] {
            let mut y = YawIntegrator::new(scale, 0.0, upside_down);
            for i in 0..=300 {
                y.sample(3930, Duration::from_millis(10 * i));
            }
            assert!(
                (y.heading_rad().to_degrees() - want).abs() < 1e-9,
                "{}",
                y.heading_rad().to_degrees()
            );
        }
        // Uneven sampling (the thread running late) integrates the same constant rate.
        let mut y = YawIntegrator::new(scale, 0.0, false);
        let mut t = 0u64;
        for step in [7u64, 13, 10, 25, 5].iter().cycle().take(50) {
            y.sample(3930, Duration::from_millis(t));
            t += step;
        }
        y.sample(3930, Duration::from_millis(t));
        let want = 30.0 * t as f64 / 1000.0;
        assert!((y.heading_rad().to_degrees() - want).abs() < 1e-9);
        // A reading at the same time, or earlier, adds nothing.
        let h = y.heading_rad();
        y.sample(32767, Duration::from_millis(t));
        assert_eq!(y.heading_rad(), h);
    }

    /// Recorded bytes of a still chip with a bias of +52 counts (±2 counts of noise) give that
    /// bias; the same bias during a 2 s turn at 10 °/s is removed, leaving 20°; left in,
    /// it would add 52 / 65.5 °/s × 2 s = 1.59°.
    #[test]
    fn the_still_bias_is_removed() {
        let still: Vec<[u8; 2]> = [50i16, 54, 52, 51, 53, 52]
            .iter()
            .map(|v| v.to_be_bytes())
            .collect();
        let turning = (52 + 655i16).to_be_bytes(); // 10 °/s at 65.5 LSB/(°/s), plus the bias
        let bus = FakeMpuBus::new(still.iter().copied().chain([turning]));
        let mut mpu = Mpu6050::init(bus, GyroRange::Dps500).unwrap();
        let raw = read_still(&mut mpu, 6, Duration::ZERO).unwrap();
        let s = StillReading::of(&raw, mpu.rad_s_per_lsb()).unwrap();
        assert_eq!(s.bias_lsb, 52.0);
        assert!((s.bias_dps - 52.0 / 65.5).abs() < 1e-12);
        assert!(s.spread_dps < 0.05 && s.problem().is_none(), "{s:?}");
        let mut y = YawIntegrator::new(mpu.rad_s_per_lsb(), s.bias_lsb, false);
        let mut raw_bias = YawIntegrator::new(mpu.rad_s_per_lsb(), 0.0, false);
        for i in 0..=200 {
            let r = mpu.read_raw().unwrap();
            y.sample(r, Duration::from_millis(10 * i));
            raw_bias.sample(r, Duration::from_millis(10 * i));
        }
        assert!((y.heading_rad().to_degrees() - 20.0).abs() < 1e-9);
        let extra = raw_bias.heading_rad().to_degrees() - 20.0;
        assert!((extra - 52.0 / 65.5 * 2.0).abs() < 1e-9, "{extra}");
    }

    /// A car pushed during the still time (readings spread by degrees per second) and a
    /// still reading beyond the chip's tolerance are refused in words.
    #[test]
    fn a_moving_still_reading_is_refused() {
        let scale = GyroRange::Dps250.rad_s_per_lsb();
        let shaken = StillReading::of(&[0, 400, -300, 800, -600, 100], scale).unwrap();
        assert!(shaken.problem().unwrap().contains("keep it still"));
        let turning = StillReading::of(&[3930; 10], scale).unwrap();
        assert!(turning.problem().unwrap().contains("+30.0 °/s"));
        assert!(StillReading::of(&[], scale).is_none());
    }

    /// The thread reads the fake chip and keeps a heading; a bus error makes it unknown.
    #[test]
    fn the_thread_integrates_and_reports_failure() {
        struct Failing;
        impl RateSource for Failing {
            fn read_raw(&mut self) -> std::io::Result<i16> {
                Err(std::io::Error::other("bus gone"))
            }
            fn rad_s_per_lsb(&self) -> f64 {
                1.0
            }
        }
        let t = GyroThread::spawn(
            Box::new(Failing),
            YawIntegrator::new(1.0, 0.0, false),
            100.0,
            None,
        )
        .unwrap();
        while t.heading_rad().is_some() {
            std::thread::yield_now();
        }
        assert!(t.stop().unwrap().to_string().contains("bus gone"));
        // A still chip with its bias removed stays at heading 0 whatever the timing.
        let bus = FakeMpuBus::new([(-20i16).to_be_bytes()]);
        let mpu = Mpu6050::init(bus, GyroRange::Dps500).unwrap();
        let y = YawIntegrator::new(mpu.rad_s_per_lsb(), -20.0, false);
        let g = GyroThread::spawn(Box::new(mpu), y, 200.0, None).unwrap();
        std::thread::sleep(Duration::from_millis(30));
        assert_eq!(g.heading_rad(), Some(0.0));
        assert!(g.stop().is_none());
    }

    /// A chip whose bias drifted from the start's 52 counts to 80: without rest biasing the
    /// heading keeps turning while the car stands; with it, once a window at rest has passed,
    /// the bias is 80 and a standing car's heading stays exactly where it is. Moving (not at
    /// rest), no new bias is taken.
    #[test]
    fn a_drifted_bias_is_measured_again_at_rest() {
        struct Drifted;
        impl RateSource for Drifted {
            fn read_raw(&mut self) -> std::io::Result<i16> {
                Ok(80)
            }
            fn rad_s_per_lsb(&self) -> f64 {
                GyroRange::Dps500.rad_s_per_lsb()
            }
        }
        let scale = GyroRange::Dps500.rad_s_per_lsb();
        let spawn = |rest| {
            let y = YawIntegrator::new(scale, 52.0, false);
            GyroThread::spawn(Box::new(Drifted), y, 1000.0, rest).unwrap()
        };
        let heading = |g: &GyroThread| g.heading_rad().unwrap();
        // Waits (up to 10 s, however loaded the machine) for the heading to grow past `h`.
        let turns_past = |g: &GyroThread, h: f64| {
            let until = Instant::now() + Duration::from_secs(10);
            while heading(g) <= h && Instant::now() < until {
                std::thread::sleep(Duration::from_millis(1));
            }
            heading(g) > h
        };
        let rest = || {
            Some(RestBias::new(
                scale,
                Duration::from_millis(5),
                Duration::from_millis(20),
            ))
        };
        // Moving from the start: never rebiased, the heading drifts.
        let g = spawn(rest());
        g.set_at_rest(false);
        let h0 = heading(&g);
        assert!(turns_past(&g, h0), "the stale bias turns the heading");
        std::thread::sleep(Duration::from_millis(30));
        assert_eq!(g.rebiased(), 0);
        // At rest: a new bias, after which the heading stands still.
        g.set_at_rest(true);
        while g.rebiased() == 0 {
            std::thread::yield_now();
        }
        let h1 = heading(&g);
        std::thread::sleep(Duration::from_millis(30));
        assert_eq!(heading(&g), h1, "bias 80 removed: a rate of exactly 0");
        assert!(g.stop().is_none());
        // Without rest biasing the same standing chip keeps turning.
        let g = spawn(None);
        std::thread::sleep(Duration::from_millis(30));
        let h1 = heading(&g);
        assert!(turns_past(&g, h1));
        assert_eq!(g.rebiased(), 0);
    }
}
