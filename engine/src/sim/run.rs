//! The loop itself.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use blocksim_solvers::{locate_root, new_integrator, Integrator, Method, OdeSystem, SolverError, SolverStats};

use super::events::{ChatterMonitor, Crossings};
use super::schedule::{same_instant, seconds_text, Schedule};
use super::stability::StabilityWatch;
use crate::block::{Direction, EventCause};
use crate::compile::{ModeChange, RhsFailure, System};
use crate::defaults;
use crate::model::SimulationSpec;
use crate::ports::ZeroCrossing;
use crate::sink::{EventRecord, RunEnd, RunInfo, SignalInfo, Sink};

/// Why a run stopped early. Whatever was computed before is in the sinks. Every variant
/// has `t`, the simulation time in s at which the run stopped ([`SimError::time`]).
#[derive(Debug, Clone, thiserror::Error)]
#[allow(missing_docs)] // the fields are the message's placeholders; each variant says what it is
pub enum SimError {
    /// The integrator gave up (step-size underflow, a non-finite state, a Newton
    /// iteration that failed); `message` is its reason, with the state it names.
    #[error("solver {method} failed at t = {t} s: {message}")]
    Solver { method: &'static str, t: f64, message: String },
    /// `count` events since `since` that accumulate towards one instant (a Zeno run),
    /// among `blocks`.
    #[error("chattering: {count} events between t = {since} s and t = {t} s (blocks: {}); the events accumulate towards one instant", blocks.join(", "))]
    Chattering { t: f64, since: f64, count: usize, blocks: Vec<String> },
    /// Mode checks at one instant that do not reach a consistent set of modes: `blocks`
    /// keep changing.
    #[error("event iteration does not settle at t = {t} s: blocks {} keep changing mode", blocks.join(", "))]
    EventIteration { t: f64, blocks: Vec<String> },
    /// More than `steps` ([`defaults::MAX_STEPS`]) solver steps.
    #[error("more than {steps} steps at t = {t} s; raise the step size or check the model")]
    TooManySteps { t: f64, steps: u64 },
    /// Refused before the start: a fixed step of `step_s` over `span_s` needs `needed`
    /// steps, more than `limit`.
    #[error(
        "a fixed step of {step_s:e} s over {span_s} s would take {needed:.3e} steps, more than the limit of {limit}; \
         raise the step size (or the output step if only that is fine-grained) or shorten the run"
    )]
    StepBudget { t: f64, step_s: f64, span_s: f64, needed: f64, limit: u64 },
    /// The last window of `steps` advanced time by `advanced_s` only; the rest of the run
    /// would need `needed` steps. `states` are the fastest-changing states
    /// (`block.state`).
    #[error(
        "no progress at t = {t} s: {}; the fastest-changing states are {}. Something grows without bound or is \
         far stiffer than the solver can take (check the model's values, or use an implicit solver)",
        progress_text(*steps, *advanced_s, *needed),
        if states.is_empty() { "unknown".to_string() } else { states.join(", ") }
    )]
    NoProgress { t: f64, steps: u64, advanced_s: f64, needed: f64, states: Vec<String> },
    /// Refused before the start: `rows` rows of `columns` values, one every
    /// `interval_s` over `span_s`, are more than `limit` values.
    #[error(
        "recording every {} over {span_s:e} s would write {rows:.3e} rows of {columns} values \
         ({:.2e} values, some {} as CSV), more than the limit of {limit:.0e} values; raise the output step, log \
         fewer signals or shorten the run (or allow it: `--allow-large-output`)",
        seconds_text(*interval_s), *rows * *columns as f64, csv_size_text(*rows * *columns as f64)
    )]
    OutputTooLarge { t: f64, interval_s: f64, span_s: f64, rows: f64, columns: usize, limit: f64 },
    /// Stopped on request ([`RunControl::stop`]: Ctrl-C, SIGTERM).
    #[error("interrupted at t = {t} s")]
    Interrupted { t: f64 },
    /// An algebraic loop (`description`: its blocks) whose Newton iteration did not
    /// converge; `residual` is where it stopped.
    #[error("{description} did not converge at t = {t} s (residual {residual:e})")]
    AlgebraicLoop { t: f64, description: String, residual: f64 },
    /// A block reported a failure it cannot recover from (an impossible mode, a value
    /// outside its table), in `message`.
    #[error("block `{block}` at t = {t} s: {message}")]
    Block { t: f64, block: String, message: String },
    /// Output `port` of `block` came out NaN or infinite (`value`) when evaluated at
    /// `at_s` (a trial point of the step from `t`, where the accepted solution ends); `why`
    /// is the block's own explanation (`: division by zero in ...`) or empty.
    #[error("output `{block}.{port}` is {value} at t = {at_s} s{why}")]
    NonFiniteOutput { t: f64, at_s: f64, block: String, port: String, value: f64, why: String },
    /// The derivative of `state` of `block` came out NaN or infinite (`value`) at `at_s`,
    /// in the step from `t`.
    #[error("derivative of state `{state}` of block `{block}` is {value} at t = {at_s} s{why}")]
    NonFiniteDerivative { t: f64, at_s: f64, block: String, state: String, value: f64, why: String },
    /// The integrator `method` asked for a step below its minimum, `step_s`, in the step
    /// from `t`; `state` of `block` had the largest error.
    #[error(
        "solver {method} failed: step size underflow at t = {t} s: step {step_s:e} s is below the minimum step; \
         state `{state}` of block `{block}` ({block}.{state}) has the largest error (singularity, unhandled \
         discontinuity, or a stiff system that needs an implicit solver?)"
    )]
    StepSizeUnderflow { method: &'static str, t: f64, step_s: f64, block: String, state: String },
    /// A state of the integrator `method` became NaN or infinite in the step from `t`.
    #[error(
        "solver {method} failed: non-finite value (NaN or infinity) in state `{state}` of block `{block}` \
         ({block}.{state}) in the step from t = {t} s"
    )]
    NonFiniteState { method: &'static str, t: f64, block: String, state: String },
    /// Newton's iteration of the implicit `method` did not converge, even at step
    /// `step_s`; `state` of `block` had the largest scaled residual, `residual`.
    #[error(
        "solver {method} failed: Newton iteration does not converge at t = {t} s (step {step_s:e} s): state \
         `{state}` of block `{block}` ({block}.{state}) has residual {residual:e}"
    )]
    NewtonFailure { method: &'static str, t: f64, step_s: f64, block: String, state: String, residual: f64 },
}

