//! The errors a session ends with.

use crate::actuator::ActuatorError;
use crate::source::SourceError;

/// Why [`crate::run`] returned an error (the car has been told to stop first).
#[derive(Debug, thiserror::Error)]
pub enum ClientError {
    /// The server URL is not a `ws://` or `wss://` URL.
    #[error("bad server URL {url}: {message}")]
    BadUrl {
        /// The URL given.
        url: String,
        /// What is wrong.
        message: String,
    },
    /// The server refused the bearer token (HTTP 401 or 403 on the upgrade).
    #[error("the server refused the token (HTTP {0}): check --token / GROUNDNAV_TOKEN")]
    Unauthorized(u16),
    /// The server refused the upgrade with another 4xx status that retrying will not fix.
    #[error("the server refused the connection (HTTP {0}): check the URL path (/v1/stream)")]
    Refused(u16),
    /// The server answered the hello with an error.
    #[error("the server rejected the hello: {code}: {message}")]
    HelloRejected {
        /// The server's error code.
        code: String,
        /// The server's message.
        message: String,
    },
    /// TLS could not be set up (bad CA file, or built without the `tls` feature).
    #[error("TLS: {0}")]
    Tls(String),
    /// A setting is out of range.
    #[error("bad setting: {0}")]
    Config(String),
    /// The actuator failed (the car may not be able to stop: check it).
    #[error(transparent)]
    Actuator(#[from] ActuatorError),
    /// The recording folder could not be started ([`crate::SessionConfig::record`]).
    #[error("--record: {0}")]
    Record(String),
    /// The frame source failed.
    #[error("frame source: {0}")]
    Source(#[from] SourceError),
    /// `max_attempts` consecutive connection attempts failed.
    #[error("gave up after {attempts} failed connection attempts; last: {last}")]
    GaveUp {
        /// Attempts made.
        attempts: u32,
        /// The last failure.
        last: String,
    },
}
