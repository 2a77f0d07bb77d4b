//! Linear stability of a fixed explicit step: whether a step `h` of an explicit
//! Runge-Kutta method keeps the modes of the linearised system `x' = J x` that the system
//! itself damps from growing.
//!
//! One step multiplies the mode of an eigenvalue `lambda` of `J` by `R(h lambda)`, the
//! method's stability function. For an explicit tableau (Hairer & Wanner, Solving ODEs II,
//! section IV.2) `R(z) = 1 + z b^T g` with stage values `g_i = 1 + z sum_{j<i} a_ij g_j`:
//! `1 + z` for Euler, the degree-4 Taylor polynomial of `e^z` for RK4. A mode with
//! `Re lambda < 0` decays in the system; if `|R(h lambda)| > 1` the method makes it grow
//! instead, by that factor every step, and after a few dozen steps the solution is noise
//! (a hydraulic volume's pressure at -2e8 bar). The check runs on the Jacobian, so it
//! sees the trouble before the states show it.

use nalgebra::{Complex, DMatrix, DVector};

use crate::defaults::{STABILITY_MARGIN, STABILITY_MAX_DENSE_STATES};
use crate::error::SolverError;
use crate::integrator::{OdeSystem, SolverStats};
use crate::jacobian::{Jacobian, JacobianEvaluator};
use crate::method::Method;
use crate::tableau::ExplicitTableau;

/// The mode a step amplifies most among those the system damps, and the step all of
/// them need.
#[derive(Debug, Clone)]
pub struct UnstableMode {
    /// Its eigenvalue of the Jacobian, 1/s.
    pub eigenvalue: Complex<f64>,
    /// `|R(h lambda)|`: what one step multiplies the mode by.
    pub amplification: f64,
    /// How many damped modes the step makes grow, this one included.
    pub growing_modes: usize,
    /// The longest step at which none of them grows, s.
    pub stable_step_s: f64,
    /// The magnitude of each state's entry in the mode's eigenvector, largest 1: which
    /// states the mode lives in.
    pub shape: Vec<f64>,
}

/// The mode of `sys`, linearised at `(t, x)`, that a step of `step_s` with `method` makes
/// grow (see [`least_stable_mode`]); `None` for an implicit method. The Jacobian is the
/// system's own or finite differences with increment floor `atol`.
pub fn unstable_mode(
    method: Method,
    sys: &mut dyn OdeSystem,
    t: f64,
    x: &[f64],
    step_s: f64,
    atol: f64,
) -> Result<Option<UnstableMode>, SolverError> {
    let Some(tableau) = method.explicit_tableau() else { return Ok(None) };
    let n = sys.dimension();
    if n == 0 || n > STABILITY_MAX_DENSE_STATES {
        return Ok(None);
    }
    let mut fx = vec![0.0; n];
    sys.rhs(t, x, &mut fx).map_err(|e| SolverError::Rhs { t, message: e.message })?;
    let mut jacobian = Jacobian::zeros(n);
    let mut evaluator = JacobianEvaluator::new(sys).with_increment_floor(atol);
    evaluator.evaluate(sys, t, x, &fx, &mut jacobian, &mut SolverStats::default())?;
    let dense = DMatrix::from_fn(n, n, |i, j| jacobian.get(i, j));
    Ok(least_stable_mode(tableau, &dense, step_s))
}

/// `R(z)` of `tableau`, for the test equation `x' = lambda x` and `z = h lambda`.
pub fn stability_function(tableau: &ExplicitTableau, z: Complex<f64>) -> Complex<f64> {
    let one = Complex::new(1.0, 0.0);
    let mut stages: Vec<Complex<f64>> = Vec::with_capacity(tableau.stages());
    for row in tableau.a {
        let sum: Complex<f64> = row.iter().zip(&stages).map(|(a, g)| g * *a).sum();
        stages.push(one + z * sum);
    }
    let weighted: Complex<f64> = tableau.b.iter().zip(&stages).map(|(b, g)| g * *b).sum();
    one + z * weighted
}

