//! How the session stamps each frame with the car's pose, at the moment the frame is read.
//!
//! A source with poses of its own (a folder, a tub, a simulator) keeps them, tagged with its
//! [`crate::FrameSource::pose_source`]. A live camera's frames get the odometry of the commands
//! applied so far ([`FusedOdometry`]: the encoders' distance and the gyro's heading in their
//! place when the car has them), started at the first frame's pose.
//!
//! The stamp is taken when the source hands the frame over, not when the session sends it: a
//! frame may wait in the newest-frame slot while another is in flight (up to the watchdog's
//! deadline, 300 ms by default), and the car keeps moving meanwhile. The stamp is shared
//! between the reader (which stamps) and the session (which reports the commands applied), so
//! it sits behind a mutex; both hold it for microseconds.

use crate::fused_odometry::FusedOdometry;
use crate::sensors::Sensors;
use crate::source::Frame;
use groundnav_protocol::{Pose, PoseSource};
use std::sync::{Arc, Mutex, PoisonError};
use std::time::Instant;

/// How the session stamps frames with poses.
pub(crate) enum PoseStamp {
    /// The source's own, tagged with its pose source (if any).
    Own(Option<PoseSource>),
    /// Odometry of the commands applied and the sensors (started at the first frame's
    /// pose), for a car of this wheelbase and steering lock (metres, radians).
    Odometry {
        wheelbase_m: f64,
        max_steer_rad: f64,
        /// Handed to the odometry at the first frame.
        sensors: Option<Sensors>,
        odometry: Option<Box<FusedOdometry>>,
    },
}

impl PoseStamp {
    /// The pose of `frame`, read at `taken`, and its source.
    pub(crate) fn stamp(&mut self, frame: &Frame, taken: Instant) -> (Pose, Option<PoseSource>) {
        match self {
            PoseStamp::Own(source) => (frame.pose, *source),
            PoseStamp::Odometry {
                wheelbase_m,
                max_steer_rad,
                sensors,
                odometry,
            } => {
                let o = odometry.get_or_insert_with(|| {
                    let s = sensors.take().unwrap_or_default();
                    Box::new(FusedOdometry::new(
                        frame.pose,
                        *wheelbase_m,
                        *max_steer_rad,
                        s,
                        taken,
                    ))
                });
                let (pose, source) = o.pose_at(taken);
                (pose, Some(source))
            }
        }
    }

    /// The car drives `speed_m_s` at `steering_rad` from `at` on (0, 0: stopped).
    pub(crate) fn applied(&mut self, speed_m_s: f64, steering_rad: f64, at: Instant) {
        if let PoseStamp::Odometry {
            odometry: Some(o), ..
        } = self
        {
            o.apply(speed_m_s, steering_rad, at);
        }
    }
}

/// A [`PoseStamp`] shared by the frame reader and the session.
#[derive(Clone)]
pub(crate) struct SharedStamp(Arc<Mutex<PoseStamp>>);

impl SharedStamp {
    pub(crate) fn new(stamp: PoseStamp) -> Self {
        SharedStamp(Arc::new(Mutex::new(stamp)))
    }

    /// Stamps `frame`, read at `taken`: its pose replaced by the stamped one; the pose's
    /// source.
    pub(crate) fn stamp(&self, frame: &mut Frame, taken: Instant) -> Option<PoseSource> {
        // A poisoned lock means a panic elsewhere mid-update; the odometry is plain numbers,
        // still usable, and the car must keep being stamped.
        let mut s = self.0.lock().unwrap_or_else(PoisonError::into_inner);
        let (pose, source) = s.stamp(frame, taken);
        frame.pose = pose;
        source
    }

    /// See [`PoseStamp::applied`].
    pub(crate) fn applied(&self, speed_m_s: f64, steering_rad: f64, at: Instant) {
        let mut s = self.0.lock().unwrap_or_else(PoisonError::into_inner);
        s.applied(speed_m_s, steering_rad, at);
    }
}
