//! `equations`: a block whose inputs, states, derivatives, outputs and events are
//! written in the model file as expressions, compiled once at load time.

use blocksim_engine::expr::{self, CompiledExpr, Slot};
use blocksim_engine::ports::PortDecl;
use blocksim_engine::value::{Spanned, Table, Value};
use blocksim_engine::{
    Block, BlockSpec, BlockType, BuildCtx, Ctx, Direction, EventCause, EventCtx, ModelError, ModelErrorKind, ParamKind,
    ParamSpec, Partials, Port, Ports, Quantity,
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
Algebraic variables (`algebraic = { z = { init = 0, residual = \"...\" } }`) make the
block a semi-explicit index-1 DAE: 0 = g(t, x, z, u); z may appear in derivatives and
outputs. Implicit solvers (radau5, bdf, ode14x, ...) integrate it directly.
The block supplies its Jacobian analytically, by differentiating the expressions.
Events: each entry of `events` is a zero-crossing function `when` with a direction
(\"rising\", \"falling\" or \"both\"); when it crosses, the assignments in `set` are
evaluated with the values just before the event and then applied together, to states
(a reset) or discrete variables (which only events change).
The event log names event i's function `event<i>` (`event0` first), as the message
\"event i (...)\" it logs.
Example (bouncing ball):
  states = { x = 10.0, v = 0.0 }
  derivatives = { x = \"v\", v = \"-g\" }
  events = [{ when = \"x\", direction = \"falling\", set = { v = \"-e*v\" } }]",
    params: &[
        ParamSpec::optional("inputs", ParamKind::Structured, "[]", "input port names, e.g. [\"u\"]"),
        ParamSpec::optional(
            "params",
            ParamKind::Structured,
            "{}",
            "local constants: name = number, quantity or expression",
        ),
        ParamSpec::optional("states", ParamKind::Structured, "{}", "continuous states and their initial values"),
        ParamSpec::optional(
            "derivatives",
            ParamKind::Structured,
            "{}",
            "state name = derivative expression (every state needs one)",
        ),
        ParamSpec::optional(
            "outputs",
            ParamKind::Structured,
            "{}",
            "output port name = expression; default: one output per state",
        ),
        ParamSpec::optional(
            "discrete",
            ParamKind::Structured,
            "{}",
            "discrete variables (changed only by events) and initial values",
        ),
        ParamSpec::optional(
            "algebraic",
            ParamKind::Structured,
            "{}",
            "algebraic variables: name = { init = value, residual = \"expr\" } (driven to 0)",
        ),
        ParamSpec::optional(
            "events",
            ParamKind::Structured,
            "[]",
            "array of { when = expr, direction = \"rising\"|\"falling\"|\"both\", set = { name = expr } }",
        ),
    ],
    inputs: &[PortDecl::input(
        "<inputs>",
        "one port per name in `inputs`; feedthrough only if an output expression reads it",
    )],
    outputs: &[PortDecl::output("<outputs>", "one port per entry of `outputs` (or per state)")],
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

/// The `name = value` pairs of a table parameter, in order.
fn entries<'a>(
    ctx: &BuildCtx,
    name: &str,
    v: Option<&'a Spanned<Value>>,
) -> Result<Vec<(&'a str, &'a Spanned<Value>)>, ModelError> {
    match v.map(|v| &v.value) {
        None => Ok(Vec::new()),
        Some(Value::Table(t)) => Ok(t.iter().map(|(k, (_, v))| (k.as_str(), v)).collect()),
        Some(other) => {
            Err(ctx.error(name, format!("`{name}` must be a table such as {{ x = 1.0 }}, found {}", other.kind())))
        }
    }
}

fn is_identifier(s: &str) -> bool {
    let mut chars = s.chars();
    chars.next().is_some_and(|c| c.is_ascii_alphabetic() || c == '_')
        && chars.all(|c| c.is_ascii_alphanumeric() || c == '_')
}

fn expression_text<'a>(
    ctx: &BuildCtx,
    v: &'a Spanned<Value>,
    what: &str,
) -> Result<std::borrow::Cow<'a, str>, ModelError> {
    match &v.value {
        Value::String(s) => Ok(s.as_str().into()),
        Value::Integer(i) => Ok(i.to_string().into()),
        Value::Float(f) => Ok(format!("{f:?}").into()),
        other => Err(ctx.error_at(
            ModelErrorKind::BadExpression,
            v.span,
            format!("{what} must be an expression string, found {}", other.kind()),
        )),
    }
}

fn build(ctx: &BuildCtx) -> Result<Box<dyn Block>, ModelError> {
    let mut names: Vec<(String, blocksim_engine::source::Span)> = Vec::new();
    let mut declare = |ctx: &BuildCtx, name: &str, span| -> Result<(), ModelError> {
        if !is_identifier(name) {
            return Err(ctx.error_at(
                ModelErrorKind::BadValue,
                span,
                format!("`{name}` is not a valid name (letters, digits, _)"),
            ));
        }
        if name == "time" || blocksim_engine::expr::Constant::from_name(name).is_some() {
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
        Ok(())
    };

    // Inputs.
    let mut inputs = Vec::new();
    if let Some(v) = ctx.structured("inputs")? {
        let Value::Array(items) = &v.value else {
            return Err(ctx.error("inputs", "`inputs` must be an array of names, e.g. [\"u\"]"));
        };
        for item in items {
            let Some(name) = item.value.as_str() else {
                return Err(ctx.error_at(ModelErrorKind::BadValue, item.span, "input names are strings"));
            };
            declare(ctx, name, item.span)?;
            inputs.push(name.to_string());
        }
    }

    // Local constants, each may use the earlier ones and the model's parameters.
    let mut locals: Vec<(String, Quantity)> = Vec::new();
    for (name, v) in entries(ctx, "params", ctx.structured("params")?)? {
        declare(ctx, name, v.span)?;
        let q = ctx.eval_quantity_with(v, &|n| locals.iter().find(|(l, _)| l == n).map(|(_, q)| *q))?;
        locals.push((name.to_string(), q));
    }
    let constant = |n: &str| locals.iter().find(|(l, _)| l == n).map(|(_, q)| *q).or_else(|| ctx.scope.get(n).copied());

    let initial = |v: &Spanned<Value>| {
        ctx.eval_quantity_with(v, &|n| locals.iter().find(|(l, _)| l == n).map(|(_, q)| *q)).map(|q| q.value)
    };
    let mut states = Vec::new();
    let mut x0 = Vec::new();
    for (name, v) in entries(ctx, "states", ctx.structured("states")?)? {
        declare(ctx, name, v.span)?;
        states.push(name.to_string());
        x0.push(initial(v)?);
    }
    let mut residual_values: Vec<&Spanned<Value>> = Vec::new();
    for (name, v) in entries(ctx, "algebraic", ctx.structured("algebraic")?)? {
        declare(ctx, name, v.span)?;
        let Value::Table(t) = &v.value else {
            return Err(ctx.error_at(
                ModelErrorKind::BadValue,
                v.span,
                format!("algebraic variable `{name}` must be {{ init = ..., residual = \"...\" }}"),
            ));
        };
        for (key, (kspan, _)) in t {
            if key != "init" && key != "residual" {
                return Err(ctx
                    .error_at(ModelErrorKind::UnknownParameter, *kspan, format!("unknown key `{key}` in `{name}`"))
                    .with_help("an algebraic variable has `init` and `residual`"));
            }
        }
        let Some((_, residual)) = t.get("residual") else {
            return Err(ctx.error_at(ModelErrorKind::MissingParameter, v.span, format!("`{name}` needs a `residual`")));
        };
        states.push(name.to_string());
        x0.push(match t.get("init") {
            Some((_, init)) => initial(init)?,
            None => 0.0,
        });
        residual_values.push(residual);
    }
    let n_differential = states.len() - residual_values.len();
    let mut discrete_names = Vec::new();
    let mut discrete = Vec::new();
    for (name, v) in entries(ctx, "discrete", ctx.structured("discrete")?)? {
        declare(ctx, name, v.span)?;
        discrete_names.push(name.to_string());
        discrete.push(initial(v)?);
    }

    let resolve = |n: &str| -> Option<Slot> {
        if n == "time" {
            return Some(Slot::Time);
        }
        let var = |bank, list: &[String]| list.iter().position(|s| s == n).map(|i| Slot::Var { bank, index: i as u32 });
        var(STATES, &states)
            .or_else(|| var(INPUTS, &inputs))
            .or_else(|| var(DISCRETE, &discrete_names))
            .or_else(|| constant(n).map(|q| Slot::Const(q.value)))
    };
    let compile_full = |v: &Spanned<Value>, what: &str| -> Result<Compiled, ModelError> {
        let text = expression_text(ctx, v, what)?;
        let parsed = expr::parse(&text).map_err(|e| expr_error(ctx, v, e))?;
        let code = expr::compile(&parsed, &resolve).map_err(|e| {
            let mut err = expr_error(ctx, v, e);
            if err.help.is_none() {
                err = err.with_help("names available: the block's inputs, states, discrete variables, params, the model's [parameters] and `time`");
            }
            err
        })?;
        Ok(Compiled { expr: parsed, code, text: text.into_owned() })
    };
    let compile = |v: &Spanned<Value>, what: &str| compile_full(v, what).map(|c| c.code);

    let derivative_table = entries(ctx, "derivatives", ctx.structured("derivatives")?)?;
    for (name, v) in &derivative_table {
        if !states[..n_differential].iter().any(|s| s == name) {
            return Err(ctx
                .error_at(ModelErrorKind::BadValue, v.span, format!("derivative of `{name}`, which is not in `states`"))
                .with_help_opt(blocksim_engine::error::suggestion(name, states.iter().map(String::as_str))));
        }
    }
    let mut derivative_exprs = Vec::new();
    for s in &states[..n_differential] {
        let Some((_, v)) = derivative_table.iter().find(|(n, _)| n == s) else {
            return Err(ctx
                .error("derivatives", format!("state `{s}` has no derivative"))
                .with_help(format!("add {s} = \"...\" to `derivatives`")));
        };
        derivative_exprs.push(compile_full(v, "a derivative")?);
    }
    for v in &residual_values {
        derivative_exprs.push(compile_full(v, "a residual")?);
    }

    let mut output_exprs: Vec<(String, Compiled)> = Vec::new();
    let output_table = entries(ctx, "outputs", ctx.structured("outputs")?)?;
    if output_table.is_empty() {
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
        for (name, v) in &output_table {
            if !is_identifier(name) {
                return Err(ctx.error_at(
                    ModelErrorKind::BadValue,
                    v.span,
                    format!("`{name}` is not a valid port name"),
                ));
            }
            output_exprs.push((name.to_string(), compile_full(v, "an output")?));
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
    let algebraic: Vec<bool> = (0..states.len()).map(|i| i >= n_differential).collect();
    let feedthrough = (0..inputs.len())
        .map(|i| outputs.iter().any(|(_, c)| c.loads().any(|s| s == Slot::Var { bank: INPUTS, index: i as u32 })))
        .collect();

    let mut events = Vec::new();
    if let Some(v) = ctx.structured("events")? {
        let Value::Array(items) = &v.value else {
            return Err(ctx.error("events", "`events` must be an array of { when = ..., set = { ... } }"));
        };
        for item in items {
            events.push(event(ctx, item, &compile, &states, &discrete_names)?);
        }
    }
    let scratch = vec![0.0; events.iter().map(|e| e.set.len()).max().unwrap_or(0)];
    Ok(Box::new(Equations {
        inputs,
        states,
        algebraic,
        x0,
        derivatives,
        outputs,
        derivative_texts,
        output_texts,
        partials,
        feedthrough,
        discrete,
        events,
        scratch,
    }))
}

fn expr_error(ctx: &BuildCtx, v: &Spanned<Value>, e: expr::ExprError) -> ModelError {
    let span = if matches!(v.value, Value::String(_)) { v.span.inside_string(e.offset, e.len) } else { v.span };
    ctx.error_at(e.kind, span, e.message).with_help_opt(e.help)
}

/// Compiles one expression value of the block, with errors at its place in the file.
type CompileFn<'a> = dyn Fn(&Spanned<Value>, &str) -> Result<CompiledExpr, ModelError> + 'a;

fn event(
    ctx: &BuildCtx,
    item: &Spanned<Value>,
    compile: &CompileFn,
    states: &[String],
    discrete: &[String],
) -> Result<Event, ModelError> {
    let Value::Table(t) = &item.value else {
        return Err(ctx.error_at(
            ModelErrorKind::BadValue,
            item.span,
            "an event is a table { when = \"...\", set = { ... } }",
        ));
    };
    let t: &Table = t;
    for (key, (kspan, _)) in t {
        if !["when", "direction", "set"].contains(&key.as_str()) {
            return Err(ctx
                .error_at(ModelErrorKind::UnknownParameter, *kspan, format!("unknown key `{key}` in an event"))
                .with_help("an event has `when`, `direction` and `set`"));
        }
    }
    let Some((_, when_v)) = t.get("when") else {
        return Err(ctx.error_at(ModelErrorKind::MissingParameter, item.span, "event without `when`"));
    };
    let when = compile(when_v, "`when`")?;
    let text = when_v.value.as_str().unwrap_or("?").to_string();
    let direction = match t.get("direction") {
        None => Direction::Both,
        Some((_, d)) => match d.value.as_str() {
            Some("rising") => Direction::Rising,
            Some("falling") => Direction::Falling,
            Some("both") => Direction::Both,
            _ => {
                return Err(ctx.error_at(
                    ModelErrorKind::BadValue,
                    d.span,
                    "direction is \"rising\", \"falling\" or \"both\"",
                ))
            }
        },
    };
    let mut set = Vec::new();
    if let Some((_, s)) = t.get("set") {
        let Value::Table(assign) = &s.value else {
            return Err(ctx.error_at(ModelErrorKind::BadValue, s.span, "`set` is a table { name = \"expression\" }"));
        };
        for (name, (kspan, v)) in assign {
            let target = match (states.iter().position(|x| x == name), discrete.iter().position(|x| x == name)) {
                (Some(i), _) => Target::State(i),
                (None, Some(i)) => Target::Discrete(i),
                _ => {
                    let all = states.iter().chain(discrete).map(String::as_str);
                    return Err(ctx
                        .error_at(
                            ModelErrorKind::BadValue,
                            *kspan,
                            format!("an event can set states and discrete variables; `{name}` is neither"),
                        )
                        .with_help_opt(blocksim_engine::error::suggestion(name, all)));
                }
            };
            set.push((target, name.clone(), compile(v, "an assignment")?));
        }
    }
    Ok(Event { when, text, direction, set })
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
            outputs: self.outputs.iter().map(|(n, _)| Port::like(&spec.outputs[OUTPUT_PATTERN], n.clone())).collect(),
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

    fn outputs(&self, ctx: &Ctx, y: &mut [f64]) {
        let banks = [ctx.x, ctx.u, &self.discrete[..]];
        for (yi, (_, e)) in y.iter_mut().zip(&self.outputs) {
            *yi = e.eval(ctx.t, &banks);
        }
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
}
