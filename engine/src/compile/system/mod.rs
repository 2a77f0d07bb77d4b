//! A compiled system: blocks in evaluation order over flat buffers. Evaluating it never
//! allocates: inputs are gathered into one buffer by precomputed slot indices.

use std::ops::Range;
use std::sync::OnceLock;

use blocksim_solvers::{CurrentSparsity, Jacobian, OdeSystem, RhsError, Sparsity};

use crate::block::{Block, Ctx, Partials, Ports, SampleTime};
use crate::sink::SignalInfo;
use crate::source::Span;

mod evaluated;
mod events;
mod jacobian;
mod linear;
mod newton;
mod plan;

use evaluated::{Evaluated, Holds, SavedEvaluation};
use jacobian::{AnalyticJacobian, ModePattern, ANALYTIC_JACOBIAN_MAX_ENTRIES};
pub use linear::{ConstraintRow, NetworkLayout, Perturbation, Probe, RowTerm, ShaftLayout, ShaftStates};
use newton::Newton;
use plan::{Plan, UnitsOf};

/// Where one block's pieces live in the flat buffers.
#[derive(Debug, Clone)]
pub struct BlockInfo {
    /// Hierarchical name (`sync1/detent`); [`NETWORK_BLOCK`](super::NETWORK_BLOCK) for the
    /// engine's rotational network.
    pub name: String,
    /// Its block type (the network's is its name too).
    pub type_name: String,
    /// Its `[blocks.NAME]` table (the network's: its first flange connection), for errors.
    pub span: Span,
    /// As [`Block::ports`] returned them, internal ports included.
    pub ports: Ports,
    /// [`Block::state_names`], one per state.
    pub state_names: Vec<String>,
    /// Its continuous states' indices in the system's state vector.
    pub states: Range<usize>,
    /// Slots of its outputs in the signal buffer.
    pub outputs: Range<usize>,
    /// Its entries in the input-slot table.
    pub inputs: Range<usize>,
    /// Its zero-crossing functions' indices among the system's.
    pub zero_crossings: Range<usize>,
    /// Its zero-crossing functions' names and directions, one per function.
    pub watched: Vec<WatchedCrossing>,
    /// [`Block::has_modes`], read when compiled.
    pub has_modes: bool,
    /// [`Block::sample_time`], read when compiled.
    pub sample_time: Option<SampleTime>,
    /// [`Block::wants_major_steps`], read when compiled.
    pub wants_major_steps: bool,
    /// [`Block::reads_time`], read when compiled.
    pub reads_time: bool,
    /// [`Block::dependencies`], read when compiled.
    pub dependencies: Option<crate::block::Dependencies>,
    /// [`Block::output_reads`], read when compiled.
    pub output_reads: Option<Vec<Vec<usize>>>,
    /// [`Block::outputs_are_states`], read when compiled.
    pub state_outputs: Option<Vec<usize>>,
}

impl BlockInfo {
    /// Equal in all a compiled plan depends on: everything but where it is written.
    fn same_shape(&self, other: &BlockInfo) -> bool {
        let BlockInfo {
            name,
            type_name,
            span: _,
            ports,
            state_names,
            states,
            outputs,
            inputs,
            zero_crossings,
            watched,
            has_modes,
            sample_time,
            wants_major_steps,
            reads_time,
            dependencies,
            output_reads,
            state_outputs,
        } = self;
        *name == other.name
            && *type_name == other.type_name
            && *ports == other.ports
            && *state_names == other.state_names
            && *states == other.states
            && *outputs == other.outputs
            && *inputs == other.inputs
            && *zero_crossings == other.zero_crossings
            && *watched == other.watched
            && *has_modes == other.has_modes
            && *sample_time == other.sample_time
            && *wants_major_steps == other.wants_major_steps
            && *reads_time == other.reads_time
            && *dependencies == other.dependencies
            && *output_reads == other.output_reads
            && *state_outputs == other.state_outputs
    }

    /// The feedthrough inputs each output reads, of the output's stage or lower: as
    /// [`Block::output_reads`] or [`Block::dependencies`] declare, else all of them.
    pub(crate) fn reads_of_outputs(&self) -> Vec<crate::compile::graph::OutputReads> {
        let inputs = &self.ports.inputs;
        let declared = self.output_reads.clone().or_else(|| {
            self.dependencies.as_ref().map(|d| d.outputs.iter().map(|&r| d.reads[r].inputs.clone()).collect())
        });
        self.ports
            .outputs
            .iter()
            .enumerate()
            .map(|(o, output)| {
                let readable = |i: &usize| inputs.get(*i).is_some_and(|p| p.feedthrough && p.stage <= output.stage);
                let inputs = match declared.as_ref().and_then(|d| d.get(o)) {
                    Some(reads) => reads.iter().copied().filter(readable).collect(),
                    None => (0..inputs.len()).filter(readable).collect(),
                };
                crate::compile::graph::OutputReads { stage: output.stage, inputs }
            })
            .collect()
    }
}

/// A zero-crossing function of a block: its name for the event log and the direction it
/// watches.
#[derive(Debug, Clone, PartialEq)]
pub struct WatchedCrossing {
    /// Declared in the block's spec (`slip`), or `z` and its index.
    pub name: String,
    /// The way it must cross zero to trigger an event.
    pub direction: crate::block::Direction,
}

/// A connection torn open to solve an algebraic loop.
#[derive(Debug, Clone)]
pub struct TornInput {
    /// The output that really drives the input.
    pub source_slot: usize,
    /// The slot the input reads: Newton's guess of the source's value.
    pub guess_slot: usize,
}

