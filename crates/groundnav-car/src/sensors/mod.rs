//! Sensors of the car's own motion, read by the session's odometry
//! ([`crate::fused_odometry::FusedOdometry`]) when fitted:
//!
//! - **wheel encoders** ([`encoder`]): pulses on GPIO inputs counted by a thread of their own
//!   (the kernel's edge interrupts through `rppal`, feature `gpio`; [`encoder::EdgeSource`]
//!   is the pin source, faked in tests), turned into metres by the config's `ticks_per_m`;
//!   a [`DistanceSensor`].
//! - **a gyro** ([`mpu6050`], [`gyro`]): an MPU-6050's yaw rate over I2C, its bias taken while
//!   the car stands still at start and again whenever it stands still during the drive
//!   ([`rest_bias`]), integrated into a heading by a thread of its own; a [`HeadingSensor`].
//!
//! [`config`] holds their sections of the car's config file; [`open`] starts what a config
//! names on the real hardware.

pub mod config;
pub mod encoder;
pub mod gyro;
pub mod mpu6050;
pub mod open;
pub mod rest_bias;
#[cfg(feature = "gpio")]
pub mod rppal_edges;
pub mod worker;

/// How far the wheels have rolled since the sensor started.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Travel {
    /// Metres: signed (negative: reversing) when the sensor knows the direction, else the
    /// path length (never decreasing).
    pub metres: f64,
    /// Whether `metres` carries the direction (quadrature encoders) or not (single-channel
    /// encoders: the direction comes from the commanded throttle's sign).
    pub signed: bool,
}

/// Something that measures the distance the car drove (wheel encoders).
pub trait DistanceSensor: Send {
    /// The travel since start; `None` when the sensor has failed (its thread stopped), so
    /// the odometry falls back to the commanded speed.
    fn travel(&self) -> Option<Travel>;
}

/// Something that measures the car's heading (a gyro's integrated yaw rate).
pub trait HeadingSensor: Send {
    /// The heading turned since start, radians, positive to the left (counter-clockwise
    /// seen from above), not wrapped; `None` when the sensor has failed, so the odometry
    /// falls back to the steering's.
    fn heading_rad(&self) -> Option<f64>;

    /// The odometry says whether the car is at rest (no command moving it) from now on; a
    /// gyro measures its bias again while it is ([`rest_bias`]). The default ignores it.
    fn set_at_rest(&self, _at_rest: bool) {}
}

/// The motion sensors a session's odometry reads; either may be missing (the commands fill
/// in what is). [`Sensors::default`] has none: pure dead reckoning of the commands.
#[derive(Default)]
pub struct Sensors {
    /// Wheel encoders, when fitted.
    pub distance: Option<Box<dyn DistanceSensor>>,
    /// A gyro, when fitted.
    pub heading: Option<Box<dyn HeadingSensor>>,
}

impl std::fmt::Debug for Sensors {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Sensors")
            .field("distance", &self.distance.is_some())
            .field("heading", &self.heading.is_some())
            .finish()
    }
}
