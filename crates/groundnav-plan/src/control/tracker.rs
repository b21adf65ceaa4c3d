//! The pure-pursuit tracker over candidate inputs (see the module documentation of
//! [`crate::control`]).

use super::noise::SeededNoise;
use super::vehicle::{Kinematics, Pose};
use crate::search::Plan;
use crate::world::World;
use serde::Serialize;
use thiserror::Error;

/// Why tracking failed.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum TrackError {
    /// The plan has no cells.
    #[error("the plan is empty")]
    EmptyPlan,
    /// The kinematics or the configuration are unusable.
    #[error("tracking parameters: {0}")]
    Invalid(String),
    /// The start pose is outside the grid.
    #[error("the start pose ({x_m:.3}, {y_m:.3}) m is outside the map")]
    StartOutside {
        /// East, metres.
        x_m: f64,
        /// North, metres.
        y_m: f64,
    },
}

/// One gate: the car must be inside all regions of `mask` before passing path vertex `index`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Gate {
    /// Index of the path vertex where the plan enters the regions.
    pub index: usize,
    /// The regions to be inside (bit set over the world's regions).
    pub mask: u64,
    /// The aim point while the gate is closed, grid frame (cells).
    pub aim: [f64; 2],
}

/// The plan prepared for tracking: a polyline in the grid frame (cells) and its gates.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TrackPlan {
    /// Path vertices (cell centres), grid frame, cells.
    pub points: Vec<[f64; 2]>,
    /// Gates in path order.
    pub gates: Vec<Gate>,
}

/// How far a gate's aim point may be from the path's entry cell, cells (Chebyshev).
const AIM_SEARCH_RADIUS: isize = 4;
/// Depth (Chebyshev, cells) beyond which a cell counts as deep enough in its region.
const AIM_MAX_DEPTH: isize = 3;

impl TrackPlan {
    /// The prefix followed by `cycles` copies of the cycle, with a gate wherever the automaton
    /// state changes on a step into a cell that lies in some region (the car must then be in
    /// all of that cell's regions).
    pub fn from_plan(world: &World, plan: &Plan, cycles: usize) -> Self {
        let steps = plan.unrolled(cycles);
        let masks = world.region_masks();
        let points = steps.iter().map(|s| world.centre(s.col, s.row)).collect();
        let mut gates = Vec::new();
        for i in 1..steps.len() {
            let (a, b) = (steps[i - 1], steps[i]);
            let inside = masks[world.index(b.col, b.row)];
            if a.state != b.state && inside != 0 {
                let aim = aim_point(world, b.col, b.row, inside);
                gates.push(Gate {
                    index: i,
                    mask: inside,
                    aim,
                });
            }
        }
        Self { points, gates }
    }
}

/// The free cell near `(col, row)` deepest inside the regions of `mask` (ties: nearest).
fn aim_point(world: &World, col: usize, row: usize, mask: u64) -> [f64; 2] {
    let (w, h) = (world.width() as isize, world.height() as isize);
    let masks = world.region_masks();
    let blocked = world.blocked();
    let inside = |c: isize, r: isize| {
        c >= 0 && r >= 0 && c < w && r < h && masks[(r * w + c) as usize] & mask == mask
    };
    let usable = |c: isize, r: isize| inside(c, r) && !blocked[(r * w + c) as usize];
    let depth = |c: isize, r: isize| {
        let mut d = 0;
        while d < AIM_MAX_DEPTH {
            let e = d + 1;
            let ring_inside = (-e..=e).all(|k| {
                inside(c + k, r - e)
                    && inside(c + k, r + e)
                    && inside(c - e, r + k)
                    && inside(c + e, r + k)
            });
            if !ring_inside {
                break;
            }
            d = e;
        }
        d
    };
    let (c0, r0) = (col as isize, row as isize);
    let mut best = (-1isize, isize::MAX, c0, r0);
    for dr in -AIM_SEARCH_RADIUS..=AIM_SEARCH_RADIUS {
        for dc in -AIM_SEARCH_RADIUS..=AIM_SEARCH_RADIUS {
            let (c, r) = (c0 + dc, r0 + dr);
            if !usable(c, r) {
                continue;
            }
            let d = depth(c, r);
            let dist2 = dc * dc + dr * dr;
            if d > best.0 || (d == best.0 && dist2 < best.1) {
                best = (d, dist2, c, r);
            }
        }
    }
    world.centre(best.2 as usize, best.3 as usize)
}

