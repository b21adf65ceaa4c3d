//! The Boykov–Kolmogorov algorithm, generic over the graph shape ([`Topology`]) and the
//! capacity type ([`Capacity`]).
//!
//! This follows Boykov and Kolmogorov, "An Experimental Comparison of Min-Cut/Max-Flow
//! Algorithms for Energy Minimization in Vision" (PAMI 2004), and the structure of their
//! reference code (maxflow 3.0x): two search trees grown from the source and the sink, a FIFO
//! of active nodes, augmentation along the path found where the trees touch, and adoption of
//! the orphans an augmentation creates, choosing the new parent with the shortest known
//! distance to its terminal (timestamp `ts` / distance `dist` heuristic). Tree reuse between
//! solves follows Kohli and Torr, "Dynamic Graph Cuts for Efficient Inference in Markov
//! Random Fields" (PAMI 2007), as the reference code's `maxflow(reuse_trees = true)` does.
//!
//! Terminal links are stored as one signed residual per node, `tr_cap = residual(source → i) −
//! residual(i → sink)`: flow that could go source → i → sink directly is pushed at once and
//! counted in the total flow, so at most one of the two residuals is non-zero.

use std::collections::VecDeque;

use crate::capacity::Capacity;
use crate::error::MaxflowError;
use crate::topology::Topology;

mod ibfs;
mod push_relabel;
mod scaling;
pub(crate) mod split;

/// [`Algorithm::Auto`] switches from BK to push-relabel when BK's augmenting paths average
/// more than this many arcs ...
const AUTO_PATH_LIMIT: u64 = 100;
/// ... once their total length exceeds this many arcs per node.
const AUTO_WORK_PER_NODE: u64 = 30;

/// `parent` value of a node in no tree.
const NONE: u32 = u32::MAX;
/// `parent` value of a node attached directly to its terminal.
const TERMINAL: u32 = u32::MAX - 1;
/// `parent` value of a node that lost its parent and waits for adoption.
const ORPHAN: u32 = u32::MAX - 2;
/// Distance of a node whose origin is an orphan.
const INFINITE_DIST: u32 = u32::MAX;

/// Which side of the minimum cut a node is on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Segment {
    /// The source side: the node pays its sink capacity.
    Source,
    /// The sink side: the node pays its source capacity.
    Sink,
}

/// The max-flow algorithm of a solve. Both give the same flow and the same partition.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum Algorithm {
    /// Boykov–Kolmogorov (PAMI 2004), as in the reference code and PyMaxflow. Its reuse
    /// (`maxflow_reuse`) keeps both the flow and the search trees (Kohli–Torr).
    BoykovKolmogorov,
    /// Incremental breadth-first search (Goldberg et al., ESA 2011): breadth-first trees and
    /// labels instead of BK's walk-to-root adoption; shorter augmenting paths. Its reuse
    /// keeps the flow and rebuilds the trees.
    Ibfs,
    /// Boykov–Kolmogorov with capacity scaling (Juan and Boykov, "Capacity Scaling for Graph
    /// Cuts in Vision", ICCV 2007): coarse phases first push flow only along paths whose
    /// every residual exceeds a threshold (divided by 8 each phase), then a final exact BK
    /// phase. Much faster when strong smoothing against weak unary terms forces flow over
    /// long distances. Its reuse keeps the flow and scales again from the largest residual.
    CapacityScaling,
    /// Push-relabel (FIFO, global relabelling every `V` relabels) computes a maximum preflow,
    /// then BK builds the trees. Moves excess in aggregate, so it does not pay the distance
    /// once per source node when flow must be gathered from a whole region. Its reuse keeps
    /// the flow.
    PushRelabel,
    /// Boykov–Kolmogorov, switching to push-relabel (from the flow found so far) when the
    /// augmenting paths turn out long: once they total more than 30 arcs per node and
    /// average more than 100 arcs, the signature of strong smoothing against weak unary
    /// terms. Costs nothing on easy energies. Its reuse starts with BK tree reuse and
    /// switches the same way. The default.
    #[default]
    Auto,
}

/// Counters of one solve, for benchmarks and diagnostics. During a push-relabel phase,
/// `augmentations` counts pushes into sink links, `path_arcs` pushes along arcs and `orphans`
/// relabels.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct SolveStats {
    /// Number of augmenting paths.
    pub augmentations: u64,
    /// Number of orphans processed by adoption.
    pub orphans: u64,
    /// Number of nodes taken from the active queue and grown.
    pub growths: u64,
    /// Total length (in arcs) of the augmenting paths.
    pub path_arcs: u64,
}

