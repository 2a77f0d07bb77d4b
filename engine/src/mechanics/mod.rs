//! Rotational mechanics: mechanical blocks expose flanges, a `--` connection says "same
//! shaft", and the compiler turns every mechanical block and flange connection into one
//! [`RotationalNetwork`] block whose states are the angle and speed of each shaft.
//!
//! A mechanical block stays an ordinary [`Block`](crate::Block) with its own signal ports
//! (a clutch's `normal_force` input, its `slip_speed` output). It declares, through
//! [`Block::mechanics`](crate::Block::mechanics), its flanges (with the inertia it puts on
//! each) and the rigid couplings it may engage (a locked clutch, an ideal gear, a ground,
//! a planetary set's Willis equation): each a linear row `sum c_i w_i = 0` over any number
//! of its flanges ([`CouplingDecl`]), so a new kind of rigid element is a block alone.
//! The engine then adds internal ports that link it to the network, which the block reads
//! and writes through its [`Flange`] and [`Coupling`] handles:
//!
//! - stage 0: the network gives each flange its shaft's angle and speed (states); the block
//!   returns the torque it applies to each flange (friction of a slipping clutch, a shaft's
//!   spring, a source) and the state of each coupling (engaged or not, the efficiency
//!   factor of a lossy gear, a prescribed acceleration);
//! - stage 1: the network solves for the accelerations and the coupling torques (the
//!   constraint multipliers) and gives each coupling's torque back to its block, which
//!   may output it (a locked clutch's transmitted torque) and compare it with its static
//!   capacity (breakaway).
//!
//! Evaluating blocks in stages keeps this free of false algebraic loops: a controller may
//! read a clutch's slip (stage 0) and drive its normal force.
//!
//! The network's equations, with J the diagonal of shaft inertias, G the engaged coupling
//! rows (kinematics) and F the same rows with efficiency factors (force distribution):
//!
//! ```text
//!   J dw/dt + F' lambda = tau(t, phi, w, u)      (torque balance on every shaft)
//!   G dw/dt             = b                      (each engaged coupling)
//! ```
//!
//! The matrix `[J F'; G 0]` changes only at events, so it is factored once per mode (a
//! sparse LU on a fill-reducing order, `sparse.rs`: linear in the number of shafts and
//! couplings for a driveline without loops) and each evaluation is two triangular sweeps
//! over the factors, in a work vector sized with them. When a coupling engages, the
//! speeds are projected onto the new constraints with angular momentum conserved:
//! `[J G'; G 0] [w+; mu] = [J w-; 0]` (ARCHITECTURE.md, "Rigid couplings"). The start projects
//! the declared initial speeds the same way, and every declared speed it changes is a
//! warning. Engaged couplings that hold a shaft still with no ground doing so (a loop
//! whose ratios do not multiply to 1: a tie-up) are an error, at the start and when a
//! coupling engages mid-run. A gear train (shafts joined by gear sets, rows over three or
//! more shafts, and the shift elements between them) is watched as a whole: shift
//! elements that leave it more than one degree of freedom while some are closed (locked,
//! or slipping under load: `CouplingState::applied`), or that hold it at rest, are a
//! warning at the start and a line in the event log when it happens mid-run.

mod kkt;
pub(crate) mod network;
mod sparse;

pub use kkt::SolvePath;
pub use network::{BuiltNetwork, NetworkBuilder, NetworkError, RotationalNetwork, TiedCoupling};

use crate::ports::{Coupling, Flange, Ports, COUPLING_OUTPUTS};

/// One flange of a mechanical block.
#[derive(Debug, Clone, PartialEq)]
pub struct FlangeDecl {
    /// What `--` connections name after the `.` (`flange_a`); unique within the block.
    pub name: String,
    /// Inertia the block puts on this flange's shaft (kg m^2); 0 for most blocks.
    pub inertia_kg_m2: f64,
    /// Initial speed of the shaft (rad/s), if this block sets it (an inertia's `w0`);
    /// blocks on one shaft that set it must agree. `None`: the shaft's speed is left to
    /// the other blocks on it (0 if none sets it).
    pub initial_speed_rad_s: Option<f64>,
    /// Initial angle of the shaft (rad), if this block sets it; as for the speed.
    pub initial_angle_rad: Option<f64>,
}

impl FlangeDecl {
    /// The declared flange `flange`, putting no inertia on its shaft and setting no
    /// initial values.
    pub fn new(flange: Flange) -> Self {
        FlangeDecl {
            name: flange.name().into(),
            inertia_kg_m2: 0.0,
            initial_speed_rad_s: None,
            initial_angle_rad: None,
        }
    }
}

