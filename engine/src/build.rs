//! What a block type's constructor is given: its parameters, validated against its
//! [`BlockSpec`] and evaluated to SI values, plus the means to report errors at the
//! place in the model file where a parameter was written.

use indexmap::IndexMap;
use std::path::{Path, PathBuf};

use crate::block::{Block, BlockSpec, ParamKind, ParamSpec, Presence};
use crate::dim::Dim;
use crate::error::{suggestion, ModelError, ModelErrorKind};
use crate::expr;
use crate::quantity::Quantity;
use crate::source::{SourceMap, Span};
use crate::value::{Spanned, Value};

/// Model parameters visible to a block: `[parameters]` of the file the block is written
/// in, after overrides, evaluated.
pub type Scope = IndexMap<String, Quantity>;

/// A validated parameter value, one variant per [`ParamKind`].
#[derive(Debug, Clone, PartialEq)]
pub enum ParamValue {
    /// In SI units, dimension checked.
    Scalar(f64),
    /// A whole number.
    Integer(i64),
    /// A flag.
    Bool(bool),
    /// A `Text` parameter, one of its choices if it has any; also the default of a
    /// `Structured` one, which stands for "left out" (see [`BuildCtx::structured`]).
    Text(String),
    /// Each element in SI units, dimension checked.
    List(Vec<f64>),
    /// Rows of equal length, each entry in SI units of one dimension.
    Table(Matrix),
    /// As written, for the block to interpret.
    Structured(Spanned<Value>),
}

/// A `Table` parameter as read: rows of equal length, in SI units, of one dimension.
#[derive(Debug, Clone, PartialEq)]
pub struct Matrix {
    /// Number of rows (>= 1).
    pub rows: usize,
    /// Number of entries in each row (>= 1).
    pub cols: usize,
    /// Row-major, `rows x cols`.
    pub values: Vec<f64>,
    /// Dimension of the entries: the kind's, or that of the first quantity written
    /// (`None` if all are plain numbers).
    pub dim: Option<Dim>,
}

impl Matrix {
    /// Entry (row, col).
    pub fn at(&self, row: usize, col: usize) -> f64 {
        self.values[row * self.cols + col]
    }
}

/// The first number of `value` (a scalar, or an element of a list or table) outside
/// `p`'s bound, if any.
fn outside_bound(p: &ParamSpec, value: &ParamValue) -> Option<f64> {
    let numbers: &[f64] = match value {
        ParamValue::Scalar(x) => std::slice::from_ref(x),
        ParamValue::Integer(i) => return (!p.bound.admits(*i as f64)).then_some(*i as f64),
        ParamValue::List(xs) | ParamValue::Table(Matrix { values: xs, .. }) => xs,
        _ => &[],
    };
    numbers.iter().copied().find(|x| !p.bound.admits(*x))
}

#[derive(Debug, Clone)]
struct Param {
    value: ParamValue,
    /// Where it was written; `None` for a default.
    span: Option<Span>,
}

/// The constructor of one block type.
pub type BuildFn = fn(&BuildCtx) -> Result<Box<dyn Block>, ModelError>;

/// A block type in the library: its metadata and its constructor.
#[derive(Clone, Copy)]
pub struct BlockType {
    /// Name, documentation and parameters, validated before `build` is called.
    pub spec: &'static BlockSpec,
    /// Builds one instance from a context validated against `spec`.
    pub build: BuildFn,
}

/// Construction context of one block instance.
pub struct BuildCtx<'a> {
    /// Hierarchical name of the instance (`sync1/detent`), for messages.
    pub block_name: &'a str,
    /// The block type's spec the parameters were validated against.
    pub spec: &'static BlockSpec,
    /// The model's files, for errors at a place in them.
    pub sources: &'a SourceMap,
    /// The `[parameters]` the block's expressions may use (see [`Scope`]).
    pub scope: &'a Scope,
    /// Directory of the file the block is written in; data paths are relative to it.
    pub base_dir: &'a Path,
    /// Span of the block's `[blocks.NAME]` table (for errors not tied to a parameter).
    pub block_span: Span,
    params: IndexMap<&'static str, Param>,
    /// Reading a settings table (`[simulation]`, its `solver`), named by the spec's
    /// `type_name`, rather than a block: only the messages differ.
    settings: bool,
}

