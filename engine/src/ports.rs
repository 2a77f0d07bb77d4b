//! Ports, flanges, couplings and zero crossings: declared once, in a block type's
//! [`BlockSpec`], and read and written through typed handles derived from that
//! declaration.
//!
//! A block file declares each port once, as a [`PortDecl`] in its spec (name, dimension,
//! stage, direct feedthrough, doc); the reference (`blocksim blocks TYPE`, docs/blocks.md),
//! the model's connection checks and the block's slot layout all come from it. The block
//! names its handles by the declared names, evaluated at compile time:
//!
//! ```
//! use blocksim_engine::ports::{Input, Output, PortDecl};
//! use blocksim_engine::{BlockSpec, Dim};
//!
//! const SPEC: BlockSpec = BlockSpec {
//!     inputs: &[PortDecl::input("force", "applied force").dim(Dim::FORCE).feedthrough()],
//!     outputs: &[PortDecl::output("acceleration", "a = F / m").dim(Dim::ACCELERATION)],
//!     ..BlockSpec::EMPTY
//! };
//! const FORCE: Input = Input::named(&SPEC, "force");
//! const ACCELERATION: Output = Output::named(&SPEC, "acceleration");
//!
//! let (u, mut y) = ([2.0], [0.0]);
//! y[ACCELERATION] = u[FORCE] / 0.5;
//! assert_eq!(y[ACCELERATION], 4.0);
//! ```
//!
//! A name that is not declared stops the build (the handle is a `const`). A mechanical
//! block's [`Flange`] and [`Coupling`] handles locate the ports that link it to the
//! rotational network: the engine appends them after the block's own ports, in the layout
//! [`Flange::named`] computes, so no block writes that wiring.

use std::ops::{Index, IndexMut};

use crate::block::{BlockSpec, Direction};
use crate::dim::{Dim, SignalUnit};
use crate::mechanics::CouplingState;

/// One port of a block type, as its spec declares it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PortDecl {
    /// What connections name after the `.` (`normal_force`); a pattern such as `in1..inN`
    /// for ports numbered by a parameter (the block then lists its ports itself).
    pub name: &'static str,
    /// SI dimension of the signal (shown with its unit in the reference, used for CSV
    /// headers and the unit checks); `None` for a signal of any dimension.
    pub dim: Option<Dim>,
    /// The name of its unit where `dim` has more than one reading ([`SignalUnit::name`]).
    pub unit_name: Option<&'static str>,
    /// Inputs only: whether the block's outputs depend on this input at the same instant.
    pub feedthrough: bool,
    /// Evaluation stage (see [`Port::stage`]).
    pub stage: u8,
    /// Inputs only: an instance may be built without it (see [`Ports::without`]); the doc
    /// says when.
    pub optional: bool,
    /// One line: what the signal is.
    pub doc: &'static str,
}

impl PortDecl {
    /// An input of stage 0, of any dimension, not feedthrough.
    pub const fn input(name: &'static str, doc: &'static str) -> Self {
        PortDecl { name, dim: None, unit_name: None, feedthrough: false, stage: 0, optional: false, doc }
    }
    /// An output of stage 0, of any dimension.
    pub const fn output(name: &'static str, doc: &'static str) -> Self {
        PortDecl { name, dim: None, unit_name: None, feedthrough: false, stage: 0, optional: false, doc }
    }
    /// The same port of dimension `dim`.
    pub const fn dim(mut self, dim: Dim) -> Self {
        self.dim = Some(dim);
        self
    }
    /// The same port in `unit`: its dimension and the unit's name (an angle in rad, an
    /// energy in J).
    pub const fn unit(mut self, unit: SignalUnit) -> Self {
        self.dim = Some(unit.dim);
        self.unit_name = unit.name;
        self
    }
    /// The same input, with direct feedthrough.
    pub const fn feedthrough(mut self) -> Self {
        self.feedthrough = true;
        self
    }
    /// The same port at evaluation stage `stage`.
    pub const fn stage(mut self, stage: u8) -> Self {
        self.stage = stage;
        self
    }
    /// The same input, which an instance may leave out. Its slot is its position in the
    /// declaration, so it must come before a numbered pattern (`in1..inN`), whose length
    /// varies.
    pub const fn optional(mut self) -> Self {
        self.optional = true;
        self
    }
}

