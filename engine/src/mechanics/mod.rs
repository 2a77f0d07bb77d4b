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
//! The engine then adds internal ports that link it to the network (see
//! [`MechanicalPorts`]):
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
//! The matrix `[J F'; G 0]` changes only at events, so it is factored (inverted: it is
//! small) once per mode and each evaluation is a product. When a coupling engages, the
//! speeds are projected onto the new constraints with angular momentum conserved:
//! `[J G'; G 0] [w+; mu] = [J w-; 0]` (ARCHITECTURE.md, "Rigid couplings"). The start projects
//! the declared initial speeds the same way, and every declared speed it changes is a
//! warning. Engaged couplings that hold a shaft still with no ground doing so (a loop
//! whose ratios do not multiply to 1: a tie-up) are an error, at the start and when a
//! coupling engages mid-run.

pub(crate) mod network;

pub use network::{BuiltNetwork, NetworkBuilder, NetworkError, RotationalNetwork, TiedCoupling, MAX_NETWORK_SIZE};

use crate::block::Port;
use crate::dim::Dim;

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
    /// A flange that puts no inertia on its shaft and sets no initial values.
    pub fn new(name: impl Into<String>) -> Self {
        FlangeDecl { name: name.into(), inertia_kg_m2: 0.0, initial_speed_rad_s: None, initial_angle_rad: None }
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
}

/// One rigid coupling a mechanical block may engage: a linear row over any number of its
/// flanges' speeds. The network's constraint torque `lambda` acts on flange i as
/// `c_i * lambda` (times the efficiency factor for every term but the first).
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
    /// `false` for one that always holds (a gear mesh, a ground). `blocksim check` lists
    /// the degrees of freedom for each combination of the switchable ones.
    pub switchable: bool,
}

impl CouplingDecl {
    /// The coupling `w_a - ratio * w_b = 0` between flanges `a` and `b`, or `w_a = 0`
    /// without a `b` (a ground); always engaged, not switchable (set the two fields for a
    /// clutch or a dog).
    pub fn between(name: impl Into<String>, kind: CouplingKind, a: usize, b: Option<usize>, ratio: f64) -> Self {
        let mut terms = vec![CouplingTerm { flange: a, coefficient: 1.0 }];
        if let Some(b) = b {
            terms.push(CouplingTerm { flange: b, coefficient: -ratio });
        }
        CouplingDecl { name: name.into(), kind, terms, engaged_at_start: true, switchable: false }
    }

    /// The row `sum c_i w_i = 0` with `coefficients[i]` on flange `i` (a planetary set's
    /// `[1, k, -(1 + k)]` over sun, ring and carrier); always engaged, not switchable.
    pub fn over_flanges(name: impl Into<String>, kind: CouplingKind, coefficients: &[f64]) -> Self {
        let terms = coefficients
            .iter()
            .enumerate()
            .map(|(flange, &coefficient)| CouplingTerm { flange, coefficient })
            .collect();
        CouplingDecl { name: name.into(), kind, terms, engaged_at_start: true, switchable: false }
    }
}

/// A mechanical block's declaration of its flanges and couplings.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Mechanics {
    /// In the order of the internal ports (see [`MechanicalPorts`]); couplings and
    /// `same_shaft` refer to them by index.
    pub flanges: Vec<FlangeDecl>,
    /// The rigid couplings the block may engage, in the order of its coupling ports.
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
    /// Factor on the torque the coupling passes to every flange of its row but the first
    /// (flange `b` of a two-flange coupling): 1 for an ideal coupling, `eta` or `1/eta` for
    /// a lossy gear by the direction of power flow. Read like `engaged`, at mode checks
    /// only.
    pub efficiency_factor: f64,
    /// Right-hand side `b` of an acceleration coupling (rad/s^2), read at every
    /// evaluation; 0 otherwise.
    pub acceleration: f64,
}

impl CouplingState {
    /// Engaged, ideal (efficiency factor 1), no prescribed acceleration.
    pub const ENGAGED: CouplingState = CouplingState { engaged: true, efficiency_factor: 1.0, acceleration: 0.0 };
    /// Released.
    pub const RELEASED: CouplingState = CouplingState { engaged: false, efficiency_factor: 1.0, acceleration: 0.0 };
}

/// Internal outputs per coupling: engaged flag, efficiency factor, acceleration.
const COUPLING_OUTPUTS: usize = 3;

