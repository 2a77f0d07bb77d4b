//! Key performance indicators a model declares (`[kpis]`): shift times, torque holes,
//! jerk, vibration dose, clutch energies, peaks, lock-up speed differences, tracking
//! errors, computed from the run's logged signals and its event log by [`KpiSink`] and
//! printed with their units in the run summary (one column each in a sweep's table).
//!
//! ```toml
//! [kpis]
//! shift_time = { kind = "duration", from = "tcu: shift request", to = "clutch: locked" }
//! engagement_energy = { kind = "integral", signal = "clutch.power_loss", from = "clutch: slipping", to = "clutch: locked" }
//! peak_jerk = { kind = "peak_jerk", signal = "vehicle.acceleration" }
//! ```
//!
//! A KPI is computed over windows: without `from`, one window from `start` (default the
//! run's start) to `stop` (its end); with `from`, a window opens at each event `from`
//! selects and closes at the next one `to` selects (or at the end of the run). An event
//! selector is `"block: text"`: an event of that block whose message starts with the text
//! (`"clutch"` alone: any event of the block). Each window gives one value.

mod sink;

pub use sink::{KpiResult, KpiSink, KpiValue};

use crate::block::{BlockSpec, Bound, ParamKind, ParamSpec};
use crate::build::{BuildCtx, Scope};
use crate::dim::Dim;
use crate::error::{suggestion, ModelError, ModelErrorKind};
use crate::sink::{EventRecord, SignalInfo};
use crate::source::{SourceMap, Span};
use crate::value::{Spanned, Value};

/// What a KPI computes over each of its windows.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum KpiKind {
    /// The window's length: `from` to `to` (a shift time: request to lock-up), s.
    Duration,
    /// The integral of `signal` (a clutch's energy from its power loss).
    Integral,
    /// The largest value of `signal` (a peak temperature).
    Max,
    /// The smallest value of `signal`.
    Min,
    /// The largest |d signal / dt| between samples (peak jerk from an acceleration).
    PeakJerk,
    /// The vibration dose value (integral of signal^4 dt)^(1/4), unweighted (ISO 2631-1
    /// weights the acceleration by frequency first; here the signal is taken as given).
    VibrationDose,
    /// `signal` at the window's start less its smallest value in the window (the depth
    /// of a torque hole in the output torque during a shift).
    HoleDepth,
    /// How long `signal` stays below `fraction` of its value at the window's start.
    HoleDuration,
    /// `signal` just before each event `at` selects (a clutch's slip speed at lock-up).
    AtEvent,
    /// sqrt of the time average of (signal - reference)^2 (a speed-tracking error).
    RmsError,
    /// How many events `at` selects.
    Count,
}

impl KpiKind {
    const NAMES: &'static [(&'static str, KpiKind)] = &[
        ("duration", KpiKind::Duration),
        ("integral", KpiKind::Integral),
        ("max", KpiKind::Max),
        ("min", KpiKind::Min),
        ("peak_jerk", KpiKind::PeakJerk),
        ("vibration_dose", KpiKind::VibrationDose),
        ("hole_depth", KpiKind::HoleDepth),
        ("hole_duration", KpiKind::HoleDuration),
        ("at_event", KpiKind::AtEvent),
        ("rms_error", KpiKind::RmsError),
        ("count", KpiKind::Count),
    ];

    /// As written in `kind`.
    pub fn name(self) -> &'static str {
        KpiKind::NAMES.iter().find(|(_, k)| *k == self).map(|(n, _)| *n).unwrap_or("?")
    }

    fn needs_signal(self) -> bool {
        !matches!(self, KpiKind::Duration | KpiKind::Count)
    }

    fn needs_at(self) -> bool {
        matches!(self, KpiKind::AtEvent | KpiKind::Count)
    }
}

const KIND_NAMES: [&str; 11] = [
    "duration",
    "integral",
    "max",
    "min",
    "peak_jerk",
    "vibration_dose",
    "hole_depth",
    "hole_duration",
    "at_event",
    "rms_error",
    "count",
];