impl<'a> BuildCtx<'a> {
    /// Validate `given` (parameter name -> (key span, value), without `type`) against the
    /// spec: unknown names (with the nearest known one), missing required ones, kinds and
    /// dimensions.
    pub fn new(
        block_name: &'a str,
        spec: &'static BlockSpec,
        given: &[(String, Span, Spanned<Value>)],
        sources: &'a SourceMap,
        scope: &'a Scope,
        base_dir: &'a Path,
        block_span: Span,
    ) -> Result<Self, ModelError> {
        let ctx = BuildCtx {
            block_name,
            spec,
            sources,
            scope,
            base_dir,
            block_span,
            params: IndexMap::new(),
            settings: false,
        };
        ctx.read(given)
    }

    /// Validate the keys of a settings table such as `[simulation]` (`spec.type_name`
    /// names it in messages: `` `rtol` in [simulation] solver must be > 0 ``) as a block's
    /// parameters are validated; `table_span` is where the table was written.
    pub fn for_settings(
        spec: &'static BlockSpec,
        given: &[(String, Span, Spanned<Value>)],
        sources: &'a SourceMap,
        scope: &'a Scope,
        table_span: Span,
    ) -> Result<Self, ModelError> {
        let ctx = BuildCtx {
            block_name: spec.type_name,
            spec,
            sources,
            scope,
            base_dir: Path::new(""),
            block_span: table_span,
            params: IndexMap::new(),
            settings: true,
        };
        ctx.read(given)
    }

    /// How messages name parameter `key`: `` parameter `k` of block `b` `` or
    /// `` `k` in [simulation] ``.
    fn subject(&self, key: &str) -> String {
        if self.settings {
            format!("`{key}` in {}", self.block_name)
        } else {
            format!("parameter `{key}` of block `{}`", self.block_name)
        }
    }

    /// The label under an error's snippet: `in block `b`` or `in [simulation]`.
    fn owner_label(&self) -> String {
        if self.settings {
            format!("in {}", self.block_name)
        } else {
            format!("in block `{}`", self.block_name)
        }
    }

    fn read(mut self, given: &[(String, Span, Spanned<Value>)]) -> Result<Self, ModelError> {
        let (spec, sources, block_name, block_span) = (self.spec, self.sources, self.block_name, self.block_span);
        for (name, key_span, _) in given {
            if spec.param(name).is_none() {
                let names = spec.params.iter().map(|p| p.name);
                let (message, elsewhere) = if self.settings {
                    (format!("unknown key `{name}` in {block_name}"), None)
                } else {
                    (
                        format!("block `{block_name}` of type `{}` has no parameter `{name}`", spec.type_name),
                        Some(format!("`blocksim blocks {}` lists its parameters", spec.type_name)),
                    )
                };
                return Err(ModelError::at(ModelErrorKind::UnknownParameter, sources, *key_span, message)
                    .with_label(if self.settings { "unknown key" } else { "unknown parameter" })
                    .with_help_opt(suggestion(name, names).or(elsewhere)));
            }
        }
        let ctx = &mut self;
        for p in spec.params {
            let written = given.iter().find(|(n, _, _)| n == p.name);
            let param = match (written, p.presence) {
                (Some((_, _, v)), _) => {
                    let value = ctx.convert(p.name, p.kind, v)?;
                    ctx.check_bound(p, &value, v)?;
                    Param { value, span: Some(v.span) }
                }
                (None, Presence::Default(default)) => {
                    let value = ctx.convert_default(p.name, p.kind, default)?;
                    if outside_bound(p, &value).is_some() {
                        return Err(ctx.error_at(
                            ModelErrorKind::BadValue,
                            block_span,
                            format!("internal: the default {default} of `{}` in block type `{}` is outside its bound (a sentinel? declare it omittable)", p.name, spec.type_name),
                        ));
                    }
                    Param { value, span: None }
                }
                (None, Presence::Optional) => continue,
                (None, Presence::Required) => {
                    let (message, label) = if ctx.settings {
                        (format!("{block_name} needs `{}`", p.name), "in this table")
                    } else {
                        (
                            format!("block `{block_name}` of type `{}` needs parameter `{}`", spec.type_name, p.name),
                            "in this block",
                        )
                    };
                    return Err(ModelError::at(ModelErrorKind::MissingParameter, sources, block_span, message)
                        .with_label(label)
                        .with_help(format!("add `{} = ...` ({})", p.name, p.doc)));
                }
            };
            ctx.params.insert(p.name, param);
        }
        Ok(self)
    }

    /// `value`, written as `v`, within `p`'s bound; else an error there.
    fn check_bound(&self, p: &ParamSpec, value: &ParamValue, v: &Spanned<Value>) -> Result<(), ModelError> {
        let (Some(x), Some(bound)) = (outside_bound(p, value), p.bound.text()) else {
            return Ok(());
        };
        let what = if matches!(value, ParamValue::List(_) | ParamValue::Table(_)) { "every element of" } else { "" };
        Err(self
            .error_at(
                ModelErrorKind::BadValue,
                v.span,
                format!("{what} {} must be {bound}, not {x}", self.subject(p.name)).trim_start().to_string(),
            )
            .with_label(format!("outside {bound}"))
            .with_help(format!("`{}`: {}", p.name, p.doc)))
    }

