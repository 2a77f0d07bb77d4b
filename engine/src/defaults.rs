//! Defaults and limits of the engine, in one place. Solver tolerances live in
//! `blocksim_solvers::defaults`.

use blocksim_solvers::Method;

/// Solver used when `[simulation]` names none.
pub const METHOD: Method = Method::Dopri5;

/// Variable-step methods get `max_step = (stop - start) * MAX_STEP_FRACTION` unless the
/// model sets one, so a short excursion of a zero-crossing function between two long steps
/// cannot be missed (Simulink uses the same 1/50).
pub const MAX_STEP_FRACTION: f64 = 1.0 / 50.0;

/// Subsystems may nest this deep.
pub const MAX_SUBSYSTEM_DEPTH: usize = 32;

/// A model may hold this many blocks once its subsystems are instantiated. Instances
/// multiply (24 levels of a subsystem used twice are 2^24 = 1.7e7 blocks), and loading
/// such a model would run for minutes towards exhausting memory, at roughly a kilobyte
/// per block before it is built; a million blocks is far beyond any real model and still
/// loads within seconds.
pub const MAX_BLOCKS: usize = 1_000_000;

/// A model or subsystem file may be this large. Parsing TOML into the spanned value tree
/// and the blocks' copies costs about 300 bytes of memory per array element (measured:
/// a 14 MiB file of 3.2e6 numbers takes 0.9 GB), up to 150 bytes per byte of text for an
/// array of one-digit numbers; so a 95 MiB file holding a 1e7-point inline table took
/// 16 s and 5.7 GB. This bounds that at about 1.2 GB. Data that large belongs in a data
/// file (`from_file`), which is read without a value tree. 8 MiB still holds some
/// 120 000 blocks in one file; larger models are built from subsystems.
pub const MAX_MODEL_FILE_BYTES: u64 = 8 << 20;

/// Mode-check rounds at one instant before the event iteration is declared chattering.
pub const MAX_EVENT_ITERATIONS: usize = 64;

/// Within one mode-check round, the outputs are re-evaluated after each of the first this
/// many mode changes, so the blocks after a changed one (in data-flow order) check their
/// modes on its new outputs (Gauss-Seidel). Past it the rest of the round checks on the
/// outputs as they are (the next round sees everything): a round costs at most this many
/// + 1 output evaluations even when thousands of blocks change at one instant.
pub const MAX_REEVALUATIONS_PER_ROUND: usize = 16;

/// Zeno detection: this many consecutive events ...
pub const CHATTER_EVENT_COUNT: usize = 64;
/// ... within `CHATTER_SPAN_PER_EVENT * CHATTER_EVENT_COUNT * max(1, |t|)` seconds stop the
/// run as chattering: the events accumulate towards a point in time the loop cannot pass.
pub const CHATTER_SPAN_PER_EVENT: f64 = 1e-7;
/// Also chattering: this many consecutive intervals between events (one event more),
/// each shorter than the one before, the last shorter than
/// `CHATTER_TINY_INTERVAL_REL * max(1, |t|)` seconds.
pub const CHATTER_GEOMETRIC_COUNT: usize = 8;
/// What "tiny" means for [`CHATTER_GEOMETRIC_COUNT`]: this fraction of `max(1, |t|)` seconds.
pub const CHATTER_TINY_INTERVAL_REL: f64 = 1e-6;

/// Root location stops when the bracket is narrower than
/// `max(ROOT_TIME_TOL_ABS * max(1, |t|), ROOT_TIME_TOL_STEP * step)`.
pub const ROOT_TIME_TOL_ABS: f64 = 1e-14;
/// The second term of that bound: a bracket width as a fraction of the step searched.
pub const ROOT_TIME_TOL_STEP: f64 = 1e-12;

/// Two time events closer than this (relative to max(1, |t|)) are one instant.
pub const SAME_INSTANT_REL: f64 = 1e-12;

/// Steps after which a run stops with an error rather than running forever.
pub const MAX_STEPS: u64 = 200_000_000;

/// An output grid that would record more values than this (rows times columns, the
/// time included) is refused before the run starts unless allowed: some 3 GB of CSV,
/// far beyond any shipped model (amt4_us06: 6,000 rows).
pub const MAX_OUTPUT_VALUES: f64 = 2e8;

/// An explicit fixed-step run checks its step against the stability limit at the start
/// and every this many steps (a mode change shows within them; each check costs a
/// Jacobian and a dense eigenvalue problem).
pub const STABILITY_CHECK_STEPS: u64 = 500;
/// States whose share of an unstable mode (in units of their tolerance) is at least this
/// fraction of the largest are named in the warning.
pub const STABILITY_MODE_SHARE: f64 = 0.1;

/// Progress check: every this many steps, the loop compares how far time advanced with
/// what the rest of the run needs ...
pub const PROGRESS_WINDOW_STEPS: u64 = 10_000;
/// ... and stops the run (no progress) when, at that rate, it would need more than this
/// many times [`MAX_STEPS`]: far beyond any run that could finish, while a stiff start
/// that takes tiny steps for a while and then speeds up is left alone.
pub const PROGRESS_MAX_STEPS_FACTOR: f64 = 1e4;

/// After an event, zero-crossing signs are read a moment later, at
/// `t + max(LOOK_AHEAD_STEP_FRACTION * last step, LOOK_AHEAD_MIN_REL * max(1, |t|))`.
pub const LOOK_AHEAD_STEP_FRACTION: f64 = 1e-6;
/// The floor of that look-ahead, as a fraction of `max(1, |t|)` seconds; also the first offset of the
/// search for the old side of a crossing whose step starts on its root.
pub const LOOK_AHEAD_MIN_REL: f64 = 1e-14;

/// How much a shaft without a declared initial speed weighs in the start's projection
/// onto the engaged couplings, relative to its inertia: little enough that the declared
/// speeds stand (to about this relative amount) wherever the couplings allow them, so a
/// locked gear train needs only its input and output speeds; enough to keep the solve
/// regular.
pub const UNDECLARED_SPEED_WEIGHT: f64 = 1e-12;

/// The start projects the declared initial shaft speeds onto the engaged couplings
/// (the declared shafts' angular momentum conserved); a declared speed it moves by more than
/// `INITIAL_SPEED_CHANGE_REL * |declared| + INITIAL_SPEED_CHANGE_ABS_RAD_S` is reported as a
/// changed initial condition. Speeds the couplings allow come back changed only by
/// round-off, which grows with the spread of the inertias (1e-6 to 1e3 kg m^2 in one
/// driveline) but stays far below this; and a micro-rad/s is no different start for any
/// driveline.
pub const INITIAL_SPEED_CHANGE_REL: f64 = 1e-6;
/// The absolute part of that threshold, rad/s; messages print speeds below it as `0 rad/s`.
pub const INITIAL_SPEED_CHANGE_ABS_RAD_S: f64 = 1e-6;
