//! `clock`: simulation time as a signal.

use blocksim_engine::ports::{Output, PortDecl};
use blocksim_engine::{Block, BlockSpec, BlockType, BuildCtx, Ctx, Dim, ModelError};

pub const SPEC: BlockSpec = BlockSpec {
    type_name: "clock",
    category: "sources",
    summary: "The simulation time as a signal",
    description: "y(t) = t, in seconds. No parameters, states, modes or events.",
    params: &[],
    outputs: &[PortDecl::output("out", "y = t").dim(Dim::TIME)],
    ..BlockSpec::EMPTY
};

pub const TYPE: BlockType = BlockType { spec: &SPEC, build };

const OUT: Output = Output::named(&SPEC, "out");

#[derive(Clone)]
struct Clock;

fn build(_ctx: &BuildCtx) -> Result<Box<dyn Block>, ModelError> {
    Ok(Box::new(Clock))
}

impl Block for Clock {
    fn outputs(&self, ctx: &Ctx, y: &mut [f64]) {
        y[OUT] = ctx.t;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use blocksim_engine::library::build_block;

    fn built(body: &str) -> Box<dyn Block> {
        build_block(&TYPE, body).unwrap_or_else(|e| panic!("{e}"))
    }

    #[test]
    fn outputs_time() {
        let b = built("");
        assert_eq!(b.ports(&SPEC).outputs[OUT.index()].dim, Some(Dim::TIME));
        let mut y = [0.0];
        for t in [0.0, 0.125, 42.5] {
            b.outputs(&Ctx { t, x: &[], u: &[] }, &mut y);
            assert_eq!(y[0], t);
        }
    }

    #[test]
    fn has_no_parameters() {
        let Err(err) = build_block(&TYPE, "k = 1") else { panic!("accepted an unknown parameter") };
        assert_eq!(err.kind, blocksim_engine::ModelErrorKind::UnknownParameter);
    }
}