/// An algebraic loop: `order[range]` evaluated repeatedly while Newton's method drives
/// `source - guess` to zero on the torn connections.
#[derive(Debug, Clone)]
pub struct LoopInfo {
    /// Positions of the loop's block evaluations in the evaluation order
    /// ([`SystemReport::evaluation_order`]).
    pub range: Range<usize>,
    /// The torn connections: one Newton unknown each.
    pub torn: Vec<TornInput>,
    /// "algebraic loop of a, b, solved by Newton on the torn connection(s) b.out -> a.in",
    /// for `blocksim check` and errors.
    pub description: String,
}

/// Why an algebraic loop could not be solved, kept until the loop reads it.
#[derive(Debug, Clone, PartialEq)]
pub struct LoopFailure {
    /// Time of the evaluation that failed (s).
    pub t: f64,
    /// The loop's [`LoopInfo::description`], or which blocks' algebraic equations failed.
    pub description: String,
    /// Largest absolute residual at the last iterate.
    pub residual: f64,
}

/// Why the right-hand side could not be evaluated, as the system found it: kept for the
/// run's error while the solver reports only that the evaluation failed.
#[derive(Debug, Clone, PartialEq)]
pub enum RhsFailure {
    /// An output came out NaN or infinite.
    NonFiniteOutput {
        /// Time of the evaluation (s).
        t: f64,
        /// The block's name.
        block: String,
        /// The output's name.
        port: String,
        /// What it came out as.
        value: f64,
        /// `: ` and the block's own explanation, or empty.
        why: String,
    },
    /// A state's derivative came out NaN or infinite.
    NonFiniteDerivative {
        /// Time of the evaluation (s).
        t: f64,
        /// The block's name.
        block: String,
        /// The state's name.
        state: String,
        /// What it came out as.
        value: f64,
        /// `: ` and the block's own explanation, or empty.
        why: String,
    },
    /// An algebraic loop did not converge.
    Loop(LoopFailure),
}

/// A block's mode before and after one call of its event handler
/// ([`Block::mode_name`]), copied into buffers kept from one event to the next: a mode
/// check, at every sample hit of a controller, allocates nothing.
#[derive(Debug, Clone, Default)]
pub struct ModeChange {
    before: ModeName,
    after: ModeName,
}

impl ModeChange {
    /// The mode before the handler ran.
    pub fn before(&self) -> Option<&str> {
        self.before.get()
    }

    /// The mode after it.
    pub fn after(&self) -> Option<&str> {
        self.after.get()
    }
}

/// A mode's name, or none, in a buffer that keeps its capacity.
#[derive(Debug, Clone, Default)]
struct ModeName {
    text: String,
    named: bool,
}

impl ModeName {
    fn set(&mut self, name: Option<&str>) {
        self.text.clear();
        self.text.push_str(name.unwrap_or_default());
        self.named = name.is_some();
    }

    fn get(&self) -> Option<&str> {
        self.named.then_some(self.text.as_str())
    }
}

/// What `blocksim check` and a run's summary show of a compiled system
/// ([`System::report`]); its `Display` is `check`'s text.
#[derive(Debug, Clone, PartialEq)]
pub struct SystemReport {
    /// Every block, the rotational network included, in the model's order.
    pub blocks: Vec<BlockReport>,
    /// Block names in evaluation order; a block evaluated in stages appears once per
    /// stage (`name#2` is its second).
    pub evaluation_order: Vec<String>,
    /// Each algebraic loop and how it is solved.
    pub loops: Vec<String>,
    /// The rotational network's shafts, couplings and degrees of freedom, if any.
    pub mechanics: Option<String>,
    /// Continuous states, algebraic ones included.
    pub n_states: usize,
    /// Zero-crossing functions.
    pub n_zero_crossings: usize,
    /// Algebraic states.
    pub n_algebraic: usize,
}

/// One block of a [`SystemReport`].
#[derive(Debug, Clone, PartialEq)]
pub struct BlockReport {
    /// Hierarchical name.
    pub name: String,
    /// Block type.
    pub type_name: String,
    /// Inputs a model may connect (internal and absent ones left out).
    pub inputs: Vec<String>,
    /// Outputs a model may connect or log.
    pub outputs: Vec<String>,
    /// State names.
    pub states: Vec<String>,
    /// Sample period (s) of a discrete block.
    pub sample_period_s: Option<f64>,
    /// Whether it has modes.
    pub has_modes: bool,
}

impl std::fmt::Display for SystemReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(f, "blocks:")?;
        for b in &self.blocks {
            let mut extra = Vec::new();
            if !b.states.is_empty() {
                extra.push(format!("states [{}]", b.states.join(", ")));
            }
            if let Some(period_s) = b.sample_period_s {
                extra.push(format!("sampled every {period_s} s"));
            }
            if b.has_modes {
                extra.push("modes".into());
            }
            writeln!(
                f,
                "  {:<24} {:<16} in [{}] out [{}] {}",
                b.name,
                b.type_name,
                b.inputs.join(", "),
                b.outputs.join(", "),
                extra.join(", ")
            )?;
        }
        writeln!(f, "\nevaluation order: {}", self.evaluation_order.join(" -> "))?;
        for l in &self.loops {
            writeln!(f, "{l}")?;
        }
        if let Some(summary) = &self.mechanics {
            writeln!(f, "\nrotational network:\n{}", summary.trim_end())?;
        }
        if self.n_algebraic > 0 {
            writeln!(f, "{} algebraic variable(s): a DAE, run it with an implicit solver", self.n_algebraic)?;
        }
        Ok(())
    }
}

