//! What the signal buffer holds: the outputs at the point (t, x) it was last evaluated
//! at, except for the blocks that changed since (a mode, a discrete state). Outputs are a
//! function of (t, x), the inputs and the block's own mode and discrete state
//! (`Block::outputs` takes `&self`), and so are derivatives. Hence
//! - at the same point with nothing changed, evaluating again gives the same values bit
//!   for bit: the loop asks for the outputs at a step's end after the solver's last
//!   evaluation was there, and again after accepting the step;
//! - at the same time after some blocks changed (an event handler, a sample hit) or with
//!   some states changed (a finite-difference Jacobian perturbs a few at a time), only
//!   those blocks (the owners of the changed states) and the blocks whose inputs then
//!   change need evaluating again, in evaluation order: every other block would compute
//!   what it holds. A block's derivatives likewise: those of a block that did not change
//!   and whose inputs did not are the ones computed at the previous point;
//! - at a new time, the same holds with the blocks that read the time among the changed
//!   ones: a block that declares it does not (`Block::reads_time`) computes from its
//!   states and inputs alone, so with those unmoved it would compute what it holds. The
//!   first Newton iterate of a fixed-step implicit step is the state at the step's start
//!   (models/amt4_us06.toml: about half the evaluations of most blocks see nothing move).
//!
//! Algebraic loops too: a Newton solve ends on an evaluation at the solution it returns,
//! so a solve of the same loop with the same inputs starting there accepts it at once. A
//! loop with a changed block or input is solved again from its current guesses, as a full
//! evaluation would.
//!
//! A right-hand side evaluates only the places its derivatives read
//! ([`super::plan::Plan::rhs_needs`]); after it the others hold another point's outputs
//! (`Evaluated::skipped`) until the whole buffer is next asked for, when they are evaluated,
//! in order, from the rest.

use super::plan::UnitsOf;
use super::System;
use crate::block::Ctx;

/// Above this fraction of the states changed, a point at the same time is evaluated in
/// full rather than incrementally (a finite-difference Jacobian perturbs one group of
/// columns at a time, restoring the last).
const MAX_MOVED_STATES_FRACTION: f64 = 0.25;

/// Above this fraction of the blocks reading the time ([`crate::Block::reads_time`]), a
/// point at a new time is evaluated in full rather than incrementally.
const MAX_TIME_READERS_FRACTION: f64 = 0.5;

/// The point the signal buffer was evaluated at, and which blocks changed since.
#[derive(Clone)]
pub(super) struct Evaluated {
    /// `None`: the buffer is not known to hold the outputs at any point.
    t: Option<f64>,
    x: Vec<f64>,
    /// Per block: its mode or discrete state changed since; its outputs may differ.
    dirty: Vec<bool>,
    any_dirty: bool,
    /// Of the last incremental pass, per block: it was changed when the pass started.
    pass_dirty: Vec<bool>,
    /// Of the last incremental pass, per block: one of its inputs changed in the pass
    /// (its derivatives may differ).
    input_moved: Vec<bool>,
    /// Of the last incremental pass, per block: one of its feedthrough inputs changed in
    /// the pass (its outputs may differ; `Block::outputs` reads no other input).
    feedthrough_moved: Vec<bool>,
    /// The blocks reading each signal slot, and whether through a feedthrough input:
    /// `readers[reader_start[s]..reader_start[s + 1]]`.
    reader_start: Vec<usize>,
    readers: Vec<(usize, bool)>,
    /// Scratch: a block's outputs before it is evaluated again.
    before: Vec<f64>,
    /// The block owning each state.
    state_owner: Vec<usize>,
    /// The derivatives last computed, and where.
    dx: Vec<f64>,
    dx_at: DerivativesAt,
    /// The blocks whose outputs or derivatives read the time itself
    /// ([`crate::Block::reads_time`]), if few enough that a point at a new time is worth
    /// evaluating incrementally; `None`: a new time is evaluated in full.
    time_readers: Option<Vec<usize>>,
    /// The places a right-hand side leaves out ([`super::plan::Plan::rhs_needs`]) hold
    /// the outputs of other points: the last evaluation at this point was a right-hand
    /// side's.
    skipped: bool,
}

/// Where [`Evaluated::dx`] was computed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum DerivativesAt {
    /// Nowhere the buffer knows of.
    Unknown,
    /// At the point the buffer holds.
    Here,
    /// At the point the buffer held before the last pass, which was incremental.
    BeforeLastPass,
}

/// What the buffer holds of the outputs at a point.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Holds {
    /// All of them.
    All,
    /// All but those of the blocks that changed, and what depends on them.
    AllButChanged,
    /// Nothing known.
    Nothing,
}

impl Evaluated {
    /// For `input_slots` (per block input, the slot it reads) of blocks whose inputs are
    /// `inputs[b]`, `feedthrough` telling which inputs are (per block input).
    pub(super) fn new(
        n_signals: usize,
        max_outputs: usize,
        state_owner: Vec<usize>,
        inputs: &[std::ops::Range<usize>],
        input_slots: &[usize],
        feedthrough: &[bool],
        reads_time: &[bool],
    ) -> Self {
        let n_states = state_owner.len();
        let n_blocks = inputs.len();
        let mut by_slot: Vec<Vec<(usize, bool)>> = vec![Vec::new(); n_signals];
        for (b, range) in inputs.iter().enumerate() {
            for i in range.clone() {
                let readers = &mut by_slot[input_slots[i]];
                match readers.last_mut() {
                    Some((last, ft)) if *last == b => *ft |= feedthrough[i],
                    _ => readers.push((b, feedthrough[i])),
                }
            }
        }
        let mut reader_start = Vec::with_capacity(n_signals + 1);
        let mut readers = Vec::new();
        for blocks in &by_slot {
            reader_start.push(readers.len());
            readers.extend_from_slice(blocks);
        }
        reader_start.push(readers.len());
        Evaluated {
            t: None,
            x: Vec::with_capacity(n_states),
            dirty: vec![false; n_blocks],
            any_dirty: false,
            pass_dirty: vec![false; n_blocks],
            input_moved: vec![false; n_blocks],
            feedthrough_moved: vec![false; n_blocks],
            reader_start,
            readers,
            before: vec![0.0; max_outputs],
            state_owner,
            dx: vec![0.0; n_states],
            dx_at: DerivativesAt::Unknown,
            time_readers: {
                let readers: Vec<usize> = (0..n_blocks).filter(|&b| reads_time[b]).collect();
                (readers.len() as f64 <= MAX_TIME_READERS_FRACTION * n_blocks as f64).then_some(readers)
            },
            skipped: false,
        }
    }