/// The keys of one KPI in `[kpis]`.
pub const KPI: BlockSpec = BlockSpec {
    type_name: "[kpis] entry",
    category: "settings",
    summary: "A figure computed from the run's signals and events",
    params: &[
        ParamSpec::required("kind", ParamKind::Text { choices: &KIND_NAMES }, "what it computes (see docs/kpis.md)"),
        ParamSpec::omittable("signal", ParamKind::Text { choices: &[] }, "the logged signal it reads (block.port)"),
        ParamSpec::omittable(
            "reference",
            ParamKind::Text { choices: &[] },
            "rms_error: the signal `signal` should follow (block.port)",
        ),
        ParamSpec::omittable("from", ParamKind::Text { choices: &[] }, "event that opens a window: \"block: text\""),
        ParamSpec::omittable("to", ParamKind::Text { choices: &[] }, "event that closes it: \"block: text\""),
        ParamSpec::omittable("at", ParamKind::Text { choices: &[] }, "at_event, count: the events: \"block: text\""),
        ParamSpec::omittable("start", ParamKind::Scalar(Some(Dim::TIME)), "samples before this time are left out")
            .bounded(Bound::Finite),
        ParamSpec::omittable("stop", ParamKind::Scalar(Some(Dim::TIME)), "samples after this time are left out")
            .bounded(Bound::Finite),
        ParamSpec::omittable(
            "unit",
            ParamKind::Text { choices: &[] },
            "the unit its values are shown in (\"kJ\", \"mph\"); left out: SI",
        ),
        ParamSpec::optional(
            "reduce",
            ParamKind::Text { choices: &["each", "sum", "mean", "max", "min"] },
            "each",
            "one value per window, or the windows' sum, mean, largest or smallest",
        ),
        ParamSpec::optional(
            "derivative",
            ParamKind::Integer,
            "0",
            "differentiate `signal` this often first (differences between the output grid's samples; \
             the extra rows at events are left out): 1 makes a speed an acceleration",
        )
        .bounded(Bound::Between(0.0, 2.0)),
        ParamSpec::optional(
            "fraction",
            ParamKind::Scalar(Some(Dim::DIMENSIONLESS)),
            "0.9",
            "hole_duration: the level, as a fraction of the value at the window's start",
        )
        .bounded(Bound::Finite),
    ],
    ..BlockSpec::EMPTY
};

/// `[kpis]` as a whole: one entry per KPI, any name.
const KPIS: BlockSpec = BlockSpec {
    type_name: "[kpis]",
    category: "settings",
    summary: "The model's key performance indicators",
    params: &[ParamSpec::omittable("kpis", ParamKind::Map(&ParamKind::Record(&KPI)), "one entry per KPI")],
    ..BlockSpec::EMPTY
};

/// How a KPI's window values are reported.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Reduce {
    /// One value per window.
    Each,
    /// Their sum, over the span of all windows.
    Sum,
    /// Their mean.
    Mean,
    /// The largest.
    Max,
    /// The smallest.
    Min,
}

/// An event selector: `block`'s events whose message starts with `text`.
#[derive(Debug, Clone, PartialEq)]
pub struct EventSelector {
    /// The block that reports the event (`clutch`, `sync1/detent`).
    pub block: String,
    /// The start of its message; empty: any.
    pub text: String,
}

impl EventSelector {
    fn parse(written: &str) -> EventSelector {
        match written.split_once(':') {
            Some((block, text)) => EventSelector { block: block.trim().into(), text: text.trim().into() },
            None => EventSelector { block: written.trim().into(), text: String::new() },
        }
    }

    /// Whether it selects `event`.
    pub fn selects(&self, event: &EventRecord) -> bool {
        event.block == self.block && event.message.starts_with(&self.text)
    }
}

