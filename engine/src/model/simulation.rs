//! The `[simulation]` table: time span, solver and output grid.

use blocksim_solvers::{Method, SolverOptions};

use crate::build::Scope;
use crate::defaults;
use crate::dim::Dim;
use crate::error::{suggestion, ModelError, ModelErrorKind};
use crate::expr;
use crate::source::{SourceMap, Span};
use crate::value::{Spanned, Table, Value};

/// `[simulation] solver`: the method and its settings.
#[derive(Debug, Clone, PartialEq)]
pub struct SolverSpec {
    /// `method`; the default method without one.
    pub method: Method,
    /// The settings given (`step`, `rtol`, `atol`, `max_step`, ...), the solvers'
    /// defaults for the others; times in seconds.
    pub options: SolverOptions,
    /// Whether `max_step` was given (otherwise a default from the time span applies).
    pub max_step_given: bool,
}

/// `[simulation] output`: which signals are logged, and when.
#[derive(Debug, Clone, PartialEq)]
pub struct OutputSpec {
    /// Output grid spacing; `None` records every accepted solver step.
    pub step_s: Option<f64>,
    /// Signals to log (`block.port`); `None` logs every block output.
    pub signals: Option<Vec<Spanned<String>>>,
    /// Named groups of logged signals, for viewers (`groups = { speeds = ["engine.w"] }`).
    pub groups: Vec<(String, Vec<Spanned<String>>)>,
}

/// A model's `[simulation]` table, read and checked.
#[derive(Debug, Clone, PartialEq)]
pub struct SimulationSpec {
    /// `start_time` (s), 0 without one.
    pub start_time_s: f64,
    /// `stop_time` (s), after the start.
    pub stop_time_s: f64,
    /// `solver`.
    pub solver: SolverSpec,
    /// `output`.
    pub output: OutputSpec,
    /// The `[simulation]` table, for errors about settings.
    pub span: Span,
}

struct Reader<'a> {
    sources: &'a SourceMap,
    scope: &'a Scope,
}

impl Reader<'_> {
    fn unknown_keys(&self, table: &Table, allowed: &[&str], what: &str) -> Result<(), ModelError> {
        for (key, (span, _)) in table {
            if !allowed.contains(&key.as_str()) {
                return Err(ModelError::at(
                    ModelErrorKind::UnknownParameter,
                    self.sources,
                    *span,
                    format!("unknown key `{key}` in {what}"),
                )
                .with_help_opt(suggestion(key, allowed.iter().copied())));
            }
        }
        Ok(())
    }

    fn scalar(&self, v: &Spanned<Value>, dim: Dim, what: &str) -> Result<f64, ModelError> {
        let q = match &v.value {
            Value::Integer(i) => crate::Quantity::plain(*i as f64),
            Value::Float(f) => crate::Quantity::plain(*f),
            Value::String(s) => expr::eval_text(s, &|n| self.scope.get(n).copied()).map_err(|e| {
                ModelError::at(e.kind, self.sources, v.span.inside_string(e.offset, e.len), e.message)
                    .with_help_opt(e.help)
            })?,
            other => {
                return Err(ModelError::at(
                    ModelErrorKind::BadValue,
                    self.sources,
                    v.span,
                    format!("{what} must be a number or a quantity, found {}", other.kind()),
                ))
            }
        };
        if !q.fits(Some(dim)) {
            return Err(ModelError::at(
                ModelErrorKind::Dimension,
                self.sources,
                v.span,
                format!("{what} must be a {} ({})", dim.name().unwrap_or("value"), dim.si_unit()),
            ));
        }
        if !q.value.is_finite() {
            return Err(ModelError::at(
                ModelErrorKind::BadValue,
                self.sources,
                v.span,
                format!("{what} must be finite"),
            ));
        }
        Ok(q.value)
    }

    fn positive(&self, v: &Spanned<Value>, dim: Dim, what: &str) -> Result<f64, ModelError> {
        let x = self.scalar(v, dim, what)?;
        if x <= 0.0 {
            return Err(ModelError::at(
                ModelErrorKind::BadValue,
                self.sources,
                v.span,
                format!("{what} must be positive"),
            ));
        }
        Ok(x)
    }

    fn table<'v>(&self, v: &'v Spanned<Value>, what: &str) -> Result<&'v Table, ModelError> {
        v.value.as_table().ok_or_else(|| {
            ModelError::at(
                ModelErrorKind::BadValue,
                self.sources,
                v.span,
                format!("{what} must be a table such as {{ method = \"dopri5\" }}, found {}", v.value.kind()),
            )
        })
    }
}

