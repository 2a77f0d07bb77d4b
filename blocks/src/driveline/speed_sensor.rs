//! `speed_sensor`: a shaft's speed and angle as signals.

use blocksim_engine::mechanics::{FlangeDecl, Mechanics};
use blocksim_engine::ports::{Flange, FlangeSpec, Output, PortDecl};
use blocksim_engine::{Block, BlockSpec, BlockType, BuildCtx, Ctx, Dim, ModelError, Ports, SignalUnit};

pub const SPEC: BlockSpec = BlockSpec {
    type_name: "speed_sensor",
    category: "driveline",
    summary: "Measure a shaft's speed and angle",
    description: "w and phi of the shaft at `flange`; ideal (no inertia, no torque). They are \
        states of the network, so a controller may read them without forming an algebraic loop.",
    outputs: &[
        PortDecl::output("w", "the shaft's speed").dim(Dim::ANGULAR_SPEED),
        PortDecl::output("phi", "the shaft's angle (rad)").unit(SignalUnit::RADIAN),
    ],
    flanges: &[FlangeSpec { name: "flange", doc: "the measured shaft" }],
    ..BlockSpec::EMPTY
};

const W: Output = Output::named(&SPEC, "w");
const PHI: Output = Output::named(&SPEC, "phi");
const FLANGE: Flange = Flange::named(&SPEC, "flange");

pub const TYPE: BlockType = BlockType { spec: &SPEC, build };

#[derive(Clone)]
struct SpeedSensor {
    mechanics: Mechanics,
}

fn build(_ctx: &BuildCtx) -> Result<Box<dyn Block>, ModelError> {
    let mechanics = Mechanics { flanges: vec![FlangeDecl::new(FLANGE)], ..Default::default() };
    Ok(Box::new(SpeedSensor { mechanics }))
}

impl Block for SpeedSensor {
    fn mechanics(&self) -> Option<Mechanics> {
        Some(self.mechanics.clone())
    }

    fn reads_time(&self) -> bool {
        false
    }

    /// The flange's speed and angle; its torque is zero, reading nothing.
    fn output_reads(&self, ports: &Ports) -> Option<Vec<Vec<usize>>> {
        Some(ports.output_reads(&[(W, &[FLANGE.speed()]), (PHI, &[FLANGE.angle()]), (FLANGE.torque(), &[])]))
    }

    fn outputs(&self, ctx: &Ctx, y: &mut [f64]) {
        y[W] = ctx.u[FLANGE.speed()];
        y[PHI] = ctx.u[FLANGE.angle()];
        y[FLANGE.torque()] = 0.0;
    }
}

#[cfg(test)]
mod tests {
    use super::super::testing::{assert_output_reads_hold, full_ports, run};
    use super::*;
    use blocksim_engine::library::build_block;

    #[test]
    fn outputs_read_what_they_declare() {
        let block = build_block(&TYPE, "").unwrap_or_else(|e| panic!("{}", e.message));
        let u: Vec<f64> = (0..full_ports(block.as_ref(), &SPEC).inputs.len()).map(|i| 1.0 + i as f64).collect();
        assert_output_reads_hold(block.as_ref(), &SPEC, &[], &u);
    }

    #[test]
    fn it_reads_the_speed_and_angle_of_its_shaft() {
        let (mem, _) = run(r#"
            [simulation]
            stop_time = "2 s"
            solver = { method = "rk4", step = "10 ms" }
            [blocks.body]
            type = "inertia"
            J = "1 kg*m^2"
            w0 = "3 rad/s"
            phi0 = "1 rad"
            [blocks.sensor]
            type = "speed_sensor"
            [connections]
            c = ["body.flange -- sensor.flange"]
        "#);
        let last = mem.rows.last().unwrap();
        assert_eq!(last[mem.column("sensor.w").unwrap()], 3.0);
        assert!((last[mem.column("sensor.phi").unwrap()] - 7.0).abs() < 1e-12);
    }
}
