//! The product of the 8-connected grid with a Büchi automaton, searched for a lasso.
//!
//! A product node is `(cell, q)`. Moving to a neighbouring cell `c'` (8-connected; a diagonal
//! step needs both cells beside it free, so the path never cuts an obstacle's corner) costs the
//! Euclidean step length (1 or √2 cells) and takes an automaton transition `q -> q'` whose guard
//! the letter of `c'` satisfies; the letter of a cell is the set of regions containing it. The run
//! starts by reading the start cell's letter from the automaton's initial state. Blocked
//! (inflated) cells are never entered; the start cell must be free.
//!
//! The search:
//!
//! 1. **Prefix**: A* from the start nodes with the consistent heuristic of `heuristic` (a lower
//!    bound through the automaton's remaining obligations). Accepting nodes are popped in order
//!    of their prefix cost, so the first one popped, `p`, has the cheapest prefix of all
//!    accepting nodes reachable from the start.
//! 2. **Cycle**: A* from `p` back to `p` (at least one move) with the octile distance to `p`'s
//!    cell as heuristic: the cheapest cycle through `p`. If `p` lies on no cycle, the prefix
//!    search resumes and the next accepting node is tried.
//!
//! **When no lasso exists** ([`Planner::plan_progress`]): the cheapest path to a reachable node
//! with the fewest obligations left ([`obligations_left`]), if that is fewer than at the start:
//! a mission whose goals are partly closed off still visits the ones the map lets it reach.
//! [`Planner::plan_approach`] instead goes to the reachable cell nearest to cells it cannot
//! reach (a goal closed off), so that the car looks at what closes them off from nearer.
//!
//! **What is optimal.** The prefix is a cheapest path from the start to the chosen accepting
//! node `p`, and cheapest among paths to any accepting node; the cycle is a cheapest cycle
//! through `p`. The total `prefix + cycle` is *not* guaranteed to be the cheapest lasso: another
//! accepting node with a dearer prefix may have a much cheaper cycle (the optimal lasso would
//! need a cycle search from every accepting node). The plan is optimal with respect to grid
//! paths; the car's tracked trajectory is not part of the optimisation.

mod heuristic;

pub use heuristic::{heuristic_fields, octile_transform};

use crate::buchi::Buchi;
use crate::world::World;
use groundnav_core::Deadline;
use serde::Serialize;
use std::cmp::Ordering;
use std::collections::BinaryHeap;
use thiserror::Error;

/// Why no plan was found.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum SearchError {
    /// A proposition of the automaton names no region of the world.
    #[error("the mission mentions `{0}`, which is not a region of the map")]
    UnknownRegion(String),
    /// The start cell is outside the grid or blocked.
    #[error("the start cell ({col}, {row}) is {why}")]
    StartBlocked {
        /// Column.
        col: usize,
        /// Row (0 = north).
        row: usize,
        /// Outside the grid, impassable or within the safety margin.
        why: &'static str,
    },
    /// The start cell's regions already violate the mission.
    #[error("the mission is violated at the start cell (regions: {regions})")]
    StartViolates {
        /// The regions containing the start cell.
        regions: String,
    },
    /// No accepting lasso exists in the product.
    #[error("no path satisfies the mission on this map")]
    NoLasso,
    /// The planner's deadline ([`Planner::set_deadline`]) passed before the search ended.
    #[error("the search stopped at its deadline after {expansions} expansions")]
    DeadlinePassed {
        /// Nodes expanded before it stopped.
        expansions: usize,
    },
}

/// The search polls its deadline once in this many closed nodes.
const DEADLINE_POLL_EVERY: u32 = 1024;

/// One node of the plan: a cell and the automaton state after reading its letter.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct PlanStep {
    /// Column.
    pub col: usize,
    /// Row (0 = north).
    pub row: usize,
    /// Automaton state.
    pub state: usize,
}

