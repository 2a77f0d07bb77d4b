//! The interface between an integrator and the system it integrates.

use crate::error::{RhsError, SolverError};
use crate::jacobian::{CurrentSparsity, Jacobian, Sparsity};
use crate::method::Method;

/// A system M x' = f(t, x) of fixed dimension, with M = I for an ODE and M diagonal with
/// zeros on the algebraic components of a semi-explicit index-1 DAE (0 = f_i(t, x)).
/// Explicit methods only call `rhs`; implicit methods also use the Jacobian, its
/// sparsity and the algebraic components where the system provides them.
pub trait OdeSystem {
    fn dimension(&self) -> usize;
    /// dx = f(t, x). An Err aborts the step (the system reports e.g. a NaN it found).
    fn rhs(&mut self, t: f64, x: &[f64], dx: &mut [f64]) -> Result<(), RhsError>;

    /// Which entries of df/dx may be nonzero, if the system knows (the block graph does);
    /// finite differences then perturb groups of structurally independent columns at once.
    fn jacobian_sparsity(&self) -> Option<&Sparsity> {
        None
    }

    /// The pattern of df/dx as the system is now, where it is finer than
    /// [`OdeSystem::jacobian_sparsity`] (a subset of it) and changes with the system's
    /// modes: a driveline's rigid couplings join shafts in some modes only. It holds until
    /// the system next changes (an event, after which the integrator is restarted);
    /// [`CurrentSparsity::generation`] changes whenever the pattern does, so what a caller
    /// derives from it (finite differences' column groups) is derived again only then.
    fn current_sparsity(&mut self) -> Option<CurrentSparsity<'_>> {
        None
    }

    /// df/dx at (t, x) written into `jac`, if the system can compute it analytically.
    /// Returns `Ok(false)` when it cannot (the default); the solver then uses finite
    /// differences.
    fn jacobian(&mut self, _t: f64, _x: &[f64], _jac: &mut Jacobian) -> Result<bool, RhsError> {
        Ok(false)
    }

    /// `Some(mask)` with `mask[i] == true` for each algebraic component (M_ii = 0);
    /// `None` for an ODE. Only implicit methods accept algebraic components.
    fn algebraic_components(&self) -> Option<&[bool]> {
        None
    }
}

/// An [`OdeSystem`] made of a closure, for tests and small problems.
pub struct FnSystem<F> {
    dimension: usize,
    f: F,
}

impl<F> FnSystem<F>
where
    F: FnMut(f64, &[f64], &mut [f64]) -> Result<(), RhsError>,
{
    pub fn new(dimension: usize, f: F) -> Self {
        FnSystem { dimension, f }
    }
}

impl<F> OdeSystem for FnSystem<F>
where
    F: FnMut(f64, &[f64], &mut [f64]) -> Result<(), RhsError>,
{
    fn dimension(&self) -> usize {
        self.dimension
    }

    fn rhs(&mut self, t: f64, x: &[f64], dx: &mut [f64]) -> Result<(), RhsError> {
        (self.f)(t, x, dx)
    }
}

/// Work counters, accumulated over the integrator's life (restarts do not reset them).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct SolverStats {
    /// Accepted steps.
    pub steps: u64,
    /// Steps rejected by error control and retried with a smaller step.
    pub rejected_steps: u64,
    /// Evaluations of the right-hand side, including those of restarts, of the automatic
    /// initial step and of finite-difference Jacobians.
    pub rhs_evals: u64,
    /// Jacobian evaluations (analytic or by finite differences).
    pub jacobian_evals: u64,
    /// LU factorisations of iteration matrices (real and complex each count one).
    pub lu_decompositions: u64,
    /// Newton iterations over all steps and stages.
    pub newton_iterations: u64,
}

/// A one-step integrator driven by the simulation loop: restart at (t, x), take steps
/// towards limits (the next event, sample hit or stop time), read the dense output of the
/// last step to locate zero crossings and to write outputs.
///
/// After an `Err` from `step` the state is still that of the last accepted step, but the
/// dense output of that step is forgotten (`t_prev() == t()`); restart to go on.
pub trait Integrator: Send {
    fn method(&self) -> Method;
    /// (Re)start at (t, x): evaluates f(t, x) and forgets the previous step (needed after
    /// every event, where x or f jumps). Keeps the last step size as a hint for the next step.
    fn restart(&mut self, sys: &mut dyn OdeSystem, t: f64, x: &[f64]) -> Result<(), SolverError>;
    /// The next restart follows an instant that changed only piecewise-constant inputs of
    /// the system (a discrete controller's sample hit), not its equations: a Jacobian kept
    /// from before is still a good iteration matrix, and an integrator may keep it rather
    /// than re-evaluate it (with a 1 ms controller, every step starts with a restart). The
    /// default ignores the hint.
    fn expect_same_jacobian(&mut self) {}
    /// Take ONE accepted step from t() towards t_limit, never past it: if the natural step
    /// would pass t_limit it is shortened to end exactly at t_limit (t() == t_limit bitwise
    /// afterwards). Variable-step methods may reject and retry internally (counted in
    /// stats). `t_limit` must be later than `t()`.
    fn step(&mut self, sys: &mut dyn OdeSystem, t_limit: f64) -> Result<(), SolverError>;
    /// Time at the end of the last accepted step (or the restart time).
    fn t(&self) -> f64;
    /// Time at the start of the last accepted step (equal to `t()` after a restart).
    fn t_prev(&self) -> f64;
    /// State at t().
    fn x(&self) -> &[f64];
    /// Dense output of the last accepted step: state at any t in [t_prev(), t()], written
    /// into out (whose length must be the dimension). Times outside the interval are
    /// clamped to it; both ends return the stored states bitwise. Does not allocate.
    fn interpolate(&self, t: f64, out: &mut [f64]);
    fn stats(&self) -> SolverStats;
}
