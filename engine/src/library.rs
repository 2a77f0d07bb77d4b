//! The registry of block types a model may use.

use indexmap::IndexMap;
use std::path::Path;

use crate::block::Block;
use crate::build::{BlockType, BuildCtx, Scope};
use crate::error::{ModelError, ModelErrorKind};
use crate::source::{FileId, SourceMap, Span};
use crate::value::{parse_toml, Value};

/// Block types by name, in registration order (which is the order of the reference).
#[derive(Default, Clone)]
pub struct Library {
    types: IndexMap<&'static str, BlockType>,
}

impl Library {
    /// An empty library (`blocksim_blocks::library()` registers the standard types).
    pub fn new() -> Self {
        Self::default()
    }

    /// Add a block type under its spec's `type_name`; one of the same name is replaced,
    /// keeping its place in the order.
    pub fn register(&mut self, ty: BlockType) {
        self.types.insert(ty.spec.type_name, ty);
    }

    /// The type a model's `type = "name"` means, if registered.
    pub fn get(&self, name: &str) -> Option<&BlockType> {
        self.types.get(name)
    }

    /// The registered type names, in registration order (for suggestions on a typo).
    pub fn names(&self) -> impl Iterator<Item = &'static str> + Clone + '_ {
        self.types.keys().copied()
    }

    /// The registered types, in registration order.
    pub fn iter(&self) -> impl Iterator<Item = &BlockType> {
        self.types.values()
    }
}

/// Build one block from the body of a `[blocks.NAME]` table written as TOML (without
/// `type`), with an empty parameter scope. For unit tests of block types.
pub fn build_block(ty: &BlockType, params_toml: &str) -> Result<Box<dyn Block>, ModelError> {
    build_block_in(ty, params_toml, &Scope::new(), Path::new("."))
}

/// As [`build_block`], with model parameters and a base directory for data files.
pub fn build_block_in(
    ty: &BlockType,
    params_toml: &str,
    scope: &Scope,
    base_dir: &Path,
) -> Result<Box<dyn Block>, ModelError> {
    let mut sources = SourceMap::default();
    let file = sources.add(Path::new("<test>"), params_toml.to_string());
    let root = parse_toml(FileId(0), params_toml).map_err(|(msg, span)| match span {
        Some(s) => ModelError::at(ModelErrorKind::Syntax, &sources, s, msg),
        None => ModelError::plain(ModelErrorKind::Syntax, msg),
    })?;
    let given: Vec<_> = match &root.value {
        Value::Table(t) => t.iter().map(|(k, (ks, v))| (k.clone(), *ks, v.clone())).collect(),
        _ => Vec::new(),
    };
    let span = Span::new(file, 0..params_toml.len());
    let ctx = BuildCtx::new("test", ty.spec, &given, &sources, scope, base_dir, span)?;
    (ty.build)(&ctx)
}
