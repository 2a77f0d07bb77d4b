//! Errors of the engine: model errors point into the source, simulation errors name the
//! time and the blocks involved.

use miette::{Diagnostic, LabeledSpan, NamedSource, SourceCode};
use std::fmt;

use crate::source::{SourceMap, Span};

/// What went wrong in a model, for tests and tools that match on it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ModelErrorKind {
    /// A model or subsystem file cannot be read (missing, unreadable, not UTF-8).
    Io,
    /// The file is not valid TOML.
    Syntax,
    /// A block's `type` names no block type of the library (a missing `.toml` subsystem
    /// file is [`ModelErrorKind::Io`]).
    UnknownBlockType,
    /// A name that is not defined: a key a block type, `[simulation]` or `[interface]`
    /// does not have, an unknown table, or a name in an expression missing from
    /// `[parameters]`.
    UnknownParameter,
    /// A required key is absent: a block's `type`, a parameter the block type needs,
    /// `stop_time`, a fixed-step method's `step`, a transition's or an event's field.
    MissingParameter,
    /// A value that is not acceptable where it stands: the wrong TOML type, out of range,
    /// or inconsistent with other parameters (the most common kind).
    BadValue,
    /// A unit that is unknown or cannot be parsed (`"2 Je"`, `"1 m/"`).
    BadUnit,
    /// A value or expression of the wrong dimension (a length where a torque is
    /// declared, `1 m + 1 s`).
    Dimension,
    /// An expression that does not parse, compiles too deep, names an unknown variable,
    /// or divides by zero or leaves the finite numbers at load time.
    BadExpression,
    /// A connection that is malformed or names a block, port or flange that does not
    /// exist, or drives an input that is already driven.
    BadConnection,
    /// An input port that no connection drives.
    UnconnectedInput,
    /// A data file (`from_file`) that cannot be read, parsed, or lacks a named column.
    DataFile,
    /// Currently never constructed: algebraic loops are solved at run time, and one
    /// without a solution is a [`crate::SimError::AlgebraicLoop`].
    AlgebraicLoop,
    /// A subsystem file that includes itself, directly or through other subsystems.
    IncludeCycle,
    /// A limit of [`crate::defaults`] or of a block type is exceeded (file size, block
    /// count, nesting depth, number of inputs).
    Limit,
}

/// An error in a model file, with its location, a snippet and a suggestion. Boxed, so
/// that `Result<_, ModelError>` stays one pointer wide on the happy path.
#[derive(Debug, Clone)]
pub struct ModelError(Box<ModelErrorData>);

/// The fields of a [`ModelError`] (reached through `Deref`: `err.kind`, `err.location`).
#[derive(Debug, Clone)]
pub struct ModelErrorData {
    /// What went wrong, for matching.
    pub kind: ModelErrorKind,
    /// What is wrong, one line without the location ("no block named `pump`").
    pub message: String,
    /// `file:line:column`, when the error has a place in a file.
    pub location: Option<String>,
    /// Text shown under the underlined span of the snippet; empty for none.
    pub label: String,
    /// What to do about it ("did you mean `gain`?"), if there is something to suggest.
    pub help: Option<String>,
    /// What else the reader needs to see the cause, one line each (which `--set` a
    /// rejected value derives from), shown after the message.
    pub notes: Vec<String>,
    source: Option<NamedSource<String>>,
    span: Option<(usize, usize)>,
    /// The span the error points at, with its file, to tell which value it is about.
    place: Option<Span>,
}

impl std::ops::Deref for ModelError {
    type Target = ModelErrorData;
    fn deref(&self) -> &ModelErrorData {
        &self.0
    }
}

impl ModelError {
    /// An error without a place in a file (an unreadable path given on the command line).
    pub fn plain(kind: ModelErrorKind, message: impl Into<String>) -> Self {
        ModelError(Box::new(ModelErrorData {
            kind,
            message: message.into(),
            location: None,
            label: String::new(),
            help: None,
            notes: Vec::new(),
            source: None,
            span: None,
            place: None,
        }))
    }

