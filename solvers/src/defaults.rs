//! Every default and tuning constant of the solvers, in one place, so that a reader (or a
//! change of policy) never has to hunt for a magic number inside an algorithm.

/// Relative tolerance of variable-step error control. 1e-6 is a stricter default than
/// Simulink's 1e-3 because driveline lock-up events are located on the dense output, whose
/// accuracy follows the step tolerance.
pub const DEFAULT_RTOL: f64 = 1e-6;

/// Absolute tolerance of variable-step error control, for states that pass through zero
/// (slip speeds, gauge pressures).
pub const DEFAULT_ATOL: f64 = 1e-8;

/// Upper bound on the step size of variable-step methods; unbounded by default.
pub const DEFAULT_MAX_STEP: f64 = f64::INFINITY;

/// Lower bound on the step size of variable-step methods, in seconds. Zero leaves only the
/// relative floor [`UNDERFLOW_EPS_FACTOR`]` * eps * |t|`, below which a step no longer
/// changes `t` meaningfully.
pub const DEFAULT_MIN_STEP: f64 = 0.0;

/// Fixed step size: none, because a fixed-step method has no sensible universal step and
/// must be told one (otherwise `SolverError::MissingStep`).
pub const DEFAULT_STEP: Option<f64> = None;

/// Initial step of variable-step methods: none = Hairer & Wanner's starting-step algorithm.
pub const DEFAULT_INITIAL_STEP: Option<f64> = None;

/// Steps shorter than `UNDERFLOW_EPS_FACTOR * f64::EPSILON * |t|` are a step-size
/// underflow whatever `min_step` says: at that size `t + h` is only a few ulps from `t`,
/// so error control has lost all meaning (Hairer's DOPRI5 uses 10 * uround).
pub const UNDERFLOW_EPS_FACTOR: f64 = 16.0;

/// Safety factor on the optimal step size predicted by the error estimate, so that the
/// next step is accepted with high probability (Hairer, Norsett, Wanner I, II.4).
pub const STEP_SAFETY: f64 = 0.9;

/// The step size shrinks by at most this factor per step (also after a rejection).
pub const STEP_FACTOR_MIN: f64 = 0.2;

/// The step size grows by at most this factor per step.
pub const STEP_FACTOR_MAX: f64 = 10.0;

/// Exponent beta of the PI step-size controller (Gustafsson; Hairer & Wanner II.4 and the
/// DOPRI5 code use 0.04). Zero gives the classical I controller. Damps step-size
/// oscillation when stability, not accuracy, limits the step.
pub const PI_BETA: f64 = 0.04;

/// Lower bound on the previous error norm remembered by the PI controller, so that a
/// nearly exact step does not make the next step-size factor explode (Hairer's 1e-4).
pub const PI_ERROR_FLOOR: f64 = 1e-4;

/// A variable step that would end less than 1% short of `t_limit` is stretched to end on
/// it, instead of leaving a sliver of a step after it (as DOPRI5 does at xend).
pub const STEP_STRETCH: f64 = 1.01;

/// Fixed-step methods treat a time within `GRID_SNAP_TOLERANCE * h` (plus round-off) of a
/// grid point as lying on it, so that round-off never produces a sliver step.
pub const GRID_SNAP_TOLERANCE: f64 = 1e-9;

/// Iteration bound of the Illinois root finder.
pub const ROOT_MAX_ITERATIONS: u32 = 100;

/// ode14x extrapolation stages (Simulink's default).
pub const DEFAULT_EXTRAPOLATION_ORDER: u32 = 4;

/// Newton iterations per implicit stage of fixed-step methods (Simulink's ode14x default).
pub const DEFAULT_NEWTON_ITERATIONS: u32 = 1;

/// Highest BDF order.
pub const DEFAULT_MAX_ORDER: u32 = 5;

