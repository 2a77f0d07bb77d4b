//! A compiled system: blocks in evaluation order over flat buffers. Evaluating it never
//! allocates: inputs are gathered into one buffer by precomputed slot indices.

use std::ops::Range;

use blocksim_solvers::{Jacobian, OdeSystem, RhsError, Sparsity};

use crate::block::{Block, Ctx, EventCause, EventCtx, Partials, Ports, SampleTime};
use crate::sink::SignalInfo;
use crate::source::Span;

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
    /// Positions of the loop's block evaluations in [`System::order`].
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

/// Newton's tolerance on a torn connection: |source - guess| <= tol * (1 + |guess|).
/// Tight, since the loop's values feed the solvers' own error control and Jacobians.
const LOOP_TOLERANCE: f64 = 1e-12;
const LOOP_MAX_ITERATIONS: usize = 30;

/// A block's mode before and after one call of its event handler
/// ([`Block::mode_name`]).
#[derive(Debug, Clone, Default)]
pub struct ModeChange {
    /// Before the handler ran.
    pub before: Option<std::borrow::Cow<'static, str>>,
    /// After it.
    pub after: Option<std::borrow::Cow<'static, str>>,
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
    pub info: Vec<BlockInfo>,
    /// Evaluation order (indices into `blocks`); algebraic loops occupy ranges of it. A
    /// block with several port stages appears once per stage.
    pub order: Vec<usize>,
    /// For each position in `order`: whether it is the block's last (complete) evaluation.
    final_eval: Vec<bool>,
    /// The algebraic loops, in evaluation order; empty for most models.
    pub loops: Vec<LoopInfo>,
    /// For each position in `order`, the loop that starts there.
    loop_at: Vec<Option<usize>>,
    /// Newton work space of the loops (residuals, Jacobian, step), sized for the largest.
    newton: NewtonBuffers,
    /// The first loop failure since it was last taken.
    pub loop_failure: Option<LoopFailure>,
    /// What made the last right-hand-side evaluation fail, if it did.
    rhs_failure: Option<RhsFailure>,
    /// Shafts, couplings and degrees of freedom of the rotational network, if any.
    pub mechanics_summary: Option<String>,
    /// The first event a block could not handle: (block, time, why).
    pub event_failure: Option<(usize, f64, String)>,
    /// What compiling noticed that is allowed but likely not meant (a changed initial
    /// condition, ...); the run's own warnings are in `RunResult::warnings`.
    pub warnings: Vec<crate::Warning>,
    dae: DaeState,
    /// For every block input, the signal slot that drives it.
    input_slots: Vec<usize>,
    input_buf: Vec<f64>,
    /// The signal buffer as last evaluated: every block output at its slot
    /// ([`BlockInfo::outputs`]), then one slot per torn loop connection holding Newton's guess.
    pub signals: Vec<f64>,
    /// Number of continuous states of all blocks, algebraic ones included: the solver's
    /// dimension.
    pub n_states: usize,
    /// Number of zero-crossing functions of all blocks.
    pub n_zero_crossings: usize,
    /// Logged signals and their slots.
    pub logged: Vec<(SignalInfo, usize)>,
    /// Blocks with modes, in data-flow order: the order of mode checks.
    pub(crate) mode_blocks: Vec<usize>,
    /// Blocks with a sample time, in evaluation order.
    pub(crate) sampled_blocks: Vec<usize>,
    /// Blocks with a major-step hook, in evaluation order.
    pub(crate) major_step_blocks: Vec<usize>,
    state_blocks: Vec<usize>,
    /// Per state: algebraic (M_ii = 0, `derivatives` gives a residual).
    pub algebraic: Vec<bool>,
    /// Which derivatives may depend on which states, from the signal graph.
    pub sparsity: Sparsity,
    analytic: AnalyticJacobian,
}

/// Buffers of the analytic Jacobian, and whether every block can supply partials.
#[derive(Clone)]
struct AnalyticJacobian {
    /// `None` until tried; `Some(false)` once a block declined (then finite differences).
    available: Option<bool>,
    partials: Vec<Partials>,
    /// d(signal)/d(x), n_signals x n_states, row-major.
    signal_sens: Vec<f64>,
}

/// Largest n_signals * n_states for which the dense sensitivities of the analytic
/// Jacobian are kept; larger systems use coloured finite differences.
const ANALYTIC_JACOBIAN_MAX_ENTRIES: usize = 4_000_000;

