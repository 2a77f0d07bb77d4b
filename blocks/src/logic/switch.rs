//! `switch`: pass one of two inputs, chosen by a control signal.

use super::LastCrossing;
use blocksim_engine::ports::{Input, Output, PortDecl, ZeroCrossing, ZeroCrossingDecl};
use blocksim_engine::{
    Block, BlockSpec, BlockType, Bound, BuildCtx, Ctx, Direction, EventCtx, ModelError, ParamKind, ParamSpec,
    SignalUnit,
};

pub const SPEC: BlockSpec = BlockSpec {
    type_name: "switch",
    category: "logic",
    summary: "Pass in1 while the control satisfies the criterion, else in2",
    description: "y = in1 if the condition holds, else in2, with the condition control >= threshold, \
        control > threshold or control != 0 (criterion; threshold is not used with != 0), as \
        Simulink's Switch.\n\
        The condition is a mode, fixed during a step: the zero-crossing function control - threshold \
        (control for != 0; both directions) locates where it can change and event iteration \
        (ModeCheck) re-evaluates it from the control there, at other events and at the start; \
        the output follows the selected input continuously. With != 0 the condition changes only \
        where the control is exactly zero after an event. If the loop stops at a crossing with \
        control - threshold exactly zero, the block decides as if just past it on the side it \
        crossed to. All three inputs are direct \
        feedthrough (the control through the mode, once event iteration has run).",
    params: &[
        ParamSpec::optional(
            "criterion",
            ParamKind::Text { choices: &[">=", ">", "!=0"] },
            ">=",
            "condition on the control that selects in1",
        ),
        ParamSpec::optional("threshold", ParamKind::Scalar(None), "0", "threshold for >= and > (unit of the control)")
            .bounded(Bound::Finite),
    ],
    inputs: &[
        PortDecl::input("in1", "passed while the condition holds").feedthrough(),
        PortDecl::input("control", "selects the input (any unit)").feedthrough(),
        PortDecl::input("in2", "passed otherwise (unit of in1)").feedthrough(),
    ],
    outputs: &[PortDecl::output("out", "in1 or in2, in their unit")],
    zero_crossings: &[ZeroCrossingDecl {
        name: "control",
        direction: Direction::Both,
        doc: "control - threshold (control for != 0): the condition may change",
    }],
    ..BlockSpec::EMPTY
};

pub const TYPE: BlockType = BlockType { spec: &SPEC, build };

const IN1: Input = Input::named(&SPEC, "in1");
const CONTROL: Input = Input::named(&SPEC, "control");
const IN2: Input = Input::named(&SPEC, "in2");
const OUT: Output = Output::named(&SPEC, "out");
const ZC_CONTROL: ZeroCrossing = ZeroCrossing::named(&SPEC, "control");

#[derive(Debug, Clone, Copy)]
enum Criterion {
    AtLeast,
    Above,
    NonZero,
}

#[derive(Clone)]
struct Switch {
    criterion: Criterion,
    /// 0 for != 0.
    threshold: f64,
    pass_in1: bool,
    crossing: LastCrossing,
}

fn build(ctx: &BuildCtx) -> Result<Box<dyn Block>, ModelError> {
    let criterion = match ctx.text("criterion")? {
        ">=" => Criterion::AtLeast,
        ">" => Criterion::Above,
        _ => Criterion::NonZero,
    };
    let threshold = ctx.scalar("threshold")?;
    if matches!(criterion, Criterion::NonZero) && ctx.is_set("threshold") {
        return Err(
            ctx.error("threshold", "criterion \"!=0\" does not use a threshold; remove it or use \">=\" / \">\"")
        );
    }
    Ok(Box::new(Switch { criterion, threshold, pass_in1: false, crossing: LastCrossing::default() }))
}

impl Switch {
    /// The condition, given z = control - threshold.
    fn condition(&self, z: f64) -> bool {
        match self.criterion {
            Criterion::AtLeast => z >= 0.0,
            Criterion::Above => z > 0.0,
            Criterion::NonZero => z != 0.0,
        }
    }
}

impl Block for Switch {
    /// The output is in the unit of the inputs it passes (the control's is its own).
    fn infer_units(&self, inputs: &[Option<SignalUnit>], outputs: &mut [Option<SignalUnit>]) {
        outputs[OUT.index()] = inputs[IN1.index()].or(inputs[IN2.index()]);
    }
    fn reads_time(&self) -> bool {
        false
    }

    fn outputs(&self, ctx: &Ctx, y: &mut [f64]) {
        y[OUT] = if self.pass_in1 { ctx.u[IN1] } else { ctx.u[IN2] };
    }

    fn zero_crossings(&self, ctx: &Ctx, z: &mut [f64]) {
        z[ZC_CONTROL] = ctx.u[CONTROL] - self.threshold;
    }

    fn has_modes(&self) -> bool {
        true
    }