/// A lasso plan: `prefix` then `cycle` repeated forever.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Plan {
    /// From the start cell to the accepting node, both included.
    pub prefix: Vec<PlanStep>,
    /// The nodes after the accepting node up to and including it again (at least one); empty
    /// for a plan of [`Planner::plan_progress`], which ends where its prefix does.
    pub cycle: Vec<PlanStep>,
    /// Length of the prefix, cells.
    pub prefix_cost_cells: f64,
    /// Length of the cycle, cells.
    pub cycle_cost_cells: f64,
    /// Product nodes expanded by both searches.
    pub expansions: usize,
    /// Accepting nodes whose cycle search was run.
    pub accepting_nodes_tried: usize,
}

impl Plan {
    /// The cells of the prefix followed by `cycles` repetitions of the cycle.
    pub fn unrolled(&self, cycles: usize) -> Vec<PlanStep> {
        let mut v = self.prefix.clone();
        for _ in 0..cycles {
            v.extend_from_slice(&self.cycle);
        }
        v
    }
}

#[derive(Clone, Copy)]
struct Item {
    f: f32,
    g: f32,
    node: u32,
}
impl PartialEq for Item {
    fn eq(&self, o: &Self) -> bool {
        self.cmp(o) == Ordering::Equal
    }
}
impl Eq for Item {}
impl PartialOrd for Item {
    fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
        Some(self.cmp(o))
    }
}
impl Ord for Item {
    fn cmp(&self, o: &Self) -> Ordering {
        // Max-heap: smaller f first; on ties, larger g (deeper) first.
        o.f.total_cmp(&self.f)
            .then(self.g.total_cmp(&o.g))
            .then(o.node.cmp(&self.node))
    }
}

/// The arrays of one A* search, reused between searches: `mark` holds `2 * generation` for an
/// open node and `2 * generation + 1` for a closed one, so nothing is cleared between runs.
///
/// The arrays are sized to the largest product searched since they were last shrunk: a
/// search of fewer than half as many nodes shrinks them to its own size, so a planner that
/// once searched a large product does not keep its memory for the small ones that follow.
#[derive(Default)]
struct Buffers {
    g: Vec<f32>,
    parent: Vec<u32>,
    mark: Vec<u32>,
    generation: u32,
    heap: BinaryHeap<Item>,
    deadline: Deadline,
    pops: u32,
    /// The deadline passed during the current search: every pop now finds nothing.
    stopped: bool,
}

impl Buffers {
    fn reset(&mut self, n: usize) {
        if self.g.len() < n {
            self.g.resize(n, f32::INFINITY);
            self.parent.resize(n, u32::MAX);
            self.mark.resize(n, 0);
        } else if n < self.g.len() / 2 {
            self.g.truncate(n);
            self.g.shrink_to_fit();
            self.parent.truncate(n);
            self.parent.shrink_to_fit();
            self.mark.truncate(n);
            self.mark.shrink_to_fit();
            self.heap = BinaryHeap::new();
        }
        self.stopped = false;
        self.pops = 0;
        self.generation += 1;
        if self.generation >= u32::MAX / 2 - 1 {
            self.mark.fill(0);
            self.generation = 1;
        }
        self.heap.clear();
    }
    #[inline]
    fn open_gen(&self) -> u32 {
        2 * self.generation
    }
    #[inline]
    fn g_of(&self, v: usize) -> f32 {
        if self.mark[v] >= self.open_gen() {
            self.g[v]
        } else {
            f32::INFINITY
        }
    }
    #[inline]
    fn closed(&self, v: usize) -> bool {
        self.mark[v] == self.open_gen() + 1
    }
    /// Pops the cheapest open node, closes it and returns it with its cost (stale heap
    /// entries are skipped); `None` when the heap is empty.
    /// Once the deadline has passed (polled every [`DEADLINE_POLL_EVERY`] pops), it gives
    /// `None` and sets `stopped`.
    #[inline]
    fn pop_closing(&mut self) -> Option<(u32, f32)> {
        if self.stopped {
            return None;
        }
        self.pops = self.pops.wrapping_add(1);
        if self.pops.is_multiple_of(DEADLINE_POLL_EVERY) && self.deadline.passed() {
            self.stopped = true;
            return None;
        }
        while let Some(Item { g, node: v, .. }) = self.heap.pop() {
            let vu = v as usize;
            if self.closed(vu) || g > self.g[vu] {
                continue;
            }
            self.mark[vu] = self.open_gen() + 1;
            return Some((v, g));
        }
        None
    }
    /// The nodes from the search's root to `v` along the parents, ending at `v`: walking
    /// back from `v`, the path ends before `stop` (not included) or at a node without a
    /// parent (included).
    fn path_to(&self, v: u32, stop: u32) -> Vec<u32> {
        let mut path = vec![v];
        let mut cur = self.parent[v as usize];
        while cur != u32::MAX && cur != stop {
            path.push(cur);
            cur = self.parent[cur as usize];
        }
        path.reverse();
        path
    }
    #[inline]
    fn relax(&mut self, v: usize, g: f32, parent: u32, h: f32) {
        if g < self.g_of(v) && !self.closed(v) {
            self.g[v] = g;
            self.parent[v] = parent;
            self.mark[v] = self.open_gen();
            self.heap.push(Item {
                f: g + h,
                g,
                node: v as u32,
            });
        }
    }
}

