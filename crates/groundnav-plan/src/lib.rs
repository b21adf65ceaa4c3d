//! LTL missions for groundnav: from a formula over named regions of a map to control inputs
//! for the car.
//!
//! ```text
//! "[]<> s && <> g1 && [] !obs" ─► ltl::parse ─► ltl::nnf ─► buchi::translate (GPVW tableau,
//!     degeneralisation, simplification) ─► search::Planner (A* over grid × automaton:
//!     prefix + cycle) ─► control::track (turn model or bicycle) ─► report::ScenarioReport
//! ```
//!
//! # Modules
//!
//! - [`ltl`]: the formula tree, the parser (the report's `[]`, `<>`, `U`, `N`, `&&`, `||`, `!`
//!   and the aliases `G`, `F`, `X`, `R`, `W`, `->`, `<->`, `true`, `false`; Spot's precedence:
//!   unary operators tightest, then `U`/`R`/`W` (right-associative), then `&&`, then `||`, then
//!   `->`/`<->` (right-associative); errors carry the 1-based column), negation normal form, and
//!   a direct evaluator on lasso words `u v^ω` (the reference semantics of the tests).
//! - [`buchi`]: translation to a Büchi automaton: the tableau of Gerth, Peled, Vardi and Wolper
//!   to a generalised Büchi automaton, counter degeneralisation (skipping every set a node is
//!   in), then removal of unreachable states and of states that cannot reach an accepting
//!   cycle, merging of parallel transitions into one guard (a disjunction of cubes, simplified),
//!   and merging of bisimilar states. DOT and JSON export. Sizes: `G F p`, `F G p`, `G(p -> F q)`
//!   2 states; `F(a && F(b && F c))` 4; `F g1 && ... && F gn && G !obs` 2^n; the seed mission 9.
//! - [`world`]: the grid (from an [`groundnav_core::grid::OccupancyGrid`], whose occupied and
//!   unknown cells are impassable, or from a scenario file like `shared/scenarios/seed-map.json`),
//!   named regions (rectangles, polygons, cell lists, PNG masks), obstacle inflation by a safety
//!   margin (Euclidean, cells), per-cell region bitmasks, and an optional exact clearance for
//!   point checks (the distance from a point to each obstacle cell's square, in cells).
//! - [`search`]: the product of the 8-connected grid (Euclidean step costs, no corner cutting)
//!   with the automaton, searched by A* for a lasso.
//! - [`mission`]: a parsed mission and the diagnosis of failures (unknown region with its
//!   column, unreachable region, the smallest failing set of top-level conjuncts).
//! - [`control`]: the report's kinematics (each period `tau`: turn by a bounded angle, then
//!   `x += tau v cos`, `y += tau v sin`) and a bicycle model (wheelbase, steering limit; the
//!   default for the real car), a pure-pursuit choice among candidate inputs that rejects
//!   motions through impassable cells, optional seeded noise.
//! - [`run`]: the automaton run along the car's real trajectory (for replanning from where the
//!   car is, and for knowing when it may stop).
//! - [`report`]: runs a whole scenario and measures what the *trajectory* did (regions entered
//!   in order, length, collisions, timings); [`render`] draws it as a PNG.
//!
//! # Semantics
//!
//! A grid cell satisfies proposition `p` when it lies in region `p`. A plan is an infinite
//! sequence of cells, one per move; its word is the sequence of the cells' region sets, the
//! first letter being the start cell's. The car never stays in place on the grid (there are no
//! self-loops), so "stay in `a` forever" holds only if `a` has at least two adjacent free cells.
//!
//! # What is optimal
//!
//! - The **prefix** is a cheapest path (sum of Euclidean step lengths, cells) from the start to
//!   the accepting product node it ends in, and no accepting product node is cheaper to reach:
//!   A* pops accepting nodes in order of prefix cost, with a consistent heuristic (an
//!   obstacle-free lower bound through the automaton's remaining transitions, see
//!   [`search::heuristic_fields`]).
//! - The **cycle** is a cheapest cycle through that accepting node.
//! - The **total** (prefix + cycle, or prefix + k cycles) is *not* guaranteed minimal: a
//!   dearer prefix to another accepting node may have a cheaper cycle. If the first accepting
//!   node lies on no cycle, the next cheapest is tried, so a lasso is found whenever one exists.
//! - Optimality is over grid paths through free (non-inflated) cells; the tracked trajectory
//!   is not optimised, only checked (it must pass the plan's region gates and never enter an
//!   impassable cell).
//!
//! # Example
//!
//! ```
//! use groundnav_plan::mission::Mission;
//! use groundnav_plan::search::Planner;
//! use groundnav_plan::world::{Region, RegionShape, World};
//!
//! let goal = Region {
//!     name: "goal".into(),
//!     shape: RegionShape::Rect { x: 7.0, y: 0.0, width: 0.0, height: 0.0 },
//!     impassable: false,
//! };
//! let world = World::new(10, 4, 0.1, [0.0, 0.0], vec![false; 40], vec![goal], 0.0).unwrap();
//! let mission = Mission::parse("<> goal").unwrap();
//! let plan = mission.plan(&mut Planner::new(), &world, (0, 0)).unwrap();
//! // 3 diagonal and 4 straight steps from the north-west corner to cell (7, row 3).
//! assert!((plan.prefix_cost_cells - (4.0 + 3.0 * 2f64.sqrt())).abs() < 1e-4);
//! ```
#![warn(missing_docs)]

pub mod buchi;
pub mod control;
mod graph;
pub mod ltl;
pub mod mission;
pub mod render;
pub mod report;
pub mod run;
pub mod search;
pub mod world;

pub use control::{
    Kinematics, Pose, Stepper, TrackPlan, TrackProgress, TrackerParams, Vehicle, wrap_angle,
};
pub use mission::{Mission, MissionError};
pub use report::{RunParams, ScenarioReport, StageTimings, run_scenario};
pub use run::{MissionRun, RunStep};
pub use search::{Plan, PlanStep, Planner, SearchError};
pub use world::{Clearance, Region, RegionShape, Scenario, World, WorldError, inflate};