    /// What the buffer holds of the outputs at (t, x) (the same bits: a -0.0 state is not
    /// the 0.0 one to every block, `atan2`, `1/x`), marking the owners of the states that
    /// differ as changed when the time is the same.
    pub(super) fn prepare(&mut self, t: f64, x: &[f64]) -> Holds {
        let Some(at) = self.t else { return Holds::Nothing };
        let new_time = at.to_bits() != t.to_bits();
        if self.x.len() != x.len() || (new_time && self.time_readers.is_none()) {
            return Holds::Nothing;
        }
        let moved = self.x.iter().zip(x).filter(|(held, new)| held.to_bits() != new.to_bits()).count();
        if moved as f64 > MAX_MOVED_STATES_FRACTION * x.len() as f64 {
            // A new point more than a perturbed one (two stages of a Runge-Kutta step at
            // the same time): most blocks change, and a pass that checks every block's
            // inputs costs more than it saves. A full evaluation gives the same values.
            return Holds::Nothing;
        }
        if new_time {
            // Only the blocks reading the time see it move (with the states that did).
            for &b in self.time_readers.iter().flatten() {
                self.dirty[b] = true;
                self.any_dirty = true;
            }
            self.t = Some(t);
        }
        // With none moved (the point held asked again, or the first Newton iterate of a
        // step at its new time) there is nothing to mark.
        if moved > 0 {
            for (i, (held, new)) in self.x.iter().zip(x).enumerate() {
                if held.to_bits() != new.to_bits() {
                    self.dirty[self.state_owner[i]] = true;
                    self.any_dirty = true;
                }
            }
        }
        self.holds_here()
    }

    /// What the buffer holds of the outputs at (t, x), without marking anything.
    pub(super) fn holds(&self, t: f64, x: &[f64]) -> Holds {
        let same = self.t.is_some_and(|at| at.to_bits() == t.to_bits())
            && self.x.len() == x.len()
            && self.x.iter().zip(x).all(|(a, b)| a.to_bits() == b.to_bits());
        if same {
            self.holds_here()
        } else {
            Holds::Nothing
        }
    }

    fn holds_here(&self) -> Holds {
        if self.any_dirty {
            Holds::AllButChanged
        } else {
            Holds::All
        }
    }

    /// The buffer holds every output at (t, x); `incremental`: evaluated from the point it
    /// held by an incremental pass.
    pub(super) fn set(&mut self, t: f64, x: &[f64], incremental: bool) {
        self.t = Some(t);
        self.x.clear();
        self.x.extend_from_slice(x);
        self.clear_dirty();
        self.dx_at = match (self.dx_at, incremental) {
            (DerivativesAt::Here, true) => DerivativesAt::BeforeLastPass,
            _ => DerivativesAt::Unknown,
        };
    }

    /// The buffer holds nothing known.
    pub(super) fn forget(&mut self) {
        self.t = None;
        self.clear_dirty();
        self.dx_at = DerivativesAt::Unknown;
    }

    /// What `other` (of the same system) knows of the point its buffer holds, copied
    /// into this one without allocating: the point, the changed blocks, the last pass's
    /// marks and the derivatives cached.
    fn copy_point_from(&mut self, other: &Evaluated) {
        self.t = other.t;
        self.x.clone_from(&other.x);
        self.dirty.copy_from_slice(&other.dirty);
        self.any_dirty = other.any_dirty;
        self.pass_dirty.copy_from_slice(&other.pass_dirty);
        self.input_moved.copy_from_slice(&other.input_moved);
        self.feedthrough_moved.copy_from_slice(&other.feedthrough_moved);
        self.dx.copy_from_slice(&other.dx);
        self.dx_at = other.dx_at;
        self.skipped = other.skipped;
    }

    /// Whether the places a right-hand side leaves out hold other points' outputs.
    pub(super) fn skipped(&self) -> bool {
        self.skipped
    }

    /// After an evaluation at the point held: whether it left out the places a
    /// right-hand side does not need.
    pub(super) fn set_skipped(&mut self, skipped: bool) {
        self.skipped = skipped;
    }

    /// Block `b` changed (mode, discrete state): its outputs may differ from those held.
    pub(super) fn mark(&mut self, b: usize) {
        if self.t.is_some() {
            self.dirty[b] = true;
            self.any_dirty = true;
        }
    }

    fn clear_dirty(&mut self) {
        if self.any_dirty {
            self.dirty.iter_mut().for_each(|d| *d = false);
            self.any_dirty = false;
        }
    }

    /// Start of an incremental pass: the changed blocks are the pass's, no slot changed yet.
    fn begin_pass(&mut self) {
        std::mem::swap(&mut self.dirty, &mut self.pass_dirty);
        self.dirty.iter_mut().for_each(|d| *d = false);
        self.any_dirty = false;
        self.input_moved.iter_mut().for_each(|c| *c = false);
        self.feedthrough_moved.iter_mut().for_each(|c| *c = false);
    }

