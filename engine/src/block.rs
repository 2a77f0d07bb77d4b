//! The block trait: what the simulation loop asks of every block, and the static
//! metadata ([`BlockSpec`]) that drives model validation, `blocksim blocks` and the docs.
//!
//! Evaluation methods take `&self`: outputs, derivatives and zero-crossing functions are
//! pure functions of time, continuous states, inputs and the block's discrete state and
//! mode. Only the loop's major-step, sample-hit and event calls (`&mut self`) change a
//! block, so evaluations at trial points (Runge-Kutta stages, root location on the dense
//! output) never disturb it.

use crate::dim::Dim;

/// How a parameter is written in a model file and what it must evaluate to.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ParamKind {
    /// A number, a quantity with units, or an expression over `[parameters]`, of this
    /// dimension. `None` accepts any dimension (a gain's factor, a constant's value).
    Scalar(Option<Dim>),
    /// A whole number.
    Integer,
    Bool,
    /// A string; if `choices` is non-empty, one of them.
    Text {
        choices: &'static [&'static str],
    },
    /// An array of scalars of one dimension (`None`: any).
    List(Option<Dim>),
    /// A structured value (arrays of arrays, tables of expressions, ...) that the block
    /// interprets itself through [`crate::build::BuildCtx`].
    Structured,
}

/// One parameter of a block type.
#[derive(Debug, Clone, Copy)]
pub struct ParamSpec {
    pub name: &'static str,
    pub kind: ParamKind,
    /// Written as in a model file (`"0 s"`, `"1"`, `"linear"`); `None` means required.
    pub default: Option<&'static str>,
    pub doc: &'static str,
}

impl ParamSpec {
    pub const fn required(name: &'static str, kind: ParamKind, doc: &'static str) -> Self {
        ParamSpec { name, kind, default: None, doc }
    }
    pub const fn optional(name: &'static str, kind: ParamKind, default: &'static str, doc: &'static str) -> Self {
        ParamSpec { name, kind, default: Some(default), doc }
    }
}

/// A port as documented in the block's spec. Blocks whose ports depend on their
/// parameters (a `sum` with N signs) document the pattern (`in1..inN`).
#[derive(Debug, Clone, Copy)]
pub struct PortDoc {
    pub name: &'static str,
    pub doc: &'static str,
}

/// Static description of a block type.
#[derive(Debug, Clone, Copy)]
pub struct BlockSpec {
    pub type_name: &'static str,
    /// Library section: sources, math, continuous, discrete, lookup, logic, ...
    pub category: &'static str,
    /// One line.
    pub summary: &'static str,
    /// Equations (with seed and equation numbers), modes and events, as plain text.
    pub description: &'static str,
    pub params: &'static [ParamSpec],
    pub inputs: &'static [PortDoc],
    pub outputs: &'static [PortDoc],
}

impl BlockSpec {
    pub fn param(&self, name: &str) -> Option<&ParamSpec> {
        self.params.iter().find(|p| p.name == name)
    }
}

/// A port of a built block instance.
#[derive(Debug, Clone, PartialEq)]
pub struct Port {
    pub name: String,
    /// SI dimension of the signal, if the block knows it (used for CSV headers and checks).
    pub dim: Option<Dim>,
    /// Inputs only: whether the block's outputs depend on this input at the same instant.
    pub feedthrough: bool,
    /// Evaluation stage. A block whose outputs do not all depend on the same inputs may
    /// split them into stages: an output of stage `s` depends only on feedthrough inputs
    /// of stage `s` or lower. The engine evaluates such a block once per stage, so that a
    /// signal path may leave the block at an early stage and come back into a later one
    /// without forming an algebraic loop (a driveline element's friction torque leaves
    /// before the coupling torque that depends on it comes back). Most blocks: 0.
    pub stage: u8,
    /// Wired by the engine, not by the model (the links between mechanical blocks and
    /// their rotational network); not logged and not connectable.
    pub internal: bool,
}