/// Bit of [`NodeState::bits`]: the node is in the sink tree (meaningful when it has a parent).
const SINK_BIT: u32 = 1 << 31;
/// Bit of [`NodeState::bits`]: capacities changed since the last solve (tree reuse).
const MARKED_BIT: u32 = 1 << 30;
/// Bit of [`NodeState::bits`]: the node is in the active queue (or is the node being grown).
const ACTIVE_BIT: u32 = 1 << 29;
/// The distance / label part of [`NodeState::bits`].
pub(crate) const DIST_MASK: u32 = ACTIVE_BIT - 1;

/// The search-tree state of one node, kept together because growth and adoption read all of
/// it at once: 16 bytes for 4-byte capacities, so four nodes share a cache line.
#[derive(Debug, Clone, Copy)]
struct NodeState<C> {
    /// Residual source capacity minus residual sink capacity.
    tr_cap: C,
    /// Arc from this node to its parent, or `NONE` / `TERMINAL` / `ORPHAN`.
    parent: u32,
    /// Time at which the distance was computed.
    ts: u32,
    /// Distance to the terminal along the tree (an upper bound when `ts` is old; the IBFS
    /// label), in the low 29 bits, plus the sink, marked and active flags.
    bits: u32,
}

impl<C: Capacity> NodeState<C> {
    const FREE: Self = Self {
        tr_cap: C::ZERO,
        parent: NONE,
        ts: 0,
        bits: 0,
    };

    #[inline]
    fn dist(&self) -> u32 {
        self.bits & DIST_MASK
    }
    #[inline]
    fn set_dist(&mut self, dist: u32) {
        self.bits = (self.bits & !DIST_MASK) | dist.min(DIST_MASK);
    }
    #[inline]
    fn flag(&self, bit: u32) -> bool {
        self.bits & bit != 0
    }
    #[inline]
    fn set_flag(&mut self, bit: u32, on: bool) {
        if on {
            self.bits |= bit;
        } else {
            self.bits &= !bit;
        }
    }
    #[inline]
    fn is_sink(&self) -> bool {
        self.flag(SINK_BIT)
    }
    #[inline]
    fn set_sink(&mut self, on: bool) {
        self.set_flag(SINK_BIT, on);
    }
    #[inline]
    fn marked(&self) -> bool {
        self.flag(MARKED_BIT)
    }
    #[inline]
    fn set_marked(&mut self, on: bool) {
        self.set_flag(MARKED_BIT, on);
    }
    #[inline]
    fn active(&self) -> bool {
        self.flag(ACTIVE_BIT)
    }
    #[inline]
    fn set_active_flag(&mut self, on: bool) {
        self.set_flag(ACTIVE_BIT, on);
    }
}

/// A flow network: user capacities plus the residual state of the last solve.
#[derive(Debug, Clone)]
pub(crate) struct Engine<T, C: Capacity> {
    pub(crate) topo: T,
    /// User capacity of the source link of each node.
    source_cap: Vec<C>,
    /// User capacity of the sink link of each node.
    sink_cap: Vec<C>,
    /// User capacity of each arc.
    arc_cap: Vec<C>,
    nodes: Vec<NodeState<C>>,
    r_cap: Vec<C>,
    /// FIFO of active nodes (each at most once, by the active flag).
    active: VecDeque<u32>,
    orphans: VecDeque<u32>,
    marked_list: Vec<u32>,
    time: u32,
    flow: C::Flow,
    solved: bool,
    stats: SolveStats,
    frontier: ibfs::Frontier,
    /// Residual capacities up to this value count as saturated: zero, except during the
    /// coarse phases of capacity scaling.
    threshold: C,
    push_relabel: push_relabel::PushRelabelState<C>,
}

impl<T: Topology, C: Capacity> Engine<T, C> {
    /// A network with all capacities zero.
    pub(crate) fn new(topo: T) -> Self {
        let n = topo.node_count();
        let m = topo.arc_count();
        Self {
            topo,
            source_cap: vec![C::ZERO; n],
            sink_cap: vec![C::ZERO; n],
            arc_cap: vec![C::ZERO; m],
            nodes: vec![NodeState::FREE; n],
            r_cap: vec![C::ZERO; m],
            active: VecDeque::new(),
            orphans: VecDeque::new(),
            marked_list: Vec::new(),
            time: 0,
            flow: C::FLOW_ZERO,
            solved: false,
            stats: SolveStats::default(),
            frontier: ibfs::Frontier::default(),
            threshold: C::ZERO,
            push_relabel: Default::default(),
        }
    }

    pub(crate) fn node_count(&self) -> usize {
        self.nodes.len()
    }

    pub(crate) fn check_node(&self, node: usize) -> Result<u32, MaxflowError> {
        if node < self.nodes.len() {
            Ok(node as u32)
        } else {
            Err(MaxflowError::NodeOutOfRange {
                node,
                node_count: self.nodes.len(),
            })
        }
    }

    /// The user capacities `(source, sink)` of a node.
    pub(crate) fn terminal_caps(&self, node: u32) -> (C, C) {
        (self.source_cap[node as usize], self.sink_cap[node as usize])
    }