    /// Signal `slot` changed in this pass: its readers' inputs moved.
    fn moved(&mut self, slot: usize) {
        for &(b, feedthrough) in &self.readers[self.reader_start[slot]..self.reader_start[slot + 1]] {
            self.input_moved[b] = true;
            self.feedthrough_moved[b] |= feedthrough;
        }
    }
}

/// The signal buffer and what it holds, kept by [`System::save_evaluation`].
#[derive(Clone)]
pub(super) struct SavedEvaluation {
    signals: Vec<f64>,
    evaluated: Evaluated,
    /// The eliminated algebraic variables' last solution and the full state it gave
    /// (explicit solvers on a DAE): derivatives and zero crossings read the latter.
    dae_last: Vec<f64>,
    dae_x_full: Vec<f64>,
}

impl SavedEvaluation {
    /// Room for a system's buffers (a copy of them now), allocated once.
    pub(super) fn for_system(signals: &[f64], evaluated: &Evaluated, dae_last: &[f64], dae_x_full: &[f64]) -> Self {
        SavedEvaluation {
            signals: signals.to_vec(),
            evaluated: evaluated.clone(),
            dae_last: dae_last.to_vec(),
            dae_x_full: dae_x_full.to_vec(),
        }
    }
}

impl System {
    /// Keep the outputs as evaluated now, with what the buffer knows of them, to come
    /// back to with [`System::restore_evaluation`] after evaluating at another point (the
    /// run loop's look ahead past an event instant). Coming back gives what evaluating
    /// here again would give, without evaluating: every block's outputs are a function
    /// of the point (module doc), and an algebraic loop keeps the solution it had
    /// instead of solving again from the other point's (to within its tolerance the
    /// same).
    pub(crate) fn save_evaluation(&mut self) {
        let saved = &mut self.saved;
        saved.signals.copy_from_slice(&self.signals);
        saved.evaluated.copy_point_from(&self.evaluated);
        saved.dae_last.copy_from_slice(&self.dae.last);
        saved.dae_x_full.copy_from_slice(&self.dae.x_full);
    }

    /// Back to the outputs [`System::save_evaluation`] kept. A loop failure met in
    /// between stays to be reported.
    pub(crate) fn restore_evaluation(&mut self) {
        let saved = &self.saved;
        self.signals.copy_from_slice(&saved.signals);
        self.evaluated.copy_point_from(&saved.evaluated);
        self.dae.last.copy_from_slice(&saved.dae_last);
        self.dae.x_full.copy_from_slice(&saved.dae_x_full);
    }

    /// Block `b` changed its mode or discrete state at the point the buffer holds: the
    /// next evaluation there evaluates it and what its outputs reach.
    pub(super) fn block_changed(&mut self, b: usize) {
        self.evaluated.mark(b);
    }

    /// Whether block `b`'s outputs have to be evaluated again in the current incremental
    /// pass: it changed, or one of its feedthrough inputs did in the pass.
    fn stale(&self, b: usize) -> bool {
        self.evaluated.pass_dirty[b] || self.evaluated.feedthrough_moved[b]
    }

    /// Whether block `b`'s derivatives have to be computed again after the last
    /// incremental pass: it changed, or one of its inputs did in the pass.
    fn derivatives_stale(&self, b: usize) -> bool {
        self.evaluated.pass_dirty[b] || self.evaluated.input_moved[b]
    }

    /// Evaluate the block at place `k` of the order (`sample`: its sample-hit outputs
    /// instead) and note which of its outputs changed.
    fn reevaluate_place(&mut self, k: usize, t: f64, x: &[f64], sample: bool) {
        let b = self.plan.order[k];
        let outputs = self.info[b].outputs.clone();
        let n = outputs.len();
        self.evaluated.before[..n].copy_from_slice(&self.signals[outputs.clone()]);
        if sample {
            self.gather(b);
            let info = &self.info[b];
            let ctx = Ctx { t, x: &x[info.states.clone()], u: &self.input_buf[info.inputs.clone()] };
            self.blocks[b].sample_outputs(&ctx, &mut self.signals[outputs.clone()]);
        } else {
            self.eval_place(k, t, x);
        }
        for (k, slot) in outputs.enumerate() {
            if self.signals[slot].to_bits() != self.evaluated.before[k].to_bits() {
                self.evaluated.moved(slot);
            }
        }
    }

    /// The outputs at (t, x) when the buffer holds them but for the blocks that changed
    /// (module doc): those blocks, and every block an input of which changes in the pass,
    /// in evaluation order; a loop containing one is solved again. `skip`: only the places
    /// a right-hand side needs ([`super::plan::Plan::rhs_needs`]; they read no others).
    /// Otherwise, if the others hold other points' outputs (a right-hand side's pass left
    /// them out), each of those is evaluated.
    pub(super) fn outputs_incremental(&mut self, t: f64, x: &[f64], skip: bool) {
        self.evaluated.begin_pass();
        if skip {
            for u in self.plan.units.range(UnitsOf::Rhs) {
                self.revisit(self.plan.units.list[u], t, x, false);
            }
        } else if self.evaluated.skipped() {
            for u in self.plan.units.range(UnitsOf::All) {
                let k = self.plan.units.list[u];
                self.revisit(k, t, x, !self.plan.rhs_needs[k]);
            }
        } else {
            let mut k = 0;
            while k < self.plan.order.len() {
                self.revisit(k, t, x, false);
                k = self.plan.loop_at[k].map_or(k + 1, |l| self.loops[l].range.end);
            }
        }
    }

