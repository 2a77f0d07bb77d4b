//! `step`: a signal that jumps from one value to another at a given time.

use blocksim_engine::ports::{Output, PortDecl};
use blocksim_engine::{
    Block, BlockSpec, BlockType, Bound, BuildCtx, Ctx, Dim, EventCtx, ModelError, ParamKind, ParamSpec, SignalUnit,
};

pub const SPEC: BlockSpec = BlockSpec {
    type_name: "step",
    category: "sources",
    summary: "Jump from an initial to a final value at a given time",
    description: "y(t) = initial for t < time, y(t) = final for t >= time.\n\
        Modes: before / after. The jump is a time event at `time`, so the solver stops exactly \
        there and the output is recorded on both sides (initial just before, final at and after); \
        the output is computed from the mode, never by comparing t with `time` inside a step. \
        Event iteration (ModeCheck) also sets the mode from t, so a simulation starting at or \
        after `time` starts in mode after.",
    params: &[
        ParamSpec::optional(
            "time",
            ParamKind::Scalar(Some(Dim::TIME)),
            "1 s",
            "step time (s); a step that never happens is a `constant`",
        )
        .bounded(Bound::Finite),
        ParamSpec::optional("initial", ParamKind::Scalar(None), "0", "value before the step (any unit, SI)"),
        ParamSpec::optional(
            "final",
            ParamKind::Scalar(None),
            "1",
            "value from the step time on (same unit as initial)",
        ),
    ],
    outputs: &[PortDecl::output("out", "y = initial before `time`, final from `time` on, in their unit")],
    ..BlockSpec::EMPTY
};

pub const TYPE: BlockType = BlockType { spec: &SPEC, build };

const OUT: Output = Output::named(&SPEC, "out");

#[derive(Clone)]
struct Step {
    time: f64,
    initial: f64,
    final_value: f64,
    after: bool,
    /// The output's unit: that of the values as written.
    unit: SignalUnit,
}

fn build(ctx: &BuildCtx) -> Result<Box<dyn Block>, ModelError> {
    let time = ctx.scalar("time")?;
    let unit = crate::units::of_values(ctx, &["final", "initial"])?;
    Ok(Box::new(Step { time, initial: ctx.scalar("initial")?, final_value: ctx.scalar("final")?, after: false, unit }))
}

impl Block for Step {
    /// The output is in the unit its values are written in.
    fn infer_units(&self, _inputs: &[Option<SignalUnit>], outputs: &mut [Option<SignalUnit>]) {
        outputs[OUT.index()] = Some(self.unit);
    }
    fn reads_time(&self) -> bool {
        false
    }

    fn outputs(&self, _ctx: &Ctx, y: &mut [f64]) {
        y[OUT] = if self.after { self.final_value } else { self.initial };
    }

    fn has_modes(&self) -> bool {
        true
    }

    fn on_event(&mut self, ev: &mut EventCtx) {
        let after = ev.t >= self.time;
        if after != self.after {
            self.after = after;
            ev.changed(if after { "stepped to final value" } else { "back to initial value" });
        }
    }

    fn next_time_event(&self, t: f64) -> Option<f64> {
        (t < self.time).then_some(self.time)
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
    fn jumps_exactly_at_the_time_event() {
        let mut b = built("time = 0.5\ninitial = 2\nfinal = -3");
        assert!(b.has_modes());
        assert!(!event(b.as_mut(), 0.0, EventCause::ModeCheck), "mode before at t = 0 is the initial mode");
        assert_eq!(b.next_time_event(0.0), Some(0.5));
        assert_eq!(b.next_time_event(0.4999), Some(0.5));
        // At the end of the step that reaches the event the mode is still `before`.
        assert_eq!(out(b.as_ref(), 0.5), 2.0);
        assert!(event(b.as_mut(), 0.5, EventCause::TimeEvent));
        assert_eq!(out(b.as_ref(), 0.5), -3.0);
        assert!(!event(b.as_mut(), 0.5, EventCause::ModeCheck), "ModeCheck after the step changes nothing");
        assert_eq!(b.next_time_event(0.5), None, "next event is strictly after t");
        assert_eq!(out(b.as_ref(), 10.0), -3.0);
    }

    #[test]
    fn mode_check_at_start_past_the_step() {
        let mut b = built("time = 1");
        assert!(event(b.as_mut(), 2.0, EventCause::ModeCheck));
        assert_eq!(out(b.as_ref(), 2.0), 1.0);
        assert_eq!(b.next_time_event(2.0), None);
    }

    #[test]
    fn defaults() {
        let mut b = built("");
        assert_eq!(b.next_time_event(0.0), Some(1.0));
        assert_eq!(out(b.as_ref(), 0.0), 0.0);
        event(b.as_mut(), 1.0, EventCause::TimeEvent);
        assert_eq!(out(b.as_ref(), 1.0), 1.0);
    }

    #[test]
    fn step_at_start_time() {
        let mut b = built("time = 0\nfinal = 4");
        assert_eq!(b.next_time_event(-1e-3), Some(0.0));
        assert!(event(b.as_mut(), 0.0, EventCause::ModeCheck));
        assert_eq!(out(b.as_ref(), 0.0), 4.0);
    }

    #[test]
    fn rejects_infinite_time() {
        let Err(err) = build_block(&TYPE, "time = \"inf\"") else { panic!("accepted an infinite step time") };
        assert_eq!(err.kind, ModelErrorKind::BadValue);
        assert!(err.message.contains("parameter `time` of block `test` must be finite, not inf"), "{}", err.message);
        assert!(err.help.as_deref().is_some_and(|h| h.contains("`constant`")), "{:?}", err.help);
    }

    #[test]
    fn rejects_non_number_time() {
        let Err(err) = build_block(&TYPE, "time = [1]") else { panic!("accepted an array") };
        assert_eq!(err.kind, ModelErrorKind::BadValue);
    }

    #[test]
    fn time_with_units() {
        let b = built("time = \"250 ms\"\nfinal = \"3 N*m\"");
        assert_eq!(b.next_time_event(0.0), Some(0.25));
        let Err(err) = build_block(&TYPE, "time = \"2 m\"") else { panic!("accepted a length as time") };
        assert_eq!(err.kind, ModelErrorKind::Dimension);
    }
}
