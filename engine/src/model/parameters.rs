//! Evaluating a file's `[parameters]` table into a scope: each entry may use the others
//! (in any order; cycles are errors), and the including file or the command line may
//! override entries.

use indexmap::IndexMap;

use crate::build::Scope;
use crate::dim::Dim;
use crate::error::{suggestion, ModelError, ModelErrorKind};
use crate::expr;
use crate::quantity::Quantity;
use crate::source::{SourceMap, Span};
use crate::units;
use crate::value::{Spanned, Table, Value};
use crate::Warning;

/// A value that replaces a parameter's own, already evaluated where it was written.
#[derive(Debug, Clone)]
pub struct ParamOverride {
    /// In SI units; its dimension if it was written with units (a bare number takes the
    /// parameter's own).
    pub value: Quantity,
    /// Where the override was written (`None` for the command line).
    pub span: Option<Span>,
    /// How to name the override's origin in messages (`--set Je=0.3`, `block sync1`).
    pub origin: String,
    /// The `--set`s its value derives from (a subsystem instance's key written as an
    /// expression of the including file's parameters).
    pub derived_from: Vec<Derivation>,
}

/// How a `--set` reached a parameter. A value a block rejects may be one the model's
/// author never wrote: `--set m_vehicle="1800 kg"` makes `J_wheel = "J_w - m_vehicle *
/// r_wheel^2"` negative. The error points at `J_wheel`'s use; this says why it changed.
#[derive(Debug, Clone, PartialEq)]
pub struct Derivation {
    /// The parameter, then each one it derives from, ending with the one the `--set`
    /// names; those of a subsystem instance are named `instance/name`.
    pub through: Vec<String>,
    /// The override as typed: `--set m_vehicle=1800 kg`.
    pub origin: String,
}

impl Derivation {
    fn from_override(parameter: String, origin: &str) -> Self {
        Derivation { through: vec![parameter], origin: origin.to_string() }
    }

    /// The same override, reaching `parameter` through this one.
    fn reaching(&self, parameter: String) -> Self {
        let mut through = Vec::with_capacity(self.through.len() + 1);
        through.push(parameter);
        through.extend(self.through.iter().cloned());
        Derivation { through, origin: self.origin.clone() }
    }

    /// One line for an error: "`J_wheel` = -29 kg*m^2 derives from `m_vehicle`, set by
    /// --set m_vehicle=1800 kg".
    pub fn describe(&self, value: Option<Quantity>) -> String {
        let [name, from @ ..] = self.through.as_slice() else { return format!("set by {}", self.origin) };
        let mut text = format!("`{name}`");
        if let Some(q) = value {
            text.push_str(&format!(" = {}", show_quantity(q)));
        }
        match from {
            [] => text.push_str(&format!(" is set by {}", self.origin)),
            [first, rest @ ..] => {
                text.push_str(&format!(" derives from `{first}`"));
                for r in rest {
                    text.push_str(&format!(", which derives from `{r}`"));
                }
                text.push_str(&format!(", set by {}", self.origin));
            }
        }
        text
    }
}

/// The parameters of one file that a `--set` reached, each with how: one derivation
/// for each `--set` that reaches it.
pub type Derivations = IndexMap<String, Vec<Derivation>>;

/// A file's `[parameters]`, evaluated.
pub struct Evaluated {
    /// Every entry's value, overrides applied, in table order.
    pub scope: Scope,
    /// The entries a `--set` reached, and how.
    pub derivations: Derivations,
}

/// The notes for an error about an expression that uses `names`: how each that a
/// `--set` reached got its value.
pub fn derivation_notes<'n>(
    names: impl IntoIterator<Item = &'n str>,
    scope: &Scope,
    derivations: &Derivations,
) -> Vec<String> {
    let mut notes = Vec::new();
    for name in names {
        for d in derivations.get(name).into_iter().flatten() {
            let note = d.describe(scope.get(name).copied());
            if !notes.contains(&note) {
                notes.push(note);
            }
        }
    }
    notes
}

/// A value as an error shows it: the SI number and unit.
fn show_quantity(q: Quantity) -> String {
    match q.dim {
        Some(d) if !d.is_dimensionless() => format!("{} {}", q.value, d.si_unit()),
        _ => format!("{}", q.value),
    }
}

impl ParamOverride {
    fn is_from_command_line(&self) -> bool {
        self.span.is_none()
    }
}

enum State {
    Pending,
    InProgress,
    Done(Quantity),
}