/// A compiled model: its blocks, sorted into evaluation order once, over flat state,
/// signal and input buffers. The simulation loop evaluates it and hands it to the solver
/// as an [`OdeSystem`]. Made by [`compile`](super::compile). Cloned to keep a pristine
/// copy for runs that start over (`Simulation::reset`).
#[derive(Clone)]
pub struct System {
    blocks: Vec<Box<dyn Block>>,
    /// Per block, in the order of the blocks (the model's, then the rotational network if
    /// there is one): names, ports and where its pieces live in the buffers.
    pub(crate) info: Vec<BlockInfo>,
    /// What is evaluated when, in which order.
    pub(crate) plan: Plan,
    /// The algebraic loops, in evaluation order; empty for most models.
    pub(crate) loops: Vec<LoopInfo>,
    /// Newton work space of the loops (residuals, Jacobian, step), sized for the largest.
    newton: Newton,
    /// The first loop failure since it was last taken.
    pub(crate) loop_failure: Option<LoopFailure>,
    /// What made the last right-hand-side evaluation fail, if it did.
    rhs_failure: Option<RhsFailure>,
    /// Shafts, couplings and degrees of freedom of the rotational network, if any.
    pub(crate) mechanics_summary: Option<String>,
    /// The rotational network's shafts and coupling rows, if there is one (linear analysis).
    pub(crate) network_layout: Option<NetworkLayout>,
    /// The first event a block could not handle: (block, time, why).
    pub(crate) event_failure: Option<(usize, f64, String)>,
    /// What compiling noticed that is allowed but likely not meant (a changed initial
    /// condition, ...); the run's own warnings are in `RunResult::warnings`.
    pub(crate) warnings: Vec<crate::Warning>,
    dae: DaeState,
    /// For every block input, the signal slot that drives it.
    input_slots: Vec<usize>,
    input_buf: Vec<f64>,
    /// The signal buffer as last evaluated: every block output at its slot
    /// ([`BlockInfo::outputs`]), then one slot per torn loop connection holding Newton's guess.
    pub(crate) signals: Vec<f64>,
    /// Number of continuous states of all blocks, algebraic ones included: the solver's
    /// dimension.
    pub(crate) n_states: usize,
    /// Number of zero-crossing functions of all blocks.
    pub(crate) n_zero_crossings: usize,
    /// Logged signals and their slots.
    pub(crate) logged: Vec<(SignalInfo, usize)>,
    /// Per state: algebraic (M_ii = 0, `derivatives` gives a residual).
    pub(crate) algebraic: Vec<bool>,
    /// Which derivatives may depend on which states ([`System::sparsity`]), once asked.
    sparsity: OnceLock<Sparsity>,
    /// The pattern in the blocks' current modes, where it is finer.
    mode_pattern: ModePattern,
    analytic: AnalyticJacobian,
    /// The connections between blocks this system was compiled from, for
    /// [`System::has_shape`].
    pub(crate) wiring: Vec<Wiring>,
    /// Where `signals` were last evaluated, and which blocks changed since (boxed: a
    /// system is moved by value, inside a `Simulation`, in results and errors).
    evaluated: Box<Evaluated>,
    /// A copy of the buffer and what it holds, to come back to
    /// ([`System::save_evaluation`]).
    saved: Box<SavedEvaluation>,
}

/// One connection of a compiled system: a block's output to a block's input, by index.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Wiring {
    /// (block, output).
    pub from: (usize, usize),
    /// (block, input).
    pub to: (usize, usize),
}

/// What sorting and tearing a model's blocks gave: everything of a [`System`] that does
/// not depend on its parameter values.
struct Layout {
    plan: Plan,
    sparsity: OnceLock<Sparsity>,
    loops: Vec<LoopInfo>,
    /// Per block input, the signal slot it reads (torn inputs: their guess's).
    input_slots: Vec<usize>,
    n_states: usize,
    /// Outputs, the zero slot of absent inputs, the guesses of torn connections.
    n_signals: usize,
    n_zero_crossings: usize,
}

impl System {
    pub(crate) fn new(
        blocks: Vec<Box<dyn Block>>,
        info: Vec<BlockInfo>,
        order: Vec<usize>,
        stages: Vec<u8>,
        loops: Vec<LoopInfo>,
        input_slots: Vec<usize>,
        n_states: usize,
        n_signals: usize,
        n_zero_crossings: usize,
        logged: Vec<(SignalInfo, usize)>,
    ) -> Self {
        let plan = Plan::new(&info, order, stages, &loops, &input_slots);
        let layout =
            Layout { plan, sparsity: OnceLock::new(), loops, input_slots, n_states, n_signals, n_zero_crossings };
        Self::assemble(blocks, info, layout, logged)
    }

    /// Whether blocks `info` wired by `wiring` have the shape this system was compiled
    /// from: the same blocks, ports, states, zero-crossing functions, sample times and
    /// connections. Where they are written may differ.
    pub(crate) fn has_shape(&self, info: &[BlockInfo], wiring: &[Wiring]) -> bool {
        self.wiring == wiring
            && self.info.len() == info.len()
            && self.info.iter().zip(info).all(|(a, b)| a.same_shape(b))
    }

    /// This system's plan over other blocks of its shape ([`System::has_shape`]): a
    /// fresh system, as compiling them would give, without sorting and tearing again.
    pub(crate) fn with_blocks(
        &self,
        blocks: Vec<Box<dyn Block>>,
        info: Vec<BlockInfo>,
        logged: Vec<(SignalInfo, usize)>,
    ) -> Self {
        let layout = Layout {
            plan: self.plan.clone(),
            sparsity: self.sparsity.clone(),
            loops: self.loops.clone(),
            input_slots: self.input_slots.clone(),
            n_states: self.n_states,
            n_signals: self.signals.len(),
            n_zero_crossings: self.n_zero_crossings,
        };
        let mut system = Self::assemble(blocks, info, layout, logged);
        system.wiring = self.wiring.clone();
        system
    }

