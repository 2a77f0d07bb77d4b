//! `ramp`: a signal that rises linearly from a start time on.

use blocksim_engine::ports::{Output, PortDecl};
use blocksim_engine::{
    Block, BlockSpec, BlockType, Bound, BuildCtx, Ctx, Dim, EventCtx, ModelError, ParamKind, ParamSpec, SignalUnit,
};

pub const SPEC: BlockSpec = BlockSpec {
    type_name: "ramp",
    category: "sources",
    summary: "A linear ramp starting at a given time",
    description: "y(t) = initial + slope * max(0, t - start_time).\n\
        Modes: waiting (y = initial) / rising (y = initial + slope*(t - start_time)). The kink \
        at start_time is a time event, so no solver step straddles it; the output is computed \
        from the mode. Event iteration (ModeCheck) also sets the mode from t, so a simulation \
        starting after start_time starts rising.",
    params: &[
        ParamSpec::required(
            "slope",
            ParamKind::Scalar(None),
            "rate of rise (output unit per second, e.g. \"4000 N/s\")",
        )
        .bounded(Bound::Finite),
        ParamSpec::optional("start_time", ParamKind::Scalar(Some(Dim::TIME)), "0 s", "time the ramp starts (s)")
            .bounded(Bound::Finite),
        ParamSpec::optional("initial", ParamKind::Scalar(None), "0", "output before start_time (output unit, SI)"),
    ],
    outputs: &[PortDecl::output(
        "out",
        "y = initial + slope*max(0, t - start_time), in slope's unit times s or initial's",
    )],
    ..BlockSpec::EMPTY
};

pub const TYPE: BlockType = BlockType { spec: &SPEC, build };

const OUT: Output = Output::named(&SPEC, "out");

#[derive(Clone)]
struct Ramp {
    slope: f64,
    start_time: f64,
    initial: f64,
    rising: bool,
    /// The output's unit: that of the values as written (`None`: beyond the exponents
    /// units have).
    unit: Option<SignalUnit>,
}

fn build(ctx: &BuildCtx) -> Result<Box<dyn Block>, ModelError> {
    let start_time = ctx.scalar("start_time")?;
    let slope = ctx.scalar("slope")?;
    // The slope's unit times seconds, or, for a bare slope, the initial value's.
    let slope_unit = ctx.unit_of("slope")?;
    let unit = match slope_unit.dim {
        Dim::DIMENSIONLESS => Some(crate::units::of_values(ctx, &["initial"])?),
        _ => slope_unit.times(SignalUnit::of(Dim::TIME)),
    };
    Ok(Box::new(Ramp { slope, start_time, initial: ctx.scalar("initial")?, rising: false, unit }))
}

impl Block for Ramp {
    /// The output is in the unit its values are written in.
    fn infer_units(&self, _inputs: &[Option<SignalUnit>], outputs: &mut [Option<SignalUnit>]) {
        outputs[OUT.index()] = self.unit;
    }
    fn outputs(&self, ctx: &Ctx, y: &mut [f64]) {
        y[OUT] = if self.rising { self.initial + self.slope * (ctx.t - self.start_time) } else { self.initial };
    }

    fn has_modes(&self) -> bool {
        true
    }

    fn on_event(&mut self, ev: &mut EventCtx) {
        let rising = ev.t >= self.start_time;
        if rising != self.rising {
            self.rising = rising;
            ev.changed(if rising { "ramp started" } else { "ramp waiting" });
        }
    }

    fn next_time_event(&self, t: f64) -> Option<f64> {
        (t < self.start_time).then_some(self.start_time)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use blocksim_engine::library::build_block;

    fn built(body: &str) -> Box<dyn Block> {
        build_block(&TYPE, body).unwrap_or_else(|e| panic!("{e}"))
    }
    use blocksim_engine::{EventCause, ModelErrorKind};

    fn out(b: &dyn Block, t: f64) -> f64 {
        let mut y = [f64::NAN];
        b.outputs(&Ctx { t, x: &[], u: &[] }, &mut y);
        y[0]
    }

    fn event(b: &mut dyn Block, t: f64, cause: EventCause) -> bool {
        let mut msgs = Vec::new();
        let mut x = [];
        let mut ev = EventCtx::new(t, cause, &mut x, &[], &mut msgs);
        b.on_event(&mut ev);
        ev.has_changed()
    }

    #[test]
    fn follows_formula_after_start_event() {
        let mut b = built("slope = 3\nstart_time = 2\ninitial = 1");
        assert!(!event(b.as_mut(), 0.0, EventCause::ModeCheck));
        assert_eq!(out(b.as_ref(), 1.0), 1.0);
        assert_eq!(out(b.as_ref(), 2.0), 1.0);
        assert_eq!(b.next_time_event(0.0), Some(2.0));
        assert!(event(b.as_mut(), 2.0, EventCause::TimeEvent));
        assert_eq!(b.next_time_event(2.0), None);
        for t in [2.0, 2.5, 7.0] {
            let want = 1.0 + 3.0 * f64::max(0.0, t - 2.0);
            assert!((out(b.as_ref(), t) - want).abs() < 1e-12, "t = {t}");
        }
    }

    #[test]
    fn starts_rising_when_begun_late() {
        let mut b = built("slope = -2");
        assert!(event(b.as_mut(), 1.5, EventCause::ModeCheck));
        assert_eq!(out(b.as_ref(), 1.5), -3.0);
        assert!(!event(b.as_mut(), 1.5, EventCause::ModeCheck));
    }

    #[test]
    fn slope_is_required() {
        let Err(err) = build_block(&TYPE, "") else { panic!("built without slope") };
        assert_eq!(err.kind, ModelErrorKind::MissingParameter);
    }

    #[test]
    fn rejects_infinite_start() {
        let Err(err) = build_block(&TYPE, "slope = 1\nstart_time = \"-inf\"") else { panic!("accepted -inf") };
        assert!(
            err.message.contains("parameter `start_time` of block `test` must be finite, not -inf"),
            "{}",
            err.message
        );
        let Err(err) = build_block(&TYPE, "slope = \"inf\"") else { panic!("accepted slope = inf") };
        assert!(err.message.contains("parameter `slope` of block `test` must be finite, not inf"), "{}", err.message);
    }

    #[test]
    fn quantities_with_units() {
        let mut b = built("slope = \"4000 N/s\"\nstart_time = \"100 ms\"\ninitial = \"10 N\"");
        assert_eq!(b.next_time_event(0.0), Some(0.1));
        event(b.as_mut(), 0.1, EventCause::TimeEvent);
        assert!((out(b.as_ref(), 0.35) - (10.0 + 4000.0 * 0.25)).abs() < 1e-9);
    }
}
