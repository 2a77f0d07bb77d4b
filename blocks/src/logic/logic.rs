//! `logic`: a logical operator over inputs read as booleans (nonzero = true).

use super::LastCrossing;
use blocksim_engine::ports::{Input, Output, PortDecl, ZeroCrossing};
use blocksim_engine::{
    Block, BlockSpec, BlockType, Bound, BuildCtx, Ctx, Direction, EventCtx, ModelError, ParamKind, ParamSpec, Port,
    Ports, SignalUnit,
};

/// Upper bound on `inputs`, so a typo cannot allocate millions of ports.
const MAX_INPUTS: i64 = 1024;

pub const SPEC: BlockSpec = BlockSpec {
    type_name: "logic",
    category: "logic",
    summary: "Logical operator over boolean inputs: 1 if true, else 0",
    description: "Each input is true when nonzero (as Simulink's Logical Operator). y = 1 if the \
        operator holds, else 0: and = all true, or = any true, xor = an odd number true, \
        nand = not and, nor = not or, not = the single input false.\n\
        The truth value of each input is a latched mode, fixed during a step; zero-crossing \
        function i is u_i (both directions), so the solver stops where an input passes through \
        zero and event iteration (ModeCheck) re-latches every input there, at other events and \
        at the start. Because nonzero is true, an input changes truth only where it is exactly \
        zero after an event (the usual case for boolean signals from other logic blocks), and an \
        input that the loop stops exactly at zero at its own crossing counts as just past it \
        (true). The \
        inputs are direct feedthrough: the output reflects them once event iteration has run.",
    params: &[
        ParamSpec::required(
            "operator",
            ParamKind::Text { choices: &["and", "or", "xor", "not", "nand", "nor"] },
            "the logical operator",
        ),
        ParamSpec::optional("inputs", ParamKind::Integer, "2", "number of inputs; not takes exactly 1 (its default)")
            .bounded(Bound::Between(1.0, MAX_INPUTS as f64)),
    ],
    inputs: &[PortDecl::input("in1..inN", "boolean inputs, nonzero = true (`in` when N = 1)").feedthrough()],
    outputs: &[PortDecl::output("out", "1 if the operator holds, else 0").unit(SignalUnit::NUMBER)],
    ..BlockSpec::EMPTY
};

pub const TYPE: BlockType = BlockType { spec: &SPEC, build };

/// The declared pattern of the inputs.
const INPUT_PATTERN: usize = 0;
const OUT: Output = Output::named(&SPEC, "out");

#[derive(Debug, Clone, Copy, PartialEq)]
enum Op {
    And,
    Or,
    Xor,
    Not,
    Nand,
    Nor,
}

#[derive(Clone)]
struct Logic {
    op: Op,
    /// Truth of each input, latched at events. Re-latching an input is reported as a
    /// change only when it changes the output, the only thing other blocks see.
    latched: Vec<bool>,
    result: bool,
    /// Last crossing of each input.
    crossings: Vec<LastCrossing>,
}

fn build(ctx: &BuildCtx) -> Result<Box<dyn Block>, ModelError> {
    let op = match ctx.text("operator")? {
        "and" => Op::And,
        "or" => Op::Or,
        "xor" => Op::Xor,
        "not" => Op::Not,
        "nand" => Op::Nand,
        _ => Op::Nor,
    };
    let n = if op == Op::Not && !ctx.is_set("inputs") { 1 } else { ctx.integer("inputs")? };
    if op == Op::Not && n != 1 {
        return Err(ctx.error("inputs", format!("`not` takes exactly 1 input, not {n}")));
    }
    let latched = vec![false; n as usize];
    let result = evaluate(op, &latched);
    let crossings = vec![LastCrossing::default(); n as usize];
    Ok(Box::new(Logic { op, latched, result, crossings }))
}

