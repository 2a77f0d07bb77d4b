//! `torque_sensor`: the torque passed between two shafts held together.

use blocksim_engine::mechanics::{CouplingDecl, CouplingKind, CouplingState, FlangeDecl, Mechanics};
use blocksim_engine::ports::{Coupling, CouplingSpec, Flange, FlangeSpec, Output, PortDecl};
use blocksim_engine::{Block, BlockSpec, BlockType, BuildCtx, Ctx, Dim, ModelError};

pub const SPEC: BlockSpec = BlockSpec {
    type_name: "torque_sensor",
    category: "driveline",
    summary: "Measure the torque between two flanges it holds rigidly together",
    description: "Rigid coupling w_a = w_b; output: the constraint torque passed from flange_a to \
        flange_b (positive when a drives b). Ideal: no inertia, no compliance.",
    outputs: &[PortDecl::output("torque", "torque from flange_a to flange_b").dim(Dim::TORQUE).stage(1)],
    flanges: &[
        FlangeSpec { name: "flange_a", doc: "one side of the measured joint" },
        FlangeSpec { name: "flange_b", doc: "the other side" },
    ],
    couplings: &[CouplingSpec { name: "measure", doc: "w_a = w_b, always" }],
    ..BlockSpec::EMPTY
};

const TORQUE: Output = Output::named(&SPEC, "torque");
const FLANGE_A: Flange = Flange::named(&SPEC, "flange_a");
const FLANGE_B: Flange = Flange::named(&SPEC, "flange_b");
const MEASURE: Coupling = Coupling::named(&SPEC, "measure");

pub const TYPE: BlockType = BlockType { spec: &SPEC, build };

#[derive(Clone)]
struct TorqueSensor {
    mechanics: Mechanics,
}

fn build(_ctx: &BuildCtx) -> Result<Box<dyn Block>, ModelError> {
    let mechanics = Mechanics {
        flanges: vec![FlangeDecl::new(FLANGE_A), FlangeDecl::new(FLANGE_B)],
        couplings: vec![CouplingDecl::between(MEASURE, CouplingKind::Velocity, FLANGE_A, Some(FLANGE_B), 1.0)],
        same_shaft: Vec::new(),
    };
    Ok(Box::new(TorqueSensor { mechanics }))
}

impl Block for TorqueSensor {
    fn mechanics(&self) -> Option<Mechanics> {
        Some(self.mechanics.clone())
    }

    fn reads_time(&self) -> bool {
        false
    }

    fn outputs(&self, ctx: &Ctx, y: &mut [f64]) {
        y[TORQUE] = ctx.u[MEASURE.torque()];
        y[FLANGE_A.torque()] = 0.0;
        y[FLANGE_B.torque()] = 0.0;
        MEASURE.set_state(y, CouplingState::ENGAGED);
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
