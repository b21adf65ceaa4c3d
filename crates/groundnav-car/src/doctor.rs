//! `groundnav-car doctor`: checks a car before a drive and says what is wrong in words.
//!
//! Each check gives a [`Check`]: its name, [`Status`] and a sentence. The checks:
//!
//! - **camera**: one frame from the source, that it is a JPEG or PNG, and that a JPEG is the
//!   size the mission's camera declares ([`check_camera`]).
//! - **bus**: opening the actuator (for a board: the I2C device is opened and initialised, so
//!   a missing bus, a permission problem or no device answering shows here; [`explain_io`]
//!   turns the errno into advice).
//! - **servos** (opt-in, `--sweep`): the steering servo swept slowly left and right of centre
//!   with the throttle at rest ([`sweep`]), the pan servo too when there is one; the wheels
//!   should be off the ground.
//! - **server**: `GET /healthz` on the stream URL's host ([`check_healthz`]; `ws://` only), then
//!   a real hello on `/v1/stream` and a `bye` ([`check_hello`]).
//! - **clock**: the car's clock is after 2024 and within 2 s of the server's `Date` header
//!   ([`check_clock`]). A Pi has no real-time clock: without network time it boots in the past.
//! - **gyro** (when the config has one): `WHO_AM_I`, and a still reading near zero with a
//!   small spread ([`sensors::gyro_check`]).
//! - **encoder** (when the config has encoders): ticks counted while the wheels are turned
//!   by hand, or "no ticks seen" and what to check ([`sensors::encoder_check`]).

use crate::actuator::{Actuator, DriveCommand, StopReason};
use crate::session::SessionConfig;
use crate::source::{FrameSource, looks_like_image};
use futures_util::SinkExt;
use std::time::Duration;
use tokio::io::{AsyncReadExt, AsyncWriteExt};

/// How a check went.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Status {
    /// Fine.
    Ok,
    /// Works, but something should be looked at.
    Warn,
    /// Will not drive like this.
    Fail,
    /// Not run (nothing to check it with, or not asked for).
    Skipped,
}

/// One check's outcome.
#[derive(Debug, Clone, PartialEq)]
pub struct Check {
    /// What was checked (`camera`, `bus`, `servos`, `gyro`, `encoder`, `server`, `hello`,
    /// `clock`).
    pub name: &'static str,
    /// How it went.
    pub status: Status,
    /// What was seen, or what is wrong and what to do, in words.
    pub message: String,
}

impl Check {
    fn new(name: &'static str, status: Status, message: impl Into<String>) -> Self {
        Check {
            name,
            status,
            message: message.into(),
        }
    }
}

impl std::fmt::Display for Check {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let tag = match self.status {
            Status::Ok => "ok  ",
            Status::Warn => "WARN",
            Status::Fail => "FAIL",
            Status::Skipped => "skip",
        };
        write!(f, "{tag} {:<7} {}", self.name, self.message)
    }
}

/// A JPEG's width and height from its frame header (SOFn), if it has one.
pub fn jpeg_size(bytes: &[u8]) -> Option<(u32, u32)> {
    let mut i = 2;
    while i + 4 <= bytes.len() {
        if bytes[i] != 0xFF {
            return None;
        }
        let marker = bytes[i + 1];
        let len = usize::from(bytes[i + 2]) << 8 | usize::from(bytes[i + 3]);
        let is_sof = matches!(marker, 0xC0..=0xCF) && !matches!(marker, 0xC4 | 0xC8 | 0xCC);
        if is_sof && i + 9 <= bytes.len() {
            let h = u32::from(bytes[i + 5]) << 8 | u32::from(bytes[i + 6]);
            let w = u32::from(bytes[i + 7]) << 8 | u32::from(bytes[i + 8]);
            return Some((w, h));
        }
        i += 2 + len;
    }
    None
}