    fn convert(&self, name: &str, kind: ParamKind, v: &Spanned<Value>) -> Result<ParamValue, ModelError> {
        let wrong = |expected: &str| {
            self.error_at(
                ModelErrorKind::BadValue,
                v.span,
                format!("{} must be {expected}, not {}", self.subject(name), v.value.kind()),
            )
        };
        Ok(match kind {
            ParamKind::Scalar(dim) => ParamValue::Scalar(self.eval_scalar(v, dim)?),
            ParamKind::Integer => match &v.value {
                Value::Integer(i) => ParamValue::Integer(*i),
                Value::Float(f) if f.fract() == 0.0 && f.abs() < 9.0e15 => ParamValue::Integer(*f as i64),
                // An expression over the model's [parameters] ("n_plates", "2 * n"), so
                // `--set` and subsystem parameters reach it.
                Value::String(_) => {
                    let x = self.eval_scalar(v, Some(Dim::DIMENSIONLESS))?;
                    if !(x.fract() == 0.0 && x.abs() < 9.0e15) {
                        return Err(self.error_at(
                            ModelErrorKind::BadValue,
                            v.span,
                            format!("{} must be a whole number; this is {x}", self.subject(name)),
                        ));
                    }
                    ParamValue::Integer(x as i64)
                }
                _ => return Err(wrong("a whole number")),
            },
            ParamKind::Bool => match &v.value {
                Value::Bool(b) => ParamValue::Bool(*b),
                // An expression that is 1 (true) or 0 (false): a [parameters] flag that
                // `--set flag=0` switches ([parameters] hold numbers, not booleans).
                Value::String(_) => match self.eval_scalar(v, Some(Dim::DIMENSIONLESS))? {
                    1.0 => ParamValue::Bool(true),
                    0.0 => ParamValue::Bool(false),
                    x => {
                        return Err(self
                            .error_at(
                                ModelErrorKind::BadValue,
                                v.span,
                                format!(
                                    "{} must be true or false; the expression is {x}, neither 1 (true) nor 0 (false)",
                                    self.subject(name)
                                ),
                            )
                            .with_help("write true or false, or an expression such as \"flag\" or \"x > 0.5\""))
                    }
                },
                _ => return Err(wrong("true or false")),
            },
            ParamKind::Text { choices } => match &v.value {
                Value::String(s) => {
                    if !choices.is_empty() && !choices.contains(&s.as_str()) {
                        return Err(self
                            .error_at(
                                ModelErrorKind::BadValue,
                                v.span,
                                format!("{} cannot be \"{s}\"", self.subject(name)),
                            )
                            .with_help_opt(suggestion(s, choices.iter().copied())));
                    }
                    ParamValue::Text(s.clone())
                }
                _ => return Err(wrong("a string")),
            },
            ParamKind::List(dim) => match &v.value {
                Value::Array(items) => {
                    ParamValue::List(items.iter().map(|item| self.eval_scalar(item, dim)).collect::<Result<_, _>>()?)
                }
                _ => return Err(wrong("an array")),
            },
            ParamKind::Table(dim) => ParamValue::Table(self.read_table(name, dim, v)?),
            ParamKind::Structured => ParamValue::Structured(v.clone()),
        })
    }

    fn convert_default(&self, name: &str, kind: ParamKind, default: &str) -> Result<ParamValue, ModelError> {
        let internal = |msg: String| {
            self.error_at(
                ModelErrorKind::BadValue,
                self.block_span,
                format!("internal: default of `{name}` in block type `{}`: {msg}", self.spec.type_name),
            )
        };
        Ok(match kind {
            ParamKind::Scalar(dim) => {
                let q = expr::eval_text(default, &|n| self.scope.get(n).copied()).map_err(|e| internal(e.message))?;
                if !q.fits(dim) {
                    return Err(internal("dimension".into()));
                }
                ParamValue::Scalar(q.value)
            }
            ParamKind::Integer => ParamValue::Integer(default.parse().map_err(|_| internal(default.into()))?),
            ParamKind::Bool => ParamValue::Bool(default == "true"),
            ParamKind::Text { .. } => ParamValue::Text(default.to_string()),
            ParamKind::List(_) => {
                let inner = default.trim().trim_start_matches('[').trim_end_matches(']');
                let items: Result<Vec<f64>, _> =
                    inner.split(',').filter(|s| !s.trim().is_empty()).map(|s| s.trim().parse::<f64>()).collect();
                ParamValue::List(items.map_err(|_| internal(default.into()))?)
            }
            ParamKind::Table(_) => return Err(internal("a table parameter has no default".into())),
            ParamKind::Structured => ParamValue::Text(default.to_string()),
        })
    }