/// What an engaged coupling constrains.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum CouplingKind {
    /// Its row on the speeds, `sum c_i w_i = 0` (a gear `w_a - ratio * w_b = 0`, a ground
    /// `w_a = 0`, a planetary set's Willis equation). Speeds are projected onto it,
    /// momentum conserved, when it engages.
    Velocity,
    /// Its row on the accelerations, `sum c_i dw_i/dt = b(t)`, with `b` given by the block
    /// each evaluation (a speed source that makes its flange follow a set-point). Not
    /// projected.
    Acceleration,
}

/// One term `coefficient * w` of a coupling's row.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CouplingTerm {
    /// Flange index into [`Mechanics::flanges`].
    pub flange: usize,
    /// Its coefficient in the row (dimensionless: every term is a speed).
    pub coefficient: f64,
    /// How the efficiency factor `f` changes the torque on this flange: it gets
    /// `(coefficient + (f - 1) loss_coefficient) lambda`. The constructors give the
    /// first term 0 and every other its coefficient (the factor scales the torque passed
    /// on); a planetary set's mesh losses, which act in the carrier's frame, give the
    /// ring `k` and the carrier `-k`, so its torques still add up to zero.
    pub loss_coefficient: f64,
}

impl CouplingTerm {
    /// A term of flange `flange`; `first`: the efficiency factor does not apply to it.
    fn new(flange: usize, coefficient: f64, first: bool) -> Self {
        CouplingTerm { flange, coefficient, loss_coefficient: if first { 0.0 } else { coefficient } }
    }
}

/// One rigid coupling a mechanical block may engage: a linear row over any number of its
/// flanges' speeds. The network's constraint torque `lambda` acts on flange i as
/// `c_i * lambda`, changed by the efficiency factor as [`CouplingTerm::loss_coefficient`]
/// says (scaled on every term but the first, unless the block says otherwise).
#[derive(Debug, Clone, PartialEq)]
pub struct CouplingDecl {
    /// For messages and `blocksim check` ("lock-up", "mesh").
    pub name: String,
    /// What it constrains when engaged.
    pub kind: CouplingKind,
    /// The row's terms, at least one; one term alone holds that flange (a ground, or a
    /// prescribed acceleration).
    pub terms: Vec<CouplingTerm>,
    /// Whether it is engaged in the block's initial mode.
    pub engaged_at_start: bool,
    /// Engaged and released by the block's modes (a clutch's lock-up, a dog clutch);
    /// `false` for one that keeps its start state: always holds (a gear mesh, a ground),
    /// or never does (an ideal gear's stuck row). `blocksim check` lists
    /// the degrees of freedom for each combination of the switchable ones.
    pub switchable: bool,
}

impl CouplingDecl {
    /// The declared coupling `coupling` as the row `w_a - ratio * w_b = 0` between flanges
    /// `a` and `b`, or `w_a = 0` without a `b` (a ground); always engaged, not switchable
    /// (set the two fields for a clutch or a dog).
    pub fn between(coupling: Coupling, kind: CouplingKind, a: Flange, b: Option<Flange>, ratio: f64) -> Self {
        let mut terms = vec![CouplingTerm::new(a.index(), 1.0, true)];
        if let Some(b) = b {
            terms.push(CouplingTerm::new(b.index(), -ratio, false));
        }
        CouplingDecl { name: coupling.name().into(), kind, terms, engaged_at_start: true, switchable: false }
    }

    /// The declared coupling `coupling` as the row `sum c w = 0` over the given flanges and
    /// coefficients (a Ravigneaux set's rows each name three of its four flanges); always
    /// engaged, not switchable.
    pub fn row(coupling: Coupling, kind: CouplingKind, terms: &[(Flange, f64)]) -> Self {
        let terms = terms
            .iter()
            .enumerate()
            .map(|(i, &(flange, coefficient))| CouplingTerm::new(flange.index(), coefficient, i == 0))
            .collect();
        CouplingDecl { name: coupling.name().into(), kind, terms, engaged_at_start: true, switchable: false }
    }

    /// The declared coupling `coupling` as the row `sum c_i w_i = 0` with `coefficients[i]`
    /// on flange `i` (a planetary set's `[1, k, -(1 + k)]` over sun, ring and carrier);
    /// always engaged, not switchable.
    pub fn over_flanges(coupling: Coupling, kind: CouplingKind, coefficients: &[f64]) -> Self {
        let terms = coefficients
            .iter()
            .enumerate()
            .map(|(flange, &coefficient)| CouplingTerm::new(flange, coefficient, flange == 0))
            .collect();
        CouplingDecl { name: coupling.name().into(), kind, terms, engaged_at_start: true, switchable: false }
    }
}

