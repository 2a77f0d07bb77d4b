//! `bdf`: variable-order (1 to 5), variable-step backward differentiation formulas in the
//! NDF form, for stiff ODEs and semi-explicit index-1 DAEs M x' = f(t, x) with
//! M = diag(1 - algebraic mask).
//!
//! # Method
//!
//! The numerical differentiation formulas (NDF) of Shampine & Reichelt, "The MATLAB ODE
//! Suite", SIAM J. Sci. Comput. 18 (1997), section 2, in their quasi-constant-step form
//! (MATLAB's ode15s, scipy's `BDF`): the past is a backward-difference array
//! D = (x_n, ∇x_n, ..., ∇^k x_n) at a constant spacing h; when h changes, D is rewritten
//! for the new spacing (the same interpolating polynomial, sampled at the new grid). With
//! the predictor x⁽⁰⁾ = Σ_{j<=k} D_j and the correction d = x_{n+1} - x⁽⁰⁾, order k solves
//!
//! ```text
//!     M (d + ψ) = c f(t_{n+1}, x⁽⁰⁾ + d),   c = h / α_k,   ψ = Σ_{j=1..k} γ_j D_j / α_k,
//!     γ_j = Σ_{i<=j} 1/i,   α_k = (1 - κ_k) γ_k,
//! ```
//!
//! by a simplified Newton iteration with the matrix (M - c J) = c (M / c - J), factored as
//! [`IterationMatrix`] with shift 1/c. κ = (-0.1850, -1/9, -0.0823, -0.0415, 0) gives the
//! NDFs (κ = 0 the classical BDFs, [`Formula::Bdf`]). The local error is estimated as
//! `(κ_k γ_k + 1/(k+1)) d` (Shampine & Reichelt eq. (2); d is the difference between
//! corrector and predictor, i.e. ∇^{k+1} x_{n+1}).
//!
//! Order k is O(h^k). Orders 1 and 2 are A-stable, 3 to 5 A(α)-stable with α = 80°, 66°,
//! 51° (BDF: 86°, 73°, 51°); in exchange NDF1-3 allow 26% and NDF4 12% larger steps than
//! the BDFs at equal accuracy (Shampine & Reichelt, Table 2.2).
//!
//! # Control
//!
//! The framework is scipy's `BDF` (scipy/integrate/_ivp/bdf.py, after Shampine & Reichelt);
//! where it departs (marked *), measured on ROBER and VDPOL of the Bari test set (the
//! tests print the table):
//! - Newton: at most `max(4, options.newton_iterations)` iterations (4 is scipy's
//!   NEWTON_MAXITER; `newton_iterations` defaults to 1 for the fixed-step methods, so it
//!   can only raise the limit here). Convergence test on the rate θ = |Δ_m| / |Δ_{m-1}|
//!   (weighted RMS norm with weights atol + rtol |x⁽⁰⁾|): converged when
//!   θ / (1 - θ) |Δ_m| < tol, abandoned when θ >= 1 or θ^(m_max - m) / (1 - θ) |Δ_m| > tol
//!   (the tolerance cannot be reached within the limit). *tol = `NEWTON_TOL` = 0.1 as in
//!   CVODE (scipy: min(0.03, sqrt(rtol))). *As in ode15s, the rate of the previous solve
//!   with the same iteration matrix (decaying by 0.9) lets the iteration stop after its
//!   first correction; scipy always takes two. *A correction the rate would abandon
//!   counts as converged when it is round-off (`NEWTON_ROUND_OFF_EPS`, ode15s's
//!   `minnrm`).
//! - Jacobian: kept across steps (and restarts); re-evaluated at (t_{n+1}, x⁽⁰⁾) when
//!   Newton fails with it (scipy, ode15s), *when it is `JAC_MAX_AGE` steps old (CVODE),
//!   *or when c has grown `JAC_MAX_C_GROWTH`-fold since. f(t_{n+1}, x⁽⁰⁾) of Newton's
//!   first iteration serves the finite differences too. A Newton failure with a fresh
//!   Jacobian halves h.
//! - LU: refactored only when c = h / α_k (step size or order) or the Jacobian changed.
//! - Step size: constant for k + 1 steps after each change (so that the LU is reused);
//!   then orders k - 1, k, k + 1 are compared by their predicted step factors
//!   `(b_j err_j)^(-1/(j+1))` (error estimates from ∇^k, ∇^{k+1}, ∇^{k+2}) and the largest
//!   wins; growth at most 10x per change, at least 0.2x after a rejection. *The biases
//!   b = `ERROR_BIAS` (CVODE-style, aiming below the tolerance) replace scipy's safety
//!   factor.
//! - First step: Hairer & Wanner's starting step ([`initial_step`], order 1) unless the
//!   options give one; after a restart the smaller of the last step and that estimate.
//! - Bounds: `max_step`, and `max(min_step, 16 eps |t|)` below which error control or
//!   Newton failures end in an error; at most `MAX_NEWTON_FAILURES` Newton failures and
//!   `MAX_SINGULAR_RETRIES` singular matrices per step.
//! - A step cut short to end on `t_limit` rescales D to the cut; the next step returns
//!   towards the step before the cut, by at most 10x (rescaling D by a large factor
//!   amplifies its round-off like the factor to the power k).
//!
//! # Algebraic components
//!
//! Rows with M_ii = 0 enter the iteration matrix and the Newton residual without the
//! shift (0 = f_i). In the error estimate they are treated like differential components,
//! as DASSL (Brenan, Campbell & Petzold, Numerical Solution of IVPs in DAEs, 5.2) and
//! ode15s do: for index 1 the BDF/NDF approximations of the algebraic variables converge
//! with the same order k as the differential ones (Hairer & Wanner II, VI.1 and VI.6 for
//! index 1; only index 2 and 3 need the h-scaling of Radau5). One exception: in the first
//! step after a (re)start the algebraic part of ∇x is unknown (f_i is a residual, not a
//! derivative) and is set to 0, so the predictor-corrector difference of those components
//! measures z' h, not the local error; their error estimate is left out of that step only.
//!
//! # Dense output
//!
//! The interpolating polynomial of the backward differences of the last step (degree k,
//! through x_n, x_{n-1}, ... on the step's grid), as scipy's `BdfDenseOutput`; both ends
//! return the stored states bitwise.

