//! `divide`: the quotient of two inputs.

use blocksim_engine::ports::{Input, Output, PortDecl};
use blocksim_engine::{Block, BlockSpec, BlockType, BuildCtx, Ctx, ModelError, SignalUnit};

pub const SPEC: BlockSpec = BlockSpec {
    type_name: "divide",
    category: "math",
    summary: "Divide one input by another",
    description: "y = in1 / in2. Division by zero follows IEEE arithmetic (inf or NaN). No \
        parameters, states or modes.",
    params: &[],
    inputs: &[PortDecl::input("in1", "dividend").feedthrough(), PortDecl::input("in2", "divisor").feedthrough()],
    outputs: &[PortDecl::output("out", "y = in1 / in2, in in1's unit over in2's")],
    ..BlockSpec::EMPTY
};

pub const TYPE: BlockType = BlockType { spec: &SPEC, build };

const DIVIDEND: Input = Input::named(&SPEC, "in1");
const DIVISOR: Input = Input::named(&SPEC, "in2");
const OUT: Output = Output::named(&SPEC, "out");

#[derive(Clone)]
struct Divide;

fn build(_ctx: &BuildCtx) -> Result<Box<dyn Block>, ModelError> {
    Ok(Box::new(Divide))
}

impl Block for Divide {
    /// The quotient's unit, once both are known.
    fn infer_units(&self, inputs: &[Option<SignalUnit>], outputs: &mut [Option<SignalUnit>]) {
        if let (Some(a), Some(b)) = (inputs[DIVIDEND.index()], inputs[DIVISOR.index()]) {
            outputs[OUT.index()] = a.per(b);
        }
    }
    fn reads_time(&self) -> bool {
        false
    }

    fn outputs(&self, ctx: &Ctx, y: &mut [f64]) {
        y[OUT] = ctx.u[DIVIDEND] / ctx.u[DIVISOR];
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use blocksim_engine::library::build_block;

    #[test]
    fn divides() {
        let b = build_block(&TYPE, "").unwrap_or_else(|e| panic!("{e}"));
        let names: Vec<_> = b.ports(&SPEC).inputs.into_iter().map(|p| (p.name, p.feedthrough)).collect();
        assert_eq!(names, [("in1".to_string(), true), ("in2".to_string(), true)]);
        let mut y = [0.0];
        b.outputs(&Ctx { t: 0.0, x: &[], u: &[7.0, -2.0] }, &mut y);
        assert_eq!(y[0], -3.5);
        b.outputs(&Ctx { t: 0.0, x: &[], u: &[1.0, 0.0] }, &mut y);
        assert_eq!(y[0], f64::INFINITY);
    }
}
