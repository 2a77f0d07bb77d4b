//! The system's Jacobian: which derivatives may depend on which states (the sparsity
//! pattern, from the signal graph, computed once; and in the blocks' current modes,
//! computed again when they change), and the analytic Jacobian by the
//! chain rule through the signal graph from every block's partials, when they all supply
//! them (else the solvers use finite differences over the pattern).

use std::borrow::Cow;
use std::rc::Rc;

use blocksim_solvers::{CurrentSparsity, Jacobian, Sparsity};

use super::{BlockInfo, System};
use crate::block::{Ctx, Dependencies, Partials, Reads};

/// Buffers of the analytic Jacobian, and whether every block can supply partials.
#[derive(Clone)]
pub(super) struct AnalyticJacobian {
    /// `None` until tried; `Some(false)` once a block declined (then finite differences).
    pub(super) available: Option<bool>,
    pub(super) partials: Vec<Partials>,
    /// d(signal)/d(x), n_signals x n_states, row-major.
    pub(super) signal_sens: Vec<f64>,
}

/// The pattern in the current modes of the blocks whose dependencies follow their mode
/// ([`crate::Block::mode_dependencies`]: the rotational network's engaged couplings).
#[derive(Clone, Default)]
pub(super) struct ModePattern {
    /// Those blocks; for most models none.
    pub(super) blocks: Vec<usize>,
    /// As of `generation`; `None` until first asked.
    pattern: Option<Sparsity>,
    generation: u64,
    /// One of `blocks` reported a change since the pattern was derived.
    pub(super) stale: bool,
}

impl ModePattern {
    /// For the blocks of `blocks` (described by `info`) that report mode dependencies.
    pub(super) fn new(blocks: &[Box<dyn crate::Block>], info: &[BlockInfo]) -> Self {
        let blocks = (0..blocks.len()).filter(|&b| mode_dependencies(blocks[b].as_ref(), &info[b]).is_some()).collect();
        ModePattern { blocks, ..ModePattern::default() }
    }
}

/// Block `block`'s dependencies in its current mode, if it reports some that fit its ports.
/// A block that declares no [`Dependencies`] for every mode (only its `output_reads`, if
/// anything) has each list cut to what it reads in every mode, so that the pattern in a
/// mode is a subset of the one for all modes however it words its lists (every input,
/// for an output that reads only feedthrough ones); one that declares both (the
/// rotational network, whose lists grow with the driveline) is taken at its word.
fn mode_dependencies(block: &dyn crate::Block, info: &BlockInfo) -> Option<Dependencies> {
    let ports = &info.ports;
    let mode =
        block.mode_dependencies(ports).filter(|d| d.fit(info.states.len(), ports.inputs.len(), ports.outputs.len()))?;
    if info.dependencies.is_some() {
        return Some(mode);
    }
    let every_mode = undeclared_dependencies(info);
    let within = |now: &Reads, bound: &Reads| Reads {
        states: now.states.iter().copied().filter(|k| bound.states.contains(k)).collect(),
        inputs: now.inputs.iter().copied().filter(|k| bound.inputs.contains(k)).collect(),
    };
    let cut = |now: &[usize], bound: &[usize]| -> Vec<Reads> {
        now.iter().zip(bound).map(|(&m, &b)| within(&mode.reads[m], &every_mode.reads[b])).collect()
    };
    Some(Dependencies::from_lists(
        cut(&mode.outputs, &every_mode.outputs),
        cut(&mode.derivatives, &every_mode.derivatives),
    ))
}

/// Largest n_signals * n_states for which the dense sensitivities of the analytic
/// Jacobian are kept; larger systems use coloured finite differences.
pub(super) const ANALYTIC_JACOBIAN_MAX_ENTRIES: usize = 4_000_000;

impl System {
    /// Which derivatives may depend on which states, with the dependencies of block `b`
    /// those `replaced(b)` gives, where it gives some.
    pub(super) fn dependency_pattern(&self, replaced: impl Fn(usize) -> Option<Dependencies>) -> Sparsity {
        // Dependencies follow the real connections, not the guesses of torn ones.
        let mut real_slots = self.input_slots.clone();
        for l in &self.loops {
            for torn in &l.torn {
                for s in real_slots.iter_mut().filter(|s| **s == torn.guess_slot) {
                    *s = torn.source_slot;
                }
            }
        }
        let dependencies: Vec<Cow<Dependencies>> = self
            .info
            .iter()
            .enumerate()
            .map(|(b, bi)| match replaced(b) {
                Some(d) => Cow::Owned(d),
                None => bi.dependencies.as_ref().map_or_else(|| Cow::Owned(undeclared_dependencies(bi)), Cow::Borrowed),
            })
            .collect();
        state_dependencies(&self.info, &dependencies, &self.plan.order, &real_slots, self.n_states, self.signals.len())
    }

