//! The system's Jacobian: which derivatives may depend on which states (the sparsity
//! pattern, from the signal graph, computed once), and the analytic Jacobian by the
//! chain rule through the signal graph from every block's partials, when they all supply
//! them (else the solvers use finite differences over the pattern).

use blocksim_solvers::{Jacobian, Sparsity};

use super::{BlockInfo, System};
use crate::block::{Ctx, Partials, Reads};

/// Buffers of the analytic Jacobian, and whether every block can supply partials.
#[derive(Clone)]
pub(super) struct AnalyticJacobian {
    /// `None` until tried; `Some(false)` once a block declined (then finite differences).
    pub(super) available: Option<bool>,
    pub(super) partials: Vec<Partials>,
    /// d(signal)/d(x), n_signals x n_states, row-major.
    pub(super) signal_sens: Vec<f64>,
}

/// Largest n_signals * n_states for which the dense sensitivities of the analytic
/// Jacobian are kept; larger systems use coloured finite differences.
pub(super) const ANALYTIC_JACOBIAN_MAX_ENTRIES: usize = 4_000_000;

impl System {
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
        self.analytic.signal_sens.iter_mut().for_each(|v| *v = 0.0);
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
        p.clear();
        self.blocks[b].partials(&ctx, p)
    }
}

/// Which derivatives may depend on which states: a block's outputs depend on its own
/// states and, through its feedthrough inputs, on what those depend on; a block's
/// derivatives on its own states and everything any of its inputs depends on. A block
/// that declares finer [`Dependencies`] (the rotational network: each shaft's acceleration
/// reads only the torques on its rigidly coupled group), or what its outputs read
/// ([`crate::block::Block::output_reads`]), is taken at its word.
pub(super) fn state_dependencies(
    info: &[BlockInfo],
    order: &[usize],
    input_slots: &[usize],
    n_states: usize,
    n_signals: usize,
) -> Sparsity {
    let mut signal_deps: Vec<Vec<usize>> = vec![Vec::new(); n_signals];
    // Sorted and deduplicated once, after all are in: a rigid gear chain's every shaft
    // reads every flange torque, and sorting after each would cost the cube of its length.
    let sorted = |mut deps: Vec<usize>| {
        deps.sort_unstable();
        deps.dedup();
        deps
    };
    // What `reads` of block `bi` depends on: its states, and what its inputs depend on.
    let reads_deps = |bi: &BlockInfo, reads: &Reads, signal_deps: &[Vec<usize>]| {
        let mut deps: Vec<usize> = reads.states.iter().map(|k| bi.states.start + k).collect();
        for &k in &reads.inputs {
            deps.extend_from_slice(&signal_deps[input_slots[bi.inputs.start + k]]);
        }
        sorted(deps)
    };
    // Blocks that declare what their outputs read: each output its block's states and
    // those inputs, read once.
    let declared_reads: Vec<Option<Vec<Reads>>> = info
        .iter()
        .map(|bi| {
            bi.output_reads.as_ref().map(|_| {
                let states: Vec<usize> = (0..bi.states.len()).collect();
                bi.reads_of_outputs().into_iter().map(|o| Reads { states: states.clone(), inputs: o.inputs }).collect()
            })
        })
        .collect();
    // In evaluation order one pass suffices; inside algebraic loops a source may come
    // later, so repeat until nothing grows (sets only grow, so this ends).
    loop {
        let mut grew = false;
        for &b in order {
            let bi = &info[b];
            if let Some(dependencies) = &bi.dependencies {
                for (slot, reads) in bi.outputs.clone().zip(&dependencies.outputs) {
                    let deps = reads_deps(bi, reads, &signal_deps);
                    if signal_deps[slot].len() != deps.len() {
                        grew = true;
                        signal_deps[slot] = deps;
                    }
                }
                continue;
            }
            if let Some(reads_of_outputs) = &declared_reads[b] {
                for (slot, reads) in bi.outputs.clone().zip(reads_of_outputs) {
                    let deps = reads_deps(bi, reads, &signal_deps);
                    if signal_deps[slot].len() != deps.len() {
                        grew = true;
                        signal_deps[slot] = deps;
                    }
                }
                continue;
            }
            let mut deps: Vec<usize> = bi.states.clone().collect();
            for (k, i) in bi.inputs.clone().enumerate() {
                if bi.ports.inputs[k].feedthrough {
                    deps.extend_from_slice(&signal_deps[input_slots[i]]);
                }
            }
            let deps = sorted(deps);
            for slot in bi.outputs.clone() {
                if signal_deps[slot].len() != deps.len() {
                    grew = true;
                    signal_deps[slot] = deps.clone();
                }
            }
        }
        if !grew {
            break;
        }
    }
    let mut columns: Vec<Vec<usize>> = vec![Vec::new(); n_states];
    for bi in info.iter().filter(|b| !b.states.is_empty()) {
        if let Some(dependencies) = &bi.dependencies {
            for (state, reads) in bi.states.clone().zip(&dependencies.derivatives) {
                for j in reads_deps(bi, reads, &signal_deps) {
                    columns[j].push(state);
                }
            }
            continue;
        }
        let mut deps: Vec<usize> = bi.states.clone().collect();
        for i in bi.inputs.clone() {
            deps.extend_from_slice(&signal_deps[input_slots[i]]);
        }
        let deps = sorted(deps);
        for &j in &deps {
            columns[j].extend(bi.states.clone());
        }
    }
    Sparsity::from_columns(n_states, &columns)
}