    /// In an incremental pass, the unit at place `k` (a place, or an algebraic loop's
    /// first) evaluated again if it is stale, or `anyway`.
    #[inline(always)]
    fn revisit(&mut self, k: usize, t: f64, x: &[f64], anyway: bool) {
        if let Some(l) = self.plan.loop_at[k] {
            let range = self.loops[l].range.clone();
            if anyway || range.clone().any(|p| self.stale(self.plan.order[p])) {
                self.solve_loop(l, t, x);
                // Whatever the loop's blocks output may have moved, and the guesses
                // its torn inputs read (derivatives read them too).
                for p in range.clone() {
                    for slot in self.info[self.plan.order[p]].outputs.clone() {
                        self.evaluated.moved(slot);
                    }
                }
                for k in 0..self.loops[l].torn.len() {
                    self.evaluated.moved(self.loops[l].torn[k].guess_slot);
                }
            }
        } else if anyway || self.stale(self.plan.order[k]) {
            self.reevaluate_place(k, t, x, false);
        }
    }

    /// The sample-hit pass of [`System::sample_hit`] when the buffer holds every output at
    /// (t, x): in evaluation order, the blocks that hit (their sample outputs at their
    /// final stage) and those an input of which changes in the pass; the other blocks
    /// would compute what they hold. A loop block evaluated in the pass is evaluated once,
    /// as in a full pass, and its loop marked to be solved again at the next evaluation;
    /// the blocks that hit are marked as changed (their discrete states advance). The
    /// derivatives computed before are forgotten: blocks the pass evaluated are not
    /// marked, so the next pass would not know that their inputs had changed.
    pub(super) fn sample_pass_incremental(&mut self, t: f64, x: &[f64], hits: &[bool]) {
        self.evaluated.begin_pass();
        self.evaluated.dx_at = DerivativesAt::Unknown;
        for k in 0..self.plan.order.len() {
            let b = self.plan.order[k];
            if !(hits[b] || self.stale(b)) {
                continue;
            }
            self.reevaluate_place(k, t, x, hits[b] && self.plan.final_eval[k]);
            if let Some(l) = self.plan.in_loop[k] {
                for p in self.loops[l].range.clone() {
                    self.evaluated.mark(self.plan.order[p]);
                }
            }
        }
        for &b in &self.plan.sampled_blocks {
            if hits[b] {
                self.evaluated.mark(b);
            }
        }
    }

    /// Whether the buffer holds every output at (t, x).
    pub(super) fn holds_all(&self, t: f64, x: &[f64]) -> bool {
        self.evaluated.holds(t, x) == Holds::All
    }

    /// The derivatives at (t, x) into `dx`, the buffer holding every output there
    /// (module doc): those computed at this point before, or after an incremental pass
    /// those of the blocks it did not touch, computed again for the others.
    pub(super) fn derivatives_reusing(&mut self, t: f64, x: &[f64], dx: &mut [f64]) {
        debug_assert!(self.holds_all(t, x));
        match self.evaluated.dx_at {
            DerivativesAt::Here => dx.copy_from_slice(&self.evaluated.dx),
            DerivativesAt::BeforeLastPass => {
                for k in 0..self.plan.state_blocks.len() {
                    let b = self.plan.state_blocks[k];
                    let states = self.info[b].states.clone();
                    if self.derivatives_stale(b) {
                        self.block_derivatives(b, t, x, &mut dx[states]);
                    } else {
                        dx[states.clone()].copy_from_slice(&self.evaluated.dx[states]);
                    }
                }
            }
            DerivativesAt::Unknown => self.derivatives_raw(t, x, dx),
        }
        self.evaluated.dx.copy_from_slice(dx);
        self.evaluated.dx_at = DerivativesAt::Here;
    }
}

#[cfg(test)]
mod tests {
    //! Every reuse against a full evaluation of a copy of the system, bit for bit, and
    //! the blocks each one evaluates (counted per block, per test thread).

    use std::cell::RefCell;

    use super::super::{ModeChange, RhsFailure, System};
    use crate::block::{Block, BlockSpec, Ctx, EventCause, EventCtx, SampleTime};
    use crate::build::{BlockType, BuildCtx};
    use crate::model::ModelBuilder;
    use crate::ports::{Input, Output, PortDecl};
    use crate::{Library, ModelError, ParamKind, ParamSpec};

    thread_local! {
        /// Calls of `outputs` (and `sample_outputs`) per block id since the last `take`.
        static CALLS: RefCell<Vec<usize>> = RefCell::new(vec![0; 16]);
    }

    fn count(id: usize) {
        CALLS.with(|c| c.borrow_mut()[id] += 1);
    }

    /// The calls per block id since the last call, and zero them.
    fn take() -> Vec<usize> {
        CALLS.with(|c| std::mem::replace(&mut *c.borrow_mut(), vec![0; 16]))
    }

    const ID: ParamSpec = ParamSpec::required("id", ParamKind::Integer, "counter index");
    const INVARIANT: ParamSpec =
        ParamSpec::optional("invariant", ParamKind::Integer, "0", "1: outputs and derivatives do not read the time");

    /// `x' = (u - x) / tau`, `y = x` (u is not feedthrough).
    #[derive(Clone)]
    struct Lag {
        id: usize,
        tau: f64,
        invariant: bool,
        /// What it says of `outputs_are_states` (`copied`).
        declared: Option<Vec<usize>>,
    }
    const COPIED: ParamSpec = ParamSpec::optional(
        "copied",
        ParamKind::Integer,
        "0",
        "1: declares y = x (outputs_are_states); 2: declares a state it does not have",
    );
    const LAG: BlockSpec = BlockSpec {
        type_name: "lag",
        category: "test",
        summary: "first-order lag",
        params: &[ID, ParamSpec::required("tau", ParamKind::Scalar(None), "time constant"), INVARIANT, COPIED],
        inputs: &[PortDecl::input("u", "target")],
        outputs: &[PortDecl::output("y", "state")],
        ..BlockSpec::EMPTY
    };
    const LAG_U: Input = Input::named(&LAG, "u");
    const LAG_Y: Output = Output::named(&LAG, "y");

