//! The one algebraic Newton iteration of a system, shared by its torn loops (unknowns:
//! the guesses of the torn connections; residuals: source - guess) and its algebraic
//! states when explicit solvers eliminate them (unknowns: those states; residuals: their
//! `derivatives`). Finite-difference Jacobian, a dense solve in place: the systems are a
//! few unknowns, and nothing allocates per iteration.

use super::{LoopFailure, System};

/// Newton's tolerance on every residual: |r_k| <= tol * (1 + |unknown_k|). Tight, since
/// the values feed the solvers' own error control and Jacobians.
const TOLERANCE: f64 = 1e-12;
/// Iterations before giving up (a smooth run needs one per evaluation: each solve starts
/// from the last solution).
const MAX_ITERATIONS: usize = 30;

/// What one Newton solve works on.
pub(super) trait AlgebraicProblem {
    /// Number of unknowns.
    fn len(&self) -> usize;
    /// Unknown `k`'s current value.
    fn unknown(&self, k: usize) -> f64;
    /// Set unknown `k`.
    fn set_unknown(&mut self, k: usize, value: f64);
    /// The residuals at the current unknowns into `r` (`len()` of them).
    fn residuals(&mut self, r: &mut [f64]);
}

/// Work space of the Newton iteration, allocated once for the largest problem.
#[derive(Clone, Default)]
pub(super) struct Newton {
    residual: Vec<f64>,
    trial: Vec<f64>,
    /// Row-major m x m.
    jacobian: Vec<f64>,
    rhs: Vec<f64>,
    step: Vec<f64>,
}

impl Newton {
    /// Buffers for problems of up to `m` unknowns.
    pub(super) fn new(m: usize) -> Self {
        Newton {
            residual: vec![0.0; m],
            trial: vec![0.0; m],
            jacobian: vec![0.0; m * m],
            rhs: vec![0.0; m],
            step: vec![0.0; m],
        }
    }

    /// Drive `problem`'s residuals to zero from its current unknowns. `Err` with the
    /// largest absolute residual of the last iterate if it does not converge (or the
    /// Jacobian is singular); the unknowns are then left at that iterate.
    pub(super) fn solve(&mut self, problem: &mut impl AlgebraicProblem) -> Result<(), f64> {
        let m = problem.len();
        for _ in 0..MAX_ITERATIONS {
            problem.residuals(&mut self.residual[..m]);
            let converged = (0..m).all(|k| self.residual[k].abs() <= TOLERANCE * (1.0 + problem.unknown(k).abs()));
            if converged {
                return Ok(());
            }
            for j in 0..m {
                let value = problem.unknown(j);
                let h = f64::EPSILON.sqrt() * value.abs().max(1.0);
                problem.set_unknown(j, value + h);
                problem.residuals(&mut self.trial[..m]);
                for k in 0..m {
                    self.jacobian[k * m + j] = (self.trial[k] - self.residual[k]) / h;
                }
                problem.set_unknown(j, value);
            }
            if !self.newton_step(m) {
                break;
            }
            for k in 0..m {
                problem.set_unknown(k, problem.unknown(k) + self.step[k]);
            }
        }
        Err(self.residual[..m].iter().fold(0.0_f64, |a, r| a.max(r.abs())))
    }

    /// step = -J^-1 residual by Gaussian elimination with partial pivoting, in place (a
    /// general LU would allocate at every call). False if J is singular.
    fn newton_step(&mut self, m: usize) -> bool {
        let a = &mut self.jacobian;
        let b = &mut self.rhs;
        for i in 0..m {
            b[i] = -self.residual[i];
        }
        for col in 0..m {
            let pivot = (col..m).max_by(|&p, &q| a[p * m + col].abs().total_cmp(&a[q * m + col].abs())).unwrap_or(col);
            if a[pivot * m + col].abs() < 1e-300 {
                return false;
            }
            if pivot != col {
                for k in 0..m {
                    a.swap(col * m + k, pivot * m + k);
                }
                b.swap(col, pivot);
            }
            for row in col + 1..m {
                let f = a[row * m + col] / a[col * m + col];
                for k in col..m {
                    a[row * m + k] -= f * a[col * m + k];
                }
                b[row] -= f * b[col];
            }
        }
        for row in (0..m).rev() {
            let mut v = b[row];
            for k in row + 1..m {
                v -= a[row * m + k] * self.step[k];
            }
            self.step[row] = v / a[row * m + row];
        }
        true
    }
}

/// Loop `l` of the system at (t, x): its torn connections' guesses against their sources.
struct TornLoop<'a> {
    system: &'a mut System,
    l: usize,
    t: f64,
    x: &'a [f64],
}

impl AlgebraicProblem for TornLoop<'_> {
    fn len(&self) -> usize {
        self.system.loops[self.l].torn.len()
    }
    fn unknown(&self, k: usize) -> f64 {
        self.system.signals[self.system.loops[self.l].torn[k].guess_slot]
    }
    fn set_unknown(&mut self, k: usize, value: f64) {
        let slot = self.system.loops[self.l].torn[k].guess_slot;
        self.system.signals[slot] = value;
    }
    fn residuals(&mut self, r: &mut [f64]) {
        let range = self.system.loops[self.l].range.clone();
        self.system.eval_range(range, self.t, self.x);
        for (k, torn) in self.system.loops[self.l].torn.iter().enumerate() {
            r[k] = self.system.signals[torn.source_slot] - self.system.signals[torn.guess_slot];
        }
    }
}

