//! The rotational network block: shafts (connected sets of flanges) with angle and speed
//! states, and the engaged rigid couplings between them solved exactly each evaluation.

use std::cell::RefCell;
use std::collections::{HashMap, HashSet};

use super::kkt::{ModeSolver, RhsLayout, SolvePath};
use super::sparse::{LuFailure, RowEchelon, SparseLu, Triplets};
use super::{CouplingKind, MechanicalPorts, Mechanics};
use crate::block::Reads;
use crate::block::{Block, Ctx, EventCtx};
use crate::defaults::{INITIAL_SPEED_CHANGE_ABS_RAD_S, INITIAL_SPEED_CHANGE_REL, UNDECLARED_SPEED_WEIGHT};
use crate::dim::Dim;
use crate::ports::{Port, Ports, COUPLING_OUTPUTS, COUPLING_STATE_SLOTS};
use crate::Warning;

/// Relative size below which a coupling row is taken as a combination of the others
/// (two locked clutches in parallel): it is left out and carries no torque.
const REDUNDANT_ROW_TOLERANCE: f64 = 1e-10;

/// Steps of the generic values [`RotationalNetwork::held_still`] gives the free columns
/// (1 + the fractional part of multiples of the golden ratio's inverse: no two alike, none
/// in a simple ratio to another).
const GENERIC_STEP: f64 = 0.618_033_988_749_894_9;

/// A null-vector entry below this fraction of the magnitudes that went into it may be
/// zero: back substitution's round-off is about machine epsilon times the chain's length.
const NULL_VECTOR_ROUND_OFF: f64 = 1e-8;

/// `blocksim check` lists every combination of up to this many switchable couplings.
const MAX_LISTED_SWITCHABLE: usize = 5;

/// A connection to make between two blocks' ports, found while building the network.
/// `None` stands for the network block itself (its index is the compiler's to choose).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Wire {
    /// (block, output index among its outputs).
    pub from: (Option<usize>, usize),
    /// (block, input index among its inputs).
    pub to: (Option<usize>, usize),
}

/// Why the rotational network cannot be built, or cannot switch to a mode.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum NetworkError {
    /// Two flanges on one shaft declare different initial speeds (or angles).
    #[error(
        "`{flange}` and `{other_flange}` are on one shaft but set different initial {what}s ({value} and {other_value}, SI units)"
    )]
    ConflictingInitialValue {
        /// `"speed"` or `"angle"`.
        what: &'static str,
        /// `block.flange` that set the value found second.
        flange: String,
        /// Its value (rad/s or rad).
        value: f64,
        /// `block.flange` that set the value found first.
        other_flange: String,
        /// Its value (rad/s or rad).
        other_value: f64,
    },
    /// The factors of the network's equations need more memory than there is (a network
    /// of many shafts whose couplings form many loops).
    #[error(
        "the rotational network's equations ({shafts} shafts, {couplings} couplings) need more memory to factor than is available"
    )]
    OutOfMemory {
        /// Number of shafts (connected sets of flanges).
        shafts: usize,
        /// Number of declared couplings, engaged or not.
        couplings: usize,
    },
    /// The network's matrix is singular because shafts carry no inertia and no engaged
    /// coupling ties them to one that does.
    #[error(
        "shaft {} has no inertia and no engaged coupling to one, so its acceleration is undefined; \
         connect it to an `inertia` (a small one will do)",
        quoted(shafts)
    )]
    MasslessShaft {
        /// Each shaft as its flanges (`a.flange = b.flange_a`).
        shafts: Vec<String>,
    },
    /// A block declares a coupling without terms, or with a term on a flange it does not
    /// have (a bug in the block).
    #[error("coupling `{coupling}` has no terms or names a flange its block does not have")]
    BadCoupling {
        /// `block name`.
        coupling: String,
    },
    /// The network's matrix is singular for another reason (couplings that contradict
    /// each other).
    #[error("the rotational network's equations are singular in this mode (couplings that fight each other?)")]
    Singular,
    /// Engaged couplings around a loop whose ratios do not multiply to 1: together they
    /// allow only standstill of shafts that no ground holds.
    #[error(
        "tie-up: the engaged couplings {} lock shafts against each other (their ratios around the loop do not agree), \
         so they allow only standstill of shaft{} {}",
        couplings.iter().map(TiedCoupling::to_string).collect::<Vec<_>>().join(", "),
        if shafts.len() == 1 { "" } else { "s" },
        quoted(shafts)
    )]
    TieUp {
        /// The engaged couplings of the loop(s).
        couplings: Vec<TiedCoupling>,
        /// The shafts those couplings join (all held still), each as its flanges.
        shafts: Vec<String>,
    },
}

impl NetworkError {
    /// What to do about it, if there is something to suggest.
    pub fn help(&self) -> Option<&'static str> {
        match self {
            NetworkError::TieUp { .. } => Some(
                "a loop of rigid couplings turns only if the ratios multiply to 1 around it: open one of them \
                 (a clutch that starts slipping: no `locked = true`) or remove one of the parallel paths",
            ),
            _ => None,
        }
    }

    /// The blocks it names, first the one to point at.
    pub fn blocks(&self) -> Vec<&str> {
        match self {
            NetworkError::TieUp { couplings, .. } => couplings.iter().map(|c| c.block.as_str()).collect(),
            _ => Vec::new(),
        }
    }
}

/// One coupling of a tie-up, as its error names it.
#[derive(Debug, Clone, PartialEq)]
pub struct TiedCoupling {
    /// Hierarchical name of the block that declares the coupling.
    pub block: String,
    /// The coupling's name within its block ("mesh", "lock-up").
    pub coupling: String,
    /// What it constrains: `ratio 2` for a two-flange coupling `w_a = 2 w_b`, else its
    /// row over the shafts.
    pub constraint: String,
}

impl std::fmt::Display for TiedCoupling {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "`{}` ({}, {})", self.block, self.coupling, self.constraint)
    }
}

/// `a`, `b`, each in backticks.
fn quoted(names: &[String]) -> String {
    names.iter().map(|n| format!("`{n}`")).collect::<Vec<_>>().join(", ")
}

/// The network block, its connections to the elements, and what building it noticed.
pub struct BuiltNetwork {
    /// The block to add to the system, its initial mode factored and its initial speeds
    /// projected.
    pub network: RotationalNetwork,
    /// Connections between the network and the elements' internal ports, both ways.
    pub wires: Vec<Wire>,
    /// Declared initial speeds the start-up projection changed, one per group of
    /// coupled shafts.
    pub warnings: Vec<Warning>,
}

struct Element {
    /// The compiler's index of the block.
    block: usize,
    name: String,
    mechanics: Mechanics,
    ports: MechanicalPorts,
    /// Global index of its first flange.
    first_flange: usize,
}

/// Why a flange named in a connection cannot be used.
#[derive(Debug, Clone, PartialEq)]
pub enum FlangeLookup {
    /// The block declares no mechanics.
    NotMechanical,
    /// The block has flanges, but none of that name.
    NoSuchFlange {
        /// The names of the flanges it has.
        known: Vec<String>,
    },
}

/// Collects the mechanical blocks and flange connections of a model.
#[derive(Default)]
pub struct NetworkBuilder {
    elements: Vec<Element>,
    /// Index into `elements` of each block added, by the compiler's index.
    element_of_block: HashMap<usize, usize>,
    /// Union-find over global flange indices.
    parent: Vec<usize>,
}

impl NetworkBuilder {
    /// A builder without elements.
    pub fn new() -> Self {
        Self::default()
    }

    /// Whether no mechanical block was added: then the model has no network.
    pub fn is_empty(&self) -> bool {
        self.elements.is_empty()
    }

    /// Add a mechanical block, appending the internal network ports to its own `ports`.
    pub fn add_element(&mut self, block: usize, name: &str, mechanics: Mechanics, ports: &mut Ports) {
        let layout = MechanicalPorts::append(&mechanics, ports);
        let first_flange = self.parent.len();
        self.parent.extend(first_flange..first_flange + mechanics.flanges.len());
        for &(a, b) in &mechanics.same_shaft {
            if a < mechanics.flanges.len() && b < mechanics.flanges.len() {
                self.connect(first_flange + a, first_flange + b);
            }
        }
        self.element_of_block.insert(block, self.elements.len());
        self.elements.push(Element { block, name: name.to_string(), mechanics, ports: layout, first_flange });
    }

    /// Global index of flange `flange` of block `block` (the compiler's index, as given to
    /// [`NetworkBuilder::add_element`]).
    pub fn flange_index(&self, block: usize, flange: &str) -> Result<usize, FlangeLookup> {
        let e = &self.elements[*self.element_of_block.get(&block).ok_or(FlangeLookup::NotMechanical)?];
        match e.mechanics.flanges.iter().position(|f| f.name == flange) {
            Some(i) => Ok(e.first_flange + i),
            None => {
                Err(FlangeLookup::NoSuchFlange { known: e.mechanics.flanges.iter().map(|f| f.name.clone()).collect() })
            }
        }
    }

    /// The flanges `a` and `b` are on one shaft.
    pub fn connect(&mut self, a: usize, b: usize) {
        let (ra, rb) = (self.root(a), self.root(b));
        if ra != rb {
            // The smaller index stays the root, so shafts are numbered by first flange.
            self.parent[ra.max(rb)] = ra.min(rb);
        }
    }

    fn root(&mut self, mut i: usize) -> usize {
        while self.parent[i] != i {
            self.parent[i] = self.parent[self.parent[i]];
            i = self.parent[i];
        }
        i
    }

