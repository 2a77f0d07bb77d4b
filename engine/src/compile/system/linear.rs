//! What linear analysis (`blocksim-analysis`: linearisation, modes, controllability) needs
//! of a compiled system, and nothing else:
//!
//! - [`Probe`]: a copy of the system whose derivatives and outputs are evaluated at a chosen
//!   `(t, x)` with chosen signals perturbed by chosen amounts ([`Perturbation`]: an output
//!   as every reader sees it, or one block's input as that block alone reads it). The copy
//!   keeps every block's mode, discrete state and held sample: a linearisation is about
//!   one smooth branch of the right-hand side, the mode the system is in.
//! - [`System::shafts`] and [`System::engaged_constraints`]: the rotational network's
//!   shafts (their angle and speed states) and the rows `G w = 0` of the couplings engaged
//!   in the current mode, so the analysis can keep only the independent directions (the
//!   null space of `G`) instead of states tied together by a locked clutch.
//! - [`System::state_dims`]: the dimension of each state, where the engine knows it.

use std::cell::Cell;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;

use blocksim_solvers::{OdeSystem, RhsError};

use super::{LoopFailure, System};
use crate::block::{Block, BlockSpec, Ctx, Direction, EventCtx, Partials, SampleTime};
use crate::compile::NETWORK_BLOCK;
use crate::dim::Dim;
use crate::mechanics::{CouplingKind, Mechanics};
use crate::ports::Ports;

/// A shaft of the rotational network, as compiled.
#[derive(Debug, Clone, PartialEq)]
pub struct ShaftLayout {
    /// Its flanges, `block.flange = block.flange ...` (as `blocksim check` lists them).
    pub label: String,
    /// The inertia on it (kg m^2).
    pub inertia_kg_m2: f64,
}

/// One term `coefficient * w_shaft` of a coupling row.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RowTerm {
    /// Shaft index into [`NetworkLayout::shafts`].
    pub shaft: usize,
    /// Its coefficient (dimensionless: every term is a speed).
    pub coefficient: f64,
}

/// A coupling's kinematic row over the shafts, `sum c_i w_i = 0` (for an acceleration
/// coupling, `sum c_i dw_i/dt = b(t)`).
#[derive(Debug, Clone, PartialEq)]
pub struct ConstraintRow {
    /// `block coupling` (`clutch lock-up`).
    pub label: String,
    /// What it constrains.
    pub kind: CouplingKind,
    /// Its terms, one per shaft.
    pub terms: Vec<RowTerm>,
}

/// The rotational network's shafts and coupling rows, fixed at compile time.
#[derive(Debug, Clone, PartialEq)]
pub struct NetworkLayout {
    /// Shafts in the order of the network's states.
    pub shafts: Vec<ShaftLayout>,
    /// Every coupling, engaged or not, in the network's order.
    pub couplings: Vec<ConstraintRow>,
    /// Number of flanges (the network's first inputs are their torques; each coupling's
    /// three state inputs follow).
    pub n_flanges: usize,
}

/// A shaft and where its states are in the system's state vector.
#[derive(Debug, Clone, PartialEq)]
pub struct ShaftStates {
    /// Its flanges, `block.flange = ...`.
    pub label: String,
    /// The inertia on it (kg m^2).
    pub inertia_kg_m2: f64,
    /// Index of its angle (rad) in the state vector.
    pub angle_state: usize,
    /// Index of its speed (rad/s) in the state vector.
    pub speed_state: usize,
}

/// A signal a [`Probe`] may perturb, by block and port index ([`System::blocks_info`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Perturbation {
    /// Output `port` of `block`, perturbed after the block computes it: every block that
    /// reads the signal sees the perturbed value.
    Output {
        /// Block index.
        block: usize,
        /// Output index among the block's ports (internal ones included).
        port: usize,
    },
    /// Input `port` of `block`, perturbed as that block reads it: only this block sees it.
    Input {
        /// Block index.
        block: usize,
        /// Input index among the block's ports.
        port: usize,
    },
}

impl System {
    /// The rotational network's shafts, with the indices of their angle and speed states;
    /// empty for a model without mechanics.
    pub fn shafts(&self) -> Vec<ShaftStates> {
        let (Some(layout), Some(net)) = (&self.network_layout, self.network_info()) else {
            return Vec::new();
        };
        let n = layout.shafts.len();
        layout
            .shafts
            .iter()
            .enumerate()
            .map(|(i, s)| ShaftStates {
                label: s.label.clone(),
                inertia_kg_m2: s.inertia_kg_m2,
                angle_state: net.states.start + i,
                speed_state: net.states.start + n + i,
            })
            .collect()
    }