use crate::control::{error_norm, first_non_finite, initial_step};
use crate::defaults;
use crate::error::SolverError;
use crate::integrator::{Integrator, OdeSystem, SolverStats};
use crate::jacobian::{Jacobian, JacobianEvaluator};
use crate::linalg::IterationMatrix;
use crate::method::Method;
use crate::options::SolverOptions;

/// Highest order of the formulas.
pub const MAX_ORDER: usize = 5;

/// Rows of the difference array: D_0 .. D_{k+2} (∇^{k+1} and ∇^{k+2} feed the order choice).
const D_ROWS: usize = MAX_ORDER + 3;

/// The NDF coefficients κ_k, k = 0..5 (κ_0 unused): Shampine & Reichelt 1997, Table 1;
/// the same values as ode15s and scipy's BDF. κ_5 = 0: NDF5 would lose too much stability.
const NDF_KAPPA: [f64; MAX_ORDER + 1] = [0.0, -0.1850, -1.0 / 9.0, -0.0823, -0.0415, 0.0];

/// Newton iterations per step at least (scipy's NEWTON_MAXITER).
const MIN_NEWTON_ITERATIONS: u32 = 4;

/// Newton tolerance: the estimated iteration error must be below this fraction of what
/// the error test allows (weighted RMS norm). CVODE's default (nlscoef = 0.1); scipy's
/// min(0.03, sqrt(rtol)) cost 40-60% more f evaluations on ROBER and VDPOL at equal accuracy
/// and no digit.
const NEWTON_TOL: f64 = 0.1;

/// A Newton correction whose weighted norm is below this many machine epsilons of the
/// largest weighted component of the predictor, max |y_i| / scale_i, is round-off: an
/// iteration that would otherwise fail for its rate has converged (ode15s's `minnrm`,
/// 100 eps ||y / wt||_inf in its relative norm; ode15s applies it to every iteration,
/// here only where the rate would fail one, so that every run that converged before is
/// unchanged). Without it a correction below the resolution of y can alternate in sign at a
/// rate of exactly 1 (y unchanged, f unchanged, the accumulated correction flipping), and
/// Newton "diverges" at every step size down to the underflow limit
/// (models/control/driver_us06.toml under bdf at t = 44 s, corrections of 1e-30 on a
/// state of 0.16).
const NEWTON_ROUND_OFF_EPS: f64 = 100.0;

/// Decay of the remembered Newton rate between steps (ode15s).
const RATE_MEMORY_DECAY: f64 = 0.9;

/// The Jacobian is re-evaluated before a step once it is this many accepted steps old
/// (CVODE's MSBJ)...
const JAC_MAX_AGE: u32 = 50;
/// ... or once c = h / α_k has grown by this factor since it was evaluated: the error of an
/// old J enters the iteration matrix M - c J multiplied by c. Without it, a Jacobian from
/// the fast transition of VDPOL (h ~ 1e-7) served the following slow phase (h ~ 1e-2): the
/// simplified Newton then "converged" on the large weighted components while the stiff one
/// stayed put, and the run lost 2 digits.
const JAC_MAX_C_GROWTH: f64 = 100.0;

/// Biases of the step-size prediction for orders k - 1, k, k + 1: the new step aims at an
/// error estimate of 1/bias instead of 1 (CVODE's BIAS1..3 = 6, 6, 10; Hindmarsh et al.,
/// ACM TOMS 31, 2005, and the CVODE documentation). 10, 10, 15 are calibrated here so that
/// ROBER and VDPOL reach rtol-digits - 1 significant digits from rtol 1e-4 to 1e-8; they
/// also replace scipy's safety factor 0.9 (2 m + 1) / (2 m + iterations), and the fewer
/// rejections that follow pay for most of the smaller steps.
const ERROR_BIAS: [f64; 3] = [10.0, 10.0, 15.0];

/// The step is halved when Newton fails with a fresh Jacobian (scipy).
const NEWTON_FAILURE_FACTOR: f64 = 0.5;

/// Newton failures (with a fresh Jacobian) allowed in one step before NewtonFailure is
/// reported, whatever the step-size floor says (at t = 0 the relative floor 16 eps |t| is 0).
/// CVODE allows 10 with factor 0.25, a reduction of 1e-6; 20 halvings are the same.
const MAX_NEWTON_FAILURES: u32 = 20;

/// A singular iteration matrix with a fresh Jacobian is retried with h reduced by this
/// factor, at most `MAX_SINGULAR_RETRIES` times in a row before SingularMatrix is
/// reported (a singular algebraic block does not get better as h shrinks).
const SINGULAR_FACTOR: f64 = 0.25;
const MAX_SINGULAR_RETRIES: u32 = 8;

