//! The JSON-lines logger actuator.

use super::{Actuator, ActuatorError, DriveCommand, StopReason};
use serde::Serialize;
use std::io::Write;
use tokio::time::Instant;

/// Writes one JSON line per applied command or stop, and drives nothing.
///
/// Lines look like
/// `{"t_ms":1234.5,"unix_ms":1765600000000,"event":"apply","seq":3,"steering_rad":0.1,"speed_m_s":0.3,"reason":"tracking"}` and
/// `{"t_ms":1540.0,"unix_ms":1765600000306,"event":"stop","reason":"watchdog","deadline_ms":300}`;
/// a pan-mounted camera's new direction is a line
/// `{"t_ms":1234.4,"unix_ms":1765600000000,"event":"pan","pan_rad":0.4}` (only when it changes);
/// a command carrying the server's pose estimate adds a `pose_estimate` line (below).
/// `t_ms` is milliseconds since the logger was made, on tokio's clock (so tests on a paused
/// clock read virtual time); `unix_ms` is the system clock.
pub struct LogActuator {
    out: Box<dyn Write + Send>,
    start: Instant,
    /// The pan last logged, radians.
    pan_rad: Option<f64>,
}

#[derive(Serialize)]
struct Pan {
    pan_rad: f64,
}

#[derive(Serialize)]
struct Estimate {
    seq: u64,
    captured_ms: Option<u64>,
    pose: groundnav_protocol::Pose,
    quality: Option<f64>,
}

#[derive(Serialize)]
struct Line<'a, T: Serialize> {
    t_ms: f64,
    unix_ms: u64,
    event: &'a str,
    #[serde(flatten)]
    body: &'a T,
}

impl LogActuator {
    /// A logger writing to `out` (a file, stdout, or a buffer in tests).
    pub fn new(out: Box<dyn Write + Send>) -> Self {
        LogActuator {
            out,
            start: Instant::now(),
            pan_rad: None,
        }
    }

    fn write<T: Serialize>(&mut self, event: &str, body: &T) -> Result<(), ActuatorError> {
        let line = Line {
            t_ms: self.start.elapsed().as_secs_f64() * 1000.0,
            unix_ms: crate::source::unix_ms(),
            event,
            body,
        };
        let mut text = serde_json::to_vec(&line)
            .map_err(|e| ActuatorError::Other(format!("log line: {e}")))?;
        text.push(b'\n');
        self.out.write_all(&text)?;
        self.out.flush()?;
        Ok(())
    }
}

impl Actuator for LogActuator {
    fn apply(&mut self, command: &DriveCommand) -> Result<(), ActuatorError> {
        self.write("apply", command)
    }

    fn stop(&mut self, reason: &StopReason) -> Result<(), ActuatorError> {
        self.write("stop", reason)
    }

    /// Logs the server's pose estimate when the command carries one:
    /// `{"event":"pose_estimate","seq":3,"captured_ms":..,"pose":{"x_m":..,"y_m":..,"yaw_rad":..},"quality":0.8}`
    /// (`captured_ms` echoed from the frame).
    fn observe(&mut self, command: &groundnav_protocol::Command) {
        if let Some(pose) = command.pose_estimate {
            let body = Estimate {
                seq: command.seq,
                captured_ms: command.captured_ms,
                pose,
                quality: command.pose_quality,
            };
            if let Err(e) = self.write("pose_estimate", &body) {
                tracing::warn!("log: {e}");
            }
        }
    }

    fn point_camera(&mut self, pan_rad: f64) -> Result<(), ActuatorError> {
        if self.pan_rad == Some(pan_rad) {
            return Ok(());
        }
        self.pan_rad = Some(pan_rad);
        self.write("pan", &Pan { pan_rad })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use groundnav_protocol::Reason;
    use std::sync::{Arc, Mutex};

    #[derive(Clone, Default)]
    struct Buf(Arc<Mutex<Vec<u8>>>);
    impl Write for Buf {
        fn write(&mut self, b: &[u8]) -> std::io::Result<usize> {
            self.0.lock().unwrap().extend_from_slice(b);
            Ok(b.len())
        }
        fn flush(&mut self) -> std::io::Result<()> {
            Ok(())
        }
    }

    #[tokio::test(flavor = "current_thread", start_paused = true)]
    async fn one_json_line_per_event_with_virtual_time() {
        let buf = Buf::default();
        let mut log = LogActuator::new(Box::new(buf.clone()));
        log.apply(&DriveCommand {
            seq: 3,
            steering_rad: 0.25,
            speed_m_s: 0.5,
            reason: Reason::Tracking,
        })
        .unwrap();
        tokio::time::advance(std::time::Duration::from_millis(300)).await;
        log.stop(&StopReason::Watchdog { deadline_ms: 300 })
            .unwrap();
        log.stop(&StopReason::Server {
            seq: 4,
            why: Reason::Done,
        })
        .unwrap();
        log.point_camera(0.5).unwrap();
        log.point_camera(0.5).unwrap();
        log.point_camera(-0.25).unwrap();
        let text = String::from_utf8(buf.0.lock().unwrap().clone()).unwrap();
        let lines: Vec<serde_json::Value> = text
            .lines()
            .map(|l| serde_json::from_str(l).unwrap())
            .collect();
        assert_eq!(lines.len(), 5, "the repeated pan is not logged again");
        assert_eq!(lines[0]["event"], "apply");
        assert_eq!(lines[0]["seq"], 3);
        assert_eq!(lines[0]["steering_rad"], 0.25);
        assert_eq!(lines[0]["reason"], "tracking");
        assert_eq!(lines[0]["t_ms"], 0.0);
        assert_eq!(lines[1]["event"], "stop");
        assert_eq!(lines[1]["reason"], "watchdog");
        assert_eq!(lines[1]["deadline_ms"], 300);
        assert_eq!(lines[1]["t_ms"], 300.0);
        assert_eq!(lines[2]["reason"], "server");
        assert_eq!(lines[2]["why"], "done");
        assert_eq!(lines[3]["event"], "pan");
        assert_eq!(lines[3]["pan_rad"], 0.5);
        assert_eq!(lines[4]["pan_rad"], -0.25);
    }

    /// A command with the server's pose estimate logs it; one without logs nothing.
    #[test]
    fn the_servers_pose_estimate_is_logged_when_sent() {
        let buf = Buf::default();
        let mut log = LogActuator::new(Box::new(buf.clone()));
        let c: groundnav_protocol::Command = serde_json::from_value(serde_json::json!({
            "seq": 9, "steering_rad": 0.0, "speed_m_s": 0.2, "stop": false,
            "reason": "tracking", "goals_reached": [], "plan_version": 1,
            "frames_dropped": 0, "server_ms": 1.0,
            "pose_estimate": {"x_m": 1.5, "y_m": -0.5, "yaw_rad": 0.25}, "pose_quality": 0.75
        }))
        .unwrap();
        log.observe(&c);
        log.observe(&groundnav_protocol::Command {
            pose_estimate: None,
            pose_quality: None,
            ..c
        });
        let text = String::from_utf8(buf.0.lock().unwrap().clone()).unwrap();
        let lines: Vec<serde_json::Value> = text
            .lines()
            .map(|l| serde_json::from_str(l).unwrap())
            .collect();
        assert_eq!(lines.len(), 1);
        assert_eq!(lines[0]["event"], "pose_estimate");
        assert_eq!(lines[0]["seq"], 9);
        assert_eq!(lines[0]["pose"]["x_m"], 1.5);
        assert_eq!(lines[0]["quality"], 0.75);
    }
}
