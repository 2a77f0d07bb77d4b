//! `gain`: multiply the input by a constant.

use blocksim_engine::ports::{Input, Output, PortDecl};
use blocksim_engine::{Block, BlockSpec, BlockType, BuildCtx, Ctx, ModelError, ParamKind, ParamSpec, SignalUnit};

pub const SPEC: BlockSpec = BlockSpec {
    type_name: "gain",
    category: "math",
    summary: "Multiply the input by a constant factor",
    description: "y = k * u",
    params: &[ParamSpec::required("k", ParamKind::Scalar(None), "factor (any unit; out = k * in)")],
    inputs: &[PortDecl::input("in", "u").feedthrough()],
    outputs: &[PortDecl::output("out", "y = k u, in the unit of in times k's")],
    ..BlockSpec::EMPTY
};

pub const TYPE: BlockType = BlockType { spec: &SPEC, build };

const IN: Input = Input::named(&SPEC, "in");
const OUT: Output = Output::named(&SPEC, "out");

#[derive(Clone)]
struct Gain {
    k: f64,
    /// The factor's unit (out = k in).
    k_unit: SignalUnit,
}

fn build(ctx: &BuildCtx) -> Result<Box<dyn Block>, ModelError> {
    Ok(Box::new(Gain { k: ctx.scalar("k")?, k_unit: ctx.unit_of("k")? }))
}

impl Block for Gain {
    /// The output is in the input's unit times the factor's.
    fn infer_units(&self, inputs: &[Option<SignalUnit>], outputs: &mut [Option<SignalUnit>]) {
        outputs[OUT.index()] = inputs[IN.index()].and_then(|u| u.times(self.k_unit));
    }
    fn reads_time(&self) -> bool {
        false
    }

    fn outputs(&self, ctx: &Ctx, y: &mut [f64]) {
        y[OUT] = self.k * ctx.u[IN];
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use blocksim_engine::library::build_block;

    #[test]
    fn multiplies() {
        let b = build_block(&TYPE, "k = 2.5").unwrap();
        assert!(b.ports(&SPEC).inputs[IN.index()].feedthrough);
        let mut y = [0.0];
        b.outputs(&Ctx { t: 0.0, x: &[], u: &[4.0] }, &mut y);
        assert_eq!(y[0], 10.0);
    }

    #[test]
    fn k_is_required() {
        let Err(err) = build_block(&TYPE, "") else { panic!("built without k") };
        assert_eq!(err.kind, blocksim_engine::ModelErrorKind::MissingParameter);
    }
}
