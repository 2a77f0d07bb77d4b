//! Model files: reading TOML into a flat model (blocks with dotted-free hierarchical
//! names, resolved connections, evaluated parameters and simulation settings).
//!
//! A model file has `[model]`, `[simulation]` (runnable files only), `[parameters]`,
//! `[blocks.NAME]` and `[connections]`; a subsystem file may add `[interface]`, which
//! maps the subsystem's own port names onto ports of its inner blocks. A block whose
//! `type` names a `.toml` file is a subsystem instance; its other keys override the
//! subsystem's `[parameters]`. Inner blocks of instance `sync1` are named `sync1/NAME`.

mod connections;
mod load;
mod parameters;
mod simulation;

pub use connections::{parse_connection, ConnectionText, EndpointText};
pub(crate) use load::used_names;
pub use load::{load_model, load_model_text, Override};
pub use parameters::{derivation_notes, Derivation, Derivations};
pub use simulation::{OutputSpec, SimulationSpec, SolverSpec};

use crate::build::Scope;
use crate::source::{SourceMap, Span};
use crate::value::{Spanned, Value};
use std::path::PathBuf;
use std::sync::Arc;

/// A block of the flattened model, before it is built.
#[derive(Debug, Clone)]
pub struct FlatBlock {
    /// Hierarchical name, `/`-separated (`sync1/detent`).
    pub name: String,
    pub type_name: String,
    pub type_span: Span,
    /// The `[blocks.NAME]` table.
    pub span: Span,
    /// Parameters as written (name, key span, value), without `type`.
    pub params: Vec<(String, Span, Spanned<Value>)>,
    /// `[parameters]` of the file this block is written in.
    pub scope: Arc<Scope>,
    /// Which of them a `--set` reached, and how.
    pub derivations: Arc<Derivations>,
    pub base_dir: PathBuf,
}

/// A port of a flat block, named in the model.
#[derive(Debug, Clone, PartialEq)]
pub struct Endpoint {
    pub block: String,
    pub port: String,
    pub span: Span,
}

/// A causal signal connection: one source output to one input.
#[derive(Debug, Clone, PartialEq)]
pub struct SignalConnection {
    pub from: Endpoint,
    pub to: Endpoint,
}

/// An acausal mechanical connection ("same shaft").
#[derive(Debug, Clone, PartialEq)]
pub struct FlangeConnection {
    pub a: Endpoint,
    pub b: Endpoint,
}

/// A model with every subsystem instantiated.
#[derive(Debug, Clone)]
pub struct FlatModel {
    pub name: String,
    pub description: String,
    pub path: PathBuf,
    pub sources: SourceMap,
    /// `None` for a file without `[simulation]` (a subsystem, not runnable alone).
    pub simulation: Option<SimulationSpec>,
    pub blocks: Vec<FlatBlock>,
    pub signals: Vec<SignalConnection>,
    pub flanges: Vec<FlangeConnection>,
    /// Top-level `[parameters]`, evaluated.
    pub parameters: Arc<Scope>,
    /// What loading noticed that is allowed but likely not meant (see [`crate::Warning`]).
    pub warnings: Vec<crate::Warning>,
}
