//! The signal graph: blocks as nodes, direct-feedthrough connections as edges. Its
//! topological order is the evaluation order, computed once. A cycle is an algebraic
//! loop: its strongly connected component is evaluated as one unit, with a few "torn"
//! connections whose values Newton's method finds (see `System::solve_loop`).
//!
//! A block whose ports have several stages ([`crate::block::Port::stage`]) is one node
//! per stage, each depending on the one before; the order then names it once per stage.
//!
//! A cycle of block nodes need not be a cycle of signals: a vehicle's speed goes to a
//! driver whose brake torque comes back into the vehicle, but only into its wheel torque,
//! not its speed. Such a component is ordered by its outputs
//! ([`crate::block::Block::output_reads`]): each output after the outputs that feed the
//! inputs it reads, and a block evaluated once per run of its outputs in that order (the
//! vehicle, the driver, the vehicle again), with nothing torn and nothing to solve for.
//! Only a cycle of outputs is an algebraic loop.

use std::collections::{BTreeMap, BTreeSet};

use crate::block::ALL_STAGES;
use petgraph::algo::{kosaraju_scc, tarjan_scc, toposort};
use petgraph::graph::{DiGraph, NodeIndex};

/// A connection as the graph sees it: source block/output to target block/input.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Edge {
    /// Index of the source block in the system.
    pub from_block: usize,
    /// Index of the output among the source block's outputs.
    pub from_port: usize,
    /// Index of the target block in the system.
    pub to_block: usize,
    /// Index of the input among the target block's inputs.
    pub to_port: usize,
    /// Stage of the source output.
    pub from_stage: u8,
    /// Stage of the target input.
    pub to_stage: u8,
}

/// One output of a block as the ordering of a cycle sees it: its stage and the inputs (by
/// index among the block's) that it reads.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct OutputReads {
    /// Its stage ([`crate::block::Port::stage`]).
    pub stage: u8,
    /// The feedthrough inputs it reads.
    pub inputs: Vec<usize>,
}

/// Marks the edge from one stage of a block to its next: never torn.
const STAGE_EDGE: usize = usize::MAX;

/// An algebraic loop in the evaluation plan: `order[range]` are its blocks, in an order
/// that is a valid evaluation order once the `torn` connections read guessed values.
#[derive(Debug, Clone)]
pub struct LoopPlan {
    /// Positions of the loop's block evaluations in [`Plan::order`].
    pub range: std::ops::Range<usize>,
    /// The connections whose inputs read Newton's guesses.
    pub torn: Vec<Edge>,
}

/// Evaluation order of all blocks, with the algebraic loops marked.
#[derive(Debug, Clone, Default)]
pub struct Plan {
    /// Block indices in evaluation order, a block with several stages once per stage.
    pub order: Vec<usize>,
    /// Per place in `order`: the stage of the block it evaluates, or [`ALL_STAGES`] where
    /// the block is evaluated once per run of its outputs (a cyclic component ordered
    /// output by output).
    pub stages: Vec<u8>,
    /// The algebraic loops, in order.
    pub loops: Vec<LoopPlan>,
}