/// Which family of formulas.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Formula {
    /// Klopfenstein-Shampine numerical differentiation formulas (default): the same
    /// stability as BDF at orders 1-2 with smaller error constants, and a better
    /// stability/accuracy trade-off at 3-4.
    Ndf,
    /// Classical backward differentiation formulas (κ = 0).
    Bdf,
}

/// Outcome of one Newton solve. `worst` is the component with the largest weighted
/// Newton correction and `residual` that weighted size.
enum Newton {
    Converged,
    /// Not converged (diverging, too slow, or a non-finite value in `nonfinite`).
    Failed {
        nonfinite: Option<usize>,
        worst: usize,
        residual: f64,
    },
}

/// Outcome of the linear algebra and Newton for one step attempt.
enum Attempt {
    Converged,
    /// The iteration matrix is singular even with a fresh Jacobian.
    Singular,
    Failed {
        nonfinite: Option<usize>,
        worst: usize,
        residual: f64,
    },
}

/// The variable-order BDF/NDF integrator. Built by [`crate::new_integrator`] (boxed) or
/// [`Bdf::new`] (to read the order statistics); every buffer is allocated there, the
/// Jacobian evaluator at the first restart (it needs the system's sparsity).
pub struct Bdf {
    n: usize,
    // Options.
    rtol: f64,
    atol: f64,
    max_step: f64,
    min_step: f64,
    max_order: usize,
    newton_max_iter: u32,
    newton_tol: f64,
    /// γ_k, α_k and the error constants, index = order (0 unused).
    gamma: [f64; MAX_ORDER + 2],
    alpha: [f64; MAX_ORDER + 2],
    error_const: [f64; MAX_ORDER + 2],

    // State.
    started: bool,
    /// The next step is the first after a restart: D must be built from f(t, x).
    fresh: bool,
    /// Until the first step after a restart has been accepted (see the module docs).
    algebraic_unknown: bool,
    t: f64,
    t_prev: f64,
    x: Vec<f64>,
    x_prev: Vec<f64>,
    /// f(t, x) of the last restart (used to build D).
    fx: Vec<f64>,
    /// Backward differences D_0 .. D_{K+2} (D_j = ∇^j x_n) at spacing `h`, by component:
    /// `d[i][j]` is component i of D_j. A component's differences are one cache line, and
    /// the predictor, the update and the rescaling work on each component alone.
    d: Vec<[f64; D_ROWS]>,
    /// Spacing of D, and the step size of the last accepted step.
    h: f64,
    /// Step size for the next step (applied to D at its start).
    h_next: f64,
    /// The user's initial step, consumed by the first start.
    h_user: Option<f64>,
    /// Last step size at a restart (hint), if there was one.
    h_hint: Option<f64>,
    order: usize,
    /// Order of the last accepted step (for dense output).
    dense_order: usize,
    n_equal_steps: usize,

    // Newton and linear algebra.
    mask: Vec<bool>,
    has_algebraic: bool,
    jac: Jacobian,
    jac_eval: Option<JacobianEvaluator>,
    jac_valid: bool,
    /// The Jacobian was evaluated during the current step (a Newton failure then reduces h).
    jac_current: bool,
    jac_version: u64,
    jac_age: u32,
    jac_c: f64,
    lu: IterationMatrix<f64>,
    /// (c, Jacobian version) the LU was factored for.
    lu_key: Option<(f64, u64)>,
    /// Convergence rate of the last Newton solve with the current LU (ode15s' havrate).
    rate: Option<f64>,
    y_pred: Vec<f64>,
    psi: Vec<f64>,
    /// Newton iterate and accumulated correction d = y - y_pred.
    y: Vec<f64>,
    corr: Vec<f64>,
    dy: Vec<f64>,
    f: Vec<f64>,
    /// f(t_new, y_pred) of the current attempt, valid while `f_pred_valid`.
    f_pred: Vec<f64>,
    f_pred_valid: bool,
    scale: Vec<f64>,
    err: Vec<f64>,

    stats: SolverStats,
    steps_by_order: [u64; MAX_ORDER],
}

/// Boxed integrator for [`crate::new_integrator`].
pub fn new(options: &SolverOptions, dimension: usize) -> Result<Box<dyn Integrator>, SolverError> {
    Ok(Box::new(Bdf::new(options, dimension)?))
}

impl Bdf {
    /// NDF integrator (the default formulas).
    pub fn new(options: &SolverOptions, dimension: usize) -> Result<Bdf, SolverError> {
        Bdf::with_formula(options, dimension, Formula::Ndf)
    }

