//! `fixed`: the ground, a shaft that cannot turn.

use blocksim_engine::mechanics::{CouplingDecl, CouplingKind, CouplingState, FlangeDecl, MechanicalPorts, Mechanics};
use blocksim_engine::{Block, BlockSpec, BlockType, BuildCtx, Ctx, Dim, ModelError, Port, PortDoc, Ports};

pub const SPEC: BlockSpec = BlockSpec {
    type_name: "fixed",
    category: "driveline",
    summary: "Ground: holds its shaft at rest",
    description: "Rigid coupling w = 0 on `flange` (a constraint of the network, not a stiff spring). \
        Output: the reaction torque the ground applies to the shaft.",
    params: &[],
    inputs: &[],
    outputs: &[PortDoc { name: "torque", doc: "reaction torque on the shaft (N m)" }],
};

pub const TYPE: BlockType = BlockType { spec: &SPEC, build };

#[derive(Clone)]
struct Fixed {
    mechanics: Mechanics,
    io: MechanicalPorts,
}

fn build(_ctx: &BuildCtx) -> Result<Box<dyn Block>, ModelError> {
    let mechanics = Mechanics {
        flanges: vec![FlangeDecl::new("flange")],
        couplings: vec![CouplingDecl::between("ground", CouplingKind::Velocity, 0, None, 1.0)],
        same_shaft: Vec::new(),
    };
    let io = MechanicalPorts::new(&mechanics, 0, 1);
    Ok(Box::new(Fixed { mechanics, io }))
}

impl Block for Fixed {
    fn ports(&self) -> Ports {
        self.io.ports(&self.mechanics, Vec::new(), vec![Port::output("torque").with_dim(Some(Dim::TORQUE)).at_stage(1)])
    }

    fn mechanics(&self) -> Option<Mechanics> {
        Some(self.mechanics.clone())
    }

    fn outputs(&self, ctx: &Ctx, y: &mut [f64]) {
        // The coupling takes lambda from the shaft; the ground applies -lambda.
        y[0] = -self.io.coupling_torque(ctx.u, 0);
        self.io.apply_torque(y, 0, 0.0);
        self.io.set_coupling(y, 0, CouplingState::ENGAGED);
    }
}

#[cfg(test)]
mod tests {
    use super::super::testing::run;

    #[test]
    fn the_ground_holds_its_shaft_and_reports_the_reaction() {
        // A torque on an inertia held by the ground: no motion, reaction = -torque.
        let (mem, _) = run(r#"
            [simulation]
            stop_time = "1 s"
            solver = { method = "rk4", step = "10 ms" }
            [blocks.body]
            type = "inertia"
            J = "2 kg*m^2"
            [blocks.ground]
            type = "fixed"
            [blocks.drive]
            type = "torque_source"
            [blocks.torque]
            type = "constant"
            value = "7 N*m"
            [connections]
            c = ["drive.flange -- body.flange", "body.flange -- ground.flange", "torque.out -> drive.tau"]
        "#);
        let last = mem.rows.last().unwrap();
        assert_eq!(last[mem.column("body.w").unwrap()], 0.0);
        assert!((last[mem.column("ground.torque").unwrap()] + 7.0).abs() < 1e-12);
    }
}