/// Tracker settings.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TrackerParams {
    /// Pure-pursuit lookahead, metres.
    pub lookahead_m: f64,
    /// Penalty (metres of aim distance) for ending a period within the safety margin.
    pub margin_penalty_m: f64,
    /// Most periods simulated before giving up (0: automatic, 4 per path vertex + 200).
    pub max_periods: usize,
    /// Standard deviation of the position noise per period, metres (0: none).
    pub position_noise_m: f64,
    /// Standard deviation of the heading noise per period, radians (0: none).
    pub heading_noise_rad: f64,
    /// Seed of the noise.
    pub seed: u64,
}

impl Default for TrackerParams {
    fn default() -> Self {
        Self {
            lookahead_m: 0.3,
            margin_penalty_m: 10.0,
            max_periods: 0,
            position_noise_m: 0.0,
            heading_noise_rad: 0.0,
            seed: 0,
        }
    }
}

/// One period's input.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Control {
    /// Start of the period, seconds.
    pub t_s: f64,
    /// Forward speed, metres per second.
    pub speed_m_s: f64,
    /// Turn (turn model) or steering angle (bicycle), radians.
    pub input_rad: f64,
}

/// One pose of the simulated trajectory.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Sample {
    /// Time, seconds.
    pub t_s: f64,
    /// The pose, room metres and radians.
    pub pose: Pose,
}

/// The tracker's output.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Trajectory {
    /// Poses at the start of each period and after the last one (`controls.len() + 1`).
    pub samples: Vec<Sample>,
    /// The input of each period.
    pub controls: Vec<Control>,
    /// Whether the end of the path was reached with every gate passed.
    pub completed: bool,
    /// Gates passed (of `TrackPlan::gates`).
    pub gates_passed: usize,
    /// Periods in which every candidate passed through an impassable cell.
    pub forced_collisions: usize,
}

/// An angle (radians) wrapped into `[-π, π]`.
pub fn wrap_angle(a: f64) -> f64 {
    let t = std::f64::consts::TAU;
    let mut x = a % t;
    if x > std::f64::consts::PI {
        x -= t;
    } else if x < -std::f64::consts::PI {
        x += t;
    }
    x
}

/// Where a tracker is along its plan: the path vertex reached and the gates passed.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct TrackProgress {
    /// Index of the path vertex nearest the car (never decreases).
    pub vertex: usize,
    /// Gates passed (of `TrackPlan::gates`).
    pub gates_passed: usize,
}

/// One period's decision of the tracker.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Decision {
    /// The chosen input (turn or steering angle), radians; 0 when `completed`.
    pub input_rad: f64,
    /// The pose after one period with that input, without noise (room metres).
    pub next: Pose,
    /// The end of the path was reached with every gate passed: no input was chosen.
    pub completed: bool,
    /// Every candidate motion passed through an impassable cell (the input is the best-scored
    /// one anyway).
    pub forced: bool,
    /// The point aimed at, grid frame (cells).
    pub aim: [f64; 2],
    /// Distance from the car to the nearest path vertex within the progress window, cells.
    pub off_path_cells: f64,
}

/// The tracker's per-period rule (see the module documentation), for callers that run the
/// loop themselves from measured poses: a stream session makes one decision per frame.
#[derive(Debug, Clone)]
pub struct Stepper {
    kinematics: Kinematics,
    config: TrackerParams,
    candidates: Vec<f64>,
    mpc: f64,
    step_cells: f64,
    lookahead: f64,
    window: usize,
    substeps: usize,
    escape_periods: usize,
    lock_min: f64,
    lock_max: f64,
}

fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()
}