impl SimError {
    /// The run's error for a right-hand side that failed as `failure` says, in the step
    /// from `t`.
    pub(crate) fn from_rhs(failure: RhsFailure, t: f64) -> SimError {
        match failure {
            RhsFailure::NonFiniteOutput { t: at_s, block, port, value, why } => {
                SimError::NonFiniteOutput { t, at_s, block, port, value, why }
            }
            RhsFailure::NonFiniteDerivative { t: at_s, block, state, value, why } => {
                SimError::NonFiniteDerivative { t, at_s, block, state, value, why }
            }
            RhsFailure::Loop(f) => SimError::AlgebraicLoop { t: f.t, description: f.description, residual: f.residual },
        }
    }

    /// The simulation time, s, at which the run stopped.
    pub fn time(&self) -> f64 {
        match self {
            SimError::Solver { t, .. }
            | SimError::Chattering { t, .. }
            | SimError::EventIteration { t, .. }
            | SimError::TooManySteps { t, .. }
            | SimError::StepBudget { t, .. }
            | SimError::OutputTooLarge { t, .. }
            | SimError::NoProgress { t, .. }
            | SimError::Interrupted { t }
            | SimError::AlgebraicLoop { t, .. }
            | SimError::Block { t, .. }
            | SimError::NonFiniteOutput { t, .. }
            | SimError::NonFiniteDerivative { t, .. }
            | SimError::StepSizeUnderflow { t, .. }
            | SimError::NonFiniteState { t, .. }
            | SimError::NewtonFailure { t, .. } => *t,
        }
    }
}

fn progress_text(steps: u64, advanced_s: f64, needed: f64) -> String {
    if advanced_s <= 0.0 {
        format!("the last {steps} steps did not advance time")
    } else {
        format!(
            "the last {steps} steps advanced time by {advanced_s:.3e} s: the run would need some {needed:.1e} steps"
        )
    }
}

/// Roughly what `values` numbers take as CSV text (shortest round-trip digits and a
/// separator: some 15 bytes each).
fn csv_size_text(values: f64) -> String {
    let bytes = values * 15.0;
    let (size, unit) = [(1e12, "TB"), (1e9, "GB"), (1e6, "MB"), (1e3, "kB")]
        .into_iter()
        .find(|(scale, _)| bytes >= *scale)
        .unwrap_or((1.0, "B"));
    format!("{:.0} {unit}", bytes / size)
}

/// Outside control of a run.
#[derive(Default)]
pub struct RunControl<'a> {
    /// Set (e.g. by a Ctrl-C or SIGTERM handler) to stop the run cleanly: it is checked
    /// before every step and every output row, so even a step that spans many rows of
    /// the output grid stops promptly.
    pub stop: Option<&'a AtomicBool>,
    /// Record an output grid above [`defaults::MAX_OUTPUT_VALUES`] instead of refusing it.
    pub allow_large_output: bool,
}

/// What a run did: how far it got, at what cost, what happened, and whether it failed.
#[derive(Debug, Clone)]
pub struct RunResult {
    /// The integration method the run used.
    pub method: Method,
    /// The solver's counts: steps, rejected steps, right-hand sides, Jacobians, LU
    /// factorisations.
    pub stats: SolverStats,
    /// Every event, in time order (mode changes, lock-ups, controller phases, ...).
    pub events: Vec<EventRecord>,
    /// Rows sent to the sinks.
    pub samples: u64,
    /// The start time, s.
    pub start_time_s: f64,
    /// Time reached (the stop time, unless the run failed or ended early on request).
    pub end_time_s: f64,
    /// Wall-clock time of the run, set-up included.
    pub wall_time: Duration,
    /// `Ok` when the run reached where it was asked to go; else why it stopped.
    pub outcome: Result<(), SimError>,
    /// Sinks that failed and were dropped during the run, with the reason.
    pub sink_warnings: Vec<String>,
    /// What the run noticed that did not stop it but may make its results wrong or
    /// other than asked for (an explicit solver beyond its stability limit, ...).
    pub warnings: Vec<crate::Warning>,
}

impl RunResult {
    /// Simulated seconds per wall-clock second.
    pub fn real_time_factor(&self) -> f64 {
        (self.end_time_s - self.start_time_s) / self.wall_time.as_secs_f64().max(1e-9)
    }
}

/// Run `sys` as `spec` says, feeding `sinks`.
pub fn run(
    sys: &mut System,
    spec: &SimulationSpec,
    model_name: &str,
    sinks: &mut [&mut dyn Sink],
    control: RunControl,
) -> RunResult {
    let mut active = ActiveRun::start(sys, spec, model_name, sinks, control);
    active.advance_to(spec.stop_time_s);
    active.finish()
}

/// What a run does at its start time, and no more: the solver set up, algebraic
/// variables made consistent, modes settled, the sample hits and crossings due at the
/// start handled, and the solver started on the derivatives there. `blocksim check`
/// runs it, so that a model whose run would fail at its start (an algebraic loop
/// without a solution, a NaN at t = 0) fails the check with the run's own error.
pub fn run_start(sys: &mut System, spec: &SimulationSpec, model_name: &str) -> RunResult {
    ActiveRun::start(sys, spec, model_name, &mut [], RunControl::default()).finish()
}

/// A run between its start and its end: started (the sinks have begun, the start
/// time's events are handled), advanced in as many pieces as the caller likes, each
/// landing exactly on the time asked for, then finished (the last row recorded, the
/// sinks ended). The pieces make the same run as one call, except that each pause
/// shortens the step that crosses it, as a time event does.
pub struct ActiveRun<'a, 's, 'k> {
    sys: &'a mut System,
    spec: &'a SimulationSpec,
    out: Output<'s, 'k>,
    wall: Instant,
    /// `None` when the run failed before its loop was set up.
    lp: Option<Loop>,
    outcome: Result<(), SimError>,
}

