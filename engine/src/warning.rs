//! Warnings: what a model or a run does that is allowed but is likely not what the
//! author meant (a changed initial condition, a bare number taken as SI, a fixed step
//! that sample hits shorten). They never stop a run; the CLI prints every one.

use std::fmt;

/// One warning, with the blocks (or parameters, or command-line options) it concerns.
#[derive(Debug, Clone, PartialEq)]
pub struct Warning {
    /// What it concerns: block names, `--set NAME`, parameter names.
    pub subjects: Vec<String>,
    /// What is likely wrong, one line; shown after the subjects.
    pub message: String,
    /// What to do about it, if there is something to suggest.
    pub help: Option<String>,
}

impl Warning {
    /// A warning about `subjects` (may be empty, for the model as a whole), without help.
    pub fn new(subjects: Vec<String>, message: impl Into<String>) -> Self {
        Warning { subjects, message: message.into(), help: None }
    }

    /// Add the suggestion shown on a `help:` line under the message.
    pub fn with_help(mut self, help: impl Into<String>) -> Self {
        self.help = Some(help.into());
        self
    }
}

impl fmt::Display for Warning {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.subjects.is_empty() {
            write!(f, "{}", self.message)?;
        } else {
            write!(f, "{}: {}", self.subjects.join(", "), self.message)?;
        }
        if let Some(h) = &self.help {
            write!(f, "\n  help: {h}")?;
        }
        Ok(())
    }
}