/// The evaluation plan: components of the feedthrough graph in topological order; a
/// component with a cycle becomes a loop whose back edges (of a depth-first search, so
/// that removing them leaves it acyclic) are torn. `stages[b]` is the number of stages of
/// block `b` (1 for most); `reads_of(b)` what block `b`'s outputs read, asked only for the
/// blocks of a cycle (see the module doc).
pub fn evaluation_plan(
    stages: &[u8],
    feedthrough_edges: &[Edge],
    reads_of: &dyn Fn(usize) -> Vec<OutputReads>,
) -> Plan {
    let mut g: DiGraph<usize, Edge> = DiGraph::with_capacity(stages.len(), feedthrough_edges.len());
    // first[b]: the node of stage 0 of block b; its later stages follow it.
    let mut first = Vec::with_capacity(stages.len());
    for (b, &n) in stages.iter().enumerate() {
        first.push(g.add_node(b));
        for s in 1..n.max(1) {
            let node = g.add_node(b);
            let stage_edge = Edge {
                from_block: b,
                from_port: STAGE_EDGE,
                to_block: b,
                to_port: STAGE_EDGE,
                from_stage: s - 1,
                to_stage: s,
            };
            g.add_edge(NodeIndex::new(node.index() - 1), node, stage_edge);
        }
    }
    let node = |b: usize, s: u8| NodeIndex::new(first[b].index() + usize::from(s.min(stages[b].max(1) - 1)));
    for e in feedthrough_edges {
        g.add_edge(node(e.from_block, e.from_stage), node(e.to_block, e.to_stage), *e);
    }
    // Stages are few (u8 ports): the node's offset from its block's first.
    let stage_of = |n: NodeIndex| (n.index() - first[g[n]].index()) as u8;
    let mut plan = Plan::default();
    let place = |plan: &mut Plan, n: NodeIndex| {
        plan.order.push(g[n]);
        plan.stages.push(stage_of(n));
    };
    if let Ok(order) = toposort(&g, None) {
        order.into_iter().for_each(|n| place(&mut plan, n));
        return plan;
    }
    // tarjan_scc lists components in reverse topological order.
    let mut components = tarjan_scc(&g);
    components.reverse();
    for mut scc in components {
        let single = scc.len() == 1 && g.find_edge(scc[0], scc[0]).is_none();
        if single {
            place(&mut plan, scc[0]);
            continue;
        }
        scc.sort_by_key(|n| g[*n]);
        if let Some(passes) = order_by_outputs(&g, &scc, &first, stages, reads_of) {
            plan.stages.extend(passes.iter().map(|_| ALL_STAGES));
            plan.order.extend(passes);
            continue;
        }
        let torn = back_edges(&g, &scc);
        let start = plan.order.len();
        order_without(&g, &scc, &torn).into_iter().for_each(|n| place(&mut plan, n));
        plan.loops.push(LoopPlan { range: start..plan.order.len(), torn });
    }
    plan
}

/// Every block once, in the order data flows through all connections, whether they feed
/// through or not: the strongly connected components of the block graph in topological
/// order, the blocks of one component by their last place in the evaluation `order`. Mode
/// checks at an event go in this order, so a block whose input is not direct feedthrough
/// (a phase scheduler triggered by a gear command; evaluated anywhere before its
/// consumers) is still checked after the block that drives it.
pub fn data_flow_order(connections: &[(usize, usize)], order: &[usize]) -> Vec<usize> {
    let n_blocks = order.iter().copied().max().map_or(0, |b| b + 1);
    let mut rank = vec![0; n_blocks];
    for (k, &b) in order.iter().enumerate() {
        rank[b] = k;
    }
    let mut g: DiGraph<usize, ()> = DiGraph::with_capacity(n_blocks, connections.len());
    for b in 0..n_blocks {
        g.add_node(b);
    }
    for &(from, to) in connections {
        g.add_edge(NodeIndex::new(from), NodeIndex::new(to), ());
    }
    // kosaraju_scc lists components in reverse topological order; unlike petgraph's
    // tarjan_scc it does not recurse, so a chain of 100 000 blocks does not overflow the stack.
    let mut flow = Vec::with_capacity(n_blocks);
    for mut scc in kosaraju_scc(&g).into_iter().rev() {
        scc.sort_by_key(|n| rank[n.index()]);
        flow.extend(scc.into_iter().map(|n| n.index()));
    }
    flow
}

