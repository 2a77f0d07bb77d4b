//! `tank`: the reservoir (sump) that exhaust and leakage flows return to.

use blocksim_engine::ports::{Output, PortDecl};
use blocksim_engine::{
    Block, BlockSpec, BlockType, Bound, BuildCtx, Ctx, Dim, ModelError, ParamKind, ParamSpec, Partials,
};

pub const SPEC: BlockSpec = BlockSpec {
    type_name: "tank",
    category: "hydraulics",
    summary: "Reservoir at a constant pressure",
    description: "p = pressure: a reservoir large enough that the flows into and out of it do not \
        change its pressure. The default 1 bar is atmospheric in absolute pressures (the \
        convention of seed 000, P_atm = 1 bar); write 0 Pa when the model uses gauge pressures. \
        Static, no states or events.",
    params: &[ParamSpec::optional("pressure", ParamKind::Scalar(Some(Dim::PRESSURE)), "1 bar", "reservoir pressure")
        .bounded(Bound::Finite)],
    inputs: &[],
    outputs: &[PortDecl::output("p", "reservoir pressure").dim(Dim::PRESSURE)],
    ..BlockSpec::EMPTY
};

pub const TYPE: BlockType = BlockType { spec: &SPEC, build };

const P: Output = Output::named(&SPEC, "p");

#[derive(Clone)]
struct Tank {
    pressure_pa: f64,
}

fn build(ctx: &BuildCtx) -> Result<Box<dyn Block>, ModelError> {
    Ok(Box::new(Tank { pressure_pa: ctx.scalar("pressure")? }))
}

impl Block for Tank {
    fn reads_time(&self) -> bool {
        false
    }

    fn outputs(&self, _ctx: &Ctx, y: &mut [f64]) {
        y[P] = self.pressure_pa;
    }

    fn partials(&self, _ctx: &Ctx, _p: &mut Partials) -> bool {
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use blocksim_engine::library::build_block;

    #[test]
    fn outputs_its_pressure() {
        let mut y = [f64::NAN];
        let b = build_block(&TYPE, "").unwrap();
        b.outputs(&Ctx { t: 0.0, x: &[], u: &[] }, &mut y);
        assert_eq!(y[P], 1e5, "default: atmospheric, absolute");
        let b = build_block(&TYPE, "pressure = \"0 Pa\"").unwrap();
        b.outputs(&Ctx { t: 3.0, x: &[], u: &[] }, &mut y);
        assert_eq!(y[P], 0.0);
        assert!(build_block(&TYPE, "pressure = \"-inf\"").is_err());
    }
}