/// Systems with more states than this use sparse LU when the Jacobian is sparse enough
/// ([`SPARSE_LU_MAX_FILL`]); smaller ones a dense LU. Measured (solvers/benches/linalg.rs,
/// release, one run, this 2-core machine) on a driveline chain (angle and speed states,
/// 4 entries per column), the small dense LU against faer's sparse LU: factor 1.2 vs
/// 1.9 us and solve 0.26 vs 0.31 us at n = 20, a tie at 35 (factor 3.2 vs 2.6 us, solve
/// 0.31 vs 0.31 us); above, sparse LU factors faster (4.8 vs 2.9 us at 48, 10.5 vs
/// 5.0 us at 60) and solves within 10% (0.48 vs 0.43 us, 0.73 vs 0.79 us). The crossover
/// could move up to about 35, where the two tie at the implicit solvers' several solves
/// per factorisation; it stays at 20 so that models of 21 to 35 states keep the
/// arithmetic (and round-off) they have.
pub const SPARSE_LU_MIN_DIMENSION: usize = 20;

/// Dense real iteration matrices with more states than this use faer's LU, smaller ones
/// the small dense LU (nalgebra's arithmetic, skipping exact zeros). Measured first
/// against nalgebra's own LU (solvers/tests/linalg.rs, `crossover_timings`, factor +
/// solve: nalgebra 1.4-1.6x faster up to n = 24, even at 48, faer 1.4x faster at 64,
/// 1.9x at 100, 2.7x at 200, 3.9x at 400); the small dense LU, on a dense random matrix
/// (solvers/benches/linalg.rs): factor 12 vs faer's 8 us and solve 0.67 vs 1.09 us at
/// n = 48, 26 vs 15 us and 1.0 vs 1.6 us at 60, so that with the implicit solvers'
/// several solves per factorisation the two tie near 60. Matrices that are mostly zeros
/// (driveline Jacobians) are factored 2-3x faster than by faer at 35 to 60.
pub const FAER_DENSE_LU_MIN_DIMENSION_REAL: usize = 48;

/// As [`FAER_DENSE_LU_MIN_DIMENSION_REAL`], for the complex matrices of Radau IIA, where
/// faer pays off much earlier (measured against nalgebra's LU, whose arithmetic the small
/// dense LU has): nalgebra 1.1-1.4x faster up to n = 8, faer 1.1x faster at 12, 1.5x at
/// 20, 3x at 48, 4x at 100, 6-8x at 200-400.
pub const FAER_DENSE_LU_MIN_DIMENSION_COMPLEX: usize = 10;

/// Sparse LU is used (above [`SPARSE_LU_MIN_DIMENSION`] states) when the LU factors of
/// the iteration matrix are predicted to hold at most this fraction of n^2 entries
/// (symbolic QR bound, `linalg::predicted_lu_fill`). Fill, not density, is what decides:
/// measured (`crossover_timings`, release), sparse LU was faster than faer's dense LU for
/// every pattern with predicted fill <= 0.3 (real: 1.9x at n = 30, 16x for a tridiagonal
/// n = 200, 216x at n = 1000; complex 2.4x, 28x, 560x), mixed between 0.3 and 0.55, and
/// mostly slower above; a random pattern of 1% density at n = 1000 fills to 2 (1.3x), a
/// band of half-width 5 only to 0.02 (69x).
pub const SPARSE_LU_MAX_FILL: f64 = 0.3;

/// Finite-difference Jacobians floor the magnitude of a state at this when choosing its
/// increment (`JacobianEvaluator::with_increment_floor`, to which the integrators pass
/// their absolute tolerance); the floor without one.
pub const DEFAULT_FD_INCREMENT_FLOOR: f64 = DEFAULT_ATOL;

/// A step makes a damped mode grow when it multiplies it by more than `1 +` this each
/// step (an e-fold in a thousand steps): beyond round-off in the eigenvalues, and far
/// below the factors of an unstable stiff mode (9 for Euler at five times its limit).
pub const STABILITY_MARGIN: f64 = 1e-3;

/// The stability check of explicit fixed steps solves a dense eigenvalue problem
/// (O(n^3)); above this many states it is skipped rather than cost more than the run.
pub const STABILITY_MAX_DENSE_STATES: usize = 400;
