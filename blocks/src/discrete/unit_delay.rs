//! `unit_delay`: delay the input by one sample period.

use blocksim_engine::ports::{Input, Output, PortDecl};
use blocksim_engine::{
    Block, BlockSpec, BlockType, BuildCtx, Ctx, ModelError, ParamKind, ParamSpec, SampleTime, SignalUnit,
};

pub const SPEC: BlockSpec = BlockSpec {
    type_name: "unit_delay",
    category: "discrete",
    summary: "Delay the input by one sample period (1/z)",
    description: "Sample hits at t_k = offset + k * sample_time (k >= 0). y[k] = x[k], x[k+1] = u[k], \
        x[0] = initial: at a hit the output latches the state, then (after every block's output \
        at that hit) the state takes the input. Between hits y holds the latched x[k], so \
        y(t) = u(t_(k-1)) for t_k <= t < t_(k+1), and y = initial up to the second hit. The \
        output never depends on the input at the same instant, so the input is not direct \
        feedthrough and a unit delay breaks an algebraic loop.",
    params: &[
        super::SAMPLE_TIME,
        super::OFFSET,
        ParamSpec::optional(
            "initial",
            ParamKind::Scalar(None),
            "0",
            "x[0]: output up to the second hit (unit of the input)",
        ),
    ],
    inputs: &[PortDecl::input("in", "u[k], stored at each hit")],
    outputs: &[PortDecl::output("out", "y[k] = u[k-1], in u's unit")],
    ..BlockSpec::EMPTY
};

pub const TYPE: BlockType = BlockType { spec: &SPEC, build };

const IN: Input = Input::named(&SPEC, "in");
const OUT: Output = Output::named(&SPEC, "out");

#[derive(Clone)]
struct UnitDelay {
    sample: SampleTime,
    /// x[k+1]: the input stored at the last hit, shown from the next hit on.
    state: f64,
    /// y[k] = x[k], latched at the last hit and held until the next one.
    held: f64,
}

fn build(ctx: &BuildCtx) -> Result<Box<dyn Block>, ModelError> {
    let sample = super::sample_time(ctx)?;
    let initial = ctx.scalar("initial")?;
    Ok(Box::new(UnitDelay { sample, state: initial, held: initial }))
}

impl Block for UnitDelay {
    /// The output is in the unit of the input.
    fn infer_units(&self, inputs: &[Option<SignalUnit>], outputs: &mut [Option<SignalUnit>]) {
        outputs[OUT.index()] = crate::units::first_known(inputs);
    }
    fn reads_time(&self) -> bool {
        false
    }

    fn outputs(&self, _ctx: &Ctx, y: &mut [f64]) {
        y[OUT] = self.held;
    }

    fn sample_time(&self) -> Option<SampleTime> {
        Some(self.sample)
    }

    fn sample_outputs(&mut self, _ctx: &Ctx, y: &mut [f64]) {
        self.held = self.state;
        y[OUT] = self.held;
    }

    fn sample_update(&mut self, ctx: &Ctx) {
        self.state = ctx.u[IN];
    }
}

#[cfg(test)]
mod tests {
    use super::super::test_util::{build, out};
    use super::*;
    use blocksim_engine::library::build_block;
    use blocksim_engine::ModelErrorKind;

    fn hit(b: &mut dyn Block, t: f64, u: f64) -> f64 {
        let mut y = [f64::NAN];
        // Non-feedthrough: the output at the hit must not see this hit's input.
        b.sample_outputs(&Ctx { t, x: &[], u: &[f64::NAN] }, &mut y);
        b.sample_update(&Ctx { t, x: &[], u: &[u] });
        y[0]
    }

    #[test]
    fn delays_by_one_sample() {
        let mut b = build(&TYPE, "sample_time = 0.5\noffset = 0\ninitial = 7");
        assert!(!b.ports(&SPEC).inputs[IN.index()].feedthrough);
        assert_eq!(b.sample_time(), Some(SampleTime { period_s: 0.5, offset_s: 0.0 }));
        assert_eq!(out(b.as_ref(), 0.0, f64::NAN), 7.0, "before the first hit: initial");
        assert_eq!(hit(b.as_mut(), 0.0, 1.0), 7.0, "y[0] = initial");
        assert_eq!(out(b.as_ref(), 0.25, f64::NAN), 7.0, "y[0] held until the next hit, after the update");
        assert_eq!(hit(b.as_mut(), 0.5, 2.0), 1.0, "y[1] = u[0]");
        assert_eq!(out(b.as_ref(), 0.75, f64::NAN), 1.0);
        assert_eq!(hit(b.as_mut(), 1.0, 3.0), 2.0, "y[2] = u[1]");
        assert_eq!(out(b.as_ref(), 1.2, f64::NAN), 2.0);
    }

    #[test]
    fn rejects_bad_sample_time() {
        let Err(e) = build_block(&TYPE, "sample_time = 0") else { panic!("accepted a zero sample time") };
        assert_eq!(e.kind, ModelErrorKind::BadValue);
        assert!(e.message.contains("`sample_time` of block `test` must be > 0, not 0"), "{}", e.message);
        let Err(e) = build_block(&TYPE, "sample_time = 1\noffset = \"inf\"") else {
            panic!("accepted an infinite offset")
        };
        assert!(e.message.contains("`offset` of block `test` must be >= 0, not inf"), "{}", e.message);
    }
}
