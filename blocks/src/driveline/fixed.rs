//! `fixed`: the ground, a shaft that cannot turn.

use blocksim_engine::mechanics::{CouplingDecl, CouplingKind, CouplingState, FlangeDecl, Mechanics};
use blocksim_engine::ports::{Coupling, CouplingSpec, Flange, FlangeSpec, Output, PortDecl};
use blocksim_engine::{Block, BlockSpec, BlockType, BuildCtx, Ctx, Dim, ModelError};

pub const SPEC: BlockSpec = BlockSpec {
    type_name: "fixed",
    category: "driveline",
    summary: "Ground: holds its shaft at rest",
    description: "Rigid coupling w = 0 on `flange` (a constraint of the network, not a stiff spring). \
        Output: the reaction torque the ground applies to the shaft.",
    outputs: &[PortDecl::output("torque", "reaction torque on the shaft").dim(Dim::TORQUE).stage(1)],
    flanges: &[FlangeSpec { name: "flange", doc: "the shaft it holds" }],
    couplings: &[CouplingSpec { name: "ground", doc: "w = 0, always" }],
    ..BlockSpec::EMPTY
};

const TORQUE: Output = Output::named(&SPEC, "torque");
const FLANGE: Flange = Flange::named(&SPEC, "flange");
const GROUND: Coupling = Coupling::named(&SPEC, "ground");

pub const TYPE: BlockType = BlockType { spec: &SPEC, build };

#[derive(Clone)]
struct Fixed {
    mechanics: Mechanics,
}

fn build(_ctx: &BuildCtx) -> Result<Box<dyn Block>, ModelError> {
    let mechanics = Mechanics {
        flanges: vec![FlangeDecl::new(FLANGE)],
        couplings: vec![CouplingDecl::between(GROUND, CouplingKind::Velocity, FLANGE, None, 1.0)],
        same_shaft: Vec::new(),
    };
    Ok(Box::new(Fixed { mechanics }))
}

impl Block for Fixed {
    fn mechanics(&self) -> Option<Mechanics> {
        Some(self.mechanics.clone())
    }

    fn reads_time(&self) -> bool {
        false
    }

    fn outputs(&self, ctx: &Ctx, y: &mut [f64]) {
        // The coupling takes lambda from the shaft; the ground applies -lambda.
        y[TORQUE] = -ctx.u[GROUND.torque()];
        y[FLANGE.torque()] = 0.0;
        GROUND.set_state(y, CouplingState::ENGAGED);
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
