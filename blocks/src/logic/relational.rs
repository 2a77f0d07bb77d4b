//! `relational`: compare two signals, output 1 or 0.

use super::LastCrossing;
use blocksim_engine::ports::{Input, Output, PortDecl, ZeroCrossing, ZeroCrossingDecl};
use blocksim_engine::{
    Block, BlockSpec, BlockType, BuildCtx, Ctx, Direction, EventCtx, ModelError, ParamKind, ParamSpec, SignalUnit,
};

pub const SPEC: BlockSpec = BlockSpec {
    type_name: "relational",
    category: "logic",
    summary: "Compare two inputs: 1 if the relation holds, else 0",
    description: "y = 1 if (in1 <op> in2) holds, else 0, with <op> one of <, <=, >, >=, ==, !=.\n\
        The result is a mode, fixed during a step: the zero-crossing function in1 - in2 (both \
        directions) locates where it can change, and event iteration (ModeCheck) re-evaluates the \
        relation from the inputs there and at the start. == and != are exact: in continuous time \
        the difference is almost never exactly zero just past a crossing, so == becomes true (and \
        != false) only at an event after which in1 - in2 is exactly 0 (piecewise-constant inputs, \
        a state clamped to a limit). If the loop stops at a crossing with in1 - in2 exactly zero, \
        the block decides as if just past it on the side it crossed to. The inputs are direct feedthrough: the output reflects them \
        at every instant once event iteration has run.",
    params: &[ParamSpec::required(
        "operator",
        ParamKind::Text { choices: &["<", "<=", ">", ">=", "==", "!="] },
        "the relation in1 <op> in2",
    )],
    inputs: &[
        PortDecl::input("in1", "left operand").feedthrough(),
        PortDecl::input("in2", "right operand (unit of in1)").feedthrough(),
    ],
    outputs: &[PortDecl::output("out", "1 if in1 <op> in2, else 0").unit(SignalUnit::NUMBER)],
    zero_crossings: &[ZeroCrossingDecl {
        name: "difference",
        direction: Direction::Both,
        doc: "in1 - in2: the relation may change",
    }],
    ..BlockSpec::EMPTY
};

pub const TYPE: BlockType = BlockType { spec: &SPEC, build };

const IN1: Input = Input::named(&SPEC, "in1");
const IN2: Input = Input::named(&SPEC, "in2");
const OUT: Output = Output::named(&SPEC, "out");
const ZC_DIFFERENCE: ZeroCrossing = ZeroCrossing::named(&SPEC, "difference");

#[derive(Debug, Clone, Copy)]
enum Op {
    Lt,
    Le,
    Gt,
    Ge,
    Eq,
    Ne,
}

impl Op {
    /// Whether `in1 <op> in2` holds, given d = in1 - in2 (for finite values, d < 0 iff
    /// in1 < in2 and d == 0 iff in1 == in2).
    fn holds(self, d: f64) -> bool {
        match self {
            Op::Lt => d < 0.0,
            Op::Le => d <= 0.0,
            Op::Gt => d > 0.0,
            Op::Ge => d >= 0.0,
            Op::Eq => d == 0.0,
            Op::Ne => d != 0.0,
        }
    }
}

#[derive(Clone)]
struct Relational {
    op: Op,
    holds: bool,
    crossing: LastCrossing,
}

fn build(ctx: &BuildCtx) -> Result<Box<dyn Block>, ModelError> {
    let op = match ctx.text("operator")? {
        "<" => Op::Lt,
        "<=" => Op::Le,
        ">" => Op::Gt,
        ">=" => Op::Ge,
        "==" => Op::Eq,
        _ => Op::Ne,
    };
    Ok(Box::new(Relational { op, holds: false, crossing: LastCrossing::default() }))
}

impl Block for Relational {
    fn reads_time(&self) -> bool {
        false
    }

    fn outputs(&self, _ctx: &Ctx, y: &mut [f64]) {
        y[OUT] = if self.holds { 1.0 } else { 0.0 };
    }

    fn zero_crossings(&self, ctx: &Ctx, z: &mut [f64]) {
        z[ZC_DIFFERENCE] = ctx.u[IN1] - ctx.u[IN2];
    }

    fn has_modes(&self) -> bool {
        true
    }

