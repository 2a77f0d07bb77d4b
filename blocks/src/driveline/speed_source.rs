//! `speed_source`: makes a shaft follow a speed set-point.

use blocksim_engine::mechanics::{CouplingDecl, CouplingKind, CouplingState, FlangeDecl, Mechanics};
use blocksim_engine::ports::{Coupling, CouplingSpec, Flange, FlangeSpec, Input, Output, PortDecl};
use blocksim_engine::{Block, BlockSpec, BlockType, Bound, BuildCtx, Ctx, Dim, ModelError, ParamKind, ParamSpec};

pub const SPEC: BlockSpec = BlockSpec {
    type_name: "speed_source",
    category: "driveline",
    summary: "Drive a shaft to follow a speed set-point, with whatever torque it takes",
    description: "A rigid acceleration coupling dw/dt = 2 pi f_c (w_ref - w) on `flange`: the shaft \
        follows w_ref through a first-order filter of corner frequency f_c (as Modelica's \
        Rotational.Sources.Speed with exact = false), and the network solves for the torque that \
        takes, whatever the inertias and loads on the shaft. Output: that torque.",
    params: &[ParamSpec::optional(
        "f_c",
        ParamKind::Scalar(Some(Dim::FREQUENCY)),
        "50 Hz",
        "corner frequency of the speed filter",
    )
    .bounded(Bound::Positive)],
    inputs: &[PortDecl::input("w_ref", "speed set-point").dim(Dim::ANGULAR_SPEED).feedthrough()],
    outputs: &[PortDecl::output("torque", "torque the source applies to the shaft").dim(Dim::TORQUE).stage(1)],
    flanges: &[FlangeSpec { name: "flange", doc: "the driven shaft" }],
    couplings: &[CouplingSpec { name: "drive", doc: "dw/dt = 2 pi f_c (w_ref - w), always" }],
    ..BlockSpec::EMPTY
};

const W_REF: Input = Input::named(&SPEC, "w_ref");
const TORQUE: Output = Output::named(&SPEC, "torque");
const FLANGE: Flange = Flange::named(&SPEC, "flange");
const DRIVE: Coupling = Coupling::named(&SPEC, "drive");

pub const TYPE: BlockType = BlockType { spec: &SPEC, build };

#[derive(Clone)]
struct SpeedSource {
    mechanics: Mechanics,
    bandwidth_rad_s: f64,
}

fn build(ctx: &BuildCtx) -> Result<Box<dyn Block>, ModelError> {
    let f_c = ctx.scalar("f_c")?;
    let mechanics = Mechanics {
        flanges: vec![FlangeDecl::new(FLANGE)],
        couplings: vec![CouplingDecl::between(DRIVE, CouplingKind::Acceleration, FLANGE, None, 1.0)],
        same_shaft: Vec::new(),
    };
    Ok(Box::new(SpeedSource { mechanics, bandwidth_rad_s: 2.0 * std::f64::consts::PI * f_c }))
}

impl Block for SpeedSource {
    fn mechanics(&self) -> Option<Mechanics> {
        Some(self.mechanics.clone())
    }

    fn reads_time(&self) -> bool {
        false
    }

    fn outputs(&self, ctx: &Ctx, y: &mut [f64]) {
        let w = ctx.u[FLANGE.speed()];
        y[TORQUE] = -ctx.u[DRIVE.torque()];
        y[FLANGE.torque()] = 0.0;
        let acceleration = self.bandwidth_rad_s * (ctx.u[W_REF] - w);
        DRIVE.set_state(y, CouplingState { acceleration, ..CouplingState::ENGAGED });
    }
}

#[cfg(test)]
mod tests {
    use super::super::testing::run;

    #[test]
    fn the_shaft_follows_the_set_point_through_the_filter_whatever_the_load() {
        // w' = 2 pi f_c (w_ref - w) from rest: w = w_ref (1 - exp(-2 pi f_c t)); the source
        // supplies J w' plus the 5 N m load.
        let (mem, _) = run(r#"
            [simulation]
            stop_time = "0.05 s"
            solver = { method = "dopri5", rtol = 1e-10, atol = 1e-12 }
            [blocks.body]
            type = "inertia"
            J = "0.5 kg*m^2"
            [blocks.source]
            type = "speed_source"
            f_c = "10 Hz"
            [blocks.set_point]
            type = "constant"
            value = "100 rad/s"
            [blocks.load]
            type = "torque_source"
            [blocks.load_torque]
            type = "constant"
            value = "-5 N*m"
            [connections]
            c = ["source.flange -- body.flange", "load.flange -- body.flange", "set_point.out -> source.w_ref",
                 "load_torque.out -> load.tau"]
        "#);
        let t = *mem.times.last().unwrap();
        let last = mem.rows.last().unwrap();
        let a = 2.0 * std::f64::consts::PI * 10.0;
        let w = 100.0 * (1.0 - (-a * t).exp());
        assert!((last[mem.column("body.w").unwrap()] - w).abs() < 1e-8, "{}", last[mem.column("body.w").unwrap()]);
        let torque = 0.5 * a * (100.0 - w) + 5.0;
        assert!((last[mem.column("source.torque").unwrap()] - torque).abs() < 1e-6);
    }
}