    /// The pattern in the current modes ([`ModePattern`]), derived again when one of its
    /// blocks changed since; `None` for a system without such blocks.
    pub(super) fn mode_sparsity(&mut self) -> Option<CurrentSparsity<'_>> {
        if self.mode_pattern.blocks.is_empty() {
            return None;
        }
        if self.mode_pattern.stale || self.mode_pattern.pattern.is_none() {
            let (blocks, info) = (&self.blocks, &self.info);
            let followed = &self.mode_pattern.blocks;
            let pattern = self.dependency_pattern(|b| {
                followed.contains(&b).then(|| mode_dependencies(blocks[b].as_ref(), &info[b])).flatten()
            });
            let mode = &mut self.mode_pattern;
            if mode.pattern.as_ref() != Some(&pattern) {
                mode.generation += 1;
                mode.pattern = Some(pattern);
            }
            mode.stale = false;
        }
        let mode = &self.mode_pattern;
        mode.pattern.as_ref().map(|pattern| CurrentSparsity { generation: mode.generation, pattern })
    }

    /// Whether any state is algebraic.
    pub fn has_algebraic_states(&self) -> bool {
        self.algebraic.iter().any(|&a| a)
    }

    /// The analytic Jacobian, by the chain rule through the signal graph from every
    /// block's partials; `false` if some block does not supply them.
    pub(super) fn analytic_jacobian(&mut self, t: f64, x: &[f64], jac: &mut Jacobian) -> bool {
        if self.analytic.available == Some(false) {
            return false;
        }
        let n = self.n_states;
        self.eval_outputs(t, x);
        self.analytic.signal_sens.clear();
        self.analytic.signal_sens.resize(self.signals.len() * n, 0.0);
        // Outputs in evaluation order: their feedthrough inputs are already known.
        for k in 0..self.plan.order.len() {
            let b = self.plan.order[k];
            if !self.plan.final_eval[k] {
                continue;
            }
            if !self.block_partials(b, t, x) {
                self.analytic.available = Some(false);
                return false;
            }
            let info = &self.info[b];
            let p = &self.analytic.partials[b];
            for o in 0..info.outputs.len() {
                let row = info.outputs.start + o;
                for j in 0..info.states.len() {
                    let d = p.dy_dx[o * p.n_states + j];
                    if d != 0.0 {
                        self.analytic.signal_sens[row * n + info.states.start + j] += d;
                    }
                }
                for i in 0..info.inputs.len() {
                    let d = p.dy_du[o * p.n_inputs + i];
                    if d != 0.0 {
                        let src = self.input_slots[info.inputs.start + i];
                        for j in 0..n {
                            let v = self.analytic.signal_sens[src * n + j];
                            self.analytic.signal_sens[row * n + j] += d * v;
                        }
                    }
                }
            }
        }
        jac.fill_zero();
        for k in 0..self.plan.state_blocks.len() {
            let b = self.plan.state_blocks[k];
            // Again, now that every input (also non-feedthrough ones) is current.
            if !self.block_partials(b, t, x) {
                self.analytic.available = Some(false);
                return false;
            }
            let info = &self.info[b];
            let p = &self.analytic.partials[b];
            for i in 0..info.states.len() {
                let row = info.states.start + i;
                for j in 0..info.states.len() {
                    let d = p.df_dx[i * p.n_states + j];
                    if d != 0.0 {
                        jac.set(row, info.states.start + j, jac.get(row, info.states.start + j) + d);
                    }
                }
                for u in 0..info.inputs.len() {
                    let d = p.df_du[i * p.n_inputs + u];
                    if d != 0.0 {
                        let src = self.input_slots[info.inputs.start + u];
                        for j in 0..n {
                            let v = self.analytic.signal_sens[src * n + j];
                            if v != 0.0 {
                                jac.set(row, j, jac.get(row, j) + d * v);
                            }
                        }
                    }
                }
            }
        }
        self.analytic.available = Some(true);
        true
    }

    fn block_partials(&mut self, b: usize, t: f64, x: &[f64]) -> bool {
        self.gather(b);
        let info = &self.info[b];
        let ctx = Ctx { t, x: &x[info.states.clone()], u: &self.input_buf[info.inputs.clone()] };
        let p = &mut self.analytic.partials[b];
        if (p.n_states, p.n_inputs, p.n_outputs) == (info.states.len(), info.inputs.len(), info.outputs.len()) {
            p.clear();
        } else {
            *p = Partials::new(info.states.len(), info.inputs.len(), info.outputs.len());
        }
        self.blocks[b].partials(&ctx, p)
    }
}