    pub fn with_formula(options: &SolverOptions, dimension: usize, formula: Formula) -> Result<Bdf, SolverError> {
        options.validate(Method::Bdf)?;
        let n = dimension;
        let mut gamma = [0.0; MAX_ORDER + 2];
        let mut alpha = [0.0; MAX_ORDER + 2];
        let mut error_const = [0.0; MAX_ORDER + 2];
        for k in 1..=MAX_ORDER + 1 {
            gamma[k] = gamma[k - 1] + 1.0 / k as f64;
        }
        for k in 0..=MAX_ORDER + 1 {
            let kappa = match formula {
                Formula::Ndf if k <= MAX_ORDER => NDF_KAPPA[k],
                _ => 0.0,
            };
            alpha[k] = (1.0 - kappa) * gamma[k];
            error_const[k] = kappa * gamma[k] + 1.0 / (k as f64 + 1.0);
        }
        let rtol = options.rtol;
        let newton_tol = if rtol > 0.0 { (10.0 * f64::EPSILON / rtol).max(NEWTON_TOL) } else { NEWTON_TOL };
        Ok(Bdf {
            n,
            rtol,
            atol: options.atol,
            max_step: options.max_step,
            min_step: options.min_step,
            max_order: (options.max_order as usize).clamp(1, MAX_ORDER),
            newton_max_iter: options.newton_iterations.max(MIN_NEWTON_ITERATIONS),
            newton_tol,
            gamma,
            alpha,
            error_const,
            started: false,
            fresh: true,
            algebraic_unknown: true,
            t: 0.0,
            t_prev: 0.0,
            x: vec![0.0; n],
            x_prev: vec![0.0; n],
            fx: vec![0.0; n],
            d: vec![[0.0; D_ROWS]; n],
            h: 0.0,
            h_next: 0.0,
            h_user: options.initial_step,
            h_hint: None,
            order: 1,
            dense_order: 1,
            n_equal_steps: 0,
            mask: vec![false; n],
            has_algebraic: false,
            jac: Jacobian::zeros(n),
            jac_eval: None,
            jac_valid: false,
            jac_current: false,
            jac_version: 0,
            jac_age: 0,
            jac_c: 0.0,
            lu: IterationMatrix::new(n),
            lu_key: None,
            rate: None,
            y_pred: vec![0.0; n],
            psi: vec![0.0; n],
            y: vec![0.0; n],
            corr: vec![0.0; n],
            dy: vec![0.0; n],
            f: vec![0.0; n],
            f_pred: vec![0.0; n],
            f_pred_valid: false,
            scale: vec![0.0; n],
            err: vec![0.0; n],
            stats: SolverStats::default(),
            steps_by_order: [0; MAX_ORDER],
        })
    }

    /// Order the next step will use.
    pub fn order(&self) -> usize {
        self.order
    }

    /// Accepted steps taken at each order 1..=5 (index = order - 1).
    pub fn steps_by_order(&self) -> [u64; MAX_ORDER] {
        self.steps_by_order
    }

    /// Size of the last accepted step (0 before the first).
    pub fn step_size(&self) -> f64 {
        self.h
    }

    fn forget_last_step(&mut self) {
        self.t_prev = self.t;
        self.x_prev.copy_from_slice(&self.x);
    }

    /// Rewrites D_1..D_k for the spacing `factor * h` (the same interpolating polynomial):
    /// D <- (R U)^T D with R_ij = prod_{m<=i} (m - 1 - factor j) / m and U = R(1)
    /// (Shampine & Reichelt section 2.1; scipy's change_D). D_0 does not change.
    fn rescale(&mut self, factor: f64) {
        self.n_equal_steps = 0;
        if factor == 1.0 {
            return;
        }
        let k = self.order;
        let ru = rescale_weights(k, factor);
        // (Half-open ranges here and in the step: an inclusive one's exhaustion flag costs
        // more than these small loops' bodies.)
        for differences in &mut self.d {
            let old = *differences;
            for j in 1..k + 1 {
                let mut sum = 0.0;
                for i in 1..k + 1 {
                    sum += ru[i][j] * old[i];
                }
                differences[j] = sum;
            }
        }
        self.h *= factor;
    }

    /// f(t_new, y_pred) into `f_pred`, once per attempt.
    fn ensure_f_pred(&mut self, sys: &mut dyn OdeSystem, t_new: f64) -> Result<(), SolverError> {
        if !self.f_pred_valid {
            self.stats.rhs_evals += 1;
            sys.rhs(t_new, &self.y_pred, &mut self.f_pred).map_err(|e| SolverError::rhs(t_new, e))?;
            self.f_pred_valid = true;
        }
        Ok(())
    }

    /// J at (t_new, y_pred), f at that point reused for finite differences.
    fn evaluate_jacobian(&mut self, sys: &mut dyn OdeSystem, t_new: f64) -> Result<(), SolverError> {
        self.ensure_f_pred(sys, t_new)?;

        let ev = self.jac_eval.as_mut().expect("the Jacobian evaluator is built at restart");
        ev.evaluate(sys, t_new, &self.y_pred, &self.f_pred, &mut self.jac, &mut self.stats)?;
        self.jac_valid = true;
        self.jac_current = true;
        self.jac_age = 0;
        self.jac_c = self.h / self.alpha[self.order];
        self.jac_version += 1;
        Ok(())
    }

    /// Newton's correction Δ taken: y += Δ, and the accumulated correction d += Δ.
    fn apply_correction(&mut self) {
        for ((y, d), dy) in self.y.iter_mut().zip(&mut self.corr).zip(&self.dy) {
            *y += dy;
            *d += dy;
        }
    }