/// The product search, with buffers kept between calls (make one and reuse it).
#[derive(Default)]
pub struct Planner {
    prefix: Buffers,
    cycle: Buffers,
    work: Vec<f32>,
}

/// Moves of the 8-connected grid: (dc, dr, cost).
const MOVES: [(isize, isize, f32); 8] = [
    (1, 0, 1.0),
    (-1, 0, 1.0),
    (0, 1, 1.0),
    (0, -1, 1.0),
    (1, 1, std::f32::consts::SQRT_2),
    (1, -1, std::f32::consts::SQRT_2),
    (-1, 1, std::f32::consts::SQRT_2),
    (-1, -1, std::f32::consts::SQRT_2),
];

/// The automaton's transitions tabulated per (state, cell class).
struct Table {
    classes: usize,
    offsets: Vec<u32>,
    targets: Vec<u32>,
    exit_offsets: Vec<u32>,
    exit_targets: Vec<u32>,
}

impl Table {
    fn new(automaton: &Buchi, class_letters: &[u64]) -> Self {
        let classes = class_letters.len();
        let (mut offsets, mut targets) = (vec![0u32], Vec::new());
        let (mut exit_offsets, mut exit_targets) = (vec![0u32], Vec::new());
        for (q, s) in automaton.states.iter().enumerate() {
            for &letter in class_letters {
                for e in &s.edges {
                    if e.guard.satisfied_by(letter) {
                        targets.push(e.to as u32);
                        if e.to != q {
                            exit_targets.push(e.to as u32);
                        }
                    }
                }
                offsets.push(targets.len() as u32);
                exit_offsets.push(exit_targets.len() as u32);
            }
        }
        Self {
            classes,
            offsets,
            targets,
            exit_offsets,
            exit_targets,
        }
    }
    #[inline]
    fn succ(&self, q: usize, class: u32) -> &[u32] {
        let k = q * self.classes + class as usize;
        &self.targets[self.offsets[k] as usize..self.offsets[k + 1] as usize]
    }
    #[inline]
    fn exits(&self, q: usize, class: u32) -> &[u32] {
        let k = q * self.classes + class as usize;
        &self.exit_targets[self.exit_offsets[k] as usize..self.exit_offsets[k + 1] as usize]
    }
}

impl Planner {
    /// A planner with empty buffers.
    pub fn new() -> Self {
        Self::default()
    }

    /// Searches from now on stop with [`SearchError::DeadlinePassed`] once `deadline` has
    /// passed (polled every 1024 closed nodes); [`Deadline::NEVER`] (the default) lets them
    /// run to the end.
    pub fn set_deadline(&mut self, deadline: Deadline) {
        self.prefix.deadline = deadline;
        self.cycle.deadline = deadline;
    }

    /// Bytes held by the search buffers (what a session's planner keeps between frames).
    pub fn buffer_bytes(&self) -> usize {
        [&self.prefix, &self.cycle]
            .iter()
            .map(|b| {
                b.g.capacity() * 4
                    + b.parent.capacity() * 4
                    + b.mark.capacity() * 4
                    + b.heap.capacity() * std::mem::size_of::<Item>()
            })
            .sum::<usize>()
            + self.work.capacity() * 4
    }