impl CouplingDecl {
    /// The same row with the given loss coefficients, one per term
    /// ([`CouplingTerm::loss_coefficient`]).
    pub fn with_loss_coefficients(mut self, losses: &[f64]) -> Self {
        for (term, &loss) in self.terms.iter_mut().zip(losses) {
            term.loss_coefficient = loss;
        }
        self
    }
}

/// A mechanical block's declaration of its flanges and couplings.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Mechanics {
    /// The flanges its spec declares ([`BlockSpec::flanges`](crate::BlockSpec::flanges)),
    /// in that order; couplings and `same_shaft` refer to them by index
    /// ([`Flange::index`]).
    pub flanges: Vec<FlangeDecl>,
    /// The rigid couplings its spec declares, in that order.
    pub couplings: Vec<CouplingDecl>,
    /// Pairs of flanges that are one rigid body (an inertia's `flange_a` and `flange_b`).
    pub same_shaft: Vec<(usize, usize)>,
}

/// The state of one coupling as its block reports it (stage 0).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CouplingState {
    /// Whether the coupling constrains its flanges now. The network reads it at its mode
    /// checks only, so it must follow the block's mode (changed in its event handler)
    /// and not change between events.
    pub engaged: bool,
    /// Factor on the torque the coupling passes to the flanges of its row as their
    /// [`CouplingTerm::loss_coefficient`]s say (by default to every flange but the first:
    /// flange `b` of a two-flange coupling): 1 for an ideal coupling, `eta` or `1/eta` for
    /// a lossy gear by the direction of power flow. Read like `engaged`, at mode checks
    /// only.
    pub efficiency_factor: f64,
    /// Right-hand side `b` of an acceleration coupling (rad/s^2), read at every
    /// evaluation; 0 otherwise.
    pub acceleration: f64,
    /// Released but still passing torque between its flanges (a friction element
    /// slipping under load): it does not leave a gear train's member free. Read at mode
    /// checks only; meaningless while engaged.
    pub applied: bool,
}

impl CouplingState {
    /// Engaged, ideal (efficiency factor 1), no prescribed acceleration.
    pub const ENGAGED: CouplingState =
        CouplingState { engaged: true, efficiency_factor: 1.0, acceleration: 0.0, applied: true };
    /// Released.
    pub const RELEASED: CouplingState =
        CouplingState { engaged: false, efficiency_factor: 1.0, acceleration: 0.0, applied: false };
    /// Released and slipping under load (a friction element pressed while it slips).
    pub const SLIPPING: CouplingState = CouplingState { applied: true, ..CouplingState::RELEASED };

    /// [`CouplingState::ENGAGED`] if `engaged`, else [`CouplingState::RELEASED`].
    pub const fn engaged_if(engaged: bool) -> CouplingState {
        if engaged {
            CouplingState::ENGAGED
        } else {
            CouplingState::RELEASED
        }
    }
}

/// Where a mechanical block's internal network ports sit among its ports: after its own
/// inputs and outputs, in the layout its [`Flange`] and [`Coupling`] handles compute.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct MechanicalPorts {
    n_flanges: usize,
    input_base: usize,
    output_base: usize,
}

impl MechanicalPorts {
    /// Append the network ports for `mechanics` to a block's own `ports`, and return
    /// where they are.
    pub(crate) fn append(mechanics: &Mechanics, ports: &mut Ports) -> Self {
        let layout = MechanicalPorts {
            n_flanges: mechanics.flanges.len(),
            input_base: ports.inputs.len(),
            output_base: ports.outputs.len(),
        };
        ports.append_network(mechanics);
        layout
    }

    /// Index (among the block's outputs) of the torque output of flange `f`.
    pub(crate) fn torque_output(&self, f: usize) -> usize {
        self.output_base + f
    }
    /// Index of the first of the three state outputs of coupling `k`.
    pub(crate) fn coupling_outputs(&self, k: usize) -> usize {
        self.output_base + self.n_flanges + COUPLING_OUTPUTS * k
    }
    /// Index (among the block's inputs) of the angle input of flange `f`; its speed input
    /// is the next one.
    pub(crate) fn angle_input(&self, f: usize) -> usize {
        self.input_base + 2 * f
    }
    /// Index of the coupling torque input of coupling `k`.
    pub(crate) fn torque_input(&self, k: usize) -> usize {
        self.input_base + 2 * self.n_flanges + k
    }
}