/// Reads one frame and checks it against the mission's frame size.
pub fn check_camera(source: &mut dyn FrameSource, width: u32, height: u32) -> Check {
    let frame = match source.next_frame() {
        Ok(Some(f)) => f,
        Ok(None) => {
            return Check::new(
                "camera",
                Status::Fail,
                "the source ended before giving a frame (for stdin-mjpeg: is rpicam-vid running \
                 and piped in? try `rpicam-hello --list-cameras`)",
            );
        }
        Err(e) => {
            return Check::new(
                "camera",
                Status::Fail,
                format!("{e} (is the user in group video? is the camera connected and enabled?)"),
            );
        }
    };
    if !looks_like_image(&frame.image) {
        return Check::new(
            "camera",
            Status::Fail,
            format!(
                "the frame ({} bytes) is neither JPEG nor PNG",
                frame.image.len()
            ),
        );
    }
    let kib = frame.image.len().div_ceil(1024);
    match jpeg_size(&frame.image) {
        Some((w, h)) if (w, h) != (width, height) => Check::new(
            "camera",
            Status::Fail,
            format!(
                "the camera gives {w}x{h} but the mission's camera is {width}x{height}: set one to \
                 the other (rpicam-vid --width {width} --height {height})"
            ),
        ),
        Some((w, h)) => Check::new(
            "camera",
            Status::Ok,
            format!("one {w}x{h} JPEG frame ({kib} KiB)"),
        ),
        None => Check::new(
            "camera",
            Status::Ok,
            format!("one image ({kib} KiB; size not read: not a baseline JPEG)"),
        ),
    }
}

/// Advice for an I/O error opening or writing a device (`what`: e.g. `/dev/i2c-1 at 0x40`).
pub fn explain_io(what: &str, e: &std::io::Error) -> String {
    let advice = match e.raw_os_error() {
        Some(2) => {
            "the device does not exist: enable I2C (`sudo raspi-config nonint do_i2c 0`, \
                    then reboot) or fix i2c_bus in the config"
        }
        Some(13) => {
            "permission denied: add the user to the group (`sudo usermod -aG i2c,gpio,video \
                     $USER`, then log in again)"
        }
        Some(6) | Some(121) => {
            "no device answered at that address: check the board's power and \
                                wiring, and `i2cdetect -y 1` (0x40 for a PCA9685, 0x14 for a \
                                Robot HAT; a HAT at 0x17 is the newer board, not supported)"
        }
        Some(16) => "the device is busy: another program (SunFounder's, a kernel driver) holds it",
        _ => "",
    };
    if advice.is_empty() {
        format!("{what}: {e}")
    } else {
        format!("{what}: {e}: {advice}")
    }
}

/// Steering angles of the servo sweep: centre, a quarter, half of `max_rad` each way, back to
/// centre, in steps of an eighth of `max_rad`.
pub fn sweep_angles(max_rad: f64) -> Vec<f64> {
    let step = max_rad / 8.0;
    let mut out = Vec::new();
    for i in 0..=4 {
        out.push(f64::from(i) * step);
    }
    for i in (-4..4).rev() {
        out.push(f64::from(i) * step);
    }
    for i in -3..=0 {
        out.push(f64::from(i) * step);
    }
    out
}

/// Sweeps the steering (and pan, with `pan_max_rad`) through [`sweep_angles`], speed 0, waiting
/// `step` between positions, and stops. The pan servo follows the steering.
pub fn sweep(
    actuator: &mut dyn Actuator,
    steer_max_rad: f64,
    pan_max_rad: Option<f64>,
    step: Duration,
) -> Check {
    let angles = sweep_angles(steer_max_rad);
    for (seq, a) in angles.iter().enumerate() {
        let command = DriveCommand {
            seq: seq as u64,
            steering_rad: *a,
            speed_m_s: 0.0,
            reason: groundnav_protocol::Reason::Tracking,
        };
        let pan = pan_max_rad.map(|p| a / steer_max_rad * p);
        let result = pan
            .map_or(Ok(()), |p| actuator.point_camera(p))
            .and_then(|()| actuator.apply(&command));
        if let Err(e) = result {
            return Check::new("servos", Status::Fail, format!("during the sweep: {e}"));
        }
        std::thread::sleep(step);
    }
    if let Err(e) = actuator.stop(&StopReason::Shutdown) {
        return Check::new("servos", Status::Fail, format!("stopping: {e}"));
    }
    Check::new(
        "servos",
        Status::Ok,
        format!(
            "swept {} positions to ±{:.2} rad: the wheels should have turned left first, then \
             right, and come back straight (if they turned right first, swap left_us and right_us)",
            angles.len(),
            steer_max_rad / 2.0
        ),
    )
}