/// Which derivatives may depend on which states: a block's outputs depend on its own
/// states and, through the feedthrough inputs they read, on what those depend on; a
/// block's derivatives on its own states and everything any of its inputs depends on.
/// What an output reads is [`BlockInfo::reads_of_outputs`]: an output of an early stage
/// reads no input of a later one (a coupling's state does not read the torque the network
/// solves for it), and a block that declares what its outputs read
/// ([`crate::block::Block::output_reads`]) or finer [`Dependencies`] (the rotational
/// network: each shaft's acceleration reads only the torques on its rigidly coupled
/// group) is taken at its word.
///
/// Dependency lists are shared, not copied, between the outputs that read the same
/// inputs (every shaft of a rigid gear train reads all of the train's torques), and
/// merged by marking, not sorting: a train of N gears costs N^2, the size of its
/// dense Jacobian block, not more.
fn state_dependencies(
    info: &[BlockInfo],
    dependencies: &[Cow<Dependencies>],
    order: &[usize],
    input_slots: &[usize],
    n_states: usize,
    n_signals: usize,
) -> Sparsity {
    let empty: Rc<[usize]> = Rc::from(Vec::new());
    let mut signal_deps: Vec<Rc<[usize]>> = vec![empty; n_signals];
    let mut union = Union::new(n_states);
    // Per read of the block at hand, its merged list once merged.
    let mut merged: Vec<Option<Rc<[usize]>>> = Vec::new();
    // In evaluation order one pass suffices; inside algebraic loops a source may come
    // later, so repeat until nothing grows (sets only grow, so this ends).
    loop {
        let mut grew = false;
        for &b in order {
            let (bi, declared) = (&info[b], &dependencies[b]);
            merged.clear();
            merged.resize(declared.reads.len(), None);
            for (slot, &r) in bi.outputs.clone().zip(&declared.outputs) {
                let deps = merged[r]
                    .get_or_insert_with(|| union.of(bi, &declared.reads[r], input_slots, &signal_deps))
                    .clone();
                if signal_deps[slot].len() != deps.len() {
                    grew = true;
                    signal_deps[slot] = deps;
                }
            }
        }
        if !grew {
            break;
        }
    }
    let mut columns: Vec<Vec<usize>> = vec![Vec::new(); n_states];
    for (bi, declared) in info.iter().zip(dependencies).filter(|(b, _)| !b.states.is_empty()) {
        merged.clear();
        merged.resize(declared.reads.len(), None);
        for (state, &r) in bi.states.clone().zip(&declared.derivatives) {
            let deps = merged[r].get_or_insert_with(|| union.of(bi, &declared.reads[r], input_slots, &signal_deps));
            for &j in deps.iter() {
                columns[j].push(state);
            }
        }
    }
    Sparsity::from_columns(n_states, &columns)
}

/// What a block that declares no [`Dependencies`] reads: each output its states and the
/// inputs [`BlockInfo::reads_of_outputs`] gives it, each derivative everything.
fn undeclared_dependencies(bi: &BlockInfo) -> Dependencies {
    let states: Vec<usize> = (0..bi.states.len()).collect();
    let mut reads: Vec<Reads> =
        bi.reads_of_outputs().into_iter().map(|o| Reads { states: states.clone(), inputs: o.inputs }).collect();
    let outputs = (0..reads.len()).collect();
    let everything = reads.len();
    reads.push(Reads { states, inputs: (0..bi.inputs.len()).collect() });
    Dependencies { reads, outputs, derivatives: vec![everything; bi.states.len()] }
}

/// Merges dependency lists by marking the states seen, so a merge costs the lists'
/// lengths and a sort of what it finds, not a sort of everything it was given.
struct Union {
    /// Per state, the merge that last saw it.
    seen: Vec<usize>,
    merge: usize,
    found: Vec<usize>,
}

impl Union {
    fn new(n_states: usize) -> Self {
        Union { seen: vec![0; n_states], merge: 0, found: Vec::new() }
    }

    /// What `reads` of block `bi` depends on: its states, and what its inputs depend on;
    /// sorted. A union that is its longest input list (a gear's torque reads its group's
    /// torques and speeds: all of the group's states) is that list, shared, found by
    /// looking the other lists' states up in it: each gear of a rigid train of N costs
    /// log N, not N.
    fn of(&mut self, bi: &BlockInfo, reads: &Reads, input_slots: &[usize], signal_deps: &[Rc<[usize]>]) -> Rc<[usize]> {
        let own = || reads.states.iter().map(|k| bi.states.start + k);
        let inputs = || reads.inputs.iter().map(|&k| &signal_deps[input_slots[bi.inputs.start + k]]);
        if let Some(longest) = inputs().max_by_key(|deps| deps.len()) {
            let within = |state: usize| longest.binary_search(&state).is_ok();
            let others_within = inputs().all(|deps| Rc::ptr_eq(deps, longest) || deps.iter().all(|&s| within(s)));
            if own().all(within) && others_within {
                return longest.clone();
            }
        }
        self.merge += 1;
        self.found.clear();
        for state in own().chain(inputs().flat_map(|deps| deps.iter().copied())) {
            if self.seen[state] != self.merge {
                self.seen[state] = self.merge;
                self.found.push(state);
            }
        }
        self.found.sort_unstable();
        Rc::from(self.found.as_slice())
    }
}