    /// The user capacity of an arc.
    pub(crate) fn arc_cap(&self, arc: u32) -> C {
        self.arc_cap[arc as usize]
    }

    /// Adds to the user capacities of a node's terminal links (either may be negative; only
    /// the difference matters for the cut, the common part adds a constant to the flow).
    pub(crate) fn add_terminal_caps(
        &mut self,
        node: u32,
        add_source: C,
        add_sink: C,
    ) -> Result<(), MaxflowError> {
        let (s, t) = self.terminal_caps(node);
        let overflow = || MaxflowError::CapacityOverflow {
            what: "accumulated terminal capacity",
        };
        let s = s.checked_add(add_source).ok_or_else(overflow)?;
        let t = t.checked_add(add_sink).ok_or_else(overflow)?;
        self.set_terminal_caps(node, s, t)
    }

    /// Sets the terminal capacities of all nodes (slices of the node count, checked by the
    /// caller). Before a solve this validates everything first and then copies, so an error
    /// leaves the capacities unchanged; after a solve it updates node by node for reuse.
    pub(crate) fn set_all_terminal_caps(
        &mut self,
        source: &[C],
        sink: &[C],
    ) -> Result<(), MaxflowError> {
        if self.solved {
            for (i, (&s, &t)) in source.iter().zip(sink).enumerate() {
                self.set_terminal_caps(i as u32, s, t)?;
            }
            return Ok(());
        }
        for (&s, &t) in source.iter().zip(sink) {
            if !s.is_finite() || !t.is_finite() {
                let bad = if s.is_finite() { t } else { s };
                return Err(MaxflowError::InvalidTerminalCapacity {
                    value: format!("{bad:?}"),
                });
            }
            if C::checked_net(s, t).is_none() {
                return Err(MaxflowError::CapacityOverflow {
                    what: "source capacity minus sink capacity",
                });
            }
        }
        self.source_cap.copy_from_slice(source);
        self.sink_cap.copy_from_slice(sink);
        Ok(())
    }

    /// Checks an undirected edge capacity: finite, >= 0 and `2 * cap` representable.
    pub(crate) fn check_symmetric_cap(cap: C) -> Result<(), MaxflowError> {
        if !cap.is_finite() || cap < C::ZERO {
            return Err(MaxflowError::InvalidEdgeCapacity {
                value: format!("{cap:?}"),
            });
        }
        if cap.checked_add(cap).is_none() {
            return Err(MaxflowError::CapacityOverflow {
                what: "edge capacity plus reverse capacity",
            });
        }
        Ok(())
    }

    /// Writes the user capacity of arc `arc` and of its sister directly, before any solve. The
    /// caller has validated the values.
    #[inline]
    pub(crate) fn write_arc_pair_unsolved(&mut self, arc: u32, sister: u32, cap: C, rev_cap: C) {
        debug_assert!(!self.solved);
        self.arc_cap[arc as usize] = cap;
        self.arc_cap[sister as usize] = rev_cap;
    }

    /// Sets the user capacities of a node's terminal links. After a solve, the residual state
    /// is updated so that [`Engine::maxflow_reuse`] can continue from the current flow.
    pub(crate) fn set_terminal_caps(
        &mut self,
        node: u32,
        source: C,
        sink: C,
    ) -> Result<(), MaxflowError> {
        for value in [source, sink] {
            if !value.is_finite() {
                return Err(MaxflowError::InvalidTerminalCapacity {
                    value: format!("{value:?}"),
                });
            }
        }
        C::checked_net(source, sink).ok_or(MaxflowError::CapacityOverflow {
            what: "source capacity minus sink capacity",
        })?;
        let i = node as usize;
        if self.solved {
            let overflow = || MaxflowError::CapacityOverflow {
                what: "residual terminal capacity",
            };
            let add_source = source
                .checked_sub(self.source_cap[i])
                .ok_or_else(overflow)?;
            let add_sink = sink.checked_sub(self.sink_cap[i]).ok_or_else(overflow)?;
            if add_source != C::ZERO || add_sink != C::ZERO {
                self.add_residual_terminal(node, add_source, add_sink)?;
                self.mark(node);
            }
        }
        self.source_cap[i] = source;
        self.sink_cap[i] = sink;
        Ok(())
    }

