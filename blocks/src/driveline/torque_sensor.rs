//! `torque_sensor`: the torque passed between two shafts held together.

use blocksim_engine::mechanics::{CouplingDecl, CouplingKind, CouplingState, FlangeDecl, MechanicalPorts, Mechanics};
use blocksim_engine::{Block, BlockSpec, BlockType, BuildCtx, Ctx, Dim, ModelError, Port, PortDoc, Ports};

pub const SPEC: BlockSpec = BlockSpec {
    type_name: "torque_sensor",
    category: "driveline",
    summary: "Measure the torque between two flanges it holds rigidly together",
    description: "Rigid coupling w_a = w_b; output: the constraint torque passed from flange_a to \
        flange_b (positive when a drives b). Ideal: no inertia, no compliance.",
    params: &[],
    inputs: &[],
    outputs: &[PortDoc { name: "torque", doc: "torque from flange_a to flange_b (N m)" }],
};

pub const TYPE: BlockType = BlockType { spec: &SPEC, build };

#[derive(Clone)]
struct TorqueSensor {
    mechanics: Mechanics,
    io: MechanicalPorts,
}

fn build(_ctx: &BuildCtx) -> Result<Box<dyn Block>, ModelError> {
    let mechanics = Mechanics {
        flanges: vec![FlangeDecl::new("flange_a"), FlangeDecl::new("flange_b")],
        couplings: vec![CouplingDecl::between("measure", CouplingKind::Velocity, 0, Some(1), 1.0)],
        same_shaft: Vec::new(),
    };
    let io = MechanicalPorts::new(&mechanics, 0, 1);
    Ok(Box::new(TorqueSensor { mechanics, io }))
}

impl Block for TorqueSensor {
    fn ports(&self) -> Ports {
        self.io.ports(&self.mechanics, Vec::new(), vec![Port::output("torque").with_dim(Some(Dim::TORQUE)).at_stage(1)])
    }

    fn mechanics(&self) -> Option<Mechanics> {
        Some(self.mechanics.clone())
    }

    fn outputs(&self, ctx: &Ctx, y: &mut [f64]) {
        y[0] = self.io.coupling_torque(ctx.u, 0);
        self.io.apply_torque(y, 0, 0.0);
        self.io.apply_torque(y, 1, 0.0);
        self.io.set_coupling(y, 0, CouplingState::ENGAGED);
    }
}

#[cfg(test)]
mod tests {
    use super::super::testing::run;

    #[test]
    fn it_measures_the_torque_that_accelerates_the_far_inertia() {
        // 6 N m on J1 = 1, through the sensor to J2 = 2: both accelerate at 2 rad/s^2 and
        // the sensor passes J2 * 2 = 4 N m.
        let (mem, _) = run(r#"
            [simulation]
            stop_time = "1 s"
            solver = { method = "rk4", step = "10 ms" }
            [blocks.j1]
            type = "inertia"
            J = "1 kg*m^2"
            [blocks.j2]
            type = "inertia"
            J = "2 kg*m^2"
            [blocks.sensor]
            type = "torque_sensor"
            [blocks.drive]
            type = "torque_source"
            [blocks.torque]
            type = "constant"
            value = "6 N*m"
            [connections]
            c = ["drive.flange -- j1.flange", "j1.flange -- sensor.flange_a", "sensor.flange_b -- j2.flange",
                 "torque.out -> drive.tau"]
        "#);
        let last = mem.rows.last().unwrap();
        assert!((last[mem.column("sensor.torque").unwrap()] - 4.0).abs() < 1e-12);
        assert!((last[mem.column("j2.w").unwrap()] - 2.0).abs() < 1e-12);
    }
}