/// Where a mechanical block's internal network ports sit among its ports: after its own
/// inputs and outputs. Built once with the block; its accessors read and write the
/// internal ports in the block's `u` and `y` slices.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MechanicalPorts {
    n_flanges: usize,
    n_couplings: usize,
    input_base: usize,
    output_base: usize,
}

impl MechanicalPorts {
    /// The layout for `mechanics`, placed after `own_inputs` inputs and `own_outputs`
    /// outputs of the block itself.
    pub fn new(mechanics: &Mechanics, own_inputs: usize, own_outputs: usize) -> Self {
        MechanicalPorts {
            n_flanges: mechanics.flanges.len(),
            n_couplings: mechanics.couplings.len(),
            input_base: own_inputs,
            output_base: own_outputs,
        }
    }

    /// A mechanical block's ports: its own `inputs` and `outputs`, then the internal
    /// network ports (what [`Block::ports`](crate::Block::ports) returns).
    pub fn ports(&self, mechanics: &Mechanics, inputs: Vec<Port>, outputs: Vec<Port>) -> crate::block::Ports {
        let mut ports = crate::block::Ports { inputs, outputs };
        self.append_to(mechanics, &mut ports);
        ports
    }

    /// The internal ports to append to the block's own, in layout order.
    pub fn append_to(&self, mechanics: &Mechanics, ports: &mut crate::block::Ports) {
        debug_assert_eq!(ports.inputs.len(), self.input_base);
        debug_assert_eq!(ports.outputs.len(), self.output_base);
        for f in &mechanics.flanges {
            ports.inputs.push(Port::input(format!("@{}.phi", f.name), true).with_dim(Some(Dim::ANGLE)).internal());
            ports
                .inputs
                .push(Port::input(format!("@{}.w", f.name), true).with_dim(Some(Dim::ANGULAR_SPEED)).internal());
        }
        for c in &mechanics.couplings {
            ports.inputs.push(
                Port::input(format!("@{}.torque", c.name), true).with_dim(Some(Dim::TORQUE)).at_stage(1).internal(),
            );
        }
        for f in &mechanics.flanges {
            ports.outputs.push(Port::output(format!("@{}.tau", f.name)).with_dim(Some(Dim::TORQUE)).internal());
        }
        for c in &mechanics.couplings {
            for what in ["engaged", "efficiency", "acceleration"] {
                ports.outputs.push(Port::output(format!("@{}.{what}", c.name)).internal());
            }
        }
    }

    /// The layout of a built block's ports: the internal ports are the last ones.
    pub(crate) fn locate(mechanics: &Mechanics, ports: &crate::block::Ports) -> Option<Self> {
        let (nf, nc) = (mechanics.flanges.len(), mechanics.couplings.len());
        let input_base = ports.inputs.len().checked_sub(2 * nf + nc)?;
        let output_base = ports.outputs.len().checked_sub(nf + COUPLING_OUTPUTS * nc)?;
        let internal = ports.inputs[input_base..].iter().chain(&ports.outputs[output_base..]).all(|p| p.internal);
        internal.then_some(MechanicalPorts { n_flanges: nf, n_couplings: nc, input_base, output_base })
    }

    /// Number of flanges of the block.
    pub fn n_flanges(&self) -> usize {
        self.n_flanges
    }

    /// Shaft angle at flange `f` (rad).
    pub fn angle(&self, u: &[f64], f: usize) -> f64 {
        u[self.input_base + 2 * f]
    }

    /// Shaft speed at flange `f` (rad/s).
    pub fn speed(&self, u: &[f64], f: usize) -> f64 {
        u[self.input_base + 2 * f + 1]
    }

    /// Torque transmitted by coupling `k` from flange `a` to flange `b` (N m); valid at
    /// stage 1, zero while the coupling is released.
    pub fn coupling_torque(&self, u: &[f64], k: usize) -> f64 {
        u[self.input_base + 2 * self.n_flanges + k]
    }

    /// Set the torque the block applies to flange `f` (N m, positive accelerates it).
    pub fn apply_torque(&self, y: &mut [f64], f: usize, torque_nm: f64) {
        y[self.output_base + f] = torque_nm;
    }

    /// Report the state of coupling `k` (stage 0), from the block's current mode.
    pub fn set_coupling(&self, y: &mut [f64], k: usize, state: CouplingState) {
        let base = self.output_base + self.n_flanges + COUPLING_OUTPUTS * k;
        y[base] = if state.engaged { 1.0 } else { 0.0 };
        y[base + 1] = state.efficiency_factor;
        y[base + 2] = state.acceleration;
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
