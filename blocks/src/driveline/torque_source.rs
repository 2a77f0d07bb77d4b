//! `torque_source`: a torque from a signal, applied to a shaft.

use blocksim_engine::mechanics::{FlangeDecl, MechanicalPorts, Mechanics};
use blocksim_engine::{Block, BlockSpec, BlockType, BuildCtx, Ctx, Dim, ModelError, Port, PortDoc, Ports};

pub const SPEC: BlockSpec = BlockSpec {
    type_name: "torque_source",
    category: "driveline",
    summary: "Apply the torque of its input signal to a shaft",
    description: "Torque tau (input, N m) on `flange`, reacted by the ground (its housing is fixed). \
        Positive tau accelerates the shaft in the positive direction. Output: the power it \
        delivers, P = tau w.",
    params: &[],
    inputs: &[PortDoc { name: "tau", doc: "torque (N m)" }],
    outputs: &[PortDoc { name: "power", doc: "delivered power tau w (W)" }],
};

pub const TYPE: BlockType = BlockType { spec: &SPEC, build };

#[derive(Clone)]
struct TorqueSource {
    mechanics: Mechanics,
    io: MechanicalPorts,
}

fn build(_ctx: &BuildCtx) -> Result<Box<dyn Block>, ModelError> {
    let mechanics = Mechanics { flanges: vec![FlangeDecl::new("flange")], ..Default::default() };
    let io = MechanicalPorts::new(&mechanics, 1, 1);
    Ok(Box::new(TorqueSource { mechanics, io }))
}

impl Block for TorqueSource {
    fn ports(&self) -> Ports {
        self.io.ports(
            &self.mechanics,
            vec![Port::input("tau", true).with_dim(Some(Dim::TORQUE))],
            vec![Port::output("power").with_dim(Some(Dim::POWER))],
        )
    }

    fn mechanics(&self) -> Option<Mechanics> {
        Some(self.mechanics.clone())
    }

    fn outputs(&self, ctx: &Ctx, y: &mut [f64]) {
        let tau = ctx.u[0];
        y[0] = tau * self.io.speed(ctx.u, 0);
        self.io.apply_torque(y, 0, tau);
    }
}