/// The evaluation of a cyclic component `scc` (block nodes sorted by block; `first[b]` the
/// node of block b's stage 0) output by output, if its outputs form no cycle: the blocks
/// in the order their outputs can be computed, a block once per run of its outputs, and
/// each block last after all of its inputs from the component are current (so that its
/// final evaluation, where a sampled block latches, sees them all). Kahn's algorithm,
/// staying with the block it is at while that has outputs ready and going on with the
/// lowest-numbered block that has otherwise, keeps the runs few and the order
/// deterministic. `None` for a true algebraic loop.
fn order_by_outputs(
    g: &DiGraph<usize, Edge>,
    scc: &[NodeIndex],
    first: &[NodeIndex],
    stages: &[u8],
    reads_of: &dyn Fn(usize) -> Vec<OutputReads>,
) -> Option<Vec<usize>> {
    /// Stands for "the block with all its inputs": ordered after every source of them.
    const COMPLETE: usize = usize::MAX;
    let stage_of = |n: NodeIndex| n.index() - first[g[n]].index();
    let in_component: BTreeSet<NodeIndex> = scc.iter().copied().collect();
    let mut reads: BTreeMap<usize, Vec<OutputReads>> = BTreeMap::new();
    // The component's outputs: those of its blocks whose stage's node is in it (later
    // stages clamped to the last node, as the graph has them), and one COMPLETE each.
    let mut outputs: Vec<(usize, usize)> = Vec::new();
    for &n in scc {
        let b = g[n];
        let last = usize::from(stages[b].max(1) - 1);
        let mut new_block = false;
        let block_reads = reads.entry(b).or_insert_with(|| {
            new_block = true;
            reads_of(b)
        });
        for (o, r) in block_reads.iter().enumerate() {
            if usize::from(r.stage).min(last) == stage_of(n) {
                outputs.push((b, o));
            }
        }
        if new_block {
            outputs.push((b, COMPLETE));
        }
    }
    let index_of: BTreeMap<(usize, usize), usize> = outputs.iter().enumerate().map(|(k, &p)| (p, k)).collect();
    // Source output -> each output of the target that reads the connection's input.
    let mut successors: Vec<Vec<usize>> = vec![Vec::new(); outputs.len()];
    let mut pending = vec![0usize; outputs.len()];
    for &n in scc {
        for e in g.edges_directed(n, petgraph::Direction::Incoming) {
            let edge = e.weight();
            if edge.to_port == STAGE_EDGE || !in_component.contains(&petgraph::visit::EdgeRef::source(&e)) {
                continue;
            }
            let Some(&from) = index_of.get(&(edge.from_block, edge.from_port)) else { continue };
            let readers = reads[&edge.to_block].iter().enumerate().filter(|(_, r)| r.inputs.contains(&edge.to_port));
            for to in readers.map(|(o, _)| o).chain([COMPLETE]).filter_map(|o| index_of.get(&(edge.to_block, o))) {
                successors[from].push(*to);
                pending[*to] += 1;
            }
        }
    }
    let mut ready: BTreeSet<(usize, usize)> =
        (0..outputs.len()).filter(|&k| pending[k] == 0).map(|k| outputs[k]).collect();
    let mut passes: Vec<usize> = Vec::new();
    let mut done = 0;
    loop {
        let same_block = passes.last().and_then(|&b| ready.range((b, 0)..=(b, COMPLETE)).next().copied());
        let Some(next) = same_block.or_else(|| ready.first().copied()) else { break };
        ready.remove(&next);
        done += 1;
        if passes.last() != Some(&next.0) {
            passes.push(next.0);
        }
        for &to in &successors[index_of[&next]] {
            pending[to] -= 1;
            if pending[to] == 0 {
                ready.insert(outputs[to]);
            }
        }
    }
    (done == outputs.len()).then_some(passes)
}

/// Back edges of a depth-first search restricted to `scc`.
fn back_edges(g: &DiGraph<usize, Edge>, scc: &[NodeIndex]) -> Vec<Edge> {
    #[derive(Clone, Copy, PartialEq)]
    enum Mark {
        New,
        OnStack,
        Done,
    }
    let mut mark: Vec<Mark> = vec![Mark::New; g.node_count()];
    let mut torn = Vec::new();
    for &root in scc {
        if mark[root.index()] != Mark::New {
            continue;
        }
        // Iterative DFS: (node, its out-edges within the component, next edge index).
        let edges_of = |n: NodeIndex| -> Vec<(NodeIndex, Edge)> {
            let mut v: Vec<(NodeIndex, Edge)> = g
                .edges(n)
                .filter(|e| scc.contains(&petgraph::visit::EdgeRef::target(e)))
                .map(|e| (petgraph::visit::EdgeRef::target(&e), *e.weight()))
                .collect();
            v.sort_by_key(|(t, e)| (g[*t], e.to_port));
            v
        };
        let mut stack = vec![(root, edges_of(root), 0usize)];
        mark[root.index()] = Mark::OnStack;
        while let Some((node, edges, next)) = stack.last_mut() {
            if *next == edges.len() {
                mark[node.index()] = Mark::Done;
                stack.pop();
                continue;
            }
            let (target, edge) = edges[*next];
            *next += 1;
            match mark[target.index()] {
                // A stage edge cannot be torn (there is no signal to guess): tear what
                // comes into its source from inside the component.
                Mark::OnStack if edge.to_port == STAGE_EDGE => {
                    for e in g.edges_directed(*node, petgraph::Direction::Incoming) {
                        let from = petgraph::visit::EdgeRef::source(&e);
                        if scc.contains(&from) && e.weight().to_port != STAGE_EDGE && !torn.contains(e.weight()) {
                            torn.push(*e.weight());
                        }
                    }
                }
                Mark::OnStack => torn.push(edge),
                Mark::New => {
                    mark[target.index()] = Mark::OnStack;
                    stack.push((target, edges_of(target), 0));
                }
                Mark::Done => {}
            }
        }
    }
    torn
}

