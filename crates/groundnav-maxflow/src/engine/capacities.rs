//! Setting and changing the user capacities of the network: before a solve they are only
//! stored; after one, the residual network is updated in place (Kohli–Torr) and the changed
//! nodes are marked for [`Engine::maxflow_reuse`].

use super::Engine;
use crate::capacity::Capacity;
use crate::error::MaxflowError;
use crate::topology::Topology;

impl<T: Topology, C: Capacity> Engine<T, C> {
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
    pub(super) fn add_residual_terminal(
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

    pub(super) fn mark(&mut self, node: u32) {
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
}