impl<'a, 's, 'k> ActiveRun<'a, 's, 'k> {
    /// Sets the run up and handles its start time; a run that cannot start (no solver
    /// for the method, a step or output budget exceeded, a failure at the start) keeps
    /// its error for [`ActiveRun::finish`] and advances no further.
    pub fn start(
        sys: &'a mut System,
        spec: &'a SimulationSpec,
        model_name: &str,
        sinks: &'s mut [&'k mut dyn Sink],
        control: RunControl<'s>,
    ) -> Self {
        let wall = Instant::now();
        let signals: Vec<SignalInfo> = sys.logged.iter().map(|(s, _)| s.clone()).collect();
        let mut out = Output::new(sinks, signals.len(), spec.output.step_s, spec.start_time_s, control.stop);
        out.begin(&RunInfo {
            model_name,
            signals: &signals,
            start_time_s: spec.start_time_s,
            stop_time_s: spec.stop_time_s,
        });
        let (lp, outcome) = match set_up(sys, spec, &mut out, signals.len(), control.allow_large_output) {
            Ok(mut lp) => {
                let outcome = lp.start(sys, &mut out);
                (Some(lp), outcome)
            }
            Err(e) => (None, Err(e)),
        };
        ActiveRun { sys, spec, out, wall, lp, outcome }
    }

    /// Time reached so far.
    pub fn time(&self) -> f64 {
        self.lp.as_ref().map_or(self.spec.start_time_s, |lp| lp.t)
    }

    /// The states at [`ActiveRun::time`], in the system's state order.
    pub fn states(&self) -> &[f64] {
        self.lp.as_ref().map_or(&[], |lp| &lp.x)
    }

    /// The compiled system, in the modes and with the signals of [`ActiveRun::time`].
    pub fn system(&self) -> &System {
        self.sys
    }

    /// The run's error, once it has failed.
    pub fn error(&self) -> Option<&SimError> {
        self.outcome.as_ref().err()
    }

    /// Runs on to `t_s` (at most the stop time) and pauses there, unless the run has
    /// failed: then it does nothing, and [`ActiveRun::finish`] reports the failure.
    pub fn advance_to(&mut self, t_s: f64) {
        let until = t_s.min(self.spec.stop_time_s);
        if let (Ok(()), Some(lp)) = (&self.outcome, self.lp.as_mut()) {
            self.outcome = lp.advance(self.sys, &mut self.out, until);
        }
    }

    /// Ends the run where it is: the last row (at the stop time, when it got there), the
    /// sinks ended, the result.
    pub fn finish(mut self) -> RunResult {
        let Some(mut lp) = self.lp.take() else {
            let start = self.spec.start_time_s;
            return self.out.finish(self.spec, self.wall, SolverStats::default(), Vec::new(), start, self.outcome);
        };
        if self.outcome.is_ok() && (lp.t >= lp.stop || same_instant(lp.t, lp.stop)) {
            self.out.final_point(self.sys, lp.stop.max(lp.t));
        }
        let stats = lp.integrator.stats();
        // Interrupted while writing the grid rows of a step: the rows reach past the step's start.
        let t_end = match self.outcome {
            Err(SimError::Interrupted { t }) => t,
            _ => lp.t,
        };
        let events = std::mem::take(&mut lp.events);
        self.out.finish(self.spec, self.wall, stats, events, t_end, self.outcome)
    }
}

/// The solver and the loop's state for a run of `spec`, or why the run cannot start.
fn set_up(
    sys: &mut System,
    spec: &SimulationSpec,
    out: &mut Output,
    n_signals: usize,
    allow_large_output: bool,
) -> Result<Loop, SimError> {
    let mut options = spec.solver.options;
    if !spec.solver.max_step_given && !spec.solver.method.is_fixed_step() {
        options.max_step = (spec.stop_time_s - spec.start_time_s) * defaults::MAX_STEP_FRACTION;
    }
    // Explicit methods cannot integrate algebraic variables: the system solves them.
    sys.eliminate_algebraic(!spec.solver.method.is_implicit());
    let integrator = new_integrator(spec.solver.method, &options, sys.n_states).map_err(|e| SimError::Solver {
        method: spec.solver.method.name(),
        t: spec.start_time_s,
        message: e.to_string(),
    })?;
    // A fixed-step run's step count is known: refuse one that would hit the step limit
    // now rather than after hours.
    let span_s = spec.stop_time_s - spec.start_time_s;
    let fixed_step_s = options.step.filter(|_| spec.solver.method.is_fixed_step());
    if let Some(step_s) = fixed_step_s {
        let needed = span_s / step_s;
        if needed > defaults::MAX_STEPS as f64 {
            return Err(SimError::StepBudget {
                t: spec.start_time_s,
                step_s,
                span_s,
                needed,
                limit: defaults::MAX_STEPS,
            });
        }
    }
    // So is an output that would fill the disk (1e7 s on a 10 ms grid: a 33 GB CSV). Its
    // size is known for an output grid, and without one for a fixed step (every step is
    // a row); a variable step's is not.
    if let (false, Some(interval_s)) = (allow_large_output, spec.output.step_s.or(fixed_step_s)) {
        let rows = (span_s / interval_s).floor() + 1.0;
        let columns = n_signals + 1;
        if rows * columns as f64 > defaults::MAX_OUTPUT_VALUES {
            let limit = defaults::MAX_OUTPUT_VALUES;
            return Err(SimError::OutputTooLarge { t: spec.start_time_s, interval_s, span_s, rows, columns, limit });
        }
    }
    let schedule = Schedule::new(sys, spec.start_time_s);
    if let Some(step_s) = fixed_step_s {
        out.warnings.extend(schedule.fixed_step_warnings(sys, step_s));
    }
    let longest_step_s = fixed_step_s.map(|h| schedule.shortest_period().map_or(h, |p| h.min(p)));
    let directions: Vec<Direction> = (0..sys.n_zero_crossings).map(|i| sys.zero_crossing_direction(i)).collect();
    Ok(Loop {
        x: sys.initial_states(),
        x_trial: vec![0.0; sys.n_states],
        dx: vec![0.0; sys.n_states],
        z: vec![0.0; sys.n_zero_crossings],
        z_trial: vec![0.0; sys.n_zero_crossings],
        schedule,
        crossings: Crossings::new(directions),
        chatter: ChatterMonitor::default(),
        t: spec.start_time_s,
        stop: spec.stop_time_s,
        steps: 0,
        integrator,
        events: Vec::new(),
        messages: Vec::new(),
        modes: ModeChange::default(),
        changed_blocks: Vec::new(),
        due: Vec::new(),
        method: spec.solver.method,
        only_inputs_jumped: false,
        tolerances: (options.rtol, options.atol),
        progress: Progress { t: spec.start_time_s, steps: 0 },
        stability: StabilityWatch::new(spec.solver.method, longest_step_s, (options.rtol, options.atol)),
    })
}

/// A zero crossing located inside the last step.
#[derive(Clone, Copy)]
struct Located {
    t: f64,
    index: usize,
    direction: Direction,
}