    /// Searches the product of `world` and `automaton` for a lasso from cell `start`
    /// (`(col, row)`); see the module documentation for what is optimal.
    pub fn plan(
        &mut self,
        world: &World,
        automaton: &Buchi,
        start: (usize, usize),
    ) -> Result<Plan, SearchError> {
        self.search(world, automaton, start, None)
    }

    /// Like [`Planner::plan`], but the run is already under way: the car stands in cell
    /// `start` and the automaton is in one of `states` *after* reading that cell's letter (as
    /// [`crate::run::MissionRun`] tracks them along the car's trajectory). The plan's first step
    /// is the start cell in one of `states`. States out of range are ignored; none left is
    /// [`SearchError::StartViolates`].
    pub fn plan_from_states(
        &mut self,
        world: &World,
        automaton: &Buchi,
        start: (usize, usize),
        states: &[usize],
    ) -> Result<Plan, SearchError> {
        self.search(world, automaton, start, Some(states))
    }

    /// When no lasso exists ([`SearchError::NoLasso`]), a plan that gets as far as the map
    /// allows. A state's distance is the fewest automaton transitions from it to an accepting
    /// state on letters of at most one region each ([`obligations_left`]: for `F a && F b`,
    /// 2 before either is visited, 1 after one of them, 0 after both). The plan is the
    /// cheapest path from the start nodes (as in [`Planner::plan`], or
    /// [`Planner::plan_from_states`] when `start_states` is given) to a reachable product node
    /// of the smallest distance, if that is smaller than every start state's; its `cycle` is
    /// empty and its `prefix` ends at that node.
    /// [`SearchError::NoLasso`] when no reachable node is nearer acceptance (or a start state
    /// is accepting already); the other errors as [`Planner::plan`].
    ///
    /// A mission on a map that closes some of its goals off (a wall seen from afar that is
    /// not there) then still visits the goals it can reach, and the car sees the rest of the
    /// map from there.
    pub fn plan_progress(
        &mut self,
        world: &World,
        automaton: &Buchi,
        start: (usize, usize),
        start_states: Option<&[usize]>,
    ) -> Result<Plan, SearchError> {
        let product = Product::new(world, automaton, start, start_states)?;
        let q_count = product.q_count;
        let distance = obligations_left(automaton);
        let nearest = product
            .init_targets
            .iter()
            .map(|&q| distance[q as usize])
            .min()
            .unwrap_or(u32::MAX);
        if nearest == 0 || nearest == u32::MAX {
            return Err(SearchError::NoLasso);
        }
        self.cheapest_to_least(&product, nearest, |v| distance[v as usize % q_count])
    }

    /// When no lasso exists, a plan that brings the car nearer cells it cannot reach: the
    /// cheapest path to the reachable product node whose cell is nearest (in octile distance,
    /// obstacles ignored, rounded to whole cells) to a cell of `target` (one flag per cell, as
    /// [`World::index`]), if that is at least `min_gain_cells` (and at least one cell) nearer
    /// than the start cell, or is a cell of `target` itself (however near; not the start's).
    /// Like a plan of [`Planner::plan_progress`], its `cycle` is empty; the start nodes are
    /// as in [`Planner::plan`] or, with `start_states`, [`Planner::plan_from_states`].
    /// [`SearchError::NoLasso`] when no reachable node is nearer by that much, or `target`
    /// has no cell.
    ///
    /// A goal closed off by walls mapped from afar (a glossy floor's mirrored boundary is
    /// mapped nearer than the wall, and recedes as the car comes nearer) is then approached,
    /// and the car sees from nearer whether the walls are there.
    pub fn plan_approach(
        &mut self,
        world: &World,
        automaton: &Buchi,
        start: (usize, usize),
        start_states: Option<&[usize]>,
        target: &[bool],
        min_gain_cells: f64,
    ) -> Result<Plan, SearchError> {
        let product = Product::new(world, automaton, start, start_states)?;
        let cells = world.width() * world.height();
        let mut field: Vec<f32> = (0..cells)
            .map(|i| {
                if target.get(i).copied().unwrap_or(false) {
                    0.0
                } else {
                    f32::INFINITY
                }
            })
            .collect();
        if field.iter().all(|d| d.is_infinite()) {
            return Err(SearchError::NoLasso);
        }
        octile_transform(&mut field, world.width(), world.height());
        let distance: Vec<u32> = field.iter().map(|d| d.round() as u32).collect();
        let at_start = distance[product.start_cell] as f64;
        // Keys of at most `at_start - gain` qualify, and the start's own cell never does; a
        // reachable target cell itself (key 0) always does, however near: entering it is the
        // progress the approach is for (a car one cell from a goal it can enter must not stop
        // there for want of the gain).
        let threshold = (at_start - min_gain_cells.max(1.0)).floor() + 1.0;
        let threshold = if at_start >= 1.0 {
            threshold.max(1.0)
        } else {
            threshold
        };
        if threshold <= 0.0 {
            return Err(SearchError::NoLasso);
        }
        let q_count = product.q_count;
        self.cheapest_to_least(&product, threshold as u32, |v| {
            distance[v as usize / q_count]
        })
    }