/// One KPI as the model declares it.
#[derive(Debug, Clone, PartialEq)]
pub struct KpiDecl {
    /// Its key in `[kpis]`.
    pub name: String,
    /// `kind`.
    pub kind: KpiKind,
    /// `signal`: the logged signal it reads (`block.port`).
    pub signal: Option<Spanned<String>>,
    /// `reference`: for `rms_error`, the signal `signal` should follow.
    pub reference: Option<Spanned<String>>,
    /// `from`: the events that open its windows.
    pub from: Option<Spanned<EventSelector>>,
    /// `to`: the events that close them.
    pub to: Option<Spanned<EventSelector>>,
    /// `at`: the events of `at_event` and `count`.
    pub at: Option<Spanned<EventSelector>>,
    /// `start`: samples before it are left out (s).
    pub start_s: Option<f64>,
    /// `stop`: samples after it are left out (s).
    pub stop_s: Option<f64>,
    /// `fraction`: `hole_duration`'s level relative to the value at the window's start.
    pub fraction: f64,
    /// `derivative`: how often `signal` is differentiated first.
    pub derivative: u32,
    /// `reduce`: how the windows' values become the KPI's.
    pub reduce: Reduce,
    /// `unit`: the display unit of its values.
    pub unit: Option<Spanned<String>>,
    /// Its entry, for errors.
    pub span: Span,
}

/// Read `[kpis]`: every entry checked as a block's parameters are, and the keys each kind
/// needs present.
pub fn read(v: &Spanned<Value>, sources: &SourceMap, scope: &Scope) -> Result<Vec<KpiDecl>, ModelError> {
    let given = vec![("kpis".to_string(), v.span, v.clone())];
    let section = BuildCtx::for_settings(&KPIS, &given, sources, scope, v.span)?;
    let mut kpis = Vec::new();
    for entry in section.entries("kpis")? {
        let kpi = entry.record()?;
        let kind_name = kpi.text("kind")?;
        let kind = KpiKind::NAMES.iter().find(|(n, _)| *n == kind_name).map(|(_, k)| *k).expect("a declared choice");
        let text = |key: &str| -> Result<Option<Spanned<String>>, ModelError> {
            if !kpi.is_set(key) {
                return Ok(None);
            }
            Ok(Some(Spanned { value: kpi.text(key)?.to_string(), span: kpi.span_of(key) }))
        };
        let selector = |key: &str| -> Result<Option<Spanned<EventSelector>>, ModelError> {
            Ok(text(key)?.map(|s| Spanned { value: EventSelector::parse(&s.value), span: s.span }))
        };
        let missing = |key: &str, why: &str| {
            ModelError::at(
                ModelErrorKind::MissingParameter,
                sources,
                entry.span,
                format!("KPI `{}` ({kind_name}) needs `{key}`: {why}", entry.name),
            )
        };
        let decl = KpiDecl {
            name: entry.name.to_string(),
            kind,
            signal: text("signal")?,
            reference: text("reference")?,
            from: selector("from")?,
            to: selector("to")?,
            at: selector("at")?,
            start_s: kpi.optional_scalar("start")?,
            stop_s: kpi.optional_scalar("stop")?,
            fraction: kpi.scalar("fraction")?,
            // Within its bound.
            derivative: kpi.integer("derivative")? as u32,
            unit: text("unit")?,
            reduce: match kpi.text("reduce")? {
                "sum" => Reduce::Sum,
                "mean" => Reduce::Mean,
                "max" => Reduce::Max,
                "min" => Reduce::Min,
                _ => Reduce::Each,
            },
            span: entry.span,
        };
        if kind.needs_signal() && decl.signal.is_none() {
            return Err(missing("signal", "the logged signal it reads, e.g. signal = \"clutch.power_loss\""));
        }
        if kind == KpiKind::RmsError && decl.reference.is_none() {
            return Err(missing("reference", "the signal to compare with"));
        }
        if kind.needs_at() && decl.at.is_none() {
            return Err(missing("at", "the events, e.g. at = \"clutch: locked\""));
        }
        if kind == KpiKind::Duration && (decl.from.is_none() || decl.to.is_none()) {
            return Err(missing(
                if decl.from.is_none() { "from" } else { "to" },
                "the events the duration lies between",
            ));
        }
        if decl.to.is_some() && decl.from.is_none() {
            return Err(missing("from", "`to` closes the windows `from` opens"));
        }
        kpis.push(decl);
    }
    Ok(kpis)
}

/// A KPI's signals as columns of the logged signals, and its display unit.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct KpiColumns {
    pub signal: Option<usize>,
    pub reference: Option<usize>,
    pub display: Option<crate::display::DisplayUnit>,
}