/// One flange of a mechanical block type, as its spec declares it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FlangeSpec {
    /// What `--` connections name after the `.` (`flange_a`).
    pub name: &'static str,
    /// One line: which shaft it is.
    pub doc: &'static str,
}

/// One rigid coupling a mechanical block type may engage, as its spec declares it (its
/// row, which may depend on parameters, is given when the block is built:
/// [`CouplingDecl`](crate::mechanics::CouplingDecl)).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CouplingSpec {
    /// For messages and `blocksim check` (`lock-up`, `mesh`).
    pub name: &'static str,
    /// One line: what it holds and when.
    pub doc: &'static str,
}

/// One zero-crossing function of a block type, as its spec declares it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ZeroCrossingDecl {
    /// For the event log (`slip`, `breakaway`).
    pub name: &'static str,
    /// The way it must cross zero to trigger an event.
    pub direction: Direction,
    /// One line: what crossing zero means.
    pub doc: &'static str,
}

const fn same(a: &str, b: &str) -> bool {
    let (a, b) = (a.as_bytes(), b.as_bytes());
    if a.len() != b.len() {
        return false;
    }
    let mut i = 0;
    while i < a.len() {
        if a[i] != b[i] {
            return false;
        }
        i += 1;
    }
    true
}

macro_rules! position_of {
    ($list:expr, $name:expr, $what:literal) => {{
        let list = $list;
        let mut i = 0;
        loop {
            if i == list.len() {
                panic!(concat!("no ", $what, " of that name in the block's spec"));
            }
            if same(list[i].name, $name) {
                break i;
            }
            i += 1;
        }
    }};
}

/// A block's input, an index into the `u` slice of [`Ctx`](crate::Ctx) and
/// [`EventCtx`](crate::EventCtx): `ctx.u[SPEED]`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Input(usize);

/// A block's output, an index into the `y` slice [`Block::outputs`](crate::Block::outputs)
/// writes: `y[TORQUE] = ...`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Output(usize);

/// A block's zero-crossing function, an index into the `z` slice of
/// [`Block::zero_crossings`](crate::Block::zero_crossings) and the one an
/// [`EventCause::ZeroCrossing`](crate::EventCause::ZeroCrossing) names.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct ZeroCrossing(usize);

impl Input {
    /// The declared input `name` of `spec`.
    pub const fn named(spec: &BlockSpec, name: &str) -> Input {
        Input(position_of!(spec.inputs, name, "input"))
    }
    /// Input number `index` of a block whose ports are numbered (`in1..inN`: `nth(0)` is
    /// `in1`), or that lists its own.
    #[inline]
    pub const fn nth(index: usize) -> Input {
        Input(index)
    }
    /// Its position among the block's inputs (the column of the input partials).
    #[inline]
    pub const fn index(self) -> usize {
        self.0
    }
}

impl Output {
    /// The declared output `name` of `spec`.
    pub const fn named(spec: &BlockSpec, name: &str) -> Output {
        Output(position_of!(spec.outputs, name, "output"))
    }
    /// Output number `index` of a block whose outputs are numbered or listed by the block.
    #[inline]
    pub const fn nth(index: usize) -> Output {
        Output(index)
    }
    /// Its position among the block's outputs (the row of the output partials).
    #[inline]
    pub const fn index(self) -> usize {
        self.0
    }
}

impl ZeroCrossing {
    /// The declared zero-crossing function `name` of `spec`.
    pub const fn named(spec: &BlockSpec, name: &str) -> ZeroCrossing {
        ZeroCrossing(position_of!(spec.zero_crossings, name, "zero crossing"))
    }
    /// Function number `index` of a block whose functions are not declared (one per
    /// transition of a state machine).
    #[inline]
    pub const fn nth(index: usize) -> ZeroCrossing {
        ZeroCrossing(index)
    }
    /// Its position among the block's zero-crossing functions.
    #[inline]
    pub const fn index(self) -> usize {
        self.0
    }
}

/// Internal outputs per coupling: engaged flag, efficiency factor, acceleration.
/// What a block reports per coupling ([`CouplingState`]), one internal output each, in
/// this order.
pub(crate) const COUPLING_STATE_SLOTS: [&str; 4] = ["engaged", "efficiency", "acceleration", "applied"];
pub(crate) const COUPLING_OUTPUTS: usize = COUPLING_STATE_SLOTS.len();