    /// Rows of equal length from `v`, each entry of dimension `dim` (or of the first
    /// quantity's), with an error at the row or entry that is not.
    fn read_table(&self, name: &str, dim: Option<Dim>, v: &Spanned<Value>) -> Result<Matrix, ModelError> {
        let not_rows = |what: &str, span: Span| {
            self.error_at(
                ModelErrorKind::BadValue,
                span,
                format!("{} must be an array of rows such as [[1, 2], [3, 4]]; {what}", self.subject(name)),
            )
        };
        let Value::Array(rows) = &v.value else {
            return Err(not_rows(&format!("this is {}", v.value.kind()), v.span));
        };
        if rows.is_empty() {
            return Err(not_rows("it has none", v.span));
        }
        let mut matrix = Matrix { rows: rows.len(), cols: 0, values: Vec::new(), dim };
        for (i, row) in rows.iter().enumerate() {
            let Value::Array(entries) = &row.value else {
                return Err(not_rows(&format!("row {i} is {}", row.value.kind()), row.span));
            };
            if i == 0 {
                matrix.cols = entries.len();
                if entries.is_empty() {
                    return Err(not_rows("row 0 is empty", row.span));
                }
            } else if entries.len() != matrix.cols {
                return Err(self.error_at(
                    ModelErrorKind::BadValue,
                    row.span,
                    format!("row {i} of `{name}` has {} values, row 0 has {}", entries.len(), matrix.cols),
                ));
            }
            for entry in entries {
                // Plain numbers are SI values of whatever dimension the table has; the
                // first quantity written fixes it when the kind does not.
                matrix.values.push(self.eval_scalar(entry, matrix.dim)?);
                if matrix.dim.is_none() {
                    matrix.dim = self.eval_quantity(entry)?.dim;
                }
            }
        }
        Ok(matrix)
    }

    /// Evaluate a number, a quantity string (`"800 rpm"`) or an expression over the
    /// scope (`"Jm + Js/ig^2"`) to an SI value, checking its dimension.
    pub fn eval_scalar(&self, v: &Spanned<Value>, dim: Option<Dim>) -> Result<f64, ModelError> {
        let q = self.eval_quantity(v)?;
        if !q.fits(dim) {
            let (got, want) = (q.dim.unwrap_or_default(), dim.unwrap_or_default());
            return Err(self
                .error_at(
                    ModelErrorKind::Dimension,
                    v.span,
                    format!(
                        "expected {} ({}), found {} ({})",
                        want.name().unwrap_or("a value"),
                        want.si_unit(),
                        got.name().unwrap_or("a value"),
                        got.si_unit()
                    ),
                )
                .with_label(self.owner_label())
                .with_help(format!(
                    "write it in units of {}, e.g. \"1 {}\"",
                    want.name().unwrap_or("that"),
                    want.si_unit()
                )));
        }
        if q.value.is_nan() {
            return Err(self.error_at(ModelErrorKind::BadValue, v.span, "value is not a number (NaN)"));
        }
        Ok(q.value)
    }

    /// Evaluate a scalar value without a dimension check.
    pub fn eval_quantity(&self, v: &Spanned<Value>) -> Result<Quantity, ModelError> {
        self.eval_quantity_with(v, &|_| None)
    }

    /// As [`BuildCtx::eval_quantity`], with names of the block's own (`local`) looked up
    /// before the model's parameters.
    pub fn eval_quantity_with(
        &self,
        v: &Spanned<Value>,
        local: &dyn Fn(&str) -> Option<Quantity>,
    ) -> Result<Quantity, ModelError> {
        match &v.value {
            Value::Integer(i) => Ok(Quantity::plain(*i as f64)),
            Value::Float(f) => Ok(Quantity::plain(*f)),
            Value::String(s) => expr::eval_text(s, &|n| local(n).or_else(|| self.scope.get(n).copied())).map_err(|e| {
                self.error_at(e.kind, v.span.inside_string(e.offset, e.len), e.message.clone()).with_help_opt(e.help)
            }),
            other => Err(self.error_at(
                ModelErrorKind::BadValue,
                v.span,
                format!("expected a number or a quantity such as \"5 mm\", found {}", other.kind()),
            )),
        }
    }

