//! `groundnav-car`: the thin client that runs on the car.
//!
//! It connects to a groundnav server's `/v1/stream` WebSocket (`ws://` or `wss://`, with the
//! bearer token as `Authorization: Bearer <token>` on the upgrade request), sends a `hello`,
//! then streams camera frames with odometry and applies the steering and speed commands it
//! gets back. The wire format is [`groundnav_protocol`]'s.
//!
//! # Pieces
//!
//! - Frames come from a [`FrameSource`]: [`FolderSource`] (a folder of JPEG/PNG files with
//!   optional `poses.json`/`poses.csv`), [`TubSource`] (a Donkey Car tub, poses dead-reckoned
//!   from its steering and throttle by [`odometry`]), [`StdinMjpegSource`] (a Raspberry Pi
//!   camera's MJPEG on standard input), `V4l2Source` (feature `v4l2`; MJPEG or YUYV), or the
//!   caller's own (the root crate's simulator).
//! - Commands go to an [`Actuator`]: [`LogActuator`] (JSON lines),
//!   [`actuator::car::CarActuator`] on a PCA9685 or the PiCar-X Robot HAT, with GPIO direction
//!   pins for H-bridges (the Linux I2C bus behind feature `pca9685`, GPIO behind `gpio`), or
//!   the caller's own. [`car_config`] reads the board's wiring and the camera's calibration.
//! - A live camera's frames carry the car's odometry ([`fused_odometry`]): the applied
//!   commands, with wheel encoders' distance and a gyro's heading in their place when fitted
//!   ([`sensors`]: GPIO pulse counting, an MPU-6050 over I2C).
//! - [`doctor`] checks a car before a drive; [`record`] writes a drive in the folder format.
//! - [`run`] drives a session with a [`SessionConfig`]: one frame in flight, newest frame
//!   first, a command watchdog (default 300 ms), old commands ignored, reconnection with
//!   exponential backoff and jitter. See [`session`] for the rules.
//!
//! # Running a session from code
//!
//! ```no_run
//! use groundnav_car::{run, FolderSource, LogActuator, SessionConfig};
//! use groundnav_protocol::{Hello, Pose};
//! # async fn demo(hello: Hello) -> Result<(), Box<dyn std::error::Error>> {
//! let mut config = SessionConfig::new("ws://127.0.0.1:8080/v1/stream");
//! config.token = Some("secret".into());
//! let origin = Pose { x_m: 0.0, y_m: 0.0, yaw_rad: 0.0 };
//! let source = FolderSource::open("frames".as_ref(), origin, false)?;
//! let actuator = LogActuator::new(Box::new(std::io::stdout()));
//! let shutdown = async { let _ = tokio::signal::ctrl_c().await; };
//! let report = run(config, hello, Box::new(source), Box::new(actuator), shutdown).await?;
//! println!("{} commands applied", report.commands_applied);
//! # Ok(()) }
//! ```
//!
//! # The binary
//!
//! ```text
//! groundnav-car [doctor [--sweep]] --server ws://HOST:PORT/v1/stream
//!     [--token T | env GROUNDNAV_TOKEN] --car-id ID
//!     --source DIR|tub:DIR|stdin-mjpeg|v4l2:/dev/video0 --mission FILE
//!     [--actuator log[:FILE]|pca9685|robot-hat] [--config FILE] [--record DIR]
//!     [--deadline-ms 300] [--fps 10]
//! ```
//! See the crate's README.md for every flag.
#![warn(missing_docs)]

pub mod actuator;
pub mod backoff;
pub mod car_config;
mod connect;
pub mod doctor;
mod error;
pub mod fused_odometry;
pub mod mission;
pub mod odometry;
mod pose_stamp;
pub mod reanchor;
pub mod record;
pub mod sensors;
pub mod seq_filter;
pub mod session;
pub mod slot;
pub mod source;
pub mod watchdog;

pub use actuator::{Actuator, ActuatorError, DriveCommand, LogActuator, StopReason};
pub use error::ClientError;
pub use session::{RunEnd, RunReport, SessionConfig, run, run_with_sensors};
pub use source::{FolderSource, Frame, FrameSource, SourceError, StdinMjpegSource, TubSource};