    fn assemble(
        blocks: Vec<Box<dyn Block>>,
        info: Vec<BlockInfo>,
        layout: Layout,
        logged: Vec<(SignalInfo, usize)>,
    ) -> Self {
        let Layout { plan, sparsity, loops, input_slots, n_states, n_signals, n_zero_crossings } = layout;
        let mut algebraic = vec![false; n_states];
        for (block, info) in blocks.iter().zip(&info) {
            for (k, a) in block.algebraic_states().into_iter().enumerate().take(info.states.len()) {
                algebraic[info.states.start + k] = a;
            }
        }
        let entries = n_signals.saturating_mul(n_states);
        let analytic = AnalyticJacobian {
            // Sensitivities do not flow through the guesses of torn loop connections.
            available: (entries > ANALYTIC_JACOBIAN_MAX_ENTRIES || !loops.is_empty()).then_some(false),
            // Sized when first asked for: a model that never asks (an explicit solver; a
            // block that declines) never holds a network's dense partials.
            partials: vec![Partials::default(); info.len()],
            signal_sens: Vec::new(),
        };
        let newton = Newton::new(loops.iter().map(|l| l.torn.len()).max().unwrap_or(0));
        let indices: Vec<usize> = (0..n_states).filter(|&i| algebraic[i]).collect();
        let na = indices.len();
        let x0_alg = {
            let mut x0 = vec![0.0; n_states];
            for (b, i) in blocks.iter().zip(&info) {
                b.initial_states(&mut x0[i.states.clone()]);
            }
            indices.iter().map(|&i| x0[i]).collect()
        };
        let max_outputs = info.iter().map(|b| b.outputs.len()).max().unwrap_or(0);
        let mut state_owner = vec![0; n_states];
        for (b, i) in info.iter().enumerate() {
            state_owner[i.states.clone()].iter_mut().for_each(|o| *o = b);
        }
        let inputs: Vec<Range<usize>> = info.iter().map(|b| b.inputs.clone()).collect();
        let feedthrough: Vec<bool> = info.iter().flat_map(|b| b.ports.inputs.iter().map(|p| p.feedthrough)).collect();
        let reads_time: Vec<bool> = info.iter().map(|b| b.reads_time).collect();
        let evaluated = Box::new(Evaluated::new(
            n_signals,
            max_outputs,
            state_owner,
            &inputs,
            &input_slots,
            &feedthrough,
            &reads_time,
        ));
        let dae = DaeState {
            indices,
            eliminate: false,
            x_full: vec![0.0; n_states],
            dx: vec![0.0; n_states],
            last: x0_alg,
            newton: Newton::new(na),
        };
        let signals = vec![0.0; n_signals];
        let saved = Box::new(SavedEvaluation::for_system(&signals, &evaluated, &dae.last, &dae.x_full));
        System {
            dae,
            loops,
            newton,
            loop_failure: None,
            rhs_failure: None,
            event_failure: None,
            mechanics_summary: None,
            network_layout: None,
            warnings: Vec::new(),
            wiring: Vec::new(),
            algebraic,
            sparsity,
            mode_pattern: ModePattern::new(&blocks, &info),
            analytic,
            input_buf: vec![0.0; input_slots.len()],
            blocks,
            info,
            plan,
            input_slots,
            signals,
            n_states,
            n_zero_crossings,
            logged,
            evaluated,
            saved,
        }
    }

    /// Per block (the model's, then the rotational network if there is one): names,
    /// ports and where its pieces live in the buffers.
    pub fn blocks_info(&self) -> &[BlockInfo] {
        &self.info
    }

    /// Number of continuous states, algebraic ones included: the solver's dimension.
    pub fn n_states(&self) -> usize {
        self.n_states
    }

    /// Number of zero-crossing functions of all blocks.
    pub fn n_zero_crossings(&self) -> usize {
        self.n_zero_crossings
    }

    /// Per state: whether it is algebraic.
    pub fn algebraic(&self) -> &[bool] {
        &self.algebraic
    }

    /// Which derivatives may depend on which states, from the signal graph: worked out
    /// when first asked (an implicit solver's Jacobian), since explicit solvers never ask
    /// and a rigid gear train's pattern is a dense block, the square of its length.
    pub fn sparsity(&self) -> &Sparsity {
        self.sparsity.get_or_init(|| self.dependency_pattern(|_| None))
    }

    /// What compiling noticed that is allowed but likely not meant (a changed initial
    /// condition, ...); the run's own warnings are in `RunResult::warnings`.
    pub fn warnings(&self) -> &[crate::Warning] {
        &self.warnings
    }

    /// The logged signals and their slots in the signal buffer.
    pub fn logged(&self) -> &[(SignalInfo, usize)] {
        &self.logged
    }

    /// Shafts, couplings and degrees of freedom of the rotational network, if any.
    pub fn mechanics_summary(&self) -> Option<&str> {
        self.mechanics_summary.as_deref()
    }