    /// The rows of the couplings engaged in the current mode, as the coupling blocks
    /// reported their states at the last evaluation (they change only at events), over
    /// the shafts of [`System::shafts`]. Redundant rows (two locked clutches in parallel)
    /// are all listed.
    pub fn engaged_constraints(&self) -> Vec<ConstraintRow> {
        let (Some(layout), Some(net)) = (&self.network_layout, self.network_info()) else {
            return Vec::new();
        };
        layout
            .couplings
            .iter()
            .enumerate()
            .filter(|(k, _)| {
                let input = net.inputs.start + layout.n_flanges + crate::ports::COUPLING_OUTPUTS * k;
                self.signals[self.input_slots[input]] > 0.5
            })
            .map(|(_, c)| c.clone())
            .collect()
    }

    /// The dimension of each state where the engine knows it (the network's angles and
    /// speeds); `None` for the states of other blocks.
    pub fn state_dims(&self) -> Vec<Option<Dim>> {
        let mut dims = vec![None; self.n_states];
        for s in self.shafts() {
            dims[s.angle_state] = Some(Dim::ANGLE);
            dims[s.speed_state] = Some(Dim::ANGULAR_SPEED);
        }
        dims
    }

    fn network_info(&self) -> Option<&super::BlockInfo> {
        self.info.iter().find(|b| b.name == NETWORK_BLOCK)
    }

    /// A copy of this system (in its current modes) whose evaluations perturb the
    /// signals `perturbations` by the amounts given to [`Probe::evaluate`]. Algebraic
    /// states are not eliminated in the copy: they are states like the others, and their
    /// `derivatives` are residuals.
    pub fn probe(&self, perturbations: &[Perturbation]) -> Probe {
        let mut system = self.clone();
        system.dae.eliminate = false;
        let deltas: Arc<[AtomicU64]> = perturbations.iter().map(|_| AtomicU64::new(0f64.to_bits())).collect();
        for b in 0..system.blocks.len() {
            let mut inputs = Vec::new();
            let mut outputs = Vec::new();
            for (k, p) in perturbations.iter().enumerate() {
                match *p {
                    Perturbation::Input { block, port } if block == b => inputs.push((port, k)),
                    Perturbation::Output { block, port } if block == b => {
                        outputs.push(PerturbedOutput { port, delta: k, applied: Cell::new(0.0) })
                    }
                    _ => {}
                }
            }
            if inputs.is_empty() && outputs.is_empty() {
                continue;
            }
            let inner = std::mem::replace(&mut system.blocks[b], Box::new(Placeholder));
            system.blocks[b] = Box::new(Perturbed { inner, inputs, outputs, deltas: deltas.clone() });
        }
        Probe { system, deltas }
    }
}

/// A copy of a system whose evaluations perturb chosen signals ([`System::probe`]).
#[derive(Clone)]
pub struct Probe {
    system: System,
    deltas: Arc<[AtomicU64]>,
}

impl Probe {
    /// The copy, as last evaluated.
    pub fn system(&self) -> &System {
        &self.system
    }

    /// Make the algebraic states of `x` consistent with its differential states at `t`,
    /// with no perturbation (a run eliminating them carries them unchanged in its state
    /// vector).
    pub fn make_consistent(&mut self, t: f64, x: &mut [f64]) -> Result<(), LoopFailure> {
        self.set_deltas(&vec![0.0; self.deltas.len()]);
        self.system.solve_algebraic(t, x)
    }

    fn set_deltas(&self, deltas: &[f64]) {
        for (d, v) in self.deltas.iter().zip(deltas) {
            d.store(v.to_bits(), Ordering::Relaxed);
        }
    }

    /// Outputs and derivatives at `(t, x)` with perturbation `k` of [`System::probe`] by
    /// `deltas[k]`; the derivatives into `dx`, the outputs readable through
    /// [`Probe::output`]. An error says which block's output or derivative came out
    /// non-finite, or which algebraic loop failed.
    pub fn evaluate(&mut self, t: f64, x: &[f64], deltas: &[f64], dx: &mut [f64]) -> Result<(), RhsError> {
        self.set_deltas(deltas);
        // The same (t, x) with other perturbations: other outputs (evaluated apart if a
        // right-hand side does not).
        self.system.outputs_changed();
        if let Some(failure) = self.system.outputs_unseen_by_rhs(t, x) {
            return Err(self.system.failed(failure));
        }
        self.system.rhs(t, x, dx)
    }

    /// Input `port` of `block` as last evaluated: the signal that drives it (unperturbed
    /// by an [`Perturbation::Input`], which only the block itself sees).
    pub fn input(&self, block: usize, port: usize) -> f64 {
        self.system.signals[self.system.input_slots[self.system.info[block].inputs.start + port]]
    }

    /// Output `port` of `block` as last evaluated (perturbed, if it is perturbed).
    pub fn output(&self, block: usize, port: usize) -> f64 {
        self.system.signals[self.system.info[block].outputs.start + port]
    }
}