    /// The network block and the connections to make between it and the elements.
    pub fn build(mut self) -> Result<BuiltNetwork, NetworkError> {
        let n_flanges = self.parent.len();
        // Shafts numbered in order of their first flange.
        let mut shaft_of_root = vec![usize::MAX; n_flanges];
        let mut shaft_of_flange = vec![0; n_flanges];
        let mut shafts: Vec<Shaft> = Vec::new();
        for g in 0..n_flanges {
            let r = self.root(g);
            if shaft_of_root[r] == usize::MAX {
                shaft_of_root[r] = shafts.len();
                shafts.push(Shaft::default());
            }
            shaft_of_flange[g] = shaft_of_root[r];
        }
        let mut couplings = Vec::new();
        let mut wires = Vec::new();
        let coupling_inputs = n_flanges;
        let n = shafts.len();
        let m: usize = self.elements.iter().map(|e| e.mechanics.couplings.len()).sum();
        // Per shaft, the global flanges whose torques act on it.
        let mut torque_inputs: Vec<Vec<usize>> = vec![Vec::new(); n];
        for e in &self.elements {
            for (i, f) in e.mechanics.flanges.iter().enumerate() {
                let g = e.first_flange + i;
                let s = shaft_of_flange[g];
                let shaft = &mut shafts[s];
                shaft.flanges.push(format!("{}.{}", e.name, f.name));
                shaft.inertia_kg_m2 += f.inertia_kg_m2;
                torque_inputs[s].push(g);
                for (value, slot, what) in [
                    (f.initial_speed_rad_s, &mut shaft.initial_speed_rad_s, "speed"),
                    (f.initial_angle_rad, &mut shaft.initial_angle_rad, "angle"),
                ] {
                    if let Some(v) = value {
                        match slot {
                            Some(prev) if prev.value != v => {
                                return Err(NetworkError::ConflictingInitialValue {
                                    what,
                                    flange: format!("{}.{}", e.name, f.name),
                                    value: v,
                                    other_flange: prev.flange_label(),
                                    other_value: prev.value,
                                })
                            }
                            Some(_) => {}
                            None => {
                                *slot = Some(InitialValue { value: v, block: e.name.clone(), flange: f.name.clone() })
                            }
                        }
                    }
                }
                // Network outputs: angles, then speeds, then coupling torques.
                wires.push(Wire { from: (None, s), to: (Some(e.block), e.ports.angle_input(i)) });
                wires.push(Wire { from: (None, n + s), to: (Some(e.block), e.ports.angle_input(i) + 1) });
                wires.push(Wire { from: (Some(e.block), e.ports.torque_output(i)), to: (None, g) });
            }
            for (c, decl) in e.mechanics.couplings.iter().enumerate() {
                if decl.terms.is_empty() || decl.terms.iter().any(|t| t.flange >= e.mechanics.flanges.len()) {
                    return Err(NetworkError::BadCoupling { coupling: format!("{} {}", e.name, decl.name) });
                }
                let k = couplings.len();
                // On shafts: terms of flanges on one shaft add up.
                let mut terms: Vec<(usize, f64)> = Vec::new();
                let mut losses: Vec<f64> = Vec::new();
                for t in &decl.terms {
                    let shaft = shaft_of_flange[e.first_flange + t.flange];
                    match terms.iter().position(|(s, _)| *s == shaft) {
                        Some(i) => {
                            terms[i].1 += t.coefficient;
                            losses[i] += t.loss_coefficient;
                        }
                        None => {
                            terms.push((shaft, t.coefficient));
                            losses.push(t.loss_coefficient);
                        }
                    }
                }
                couplings.push(Coupling {
                    label: format!("{} {}", e.name, decl.name),
                    block: e.name.clone(),
                    name: decl.name.clone(),
                    kind: decl.kind,
                    terms,
                    losses,
                    grounds: decl.terms.len() == 1,
                    switchable: decl.switchable,
                });
                wires.push(Wire { from: (None, 2 * n + k), to: (Some(e.block), e.ports.torque_input(c)) });
                for j in 0..COUPLING_OUTPUTS {
                    wires.push(Wire {
                        from: (Some(e.block), e.ports.coupling_outputs(c) + j),
                        to: (None, coupling_inputs + COUPLING_OUTPUTS * k + j),
                    });
                }
            }
        }
        let engaged: Vec<bool> =
            self.elements.iter().flat_map(|e| e.mechanics.couplings.iter().map(|c| c.engaged_at_start)).collect();
        let mut net = RotationalNetwork {
            torque_input_shaft: shaft_of_flange,
            shafts,
            couplings,
            engaged: engaged.clone(),
            efficiency: vec![1.0; m],
            active: vec![false; m],
            rhs_layout: RhsLayout::new(&torque_inputs, (0..m).map(|k| n_flanges + COUPLING_OUTPUTS * k + 2).collect()),
            solve_path: SolvePath::Sparse,
            reuse_last_solve: true,
            solver: RefCell::new(ModeSolver::default()),
            initial_speeds: Vec::new(),
            applied: engaged.clone(),
            trains: Vec::new(),
            train_states: Vec::new(),
        };
        net.trains = net.gear_trains();
        net.train_states = net.train_states();
        net.check_tie_up()?;
        net.factor()?;
        let declared: Vec<Option<f64>> =
            net.shafts.iter().map(|s| s.initial_speed_rad_s.as_ref().map(|v| v.value)).collect();
        let mut w0: Vec<f64> = declared.iter().map(|d| d.unwrap_or(0.0)).collect();
        // The declared speeds stand where the engaged couplings allow them; a shaft no
        // block gives a speed takes the one they imply (it weighs next to nothing), so
        // declaring the input and output speeds of a locked gear train is enough.
        let declared_weight = |i: usize| {
            let inertia = net.shafts[i].inertia_kg_m2;
            if declared[i].is_some() {
                inertia
            } else {
                inertia * UNDECLARED_SPEED_WEIGHT
            }
        };
        net.project_weighted(&mut w0, &[], &declared_weight)?;
        let mut warnings = net.changed_initial_speeds(&declared, &w0);
        warnings.extend((0..net.trains.len()).filter_map(|i| net.train_warning(i)));
        net.initial_speeds = w0;
        Ok(BuiltNetwork { network: net, wires, warnings })
    }
}

/// An initial value (speed or angle) a block sets on a shaft.
#[derive(Debug, Clone)]
struct InitialValue {
    value: f64,
    block: String,
    flange: String,
}

impl InitialValue {
    fn flange_label(&self) -> String {
        format!("{}.{}", self.block, self.flange)
    }
}

/// Union-find over shafts, for groups of shafts joined by couplings.
struct ShaftGroups(Vec<usize>);

impl ShaftGroups {
    fn new(n: usize) -> Self {
        ShaftGroups((0..n).collect())
    }

    fn root(&mut self, mut i: usize) -> usize {
        while self.0[i] != i {
            self.0[i] = self.0[self.0[i]];
            i = self.0[i];
        }
        i
    }

    fn join(&mut self, a: usize, b: usize) {
        let (ra, rb) = (self.root(a), self.root(b));
        self.0[ra.max(rb)] = ra.min(rb);
    }

    /// Every shaft of a coupling's row into one group.
    fn join_row(&mut self, terms: &[(usize, f64)]) {
        for &(s, _) in terms.iter().skip(1) {
            self.join(terms[0].0, s);
        }
    }
}

/// A speed for messages: six significant digits, and 0 below the size of a change that
/// is reported (projection round-off).
fn speed_text(rad_s: f64) -> String {
    if rad_s.abs() < INITIAL_SPEED_CHANGE_ABS_RAD_S {
        return "0 rad/s".into();
    }
    let decimals = (5 - rad_s.abs().log10().floor() as i32).max(0) as usize;
    let digits = format!("{rad_s:.decimals$}");
    let digits = if digits.contains('.') { digits.trim_end_matches('0').trim_end_matches('.') } else { &digits };
    format!("{digits} rad/s")
}

#[derive(Debug, Clone, Default)]
struct Shaft {
    /// `block.flange` of every flange on it.
    flanges: Vec<String>,
    inertia_kg_m2: f64,
    initial_speed_rad_s: Option<InitialValue>,
    initial_angle_rad: Option<InitialValue>,
}

impl Shaft {
    fn label(&self) -> String {
        self.flanges.join(" = ")
    }
}

#[derive(Debug, Clone)]
struct Coupling {
    /// `block name`, for the event log and `blocksim check`.
    label: String,
    block: String,
    /// Within its block ("mesh", "lock-up").
    name: String,
    kind: CouplingKind,
    /// Its row over the shafts, `(shaft, coefficient)`, one term per shaft.
    terms: Vec<(usize, f64)>,
    /// Each term's loss coefficient: the force row is `c + (f - 1) loss` at efficiency
    /// factor `f` (`CouplingTerm::loss_coefficient`).
    losses: Vec<f64>,
    /// Its block's row has one flange: it holds that flange by design (a ground, a
    /// prescribed speed). A row over several flanges that holds a shaft still (both
    /// flanges of a gear on one shaft) does not.
    grounds: bool,
    switchable: bool,
}

impl Coupling {
    /// Whether it relates flanges (not a ground or a prescribed acceleration).
    fn joins_shafts(&self) -> bool {
        !self.grounds
    }

    /// `w_a = ratio * w_b` as `(a, b, ratio)` when the row is a two-term one with a leading 1.
    fn two_flange(&self) -> Option<(usize, usize, f64)> {
        match self.terms[..] {
            [(a, 1.0), (b, cb)] => Some((a, b, -cb)),
            _ => None,
        }
    }

    /// The row for messages: `ratio 2`, or `w0 + 2 w1 - 3 w2 = 0` over shafts by number.
    fn constraint_text(&self) -> String {
        if let Some((_, _, ratio)) = self.two_flange() {
            return format!("ratio {ratio}");
        }
        let mut text = String::new();
        for (i, &(shaft, c)) in self.terms.iter().enumerate() {
            text.push_str(match (i, c < 0.0) {
                (0, true) => "-",
                (0, false) => "",
                (_, true) => " - ",
                (_, false) => " + ",
            });
            if c.abs() != 1.0 {
                text.push_str(&format!("{} ", c.abs()));
            }
            text.push_str(&format!("w{shaft}"));
        }
        text.push_str(" = 0");
        text
    }
}

/// The rotational network as one block of the signal graph (see the module docs of
/// [`crate::mechanics`]). States: every shaft's angle, then every shaft's speed.
#[derive(Clone)]
pub struct RotationalNetwork {
    shafts: Vec<Shaft>,
    couplings: Vec<Coupling>,
    /// Shaft of each global flange (= torque input).
    torque_input_shaft: Vec<usize>,
    /// The mode the factorisation is for: engaged couplings and efficiency factors.
    engaged: Vec<bool>,
    efficiency: Vec<f64>,
    /// Engaged and independent of the other engaged ones.
    active: Vec<bool>,
    /// Where the right-hand side of `[J F'; G 0] [dw; lambda] = [tau; b]` comes from
    /// among the inputs.
    rhs_layout: RhsLayout,
    /// How the mode's equations are factored, and whether an evaluation at the inputs of
    /// the last one takes its solution ([`RotationalNetwork::set_solve`]).
    solve_path: SolvePath,
    reuse_last_solve: bool,
    /// The factors of `[J F'; G 0]` in this mode, over shafts then couplings, and the
    /// last solution: evaluations (`&self`) update it.
    solver: RefCell<ModeSolver>,
    initial_speeds: Vec<f64>,
    /// Released couplings still passing torque ([`super::CouplingState::applied`]).
    applied: Vec<bool>,
    /// The gear trains among the shafts, and the state each was last reported in.
    trains: Vec<GearTrain>,
    train_states: Vec<TrainState>,
}

