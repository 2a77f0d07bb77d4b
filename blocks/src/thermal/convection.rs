//! `convection`: heat flow from a surface to a fluid at a given temperature (a clutch
//! pack to the transmission oil).

use blocksim_engine::ports::{Input, Output, PortDecl};
use blocksim_engine::{Block, BlockSpec, BlockType, Bound, BuildCtx, Ctx, Dim, ModelError, ParamKind, ParamSpec};

pub const SPEC: BlockSpec = BlockSpec {
    type_name: "convection",
    category: "thermal",
    summary: "Convective heat flow h A (T - T_fluid) from a surface to a fluid",
    description: "Q = h A (T - T_fluid): Newton's law of cooling with the heat transfer \
        coefficient h times the wetted area A given as one conductance G = h A (W/K), and the \
        fluid at the temperature T_fluid. Feed Q back to the `thermal_mass` whose temperature T it reads \
        (its heat_out): the mass then relaxes to T_fluid with the time constant C / G.",
    params: &[
        ParamSpec::required("G", ParamKind::Scalar(Some(Dim::THERMAL_CONDUCTANCE)), "conductance h A (W/K)")
            .bounded(Bound::NonNegative),
        ParamSpec::optional("T_fluid", ParamKind::Scalar(Some(Dim::TEMPERATURE)), "353.15 K", "fluid temperature (K)")
            .bounded(Bound::Positive),
    ],
    inputs: &[PortDecl::input("T", "surface temperature").dim(Dim::TEMPERATURE).feedthrough()],
    outputs: &[PortDecl::output("heat", "heat flow from the surface to the fluid, Q").dim(Dim::POWER)],
    ..BlockSpec::EMPTY
};

pub const TYPE: BlockType = BlockType { spec: &SPEC, build };

const SURFACE_T: Input = Input::named(&SPEC, "T");
const HEAT: Output = Output::named(&SPEC, "heat");

#[derive(Clone)]
struct Convection {
    conductance_w_k: f64,
    fluid_k: f64,
}

fn build(ctx: &BuildCtx) -> Result<Box<dyn Block>, ModelError> {
    Ok(Box::new(Convection { conductance_w_k: ctx.scalar("G")?, fluid_k: ctx.scalar("T_fluid")? }))
}

impl Block for Convection {
    fn reads_time(&self) -> bool {
        false
    }

    fn outputs(&self, ctx: &Ctx, y: &mut [f64]) {
        y[HEAT] = self.conductance_w_k * (ctx.u[SURFACE_T] - self.fluid_k);
    }
}