/// A mechanical block's flange, and the internal ports that link it to its shaft: the
/// shaft's angle and speed (inputs of stage 0) and the torque the block applies to it (an
/// output).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Flange {
    index: usize,
    name: &'static str,
    angle: Input,
    speed: Input,
    torque: Output,
}

impl Flange {
    /// The declared flange `name` of `spec`, with its network ports where the engine
    /// puts them: after the block's declared inputs, an angle and a speed for each flange,
    /// then a torque for each coupling; after its declared outputs, a torque for each
    /// flange, then the state of each coupling.
    pub const fn named(spec: &BlockSpec, name: &str) -> Flange {
        let index = position_of!(spec.flanges, name, "flange");
        let inputs = spec.inputs.len();
        Flange {
            index,
            name: spec.flanges[index].name,
            angle: Input(inputs + 2 * index),
            speed: Input(inputs + 2 * index + 1),
            torque: Output(spec.outputs.len() + index),
        }
    }
    /// Its position among the block's flanges (the index a coupling row's terms take).
    #[inline]
    pub const fn index(self) -> usize {
        self.index
    }
    /// Its declared name.
    #[inline]
    pub const fn name(self) -> &'static str {
        self.name
    }
    /// The input that holds its shaft's angle (rad).
    #[inline]
    pub const fn angle(self) -> Input {
        self.angle
    }
    /// The input that holds its shaft's speed (rad/s).
    #[inline]
    pub const fn speed(self) -> Input {
        self.speed
    }
    /// The output for the torque the block applies to the flange (N m, positive
    /// accelerates it).
    #[inline]
    pub const fn torque(self) -> Output {
        self.torque
    }
}

/// A mechanical block's rigid coupling, and its internal ports: the constraint torque the
/// network solves for (an input of stage 1) and the state the block reports (outputs).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Coupling {
    index: usize,
    name: &'static str,
    torque: Input,
    state: Output,
}

impl Coupling {
    /// The declared coupling `name` of `spec`, with its network ports (see
    /// [`Flange::named`] for the layout).
    pub const fn named(spec: &BlockSpec, name: &str) -> Coupling {
        let index = position_of!(spec.couplings, name, "coupling");
        Coupling {
            index,
            name: spec.couplings[index].name,
            torque: Input(spec.inputs.len() + 2 * spec.flanges.len() + index),
            state: Output(spec.outputs.len() + spec.flanges.len() + COUPLING_OUTPUTS * index),
        }
    }
    /// Its position among the block's couplings.
    #[inline]
    pub const fn index(self) -> usize {
        self.index
    }
    /// Its declared name.
    #[inline]
    pub const fn name(self) -> &'static str {
        self.name
    }
    /// The input that holds the torque it transmits from its first flange to the others
    /// (N m; the constraint multiplier), current from stage 1 on, zero while released.
    #[inline]
    pub const fn torque(self) -> Input {
        self.torque
    }
    /// Report its state (stage 0), from the block's current mode.
    #[inline]
    pub fn set_state(self, y: &mut [f64], state: CouplingState) {
        let base = self.state.0;
        y[base] = if state.engaged { 1.0 } else { 0.0 };
        y[base + 1] = state.efficiency_factor;
        y[base + 2] = state.acceleration;
        y[base + 3] = if state.applied { 1.0 } else { 0.0 };
    }
}

// On `Vec<f64>` as well: indexing does not look through `Vec`'s own `Index` to the slice's
// (block tests build their `u` and `y` as vectors).
macro_rules! index_slice_by {
    ($handle:ty) => {
        impl Index<$handle> for [f64] {
            type Output = f64;
            #[inline]
            fn index(&self, at: $handle) -> &f64 {
                &self[at.0]
            }
        }
        impl IndexMut<$handle> for [f64] {
            #[inline]
            fn index_mut(&mut self, at: $handle) -> &mut f64 {
                &mut self[at.0]
            }
        }
        impl Index<$handle> for Vec<f64> {
            type Output = f64;
            #[inline]
            fn index(&self, at: $handle) -> &f64 {
                &self[at.0]
            }
        }
        impl IndexMut<$handle> for Vec<f64> {
            #[inline]
            fn index_mut(&mut self, at: $handle) -> &mut f64 {
                &mut self[at.0]
            }
        }
    };
}
index_slice_by!(Input);
index_slice_by!(Output);
index_slice_by!(ZeroCrossing);