/// The host, port and whether it is TLS, of a `ws://` or `wss://` URL.
fn host_port(url: &str) -> Option<(String, u16, bool)> {
    let (tls, rest) = if let Some(r) = url.strip_prefix("ws://") {
        (false, r)
    } else {
        (true, url.strip_prefix("wss://")?)
    };
    let authority = rest.split('/').next()?;
    let (host, port) = match authority.rsplit_once(':') {
        Some((h, p)) if !h.ends_with(']') || authority.starts_with('[') => {
            (h.to_string(), p.parse().ok()?)
        }
        _ => (authority.to_string(), if tls { 443 } else { 80 }),
    };
    Some((host, port, tls))
}

/// What `GET /healthz` said: the status line's code and the `Date` header, if any.
#[derive(Debug, Clone, PartialEq)]
pub struct Healthz {
    /// HTTP status code.
    pub status: u16,
    /// The server's clock, Unix milliseconds, from its `Date` header.
    pub server_unix_ms: Option<u64>,
}

/// `GET /healthz` on the stream URL's host (plain HTTP; `ws://` URLs only), within `timeout`.
pub async fn check_healthz(url: &str, timeout: Duration) -> (Check, Option<Healthz>) {
    let Some((host, port, tls)) = host_port(url) else {
        return (
            Check::new("server", Status::Fail, format!("{url}: not a ws:// URL")),
            None,
        );
    };
    if tls {
        return (
            Check::new(
                "server",
                Status::Skipped,
                "wss://: /healthz not fetched (the hello checks the link)",
            ),
            None,
        );
    }
    let fetch = async {
        let mut tcp = tokio::net::TcpStream::connect((host.as_str(), port)).await?;
        let req = format!("GET /healthz HTTP/1.1\r\nHost: {host}\r\nConnection: close\r\n\r\n");
        tcp.write_all(req.as_bytes()).await?;
        let mut answer = Vec::new();
        tcp.take(64 * 1024).read_to_end(&mut answer).await?;
        Ok::<_, std::io::Error>(String::from_utf8_lossy(&answer).into_owned())
    };
    let text = match tokio::time::timeout(timeout, fetch).await {
        Err(_) => {
            return (
                Check::new(
                    "server",
                    Status::Fail,
                    format!("{host}:{port}: no answer in {} s", timeout.as_secs()),
                ),
                None,
            );
        }
        Ok(Err(e)) => {
            return (
                Check::new(
                    "server",
                    Status::Fail,
                    format!(
                        "{host}:{port}: {e} (is `groundnav serve` running there, and the \
                         address one the car can reach?)"
                    ),
                ),
                None,
            );
        }
        Ok(Ok(t)) => t,
    };
    let status = text
        .split_whitespace()
        .nth(1)
        .and_then(|s| s.parse::<u16>().ok())
        .unwrap_or(0);
    let server_unix_ms = text.lines().take_while(|l| !l.is_empty()).find_map(|l| {
        let (k, v) = l.split_once(':')?;
        k.eq_ignore_ascii_case("date")
            .then(|| parse_http_date(v.trim()))?
    });
    let h = Healthz {
        status,
        server_unix_ms,
    };
    let check = if status == 200 {
        Check::new("server", Status::Ok, format!("{host}:{port} /healthz 200"))
    } else {
        Check::new(
            "server",
            Status::Fail,
            format!("{host}:{port} /healthz answered {status}, not 200"),
        )
    };
    (check, Some(h))
}