    /// Simplified Newton for M (d + ψ) = c f(t_new, y_pred + d); the LU must be factored.
    /// Leaves the iterate in `y` and the correction in `corr`.
    fn newton(&mut self, sys: &mut dyn OdeSystem, t_new: f64, c: f64) -> Result<Newton, SolverError> {
        let n = self.n;
        let shift = 1.0 / c;
        let tol = self.newton_tol;
        let max_iter = self.newton_max_iter;
        self.y.copy_from_slice(&self.y_pred);
        self.corr.fill(0.0);
        let mut norm_old: Option<f64> = None;
        for it in 0..max_iter {
            if it == 0 {
                self.ensure_f_pred(sys, t_new)?;
            } else {
                self.stats.rhs_evals += 1;
                sys.rhs(t_new, &self.y, &mut self.f).map_err(|e| SolverError::rhs(t_new, e))?;
            }
            self.stats.newton_iterations += 1;
            let f = if it == 0 { &self.f_pred } else { &self.f };
            if let Some(i) = first_non_finite(f) {
                return Ok(Newton::Failed { nonfinite: Some(i), worst: i, residual: f64::INFINITY });
            }
            // (M/c - J) Δ = f - M (ψ + d) / c
            for i in 0..n {
                self.dy[i] = if self.mask[i] { f[i] } else { f[i] - shift * (self.psi[i] + self.corr[i]) };
            }
            if self.lu.solve_in_place(&mut self.dy).is_err() {
                return Ok(Newton::Failed { nonfinite: None, worst: 0, residual: f64::INFINITY });
            }
            let (norm, worst) = weighted_rms(&self.dy, &self.scale);

            if !norm.is_finite() {
                let i = first_non_finite(&self.dy).unwrap_or(worst);
                return Ok(Newton::Failed { nonfinite: Some(i), worst: i, residual: norm });
            }
            let rate = match norm_old {
                Some(old) => Some(norm / old),
                None => self.rate,
            };
            if let (Some(rate), Some(_)) = (rate, norm_old) {
                // Diverging, or the limit will be reached before the tolerance; unless the
                // correction is round-off, whose rate means nothing (then converged, and
                // the rate is not remembered).
                if rate >= 1.0 || rate.powi((max_iter - it) as i32) / (1.0 - rate) * norm > tol {
                    let largest = self.y_pred.iter().zip(&self.scale).fold(0.0f64, |m, (y, s)| m.max((y / s).abs()));
                    if norm <= NEWTON_ROUND_OFF_EPS * f64::EPSILON * largest {
                        self.apply_correction();
                        return Ok(Newton::Converged);
                    }
                    self.rate = None;
                    return Ok(Newton::Failed { nonfinite: None, worst, residual: norm });
                }
            }
            self.apply_correction();
            if norm == 0.0 || rate.is_some_and(|r| r < 1.0 && r / (1.0 - r) * norm < tol) {
                if norm_old.is_some() {
                    // Remembered with slow decay (ode15s: rate = max(0.9 rate, new)), so that one
                    // lucky iteration does not make the next step trust a single correction.
                    self.rate = match (self.rate, rate) {
                        (Some(old), Some(new)) => Some(new.max(RATE_MEMORY_DECAY * old)),
                        _ => rate,
                    };
                }
                return Ok(Newton::Converged);
            }
            if it + 1 == max_iter {
                self.rate = None;
                return Ok(Newton::Failed { nonfinite: None, worst, residual: norm });
            }
            norm_old = Some(norm);
        }
        unreachable!("the loop returns at its last iteration")
    }

    /// The step factors proposed by orders k - 1, k, k + 1 after k + 1 steps at constant
    /// h (scipy's BDF): returns (new order, factor).
    fn choose_order(&self, error_norm_k: f64) -> (usize, f64) {
        let k = self.order;
        let n = self.n;
        let norm_of = |row: usize, constant: f64| -> f64 {
            let mut sum = 0.0;
            for (differences, scale) in self.d.iter().zip(&self.scale) {
                let e = constant * differences[row] / scale;
                sum += e * e;
            }
            if n == 0 {
                0.0
            } else {
                (sum / n as f64).sqrt()
            }
        };
        // The scale is atol + rtol |x_{n+1}| from the error test.
        let err_m = if k > 1 { norm_of(k, self.error_const[k - 1]) } else { f64::INFINITY };
        let err_p = if k < self.max_order { norm_of(k + 2, self.error_const[k + 1]) } else { f64::INFINITY };
        let factor_of = |err: f64, order: usize| -> f64 {
            if err.is_nan() {
                0.0
            } else {
                err.powf(-1.0 / (order as f64 + 1.0))
            }
        };
        let candidates = [
            (k - 1, factor_of(ERROR_BIAS[0] * err_m, k - 1)),
            (k, factor_of(ERROR_BIAS[1] * error_norm_k, k)),
            (k + 1, factor_of(ERROR_BIAS[2] * err_p, k + 1)),
        ];
        let mut best = candidates[1];
        for &(order, factor) in &[candidates[0], candidates[2]] {
            if order >= 1 && order <= self.max_order && factor > best.1 {
                best = (order, factor);
            }
        }
        (best.0, best.1.min(defaults::STEP_FACTOR_MAX))
    }