/// A gear train: the shafts gear sets (rows over three or more shafts: planetary sets)
/// and the shift elements between them join, with every coupling on those shafts. Its
/// shift elements (the switchable couplings: clutches, brakes) decide its degrees of
/// freedom: one in a gear, none when they hold it at rest, more when they leave a member
/// free.
#[derive(Debug, Clone)]
struct GearTrain {
    shafts: usize,
    /// Every coupling whose terms all lie on the train's shafts.
    couplings: Vec<usize>,
    /// The switchable ones among them.
    elements: Vec<usize>,
    /// The blocks of its gear sets, for messages.
    sets: Vec<String>,
}

/// What a gear train's shift elements make of it.
#[derive(Debug, Clone, Copy, PartialEq)]
enum TrainState {
    /// No element closed: a neutral.
    Neutral,
    /// At most one degree of freedom with the closed elements (locked, or slipping under
    /// load) and at least one with the locked ones: a gear, or a shift between two.
    InGear,
    /// More than one with the closed elements: a member turns freely.
    Free { degrees_of_freedom: usize },
    /// None with the locked elements: held at rest (over-constrained).
    HeldAtRest,
}

impl RotationalNetwork {
    fn size(&self) -> usize {
        self.shafts.len() + self.couplings.len()
    }

    /// Mark the engaged couplings that are independent of those before them.
    fn find_active(&mut self) {
        self.active = self.independent(&self.engaged);
    }

    /// Which of the `engaged` couplings are independent of those before them (their
    /// kinematic rows, in order).
    fn independent(&self, engaged: &[bool]) -> Vec<bool> {
        let mut echelon = self.echelon();
        (0..self.couplings.len()).map(|k| engaged[k] && echelon.add(&self.couplings[k].terms)).collect()
    }

    /// An empty basis of kinematic rows over the shafts.
    fn echelon(&self) -> RowEchelon {
        RowEchelon::new(self.shafts.len(), REDUNDANT_ROW_TOLERANCE)
    }

    /// Rank of the kinematic rows of `couplings`, found in `echelon` (emptied first).
    fn rank(&self, couplings: impl Iterator<Item = usize>, echelon: &mut RowEchelon) -> usize {
        echelon.clear();
        for k in couplings {
            echelon.add(&self.couplings[k].terms);
        }
        echelon.rank()
    }

    /// A tie-up among the engaged couplings: two-flange velocity couplings (gears, locked
    /// clutches, engaged dogs) that on their own hold some shaft at standstill. Only a
    /// ground may do that; a loop of couplings does it when the ratios around it do not
    /// multiply to 1 (gears of ratios 2 and 3 between the same two shafts, a locked clutch
    /// parallel to a gear). A redundant loop (two equal gears in parallel) is consistent:
    /// it leaves the motion free and is no tie-up.
    fn check_tie_up(&self) -> Result<(), NetworkError> {
        let between_shafts = |k: usize| {
            self.engaged[k] && self.couplings[k].kind == CouplingKind::Velocity && self.couplings[k].joins_shafts()
        };
        let rows: Vec<usize> = (0..self.couplings.len()).filter(|&k| between_shafts(k)).collect();
        let still = self.held_still(&rows);
        if !still.iter().any(|s| *s) {
            return Ok(());
        }
        let on_still: Vec<usize> = (0..self.couplings.len())
            .filter(|&k| between_shafts(k) && self.couplings[k].terms.iter().all(|(s, _)| still[*s]))
            .collect();
        // Name the couplings that close a loop, not those hanging off it (a gear from a
        // tied-up shaft to one more shaft is held still too, but it is not the cause).
        let in_loop = |k: usize| {
            let mut groups = ShaftGroups::new(self.shafts.len());
            for &j in on_still.iter().filter(|&&j| j != k) {
                groups.join_row(&self.couplings[j].terms);
            }
            let c = &self.couplings[k];
            let first = groups.root(c.terms[0].0);
            c.terms.iter().all(|(s, _)| groups.root(*s) == first)
        };
        let mut tied: Vec<usize> = on_still.iter().copied().filter(|&k| in_loop(k)).collect();
        if tied.is_empty() {
            tied = on_still;
        }
        let mut shafts: Vec<usize> =
            tied.iter().flat_map(|&k| self.couplings[k].terms.iter().map(|(s, _)| *s)).collect();
        shafts.sort_unstable();
        shafts.dedup();
        Err(NetworkError::TieUp {
            couplings: tied
                .iter()
                .map(|&k| TiedCoupling {
                    block: self.couplings[k].block.clone(),
                    coupling: self.couplings[k].name.clone(),
                    constraint: self.couplings[k].constraint_text(),
                })
                .collect(),
            shafts: shafts.iter().map(|&i| self.shafts[i].label()).collect(),
        })
    }

    /// The shafts the kinematic rows of the couplings `rows` alone hold at standstill: those
    /// whose unit vector the rows span.
    ///
    /// Shafts that rows join as a tree (no loop, every row over at least two of them) have
    /// none: give any one of them speed 1 and solve each row, from that shaft outwards,
    /// for one of the shafts it adds. Elsewhere a null vector of the rows with generic
    /// values on their free columns is zero on every shaft held still, and almost surely
    /// nowhere else; the shafts where it is zero to round-off are checked one by one.
    fn held_still(&self, rows: &[usize]) -> Vec<bool> {
        let n = self.shafts.len();
        // The terms a row cannot do without: the others are round-off in its elimination.
        let significant = |k: usize| -> Vec<usize> {
            let terms = &self.couplings[k].terms;
            let scale = terms.iter().fold(0.0f64, |a, t| a.max(t.1.abs()));
            let tolerance = REDUNDANT_ROW_TOLERANCE * scale.max(1.0);
            terms.iter().filter(|t| t.1.abs() > tolerance).map(|t| t.0).collect()
        };
        let rows: Vec<(usize, Vec<usize>)> =
            rows.iter().map(|&k| (k, significant(k))).filter(|(_, shafts)| !shafts.is_empty()).collect();
        let mut groups = ShaftGroups::new(n);
        for (_, shafts) in &rows {
            for &s in &shafts[1..] {
                groups.join(shafts[0], s);
            }
        }
        // Per group of shafts (by root): its shafts, rows and row terms (the edges of the
        // graph of shafts and rows, a tree when there is one fewer than nodes), and
        // whether a row holds a shaft alone.
        let (mut on_row, mut shafts_of, mut rows_of, mut terms_of) =
            (vec![false; n], vec![0usize; n], vec![0usize; n], vec![0usize; n]);
        let mut single = vec![false; n];
        for (_, shafts) in &rows {
            let root = groups.root(shafts[0]);
            rows_of[root] += 1;
            terms_of[root] += shafts.len();
            single[root] |= shafts.len() == 1;
            for &s in shafts {
                if !on_row[s] {
                    on_row[s] = true;
                    shafts_of[root] += 1;
                }
            }
        }
        let roots: Vec<usize> = (0..n).map(|s| groups.root(s)).collect();
        let looped: Vec<bool> =
            (0..n).map(|r| rows_of[r] > 0 && (single[r] || terms_of[r] + 1 != shafts_of[r] + rows_of[r])).collect();
        let mut still = vec![false; n];
        if !looped.iter().any(|l| *l) {
            return still;
        }
        let mut echelon = self.echelon();
        for (k, shafts) in &rows {
            if looped[roots[shafts[0]]] {
                echelon.add(&self.couplings[*k].terms);
            }
        }
        let x = echelon.null_vector(|c| 1.0 + (c as f64 * GENERIC_STEP).fract());
        for i in (0..n).filter(|&i| on_row[i] && looped[roots[i]]) {
            let (value, bound) = x[i];
            // NaN (an overflow along a long train of ratios) is checked as well.
            let maybe_zero = value.is_nan() || value.abs() <= NULL_VECTOR_ROUND_OFF * bound || bound.is_nan();
            still[i] = maybe_zero && echelon.spans(&[(i, 1.0)]);
        }
        still
    }

    /// The gear trains: shafts joined by gear-set rows and by the shift elements between
    /// such shafts (a clutch from a set to the engine does not make the engine part of
    /// it), and the trains with shift elements only.
    fn gear_trains(&self) -> Vec<GearTrain> {
        let n = self.shafts.len();
        let velocity = |c: &Coupling| c.kind == CouplingKind::Velocity;
        let is_set = |c: &Coupling| velocity(c) && !c.switchable && c.terms.len() >= 3;
        // The sets' shafts, and the housing: a shaft held by a permanent ground (a
        // brake may be a clutch to a `fixed` block).
        let mut in_set = vec![false; n];
        for c in &self.couplings {
            if is_set(c) || (velocity(c) && !c.switchable && c.grounds) {
                c.terms.iter().for_each(|(s, _)| in_set[*s] = true);
            }
        }
        let mut groups = ShaftGroups::new(n);
        for c in &self.couplings {
            let between_sets = c.switchable && c.joins_shafts() && c.terms.iter().all(|(s, _)| in_set[*s]);
            if velocity(c) && (is_set(c) || between_sets) {
                groups.join_row(&c.terms);
            }
        }
        let roots: Vec<usize> = (0..n).map(|s| groups.root(s)).collect();
        // One train per group with a set's shaft, in order of the group's first shaft.
        let mut train_of_root = vec![None; n];
        let mut trains = Vec::new();
        for root in (0..n).filter(|&s| in_set[s] && roots[s] == s) {
            train_of_root[root] = Some(trains.len());
            trains.push(GearTrain { shafts: 0, couplings: Vec::new(), elements: Vec::new(), sets: Vec::new() });
        }
        for &root in &roots {
            if let Some(t) = train_of_root[root] {
                trains[t].shafts += 1;
            }
        }
        for (k, c) in self.couplings.iter().enumerate() {
            let root = roots[c.terms[0].0];
            let Some(t) = train_of_root[root] else { continue };
            if velocity(c) && c.terms.iter().all(|(s, _)| roots[*s] == root) {
                let train = &mut trains[t];
                train.couplings.push(k);
                if c.switchable {
                    train.elements.push(k);
                }
                if is_set(c) {
                    train.sets.push(c.block.clone());
                }
            }
        }
        trains.retain_mut(|t| {
            t.sets.dedup();
            !t.elements.is_empty()
        });
        trains
    }