    impl Block for Lag {
        fn reads_time(&self) -> bool {
            !self.invariant
        }
        fn num_states(&self) -> usize {
            1
        }
        fn initial_states(&self, x0: &mut [f64]) {
            x0[0] = 0.5;
        }
        fn outputs(&self, ctx: &Ctx, y: &mut [f64]) {
            count(self.id);
            y[LAG_Y] = ctx.x[0];
        }
        fn outputs_are_states(&self) -> Option<Vec<usize>> {
            self.declared.clone()
        }
        fn derivatives(&self, ctx: &Ctx, dx: &mut [f64]) {
            dx[0] = (ctx.u[LAG_U] - ctx.x[0]) / self.tau;
        }
    }

    /// `y = a u1 + b u2 + c + flip * level` where `level` flips at every time event.
    #[derive(Clone)]
    struct Affine {
        id: usize,
        a: f64,
        b: f64,
        c: f64,
        level: f64,
        invariant: bool,
    }
    const AFFINE: BlockSpec = BlockSpec {
        type_name: "affine2",
        category: "test",
        summary: "a u1 + b u2 + c (+ 1 after a flip)",
        params: &[
            ID,
            ParamSpec::required("a", ParamKind::Scalar(None), "gain of u1"),
            ParamSpec::required("b", ParamKind::Scalar(None), "gain of u2"),
            ParamSpec::required("c", ParamKind::Scalar(None), "offset"),
            INVARIANT,
        ],
        inputs: &[PortDecl::input("u1", "first").feedthrough(), PortDecl::input("u2", "second").feedthrough()],
        outputs: &[PortDecl::output("y", "sum")],
        ..BlockSpec::EMPTY
    };
    const U1: Input = Input::named(&AFFINE, "u1");
    const U2: Input = Input::named(&AFFINE, "u2");
    const Y: Output = Output::named(&AFFINE, "y");

    impl Block for Affine {
        fn reads_time(&self) -> bool {
            !self.invariant
        }
        fn has_modes(&self) -> bool {
            true
        }
        fn outputs(&self, ctx: &Ctx, y: &mut [f64]) {
            count(self.id);
            y[Y] = self.a * ctx.u[U1] + self.b * ctx.u[U2] + self.c + self.level;
        }
        fn on_event(&mut self, ev: &mut EventCtx) {
            if ev.cause == EventCause::TimeEvent {
                self.level = 1.0 - self.level;
                ev.changed("flipped");
            }
        }
    }

    /// Holds its input, latched at its sample hits (period 0.1 s).
    #[derive(Clone)]
    struct Hold {
        id: usize,
        held: f64,
    }
    const HOLD: BlockSpec = BlockSpec {
        type_name: "hold",
        category: "test",
        summary: "zero-order hold",
        params: &[ID],
        inputs: &[PortDecl::input("u", "sampled").feedthrough()],
        outputs: &[PortDecl::output("y", "held")],
        ..BlockSpec::EMPTY
    };
    const HOLD_U: Input = Input::named(&HOLD, "u");
    const HOLD_Y: Output = Output::named(&HOLD, "y");

    impl Block for Hold {
        fn outputs(&self, _ctx: &Ctx, y: &mut [f64]) {
            count(self.id);
            y[HOLD_Y] = self.held;
        }
        fn sample_time(&self) -> Option<SampleTime> {
            Some(SampleTime { period_s: 0.1, offset_s: 0.0 })
        }
        fn sample_outputs(&mut self, ctx: &Ctx, y: &mut [f64]) {
            count(self.id);
            self.held = ctx.u[HOLD_U];
            y[HOLD_Y] = self.held;
        }
    }

    /// `y = t` and `x' = t`: outputs and derivatives read the time.
    #[derive(Clone)]
    struct Clock {
        id: usize,
    }
    const CLOCK: BlockSpec = BlockSpec {
        type_name: "clock",
        category: "test",
        summary: "the time, and its integral",
        params: &[ID],
        outputs: &[PortDecl::output("y", "time")],
        ..BlockSpec::EMPTY
    };
    const CLOCK_Y: Output = Output::named(&CLOCK, "y");

    impl Block for Clock {
        fn num_states(&self) -> usize {
            1
        }
        fn outputs(&self, ctx: &Ctx, y: &mut [f64]) {
            count(self.id);
            y[CLOCK_Y] = ctx.t;
        }
        fn derivatives(&self, ctx: &Ctx, dx: &mut [f64]) {
            dx[0] = ctx.t;
        }
    }

    fn id(ctx: &BuildCtx) -> Result<usize, ModelError> {
        Ok(ctx.integer("id")? as usize)
    }

    fn library() -> Library {
        let mut library = Library::new();
        library.register(BlockType {
            spec: &LAG,
            build: |ctx| {
                let declared = match ctx.integer("copied")? {
                    1 => Some(vec![0]),
                    2 => Some(vec![1]),
                    _ => None,
                };
                Ok(Box::new(Lag { id: id(ctx)?, tau: ctx.scalar("tau")?, invariant: invariant(ctx)?, declared }))
            },
        });
        library.register(BlockType {
            spec: &AFFINE,
            build: |ctx| {
                let (a, b, c) = (ctx.scalar("a")?, ctx.scalar("b")?, ctx.scalar("c")?);
                Ok(Box::new(Affine { id: id(ctx)?, a, b, c, level: 0.0, invariant: invariant(ctx)? }))
            },
        });
        library.register(BlockType { spec: &HOLD, build: |ctx| Ok(Box::new(Hold { id: id(ctx)?, held: 0.25 })) });
        library.register(BlockType { spec: &CLOCK, build: |ctx| Ok(Box::new(Clock { id: id(ctx)? })) });
        library
    }