    /// What `blocksim check` shows of the compiled system.
    pub fn report(&self) -> SystemReport {
        // A block evaluated in stages (the rotational network and its blocks) appears
        // once per stage: `name#2` is its second.
        let mut seen = vec![0usize; self.info.len()];
        let evaluation_order = self
            .plan
            .order
            .iter()
            .map(|&b| {
                seen[b] += 1;
                match seen[b] {
                    1 => self.info[b].name.clone(),
                    k => format!("{}#{k}", self.info[b].name),
                }
            })
            .collect();
        let connectable = |ports: &[crate::ports::Port]| {
            ports.iter().filter(|p| p.is_connectable()).map(|p| p.name.clone()).collect::<Vec<_>>()
        };
        SystemReport {
            blocks: self
                .info
                .iter()
                .map(|b| BlockReport {
                    name: b.name.clone(),
                    type_name: b.type_name.clone(),
                    inputs: connectable(&b.ports.inputs),
                    outputs: connectable(&b.ports.outputs),
                    states: b.state_names.clone(),
                    sample_period_s: b.sample_time.map(|st| st.period_s),
                    has_modes: b.has_modes,
                })
                .collect(),
            evaluation_order,
            loops: self.loops.iter().map(|l| l.description.clone()).collect(),
            mechanics: self.mechanics_summary.clone(),
            n_states: self.n_states,
            n_zero_crossings: self.n_zero_crossings,
            n_algebraic: self.algebraic.iter().filter(|&&a| a).count(),
        }
    }

    /// Number of blocks, the rotational network included.
    pub fn num_blocks(&self) -> usize {
        self.blocks.len()
    }

    /// The initial state vector from every block's [`Block::initial_states`] (algebraic
    /// states as the blocks guess them, not yet consistent).
    pub fn initial_states(&self) -> Vec<f64> {
        let mut x = vec![0.0; self.n_states];
        for (b, info) in self.blocks.iter().zip(&self.info) {
            b.initial_states(&mut x[info.states.clone()]);
        }
        x
    }

    /// Copy every input of block `b` from the signal buffer.
    fn gather(&mut self, b: usize) {
        let inputs = self.info[b].inputs.clone();
        let signals = &self.signals;
        for (u, &slot) in self.input_buf[inputs.clone()].iter_mut().zip(&self.input_slots[inputs]) {
            *u = signals[slot];
        }
    }

    /// Copy the (input, slot) pairs `entries` of [`plan::Gathers`].
    fn gather_entries(input_buf: &mut [f64], signals: &[f64], entries: &[(usize, usize)]) {
        for &(input, slot) in entries {
            input_buf[input] = signals[slot];
        }
    }

    /// Check the mode blocks in `flow` order (every block once; see
    /// [`super::graph::data_flow_order`]) instead of evaluation order.
    pub(crate) fn order_mode_checks(&mut self, flow: &[usize]) {
        self.plan.order_mode_checks(&self.info, flow);
    }

    /// Evaluate every block's outputs at (t, x), in order, solving algebraic loops.
    /// With algebraic variables eliminated (explicit solvers), they are first solved for
    /// from the differential states of `x`.
    pub fn eval_outputs(&mut self, t: f64, x: &[f64]) {
        self.evaluate_outputs(t, x, false);
    }

    /// The outputs a right-hand side's derivatives read at (t, x), those of the places
    /// [`plan::Plan::rhs_needs`] marks; the others are evaluated when the whole buffer is
    /// next asked for ([`System::eval_outputs`]).
    fn eval_rhs_outputs(&mut self, t: f64, x: &[f64]) {
        self.evaluate_outputs(t, x, true);
    }

    fn evaluate_outputs(&mut self, t: f64, x: &[f64], for_rhs: bool) {
        // Eliminated algebraic variables are solved for over all outputs.
        let skip = for_rhs && self.plan.units.any_left_out() && !self.dae.eliminate;
        let incremental = match self.evaluated.prepare(t, x) {
            Holds::All => {
                if !skip && self.evaluated.skipped() {
                    self.evaluate_units(UnitsOf::LeftOut, t, x);
                    self.evaluated.set_skipped(false);
                    if self.loop_failure.is_some() {
                        self.evaluated.forget();
                    }
                }
                return;
            }
            Holds::AllButChanged if !self.dae.eliminate => {
                self.outputs_incremental(t, x, skip);
                true
            }
            _ => {
                self.outputs_full(t, x, skip);
                false
            }
        };
        // A failed loop is tried again at the next evaluation, as before.
        if self.loop_failure.is_none() {
            self.evaluated.set(t, x, incremental);
            self.evaluated.set_skipped(skip);
        } else {
            self.evaluated.forget();
        }
    }

    /// `skip`: only the places a right-hand side needs.
    fn outputs_full(&mut self, t: f64, x: &[f64], skip: bool) {
        if self.dae.eliminate {
            let mut full = std::mem::take(&mut self.dae.x_full);
            full.copy_from_slice(x);
            for (k, &i) in self.dae.indices.iter().enumerate() {
                full[i] = self.dae.last[k];
            }
            if let Err(f) = self.solve_algebraic(t, &mut full) {
                self.loop_failure.get_or_insert(f);
            }
            for (k, &i) in self.dae.indices.iter().enumerate() {
                self.dae.last[k] = full[i];
            }
            self.outputs_raw(t, &full, UnitsOf::All);
            self.dae.x_full = full;
        } else {
            self.outputs_raw(t, x, if skip { UnitsOf::Rhs } else { UnitsOf::All });
        }
    }

    /// The signal buffer no longer holds the outputs at the point it was evaluated at: a
    /// block's mode or discrete state changed, or something wrote signals directly.
    pub(crate) fn outputs_changed(&mut self) {
        self.evaluated.forget();
    }

    /// The outputs at (t, x) of the units `which` ([`plan::Plan::units`]), the buffer
    /// holding nothing known before.
    fn outputs_raw(&mut self, t: f64, x: &[f64], which: UnitsOf) {
        self.evaluated.forget();
        self.evaluate_units(which, t, x);
    }