    /// The train's degrees of freedom with those of its couplings `holds` picks.
    fn train_freedom(&self, train: &GearTrain, holds: &dyn Fn(usize) -> bool, echelon: &mut RowEchelon) -> usize {
        train.shafts - self.rank(train.couplings.iter().copied().filter(|&k| holds(k)), echelon)
    }

    /// The train's state; `echelon` is work space over the shafts.
    fn train_state(&self, train: &GearTrain, echelon: &mut RowEchelon) -> TrainState {
        let closed = |k: usize| self.engaged[k] || self.applied[k];
        if self.train_freedom(train, &|k| self.engaged[k], echelon) == 0 {
            TrainState::HeldAtRest
        } else if !train.elements.iter().any(|&k| closed(k)) {
            TrainState::Neutral
        } else {
            match self.train_freedom(train, &closed, echelon) {
                dof if dof > 1 => TrainState::Free { degrees_of_freedom: dof },
                _ => TrainState::InGear,
            }
        }
    }

    /// Every train's state.
    fn train_states(&self) -> Vec<TrainState> {
        let mut echelon = self.echelon();
        self.trains.iter().map(|t| self.train_state(t, &mut echelon)).collect()
    }

    /// What is wrong with train `i` in its last state, if anything.
    fn train_problem(&self, i: usize) -> Option<String> {
        let train = &self.trains[i];
        let names = |pick: &dyn Fn(usize) -> bool| -> Vec<String> {
            train.elements.iter().filter(|&&k| pick(k)).map(|&k| self.couplings[k].block.clone()).collect()
        };
        let sets = quoted(&train.sets);
        match self.train_states[i] {
            TrainState::Free { degrees_of_freedom } => {
                let closed = names(&|k| self.engaged[k] || self.applied[k]);
                let open = names(&|k| !(self.engaged[k] || self.applied[k]));
                Some(format!(
                    "gear train {sets}: with {} closed and {} open it has {degrees_of_freedom} degrees of \
                     freedom: a member turns freely (a gear has one)",
                    quoted(&closed),
                    quoted(&open)
                ))
            }
            TrainState::HeldAtRest => Some(format!(
                "gear train {sets}: {} locked hold it at rest (over-constrained: no degree of freedom)",
                quoted(&names(&|k| self.engaged[k]))
            )),
            TrainState::Neutral | TrainState::InGear => None,
        }
    }

    fn train_warning(&self, i: usize) -> Option<Warning> {
        let message = self.train_problem(i)?;
        let train = &self.trains[i];
        let (named, help): (&dyn Fn(usize) -> bool, &str) = match self.train_states[i] {
            TrainState::HeldAtRest => (&|k| self.engaged[k], "release one of them (check the shift-element table)"),
            _ => (
                &|k| self.engaged[k] || self.applied[k],
                "close another element (check the shift-element table), or open all of them for a neutral",
            ),
        };
        let mut subjects = train.sets.clone();
        subjects.extend(train.elements.iter().filter(|&&k| named(k)).map(|&k| self.couplings[k].block.clone()));
        Some(Warning::new(subjects, message).with_help(help))
    }

    /// Bring the trains' states up to date; the problems that are new.
    fn update_trains(&mut self) -> Vec<String> {
        let mut problems = Vec::new();
        for (i, state) in self.train_states().into_iter().enumerate() {
            if state != self.train_states[i] {
                self.train_states[i] = state;
                problems.extend(self.train_problem(i));
            }
        }
        problems
    }

    /// One warning per group of coupled shafts in which the start-up projection changed a
    /// declared initial speed (`declared`, per shaft) to `projected`. A shaft no block
    /// sets a speed on simply follows, and is not reported.
    fn changed_initial_speeds(&self, declared: &[Option<f64>], projected: &[f64]) -> Vec<Warning> {
        let changed: Vec<bool> = declared
            .iter()
            .zip(projected)
            .map(|(d, p)| {
                d.is_some_and(|d| (p - d).abs() > INITIAL_SPEED_CHANGE_REL * d.abs() + INITIAL_SPEED_CHANGE_ABS_RAD_S)
            })
            .collect();
        if !changed.iter().any(|c| *c) {
            return Vec::new();
        }
        let n = self.shafts.len();
        let projecting = |k: usize| self.engaged[k] && self.couplings[k].kind == CouplingKind::Velocity;
        let mut groups = ShaftGroups::new(n);
        for (_, c) in self.couplings.iter().enumerate().filter(|(k, _)| projecting(*k)) {
            groups.join_row(&c.terms);
        }
        // Each group's shafts and couplings, by its root.
        let mut members: Vec<Vec<usize>> = vec![Vec::new(); n];
        for i in 0..n {
            members[groups.root(i)].push(i);
        }
        let mut group_couplings: Vec<Vec<usize>> = vec![Vec::new(); n];
        for k in (0..self.couplings.len()).filter(|&k| projecting(k)) {
            group_couplings[groups.root(self.couplings[k].terms[0].0)].push(k);
        }
        let mut warnings = Vec::new();
        for root in 0..n {
            let moved: Vec<usize> = members[root].iter().copied().filter(|&i| changed[i]).collect();
            if moved.is_empty() {
                continue;
            }
            let couplings: Vec<&Coupling> = group_couplings[root].iter().map(|&k| &self.couplings[k]).collect();
            let setters: Vec<&InitialValue> =
                moved.iter().filter_map(|&i| self.shafts[i].initial_speed_rad_s.as_ref()).collect();
            // The setters' blocks, then those of the couplings not named yet.
            let mut subjects: Vec<String> = setters.iter().map(|v| v.block.clone()).collect();
            let mut named: HashSet<&str> = setters.iter().map(|v| v.block.as_str()).collect();
            for c in &couplings {
                if named.insert(&c.block) {
                    subjects.push(c.block.clone());
                }
            }
            let speeds: Vec<String> = moved
                .iter()
                .zip(&setters)
                .map(|(&i, v)| format!("`{}` {} -> {}", v.block, speed_text(v.value), speed_text(projected[i])))
                .collect();
            let named: Vec<String> = couplings.iter().map(|c| format!("`{}` ({})", c.block, c.name)).collect();
            let message = format!(
                "declared initial speed{} changed at the start: {}; the engaged couplings {} do not allow the \
                 declared speeds, so the start projects them onto the couplings with angular momentum conserved",
                if moved.len() == 1 { "" } else { "s" },
                speeds.join(", "),
                named.join(", ")
            );
            let grounds: Vec<String> =
                couplings.iter().filter(|c| !c.joins_shafts()).map(|c| format!("`{}`", c.block)).collect();
            let help = if grounds.is_empty() {
                "declare speeds the couplings allow (w_a = ratio * w_b across a gear or a clutch), or only one of \
                 them and let the others follow"
                    .to_string()
            } else {
                format!(
                    "{} hold{} {} at rest: drop the initial speed, or the ground",
                    grounds.join(", "),
                    if grounds.len() == 1 { "s" } else { "" },
                    if moved.len() == 1 { "its shaft" } else { "their shafts" }
                )
            };
            warnings.push(Warning::new(subjects, message).with_help(help));
        }
        warnings
    }

    /// Degrees of freedom with the given couplings engaged.
    fn degrees_of_freedom(&self, engaged: &[bool]) -> usize {
        self.shafts.len() - self.independent(engaged).iter().filter(|a| **a).count()
    }

    /// `[J F'; G 0]` with `F` the force rows (efficiency on flange b) or, for
    /// `kinematic`, the kinematic rows (a symmetric matrix, for projections); `weight`
    /// gives the diagonal (the inertias, but for the start's projection). A coupling
    /// `include` leaves out has the row and column of the identity: its torque is 0.
    fn kkt(&self, kinematic: bool, include: &dyn Fn(usize) -> bool, weight: &dyn Fn(usize) -> f64) -> Triplets {
        let n = self.shafts.len();
        let mut k = Triplets::new(self.size());
        for i in 0..n {
            k.add(i, i, weight(i));
        }
        for (j, c) in self.couplings.iter().enumerate() {
            let row = n + j;
            if !include(j) {
                k.add(row, row, 1.0);
                continue;
            }
            let eff = if kinematic { 1.0 } else { self.efficiency[j] };
            for (&(shaft, coefficient), &loss) in c.terms.iter().zip(&c.losses) {
                k.add(row, shaft, coefficient);
                k.add(shaft, row, coefficient + (eff - 1.0) * loss);
            }
        }
        k
    }

    /// Factor the current mode.
    fn factor(&mut self) -> Result<(), NetworkError> {
        self.find_active();
        let k = self.kkt(false, &|j| self.active[j], &|i| self.shafts[i].inertia_kg_m2);
        let solver = ModeSolver::factor(&k, self.shafts.len(), &self.active, self.solve_path, self.reuse_last_solve)
            .map_err(|failure| self.factor_error(failure))?;
        *self.solver.get_mut() = solver;
        Ok(())
    }

    fn factor_error(&self, failure: LuFailure) -> NetworkError {
        match failure {
            LuFailure::Singular => self.singular_error(),
            LuFailure::OutOfMemory => {
                NetworkError::OutOfMemory { shafts: self.shafts.len(), couplings: self.couplings.len() }
            }
        }
    }

    fn singular_error(&self) -> NetworkError {
        let mut held = vec![false; self.shafts.len()];
        for (_, c) in self.couplings.iter().enumerate().filter(|(k, _)| self.active[*k]) {
            c.terms.iter().for_each(|(s, _)| held[*s] = true);
        }
        let massless: Vec<String> = self
            .shafts
            .iter()
            .enumerate()
            .filter(|(i, s)| s.inertia_kg_m2 == 0.0 && !held[*i])
            .map(|(_, s)| s.label())
            .collect();
        if massless.is_empty() {
            NetworkError::Singular
        } else {
            NetworkError::MasslessShaft { shafts: massless }
        }
    }

    /// Project shaft speeds `w` onto the active velocity couplings with angular momentum
    /// conserved, if any of them is not in `already` (active before). Returns the largest
    /// speed change.
    fn project(&self, w: &mut [f64], already: &[bool]) -> Result<f64, NetworkError> {
        self.project_weighted(w, already, &|i| self.shafts[i].inertia_kg_m2)
    }

