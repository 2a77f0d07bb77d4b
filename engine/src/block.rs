//! The block trait: what the simulation loop asks of every block, and the static
//! metadata ([`BlockSpec`]) that drives model validation, `blocksim blocks` and the docs.
//!
//! Evaluation methods take `&self`: outputs, derivatives and zero-crossing functions are
//! pure functions of time, continuous states, inputs and the block's discrete state and
//! mode. Only the loop's major-step, sample-hit and event calls (`&mut self`) change a
//! block, so evaluations at trial points (Runge-Kutta stages, root location on the dense
//! output) never disturb it.

use crate::dim::{Dim, SignalUnit};
use crate::ports::ZeroCrossing;
pub use crate::ports::{CouplingSpec, FlangeSpec, Port, PortDecl, Ports, ZeroCrossingDecl};

/// How a parameter is written in a model file and what it must evaluate to. The engine
/// reads every kind into a typed value ([`crate::build::BuildCtx`]'s getters), so a block
/// never walks the value tree; the nested kinds (`Record`, `Records`, `Map`) declare the
/// shape of structured parameters (an `equations` block's events, a `state_machine`'s
/// transitions), checked as a block's own parameters are.
#[derive(Debug, Clone, Copy)]
pub enum ParamKind {
    /// A number, a quantity with units, or an expression over `[parameters]`, of this
    /// dimension. `None` accepts any dimension (a gain's factor, a constant's value).
    Scalar(Option<Dim>),
    /// A whole number, or an expression over `[parameters]` that evaluates to one.
    Integer,
    /// `true` or `false`, or an expression over `[parameters]` that is 1 or 0.
    Bool,
    /// A string; if `choices` is non-empty, one of them.
    Text {
        /// The allowed values (`"linear"`, `"hold"`); empty: any string.
        choices: &'static [&'static str],
    },
    /// An array of scalars of one dimension (`None`: any).
    List(Option<Dim>),
    /// An array of equally long rows of scalars (a map over two breakpoint lists), of
    /// one dimension: this one, or with `None` that of its first quantity. Read as
    /// a [`Matrix`](crate::build::Matrix).
    Table(Option<Dim>),
    /// A matrix whose entries may each have their own dimension (SI values): an array of
    /// equally long rows, a flat array (one row or one column: the block decides from the
    /// sizes it knows) or one number (1 x 1). Read as a [`Matrix`](crate::build::Matrix)
    /// that remembers which of the three was written.
    Matrix,
    /// An array of distinct strings (port, state, column or signal names); one string is
    /// an array of one. Read as `&[Spanned<String>]`.
    Names,
    /// One name, an array of names, or `"*"` for all of them. Read as a
    /// [`Selection`](crate::build::Selection).
    Selection,
    /// A number, a quantity or an expression string that the block compiles itself, over
    /// its own names (its states, inputs) as well as the model's `[parameters]`. Read as
    /// an [`Expression`](crate::build::Expression).
    Expression,
    /// An inline table whose keys are the given spec's parameters, each checked (kind,
    /// dimension, bound, presence) as a block's parameters are. Read as a nested
    /// [`BuildCtx`](crate::BuildCtx).
    Record(&'static BlockSpec),
    /// An array of such tables, each read as a nested [`BuildCtx`](crate::BuildCtx).
    Records(&'static BlockSpec),
    /// A table from names (its keys, in the order written) to values of one kind. Read
    /// as [`Entry`](crate::build::Entry)s.
    Map(&'static ParamKind),
}

/// The values a numeric parameter (`Scalar`, `Integer`, each element of a `List` or a
/// `Table`) may take; every bounded value must also be finite. Checked where the value was written,
/// before the block's constructor sees it, and shown in the reference.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Bound {
    /// Any value, infinite ones included (a limit that may be `inf`).
    Any,
    /// Finite.
    Finite,
    /// Finite and > 0.
    Positive,
    /// Finite and >= 0.
    NonNegative,
    /// Finite and >= the value.
    AtLeast(f64),
    /// Finite and in the closed interval.
    Between(f64, f64),
    /// 0 < x <= 1 (an efficiency).
    Fraction,
}

impl Bound {
    /// Whether `x` satisfies the bound.
    pub fn admits(self, x: f64) -> bool {
        match self {
            Bound::Any => !x.is_nan(),
            _ if !x.is_finite() => false,
            Bound::Finite => true,
            Bound::Positive => x > 0.0,
            Bound::NonNegative => x >= 0.0,
            Bound::AtLeast(min) => x >= min,
            Bound::Between(min, max) => (min..=max).contains(&x),
            Bound::Fraction => x > 0.0 && x <= 1.0,
        }
    }

    /// As the reference and the errors write it (`> 0`), `None` for [`Bound::Any`].
    pub fn text(self) -> Option<String> {
        Some(match self {
            Bound::Any => return None,
            Bound::Finite => "finite".into(),
            Bound::Positive => "> 0".into(),
            Bound::NonNegative => ">= 0".into(),
            Bound::AtLeast(min) => format!(">= {min}"),
            Bound::Between(min, max) => format!("in [{min}, {max}]"),
            Bound::Fraction => "in (0, 1]".into(),
        })
    }
}

/// Whether a model file must set a parameter.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Presence {
    /// It must.
    Required,
    /// It may leave it out for this default, written as in a model file (`"0 s"`).
    Default(&'static str),
    /// It may leave it out, and the block then does without it
    /// ([`BuildCtx::optional_scalar`](crate::BuildCtx::optional_scalar) is `None`), rather
    /// than a sentinel value standing for "not given".
    Optional,
}

/// One parameter of a block type.
#[derive(Debug, Clone, Copy)]
pub struct ParamSpec {
    /// The key in the block's `[blocks.NAME]` table, and the name [`BuildCtx`](crate::BuildCtx)'s
    /// getters take.
    pub name: &'static str,
    /// How it is written and checked before the constructor sees it.
    pub kind: ParamKind,
    /// Whether it must be given, and its default if it may be left out.
    pub presence: Presence,
    /// The values it may take (numeric kinds only).
    pub bound: Bound,
    /// One line for `blocksim blocks` and the reference, with units where they help.
    pub doc: &'static str,
}

impl ParamSpec {
    /// A parameter the model file must set.
    pub const fn required(name: &'static str, kind: ParamKind, doc: &'static str) -> Self {
        ParamSpec { name, kind, presence: Presence::Required, bound: Bound::Any, doc }
    }
    /// A parameter with a `default`, written as in a model file (`"0 s"`).
    pub const fn optional(name: &'static str, kind: ParamKind, default: &'static str, doc: &'static str) -> Self {
        ParamSpec { name, kind, presence: Presence::Default(default), bound: Bound::Any, doc }
    }
    /// A parameter the model file may leave out, without a default (see
    /// [`Presence::Optional`]).
    pub const fn omittable(name: &'static str, kind: ParamKind, doc: &'static str) -> Self {
        ParamSpec { name, kind, presence: Presence::Optional, bound: Bound::Any, doc }
    }
    /// The same parameter with its values bounded by `bound`.
    pub const fn bounded(mut self, bound: Bound) -> Self {
        self.bound = bound;
        self
    }
    /// Its default, if it has one.
    pub const fn default(&self) -> Option<&'static str> {
        match self.presence {
            Presence::Default(d) => Some(d),
            _ => None,
        }
    }
}

