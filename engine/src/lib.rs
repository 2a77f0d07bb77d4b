#![warn(missing_docs)]
//! blocksim's engine: model loading (TOML -> spanned values -> flat model), units and
//! expressions, the block trait, the signal graph and its evaluation order, and the hybrid
//! simulation loop that drives a solver from `blocksim-solvers` and feeds sinks.

pub mod block;
pub mod build;
pub mod dim;
pub mod error;
pub mod expr;
pub mod library;
pub mod mechanics;
pub mod quantity;
pub mod source;
pub mod units;
pub mod value;
pub mod warning;

pub use block::{
    Block, BlockSpec, Ctx, Direction, EventCause, EventCtx, ParamKind, ParamSpec, Partials, Port, PortDoc, Ports,
    SampleTime,
};
pub use build::{BlockType, BuildCtx, Scope};
pub use dim::Dim;
pub use error::{ModelError, ModelErrorKind};
pub use library::Library;
pub use quantity::Quantity;
pub use warning::Warning;
pub mod compile;
pub mod defaults;
pub mod model;
pub mod sim;
pub mod sink;

pub use compile::{compile, System};
pub use model::{load_model, FlatModel, Override, SimulationSpec};
pub use sim::{run, run_start, ActiveRun, RunControl, RunResult, SimError};
pub use sink::{EventRecord, MemorySink, RunEnd, RunInfo, SignalInfo, Sink};
pub mod pipeline;
pub mod reference;
pub mod simulation;

pub use pipeline::{prepare, Prepared};
pub use simulation::Simulation;