    fn invariant(ctx: &BuildCtx) -> Result<bool, ModelError> {
        Ok(ctx.integer("invariant")? == 1)
    }

    /// Block ids: lag1 0, gain1 1, hold 2, lag2 3, a 4, b 5 (a and b a loop), flip 6.
    /// lag1 -> gain1 -> hold -> lag2 -> a <-> b <- flip, and b -> lag1 (a derivative
    /// only: `u` of a lag is not feedthrough).
    fn system() -> System {
        let mut m = ModelBuilder::new("reuse");
        m.block("lag1", "lag").param("id", 0).param("tau", 0.3);
        m.block("gain1", "affine2").param("id", 1).param("a", 2.0).param("b", 0.0).param("c", 0.1);
        m.block("hold", "hold").param("id", 2);
        m.block("lag2", "lag").param("id", 3).param("tau", 0.7);
        m.block("a", "affine2").param("id", 4).param("a", 1.0).param("b", 0.5).param("c", 0.0);
        m.block("b", "affine2").param("id", 5).param("a", -0.25).param("b", 1.0).param("c", 0.3);
        m.block("flip", "affine2").param("id", 6).param("a", 0.0).param("b", 0.0).param("c", 0.2);
        m.connect("lag1.y", "gain1.u1").connect("lag1.y", "gain1.u2");
        m.connect("gain1.y", "hold.u").connect("hold.y", "lag2.u");
        m.connect("lag2.y", "a.u1").connect("b.y", "a.u2");
        m.connect("a.y", "b.u1").connect("flip.y", "b.u2");
        m.connect("flip.y", "flip.u1").connect("flip.y", "flip.u2");
        m.connect("b.y", "lag1.u");
        // States enough that one of them moving is a perturbation, not a new point.
        for (k, name) in ["spare1", "spare2", "spare3"].into_iter().enumerate() {
            m.block(name, "lag").param("id", 7 + k as i64).param("tau", 1.0);
            m.connect(&format!("{name}.y"), &format!("{name}.u"));
        }
        let system = crate::compile::compile(&m.build(), &library()).unwrap_or_else(|e| panic!("{}", e.render()));
        assert_eq!(system.loops.len(), 2, "a <-> b, and flip reading itself");
        system
    }

    fn block(sys: &System, name: &str) -> usize {
        sys.info.iter().position(|b| b.name == name).unwrap()
    }