/// Static description of a block type: with its parameters, it declares each port,
/// flange, coupling and zero-crossing function once (see [`crate::ports`]).
#[derive(Debug, Clone, Copy)]
pub struct BlockSpec {
    /// What a model's `type = "..."` names; the key of the [`Library`](crate::Library).
    pub type_name: &'static str,
    /// Library section: sources, math, continuous, discrete, lookup, logic, ...
    pub category: &'static str,
    /// One line.
    pub summary: &'static str,
    /// Equations (with seed and equation numbers), modes and events, as plain text.
    pub description: &'static str,
    /// Every parameter the block accepts; [`BuildCtx::new`](crate::BuildCtx::new) rejects
    /// any other key.
    pub params: &'static [ParamSpec],
    /// Input ports, in slot order: what [`Block::ports`] gives by default and what
    /// [`Input::named`](crate::ports::Input::named) finds. A block whose ports depend on
    /// its parameters declares the pattern (`in1..inN`) and lists its ports itself.
    pub inputs: &'static [PortDecl],
    /// Output ports, in slot order, as for the inputs.
    pub outputs: &'static [PortDecl],
    /// A mechanical block's flanges, in the order of its
    /// [`Mechanics::flanges`](crate::mechanics::Mechanics::flanges).
    pub flanges: &'static [FlangeSpec],
    /// A mechanical block's rigid couplings, in the order of its
    /// [`Mechanics::couplings`](crate::mechanics::Mechanics::couplings).
    pub couplings: &'static [CouplingSpec],
    /// Zero-crossing functions with names and the direction each watches. Empty for a
    /// block that has none, or whose number depends on its parameters (it then answers
    /// [`Block::num_zero_crossings`] and the methods after it).
    pub zero_crossings: &'static [ZeroCrossingDecl],
}