impl Stepper {
    /// A stepper for cells of `metres_per_cell` metres, after checking the parameters.
    pub fn new(
        metres_per_cell: f64,
        kinematics: &Kinematics,
        config: &TrackerParams,
    ) -> Result<Self, TrackError> {
        kinematics.validate().map_err(TrackError::Invalid)?;
        if !(config.lookahead_m.is_finite() && config.lookahead_m > 0.0) {
            return Err(TrackError::Invalid(format!(
                "lookahead must be positive, got {}",
                config.lookahead_m
            )));
        }
        if !(config.position_noise_m >= 0.0 && config.heading_noise_rad >= 0.0) {
            return Err(TrackError::Invalid("noise deviations must be >= 0".into()));
        }
        if !(metres_per_cell.is_finite() && metres_per_cell > 0.0) {
            return Err(TrackError::Invalid(format!(
                "cell size must be positive, got {metres_per_cell}"
            )));
        }
        let mpc = metres_per_cell;
        let candidates = kinematics.vehicle.candidates();
        let step_cells = kinematics.step_m() / mpc;
        let lookahead = config.lookahead_m / mpc;
        let window = ((2.0 * lookahead.max(step_cells)).ceil() as usize).max(4) + 2;
        // Sub-steps to check a motion for collisions: at most a quarter cell apart.
        let substeps = ((step_cells / 0.25).ceil() as usize).clamp(1, 10_000);
        let lock_min = candidates.first().copied().unwrap_or(0.0);
        let lock_max = candidates.last().copied().unwrap_or(0.0);
        // Periods needed to turn by half a circle at full lock.
        let turn_per_period = {
            let probe = Pose {
                x_m: 0.0,
                y_m: 0.0,
                heading_rad: 0.0,
            };
            let a =
                kinematics
                    .vehicle
                    .step(probe, lock_max, kinematics.speed_m_s, kinematics.period_s);
            a.heading_rad.abs().max(1e-3)
        };
        let escape_periods =
            ((std::f64::consts::PI / turn_per_period).ceil() as usize).clamp(1, 60);
        Ok(Self {
            kinematics: kinematics.clone(),
            config: config.clone(),
            candidates,
            mpc,
            step_cells,
            lookahead,
            window,
            substeps,
            escape_periods,
            lock_min,
            lock_max,
        })
    }

    /// The kinematics the stepper simulates.
    pub fn kinematics(&self) -> &Kinematics {
        &self.kinematics
    }

    /// Decides one period's input from the measured `pose` (room metres), advancing `progress`.
    /// `world` must have the stepper's cell size; `plan` must not be empty.
    pub fn decide(
        &self,
        world: &World,
        plan: &TrackPlan,
        progress: &mut TrackProgress,
        pose: Pose,
    ) -> Decision {
        let kinematics = &self.kinematics;
        let to_cells = |p: Pose| {
            let [x, y] = world.from_metres([p.x_m, p.y_m]);
            (x, y, p.heading_rad)
        };
        let n = plan.points.len().max(1);
        let (x, y, _) = to_cells(pose);
        let window = self.window;
        let mut k = progress.vertex.min(n - 1);
        let mut gate = progress.gates_passed.min(plan.gates.len());
        // Open the current gate when the car is inside its regions and has come near it.
        while gate < plan.gates.len()
            && plan.gates[gate].index <= k + window
            && world.point_regions(x, y) & plan.gates[gate].mask == plan.gates[gate].mask
        {
            gate += 1;
        }
        let limit = if gate < plan.gates.len() {
            plan.gates[gate].index.min(n - 1)
        } else {
            n - 1
        };
        // Progress: the nearest vertex ahead within the window, never past a closed gate.
        let hi = (k + window).min(limit);
        let mut best = (f64::INFINITY, k);
        for j in k..=hi.max(k) {
            let Some(&p) = plan.points.get(j) else { break };
            let d = dist(p, [x, y]);
            if d < best.0 {
                best = (d, j);
            }
        }
        k = best.1;
        progress.vertex = k;
        progress.gates_passed = gate;
        let off_path_cells = best.0;
        if plan.points.is_empty()
            || (gate == plan.gates.len() && k == n - 1 && best.0 <= self.step_cells.max(1.0))
        {
            return Decision {
                input_rad: 0.0,
                next: pose,
                completed: true,
                forced: false,
                aim: [x, y],
                off_path_cells,
            };
        }
        // Aim: the first vertex at least `lookahead` away, capped by the window and the gate.
        let mut j = k;
        while j < hi && dist(plan.points[j], [x, y]) < self.lookahead {
            j += 1;
        }
        let aim = if gate < plan.gates.len() && j >= plan.gates[gate].index {
            plan.gates[gate].aim
        } else {
            plan.points[j]
        };
        // Choose the input: rank the candidates by score, then take the best whose motion
        // stays out of impassable cells (so only the few best are checked for collisions).
        let mut scored: Vec<(f64, f64, f64, Pose)> = Vec::with_capacity(self.candidates.len());
        for &u in &self.candidates {
            let next = kinematics
                .vehicle
                .step(pose, u, kinematics.speed_m_s, kinematics.period_s);
            let (nx, ny, nh) = to_cells(next);
            let d_aim = dist([nx, ny], aim);
            let heading_err = wrap_angle((aim[1] - ny).atan2(aim[0] - nx) - nh).abs();
            let margin = if world.point_blocked(nx, ny) {
                self.config.margin_penalty_m / self.mpc
            } else {
                0.0
            };
            scored.push((d_aim + margin, heading_err, u, next));
        }
        scored.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
        let substeps = self.substeps;
        let collides = |u: f64| {
            (1..=substeps).any(|s| {
                let t = s as f64 / substeps as f64;
                let mid =
                    kinematics
                        .vehicle
                        .step(pose, u, kinematics.speed_m_s, kinematics.period_s * t);
                let (mx, my, _) = to_cells(mid);
                world.point_impassable(mx, my)
            })
        };
        // Prefer motions after which the car can still turn away at full lock one way or the
        // other for half a turn without hitting anything (it cannot stop: the speed is fixed).
        let escapes = |from: Pose| {
            [self.lock_min, self.lock_max].iter().any(|&u| {
                let mut p = from;
                (0..self.escape_periods).all(|_| {
                    let free = (1..=substeps).all(|s| {
                        let t = s as f64 / substeps as f64;
                        let mid = kinematics.vehicle.step(
                            p,
                            u,
                            kinematics.speed_m_s,
                            kinematics.period_s * t,
                        );
                        let (mx, my, _) = to_cells(mid);
                        !world.point_impassable(mx, my)
                    });
                    p = kinematics
                        .vehicle
                        .step(p, u, kinematics.speed_m_s, kinematics.period_s);
                    free
                })
            })
        };
        let safe = scored.iter().find(|c| !collides(c.2) && escapes(c.3));
        let (input_rad, next, forced) = match safe
            .or_else(|| scored.iter().find(|c| !collides(c.2)))
        {
            Some(&(_, _, u, p)) => (u, p, false),
            None => match scored.first() {
                // Every motion hits an obstacle: take the best-scored one and say so.
                Some(&(_, _, u, p)) => (u, p, true),
                None => (
                    0.0,
                    kinematics
                        .vehicle
                        .step(pose, 0.0, kinematics.speed_m_s, kinematics.period_s),
                    true,
                ),
            },
        };
        Decision {
            input_rad,
            next,
            completed: false,
            forced,
            aim,
            off_path_cells,
        }
    }
}

