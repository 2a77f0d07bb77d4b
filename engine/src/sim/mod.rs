//! The hybrid simulation loop, the same for every run (batch, streaming to a viewer,
//! paced in real time): sinks differ, the loop does not.
//!
//! 1. integrate with the chosen solver up to the next time event, sample hit or stop;
//! 2. after each accepted step check zero-crossing signs; locate the earliest crossing on
//!    the solver's dense output (Illinois) and cut the step there;
//! 3. at an event let blocks change mode or reset states, repeat mode checks until nothing
//!    changes (bounded: chattering is an error), restart the solver;
//! 4. record outputs on the output grid and at both sides of every event; log every event.

mod events;
mod run;
mod schedule;
mod stability;

pub use run::{run, run_start, ActiveRun, RunControl, RunResult, SimError};
pub use schedule::same_instant;