fn evaluate(op: Op, inputs: &[bool]) -> bool {
    let all = inputs.iter().all(|&b| b);
    let any = inputs.iter().any(|&b| b);
    match op {
        Op::And => all,
        Op::Or => any,
        Op::Xor => inputs.iter().filter(|&&b| b).count() % 2 == 1,
        Op::Not | Op::Nor => !any,
        Op::Nand => !all,
    }
}

impl Block for Logic {
    fn ports(&self, spec: &BlockSpec) -> Ports {
        let n = self.latched.len();
        Ports { inputs: Port::numbered(&spec.inputs[INPUT_PATTERN], n), ..Ports::declared(spec) }
    }

    fn reads_time(&self) -> bool {
        false
    }

    fn outputs(&self, _ctx: &Ctx, y: &mut [f64]) {
        y[OUT] = if self.result { 1.0 } else { 0.0 };
    }

    fn num_zero_crossings(&self) -> usize {
        self.latched.len()
    }

    fn zero_crossing_direction(&self, _index: usize) -> Direction {
        Direction::Both
    }

    /// Function i is input i: named as its port.
    fn zero_crossing_name(&self, index: usize) -> Option<String> {
        let n = self.latched.len();
        (index < n).then(|| if n == 1 { "in".to_string() } else { format!("in{}", index + 1) })
    }

    fn zero_crossings(&self, ctx: &Ctx, z: &mut [f64]) {
        z.copy_from_slice(&ctx.u[..z.len()]);
    }

    fn has_modes(&self) -> bool {
        true
    }

