//! `torque_source`: a torque from a signal, applied to a shaft.

use blocksim_engine::mechanics::{FlangeDecl, Mechanics};
use blocksim_engine::ports::{Flange, FlangeSpec, Input, Output, PortDecl};
use blocksim_engine::{Block, BlockSpec, BlockType, BuildCtx, Ctx, Dim, ModelError};

pub const SPEC: BlockSpec = BlockSpec {
    type_name: "torque_source",
    category: "driveline",
    summary: "Apply the torque of its input signal to a shaft",
    description: "Torque tau (input, N m) on `flange`, reacted by the ground (its housing is fixed). \
        Positive tau accelerates the shaft in the positive direction. Output: the power it \
        delivers, P = tau w.",
    inputs: &[PortDecl::input("tau", "torque on the shaft").dim(Dim::TORQUE).feedthrough()],
    outputs: &[PortDecl::output("power", "delivered power tau w").dim(Dim::POWER)],
    flanges: &[FlangeSpec { name: "flange", doc: "the driven shaft" }],
    ..BlockSpec::EMPTY
};

const TAU: Input = Input::named(&SPEC, "tau");
const POWER: Output = Output::named(&SPEC, "power");
const FLANGE: Flange = Flange::named(&SPEC, "flange");

pub const TYPE: BlockType = BlockType { spec: &SPEC, build };

#[derive(Clone)]
struct TorqueSource {
    mechanics: Mechanics,
}

fn build(_ctx: &BuildCtx) -> Result<Box<dyn Block>, ModelError> {
    let mechanics = Mechanics { flanges: vec![FlangeDecl::new(FLANGE)], ..Default::default() };
    Ok(Box::new(TorqueSource { mechanics }))
}

impl Block for TorqueSource {
    fn mechanics(&self) -> Option<Mechanics> {
        Some(self.mechanics.clone())
    }

    fn reads_time(&self) -> bool {
        false
    }

    fn outputs(&self, ctx: &Ctx, y: &mut [f64]) {
        let tau = ctx.u[TAU];
        y[POWER] = tau * ctx.u[FLANGE.speed()];
        y[FLANGE.torque()] = tau;
    }
}