    /// Sets the user capacities of arc `arc` (`a → b`) and its sister (`b → a`). After a solve,
    /// the flow on the edge is kept where the new capacities allow it and clipped otherwise,
    /// the clipped excess moved to the terminal links (Kohli–Torr reparametrisation).
    pub(crate) fn set_arc_caps(
        &mut self,
        arc: u32,
        cap: C,
        rev_cap: C,
    ) -> Result<(), MaxflowError> {
        for value in [cap, rev_cap] {
            if !value.is_finite() || value < C::ZERO {
                return Err(MaxflowError::InvalidEdgeCapacity {
                    value: format!("{value:?}"),
                });
            }
        }
        let total = cap
            .checked_add(rev_cap)
            .ok_or(MaxflowError::CapacityOverflow {
                what: "edge capacity plus reverse capacity",
            })?;
        let sister = self.topo.sister(arc);
        if self.solved {
            let tail = self.topo.head(sister);
            let head = self.topo.head(arc);
            let overflow = || MaxflowError::CapacityOverflow {
                what: "edge flow after a capacity change",
            };
            // Net flow tail → head: user capacity minus residual.
            let flow = self.arc_cap[arc as usize]
                .checked_sub(self.r_cap[arc as usize])
                .ok_or_else(overflow)?;
            let (r_forward, r_reverse, excess_at, deficit_at, excess) = if flow > cap {
                (C::ZERO, total, tail, head, flow - cap)
            } else if -flow > rev_cap {
                (total, C::ZERO, head, tail, -flow - rev_cap)
            } else {
                let forward = cap.checked_sub(flow).ok_or_else(overflow)?;
                let reverse = rev_cap.checked_add(flow).ok_or_else(overflow)?;
                (forward, reverse, tail, head, C::ZERO)
            };
            if excess > C::ZERO {
                // The node that now receives more than it may send returns the excess to the
                // source; the node that receives less takes it from the sink link.
                self.add_residual_terminal(excess_at, excess, C::ZERO)?;
                self.add_residual_terminal(deficit_at, C::ZERO, excess)?;
                self.flow -= excess.to_flow();
            }
            self.r_cap[arc as usize] = r_forward;
            self.r_cap[sister as usize] = r_reverse;
            self.mark(tail);
            self.mark(head);
        }
        self.arc_cap[arc as usize] = cap;
        self.arc_cap[sister as usize] = rev_cap;
        Ok(())
    }

    /// Adds `add_source` to the residual source link and `add_sink` to the residual sink link
    /// of a node, pushing what can go source → node → sink at once (the reference code's
    /// `add_tweights`).
    fn add_residual_terminal(
        &mut self,
        node: u32,
        mut add_source: C,
        mut add_sink: C,
    ) -> Result<(), MaxflowError> {
        let overflow = || MaxflowError::CapacityOverflow {
            what: "residual terminal capacity",
        };
        let tr = self.nodes[node as usize].tr_cap;
        if tr > C::ZERO {
            add_source = add_source.checked_add(tr).ok_or_else(overflow)?;
        } else {
            add_sink = add_sink.checked_sub(tr).ok_or_else(overflow)?;
        }
        let new_tr = C::checked_net(add_source, add_sink).ok_or_else(overflow)?;
        self.flow += add_source.min_cap(add_sink).to_flow();
        self.nodes[node as usize].tr_cap = new_tr;
        Ok(())
    }

    fn mark(&mut self, node: u32) {
        let state = &mut self.nodes[node as usize];
        if !state.marked() {
            state.set_marked(true);
            self.marked_list.push(node);
        }
    }

    /// Forgets the last solve: the next [`Engine::maxflow_reuse`] starts from scratch.
    pub(crate) fn forget_solution(&mut self) {
        self.solved = false;
        for &node in &self.marked_list {
            self.nodes[node as usize].set_marked(false);
        }
        self.marked_list.clear();
    }

    /// Sets every capacity to zero and forgets the last solve, keeping the allocations.
    pub(crate) fn clear_capacities(&mut self) {
        self.forget_solution();
        self.source_cap.fill(C::ZERO);
        self.sink_cap.fill(C::ZERO);
        self.arc_cap.fill(C::ZERO);
    }

    /// The flow of the last solve (including the constant `Σ min(source, sink)` of the
    /// terminal links), which equals the capacity of the minimum cut.
    pub(crate) fn flow(&self) -> C::Flow {
        self.flow
    }

    pub(crate) fn stats(&self) -> SolveStats {
        self.stats
    }

    pub(crate) fn is_solved(&self) -> bool {
        self.solved
    }

    /// The side of the minimum cut of a node after a solve: `Sink` for the nodes that can still
    /// reach the sink in the residual graph, `Source` for all others. This set is the same for
    /// every maximum flow, so the answer does not depend on the order of the search.
    #[inline]
    pub(crate) fn segment(&self, node: u32) -> Segment {
        let state = &self.nodes[node as usize];
        if state.parent != NONE && state.is_sink() {
            Segment::Sink
        } else {
            Segment::Source
        }
    }

    /// Writes `true` for source-side nodes.
    pub(crate) fn fill_source_mask(&self, out: &mut [bool]) {
        for (flag, state) in out.iter_mut().zip(&self.nodes) {
            *flag = !(state.parent != NONE && state.is_sink());
        }
    }