/// The mode of `jacobian` (row-major, n by n) that a step of `step_s` with `tableau`
/// amplifies most by more than [`STABILITY_MARGIN`] while the system damps it, or `None`
/// if the step keeps every damped mode bounded. `None` too when the eigenvalues cannot
/// be computed or the system is above [`STABILITY_MAX_DENSE_STATES`] (a dense
/// eigenvalue problem there would cost more than the run).
pub fn least_stable_mode(tableau: &ExplicitTableau, jacobian: &DMatrix<f64>, step_s: f64) -> Option<UnstableMode> {
    let n = jacobian.nrows();
    if n == 0 || n > STABILITY_MAX_DENSE_STATES || !jacobian.iter().all(|v| v.is_finite()) {
        return None;
    }
    let schur = nalgebra::linalg::Schur::try_new(jacobian.clone(), f64::EPSILON, 100 * n)?;
    let growth = |lambda: Complex<f64>, h: f64| stability_function(tableau, lambda * h).norm();
    let growing: Vec<(Complex<f64>, f64)> = schur
        .complex_eigenvalues()
        .iter()
        .filter(|lambda| lambda.re < 0.0)
        .map(|&lambda| (lambda, growth(lambda, step_s)))
        .filter(|(_, g)| *g > 1.0 + STABILITY_MARGIN)
        .collect();
    let &(eigenvalue, amplification) = growing.iter().max_by(|a, b| a.1.total_cmp(&b.1))?;
    // A damped mode is stable for short enough steps (R(z) = 1 + z + O(z^2)), so each
    // mode's longest stable step lies between 0 and `step_s`; the run needs the shortest.
    let stable_step = |lambda: Complex<f64>| {
        let (mut stable, mut unstable) = (0.0, step_s);
        for _ in 0..60 {
            let mid = 0.5 * (stable + unstable);
            if growth(lambda, mid) > 1.0 {
                unstable = mid;
            } else {
                stable = mid;
            }
        }
        stable
    };
    let stable_step_s = growing.iter().map(|&(lambda, _)| stable_step(lambda)).fold(step_s, f64::min);
    let shape = mode_shape(jacobian, eigenvalue);
    Some(UnstableMode { eigenvalue, amplification, growing_modes: growing.len(), stable_step_s, shape })
}