    /// Evaluate the units `which` of [`plan::Plan::units`], in order: a place, or an
    /// algebraic loop solved.
    fn evaluate_units(&mut self, which: UnitsOf, t: f64, x: &[f64]) {
        if which == UnitsOf::All {
            // Every place in order, without the list: most evaluations are these.
            let mut k = 0;
            while k < self.plan.order.len() {
                k = self.evaluate_unit(k, t, x);
            }
        } else {
            for u in self.plan.units.range(which) {
                self.evaluate_unit(self.plan.units.list[u], t, x);
            }
        }
    }

    /// Evaluate the unit at place `k` (a place, or an algebraic loop solved); returns
    /// the place after it.
    #[inline]
    fn evaluate_unit(&mut self, k: usize, t: f64, x: &[f64]) -> usize {
        match self.plan.loop_at[k] {
            Some(l) => {
                self.solve_loop(l, t, x);
                self.loops[l].range.end
            }
            None => {
                self.eval_place(k, t, x);
                k + 1
            }
        }
    }

    /// Evaluate the block at place `k` of the evaluation order, gathering the inputs
    /// that evaluation reads ([`plan::Gathers`]); a block whose outputs are its states
    /// has them copied instead ([`plan::Place::copies_states`]).
    fn eval_place(&mut self, k: usize, t: f64, x: &[f64]) {
        let place = &self.plan.places.at[k];
        if place.copies_states {
            for &(slot, state) in &self.plan.places.state_copies[place.entries.clone()] {
                self.signals[slot] = x[state];
            }
            return;
        }
        Self::gather_entries(&mut self.input_buf, &self.signals, self.plan.gathers.entries(place.entries.clone()));
        let ctx = Ctx { t, x: &x[place.states.clone()], u: &self.input_buf[place.inputs.clone()] };
        self.blocks[place.block].outputs_of_stage(&ctx, place.stage, &mut self.signals[place.outputs.clone()]);
    }

    fn eval_range(&mut self, range: Range<usize>, t: f64, x: &[f64]) {
        for k in range {
            self.eval_place(k, t, x);
        }
    }

    /// Derivatives at (t, x); outputs must be current. Eliminated algebraic variables
    /// get derivative zero: the integrator carries them unchanged, the system solves them.
    pub fn eval_derivatives(&mut self, t: f64, x: &[f64], dx: &mut [f64]) {
        if self.dae.eliminate {
            let full = std::mem::take(&mut self.dae.x_full);
            self.derivatives_raw(t, &full, dx);
            self.dae.x_full = full;
            for &i in &self.dae.indices {
                dx[i] = 0.0;
            }
        } else if self.holds_all(t, x) {
            self.derivatives_reusing(t, x, dx);
        } else {
            self.derivatives_raw(t, x, dx);
        }
    }

    fn derivatives_raw(&mut self, t: f64, x: &[f64], dx: &mut [f64]) {
        for k in 0..self.plan.state_blocks.len() {
            let b = self.plan.state_blocks[k];
            let states = self.info[b].states.clone();
            self.block_derivatives(b, t, x, &mut dx[states]);
        }
    }

    /// Block `b`'s derivatives at (t, x) into `dx` (its states' part), the outputs
    /// current (its feedthrough inputs gathered: [`plan::Gathers`]).
    fn block_derivatives(&mut self, b: usize, t: f64, x: &[f64], dx: &mut [f64]) {
        Self::gather_entries(&mut self.input_buf, &self.signals, self.plan.gathers.after_outputs(b));
        let info = &self.info[b];
        let ctx = Ctx { t, x: &x[info.states.clone()], u: &self.input_buf[info.inputs.clone()] };
        self.blocks[b].derivatives(&ctx, dx);
    }

    /// Zero-crossing functions at (t, x); outputs must be current.
    pub fn eval_zero_crossings(&mut self, t: f64, x: &[f64], z: &mut [f64]) {
        if self.plan.crossing_blocks.is_empty() {
            return;
        }
        let full = std::mem::take(&mut self.dae.x_full);
        let x = if self.dae.eliminate { &full[..] } else { x };
        for k in 0..self.plan.crossing_blocks.len() {
            let b = self.plan.crossing_blocks[k];
            Self::gather_entries(&mut self.input_buf, &self.signals, self.plan.gathers.after_outputs(b));
            let info = &self.info[b];
            let ctx = Ctx { t, x: &x[info.states.clone()], u: &self.input_buf[info.inputs.clone()] };
            self.blocks[b].zero_crossings(&ctx, &mut z[info.zero_crossings.clone()]);
        }
        self.dae.x_full = full;
    }

    /// Let explicit solvers run a model with algebraic variables: from now on they are
    /// solved for at every evaluation (Newton, warm-started) instead of integrated.
    pub fn eliminate_algebraic(&mut self, on: bool) {
        self.outputs_changed();
        self.dae.eliminate = on && !self.dae.indices.is_empty();
    }

    /// Outputs then zero crossings at a trial point (root location).
    pub fn zero_crossings_at(&mut self, t: f64, x: &[f64], z: &mut [f64]) {
        self.eval_outputs(t, x);
        self.eval_zero_crossings(t, x, z);
    }

