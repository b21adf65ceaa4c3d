//! The server's pose estimate kept across reconnections.
//!
//! When the car's poses come from commands or from nothing, the server's session fuses them
//! with its visual odometry and sends its estimate with each command. A new connection is a
//! new session, which would start again from the car's own (drifted) pose. So the client keeps
//! the correction the last estimate implies — the pose that takes its own pose of that frame
//! onto the estimate — and, from each new connection on, sends its own poses moved by it. The
//! correction is held constant within a connection, so the server still sees the car's own
//! steps unchanged.

use groundnav_protocol::Pose;
use std::collections::VecDeque;

/// Own poses kept for matching the estimates that answer them.
const KEPT: usize = 64;

/// See the module documentation.
#[derive(Debug, Clone, Default)]
pub struct Reanchor {
    /// The own pose sent with each recent frame, by `seq`.
    sent: VecDeque<(u64, Pose)>,
    /// The correction of the newest estimate.
    latest: Option<Pose>,
    /// The correction applied in this connection.
    active: Option<Pose>,
}

impl Reanchor {
    /// A connection opened: the newest correction applies from now on.
    pub fn new_connection(&mut self) {
        self.active = self.latest;
    }

    /// Frame `seq` is sent with the car's own pose `own`: the pose to send.
    pub fn sent(&mut self, seq: u64, own: Pose) -> Pose {
        if self.sent.len() == KEPT {
            self.sent.pop_front();
        }
        self.sent.push_back((seq, own));
        self.active.map_or(own, |c| c.compose(&own))
    }

    /// The command answering frame `seq` carried the server's `estimate` (if any).
    pub fn answered(&mut self, seq: u64, estimate: Option<Pose>) {
        let Some(est) = estimate.filter(|p| p.x_m.is_finite() && p.y_m.is_finite()) else {
            return;
        };
        if let Some((_, own)) = self.sent.iter().find(|(s, _)| *s == seq) {
            // est = correction ⊕ own, so correction = est ⊕ own⁻¹.
            let identity = Pose {
                x_m: 0.0,
                y_m: 0.0,
                yaw_rad: 0.0,
            };
            let inverse = own.relative(&identity);
            self.latest = Some(est.compose(&inverse));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pose(x_m: f64, y_m: f64, yaw_rad: f64) -> Pose {
        Pose { x_m, y_m, yaw_rad }
    }

    fn close(a: Pose, b: Pose) -> bool {
        (a.x_m - b.x_m).abs() < 1e-9
            && (a.y_m - b.y_m).abs() < 1e-9
            && (a.yaw_rad - b.yaw_rad).abs() < 1e-9
    }

    /// Own poses go out unchanged until a connection opens after an estimate; then every own
    /// pose is moved so that the answered frame's own pose lands on its estimate, and the
    /// car's steps keep their shape.
    #[test]
    fn a_new_connection_starts_from_the_last_estimate() {
        let mut r = Reanchor::default();
        r.new_connection();
        let own1 = pose(1.0, 0.0, 0.0);
        assert_eq!(r.sent(1, own1), own1);
        let est = pose(2.0, 1.0, 0.5);
        r.answered(1, Some(est));
        r.answered(99, Some(pose(9.0, 9.0, 0.0))); // a frame never sent: ignored
        let own2 = pose(1.5, 0.0, 0.0);
        assert_eq!(
            r.sent(2, own2),
            own2,
            "the correction waits for a new connection"
        );
        r.new_connection();
        assert!(close(r.sent(3, own1), est));
        let moved = r.sent(4, own2);
        // Half a metre ahead of the estimate, along its heading.
        assert!(close(moved, est.compose(&pose(0.5, 0.0, 0.0))), "{moved:?}");
    }
}