/// Read `[simulation]`.
pub fn read(v: &Spanned<Value>, sources: &SourceMap, scope: &Scope) -> Result<SimulationSpec, ModelError> {
    let r = Reader { sources, scope };
    let table = r.table(v, "[simulation]")?;
    r.unknown_keys(table, &["start_time", "stop_time", "solver", "output"], "[simulation]")?;
    let start_time_s = match table.get("start_time") {
        Some((_, v)) => r.scalar(v, Dim::TIME, "start_time")?,
        None => 0.0,
    };
    let Some((_, stop)) = table.get("stop_time") else {
        return Err(ModelError::at(
            ModelErrorKind::MissingParameter,
            sources,
            v.span,
            "[simulation] needs `stop_time`",
        )
        .with_help("add e.g. `stop_time = \"2 s\"`"));
    };
    let stop_time_s = r.scalar(stop, Dim::TIME, "stop_time")?;
    if stop_time_s <= start_time_s {
        return Err(ModelError::at(ModelErrorKind::BadValue, sources, stop.span, "stop_time must be after start_time"));
    }

    let mut solver = SolverSpec { method: defaults::METHOD, options: SolverOptions::default(), max_step_given: false };
    if let Some((_, sv)) = table.get("solver") {
        let st = r.table(sv, "solver")?;
        r.unknown_keys(
            st,
            &[
                "method",
                "step",
                "rtol",
                "atol",
                "max_step",
                "initial_step",
                "extrapolation_order",
                "newton_iterations",
                "max_order",
            ],
            "solver",
        )?;
        if let Some((_, m)) = st.get("method") {
            solver.method = method(m, sources)?;
        }
        let o = &mut solver.options;
        if let Some((_, x)) = st.get("step") {
            o.step = Some(r.positive(x, Dim::TIME, "step")?);
        }
        if let Some((_, x)) = st.get("rtol") {
            o.rtol = r.positive(x, Dim::DIMENSIONLESS, "rtol")?;
        }
        if let Some((_, x)) = st.get("atol") {
            o.atol = r.positive(x, Dim::DIMENSIONLESS, "atol")?;
        }
        if let Some((_, x)) = st.get("max_step") {
            o.max_step = r.positive(x, Dim::TIME, "max_step")?;
            solver.max_step_given = true;
        }
        if let Some((_, x)) = st.get("initial_step") {
            o.initial_step = Some(r.positive(x, Dim::TIME, "initial_step")?);
        }
        for (key, field, range) in [
            ("extrapolation_order", &mut o.extrapolation_order, 1..=4),
            ("newton_iterations", &mut o.newton_iterations, 1..=100),
            ("max_order", &mut o.max_order, 1..=5),
        ] {
            if let Some((_, x)) = st.get(key) {
                let v = r.scalar(x, Dim::DIMENSIONLESS, key)?;
                if v.fract() != 0.0 || !range.contains(&(v as u32)) || v < 0.0 {
                    return Err(ModelError::at(
                        ModelErrorKind::BadValue,
                        sources,
                        x.span,
                        format!("{key} must be a whole number from {} to {}", range.start(), range.end()),
                    ));
                }
                *field = v as u32;
            }
        }
        if solver.method.is_fixed_step() && o.step.is_none() {
            return Err(ModelError::at(
                ModelErrorKind::MissingParameter,
                sources,
                sv.span,
                format!("fixed-step method `{}` needs a `step`", solver.method.name()),
            )
            .with_help("e.g. solver = { method = \"rk4\", step = \"0.1 ms\" }"));
        }
    }

    let mut output = OutputSpec { step_s: None, signals: None, groups: Vec::new() };
    if let Some((_, ov)) = table.get("output") {
        let ot = r.table(ov, "output")?;
        r.unknown_keys(ot, &["step", "signals", "groups"], "output")?;
        if let Some((_, x)) = ot.get("step") {
            output.step_s = Some(r.positive(x, Dim::TIME, "output step")?);
        }
        if let Some((_, list)) = ot.get("signals") {
            output.signals = Some(string_list(list, sources)?);
        }
        if let Some((_, groups)) = ot.get("groups") {
            let gt = r.table(groups, "output groups")?;
            for (name, (_, members)) in gt {
                output.groups.push((name.clone(), string_list(members, sources)?));
            }
        }
    }
    Ok(SimulationSpec { start_time_s, stop_time_s, solver, output, span: v.span })
}

/// A solver method name, with the nearest known name on a typo.
pub fn method(v: &Spanned<Value>, sources: &SourceMap) -> Result<Method, ModelError> {
    let name = v.value.as_str().ok_or_else(|| {
        ModelError::at(ModelErrorKind::BadValue, sources, v.span, "solver method must be a string such as \"dopri5\"")
    })?;
    Method::from_name(name).ok_or_else(|| {
        ModelError::at(ModelErrorKind::BadValue, sources, v.span, format!("unknown solver method `{name}`"))
            .with_help_opt(suggestion(name, Method::ALL.iter().map(|m| m.name())))
    })
}

/// An array of "block.port" strings.
fn string_list(list: &Spanned<Value>, sources: &SourceMap) -> Result<Vec<Spanned<String>>, ModelError> {
    let Value::Array(items) = &list.value else {
        return Err(ModelError::at(
            ModelErrorKind::BadValue,
            sources,
            list.span,
            "expected an array of \"block.port\" strings",
        ));
    };
    items
        .iter()
        .map(|item| match &item.value {
            Value::String(s) => Ok(Spanned::new(s.clone(), item.span)),
            other => Err(ModelError::at(
                ModelErrorKind::BadValue,
                sources,
                item.span,
                format!("expected a \"block.port\" string, found {}", other.kind()),
            )),
        })
        .collect()
}
