//! The live car's odometry: the commands it applied, corrected by its motion sensors when it
//! has them.
//!
//! Between two samples (each frame, and each change of command) the car moves `ds` metres
//! while its heading turns `dθ`, integrated as an arc of constant curvature
//! ([`DeadReckoning::advance_arc`]):
//!
//! - `ds` is the **encoders'** travel since the last sample when there are encoders (signed
//!   by quadrature, else given the commanded throttle's sign; the last moving command's
//!   while the car coasts after a stop), else the **commanded** speed times the time.
//! - `dθ` is the **gyro's** heading change when there is a gyro, else the **steering's**
//!   `ds tan(δ) / L` (the bicycle, on the measured `ds` when there are encoders).
//!
//! So a wrong speed calibration does not reach the pose when the encoders are fitted, and a
//! steering bias does not when the gyro is. A sensor that fails (its thread stopped) is
//! dropped and the commands fill in from then on. Each pose says where it came from
//! ([`PoseSource`]): `encoders_gyro`, `encoders`, `commands_gyro` or `commands`, by which
//! sensors gave the last sample. With no sensor this is exactly
//! [`crate::odometry::CommandOdometry`]. The gyro is told when the car is at rest (no command
//! moving it), so that it can measure its bias again ([`crate::sensors::rest_bias`]).

use crate::odometry::DeadReckoning;
use crate::sensors::Sensors;
use groundnav_protocol::{Pose, PoseSource};
use std::time::Instant;

/// Dead reckoning of the applied commands with the encoders' distance and the gyro's heading
/// in place of the commanded ones when fitted.
pub struct FusedOdometry {
    reckoning: DeadReckoning,
    sensors: Sensors,
    /// The encoders' travel and the gyro's heading at the last sample.
    last_travel_m: Option<f64>,
    last_heading_rad: Option<f64>,
    /// When the last sample was taken, and the command since.
    since: Instant,
    speed_m_s: f64,
    steering_rad: f64,
    max_steer_rad: f64,
    /// +1 or -1: the direction of the last moving command (a single-channel encoder's ticks
    /// while coasting).
    direction: f64,
    source: PoseSource,
}

impl FusedOdometry {
    /// Standing at `start` at `now`, for a car of wheelbase `wheelbase_m` and steering lock
    /// `max_steer_rad`, reading `sensors` (their readings now are the zero).
    pub fn new(
        start: Pose,
        wheelbase_m: f64,
        max_steer_rad: f64,
        sensors: Sensors,
        now: Instant,
    ) -> Self {
        let last_travel_m = sensors
            .distance
            .as_ref()
            .and_then(|d| d.travel())
            .map(|t| t.metres);
        let last_heading_rad = sensors.heading.as_ref().and_then(|h| h.heading_rad());
        let mut o = FusedOdometry {
            reckoning: DeadReckoning::new(start, wheelbase_m),
            sensors,
            last_travel_m,
            last_heading_rad,
            since: now,
            speed_m_s: 0.0,
            steering_rad: 0.0,
            max_steer_rad: max_steer_rad.abs(),
            direction: 1.0,
            source: PoseSource::Commands,
        };
        o.source = o.tag(last_travel_m.is_some(), last_heading_rad.is_some());
        if let Some(h) = &o.sensors.heading {
            h.set_at_rest(true);
        }
        o
    }

    fn tag(&self, encoders: bool, gyro: bool) -> PoseSource {
        match (encoders, gyro) {
            (true, true) => PoseSource::EncodersGyro,
            (true, false) => PoseSource::Encoders,
            (false, true) => PoseSource::CommandsGyro,
            (false, false) => PoseSource::Commands,
        }
    }

    /// Integrates from the last sample to `now` (a time before it counts as it).
    fn sample(&mut self, now: Instant) {
        let now = now.max(self.since);
        let dt = now.saturating_duration_since(self.since).as_secs_f64();
        self.since = now;
        let travel = match (&self.sensors.distance, self.last_travel_m) {
            (Some(d), Some(_)) => d.travel(),
            _ => None,
        };
        if self.sensors.distance.is_some() && travel.is_none() {
            tracing::warn!("the encoders stopped: the commanded speed fills in");
            self.sensors.distance = None;
        }
        let ds = match (travel, self.last_travel_m) {
            (Some(t), Some(last)) => {
                self.last_travel_m = Some(t.metres);
                let step = t.metres - last;
                if t.signed {
                    step
                } else {
                    step.abs() * self.direction
                }
            }
            _ => self.speed_m_s * dt,
        };
        let heading = match (&self.sensors.heading, self.last_heading_rad) {
            (Some(h), Some(_)) => h.heading_rad(),
            _ => None,
        };
        if self.sensors.heading.is_some() && heading.is_none() {
            tracing::warn!("the gyro stopped: the steering fills in");
            self.sensors.heading = None;
        }
        let dtheta = match (heading, self.last_heading_rad) {
            (Some(h), Some(last)) => {
                self.last_heading_rad = Some(h);
                h - last
            }
            _ => self.reckoning.yaw_change(ds, self.steering_rad),
        };
        self.reckoning.advance_arc(ds, dtheta);
        self.source = self.tag(travel.is_some(), heading.is_some());
    }

    /// From `now` on the car drives at `speed_m_s` (negative: reversing) with its wheels at
    /// `steering_rad` (positive left, clamped to the lock); a non-finite value counts as 0.
    pub fn apply(&mut self, speed_m_s: f64, steering_rad: f64, now: Instant) {
        self.sample(now);
        let finite = |v: f64| if v.is_finite() { v } else { 0.0 };
        self.speed_m_s = finite(speed_m_s);
        self.steering_rad = finite(steering_rad).clamp(-self.max_steer_rad, self.max_steer_rad);
        if self.speed_m_s != 0.0 {
            self.direction = self.speed_m_s.signum();
        }
        if let Some(h) = &self.sensors.heading {
            h.set_at_rest(self.speed_m_s == 0.0);
        }
    }

    /// The car stopped at `now` (it may coast: the encoders still count).
    pub fn stop(&mut self, now: Instant) {
        self.apply(0.0, 0.0, now);
    }

    /// The pose at `now` and where it came from.
    pub fn pose_at(&mut self, now: Instant) -> (Pose, PoseSource) {
        self.sample(now);
        (self.reckoning.pose(), self.source)
    }

    /// Path length driven so far, metres.
    pub fn distance_m(&self) -> f64 {
        self.reckoning.distance_m()
    }
}

#[cfg(test)]
mod tests;