impl BlockSpec {
    /// A spec with nothing in it, to fill in with `..BlockSpec::EMPTY`.
    pub const EMPTY: BlockSpec = BlockSpec {
        type_name: "",
        category: "",
        summary: "",
        description: "",
        params: &[],
        inputs: &[],
        outputs: &[],
        flanges: &[],
        couplings: &[],
        zero_crossings: &[],
    };

    /// The parameter called `name`, if the block type has one.
    pub fn param(&self, name: &str) -> Option<&ParamSpec> {
        self.params.iter().find(|p| p.name == name)
    }

    /// How long the `u` and `y` slices of an instance with exactly the declared ports
    /// are, the network ports of its flanges and couplings included (for block unit tests
    /// that call a block's methods directly).
    pub const fn slots(&self) -> Slots {
        let (flanges, couplings) = (self.flanges.len(), self.couplings.len());
        Slots {
            inputs: self.inputs.len() + 2 * flanges + couplings,
            outputs: self.outputs.len() + flanges + crate::ports::COUPLING_OUTPUTS * couplings,
        }
    }
}

/// The lengths of a block's input and output slices ([`BlockSpec::slots`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Slots {
    /// Length of `u`.
    pub inputs: usize,
    /// Length of `y`.
    pub outputs: usize,
}

/// Time, the block's own continuous states and its inputs at one evaluation point.
/// The point may be a trial one (a Runge-Kutta stage, a root-location iterate, a
/// finite-difference perturbation), not only an accepted step.
#[derive(Debug, Clone, Copy)]
pub struct Ctx<'a> {
    /// Simulation time (s).
    pub t: f64,
    /// The block's own continuous states, [`Block::num_states`] of them.
    pub x: &'a [f64],
    /// The block's inputs, in the order of [`Ports::inputs`] (internal ones included).
    /// In [`Block::outputs`] only feedthrough inputs of the stage being evaluated or a
    /// lower one are current; the others may still hold values of an earlier evaluation.
    pub u: &'a [f64],
}

/// Which way a zero-crossing function must cross zero to trigger an event.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Direction {
    /// From negative to positive.
    Rising,
    /// From positive to negative.
    Falling,
    /// Either way.
    Both,
}

/// A periodic sample time of a discrete block.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SampleTime {
    /// Time between hits (s); finite and > 0.
    pub period_s: f64,
    /// Time of hit 0 (s), finite and >= 0: the hits are at `offset_s + k * period_s`,
    /// k = 0, 1, ..., those before the start time skipped. Blocks with equal sample
    /// times hit together.
    pub offset_s: f64,
}

/// Why a block's event handler is called.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum EventCause {
    /// Zero-crossing function `index` crossed zero in `direction` (Rising or Falling),
    /// and that direction is one it watches.
    ZeroCrossing {
        /// Which of the block's own zero-crossing functions.
        index: ZeroCrossing,
        /// The way it crossed: never [`Direction::Both`].
        direction: Direction,
    },
    /// A time event the block scheduled through [`Block::next_time_event`] is due now.
    TimeEvent,
    /// Event iteration: something changed at this instant; the block should bring its
    /// mode in line with its current inputs and states.
    ModeCheck,
}

/// What a block is given when it handles an event.
pub struct EventCtx<'a> {
    /// Time of the event (s); at a zero crossing, the located crossing time.
    pub t: f64,
    /// Why the handler is called.
    pub cause: EventCause,
    /// The block's continuous states, writable for resets.
    pub x: &'a mut [f64],
    /// The block's inputs at `t`, in the order of [`Ports::inputs`], as last evaluated at
    /// this instant.
    pub u: &'a [f64],
    messages: &'a mut Vec<String>,
    changed: bool,
    failure: Option<String>,
}