    /// Solves from scratch with the current user capacities.
    pub(crate) fn maxflow(&mut self) -> C::Flow {
        self.init_fresh();
        self.run();
        self.solved = true;
        self.flow
    }

    /// Solves from scratch with the given algorithm.
    pub(crate) fn solve(&mut self, algorithm: Algorithm) -> C::Flow {
        match algorithm {
            Algorithm::BoykovKolmogorov => self.maxflow(),
            Algorithm::Ibfs => self.maxflow_ibfs(),
            Algorithm::CapacityScaling => self.maxflow_scaled(),
            Algorithm::PushRelabel => self.maxflow_push_relabel(),
            Algorithm::Auto => self.maxflow_auto(),
        }
    }

    /// Continues from the last solve with the given algorithm.
    pub(crate) fn solve_reuse(&mut self, algorithm: Algorithm) -> C::Flow {
        match algorithm {
            Algorithm::BoykovKolmogorov => self.maxflow_reuse(),
            Algorithm::Ibfs => self.maxflow_reuse_ibfs(),
            Algorithm::CapacityScaling => self.maxflow_reuse_scaled(),
            Algorithm::PushRelabel => self.maxflow_reuse_push_relabel(),
            Algorithm::Auto => self.maxflow_reuse_auto(),
        }
    }

    /// Continues from the last solve after capacity changes (Kohli–Torr); solves from scratch
    /// when there is no previous solve.
    pub(crate) fn maxflow_reuse(&mut self) -> C::Flow {
        if !self.solved {
            return self.maxflow();
        }
        self.stats = SolveStats::default();
        self.init_reuse();
        self.run();
        self.flow
    }

    fn init_fresh(&mut self) {
        self.init_fresh_roots(true);
    }

    /// Copies the user capacities into the residual network and makes every node with a
    /// non-zero terminal residual a root of its tree (active for BK when `activate`).
    fn init_fresh_roots(&mut self, activate: bool) {
        self.threshold = C::ZERO;
        self.forget_solution();
        self.stats = SolveStats::default();
        self.clear_active();
        self.orphans.clear();
        self.time = 0;
        self.r_cap.copy_from_slice(&self.arc_cap);
        let mut flow = C::FLOW_ZERO;
        for i in 0..self.nodes.len() {
            let source = self.source_cap[i];
            let sink = self.sink_cap[i];
            flow += source.min_cap(sink).to_flow();
            // Checked when the capacities were set.
            let tr = source - sink;
            let state = &mut self.nodes[i];
            state.tr_cap = tr;
            state.set_active_flag(false);
            state.ts = 0;
            state.set_marked(false);
            if tr > C::ZERO {
                state.set_sink(false);
                state.parent = TERMINAL;
                state.set_dist(1);
            } else if tr < C::ZERO {
                state.set_sink(true);
                state.parent = TERMINAL;
                state.set_dist(1);
            } else {
                state.parent = NONE;
                state.set_dist(0);
            }
            if activate && state.parent == TERMINAL {
                self.set_active(i as u32);
            }
        }
        self.flow = flow;
    }

    /// Re-roots the trees at the nodes whose capacities changed (the reference code's
    /// `maxflow_reuse_trees_init`) and adopts the orphans this creates.
    fn init_reuse(&mut self) {
        self.threshold = C::ZERO;
        self.clear_active();
        self.orphans.clear();
        self.reroot_marked();
    }

    /// Re-roots every marked node: at its terminal when its terminal residual exceeds the
    /// threshold (switching trees if needed), as an orphan otherwise; then adopts.
    fn reroot_marked(&mut self) {
        self.time = self.time.wrapping_add(1);
        let threshold = self.threshold;
        let marked = std::mem::take(&mut self.marked_list);
        for &i in &marked {
            self.nodes[i as usize].set_marked(false);
            self.set_active(i);
            let tr = self.nodes[i as usize].tr_cap;
            if tr <= threshold && -tr <= threshold {
                if self.nodes[i as usize].parent != NONE {
                    self.set_orphan_rear(i);
                }
                continue;
            }
            let to_sink = tr < C::ZERO;
            let state = self.nodes[i as usize];
            if state.parent == NONE || state.is_sink() != to_sink {
                // The node changes tree (or joins one): its old children lose their parent,
                // and neighbours of the other tree that it can now reach become active.
                self.nodes[i as usize].set_sink(to_sink);
                for a in self.topo.arcs(i) {
                    let j = self.topo.head(a);
                    let nj = self.nodes[j as usize];
                    if nj.marked() {
                        continue;
                    }
                    if nj.parent == self.topo.sister(a) {
                        self.set_orphan_rear(j);
                    }
                    let nj = self.nodes[j as usize];
                    if nj.parent != NONE && nj.is_sink() != to_sink {
                        let residual = if to_sink {
                            self.r_cap[self.topo.sister(a) as usize]
                        } else {
                            self.r_cap[a as usize]
                        };
                        if residual > threshold {
                            self.set_active(j);
                        }
                    }
                }
            }
            let time = self.time;
            let state = &mut self.nodes[i as usize];
            state.parent = TERMINAL;
            state.ts = time;
            state.set_dist(1);
        }
        self.marked_list = marked;
        self.marked_list.clear();
        self.adopt_orphans();
    }