/// Tracks `plan` from `start` (room metres) with the given kinematics.
pub fn track(
    world: &World,
    plan: &TrackPlan,
    start: Pose,
    kinematics: &Kinematics,
    config: &TrackerParams,
) -> Result<Trajectory, TrackError> {
    if plan.points.is_empty() {
        return Err(TrackError::EmptyPlan);
    }
    let stepper = Stepper::new(world.metres_per_cell(), kinematics, config)?;
    let [sx, sy] = world.from_metres([start.x_m, start.y_m]);
    if world.cell_of(sx, sy).is_none() {
        return Err(TrackError::StartOutside {
            x_m: start.x_m,
            y_m: start.y_m,
        });
    }
    let n = plan.points.len();
    let max_periods = if config.max_periods == 0 {
        4 * n + 200
    } else {
        config.max_periods
    };
    let mut noise = SeededNoise::new(config.seed);
    let mut pose = start;
    let mut samples = vec![Sample { t_s: 0.0, pose }];
    let mut controls = Vec::new();
    let mut progress = TrackProgress::default();
    let mut forced = 0usize;
    let mut completed = false;
    for period in 0..max_periods {
        let d = stepper.decide(world, plan, &mut progress, pose);
        if d.completed {
            completed = true;
            break;
        }
        if d.forced {
            forced += 1;
        }
        let mut next = d.next;
        if config.position_noise_m > 0.0 {
            next.x_m += config.position_noise_m * noise.normal();
            next.y_m += config.position_noise_m * noise.normal();
        }
        if config.heading_noise_rad > 0.0 {
            next.heading_rad += config.heading_noise_rad * noise.normal();
        }
        next.heading_rad = wrap_angle(next.heading_rad);
        let t = period as f64 * kinematics.period_s;
        controls.push(Control {
            t_s: t,
            speed_m_s: kinematics.speed_m_s,
            input_rad: d.input_rad,
        });
        // Round trip through the grid frame, as before the stepper existed (bit-identical
        // trajectories).
        let [cx, cy] = world.from_metres([next.x_m, next.y_m]);
        let [xm, ym] = world.to_metres([cx, cy]);
        pose = Pose {
            x_m: xm,
            y_m: ym,
            heading_rad: next.heading_rad,
        };
        samples.push(Sample {
            t_s: t + kinematics.period_s,
            pose,
        });
    }
    Ok(Trajectory {
        samples,
        controls,
        completed,
        gates_passed: progress.gates_passed,
        forced_collisions: forced,
    })
}