impl<'a> EventCtx<'a> {
    /// A context over the block's states `x` and inputs `u`; log lines the handler
    /// reports through [`EventCtx::changed`] are appended to `messages`. The engine makes
    /// one for each call of [`Block::on_event`]; block unit tests make their own.
    pub fn new(t: f64, cause: EventCause, x: &'a mut [f64], u: &'a [f64], messages: &'a mut Vec<String>) -> Self {
        EventCtx { t, cause, x, u, messages, changed: false, failure: None }
    }

    /// The event cannot be handled (the block's equations have no solution in the new
    /// mode): the run stops with this message, the time and the block's name.
    pub fn fail(&mut self, why: impl Into<String>) {
        self.failure = Some(why.into());
    }

    /// The failure [`EventCtx::fail`] recorded, if any, leaving none. For the engine, after
    /// the handler returns.
    pub(crate) fn take_failure(&mut self) -> Option<String> {
        self.failure.take()
    }

    /// Record that the block changed mode, discrete state or continuous state, with a
    /// message for the event log ("locked", "bounce: v = -e*v"). A handler must report
    /// every change (here or through [`EventCtx::changed_quietly`]): only a reported one
    /// makes the loop re-evaluate, check the other blocks' modes again and re-solve the
    /// algebraic variables.
    pub fn changed(&mut self, what: impl Into<String>) {
        self.changed = true;
        self.messages.push(what.into());
    }

    /// Record a change without a log line, for bookkeeping that would flood the event log
    /// (a measuring window restarted at every controller state).
    pub fn changed_quietly(&mut self) {
        self.changed = true;
    }

    /// Whether the handler reported a change, logged or quiet.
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
    /// The block's number of continuous states: the row length of `df_dx`, `dy_dx`.
    pub n_states: usize,
    /// The block's number of inputs (internal ones included): the row length of `df_du`, `dy_du`.
    pub n_inputs: usize,
    /// The block's number of outputs.
    pub n_outputs: usize,
    /// `n_states x n_states`: d(derivative_i)/d(x_j) at `[i * n_states + j]`.
    pub df_dx: Vec<f64>,
    /// `n_states x n_inputs`: d(derivative_i)/d(u_j) at `[i * n_inputs + j]`.
    pub df_du: Vec<f64>,
    /// `n_outputs x n_states`: d(y_i)/d(x_j) at `[i * n_states + j]`.
    pub dy_dx: Vec<f64>,
    /// `n_outputs x n_inputs`: d(y_i)/d(u_j) at `[i * n_inputs + j]`; must stay zero for
    /// inputs that are not feedthrough.
    pub dy_du: Vec<f64>,
}

impl Partials {
    /// Zero-filled matrices for a block of these sizes.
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

    /// Set every entry to zero, keeping the sizes.
    pub fn clear(&mut self) {
        for v in [&mut self.df_dx, &mut self.df_du, &mut self.dy_dx, &mut self.dy_du] {
            v.iter_mut().for_each(|e| *e = 0.0);
        }
    }
}

/// What one output or one state's derivative of a block reads ([`Block::dependencies`]):
/// indices of the block's own states and inputs.
#[derive(Debug, Clone, Default, PartialEq, Eq, Hash)]
pub struct Reads {
    /// Its states, by index among the block's.
    pub states: Vec<usize>,
    /// Its inputs, by index among the block's ports' inputs.
    pub inputs: Vec<usize>,
}

/// A block's [`Reads`]: one per output, one per state's derivative, each an index into
/// the distinct `reads`, so that the many outputs that read the same inputs (the shafts of
/// one rigidly coupled group) share one list instead of a copy each.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Dependencies {
    /// The distinct lists.
    pub reads: Vec<Reads>,
    /// One index into `reads` per output of [`Block::ports`], in order.
    pub outputs: Vec<usize>,
    /// One index into `reads` per state, in order.
    pub derivatives: Vec<usize>,
}

impl Dependencies {
    /// From one [`Reads`] per output and one per state's derivative, the equal lists
    /// stored once.
    pub fn from_lists(outputs: Vec<Reads>, derivatives: Vec<Reads>) -> Dependencies {
        let mut reads: Vec<Reads> = Vec::new();
        // Only looked up: the lists' order is that of their first appearance.
        let mut known: std::collections::HashMap<Reads, usize> = std::collections::HashMap::new();
        let mut index_of = |r: Reads| {
            *known.entry(r).or_insert_with_key(|r| {
                reads.push(r.clone());
                reads.len() - 1
            })
        };
        let outputs = outputs.into_iter().map(&mut index_of).collect();
        let derivatives = derivatives.into_iter().map(&mut index_of).collect();
        Dependencies { reads, outputs, derivatives }
    }