/// A port of a built block instance.
#[derive(Debug, Clone, PartialEq)]
pub struct Port {
    /// Unique among the block's inputs (or outputs); what connections name after the `.`.
    /// The engine's internal ports start with `@`.
    pub name: String,
    /// SI dimension of the signal, if the block knows it (used for CSV headers and checks).
    pub dim: Option<Dim>,
    /// The name of its unit where `dim` has more than one reading ([`SignalUnit::name`]).
    pub unit_name: Option<&'static str>,
    /// Inputs only: whether the block's outputs depend on this input at the same instant.
    pub feedthrough: bool,
    /// Evaluation stage. A block whose outputs do not all depend on the same inputs may
    /// split them into stages: an output of stage `s` depends only on feedthrough inputs
    /// of stage `s` or lower. The engine evaluates such a block once per stage, so that a
    /// signal path may leave the block at an early stage and come back into a later one
    /// without forming an algebraic loop (a driveline element's friction torque leaves
    /// before the coupling torque that depends on it comes back). Most blocks: 0.
    pub stage: u8,
    /// How the port is wired.
    pub role: PortRole,
}

/// Who connects a port.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PortRole {
    /// The model, by its name; logged if an output.
    Model,
    /// The engine (the links between mechanical blocks and their rotational network): not
    /// logged and not connectable.
    Internal,
    /// Nobody: an optional input this instance was built without. It keeps its slot, so
    /// the handles of the ports after it stay where the spec puts them, and reads 0.
    Absent,
}

impl Port {
    /// An input of stage 0 without a known dimension; `feedthrough` as for
    /// [`Port::feedthrough`].
    pub fn input(name: impl Into<String>, feedthrough: bool) -> Self {
        Port { name: name.into(), dim: None, unit_name: None, feedthrough, stage: 0, role: PortRole::Model }
    }
    /// An output of stage 0 without a known dimension.
    pub fn output(name: impl Into<String>) -> Self {
        Port { name: name.into(), dim: None, unit_name: None, feedthrough: false, stage: 0, role: PortRole::Model }
    }
    /// The port `decl` declares, named `name` (one of a numbered pattern's ports, or a port
    /// named by a parameter).
    pub fn like(decl: &PortDecl, name: impl Into<String>) -> Self {
        Port {
            name: name.into(),
            dim: decl.dim,
            unit_name: decl.unit_name,
            feedthrough: decl.feedthrough,
            stage: decl.stage,
            role: PortRole::Model,
        }
    }
    /// The `n` ports of the numbered pattern `decl` declares (`in1..inN`): its prefix
    /// alone for one port (`in`), else the prefix numbered from 1 (`in1`, `in2`, ...), each
    /// like `decl`. A declaration that is no pattern (`in`) is its own prefix.
    pub fn numbered(decl: &PortDecl, n: usize) -> Vec<Port> {
        let prefix = decl.name.split_once("1..").map_or(decl.name, |(prefix, _)| prefix);
        match n {
            1 => vec![Port::like(decl, prefix)],
            _ => (1..=n).map(|i| Port::like(decl, format!("{prefix}{i}"))).collect(),
        }
    }
    /// The same input with direct feedthrough or not (an expression that reads it, or not).
    pub fn with_feedthrough(mut self, feedthrough: bool) -> Self {
        self.feedthrough = feedthrough;
        self
    }
    /// The same port with its SI dimension (`None`: unknown).
    pub fn with_dim(mut self, dim: Option<Dim>) -> Self {
        self.dim = dim;
        self.unit_name = None;
        self
    }
    /// The same port in `unit` (`None`: unknown).
    pub fn with_unit(mut self, unit: Option<SignalUnit>) -> Self {
        self.dim = unit.map(|u| u.dim);
        self.unit_name = unit.and_then(|u| u.name);
        self
    }
    /// Its unit, if known.
    pub fn unit(&self) -> Option<SignalUnit> {
        self.dim.map(|dim| SignalUnit { dim, name: self.unit_name })
    }
    /// The same port at evaluation stage `stage` (see [`Port::stage`]).
    pub fn at_stage(mut self, stage: u8) -> Self {
        self.stage = stage;
        self
    }
    /// Whether the engine wires it (see [`PortRole::Internal`]).
    pub fn is_internal(&self) -> bool {
        self.role == PortRole::Internal
    }
    /// Whether a model may name it in a connection.
    pub fn is_connectable(&self) -> bool {
        self.role == PortRole::Model
    }
    pub(crate) fn internal(mut self) -> Self {
        self.role = PortRole::Internal;
        self
    }
}