    fn get(&self, name: &str) -> Result<&Param, ModelError> {
        self.params.get(name).ok_or_else(|| {
            self.error_at(
                ModelErrorKind::BadValue,
                self.block_span,
                format!("internal: block type `{}` reads undeclared parameter `{name}`", self.spec.type_name),
            )
        })
    }

    fn type_error(&self, name: &str) -> ModelError {
        self.error_at(
            ModelErrorKind::BadValue,
            self.span_of(name),
            format!("internal: parameter `{name}` of `{}` read as the wrong kind", self.spec.type_name),
        )
    }

    /// A `Scalar` parameter the model may leave out ([`Presence::Optional`]): `None` if it did.
    pub fn optional_scalar(&self, name: &str) -> Result<Option<f64>, ModelError> {
        if self.is_omitted(name) {
            return Ok(None);
        }
        self.scalar(name).map(Some)
    }

    /// Whether `name` is an omittable parameter ([`Presence::Optional`]) left out.
    fn is_omitted(&self, name: &str) -> bool {
        !self.params.contains_key(name) && self.spec.param(name).is_some_and(|p| p.presence == Presence::Optional)
    }

    /// A `Scalar` parameter, in SI units. Reading a parameter as another kind than its
    /// spec declares is an internal error (a bug in the block), as is one it does not
    /// declare; so for the other getters.
    pub fn scalar(&self, name: &str) -> Result<f64, ModelError> {
        match &self.get(name)?.value {
            ParamValue::Scalar(x) => Ok(*x),
            _ => Err(self.type_error(name)),
        }
    }

    /// An `Integer` parameter.
    pub fn integer(&self, name: &str) -> Result<i64, ModelError> {
        match &self.get(name)?.value {
            ParamValue::Integer(x) => Ok(*x),
            _ => Err(self.type_error(name)),
        }
    }

    /// A `Bool` parameter.
    pub fn boolean(&self, name: &str) -> Result<bool, ModelError> {
        match &self.get(name)?.value {
            ParamValue::Bool(x) => Ok(*x),
            _ => Err(self.type_error(name)),
        }
    }

    /// A `Text` parameter.
    pub fn text(&self, name: &str) -> Result<&str, ModelError> {
        match &self.get(name)?.value {
            ParamValue::Text(x) => Ok(x),
            _ => Err(self.type_error(name)),
        }
    }

    /// A `List` parameter, each element in SI units.
    pub fn list(&self, name: &str) -> Result<&[f64], ModelError> {
        match &self.get(name)?.value {
            ParamValue::List(x) => Ok(x),
            _ => Err(self.type_error(name)),
        }
    }

    /// A `Table` parameter.
    pub fn table(&self, name: &str) -> Result<&Matrix, ModelError> {
        match &self.get(name)?.value {
            ParamValue::Table(x) => Ok(x),
            _ => Err(self.type_error(name)),
        }
    }

    /// A structured parameter as written, or `None` if it was left out (whatever its
    /// spec's default says: a block supplies its own).
    pub fn structured(&self, name: &str) -> Result<Option<&Spanned<Value>>, ModelError> {
        if self.is_omitted(name) {
            return Ok(None);
        }
        match &self.get(name)?.value {
            ParamValue::Structured(v) => Ok(Some(v)),
            ParamValue::Text(_) => Ok(None),
            _ => Err(self.type_error(name)),
        }
    }

    /// Whether the model file sets this parameter (rather than leaving the default).
    pub fn is_set(&self, name: &str) -> bool {
        self.params.get(name).is_some_and(|p| p.span.is_some())
    }

    /// Where the parameter was written, or the block's table for a default.
    pub fn span_of(&self, name: &str) -> Span {
        self.params.get(name).and_then(|p| p.span).unwrap_or(self.block_span)
    }

    /// A path parameter resolved relative to the model file.
    pub fn path(&self, name: &str) -> Result<PathBuf, ModelError> {
        let p = Path::new(self.text(name)?);
        Ok(if p.is_absolute() { p.to_path_buf() } else { self.base_dir.join(p) })
    }

    /// An error about parameter `name`, pointing where it was written.
    pub fn error(&self, name: &str, message: impl Into<String>) -> ModelError {
        self.error_at(ModelErrorKind::BadValue, self.span_of(name), message).with_label(self.owner_label())
    }

    /// An error of `kind` at `span` of the model's files (a place inside a structured
    /// value, say).
    pub fn error_at(&self, kind: ModelErrorKind, span: Span, message: impl Into<String>) -> ModelError {
        ModelError::at(kind, self.sources, span, message)
    }
}