impl System {
    pub(crate) fn new(
        blocks: Vec<Box<dyn Block>>,
        info: Vec<BlockInfo>,
        order: Vec<usize>,
        loops: Vec<LoopInfo>,
        input_slots: Vec<usize>,
        n_states: usize,
        n_signals: usize,
        n_zero_crossings: usize,
        logged: Vec<(SignalInfo, usize)>,
    ) -> Self {
        // A block with several stages appears once per stage in `order`; its final
        // evaluation (all outputs valid) is the last.
        let mut final_eval = vec![false; order.len()];
        let mut seen = vec![false; info.len()];
        for k in (0..order.len()).rev() {
            final_eval[k] = !std::mem::replace(&mut seen[order[k]], true);
        }
        let unique: Vec<usize> = order.iter().zip(&final_eval).filter(|(_, &f)| f).map(|(&b, _)| b).collect();
        let select =
            |f: &dyn Fn(&BlockInfo) -> bool| unique.iter().copied().filter(|&b| f(&info[b])).collect::<Vec<_>>();
        let mode_blocks = select(&|b| b.has_modes);
        let sampled_blocks = select(&|b| b.sample_time.is_some());
        let major_step_blocks = select(&|b| b.wants_major_steps);
        let state_blocks = select(&|b| !b.states.is_empty());
        let mut algebraic = vec![false; n_states];
        for (block, info) in blocks.iter().zip(&info) {
            for (k, a) in block.algebraic_states().into_iter().enumerate().take(info.states.len()) {
                algebraic[info.states.start + k] = a;
            }
        }
        // Dependencies follow the real connections, not the guesses of torn ones.
        let mut real_slots = input_slots.clone();
        for l in &loops {
            for torn in &l.torn {
                for s in real_slots.iter_mut().filter(|s| **s == torn.guess_slot) {
                    *s = torn.source_slot;
                }
            }
        }
        let sparsity = state_dependencies(&info, &order, &real_slots, n_states, n_signals);
        let partials = info.iter().map(|b| Partials::new(b.states.len(), b.inputs.len(), b.outputs.len())).collect();
        let entries = n_signals.saturating_mul(n_states);
        let analytic = AnalyticJacobian {
            // Sensitivities do not flow through the guesses of torn loop connections.
            available: (entries > ANALYTIC_JACOBIAN_MAX_ENTRIES || !loops.is_empty()).then_some(false),
            partials,
            signal_sens: if entries > ANALYTIC_JACOBIAN_MAX_ENTRIES { Vec::new() } else { vec![0.0; entries] },
        };
        let mut loop_at = vec![None; order.len()];
        for (l, lp) in loops.iter().enumerate() {
            loop_at[lp.range.start] = Some(l);
        }
        let m = loops.iter().map(|l| l.torn.len()).max().unwrap_or(0);
        let newton = NewtonBuffers {
            residual: vec![0.0; m],
            perturbed: vec![0.0; m],
            jacobian: vec![0.0; m * m],
            step: vec![0.0; m],
        };
        let indices: Vec<usize> = (0..n_states).filter(|&i| algebraic[i]).collect();
        let na = indices.len();
        let x0_alg = {
            let mut x0 = vec![0.0; n_states];
            for (b, i) in blocks.iter().zip(&info) {
                b.initial_states(&mut x0[i.states.clone()]);
            }
            indices.iter().map(|&i| x0[i]).collect()
        };
        let dae = DaeState {
            indices,
            eliminate: false,
            x_full: vec![0.0; n_states],
            dx: vec![0.0; n_states],
            last: x0_alg,
            newton: NewtonBuffers {
                residual: vec![0.0; na],
                perturbed: vec![0.0; na],
                jacobian: vec![0.0; na * na],
                step: vec![0.0; na],
            },
        };
        System {
            dae,
            loops,
            loop_at,
            newton,
            loop_failure: None,
            rhs_failure: None,
            event_failure: None,
            mechanics_summary: None,
            warnings: Vec::new(),
            algebraic,
            sparsity,
            analytic,
            input_buf: vec![0.0; input_slots.len()],
            blocks,
            info,
            order,
            final_eval,
            input_slots,
            signals: vec![0.0; n_signals],
            n_states,
            n_zero_crossings,
            logged,
            mode_blocks,
            sampled_blocks,
            major_step_blocks,
            state_blocks,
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

    fn gather(&mut self, b: usize) {
        for i in self.info[b].inputs.clone() {
            self.input_buf[i] = self.signals[self.input_slots[i]];
        }
    }

    /// Check the mode blocks in `flow` order (every block once; see
    /// [`super::graph::data_flow_order`]) instead of evaluation order.
    pub(crate) fn order_mode_checks(&mut self, flow: &[usize]) {
        self.mode_blocks = flow.iter().copied().filter(|&b| self.info[b].has_modes).collect();
    }

    /// Evaluate every block's outputs at (t, x), in order, solving algebraic loops.
    /// With algebraic variables eliminated (explicit solvers), they are first solved for
    /// from the differential states of `x`.
    pub fn eval_outputs(&mut self, t: f64, x: &[f64]) {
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
            self.outputs_raw(t, &full);
            self.dae.x_full = full;
        } else {
            self.outputs_raw(t, x);
        }
    }

    fn outputs_raw(&mut self, t: f64, x: &[f64]) {
        let mut k = 0;
        while k < self.order.len() {
            if let Some(l) = self.loop_at[k] {
                self.solve_loop(l, t, x);
                k = self.loops[l].range.end;
            } else {
                self.eval_block(self.order[k], t, x);
                k += 1;
            }
        }
    }

    fn eval_block(&mut self, b: usize, t: f64, x: &[f64]) {
        self.gather(b);
        let info = &self.info[b];
        let ctx = Ctx { t, x: &x[info.states.clone()], u: &self.input_buf[info.inputs.clone()] };
        self.blocks[b].outputs(&ctx, &mut self.signals[info.outputs.clone()]);
    }

    fn eval_range(&mut self, range: Range<usize>, t: f64, x: &[f64]) {
        for k in range {
            self.eval_block(self.order[k], t, x);
        }
    }

    /// Newton's method on the torn connections of loop `l`, starting from the last
    /// solution (so a smooth run needs one iteration per evaluation), with a
    /// finite-difference Jacobian of the residuals `source - guess`.
    fn solve_loop(&mut self, l: usize, t: f64, x: &[f64]) {
        let range = self.loops[l].range.clone();
        let m = self.loops[l].torn.len();
        for _ in 0..LOOP_MAX_ITERATIONS {
            self.eval_range(range.clone(), t, x);
            let mut converged = true;
            for (i, torn) in self.loops[l].torn.iter().enumerate() {
                let (source, guess) = (self.signals[torn.source_slot], self.signals[torn.guess_slot]);
                self.newton.residual[i] = source - guess;
                converged &= (source - guess).abs() <= LOOP_TOLERANCE * (1.0 + guess.abs());
            }
            if converged {
                return;
            }
            for j in 0..m {
                let slot = self.loops[l].torn[j].guess_slot;
                let g = self.signals[slot];
                let h = f64::EPSILON.sqrt() * g.abs().max(1.0);
                self.signals[slot] = g + h;
                self.eval_range(range.clone(), t, x);
                for (i, torn) in self.loops[l].torn.iter().enumerate() {
                    let r = self.signals[torn.source_slot] - self.signals[torn.guess_slot];
                    self.newton.jacobian[i * m + j] = (r - self.newton.residual[i]) / h;
                }
                self.signals[slot] = g;
            }
            if !self.newton.solve(m) {
                break;
            }
            for j in 0..m {
                let slot = self.loops[l].torn[j].guess_slot;
                self.signals[slot] += self.newton.step[j];
            }
        }
        // Not converged: keep the last evaluation and report it once.
        let residual = self.newton.residual[..m].iter().fold(0.0_f64, |a, r| a.max(r.abs()));
        if self.loop_failure.is_none() {
            self.loop_failure = Some(LoopFailure { t, description: self.loops[l].description.clone(), residual });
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
        } else {
            self.derivatives_raw(t, x, dx);
        }
    }

    fn derivatives_raw(&mut self, t: f64, x: &[f64], dx: &mut [f64]) {
        for k in 0..self.state_blocks.len() {
            let b = self.state_blocks[k];
            self.gather(b);
            let info = &self.info[b];
            let ctx = Ctx { t, x: &x[info.states.clone()], u: &self.input_buf[info.inputs.clone()] };
            self.blocks[b].derivatives(&ctx, &mut dx[info.states.clone()]);
        }
    }

    /// Zero-crossing functions at (t, x); outputs must be current.
    pub fn eval_zero_crossings(&mut self, t: f64, x: &[f64], z: &mut [f64]) {
        let full = std::mem::take(&mut self.dae.x_full);
        let x = if self.dae.eliminate { &full[..] } else { x };
        for b in 0..self.blocks.len() {
            if self.info[b].zero_crossings.is_empty() {
                continue;
            }
            self.gather(b);
            let info = &self.info[b];
            let ctx = Ctx { t, x: &x[info.states.clone()], u: &self.input_buf[info.inputs.clone()] };
            self.blocks[b].zero_crossings(&ctx, &mut z[info.zero_crossings.clone()]);
        }
        self.dae.x_full = full;
    }

    /// Let explicit solvers run a model with algebraic variables: from now on they are
    /// solved for at every evaluation (Newton, warm-started) instead of integrated.
    pub fn eliminate_algebraic(&mut self, on: bool) {
        self.dae.eliminate = on && !self.dae.indices.is_empty();
    }

    /// Make the algebraic variables of `x` consistent with its differential states
    /// (Newton on the residuals, finite-difference Jacobian over the algebraic
    /// variables). Used at the start, after events, and at every evaluation when they
    /// are eliminated.
    pub fn solve_algebraic(&mut self, t: f64, x: &mut [f64]) -> Result<(), LoopFailure> {
        let m = self.dae.indices.len();
        if m == 0 {
            return Ok(());
        }
        let mut dx = std::mem::take(&mut self.dae.dx);
        let mut result = Err(0.0);
        for _ in 0..LOOP_MAX_ITERATIONS {
            self.outputs_raw(t, x);
            self.derivatives_raw(t, x, &mut dx);
            let mut converged = true;
            for (k, &i) in self.dae.indices.iter().enumerate() {
                self.dae.newton.residual[k] = dx[i];
                converged &= dx[i].abs() <= LOOP_TOLERANCE * (1.0 + x[i].abs());
            }
            if converged {
                result = Ok(());
                break;
            }
            for j in 0..m {
                let col = self.dae.indices[j];
                let z = x[col];
                let h = f64::EPSILON.sqrt() * z.abs().max(1.0);
                x[col] = z + h;
                self.outputs_raw(t, x);
                self.derivatives_raw(t, x, &mut dx);
                for (k, &i) in self.dae.indices.iter().enumerate() {
                    self.dae.newton.jacobian[k * m + j] = (dx[i] - self.dae.newton.residual[k]) / h;
                }
                x[col] = z;
            }
            if !self.dae.newton.solve(m) {
                break;
            }
            for (k, &i) in self.dae.indices.iter().enumerate() {
                x[i] += self.dae.newton.step[k];
            }
        }
        self.dae.dx = dx;
        result.map_err(|_: f64| {
            let residual = self.dae.newton.residual[..m].iter().fold(0.0_f64, |a, r| a.max(r.abs()));
            let blocks: Vec<&str> = self
                .info
                .iter()
                .filter(|b| b.states.clone().any(|i| self.algebraic[i]))
                .map(|b| b.name.as_str())
                .collect();
            LoopFailure { t, description: format!("the algebraic equations of {}", blocks.join(", ")), residual }
        })
    }

    /// Outputs then zero crossings at a trial point (root location).
    pub fn zero_crossings_at(&mut self, t: f64, x: &[f64], z: &mut [f64]) {
        self.eval_outputs(t, x);
        self.eval_zero_crossings(t, x, z);
    }

    /// Call block `b`'s event handler; returns whether it changed anything, with its
    /// messages appended to `messages` and its mode before and after in `modes`.
    pub fn handle_event(
        &mut self,
        b: usize,
        t: f64,
        cause: EventCause,
        x: &mut [f64],
        messages: &mut Vec<String>,
        modes: &mut ModeChange,
    ) -> bool {
        modes.before = self.blocks[b].mode_name();
        self.gather(b);
        let info = &self.info[b];
        let mut ev =
            EventCtx::new(t, cause, &mut x[info.states.clone()], &self.input_buf[info.inputs.clone()], messages);
        self.blocks[b].on_event(&mut ev);
        if let Some(why) = ev.take_failure() {
            self.event_failure.get_or_insert((b, t, why));
        }
        let changed = ev.has_changed();
        modes.after = self.blocks[b].mode_name();
        changed
    }

    /// The log's kind of event for `cause` at block `b`, its zero crossing named.
    pub fn event_kind(&self, b: usize, cause: EventCause) -> crate::sink::EventKind {
        match cause {
            EventCause::ZeroCrossing { index, direction } => crate::sink::EventKind::ZeroCrossing {
                name: self.info[b].watched[index.index()].name.clone(),
                direction,
            },
            EventCause::TimeEvent => crate::sink::EventKind::TimeEvent,
            EventCause::ModeCheck => crate::sink::EventKind::ModeCheck,
        }
    }

    /// Block `b`'s next time event after `t` ([`Block::next_time_event`]).
    pub fn next_time_event(&self, b: usize, t: f64) -> Option<f64> {
        self.blocks[b].next_time_event(t)
    }

    /// At a sample hit of the blocks in `hits` (in evaluation order): latch their outputs
    /// in one ordered pass over all blocks, then advance their discrete states.
    pub fn sample_hit(&mut self, t: f64, x: &[f64], hits: &[bool]) {
        for k in 0..self.order.len() {
            let b = self.order[k];
            self.gather(b);
            let info = &self.info[b];
            let ctx = Ctx { t, x: &x[info.states.clone()], u: &self.input_buf[info.inputs.clone()] };
            let y = &mut self.signals[info.outputs.clone()];
            if hits[b] && self.final_eval[k] {
                self.blocks[b].sample_outputs(&ctx, y);
            } else {
                self.blocks[b].outputs(&ctx, y);
            }
        }
        for k in 0..self.sampled_blocks.len() {
            let b = self.sampled_blocks[k];
            if hits[b] {
                self.gather(b);
                let info = &self.info[b];
                let ctx = Ctx { t, x: &x[info.states.clone()], u: &self.input_buf[info.inputs.clone()] };
                self.blocks[b].sample_update(&ctx);
            }
        }
    }

    /// After an accepted step (outputs current): the major-step hooks. True if any
    /// block's outputs changed.
    pub fn major_step(&mut self, t: f64, x: &[f64]) -> bool {
        let mut changed = false;
        for k in 0..self.major_step_blocks.len() {
            let b = self.major_step_blocks[k];
            self.gather(b);
            let info = &self.info[b];
            let ctx = Ctx { t, x: &x[info.states.clone()], u: &self.input_buf[info.inputs.clone()] };
            changed |= self.blocks[b].major_step(&ctx);
        }
        changed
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

    /// Keep `failure` for the run's error; the solver gets its text.
    fn failed(&mut self, failure: RhsFailure) -> RhsError {
        let message = match &failure {
            RhsFailure::NonFiniteOutput { t, block, port, value, why } => {
                format!("output `{block}.{port}` is {value} at t = {t} s{why}")
            }
            RhsFailure::NonFiniteDerivative { t, block, state, value, why } => {
                format!("derivative of state `{state}` of block `{block}` is {value} at t = {t} s{why}")
            }
            RhsFailure::Loop(f) => {
                format!("{} did not converge at t = {} s (residual {:e})", f.description, f.t, f.residual)
            }
        };
        self.rhs_failure = Some(failure);
        RhsError { message }
    }

    /// What made the last right-hand-side evaluation fail, if it did, leaving none.
    pub fn take_rhs_failure(&mut self) -> Option<RhsFailure> {
        self.rhs_failure.take()
    }

    /// The block and port of the first non-finite output, if any.
    pub fn first_non_finite_output(&self) -> Option<(usize, usize)> {
        let slot = self.signals.iter().position(|v| !v.is_finite())?;
        let b = self.info.iter().position(|i| i.outputs.contains(&slot))?;
        Some((b, slot - self.info[b].outputs.start))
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

    /// The block owning zero-crossing function `i`.
    pub fn zero_crossing_owner(&self, i: usize) -> usize {
        self.info.iter().position(|b| b.zero_crossings.contains(&i)).unwrap_or(0)
    }

    /// The direction that triggers zero-crossing function `i` (global index), as its block
    /// declares.
    pub fn zero_crossing_direction(&self, i: usize) -> crate::block::Direction {
        let b = self.zero_crossing_owner(i);
        self.info[b].watched[i - self.info[b].zero_crossings.start].direction
    }

    /// Values of the logged signals, written into `out`.
    pub fn logged_values(&self, out: &mut [f64]) {
        for (o, (_, slot)) in out.iter_mut().zip(&self.logged) {
            *o = self.signals[*slot];
        }
    }
}

impl System {
    /// Whether any state is algebraic.
    pub fn has_algebraic_states(&self) -> bool {
        self.algebraic.iter().any(|&a| a)
    }

    /// The analytic Jacobian, by the chain rule through the signal graph from every
    /// block's partials; `false` if some block does not supply them.
    fn analytic_jacobian(&mut self, t: f64, x: &[f64], jac: &mut Jacobian) -> bool {
        if self.analytic.available == Some(false) {
            return false;
        }
        let n = self.n_states;
        self.eval_outputs(t, x);
        self.analytic.signal_sens.iter_mut().for_each(|v| *v = 0.0);
        // Outputs in evaluation order: their feedthrough inputs are already known.
        for k in 0..self.order.len() {
            let b = self.order[k];
            if !self.final_eval[k] {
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
        for k in 0..self.state_blocks.len() {
            let b = self.state_blocks[k];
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
/// derivatives on its own states and everything any of its inputs depends on.
fn state_dependencies(
    info: &[BlockInfo],
    order: &[usize],
    input_slots: &[usize],
    n_states: usize,
    n_signals: usize,
) -> Sparsity {
    let mut signal_deps: Vec<Vec<usize>> = vec![Vec::new(); n_signals];
    let merge = |into: &mut Vec<usize>, from: &[usize]| {
        into.extend_from_slice(from);
        into.sort_unstable();
        into.dedup();
    };
    // In evaluation order one pass suffices; inside algebraic loops a source may come
    // later, so repeat until nothing grows (sets only grow, so this ends).
    loop {
        let mut grew = false;
        for &b in order {
            let bi = &info[b];
            let mut deps: Vec<usize> = bi.states.clone().collect();
            for (k, i) in bi.inputs.clone().enumerate() {
                if bi.ports.inputs[k].feedthrough {
                    let src = signal_deps[input_slots[i]].clone();
                    merge(&mut deps, &src);
                }
            }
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
        let mut deps: Vec<usize> = bi.states.clone().collect();
        for i in bi.inputs.clone() {
            merge(&mut deps, &signal_deps[input_slots[i]]);
        }
        for &j in &deps {
            columns[j].extend(bi.states.clone());
        }
    }
    Sparsity::from_columns(n_states, &columns)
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
    newton: NewtonBuffers,
}

/// Work space of the loop Newton iterations, allocated once.
#[derive(Clone)]
struct NewtonBuffers {
    residual: Vec<f64>,
    perturbed: Vec<f64>,
    /// Row-major m x m.
    jacobian: Vec<f64>,
    step: Vec<f64>,
}

impl NewtonBuffers {
    /// step = -J^-1 residual by Gaussian elimination with partial pivoting, in place (the
    /// systems are a few torn connections; a general LU would allocate at every call).
    /// False if J is singular.
    fn solve(&mut self, m: usize) -> bool {
        let a = &mut self.jacobian;
        let b = &mut self.perturbed;
        for i in 0..m {
            b[i] = -self.residual[i];
        }
        for col in 0..m {
            let pivot = (col..m).max_by(|&p, &q| a[p * m + col].abs().total_cmp(&a[q * m + col].abs())).unwrap_or(col);
            if a[pivot * m + col].abs() < 1e-300 {
                return false;
            }
            if pivot != col {
                for k in 0..m {
                    a.swap(col * m + k, pivot * m + k);
                }
                b.swap(col, pivot);
            }
            for row in col + 1..m {
                let f = a[row * m + col] / a[col * m + col];
                for k in col..m {
                    a[row * m + k] -= f * a[col * m + k];
                }
                b[row] -= f * b[col];
            }
        }
        for row in (0..m).rev() {
            let mut v = b[row];
            for k in row + 1..m {
                v -= a[row * m + k] * self.step[k];
            }
            self.step[row] = v / a[row * m + row];
        }
        true
    }
}

impl OdeSystem for System {
    fn dimension(&self) -> usize {
        self.n_states
    }

    fn jacobian_sparsity(&self) -> Option<&Sparsity> {
        Some(&self.sparsity)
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
        self.eval_outputs(t, x);
        if let Some(f) = self.loop_failure.take() {
            return Err(self.failed(RhsFailure::Loop(f)));
        }
        if let Some((b, p)) = self.first_non_finite_output() {
            let info = &self.info[b];
            return Err(self.failed(RhsFailure::NonFiniteOutput {
                t,
                block: info.name.clone(),
                port: info.ports.outputs[p].name.clone(),
                value: self.signals[info.outputs.start + p],
                why: self.explain_non_finite(b, t, x),
            }));
        }
        self.eval_derivatives(t, x, dx);
        if let Some(i) = dx.iter().position(|v| !v.is_finite()) {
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
