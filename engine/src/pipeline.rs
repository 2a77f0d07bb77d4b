//! The steps every command shares: load a model file and compile it.

use std::path::Path;

use crate::compile::{compile, System};
use crate::error::ModelError;
use crate::library::Library;
use crate::model::{load_model, FlatModel, Override};

/// A loaded and compiled model.
pub struct Prepared {
    /// The flat model: blocks, connections, parameters, settings.
    pub model: FlatModel,
    /// The system compiled from it, not yet run.
    pub system: System,
}

/// Loads the model file at `path` with `overrides` and compiles it. Subsystem files (no
/// `[simulation]`) load too, for `blocksim check` and `blocksim graph`; to run a model,
/// [`crate::Simulation`] does this and keeps what a run needs.
pub fn prepare(path: &Path, overrides: &[Override], library: &Library) -> Result<Prepared, ModelError> {
    let model = load_model(path, overrides)?;
    let system = compile(&model, library)?;
    Ok(Prepared { model, system })
}
