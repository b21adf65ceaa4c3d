//! The gyro's bias measured again whenever the car stands still during a drive.
//!
//! A MEMS gyro's zero-rate output drifts as the chip warms (the MPU-6050's by up to ±20 °/s
//! over its temperature range, datasheet §6.1); the bias taken at start ([`super::gyro`]) turns
//! the heading by the drift times the time driven. A car stops often (the server's `stop`, the
//! watchdog, a blocked path), and at rest the true rate is zero, so the mean reading *is* the
//! bias. [`RestBias`] collects the readings taken while the odometry says the car is at rest
//! (no command moving it, [`super::HeadingSensor::set_at_rest`]), after a settling time for the
//! car to coast to a stop, and hands out a new bias when a full window of them passes the
//! start's test ([`StillReading::problem`]: small spread, plausible size). A window is thrown
//! away when the car is told to move before it fills, or when the readings spread (pushed or
//! carried: not at rest after all). The heading keeps its value: only the rate from then on is
//! corrected.

use super::gyro::StillReading;
use std::time::Duration;

/// The default time from the car's stop to the first reading counted (0.5 s: a hobby car
/// coasts and rocks for a few hundred milliseconds).
pub const DEFAULT_SETTLE: Duration = Duration::from_millis(500);

/// The default window of readings of one new bias (1 s, the start's default still time).
pub const DEFAULT_WINDOW: Duration = Duration::from_secs(1);

/// Collects readings at rest into new biases (see the module doc).
#[derive(Debug, Clone)]
pub struct RestBias {
    rad_s_per_lsb: f64,
    settle: Duration,
    window: Duration,
    /// When the car came to rest (`None`: moving).
    rest_since: Option<Duration>,
    /// Readings of the window being filled, and when its first was taken.
    readings: Vec<i16>,
    window_start: Option<Duration>,
}

impl RestBias {
    /// For readings of `rad_s_per_lsb`, counting from `settle` after a stop, over windows of
    /// `window`.
    pub fn new(rad_s_per_lsb: f64, settle: Duration, window: Duration) -> Self {
        RestBias {
            rad_s_per_lsb,
            settle,
            window,
            rest_since: None,
            readings: Vec::new(),
            window_start: None,
        }
    }

    /// Adds the reading `raw` taken at `at` (the integrator's clock) while the car is
    /// `at_rest` or not. Returns a new bias (its statistics) when this reading completes a
    /// window of still readings.
    pub fn observe(&mut self, raw: i16, at: Duration, at_rest: bool) -> Option<StillReading> {
        if !at_rest {
            self.rest_since = None;
            self.discard();
            return None;
        }
        let since = *self.rest_since.get_or_insert(at);
        if at < since + self.settle {
            return None;
        }
        let start = *self.window_start.get_or_insert(at);
        self.readings.push(raw);
        if at < start + self.window {
            return None;
        }
        let still = StillReading::of(&self.readings, self.rad_s_per_lsb);
        self.discard();
        still.filter(|s| s.problem().is_none())
    }

    fn discard(&mut self) {
        self.readings.clear();
        self.window_start = None;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sensors::mpu6050::GyroRange;

    fn ms(t: u64) -> Duration {
        Duration::from_millis(t)
    }

    /// Readings at 100 Hz: the first 0.5 s after the stop are skipped, the next 1 s (101
    /// readings, 0.5 s to 1.5 s) make the window; its mean is the new bias, and a second
    /// window follows.
    #[test]
    fn a_still_window_after_the_settling_time_gives_its_mean() {
        let scale = GyroRange::Dps250.rad_s_per_lsb();
        let mut r = RestBias::new(scale, DEFAULT_SETTLE, DEFAULT_WINDOW);
        let mut got = Vec::new();
        for i in 0..=300u64 {
            // 80 ± 2 counts once settled; a coasting car's large rates before.
            let raw = if i < 50 {
                900
            } else {
                80 + [-2, 0, 2][(i % 3) as usize]
            };
            if let Some(s) = r.observe(raw, ms(10 * i), true) {
                got.push((i, s));
            }
        }
        assert_eq!(got.len(), 2, "{got:?}");
        assert_eq!((got[0].0, got[0].1.samples), (150, 101));
        assert!((got[0].1.bias_lsb - 80.0).abs() < 0.05, "{:?}", got[0].1);
        assert_eq!(got[1].0, 251);
    }

    /// A move before the window fills throws it away; readings that spread (the car pushed)
    /// give no bias; readings while moving never count.
    #[test]
    fn moving_or_shaking_gives_no_bias() {
        let scale = GyroRange::Dps250.rad_s_per_lsb();
        let mut r = RestBias::new(scale, DEFAULT_SETTLE, DEFAULT_WINDOW);
        // At rest 1.2 s (0.7 s of window), then a command moves the car.
        for i in 0..120u64 {
            assert!(r.observe(80, ms(10 * i), true).is_none());
        }
        for i in 120..200u64 {
            assert!(r.observe(80, ms(10 * i), false).is_none());
        }
        // At rest again: the settling time starts over (0.5 s), then a full window.
        let done: Vec<u64> = (200..400u64)
            .filter(|&i| r.observe(80, ms(10 * i), true).is_some())
            .collect();
        assert_eq!(done, [350]);
        // Pushed around while "at rest": ±300 counts (±4.6 °/s) is no still reading.
        let mut r = RestBias::new(scale, DEFAULT_SETTLE, DEFAULT_WINDOW);
        for i in 0..400u64 {
            let raw = if i % 2 == 0 { 380 } else { -220 };
            assert!(r.observe(raw, ms(10 * i), true).is_none());
        }
    }
}
