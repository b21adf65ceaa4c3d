//! Max-flow / min-cut for graph-cut segmentation.
//!
//! # What it solves
//!
//! A flow network of nodes with two *terminal links* each (source → node with capacity
//! `cap_source`, node → sink with `cap_sink`) and *edges* between nodes with a capacity in each
//! direction. The minimum cut splits the nodes into a source side and a sink side at the least
//! total capacity: a source-side node pays its `cap_sink`, a sink-side node its `cap_source`,
//! an edge `a → b` its capacity when `a` is on the source side and `b` on the sink side. Binary
//! segmentation energies (unary + submodular pairwise terms) are exactly such cuts. The
//! maximum flow equals the minimum cut's capacity.
//!
//! - [`GraphBuilder`] / [`Graph`]: general sparse graphs (compressed sparse rows).
//! - [`GridGraph`]: the `W x H` 4-connected pixel grid with implicit arcs; the segmentation
//!   use (640x480 = 307,200 nodes, 613,280 edges), with a banded multi-threaded solve.
//! - [`Algorithm`]: Boykov–Kolmogorov, IBFS, BK with capacity scaling, push-relabel, and
//!   `Auto` (the default: BK, switching to push-relabel when its paths turn out long), all on
//!   the same residual network and trees, all giving the same flow and partition.
//! - [`reference`](mod@reference): Dinic's algorithm and brute-force enumeration, the test oracles.
//!
//! # Algorithm
//!
//! Boykov–Kolmogorov (PAMI 2004), following the structure of their reference code
//! (maxflow 3.0x, also the core of PyMaxflow). Two search trees, rooted at the source and the
//! sink, are grown from a FIFO of *active* nodes through arcs with residual capacity. When a
//! source-tree node touches a sink-tree node, the path source → … → sink is augmented by its
//! bottleneck; the nodes whose parent arc (or terminal link) saturated become *orphans*.
//! Adoption then looks, for each orphan, for a new parent in the same tree whose path reaches
//! the terminal, preferring the shortest distance to the terminal (each node carries a
//! timestamp and a distance, refreshed lazily as in the reference code); an orphan with no
//! valid parent leaves its tree, its children become orphans and its neighbours that could
//! adopt it become active again. The solve ends when no active node is left.
//!
//! Terminal links are folded into one signed residual per node (`source residual − sink
//! residual`): whatever can flow source → node → sink directly is counted at once.
//!
//! Two variants share that machinery ([`Algorithm`]):
//!
//! - **IBFS** (Goldberg, Hed, Kaplan, Tarjan, Werneck, ESA 2011): the trees are grown one
//!   breadth-first level at a time, alternating sides, and every tree node carries a label
//!   that strictly decreases towards its root, so adoption needs no walk to the root (a
//!   neighbour of the same tree with a smaller label is a valid parent; otherwise the orphan
//!   is relabelled, or leaves the tree when only unscanned frontier nodes could adopt it).
//!   Paths are 3–4x shorter than BK's; adoption does more work.
//! - **Capacity scaling** (Juan and Boykov, ICCV 2007): BK phases that treat residuals up to
//!   a threshold as saturated (threshold = largest residual / 8, then / 8 per phase, then 0);
//!   the last phase is exact BK from the flow the coarse phases pushed. The trees are kept
//!   from phase to phase (only nodes whose terminal link or arcs become usable are
//!   re-rooted or activated). Its coarse phases still sweep most of the grid, so it loses on
//!   easy energies and wins only when flow must travel far (strong smoothing against weak
//!   unary terms), above all for the second, reused cut of such energies.
//!
//! - **Push-relabel** (Goldberg–Tarjan; FIFO selection, exact global relabelling by a backward
//!   BFS from the sink links every `V / 8` relabels) computes a maximum preflow; the excess
//!   left on nodes that cannot reach the sink is given back to their source links (same cut
//!   function), and BK builds the final trees. It moves excess in aggregate, so it does not
//!   pay the transport distance once per source node: 3–20x faster than BK on the
//!   strong-smoothing energy, 5–10x slower on easy ones.
//! - **Auto** (the default of `maxflow` / `maxflow_reuse`): BK, and once its augmenting
//!   paths total more than 30 arcs per node while averaging more than 100 arcs, push-relabel
//!   from the flow found so far. On easy and moderate energies the switch never fires (BK's
//!   speed); on the strong-smoothing energy it does, within the first fifth of BK's work.
//!
//! **Parallel solve** ([`GridGraph::maxflow_parallel`]): the rows are split into bands solved
//! independently on their own threads without the edges between bands; the union of the band
//! flows is a valid flow and the union of their trees valid trees of the whole grid, so BK
//! (switching like `Auto`) continues from there with the nodes along the band borders active. On the synthetic
//! energies the merge costs well under a millisecond; when flow must cross the borders over
//! long distances (the strong-smoothing energy) the merge does most of the work.
//!
//! **Complexity.** BK's worst case is `O(V E^2 |C|)` (pseudo-polynomial; `|C|` is the min-cut
//! capacity), worse than Dinic's `O(V^2 E)`, but on vision grids it is empirically close to
//! linear and several times faster than push-relabel or Dinic, which is why it is the standard
//! for graph cuts. IBFS is `O(V^2 E)`. Memory is `O(V + E)`: for the grid with `i32`
//! capacities, 16 bytes per node of tree state (four nodes per cache line), 16 bytes per node
//! for the four residual arcs, 24 bytes per node of user capacities (kept so that capacities
//! can be changed after a solve), 1 byte of neighbour mask: about 17.5 MB at 640x480, twice
//! that after a parallel solve (the band engines are kept for reuse).
//!
//! **Where the time goes**: the cost is not the grid size but how far
//! flow has to travel. With weak smoothing nearly every augmenting path has 1–3 arcs and a
//! cut is one sweep over the pixels. When strong smoothing meets weak unary terms, the cut is
//! decided by sums over whole regions, and the excess of half a region may have to be carried
//! across it to the boundary: hundreds of arcs per path, and the time grows by one to two
//! orders of magnitude for augmenting-path methods (push-relabel suffers least). The seed's
//! `k / (Z e^(2Z))` penalty on raw colour distance with `k = 50` is in that regime, and so
//! are rendered frames with `k = 50` for any of the penalties, because their smooth surfaces
//! put the pairwise terms at their maximum almost everywhere.
//!
//! **Which side is reported.** After a solve, the sink-tree nodes are exactly the nodes that
//! can reach the sink in the residual graph; [`Segment::Sink`] is reported for them and
//! [`Segment::Source`] for all others. That set is the same for every maximum flow, so the
//! partition does not depend on processing order: a fresh solve, a reused solve and Dinic all
//! report the same partition (the minimum cut with the largest source side).
//!
//! # Capacity type and epsilon policy
//!
//! The solver is generic over [`Capacity`]: `i32`, `i64`, `f32`, `f64`.
//!
//! - **`i32` is the recommended type** for image grids. Integer arithmetic is exact, so the
//!   flow equals the cut capacity exactly and results are reproducible; 4-byte capacities
//!   keep the grid's arcs in 4.9 MB at 640x480, and integer comparisons are the cheapest.
//!   Convert floating energies once with a [`Quantizer`] (`round(value * scale)`, clamped to
//!   `±i32::MAX / 2` so that `cap + rev_cap` and `cap_source − cap_sink` cannot overflow).
//!   With a scale of 1000 units per energy unit, the quantisation error of each term is below
//!   0.0005 — far below the noise of log-likelihood unary terms. The total flow is summed in
//!   `i64` (`i128` for `i64` capacities). Sums that would overflow are rejected with
//!   [`MaxflowError::CapacityOverflow`] when the capacity is set, never during a solve: the
//!   residuals of an edge always sum to `cap + rev_cap`, and a terminal residual only shrinks
//!   during augmentation.
//! - **Floats** need no epsilon for termination: a residual is usable when it is `> 0`, and
//!   the arc that determines a path's bottleneck becomes exactly `0.0` (`x - x == 0`), while
//!   every other arc on the path keeps a strictly positive residual (`x - y > 0` for
//!   `x > y` in IEEE arithmetic with gradual underflow). Each augmentation therefore
//!   saturates at least one arc, as with integers. The cost of floats is rounding: the
//!   reported flow and the capacity of the returned cut agree only to about `1e-6` relative
//!   (`f32`) / `1e-14` (`f64`), and nearly-tied cuts may be decided by rounding. NaN and
//!   infinite capacities are rejected.
//!
//! Negative terminal capacities are allowed (only `cap_source − cap_sink` matters for the
//! cut; the common part is a constant included in the flow, possibly negative). Edge
//! capacities must be `>= 0` (the energy must be submodular).
//!
//! # Reusing work between cuts
//!
//! The segmentation pipeline cuts the same grid twice with new unary terms. Two levels of
//! reuse are offered:
//!
//! 1. **Structure.** A [`GridGraph`] (or [`Graph`]) keeps its allocations; setting new
//!    capacities and calling `maxflow()` again solves from scratch without allocating
//!    ([`GridGraph::clear`] zeroes everything first if needed).
//! 2. **Flow and trees** (Kohli–Torr, "Dynamic Graph Cuts", PAMI 2007; the reference code's
//!    `reuse_trees`). After a solve, `set_tweights` / `set_edge` update the *residual*
//!    network in place: a terminal change `(Δsource, Δsink)` is added to the node's residual
//!    terminal links (flow that fits through both is pushed at once; a decrease below the
//!    flow already sent is a negative residual, turned into the opposite terminal link plus a
//!    constant — the reparametrisation of Kohli–Torr). An edge whose new capacity is below
//!    the flow it carries is clipped to that capacity, and the clipped excess `e` is given
//!    back through the terminal links of its two ends (`+e` source residual at the tail, `+e`
//!    sink residual at the head, flow `− e`), which leaves the cut function unchanged. The
//!    changed nodes are marked; `maxflow_reuse()` re-roots each marked node at its terminal
//!    (or orphans it when its terminal residual is zero), orphans the children of nodes that
//!    changed tree, adopts, and continues the main loop with the marked nodes active. Flow on
//!    all other edges, and the trees elsewhere, are kept. The result equals a fresh solve
//!    (tested), and the reported partition is identical (see "Which side is reported").
//!
//! # Speed
//!
//! What a cut costs depends on the energy (how far flow must travel) more than on the grid
//! size; see "Where the time goes". Measured times of the algorithms on the benchmark
//! energies (`benches/energy/mod.rs`) and on rendered frames are in `docs/benchmarks.md` at the
//! repository root (`cargo bench -p groundnav-maxflow --bench grid_cut`; the `cut_timing` and
//! `real_frames` tools of `tools/`).
//!
//! # Example
//!
//! ```
//! use groundnav_maxflow::{GridEdge, GridGraph, Segment};
//! let (w, h) = (4, 3);
//! let mut g = GridGraph::<i32>::new(w, h)?;
//! for y in 0..h {
//!     for x in 0..w {
//!         // Left half prefers the source, right half the sink.
//!         let (s, t) = if x < w / 2 { (10, 0) } else { (0, 10) };
//!         g.set_tweights(x, y, s, t)?;
//!         if x + 1 < w { g.set_symmetric_edge(x, y, GridEdge::Right, 1)?; }
//!         if y + 1 < h { g.set_symmetric_edge(x, y, GridEdge::Down, 1)?; }
//!     }
//! }
//! assert_eq!(g.maxflow(), 3); // the three edges across the middle
//! assert_eq!(g.segment(1, 0)?, Segment::Source);
//! assert_eq!(g.segment(2, 0)?, Segment::Sink);
//! // Second cut: make the top-right pixel prefer the source, continue from the first flow.
//! g.set_tweights(3, 0, 10, 0)?;
//! let reused = g.maxflow_reuse();
//! assert_eq!(reused, g.clone().maxflow());
//! # Ok::<(), groundnav_maxflow::MaxflowError>(())
//! ```
#![warn(missing_docs)]

mod capacity;
mod engine;
mod error;
mod graph;
mod grid;
pub mod reference;
mod topology;

pub use capacity::{Capacity, Quantizer};
pub use engine::{Algorithm, Segment, SolveStats};
pub use error::MaxflowError;
pub use graph::{EdgeId, Graph, GraphBuilder};
pub use grid::{GridEdge, GridGraph};