    /// As [`RotationalNetwork::project`], conserving `sum weight_i w_i` instead (the
    /// closest speeds on the couplings in that weighted norm).
    fn project_weighted(
        &self,
        w: &mut [f64],
        already: &[bool],
        weight: &dyn Fn(usize) -> f64,
    ) -> Result<f64, NetworkError> {
        let n = self.shafts.len();
        let velocity = |j: usize| self.active[j] && self.couplings[j].kind == CouplingKind::Velocity;
        if !(0..self.couplings.len()).any(|j| velocity(j) && !already.get(j).copied().unwrap_or(false)) {
            return Ok(0.0);
        }
        let lu = SparseLu::factor(&self.kkt(true, &velocity, weight)).map_err(|failure| self.factor_error(failure))?;
        let momentum: Vec<f64> = (0..n).map(|i| weight(i) * w[i]).collect();
        let mut work = vec![0.0; self.size()];
        let mut change = 0.0f64;
        lu.solve(
            |i| momentum.get(i).copied().unwrap_or(0.0),
            &mut work,
            |i, projected| {
                if i < n {
                    change = change.max((projected - w[i]).abs());
                    w[i] = projected;
                }
            },
        );
        Ok(change)
    }

    /// Accelerations (into `dw`) and coupling torques (into `lambda`) at inputs `u`: one
    /// solve with the mode's factors, or the last one's solution when `u` gives the same
    /// right-hand side (the stage-1 outputs and the derivatives at one point).
    fn solve(&self, u: &[f64], dw: Option<&mut [f64]>, lambda: Option<&mut [f64]>) {
        let n = self.shafts.len();
        let mut solver = self.solver.borrow_mut();
        let x = solver.solve(&self.rhs_layout, u, &self.active);
        if let Some(dw) = dw {
            dw.copy_from_slice(&x[..n]);
        }
        if let Some(lambda) = lambda {
            lambda.copy_from_slice(&x[n..]);
        }
    }

    /// Solve every mode's equations by `path` from now on, and let an evaluation at the
    /// inputs of the last one take its solution if `reuse_last` (the default: the sparse
    /// LU, reusing; reuse or not gives the same bits, the dense path other round-off, see
    /// [`SolvePath`]). For benchmarks and for tests comparing the paths.
    pub fn set_solve(&mut self, path: SolvePath, reuse_last: bool) -> Result<(), NetworkError> {
        self.solve_path = path;
        self.reuse_last_solve = reuse_last;
        self.factor()
    }

    /// Shafts, couplings and degrees of freedom, for `blocksim check`.
    pub fn summary(&self) -> String {
        let mut s = String::new();
        for (i, shaft) in self.shafts.iter().enumerate() {
            s.push_str(&format!("  shaft {i}: {} (J = {} kg m^2)\n", shaft.label(), shaft.inertia_kg_m2));
        }
        for (k, c) in self.couplings.iter().enumerate() {
            let between = match (c.two_flange(), &c.terms[..]) {
                (Some((a, b, 1.0)), _) => format!("shaft {a} = shaft {b}"),
                (Some((a, b, ratio)), _) => format!("shaft {a} = {ratio} * shaft {b}"),
                (None, [(a, _)]) if c.kind == CouplingKind::Velocity => format!("shaft {a} fixed"),
                (None, [(a, _)]) => format!("shaft {a} speed prescribed"),
                (None, _) => format!("{} (w_i: speed of shaft i)", c.constraint_text()),
            };
            let state = if self.active[k] {
                "engaged"
            } else if self.engaged[k] {
                "redundant"
            } else {
                "open"
            };
            s.push_str(&format!("  coupling {}: {between}, {state} at start\n", c.label));
        }
        let dof = self.shafts.len() - self.active.iter().filter(|a| **a).count();
        s.push_str(&format!("  degrees of freedom at start: {dof}\n"));
        let switchable: Vec<usize> = (0..self.couplings.len()).filter(|&k| self.couplings[k].switchable).collect();
        if !switchable.is_empty() && switchable.len() <= MAX_LISTED_SWITCHABLE {
            s.push_str("  degrees of freedom by switchable coupling (x engaged, . open):\n");
            for mask in 0..1usize << switchable.len() {
                // The others keep their start state (an ideal gear's stuck row never engages).
                let mut engaged: Vec<bool> = (0..self.couplings.len()).map(|k| self.engaged[k]).collect();
                let mut pattern = String::new();
                for (bit, &k) in switchable.iter().enumerate() {
                    engaged[k] = mask >> bit & 1 == 1;
                    pattern.push(if engaged[k] { 'x' } else { '.' });
                }
                s.push_str(&format!("    {pattern}  {}\n", self.degrees_of_freedom(&engaged)));
            }
            let names: Vec<&str> = switchable.iter().map(|&k| self.couplings[k].label.as_str()).collect();
            s.push_str(&format!("    (columns: {})\n", names.join(", ")));
        }
        s
    }
}

impl RotationalNetwork {
    /// Its shafts and coupling rows, for linear analysis
    /// ([`crate::compile::NetworkLayout`]): fixed at compile time, kept by the system.
    pub(crate) fn layout(&self) -> crate::compile::NetworkLayout {
        use crate::compile::{ConstraintRow, NetworkLayout, RowTerm, ShaftLayout};
        NetworkLayout {
            shafts: self
                .shafts
                .iter()
                .map(|s| ShaftLayout { label: s.label(), inertia_kg_m2: s.inertia_kg_m2 })
                .collect(),
            couplings: self
                .couplings
                .iter()
                .map(|c| ConstraintRow {
                    label: c.label.clone(),
                    kind: c.kind,
                    terms: c.terms.iter().map(|&(shaft, coefficient)| RowTerm { shaft, coefficient }).collect(),
                })
                .collect(),
            n_flanges: self.torque_input_shaft.len(),
        }
    }
}

impl RotationalNetwork {
    /// What a shaft's acceleration and a coupling's torque read when the couplings for
    /// which `joins` is true join shafts: the torques on the shafts of its group and the
    /// states of the joining couplings on them; a coupling that joins nothing, nothing.
    fn dependencies_joined_by(&self, joins: impl Fn(usize) -> bool) -> crate::block::Dependencies {
        let n = self.shafts.len();
        let group = self.coupled_groups(&joins);
        let n_torques = self.torque_input_shaft.len();
        // Per group: the torque inputs on its shafts and the state inputs of its couplings.
        let mut group_inputs: Vec<Vec<usize>> = vec![Vec::new(); n];
        for (k, &shaft) in self.torque_input_shaft.iter().enumerate() {
            group_inputs[group[shaft]].push(k);
        }
        for (c, coupling) in self.couplings.iter().enumerate().filter(|&(c, _)| joins(c)) {
            if let Some(&(shaft, _)) = coupling.terms.first() {
                let first = n_torques + COUPLING_STATE_SLOTS.len() * c;
                group_inputs[group[shaft]].extend(first..first + COUPLING_STATE_SLOTS.len());
            }
        }
        // reads[k] is state k alone; then one list per group, and one empty one.
        let mut reads: Vec<Reads> = (0..2 * n).map(|k| Reads { states: vec![k], inputs: Vec::new() }).collect();
        let mut group_reads = vec![usize::MAX; n];
        for shaft in 0..n {
            let root = group[shaft];
            if group_reads[root] == usize::MAX {
                group_reads[root] = reads.len();
                reads.push(Reads { states: Vec::new(), inputs: std::mem::take(&mut group_inputs[root]) });
            }
        }
        let nothing = reads.len();
        reads.push(Reads::default());
        let mut outputs: Vec<usize> = (0..2 * n).collect();
        outputs.extend(self.couplings.iter().enumerate().map(|(c, coupling)| match coupling.terms.first() {
            Some(&(s, _)) if joins(c) => group_reads[group[s]],
            _ => nothing,
        }));
        let mut derivatives: Vec<usize> = (n..2 * n).collect();
        derivatives.extend((0..n).map(|shaft| group_reads[group[shaft]]));
        crate::block::Dependencies { reads, outputs, derivatives }
    }

    /// Per shaft, the lowest-numbered shaft of the group the couplings for which `joins`
    /// is true join it to: the shafts whose accelerations one solve couples.
    fn coupled_groups(&self, joins: impl Fn(usize) -> bool) -> Vec<usize> {
        let mut parent: Vec<usize> = (0..self.shafts.len()).collect();
        fn root(parent: &mut [usize], mut i: usize) -> usize {
            while parent[i] != i {
                parent[i] = parent[parent[i]];
                i = parent[i];
            }
            i
        }
        for (k, coupling) in self.couplings.iter().enumerate() {
            if !joins(k) {
                continue;
            }
            let mut shafts = coupling.terms.iter().map(|&(shaft, _)| shaft);
            let Some(first) = shafts.next() else { continue };
            for other in shafts {
                let (a, b) = (root(&mut parent, first), root(&mut parent, other));
                parent[a.max(b)] = a.min(b);
            }
        }
        (0..parent.len()).map(|i| root(&mut parent, i)).collect()
    }

    /// Its ports, all internal: shaft angles, speeds and coupling torques out, flange
    /// torques and coupling states in.
    pub fn network_ports(&self) -> Ports {
        let mut p = Ports::default();
        for s in &self.shafts {
            p.outputs.push(Port::output(format!("@phi[{}]", s.label())).with_dim(Some(Dim::ANGLE)).internal());
        }
        for s in &self.shafts {
            p.outputs.push(Port::output(format!("@w[{}]", s.label())).with_dim(Some(Dim::ANGULAR_SPEED)).internal());
        }
        for c in &self.couplings {
            p.outputs
                .push(Port::output(format!("@torque[{}]", c.label)).with_dim(Some(Dim::TORQUE)).at_stage(1).internal());
        }
        for _ in 0..self.torque_input_shaft.len() {
            p.inputs.push(Port::input("@tau", true).at_stage(1).internal());
        }
        for c in &self.couplings {
            for what in COUPLING_STATE_SLOTS {
                p.inputs.push(Port::input(format!("@{}.{what}", c.label), true).at_stage(1).internal());
            }
        }
        p
    }
}

impl Block for RotationalNetwork {
    fn ports(&self, _spec: &crate::block::BlockSpec) -> Ports {
        self.network_ports()
    }

    /// A shaft's angle and speed are its states; its acceleration, and a coupling's
    /// torque, read the torques on the shafts its couplings may join it to (any coupling,
    /// engaged or not: this holds in every mode) and those couplings' states. A chain of
    /// inertias and shafts so has a banded Jacobian, a rigid gear train a dense block.
    fn dependencies(&self) -> Option<crate::block::Dependencies> {
        Some(self.dependencies_joined_by(|_| true))
    }