    /// Dijkstra over every node reachable from the product's start nodes: the cheapest path
    /// to a node of the least `key` below `threshold` (nodes are closed in order of cost, so
    /// the first one closed at each key is the cheapest of that key), as a plan with an empty
    /// cycle; [`SearchError::NoLasso`] when no node's key is below `threshold`.
    fn cheapest_to_least(
        &mut self,
        product: &Product<'_>,
        threshold: u32,
        key: impl Fn(u32) -> u32,
    ) -> Result<Plan, SearchError> {
        let pre = &mut self.prefix;
        pre.reset(product.cells * product.q_count);
        for &q in &product.init_targets {
            let v = product.node(product.start_cell, q as usize);
            pre.relax(v as usize, 0.0, u32::MAX, 0.0);
        }
        let mut expansions = 0usize;
        let mut nb = Vec::with_capacity(64);
        let mut best: Option<(u32, u32, f32)> = None;
        while let Some((v, g)) = pre.pop_closing() {
            expansions += 1;
            let k = key(v);
            if k < best.map_or(threshold, |b| b.0) {
                best = Some((k, v, g));
            }
            product.neighbours(v, &mut nb);
            for &(u, cost) in &nb {
                pre.relax(u as usize, g + cost, v, 0.0);
            }
        }
        if pre.stopped {
            return Err(SearchError::DeadlinePassed { expansions });
        }
        let (_, v, g) = best.ok_or(SearchError::NoLasso)?;
        let prefix = pre.path_to(v, u32::MAX);
        Ok(Plan {
            prefix: prefix.into_iter().map(|id| product.step(id)).collect(),
            cycle: Vec::new(),
            prefix_cost_cells: g as f64,
            cycle_cost_cells: 0.0,
            expansions,
            accepting_nodes_tried: 0,
        })
    }