    fn step_impl(&mut self, sys: &mut dyn OdeSystem, t_limit: f64) -> Result<(), SolverError> {
        let n = self.n;
        let t = self.t;
        let span = t_limit - t;
        let h_floor = self.min_step.max(defaults::UNDERFLOW_EPS_FACTOR * f64::EPSILON * t.abs());
        let h_low = h_floor.min(self.max_step);

        if self.fresh {
            let h0 = match self.h_user.take() {
                Some(h) => h,
                None => {
                    let est = initial_step(
                        sys,
                        t,
                        &self.x,
                        &self.fx,
                        1,
                        self.rtol,
                        self.atol,
                        self.max_step.min(span),
                        &mut self.y,
                        &mut self.f,
                    );
                    self.stats.rhs_evals += 1;
                    let est = est?;
                    self.h_hint.map_or(est, |hint| hint.min(est))
                }
            };
            let h = h0.min(self.max_step).max(h_low);
            for (i, differences) in self.d.iter_mut().enumerate() {
                *differences = [0.0; D_ROWS];
                differences[0] = self.x[i];
                // An algebraic component's f is a residual, not a derivative.
                differences[1] = if self.mask[i] { 0.0 } else { h * self.fx[i] };
            }
            self.h = h;
            self.order = 1;
            self.n_equal_steps = 0;
            self.fresh = false;
        } else {
            let h = self.h_next.min(self.max_step).max(h_low);
            if h != self.h {
                self.rescale(h / self.h);
            }
        }

        let h_natural = self.h;
        let mut rejected = false;
        let mut cut = false;
        let mut singular_retries = 0u32;
        let mut newton_failures = 0u32;
        // The Jacobian is "current" only within this step.
        self.jac_current = false;
        loop {
            let mut t_new = t + self.h;
            if span <= self.h * defaults::STEP_STRETCH && span <= self.max_step {
                t_new = t_limit;
                if span != self.h {
                    self.rescale(span / self.h);
                }
                cut = true;
            }
            if !t_new.is_finite() {
                return Err(SolverError::invalid("step size grew without bound: give a finite t_limit or max_step"));
            }
            if t_new <= t {
                // Only at t = 0 with min_step = 0, where the relative floor vanishes.
                return Err(SolverError::StepSizeUnderflow { t, h: self.h, worst_component: 0 });
            }
            // Exactly the step that ends on t_new, so that dense output sees the right grid.
            self.h = t_new - t;
            let h = self.h;
            let k = self.order;

            // Predictor, Newton weights and the history term ψ.
            let gamma = &self.gamma[1..k + 1];
            let alpha = self.alpha[k];
            let components = self.d.iter().zip(&mut self.y_pred).zip(&mut self.scale).zip(&mut self.psi);
            for (((differences, y_pred), scale), psi) in components {
                let mut p = 0.0;
                for &v in &differences[..k + 1] {
                    p += v;
                }
                *y_pred = p;
                *scale = self.atol + self.rtol * p.abs();
                let mut s = 0.0;
                for (&g, &v) in gamma.iter().zip(&differences[1..k + 1]) {
                    s += g * v;
                }
                *psi = s / alpha;
            }
            let c = h / self.alpha[k];
            self.f_pred_valid = false;

            // Newton, with a fresh Jacobian once if the kept one fails.
            let outcome = loop {
                let stale = self.jac_age >= JAC_MAX_AGE || c > JAC_MAX_C_GROWTH * self.jac_c;
                if !self.jac_valid || (!self.jac_current && stale) {
                    self.evaluate_jacobian(sys, t_new)?;
                }
                if self.lu_key != Some((c, self.jac_version)) {
                    self.stats.lu_decompositions += 1;
                    self.rate = None;
                    let mask = if self.has_algebraic { Some(&self.mask[..]) } else { None };
                    if self.lu.factor(&self.jac, mask, 1.0 / c).is_err() {
                        self.lu_key = None;
                        if !self.jac_current {
                            self.evaluate_jacobian(sys, t_new)?;
                            continue;
                        }
                        break Attempt::Singular;
                    }
                    self.lu_key = Some((c, self.jac_version));
                }
                match self.newton(sys, t_new, c)? {
                    Newton::Converged => break Attempt::Converged,
                    Newton::Failed { .. } if !self.jac_current => self.evaluate_jacobian(sys, t_new)?,
                    Newton::Failed { nonfinite, worst, residual } => {
                        break Attempt::Failed { nonfinite, worst, residual }
                    }
                }
            };
            match outcome {
                Attempt::Converged => {}
                Attempt::Singular => {
                    singular_retries += 1;
                    if singular_retries > MAX_SINGULAR_RETRIES || h * SINGULAR_FACTOR < h_floor {
                        return Err(SolverError::SingularMatrix { t, h });
                    }
                    self.rescale(SINGULAR_FACTOR);
                    rejected = true;
                    continue;
                }
                Attempt::Failed { nonfinite, worst, residual } => {
                    newton_failures += 1;
                    if newton_failures > MAX_NEWTON_FAILURES || h * NEWTON_FAILURE_FACTOR < h_floor {
                        return Err(match nonfinite {
                            Some(component) => SolverError::NonFinite { t, component },
                            None => SolverError::NewtonFailure { t, h, component: worst, residual },
                        });
                    }
                    self.rescale(NEWTON_FAILURE_FACTOR);
                    rejected = true;
                    continue;
                }
            };

            // Error estimate (scale: atol + rtol |x_{n+1}|).
            let ec = self.error_const[k];
            for i in 0..n {
                self.scale[i] = self.atol + self.rtol * self.y[i].abs();
                self.err[i] = if self.algebraic_unknown && self.mask[i] { 0.0 } else { ec * self.corr[i] };
            }
            let (err_norm, worst) = error_norm(&self.err, &self.y, &self.y, self.rtol, self.atol);
            if err_norm.is_nan() || err_norm > 1.0 {
                let factor = if err_norm.is_finite() {
                    (ERROR_BIAS[1] * err_norm).powf(-1.0 / (k as f64 + 1.0)).max(defaults::STEP_FACTOR_MIN)
                } else {
                    defaults::STEP_FACTOR_MIN
                };
                self.stats.rejected_steps += 1;
                rejected = true;
                if h * factor < h_floor {
                    return Err(SolverError::StepSizeUnderflow { t, h: h * factor, worst_component: worst });
                }
                self.rescale(factor);
                continue;
            }
            if let Some(i) = first_non_finite(&self.y) {
                return Err(SolverError::NonFinite { t, component: i });
            }

            // Accept: update the differences. With d = ∇^{k+1} x_{n+1}:
            // ∇^{k+2} x_{n+1} = d - ∇^{k+1} x_n, and ∇^j x_{n+1} = ∇^j x_n + ∇^{j+1} x_{n+1}.
            self.t_prev = t;
            self.t = t_new;
            std::mem::swap(&mut self.x_prev, &mut self.x);
            self.x.copy_from_slice(&self.y);
            for ((differences, &corr), &y) in self.d.iter_mut().zip(&self.corr).zip(&self.y) {
                differences[k + 2] = corr - differences[k + 1];
                differences[k + 1] = corr;
                for j in (0..k + 1).rev() {
                    differences[j] += differences[j + 1];
                }
                differences[0] = y;
            }
            self.stats.steps += 1;
            self.steps_by_order[k - 1] += 1;
            self.jac_age += 1;
            self.dense_order = k;
            self.algebraic_unknown = false;
            self.n_equal_steps += 1;

            let mut h_next = self.h;
            if self.n_equal_steps > k {
                let (order, factor) = self.choose_order(err_norm);
                self.order = order;
                h_next = self.h * factor;
                // The spacing changes at the next step; the count restarts there.
                self.n_equal_steps = 0;
            }
            if cut && !rejected && self.h < h_natural {
                // Shortened only to meet t_limit: return towards the natural step, by at
                // most the usual growth limit (a larger jump would amplify the round-off
                // of the shrunken difference array).
                h_next = h_next.max(h_natural.min(defaults::STEP_FACTOR_MAX * self.h));
            }
            self.h_next = h_next.min(self.max_step);
            return Ok(());
        }
    }
}

