//! ODE integrators for blocksim, knowing nothing of blocks: a system is an [`OdeSystem`]
//! (x' = f(t, x)); an [`Integrator`] takes one step at a time towards a limit, offers dense
//! output of the last step, and can be restarted after events; [`locate_root`] finds zero
//! crossings on that dense output.
//!
//! Methods: [`Method::Euler`] and [`Method::Rk4`] (fixed step, on a grid that resumes after
//! events) and [`Method::Dopri5`] (Dormand-Prince 5(4), variable step). All explicit
//! Runge-Kutta methods are one stepper ([`explicit_rk::ExplicitRk`]) over coefficient
//! tables ([`tableau::ExplicitTableau`]); step-size control lives in [`control`] so that
//! implicit methods can share it.
//!
//! ```
//! use blocksim_solvers::{new_integrator, FnSystem, Method, SolverOptions};
//! let mut sys = FnSystem::new(1, |_t, x: &[f64], dx: &mut [f64]| {
//!     dx[0] = -x[0];
//!     Ok(())
//! });
//! let mut int = new_integrator(Method::Dopri5, &SolverOptions::default(), 1).unwrap();
//! int.restart(&mut sys, 0.0, &[1.0]).unwrap();
//! while int.t() < 1.0 {
//!     int.step(&mut sys, 1.0).unwrap();
//! }
//! assert_eq!(int.t(), 1.0);
//! assert!((int.x()[0] - (-1.0f64).exp()).abs() < 1e-6);
//! ```

pub mod backward_euler;
pub mod bdf;
pub mod control;
pub mod defaults;
pub mod dense;
pub mod dopri5;
pub mod error;
pub mod euler;
pub mod explicit_rk;
mod implicit_fixed;
pub mod integrator;
pub mod jacobian;
pub mod linalg;
pub mod method;
pub mod ode14x;
pub mod options;
pub mod radau5;
pub mod rk4;
pub mod root;
pub mod stability;
pub mod tableau;
pub mod trapezoidal;

pub use error::{RhsError, SolverError};
pub use explicit_rk::ExplicitRk;
pub use integrator::{FnSystem, Integrator, OdeSystem, SolverStats};
pub use jacobian::{CurrentSparsity, Jacobian, JacobianEvaluator, Sparsity};
pub use method::Method;
pub use options::SolverOptions;
pub use root::{locate_root, RootBracket};
pub use stability::{least_stable_mode, unstable_mode, UnstableMode};
pub use tableau::{ErrorEstimator, ExplicitTableau, Interpolant};

/// Builds an integrator for `method` and a system of `dimension` states. Validates the
/// options (a fixed-step method without `options.step` is `SolverError::MissingStep`) and
/// allocates every buffer the integrator will need. Call `restart` before the first step.
pub fn new_integrator(
    method: Method,
    options: &SolverOptions,
    dimension: usize,
) -> Result<Box<dyn Integrator>, SolverError> {
    let integrator = match method {
        Method::Euler => euler::new(options, dimension)?,
        Method::Rk4 => rk4::new(options, dimension)?,
        Method::Dopri5 => dopri5::new(options, dimension)?,
        Method::Ode14x => return ode14x::new(options, dimension),
        Method::BackwardEuler => return backward_euler::new(options, dimension),
        Method::Trapezoidal => return trapezoidal::new(options, dimension),
        Method::Radau5 => return radau5::new(options, dimension),
        Method::Bdf => return bdf::new(options, dimension),
    };
    Ok(Box::new(integrator))
}