    /// As [`Block::dependencies`], with only the couplings active now joining shafts: in a
    /// mode the solve couples the accelerations of each group they join, and an open
    /// (or redundant) coupling carries no torque. models/amt4_us06.toml's shafts form one
    /// group over all couplings, two or three over those engaged at a time.
    fn mode_dependencies(&self, _ports: &Ports) -> Option<crate::block::Dependencies> {
        Some(self.dependencies_joined_by(|k| self.active[k]))
    }

    fn num_states(&self) -> usize {
        2 * self.shafts.len()
    }

    fn state_names(&self) -> Vec<String> {
        let phi = self.shafts.iter().map(|s| format!("phi[{}]", s.label()));
        let w = self.shafts.iter().map(|s| format!("w[{}]", s.label()));
        phi.chain(w).collect()
    }

    fn initial_states(&self, x0: &mut [f64]) {
        let n = self.shafts.len();
        for (i, s) in self.shafts.iter().enumerate() {
            x0[i] = s.initial_angle_rad.as_ref().map_or(0.0, |v| v.value);
            x0[n + i] = self.initial_speeds[i];
        }
    }

    fn reads_time(&self) -> bool {
        false
    }

    fn outputs(&self, ctx: &Ctx, y: &mut [f64]) {
        self.outputs_of_stage(ctx, crate::block::ALL_STAGES, y);
    }

    /// Stage 0, the angles and speeds, are the states; the coupling torques of stage 1
    /// are a solve (the stage-0 call has copied the states).
    fn outputs_of_stage(&self, ctx: &Ctx, stage: u8, y: &mut [f64]) {
        let n = self.shafts.len();
        if stage != 1 {
            y[..2 * n].copy_from_slice(&ctx.x[..2 * n]);
        }
        if stage > 0 {
            self.solve(ctx.u, None, Some(&mut y[2 * n..]));
        }
    }

    fn derivatives(&self, ctx: &Ctx, dx: &mut [f64]) {
        let n = self.shafts.len();
        let (dphi, dw) = dx.split_at_mut(n);
        dphi.copy_from_slice(&ctx.x[n..2 * n]);
        self.solve(ctx.u, Some(dw), None);
    }

    fn has_modes(&self) -> bool {
        true
    }

