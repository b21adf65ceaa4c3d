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

mod capacities;
mod ibfs;
mod push_relabel;
mod run;
mod scaling;
pub(crate) mod split;
mod trees;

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
}

#[cfg(test)]
mod tests;