    fn on_event(&mut self, ev: &mut EventCtx) {
        self.crossing.note(ev, ZC_CONTROL);
        let pass_in1 = self.condition(self.crossing.side(ev.t, ev.u[CONTROL] - self.threshold));
        if pass_in1 != self.pass_in1 {
            self.pass_in1 = pass_in1;
            ev.changed(if pass_in1 { "passing in1" } else { "passing in2" });
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use blocksim_engine::library::build_block;
    use blocksim_engine::{EventCause, ModelErrorKind};

    fn build(params: &str) -> Box<dyn Block> {
        match build_block(&TYPE, params) {
            Ok(b) => b,
            Err(e) => panic!("build failed: {}", e.message),
        }
    }

    fn event(b: &mut dyn Block, cause: EventCause, control: f64) -> (bool, Vec<String>) {
        let mut msgs = Vec::new();
        let u = [10.0, control, 20.0];
        let mut ev = EventCtx::new(0.0, cause, &mut [], &u, &mut msgs);
        b.on_event(&mut ev);
        let changed = ev.has_changed();
        (changed, msgs)
    }

    fn out(b: &dyn Block, control: f64) -> f64 {
        let mut y = [f64::NAN];
        b.outputs(&Ctx { t: 0.0, x: &[], u: &[10.0, control, 20.0] }, &mut y);
        y[0]
    }

    fn zc(b: &dyn Block, control: f64) -> f64 {
        let mut z = [f64::NAN];
        b.zero_crossings(&Ctx { t: 0.0, x: &[], u: &[10.0, control, 20.0] }, &mut z);
        z[0]
    }

    #[test]
    fn at_least_threshold() {
        let mut b = build("threshold = 2");
        let names: Vec<_> = b.ports(&SPEC).inputs.iter().map(|p| (p.name.clone(), p.feedthrough)).collect();
        assert_eq!(names, [("in1".to_string(), true), ("control".to_string(), true), ("in2".to_string(), true)]);
        assert!(b.has_modes());
        assert_eq!(SPEC.zero_crossings.len(), 1);
        assert_eq!(SPEC.zero_crossings[ZC_CONTROL.index()].direction, Direction::Both);
        assert_eq!(zc(b.as_ref(), 0.5), -1.5);
        assert!(!event(b.as_mut(), EventCause::ModeCheck, 0.5).0);
        assert_eq!(out(b.as_ref(), 0.5), 20.0);
        assert_eq!(out(b.as_ref(), 3.0), 20.0, "mode fixed during a step");
        let (changed, msgs) = event(b.as_mut(), EventCause::ModeCheck, 2.0);
        assert!(changed, "control == threshold satisfies >=");
        assert_eq!(msgs, vec!["passing in1".to_string()]);
        assert_eq!(out(b.as_ref(), 2.0), 10.0);
        let crossing = EventCause::ZeroCrossing { index: ZC_CONTROL, direction: Direction::Falling };
        assert!(event(b.as_mut(), crossing, 2.0 - 1e-9).0);
        assert_eq!(out(b.as_ref(), 1.9), 20.0);
    }

    #[test]
    fn crossing_that_stops_exactly_at_the_threshold() {
        let mut b = build("threshold = 2");
        event(b.as_mut(), EventCause::ModeCheck, 3.0);
        assert_eq!(out(b.as_ref(), 3.0), 10.0);
        let falling = EventCause::ZeroCrossing { index: ZC_CONTROL, direction: Direction::Falling };
        assert!(event(b.as_mut(), falling, 2.0).0, "falling through the threshold: below it just after");
        assert!(!event(b.as_mut(), EventCause::ModeCheck, 2.0).0, "event iteration at that instant keeps it");
        assert_eq!(out(b.as_ref(), 2.0), 20.0);
    }

    #[test]
    fn strictly_above_and_nonzero() {
        let mut b = build("criterion = \">\"\nthreshold = 2");
        assert!(!event(b.as_mut(), EventCause::ModeCheck, 2.0).0, "equal is not above");
        assert!(event(b.as_mut(), EventCause::ModeCheck, 2.1).0);
        assert_eq!(out(b.as_ref(), 2.1), 10.0);

        let mut b = build("criterion = \"!=0\"");
        assert_eq!(zc(b.as_ref(), -0.5), -0.5);
        assert!(event(b.as_mut(), EventCause::ModeCheck, -0.5).0, "negative is nonzero");
        assert_eq!(out(b.as_ref(), -0.5), 10.0);
        assert!(event(b.as_mut(), EventCause::ModeCheck, 0.0).0);
        assert_eq!(out(b.as_ref(), 0.0), 20.0);
    }

    #[test]
    fn rejects_bad_parameters() {
        let Err(e) = build_block(&TYPE, "criterion = \"<\"") else { panic!("accepted <") };
        assert_eq!(e.kind, ModelErrorKind::BadValue);
        let Err(e) = build_block(&TYPE, "criterion = \"!=0\"\nthreshold = 1") else {
            panic!("accepted an unused threshold")
        };
        assert!(e.message.contains("does not use a threshold"), "{}", e.message);
        let Err(e) = build_block(&TYPE, "threshold = \"-inf\"") else { panic!("accepted an infinite threshold") };
        assert!(e.message.contains("parameter `threshold` of block `test` must be finite, not -inf"), "{}", e.message);
    }
}