    #[inline]
    fn set_active(&mut self, i: u32) {
        let state = &mut self.nodes[i as usize];
        if !state.active() {
            state.set_active_flag(true);
            self.active.push_back(i);
        }
    }

    /// Takes the next active node that is still in a tree.
    #[inline]
    fn next_active(&mut self) -> u32 {
        while let Some(i) = self.active.pop_front() {
            let state = &mut self.nodes[i as usize];
            state.set_active_flag(false);
            if state.parent != NONE {
                return i;
            }
        }
        NONE
    }

    /// Empties the active queue (clearing the flags of the nodes in it).
    fn clear_active(&mut self) {
        while let Some(i) = self.active.pop_front() {
            self.nodes[i as usize].set_active_flag(false);
        }
    }

    #[inline]
    fn set_orphan_rear(&mut self, i: u32) {
        self.nodes[i as usize].parent = ORPHAN;
        self.orphans.push_back(i);
    }

    /// The main loop: grow, augment, adopt, until no active node is left.
    fn run(&mut self) {
        self.run_until(None);
    }

    /// The main loop; with `limit = Some((m, l))`, it stops early (returning `false`) once the
    /// augmenting paths total more than `m` arcs and average more than `l`. The state is then
    /// a valid flow with valid trees, and the active queue is empty. Returns `true` when the
    /// solve is complete.
    fn run_until(&mut self, limit: Option<(u64, u64)>) -> bool {
        let mut current = NONE;
        loop {
            let mut i = current;
            if i != NONE {
                self.nodes[i as usize].set_active_flag(false);
                if self.nodes[i as usize].parent == NONE {
                    i = NONE;
                }
            }
            if i == NONE {
                i = self.next_active();
                if i == NONE {
                    break;
                }
            }
            self.stats.growths += 1;
            let middle = self.grow(i);
            self.time = self.time.wrapping_add(1);
            if middle != NONE {
                // Keep `i` active: it may touch the other tree again after the augmentation.
                self.nodes[i as usize].set_active_flag(true);
                current = i;
                self.augment(middle);
                self.adopt_orphans();
                if let Some((min_path_arcs, path_limit)) = limit {
                    let stats = self.stats;
                    if stats.path_arcs > min_path_arcs
                        && stats.path_arcs > path_limit * stats.augmentations
                    {
                        self.nodes[i as usize].set_active_flag(false);
                        self.clear_active();
                        return false;
                    }
                }
            } else {
                current = NONE;
            }
        }
        true
    }

    /// [`Algorithm::Auto`] from scratch.
    pub(crate) fn maxflow_auto(&mut self) -> C::Flow {
        let work = AUTO_WORK_PER_NODE * self.nodes.len() as u64;
        self.maxflow_switching(work, AUTO_PATH_LIMIT)
    }

    /// BK from scratch, switching to push-relabel once the augmenting paths total more than
    /// `min_path_arcs` arcs and average more than `path_limit`.
    pub(crate) fn maxflow_switching(&mut self, min_path_arcs: u64, path_limit: u64) -> C::Flow {
        self.init_fresh();
        if !self.run_until(Some((min_path_arcs, path_limit))) {
            self.push_relabel_phases();
        }
        self.solved = true;
        self.flow
    }

    /// Runs BK from the current state, switching to push-relabel on long paths.
    pub(crate) fn finish_auto(&mut self) {
        let work = AUTO_WORK_PER_NODE * self.nodes.len() as u64;
        if !self.run_until(Some((work, AUTO_PATH_LIMIT))) {
            self.push_relabel_phases();
        }
    }

    /// [`Algorithm::Auto`] continuing from the last solve (BK tree reuse first).
    pub(crate) fn maxflow_reuse_auto(&mut self) -> C::Flow {
        if !self.solved {
            return self.maxflow_auto();
        }
        self.stats = SolveStats::default();
        self.init_reuse();
        let work = AUTO_WORK_PER_NODE * self.nodes.len() as u64;
        if !self.run_until(Some((work, AUTO_PATH_LIMIT))) {
            self.push_relabel_phases();
        }
        self.flow
    }

