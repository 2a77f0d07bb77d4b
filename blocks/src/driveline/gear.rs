//! `gear` and `final_drive`: an ideal or lossy fixed ratio between two shafts.

use std::borrow::Cow;

use blocksim_engine::mechanics::{CouplingDecl, CouplingKind, CouplingState, FlangeDecl, Mechanics};
use blocksim_engine::ports::{Coupling, CouplingSpec, Flange, FlangeSpec, Output, PortDecl, ZeroCrossing};
use blocksim_engine::{
    Block, BlockSpec, BlockType, Bound, BuildCtx, Ctx, Dim, Direction, EventCause, EventCtx, ModelError, ParamKind,
    ParamSpec,
};

const DESCRIPTION: &str = "Rigid coupling w_a = i w_b (i = ratio, input speed over output speed): a \
    constraint of the network, so the inertia on flange_b appears on flange_a as J_b / i^2 (seed 000, \
    eq. 1-3: the (J_s1 + J_s2)/i_g^2 terms). The mesh torque lambda leaves flange_a; flange_b gets \
    i eta lambda while power flows from a to b (lambda w_a > 0) and i lambda / eta while it flows back, \
    so the loss (1 - eta) |P_a| or (1/eta - 1) |P_a| is always dissipated. The direction of power flow \
    is a mode (forward / backward) switched at the zero crossing of lambda w_a, as the Modelica \
    LossyGear: the factor never comes from a sign function inside the equations. With eta = 1 the \
    block has no modes. Outputs: mesh torque lambda, output torque, power loss. Backlash: the mesh \
    itself is rigid; for play in the teeth put a `shaft` with `backlash` (and the tooth stiffness as \
    its k) on flange_a, which is the same dead band referred to the input side.";

const PARAMS: &[ParamSpec] = &[
    ParamSpec::required("ratio", ParamKind::Scalar(Some(Dim::DIMENSIONLESS)), "i = w_a / w_b; nonzero")
        .bounded(Bound::Finite),
    ParamSpec::optional("efficiency", ParamKind::Scalar(Some(Dim::DIMENSIONLESS)), "1", "mesh efficiency eta")
        .bounded(Bound::Fraction),
];

pub const SPEC: BlockSpec = BlockSpec {
    type_name: "gear",
    category: "driveline",
    summary: "Fixed gear ratio between two shafts, with mesh efficiency by direction of power flow",
    description: DESCRIPTION,
    params: PARAMS,
    outputs: &[
        PortDecl::output("torque", "torque taken from flange_a").dim(Dim::TORQUE).stage(1),
        PortDecl::output("torque_out", "torque delivered to flange_b").dim(Dim::TORQUE).stage(1),
        PortDecl::output("power_loss", "dissipated power").dim(Dim::POWER).stage(1),
    ],
    flanges: &[
        FlangeSpec { name: "flange_a", doc: "input shaft (w_a = i w_b)" },
        FlangeSpec { name: "flange_b", doc: "output shaft" },
    ],
    couplings: &[CouplingSpec { name: "mesh", doc: "w_a - i w_b = 0, always" }],
    ..BlockSpec::EMPTY
};

/// The same block under the name a driveline layout reads best with: the same ports, so
/// the handles below serve both.
pub const FINAL_DRIVE_SPEC: BlockSpec = BlockSpec {
    type_name: "final_drive",
    summary: "Final drive (axle) reduction: a gear between propeller shaft and wheels",
    ..SPEC
};

const TORQUE: Output = Output::named(&SPEC, "torque");
const TORQUE_OUT: Output = Output::named(&SPEC, "torque_out");
const POWER_LOSS: Output = Output::named(&SPEC, "power_loss");
const FLANGE_A: Flange = Flange::named(&SPEC, "flange_a");
const FLANGE_B: Flange = Flange::named(&SPEC, "flange_b");
const MESH: Coupling = Coupling::named(&SPEC, "mesh");
// Only a lossy gear has it, so it is not declared in the spec.
const ZC_POWER_FLOW: ZeroCrossing = ZeroCrossing::nth(0);