    /// `: why` from block `b` ([`Block::explain_non_finite`]) after one of its outputs or
    /// derivatives came out non-finite at (t, x), with its inputs as last gathered; empty
    /// if it has nothing to say. Only on that error path, so it may allocate.
    fn explain_non_finite(&self, b: usize, t: f64, x: &[f64]) -> String {
        let info = &self.info[b];
        let x = if self.dae.eliminate { &self.dae.x_full[..] } else { x };
        let ctx = Ctx { t, x: &x[info.states.clone()], u: &self.input_buf[info.inputs.clone()] };
        self.blocks[b].explain_non_finite(&ctx).map(|why| format!(": {why}")).unwrap_or_default()
    }

    /// Keep `failure` for the run's error; the solver gets the run error's text (which
    /// names the failure's own time, not where the run stands).
    fn failed(&mut self, failure: RhsFailure) -> RhsError {
        let message = crate::sim::SimError::from_rhs(failure.clone(), f64::NAN).to_string();
        self.rhs_failure = Some(failure);
        RhsError { message }
    }

    /// What made the last right-hand-side evaluation fail, if it did, leaving none.
    pub fn take_rhs_failure(&mut self) -> Option<RhsFailure> {
        self.rhs_failure.take()
    }

    /// The block and port of the first non-finite output, if any.
    pub fn first_non_finite_output(&self) -> Option<(usize, usize)> {
        if all_finite(&self.signals) {
            return None;
        }
        let slot = self.signals.iter().position(|v| !v.is_finite())?;
        let b = self.info.iter().position(|i| i.outputs.contains(&slot))?;
        Some((b, slot - self.info[b].outputs.start))
    }

    /// The failure of the first non-finite output at (t, x), just evaluated, if any.
    pub(crate) fn non_finite_output(&self, t: f64, x: &[f64]) -> Option<RhsFailure> {
        let (b, p) = self.first_non_finite_output()?;
        let info = &self.info[b];
        Some(RhsFailure::NonFiniteOutput {
            t,
            block: info.name.clone(),
            port: info.ports.outputs[p].name.clone(),
            value: self.signals[info.outputs.start + p],
            why: self.explain_non_finite(b, t, x),
        })
    }

    /// When a right-hand side does not evaluate every output
    /// ([`plan::Gathers::derivatives_read_outputs`]: derivatives read none;
    /// [`plan::Plan::rhs_needs`]: they read only some), the outputs at (t, x), and why they
    /// could not be computed if they could not ([`System::unseen_output_failure`]).
    /// Otherwise nothing: a right-hand side evaluates and checks them.
    pub(crate) fn outputs_unseen_by_rhs(&mut self, t: f64, x: &[f64]) -> Option<RhsFailure> {
        if self.rhs_sees_every_output() {
            return None;
        }
        self.eval_outputs(t, x);
        self.output_failure(t, x)
    }

    /// When a right-hand side does not evaluate every output, why those just evaluated at
    /// (t, x) could not be computed, if they could not: an algebraic loop not solved, or
    /// a non-finite value. For the run loop, which evaluates them for its sinks and zero
    /// crossings anyway. Otherwise nothing: a right-hand side checks them.
    pub(crate) fn unseen_output_failure(&mut self, t: f64, x: &[f64]) -> Option<RhsFailure> {
        if self.rhs_sees_every_output() {
            return None;
        }
        self.output_failure(t, x)
    }

    /// Whether a right-hand side evaluates, and so checks, every output.
    fn rhs_sees_every_output(&self) -> bool {
        self.plan.gathers.derivatives_read_outputs && (!self.plan.units.any_left_out() || self.dae.eliminate)
    }

    /// Why the outputs just evaluated at (t, x) could not be computed, if they could not:
    /// an algebraic loop not solved (taken), or a non-finite value.
    fn output_failure(&mut self, t: f64, x: &[f64]) -> Option<RhsFailure> {
        if let Some(f) = self.loop_failure.take() {
            return Some(RhsFailure::Loop(f));
        }
        self.non_finite_output(t, x)
    }

    /// Block `info`'s inputs as the signal buffer holds them (a copy, for the tests of the
    /// declarations below).
    fn held_inputs(&self, info: &BlockInfo) -> Vec<f64> {
        self.input_slots[info.inputs.clone()].iter().map(|&slot| self.signals[slot]).collect()
    }

    /// The blocks that declare their outputs to be their states
    /// ([`Block::outputs_are_states`]) whose [`Block::outputs`] at (t, x), with the inputs
    /// the signal buffer holds, are not those states bit for bit (or whose declaration
    /// does not fit their ports and states): their names. For the tests of the
    /// declarations.
    pub fn undeclared_state_outputs(&self, t: f64, x: &[f64]) -> Vec<String> {
        let mut found = Vec::new();
        for (b, info) in self.info.iter().enumerate() {
            let Some(declared) = &info.state_outputs else { continue };
            let u = self.held_inputs(info);
            let states = &x[info.states.clone()];
            let mut y = vec![0.0; info.outputs.len()];
            self.blocks[b].outputs(&Ctx { t, x: states, u: &u }, &mut y);
            let holds = declared.len() == y.len()
                && declared.iter().zip(&y).all(|(&i, v)| states.get(i).is_some_and(|s| s.to_bits() == v.to_bits()));
            if !holds {
                found.push(info.name.clone());
            }
        }
        found
    }

