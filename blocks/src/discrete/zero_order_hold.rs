//! `zero_order_hold`: sample the input periodically and hold it between samples.

use blocksim_engine::ports::{Input, Output, PortDecl};
use blocksim_engine::{
    Block, BlockSpec, BlockType, BuildCtx, Ctx, ModelError, ParamKind, ParamSpec, SampleTime, SignalUnit,
};

pub const SPEC: BlockSpec = BlockSpec {
    type_name: "zero_order_hold",
    category: "discrete",
    summary: "Sample the input every sample time and hold it in between",
    description: "Sample hits at t_k = offset + k * sample_time (k >= 0). At a hit the output latches \
        the input at that instant, y(t) = u(t_k) for t_k <= t < t_(k+1), so the input is direct \
        feedthrough at the hits (and only there). Before the first hit y = initial.",
    params: &[
        super::SAMPLE_TIME,
        super::OFFSET,
        ParamSpec::optional("initial", ParamKind::Scalar(None), "0", "output before the first hit (unit of the input)"),
    ],
    inputs: &[PortDecl::input("in", "u, sampled at the hits").feedthrough()],
    outputs: &[PortDecl::output("out", "y = u at the last hit, in u's unit")],
    ..BlockSpec::EMPTY
};

pub const TYPE: BlockType = BlockType { spec: &SPEC, build };

const IN: Input = Input::named(&SPEC, "in");
const OUT: Output = Output::named(&SPEC, "out");

#[derive(Clone)]
struct ZeroOrderHold {
    sample: SampleTime,
    held: f64,
}

fn build(ctx: &BuildCtx) -> Result<Box<dyn Block>, ModelError> {
    let sample = super::sample_time(ctx)?;
    Ok(Box::new(ZeroOrderHold { sample, held: ctx.scalar("initial")? }))
}

impl Block for ZeroOrderHold {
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

    fn sample_outputs(&mut self, ctx: &Ctx, y: &mut [f64]) {
        self.held = ctx.u[IN];
        y[OUT] = self.held;
    }
}

#[cfg(test)]
mod tests {
    use super::super::test_util::{build, out};
    use super::*;
    use blocksim_engine::library::build_block;
    use blocksim_engine::ModelErrorKind;

    #[test]
    fn latches_at_hits_and_holds_between() {
        let mut b = build(&TYPE, "sample_time = 0.01\noffset = 0.002\ninitial = -1");
        assert_eq!(b.sample_time(), Some(SampleTime { period_s: 0.01, offset_s: 0.002 }));
        assert!(b.ports(&SPEC).inputs[IN.index()].feedthrough);
        assert_eq!(out(b.as_ref(), 0.0, 5.0), -1.0, "initial before the first hit");
        let mut y = [f64::NAN];
        b.sample_outputs(&Ctx { t: 0.002, x: &[], u: &[5.0] }, &mut y);
        assert_eq!(y, [5.0], "latched output at the hit");
        assert_eq!(out(b.as_ref(), 0.007, 9.0), 5.0, "held between hits");
        b.sample_update(&Ctx { t: 0.002, x: &[], u: &[9.0] });
        assert_eq!(out(b.as_ref(), 0.008, 9.0), 5.0, "update does not change the held value");
        b.sample_outputs(&Ctx { t: 0.012, x: &[], u: &[-2.0] }, &mut y);
        assert_eq!(y, [-2.0]);
        assert_eq!(out(b.as_ref(), 0.015, 0.0), -2.0);
    }

    #[test]
    fn default_offset_and_initial() {
        let b = build(&TYPE, "sample_time = 1");
        assert_eq!(b.sample_time(), Some(SampleTime { period_s: 1.0, offset_s: 0.0 }));
        assert_eq!(out(b.as_ref(), 0.0, 3.0), 0.0);
    }

    #[test]
    fn sample_time_with_units() {
        let b = build(&TYPE, "sample_time = \"1 ms\"\noffset = \"0.5 ms\"");
        let Some(st) = b.sample_time() else { panic!("no sample time") };
        assert!((st.period_s - 1e-3).abs() < 1e-15 && (st.offset_s - 5e-4).abs() < 1e-15, "{st:?}");
        let Err(e) = build_block(&TYPE, "sample_time = \"1 kg\"") else { panic!("accepted a mass as sample time") };
        assert_eq!(e.kind, ModelErrorKind::Dimension);
    }

    #[test]
    fn rejects_bad_sample_times() {
        let Err(e) = build_block(&TYPE, "") else { panic!("built without a sample time") };
        assert_eq!(e.kind, ModelErrorKind::MissingParameter);
        for (params, value) in
            [("sample_time = 0", "0"), ("sample_time = -0.1", "-0.1"), ("sample_time = \"inf\"", "inf")]
        {
            let Err(e) = build_block(&TYPE, params) else { panic!("accepted {params}") };
            assert_eq!(e.kind, ModelErrorKind::BadValue);
            assert!(
                e.message.contains(&format!("`sample_time` of block `test` must be > 0, not {value}")),
                "{params}: {}",
                e.message
            );
        }
        let Err(e) = build_block(&TYPE, "sample_time = 1\noffset = -1") else { panic!("accepted a negative offset") };
        assert!(e.message.contains("`offset` of block `test` must be >= 0, not -1"), "{}", e.message);
    }
}