/// An output a [`Perturbed`] block perturbs.
#[derive(Clone)]
struct PerturbedOutput {
    port: usize,
    /// Index of its amount in the probe's deltas.
    delta: usize,
    /// What was added the last time: a block evaluated in stages may leave an output of an
    /// earlier stage as it was, so the old perturbation comes off before each call.
    applied: Cell<f64>,
}

/// A block whose inputs (as it reads them) and outputs (as it writes them) are perturbed.
#[derive(Clone)]
struct Perturbed {
    inner: Box<dyn Block>,
    /// (input index, delta index).
    inputs: Vec<(usize, usize)>,
    outputs: Vec<PerturbedOutput>,
    deltas: Arc<[AtomicU64]>,
}

impl Perturbed {
    fn delta(&self, k: usize) -> f64 {
        f64::from_bits(self.deltas[k].load(Ordering::Relaxed))
    }

    /// `f` called with the block's context, its inputs perturbed.
    fn with_inputs<R>(&self, ctx: &Ctx, f: impl FnOnce(&Ctx) -> R) -> R {
        if self.inputs.is_empty() {
            return f(ctx);
        }
        let mut u = ctx.u.to_vec();
        for &(port, k) in &self.inputs {
            u[port] += self.delta(k);
        }
        f(&Ctx { t: ctx.t, x: ctx.x, u: &u })
    }
}

impl Block for Perturbed {
    fn ports(&self, spec: &BlockSpec) -> Ports {
        self.inner.ports(spec)
    }
    fn mode_name(&self) -> Option<std::borrow::Cow<'_, str>> {
        self.inner.mode_name()
    }
    fn num_states(&self) -> usize {
        self.inner.num_states()
    }
    fn state_names(&self) -> Vec<String> {
        self.inner.state_names()
    }
    fn initial_states(&self, x0: &mut [f64]) {
        self.inner.initial_states(x0)
    }
    fn algebraic_states(&self) -> Vec<bool> {
        self.inner.algebraic_states()
    }
    fn outputs(&self, ctx: &Ctx, y: &mut [f64]) {
        for o in &self.outputs {
            y[o.port] -= o.applied.get();
        }
        self.with_inputs(ctx, |c| self.inner.outputs(c, y));
        for o in &self.outputs {
            let d = self.delta(o.delta);
            y[o.port] += d;
            o.applied.set(d);
        }
    }
    fn derivatives(&self, ctx: &Ctx, dx: &mut [f64]) {
        self.with_inputs(ctx, |c| self.inner.derivatives(c, dx))
    }
    fn num_zero_crossings(&self) -> usize {
        self.inner.num_zero_crossings()
    }
    fn zero_crossing_direction(&self, index: usize) -> Direction {
        self.inner.zero_crossing_direction(index)
    }
    fn zero_crossing_name(&self, index: usize) -> Option<String> {
        self.inner.zero_crossing_name(index)
    }
    fn zero_crossings(&self, ctx: &Ctx, z: &mut [f64]) {
        self.with_inputs(ctx, |c| self.inner.zero_crossings(c, z))
    }
    fn has_modes(&self) -> bool {
        self.inner.has_modes()
    }
    fn on_event(&mut self, ev: &mut EventCtx) {
        self.inner.on_event(ev)
    }
    fn next_time_event(&self, t: f64) -> Option<f64> {
        self.inner.next_time_event(t)
    }
    fn sample_time(&self) -> Option<SampleTime> {
        self.inner.sample_time()
    }
    fn sample_outputs(&mut self, ctx: &Ctx, y: &mut [f64]) {
        self.inner.sample_outputs(ctx, y)
    }
    fn sample_update(&mut self, ctx: &Ctx) {
        self.inner.sample_update(ctx)
    }
    fn wants_major_steps(&self) -> bool {
        self.inner.wants_major_steps()
    }
    fn major_step(&mut self, ctx: &Ctx) -> bool {
        self.inner.major_step(ctx)
    }
    fn mechanics(&self) -> Option<Mechanics> {
        self.inner.mechanics()
    }
    fn explain_non_finite(&self, ctx: &Ctx) -> Option<String> {
        self.with_inputs(ctx, |c| self.inner.explain_non_finite(c))
    }
    // `partials` stays `false` (the default): a probe is evaluated, never differentiated.
    fn partials(&self, _ctx: &Ctx, _p: &mut Partials) -> bool {
        false
    }
}

/// Holds a block's place for the instant it is moved into its [`Perturbed`] wrapper.
#[derive(Clone)]
struct Placeholder;

impl Block for Placeholder {
    fn outputs(&self, _ctx: &Ctx, _y: &mut [f64]) {}
}