impl Port {
    pub fn input(name: impl Into<String>, feedthrough: bool) -> Self {
        Port { name: name.into(), dim: None, feedthrough, stage: 0, internal: false }
    }
    pub fn output(name: impl Into<String>) -> Self {
        Port { name: name.into(), dim: None, feedthrough: false, stage: 0, internal: false }
    }
    pub fn with_dim(mut self, dim: Option<Dim>) -> Self {
        self.dim = dim;
        self
    }
    pub fn at_stage(mut self, stage: u8) -> Self {
        self.stage = stage;
        self
    }
    pub fn internal(mut self) -> Self {
        self.internal = true;
        self
    }
}

/// Input and output ports of a block instance, fixed when it is built.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Ports {
    pub inputs: Vec<Port>,
    pub outputs: Vec<Port>,
}

/// Time, the block's own continuous states and its inputs at one evaluation point.
#[derive(Debug, Clone, Copy)]
pub struct Ctx<'a> {
    pub t: f64,
    pub x: &'a [f64],
    pub u: &'a [f64],
}

/// Which way a zero-crossing function must cross zero to trigger an event.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Direction {
    Rising,
    Falling,
    Both,
}

/// A periodic sample time of a discrete block.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SampleTime {
    pub period_s: f64,
    pub offset_s: f64,
}

/// Why a block's event handler is called.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum EventCause {
    /// Zero-crossing function `index` crossed zero in `direction` (Rising or Falling).
    ZeroCrossing { index: usize, direction: Direction },
    /// A time event the block scheduled through [`Block::next_time_event`] is due now.
    TimeEvent,
    /// Event iteration: something changed at this instant; the block should bring its
    /// mode in line with its current inputs and states.
    ModeCheck,
}

/// What a block is given when it handles an event.
pub struct EventCtx<'a> {
    pub t: f64,
    pub cause: EventCause,
    /// The block's continuous states, writable for resets.
    pub x: &'a mut [f64],
    pub u: &'a [f64],
    messages: &'a mut Vec<String>,
    changed: bool,
    failure: Option<String>,
}

impl<'a> EventCtx<'a> {
    pub fn new(t: f64, cause: EventCause, x: &'a mut [f64], u: &'a [f64], messages: &'a mut Vec<String>) -> Self {
        EventCtx { t, cause, x, u, messages, changed: false, failure: None }
    }

    /// The event cannot be handled (the block's equations have no solution in the new
    /// mode): the run stops with this message, the time and the block's name.
    pub fn fail(&mut self, why: impl Into<String>) {
        self.failure = Some(why.into());
    }

    pub fn take_failure(&mut self) -> Option<String> {
        self.failure.take()
    }

    /// Record that the block changed mode, discrete state or continuous state, with a
    /// message for the event log ("locked", "bounce: v = -e*v").
    pub fn changed(&mut self, what: impl Into<String>) {
        self.changed = true;
        self.messages.push(what.into());
    }

    /// Record a change without a log line, for bookkeeping that would flood the event log
    /// (a measuring window restarted at every controller state).
    pub fn changed_quietly(&mut self) {
        self.changed = true;
    }

    pub fn has_changed(&self) -> bool {
        self.changed
    }
}

/// Analytic partial derivatives of one block at one point, dense and row-major:
/// `df_dx[i][j] = d(derivative_i)/d(x_j)`, `df_du`, `dy_dx`, `dy_du` likewise (states,
/// inputs and outputs of this block only). Zero-filled before each call; a block writes
/// the entries that are not zero.
#[derive(Debug, Clone, Default)]
pub struct Partials {
    pub n_states: usize,
    pub n_inputs: usize,
    pub n_outputs: usize,
    pub df_dx: Vec<f64>,
    pub df_du: Vec<f64>,
    pub dy_dx: Vec<f64>,
    pub dy_du: Vec<f64>,
}

impl Partials {
    pub fn new(n_states: usize, n_inputs: usize, n_outputs: usize) -> Self {
        Partials {
            n_states,
            n_inputs,
            n_outputs,
            df_dx: vec![0.0; n_states * n_states],
            df_du: vec![0.0; n_states * n_inputs],
            dy_dx: vec![0.0; n_outputs * n_states],
            dy_du: vec![0.0; n_outputs * n_inputs],
        }
    }

    pub fn clear(&mut self) {
        for v in [&mut self.df_dx, &mut self.df_du, &mut self.dy_dx, &mut self.dy_du] {
            v.iter_mut().for_each(|e| *e = 0.0);
        }
    }
}

