//! What an observer of a session may look at beside the answers (the server's observation
//! tap draws the plan on its web page).

use crate::Session;

impl Session {
    /// The vertices of the plan being followed that still lie ahead of the car (from the
    /// vertex nearest it), room metres; empty when the session has no plan.
    pub fn plan_ahead_m(&self) -> Vec<[f64; 2]> {
        let Some(active) = &self.plan.active else {
            return Vec::new();
        };
        let (origin, cell_m) = (self.memory.origin_m, self.memory.cell_m);
        let from = active.progress.vertex.min(active.track.points.len());
        active.track.points[from..]
            .iter()
            .map(|p| [origin[0] + p[0] * cell_m, origin[1] + p[1] * cell_m])
            .collect()
    }
}
