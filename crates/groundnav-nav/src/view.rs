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

#[cfg(test)]
mod tests {
    use crate::tests::{mask_from_row, pose, session};

    /// No plan before the first frame; after it, the plan starts at the car's cell and goes on
    /// in steps of at most one cell diagonal, inside the 4 x 3 m room, and the vertices the car has
    /// passed are left out once it moves along the plan.
    #[test]
    fn the_plan_ahead_starts_at_the_car_and_runs_cell_by_cell() {
        let mut s = session();
        assert!(s.plan_ahead_m().is_empty());
        let k = *s.camera();
        let open = mask_from_row(&k, 0);
        s.step(&pose(0.4, 0.4, 0.0), &open, &k);
        let plan = s.plan_ahead_m();
        let cell_m = s.memory.cell_m;
        assert!(plan.len() > 10, "{} vertices", plan.len());
        let [x0, y0] = plan[0];
        assert!((x0 - 0.4).hypot(y0 - 0.4) <= cell_m, "{:?}", plan[0]);
        for w in plan.windows(2) {
            let step = (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]);
            assert!(step <= cell_m * 2f64.sqrt() + 1e-9, "{w:?}");
        }
        assert!(
            plan.iter()
                .all(|p| (0.0..=4.0).contains(&p[0]) && (0.0..=3.0).contains(&p[1]))
        );
        // Along the plan, a few cells on: the plan ahead starts further on and is shorter.
        let [x, y] = plan[6];
        s.step(&pose(x, y, 0.0), &open, &k);
        let later = s.plan_ahead_m();
        assert!(
            later.len() < plan.len(),
            "{} then {}",
            plan.len(),
            later.len()
        );
        assert!(
            (later[0][0] - x).hypot(later[0][1] - y) <= 2.0 * cell_m,
            "{:?}",
            later[0]
        );
    }
}
