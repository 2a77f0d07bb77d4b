//! `speed_sensor`: a shaft's speed and angle as signals.

use blocksim_engine::mechanics::{FlangeDecl, MechanicalPorts, Mechanics};
use blocksim_engine::{Block, BlockSpec, BlockType, BuildCtx, Ctx, Dim, ModelError, Port, PortDoc, Ports};

pub const SPEC: BlockSpec = BlockSpec {
    type_name: "speed_sensor",
    category: "driveline",
    summary: "Measure a shaft's speed and angle",
    description: "w and phi of the shaft at `flange`; ideal (no inertia, no torque). They are \
        states of the network, so a controller may read them without forming an algebraic loop.",
    params: &[],
    inputs: &[],
    outputs: &[PortDoc { name: "w", doc: "speed (rad/s)" }, PortDoc { name: "phi", doc: "angle (rad)" }],
};

pub const TYPE: BlockType = BlockType { spec: &SPEC, build };

#[derive(Clone)]
struct SpeedSensor {
    mechanics: Mechanics,
    io: MechanicalPorts,
}

fn build(_ctx: &BuildCtx) -> Result<Box<dyn Block>, ModelError> {
    let mechanics = Mechanics { flanges: vec![FlangeDecl::new("flange")], ..Default::default() };
    let io = MechanicalPorts::new(&mechanics, 0, 2);
    Ok(Box::new(SpeedSensor { mechanics, io }))
}

impl Block for SpeedSensor {
    fn ports(&self) -> Ports {
        self.io.ports(
            &self.mechanics,
            Vec::new(),
            vec![Port::output("w").with_dim(Some(Dim::ANGULAR_SPEED)), Port::output("phi").with_dim(Some(Dim::ANGLE))],
        )
    }

    fn mechanics(&self) -> Option<Mechanics> {
        Some(self.mechanics.clone())
    }

    fn outputs(&self, ctx: &Ctx, y: &mut [f64]) {
        y[0] = self.io.speed(ctx.u, 0);
        y[1] = self.io.angle(ctx.u, 0);
        self.io.apply_torque(y, 0, 0.0);
    }
}

#[cfg(test)]
mod tests {
    use super::super::testing::run;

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