pub const TYPE: BlockType = BlockType { spec: &SPEC, build };
pub const FINAL_DRIVE_TYPE: BlockType = BlockType { spec: &FINAL_DRIVE_SPEC, build };

#[derive(Clone)]
struct Gear {
    mechanics: Mechanics,
    ratio: f64,
    efficiency: f64,
    /// Power flows from flange_a to flange_b.
    forward: bool,
}

fn build(ctx: &BuildCtx) -> Result<Box<dyn Block>, ModelError> {
    let ratio = ctx.scalar("ratio")?;
    if ratio == 0.0 {
        return Err(ctx.error("ratio", "the ratio must be nonzero"));
    }
    let efficiency = ctx.scalar("efficiency")?;
    let mechanics = Mechanics {
        flanges: vec![FlangeDecl::new(FLANGE_A), FlangeDecl::new(FLANGE_B)],
        couplings: vec![CouplingDecl::between(MESH, CouplingKind::Velocity, FLANGE_A, Some(FLANGE_B), ratio)],
        same_shaft: Vec::new(),
    };
    Ok(Box::new(Gear { mechanics, ratio, efficiency, forward: true }))
}

impl Gear {
    fn lossy(&self) -> bool {
        self.efficiency < 1.0
    }

    fn factor(&self) -> f64 {
        if self.forward {
            self.efficiency
        } else {
            1.0 / self.efficiency
        }
    }

    fn input_power(&self, u: &[f64]) -> f64 {
        u[MESH.torque()] * u[FLANGE_A.speed()]
    }
}

impl Block for Gear {
    fn mode_name(&self) -> Option<Cow<'static, str>> {
        self.lossy().then(|| if self.forward { "power forward" } else { "power backward" }.into())
    }

    fn mechanics(&self) -> Option<Mechanics> {
        Some(self.mechanics.clone())
    }

    fn outputs(&self, ctx: &Ctx, y: &mut [f64]) {
        let lambda = ctx.u[MESH.torque()];
        let factor = self.factor();
        y[TORQUE] = lambda;
        y[TORQUE_OUT] = self.ratio * factor * lambda;
        y[POWER_LOSS] = (1.0 - factor) * self.input_power(ctx.u);
        y[FLANGE_A.torque()] = 0.0;
        y[FLANGE_B.torque()] = 0.0;
        MESH.set_state(y, CouplingState { efficiency_factor: factor, ..CouplingState::ENGAGED });
    }

    fn num_zero_crossings(&self) -> usize {
        usize::from(self.lossy())
    }

    fn zero_crossing_direction(&self, _index: usize) -> Direction {
        Direction::Falling
    }

    fn zero_crossing_name(&self, _index: usize) -> Option<String> {
        Some("power_flow".into())
    }

    /// The power in the direction of the current mode: it falls through zero when the
    /// flow reverses, whichever way it went before (a direction is fixed per function).
    fn zero_crossings(&self, ctx: &Ctx, z: &mut [f64]) {
        let power = self.input_power(ctx.u);
        z[ZC_POWER_FLOW] = if self.forward { power } else { -power };
    }

    fn has_modes(&self) -> bool {
        self.lossy()
    }

    fn on_event(&mut self, ev: &mut EventCtx) {
        let power = self.input_power(ev.u);
        let forward = match ev.cause {
            EventCause::ZeroCrossing { .. } => !self.forward,
            // Keep the mode where the power is (about) zero: both factors then agree.
            _ if power.abs() <= f64::EPSILON * (1.0 + ev.u[MESH.torque()].abs()) => self.forward,
            _ => power > 0.0,
        };
        if forward != self.forward {
            self.forward = forward;
            ev.changed(if forward { "power flows forward (a -> b)" } else { "power flows backward (b -> a)" });
        }
    }
}