    fn on_event(&mut self, ev: &mut EventCtx) {
        self.crossing.note(ev, ZC_DIFFERENCE);
        let d = ev.u[IN1] - ev.u[IN2];
        // Equal infinities give NaN; compare them directly.
        let d = if d.is_nan() && ev.u[IN1] == ev.u[IN2] { 0.0 } else { self.crossing.side(ev.t, d) };
        let holds = self.op.holds(d);
        if holds != self.holds {
            self.holds = holds;
            ev.changed(if holds { "true" } else { "false" });
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use blocksim_engine::library::build_block;
    use blocksim_engine::{EventCause, ModelErrorKind};

    fn build(op: &str) -> Box<dyn Block> {
        match build_block(&TYPE, &format!("operator = \"{op}\"")) {
            Ok(b) => b,
            Err(e) => panic!("build failed: {}", e.message),
        }
    }

    fn event(b: &mut dyn Block, t: f64, cause: EventCause, u: [f64; 2]) -> bool {
        let mut msgs = Vec::new();
        let mut ev = EventCtx::new(t, cause, &mut [], &u, &mut msgs);
        b.on_event(&mut ev);
        ev.has_changed()
    }

    fn out(b: &dyn Block, u: [f64; 2]) -> f64 {
        let mut y = [f64::NAN];
        b.outputs(&Ctx { t: 0.0, x: &[], u: &u }, &mut y);
        y[0]
    }

    const RISING: EventCause = EventCause::ZeroCrossing { index: ZC_DIFFERENCE, direction: Direction::Rising };
    const FALLING: EventCause = EventCause::ZeroCrossing { index: ZC_DIFFERENCE, direction: Direction::Falling };

    #[test]
    fn greater_switches_at_the_crossing() {
        let mut b = build(">");
        assert!(b.has_modes());
        assert_eq!(SPEC.zero_crossings.len(), 1);
        assert_eq!(SPEC.zero_crossings[ZC_DIFFERENCE.index()].direction, Direction::Both);
        let ports = b.ports(&SPEC);
        assert!(ports.inputs.iter().all(|p| p.feedthrough) && ports.inputs.len() == 2);
        let mut z = [f64::NAN];
        b.zero_crossings(&Ctx { t: 0.0, x: &[], u: &[1.0, 3.5] }, &mut z);
        assert_eq!(z, [-2.5]);
        assert!(!event(b.as_mut(), 0.0, EventCause::ModeCheck, [1.0, 3.5]));
        assert_eq!(out(b.as_ref(), [1.0, 3.5]), 0.0);
        assert_eq!(out(b.as_ref(), [9.0, 3.5]), 0.0, "mode fixed during a step");
        assert!(event(b.as_mut(), 1.0, RISING, [3.5 + 1e-9, 3.5]));
        assert_eq!(out(b.as_ref(), [3.5, 3.5]), 1.0);
        assert!(!event(b.as_mut(), 1.0, EventCause::ModeCheck, [3.5 + 1e-9, 3.5]), "ModeCheck agrees");
        assert!(event(b.as_mut(), 2.0, EventCause::ModeCheck, [3.5, 3.5]), "equal: not greater");
    }

    #[test]
    fn crossing_that_stops_exactly_at_zero_reads_as_just_past() {
        let mut b = build(">");
        assert!(event(b.as_mut(), 1.0, RISING, [2.0, 2.0]), "rising through equality: greater just after");
        assert!(!event(b.as_mut(), 1.0, EventCause::ModeCheck, [2.0, 2.0]), "event iteration keeps it");
        assert_eq!(out(b.as_ref(), [2.0, 2.0]), 1.0);
        let mut b = build(">=");
        event(b.as_mut(), 0.0, EventCause::ModeCheck, [3.0, 2.0]);
        assert!(event(b.as_mut(), 1.0, FALLING, [2.0, 2.0]), "falling through equality: less just after");
        assert!(!event(b.as_mut(), 1.0, EventCause::ModeCheck, [2.0, 2.0]));
        assert_eq!(out(b.as_ref(), [2.0, 2.0]), 0.0);
        assert!(event(b.as_mut(), 1.5, EventCause::ModeCheck, [2.0, 2.0]), "later: exact comparison");
    }

    #[test]
    fn every_operator() {
        for (op, below, equal, above) in [
            ("<", 1.0, 0.0, 0.0),
            ("<=", 1.0, 1.0, 0.0),
            (">", 0.0, 0.0, 1.0),
            (">=", 0.0, 1.0, 1.0),
            ("==", 0.0, 1.0, 0.0),
            ("!=", 1.0, 0.0, 1.0),
        ] {
            let mut b = build(op);
            for (u1, want) in [(1.0, below), (2.0, equal), (3.0, above), (f64::INFINITY, above)] {
                event(b.as_mut(), 0.0, EventCause::ModeCheck, [u1, 2.0]);
                assert_eq!(out(b.as_ref(), [u1, 2.0]), want, "{u1} {op} 2");
            }
            event(b.as_mut(), 0.0, EventCause::ModeCheck, [f64::INFINITY, f64::INFINITY]);
            assert_eq!(out(b.as_ref(), [0.0, 0.0]), equal, "inf {op} inf");
        }
    }

    #[test]
    fn equality_only_when_exactly_equal_after_an_event() {
        let mut b = build("==");
        assert!(!event(b.as_mut(), 1.0, RISING, [2.0 + 1e-12, 2.0]), "just past a crossing: not equal");
        assert!(!event(b.as_mut(), 1.0, RISING, [2.0, 2.0]), "a crossing is never equality");
        assert!(event(b.as_mut(), 2.0, EventCause::ModeCheck, [2.0, 2.0]), "equal inputs at another event");
        assert_eq!(out(b.as_ref(), [2.0, 2.0]), 1.0);
    }

    #[test]
    fn rejects_unknown_operator() {
        let Err(e) = build_block(&TYPE, "operator = \"=>\"") else { panic!("accepted =>") };
        assert_eq!(e.kind, ModelErrorKind::BadValue);
        let Err(e) = build_block(&TYPE, "") else { panic!("built without an operator") };
        assert_eq!(e.kind, ModelErrorKind::MissingParameter);
    }
}