    /// Whether these are dependencies of a block with `n_states` states, `n_inputs` inputs
    /// and `n_outputs` outputs: a list per output and per state, every index in range.
    pub fn fit(&self, n_states: usize, n_inputs: usize, n_outputs: usize) -> bool {
        let lists_fit = |indices: &[usize]| indices.iter().all(|&r| r < self.reads.len());
        self.outputs.len() == n_outputs
            && self.derivatives.len() == n_states
            && lists_fit(&self.outputs)
            && lists_fit(&self.derivatives)
            && self
                .reads
                .iter()
                .all(|r| r.states.iter().all(|&k| k < n_states) && r.inputs.iter().all(|&k| k < n_inputs))
    }
}

/// The stage [`Block::outputs_of_stage`] is asked for where every output must be right:
/// a plain evaluation, or one run of a cyclic component's outputs.
pub const ALL_STAGES: u8 = u8::MAX;

/// A block instance in a compiled system.
///
/// Defaults describe a stateless, direct-feedthrough-free block without events, so a
/// simple block implements `outputs` and nothing else.
pub trait Block: Send + dyn_clone::DynClone {
    /// Ports of this instance; called once when the system is compiled, with the block
    /// type's spec. Default: every port the spec declares. A block with optional inputs
    /// returns `Ports::declared(spec).without(...)`; one whose ports are numbered or named
    /// by its parameters lists them (from the declared pattern, [`Port::like`]). A
    /// mechanical block lists only its own ports: the engine appends its network ports.
    fn ports(&self, spec: &BlockSpec) -> Ports {
        Ports::declared(spec)
    }

    /// The units of outputs that follow from its inputs' (a gain's output is its input's
    /// unit times its factor's, an integrator's its input's times seconds), so that every
    /// logged signal carries its unit. `inputs` has one entry per input of
    /// [`Block::ports`] (internal ones included), `None` where not known; `outputs` holds
    /// the outputs' units known so far (from [`Block::ports`] or inferred before): set those
    /// that follow, leave the rest. The compiler calls it along the connections until
    /// nothing changes, and keeps a unit once known. Default: none follow.
    fn infer_units(&self, inputs: &[Option<SignalUnit>], outputs: &mut [Option<SignalUnit>]) {
        let _ = (inputs, outputs);
    }