    fn search(
        &mut self,
        world: &World,
        automaton: &Buchi,
        start: (usize, usize),
        start_states: Option<&[usize]>,
    ) -> Result<Plan, SearchError> {
        let product = Product::new(world, automaton, start, start_states)?;
        let (w, h, cells, q_count) = (product.w, product.h, product.cells, product.q_count);
        let accepting = &product.accepting;
        let free: Vec<bool> = world.blocked().iter().map(|&b| !b).collect();
        let exits = product.exits();
        let hfield = heuristic_fields(
            accepting,
            &exits,
            product.classes,
            &free,
            w,
            h,
            &mut self.work,
        );
        let n = cells * q_count;
        let start_cell = product.start_cell;
        let pre = &mut self.prefix;
        pre.reset(n);
        for &q in &product.init_targets {
            let v = product.node(start_cell, q as usize);
            let hv = hfield[q as usize * cells + start_cell];
            if hv.is_finite() {
                pre.relax(v as usize, 0.0, u32::MAX, hv);
            }
        }
        let mut expansions = 0usize;
        let mut tried = 0usize;
        let mut nb = Vec::with_capacity(64);
        let target_col_row = |c: usize| ((c % w) as f32, (c / w) as f32);
        while let Some((v, g)) = pre.pop_closing() {
            let vu = v as usize;
            expansions += 1;
            let (c, q) = (vu / q_count, vu % q_count);
            if accepting[q] {
                tried += 1;
                // Cycle search from v back to v.
                let cyc = &mut self.cycle;
                cyc.reset(n);
                let (tx, ty) = target_col_row(c);
                let octile = |c2: usize| {
                    let (x, y) = target_col_row(c2);
                    let (dx, dy) = ((x - tx).abs(), (y - ty).abs());
                    dx.max(dy) + (std::f32::consts::SQRT_2 - 1.0) * dx.min(dy)
                };
                product.neighbours(v, &mut nb);
                for &(u, cost) in &nb {
                    cyc.relax(u as usize, cost, v, octile(u as usize / q_count));
                }
                let mut found = false;
                while let Some((u, gu)) = cyc.pop_closing() {
                    expansions += 1;
                    if u == v {
                        found = true;
                        break;
                    }
                    product.neighbours(u, &mut nb);
                    for &(x, cost) in &nb {
                        cyc.relax(x as usize, gu + cost, u, octile(x as usize / q_count));
                    }
                }
                if cyc.stopped {
                    return Err(SearchError::DeadlinePassed { expansions });
                }
                if found {
                    let steps = |ids: Vec<u32>| ids.into_iter().map(|id| product.step(id));
                    return Ok(Plan {
                        prefix: steps(pre.path_to(v, u32::MAX)).collect(),
                        cycle: steps(cyc.path_to(v, v)).collect(),
                        prefix_cost_cells: g as f64,
                        cycle_cost_cells: cyc.g[vu] as f64,
                        expansions,
                        accepting_nodes_tried: tried,
                    });
                }
            }
            product.neighbours(v, &mut nb);
            for &(u, cost) in &nb {
                let uu = u as usize;
                let hu = hfield[(uu % q_count) * cells + uu / q_count];
                if hu.is_finite() {
                    pre.relax(uu, g + cost, v, hu);
                }
            }
        }
        if pre.stopped {
            return Err(SearchError::DeadlinePassed { expansions });
        }
        Err(SearchError::NoLasso)
    }
}

/// The product of one world and one automaton from one start: what both searches walk.
struct Product<'w> {
    w: usize,
    h: usize,
    cells: usize,
    q_count: usize,
    table: Table,
    classes: &'w [u32],
    blocked: &'w [bool],
    accepting: Vec<bool>,
    start_cell: usize,
    /// The automaton states at the start cell, after reading its letter.
    init_targets: Vec<u32>,
}

impl<'w> Product<'w> {
    fn new(
        world: &'w World,
        automaton: &Buchi,
        start: (usize, usize),
        start_states: Option<&[usize]>,
    ) -> Result<Self, SearchError> {
        let (w, h) = (world.width(), world.height());
        // Letters of the automaton per world class.
        let mut prop_bits = Vec::with_capacity(automaton.propositions.len());
        for p in &automaton.propositions {
            let k = world
                .region_index(p)
                .ok_or_else(|| SearchError::UnknownRegion(p.clone()))?;
            prop_bits.push(k);
        }
        let class_letters: Vec<u64> = world
            .class_masks()
            .iter()
            .map(|&m| {
                prop_bits
                    .iter()
                    .enumerate()
                    .fold(0u64, |l, (i, &k)| l | ((m >> k & 1) << i))
            })
            .collect();
        let (sc, sr) = start;
        if sc >= w || sr >= h {
            return Err(SearchError::StartBlocked {
                col: sc,
                row: sr,
                why: "outside the grid",
            });
        }
        let start_cell = world.index(sc, sr);
        if world.impassable()[start_cell] {
            return Err(SearchError::StartBlocked {
                col: sc,
                row: sr,
                why: "impassable",
            });
        }
        if world.blocked()[start_cell] {
            return Err(SearchError::StartBlocked {
                col: sc,
                row: sr,
                why: "within the safety margin of an obstacle",
            });
        }
        let table = Table::new(automaton, &class_letters);
        let q_count = automaton.states.len();
        let classes = world.classes();
        let init_targets: Vec<u32> = match start_states {
            None => table.succ(automaton.initial, classes[start_cell]).to_vec(),
            Some(states) => {
                let mut v: Vec<u32> = states
                    .iter()
                    .filter(|&&q| q < q_count)
                    .map(|&q| q as u32)
                    .collect();
                v.sort_unstable();
                v.dedup();
                v
            }
        };
        if init_targets.is_empty() {
            return Err(SearchError::StartViolates {
                regions: world
                    .region_names(world.region_masks()[start_cell])
                    .join(", "),
            });
        }
        Ok(Self {
            w,
            h,
            cells: w * h,
            q_count,
            table,
            classes,
            blocked: world.blocked(),
            accepting: automaton.states.iter().map(|s| s.accepting).collect(),
            start_cell,
            init_targets,
        })
    }