/// The eigenvector of `eigenvalue` by inverse iteration on `J - lambda I` (shifted off the
/// eigenvalue a little so the matrix is not exactly singular), as magnitudes, largest 1.
fn mode_shape(jacobian: &DMatrix<f64>, eigenvalue: Complex<f64>) -> Vec<f64> {
    let n = jacobian.nrows();
    let shift = eigenvalue * (1.0 + 1e-8) + Complex::new(1e-300, 0.0);
    let shifted = DMatrix::from_fn(n, n, |i, j| {
        let a = Complex::new(jacobian[(i, j)], 0.0);
        if i == j {
            a - shift
        } else {
            a
        }
    });
    let lu = shifted.lu();
    let mut v = DVector::from_element(n, Complex::new(1.0, 0.0));
    for _ in 0..3 {
        let Some(next) = lu.solve(&v) else { break };
        let norm = next.iter().map(|c| c.norm()).fold(0.0, f64::max);
        if !(norm.is_finite() && norm > 0.0) {
            break;
        }
        v = next / Complex::new(norm, 0.0);
    }
    let magnitudes: Vec<f64> = v.iter().map(|c| c.norm()).collect();
    let largest = magnitudes.iter().copied().fold(0.0, f64::max);
    magnitudes.iter().map(|m| if largest > 0.0 { m / largest } else { 0.0 }).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn real(z: f64) -> Complex<f64> {
        Complex::new(z, 0.0)
    }

    #[test]
    fn stability_functions_are_the_taylor_polynomials_of_exp() {
        for z in [real(-0.5), real(-2.7), Complex::new(-1.0, 2.0)] {
            let euler = stability_function(&crate::euler::TABLEAU, z);
            assert!((euler - (real(1.0) + z)).norm() < 1e-15);
            let taylor4 = real(1.0) + z + z * z / 2.0 + z * z * z / 6.0 + z * z * z * z / 24.0;
            assert!((stability_function(&crate::rk4::TABLEAU, z) - taylor4).norm() < 1e-13);
        }
    }

    /// A stiff decay (-1000 1/s) beside a slow one: Euler is stable up to h = 2/1000 s,
    /// RK4 up to 2.785/1000 s (the real-axis limit of its stability region).
    #[test]
    fn the_fast_mode_beyond_the_limit_is_found_with_its_stable_step_and_state() {
        let jacobian = DMatrix::from_row_slice(2, 2, &[-1.0, 0.0, 0.0, -1000.0]);
        assert!(least_stable_mode(&crate::euler::TABLEAU, &jacobian, 1.9e-3).is_none());
        let mode = least_stable_mode(&crate::euler::TABLEAU, &jacobian, 1e-2).expect("unstable");
        assert!((mode.eigenvalue.re + 1000.0).abs() < 1e-9, "{}", mode.eigenvalue);
        assert!((mode.amplification - 9.0).abs() < 1e-9, "{}", mode.amplification);
        assert!((mode.stable_step_s - 2.0e-3).abs() < 1e-8, "{}", mode.stable_step_s);
        assert!(mode.shape[1] == 1.0 && mode.shape[0] < 1e-6, "{:?}", mode.shape);

        assert!(least_stable_mode(&crate::rk4::TABLEAU, &jacobian, 2.7e-3).is_none());
        let mode = least_stable_mode(&crate::rk4::TABLEAU, &jacobian, 2.9e-3).expect("unstable");
        assert!((mode.stable_step_s - 2.7853e-3).abs() < 1e-6, "{}", mode.stable_step_s);
    }

    /// The step every mode needs, not only the worst one's: with Euler at 10 ms the
    /// decay -300 1/s grows most (x2 a step, stable to 6.7 ms), but the oscillation
    /// -1 +- 100i 1/s (x1.41) is stable only to 2 / (1 + 100^2) s = 0.2 ms.
    #[test]
    fn the_stable_step_is_the_one_every_mode_needs() {
        let jacobian = DMatrix::from_row_slice(3, 3, &[-300.0, 0.0, 0.0, 0.0, -1.0, 100.0, 0.0, -100.0, -1.0]);
        let mode = least_stable_mode(&crate::euler::TABLEAU, &jacobian, 1e-2).expect("unstable");
        assert!((mode.eigenvalue.re + 300.0).abs() < 1e-9 && (mode.amplification - 2.0).abs() < 1e-9);
        assert_eq!(mode.growing_modes, 3);
        assert!((mode.stable_step_s - 2.0 / 10_001.0).abs() < 1e-12, "{}", mode.stable_step_s);
    }

    /// A lightly damped oscillator (zeta = 0.05, 100 rad/s) couples its two states: both
    /// are in the mode. Growing modes of the system itself are not the method's fault.
    #[test]
    fn oscillating_modes_count_and_growing_ones_do_not() {
        let (w, zeta) = (100.0, 0.05);
        let jacobian = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, -w * w, -2.0 * zeta * w]);
        let mode = least_stable_mode(&crate::rk4::TABLEAU, &jacobian, 0.05).expect("unstable");
        assert!((mode.eigenvalue.im.abs() - w * (1.0 - zeta * zeta).sqrt()).abs() < 1e-9);
        assert!(mode.shape.iter().all(|m| *m > 1e-3), "{:?}", mode.shape);
        assert!(least_stable_mode(&crate::rk4::TABLEAU, &jacobian, 1e-3).is_none());

        let growing = DMatrix::from_row_slice(1, 1, &[1000.0]);
        assert!(least_stable_mode(&crate::euler::TABLEAU, &growing, 1.0).is_none());
    }
}