    /// The block's current mode in words (`locked`, `slipping forward`), read before and
    /// after each call of its event handler for the event log (so at every mode check: a
    /// name borrowed from the block or `'static` costs no allocation, the loop copies it
    /// into a buffer it keeps); `None` for a block without named modes.
    fn mode_name(&self) -> Option<std::borrow::Cow<'_, str>> {
        None
    }

    /// Number of continuous states.
    fn num_states(&self) -> usize {
        0
    }
    /// Names of the continuous states, one per state: for `blocksim check` and for the
    /// errors that name a state. Default: `x1`, `x2`, ...
    fn state_names(&self) -> Vec<String> {
        (1..=self.num_states()).map(|i| format!("x{i}")).collect()
    }
    /// Write the initial continuous states into `x0` (zero-filled, [`Block::num_states`]
    /// long). Called when the system is compiled and when a run starts; algebraic states
    /// are then made consistent by the engine.
    fn initial_states(&self, _x0: &mut [f64]) {}

    /// Which states are algebraic: for those, `derivatives` writes a residual that the
    /// solver drives to zero (a semi-explicit index-1 DAE, M_ii = 0). One entry per state;
    /// missing entries (and the empty default) are differential. Read once, when the
    /// system is compiled. Explicit solvers solve such states by Newton at every evaluation.
    fn algebraic_states(&self) -> Vec<bool> {
        Vec::new()
    }

    /// Analytic partial derivatives at `ctx` (see [`Partials`], zero-filled before the call);
    /// `false` if the block does not know them. Called where a Jacobian is needed
    /// (implicit solvers, the stability watch of explicit fixed-step runs), for every
    /// block in evaluation order and again for blocks with states; once one block returns
    /// `false`, the system uses finite differences from then on.
    fn partials(&self, _ctx: &Ctx, _p: &mut Partials) -> bool {
        false
    }

    /// Outputs at `ctx` into `y` (one per [`Ports::outputs`]). Called at every evaluation
    /// point, in evaluation order, once per stage for a block with staged ports (each
    /// call may write all outputs; those of later stages are overwritten later). Must not
    /// read inputs that are not declared feedthrough.
    fn outputs(&self, ctx: &Ctx, y: &mut [f64]);

    /// [`Block::outputs`] where the block is evaluated for its port stage `stage`: the
    /// outputs of that stage and lower must be right, later ones are evaluated again
    /// before they are read ([`ALL_STAGES`]: all outputs). A block whose later stages cost
    /// more than its first (the rotational network: its speeds are states, its torques a
    /// solve) skips them; the default evaluates all. A call for a later stage finds in
    /// `y` what the calls for the earlier ones wrote, at the same point (states, mode)
    /// and with the same inputs of those stages, so it need only write what its own
    /// stage's inputs change (a locked clutch's torque, the lock-up row's).
    fn outputs_of_stage(&self, ctx: &Ctx, _stage: u8, y: &mut [f64]) {
        self.outputs(ctx, y);
    }

    /// When every output is one of the block's own continuous states, in every mode and
    /// bit for bit (an integrator's `y = x`, a hydraulic volume's pressure): per output,
    /// the index of that state among the block's. Read once, when the system is
    /// compiled. The engine then copies the states into the output slots itself, without
    /// calling [`Block::outputs`] or gathering inputs (a block of this kind costs a few
    /// instructions per evaluation instead of a dispatch); tests/declarations.rs checks
    /// every shipped model's declarations against `outputs`. `None`, the default, is
    /// always right. A block with a sample time or staged ports is evaluated as declared
    /// whatever this says.
    fn outputs_are_states(&self) -> Option<Vec<usize>> {
        None
    }

    /// Time derivatives of the continuous states into `dx` (for algebraic states: their
    /// residuals). Called after all outputs at the same point, so every input is current.
    fn derivatives(&self, _ctx: &Ctx, _dx: &mut [f64]) {}

    /// Whether [`Block::outputs`] or [`Block::derivatives`] read the time (`ctx.t`)
    /// itself, not only through the block's states, inputs, mode and discrete state. Read
    /// once, when the system is compiled. `true`, the default, is always right. A block
    /// that returns `false` is not evaluated again at a new time if its states and inputs
    /// are those of the point the system last evaluated (a fixed-step implicit solver's
    /// first Newton iterate at the end of a step is the state at its start; a variable-step
    /// method's stages leave idle parts of a driveline where they were).
    fn reads_time(&self) -> bool {
        true
    }

    /// Number of zero-crossing functions, for a block whose spec declares none
    /// ([`BlockSpec::zero_crossings`]) because their number depends on its parameters;
    /// ignored when the spec declares them. Read once, when the system is compiled.
    fn num_zero_crossings(&self) -> usize {
        0
    }
    /// Direction that triggers zero-crossing function `index`, for a block whose spec
    /// declares none (as for [`Block::num_zero_crossings`]). Read once, when the system is
    /// compiled: a block whose watched direction depends on its mode flips the sign of the
    /// function instead (see the `gear` block).
    fn zero_crossing_direction(&self, _index: usize) -> Direction {
        Direction::Both
    }
    /// The name of zero-crossing function `index` for the event log, for a block whose
    /// spec declares none; `None` logs it as `z` and its index.
    fn zero_crossing_name(&self, _index: usize) -> Option<String> {
        None
    }
    /// Values of the zero-crossing functions into `z`, after all outputs at the same point;
    /// an event happens where one changes sign in a watched direction: the loop locates
    /// the crossing on the step's dense output and calls [`Block::on_event`] with
    /// [`EventCause::ZeroCrossing`] there.
    fn zero_crossings(&self, _ctx: &Ctx, _z: &mut [f64]) {}

    /// What each output and each state's derivative reads, where the block knows better
    /// than "everything" (the default, `None`: every output reads all of its states and
    /// feedthrough inputs, every derivative all of its states and inputs). Read once, when
    /// the system is compiled, for the Jacobian's sparsity: it must hold in every mode.
    /// A block of many independent parts (the rotational network's shafts) declares it, so
    /// that the sparsity, and the compile time, grow with the model, not its square.
    fn dependencies(&self) -> Option<Dependencies> {
        None
    }

    /// What each output and derivative reads in the block's current mode, where that is
    /// less than [`Block::dependencies`] (or [`Block::output_reads`]) says for every mode:
    /// a subset of it (`None`, the default: the same). `ports` as for `output_reads`. The
    /// rotational network's shafts are joined by the couplings engaged now, not by every
    /// coupling that may engage; a synchroniser's cone reads the shift force only while it
    /// synchronises. Asked after an event at which the block reported a change, for the
    /// Jacobian's pattern in the new mode: finite differences then perturb fewer groups of
    /// states. Dependencies that do not fit the ports are ignored.
    fn mode_dependencies(&self, _ports: &Ports) -> Option<Dependencies> {
        None
    }

    /// Which feedthrough inputs each output reads (one list of input indices per output of
    /// `ports`, its [`Block::ports`] with the network's appended; see
    /// [`Ports::output_reads`]), where the block knows better than its port stages say (the
    /// default, `None`: the inputs of [`Block::dependencies`] if declared, else every
    /// feedthrough input of the output's stage or lower). Read once, when the system is
    /// compiled, for the evaluation order: a cycle of connections through blocks none of
    /// whose outputs on it read the input on it (a vehicle's speed goes to the driver,
    /// whose brake comes back to the vehicle's wheel torque, not to its speed) is no
    /// algebraic loop, and the engine evaluates such a block more than once instead of
    /// solving for a torn signal. It must hold in every mode; indices of inputs that are
    /// not feedthrough, or of a later stage, are ignored. Declared lists are checked
    /// against perturbed inputs in the blocks' tests.
    fn output_reads(&self, ports: &Ports) -> Option<Vec<Vec<usize>>> {
        let _ = ports;
        None
    }

    /// Whether the block has modes that [`EventCause::ModeCheck`] may change. Read once,
    /// when the system is compiled. Blocks that return `true` get mode checks at the start
    /// and at every event instant after its events, in data-flow order, repeated until no
    /// block changes (bounded); blocks that return `false` are only called for their own
    /// zero crossings and time events.
    fn has_modes(&self) -> bool {
        false
    }
    /// Handle an event: change mode, discrete variables or reset states; report each
    /// change through [`EventCtx::changed`], or give up through [`EventCtx::fail`]. After
    /// the event instant the solver restarts from the (possibly reset) states.
    fn on_event(&mut self, _ev: &mut EventCtx) {}

    /// The first time event strictly after `t` (a step time, a pulse edge); `None` (or a
    /// time not after `t`) for none. Asked at the start and after every event instant,
    /// so the answer may depend on the mode; the solver stops exactly there and calls
    /// [`Block::on_event`] with [`EventCause::TimeEvent`].
    fn next_time_event(&self, _t: f64) -> Option<f64> {
        None
    }

    /// Sample time of a discrete block; `None` for a block without sample hits. Read
    /// once, when the system is compiled.
    fn sample_time(&self) -> Option<SampleTime> {
        None
    }
    /// At a sample hit, in evaluation order: compute and latch the outputs for the
    /// coming sample interval (a zero-order hold latches its input here). Called instead
    /// of [`Block::outputs`] at the block's final stage in the hit's evaluation pass;
    /// between hits `outputs` must return the latched values.
    fn sample_outputs(&mut self, ctx: &Ctx, y: &mut [f64]) {
        self.outputs(ctx, y);
    }
    /// At a sample hit, after all outputs of the hit were latched, in evaluation order:
    /// advance the discrete state (`x[k+1] = f(x[k], u[k])`), seeing the inputs of that
    /// pass.
    fn sample_update(&mut self, _ctx: &Ctx) {}

    /// Whether [`Block::major_step`] must be called after every accepted step. Read once,
    /// when the system is compiled.
    fn wants_major_steps(&self) -> bool {
        false
    }
    /// Called after each accepted step, with outputs evaluated at the step's end (memory,
    /// rate limiter). Returns true if the block's outputs changed, so the solver must
    /// re-evaluate the derivatives (it restarts).
    fn major_step(&mut self, _ctx: &Ctx) -> bool {
        false
    }

    /// A mechanical block's flanges, inertias and rigid couplings (see
    /// [`crate::mechanics`]); `None` for a signal block. Read once, when the system is
    /// compiled. Its flanges and couplings are the ones its spec declares, in that order;
    /// the engine links them to the network through ports it appends to the block's own
    /// (see [`crate::ports::Flange`]).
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