    #[inline]
    fn node(&self, c: usize, q: usize) -> u32 {
        (c * self.q_count + q) as u32
    }

    fn step(&self, id: u32) -> PlanStep {
        let c = id as usize / self.q_count;
        PlanStep {
            col: c % self.w,
            row: c / self.w,
            state: id as usize % self.q_count,
        }
    }

    /// `exits[q][class]`: the states other than `q` that `q` moves to on the letter of `class`.
    fn exits(&self) -> Vec<Vec<Vec<u32>>> {
        (0..self.q_count)
            .map(|q| {
                (0..self.table.classes as u32)
                    .map(|c| self.table.exits(q, c).to_vec())
                    .collect()
            })
            .collect()
    }

    /// Successors of product node `v`, with their costs (cells).
    fn neighbours(&self, v: u32, out: &mut Vec<(u32, f32)>) {
        out.clear();
        let (c, q) = (v as usize / self.q_count, v as usize % self.q_count);
        grid_moves(self.w, self.h, self.blocked, c, |c2, cost| {
            for &q2 in self.table.succ(q, self.classes[c2]) {
                out.push((self.node(c2, q2 as usize), cost));
            }
        });
    }
}

/// Calls `visit(c2, cost)` for every move of the planner's grid (`w` x `h` cells, row-major)
/// out of cell `c`: 8-connected, into cells not `blocked`, never cutting a blocked cell's corner;
/// the cost is 1 or √2 cells.
#[inline]
pub fn grid_moves(
    w: usize,
    h: usize,
    blocked: &[bool],
    c: usize,
    mut visit: impl FnMut(usize, f32),
) {
    let (col, row) = ((c % w) as isize, (c / w) as isize);
    for &(dc, dr, cost) in &MOVES {
        let (nc, nr) = (col + dc, row + dr);
        if nc < 0 || nr < 0 || nc >= w as isize || nr >= h as isize {
            continue;
        }
        let c2 = nr as usize * w + nc as usize;
        if blocked[c2] {
            continue;
        }
        if dc != 0
            && dr != 0
            && (blocked[row as usize * w + nc as usize] || blocked[nr as usize * w + col as usize])
        {
            continue;
        }
        visit(c2, cost);
    }
}

/// Per automaton state, the fewest transitions (to another state each) that lead from it to an
/// accepting state on letters of at most one proposition each: the obligations of the mission
/// still open when regions do not overlap (0 for accepting states, `u32::MAX` when no such
/// letters lead to acceptance).
pub fn obligations_left(automaton: &Buchi) -> Vec<u32> {
    let props = automaton.propositions.len().min(63);
    let letters: Vec<u64> = std::iter::once(0)
        .chain((0..props).map(|i| 1u64 << i))
        .collect();
    let mut left: Vec<u32> = automaton
        .states
        .iter()
        .map(|s| if s.accepting { 0 } else { u32::MAX })
        .collect();
    // Bellman–Ford over the automaton's few states: relax until nothing changes.
    let mut changed = true;
    while changed {
        changed = false;
        for (q, state) in automaton.states.iter().enumerate() {
            let best = state
                .edges
                .iter()
                .filter(|e| e.to != q && letters.iter().any(|&l| e.guard.satisfied_by(l)))
                .map(|e| left[e.to].saturating_add(1))
                .min()
                .unwrap_or(u32::MAX);
            if best < left[q] {
                left[q] = best;
                changed = true;
            }
        }
    }
    left
}