impl From<&PortDecl> for Port {
    fn from(decl: &PortDecl) -> Self {
        Port::like(decl, decl.name)
    }
}

/// Input and output ports of a block instance, fixed when it is built.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Ports {
    /// In the order of the `u` slice of [`Ctx`](crate::Ctx) and [`EventCtx`](crate::EventCtx).
    pub inputs: Vec<Port>,
    /// In the order of the `y` slice [`Block::outputs`](crate::Block::outputs) writes.
    pub outputs: Vec<Port>,
}

impl Ports {
    /// Every port `spec` declares, as declared.
    pub fn declared(spec: &BlockSpec) -> Self {
        Ports {
            inputs: spec.inputs.iter().map(Port::from).collect(),
            outputs: spec.outputs.iter().map(Port::from).collect(),
        }
    }

    /// The same ports with the optional input `input` left out unless `present`: it keeps
    /// its slot (see [`PortRole::Absent`]).
    pub fn without(mut self, input: Input, present: bool) -> Self {
        if !present {
            self.inputs[input.0].role = PortRole::Absent;
        }
        self
    }

    /// For [`crate::Block::output_reads`]: every output reads every input, except those
    /// listed in `narrower`, which read only the inputs given with them.
    pub fn output_reads(&self, narrower: &[(Output, &[Input])]) -> Vec<Vec<usize>> {
        let every: Vec<usize> = (0..self.inputs.len()).collect();
        let mut reads = vec![every; self.outputs.len()];
        for (output, inputs) in narrower {
            reads[output.0] = inputs.iter().map(|i| i.0).collect();
        }
        reads
    }

    /// The same ports with input `input`'s direct feedthrough set to `feedthrough` (a
    /// controller without a proportional term does not pass its input through).
    pub fn with_feedthrough(mut self, input: Input, feedthrough: bool) -> Self {
        self.inputs[input.0].feedthrough = feedthrough;
        self
    }

    /// Append the internal ports that link a mechanical block with these flanges and
    /// couplings to the rotational network, in the layout of [`Flange::named`], as the
    /// compiler does (public for the blocks' unit tests).
    pub fn append_network(&mut self, mechanics: &crate::mechanics::Mechanics) {
        for f in &mechanics.flanges {
            self.inputs.push(Port::input(format!("@{}.phi", f.name), true).with_dim(Some(Dim::ANGLE)).internal());
            self.inputs.push(Port::input(format!("@{}.w", f.name), true).with_dim(Some(Dim::ANGULAR_SPEED)).internal());
        }
        for c in &mechanics.couplings {
            self.inputs.push(
                Port::input(format!("@{}.torque", c.name), true).with_dim(Some(Dim::TORQUE)).at_stage(1).internal(),
            );
        }
        for f in &mechanics.flanges {
            self.outputs.push(Port::output(format!("@{}.tau", f.name)).with_dim(Some(Dim::TORQUE)).internal());
        }
        for c in &mechanics.couplings {
            for what in COUPLING_STATE_SLOTS {
                self.outputs.push(Port::output(format!("@{}.{what}", c.name)).internal());
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_numbered_pattern_names_its_ports_from_its_prefix() {
        let decl = PortDecl::input("qout1..qoutM", "flows out").dim(Dim::FLOW).feedthrough().stage(1);
        let names = |n| Port::numbered(&decl, n).into_iter().map(|p| p.name).collect::<Vec<_>>();
        assert_eq!(names(1), ["qout"]);
        assert_eq!(names(3), ["qout1", "qout2", "qout3"]);
        assert!(names(0).is_empty());
        assert!(Port::numbered(&decl, 2).iter().all(|p| p.dim == Some(Dim::FLOW) && p.feedthrough && p.stage == 1));
        let plain = PortDecl::input("in", "a lone input");
        assert_eq!(Port::numbered(&plain, 1)[0].name, "in", "no pattern: its own prefix");
    }
}