    /// The outputs and derivatives of `sys` at (t, x) equal, bit for bit, those of
    /// `reference` (a copy of it before) evaluated in full there, from the same loop
    /// guesses. Returns the calls `sys` made.
    fn matches_full(sys: &mut System, reference: &System, t: f64, x: &[f64]) -> Vec<usize> {
        use blocksim_solvers::OdeSystem;
        let (mut dx, mut dx_full) = (vec![0.0; x.len()], vec![0.0; x.len()]);
        take();
        sys.rhs(t, x, &mut dx).unwrap();
        let calls = take();
        let mut full = reference.clone();
        full.outputs_changed();
        full.rhs(t, x, &mut dx_full).unwrap();
        take();
        let bits = |v: &[f64]| v.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&sys.signals), bits(&full.signals), "signals");
        assert_eq!(bits(&dx), bits(&dx_full), "derivatives");
        calls
    }

    #[test]
    fn the_same_point_again_evaluates_nothing() {
        let mut sys = system();
        let x = sys.initial_states();
        sys.eval_outputs(0.0, &x);
        assert!(take().iter().take(7).all(|&n| n >= 1), "every block once at least");
        sys.eval_outputs(0.0, &x);
        assert_eq!(take(), vec![0; 16]);
        // Another time is another point, and -0.0 is not 0.0.
        sys.eval_outputs(1e-9, &x);
        assert!(take()[0] == 1);
        let mut y = x.clone();
        y[0] = -0.0;
        let mut z = x.clone();
        z[0] = 0.0;
        sys.eval_outputs(1e-9, &z);
        take();
        sys.eval_outputs(1e-9, &y);
        assert_eq!(take()[0], 1, "-0.0 after 0.0 is evaluated");
    }

    #[test]
    fn a_moved_state_evaluates_its_owner_and_what_it_reaches() {
        let mut sys = system();
        let x = sys.initial_states();
        sys.eval_outputs(0.5, &x);
        let reference = sys.clone();
        let lag1 = sys.info[block(&sys, "lag1")].states.start;
        let mut moved = x.clone();
        moved[lag1] += 1e-3;
        let calls = matches_full(&mut sys, &reference, 0.5, &moved);
        // lag1, gain1 and hold (its input moved, its output did not): nothing past them.
        assert_eq!(&calls[..10], &[1, 1, 1, 0, 0, 0, 0, 0, 0, 0], "{calls:?}");
    }

    #[test]
    fn a_mode_change_evaluates_what_it_reaches_and_solves_its_loop_again() {
        let mut sys = system();
        let mut x = sys.initial_states();
        sys.eval_outputs(0.5, &x);
        let flip = block(&sys, "flip");
        let (mut messages, mut modes) = (Vec::new(), ModeChange::default());
        assert!(sys.handle_event(flip, 0.5, EventCause::TimeEvent, &mut x, &mut messages, &mut modes));
        let reference = sys.clone();
        let calls = matches_full(&mut sys, &reference, 0.5, &x);
        assert_eq!(&calls[..4], &[0, 0, 0, 0], "upstream of the change: untouched {calls:?}");
        assert!(calls[4] >= 1 && calls[5] >= 1 && calls[6] >= 1, "the loop a <-> b solved again: {calls:?}");
    }

    #[test]
    fn a_sample_hit_evaluates_the_blocks_it_reaches() {
        let mut sys = system();
        let x = sys.initial_states();
        sys.eval_outputs(0.1, &x);
        let mut hits = vec![false; sys.num_blocks()];
        hits[block(&sys, "hold")] = true;
        let mut full = sys.clone();
        take();
        sys.sample_hit(0.1, &x, &hits);
        assert_eq!(&take()[..7], &[0, 0, 1, 0, 0, 0, 0], "the hold latches; lag2 reads it only for its derivative");
        full.outputs_changed();
        full.sample_hit(0.1, &x, &hits);
        take();
        matches_full(&mut sys, &full, 0.1, &x);
        // The copy's reference point is after its own (full) pass.
        let bits = |v: &[f64]| v.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
        full.eval_outputs(0.1, &x);
        assert_eq!(bits(&sys.signals), bits(&full.signals));
    }

    /// Block ids: clock 0 (reads the time), g1 1, lag1 2, g2 3, lag2 4, spares 5 and 6:
    /// clock -> g1 -> lag1 (a derivative only) -> g2 -> lag2, every block but the clock
    /// declaring that it does not read the time.
    fn timed_system() -> System {
        let mut m = ModelBuilder::new("timed");
        m.block("clock", "clock").param("id", 0);
        let invariant = [("g1", 1, "affine2"), ("lag1", 2, "lag"), ("g2", 3, "affine2"), ("lag2", 4, "lag")];
        for (name, id, type_name) in invariant.into_iter().chain([("spare1", 5, "lag"), ("spare2", 6, "lag")]) {
            let b = m.block(name, type_name).param("id", id as i64).param("invariant", 1);
            if type_name == "lag" {
                b.param("tau", 0.4);
            } else {
                b.param("a", 2.0).param("b", 1.0).param("c", 0.1);
            }
        }
        m.connect("clock.y", "g1.u1").connect("clock.y", "g1.u2").connect("g1.y", "lag1.u");
        m.connect("lag1.y", "g2.u1").connect("lag1.y", "g2.u2").connect("g2.y", "lag2.u");
        m.connect("spare1.y", "spare1.u").connect("spare2.y", "spare2.u");
        crate::compile::compile(&m.build(), &library()).unwrap_or_else(|e| panic!("{}", e.render()))
    }

    #[test]
    fn a_new_time_evaluates_the_blocks_reading_it_and_what_they_reach() {
        let mut sys = timed_system();
        let x = sys.initial_states();
        sys.eval_outputs(0.5, &x);
        // The states of the last point at a new time: the clock and g1 only, and every
        // output and derivative as a full evaluation there has them (the clock's
        // derivative reads the time, lag1's reads g1).
        let reference = sys.clone();
        let calls = matches_full(&mut sys, &reference, 0.6, &x);
        assert_eq!(&calls[..7], &[1, 1, 0, 0, 0, 0, 0], "{calls:?}");
        // A new time with lag1 moved as well: it and g2 too, lag2 and the spares not.
        let reference = sys.clone();
        let mut moved = x.clone();
        moved[sys.info[block(&sys, "lag1")].states.start] += 1e-3;
        let calls = matches_full(&mut sys, &reference, 0.7, &moved);
        assert_eq!(&calls[..7], &[1, 1, 1, 1, 0, 0, 0], "{calls:?}");
    }

    #[test]
    fn a_restored_evaluation_holds_what_evaluating_there_again_gives() {
        use blocksim_solvers::OdeSystem;
        let mut sys = system();
        let x = sys.initial_states();
        let mut dx = vec![0.0; x.len()];
        sys.rhs(0.5, &x, &mut dx).unwrap();
        let reference = sys.clone();
        sys.save_evaluation();
        // A look ahead: a new time with every state moved, the loops solved there.
        let ahead: Vec<f64> = x.iter().map(|v| v + 1e-3).collect();
        sys.eval_outputs(0.5 + 1e-6, &ahead);
        let bits = |v: &[f64]| v.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
        assert_ne!(bits(&sys.signals), bits(&reference.signals), "the look ahead moved the outputs");
        sys.restore_evaluation();
        take();
        let mut dx_again = vec![0.0; x.len()];
        sys.rhs(0.5, &x, &mut dx_again).unwrap();
        assert_eq!(take(), vec![0; 16], "nothing evaluated again");
        assert_eq!(bits(&dx_again), bits(&dx), "the derivatives held");
        matches_full(&mut sys, &reference, 0.5, &x);
    }

    #[test]
    fn a_block_whose_outputs_are_its_states_has_them_copied_without_a_call() {
        // lag1 declares y = x; lag3 declares a state it does not have, so it is called.
        let mut m = ModelBuilder::new("copied");
        m.block("lag1", "lag").param("id", 0).param("tau", 0.3).param("copied", 1);
        m.block("gain1", "affine2").param("id", 1).param("a", 2.0).param("b", 0.5).param("c", 0.1);
        m.block("lag2", "lag").param("id", 2).param("tau", 0.7);
        m.block("lag3", "lag").param("id", 3).param("tau", 0.9).param("copied", 2);
        m.connect("lag1.y", "gain1.u1").connect("lag3.y", "gain1.u2");
        m.connect("gain1.y", "lag2.u").connect("lag2.y", "lag1.u").connect("lag2.y", "lag3.u");
        let mut sys = crate::compile::compile(&m.build(), &library()).unwrap_or_else(|e| panic!("{}", e.render()));
        let x: Vec<f64> = (0..sys.n_states).map(|i| 0.1 + 0.37 * i as f64).collect();
        take();
        sys.eval_outputs(0.5, &x);
        assert_eq!(&take()[..4], &[0, 1, 1, 1], "lag1 copied, the others called");
        let output = |sys: &System, name: &str| sys.signals[sys.info[block(sys, name)].outputs.start];
        let state = |sys: &System, name: &str| x[sys.info[block(sys, name)].states.start];
        assert_eq!(output(&sys, "lag1").to_bits(), state(&sys, "lag1").to_bits());
        let fed = 2.0 * state(&sys, "lag1") + 0.5 * state(&sys, "lag3") + 0.1;
        assert_eq!(output(&sys, "gain1").to_bits(), fed.to_bits(), "gain1 read the copy");
    }

    #[test]
    fn a_new_time_is_evaluated_in_full_when_most_blocks_read_it() {
        // Every block of `system` reads the time (the default).
        let mut sys = system();
        let x = sys.initial_states();
        sys.eval_outputs(0.5, &x);
        take();
        sys.eval_outputs(0.6, &x);
        assert!(take()[..7].iter().all(|&n| n >= 1));
    }

    /// Block ids: lag 0 (its own input), g1 1 reading it, g2 2 reading g1; only the sinks
    /// read g1 and g2, and g2 is `c` off (a non-finite `c` makes its output one).
    fn logged_system(c: f64) -> System {
        let mut m = ModelBuilder::new("logged");
        m.block("lag", "lag").param("id", 0).param("tau", 0.4).param("invariant", 1);
        m.block("g1", "affine2").param("id", 1).param("a", 2.0).param("b", 1.0).param("c", 0.1);
        m.block("g2", "affine2").param("id", 2).param("a", -1.0).param("b", 0.5).param("c", c);
        m.connect("lag.y", "lag.u").connect("lag.y", "g1.u1").connect("lag.y", "g1.u2");
        m.connect("g1.y", "g2.u1").connect("lag.y", "g2.u2");
        crate::compile::compile(&m.build(), &library()).unwrap_or_else(|e| panic!("{}", e.render()))
    }

    #[test]
    fn a_right_hand_side_leaves_out_what_only_the_sinks_read() {
        use blocksim_solvers::OdeSystem;
        let mut sys = logged_system(0.3);
        let left_out = &sys.plan.units.list[sys.plan.units.range(super::UnitsOf::LeftOut)];
        let left_out: Vec<&str> = left_out.iter().map(|&k| sys.info[sys.plan.order[k]].name.as_str()).collect();
        assert_eq!(left_out, ["g1", "g2"]);
        let bits = |v: &[f64]| v.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
        let reference = sys.clone();
        let x = vec![0.8];
        let (mut dx, mut dx_full) = (vec![0.0], vec![0.0]);
        take();
        sys.rhs(0.5, &x, &mut dx).unwrap();
        assert_eq!(&take()[..3], &[1, 0, 0], "the lag only");
        let mut full = reference.clone();
        full.eval_outputs(0.5, &x);
        full.rhs(0.5, &x, &mut dx_full).unwrap();
        take();
        assert_eq!(bits(&dx), bits(&dx_full));
        // Asked for the whole buffer there: the two left out, in order, and nothing more.
        sys.eval_outputs(0.5, &x);
        assert_eq!(&take()[..3], &[0, 1, 1]);
        assert_eq!(bits(&sys.signals), bits(&full.signals));
        sys.eval_outputs(0.5, &x);
        sys.rhs(0.5, &x, &mut dx).unwrap();
        assert_eq!(&take()[..3], &[0, 0, 0], "the point held");
        // A moved state: again the lag only, then the rest when asked for.
        let moved = vec![0.9];
        sys.rhs(0.5, &moved, &mut dx).unwrap();
        assert_eq!(&take()[..3], &[1, 0, 0]);
        sys.eval_outputs(0.5, &moved);
        assert_eq!(&take()[..3], &[0, 1, 1]);
        full.eval_outputs(0.5, &moved);
        assert_eq!(bits(&sys.signals), bits(&full.signals));
    }

    #[test]
    fn a_non_finite_output_left_out_of_right_hand_sides_is_reported_where_the_loop_reads_it() {
        use blocksim_solvers::OdeSystem;
        let mut sys = logged_system(f64::INFINITY);
        let x = vec![0.8];
        let mut dx = vec![0.0];
        sys.rhs(0.5, &x, &mut dx).expect("the derivatives read no infinite output");
        sys.eval_outputs(0.5, &x);
        let failure = sys.unseen_output_failure(0.5, &x).expect("g2's output is infinite");
        assert!(matches!(&failure, RhsFailure::NonFiniteOutput { block, .. } if block == "g2"), "{failure:?}");
        assert!(sys.outputs_unseen_by_rhs(0.5, &x).is_some());
    }

    #[test]
    fn derivatives_that_read_no_output_evaluate_none_and_keep_the_point_held() {
        use blocksim_solvers::OdeSystem;
        assert!(system().plan.gathers.derivatives_read_outputs && timed_system().plan.gathers.derivatives_read_outputs);
        // Block ids: clock 0 -> g1 1, which only the sinks read.
        let mut m = ModelBuilder::new("logged");
        m.block("clock", "clock").param("id", 0);
        m.block("g1", "affine2").param("id", 1).param("a", 2.0).param("b", 1.0).param("c", 0.1);
        m.connect("clock.y", "g1.u1").connect("clock.y", "g1.u2");
        let mut sys = crate::compile::compile(&m.build(), &library()).unwrap_or_else(|e| panic!("{}", e.render()));
        assert!(!sys.plan.gathers.derivatives_read_outputs);
        let x = sys.initial_states();
        sys.eval_outputs(0.2, &x);
        let held = sys.signals.clone();
        let mut dx = vec![0.0; x.len()];
        take();
        sys.rhs(0.7, &x, &mut dx).unwrap();
        assert_eq!(&take()[..2], &[0, 0]);
        assert_eq!(dx, vec![0.7], "the clock's derivative is the time");
        assert_eq!(sys.signals, held);
        sys.eval_outputs(0.2, &x);
        assert_eq!(&take()[..2], &[0, 0], "still the point held");
        sys.eval_outputs(0.7, &x);
        assert_eq!(&take()[..2], &[1, 1]);
    }
}