struct Loop {
    t: f64,
    stop: f64,
    /// Steps taken so far.
    steps: u64,
    x: Vec<f64>,
    x_trial: Vec<f64>,
    dx: Vec<f64>,
    z: Vec<f64>,
    z_trial: Vec<f64>,
    schedule: Schedule,
    crossings: Crossings,
    chatter: ChatterMonitor,
    integrator: Box<dyn Integrator>,
    events: Vec<EventRecord>,
    messages: Vec<String>,
    /// The mode before and after of the event just handled.
    modes: ModeChange,
    changed_blocks: Vec<usize>,
    due: Vec<usize>,
    method: Method,
    /// The last discrete instant changed no mode or state (see `discrete_instant`).
    only_inputs_jumped: bool,
    /// The solver's (rtol, atol), to name the states that hold a stalled run back.
    tolerances: (f64, f64),
    /// Where the current progress window started (see `check_progress`).
    progress: Progress,
    /// An explicit fixed step's stability limit, watched (`None` for other methods).
    stability: Option<StabilityWatch>,
}

/// The start of a window of [`defaults::PROGRESS_WINDOW_STEPS`] steps.
struct Progress {
    t: f64,
    steps: u64,
}

impl Loop {
    /// The solver's error as a structured one, the states it names by index named by
    /// block and state; a failed right-hand side as what the system found.
    fn solver_error(&self, sys: &mut System, e: SolverError) -> SimError {
        let method = self.method.name();
        let t_run = self.integrator.t().max(self.t);
        if let SolverError::Rhs { .. } = e {
            if let Some(failure) = sys.take_rhs_failure() {
                return SimError::from_rhs(failure, t_run);
            }
        }
        let owner = |i: usize| sys.state_owner(i).map(|(block, state)| (block.to_string(), state.to_string()));
        match e {
            SolverError::StepSizeUnderflow { t, h, worst_component } => {
                if let Some((block, state)) = owner(worst_component) {
                    return SimError::StepSizeUnderflow { method, t, step_s: h, block, state };
                }
            }
            SolverError::NonFinite { t, component } => {
                if let Some((block, state)) = owner(component) {
                    return SimError::NonFiniteState { method, t, block, state };
                }
            }
            SolverError::NewtonFailure { t, h, component, residual } => {
                if let Some((block, state)) = owner(component) {
                    return SimError::NewtonFailure { method, t, step_s: h, block, state, residual };
                }
            }
            _ => {}
        }
        SimError::Solver { method, t: t_run, message: e.to_string() }
    }

    /// The start time: consistent algebraic variables and modes, the hits and crossings
    /// due there, the first row, the solver started.
    fn start(&mut self, sys: &mut System, out: &mut Output) -> Result<(), SimError> {
        let t0 = self.t;
        self.consistent(sys)?;
        // Start: modes consistent with the initial values, then the hits due at the start.
        sys.eval_outputs(t0, &self.x);
        self.settle(sys, out, t0)?;
        event_failure(sys)?;
        if self.schedule.take_hits(t0) {
            sys.sample_hit(t0, &self.x, &self.schedule.hits);
            self.settle(sys, out, t0)?;
        }
        // Functions that start on their root take the side they are heading to.
        self.crossings_now(sys, out)?;
        sys.eval_outputs(t0, &self.x);
        // Recorded first: the row shows what failed.
        out.record(sys, t0);
        if let Some(failure) = sys.unseen_output_failure(t0, &self.x) {
            return Err(SimError::from_rhs(failure, t0));
        }
        self.restart(sys)?;
        self.watch_stability(sys, out, 0);
        Ok(())
    }

    /// Steps on to `until` (at most the stop time), landing on it.
    fn advance(&mut self, sys: &mut System, out: &mut Output, until: f64) -> Result<(), SimError> {
        while self.t < until && !same_instant(self.t, until) {
            if out.stop_requested() {
                return Err(SimError::Interrupted { t: self.t });
            }
            self.steps += 1;
            let steps = self.steps;
            if steps > defaults::MAX_STEPS {
                return Err(SimError::TooManySteps { t: self.t, steps: defaults::MAX_STEPS });
            }
            if steps - self.progress.steps >= defaults::PROGRESS_WINDOW_STEPS {
                self.check_progress(sys, steps)?;
            }
            let t_limit = self.schedule.next_time().min(until);
            let stepped = self.integrator.step(sys, t_limit);
            stepped.map_err(|e| self.solver_error(sys, e))?;
            let t_new = self.integrator.t();
            self.x_trial.copy_from_slice(self.integrator.x());
            sys.eval_outputs(t_new, &self.x_trial);
            if let Some(f) = sys.loop_failure.take() {
                return Err(SimError::AlgebraicLoop { t: f.t, description: f.description, residual: f.residual });
            }
            // Found at the step's end; the run stands at its start.
            if let Some(failure) = sys.unseen_output_failure(t_new, &self.x_trial) {
                return Err(SimError::from_rhs(failure, self.t));
            }
            sys.eval_zero_crossings(t_new, &self.x_trial, &mut self.z_trial);

            if let Some(located) = self.earliest_crossing(sys) {
                self.zero_crossing_event(sys, out, located)?;
                continue;
            }

            let gridded = out.grid_until(sys, self.integrator.as_ref(), &mut self.x_trial, t_new)?;
            self.t = t_new;
            self.x.copy_from_slice(self.integrator.x());
            self.crossings.accept(&self.z_trial);
            self.crossings.at_root.iter_mut().for_each(|r| *r = false);
            self.z.copy_from_slice(&self.z_trial);
            if gridded {
                // The buffer holds the last grid point's outputs, not the step end's.
                sys.eval_outputs(self.t, &self.x);
            }
            let mut restart = sys.major_step(self.t, &self.x);
            if restart {
                sys.eval_outputs(self.t, &self.x);
                sys.eval_zero_crossings(self.t, &self.x, &mut self.z);
            }
            // Hits and time events due at the stop time are processed too, so the last row
            // shows what a discrete controller computes there.
            if same_instant(self.t, self.schedule.next_time()) || self.schedule_due(self.t) {
                restart |= self.discrete_instant(sys, out)?;
            }
            out.grid_point_or_step(sys, self.t);
            if restart {
                self.restart(sys)?;
            }
            self.watch_stability(sys, out, steps);
        }
        Ok(())
    }