/// The matrix R of Shampine & Reichelt section 2.1 for order k and step ratio `factor`:
/// R_0j = 1, R_ij = prod_{m=1..i} (m - 1 - factor j) / m. Its leading (k + 1) x (k + 1)
/// block does not depend on k.
const fn difference_transform(k: usize, factor: f64) -> [[f64; MAX_ORDER + 1]; MAX_ORDER + 1] {
    let mut r = [[0.0; MAX_ORDER + 1]; MAX_ORDER + 1];
    let mut j = 0;
    while j <= k {
        r[0][j] = 1.0;
        j += 1;
    }
    let mut i = 1;
    while i <= k {
        let mut j = 0;
        while j <= k {
            r[i][j] = r[i - 1][j] * ((i as f64 - 1.0 - factor * j as f64) / i as f64);
            j += 1;
        }
        i += 1;
    }
    r
}

/// RU of [`Bdf::rescale`] for order k and step ratio `factor`, rows and columns 1..=k.
/// Column 0 of RU is e_0 and row 0 vanishes beyond it (the binomial sums of U), so D_0 is
/// kept exactly and only rows and columns 1..=k are formed. Their sums skip the terms
/// m = 0 and m > j, products with an exact zero of R (column 0 below row 0) or of U
/// (below its diagonal), which change no sum.
fn rescale_weights(k: usize, factor: f64) -> [[f64; MAX_ORDER + 1]; MAX_ORDER + 1] {
    let r = difference_transform(k, factor);
    let u = &UNIT_DIFFERENCE_TRANSFORM;
    let mut ru = [[0.0; MAX_ORDER + 1]; MAX_ORDER + 1];
    for i in 1..k + 1 {
        for j in 1..k + 1 {
            let mut sum = 0.0;
            for m in 1..j + 1 {
                sum += r[i][m] * u[m][j];
            }
            ru[i][j] = sum;
        }
    }
    ru
}

/// U = R(1) of every order up to [`MAX_ORDER`] ([`difference_transform`]): upper
/// triangular, since its factor m - 1 - j vanishes at m = j + 1.
const UNIT_DIFFERENCE_TRANSFORM: [[f64; MAX_ORDER + 1]; MAX_ORDER + 1] = difference_transform(MAX_ORDER, 1.0);

/// Weighted RMS norm sqrt(mean((v_i / scale_i)^2)) and the component with the largest term.
fn weighted_rms(v: &[f64], scale: &[f64]) -> (f64, usize) {
    let mut sum = 0.0;
    let mut worst = (0usize, -1.0f64);
    for i in 0..v.len() {
        let s = v[i] / scale[i];
        let sq = s * s;
        if sq > worst.1 {
            worst = (i, sq);
        }
        sum += sq;
    }
    if v.is_empty() {
        (0.0, 0)
    } else {
        ((sum / v.len() as f64).sqrt(), worst.0)
    }
}

impl Integrator for Bdf {
    fn method(&self) -> Method {
        Method::Bdf
    }

    fn restart(&mut self, sys: &mut dyn OdeSystem, t: f64, x: &[f64]) -> Result<(), SolverError> {
        self.started = false;
        let n = self.n;
        if x.len() != n || sys.dimension() != n {
            return Err(SolverError::invalid(format!(
                "the integrator has dimension {n} but the system has {} and the state {}",
                sys.dimension(),
                x.len()
            )));
        }
        if !t.is_finite() {
            return Err(SolverError::invalid(format!("restart time {t} is not finite")));
        }
        if let Some(i) = first_non_finite(x) {
            return Err(SolverError::NonFinite { t, component: i });
        }
        match sys.algebraic_components() {
            Some(m) if m.len() == n => {
                self.mask.copy_from_slice(m);
                self.has_algebraic = m.iter().any(|&a| a);
            }
            Some(m) => {
                return Err(SolverError::invalid(format!(
                    "the system reports {} algebraic flags for {n} states",
                    m.len()
                )))
            }
            None => {
                self.mask.fill(false);
                self.has_algebraic = false;
            }
        }
        if self.jac_eval.is_none() {
            self.jac_eval = Some(JacobianEvaluator::new(sys).with_increment_floor(self.atol));
        }
        self.x.copy_from_slice(x);
        self.stats.rhs_evals += 1;
        sys.rhs(t, &self.x, &mut self.fx).map_err(|e| SolverError::rhs(t, e))?;
        if let Some(i) = first_non_finite(&self.fx) {
            return Err(SolverError::NonFinite { t, component: i });
        }
        if self.h > 0.0 {
            self.h_hint = Some(self.h_next);
        }
        self.t = t;
        self.forget_last_step();
        self.fresh = true;
        self.algebraic_unknown = true;
        self.order = 1;
        self.dense_order = 1;
        self.n_equal_steps = 0;
        // The Jacobian is kept (its matrix may still serve Newton after an event; a failure
        // replaces it), the LU is not (h and the order start afresh).
        self.lu_key = None;
        self.rate = None;
        self.started = true;
        Ok(())
    }