    fn on_event(&mut self, ev: &mut EventCtx) {
        for (i, (latched, crossing)) in self.latched.iter_mut().zip(&mut self.crossings).enumerate() {
            crossing.note(ev, ZeroCrossing::nth(i));
            *latched = crossing.side(ev.t, ev.u[Input::nth(i)]) != 0.0;
        }
        let result = evaluate(self.op, &self.latched);
        if result != self.result {
            self.result = result;
            ev.changed(if result { "true" } else { "false" });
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

    fn event(b: &mut dyn Block, cause: EventCause, u: &[f64]) -> (bool, Vec<String>) {
        let mut msgs = Vec::new();
        let mut ev = EventCtx::new(0.0, cause, &mut [], u, &mut msgs);
        b.on_event(&mut ev);
        let changed = ev.has_changed();
        (changed, msgs)
    }

    fn out(b: &dyn Block) -> f64 {
        let mut y = [f64::NAN];
        b.outputs(&Ctx { t: 0.0, x: &[], u: &[f64::NAN; 3] }, &mut y);
        y[0]
    }

    #[test]
    fn truth_tables() {
        for (op, want) in [
            ("and", [0.0, 0.0, 0.0, 1.0]),
            ("or", [0.0, 1.0, 1.0, 1.0]),
            ("xor", [0.0, 1.0, 1.0, 0.0]),
            ("nand", [1.0, 1.0, 1.0, 0.0]),
            ("nor", [1.0, 0.0, 0.0, 0.0]),
        ] {
            let mut b = build(&format!("operator = \"{op}\""));
            for (k, u) in [[0.0, 0.0], [0.0, -2.5], [0.1, 0.0], [3.0, -1.0]].iter().enumerate() {
                event(b.as_mut(), EventCause::ModeCheck, u);
                assert_eq!(out(b.as_ref()), want[k], "{op} {u:?}");
            }
        }
    }

    #[test]
    fn xor_is_odd_parity() {
        let mut b = build("operator = \"xor\"\ninputs = 3");
        let names: Vec<_> = b.ports(&SPEC).inputs.iter().map(|p| (p.name.clone(), p.feedthrough)).collect();
        assert_eq!(names, [("in1".to_string(), true), ("in2".to_string(), true), ("in3".to_string(), true)]);
        event(b.as_mut(), EventCause::ModeCheck, &[1.0, 1.0, 1.0]);
        assert_eq!(out(b.as_ref()), 1.0);
        event(b.as_mut(), EventCause::ModeCheck, &[1.0, 0.0, 1.0]);
        assert_eq!(out(b.as_ref()), 0.0);
    }

    #[test]
    fn not_has_one_input_named_in() {
        let mut b = build("operator = \"not\"");
        assert_eq!(b.ports(&SPEC).inputs, vec![Port::input("in", true)]);
        assert_eq!(out(b.as_ref()), 1.0, "latched false before any event");
        let (changed, msgs) = event(b.as_mut(), EventCause::ModeCheck, &[2.0]);
        assert!(changed);
        assert_eq!(msgs, vec!["false".to_string()]);
        assert_eq!(out(b.as_ref()), 0.0);
        assert!(!event(b.as_mut(), EventCause::ModeCheck, &[-2.0]).0, "nonzero either sign is true");
    }

    #[test]
    fn zero_crossings_per_input_and_latching() {
        let mut b = build("operator = \"and\"");
        assert!(b.has_modes());
        assert_eq!(b.num_zero_crossings(), 2);
        assert_eq!(b.zero_crossing_direction(1), Direction::Both);
        let names: Vec<_> = (0..2).map(|i| b.zero_crossing_name(i).unwrap()).collect();
        assert_eq!(names, ["in1", "in2"], "as the ports");
        let three = build("operator = \"xor\"\ninputs = 3");
        let names: Vec<_> = (0..3).map(|i| three.zero_crossing_name(i).unwrap()).collect();
        assert_eq!(names, ["in1", "in2", "in3"]);
        assert_eq!(build("operator = \"not\"").zero_crossing_name(0).as_deref(), Some("in"));
        let mut z = [f64::NAN; 2];
        b.zero_crossings(&Ctx { t: 0.0, x: &[], u: &[0.5, -0.25] }, &mut z);
        assert_eq!(z, [0.5, -0.25]);
        let (changed, _) = event(b.as_mut(), EventCause::ModeCheck, &[1.0, 0.0]);
        assert!(!changed, "in1 latched true, but the output stays 0");
        assert_eq!(out(b.as_ref()), 0.0);
        let crossing = EventCause::ZeroCrossing { index: ZeroCrossing::nth(1), direction: Direction::Rising };
        let (changed, msgs) = event(b.as_mut(), crossing, &[1.0, 1e-9]);
        assert!(changed);
        assert_eq!(msgs, vec!["true".to_string()]);
        assert_eq!(out(b.as_ref()), 1.0);
        assert!(!event(b.as_mut(), EventCause::ModeCheck, &[1.0, 1e-9]).0);
    }

    #[test]
    fn crossing_that_stops_exactly_at_zero_is_true() {
        let mut b = build("operator = \"or\"");
        let crossing = EventCause::ZeroCrossing { index: ZeroCrossing::nth(0), direction: Direction::Falling };
        let (changed, _) = event(b.as_mut(), crossing, &[0.0, 0.0]);
        assert!(changed, "in1 passes through zero: nonzero just after");
        assert!(!event(b.as_mut(), EventCause::ModeCheck, &[0.0, 0.0]).0, "event iteration at that instant agrees");
        assert_eq!(out(b.as_ref()), 1.0);
    }

    #[test]
    fn rejects_bad_input_counts() {
        let err = |params: &str| {
            let Err(e) = build_block(&TYPE, params) else { panic!("accepted {params}") };
            assert_eq!(e.kind, ModelErrorKind::BadValue);
            e.message.clone()
        };
        assert!(err("operator = \"not\"\ninputs = 2").contains("exactly 1"));
        let e = err("operator = \"and\"\ninputs = 0");
        assert!(e.contains("parameter `inputs` of block `test` must be in [1, 1024], not 0"), "{e}");
        let e = err("operator = \"or\"\ninputs = 100000");
        assert!(e.contains("parameter `inputs` of block `test` must be in [1, 1024], not 100000"), "{e}");
        assert!(!err("operator = \"or\"\ninputs = 1.5").is_empty());
        assert!(!err("operator = \"implies\"").is_empty());
    }
}