    /// Stops a run whose steps no longer advance time at a rate that could ever reach
    /// the stop time (a torque of 1e160 N m: steps of 1e-170 s at t = 0, where the
    /// solver's underflow bound, relative to |t|, does not apply). Called once per
    /// window of steps; the window's advance is compared with what the rest of the run
    /// needs within [`defaults::PROGRESS_MAX_STEPS_FACTOR`] times the step limit.
    fn check_progress(&mut self, sys: &mut System, steps: u64) -> Result<(), SimError> {
        let window = steps - self.progress.steps;
        let advanced_s = self.t - self.progress.t;
        let remaining_s = self.stop - self.t;
        let needed = remaining_s / advanced_s.max(f64::MIN_POSITIVE) * window as f64;
        self.progress = Progress { t: self.t, steps };
        if needed <= defaults::PROGRESS_MAX_STEPS_FACTOR * defaults::MAX_STEPS as f64 {
            return Ok(());
        }
        Err(SimError::NoProgress { t: self.t, steps: window, advanced_s, needed, states: self.fastest_states(sys) })
    }

    /// The states that change fastest relative to their error tolerance: those that
    /// force the solver's steps down. At most three, as `block.state`.
    fn fastest_states(&mut self, sys: &mut System) -> Vec<String> {
        if sys.rhs(self.t, &self.x, &mut self.dx).is_err() {
            return Vec::new();
        }
        let (rtol, atol) = self.tolerances;
        let mut rates: Vec<(f64, usize)> = (0..self.x.len())
            .map(|i| (self.dx[i].abs() / (atol + rtol * self.x[i].abs()), i))
            .filter(|(r, _)| *r > 0.0)
            .collect();
        rates.sort_by(|a, b| b.0.total_cmp(&a.0));
        rates
            .iter()
            .take(3)
            .filter_map(|&(_, i)| sys.state_owner(i).map(|(block, state)| format!("{block}.{state}")))
            .collect()
    }

    fn watch_stability(&mut self, sys: &mut System, out: &mut Output, steps: u64) {
        if let Some(warning) = self.stability.as_mut().and_then(|w| w.check(sys, self.t, &self.x, steps)) {
            out.warnings.push(warning);
        }
    }

    fn schedule_due(&mut self, t: f64) -> bool {
        self.schedule.due_time_events(t, &mut self.due);
        !self.due.is_empty()
    }

    /// Algebraic variables consistent with the differential states (at the start and
    /// after events, which may have changed those).
    fn consistent(&mut self, sys: &mut System) -> Result<(), SimError> {
        sys.solve_algebraic(self.t, &mut self.x).map_err(|f| SimError::AlgebraicLoop {
            t: f.t,
            description: f.description,
            residual: f.residual,
        })
    }

    fn restart(&mut self, sys: &mut System) -> Result<(), SimError> {
        if std::mem::take(&mut self.only_inputs_jumped) {
            self.integrator.expect_same_jacobian();
        }
        let restarted = self.integrator.restart(sys, self.t, &self.x);
        restarted.map_err(|e| self.solver_error(sys, e))
    }

    /// The earliest located zero crossing in the last step, if any triggers.
    fn earliest_crossing(&mut self, sys: &mut System) -> Option<Located> {
        let (ta, tb) = (self.integrator.t_prev(), self.integrator.t());
        let mut earliest: Option<Located> = None;
        for i in 0..self.z.len() {
            let fb = self.z_trial[i];
            let direction = match self.crossings.crossed(i, fb) {
                Some((direction, true)) => direction,
                Some((_, false)) => continue,
                // Same sign at both ends; a function that started on its root may still
                // have gone to the other side and back within the step (searched below).
                None if self.crossings.at_root[i] && fb != 0.0 => {
                    if fb > 0.0 {
                        Direction::Rising
                    } else {
                        Direction::Falling
                    }
                }
                None => continue,
            };
            if !self.crossings.triggers(i, direction) {
                continue;
            }
            let tol = (defaults::ROOT_TIME_TOL_ABS * tb.abs().max(1.0)).max(defaults::ROOT_TIME_TOL_STEP * (tb - ta));
            let integrator = self.integrator.as_ref();
            let (x_trial, z_trial) = (&mut self.x_trial, &mut self.z_trial);
            let mut f = |t: f64| {
                integrator.interpolate(t, x_trial);
                sys.zero_crossings_at(t, x_trial, z_trial);
                z_trial[i]
            };
            // The step may start on this function's root (just after an event): find a
            // left end on the old side inside the step.
            let mut left = (self.z[i].signum() != fb.signum() && self.z[i] != 0.0).then_some((ta, self.z[i]));
            // Geometric search, since the excursion may be far shorter than the step.
            let mut offset = defaults::LOOK_AHEAD_MIN_REL * ta.abs().max(1.0);
            while left.is_none() && ta + offset < tb {
                let tl = ta + offset;
                let fl = f(tl);
                if fl != 0.0 && fl.signum() != fb.signum() {
                    left = Some((tl, fl));
                }
                offset *= 8.0;
            }
            let Some((ta_i, fa)) = left else {
                // The step started exactly on the root and the function has gone on to the
                // other side: it left zero at the start of this step (a fixed step landing
                // on a ramp's zero) or later (a force held at exactly 0 N by `max(0, ..)`
                // that starts to rise inside the step). The event is where it leaves.
                if self.z[i] == 0.0 && self.crossings.crossed(i, fb).is_some() {
                    let t_leave = leaves_zero(&mut f, ta, tb, fb, tol);
                    if earliest.is_none_or(|e| t_leave < e.t) {
                        earliest = Some(Located { t: t_leave, index: i, direction });
                    }
                }
                self.x_trial.copy_from_slice(self.integrator.x());
                sys.zero_crossings_at(tb, &self.x_trial, &mut self.z_trial);
                continue;
            };
            let root = locate_root(&mut f, ta_i, fa, tb, fb, tol);
            // Blocks are promised a time just past the crossing: if the root finder stopped
            // exactly on zero, step a few ulps on to where the function has changed sign.
            let mut t_root = root.right;
            if f(t_root) == 0.0 {
                let mut next = t_root;
                for _ in 0..64 {
                    next = next.next_up();
                    if next > tb {
                        break;
                    }
                    let v = f(next);
                    if v != 0.0 {
                        if v.signum() == fb.signum() {
                            t_root = next;
                        }
                        break;
                    }
                }
            }

            if earliest.is_none_or(|e| t_root < e.t) {
                earliest = Some(Located { t: t_root, index: i, direction });
            }
            // Restore the end-of-step values for the next function's check.
            self.x_trial.copy_from_slice(self.integrator.x());
            sys.zero_crossings_at(tb, &self.x_trial, &mut self.z_trial);
        }
        earliest
    }