/// Evaluate `table` with `overrides` applied. Every override must name an entry. What
/// is allowed but likely not meant is added to `warnings`. `prefix` is the subsystem
/// instance's (`vehicle/`), empty at the top, to name its parameters in messages.
pub fn evaluate(
    table: Option<&Spanned<Value>>,
    overrides: &IndexMap<String, ParamOverride>,
    sources: &SourceMap,
    table_span_for_errors: Span,
    prefix: &str,
    warnings: &mut Vec<Warning>,
) -> Result<Evaluated, ModelError> {
    let empty = Table::new();
    let entries = match table.map(|t| &t.value) {
        Some(Value::Table(t)) => t,
        Some(other) => {
            let span = table.map_or(table_span_for_errors, |t| t.span);
            return Err(ModelError::at(
                ModelErrorKind::BadValue,
                sources,
                span,
                format!("[parameters] must be a table, found {}", other.kind()),
            ));
        }
        None => &empty,
    };
    for (name, ov) in overrides {
        if !entries.contains_key(name) {
            let msg = format!("{} sets parameter `{name}`, which is not in [parameters]", ov.origin);
            let help = suggestion(name, entries.keys().map(String::as_str));
            let err = match ov.span {
                Some(span) => ModelError::at(ModelErrorKind::UnknownParameter, sources, span, msg),
                None => ModelError::plain(ModelErrorKind::UnknownParameter, msg),
            };
            return Err(err.with_help_opt(help));
        }
    }
    // Expressions read `pi` and `inf` as the constants, so a parameter of that name would
    // be defined and never used.
    if let Some((name, (key_span, _))) =
        entries.iter().find(|(name, _)| crate::expr::Constant::from_name(name).is_some())
    {
        return Err(ModelError::at(
            ModelErrorKind::BadValue,
            sources,
            *key_span,
            format!("`{name}` is a built-in constant, which expressions would read instead of this parameter"),
        )
        .with_help("choose another name"));
    }
    let mut eval = Evaluator {
        entries,
        overrides,
        sources,
        state: entries.keys().map(|k| (k.as_str(), State::Pending)).collect(),
        derivations: Derivations::new(),
        prefix,
        warnings,
    };
    let mut scope = Scope::new();
    for name in entries.keys() {
        let q = eval.value_of(name)?;
        scope.insert(name.clone(), q);
    }
    Ok(Evaluated { scope, derivations: eval.derivations })
}

struct Evaluator<'a> {
    entries: &'a Table,
    overrides: &'a IndexMap<String, ParamOverride>,
    sources: &'a SourceMap,
    state: IndexMap<&'a str, State>,
    derivations: Derivations,
    prefix: &'a str,
    warnings: &'a mut Vec<Warning>,
}

impl<'a> Evaluator<'a> {
    fn value_of(&mut self, name: &str) -> Result<Quantity, ModelError> {
        match self.state.get(name) {
            Some(State::Done(q)) => return Ok(*q),
            Some(State::InProgress) => {
                let (key_span, _) = &self.entries[name];
                return Err(ModelError::at(
                    ModelErrorKind::BadExpression,
                    self.sources,
                    *key_span,
                    format!("parameter `{name}` depends on itself"),
                ));
            }
            Some(State::Pending) => {}
            None => unreachable!("value_of is only called for entries"),
        }
        let Some((&key, _)) = self.state.get_key_value(name) else { unreachable!("checked above") };
        self.state.insert(key, State::InProgress);
        let (_, value) = &self.entries[name];
        let own = self.evaluate_value(name, value)?;
        let q = match self.overrides.get(name) {
            Some(ov) => {
                if let (Some(d_own), Some(d_ov)) = (own.dim, ov.value.dim) {
                    if d_own != d_ov {
                        let msg = format!(
                            "{} gives `{name}` in {} ({}), but the model has it in {} ({})",
                            ov.origin,
                            d_ov.name().unwrap_or("other units"),
                            d_ov.si_unit(),
                            d_own.name().unwrap_or("other units"),
                            d_own.si_unit()
                        );
                        let err = match ov.span {
                            Some(span) => ModelError::at(ModelErrorKind::Dimension, self.sources, span, msg),
                            None => ModelError::plain(ModelErrorKind::Dimension, msg),
                        };
                        return Err(err);
                    }
                }
                if ov.is_from_command_line() && ov.value.dim.is_none() {
                    if let Some(w) = bare_number_warning(name, ov, own, value) {
                        self.warnings.push(w);
                    }
                }
                Quantity { value: ov.value.value, dim: ov.value.dim.or(own.dim) }
            }
            None => own,
        };
        let qualified = format!("{}{name}", self.prefix);
        let reached: Vec<Derivation> = match self.overrides.get(name) {
            Some(ov) if ov.is_from_command_line() => vec![Derivation::from_override(qualified, &ov.origin)],
            Some(ov) => ov.derived_from.iter().map(|d| d.reaching(qualified.clone())).collect(),
            None => {
                let mut reached: Vec<Derivation> = Vec::new();
                for dep in self.dependencies(name, value) {
                    for d in self.derivations.get(dep.as_str()).into_iter().flatten() {
                        if !reached.iter().any(|r| r.origin == d.origin) {
                            reached.push(d.reaching(qualified.clone()));
                        }
                    }
                }
                reached
            }
        };
        if !reached.is_empty() {
            self.derivations.insert(name.to_string(), reached);
        }
        self.state.insert(key, State::Done(q));
        Ok(q)
    }