    /// An error at `span`, with the offending text labelled.
    pub fn at(kind: ModelErrorKind, sources: &SourceMap, span: Span, message: impl Into<String>) -> Self {
        let file = sources.file(span.file);
        let name = file.path.display().to_string();
        ModelError(Box::new(ModelErrorData {
            kind,
            message: message.into(),
            location: Some(sources.location(span)),
            label: String::new(),
            help: None,
            notes: Vec::new(),
            source: Some(NamedSource::new(name, file.text.clone())),
            span: Some({
                let bytes = file.char_range(span);
                (bytes.start, bytes.len())
            }),
            place: Some(span),
        }))
    }

    /// Set the label shown at the underlined span.
    pub fn with_label(mut self, label: impl Into<String>) -> Self {
        self.0.label = label.into();
        self
    }

    /// Set the help line, replacing any earlier one.
    pub fn with_help(mut self, help: impl Into<String>) -> Self {
        self.0.help = Some(help.into());
        self
    }

    /// Set the help line to `help`, or remove it with `None` (for passing on an
    /// [`crate::expr::ExprError`]'s help).
    pub fn with_help_opt(mut self, help: Option<String>) -> Self {
        self.0.help = help;
        self
    }

    /// Add a line of context after the message (repeated lines are added once).
    pub fn with_note(mut self, note: impl Into<String>) -> Self {
        let note = note.into();
        if !self.0.notes.contains(&note) {
            self.0.notes.push(note);
        }
        self
    }

    /// Where in which file the error points, if anywhere.
    pub fn place(&self) -> Option<Span> {
        self.0.place
    }

    /// The error as a user sees it on a terminal without colours: location, message,
    /// the labelled snippet and the help line.
    pub fn render(&self) -> String {
        let mut out = String::new();
        let handler =
            miette::GraphicalReportHandler::new_themed(miette::GraphicalTheme::unicode_nocolor()).with_context_lines(1);
        if handler.render_report(&mut out, self).is_err() {
            out = self.to_string();
        }
        out
    }
}

impl fmt::Display for ModelError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match &self.location {
            Some(loc) => write!(f, "{loc}: {}", self.message)?,
            None => write!(f, "{}", self.message)?,
        }
        for note in &self.notes {
            write!(f, "\n  note: {note}")?;
        }
        Ok(())
    }
}

impl std::error::Error for ModelError {}

impl Diagnostic for ModelError {
    fn help<'a>(&'a self) -> Option<Box<dyn fmt::Display + 'a>> {
        self.help.as_ref().map(|h| Box::new(h) as Box<dyn fmt::Display>)
    }

    fn source_code(&self) -> Option<&dyn SourceCode> {
        self.source.as_ref().map(|s| s as &dyn SourceCode)
    }

    fn labels(&self) -> Option<Box<dyn Iterator<Item = LabeledSpan> + '_>> {
        let (start, len) = self.span?;
        let label = if self.label.is_empty() { None } else { Some(self.label.clone()) };
        Some(Box::new(std::iter::once(LabeledSpan::new(label, start, len))))
    }
}

/// The closest candidate to `name`, if it is close enough to be a likely typo.
pub fn nearest<'a>(name: &str, candidates: impl IntoIterator<Item = &'a str>) -> Option<&'a str> {
    candidates
        .into_iter()
        .map(|c| (strsim::damerau_levenshtein(name, c), c))
        .filter(|(d, c)| *d <= (c.len().max(name.len()) / 3).max(2))
        .min_by_key(|(d, _)| *d)
        .map(|(_, c)| c)
}

/// "did you mean `x`?" or the list of choices when there are few.
pub fn suggestion<'a>(name: &str, candidates: impl IntoIterator<Item = &'a str> + Clone) -> Option<String> {
    if let Some(n) = nearest(name, candidates.clone()) {
        return Some(format!("did you mean `{n}`?"));
    }
    let all: Vec<&str> = candidates.into_iter().collect();
    if !all.is_empty() && all.len() <= 12 {
        return Some(format!("expected one of: {}", all.join(", ")));
    }
    None
}