    /// Handle the zero-crossing event at `t_event` inside the last step.
    fn zero_crossing_event(&mut self, sys: &mut System, out: &mut Output, located: Located) -> Result<(), SimError> {
        let t_event = located.t;
        out.grid_until(sys, self.integrator.as_ref(), &mut self.x_trial, t_event)?;
        self.integrator.interpolate(t_event, &mut self.x);
        self.t = t_event;
        sys.zero_crossings_at(t_event, &self.x, &mut self.z_trial);
        out.stash_left(sys);

        let mut any_change = false;
        for i in 0..self.z.len() {
            // The located function may sit exactly on zero at the event time.
            let crossing = self
                .crossings
                .crossed(i, self.z_trial[i])
                .or((i == located.index).then_some((located.direction, true)));
            let Some((dir, triggers)) = crossing else { continue };
            self.crossings.set_crossed(i, dir);
            if !triggers {
                continue;
            }
            let b = sys.zero_crossing_owner(i);
            let index = ZeroCrossing::nth(i - sys.info[b].zero_crossings.start);
            self.messages.clear();
            let cause = EventCause::ZeroCrossing { index, direction: dir };
            if sys.handle_event(b, t_event, cause, &mut self.x, &mut self.messages, &mut self.modes) {
                any_change = true;
                self.log(sys, out, b, t_event, cause);
            }
        }
        any_change |= self.settle(sys, out, t_event)?;
        self.after_event(sys, out, any_change)?;
        if same_instant(self.t, self.schedule.next_time()) {
            self.discrete_instant(sys, out)?;
        }
        // The crossing itself may have changed modes: then the Jacobian goes.
        self.only_inputs_jumped &= !any_change;
        out.grid_point_or_step(sys, self.t);
        self.restart(sys)
    }

    /// Time events and sample hits due now. Returns true (the solver must restart).
    fn discrete_instant(&mut self, sys: &mut System, out: &mut Output) -> Result<bool, SimError> {
        let t = self.t;
        out.stash_left(sys);
        let mut any_change = false;
        self.schedule.due_time_events(t, &mut self.due);
        for k in 0..self.due.len() {
            let b = self.due[k];
            self.messages.clear();
            if sys.handle_event(b, t, EventCause::TimeEvent, &mut self.x, &mut self.messages, &mut self.modes) {
                any_change = true;
                self.log(sys, out, b, t, EventCause::TimeEvent);
            }
        }
        if any_change {
            any_change |= self.settle(sys, out, t)?;
        }
        if self.schedule.take_hits(t) {
            sys.eval_outputs(t, &self.x);
            sys.sample_hit(t, &self.x, &self.schedule.hits);
            any_change |= self.settle(sys, out, t)?;
        }
        if !any_change && self.due.is_empty() && self.crossings_unmoved(sys) {
            // A quiet sample hit: no mode changed and no zero-crossing function moved, so
            // there is no crossing for `crossings_now` to find; to the crossings it is the
            // end of an ordinary step.
            event_failure(sys)?;
            sys.eval_outputs(t, &self.x);
            self.schedule.refresh_time_events(sys, t);
        } else {
            self.after_event(sys, out, any_change)?;
        }
        // Only discrete outputs moved: the continuous equations are the same.
        self.only_inputs_jumped = !any_change;
        Ok(true)
    }

    /// Whether every zero-crossing function at the current instant has the value (bit for
    /// bit) it had at the end of the step, none of them exactly zero (a function on its
    /// threshold gets `crossings_now`'s attention at every instant).
    fn crossings_unmoved(&mut self, sys: &mut System) -> bool {
        sys.eval_outputs(self.t, &self.x);
        sys.eval_zero_crossings(self.t, &self.x, &mut self.z_trial);
        self.z.iter().zip(&self.z_trial).all(|(a, b)| a.to_bits() == b.to_bits() && *a != 0.0)
    }

    /// Common tail of every event instant: crossings the event itself caused, then
    /// re-evaluate, record the right side, refresh the schedule, watch for chattering.
    fn after_event(&mut self, sys: &mut System, out: &mut Output, mut changed: bool) -> Result<(), SimError> {
        let t = self.t;
        event_failure(sys)?;
        if changed {
            self.consistent(sys)?;
        }
        changed |= self.crossings_now(sys, out)?;
        event_failure(sys)?;
        sys.eval_outputs(t, &self.x);
        self.schedule.refresh_time_events(sys, t);
        if changed {
            out.record_event_sides(sys, t);
            if let Some((since, count)) = self.chatter.note(t) {
                let mut blocks: Vec<String> = Vec::new();
                for e in self.events.iter().rev().take(count) {
                    if !blocks.contains(&e.block) {
                        blocks.push(e.block.clone());
                    }
                }
                return Err(SimError::Chattering { t, since, count, blocks });
            }
        }
        Ok(())
    }