    fn step(&mut self, sys: &mut dyn OdeSystem, t_limit: f64) -> Result<(), SolverError> {
        if !self.started {
            return Err(SolverError::invalid("step called before a successful restart"));
        }
        if t_limit.is_nan() || t_limit <= self.t {
            return Err(SolverError::invalid(format!(
                "step limit t = {t_limit} is not after the current time {}",
                self.t
            )));
        }
        let result = self.step_impl(sys, t_limit);
        if result.is_err() {
            self.forget_last_step();
        }
        result
    }

    fn t(&self) -> f64 {
        self.t
    }

    fn t_prev(&self) -> f64 {
        self.t_prev
    }

    fn x(&self) -> &[f64] {
        &self.x
    }

    fn interpolate(&self, t: f64, out: &mut [f64]) {
        assert_eq!(out.len(), self.n, "interpolate: output length must equal the dimension");
        if t >= self.t || self.t_prev >= self.t {
            out.copy_from_slice(&self.x);
            return;
        }
        if t <= self.t_prev {
            out.copy_from_slice(&self.x_prev);
            return;
        }
        // x(t) = Σ_j D_j prod_{m<j} (t - t_n + m h) / ((m + 1) h), Newton's backward form.
        let h = self.h;
        let order = self.dense_order;
        let mut weights = [0.0; MAX_ORDER];
        let mut p = 1.0;
        for (j, w) in weights[..order].iter_mut().enumerate() {
            p *= (t - (self.t - h * j as f64)) / (h * (j as f64 + 1.0));
            *w = p;
        }
        for ((o, &x), differences) in out.iter_mut().zip(&self.x).zip(&self.d) {
            let mut v = x;
            for (&w, &d) in weights[..order].iter().zip(&differences[1..order + 1]) {
                v += w * d;
            }
            *o = v;
        }
    }

    fn stats(&self) -> SolverStats {
        self.stats
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rescale_weights_are_the_full_product_of_r_and_u() {
        for k in 1..=MAX_ORDER {
            let u = difference_transform(k, 1.0);
            for (i, row) in u.iter().enumerate().take(k + 1) {
                assert_eq!(row[..=k], UNIT_DIFFERENCE_TRANSFORM[i][..=k], "U of order {k}");
                assert!(row[..i].iter().all(|&v| v == 0.0), "U is upper triangular: {row:?}");
            }
            for factor in [0.2, 0.5, 0.9, 1.3, 2.0] {
                let r = difference_transform(k, factor);
                let ru = rescale_weights(k, factor);
                for i in 1..=k {
                    for j in 1..=k {
                        let full: f64 = (0..=k).map(|m| r[i][m] * u[m][j]).sum();
                        assert_eq!(ru[i][j], full, "order {k}, factor {factor}, RU[{i}][{j}]");
                    }
                }
            }
        }
    }

    #[test]
    fn coefficients_match_shampine_reichelt() {
        let b = Bdf::new(&SolverOptions::default(), 1).unwrap();
        // γ_k = 1, 3/2, 11/6, 25/12, 137/60.
        assert!((b.gamma[5] - 137.0 / 60.0).abs() < 1e-15);
        // Error constants: 1/(k+1) shifted by κ_k γ_k.
        assert!((b.error_const[1] - (-0.1850 + 0.5)).abs() < 1e-15);
        assert!((b.alpha[2] - (1.0 + 1.0 / 9.0) * 1.5).abs() < 1e-15);
        let plain = Bdf::with_formula(&SolverOptions::default(), 1, Formula::Bdf).unwrap();
        assert_eq!(plain.error_const[3], 0.25);
        assert_eq!(plain.alpha[3], plain.gamma[3]);
    }

    #[test]
    fn rescaling_keeps_the_interpolating_polynomial() {
        // D of a cubic p on the grid t_n - j h, rescaled to spacing 0.37 h, must equal the
        // differences of p on the new grid.
        let p = |t: f64| 1.0 + 2.0 * t - 0.5 * t * t + 0.25 * t * t * t;
        let (tn, h, k) = (1.0, 0.1, 3usize);
        let diffs = |h: f64| -> Vec<f64> {
            let mut v: Vec<f64> = (0..=k).map(|j| p(tn - j as f64 * h)).collect();
            let mut out = vec![v[0]];
            for _ in 1..=k {
                v = v.windows(2).map(|w| w[0] - w[1]).collect();
                out.push(v[0]);
            }
            out
        };
        let mut b = Bdf::new(&SolverOptions::default(), 1).unwrap();
        b.order = k;
        b.h = h;
        for (j, v) in diffs(h).into_iter().enumerate() {
            b.d[0][j] = v;
        }
        b.rescale(0.37);
        assert!((b.h - 0.037).abs() < 1e-16);
        for (j, v) in diffs(0.037).into_iter().enumerate() {
            assert!((b.d[0][j] - v).abs() < 1e-14, "D_{j}: {} vs {v}", b.d[0][j]);
        }
    }
}