/// The algebraic states of `x` at `t`: their residuals are their blocks' `derivatives`.
struct AlgebraicStates<'a> {
    system: &'a mut System,
    t: f64,
    x: &'a mut [f64],
    dx: &'a mut [f64],
}

impl AlgebraicProblem for AlgebraicStates<'_> {
    fn len(&self) -> usize {
        self.system.dae.indices.len()
    }
    fn unknown(&self, k: usize) -> f64 {
        self.x[self.system.dae.indices[k]]
    }
    fn set_unknown(&mut self, k: usize, value: f64) {
        self.x[self.system.dae.indices[k]] = value;
    }
    fn residuals(&mut self, r: &mut [f64]) {
        self.system.outputs_raw(self.t, self.x, super::UnitsOf::All);
        self.system.derivatives_raw(self.t, self.x, self.dx);
        for (k, &i) in self.system.dae.indices.iter().enumerate() {
            r[k] = self.dx[i];
        }
    }
}

impl System {
    /// Newton's method on the torn connections of loop `l`, starting from the last
    /// solution; a failure is kept (the first since it was last taken) and the last
    /// evaluation stands.
    pub(super) fn solve_loop(&mut self, l: usize, t: f64, x: &[f64]) {
        let mut newton = std::mem::take(&mut self.newton);
        let solved = newton.solve(&mut TornLoop { system: self, l, t, x });
        self.newton = newton;
        if let Err(residual) = solved {
            if self.loop_failure.is_none() {
                self.loop_failure = Some(LoopFailure { t, description: self.loops[l].description.clone(), residual });
            }
        }
    }

    /// Make the algebraic variables of `x` consistent with its differential states
    /// (Newton on the residuals). Used at the start, after events, and at every
    /// evaluation when they are eliminated.
    pub fn solve_algebraic(&mut self, t: f64, x: &mut [f64]) -> Result<(), LoopFailure> {
        if self.dae.indices.is_empty() {
            return Ok(());
        }
        let mut dx = std::mem::take(&mut self.dae.dx);
        let mut newton = std::mem::take(&mut self.dae.newton);
        let solved = newton.solve(&mut AlgebraicStates { system: self, t, x, dx: &mut dx });
        self.dae.newton = newton;
        self.dae.dx = dx;
        solved.map_err(|residual| {
            let blocks: Vec<&str> = self
                .info
                .iter()
                .filter(|b| b.states.clone().any(|i| self.algebraic[i]))
                .map(|b| b.name.as_str())
                .collect();
            LoopFailure { t, description: format!("the algebraic equations of {}", blocks.join(", ")), residual }
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `x_k^2 + coupling x_0 x_1 = target_k` (the coupling only with two unknowns).
    struct Squares {
        x: Vec<f64>,
        target: Vec<f64>,
        coupling: f64,
    }

    impl AlgebraicProblem for Squares {
        fn len(&self) -> usize {
            self.x.len()
        }
        fn unknown(&self, k: usize) -> f64 {
            self.x[k]
        }
        fn set_unknown(&mut self, k: usize, value: f64) {
            self.x[k] = value;
        }
        fn residuals(&mut self, r: &mut [f64]) {
            let cross = if self.x.len() > 1 { self.coupling * self.x[0] * self.x[1] } else { 0.0 };
            for k in 0..self.x.len() {
                r[k] = self.x[k] * self.x[k] + cross - self.target[k];
            }
        }
    }

    #[test]
    fn converges_quadratically_to_the_root_from_the_last_solution() {
        // x0^2 + x0 x1 = 6, x1^2 + x0 x1 = 3: x = (2, 1).
        let mut p = Squares { x: vec![1.5, 1.5], target: vec![6.0, 3.0], coupling: 1.0 };
        let mut newton = Newton::new(2);
        assert_eq!(newton.solve(&mut p), Ok(()));
        assert!((p.x[0] - 2.0).abs() < 1e-11 && (p.x[1] - 1.0).abs() < 1e-11, "{:?}", p.x);
    }

    /// A residual of 1 whatever the unknown: its Jacobian is exactly zero.
    struct Unreachable(f64);

    impl AlgebraicProblem for Unreachable {
        fn len(&self) -> usize {
            1
        }
        fn unknown(&self, _k: usize) -> f64 {
            self.0
        }
        fn set_unknown(&mut self, _k: usize, value: f64) {
            self.0 = value;
        }
        fn residuals(&mut self, r: &mut [f64]) {
            r[0] = 1.0;
        }
    }

    #[test]
    fn a_singular_jacobian_fails_with_the_residual_where_it_stopped() {
        let mut p = Unreachable(0.25);
        assert_eq!(Newton::new(1).solve(&mut p), Err(1.0));
        assert_eq!(p.0, 0.25, "the unknown is left where it was");
    }

    #[test]
    fn no_root_runs_out_of_iterations() {
        // x^2 = -1 from x = 0.5: Newton wanders on the real line and never converges.
        let mut p = Squares { x: vec![0.5], target: vec![-1.0], coupling: 0.0 };
        let residual = Newton::new(1).solve(&mut p).expect_err("x^2 = -1 has no real root");
        assert!(residual >= 1.0, "|x^2 + 1| >= 1 everywhere, not {residual}");
    }
}