    /// Follow the couplings' reported states: refactor when they change, and project
    /// the speeds onto newly engaged ones.
    fn on_event(&mut self, ev: &mut EventCtx) {
        let nf = self.torque_input_shaft.len();
        let m = self.couplings.len();
        let mut newly = Vec::new();
        let mut released = Vec::new();
        let mut changed = false;
        let mut applied_changed = false;
        for k in 0..m {
            let engaged = ev.u[nf + COUPLING_OUTPUTS * k] > 0.5;
            let eff = ev.u[nf + COUPLING_OUTPUTS * k + 1];
            let applied = engaged || ev.u[nf + COUPLING_OUTPUTS * k + 3] > 0.5;
            applied_changed |= applied != self.applied[k];
            self.applied[k] = applied;
            // A block's bug, not the model's: taking some other factor in its place would
            // be wrong physics, and comparing the raw value would see a change at every
            // mode check.
            if engaged && !(eff.is_finite() && eff > 0.0) {
                ev.fail(format!(
                    "coupling {} reports an efficiency factor of {eff}; a factor is positive and finite",
                    self.couplings[k].label
                ));
                return;
            }
            if engaged != self.engaged[k] || (engaged && eff != self.efficiency[k]) {
                changed = true;
                if engaged && !self.engaged[k] {
                    newly.push(self.couplings[k].label.clone());
                } else if !engaged && self.engaged[k] {
                    released.push(self.couplings[k].label.clone());
                }
                self.engaged[k] = engaged;
                if engaged {
                    self.efficiency[k] = eff;
                }
            }
        }
        // The trains' states follow from the couplings' flags alone: a mode check that
        // finds them as they were (every sample hit of a controller) has nothing to do.
        if !changed && !applied_changed {
            return;
        }
        // A train's shift elements have left a member free or hold it at rest: said in the
        // event log when it happens (a neutral, a gear or a shift between two is not).
        let problems = self.update_trains();
        if !changed {
            if !problems.is_empty() {
                ev.changed(problems.join("; "));
            }
            return;
        }
        let was_active = self.active.clone();
        // A coupling that engages mid-run can close an inconsistent loop as well.
        let tie_up = if newly.is_empty() { Ok(()) } else { self.check_tie_up() };
        if let Err(e) = tie_up.and_then(|_| self.factor()) {
            ev.fail(e.to_string());
            return;
        }
        for problem in problems {
            ev.changed(problem);
        }
        let n = self.shafts.len();
        match self.project(&mut ev.x[n..2 * n], &was_active) {
            Ok(change) if !newly.is_empty() => ev.changed(format!(
                "{} engaged: speeds projected with angular momentum conserved (largest change {change:.3e} rad/s)",
                newly.join(", ")
            )),
            Ok(_) if !released.is_empty() => ev.changed(format!("{} released", released.join(", "))),
            // An efficiency factor changed: the force distribution only.
            Ok(_) => ev.changed("gear efficiency by direction of power flow"),
            Err(e) => ev.fail(e.to_string()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mechanics::{CouplingDecl, CouplingTerm, FlangeDecl};

    /// A mechanical element's declaration and its ports (no own ports).
    fn element(flanges: &[(&str, f64, Option<f64>)], couplings: Vec<CouplingDecl>) -> (Mechanics, Ports) {
        let mechanics = Mechanics {
            flanges: flanges
                .iter()
                .map(|&(name, j, w0)| FlangeDecl {
                    name: name.into(),
                    inertia_kg_m2: j,
                    initial_speed_rad_s: w0,
                    initial_angle_rad: None,
                })
                .collect(),
            couplings,
            same_shaft: Vec::new(),
        };
        (mechanics, Ports::default())
    }

    /// The row `sum coefficients[i] w_i = 0` over the element's flanges, always engaged.
    fn row(name: &str, coefficients: &[(usize, f64)]) -> CouplingDecl {
        CouplingDecl {
            name: name.into(),
            kind: CouplingKind::Velocity,
            terms: coefficients
                .iter()
                .enumerate()
                .map(|(i, &(flange, coefficient))| CouplingTerm {
                    flange,
                    coefficient,
                    loss_coefficient: if i == 0 { 0.0 } else { coefficient },
                })
                .collect(),
            engaged_at_start: true,
            switchable: false,
        }
    }

    fn coupling(a: usize, b: Option<usize>, ratio: f64, engaged: bool) -> CouplingDecl {
        let terms: Vec<(usize, f64)> = std::iter::once((a, 1.0)).chain(b.map(|b| (b, -ratio))).collect();
        CouplingDecl { engaged_at_start: engaged, switchable: true, ..row("c", &terms) }
    }

    /// Sun, ring and carrier inertias (blocks 0-2, speeds `w0`) under a planetary set
    /// (block 3) declared by the block alone as one three-flange row, Willis's
    /// `w_s + k w_r - (1 + k) w_c = 0` with `k` = ring / sun teeth.
    fn planetary(k: f64, w0: [f64; 3]) -> BuiltNetwork {
        let mut nb = NetworkBuilder::new();
        let inertias = [0.01, 0.05, 0.2];
        for (b, name) in ["sun", "ring", "carrier"].iter().enumerate() {
            let (m, mut p) = element(&[("flange", inertias[b], Some(w0[b]))], vec![]);
            nb.add_element(b, name, m, &mut p);
        }
        let willis = row("willis", &[(0, 1.0), (1, k), (2, -(1.0 + k))]);
        let (m, mut p) = element(&[("sun", 0.0, None), ("ring", 0.0, None), ("carrier", 0.0, None)], vec![willis]);
        nb.add_element(3, "set", m, &mut p);
        for (b, flange) in ["sun", "ring", "carrier"].iter().enumerate() {
            let (own, set) = (nb.flange_index(b, "flange").unwrap(), nb.flange_index(3, flange).unwrap());
            nb.connect(own, set);
        }
        nb.build().expect("a valid network")
    }

    /// A row over three flanges is a block-only addition: the network solves the
    /// accelerations and the constraint torque of a planetary set exactly, projects
    /// speeds that break Willis's equation onto it along the constraint's impulse, and
    /// counts its degrees of freedom.
    #[test]
    fn a_three_flange_row_is_a_planetary_set() {
        let k = 75.0 / 50.0;
        let c = [1.0, k, -(1.0 + k)];
        let inertias = [0.01, 0.05, 0.2];
        // Speeds that satisfy the row: w_c = (w_s + k w_r) / (1 + k).
        let w_ok = [100.0, 20.0, (100.0 + k * 20.0) / (1.0 + k)];
        let built = planetary(k, w_ok);
        assert!(built.warnings.is_empty(), "{:?}", built.warnings);
        let net = built.network;

        // Torques on sun, ring, carrier (global flanges 0-2; the set's own flanges 3-5 take none).
        let torques = [10.0, -4.0, 2.5];
        let mut u = torques.to_vec();
        u.extend([0.0; 3]);
        u.extend([1.0, 1.0, 0.0]);
        let (mut dw, mut lambda) = ([0.0; 3], [0.0; 1]);
        net.solve(&u, Some(&mut dw), Some(&mut lambda));
        let row: f64 = (0..3).map(|i| c[i] * dw[i]).sum();
        assert!(row.abs() < 1e-12, "the accelerations keep the row: {row}");
        // J_i dw_i = T_i - c_i lambda, with lambda = sum(c_i T_i / J_i) / sum(c_i^2 / J_i).
        let expected = (0..3).map(|i| c[i] * torques[i] / inertias[i]).sum::<f64>()
            / (0..3).map(|i| c[i] * c[i] / inertias[i]).sum::<f64>();
        assert!((lambda[0] - expected).abs() < 1e-12 * expected.abs(), "{} vs {expected}", lambda[0]);
        for i in 0..3 {
            let balance = inertias[i] * dw[i] - (torques[i] - c[i] * lambda[0]);
            assert!(balance.abs() < 1e-12, "torque balance of shaft {i}: {balance}");
        }

        // Declared speeds that break the row are projected onto it: the change is an
        // impulse along the row's reaction, J (w+ - w-) = -c mu, and the row then holds.
        let w_bad = [100.0, 20.0, 0.0];
        let built = planetary(k, w_bad);
        assert_eq!(built.warnings.len(), 1, "the changed speeds are reported");
        let mut x0 = [0.0; 6];
        built.network.initial_states(&mut x0);
        let w = &x0[3..];
        assert!((0..3).map(|i| c[i] * w[i]).sum::<f64>().abs() < 1e-9, "{w:?}");
        let mu: Vec<f64> = (0..3).map(|i| -inertias[i] * (w[i] - w_bad[i]) / c[i]).collect();
        assert!((mu[0] - mu[1]).abs() < 1e-9 * mu[0].abs() && (mu[0] - mu[2]).abs() < 1e-9 * mu[0].abs(), "{mu:?}");

        let summary = built.network.summary();
        assert!(summary.contains("degrees of freedom at start: 2"), "{summary}");
        assert!(summary.contains("w0 + 1.5 w1 - 2.5 w2 = 0"), "{summary}");
    }

    /// Two inertias (blocks 0, 1) joined by a two-flange coupling block 2 of `ratio`.
    fn pair(ratio: f64, engaged: bool, w: (f64, f64)) -> RotationalNetwork {
        let mut nb = NetworkBuilder::new();
        let (m, mut p) = element(&[("flange", 2.0, Some(w.0))], vec![]);
        nb.add_element(0, "a", m, &mut p);
        let (m, mut p) = element(&[("flange", 3.0, Some(w.1))], vec![]);
        nb.add_element(1, "b", m, &mut p);
        let (m, mut p) =
            element(&[("flange_a", 0.0, None), ("flange_b", 0.0, None)], vec![coupling(0, Some(1), ratio, engaged)]);
        nb.add_element(2, "gear", m, &mut p);
        let (a, ga) = (nb.flange_index(0, "flange").unwrap(), nb.flange_index(2, "flange_a").unwrap());
        let (b, gb) = (nb.flange_index(1, "flange").unwrap(), nb.flange_index(2, "flange_b").unwrap());
        nb.connect(a, ga);
        nb.connect(b, gb);
        nb.build().expect("a valid network").network
    }

    /// Inputs of the network block: a torque per flange, then per coupling (engaged,
    /// efficiency, acceleration).
    fn inputs(torques: &[f64], engaged: bool) -> Vec<f64> {
        let mut u = torques.to_vec();
        u.extend([if engaged { 1.0 } else { 0.0 }, 1.0, 0.0]);
        u
    }

    #[test]
    fn an_engaged_gear_solves_the_accelerations_and_its_torque_exactly() {
        let net = pair(2.0, true, (4.0, 2.0));
        // Torque 10 N m on a, none on b: (J_a + J_b / i^2) dw_a = 10.
        let u = inputs(&[10.0, 0.0, 0.0, 0.0], true);
        let (mut dw, mut lambda) = ([0.0; 2], [0.0; 1]);
        net.solve(&u, Some(&mut dw), Some(&mut lambda));
        let dwa = 10.0 / (2.0 + 3.0 / 4.0);
        assert!((dw[0] - dwa).abs() < 1e-12 && (dw[1] - dwa / 2.0).abs() < 1e-12, "{dw:?}");
        assert!((lambda[0] - (10.0 - 2.0 * dwa)).abs() < 1e-12, "{lambda:?}");
    }

    /// A coupling whose block reports a NaN or zero efficiency factor stops the event
    /// with the coupling's name (it once took 1 in its place and saw a change at every
    /// mode check).
    #[test]
    fn an_efficiency_factor_that_is_not_positive_fails_the_event() {
        for bad in [f64::NAN, 0.0, -1.0] {
            let mut net = pair(2.0, true, (4.0, 2.0));
            let mut u = inputs(&[0.0; 4], true);
            u[5] = bad;
            let mut x = [0.0, 0.0, 4.0, 2.0];
            let mut messages = Vec::new();
            let cause = crate::block::EventCause::ModeCheck;
            let mut ev = EventCtx::new(0.0, cause, &mut x, &u, &mut messages);
            net.on_event(&mut ev);
            let failure = ev.take_failure().expect("the event fails");
            assert!(failure.contains("efficiency factor") && failure.contains("gear"), "{failure}");
        }
    }

    #[test]
    fn engaging_projects_the_speeds_with_angular_momentum_conserved() {
        let net = pair(1.0, true, (10.0, 0.0));
        let mut x0 = [0.0; 4];
        net.initial_states(&mut x0);
        // (2 * 10 + 3 * 0) / (2 + 3) = 4 on both shafts.
        assert!((x0[2] - 4.0).abs() < 1e-12 && (x0[3] - 4.0).abs() < 1e-12, "{x0:?}");
        // Released: the speeds are left alone.
        let net = pair(1.0, false, (10.0, 0.0));
        net.initial_states(&mut x0);
        assert_eq!((x0[2], x0[3]), (10.0, 0.0));
    }

    #[test]
    fn a_coupling_parallel_to_an_engaged_one_is_redundant_and_carries_nothing() {
        let mut nb = NetworkBuilder::new();
        let (m, mut p) = element(&[("flange", 1.0, Some(0.0))], vec![]);
        nb.add_element(0, "a", m, &mut p);
        let (m, mut p) = element(&[("flange", 1.0, Some(0.0))], vec![]);
        nb.add_element(1, "b", m, &mut p);
        for k in 2..4 {
            let (m, mut p) =
                element(&[("flange_a", 0.0, None), ("flange_b", 0.0, None)], vec![coupling(0, Some(1), 1.0, true)]);
            nb.add_element(k, &format!("clutch{k}"), m, &mut p);
            let (fa, fb) = (nb.flange_index(k, "flange_a").unwrap(), nb.flange_index(k, "flange_b").unwrap());
            let (a, b) = (nb.flange_index(0, "flange").unwrap(), nb.flange_index(1, "flange").unwrap());
            nb.connect(a, fa);
            nb.connect(b, fb);
        }
        let built = nb.build().expect("redundant couplings are allowed");
        assert!(built.warnings.is_empty(), "{:?}", built.warnings);
        let net = built.network;
        assert_eq!(net.active, vec![true, false]);
        assert!(net.summary().contains("redundant at start"), "{}", net.summary());
        let mut u = vec![6.0, 0.0, 0.0, 0.0, 0.0, 0.0];
        u.extend([1.0, 1.0, 0.0, 1.0, 1.0, 0.0]);
        let (mut dw, mut lambda) = ([0.0; 2], [0.0; 2]);
        net.solve(&u, Some(&mut dw), Some(&mut lambda));
        assert!((dw[0] - 3.0).abs() < 1e-12 && (dw[1] - 3.0).abs() < 1e-12);
        assert!((lambda[0] - 3.0).abs() < 1e-12 && lambda[1] == 0.0, "{lambda:?}");
    }

    #[test]
    fn a_shaft_without_inertia_is_an_error_naming_its_flanges() {
        let mut nb = NetworkBuilder::new();
        let (m, mut p) = element(&[("flange", 1.0, None)], vec![]);
        nb.add_element(0, "a", m, &mut p);
        let (m, mut p) =
            element(&[("flange_a", 0.0, None), ("flange_b", 0.0, None)], vec![coupling(0, Some(1), 1.0, false)]);
        nb.add_element(1, "clutch", m, &mut p);
        let (a, fa) = (nb.flange_index(0, "flange").unwrap(), nb.flange_index(1, "flange_a").unwrap());
        nb.connect(a, fa);
        let err = nb.build().err().expect("clutch.flange_b has no inertia").to_string();
        assert!(err.contains("`clutch.flange_b`") && err.contains("no inertia"), "{err}");
    }

    #[test]
    fn shafts_on_one_body_must_agree_on_the_initial_speed() {
        let mut nb = NetworkBuilder::new();
        for (k, w) in [(0, 1.0), (1, 2.0)] {
            let (m, mut p) = element(&[("flange", 1.0, Some(w))], vec![]);
            nb.add_element(k, &format!("j{k}"), m, &mut p);
        }
        let (a, b) = (nb.flange_index(0, "flange").unwrap(), nb.flange_index(1, "flange").unwrap());
        nb.connect(a, b);
        let err = nb.build().err().expect("conflicting initial speeds").to_string();
        assert!(err.contains("j1.flange") && err.contains("j0.flange") && err.contains("initial speed"), "{err}");
        assert_eq!(nb_lookup_error(), FlangeLookup::NoSuchFlange { known: vec!["flange".into()] });
    }

    /// Shafts (blocks 0..) of inertia 1 with the initial speeds `w0`, and two-flange
    /// couplings (blocks after them) `(shaft a, shaft b or none for a ground, ratio)`, all
    /// engaged.
    fn chain(w0: &[Option<f64>], couplings: &[(usize, Option<usize>, f64)]) -> Result<BuiltNetwork, NetworkError> {
        let mut nb = NetworkBuilder::new();
        for (k, &w) in w0.iter().enumerate() {
            let (m, mut p) = element(&[("flange", 1.0, w)], vec![]);
            nb.add_element(k, &format!("j{k}"), m, &mut p);
        }
        for (i, &(a, b, ratio)) in couplings.iter().enumerate() {
            let k = w0.len() + i;
            let flanges: &[(&str, f64, Option<f64>)] = if b.is_some() {
                &[("flange_a", 0.0, None), ("flange_b", 0.0, None)]
            } else {
                &[("flange_a", 0.0, None)]
            };
            let (m, mut p) = element(flanges, vec![coupling(0, b.map(|_| 1), ratio, true)]);
            nb.add_element(k, &format!("c{i}"), m, &mut p);
            let (fa, sa) = (nb.flange_index(k, "flange_a").unwrap(), nb.flange_index(a, "flange").unwrap());
            nb.connect(fa, sa);
            if let Some(b) = b {
                let (fb, sb) = (nb.flange_index(k, "flange_b").unwrap(), nb.flange_index(b, "flange").unwrap());
                nb.connect(fb, sb);
            }
        }
        nb.build()
    }

    fn tied_blocks(result: Result<BuiltNetwork, NetworkError>) -> Vec<String> {
        match result {
            Err(NetworkError::TieUp { couplings, .. }) => couplings.into_iter().map(|c| c.block).collect(),
            Err(e) => panic!("{e}"),
            Ok(_) => panic!("no tie-up found"),
        }
    }

    #[test]
    fn a_loop_whose_ratios_do_not_agree_is_a_tie_up_naming_only_the_loop() {
        // Gears 2 and 3 between shafts 0 and 1, and a gear on to shaft 2 hanging off it.
        let r = chain(&[Some(0.0), None, None], &[(0, Some(1), 2.0), (0, Some(1), 3.0), (1, Some(2), 4.0)]);
        assert_eq!(tied_blocks(r), ["c0", "c1"]);
        // A triangle 0 -> 1 -> 2 -> 0 of ratios 2, 2, 2 (product 8, not 1).
        let r = chain(&[None, None, None], &[(0, Some(1), 2.0), (1, Some(2), 2.0), (2, Some(0), 2.0)]);
        assert_eq!(tied_blocks(r), ["c0", "c1", "c2"]);
        // Both flanges of a gear on one shaft.
        assert_eq!(tied_blocks(chain(&[None], &[(0, Some(0), 2.0)])), ["c0"]);
    }

    #[test]
    fn consistent_loops_and_grounded_trains_are_no_tie_up() {
        // Ratios 2 and 1/2 around a loop of three shafts multiply to 1.
        assert!(chain(&[None, None, None], &[(0, Some(1), 2.0), (1, Some(2), 0.5), (0, Some(2), 1.0)]).is_ok());
        // Two equal gears in parallel: redundant.
        assert!(chain(&[None, None], &[(0, Some(1), 2.0), (0, Some(1), 2.0)]).is_ok());
        // A ground holding shaft 0 and a gear from it: both shafts at rest, rightly.
        assert!(chain(&[None, None], &[(0, None, 1.0), (0, Some(1), 3.0)]).is_ok());
    }

    #[test]
    fn every_declared_initial_speed_the_start_changes_is_a_warning() {
        // Declared and consistent: no warning, the speeds start as declared.
        let built = chain(&[Some(30.0), Some(10.0)], &[(0, Some(1), 3.0)]).unwrap();
        assert!(built.warnings.is_empty(), "{:?}", built.warnings);
        // Declared and inconsistent: both move, keeping the momentum along the motion the
        // gear allows, w = s (3, 1): 3 * 30 + 30 = (9 + 1) s, s = 12.
        let built = chain(&[Some(30.0), Some(30.0)], &[(0, Some(1), 3.0)]).unwrap();
        let [w] = &built.warnings[..] else { panic!("{:?}", built.warnings) };
        assert_eq!(w.subjects, ["j0", "j1", "c0"]);
        assert!(w.message.contains("`j0` 30 rad/s -> 36 rad/s, `j1` 30 rad/s -> 12 rad/s"), "{w}");
        // Only one declared: it stands, and the other takes the speed the gear gives it
        // (30 / 3), unreported: saying nothing of a shaft is no claim to contradict.
        let built = chain(&[Some(30.0), None], &[(0, Some(1), 3.0)]).unwrap();
        assert!(built.warnings.is_empty(), "{:?}", built.warnings);
        let mut x0 = vec![0.0; 4];
        built.network.initial_states(&mut x0);
        // Exact but for the undeclared shaft's weight (UNDECLARED_SPEED_WEIGHT relative).
        assert!((x0[2] - 30.0).abs() < 1e-10 * 30.0 && (x0[3] - 10.0).abs() < 1e-10 * 10.0, "{x0:?}");
        // Two declared on a train of three, inconsistently: the undeclared middle shaft
        // weighs nothing in the projection, so the two declared share the correction.
        let built = chain(&[Some(30.0), None, Some(30.0)], &[(0, Some(1), 3.0), (1, Some(2), 1.0)]).unwrap();
        let [w] = &built.warnings[..] else { panic!("{:?}", built.warnings) };
        assert!(w.message.contains("`j0` 30 rad/s -> 36 rad/s, `j2` 30 rad/s -> 12 rad/s"), "{w}");
        // Two groups of coupled shafts: one warning each, naming its own couplings.
        let built = chain(&[Some(5.0), Some(7.0), Some(1.0)], &[(0, None, 1.0), (1, Some(2), 1.0)]).unwrap();
        let subjects: Vec<&[String]> = built.warnings.iter().map(|w| &w.subjects[..]).collect();
        assert_eq!(subjects, [&["j0", "c0"][..], &["j1", "j2", "c1"][..]]);
        assert!(built.warnings[0].help.as_deref().is_some_and(|h| h.starts_with("`c0` holds its shaft at rest")));
    }

    /// A chain of 2000 shafts of inertia 1 joined by gears of ratios 2 and 1/2 in turn,
    /// eight times the size the network once refused, is one degree of freedom: a torque
    /// T on shaft 0 gives dw_0 = T / sum(s_i^2) with s_i = w_i / w_0, and every shaft's
    /// torque balance holds with the gears' torques.
    #[test]
    fn a_long_gear_chain_solves_exactly() {
        let n = 2000;
        let ratio = |i: usize| if i.is_multiple_of(2) { 2.0 } else { 0.5 };
        let couplings: Vec<(usize, Option<usize>, f64)> = (0..n - 1).map(|i| (i, Some(i + 1), ratio(i))).collect();
        let net = chain(&vec![None; n], &couplings).expect("a valid network").network;
        // Inputs: a torque per flange (the shafts' own first, then two per gear), then
        // each coupling's state slots.
        let torque = 3.0;
        let n_flanges = n + 2 * (n - 1);
        let mut u = vec![0.0; n_flanges + COUPLING_OUTPUTS * (n - 1)];
        u[0] = torque;
        for k in 0..n - 1 {
            u[n_flanges + COUPLING_OUTPUTS * k] = 1.0;
            u[n_flanges + COUPLING_OUTPUTS * k + 1] = 1.0;
        }
        let (mut dw, mut lambda) = (vec![0.0; n], vec![0.0; n - 1]);
        net.solve(&u, Some(&mut dw), Some(&mut lambda));
        // w_i = r_i w_{i+1}.
        let mut s = vec![1.0; n];
        for i in 1..n {
            s[i] = s[i - 1] / ratio(i - 1);
        }
        let dw0 = torque / s.iter().map(|s_i| s_i * s_i).sum::<f64>();
        for i in 0..n {
            assert!((dw[i] - s[i] * dw0).abs() < 1e-12 * dw0, "shaft {i}: {} vs {}", dw[i], s[i] * dw0);
            // J dw_i = tau_i - lambda_{i-1} (-r_{i-1}) - lambda_i (1): gear i acts on shaft
            // i with coefficient 1 and on shaft i + 1 with -r_i.
            let from_left = if i > 0 { -ratio(i - 1) * lambda[i - 1] } else { 0.0 };
            let from_right = if i < n - 1 { lambda[i] } else { 0.0 };
            let tau = if i == 0 { torque } else { 0.0 };
            let balance = dw[i] - (tau - from_left - from_right);
            assert!(balance.abs() < 1e-12 * torque, "torque balance of shaft {i}: {balance}");
        }
    }

    /// A loop of 500 gears around 500 shafts: consistent with ratios that multiply to 1,
    /// a tie-up naming every gear of the loop when one of them does not agree.
    #[test]
    fn a_long_loop_is_a_tie_up_only_when_its_ratios_disagree() {
        let n = 500;
        let ratio = |i: usize| if i.is_multiple_of(2) { 2.0 } else { 0.5 };
        let around = |last: f64| -> Vec<(usize, Option<usize>, f64)> {
            (0..n).map(|i| (i, Some((i + 1) % n), if i == n - 1 { last } else { ratio(i) })).collect()
        };
        // 250 gears of 2 and 249 of 1/2 before the last: it must be 1/2 to close the loop.
        assert!(chain(&vec![None; n], &around(0.5)).is_ok());
        let tied = tied_blocks(chain(&vec![None; n], &around(0.25)));
        assert_eq!(tied, (0..n).map(|i| format!("c{i}")).collect::<Vec<_>>());
    }

    proptest::proptest! {
        /// The shafts a set of rows holds still are those whose unit vector the rows span
        /// (rank of G unchanged by adding e_i, from nalgebra's SVD), whatever the loops,
        /// the repeated shafts and the single-term rows.
        #[test]
        fn held_still_shafts_are_those_the_rows_span(
            shafts in 1usize..7,
            rows in proptest::collection::vec(
                proptest::collection::vec((0usize..7, proptest::sample::select(vec![1.0, -1.0, 2.0, -0.5, 3.0])), 1..4),
                1..7,
            ),
        ) {
            let mut nb = NetworkBuilder::new();
            for k in 0..shafts {
                let (m, mut p) = element(&[("flange", 1.0, None)], vec![]);
                nb.add_element(k, &format!("j{k}"), m, &mut p);
            }
            for (r, terms) in rows.iter().enumerate() {
                let block = shafts + r;
                let names: Vec<String> = (0..terms.len()).map(|t| format!("f{t}")).collect();
                let flanges: Vec<(&str, f64, Option<f64>)> = names.iter().map(|f| (f.as_str(), 0.0, None)).collect();
                let coefficients: Vec<(usize, f64)> = terms.iter().enumerate().map(|(t, &(_, c))| (t, c)).collect();
                // Released, so the network builds whatever the rows hold still.
                let decl = CouplingDecl { engaged_at_start: false, ..row("row", &coefficients) };
                let (m, mut p) = element(&flanges, vec![decl]);
                nb.add_element(block, &format!("r{r}"), m, &mut p);
                for (t, &(shaft, _)) in terms.iter().enumerate() {
                    let (own, on) = (nb.flange_index(block, &names[t]).unwrap(), nb.flange_index(shaft % shafts, "flange").unwrap());
                    nb.connect(own, on);
                }
            }
            let net = nb.build().expect("released rows build").network;
            let all: Vec<usize> = (0..net.couplings.len()).collect();
            let still = net.held_still(&all);
            let g = nalgebra::DMatrix::from_fn(all.len(), shafts, |k, i| {
                net.couplings[k].terms.iter().filter(|t| t.0 == i).map(|t| t.1).sum::<f64>()
            });
            let rank = g.rank(1e-9);
            for i in 0..shafts {
                let with_unit = g.clone().insert_row(all.len(), 0.0).map_with_location(|k, j, v| {
                    if k == all.len() && j == i { 1.0 } else { v }
                });
                proptest::prop_assert_eq!(still[i], with_unit.rank(1e-9) == rank, "shaft {} of {:?}", i, g);
            }
        }
    }

    fn nb_lookup_error() -> FlangeLookup {
        let mut nb = NetworkBuilder::new();
        let (m, mut p) = element(&[("flange", 1.0, None)], vec![]);
        nb.add_element(0, "j", m, &mut p);
        assert_eq!(nb.flange_index(1, "flange"), Err(FlangeLookup::NotMechanical));
        nb.flange_index(0, "flang").unwrap_err()
    }
}