    /// Grows the tree of `i` into free neighbours. Returns the arc from the source tree to the
    /// sink tree when the trees touch, `NONE` otherwise.
    #[inline]
    fn grow(&mut self, i: u32) -> u32 {
        let ni = self.nodes[i as usize];
        if !ni.is_sink() {
            for a in self.topo.arcs(i) {
                if self.r_cap[a as usize] > self.threshold {
                    let j = self.topo.head(a);
                    let nj = &mut self.nodes[j as usize];
                    if nj.parent == NONE {
                        nj.set_sink(false);
                        nj.parent = self.topo.sister(a);
                        nj.ts = ni.ts;
                        nj.set_dist(ni.dist() + 1);
                        self.set_active(j);
                    } else if nj.is_sink() {
                        return a;
                    } else if nj.ts <= ni.ts && nj.dist() > ni.dist() {
                        nj.parent = self.topo.sister(a);
                        nj.ts = ni.ts;
                        nj.set_dist(ni.dist() + 1);
                    }
                }
            }
        } else {
            for a in self.topo.arcs(i) {
                let s = self.topo.sister(a);
                if self.r_cap[s as usize] > self.threshold {
                    let j = self.topo.head(a);
                    let nj = &mut self.nodes[j as usize];
                    if nj.parent == NONE {
                        nj.set_sink(true);
                        nj.parent = s;
                        nj.ts = ni.ts;
                        nj.set_dist(ni.dist() + 1);
                        self.set_active(j);
                    } else if !nj.is_sink() {
                        return s;
                    } else if nj.ts <= ni.ts && nj.dist() > ni.dist() {
                        nj.parent = s;
                        nj.ts = ni.ts;
                        nj.set_dist(ni.dist() + 1);
                    }
                }
            }
        }
        NONE
    }

    /// Pushes the bottleneck capacity along source → … → tail(middle) → head(middle) → … →
    /// sink; nodes whose parent arc saturates become orphans.
    ///
    /// The fields are borrowed once as slices, so that the four walks along the path keep
    /// the arrays' addresses and lengths in registers instead of reloading them from `self`
    /// after every store.
    fn augment(&mut self, middle: u32) {
        let topo = &self.topo;
        let r_cap = &mut self.r_cap[..];
        let nodes = &mut self.nodes[..];
        let orphans = &mut self.orphans;
        let threshold = self.threshold;
        let mut path_arcs = 0u64;
        let mut bottleneck = r_cap[middle as usize];
        // Source tree: flow runs parent → child, along the sister of the parent arc.
        let mut i = topo.head(topo.sister(middle));
        loop {
            let a = nodes[i as usize].parent;
            if a == TERMINAL {
                break;
            }
            let r = r_cap[topo.sister(a) as usize];
            if r < bottleneck {
                bottleneck = r;
            }
            path_arcs += 1;
            i = topo.head(a);
        }
        let tr = nodes[i as usize].tr_cap;
        if tr < bottleneck {
            bottleneck = tr;
        }
        // Sink tree: flow runs child → parent, along the parent arc.
        let mut i = topo.head(middle);
        loop {
            let a = nodes[i as usize].parent;
            if a == TERMINAL {
                break;
            }
            let r = r_cap[a as usize];
            if r < bottleneck {
                bottleneck = r;
            }
            path_arcs += 1;
            i = topo.head(a);
        }
        let tr = -nodes[i as usize].tr_cap;
        if tr < bottleneck {
            bottleneck = tr;
        }

        let sister = topo.sister(middle);
        r_cap[sister as usize] += bottleneck;
        r_cap[middle as usize] -= bottleneck;
        let mut i = topo.head(sister);
        loop {
            let a = nodes[i as usize].parent;
            if a == TERMINAL {
                break;
            }
            let s = topo.sister(a);
            r_cap[a as usize] += bottleneck;
            r_cap[s as usize] -= bottleneck;
            let next = topo.head(a);
            if r_cap[s as usize] <= threshold {
                nodes[i as usize].parent = ORPHAN;
                orphans.push_front(i);
            }
            i = next;
        }
        nodes[i as usize].tr_cap -= bottleneck;
        if nodes[i as usize].tr_cap <= threshold {
            nodes[i as usize].parent = ORPHAN;
            orphans.push_front(i);
        }
        let mut i = topo.head(middle);
        loop {
            let a = nodes[i as usize].parent;
            if a == TERMINAL {
                break;
            }
            let s = topo.sister(a);
            r_cap[s as usize] += bottleneck;
            r_cap[a as usize] -= bottleneck;
            let next = topo.head(a);
            if r_cap[a as usize] <= threshold {
                nodes[i as usize].parent = ORPHAN;
                orphans.push_front(i);
            }
            i = next;
        }
        nodes[i as usize].tr_cap += bottleneck;
        if -nodes[i as usize].tr_cap <= threshold {
            nodes[i as usize].parent = ORPHAN;
            orphans.push_front(i);
        }
        self.flow += bottleneck.to_flow();
        self.stats.augmentations += 1;
        self.stats.path_arcs += path_arcs;
    }