    /// The other entries `value` uses, in order of first use.
    fn dependencies(&self, name: &str, value: &Spanned<Value>) -> Vec<String> {
        let Some(text) = value.value.as_str() else { return Vec::new() };
        let Ok(parsed) = expr::parse(text) else { return Vec::new() };
        parsed
            .variables()
            .into_iter()
            .filter(|dep| *dep != name && self.entries.contains_key(*dep))
            .map(str::to_string)
            .collect()
    }

    fn evaluate_value(&mut self, name: &str, value: &Spanned<Value>) -> Result<Quantity, ModelError> {
        match &value.value {
            Value::Integer(i) => Ok(Quantity::plain(*i as f64)),
            Value::Float(f) => Ok(Quantity::plain(*f)),
            Value::String(text) => {
                // Dependencies first, so that the lookup below only reads finished values.
                if let Ok(parsed) = expr::parse(text) {
                    for dep in parsed.variables() {
                        if self.entries.contains_key(dep) && dep != name {
                            self.value_of(dep)?;
                        } else if dep == name {
                            return Err(ModelError::at(
                                ModelErrorKind::BadExpression,
                                self.sources,
                                value.span,
                                format!("parameter `{name}` depends on itself"),
                            ));
                        }
                    }
                }
                let lookup = |n: &str| match self.state.get(n) {
                    Some(State::Done(q)) => Some(*q),
                    _ => None,
                };
                let result = expr::eval_text(text, &lookup);
                result.map_err(|e| {
                    let mut err =
                        ModelError::at(e.kind, self.sources, value.span.inside_string(e.offset, e.len), e.message)
                            .with_label(format!("in parameter `{name}`"))
                            .with_help_opt(e.help);
                    let scope: Scope = self
                        .state
                        .iter()
                        .filter_map(|(n, s)| match s {
                            State::Done(q) => Some((n.to_string(), *q)),
                            _ => None,
                        })
                        .collect();
                    let deps = self.dependencies(name, value);
                    for note in derivation_notes(deps.iter().map(String::as_str), &scope, &self.derivations) {
                        err = err.with_note(note);
                    }
                    err
                })
            }
            other => Err(ModelError::at(
                ModelErrorKind::BadValue,
                self.sources,
                value.span,
                format!("parameter `{name}` must be a number or a string with units, found {}", other.kind()),
            )),
        }
    }
}

/// `--set NAME=NUMBER` is SI, as a bare number in a model file is; but where the model
/// writes the parameter in another unit (`rate = "10 bar/s"`), a number typed on the
/// command line most likely means that unit, and taking it as SI would be silently off
/// by the unit's scale. `None` when the number means the same either way: the model's
/// value is itself a bare number or a ratio, or is written in the SI unit.
fn bare_number_warning(name: &str, ov: &ParamOverride, own: Quantity, written: &Spanned<Value>) -> Option<Warning> {
    let dim = own.dim?;
    let text = written.value.as_str()?;
    let unit = written_unit(text);
    let scale = unit.and_then(|u| units::parse_unit(u).ok()).map(|(scale, _)| scale);
    match scale {
        Some(1.0) => return None,
        None if dim.is_dimensionless() => return None,
        _ => {}
    }
    let v = ov.value.value;
    let taken = if dim.is_dimensionless() {
        format!("{v} (radians for an angle, a fraction rather than a percentage)")
    } else {
        format!("{v} {}", si_unit_text(dim))
    };
    let message = format!(
        "a bare number on the command line is in SI units: `{name}` is taken as {taken}, where the model writes \"{}\"",
        text.trim()
    );
    let (set_name, set_value) = ov.origin.split_once('=').unwrap_or((&ov.origin, ""));
    let help = match unit {
        Some(u) => format!("if you meant {u}, write {set_name}=\"{set_value} {u}\""),
        None => format!("write the unit to be sure, e.g. {set_name}=\"{set_value} {}\"", si_unit_text(dim)),
    };
    Some(Warning::new(vec![ov.origin.clone()], message).with_help(help))
}

/// The unit of a value written as a number and a unit (`"10 bar/s"` -> `bar/s`); `None`
/// for an expression or a bare number.
fn written_unit(text: &str) -> Option<&str> {
    let (number, unit) = text.trim().split_once(char::is_whitespace)?;
    let unit = unit.trim();
    (number.parse::<f64>().is_ok() && units::parse_quantity(text).is_ok()).then_some(unit)
}

/// The SI unit to show for `dim`: its own if it has a name, else a named one per second
/// or times a second (a pressure rate is "Pa/s", not "kg/m/s^3").
fn si_unit_text(dim: Dim) -> String {
    if dim.name().is_some() {
        return dim.si_unit();
    }
    if let Some(d) = units::checked_mul(dim, Dim::TIME, false).filter(|d| d.name().is_some()) {
        return format!("{}/s", d.si_unit());
    }
    if let Some(d) = units::checked_mul(dim, Dim::TIME, true).filter(|d| d.name().is_some()) {
        return format!("{}*s", d.si_unit());
    }
    dim.si_unit()
}