/// Find each KPI's signals among the logged ones: an error at the KPI's key for one that
/// is not logged.
pub(crate) fn resolve(
    kpis: &[KpiDecl],
    logged: &[SignalInfo],
    sources: &SourceMap,
) -> Result<Vec<KpiColumns>, ModelError> {
    let names: Vec<String> = logged.iter().map(|s| s.name()).collect();
    let column = |name: &Option<Spanned<String>>| -> Result<Option<usize>, ModelError> {
        let Some(name) = name else { return Ok(None) };
        match names.iter().position(|n| *n == name.value) {
            Some(i) => Ok(Some(i)),
            None => Err(ModelError::at(
                ModelErrorKind::BadValue,
                sources,
                name.span,
                format!("KPI signal `{}` is not a logged signal", name.value),
            )
            .with_help_opt(suggestion(&name.value, names.iter().map(String::as_str)).or_else(|| {
                Some("a block output (block.port), logged: add it to [simulation] output.signals".to_string())
            }))),
        }
    };
    kpis.iter()
        .map(|k| {
            let signal = column(&k.signal)?;
            let display = match &k.unit {
                None => None,
                Some(unit) => Some(display_unit(k, unit, signal.and_then(|c| logged[c].dim), sources)?),
            };
            Ok(KpiColumns { signal, reference: column(&k.reference)?, display })
        })
        .collect()
}

/// A KPI's `unit`, checked against the dimension of its values.
fn display_unit(
    kpi: &KpiDecl,
    unit: &Spanned<String>,
    signal: Option<Dim>,
    sources: &SourceMap,
) -> Result<crate::display::DisplayUnit, ModelError> {
    let (scale, dim) = crate::units::parse_unit(&unit.value).map_err(|e| {
        ModelError::at(ModelErrorKind::BadUnit, sources, unit.span, format!("KPI unit: {}", e.message))
            .with_help_opt(e.help)
    })?;
    let per_time = i32::try_from(kpi.derivative).ok().and_then(|n| Dim::TIME.powi(-n));
    let differentiated = signal.zip(per_time).and_then(|(d, per)| crate::units::checked_mul(d, per, false));
    match result_dim(kpi.kind, differentiated) {
        Some(natural) if natural != dim => Err(ModelError::at(
            ModelErrorKind::Dimension,
            sources,
            unit.span,
            format!(
                "KPI `{}`'s values are in {}, which `{}` is not a unit of",
                kpi.name,
                natural.si_unit(),
                unit.value
            ),
        )),
        _ => Ok(crate::display::DisplayUnit { text: unit.value.clone(), scale }),
    }
}

/// The dimension of a KPI's values, when it is a whole power of the signal's.
fn result_dim(kind: KpiKind, signal: Option<Dim>) -> Option<Dim> {
    match kind {
        KpiKind::Duration | KpiKind::HoleDuration => Some(Dim::TIME),
        KpiKind::Count => Some(Dim::DIMENSIONLESS),
        KpiKind::Integral => signal.and_then(|d| crate::units::checked_mul(d, Dim::TIME, false)),
        KpiKind::PeakJerk => signal.and_then(|d| crate::units::checked_mul(d, Dim::TIME, true)),
        KpiKind::VibrationDose => None,
        _ => signal,
    }
}

/// The unit of a KPI's values, from its signal's dimension (after its derivatives);
/// `None` for a dimensionless value (a count, an angle in rad).
pub(crate) fn unit_of(kind: KpiKind, signal: Option<Dim>) -> Option<String> {
    match kind {
        // Energy and torque share a dimension; the integral of a power is an energy.
        KpiKind::Integral if signal == Some(Dim::POWER) => Some("J".into()),
        // (a^4 s)^(1/4): not a whole power; named for an acceleration.
        KpiKind::VibrationDose => signal.filter(|d| *d != Dim::DIMENSIONLESS).map(|d| {
            if d == Dim::ACCELERATION {
                "m/s^1.75".to_string()
            } else {
                format!("({}^4*s)^(1/4)", d.si_unit())
            }
        }),
        _ => result_dim(kind, signal).filter(|d| *d != Dim::DIMENSIONLESS).map(Dim::si_unit),
    }
}