    fn adopt_orphans(&mut self) {
        while let Some(i) = self.orphans.pop_front() {
            self.stats.orphans += 1;
            if self.nodes[i as usize].is_sink() {
                self.process_orphan::<true>(i);
            } else {
                self.process_orphan::<false>(i);
            }
        }
    }

    /// Finds a new parent for orphan `i` among its neighbours of the same tree whose origin is
    /// a terminal, preferring the shortest distance; or frees it, orphaning its children and
    /// activating the neighbours that could adopt it later.
    fn process_orphan<const SINK: bool>(&mut self, i: u32) {
        let time = self.time;
        let mut best = NONE;
        let mut best_dist = INFINITE_DIST;
        for a0 in self.topo.arcs(i) {
            // A parent must be able to send flow to `i` (source tree) or receive it (sink).
            let residual = if SINK {
                self.r_cap[a0 as usize]
            } else {
                self.r_cap[self.topo.sister(a0) as usize]
            };
            if residual <= self.threshold {
                continue;
            }
            let first = self.topo.head(a0);
            let nj = self.nodes[first as usize];
            if nj.is_sink() != SINK || nj.parent == NONE {
                continue;
            }
            // Walk to the root (or to a node whose distance is current).
            let mut j = first;
            let mut d: u32 = 0;
            loop {
                let nj = &mut self.nodes[j as usize];
                if nj.ts == time {
                    d = d.saturating_add(nj.dist());
                    break;
                }
                let a = nj.parent;
                d += 1;
                if a == TERMINAL {
                    nj.ts = time;
                    nj.set_dist(1);
                    break;
                }
                if a == ORPHAN {
                    d = INFINITE_DIST;
                    break;
                }
                j = self.topo.head(a);
            }
            if d < INFINITE_DIST {
                if d < best_dist {
                    best = a0;
                    best_dist = d;
                }
                // Record the distances along the path.
                let mut j = first;
                while self.nodes[j as usize].ts != time {
                    let nj = &mut self.nodes[j as usize];
                    nj.ts = time;
                    nj.set_dist(d);
                    d -= 1;
                    j = self.topo.head(nj.parent);
                }
            }
        }
        if best != NONE {
            let ni = &mut self.nodes[i as usize];
            ni.parent = best;
            ni.ts = time;
            ni.set_dist(best_dist + 1);
            return;
        }
        self.nodes[i as usize].parent = NONE;
        for a0 in self.topo.arcs(i) {
            let j = self.topo.head(a0);
            let nj = self.nodes[j as usize];
            if nj.is_sink() != SINK || nj.parent == NONE {
                continue;
            }
            let residual = if SINK {
                self.r_cap[a0 as usize]
            } else {
                self.r_cap[self.topo.sister(a0) as usize]
            };
            if residual > self.threshold {
                self.set_active(j);
            }
            let a = nj.parent;
            if a != TERMINAL && a != ORPHAN && self.topo.head(a) == i {
                self.set_orphan_rear(j);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::reference::{CutProblem, dinic};
    use crate::topology::GridTopology;

    /// Known answer: Dinic. Forcing the switch from BK to push-relabel after the first few
    /// augmentations (as `Algorithm::Auto` does on long paths) gives the same flow and
    /// partition, on grids with strong smoothing.
    #[test]
    fn switching_to_push_relabel_midway_equals_dinic() {
        let mut seed = 12345u64;
        let mut next = |m: u64| {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 33) % m
        };
        for &(w, h, e) in &[(30u32, 20u32, 200u64), (41, 29, 50), (25, 25, 1000)] {
            let n = (w * h) as usize;
            let mut p = CutProblem::new(n);
            let mut g: Engine<GridTopology, i32> = Engine::new(GridTopology::new(w, h));
            for i in 0..n {
                let (s, t) = (next(12) as i64, next(10) as i64);
                p.terminals[i] = (s, t);
                g.set_terminal_caps(i as u32, s as i32, t as i32).unwrap();
            }
            for y in 0..h {
                for x in 0..w {
                    let i = y * w + x;
                    if x + 1 < w {
                        let c = next(e) as i64;
                        p.edges.push((i as usize, i as usize + 1, c, c));
                        g.set_arc_caps(4 * i, c as i32, c as i32).unwrap();
                    }
                    if y + 1 < h {
                        let c = next(e) as i64;
                        p.edges.push((i as usize, (i + w) as usize, c, c));
                        g.set_arc_caps(4 * i + 1, c as i32, c as i32).unwrap();
                    }
                }
            }
            let (flow, segments) = dinic(&p).unwrap();
            for min_path_arcs in [0, 10, 100] {
                let mut solver = g.clone();
                assert_eq!(solver.maxflow_switching(min_path_arcs, 0), flow);
                let got: Vec<Segment> = (0..n as u32).map(|i| solver.segment(i)).collect();
                assert_eq!(
                    got, segments,
                    "{w}x{h} switch after {min_path_arcs} path arcs"
                );
            }
        }
    }
}