/// Unix milliseconds of an HTTP date (`Fri, 25 Dec 2026 02:03:00 GMT`, RFC 9110 IMF-fixdate).
pub fn parse_http_date(text: &str) -> Option<u64> {
    let parts: Vec<&str> = text.split_whitespace().collect();
    let [_, day, month, year, time, "GMT"] = parts[..] else {
        return None;
    };
    const MONTHS: [&str; 12] = [
        "Jan", "Feb", "Mar", "Apr", "May", "Jun", "Jul", "Aug", "Sep", "Oct", "Nov", "Dec",
    ];
    let m = MONTHS.iter().position(|x| *x == month)? as i64 + 1;
    let (d, y): (i64, i64) = (day.parse().ok()?, year.parse().ok()?);
    let hms: Vec<i64> = time
        .split(':')
        .map(|p| p.parse().ok())
        .collect::<Option<_>>()?;
    let [hh, mm, ss] = hms[..] else { return None };
    // Days from civil (Howard Hinnant's algorithm).
    let y = if m <= 2 { y - 1 } else { y };
    let era = y.div_euclid(400);
    let yoe = y - era * 400;
    let mp = (m + 9) % 12;
    let doy = (153 * mp + 2) / 5 + d - 1;
    let doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
    let days = era * 146_097 + doe - 719_468;
    let secs = days * 86_400 + hh * 3600 + mm * 60 + ss;
    u64::try_from(secs).ok().map(|s| s * 1000)
}

/// The car's clock against 2024 and the server's (`server_unix_ms`, when known).
pub fn check_clock(car_unix_ms: u64, server_unix_ms: Option<u64>) -> Check {
    const JAN_2024_MS: u64 = 1_704_067_200_000;
    if car_unix_ms < JAN_2024_MS {
        return Check::new(
            "clock",
            Status::Fail,
            "the car's clock is before 2024: it has no network time (a Pi has no real-time \
             clock); check `timedatectl` and the network",
        );
    }
    match server_unix_ms {
        None => Check::new(
            "clock",
            Status::Warn,
            "plausible, but not compared with the server's (no Date header)",
        ),
        Some(s) => {
            // The Date header has whole seconds: up to 1 s of the gap is its rounding.
            let gap_s = (car_unix_ms as f64 - s as f64) / 1000.0;
            if gap_s.abs() > 2.0 {
                Check::new(
                    "clock",
                    Status::Warn,
                    format!(
                        "the car's clock is {gap_s:+.1} s from the server's: frame times in logs \
                         and recordings will disagree; enable network time (`timedatectl \
                         set-ntp true`)"
                    ),
                )
            } else {
                Check::new(
                    "clock",
                    Status::Ok,
                    format!("within {:.1} s of the server's", gap_s.abs()),
                )
            }
        }
    }
}

/// A real hello on the stream URL: connects, sends `hello_json`, waits for `ready`, says
/// `bye`.
pub async fn check_hello(cfg: &SessionConfig, car_id: &str, hello_json: &str) -> Check {
    let connector = match crate::connect::prepare(cfg) {
        Ok(c) => c,
        Err(e) => return Check::new("hello", Status::Fail, e.to_string()),
    };
    match crate::connect::open(cfg, &connector, car_id, hello_json).await {
        Ok((mut ws, session)) => {
            let bye = serde_json::to_string(&groundnav_protocol::ClientMessage::Bye)
                .unwrap_or_else(|_| r#"{"type":"bye"}"#.into());
            let _ = ws
                .send(tokio_tungstenite::tungstenite::Message::text(bye))
                .await;
            let _ = ws.close(None).await;
            Check::new(
                "hello",
                Status::Ok,
                format!("the server accepted the hello (session {session})"),
            )
        }
        Err(crate::connect::Failure::Fatal(e)) => Check::new("hello", Status::Fail, e.to_string()),
        Err(crate::connect::Failure::Retry(m)) => Check::new(
            "hello",
            Status::Fail,
            format!("{m} (the stream at {} did not open)", cfg.server),
        ),
    }
}

pub mod sensors;
#[cfg(test)]
mod tests;
