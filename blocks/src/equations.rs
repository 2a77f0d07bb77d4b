//! `equations`: a block whose inputs, states, derivatives, outputs and events are
//! written in the model file as expressions, compiled once at load time.

use blocksim_engine::build::Expression;
use blocksim_engine::error::suggestion;
use blocksim_engine::expr::{self, CompiledExpr, Slot};
use blocksim_engine::ports::PortDecl;
use blocksim_engine::source::Span;
use blocksim_engine::{
    Block, BlockSpec, BlockType, BuildCtx, Ctx, Direction, EventCause, EventCtx, ModelError, ModelErrorKind, ParamKind,
    ParamSpec, Partials, Port, Ports, Quantity, SignalUnit,
};

pub const SPEC: BlockSpec = BlockSpec {
    type_name: "equations",
    category: "equations",
    summary: "States, derivatives, outputs and events written as expressions",
    description: "\
dx_i/dt = f_i(t, x, u, d)      (derivatives, one per state)
y_j     = g_j(t, x, u, d)      (outputs, one port each)
Names in expressions: the block's inputs, states and discrete variables, its `params`,
the model's [parameters], and `time`. Values are SI numbers.
Algebraic variables z (`algebraic`) make the block a semi-explicit index-1 DAE:
0 = residual(t, x, z, u); z may appear in derivatives and outputs. Implicit solvers
(radau5, bdf, ode14x, ...) integrate it directly.
The block supplies its Jacobian analytically, by differentiating the expressions.
Events: when an event's `when` crosses zero in its direction, the assignments in its `set`
are evaluated with the values just before the event and then applied together, to states
(a reset) or discrete variables (which only events change).
The event log names event i's function `event<i>` (`event0` first), as the message
\"event i (...)\" it logs.
Example (bouncing ball):
  states = { x = 10.0, v = 0.0 }
  derivatives = { x = \"v\", v = \"-g\" }
  events = [{ when = \"x\", direction = \"falling\", set = { v = \"-e*v\" } }]",
    params: &[
        ParamSpec::optional("inputs", ParamKind::Names, "[]", "input port names, e.g. [\"u\"]"),
        ParamSpec::optional(
            "params",
            ParamKind::Map(&ParamKind::Expression),
            "{}",
            "local constants, each over the earlier ones and the model's [parameters]",
        ),
        ParamSpec::optional(
            "states",
            ParamKind::Map(&ParamKind::Expression),
            "{}",
            "continuous states and their initial values (over `params` and [parameters])",
        ),
        ParamSpec::optional(
            "derivatives",
            ParamKind::Map(&ParamKind::Expression),
            "{}",
            "state name = derivative expression (every state needs one)",
        ),
        ParamSpec::optional(
            "outputs",
            ParamKind::Map(&ParamKind::Expression),
            "{}",
            "output port name = expression; none: one output per state",
        ),
        ParamSpec::optional(
            "units",
            ParamKind::Map(&ParamKind::Text { choices: &[] }),
            "{}",
            "what each output measures, as its SI unit, e.g. { p = \"Pa\", w = \"rad/s\" } (values stay SI numbers); an output not listed has no unit",
        ),
        ParamSpec::optional(
            "discrete",
            ParamKind::Map(&ParamKind::Expression),
            "{}",
            "discrete variables (changed only by events) and their initial values",
        ),
        ParamSpec::optional(
            "algebraic",
            ParamKind::Map(&ParamKind::Record(&ALGEBRAIC)),
            "{}",
            "algebraic variables by name, each driven to make its residual 0",
        ),
        ParamSpec::optional(
            "events",
            ParamKind::Records(&EVENT),
            "[]",
            "zero-crossing events, in order (`event0` first)",
        ),
    ],
    inputs: &[PortDecl::input(
        "<inputs>",
        "one port per name in `inputs`; feedthrough only if an output expression reads it",
    )],
    outputs: &[PortDecl::output("<outputs>", "one port per entry of `outputs` (or per state), in the unit `units` gives it")],
    ..BlockSpec::EMPTY
};

/// The keys of one algebraic variable in `algebraic`.
const ALGEBRAIC: BlockSpec = BlockSpec {
    type_name: "an algebraic variable",
    category: "equations",
    summary: "An algebraic variable and the residual that determines it",
    params: &[
        ParamSpec::optional("init", ParamKind::Expression, "0", "its initial value (over `params` and [parameters])"),
        ParamSpec::required("residual", ParamKind::Expression, "the expression the variable makes 0"),
    ],
    ..BlockSpec::EMPTY
};

/// The keys of one entry of `events`.
const EVENT: BlockSpec = BlockSpec {
    type_name: "an event",
    category: "equations",
    summary: "A zero-crossing function and the assignments made when it crosses",
    params: &[
        ParamSpec::required("when", ParamKind::Expression, "the zero-crossing function"),
        ParamSpec::optional(
            "direction",
            ParamKind::Text { choices: &["rising", "falling", "both"] },
            "both",
            "the crossings that fire the event",
        ),
        ParamSpec::optional(
            "set",
            ParamKind::Map(&ParamKind::Expression),
            "{}",
            "state or discrete variable = its new value",
        ),
    ],
    ..BlockSpec::EMPTY
};

pub const TYPE: BlockType = BlockType { spec: &SPEC, build };

/// The declared patterns of the ports, one per name in `inputs` and per output.
const INPUT_PATTERN: usize = 0;
const OUTPUT_PATTERN: usize = 0;

const STATES: u8 = 0;
const INPUTS: u8 = 1;
const DISCRETE: u8 = 2;

#[derive(Debug, Clone, Copy, PartialEq)]
enum Target {
    State(usize),
    Discrete(usize),
}

#[derive(Clone)]
struct Event {
    when: CompiledExpr,
    text: String,
    direction: Direction,
    set: Vec<(Target, String, CompiledExpr)>,
}

/// One nonzero entry of a partial-derivative matrix: row, column and its expression.
#[derive(Clone)]
struct PartialEntry {
    row: usize,
    col: usize,
    code: CompiledExpr,
}

/// The block's partial derivatives, each as the compiled symbolic derivative.
#[derive(Default, Clone)]
struct PartialExprs {
    df_dx: Vec<PartialEntry>,
    df_du: Vec<PartialEntry>,
    dy_dx: Vec<PartialEntry>,
    dy_du: Vec<PartialEntry>,
}

/// An expression of the block, parsed (for differentiation) and compiled (to evaluate).
struct Compiled {
    expr: expr::Expr,
    code: CompiledExpr,
    /// As written, to show the part that failed when a value comes out non-finite.
    text: String,
}

#[derive(Clone)]
struct Equations {
    inputs: Vec<String>,
    /// Differential states first, then algebraic variables.
    states: Vec<String>,
    algebraic: Vec<bool>,
    x0: Vec<f64>,
    /// Derivatives of the differential states, then residuals of the algebraic ones.
    derivatives: Vec<CompiledExpr>,
    outputs: Vec<(String, CompiledExpr)>,
    /// Each output's unit as `units` declares it.
    output_units: Vec<Option<SignalUnit>>,
    /// The text of each derivative and output expression, for
    /// [`Block::explain_non_finite`].
    derivative_texts: Vec<String>,
    output_texts: Vec<String>,
    partials: PartialExprs,
    feedthrough: Vec<bool>,
    discrete: Vec<f64>,
    events: Vec<Event>,
    /// Values computed by an event's assignments before any is applied.
    scratch: Vec<f64>,
}

/// Whether `s` can be a name in an expression (and a port name): letters, digits and
/// `_`, not starting with a digit. Shared with `state_machine`, which uses the grammar.
pub(crate) fn is_identifier(s: &str) -> bool {
    let mut chars = s.chars();
    chars.next().is_some_and(|c| c.is_ascii_alphabetic() || c == '_')
        && chars.all(|c| c.is_ascii_alphanumeric() || c == '_')
}

/// The value of a constant the block's expressions may name: one of its `params`
/// (`locals`, in the order defined so far) or a model parameter.
fn constant(ctx: &BuildCtx, locals: &[(String, Quantity)], name: &str) -> Option<Quantity> {
    locals.iter().find(|(local, _)| local == name).map(|(_, q)| *q).or_else(|| ctx.scope.get(name).copied())
}

/// A value computed once at load time (a constant, an initial value) from `params`
/// defined so far and the model's parameters.
fn evaluate(ctx: &BuildCtx, e: &Expression, locals: &[(String, Quantity)]) -> Result<Quantity, ModelError> {
    expr::eval_text(&e.text, &|n| constant(ctx, locals, n)).map_err(|err| ctx.expression_error(e, err))
}

fn build(ctx: &BuildCtx) -> Result<Box<dyn Block>, ModelError> {
    // Inputs, constants, states and discrete variables share the expressions' namespace.
    let mut names: Vec<(String, Span)> = Vec::new();
    let mut declare = |name: &str, span| -> Result<String, ModelError> {
        if !is_identifier(name) {
            return Err(ctx.error_at(
                ModelErrorKind::BadValue,
                span,
                format!("`{name}` is not a valid name (letters, digits, _)"),
            ));
        }
        if name == "time" || expr::Constant::from_name(name).is_some() {
            return Err(ctx.error_at(
                ModelErrorKind::BadValue,
                span,
                format!("`{name}` is built in; choose another name"),
            ));
        }
        if let Some((_, first)) = names.iter().find(|(n, _)| n == name) {
            return Err(ctx.error_at(
                ModelErrorKind::BadValue,
                span,
                format!("`{name}` is declared twice (first at {})", ctx.sources.location(*first)),
            ));
        }
        names.push((name.to_string(), span));
        Ok(name.to_string())
    };

    let inputs =
        ctx.names("inputs")?.iter().map(|name| declare(&name.value, name.span)).collect::<Result<Vec<_>, _>>()?;

    // Local constants, each may use the earlier ones and the model's parameters.
    let mut locals: Vec<(String, Quantity)> = Vec::new();
    for entry in ctx.entries("params")? {
        let name = declare(entry.name, entry.name_span)?;
        let value = evaluate(ctx, entry.expression()?, &locals)?;
        locals.push((name, value));
    }
    let initial = |e: &Expression| evaluate(ctx, e, &locals).map(|q| q.value);

    let mut states = Vec::new();
    let mut x0 = Vec::new();
    for entry in ctx.entries("states")? {
        states.push(declare(entry.name, entry.name_span)?);
        x0.push(initial(entry.expression()?)?);
    }
    let n_differential = states.len();
    let algebraic_entries = ctx.entries("algebraic")?;
    let algebraic_variables = algebraic_entries.iter().map(|entry| entry.record()).collect::<Result<Vec<_>, _>>()?;
    for (entry, variable) in algebraic_entries.iter().zip(&algebraic_variables) {
        states.push(declare(entry.name, entry.name_span)?);
        x0.push(initial(variable.expression("init")?)?);
    }
    let mut discrete_names = Vec::new();
    let mut discrete = Vec::new();
    for entry in ctx.entries("discrete")? {
        discrete_names.push(declare(entry.name, entry.name_span)?);
        discrete.push(initial(entry.expression()?)?);
    }

    let resolve = |n: &str| -> Option<Slot> {
        if n == "time" {
            return Some(Slot::Time);
        }
        let var = |bank, list: &[String]| list.iter().position(|s| s == n).map(|i| Slot::Var { bank, index: i as u32 });
        var(STATES, &states)
            .or_else(|| var(INPUTS, &inputs))
            .or_else(|| var(DISCRETE, &discrete_names))
            .or_else(|| constant(ctx, &locals, n).map(|q| Slot::Const(q.value)))
    };
    let compile_full = |e: &Expression| -> Result<Compiled, ModelError> {
        let parsed = expr::parse(&e.text).map_err(|err| ctx.expression_error(e, err))?;
        let code = expr::compile(&parsed, &resolve).map_err(|err| {
            let mut err = ctx.expression_error(e, err);
            if err.help.is_none() {
                err = err.with_help("names available: the block's inputs, states, discrete variables, params, the model's [parameters] and `time`");
            }
            err
        })?;
        Ok(Compiled { expr: parsed, code, text: e.text.clone() })
    };
    let compile = |e: &Expression| compile_full(e).map(|c| c.code);

    let derivative_entries = ctx.entries("derivatives")?;
    for entry in &derivative_entries {
        if !states[..n_differential].iter().any(|s| s == entry.name) {
            return Err(ctx
                .error_at(
                    ModelErrorKind::BadValue,
                    entry.name_span,
                    format!("derivative of `{}`, which is not in `states`", entry.name),
                )
                .with_help_opt(suggestion(entry.name, states.iter().map(String::as_str))));
        }
    }
    let mut derivative_exprs = Vec::new();
    for s in &states[..n_differential] {
        let Some(entry) = derivative_entries.iter().find(|entry| entry.name == s) else {
            return Err(ctx
                .error("derivatives", format!("state `{s}` has no derivative"))
                .with_help(format!("add {s} = \"...\" to `derivatives`")));
        };
        derivative_exprs.push(compile_full(entry.expression()?)?);
    }
    for variable in &algebraic_variables {
        derivative_exprs.push(compile_full(variable.expression("residual")?)?);
    }

    let mut output_exprs: Vec<(String, Compiled)> = Vec::new();
    let output_entries = ctx.entries("outputs")?;
    if output_entries.is_empty() {
        for (i, s) in states.iter().enumerate() {
            let load = expr::parse(s)
                .ok()
                .and_then(|e| expr::compile(&e, &resolve).ok().map(|code| Compiled { expr: e, code, text: s.clone() }));
            if let Some(c) = load {
                output_exprs.push((s.clone(), c));
            } else {
                return Err(ctx.error("states", format!("internal: cannot output state {i}")));
            }
        }
    } else {
        for entry in &output_entries {
            if !is_identifier(entry.name) {
                return Err(ctx.error_at(
                    ModelErrorKind::BadValue,
                    entry.name_span,
                    format!("`{}` is not a valid port name", entry.name),
                ));
            }
            output_exprs.push((entry.name.to_string(), compile_full(entry.expression()?)?));
        }
    }
    // Partial derivatives: differentiate every expression by every state and input it
    // uses, once, and compile the results.
    let differentiate = |list: &[&Compiled], vars: &[String], out: &mut Vec<PartialEntry>| -> Result<(), ModelError> {
        for (row, c) in list.iter().enumerate() {
            for (col, var) in vars.iter().enumerate() {
                if !c.expr.depends_on(var) {
                    continue;
                }
                let d = c.expr.derivative(var);
                let code = expr::compile(&d, &resolve)
                    .map_err(|e| ctx.error("derivatives", format!("internal: derivative: {}", e.message)))?;
                if code.is_constant() != Some(0.0) {
                    out.push(PartialEntry { row, col, code });
                }
            }
        }
        Ok(())
    };
    let mut partials = PartialExprs::default();
    let fs: Vec<&Compiled> = derivative_exprs.iter().collect();
    let ys: Vec<&Compiled> = output_exprs.iter().map(|(_, c)| c).collect();
    differentiate(&fs, &states, &mut partials.df_dx)?;
    differentiate(&fs, &inputs, &mut partials.df_du)?;
    differentiate(&ys, &states, &mut partials.dy_dx)?;
    differentiate(&ys, &inputs, &mut partials.dy_du)?;
    let derivative_texts: Vec<String> = derivative_exprs.iter().map(|c| c.text.clone()).collect();
    let output_texts: Vec<String> = output_exprs.iter().map(|(_, c)| c.text.clone()).collect();
    let derivatives: Vec<CompiledExpr> = derivative_exprs.into_iter().map(|c| c.code).collect();
    let outputs: Vec<(String, CompiledExpr)> = output_exprs.into_iter().map(|(n, c)| (n, c.code)).collect();
    let output_names: Vec<&str> = outputs.iter().map(|(n, _)| n.as_str()).collect();
    let output_units = crate::units::declared(ctx, "units", &output_names)?;
    let algebraic: Vec<bool> = (0..states.len()).map(|i| i >= n_differential).collect();
    let feedthrough = (0..inputs.len())
        .map(|i| outputs.iter().any(|(_, c)| c.loads().any(|s| s == Slot::Var { bank: INPUTS, index: i as u32 })))
        .collect();

    let events = ctx
        .records("events")?
        .iter()
        .map(|record| event(record, &compile, &states, &discrete_names))
        .collect::<Result<Vec<_>, _>>()?;
    let scratch = vec![0.0; events.iter().map(|e| e.set.len()).max().unwrap_or(0)];
    Ok(Box::new(Equations {
        inputs,
        states,
        algebraic,
        x0,
        derivatives,
        outputs,
        output_units,
        derivative_texts,
        output_texts,
        partials,
        feedthrough,
        discrete,
        events,
        scratch,
    }))
}

/// Compiles one expression of the block, with errors at its place in the file.
type CompileFn<'a> = dyn Fn(&Expression) -> Result<CompiledExpr, ModelError> + 'a;

/// One entry of `events`, its `set` targets among the block's states and discrete
/// variables.
fn event(record: &BuildCtx, compile: &CompileFn, states: &[String], discrete: &[String]) -> Result<Event, ModelError> {
    let when = record.expression("when")?;
    let when_code = compile(when)?;
    // The engine admits only the declared choices.
    let direction = match record.text("direction")? {
        "rising" => Direction::Rising,
        "falling" => Direction::Falling,
        _ => Direction::Both,
    };
    let mut set = Vec::new();
    for entry in record.entries("set")? {
        let target = match (states.iter().position(|x| x == entry.name), discrete.iter().position(|x| x == entry.name))
        {
            (Some(i), _) => Target::State(i),
            (None, Some(i)) => Target::Discrete(i),
            _ => {
                let all = states.iter().chain(discrete).map(String::as_str);
                return Err(record
                    .error_at(
                        ModelErrorKind::BadValue,
                        entry.name_span,
                        format!("an event can set states and discrete variables; `{}` is neither", entry.name),
                    )
                    .with_help_opt(suggestion(entry.name, all)));
            }
        };
        set.push((target, entry.name.to_string(), compile(entry.expression()?)?));
    }
    Ok(Event { when: when_code, text: when.text.clone(), direction, set })
}

impl Block for Equations {
    fn ports(&self, spec: &BlockSpec) -> Ports {
        let inputs = self.inputs.iter().zip(&self.feedthrough);
        Ports {
            inputs: inputs
                .map(|(n, &feedthrough)| {
                    Port::like(&spec.inputs[INPUT_PATTERN], n.clone()).with_feedthrough(feedthrough)
                })
                .collect(),
            outputs: self
                .outputs
                .iter()
                .zip(&self.output_units)
                .map(|((n, _), unit)| Port::like(&spec.outputs[OUTPUT_PATTERN], n.clone()).with_unit(*unit))
                .collect(),
        }
    }

    fn num_states(&self) -> usize {
        self.states.len()
    }

    fn state_names(&self) -> Vec<String> {
        self.states.clone()
    }

    fn initial_states(&self, x0: &mut [f64]) {
        x0.copy_from_slice(&self.x0);
    }

    fn algebraic_states(&self) -> Vec<bool> {
        self.algebraic.clone()
    }

    fn partials(&self, ctx: &Ctx, p: &mut Partials) -> bool {
        let banks = [ctx.x, ctx.u, &self.discrete[..]];
        let fill = |entries: &[PartialEntry], out: &mut [f64], cols: usize| {
            for e in entries {
                out[e.row * cols + e.col] = e.code.eval(ctx.t, &banks);
            }
        };
        fill(&self.partials.df_dx, &mut p.df_dx, p.n_states);
        fill(&self.partials.df_du, &mut p.df_du, p.n_inputs);
        fill(&self.partials.dy_dx, &mut p.dy_dx, p.n_states);
        fill(&self.partials.dy_du, &mut p.dy_du, p.n_inputs);
        true
    }

    /// Whether an output or derivative expression names `time`.
    fn reads_time(&self) -> bool {
        let exprs = self.outputs.iter().map(|(_, e)| e).chain(&self.derivatives);
        exprs.flat_map(|e| e.loads()).any(|slot| matches!(slot, Slot::Time))
    }

    fn outputs(&self, ctx: &Ctx, y: &mut [f64]) {
        let banks = [ctx.x, ctx.u, &self.discrete[..]];
        for (yi, (_, e)) in y.iter_mut().zip(&self.outputs) {
            *yi = e.eval(ctx.t, &banks);
        }
    }

    /// When every output names a state alone (`outputs = { y1 = "y1" }`).
    fn outputs_are_states(&self) -> Option<Vec<usize>> {
        self.outputs
            .iter()
            .map(|(_, e)| match e.is_variable()? {
                Slot::Var { bank: STATES, index } => Some(index as usize),
                _ => None,
            })
            .collect()
    }

    fn derivatives(&self, ctx: &Ctx, dx: &mut [f64]) {
        let banks = [ctx.x, ctx.u, &self.discrete[..]];
        for (d, e) in dx.iter_mut().zip(&self.derivatives) {
            *d = e.eval(ctx.t, &banks);
        }
    }

    fn explain_non_finite(&self, ctx: &Ctx) -> Option<String> {
        let banks = [ctx.x, ctx.u, &self.discrete[..]];
        let outputs = self
            .outputs
            .iter()
            .zip(&self.output_texts)
            .map(|((name, code), text)| (format!("output `{name}`"), code, text));
        let derivatives = self.derivatives.iter().zip(&self.derivative_texts).enumerate().map(|(i, (code, text))| {
            let what = if self.algebraic[i] { "the residual of" } else { "the derivative of" };
            (format!("{what} `{}`", self.states[i]), code, text)
        });
        outputs.chain(derivatives).find_map(|(what, code, text)| {
            let why = code.explain_non_finite(ctx.t, &banks)?;
            let part = text.get(why.start..why.end).filter(|p| !p.is_empty()).unwrap_or(text);
            Some(if part == text {
                format!("{} in `{text}` ({what})", why.cause)
            } else {
                format!("{} in `{part}` ({what} = `{text}`)", why.cause)
            })
        })
    }

    fn num_zero_crossings(&self) -> usize {
        self.events.len()
    }

    fn zero_crossing_direction(&self, index: usize) -> Direction {
        self.events[index].direction
    }

    /// Events have no names in the model: `event<index>`, as the message logged.
    fn zero_crossing_name(&self, index: usize) -> Option<String> {
        (index < self.events.len()).then(|| format!("event{index}"))
    }

    fn zero_crossings(&self, ctx: &Ctx, z: &mut [f64]) {
        let banks = [ctx.x, ctx.u, &self.discrete[..]];
        for (zi, e) in z.iter_mut().zip(&self.events) {
            *zi = e.when.eval(ctx.t, &banks);
        }
    }

    fn on_event(&mut self, ev: &mut EventCtx) {
        let EventCause::ZeroCrossing { index, direction } = ev.cause else { return };
        let index = index.index();
        let event = &self.events[index];
        {
            let banks = [&ev.x[..], ev.u, &self.discrete[..]];
            for (slot, (_, _, e)) in self.scratch.iter_mut().zip(&event.set) {
                *slot = e.eval(ev.t, &banks);
            }
        }
        let mut what = Vec::with_capacity(event.set.len());
        for (value, (target, name, _)) in self.scratch.iter().zip(&event.set) {
            match *target {
                Target::State(i) => ev.x[i] = *value,
                Target::Discrete(i) => self.discrete[i] = *value,
            }
            what.push(format!("{name} = {value}"));
        }
        let dir = if direction == Direction::Rising { "rising" } else { "falling" };
        ev.changed(format!("event {index} ({} {dir}): {}", event.text, what.join(", ")));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use blocksim_engine::library::build_block;

    fn built(toml: &str) -> Box<dyn Block> {
        match build_block(&TYPE, toml) {
            Ok(b) => b,
            Err(e) => panic!("{}", e.render()),
        }
    }

    #[test]
    fn robertson_derivatives() {
        let b = built(
            r#"
params = { k1 = 0.04, k2 = 3e7, k3 = 1e4 }
states = { y1 = 1.0, y2 = 0.0, y3 = 0.0 }
derivatives = { y1 = "-k1*y1 + k3*y2*y3", y2 = "k1*y1 - k3*y2*y3 - k2*y2^2", y3 = "k2*y2^2" }
"#,
        );
        assert_eq!(b.num_states(), 3);
        let x = [0.5, 1e-5, 0.2];
        let mut dx = [0.0; 3];
        b.derivatives(&Ctx { t: 0.0, x: &x, u: &[] }, &mut dx);
        assert!((dx[0] - (-0.04 * 0.5 + 1e4 * 1e-5 * 0.2)).abs() < 1e-15);
        assert!((dx[2] - 3e7 * 1e-10).abs() < 1e-15);
        assert!((dx.iter().sum::<f64>()).abs() < 1e-15, "mass is conserved");
        assert_eq!(b.ports(&SPEC).outputs.len(), 3, "states are outputs by default");
    }

    #[test]
    fn inputs_time_and_feedthrough() {
        let b = built(
            r#"
inputs = ["u", "w"]
states = { x = 2.0 }
derivatives = { x = "-x + u*w" }
outputs = { y = "x + u + time" }
"#,
        );
        let ports = b.ports(&SPEC);
        assert!(ports.inputs[0].feedthrough);
        assert!(!ports.inputs[1].feedthrough);
        let mut y = [0.0];
        b.outputs(&Ctx { t: 0.5, x: &[2.0], u: &[3.0, 4.0] }, &mut y);
        assert_eq!(y[0], 5.5);
    }

    #[test]
    fn bounce_event_resets_and_counts() {
        let mut b = built(
            r#"
params = { e = 0.8 }
states = { x = 1.0, v = -3.0 }
discrete = { n = 0 }
derivatives = { x = "v", v = "-9.81" }
outputs = { x = "x", n = "n" }
events = [{ when = "x", direction = "falling", set = { v = "-e*v", n = "n + 1" } }]
"#,
        );
        assert_eq!(b.num_zero_crossings(), 1);
        assert_eq!(b.zero_crossing_direction(0), Direction::Falling);
        assert_eq!(b.zero_crossing_name(0).as_deref(), Some("event0"));
        assert_eq!(b.zero_crossing_name(1), None);
        let mut x = [0.0, -3.0];
        let mut msgs = Vec::new();
        let mut ev = EventCtx::new(
            0.3,
            EventCause::ZeroCrossing {
                index: blocksim_engine::ports::ZeroCrossing::nth(0),
                direction: Direction::Falling,
            },
            &mut x,
            &[],
            &mut msgs,
        );
        b.on_event(&mut ev);
        assert!(ev.has_changed());
        assert!((x[1] - 2.4).abs() < 1e-12, "{x:?} {msgs:?}");
        let mut y = [0.0; 2];
        b.outputs(&Ctx { t: 0.3, x: &x, u: &[] }, &mut y);
        assert_eq!(y[1], 1.0);
        assert!(msgs[0].contains("n = 1"), "{msgs:?}");
    }

    #[test]
    fn events_are_named_by_index() {
        let b = built(
            r#"
states = { x = 1.0 }
derivatives = { x = "-1" }
events = [{ when = "x - 0.5", direction = "falling" }, { when = "x", direction = "rising" }]
"#,
        );
        let names: Vec<_> = (0..b.num_zero_crossings()).map(|i| b.zero_crossing_name(i).unwrap()).collect();
        assert_eq!(names, ["event0", "event1"]);
        assert_eq!(b.zero_crossing_direction(1), Direction::Rising, "the same order as the functions");
    }

    #[test]
    fn a_division_by_zero_is_explained_with_the_expression() {
        let b = built(
            r#"
states = { x = 0.5 }
derivatives = { x = "-1" }
outputs = { ok = "x", r = "2 + 1/floor(x)" }
"#,
        );
        let ctx = Ctx { t: 1.0, x: &[0.5], u: &[] };
        let mut y = [0.0; 2];
        b.outputs(&ctx, &mut y);
        assert_eq!(y[1], f64::INFINITY);
        let why = b.explain_non_finite(&ctx).expect("an explanation");
        assert_eq!(why, "division by zero in `1/floor(x)` (output `r` = `2 + 1/floor(x)`)");
        assert_eq!(b.explain_non_finite(&Ctx { t: 1.0, x: &[1.5], u: &[] }), None);
    }

    #[test]
    fn errors_point_into_the_expression() {
        let Err(e) = build_block(&TYPE, "states = { x = 1 }\nderivatives = { x = \"-x + q\" }\n") else { panic!() };
        assert_eq!(e.kind, ModelErrorKind::BadExpression);
        assert_eq!(e.location.as_deref(), Some("<test>:2:27"), "{}", e.render());
        let Err(e) = build_block(&TYPE, "states = { x = 1 }\n") else { panic!() };
        assert!(e.message.contains("no derivative"));
        let Err(e) = build_block(&TYPE, "states = { x = 1 }\nderivatives = { x = \"1\", z = \"2\" }\n") else {
            panic!()
        };
        assert!(e.message.contains("not in `states`"));
        let Err(e) = build_block(
            &TYPE,
            "states = { x = 1 }\nderivatives = { x = \"1\" }\nevents = [{ when = \"x\", set = { y = \"0\" } }]\n",
        ) else {
            panic!()
        };
        assert!(e.message.contains("neither"));
    }

    /// The engine checks the keys of events and algebraic variables; the block checks
    /// what the names mean, with errors at the name.
    #[test]
    fn errors_in_records_and_names_point_at_the_key() {
        let error_at = |toml: &str| {
            let Err(e) = build_block(&TYPE, toml) else { panic!("{toml} builds") };
            (e.location.clone().unwrap_or_default(), e.message.clone())
        };
        const X: &str = "states = { x = 1 }\nderivatives = { x = \"1\" }\n";
        let (at, message) = error_at(&format!("{X}events = [{{ when = \"x\", dirn = \"both\" }}]\n"));
        assert_eq!(
            (at.as_str(), message.as_str()),
            ("<test>:3:25", "unknown key `dirn` in `events[0]` of block `test`")
        );
        let (at, message) = error_at(&format!("{X}events = [{{ when = \"x\", direction = \"up\" }}]\n"));
        assert_eq!(at, "<test>:3:37");
        assert_eq!(message, "`direction` in `events[0]` of block `test` cannot be \"up\"");
        let (at, message) = error_at(&format!("{X}algebraic = {{ z = {{ init = 1 }} }}\n"));
        assert_eq!((at.as_str(), message.as_str()), ("<test>:3:19", "`algebraic.z` of block `test` needs `residual`"));
        let (at, message) = error_at(&format!("{X}events = [{{ when = \"x\", set = {{ y = \"0\" }} }}]\n"));
        assert_eq!(at, "<test>:3:33", "{message}");
        let (at, message) = error_at("states = { x = 1 }\nderivatives = { x = \"1\", z = \"2\" }\n");
        assert_eq!(at, "<test>:2:26", "{message}");
        let (at, message) = error_at("inputs = [\"u\"]\nstates = { u = 1 }\nderivatives = { u = \"1\" }\n");
        assert_eq!((at.as_str(), message.as_str()), ("<test>:2:12", "`u` is declared twice (first at <test>:1:11)"));
    }
}
