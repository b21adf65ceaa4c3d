//! The Boykov–Kolmogorov main loop: the trees' initial roots (fresh or kept from the last
//! solve), the FIFO of active nodes, the loop of growth, augmentation and adoption, and
//! [`Algorithm::Auto`](super::Algorithm::Auto)'s switch to push-relabel.

use super::{AUTO_PATH_LIMIT, AUTO_WORK_PER_NODE, Engine, NONE, ORPHAN, SolveStats, TERMINAL};
use crate::capacity::Capacity;
use crate::topology::Topology;

impl<T: Topology, C: Capacity> Engine<T, C> {
    pub(super) fn init_fresh(&mut self) {
        self.init_fresh_roots(true);
    }

    /// Copies the user capacities into the residual network and makes every node with a
    /// non-zero terminal residual a root of its tree (active for BK when `activate`).
    pub(super) fn init_fresh_roots(&mut self, activate: bool) {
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
    pub(super) fn init_reuse(&mut self) {
        self.threshold = C::ZERO;
        self.clear_active();
        self.orphans.clear();
        self.reroot_marked();
    }

    /// Re-roots every marked node: at its terminal when its terminal residual exceeds the
    /// threshold (switching trees if needed), as an orphan otherwise; then adopts.
    pub(super) fn reroot_marked(&mut self) {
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
    pub(super) fn set_active(&mut self, i: u32) {
        let state = &mut self.nodes[i as usize];
        if !state.active() {
            state.set_active_flag(true);
            self.active.push_back(i);
        }
    }

    /// Takes the next active node that is still in a tree.
    #[inline]
    pub(super) fn next_active(&mut self) -> u32 {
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
    pub(super) fn clear_active(&mut self) {
        while let Some(i) = self.active.pop_front() {
            self.nodes[i as usize].set_active_flag(false);
        }
    }

    #[inline]
    pub(super) fn set_orphan_rear(&mut self, i: u32) {
        self.nodes[i as usize].parent = ORPHAN;
        self.orphans.push_back(i);
    }

    /// The main loop: grow, augment, adopt, until no active node is left.
    pub(super) fn run(&mut self) {
        self.run_until(None);
    }

    /// The main loop; with `limit = Some((m, l))`, it stops early (returning `false`) once the
    /// augmenting paths total more than `m` arcs and average more than `l`. The state is then
    /// a valid flow with valid trees, and the active queue is empty. Returns `true` when the
    /// solve is complete.
    pub(super) fn run_until(&mut self, limit: Option<(u64, u64)>) -> bool {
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

    /// [`Algorithm::Auto`](super::Algorithm::Auto) from scratch.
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

    /// [`Algorithm::Auto`](super::Algorithm::Auto) continuing from the last solve (BK tree
    /// reuse first).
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
}