    /// Zero-crossing signs at an event instant (or the start). Blocks decide modes from
    /// the values at this instant, so the loop takes the same view: a function's sign is
    /// its value's sign now. Two cases need more:
    /// - exactly zero (a relational fed `sin(t)` from t = 0): the block cannot tell, so
    ///   the side the function is heading to (read a moment later) is the crossing, fired
    ///   now;
    /// - exactly zero and not moving: on neither side, so that leaving it either way is a
    ///   crossing; if it came there from a side at this instant, its block gets a mode
    ///   check to decide its mode for "on the threshold";
    /// - on its root up to round-off (a ball's height right after a bounce, -1e-15):
    ///   marked, so that a step that goes up and comes back down within one step is
    ///   searched for that excursion instead of looking below the floor at both ends.
    ///
    /// Repeats while fired crossings change something (bounded). Returns whether
    /// anything changed.
    fn crossings_now(&mut self, sys: &mut System, out: &mut Output) -> Result<bool, SimError> {
        let t = self.t;
        let mut changed = false;
        for _ in 0..defaults::MAX_EVENT_ITERATIONS {
            sys.eval_outputs(t, &self.x);
            sys.eval_zero_crossings(t, &self.x, &mut self.z);
            if self.z.is_empty() {
                return Ok(changed);
            }
            let look_ahead_ok = sys.rhs(t, &self.x, &mut self.dx).is_ok();
            if look_ahead_ok {
                let last_step = self.integrator.t() - self.integrator.t_prev();
                let delta = (defaults::LOOK_AHEAD_STEP_FRACTION * last_step)
                    .max(defaults::LOOK_AHEAD_MIN_REL * t.abs().max(1.0));
                for ((xl, x), d) in self.x_trial.iter_mut().zip(&self.x).zip(&self.dx) {
                    *xl = x + delta * d;
                }
                // The blocks handle their events from the outputs at t: kept, not
                // evaluated again after the look ahead.
                sys.save_evaluation();
                sys.zero_crossings_at(t + delta, &self.x_trial, &mut self.z_trial);
                sys.restore_evaluation();
            }
            let mut fired = false;
            for i in 0..self.z.len() {
                let change = if look_ahead_ok { self.z_trial[i] - self.z[i] } else { 0.0 };
                let at_root = change != 0.0 && self.z[i].abs() <= change.abs();
                self.crossings.at_root[i] = at_root && self.z[i] != 0.0;
                if self.z[i] == 0.0 && change == 0.0 && look_ahead_ok {
                    // Exactly on the threshold and staying there (a sleeve stopped at its
                    // ring with no force, a clutch force held at 0 N): on neither side, so
                    // that leaving it either way later is a crossing.
                    let arrived = self.crossings.last_sign[i] != 0;
                    self.crossings.on_threshold(i);
                    // It came here from one side at this instant without crossing (a force
                    // ramped down to exactly 0 N at a breakpoint, where nothing else
                    // changed): its block decides its mode for the threshold now.
                    if arrived {
                        let b = sys.zero_crossing_owner(i);
                        self.messages.clear();
                        if sys.handle_event(
                            b,
                            t,
                            EventCause::ModeCheck,
                            &mut self.x,
                            &mut self.messages,
                            &mut self.modes,
                        ) {
                            fired = true;
                            self.log(sys, out, b, t, EventCause::ModeCheck);
                        }
                    }
                    continue;
                }
                if self.z[i] != 0.0 || !at_root {
                    self.crossings.accept_one(i, self.z[i]);
                    continue;
                }
                let heading = if change > 0.0 { Direction::Rising } else { Direction::Falling };
                let new_sign = if change > 0.0 { 1 } else { -1 };
                if self.crossings.last_sign[i] == new_sign {
                    continue;
                }
                self.crossings.set_crossed(i, heading);
                if !self.crossings.triggers(i, heading) {
                    continue;
                }
                let b = sys.zero_crossing_owner(i);
                let index = ZeroCrossing::nth(i - sys.info[b].zero_crossings.start);
                self.messages.clear();
                let cause = EventCause::ZeroCrossing { index, direction: heading };
                if sys.handle_event(b, t, cause, &mut self.x, &mut self.messages, &mut self.modes) {
                    fired = true;
                    self.log(sys, out, b, t, cause);
                }
            }
            if !fired {
                return Ok(changed);
            }
            changed = true;
            self.settle(sys, out, t)?;
        }
        Err(SimError::EventIteration { t, blocks: Vec::new() })
    }

    /// Mode checks until no block changes (bounded). Returns whether anything changed.
    ///
    /// The mode blocks are checked in data-flow order (`System::order_mode_checks`), and
    /// after a change the outputs are evaluated again before the next block checks
    /// (Gauss-Seidel, bounded by [`defaults::MAX_REEVALUATIONS_PER_ROUND`]): a block
    /// downstream of a changed one sees its new outputs in the same round. Checking all
    /// blocks on one snapshot would let it react, for one round, to an upstream block's old
    /// mode with new inputs (a new gear command before the shift controller's phase has
    /// restarted: a synchroniser dog pulled out and pushed back in at the same instant).
    fn settle(&mut self, sys: &mut System, out: &mut Output, t: f64) -> Result<bool, SimError> {
        let mut any = false;
        for _ in 0..defaults::MAX_EVENT_ITERATIONS {
            sys.eval_outputs(t, &self.x);
            self.changed_blocks.clear();
            let mut stale = false;
            for k in 0..sys.plan.mode_blocks.len() {
                let b = sys.plan.mode_blocks[k];
                if stale && self.changed_blocks.len() <= defaults::MAX_REEVALUATIONS_PER_ROUND {
                    sys.eval_outputs(t, &self.x);
                    stale = false;
                }
                self.messages.clear();
                if sys.handle_event(b, t, EventCause::ModeCheck, &mut self.x, &mut self.messages, &mut self.modes) {
                    self.changed_blocks.push(b);
                    self.log(sys, out, b, t, EventCause::ModeCheck);
                    stale = true;
                }
            }
            if self.changed_blocks.is_empty() {
                return Ok(any);
            }
            any = true;
        }
        Err(SimError::EventIteration {
            t,
            blocks: self.changed_blocks.iter().map(|&b| sys.info[b].name.clone()).collect(),
        })
    }

    /// The block's messages of the event just handled, as records with its cause and
    /// its mode before and after.
    fn log(&mut self, sys: &System, out: &mut Output, b: usize, t: f64, cause: EventCause) {
        for message in self.messages.drain(..) {
            let rec = EventRecord {
                t,
                block: sys.info[b].name.clone(),
                cause: sys.event_kind(b, cause),
                mode_before: self.modes.before().map(str::to_string),
                mode_after: self.modes.after().map(str::to_string),
                message,
            };
            out.event(&rec);
            self.events.push(rec);
        }
    }
}

