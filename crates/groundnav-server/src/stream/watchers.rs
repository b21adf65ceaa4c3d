//! Who sees a session's frames besides its car: the observation tap ([`crate::observe`]) and
//! the outlet ([`crate::outlet`]: the recording and the Foxglove view).

use super::Incoming;
use crate::AppState;
use crate::observe::SessionTap;
use crate::outlet::{FrameOut, Seen, SessionOutlet};
use groundnav_protocol::{Command, Hello};
use groundnav_record::SessionInfo as RecordedSession;
use std::sync::Arc;

/// Who sees a session's frames besides its car: the observation tap (the web page) and the
/// outlet (recording, Foxglove), if one is on.
pub(super) struct Watchers {
    pub tap: Arc<SessionTap>,
    pub outlet: Option<Arc<SessionOutlet>>,
}

impl Watchers {
    /// Offers the answered `frame` to the outlet (never waits).
    pub fn offer(&self, frame: &Incoming, seen: Option<Seen>, command: &Command) {
        if let Some(o) = &self.outlet {
            o.offer(FrameOut {
                header: frame.header,
                stamp_ns: frame.arrived_unix_ns,
                image: frame.image.clone(),
                seen,
                command: command.clone(),
            });
        }
    }
}

/// What a recording of session `id` (hello `hello`) of this server says about it.
pub(super) fn recorded_session(state: &AppState, id: &str, hello: Hello) -> RecordedSession {
    RecordedSession {
        hello,
        source: "serve".into(),
        session_id: Some(id.to_string()),
        models_version: Some(state.models.current().info().version.clone()),
        session_settings: Some(format!("{:?}", state.config.session)),
        started_unix_ns: groundnav_record::unix_ns_now(),
        part: 0,
    }
}
