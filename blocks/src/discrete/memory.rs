//! `memory`: output the input of the previous major step.

use blocksim_engine::ports::{Input, Output, PortDecl};
use blocksim_engine::{Block, BlockSpec, BlockType, BuildCtx, Ctx, ModelError, ParamKind, ParamSpec, SignalUnit};

pub const SPEC: BlockSpec = BlockSpec {
    type_name: "memory",
    category: "discrete",
    summary: "Output the input of the previous major step (one-step delay)",
    description: "y(t) = u(t_p), where t_p is the last major (accepted) step before t; y = initial \
        until the first step is accepted. As Simulink's Memory block, the delay is one solver step, \
        not a fixed time, so the result depends on the step size; it breaks algebraic loops (the \
        input is not direct feedthrough). Use `unit_delay` for a delay of fixed period.",
    params: &[ParamSpec::optional(
        "initial",
        ParamKind::Scalar(None),
        "0",
        "output before the first major step (unit of the input)",
    )],
    inputs: &[PortDecl::input("in", "u, stored after every accepted step")],
    outputs: &[PortDecl::output("out", "y = u at the previous major step, in u's unit")],
    ..BlockSpec::EMPTY
};

pub const TYPE: BlockType = BlockType { spec: &SPEC, build };

const IN: Input = Input::named(&SPEC, "in");
const OUT: Output = Output::named(&SPEC, "out");

#[derive(Clone)]
struct Memory {
    stored: f64,
}

fn build(ctx: &BuildCtx) -> Result<Box<dyn Block>, ModelError> {
    Ok(Box::new(Memory { stored: ctx.scalar("initial")? }))
}

impl Block for Memory {
    /// The output is in the unit of the input.
    fn infer_units(&self, inputs: &[Option<SignalUnit>], outputs: &mut [Option<SignalUnit>]) {
        outputs[OUT.index()] = crate::units::first_known(inputs);
    }
    fn reads_time(&self) -> bool {
        false
    }

    fn outputs(&self, _ctx: &Ctx, y: &mut [f64]) {
        y[OUT] = self.stored;
    }

    fn wants_major_steps(&self) -> bool {
        true
    }

    /// Stores the input; reports a change unless the stored value is bit-for-bit the same.
    fn major_step(&mut self, ctx: &Ctx) -> bool {
        let changed = ctx.u[IN].to_bits() != self.stored.to_bits();
        self.stored = ctx.u[IN];
        changed
    }
}

#[cfg(test)]
mod tests {
    use super::super::test_util::{build, out};
    use super::*;

    #[test]
    fn outputs_previous_major_step_input() {
        let mut b = build(&TYPE, "initial = 4");
        assert!(b.wants_major_steps());
        assert!(!b.ports(&SPEC).inputs[IN.index()].feedthrough);
        assert_eq!(out(b.as_ref(), 0.0, f64::NAN), 4.0);
        assert!(b.major_step(&Ctx { t: 0.1, x: &[], u: &[1.5] }), "new value: output changed");
        assert_eq!(out(b.as_ref(), 0.15, f64::NAN), 1.5);
        assert!(!b.major_step(&Ctx { t: 0.2, x: &[], u: &[1.5] }), "same value: no change");
        assert!(b.major_step(&Ctx { t: 0.3, x: &[], u: &[-2.0] }));
        assert_eq!(out(b.as_ref(), 0.3, f64::NAN), -2.0);
    }

    #[test]
    fn default_initial_is_zero() {
        let b = build(&TYPE, "");
        assert_eq!(out(b.as_ref(), 0.0, 1.0), 0.0);
    }

    #[test]
    fn rejects_non_number_initial() {
        let Err(e) = blocksim_engine::library::build_block(&TYPE, "initial = [1]") else { panic!("accepted an array") };
        assert_eq!(e.kind, blocksim_engine::ModelErrorKind::BadValue);
    }
}