    /// The blocks that declare they do not read the time ([`Block::reads_time`]) yet give
    /// other outputs or derivatives at `later_t` than at `t`, with the states `x` and the
    /// inputs the signal buffer holds: their names. For the tests of the declarations.
    pub fn undeclared_time_readers(&self, t: f64, x: &[f64], later_t: f64) -> Vec<String> {
        let bits = |v: &[f64]| v.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
        let mut found = Vec::new();
        for (b, info) in self.info.iter().enumerate().filter(|(_, info)| !info.reads_time) {
            let u = self.held_inputs(info);
            let at = |t: f64| {
                let ctx = Ctx { t, x: &x[info.states.clone()], u: &u };
                let (mut y, mut dx) = (vec![0.0; info.outputs.len()], vec![0.0; info.states.len()]);
                self.blocks[b].outputs(&ctx, &mut y);
                self.blocks[b].derivatives(&ctx, &mut dx);
                (bits(&y), bits(&dx))
            };
            if at(t) != at(later_t) {
                found.push(info.name.clone());
            }
        }
        found
    }

    /// The signal slot that drives input `i` (global input index).
    pub fn input_slot(&self, i: usize) -> usize {
        self.input_slots[i]
    }

    /// The block owning state `i`, and the state's name.
    pub fn state_owner(&self, i: usize) -> Option<(&str, &str)> {
        let info = self.info.iter().find(|b| b.states.contains(&i))?;
        Some((&info.name, info.state_names.get(i - info.states.start).map_or("?", String::as_str)))
    }

    /// Values of the logged signals, written into `out`.
    pub fn logged_values(&self, out: &mut [f64]) {
        for (o, (_, slot)) in out.iter_mut().zip(&self.logged) {
            *o = self.signals[*slot];
        }
    }
}

/// Whether every value is finite: a test of the exponent bits without an early exit, so
/// that it runs over the whole signal buffer in vector instructions (the buffer is checked
/// at every right-hand side). One added to the exponent field carries into the sign bit
/// only from all ones (NaN, +-inf), so the OR of the sums has its top bit set exactly when
/// some value is not finite: an and, an add and an or per value, fewer vector
/// instructions than a comparison and its conversion to an integer.
fn all_finite(values: &[f64]) -> bool {
    const EXPONENT: u64 = 0x7ff0_0000_0000_0000;
    const EXPONENT_ONE: u64 = 1 << 52;
    values.iter().fold(0u64, |any, v| any | ((v.to_bits() & EXPONENT) + EXPONENT_ONE)) >> 63 == 0
}

/// Algebraic variables: where they are, and the buffers to solve for them.
#[derive(Clone)]
struct DaeState {
    indices: Vec<usize>,
    /// Solve them at every evaluation (explicit solvers) instead of integrating them.
    eliminate: bool,
    x_full: Vec<f64>,
    dx: Vec<f64>,
    /// Last solution, the next solve's starting point.
    last: Vec<f64>,
    newton: Newton,
}

impl OdeSystem for System {
    fn dimension(&self) -> usize {
        self.n_states
    }

    fn jacobian_sparsity(&self) -> Option<&Sparsity> {
        Some(self.sparsity())
    }

    fn current_sparsity(&mut self) -> Option<CurrentSparsity<'_>> {
        self.mode_sparsity()
    }

    fn jacobian(&mut self, t: f64, x: &[f64], jac: &mut Jacobian) -> Result<bool, RhsError> {
        Ok(self.analytic_jacobian(t, x, jac))
    }

    fn algebraic_components(&self) -> Option<&[bool]> {
        self.has_algebraic_states().then_some(&self.algebraic[..])
    }

    fn rhs(&mut self, t: f64, x: &[f64], dx: &mut [f64]) -> Result<(), RhsError> {
        if self.rhs_failure.is_some() {
            self.rhs_failure = None;
        }
        if !self.plan.gathers.derivatives_read_outputs && !self.dae.eliminate {
            // Equations in their states alone: the buffer keeps the point it holds, and
            // what it knows of the derivatives there (which gather all their inputs).
            self.derivatives_raw(t, x, dx);
        } else {
            self.eval_rhs_outputs(t, x);
            if let Some(failure) = self.output_failure(t, x) {
                return Err(self.failed(failure));
            }
            // The buffer holds the outputs at (t, x), just evaluated.
            if self.dae.eliminate {
                self.eval_derivatives(t, x, dx);
            } else {
                self.derivatives_reusing(t, x, dx);
            }
        }
        if let Some(i) = (!all_finite(dx)).then(|| dx.iter().position(|v| !v.is_finite())).flatten() {
            let (block, state) = self.state_owner(i).unwrap_or(("?", "?"));
            let b = self.info.iter().position(|info| info.states.contains(&i)).unwrap_or(0);
            let failure = RhsFailure::NonFiniteDerivative {
                t,
                block: block.to_string(),
                state: state.to_string(),
                value: dx[i],
                why: self.explain_non_finite(b, t, x),
            };
            return Err(self.failed(failure));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::all_finite;

    #[test]
    fn all_finite_tells_nan_and_both_infinities_from_every_finite_value() {
        assert!(all_finite(&[]));
        assert!(all_finite(&[0.0, -0.0, 1.0, -f64::MAX, f64::MIN_POSITIVE, 5e-324]));
        for bad in [f64::NAN, -f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            for at in 0..9 {
                let mut v = vec![1.5; 9];
                v[at] = bad;
                assert!(!all_finite(&v), "{bad} at {at}");
            }
        }
        // Every sign and exponent, with mantissas from none to all bits set, alone and
        // beside the largest finite value.
        for sign_exponent in 0..(1u64 << 12) {
            for mantissa in [0, 1, 1 << 51, (1 << 52) - 1] {
                let v = f64::from_bits(sign_exponent << 52 | mantissa);
                assert_eq!(all_finite(&[v]), v.is_finite(), "{:#018x}", v.to_bits());
                assert_eq!(all_finite(&[f64::MAX, v, -f64::MAX]), v.is_finite(), "{:#018x}", v.to_bits());
            }
        }
    }
}