/// Topological order of `scc`'s nodes without the `torn` edges.
fn order_without(g: &DiGraph<usize, Edge>, scc: &[NodeIndex], torn: &[Edge]) -> Vec<NodeIndex> {
    let is_torn = |e: &Edge| {
        e.to_port != STAGE_EDGE
            && torn.iter().any(|t| t.from_block == e.from_block && t.to_block == e.to_block && t.to_port == e.to_port)
    };
    let mut sub: DiGraph<NodeIndex, ()> = DiGraph::new();
    let local: Vec<NodeIndex> = scc.iter().map(|&n| sub.add_node(n)).collect();
    for (i, &n) in scc.iter().enumerate() {
        for e in g.edges(n) {
            let t = petgraph::visit::EdgeRef::target(&e);
            if let Some(j) = scc.iter().position(|&m| m == t) {
                if !is_torn(e.weight()) {
                    sub.add_edge(local[i], local[j], ());
                }
            }
        }
    }
    match toposort(&sub, None) {
        Ok(order) => order.into_iter().map(|n| sub[n]).collect(),
        // Cannot happen: removing the back edges of a DFS leaves a DAG.
        Err(_) => scc.to_vec(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two outputs of stage 0, each reading inputs 0 and 1.
    fn reads_everything(_block: usize) -> Vec<OutputReads> {
        vec![OutputReads { stage: 0, inputs: vec![0, 1] }; 2]
    }

    fn e(a: usize, b: usize) -> Edge {
        Edge { from_block: a, from_port: 0, to_block: b, to_port: 0, from_stage: 0, to_stage: 0 }
    }

    #[test]
    fn data_flow_order_follows_connections_that_do_not_feed_through() {
        // 0 -> 1 -> 2 with 1's input not feedthrough: evaluation may put 1 first, data
        // flow may not. 3 <-> 4 is a cycle: by evaluation rank.
        let order = [1, 0, 2, 4, 3];
        let flow = data_flow_order(&[(0, 1), (1, 2), (3, 4), (4, 3), (2, 3)], &order);
        assert_eq!(flow, [0, 1, 2, 4, 3]);
    }

    #[test]
    fn sorts_a_chain() {
        let plan = evaluation_plan(&[1; 3], &[e(2, 1), e(1, 0)], &reads_everything);
        assert_eq!(plan.order, vec![2, 1, 0]);
        assert!(plan.loops.is_empty());
    }

    #[test]
    fn plans_loops_with_torn_edges() {
        // 0 -> 1 -> 2 -> 1 (loop of 1 and 2), 2 -> 3
        let plan = evaluation_plan(&[1; 4], &[e(0, 1), e(1, 2), e(2, 1), e(2, 3)], &reads_everything);
        assert_eq!(plan.order.len(), 4);
        assert_eq!(plan.order[0], 0);
        assert_eq!(*plan.order.last().unwrap(), 3);
        assert_eq!(plan.loops.len(), 1);
        let l = &plan.loops[0];
        assert_eq!(l.range, 1..3);
        assert_eq!(l.torn.len(), 1);
        // The order inside the loop respects the untorn edge.
        let torn = l.torn[0];
        let pos = |b| plan.order.iter().position(|&x| x == b).unwrap();
        if torn.from_block == 2 {
            assert!(pos(1) < pos(2));
        } else {
            assert!(pos(2) < pos(1));
        }
    }

    #[test]
    fn a_self_loop_is_a_loop() {
        let plan = evaluation_plan(&[1], &[e(0, 0)], &reads_everything);
        assert_eq!(plan.loops.len(), 1);
        assert_eq!(plan.loops[0].torn.len(), 1);
    }

    #[test]
    fn a_staged_block_breaks_a_false_loop() {
        // Block 0 has two stages: its stage-0 output feeds block 1, whose output comes
        // back into stage 1 of block 0. Per block this is a cycle; per stage it is not.
        let out = Edge { from_block: 0, from_port: 0, to_block: 1, to_port: 0, from_stage: 0, to_stage: 0 };
        let back = Edge { from_block: 1, from_port: 0, to_block: 0, to_port: 1, from_stage: 0, to_stage: 1 };
        let plan = evaluation_plan(&[2, 1], &[out, back], &reads_everything);
        assert!(plan.loops.is_empty());
        assert_eq!(plan.order, vec![0, 1, 0]);
        assert_eq!(plan.stages, vec![0, 0, 1], "block 0 at its stages 0 and 1");
    }

    #[test]
    fn a_real_loop_through_a_staged_block_is_torn_outside_its_stage_edge() {
        // Stage 1 of block 0 feeds block 1, which feeds stage 0 of block 0: a real loop.
        let out = Edge { from_block: 0, from_port: 1, to_block: 1, to_port: 0, from_stage: 1, to_stage: 0 };
        let back = Edge { from_block: 1, from_port: 0, to_block: 0, to_port: 0, from_stage: 0, to_stage: 0 };
        // Block 0: output 0 of stage 0 reads input 0, output 1 of stage 1 reads both.
        let reads = |b: usize| match b {
            0 => vec![OutputReads { stage: 0, inputs: vec![0] }, OutputReads { stage: 1, inputs: vec![0, 1] }],
            _ => vec![OutputReads { stage: 0, inputs: vec![0] }],
        };
        let plan = evaluation_plan(&[2, 1], &[back, out], &reads);
        assert_eq!(plan.loops.len(), 1);
        assert!(plan.loops[0].torn.iter().all(|t| t.to_port != STAGE_EDGE));
        assert_eq!(plan.order.len(), 3);
        let stages_of_0: Vec<u8> = (0..3).filter(|&k| plan.order[k] == 0).map(|k| plan.stages[k]).collect();
        assert_eq!(stages_of_0, vec![0, 1], "inside the loop too, {plan:?}");
    }

    /// A vehicle (block 0: output 0 its speed, reading nothing; output 1 its wheel torque,
    /// reading input 0, the brake) and a driver (block 1: its brake, output 0, reads its
    /// input 0, the speed): a cycle of blocks, not of signals.
    fn vehicle_and_driver(block: usize) -> Vec<OutputReads> {
        match block {
            0 => vec![OutputReads { stage: 0, inputs: vec![] }, OutputReads { stage: 0, inputs: vec![0] }],
            _ => vec![OutputReads { stage: 0, inputs: vec![0] }],
        }
    }

    #[test]
    fn a_block_cycle_without_a_signal_cycle_is_evaluated_in_passes() {
        let speed = Edge { from_block: 0, from_port: 0, to_block: 1, to_port: 0, from_stage: 0, to_stage: 0 };
        let brake = Edge { from_block: 1, from_port: 0, to_block: 0, to_port: 0, from_stage: 0, to_stage: 0 };
        // And a consumer (block 2) of the wheel torque.
        let torque = Edge { from_block: 0, from_port: 1, to_block: 2, to_port: 0, from_stage: 0, to_stage: 0 };
        let plan = evaluation_plan(&[1; 3], &[speed, brake, torque], &vehicle_and_driver);
        assert!(plan.loops.is_empty(), "{:?}", plan.loops);
        assert_eq!(plan.order, vec![0, 1, 0, 2]);
        // The vehicle's two runs are not stages: each evaluates what is ready.
        assert_eq!(plan.stages, vec![ALL_STAGES, ALL_STAGES, ALL_STAGES, 0]);
    }

    #[test]
    fn a_signal_cycle_is_still_a_loop() {
        // The driver reads the wheel torque (output 1), which reads the brake: a cycle.
        let torque = Edge { from_block: 0, from_port: 1, to_block: 1, to_port: 0, from_stage: 0, to_stage: 0 };
        let brake = Edge { from_block: 1, from_port: 0, to_block: 0, to_port: 0, from_stage: 0, to_stage: 0 };
        let plan = evaluation_plan(&[1; 2], &[torque, brake], &vehicle_and_driver);
        assert_eq!(plan.loops.len(), 1);
        assert_eq!(plan.order.len(), 2);
    }

    #[test]
    fn a_block_is_evaluated_last_after_all_its_inputs() {
        // As the vehicle and driver, with a second input of the vehicle (input 1, read by
        // no output: only its derivatives) fed by the driver's second output.
        let reads = |block: usize| match block {
            0 => vec![OutputReads { stage: 0, inputs: vec![] }],
            _ => vec![OutputReads { stage: 0, inputs: vec![0] }, OutputReads { stage: 0, inputs: vec![0] }],
        };
        let speed = Edge { from_block: 0, from_port: 0, to_block: 1, to_port: 0, from_stage: 0, to_stage: 0 };
        let back = Edge { from_block: 1, from_port: 1, to_block: 0, to_port: 1, from_stage: 0, to_stage: 0 };
        let plan = evaluation_plan(&[1; 2], &[speed, back], &reads);
        assert!(plan.loops.is_empty());
        assert_eq!(plan.order, vec![0, 1, 0]);
    }
}
