//! `state_machine`: a finite state machine whose transitions fire on conditions written
//! as expressions over its inputs, located as zero crossings; outputs per state.

use std::borrow::Cow;

use blocksim_engine::build::{Expression, Selection};
use blocksim_engine::error::suggestion;
use blocksim_engine::expr::{self, BinaryOp, CompiledExpr, Expr, ExprKind, Func, Slot, UnaryOp};
use blocksim_engine::ports::{Output, PortDecl, ZeroCrossing};
use blocksim_engine::source::Span;
use blocksim_engine::{
    Block, BlockSpec, BlockType, BuildCtx, Ctx, Dim, Direction, EventCause, EventCtx, ModelError, ModelErrorKind,
    ParamKind, ParamSpec, Port, Ports, SignalUnit,
};

use crate::equations::is_identifier;

pub const SPEC: BlockSpec = BlockSpec {
    type_name: "state_machine",
    category: "control",
    summary: "Finite state machine: transitions on conditions over the inputs, outputs per state",
    description: "\
States are named; the machine is in one of them (initially `initial`, default the first).
Transitions are tried in the order written: from the current state, the first whose condition
holds fires, the state becomes its `to` and `elapsed` restarts at 0 (logged \"a -> b (when)\").
At most one transition fires per event-iteration round; the engine repeats rounds until no
condition holds, so a chain of true conditions runs through at one instant (a cycle of them is
reported as an event iteration that does not settle).
Conditions and outputs are expressions (the grammar of `equations`: comparisons, && || !,
if(c, a, b), functions, numbers with units such as 0.2 s) over the block's inputs, `elapsed`
(time since the current state was entered, s), `time` and the model's [parameters]; a value
!= 0 is true. Events: each transition has a zero-crossing function that is positive where its
condition holds, active only in its `from` states: a > b and a >= b give a - b, a < b and a <= b
give b - a, c1 && c2 gives min, c1 || c2 max, !c the negative; other conditions (==, !=, a bare
signal) are a step +-1 that only event iteration sees (use them for signals that jump at
events). A rising crossing fires the transition at the located time, even if the loop stopped
exactly on the root of a strict comparison; event iteration (ModeCheck) fires conditions that
become true by jumps at events and at the start.
The event log names a transition's function after its states (`opening_to_synchronising`),
with `a_or_b` for a list of `from` states and `any` for \"*\" (`any_to_opening`); transitions
between the same states are numbered in the order written (`a_to_b_1`, `a_to_b_2`).
Outputs: port `state` (index of the current state in `states`, the first is 0), port
`elapsed`, and one port per entry of `outputs`, each giving a value for every state. An input
is direct feedthrough only if an output expression reads it.
Example (seed 000 gearshift logic: request -> 0.2 s opening -> 0.2 s synchronising -> 0.7 s
closing -> engaged; `request` a detect_change pulse of the gear command):
  inputs = [\"request\"]
  states = [\"engaged\", \"opening\", \"synchronising\", \"closing\"]
  transitions = [
    { from = \"*\", to = \"opening\", when = \"request > 0.5\" },
    { from = \"opening\", to = \"synchronising\", when = \"elapsed >= 0.2 s\" },
    { from = \"synchronising\", to = \"closing\", when = \"elapsed >= 0.2 s\" },
    { from = \"closing\", to = \"engaged\", when = \"elapsed >= 0.7 s\" },
  ]
  outputs = { clutch = { engaged = 1, opening = 0, synchronising = 0, closing = \"min(1, elapsed/0.7)\" } }",
    params: &[
        ParamSpec::optional("inputs", ParamKind::Names, "[]", "input port names, e.g. [\"request\", \"slip\"]"),
        ParamSpec::required("states", ParamKind::Names, "state names in order, e.g. [\"engaged\", \"opening\"]"),
        ParamSpec::optional(
            "initial",
            ParamKind::Text { choices: &[] },
            "",
            "the initial state; \"\" (default): the first of `states`",
        ),
        ParamSpec::optional("transitions", ParamKind::Records(&TRANSITION), "[]", "the transitions, tried in order"),
        ParamSpec::optional(
            "outputs",
            ParamKind::Map(&ParamKind::Map(&ParamKind::Expression)),
            "{}",
            "port name = { state = its value in that state, ... }, for every state",
        ),
        ParamSpec::optional(
            "units",
            ParamKind::Map(&ParamKind::Text { choices: &[] }),
            "{}",
            "what each of `outputs` measures, as its SI unit, e.g. { p_ref = \"Pa\" } (values stay SI numbers); one not listed has no unit",
        ),
    ],
    inputs: &[PortDecl::input(
        "<inputs>",
        "one port per name in `inputs`; feedthrough only if an output expression reads it",
    )],
    outputs: &[
        PortDecl::output("state", "index of the current state in `states` (first = 0)").dim(Dim::DIMENSIONLESS),
        PortDecl::output("elapsed", "time since the current state was entered").dim(Dim::TIME),
        PortDecl::output("<outputs>", "one port per entry of `outputs`: its value in the current state, in the unit `units` gives it"),
    ],
    ..BlockSpec::EMPTY
};

/// The keys of one entry of `transitions`.
const TRANSITION: BlockSpec = BlockSpec {
    type_name: "a transition",
    category: "control",
    summary: "A change of state and the condition that fires it",
    params: &[
        ParamSpec::required(
            "from",
            ParamKind::Selection,
            "the states it leaves; \"*\": all but `to` (list a state to re-enter it, restarting `elapsed`)",
        ),
        ParamSpec::required("to", ParamKind::Text { choices: &[] }, "the state it enters"),
        ParamSpec::required("when", ParamKind::Expression, "the condition that fires it"),
    ],
    ..BlockSpec::EMPTY
};

pub const TYPE: BlockType = BlockType { spec: &SPEC, build };

/// The declared pattern of the inputs, one per name in `inputs`.
const INPUT_PATTERN: usize = 0;
const STATE: Output = Output::named(&SPEC, "state");
const ELAPSED_OUT: Output = Output::named(&SPEC, "elapsed");
/// The first of the ports named by `outputs`, which follow the fixed ones.
const FIRST_NAMED_OUTPUT: Output = Output::named(&SPEC, "<outputs>");

const INPUTS: u8 = 0;
const LOCALS: u8 = 1;
const ELAPSED: u32 = 0;
const RESERVED: &[&str] = &["time", "elapsed", "pi", "inf", "state"];

#[derive(Clone)]
struct Transition {
    /// Per state: whether the transition leaves it.
    from: Vec<bool>,
    to: usize,
    /// The condition, 1/0 (any nonzero is true).
    when: CompiledExpr,
    /// Positive where the condition holds, continuous where the condition is a
    /// comparison: the zero-crossing function.
    guard: CompiledExpr,
    text: String,
    /// The name of its zero-crossing function, for the event log: `from_to_to`.
    name: String,
}

#[derive(Clone)]
struct StateMachine {
    inputs: Vec<String>,
    states: Vec<String>,
    state: usize,
    /// Time the current state was entered.
    entered: f64,
    /// Whether the first event (the start) has been seen, which sets `entered`.
    started: bool,
    transitions: Vec<Transition>,
    /// Port name and the value in each state.
    outputs: Vec<(String, Vec<CompiledExpr>)>,
    /// Each of `outputs`' unit as `units` declares it.
    output_units: Vec<Option<SignalUnit>>,
    feedthrough: Vec<bool>,
}

/// The names of `param` (`inputs`, `states`), each a valid identifier, not built in and
/// not among the names `taken` before (the engine has checked they are distinct).
fn names(ctx: &BuildCtx, param: &str, taken: &[String]) -> Result<Vec<String>, ModelError> {
    let mut out: Vec<String> = Vec::new();
    for name in ctx.names(param)? {
        let (name, span) = (name.value.as_str(), name.span);
        if !is_identifier(name) {
            return Err(ctx.error_at(
                ModelErrorKind::BadValue,
                span,
                format!("`{name}` is not a valid name (letters, digits, _)"),
            ));
        }
        if RESERVED.contains(&name) {
            return Err(ctx.error_at(
                ModelErrorKind::BadValue,
                span,
                format!("`{name}` is built in; choose another name"),
            ));
        }
        if taken.iter().any(|n| n == name) {
            return Err(ctx.error_at(ModelErrorKind::BadValue, span, format!("`{name}` is declared twice")));
        }
        out.push(name.to_string());
    }
    Ok(out)
}

/// The zero-crossing function of a condition: positive where it holds.
fn guard(e: &Expr) -> Expr {
    let node = |kind| Expr::new(kind, e.start, e.end);
    let boxed = |kind| Box::new(node(kind));
    match &e.kind {
        ExprKind::Binary(BinaryOp::Gt | BinaryOp::Ge, a, b) => {
            node(ExprKind::Binary(BinaryOp::Sub, a.clone(), b.clone()))
        }
        ExprKind::Binary(BinaryOp::Lt | BinaryOp::Le, a, b) => {
            node(ExprKind::Binary(BinaryOp::Sub, b.clone(), a.clone()))
        }
        ExprKind::Binary(BinaryOp::And, a, b) => node(ExprKind::Call(Func::Min, vec![guard(a), guard(b)])),
        ExprKind::Binary(BinaryOp::Or, a, b) => node(ExprKind::Call(Func::Max, vec![guard(a), guard(b)])),
        ExprKind::Unary(UnaryOp::Not, a) => node(ExprKind::Unary(UnaryOp::Neg, Box::new(guard(a)))),
        // 2 (e != 0) - 1: a step, +1 where the condition holds.
        _ => {
            let truth = boxed(ExprKind::Binary(BinaryOp::Ne, Box::new(e.clone()), boxed(ExprKind::Num(0.0))));
            let doubled = boxed(ExprKind::Binary(BinaryOp::Mul, boxed(ExprKind::Num(2.0)), truth));
            node(ExprKind::Binary(BinaryOp::Sub, doubled, boxed(ExprKind::Num(1.0))))
        }
    }
}

/// A state name written in a transition (at `span`), as its index.
fn state_index(ctx: &BuildCtx, states: &[String], name: &str, span: Span) -> Result<usize, ModelError> {
    states.iter().position(|s| s == name).ok_or_else(|| {
        ctx.error_at(ModelErrorKind::BadValue, span, format!("`{name}` is not one of the states")).with_help_opt(
            suggestion(name, states.iter().map(String::as_str))
                .or_else(|| Some(format!("states: {}", states.join(", ")))),
        )
    })
}

fn build(ctx: &BuildCtx) -> Result<Box<dyn Block>, ModelError> {
    let inputs = names(ctx, "inputs", &[])?;
    let states = names(ctx, "states", &inputs)?;
    if states.is_empty() {
        return Err(ctx.error("states", "a state machine needs at least one state"));
    }
    let initial = match ctx.text("initial")? {
        "" => 0,
        name => states.iter().position(|s| s == name).ok_or_else(|| {
            ctx.error("initial", format!("the initial state `{name}` is not one of the states"))
                .with_help_opt(suggestion(name, states.iter().map(String::as_str)))
        })?,
    };

    let resolve = |n: &str| -> Option<Slot> {
        match n {
            "time" => Some(Slot::Time),
            "elapsed" => Some(Slot::Var { bank: LOCALS, index: ELAPSED }),
            _ => inputs
                .iter()
                .position(|s| s == n)
                .map(|i| Slot::Var { bank: INPUTS, index: i as u32 })
                .or_else(|| ctx.scope.get(n).map(|q| Slot::Const(q.value))),
        }
    };
    let parse = |e: &Expression| expr::parse(&e.text).map_err(|err| ctx.expression_error(e, err));
    let compile = |parsed: &Expr, e: &Expression| -> Result<CompiledExpr, ModelError> {
        expr::compile(parsed, &resolve).map_err(|err| {
            let mut err = ctx.expression_error(e, err);
            if err.help.is_none() {
                err = err
                    .with_help("names available: the block's inputs, `elapsed`, `time` and the model's [parameters]");
            }
            err
        })
    };

    let mut transitions = Vec::new();
    for record in ctx.records("transitions")? {
        let to = state_index(ctx, &states, record.text("to")?, record.span_of("to"))?;
        let mut from = vec![false; states.len()];
        // The source as the model names it: the state, the states joined by `_or_`,
        // `any` for "*" (`from` is required, so always given).
        let source = match record.selection("from")? {
            None | Some(Selection::All) => {
                from.iter_mut().enumerate().for_each(|(i, f)| *f = i != to);
                "any".to_string()
            }
            Some(Selection::Names(list)) if list.is_empty() => "none".to_string(),
            Some(Selection::Names(list)) => {
                let mut listed = Vec::with_capacity(list.len());
                for name in list {
                    let i = state_index(ctx, &states, &name.value, name.span)?;
                    from[i] = true;
                    listed.push(states[i].as_str());
                }
                listed.join("_or_")
            }
        };
        let name = format!("{source}_to_{}", states[to]);
        let when_expr = record.expression("when")?;
        let parsed = parse(when_expr)?;
        let when = compile(&parsed, when_expr)?;
        let guard = compile(&guard(&parsed), when_expr)?;
        transitions.push(Transition { from, to, when, guard, text: when_expr.text.clone(), name });
    }
    // Transitions between the same states (with different conditions) are told apart by
    // their number among them, in the order written: a_to_b_1, a_to_b_2.
    let names: Vec<String> = transitions.iter().map(|tr| tr.name.clone()).collect();
    for (k, tr) in transitions.iter_mut().enumerate() {
        if names.iter().filter(|n| **n == names[k]).count() > 1 {
            let nth = names[..=k].iter().filter(|n| **n == names[k]).count();
            tr.name = format!("{}_{nth}", names[k]);
        }
    }

    let mut outputs = Vec::new();
    for output in ctx.entries("outputs")? {
        let port = output.name;
        if !is_identifier(port) || port == "state" || port == "elapsed" {
            return Err(ctx.error_at(
                ModelErrorKind::BadValue,
                output.name_span,
                format!("`{port}` cannot be an output name (a valid name other than state and elapsed)"),
            ));
        }
        let values = output.entries()?;
        for value in &values {
            if !states.iter().any(|s| s == value.name) {
                return Err(ctx
                    .error_at(
                        ModelErrorKind::BadValue,
                        value.name_span,
                        format!("`{}` is not one of the states", value.name),
                    )
                    .with_help_opt(suggestion(value.name, states.iter().map(String::as_str))));
            }
        }
        let mut per = Vec::with_capacity(states.len());
        for state in &states {
            let Some(value) = values.iter().find(|value| value.name == state) else {
                return Err(ctx.error_at(
                    ModelErrorKind::MissingParameter,
                    output.span,
                    format!("output `{port}` has no value for state `{state}`"),
                ));
            };
            let e = value.expression()?;
            per.push(compile(&parse(e)?, e)?);
        }
        outputs.push((port.to_string(), per));
    }
    let feedthrough = (0..inputs.len())
        .map(|i| {
            let slot = Slot::Var { bank: INPUTS, index: i as u32 };
            outputs.iter().flat_map(|(_, per)| per).any(|c: &CompiledExpr| c.loads().any(|s| s == slot))
        })
        .collect();
    let output_names: Vec<&str> = outputs.iter().map(|(n, _)| n.as_str()).collect();
    let output_units = crate::units::declared(ctx, "units", &output_names)?;
    Ok(Box::new(StateMachine {
        inputs,
        states,
        state: initial,
        entered: 0.0,
        started: false,
        transitions,
        outputs,
        output_units,
        feedthrough,
    }))
}

impl StateMachine {
    fn elapsed(&self, t: f64) -> [f64; 1] {
        [t - self.entered]
    }
}

fn holds(v: f64) -> bool {
    v != 0.0 && !v.is_nan()
}

impl Block for StateMachine {
    fn mode_name(&self) -> Option<Cow<'_, str>> {
        self.states.get(self.state).map(|name| Cow::Borrowed(name.as_str()))
    }

    fn ports(&self, spec: &BlockSpec) -> Ports {
        let named = FIRST_NAMED_OUTPUT.index();
        let mut outputs: Vec<Port> = spec.outputs[..named].iter().map(Port::from).collect();
        outputs.extend(
            self.outputs
                .iter()
                .zip(&self.output_units)
                .map(|((name, _), unit)| Port::like(&spec.outputs[named], name.clone()).with_unit(*unit)),
        );
        let inputs = self.inputs.iter().zip(&self.feedthrough);
        Ports {
            inputs: inputs
                .map(|(n, &feedthrough)| {
                    Port::like(&spec.inputs[INPUT_PATTERN], n.clone()).with_feedthrough(feedthrough)
                })
                .collect(),
            outputs,
        }
    }

    fn outputs(&self, ctx: &Ctx, y: &mut [f64]) {
        let elapsed = self.elapsed(ctx.t);
        y[STATE] = self.state as f64;
        y[ELAPSED_OUT] = elapsed[0];
        let banks = [ctx.u, &elapsed[..]];
        for (yi, (_, per_state)) in y[FIRST_NAMED_OUTPUT.index()..].iter_mut().zip(&self.outputs) {
            *yi = per_state[self.state].eval(ctx.t, &banks);
        }
    }

    fn num_zero_crossings(&self) -> usize {
        self.transitions.len()
    }

    fn zero_crossing_direction(&self, _index: usize) -> Direction {
        Direction::Rising
    }

    fn zero_crossing_name(&self, index: usize) -> Option<String> {
        self.transitions.get(index).map(|tr| tr.name.clone())
    }

    /// Transitions that do not leave the current state are held at -1: they cannot fire.
    fn zero_crossings(&self, ctx: &Ctx, z: &mut [f64]) {
        let elapsed = self.elapsed(ctx.t);
        let banks = [ctx.u, &elapsed[..]];
        for (zi, tr) in z.iter_mut().zip(&self.transitions) {
            *zi = if tr.from[self.state] { tr.guard.eval(ctx.t, &banks) } else { -1.0 };
        }
    }

    fn has_modes(&self) -> bool {
        true
    }

    fn on_event(&mut self, ev: &mut EventCtx) {
        if !self.started {
            self.started = true;
            self.entered = ev.t;
        }
        let crossed = match ev.cause {
            EventCause::ZeroCrossing { index, direction: Direction::Rising } => Some(index),
            _ => None,
        };
        let elapsed = self.elapsed(ev.t);
        let banks = [ev.u, &elapsed[..]];
        let state = self.state;
        let fired = self.transitions.iter().enumerate().find(|(k, tr)| {
            tr.from[state] && (crossed == Some(ZeroCrossing::nth(*k)) || holds(tr.when.eval(ev.t, &banks)))
        });
        if let Some((_, tr)) = fired {
            let (to, text) = (tr.to, format!("{} -> {} ({})", self.states[state], self.states[tr.to], tr.text));
            self.state = to;
            self.entered = ev.t;
            ev.changed(text);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::test_util::{build, build_error, event, outputs, settle, zero_crossings};
    use super::*;

    const GEARSHIFT: &str = r#"
inputs = ["request", "slip"]
states = ["engaged", "opening", "synchronising", "closing"]
transitions = [
  { from = "*", to = "opening", when = "request > 0.5" },
  { from = "opening", to = "synchronising", when = "elapsed >= 0.2 s" },
  { from = "synchronising", to = "closing", when = "elapsed >= 0.2 s && slip < 10 rpm" },
  { from = "closing", to = "engaged", when = "elapsed >= 0.7 s" },
]
outputs = { clutch = { engaged = 1, opening = 0, synchronising = 0, closing = "min(1, elapsed/0.7)" } }
"#;

    #[test]
    fn seed_000_gearshift_sequence() {
        let mut b = build(&TYPE, GEARSHIFT);
        let ports = b.ports(&SPEC);
        let outs: Vec<_> = ports.outputs.iter().map(|p| p.name.as_str()).collect();
        assert_eq!(outs, ["state", "elapsed", "clutch"]);
        let dims: Vec<_> = ports.outputs.iter().map(|p| p.dim).collect();
        assert_eq!(dims, [Some(Dim::DIMENSIONLESS), Some(Dim::TIME), None]);
        assert!(ports.inputs.iter().all(|p| !p.feedthrough), "outputs read no input");
        assert_eq!(b.num_zero_crossings(), 4);
        let names: Vec<_> = (0..4).map(|k| b.zero_crossing_name(k).unwrap()).collect();
        assert_eq!(
            names,
            ["any_to_opening", "opening_to_synchronising", "synchronising_to_closing", "closing_to_engaged"]
        );
        assert!(settle(b.as_mut(), 0.0, &mut [], &[0.0, 0.0]).is_empty());
        assert_eq!(outputs(&SPEC, b.as_ref(), 0.5, &[], &[0.0, 0.0]), [0.0, 0.5, 1.0]);
        // Request pulse at 1 s.
        assert_eq!(settle(b.as_mut(), 1.0, &mut [], &[1.0, 0.0]), ["engaged -> opening (request > 0.5)"]);
        assert!(settle(b.as_mut(), 1.0, &mut [], &[0.0, 0.0]).is_empty());
        // Only the opening transition is live: elapsed - 0.2.
        let z = zero_crossings(&SPEC, b.as_ref(), 1.1, &[], &[0.0, 0.0]);
        assert_eq!(z[0], -1.0, "\"*\" excludes the target state");
        assert!((z[1] - (-0.1)).abs() < 1e-12 && z[2] == -1.0 && z[3] == -1.0, "{z:?}");
        let cross = |k| EventCause::ZeroCrossing { index: ZeroCrossing::nth(k), direction: Direction::Rising };
        assert_eq!(event(b.as_mut(), 1.2, cross(1), &mut [], &[0.0, 0.0]).len(), 1);
        assert_eq!(outputs(&SPEC, b.as_ref(), 1.2, &[], &[0.0, 0.0]), [2.0, 0.0, 0.0]);
        // Synchronising: both conditions must hold: min(elapsed - 0.2, 10 rpm - slip).
        let ten_rpm = 10.0 * 2.0 * std::f64::consts::PI / 60.0;
        let z = zero_crossings(&SPEC, b.as_ref(), 1.5, &[], &[0.0, 5.0]);
        assert!((z[2] - (ten_rpm - 5.0)).abs() < 1e-12, "{z:?}");
        assert!(settle(b.as_mut(), 1.5, &mut [], &[0.0, 5.0]).is_empty(), "still slipping");
        assert_eq!(settle(b.as_mut(), 1.6, &mut [], &[0.0, 0.5]).len(), 1);
        assert!((outputs(&SPEC, b.as_ref(), 1.95, &[], &[0.0, 0.5])[2] - 0.5).abs() < 1e-12, "clutch ramp");
        // Strict comparisons at an exact root still fire on the located crossing.
        assert_eq!(event(b.as_mut(), 2.3, cross(3), &mut [], &[0.0, 0.0]), ["closing -> engaged (elapsed >= 0.7 s)"]);
    }

    #[test]
    fn guards_are_continuous_for_comparisons() {
        let b = build(
            &TYPE,
            r#"
inputs = ["a", "b"]
states = ["s0", "s1"]
transitions = [
  { from = "s0", to = "s1", when = "a < b || !(a > 2)" },
  { from = "s1", to = "s0", when = "a == b" },
]
"#,
        );
        // s0: max(b - a, -(a - 2)).
        assert_eq!(zero_crossings(&SPEC, b.as_ref(), 0.0, &[], &[3.0, 1.0]), [-1.0, -1.0]);
        assert_eq!(zero_crossings(&SPEC, b.as_ref(), 0.0, &[], &[5.0, 1.0]), [-3.0, -1.0]);
        assert_eq!(b.zero_crossing_direction(0), Direction::Rising);
        assert_eq!(b.zero_crossing_name(0).as_deref(), Some("s0_to_s1"));
        assert_eq!(b.zero_crossing_name(1).as_deref(), Some("s1_to_s0"));
    }

    #[test]
    fn transitions_are_named_after_their_states() {
        let b = build(
            &TYPE,
            r#"
inputs = ["a"]
states = ["idle", "run", "stop"]
transitions = [
  { from = ["idle", "stop"], to = "run", when = "a > 1" },
  { from = "run", to = "stop", when = "a < 0" },
  { from = "*", to = "idle", when = "a > 5" },
  { from = "run", to = "stop", when = "elapsed > 2 s" },
  { from = [], to = "stop", when = "a > 9" },
]
"#,
        );
        let names: Vec<_> = (0..5).map(|k| b.zero_crossing_name(k).unwrap()).collect();
        assert_eq!(names, ["idle_or_stop_to_run", "run_to_stop_1", "any_to_idle", "run_to_stop_2", "none_to_stop"]);
        assert_eq!(b.zero_crossing_name(5), None);
    }

    #[test]
    fn output_expressions_make_inputs_feedthrough() {
        let mut b = build(
            &TYPE,
            r#"
inputs = ["x"]
states = ["low", "high"]
initial = "high"
transitions = [{ from = "high", to = "low", when = "x < 0" }]
outputs = { y = { low = "-x", high = "2*x + time" } }
"#,
        );
        assert!(b.ports(&SPEC).inputs[0].feedthrough);
        assert_eq!(outputs(&SPEC, b.as_ref(), 1.0, &[], &[3.0])[2], 7.0);
        settle(b.as_mut(), 1.0, &mut [], &[-1.0]);
        assert_eq!(outputs(&SPEC, b.as_ref(), 1.0, &[], &[-1.0]), [0.0, 0.0, 1.0]);
    }

    #[test]
    fn rejects_bad_machines() {
        assert!(build_error(&TYPE, "states = []").contains("at least one"));
        assert!(build_error(&TYPE, "states = [\"a\", \"a\"]").contains("twice"));
        assert!(build_error(&TYPE, "states = [\"time\"]").contains("built in"));
        assert!(build_error(&TYPE, "states = [\"a\"]\ninitial = \"b\"").contains("initial"));
        let e = build_error(
            &TYPE,
            "states = [\"open\", \"closed\"]\ntransitions = [{ from = \"opne\", to = \"closed\", when = \"1\" }]",
        );
        assert!(e.contains("opne"), "{e}");
        let e = build_error(&TYPE, "states = [\"a\", \"b\"]\ntransitions = [{ from = \"a\", to = \"b\" }]");
        assert!(e.contains("when"), "{e}");
        let e = build_error(
            &TYPE,
            "states = [\"a\", \"b\"]\ntransitions = [{ from = \"a\", to = \"b\", when = \"q > 1\" }]",
        );
        assert!(e.contains("q"), "{e}");
        let e = build_error(&TYPE, "states = [\"a\", \"b\"]\noutputs = { y = { a = 1 } }");
        assert!(e.contains("no value for state `b`"), "{e}");
        let e = build_error(
            &TYPE,
            "states = [\"a\"]\ntransitions = [{ from = \"a\", to = \"a\", when = \"1\", after = 2 }]",
        );
        assert!(e.contains("after"), "{e}");
    }

    /// The engine checks a transition's keys; the block checks the states they name,
    /// with errors at the name.
    #[test]
    fn errors_in_transitions_point_at_the_key() {
        let error_at = |toml: &str| {
            let Err(e) = blocksim_engine::library::build_block(&TYPE, toml) else { panic!("{toml} builds") };
            (e.location.clone().unwrap_or_default(), e.message.clone())
        };
        const AB: &str = "states = [\"a\", \"b\"]\n";
        let (at, message) = error_at(&format!("{AB}transitions = [{{ from = \"a\", to = \"b\" }}]"));
        assert_eq!((at.as_str(), message.as_str()), ("<test>:2:16", "`transitions[0]` of block `test` needs `when`"));
        let (at, message) =
            error_at(&format!("{AB}transitions = [{{ from = [\"a\", \"c\"], to = \"b\", when = \"1\" }}]"));
        assert_eq!((at.as_str(), message.as_str()), ("<test>:2:31", "`c` is not one of the states"));
        let (at, message) = error_at(&format!("{AB}transitions = [{{ from = \"*\", to = \"c\", when = \"1\" }}]"));
        assert_eq!((at.as_str(), message.as_str()), ("<test>:2:35", "`c` is not one of the states"));
        let (at, message) = error_at(&format!("{AB}outputs = {{ y = {{ a = 1, c = 2 }} }}"));
        assert_eq!((at.as_str(), message.as_str()), ("<test>:2:26", "`c` is not one of the states"));
        let (at, message) = error_at(&format!("{AB}outputs = {{ y = 1 }}"));
        assert_eq!(at, "<test>:2:17");
        assert_eq!(
            message,
            "parameter `outputs.y` of block `test` must be a table such as { x = ... }, not an integer"
        );
    }
}