/// Where a function that is exactly zero at `ta` and has the sign of `fb` at `tb` leaves
/// zero for that side: bisection on "has fb's sign", since on a plateau of zeros there is
/// no sign change to interpolate. `ta` itself when it leaves within `tol` of it.
fn leaves_zero(f: &mut dyn FnMut(f64) -> f64, ta: f64, tb: f64, fb: f64, tol: f64) -> f64 {
    let (mut lo, mut hi) = (ta, tb);
    while hi - lo > tol {
        let mid = 0.5 * (lo + hi);
        if !(mid > lo && mid < hi) {
            break;
        }
        let v = f(mid);
        if v != 0.0 && v.signum() == fb.signum() {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    if hi - ta <= tol {
        ta
    } else {
        hi
    }
}

/// The first event a block could not handle, as an error.
fn event_failure(sys: &mut System) -> Result<(), SimError> {
    match sys.event_failure.take() {
        Some((b, t, message)) => Err(SimError::Block { t, block: sys.info[b].name.clone(), message }),
        None => Ok(()),
    }
}

/// The sinks, the output grid and the row buffers.
struct Output<'s, 'k> {
    sinks: &'s mut [&'k mut dyn Sink],
    /// The run's stop request ([`RunControl::stop`]).
    stop: Option<&'s AtomicBool>,
    alive: Vec<bool>,
    /// Sinks that failed, and why.
    sink_warnings: Vec<String>,
    /// What the run noticed ([`RunResult::warnings`]).
    warnings: Vec<crate::Warning>,
    row: Vec<f64>,
    left: Vec<f64>,
    step: Option<f64>,
    origin: f64,
    /// Index of the next grid point to record.
    next_k: u64,
    last_recorded: f64,
    samples: u64,
}

impl<'s, 'k> Output<'s, 'k> {
    fn new(
        sinks: &'s mut [&'k mut dyn Sink],
        n: usize,
        step: Option<f64>,
        origin: f64,
        stop: Option<&'s AtomicBool>,
    ) -> Self {
        let alive = vec![true; sinks.len()];
        Output {
            sinks,
            stop,
            alive,
            sink_warnings: Vec::new(),
            warnings: Vec::new(),
            row: vec![0.0; n],
            left: vec![0.0; n],
            step,
            origin,
            next_k: 0,
            last_recorded: f64::NEG_INFINITY,
            samples: 0,
        }
    }

    fn stop_requested(&self) -> bool {
        self.stop.is_some_and(|s| s.load(Ordering::Relaxed))
    }

    fn each(&mut self, f: &mut dyn FnMut(&mut dyn Sink) -> std::io::Result<()>) {
        for (i, s) in self.sinks.iter_mut().enumerate() {
            if self.alive[i] {
                if let Err(e) = f(&mut **s) {
                    self.alive[i] = false;
                    self.sink_warnings.push(format!("{} stopped receiving data: {e}", s.describe()));
                }
            }
        }
    }

    fn begin(&mut self, info: &RunInfo) {
        self.each(&mut |s| s.begin(info));
    }

    fn emit(&mut self, t: f64, use_left: bool) {
        if self.receiving() {
            let row = if use_left { std::mem::take(&mut self.left) } else { std::mem::take(&mut self.row) };
            self.each(&mut |s| s.sample(t, &row));
            if use_left {
                self.left = row;
            } else {
                self.row = row;
            }
        }
        self.samples += 1;
        self.last_recorded = t;
    }

    /// Whether a sink still takes rows: without one (`Simulation::run(&mut [])`, every sink
    /// failed) rows are only counted.
    fn receiving(&self) -> bool {
        self.alive.contains(&true)
    }

    /// Record the current signal values at `t`.
    fn record(&mut self, sys: &System, t: f64) {
        self.emit_current(sys, t);
        self.skip_grid_through(t);
    }

    /// Emit the logged signals the buffer holds as the row at `t`.
    fn emit_current(&mut self, sys: &System, t: f64) {
        if self.receiving() {
            sys.logged_values(&mut self.row);
        }
        self.emit(t, false);
    }

    fn grid_time(&self, k: u64) -> f64 {
        self.origin + k as f64 * self.step.unwrap_or(f64::INFINITY)
    }

    fn skip_grid_through(&mut self, t: f64) {
        if self.step.is_some() {
            while self.grid_time(self.next_k) < t || same_instant(self.grid_time(self.next_k), t) {
                self.next_k += 1;
            }
        }
    }

    /// Grid points before `t` not yet recorded, from the dense output of the last step;
    /// whether there were any (the signal buffer then holds the last one's outputs).
    /// One step may span millions of rows, so a stop request is answered row by row; the
    /// rows written so far are kept and the run ends at the last of them.
    fn grid_until(
        &mut self,
        sys: &mut System,
        integ: &dyn Integrator,
        x: &mut [f64],
        t: f64,
    ) -> Result<bool, SimError> {
        if self.step.is_none() {
            return Ok(false);
        }
        let mut gridded = false;
        loop {
            let tg = self.grid_time(self.next_k);
            if tg >= t || same_instant(tg, t) {
                return Ok(gridded);
            }
            gridded = true;
            if self.stop_requested() {
                return Err(SimError::Interrupted { t: self.last_recorded });
            }
            integ.interpolate(tg, x);
            sys.eval_outputs(tg, x);
            if let Some(failure) = sys.unseen_output_failure(tg, x) {
                return Err(SimError::from_rhs(failure, self.last_recorded));
            }
            self.emit_current(sys, tg);
            self.next_k += 1;
        }
    }

    /// After a step (and any events at its end): the grid point at `t` if there is one,
    /// or, without a grid, the step's end.
    fn grid_point_or_step(&mut self, sys: &System, t: f64) {
        let on_grid = self.step.is_some() && same_instant(self.grid_time(self.next_k), t);
        if (self.step.is_none() || on_grid) && !same_instant(self.last_recorded, t) {
            self.record(sys, t);
        } else if on_grid {
            self.next_k += 1;
        }
    }

    /// Values just before an event, kept until we know whether the event changed anything
    /// (copied only for sinks that take rows, as [`Output::emit_current`] does).
    fn stash_left(&mut self, sys: &System) {
        if self.receiving() {
            sys.logged_values(&mut self.left);
        }
    }

    fn record_event_sides(&mut self, sys: &System, t: f64) {
        self.emit(t, true);
        self.emit_current(sys, t);
        self.skip_grid_through(t);
    }

    fn final_point(&mut self, sys: &System, t: f64) {
        if !same_instant(self.last_recorded, t) {
            self.record(sys, t);
        }
    }

    fn event(&mut self, rec: &EventRecord) {
        self.each(&mut |s| s.event(rec));
    }

    fn finish(
        mut self,
        spec: &SimulationSpec,
        wall: Instant,
        stats: SolverStats,
        events: Vec<EventRecord>,
        t_end: f64,
        outcome: Result<(), SimError>,
    ) -> RunResult {
        let end = match &outcome {
            Ok(()) => RunEnd::Completed,
            Err(e) => RunEnd::Failed { t: e.time(), message: e.to_string() },
        };
        self.each(&mut |s| s.end(&end));
        RunResult {
            method: spec.solver.method,
            stats,
            events,
            samples: self.samples,
            start_time_s: spec.start_time_s,
            end_time_s: t_end,
            wall_time: wall.elapsed(),
            outcome,
            sink_warnings: self.sink_warnings,
            warnings: self.warnings,
        }
    }
}