/// A block instance in a compiled system.
///
/// Defaults describe a stateless, direct-feedthrough-free block without events, so a
/// simple block implements `outputs` and nothing else.
pub trait Block: Send + dyn_clone::DynClone {
    /// Ports of this instance; called once when the system is compiled.
    fn ports(&self) -> Ports;

    /// Number of continuous states.
    fn num_states(&self) -> usize {
        0
    }
    /// Names of the continuous states, for `blocksim check`.
    fn state_names(&self) -> Vec<String> {
        (1..=self.num_states()).map(|i| format!("x{i}")).collect()
    }
    /// Initial continuous states.
    fn initial_states(&self, _x0: &mut [f64]) {}

    /// Which states are algebraic: for those, `derivatives` writes a residual that the
    /// solver drives to zero (a semi-explicit index-1 DAE, M_ii = 0). Empty: none.
    fn algebraic_states(&self) -> Vec<bool> {
        Vec::new()
    }

    /// Analytic partial derivatives at `ctx` (see [`Partials`]); `false` if the block
    /// does not know them, and the solver differentiates numerically.
    fn partials(&self, _ctx: &Ctx, _p: &mut Partials) -> bool {
        false
    }

    /// Outputs at `ctx`. Must not read inputs that are not declared feedthrough.
    fn outputs(&self, ctx: &Ctx, y: &mut [f64]);

    /// Time derivatives of the continuous states.
    fn derivatives(&self, _ctx: &Ctx, _dx: &mut [f64]) {}

    /// Number of zero-crossing functions.
    fn num_zero_crossings(&self) -> usize {
        0
    }
    /// Direction that triggers zero-crossing function `index`. Read once, when the
    /// system is compiled: a block whose watched direction depends on its mode flips the
    /// sign of the function instead (see the `gear` block).
    fn zero_crossing_direction(&self, _index: usize) -> Direction {
        Direction::Both
    }
    /// Values of the zero-crossing functions; an event happens where one changes sign.
    fn zero_crossings(&self, _ctx: &Ctx, _z: &mut [f64]) {}

    /// Whether the block has modes that [`EventCause::ModeCheck`] may change. Blocks that
    /// return `false` are only called for their own zero crossings and time events.
    fn has_modes(&self) -> bool {
        false
    }
    /// Handle an event: change mode, discrete variables or reset states; report each
    /// change through [`EventCtx::changed`].
    fn on_event(&mut self, _ev: &mut EventCtx) {}

    /// The first time event strictly after `t` (a step time, a pulse edge).
    fn next_time_event(&self, _t: f64) -> Option<f64> {
        None
    }

    /// Sample time of a discrete block.
    fn sample_time(&self) -> Option<SampleTime> {
        None
    }
    /// At a sample hit, in evaluation order: compute and latch the outputs for the
    /// coming sample interval (a zero-order hold latches its input here).
    fn sample_outputs(&mut self, ctx: &Ctx, y: &mut [f64]) {
        self.outputs(ctx, y);
    }
    /// At a sample hit, after all outputs: advance the discrete state (`x[k+1] = f(x[k], u[k])`).
    fn sample_update(&mut self, _ctx: &Ctx) {}

    /// Whether [`Block::major_step`] must be called after every accepted step.
    fn wants_major_steps(&self) -> bool {
        false
    }
    /// Called after each accepted step (memory, rate limiter). Returns true if the
    /// block's outputs changed, so the solver must re-evaluate the derivatives.
    fn major_step(&mut self, _ctx: &Ctx) -> bool {
        false
    }

    /// A mechanical block's flanges, inertias and rigid couplings (see
    /// [`crate::mechanics`]); `None` for a signal block.
    fn mechanics(&self) -> Option<crate::mechanics::Mechanics> {
        None
    }

    /// After an output or derivative came out NaN or infinite at `ctx`: why, in the
    /// block's own terms (`division by zero in \`1/floor(x)\``), for the error message.
    /// Called only then, so it may re-evaluate and allocate. `None`: nothing to add.
    fn explain_non_finite(&self, _ctx: &Ctx) -> Option<String> {
        None
    }
}

// A compiled system is cloned to keep a pristine copy (`Simulation::reset`).
dyn_clone::clone_trait_object!(Block);
