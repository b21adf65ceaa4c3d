//! Where commands go: the [`Actuator`] trait and the built-in actuators.
//!
//! - [`LogActuator`]: writes one JSON line per applied command or stop.
//! - [`car::CarActuator`]: a car on a PWM board ([`board::PwmBoard`]): the PCA9685
//!   ([`pca9685`], as on the SunFounder PiCar-V; [`pca9685::PiCarActuator`]) or the PiCar-X
//!   Robot HAT's MCU ([`robot_hat`]), with the throttle on an ESC, an H-bridge on board
//!   channels or on Raspberry Pi GPIO pins (TB6612, L298N; [`board::DigitalPins`], `rppal`
//!   behind feature `gpio`), or motors with direction pins (the PiCar-X). The real I2C bus is
//!   behind feature `pca9685`; the register protocols are always built and tested against
//!   recording fake buses.

pub mod board;
pub mod car;
#[cfg(feature = "gpio")]
pub mod gpio;
mod log;
pub mod pca9685;
pub mod robot_hat;

pub use log::LogActuator;

use groundnav_protocol::Reason;
use serde::Serialize;

/// A command to carry out now.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DriveCommand {
    /// The frame the server answered.
    pub seq: u64,
    /// Steering angle, radians (positive turns left).
    pub steering_rad: f64,
    /// Speed, metres per second (negative backs up).
    pub speed_m_s: f64,
    /// The server's reason (`tracking`, `replanned`, ...).
    pub reason: Reason,
}

/// Why the car is being stopped.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "reason", rename_all = "snake_case")]
pub enum StopReason {
    /// The session starts: the car must be still until the first command.
    Startup,
    /// The server said stop (`why`: `done`, `no_path`, `blocked`, ...).
    Server {
        /// The frame the server answered.
        seq: u64,
        /// The server's reason.
        why: Reason,
    },
    /// No fresh command within the deadline.
    Watchdog {
        /// The deadline, milliseconds.
        deadline_ms: u64,
    },
    /// The connection to the server was lost.
    LinkDown,
    /// The frame source ran out or failed.
    SourceEnded,
    /// The client is shutting down (Ctrl-C, or the caller's shutdown signal).
    Shutdown,
}

/// Why an actuator failed.
#[derive(Debug, thiserror::Error)]
pub enum ActuatorError {
    /// The device (I2C bus, log file) failed.
    #[error("actuator I/O: {0}")]
    Io(#[from] std::io::Error),
    /// The configuration is unusable.
    #[error("actuator config: {0}")]
    Config(String),
    /// Any other failure (for actuators outside this crate, such as a simulator).
    #[error("{0}")]
    Other(String),
}

/// Something that drives the car. Object-safe and `Send`. Calls are quick (an I2C write):
/// the session calls them on its own task.
pub trait Actuator: Send {
    /// Steers to `command.steering_rad` and drives at `command.speed_m_s`.
    fn apply(&mut self, command: &DriveCommand) -> Result<(), ActuatorError>;
    /// Stops the car (zero throttle, wheels straight is up to the actuator).
    fn stop(&mut self, reason: &StopReason) -> Result<(), ActuatorError>;
    /// Sees every server command the session accepts, just before it is applied or turned
    /// into a stop (goals reached, next goal, timings, an attached map). Does nothing by
    /// default; the simulated drive (`groundnav sim drive`) records from it.
    fn observe(&mut self, _command: &groundnav_protocol::Command) {}
    /// Sees a server error about one frame (`seq`, the error's `code`), which answers that
    /// frame instead of a command. Does nothing by default; `groundnav loadtest --cars`
    /// counts them.
    fn observe_error(&mut self, _seq: u64, _code: &str) {}
    /// Points a pan-mounted camera `pan_rad` from the car's heading (radians, positive to the
    /// left), when a command carries a pan (the hello declared `camera.max_pan_rad`). Called
    /// before the command is applied or turned into a stop. Does nothing by default (a fixed
    /// camera).
    fn point_camera(&mut self, _pan_rad: f64) -> Result<(), ActuatorError> {
        Ok(())
    }
}

impl<A: Actuator + ?Sized> Actuator for Box<A> {
    fn apply(&mut self, command: &DriveCommand) -> Result<(), ActuatorError> {
        (**self).apply(command)
    }
    fn stop(&mut self, reason: &StopReason) -> Result<(), ActuatorError> {
        (**self).stop(reason)
    }
    fn observe(&mut self, command: &groundnav_protocol::Command) {
        (**self).observe(command)
    }
    fn observe_error(&mut self, seq: u64, code: &str) {
        (**self).observe_error(seq, code)
    }
    fn point_camera(&mut self, pan_rad: f64) -> Result<(), ActuatorError> {
        (**self).point_camera(pan_rad)
    }
}
