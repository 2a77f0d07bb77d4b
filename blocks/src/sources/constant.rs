//! `constant`: a constant signal.

use blocksim_engine::ports::{Output, PortDecl};
use blocksim_engine::{Block, BlockSpec, BlockType, BuildCtx, Ctx, ModelError, ParamKind, ParamSpec, SignalUnit};

pub const SPEC: BlockSpec = BlockSpec {
    type_name: "constant",
    category: "sources",
    summary: "A constant signal",
    description: "y(t) = value for all t. No states, modes or events.",
    params: &[ParamSpec::required("value", ParamKind::Scalar(None), "the output value (any unit, stored in SI)")],
    outputs: &[PortDecl::output("out", "y = value (SI), in the unit it is written in")],
    ..BlockSpec::EMPTY
};

pub const TYPE: BlockType = BlockType { spec: &SPEC, build };

const OUT: Output = Output::named(&SPEC, "out");

#[derive(Clone)]
struct Constant {
    value: f64,
    /// The output's unit: that of the values as written.
    unit: SignalUnit,
}

fn build(ctx: &BuildCtx) -> Result<Box<dyn Block>, ModelError> {
    Ok(Box::new(Constant { value: ctx.scalar("value")?, unit: ctx.unit_of("value")? }))
}

impl Block for Constant {
    /// The output is in the unit its values are written in.
    fn infer_units(&self, _inputs: &[Option<SignalUnit>], outputs: &mut [Option<SignalUnit>]) {
        outputs[OUT.index()] = Some(self.unit);
    }
    fn reads_time(&self) -> bool {
        false
    }

    fn outputs(&self, _ctx: &Ctx, y: &mut [f64]) {
        y[OUT] = self.value;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use blocksim_engine::library::build_block;

    fn built(body: &str) -> Box<dyn Block> {
        build_block(&TYPE, body).unwrap_or_else(|e| panic!("{e}"))
    }
    use blocksim_engine::ModelErrorKind;

    #[test]
    fn outputs_value_at_any_time() {
        let b = built("value = -3.25");
        let ports = b.ports(&SPEC);
        assert_eq!(ports.outputs.len(), 1);
        assert!(ports.inputs.is_empty());
        let mut y = [0.0];
        for t in [0.0, 1.0, 1e6] {
            b.outputs(&Ctx { t, x: &[], u: &[] }, &mut y);
            assert_eq!(y[0], -3.25);
        }
    }

    #[test]
    fn value_is_required() {
        let Err(err) = build_block(&TYPE, "") else { panic!("built without value") };
        assert_eq!(err.kind, ModelErrorKind::MissingParameter);
    }

    #[test]
    fn rejects_non_number() {
        let Err(err) = build_block(&TYPE, "value = true") else { panic!("built with a boolean value") };
        assert_eq!(err.kind, ModelErrorKind::BadValue);
    }
}
